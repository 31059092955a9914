//! Gain tuning with argmin against the simulator: Nelder–Mead in bounded-log
//! coordinates, or particle swarm on the log-gain box, optionally minimising the worst
//! case over a set of parameter scenarios.
//!
//! The cost function ([`TuneCost`]) is the problem; the argmin solver and `Executor` run
//! it; progress is reported by an argmin observer that forwards to a [`TuneObserver`],
//! so the library itself prints nothing.

use std::fmt;
use std::str::FromStr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use argmin::core::observers::{Observe, ObserverMode};
use argmin::core::{
    CostFunction, Error as ArgminError, Executor, State, TerminationReason, TerminationStatus, KV,
};
use argmin::solver::neldermead::NelderMead;
use argmin::solver::particleswarm::ParticleSwarm;
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::Serialize;

use crate::error::{InputError, KersError};
use crate::problem::Problem;
use crate::sim::controller::shown;
use crate::sim::simulate::SimSetup;
use crate::tune::cost::Evaluator;
use crate::tune::gains::{BoundedLog, ControllerKind, Gains};

/// Cost of a simulation that failed numerically: worse than any real outcome.
const FAILED_COST: f64 = 1e30;

/// The tuner's search method (`--method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Nelder–Mead in bounded-log coordinates ([`BoundedLog`]) from the start gains;
    /// stops when the simplex costs agree, or at the iteration limit.
    NelderMead,
    /// Particle swarm on the box of log-gains; runs every iteration, deterministic for
    /// its seed.
    Pso,
}

impl Method {
    /// The method's name as `--method` takes it and the JSON shows it: `nelder-mead`,
    /// `pso`.
    pub fn name(self) -> &'static str {
        match self {
            Method::NelderMead => "nelder-mead",
            Method::Pso => "pso",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = InputError;
    fn from_str(s: &str) -> Result<Self, InputError> {
        match s {
            "nelder-mead" | "nm" => Ok(Method::NelderMead),
            "pso" => Ok(Method::Pso),
            _ => Err(InputError::new("--method", s, "nelder-mead or pso")),
        }
    }
}

/// Tuner settings, valid by construction: the defaults for a method, changed only
/// through setters that check their values.
#[derive(Debug, Clone, PartialEq)]
pub struct TuneSettings {
    method: Method,
    /// Iteration limit of the argmin solver.
    max_iterations: u64,
    /// Nelder–Mead: stop when the standard deviation of the simplex costs falls below
    /// this fraction of the objective's scale.
    rel_tolerance: f64,
    /// PSO: swarm size and seed (the run is deterministic for a given seed).
    particles: usize,
    seed: u64,
    /// Start gains (None: the report's, [`ControllerKind::start`]).
    start: Option<Vec<f64>>,
    /// Search bounds (lower, upper) per gain (None: [`ControllerKind::bounds`]).
    bounds: Option<(Vec<f64>, Vec<f64>)>,
}

impl Default for TuneSettings {
    fn default() -> Self {
        TuneSettings::new(Method::NelderMead)
    }
}

impl TuneSettings {
    /// The defaults of `method`: 200 Nelder–Mead iterations, or 40 of a 20-particle
    /// swarm (seed 1).
    pub fn new(method: Method) -> Self {
        TuneSettings {
            method,
            max_iterations: match method {
                Method::NelderMead => 200,
                Method::Pso => 40,
            },
            rel_tolerance: 1e-7,
            particles: 20,
            seed: 1,
            start: None,
            bounds: None,
        }
    }

    /// The iteration limit of the argmin solver, at least 1.
    pub fn with_max_iterations(mut self, n: u64) -> Result<Self, InputError> {
        if n == 0 {
            let rule = crate::problem::choice::whole_rule(1, None);
            return Err(InputError::new("--max-iterations", "0", rule));
        }
        self.max_iterations = n;
        Ok(self)
    }

    /// The swarm's seed (the run is deterministic for a seed).
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// The swarm's size, at least 2.
    pub fn with_particles(mut self, n: usize) -> Result<Self, InputError> {
        if n < 2 {
            return Err(InputError::new("particles", n.to_string(), "at least 2"));
        }
        self.particles = n;
        Ok(self)
    }

    /// Search bounds (lower, upper) per gain: each 0 < lower < upper, finite.
    pub fn with_bounds(mut self, lo: Vec<f64>, hi: Vec<f64>) -> Result<Self, InputError> {
        let ok = lo.len() == hi.len()
            && lo
                .iter()
                .zip(&hi)
                .all(|(l, h)| l.is_finite() && h.is_finite() && *l > 0.0 && h > l);
        if !ok {
            return Err(InputError::new(
                "--bounds",
                format!("{lo:?}..{hi:?}"),
                "0 < LO < HI, finite, one pair per gain",
            ));
        }
        self.bounds = Some((lo, hi));
        Ok(self)
    }

    /// Start gains (checked against the bounds when the tuning runs).
    pub fn with_start(mut self, g: Vec<f64>) -> Result<Self, InputError> {
        if g.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(InputError::new(
                "start gains",
                format!("{g:?}"),
                "finite gains > 0",
            ));
        }
        self.start = Some(g);
        Ok(self)
    }

    /// The search method.
    pub fn method(&self) -> Method {
        self.method
    }
    /// The iteration limit of the argmin solver.
    pub fn max_iterations(&self) -> u64 {
        self.max_iterations
    }
}

/// Watches a tuning run (progress bars, logs). Called once per solver iteration.
pub trait TuneObserver: Send + Sync {
    /// Solver iteration `iteration` is done: `best_cost` is the best cost so far (in the
    /// metric's unit and sense, penalties included), `simulations` the runs so far (every
    /// robust scenario counted).
    fn iteration(&self, iteration: u64, best_cost: f64, simulations: usize);
}

/// An observer that does nothing.
pub struct Silent;
impl TuneObserver for Silent {
    fn iteration(&self, _: u64, _: f64, _: usize) {}
}

/// One parameter scenario of a robust set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustScenario {
    /// mu_d (hence k) relative to nominal.
    pub friction_factor: f64,
    /// Vehicle mass relative to nominal.
    pub mass_factor: f64,
    /// Initial speed relative to nominal.
    pub speed_factor: f64,
    /// The simulator set-up with the factors applied: the event from the scaled trigger
    /// state, the nominal horizon, the constraint set armed (not in the JSON).
    #[serde(skip)]
    pub setup: SimSetup,
}

impl RobustScenario {
    /// The scenario by its factors, e.g. "mu_d ×0.8, mass ×1.05, v0 ×1.1".
    pub fn label(&self) -> String {
        scenario_label([self.friction_factor, self.mass_factor, self.speed_factor])
    }
}

/// A robust scenario named by its (friction, mass, initial-speed) factors, e.g.
/// "mu_d ×0.8, mass ×1.05, v0 ×1.1" (the nominal one is "mu_d ×1, mass ×1, v0 ×1").
pub fn scenario_label(factors: [f64; 3]) -> String {
    let [k, m, v] = factors;
    format!("mu_d ×{k}, mass ×{m}, v0 ×{v}")
}

/// What the robust set spans, for messages.
pub const ROBUST_SET: &str = "mu_d ±20 %, mass ±5 %, v0 ±10 %";

/// The robust set: mu_d ± 20 %, mass ± 5 %, initial speed ± 10 %, every combination
/// (27 scenarios, nominal among them).
pub fn robust_scenarios(
    problem: &Problem,
    ev: &Evaluator,
) -> Result<Vec<RobustScenario>, KersError> {
    let mut out = Vec::new();
    for &fk in &[0.8, 1.0, 1.2] {
        for &fm in &[0.95, 1.0, 1.05] {
            for &fv in &[0.9, 1.0, 1.1] {
                let p = problem.edited(|f| {
                    f.params.clutch.friction_coefficient *= fk;
                    f.params.mass_kg *= fm;
                })?;
                let plant = p.plant(Some(ev.plant().cft_index), Some(ev.plant().gear))?;
                // The speed factor scales the speed at the trigger (docs/model.md §5: every run
                // starts its event from the trigger state).
                let mut at = ev.trigger;
                at.w_w *= fv;
                Problem::admissible(&plant, at.w_w).map_err(|e| {
                    InputError::new("--robust", format!("speed factor {fv}"), e.to_string())
                })?;
                let mut setup = p.event_setup(plant, &at);
                setup.horizon_s = ev.setup.horizon_s;
                ev.spec.limits.arm(&mut setup);
                out.push(RobustScenario {
                    friction_factor: fk,
                    mass_factor: fm,
                    speed_factor: fv,
                    setup,
                });
            }
        }
    }
    Ok(out)
}

/// The argmin problem: gains (in the solver's coordinates) → minimised cost, the worst
/// over the scenarios when there are several.
pub struct TuneCost<'a> {
    /// The cost and the nominal set-up.
    pub ev: &'a Evaluator,
    /// The controller family whose gains the parameter holds.
    pub kind: ControllerKind,
    /// None: the parameter is the gain vector itself (PSO on log-gains: exp applied).
    pub map: Option<BoundedLog>,
    /// The robust scenarios' set-ups (empty: the evaluator's nominal set-up alone).
    pub scenarios: &'a [SimSetup],
    /// Simulations run so far, shared with the progress observer.
    pub simulations: Arc<AtomicUsize>,
}

impl TuneCost<'_> {
    /// The gains of solver parameter `x`: through `map`, or exp of log-gains.
    pub fn gains_of(&self, x: &[f64]) -> Vec<f64> {
        match &self.map {
            Some(m) => m.to_gains(x),
            None => x.iter().map(|v| v.exp()).collect(),
        }
    }

    /// Minimised cost of a gain vector (worst case over the scenarios); a failed run
    /// costs FAILED_COST, so the optimiser steps away from it instead of stopping.
    pub fn of_gains(&self, g: &[f64]) -> f64 {
        let c = self.kind.controller(g);
        let result = if self.scenarios.is_empty() {
            self.simulations.fetch_add(1, Ordering::Relaxed);
            self.ev.evaluate(&c)
        } else {
            self.simulations
                .fetch_add(self.scenarios.len(), Ordering::Relaxed);
            self.ev.worst_on(self.scenarios, &c).map(|(_, e)| e)
        };
        match result.map(|e| self.ev.minimised(&e)) {
            Ok(v) if v.is_finite() => v,
            _ => FAILED_COST,
        }
    }
}

impl CostFunction for TuneCost<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Vec<f64>) -> Result<f64, ArgminError> {
        Ok(self.of_gains(&self.gains_of(x)))
    }
}

struct Forward {
    obs: Arc<dyn TuneObserver>,
    sims: Arc<AtomicUsize>,
    sign: f64,
}

impl<I: State<Float = f64>> Observe<I> for Forward {
    fn observe_iter(&mut self, state: &I, _kv: &KV) -> Result<(), ArgminError> {
        self.obs.iteration(
            state.get_iter(),
            self.sign * state.get_best_cost(),
            self.sims.load(Ordering::Relaxed),
        );
        Ok(())
    }
}

/// What a tuning run found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuneRun {
    /// The tuned gains (the start gains when nothing beat them).
    pub gains: Gains,
    /// The gains the search started from.
    pub start_gains: Gains,
    /// The cost in the objective's unit and sense (worst case when robust).
    pub cost: f64,
    /// The start gains' cost, in the same unit and sense.
    pub start_cost: f64,
    /// Simulations the search ran (every robust scenario counted; the flat-range probes
    /// not).
    pub simulations: usize,
    /// argmin iterations run.
    pub iterations: u64,
    /// argmin's termination status.
    pub termination: String,
    /// Nelder–Mead stopped by its own criterion, not at the iteration limit (always true
    /// for the swarm, which runs its iterations by design).
    pub converged: bool,
    /// Lower bounds of the search box.
    pub lower_bounds: Gains,
    /// Upper bounds of the search box.
    pub upper_bounds: Gains,
    /// Gains that ended on a bound of the box (widen it with `--bounds`).
    pub at_bounds: Vec<GainAtBound>,
    /// Per gain, the range with the cost within 0.1 % of the best (others held).
    pub flat_ranges: Vec<FlatRange>,
    /// The tuned gains as a vector (K_p, K_i, K_d as the family has them; not in the
    /// JSON).
    #[serde(skip)]
    pub gain_vector: Vec<f64>,
}

fn num(e: ArgminError) -> KersError {
    KersError::Numerical(format!("argmin: {e}"))
}

/// Tunes `kind` on the evaluator (and, when `scenarios` is not empty, the worst case over
/// them).
pub fn tune(
    ev: &Evaluator,
    kind: ControllerKind,
    scenarios: &[SimSetup],
    settings: &TuneSettings,
    observer: Arc<dyn TuneObserver>,
) -> Result<TuneRun, KersError> {
    let (lo, hi) = settings.bounds.clone().unwrap_or_else(|| kind.bounds());
    let start: Vec<f64> = settings
        .start
        .clone()
        .unwrap_or_else(|| kind.start())
        .iter()
        .zip(lo.iter().zip(&hi))
        .map(|(g, (l, h))| {
            if settings.start.is_some() {
                *g
            } else {
                g.clamp(*l, *h)
            }
        })
        .collect();
    crate::tune::gains::check_gains_within(&start, &lo, &hi, "start gains")?;
    let sims = Arc::new(AtomicUsize::new(0));
    let sign = if ev.spec.minimise { 1.0 } else { -1.0 };
    let forward = Forward {
        obs: observer,
        sims: sims.clone(),
        sign,
    };
    let mut problem = TuneCost {
        ev,
        kind,
        map: None,
        scenarios,
        simulations: sims.clone(),
    };
    let bounds = (lo.clone(), hi.clone());
    let start_cost = problem.of_gains(&start);
    // Nelder–Mead converges when its simplex shrinks; the swarm runs its budget by
    // design, so only Nelder–Mead can stop short.
    let mut converged = true;
    let (best, best_cost, iterations, termination) = match settings.method {
        Method::NelderMead => {
            let map = BoundedLog { lo, hi };
            let x0 = map.from_gains(&start);
            // Initial simplex: the start and one step of 0.5 along each axis (about a
            // factor 3 in the gain in the middle of the range).
            let mut simplex = vec![x0.clone()];
            for i in 0..x0.len() {
                let mut v = x0.clone();
                v[i] += 0.5;
                simplex.push(v);
            }
            problem.map = Some(map.clone());
            let solver = NelderMead::new(simplex)
                .with_sd_tolerance(settings.rel_tolerance * ev.scale)
                .map_err(num)?;
            let res = Executor::new(problem, solver)
                .configure(|s| s.max_iters(settings.max_iterations))
                .add_observer(forward, ObserverMode::Always)
                .run()
                .map_err(num)?;
            let st = res.state();
            let x = st.get_best_param().cloned().unwrap_or(x0);
            converged = !matches!(
                st.get_termination_status(),
                TerminationStatus::Terminated(TerminationReason::MaxItersReached)
            );
            (
                map.to_gains(&x),
                st.get_best_cost(),
                st.get_iter(),
                st.get_termination_status().to_string(),
            )
        }
        Method::Pso => {
            let bounds = (
                lo.iter().map(|v| v.ln()).collect::<Vec<f64>>(),
                hi.iter().map(|v| v.ln()).collect::<Vec<f64>>(),
            );
            let solver = ParticleSwarm::new(bounds, settings.particles)
                .with_rng_generator(Xoshiro256PlusPlus::seed_from_u64(settings.seed));
            let res = Executor::new(problem, solver)
                .configure(|s| s.max_iters(settings.max_iterations))
                .add_observer(forward, ObserverMode::Always)
                .run()
                .map_err(num)?;
            let st = res.state();
            let (x, c) = st
                .get_best_param()
                .map(|p| (p.position.clone(), p.cost))
                .unwrap_or_else(|| (start.iter().map(|v| v.ln()).collect(), f64::INFINITY));
            (
                x.iter().map(|v| v.exp()).collect(),
                c,
                st.get_iter(),
                st.get_termination_status().to_string(),
            )
        }
    };
    // The swarm does not contain the start: keep the start if nothing beat it.
    let (best, best_cost) = if best_cost <= start_cost {
        (best, best_cost)
    } else {
        (start.clone(), start_cost)
    };
    let at_bounds = gains_at_bounds(&best, &bounds);
    // The flat-range probes are analysis, not the tuner's effort: counted apart.
    let probe = TuneCost {
        ev,
        kind,
        map: None,
        scenarios,
        simulations: Arc::new(AtomicUsize::new(0)),
    };
    let flat = flat_ranges(&probe, &best, best_cost, &bounds);
    Ok(TuneRun {
        gains: kind.gains(&best),
        start_gains: kind.gains(&start),
        cost: sign * best_cost,
        start_cost: sign * start_cost,
        simulations: sims.load(Ordering::Relaxed),
        iterations,
        termination,
        converged,
        lower_bounds: kind.gains(&bounds.0),
        upper_bounds: kind.gains(&bounds.1),
        at_bounds,
        flat_ranges: flat,
        gain_vector: best,
    })
}

/// Share of the log-range within which a gain counts as on its bound.
const AT_BOUND_LOG_SHARE: f64 = 1e-3;

/// A flat optimum: the cost within this share of the best counts as the same.
pub const FLAT_TOLERANCE: f64 = 1e-3;

/// A tuned gain on a bound of the search box: the optimum may lie beyond it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GainAtBound {
    /// The gain's name: `kp`, `ki` or `kd`.
    pub gain: &'static str,
    /// Its tuned value (unit of the gain: N s/rad, N/rad, N s²/rad).
    pub value: f64,
    /// The bound it sits on, in the same unit.
    pub bound: f64,
    /// "lower" or "upper".
    pub side: &'static str,
}

/// "kp = 1995.02 is on the upper bound 2000", the gain as the laws show it; the caller
/// says which search.
impl fmt::Display for GainAtBound {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (value, bound) = (shown(self.value), shown(self.bound));
        write!(
            f,
            "{} = {value} is on the {} bound {bound}",
            self.gain, self.side
        )
    }
}

/// How far one gain can move, the others held, with the cost within
/// [`FLAT_TOLERANCE`] of the best: a wide range is a flat optimum.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlatRange {
    /// The gain's name: `kp`, `ki` or `kd`.
    pub gain: &'static str,
    /// Its tuned value (unit of the gain: N s/rad, N/rad, N s²/rad).
    pub best: f64,
    /// Lowest value within the tolerance (at most the tuned value; the lower bound at
    /// least).
    pub from: f64,
    /// Highest value within the tolerance (at least the tuned value; the upper bound at
    /// most).
    pub to: f64,
    /// The tolerance, relative to the best cost ([`FLAT_TOLERANCE`]).
    pub tolerance_rel: f64,
}

fn gains_at_bounds(g: &[f64], (lo, hi): &(Vec<f64>, Vec<f64>)) -> Vec<GainAtBound> {
    let names = crate::tune::gains::GAIN_NAMES;
    let mut v = Vec::new();
    for i in 0..g.len() {
        let span = (hi[i] / lo[i]).ln();
        let s = (g[i] / lo[i]).ln() / span;
        let (side, bound) = if s <= AT_BOUND_LOG_SHARE {
            ("lower", lo[i])
        } else if s >= 1.0 - AT_BOUND_LOG_SHARE {
            ("upper", hi[i])
        } else {
            continue;
        };
        v.push(GainAtBound {
            gain: names[i],
            value: g[i],
            bound,
            side,
        });
    }
    v
}

/// Bisection steps (in log-gain) on each side of a flat range.
const FLAT_BISECTIONS: usize = 24;

fn flat_ranges(
    cost: &TuneCost,
    best: &[f64],
    best_cost: f64,
    (lo, hi): &(Vec<f64>, Vec<f64>),
) -> Vec<FlatRange> {
    let limit = best_cost + FLAT_TOLERANCE * best_cost.abs();
    let names = crate::tune::gains::GAIN_NAMES;
    (0..best.len())
        .map(|i| {
            let within = |v: f64| {
                let mut g = best.to_vec();
                g[i] = v;
                cost.of_gains(&g) <= limit
            };
            // The farthest gain towards `end` that stays within (the set taken as an
            // interval around the best).
            let edge = |end: f64| {
                if within(end) {
                    return end;
                }
                let (mut a, mut b) = (best[i].ln(), end.ln());
                for _ in 0..FLAT_BISECTIONS {
                    let m = 0.5 * (a + b);
                    if within(m.exp()) {
                        a = m;
                    } else {
                        b = m;
                    }
                }
                a.exp()
            };
            FlatRange {
                gain: names[i],
                best: best[i],
                from: edge(lo[i]),
                to: edge(hi[i]),
                tolerance_rel: FLAT_TOLERANCE,
            }
        })
        .collect()
}
