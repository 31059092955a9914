//! kers-opt: optimal control and controller tuning for the clutch of a flywheel KERS.
//!
//! Layers, each depending only on those above it:
//! [`model`] (physics, docs/model.md §1–4) → [`statics`] (§3) and [`sim`] (integrators,
//! controllers, the hybrid simulator) → [`problem`] (problem files and validation) →
//! [`ocp`] (multiple shooting, SQP on clarabel, §7) → [`tune`] (argmin tuning, rayon
//! sweeps) → [`study`] (comparisons, the Pareto front, the report's figures) →
//! [`report`] (CSV, SVG, atomic writes); [`template`] writes starting problem files.
//! The library prints nothing.

// Index loops over small fixed-size state arrays read like the equations they implement.
#![allow(clippy::needless_range_loop)]
// Every public item says what it is (CI: RUSTDOCFLAGS="-D missing_docs" cargo doc).
#![warn(missing_docs)]

pub mod control;
pub mod error;
pub mod lap;
pub mod model;
pub mod ocp;
pub mod problem;
pub mod report;
pub mod sim;
pub mod statics;
pub mod study;
pub mod template;
pub mod tune;
pub mod units;

pub use error::{InputError, KersError};
