//! Nonlinear MPC by real-time iteration (Diehl, Bock and Schlöder 2005): at each sample
//! a bounded number of SQP iterations (one by default) of the same two-phase
//! transcription (docs/model.md §7, on the coarser [`PREDICTION_MESH`], a long slip phase
//! on more intervals) from the measured state, the horizon shrinking with the phase
//! durations free, warm-started from the previous sample's solution; it predicts with
//! the nominal model and enforces the problem's constraint set (the deadline and budget
//! shifted by what has passed). The deadline's margin is what the MPC measures of its
//! model's error: the plant's slip rate against the model's (`SlipRateMismatch`); the
//! friction estimator's uncertainty enters through the model, planned at the estimate's
//! pessimistic end. The NLP is retargeted in place and its SQP workspace
//! kept (clarabel's set-up included, so a run depends on its own samples only: each
//! scenario runs a fresh copy), so that the last QP's active set predicts the next.
//! The sample's QP is solved by that prediction alone, a few factorisations: a QP it
//! misses holds the last plan, moved on by the sample ([`MissPolicy::Hold`], so that
//! every sample's work is bounded), or goes to clarabel ([`MissPolicy::Solve`]).

use crate::control::estimator::FrictionRls;
use crate::control::{Measurement, MissPolicy, SampledController};
use crate::error::KersError;
use crate::model::dynamics::rates;
use crate::model::plant::{Phase, Plant};
use crate::ocp::solve::combination_nlp;
use crate::ocp::sqp::{
    self, ActiveSetGuess, Nlp, PredictedStep, Sqp, SqpSettings, SqpState, SqpWorkspace,
};
use crate::ocp::transcription::{ConstraintSet, Layout, Mesh, Objective, Transcription};
use crate::problem::Problem;
use crate::sim::simulate::slip_rate;

/// The prediction's mesh at most (the problem's, where it is coarser). Measured on
/// min-dissipation-charge (j = 3, nominal plant, 1 ms samples): the problem's 50 + 50
/// intervals with 4 RK4 sub-steps cost a median 199 µs per sample, 30 + 15 with 2
/// sub-steps 65 µs, and the closed loop's slip loss moves by 0.3 J in 42 253 J (the
/// shrinking horizon refines the mesh as lock-up nears).
pub const PREDICTION_MESH: Mesh = Mesh {
    slip_intervals: 30,
    locked_intervals: 15,
    substeps: 2,
};

/// The longest slip interval of the prediction at the trigger, s: a longer slip phase
/// gets more intervals, up to [`MAX_SLIP_INTERVALS`] (and the problem's own mesh). The
/// force is linear between nodes, so the corner where a rate-limited ramp meets F_N,max
/// is rounded over about one interval, and that rounding is paid at every sample:
/// measured on min-time-charge j = 0 (a 1.25 s slip), 30 intervals lose 0.80 % of the
/// lock-up time, 40 lose 0.47 %, 50 lose 0.32 %.
const MAX_SLIP_INTERVAL_S: f64 = 0.025;
/// See [`MAX_SLIP_INTERVAL_S`]: at 1 ms samples a step of 50 + 15 intervals costs about
/// 2.5 times one of 30 + 15.
const MAX_SLIP_INTERVALS: usize = 50;

/// The prediction's slip intervals for a nominal slip phase of `t1` s.
fn slip_intervals_for(t1: f64) -> usize {
    ((t1 / MAX_SLIP_INTERVAL_S).ceil() as usize)
        .clamp(PREDICTION_MESH.slip_intervals, MAX_SLIP_INTERVALS)
}

/// Largest relative change of the prediction's friction coefficient per sample: a
/// larger step moves the plan's active set further than the real-time step's bounded
/// work can follow (a correction of more than 10 % entering at once, while the clutch
/// clamps hard, left 28 % of the samples of min-dissipation-charge j = 3, robust+noise,
/// holding a stale plan; results/performance.md).
const MODEL_STEP: f64 = 0.01;

/// How far (∞-norm, scaled variables) a sample's warm start may lie from the point of
/// the last kept linearisation for its QP to use that Jacobian (and, where the active
/// set holds, its factorisation) instead of linearising anew. Measured on
/// min-dissipation-charge j = 3 with the estimator (results/performance.md): 0.1 gives
/// robust 27 the same slip losses to 1e-7 at a CPU median of 50 µs against 84 µs, and
/// robust+noise the same 12 held samples at a mean gap of 2.84 % against 2.85 %; 0.05
/// kept the median at 70 µs.
const KEEP_JACOBIAN_WITHIN: f64 = 0.1;

/// With the estimator: the least force over the first [`PROBE_S`], as a fraction of
/// F_N,max. An optimum that waits with the clutch open (min-dissipation) reveals nothing
/// of mu_d until its final clamp, too late to correct; a small early force lets the
/// estimator see the clutch at a cost of a fraction of a percent of the slip loss.
const PROBE_FRACTION: f64 = 0.03;
/// How long the probe lasts, s.
const PROBE_S: f64 = 0.03;

/// How long the slip-rate mismatch is averaged over, s.
const MISMATCH_S: f64 = 0.02;

/// The measured slip rate against the prediction model's, over the samples so far: how
/// much slower the plant's slip falls than the model says (the part of the mismatch the
/// model still misses, whatever its cause: a friction estimate that lags, a mass or a
/// drag the model does not know). A plant whose slip falls the fraction r slower locks
/// up r times the time left later than the plan: the deadline margin.
#[derive(Debug, Clone, Default)]
struct SlipRateMismatch {
    /// (measured - model) / |model| slip rate, averaged over [`MISMATCH_S`].
    shortfall: f64,
    /// The model's slip rate over the last period, rad/s².
    model_rate: f64,
    /// The variance of the measured slip's noise, (rad/s)², from the differences of
    /// successive one-sample prediction residuals (6 σ² for white noise; the mismatch
    /// itself changes little from one sample to the next).
    noise_var: f64,
    /// The last one-sample prediction residual, measured less model slip change, rad/s.
    residual: Option<f64>,
    /// The last sample: (t, w_w, w_f, slip).
    last: Option<(f64, f64, f64, f64)>,
}

impl SlipRateMismatch {
    /// One sample `m` of the plant, the force applied since the last one, and the model.
    fn update(&mut self, model: &Plant, m: &Measurement, applied: f64) {
        let tau = model.slip_ratio();
        let slip = model.slip(m.w_w, m.w_f, tau);
        if let Some((t0, w_w0, w_f0, s0)) = self.last {
            let dt = m.t - t0;
            let (ww, wf) = (0.5 * (w_w0 + m.w_w), 0.5 * (w_f0 + m.w_f));
            let r = rates(model, Phase::Slip, tau, ww, wf, applied);
            self.model_rate = slip_rate(model, tau, &r);
            let a = (dt / MISMATCH_S).min(1.0);
            let residual = slip - s0 - self.model_rate * dt;
            if dt > 0.0 && self.model_rate.abs() > 1e-9 {
                // Slip falls (its rate is negative): a slower plant has the larger rate.
                let rel = residual / dt / self.model_rate.abs();
                self.shortfall += a * (rel - self.shortfall);
            }
            if let Some(r0) = self.residual {
                let d = residual - r0;
                self.noise_var += a * (d * d / 6.0 - self.noise_var);
            }
            self.residual = Some(residual);
        }
        self.last = Some((m.t, m.w_w, m.w_f, slip));
    }

    /// The margin to keep from a deadline `left` s away, s: the shortfall beyond two
    /// standard errors of the sensor noise in its average (the slip's noise over the
    /// averaging time, against the slip's change over it).
    fn margin(&self, left: f64) -> f64 {
        let noise = self.noise_var.sqrt() / (MISMATCH_S * self.model_rate.abs()).max(1e-12);
        (self.shortfall - 2.0 * noise).max(0.0) * left.max(0.0)
    }
}

/// The MPC's fixed data and its warm start.
pub struct Mpc {
    /// The prediction model: the nominal plant, its friction updated by the estimator.
    model: Plant,
    /// The nominal plant.
    nominal: Plant,
    /// The friction estimator, when the MPC runs with one.
    estimator: Option<FrictionRls>,
    goal: Objective,
    set: ConstraintSet,
    mesh: Mesh,
    w_scale: f64,
    torque_max: f64,
    settings: SqpSettings,
    iterations: usize,
    sample_s: f64,
    /// The nominal actuator's time constant behind a rate limit, s.
    actuator_s: f64,
    /// The nominal optimum's active set, the first sample's prediction.
    nominal_guess: Option<ActiveSetGuess>,
    /// The prediction NLP, retargeted at each sample (built at the first).
    tr: Option<Transcription>,
    /// Its SQP workspace, kept across samples: the last sample's active set is the
    /// next one's prediction.
    ws: Option<SqpWorkspace>,
    /// The previous solution, physical units, and the layout it belongs to.
    prev: (Layout, Vec<f64>),
    /// When that solution was planned, s after the trigger.
    prev_t: f64,
    last_command: f64,
    last_applied: f64,
    /// The model has found the deadline out of reach: clamp until lock-up.
    clamping: bool,
    /// What a sample does with a QP the prediction misses.
    on_miss: MissPolicy,
    /// Samples whose QP the prediction missed.
    missed: usize,
    /// The slip loss so far, from the model and the measurements, J.
    loss_j: f64,
    /// The plant's slip rate against the model's: the deadline's margin.
    mismatch: SlipRateMismatch,
    /// How far a warm start may be from the last kept linearisation to use it (None:
    /// every sample linearises anew).
    keep_jacobian_within: Option<f64>,
    /// Samples whose QP ran on a kept linearisation.
    kept_jacobians: usize,
    /// The last sample ran the real-time step (a QP), not a clamp.
    ran_qp: bool,
    /// A sample's vectors, reused so that a sample allocates nothing.
    buffers: SampleBuffers,
}

/// The vectors a sample fills, kept across samples: the shifted guess (physical
/// units), the warm start (scaled; the SQP's iterate, handed back after the run), and
/// the plan (physical units; it changes places with the previous plan).
#[derive(Debug, Default)]
struct SampleBuffers {
    guess: Vec<f64>,
    z: Vec<f64>,
    plan: Vec<f64>,
}

impl Clone for Mpc {
    /// The same MPC before its first sample: a workspace of its own is built then.
    fn clone(&self) -> Mpc {
        Mpc {
            model: self.model.clone(),
            nominal: self.nominal.clone(),
            estimator: self.estimator.clone(),
            goal: self.goal,
            set: self.set,
            mesh: self.mesh,
            w_scale: self.w_scale,
            torque_max: self.torque_max,
            settings: self.settings,
            iterations: self.iterations,
            sample_s: self.sample_s,
            actuator_s: self.actuator_s,
            nominal_guess: self.nominal_guess.clone(),
            tr: None,
            ws: None,
            prev: self.prev.clone(),
            prev_t: self.prev_t,
            last_command: self.last_command,
            last_applied: self.last_applied,
            clamping: self.clamping,
            on_miss: self.on_miss,
            missed: self.missed,
            loss_j: self.loss_j,
            mismatch: self.mismatch.clone(),
            keep_jacobian_within: self.keep_jacobian_within,
            kept_jacobians: self.kept_jacobians,
            ran_qp: false,
            buffers: SampleBuffers::default(),
        }
    }
}

impl Mpc {
    /// The MPC of combination (`cft`, `gear`) of the nominal `problem` under `set`, with
    /// at most `iterations` SQP iterations per sample (1: real-time iteration), each by
    /// the active-set prediction alone (a bound on work, not on time: the loop stays
    /// deterministic). The nominal optimum is solved here, before the event, as the first
    /// warm start, and again on more slip intervals where its slip phase is long
    /// (`MAX_SLIP_INTERVAL_S`).
    pub fn new(
        problem: &Problem,
        cft: usize,
        gear: usize,
        set: ConstraintSet,
        sample_s: f64,
        iterations: usize,
    ) -> Result<Mpc, KersError> {
        let file = problem.file();
        let settings = SqpSettings::of(&file.solver)?;
        let nominal = |slip_intervals: usize| -> Result<_, KersError> {
            let coarse = problem.edited(|f| {
                let m = &mut f.mesh;
                m.slip_intervals = m.slip_intervals.min(slip_intervals);
                m.locked_intervals = m.locked_intervals.min(PREDICTION_MESH.locked_intervals);
                m.substeps = m.substeps.min(PREDICTION_MESH.substeps);
            })?;
            let (tr, z0) = combination_nlp(&coarse, cft, gear)?;
            let mut ws = None;
            let res = sqp::solve_in(&tr, &z0, &settings, &mut ws, &mut ());
            Ok((tr, res, ws))
        };
        let (mut tr, mut res, mut ws) = nominal(PREDICTION_MESH.slip_intervals)?;
        let wanted = slip_intervals_for(tr.unscale(&res.z)[tr.layout.t1]);
        if wanted.min(file.mesh.slip_intervals) > tr.mesh.slip_intervals {
            (tr, res, ws) = nominal(wanted)?;
        }
        let nominal_guess = ws.and_then(|w| w.active_set_guess());
        Ok(Mpc {
            model: tr.plant.clone(),
            nominal: tr.plant.clone(),
            estimator: None,
            goal: tr.goal,
            set,
            mesh: tr.mesh,
            w_scale: tr.sc.w_w,
            torque_max: tr.torque_max,
            settings,
            iterations: iterations.max(1),
            sample_s,
            actuator_s: file.params.actuator.time_constant_s,
            nominal_guess,
            tr: None,
            ws: None,
            prev: (tr.layout, tr.unscale(&res.z)),
            prev_t: 0.0,
            last_command: 0.0,
            last_applied: 0.0,
            clamping: false,
            on_miss: MissPolicy::Hold,
            missed: 0,
            loss_j: 0.0,
            mismatch: SlipRateMismatch::default(),
            keep_jacobian_within: Some(KEEP_JACOBIAN_WITHIN),
            kept_jacobians: 0,
            ran_qp: false,
            buffers: SampleBuffers::default(),
        })
    }

    /// The same MPC with the friction estimator of [`FrictionRls`] updating its model.
    pub fn with_estimator(mut self) -> Mpc {
        self.estimator = Some(FrictionRls::default());
        self
    }

    /// The same MPC with `policy` for the QPs its real-time step misses (default:
    /// [`MissPolicy::Hold`]).
    pub fn with_on_miss(mut self, policy: MissPolicy) -> Mpc {
        self.on_miss = policy;
        self
    }

    /// The same MPC linearising anew at every sample (no kept Jacobian): the reference
    /// that the multi-level iteration is held to.
    pub fn linearising_every_sample(mut self) -> Mpc {
        self.keep_jacobian_within = None;
        self
    }

    /// Samples so far whose QP ran on the Jacobian of an earlier sample.
    pub fn kept_jacobians(&self) -> usize {
        self.kept_jacobians
    }

    /// Samples so far whose QP the real-time step (the active-set method: at most 5
    /// repairs, then 10 dual changes) did not solve while the deadline was still in reach: they held the last plan or went to
    /// clarabel, by the [`MissPolicy`].
    pub fn missed(&self) -> usize {
        self.missed
    }

    /// The predicted time to lock-up from the last sample, s.
    pub fn predicted_slip_time(&self) -> f64 {
        self.prev.1[self.prev.0.t1]
    }

    /// The friction estimate mu_d / mu_d,nominal it predicts with (1 without estimator).
    pub fn friction_ratio(&self) -> f64 {
        self.model.k / self.nominal.k
    }

    /// Time left at `t` to the lock-up deadline less its margin, s (negative once
    /// passed); None without a deadline. The margin: the measured mismatch's
    /// ([`SlipRateMismatch::margin`]), and half a sample period, since a held command
    /// places the lock-up, which falls between samples, only to within a period.
    fn deadline_left(&self, t: f64) -> Option<f64> {
        self.set
            .lockup_deadline_s
            .map(|d| d - t - self.mismatch.margin(d - t) - 0.5 * self.sample_s)
    }

    /// The constraint set as seen from `t` s after the trigger: the deadline (less its
    /// margin), the budget and the horizon less what has passed.
    fn shifted(&self, t: f64) -> ConstraintSet {
        let mut s = self.set;
        s.lockup_deadline_s = self.deadline_left(t).map(|left| left.max(1e-4));
        s.clutch_energy_budget_j = s.clutch_energy_budget_j.map(|b| (b - self.loss_j).max(0.0));
        s.horizon_s = (s.horizon_s - t).max(1e-3);
        s
    }

    /// The prediction NLP from measurement `m`, retargeted in place (built anew only
    /// at the first sample or when its rows change), and the warm start (scaled, in
    /// `buffers.z`). None when the model sees the plates locked: no slip phase left to
    /// control.
    fn prediction(&mut self, m: &Measurement, force_now: f64) -> Option<()> {
        let limits = self.shifted(m.t);
        let x0 = [m.w_w, m.w_f];
        let reused = self.tr.as_mut().is_some_and(|tr| tr.retarget(x0, limits));
        if !reused {
            self.tr = Some(Transcription::new(
                self.model.clone(),
                self.goal,
                limits,
                self.mesh,
                x0,
                self.w_scale,
                self.torque_max,
            ));
            self.ws = None;
        }
        let tr = self.tr.as_mut()?;
        tr.plant.k = self.model.k;
        if self.set.rate_limit.is_some() {
            tr.set_initial_force(force_now);
        }
        let (layout, phys) = &self.prev;
        if !tr.layout.has_slip || tr.layout != *layout {
            return None;
        }
        if self.estimator.is_some() && m.t < PROBE_S {
            // The probe is part of the plan (so that the plan and its active set do not
            // fight it): the nodes that fall within it, at the last plan's spacing.
            let dt = (phys[layout.t1] / layout.n1.max(1) as f64).max(1e-9);
            let nodes = ((PROBE_S - m.t) / dt).ceil() as usize + 1;
            tr.set_force_floor(nodes, PROBE_FRACTION * self.model.f_max, dt);
        }
        // Moved on by the time since it was planned (0 for the plan made at the trigger).
        let b = &mut self.buffers;
        Self::shifted_guess((m.t - self.prev_t).max(0.0), layout, phys, &mut b.guess);
        tr.scale_into(&b.guess, &mut b.z);
        let (lb, ub) = tr.bounds();
        for (v, (l, u)) in b.z.iter_mut().zip(lb.iter().zip(ub)) {
            *v = v.clamp(*l, *u);
        }
        Some(())
    }

    /// The previous solution moved on by `sample_s`, into `p`: the slip phase's nodes
    /// re-sampled from there on over the shorter phase (the clutch loss counted from
    /// there), the locked phase as it was.
    fn shifted_guess(sample_s: f64, l: &Layout, prev: &[f64], p: &mut Vec<f64>) {
        p.clear();
        p.extend_from_slice(prev);
        let n1 = l.n1.max(1);
        let t1 = prev[l.t1];
        let t1_new = (t1 - sample_s).max(1e-4);
        let start = sample_s.min(t1);
        let at = |tau: f64, value: &dyn Fn(usize) -> f64| {
            let x = (tau / (t1 / n1 as f64).max(1e-12)).clamp(0.0, n1 as f64);
            let k = (x.floor() as usize).min(n1 - 1);
            let w = x - k as f64;
            value(k) + w * (value(k + 1) - value(k))
        };
        let q0 = at(start, &|k| prev[l.x1(k, 2)]);
        for i in 0..=n1 {
            let tau = start + i as f64 * t1_new / n1 as f64;
            for c in 0..3 {
                p[l.x1(i, c)] = at(tau, &|k| prev[l.x1(k, c)]);
            }
            p[l.x1(i, 2)] -= q0;
            p[l.f1 + i] = at(tau, &|k| prev[l.f1 + k]);
        }
        p[l.t1] = t1_new;
    }

    /// F_N of the solution `phys` at `tau` s into the slip phase (linear between nodes).
    fn force_at(&self, layout: &Layout, phys: &[f64], tau: f64) -> f64 {
        let n1 = layout.n1.max(1);
        let dt = (phys[layout.t1] / n1 as f64).max(1e-9);
        let x = (tau / dt).clamp(0.0, n1 as f64);
        let i = (x.floor() as usize).min(n1 - 1);
        let w = x - i as f64;
        let f = |k: usize| phys[layout.f1 + k];
        f(i) + w * (f(i + 1) - f(i))
    }
}

/// The actuator under a command held over a period: dF/dt = (u − F)/τ, limited to ±rate
/// (the plant's actuator, src/sim/simulate.rs).
#[derive(Debug, Clone, Copy)]
struct HeldLag {
    period_s: f64,
    time_constant_s: f64,
    rate: f64,
}

impl HeldLag {
    /// The force at the period's end from `f0` under the held command `u`.
    fn force_after(&self, f0: f64, u: f64) -> f64 {
        if u < f0 {
            return -self.force_after(-f0, -u);
        }
        let (t, tau, r) = (self.period_s, self.time_constant_s, self.rate);
        // At the rate limit until u − F falls to r τ, then the lag's exponential.
        let saturated_s = ((u - f0 - r * tau) / r).max(0.0);
        if saturated_s >= t {
            return f0 + r * t;
        }
        let gap = (u - f0).min(r * tau);
        u - gap * (-(t - saturated_s) / tau).exp()
    }

    /// The held command that brings the force from `f0` to `target` at the period's end;
    /// where the rate limit does not reach it, one that keeps the rate at its limit.
    fn command_for(&self, f0: f64, target: f64) -> f64 {
        let (r, tau, t) = (self.rate, self.time_constant_s, self.period_s);
        if !r.is_finite() {
            let a = (-t / tau).exp();
            return (target - f0 * a) / (1.0 - a);
        }
        let reach = r * t;
        if (target - f0).abs() >= reach {
            return target + (target - f0).signum() * r * tau;
        }
        // force_after rises with u: bisect between no move and the saturated command.
        let (mut lo, mut hi) = if target >= f0 {
            (f0, f0 + reach + r * tau)
        } else {
            (f0 - reach - r * tau, f0)
        };
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if self.force_after(f0, mid) < target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }
}

/// A sample's SQP iterations on `run` from `st`, at most `iterations`, a miss handled
/// by `on_miss` (counted in `missed`): false when no plan meets the deadline any more
/// (`can_lock` tells whether the model can still lock up in time), so the caller clamps.
fn sample_iterations(
    run: &mut Sqp<'_, Transcription>,
    st: &mut SqpState,
    iterations: usize,
    on_miss: MissPolicy,
    missed: &mut usize,
    can_lock: impl Fn() -> bool,
) -> bool {
    for k in 0..iterations {
        if k > 0 && run.converged(st).is_some() {
            break;
        }
        match run.predicted_step(st) {
            // An elastic plan relaxes what it cannot meet: the deadline, if the model
            // cannot lock up in time any more.
            PredictedStep::Done(_) if st.linearisation_violated() && !can_lock() => {
                return false;
            }
            PredictedStep::Done(r) => {
                if r.is_some() {
                    break;
                }
            }
            PredictedStep::NotPredicted if k > 0 => break,
            PredictedStep::NotPredicted if !can_lock() => return false,
            PredictedStep::NotPredicted => {
                *missed += 1;
                // Hold: the last plan, moved on by the sample (the warm start).
                if on_miss == MissPolicy::Hold || run.step(st).is_some() {
                    break;
                }
            }
        }
    }
    true
}

/// Whether the prediction model, clamping as fast as its actuator's rate limit allows
/// from `force_now`, locks up within the prediction's (shifted) deadline; true without
/// a deadline. RK4 in steps of 2 ms: a decision between clamping and re-planning, not a
/// prediction to act on.
fn can_lock_in_time(tr: &Transcription, force_now: f64, m: &Measurement) -> bool {
    let Some(limit) = tr.limits.lockup_deadline_s else {
        return true;
    };
    fastest_lock(tr, force_now, m, limit).is_some()
}

/// The model's time to lock-up clamping as fast as it can, when shorter than `limit`
/// by more than the 2 ms step.
fn fastest_lock(tr: &Transcription, force_now: f64, m: &Measurement, limit: f64) -> Option<f64> {
    let p = &tr.plant;
    let rate = tr.limits.rate_limit.unwrap_or(f64::INFINITY);
    let tau = p.slip_ratio();
    let h = 2e-3;
    let (mut x, mut f, mut t) = ([m.w_w, m.w_f, 0.0], force_now.clamp(0.0, p.f_max), 0.0);
    while p.slip(x[0], x[1], tau) > p.lock_band {
        if t >= limit {
            return None;
        }
        let f1 = (f + rate * h).min(p.f_max);
        x = tr.slip_interval(x, f, f1, h);
        (f, t) = (f1, t + h);
    }
    // Within a step of the limit is out of reach at this resolution: the plan would
    // be the clamp anyway.
    (t <= limit - h).then_some(t)
}

impl SampledController for Mpc {
    /// The optimum from the trigger state on the prediction model, solved to
    /// convergence (from the nominal optimum): the first sample's warm start and active
    /// set. Kept as it was when that solve does not converge.
    fn prepare(&mut self, m: &Measurement) {
        let force = m.applied_force.unwrap_or(0.0);
        if self.prediction(m, force).is_none() {
            return;
        }
        let Some(tr) = self.tr.as_ref() else {
            return;
        };
        let mut ws = None;
        let res = sqp::solve_in(tr, &self.buffers.z, &self.settings, &mut ws, &mut ());
        if res.status == sqp::SqpStatus::Solved {
            self.prev = (tr.layout, tr.unscale(&res.z));
            self.prev_t = m.t;
            self.ws = ws;
        }
    }

    fn command(&mut self, m: &Measurement) -> f64 {
        self.sample(m)
    }

    fn missed_samples(&self) -> Option<usize> {
        Some(self.missed)
    }

    fn kept_linearisations(&self) -> Option<usize> {
        Some(self.kept_jacobians)
    }

    fn last_step_ran_qp(&self) -> Option<bool> {
        Some(self.ran_qp)
    }
}

impl Mpc {
    /// From now until lock-up: the largest force the constraint set allows at lock-up.
    fn clamp(&mut self) -> f64 {
        self.clamping = true;
        let f = self
            .set
            .smooth_lockup_force_n
            .map_or(self.model.f_max, |f| f.min(self.model.f_max));
        self.last_command = f;
        f
    }

    /// One sample: the estimator, the clamp decisions, the prediction and its SQP
    /// iteration, the command.
    fn sample(&mut self, m: &Measurement) -> f64 {
        self.ran_qp = false;
        let force_now = m.applied_force.unwrap_or(self.last_command);
        self.update_model(m);
        self.last_applied = force_now;
        // Past the margined deadline no plan meets it: clamp, without a QP that has no
        // feasible point.
        let passed = self
            .deadline_left(m.t)
            .is_some_and(|left| left < self.sample_s);
        if self.clamping || passed {
            return self.clamp();
        }
        let slip = self
            .model
            .slip(m.w_w, m.w_f, self.model.slip_ratio())
            .max(0.0);
        if self.prediction(m, force_now).is_none() {
            // The model sees the plates locked (or about to): clamp.
            self.last_command = self.model.f_max;
            return self.model.f_max;
        }
        if self.iterate(m, force_now).is_none() {
            return self.clamp();
        }
        let u = self.command_from(&self.buffers.plan, force_now, m.t);
        if let Some(tr) = self.tr.as_ref() {
            self.prev.0 = tr.layout;
            std::mem::swap(&mut self.prev.1, &mut self.buffers.plan);
        }
        self.prev_t = m.t;
        self.loss_j += self.model.k * force_now * slip * self.sample_s;
        self.last_command = u;
        u
    }

    /// The estimator's update and the prediction model's friction after it.
    fn update_model(&mut self, m: &Measurement) {
        // The force over the last period: the held command, or the actuator's mean.
        let applied = match m.applied_force {
            Some(f) => 0.5 * (f + self.last_applied),
            None => self.last_command,
        };
        self.mismatch.update(&self.model, m, applied);
        let Some(est) = self.estimator.as_mut() else {
            return;
        };
        est.update(&self.nominal, m, applied);
        // Planned with the estimate's pessimistic end: two standard deviations weaker
        // (at most half the estimate), so that a clutch the probe could not see through
        // the sensor noise is planned as a weak one until the clamp shows it.
        // The weaker of the estimate and the data's own fit: the prior's pull towards
        // the nominal friction is an uncertainty, planned on its pessimistic side.
        let theta = est
            .theta_data_only()
            .map_or(est.theta(), |t| t.min(est.theta()));
        let pessimistic = (theta - 2.0 * est.theta_std()).max(0.5 * theta);
        let ratio = self.nominal.k * pessimistic / self.model.k;
        // The model follows by at most MODEL_STEP per sample, so that the next QP's
        // active set stays within the real-time step's reach of the last one's.
        self.model.k *= ratio.clamp(1.0 - MODEL_STEP, 1.0 + MODEL_STEP);
    }

    /// The sample's SQP iterations from the warm start in `buffers.z`, until converged
    /// or `iterations`: the plan, physical units, into `buffers.plan`. A QP the
    /// prediction misses after the first iteration ends them (the plan so far stands).
    /// None when the first QP is missed and no plan meets the deadline any more: the
    /// caller clamps (as the elastic QP would).
    fn iterate(&mut self, m: &Measurement, force_now: f64) -> Option<()> {
        let tr = self.tr.as_ref()?;
        if self.ws.is_none() {
            let mut ws = SqpWorkspace::new(tr, &self.buffers.z, &self.settings);
            if let Some(g) = self.nominal_guess.as_ref() {
                ws.set_active_set_guess(g);
            }
            self.ws = Some(ws);
        }
        let ws = self.ws.as_mut()?;
        let z0 = std::mem::take(&mut self.buffers.z);
        self.ran_qp = true;
        // No reset: what the last sample's QP learned (its active set) is this one's
        // first guess. The sequence of samples fixes that history, so the loop stays
        // deterministic.
        let mut run = Sqp::new(tr, &self.settings, ws);
        let mut st = match self.keep_jacobian_within {
            Some(radius) => run.init_keeping_jacobian(z0, radius),
            None => run.init(z0),
        };
        if run.jacobian_kept() {
            self.kept_jacobians += 1;
        }
        // The warm start is close: a full step, not the cold start's cautious radius.
        st.radius = 1.0;
        let can_lock = || can_lock_in_time(tr, force_now, m);
        let (iterations, on_miss) = (self.iterations, self.on_miss);
        let missed = &mut self.missed;
        let planned = sample_iterations(&mut run, &mut st, iterations, on_miss, missed, can_lock);
        if planned {
            tr.unscale_into(&st.z, &mut self.buffers.plan);
        }
        self.buffers.z = std::mem::take(&mut st.z);
        planned.then_some(())
    }

    /// The command that realises the plan `phys` over the coming period.
    fn command_from(&self, phys: &[f64], force_now: f64, t: f64) -> f64 {
        let Some(tr) = self.tr.as_ref() else {
            return self.model.f_max;
        };
        let u = if let Some(rate) = self.set.rate_limit {
            // The prediction's F_N is the applied force; the actuator follows a held
            // command u as a rate-limited first-order lag, so u is the one that brings it
            // to the prediction's value at the end of the period.
            let target = self.force_at(&tr.layout, phys, self.sample_s);
            let lag = HeldLag {
                period_s: self.sample_s,
                time_constant_s: self.actuator_s,
                rate,
            };
            lag.command_for(force_now, target)
        } else {
            // The force acts directly: the prediction's value half-way through the period.
            self.force_at(&tr.layout, phys, 0.5 * self.sample_s)
        };
        if self.estimator.is_some() && t < PROBE_S {
            u.max(PROBE_FRACTION * self.model.f_max)
        } else {
            u
        }
    }
}

#[cfg(test)]
mod tests {
    use super::HeldLag;

    /// dF/dt = clamp((u − F)/τ, ±rate) by 200 000 Euler steps over the period: the
    /// actuator as the plant integrates it, by a second method.
    fn integrated(lag: &HeldLag, f0: f64, u: f64) -> f64 {
        let steps = 200_000;
        let h = lag.period_s / steps as f64;
        let mut f = f0;
        for _ in 0..steps {
            f += h * ((u - f) / lag.time_constant_s).clamp(-lag.rate, lag.rate);
        }
        f
    }

    /// The held command brings the integrated actuator to the target at the period's
    /// end, at the rate limit or below it, up or down; a target beyond the rate limit's
    /// reach gets a command that holds the rate at its limit the whole period.
    #[test]
    fn the_held_command_brings_the_actuator_to_its_target() {
        let lag = HeldLag {
            period_s: 1e-3,
            time_constant_s: 0.01,
            rate: 200e3,
        };
        for (f0, target) in [
            (0.0, 150.0),
            (0.0, 199.0),
            (5000.0, 5190.0),
            (5000.0, 5020.0),
            (5000.0, 4850.0),
            (9990.0, 10000.0),
        ] {
            let u = lag.command_for(f0, target);
            let f = integrated(&lag, f0, u);
            assert!(
                (f - target).abs() < 1e-2,
                "{f0} -> {target}: u {u}, reaches {f}"
            );
            assert!(
                (lag.force_after(f0, u) - target).abs() < 1e-6,
                "{f0} -> {target}"
            );
        }
        for (f0, target) in [(0.0, 500.0), (5000.0, 4000.0)] {
            let u = lag.command_for(f0, target);
            let f = integrated(&lag, f0, u);
            let limit = f0 + (target - f0).signum() * lag.rate * lag.period_s;
            assert!((f - limit).abs() < 1e-2, "{f0} -> {target}: reaches {f}");
            let rate_at_end = (u - f) / lag.time_constant_s;
            assert!(
                rate_at_end.abs() >= lag.rate * (1.0 - 1e-9),
                "{rate_at_end}"
            );
        }
    }
}
