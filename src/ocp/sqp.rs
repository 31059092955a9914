//! Sequential quadratic programming with an l1 trust region (Sl1QP, Fletcher), each
//! subproblem a sparse convex QP solved by clarabel.
//!
//! The NLP is min g'z s.t. c_E(z) = 0, c_I(z) <= 0, lb <= z <= ub, in scaled variables.
//! Each iteration solves the elastic QP
//!   min g'd + ½ d'H d + ν (Σ p + Σ n + Σ t)
//!   s.t. c_E + J_E d = p - n, c_I + J_I d <= t, p, n, t >= 0,
//!        max(lb - z, -Δ) <= d <= min(ub - z, Δ),
//! which is always feasible, so that an infeasible linearisation, or an infeasible NLP,
//! shows up as elastic slack instead of a failed QP. H is the Hessian of the Lagrangian
//! (from the problem, convexified) plus a proximal term; steps are accepted on the l1
//! merit g'z + ν‖violation‖₁ by the ratio of actual to predicted reduction.
//! The QP's sparsity is fixed: clarabel is set up once and then only updated.
//!
//! While the linearisation stays consistent the QP is solved in its plain form (no
//! slack, half the size), and first by the active-set prediction of
//! [`super::active_set`]: the previous QP's active set, one LDL solve, accepted only when
//! it passes the full QP's KKT tests. Second-order corrections share their QP's matrix and
//! the last iterations share their active set, so on min-time-charge (j = 3) 11 of 13 QPs
//! take that path and 2 go to clarabel.

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::active_set::ActiveSetQp;

/// The nonlinear program, evaluated in place (no allocation once warmed up).
pub trait Nlp {
    fn n(&self) -> usize;
    fn m_eq(&self) -> usize;
    fn m_ineq(&self) -> usize;
    fn bounds(&self) -> (&[f64], &[f64]);
    /// Gradient of the (linear) objective.
    fn gradient(&self) -> &[f64];
    /// Constraint values c = (c_E, c_I) and the Jacobian as (row, col, value) triplets in
    /// an order that never changes between calls. Rows of c_I follow those of c_E.
    fn eval(&self, z: &[f64], c: &mut [f64], jac: &mut Vec<(usize, usize, f64)>);
    /// Hessian of the Lagrangian Σ y_i ∇²c_i(z) as upper-triangle triplets with a fixed
    /// pattern, already convexified (positive semidefinite). Default: none.
    fn hessian(&self, _z: &[f64], _y: &[f64], _hess: &mut Vec<(usize, usize, f64)>) {}
    /// Name of constraint row `i`, for an infeasibility report.
    fn describe_row(&self, i: usize, z: &[f64]) -> String;
}

/// Settings of the SQP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SqpSettings {
    pub max_iterations: usize,
    /// Constraint violation tolerance (scaled units, ∞-norm).
    pub tol_feasibility: f64,
    /// Stationarity (KKT) tolerance, relative to 1 + ‖g‖∞.
    pub tol_stationarity: f64,
    /// ∞-norm radius of the first step, in scaled variables (0.175 of each scale: 0.25
    /// made the first step of min-time-charge fail and the second repeat it at 0.7 × 0.25;
    /// results/performance.md has the comparison over all built-in problems).
    pub initial_trust_radius: f64,
    pub curvature: Curvature,
    /// Try the previous QP's active set (one LDL solve, certified by the KKT tests)
    /// before clarabel on plain QPs; only with [`Curvature::Linear`].
    pub active_set_prediction: bool,
}

/// The curvature of the QP model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Curvature {
    /// Sequential linear programming with a trust region (plus a tiny proximal term):
    /// the QP has no Lagrangian curvature. Converges in a few iterations when the
    /// optimum is a vertex of the linearised constraints, which is the bang-bang or
    /// constraint-bound structure of clutch engagements (min-dissipation, max-recovery).
    Linear,
    /// The exact Lagrangian Hessian, each shooting block projected onto the PSD cone.
    /// Keeps curvature where the optimum lies inside a face. On the built-in problems
    /// it converged on no combination that `Linear` missed, and crawled (stationarity
    /// stuck near 1e-4 for 100 iterations) on min-dissipation, because the block
    /// projection over-estimates the curvature: kept as an option, not the default.
    Convexified,
}

impl Default for SqpSettings {
    fn default() -> Self {
        SqpSettings {
            max_iterations: 100,
            tol_feasibility: 1e-8,
            tol_stationarity: 1e-6,
            initial_trust_radius: 0.175,
            curvature: Curvature::Linear,
            active_set_prediction: true,
        }
    }
}

/// How the SQP ended.
#[derive(Debug, Clone, PartialEq)]
pub enum SqpStatus {
    /// Feasible and KKT-stationary to the tolerances.
    Solved,
    MaxIterations,
    /// The violation could not be driven to zero: the elastic QP settles at a minimum of
    /// the violation. Carries the row that is violated most.
    Infeasible(String),
    /// The QP solver failed (its status is passed on).
    NumericalError(String),
}

/// Where the time went (also the per-combination timing of `solve --json`).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct SqpTiming {
    /// Constraint values and exact Jacobians (the RK4 sensitivities).
    pub evaluation_s: f64,
    pub qp_assembly_s: f64,
    /// QP time, clarabel and the active-set prediction together.
    pub qp_solve_s: f64,
    /// Of `qp_solve_s`, the time in the active-set prediction (failed attempts included).
    pub qp_active_set_s: f64,
    /// Interior-point iterations of clarabel, over all QPs.
    pub qp_iterations: u32,
    /// QPs solved (second-order corrections and plain-QP attempts included).
    pub qp_solves: u32,
    /// Of those, in the plain form (no elastic slack).
    pub qp_plain_solves: u32,
    /// Of the plain ones, solved by the active-set prediction (one LDL solve, no
    /// interior-point run).
    pub qp_active_set_solves: u32,
}

impl SqpTiming {
    /// Adds another run's time (a fallback solve).
    pub fn add(&mut self, o: &SqpTiming) {
        self.evaluation_s += o.evaluation_s;
        self.qp_assembly_s += o.qp_assembly_s;
        self.qp_solve_s += o.qp_solve_s;
        self.qp_active_set_s += o.qp_active_set_s;
        self.qp_iterations += o.qp_iterations;
        self.qp_solves += o.qp_solves;
        self.qp_plain_solves += o.qp_plain_solves;
        self.qp_active_set_solves += o.qp_active_set_solves;
    }
}

/// The result of a solve.
#[derive(Debug, Clone, PartialEq)]
pub struct SqpResult {
    pub z: Vec<f64>,
    pub status: SqpStatus,
    pub iterations: usize,
    pub objective: f64,
    pub constraint_violation: f64,
    pub stationarity: f64,
    /// Multipliers of the constraint rows (c_E then c_I).
    pub multipliers: Vec<f64>,
    pub timing: SqpTiming,
}

/// Maps triplets into a fixed CSC pattern: built once, then values are scattered.
pub(super) struct CscPattern {
    pub(super) colptr: Vec<usize>,
    pub(super) rowval: Vec<usize>,
    /// Position in nzval of each triplet slot.
    slot: Vec<usize>,
    pub(super) nnz: usize,
}

impl CscPattern {
    pub(super) fn new(m: usize, n: usize, entries: &[(usize, usize)]) -> CscPattern {
        let mut order: Vec<usize> = (0..entries.len()).collect();
        order.sort_by_key(|&k| (entries[k].1, entries[k].0));
        let mut colptr = vec![0usize; n + 1];
        let mut rowval = Vec::with_capacity(entries.len());
        let mut slot = vec![0usize; entries.len()];
        let mut last: Option<(usize, usize)> = None;
        for &k in &order {
            let (r, c) = entries[k];
            debug_assert!(r < m && c < n);
            if last != Some((r, c)) {
                rowval.push(r);
                colptr[c + 1] += 1;
                last = Some((r, c));
            }
            slot[k] = rowval.len() - 1;
        }
        for c in 0..n {
            colptr[c + 1] += colptr[c];
        }
        let nnz = rowval.len();
        CscPattern {
            colptr,
            rowval,
            slot,
            nnz,
        }
    }
    pub(super) fn scatter(&self, values: impl Iterator<Item = f64>, nz: &mut [f64]) {
        nz.iter_mut().for_each(|v| *v = 0.0);
        for (k, v) in values.enumerate() {
            nz[self.slot[k]] += v;
        }
    }
}

/// The linearisation one SQP iteration's QPs share (the constraint values differ between
/// the QP and its second-order correction).
struct QpModel<'a> {
    jac: &'a [(usize, usize, f64)],
    hess: &'a [(usize, usize, f64)],
    g: &'a [f64],
    mu: f64,
    nu: f64,
    lo: &'a [f64],
    hi: &'a [f64],
}

/// The QP workspace: patterns, value buffers and the clarabel solver, reused across
/// iterations (and across solves of the same NLP structure). `elastic` adds the l1
/// slacks (always feasible); the plain form has the step only, half the size, for
/// iterations whose linearisation is consistent.
struct QpWork {
    n: usize,
    me: usize,
    mi: usize,
    elastic: bool,
    nv: usize,
    rows: usize,
    a: CscPattern,
    a_nz: Vec<f64>,
    p: CscPattern,
    p_nz: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    solver: Option<DefaultSolver<f64>>,
    cones: Vec<SupportedConeT<f64>>,
}

fn hessian_pattern(n: usize, hess: &[(usize, usize, f64)]) -> Vec<(usize, usize)> {
    // Upper triangle: Lagrangian entries plus the proximal diagonal of d (first n).
    let mut e: Vec<(usize, usize)> = hess.iter().map(|&(r, c, _)| (r.min(c), r.max(c))).collect();
    e.extend((0..n).map(|i| (i, i)));
    e
}

impl QpWork {
    fn new(
        nlp_n: usize,
        me: usize,
        mi: usize,
        jac: &[(usize, usize, f64)],
        hess: &[(usize, usize, f64)],
        elastic: bool,
    ) -> Self {
        let n = nlp_n;
        // Variables: d (n), then if elastic p (me), nn (me), t (mi).
        let n_slack = if elastic { 2 * me + mi } else { 0 };
        let nv = n + n_slack;
        // Rows: eq (me) | ineq (mi) | d <= u (n) | -d <= -l (n) | -p,-nn,-t <= 0.
        let rows = me + mi + 2 * n + n_slack;
        let mut e: Vec<(usize, usize)> = Vec::with_capacity(jac.len() + 6 * n + 4 * me + 2 * mi);
        e.extend(jac.iter().map(|&(r, c, _)| (r, c)));
        if elastic {
            for i in 0..me {
                e.push((i, n + i));
                e.push((i, n + me + i));
            }
            for i in 0..mi {
                e.push((me + i, n + 2 * me + i));
            }
        }
        let box0 = me + mi;
        for j in 0..n {
            e.push((box0 + j, j));
            e.push((box0 + n + j, j));
        }
        let s0 = box0 + 2 * n;
        for k in 0..n_slack {
            e.push((s0 + k, n + k));
        }
        let a = CscPattern::new(rows, nv, &e);
        let p = CscPattern::new(nv, nv, &hessian_pattern(n, hess));
        QpWork {
            n,
            me,
            mi,
            elastic,
            nv,
            rows,
            a_nz: vec![0.0; a.nnz],
            p_nz: vec![0.0; p.nnz],
            a,
            p,
            q: vec![0.0; nv],
            b: vec![0.0; rows],
            solver: None,
            cones: vec![
                SupportedConeT::ZeroConeT(me),
                SupportedConeT::NonnegativeConeT(rows - me),
            ],
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn fill(
        &mut self,
        jac: &[(usize, usize, f64)],
        hess: &[(usize, usize, f64)],
        c: &[f64],
        g: &[f64],
        mu: f64,
        nu: f64,
        lo: &[f64],
        hi: &[f64],
    ) {
        let (n, me, mi) = (self.n, self.me, self.mi);
        let (ne, ni) = if self.elastic { (me, mi) } else { (0, 0) };
        let vals = jac
            .iter()
            .map(|t| t.2)
            .chain((0..ne).flat_map(|_| [-1.0, 1.0]))
            .chain((0..ni).map(|_| -1.0))
            .chain((0..n).flat_map(|_| [1.0, -1.0]))
            .chain((0..(2 * ne + ni)).map(|_| -1.0));
        self.a.scatter(vals, &mut self.a_nz);
        self.p.scatter(
            hess.iter().map(|t| t.2).chain((0..n).map(|_| mu)),
            &mut self.p_nz,
        );
        self.q[..n].copy_from_slice(g);
        self.q[n..].iter_mut().for_each(|v| *v = nu);
        for i in 0..me {
            self.b[i] = -c[i];
        }
        for i in 0..mi {
            self.b[me + i] = -c[me + i];
        }
        let box0 = me + mi;
        for j in 0..n {
            self.b[box0 + j] = hi[j];
            self.b[box0 + n + j] = -lo[j];
        }
        let s0 = box0 + 2 * n;
        self.b[s0..].iter_mut().for_each(|v| *v = 0.0);
    }

    /// Fills the QP at the linearisation `model` with constraint values `c`, solves it,
    /// and books the time and the counts.
    fn run(&mut self, model: &QpModel, c: &[f64], timing: &mut SqpTiming) -> SolverStatus {
        let ta = Instant::now();
        self.fill(
            model.jac, model.hess, c, model.g, model.mu, model.nu, model.lo, model.hi,
        );
        timing.qp_assembly_s += ta.elapsed().as_secs_f64();
        let tq = Instant::now();
        let (qs, qit) = self.solve();
        timing.qp_solve_s += tq.elapsed().as_secs_f64();
        timing.qp_iterations += qit;
        timing.qp_solves += 1;
        timing.qp_plain_solves += u32::from(!self.elastic);
        qs
    }

    /// Copies the last solution's step and multipliers (eq | ineq | box rows); returns
    /// the linearised violation Σ slack (0 for the plain form).
    fn read(&self, d: &mut [f64], y: &mut [f64]) -> f64 {
        let Some(s) = self.solver.as_ref() else {
            return 0.0;
        };
        let x = &s.solution.x;
        d.copy_from_slice(&x[..self.n]);
        y.copy_from_slice(&s.solution.z[..y.len()]);
        x[self.n..].iter().map(|v| v.max(0.0)).sum()
    }

    fn solve(&mut self) -> (SolverStatus, u32) {
        if self.solver.is_none() {
            let a = CscMatrix::new(
                self.rows,
                self.nv,
                self.a.colptr.clone(),
                self.a.rowval.clone(),
                self.a_nz.clone(),
            );
            let p = CscMatrix::new(
                self.nv,
                self.nv,
                self.p.colptr.clone(),
                self.p.rowval.clone(),
                self.p_nz.clone(),
            );
            let settings = DefaultSettingsBuilder::default()
                .verbose(false)
                .presolve_enable(false)
                .input_sparse_dropzeros(false)
                .max_iter(200)
                .tol_gap_abs(QP_TOL)
                .tol_gap_rel(QP_TOL)
                .tol_feas(QP_TOL)
                // Halves the time per interior-point iteration on these well-scaled
                // QPs; the SQP checks stationarity and feasibility itself.
                .iterative_refinement_enable(false)
                .build()
                .expect("static clarabel settings are valid"); // invariant
            match DefaultSolver::new(&p, &self.q, &a, &self.b, &self.cones, settings) {
                Ok(s) => self.solver = Some(s),
                Err(_) => return (SolverStatus::NumericalError, 0),
            }
        } else if let Some(s) = self.solver.as_mut() {
            let ok = s.update_P(&self.p_nz).is_ok()
                && s.update_A(&self.a_nz).is_ok()
                && s.update_q(&self.q).is_ok()
                && s.update_b(&self.b).is_ok();
            if !ok {
                return (SolverStatus::NumericalError, 0);
            }
        }
        match self.solver.as_mut() {
            Some(s) => {
                s.solve();
                (s.solution.status, s.solution.iterations)
            }
            None => (SolverStatus::NumericalError, 0),
        }
    }
}

fn solved(s: SolverStatus) -> bool {
    matches!(s, SolverStatus::Solved | SolverStatus::AlmostSolved)
}

/// The plain QP: the active-set prediction first, clarabel when it is not certified
/// (clarabel's active set then becomes the next prediction). False when clarabel finds
/// the plain QP infeasible (or fails): the caller goes elastic.
#[allow(clippy::too_many_arguments)]
fn plain_step(
    active_set: &mut Option<ActiveSetQp>,
    plain: &mut QpWork,
    lin_id: u64,
    model: &QpModel,
    c: &[f64],
    timing: &mut SqpTiming,
    d: &mut [f64],
    y: &mut [f64],
) -> bool {
    if let Some(a) = active_set.as_mut() {
        let t = Instant::now();
        let ok = a.solve(lin_id, model.jac, model.g, model.mu, c, model.lo, model.hi);
        let spent = t.elapsed().as_secs_f64();
        timing.qp_solve_s += spent;
        timing.qp_active_set_s += spent;
        if ok {
            timing.qp_solves += 1;
            timing.qp_plain_solves += 1;
            timing.qp_active_set_solves += 1;
            d.copy_from_slice(&a.d);
            y.copy_from_slice(&a.z);
            return true;
        }
    }
    if !solved(plain.run(model, c, timing)) {
        return false;
    }
    plain.read(d, y);
    if let (Some(a), Some(s)) = (active_set.as_mut(), plain.solver.as_ref()) {
        a.learn(&s.solution.s, &s.solution.z, model.lo, model.hi);
    }
    true
}

fn violation(c: &[f64], me: usize) -> (f64, f64) {
    // (l1, ∞) norms of the violation.
    let mut l1 = 0.0;
    let mut linf = 0.0f64;
    for (i, &v) in c.iter().enumerate() {
        let x = if i < me { v.abs() } else { v.max(0.0) };
        l1 += x;
        linf = linf.max(x);
    }
    (l1, linf)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Stationarity ‖g + J'y + y_box‖∞ / (1 + ‖g‖∞) at z with multipliers y.
fn stationarity(
    g: &[f64],
    jac: &[(usize, usize, f64)],
    y: &[f64],
    y_box: &[f64],
    r: &mut [f64],
) -> f64 {
    r.copy_from_slice(g);
    for &(i, j, v) in jac {
        r[j] += v * y[i];
    }
    for j in 0..r.len() {
        r[j] += y_box[j];
    }
    let gn = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    r.iter().fold(0.0f64, |a, v| a.max(v.abs())) / (1.0 + gn)
}

/// Observer of SQP iterations (progress, logging); it cannot change the run.
pub trait SqpObserver {
    fn iteration(
        &mut self,
        _k: usize,
        _objective: f64,
        _violation: f64,
        _stationarity: f64,
        _radius: f64,
    ) {
    }
}

impl SqpObserver for () {}

/// Tolerance of every QP solution: clarabel's gap and feasibility, and the KKT tests
/// of the active-set prediction, so that both paths answer to the same accuracy.
pub(super) const QP_TOL: f64 = 1e-9;

/// A step is accepted when the merit falls by at least this share of the predicted fall.
const ACCEPT_RHO: f64 = 0.1;

/// Largest l1 penalty, relative to 1 + ‖g‖∞. Past about 1e7 clarabel misreads the
/// elastic QP (always bounded) as dual infeasible; the violation decides long before.
const NU_CAP: f64 = 1e4;

/// SQP iterations without a 0.1 % fall of the violation, at the penalty cap, after which
/// the iterate is taken as a point of local infeasibility.
const LOCAL_INFEASIBILITY_WINDOW: usize = 8;

/// Runs the SQP from `z0` (projected onto the bounds).
pub fn solve<P: Nlp>(
    nlp: &P,
    z0: &[f64],
    settings: &SqpSettings,
    observer: &mut dyn SqpObserver,
) -> SqpResult {
    let n = nlp.n();
    let me = nlp.m_eq();
    let mi = nlp.m_ineq();
    let m = me + mi;
    let (lb, ub) = nlp.bounds();
    let g = nlp.gradient();
    let mut timing = SqpTiming::default();
    let mut z: Vec<f64> = z0
        .iter()
        .zip(lb.iter().zip(ub))
        .map(|(v, (l, u))| v.clamp(*l, *u))
        .collect();
    let mut c = vec![0.0; m];
    let mut jac = Vec::new();
    let mut hess = Vec::new();
    let t0 = Instant::now();
    nlp.eval(&z, &mut c, &mut jac);
    let mut y = vec![0.0; m];
    let mut y_box = vec![0.0; n];
    if settings.curvature == Curvature::Convexified {
        // At y = 0 the values are zero; the call fixes the sparsity pattern of P. The
        // linear model keeps P diagonal (the proximal term only).
        nlp.hessian(&z, &y, &mut hess);
    }
    timing.evaluation_s += t0.elapsed().as_secs_f64();
    // Built on first need: consistent linearisations never need the slack.
    let mut elastic_work: Option<QpWork> = None;
    let mut plain = QpWork::new(n, me, mi, &jac, &hess, false);
    let mut try_plain = true;
    // The active-set prediction needs the plain QP's P = μI (no Lagrangian curvature).
    let mut active_set = (settings.active_set_prediction
        && settings.curvature == Curvature::Linear)
        .then(|| ActiveSetQp::new(n, me, mi, &jac));
    // Names the linearisation (J) the QPs of an iteration share.
    let mut lin_id: u64 = 0;
    let mut dsoc = vec![0.0; n];
    let mut ysoc = vec![0.0; m + 2 * n];
    let gnorm = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let mut nu = 10.0 * (1.0 + gnorm);
    let nu_cap = NU_CAP * (1.0 + gnorm);
    let mut best_l1 = f64::INFINITY;
    let mut since_progress = 0usize;
    let mu = 1e-6 * (1.0 + gnorm);
    let mut radius = settings.initial_trust_radius;
    let mut lo = vec![0.0; n];
    let mut hi = vec![0.0; n];
    let mut z_try = vec![0.0; n];
    let mut c_try = vec![0.0; m];
    let mut jac_try = Vec::with_capacity(jac.len());
    let mut resid = vec![0.0; n];
    let mut z_prev = vec![0.0; n];
    let mut dbuf = vec![0.0; n];
    let mut ybuf = vec![0.0; m + 2 * n];
    let mut csoc = vec![0.0; m];
    let mut z_soc = vec![0.0; n];
    let mut c_soc = vec![0.0; m];
    let mut jac_soc = Vec::with_capacity(jac.len());
    let mut stat = f64::INFINITY;
    let mut status = SqpStatus::MaxIterations;
    let mut k = 0;
    let mut stalled = 0usize;
    while k < settings.max_iterations {
        let (_, linf) = violation(&c, me);
        if k > 0 {
            stat = stationarity(g, &jac, &y, &y_box, &mut resid);
        }
        observer.iteration(k, dot(g, &z), linf, stat, radius);
        if k > 0 && linf <= settings.tol_feasibility && stat <= settings.tol_stationarity {
            status = SqpStatus::Solved;
            break;
        }
        k += 1;
        // QP.
        let ta = Instant::now();
        for j in 0..n {
            lo[j] = (lb[j] - z[j]).max(-radius);
            hi[j] = (ub[j] - z[j]).min(radius);
        }
        timing.qp_assembly_s += ta.elapsed().as_secs_f64();
        // The plain QP while the linearisation stays consistent; the elastic one when
        // it is not (clarabel then reports the plain QP infeasible) or was not.
        let model = QpModel {
            jac: &jac,
            hess: &hess,
            g,
            mu,
            nu,
            lo: &lo,
            hi: &hi,
        };
        let mut plain_ok = false;
        let mut lin_viol = 0.0;
        if try_plain {
            plain_ok = plain_step(
                &mut active_set,
                &mut plain,
                lin_id,
                &model,
                &c,
                &mut timing,
                &mut dbuf,
                &mut ybuf,
            );
        }
        if !plain_ok {
            let elastic_qp = elastic_work
                .get_or_insert_with(|| QpWork::new(n, me, mi, model.jac, model.hess, true));
            let qs = elastic_qp.run(&model, &c, &mut timing);
            if !solved(qs) {
                status = SqpStatus::NumericalError(format!("clarabel: {qs:?}"));
                break;
            }
            lin_viol = elastic_qp.read(&mut dbuf, &mut ybuf);
        }
        let d = &dbuf[..];
        let dnorm = d.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        // Multipliers of this QP (estimates at the next point).
        let ynew = &ybuf[..m];
        let box0 = m;
        let ymax = ynew.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        // Predicted reduction of the merit function; the linearised violation is the
        // elastic slack Σp + Σn + Σt.
        let (l1, _) = violation(&c, me);
        let mut hd = 0.0;
        {
            // d'Hd over the Lagrangian and proximal parts.
            for &(r, cc, v) in &hess {
                let w = if r == cc { 1.0 } else { 2.0 };
                hd += w * v * d[r.min(cc)] * d[r.max(cc)];
            }
            hd += mu * dot(d, d);
        }
        let pred = -dot(g, d) - 0.5 * hd + nu * (l1 - lin_viol);
        let radius_used = radius;
        z_prev.copy_from_slice(&z);
        // Trial point.
        let te = Instant::now();
        for j in 0..n {
            z_try[j] = (z[j] + d[j]).clamp(lb[j], ub[j]);
        }
        nlp.eval(&z_try, &mut c_try, &mut jac_try);
        timing.evaluation_s += te.elapsed().as_secs_f64();
        let (l1_try, _) = violation(&c_try, me);
        let mut ared = (dot(g, &z) + nu * l1) - (dot(g, &z_try) + nu * l1_try);
        let ratio = |ared: f64| {
            if pred.abs() < 1e-300 {
                if ared >= 0.0 {
                    1.0
                } else {
                    -1.0
                }
            } else {
                ared / pred
            }
        };
        let mut rho = ratio(ared);
        if rho < ACCEPT_RHO && dnorm > 1e-10 {
            // Second-order correction (against the Maratos effect), only for a step that
            // would be rejected: the same QP with the constraints shifted by their
            // curvature along d, c(z + d) - J d.
            csoc.copy_from_slice(&c_try);
            for &(i, j, v) in &jac {
                csoc[i] -= v * d[j];
            }
            let soc_ok = if plain_ok {
                plain_step(
                    &mut active_set,
                    &mut plain,
                    lin_id,
                    &model,
                    &csoc,
                    &mut timing,
                    &mut dsoc,
                    &mut ysoc,
                )
            } else {
                // The main QP of this iteration was elastic, so the workspace exists.
                elastic_work.as_mut().is_some_and(|e| {
                    solved(e.run(&model, &csoc, &mut timing)) && {
                        e.read(&mut dsoc, &mut ysoc);
                        true
                    }
                })
            };
            if soc_ok {
                for j in 0..n {
                    z_soc[j] = (z[j] + dsoc[j]).clamp(lb[j], ub[j]);
                }
                let te = Instant::now();
                nlp.eval(&z_soc, &mut c_soc, &mut jac_soc);
                timing.evaluation_s += te.elapsed().as_secs_f64();
                let (l1_soc, _) = violation(&c_soc, me);
                let ared2 = (dot(g, &z) + nu * l1) - (dot(g, &z_soc) + nu * l1_soc);
                if ratio(ared2) > rho {
                    std::mem::swap(&mut z_try, &mut z_soc);
                    std::mem::swap(&mut c_try, &mut c_soc);
                    std::mem::swap(&mut jac_try, &mut jac_soc);
                    ared = ared2;
                    rho = ratio(ared2);
                }
            }
        }
        if pred <= 1e-14 * (1.0 + dot(g, &z).abs() + nu * l1) && dnorm < 1e-12 {
            // No model progress: stationary for the merit function.
            if linf > settings.tol_feasibility {
                let worst = worst_row(&c, me);
                status = SqpStatus::Infeasible(nlp.describe_row(worst, &z));
                break;
            }
            stalled += 1;
        }
        if rho > ACCEPT_RHO && ared > -1e-14 {
            z.copy_from_slice(&z_try);
            std::mem::swap(&mut c, &mut c_try);
            std::mem::swap(&mut jac, &mut jac_try);
            lin_id += 1;
            y.copy_from_slice(ynew);
            // Box duals count only where the box is a bound of z, not the trust region:
            // a trust-region dual says nothing about stationarity.
            for j in 0..n {
                let up = if ub[j] - z_prev[j] <= radius_used {
                    ybuf[box0 + j]
                } else {
                    0.0
                };
                let dn = if z_prev[j] - lb[j] <= radius_used {
                    ybuf[box0 + n + j]
                } else {
                    0.0
                };
                y_box[j] = up - dn;
            }
            // Grow only on close agreement of model and merit; shrink gently on a
            // rejection (a quarter of the step wasted every other iteration before).
            if rho > 0.75 && dnorm > 0.9 * radius_used {
                radius = (2.0 * radius).min(1e3);
            }
            let th = Instant::now();
            if settings.curvature == Curvature::Convexified {
                nlp.hessian(&z, &y, &mut hess);
            }
            timing.evaluation_s += th.elapsed().as_secs_f64();
            stalled = 0;
        } else {
            radius = 0.7 * dnorm.max(1e-12);
            if radius < 1e-12 {
                let (_, linf) = violation(&c, me);
                status = if linf > settings.tol_feasibility {
                    SqpStatus::Infeasible(nlp.describe_row(worst_row(&c, me), &z))
                } else {
                    SqpStatus::NumericalError("trust region collapsed".into())
                };
                break;
            }
        }
        // The penalty must dominate the multipliers for the l1 merit to be exact. With
        // elastic slack in the QP its multipliers sit at nu by construction, so raise
        // nu only when the step also fails to cut the linearised violation (steering:
        // otherwise nu would double every iteration and wreck the QP's scaling).
        let elastic = lin_viol > 1e-9 * (1.0 + l1);
        try_plain = !elastic;
        if !elastic && ymax > 0.5 * nu {
            nu = 2.0 * ymax;
        } else if elastic && l1 - lin_viol < 0.1 * l1 {
            nu = (2.0 * nu).min(nu_cap);
        }
        // Local infeasibility: the penalty is at its cap, the QP still needs elastic
        // slack, and the violation has not fallen by 0.1 % for a while.
        if l1 < best_l1 * (1.0 - 1e-3) {
            best_l1 = l1;
            since_progress = 0;
        } else {
            since_progress += 1;
        }
        if elastic && nu >= nu_cap && since_progress >= LOCAL_INFEASIBILITY_WINDOW {
            status = SqpStatus::Infeasible(format!(
                "no feasible point found (the violation stalls at {linf:.1e}; a point of local infeasibility): {}",
                nlp.describe_row(worst_row(&c, me), &z)
            ));
            break;
        }
        // Elastic slack that stays while the step vanishes: a minimum of the violation.
        if stalled > 3 {
            status = SqpStatus::Infeasible(nlp.describe_row(worst_row(&c, me), &z));
            break;
        }
    }
    let (_, linf) = violation(&c, me);
    if status == SqpStatus::MaxIterations && k > 0 {
        stat = stationarity(g, &jac, &y, &y_box, &mut resid);
    }
    SqpResult {
        objective: dot(g, &z),
        z,
        status,
        iterations: k,
        constraint_violation: linf,
        stationarity: stat,
        multipliers: y,
        timing,
    }
}

fn worst_row(c: &[f64], me: usize) -> usize {
    let mut best = 0;
    let mut bv = f64::NEG_INFINITY;
    for (i, &v) in c.iter().enumerate() {
        let x = if i < me { v.abs() } else { v };
        if x > bv {
            bv = x;
            best = i;
        }
    }
    best
}
