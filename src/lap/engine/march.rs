//! The lap marched point by point with the KERS (docs/lap.md §4): the forward pass of the
//! speed profile with the KERS's drive added where it deploys, the braking curve where the
//! car brakes (the brakes blend, so harvest leaves the trace as it is), and the KERS side
//! over every segment.

use crate::lap::car::LapCar;
use crate::lap::engine::kers::{Command, Flow, Kers, KersState};
use crate::lap::qss::{drive_step, Envelope};
use crate::lap::result::Binding;
use crate::lap::track::Track;

/// The energy store the lap drives: the flywheel, or the lossless source of `ideal`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Store {
    /// The KERS of docs/model.md.
    Flywheel(KersState),
    /// A lossless store of this many J, limited only by the rules' power.
    Ideal(f64),
}

/// What the store does over one segment, before the zone's limits are known.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Intent {
    /// Nothing: the clutch opens.
    Idle,
    /// Harvest on `cft` (ignored by the lossless store) up to `target` J stored.
    Harvest { cft: usize, target: f64 },
    /// Deploy on `cft` down to `floor` J stored, at most `amount` J more.
    Deploy { cft: usize, floor: f64, amount: f64 },
}

/// One segment marched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Step {
    /// Speed at the segment's end, m/s.
    pub v: f64,
    /// The car brakes over the segment.
    pub braking: bool,
    /// The store after the segment.
    pub store: Store,
    /// Energy terms.
    pub flow: Flow,
    /// The event ended here, and why.
    pub ended: Option<Binding>,
    /// What limited the KERS's torque.
    pub limit: Binding,
    /// Duration, s.
    pub dt: f64,
    /// Gear over the segment.
    pub gear: usize,
}

/// The lap's fixed parts, shared by every march.
pub(crate) struct Lap<'a> {
    pub car: &'a LapCar,
    pub track: &'a Track,
    pub env: &'a Envelope,
    pub kers: &'a Kers,
    /// The rules' energy released per lap, J.
    pub rule: f64,
}

impl Lap<'_> {
    pub fn n(&self) -> usize {
        self.track.len()
    }

    pub fn next(&self, i: usize) -> usize {
        (i + 1) % self.n()
    }

    /// The stored energy of `store`, J.
    pub fn stored(&self, store: &Store) -> f64 {
        match store {
            Store::Flywheel(s) => self.kers.stored(s),
            Store::Ideal(e) => *e,
        }
    }

    /// The speed at the next point without the KERS, and whether the car brakes there.
    pub fn coast(&self, i: usize, v: f64) -> (f64, bool) {
        let j = self.next(i);
        let k = self.track.kappa();
        // Above the engine's top speed (the KERS pushed it there) only the corner caps
        // the car, which drag then slows.
        let cap = if v > self.env.vmax[j] {
            self.env.corner_cap[j]
        } else {
            self.env.vmax[j]
        };
        let free = drive_step(self.car, v, self.track.ds()[i], k[i], k[j], cap);
        if self.env.bwd[j] < free {
            (self.env.bwd[j], true)
        } else {
            (free, false)
        }
    }

    /// The segment from point `i` at speed `v` with `intent` for the store.
    pub fn step(&self, i: usize, v: f64, store: Store, intent: Intent) -> Step {
        self.step_from(i, v, self.coast(i, v), store, intent)
    }

    /// [`Lap::step`] with the segment's [`Lap::coast`] already known.
    pub fn step_from(
        &self,
        i: usize,
        v: f64,
        (free, braking): (f64, bool),
        store: Store,
        intent: Intent,
    ) -> Step {
        let j = self.next(i);
        let ds = self.track.ds()[i];
        let intent = match (intent, braking) {
            (Intent::Harvest { .. }, false) | (Intent::Deploy { .. }, true) => Intent::Idle,
            (x, _) => x,
        };
        let grip = self.car.grip_x(v, self.track.kappa()[i]);
        let (gear, headroom) = if braking {
            (self.car.lowest_gear(0.5 * (v + free)), 0.0)
        } else {
            self.car.drive_gear_and_headroom(v, grip)
        };
        if braking {
            // The brakes' share is what a harvest may take; the trace stays as it is.
            let wheel = self.brake_demand(i, v, free, gear);
            let (store, flow, ended, limit) = self.store_step(store, intent, v, free, ds, wheel);
            return Step {
                v: free,
                braking,
                store,
                flow,
                ended,
                limit,
                dt: 2.0 * ds / (v + free),
                gear,
            };
        }
        // Driving: the KERS's energy over the segment, less what the driveline gives the
        // vehicle-side plate, goes into the car's kinetic energy with its wheels and
        // engine (M_eff), at most to the corner's and the braking curve's limits; a
        // second pass settles the segment's duration. (Braking, the brakes take up the
        // plate's share.)
        let headroom = headroom * self.car.wheel_radius();
        let m_eff = self.car.effective_mass(gear);
        let cap = self.env.corner_cap[j].min(self.env.bwd[j]);
        let first = self.store_step(store, intent, v, free, ds, headroom);
        let gained = first.1.deployed - first.1.plate_drive;
        let (v1, out) = if gained == 0.0 {
            // Idle with the plates together: the car drives as without the KERS.
            (free, first)
        } else {
            let v1 = (free * free + 2.0 * gained / m_eff)
                .max(0.0)
                .sqrt()
                .min(cap);
            (v1, self.store_step(store, intent, v, v1, ds, headroom))
        };
        Step {
            v: v1,
            braking,
            store: out.0,
            flow: out.1,
            ended: out.2,
            limit: out.3,
            dt: 2.0 * ds / (v + v1),
            gear,
        }
    }

    /// The brakes' torque at the wheels over a braking segment, N m (0 driving).
    fn brake_demand(&self, i: usize, v0: f64, v1: f64, gear: usize) -> f64 {
        let j = self.next(i);
        let k = 0.5 * (self.track.kappa()[i] + self.track.kappa()[j]);
        self.car.brake_torque(0.5 * (v0 + v1), k, gear)
    }

    /// The store over a segment from `v0` to `v1`; `wheel` is the torque at the wheels
    /// the zone allows (the brakes' share, or the tyres' headroom).
    fn store_step(
        &self,
        store: Store,
        intent: Intent,
        v0: f64,
        v1: f64,
        ds: f64,
        wheel: f64,
    ) -> (Store, Flow, Option<Binding>, Binding) {
        let r = self.car.wheel_radius();
        let dt = 2.0 * ds / (v0 + v1);
        match store {
            Store::Flywheel(s) => {
                let cmd = match intent {
                    Intent::Idle => Command::Idle,
                    Intent::Harvest { cft, target } => Command::Harvest {
                        cft,
                        target,
                        demand: wheel,
                    },
                    Intent::Deploy { cft, floor, amount } => Command::Deploy {
                        cft,
                        floor,
                        amount,
                        headroom: wheel,
                    },
                };
                let seg = self.kers.segment(s, cmd, v0 / r, v1 / r, dt);
                (Store::Flywheel(seg.state), seg.flow, seg.ended, seg.limit)
            }
            Store::Ideal(e) => self.ideal_step(e, intent, v0, v1, dt, wheel),
        }
    }

    /// The lossless source: the rules' power, the brakes' share or the tyres' headroom,
    /// whichever is lower, and nothing else.
    fn ideal_step(
        &self,
        e: f64,
        intent: Intent,
        v0: f64,
        v1: f64,
        dt: f64,
        wheel: f64,
    ) -> (Store, Flow, Option<Binding>, Binding) {
        let w = 0.5 * (v0 + v1) / self.car.wheel_radius();
        let (p, limit) = if wheel * w < self.kers.cap {
            (wheel * w, Binding::Tyres)
        } else {
            (self.kers.cap, Binding::PowerCap)
        };
        let mut flow = Flow {
            peak_power: p,
            ..Flow::default()
        };
        match intent {
            Intent::Idle => (Store::Ideal(e), Flow::default(), None, Binding::Idle),
            Intent::Harvest { target, .. } => {
                let take = (p * dt).min((target - e).max(0.0));
                flow.taken = take;
                let ended = (e + take >= target).then_some(Binding::Target);
                (Store::Ideal(e + take), flow, ended, limit)
            }
            Intent::Deploy { floor, amount, .. } => {
                let give = (p * dt).min(amount).min((e - floor).max(0.0));
                flow.deployed = give;
                let ended = if give >= amount {
                    Some(Binding::EnergyRule)
                } else if e - give <= floor {
                    Some(Binding::Target)
                } else {
                    None
                };
                (Store::Ideal(e - give), flow, ended, limit)
            }
        }
    }
}
