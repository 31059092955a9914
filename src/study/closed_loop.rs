//! Which feedback controller to ship: every controller in the same sampled loop
//! ([`crate::control`]) against each true plant of a scenario set, judged by the
//! problem's one constraint set and measured against the clairvoyant optimum (a solve
//! with the scenario's true parameters, which no causal controller beats by more than
//! its mesh error).

use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

use argmin::core::{
    CostFunction, Error as ArgminError, Executor, State, TerminationReason, TerminationStatus,
};
use argmin::solver::neldermead::NelderMead;
use rayon::prelude::*;
use serde::Serialize;

use crate::control::clock::{CpuClock, StepTime, CPU_CLOCK};
use crate::control::controllers::{FeedforwardPi, FfPiGains, Replay, SampledPid};
use crate::control::mpc::Mpc;
use crate::control::{
    run_loop, LoopRun, LoopScenario, LoopSettings, MissPolicy, SampledController, ScenarioSet,
};
use crate::error::{InputError, KersError};
use crate::model::plant::Phase;
use crate::ocp::solve::{Combination, CombinationSolver, Status};
use crate::problem::constraints::ConstraintSet;
use crate::problem::{Objective, Problem};
use crate::sim::controller::{shown, Controller, ForceProfile};
use crate::tune::cost::Evaluator;
use crate::tune::gains::ControllerKind;
use crate::tune::optimise::{robust_scenarios, tune, GainAtBound, Silent, TuneSettings};

/// A controller of the study, as `--controller` names it.
#[derive(Debug, Clone, PartialEq)]
pub enum LoopControllerSpec {
    /// A fixed law (`p:50`, `pi:KP,KI`, ...) run at the sample rate.
    Fixed(Controller),
    /// P, PI or PID tuned on the nominal plant (continuous time, as `tune` does).
    Tuned(ControllerKind),
    /// PI tuned for the worst case over the robust set (as `tune --robust` does).
    RobustPi,
    /// The nominal optimum's F_N(t) plus a PI on the error to its slip, the PI tuned in
    /// this loop for the worst case over the scenario set.
    FfPi,
    /// The nominal optimum replayed.
    OpenLoop,
    /// Nonlinear MPC by real-time iteration on the nominal model.
    Mpc,
    /// The same MPC, its model's friction updated online by
    /// [`crate::control::estimator::FrictionRls`].
    MpcEstimator,
}

impl fmt::Display for LoopControllerSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LoopControllerSpec::Fixed(c) => write!(f, "{c}"),
            LoopControllerSpec::Tuned(k) => write!(f, "tuned-{k}"),
            LoopControllerSpec::RobustPi => f.write_str("robust-pi"),
            LoopControllerSpec::FfPi => f.write_str("ff+pi"),
            LoopControllerSpec::OpenLoop => f.write_str("open-loop"),
            LoopControllerSpec::Mpc => f.write_str("mpc"),
            LoopControllerSpec::MpcEstimator => f.write_str("mpc+estimator"),
        }
    }
}

/// Every controller `all` stands for, in table order.
pub fn all_controllers(problem: &Problem) -> Vec<LoopControllerSpec> {
    vec![
        LoopControllerSpec::OpenLoop,
        LoopControllerSpec::Fixed(problem.controller().clone()),
        LoopControllerSpec::Tuned(ControllerKind::P),
        LoopControllerSpec::Tuned(ControllerKind::Pi),
        LoopControllerSpec::Tuned(ControllerKind::Pid),
        LoopControllerSpec::RobustPi,
        LoopControllerSpec::FfPi,
        LoopControllerSpec::Mpc,
        LoopControllerSpec::MpcEstimator,
    ]
}

const SPEC_HELP: &str = "all, open-loop, ff+pi, tuned-p, tuned-pi, tuned-pid, robust-pi, mpc, \
                         mpc+estimator, or a fixed law such as p:50 or pi:50,1 (several \
                         separated by ';')";

/// The refusal of a spec that names no controller; `mpc:3` (a name the study knows, with
/// numbers) is told that the name takes none.
fn unknown_controller(spec: &str) -> InputError {
    match spec.split_once(':') {
        Some((name, _)) if name.trim().parse::<LoopControllerSpec>().is_ok() => InputError::new(
            "--controller",
            spec,
            format!("{} takes no numbers: write it alone", name.trim()),
        ),
        _ => InputError::new("--controller", spec, SPEC_HELP),
    }
}

impl FromStr for LoopControllerSpec {
    type Err = InputError;
    fn from_str(s: &str) -> Result<Self, InputError> {
        Ok(match s.trim() {
            "open-loop" => LoopControllerSpec::OpenLoop,
            "ff+pi" => LoopControllerSpec::FfPi,
            "tuned-p" => LoopControllerSpec::Tuned(ControllerKind::P),
            "tuned-pi" => LoopControllerSpec::Tuned(ControllerKind::Pi),
            "tuned-pid" => LoopControllerSpec::Tuned(ControllerKind::Pid),
            "robust-pi" => LoopControllerSpec::RobustPi,
            "mpc" => LoopControllerSpec::Mpc,
            "mpc+estimator" => LoopControllerSpec::MpcEstimator,
            other => match other.parse::<Controller>() {
                Ok(c @ Controller::Pid(_)) | Ok(c @ Controller::Constant(_)) => {
                    LoopControllerSpec::Fixed(c)
                }
                Err(e) if Controller::names_a_law(other) => return Err(e),
                _ => return Err(unknown_controller(other)),
            },
        })
    }
}

/// Parses `--controller`: `all`, or specs separated by `;`.
pub fn parse_controllers(
    problem: &Problem,
    s: &str,
) -> Result<Vec<LoopControllerSpec>, InputError> {
    if s.trim() == "all" {
        return Ok(all_controllers(problem));
    }
    s.split(';').map(str::parse).collect()
}

/// What the study runs.
#[derive(Debug, Clone)]
pub struct ClosedLoopJob {
    /// The controllers, in table order.
    pub controllers: Vec<LoopControllerSpec>,
    /// The CFT ratio (None: the nominal optimum's, [`crate::tune::ratio`]).
    pub cft: Option<usize>,
    /// The gear (None: chosen as the ratio is).
    pub gear: Option<usize>,
    /// The true plants.
    pub scenarios: ScenarioSet,
    /// Sample period, delay, noise seed.
    pub settings: LoopSettings,
}

/// Watches a [`run_closed_loop_observed`] study without changing it (a progress
/// display). Called from worker threads; every method defaults to nothing.
pub trait ClosedLoopObserver: Sync {
    /// The nominal optimum's solve: `done` of `total` combinations.
    fn optimum(&self, _done: usize, _total: usize) {}
    /// The runs begin: `total` of them, the clairvoyant optimum of every scenario first,
    /// then every controller on every scenario.
    fn runs_started(&self, _total: usize) {}
    /// Controller `index` (from 1) of `count`, `name`, is built (tuned, where asked) and
    /// then run on every scenario.
    fn controller(&self, _name: &str, _index: usize, _count: usize) {}
    /// One more run done: a clairvoyant optimum, or a controller on a scenario.
    fn run_done(&self) {}
}

/// The observer that watches nothing.
impl ClosedLoopObserver for () {}

/// The nominal optimum's solve, reported to a closed-loop observer.
struct OptimumStage<'a>(&'a dyn ClosedLoopObserver);

impl crate::ocp::solve::SolveObserver for OptimumStage<'_> {
    fn started(&self, total: usize) {
        self.0.optimum(0, total);
    }
    fn combination_done(&self, done: usize, total: usize) {
        self.0.optimum(done, total);
    }
}

/// One controller on one scenario.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioResult {
    /// The scenario's position in the set.
    pub scenario: usize,
    /// Lock-up time, s after the trigger (None: never locked).
    pub lockup_time_s: Option<f64>,
    /// Clutch slip loss, J.
    pub slip_loss_j: f64,
    /// The problem's objective on the run.
    pub objective: f64,
    /// Every constraint met (the target among them).
    pub feasible: bool,
    /// The missed constraints in words ("" when all are met).
    pub missed: String,
    /// Each constraint: met or missed by how much.
    pub constraints: crate::problem::constraints::Verdict,
    /// (objective - clairvoyant) / |clairvoyant| in the objective's sense (positive:
    /// worse); None without a solved reference.
    pub gap_to_clairvoyant_rel: Option<f64>,
    /// Samples the controller ran.
    pub samples: usize,
    /// Of those, the MPC's whose QP its bounded real-time step missed (held or handed
    /// to clarabel, by `mpc_on_miss`); None for a law that solves no QP.
    pub missed_qp: Option<usize>,
    /// Of those, the MPC's whose QP ran on an earlier sample's linearisation (its
    /// Jacobian and factorisation, docs/solver.md); None for a law that solves no QP.
    pub kept_linearisations: Option<usize>,
}

/// A controller over the whole set.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerSummary {
    /// Its name (`--controller` spelling).
    pub name: String,
    /// The law it ran: gains included, to the last bit.
    pub law: String,
    /// The same law for people: the gains to a few significant digits (the table's).
    #[serde(skip)]
    pub law_shown: String,
    /// One entry per scenario, in the set's order.
    pub results: Vec<ScenarioResult>,
    /// Scenarios where every constraint was met.
    pub feasible_scenarios: usize,
    /// Mean objective over the scenarios.
    pub mean_objective: f64,
    /// Worst objective over the scenarios (in the objective's sense).
    pub worst_objective: f64,
    /// Mean gap to the clairvoyant optimum over the scenarios that have one.
    pub mean_gap_rel: Option<f64>,
    /// Worst gap to the clairvoyant optimum.
    pub worst_gap_rel: Option<f64>,
    /// Samples over the set whose QP the MPC's bounded real-time step missed; None for
    /// a law that solves no QP.
    pub missed_qp: Option<usize>,
    /// Samples over the set whose QP ran on an earlier sample's linearisation; None for
    /// a law that solves no QP.
    pub kept_linearisations: Option<usize>,
}

/// A scenario of the set, and its clairvoyant optimum.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioInfo {
    /// Its name.
    pub name: String,
    /// True mu_d over nominal.
    pub friction_factor: f64,
    /// True mass over nominal.
    pub mass_factor: f64,
    /// True trigger speed over nominal.
    pub speed_factor: f64,
    /// Actuator time constant, s, when it differs from the problem's.
    pub actuator_time_constant_s: Option<f64>,
    /// Speed-sensor noise (wheel, flywheel), rad/s.
    pub sensor_noise_rad_s: [f64; 2],
    /// The clairvoyant optimum's status.
    pub clairvoyant_status: Status,
    /// Its objective (None unless solved).
    pub clairvoyant_objective: Option<f64>,
}

/// The study: every controller on every scenario.
#[derive(Debug, Clone, Serialize)]
pub struct ClosedLoopStudy {
    /// The problem's name.
    pub problem: String,
    /// The objective's name and unit.
    pub objective_name: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// Minimised or maximised.
    pub minimise: bool,
    /// The CFT ratio index j run on ([`crate::tune::ratio`]).
    pub cft_index: usize,
    /// Its CFT ratio tau_k,j (−).
    pub tau_k: f64,
    /// The gear run in.
    pub gear: usize,
    /// Where the ratio and the gear came from (`cft_source`, `gear_source`).
    #[serde(flatten)]
    pub chosen_by: crate::tune::ratio::ChosenBy,
    /// Sample period, ms.
    pub sample_ms: f64,
    /// A one-sample computation delay.
    pub delay: bool,
    /// The noise seed.
    pub seed: u64,
    /// What the MPC did with a QP its real-time step missed.
    pub mpc_on_miss: MissPolicy,
    /// The nominal optimum's objective.
    pub nominal_optimum: Option<f64>,
    /// The scenarios, with their clairvoyant optima.
    pub scenarios: Vec<ScenarioInfo>,
    /// The controllers, in the order asked.
    pub controllers: Vec<ControllerSummary>,
    /// The index of the scenario with the largest worst gap over the feedback
    /// controllers (the one the time plots show).
    pub worst_scenario: usize,
    /// Compute time per sample and wall time: they vary from run to run, unlike
    /// everything else here.
    pub timing: ClosedLoopTiming,
    /// Traces of every controller on the worst scenario (not in the JSON).
    #[serde(skip)]
    pub worst_runs: Vec<LoopRun>,
    /// The clairvoyant optimum's slip phase on the worst scenario: (t, F_N, slip).
    #[serde(skip)]
    pub worst_reference: Vec<(f64, f64, f64)>,
    /// Every sample's compute time per controller (not in the JSON: they vary).
    #[serde(skip)]
    pub compute: Vec<Vec<StepTime>>,
}

/// Compute times of a controller's steps on one clock.
#[derive(Debug, Clone, Serialize)]
pub struct TimeStats {
    /// Median, µs.
    pub median_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// Largest, µs.
    pub max_us: f64,
    /// Samples whose step took longer than half the sample period (the real-time
    /// budget: the other half is the measurement, the actuator and the operating
    /// system's share).
    pub over_half_period: usize,
}

impl TimeStats {
    fn of(times_s: &[f64], sample_s: f64) -> TimeStats {
        let mut v: Vec<f64> = times_s.iter().map(|t| t * 1e6).collect();
        v.sort_by(f64::total_cmp);
        let at = |q: f64| match v.len() {
            0 => 0.0,
            n => v[((n - 1) as f64 * q).round() as usize],
        };
        TimeStats {
            median_us: at(0.5),
            p99_us: at(0.99),
            max_us: at(1.0),
            over_half_period: times_s.iter().filter(|&&t| t > 0.5 * sample_s).count(),
        }
    }
}

/// The compute time of one controller's steps over every sample of every scenario.
#[derive(Debug, Clone, Serialize)]
pub struct ComputeTiming {
    /// The controller.
    pub name: String,
    /// Samples timed.
    pub samples: usize,
    /// On the thread's CPU clock: the step's own work, what the real-time bound
    /// (`over_half_period`) is judged on.
    pub cpu: TimeStats,
    /// On the thread's CPU clock over the samples that ran a QP (the MPC's real-time
    /// step, not a clamp: the figure its real-time targets are stated on); None for a law
    /// that runs none.
    pub cpu_qp: Option<TimeStats>,
    /// On the wall clock: the CPU time and whatever the host ran meanwhile.
    pub wall: TimeStats,
    /// Samples whose wall time passed half the period while their CPU time did not:
    /// pre-empted by the host, not over the bound.
    pub preempted: usize,
}

impl ComputeTiming {
    fn of(name: &str, steps: &[StepTime], sample_s: f64) -> ComputeTiming {
        let cpu: Vec<f64> = steps.iter().map(|t| t.cpu_s).collect();
        let wall: Vec<f64> = steps.iter().map(|t| t.wall_s).collect();
        let cpu_qp: Vec<f64> = steps
            .iter()
            .filter(|t| t.ran_qp == Some(true))
            .map(|t| t.cpu_s)
            .collect();
        let runs_qps = steps.iter().any(|t| t.ran_qp.is_some());
        let half = 0.5 * sample_s;
        ComputeTiming {
            name: name.to_string(),
            samples: steps.len(),
            cpu: TimeStats::of(&cpu, sample_s),
            cpu_qp: runs_qps.then(|| TimeStats::of(&cpu_qp, sample_s)),
            wall: TimeStats::of(&wall, sample_s),
            preempted: steps
                .iter()
                .filter(|t| t.wall_s > half && t.cpu_s <= half)
                .count(),
        }
    }
}

/// Timing of a study.
#[derive(Debug, Clone, Serialize)]
pub struct ClosedLoopTiming {
    /// Wall time of the whole study (tuning, references, every run), s.
    pub wall_time_s: f64,
    /// The clock the CPU times are read from.
    pub cpu_clock: CpuClock,
    /// Per controller, in the order of the study.
    pub controllers: Vec<ComputeTiming>,
    /// Threads the runs shared the machine's cores with: wall-clock compute times are
    /// only comparable at the same count and load; the CPU times are the steps' own.
    pub threads: usize,
}

/// A controller built for the loop: its name, law, and how to make a fresh instance.
struct Built {
    name: String,
    law: String,
    /// `law` with the gains as people read them ([`Controller::short_spec`]).
    law_shown: String,
    make: Arc<dyn Fn() -> Box<dyn SampledController> + Send + Sync>,
}

/// The nominal optimum's slip phase as feedforward F_opt(t) and reference s_opt(t).
fn optimum_references(comb: &Combination) -> (ForceProfile, ForceProfile) {
    let slip: Vec<_> = comb
        .profile
        .iter()
        .filter(|r| r.phase == Phase::Slip)
        .collect();
    let times: Vec<f64> = slip.iter().map(|r| r.t_s).collect();
    (
        ForceProfile {
            times: times.clone(),
            forces: slip.iter().map(|r| r.normal_force_n).collect(),
        },
        ForceProfile {
            times,
            forces: slip.iter().map(|r| r.slip_rad_s).collect(),
        },
    )
}

/// Everything the study shares: the problem, the combination, the constraint set, the
/// scenarios and the nominal optimum.
struct Context<'a> {
    problem: &'a Problem,
    goal: Objective,
    set: ConstraintSet,
    scenarios: Vec<LoopScenario>,
    optimum: Combination,
    settings: LoopSettings,
}

impl Context<'_> {
    /// The tuner's cost of a run, from the verdict the run is reported by (its own
    /// plant, the simulator's tolerance): the objective relative to the optimum when
    /// every constraint is met; above any such value, and sloping towards feasibility,
    /// when one is missed.
    fn score(&self, run: &LoopRun) -> f64 {
        let missed = run.verdict.missed();
        if !missed.is_empty() {
            let v: f64 = missed.iter().map(|c| 0.01 + c.relative_violation).sum();
            return 1e9 + 1e6 * v;
        }
        let opt = self.optimum.objective.unwrap_or(0.0).abs();
        let scale = if opt > 1e-9 { opt } else { 1.0 };
        let sign = if self.goal.minimises() { 1.0 } else { -1.0 };
        sign * run.objective / scale
    }

    /// The study's runs of a controller, each reported to `observer`.
    fn run_all(
        &self,
        make: &(dyn Fn() -> Box<dyn SampledController> + Send + Sync),
        observer: &dyn ClosedLoopObserver,
    ) -> Result<Vec<LoopRun>, KersError> {
        self.scenarios
            .par_iter()
            .map(|sc| {
                let run = run_loop(sc, make().as_mut(), &self.settings, &self.set, self.goal);
                observer.run_done();
                run
            })
            .collect()
    }

    fn run_all_with(
        &self,
        make: &(dyn Fn() -> Box<dyn SampledController> + Send + Sync),
        settings: &LoopSettings,
    ) -> Result<Vec<LoopRun>, KersError> {
        self.scenarios
            .par_iter()
            .map(|sc| run_loop(sc, make().as_mut(), settings, &self.set, self.goal))
            .collect()
    }
}

/// The worst case over the scenarios of the ff+pi loop, for argmin (log10 gains).
struct FfPiCost<'a> {
    cx: &'a Context<'a>,
    refs: (ForceProfile, ForceProfile),
}

impl FfPiCost<'_> {
    fn make(&self, g: FfPiGains) -> impl Fn() -> Box<dyn SampledController> + Send + Sync + '_ {
        // A fresh controller per run: its integral starts at 0.
        move || -> Box<dyn SampledController> {
            Box::new(FeedforwardPi::new(
                self.refs.0.clone(),
                self.refs.1.clone(),
                g,
                self.cx.scenarios[0].model.clone(),
                self.cx.settings.sample_s(),
            ))
        }
    }
}

fn ffpi_gains(x: &[f64]) -> FfPiGains {
    FfPiGains {
        kp: 10f64.powf(x[0].clamp(LOG_KP.0, LOG_KP.1)),
        ki: 10f64.powf(x[1].clamp(LOG_KI.0, LOG_KI.1)),
    }
}

impl CostFunction for FfPiCost<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Vec<f64>) -> Result<f64, ArgminError> {
        // Tuned on the same plants with another noise draw than it is scored on.
        let s = &self.cx.settings;
        let tuning = s.with_seed(s.seed().wrapping_add(1));
        let runs = self.cx.run_all_with(&self.make(ffpi_gains(x)), &tuning)?;
        Ok(runs
            .iter()
            .map(|r| self.cx.score(r))
            .fold(f64::NEG_INFINITY, f64::max))
    }
}

/// Back-offs of the lock-up deadline the ff+pi reference may be computed with: the
/// nominal optimum rides the deadline, so tracking it leaves no margin for a plant that
/// slips longer than the model.
const BACKOFFS: [f64; 6] = [0.0, 0.02, 0.05, 0.1, 0.15, 0.2];

/// The nominal optimum's references with the deadline tightened by `backoff` (a
/// fraction); None when that tightened problem does not solve.
fn references(
    cx: &Context,
    backoff: f64,
) -> Result<Option<(ForceProfile, ForceProfile)>, KersError> {
    if backoff == 0.0 {
        return Ok(Some(optimum_references(&cx.optimum)));
    }
    let mut set = cx.set;
    set.lockup_deadline_s = set.lockup_deadline_s.map(|d| d * (1.0 - backoff));
    let solver = CombinationSolver::new(cx.problem, cx.optimum.cft_index, cx.optimum.gear)?;
    let comb = solver.solve(set, &mut None)?;
    Ok(comb.status.is_solved().then(|| optimum_references(&comb)))
}

/// The ff+pi design: for each back-off, the PI gains that minimise the worst case over
/// the scenarios (Nelder–Mead on log10 gains); the best of them.
/// What the ff+pi tuning found: the gains, the back-off, the references, and what a
/// user must know about the search (a gain on its bound, the iteration limit).
struct FfPiTuned {
    gains: FfPiGains,
    backoff: f64,
    refs: (ForceProfile, ForceProfile),
    notes: Vec<String>,
}

/// Search box of the log10 gains (K_p in N s/rad, K_i in N/rad).
const LOG_KP: (f64, f64) = (-3.0, 5.0);
const LOG_KI: (f64, f64) = (-3.0, 6.0);

fn search_notes(x: &[f64], converged: bool) -> Vec<String> {
    let mut notes = Vec::new();
    for (name, v, (lo, hi)) in [("K_p", x[0], LOG_KP), ("K_i", x[1], LOG_KI)] {
        if v >= hi - 1e-6 || v <= lo + 1e-6 {
            let side = if v >= hi - 1e-6 { hi } else { lo };
            notes.push(format!("{name} is on the bound 1e{side} of its search"));
        }
    }
    if !converged {
        notes.push("Nelder-Mead stopped at its iteration limit".into());
    }
    notes
}

fn tune_ffpi(cx: &Context) -> Result<FfPiTuned, KersError> {
    let backoffs: &[f64] = if cx.set.lockup_deadline_s.is_some() {
        &BACKOFFS
    } else {
        &BACKOFFS[..1]
    };
    let mut best: Option<(f64, FfPiTuned)> = None;
    for &b in backoffs {
        let Some(refs) = references(cx, b)? else {
            continue;
        };
        let cost = FfPiCost { cx, refs };
        // log10 gains: K_p 10 N s/rad, K_i 10 N/rad, and a decade and a half along each.
        let simplex = vec![vec![1.0, 1.0], vec![2.5, 1.0], vec![1.0, 2.5]];
        let solver = NelderMead::new(simplex)
            .with_sd_tolerance(1e-4)
            .map_err(|e| KersError::Numerical(e.to_string()))?;
        let res = Executor::new(cost, solver)
            .configure(|s| s.max_iters(40))
            .run()
            .map_err(|e| KersError::Numerical(format!("tuning ff+pi: {e}")))?;
        let st = res.state();
        let x = st
            .get_best_param()
            .cloned()
            .ok_or_else(|| KersError::Numerical("tuning ff+pi: no point evaluated".into()))?;
        let c = st.get_best_cost();
        let converged = !matches!(
            st.get_termination_status(),
            TerminationStatus::Terminated(TerminationReason::MaxItersReached)
        );
        let refs = res.problem.problem.as_ref().map(|p| p.refs.clone());
        if best.as_ref().is_none_or(|(bc, _)| c < *bc) {
            if let Some(refs) = refs {
                let tuned = FfPiTuned {
                    gains: ffpi_gains(&x),
                    backoff: b,
                    refs,
                    notes: search_notes(&x, converged),
                };
                best = Some((c, tuned));
            }
        }
    }
    best.map(|(_, t)| t)
        .ok_or_else(|| KersError::Numerical("ff+pi: no reference solved".into()))
}

fn sampled_law(c: Controller, cx: &Context) -> Result<Built, KersError> {
    let model = cx.scenarios[0].model.clone();
    let ts = cx.settings.sample_s();
    let (law, c_shown) = (c.to_string(), c.short_spec());
    let make: Arc<dyn Fn() -> Box<dyn SampledController> + Send + Sync> = match c {
        Controller::Pid(pid) => Arc::new(move || Box::new(SampledPid::new(pid, model.clone(), ts))),
        Controller::Constant(f) => Arc::new(move || {
            let constant = ForceProfile {
                times: vec![0.0],
                forces: vec![f],
            };
            Box::new(Replay::new(constant, ts))
        }),
        Controller::Profile(p) => Arc::new(move || Box::new(Replay::new(p.clone(), ts))),
    };
    Ok(Built {
        name: law.clone(),
        law,
        law_shown: c_shown,
        make,
    })
}

/// The law with a note for each tuned gain on a bound of its search (as `tune` says it):
/// the family wants more than the search allows.
fn with_bound_notes(mut b: Built, at_bounds: &[GainAtBound]) -> Built {
    for g in at_bounds {
        let note = format!("; {g} of its search");
        b.law.push_str(&note);
        b.law_shown.push_str(&note);
    }
    b
}

fn build(spec: &LoopControllerSpec, cx: &Context, ev: &Evaluator) -> Result<Built, KersError> {
    let named = |name: String, mut b: Built| {
        b.name = name;
        b
    };
    Ok(match spec {
        LoopControllerSpec::Fixed(c) => sampled_law(c.clone(), cx)?,
        LoopControllerSpec::Tuned(k) => {
            let run = tune(ev, *k, &[], &TuneSettings::default(), Arc::new(Silent))?;
            let b = sampled_law(k.controller(&run.gain_vector), cx)?;
            with_bound_notes(named(spec.to_string(), b), &run.at_bounds)
        }
        LoopControllerSpec::RobustPi => {
            let setups: Vec<_> = robust_scenarios(cx.problem, ev)?
                .into_iter()
                .map(|s| s.setup)
                .collect();
            let k = ControllerKind::Pi;
            let run = tune(ev, k, &setups, &TuneSettings::default(), Arc::new(Silent))?;
            let b = sampled_law(k.controller(&run.gain_vector), cx)?;
            with_bound_notes(named(spec.to_string(), b), &run.at_bounds)
        }
        LoopControllerSpec::Mpc | LoopControllerSpec::MpcEstimator => {
            let (j, g) = (cx.optimum.cft_index, cx.optimum.gear);
            let mut mpc = Mpc::new(cx.problem, j, g, cx.set, cx.settings.sample_s(), 1)?
                .with_on_miss(cx.settings.on_miss());
            let mut law = String::from(
                "nonlinear MPC, one SQP iteration per sample (real-time iteration) of the two-phase \
                 transcription (30 + 15 intervals, up to 50 slip intervals of at most 25 ms on \
                 a long slip phase) on the nominal model, shrinking horizon, warm start from \
                 the previous sample, linearised anew where its active set moved or the warm \
                 start left the last linearisation's neighbourhood (0.1 scaled), the plan at \
                 the trigger made before the event, a margin \
                 on a deadline from the measured slip rate against the model's, clamping when \
                 the model cannot meet it",
            );
            law.push_str(match cx.settings.on_miss() {
                MissPolicy::Hold => "; a QP the active-set prediction misses holds the last plan",
                MissPolicy::Solve => "; a QP the active-set prediction misses goes to clarabel",
            });
            if *spec == LoopControllerSpec::MpcEstimator {
                mpc = mpc.with_estimator();
                law.push_str("; mu_d estimated online by recursive least squares on the slip rate");
            }
            Built {
                name: spec.to_string(),
                law_shown: law.clone(),
                law,
                make: Arc::new(move || Box::new(mpc.clone())),
            }
        }
        LoopControllerSpec::OpenLoop => {
            let (ff, _) = optimum_references(&cx.optimum);
            let mut b = sampled_law(Controller::Profile(ff), cx)?;
            b.law = "the nominal optimum's F_N(t)".into();
            b.law_shown = b.law.clone();
            named(spec.to_string(), b)
        }
        LoopControllerSpec::FfPi => {
            let t = tune_ffpi(cx)?;
            let (g, (ff, sref)) = (t.gains, t.refs);
            let (model, ts) = (cx.scenarios[0].model.clone(), cx.settings.sample_s());
            let law_with = |k: &dyn Fn(f64) -> String| {
                let mut law = format!(
                    "F_opt(t) + {} (s - s_opt(t)) + {} int(s - s_opt) dt, the optimum for the \
                     deadline backed off by {:.0} %; tuned for the worst case over these \
                     scenarios (another noise draw)",
                    k(g.kp),
                    k(g.ki),
                    t.backoff * 100.0
                );
                for n in &t.notes {
                    law.push_str(&format!("; {n}"));
                }
                law
            };
            Built {
                name: spec.to_string(),
                law: law_with(&|v| v.to_string()),
                law_shown: law_with(&shown),
                make: Arc::new(move || {
                    Box::new(FeedforwardPi::new(
                        ff.clone(),
                        sref.clone(),
                        g,
                        model.clone(),
                        ts,
                    ))
                }),
            }
        }
    })
}

/// The clairvoyant optimum of each scenario: the same combination solved with the true
/// parameters from the true trigger state, under the nominal constraint set.
fn clairvoyant(
    cx: &Context,
    observer: &dyn ClosedLoopObserver,
) -> Result<Vec<Combination>, KersError> {
    let (j, g) = (cx.optimum.cft_index, cx.optimum.gear);
    cx.scenarios
        .par_iter()
        .map(|sc| {
            let solver = CombinationSolver::from_trigger(&sc.problem, j, g, sc.at)?;
            let c = solver.solve(cx.set, &mut None);
            observer.run_done();
            c
        })
        .collect()
}

fn gap(goal: Objective, v: f64, reference: Option<f64>) -> Option<f64> {
    let r = reference?;
    let d = if goal.minimises() { v - r } else { r - v };
    Some(d / r.abs().max(1e-9))
}

fn summarise(
    b: &Built,
    runs: &[LoopRun],
    refs: &[Option<f64>],
    goal: Objective,
) -> ControllerSummary {
    let results: Vec<ScenarioResult> = runs
        .iter()
        .enumerate()
        .map(|(i, r)| ScenarioResult {
            scenario: i,
            lockup_time_s: r.result.lockup_time_s,
            slip_loss_j: r.result.slip_loss_j,
            objective: r.objective,
            feasible: r.verdict.met,
            missed: r.verdict.summary(),
            constraints: r.verdict.clone(),
            // A run that misses a constraint has no gap: it did not solve the problem.
            gap_to_clairvoyant_rel: gap(goal, r.objective, refs[i]).filter(|_| r.verdict.met),
            samples: r.samples.len(),
            missed_qp: r.missed_samples,
            kept_linearisations: r.kept_linearisations,
        })
        .collect();
    let n = results.len().max(1) as f64;
    let worse = |a: f64, b: f64| if goal.minimises() { a.max(b) } else { a.min(b) };
    let gaps: Vec<f64> = results
        .iter()
        .filter_map(|r| r.gap_to_clairvoyant_rel)
        .collect();
    ControllerSummary {
        name: b.name.clone(),
        law: b.law.clone(),
        law_shown: b.law_shown.clone(),
        feasible_scenarios: results.iter().filter(|r| r.feasible).count(),
        mean_objective: results.iter().map(|r| r.objective).sum::<f64>() / n,
        worst_objective: results
            .iter()
            .map(|r| r.objective)
            .reduce(worse)
            .unwrap_or(f64::NAN),
        mean_gap_rel: (!gaps.is_empty()).then(|| gaps.iter().sum::<f64>() / gaps.len() as f64),
        worst_gap_rel: gaps.iter().copied().reduce(f64::max),
        missed_qp: results.iter().map(|r| r.missed_qp).sum(),
        kept_linearisations: results.iter().map(|r| r.kept_linearisations).sum(),
        results,
    }
}

/// Runs the study: the nominal optimum, the scenarios and their clairvoyant optima,
/// each controller built (tuned where asked) and run on every scenario.
pub fn run_closed_loop(
    problem: &Problem,
    job: &ClosedLoopJob,
) -> Result<ClosedLoopStudy, KersError> {
    run_closed_loop_observed(problem, job, &())
}

/// [`run_closed_loop`], watched by `observer`.
pub fn run_closed_loop_observed(
    problem: &Problem,
    job: &ClosedLoopJob,
    observer: &dyn ClosedLoopObserver,
) -> Result<ClosedLoopStudy, KersError> {
    let t0 = std::time::Instant::now();
    let goal = problem.goal()?;
    if goal.windowed() {
        // Their optima shape the locked phase (T_kw, the switch-off) too, which the
        // clutch controllers here do not command.
        return Err(KersError::Input(InputError::new(
            "objective",
            goal.name(),
            "min-time or min-dissipation (the closed loop compares clutch controllers of the \
             slip phase; max-recovery and max-boost optima also shape the locked phase)",
        )));
    }
    let stage = OptimumStage(observer);
    let chosen = crate::tune::ratio::choose_observed(problem, job.cft, job.gear, &stage)?;
    let (sol, comb) = chosen.optimum(problem, &stage)?.ok_or_else(|| {
        KersError::Input(InputError::new(
            "objective",
            "null",
            "a problem with an objective",
        ))
    })?;
    if !comb.status.is_solved() {
        // Say why in the combination's own terms (its status and the physical bound); of
        // several, that none solved.
        let n = sol.combinations.len();
        let none = if n > 1 {
            format!("none of the {n} combinations solved; ")
        } else {
            String::new()
        };
        let reason = comb
            .reason
            .as_ref()
            .map_or(String::new(), |r| format!(": {r}"));
        return Err(KersError::Numerical(format!(
            "the nominal optimum did not solve ({none}j = {} in gear {}: {}{reason}); the \
             closed loop needs its profile",
            comb.cft_index,
            comb.gear,
            comb.status.label(),
        )));
    }
    let optimum = comb;
    let (j, g) = (optimum.cft_index, optimum.gear);
    if optimum.phase_durations_s[0] <= 0.0 {
        // tau_kin already lies in the CVT range at the trigger: the plates lock at once.
        // Name what chose the ratio: the user's --cft, or the optimum.
        let field = match chosen.by.cft {
            crate::tune::ratio::Source::Asked => "--cft",
            _ => "the optimum's ratio",
        };
        return Err(KersError::Input(InputError::new(
            field,
            format!("j = {j} (gear {g})"),
            "a ratio whose engagement slips: on this one the plates are in sync at the \
             trigger and lock at once, so a clutch controller has nothing to do (give \
             another with --cft; `kers-opt solve` shows each ratio's slip phase)",
        )));
    }
    let set = CombinationSolver::new(problem, j, g)?.constraints();
    let at = problem.trigger_state()?;
    let scenarios = job.scenarios.build(problem, j, g, &at, &set)?;
    let cx = Context {
        problem,
        goal,
        set,
        scenarios,
        optimum,
        settings: job.settings,
    };
    let n_runs = cx.scenarios.len() * (1 + job.controllers.len());
    observer.runs_started(n_runs);
    let refs: Vec<Combination> = clairvoyant(&cx, observer)?;
    let ref_obj: Vec<Option<f64>> = refs
        .iter()
        .map(|c| c.objective.filter(|_| c.status.is_solved()))
        .collect();
    let ev = Evaluator::new(problem, Some(j), Some(g), None)?;
    let mut controllers = Vec::new();
    let mut all_runs = Vec::new();
    for (i, spec) in job.controllers.iter().enumerate() {
        observer.controller(&spec.to_string(), i + 1, job.controllers.len());
        let b = build(spec, &cx, &ev)?;
        let runs = cx.run_all(b.make.as_ref(), observer)?;
        controllers.push(summarise(&b, &runs, &ref_obj, goal));
        all_runs.push(runs);
    }
    let worst_scenario = worst_scenario(&controllers, &job.controllers);
    let compute: Vec<Vec<StepTime>> = all_runs
        .iter()
        .map(|runs| {
            runs.iter()
                .flat_map(|r| r.compute.iter().copied())
                .collect()
        })
        .collect();
    let worst_runs = all_runs
        .iter()
        .map(|runs| runs[worst_scenario].clone())
        .collect();
    let worst_reference = refs[worst_scenario]
        .profile
        .iter()
        .filter(|r| r.phase == Phase::Slip)
        .map(|r| (r.t_s, r.normal_force_n, r.slip_rad_s))
        .collect();
    let timing = ClosedLoopTiming {
        wall_time_s: t0.elapsed().as_secs_f64(),
        threads: rayon::current_num_threads(),
        cpu_clock: CPU_CLOCK,
        controllers: controllers
            .iter()
            .zip(&compute)
            .map(|(c, steps)| ComputeTiming::of(&c.name, steps, cx.settings.sample_s()))
            .collect(),
    };
    Ok(ClosedLoopStudy {
        problem: problem.name().to_string(),
        objective_name: goal.name(),
        unit: goal.unit(),
        minimise: goal.minimises(),
        cft_index: j,
        tau_k: chosen.tau_k,
        gear: g,
        chosen_by: chosen.by,
        sample_ms: job.settings.sample_s() * 1e3,
        delay: job.settings.delay(),
        seed: job.settings.seed(),
        mpc_on_miss: job.settings.on_miss(),
        nominal_optimum: cx.optimum.objective,
        scenarios: cx
            .scenarios
            .iter()
            .zip(&refs)
            .map(|(sc, r)| ScenarioInfo {
                name: sc.name.clone(),
                friction_factor: sc.spec.friction_factor,
                mass_factor: sc.spec.mass_factor,
                speed_factor: sc.spec.speed_factor,
                actuator_time_constant_s: sc.spec.actuator_time_constant_s,
                sensor_noise_rad_s: [
                    sc.spec.wheel_speed_noise_rad_s,
                    sc.spec.flywheel_speed_noise_rad_s,
                ],
                clairvoyant_status: r.status,
                clairvoyant_objective: r.objective.filter(|_| r.status.is_solved()),
            })
            .collect(),
        controllers,
        worst_scenario,
        timing,
        worst_runs,
        worst_reference,
        compute,
    })
}

/// The scenario the feedback controllers find hardest: the most of them missing a
/// constraint, then the largest gap to the clairvoyant optimum among them, then the
/// lowest index.
fn worst_scenario(cs: &[ControllerSummary], specs: &[LoopControllerSpec]) -> usize {
    let n = cs.first().map_or(0, |c| c.results.len());
    let badness = |i: usize| {
        let feedback = || {
            cs.iter()
                .zip(specs)
                .filter(|(_, s)| **s != LoopControllerSpec::OpenLoop)
                .map(|(c, _)| &c.results[i])
        };
        let missed = feedback().filter(|r| !r.feasible).count();
        let gap = feedback()
            .filter_map(|r| r.gap_to_clairvoyant_rel)
            .fold(f64::NEG_INFINITY, f64::max);
        (missed, gap)
    };
    (0..n)
        .max_by(|&a, &b| {
            let ((ma, ga), (mb, gb)) = (badness(a), badness(b));
            ma.cmp(&mb).then(ga.total_cmp(&gb)).then(b.cmp(&a))
        })
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bound is judged on CPU time: a step the host held up (long on the wall clock,
    /// short on the CPU) counts as pre-empted, not over the bound; one whose own work is
    /// long counts over the bound on both clocks.
    #[test]
    fn a_preempted_step_is_not_over_the_bound() {
        let step = |wall_s, cpu_s| StepTime {
            wall_s,
            cpu_s,
            ran_qp: None,
        };
        let t = 1e-3;
        let steps = [
            step(1e-4, 1e-4),
            step(8e-4, 1e-4),
            step(9e-4, 7e-4),
            step(2e-4, 2e-4),
        ];
        let c = ComputeTiming::of("x", &steps, t);
        assert_eq!(c.samples, 4);
        assert_eq!(c.cpu.over_half_period, 1);
        assert_eq!(c.wall.over_half_period, 2);
        assert_eq!(c.preempted, 1);
        assert!((c.cpu.max_us - 700.0).abs() < 1e-9, "{:?}", c.cpu);
        assert!((c.wall.max_us - 900.0).abs() < 1e-9, "{:?}", c.wall);
        assert!(
            c.cpu_qp.is_none(),
            "a law that runs no QP has no QP figures"
        );
    }

    /// The QP samples' figures leave out the samples that ran no QP (an MPC's clamp):
    /// their median is the QP steps' own, however many cheap clamps the run has.
    #[test]
    fn the_qp_samples_figures_leave_the_clamps_out() {
        let step = |cpu_s, qp| StepTime {
            wall_s: cpu_s,
            cpu_s,
            ran_qp: Some(qp),
        };
        let mut steps = vec![step(1e-6, false); 5];
        steps.extend([step(4e-5, true), step(5e-5, true), step(6e-5, true)]);
        let c = ComputeTiming::of("mpc", &steps, 1e-3);
        let qp = c.cpu_qp.expect("an MPC's steps run QPs");
        assert!((qp.median_us - 50.0).abs() < 1e-9, "{qp:?}");
        assert!((qp.max_us - 60.0).abs() < 1e-9, "{qp:?}");
        assert!((c.cpu.median_us - 1.0).abs() < 1e-9, "{:?}", c.cpu);
    }
}
