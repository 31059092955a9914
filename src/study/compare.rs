//! `compare`: the optimum, the report's baselines and the tuned P, PI and PID on one
//! problem and one (ratio, gear), measured the same way by the simulator.

use rayon::prelude::*;
use serde::Serialize;

use crate::error::{InputError, KersError};
use crate::ocp::solve::{force_profile, resimulation_setup, Solution, SolveObserver, Status};
use crate::problem::constraints::{ConstraintCheck, Verdict, RESIMULATION_TOLERANCE};
use crate::problem::{Problem, Provenance, Sense};
use crate::sim::simulate::{EndReason, Sample, SimResult};
use crate::study::{study_controllers, Named, RowKind};
use crate::tune::cost::{Evaluation, Evaluator};
use crate::tune::gains::ControllerKind;
use crate::tune::ratio::{choose_observed, ChosenBy};

/// Samples per run for the overlay plots.
const PLOT_SAMPLES: f64 = 2000.0;

/// One row of the comparison table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CompareRow {
    /// The row's name: `optimum`, the baseline's spec (`p:50`), or `tuned p`, `tuned pi`,
    /// `tuned pid`.
    pub name: String,
    /// What the row is.
    pub kind: RowKind,
    /// The family a tuned row was tuned in.
    #[serde(skip)]
    pub tuned: Option<ControllerKind>,
    /// The full spec (round-trips through `--controller`).
    pub controller: String,
    /// The spec with gains rounded, for the table.
    #[serde(skip)]
    pub controller_short: String,
    /// Why the KERS event ended.
    pub end_reason: EndReason,
    /// Time from the trigger to lock-up, s (null: it never locks).
    pub lockup_time_s: Option<f64>,
    /// Time to the target (full charge / discharge end), None when it is not reached.
    pub time_to_target_s: Option<f64>,
    /// Clutch slip loss up to lock-up (to the end of the run if it never locks), J.
    pub slip_loss_j: f64,
    /// Flywheel energy gained (charge) or released (discharge).
    pub energy_exchanged_j: f64,
    /// Highest clamping force F_N applied while slipping, N (null: the clutch never
    /// slipped, as when it locks at the trigger; a locked clutch holds F_N,max).
    pub peak_normal_force_n: Option<f64>,
    /// Step in vehicle acceleration at lock-up, m/s² (the jerk the driver feels).
    pub lockup_accel_step_m_s2: Option<f64>,
    /// The problem's objective, in its unit, without any penalty (the OCP's value for the
    /// optimum); null for a time to a target the run never reaches.
    pub objective: Option<f64>,
    /// Meets every constraint of the problem (the optimum: solved, and its profile
    /// re-simulated meets them at the mesh tolerance).
    pub feasible: bool,
    /// (row − optimum)/|optimum| of the objective, in the bad direction (>= 0 when the
    /// optimum is better); null unless the row is feasible and the optimum solved.
    pub gap_to_optimum_rel: Option<f64>,
    /// The one constraint set's verdict, one check per constraint.
    pub constraints: Vec<ConstraintCheck>,
    /// Why the row is not measured against the optimum, in words: the constraints it
    /// misses, worst first, by how much and when (for the optimum also an OCP that did
    /// not solve); null when it meets every constraint.
    pub missed: Option<String>,
    /// What to know about the row (a tuned gain on a bound of the search).
    pub note: Option<String>,
}

/// A row and its trajectory.
#[derive(Debug, Clone)]
pub struct CompareRun {
    /// The row of the table.
    pub row: CompareRow,
    /// Its trajectory, a sample every 1/2000 of the horizon (for the overlay plots).
    pub samples: Vec<Sample>,
}

/// Everything `compare` reports: the optimum, the baselines and the tuned controllers on
/// the optimum's (or the asked) ratio and gear.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// The problem's name.
    pub problem: String,
    /// The `--set` overrides and the content hash of the problem compared.
    pub provenance: Provenance,
    /// The objective's name (`min-time`, `min-dissipation`, ...).
    pub objective_name: &'static str,
    /// Unit of the objective: "s", "J" or "km/h".
    pub unit: &'static str,
    /// Whether the objective is minimised or maximised.
    pub sense: Sense,
    /// The CFT ratio index j every row runs on (see [`crate::tune::ratio`]).
    pub cft_index: usize,
    /// Its CFT ratio tau_k,j (−).
    pub tau_k: f64,
    /// The gear every row runs in.
    pub gear: usize,
    /// Where the ratio and the gear came from (`cft_source`, `gear_source`).
    #[serde(flatten)]
    pub chosen_by: ChosenBy,
    /// The problem's baseline controller (the report's p:50).
    pub baseline_controller: String,
    /// The OCP's status on that ratio and gear.
    pub optimum_status: Status,
    /// Why the optimum is not solved, in the user's terms (null when it is).
    pub optimum_reason: Option<String>,
    /// The rows, the optimum first (when it has a profile), then the baselines and the
    /// tuned.
    pub rows: Vec<CompareRow>,
    /// The rows with their trajectories (not in the JSON).
    #[serde(skip)]
    pub runs: Vec<CompareRun>,
    /// The OCP's solution the optimum was taken from (not in the JSON).
    #[serde(skip)]
    pub solution: Solution,
}

/// A controller's full spec and its rounded form for the table.
type Specs = (String, String);

/// One row from an evaluation and the verdict on its run.
fn row_of(name: &str, kind: RowKind, c: Specs, e: &Evaluation, v: Verdict) -> CompareRow {
    CompareRow {
        name: name.into(),
        kind,
        tuned: None,
        controller: c.0,
        controller_short: c.1,
        end_reason: e.end_reason,
        lockup_time_s: e.lockup_time_s,
        time_to_target_s: e.reached_target.then_some(e.time_to_target_s).flatten(),
        slip_loss_j: e.slip_loss_j,
        energy_exchanged_j: e.energy_exchanged_j,
        peak_normal_force_n: e.peak_normal_force_n,
        lockup_accel_step_m_s2: e.lockup_accel_step_m_s2,
        objective: e.objective,
        feasible: v.met,
        gap_to_optimum_rel: None,
        missed: (!v.met).then(|| v.summary()),
        constraints: v.checks,
        note: None,
    }
}

/// The stages of a comparison, in the order they run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CompareStage {
    /// The OCP on the problem's (or the asked) ratios and gears.
    Optimum,
    /// Nelder–Mead tuning of P, PI and PID on the optimum's ratio and gear.
    Tuning,
    /// The optimum re-simulated, the baselines and the tuned controllers simulated.
    Simulations,
}

impl CompareStage {
    /// What the stage does, in a few words.
    pub fn name(self) -> &'static str {
        match self {
            CompareStage::Optimum => "optimum",
            CompareStage::Tuning => "tuning P, PI, PID",
            CompareStage::Simulations => "simulations",
        }
    }
}

/// Watches a [`compare_observed`] run without changing it (a progress display). Called
/// from worker threads; every method defaults to nothing.
pub trait CompareObserver: Sync {
    /// A stage begins.
    fn stage(&self, _stage: CompareStage) {}
    /// During [`CompareStage::Optimum`]: `done` of `total` combinations solved.
    fn combination_done(&self, _done: usize, _total: usize) {}
}

/// The observer that watches nothing.
impl CompareObserver for () {}

/// The optimum stage's solve, reported to a compare observer.
struct OptimumStage<'a>(&'a dyn CompareObserver);

impl SolveObserver for OptimumStage<'_> {
    fn combination_done(&self, done: usize, total: usize) {
        self.0.combination_done(done, total);
    }
}

/// Runs the comparison. `cft`/`gear` None: the optimum's (see [`crate::tune::ratio`]).
pub fn compare(
    problem: &Problem,
    cft: Option<usize>,
    gear: Option<usize>,
) -> Result<Comparison, KersError> {
    compare_observed(problem, cft, gear, &())
}

/// [`compare`], with `observer` told of each stage (and of the optimum's combinations).
/// The result is the same whatever the observer.
pub fn compare_observed(
    problem: &Problem,
    cft: Option<usize>,
    gear: Option<usize>,
    observer: &dyn CompareObserver,
) -> Result<Comparison, KersError> {
    if problem.file().objective.is_none() {
        return Err(InputError::new(
            "objective",
            "null",
            "compare needs a problem with an objective (min-time-charge, ...)",
        )
        .into());
    }
    if let (Some(_), _) | (_, Some(_)) = (cft, gear) {
        // A ratio or gear asked for must be one the car can be in (docs/model.md §5).
        problem.admissible_plant(cft, gear, &problem.trigger_state()?)?;
    }
    observer.stage(CompareStage::Optimum);
    let stage = OptimumStage(observer);
    let chosen = choose_observed(problem, cft, gear, &stage)?;
    let (sol, comb) = chosen
        .optimum(problem, &stage)?
        .ok_or_else(|| KersError::Numerical("no optimum to compare with".into()))?;
    let (cft, gear) = chosen.args();
    let ev = Evaluator::new(problem, cft, gear, None)?;
    let dt = ev.setup.horizon_s / PLOT_SAMPLES;
    let mut runs = Vec::new();
    let opt_value = comb.status.is_solved().then_some(comb.objective).flatten();
    if !comb.profile.is_empty() {
        let setup = resimulation_setup(&ev.setup, &comb);
        let (e, r) = ev.run_recorded(&setup, &force_profile(&comb), dt)?;
        let spec = format!("OCP ({})", comb.status.label());
        let verdict = ev
            .spec
            .limits
            .judge(&setup.plant, &r, RESIMULATION_TOLERANCE);
        let mut row = row_of(
            "optimum",
            RowKind::Optimum,
            (spec.clone(), spec),
            &e,
            verdict,
        );
        if let Some(v) = opt_value {
            row.objective = Some(v);
        }
        if !comb.status.is_solved() {
            let status = format!("the OCP did not solve ({})", comb.status.label());
            row.missed = Some(match row.missed {
                Some(m) => format!("{status}; {m}"),
                None => status,
            });
            row.feasible = false;
        }
        runs.push(CompareRun {
            row,
            samples: r.samples,
        });
    }
    observer.stage(CompareStage::Tuning);
    let named = study_controllers(
        &ev,
        &[ControllerKind::P, ControllerKind::Pi, ControllerKind::Pid],
    )?;
    observer.stage(CompareStage::Simulations);
    let sims: Vec<(&Named, Specs, Evaluation, SimResult)> = named
        .par_iter()
        .map(|n| {
            let c = &n.controller;
            let (e, r) = ev.run_recorded(&ev.setup, c, dt)?;
            Ok((n, (c.to_string(), c.short_spec()), e, r))
        })
        .collect::<Result<_, KersError>>()?;
    for (n, c, e, r) in sims {
        let verdict = ev.verdict(ev.plant(), &r);
        let mut row = row_of(&n.name, n.kind, c, &e, verdict);
        row.tuned = n.tuned;
        let notes: Vec<String> = n
            .at_bounds
            .iter()
            .map(|b| format!("{b} of the tuner's search (tune --bounds widens it)"))
            .collect();
        row.note = (!notes.is_empty()).then(|| notes.join("; "));
        runs.push(CompareRun {
            row,
            samples: r.samples,
        });
    }
    if let Some(o) = opt_value {
        for run in runs.iter_mut().filter(|r| r.row.feasible) {
            run.row.gap_to_optimum_rel = run.row.objective.map(|v| ev.gap(v, o));
        }
    }
    let p = ev.plant();
    Ok(Comparison {
        problem: problem.name().into(),
        provenance: problem.provenance().clone(),
        objective_name: ev.spec.label,
        unit: ev.spec.unit,
        sense: ev.sense(),
        cft_index: p.cft_index,
        tau_k: p.tau_k,
        gear: p.gear,
        chosen_by: chosen.by,
        baseline_controller: problem.controller().to_string(),
        optimum_status: comb.status,
        optimum_reason: comb.reason.clone(),
        rows: runs.iter().map(|r| r.row.clone()).collect(),
        runs,
        solution: sol,
    })
}
