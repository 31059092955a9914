//! A strategy's decisions zone by zone, and the lap re-simulated under them.

use crate::lap::engine::kers::Flow;
use crate::lap::engine::march::{Intent, Lap, Step, Store};
use crate::lap::engine::zones::Zone;
use crate::lap::result::{Binding, ZoneKind};

/// How an event picks its CFT ratio.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Pick {
    /// This ratio.
    Fixed(usize),
    /// The baselines' rule: the least slip loss per joule for the zone's entry state.
    LeastLoss,
}

/// What a strategy does in one zone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Action {
    Idle,
    Harvest {
        pick: Pick,
        target: f64,
    },
    Deploy {
        pick: Pick,
        start: usize,
        floor: f64,
        amount: f64,
    },
}

/// A strategy's decisions on the zones of the profile it was planned on.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Plan {
    pub zones: Vec<Zone>,
    pub actions: Vec<Action>,
    /// For every point, the braking zone a braking segment from it belongs to.
    harvest_zone: Vec<usize>,
    /// For every point, the acceleration zone a driving segment from it belongs to.
    deploy_zone: Vec<usize>,
}

impl Plan {
    pub fn new(zones: Vec<Zone>, actions: Vec<Action>, n: usize) -> Plan {
        let mut harvest_zone = vec![usize::MAX; n];
        let mut deploy_zone = vec![usize::MAX; n];
        let of = crate::lap::engine::zones::zone_of_points(&zones, n);
        let find = |i: usize, kind: ZoneKind, dir: isize| -> usize {
            let mut p = i;
            for _ in 0..n {
                if zones[of[p]].kind == kind {
                    return of[p];
                }
                p = (p as isize + dir).rem_euclid(n as isize) as usize;
            }
            usize::MAX
        };
        for i in 0..n {
            harvest_zone[i] = find(i, ZoneKind::Braking, 1);
            deploy_zone[i] = find(i, ZoneKind::Acceleration, -1);
        }
        Plan {
            zones,
            actions,
            harvest_zone,
            deploy_zone,
        }
    }
}

/// One zone's event as the re-simulated lap ran it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Event {
    /// The plan's zone.
    pub zone: usize,
    /// The ratio it ran on.
    pub cft: Option<usize>,
    /// How it ended (or what limited it last).
    pub binding: Binding,
}

/// The lap re-simulated under a plan.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Marched {
    /// Speed at every point, m/s (point n = point 0 at the lap's end).
    pub v: Vec<f64>,
    /// The store at every point (and at the lap's end).
    pub store: Vec<Store>,
    /// Every segment.
    pub steps: Vec<Step>,
    /// For every segment, the plan's zone whose event it ran (usize::MAX idle).
    pub event_of: Vec<usize>,
    /// The events, by plan zone.
    pub events: Vec<Option<Event>>,
    pub time: f64,
    pub flow: Flow,
}

/// The state of the event of the zone being driven.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Live {
    None,
    Running(usize, Intent),
    Ended(usize),
}

/// Marches one lap from the line at speed `v0` with `store`, under `plan`.
pub(crate) fn march(lap: &Lap, plan: &Plan, v0: f64, store: Store) -> Marched {
    let n = lap.n();
    let mut m = Marched {
        v: Vec::with_capacity(n + 1),
        store: Vec::with_capacity(n + 1),
        steps: Vec::with_capacity(n),
        event_of: Vec::with_capacity(n),
        events: vec![None; plan.zones.len()],
        time: 0.0,
        flow: Flow::default(),
    };
    let (mut v, mut st) = (v0, store);
    let mut events = Events {
        live: Live::None,
        released: 0.0,
        event_released: 0.0,
    };
    for i in 0..n {
        m.v.push(v);
        m.store.push(st);
        let coast = lap.coast(i, v);
        let z = if coast.1 {
            plan.harvest_zone[i]
        } else {
            plan.deploy_zone[i]
        };
        let intent = events.intent(lap, plan, &mut m.events, (z, i, v), &st);
        let step = lap.step_from(i, v, coast, st, intent);
        events.after(&step, intent, z, &mut m.events);
        m.event_of.push(if intent == Intent::Idle {
            usize::MAX
        } else {
            z
        });
        m.time += step.dt;
        m.flow.add(&step.flow);
        v = step.v;
        st = step.store;
        m.steps.push(step);
    }
    m.v.push(v);
    m.store.push(st);
    m
}

/// The zone events of a lap being marched.
struct Events {
    live: Live,
    /// Energy released so far in the lap, J.
    released: f64,
    /// Energy released so far by the running event, J.
    event_released: f64,
}

impl Events {
    /// What the KERS does at point `i` of zone `z` at speed `v`: the running event goes
    /// on, an ended one stays idle, and a zone not yet run starts its event.
    fn intent(
        &mut self,
        lap: &Lap,
        plan: &Plan,
        events: &mut [Option<Event>],
        (z, i, v): (usize, usize, f64),
        st: &Store,
    ) -> Intent {
        match self.live {
            Live::Running(lz, intent) if lz == z => less(intent, self.event_released),
            Live::Ended(lz) if lz == z => Intent::Idle,
            // A zone's event runs once a lap: a zone the lap comes back to after another
            // (its braking moved) stays idle.
            _ if events.get(z).is_some_and(|e| e.is_some()) => {
                self.live = Live::None;
                Intent::Idle
            }
            _ => match start_event(lap, plan, z, i, v, st, lap.rule - self.released) {
                Some((intent, cft)) => {
                    events[z] = Some(Event {
                        zone: z,
                        cft,
                        binding: Binding::ZoneEnd,
                    });
                    self.live = Live::Running(z, intent);
                    self.event_released = 0.0;
                    intent
                }
                None => {
                    self.live = Live::None;
                    Intent::Idle
                }
            },
        }
    }

    /// Books `step`, taken under `intent` in zone `z`: its release, and why its event
    /// ended.
    fn after(&mut self, step: &Step, intent: Intent, z: usize, events: &mut [Option<Event>]) {
        if intent != Intent::Idle {
            if let (Some(e), Some(b)) = (events[z].as_mut(), step.ended) {
                e.binding = b;
            }
            if step.ended.is_some() {
                self.live = Live::Ended(z);
            }
        }
        self.released += step.flow.deployed;
        self.event_released += step.flow.deployed;
    }
}

/// A deployment's intent with `released` J of its amount used.
fn less(intent: Intent, released: f64) -> Intent {
    match intent {
        Intent::Deploy { cft, floor, amount } => Intent::Deploy {
            cft,
            floor,
            amount: amount - released,
        },
        x => x,
    }
}

/// The intent of zone `z`'s event when the car enters it at point `i`, and its ratio;
/// `None` where the plan leaves the zone idle or the deployment starts later.
fn start_event(
    lap: &Lap,
    plan: &Plan,
    z: usize,
    i: usize,
    v: f64,
    store: &Store,
    allowed: f64,
) -> Option<(Intent, Option<usize>)> {
    let action = *plan.actions.get(z)?;
    let ideal = matches!(store, Store::Ideal(_));
    let ratio = |pick: Pick, intent: &dyn Fn(usize) -> Intent| match pick {
        Pick::Fixed(j) => j,
        Pick::LeastLoss => least_loss(lap, plan, z, i, v, store, intent),
    };
    match action {
        Action::Idle => None,
        Action::Harvest { pick, target } => {
            let make = |cft| Intent::Harvest { cft, target };
            let cft = if ideal { 0 } else { ratio(pick, &make) };
            Some((make(cft), (!ideal).then_some(cft)))
        }
        Action::Deploy {
            pick,
            start,
            floor,
            amount,
        } => {
            if (i < start && plan.zones[z].first <= i) || allowed <= 0.0 {
                return None;
            }
            let amount = amount.min(allowed);
            let make = |cft| Intent::Deploy { cft, floor, amount };
            let cft = if ideal { 0 } else { ratio(pick, &make) };
            Some((make(cft), (!ideal).then_some(cft)))
        }
    }
}

/// The ratio whose event over the zone, from this state, loses the least to slip per
/// joule it moves (ties to the one that moves more): the baselines' rule.
fn least_loss(
    lap: &Lap,
    plan: &Plan,
    z: usize,
    i: usize,
    v: f64,
    store: &Store,
    intent: &dyn Fn(usize) -> Intent,
) -> usize {
    let last = plan.zones[z].last;
    let mut best = (f64::INFINITY, 0.0, lap.kers.by_size()[0]);
    for &j in lap.kers.by_size() {
        let flow = trial(lap, i, last, v, *store, intent(j));
        let moved = flow.taken + flow.deployed;
        if moved <= 0.0 {
            continue;
        }
        // Per-mille steps so that ratios that differ only by rounding tie.
        let rate = (flow.slip / moved * 1e3).round();
        if rate < best.0 || (rate == best.0 && moved > best.1) {
            best = (rate, moved, j);
        }
    }
    best.2
}

/// One event from point `i` to `last` (or its end) from this state.
pub(crate) fn trial(
    lap: &Lap,
    i: usize,
    last: usize,
    v: f64,
    store: Store,
    intent: Intent,
) -> Flow {
    let (mut v, mut st, mut p) = (v, store, i);
    let mut flow = Flow::default();
    loop {
        let step = lap.step(p, v, st, less(intent, flow.deployed));
        flow.add(&step.flow);
        if step.ended.is_some() || p == last {
            return flow;
        }
        v = step.v;
        st = step.store;
        p = lap.next(p);
    }
}
