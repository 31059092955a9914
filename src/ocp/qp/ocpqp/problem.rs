//! The OCP-structured QP: its stages and their validation.

use nalgebra::{DMatrix, DVector};
use thiserror::Error;

/// Largest state dimension of a stage (the interior point's largest fixed-size kernel).
pub const MAX_NX: usize = 8;
/// Largest control dimension of a stage.
pub const MAX_NU: usize = 4;
/// Largest number of general rows of a stage.
pub const MAX_NG: usize = 8;

/// Why a QP, its settings or a solve request was refused.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum OcpQpError {
    /// A QP needs at least one stage.
    #[error("the QP has no stages")]
    NoStages,
    /// A stage's state or control dimension or its number of general rows exceeds
    /// [`MAX_NX`], [`MAX_NU`] or [`MAX_NG`].
    #[error("stage {stage}: {what} = {size} exceeds the limit {max}")]
    TooLarge {
        /// Stage index.
        stage: usize,
        /// `nx`, `nu` or `ng`.
        what: &'static str,
        /// The dimension given.
        size: usize,
        /// The limit.
        max: usize,
    },
    /// A matrix or vector has the wrong shape.
    #[error("stage {stage}: {what} is {found:?}, expected {expected:?} (rows, columns)")]
    Shape {
        /// Stage index.
        stage: usize,
        /// Which block.
        what: &'static str,
        /// The shape it must have.
        expected: (usize, usize),
        /// The shape it has.
        found: (usize, usize),
    },
    /// A matrix or vector holds NaN or an infinity (bounds may be infinite, not NaN).
    #[error("stage {stage}: {what} is not finite")]
    NotFinite {
        /// Stage index.
        stage: usize,
        /// Which block.
        what: &'static str,
    },
    /// A lower bound above its upper bound, a lower bound of +inf or an upper of -inf.
    #[error("stage {stage}: {what}[{row}]: bounds [{lower}, {upper}] are empty")]
    Bounds {
        /// Stage index.
        stage: usize,
        /// Which bounds.
        what: &'static str,
        /// Row within them.
        row: usize,
        /// Lower bound.
        lower: f64,
        /// Upper bound.
        upper: f64,
    },
    /// The stage Hessian [Q Sᵀ; S R] is not symmetric positive semidefinite.
    #[error("stage {stage}: the cost Hessian is {what}")]
    NotConvex {
        /// Stage index.
        stage: usize,
        /// "not symmetric" or "not positive semidefinite".
        what: &'static str,
    },
    /// Only the last stage has no dynamics; every other stage needs them.
    #[error("stage {stage}: {what}")]
    Dynamics {
        /// Stage index.
        stage: usize,
        /// What is wrong.
        what: &'static str,
    },
    /// A solver setting out of its range.
    #[error("setting {name} = {value}: {allowed}")]
    Setting {
        /// The setting.
        name: &'static str,
        /// The value refused.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// The QP's dimensions differ from those the workspace (or warm start) was built for.
    #[error("the QP's stage dimensions differ from those the solver was built for")]
    StructureMismatch,
}

/// One stage k of the QP, as the user describes it (checked by [`OcpQp::new`]).
///
/// Stage k has state x_k ∈ ℝ^nx and control u_k ∈ ℝ^nu, cost
/// ½ xᵀQx + uᵀSx + ½ uᵀRu + qᵀx + rᵀu, dynamics x_{k+1} = A x + B u + b (absent on the
/// last stage), general inequalities lg ≤ C x + D u ≤ ug and simple bounds
/// lbx ≤ x ≤ ubx, lbu ≤ u ≤ ubu. Bounds may be ±∞; lb = ub makes an equality (a fixed
/// initial state is lbx = ubx on stage 0).
#[derive(Debug, Clone, PartialEq)]
pub struct Stage {
    pub(crate) nx: usize,
    pub(crate) nu: usize,
    pub(crate) a: DMatrix<f64>,
    pub(crate) b: DMatrix<f64>,
    pub(crate) b_off: DVector<f64>,
    pub(crate) q: DMatrix<f64>,
    pub(crate) s: DMatrix<f64>,
    pub(crate) r: DMatrix<f64>,
    pub(crate) q_lin: DVector<f64>,
    pub(crate) r_lin: DVector<f64>,
    pub(crate) c: DMatrix<f64>,
    pub(crate) d: DMatrix<f64>,
    pub(crate) lg: DVector<f64>,
    pub(crate) ug: DVector<f64>,
    pub(crate) lbx: DVector<f64>,
    pub(crate) ubx: DVector<f64>,
    pub(crate) lbu: DVector<f64>,
    pub(crate) ubu: DVector<f64>,
}

impl Stage {
    /// A stage with `nx` states and `nu` controls: zero cost, no dynamics (set them with
    /// [`Stage::with_dynamics`] on every stage but the last), no constraints.
    pub fn new(nx: usize, nu: usize) -> Stage {
        Stage {
            nx,
            nu,
            a: DMatrix::zeros(0, nx),
            b: DMatrix::zeros(0, nu),
            b_off: DVector::zeros(0),
            q: DMatrix::zeros(nx, nx),
            s: DMatrix::zeros(nu, nx),
            r: DMatrix::zeros(nu, nu),
            q_lin: DVector::zeros(nx),
            r_lin: DVector::zeros(nu),
            c: DMatrix::zeros(0, nx),
            d: DMatrix::zeros(0, nu),
            lg: DVector::zeros(0),
            ug: DVector::zeros(0),
            lbx: DVector::from_element(nx, f64::NEG_INFINITY),
            ubx: DVector::from_element(nx, f64::INFINITY),
            lbu: DVector::from_element(nu, f64::NEG_INFINITY),
            ubu: DVector::from_element(nu, f64::INFINITY),
        }
    }

    /// Dynamics x_{k+1} = A x_k + B u_k + b; A is nx_{k+1} × nx, B is nx_{k+1} × nu.
    pub fn with_dynamics(mut self, a: DMatrix<f64>, b: DMatrix<f64>, b_off: DVector<f64>) -> Self {
        self.a = a;
        self.b = b;
        self.b_off = b_off;
        self
    }

    /// Dynamics of a stage whose last `a_p.ncols()` states are global parameters
    /// (e.g. phase durations) carried unchanged, p_{k+1} = p_k:
    /// x_{k+1} = A_x x_k + A_p p + B u + b for the first `a_x.nrows()` states of the next
    /// stage, which must also end with the same parameters. Builds
    /// A = [A_x A_p; 0 I], B = [B; 0], b = [b; 0].
    pub fn with_parametric_dynamics(
        self,
        a_x: &DMatrix<f64>,
        a_p: &DMatrix<f64>,
        b: &DMatrix<f64>,
        b_off: &DVector<f64>,
    ) -> Self {
        let (rows, np) = (a_x.nrows(), a_p.ncols());
        let cols = a_x.ncols() + np;
        let mut a = DMatrix::zeros(rows + np, cols);
        a.view_mut((0, 0), a_x.shape()).copy_from(a_x);
        if a_p.nrows() == rows {
            a.view_mut((0, a_x.ncols()), (rows, np)).copy_from(a_p);
        }
        for i in 0..np {
            a[(rows + i, a_x.ncols() + i)] = 1.0;
        }
        let mut bb = DMatrix::zeros(rows + np, b.ncols());
        if b.nrows() == rows {
            bb.view_mut((0, 0), b.shape()).copy_from(b);
        }
        let mut off = DVector::zeros(rows + np);
        if b_off.len() == rows {
            off.rows_mut(0, rows).copy_from(b_off);
        }
        // Blocks whose row counts disagree leave A empty, which `OcpQp::new` refuses.
        let ok = a_p.nrows() == rows && b.nrows() == rows && b_off.len() == rows;
        let a = if ok { a } else { DMatrix::zeros(0, 0) };
        self.with_dynamics(a, bb, off)
    }

    /// Quadratic cost ½ xᵀQx + uᵀSx + ½ uᵀRu (Q nx × nx, S nu × nx, R nu × nu).
    pub fn with_cost(mut self, q: DMatrix<f64>, s: DMatrix<f64>, r: DMatrix<f64>) -> Self {
        self.q = q;
        self.s = s;
        self.r = r;
        self
    }

    /// Linear cost qᵀx + rᵀu.
    pub fn with_linear_cost(mut self, q: DVector<f64>, r: DVector<f64>) -> Self {
        self.q_lin = q;
        self.r_lin = r;
        self
    }

    /// General inequalities lg ≤ C x + D u ≤ ug (C m × nx, D m × nu).
    pub fn with_constraints(
        mut self,
        c: DMatrix<f64>,
        d: DMatrix<f64>,
        lg: DVector<f64>,
        ug: DVector<f64>,
    ) -> Self {
        self.c = c;
        self.d = d;
        self.lg = lg;
        self.ug = ug;
        self
    }

    /// Simple bounds lbx ≤ x ≤ ubx.
    pub fn with_state_bounds(mut self, lb: DVector<f64>, ub: DVector<f64>) -> Self {
        self.lbx = lb;
        self.ubx = ub;
        self
    }

    /// Simple bounds lbu ≤ u ≤ ubu.
    pub fn with_control_bounds(mut self, lb: DVector<f64>, ub: DVector<f64>) -> Self {
        self.lbu = lb;
        self.ubu = ub;
        self
    }

    /// State dimension.
    pub fn nx(&self) -> usize {
        self.nx
    }

    /// Control dimension.
    pub fn nu(&self) -> usize {
        self.nu
    }

    /// Number of general inequality rows.
    pub fn ng(&self) -> usize {
        self.c.nrows()
    }
}

/// A validated OCP-structured QP over stages 0..=N:
///
/// min Σ_k ½[x_k; u_k]ᵀ[Q_k S_kᵀ; S_k R_k][x_k; u_k] + q_kᵀx_k + r_kᵀu_k
/// s.t. x_{k+1} = A_k x_k + B_k u_k + b_k (k < N), lg_k ≤ C_k x_k + D_k u_k ≤ ug_k,
///      lbx_k ≤ x_k ≤ ubx_k, lbu_k ≤ u_k ≤ ubu_k.
///
/// The initial state is a variable; fix it with lbx_0 = ubx_0. Global parameters (the
/// phase durations of the transcription) are extra states of every stage with the
/// identity as their dynamics, see [`Stage::with_parametric_dynamics`].
#[derive(Debug, Clone, PartialEq)]
pub struct OcpQp {
    stages: Vec<Stage>,
}

fn check_shape<T>(
    stage: usize,
    what: &'static str,
    m: &nalgebra::Matrix<f64, nalgebra::Dyn, T, nalgebra::VecStorage<f64, nalgebra::Dyn, T>>,
    expected: (usize, usize),
) -> Result<(), OcpQpError>
where
    T: nalgebra::Dim,
{
    let found = m.shape();
    if found != expected {
        return Err(OcpQpError::Shape {
            stage,
            what,
            expected,
            found,
        });
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(OcpQpError::NotFinite { stage, what });
    }
    Ok(())
}

fn check_bounds(
    stage: usize,
    what: &'static str,
    lb: &DVector<f64>,
    ub: &DVector<f64>,
    n: usize,
) -> Result<(), OcpQpError> {
    for (name, v) in [("lower bounds", lb), ("upper bounds", ub)] {
        if v.len() != n {
            return Err(OcpQpError::Shape {
                stage,
                what: name,
                expected: (n, 1),
                found: (v.len(), 1),
            });
        }
    }
    for row in 0..n {
        let (lower, upper) = (lb[row], ub[row]);
        let empty = lower.is_nan()
            || upper.is_nan()
            || lower > upper
            || lower == f64::INFINITY
            || upper == f64::NEG_INFINITY;
        if empty {
            return Err(OcpQpError::Bounds {
                stage,
                what,
                row,
                lower,
                upper,
            });
        }
    }
    Ok(())
}

fn check_stage(k: usize, st: &Stage, nx_next: Option<usize>) -> Result<(), OcpQpError> {
    let (nx, nu) = (st.nx, st.nu);
    let sizes = [
        ("nx", nx, MAX_NX),
        ("nu", nu, MAX_NU),
        ("ng", st.c.nrows(), MAX_NG),
    ];
    for (what, size, max) in sizes {
        if size > max {
            return Err(OcpQpError::TooLarge {
                stage: k,
                what,
                size,
                max,
            });
        }
    }
    let nn = nx_next.unwrap_or(0);
    if nx_next.is_none() && st.a.nrows() > 0 {
        return Err(OcpQpError::Dynamics {
            stage: k,
            what: "the last stage has no dynamics",
        });
    }
    if nn > 0 && st.a.nrows() == 0 {
        return Err(OcpQpError::Dynamics {
            stage: k,
            what: "dynamics missing (every stage but the last needs them)",
        });
    }
    check_shape(k, "A", &st.a, (nn, nx))?;
    check_shape(k, "B", &st.b, (nn, nu))?;
    check_shape(k, "b", &st.b_off, (nn, 1))?;
    check_shape(k, "Q", &st.q, (nx, nx))?;
    check_shape(k, "S", &st.s, (nu, nx))?;
    check_shape(k, "R", &st.r, (nu, nu))?;
    check_shape(k, "q", &st.q_lin, (nx, 1))?;
    check_shape(k, "r", &st.r_lin, (nu, 1))?;
    let ng = st.c.nrows();
    check_shape(k, "C", &st.c, (ng, nx))?;
    check_shape(k, "D", &st.d, (ng, nu))?;
    check_bounds(k, "general bounds", &st.lg, &st.ug, ng)?;
    check_bounds(k, "state bounds", &st.lbx, &st.ubx, nx)?;
    check_bounds(k, "control bounds", &st.lbu, &st.ubu, nu)?;
    Ok(())
}

/// [R S; Sᵀ Q] of a stage.
fn stage_hessian(st: &Stage) -> DMatrix<f64> {
    let (nx, nu) = (st.nx, st.nu);
    let mut h = DMatrix::zeros(nu + nx, nu + nx);
    h.view_mut((0, 0), (nu, nu)).copy_from(&st.r);
    h.view_mut((0, nu), (nu, nx)).copy_from(&st.s);
    h.view_mut((nu, 0), (nx, nu)).copy_from(&st.s.transpose());
    h.view_mut((nu, nu), (nx, nx)).copy_from(&st.q);
    h
}

/// Symmetric to rounding and positive semidefinite to a relative 1e-10 (the smallest
/// eigenvalue of a matrix of at most 12 rows, computed once at construction).
fn check_convex(k: usize, h: &DMatrix<f64>) -> Result<(), OcpQpError> {
    let scale = h.amax().max(1.0);
    if (h - h.transpose()).amax() > 1e-12 * scale {
        return Err(OcpQpError::NotConvex {
            stage: k,
            what: "not symmetric",
        });
    }
    if h.nrows() > 0 {
        let sym = (h + h.transpose()) * 0.5;
        let min = sym.symmetric_eigenvalues().min();
        if min < -1e-10 * scale {
            return Err(OcpQpError::NotConvex {
                stage: k,
                what: "not positive semidefinite",
            });
        }
    }
    Ok(())
}

impl OcpQp {
    /// Checks the stages (dimensions chain through the dynamics, data finite, bounds not
    /// empty, every stage Hessian symmetric positive semidefinite) and builds the QP.
    pub fn new(stages: Vec<Stage>) -> Result<OcpQp, OcpQpError> {
        if stages.is_empty() {
            return Err(OcpQpError::NoStages);
        }
        for (k, st) in stages.iter().enumerate() {
            check_stage(k, st, stages.get(k + 1).map(|n| n.nx))?;
            check_convex(k, &stage_hessian(st))?;
        }
        Ok(OcpQp { stages })
    }

    /// The stages as given.
    pub fn stages(&self) -> &[Stage] {
        &self.stages
    }

    /// Number of stages N + 1.
    pub fn len(&self) -> usize {
        self.stages.len()
    }

    /// Never true: a QP has at least one stage.
    pub fn is_empty(&self) -> bool {
        self.stages.is_empty()
    }

    /// Number of primal variables Σ (nx_k + nu_k).
    pub fn num_variables(&self) -> usize {
        self.stages.iter().map(|s| s.nx + s.nu).sum()
    }

    /// The objective at the stage variables (x_k, u_k), without allocating.
    pub fn objective(&self, x: &[DVector<f64>], u: &[DVector<f64>]) -> f64 {
        self.stages
            .iter()
            .zip(x.iter().zip(u))
            .map(|(st, (x, u))| {
                let mut f = st.q_lin.dot(x) + st.r_lin.dot(u);
                for j in 0..st.nx {
                    let qx: f64 = (0..st.nx).map(|i| st.q[(i, j)] * x[i]).sum();
                    let sx: f64 = (0..st.nu).map(|i| st.s[(i, j)] * u[i]).sum();
                    f += x[j] * (0.5 * qx + sx);
                }
                for j in 0..st.nu {
                    let ru: f64 = (0..st.nu).map(|i| st.r[(i, j)] * u[i]).sum();
                    f += 0.5 * u[j] * ru;
                }
                f
            })
            .sum()
    }
}
