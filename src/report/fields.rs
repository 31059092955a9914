//! Problem fields as plots name them: a field's dotted path to its symbol, what it is,
//! the unit an axis shows it in and the factor from its SI value to that unit. A field
//! not in the table is named by its path, in its own unit.

/// How an axis names a problem field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantity {
    /// The symbol of docs/model.md (`F_N,max`); empty for a field not in the table.
    pub symbol: &'static str,
    /// What the field is, in words ("clutch force limit").
    pub name: &'static str,
    /// The unit the axis shows (`kN`; `-` for a pure number; empty: unknown).
    pub unit: &'static str,
    /// The factor from the field's SI value to `unit`.
    pub scale: f64,
}

const fn q(symbol: &'static str, name: &'static str, unit: &'static str, scale: f64) -> Quantity {
    Quantity {
        symbol,
        name,
        unit,
        scale,
    }
}

/// The fields a design study may vary, by path (docs/model.md §2 names the symbols).
const TABLE: &[(&str, Quantity)] = &[
    ("params.mass_kg", q("M", "vehicle mass", "kg", 1.0)),
    ("params.wheel_radius_m", q("R_w", "wheel radius", "m", 1.0)),
    (
        "params.inertia.wheel_kgm2",
        q("J_w", "wheel inertia", "kg m²", 1.0),
    ),
    (
        "params.inertia.engine_kgm2",
        q("J_e", "engine inertia", "kg m²", 1.0),
    ),
    (
        "params.inertia.clutch_plate_kgm2",
        q("J_c", "clutch plate inertia", "kg m²", 1.0),
    ),
    (
        "params.inertia.flywheel_kgm2",
        q("J_f", "flywheel inertia", "kg m²", 1.0),
    ),
    (
        "params.inertia.vehicle_override_kgm2",
        q("J_veh", "vehicle inertia", "kg m²", 1.0),
    ),
    (
        "params.final_drive_ratio",
        q("tau_f", "final drive ratio", "-", 1.0),
    ),
    (
        "params.cvt_ratio_min",
        q("tau_min", "lowest CVT ratio", "-", 1.0),
    ),
    (
        "params.cvt_ratio_max",
        q("tau_max", "highest CVT ratio", "-", 1.0),
    ),
    (
        "params.flywheel_max_rpm",
        q("w_f,max", "flywheel speed limit", "rpm", 1.0),
    ),
    (
        "params.clutch.plate_radius_m",
        q("R_cl", "clutch plate radius", "mm", 1e3),
    ),
    (
        "params.clutch.friction_coefficient",
        q("mu_d", "clutch friction coefficient", "-", 1.0),
    ),
    (
        "params.clutch.normal_force_max_n",
        q("F_N,max", "clutch force limit", "kN", 1e-3),
    ),
    (
        "params.clutch.lock_band_rad_s",
        q("s_lock", "lock-up slip band", "rad/s", 1.0),
    ),
    (
        "params.aero.air_density_kg_m3",
        q("rho", "air density", "kg/m³", 1.0),
    ),
    (
        "params.aero.drag_coefficient",
        q("C_x", "drag coefficient", "-", 1.0),
    ),
    (
        "params.aero.frontal_area_m2",
        q("S_f", "frontal area", "m²", 1.0),
    ),
    ("params.gravity_m_s2", q("g", "gravity", "m/s²", 1.0)),
    (
        "params.braking_fraction_of_weight",
        q("b", "braking demand over the weight", "-", 1.0),
    ),
    (
        "params.braking_torque_override_nm",
        q("T_b", "braking torque", "N m", 1.0),
    ),
    ("params.kers_torque_nm", q("T_a", "KERS torque", "N m", 1.0)),
    (
        "params.discharge_end_fraction",
        q("w_f,end/w_f,max", "discharge end speed fraction", "-", 1.0),
    ),
    (
        "params.actuator.time_constant_s",
        q("T_act", "actuator time constant", "ms", 1e3),
    ),
    (
        "params.engine_rev_limit_rpm",
        q("w_e,max", "engine rev limit", "rpm", 1.0),
    ),
    (
        "scenario.initial_speed_kmh",
        q("v_0", "initial speed", "km/h", 1.0),
    ),
    (
        "scenario.initial_flywheel_rpm",
        q("w_f,0", "initial flywheel speed", "rpm", 1.0),
    ),
    (
        "scenario.trigger_time_s",
        q("t_trigger", "trigger time", "s", 1.0),
    ),
    ("scenario.horizon_s", q("t_horizon", "horizon", "s", 1.0)),
    (
        "scenario.locked_torque_nm",
        q("T_locked", "locked KERS torque", "N m", 1.0),
    ),
    (
        "constraints.rate_limit",
        q("Fdot_max", "actuator rate limit", "kN/s", 1e-3),
    ),
    (
        "constraints.clutch_energy_budget_j",
        q("Q_max", "clutch energy budget", "kJ", 1e-3),
    ),
    (
        "constraints.lockup_deadline_s",
        q("t_lock,max", "lock-up deadline", "s", 1.0),
    ),
    (
        "constraints.smooth_lockup_force_n",
        q("F_N,lock", "force at lock-up", "kN", 1e-3),
    ),
    (
        "constraints.power_cap_w",
        q("P_max", "power cap", "kW", 1e-3),
    ),
];

/// How an axis names the field at `path` (its path, in its own unit, if not in the
/// table).
pub fn quantity(path: &str) -> Quantity {
    TABLE
        .iter()
        .find(|(p, _)| *p == path)
        .map_or(q("", "", "", 1.0), |(_, q)| *q)
}

/// An axis label for the field at `path`: `F_N,max [kN]`, or the path itself.
pub fn axis_label(path: &str) -> String {
    let q = quantity(path);
    if q.symbol.is_empty() {
        path.to_string()
    } else {
        format!("{} [{}]", q.symbol, q.unit)
    }
}

/// The field in words for a title: "the clutch force limit F_N,max", or the path.
pub fn title_name(path: &str) -> String {
    let q = quantity(path);
    if q.symbol.is_empty() {
        path.to_string()
    } else {
        format!("the {} {}", q.name, q.symbol)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_fields_have_symbols_and_the_rest_keep_their_path() {
        assert_eq!(
            axis_label("params.clutch.normal_force_max_n"),
            "F_N,max [kN]"
        );
        assert_eq!(axis_label("params.inertia.flywheel_kgm2"), "J_f [kg m²]");
        assert_eq!(axis_label("params.clutch.friction_coefficient"), "mu_d [-]");
        assert_eq!(quantity("params.clutch.normal_force_max_n").scale, 1e-3);
        assert_eq!(axis_label("integrator.rtol"), "integrator.rtol");
        assert_eq!(quantity("integrator.rtol").scale, 1.0);
    }

    #[test]
    fn every_path_in_the_table_is_a_field_of_the_default_problem() {
        let problem = crate::problem::load_problem("min-time-charge", &[]).unwrap();
        let p = serde_json::to_value(problem.file()).unwrap();
        for (path, _) in TABLE {
            let mut v = &p;
            for key in path.split('.') {
                v = v
                    .get(key)
                    .unwrap_or_else(|| panic!("{path}: no field {key}"));
            }
        }
    }
}
