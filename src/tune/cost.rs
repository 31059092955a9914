//! What a tuned controller is judged by: the problem's own objective (docs/model.md §7) with
//! its constraints as penalties, or, for a scenario without an objective, a named metric.
//! One [`Evaluator`] per (problem, ratio, gear) holds the simulator set-up; evaluating a
//! controller is one simulation, allocation-free.

use std::fmt;
use std::str::FromStr;

use rayon::prelude::*;
use serde::Serialize;

use crate::error::{InputError, KersError};
use crate::model::plant::{Direction, Plant};
use crate::problem::constraints::{ConstraintSet, Verdict, SIM_TOLERANCE};
use crate::problem::{Objective, Problem, Sense, TriggerState};
use crate::sim::controller::Controller;
use crate::sim::simulate::{simulate, EndReason, SimOptions, SimResult, SimSetup};

/// Weight of a constraint violation, in units of the objective's scale (the baseline's
/// value): large enough that a feasible controller always beats an infeasible one of
/// similar objective, small enough to keep the cost surface usable for Nelder–Mead.
const PENALTY_WEIGHT: f64 = 10.0;
/// Step added to any violation, so that "barely infeasible" is never "almost free".
const PENALTY_STEP: f64 = 0.1;

/// A summary metric of one simulation, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Metric {
    /// The problem's objective (with its constraints as penalties).
    Objective,
    /// Time from the trigger to the problem's target flywheel speed (by default full
    /// charge, or the discharge end fraction left), or to the end of the KERS event when
    /// the run never reaches it, s. Minimised.
    EventTime,
    /// Time from the trigger to lock-up, s. Minimised.
    LockupTime,
    /// Clutch slip loss up to lock-up, J. Minimised.
    SlipLoss,
    /// Flywheel energy gained (charge) or released (discharge) by the end of the horizon,
    /// J. Maximised.
    EnergyExchanged,
    /// Vehicle speed at the end of the horizon, km/h. Maximised.
    FinalSpeed,
}

/// The names `--metric` accepts, for messages.
pub const METRIC_NAMES: &str =
    "objective, event-time, lockup-time, slip-loss, energy-exchanged, final-speed";

impl Metric {
    /// The metric's name as `--metric` takes it and the JSON shows it (kebab-case).
    pub fn name(self) -> &'static str {
        match self {
            Metric::Objective => "objective",
            Metric::EventTime => "event-time",
            Metric::LockupTime => "lockup-time",
            Metric::SlipLoss => "slip-loss",
            Metric::EnergyExchanged => "energy-exchanged",
            Metric::FinalSpeed => "final-speed",
        }
    }
}

impl Metric {
    /// (minimised, unit, name) of the metric; for [`Metric::Objective`] those of the
    /// problem's objective `goal` (event-time's when it has none).
    pub fn scoring(self, goal: Option<Objective>) -> (bool, &'static str, &'static str) {
        match (self, goal) {
            (Metric::Objective, Some(g)) => (g.minimises(), g.unit(), g.name()),
            (Metric::Objective, None) | (Metric::EventTime, _) => (true, "s", "event-time"),
            (Metric::LockupTime, _) => (true, "s", "lockup-time"),
            (Metric::SlipLoss, _) => (true, "J", "slip-loss"),
            (Metric::EnergyExchanged, _) => (false, "J", "energy-exchanged"),
            (Metric::FinalSpeed, _) => (false, "km/h", "final-speed"),
        }
    }
}

impl fmt::Display for Metric {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Metric {
    type Err = InputError;
    fn from_str(s: &str) -> Result<Self, InputError> {
        Ok(match s {
            "objective" => Metric::Objective,
            "event-time" => Metric::EventTime,
            "lockup-time" => Metric::LockupTime,
            "slip-loss" => Metric::SlipLoss,
            "energy-exchanged" => Metric::EnergyExchanged,
            "final-speed" => Metric::FinalSpeed,
            _ => {
                return Err(InputError::new(
                    "--metric",
                    s,
                    format!("one of {METRIC_NAMES}"),
                ))
            }
        })
    }
}

/// What the cost is: an objective with a sense, a unit and constraints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CostSpec {
    /// What is measured: the problem's objective or a named metric.
    pub metric: Metric,
    /// The OCP goal when the metric is the problem's objective.
    pub goal: Option<Objective>,
    /// The problem's one constraint set, "baseline" resolved on this combination.
    pub limits: ConstraintSet,
    /// True when lower is better (the objective's sense, or the metric's).
    pub minimise: bool,
    /// Unit of the value, the penalty and the cost: "s", "J" or "km/h" (the objective's
    /// unit for [`Metric::Objective`]).
    pub unit: &'static str,
    /// Name shown to the user ("min-time", "event-time", ...).
    pub label: &'static str,
}

/// One simulation, summarised.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Evaluation {
    /// Why the KERS event ended.
    pub end_reason: EndReason,
    /// The run reached the target flywheel speed (the constraint set's target when there
    /// is one, else the event's own end: full charge, or the discharge end fraction).
    pub reached_target: bool,
    /// Time from the trigger to lock-up, s (0 when the clutch locks at the trigger; null:
    /// it never locks).
    pub lockup_time_s: Option<f64>,
    /// Time from the trigger to the end of the KERS event, s (the horizon when the event
    /// is still on there).
    pub event_time_s: f64,
    /// When the run reached the target flywheel speed (null: never, or no target).
    pub time_to_target_s: Option<f64>,
    /// Clutch slip loss up to lock-up (to the end of the run if it never locks), J.
    pub slip_loss_j: f64,
    /// Flywheel energy 1/2 J_f w_f² at the end of the run, J.
    pub flywheel_energy_j: f64,
    /// Flywheel energy gained (charge) or released (discharge) between the trigger and
    /// the end of the run, J: positive when the KERS did its work.
    pub energy_exchanged_j: f64,
    /// Vehicle speed at the end of the run, km/h.
    pub final_speed_kmh: f64,
    /// Highest vehicle speed from the trigger on, km/h.
    pub peak_speed_kmh: f64,
    /// Highest clamping force F_N applied while slipping, N (null: the clutch never
    /// slipped, as when it locks at the trigger; a locked clutch holds F_N,max).
    pub peak_normal_force_n: Option<f64>,
    /// Step in vehicle acceleration at lock-up, |a_after − a_before|, m/s² (null: no
    /// lock-up).
    pub lockup_accel_step_m_s2: Option<f64>,
    /// The metric's raw value, in its unit, without any penalty (what the tuner ranks,
    /// with the penalty; a time to the target is the event's end when it misses it).
    pub value: f64,
    /// The objective as a user reads it: the value, but none for a time to a target the
    /// run never reaches.
    pub objective: Option<f64>,
    /// Total constraint violation (relative, 0 when feasible).
    pub violation: f64,
    /// The penalty for the violation, in the metric's unit (0 when feasible).
    pub penalty: f64,
    /// The value with the penalty applied in the bad direction (what the tuner ranks).
    pub cost: f64,
}

impl Evaluation {
    /// Does the run meet every constraint?
    pub fn feasible(&self) -> bool {
        self.violation == 0.0
    }
}

/// A controller's worst case over a set of set-ups (the robust scenarios).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorstCase {
    /// The worst set-up's index.
    pub index: usize,
    /// The evaluation there.
    pub evaluation: Evaluation,
    /// On how many of the set-ups the controller meets every constraint.
    pub feasible: usize,
}

/// The simulator set-up and cost of one (problem, ratio, gear).
#[derive(Debug, Clone)]
pub struct Evaluator {
    /// The simulator set-up of the nominal run: the event from the trigger state on this
    /// ratio and gear, with the constraint set armed (rate limit, power cap, target,
    /// budget).
    pub setup: SimSetup,
    /// Integrator options (the problem file's tolerance and step budget).
    pub opts: SimOptions,
    /// What a run is scored by.
    pub spec: CostSpec,
    /// Magnitude of the objective used to scale penalties (the baseline's value).
    pub scale: f64,
    /// The state every run starts from (docs/model.md §5).
    pub trigger: TriggerState,
    /// The problem's baseline controller (the report's p:50), scored on this cost.
    baseline: Option<Evaluation>,
}

impl Evaluator {
    /// The evaluator of `problem` on ratio `cft` and gear `gear` (None: the scenario's).
    /// `metric` None: the problem's objective, or `event-time` when it has none.
    pub fn new(
        problem: &Problem,
        cft: Option<usize>,
        gear: Option<usize>,
        metric: Option<Metric>,
    ) -> Result<Evaluator, KersError> {
        let trigger = problem.trigger_state()?;
        let plant = problem.admissible_plant(cft, gear, &trigger)?;
        let mut setup = problem.event_setup(plant.clone(), &trigger);
        let opts = problem.sim_options(None);
        let metric = metric.unwrap_or(if problem.file().objective.is_some() {
            Metric::Objective
        } else {
            Metric::EventTime
        });
        let num = |e| KersError::integration("the baseline controller's run", e);
        let baseline = simulate(&setup, problem.controller(), &opts).map_err(num)?;
        let goal = match metric {
            Metric::Objective => Some(problem.goal()?),
            _ => None,
        };
        let limits = problem.constraint_set(goal, Some(&baseline));
        limits.arm(&mut setup);
        let (minimise, unit, label) = metric.scoring(goal);
        let mut ev = Evaluator {
            setup,
            opts,
            spec: CostSpec {
                metric,
                goal,
                limits,
                minimise,
                unit,
                label,
            },
            scale: 1.0,
            trigger,
            baseline: None,
        };
        // A window objective's set-up ends at its window (Problem::event_setup).
        let base_run = baseline;
        let value = ev.summarise(&base_run).value;
        if value.abs() > 0.0 && value.is_finite() {
            ev.scale = value.abs();
        }
        ev.baseline = Some(ev.summarise(&base_run));
        Ok(ev)
    }

    /// The baseline controller's evaluation (computed once, in [`Evaluator::new`]).
    pub fn baseline(&self) -> &Evaluation {
        self.baseline
            .as_ref()
            .expect("Evaluator::new scores the baseline")
    }

    /// The plant (CFT ratio, gear, parameters) of the nominal set-up.
    pub fn plant(&self) -> &Plant {
        &self.setup.plant
    }

    /// Simulates one controller and scores it.
    pub fn evaluate(&self, controller: &Controller) -> Result<Evaluation, KersError> {
        self.evaluate_on(&self.setup, controller)
    }

    /// The same evaluation on another set-up (robust scenarios), keeping this cost.
    pub fn evaluate_on(
        &self,
        setup: &SimSetup,
        controller: &Controller,
    ) -> Result<Evaluation, KersError> {
        self.run(setup, controller, &self.opts).map(|(e, _)| e)
    }

    /// The worst evaluation over `setups` (the highest minimised cost; ties to the
    /// lower index) and its index. A failed run on any set-up is an error. The one
    /// worst-case rule of robust tuning and of robust sweeps.
    pub fn worst_on(
        &self,
        setups: &[SimSetup],
        controller: &Controller,
    ) -> Result<(usize, Evaluation), KersError> {
        self.worst_case_on(setups, controller)
            .map(|w| (w.index, w.evaluation))
    }

    /// [`Evaluator::worst_on`], with the number of set-ups on which the controller meets
    /// every constraint.
    pub fn worst_case_on(
        &self,
        setups: &[SimSetup],
        controller: &Controller,
    ) -> Result<WorstCase, KersError> {
        let all: Vec<Evaluation> = setups
            .par_iter()
            .map(|s| self.evaluate_on(s, controller))
            .collect::<Result<_, _>>()?;
        let mut worst: Option<(usize, Evaluation)> = None;
        for (i, e) in all.iter().enumerate() {
            let worse = |w: &Evaluation| self.minimised(e).total_cmp(&self.minimised(w)).is_gt();
            if worst.is_none_or(|(_, w)| worse(&w)) {
                worst = Some((i, *e));
            }
        }
        let (index, evaluation) = worst.ok_or_else(|| {
            KersError::Input(InputError::new(
                "scenarios",
                "none",
                "one or more scenarios",
            ))
        })?;
        Ok(WorstCase {
            index,
            evaluation,
            feasible: all.iter().filter(|e| e.feasible()).count(),
        })
    }

    /// One run on `setup`, scored and judged by the one constraint set.
    pub fn judge(
        &self,
        setup: &SimSetup,
        controller: &Controller,
    ) -> Result<(Evaluation, Verdict), KersError> {
        let (e, r) = self.run(setup, controller, &self.opts)?;
        Ok((e, self.verdict(&setup.plant, &r)))
    }

    /// One run on `setup` with samples every `record_dt` s (for plots), scored.
    pub fn run_recorded(
        &self,
        setup: &SimSetup,
        controller: &Controller,
        record_dt: f64,
    ) -> Result<(Evaluation, SimResult), KersError> {
        let opts = SimOptions {
            record_dt: Some(record_dt),
            ..self.opts
        };
        self.run(setup, controller, &opts)
    }

    fn run(
        &self,
        setup: &SimSetup,
        controller: &Controller,
        opts: &SimOptions,
    ) -> Result<(Evaluation, SimResult), KersError> {
        let r = simulate(setup, controller, opts)
            .map_err(|e| KersError::integration(format!("the run of {controller}"), e))?;
        Ok((self.summarise_on(&setup.plant, &r), r))
    }

    fn summarise(&self, r: &SimResult) -> Evaluation {
        self.summarise_on(&self.setup.plant, r)
    }

    fn summarise_on(&self, p: &Plant, r: &SimResult) -> Evaluation {
        // The one constraint set's relative violations (0 when satisfied), each with a
        // step so that "barely infeasible" is never "almost free".
        let s = &self.spec;
        let (mut violation, target_met) = s.limits.violation(p, r, SIM_TOLERANCE, PENALTY_STEP);
        // Reached the target: the constraint set's word when it has one, else the end
        // of the event.
        let reached = match (s.limits.target_w_f, p.direction) {
            (Some(_), _) => target_met,
            (None, Direction::Charge) => r.end_reason == EndReason::FullCharge,
            (None, Direction::Discharge) => r.end_reason == EndReason::Discharged,
        };
        let exchanged = match p.direction {
            Direction::Charge => r.flywheel_energy_j - r.flywheel_energy_start_j,
            Direction::Discharge => r.flywheel_energy_start_j - r.flywheel_energy_j,
        };
        let value = match (s.metric, s.goal) {
            (Metric::Objective, Some(Objective::MinTime)) | (Metric::EventTime, _) => {
                r.extremes.target_time_s.unwrap_or(r.end_time_s)
            }
            (Metric::Objective, Some(Objective::MinDissipation)) | (Metric::SlipLoss, _) => {
                r.slip_loss_j
            }
            (Metric::Objective, Some(Objective::MaxRecovery)) => r.flywheel_energy_j,
            (Metric::Objective, _) | (Metric::FinalSpeed, _) => r.final_speed_kmh,
            (Metric::LockupTime, _) => r.lockup_time_s.unwrap_or(r.end_time_s),
            (Metric::EnergyExchanged, _) => exchanged,
        };
        let to_target = matches!(
            (s.metric, s.goal),
            (Metric::Objective, Some(Objective::MinTime)) | (Metric::EventTime, _)
        );
        let objective = (!to_target || reached).then_some(value);
        if matches!(s.metric, Metric::LockupTime) && r.lockup_time_s.is_none() {
            violation += PENALTY_STEP + 1.0;
        }
        let penalty = PENALTY_WEIGHT * violation * self.scale;
        let cost = if s.minimise {
            value + penalty
        } else {
            value - penalty
        };
        Evaluation {
            end_reason: r.end_reason,
            reached_target: reached,
            lockup_time_s: r.lockup_time_s,
            event_time_s: r.end_time_s,
            time_to_target_s: r.extremes.target_time_s,
            slip_loss_j: r.slip_loss_j,
            flywheel_energy_j: r.flywheel_energy_j,
            energy_exchanged_j: exchanged,
            final_speed_kmh: r.final_speed_kmh,
            peak_speed_kmh: r.peak_speed_kmh,
            peak_normal_force_n: r.peak_normal_force_n,
            lockup_accel_step_m_s2: r.lockup_accel_step_m_s2,
            value,
            objective,
            violation,
            penalty,
            cost,
        }
    }

    /// The one constraint set's verdict on a run of this evaluator.
    pub fn verdict(&self, plant: &Plant, r: &SimResult) -> Verdict {
        self.spec.limits.judge(plant, r, SIM_TOLERANCE)
    }

    /// Whether the cost is minimised or maximised.
    pub fn sense(&self) -> Sense {
        Sense::of(self.spec.minimise)
    }

    /// `cost` as a quantity to minimise.
    pub fn minimised(&self, e: &Evaluation) -> f64 {
        if self.spec.minimise {
            e.cost
        } else {
            -e.cost
        }
    }

    /// Relative gap of `cost` behind `optimum` (>= 0 when the optimum is better).
    pub fn gap(&self, cost: f64, optimum: f64) -> f64 {
        let d = if self.spec.minimise {
            cost - optimum
        } else {
            optimum - cost
        };
        d / optimum.abs().max(f64::MIN_POSITIVE)
    }
}
