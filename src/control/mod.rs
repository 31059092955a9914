//! The sampled closed loop: a clutch controller outside the simulator that sees noisy,
//! sampled measurements and commands F_N at a fixed rate, held between samples (zero-order
//! hold), against a plant whose parameters differ from the controller's model.
//!
//! The plant is the one simulator ([`crate::sim::simulate::Simulation`], advanced sample by
//! sample) with the scenario's true parameters, so every phase, event and constraint means
//! what it means everywhere else (docs/model.md §4–5). The controller's model keeps the nominal
//! parameters.

pub mod clock;
pub mod controllers;
pub mod estimator;
pub mod mpc;
pub mod noise;
pub mod scenarios;

use serde::Serialize;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::control::clock::{timed, StepTime};
use crate::error::{InputError, KersError};
use crate::model::plant::Phase;
use crate::problem::constraints::{ConstraintSet, Verdict, SIM_TOLERANCE};
use crate::problem::Objective;
use crate::sim::controller::{ClutchController, ControlInput};
use crate::sim::simulate::{SimOptions, SimResult, Simulation};

pub use scenarios::{LoopScenario, ScenarioSet};

/// Most samples one closed-loop run may take (horizon over sample period).
pub const MAX_SAMPLES: f64 = 1e6;

/// The default sample period of the loop, s (1 kHz).
pub const DEFAULT_SAMPLE_S: f64 = 1e-3;

/// Settings of the sampled loop, valid by construction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopSettings {
    sample_s: f64,
    delay: bool,
    seed: u64,
    on_miss: MissPolicy,
}

/// What the MPC does with a sample whose QP its bounded real-time step (the active-set
/// prediction: the last sample's working set, repaired by a few changes of one
/// factorisation each) does not solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MissPolicy {
    /// Hold the last plan, moved on by the sample: every sample's work is bounded.
    #[default]
    Hold,
    /// Solve the QP with clarabel (the plain QP, else the elastic one): a new plan
    /// every sample, at a compute time without a bound (milliseconds).
    Solve,
}

impl MissPolicy {
    /// "hold" or "solve" (`field` names the option in the error).
    pub fn parse(field: &str, s: &str) -> Result<MissPolicy, InputError> {
        match s {
            "hold" => Ok(MissPolicy::Hold),
            "solve" => Ok(MissPolicy::Solve),
            _ => Err(InputError::new(field, s, "hold or solve")),
        }
    }
}

impl Default for LoopSettings {
    fn default() -> Self {
        LoopSettings {
            sample_s: DEFAULT_SAMPLE_S,
            delay: false,
            seed: 1,
            on_miss: MissPolicy::Hold,
        }
    }
}

/// What `--sample-ms` allows.
pub const SAMPLE_MS_RULE: &str = "must be a number from 0.01 to 50 (the sample period, ms)";

impl LoopSettings {
    /// The sample period, s: from 10 µs to 50 ms ([`SAMPLE_MS_RULE`]).
    pub fn with_sample_s(mut self, sample_s: f64) -> Result<Self, InputError> {
        if !(1e-5..=0.05).contains(&sample_s) {
            // The period in ms as the user wrote it: 12 significant digits hide the
            // s → ms round trip (51 ms is 51.00000000000001 after it).
            let ms: f64 = format!("{:.11e}", sample_s * 1e3)
                .parse()
                .unwrap_or(sample_s * 1e3);
            return Err(InputError::new(
                "--sample-ms",
                ms.to_string(),
                SAMPLE_MS_RULE,
            ));
        }
        self.sample_s = sample_s;
        Ok(self)
    }
    /// A one-sample computation delay: the command computed from the measurement at
    /// sample k acts from sample k + 1 (the first period holds 0 N).
    pub fn with_delay(mut self, delay: bool) -> Self {
        self.delay = delay;
        self
    }
    /// The seed of the sensor noise (each scenario draws its own stream from it).
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }
    /// What the MPC does with a QP its real-time step misses.
    pub fn with_on_miss(mut self, on_miss: MissPolicy) -> Self {
        self.on_miss = on_miss;
        self
    }
    /// The MPC's policy on a missed QP.
    pub fn on_miss(&self) -> MissPolicy {
        self.on_miss
    }
    /// The sample period, s.
    pub fn sample_s(&self) -> f64 {
        self.sample_s
    }
    /// Whether the command acts one sample late.
    pub fn delay(&self) -> bool {
        self.delay
    }
    /// The noise seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }
}

/// What the controller measures at a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Time since the trigger, s.
    pub t: f64,
    /// Wheel speed w_w, rad/s, with the sensor's noise.
    pub w_w: f64,
    /// Flywheel speed w_f, rad/s, with the sensor's noise.
    pub w_f: f64,
    /// The force the actuator reports, N, when it is a state of its own (a lagging or
    /// rate-limited actuator); `None` when the command acts directly.
    pub applied_force: Option<f64>,
}

/// A controller run at the sample rate: one command per measurement, held until the
/// next. It acts only while the clutch slips; the plant clamps fully once it locks.
pub trait SampledController: Send {
    /// The F_N command for the coming sample period, N (clamped to [0, F_N,max] by the
    /// actuator).
    fn command(&mut self, m: &Measurement) -> f64;

    /// What the controller computes before the event, from the state at the trigger
    /// (`m` is the first sample's measurement): the car's speed and the flywheel's are
    /// known before the driver brakes, so a controller may have its plan ready. Not
    /// counted in the per-sample compute time. Default: nothing.
    fn prepare(&mut self, _m: &Measurement) {}

    /// Samples so far whose QP the bounded real-time step missed (the MPC's, see
    /// [`MissPolicy`]); None for a control law that solves no QP.
    fn missed_samples(&self) -> Option<usize> {
        None
    }

    /// Samples so far whose QP ran on the linearisation of an earlier sample (the MPC's
    /// multi-level iteration); None for a control law that solves no QP.
    fn kept_linearisations(&self) -> Option<usize> {
        None
    }

    /// Whether the last step ran a QP (the MPC's: not a clamp); None for a control law
    /// that runs none.
    fn last_step_ran_qp(&self) -> Option<bool> {
        None
    }
}

/// The held command the simulator sees: a constant between samples.
struct Held {
    bits: AtomicU64,
}

impl Held {
    fn new(v: f64) -> Held {
        Held {
            bits: AtomicU64::new(v.to_bits()),
        }
    }
    fn set(&self, v: f64) {
        self.bits.store(v.to_bits(), Ordering::Relaxed);
    }
    fn get(&self) -> f64 {
        f64::from_bits(self.bits.load(Ordering::Relaxed))
    }
}

impl ClutchController for Held {
    fn command(&self, _input: &ControlInput, _f_max: f64) -> f64 {
        self.get()
    }
    fn error(&self, _slip: f64) -> f64 {
        0.0
    }
    fn spec(&self) -> String {
        "sampled".into()
    }
}

/// One sample of a closed-loop run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoopSample {
    /// Time since the trigger, s.
    pub t_s: f64,
    /// The command held from this sample on, N (after the actuator's clamp).
    pub command_n: f64,
    /// The true slip at the sample, rad/s.
    pub slip_rad_s: f64,
    /// The slip the controller's nominal model computes from the noisy measurement, rad/s.
    pub measured_slip_rad_s: f64,
}

/// A closed-loop run: the plant's result judged by the constraint set, and what the
/// controller did at each sample.
#[derive(Debug, Clone)]
pub struct LoopRun {
    /// The plant's run (the simulator's result).
    pub result: SimResult,
    /// Every constraint judged on it.
    pub verdict: Verdict,
    /// The problem's objective on the run (lock-up time for min-time, slip loss for
    /// min-dissipation, ...).
    pub objective: f64,
    /// One entry per sample while the clutch slipped.
    pub samples: Vec<LoopSample>,
    /// Compute time of each sample's controller step, on the wall and the thread's CPU
    /// clock (the measurement is not counted).
    pub compute: Vec<StepTime>,
    /// Of those, the steps whose QP the bounded real-time step missed
    /// ([`SampledController::missed_samples`]).
    pub missed_samples: Option<usize>,
    /// Of those, the steps whose QP ran on an earlier sample's linearisation
    /// ([`SampledController::kept_linearisations`]).
    pub kept_linearisations: Option<usize>,
}

/// Runs `controller` in the sampled loop on `scenario`'s true plant from the trigger to
/// the end of the event, judged by `set` and scored by `goal`.
pub fn run_loop(
    scenario: &LoopScenario,
    controller: &mut dyn SampledController,
    settings: &LoopSettings,
    set: &ConstraintSet,
    goal: Objective,
) -> Result<LoopRun, KersError> {
    let num = |e| KersError::integration("the closed-loop plant", e);
    let periods = scenario.setup.horizon_s / settings.sample_s();
    if periods > MAX_SAMPLES {
        return Err(KersError::Input(InputError::new(
            "--sample-ms",
            format!("{}", settings.sample_s() * 1e3),
            format!(
                "a sample period that gives at most {MAX_SAMPLES:e} samples over the {} s horizon",
                scenario.setup.horizon_s
            ),
        )));
    }
    let held = Held::new(0.0);
    let opts = SimOptions::default();
    let mut sim = Simulation::new(&scenario.setup, &held, &opts);
    sim.advance_to(0.0).map_err(num)?;
    let mut noise = scenario.noise(settings.seed());
    let f_max = scenario.setup.plant.f_max;
    let model = &scenario.model;
    let (mut samples, mut compute) = (Vec::new(), Vec::new());
    let mut pending = 0.0;
    for k in 1.. {
        let snap = sim.snapshot();
        if sim.is_done() || !snap.event_live || snap.phase != Phase::Slip {
            break;
        }
        let (n_w, n_f) = noise.draw();
        let m = Measurement {
            t: snap.t,
            w_w: snap.w_w + n_w,
            w_f: snap.w_f + n_f,
            applied_force: snap.applied_force,
        };
        if k == 1 {
            controller.prepare(&m);
        }
        let (u, mut time) = timed(|| controller.command(&m));
        time.ran_qp = controller.last_step_ran_qp();
        if !u.is_finite() {
            return Err(KersError::Numerical(format!(
                "the controller commanded {u} N at t = {:.4} s (scenario {})",
                snap.t, scenario.name
            )));
        }
        let u = u.clamp(0.0, f_max);
        compute.push(time);
        let acting = if settings.delay() {
            std::mem::replace(&mut pending, u)
        } else {
            u
        };
        held.set(acting);
        samples.push(LoopSample {
            t_s: snap.t,
            command_n: held.get(),
            slip_rad_s: scenario.setup.plant.slip(snap.w_w, snap.w_f, snap.tau),
            measured_slip_rad_s: model.slip(m.w_w, m.w_f, model.slip_ratio()),
        });
        sim.advance_to(k as f64 * settings.sample_s())
            .map_err(num)?;
    }
    sim.advance_to(f64::INFINITY).map_err(num)?;
    let result = sim.finish();
    let verdict = set.judge(&scenario.setup.plant, &result, SIM_TOLERANCE);
    Ok(LoopRun {
        objective: goal.value_of_run(&result),
        result,
        verdict,
        samples,
        compute,
        missed_samples: controller.missed_samples(),
        kept_linearisations: controller.kept_linearisations(),
    })
}
