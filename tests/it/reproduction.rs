//! The report reproduced with the seed preset and formulation (docs/model.md §3, §4.2).

use crate::common;

use kers_opt::model::params::{Params, Preset};
use kers_opt::model::plant::{Direction, Phase};
use kers_opt::sim::Controller;
use kers_opt::statics;

fn within(x: f64, target: f64, rel: f64) -> bool {
    (x - target).abs() <= rel * target
}

#[test]
fn seed_charge_matches_figs_20_to_24() {
    let p = common::problem("seed-charge", &[]);
    let r = common::run(&p, None, &Controller::p(50.0));
    let lock = r.lockup_time_s.expect("locks");
    assert!(
        within(lock, 0.6, 0.15),
        "lock-up at {lock} s (report: about 0.6 s)"
    );
    assert_eq!(r.end_reason.name(), "full_charge");
    assert!(
        within(r.end_time_s, 1.2, 0.15),
        "full charge at {} s (report: 1.2 s)",
        r.end_time_s
    );
    let v1 = r.speed_kmh_at_1s.unwrap();
    assert!(within(v1, 232.0, 0.03), "{v1} km/h after 1 s (report: 232)");
}

#[test]
fn seed_discharge_matches_figs_34_35() {
    let p = common::problem("seed-discharge", &[]);
    let r = common::run(&p, None, &Controller::p(50.0));
    assert!(
        within(r.peak_speed_kmh, 330.0, 0.02),
        "peak {} km/h (report: about 330)",
        r.peak_speed_kmh
    );
    assert_eq!(r.end_reason.name(), "discharged");
    assert!(
        r.end_time_s < 5.0,
        "30 % reached {} s after the trigger",
        r.end_time_s
    );
    assert!(
        within(r.final_speed_kmh, 315.0, 0.01),
        "settles at {}",
        r.final_speed_kmh
    );
}

#[test]
fn seed_static_analysis_reproduces_section_5() {
    let params = Params::preset(Preset::Seed);
    let c = statics::analyse(&params, Direction::Charge, 7, 61).unwrap();
    assert_eq!(c.feasible_tau_cvt, 2.5);
    assert_eq!(c.best_cft_index, 0, "charge: tau_k,min is best");
    let f = c.max_recharge_fraction.unwrap();
    assert!(
        (0.6..=0.75).contains(&f),
        "recharge fraction {f} (report: about 70 %)"
    );
    let d = statics::analyse(&params, Direction::Discharge, 7, 61).unwrap();
    assert_eq!(d.feasible_tau_cvt, 0.4);
    assert_eq!(d.best_cft_index, 7, "discharge: tau_k,max is best");
}

#[test]
fn default_preset_moves_the_best_discharge_ratio_to_the_middle() {
    // docs/model.md §2: with J_c = 0.01 the best discharge ratio is a middle one.
    let d = statics::analyse(&Params::default_preset(), Direction::Discharge, 7, 61).unwrap();
    assert!(
        d.best_cft_index > 0 && d.best_cft_index < 7,
        "best {}",
        d.best_cft_index
    );
    let c = statics::analyse(&Params::default_preset(), Direction::Charge, 7, 61).unwrap();
    assert_eq!(c.best_cft_index, 0);
}

#[test]
fn seed_imbalance_is_the_unbooked_slip_loss_of_the_braking_torque() {
    // docs/model.md §4.2: imbalance = -∫ tau tau_f |T_b| s dt over the slip phase.
    let p = common::problem("seed-charge", &[]);
    let r = common::run_rtol(&p, None, &Controller::p(50.0), 1e-10, Some(1e-4));
    let plant = p.plant(None, None).unwrap();
    let mut unbooked = 0.0;
    for w in r.samples.windows(2) {
        if w[0].phase == Phase::Slip && w[1].phase == Phase::Slip {
            let f = |s: &kers_opt::sim::Sample| {
                plant.tau_max * plant.tau_f * plant.brake_demand * s.slip_rad_s
            };
            unbooked += 0.5 * (f(&w[0]) + f(&w[1])) * (w[1].t_s - w[0].t_s);
        }
    }
    assert!(
        r.ledger.imbalance_j < -1e4,
        "the seed ledger does not close: {}",
        r.ledger.imbalance_j
    );
    let rel = (r.ledger.imbalance_j + unbooked).abs() / unbooked;
    assert!(
        rel < 1e-4,
        "imbalance {} vs unbooked {unbooked} ({rel:.2e})",
        r.ledger.imbalance_j
    );
}

#[test]
fn report_seed_draws_every_figure_with_the_optimum() {
    use kers_opt::study::seed_figures::seed_figures;
    let charge = common::problem("seed-charge", &[]);
    let discharge = common::problem("seed-discharge", &[]);
    let figs = seed_figures(&charge, &discharge).unwrap();
    let names: Vec<&str> = figs.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "fig24_with_without_kers",
            "fig25_const_vs_p_speed",
            "fig26_kp_series",
            "fig27_const_vs_p_charge",
            "fig28_ki_series",
            "fig29_ki_effort",
            "fig30_nonlinear_errors",
            "fig35_with_without_kers",
            "fig36a_flywheel",
            "fig36b_vehicle",
            "fig37a_flywheel",
            "fig37b_vehicle",
        ]
    );
    for f in &figs {
        assert!(f.curves.iter().all(|c| c.points.len() > 100), "{}", f.name);
        assert!(
            f.curves.iter().any(|c| c.label.starts_with("optimum")),
            "{}: the optimum is added",
            f.name
        );
    }
    // Fig. 24: the KERS adds braking torque (additive braking), so without it the car
    // is faster after 1 s.
    let at_1s = |label: &str| {
        let c = figs[0].curves.iter().find(|c| c.label == label).unwrap();
        c.points.iter().find(|p| p.0 >= 1.0).unwrap().1
    };
    let gain = at_1s("without KERS") - at_1s("p:50");
    assert!(
        gain > 5.0,
        "deceleration gain of the KERS after 1 s: {gain} km/h"
    );
}

#[test]
fn without_kers_the_flywheel_is_untouched() {
    // A zero clutch force is not "no KERS" in the seed formulation (its plates still
    // lock); `kers_enabled = false` is.
    let p = common::problem("seed-charge", &[]);
    let mut s = common::setup(&p, None);
    s.kers_enabled = false;
    let r = kers_opt::sim::simulate(
        &s,
        &kers_opt::sim::Controller::p(50.0),
        &p.sim_options(None),
    )
    .unwrap();
    assert_eq!(r.end_reason, kers_opt::sim::simulate::EndReason::NoKers);
    assert_eq!(r.lockup_time_s, None);
    assert_eq!(r.flywheel_energy_j, r.flywheel_energy_start_j);
    // With the clutch never engaged even the seed formulation conserves energy.
    assert!(
        r.ledger.imbalance_rel.abs() < 1e-9,
        "{}",
        r.ledger.imbalance_rel
    );
}
