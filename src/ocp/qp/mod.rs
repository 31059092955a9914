//! The QP layer: what every QP method answers ([`QpOutcome`]).

mod outcome;

pub use outcome::{Infeasibility, KktCertificate, QpFailure, QpMethod, QpOutcome};
