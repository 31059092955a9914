//! Analytic engagements: two inertias with no external torque (docs/model.md §3, §4.1).

use crate::common;

use kers_opt::model::plant::Phase;
use kers_opt::sim::{Controller, ForceProfile};
use kers_opt::statics;
use kers_opt::units::kmh_to_m_s;

/// No brakes, no drag: the clutch alone couples the car and the flywheel.
const FREE: &[&str] = &[
    "params.braking_fraction_of_weight=0",
    "params.aero.drag_coefficient=0",
    "scenario.horizon_s=20",
];

#[test]
fn slip_loss_is_half_reduced_inertia_times_initial_slip_squared() {
    let p = common::problem("charge", FREE);
    let profile = Controller::Profile(ForceProfile {
        times: vec![0.0, 0.3, 0.8, 2.0],
        forces: vec![500.0, 8000.0, 1500.0, 6000.0],
    });
    for cft in [0, 3, 7] {
        let setup = common::setup(&p, Some(cft));
        let plant = &setup.plant;
        let tau = plant.slip_ratio();
        let (jv, jk) = plant.clutch_axis_inertias(tau);
        let s0 = plant.slip(setup.w_w0, setup.w_f0, tau);
        let expect = 0.5 * jv * jk / (jv + jk) * s0 * s0;
        for spec in [
            "p:50",
            "const:2000",
            "const:10000",
            "pi:10,5",
            "p2:10",
            "p3:10",
            "pid:20,2,0.01",
        ] {
            let c: Controller = spec.parse().unwrap();
            let r = common::run(&p, Some(cft), &c);
            assert!(r.lockup_time_s.is_some(), "{spec} locks");
            let rel = (r.slip_loss_j - expect).abs() / expect;
            assert!(
                rel < 1e-8,
                "cft {cft} {spec}: slip loss {} vs {} (rel {rel:.2e})",
                r.slip_loss_j,
                expect
            );
        }
        let r = common::run(&p, Some(cft), &profile);
        assert!(((r.slip_loss_j - expect) / expect).abs() < 1e-8);
    }
}

#[test]
fn static_analysis_equals_dynamics_with_a_very_large_force() {
    // Report §8: "consistency between static and dynamic analysis".
    for v0_kmh in [120.0, 300.0] {
        let sets = [
            format!("scenario.initial_speed_kmh={v0_kmh}"),
            "params.clutch.normal_force_max_n=1e8".to_string(),
            "scenario.horizon_s=0.5".to_string(),
        ];
        let mut o: Vec<&str> = FREE.to_vec();
        o.pop();
        o.extend(sets.iter().map(|s| s.as_str()));
        let p = common::problem("charge", &o);
        let params = &p.file().params;
        for cft in 0..8 {
            let r = common::run_rtol(&p, Some(cft), &Controller::Constant(1e8), 1e-10, Some(0.05));
            let lock = r.lockup_time_s.expect("locks");
            assert!(lock < 1e-3, "a huge force locks at once, got {lock}");
            let after = r
                .samples
                .iter()
                .rev()
                .find(|s| s.phase == Phase::Locked || s.phase == Phase::Off)
                .unwrap();
            let tau_gb = params.gear_ratios[6];
            let (_, w_f_static) = statics::charge_gain(
                params,
                tau_gb,
                params.cvt_ratio_max,
                params.cft_ratios[cft],
                kmh_to_m_s(v0_kmh),
            );
            let rel = (after.w_f_rad_s - w_f_static).abs() / w_f_static;
            assert!(
                rel < 1e-9,
                "cft {cft} v0 {v0_kmh}: dynamic w_f {} vs static {} ({rel:.2e})",
                after.w_f_rad_s,
                w_f_static
            );
        }
    }
}

#[test]
fn static_discharge_equals_dynamics_from_standstill_equivalent() {
    // Discharge engagement with the car's engine and drag switched off and T_kw = 0: the
    // post-lock-up speed is eq 14's collision velocity.
    let p = common::problem(
        "discharge",
        &[
            "params.engine.a0_nm=0",
            "params.engine.a1_nm_s=0",
            "params.engine.a2_nm_s2=0",
            "params.aero.drag_coefficient=0",
            "scenario.trigger_time_s=0",
            "scenario.horizon_s=0.5",
            "scenario.locked_torque_nm=0",
            "scenario.initial_speed_kmh=50",
            "params.discharge_end_fraction=0.01",
            "params.clutch.normal_force_max_n=1e8",
        ],
    );
    let c = Controller::Constant(1e8);
    for cft in [5, 6, 7] {
        let setup = common::setup(&p, Some(cft));
        let pl = &setup.plant;
        let (jv, jk) = pl.clutch_axis_inertias(pl.tau_min);
        let (w_cv, w_ck) = pl.plate_speeds(setup.w_w0, setup.w_f0, pl.tau_min);
        let w_c = (jv * w_cv + jk * w_ck) / (jv + jk); // eq 14
        let r = common::run_rtol(&p, Some(cft), &c, 1e-10, Some(0.05));
        let end = r.samples.last().unwrap();
        let rel = (end.w_cv_rad_s - w_c).abs() / w_c;
        assert!(rel < 1e-9, "cft {cft}: {} vs eq 14's {w_c}", end.w_cv_rad_s);
    }
}
