//! `pareto`: the lock-up-time versus slip-loss front by the epsilon-constraint method
//! (docs/model.md §7): min-dissipation solves with the lock-up deadline swept, on one ratio,
//! with every baseline and tuned controller placed on the same axes.
//!
//! Each baseline's own lock-up time is added to the swept deadlines, so "the baseline
//! lies on or above the front" is checked against an optimum solved at exactly that
//! deadline, not against an interpolation.

use rayon::prelude::*;
use serde::Serialize;

use crate::error::{InputError, KersError};
use crate::ocp::solve::SolveObserver;
use crate::ocp::solve::{CombinationSolver, Status};
use crate::problem::{Choice, Limit, Objective, Problem, Provenance};
use crate::sim::controller::Controller;
use crate::study::{study_controllers, RowKind};
use crate::tune::cost::Evaluator;
use crate::tune::gains::ControllerKind;
use crate::tune::ratio::{choose_observed, ChosenBy};

/// Latest deadline swept, as a multiple of the fastest possible lock-up, when no
/// baseline locks up later.
const DEFAULT_SPAN: f64 = 3.0;

/// One point of the front: the min-dissipation optimum at one lock-up deadline.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrontPoint {
    /// The lock-up deadline imposed, s after the trigger.
    pub deadline_s: f64,
    /// The min-dissipation solve's status at that deadline.
    pub status: Status,
    /// Why it did not solve, in the user's terms (null when solved).
    pub reason: Option<String>,
    /// The optimum's lock-up time T1, s (null unless solved: an unconverged iterate's T1
    /// is no result).
    pub lockup_time_s: Option<f64>,
    /// Minimum slip loss with lock-up by the deadline, J (null unless solved).
    pub slip_loss_j: Option<f64>,
    /// The swept grid (true) or a baseline's lock-up time (false).
    pub grid: bool,
}

/// A baseline or tuned controller placed against the front.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControllerPoint {
    /// The controller's name: its spec for a baseline (`p:50`), `tuned p` or `tuned pi`.
    pub name: String,
    /// Baseline or tuned.
    pub kind: RowKind,
    /// The full controller spec (round-trips through `--controller`).
    pub controller: String,
    /// Its lock-up time after the trigger, s (null: it never locks).
    pub lockup_time_s: Option<f64>,
    /// Its clutch slip loss up to lock-up (to the end of the run if it never locks), J.
    pub slip_loss_j: f64,
    /// Its run reaches the problem's target flywheel speed.
    pub reached_target: bool,
    /// The front's loss at this controller's lock-up time (solved at that deadline).
    pub front_slip_loss_j: Option<f64>,
    /// (controller − front)/front: how far above the front it sits.
    pub above_front_rel: Option<f64>,
}

/// What `pareto` reports: the lock-up-time versus slip-loss front on one ratio and gear,
/// and the controllers placed against it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Front {
    /// The problem's name.
    pub problem: String,
    /// The `--set` overrides and the content hash of the problem.
    pub provenance: Provenance,
    /// The CFT ratio index j of the front.
    pub cft_index: usize,
    /// Its CFT ratio tau_k,j (−).
    pub tau_k: f64,
    /// The gear of the front.
    pub gear: usize,
    /// Where the ratio and the gear came from (`cft_source`, `gear_source`; see
    /// [`crate::tune::ratio`]).
    #[serde(flatten)]
    pub chosen_by: ChosenBy,
    /// Fastest lock-up possible (F_N,max through the actuator), s.
    pub fastest_lockup_s: f64,
    /// The front, one point per deadline in increasing order: the swept grid and the
    /// lock-up times of the controllers that reach the target.
    pub points: Vec<FrontPoint>,
    /// Slip loss never rises with a later deadline (within the solver tolerance), over
    /// the solved points.
    pub monotone: bool,
    /// The baselines and the tuned P and PI, each against the front.
    pub controllers: Vec<ControllerPoint>,
    /// Where the time went.
    pub timing: FrontTiming,
}

/// Kept apart so that the rest compares byte for byte.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrontTiming {
    /// The whole front, s.
    pub wall_time_s: f64,
}

/// Relative slack for "on or above" and "monotone": the optimiser's mesh and tolerance.
pub const FRONT_TOLERANCE: f64 = 1e-4;

/// The stages of a front, in the order they run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParetoStage {
    /// The problem's optimum, for its ratio and gear (skipped with both given, or
    /// without an objective).
    Optimum,
    /// The fastest lock-up, the baselines and the tuned P and PI.
    Controllers,
    /// The min-dissipation solves, one per deadline: `points` of them.
    Front {
        /// How many deadlines: the swept grid's and the controllers' own lock-up times.
        points: usize,
    },
}

/// Watches a [`pareto_observed`] run without changing it (a progress display). Called
/// from worker threads; every method defaults to nothing.
pub trait ParetoObserver: Sync {
    /// A stage begins.
    fn stage(&self, _stage: ParetoStage) {}
    /// During [`ParetoStage::Front`]: `done` of `total` front points solved.
    fn point_done(&self, _done: usize, _total: usize) {}
}

/// The observer that watches nothing.
impl ParetoObserver for () {}

/// The optimum's solve for the ratio, announced as its stage when it runs.
struct OptimumStage<'a>(&'a dyn ParetoObserver);

impl SolveObserver for OptimumStage<'_> {
    fn started(&self, _total: usize) {
        self.0.stage(ParetoStage::Optimum);
    }
}

/// Most grid points on the deadline axis.
pub const MAX_POINTS: usize = 200;

/// Refuses a front that cannot be asked for, before any work: `n_points` outside 2 to
/// [`MAX_POINTS`].
pub fn check_request(n_points: usize) -> Result<(), InputError> {
    if !(2..=MAX_POINTS).contains(&n_points) {
        return Err(InputError::new(
            "--points",
            n_points.to_string(),
            crate::problem::choice::whole_rule(2, Some(MAX_POINTS as u64)),
        ));
    }
    Ok(())
}

/// The front of `problem` on `n_points` deadlines (see the module documentation);
/// `cft`/`gear` None: the optimum's ratio and gear, or the scenario's without an
/// objective ([`crate::tune::ratio`]).
pub fn pareto(
    problem: &Problem,
    n_points: usize,
    cft: Option<usize>,
    gear: Option<usize>,
) -> Result<Front, KersError> {
    pareto_observed(problem, n_points, cft, gear, &())
}

/// [`pareto`], with `observer` told of each stage and each front point. The result is
/// the same whatever the observer.
pub fn pareto_observed(
    problem: &Problem,
    n_points: usize,
    cft: Option<usize>,
    gear: Option<usize>,
    observer: &dyn ParetoObserver,
) -> Result<Front, KersError> {
    let t0 = std::time::Instant::now();
    check_request(n_points)?;
    // The min-dissipation version of the problem: same scenario, target and constraints.
    let chosen = choose_observed(problem, cft, gear, &OptimumStage(observer))?;
    let (cft, gear) = (chosen.cft_index, chosen.gear);
    let base = problem.edited(|f| {
        f.objective = Some(Objective::MinDissipation);
        f.window_s = None;
        f.choices.cft = Choice::One(cft);
        f.choices.gear = Choice::One(gear);
        f.constraints.lockup_deadline_s = None;
    })?;
    observer.stage(ParetoStage::Controllers);
    let ev = Evaluator::new(
        &base,
        Some(cft),
        Some(gear),
        Some(crate::tune::Metric::SlipLoss),
    )?;
    let fastest = ev
        .evaluate(&Controller::Constant(ev.plant().f_max))?
        .lockup_time_s
        .ok_or_else(|| {
            KersError::Numerical("the clutch does not lock up even at F_N,max".into())
        })?;
    if fastest <= 0.0 {
        // tau_kin starts inside the CVT range: the clutch locks at the trigger, with no
        // slip phase, so lock-up time and slip loss have no trade-off to draw.
        return Err(InputError::new(
            "--cft",
            cft.to_string(),
            format!(
                "on j = {cft} in gear {gear} the clutch locks at the trigger (tau_kin starts \
                 inside the CVT range): there is no slip phase, so no front of lock-up time \
                 against slip loss; choose a ratio that slips (--cft)"
            ),
        )
        .into());
    }
    // Baselines and tuned controllers, as points.
    let tuned_problem = base.edited(|f| {
        f.constraints.lockup_deadline_s =
            Some(Limit::Baseline(crate::problem::BaselineTag::Baseline))
    })?;
    let tev = Evaluator::new(&tuned_problem, Some(cft), Some(gear), None)?;
    let named = study_controllers(&tev, &[ControllerKind::P, ControllerKind::Pi])?;
    let evals: Vec<_> = named
        .par_iter()
        .map(|n| ev.evaluate(&n.controller))
        .collect::<Result<_, KersError>>()?;
    let latest = evals
        .iter()
        .filter(|e| e.reached_target)
        .filter_map(|e| e.lockup_time_s)
        .fold(fastest * DEFAULT_SPAN, f64::max);
    let lo = fastest * (1.0 + 1e-3);
    let mut deadlines: Vec<(f64, bool)> = (0..n_points)
        .map(|i| (lo + (latest - lo) * i as f64 / (n_points - 1) as f64, true))
        .collect();
    for e in &evals {
        if let (true, Some(t)) = (e.reached_target, e.lockup_time_s) {
            if t >= lo {
                deadlines.push((t, false));
            }
        }
    }
    deadlines.sort_by(|a, b| a.0.total_cmp(&b.0));
    deadlines.dedup_by(|a, b| a.0 == b.0);
    observer.stage(ParetoStage::Front {
        points: deadlines.len(),
    });
    let done = std::sync::atomic::AtomicUsize::new(0);
    // One combination prepared once (trigger state, baseline run) and solved at every
    // deadline, an SQP workspace per thread reused across the deadlines.
    let solver = CombinationSolver::new(&base, cft, gear)?;
    let points: Vec<FrontPoint> = deadlines
        .par_iter()
        .map_init(
            || None,
            |ws, &(d, grid)| {
                let mut set = solver.constraints();
                set.lockup_deadline_s = Some(d);
                let c = &solver.solve(set, ws)?;
                let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                observer.point_done(n, deadlines.len());
                Ok(FrontPoint {
                    deadline_s: d,
                    status: c.status,
                    reason: c.reason.clone(),
                    lockup_time_s: c.status.is_solved().then_some(c.lockup_time_s),
                    slip_loss_j: c.status.is_solved().then_some(c.objective).flatten(),
                    grid,
                })
            },
        )
        .collect::<Result<_, KersError>>()?;
    let solved: Vec<(f64, f64)> = points
        .iter()
        .filter_map(|p| p.slip_loss_j.map(|q| (p.deadline_s, q)))
        .collect();
    let monotone = solved
        .windows(2)
        .all(|w| w[1].1 <= w[0].1 * (1.0 + FRONT_TOLERANCE));
    let controllers = named
        .iter()
        .zip(&evals)
        .map(|(n, e)| {
            let front = e.lockup_time_s.and_then(|t| {
                points
                    .iter()
                    .find(|p| p.deadline_s == t)
                    .and_then(|p| p.slip_loss_j)
            });
            ControllerPoint {
                name: n.name.clone(),
                kind: n.kind,
                controller: n.controller.to_string(),
                lockup_time_s: e.lockup_time_s,
                slip_loss_j: e.slip_loss_j,
                reached_target: e.reached_target,
                front_slip_loss_j: front,
                above_front_rel: front.map(|f| (e.slip_loss_j - f) / f),
            }
        })
        .collect();
    let p = ev.plant();
    Ok(Front {
        problem: problem.name().into(),
        provenance: problem.provenance().clone(),
        cft_index: p.cft_index,
        tau_k: p.tau_k,
        gear: p.gear,
        chosen_by: chosen.by,
        fastest_lockup_s: fastest,
        points,
        monotone,
        controllers,
        timing: FrontTiming {
            wall_time_s: t0.elapsed().as_secs_f64(),
        },
    })
}
