//! Static analysis of the engagement (docs/model.md §3; report §5, eqs 14–28): the clutch
//! engagement as an inelastic collision of J_eq,v and J_eq,k on the clutch axis.
//!
//! Discharge from standstill (eqs 15–21) over w_f,0 in [0.3, 1] w_f,max; charge from a
//! flywheel at rest (eqs 23–28) over v_0 in [0, 360] km/h; each for tau_cvt in
//! {tau_min, tau_max} and every CFT ratio. The vehicle inertia is eq 8's (wheels and
//! engine included), whatever `inertia.vehicle_override_kgm2` says: that override
//! belongs to the dynamics of the seed formulation.

use serde::Serialize;

use crate::error::InputError;
use crate::model::params::{Params, Preset};
use crate::model::plant::{vehicle_inertia, Direction};
use crate::units::{kmh_to_m_s, m_s_to_kmh, rad_s_to_rpm};

/// Highest initial speed of the charge analysis, km/h (report §5.2).
pub const CHARGE_SPEED_MAX_KMH: f64 = 360.0;
/// Lowest initial flywheel speed of the discharge analysis, fraction of w_f,max (report §5.1).
pub const DISCHARGE_WF_MIN_FRACTION: f64 = 0.3;

/// Samples per curve of `kers-opt static` (every 2 km/h from 0 to 360 km/h for a charge).
pub const CURVE_POINTS: usize = 181;

/// One point of a curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StaticPoint {
    /// Discharge: w_f,0 in rpm. Charge: v_0 in km/h.
    pub x: f64,
    /// The CVT ratio of the curve.
    pub tau_cvt: f64,
    /// Index of the CFT ratio, 0 = the smallest.
    pub cft_index: usize,
    /// tau_k, the CFT ratio of `cft_index`.
    pub tau_k: f64,
    /// Discharge: vehicle energy gained (eq 19). Charge: flywheel energy gained (eq 26). J.
    pub energy_j: f64,
    /// Discharge: vehicle speed gained, km/h (eq 21). Charge: flywheel speed, rpm (eq 28).
    pub speed: f64,
    /// Charge: energy over the full-charge energy 1/2 J_f w_f,max². Discharge: energy
    /// over the flywheel's initial energy.
    pub fraction: f64,
}

/// Everything `kers-opt static` prints and plots.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StaticAnalysis {
    /// Charge (flywheel at rest, over v_0) or discharge (car at standstill, over w_f,0).
    pub mode: Direction,
    /// The gear whose engine inertia J_veh includes (eq 8), 1-based.
    pub gear: usize,
    /// The CVT curve the engagement can really use: the bound nearer to the kinematic
    /// ratio at the start (tau_kin = 0 from standstill, infinite from a flywheel at rest).
    pub feasible_tau_cvt: f64,
    /// Best CFT ratio on the feasible curve (largest energy transfer; the ranking does
    /// not depend on w_f,0 or v_0 since the energy scales with their square).
    pub best_cft_index: usize,
    /// tau_k of `best_cft_index`.
    pub best_tau_k: f64,
    /// Charge: the recharge fraction at 360 km/h on the feasible curve with the best ratio.
    pub max_recharge_fraction: Option<f64>,
    /// Discharge: the largest speed gain from standstill (w_f,0 = w_f,max), km/h.
    pub max_speed_gain_kmh: Option<f64>,
    /// Energy transfer of each CFT ratio at the top of the range on the feasible curve.
    pub energy_by_cft_j: Vec<f64>,
    /// Curves over w_f,0 or v_0: every tau_cvt bound × every ratio.
    pub curves: Vec<StaticPoint>,
    /// The bivariate view at the top of the range: energy over tau_cvt for each ratio.
    pub bivariate: Vec<StaticPoint>,
}

/// What `kers-opt static --json` prints, its list of files aside: the results of an
/// analysis without its curves.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StaticSummary {
    /// `charge` or `discharge`.
    pub mode: &'static str,
    /// The parameter preset: `default` or `seed`.
    pub preset: &'static str,
    /// See [`StaticAnalysis::gear`].
    pub gear: usize,
    /// See [`StaticAnalysis::feasible_tau_cvt`].
    pub feasible_tau_cvt: f64,
    /// See [`StaticAnalysis::best_cft_index`].
    pub best_cft_index: usize,
    /// See [`StaticAnalysis::best_tau_k`].
    pub best_tau_k: f64,
    /// See [`StaticAnalysis::max_recharge_fraction`].
    pub max_recharge_fraction: Option<f64>,
    /// See [`StaticAnalysis::max_speed_gain_kmh`].
    pub max_speed_gain_kmh: Option<f64>,
    /// See [`StaticAnalysis::energy_by_cft_j`].
    pub energy_by_cft_j: Vec<f64>,
}

impl StaticSummary {
    /// The summary of analysis `a` of the parameters of `preset`.
    pub fn of(a: &StaticAnalysis, preset: Preset) -> StaticSummary {
        StaticSummary {
            mode: a.mode.name(),
            preset: preset.name(),
            gear: a.gear,
            feasible_tau_cvt: a.feasible_tau_cvt,
            best_cft_index: a.best_cft_index,
            best_tau_k: a.best_tau_k,
            max_recharge_fraction: a.max_recharge_fraction,
            max_speed_gain_kmh: a.max_speed_gain_kmh,
            energy_by_cft_j: a.energy_by_cft_j.clone(),
        }
    }
}

/// Clutch-axis inertias (J_eq,v, J_eq,k) of eqs 8 and 12 for one CVT and CFT ratio.
pub fn clutch_axis_inertias(params: &Params, tau_gb: f64, tau_cvt: f64, tau_k: f64) -> (f64, f64) {
    let r = params.final_drive_ratio * tau_cvt;
    let j_c = params.inertia.clutch_plate_kgm2;
    (
        vehicle_inertia(params, tau_gb) * r * r + j_c,
        j_c + params.inertia.flywheel_kgm2 / (tau_k * tau_k),
    )
}

/// Eqs 14–21: vehicle energy and speed gained from standstill by engaging a flywheel
/// turning at `w_f0` (rad/s). Returns (ΔE_vehicle in J, v_f in m/s).
pub fn discharge_gain(
    params: &Params,
    tau_gb: f64,
    tau_cvt: f64,
    tau_k: f64,
    w_f0: f64,
) -> (f64, f64) {
    let (jv, jk) = clutch_axis_inertias(params, tau_gb, tau_cvt, tau_k);
    let w_c = jk * tau_k * w_f0 / (jv + jk);
    let v = params.final_drive_ratio * tau_cvt * params.wheel_radius_m * w_c;
    (0.5 * params.mass_kg * v * v, v)
}

/// Eqs 23–28: flywheel energy and speed gained by engaging a flywheel at rest with a car
/// at `v0` (m/s). Returns (ΔE_kers in J, w_f,f in rad/s).
pub fn charge_gain(params: &Params, tau_gb: f64, tau_cvt: f64, tau_k: f64, v0: f64) -> (f64, f64) {
    let (jv, jk) = clutch_axis_inertias(params, tau_gb, tau_cvt, tau_k);
    let w_cv = v0 / (params.wheel_radius_m * params.final_drive_ratio * tau_cvt);
    let w_f = jv * w_cv / (jv + jk) / tau_k;
    (0.5 * params.inertia.flywheel_kgm2 * w_f * w_f, w_f)
}

/// Runs the static analysis with `points` samples per curve.
pub fn analyse(
    params: &Params,
    mode: Direction,
    gear: usize,
    points: usize,
) -> Result<StaticAnalysis, InputError> {
    if gear == 0 || gear > params.gear_ratios.len() {
        return Err(InputError::new(
            "--gear",
            gear.to_string(),
            format!("must be 1 to {}", params.gear_ratios.len()),
        ));
    }
    let points = points.max(2);
    let tau_gb = params.gear_ratios[gear - 1];
    let wf_max = params.flywheel_max_rad_s();
    let e_full = 0.5 * params.inertia.flywheel_kgm2 * wf_max * wf_max;
    let bounds = [params.cvt_ratio_min, params.cvt_ratio_max];
    // From standstill tau_kin = 0 (below the range); from a flywheel at rest it is
    // infinite (above): the CVT must sit at the bound it starts beyond (report §5).
    let feasible_tau_cvt = match mode {
        Direction::Discharge => params.cvt_ratio_min,
        Direction::Charge => params.cvt_ratio_max,
    };
    let point = |x_si: f64, tau_cvt: f64, j: usize| -> StaticPoint {
        let tau_k = params.cft_ratios[j];
        match mode {
            Direction::Discharge => {
                let (e, v) = discharge_gain(params, tau_gb, tau_cvt, tau_k, x_si);
                let e0 = 0.5 * params.inertia.flywheel_kgm2 * x_si * x_si;
                StaticPoint {
                    x: rad_s_to_rpm(x_si),
                    tau_cvt,
                    cft_index: j,
                    tau_k,
                    energy_j: e,
                    speed: m_s_to_kmh(v),
                    fraction: e / e0,
                }
            }
            Direction::Charge => {
                let (e, w) = charge_gain(params, tau_gb, tau_cvt, tau_k, x_si);
                StaticPoint {
                    x: m_s_to_kmh(x_si),
                    tau_cvt,
                    cft_index: j,
                    tau_k,
                    energy_j: e,
                    speed: rad_s_to_rpm(w),
                    fraction: e / e_full,
                }
            }
        }
    };
    let (x_lo, x_hi) = match mode {
        Direction::Discharge => (DISCHARGE_WF_MIN_FRACTION * wf_max, wf_max),
        Direction::Charge => (0.0, kmh_to_m_s(CHARGE_SPEED_MAX_KMH)),
    };
    let xs: Vec<f64> = (0..points)
        .map(|i| x_lo + (x_hi - x_lo) * i as f64 / (points - 1) as f64)
        .collect();
    let n_cft = params.cft_ratios.len();
    let mut curves = Vec::with_capacity(2 * n_cft * points);
    for &tau_cvt in &bounds {
        for j in 0..n_cft {
            for &x in &xs {
                curves.push(point(x, tau_cvt, j));
            }
        }
    }
    let energy_by_cft_j: Vec<f64> = (0..n_cft)
        .map(|j| point(x_hi, feasible_tau_cvt, j).energy_j)
        .collect();
    let best_cft_index =
        energy_by_cft_j
            .iter()
            .enumerate()
            .fold(0, |b, (j, &e)| if e > energy_by_cft_j[b] { j } else { b });
    let mut bivariate = Vec::with_capacity(n_cft * points);
    for j in 0..n_cft {
        for i in 0..points {
            let tau = bounds[0] + (bounds[1] - bounds[0]) * i as f64 / (points - 1) as f64;
            bivariate.push(point(x_hi, tau, j));
        }
    }
    let best = point(x_hi, feasible_tau_cvt, best_cft_index);
    Ok(StaticAnalysis {
        mode,
        gear,
        feasible_tau_cvt,
        best_cft_index,
        best_tau_k: params.cft_ratios[best_cft_index],
        max_recharge_fraction: (mode == Direction::Charge).then_some(best.fraction),
        max_speed_gain_kmh: (mode == Direction::Discharge).then_some(best.speed),
        energy_by_cft_j,
        curves,
        bivariate,
    })
}
