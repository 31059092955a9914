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
//! - `riccati`: the Riccati interior point over fixed-size stages, which `staged` (the
//!   plain QP in stage form, whose active set the active-set method certifies) and
//!   [`ocpqp`] (the general stage-structured QP, with clarabel as its fallback) run;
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
mod riccati;
mod staged;
mod stages;

pub use active_set::ActiveSetGuess;
pub use cascade::QpMethods;
pub use outcome::{Infeasibility, KktCertificate, QpFailure, QpMethod, QpOutcome};
pub use stages::{StageLayout, StageVars};
