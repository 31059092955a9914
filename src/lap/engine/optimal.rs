//! The optimal and ideal strategies (docs/lap.md §5): per-zone outcomes computed once per
//! profile by the event models, then dynamic programming over the zones on the stored
//! energy (a grid from empty to full) and the energy released so far (quanta of the
//! rules' energy per lap).

use rayon::prelude::*;

use crate::lap::engine::march::{Intent, Lap, Store};
use crate::lap::engine::plan::{Action, Pick, Plan};
use crate::lap::engine::zones::Zone;
use crate::lap::result::ZoneKind;

/// Quanta of the rules' energy per lap in the optimiser's count of energy released.
pub(crate) const QUANTA: usize = 80;

/// A way to leave a zone: the exit level, the energy released (J), the time gained, and
/// what the zone's event is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Exit {
    level: usize,
    released: f64,
    gain: f64,
    action: Action,
}

/// The optimiser's grid and the lap it plans on.
pub(crate) struct Grid<'a> {
    pub lap: &'a Lap<'a>,
    /// Stored energy of each level, J.
    pub levels: Vec<f64>,
    /// Candidate starts per acceleration zone.
    pub starts: usize,
    /// Time along the braking curve from point 0 to each point, over two laps, s.
    pub bwd_time: Vec<f64>,
    /// The optimiser's unit of energy released, J: a `QUANTA`-th of the most a lap can
    /// release (the rules' energy, or less where the lap cannot harvest that much).
    pub quantum: f64,
    /// The lap ends at the line (qualifying) rather than repeating (race).
    pub ends_at_line: bool,
}

/// The unit of energy released for a lap whose rules allow `rule` J and whose store can
/// release at most `reachable` J: a quarter above it, as each zone's release is rounded
/// up to whole quanta.
pub(crate) fn quantum(rule: f64, reachable: f64) -> f64 {
    rule.min(1.25 * reachable) / QUANTA as f64
}

/// The time along the braking curve from point 0 to each point of two laps, s.
pub(crate) fn braking_times(lap: &Lap) -> Vec<f64> {
    let n = lap.n();
    let b = &lap.env.bwd;
    let mut t = vec![0.0; 2 * n + 1];
    for k in 0..2 * n {
        let p = k % n;
        t[k + 1] = t[k] + 2.0 * lap.track.ds()[p] / (b[p] + b[(p + 1) % n]);
    }
    t
}

impl Grid<'_> {
    fn quanta_of(&self, e: f64) -> usize {
        (e / self.quantum - 1e-9).ceil().max(0.0) as usize
    }

    /// The level at or below `e`.
    pub fn level_below(&self, e: f64) -> usize {
        let top = self.levels[self.levels.len() - 1];
        let k = (e / top * (self.levels.len() - 1) as f64 + 1e-9).floor();
        (k.max(0.0) as usize).min(self.levels.len() - 1)
    }

    /// The idle KERS on `level` where the car runs at `v`.
    fn flywheel(&self, level: usize, v: f64) -> Store {
        let w = v / self.lap.car.wheel_radius();
        Store::Flywheel(self.lap.kers.idle_at(self.levels[level], w))
    }

    /// The candidate starting points of a deployment in `zone`.
    fn starts_of(&self, zone: &Zone) -> Vec<usize> {
        let len = zone.last - zone.first + 1;
        let mut s: Vec<usize> = (0..self.starts)
            .map(|k| zone.first + k * len / (self.starts + 1))
            .collect();
        s.dedup();
        s
    }

    /// The point where the corner after `z` is reached (the end of the next braking
    /// zone): deployments are timed to there, where every run has the same speed. On a
    /// lap that ends at the line (qualifying), to the line where it comes first: what a
    /// deployment gains after the line is not this lap's.
    fn apex_after(&self, zones: &[Zone], z: usize) -> usize {
        let next = (1..=zones.len())
            .map(|k| (z + k) % zones.len())
            .find(|&k| zones[k].kind == ZoneKind::Braking);
        let apex = next.map_or(zones[z].last, |k| self.lap.next(zones[k].last));
        if self.ends_at_line && apex < zones[z].first {
            0
        } else {
            apex
        }
    }

    /// Time from `from` at speed `v` to `to` without the KERS: driven until the car
    /// brakes, then along the braking curve, which every run from there shares.
    fn coast_time(&self, from: usize, v: f64, to: usize) -> f64 {
        let (mut p, mut v, mut t) = (from, v, 0.0);
        while p != to {
            let (v1, braking) = self.lap.coast(p, v);
            t += 2.0 * self.lap.track.ds()[p] / (v + v1);
            p = self.lap.next(p);
            if braking {
                return t + self.braking_time(p, to);
            }
            v = v1;
        }
        t
    }

    /// The speed at `to` and the time to it, driving from `from` at `v` without the KERS.
    fn coast_to(&self, from: usize, v: f64, to: usize) -> (f64, f64) {
        let (mut p, mut v, mut t) = (from, v, 0.0);
        while p != to {
            let (v1, _) = self.lap.coast(p, v);
            t += 2.0 * self.lap.track.ds()[p] / (v + v1);
            (v, p) = (v1, self.lap.next(p));
        }
        (v, t)
    }

    /// Time along the braking curve from `from` to `to`, s.
    fn braking_time(&self, from: usize, to: usize) -> f64 {
        let n = self.lap.n();
        let to = if to < from { to + n } else { to };
        self.bwd_time[to] - self.bwd_time[from]
    }

    /// The ways to leave braking zone `z` from each level: every level up to the highest
    /// a harvest from the zone's entry reaches on some ratio, each on the ratio that
    /// reaches it with the least slip loss.
    fn harvest_exits(&self, zone: &Zone, v_entry: f64) -> Vec<Vec<Exit>> {
        let n_lev = self.levels.len();
        (0..n_lev)
            .into_par_iter()
            .map(|k| {
                // best[x] = (slip loss to reach level x, ratio)
                let mut best: Vec<Option<(f64, usize)>> = vec![None; n_lev];
                for &j in self.lap.kers.by_size() {
                    let target = f64::INFINITY;
                    let intent = Intent::Harvest { cft: j, target };
                    let (mut p, mut v, mut st) = (zone.first, v_entry, self.flywheel(k, v_entry));
                    let mut slip = 0.0;
                    let mut x = k + 1;
                    loop {
                        let step = self.lap.step(p, v, st, intent);
                        slip += step.flow.slip;
                        let e = self.lap.stored(&step.store);
                        while x < n_lev && e >= self.levels[x] * (1.0 - 1e-9) {
                            if best[x].is_none_or(|(l, _)| slip < l) {
                                best[x] = Some((slip, j));
                            }
                            x += 1;
                        }
                        if step.ended.is_some() || p == zone.last {
                            break;
                        }
                        (v, st, p) = (step.v, step.store, self.lap.next(p));
                    }
                }
                let mut out = vec![Exit {
                    level: k,
                    released: 0.0,
                    gain: 0.0,
                    action: Action::Idle,
                }];
                for (x, b) in best.iter().enumerate() {
                    if let Some((_, j)) = b {
                        out.push(Exit {
                            level: x,
                            released: 0.0,
                            gain: 0.0,
                            action: Action::Harvest {
                                pick: Pick::Fixed(*j),
                                target: self.levels[x],
                            },
                        });
                    }
                }
                out
            })
            .collect()
    }

    /// The ways to leave acceleration zone `z` from each level: idle, or a deployment on
    /// a ratio from a candidate start down to a lower level (or to where it ends by
    /// itself), each with the time it gains to the next corner.
    fn deploy_exits(&self, zones: &[Zone], z: usize, v_entry: f64) -> Vec<Vec<Exit>> {
        let zone = zones[z];
        let apex = self.apex_after(zones, z);
        let reference = self.coast_time(zone.first, v_entry, apex);
        let starts = self.starts_of(&zone);
        (0..self.levels.len())
            .into_par_iter()
            .map(|k| {
                let mut out = vec![Exit {
                    level: k,
                    released: 0.0,
                    gain: 0.0,
                    action: Action::Idle,
                }];
                for &j in self.lap.kers.by_size() {
                    for &s in &starts {
                        self.deploy_from(&zone, apex, reference, v_entry, k, j, s, &mut out);
                    }
                }
                out
            })
            .collect()
    }

    /// One deployment from level `k` on ratio `j` from point `s`: an exit at every level
    /// it passes and one where it ends.
    #[allow(clippy::too_many_arguments)]
    fn deploy_from(
        &self,
        zone: &Zone,
        apex: usize,
        reference: f64,
        v_entry: f64,
        k: usize,
        j: usize,
        s: usize,
        out: &mut Vec<Exit>,
    ) {
        let lap = self.lap;
        let (mut p, (mut v, mut t)) = (s, self.coast_to(zone.first, v_entry, s));
        let mut st = self.flywheel(k, v);
        let mut released = 0.0;
        let mut x = k;
        let exit = |level: usize, released: f64, t_end: f64, floor: f64, out: &mut Vec<Exit>| {
            if released <= 0.0 {
                return;
            }
            out.push(Exit {
                level,
                released,
                gain: reference - t_end,
                action: Action::Deploy {
                    pick: Pick::Fixed(j),
                    start: s,
                    floor,
                    amount: f64::INFINITY,
                },
            });
        };
        loop {
            // No cap here: the rules' energy is the optimiser's to keep, so that the
            // outcomes do not depend on it.
            let intent = Intent::Deploy {
                cft: j,
                floor: 0.0,
                amount: f64::INFINITY,
            };
            let step = lap.step(p, v, st, intent);
            if step.braking {
                break;
            }
            released += step.flow.deployed;
            t += step.dt;
            (v, st, p) = (step.v, step.store, lap.next(p));
            let e = lap.stored(&st);
            while x > 0 && e <= self.levels[x - 1] * (1.0 + 1e-9) + 1e-6 {
                x -= 1;
                exit(
                    x,
                    released,
                    t + self.coast_time(p, v, apex),
                    self.levels[x],
                    out,
                );
            }
            if step.ended.is_some() || p == apex {
                break;
            }
        }
        // Where it ends by itself: the level below what is left (the flywheel keeps a
        // little more than the optimiser counts).
        let e = lap.stored(&st);
        let below = self.level_below(e);
        if below < x {
            exit(below, released, t + self.coast_time(p, v, apex), 0.0, out);
        }
    }
}

/// A zone's exits from every level.
type ZoneExits = std::sync::Arc<Vec<Vec<Exit>>>;
/// A zone by its first and last point, the next corner and its entry speed's bits.
type ZoneKey = (usize, usize, usize, u64);

/// The per-zone exits of one profile.
pub(crate) struct Outcomes {
    exits: Vec<ZoneExits>,
}

/// The exits computed so far, by what they depend on (the lap's inputs but the rules'
/// energy and the mode) and the zone: a zone whose bounds, entry speed and next corner a
/// new profile or a new design point leaves as they were is not computed again.
/// It keeps the exits of the last `CACHED_INPUTS` fingerprints, so that a long design
/// chain whose every point changes the car holds no more than a few laps' worth.
#[derive(Default)]
pub(crate) struct Cache {
    known: std::sync::Mutex<Known>,
}

/// Fingerprints whose exits a [`Cache`] keeps.
const CACHED_INPUTS: usize = 4;

#[derive(Default)]
struct Known {
    /// The fingerprints kept, oldest first.
    inputs: std::collections::VecDeque<u64>,
    exits: std::collections::BTreeMap<(u64, ZoneKey), ZoneExits>,
}

impl Cache {
    fn get(&self, key: &(u64, ZoneKey)) -> Option<ZoneExits> {
        self.known.lock().ok()?.exits.get(key).cloned()
    }

    fn insert(&self, key: (u64, ZoneKey), exits: ZoneExits) {
        let Ok(mut k) = self.known.lock() else { return };
        if !k.inputs.contains(&key.0) {
            k.inputs.push_back(key.0);
            if k.inputs.len() > CACHED_INPUTS {
                let old = k.inputs.pop_front();
                k.exits.retain(|(f, _), _| Some(*f) != old);
            }
        }
        k.exits.insert(key, exits);
    }

    /// The fingerprints kept, oldest first.
    #[cfg(test)]
    fn inputs(&self) -> Vec<u64> {
        self.known.lock().unwrap().inputs.iter().copied().collect()
    }
}

/// Computes every zone's exits, with the entry speeds of `v` (the profile planned on);
/// `inputs` fingerprints what the exits depend on.
pub(crate) fn outcomes(
    grid: &Grid,
    zones: &[Zone],
    v: &[f64],
    cache: &Cache,
    inputs: u64,
    progress: &dyn Fn(usize, usize),
) -> Outcomes {
    let exits = (0..zones.len())
        .map(|z| {
            progress(z, zones.len());
            let zone = zones[z];
            let key = (
                inputs,
                (
                    zone.first,
                    zone.last,
                    grid.apex_after(zones, z),
                    v[zone.first].to_bits(),
                ),
            );
            cache.get(&key).unwrap_or_else(|| {
                let exits = std::sync::Arc::new(match zone.kind {
                    ZoneKind::Braking => grid.harvest_exits(&zone, v[zone.first]),
                    ZoneKind::Acceleration => grid.deploy_exits(zones, z, v[zone.first]),
                });
                cache.insert(key, exits.clone());
                exits
            })
        })
        .collect();
    Outcomes { exits }
}

/// The best plan: for a race, the best over the levels at the line with the lap ending
/// where it started; for qualifying, from `start` with the end free. Returns the plan,
/// the start level and the predicted gain, or `None` when no plan exists.
pub(crate) fn best_plan(
    grid: &Grid,
    zones: &[Zone],
    outcomes: &Outcomes,
    start: Option<usize>,
) -> Option<(Plan, usize, f64)> {
    let candidates: Vec<usize> = match start {
        Some(k) => vec![k],
        None => (0..grid.levels.len()).collect(),
    };
    let periodic = start.is_none();
    let outcomes = &quantised(grid, outcomes);
    let scores: Vec<(usize, f64)> = candidates
        .par_iter()
        .filter_map(|&k0| dp(grid, outcomes, k0, periodic, false).map(|(g, _)| (k0, g)))
        .collect();
    let (k0, _) = scores
        .iter()
        .copied()
        .fold(None::<(usize, f64)>, |b, c| match b {
            Some(b) if b.1 >= c.1 => Some(b),
            _ => Some(c),
        })?;
    let (gain, actions) = dp(grid, outcomes, k0, periodic, true)?;
    let plan = Plan::new(zones.to_vec(), actions?, grid.lap.n());
    Some((plan, k0, gain))
}

/// (exit level, quanta released, gain, the exit's index).
type QuantisedExit = (usize, usize, f64, usize);

/// The exits with the energy released in quanta of the rules' energy (rounded up), those
/// beyond the rules dropped: (exit level, quanta, gain, the exit's index).
struct Quantised {
    exits: Vec<Vec<Vec<QuantisedExit>>>,
    actions: Vec<Vec<Vec<Action>>>,
}

fn quantised(grid: &Grid, outcomes: &Outcomes) -> Quantised {
    let exits = outcomes
        .exits
        .iter()
        .map(|zone| {
            zone.iter()
                .map(|from| {
                    let exits = from
                        .iter()
                        .enumerate()
                        .map(|(e, x)| (x.level, grid.quanta_of(x.released), x.gain, e))
                        .filter(|x| x.1 <= QUANTA)
                        .collect();
                    undominated(exits)
                })
                .collect()
        })
        .collect();
    let actions = outcomes
        .exits
        .iter()
        .map(|zone| {
            zone.iter()
                .map(|from| from.iter().map(|x| x.action).collect())
                .collect()
        })
        .collect();
    Quantised { exits, actions }
}

/// The exits no other exit to the same level beats with no more quanta released: the
/// dynamic program would never take them.
fn undominated(mut exits: Vec<QuantisedExit>) -> Vec<QuantisedExit> {
    exits.sort_by(|a, b| {
        (a.0, a.1)
            .cmp(&(b.0, b.1))
            .then(b.2.total_cmp(&a.2))
            .then(a.3.cmp(&b.3))
    });
    let mut kept: Vec<QuantisedExit> = Vec::with_capacity(exits.len());
    let mut best = (usize::MAX, f64::NEG_INFINITY);
    for x in exits {
        if x.0 != best.0 {
            best = (x.0, f64::NEG_INFINITY);
        }
        if x.2 > best.1 {
            best.1 = x.2;
            kept.push(x);
        }
    }
    kept
}

/// Dynamic programming from level `k0` with nothing released; the best gain and, when
/// `trace`, the actions zone by zone.
fn dp(
    grid: &Grid,
    outcomes: &Quantised,
    k0: usize,
    periodic: bool,
    trace: bool,
) -> Option<(f64, Option<Vec<Action>>)> {
    let n_lev = grid.levels.len();
    let idx = |k: usize, q: usize| k * (QUANTA + 1) + q;
    let mut value = vec![f64::NEG_INFINITY; n_lev * (QUANTA + 1)];
    value[idx(k0, 0)] = 0.0;
    let mut back: Vec<Vec<(usize, usize)>> = Vec::new();
    for zone in &outcomes.exits {
        let mut next = vec![f64::NEG_INFINITY; value.len()];
        let mut from = vec![(usize::MAX, usize::MAX); value.len()];
        for k in 0..n_lev {
            for q in 0..=QUANTA {
                let v = value[idx(k, q)];
                if v == f64::NEG_INFINITY {
                    continue;
                }
                for &(level, dq, gain, e) in &zone[k] {
                    let q1 = q + dq;
                    if q1 > QUANTA {
                        continue;
                    }
                    let t = idx(level, q1);
                    if v + gain > next[t] {
                        next[t] = v + gain;
                        from[t] = (idx(k, q), e);
                    }
                }
            }
        }
        value = next;
        if trace {
            back.push(from);
        }
    }
    let end = (0..value.len())
        .filter(|&s| !periodic || s / (QUANTA + 1) == k0)
        .fold(None::<usize>, |b, s| match b {
            Some(b) if value[b] >= value[s] => Some(b),
            _ if value[s] > f64::NEG_INFINITY => Some(s),
            _ => b,
        })?;
    let gain = value[end];
    if !trace {
        return Some((gain, None));
    }
    let mut actions = vec![Action::Idle; outcomes.exits.len()];
    let mut s = end;
    for z in (0..outcomes.exits.len()).rev() {
        let (prev, e) = back[z][s];
        let k = prev / (QUANTA + 1);
        actions[z] = outcomes.actions[z][k][e];
        s = prev;
    }
    Some((gain, Some(actions)))
}

/// The ideal source's plan (docs/lap.md §5): a deployment per acceleration zone from a
/// candidate start of a number of quanta, the total at most `budget` quanta, by dynamic
/// programming on the quanta released; harvest in every braking zone back to `store`.
pub(crate) fn ideal_plan(
    grid: &Grid,
    zones: &[Zone],
    v: &[f64],
    budget: usize,
    store: f64,
) -> (Plan, f64) {
    let budget = budget.min(QUANTA);
    let options: Vec<Vec<(usize, f64, Action)>> = (0..zones.len())
        .into_par_iter()
        .map(|z| match zones[z].kind {
            ZoneKind::Braking => vec![(
                0,
                0.0,
                Action::Harvest {
                    pick: Pick::Fixed(0),
                    target: store,
                },
            )],
            ZoneKind::Acceleration => grid.ideal_exits(zones, z, v[zones[z].first]),
        })
        .collect();
    let mut value = vec![f64::NEG_INFINITY; budget + 1];
    value[0] = 0.0;
    let mut back = Vec::with_capacity(zones.len());
    for opts in &options {
        let mut next = vec![f64::NEG_INFINITY; budget + 1];
        let mut from = vec![(usize::MAX, usize::MAX); budget + 1];
        for q in 0..=budget {
            if value[q] == f64::NEG_INFINITY {
                continue;
            }
            for (o, &(dq, gain, _)) in opts.iter().enumerate() {
                let q1 = q + dq;
                if q1 <= budget && value[q] + gain > next[q1] {
                    next[q1] = value[q] + gain;
                    from[q1] = (q, o);
                }
            }
        }
        value = next;
        back.push(from);
    }
    let mut end = 0;
    for q in 0..=budget {
        if value[q] > value[end] {
            end = q;
        }
    }
    let gain = value[end];
    let mut actions = vec![Action::Idle; zones.len()];
    let mut q = end;
    for z in (0..zones.len()).rev() {
        let (prev, o) = back[z][q];
        actions[z] = options[z][o].2;
        q = prev;
    }
    (Plan::new(zones.to_vec(), actions, grid.lap.n()), gain)
}

impl Grid<'_> {
    /// The ideal source's options in acceleration zone `z`: idle, or from each start a
    /// whole number of quanta at the admissible power.
    fn ideal_exits(&self, zones: &[Zone], z: usize, v_entry: f64) -> Vec<(usize, f64, Action)> {
        let lap = self.lap;
        let zone = zones[z];
        let apex = self.apex_after(zones, z);
        let reference = self.coast_time(zone.first, v_entry, apex);
        let mut out = vec![(0, 0.0, Action::Idle)];
        let quantum = self.quantum;
        for s in self.starts_of(&zone) {
            let (mut p, (mut v, mut t)) = (s, self.coast_to(zone.first, v_entry, s));
            let mut st = Store::Ideal(lap.rule * 2.0);
            let mut released = 0.0;
            let mut q = 0;
            loop {
                // Each quantum is its own event, so that it ends exactly on the quantum.
                let intent = Intent::Deploy {
                    cft: 0,
                    floor: 0.0,
                    amount: (q + 1) as f64 * quantum - released,
                };
                let step = lap.step(p, v, st, intent);
                if step.braking {
                    break;
                }
                released += step.flow.deployed;
                t += step.dt;
                (v, st, p) = (step.v, step.store, lap.next(p));
                if released >= (q + 1) as f64 * quantum * (1.0 - 1e-9) {
                    q += 1;
                    let gain = reference - (t + self.coast_time(p, v, apex));
                    out.push((
                        q,
                        gain,
                        Action::Deploy {
                            pick: Pick::Fixed(0),
                            start: s,
                            floor: 0.0,
                            amount: q as f64 * quantum,
                        },
                    ));
                    if q == QUANTA {
                        break;
                    }
                }
                if p == apex {
                    break;
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cache_keeps_the_newest_fingerprints_only() {
        let cache = Cache::default();
        let exits: ZoneExits = std::sync::Arc::new(vec![]);
        for f in 0..10u64 {
            cache.insert((f, (0, 1, 2, 3)), exits.clone());
            cache.insert((f, (4, 5, 6, 7)), exits.clone());
        }
        assert_eq!(cache.inputs(), vec![6, 7, 8, 9]);
        assert!(cache.get(&(5, (0, 1, 2, 3))).is_none());
        assert!(cache.get(&(9, (4, 5, 6, 7))).is_some());
        assert_eq!(cache.known.lock().unwrap().exits.len(), 2 * CACHED_INPUTS);
    }
}
