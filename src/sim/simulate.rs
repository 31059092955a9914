//! The hybrid simulator (docs/model.md §4.1 phase logic and events): pre-trigger, slip,
//! lock-up jump, locked, and clutch open, integrated by Dormand–Prince 5(4) with events
//! located on the dense output.
//!
//! State y = (w_w, w_f, ∫e dt, F_actuator, Q_clutch, W_brake, W_aero, W_engine): the
//! ledger terms are quadratures of the same integrator, so they are as accurate as the
//! states.

use serde::Serialize;

use crate::model::dynamics::{lockup_jump, rates, Rates};
use crate::model::ledger::Ledger;
use crate::model::plant::{Direction, Formulation, Phase, Plant, REV_LIMITER_RAMP};
use crate::sim::controller::{ClutchController, ControlInput, ForceProfile};
use crate::sim::integrator::{Dense, Dp5, IntegrationError, Stop, Tolerances};
use crate::units::{m_s_to_kmh, rad_s_to_rpm};

const N: usize = 8;
const W_W: usize = 0;
const W_F: usize = 1;
const INTEGRAL: usize = 2;
const F_ACT: usize = 3;
const Q_CL: usize = 4;
const W_BR: usize = 5;
const W_AE: usize = 6;
const W_EN: usize = 7;

// Event functions, each positive until its event (docs/model.md §4.1, §5).
/// The car stops.
const EV_STOP: usize = 0;
/// w_f reaches w_f,max (charge) or the discharge end (discharge).
const EV_FLYWHEEL_END: usize = 1;
/// The slip falls into the lock band (slip phase).
const EV_LOCKUP: usize = 2;
/// The force command crosses F_N,max (slip phase).
const EV_SAT_HIGH: usize = 3;
/// The force command crosses 0 (slip phase).
const EV_SAT_LOW: usize = 4;
/// tau_kin reaches tau_min (locked).
const EV_TAU_MIN: usize = 5;
/// tau_kin reaches tau_max (locked).
const EV_TAU_MAX: usize = 6;
/// The engine speed crosses the rev limit (either way: the limiter switches the torque).
const EV_REV_LIMIT: usize = 7;
/// w_f crosses the problem's target flywheel speed.
const EV_TARGET: usize = 8;
/// The clutch loss crosses the problem's clutch-energy budget.
const EV_BUDGET: usize = 9;
const M: usize = 10;
/// Below this wheel speed (rad/s) the car counts as stopped and the run ends: the
/// braking model does not hold at rest.
const WHEEL_STOP_RAD_S: f64 = 0.01;
/// Bound on actuator-clamp switches in one run (a command chattering on a bound).
const MAX_SEGMENTS: usize = 10_000;
/// Absolute tolerance of the ledger quadratures, in units of rtol × E(0).
const LEDGER_ATOL: f64 = 0.01;

/// The scenario of one run, in SI.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSetup {
    /// The configuration: direction, formulation, CFT ratio, gear and every constant.
    pub plant: Plant,
    /// Wheel speed at t = 0, rad/s (at the start of the lead-in, if there is one).
    pub w_w0: f64,
    /// Flywheel speed at t = 0, rad/s.
    pub w_f0: f64,
    /// Trigger time of the KERS event, s (the vehicle runs alone before it).
    pub trigger_s: f64,
    /// Simulated time after the trigger, s.
    pub horizon_s: f64,
    /// Optional actuator rate limit Fdot_max, N/s, with F_N(trigger) = 0.
    pub rate_limit: Option<f64>,
    /// Actuator time constant behind the rate limit, s.
    pub actuator_time_constant_s: f64,
    /// Power cap on the locked KERS path, W: the plant limits T_kw w_w to it, as the
    /// clutch capacity limits T_kw (docs/model.md §5).
    pub power_cap_w: Option<f64>,
    /// A target flywheel speed, rad/s, whose crossing time is recorded
    /// ([`Extremes::target_time_s`]); the event itself still ends at w_f,max (charge) or
    /// the discharge end.
    pub target_w_f: Option<f64>,
    /// A clutch-energy budget, J, whose crossing time is recorded
    /// ([`Extremes::budget_exceeded_s`]).
    pub budget_j: Option<f64>,
    /// Switch the KERS off (clutch open) at this time since the trigger, if the event is
    /// still on: how an optimum that ends its event early is replayed.
    pub kers_off_at: Option<f64>,
    /// The CVT ratio held before the trigger; `None`: the kinematic ratio of the start
    /// state clamped to the range. An event started at the trigger from a lead-in's state
    /// gives the lead-in's ratio, so that it enters as the full run does.
    pub pre_trigger_cvt: Option<f64>,
    /// KERS torque at the wheels while locked; `None`: |T_b| on charge, T_a on
    /// discharge (docs/model.md §4.1). In the consistent formulation it is capped by the
    /// clutch capacity k F_N,max / (tau_f tau_kin).
    pub locked_torque: Option<f64>,
    /// T_kw(t) while locked, held piecewise constant between its samples (t since the
    /// trigger); replaces `locked_torque`. Used to re-simulate optimal controls.
    pub locked_torque_profile: Option<ForceProfile>,
    /// Times since the trigger at which integration segments are split, where an
    /// open-loop input has a kink or a step.
    pub breakpoints: Vec<f64>,
    /// false: the KERS is never triggered and the vehicle runs alone, the "without KERS"
    /// runs of report Figs 24 and 35. (A zero clutch force is not the same: in the seed
    /// formulation the plates still lock.)
    pub kers_enabled: bool,
}

impl SimSetup {
    /// The CVT ratio held before the trigger: [`SimSetup::pre_trigger_cvt`], or the
    /// kinematic ratio of the start state clamped to the range (docs/model.md §4.1, decided in
    /// docs/model.md).
    pub fn pre_trigger_ratio(&self) -> f64 {
        let p = &self.plant;
        self.pre_trigger_cvt
            .unwrap_or_else(|| p.tau_kin(self.w_w0, self.w_f0))
            .clamp(p.tau_min, p.tau_max)
    }
}

/// Most samples one recorded run keeps (its `record_dt` is widened to stay below).
pub const MAX_SAMPLES: f64 = 200_000.0;

/// Most samples a run reserves room for at its start (about 2 MB); a longer one grows.
const RESERVED_SAMPLES: f64 = 10_000.0;

/// Integrator and output options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    /// Relative tolerance of the integrator; the absolute tolerances are scaled from it
    /// (to the speeds, F_N,max, and the initial energy for the ledger terms).
    pub rtol: f64,
    /// Step budget of one integration segment (between two events or checkpoints);
    /// running out is an error.
    pub max_steps: usize,
    /// Record a [`Sample`] every `record_dt` seconds (plus at every event); never more
    /// often than [`MAX_SAMPLES`] over the run.
    pub record_dt: Option<f64>,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            rtol: 1e-10,
            max_steps: 200_000,
            record_dt: None,
        }
    }
}

/// Why the KERS event ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// w_f reached w_f,max (charge).
    FullCharge,
    /// w_f fell to the discharge end fraction of w_f,max.
    Discharged,
    /// tau_kin left the CVT range while locked.
    CvtRatioLimit,
    /// The horizon came first, with the clutch still slipping.
    HorizonWhileSlipping,
    /// The horizon came first, with the clutch locked.
    HorizonWhileLocked,
    /// The car stopped first.
    VehicleStopped,
    /// The KERS could not engage at the trigger: the plate speeds lie on the wrong side.
    CannotEngage,
    /// The KERS was not used (`kers_enabled` false).
    NoKers,
    /// The KERS was switched off at [`SimSetup::kers_off_at`].
    SwitchedOff,
}

impl std::fmt::Display for EndReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

impl EndReason {
    /// The reason as the JSON outputs write it: `full_charge`, `discharged`, ...
    pub fn name(self) -> &'static str {
        match self {
            EndReason::FullCharge => "full_charge",
            EndReason::Discharged => "discharged",
            EndReason::CvtRatioLimit => "cvt_ratio_limit",
            EndReason::HorizonWhileSlipping => "horizon_while_slipping",
            EndReason::HorizonWhileLocked => "horizon_while_locked",
            EndReason::VehicleStopped => "vehicle_stopped",
            EndReason::CannotEngage => "cannot_engage",
            EndReason::NoKers => "no_kers",
            EndReason::SwitchedOff => "switched_off",
        }
    }
    /// Did the KERS event complete (the flywheel at its end, a kinematic end, or
    /// switched off by its controller)?
    pub fn completed(self) -> bool {
        matches!(
            self,
            EndReason::FullCharge
                | EndReason::Discharged
                | EndReason::CvtRatioLimit
                | EndReason::SwitchedOff
        )
    }
}

/// One recorded row of a trajectory (SI plus edge units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// Time since the start of the run, s.
    pub t_s: f64,
    /// Time since the trigger, s (negative during a lead-in).
    pub t_since_trigger_s: f64,
    /// Clutch state.
    pub phase: Phase,
    /// w_w, wheel speed, rad/s.
    pub w_w_rad_s: f64,
    /// w_f, flywheel speed, rad/s.
    pub w_f_rad_s: f64,
    /// w_cv, speed of the vehicle-side clutch plate, rad/s.
    pub w_cv_rad_s: f64,
    /// w_ck, speed of the KERS-side clutch plate, rad/s.
    pub w_ck_rad_s: f64,
    /// Slip s, rad/s, positive while slipping (docs/model.md §4); 0 when locked or open.
    pub slip_rad_s: f64,
    /// Vehicle speed R_w w_w, km/h.
    pub speed_kmh: f64,
    /// Flywheel speed, rpm.
    pub flywheel_rpm: f64,
    /// Clamping force the actuator applies, N: the controller's (or actuator's) force
    /// while slipping, F_N,max while locked (the actuator clamps fully at lock-up,
    /// docs/model.md §4.1), 0 with the clutch open.
    pub normal_force_n: f64,
    /// The force the controller commands, N (differs from the applied force behind a
    /// rate-limited actuator; F_N,max while locked).
    pub normal_force_command_n: f64,
    /// Torque through the clutch, N m on the clutch axis: k F_N while slipping,
    /// T_kw tau_f tau_kin while locked.
    pub clutch_torque_nm: f64,
    /// T_kw, the KERS torque at the wheels the plant takes while locked (after its caps),
    /// N m; 0 while slipping or open.
    pub kers_torque_nm: f64,
    /// Power of the locked KERS path T_kw w_w, W (0 otherwise).
    pub kers_power_w: f64,
    /// Engine speed w_w / (tau_f tau_gb), rpm (the engine stays in gear on charge too).
    pub engine_rpm: f64,
    /// CVT ratio: tau_kin while locked, the held ratio otherwise.
    pub tau_cvt: f64,
    /// Kinetic energy of the vehicle side, 1/2 J_v w_w², J (J_v of the phase, docs/model.md §2).
    pub e_vehicle_j: f64,
    /// Kinetic energy of the KERS side, 1/2 J_k w_f², J (flywheel and plates; the
    /// flywheel alone in the seed formulation).
    pub e_kers_j: f64,
    /// Clutch loss since t = 0, J (slip loss plus lock-up jumps).
    pub clutch_loss_j: f64,
    /// Work absorbed by the friction brakes since t = 0, J.
    pub brake_work_j: f64,
    /// Aerodynamic drag work since t = 0, J.
    pub aero_work_j: f64,
    /// Engine work delivered to the wheels since t = 0, J.
    pub engine_work_j: f64,
    /// Energy ledger imbalance at this instant against E(0), J (docs/model.md §4.3): the
    /// integrator's error in the consistent formulation.
    pub imbalance_j: f64,
}

/// The extremes of a KERS event that its constraints are judged by (docs/model.md §5: one
/// constraint set), from the trigger on. Times are from the trigger.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Extremes {
    /// Vehicle speed at the trigger (before the engagement), km/h.
    pub trigger_speed_kmh: f64,
    /// Engine speed at the trigger, rpm.
    pub trigger_engine_rpm: f64,
    /// Flywheel speed at the trigger, rpm.
    pub trigger_flywheel_rpm: f64,
    /// Highest engine speed during the event, rpm.
    pub peak_engine_rpm: f64,
    /// When the engine first reached the rev limit (the limiter then cuts its torque).
    pub rev_limit_reached_s: Option<f64>,
    /// Highest flywheel speed during the event, rpm.
    pub peak_flywheel_rpm: f64,
    /// When w_f crossed [`SimSetup::target_w_f`] (or ended the event there).
    pub target_time_s: Option<f64>,
    /// When the clutch loss rose past [`SimSetup::budget_j`].
    pub budget_exceeded_s: Option<f64>,
    /// Highest power of the locked KERS path T_kw w_w, W.
    pub peak_kers_power_w: f64,
    /// Highest power the locked phase asked for before the power cap, W.
    pub peak_kers_power_demand_w: f64,
    /// When the power cap first limited the KERS torque.
    pub power_cap_binding_s: Option<f64>,
    /// Highest rate of the applied clamping force while slipping, N/s (from the force at
    /// the ends of the integrator's steps, which never cross a kink of an open-loop
    /// profile).
    pub peak_force_rate_n_per_s: f64,
    /// When that rate occurred.
    pub peak_force_rate_at_s: f64,
}

/// What a run gives. Times are measured from the trigger.
#[derive(Debug, Clone, PartialEq)]
pub struct SimResult {
    /// When the clutch locked, s (0 when it locks at the trigger); `None`: it never did.
    pub lockup_time_s: Option<f64>,
    /// When the event ended, s: at `end_reason`, or the end of the run for the horizon
    /// or a stop; 0 when the KERS never engaged.
    pub end_time_s: f64,
    /// Why the event ended.
    pub end_reason: EndReason,
    /// Vehicle speed 1 s after the trigger, km/h (the figure the report quotes); `None`
    /// when the run ends sooner.
    pub speed_kmh_at_1s: Option<f64>,
    /// Vehicle speed at the end of the run, km/h.
    pub final_speed_kmh: f64,
    /// Highest vehicle speed from the trigger to the end of the run, km/h.
    pub peak_speed_kmh: f64,
    /// 1/2 J_f w_f² at the end of the run.
    pub flywheel_energy_j: f64,
    /// 1/2 J_f w_f² at the trigger.
    pub flywheel_energy_start_j: f64,
    /// Clutch loss up to and including lock-up (slip phase only).
    pub slip_loss_j: f64,
    /// Highest applied F_N while slipping, N (the F_N,max of the locked phase not counted);
    /// `None` when the clutch never slipped after the trigger (locked at the trigger, or the
    /// KERS never engaged): there is no slip-phase force to report.
    pub peak_normal_force_n: Option<f64>,
    /// F_N just before lock-up (smooth lock-up metric).
    pub lockup_force_n: Option<f64>,
    /// |a_after - a_before| of the vehicle at lock-up, m/s²: the step in deceleration the
    /// driver feels when the clutch torque switches from k F_N to the locked torque (a
    /// jerk impulse; 0 when the clutch locks with matched torque).
    pub lockup_accel_step_m_s2: Option<f64>,
    /// The energy ledger at the end of the run, integrated from t = 0.
    pub ledger: Ledger,
    /// E(0), the kinetic energy of both sides at t = 0, J: the ledger's reference.
    pub initial_energy_j: f64,
    /// What the event's constraints are judged by.
    pub extremes: Extremes,
    /// The actuator was rate-limited (a state of its own behind Fdot_max).
    pub rate_limited: bool,
    /// The plant capped the locked KERS power ([`SimSetup::power_cap_w`]).
    pub power_capped: bool,
    /// Accepted integrator steps over the whole run.
    pub steps: usize,
    /// Evaluations of the right-hand side over the whole run.
    pub rhs_evals: usize,
    /// The trajectory, every [`SimOptions::record_dt`] and at every event; empty when
    /// `record_dt` is `None`.
    pub samples: Vec<Sample>,
}

/// The phase the integrator is in: clutch state and the CVT ratio held (ignored while
/// locked), and whether the KERS event is still live.
#[derive(Debug, Clone, Copy)]
struct Mode {
    phase: Phase,
    tau: f64,
    kers_live: bool,
    /// Which side of the actuator clamp the command is on (slip phase). Fixed within a
    /// segment; its changes are events, so every segment has a smooth right-hand side.
    sat: Sat,
    /// Start of the current segment (time since the trigger): piecewise inputs are
    /// taken on the piece that contains it.
    seg_start: f64,
    /// The rev limiter has engaged once (its event is disarmed).
    rev_hit: bool,
    /// The target flywheel speed has been crossed (its event is disarmed).
    target_hit: bool,
    /// The budget has been exceeded (its event is disarmed).
    budget_hit: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Sat {
    Low,
    Mid,
    High,
}

impl Sat {
    /// Strict: a command exactly on a bound starts in `Mid`, whose event functions arm
    /// as soon as the command moves inside (a `Low` at exactly 0 would never arm).
    fn of(cmd: f64, f_max: f64) -> Sat {
        if cmd > f_max {
            Sat::High
        } else if cmd < 0.0 {
            Sat::Low
        } else {
            Sat::Mid
        }
    }
    fn apply(self, cmd: f64, f_max: f64) -> f64 {
        match self {
            Sat::Low => 0.0,
            Sat::Mid => cmd,
            Sat::High => f_max,
        }
    }
}

struct Ctx<'a, C: ClutchController> {
    s: &'a SimSetup,
    c: &'a C,
}

/// The control of one instant: what the clutch does and what the plant takes.
#[derive(Debug, Clone, Copy, Default)]
struct Control {
    /// The right-hand side's input: F_N (slip), T_kw (locked), 0 (off).
    u: f64,
    /// dF/dt of a rate-limited actuator (slip).
    df: f64,
    /// The commanded force after the clamp (slip).
    cmd: f64,
    /// T_kw before the power cap (locked; for the report).
    demand: f64,
}

impl<C: ClutchController> Ctx<'_, C> {
    fn p(&self) -> &Plant {
        &self.s.plant
    }

    /// (applied F_N, commanded F_N after the clamp of `sat`, command before the clamp).
    #[inline]
    fn slip_force(&self, tau: f64, sat: Sat, t: f64, y: &[f64; N]) -> (f64, f64, f64) {
        let p = self.p();
        let s = p.slip(y[W_W], y[W_F], tau);
        let applied = self.s.rate_limit.map(|_| y[F_ACT]);
        let affine = if self.c.needs_slip_rate() {
            let r0 = rates(p, Phase::Slip, tau, y[W_W], y[W_F], 0.0);
            let r1 = rates(p, Phase::Slip, tau, y[W_W], y[W_F], p.f_max);
            let a = slip_rate(p, tau, &r0);
            (a, (slip_rate(p, tau, &r1) - a) / p.f_max)
        } else {
            (0.0, 0.0)
        };
        let input = ControlInput {
            t: t - self.s.trigger_s,
            slip: s,
            integral: y[INTEGRAL],
            slip_rate_affine: affine,
            applied_force: applied,
        };
        let raw = self.c.command(&input, p.f_max);
        let cmd = sat.apply(raw, p.f_max);
        (applied.unwrap_or(cmd), cmd, raw)
    }

    /// T_kw while locked, before the caps: the profile, the scenario's torque or the
    /// default demand.
    #[inline]
    fn locked_demand(&self, seg_start: f64, t: f64) -> f64 {
        match &self.s.locked_torque_profile {
            Some(prof) => prof.at_in_piece(t - self.s.trigger_s, seg_start),
            None => self
                .s
                .locked_torque
                .unwrap_or_else(|| self.p().locked_torque_demand()),
        }
    }

    /// T_kw the plant takes: the demand capped by the clutch capacity (consistent
    /// formulation) and by the power cap (docs/model.md §4.1, §5).
    #[inline]
    fn locked_torque(&self, demand: f64, y: &[f64; N]) -> f64 {
        let p = self.p();
        let mut u = demand;
        if p.formulation == Formulation::Consistent {
            u = u.min(p.locked_torque_capacity(p.tau_kin(y[W_W], y[W_F])));
        }
        if let Some(cap) = self.s.power_cap_w {
            u = u.min(cap / y[W_W].max(f64::MIN_POSITIVE));
        }
        u
    }

    /// The control of `mode` at (t, y).
    #[inline]
    fn control(&self, mode: Mode, t: f64, y: &[f64; N]) -> Control {
        match mode.phase {
            Phase::Slip => {
                let (f, cmd, _) = self.slip_force(mode.tau, mode.sat, t, y);
                let df = match self.s.rate_limit {
                    Some(rl) => ((cmd - y[F_ACT]) / self.s.actuator_time_constant_s).clamp(-rl, rl),
                    None => 0.0,
                };
                Control {
                    u: f,
                    df,
                    cmd,
                    demand: 0.0,
                }
            }
            Phase::Locked if mode.kers_live => {
                let demand = self.locked_demand(mode.seg_start, t);
                Control {
                    u: self.locked_torque(demand, y),
                    demand,
                    ..Control::default()
                }
            }
            _ => Control::default(),
        }
    }

    fn rhs(&self, mode: Mode, t: f64, y: &[f64; N], dy: &mut [f64; N]) {
        let ctl = self.control(mode, t, y);
        let r = rates(self.p(), mode.phase, mode.tau, y[W_W], y[W_F], ctl.u);
        dy[W_W] = r.dw_w;
        dy[W_F] = r.dw_f;
        dy[INTEGRAL] = if mode.phase == Phase::Slip {
            self.c.error(self.p().slip(y[W_W], y[W_F], mode.tau))
        } else {
            0.0
        };
        dy[F_ACT] = ctl.df;
        dy[Q_CL] = r.p_clutch;
        dy[W_BR] = r.p_brake;
        dy[W_AE] = r.p_aero;
        dy[W_EN] = r.p_engine;
    }

    /// The wheel speed at which the rev limiter starts to cut the engine torque.
    fn limiter_wheel_speed(&self) -> f64 {
        (1.0 - REV_LIMITER_RAMP) * self.p().rev_limit_wheel_speed()
    }

    fn events(&self, mode: Mode, t: f64, y: &[f64; N], g: &mut [f64; M]) {
        let p = self.p();
        *g = [1.0; M];
        g[EV_STOP] = y[W_W] - WHEEL_STOP_RAD_S;
        if !mode.kers_live {
            return;
        }
        if !mode.rev_hit {
            g[EV_REV_LIMIT] = self.limiter_wheel_speed() - y[W_W];
        }
        g[EV_FLYWHEEL_END] = match p.direction {
            Direction::Charge => p.wf_max - y[W_F],
            Direction::Discharge => y[W_F] - p.wf_discharge_end,
        };
        if let (Some(b), false) = (self.s.budget_j, mode.budget_hit) {
            g[EV_BUDGET] = b - y[Q_CL];
        }
        if let (Some(wt), false) = (self.s.target_w_f, mode.target_hit) {
            g[EV_TARGET] = match p.direction {
                Direction::Charge => wt - y[W_F],
                Direction::Discharge => y[W_F] - wt,
            };
        }
        match mode.phase {
            Phase::Slip => {
                g[EV_LOCKUP] = p.slip(y[W_W], y[W_F], mode.tau) - p.lock_band;
                let (_, _, raw) = self.slip_force(mode.tau, mode.sat, t, y);
                match mode.sat {
                    Sat::High => g[EV_SAT_HIGH] = raw - p.f_max,
                    Sat::Low => g[EV_SAT_LOW] = -raw,
                    Sat::Mid => {
                        g[EV_SAT_HIGH] = p.f_max - raw;
                        g[EV_SAT_LOW] = raw;
                    }
                }
            }
            Phase::Locked => {
                let tk = p.tau_kin(y[W_W], y[W_F]);
                g[EV_TAU_MIN] = tk - p.tau_min;
                g[EV_TAU_MAX] = p.tau_max - tk;
            }
            Phase::Off => {}
        }
    }

    fn kinetic(&self, mode: Mode, y: &[f64; N]) -> (f64, f64) {
        self.p()
            .kinetic_energy(mode.phase, mode.tau, y[W_W], y[W_F])
    }

    fn sample(&self, mode: Mode, t: f64, y: &[f64; N], e0: f64) -> Sample {
        let p = self.p();
        let tau = if mode.phase == Phase::Locked {
            p.tau_kin(y[W_W], y[W_F])
        } else {
            mode.tau
        };
        let (w_cv, w_ck) = p.plate_speeds(y[W_W], y[W_F], tau);
        let ctl = self.control(mode, t, y);
        let (ev, ek) = self.kinetic(mode, y);
        let (f_n, f_cmd, t_kw, t_c) = match mode.phase {
            Phase::Slip => (ctl.u, ctl.cmd, 0.0, p.k * ctl.u),
            Phase::Locked => (p.f_max, p.f_max, ctl.u, ctl.u * p.tau_f * tau),
            Phase::Off => (0.0, 0.0, 0.0, 0.0),
        };
        Sample {
            t_s: t,
            t_since_trigger_s: t - self.s.trigger_s,
            phase: mode.phase,
            w_w_rad_s: y[W_W],
            w_f_rad_s: y[W_F],
            w_cv_rad_s: w_cv,
            w_ck_rad_s: w_ck,
            slip_rad_s: if mode.phase == Phase::Slip {
                p.slip(y[W_W], y[W_F], tau)
            } else {
                0.0
            },
            speed_kmh: m_s_to_kmh(y[W_W] * self.p().wheel_radius),
            flywheel_rpm: rad_s_to_rpm(y[W_F]),
            normal_force_n: f_n,
            normal_force_command_n: f_cmd,
            clutch_torque_nm: t_c,
            kers_torque_nm: t_kw,
            kers_power_w: t_kw * y[W_W],
            engine_rpm: rad_s_to_rpm(p.engine_speed(y[W_W])),
            tau_cvt: tau,
            e_vehicle_j: ev,
            e_kers_j: ek,
            clutch_loss_j: y[Q_CL],
            brake_work_j: y[W_BR],
            aero_work_j: y[W_AE],
            engine_work_j: y[W_EN],
            imbalance_j: ev + ek + y[Q_CL] + y[W_BR] + y[W_AE] - y[W_EN] - e0,
        }
    }
}

/// ds/dt from the rates, for the slip held at ratio `tau`.
#[inline]
pub fn slip_rate<S: crate::model::scalar::Scalar>(p: &Plant, tau: f64, r: &Rates<S>) -> S {
    let dcv = r.dw_w / (p.tau_f * tau);
    let dck = r.dw_f * p.tau_k;
    match p.direction {
        Direction::Charge => dcv - dck,
        Direction::Discharge => dck - dcv,
    }
}

/// The integrator of a run, with the absolute tolerances scaled to its states and energy.
fn integrator_for(setup: &SimSetup, opts: &SimOptions) -> Dp5<N> {
    let p = &setup.plant;
    let e_scale = {
        let (ev, ek) = p.kinetic_energy(Phase::Off, p.slip_ratio(), setup.w_w0, setup.w_f0);
        (ev + ek).max(1.0)
    };
    let w_scale = setup.w_w0.max(setup.w_f0 * p.tau_k).max(1.0);
    let ledger_atol = LEDGER_ATOL * opts.rtol * e_scale;
    Dp5::new(Tolerances {
        rtol: opts.rtol,
        atol: [
            opts.rtol * w_scale,
            opts.rtol * p.wf_max,
            opts.rtol * w_scale,
            opts.rtol * p.f_max,
            ledger_atol,
            ledger_atol,
            ledger_atol,
            ledger_atol,
        ],
        // The ledger terms are held to an absolute error against the initial energy, so
        // that a long run with a large energy throughput (engine work) still closes.
        rel_weight: [1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0],
        h_max: 0.5,
        max_steps: opts.max_steps,
    })
}

/// The mutable record of one run: what has happened so far and what was recorded.
struct Run {
    samples: Vec<Sample>,
    record_dt: Option<f64>,
    next_record: f64,
    peak_speed: f64,
    /// The highest slip-phase force so far; `None` until the clutch slips.
    peak_force: Option<f64>,
    lockup_time: Option<f64>,
    lockup_force: Option<f64>,
    lockup_accel_step: Option<f64>,
    speed_at_1s: Option<f64>,
    end: Option<(f64, EndReason)>,
    slip_loss: f64,
    fw_start: f64,
    segments: usize,
    x: Extremes,
    /// The applied force at the end of the last slip step (t since the trigger, F).
    last_force: Option<(f64, f64)>,
}

impl Run {
    fn new(setup: &SimSetup, opts: &SimOptions) -> Run {
        // Samples are for plots and tables: at most MAX_SAMPLES over the run, whatever the
        // caller asked for (a tiny horizon must not ask for 1e14 samples of the lead-in).
        let record_dt = opts.record_dt.map(|dt| {
            dt.max((setup.trigger_s + setup.horizon_s) / MAX_SAMPLES)
                .max(f64::MIN_POSITIVE)
        });
        let p = &setup.plant;
        // The recording's length, reserved (up to RESERVED_SAMPLES): growing it by
        // doubling copied about twice its size. A run that records nothing allocates
        // nothing (the tuner's thousands of runs).
        let samples = record_dt.map_or_else(Vec::new, |dt| {
            let expected = (setup.trigger_s + setup.horizon_s) / dt;
            Vec::with_capacity(expected.min(RESERVED_SAMPLES) as usize + 8)
        });
        Run {
            samples,
            record_dt,
            next_record: 0.0,
            peak_speed: 0.0,
            peak_force: None,
            lockup_time: None,
            lockup_force: None,
            lockup_accel_step: None,
            speed_at_1s: None,
            end: None,
            slip_loss: 0.0,
            fw_start: 0.5 * p.j_f * setup.w_f0 * setup.w_f0,
            segments: 0,
            x: Extremes::default(),
            last_force: None,
        }
    }

    /// Records a sample at an event or segment end.
    fn record_now<C: ClutchController>(
        &mut self,
        ctx: &Ctx<C>,
        mode: Mode,
        t: f64,
        y: &[f64; N],
        e0: f64,
    ) {
        if let Some(dt) = self.record_dt {
            self.samples.push(ctx.sample(mode, t, y, e0));
            self.next_record = self.next_record.max(t + dt * 1e-6);
        }
    }

    /// What one accepted step shows: peaks, the force rate, the power cap, samples.
    fn observe<C: ClutchController>(
        &mut self,
        ctx: &Ctx<C>,
        m: Mode,
        d: &Dense<N>,
        y_end: &[f64; N],
        e0: f64,
    ) {
        let trigger = ctx.s.trigger_s;
        let t_end = d.t0 + d.h;
        if t_end > trigger - 1e-12 {
            self.peak_speed = self.peak_speed.max(y_end[W_W]);
            // Interior maxima of w_w and w_f (a peak inside the step).
            for k in 1..4 {
                let tk = d.t0 + d.h * k as f64 / 4.0;
                if tk >= trigger {
                    self.peak_speed = self.peak_speed.max(d.component(tk, W_W));
                }
            }
            let wf = rad_s_to_rpm(y_end[W_F]);
            self.x.peak_flywheel_rpm = self.x.peak_flywheel_rpm.max(wf);
            match m.phase {
                Phase::Slip => self.observe_slip(ctx, m, t_end - trigger, y_end),
                Phase::Locked if m.kers_live => self.observe_locked(ctx, m, t_end, y_end),
                _ => {}
            }
        }
        if let Some(dt) = self.record_dt {
            while self.next_record < t_end {
                let yr = d.at(self.next_record);
                self.samples.push(ctx.sample(m, self.next_record, &yr, e0));
                self.next_record += dt;
            }
        }
    }

    /// Counts `f`, a force applied while slipping, towards the peak.
    fn see_slip_force(&mut self, f: f64) {
        self.peak_force = Some(self.peak_force.map_or(f, |p| p.max(f)));
    }

    fn observe_slip<C: ClutchController>(&mut self, ctx: &Ctx<C>, m: Mode, t: f64, y: &[f64; N]) {
        let f = ctx.control(m, t + ctx.s.trigger_s, y).u;
        self.see_slip_force(f);
        if let Some((t0, f0)) = self.last_force {
            if t > t0 {
                let rate = (f - f0).abs() / (t - t0);
                if rate > self.x.peak_force_rate_n_per_s {
                    self.x.peak_force_rate_n_per_s = rate;
                    self.x.peak_force_rate_at_s = t;
                }
            }
        }
        self.last_force = Some((t, f));
    }

    fn observe_locked<C: ClutchController>(&mut self, ctx: &Ctx<C>, m: Mode, t: f64, y: &[f64; N]) {
        let ctl = ctx.control(m, t, y);
        let w = y[W_W];
        self.x.peak_kers_power_w = self.x.peak_kers_power_w.max(ctl.u * w);
        self.x.peak_kers_power_demand_w = self.x.peak_kers_power_demand_w.max(ctl.demand * w);
        if let Some(cap) = ctx.s.power_cap_w {
            if ctl.demand * w > cap * (1.0 + 1e-12) && self.x.power_cap_binding_s.is_none() {
                self.x.power_cap_binding_s = Some(t - ctx.s.trigger_s);
            }
        }
    }
}

/// Runs one scenario with one controller. Errors only when the integrator fails (step
/// budget, non-finite state); every physical outcome is a result.
pub fn simulate<C: ClutchController>(
    setup: &SimSetup,
    controller: &C,
    opts: &SimOptions,
) -> Result<SimResult, IntegrationError> {
    let mut sim = Simulation::new(setup, controller, opts);
    sim.advance_to(f64::INFINITY)?;
    Ok(sim.finish())
}

/// The plant's state at one instant of a [`Simulation`], as sensors would see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Snapshot {
    /// Time since the trigger, s.
    pub t: f64,
    /// Clutch state.
    pub phase: Phase,
    /// The KERS event is on (false before the trigger and after its end).
    pub event_live: bool,
    /// w_w, rad/s.
    pub w_w: f64,
    /// w_f, rad/s.
    pub w_f: f64,
    /// The CVT ratio held while slipping (tau_kin while locked).
    pub tau: f64,
    /// The force the actuator applies, N, when it is a state of its own (rate-limited
    /// actuator); `None` when the command acts directly.
    pub applied_force: Option<f64>,
    /// Clutch loss since t = 0, J.
    pub clutch_loss_j: f64,
}

/// A run advanced in steps, for a controller outside the simulator (a sampled feedback
/// loop): [`Simulation::advance_to`] integrates up to a time, with every event and phase
/// change on the way, and [`Simulation::finish`] gives the same [`SimResult`] as
/// [`simulate`], which is this with one step to the end.
pub struct Simulation<'a, C: ClutchController> {
    ctx: Ctx<'a, C>,
    dp: Dp5<N>,
    mode: Mode,
    y: [f64; N],
    t: f64,
    e0: f64,
    run: Run,
    done: bool,
}

impl<'a, C: ClutchController> Simulation<'a, C> {
    /// The run at t = 0 (the start of the lead-in, if there is one).
    pub fn new(setup: &'a SimSetup, controller: &'a C, opts: &SimOptions) -> Self {
        let ctx = Ctx {
            s: setup,
            c: controller,
        };
        let mode = Mode::pre_trigger(setup);
        let mut y = [0.0; N];
        y[W_W] = setup.w_w0;
        y[W_F] = setup.w_f0;
        let e0 = {
            let (ev, ek) = ctx.kinetic(mode, &y);
            ev + ek
        };
        let mut run = Run::new(setup, opts);
        if let Some(dt) = run.record_dt {
            run.samples.push(ctx.sample(mode, 0.0, &y, e0));
            run.next_record = dt;
        }
        Simulation {
            dp: integrator_for(setup, opts),
            ctx,
            mode,
            y,
            t: 0.0,
            e0,
            run,
            done: false,
        }
    }

    /// The run has reached its horizon or the car stopped: nothing more to integrate.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// The state now.
    pub fn snapshot(&self) -> Snapshot {
        let p = self.ctx.p();
        let tau = if self.mode.phase == Phase::Locked {
            p.tau_kin(self.y[W_W], self.y[W_F])
        } else {
            self.mode.tau
        };
        Snapshot {
            t: self.t - self.ctx.s.trigger_s,
            phase: self.mode.phase,
            event_live: self.mode.kers_live,
            w_w: self.y[W_W],
            w_f: self.y[W_F],
            tau,
            applied_force: self.ctx.s.rate_limit.map(|_| self.y[F_ACT]),
            clutch_loss_j: self.y[Q_CL],
        }
    }

    /// Integrates up to `until` seconds since the trigger (or the end of the run),
    /// segment by segment: up to the next checkpoint (trigger, trigger + 1 s, horizon)
    /// or event, then the phase logic.
    pub fn advance_to(&mut self, until: f64) -> Result<(), IntegrationError> {
        let setup = self.ctx.s;
        let trigger = setup.trigger_s;
        let t_final = trigger + setup.horizon_s;
        let t_until = (trigger + until).min(t_final);
        loop {
            if self.t >= trigger && !self.mode.kers_live && self.run.end.is_none() {
                self.mode = start_event(&self.ctx, &mut self.run, self.mode, self.t, &mut self.y);
                self.dp.reset_step();
                self.record();
            }
            if self.t >= t_final {
                self.done = true;
                return Ok(());
            }
            if self.done || self.t >= t_until {
                return Ok(());
            }
            self.segment(next_checkpoint(setup, self.t, t_final).min(t_until))?;
        }
    }

    /// One integration segment up to `next_stop` or the first event, and what follows it.
    fn segment(&mut self, next_stop: f64) -> Result<(), IntegrationError> {
        let (ctx, e0) = (&self.ctx, self.e0);
        let trigger = ctx.s.trigger_s;
        self.mode.seg_start = self.t - trigger;
        let m = self.mode;
        let run = &mut self.run;
        let mut f = |tt: f64, yy: &[f64; N], dy: &mut [f64; N]| ctx.rhs(m, tt, yy, dy);
        let mut g = |tt: f64, yy: &[f64; N], gg: &mut [f64; M]| ctx.events(m, tt, yy, gg);
        let mut obs = |d: &Dense<N>, y_end: &[f64; N]| run.observe(ctx, m, d, y_end, e0);
        let (t_new, stop) =
            self.dp
                .integrate(&mut f, &mut g, &mut obs, self.t, &mut self.y, next_stop)?;
        self.t = t_new;
        let t = t_new;
        if let Some(dt) = self.run.record_dt {
            self.run.samples.push(ctx.sample(self.mode, t, &self.y, e0));
            self.run.next_record = self.run.next_record.max(t + dt * 1e-6);
        }
        let r_w = ctx.p().wheel_radius;
        if (t - (trigger + 1.0)).abs() < 1e-12
            && self.run.speed_at_1s.is_none()
            && stop == Stop::End
        {
            self.run.speed_at_1s = Some(m_s_to_kmh(self.y[W_W] * r_w));
        }
        let switch_off = ctx
            .s
            .kers_off_at
            .is_some_and(|o| (t - (trigger + o)).abs() <= 1e-12 * t.abs().max(1.0));
        if stop == Stop::End && switch_off && self.mode.kers_live {
            self.run.end = Some((t - trigger, EndReason::SwitchedOff));
            self.mode = open_clutch(ctx.p(), self.mode, &self.y);
            self.dp.reset_step();
            self.record();
        }
        let Stop::Event(j) = stop else {
            return Ok(());
        };
        if j == EV_STOP {
            if self.run.end.is_none() && t >= trigger {
                self.run.end = Some((t - trigger, EndReason::VehicleStopped));
            }
            self.done = true;
            return Ok(());
        }
        self.mode = on_event(&self.ctx, &mut self.run, self.mode, j, t, &mut self.y)?;
        self.dp.reset_step();
        self.record();
        Ok(())
    }

    fn record(&mut self) {
        self.run
            .record_now(&self.ctx, self.mode, self.t, &self.y, self.e0);
    }

    /// The result of the run so far (normally once [`Simulation::is_done`]).
    pub fn finish(self) -> SimResult {
        finish(
            &self.ctx, self.run, self.mode, self.t, &self.y, self.e0, &self.dp,
        )
    }
}

/// The next segment end: the trigger, 1 s after it (the speed the report quotes), the
/// horizon, or the next breakpoint of an open-loop input.
fn next_checkpoint(setup: &SimSetup, t: f64, t_final: f64) -> f64 {
    let trigger = setup.trigger_s;
    let mut next = if t < trigger {
        trigger
    } else if t < trigger + 1.0 {
        (trigger + 1.0).min(t_final)
    } else {
        t_final
    };
    if t >= trigger {
        if let Some(&b) = setup.breakpoints.iter().find(|&&b| trigger + b > t + 1e-12) {
            next = next.min(trigger + b);
        }
        if let Some(off) = setup.kers_off_at.filter(|&o| trigger + o > t + 1e-12) {
            next = next.min(trigger + off);
        }
    }
    next
}

/// The trigger: choose the entry phase (docs/model.md §1, §4.1) and record the trigger state.
fn start_event<C: ClutchController>(
    ctx: &Ctx<C>,
    run: &mut Run,
    mode: Mode,
    t: f64,
    y: &mut [f64; N],
) -> Mode {
    let p = ctx.p();
    run.x.trigger_speed_kmh = m_s_to_kmh(y[W_W] * p.wheel_radius);
    run.x.trigger_engine_rpm = rad_s_to_rpm(p.engine_speed(y[W_W]));
    run.x.trigger_flywheel_rpm = rad_s_to_rpm(y[W_F]);
    run.x.peak_flywheel_rpm = run.x.trigger_flywheel_rpm;
    run.fw_start = 0.5 * p.j_f * y[W_F] * y[W_F];
    run.peak_speed = run.peak_speed.max(y[W_W]);
    if !ctx.s.kers_enabled {
        run.end = Some((0.0, EndReason::NoKers));
        return mode;
    }
    let entry = trigger_entry(p, mode.tau, y[W_W], y[W_F]);
    y[W_W] = entry.w_w;
    y[W_F] = entry.w_f;
    y[Q_CL] += entry.loss;
    run.slip_loss += entry.loss;
    let Some(phase) = entry.phase else {
        run.end = Some((0.0, EndReason::CannotEngage));
        return mode;
    };
    let mut m = Mode {
        phase,
        tau: entry.tau,
        kers_live: true,
        sat: Sat::Mid,
        seg_start: 0.0,
        rev_hit: false,
        target_hit: false,
        budget_hit: false,
    };
    if phase == Phase::Locked {
        run.lockup_time = Some(0.0);
        run.lockup_force = Some(0.0);
        run.lockup_accel_step = Some(0.0);
    } else {
        if ctx.s.rate_limit.is_some() {
            y[F_ACT] = 0.0;
        }
        m.sat = Sat::of(ctx.slip_force(m.tau, Sat::Mid, t, y).2, p.f_max);
        let f = ctx.control(m, t, y).u;
        run.see_slip_force(f);
        // The clutch is open up to the trigger: the force starts from 0, so a step at
        // the trigger counts against a rate limit.
        run.last_force = Some((0.0, 0.0));
    }
    m
}

/// The phase logic of one event; returns the new mode.
fn on_event<C: ClutchController>(
    ctx: &Ctx<C>,
    run: &mut Run,
    mut mode: Mode,
    j: usize,
    t: f64,
    y: &mut [f64; N],
) -> Result<Mode, IntegrationError> {
    let p = ctx.p();
    let since = t - ctx.s.trigger_s;
    match j {
        EV_FLYWHEEL_END => {
            let reason = match p.direction {
                Direction::Charge => EndReason::FullCharge,
                Direction::Discharge => EndReason::Discharged,
            };
            run.end = Some((since, reason));
            if let (Some(wt), false) = (ctx.s.target_w_f, mode.target_hit) {
                // A target at the event's end (or past it) is reached here: the two
                // event functions coincide and the end comes first.
                let reached = match p.direction {
                    Direction::Charge => wt >= p.wf_max * (1.0 - 1e-9),
                    Direction::Discharge => wt <= p.wf_discharge_end * (1.0 + 1e-9),
                };
                if reached {
                    run.x.target_time_s = Some(since);
                }
            }
            Ok(open_clutch(p, mode, y))
        }
        EV_TARGET => {
            run.x.target_time_s = Some(since);
            mode.target_hit = true;
            Ok(mode)
        }
        EV_REV_LIMIT => {
            run.x.rev_limit_reached_s.get_or_insert(since);
            mode.rev_hit = true;
            Ok(mode)
        }
        EV_BUDGET => {
            run.x.budget_exceeded_s.get_or_insert(since);
            mode.budget_hit = true;
            Ok(mode)
        }
        EV_SAT_HIGH | EV_SAT_LOW => {
            // The command crossed an actuator bound.
            mode.sat = match (mode.sat, j) {
                (Sat::Mid, EV_SAT_HIGH) => Sat::High,
                (Sat::Mid, _) => Sat::Low,
                _ => Sat::Mid,
            };
            run.segments += 1;
            if run.segments > MAX_SEGMENTS {
                return Err(IntegrationError::StepBudget(MAX_SEGMENTS, t));
            }
            Ok(mode)
        }
        EV_LOCKUP => {
            lock_up(ctx, run, &mut mode, t, y);
            Ok(mode)
        }
        _ => {
            // tau_kin left the CVT range while locked.
            run.end = Some((since, EndReason::CvtRatioLimit));
            Ok(open_clutch(p, mode, y))
        }
    }
}

/// Lock-up: the momentum-conserving jump and the switch to the locked phase.
fn lock_up<C: ClutchController>(
    ctx: &Ctx<C>,
    run: &mut Run,
    mode: &mut Mode,
    t: f64,
    y: &mut [f64; N],
) {
    let p = ctx.p();
    run.lockup_force = Some(ctx.control(*mode, t, y).u);
    let mut dy_before = [0.0; N];
    ctx.rhs(*mode, t, y, &mut dy_before);
    let (ww, wf, loss) = lockup_jump(p, mode.tau, y[W_W], y[W_F]);
    y[W_W] = ww;
    y[W_F] = wf;
    y[Q_CL] += loss;
    run.slip_loss = y[Q_CL];
    mode.phase = Phase::Locked;
    run.lockup_time = Some(t - ctx.s.trigger_s);
    let mut dy_after = [0.0; N];
    ctx.rhs(*mode, t, y, &mut dy_after);
    run.lockup_accel_step = Some((dy_after[W_W] - dy_before[W_W]).abs() * p.wheel_radius);
}

/// The result of a finished run.
fn finish<C: ClutchController>(
    ctx: &Ctx<C>,
    mut run: Run,
    mode: Mode,
    t: f64,
    y: &[f64; N],
    e0: f64,
    dp: &Dp5<N>,
) -> SimResult {
    let p = ctx.p();
    let trigger = ctx.s.trigger_s;
    if run.lockup_time.is_none() {
        run.slip_loss = y[Q_CL];
    }
    let end = run.end.unwrap_or(match mode.phase {
        Phase::Slip => (t - trigger, EndReason::HorizonWhileSlipping),
        _ => (t - trigger, EndReason::HorizonWhileLocked),
    });
    let (ev, ek) = ctx.kinetic(mode, y);
    let ledger = Ledger::closed(y[Q_CL], y[W_BR], y[W_AE], y[W_EN], ev + ek, e0);
    let r_w = p.wheel_radius;
    run.x.peak_engine_rpm = rad_s_to_rpm(p.engine_speed(run.peak_speed));
    SimResult {
        lockup_time_s: run.lockup_time,
        end_time_s: end.0,
        end_reason: end.1,
        speed_kmh_at_1s: run.speed_at_1s,
        final_speed_kmh: m_s_to_kmh(y[W_W] * r_w),
        peak_speed_kmh: m_s_to_kmh(run.peak_speed * r_w),
        flywheel_energy_j: 0.5 * p.j_f * y[W_F] * y[W_F],
        flywheel_energy_start_j: run.fw_start,
        slip_loss_j: run.slip_loss,
        peak_normal_force_n: run.peak_force,
        lockup_force_n: run.lockup_force,
        lockup_accel_step_m_s2: run.lockup_accel_step,
        ledger,
        initial_energy_j: e0,
        extremes: run.x,
        rate_limited: ctx.s.rate_limit.is_some(),
        power_capped: ctx.s.power_cap_w.is_some(),
        steps: dp.counters.steps,
        rhs_evals: dp.counters.rhs_evals,
        samples: run.samples,
    }
}

impl Mode {
    /// Before the trigger: clutch open, the CVT at [`SimSetup::pre_trigger_ratio`].
    fn pre_trigger(setup: &SimSetup) -> Mode {
        Mode {
            phase: Phase::Off,
            tau: setup.pre_trigger_ratio(),
            kers_live: false,
            sat: Sat::Mid,
            seg_start: 0.0,
            rev_hit: false,
            target_hit: false,
            budget_hit: false,
        }
    }
}

/// End of the KERS event: the clutch opens and the CVT ratio is frozen at its last value
/// (docs/model.md §4.1). Energy is continuous because the plates turn at one speed.
fn open_clutch(p: &Plant, mode: Mode, y: &[f64; N]) -> Mode {
    let tau = match mode.phase {
        Phase::Locked => p.tau_kin(y[W_W], y[W_F]).clamp(p.tau_min, p.tau_max),
        _ => mode.tau,
    };
    Mode {
        tau,
        phase: Phase::Off,
        kers_live: false,
        sat: Sat::Mid,
        seg_start: 0.0,
        ..mode
    }
}

/// How the KERS event starts at the trigger (docs/model.md §1, §4.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Entry {
    /// Slip or Locked; `None`: the plates turn the wrong way round, no engagement.
    pub phase: Option<Phase>,
    /// CVT ratio held (slip) or at lock-up.
    pub tau: f64,
    /// Wheel speed after the entry, rad/s (the CVT's ratio change or a lock-up jump
    /// changes it).
    pub w_w: f64,
    /// Flywheel speed after the entry, rad/s.
    pub w_f: f64,
    /// Energy of a lock-up jump at the trigger, booked as clutch loss.
    pub loss: f64,
}

/// The entry phase at the trigger, from the CVT ratio `tau_pre` the car ran with.
/// tau_kin inside the CVT range: the CVT moves to tau_kin and the clutch locks at once,
/// losslessly (the vehicle spins its plate up to the flywheel side's speed; a collision
/// at `tau_pre` only if that would leave the range). Otherwise the CVT moves to the
/// slip bound; that ratio change with the clutch open is lossless, so it conserves the
/// vehicle side's kinetic energy (the plate inertia reflected to the wheel changes).
pub fn trigger_entry(p: &Plant, tau_pre: f64, w_w: f64, w_f: f64) -> Entry {
    let tk = p.tau_kin(w_w, w_f);
    if (p.tau_min..=p.tau_max).contains(&tk) {
        // docs/model.md §5: the CVT matches the speeds and the run starts locked, no slip.
        // The CVT spins the vehicle-side plate from its speed at tau_pre to the
        // flywheel side's; the energy comes from the vehicle, w_f is untouched, so
        // nothing is lost (a collision at tau_pre would book a loss, and could push w_f
        // past w_f,max when the car sped up before the trigger).
        let (jv0, jk0) = p.inertias(Phase::Off, tau_pre);
        let (jv1, jk1) = p.inertias(Phase::Locked, tk);
        let e_v = jv0 * w_w * w_w + (jk0 - jk1) * w_f * w_f;
        if e_v > 0.0 {
            let ww = (e_v / jv1).sqrt();
            let tau = p.tau_kin(ww, w_f);
            if (p.tau_min..=p.tau_max).contains(&tau) {
                return Entry {
                    phase: Some(Phase::Locked),
                    tau,
                    w_w: ww,
                    w_f,
                    loss: 0.0,
                };
            }
        }
        let (ww, wf, loss) = lockup_jump(p, tau_pre, w_w, w_f);
        return Entry {
            phase: Some(Phase::Locked),
            tau: tau_pre,
            w_w: ww,
            w_f: wf,
            loss,
        };
    }
    let bound = p.slip_ratio();
    let (j_pre, _) = p.inertias(Phase::Off, tau_pre);
    let (j_slip, _) = p.inertias(Phase::Slip, bound);
    let ww = w_w * (j_pre / j_slip).sqrt();
    let s = p.slip(ww, w_f, bound);
    if s <= 0.0 {
        return Entry {
            phase: None,
            tau: tau_pre,
            w_w,
            w_f,
            loss: 0.0,
        };
    }
    if s <= p.lock_band {
        let (ww2, wf2, loss) = lockup_jump(p, bound, ww, w_f);
        return Entry {
            phase: Some(Phase::Locked),
            tau: bound,
            w_w: ww2,
            w_f: wf2,
            loss,
        };
    }
    Entry {
        phase: Some(Phase::Slip),
        tau: bound,
        w_w: ww,
        w_f,
        loss: 0.0,
    }
}

/// The vehicle alone from t = 0 to the trigger (docs/model.md §5, the lead-in): (w_w, w_f)
/// just before the trigger. The same integrator as [`simulate`], so the state is the one
/// a full run reaches.
pub fn lead_in(setup: &SimSetup, opts: &SimOptions) -> Result<(f64, f64), IntegrationError> {
    if setup.trigger_s <= 0.0 {
        return Ok((setup.w_w0, setup.w_f0));
    }
    let c = crate::sim::controller::Controller::Constant(0.0);
    let ctx = Ctx { s: setup, c: &c };
    let mode = Mode::pre_trigger(setup);
    let mut dp = integrator_for(setup, opts);
    let mut y = [0.0; N];
    y[W_W] = setup.w_w0;
    y[W_F] = setup.w_f0;
    let mut f = |tt: f64, yy: &[f64; N], dy: &mut [f64; N]| ctx.rhs(mode, tt, yy, dy);
    let mut g = |tt: f64, yy: &[f64; N], gg: &mut [f64; M]| ctx.events(mode, tt, yy, gg);
    let (t, _) = dp.integrate(&mut f, &mut g, &mut |_, _| {}, 0.0, &mut y, setup.trigger_s)?;
    if t < setup.trigger_s {
        // The car stopped before the trigger.
        y[W_W] = 0.0;
    }
    Ok((y[W_W], y[W_F]))
}

/// The lead-in, then the entry of [`trigger_entry`]: the state the KERS event starts
/// from.
pub fn state_at_trigger(setup: &SimSetup, opts: &SimOptions) -> Result<Entry, IntegrationError> {
    let p = &setup.plant;
    let tau_pre = Mode::pre_trigger(setup).tau;
    let (w_w, w_f) = lead_in(setup, opts)?;
    Ok(trigger_entry(p, tau_pre, w_w, w_f))
}
