//! The solver's settings, its status and its solution.

use nalgebra::DVector;

use super::problem::{OcpQp, OcpQpError};

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Status {
    /// The KKT conditions hold to the tolerances (checked on the returned point).
    Solved,
    /// No point satisfies the constraints (clarabel's Farkas certificate).
    PrimalInfeasible,
    /// The objective is unbounded below on the feasible set (clarabel's certificate).
    DualInfeasible,
    /// Neither a solution nor a certificate within the iteration limit.
    MaxIterations,
    /// A factorisation failed or the iterates stopped making progress.
    NumericalError,
}

/// Which method produced a solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SolvedBy {
    /// The structured interior point method (Riccati recursion).
    Riccati,
    /// clarabel on the converted sparse QP (fallback or certificate).
    Clarabel,
}

/// Settings of the structured interior point method, valid by construction: the
/// defaults, changed only through setters that check their values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IpmSettings {
    pub(crate) max_iterations: u32,
    pub(crate) tol_stationarity: f64,
    pub(crate) tol_feasibility: f64,
    pub(crate) tol_complementarity: f64,
    pub(crate) regularization: f64,
    pub(crate) step_fraction: f64,
    pub(crate) fallback: bool,
    pub(crate) clarabel_tolerance: f64,
    pub(crate) warm_start_margin: f64,
}

impl Default for IpmSettings {
    fn default() -> Self {
        IpmSettings {
            max_iterations: 50,
            tol_stationarity: 1e-9,
            tol_feasibility: 1e-9,
            tol_complementarity: 1e-9,
            regularization: 1e-12,
            step_fraction: 0.995,
            fallback: true,
            clarabel_tolerance: 1e-10,
            warm_start_margin: 1e-3,
        }
    }
}

fn positive(name: &'static str, value: f64, max: f64) -> Result<(), OcpQpError> {
    if value.is_finite() && value > 0.0 && value <= max {
        Ok(())
    } else {
        Err(OcpQpError::Setting {
            name,
            value,
            allowed: "a positive finite number within its range",
        })
    }
}

impl IpmSettings {
    /// Interior point iterations before giving up (1 to 1000).
    pub fn with_max_iterations(mut self, n: u32) -> Result<Self, OcpQpError> {
        if !(1..=1000).contains(&n) {
            return Err(OcpQpError::Setting {
                name: "max_iterations",
                value: f64::from(n),
                allowed: "1 to 1000",
            });
        }
        self.max_iterations = n;
        Ok(self)
    }

    /// Absolute tolerance (∞-norm) on stationarity, on the dynamics and inequality
    /// residuals and on each complementarity product λ_i·slack_i, all at once (≤ 1e-2).
    pub fn with_tolerance(mut self, tol: f64) -> Result<Self, OcpQpError> {
        positive("tolerance", tol, 1e-2)?;
        self.tol_stationarity = tol;
        self.tol_feasibility = tol;
        self.tol_complementarity = tol;
        Ok(self)
    }

    /// Tolerance on each complementarity product λ_i·slack_i alone (≤ 1e-2): tighter
    /// than the others when the multipliers must be accurate, since a product ε on a
    /// row with a small multiplier leaves the point ε/λ_i off its bound.
    pub fn with_complementarity_tolerance(mut self, tol: f64) -> Result<Self, OcpQpError> {
        positive("complementarity_tolerance", tol, 1e-2)?;
        self.tol_complementarity = tol;
        Ok(self)
    }

    /// Diagonal added to the Newton matrix only (the residuals stay exact), so that the
    /// Riccati factorisation exists when the cost is singular (≤ 1e-4).
    pub fn with_regularization(mut self, reg: f64) -> Result<Self, OcpQpError> {
        positive("regularization", reg, 1e-4)?;
        self.regularization = reg;
        Ok(self)
    }

    /// Whether a solve the interior point method does not finish cleanly is handed to
    /// clarabel (default true). Without it the status is MaxIterations or
    /// NumericalError, never an infeasibility the method cannot certify.
    pub fn with_fallback(mut self, fallback: bool) -> Self {
        self.fallback = fallback;
        self
    }

    /// clarabel's tolerances (gap and feasibility) in the fallback (≤ 1e-2).
    pub fn with_clarabel_tolerance(mut self, tol: f64) -> Result<Self, OcpQpError> {
        positive("clarabel_tolerance", tol, 1e-2)?;
        self.clarabel_tolerance = tol;
        Ok(self)
    }

    /// Least slack and multiplier of a warm start, which must lie inside the cone
    /// (≤ 1e3).
    pub fn with_warm_start_margin(mut self, margin: f64) -> Result<Self, OcpQpError> {
        positive("warm_start_margin", margin, 1e3)?;
        self.warm_start_margin = margin;
        Ok(self)
    }
}

/// A solution of an [`super::OcpQp`] with its multipliers.
///
/// Sign conventions (the Lagrangian is
/// f − Σ_k π_kᵀ(x_{k+1} − A_k x_k − B_k u_k − b_k) − Σ λᵀ(row − bound)·side):
/// stationarity of stage k reads, for w = [u; x],
/// H_k w_k + h_k + [B_k A_k]ᵀπ_k − [0; π_{k−1}] − G_kᵀλ_k = 0,
/// where λ > 0 means the lower bound of the row is active and λ < 0 the upper one (the
/// equality multiplier when lb = ub). Multipliers of infinite bounds are 0.
#[derive(Debug, Clone, PartialEq)]
pub struct OcpQpSolution {
    pub(crate) status: Status,
    pub(crate) solved_by: SolvedBy,
    pub(crate) iterations: u32,
    pub(crate) objective: f64,
    pub(crate) x: Vec<DVector<f64>>,
    pub(crate) u: Vec<DVector<f64>>,
    pub(crate) pi: Vec<DVector<f64>>,
    pub(crate) lam_x: Vec<DVector<f64>>,
    pub(crate) lam_u: Vec<DVector<f64>>,
    pub(crate) lam_g: Vec<DVector<f64>>,
}

impl OcpQpSolution {
    /// An all-zero solution of the QP's dimensions, status [`Status::NumericalError`]
    /// until something solves it.
    pub fn zeros(qp: &OcpQp) -> OcpQpSolution {
        let st = qp.stages();
        let n = st.len();
        OcpQpSolution {
            status: Status::NumericalError,
            solved_by: SolvedBy::Riccati,
            iterations: 0,
            objective: f64::NAN,
            x: st.iter().map(|s| DVector::zeros(s.nx())).collect(),
            u: st.iter().map(|s| DVector::zeros(s.nu())).collect(),
            pi: (0..n - 1).map(|k| DVector::zeros(st[k + 1].nx())).collect(),
            lam_x: st.iter().map(|s| DVector::zeros(s.nx())).collect(),
            lam_u: st.iter().map(|s| DVector::zeros(s.nu())).collect(),
            lam_g: st.iter().map(|s| DVector::zeros(s.ng())).collect(),
        }
    }

    /// How the solve ended; the values below mean something only if [`Status::Solved`].
    pub fn status(&self) -> Status {
        self.status
    }

    /// Which method produced the solution.
    pub fn solved_by(&self) -> SolvedBy {
        self.solved_by
    }

    /// Interior point iterations (the structured method's, plus clarabel's if it ran).
    pub fn iterations(&self) -> u32 {
        self.iterations
    }

    /// The objective at the solution.
    pub fn objective(&self) -> f64 {
        self.objective
    }

    /// The states x_0..x_N.
    pub fn x(&self) -> &[DVector<f64>] {
        &self.x
    }

    /// The controls u_0..u_N.
    pub fn u(&self) -> &[DVector<f64>] {
        &self.u
    }

    /// The dynamics multipliers π_0..π_{N−1} (π_k belongs to x_{k+1} = A_k x_k + …).
    pub fn pi(&self) -> &[DVector<f64>] {
        &self.pi
    }

    /// Multipliers of the state bounds, per stage.
    pub fn lam_x(&self) -> &[DVector<f64>] {
        &self.lam_x
    }

    /// Multipliers of the control bounds, per stage.
    pub fn lam_u(&self) -> &[DVector<f64>] {
        &self.lam_u
    }

    /// Multipliers of the general inequalities, per stage.
    pub fn lam_g(&self) -> &[DVector<f64>] {
        &self.lam_g
    }

    pub(crate) fn matches(&self, qp: &OcpQp) -> bool {
        let st = qp.stages();
        self.x.len() == st.len()
            && st.iter().enumerate().all(|(k, s)| {
                self.x[k].len() == s.nx()
                    && self.u[k].len() == s.nu()
                    && self.lam_g[k].len() == s.ng()
            })
    }
}
