//! The KERS side of a lap zone (docs/lap.md §4): the flywheel, the CFT and the clutch of
//! docs/model.md §4, driven by the speed trace. The flywheel's rate and the slip loss come
//! from the event model's right-hand side ([`rates`]) and lock-up from its jump
//! ([`lockup_jump`]); the lap adds the rules' power cap in the slip phase as well as
//! locked, the braking demand of the trace (harvest) and the tyres' headroom (deploy).

use crate::lap::result::Binding;
use crate::model::dynamics::{lockup_jump, rates};
use crate::model::params::Params;
use crate::model::plant::{Braking, Direction, Formulation, Phase, Plant};

/// Substeps are at most this long, s: the control is held over each.
const MAX_SUBSTEP_S: f64 = 0.01;

/// The KERS of a lap: one plant per CFT ratio and direction, and the rules.
#[derive(Debug, Clone)]
pub(crate) struct Kers {
    charge: Vec<Plant>,
    discharge: Vec<Plant>,
    /// The rules' power at the driveline, W.
    pub cap: f64,
    /// Spin-down loss, W.
    pub spin_down: f64,
    /// Stored energy of a full flywheel on the smallest ratio, J: the top of the grid.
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
    /// Energy the KERS path put into the vehicle-side plate while locked, less what
    /// lock-up jumps brought to the KERS side.
    pub plate: f64,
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
        self.plate += o.plate;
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
        let p0 = &charge[0];
        let full = 0.5 * p0.inertias(Phase::Off, p0.tau_max).1 * p0.wf_max * p0.wf_max;
        Kers {
            charge,
            discharge,
            cap,
            spin_down,
            full,
        }
    }

    /// Stored energy of a full flywheel on ratio `cft`, J.
    pub fn full_on(&self, cft: usize) -> f64 {
        let p = &self.charge[cft];
        0.5 * p.inertias(Phase::Off, p.tau_max).1 * p.wf_max * p.wf_max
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

    /// Stored energy, J: the flywheel and the KERS-side plate, whatever the clutch does
    /// (the vehicle-side plate belongs to the driveline, locked or not).
    pub fn stored(&self, s: &KersState) -> f64 {
        0.5 * self.j_k(s) * s.w_f * s.w_f
    }

    /// J_f + J_c tau_k², the flywheel with the KERS-side plate.
    fn j_k(&self, s: &KersState) -> f64 {
        self.charge[s.cft].inertias(Phase::Off, s.tau).1
    }

    /// The vehicle-side plate's energy while locked (spinning with the flywheel), J.
    fn locked_plate(&self, s: &KersState) -> f64 {
        let p = &self.charge[s.cft];
        0.5 * p.j_c * (p.tau_k * s.w_f).powi(2)
    }

    /// The clutch-open state on `cft` holding `stored` J.
    pub fn state_with(&self, stored: f64, cft: usize) -> KersState {
        let mut s = KersState {
            w_f: 0.0,
            cft,
            phase: Phase::Off,
            tau: self.tau_max(),
            dir: Direction::Charge,
        };
        s.w_f = (2.0 * stored.max(0.0) / self.j_k(&s)).sqrt();
        s
    }

    /// Opens the clutch: the vehicle-side plate leaves with the driveline.
    pub fn release(&self, s: &mut KersState) {
        if s.phase == Phase::Off {
            return;
        }
        s.phase = Phase::Off;
    }

    /// Moves the open KERS to ratio `cft`, its stored energy kept (the CFT's own shift
    /// losses are left out, docs/lap.md §4).
    fn shift(&self, s: &mut KersState, cft: usize) {
        if s.cft != cft {
            let e = self.stored(s);
            *s = self.state_with(e, cft);
        }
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
        if cmd != Command::Idle && s.phase == Phase::Off {
            ended = self.engage(&mut s, &cmd, w0);
        }
        let n = (dt / MAX_SUBSTEP_S).ceil().max(1.0) as usize;
        let h = dt / n as f64;
        for k in 0..n {
            let (wa, wb) = (
                w0 + (w1 - w0) * k as f64 / n as f64,
                w0 + (w1 - w0) * (k + 1) as f64 / n as f64,
            );
            if s.phase == Phase::Off || ended.is_some() {
                self.spin_down(&mut s, h, &mut flow);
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
        let lost = (self.spin_down * h).min(e);
        s.w_f = (2.0 * (e - lost) / self.j_k(s)).sqrt();
        flow.spin += lost;
    }

    /// Closes the clutch for `cmd` at wheel speed `w`: straight into lock where tau_kin
    /// lies in the CVT's range, else slipping at the range's end; `Some` where the
    /// flywheel cannot be reached on this ratio.
    fn engage(&self, s: &mut KersState, cmd: &Command, w: f64) -> Option<Binding> {
        let (cft, p) = match *cmd {
            Command::Harvest { cft, .. } => (cft, &self.charge[cft]),
            Command::Deploy { cft, .. } => (cft, &self.discharge[cft]),
            Command::Idle => return None,
        };
        // A smaller ratio puts the KERS-side plate's energy into the flywheel, which must
        // stay within w_f,max.
        if self.stored(s) > self.full_on(cft) * (1.0 + 1e-12) {
            return Some(Binding::FlywheelFull);
        }
        self.shift(s, cft);
        s.dir = p.direction;
        let tau_kin = p.tau_kin(w, s.w_f);
        if (p.tau_min..=p.tau_max).contains(&tau_kin) {
            // The CVT at tau_kin: the plates already turn together.
            s.phase = Phase::Locked;
            return None;
        }
        let slips = match p.direction {
            Direction::Charge => tau_kin > p.tau_max,
            Direction::Discharge => tau_kin < p.tau_min,
        };
        if slips {
            s.phase = Phase::Slip;
            s.tau = p.slip_ratio();
            None
        } else {
            Some(Binding::CvtRange)
        }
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
            Command::Harvest { target, .. } if e0 >= target.min(self.full_on(s.cft)) => {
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
        let plate0 = self.locked_plate(s);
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
            // Locked, the KERS path also spins the vehicle-side plate up or down.
            plate: if s.phase == Phase::Locked {
                self.locked_plate(s) - plate0
            } else {
                0.0
            },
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
        self.lock_within(p, s, (wa, wb), w_f0, &mut seg);
        let end = self.end_of_step(p, s, cmd, wb, e0, &mut seg);
        self.spin_down(s, h, &mut seg);
        flow.add(&seg);
        (bound, end)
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
        let j_k = self.j_k(s);
        let cut = |s: &mut KersState, seg: &mut Flow, e_stop: f64| {
            let f = ((e_stop - e0) / (e1 - e0)).clamp(0.0, 1.0);
            s.w_f = (2.0 * e_stop.max(0.0) / j_k).sqrt();
            seg.taken *= f;
            seg.plate *= f;
            seg.deployed *= f;
            seg.slip *= f;
        };
        match *cmd {
            Command::Harvest { target, .. } => {
                let full = 0.5 * self.j_k(s) * p.wf_max * p.wf_max;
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
    /// that lock-up happens at the plates' meeting, not a substep past it.
    fn lock_within(
        &self,
        p: &Plant,
        s: &mut KersState,
        (wa, wb): (f64, f64),
        w_f0: f64,
        seg: &mut Flow,
    ) {
        if s.phase != Phase::Slip {
            return;
        }
        let (sa, sb) = (p.slip(wa, w_f0, s.tau), p.slip(wb, s.w_f, s.tau));
        if !(sa > 0.0 && sb < 0.0) {
            return;
        }
        let f = sa / (sa - sb);
        s.w_f = w_f0 + f * (s.w_f - w_f0);
        seg.taken *= f;
        seg.deployed *= f;
        seg.slip *= f;
        self.lock_up(p, s, wa + f * (wb - wa), seg);
    }

    /// The jump that removes the residual slip (docs/model.md §4.1): its loss is slip
    /// loss; the vehicle side's share comes through the plate, the brakes or the engine
    /// holding the trace.
    fn lock_up(&self, p: &Plant, s: &mut KersState, w: f64, seg: &mut Flow) {
        let before = self.stored(s);
        let (_, w_f, loss) = lockup_jump(p, s.tau, w, s.w_f);
        s.w_f = w_f;
        s.phase = Phase::Locked;
        seg.slip += loss;
        // What the instantaneous jump moves to the KERS side comes from the vehicle
        // side's plate and inertia, booked apart from the power at the driveline.
        seg.plate -= self.stored(s) - before + loss;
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
        f.taken - (k.stored(&seg.state) - k.stored(before)) - f.deployed - f.slip - f.spin - f.plate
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
        let mut s = seg.state;
        let e = k.stored(&s);
        k.shift(&mut s, 7);
        assert!((k.stored(&s) - e).abs() < 1e-9 * e);
    }
}
