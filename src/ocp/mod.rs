//! Optimal clutch engagement (docs/model.md §7): two-phase multiple shooting
//! ([`transcription`]), SQP on clarabel ([`sqp`]), and the ranking of every CFT ratio and
//! gear ([`solve`]).

pub mod active_set;
mod curvature;
pub mod ocpqp;
pub mod qp;
pub mod solve;
pub mod sqp;
pub mod staged;
mod staged_ipm;
pub mod transcription;

pub use solve::{solve_problem, solve_problem_observed, Combination, Solution, SolveObserver};
