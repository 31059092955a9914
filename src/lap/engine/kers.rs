//! The KERS side of a lap zone (docs/lap.md §4): the flywheel, the CFT and the clutch of
//! docs/model.md §4, driven by the speed trace. The flywheel's rate and the slip loss come
//! from the event model's right-hand side ([`rates`]) and lock-up from its jump
//! ([`lockup_jump`]); the lap adds the rules' power cap in the slip phase as well as
//! locked, the braking demand of the trace (harvest) and the tyres' headroom (deploy).

mod plates;

use crate::lap::result::Binding;
use crate::model::dynamics::{lockup_jump, rates};
use crate::model::params::Params;
use crate::model::plant::{Braking, Direction, Formulation, Phase, Plant};

/// Substeps are at most this long, s: the control is held over each.
const MAX_SUBSTEP_S: f64 = 0.01;

/// An engagement proceeds once the vehicle-side plate is this close to its engaging
/// speed, as a share of the energy the power cap moves in a substep.
const PLATE_AT_SPEED: f64 = 1e-6;

/// What an attempt to close the clutch did.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Engagement {
    /// The clutch is closed (locked or slipping).
    Engaged,
    /// The CVT is still turning the vehicle-side plate to its engaging speed.
    Waiting,
    /// The event cannot start, and why.
    Refused(Binding),
}

/// The KERS of a lap: one plant per CFT ratio and direction, and the rules.
#[derive(Debug, Clone)]
pub(crate) struct Kers {
    charge: Vec<Plant>,
    discharge: Vec<Plant>,
    /// The rules' power at the driveline, W.
    pub cap: f64,
    /// Spin-down loss, W.
    pub spin_down: f64,
    /// The CFT ratios' indices from the smallest tau_k up.
    by_size: Vec<usize>,
    /// Stored energy of a full KERS, J: the flywheel at w_f,max with the plates together
    /// on the smallest ratio, so that a full KERS can still shift to every ratio (and
    /// keep its plates together as the car's speed changes). The top of the grid.
    pub full: f64,
}

/// The KERS's state between points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct KersState {
    /// Flywheel speed, rad/s.
    pub w_f: f64,
    /// CFT ratio the KERS-side plate runs on.
    pub cft: usize,
    /// Clutch phase.
    pub phase: Phase,
    /// CVT ratio held while slipping.
    pub tau: f64,
    /// Which way the clutch passes energy while engaged.
    pub dir: Direction,
    /// The vehicle-side plate's speed, rad/s: the KERS-side plate's while the plates turn
    /// together (locked, or idle within the CVT's range); apart, wherever the CVT has
    /// turned it within its reach, or with the wheels while slipping (docs/lap.md §4).
    pub w_vp: f64,
}

/// What the KERS does over a segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Command {
    /// Clutch open.
    Idle,
    /// Charge on `cft` up to `target` J stored, at most `demand` N m at the wheels.
    Harvest {
        cft: usize,
        target: f64,
        demand: f64,
    },
    /// Discharge on `cft` down to `floor` J stored, at most `amount` J more to the
    /// driveline and at most `headroom` N m at the wheels.
    Deploy {
        cft: usize,
        floor: f64,
        amount: f64,
        headroom: f64,
    },
}

impl Command {
    fn direction(&self) -> Option<Direction> {
        match self {
            Command::Idle => None,
            Command::Harvest { .. } => Some(Direction::Charge),
            Command::Deploy { .. } => Some(Direction::Discharge),
        }
    }

    fn cft(&self) -> Option<usize> {
        match *self {
            Command::Idle => None,
            Command::Harvest { cft, .. } | Command::Deploy { cft, .. } => Some(cft),
        }
    }
}

/// Energy terms of a segment, J, and what bound the KERS.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Flow {
    /// Energy taken from the driveline (harvest).
    pub taken: f64,
    /// Energy released to the driveline (deploy).
    pub deployed: f64,
    /// Slip loss.
    pub slip: f64,
    /// Energy the driveline put straight into the vehicle-side plate (the CVT turning it
    /// while the plates are apart, the wheels while the clutch slips) and into the KERS
    /// through a lock-up jump: the driveline's part of the stored energy besides the
    /// clutch's.
    pub plate_drive: f64,
    /// Energy the CFT's shifts move between the flywheel and the plates, counted both
    /// ways.
    pub shift_work: f64,
    /// Spin-down loss.
    pub spin: f64,
    /// Highest deploy torque at the wheels, N m.
    pub peak_torque: f64,
    /// Highest power at the driveline, W.
    pub peak_power: f64,
}

impl Flow {
    pub fn add(&mut self, o: &Flow) {
        self.taken += o.taken;
        self.deployed += o.deployed;
        self.slip += o.slip;
        self.plate_drive += o.plate_drive;
        self.shift_work += o.shift_work;
        self.spin += o.spin;
        self.peak_torque = self.peak_torque.max(o.peak_torque);
        self.peak_power = self.peak_power.max(o.peak_power);
    }
}

/// How a segment ended for the KERS.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Segment {
    pub state: KersState,
    pub flow: Flow,
    /// Set when the event ended in this segment, with why.
    pub ended: Option<Binding>,
    /// What limited the torque most recently while engaged.
    pub limit: Binding,
}

impl Kers {
    pub fn new(params: &Params, cap: f64, spin_down: f64) -> Kers {
        let plants = |dir| {
            (0..params.cft_ratios.len())
                .map(|j| {
                    Plant::new(params, dir, Formulation::Consistent, Braking::Blended, j, 1)
                        .expect("every CFT ratio of valid params makes a plant")
                })
                .collect::<Vec<_>>()
        };
        let charge = plants(Direction::Charge);
        let discharge = plants(Direction::Discharge);
        let mut by_size: Vec<usize> = (0..charge.len()).collect();
        by_size.sort_by(|&a, &b| charge[a].tau_k.total_cmp(&charge[b].tau_k));
        let mut k = Kers {
            charge,
            discharge,
            cap,
            spin_down,
            by_size,
            full: 0.0,
        };
        k.full = (0..k.ratios())
            .map(|j| 0.5 * k.j_together(j) * k.charge[j].wf_max.powi(2))
            .fold(f64::INFINITY, f64::min);
        k
    }

    /// The stored energy at which `s` is full, J: its flywheel at w_f,max, or [`Kers::full`]
    /// if less.
    fn full_of(&self, s: &KersState) -> f64 {
        let wf_max = self.charge[s.cft].wf_max;
        let at_max = if self.together(s) {
            0.5 * self.j_together(s.cft) * wf_max * wf_max
        } else {
            self.stored(&KersState { w_f: wf_max, ..*s })
        };
        at_max.min(self.full)
    }

    /// The CFT ratios' indices from the smallest up: the order every choice among ratios
    /// takes them in, so that ties do not depend on how the ratios were listed.
    pub fn by_size(&self) -> &[usize] {
        &self.by_size
    }

    pub fn ratios(&self) -> usize {
        self.charge.len()
    }

    pub fn tau_max(&self) -> f64 {
        self.charge[0].tau_max
    }

    /// T_a, the KERS torque limit at the wheels, N m.
    pub fn torque_limit(&self) -> f64 {
        self.charge[0].kers_torque
    }

    /// Stored energy, J: the flywheel and both clutch plates (docs/lap.md §4).
    pub fn stored(&self, s: &KersState) -> f64 {
        let j_c = self.charge[s.cft].j_c;
        0.5 * self.j_k(s.cft) * s.w_f * s.w_f + 0.5 * j_c * s.w_vp * s.w_vp
    }

    /// J_f + J_c tau_k², the flywheel with the KERS-side plate.
    fn j_k(&self, cft: usize) -> f64 {
        let p = &self.charge[cft];
        p.j_f + p.j_c * p.tau_k * p.tau_k
    }

    /// J_f + 2 J_c tau_k², the flywheel with both plates turning together.
    fn j_together(&self, cft: usize) -> f64 {
        self.charge[cft].inertias(Phase::Locked, self.tau_max()).1
    }

    /// The plates turn together: locked, or idle at the same speed.
    fn together(&self, s: &KersState) -> bool {
        let sync = self.charge[s.cft].tau_k * s.w_f;
        s.phase == Phase::Locked
            || (s.phase == Phase::Off && (s.w_vp - sync).abs() <= 1e-9 * sync.max(1.0))
    }

    /// The state on `cft` holding `stored` J with the plates together, whatever the
    /// CVT's range (see [`Kers::idle_at`]).
    fn state_with(&self, stored: f64, cft: usize) -> KersState {
        let w_f = (2.0 * stored.max(0.0) / self.j_together(cft)).sqrt();
        KersState {
            w_f,
            cft,
            phase: Phase::Off,
            tau: self.tau_max(),
            dir: Direction::Charge,
            w_vp: self.charge[cft].tau_k * w_f,
        }
    }

    /// Opens the clutch: the vehicle-side plate stays where it is, with the CVT.
    pub fn release(&self, s: &mut KersState) {
        s.phase = Phase::Off;
    }

    /// The KERS over a segment of `dt` s in which the wheel speed goes linearly from `w0`
    /// to `w1`, under `cmd`.
    pub fn segment(&self, state: KersState, cmd: Command, w0: f64, w1: f64, dt: f64) -> Segment {
        let mut s = state;
        let mut flow = Flow::default();
        let mut ended = None;
        let mut limit = Binding::Idle;
        if cmd.direction() != Some(s.dir) || cmd.cft() != Some(s.cft) {
            self.release(&mut s);
        }
        let n = (dt / MAX_SUBSTEP_S).ceil().max(1.0) as usize;
        let h = dt / n as f64;
        for k in 0..n {
            let (wa, wb) = (
                w0 + (w1 - w0) * k as f64 / n as f64,
                w0 + (w1 - w0) * (k + 1) as f64 / n as f64,
            );
            if cmd != Command::Idle && ended.is_none() && s.phase == Phase::Off {
                match self.engage(&mut s, &cmd, (wa, wb), h, &mut flow) {
                    Engagement::Engaged => {}
                    Engagement::Waiting => {
                        self.spin_down(&mut s, h, &mut flow);
                        continue;
                    }
                    Engagement::Refused(b) => ended = Some(b),
                }
            }
            if s.phase == Phase::Off || ended.is_some() {
                self.release(&mut s);
                self.spin_down(&mut s, h, &mut flow);
                self.follow_idle(&mut s, wb, h, &mut flow);
                continue;
            }
            // The amount left of a deployment after the substeps before.
            let left = match cmd {
                Command::Deploy {
                    cft,
                    floor,
                    amount,
                    headroom,
                } => Command::Deploy {
                    cft,
                    floor,
                    amount: amount - flow.deployed,
                    headroom,
                },
                c => c,
            };
            let (b, end) = self.substep(&mut s, &left, wa, wb, h, &mut flow);
            limit = b;
            if let Some(e) = end {
                ended = Some(e);
                self.release(&mut s);
            }
        }
        Segment {
            state: s,
            flow,
            ended,
            limit,
        }
    }

    fn spin_down(&self, s: &mut KersState, h: f64, flow: &mut Flow) {
        if self.spin_down <= 0.0 || s.w_f <= 0.0 {
            return;
        }
        let e = self.stored(s);
        let spare = if self.together(s) {
            e
        } else {
            0.5 * self.j_k(s.cft) * s.w_f * s.w_f
        };
        let lost = (self.spin_down * h).min(spare);
        *s = self.with_stored(s, e - lost);
        flow.spin += lost;
    }

    /// One substep of `h` s with the control held at its start.
    fn substep(
        &self,
        s: &mut KersState,
        cmd: &Command,
        wa: f64,
        wb: f64,
        h: f64,
        flow: &mut Flow,
    ) -> (Binding, Option<Binding>) {
        let p = match *cmd {
            Command::Harvest { cft, .. } => &self.charge[cft],
            Command::Deploy { cft, .. } => &self.discharge[cft],
            Command::Idle => unreachable!("an idle command never engages"),
        };
        let e0 = self.stored(s);
        match *cmd {
            Command::Harvest { target, .. } if e0 >= target.min(self.full_of(s)) => {
                return (Binding::Target, Some(Binding::Target));
            }
            Command::Deploy { floor, amount, .. } if e0 <= floor || amount <= 0.0 => {
                return (Binding::Target, Some(Binding::Target));
            }
            _ => {}
        }
        let (u, bound) = self.control(p, s, cmd, wa, wb);
        let (p_a, loss_a) = self.power(p, s, u, wa);
        let w_f0 = s.w_f;
        let ra = rates(p, s.phase, s.tau, wa, s.w_f, u);
        let mut mid = *s;
        mid.w_f = (s.w_f + h * ra.dw_f).max(0.0);
        let rb = rates(p, mid.phase, mid.tau, wb, mid.w_f, u);
        if s.phase == Phase::Locked {
            // Locked, the rate of the energy J_k w_f dw_f/dt (both plates with the
            // flywheel) is the (smooth) power, while dw_f/dt grows as the flywheel slows:
            // Heun's method on that energy.
            let j_l = p.inertias(Phase::Locked, s.tau).1;
            let e_l = 0.5 * j_l * s.w_f * s.w_f;
            let de = 0.5 * h * j_l * (s.w_f * ra.dw_f + mid.w_f * rb.dw_f);
            s.w_f = (2.0 * (e_l + de).max(0.0) / j_l).sqrt();
        } else {
            s.w_f = (s.w_f + 0.5 * h * (ra.dw_f + rb.dw_f)).max(0.0);
        }
        let (p_b, loss_b) = self.power(p, s, u, wb);
        let mut seg = Flow {
            slip: 0.5 * h * (loss_a + loss_b),
            peak_power: p_a.abs().max(p_b.abs()),
            ..Flow::default()
        };
        // The driveline's energy is the power's own integral, apart from the flywheel's
        // state, so that the lap's ledger checks the integration.
        let energy = 0.5 * h * (p_a + p_b);
        match p.direction {
            Direction::Charge => seg.taken = energy,
            Direction::Discharge => {
                seg.deployed = energy;
                seg.peak_torque = self.wheel_torque(p, s, u);
            }
        }
        if !self.lock_within(p, s, (wa, wb), w_f0, &mut seg) {
            self.engaged_plate(p, s, wb, &mut seg);
        }
        let end = self.end_of_step(p, s, cmd, wb, e0, &mut seg);
        self.spin_down(s, h, &mut seg);
        flow.add(&seg);
        (bound, end)
    }

    /// The vehicle-side plate at wheel speed `w` in the engaged phase of `s`: with the
    /// flywheel locked, with the wheels through the held CVT ratio slipping (the
    /// driveline's energy).
    fn engaged_plate(&self, p: &Plant, s: &mut KersState, w: f64, seg: &mut Flow) {
        match s.phase {
            Phase::Locked => s.w_vp = p.tau_k * s.w_f,
            Phase::Slip => {
                let w_vp = p.plate_speeds(w, s.w_f, s.tau).0;
                seg.plate_drive += 0.5 * p.j_c * (w_vp * w_vp - s.w_vp * s.w_vp);
                s.w_vp = w_vp;
            }
            Phase::Off => {}
        }
    }

    /// The power at the driveline (W, >= 0) and the slip loss rate (W) under `u`.
    fn power(&self, p: &Plant, s: &KersState, u: f64, w: f64) -> (f64, f64) {
        match s.phase {
            Phase::Slip => {
                let (w_cv, _) = p.plate_speeds(w, s.w_f, s.tau);
                let t_cl = p.k * u;
                (t_cl * w_cv, t_cl * p.slip(w, s.w_f, s.tau).max(0.0))
            }
            Phase::Locked => (u * w, 0.0),
            Phase::Off => (0.0, 0.0),
        }
    }

    fn wheel_torque(&self, p: &Plant, s: &KersState, u: f64) -> f64 {
        match s.phase {
            Phase::Slip => p.k * u / (p.tau_f * s.tau),
            Phase::Locked => u,
            Phase::Off => 0.0,
        }
    }

    /// The control (F_N slipping, T_kw locked) at the admissible maximum, and what
    /// bounds it.
    fn control(&self, p: &Plant, s: &KersState, cmd: &Command, w: f64, wb: f64) -> (f64, Binding) {
        // The power cap holds over the whole substep, where the wheel turns fastest.
        let w_cap = w.max(wb).max(1e-9);
        // The torque at the wheels the zone allows: the brakes' share (harvest), or the
        // tyres' headroom and T_a (deploy).
        let (wheel, wheel_limit) = match *cmd {
            Command::Harvest { demand, .. } => (demand, Binding::Tyres),
            Command::Deploy { headroom, .. } if headroom < p.kers_torque => {
                (headroom, Binding::Tyres)
            }
            Command::Deploy { .. } => (p.kers_torque, Binding::TorqueLimit),
            Command::Idle => (0.0, Binding::Idle),
        };
        let w = w.max(1e-9);
        let mut best = (wheel, wheel_limit);
        let mut take = |t: f64, b: Binding| {
            if t < best.0 {
                best = (t, b);
            }
        };
        match s.phase {
            Phase::Slip => {
                // At the wheels through the held CVT ratio; the power at the driveline is
                // the clutch torque times the vehicle-side plate speed.
                let r = p.tau_f * s.tau;
                take(p.k * p.f_max / r, Binding::ClutchCapacity);
                take(self.cap / w_cap, Binding::PowerCap);
                (best.0.max(0.0) * r / p.k, best.1)
            }
            Phase::Locked => {
                take(
                    p.locked_torque_capacity(p.tau_kin(w, s.w_f)),
                    Binding::ClutchCapacity,
                );
                take(self.cap / w_cap, Binding::PowerCap);
                (best.0.max(0.0), best.1)
            }
            Phase::Off => (0.0, Binding::Idle),
        }
    }

    /// Lock-up, the CVT's reach, the flywheel's limit and the command's target after a
    /// step; the step that crosses a target or the flywheel's limit is cut back to it.
    fn end_of_step(
        &self,
        p: &Plant,
        s: &mut KersState,
        cmd: &Command,
        w: f64,
        e0: f64,
        seg: &mut Flow,
    ) -> Option<Binding> {
        let e1 = self.stored(s);
        let cut = |s: &mut KersState, seg: &mut Flow, e_stop: f64| {
            let f = ((e_stop - e0) / (e1 - e0)).clamp(0.0, 1.0);
            *s = self.with_stored(s, e_stop);
            seg.taken *= f;
            seg.plate_drive *= f;
            seg.deployed *= f;
            seg.slip *= f;
        };
        match *cmd {
            Command::Harvest { target, .. } => {
                let full = self.full_of(s);
                let stop = target.min(full);
                if e1 >= stop {
                    cut(s, seg, stop);
                    return Some(if stop < full {
                        Binding::Target
                    } else {
                        Binding::FlywheelFull
                    });
                }
            }
            Command::Deploy { floor, amount, .. } => {
                if seg.deployed >= amount {
                    let f = (amount / seg.deployed).clamp(0.0, 1.0);
                    cut(s, seg, e0 + f * (e1 - e0));
                    return Some(Binding::EnergyRule);
                }
                if e1 <= floor {
                    cut(s, seg, floor);
                    return Some(Binding::Target);
                }
            }
            Command::Idle => {}
        }
        match s.phase {
            Phase::Slip if p.slip(w, s.w_f, s.tau) <= p.lock_band => {
                self.lock_up(p, s, w, seg);
                None
            }
            Phase::Locked => {
                let tau_kin = p.tau_kin(w, s.w_f);
                let out = match p.direction {
                    Direction::Charge => tau_kin <= p.tau_min,
                    Direction::Discharge => tau_kin >= p.tau_max,
                };
                out.then_some(Binding::CvtRange)
            }
            _ => None,
        }
    }

    /// Where the slip crosses zero inside a substep, the substep is cut back to the
    /// crossing and the plates lock there (the rest of the substep the clutch holds), so
    /// that lock-up happens at the plates' meeting, not a substep past it; `true` if so.
    fn lock_within(
        &self,
        p: &Plant,
        s: &mut KersState,
        (wa, wb): (f64, f64),
        w_f0: f64,
        seg: &mut Flow,
    ) -> bool {
        if s.phase != Phase::Slip {
            return false;
        }
        let (sa, sb) = (p.slip(wa, w_f0, s.tau), p.slip(wb, s.w_f, s.tau));
        if !(sa > 0.0 && sb < 0.0) {
            return false;
        }
        let f = sa / (sa - sb);
        let w = wa + f * (wb - wa);
        s.w_f = w_f0 + f * (s.w_f - w_f0);
        seg.taken *= f;
        seg.deployed *= f;
        seg.slip *= f;
        self.engaged_plate(p, s, w, seg);
        self.lock_up(p, s, w, seg);
        true
    }

    /// The jump that removes the residual slip (docs/model.md §4.1): its loss is slip
    /// loss; what it moves into the KERS beyond the vehicle-side plate's own energy
    /// comes from the car, the brakes or the engine holding the trace.
    fn lock_up(&self, p: &Plant, s: &mut KersState, w: f64, seg: &mut Flow) {
        let (w_w, w_f, loss) = lockup_jump(p, s.tau, w, s.w_f);
        s.w_f = w_f;
        s.w_vp = p.tau_k * w_f;
        s.phase = Phase::Locked;
        seg.slip += loss;
        // The car's share, from its own speed jump (the trace then holds its speed): the
        // ledger checks the jump's energy against the stored energy's.
        seg.plate_drive += 0.5 * p.j_veh * (w * w - w_w * w_w);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kers(spin_down: f64) -> Kers {
        Kers::new(&Params::default_preset(), 60e3, spin_down)
    }

    /// Wheel speed of a car at `v` m/s on the default preset's tyres, rad/s.
    fn wheel(v: f64) -> f64 {
        v / Params::default_preset().wheel_radius_m
    }

    /// What goes in equals what is stored, released and lost.
    fn imbalance(k: &Kers, before: &KersState, seg: &Segment) -> f64 {
        let f = &seg.flow;
        f.taken + f.plate_drive
            - (k.stored(&seg.state) - k.stored(before))
            - f.deployed
            - f.slip
            - f.spin
    }

    #[test]
    fn a_harvest_keeps_the_power_cap_and_its_ledger_from_slip_to_lock() {
        let k = kers(0.0);
        let s0 = k.state_with(0.05 * k.full, 2);
        let cmd = Command::Harvest {
            cft: 2,
            target: f64::INFINITY,
            demand: 5000.0,
        };
        // Braking from 300 km/h to 100 km/h in 2 s, the slip phase and past lock-up.
        let seg = k.segment(s0, cmd, wheel(83.3), wheel(27.8), 2.0);
        assert!(seg.flow.taken > 10e3, "harvested {} J", seg.flow.taken);
        assert!(
            seg.flow.peak_power <= 60e3 * (1.0 + 1e-9),
            "{}",
            seg.flow.peak_power
        );
        assert!(seg.flow.taken <= 60e3 * 2.0 * (1.0 + 1e-9));
        // To the locked phase's second-order step: about 1e-6 of the energy moved.
        let gap = imbalance(&k, &s0, &seg);
        assert!(
            gap.abs() < 1e-5 * seg.flow.taken,
            "imbalance {gap} J of {:?} ended {:?}",
            seg.flow,
            seg.ended
        );
    }

    #[test]
    fn a_deployment_stays_under_t_a_and_releases_no_more_than_asked() {
        let k = kers(0.0);
        let s0 = k.state_with(0.8 * k.full, 0);
        let cmd = Command::Deploy {
            cft: 0,
            floor: 0.0,
            amount: 50e3,
            headroom: f64::INFINITY,
        };
        let seg = k.segment(s0, cmd, wheel(30.0), wheel(60.0), 3.0);
        assert!(seg.flow.peak_torque <= k.torque_limit() * (1.0 + 1e-9));
        assert!(
            seg.flow.deployed <= 50e3 * (1.0 + 1e-9),
            "{}",
            seg.flow.deployed
        );
        assert!(seg.flow.deployed > 0.0);
        assert!(imbalance(&k, &s0, &seg).abs() < 1e-6 * seg.flow.deployed.max(1.0));
    }

    #[test]
    fn an_open_clutch_loses_only_the_spin_down_and_a_shift_keeps_the_energy() {
        let k = kers(1000.0);
        let s0 = k.state_with(0.5 * k.full, 4);
        let seg = k.segment(s0, Command::Idle, wheel(50.0), wheel(50.0), 1.5);
        assert!((seg.flow.spin - 1500.0).abs() < 1e-6);
        assert!((k.stored(&s0) - k.stored(&seg.state) - 1500.0).abs() < 1e-6);
        let s = seg.state;
        let e = k.stored(&s);
        let mut flow = Flow::default();
        let mut moved = s;
        k.shift_to(
            &mut moved,
            k.together_on(&s, 3, wheel(50.0)).expect("in range"),
            &mut flow,
        );
        assert!((k.stored(&moved) - e).abs() < 1e-9 * e);
        assert_eq!(flow.plate_drive, 0.0);
    }

    #[test]
    fn an_event_does_not_depend_on_the_ratio_the_kers_idled_on() {
        // What the optimiser's zone outcomes assume: a zone's event depends on the stored
        // energy, not on the ratio the plates turned on before it.
        let k = kers(0.0);
        for (frac, v) in [
            (0.05, 83.0),
            (0.05, 60.0),
            (0.3, 60.0),
            (0.6, 30.0),
            (0.9, 60.0),
        ] {
            for j in 0..8 {
                let harvest = Command::Harvest {
                    cft: j,
                    target: f64::INFINITY,
                    demand: 5000.0,
                };
                let deploy = Command::Deploy {
                    cft: j,
                    floor: 0.0,
                    amount: 1e9,
                    headroom: 1e9,
                };
                for c in [harvest, deploy] {
                    // Every ratio the plates can idle on at this speed.
                    let idle: Vec<usize> = (0..8)
                        .filter(|&i| {
                            let s0 = k.state_with(frac * k.full, i);
                            k.together_on(&s0, i, wheel(v)).is_some()
                        })
                        .collect();
                    assert!(idle.len() >= 2, "{frac} of full at {v} m/s: {idle:?}");
                    let after = |i| {
                        let s0 = k.state_with(frac * k.full, i);
                        let seg = k.segment(s0, c, wheel(v), wheel(v - 10.0), 0.5);
                        let f = seg.flow;
                        (
                            k.stored(&seg.state),
                            f.deployed,
                            f.taken,
                            f.plate_drive,
                            seg.ended,
                        )
                    };
                    let first = after(idle[0]);
                    for &i in idle.iter().skip(1) {
                        let o = after(i);
                        let close = |a: f64, b: f64| (a - b).abs() < 1e-6 * k.full;
                        assert!(
                            close(o.0, first.0)
                                && close(o.1, first.1)
                                && close(o.2, first.2)
                                && close(o.3, first.3)
                                && o.4 == first.4,
                            "{frac} of full at {v} m/s, ratio {j}, {c:?}: from ratio {i} {o:?}, \
                             from {} {first:?}",
                            idle[0]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn an_empty_flywheel_leaves_the_vehicle_side_plate_to_the_cvt_at_its_slowest() {
        let k = kers(0.0);
        let p = &k.charge[0];
        let lo = |v: f64| wheel(v) / (p.tau_f * p.tau_max);
        // Started at 30 m/s, the plate already turns within the CVT's reach.
        let s0 = k.idle_at(0.0, wheel(30.0));
        assert_eq!((s0.w_f, s0.w_vp), (0.0, lo(30.0)));
        let seg = k.segment(s0, Command::Idle, wheel(30.0), wheel(80.0), 3.0);
        // It turns at w_w / (tau_f tau_max) with the wheels: the driveline's energy.
        let want = 0.5 * p.j_c * (lo(80.0).powi(2) - lo(30.0).powi(2));
        assert!(
            (seg.flow.plate_drive - want).abs() < 1e-9 * want,
            "{} vs {want}",
            seg.flow.plate_drive
        );
        assert!((k.stored(&seg.state) - k.stored(&s0) - want).abs() < 1e-9 * want);
        assert!(seg.flow.peak_power <= 60e3);
    }

    #[test]
    fn the_order_the_cft_ratios_are_given_in_changes_nothing() {
        let mut params = Params::default_preset();
        let k = Kers::new(&params, 60e3, 0.0);
        params.cft_ratios.reverse();
        let r = Kers::new(&params, 60e3, 0.0);
        let run = |k: &Kers| {
            let s0 = k.idle_at(0.5 * k.full, wheel(70.0));
            let seg = k.segment(s0, Command::Idle, wheel(70.0), wheel(15.0), 3.0);
            (
                k.charge[seg.state.cft].tau_k,
                k.stored(&seg.state),
                seg.flow.shift_work,
            )
        };
        assert_eq!(run(&k), run(&r));
    }

    #[test]
    fn a_slipping_engagement_waits_for_the_cvt_to_turn_the_plate_within_the_cap() {
        let k = kers(0.0);
        let p = &k.discharge[7];
        let s0 = k.state_with(0.8 * k.full, 0);
        let w = wheel(30.0);
        // On ratio 7 at 30 m/s the flywheel's plate turns far faster than the CVT's reach:
        // the clutch slips with the CVT at tau_min, the vehicle-side plate first brought
        // from the plates' idle speed on ratio 0 to w_w / (tau_f tau_min).
        assert!(p.tau_kin(w, s0.w_f) < p.tau_min);
        assert!(k.together_on(&s0, 0, w).is_some());
        let cmd = Command::Deploy {
            cft: 7,
            floor: 0.0,
            amount: 1e9,
            headroom: 1e9,
        };
        let seg = k.segment(s0, cmd, w, w, 0.2);
        let hi = w / (p.tau_f * p.tau_min);
        let want = 0.5 * p.j_c * (hi * hi - s0.w_vp * s0.w_vp);
        assert!(
            want > 2.0 * 60e3 * MAX_SUBSTEP_S,
            "the move takes more than one substep"
        );
        assert!(
            (seg.flow.plate_drive - want).abs() < 1e-9 * want,
            "{} vs {want}",
            seg.flow.plate_drive
        );
        assert!(
            seg.flow.peak_power <= 60e3 * (1.0 + 1e-9),
            "{}",
            seg.flow.peak_power
        );
        assert_eq!(seg.state.phase, Phase::Slip);
        // The clutch closed only once the plate was there: it deployed for at most the
        // time left, at the cap.
        let waited = want / 60e3;
        assert!(
            seg.flow.deployed > 0.0 && seg.flow.deployed <= 60e3 * (0.2 - waited) * (1.0 + 1e-9)
        );
    }

    #[test]
    fn idle_plates_stay_together_and_shift_down_as_the_car_slows() {
        let k = kers(0.0);
        let s0 = k.state_with(0.5 * k.full, 4);
        let still = k.segment(s0, Command::Idle, wheel(70.0), wheel(70.0), 1.0);
        assert_eq!(still.state, s0);
        assert_eq!(still.flow, Flow::default());
        let slowed = k.segment(s0, Command::Idle, wheel(70.0), wheel(15.0), 3.0);
        let s1 = slowed.state;
        assert!(s1.cft < 4, "on ratio {}", s1.cft);
        assert!(k.together(&s1));
        assert!((k.stored(&s1) - k.stored(&s0)).abs() < 1e-9 * k.stored(&s0));
        assert_eq!(slowed.flow.plate_drive, 0.0);
        assert!(slowed.flow.shift_work > 0.0);
    }
}
