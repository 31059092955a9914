//! Physical bounds of one (ratio, gear) combination, computed by the simulator, that
//! explain an impossible request in the user's terms (docs/model.md §5, §7): the fastest
//! possible lock-up, the highest reachable flywheel speed, the least slip loss of a
//! lock-up, the least power cap that still reaches the target.
//!
//! The fastest engagement is F_N,max as early as the rate limit allows (the slip rate is
//! ds/dt = a - b F_N with b > 0 independent of F_N, so more force never locks later),
//! then the full locked torque within the clutch capacity and the power cap. The least
//! slip loss is the structure of the min-dissipation optimum: no force while the brakes
//! (or the engine) close the slip for free, then F_N,max; of the clamp times that still
//! lock up by the deadline and reach the target, the one that loses least (the latest
//! where the free run closes the slip, an early one where it opens it).

use crate::model::plant::{Direction, Plant};
use crate::problem::constraints::{quantity, ConstraintSet, SIM_TOLERANCE};
use crate::sim::controller::{Controller, ForceProfile};
use crate::sim::integrator::IntegrationError;
use crate::sim::simulate::{simulate, EndReason, SimOptions, SimResult, SimSetup};
use crate::units::rad_s_to_rpm;

/// Steps of a search on a clamp time or a power cap at most (bisection: 2^-40 of the
/// bracket).
const BISECTIONS: usize = 40;

/// Length of the runs behind the bounds, s: every built-in event ends well within it.
const BOUND_HORIZON_S: f64 = 60.0;

/// A request is called impossible a priori only when it misses a bound by more than this
/// share: the bounds come from simulated strategies, the optimum from a mesh.
const MARGIN: f64 = 0.02;

/// The fastest engagement: F_N,max through the actuator from the trigger, then the full
/// locked torque (capped by the plant).
pub fn fastest_run(setup: &SimSetup, opts: &SimOptions) -> Result<SimResult, IntegrationError> {
    simulate(setup, &Controller::Constant(setup.plant.f_max), opts)
}

/// A run of "no force until `t_clamp`, then F_N,max" (through the actuator).
fn clamp_run(setup: &SimSetup, opts: &SimOptions, t_clamp: f64) -> Option<SimResult> {
    let f_max = setup.plant.f_max;
    let mut s = setup.clone();
    s.breakpoints = vec![t_clamp];
    let end = setup.horizon_s.max(t_clamp);
    let c = Controller::Profile(ForceProfile {
        times: vec![0.0, t_clamp, t_clamp, end],
        forces: vec![0.0, 0.0, f_max, f_max],
    });
    simulate(&s, &c, opts).ok()
}

/// Clamp times probed over the feasible range before the golden-section search.
const LOSS_GRID: usize = 16;

/// Golden-section steps on the clamp time (0.618^30, about 5e-7 of two grid cells).
const GOLDEN_STEPS: usize = 30;

/// How close to its aim the latest clamp's lock-up comes, s: far below a mesh interval
/// (the least-loss run starts the SQP and bounds a budget to 2 %).
const CLAMP_TOL_S: f64 = 1e-7;

/// Where a grid's best clamp lies at an end of the range, the probe that shows the loss
/// rising away from it sits this share of a grid cell inside.
const INSIDE: f64 = 1e-3;

/// The tightest relative tolerance of the integrator for the searches' probes: they
/// compare losses and lock-up times far apart from their errors, and run DP5 steps about
/// 2.5 times fewer than 1e-10 takes (the chosen run is simulated at the problem's own).
const PROBE_RTOL: f64 = 1e-8;

/// The lock-up deadline a least-loss run must meet, as a share of the deadline: the
/// mesh's lock-up node then lies inside it.
const DEADLINE_SHARE: f64 = 1.0 - 1e-3;

/// A false-position step beyond the secant's root by this share of it, so that a
/// bracket forms where the lock-up grows more slowly than the clamp time.
const OVERSHOOT: f64 = 1.05;

/// The searches' probe options: no recording (the dense output is read for samples
/// and does not change the steps), and an rtol no tighter than [`PROBE_RTOL`].
fn probe_options(opts: &SimOptions) -> SimOptions {
    SimOptions {
        record_dt: None,
        rtol: opts.rtol.max(PROBE_RTOL),
        ..*opts
    }
}

/// The least-loss engagement: of the runs "no force until t_c, then F_N,max" that still
/// lock up by `deadline` (when given) and still reach the target (when `needs_target`),
/// the one with the least slip loss. Where the brakes or the engine close the slip, that
/// is the latest clamp; where they open it (the car slowing in a low gear of a
/// discharge), an early one: the loss is searched over the clamp times, not assumed to
/// fall with them. None when even clamping at once misses the constraints.
pub fn least_loss_run(
    setup: &SimSetup,
    opts: &SimOptions,
    deadline: Option<f64>,
    needs_target: bool,
) -> Option<SimResult> {
    let aim = deadline.map_or(setup.horizon_s, |d| d * DEADLINE_SHARE);
    let locks = |r: &SimResult| match (deadline, r.lockup_time_s) {
        (Some(_), Some(t)) => t <= aim,
        (Some(_), None) => false,
        (None, l) => l.is_some(),
    };
    let ok = |r: &SimResult| locks(r) && (!needs_target || r.extremes.target_time_s.is_some());
    let probe = probe_options(opts);
    let first = clamp_run(setup, &probe, 0.0)?;
    if !ok(&first) {
        return None;
    }
    let hi0 = deadline.unwrap_or(setup.horizon_s).min(setup.horizon_s);
    let lo = latest_clamp(setup, &probe, (&first, hi0), aim, ok);
    // An earlier clamp locks up earlier and leaves longer to reach the target, so every
    // clamp up to the latest meets the constraints: the loss probes run only until the
    // deadline (the loss is all taken by the lock-up), and the chosen run is checked.
    let mut until_lock = setup.clone();
    until_lock.horizon_s = hi0;
    let loss = |t: f64| {
        clamp_run(&until_lock, &probe, t)
            .filter(|r| locks(r))
            .map_or(f64::INFINITY, |r| r.slip_loss_j)
    };
    let best = least_loss_clamp(lo, loss);
    checked_clamp_run(setup, opts, &[best, lo], ok)
}

/// The first of the clamp times `ts`, each also a little earlier, then the clamp at
/// once, whose run at the problem's own tolerance is `ok`: the probes' looser tolerance
/// can leave the latest clamp a rounding error past its aim.
fn checked_clamp_run(
    setup: &SimSetup,
    opts: &SimOptions,
    ts: &[f64],
    ok: impl Fn(&SimResult) -> bool,
) -> Option<SimResult> {
    ts.iter()
        .flat_map(|&t| [t, t - 100.0 * CLAMP_TOL_S])
        .chain([0.0])
        .filter(|&t| t >= 0.0)
        .find_map(|t| clamp_run(setup, opts, t).filter(|r| ok(r)))
}

/// The latest clamp time in [0, `hi`] whose run is `ok`, where the clamp at 0 gave the
/// `ok` run `first` and a run is `ok` where it locks up by `aim` (and meets whatever
/// else `ok` asks): 0 when no later clamp is.
///
/// The lock-up time grows smoothly with the clamp time, so the search steps on
/// g = lock-up - aim: by false position between the ends of a bracket (Illinois), by
/// the secant through the last two `ok` runs (a little beyond its root, so that a
/// bracket forms) before there is one, the first step by a slope of one; a step past
/// the bracket probes just inside its end. It bisects where a step would fall behind
/// lo, where a run that does not lock up has been probed and no secant is known yet, and
/// from the first run whose `ok` disagrees with the sign of g. It ends once the latest `ok` clamp locks up within
/// [`CLAMP_TOL_S`] of the aim, or the bracket is that narrow.
fn latest_clamp(
    setup: &SimSetup,
    probe: &SimOptions,
    (first, hi): (&SimResult, f64),
    aim: f64,
    ok: impl Fn(&SimResult) -> bool,
) -> f64 {
    let gap = |r: &SimResult| r.lockup_time_s.map(|t| t - aim);
    let Some(g0) = gap(first) else {
        return 0.0;
    };
    search_latest(hi, g0, |t| {
        let run = clamp_run(setup, probe, t);
        (run.as_ref().is_some_and(&ok), run.as_ref().and_then(gap))
    })
    .0
}

/// [`latest_clamp`]'s search in [0, `hi`] from g(0) = `g0` < 0 on `probe` (is the run
/// at t `ok`, and its g where it locked up): the latest `ok` clamp time and the probes
/// it took.
fn search_latest(hi: f64, g0: f64, probe: impl Fn(f64) -> (bool, Option<f64>)) -> (f64, usize) {
    let mut b = Bracket::new(hi, g0);
    let mut probes = 0;
    while probes < BISECTIONS && -b.g_lo > CLAMP_TOL_S && b.hi - b.lo > CLAMP_TOL_S {
        let t = b.next();
        let (good, g) = probe(t);
        b.update(t, good, g);
        probes += 1;
    }
    (b.lo, probes)
}

/// [`latest_clamp`]'s state: the bracket [lo, hi] (lo `ok`, hi not), g at its ends
/// (`g_hi` where hi's run locked up), the false-position weights and the step's rule.
struct Bracket {
    lo: f64,
    hi: f64,
    g_lo: f64,
    g_hi: Option<f64>,
    /// The last `ok` run before lo, for the secant before a bracket forms.
    prev_ok: Option<(f64, f64)>,
    /// The false-position weights of the ends (halved when the other end moves twice).
    w_lo: f64,
    w_hi: f64,
    last_moved_lo: Option<bool>,
    /// hi has been probed and its run did not lock up.
    hi_unlocked: bool,
    /// The runs so far agree with the sign of g.
    secant: bool,
}

impl Bracket {
    fn new(hi: f64, g0: f64) -> Bracket {
        Bracket {
            lo: 0.0,
            hi,
            g_lo: g0,
            g_hi: None,
            prev_ok: None,
            w_lo: g0,
            w_hi: 0.0,
            last_moved_lo: None,
            hi_unlocked: false,
            secant: true,
        }
    }

    /// The next clamp time to probe, strictly inside the bracket.
    fn next(&self) -> f64 {
        let width = self.hi - self.lo;
        let guess = match (self.secant, self.g_hi, self.prev_ok) {
            (false, _, _) => None,
            (true, Some(_), _) => Some(self.lo + width * self.w_lo / (self.w_lo - self.w_hi)),
            (true, None, Some((t, g))) if self.g_lo > g => {
                // Past the root while lo moves, short of it once hi has: lo then
                // closes in where the runs beyond the aim do not lock up.
                let share = match self.last_moved_lo {
                    Some(false) => 2.0 - OVERSHOOT,
                    _ => OVERSHOOT,
                };
                let slope = (self.g_lo - g) / (self.lo - t);
                Some(self.lo - share * self.g_lo / slope)
            }
            (true, None, _) if self.hi_unlocked => None,
            (true, None, _) => Some(self.lo - self.g_lo),
        };
        // A step past hi probes just below it (the bracket may be all `ok`).
        let ahead = |t: &f64| t.is_finite() && *t > self.lo;
        let t = guess.filter(ahead).unwrap_or(0.5 * (self.lo + self.hi));
        t.clamp(self.lo + 0.01 * width, self.hi - 0.01 * width)
    }

    /// The run at `t` was `good` (`ok`), with g = `g` where it locked up.
    fn update(&mut self, t: f64, good: bool, g: Option<f64>) {
        self.secant &= match (good, g) {
            (true, Some(g)) => g <= 0.0,
            (false, Some(g)) => g > 0.0,
            (_, None) => !good,
        };
        if good {
            self.prev_ok = Some((self.lo, self.g_lo));
            let g = g.unwrap_or(0.0);
            (self.lo, self.g_lo, self.w_lo) = (t, g, g);
            if self.last_moved_lo == Some(true) {
                self.w_hi *= 0.5;
            }
        } else {
            (self.hi, self.g_hi, self.hi_unlocked) = (t, g, g.is_none());
            self.w_hi = g.unwrap_or(0.0);
            if self.last_moved_lo == Some(false) {
                self.w_lo *= 0.5;
            }
        }
        self.last_moved_lo = Some(good);
    }
}

/// The latest engagement: no force, then F_N,max at the latest clamp that still locks up
/// by the end of the run (a window objective's run ends at its window). None when even
/// clamping at once does not lock up within it.
pub fn latest_lockup_run(setup: &SimSetup, opts: &SimOptions) -> Option<SimResult> {
    let probe = probe_options(opts);
    let locks = |r: &SimResult| r.lockup_time_s.is_some();
    let first = clamp_run(setup, &probe, 0.0).filter(|r| locks(r))?;
    let t = latest_clamp(
        setup,
        &probe,
        (&first, setup.horizon_s),
        setup.horizon_s,
        locks,
    );
    checked_clamp_run(setup, opts, &[t], locks)
}

/// The clamp time in [0, `latest`] of the least `loss`: the best of a grid, refined by
/// golden sections between its neighbours (the loss follows the slip at the clamp,
/// which the free run changes smoothly). A best at an end of the range, where the loss
/// rises away from it, is taken as it is.
fn least_loss_clamp(latest: f64, loss: impl Fn(f64) -> f64) -> f64 {
    let at = |k: usize| latest * k as f64 / LOSS_GRID as f64;
    let grid: Vec<f64> = (0..=LOSS_GRID).map(|k| loss(at(k))).collect();
    let best = (0..=LOSS_GRID)
        .min_by(|&a, &b| grid[a].total_cmp(&grid[b]).then(b.cmp(&a)))
        .unwrap_or(LOSS_GRID);
    let cell = latest / LOSS_GRID as f64;
    let inside = match best {
        0 => Some(INSIDE * cell),
        LOSS_GRID => Some(latest - INSIDE * cell),
        _ => None,
    };
    if inside.is_some_and(|t| loss(t) >= grid[best]) {
        return at(best);
    }
    let (mut a, mut b) = (at(best.saturating_sub(1)), at((best + 1).min(LOSS_GRID)));
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
    let (mut lc, mut ld) = (loss(c), loss(d));
    for _ in 0..GOLDEN_STEPS {
        if lc <= ld {
            (b, d, ld) = (d, c, lc);
            c = b - r * (b - a);
            lc = loss(c);
        } else {
            (a, c, lc) = (c, d, ld);
            d = a + r * (b - a);
            ld = loss(d);
        }
    }
    let (t, l) = if lc <= ld { (c, lc) } else { (d, ld) };
    if l < grid[best] {
        t
    } else {
        at(best)
    }
}

/// The least power cap with which the fastest engagement still reaches the target, W;
/// None when it does not reach it even without a cap.
pub fn least_power_cap(setup: &SimSetup, opts: &SimOptions) -> Option<f64> {
    let mut s = setup.clone();
    s.power_cap_w = None;
    let opts = &SimOptions {
        record_dt: None,
        ..*opts
    };
    let free = fastest_run(&s, opts).ok()?;
    free.extremes.target_time_s?;
    let (mut lo, mut hi) = (0.0, free.extremes.peak_kers_power_demand_w.max(1.0));
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (lo + hi);
        s.power_cap_w = Some(mid);
        match fastest_run(&s, opts) {
            Ok(r) if r.extremes.target_time_s.is_some() => hi = mid,
            _ => lo = mid,
        }
    }
    Some(hi)
}

/// Caps tried for a gentle discharge, geometric from the uncapped run's peak demand
/// down to a hundredth of it.
const GENTLE_CAPS: usize = 24;

/// A power cap under which the fastest engagement reaches a discharge target within the
/// horizon that the uncapped one misses: a gentler discharge reaches the end of the CVT
/// range later, at a lower flywheel speed, but too gentle a one runs out of horizon. The
/// caps that reach it can be a narrow band (on min-time-discharge j = 3, gear 7, about
/// 19.5 to 20.5 kW of 66 kW), so a grid finds where the run stops ending at the CVT
/// range and a bisection searches that step. None when no cap does, or when the event
/// is a charge, has no target, or the uncapped run reaches it.
pub fn gentle_discharge_cap(setup: &SimSetup, opts: &SimOptions) -> Option<f64> {
    if setup.plant.direction != Direction::Discharge || setup.target_w_f.is_none() {
        return None;
    }
    let free = fastest_run(setup, opts).ok()?;
    if reaches_in_time(setup, &free) || free.end_reason != EndReason::CvtRatioLimit {
        return None;
    }
    let peak = free.extremes.peak_kers_power_demand_w.max(1.0);
    let mut s = setup.clone();
    let mut run = |cap: f64| {
        s.power_cap_w = Some(cap);
        fastest_run(&s, opts).ok()
    };
    // (cap, the run ends at the CVT range: the cap is still too strong)
    let mut strong = peak;
    for i in 1..=GENTLE_CAPS {
        let cap = peak * 0.01f64.powf(i as f64 / GENTLE_CAPS as f64);
        let r = run(cap)?;
        if reaches_in_time(setup, &r) {
            return Some(cap);
        }
        if r.end_reason != EndReason::CvtRatioLimit {
            return bisect_gentle(strong, cap, &mut run, setup);
        }
        strong = cap;
    }
    None
}

/// Between a cap whose run ends at the CVT range (`strong`) and one whose run runs out
/// of horizon (`weak`), a cap whose run reaches the target, if the bisection meets one.
fn bisect_gentle(
    mut strong: f64,
    mut weak: f64,
    mut run: impl FnMut(f64) -> Option<SimResult>,
    setup: &SimSetup,
) -> Option<f64> {
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (strong + weak);
        let r = run(mid)?;
        if reaches_in_time(setup, &r) {
            return Some(mid);
        }
        if r.end_reason == EndReason::CvtRatioLimit {
            strong = mid;
        } else {
            weak = mid;
        }
    }
    None
}

fn reaches_in_time(setup: &SimSetup, r: &SimResult) -> bool {
    r.extremes
        .target_time_s
        .is_some_and(|t| t <= setup.horizon_s)
}

/// How a run's KERS event ended, in words.
pub fn why_it_ended(plant: &Plant, r: &SimResult) -> String {
    match r.end_reason {
        EndReason::CvtRatioLimit => {
            let (name, v) = match plant.direction {
                Direction::Charge => ("tau_min", plant.tau_min),
                Direction::Discharge => ("tau_max", plant.tau_max),
            };
            format!("the event ends when tau_kin reaches the end of the CVT range, {name} = {v},")
        }
        EndReason::HorizonWhileLocked | EndReason::HorizonWhileSlipping => {
            "the horizon (scenario.horizon_s) ends the run".into()
        }
        EndReason::VehicleStopped => "the car stops".into(),
        e => format!("the event ends by {}", e.name().replace('_', " ")),
    }
}

/// What the fastest engagement of a combination shows: the bounds a diagnosis quotes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Facts {
    /// Fastest possible lock-up, s after the trigger (None: no lock-up even at F_N,max).
    pub fastest_lockup_s: Option<f64>,
    /// When the fastest engagement reaches the target (None: never).
    pub fastest_target_s: Option<f64>,
    /// Flywheel speed the fastest engagement ends at, rpm.
    pub reachable_rpm: f64,
    /// The fastest engagement meets every constraint (a feasible point exists, so no
    /// "infeasible" may stand).
    pub fastest_feasible: bool,
    /// The least slip loss of a lock-up, when a budget is stated, J.
    pub least_loss_j: Option<f64>,
    /// The least power cap that still reaches the target, when a cap is stated, W:
    /// within the horizon where any cap can, else with the event left to end by itself.
    pub least_cap_w: Option<f64>,
    /// `least_cap_w` reaches the target within the horizon.
    pub least_cap_within_horizon: bool,
    /// A cap under which the fastest engagement reaches a discharge target the uncapped
    /// one misses ([`gentle_discharge_cap`]), W; then the target is not out of reach.
    pub gentle_cap_w: Option<f64>,
}

/// How far the flywheel gets, in the event's direction: up to at most (charge), down
/// to at the lowest (discharge).
fn reach(plant: &Plant, rpm: f64) -> String {
    match plant.direction {
        Direction::Charge => format!("reaches at most {rpm:.0} rpm"),
        Direction::Discharge => format!("comes down to {rpm:.0} rpm at the lowest"),
    }
}

impl Facts {
    /// The bounds in one clause, to put after a failed optimisation's reason.
    pub fn context(&self, plant: &Plant) -> String {
        let mut v = vec![match self.fastest_lockup_s {
            Some(t) => format!("fastest lock-up {}", quantity(t, "s")),
            None => "no lock-up even at F_N,max".into(),
        }];
        match self.fastest_target_s {
            Some(t) => v.push(format!("fastest event to the target {}", quantity(t, "s"))),
            None => v.push(format!("flywheel {}", reach(plant, self.reachable_rpm))),
        }
        if let Some(q) = self.least_loss_j {
            v.push(format!("least slip loss of a lock-up {}", quantity(q, "J")));
        }
        if let Some(c) = self.least_cap_w {
            v.push(format!(
                "least power cap that reaches the target {}",
                quantity(c, "W")
            ));
        }
        format!(
            "physical bounds on j = {} (F_N,max as early as the actuator allows): {}",
            plant.cft_index,
            v.join(", ")
        )
    }
}

/// Why a combination cannot meet its constraints, in the user's terms, when a physical
/// bound shows it before any optimisation (None when no bound rules it out), and the
/// bounds themselves.
pub fn explain(
    plant: &Plant,
    setup: &SimSetup,
    opts: &SimOptions,
    set: &ConstraintSet,
) -> Result<(Option<String>, Facts), IntegrationError> {
    // The bounds are properties of the car, not of the horizon: run them long enough
    // that the event ends by itself, and hold the horizon against them apart.
    let opts = &SimOptions {
        record_dt: None,
        ..*opts
    };
    let mut long = setup.clone();
    long.horizon_s = setup.horizon_s.max(BOUND_HORIZON_S);
    let fast = fastest_run(&long, opts)?;
    let least = set
        .clutch_energy_budget_j
        .and_then(|_| least_loss_run(setup, opts, set.lockup_deadline_s, set.target_w_f.is_some()));
    let cap_in = set.power_cap_w.and_then(|_| least_power_cap(setup, opts));
    let facts = Facts {
        fastest_lockup_s: fast.lockup_time_s,
        fastest_target_s: fast.extremes.target_time_s,
        reachable_rpm: rad_s_to_rpm((2.0 * fast.flywheel_energy_j / plant.j_f).sqrt()),
        fastest_feasible: set.judge(plant, &fast, SIM_TOLERANCE).met,
        least_loss_j: least.as_ref().map(|r| r.slip_loss_j),
        least_cap_w: cap_in.or_else(|| set.power_cap_w.and_then(|_| least_power_cap(&long, opts))),
        least_cap_within_horizon: cap_in.is_some(),
        // Only where the fastest run misses the target within the horizon: the search
        // runs up to GENTLE_CAPS + BISECTIONS simulations.
        gentle_cap_w: (set.power_cap_w.is_none() && !reaches_in_time(setup, &fast))
            .then(|| gentle_discharge_cap(setup, opts))
            .flatten(),
    };
    let why = Why {
        plant,
        set,
        fast: &fast,
        facts,
    };
    let reason = why
        .target()
        .or_else(|| why.deadline())
        .or_else(|| why.horizon());
    let reason = match reason {
        Some(r) => Some(r),
        None => why.budget(),
    };
    Ok((reason, facts))
}

/// What [`explain`] weighs: the combination, its fastest engagement, the bounds and the
/// limits.
struct Why<'a> {
    plant: &'a Plant,
    set: &'a ConstraintSet,
    fast: &'a SimResult,
    facts: Facts,
}

/// How the fastest engagement goes, for the messages.
const HOW: &str = "F_N,max as early as the actuator allows, then the full locked torque";

impl Why<'_> {
    fn on(&self) -> String {
        format!(
            "on j = {} (tau_k = {:.4})",
            self.plant.cft_index, self.plant.tau_k
        )
    }

    /// The power cap, when it keeps the target out of reach (at all, or within the
    /// horizon): the least cap with which the fastest engagement reaches it.
    fn power_cap(&self, wt: f64) -> Option<String> {
        let cap = self.set.power_cap_w?;
        let need = self.facts.least_cap_w?;
        let within = if self.facts.least_cap_within_horizon {
            format!(" within the horizon of {} s", self.set.horizon_s)
        } else {
            String::new()
        };
        (cap < need * (1.0 - MARGIN)).then(|| {
            format!(
                "the power cap {} is below the {} the locked phase needs to reach the target \
                 flywheel speed {:.0} rpm{within} {} (the least cap with which {HOW} reaches it); \
                 with the cap the flywheel {}",
                quantity(cap, "W"),
                quantity(need, "W"),
                rad_s_to_rpm(wt),
                self.on(),
                reach(self.plant, self.facts.reachable_rpm)
            )
        })
    }

    /// The target beyond what any engagement reaches.
    fn target(&self) -> Option<String> {
        let wt = self.set.target_w_f?;
        let late = self
            .fast
            .extremes
            .target_time_s
            .is_some_and(|t| t > self.set.horizon_s);
        if (self.fast.extremes.target_time_s.is_some() && !late)
            || self.facts.gentle_cap_w.is_some()
        {
            return None;
        }
        if let Some(r) = self.power_cap(wt) {
            return Some(r);
        }
        // Short of the target by more than the margin (closer, the SQP decides).
        let reach = self.facts.reachable_rpm;
        let short = match self.plant.direction {
            Direction::Charge => reach < rad_s_to_rpm(wt) * (1.0 - MARGIN),
            Direction::Discharge => reach > rad_s_to_rpm(wt) * (1.0 + MARGIN),
        };
        if late || !short {
            return None;
        }
        let (side, gentler) = match self.plant.direction {
            Direction::Charge => ("above the highest", ""),
            Direction::Discharge => (
                "below the lowest",
                "; nor does it under any power cap, which ends it at the CVT range or at \
                 the horizon first",
            ),
        };
        Some(format!(
            "the target flywheel speed {:.0} rpm is {side} flywheel speed reachable {}, \
             {:.0} rpm ({HOW}; {} at {:.3} s{gentler})",
            rad_s_to_rpm(wt),
            self.on(),
            self.facts.reachable_rpm,
            why_it_ended(self.plant, self.fast),
            self.fast.end_time_s
        ))
    }

    /// A lock-up deadline before the fastest lock-up.
    fn deadline(&self) -> Option<String> {
        let d = self.set.lockup_deadline_s?;
        match self.fast.lockup_time_s {
            Some(t) if d < t * (1.0 - MARGIN) => Some(format!(
                "the lock-up deadline {} is earlier than the fastest possible lock-up {}, {} \
                 (F_N,max as early as the actuator allows)",
                quantity(d, "s"),
                self.on(),
                quantity(t, "s")
            )),
            None => Some(format!(
                "the clutch does not lock up {} even at F_N,max, so no lock-up deadline can be met",
                self.on()
            )),
            _ => None,
        }
    }

    /// A horizon shorter than the fastest event to the target.
    fn horizon(&self) -> Option<String> {
        self.set.target_w_f?;
        let t = self.fast.extremes.target_time_s?;
        (self.set.horizon_s < t * (1.0 - MARGIN)).then(|| {
            format!(
                "the horizon scenario.horizon_s = {} s is shorter than the fastest event {}, \
                 which reaches the target after about {} ({HOW})",
                self.set.horizon_s,
                self.on(),
                quantity(t, "s")
            )
        })
    }

    /// A clutch-energy budget below the least slip loss of a lock-up.
    fn budget(&self) -> Option<String> {
        let b = self.set.clutch_energy_budget_j?;
        let least = self.facts.least_loss_j?;
        (b < least * (1.0 - MARGIN)).then(|| {
            let by = self.set.lockup_deadline_s.map_or(String::new(), |d| {
                format!(" by the deadline {}", quantity(d, "s"))
            });
            format!(
                "the clutch-energy budget {} is below the least slip loss of a lock-up{by} {}, \
                 {} (no force, then F_N,max at the clamp time that loses least)",
                quantity(b, "J"),
                self.on(),
                quantity(least, "J")
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::least_loss_clamp;

    /// A named loss over the clamp time and where its least value lies.
    type Case = (&'static str, fn(f64) -> f64, f64);

    /// The search finds the least loss wherever it lies: at the latest clamp (the free
    /// run closes the slip), at once (it opens it), or between (it closes, then opens).
    #[test]
    fn the_least_loss_clamp_is_found_at_either_end_or_between() {
        let latest = 1.7;
        let cases: [Case; 4] = [
            ("closing", |t| (2.0 - t).powi(2), 1.7),
            ("opening", |t| 100.0 + 30.0 * t, 0.0),
            ("interior", |t| 1.0 + (t - 0.5321).powi(2), 0.5321),
            ("kink", |t| 1.0 + (t - 1.234).abs(), 1.234),
        ];
        for (tag, loss, at) in cases {
            let t = least_loss_clamp(latest, loss);
            assert!((t - at).abs() < 1e-5, "{tag}: {t} against {at}");
            assert!(loss(t) <= loss(at) + 1e-6, "{tag}");
        }
    }

    /// The latest clamp is found within the tolerance in a few probes whatever the slope
    /// of lock-up time against clamp time (a charge's is below one: the brakes close
    /// the slip meanwhile; a discharge's can be above), and where late clamps do not
    /// lock up at all within the run (a horizon as the aim).
    #[test]
    fn the_latest_clamp_is_found_in_a_few_probes_at_any_slope() {
        let (aim, hi) = (4.0, 10.0);
        for slope in [0.05, 0.2, 0.6, 1.0, 1.3, 2.0, 5.0] {
            let lockup = |t: f64| 1.0 + slope * t;
            let root = (aim - 1.0) / slope;
            for horizon_cut in [false, true] {
                // With the cut, a run that would lock up after the aim never does.
                let probe = |t: f64| {
                    let l = lockup(t);
                    let g = (!horizon_cut || l <= aim).then_some(l - aim);
                    (l <= aim, g)
                };
                let (t, probes) = super::search_latest(hi, lockup(0.0) - aim, probe);
                let tag = format!("slope {slope}, cut {horizon_cut}");
                let latest = root.min(hi);
                let close = lockup(t) >= aim - 2.0 * super::CLAMP_TOL_S
                    || latest - t <= 2.0 * super::CLAMP_TOL_S;
                assert!(t <= latest && close, "{tag}: {t} against {latest}");
                assert!(probes <= 16, "{tag}: {probes} probes");
            }
        }
    }

    /// Clamp times that miss the constraints (an infinite loss) are never chosen.
    #[test]
    fn an_infeasible_clamp_is_never_chosen() {
        let t = least_loss_clamp(1.0, |t| if t > 0.3 { f64::INFINITY } else { 5.0 - t });
        assert!((t - 0.3).abs() < 1e-5 && t <= 0.3, "{t}");
    }
}
