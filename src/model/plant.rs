//! Kinematics and reflected inertias of one configuration (docs/model.md §1–2, report
//! eqs 1–13 and 22): the parameters reduced to the numbers a run needs, with the CFT
//! ratio and the gear chosen.

use serde::{Deserialize, Serialize};

use crate::error::InputError;
use crate::model::params::Params;
use crate::model::scalar::Scalar;

/// Width of the rev limiter's torque fade below the limit, as a fraction of the limit.
pub const REV_LIMITER_RAMP: f64 = 0.01;

/// Charge (regenerative braking, report §6.2.1) or discharge (boost, §6.2.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Regenerative braking: the clutch slows the car and spins the flywheel up.
    Charge,
    /// Boost: the flywheel drives the car, the engine at full throttle in its gear.
    Discharge,
}

impl Direction {
    /// The direction as problem files and reports write it: `charge` or `discharge`.
    pub fn name(self) -> &'static str {
        match self {
            Direction::Charge => "charge",
            Direction::Discharge => "discharge",
        }
    }
}

/// The two model formulations of docs/model.md §4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Formulation {
    /// docs/model.md §4.1: plates on both sides, friction brakes in parallel, energy conserved exactly.
    Consistent,
    /// docs/model.md §4.2: the report's eqs 38 and 41 as printed.
    Seed,
}

impl Formulation {
    /// The formulation as problem files and reports write it: `consistent` or `seed`.
    pub fn name(self) -> &'static str {
        match self {
            Formulation::Consistent => "consistent",
            Formulation::Seed => "seed",
        }
    }
}

/// How the friction brakes share the braking demand with a slipping clutch (docs/model.md §4.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Braking {
    /// The brakes carry the whole demand and the clutch torque comes on top (the report).
    Additive,
    /// The brakes carry only max(0, |T_b| - T_cl/(tau_f tau_max)).
    Blended,
}

/// Clutch state of the hybrid model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    /// Plates slipping, CVT held at the bound (tau_max charge, tau_min discharge).
    Slip,
    /// Plates locked, CVT at tau_kin.
    Locked,
    /// Clutch open, CVT frozen at its last ratio.
    Off,
}

impl Phase {
    /// The phase as trajectories write it: `slip`, `locked` or `off`.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Slip => "slip",
            Phase::Locked => "locked",
            Phase::Off => "off",
        }
    }
}

/// One configuration: every constant the right-hand side needs, in SI.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    /// Charge or discharge: which way the clutch passes the energy.
    pub direction: Direction,
    /// Which right-hand side: both plates modelled (docs/model.md §4.1) or the report's equations (§4.2).
    pub formulation: Formulation,
    /// How the brakes share the demand with a slipping clutch (used only on charge, in the
    /// consistent formulation).
    pub braking: Braking,
    /// Index of the CFT ratio in `Params::cft_ratios`, 0 = the smallest.
    pub cft_index: usize,
    /// Gear, 1-based as on the steering wheel.
    pub gear: usize,
    /// tau_f, the final drive ratio.
    pub tau_f: f64,
    /// tau_gb, the gearbox ratio of `gear`.
    pub tau_gb: f64,
    /// tau_k, the CFT ratio of `cft_index`.
    pub tau_k: f64,
    /// tau_min, lower end of the CVT range (the slip bound on discharge).
    pub tau_min: f64,
    /// tau_max, upper end of the CVT range (the slip bound on charge).
    pub tau_max: f64,
    /// J_veh at the wheel axis, plates excluded (or the override).
    pub j_veh: f64,
    /// J_c, one plate.
    pub j_c: f64,
    /// J_f.
    pub j_f: f64,
    /// k of eq 36.
    pub k: f64,
    /// d of eq 37.
    pub d: f64,
    /// |T_b| (eq 35), the braking demand at the wheels, > 0 as a magnitude.
    pub brake_demand: f64,
    /// T_a (eq 39).
    pub kers_torque: f64,
    /// F_N,max, upper end of the actuator range, N.
    pub f_max: f64,
    /// Slip lock band, rad/s: lock-up is declared once the slip falls inside it.
    pub lock_band: f64,
    /// w_f,max, the flywheel speed limit, rad/s (a charge ends there).
    pub wf_max: f64,
    /// w_f at which a discharge ends.
    pub wf_discharge_end: f64,
    /// Engine curve (a0, a1, a2) of eq 40 at the crankshaft: N m, N m s, N m s².
    pub engine: [f64; 3],
    /// Engine rev limit, rad/s of engine speed (docs/model.md §2).
    pub engine_speed_max: f64,
    /// R_w, m (for speeds at the edges).
    pub wheel_radius: f64,
}

impl Plant {
    /// The configuration of `params` with the CFT ratio `cft_index` (0-based) and `gear`
    /// (1-based). Fails with an [`InputError`] on `cft_index` or `gear` when either is out
    /// of range.
    pub fn new(
        params: &Params,
        direction: Direction,
        formulation: Formulation,
        braking: Braking,
        cft_index: usize,
        gear: usize,
    ) -> Result<Plant, InputError> {
        let n_cft = params.cft_ratios.len();
        let tau_k = *params.cft_ratios.get(cft_index).ok_or_else(|| {
            InputError::new(
                "cft_index",
                cft_index.to_string(),
                format!("must be 0 to {} (0 = smallest ratio)", n_cft - 1),
            )
        })?;
        if gear == 0 || gear > params.gear_ratios.len() {
            return Err(InputError::new(
                "gear",
                gear.to_string(),
                format!("must be 1 to {}", params.gear_ratios.len()),
            ));
        }
        let tau_gb = params.gear_ratios[gear - 1];
        let j_veh = params
            .inertia
            .vehicle_override_kgm2
            .unwrap_or_else(|| vehicle_inertia(params, tau_gb));
        let wf_max = params.flywheel_max_rad_s();
        Ok(Plant {
            direction,
            formulation,
            braking,
            cft_index,
            gear,
            tau_f: params.final_drive_ratio,
            tau_gb,
            tau_k,
            tau_min: params.cvt_ratio_min,
            tau_max: params.cvt_ratio_max,
            j_veh,
            j_c: params.inertia.clutch_plate_kgm2,
            j_f: params.inertia.flywheel_kgm2,
            k: params.clutch_k_m(),
            d: params.drag_d(),
            brake_demand: -params.braking_torque_nm(),
            kers_torque: params.kers_torque_nm,
            f_max: params.clutch.normal_force_max_n,
            lock_band: params.clutch.lock_band_rad_s,
            wf_max,
            wf_discharge_end: params.discharge_end_fraction * wf_max,
            engine: [
                params.engine.a0_nm,
                params.engine.a1_nm_s,
                params.engine.a2_nm_s2,
            ],
            engine_speed_max: params.engine_rev_limit_rad_s(),
            wheel_radius: params.wheel_radius_m,
        })
    }

    /// The CVT bound held while slipping: tau_max on charge, tau_min on discharge (docs/model.md §1).
    pub fn slip_ratio(&self) -> f64 {
        match self.direction {
            Direction::Charge => self.tau_max,
            Direction::Discharge => self.tau_min,
        }
    }

    /// tau_kin = w_w / (tau_f tau_k w_f), eq 22. Infinite for a flywheel at rest.
    pub fn tau_kin(&self, w_w: f64, w_f: f64) -> f64 {
        w_w / (self.tau_f * self.tau_k * w_f)
    }

    /// (w_cv, w_ck): plate speeds on the vehicle and the KERS side (eqs 1–5).
    #[inline]
    pub fn plate_speeds<S: Scalar>(&self, w_w: S, w_f: S, tau_cvt: f64) -> (S, S) {
        (w_w / (self.tau_f * tau_cvt), w_f * self.tau_k)
    }

    /// Slip s, positive while the clutch slips in the direction of the event:
    /// w_cv - w_ck on charge, w_ck - w_cv on discharge (docs/model.md §4).
    #[inline]
    pub fn slip<S: Scalar>(&self, w_w: S, w_f: S, tau_cvt: f64) -> S {
        let (w_cv, w_ck) = self.plate_speeds(w_w, w_f, tau_cvt);
        match self.direction {
            Direction::Charge => w_cv - w_ck,
            Direction::Discharge => w_ck - w_cv,
        }
    }

    /// (J_v, J_k): inertias reflected to the wheel and to the flywheel (docs/model.md §2).
    /// In the seed formulation there are no plates: (J_eq, J_f).
    pub fn inertias(&self, phase: Phase, tau_cvt: f64) -> (f64, f64) {
        self.inertias_of(phase, tau_cvt)
    }

    /// [`Plant::inertias`] for a CVT ratio that is itself a variable (the ratio frozen
    /// when the clutch opens depends on the state there, for the optimiser's Jacobian).
    #[inline]
    pub fn inertias_of<S: Scalar>(&self, phase: Phase, tau_cvt: S) -> (S, S) {
        let c = S::cst;
        match self.formulation {
            Formulation::Seed => (c(self.j_veh), c(self.j_f)),
            Formulation::Consistent => match phase {
                Phase::Slip | Phase::Off => {
                    let r = tau_cvt * self.tau_f;
                    (
                        c(self.j_c) / (r * r) + self.j_veh,
                        c(self.j_f + self.j_c * self.tau_k * self.tau_k),
                    )
                }
                Phase::Locked => (
                    c(self.j_veh),
                    c(self.j_f + 2.0 * self.j_c * self.tau_k * self.tau_k),
                ),
            },
        }
    }

    /// (J_eq,v, J_eq,k): the slip-phase inertias on the clutch axis (eqs 8–13).
    pub fn clutch_axis_inertias(&self, tau_cvt: f64) -> (f64, f64) {
        let (j_v, j_k) = self.inertias(Phase::Slip, tau_cvt);
        let r = self.tau_f * tau_cvt;
        (j_v * r * r, j_k / (self.tau_k * self.tau_k))
    }

    /// Kinetic energy (vehicle side, KERS side), J (docs/model.md §4.3).
    pub fn kinetic_energy(&self, phase: Phase, tau_cvt: f64, w_w: f64, w_f: f64) -> (f64, f64) {
        let (j_v, j_k) = self.inertias(phase, tau_cvt);
        (0.5 * j_v * w_w * w_w, 0.5 * j_k * w_f * w_f)
    }

    /// Engine torque at the wheels, T_e(w_e)/(tau_f tau_gb), T_e of eq 40 clamped at 0,
    /// times the rev limiter (docs/model.md §5): no torque at or above the limit, a linear
    /// fade over the last [`REV_LIMITER_RAMP`] of it. (The eq-40 curve of the default
    /// preset is already zero there.) A continuous limiter holds the engine at the limit
    /// where a hard cut would chatter.
    #[inline]
    pub fn engine_torque_at_wheels<S: Scalar>(&self, w_w: S) -> S {
        let r = self.tau_f * self.tau_gb;
        let w_e = w_w / r;
        let [a0, a1, a2] = self.engine;
        let t_e = (w_e * w_e * a2 + w_e * a1 + a0).max_s(S::cst(0.0));
        let ramp = REV_LIMITER_RAMP * self.engine_speed_max;
        let limiter = ((-w_e + self.engine_speed_max) / ramp)
            .max_s(S::cst(0.0))
            .min_s(S::cst(1.0));
        t_e * limiter / r
    }

    /// Engine speed w_e = w_w / (tau_f tau_gb), rad/s (eqs 1–4).
    pub fn engine_speed(&self, w_w: f64) -> f64 {
        w_w / (self.tau_f * self.tau_gb)
    }

    /// The wheel speed at which the engine reaches its rev limit in this gear, rad/s.
    pub fn rev_limit_wheel_speed(&self) -> f64 {
        self.engine_speed_max * self.tau_f * self.tau_gb
    }

    /// Capacity limit on the KERS torque at the wheels while locked (docs/model.md §4.1):
    /// T_kw <= k F_N,max / (tau_f tau_kin).
    pub fn locked_torque_capacity(&self, tau_kin: f64) -> f64 {
        self.k * self.f_max / (self.tau_f * tau_kin)
    }

    /// The KERS torque at the wheels the locked phase asks for by default:
    /// |T_b| on charge, T_a on discharge.
    pub fn locked_torque_demand(&self) -> f64 {
        match self.direction {
            Direction::Charge => self.brake_demand,
            Direction::Discharge => self.kers_torque,
        }
    }
}

/// J_veh = M R_w² + 4 J_w + J_e/(tau_f tau_gb)², the vehicle at the wheel axis with the
/// engine in gear (docs/model.md §2; report eq 8 reflected to the wheel).
pub fn vehicle_inertia(params: &Params, tau_gb: f64) -> f64 {
    let r = params.final_drive_ratio * tau_gb;
    params.mass_kg * params.wheel_radius_m.powi(2)
        + 4.0 * params.inertia.wheel_kgm2
        + params.inertia.engine_kgm2 / (r * r)
}
