//! A QP solver that exploits the stage structure of a multiple-shooting QP: the QP
//! layer's Riccati interior point (Mehrotra predictor–corrector, the Newton systems
//! solved by a Riccati recursion over the stages, as in HPIPM, Frison & Diehl 2020,
//! FORCES, Domahidi et al. 2012, and Rao, Wright & Rawlings 1998) on the stages padded
//! to fixed sizes; clarabel remains the fallback and the only source of infeasibility
//! certificates.
//!
//! # Mapping a problem onto [`OcpQp`]
//!
//! - Stage k has its own state and control dimensions: the slip phase of the
//!   transcription has 3 states, the locked phase 2; the stage at the phase switch has
//!   dynamics from 3 to 2 states (A is 2 × 3).
//! - Global parameters shared by all stages (the phase durations T1, T2) become extra
//!   states with p_{k+1} = p_k; [`Stage::with_parametric_dynamics`] assembles
//!   A = [A_x A_p; 0 I]. Their bounds are state bounds (on stage 0 suffices).
//! - A control piecewise linear through node values (F_N in the slip phase) becomes a
//!   state F_k with the control u_k = F_{k+1}: the dynamics row F_{k+1} = u_k.
//! - A fixed initial state is lbx_0 = ubx_0; equalities in general are lb = ub.
//!
//! # Usage
//!
//! Build the stages, validate them into an [`OcpQp`], build a [`RiccatiIpm`] once for
//! that structure and call [`RiccatiIpm::solve`] (or [`RiccatiIpm::solve_warm`]) on each
//! QP of the same dimensions; read [`RiccatiIpm::solution`]. [`to_clarabel`] gives the
//! same QP to clarabel.

pub(super) mod clarabel_qp;
mod ipm;
pub(super) mod problem;
pub(super) mod solution;

pub use clarabel_qp::{solve_with_clarabel, to_clarabel, ClarabelQp, EqualityRows};
pub use ipm::RiccatiIpm;
pub use problem::{OcpQp, OcpQpError, Stage, MAX_NG, MAX_NU, MAX_NX};
pub use solution::{IpmSettings, OcpQpSolution, SolvedBy, Status};
