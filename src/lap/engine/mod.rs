//! The KERS on the lap: the event models driven by the speed trace, the strategies and
//! the re-simulated lap (docs/lap.md §4–5).

mod baselines;
mod kers;
mod march;
mod optimal;
mod plan;
mod zones;

use crate::error::KersError;
use crate::lap::engine::kers::{Kers, KersState};
use crate::lap::engine::march::{Lap, Step, Store};
use crate::lap::engine::optimal::Grid;
use crate::lap::engine::plan::{march, Action, Marched, Plan};
use crate::lap::engine::zones::Zone;
use crate::lap::qss::{envelope, speed_profile, SpeedProfile};
use crate::lap::result::{
    Binding, Decision, LapLedger, LapResult, LapTrace, LimitShare, StrategyRun, TrackInfo,
    ZoneKind, ZoneRow,
};
use crate::lap::settings::{LapSettings, Mode, Strategy};
use crate::lap::{LapObserver, LapProblem, MAX_LAPS};

/// Rounds of planning and re-simulation at most: the speed profile and the zones move
/// with the plan, and the plan with them.
const MAX_ROUNDS: usize = 4;

pub(crate) use optimal::Cache;

pub(crate) fn run(
    problem: &LapProblem,
    strategies: &[Strategy],
    observer: &dyn LapObserver,
    cache: &Cache,
) -> Result<LapResult, KersError> {
    let track = problem.track();
    let car = problem.car();
    let settings = problem.settings();
    let profile = speed_profile(car, track);
    let env = envelope(car, track);
    let kers = Kers::new(
        problem.params(),
        problem.power_cap_w(),
        settings.spin_down_w,
    );
    let lap = Lap {
        car,
        track,
        env: &env,
        kers: &kers,
        rule: settings.energy_per_lap_j,
    };
    let qualifying_store = kers.full * settings.qualifying_flywheel_fraction.powi(2);
    let harvest = lossless_harvest(&lap, &zones::zones(&profile), profile.v[0]);
    let reachable = match settings.mode {
        Mode::Race => harvest,
        Mode::Qualifying => harvest + qualifying_store,
    };
    let ctx = Context {
        lap: &lap,
        profile: &profile,
        mode: settings.mode,
        grid: grid(&lap, settings, reachable),
        qualifying_store,
        lossless_harvest: harvest,
        cache,
        inputs: fingerprint(problem, grid_top(&kers, settings.energy_per_lap_j)),
        observer,
    };
    let runs = ctx.runs(strategies);
    Ok(summarise(problem, &profile, runs))
}

/// The optimiser's grid: the settings' levels of stored energy from empty to
/// [`grid_top`] and candidate starts per deployment, and the quantum of a lap that can
/// release `reachable` J.
fn grid<'a>(lap: &'a Lap<'a>, settings: &LapSettings, reachable: f64) -> Grid<'a> {
    let top = grid_top(lap.kers, lap.rule);
    let levels = settings.energy_levels;
    Grid {
        lap,
        levels: (0..levels)
            .map(|k| top * k as f64 / (levels - 1) as f64)
            .collect(),
        starts: settings.deploy_starts,
        bwd_time: optimal::braking_times(lap),
        quantum: optimal::quantum(lap.rule, reachable),
        ends_at_line: settings.mode == Mode::Qualifying,
    }
}

/// The top of the optimiser's grid of stored energy, J: a full KERS ([`Kers::full`]), or
/// 1.5 times the rules' energy per lap where that is less (a lap never releases more than
/// the rules allow, so a big flywheel's levels go where the laps use them).
fn grid_top(kers: &Kers, rule: f64) -> f64 {
    kers.full.min((1.5 * rule).max(0.1 * kers.full))
}

/// What every strategy's run shares.
struct Context<'a> {
    lap: &'a Lap<'a>,
    profile: &'a SpeedProfile,
    mode: Mode,
    grid: Grid<'a>,
    qualifying_store: f64,
    /// What a lossless store harvests from every braking zone of the lap, J.
    lossless_harvest: f64,
    cache: &'a Cache,
    /// What the per-zone outcomes depend on, hashed.
    inputs: u64,
    observer: &'a dyn LapObserver,
}

/// A hash of every input the per-zone outcomes depend on: the car, the race line, the
/// power cap, the spin-down and the optimiser's grid, whose top is `top` J (the rules'
/// energy and the mode only through it).
fn fingerprint(problem: &LapProblem, top: f64) -> u64 {
    use std::hash::{Hash, Hasher};
    let s = problem.settings();
    let inputs = serde_json::json!({
        "params": problem.params(),
        "car": s.car,
        "spin_down_w": s.spin_down_w,
        "energy_levels": s.energy_levels,
        "grid_top_j": top,
        "deploy_starts": s.deploy_starts,
        "power_cap_w": problem.power_cap_w(),
        "x": problem.track().x(),
        "y": problem.track().y(),
        "window": problem.track().smoothing_m(),
    });
    let mut h = std::collections::hash_map::DefaultHasher::new();
    inputs.to_string().hash(&mut h);
    h.finish()
}

impl Context<'_> {
    /// The runs of `strategies` and of the lap without the KERS, in strategy order.
    fn runs(&self, strategies: &[Strategy]) -> Vec<StrategyRun> {
        // The lap without the KERS is every comparison's reference.
        let mut order: Vec<Strategy> = strategies.to_vec();
        order.push(Strategy::None);
        // optimal before ideal: its plan is one the lossless source is also given.
        order.sort_by_key(|s| (*s == Strategy::Ideal, *s));
        order.dedup();
        let mut optimal_plan: Option<(Plan, Marched)> = None;
        let mut baselines: Vec<(Strategy, Plan, Marched)> = Vec::new();
        let mut runs: Vec<StrategyRun> = Vec::with_capacity(order.len());
        for s in order {
            self.observer.strategy(s);
            runs.push(match s {
                Strategy::Optimal => {
                    let (run, planned) = self.optimal(&mut baselines);
                    optimal_plan = planned;
                    run
                }
                Strategy::Ideal => self.ideal(optimal_plan.as_ref()),
                _ => {
                    let (plan, m) = self.baseline_lap(s);
                    let run = self.report(s, &plan, &m, None, 0);
                    baselines.push((s, plan, m));
                    run
                }
            });
        }
        runs.sort_by_key(|r| r.strategy);
        runs
    }

    fn zones0(&self) -> Vec<Zone> {
        zones::zones(self.profile)
    }

    fn v_line(&self) -> f64 {
        self.profile.v[0]
    }

    /// The idle KERS holding `stored` J at the line.
    fn idle_at_line(&self, stored: f64) -> KersState {
        let w = self.v_line() / self.lap.car.wheel_radius();
        self.lap.kers.idle_at(stored, w)
    }

    /// Baseline `s`'s plan and the lap that ran it.
    fn baseline_lap(&self, s: Strategy) -> (Plan, Marched) {
        let zs = self.zones0();
        let plan = baselines::plan(self.lap, &zs, &self.profile.v, s);
        // Without the KERS no flywheel or clutch plate turns.
        let store = match s {
            Strategy::None => Store::Ideal(0.0),
            _ => Store::Flywheel(self.idle_at_line(self.qualifying_store)),
        };
        let m = self.march_mode(&plan, store);
        (plan, m)
    }

    /// The fastest of the baselines' laps, running those not run yet into `laps`.
    fn fastest_baseline<'b>(
        &self,
        laps: &'b mut Vec<(Strategy, Plan, Marched)>,
    ) -> &'b (Strategy, Plan, Marched) {
        for s in [Strategy::Fcfb, Strategy::Lbp, Strategy::Ls] {
            if !laps.iter().any(|l| l.0 == s) {
                let (plan, m) = self.baseline_lap(s);
                laps.push((s, plan, m));
            }
        }
        laps.iter()
            .filter(|l| l.0 != Strategy::None)
            .min_by(|a, b| a.2.time.total_cmp(&b.2.time).then(a.0.cmp(&b.0)))
            .expect("three baselines ran")
    }

    /// The optimal strategy's run, and its plan with the lap that ran it. The baselines'
    /// plans are decisions the optimiser may take too: where its own grid's plan
    /// re-simulates slower than the fastest of them, that plan is the run's.
    fn optimal(
        &self,
        baselines: &mut Vec<(Strategy, Plan, Marched)>,
    ) -> (StrategyRun, Option<(Plan, Marched)>) {
        let start = match self.mode {
            Mode::Race => None,
            Mode::Qualifying => Some(self.grid.level_below(self.qualifying_store)),
        };
        let mut zs = self.zones0();
        let mut v_plan = self.profile.v.clone();
        let mut best: Option<(Plan, Marched, f64)> = None;
        let mut last: Option<Vec<Action>> = None;
        let mut rounds = 0;
        for _ in 0..MAX_ROUNDS {
            rounds += 1;
            let out = optimal::outcomes(
                &self.grid,
                &zs,
                &v_plan,
                self.cache,
                self.inputs,
                &|done, total| self.observer.outcomes(done, total),
            );
            let Some((plan, k0, predicted)) = optimal::best_plan(&self.grid, &zs, &out, start)
            else {
                break;
            };
            let store = match self.mode {
                Mode::Race => Store::Flywheel(self.idle_at_line(self.grid.levels[k0])),
                Mode::Qualifying => Store::Flywheel(self.idle_at_line(self.qualifying_store)),
            };
            let m = self.march_mode(&plan, store);
            let same = last.as_ref() == Some(&plan.actions);
            v_plan = m.v[..self.lap.n()].to_vec();
            zs = zones::zones_of(&m.steps.iter().map(|s| s.braking).collect::<Vec<_>>());
            last = Some(plan.actions.clone());
            if best.as_ref().is_none_or(|b| m.time < b.1.time) {
                best = Some((plan, m, predicted));
            }
            if same {
                break;
            }
        }
        let (s, bp, bm) = self.fastest_baseline(baselines);
        match best {
            Some((plan, m, predicted)) if m.time <= bm.time + 1e-9 => {
                let run = self.report(Strategy::Optimal, &plan, &m, Some(predicted), rounds);
                (run, Some((plan, m)))
            }
            _ => {
                let mut run = self.report(Strategy::Optimal, bp, bm, None, rounds);
                run.plan_from = Some(*s);
                (run, Some((bp.clone(), bm.clone())))
            }
        }
    }

    /// The lossless source's run: the best of its own plan and, when optimal ran,
    /// optimal's deployments released by the lossless source (more power, no losses).
    fn ideal(&self, optimal: Option<&(Plan, Marched)>) -> StrategyRun {
        let zs = self.zones0();
        let rule = self.lap.rule;
        let budget = match self.mode {
            Mode::Race => (self.lossless_harvest / self.grid.quantum).floor() as usize,
            Mode::Qualifying => optimal::QUANTA,
        };
        let mut zs_now = zs;
        let mut v_plan = self.profile.v.clone();
        let mut best: Option<(Plan, Marched, f64)> = None;
        let mut rounds = 0;
        for _ in 0..MAX_ROUNDS {
            rounds += 1;
            let (plan, predicted) =
                optimal::ideal_plan(&self.grid, &zs_now, &v_plan, budget, f64::INFINITY);
            let m = self.march_mode(&plan, Store::Ideal(rule));
            let same = best.as_ref().is_some_and(|b| b.0.actions == plan.actions);
            v_plan = m.v[..self.lap.n()].to_vec();
            zs_now = zones::zones_of(&m.steps.iter().map(|s| s.braking).collect::<Vec<_>>());
            if best.as_ref().is_none_or(|b| m.time < b.1.time) {
                best = Some((plan, m, predicted));
            }
            if same {
                break;
            }
        }
        let (mut plan, mut m, predicted) = best.expect("the ideal plans at least once");
        if let Some((op, om)) = optimal {
            let given = self.lossless_copy(op, om);
            let gm = self.march_mode(&given, Store::Ideal(rule));
            // On a race lap it must harvest what it releases, or it is not periodic.
            let periodic = self.mode == Mode::Qualifying || gm.flow.taken >= gm.flow.deployed;
            if periodic && gm.time < m.time {
                (plan, m) = (given, gm);
            }
        }
        self.report(Strategy::Ideal, &plan, &m, Some(predicted), rounds)
    }

    /// `plan`'s deployments, each of the energy it released in `lap`, for the lossless
    /// source, which harvests in every braking zone.
    fn lossless_copy(&self, plan: &Plan, lap: &Marched) -> Plan {
        let mut released = vec![0.0; plan.zones.len()];
        for (step, &z) in lap.steps.iter().zip(&lap.event_of) {
            if z != usize::MAX {
                released[z] += step.flow.deployed;
            }
        }
        let actions = plan
            .actions
            .iter()
            .zip(&released)
            .map(|(a, &e)| match *a {
                Action::Deploy { start, .. } if e > 0.0 => Action::Deploy {
                    pick: plan::Pick::Fixed(0),
                    start,
                    floor: 0.0,
                    amount: e,
                },
                Action::Deploy { .. } | Action::Idle => Action::Idle,
                Action::Harvest { .. } => Action::Harvest {
                    pick: plan::Pick::Fixed(0),
                    target: f64::INFINITY,
                },
            })
            .collect();
        Plan::new(plan.zones.clone(), actions, self.lap.n())
    }

    /// A race lap is marched until it repeats itself: from the line at the last lap's
    /// end speed and stored energy (the plan's targets hold the stored energy where the
    /// optimiser put it); a qualifying lap once, from the flying lap's speed at the line.
    fn march_mode(&self, plan: &Plan, store: Store) -> Marched {
        let mut m = march(self.lap, plan, self.v_line(), store);
        if self.mode == Mode::Qualifying {
            return m;
        }
        let mut start = store;
        for _ in 0..MAX_LAPS {
            let end = m.store[m.store.len() - 1];
            let v_end = m.v[m.v.len() - 1];
            let settled = (self.lap.stored(&end) - self.lap.stored(&start)).abs() < 1.0
                && (v_end - m.v[0]).abs() < 1e-6;
            if settled {
                break;
            }
            if !matches!(store, Store::Ideal(_)) {
                start = end;
            }
            m = march(self.lap, plan, v_end, start);
        }
        m
    }
}

impl Context<'_> {
    /// The result of one strategy from its re-simulated lap.
    fn report(
        &self,
        strategy: Strategy,
        plan: &Plan,
        m: &Marched,
        predicted: Option<f64>,
        iterations: usize,
    ) -> StrategyRun {
        let lap = self.lap;
        let n = lap.n();
        let stored: Vec<f64> = m.store.iter().map(|s| lap.stored(s)).collect();
        let (e0, e1) = (stored[0], stored[n]);
        let f = &m.flow;
        let ledger = LapLedger {
            taken_j: f.taken,
            plate_drive_j: f.plate_drive,
            shift_work_j: f.shift_work,
            stored_change_j: e1 - e0,
            deployed_j: f.deployed,
            slip_loss_j: f.slip,
            spin_down_j: f.spin,
            imbalance_j: f.taken + f.plate_drive - (e1 - e0) - f.deployed - f.slip - f.spin,
        };
        let trace = LapTrace {
            s_m: lap.track.s().to_vec(),
            v_m_s: m.v[..n].to_vec(),
            gear: m.steps.iter().map(|s| s.gear).collect(),
            kers_power_w: m
                .steps
                .iter()
                .map(|s| (s.flow.deployed - s.flow.taken) / s.dt)
                .collect(),
            stored_j: stored[..n].to_vec(),
        };
        let zones = self.rows(plan, m);
        let deploy_limits = shares(m, |s| s.flow.deployed);
        let ideal = matches!(m.store[0], Store::Ideal(_));
        StrategyRun {
            strategy,
            lap_time_s: m.time,
            gain_s: self.profile.lap_time_s - m.time,
            harvested_j: f.taken,
            deployed_j: f.deployed,
            slip_loss_j: f.slip,
            stored_start_j: e0,
            stored_end_j: e1,
            // The lossless store may end a race lap with more than it started (it
            // throws the surplus away), never with less.
            periodicity_error_j: match self.mode {
                Mode::Race if ideal => (e0 - e1).max(0.0),
                Mode::Race => (e1 - e0).abs(),
                Mode::Qualifying => 0.0,
            },
            ledger,
            peak_power_w: m
                .steps
                .iter()
                .map(|s| s.flow.peak_power)
                .fold(0.0, f64::max),
            peak_torque_ratio: if ideal {
                0.0
            } else {
                f.peak_torque / lap.kers.torque_limit()
            },
            binding: binding(&deploy_limits, f.deployed, lap.rule, strategy),
            deploy_limits,
            harvest_limits: shares(m, |s| s.flow.taken),
            zones,
            trace,
            predicted_gain_s: predicted,
            iterations,
            plan_from: None,
        }
    }

    /// A row per zone of the re-simulated lap.
    fn rows(&self, plan: &Plan, m: &Marched) -> Vec<ZoneRow> {
        let lap = self.lap;
        let v0 = &self.profile.v;
        let braking: Vec<bool> = m.steps.iter().map(|s| s.braking).collect();
        let n = lap.n();
        zones::zones_of(&braking)
            .iter()
            .enumerate()
            .map(|(index, z)| {
                let mut row = ZoneRow {
                    index,
                    kind: z.kind,
                    s_from_m: lap.track.s()[z.first],
                    s_to_m: lap.track.s()[z.last] + lap.track.ds()[z.last],
                    entry_speed_m_s: m.v[z.first],
                    exit_speed_m_s: m.v[z.last + 1],
                    decision: Decision::Idle,
                    harvested_j: 0.0,
                    deployed_j: 0.0,
                    slip_loss_j: 0.0,
                    time_gained_s: 0.0,
                    binding: Binding::Idle,
                };
                for p in z.first..=z.last {
                    let st = &m.steps[p];
                    row.harvested_j += st.flow.taken;
                    row.deployed_j += st.flow.deployed;
                    row.slip_loss_j += st.flow.slip;
                    let t0 = 2.0 * lap.track.ds()[p] / (v0[p] + v0[(p + 1) % n]);
                    row.time_gained_s += t0 - st.dt;
                    let e = m.event_of[p];
                    if e != usize::MAX && row.decision == Decision::Idle {
                        if let Some(ev) = m.events[e] {
                            row.decision = self.decision(plan.actions[e], ev.cft);
                            row.binding = ev.binding;
                        }
                    }
                }
                row
            })
            .collect()
    }

    fn decision(&self, a: Action, cft: Option<usize>) -> Decision {
        let full = self.lap.kers.full;
        match a {
            Action::Idle => Decision::Idle,
            Action::Harvest { target, .. } => Decision::Harvest {
                cft_index: cft,
                target_stored_j: if cft.is_some() {
                    target.min(full)
                } else {
                    target
                },
            },
            Action::Deploy {
                start,
                floor,
                amount,
                ..
            } => Decision::Deploy {
                cft_index: cft,
                start_m: self.lap.track.s()[start],
                amount_j: amount.min(self.lap.rule),
                floor_stored_j: floor,
            },
        }
    }
}

/// What limits a strategy's gain most: the rules' energy when it is used up, else what
/// held the torque below more for most of the energy released.
fn binding(deploy: &[LimitShare], deployed: f64, rule: f64, strategy: Strategy) -> Binding {
    if strategy != Strategy::None && deployed >= rule * (1.0 - 1e-3) {
        return Binding::EnergyRule;
    }
    deploy.first().map_or(Binding::Idle, |l| l.binding)
}

/// The energy moved under each limit over the lap, largest first.
fn shares(m: &Marched, energy: impl Fn(&Step) -> f64) -> Vec<LimitShare> {
    let mut by: Vec<LimitShare> = Vec::new();
    for s in &m.steps {
        let e = energy(s);
        if e <= 0.0 {
            continue;
        }
        match by.iter_mut().find(|l| l.binding == s.limit) {
            Some(l) => l.energy_j += e,
            None => by.push(LimitShare {
                binding: s.limit,
                energy_j: e,
                share: 0.0,
            }),
        }
    }
    let total: f64 = by.iter().map(|l| l.energy_j).sum();
    for l in &mut by {
        l.share = l.energy_j / total;
    }
    by.sort_by(|a, b| {
        b.energy_j
            .total_cmp(&a.energy_j)
            .then(a.binding.cmp(&b.binding))
    });
    by
}

/// The result with the comparisons between strategies.
fn summarise(problem: &LapProblem, profile: &SpeedProfile, runs: Vec<StrategyRun>) -> LapResult {
    let track = problem.track();
    let time = |s: Strategy| runs.iter().find(|r| r.strategy == s).map(|r| r.lap_time_s);
    let best_baseline = [Strategy::Fcfb, Strategy::Lbp, Strategy::Ls]
        .into_iter()
        .filter_map(|s| time(s).map(|t| (s, t)))
        .fold(None::<(Strategy, f64)>, |b, c| match b {
            Some(b) if b.1 <= c.1 => Some(b),
            _ => Some(c),
        });
    let optimal = time(Strategy::Optimal);
    LapResult {
        problem: problem.name().to_string(),
        track: TrackInfo {
            name: track.name().to_string(),
            source: track.source().to_string(),
            length_m: track.length(),
            points: track.len(),
            curvature_window_m: track.smoothing_m(),
            x_m: track.x().to_vec(),
            y_m: track.y().to_vec(),
            kappa_1_m: track.kappa().to_vec(),
        },
        mode: problem.settings().mode,
        power_cap_w: problem.power_cap_w(),
        energy_per_lap_j: problem.settings().energy_per_lap_j,
        no_kers_lap_time_s: profile.lap_time_s,
        best_baseline: best_baseline.map(|b| b.0),
        optimal_over_best_baseline_s: optimal.zip(best_baseline).map(|(o, b)| b.1 - o),
        optimal_gap_to_ideal_s: optimal.zip(time(Strategy::Ideal)).map(|(o, i)| o - i),
        runs,
    }
}

/// What a lossless store harvests in a lap from every braking zone of `zs`, J.
fn lossless_harvest(lap: &Lap, zs: &[Zone], v_line: f64) -> f64 {
    let actions = zs
        .iter()
        .map(|z| match z.kind {
            ZoneKind::Braking => Action::Harvest {
                pick: plan::Pick::Fixed(0),
                target: f64::INFINITY,
            },
            ZoneKind::Acceleration => Action::Idle,
        })
        .collect();
    let plan = Plan::new(zs.to_vec(), actions, lap.n());
    march(lap, &plan, v_line, Store::Ideal(0.0)).flow.taken
}
