//! Optimal clutch engagement (docs/model.md §7): two-phase multiple shooting
//! ([`transcription`]), SQP on clarabel ([`sqp`]), and the ranking of every CFT ratio and
//! gear ([`solve`]).

mod curvature;
pub mod qp;
pub mod solve;
pub mod sqp;
mod timing;
pub mod transcription;

pub use solve::{solve_problem, solve_problem_observed, Combination, Solution, SolveObserver};
