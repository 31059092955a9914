//! Solving a problem: every (CFT ratio, gear) combination in parallel, each from a
//! simulation of the baseline controller, then ranked (MODEL.md §7).

use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::error::{InputError, KersError};
use crate::model::plant::{Direction, Phase, Plant};
use crate::ocp::sqp::{self, SqpResult, SqpSettings, SqpStatus, SqpTiming};
use crate::ocp::transcription::{Goal, Limits, Mesh, Transcription};
use crate::problem::{sense_name, Choice, Limit, Objective, Problem};
use crate::sim::controller::{Controller, ForceProfile};
use crate::sim::simulate::{simulate, state_at_trigger, Sample, SimOptions, SimResult, SimSetup};
use crate::units::{m_s_to_kmh, rad_s_to_rpm};

/// One row of an optimal profile (phase-1 and phase-2 nodes), SI plus edge units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProfileRow {
    pub t_s: f64,
    pub phase: Phase,
    pub normal_force_n: f64,
    pub kers_torque_nm: f64,
    pub w_w_rad_s: f64,
    pub w_f_rad_s: f64,
    pub speed_kmh: f64,
    pub flywheel_rpm: f64,
    pub slip_rad_s: f64,
    pub w_cv_rad_s: f64,
    pub w_ck_rad_s: f64,
    pub clutch_loss_j: f64,
    pub flywheel_energy_j: f64,
}

/// The result of one combination.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Combination {
    pub cft_index: usize,
    pub tau_k: f64,
    pub gear: usize,
    /// solved, max_iterations, infeasible, numerical_error.
    pub status: &'static str,
    pub reason: Option<String>,
    /// The objective in its own unit (s, J, J, km/h); null unless solved.
    pub objective: Option<f64>,
    pub phase_durations_s: [f64; 2],
    pub lockup_time_s: f64,
    pub clutch_loss_j: f64,
    pub flywheel_energy_j: f64,
    pub iterations: usize,
    pub constraint_violation: f64,
    pub stationarity: f64,
    /// The baseline controller on the same combination, and its objective value.
    pub baseline_objective: Option<f64>,
    #[serde(skip)]
    pub profile: Vec<ProfileRow>,
    #[serde(skip)]
    pub timing: SqpTiming,
    #[serde(skip)]
    pub solve_time_s: f64,
    #[serde(skip)]
    pub baseline: Option<SimResult>,
}

/// Timing of a whole solve, kept apart so the rest compares byte for byte.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SolveTiming {
    pub wall_time_s: f64,
    pub combinations: Vec<CombinationTiming>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CombinationTiming {
    pub cft_index: usize,
    pub gear: usize,
    pub solve_time_s: f64,
    #[serde(flatten)]
    pub sqp: SqpTiming,
}

/// The best combination.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Best {
    pub cft_index: usize,
    pub tau_k: f64,
    pub gear: usize,
    pub objective: Option<f64>,
    pub status: &'static str,
}

/// Everything `solve` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Solution {
    pub problem: String,
    pub objective_name: &'static str,
    pub objective_unit: &'static str,
    pub sense: &'static str,
    pub baseline_controller: String,
    /// Constraint values actually imposed (after "baseline" was computed).
    pub imposed: ImposedLimits,
    pub mesh: [usize; 3],
    pub best: Option<Best>,
    pub combinations: Vec<Combination>,
    pub timing: SolveTiming,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ImposedLimits {
    pub rate_limit_n_per_s: Option<f64>,
    pub clutch_energy_budget_j: Option<f64>,
    pub lockup_deadline_s: Option<f64>,
    pub smooth_lockup_force_n: Option<f64>,
    pub power_cap_w: Option<f64>,
    pub target_flywheel_rpm: Option<f64>,
    pub window_s: Option<f64>,
}

impl Solution {
    /// Did every combination end honestly (solved or proven infeasible)? The best one
    /// must be solved.
    pub fn converged(&self) -> bool {
        matches!(&self.best, Some(b) if b.status == "solved")
    }
}

fn status_name(s: &SqpStatus) -> &'static str {
    match s {
        SqpStatus::Solved => "solved",
        SqpStatus::MaxIterations => "max_iterations",
        SqpStatus::Infeasible(_) => "infeasible",
        SqpStatus::NumericalError(_) => "numerical_error",
    }
}

/// The objective of a problem, in its unit; `minimise` tells the sense.
fn objective_of(goal: Goal, t1: f64, t2: f64, q: f64, w_w: f64, w_f: f64, p: &Plant) -> f64 {
    match goal {
        Goal::MinTime => t1 + t2,
        Goal::MinDissipation => q,
        Goal::MaxRecovery { .. } => 0.5 * p.j_f * w_f * w_f,
        Goal::MaxBoost { .. } => m_s_to_kmh(w_w * p.wheel_radius),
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

/// A simulation's value of the problem's objective (None: it misses the target, the
/// deadline or the budget). Window objectives read the recorded samples at the window.
pub fn simulated_objective(goal: Goal, limits: &Limits, r: &SimResult, p: &Plant) -> Option<f64> {
    let target_ok = r.end_reason.completed()
        && match p.direction {
            Direction::Charge => matches!(r.end_reason.name(), "full_charge"),
            Direction::Discharge => matches!(r.end_reason.name(), "discharged"),
        };
    let lock = r.lockup_time_s?;
    if let Some(d) = limits.lockup_deadline_s {
        if lock > d + 1e-9 {
            return None;
        }
    }
    if let Some(b) = limits.clutch_energy_budget_j {
        if r.slip_loss_j > b * (1.0 + 1e-9) {
            return None;
        }
    }
    match goal {
        Goal::MinTime => target_ok.then_some(r.end_time_s),
        Goal::MinDissipation => target_ok.then_some(r.slip_loss_j),
        Goal::MaxRecovery { window_s } => Some(interp(&r.samples, window_s, |s| {
            0.5 * p.j_f * s.w_f_rad_s * s.w_f_rad_s
        })),
        Goal::MaxBoost { window_s } => Some(interp(&r.samples, window_s, |s| s.speed_kmh)),
    }
}

/// The combinations a problem asks for, with CLI overrides.
pub fn combinations(
    problem: &Problem,
    cft: Option<Choice>,
    gear: Option<Choice>,
) -> Vec<(usize, usize)> {
    let f = &problem.file;
    let n_cft = f.params.cft_ratios.len();
    let n_gear = f.params.gear_ratios.len();
    let cfts: Vec<usize> = match cft.unwrap_or(f.choices.cft) {
        Choice::All(_) => (0..n_cft).collect(),
        Choice::One(j) => vec![j],
    };
    let gears: Vec<usize> = match (f.scenario.direction, gear.unwrap_or(f.choices.gear)) {
        (Direction::Charge, Choice::All(_)) => vec![f.scenario.gear],
        (_, Choice::All(_)) => (1..=n_gear).collect(),
        (_, Choice::One(g)) => vec![g],
    };
    gears
        .iter()
        .flat_map(|&g| cfts.iter().map(move |&j| (j, g)))
        .collect()
}

/// Resolves the "baseline" deadline and budget (MODEL.md §7) from a run of the baseline
/// controller on the same combination.
pub fn resolve_baseline_limits(problem: &Problem, limits: &Limits, baseline: &SimResult) -> Limits {
    let mut limits = *limits;
    let bl = &problem.file.constraints;
    if matches!(bl.lockup_deadline_s, Some(Limit::Baseline(_))) {
        limits.lockup_deadline_s = baseline.lockup_time_s;
    }
    if matches!(bl.clutch_energy_budget_j, Some(Limit::Baseline(_))) {
        limits.clutch_energy_budget_j = Some(baseline.slip_loss_j);
    }
    limits
}

/// Solves one combination.
fn solve_one(
    problem: &Problem,
    cft: usize,
    gear: usize,
    goal: Goal,
    limits_in: &Limits,
    mesh: Mesh,
) -> Result<Combination, KersError> {
    let t_start = Instant::now();
    let plant = problem.plant(Some(cft), Some(gear))?;
    let setup = problem.sim_setup(plant.clone());
    let horizon = setup.horizon_s;
    let opts = problem.sim_options(Some(horizon / 4000.0));
    let num = |e: crate::sim::integrator::IntegrationError| KersError::Numerical(e.to_string());
    let baseline = simulate(&setup, &problem.controller, &opts).map_err(num)?;
    let entry = state_at_trigger(&setup, &opts).map_err(num)?;
    let limits = resolve_baseline_limits(problem, limits_in, &baseline);
    let base_obj = simulated_objective(goal, &limits, &baseline, &plant);
    let mut comb = Combination {
        cft_index: cft,
        tau_k: plant.tau_k,
        gear,
        status: "infeasible",
        reason: None,
        objective: None,
        phase_durations_s: [0.0, 0.0],
        lockup_time_s: 0.0,
        clutch_loss_j: 0.0,
        flywheel_energy_j: 0.0,
        iterations: 0,
        constraint_violation: 0.0,
        stationarity: 0.0,
        baseline_objective: base_obj,
        profile: Vec::new(),
        timing: SqpTiming::default(),
        solve_time_s: 0.0,
        baseline: Some(baseline.clone()),
    };
    let (phase, w_w0, w_f0) = match entry.phase {
        Some(ph) => (ph, entry.w_w, entry.w_f),
        None => {
            comb.reason = Some(
                "the KERS cannot engage: the plate speeds lie on the wrong side at the trigger"
                    .into(),
            );
            return Ok(comb);
        }
    };
    // A priori kinematic infeasibility of the target (tau_kin saturates first).
    if let Some(wt) = limits.target_w_f {
        match plant.direction {
            Direction::Charge => {
                // w_w only falls during a charge, so tau_kin >= tau_min needs
                // w_f <= w_w(0) / (tau_f tau_k tau_min).
                let wf_reach = w_w0 / (plant.tau_f * plant.tau_k * plant.tau_min);
                if wf_reach < wt {
                    comb.reason = Some(format!(
                        "terminal flywheel speed unreachable: tau_kin hits tau_min = {} before w_f reaches {:.0} rpm \
                         (at most {:.0} rpm with this ratio from {:.1} km/h)",
                        plant.tau_min,
                        rad_s_to_rpm(wt),
                        rad_s_to_rpm(wf_reach),
                        m_s_to_kmh(w_w0 * plant.wheel_radius)
                    ));
                    comb.solve_time_s = t_start.elapsed().as_secs_f64();
                    return Ok(comb);
                }
            }
            Direction::Discharge => {
                if w_f0 <= wt {
                    comb.reason = Some("the flywheel starts below the discharge target".into());
                    return Ok(comb);
                }
            }
        }
    }
    let tr = Transcription::new(
        plant.clone(),
        goal,
        limits,
        mesh,
        [w_w0, w_f0],
        w_w0.max(1.0),
    );
    debug_assert_eq!(tr.layout.has_slip, phase == Phase::Slip);
    let guess_run = match (goal, limits.lockup_deadline_s) {
        (Goal::MinDissipation, Some(d)) => delayed_clamp_run(&setup, &opts, d).unwrap_or(baseline),
        _ => baseline,
    };
    let z0 = initial_guess(&tr, &guess_run, horizon, goal);
    let settings = SqpSettings {
        max_iterations: problem.file.solver.max_iterations,
        tol_stationarity: problem.file.solver.tol,
        active_set_prediction: problem.file.solver.active_set_prediction,
        ..SqpSettings::default()
    };
    let ts = Instant::now();
    let res = sqp::solve(&tr, &z0, &settings, &mut ());
    comb.solve_time_s = ts.elapsed().as_secs_f64();
    fill(&mut comb, &tr, &res, goal);
    if let (SqpStatus::Infeasible(why), Some(b)) = (&res.status, comb.baseline_objective) {
        // A feasible simulation exists, so "infeasible" would be a false claim: the SQP
        // stalled at a point of local infeasibility.
        comb.status = status_name(&SqpStatus::NumericalError(String::new()));
        comb.reason = Some(format!(
            "not converged: {why}; but the baseline {} is feasible here ({b:.6})",
            problem.controller
        ));
    }
    Ok(comb)
}

/// Bisection steps on the clamp time of [`delayed_clamp_run`] (resolves the deadline to
/// 2^-40 of itself).
const CLAMP_BISECTIONS: usize = 40;

/// The structure of a least-dissipation engagement with a deadline: no force while the
/// brakes (charge) or the engine (discharge) close the slip for free, then F_N,max
/// (through the actuator) timed to lock up just inside the deadline. A simulation of it
/// is a much better start for the SQP than the baseline controller, which clamps early.
/// None when even clamping at once misses the deadline or the run misses the target.
pub fn delayed_clamp_run(setup: &SimSetup, opts: &SimOptions, deadline: f64) -> Option<SimResult> {
    let f_max = setup.plant.f_max;
    // One set-up and one profile, moved by each bisection step.
    let mut s = setup.clone();
    s.breakpoints = vec![0.0];
    let mut c = Controller::Profile(ForceProfile {
        times: vec![0.0, 0.0, 0.0, setup.horizon_s],
        forces: vec![0.0, 0.0, f_max, f_max],
    });
    let mut run = |ts: f64| {
        s.breakpoints[0] = ts;
        if let Controller::Profile(p) = &mut c {
            p.times[1] = ts;
            p.times[2] = ts;
            p.times[3] = setup.horizon_s.max(ts);
        }
        simulate(&s, &c, opts).ok()
    };
    let target = deadline * (1.0 - 1e-3);
    let lock = |r: &SimResult| r.lockup_time_s.unwrap_or(f64::INFINITY);
    let first = run(0.0)?;
    if lock(&first) > target {
        return None;
    }
    let (mut lo, mut hi) = (0.0, target);
    for _ in 0..CLAMP_BISECTIONS {
        let mid = 0.5 * (lo + hi);
        match run(mid) {
            Some(r) if lock(&r) <= target => lo = mid,
            _ => hi = mid,
        }
    }
    let r = run(lo)?;
    r.end_reason.completed().then_some(r)
}

/// Initial guess from the baseline simulation: states, F_N and T_kw at the mesh nodes.
pub fn initial_guess(tr: &Transcription, r: &SimResult, horizon: f64, goal: Goal) -> Vec<f64> {
    let l = tr.layout;
    let mut z = vec![0.0; l.n];
    let s = &r.samples;
    let mut t1 = if l.has_slip {
        r.lockup_time_s.unwrap_or(horizon)
    } else {
        0.0
    };
    let mut t2 = if r.end_reason.completed() {
        (r.end_time_s - t1).max(0.05)
    } else {
        (horizon - t1).max(0.5)
    };
    if let Goal::MaxRecovery { window_s } | Goal::MaxBoost { window_s } = goal {
        if t1 >= window_s {
            t1 = 0.5 * window_s;
        }
        t2 = window_s - t1;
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
    tr.scale(&z)
}

fn fill(comb: &mut Combination, tr: &Transcription, res: &SqpResult, goal: Goal) {
    let l = tr.layout;
    let z = tr.unscale(&res.z);
    let p = &tr.plant;
    comb.status = status_name(&res.status);
    comb.reason = match &res.status {
        SqpStatus::Infeasible(why) => Some(why.clone()),
        SqpStatus::NumericalError(why) => Some(why.clone()),
        SqpStatus::MaxIterations => Some(format!(
            "not converged in {} SQP iterations (violation {:.1e}, stationarity {:.1e})",
            res.iterations, res.constraint_violation, res.stationarity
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
    comb.phase_durations_s = [t1, t2];
    comb.lockup_time_s = t1;
    comb.clutch_loss_j = q;
    comb.flywheel_energy_j = 0.5 * p.j_f * wf_end * wf_end;
    comb.iterations = res.iterations;
    comb.constraint_violation = res.constraint_violation;
    comb.stationarity = res.stationarity;
    comb.timing = res.timing;
    if res.status == SqpStatus::Solved {
        comb.objective = Some(objective_of(goal, t1, t2, q, ww_end, wf_end, p));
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
            0.0,
            u,
            z[l.x2(i, 0)],
            z[l.x2(i, 1)],
            q,
        ));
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
    s.rate_limit = None;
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

/// The goal and limits of a problem (before "baseline" limits are resolved).
pub fn goal_and_limits(problem: &Problem) -> Result<(Goal, Limits), InputError> {
    let f = &problem.file;
    let obj = f.objective.ok_or_else(|| {
        InputError::new(
            "objective",
            "null",
            "this problem has no objective: use min-time, min-dissipation, max-recovery or max-boost \
             (or one of the built-in min-time-charge, ...)",
        )
    })?;
    let wf_max = f.params.flywheel_max_rpm * crate::units::RAD_S_PER_RPM;
    let frac = f
        .target_flywheel_fraction
        .unwrap_or(match f.scenario.direction {
            Direction::Charge => 1.0,
            Direction::Discharge => f.params.discharge_end_fraction,
        });
    let window = f.window_s.unwrap_or(0.0);
    let goal = match obj {
        Objective::MinTime => Goal::MinTime,
        Objective::MinDissipation => Goal::MinDissipation,
        Objective::MaxRecovery => Goal::MaxRecovery { window_s: window },
        Objective::MaxBoost => Goal::MaxBoost { window_s: window },
    };
    let c = &f.constraints;
    let value = |l: Option<Limit>| match l {
        Some(Limit::Value(v)) => Some(v),
        _ => None,
    };
    let limits = Limits {
        rate_limit: c.rate_limit,
        clutch_energy_budget_j: value(c.clutch_energy_budget_j),
        lockup_deadline_s: value(c.lockup_deadline_s),
        smooth_lockup_force_n: c.smooth_lockup_force_n,
        power_cap_w: c.power_cap_w,
        target_w_f: matches!(goal, Goal::MinTime | Goal::MinDissipation).then_some(frac * wf_max),
    };
    Ok((goal, limits))
}

/// Solves every combination (in parallel) and ranks them.
pub fn solve_problem(
    problem: &Problem,
    cft: Option<Choice>,
    gear: Option<Choice>,
) -> Result<Solution, KersError> {
    let t0 = Instant::now();
    let (goal, limits) = goal_and_limits(problem)?;
    let m = &problem.file.mesh;
    let mesh = Mesh {
        slip_intervals: m.slip_intervals,
        locked_intervals: m.locked_intervals,
        substeps: m.substeps,
    };
    let combos = combinations(problem, cft, gear);
    let mut results: Vec<Combination> = combos
        .par_iter()
        .map(|&(j, g)| solve_one(problem, j, g, goal, &limits, mesh))
        .collect::<Result<_, _>>()?;
    // Rank: solved first by objective, then the rest in index order (stable).
    let min = goal.objective().minimises();
    let key = |c: &Combination| match c.objective {
        Some(v) if c.status == "solved" => {
            if min {
                v
            } else {
                -v
            }
        }
        _ => f64::INFINITY,
    };
    results.sort_by(|a, b| {
        key(a)
            .total_cmp(&key(b))
            .then(a.gear.cmp(&b.gear))
            .then(a.cft_index.cmp(&b.cft_index))
    });
    let best = results.first().map(|c| Best {
        cft_index: c.cft_index,
        tau_k: c.tau_k,
        gear: c.gear,
        objective: c.objective,
        status: c.status,
    });
    let f = &problem.file;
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
    let c = &f.constraints;
    Ok(Solution {
        problem: f.name.clone(),
        objective_name: goal.objective().name(),
        objective_unit: goal.objective().unit(),
        sense: sense_name(min),
        baseline_controller: problem.controller.to_string(),
        imposed: ImposedLimits {
            rate_limit_n_per_s: c.rate_limit,
            clutch_energy_budget_j: limits.clutch_energy_budget_j,
            lockup_deadline_s: limits.lockup_deadline_s,
            smooth_lockup_force_n: c.smooth_lockup_force_n,
            power_cap_w: c.power_cap_w,
            target_flywheel_rpm: limits.target_w_f.map(rad_s_to_rpm),
            window_s: f.window_s,
        },
        mesh: [mesh.slip_intervals, mesh.locked_intervals, mesh.substeps],
        best,
        combinations: results,
        timing,
    })
}
