//! What a QP method answers, one type for every method.

/// Which method answered a QP.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpMethod {
    /// The active-set method's primal phase: the predicted active set, repaired.
    ActiveSetPrimal,
    /// The active-set method's dual phase (Goldfarb–Idnani) from the same guess.
    ActiveSetDual,
    /// The Riccati interior point, whose active set the active-set method solved on.
    Riccati,
    /// clarabel (the plain or the elastic QP).
    Clarabel,
}

/// The KKT certificate of a solved QP: the largest residuals of the full QP's KKT
/// conditions at the answer, as the method measured them (each relative to the scale
/// its tests use), all within the QP tolerance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KktCertificate {
    /// The method that answered.
    pub by: QpMethod,
    /// Primal feasibility: the worst violation of a row or a bound.
    pub primal: f64,
    /// Dual feasibility: the worst stationarity residual or wrong-signed multiplier.
    pub dual: f64,
    /// Complementarity: the worst product of a multiplier and its row's slack (clarabel:
    /// the relative duality gap).
    pub complementarity: f64,
}

/// The proof that a QP has no feasible point.
#[derive(Debug, Clone, PartialEq)]
pub enum Infeasibility {
    /// clarabel's Farkas certificate: multipliers y of the rows (eq | ineq | bounds,
    /// those of inequalities and bounds ≥ 0) with A'y = 0 and b'y < 0.
    Farkas(Vec<f64>),
    /// The dual active-set method: the constraint `row` (in the same row layout) is
    /// violated, the working set determines it and no multiplier of the working set can
    /// give way.
    Blocked {
        /// The violated constraint.
        row: usize,
    },
}

/// Why a method gave no answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpFailure {
    /// No active set to start from, or a QP the method does not take (no stage form).
    NoStart,
    /// A factorisation failed or a solve was not finite.
    Numerical,
    /// The method's result failed the full QP's KKT tests.
    Refused,
    /// clarabel stopped on a status that is neither an answer nor a budget.
    Solver,
}

/// How one QP went, whichever method ran it.
#[derive(Debug, Clone, PartialEq)]
pub enum QpOutcome {
    /// The solution is in the method's buffers, certified.
    Solved(KktCertificate),
    /// The QP has no feasible point.
    Infeasible(Infeasibility),
    /// The method's budget (changes of the working set, iterations) ran out first.
    OutOfBudget,
    /// No answer.
    Failed(QpFailure),
}

impl QpOutcome {
    /// Whether the QP was solved.
    pub fn is_solved(&self) -> bool {
        matches!(self, QpOutcome::Solved(_))
    }

    /// Whether the QP was proven infeasible.
    pub fn is_infeasible(&self) -> bool {
        matches!(self, QpOutcome::Infeasible(_))
    }
}

/// Tolerance of every QP solution: clarabel's gap and feasibility, and the KKT tests
/// of the active-set prediction, so that both paths answer to the same accuracy.
pub(crate) const QP_TOL: f64 = 1e-9;
