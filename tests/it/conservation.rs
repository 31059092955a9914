//! The energy ledger of the consistent formulation closes (docs/model.md §4.3): to 1e-9 of the
//! initial energy, for charge and discharge, all eight ratios and every controller kind,
//! and over random valid parameters.

use crate::common;

use kers_opt::sim::Controller;
use proptest::prelude::*;

const TOL: f64 = 1e-9;

fn controllers() -> Vec<Controller> {
    [
        "p:50",
        "p:10",
        "pi:50,1",
        "pid:50,1,0.05",
        "const:5000",
        "p2:10",
        "p3:10",
    ]
    .iter()
    .map(|s| s.parse().unwrap())
    .collect()
}

fn check_all(name: &str, overrides: &[&str]) {
    let p = common::problem(name, overrides);
    for cft in 0..8 {
        for c in controllers() {
            let r = common::run(&p, Some(cft), &c);
            assert!(
                r.ledger.imbalance_rel.abs() < TOL,
                "{name} cft {cft} {c}: imbalance {:.3e} of E0 ({:?})",
                r.ledger.imbalance_rel,
                r.end_reason
            );
            // The ledger must be doing something: energy moved between its terms.
            assert!(r.ledger.aero_work_j > 0.0);
        }
    }
}

#[test]
fn charge_ledger_closes_for_every_ratio_and_controller() {
    check_all("charge", &[]);
}

#[test]
fn warm_charge_ledger_closes() {
    check_all("charge-warm", &[]);
}

#[test]
fn blended_braking_ledger_closes() {
    check_all("charge", &["scenario.braking=\"blended\""]);
}

#[test]
fn rate_limited_charge_ledger_closes() {
    check_all("charge", &["constraints.rate_limit=200000"]);
}

#[test]
fn discharge_ledger_closes_for_every_ratio_and_controller() {
    check_all("discharge", &[]);
}

#[test]
fn a_missing_ledger_term_would_be_seen() {
    // The check can fail: dropping the brake work from the sum leaves a large imbalance.
    let p = common::problem("charge", &[]);
    let r = common::run(&p, None, &Controller::p(50.0));
    let without_brakes = r.ledger.imbalance_j - r.ledger.brake_work_j;
    assert!(r.ledger.brake_work_j > 1e5);
    assert!((without_brakes / r.initial_energy_j).abs() > 1e-2);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, .. ProptestConfig::default() })]
    #[test]
    fn ledger_closes_over_random_parameters(
        mass in 500.0f64..1000.0,
        j_f in 0.01f64..0.05,
        j_c in 0.001f64..0.1,
        mu in 0.2f64..0.6,
        f_max in 2000.0f64..20000.0,
        v0 in 150.0f64..340.0,
        wf0_frac in 0.0f64..0.6,
        cft in 0usize..8,
        gear in 5usize..8,
        kp in 5.0f64..200.0,
        ki in 0.0f64..5.0,
        discharge in any::<bool>(),
    ) {
        let sets = [
            format!("params.mass_kg={mass}"),
            format!("params.inertia.flywheel_kgm2={j_f}"),
            format!("params.inertia.clutch_plate_kgm2={j_c}"),
            format!("params.clutch.friction_coefficient={mu}"),
            format!("params.clutch.normal_force_max_n={f_max}"),
            format!("scenario.gear={gear}"),
            format!("scenario.initial_speed_kmh={v0}"),
        ];
        let mut o: Vec<&str> = sets.iter().map(|s| s.as_str()).collect();
        let wf = format!("scenario.initial_flywheel_rpm={}", 64500.0 * (if discharge { 0.4 + wf0_frac } else { wf0_frac }));
        o.push(&wf);
        let p = common::problem(if discharge { "discharge" } else { "charge" }, &o);
        let r = common::run(&p, Some(cft), &Controller::pi(kp, ki));
        // Against the energy that flowed (the initial energy plus every booked term):
        // a discharge from a low speed takes 30 s of engine work, ten times E(0), before
        // the trigger, and the integrator's relative state error acts on that.
        let l = &r.ledger;
        let throughput = r.initial_energy_j + l.clutch_loss_j.abs() + l.brake_work_j.abs()
            + l.aero_work_j.abs() + l.engine_work_j.abs();
        let rel = l.imbalance_j / throughput;
        prop_assert!(rel.abs() < TOL, "imbalance {:.3e} of the throughput ({:.3e} of E0)", rel, l.imbalance_rel);
    }
}

#[test]
fn a_trigger_inside_the_cvt_range_starts_locked_without_loss() {
    // docs/model.md §5: with tau_kin inside the range at the trigger the CVT matches the
    // speeds and the run starts locked; the vehicle pays for spinning its plate up, the
    // flywheel is untouched, nothing is lost. (Found by the property test in an earlier
    // form: this car sped up for 30 s before the trigger, so the CVT ratio frozen at
    // t = 0 no longer matched the plates. It used to be resolved by a collision at that
    // stale ratio, with a loss, that also locked exactly on tau_max and exposed an
    // event-location bug; the end event now comes 37 ms later, inside the run.)
    let p = common::problem(
        "discharge",
        &[
            "params.mass_kg=500",
            "params.inertia.flywheel_kgm2=0.01",
            "params.inertia.clutch_plate_kgm2=0.001",
            "params.clutch.friction_coefficient=0.2",
            "params.clutch.normal_force_max_n=2000",
            "scenario.initial_speed_kmh=338.1380792664888",
            "scenario.initial_flywheel_rpm=57017.4",
            "scenario.gear=5",
        ],
    );
    let setup = common::setup(&p, Some(0));
    let e = kers_opt::sim::simulate::state_at_trigger(&setup, &p.sim_options(None)).unwrap();
    assert_eq!(e.phase, Some(kers_opt::model::plant::Phase::Locked));
    assert_eq!(e.loss, 0.0);
    assert_eq!(
        e.w_f, setup.w_f0,
        "the flywheel keeps its speed at a no-slip entry"
    );
    let tk = setup.plant.tau_kin(e.w_w, e.w_f);
    assert!((e.tau - tk).abs() < 1e-12 * tk, "the CVT is at tau_kin");
    let r = common::run(&p, Some(0), &Controller::p(5.0));
    assert_eq!(r.end_reason.name(), "cvt_ratio_limit");
    assert_eq!(r.lockup_time_s, Some(0.0));
    assert_eq!(r.slip_loss_j, 0.0);
    assert!(
        r.ledger.imbalance_rel.abs() < TOL,
        "{:.3e}",
        r.ledger.imbalance_rel
    );
}
