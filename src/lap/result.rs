//! What a lap run gives (docs/lap.md §6): per strategy the lap time, the energy ledger,
//! a row per zone and the trace over distance. SI units; the writers convert at the edges.

use serde::Serialize;

use crate::lap::settings::{Mode, Strategy};

/// A braking zone (a possible harvest) or an acceleration zone (a possible deploy).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ZoneKind {
    /// The car brakes at the tyres' limit: a charge.
    Braking,
    /// From the end of a braking zone to the start of the next: a discharge.
    Acceleration,
}

/// What limited the KERS in a zone, or the lap's result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Binding {
    /// The rules' energy per lap (400 kJ released).
    EnergyRule,
    /// The rules' power at the driveline (60 kW), in the slip phase or locked.
    PowerCap,
    /// The KERS torque limit T_a at the wheels (deploy).
    TorqueLimit,
    /// The clutch's capacity k F_N,max.
    ClutchCapacity,
    /// The flywheel at w_f,max (harvest).
    FlywheelFull,
    /// The flywheel's speed no longer reaches the wheels through the CVT's range
    /// (harvest: tau_kin at tau_min; deploy: tau_kin at tau_max).
    CvtRange,
    /// The zone ended first.
    ZoneEnd,
    /// The strategy's own target (harvest or deploy amount) was reached.
    Target,
    /// The braking demand at the wheels (harvest) or the tyres' grip (deploy).
    Tyres,
    /// Not engaged.
    Idle,
}

impl Binding {
    /// The limit as reports write it.
    pub fn describe(self) -> &'static str {
        match self {
            Binding::EnergyRule => "the rules' energy per lap",
            Binding::PowerCap => "the rules' power cap",
            Binding::TorqueLimit => "the KERS torque limit T_a",
            Binding::ClutchCapacity => "the clutch capacity k F_N,max",
            Binding::FlywheelFull => "the flywheel's speed limit",
            Binding::CvtRange => "the CVT's ratio range",
            Binding::ZoneEnd => "the zone's end",
            Binding::Target => "the strategy's target",
            Binding::Tyres => "the tyres (braking demand or grip)",
            Binding::Idle => "nothing deployed",
        }
    }
}

/// What a strategy decided in one zone.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Decision {
    /// The KERS stays disengaged.
    Idle,
    /// Harvest on a CFT ratio up to a stored energy.
    Harvest {
        /// CFT ratio index (0 = the smallest); `None` for the lossless source.
        cft_index: Option<usize>,
        /// Stored energy at which the harvest stops, J.
        target_stored_j: f64,
    },
    /// Deploy on a CFT ratio from a point, down to a stored energy or an amount.
    Deploy {
        /// CFT ratio index; `None` for the lossless source.
        cft_index: Option<usize>,
        /// Distance from the line where deployment starts, m.
        start_m: f64,
        /// Energy released to the driveline at most, J.
        amount_j: f64,
        /// Stored energy at which the deploy stops, J (0 for the lossless source).
        floor_stored_j: f64,
    },
}

/// One zone of the re-simulated lap (a row of lap.csv).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ZoneRow {
    /// Zones numbered from the line, 0-based.
    pub index: usize,
    /// Braking (harvest) or acceleration (deploy).
    pub kind: ZoneKind,
    /// Where the zone starts and ends, m from the line.
    pub s_from_m: f64,
    /// See `s_from_m`.
    pub s_to_m: f64,
    /// Speed at the zone's start and end, m/s.
    pub entry_speed_m_s: f64,
    /// See `entry_speed_m_s`.
    pub exit_speed_m_s: f64,
    /// The strategy's decision.
    pub decision: Decision,
    /// Energy taken from the driveline, J.
    pub harvested_j: f64,
    /// Energy released to the driveline, J.
    pub deployed_j: f64,
    /// Clutch slip loss (slip phase and lock-up), J.
    pub slip_loss_j: f64,
    /// Time gained in the zone against the lap without the KERS, s (> 0 faster).
    pub time_gained_s: f64,
    /// What ended or limited the event.
    pub binding: Binding,
}

/// The energy ledger of a lap (docs/lap.md §4): energy taken from the
/// driveline (through the clutch, and straight into the vehicle-side plate) = change in
/// stored energy (the flywheel and both plates) + energy deployed + slip losses +
/// spin-down, J.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct LapLedger {
    /// Energy taken from the driveline through the clutch in harvest.
    pub taken_j: f64,
    /// Energy the driveline puts straight into the KERS: the CVT turning the vehicle-side
    /// plate while the plates are apart (to its engaging speed, with the wheels while the
    /// clutch slips, towards its slowest after), and the car's share of the lock-up jumps
    /// (< 0 where the plate gives it back).
    pub plate_drive_j: f64,
    /// Stored energy (the flywheel and both plates) at the lap's end less its start.
    pub stored_change_j: f64,
    /// Energy released to the driveline through the clutch.
    pub deployed_j: f64,
    /// Clutch slip losses, harvest and deploy.
    pub slip_loss_j: f64,
    /// Spin-down losses of the flywheel.
    pub spin_down_j: f64,
    /// taken + plate drive - (stored change + deployed + slip + spin-down).
    pub imbalance_j: f64,
    /// Energy the CFT's shifts move between the flywheel and the plates, counted both
    /// ways: the shifts are lossless, as in the event models, and this is the energy
    /// a real shift's clutches would slip on (docs/lap.md §4). Not a term of the ledger.
    pub shift_work_j: f64,
}

/// The re-simulated lap over distance, one entry per track point.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct LapTrace {
    /// Distance from the line, m.
    pub s_m: Vec<f64>,
    /// Speed, m/s.
    pub v_m_s: Vec<f64>,
    /// Gear.
    pub gear: Vec<usize>,
    /// KERS power at the driveline through the clutch over the segment that starts here
    /// (docs/lap.md §4), W: > 0 deploy, < 0 harvest.
    pub kers_power_w: Vec<f64>,
    /// Stored energy (the flywheel and both clutch plates), J.
    pub stored_j: Vec<f64>,
}

/// The energy moved under one limit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct LimitShare {
    /// The limit.
    pub binding: Binding,
    /// Energy moved while it held, J.
    pub energy_j: f64,
    /// Its share of all the energy moved that way (0 to 1).
    pub share: f64,
}

/// One strategy on the lap.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StrategyRun {
    /// Which strategy.
    pub strategy: Strategy,
    /// The re-simulated lap time, s.
    pub lap_time_s: f64,
    /// The lap time without the KERS less this one, s (> 0 faster).
    pub gain_s: f64,
    /// Energy taken from the driveline, J.
    pub harvested_j: f64,
    /// Energy released to the driveline, J (at most the rules' energy per lap).
    pub deployed_j: f64,
    /// Clutch slip losses, J.
    pub slip_loss_j: f64,
    /// Stored energy at the line at the lap's start, J.
    pub stored_start_j: f64,
    /// Stored energy at the line at the lap's end, J (= the start on a race lap, within
    /// `periodicity_error_j`).
    pub stored_end_j: f64,
    /// |stored end - stored start| on a race lap, J (0 on qualifying, not periodic).
    pub periodicity_error_j: f64,
    /// The lap's energy ledger.
    pub ledger: LapLedger,
    /// The highest KERS power at the driveline over the lap, W.
    pub peak_power_w: f64,
    /// The highest deploy torque at the wheels over T_a (<= 1; 0 for the lossless source).
    pub peak_torque_ratio: f64,
    /// What limits the gain most: the rules' energy when it is used up, else what held
    /// the deploy torque below more for most of the energy released.
    pub binding: Binding,
    /// What held the KERS's torque below more while it deployed, by the share of the
    /// energy released under each limit (T_a, the power cap, the tyres, the clutch).
    pub deploy_limits: Vec<LimitShare>,
    /// The same while it harvested (the power cap, the brakes' share, the clutch).
    pub harvest_limits: Vec<LimitShare>,
    /// A row per zone.
    pub zones: Vec<ZoneRow>,
    /// The lap over distance.
    pub trace: LapTrace,
    /// The optimiser's own prediction of the gain, s (optimal and ideal only).
    pub predicted_gain_s: Option<f64>,
    /// Fixed-point iterations of the speed profile and zones (optimal and ideal only).
    pub iterations: usize,
    /// The baseline whose plan the optimal strategy adopted, where its own grid's plan
    /// re-simulated slower (`None`: its own plan, and for every other strategy).
    pub plan_from: Option<Strategy>,
}

/// A track's description in a result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackInfo {
    /// The race line's name.
    pub name: String,
    /// Its source and licence as the file states them.
    pub source: String,
    /// Length, m.
    pub length_m: f64,
    /// Points.
    pub points: usize,
    /// Width of the curvature's moving average, m.
    pub curvature_window_m: f64,
    /// x, m, of every point (for the track map).
    pub x_m: Vec<f64>,
    /// y, m, of every point.
    pub y_m: Vec<f64>,
    /// Smoothed curvature, 1/m.
    pub kappa_1_m: Vec<f64>,
}

/// Every strategy asked for on one lap.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LapResult {
    /// The problem's name.
    pub problem: String,
    /// The race line.
    pub track: TrackInfo,
    /// Race or qualifying.
    pub mode: Mode,
    /// The rules' power at the driveline, W.
    pub power_cap_w: f64,
    /// The rules' energy released per lap, J.
    pub energy_per_lap_j: f64,
    /// The lap without the KERS, s.
    pub no_kers_lap_time_s: f64,
    /// The strategies asked for, in [`Strategy::ALL`]'s order.
    pub runs: Vec<StrategyRun>,
    /// The fastest baseline (fcfb, lbp, ls) among those run.
    pub best_baseline: Option<Strategy>,
    /// optimal's lap time gain over the best baseline, s.
    pub optimal_over_best_baseline_s: Option<f64>,
    /// ideal's gain less optimal's, s (the gap to the bound).
    pub optimal_gap_to_ideal_s: Option<f64>,
}

impl LapResult {
    /// The run of `strategy`, if it was asked for.
    pub fn run(&self, strategy: Strategy) -> Option<&StrategyRun> {
        self.runs.iter().find(|r| r.strategy == strategy)
    }
}
