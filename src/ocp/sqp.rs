//! Sequential quadratic programming with an l1 trust region (Sl1QP, Fletcher), each
//! subproblem a sparse convex QP solved by clarabel.
//!
//! The NLP is min f(z) s.t. c_E(z) = 0, c_I(z) <= 0, lb <= z <= ub, in scaled variables.
//! Each iteration solves, with g = ∇f(z), the elastic QP
//!   min g'd + ½ d'H d + ν (Σ p + Σ n + Σ t)
//!   s.t. c_E + J_E d = p - n, c_I + J_I d <= t, p, n, t >= 0,
//!        max(lb - z, -Δ) <= d <= min(ub - z, Δ),
//! which is always feasible, so that an infeasible linearisation, or an infeasible NLP,
//! shows up as elastic slack instead of a failed QP. H is the curvature the settings
//! choose ([`Curvature`]: none, the problem's Lagrangian Hessian convexified where it is
//! indefinite, or a damped BFGS update) plus a proximal term; steps are accepted on the
//! l1 merit f(z) + ν‖violation‖₁ by the ratio of actual to predicted reduction.
//! The QP's sparsity is fixed: clarabel is set up once and then only updated.
//!
//! While the linearisation stays consistent the QP is solved in its plain form (no
//! slack, half the size); every QP goes to the QP layer's cascade ([`super::qp`]), which
//! tries the active-set method on the last QP's active set first (second-order
//! corrections share their QP's matrix, the last iterations their active set), then the
//! Riccati interior point where the NLP has stages, then clarabel; the elastic QP is
//! clarabel's. On min-time-charge (j = 3, from the fastest engagement) the first of its
//! 4 QPs goes the Riccati way and 3 by the active-set method, none to clarabel
//! ([`SqpSettings::with_qp_methods`] chooses the methods).

use std::time::Instant;

pub use super::curvature::{Curvature, HessianBlocks};
use super::curvature::{LagrangianModel, Point};
use super::qp::cascade::{Attempt, Cascade};
use super::qp::problem::Qp;
pub use super::qp::{ActiveSetGuess, QpMethod, QpMethods, StageLayout};
pub use super::timing::SqpTiming;
use crate::error::InputError;

/// The nonlinear program, evaluated in place (no allocation once warmed up).
pub trait Nlp {
    /// Number of variables.
    fn n(&self) -> usize;
    /// Number of equality rows c_E(z) = 0.
    fn m_eq(&self) -> usize;
    /// Number of inequality rows c_I(z) <= 0.
    fn m_ineq(&self) -> usize;
    /// The bounds (lb, ub) of the variables, each of length [`Nlp::n`].
    fn bounds(&self) -> (&[f64], &[f64]);
    /// The objective f(z), its gradient ∇f(z) written into `grad` (length [`Nlp::n`]).
    /// A linear objective g'z is [`linear_objective`].
    fn objective(&self, z: &[f64], grad: &mut [f64]) -> f64;
    /// Constraint values c = (c_E, c_I) and the Jacobian as (row, col, value) triplets in
    /// an order that never changes between calls. Rows of c_I follow those of c_E.
    fn eval(&self, z: &[f64], c: &mut [f64], jac: &mut Vec<(usize, usize, f64)>);
    /// The constraint values alone, the same numbers as [`Nlp::eval`]'s: all a trial
    /// point's merit needs. Default: [`Nlp::eval`] into a scratch Jacobian (it allocates;
    /// a problem evaluated in a real-time loop gives its own).
    fn values(&self, z: &[f64], c: &mut [f64]) {
        self.eval(z, c, &mut Vec::new());
    }
    /// Whether [`Nlp::hessian`] gives the Lagrangian's Hessian, which
    /// [`Curvature::Exact`] needs. Default: no.
    fn provides_hessian(&self) -> bool {
        false
    }
    /// The Lagrangian's Hessian ∇²f(z) + Σ y_i ∇²c_i(z), exact, as dense symmetric
    /// blocks added to `out` (empty on entry), the same blocks in the same order at every
    /// call; the SQP convexifies the indefinite ones. Default: none.
    fn hessian(&self, _z: &[f64], _y: &[f64], _out: &mut HessianBlocks) {}
    /// Name of constraint row `i`, for an infeasibility report.
    fn describe_row(&self, i: usize, z: &[f64]) -> String;
    /// The stages of a multiple-shooting NLP, for the structured QP solver. Default:
    /// none (every QP the prediction misses goes to clarabel).
    fn stage_layout(&self) -> Option<StageLayout> {
        None
    }
}

/// The linear objective g'z of [`Nlp::objective`]: its value, the gradient `g` copied
/// into `grad`.
pub fn linear_objective(g: &[f64], z: &[f64], grad: &mut [f64]) -> f64 {
    grad.copy_from_slice(g);
    dot(g, z)
}

/// Settings of the SQP, valid by construction (Clarabel's settings in spirit): the
/// defaults, changed only through setters that check their values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SqpSettings {
    max_iterations: usize,
    /// Constraint violation tolerance (scaled units, ∞-norm).
    tol_feasibility: f64,
    /// Stationarity (KKT) tolerance, relative to 1 + ‖g‖∞.
    tol_stationarity: f64,
    /// ∞-norm radius of the first step, in scaled variables (0.175 of each scale: 0.25
    /// made the first step of min-time-charge fail and the second repeat it at 0.7 × 0.25;
    /// results/performance.md has the comparison over all built-in problems).
    initial_trust_radius: f64,
    curvature: Curvature,
    /// The QP methods ([`QpMethods`]; the active-set method only with
    /// [`Curvature::Linear`], the Riccati interior point only for an NLP with
    /// [stages](Nlp::stage_layout)). By default all: on min-time-charge j = 3 the
    /// Riccati way takes the first QP in 1.4 ms against clarabel's 2.3 ms
    /// (results/performance.md).
    qp: QpMethods,
}

impl SqpSettings {
    /// The settings of a problem file's `solver` section (validated with the problem).
    pub fn of(s: &crate::problem::SolverSettings) -> Result<SqpSettings, InputError> {
        Ok(SqpSettings::default()
            .with_max_iterations(s.max_iterations)?
            .with_tolerance(s.tol)?
            .with_qp_methods(if s.active_set_prediction {
                QpMethods::default()
            } else {
                QpMethods::Clarabel
            }))
    }

    /// The SQP iteration limit, 1 to 100 000.
    pub fn with_max_iterations(mut self, n: usize) -> Result<Self, InputError> {
        if !(1..=100_000).contains(&n) {
            return Err(InputError::new(
                "solver.max_iterations",
                n.to_string(),
                "must be 1 to 100000",
            ));
        }
        self.max_iterations = n;
        Ok(self)
    }

    /// The stationarity (KKT) tolerance, in (0, 1).
    pub fn with_tolerance(mut self, tol: f64) -> Result<Self, InputError> {
        if !(tol.is_finite() && tol > 0.0 && tol < 1.0) {
            return Err(InputError::range("solver.tol", tol, "must be in (0, 1)"));
        }
        self.tol_stationarity = tol;
        Ok(self)
    }

    /// The QP methods the SQP may use.
    pub fn with_qp_methods(mut self, methods: QpMethods) -> Self {
        self.qp = methods;
        self
    }

    /// The curvature of the QP model.
    pub fn with_curvature(mut self, c: Curvature) -> Self {
        self.curvature = c;
        self
    }

    /// The SQP iteration limit.
    pub fn max_iterations(&self) -> usize {
        self.max_iterations
    }
    /// The stationarity (KKT) tolerance.
    pub fn tolerance(&self) -> f64 {
        self.tol_stationarity
    }
    /// The curvature of the QP model.
    pub fn curvature(&self) -> Curvature {
        self.curvature
    }

    /// The QP methods that apply: the active-set method factorises the plain QP's
    /// P = μI ([`Curvature::Linear`]).
    fn qp_methods(&self) -> QpMethods {
        self.qp.effective(self.curvature == Curvature::Linear)
    }
}

impl Default for SqpSettings {
    fn default() -> Self {
        SqpSettings {
            max_iterations: 100,
            tol_feasibility: 1e-8,
            tol_stationarity: 1e-6,
            initial_trust_radius: 0.175,
            curvature: Curvature::Linear,
            qp: QpMethods::default(),
        }
    }
}

/// How the SQP ended.
#[derive(Debug, Clone, PartialEq)]
pub enum SqpStatus {
    /// Feasible and KKT-stationary to the tolerances.
    Solved,
    /// The iteration limit came first, neither converged nor found infeasible.
    MaxIterations,
    /// The violation could not be driven to zero: the elastic QP settles at a minimum of
    /// the violation. Carries the row that is violated most.
    Infeasible(String),
    /// The QP solver failed (its status is passed on).
    NumericalError(String),
    /// [`Curvature::Exact`] was asked of an NLP that does not
    /// [provide](Nlp::provides_hessian) its Hessian: no step was taken.
    NoHessian,
}

/// The result of a solve.
#[derive(Debug, Clone, PartialEq)]
pub struct SqpResult {
    /// The last iterate, scaled variables.
    pub z: Vec<f64>,
    /// How the run ended.
    pub status: SqpStatus,
    /// Iterations done.
    pub iterations: usize,
    /// The objective f(z) at `z`.
    pub objective: f64,
    /// ∞-norm of the constraint violation at `z` (inequalities only where positive).
    pub constraint_violation: f64,
    /// The KKT residual ‖g + J'y + y_box‖∞ / (1 + ‖g‖∞), g = ∇f(z), with the last
    /// accepted multipliers; infinite when no iteration was done.
    pub stationarity: f64,
    /// Multipliers of the constraint rows (c_E then c_I).
    pub multipliers: Vec<f64>,
    /// Blocks of the problem's Lagrangian Hessian that were indefinite and projected
    /// onto the PSD cone, over the run ([`Curvature::Exact`]; 0 otherwise).
    pub convexified_blocks: usize,
    /// Where the time went.
    pub timing: SqpTiming,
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

/// Observer of SQP iterations (progress, logging): it sees the state after each step
/// and cannot change the run.
pub trait SqpObserver {
    /// Sees the state before the first step and after each step that does not end the
    /// run by itself (infeasibility, a QP failure).
    fn iteration(&mut self, _state: &SqpState) {}
}

impl SqpObserver for () {}

/// A step is accepted when the merit falls by at least this share of the predicted fall.
const ACCEPT_RHO: f64 = 0.1;
/// ∞-norm of a scaled step (or trust radius) below which the merit's change is
/// roundoff.
const NULL_STEP: f64 = 1e-12;

/// Largest l1 penalty, relative to 1 + ‖g‖∞. Past about 1e7 clarabel misreads the
/// elastic QP (always bounded) as dual infeasible; the violation decides long before.
const NU_CAP: f64 = 1e4;

/// SQP iterations without a 0.1 % fall of the violation, at the penalty cap, after which
/// the iterate is taken as a point of local infeasibility.
const LOCAL_INFEASIBILITY_WINDOW: usize = 8;

/// Everything the SQP of one NLP structure needs, built once and reused across solves of
/// that structure (OpEn's cache): the QP patterns and their clarabel set-ups, the
/// active-set prediction's ordering, and every buffer of the iteration. A solve
/// ([`solve_in`]) resets what it learns (the predicted active set), so its result never
/// depends on the workspace's history; a caller of [`Sqp::init`] and [`Sqp::step`] that
/// does not reset (an MPC's next sample) keeps it on purpose.
pub struct SqpWorkspace {
    /// The Jacobian and Hessian patterns and the options this workspace was built for.
    jac_pattern: Vec<(usize, usize)>,
    hess_pattern: Vec<(usize, usize)>,
    curvature: Curvature,
    /// Equality rows of the NLP it was built for.
    me: usize,
    /// The QP methods' workspaces.
    qp: Cascade,
    /// The QP's Hessian under the settings' curvature.
    model: LagrangianModel,
    v: Buffers,
    /// Names linearisations across the runs in this workspace, so that a run that
    /// does not [reset](SqpWorkspace::reset) it (an MPC's next sample) never mistakes a
    /// new Jacobian for the last one.
    linearisations: u64,
    /// The linearisation of the last real-time QP that was solved, for the next run to
    /// start on ([`Sqp::init_keeping_jacobian`]).
    kept: KeptLinearisation,
}

/// A solved real-time QP's Jacobian, its name and its proximal weight μ: while they
/// stand, so does the active-set method's factorisation of that QP's active set.
struct KeptLinearisation {
    jac: Vec<(usize, usize, f64)>,
    id: u64,
    mu: f64,
    /// `jac` holds a solved QP's Jacobian (not yet taken by a run).
    valid: bool,
    /// The point `jac` belongs to.
    z: Vec<f64>,
    /// The current run's Jacobian was kept from an earlier run (its point is `z`).
    in_use: bool,
}

/// A trial point and the NLP's values there.
struct TrialPoint {
    z: Vec<f64>,
    f: f64,
    grad: Vec<f64>,
    c: Vec<f64>,
    jac: Vec<(usize, usize, f64)>,
    /// `jac` is the Jacobian at `z` (a values-only evaluation leaves it stale).
    jac_current: bool,
}

impl TrialPoint {
    fn new(n: usize, m: usize, nz: usize) -> Self {
        TrialPoint {
            z: vec![0.0; n],
            f: 0.0,
            grad: vec![0.0; n],
            c: vec![0.0; m],
            jac: Vec::with_capacity(nz),
            jac_current: false,
        }
    }

    /// The point z + d, projected onto the bounds, and its values; its Jacobian too
    /// unless `values_only` (a real-time step, whose next linearisation is at another
    /// sample's point).
    fn evaluate<P: Nlp>(&mut self, nlp: &P, z: &[f64], d: &[f64], values_only: bool) {
        let (lb, ub) = nlp.bounds();
        for j in 0..z.len() {
            self.z[j] = (z[j] + d[j]).clamp(lb[j], ub[j]);
        }
        if values_only {
            nlp.values(&self.z, &mut self.c);
            self.f = nlp.objective(&self.z, &mut self.grad);
        } else {
            self.f = evaluate(nlp, &self.z, &mut self.c, &mut self.jac, &mut self.grad);
        }
        self.jac_current = !values_only;
    }
}

/// The vectors of one SQP run: the iterate's values and the trial points'.
struct Buffers {
    /// f and c at the iterate.
    f: f64,
    c: Vec<f64>,
    /// The QP's data at the iterate.
    lin: Linearisation,
    /// `lin.jac` is the Jacobian at the iterate (after a real-time step it is computed
    /// when next needed).
    jac_current: bool,
    y: Vec<f64>,
    y_box: Vec<f64>,
    /// The trial point z + d; after a step is accepted, the previous iterate's values.
    trial: TrialPoint,
    resid: Vec<f64>,
    z_prev: Vec<f64>,
    d: Vec<f64>,
    yq: Vec<f64>,
    csoc: Vec<f64>,
    /// The trial point of the second-order correction.
    soc: TrialPoint,
    dsoc: Vec<f64>,
    ysoc: Vec<f64>,
}

impl Buffers {
    /// The buffers of an NLP with `n` variables and `m` rows, evaluated at `z`.
    fn new<P: Nlp>(nlp: &P, z: &[f64], n: usize, m: usize) -> Self {
        let mut c = vec![0.0; m];
        let mut jac = Vec::new();
        let mut grad = vec![0.0; n];
        let f = evaluate(nlp, z, &mut c, &mut jac, &mut grad);
        let nz = jac.len();
        Buffers {
            f,
            c,
            lin: Linearisation {
                grad,
                jac,
                hess: Vec::new(),
                lo: vec![0.0; n],
                hi: vec![0.0; n],
            },
            jac_current: true,
            y: vec![0.0; m],
            y_box: vec![0.0; n],
            trial: TrialPoint::new(n, m, nz),
            resid: vec![0.0; n],
            z_prev: vec![0.0; n],
            d: vec![0.0; n],
            yq: vec![0.0; m + 2 * n],
            csoc: vec![0.0; m],
            soc: TrialPoint::new(n, m, nz),
            dsoc: vec![0.0; n],
            ysoc: vec![0.0; m + 2 * n],
        }
    }
}

/// The linearisation an iteration's QPs share: ∇f, the Jacobian of c, the QP's
/// curvature and the step's bounds.
struct Linearisation {
    grad: Vec<f64>,
    jac: Vec<(usize, usize, f64)>,
    hess: Vec<(usize, usize, f64)>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl Linearisation {
    /// The QP of this linearisation (named `id`) with constraint values `c`, `me`
    /// equality rows, proximal weight `mu` and l1 penalty `nu`.
    fn qp<'a>(&'a self, id: u64, c: &'a [f64], me: usize, (mu, nu): (f64, f64)) -> Qp<'a> {
        Qp {
            linearisation: id,
            me,
            mi: c.len() - me,
            jac: &self.jac,
            hess: &self.hess,
            g: &self.grad,
            mu,
            nu,
            c,
            lo: &self.lo,
            hi: &self.hi,
        }
    }
}

/// f(z) and ∇f(z) into `grad`, c(z) and its Jacobian into `c` and `jac`.
fn evaluate<P: Nlp>(
    nlp: &P,
    z: &[f64],
    c: &mut [f64],
    jac: &mut Vec<(usize, usize, f64)>,
    grad: &mut [f64],
) -> f64 {
    nlp.eval(z, c, jac);
    nlp.objective(z, grad)
}

/// The QP's Hessian at (z, y) under `model`'s curvature, the problem's blocks read
/// where it needs them.
fn write_hessian<P: Nlp>(
    nlp: &P,
    model: &mut LagrangianModel,
    z: &[f64],
    y: &[f64],
    hess: &mut Vec<(usize, usize, f64)>,
) {
    model.write(|b| nlp.hessian(z, y, b), hess);
}

impl SqpWorkspace {
    /// The workspace of `nlp`'s structure, its patterns read at `z`.
    pub fn new<P: Nlp>(nlp: &P, z: &[f64], settings: &SqpSettings) -> SqpWorkspace {
        let (n, me, mi) = (nlp.n(), nlp.m_eq(), nlp.m_ineq());
        let mut v = Buffers::new(nlp, z, n, me + mi);
        let mut model = LagrangianModel::new(settings.curvature, n);
        // At y = 0: the call fixes the sparsity pattern of P. The linear model keeps P
        // diagonal (the proximal term only).
        write_hessian(nlp, &mut model, z, &v.y, &mut v.lin.hess);
        let pattern: Vec<(usize, usize)> = v.lin.jac.iter().map(|&(r, c, _)| (r, c)).collect();
        let qp = Cascade::new(
            settings.qp_methods(),
            nlp.stage_layout(),
            (n, me, mi),
            &v.lin.jac,
            &pattern,
        );
        SqpWorkspace {
            jac_pattern: pattern,
            hess_pattern: v.lin.hess.iter().map(|&(r, c, _)| (r, c)).collect(),
            curvature: settings.curvature,
            me,
            qp,
            model,
            kept: KeptLinearisation {
                jac: Vec::with_capacity(v.lin.jac.len()),
                id: 0,
                mu: 0.0,
                valid: false,
                z: vec![0.0; n],
                in_use: false,
            },
            v,
            linearisations: 0,
        }
    }

    /// Whether this workspace serves `nlp` at `z` with `settings`: the same Jacobian
    /// and Hessian patterns and the same QP model.
    pub fn fits<P: Nlp>(&mut self, nlp: &P, z: &[f64], settings: &SqpSettings) -> bool {
        if self.curvature != settings.curvature
            || self.qp.methods() != settings.qp_methods()
            || self.v.c.len() != nlp.m_eq() + nlp.m_ineq()
            || self.v.y_box.len() != nlp.n()
            || self.me != nlp.m_eq()
        {
            return false;
        }
        let v = &mut self.v;
        v.f = evaluate(nlp, z, &mut v.c, &mut v.lin.jac, &mut v.lin.grad);
        v.jac_current = true;
        let same_jac = v.lin.jac.len() == self.jac_pattern.len()
            && v.lin
                .jac
                .iter()
                .zip(&self.jac_pattern)
                .all(|(&(r, c, _), &(pr, pc))| r == pr && c == pc);
        v.y.iter_mut().for_each(|x| *x = 0.0);
        write_hessian(nlp, &mut self.model, z, &v.y, &mut v.lin.hess);
        let same_hess = v.lin.hess.len() == self.hess_pattern.len()
            && v.lin
                .hess
                .iter()
                .zip(&self.hess_pattern)
                .all(|(&(r, c, _), &(pr, pc))| r == pr && c == pc);
        same_jac && same_hess
    }

    /// The active set the last QP ended with (None without the active-set prediction or
    /// before any QP).
    pub fn active_set_guess(&self) -> Option<ActiveSetGuess> {
        self.qp.guess()
    }

    /// The QP method that answered each solved plain QP of the last run (second-order
    /// corrections included; the elastic QPs are not listed), in order.
    pub fn qp_answers(&self) -> &[QpMethod] {
        self.qp.answers()
    }

    /// Seeds the next QP's prediction with `guess` (from a workspace of the same
    /// structure); false when there is no prediction or the sizes differ.
    pub fn set_active_set_guess(&mut self, guess: &ActiveSetGuess) -> bool {
        self.qp.set_guess(guess)
    }

    /// Forgets what the last solve learned: the predicted active set, the quasi-Newton
    /// matrix, and clarabel's set-up. Clarabel keeps the equilibration of the data it was
    /// set up with through every update, so a set-up kept across solves would make a
    /// solve's numerics depend on what the workspace solved before (and a parallel
    /// study's results on the thread count); it is rebuilt at the first QP of each solve,
    /// into the kept patterns.
    /// (Without equilibration a kept set-up would be history-free, but every built-in
    /// problem then needs 3 to 15 % more interior-point iterations, more than the
    /// set-up costs.)
    pub fn reset(&mut self) {
        self.qp.reset();
        self.model.reset();
        self.kept.valid = false;
    }
}

/// The state of an SQP run between iterations (argmin's iteration state): what an
/// observer sees after each step.
#[derive(Debug, Clone)]
pub struct SqpState {
    /// Iterations done.
    pub iteration: usize,
    /// The iterate, scaled variables.
    pub z: Vec<f64>,
    /// The objective f(z).
    pub objective: f64,
    /// ∞-norm of the constraint violation.
    pub violation: f64,
    /// The KKT residual of the last accepted multipliers.
    pub stationarity: f64,
    /// ∞-norm trust-region radius for the next step.
    pub radius: f64,
    /// The l1 penalty weight ν.
    pub penalty: f64,
    /// Time spent, by part.
    pub timing: SqpTiming,
    best_l1: f64,
    since_progress: usize,
    stalled: usize,
    /// The last accepted step was at roundoff ([`NULL_STEP`]).
    null_step_taken: bool,
    /// Names the linearisation (J) the QPs of an iteration share.
    lin_id: u64,
    try_plain: bool,
}

impl SqpState {
    /// Whether the last step's QP left linearised violation (an elastic QP with slack):
    /// its linearisation could not meet every constraint.
    pub fn linearisation_violated(&self) -> bool {
        !self.try_plain
    }
}

/// One SQP run: the problem, its settings and the workspace it uses (argmin's solver
/// with its executor split off: [`Sqp::init`] and [`Sqp::step`] advance an explicit
/// [`SqpState`]; [`solve_in`] runs them with an observer).
pub struct Sqp<'a, P: Nlp> {
    nlp: &'a P,
    settings: &'a SqpSettings,
    ws: &'a mut SqpWorkspace,
    /// The proximal weight μ and the penalty cap, relative to the gradient at the first
    /// iterate ([`Sqp::init`] sets them).
    mu: f64,
    nu_cap: f64,
    /// [`Curvature::Exact`] without the problem's Hessian: every step is refused.
    no_hessian: bool,
    /// The next step's plain QP goes to clarabel at once: the prediction has just
    /// missed on this linearisation.
    skip_prediction: bool,
}

/// How an iteration's QP was solved.
#[derive(Debug, Clone, Copy, PartialEq)]
enum QpStep {
    /// In the plain form (the linearisation is consistent).
    Plain,
    /// In the elastic form, with this linearised violation Σ slack.
    Elastic(f64),
}

impl QpStep {
    /// The linearised violation the step leaves.
    fn violation(self) -> f64 {
        match self {
            QpStep::Plain => 0.0,
            QpStep::Elastic(v) => v,
        }
    }
}

/// What [`Sqp::predicted_step`] did.
#[derive(Debug, Clone, PartialEq)]
pub enum PredictedStep {
    /// The step ran, as [`Sqp::step`] would have (`Some` when the run ends there).
    Done(Option<SqpStatus>),
    /// The active-set prediction did not certify the QP: no step was taken (the state
    /// is as it was but for its timing), and the next [`Sqp::step`] goes to clarabel at
    /// once.
    NotPredicted,
}

/// Runs the SQP from `z0` (projected onto the bounds) with a workspace of its own.
pub fn solve<P: Nlp>(
    nlp: &P,
    z0: &[f64],
    settings: &SqpSettings,
    observer: &mut dyn SqpObserver,
) -> SqpResult {
    solve_in(nlp, z0, settings, &mut None, observer)
}

/// Runs the SQP from `z0` (projected onto the bounds) in the workspace `ws` holds, which
/// is built here when there is none or it does not [fit](SqpWorkspace::fits) `nlp`'s
/// structure. A workspace built here is not evaluated a second time to test its fit.
pub fn solve_in<P: Nlp>(
    nlp: &P,
    z0: &[f64],
    settings: &SqpSettings,
    ws: &mut Option<SqpWorkspace>,
    observer: &mut dyn SqpObserver,
) -> SqpResult {
    let z = project(nlp, z0);
    // The fit test evaluates the NLP (booked as evaluation); building a workspace is
    // set-up, as it was when callers built it themselves.
    let t0 = Instant::now();
    let fitting = ws
        .take()
        .and_then(|mut w| w.fits(nlp, &z, settings).then_some(w));
    let fit_test_s = t0.elapsed().as_secs_f64();
    let ws = ws.insert(fitting.unwrap_or_else(|| SqpWorkspace::new(nlp, &z, settings)));
    run_evaluated(nlp, z, settings, ws, observer, fit_test_s)
}

/// The SQP run from `z`, where `ws` holds `nlp`'s values at `z` (it has just been
/// built or fitted there); `evaluated_s` is the time that evaluation is booked at.
fn run_evaluated<P: Nlp>(
    nlp: &P,
    z: Vec<f64>,
    settings: &SqpSettings,
    ws: &mut SqpWorkspace,
    observer: &mut dyn SqpObserver,
    evaluated_s: f64,
) -> SqpResult {
    ws.reset();
    let mut sqp = Sqp::new(nlp, settings, ws);
    let mut st = sqp.init_evaluated(z, None);
    st.timing.evaluation_s += evaluated_s;
    let status = loop {
        if let Some(s) = sqp.converged(&mut st) {
            observer.iteration(&st);
            break s;
        }
        observer.iteration(&st);
        if st.iteration >= settings.max_iterations {
            break SqpStatus::MaxIterations;
        }
        if let Some(s) = sqp.step(&mut st) {
            break s;
        }
    };
    sqp.finish(st, status)
}

/// `z` projected onto the bounds.
fn project<P: Nlp>(nlp: &P, z: &[f64]) -> Vec<f64> {
    let (lb, ub) = nlp.bounds();
    z.iter()
        .zip(lb.iter().zip(ub))
        .map(|(v, (l, u))| v.clamp(*l, *u))
        .collect()
}

impl<'a, P: Nlp> Sqp<'a, P> {
    /// The run of `nlp` in `ws` (built for its structure).
    pub fn new(nlp: &'a P, settings: &'a SqpSettings, ws: &'a mut SqpWorkspace) -> Self {
        Sqp {
            nlp,
            settings,
            ws,
            mu: 0.0,
            nu_cap: 0.0,
            no_hessian: settings.curvature == Curvature::Exact && !nlp.provides_hessian(),
            skip_prediction: false,
        }
    }

    /// [`Sqp::step`] with every QP solved by the active-set prediction alone, never by
    /// clarabel: a step of known, short cost for a real-time loop, which decides itself
    /// what to do when the prediction cannot certify the QP (a second-order correction
    /// it cannot certify is skipped).
    pub fn predicted_step(&mut self, st: &mut SqpState) -> PredictedStep {
        if self.no_hessian {
            return PredictedStep::Done(Some(SqpStatus::NoHessian));
        }
        self.skip_prediction = false;
        match self.predicted_qp(st) {
            Some(qp) => {
                if qp == QpStep::Plain && self.ws.qp.settled() {
                    self.keep_linearisation(st);
                }
                PredictedStep::Done(self.take_step(st, qp, Attempt::RealTime))
            }
            None => {
                self.skip_prediction = true;
                PredictedStep::NotPredicted
            }
        }
    }

    /// The state at `z` (inside the bounds): objective, constraint values, Jacobian and
    /// the QP's Hessian at zero multipliers.
    pub fn init(&mut self, z: Vec<f64>) -> SqpState {
        let v = &mut self.ws.v;
        v.f = evaluate(self.nlp, &z, &mut v.c, &mut v.lin.jac, &mut v.lin.grad);
        v.jac_current = true;
        self.ws.kept.in_use = false;
        self.init_evaluated(z, None)
    }

    /// [`Sqp::init`] on the last solved real-time QP's Jacobian, where `z` lies within
    /// `radius` (∞-norm, scaled variables) of the point it was computed at: a
    /// multi-level real-time iteration. The objective, its gradient and the constraint
    /// values are those at `z`; the Jacobian and μ are the last QP's, so that its
    /// active set's factorisation serves this run's first QP where that set still
    /// holds. The QP's step then meets the constraint values at `z` to first order in
    /// the distance (in an MPC, also in the model's change since). [`Sqp::init`] where
    /// no such QP was kept (the last one moved its active set, was not solved, or a
    /// reset came since) or `z` is farther.
    pub fn init_keeping_jacobian(&mut self, z: Vec<f64>, radius: f64) -> SqpState {
        let kept = &mut self.ws.kept;
        let near = kept.z.iter().zip(&z).all(|(p, q)| (p - q).abs() <= radius);
        if !(kept.valid && near) {
            kept.valid = false;
            return self.init(z);
        }
        let v = &mut self.ws.v;
        self.nlp.values(&z, &mut v.c);
        v.f = self.nlp.objective(&z, &mut v.lin.grad);
        std::mem::swap(&mut v.lin.jac, &mut kept.jac);
        v.jac_current = true;
        kept.valid = false;
        let named = Some((kept.id, kept.mu));
        let st = self.init_evaluated(z, named);
        self.ws.kept.in_use = true;
        st
    }

    /// Whether this run's Jacobian was kept from an earlier run
    /// ([`Sqp::init_keeping_jacobian`]) and not computed since.
    pub fn jacobian_kept(&self) -> bool {
        self.ws.kept.in_use
    }

    /// Keeps the current linearisation, whose real-time QP was just solved on the active
    /// set it came with, for the next run's [`Sqp::init_keeping_jacobian`]; a kept
    /// Jacobian keeps the point it was computed at.
    fn keep_linearisation(&mut self, st: &SqpState) {
        let ws = &mut *self.ws;
        ws.kept.jac.clone_from(&ws.v.lin.jac);
        if !ws.kept.in_use {
            ws.kept.z.copy_from_slice(&st.z);
        }
        (ws.kept.id, ws.kept.mu, ws.kept.valid) = (st.lin_id, self.mu, true);
    }

    /// [`Sqp::init`] where the workspace already holds this NLP's values at `z` (just
    /// built or fitted there by [`solve_in`]): one evaluation fewer. `kept`: the name and
    /// μ of a kept linearisation whose Jacobian the workspace holds (the factorisation
    /// belongs to that name); None: a new linearisation.
    fn init_evaluated(&mut self, z: Vec<f64>, kept: Option<(u64, f64)>) -> SqpState {
        self.ws.qp.new_run();
        let v = &mut self.ws.v;
        v.y.iter_mut().for_each(|x| *x = 0.0);
        v.y_box.iter_mut().for_each(|x| *x = 0.0);
        write_hessian(self.nlp, &mut self.ws.model, &z, &v.y, &mut v.lin.hess);
        let (_, linf) = violation(&v.c, self.nlp.m_eq());
        let gnorm = v.lin.grad.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        self.nu_cap = NU_CAP * (1.0 + gnorm);
        let lin_id = match kept {
            Some((id, mu)) => {
                self.mu = mu;
                id
            }
            None => {
                self.mu = 1e-6 * (1.0 + gnorm);
                self.ws.linearisations += 1;
                self.ws.linearisations
            }
        };
        SqpState {
            iteration: 0,
            objective: v.f,
            z,
            violation: linf,
            stationarity: f64::INFINITY,
            radius: self.settings.initial_trust_radius,
            penalty: 10.0 * (1.0 + gnorm),
            timing: SqpTiming::default(),
            best_l1: f64::INFINITY,
            since_progress: 0,
            stalled: 0,
            null_step_taken: false,
            lin_id,
            try_plain: true,
        }
    }

    /// Updates the violation and the stationarity of `st`; `Solved` when both are
    /// within the tolerances (never before the first step, which supplies multipliers).
    pub fn converged(&mut self, st: &mut SqpState) -> Option<SqpStatus> {
        let v = &mut self.ws.v;
        let (_, linf) = violation(&v.c, self.nlp.m_eq());
        st.violation = linf;
        st.objective = v.f;
        if st.iteration == 0 {
            return None;
        }
        self.linearise(st);
        let v = &mut self.ws.v;
        st.stationarity = stationarity(&v.lin.grad, &v.lin.jac, &v.y, &v.y_box, &mut v.resid);
        (linf <= self.settings.tol_feasibility && st.stationarity <= self.settings.tol_stationarity)
            .then_some(SqpStatus::Solved)
    }

    /// One SQP iteration from `st`: the QP (plain, else elastic), the trial point and its
    /// second-order correction, acceptance or a smaller radius, the penalty update.
    /// `Some` when the run ends here (infeasibility, a QP failure, a collapsed region).
    pub fn step(&mut self, st: &mut SqpState) -> Option<SqpStatus> {
        if self.no_hessian {
            return Some(SqpStatus::NoHessian);
        }
        let attempt = if std::mem::take(&mut self.skip_prediction) {
            Attempt::AfterMiss
        } else {
            Attempt::Cold
        };
        match self.qp(st, attempt) {
            Ok(qp) => self.take_step(st, qp, Attempt::Cold),
            Err(s) => Some(s),
        }
    }

    /// The rest of an iteration whose QP is solved: the trial point and its second-order
    /// correction (its QP by `soc`'s cascade), acceptance or a smaller radius, the
    /// penalty update.
    fn take_step(&mut self, st: &mut SqpState, qp: QpStep, soc: Attempt) -> Option<SqpStatus> {
        st.iteration += 1;
        let me = self.nlp.m_eq();
        let (l1, _) = violation(&self.ws.v.c, me);
        let (plain_ok, lin_viol) = (qp == QpStep::Plain, qp.violation());
        let (pred, dnorm, ymax) = self.predicted(st, l1, lin_viol);
        let radius_used = st.radius;
        let (ared, rho) = self.trial(st, plain_ok, soc, l1, pred, dnorm);
        let (lb, ub) = self.nlp.bounds();
        let linf = st.violation;
        if pred <= 1e-14 * (1.0 + self.ws.v.f.abs() + st.penalty * l1) && dnorm < NULL_STEP {
            // No model progress: stationary for the merit function.
            if linf > self.settings.tol_feasibility {
                return Some(self.infeasible(&st.z));
            }
            st.stalled += 1;
        }
        // A step at roundoff is taken once: the merit cannot judge it, but at a null step
        // the QP's multipliers are the NLP's at z and may certify stationarity.
        let at_roundoff = dnorm <= NULL_STEP;
        if (rho > ACCEPT_RHO && ared > -1e-14) || (at_roundoff && !st.null_step_taken) {
            self.accept(st, radius_used, rho, dnorm, lb, ub);
            st.null_step_taken = at_roundoff;
        } else {
            st.radius = 0.7 * dnorm.max(NULL_STEP);
            if st.radius < NULL_STEP {
                return Some(if linf > self.settings.tol_feasibility {
                    self.infeasible(&st.z)
                } else {
                    SqpStatus::NumericalError("trust region collapsed".into())
                });
            }
        }
        self.update_penalty(st, l1, lin_viol, ymax, linf)
    }

    /// The SQP's verdict of local infeasibility, named by the worst row.
    fn infeasible(&self, z: &[f64]) -> SqpStatus {
        let c = &self.ws.v.c;
        SqpStatus::Infeasible(self.nlp.describe_row(worst_row(c, self.nlp.m_eq()), z))
    }

    /// The Jacobian at the iterate, where a values-only step left it stale.
    fn linearise(&mut self, st: &mut SqpState) {
        let v = &mut self.ws.v;
        if v.jac_current {
            return;
        }
        let te = Instant::now();
        v.f = evaluate(self.nlp, &st.z, &mut v.c, &mut v.lin.jac, &mut v.lin.grad);
        v.jac_current = true;
        self.ws.kept.in_use = false;
        st.timing.evaluation_s += te.elapsed().as_secs_f64();
    }

    /// The trust region's step bounds at `st` (into the buffers).
    fn step_bounds(&mut self, st: &mut SqpState) {
        let (lb, ub) = self.nlp.bounds();
        let v = &mut self.ws.v;
        let ta = Instant::now();
        for j in 0..self.nlp.n() {
            v.lin.lo[j] = (lb[j] - st.z[j]).max(-st.radius);
            v.lin.hi[j] = (ub[j] - st.z[j]).min(st.radius);
        }
        st.timing.qp_assembly_s += ta.elapsed().as_secs_f64();
    }

    /// Solves the iteration's QP into the step and multiplier buffers: the plain QP
    /// while the linearisation stays consistent, the elastic one when it is not (the
    /// plain QP's cascade gives no solution) or was not.
    fn qp(&mut self, st: &mut SqpState, attempt: Attempt) -> Result<QpStep, SqpStatus> {
        self.linearise(st);
        self.step_bounds(st);
        let me = self.nlp.m_eq();
        let SqpWorkspace { qp: cascade, v, .. } = &mut *self.ws;
        let qp = v.lin.qp(st.lin_id, &v.c, me, (self.mu, st.penalty));
        let out = (&mut v.d[..], &mut v.yq[..]);
        if st.try_plain && cascade.plain(&qp, attempt, &mut st.timing, out).is_solved() {
            return Ok(QpStep::Plain);
        }
        let out = (&mut v.d[..], &mut v.yq[..]);
        match cascade.elastic(&qp, Attempt::Cold, &mut st.timing, out) {
            (outcome, violation) if outcome.is_solved() => Ok(QpStep::Elastic(violation)),
            _ => Err(SqpStatus::NumericalError(cascade.elastic_failure())),
        }
    }

    /// The iteration's QP by the active-set method alone, within the real-time budget:
    /// the plain QP, or the elastic one where the plain QP is infeasible (or was at the
    /// last iteration). None when neither is certified within the budget.
    fn predicted_qp(&mut self, st: &mut SqpState) -> Option<QpStep> {
        self.linearise(st);
        self.step_bounds(st);
        let me = self.nlp.m_eq();
        let SqpWorkspace { qp: cascade, v, .. } = &mut *self.ws;
        let qp = v.lin.qp(st.lin_id, &v.c, me, (self.mu, st.penalty));
        if st.try_plain {
            let out = (&mut v.d[..], &mut v.yq[..]);
            let outcome = cascade.plain(&qp, Attempt::RealTime, &mut st.timing, out);
            if outcome.is_solved() {
                return Some(QpStep::Plain);
            }
            if !outcome.is_infeasible() {
                return None;
            }
        }
        let out = (&mut v.d[..], &mut v.yq[..]);
        let (outcome, violation) = cascade.elastic(&qp, Attempt::RealTime, &mut st.timing, out);
        outcome.is_solved().then_some(QpStep::Elastic(violation))
    }

    /// The predicted reduction of the l1 merit by the QP's step, the step's ∞-norm and
    /// the largest QP multiplier.
    fn predicted(&self, st: &SqpState, l1: f64, lin_viol: f64) -> (f64, f64, f64) {
        let v = &self.ws.v;
        let d = &v.d[..];
        let m = v.c.len();
        let dnorm = d.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let ymax = v.yq[..m].iter().fold(0.0f64, |a, x| a.max(x.abs()));
        // d'Hd over the Lagrangian and proximal parts.
        let mut hd = self.mu * dot(d, d);
        for &(r, cc, h) in &v.lin.hess {
            let w = if r == cc { 1.0 } else { 2.0 };
            hd += w * h * d[r.min(cc)] * d[r.max(cc)];
        }
        // The linearised violation is the elastic slack Σp + Σn + Σt.
        let pred = -dot(&v.lin.grad, d) - 0.5 * hd + st.penalty * (l1 - lin_viol);
        (pred, dnorm, ymax)
    }

    /// Evaluates the trial point z + d and, for a step that would be rejected, its
    /// second-order correction (against the Maratos effect: the same QP with the
    /// constraints shifted by their curvature along d, c(z + d) - J d). The better one is
    /// left in the trial buffers. (actual reduction, ratio to the predicted one).
    fn trial(
        &mut self,
        st: &mut SqpState,
        plain_ok: bool,
        soc: Attempt,
        l1: f64,
        pred: f64,
        dnorm: f64,
    ) -> (f64, f64) {
        let me = self.nlp.m_eq();
        let merit = self.ws.v.f + st.penalty * l1;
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
        let SqpWorkspace { qp: cascade, v, .. } = &mut *self.ws;
        let te = Instant::now();
        let values_only = soc == Attempt::RealTime;
        v.trial.evaluate(self.nlp, &st.z, &v.d, values_only);
        st.timing.evaluation_s += te.elapsed().as_secs_f64();
        let mut ared = merit - (v.trial.f + st.penalty * violation(&v.trial.c, me).0);
        let mut rho = ratio(ared);
        if rho >= ACCEPT_RHO || dnorm <= 1e-10 {
            return (ared, rho);
        }
        v.csoc.copy_from_slice(&v.trial.c);
        for &(i, j, x) in &v.lin.jac {
            v.csoc[i] -= x * v.d[j];
        }
        let qp = v.lin.qp(st.lin_id, &v.csoc, me, (self.mu, st.penalty));
        let out = (&mut v.dsoc[..], &mut v.ysoc[..]);
        // The main QP's form: a plain QP's correction by the same cascade (the main QP
        // of an elastic iteration built the elastic workspace).
        let soc_ok = if plain_ok {
            cascade.plain(&qp, soc, &mut st.timing, out).is_solved()
        } else {
            cascade.elastic(&qp, soc, &mut st.timing, out).0.is_solved()
        };
        if soc_ok {
            let te = Instant::now();
            v.soc.evaluate(self.nlp, &st.z, &v.dsoc, values_only);
            st.timing.evaluation_s += te.elapsed().as_secs_f64();
            let ared2 = merit - (v.soc.f + st.penalty * violation(&v.soc.c, me).0);
            if ratio(ared2) > rho {
                std::mem::swap(&mut v.trial, &mut v.soc);
                ared = ared2;
                rho = ratio(ared2);
            }
        }
        (ared, rho)
    }

    /// Moves to the trial point with the QP's multipliers; grows the radius on close
    /// agreement of model and merit.
    fn accept(
        &mut self,
        st: &mut SqpState,
        radius_used: f64,
        rho: f64,
        dnorm: f64,
        lb: &[f64],
        ub: &[f64],
    ) {
        let n = st.z.len();
        let v = &mut self.ws.v;
        let m = v.c.len();
        v.z_prev.copy_from_slice(&st.z);
        st.z.copy_from_slice(&v.trial.z);
        std::mem::swap(&mut v.f, &mut v.trial.f);
        std::mem::swap(&mut v.lin.grad, &mut v.trial.grad);
        std::mem::swap(&mut v.c, &mut v.trial.c);
        std::mem::swap(&mut v.lin.jac, &mut v.trial.jac);
        std::mem::swap(&mut v.jac_current, &mut v.trial.jac_current);
        // A trial evaluated with its Jacobian leaves no kept one in use.
        self.ws.kept.in_use &= !v.jac_current;
        self.ws.linearisations += 1;
        st.lin_id = self.ws.linearisations;
        v.y.copy_from_slice(&v.yq[..m]);
        // Box duals count only where the box is a bound of z, not the trust region: a
        // trust-region dual says nothing about stationarity.
        for j in 0..n {
            let up = if ub[j] - v.z_prev[j] <= radius_used {
                v.yq[m + j]
            } else {
                0.0
            };
            let dn = if v.z_prev[j] - lb[j] <= radius_used {
                v.yq[m + n + j]
            } else {
                0.0
            };
            v.y_box[j] = up - dn;
        }
        // Grow only on close agreement of model and merit (shrink gently on a rejection:
        // a quarter of the step wasted every other iteration before).
        if rho > 0.75 && dnorm > 0.9 * radius_used {
            st.radius = (2.0 * st.radius).min(1e3);
        }
        if self.settings.curvature == Curvature::QuasiNewton {
            // The update reads the Jacobian at the new iterate.
            self.linearise(st);
        }
        let v = &mut self.ws.v;
        let th = Instant::now();
        // The trial buffers hold the previous iterate's values now.
        let new = Point {
            z: &st.z,
            grad: &v.lin.grad,
            jac: &v.lin.jac,
        };
        let old = Point {
            z: &v.z_prev,
            grad: &v.trial.grad,
            jac: &v.trial.jac,
        };
        self.ws.model.update(new, old, &v.y);
        write_hessian(self.nlp, &mut self.ws.model, &st.z, &v.y, &mut v.lin.hess);
        st.timing.evaluation_s += th.elapsed().as_secs_f64();
        st.stalled = 0;
    }

    /// The penalty must dominate the multipliers for the l1 merit to be exact. With
    /// elastic slack in the QP its multipliers sit at ν by construction, so ν is raised
    /// only when the step also fails to cut the linearised violation (steering: otherwise
    /// ν would double every iteration and wreck the QP's scaling). Then the local
    /// infeasibility tests: the penalty at its cap, the QP still elastic and the
    /// violation not falling by 0.1 % for a while; or slack that stays while the step
    /// vanishes.
    fn update_penalty(
        &mut self,
        st: &mut SqpState,
        l1: f64,
        lin_viol: f64,
        ymax: f64,
        linf: f64,
    ) -> Option<SqpStatus> {
        let elastic = lin_viol > 1e-9 * (1.0 + l1);
        st.try_plain = !elastic;
        if !elastic && ymax > 0.5 * st.penalty {
            st.penalty = 2.0 * ymax;
        } else if elastic && l1 - lin_viol < 0.1 * l1 {
            st.penalty = (2.0 * st.penalty).min(self.nu_cap);
        }
        if l1 < st.best_l1 * (1.0 - 1e-3) {
            st.best_l1 = l1;
            st.since_progress = 0;
        } else {
            st.since_progress += 1;
        }
        let z = &st.z;
        if elastic && st.penalty >= self.nu_cap && st.since_progress >= LOCAL_INFEASIBILITY_WINDOW {
            let c = &self.ws.v.c;
            return Some(SqpStatus::Infeasible(format!(
                "no feasible point found (the violation stalls at {linf:.1e}; a point of local infeasibility): {}",
                self.nlp.describe_row(worst_row(c, self.nlp.m_eq()), z)
            )));
        }
        (st.stalled > 3).then(|| self.infeasible(z))
    }

    /// The result of a finished run.
    pub fn finish(&mut self, mut st: SqpState, status: SqpStatus) -> SqpResult {
        if st.iteration > 0 {
            self.linearise(&mut st);
        }
        let v = &mut self.ws.v;
        let (_, linf) = violation(&v.c, self.nlp.m_eq());
        let stat = if st.iteration > 0 {
            stationarity(&v.lin.grad, &v.lin.jac, &v.y, &v.y_box, &mut v.resid)
        } else {
            f64::INFINITY
        };
        SqpResult {
            objective: v.f,
            convexified_blocks: self.ws.model.projected(),
            z: st.z,
            status,
            iterations: st.iteration,
            constraint_violation: linf,
            stationarity: stat,
            multipliers: v.y.clone(),
            timing: st.timing,
        }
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
