//! The KERS on the lap (docs/lap.md §4–6): on every shipped race line and strategy the
//! re-simulated lap's ledger closes, the rules hold at every point, the optimum lies
//! between the best baseline and the lossless bound, and the gain is of the order the
//! 2009–2013 KERS was worth.

use kers_opt::lap::track::BUILT_IN;
use kers_opt::lap::{self, LapProblem, LapResult, LapSettings, Mode, Silent, Strategy, Track};
use kers_opt::model::params::Params;

fn problem(track: &str, edit: impl FnOnce(&mut LapSettings)) -> LapProblem {
    let mut s = LapSettings::default();
    edit(&mut s);
    let t = Track::built_in(track, s.curvature_window_m)
        .expect("built in")
        .expect("valid");
    LapProblem::new("lap", &Params::default_preset(), Some(60e3), s, t).expect("valid lap")
}

fn run(p: &LapProblem) -> LapResult {
    lap::run(p, &Strategy::ALL, &Silent).expect("the lap runs")
}

/// The checks every lap result must pass, whatever the track.
fn check_rules_and_ledger(r: &LapResult) {
    let name = &r.track.name;
    for s in &r.runs {
        let moved = s.ledger.taken_j + s.ledger.deployed_j;
        assert!(
            s.ledger.imbalance_j.abs() <= 1e-4 * moved.max(1.0),
            "{name} {:?}: ledger {:?}",
            s.strategy,
            s.ledger
        );
        assert!(
            s.deployed_j <= r.energy_per_lap_j * (1.0 + 1e-9),
            "{name} {:?}",
            s.strategy
        );
        assert!(
            s.peak_power_w <= r.power_cap_w * (1.0 + 1e-9),
            "{name} {:?} {}",
            s.strategy,
            s.peak_power_w
        );
        assert!(s.peak_torque_ratio <= 1.0 + 1e-9, "{name} {:?}", s.strategy);
        for (k, p) in s.trace.kers_power_w.iter().enumerate() {
            assert!(
                p.abs() <= r.power_cap_w * (1.0 + 1e-9),
                "{name} {:?} point {k}: {p} W",
                s.strategy
            );
        }
        if r.mode == Mode::Race && s.strategy != Strategy::Ideal {
            // Periodic to a thousandth of what the lap harvests.
            assert!(
                s.periodicity_error_j <= 1e-3 * s.harvested_j,
                "{name} {:?}: {}",
                s.strategy,
                s.periodicity_error_j
            );
        }
        let rows: f64 = s.zones.iter().map(|z| z.time_gained_s).sum();
        assert!(
            (rows - s.gain_s).abs() < 1e-6,
            "{name} {:?}: zones {rows} lap {}",
            s.strategy,
            s.gain_s
        );
    }
}

#[test]
fn without_the_kers_the_lap_is_the_flying_lap() {
    let p = problem("monza", |_| {});
    let r = lap::run(&p, &[Strategy::None], &Silent).unwrap();
    let none = r.run(Strategy::None).unwrap();
    let qss = lap::speed_profile(p.car(), p.track());
    assert!((none.lap_time_s - qss.lap_time_s).abs() < 1e-9 * qss.lap_time_s);
    for (a, b) in none.trace.v_m_s.iter().zip(&qss.v) {
        assert!((a - b).abs() < 1e-9 * b);
    }
    assert_eq!(none.harvested_j + none.deployed_j, 0.0);
}

#[test]
fn on_every_shipped_line_the_optimum_lies_between_the_baselines_and_the_bound() {
    for (name, _) in BUILT_IN {
        let r = crate::common::built_in_lap(name);
        check_rules_and_ledger(&r);
        let t = |s| r.run(s).unwrap().lap_time_s;
        let opt = t(Strategy::Optimal);
        // The optimiser's own plan, not a baseline's it falls back on.
        let own = r.run(Strategy::Optimal).unwrap().plan_from;
        assert_eq!(own, None, "{name}: optimal drives {own:?}'s plan");
        for b in [Strategy::None, Strategy::Fcfb, Strategy::Lbp, Strategy::Ls] {
            assert!(
                opt <= t(b) + 1e-9,
                "{name}: optimal {opt} slower than {b:?} {}",
                t(b)
            );
        }
        assert!(
            t(Strategy::Ideal) <= opt + 1e-9,
            "{name}: optimal {opt} beats the bound"
        );
        // A tenth to a few tenths of a second per lap with 400 kJ.
        let gain = r.run(Strategy::Optimal).unwrap().gain_s;
        assert!((0.05..0.6).contains(&gain), "{name}: gain {gain} s");
    }
}

#[test]
fn a_qualifying_lap_starts_full_and_a_smaller_energy_rule_is_kept() {
    let q = run(&problem("budapest", |s| s.mode = Mode::Qualifying));
    check_rules_and_ledger(&q);
    let opt = q.run(Strategy::Optimal).unwrap();
    let full = q.run(Strategy::Fcfb).unwrap().stored_start_j;
    assert!((opt.stored_start_j - full).abs() < 1e-6 * full);
    let half = run(&problem("budapest", |s| s.energy_per_lap_j = 200e3));
    check_rules_and_ledger(&half);
    let race = run(&problem("budapest", |_| {}));
    let g = |r: &LapResult| r.run(Strategy::Optimal).unwrap().gain_s;
    assert!(half.run(Strategy::Optimal).unwrap().deployed_j <= 200e3 * (1.0 + 1e-9));
    assert!(
        g(&half) < g(&race),
        "half the energy gains less: {} {}",
        g(&half),
        g(&race)
    );
}

#[test]
fn a_qualifying_lap_from_an_empty_flywheel_keeps_the_rules() {
    // At the line the vehicle-side plate already turns with the CVT: it is not spun up
    // from rest at once, past the power cap.
    let r = run(&problem("monza", |s| {
        s.mode = Mode::Qualifying;
        s.qualifying_flywheel_fraction = 0.0;
    }));
    check_rules_and_ledger(&r);
    for s in r.runs.iter().filter(|s| s.strategy != Strategy::Ideal) {
        assert!(
            s.stored_start_j < 2e3,
            "{:?} {}",
            s.strategy,
            s.stored_start_j
        );
    }
}

#[test]
fn the_order_the_cft_ratios_are_listed_in_changes_no_lap() {
    // From an empty flywheel, where the first zones choose among ratios that all move
    // nothing: a tie must not fall to whichever ratio is listed first.
    let lap = |ratios: &[f64]| {
        let mut params = Params::default_preset();
        params.cft_ratios = ratios.to_vec();
        let s = LapSettings {
            mode: Mode::Qualifying,
            qualifying_flywheel_fraction: 0.0,
            ..LapSettings::default()
        };
        let t = Track::built_in("monza", s.curvature_window_m)
            .expect("built in")
            .expect("valid");
        let p = LapProblem::new("lap", &params, Some(60e3), s, t).expect("valid lap");
        let r = lap::run(&p, &[Strategy::Fcfb, Strategy::Optimal], &Silent).unwrap();
        r.runs
            .iter()
            .map(|s| (s.strategy, s.lap_time_s, s.ledger.shift_work_j))
            .collect::<Vec<_>>()
    };
    assert_eq!(lap(&[0.5, 0.1, 0.9]), lap(&[0.1, 0.5, 0.9]));
}

#[test]
fn the_lap_is_the_same_with_one_thread_and_two() {
    let p = problem("suzuka", |_| {});
    let on = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| serde_json::to_string(&run(&p)).unwrap())
    };
    assert_eq!(on(1), on(2));
}

#[test]
fn a_lap_without_the_rules_power_or_with_bad_rules_is_refused() {
    let t = Track::built_in("monza", 15.0).unwrap().unwrap();
    let params = Params::default_preset();
    let e = LapProblem::new("lap", &params, None, LapSettings::default(), t.clone()).unwrap_err();
    assert_eq!(e.path, "constraints.power_cap_w");
    let bad = LapSettings {
        energy_per_lap_j: -1.0,
        ..LapSettings::default()
    };
    let e = LapProblem::new("lap", &params, Some(60e3), bad, t).unwrap_err();
    assert_eq!(e.path, "lap.energy_per_lap_j");
}

#[test]
fn a_coarse_grid_never_leaves_optimal_slower_than_a_baseline() {
    // Three levels of stored energy cannot place the harvests well; the baselines' plans
    // are decisions the optimiser may take too.
    let r = run(&problem("budapest", |s| s.energy_levels = 3));
    check_rules_and_ledger(&r);
    let t = |s| r.run(s).unwrap().lap_time_s;
    for b in [Strategy::Fcfb, Strategy::Lbp, Strategy::Ls] {
        assert!(
            t(Strategy::Optimal) <= t(b) + 1e-9,
            "optimal slower than {b:?}"
        );
    }
}

#[test]
fn a_larger_energy_allowance_never_gains_less() {
    // Relaxing a constraint cannot slow the lossless bound or the optimum.
    let rules = run(&problem("budapest", |_| {}));
    let free = run(&problem("budapest", |s| s.energy_per_lap_j = 1e8));
    check_rules_and_ledger(&free);
    for s in [Strategy::Ideal, Strategy::Optimal] {
        let (a, b) = (rules.run(s).unwrap(), free.run(s).unwrap());
        assert!(
            b.gain_s >= a.gain_s - 1e-3,
            "{s:?}: {} s with 1e8 J against {} s with 400 kJ",
            b.gain_s,
            a.gain_s
        );
        assert!(b.deployed_j > 400e3, "{s:?} releases {} J", b.deployed_j);
    }
}

#[test]
fn reusing_outcomes_across_design_points_changes_no_result() {
    // The optimiser's grid depends on the rules' energy below two thirds of a full
    // flywheel: 300 kJ after 400 kJ must not reuse 400 kJ's outcomes, 450 kJ after 500 kJ
    // may; either way each point is its own lap.
    let coarse = |e: f64| {
        problem("budapest", |s| {
            s.energy_per_lap_j = e;
            s.energy_levels = 9;
        })
    };
    let reuse = lap::Reuse::default();
    for e in [400e3, 300e3, 500e3, 450e3] {
        let p = coarse(e);
        let chained = lap::run_reusing(&p, &[Strategy::Optimal], &Silent, &reuse).unwrap();
        let alone = lap::run(&p, &[Strategy::Optimal], &Silent).unwrap();
        let t = |r: &LapResult| r.run(Strategy::Optimal).unwrap().lap_time_s;
        assert_eq!(t(&chained), t(&alone), "{e} J");
    }
}
