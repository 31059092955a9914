//! The QP layer: every QP method of the SQP, behind one door.
//!
//! The SQP hands each QP over as a `problem::Qp` (its linearisation and the constraint
//! values) to a `cascade::Cascade`, which tries the methods in a fixed order, as the
//! one setting [`QpMethods`] allows, and answers with a [`QpOutcome`]: solved (with the
//! KKT certificate of the full QP), infeasible (with a certificate), out of budget, or
//! failed. The methods, each in its own file:
//! - `active_set`: the active-set method on the QP's KKT matrix (QDLDL), in two
//!   phases on the same factorisation: the primal repairs of a predicted active set,
//!   then the dual method of Goldfarb and Idnani;
//! - `staged` and `staged_ipm`: the plain QP in stage form and the Riccati interior
//!   point in fixed sizes, whose active set the active-set method certifies;
//! - [`ocpqp`]: the general stage-structured QP and its Riccati interior point (dynamic
//!   sizes), with clarabel as its fallback;
//! - `clarabel`: clarabel on the plain and the elastic QP, the certified fallback.
//!
//! The cascade's order and budgets are documented in `cascade`.

mod active_set;
pub(crate) mod cascade;
mod clarabel;
pub(crate) mod csc;
#[cfg(test)]
mod joint_tests;
pub mod ocpqp;
mod outcome;
pub(crate) mod problem;
mod staged;
mod staged_ipm;
mod stages;

pub use active_set::ActiveSetGuess;
pub use cascade::QpMethods;
pub use outcome::{Infeasibility, KktCertificate, QpFailure, QpMethod, QpOutcome};
pub use stages::{StageLayout, StageVars};
