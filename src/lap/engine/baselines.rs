//! The rule-based strategies (docs/lap.md §5): harvest as much as the rules and the
//! flywheel allow in every braking zone on the ratio with the least slip loss for the
//! zone's entry state, and deploy at full power in an order of the acceleration zones
//! until the lap's energy is used.

use crate::lap::engine::march::{Intent, Lap, Store};
use crate::lap::engine::plan::{trial, Action, Pick, Plan};
use crate::lap::engine::zones::Zone;
use crate::lap::result::ZoneKind;
use crate::lap::settings::Strategy;

/// The plan of baseline `strategy` on `zones`, with the speeds `v` of the profile.
pub(crate) fn plan(lap: &Lap, zones: &[Zone], v: &[f64], strategy: Strategy) -> Plan {
    let harvest = Action::Harvest {
        pick: Pick::LeastLoss,
        target: f64::INFINITY,
    };
    let deploy = |amount: f64, zone: &Zone| Action::Deploy {
        pick: Pick::LeastLoss,
        start: zone.first,
        floor: 0.0,
        amount,
    };
    let accel: Vec<usize> = (0..zones.len())
        .filter(|&z| zones[z].kind == ZoneKind::Acceleration)
        .collect();
    let mut actions: Vec<Action> = zones
        .iter()
        .map(|z| match z.kind {
            ZoneKind::Braking => harvest,
            ZoneKind::Acceleration => Action::Idle,
        })
        .collect();
    match strategy {
        Strategy::None => {
            return Plan::new(zones.to_vec(), vec![Action::Idle; zones.len()], lap.n())
        }
        Strategy::Fcfb => {
            for &z in &accel {
                actions[z] = deploy(f64::INFINITY, &zones[z]);
            }
        }
        Strategy::Lbp | Strategy::Ls => {
            let mut order = accel.clone();
            let key = |z: usize| match strategy {
                // Longest first: the zone's duration without the KERS, negated.
                Strategy::Lbp => -zone_time(lap, &zones[z], v),
                _ => (zones[z].first..=zones[z].last)
                    .map(|p| v[p])
                    .fold(f64::INFINITY, f64::min),
            };
            order.sort_by(|&a, &b| key(a).total_cmp(&key(b)).then(a.cmp(&b)));
            let mut left = lap.rule;
            for z in order {
                let take = capacity(lap, &zones[z], v[zones[z].first]).min(left);
                if take > 0.0 {
                    actions[z] = deploy(take, &zones[z]);
                    left -= take;
                }
            }
        }
        Strategy::Ideal | Strategy::Optimal => unreachable!("not a baseline"),
    }
    Plan::new(zones.to_vec(), actions, lap.n())
}

fn zone_time(lap: &Lap, zone: &Zone, v: &[f64]) -> f64 {
    (zone.first..=zone.last)
        .map(|p| 2.0 * lap.track.ds()[p] / (v[p] + v[lap.next(p) % v.len()]))
        .sum()
}

/// What a full-power deployment from a full flywheel releases over the zone, J (the
/// best ratio's).
fn capacity(lap: &Lap, zone: &Zone, v: f64) -> f64 {
    lap.kers
        .by_size()
        .iter()
        .map(|&j| {
            let w = v / lap.car.wheel_radius();
            let full = Store::Flywheel(lap.kers.idle_at(lap.kers.full, w));
            let intent = Intent::Deploy {
                cft: j,
                floor: 0.0,
                amount: lap.rule,
            };
            trial(lap, zone.first, zone.last, v, full, intent).deployed
        })
        .fold(0.0, f64::max)
}
