//! Admissible gears and the state at the trigger (docs/model.md §5): every combination of a
//! problem starts its event from the same trigger state, a gear past the rev limit there
//! is never ranked (and `simulate` refuses it), and no combination reported solved
//! misses a constraint when its profile is re-simulated.

use crate::common;

use kers_opt::ocp::solve::{solve_problem, Status};
use kers_opt::problem::{AllTag, Choice};
use kers_opt::sim::simulate;
use kers_opt::units::{kmh_to_m_s, rad_s_to_rpm};

use crate::common::OCP_PROBLEMS as PROBLEMS;

/// The speed at the trigger by a second method: the car alone (no KERS) over the
/// lead-in at a tighter tolerance, read from its recorded samples.
fn lead_in_speed_kmh(name: &str) -> f64 {
    let p = common::problem(name, &[]);
    let mut setup = p.sim_setup(p.plant(None, None).unwrap());
    setup.kers_enabled = false;
    let t = setup.trigger_s;
    let mut o = p.sim_options(Some(1e-3));
    o.rtol = 1e-12;
    let r = simulate(&setup, &kers_opt::sim::Controller::Constant(0.0), &o).unwrap();
    let s = r
        .samples
        .iter()
        .find(|s| s.t_s >= t - 1e-12)
        .expect("a sample at the trigger");
    s.speed_kmh
}

#[test]
fn every_gear_starts_from_the_trigger_state_and_only_admissible_gears_rank() {
    let all = Choice::All(AllTag::All);
    for name in PROBLEMS {
        let p = common::problem(name, &[]);
        let s = solve_problem(&p, None, Some(all)).unwrap();
        let v0 = lead_in_speed_kmh(name);
        assert!(
            (s.trigger_speed_kmh - v0).abs() <= 1e-6 * v0,
            "{name}: trigger speed {} against the lead-in's {v0}",
            s.trigger_speed_kmh
        );
        let tau_f = p.file().params.final_drive_ratio;
        for c in &s.combinations {
            assert_eq!(
                c.trigger_speed_kmh, s.trigger_speed_kmh,
                "{name}: one trigger state"
            );
            let tau_gb = p.file().params.gear_ratios[c.gear - 1];
            let rpm = rad_s_to_rpm(kmh_to_m_s(v0) / 0.33 / (tau_f * tau_gb));
            assert!((c.trigger_engine_rpm - rpm).abs() <= 1e-4 * rpm);
            let over = rpm > 18_000.0;
            assert_eq!(
                c.status == Status::Inadmissible,
                over,
                "{name} j={} gear {}: {:.0} rpm, status {}",
                c.cft_index,
                c.gear,
                rpm,
                c.status
            );
            if over {
                assert!(c.objective.is_none() && c.profile.is_empty());
                assert!(c.reason.as_deref().unwrap().contains("18000 rpm rev limit"));
            }
        }
        let best = s.best.as_ref().expect("a best combination");
        let b = s.best_combination().unwrap();
        assert_ne!(best.status, Status::Inadmissible, "{name}");
        assert!(
            b.trigger_engine_rpm <= 18_000.0,
            "{name}: best past the rev limit"
        );
        // Inadmissible combinations come last.
        let first_inadmissible = s
            .combinations
            .iter()
            .position(|c| c.status == Status::Inadmissible)
            .unwrap_or(s.combinations.len());
        assert!(s.combinations[first_inadmissible..]
            .iter()
            .all(|c| c.status == Status::Inadmissible));
    }
}

#[test]
fn no_solved_combination_misses_a_constraint_when_re_simulated() {
    for name in PROBLEMS {
        let p = common::problem(name, &[]);
        let s = solve_problem(&p, None, None).unwrap();
        let mut solved = 0;
        for c in s.combinations.iter().filter(|c| c.status.is_solved()) {
            let v = common::resimulated_verdict(&p, c);
            assert!(
                v.met,
                "{name} j={} gear {}: solved, but re-simulated {}",
                c.cft_index,
                c.gear,
                v.summary()
            );
            solved += 1;
        }
        assert!(solved > 0, "{name}: nothing solved");
    }
}

#[test]
fn simulate_refuses_a_gear_past_the_rev_limit() {
    let out = common::temp_dir("inadmissible-simulate");
    let o = common::kers(&[
        "simulate",
        "discharge",
        "--gear",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    for needle in ["--gear = 2", "rpm", "18000 rpm rev limit", "gears 4 to 7"] {
        assert!(err.contains(needle), "{needle}: {err}");
    }
    assert!(!out.exists(), "nothing written");
}

#[test]
fn the_rev_limiter_cuts_the_engine_and_a_push_past_it_is_reported() {
    // Gear 4 at the trigger is 14 267 rpm; with a 14 500 rpm limit the KERS pushes the
    // car past it (the limiter only cuts the engine's torque): the event says when the
    // limiter engaged, and the rev limit is missed by the peak's excess.
    let out = common::temp_dir("rev-limiter");
    let v = common::json(&common::kers(&[
        "simulate",
        "discharge",
        "--gear",
        "4",
        "--set",
        "params.engine_rev_limit_rpm=14500",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]));
    let x = &v["extremes"];
    assert!(x["rev_limit_reached_s"].as_f64().is_some());
    let peak = x["peak_engine_rpm"].as_f64().unwrap();
    assert!(peak > 14_500.0);
    let rev = v["constraints"]["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["constraint"] == "rev_limit")
        .unwrap();
    assert_eq!(rev["met"], false);
    assert!((rev["violation"].as_f64().unwrap() - (peak - 14_500.0)).abs() < 1e-6);
    // The engine alone cannot pass it: from 250 km/h in gear 4 (11 355 rpm) with a
    // 13 000 rpm limit, the engine would drive the car past the limit within the 30 s
    // lead-in; the limiter holds it within its fade, the last 1 % below the limit.
    let v = common::json(&common::kers(&[
        "simulate",
        "discharge",
        "--set",
        "scenario.gear=4",
        "--set",
        "scenario.initial_speed_kmh=250",
        "--set",
        "params.engine_rev_limit_rpm=13000",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]));
    let _ = std::fs::remove_dir_all(out);
    let rpm = v["extremes"]["trigger_engine_rpm"].as_f64().unwrap();
    assert!(
        (13_000.0 * 0.99..=13_000.0).contains(&rpm),
        "the engine at the trigger: {rpm} rpm"
    );
}
