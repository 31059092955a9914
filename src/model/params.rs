//! Physical parameters (docs/model.md §2), one typed struct with two presets.
//!
//! Field names carry their unit. Everything the report printed is taken from its
//! Tables 1 and 2; what it left out comes from the authors' model files or is decided in
//! docs/model.md §2, and each field's doc comment says which.

use serde::{Deserialize, Serialize};

use crate::error::{short_number, InputError};
use crate::units::rpm_to_rad_s;

/// Which set of defaults a problem starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// docs/model.md §2 tables: J_c = 0.01 kg m², J_veh with wheels and engine.
    Default,
    /// The values behind the report's figures (docs/model.md §4.2): J_c = 0.1 kg m²,
    /// J_f = 0.025 kg m², J_eq = M R_w², T_b = -2457 N m (the seed-charge problem also starts
    /// the flywheel at 1e-4 rad/s, in its scenario).
    Seed,
}

impl Preset {
    /// The preset as a problem file names it: `default` or `seed`.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Default => "default",
            Preset::Seed => "seed",
        }
    }
}

/// Rotational inertias, kg m².
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Inertias {
    /// J_w, one wheel (the car has four). Report Table 1.
    pub wheel_kgm2: f64,
    /// J_e, engine, coupled through the gearbox in both phases. Report Table 1.
    pub engine_kgm2: f64,
    /// J_c, one clutch plate (one on each side). docs/model.md §2 takes 0.01; the report's
    /// table prints 0.1 (kept by the seed preset).
    pub clutch_plate_kgm2: f64,
    /// J_f, flywheel. Report Table 1 (0.026); the authors' files use 0.025 (seed).
    pub flywheel_kgm2: f64,
    /// Overrides the vehicle inertia at the wheel axis, J_veh. `null`: computed as
    /// M R_w² + 4 J_w + J_e/(tau_f tau_gb)². The seed preset sets M R_w² ("neglecting
    /// engine and wheels inertias", docs/model.md §4.2) for the dynamics only.
    pub vehicle_override_kgm2: Option<f64>,
}

/// Clutch (report eq 36, docs/model.md §2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Clutch {
    /// R_cl, plate radius, m (authors' model files).
    pub plate_radius_m: f64,
    /// mu_d, dynamic friction coefficient (authors' model files).
    pub friction_coefficient: f64,
    /// Upper end of the actuator range F_N in [0, F_N,max], N (authors' saturation block).
    pub normal_force_max_n: f64,
    /// Slip lock band, rad/s: lock-up is declared when the slip falls inside it
    /// (Karnopp-style stick band, docs/model.md §2).
    pub lock_band_rad_s: f64,
}

/// Aerodynamic drag, T_aero = d w_w² with d = 1/2 rho C_x S_f R_w³ (report eq 37).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Aero {
    /// rho, air density, kg/m³.
    pub air_density_kg_m3: f64,
    /// C_x, drag coefficient.
    pub drag_coefficient: f64,
    /// S_f, frontal area, m².
    pub frontal_area_m2: f64,
}

/// Engine torque at the crankshaft, T_e = a0 + a1 w_e + a2 w_e², clamped at >= 0 (eq 40).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EngineCurve {
    /// a0, N m.
    pub a0_nm: f64,
    /// a1, N m s (per rad/s of engine speed).
    pub a1_nm_s: f64,
    /// a2, N m s² (per (rad/s)² of engine speed).
    pub a2_nm_s2: f64,
}

/// Clutch actuator dynamics. Used only where a problem asks for a rate limit
/// (`constraints.rate_limit`, Fdot_max; docs/model.md §2 takes 200 kN/s, a hydraulic actuator
/// reaching full force in 50 ms).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Actuator {
    /// Time constant of the force loop, s, behind the rate limit in the simulator. The
    /// simulator models a rate-limited actuator as dF/dt = clamp((F_cmd - F)/T, ±Fdot_max):
    /// a pure rate limiter would chatter. 2 ms (an 80 Hz force loop) keeps the lag under
    /// 1 % of F_N,max at the slip rates of a charge.
    pub time_constant_s: f64,
}

/// All model parameters, SI. Every one can be overridden in a problem file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// M, vehicle mass, kg. Report Table 1.
    pub mass_kg: f64,
    /// R_w, wheel radius, m. Report Table 1.
    pub wheel_radius_m: f64,
    /// Rotational inertias of the wheels, engine, clutch plates and flywheel.
    pub inertia: Inertias,
    /// tau_f, final drive (output over input speed). Report Table 1: 1/4.38.
    pub final_drive_ratio: f64,
    /// tau_gb for gears 1..7, report Table 2 (1/3.08 ... 1/0.69).
    pub gear_ratios: Vec<f64>,
    /// CFT ratios tau_k,j = (1/12) 11^(j/7), j = 0..7: a 2x2x2 CFT with binary-weighted
    /// stages spanning the report's 1/12 ... 11/12 (docs/model.md §2).
    pub cft_ratios: Vec<f64>,
    /// tau_min, lower end of the CVT (Torotrak) range. Report Table 1.
    pub cvt_ratio_min: f64,
    /// tau_max, upper end of the CVT range. Report Table 1.
    pub cvt_ratio_max: f64,
    /// w_f,max, flywheel speed limit, rpm (report §5.1).
    pub flywheel_max_rpm: f64,
    /// The dry clutch: plate, friction, actuator range and lock band (report eq 36).
    pub clutch: Clutch,
    /// Aerodynamic drag (report eq 37).
    pub aero: Aero,
    /// Engine torque curve (report eq 40). The engine drives the car only on discharge;
    /// on charge it gives no torque.
    pub engine: EngineCurve,
    /// g, m/s².
    pub gravity_m_s2: f64,
    /// Braking demand at the wheels as a fraction of the weight: T_b = -b M g R_w (eq 35).
    pub braking_fraction_of_weight: f64,
    /// Overrides T_b, N m at the wheels (negative). The seed preset sets -2457.
    pub braking_torque_override_nm: Option<f64>,
    /// T_a, KERS torque at the wheels during discharge, N m (authors' files; eq 39 with
    /// M_K = 74 kg).
    pub kers_torque_nm: f64,
    /// The discharge ends when w_f falls to this fraction of w_f,max (report §6.2.2).
    pub discharge_end_fraction: f64,
    /// Clutch actuator dynamics, used only where a problem asks for a rate limit.
    pub actuator: Actuator,
    /// Engine rev limit, rpm (docs/model.md §2: the 2009–2013 F1 limit, 18 000 rpm). A gear is
    /// admissible at a speed only if its engine speed w_w / (tau_f tau_gb) lies within
    /// it (docs/model.md §5); during an event the engine gives no torque above it (a rev limiter).
    #[serde(default = "default_rev_limit_rpm")]
    pub engine_rev_limit_rpm: f64,
}

fn default_rev_limit_rpm() -> f64 {
    18_000.0
}

impl Params {
    /// The defaults of docs/model.md §2.
    pub fn default_preset() -> Self {
        Params {
            mass_kg: 770.0,
            wheel_radius_m: 0.33,
            inertia: Inertias {
                wheel_kgm2: 0.49,
                engine_kgm2: 0.3,
                clutch_plate_kgm2: 0.01,
                flywheel_kgm2: 0.026,
                vehicle_override_kgm2: None,
            },
            final_drive_ratio: 1.0 / 4.38,
            gear_ratios: [3.08, 2.18, 1.63, 1.29, 1.03, 0.84, 0.69]
                .iter()
                .map(|r| 1.0 / r)
                .collect(),
            cft_ratios: (0..8)
                .map(|j| (1.0 / 12.0) * 11f64.powf(j as f64 / 7.0))
                .collect(),
            cvt_ratio_min: 0.4,
            cvt_ratio_max: 2.5,
            flywheel_max_rpm: 64_500.0,
            clutch: Clutch {
                plate_radius_m: 0.18,
                friction_coefficient: 0.4,
                normal_force_max_n: 10_000.0,
                lock_band_rad_s: 0.5,
            },
            aero: Aero {
                air_density_kg_m3: 1.2,
                drag_coefficient: 0.9,
                frontal_area_m2: 1.5,
            },
            engine: EngineCurve {
                a0_nm: 88.5,
                a1_nm_s: 1.4,
                a2_nm_s2: -8.36e-4,
            },
            gravity_m_s2: 9.81,
            braking_fraction_of_weight: 0.9,
            braking_torque_override_nm: None,
            kers_torque_nm: 240.0,
            discharge_end_fraction: 0.3,
            actuator: Actuator {
                time_constant_s: 0.002,
            },
            engine_rev_limit_rpm: default_rev_limit_rpm(),
        }
    }

    /// The report's values (docs/model.md §4.2).
    pub fn seed_preset() -> Self {
        let mut p = Self::default_preset();
        p.inertia.clutch_plate_kgm2 = 0.1;
        p.inertia.flywheel_kgm2 = 0.025;
        p.inertia.vehicle_override_kgm2 = Some(p.mass_kg * p.wheel_radius_m * p.wheel_radius_m);
        p.braking_torque_override_nm = Some(-2457.0);
        p
    }

    /// The parameters of `preset`: [`Params::default_preset`] or [`Params::seed_preset`].
    pub fn preset(preset: Preset) -> Self {
        match preset {
            Preset::Default => Self::default_preset(),
            Preset::Seed => Self::seed_preset(),
        }
    }

    /// k = 4/3 R_cl mu_d, the equivalent clutch radius of eq 36, m.
    pub fn clutch_k_m(&self) -> f64 {
        4.0 / 3.0 * self.clutch.plate_radius_m * self.clutch.friction_coefficient
    }

    /// d = 1/2 rho C_x S_f R_w³ (eq 37), N m s².
    pub fn drag_d(&self) -> f64 {
        0.5 * self.aero.air_density_kg_m3
            * self.aero.drag_coefficient
            * self.aero.frontal_area_m2
            * self.wheel_radius_m.powi(3)
    }

    /// T_b (eq 35), negative, N m at the wheels.
    pub fn braking_torque_nm(&self) -> f64 {
        self.braking_torque_override_nm.unwrap_or(
            -self.braking_fraction_of_weight
                * self.mass_kg
                * self.gravity_m_s2
                * self.wheel_radius_m,
        )
    }

    /// w_f,max, the flywheel speed limit, rad/s.
    pub fn flywheel_max_rad_s(&self) -> f64 {
        rpm_to_rad_s(self.flywheel_max_rpm)
    }

    /// The engine rev limit, rad/s.
    pub fn engine_rev_limit_rad_s(&self) -> f64 {
        rpm_to_rad_s(self.engine_rev_limit_rpm)
    }

    /// Checks every field: finite, in range, consistent. The first problem found is
    /// returned with its JSON path below `params`.
    pub fn validate(&self) -> Result<(), InputError> {
        // Physical ranges, generous (a kart to a truck, a toy flywheel to a bus's), so
        // that a typo such as 7.7e5 kg is refused instead of silently simulated; outside
        // them the integrator would still run, on numbers that mean nothing.
        let ranged = [
            ("mass_kg", self.mass_kg, 1.0, 1e5),
            ("wheel_radius_m", self.wheel_radius_m, 0.01, 5.0),
            (
                "inertia.flywheel_kgm2",
                self.inertia.flywheel_kgm2,
                1e-4,
                100.0,
            ),
            ("inertia.wheel_kgm2", self.inertia.wheel_kgm2, 0.0, 1e3),
            ("inertia.engine_kgm2", self.inertia.engine_kgm2, 0.0, 1e3),
            (
                "inertia.clutch_plate_kgm2",
                self.inertia.clutch_plate_kgm2,
                0.0,
                10.0,
            ),
            ("final_drive_ratio", self.final_drive_ratio, 1e-3, 100.0),
            ("cvt_ratio_min", self.cvt_ratio_min, 1e-3, 100.0),
            ("cvt_ratio_max", self.cvt_ratio_max, 1e-3, 100.0),
            ("flywheel_max_rpm", self.flywheel_max_rpm, 100.0, 2e5),
            (
                "clutch.plate_radius_m",
                self.clutch.plate_radius_m,
                1e-3,
                2.0,
            ),
            (
                "clutch.friction_coefficient",
                self.clutch.friction_coefficient,
                1e-3,
                2.0,
            ),
            // Up to 1e9 N: a huge force makes the engagement the instantaneous
            // collision of the static analysis (report §8), a test of both.
            (
                "clutch.normal_force_max_n",
                self.clutch.normal_force_max_n,
                1.0,
                1e9,
            ),
            (
                "clutch.lock_band_rad_s",
                self.clutch.lock_band_rad_s,
                1e-9,
                100.0,
            ),
            (
                "aero.air_density_kg_m3",
                self.aero.air_density_kg_m3,
                0.0,
                10.0,
            ),
            (
                "aero.drag_coefficient",
                self.aero.drag_coefficient,
                0.0,
                5.0,
            ),
            ("aero.frontal_area_m2", self.aero.frontal_area_m2, 0.0, 20.0),
            ("gravity_m_s2", self.gravity_m_s2, 0.1, 100.0),
            (
                "braking_fraction_of_weight",
                self.braking_fraction_of_weight,
                0.0,
                5.0,
            ),
            ("kers_torque_nm", self.kers_torque_nm, 0.0, 1e5),
            (
                "engine_rev_limit_rpm",
                self.engine_rev_limit_rpm,
                100.0,
                1e5,
            ),
            (
                "actuator.time_constant_s",
                self.actuator.time_constant_s,
                1e-5,
                10.0,
            ),
        ];
        for (path, v, lo, hi) in ranged {
            check_range(path, v, lo, hi)?;
        }
        for (path, v) in [
            ("engine.a0_nm", self.engine.a0_nm),
            ("engine.a1_nm_s", self.engine.a1_nm_s),
            ("engine.a2_nm_s2", self.engine.a2_nm_s2),
        ] {
            check_finite(path, v)?;
        }
        if let Some(j) = self.inertia.vehicle_override_kgm2 {
            check_range("inertia.vehicle_override_kgm2", j, 1e-3, 1e7)?;
        }
        if let Some(tb) = self.braking_torque_override_nm {
            check_range("braking_torque_override_nm", tb, -1e6, 0.0)?;
            if tb > 0.0 {
                return Err(InputError::range(
                    "braking_torque_override_nm",
                    tb,
                    "a braking torque is <= 0 at the wheels",
                ));
            }
        }
        if self.cvt_ratio_min >= self.cvt_ratio_max {
            return Err(InputError::range(
                "cvt_ratio_min",
                self.cvt_ratio_min,
                &format!("must be < cvt_ratio_max = {}", self.cvt_ratio_max),
            ));
        }
        check_ratio_list("gear_ratios", &self.gear_ratios)?;
        check_ratio_list("cft_ratios", &self.cft_ratios)?;
        let f = self.discharge_end_fraction;
        check_finite("discharge_end_fraction", f)?;
        if !(f > 0.0 && f < 1.0) {
            return Err(InputError::range(
                "discharge_end_fraction",
                f,
                "must be in (0, 1)",
            ));
        }
        Ok(())
    }
}

fn check_finite(path: &str, v: f64) -> Result<(), InputError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(InputError::range(path, v, "must be a finite number"))
    }
}

/// `v` in [lo, hi].
fn check_range(path: &str, v: f64, lo: f64, hi: f64) -> Result<(), InputError> {
    check_finite(path, v)?;
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        let (lo, hi) = (short_number(lo), short_number(hi));
        Err(InputError::range(path, v, &format!("must be {lo} to {hi}")))
    }
}

fn check_ratio_list(path: &str, ratios: &[f64]) -> Result<(), InputError> {
    if ratios.is_empty() {
        return Err(InputError::new(path, "[]", "needs at least one ratio"));
    }
    for (i, &r) in ratios.iter().enumerate() {
        check_range(&format!("{path}[{i}]"), r, 1e-3, 100.0)?;
    }
    Ok(())
}
