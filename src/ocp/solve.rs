//! Solving a problem: every (CFT ratio, gear) combination in parallel, each from the
//! same trigger state and a simulation of the baseline controller, then ranked
//! (docs/model.md §5, §7).

use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{InputError, KersError};
use crate::model::plant::{Direction, Phase, Plant};
use crate::ocp::sqp::{self, SqpResult, SqpSettings, SqpStatus, SqpTiming, SqpWorkspace};
use crate::ocp::transcription::{Mesh, Transcription};
use crate::problem::bounds;
use crate::problem::constraints::{
    quantity, ConstraintSet, Verdict, RESIMULATION_TOLERANCE, SIM_TOLERANCE, STATE_TOLERANCE,
};
use crate::problem::{Choice, Limit, Objective, Problem, Provenance, Sense, TriggerState};
use crate::sim::controller::{Controller, ForceProfile};
use crate::sim::simulate::{
    simulate, trigger_entry, Entry, Sample, SimOptions, SimResult, SimSetup,
};
use crate::units::{m_s_to_kmh, rad_s_to_rpm};

/// How a combination ended (the statuses of Clarabel's `SolverStatus`, plus the two a
/// problem adds: no SQP was needed to know).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Feasible and KKT-stationary to the tolerances, and its profile re-simulated meets
    /// every constraint.
    Solved,
    /// The SQP iteration limit came first.
    MaxIterations,
    /// No feasible point: a physical bound rules the request out, or the SQP found no
    /// feasible point (a local statement, said so in the reason).
    Infeasible,
    /// The SQP or the QP solver failed, or an optimum did not survive its re-simulation.
    NumericalError,
    /// The SQP converged and its profile re-simulates, but the baseline controller does
    /// better on the same combination, beyond the simulator's accuracy: not the optimum
    /// (the mesh cannot represent the baseline's profile, or the SQP stopped at a local
    /// optimum). Never ranked as solved.
    BaselineBetter,
    /// The gear is not one the car can be in at the trigger speed (docs/model.md §5): never
    /// solved, never ranked.
    Inadmissible,
}

impl Status {
    /// The snake_case name, as in the JSON.
    pub fn name(self) -> &'static str {
        match self {
            Status::Solved => "solved",
            Status::MaxIterations => "max_iterations",
            Status::Infeasible => "infeasible",
            Status::NumericalError => "numerical_error",
            Status::BaselineBetter => "baseline_better",
            Status::Inadmissible => "inadmissible",
        }
    }
    /// In words, for messages: "no combination solved (the first listed: numerical
    /// failure)".
    pub fn label(self) -> &'static str {
        match self {
            Status::Solved => "solved",
            Status::MaxIterations => "iteration limit reached",
            Status::Infeasible => "infeasible",
            Status::NumericalError => "numerical failure",
            Status::BaselineBetter => "worse than its baseline",
            Status::Inadmissible => "inadmissible gear",
        }
    }
    /// Is it [`Status::Solved`]?
    pub fn is_solved(self) -> bool {
        self == Status::Solved
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

/// One row of an optimal profile (phase-1 and phase-2 nodes), SI plus edge units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProfileRow {
    /// Time of the node, s after the trigger.
    pub t_s: f64,
    /// The phase the node belongs to (`off` for the clutch-open phase of max-boost).
    pub phase: Phase,
    /// The clamping force: the optimal F_N while slipping, F_N,max while locked (the
    /// actuator clamps fully at lock-up, docs/model.md §4.1).
    pub normal_force_n: f64,
    /// T_kw, the KERS torque at the wheels on the locked interval that starts at this
    /// node (the last node repeats the last interval's), N m; 0 while slipping or open.
    pub kers_torque_nm: f64,
    /// w_w, wheel speed, rad/s.
    pub w_w_rad_s: f64,
    /// w_f, flywheel speed, rad/s.
    pub w_f_rad_s: f64,
    /// Vehicle speed R_w w_w, km/h.
    pub speed_kmh: f64,
    /// Flywheel speed, rpm.
    pub flywheel_rpm: f64,
    /// Slip s at the CVT's slip bound, rad/s, positive while slipping; 0 when locked or
    /// open.
    pub slip_rad_s: f64,
    /// w_cv, speed of the vehicle-side plate, rad/s (equal to `w_ck_rad_s` when locked).
    pub w_cv_rad_s: f64,
    /// w_ck = tau_k w_f, speed of the KERS-side plate, rad/s.
    pub w_ck_rad_s: f64,
    /// Clutch loss Q since the trigger, J: the slip loss so far on the slip nodes; Q(T1),
    /// the lock-up jump included, on the nodes after lock-up.
    pub clutch_loss_j: f64,
    /// 1/2 J_f w_f², J (the flywheel alone, without the plates).
    pub flywheel_energy_j: f64,
}

/// The limits one combination ran under, with "baseline" resolved on it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ImposedLimits {
    /// Actuator rate limit Fdot_max, N/s; null: none.
    pub rate_limit_n_per_s: Option<f64>,
    /// Largest slip loss to lock-up, J (a "baseline" budget: the baseline's slip loss).
    pub clutch_energy_budget_j: Option<f64>,
    /// Latest lock-up, s after the trigger (a "baseline" deadline: the baseline's
    /// lock-up time).
    pub lockup_deadline_s: Option<f64>,
    /// Largest F_N at lock-up, N.
    pub smooth_lockup_force_n: Option<f64>,
    /// P_max on the locked KERS path T_kw w_w, W.
    pub power_cap_w: Option<f64>,
    /// The w_f the event must reach, rpm (min-time, min-dissipation); null for a
    /// windowed objective.
    pub target_flywheel_rpm: Option<f64>,
    /// The time the event may take after the trigger, s: the horizon, or the window of a
    /// windowed objective.
    pub horizon_s: f64,
}

impl ImposedLimits {
    fn of(set: &ConstraintSet) -> Self {
        ImposedLimits {
            rate_limit_n_per_s: set.rate_limit,
            clutch_energy_budget_j: set.clutch_energy_budget_j,
            lockup_deadline_s: set.lockup_deadline_s,
            smooth_lockup_force_n: set.smooth_lockup_force_n,
            power_cap_w: set.power_cap_w,
            target_flywheel_rpm: set.target_w_f.map(rad_s_to_rpm),
            horizon_s: set.horizon_s,
        }
    }
}

/// The result of one combination.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Combination {
    /// Index of the CFT ratio, 0 = the smallest.
    pub cft_index: usize,
    /// tau_k, the CFT ratio of `cft_index`.
    pub tau_k: f64,
    /// The gear the event runs in, 1-based.
    pub gear: usize,
    /// How the combination ended.
    pub status: Status,
    /// Why it is not solved (the SQP's message or the physical bound in the way, with
    /// the bounds' numbers; the rev limit for an inadmissible gear); null when solved.
    pub reason: Option<String>,
    /// The objective in its own unit (s, J, J, km/h); null unless solved.
    pub objective: Option<f64>,
    /// Vehicle speed at the trigger, the same for every combination (docs/model.md §5).
    pub trigger_speed_kmh: f64,
    /// Engine speed at the trigger in this gear.
    pub trigger_engine_rpm: f64,
    /// The limits this combination ran under ("baseline" resolved on it); null for an
    /// inadmissible gear, which runs nothing.
    pub imposed: Option<ImposedLimits>,
    /// [T1, T2]: durations of the slip and the locked phase at the SQP's last iterate, s
    /// (T1 = 0 when the clutch locks at the trigger).
    pub phase_durations_s: [f64; 2],
    /// Time after the event with the clutch open, to the end of a max-boost window, s.
    pub after_event_s: f64,
    /// T1, the lock-up time, s after the trigger (0 when no SQP ran).
    pub lockup_time_s: f64,
    /// Q(T1), the slip loss to lock-up with the lock-up jump, J.
    pub clutch_loss_j: f64,
    /// 1/2 J_f w_f² at the end of the locked phase, J.
    pub flywheel_energy_j: f64,
    /// SQP iterations (0 when no SQP ran).
    pub iterations: usize,
    /// ∞-norm of the NLP's constraint violation at the last iterate, in the scaled rows
    /// of the transcription (0 when no SQP ran).
    pub constraint_violation: f64,
    /// KKT stationarity at the last iterate, relative to 1 + ‖g‖∞ (0 when no SQP ran).
    pub stationarity: f64,
    /// The baseline controller on the same combination, and its objective value (null
    /// when it misses a constraint).
    pub baseline_objective: Option<f64>,
    /// The baseline's constraints: which it misses and by how much.
    pub baseline_constraints: Option<Verdict>,
    /// The optimal profile re-simulated by the simulator and judged by the constraint
    /// set (at the mesh tolerance); null when there is no profile.
    pub resimulated_constraints: Option<Verdict>,
    /// The objective of that re-simulation (it must agree with `objective` to the mesh
    /// tolerance for the combination to count as solved).
    pub resimulated_objective: Option<f64>,
    /// The optimal profile at the mesh nodes (its own CSV, not in the JSON); empty when
    /// no SQP ran.
    #[serde(skip)]
    pub profile: Vec<ProfileRow>,
    /// Where the SQP's time went (in the JSON under the solution's `timing`, not here).
    #[serde(skip)]
    pub timing: SqpTiming,
    /// Wall time of the SQP, s; for a combination refused before any SQP, the time the
    /// refusal took.
    #[serde(skip)]
    pub solve_time_s: f64,
    /// The baseline controller's run on this combination; `None` for an inadmissible
    /// gear.
    #[serde(skip)]
    pub baseline: Option<Arc<SimResult>>,
}

/// Timing of a whole solve, kept apart so the rest compares byte for byte.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SolveTiming {
    /// Wall time of the whole solve, s (every combination, in parallel).
    pub wall_time_s: f64,
    /// Each combination's, in the ranking's order.
    pub combinations: Vec<CombinationTiming>,
}

/// Timing of one combination.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CombinationTiming {
    /// Index of the CFT ratio.
    pub cft_index: usize,
    /// The gear, 1-based.
    pub gear: usize,
    /// [`Combination::solve_time_s`], s.
    pub solve_time_s: f64,
    /// The SQP's time by part (flattened into this object in the JSON).
    #[serde(flatten)]
    pub sqp: SqpTiming,
}

/// The best combination.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Best {
    /// Index of its CFT ratio.
    pub cft_index: usize,
    /// tau_k, its CFT ratio.
    pub tau_k: f64,
    /// Its gear, 1-based.
    pub gear: usize,
    /// Its objective, in the objective's unit; null unless solved.
    pub objective: Option<f64>,
    /// Its status: not `solved` when no admissible combination was.
    pub status: Status,
}

/// A limit as the problem states it: a number, or "baseline" (resolved per combination,
/// see each combination's `imposed`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Stated {
    /// A number, in the limit's unit.
    Value(f64),
    /// The word "baseline" (always that string).
    Baseline(&'static str),
}

/// The limits as the problem states them (after `--set`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StatedLimits {
    /// Actuator rate limit Fdot_max, N/s; null: none.
    pub rate_limit_n_per_s: Option<f64>,
    /// Largest slip loss to lock-up, J, or "baseline".
    pub clutch_energy_budget_j: Option<Stated>,
    /// Latest lock-up, s after the trigger, or "baseline".
    pub lockup_deadline_s: Option<Stated>,
    /// Largest F_N at lock-up, N.
    pub smooth_lockup_force_n: Option<f64>,
    /// P_max on the locked KERS path T_kw w_w, W.
    pub power_cap_w: Option<f64>,
    /// The w_f the event must reach, rpm; null for a windowed objective.
    pub target_flywheel_rpm: Option<f64>,
    /// The problem's `window_s`, s (read only by max-recovery and max-boost).
    pub window_s: Option<f64>,
    /// The scenario's horizon, s.
    pub horizon_s: f64,
}

/// Everything `solve` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Solution {
    /// The problem's name.
    pub problem: String,
    /// The `--set` overrides and the content hash of the problem solved.
    pub provenance: Provenance,
    /// The objective as problem files write it (`min-time`, ...).
    pub objective_name: &'static str,
    /// The objective's unit: `s`, `J` or `km/h`.
    pub objective_unit: &'static str,
    /// Whether the objective is minimised or maximised.
    pub sense: Sense,
    /// The problem's controller spec (`p:50`): the baseline of every combination.
    pub baseline_controller: String,
    /// The limits as stated; "baseline" ones are resolved per combination (`imposed`).
    pub imposed: StatedLimits,
    /// The state every combination's event starts from (docs/model.md §5).
    pub trigger_speed_kmh: f64,
    /// Flywheel speed at the trigger, rpm.
    pub trigger_flywheel_rpm: f64,
    /// The transcription's mesh: [slip intervals, locked intervals, RK4 sub-steps].
    pub mesh: [usize; 3],
    /// The best admissible combination (solved first, by objective).
    pub best: Option<Best>,
    /// Why the ranking may not be the answer: a combination that did not converge has a
    /// feasible run (its baseline, or its last iterate re-simulated) better than the best
    /// solved optimum (null when the ranking is conclusive).
    pub caveat: Option<String>,
    /// Every combination, ranked: the solved ones by objective, then the rest by gear and
    /// ratio, inadmissible gears last.
    pub combinations: Vec<Combination>,
    /// Wall times, in an object of their own at the end so that the rest of two
    /// solutions compares byte for byte.
    pub timing: SolveTiming,
}

impl Solution {
    /// Is the best combination solved, and the ranking conclusive?
    pub fn converged(&self) -> bool {
        matches!(&self.best, Some(b) if b.status.is_solved()) && self.caveat.is_none()
    }

    /// The combination `best` names.
    pub fn best_combination(&self) -> Option<&Combination> {
        let b = self.best.as_ref()?;
        self.combinations
            .iter()
            .find(|c| c.cft_index == b.cft_index && c.gear == b.gear)
    }
}

fn status_of(s: &SqpStatus) -> Status {
    match s {
        SqpStatus::Solved => Status::Solved,
        SqpStatus::MaxIterations => Status::MaxIterations,
        SqpStatus::Infeasible(_) => Status::Infeasible,
        SqpStatus::NumericalError(_) | SqpStatus::NoHessian => Status::NumericalError,
    }
}

/// The objective of a problem at the end of the transcription, in its unit.
fn objective_of(goal: Objective, t1: f64, t2: f64, q: f64, w_w: f64, w_f: f64, p: &Plant) -> f64 {
    match goal {
        Objective::MinTime => t1 + t2,
        Objective::MinDissipation => q,
        Objective::MaxRecovery => 0.5 * p.j_f * w_f * w_f,
        Objective::MaxBoost => m_s_to_kmh(w_w * p.wheel_radius),
    }
}

/// Linear interpolation of a sample field at time `t` since the trigger.
fn interp(samples: &[Sample], t: f64, f: impl Fn(&Sample) -> f64) -> f64 {
    if samples.is_empty() {
        return 0.0;
    }
    let i = samples.partition_point(|s| s.t_since_trigger_s < t);
    if i == 0 {
        return f(&samples[0]);
    }
    if i >= samples.len() {
        return f(&samples[samples.len() - 1]);
    }
    let (a, b) = (&samples[i - 1], &samples[i]);
    let dt = b.t_since_trigger_s - a.t_since_trigger_s;
    if dt <= 0.0 {
        return f(b);
    }
    let w = (t - a.t_since_trigger_s) / dt;
    f(a) + w * (f(b) - f(a))
}

/// A simulation's value of the problem's objective, None when it misses a constraint of
/// `set` (the one constraint set). A window objective's run ends at its window
/// ([`Problem::event_setup`]).
pub fn simulated_objective(
    goal: Objective,
    set: &ConstraintSet,
    r: &SimResult,
    p: &Plant,
) -> Option<f64> {
    if !set.judge(p, r, SIM_TOLERANCE).met {
        return None;
    }
    let _ = p;
    Some(goal.value_of_run(r))
}

/// The combinations a problem asks for, with CLI overrides. `--gear` means the same for
/// charge and discharge: the gear the event runs in.
pub fn combinations(
    problem: &Problem,
    cft: Option<Choice>,
    gear: Option<Choice>,
) -> Vec<(usize, usize)> {
    let f = &problem.file();
    let n_cft = f.params.cft_ratios.len();
    let n_gear = f.params.gear_ratios.len();
    let cfts: Vec<usize> = match cft.unwrap_or(f.choices.cft) {
        Choice::All(_) => (0..n_cft).collect(),
        Choice::One(j) => vec![j],
    };
    let gears: Vec<usize> = match gear.unwrap_or(f.choices.gear) {
        Choice::All(_) => (1..=n_gear).collect(),
        Choice::One(g) => vec![g],
    };
    gears
        .iter()
        .flat_map(|&g| cfts.iter().map(move |&j| (j, g)))
        .collect()
}

/// A combination with nothing solved yet.
fn blank(
    plant: &Plant,
    at: &TriggerState,
    set: Option<&ConstraintSet>,
    status: Status,
) -> Combination {
    Combination {
        cft_index: plant.cft_index,
        tau_k: plant.tau_k,
        gear: plant.gear,
        status,
        reason: None,
        objective: None,
        trigger_speed_kmh: m_s_to_kmh(at.w_w * plant.wheel_radius),
        trigger_engine_rpm: rad_s_to_rpm(plant.engine_speed(at.w_w)),
        imposed: set.map(ImposedLimits::of),
        phase_durations_s: [0.0, 0.0],
        after_event_s: 0.0,
        lockup_time_s: 0.0,
        clutch_loss_j: 0.0,
        flywheel_energy_j: 0.0,
        iterations: 0,
        constraint_violation: 0.0,
        stationarity: 0.0,
        baseline_objective: None,
        baseline_constraints: None,
        resimulated_constraints: None,
        resimulated_objective: None,
        profile: Vec::new(),
        timing: SqpTiming::default(),
        solve_time_s: 0.0,
        baseline: None,
    }
}

/// What every combination shares: the problem, its goal, the trigger state and mesh.
struct Job<'a> {
    problem: &'a Problem,
    goal: Objective,
    at: TriggerState,
    mesh: Mesh,
}

/// One admissible combination set up for the optimiser: the event from the trigger
/// state, the baseline's run, the constraint set resolved on it, and the entry state.
struct Prepared {
    plant: Plant,
    setup: SimSetup,
    opts: SimOptions,
    baseline: Arc<SimResult>,
    set: ConstraintSet,
    entry: Entry,
}

fn num(e: crate::sim::integrator::IntegrationError) -> KersError {
    KersError::integration("a run of the combination", e)
}

impl Job<'_> {
    fn prepare(&self, plant: Plant) -> Result<Prepared, KersError> {
        let problem = self.problem;
        let mut setup = problem.event_setup(plant.clone(), &self.at);
        let opts = problem.sim_options(Some(setup.horizon_s / 4000.0));
        let baseline = simulate(&setup, problem.controller(), &opts).map_err(num)?;
        let set = problem.constraint_set(Some(self.goal), Some(&baseline));
        set.arm(&mut setup);
        let tau_pre = setup.pre_trigger_ratio();
        let entry = trigger_entry(&plant, tau_pre, setup.w_w0, setup.w_f0);
        Ok(Prepared {
            plant,
            setup,
            opts,
            baseline: Arc::new(baseline),
            set,
            entry,
        })
    }

    /// The NLP of a prepared combination and its initial guess: the fastest engagement
    /// for min-time, the least-loss engagement for min-dissipation with a deadline, a
    /// fitting warm start otherwise, else the baseline's run.
    fn nlp(
        &self,
        v: &Variant,
        warm: Option<&WarmStart>,
        gentle_cap_w: Option<f64>,
    ) -> (Transcription, Vec<f64>, bool) {
        let pr = v.pr;
        let tr = Transcription::new(
            pr.plant.clone(),
            self.goal,
            v.set,
            self.mesh,
            [pr.entry.w_w, pr.entry.w_f],
            pr.entry.w_w.max(1.0),
            v.setup
                .locked_torque
                .unwrap_or_else(|| pr.plant.locked_torque_demand()),
        );
        // The least-loss engagement is already close to a min-dissipation optimum
        // (measured: 3 SQP iterations from it against 4-5 from the neighbour's optimum,
        // which sits at the neighbour's force limit), and the fastest engagement to a
        // min-time one (it is the optimum but for the constraints it runs into: on
        // min-time-charge j = 3, 50 + 50, 4 QPs from it against 13 from the baseline;
        // over a design study's 96 solves 172 iterations cold against 183 warm), so
        // both beat continuation.
        // A discharge target that only a gentler engagement reaches starts from that
        // engagement (the fastest under the cap that reaches it), whatever the goal.
        let coarse = SimOptions {
            record_dt: Some(v.setup.horizon_s / GUESS_SAMPLES),
            ..pr.opts
        };
        let strategy = match (self.goal, v.set.lockup_deadline_s) {
            _ if gentle_cap_w.is_some() => {
                let mut capped = v.setup.clone();
                capped.power_cap_w = gentle_cap_w;
                bounds::fastest_run(&capped, &coarse).ok()
            }
            (Objective::MinDissipation, Some(d)) => {
                bounds::least_loss_run(&v.setup, &pr.opts, Some(d), true)
            }
            (Objective::MinTime, _) => bounds::fastest_run(&v.setup, &coarse).ok(),
            _ if warm.is_none() => self.best_engagement(v, &coarse),
            _ => None,
        };
        if let Some(w) = warm.filter(|w| strategy.is_none() && w.layout == tr.layout) {
            let z0 = tr.scale(&w.z);
            return (tr, z0, true);
        }
        let guess_run = strategy.as_ref().unwrap_or(&pr.baseline);
        let z0 = initial_guess(&tr, guess_run, v.setup.horizon_s, self.goal);
        (tr, z0, false)
    }
}

/// The NLP of one combination as `solve` builds it, and its initial guess (scaled), for
/// tests and studies of the transcription. An error for an inadmissible gear.
pub fn combination_nlp(
    problem: &Problem,
    cft: usize,
    gear: usize,
) -> Result<(Transcription, Vec<f64>), KersError> {
    let job = Job::new(problem)?;
    let plant = problem.admissible_plant(Some(cft), Some(gear), &job.at)?;
    let pr = job.prepare(plant)?;
    let v = Variant::of(&pr, pr.set);
    let (_, facts) = refusal(&v)?;
    let (tr, z0, _) = job.nlp(&v, None, facts.gentle_cap_w);
    Ok((tr, z0))
}

impl<'a> Job<'a> {
    fn new(problem: &'a Problem) -> Result<Job<'a>, KersError> {
        let m = &problem.file().mesh;
        Ok(Job {
            problem,
            goal: problem.goal()?,
            at: problem.trigger_state()?,
            mesh: Mesh {
                slip_intervals: m.slip_intervals,
                locked_intervals: m.locked_intervals,
                substeps: m.substeps,
            },
        })
    }
}

/// Why a prepared combination needs no SQP to be refused: it cannot engage, starts below
/// a discharge target, or a physical bound rules the request out.
fn refusal(v: &Variant) -> Result<(Option<String>, bounds::Facts), KersError> {
    let pr = v.pr;
    let p = &pr.plant;
    let early = match (pr.entry.phase, p.direction, v.set.target_w_f) {
        (None, _, _) => Some(
            "the KERS cannot engage: the plate speeds lie on the wrong side at the trigger".into(),
        ),
        (_, Direction::Discharge, Some(wt)) if pr.entry.w_f <= wt => {
            Some("the flywheel starts below the discharge target".into())
        }
        _ => None,
    };
    let (why, facts) = bounds::explain(p, &v.setup, &pr.opts, &v.set).map_err(num)?;
    Ok((early.or(why), facts))
}

/// A prepared combination under one constraint set (its own, or a study's variant), the
/// event set-up armed with it.
struct Variant<'a> {
    pr: &'a Prepared,
    set: ConstraintSet,
    setup: SimSetup,
}

impl<'a> Variant<'a> {
    fn of(pr: &'a Prepared, set: ConstraintSet) -> Self {
        let mut setup = pr.setup.clone();
        set.arm(&mut setup);
        Variant { pr, set, setup }
    }
}

/// Solves one combination, in the thread's SQP workspace.
fn solve_one(
    job: &Job,
    cft: usize,
    gear: usize,
    ws: &mut Option<SqpWorkspace>,
) -> Result<Combination, KersError> {
    solve_one_from(job, cft, gear, ws, None).map(|s| s.combination)
}

/// A combination solved, and what a neighbouring solve may start from.
struct Solved {
    combination: Combination,
    /// The SQP started from the given warm start.
    warm_started: bool,
    /// The optimum, when solved, as the next point's warm start.
    next: Option<WarmStart>,
}

/// [`solve_one`] from `warm` when it fits the combination's NLP.
fn solve_one_from(
    job: &Job,
    cft: usize,
    gear: usize,
    ws: &mut Option<SqpWorkspace>,
    warm: Option<&WarmStart>,
) -> Result<Solved, KersError> {
    let plant = job.problem.plant(Some(cft), Some(gear))?;
    if let Err(e) = Problem::admissible(&plant, job.at.w_w) {
        let mut comb = blank(&plant, &job.at, None, Status::Inadmissible);
        comb.reason = Some(e.to_string());
        return Ok(Solved {
            combination: comb,
            warm_started: false,
            next: None,
        });
    }
    let pr = job.prepare(plant)?;
    job.solve_prepared_from(&pr, pr.set, ws, warm)
}

impl Job<'_> {
    /// Solves a prepared combination under `set` (its own constraint set, or a variant).
    fn solve_prepared(
        &self,
        pr: &Prepared,
        set: ConstraintSet,
        ws: &mut Option<SqpWorkspace>,
    ) -> Result<Combination, KersError> {
        self.solve_prepared_from(pr, set, ws, None)
            .map(|s| s.combination)
    }

    /// [`Job::solve_prepared`], the SQP started from `warm` when its layout fits.
    fn solve_prepared_from(
        &self,
        pr: &Prepared,
        set: ConstraintSet,
        ws: &mut Option<SqpWorkspace>,
        warm: Option<&WarmStart>,
    ) -> Result<Solved, KersError> {
        let t_start = Instant::now();
        let problem = self.problem;
        let v = Variant::of(pr, set);
        let plant = &pr.plant;
        let mut comb = blank(plant, &self.at, Some(&set), Status::Infeasible);
        comb.baseline_objective = simulated_objective(self.goal, &set, &pr.baseline, plant);
        comb.baseline_constraints = Some(set.judge(plant, &pr.baseline, SIM_TOLERANCE));
        // Shared, not copied: the run holds thousands of samples (a tenth of a
        // millisecond to copy), and only the best combination's is plotted.
        comb.baseline = Some(Arc::clone(&pr.baseline));
        let (why, facts) = refusal(&v)?;
        if let Some(why) = why {
            comb.reason = Some(why);
            comb.solve_time_s = t_start.elapsed().as_secs_f64();
            return Ok(Solved {
                combination: comb,
                warm_started: false,
                next: None,
            });
        }
        let (tr, z0, warm_started) = self.nlp(&v, warm, facts.gentle_cap_w);
        let f = problem.file();
        let settings = SqpSettings::of(&f.solver)?;
        let ts = Instant::now();
        let res = sqp::solve_in(&tr, &z0, &settings, ws, &mut ());
        comb.solve_time_s = ts.elapsed().as_secs_f64();
        fill(&mut comb, &tr, &res, self.goal);
        if let SqpStatus::Infeasible(why) = &res.status {
            // A feasible simulation exists, so "infeasible" would be a false claim: the
            // SQP stalled at a point of local infeasibility.
            let witness = match comb.baseline_objective {
                Some(b) => Some(format!(
                    "the baseline {} is feasible here ({b:.6})",
                    problem.controller()
                )),
                None if facts.fastest_feasible => {
                    Some("the fastest engagement meets every constraint here".to_string())
                }
                None => facts.gentle_cap_w.map(|c| {
                    format!(
                        "the fastest engagement under a power cap of {} reaches the target here",
                        quantity(c, "W")
                    )
                }),
            };
            if let Some(w) = witness {
                comb.status = Status::NumericalError;
                comb.reason = Some(format!("not converged: {why}; but {w}"));
            }
        }
        check_by_resimulation(&mut comb, self.goal, &v.setup, &pr.opts, &set, self.mesh)?;
        let baseline = problem.controller().to_string();
        refuse_if_baseline_better(&mut comb, self.goal, &baseline, self.mesh);
        if !comb.status.is_solved() {
            let why = comb.reason.take().unwrap_or_default();
            comb.reason = Some(format!("{why} ({})", facts.context(plant)));
        }
        let next = comb.status.is_solved().then(|| WarmStart {
            layout: tr.layout,
            z: tr.unscale(&res.z),
        });
        Ok(Solved {
            combination: comb,
            warm_started,
            next,
        })
    }
}

impl Job<'_> {
    /// The best by the objective of the simulated starts of a window objective: the
    /// baseline, the fastest engagement and the latest one (no force, then F_N,max
    /// locking up at the window's end). None when the baseline is the best.
    fn best_engagement(&self, v: &Variant, coarse: &SimOptions) -> Option<SimResult> {
        let plant = &v.pr.plant;
        let value = |r: &SimResult| simulated_objective(self.goal, &v.set, r, plant);
        let sign = if self.goal.minimises() { -1.0 } else { 1.0 };
        let mut best = value(&v.pr.baseline).map(|b| sign * b);
        let mut pick = None;
        let fastest = bounds::fastest_run(&v.setup, coarse).ok();
        let latest = bounds::latest_lockup_run(&v.setup, coarse);
        for r in [fastest, latest].into_iter().flatten() {
            if let Some(x) = value(&r).map(|x| sign * x) {
                if best.is_none_or(|b| x > b) {
                    best = Some(x);
                    pick = Some(r);
                }
            }
        }
        pick
    }
}

/// Samples over the horizon of the fastest engagement that starts a min-time SQP: the
/// start needs node values only, and recording is most of that run's cost.
const GUESS_SAMPLES: f64 = 1000.0;

/// A solved combination's optimum in physical units: where the same combination of a
/// neighbouring problem (a design study's next point) starts its SQP. It is used only
/// when the NLP's layout is the same, and not where the cold start is a simulated
/// strategy closer to the optimum: the fastest engagement (min-time) or the least-loss
/// one (min-dissipation with a deadline).
#[derive(Debug, Clone)]
pub struct WarmStart {
    layout: crate::ocp::transcription::Layout,
    z: Vec<f64>,
}

/// One combination prepared once (the trigger state, the baseline's run) and solved for
/// variants of its constraint set, in a reused SQP workspace: the deadlines of a Pareto
/// front, a tuner's bound.
pub struct CombinationSolver<'p> {
    job: Job<'p>,
    pr: Prepared,
}

impl<'p> CombinationSolver<'p> {
    /// The combination (`cft`, `gear`) of `problem`; bad input for an inadmissible gear.
    pub fn new(problem: &'p Problem, cft: usize, gear: usize) -> Result<Self, KersError> {
        let job = Job::new(problem)?;
        let plant = problem.admissible_plant(Some(cft), Some(gear), &job.at)?;
        let pr = job.prepare(plant)?;
        Ok(CombinationSolver { job, pr })
    }

    /// The combination (`cft`, `gear`) of `problem` with its event started from `at`
    /// instead of the problem's own trigger state: a closed loop's clairvoyant
    /// reference, whose true plant reaches the trigger at another speed.
    pub fn from_trigger(
        problem: &'p Problem,
        cft: usize,
        gear: usize,
        at: TriggerState,
    ) -> Result<Self, KersError> {
        let mut job = Job::new(problem)?;
        job.at = at;
        let plant = problem.admissible_plant(Some(cft), Some(gear), &job.at)?;
        let pr = job.prepare(plant)?;
        Ok(CombinationSolver { job, pr })
    }

    /// The combination's own constraint set ("baseline" resolved on it).
    pub fn constraints(&self) -> ConstraintSet {
        self.pr.set
    }

    /// Solves the combination under `set`, reusing `ws` (built on first use) when the
    /// NLP's structure is the same: only the values change between the variants.
    pub fn solve(
        &self,
        set: ConstraintSet,
        ws: &mut Option<SqpWorkspace>,
    ) -> Result<Combination, KersError> {
        self.job.solve_prepared(&self.pr, set, ws)
    }
}

/// Re-simulates the optimal controls and judges them by the one constraint set at the
/// mesh tolerance: an optimum that misses a constraint in the simulator is not reported
/// solved.
fn check_by_resimulation(
    comb: &mut Combination,
    goal: Objective,
    setup: &SimSetup,
    opts: &SimOptions,
    set: &ConstraintSet,
    mesh: Mesh,
) -> Result<(), KersError> {
    if comb.profile.is_empty() {
        return Ok(());
    }
    let s = resimulation_setup(setup, comb);
    // The verdict and the objective read the run's extremes, not its trajectory (and
    // recording does not change the steps).
    let unrecorded = SimOptions {
        record_dt: None,
        ..*opts
    };
    let r = simulate(&s, &force_profile(comb), &unrecorded)
        .map_err(|e| KersError::integration("re-simulating the optimum", e))?;
    let verdict = set.judge(&s.plant, &r, RESIMULATION_TOLERANCE);
    // The replay must also reach what the optimiser claims, to the mesh's accuracy.
    let replayed = goal.value_of_run(&r);
    let claimed = comb.objective;
    let off = claimed.filter(|&v| {
        let scale = v
            .abs()
            .max(comb.baseline_objective.unwrap_or(0.0).abs())
            .max(1.0);
        (replayed - v).abs() > RESIMULATION_TOLERANCE * scale
    });
    if comb.status.is_solved() && (!verdict.met || off.is_some()) {
        comb.status = Status::NumericalError;
        comb.reason = Some(match off {
            Some(v) => format!(
                "the optimum re-simulated gives {replayed:.6} against the optimiser's {v:.6}{}; \
                 the mesh (mesh.slip_intervals = {}, mesh.locked_intervals = {}) is likely \
                 too coarse for this event: a finer one usually closes the gap",
                if verdict.met {
                    String::new()
                } else {
                    format!(", and misses a constraint: {}", verdict.summary())
                },
                mesh.slip_intervals,
                mesh.locked_intervals
            ),
            None => format!(
                "the optimum re-simulated misses a constraint: {}",
                verdict.summary()
            ),
        });
        comb.objective = None;
    }
    comb.resimulated_constraints = Some(verdict);
    comb.resimulated_objective = Some(replayed);
    Ok(())
}

/// A solved optimum that the baseline (meeting every constraint on the same
/// combination) beats, both measured by the simulator, is not the optimum: it becomes
/// [`Status::BaselineBetter`], its objective withdrawn. Beats: by more than the
/// simulator locates an event-set value to ([`STATE_TOLERANCE`]), so that an optimum
/// that is the baseline's own strategy (F_N,max throughout) stays solved.
fn refuse_if_baseline_better(comb: &mut Combination, goal: Objective, baseline: &str, mesh: Mesh) {
    let (Some(base), Some(opt)) = (comb.baseline_objective, comb.resimulated_objective) else {
        return;
    };
    let worse_by = if goal.minimises() {
        opt - base
    } else {
        base - opt
    };
    let scale = opt.abs().max(base.abs()).max(1.0);
    if !comb.status.is_solved() || worse_by <= STATE_TOLERANCE * scale {
        return;
    }
    comb.status = Status::BaselineBetter;
    comb.objective = None;
    comb.reason = Some(format!(
        "not an optimum: the baseline {baseline} does better here, {base:.6} against {opt:.6} \
         (the optimum of this mesh, re-simulated); the mesh (mesh.slip_intervals = {}, \
         mesh.locked_intervals = {}) is likely too coarse to represent the baseline's \
         profile: a finer one (--intervals) usually closes the gap",
        mesh.slip_intervals, mesh.locked_intervals
    ));
}

/// Initial guess from the baseline simulation: states, F_N and T_kw at the mesh nodes.
pub fn initial_guess(tr: &Transcription, r: &SimResult, horizon: f64, goal: Objective) -> Vec<f64> {
    let l = tr.layout;
    let mut z = vec![0.0; l.n];
    let s = &r.samples;
    let mut t1 = if l.has_slip {
        r.lockup_time_s.unwrap_or(horizon)
    } else {
        0.0
    };
    let event_end = if r.end_reason.completed() {
        r.end_time_s
    } else {
        horizon
    };
    let mut t2 = if r.end_reason.completed() {
        (r.end_time_s - t1).max(0.05)
    } else {
        (horizon - t1).max(0.5)
    };
    let mut t3 = 0.0;
    if goal.windowed() {
        let window_s = horizon;
        if t1 >= window_s {
            t1 = 0.5 * window_s;
        }
        // The event as the baseline ran it, within the window; the rest with the
        // clutch open (phase 3, where there is one).
        t2 = (event_end.min(window_s) - t1).max(1e-3);
        if l.has_off {
            t3 = (window_s - t1 - t2).max(0.0);
        }
    }
    if l.has_slip {
        for i in 0..=l.n1 {
            let t = t1 * i as f64 / l.n1 as f64;
            z[l.x1(i, 0)] = interp(s, t, |x| x.w_w_rad_s);
            z[l.x1(i, 1)] = interp(s, t, |x| x.w_f_rad_s);
            z[l.x1(i, 2)] = interp(s, t, |x| x.clutch_loss_j);
            z[l.f1 + i] = interp(s, t.min(t1 * 0.999_999), |x| x.normal_force_n);
        }
        z[l.t1] = t1;
    }
    // Phase-2 guesses past the baseline's end hold its last locked state.
    let last_locked = s
        .iter()
        .rev()
        .find(|x| x.phase == Phase::Locked)
        .map(|x| x.t_since_trigger_s)
        .unwrap_or(t1);
    for i in 0..=l.n2 {
        let t = (t1 + t2 * i as f64 / l.n2 as f64).min(last_locked);
        z[l.x2(i, 0)] = interp(s, t, |x| x.w_w_rad_s);
        z[l.x2(i, 1)] = interp(s, t, |x| x.w_f_rad_s);
    }
    for i in 0..l.n2 {
        let t = (t1 + t2 * (i as f64 + 0.5) / l.n2 as f64).min(last_locked);
        z[l.u2 + i] = interp(s, t, |x| x.kers_torque_nm).max(0.0);
    }
    z[l.t2] = t2;
    if l.has_off {
        for i in 0..=l.n3 {
            let t = t1 + t2 + t3 * i as f64 / l.n3 as f64;
            z[l.x3(i)] = interp(s, t, |x| x.w_w_rad_s);
        }
        z[l.t3] = t3;
    }
    tr.scale(&z)
}

fn fill(comb: &mut Combination, tr: &Transcription, res: &SqpResult, goal: Objective) {
    let l = tr.layout;
    let z = tr.unscale(&res.z);
    let p = &tr.plant;
    comb.status = status_of(&res.status);
    comb.reason = match &res.status {
        SqpStatus::Infeasible(why) => Some(why.clone()),
        SqpStatus::NumericalError(why) => Some(why.clone()),
        SqpStatus::NoHessian => Some("the problem provides no Hessian".into()),
        SqpStatus::MaxIterations => Some(format!(
            "not converged in {} SQP iteration{} (violation {:.1e}, stationarity {:.1e}); \
             solver.max_iterations sets the limit",
            res.iterations,
            if res.iterations == 1 { "" } else { "s" },
            res.constraint_violation,
            res.stationarity
        )),
        SqpStatus::Solved => None,
    };
    let t1 = if l.has_slip { z[l.t1] } else { 0.0 };
    let t2 = z[l.t2];
    let q = if l.has_slip {
        z[l.x1(l.n1, 2)] + tr.jump_loss()
    } else {
        0.0
    };
    let (ww_end, wf_end) = (z[l.x2(l.n2, 0)], z[l.x2(l.n2, 1)]);
    let (t3, ww_final) = if l.has_off {
        (z[l.t3], z[l.x3(l.n3)])
    } else {
        (0.0, ww_end)
    };
    comb.phase_durations_s = [t1, t2];
    comb.after_event_s = t3;
    comb.lockup_time_s = t1;
    comb.clutch_loss_j = q;
    comb.flywheel_energy_j = 0.5 * p.j_f * wf_end * wf_end;
    comb.iterations = res.iterations;
    comb.constraint_violation = res.constraint_violation;
    comb.stationarity = res.stationarity;
    comb.timing = res.timing;
    if res.status == SqpStatus::Solved {
        comb.objective = Some(objective_of(goal, t1, t2, q, ww_final, wf_end, p));
    }
    let mut rows = Vec::with_capacity(l.n1 + l.n2 + 2);
    let row = |t: f64, phase: Phase, f: f64, u: f64, ww: f64, wf: f64, q: f64| {
        let slip = if phase == Phase::Slip {
            p.slip(ww, wf, p.slip_ratio())
        } else {
            0.0
        };
        let w_ck = p.tau_k * wf;
        let w_cv = if phase == Phase::Slip {
            p.plate_speeds(ww, wf, p.slip_ratio()).0
        } else {
            w_ck
        };
        ProfileRow {
            t_s: t,
            phase,
            normal_force_n: f,
            kers_torque_nm: u,
            w_w_rad_s: ww,
            w_f_rad_s: wf,
            speed_kmh: m_s_to_kmh(ww * p.wheel_radius),
            flywheel_rpm: rad_s_to_rpm(wf),
            slip_rad_s: slip,
            w_cv_rad_s: w_cv,
            w_ck_rad_s: w_ck,
            clutch_loss_j: q,
            flywheel_energy_j: 0.5 * p.j_f * wf * wf,
        }
    };
    if l.has_slip {
        for i in 0..=l.n1 {
            rows.push(row(
                t1 * i as f64 / l.n1 as f64,
                Phase::Slip,
                z[l.f1 + i],
                0.0,
                z[l.x1(i, 0)],
                z[l.x1(i, 1)],
                z[l.x1(i, 2)],
            ));
        }
    }
    for i in 0..=l.n2 {
        let u = z[l.u2 + i.min(l.n2 - 1)];
        rows.push(row(
            t1 + t2 * i as f64 / l.n2 as f64,
            Phase::Locked,
            p.f_max,
            u,
            z[l.x2(i, 0)],
            z[l.x2(i, 1)],
            q,
        ));
    }
    // Phase 3: the clutch open after the event, the flywheel at its last speed.
    let tau_off = p.tau_kin(ww_end, wf_end).clamp(p.tau_min, p.tau_max);
    for i in (0..=l.n3).filter(|_| l.has_off) {
        let ww = z[l.x3(i)];
        let mut r = row(
            t1 + t2 + t3 * i as f64 / l.n3 as f64,
            Phase::Off,
            0.0,
            0.0,
            ww,
            wf_end,
            q,
        );
        r.w_cv_rad_s = p.plate_speeds(ww, wf_end, tau_off).0;
        rows.push(r);
    }
    comb.profile = rows;
}

/// The optimal controls of a combination as simulator inputs: F_N(t) piecewise linear,
/// T_kw(t) piecewise constant, with breakpoints at the mesh nodes.
pub fn resimulation_setup(base: &SimSetup, comb: &Combination) -> SimSetup {
    let mut s = base.clone();
    let slip: Vec<&ProfileRow> = comb
        .profile
        .iter()
        .filter(|r| r.phase == Phase::Slip)
        .collect();
    let locked: Vec<&ProfileRow> = comb
        .profile
        .iter()
        .filter(|r| r.phase == Phase::Locked)
        .collect();
    let mut times = Vec::new();
    let mut torques = Vec::new();
    for w in locked.windows(2) {
        times.push(w[0].t_s);
        torques.push(w[0].kers_torque_nm);
        times.push(w[1].t_s);
        torques.push(w[0].kers_torque_nm);
    }
    s.locked_torque_profile = Some(ForceProfile {
        times,
        forces: torques,
    });
    s.breakpoints = slip
        .iter()
        .chain(locked.iter())
        .map(|r| r.t_s)
        .filter(|&t| t > 0.0)
        .collect();
    s.breakpoints.dedup();
    // The controls are replayed as they are: no actuator, no plant cap on the KERS
    // power, so that the constraint set judges what the optimiser decided.
    s.rate_limit = None;
    s.power_cap_w = None;
    // The event ends where the optimum ends it (a window that outlasts it).
    if comb.after_event_s > 0.0 || comb.profile.iter().any(|r| r.phase == Phase::Off) {
        s.kers_off_at = Some(comb.phase_durations_s[0] + comb.phase_durations_s[1]);
    }
    s
}

/// The F_N profile of a combination as a controller.
pub fn force_profile(comb: &Combination) -> Controller {
    let slip: Vec<&ProfileRow> = comb
        .profile
        .iter()
        .filter(|r| r.phase == Phase::Slip)
        .collect();
    Controller::Profile(ForceProfile {
        times: slip.iter().map(|r| r.t_s).collect(),
        forces: slip.iter().map(|r| r.normal_force_n).collect(),
    })
}

/// Watches a [`solve_problem_observed`] run without changing it (a progress bar, a log).
/// Called from the worker threads, hence `Sync`; every method defaults to nothing.
pub trait SolveObserver: Sync {
    /// Once, before the first combination: how many there are.
    fn started(&self, _total: usize) {}
    /// After each combination (in the order they finish): `done` of `total`.
    fn combination_done(&self, _done: usize, _total: usize) {}
}

/// The observer that watches nothing.
impl SolveObserver for () {}

/// Solves every combination (in parallel) and ranks them: solved ones by objective,
/// then the rest in index order, inadmissible gears last and never best.
pub fn solve_problem(
    problem: &Problem,
    cft: Option<Choice>,
    gear: Option<Choice>,
) -> Result<Solution, KersError> {
    solve_problem_observed(problem, cft, gear, &())
}

/// [`solve_problem`], with `observer` told of each combination as it finishes. The
/// result is the same whatever the observer.
pub fn solve_problem_observed(
    problem: &Problem,
    cft: Option<Choice>,
    gear: Option<Choice>,
    observer: &dyn SolveObserver,
) -> Result<Solution, KersError> {
    let t0 = Instant::now();
    let job = Job::new(problem)?;
    let combos = combinations(problem, cft, gear);
    // One SQP workspace per thread, reused across its combinations (a solve's result never
    // depends on what its workspace solved before).
    let done = std::sync::atomic::AtomicUsize::new(0);
    observer.started(combos.len());
    let results: Vec<Combination> = combos
        .par_iter()
        .map_init(
            || None,
            |ws, &(j, g)| {
                let c = solve_one(&job, j, g, ws);
                let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                observer.combination_done(n, combos.len());
                c
            },
        )
        .collect::<Result<_, _>>()?;
    if let Some(why) = nothing_admissible(problem, &job, &results) {
        // Nothing the car can be in at the trigger: a request to refuse, as simulate,
        // tune and compare do.
        let c = &results[0];
        let field = if gear.is_some() {
            "--gear"
        } else {
            "choices.gear"
        };
        return Err(InputError::new(field, c.gear.to_string(), why).into());
    }
    Ok(ranked(problem, &job, results, t0))
}

/// Why no combination can run when every one is inadmissible (None otherwise).
fn nothing_admissible(problem: &Problem, job: &Job, results: &[Combination]) -> Option<String> {
    if !results.iter().all(|c| c.status == Status::Inadmissible) {
        return None;
    }
    Some(format!(
        "{}; at this speed the admissible gears are {}",
        results
            .first()
            .and_then(|c| c.reason.clone())
            .unwrap_or_default(),
        problem.admissible_gears(job.at.w_w)
    ))
}

/// What [`solve_point`] computed: the ranked solution, or why nothing could run, and
/// the warm starts for the next point.
#[derive(Debug, Clone)]
pub struct PointSolve {
    /// The ranked solution (None when no combination is admissible).
    pub solution: Option<Solution>,
    /// Why nothing could run, in the user's terms, when no combination is admissible.
    pub refusal: Option<String>,
    /// The (CFT index, gear) of the combinations whose reported result came from a
    /// warm start.
    pub warm_started: Vec<(usize, usize)>,
    /// Each combination's optimum as a warm start (None: not solved), in the order of
    /// [`combinations`]: what the next point takes as `warm`.
    pub next: Vec<Option<WarmStart>>,
}

/// Solves every combination of `problem` one after another in `ws`, each from its warm
/// start in `warm` (in the order of [`combinations`]; missing or None: the cold start),
/// for a design study's continuation. A warm start that does not solve is solved again
/// from the cold start and that result stands, so a warm start never turns a solved
/// combination into an unsolved one.
pub fn solve_point(
    problem: &Problem,
    cft: Option<Choice>,
    gear: Option<Choice>,
    warm: &[Option<WarmStart>],
    ws: &mut Option<SqpWorkspace>,
) -> Result<PointSolve, KersError> {
    let t0 = Instant::now();
    let job = Job::new(problem)?;
    let combos = combinations(problem, cft, gear);
    let mut results = Vec::with_capacity(combos.len());
    let mut warm_started = Vec::new();
    let mut next = Vec::with_capacity(combos.len());
    for (k, &(j, g)) in combos.iter().enumerate() {
        let w = warm.get(k).and_then(Option::as_ref);
        let mut s = solve_one_from(&job, j, g, ws, w)?;
        if s.warm_started && !s.combination.status.is_solved() {
            s = solve_one_from(&job, j, g, ws, None)?;
        }
        if s.warm_started {
            warm_started.push((j, g));
        }
        results.push(s.combination);
        next.push(s.next);
    }
    let refusal = nothing_admissible(problem, &job, &results);
    let solution = refusal
        .is_none()
        .then(|| ranked(problem, &job, results, t0));
    Ok(PointSolve {
        solution,
        refusal,
        warm_started,
        next,
    })
}

/// The combinations ranked into a [`Solution`]: solved ones by objective, then the rest,
/// inadmissible gears last and never best.
fn ranked(problem: &Problem, job: &Job, mut results: Vec<Combination>, t0: Instant) -> Solution {
    let (goal, at, mesh) = (job.goal, job.at, job.mesh);
    let min = goal.minimises();
    let key = |c: &Combination| match (c.status, c.objective) {
        (Status::Solved, Some(v)) => (0, if min { v } else { -v }),
        (Status::Inadmissible, _) => (2, 0.0),
        _ => (1, 0.0),
    };
    results.sort_by(|a, b| {
        let (ka, kb) = (key(a), key(b));
        ka.0.cmp(&kb.0)
            .then(ka.1.total_cmp(&kb.1))
            .then(a.gear.cmp(&b.gear))
            .then(a.cft_index.cmp(&b.cft_index))
    });
    let best = results
        .iter()
        .find(|c| c.status != Status::Inadmissible)
        .map(|c| Best {
            cft_index: c.cft_index,
            tau_k: c.tau_k,
            gear: c.gear,
            objective: c.objective,
            status: c.status,
        });
    let caveat = best.as_ref().and_then(|b| inconclusive(&results, b, min));
    let timing = SolveTiming {
        wall_time_s: t0.elapsed().as_secs_f64(),
        combinations: results
            .iter()
            .map(|c| CombinationTiming {
                cft_index: c.cft_index,
                gear: c.gear,
                solve_time_s: c.solve_time_s,
                sqp: c.timing,
            })
            .collect(),
    };
    let f = &problem.file();
    let wheel = f.params.wheel_radius_m;
    Solution {
        problem: f.name.clone(),
        provenance: problem.provenance().clone(),
        objective_name: goal.name(),
        objective_unit: goal.unit(),
        sense: Sense::of(min),
        baseline_controller: problem.controller().to_string(),
        imposed: stated_limits(problem, goal),
        trigger_speed_kmh: m_s_to_kmh(at.w_w * wheel),
        trigger_flywheel_rpm: rad_s_to_rpm(at.w_f),
        mesh: [mesh.slip_intervals, mesh.locked_intervals, mesh.substeps],
        best,
        caveat,
        combinations: results,
        timing,
    }
}

/// The unsolved combination with the strongest evidence that it beats the best solved
/// optimum: its baseline, or its last iterate re-simulated, meeting every constraint
/// with a better objective. Then the best is not established, whatever the ranking says.
fn inconclusive(results: &[Combination], best: &Best, minimise: bool) -> Option<String> {
    let b = best.objective.filter(|_| best.status.is_solved())?;
    let better = |v: f64, than: f64| if minimise { v < than } else { v > than };
    let (c, v, by_iterate) = results
        .iter()
        .filter(|c| !c.status.is_solved() && c.status != Status::Inadmissible)
        .filter_map(|c| strongest_witness(c, &better).map(|(v, it)| (c, v, it)))
        .filter(|&(_, v, _)| better(v, b))
        .reduce(|x, y| if better(y.1, x.1) { y } else { x })?;
    let what = if by_iterate {
        "its last iterate, re-simulated, meets every constraint and already reaches"
    } else {
        "its baseline already reaches"
    };
    let side = if minimise { "below" } else { "above" };
    Some(format!(
        "j = {} in gear {} was not solved ({}), and {what} {v:.6}, {side} the best solved \
         {b:.6}: the ranking is not conclusive",
        c.cft_index,
        c.gear,
        c.status.label()
    ))
}

/// A combination's best feasible simulated objective: (value, whether it is the
/// re-simulated last iterate's rather than the baseline's).
fn strongest_witness(c: &Combination, better: &dyn Fn(f64, f64) -> bool) -> Option<(f64, bool)> {
    let iterate = c
        .resimulated_objective
        .filter(|_| c.resimulated_constraints.as_ref().is_some_and(|v| v.met));
    match (c.baseline_objective, iterate) {
        (Some(base), Some(it)) if better(it, base) => Some((it, true)),
        (Some(base), _) => Some((base, false)),
        (None, Some(it)) => Some((it, true)),
        (None, None) => None,
    }
}

/// The limits as the problem states them, "baseline" kept as such.
fn stated_limits(problem: &Problem, goal: Objective) -> StatedLimits {
    let f = &problem.file();
    let c = &f.constraints;
    let stated = |l: Option<Limit>| match l {
        Some(Limit::Value(v)) => Some(Stated::Value(v)),
        Some(Limit::Baseline(_)) => Some(Stated::Baseline("baseline")),
        None => None,
    };
    StatedLimits {
        rate_limit_n_per_s: c.rate_limit,
        clutch_energy_budget_j: stated(c.clutch_energy_budget_j),
        lockup_deadline_s: stated(c.lockup_deadline_s),
        smooth_lockup_force_n: c.smooth_lockup_force_n,
        power_cap_w: c.power_cap_w,
        target_flywheel_rpm: goal
            .has_target()
            .then(|| rad_s_to_rpm(problem.target_w_f())),
        window_s: f.window_s,
        horizon_s: problem.scenario().horizon_s,
    }
}
