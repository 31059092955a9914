//! Tuning, sweeps, the Pareto front and the comparison: two independent optimisers
//! (argmin on the simulator, SQP on the transcription) bound each other; sweeps do not
//! depend on the thread count; bad ranges fail cleanly.

use crate::common;

use std::sync::Arc;

use crate::common::{json, kers, kers_env, MESH_TOL};

use kers_opt::ocp::solve_problem;
use kers_opt::study::compare::compare;
use kers_opt::study::pareto::{pareto, FRONT_TOLERANCE};
use kers_opt::tune::optimise::{tune, Silent};
use kers_opt::tune::sweep::{best, sweep, Grid};
use kers_opt::tune::{ControllerKind, Evaluator, Method, Metric, TuneSettings};

fn settings(method: Method) -> TuneSettings {
    TuneSettings::new(method)
}

#[test]
fn tuning_never_ends_worse_than_its_start() {
    let p = common::problem("charge", &[]);
    for metric in [Metric::EventTime, Metric::SlipLoss] {
        let ev = Evaluator::new(&p, None, None, Some(metric)).unwrap();
        for kind in [ControllerKind::P, ControllerKind::Pi] {
            for method in [Method::NelderMead, Method::Pso] {
                let r = tune(&ev, kind, &[], &settings(method), Arc::new(Silent)).unwrap();
                assert!(
                    r.cost <= r.start_cost,
                    "{metric} {kind} {method}: {} > start {}",
                    r.cost,
                    r.start_cost
                );
                // The reported cost is what the simulator gives for the reported gains.
                let again = ev.evaluate(&kind.controller(&r.gain_vector)).unwrap();
                assert_eq!(again.cost, r.cost);
                let (lo, hi) = kind.bounds();
                for (g, (l, h)) in r.gain_vector.iter().zip(lo.iter().zip(&hi)) {
                    assert!(g >= l && g <= h, "gain {g} outside [{l}, {h}]");
                }
            }
        }
    }
}

#[test]
fn nelder_mead_and_pso_agree_on_the_p_gain_for_charge() {
    let p = common::problem("charge", &[]);
    // event-time: faster lock-up always helps, so both must end at the upper bound;
    // slip-loss: an interior optimum at the smallest gain that still completes the charge.
    for (metric, tol) in [(Metric::EventTime, 1e-3), (Metric::SlipLoss, 1e-3)] {
        let ev = Evaluator::new(&p, None, None, Some(metric)).unwrap();
        let nm = tune(
            &ev,
            ControllerKind::P,
            &[],
            &settings(Method::NelderMead),
            Arc::new(Silent),
        )
        .unwrap();
        let pso = tune(
            &ev,
            ControllerKind::P,
            &[],
            &settings(Method::Pso),
            Arc::new(Silent),
        )
        .unwrap();
        let (a, b) = (nm.gains.kp, pso.gains.kp);
        assert!(
            (a - b).abs() <= tol * a.max(b),
            "{metric}: NM kp {a}, PSO kp {b}"
        );
        assert!(
            // PSO stops after 40 iterations: it resolves the edge to ~1e-5.
            (nm.cost - pso.cost).abs() <= 1e-5 * nm.cost.abs(),
            "{metric}: costs {} {}",
            nm.cost,
            pso.cost
        );
        // An independent check: a fine sweep finds nothing better than either.
        let grid = Grid {
            kind: ControllerKind::P,
            axes: vec![kers_opt::tune::sweep::parse_range("--kp", "1:2000:400:log").unwrap()],
        };
        let rows = sweep(&ev, &grid, None, &[], &()).unwrap();
        let s = best(&rows, true).unwrap();
        assert!(
            nm.cost <= s.cost * (1.0 + 1e-6),
            "{metric}: sweep best {} at kp {} beats NM {}",
            s.cost,
            s.kp,
            nm.cost
        );
    }
}

/// The tuned controller lies between the optimum (minus its tolerance) and its start.
fn check_bounds_each_other(problem: &str, kind: ControllerKind) -> (f64, f64) {
    let p = common::problem(problem, &[]);
    let sol = solve_problem(&p, None, None).unwrap();
    let b = sol.best.clone().unwrap();
    assert!(b.status.is_solved(), "{problem}: optimum solved");
    let opt = b.objective.unwrap();
    let ev = Evaluator::new(&p, Some(b.cft_index), Some(b.gear), None).unwrap();
    let r = tune(
        &ev,
        kind,
        &[],
        &settings(Method::NelderMead),
        Arc::new(Silent),
    )
    .unwrap();
    assert!(r.cost <= r.start_cost);
    let gap = ev.gap(r.cost, opt);
    assert!(
        gap >= -MESH_TOL,
        "{problem} {kind}: tuned {} beats the optimum {opt} by {gap}: a bug in one of them",
        r.cost
    );
    (r.cost, opt)
}

#[test]
fn tuned_controllers_never_beat_the_optimum() {
    // min-time with the rate limit: the optimum is "ramp at the rate limit to F_N,max and
    // hold", which a saturating PI reproduces, so the gap is the mesh error only.
    let (pi, opt) = check_bounds_each_other("min-time-charge", ControllerKind::Pi);
    assert!(pi >= opt * (1.0 - MESH_TOL), "PI {pi} vs optimum {opt}");
    // min-dissipation at the P controller's lock-up time: a real gap.
    let (pi, opt) = check_bounds_each_other("min-dissipation-charge", ControllerKind::Pi);
    assert!(
        pi > opt * 1.01,
        "PI {pi} should be clearly above the optimum {opt}"
    );
    let (p, _) = check_bounds_each_other("min-dissipation-charge", ControllerKind::P);
    assert!(p >= pi * (1.0 - 1e-9), "P {p} better than PI {pi}?");
}

#[test]
fn tune_prints_the_gap_to_the_optimum() {
    let out = common::temp_dir("tune-gap");
    let o = kers(&[
        "tune",
        "min-time-charge",
        "--controller",
        "pi",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let v = json(&o);
    for k in [
        "controller",
        "method",
        "gains",
        "start_gains",
        "cost",
        "start_cost",
        "simulations",
        "optimum_cost",
        "gap_to_optimum_rel",
        "timing",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    assert!(v["gains"]["kp"].is_number() && v["gains"]["ki"].is_number());
    assert!(v["optimum_cost"].is_number());
    assert!(v["gap_to_optimum_rel"].as_f64().unwrap() >= -MESH_TOL);
    assert!(v["timing"]["wall_time_s"].is_number());
    let o = kers(&[
        "tune",
        "min-time-charge",
        "--controller",
        "pi",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("optimum") && text.contains('%'), "{text}");
}

#[test]
fn sweep_csv_is_identical_on_one_and_two_threads() {
    let read = |threads: &str| {
        let out = common::temp_dir(&format!("sweep-{threads}"));
        let o = kers_env(
            &[
                "sweep",
                "charge",
                "--controller",
                "pi",
                "--kp",
                "10:200:12",
                "--ki",
                "0.1:100:9:log",
                "--out",
                out.to_str().unwrap(),
                "--json",
            ],
            &[("RAYON_NUM_THREADS", threads)],
        );
        let v = json(&o);
        assert_eq!(v["points"], 108);
        assert_eq!(
            v["timing"]["threads"].as_u64().unwrap().to_string(),
            threads
        );
        assert!(v["best"]["gains"]["kp"].is_number() && v["best"]["value"].is_number());
        assert!(out.join("sweep.svg").exists());
        std::fs::read(out.join("sweep.csv")).unwrap()
    };
    let one = read("1");
    assert_eq!(one, read("2"));
    assert_eq!(String::from_utf8_lossy(&one).lines().count(), 109);
}

#[test]
fn bad_ranges_and_metrics_fail_cleanly() {
    let out = common::temp_dir("bad-sweep");
    for (args, needle) in [
        (
            vec!["sweep", "charge", "--controller", "p", "--kp", "5:1:0"],
            "--kp",
        ),
        (
            vec!["sweep", "charge", "--controller", "p", "--kp", "-1:5:3"],
            "--kp",
        ),
        (
            vec![
                "sweep",
                "charge",
                "--controller",
                "p",
                "--kp",
                "1:5:3",
                "--metric",
                "speed",
            ],
            "--metric",
        ),
        (
            vec![
                "sweep",
                "charge",
                "--controller",
                "p",
                "--kp",
                "1:5:3",
                "--ki",
                "1:2:2",
            ],
            "--ki",
        ),
        (
            vec!["sweep", "charge", "--controller", "q", "--kp", "1:5:3"],
            "--controller",
        ),
        (
            vec!["tune", "charge", "--controller", "pi", "--metric", "nope"],
            "--metric",
        ),
        (
            vec!["tune", "charge", "--controller", "pi", "--method", "bfgs"],
            "--method",
        ),
        (
            vec![
                "sweep",
                "charge",
                "--controller",
                "p",
                "--kp",
                "1:5:3",
                "--shard",
                "3/2",
            ],
            "--shard",
        ),
    ] {
        let mut a = args.clone();
        a.extend(["--out", out.to_str().unwrap()]);
        let o = kers(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"));
        assert!(!out.exists(), "{args:?}: nothing written");
    }
}

#[test]
fn the_front_is_monotone_and_every_baseline_sits_on_or_above_it() {
    let p = common::problem("min-time-charge", &[]);
    let f = pareto(&p, 5, Some(3), None).unwrap();
    let solved: Vec<_> = f.points.iter().filter(|p| p.status.is_solved()).collect();
    assert_eq!(solved.len(), f.points.len(), "every front point solves");
    assert!(f.monotone);
    for w in solved.windows(2) {
        assert!(w[0].deadline_s <= w[1].deadline_s);
        let (a, b) = (w[0].slip_loss_j.unwrap(), w[1].slip_loss_j.unwrap());
        assert!(
            b <= a * (1.0 + FRONT_TOLERANCE),
            "later deadline, more loss: {a} -> {b}"
        );
        // The optimum locks up by its deadline.
        assert!(w[1].lockup_time_s.unwrap() <= w[1].deadline_s * (1.0 + 1e-9));
    }
    let mut checked = 0;
    for c in &f.controllers {
        if let Some(a) = c.above_front_rel {
            assert!(
                a >= -FRONT_TOLERANCE,
                "{} lies below the front by {a}",
                c.name
            );
            checked += 1;
        }
    }
    assert!(
        checked >= 8,
        "most controllers are checked against the front ({checked})"
    );
}

#[test]
fn compare_dominance_on_every_problem() {
    // Each problem on its best ratio (and gear): the optimum is at least as good as every
    // baseline and tuned controller that meets the constraints.
    for (name, cft, gear) in [
        ("min-time-charge", 3, None),
        ("min-dissipation-charge", 3, None),
        ("max-recovery-charge", 2, None),
        ("min-time-discharge", 7, Some(7)),
        ("max-boost-discharge", 6, Some(6)),
        ("min-dissipation-discharge", 5, Some(7)),
    ] {
        let p = common::problem(name, &[]);
        let c = compare(&p, Some(cft), gear).unwrap();
        assert!(c.optimum_status.is_solved(), "{name}");
        assert_eq!(c.rows[0].name, "optimum");
        let mut n = 0;
        for r in c
            .rows
            .iter()
            .filter(|r| r.feasible && r.kind != kers_opt::study::RowKind::Optimum)
        {
            let g = r.gap_to_optimum_rel.unwrap();
            assert!(
                g >= -MESH_TOL,
                "{name}: {} beats the optimum by {g}",
                r.name
            );
            n += 1;
        }
        assert!(n >= 3, "{name}: only {n} feasible controllers to compare");
        // The optimum re-simulated reaches what the OCP says (target or window value).
        let o = &c.rows[0];
        if c.objective_name == "min-time" {
            let t = o
                .time_to_target_s
                .expect("the re-simulated optimum reaches the target");
            assert!(
                (t - o.objective.unwrap()).abs() <= 1e-4 * o.objective.unwrap(),
                "{name}: {t} vs {:?}",
                o.objective
            );
        }
    }
}

#[test]
fn merged_shards_equal_the_whole_sweep() {
    check_shards_merge("shards", &[]);
    check_shards_merge("shards-robust", &["--robust"]);
}

#[test]
fn a_robust_sweep_scores_the_worst_case_of_a_set_with_the_nominal_in_it() {
    let base = common::temp_dir("robust-sweep");
    let run = |extra: &[&str], out: &str| {
        let mut a = vec!["sweep", "charge", "--controller", "p", "--kp", "5:300:15"];
        a.extend(extra);
        a.extend(["--quiet", "--out", out]);
        let o = kers(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let rows: Vec<kers_opt::tune::sweep::SweepRow> =
            csv::Reader::from_path(std::path::Path::new(out).join("sweep.csv"))
                .unwrap()
                .deserialize()
                .map(Result::unwrap)
                .collect();
        rows
    };
    let nominal = run(&[], base.join("n").to_str().unwrap());
    let robust = run(&["--robust"], base.join("r").to_str().unwrap());
    let mut strictly = 0;
    for (n, r) in nominal.iter().zip(&robust) {
        // event-time is minimised: the worst case is never better than the nominal run.
        assert!(
            r.cost >= n.cost,
            "point {}: {} < {}",
            n.index,
            r.cost,
            n.cost
        );
        assert!(r.worst_scenario.is_some_and(|w| w < 27) && n.worst_scenario.is_none());
        if r.cost > n.cost * (1.0 + 1e-9) {
            strictly += 1;
        }
    }
    assert!(strictly > 0, "the scenario set changed nothing");
    let _ = std::fs::remove_dir_all(base);
}

fn check_shards_merge(tag: &str, extra: &'static [&'static str]) {
    let base = common::temp_dir(tag);
    let dir = |n: &str| base.join(n).to_str().unwrap().to_string();
    let grid = ["--kp", "5:200:9", "--ki", "0.1:10:4:log"];
    let sweep_to = |out: &str, shard: Option<&str>| {
        let mut a = vec![
            "sweep",
            "charge",
            "--controller",
            "pi",
            "--quiet",
            "--out",
            out,
        ];
        a.extend(grid);
        a.extend(extra);
        if let Some(s) = shard {
            a.extend(["--shard", s]);
        }
        let o = kers(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    for k in 1..=4 {
        sweep_to(&dir(&format!("part{k}")), Some(&format!("{k}/4")));
    }
    sweep_to(&dir("single"), None);
    let parts: Vec<String> = (1..=4).map(|k| dir(&format!("part{k}"))).collect();
    let mut a = vec!["merge".to_string(), dir("whole")];
    a.extend(parts.iter().cloned());
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    assert!(kers(&a).status.success());
    let read = |d: &str, f: &str| std::fs::read(base.join(d).join(f)).unwrap();
    assert_eq!(read("whole", "sweep.csv"), read("single", "sweep.csv"));
    assert_eq!(read("whole", "sweep.svg"), read("single", "sweep.svg"));
    let strip = |d: &str| {
        let mut v: serde_json::Value = serde_json::from_slice(&read(d, "sweep.json")).unwrap();
        v.as_object_mut().unwrap().remove("timing");
        v
    };
    assert_eq!(strip("whole"), strip("single"));
    // A missing shard is an error naming the missing point, not a short file.
    let o = kers(&["merge", &dir("broken"), &parts[0], &parts[2]]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing"));
    assert!(!base.join("broken").exists());
}

#[test]
fn robust_tuning_reports_both_tunings_on_the_set() {
    let out = common::temp_dir("robust");
    let o = kers(&[
        "tune",
        "charge",
        "--controller",
        "pi",
        "--robust",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let v = json(&o);
    let rr = &v["robust_report"];
    assert_eq!(rr["scenarios"].as_array().unwrap().len(), 27);
    // The robust tuning minimises the worst case: no worse there than the nominal one,
    // which in turn is no worse on the nominal scenario.
    let w = |k: &str| rr[k].as_f64().unwrap();
    assert!(w("robust_tuning_worst_cost") <= w("nominal_tuning_worst_cost") * (1.0 + 1e-9));
    assert!(w("nominal_tuning_nominal_cost") <= w("robust_tuning_nominal_cost") * (1.0 + 1e-9));
    assert_eq!(v["cost"].as_f64().unwrap(), w("robust_tuning_worst_cost"));
    assert!(out.join("robust.csv").exists() && out.join("tune.json").exists());
}
