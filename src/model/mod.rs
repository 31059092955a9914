//! The physics of docs/model.md: parameters, kinematics and inertias, the one right-hand
//! side, and the energy ledger. Knows no integrator, optimiser or writer.

pub mod dynamics;
pub mod ledger;
pub mod params;
pub mod plant;
pub mod scalar;

pub use dynamics::{lockup_jump, rates, Rates};
pub use ledger::Ledger;
pub use params::{Params, Preset};
pub use plant::{Braking, Direction, Formulation, Phase, Plant};
