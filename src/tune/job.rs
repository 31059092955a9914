//! `tune` as one job: find the ratio (from the optimum when the problem has one), tune,
//! and measure the gap to the optimum; with `robust`, tune the worst case over the
//! scenario set and show how the nominal tuning fares on the same set.

use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::error::KersError;
use crate::ocp::solve::{solve_problem_observed, Solution, SolveObserver, Status};
use crate::problem::bounds;
use crate::problem::constraints::Verdict;
use crate::problem::{Choice, Problem, Provenance, Sense};
use crate::sim::simulate::SimSetup;
use crate::tune::cost::{Evaluation, Evaluator, Metric};
use crate::tune::gains::{ControllerKind, Gains};
use crate::tune::optimise::{
    robust_scenarios, tune, Method, RobustScenario, TuneObserver, TuneRun, TuneSettings,
};
use crate::tune::ratio::{choose, ChosenBy};

/// The optimum a tuned controller is measured against.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Optimum {
    /// Its CFT ratio index j.
    pub cft_index: usize,
    /// Its gear.
    pub gear: usize,
    /// The OCP's status on it (only a solved optimum is compared with).
    pub status: Status,
    /// Its objective, in the problem's objective unit; null unless solved.
    pub objective: Option<f64>,
}

/// One robust scenario with the two tunings' costs on it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustRow {
    /// The scenario's friction, mass and initial-speed factors (flattened into the row).
    #[serde(flatten)]
    pub scenario: RobustScenario,
    /// The nominal tuning's cost on the scenario: the tuner's cost (the metric plus any
    /// penalty), in the report's unit.
    pub nominal_tuning_cost: f64,
    /// The robust tuning's cost on the scenario, in the same unit.
    pub robust_tuning_cost: f64,
    /// The nominal tuning meets every constraint on the scenario.
    pub nominal_tuning_feasible: bool,
    /// The robust tuning meets every constraint on the scenario.
    pub robust_tuning_feasible: bool,
}

/// How the nominal and the robust tunings compare over the scenario set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustReport {
    /// Gains tuned on the nominal scenario alone.
    pub nominal_gains: Gains,
    /// Gains tuned for the worst case over the set.
    pub robust_gains: Gains,
    /// The nominal tuning's worst cost over the set (the highest when minimised, the
    /// lowest when maximised), penalties included, in the report's unit.
    pub nominal_tuning_worst_cost: f64,
    /// The robust tuning's worst cost over the set.
    pub robust_tuning_worst_cost: f64,
    /// The nominal tuning's cost on the nominal scenario.
    pub nominal_tuning_nominal_cost: f64,
    /// The robust tuning's cost on the nominal scenario.
    pub robust_tuning_nominal_cost: f64,
    /// In how many scenarios the nominal tuning meets every constraint.
    pub nominal_tuning_feasible_scenarios: usize,
    /// In how many scenarios the robust tuning meets every constraint.
    pub robust_tuning_feasible_scenarios: usize,
    /// Each scenario of the set with both tunings' costs on it.
    pub scenarios: Vec<RobustRow>,
}

/// Where the wall time of a `tune` went.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuneTiming {
    /// The whole job, s.
    pub wall_time_s: f64,
    /// Solving the OCP for the optimum, s (about 0 when there is none to solve).
    pub optimum_solve_s: f64,
    /// The tuning: the robust scenario set, the tuner's runs (both tunings when robust)
    /// and their flat ranges, s.
    pub tune_s: f64,
}

/// Everything `tune` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuneReport {
    /// The problem's name.
    pub problem: String,
    /// The `--set` overrides and the content hash of the problem tuned.
    pub provenance: Provenance,
    /// The controller family tuned.
    pub controller: ControllerKind,
    /// The tuner's method.
    pub method: Method,
    /// What the gains were tuned for: the objective's name ("min-time", ...) or a
    /// metric's ("event-time", ...).
    pub metric: &'static str,
    /// Unit of `objective`, `penalty`, the costs and `optimum_cost`: "s", "J" or "km/h".
    pub unit: &'static str,
    /// Whether the metric is minimised or maximised.
    pub sense: Sense,
    /// The CFT ratio index j tuned on ([`crate::tune::ratio`]: the one asked for, else
    /// the optimum's, else the scenario's).
    pub cft_index: usize,
    /// Its CFT ratio tau_k,j (−).
    pub tau_k: f64,
    /// The gear tuned in, chosen as the ratio is.
    pub gear: usize,
    /// Where the ratio and the gear came from (`cft_source`, `gear_source`).
    #[serde(flatten)]
    pub chosen_by: ChosenBy,
    /// Tuned for the worst case over the robust scenario set (`robust_report` then
    /// compares).
    pub robust: bool,
    /// Gains, cost (the worst case when robust, penalties included), effort and
    /// argmin's termination, as the tuner reports them.
    #[serde(flatten)]
    pub run: TuneRun,
    /// The tuned controller on the nominal scenario.
    pub evaluation: Evaluation,
    /// The problem's objective for the tuned gains, in its unit, without any penalty (the
    /// worst case when robust).
    pub objective: Option<f64>,
    /// The penalty for missed constraints inside `cost` (0 when feasible).
    pub penalty: f64,
    /// Do the tuned gains meet every constraint (on the worst scenario when robust)?
    pub feasible: bool,
    /// The one constraint set's verdict on the tuned gains (the worst scenario when
    /// robust): which constraints are missed, by how much and when.
    pub constraints: Verdict,
    /// When no gains can meet the constraints, the physical bound that says so.
    pub diagnosis: Option<String>,
    /// The OCP on the ratio and gear tuned on; null when the metric is not the problem's
    /// objective or the problem has none.
    pub optimum: Option<Optimum>,
    /// The optimum's objective (null when there is none, it did not solve, or the metric
    /// is not the problem's objective).
    pub optimum_cost: Option<f64>,
    /// (tuned − optimum)/|optimum| on the nominal scenario, in the bad direction.
    pub gap_to_optimum_rel: Option<f64>,
    /// How the nominal and the robust tunings compare over the scenario set (null unless
    /// robust).
    pub robust_report: Option<RobustReport>,
    /// Where the time went.
    pub timing: TuneTiming,
}

/// Options of a tune job.
#[derive(Debug, Clone)]
pub struct TuneJob {
    /// The controller family to tune.
    pub kind: ControllerKind,
    /// Method, iteration limit, bounds and start gains of the tuner.
    pub settings: TuneSettings,
    /// What to tune for (None: the problem's objective, or event-time when it has none).
    pub metric: Option<Metric>,
    /// The CFT ratio index j to tune on (None: the optimum's when there is one, else the
    /// scenario's).
    pub cft: Option<usize>,
    /// The gear to tune in (None: chosen as the ratio is).
    pub gear: Option<usize>,
    /// Tune for the worst case over the robust scenario set ([`robust_scenarios`]), and
    /// compare with the nominal tuning.
    pub robust: bool,
}

/// The optimum on the given (or every) ratio and gear; None without an objective.
pub fn optimum_for(
    problem: &Problem,
    cft: Option<usize>,
    gear: Option<usize>,
) -> Result<Option<Solution>, KersError> {
    optimum_for_observed(problem, cft, gear, &())
}

/// [`optimum_for`], its solve watched by `observer`.
pub fn optimum_for_observed(
    problem: &Problem,
    cft: Option<usize>,
    gear: Option<usize>,
    observer: &dyn SolveObserver,
) -> Result<Option<Solution>, KersError> {
    if problem.file().objective.is_none() {
        return Ok(None);
    }
    solve_problem_observed(
        problem,
        cft.map(Choice::One),
        gear.map(Choice::One),
        observer,
    )
    .map(Some)
}

/// Runs `job` on `problem`: on the ratio and gear of [`choose`] (the optimum's unless
/// the job names them), tunes, judges the
/// tuned gains by the constraint set (on the worst robust scenario when robust) and
/// measures the gap to the optimum. `observer` watches the tuner.
///
/// # Errors
///
/// Bad input (a ratio or gear the car cannot be in at the trigger, start gains outside
/// the bounds, a robust speed factor that leaves the admissible gears) or a failed
/// integration or solve.
pub fn run_tune(
    problem: &Problem,
    job: &TuneJob,
    observer: Arc<dyn TuneObserver>,
) -> Result<TuneReport, KersError> {
    let t0 = Instant::now();
    let chosen = choose(problem, job.cft, job.gear)?;
    let optimum = match job.metric {
        None | Some(Metric::Objective) => chosen.optimum(problem, &())?.map(|(_, c)| c),
        Some(_) => None,
    };
    let optimum_solve_s = t0.elapsed().as_secs_f64();
    let (cft, gear) = chosen.args();
    let ev = Evaluator::new(problem, cft, gear, job.metric)?;
    let t1 = Instant::now();
    let scen = if job.robust {
        robust_scenarios(problem, &ev)?
    } else {
        Vec::new()
    };
    let setups: Vec<SimSetup> = scen.iter().map(|s| s.setup.clone()).collect();
    let run = tune(&ev, job.kind, &setups, &job.settings, observer.clone())?;
    let robust_report = if job.robust {
        let nominal = tune(&ev, job.kind, &[], &job.settings, observer)?;
        Some(robust_comparison(&ev, job.kind, &scen, &nominal, &run)?)
    } else {
        None
    };
    let tune_s = t1.elapsed().as_secs_f64();
    let tuned = job.kind.controller(&run.gain_vector);
    let evaluation = ev.evaluate(&tuned)?;
    // Judged where the cost was: the nominal run, or the worst robust scenario.
    let judged_setup = if setups.is_empty() {
        ev.setup.clone()
    } else {
        setups[ev.worst_on(&setups, &tuned)?.0].clone()
    };
    let (judged, verdict) = ev.judge(&judged_setup, &tuned)?;
    let diagnosis = if verdict.met {
        None
    } else {
        bounds::explain(
            &judged_setup.plant,
            &judged_setup,
            &ev.opts,
            &ev.spec.limits,
        )
        .map_err(|e| KersError::integration("the physical bounds", e))?
        .0
    };
    let optimum_cost = optimum
        .as_ref()
        .filter(|c| c.status.is_solved())
        .and_then(|c| c.objective);
    let gap = optimum_cost
        .zip(evaluation.objective)
        .map(|(o, v)| ev.gap(v, o));
    let p = ev.plant();
    Ok(TuneReport {
        problem: problem.name().to_string(),
        provenance: problem.provenance().clone(),
        controller: job.kind,
        method: job.settings.method(),
        metric: ev.spec.label,
        unit: ev.spec.unit,
        sense: ev.sense(),
        cft_index: p.cft_index,
        tau_k: p.tau_k,
        gear: p.gear,
        chosen_by: chosen.by,
        robust: job.robust,
        run,
        evaluation,
        objective: judged.objective,
        penalty: judged.penalty,
        feasible: verdict.met,
        constraints: verdict,
        diagnosis,
        optimum: optimum.map(|c| Optimum {
            cft_index: c.cft_index,
            gear: c.gear,
            status: c.status,
            objective: c.objective,
        }),
        optimum_cost,
        gap_to_optimum_rel: gap,
        robust_report,
        timing: TuneTiming {
            wall_time_s: t0.elapsed().as_secs_f64(),
            optimum_solve_s,
            tune_s,
        },
    })
}

fn robust_comparison(
    ev: &Evaluator,
    kind: ControllerKind,
    scen: &[RobustScenario],
    nominal: &TuneRun,
    robust: &TuneRun,
) -> Result<RobustReport, KersError> {
    let cn = kind.controller(&nominal.gain_vector);
    let cr = kind.controller(&robust.gain_vector);
    let rows: Vec<RobustRow> = scen
        .par_iter()
        .map(|s| {
            let (n, r) = (
                ev.evaluate_on(&s.setup, &cn)?,
                ev.evaluate_on(&s.setup, &cr)?,
            );
            Ok(RobustRow {
                scenario: s.clone(),
                nominal_tuning_cost: n.cost,
                robust_tuning_cost: r.cost,
                nominal_tuning_feasible: n.feasible(),
                robust_tuning_feasible: r.feasible(),
            })
        })
        .collect::<Result<_, KersError>>()?;
    let worst = |f: fn(&RobustRow) -> f64| {
        let it = rows.iter().map(f);
        if ev.spec.minimise {
            it.fold(f64::NEG_INFINITY, f64::max)
        } else {
            it.fold(f64::INFINITY, f64::min)
        }
    };
    Ok(RobustReport {
        nominal_gains: nominal.gains,
        robust_gains: robust.gains,
        nominal_tuning_worst_cost: worst(|r| r.nominal_tuning_cost),
        robust_tuning_worst_cost: worst(|r| r.robust_tuning_cost),
        nominal_tuning_nominal_cost: ev.evaluate(&cn)?.cost,
        robust_tuning_nominal_cost: ev.evaluate(&cr)?.cost,
        nominal_tuning_feasible_scenarios: rows
            .iter()
            .filter(|r| r.nominal_tuning_feasible)
            .count(),
        robust_tuning_feasible_scenarios: rows.iter().filter(|r| r.robust_tuning_feasible).count(),
        scenarios: rows,
    })
}
