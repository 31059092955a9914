//! Controller tuning (argmin) and parallel gain sweeps (rayon) against the simulator,
//! scored by the problem's own objective and constraints.
//!
//! [`cost`] turns one simulation into a cost; [`gains`] defines the P/PI/PID families;
//! [`optimise`] runs Nelder–Mead or particle swarm; [`sweep`] evaluates grids; [`job`]
//! ties tuning to the optimum of [`crate::ocp`]; [`ratio`] chooses the ratio and gear
//! every command that runs one combination runs on.

pub mod cost;
pub mod gains;
pub mod job;
pub mod optimise;
pub mod ratio;
pub mod sweep;

pub use cost::{Evaluation, Evaluator, Metric};
pub use gains::{ControllerKind, Gains};
pub use optimise::{Method, TuneObserver, TuneSettings};
