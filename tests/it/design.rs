//! Design studies: every point is the single run with the same overrides, warm starts
//! change no status and cut the SQP iterations, the physics' monotonicities hold, shards
//! merge byte-identically, and bad requests are refused before anything runs.

use crate::common;

use kers_opt::ocp::solve_problem;
use kers_opt::problem::{load_problem, AllTag, Choice};
use kers_opt::report::design::DesignSummary;
use kers_opt::study::design::{
    run_design, Axis, DesignJob, DesignPoint, DesignRun, DesignStudy, Outcome,
};
use kers_opt::tune::Metric;

use crate::common::kers;

fn study(problem: &str, vary: &[&str], run: DesignRun, compare_cold: bool) -> DesignSummary {
    let axes = vary.iter().map(|v| Axis::parse(v).unwrap()).collect();
    let job = DesignJob::new(axes, run, None, compare_cold).unwrap();
    let s = DesignStudy::new(problem, &[], job).unwrap();
    let r = run_design(&s, &()).unwrap();
    DesignSummary::new(&s, r).unwrap()
}

fn all_ratios() -> DesignRun {
    DesignRun::Solve {
        cft: Some(Choice::All(AllTag::All)),
        gear: None,
    }
}

fn close(a: Option<f64>, b: Option<f64>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => (a - b).abs() <= 1e-6 * a.abs().max(1.0),
        (None, None) => true,
        _ => false,
    }
}

#[test]
fn every_point_equals_the_single_solve_with_the_same_overrides() {
    // Max-recovery warm-starts from the neighbour's optimum (min-time, and min-dissipation
    // under a deadline, start from a simulated strategy instead, see below).
    let vary = ["params.clutch.normal_force_max_n=6000:14000:5"];
    let s = study("max-recovery-charge", &vary, all_ratios(), true);
    let c = s.continuation.as_ref().unwrap();
    assert_eq!(c.status_changes, Some(0), "warm starts changed a status");
    assert!(c.warm_started > 0, "continuation warm-started nothing");
    for p in &s.points {
        let set = vec![format!("params.clutch.normal_force_max_n={}", p.values[0])];
        let single = load_problem("max-recovery-charge", &set).unwrap();
        assert_eq!(p.content_hash, single.provenance().content_hash);
        let sol = solve_problem(&single, Some(Choice::All(AllTag::All)), None).unwrap();
        let Outcome::Solve(sp) = &p.outcome else {
            panic!("a solve point")
        };
        assert_eq!(sp.combinations.len(), sol.combinations.len());
        for (d, c) in sp.combinations.iter().zip(&sol.combinations) {
            let at = format!(
                "F_N,max {} j = {} gear {}",
                p.values[0], c.cft_index, c.gear
            );
            assert_eq!((d.cft_index, d.gear), (c.cft_index, c.gear), "{at}: rank");
            assert_eq!(d.tau_k, c.tau_k, "{at}");
            assert_eq!(d.status, c.status, "{at}: status");
            assert_eq!(d.cold_status, Some(c.status), "{at}: cold status");
            assert_eq!(
                d.cold_iterations,
                Some(c.iterations),
                "{at}: cold iterations"
            );
            assert!(
                close(d.objective, c.objective),
                "{at}: {:?} {:?}",
                d.objective,
                c.objective
            );
            assert_eq!(d.reason.is_some(), c.reason.is_some(), "{at}: reason");
        }
        let (b, single_best) = (sp.best.as_ref().unwrap(), sol.best.as_ref().unwrap());
        assert_eq!(
            (b.cft_index, b.gear, b.status),
            (single_best.cft_index, single_best.gear, single_best.status)
        );
        assert!(close(b.objective, single_best.objective));
        assert_eq!(sp.caveat, sol.caveat);
    }
}

#[test]
fn min_dissipation_under_a_deadline_starts_from_the_least_loss_engagement() {
    // Its cold start is the least-loss clamp, closer to the optimum than the neighbour's
    // optimum at the neighbour's force limit: continuation must not be used there, so
    // every point costs exactly its cold iterations.
    let vary = ["params.clutch.normal_force_max_n=7000:11000:3"];
    let cft = DesignRun::Solve {
        cft: Some(Choice::One(3)),
        gear: None,
    };
    let s = study("min-dissipation-charge", &vary, cft, true);
    let c = s.continuation.unwrap();
    assert_eq!(c.warm_started, 0);
    assert_eq!(Some(c.sqp_iterations), c.cold_sqp_iterations);
}

#[test]
fn min_time_starts_from_the_fastest_engagement() {
    // The fastest engagement is the min-time optimum but for the constraints it runs
    // into: as for min-dissipation, continuation is not used.
    let vary = ["params.inertia.flywheel_kgm2=0.018:0.03:3"];
    let s = study("min-time-charge", &vary, all_ratios(), true);
    let c = s.continuation.unwrap();
    assert_eq!(c.warm_started, 0);
    assert_eq!(Some(c.sqp_iterations), c.cold_sqp_iterations);
}

#[test]
fn continuation_cuts_the_sqp_iterations_and_changes_no_status() {
    // Two lines of six points along J_f: each chain starts cold, the rest warm.
    let vary = [
        "params.inertia.flywheel_kgm2=0.018:0.03:6",
        "params.clutch.normal_force_max_n=8000:12000:2",
    ];
    let s = study("max-recovery-charge", &vary, all_ratios(), true);
    let c = s.continuation.unwrap();
    let cold = c.cold_sqp_iterations.unwrap();
    assert_eq!(c.status_changes, Some(0));
    assert!(
        c.sqp_iterations < cold,
        "warm {} against cold {cold}",
        c.sqp_iterations
    );
    assert!(
        c.iterations_ratio.unwrap() < 0.9,
        "{:?}",
        c.iterations_ratio
    );
}

fn best_value(p: &DesignPoint) -> f64 {
    p.value().expect("every point solves")
}

#[test]
fn the_minimum_charge_time_does_not_increase_with_the_clutch_force_limit() {
    // More clamping force can always be left unused: the optimum cannot get slower.
    let vary = ["params.clutch.normal_force_max_n=4000:16000:7"];
    let s = study("min-time-charge", &vary, all_ratios(), false);
    let t: Vec<f64> = s.points.iter().map(best_value).collect();
    for w in t.windows(2) {
        assert!(w[1] <= w[0] * (1.0 + 1e-6), "{t:?}");
    }
    // And strictly so while the force limit binds (it does over this range).
    assert!(t[t.len() - 1] < 0.9 * t[0], "{t:?}");
}

#[test]
fn the_flywheel_energy_at_full_charge_is_proportional_to_its_inertia() {
    // E = 1/2 J_f w_f,max^2 at full charge: E / J_f is the same at every point.
    let run = DesignRun::Simulate {
        controller: "p:50".parse().unwrap(),
        metric: Some(Metric::EventTime),
        cft: Some(3),
        gear: None,
    };
    let vary = ["params.inertia.flywheel_kgm2=0.015:0.03:4"];
    let s = study("charge", &vary, run, false);
    let w_max = 64_500.0 * std::f64::consts::PI / 30.0;
    for p in &s.points {
        let Outcome::Simulate(r) = &p.outcome else {
            panic!("a simulate point")
        };
        assert_eq!(r.end_reason.name(), "full_charge", "J_f {}", p.values[0]);
        let per_inertia = r.flywheel_energy_j / p.values[0];
        let expected = 0.5 * w_max * w_max;
        assert!(
            (per_inertia - expected).abs() <= 1e-6 * expected,
            "J_f {}: E/J_f {per_inertia} against {expected}",
            p.values[0]
        );
    }
    // The same through solve's optimum: the full charge ends at the same speed.
    let vary = ["params.inertia.flywheel_kgm2=0.015:0.03:3"];
    let s = study("min-time-charge", &vary, all_ratios(), false);
    assert!(s.points.iter().all(|p| p.value().is_some()));
}

fn dir(base: &std::path::Path, name: &str) -> String {
    base.join(name).to_str().unwrap().to_string()
}

#[test]
fn shards_merge_byte_identically_and_threads_change_nothing() {
    let base = common::temp_dir("design-shards");
    let vary = [
        "--vary",
        "params.inertia.flywheel_kgm2=0.018:0.03:12",
        "--vary",
        "params.clutch.normal_force_max_n=8000:12000:2",
    ];
    let mut one = vec!["design", "min-time-charge", "--quiet", "--out"];
    let whole = dir(&base, "whole");
    one.push(&whole);
    one.extend(vary);
    assert!(kers(&one).status.success());
    let mut single_thread = one.clone();
    let st = dir(&base, "one-thread");
    single_thread[4] = &st;
    let o = common::kers_env(&single_thread, &[("RAYON_NUM_THREADS", "1")]);
    assert!(o.status.success());
    // Four lines... two lines of twelve: chains of six, four chains, three shards.
    let parts: Vec<String> = (1..=3).map(|k| dir(&base, &format!("part{k}"))).collect();
    for (k, p) in parts.iter().enumerate() {
        let shard = format!("{}/3", k + 1);
        let mut a = vec![
            "design",
            "min-time-charge",
            "--quiet",
            "--shard",
            &shard,
            "--out",
            p,
        ];
        a.extend(vary);
        let o = kers(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let merged = dir(&base, "merged");
    let mut m = vec!["merge", merged.as_str()];
    m.extend(parts.iter().map(String::as_str));
    let o = kers(&m);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |d: &str, f: &str| std::fs::read(std::path::Path::new(d).join(f)).unwrap();
    let untimed = |d: &str| {
        let t = String::from_utf8(read(d, "design.json")).unwrap();
        t[..t.find("\"timing\"").unwrap()].to_string()
    };
    for other in [&st, &merged] {
        assert_eq!(
            read(&whole, "design.csv"),
            read(other, "design.csv"),
            "{other}"
        );
        assert_eq!(untimed(&whole), untimed(other), "{other}");
        for svg in ["objective.svg", "best_ratio.svg"] {
            assert_eq!(read(&whole, svg), read(other, svg), "{other} {svg}");
        }
    }
    // A shard is not the whole study: no plots, and merge refuses it alone.
    assert!(!std::path::Path::new(&parts[0])
        .join("objective.svg")
        .exists());
    let o = kers(&["merge", &dir(&base, "alone"), &parts[0]]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing"));
    let _ = std::fs::remove_dir_all(base);
}

#[test]
fn bad_requests_are_refused_before_anything_runs() {
    let base = common::temp_dir("design-bad");
    let out = dir(&base, "out");
    let cases: &[(&[&str], &str)] = &[
        (&["--vary", "params.mass_kg"], "PATH=A:B:N"),
        (
            &["--vary", "params.mass_kg=800:700:3"],
            "B must not be below A",
        ),
        (
            &[
                "--vary",
                "params.mass_kg=700:800:3",
                "--set",
                "params.mass_kg=750",
            ],
            "is varied by --vary",
        ),
        (
            &["--vary", "params.inertia.flywheel_kgm2=-0.01:0.03:3"],
            "params.inertia.flywheel_kgm2",
        ),
        (
            &["--vary", "params.inertia.flywheel=0.01:0.03:3"],
            "unknown field",
        ),
        (
            &[
                "--vary",
                "params.mass_kg=700:800:3",
                "--vary",
                "params.mass_kg=1:2:2",
            ],
            "varied twice",
        ),
        (
            &[
                "--vary",
                "params.mass_kg=700:800:3",
                "--vary",
                "scenario.horizon_s=4:6:2",
                "--vary",
                "params.wheel_radius_m=0.3:0.4:2",
            ],
            "one or two axes",
        ),
        (&["--vary", "params.mass_kg=700:800:300000"], "at most"),
        (
            &["--vary", "params.mass_kg=700:800:3", "--shard", "2/3"],
            "chains",
        ),
        (
            &[
                "--vary",
                "params.mass_kg=700:800:3",
                "--run",
                "tune",
                "--compare-cold",
            ],
            "--compare-cold",
        ),
        (
            &[
                "--vary",
                "params.mass_kg=700:800:3",
                "--run",
                "simulate",
                "--cft",
                "all",
            ],
            "--run solve",
        ),
        (
            &["--vary", "params.mass_kg=700:800:3", "--cft", "9"],
            "--cft",
        ),
        (
            &["--vary", "params.mass_kg=700:800:3", "--controller", "p:50"],
            "--controller",
        ),
        (
            &["--vary", "params.mass_kg=700:800:3", "--run", "fly"],
            "fly",
        ),
        (
            &["--vary", "mesh.slip_intervals=10:20:4"],
            "mesh.slip_intervals",
        ),
        (&["--vary", "params.mass_kg=70ö:800:3"], "A is not a number"),
    ];
    for (args, says) in cases {
        let mut a = vec!["design", "min-time-charge", "--quiet", "--out", &out];
        a.extend_from_slice(args);
        let o = kers(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!std::path::Path::new(&out).exists(), "{args:?} wrote {out}");
    }
    // A problem without an objective has nothing to solve.
    let o = kers(&[
        "design",
        "charge",
        "--vary",
        "params.mass_kg=700:800:3",
        "--out",
        &out,
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!std::path::Path::new(&out).exists());
    let _ = std::fs::remove_dir_all(base);
}

#[test]
fn a_tune_study_reports_the_tuned_gains_at_each_point() {
    let run = DesignRun::Tune(kers_opt::tune::job::TuneJob {
        kind: "p".parse().unwrap(),
        settings: kers_opt::tune::TuneSettings::new("nelder-mead".parse().unwrap()),
        metric: Some(Metric::EventTime),
        cft: Some(0),
        gear: None,
        robust: false,
    });
    let vary = ["params.clutch.friction_coefficient=0.3:0.5:3"];
    let s = study("charge", &vary, run, false);
    let mut last = f64::INFINITY;
    for p in &s.points {
        let Outcome::Tune(t) = &p.outcome else {
            panic!("a tune point")
        };
        // The single tune with the same override gives the same gains.
        let set = vec![format!(
            "params.clutch.friction_coefficient={}",
            p.values[0]
        )];
        let single = load_problem("charge", &set).unwrap();
        let job = kers_opt::tune::job::TuneJob {
            kind: "p".parse().unwrap(),
            settings: kers_opt::tune::TuneSettings::new("nelder-mead".parse().unwrap()),
            metric: Some(Metric::EventTime),
            cft: Some(0),
            gear: None,
            robust: false,
        };
        let r = kers_opt::tune::job::run_tune(
            &single,
            &job,
            std::sync::Arc::new(kers_opt::tune::optimise::Silent),
        )
        .unwrap();
        assert_eq!(t.gains, r.run.gains);
        assert_eq!(t.cost, r.run.cost);
        // More friction, more torque for the same force: a charge no slower.
        let v = t.objective.unwrap();
        assert!(
            v <= last * (1.0 + 1e-3),
            "mu {}: {v} after {last}",
            p.values[0]
        );
        last = v;
    }
}

#[test]
fn a_study_with_no_point_solved_exits_3_and_marks_no_row_best() {
    // j = 6 cannot reach the target at any of these inertias: solve alone exits 3 too.
    let dir = std::env::temp_dir().join(format!("kers-design-none-{}", std::process::id()));
    let o = kers(&[
        "design",
        "min-time-charge",
        "--vary",
        "params.inertia.flywheel_kgm2=0.02:0.03:3",
        "--cft",
        "6",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("design.csv")).unwrap();
    let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let best = head.iter().position(|&h| h == "best").unwrap();
    for line in csv.lines().skip(1) {
        // The reason holds commas inside quotes; "best" comes before it.
        assert_eq!(line.split(',').nth(best), Some("false"), "{line}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn merge_refuses_a_sweep_shard_among_design_shards_by_kind() {
    let base = common::temp_dir("merge-kinds");
    let study = dir(&base, "study");
    let sweep = dir(&base, "sweep");
    let o = kers(&[
        "design",
        "charge",
        "--run",
        "simulate",
        "--vary",
        "params.mass_kg=700:800:4",
        "--vary",
        "params.inertia.flywheel_kgm2=0.02:0.03:2",
        "--shard",
        "1/2",
        "--quiet",
        "--out",
        &study,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = kers(&[
        "sweep",
        "charge",
        "--controller",
        "p",
        "--kp",
        "10:20:4",
        "--shard",
        "1/2",
        "--quiet",
        "--out",
        &sweep,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let merged = dir(&base, "merged");
    let o = kers(&["merge", &merged, &study, &sweep]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("design study") && err.contains(&sweep),
        "{err}"
    );
    assert!(!err.contains("os error"), "{err}");
    assert!(!std::path::Path::new(&merged).exists());
}
