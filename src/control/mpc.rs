//! Nonlinear MPC by real-time iteration (Diehl, Bock and Schlöder 2005): at each sample
//! one SQP iteration of the same two-phase transcription (MODEL.md §7) from the measured
//! state, the horizon shrinking with the phase durations free, warm-started from the
//! previous sample's solution; it predicts with the nominal model and enforces the
//! problem's constraint set (the deadline and budget shifted by what has passed).

use crate::control::estimator::FrictionRls;
use crate::control::{Measurement, SampledController};
use crate::error::KersError;
use crate::model::plant::Plant;
use crate::ocp::solve::combination_nlp;
use crate::ocp::sqp::{self, Nlp, Sqp, SqpSettings, SqpWorkspace};
use crate::ocp::transcription::{ConstraintSet, Layout, Mesh, Objective, Transcription};
use crate::problem::Problem;

/// Margin the MPC keeps from a lock-up deadline, as a fraction of it. One SQP iteration
/// per sample leaves the prediction a little inconsistent, and the friction estimate is
/// a few percent off in the first samples: measured on the robust set, 1 % missed the
/// deadline on every weak clutch, 10 % meets it on all 27 (README).
const DEADLINE_MARGIN: f64 = 0.10;

/// With the estimator: the least force over the first [`PROBE_S`], as a fraction of
/// F_N,max. An optimum that waits with the clutch open (min-dissipation) reveals nothing
/// of mu_d until its final clamp, too late to correct; a small early force lets the
/// estimator see the clutch at a cost of a fraction of a percent of the slip loss.
const PROBE_FRACTION: f64 = 0.03;
/// How long the probe lasts, s.
const PROBE_S: f64 = 0.03;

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
    ws: Option<SqpWorkspace>,
    /// The previous solution, physical units, and the layout it belongs to.
    prev: (Layout, Vec<f64>),
    last_command: f64,
    last_applied: f64,
    /// The slip loss so far, from the model and the measurements, J.
    loss_j: f64,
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
            ws: None,
            prev: self.prev.clone(),
            last_command: self.last_command,
            last_applied: self.last_applied,
            loss_j: self.loss_j,
        }
    }
}

impl Mpc {
    /// The MPC of combination (`cft`, `gear`) of the nominal `problem` under `set`, with
    /// `iterations` SQP iterations per sample (1: real-time iteration). The nominal
    /// optimum is solved here, before the event, as the first warm start.
    pub fn new(
        problem: &Problem,
        cft: usize,
        gear: usize,
        set: ConstraintSet,
        sample_s: f64,
        iterations: usize,
    ) -> Result<Mpc, KersError> {
        let (tr, z0) = combination_nlp(problem, cft, gear)?;
        let settings = SqpSettings::of(&problem.file().solver)?;
        let res = sqp::solve(&tr, &z0, &settings, &mut ());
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
            actuator_s: problem.file().params.actuator.time_constant_s,
            ws: None,
            prev: (tr.layout, tr.unscale(&res.z)),
            last_command: 0.0,
            last_applied: 0.0,
            loss_j: 0.0,
        })
    }

    /// The same MPC with the friction estimator of [`FrictionRls`] updating its model.
    pub fn with_estimator(mut self) -> Mpc {
        self.estimator = Some(FrictionRls::default());
        self
    }

    /// The predicted time to lock-up from the last sample, s.
    pub fn predicted_slip_time(&self) -> f64 {
        self.prev.1[self.prev.0.t1]
    }

    /// The friction estimate mu_d / mu_d,nominal it predicts with (1 without estimator).
    pub fn friction_ratio(&self) -> f64 {
        self.model.k / self.nominal.k
    }

    /// The constraint set as seen from `t` s after the trigger: the deadline (less its
    /// margin), the budget and the horizon less what has passed.
    fn shifted(&self, t: f64) -> ConstraintSet {
        let mut s = self.set;
        s.lockup_deadline_s = s
            .lockup_deadline_s
            .map(|d| (d * (1.0 - DEADLINE_MARGIN) - t).max(1e-4));
        s.clutch_energy_budget_j = s.clutch_energy_budget_j.map(|b| (b - self.loss_j).max(0.0));
        s.horizon_s = (s.horizon_s - t).max(1e-3);
        s
    }

    /// The prediction from measurement `m`: its NLP and the warm start (scaled).
    fn prediction(&self, m: &Measurement, force_now: f64) -> Option<(Transcription, Vec<f64>)> {
        let tr = Transcription::new(
            self.model.clone(),
            self.goal,
            self.shifted(m.t),
            self.mesh,
            [m.w_w, m.w_f],
            self.w_scale,
            self.torque_max,
        );
        let tr = if self.set.rate_limit.is_some() {
            tr.with_initial_force(force_now)
        } else {
            tr
        };
        let (layout, phys) = &self.prev;
        if !tr.layout.has_slip || tr.layout != *layout {
            return None;
        }
        let p = self.shifted_guess(layout, phys);
        let (lb, ub) = tr.bounds();
        let z: Vec<f64> = tr
            .scale(&p)
            .iter()
            .zip(lb.iter().zip(ub))
            .map(|(v, (l, u))| v.clamp(*l, *u))
            .collect();
        Some((tr, z))
    }

    /// The previous solution moved on by one sample: the slip phase's nodes re-sampled
    /// from `ts` on over the shorter phase (the clutch loss counted from there), the
    /// locked phase as it was.
    fn shifted_guess(&self, l: &Layout, prev: &[f64]) -> Vec<f64> {
        let mut p = prev.to_vec();
        let n1 = l.n1.max(1);
        let t1 = prev[l.t1];
        let t1_new = (t1 - self.sample_s).max(1e-4);
        let start = self.sample_s.min(t1);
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
        p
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

impl SampledController for Mpc {
    fn command(&mut self, m: &Measurement) -> f64 {
        let force_now = m.applied_force.unwrap_or(self.last_command);
        if let Some(est) = self.estimator.as_mut() {
            // The force over the last period: the held command, or the actuator's mean.
            let applied = match m.applied_force {
                Some(f) => 0.5 * (f + self.last_applied),
                None => self.last_command,
            };
            est.update(&self.nominal, m, applied);
            self.model.k = self.nominal.k * est.theta();
        }
        self.last_applied = force_now;
        let slip = self
            .model
            .slip(m.w_w, m.w_f, self.model.slip_ratio())
            .max(0.0);
        let Some((tr, z0)) = self.prediction(m, force_now) else {
            // The model sees the plates locked (or about to): clamp.
            return self.model.f_max;
        };
        let fits = match self.ws.as_mut() {
            Some(ws) => ws.fits(&tr, &z0, &self.settings),
            None => false,
        };
        if !fits {
            self.ws = Some(SqpWorkspace::new(&tr, &z0, &self.settings));
        }
        let Some(ws) = self.ws.as_mut() else {
            return self.model.f_max;
        };
        ws.reset();
        let mut run = Sqp::new(&tr, &self.settings, ws);
        let mut st = run.init(z0);
        // The warm start is close: a full step, not the cold start's cautious radius.
        st.radius = 1.0;
        for _ in 0..self.iterations {
            if run.step(&mut st).is_some() {
                break;
            }
        }
        let phys = tr.unscale(&st.z);
        let u = if self.set.rate_limit.is_some() {
            // The prediction's F_N is the applied force; the actuator follows a held
            // command u as a first-order lag, so u is chosen to bring it to the
            // prediction's value at the end of the period (its rate limit clamps the rest).
            let target = self.force_at(&tr.layout, &phys, self.sample_s);
            let a = (-self.sample_s / self.actuator_s).exp();
            (target - force_now * a) / (1.0 - a)
        } else {
            // The force acts directly: the prediction's value half-way through the period.
            self.force_at(&tr.layout, &phys, 0.5 * self.sample_s)
        };
        let u = if self.estimator.is_some() && m.t < PROBE_S {
            u.max(PROBE_FRACTION * self.model.f_max)
        } else {
            u
        };
        self.prev = (tr.layout, phys);
        self.loss_j += self.model.k * force_now * slip * self.sample_s;
        self.last_command = u;
        u
    }
}
