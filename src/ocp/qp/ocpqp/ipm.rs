//! Primal-dual interior point method (Mehrotra predictor–corrector) whose Newton systems
//! are solved by a Riccati recursion over the stages.
//!
//! Every finite side of an inequality row lo ≤ G w ≤ hi gets a slack and a multiplier,
//! G w − lo − t_l = 0, hi − G w − t_h = 0, t, λ ≥ 0 (Rao, Wright & Rawlings 1998, §3;
//! Frison & Diehl, "HPIPM", 2020, §3). Eliminating the slacks and multipliers from the
//! Newton system leaves an equality-constrained LQ problem in the steps (Δw, Δπ) with
//! the stage Hessians H_k + G_kᵀ Σ_k G_k, Σ = Λ_l T_l⁻¹ + Λ_h T_h⁻¹, and the dynamics
//! residual as the offset of the linearised dynamics: the backward Riccati recursion
//! factorises it, the forward substitution gives the step (Rao et al., section 3.3).
//!
//! The recursion in the form of HPIPM's "classical" Riccati (Frison 2016, PhD thesis,
//! Alg. 3): M_k = H̃_k + [B A]ᵀ P_{k+1} [B A] is factorised by a Cholesky of its first
//! nu_k pivots, whose Schur complement is P_k; on stage 0, whose state is free too, all
//! nu_0 + nx_0 pivots are taken. The predictor and the corrector share the factors:
//! only the vector pass is repeated (Mehrotra 1992; Wright, "Primal-Dual Interior-Point
//! Methods", 1997, ch. 10).

use nalgebra::storage::{IsContiguous, Storage, StorageMut};
use nalgebra::{DMatrix, DVector, Dim, Matrix, U1};

use super::problem::{Block, OcpQp};
use super::solution::{IpmSettings, OcpQpSolution, SolvedBy, Status};

/// Iterates this large mean divergence (an infeasible or unbounded QP, or a numerical
/// failure): the method stops and, with the fallback, hands the QP to clarabel.
const DIVERGENCE: f64 = 1e12;

/// Iterative refinement steps on the corrector's direction at most (each one vector
/// pass): the Newton matrix grows ill-conditioned as slacks vanish, as in every IPM.
const REFINEMENT_STEPS: usize = 2;

/// The centring target's floor, as a fraction of the complementarity tolerance.
const MU_FLOOR: f64 = 0.1;

/// Iterations without a 10 % decrease of the largest residual before the method gives
/// up as stalled.
const STALL_ITERATIONS: u32 = 5;

/// Per-stage vectors and matrices, allocated once per QP structure.
#[derive(Debug, Clone)]
struct StageWork {
    nx: usize,
    nu: usize,
    /// Iterate: w = [u; x], the multiplier π_k of the dynamics of stage k (nx_{k+1}),
    /// slacks and multipliers of the lower and upper sides.
    w: DVector<f64>,
    pi: DVector<f64>,
    tl: DVector<f64>,
    th: DVector<f64>,
    ll: DVector<f64>,
    lh: DVector<f64>,
    /// Finite lower and upper sides (1 or 0).
    onl: DVector<f64>,
    onh: DVector<f64>,
    /// Residuals: stationarity, dynamics, lower and upper sides, complementarity.
    rw: DVector<f64>,
    re: DVector<f64>,
    rl: DVector<f64>,
    rh: DVector<f64>,
    rcl: DVector<f64>,
    rch: DVector<f64>,
    /// Step.
    dw: DVector<f64>,
    dpi: DVector<f64>,
    dtl: DVector<f64>,
    dth: DVector<f64>,
    dll: DVector<f64>,
    dlh: DVector<f64>,
    /// Riccati: the factor of M_k (lower triangle), P_k, p_k, the forward vector l_k.
    m: DMatrix<f64>,
    p: DMatrix<f64>,
    pv: DVector<f64>,
    l: DVector<f64>,
    /// Scratch: G w, Σ, ρ, P_{k+1}·[B A], a vector of nx_{k+1}.
    gw: DVector<f64>,
    sig: DVector<f64>,
    rho: DVector<f64>,
    pba: DMatrix<f64>,
    tmp: DVector<f64>,
    /// Iterative refinement: the right-hand side and the step set aside while the
    /// correction is solved for.
    saved_r: [DVector<f64>; 6],
    saved_d: [DVector<f64>; 6],
}

impl StageWork {
    fn new(b: &Block) -> StageWork {
        let (nw, nn, m) = (b.nw(), b.ba.nrows(), b.lo.len());
        let v = DVector::zeros;
        StageWork {
            nx: b.nx,
            nu: b.nu,
            w: v(nw),
            pi: v(nn),
            tl: v(m),
            th: v(m),
            ll: v(m),
            lh: v(m),
            onl: v(m),
            onh: v(m),
            rw: v(nw),
            re: v(nn),
            rl: v(m),
            rh: v(m),
            rcl: v(m),
            rch: v(m),
            dw: v(nw),
            dpi: v(nn),
            dtl: v(m),
            dth: v(m),
            dll: v(m),
            dlh: v(m),
            m: DMatrix::zeros(nw, nw),
            p: DMatrix::zeros(b.nx, b.nx),
            pv: v(b.nx),
            l: v(nw),
            gw: v(m),
            sig: v(m),
            rho: v(m),
            pba: DMatrix::zeros(nn, nw),
            tmp: v(nn),
            saved_r: [v(nw), v(nn), v(m), v(m), v(m), v(m)],
            saved_d: [v(nw), v(nn), v(m), v(m), v(m), v(m)],
        }
    }
}

/// ∞-norms of the residuals and the mean complementarity of an iterate.
#[derive(Debug, Clone, Copy, Default)]
struct Residuals {
    stationarity: f64,
    dynamics: f64,
    inequality: f64,
    mu: f64,
}

/// The structured interior point solver: a workspace for one QP structure (the stage
/// dimensions and the number of rows with a finite bound), reused across solves without
/// allocation. With the fallback on (the default), a solve the method does not finish
/// cleanly goes to clarabel, which alone reports infeasibility.
#[derive(Debug, Clone)]
pub struct RiccatiIpm {
    settings: IpmSettings,
    shape: Vec<(usize, usize, usize)>,
    work: Vec<StageWork>,
    solution: OcpQpSolution,
}

/// Right-looking Cholesky of the first `np` pivots of the symmetric `m` (lower triangle
/// read and written): afterwards columns 0..np hold L, the trailing block the Schur
/// complement. False on a pivot that is not positive. Written out because nalgebra's
/// `Cholesky` neither stops after `np` pivots nor factorises in place. Generic over the
/// storage: the fixed-size kernels of `qp::staged_ipm` share it.
pub(crate) fn partial_cholesky<D: Dim, S: StorageMut<f64, D, D>>(
    m: &mut Matrix<f64, D, D, S>,
    np: usize,
) -> bool {
    let n = m.nrows();
    for j in 0..np {
        let piv = m[(j, j)];
        if !(piv > 0.0 && piv.is_finite()) {
            return false;
        }
        let d = piv.sqrt();
        m[(j, j)] = d;
        for i in j + 1..n {
            m[(i, j)] /= d;
        }
        for c in j + 1..n {
            let mcj = m[(c, j)];
            for i in c..n {
                m[(i, c)] -= m[(i, j)] * mcj;
            }
        }
    }
    true
}

/// v[0..np] ← L⁻¹ v[0..np] with L the leading np×np lower factor of `m`.
pub(crate) fn forward_solve<D: Dim, S: Storage<f64, D, D>, T: StorageMut<f64, D>>(
    m: &Matrix<f64, D, D, S>,
    np: usize,
    v: &mut Matrix<f64, D, U1, T>,
) {
    for i in 0..np {
        let mut s = v[i];
        for j in 0..i {
            s -= m[(i, j)] * v[j];
        }
        v[i] = s / m[(i, i)];
    }
}

/// v[0..np] ← L⁻ᵀ v[0..np].
pub(crate) fn backward_solve<D: Dim, S: Storage<f64, D, D>, T: StorageMut<f64, D>>(
    m: &Matrix<f64, D, D, S>,
    np: usize,
    v: &mut Matrix<f64, D, U1, T>,
) {
    for i in (0..np).rev() {
        let mut s = v[i];
        for j in i + 1..np {
            s -= m[(j, i)] * v[j];
        }
        v[i] = s / m[(i, i)];
    }
}

/// One side (lower or upper) of a stage's rows: slacks, multipliers, their steps and
/// which rows have it.
pub(crate) struct Side<'a> {
    t: &'a [f64],
    dt: &'a [f64],
    l: &'a [f64],
    dl: &'a [f64],
    on: &'a [f64],
}

impl<'a> Side<'a> {
    pub(crate) fn of<S: Storage<f64, D> + IsContiguous, D: Dim>(
        t: &'a Matrix<f64, D, U1, S>,
        dt: &'a Matrix<f64, D, U1, S>,
        l: &'a Matrix<f64, D, U1, S>,
        dl: &'a Matrix<f64, D, U1, S>,
        on: &'a Matrix<f64, D, U1, S>,
    ) -> Side<'a> {
        let s = |v: &'a Matrix<f64, D, U1, S>| v.as_slice();
        Side {
            t: s(t),
            dt: s(dt),
            l: s(l),
            dl: s(dl),
            on: s(on),
        }
    }

    /// (Σ (t + α dt)(λ + α dλ), rows) over the rows that have this side: the
    /// complementarity after the affine step α.
    pub(crate) fn after(&self, alpha: f64) -> (f64, f64) {
        (0..self.t.len()).fold((0.0, 0.0), |(c, n), i| {
            let p = (self.t[i] + alpha * self.dt[i]) * (self.l[i] + alpha * self.dl[i]);
            (c + p * self.on[i], n + self.on[i])
        })
    }
}

pub(crate) fn add(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    (a.0 + b.0, a.1 + b.1)
}

/// Mehrotra's centring σ = (μ_aff / μ)³ from the complementarity after the affine step.
pub(crate) fn centring(comp: f64, sides: f64, mu: f64) -> f64 {
    let mu_aff = if sides > 0.0 { comp / sides } else { 0.0 };
    if mu > 0.0 {
        (mu_aff / mu).clamp(0.0, 1.0).powi(3)
    } else {
        0.0
    }
}

/// Largest α ≤ 1 with v + α dv ≥ 0 on the rows `on`.
fn max_step(v: &DVector<f64>, dv: &DVector<f64>, on: &DVector<f64>, alpha: f64) -> f64 {
    let mut a = alpha;
    for i in 0..v.len() {
        if on[i] > 0.0 && dv[i] < 0.0 {
            a = a.min(-v[i] / dv[i]);
        }
    }
    a
}

impl RiccatiIpm {
    /// A solver with its workspace for the structure of `qp`.
    pub fn new(qp: &OcpQp, settings: IpmSettings) -> RiccatiIpm {
        RiccatiIpm {
            settings,
            shape: qp.shape(),
            work: qp.blocks().iter().map(StageWork::new).collect(),
            solution: OcpQpSolution::zeros(qp),
        }
    }

    /// The settings.
    pub fn settings(&self) -> &IpmSettings {
        &self.settings
    }

    /// The last solve's solution.
    pub fn solution(&self) -> &OcpQpSolution {
        &self.solution
    }

    /// Solves `qp` (of the structure the solver was built for) from a cold start: w = 0,
    /// π = 0, slacks max(residual, 1), multipliers 1.
    pub fn solve(&mut self, qp: &OcpQp) -> Result<Status, super::OcpQpError> {
        self.check(qp)?;
        self.cold_start(qp);
        Ok(self.run(qp))
    }

    /// Solves `qp` starting from `start` (a previous solution of the same structure, e.g.
    /// the last sample's, shifted or not): its primal and dynamics multipliers, slacks and
    /// inequality multipliers pushed at least the warm-start margin into the cone.
    pub fn solve_warm(
        &mut self,
        qp: &OcpQp,
        start: &OcpQpSolution,
    ) -> Result<Status, super::OcpQpError> {
        self.check(qp)?;
        if !start.matches(qp) {
            return Err(super::OcpQpError::StructureMismatch);
        }
        self.warm_start(qp, start);
        Ok(self.run(qp))
    }

    fn check(&self, qp: &OcpQp) -> Result<(), super::OcpQpError> {
        let same = qp.blocks().len() == self.shape.len()
            && qp
                .blocks()
                .iter()
                .zip(&self.shape)
                .all(|(b, &(nx, nu, m))| (b.nx, b.nu, b.lo.len()) == (nx, nu, m));
        if same {
            Ok(())
        } else {
            Err(super::OcpQpError::StructureMismatch)
        }
    }

    fn set_sides(&mut self, qp: &OcpQp) {
        for (ws, b) in self.work.iter_mut().zip(qp.blocks()) {
            for i in 0..b.lo.len() {
                ws.onl[i] = f64::from(u8::from(b.lo[i].is_finite()));
                ws.onh[i] = f64::from(u8::from(b.hi[i].is_finite()));
            }
        }
    }

    fn cold_start(&mut self, qp: &OcpQp) {
        self.set_sides(qp);
        for (ws, b) in self.work.iter_mut().zip(qp.blocks()) {
            ws.w.fill(0.0);
            ws.pi.fill(0.0);
            ws.gw.gemv(1.0, &b.rows, &ws.w, 0.0);
            for i in 0..b.lo.len() {
                ws.tl[i] = if ws.onl[i] > 0.0 {
                    (ws.gw[i] - b.lo[i]).max(1.0)
                } else {
                    1.0
                };
                ws.th[i] = if ws.onh[i] > 0.0 {
                    (b.hi[i] - ws.gw[i]).max(1.0)
                } else {
                    1.0
                };
                ws.ll[i] = ws.onl[i];
                ws.lh[i] = ws.onh[i];
            }
        }
    }

    fn warm_start(&mut self, qp: &OcpQp, start: &OcpQpSolution) {
        self.set_sides(qp);
        let margin = self.settings.warm_start_margin;
        for (k, (ws, b)) in self.work.iter_mut().zip(qp.blocks()).enumerate() {
            ws.w.rows_mut(0, b.nu).copy_from(&start.u[k]);
            ws.w.rows_mut(b.nu, b.nx).copy_from(&start.x[k]);
            if k + 1 < start.x.len() {
                ws.pi.copy_from(&start.pi[k]);
            }
            ws.gw.gemv(1.0, &b.rows, &ws.w, 0.0);
            for (i, src) in b.source.iter().enumerate() {
                let lam = match *src {
                    super::problem::RowSource::Control(j) => start.lam_u[k][j],
                    super::problem::RowSource::State(j) => start.lam_x[k][j],
                    super::problem::RowSource::General(j) => start.lam_g[k][j],
                };
                ws.tl[i] = (ws.gw[i] - b.lo[i]).max(margin).min(1e6);
                ws.th[i] = (b.hi[i] - ws.gw[i]).max(margin).min(1e6);
                ws.ll[i] = ws.onl[i] * lam.max(margin);
                ws.lh[i] = ws.onh[i] * (-lam).max(margin);
                if ws.onl[i] == 0.0 {
                    ws.tl[i] = 1.0;
                }
                if ws.onh[i] == 0.0 {
                    ws.th[i] = 1.0;
                }
            }
        }
    }

    /// The iterations: residuals, termination test, predictor, corrector, step.
    fn run(&mut self, qp: &OcpQp) -> Status {
        let s = self.settings;
        let mut status = Status::MaxIterations;
        let mut iterations = 0;
        let (mut best, mut since_best) = (f64::INFINITY, 0);
        for it in 0..=s.max_iterations {
            let res = self.residuals(qp);
            if self.converged(&res) && self.verified(qp) {
                status = Status::Solved;
                iterations = it;
                break;
            }
            if it == s.max_iterations {
                iterations = it;
                break;
            }
            let worst = res
                .stationarity
                .max(res.dynamics)
                .max(res.inequality)
                .max(res.mu);
            if worst < 0.9 * best {
                (best, since_best) = (worst, 0);
            } else {
                since_best += 1;
            }
            if !worst.is_finite() || self.diverged() || since_best >= STALL_ITERATIONS {
                status = Status::NumericalError;
                iterations = it;
                break;
            }
            if !self.iterate(qp, res.mu) {
                status = Status::NumericalError;
                iterations = it + 1;
                break;
            }
        }
        self.finish(qp, status, iterations);
        if status != Status::Solved && s.fallback {
            let riccati_iterations = self.solution.iterations;
            self.solution = super::clarabel_qp::solve_with_clarabel(qp, s.clarabel_tolerance, 200);
            self.solution.iterations += riccati_iterations;
        }
        self.solution.status
    }

    fn converged(&self, r: &Residuals) -> bool {
        let s = &self.settings;
        r.stationarity <= s.tol_stationarity
            && r.dynamics <= s.tol_feasibility
            && r.inequality <= s.tol_feasibility
            && r.mu <= s.tol_complementarity
    }

    /// The point itself (not the slacks) satisfies the bounds, and the net multiplier
    /// λ = λ_l − λ_h of each row, the one stationarity and the solution use, times the
    /// distance to the bound it belongs to is within tolerance: with stationarity and the
    /// dynamics (tested before) these are the QP's KKT conditions. (Per side, λ_l and λ_h
    /// of a row with lb = ub both grow like μ/t; only their difference is meaningful.)
    fn verified(&self, qp: &OcpQp) -> bool {
        let s = &self.settings;
        self.work.iter().zip(qp.blocks()).all(|(ws, b)| {
            (0..b.lo.len()).all(|i| {
                let below = if ws.onl[i] > 0.0 {
                    ws.gw[i] - b.lo[i]
                } else {
                    0.0
                };
                let above = if ws.onh[i] > 0.0 {
                    b.hi[i] - ws.gw[i]
                } else {
                    0.0
                };
                let lam = ws.ll[i] - ws.lh[i];
                let gap = if lam > 0.0 { lam * below } else { -lam * above };
                below >= -s.tol_feasibility
                    && above >= -s.tol_feasibility
                    && gap <= s.tol_complementarity
            })
        })
    }

    fn diverged(&self) -> bool {
        self.work.iter().any(|ws| {
            ws.w.amax() > DIVERGENCE || ws.ll.amax() > DIVERGENCE || ws.lh.amax() > DIVERGENCE
        })
    }

    /// Residuals of the KKT system at the iterate (Rao et al. 1998, eq. 12).
    fn residuals(&mut self, qp: &OcpQp) -> Residuals {
        let mut r = Residuals::default();
        let mut comp = 0.0;
        let mut sides = 0.0;
        let n = self.work.len();
        for k in 0..n {
            let (head, tail) = self.work.split_at_mut(k + 1);
            let ws = &mut head[k];
            let b = &qp.blocks()[k];
            // rw = H w + h + [B A]ᵀπ_k − [0; π_{k−1}] − Gᵀ(λ_l − λ_h).
            ws.rw.copy_from(&b.g);
            ws.rw.gemv(1.0, &b.h, &ws.w, 1.0);
            ws.rw.gemv_tr(1.0, &b.ba, &ws.pi, 1.0);
            ws.rho.copy_from(&ws.ll);
            ws.rho -= &ws.lh;
            ws.rw.gemv_tr(-1.0, &b.rows, &ws.rho, 1.0);
            if let Some(next) = tail.first() {
                // re = [B A] w + b − x_{k+1}.
                ws.re.copy_from(&b.b_off);
                ws.re.gemv(1.0, &b.ba, &ws.w, 1.0);
                ws.re -= next.w.rows(next.nu, next.nx);
                r.dynamics = r.dynamics.max(ws.re.amax());
            }
            ws.gw.gemv(1.0, &b.rows, &ws.w, 0.0);
            for i in 0..b.lo.len() {
                // Infinite sides by branch: 0·∞ would be NaN.
                ws.rl[i] = if ws.onl[i] > 0.0 {
                    ws.gw[i] - b.lo[i] - ws.tl[i]
                } else {
                    0.0
                };
                ws.rh[i] = if ws.onh[i] > 0.0 {
                    b.hi[i] - ws.gw[i] - ws.th[i]
                } else {
                    0.0
                };
                comp += ws.tl[i] * ws.ll[i] + ws.th[i] * ws.lh[i];
                sides += ws.onl[i] + ws.onh[i];
                r.inequality = r.inequality.max(ws.rl[i].abs()).max(ws.rh[i].abs());
            }
        }
        for k in 1..n {
            let (head, tail) = self.work.split_at_mut(k);
            let ws = &mut tail[0];
            let nu = ws.nu;
            let mut x_part = ws.rw.rows_mut(nu, ws.nx);
            x_part -= &head[k - 1].pi;
        }
        r.stationarity = self.work.iter().map(|ws| ws.rw.amax()).fold(0.0, f64::max);
        r.mu = if sides > 0.0 { comp / sides } else { 0.0 };
        r
    }

    /// One predictor–corrector step; false if the factorisation failed.
    fn iterate(&mut self, qp: &OcpQp, mu: f64) -> bool {
        if !self.factorise(qp) {
            return false;
        }
        // Predictor (affine scaling): complementarity target 0.
        for ws in &mut self.work {
            for i in 0..ws.tl.len() {
                ws.rcl[i] = ws.onl[i] * ws.tl[i] * ws.ll[i];
                ws.rch[i] = ws.onh[i] * ws.th[i] * ws.lh[i];
            }
        }
        self.step_direction(qp);
        let alpha_aff = self.step_length(1.0);
        let (comp, sides) = self.work.iter().fold((0.0, 0.0), |acc, ws| {
            let lower = Side::of(&ws.tl, &ws.dtl, &ws.ll, &ws.dll, &ws.onl);
            let upper = Side::of(&ws.th, &ws.dth, &ws.lh, &ws.dlh, &ws.onh);
            add(add(acc, lower.after(alpha_aff)), upper.after(alpha_aff))
        });
        let sigma = centring(comp, sides, mu);
        // Corrector: centring σμ and Mehrotra's second-order term Δt_aff∘Δλ_aff. The
        // centring target stays above a tenth of the complementarity tolerance: every
        // product t_i·λ_i then approaches that target together (the verification is per
        // row), and the Newton matrix is not driven to the condition of μ → 0.
        let target = (sigma * mu).max(MU_FLOOR * self.settings.tol_complementarity);
        for ws in &mut self.work {
            for i in 0..ws.tl.len() {
                ws.rcl[i] = ws.onl[i] * (ws.tl[i] * ws.ll[i] + ws.dtl[i] * ws.dll[i] - target);
                ws.rch[i] = ws.onh[i] * (ws.th[i] * ws.lh[i] + ws.dth[i] * ws.dlh[i] - target);
            }
        }
        self.step_direction(qp);
        for _ in 0..REFINEMENT_STEPS {
            if self.newton_error(qp) <= 0.1 * self.settings.tol_stationarity {
                break;
            }
            self.refine(qp);
        }
        let alpha = (self.settings.step_fraction
            * self.step_length(1.0 / self.settings.step_fraction))
        .min(1.0);
        self.take_step(alpha);
        true
    }

    /// e = H Δw + [B A]ᵀΔπ_k − [0; Δπ_{k−1}] − Gᵀ(Δλ_l − Δλ_h) + r_w, the error of the
    /// step in the stationarity rows of the unreduced, unregularised Newton system, into
    /// `tmp`-free storage `saved_r[0]`; the other rows hold by construction of the step.
    /// Returns its ∞-norm.
    fn newton_error(&mut self, qp: &OcpQp) -> f64 {
        let n = self.work.len();
        let mut worst = 0.0f64;
        for k in 0..n {
            let (head, tail) = self.work.split_at_mut(k);
            let ws = &mut tail[0];
            let b = &qp.blocks()[k];
            let e = &mut ws.saved_r[0];
            e.copy_from(&ws.rw);
            e.gemv(1.0, &b.h, &ws.dw, 1.0);
            e.gemv_tr(1.0, &b.ba, &ws.dpi, 1.0);
            ws.rho.copy_from(&ws.dll);
            ws.rho -= &ws.dlh;
            e.gemv_tr(-1.0, &b.rows, &ws.rho, 1.0);
            if let Some(prev) = head.last() {
                let mut x_part = e.rows_mut(b.nu, b.nx);
                x_part -= &prev.dpi;
            }
            worst = worst.max(e.amax());
        }
        worst
    }

    /// One step of iterative refinement: solves K c = −e for the error e of
    /// [`Self::newton_error`] with the same factors and adds c to the step.
    fn refine(&mut self, qp: &OcpQp) {
        for ws in &mut self.work {
            // saved_r[0] holds e; park the right-hand side and the step.
            std::mem::swap(&mut ws.rw, &mut ws.saved_r[0]);
            std::mem::swap(&mut ws.re, &mut ws.saved_r[1]);
            std::mem::swap(&mut ws.rl, &mut ws.saved_r[2]);
            std::mem::swap(&mut ws.rh, &mut ws.saved_r[3]);
            std::mem::swap(&mut ws.rcl, &mut ws.saved_r[4]);
            std::mem::swap(&mut ws.rch, &mut ws.saved_r[5]);
            for v in [&mut ws.re, &mut ws.rl, &mut ws.rh, &mut ws.rcl, &mut ws.rch] {
                v.fill(0.0);
            }
            std::mem::swap(&mut ws.dw, &mut ws.saved_d[0]);
            std::mem::swap(&mut ws.dpi, &mut ws.saved_d[1]);
            std::mem::swap(&mut ws.dtl, &mut ws.saved_d[2]);
            std::mem::swap(&mut ws.dth, &mut ws.saved_d[3]);
            std::mem::swap(&mut ws.dll, &mut ws.saved_d[4]);
            std::mem::swap(&mut ws.dlh, &mut ws.saved_d[5]);
        }
        self.step_direction(qp);
        for ws in &mut self.work {
            std::mem::swap(&mut ws.rw, &mut ws.saved_r[0]);
            std::mem::swap(&mut ws.re, &mut ws.saved_r[1]);
            std::mem::swap(&mut ws.rl, &mut ws.saved_r[2]);
            std::mem::swap(&mut ws.rh, &mut ws.saved_r[3]);
            std::mem::swap(&mut ws.rcl, &mut ws.saved_r[4]);
            std::mem::swap(&mut ws.rch, &mut ws.saved_r[5]);
            ws.dw += &ws.saved_d[0];
            ws.dpi += &ws.saved_d[1];
            ws.dtl += &ws.saved_d[2];
            ws.dth += &ws.saved_d[3];
            ws.dll += &ws.saved_d[4];
            ws.dlh += &ws.saved_d[5];
        }
    }

    fn step_length(&self, cap: f64) -> f64 {
        self.work.iter().fold(cap, |a, ws| {
            let a = max_step(&ws.tl, &ws.dtl, &ws.onl, a);
            let a = max_step(&ws.th, &ws.dth, &ws.onh, a);
            let a = max_step(&ws.ll, &ws.dll, &ws.onl, a);
            max_step(&ws.lh, &ws.dlh, &ws.onh, a)
        })
    }

    fn take_step(&mut self, alpha: f64) {
        for ws in &mut self.work {
            ws.w.axpy(alpha, &ws.dw, 1.0);
            ws.pi.axpy(alpha, &ws.dpi, 1.0);
            ws.tl.axpy(alpha, &ws.dtl, 1.0);
            ws.th.axpy(alpha, &ws.dth, 1.0);
            ws.ll.axpy(alpha, &ws.dll, 1.0);
            ws.lh.axpy(alpha, &ws.dlh, 1.0);
        }
    }

    /// Backward Riccati factorisation of the Newton matrix: M_k = H_k + reg·I +
    /// G_kᵀΣ_kG_k + [B A]ᵀP_{k+1}[B A], its first nu_k pivots (all on stage 0), P_k the
    /// Schur complement (Frison 2016, Alg. 3).
    fn factorise(&mut self, qp: &OcpQp) -> bool {
        let reg = self.settings.regularization;
        let n = self.work.len();
        for k in (0..n).rev() {
            let (head, tail) = self.work.split_at_mut(k + 1);
            let ws = &mut head[k];
            let b = &qp.blocks()[k];
            let nw = b.nw();
            for i in 0..b.lo.len() {
                ws.sig[i] = ws.onl[i] * ws.ll[i] / ws.tl[i] + ws.onh[i] * ws.lh[i] / ws.th[i];
            }
            ws.m.copy_from(&b.h);
            for i in 0..nw {
                ws.m[(i, i)] += reg;
            }
            add_weighted_gram(&mut ws.m, &b.rows, &ws.sig);
            if let Some(next) = tail.first() {
                ws.pba.gemm(1.0, &next.p, &b.ba, 0.0);
                ws.m.gemm_tr(1.0, &b.ba, &ws.pba, 1.0);
            }
            let np = if k == 0 { nw } else { b.nu };
            if !partial_cholesky(&mut ws.m, np) {
                return false;
            }
            for c in 0..b.nx {
                for r in c..b.nx {
                    let v = ws.m[(b.nu + r, b.nu + c)];
                    ws.p[(r, c)] = v;
                    ws.p[(c, r)] = v;
                }
            }
        }
        true
    }

    /// Solves the Newton system for the current complementarity right-hand sides
    /// (rcl, rch) with the factors of [`Self::factorise`]: backward vector pass, forward
    /// substitution, then the slacks and multipliers.
    fn step_direction(&mut self, qp: &OcpQp) {
        let n = self.work.len();
        for k in (0..n).rev() {
            let (head, tail) = self.work.split_at_mut(k + 1);
            let ws = &mut head[k];
            let b = &qp.blocks()[k];
            // ρ = T_l⁻¹(r_cl + Λ_l r_l) − T_h⁻¹(r_ch + Λ_h r_h); gradient r_w + Gᵀρ.
            for i in 0..b.lo.len() {
                ws.rho[i] = ws.onl[i] * (ws.rcl[i] + ws.ll[i] * ws.rl[i]) / ws.tl[i]
                    - ws.onh[i] * (ws.rch[i] + ws.lh[i] * ws.rh[i]) / ws.th[i];
            }
            ws.l.copy_from(&ws.rw);
            ws.l.gemv_tr(1.0, &b.rows, &ws.rho, 1.0);
            if let Some(next) = tail.first() {
                // + [B A]ᵀ(P_{k+1} r_e + p_{k+1}).
                ws.tmp.copy_from(&next.pv);
                ws.tmp.gemv(1.0, &next.p, &ws.re, 1.0);
                ws.l.gemv_tr(1.0, &b.ba, &ws.tmp, 1.0);
            }
            let np = if k == 0 { b.nw() } else { b.nu };
            forward_solve(&ws.m, np, &mut ws.l);
            // p_k = m_x − L_xu l_u.
            for r in 0..b.nx {
                let mut v = ws.l[b.nu + r];
                for j in 0..b.nu {
                    v -= ws.m[(b.nu + r, j)] * ws.l[j];
                }
                ws.pv[r] = v;
            }
        }
        for k in 0..n {
            let (head, tail) = self.work.split_at_mut(k + 1);
            let ws = &mut head[k];
            let b = &qp.blocks()[k];
            if k == 0 {
                // Lᵀ Δw_0 = −l over all pivots.
                ws.dw.copy_from(&ws.l);
                ws.dw.neg_mut();
                backward_solve(&ws.m, b.nw(), &mut ws.dw);
            } else {
                // L_uuᵀ Δu = −(l_u + L_xuᵀ Δx); Δx set by the previous stage.
                for j in 0..b.nu {
                    let mut v = -ws.l[j];
                    for r in 0..b.nx {
                        v -= ws.m[(b.nu + r, j)] * ws.dw[b.nu + r];
                    }
                    ws.dw[j] = v;
                }
                backward_solve(&ws.m, b.nu, &mut ws.dw);
            }
            if let Some(next) = tail.first_mut() {
                // Δx_{k+1} = [B A]Δw + r_e; Δπ_k = P_{k+1}Δx_{k+1} + p_{k+1}.
                let mut dx = next.dw.rows_mut(next.nu, next.nx);
                dx.copy_from(&ws.re);
                dx.gemv(1.0, &b.ba, &ws.dw, 1.0);
                ws.dpi.copy_from(&next.pv);
                ws.dpi
                    .gemv(1.0, &next.p, &next.dw.rows(next.nu, next.nx), 1.0);
            }
            ws.gw.gemv(1.0, &b.rows, &ws.dw, 0.0);
            for i in 0..b.lo.len() {
                ws.dtl[i] = ws.onl[i] * (ws.gw[i] + ws.rl[i]);
                ws.dth[i] = ws.onh[i] * (ws.rh[i] - ws.gw[i]);
                ws.dll[i] = -ws.onl[i] * (ws.rcl[i] + ws.ll[i] * ws.dtl[i]) / ws.tl[i];
                ws.dlh[i] = -ws.onh[i] * (ws.rch[i] + ws.lh[i] * ws.dth[i]) / ws.th[i];
            }
        }
    }

    /// Copies the iterate into the solution (multipliers per bound and row).
    fn finish(&mut self, qp: &OcpQp, status: Status, iterations: u32) {
        let sol = &mut self.solution;
        for (k, (ws, b)) in self.work.iter().zip(qp.blocks()).enumerate() {
            sol.u[k].copy_from(&ws.w.rows(0, b.nu));
            sol.x[k].copy_from(&ws.w.rows(b.nu, b.nx));
            if k < sol.pi.len() {
                sol.pi[k].copy_from(&ws.pi);
            }
            sol.lam_x[k].fill(0.0);
            sol.lam_u[k].fill(0.0);
            sol.lam_g[k].fill(0.0);
            for (i, src) in b.source.iter().enumerate() {
                let lam = ws.ll[i] - ws.lh[i];
                match *src {
                    super::problem::RowSource::Control(j) => sol.lam_u[k][j] = lam,
                    super::problem::RowSource::State(j) => sol.lam_x[k][j] = lam,
                    super::problem::RowSource::General(j) => sol.lam_g[k][j] = lam,
                }
            }
        }
        sol.status = status;
        sol.solved_by = SolvedBy::Riccati;
        sol.iterations = iterations;
        sol.objective = qp.objective(&sol.x, &sol.u);
    }
}

/// m += Gᵀ diag(σ) G (lower triangle and upper: the whole symmetric block).
fn add_weighted_gram(m: &mut DMatrix<f64>, g: &DMatrix<f64>, sig: &DVector<f64>) {
    let nw = m.nrows();
    for i in 0..g.nrows() {
        let s = sig[i];
        if s == 0.0 {
            continue;
        }
        for c in 0..nw {
            let gc = g[(i, c)] * s;
            if gc == 0.0 {
                continue;
            }
            for r in 0..nw {
                m[(r, c)] += g[(i, r)] * gc;
            }
        }
    }
}
