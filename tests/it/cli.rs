//! The command line: JSON keys, and bad input failing cleanly (exit 2, the field named,
//! no results written).

use crate::common;

use std::path::Path;

use crate::common::{json, kers};

#[test]
fn simulate_json_has_the_documented_keys() {
    let out = common::temp_dir("sim-json");
    let o = kers(&[
        "simulate",
        "seed-charge",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let v = json(&o);
    for k in [
        "problem",
        "formulation",
        "cft_index",
        "tau_k",
        "gear",
        "controller",
        "lockup_time_s",
        "end_time_s",
        "end_reason",
        "speed_kmh_at_1s",
        "final_speed_kmh",
        "peak_speed_kmh",
        "flywheel_energy_j",
        "peak_normal_force_n",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    for k in [
        "clutch_loss_j",
        "brake_work_j",
        "aero_work_j",
        "engine_work_j",
        "imbalance_j",
        "imbalance_rel",
    ] {
        assert!(v["ledger"].get(k).is_some(), "missing ledger.{k}");
    }
    assert_eq!(v["controller"], "p:50");
    for f in [
        "summary.json",
        "trajectory.csv",
        "plate_speeds.svg",
        "energy_ledger.svg",
        "normal_force.svg",
    ] {
        assert!(out.join(f).exists(), "{f} written");
    }
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for col in [
        "t_s",
        "w_cv_rad_s",
        "w_ck_rad_s",
        "speed_kmh",
        "flywheel_rpm",
        "normal_force_n",
        "tau_cvt",
        "phase",
        "clutch_loss_j",
    ] {
        assert!(header.contains(col), "column {col}");
    }
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn discharge_times_are_from_the_trigger() {
    let out = common::temp_dir("sim-dis");
    let v = json(&kers(&[
        "simulate",
        "discharge",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]));
    let lock = v["lockup_time_s"].as_f64().unwrap();
    assert!(lock > 0.0 && lock < 1.0, "{lock}");
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn static_json_has_the_documented_keys() {
    let out = common::temp_dir("static");
    let v = json(&kers(&[
        "static",
        "charge",
        "--preset",
        "seed",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]));
    for k in [
        "mode",
        "preset",
        "gear",
        "feasible_tau_cvt",
        "best_cft_index",
        "best_tau_k",
        "max_recharge_fraction",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    assert_eq!(v["best_cft_index"], 0);
    assert!(out.join("fig19_bivariate.svg").exists());
    let _ = std::fs::remove_dir_all(out);
}

fn write_problem(tag: &str, edit: impl Fn(&mut serde_json::Value)) -> std::path::PathBuf {
    let mut v: serde_json::Value =
        serde_json::from_str(include_str!("../../problems/charge.json")).unwrap();
    edit(&mut v);
    let p = std::env::temp_dir().join(format!("kers-opt-{}-{tag}.json", std::process::id()));
    std::fs::write(&p, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    p
}

fn assert_bad(args: &[&str], out: &Path, needle: &str) {
    let mut a: Vec<&str> = args.to_vec();
    a.extend(["--out", out.to_str().unwrap()]);
    let o = kers(&a);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{args:?}: exit code, stderr {err}"
    );
    assert!(
        err.contains(needle),
        "{args:?}: message names {needle}: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(
        err.lines().filter(|l| !l.trim().is_empty()).count(),
        1,
        "one clear message: {err}"
    );
    assert!(!out.exists(), "{args:?}: no results written");
}

#[test]
fn bad_input_fails_cleanly() {
    let out = common::temp_dir("bad");
    let malformed =
        std::env::temp_dir().join(format!("kers-opt-{}-malformed.json", std::process::id()));
    std::fs::write(&malformed, "{\n  \"name\": \"x\",\n  \"scenario\": {,\n}").unwrap();
    assert_bad(&["simulate", malformed.to_str().unwrap()], &out, "line 3");
    let unknown = write_problem("unknown", |v| v["scenario"]["bogus_field"] = 1.into());
    assert_bad(
        &["simulate", unknown.to_str().unwrap()],
        &out,
        "bogus_field",
    );
    let negative = write_problem("negmass", |v| v["params"]["mass_kg"] = (-770.0).into());
    assert_bad(
        &["simulate", negative.to_str().unwrap()],
        &out,
        "params.mass_kg",
    );
    let ratio = write_problem("ratio", |v| v["params"]["cvt_ratio_min"] = 3.0.into());
    assert_bad(
        &["simulate", ratio.to_str().unwrap()],
        &out,
        "params.cvt_ratio_min",
    );
    let inertia = write_problem("inertia", |v| {
        v["params"]["inertia"] = serde_json::json!({"flywheel_kgm2": -0.1})
    });
    assert_bad(
        &["simulate", inertia.to_str().unwrap()],
        &out,
        "params.inertia.flywheel_kgm2",
    );
    assert_bad(&["simulate", "no-such-problem"], &out, "no-such-problem");
    assert_bad(
        &["simulate", "charge", "--controller", "pq:5"],
        &out,
        "--controller",
    );
    assert_bad(
        &["simulate", "charge", "--controller", "p:-5"],
        &out,
        "--controller",
    );
    assert_bad(&["simulate", "charge", "--cft", "9"], &out, "--cft");
    assert_bad(&["simulate", "charge", "--gear", "0"], &out, "--gear");
    assert_bad(
        &["simulate", "charge", "--set", "params.mass_kg=NaN"],
        &out,
        "params.mass_kg",
    );
    assert_bad(
        &[
            "simulate",
            "charge",
            "--set",
            "scenario.initial_speed_kmh=0",
        ],
        &out,
        "scenario.initial_speed_kmh",
    );
    assert_bad(&["static", "charge", "--gear", "9"], &out, "--gear");
    for p in [malformed, unknown, negative, ratio, inertia] {
        let _ = std::fs::remove_file(p);
    }
}

#[test]
fn unwritable_out_is_a_clear_error() {
    let o = kers(&[
        "simulate",
        "charge",
        "--out",
        "/proc/kers-opt-cannot-write-here",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("/proc/kers-opt-cannot-write-here"), "{err}");
}

#[test]
fn solve_json_has_the_documented_keys_and_is_deterministic() {
    let out = common::temp_dir("solve");
    let o = kers(&[
        "solve",
        "min-time-charge",
        "--cft",
        "3",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let v = json(&o);
    for k in [
        "problem",
        "objective_name",
        "best",
        "combinations",
        "timing",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    for k in ["cft_index", "tau_k", "gear", "objective", "status"] {
        assert!(v["best"].get(k).is_some(), "missing best.{k}");
    }
    assert!(v["timing"]["wall_time_s"].is_number());
    assert!(v["timing"]["combinations"][0]["solve_time_s"].is_number());
    let c = &v["combinations"][0];
    for k in [
        "cft_index",
        "tau_k",
        "gear",
        "status",
        "reason",
        "objective",
        "phase_durations_s",
        "lockup_time_s",
        "clutch_loss_j",
        "flywheel_energy_j",
        "iterations",
        "constraint_violation",
        "stationarity",
    ] {
        assert!(c.get(k).is_some(), "missing combinations[0].{k}");
    }
    assert_eq!(v["best"]["status"], "solved");
    for f in [
        "solution.json",
        "profile_cft3_gear7.csv",
        "normal_force.svg",
        "objective_by_cft.svg",
    ] {
        assert!(out.join(f).exists(), "{f} written");
    }
    // Everything but the timing section is byte-identical on a second run.
    let mut v2 = json(&kers(&[
        "solve",
        "min-time-charge",
        "--cft",
        "3",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]));
    let mut v1 = v.clone();
    v1["timing"] = serde_json::Value::Null;
    v2["timing"] = serde_json::Value::Null;
    assert_eq!(v1.to_string(), v2.to_string());
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn an_infeasible_solve_exits_3_with_results_written() {
    let out = common::temp_dir("solve-inf");
    let o = kers(&[
        "solve",
        "min-time-charge",
        "--cft",
        "7",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let sol = std::fs::read_to_string(out.join("solution.json")).unwrap();
    assert!(sol.contains("infeasible") && sol.contains("tau_min"));
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn solve_rejects_bad_choices() {
    let out = common::temp_dir("solve-bad");
    assert_bad(&["solve", "min-time-charge", "--cft", "8"], &out, "--cft");
    assert_bad(&["solve", "charge"], &out, "objective");
    assert_bad(
        &["solve", "min-time-charge", "--intervals", "0"],
        &out,
        "--intervals",
    );
}

#[test]
fn a_shard_past_the_grid_is_refused() {
    // 20 shards of a 10-point grid: some would have no point.
    let out = common::temp_dir("shard-past");
    let args = [
        "sweep",
        "charge",
        "--controller",
        "p",
        "--kp",
        "1:10:10",
        "--shard",
        "5/20",
    ];
    assert_bad(&args, &out, "--shard = 5/20");
    let o = kers(&[&args[..], &["--out", out.to_str().unwrap()]].concat());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("10 points") && err.contains("N <= 10"),
        "names the grid size and what is allowed: {err}"
    );
    assert!(!String::from_utf8_lossy(&o.stdout).contains("no points"));
}

#[test]
fn pareto_without_an_objective_runs_on_the_scenario_ratio() {
    let out = common::temp_dir("pareto-no-objective");
    let run = |extra: &[&str]| {
        let mut a = vec!["pareto", "charge", "--points", "2", "--json", "--quiet"];
        a.extend(extra);
        a.extend(["--out", out.to_str().unwrap()]);
        json(&kers(&a))
    };
    let v = run(&[]);
    assert_eq!(
        (v["cft_index"].as_u64(), v["cft_source"].as_str()),
        (Some(0), Some("scenario"))
    );
    // With the ratio given, that ratio.
    let v = run(&["--cft", "3"]);
    assert_eq!(
        (v["cft_index"].as_u64(), v["cft_source"].as_str()),
        (Some(3), Some("asked"))
    );
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn merge_of_different_sweeps_names_the_field() {
    let base = common::temp_dir("merge-different");
    let dir = |n: &str| base.join(n).to_str().unwrap().to_string();
    let shard = |name: &str, extra: &[&str]| {
        let mut a = vec!["sweep", "charge", "--quiet"];
        a.extend(extra);
        let d = dir(name);
        a.extend(["--out", &d]);
        let o = kers(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let p = ["--controller", "p", "--kp", "5:200:6"];
    shard("first", &[&p[..], &["--shard", "1/2"]].concat());
    shard("second", &[&p[..], &["--shard", "2/2"]].concat());
    for (name, extra, field, values) in [
        (
            "pi",
            vec!["--controller", "pi", "--kp", "5:200:6", "--shard", "2/2"],
            "controller",
            ["pi in", "p in"],
        ),
        (
            "grid",
            vec!["--controller", "p", "--kp", "5:200:7", "--shard", "2/2"],
            "grid",
            ["kp 5:200:7 in", "kp 5:200:6 in"],
        ),
        (
            "log",
            vec!["--controller", "p", "--kp", "5:200:6:log", "--shard", "2/2"],
            "grid spacing",
            ["kp log in", "kp linear in"],
        ),
        (
            "metric",
            [&p[..], &["--metric", "slip-loss", "--shard", "2/2"]].concat(),
            "metric",
            ["slip-loss in", "event-time in"],
        ),
        (
            "robust",
            [&p[..], &["--robust", "--shard", "2/2"]].concat(),
            "robust set",
            ["27 scenarios", "none (a nominal sweep)"],
        ),
        (
            "problem",
            [&p[..], &["--set", "scenario.horizon_s=6", "--shard", "2/2"]].concat(),
            "problem content",
            ["--set scenario.horizon_s=6", "without --set"],
        ),
    ] {
        shard(name, &extra);
        let out = base.join("merged");
        let o = kers(&["merge", out.to_str().unwrap(), &dir("first"), &dir(name)]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(
            err.contains("a different sweep") && err.contains(&format!(": {field} ")),
            "{name}: says different sweep and names {field}: {err}"
        );
        for v in values {
            assert!(err.contains(v), "{name}: prints {v:?}: {err}");
        }
        assert!(!out.exists(), "{name}: nothing written");
    }
    // The shards of one sweep still merge.
    let out = dir("merged");
    assert!(kers(&["merge", &out, &dir("first"), &dir("second")])
        .status
        .success());
    let _ = std::fs::remove_dir_all(base);
}

#[test]
fn no_progress_output_on_a_pipe() {
    // A solve of over a second (56 combinations): on a terminal it shows a bar; piped, its
    // stderr holds nothing at all, neither bar characters nor escape codes.
    let out = common::temp_dir("piped-progress");
    let t0 = std::time::Instant::now();
    let o = kers(&[
        "solve",
        "min-time-discharge",
        "--intervals",
        "100",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    for bar in ["\r", "\u{1b}[", "=>", "combinations", "eta"] {
        assert!(!err.contains(bar), "{bar:?} on a piped stderr: {err:?}");
    }
    assert!(err.is_empty(), "piped stderr: {err:?}");
    eprintln!("piped solve: {:.2} s", t0.elapsed().as_secs_f64());
    // --quiet is accepted by every command that can run long.
    for cmd in [
        "solve",
        "compare",
        "pareto",
        "tune",
        "sweep",
        "design",
        "closed-loop",
    ] {
        let o = kers(&[cmd, "--help"]);
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("--quiet"),
            "{cmd} takes --quiet"
        );
    }
    let _ = std::fs::remove_dir_all(out);
}

/// A closed loop whose nominal optimum cannot exist (a lock-up deadline before the
/// fastest possible lock-up on every ratio) is refused with the constraint and its
/// bound, says that none of the ratios solved, exits 3 and writes nothing.
#[test]
fn a_closed_loop_without_a_nominal_optimum_names_the_bound() {
    let out = std::env::temp_dir().join(format!("kers-opt-{}-cl-none", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = kers(&[
        "closed-loop",
        "min-dissipation-charge",
        "--controller",
        "mpc",
        "--set",
        "constraints.lockup_deadline_s=0.05",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("none of the 8 combinations solved"), "{err}");
    assert!(err.contains("lock-up deadline 0.050 s"), "{err}");
    assert!(err.contains("fastest possible lock-up"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.exists(), "no results written");
}

#[test]
fn simulate_shows_a_law_in_six_digits_and_its_json_keeps_the_spec_whole() {
    // 50.00000000000002 (50 + 5 ulp), as a tuner's JSON gives it.
    let spec = "pi:50.00000000000002,1.2345678";
    let out = common::temp_dir("sim-law-digits");
    let dir = out.to_str().unwrap();
    let o = kers(&["simulate", "charge", "--controller", spec, "--out", dir]);
    assert_eq!(o.status.code(), Some(0));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains(", pi:50,1.23457]"), "{text}");
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&summary).unwrap();
    assert_eq!(v["controller"], spec);
    let _ = std::fs::remove_dir_all(out);
}

/// `v` as a person reads it to six significant digits (the tables' laws), found
/// independently of the program's formatter: through Rust's scientific notation.
fn six_digits(v: f64) -> f64 {
    format!("{v:.5e}").parse().unwrap()
}

/// The significant digits written in a decimal number ("56234.1": 6, "0.0012": 2).
fn significant_digits(s: &str) -> usize {
    let digits: String = s.chars().filter(char::is_ascii_digit).collect();
    let digits = digits.trim_start_matches('0');
    if s.contains('.') {
        digits.len()
    } else {
        digits.trim_end_matches('0').len().max(1)
    }
}

/// `closed-loop min-time-charge` of `controllers` on the nominal plant into `out`: its
/// text (the table and the laws).
fn nominal_closed_loop(controllers: &str, out: &Path) -> String {
    let o = kers(&[
        "closed-loop",
        "min-time-charge",
        "--scenarios",
        "nominal",
        "--controller",
        controllers,
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert_eq!(o.status.code(), Some(0), "{text}");
    text
}

/// The ff+pi law under the closed-loop table shows its gains as the other laws do (six
/// significant digits, the JSON's `law` keeping every digit), not six decimals.
#[test]
fn the_ff_pi_law_shows_its_gains_to_six_digits() {
    let out = common::temp_dir("ffpi-law");
    let text = nominal_closed_loop("ff+pi", &out);
    let gains = |law: &str| -> Vec<String> {
        let law = law.strip_prefix("F_opt(t) + ").expect(law);
        let (kp, rest) = law.split_once(" (s - s_opt(t)) + ").expect(law);
        let (ki, _) = rest.split_once(" int(s - s_opt) dt").expect(law);
        vec![kp.to_string(), ki.to_string()]
    };
    let line = text
        .lines()
        .find_map(|l| l.strip_prefix("- ff+pi: "))
        .expect("the ff+pi law");
    let shown = gains(line);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("closed_loop.json")).unwrap())
            .unwrap();
    let md = std::fs::read_to_string(out.join("closed_loop.md")).unwrap();
    assert!(md.contains(&format!("- ff+pi: {line}\n")), "{md}");
    let full = gains(v["controllers"][0]["law"].as_str().unwrap());
    for (s, f) in shown.iter().zip(&full) {
        let f: f64 = f.parse().unwrap();
        assert!(significant_digits(s) <= 6, "{s} in {line}");
        assert_eq!(s.parse::<f64>().unwrap(), six_digits(f), "{s} against {f}");
    }
    assert!(
        full.iter().any(|f| significant_digits(f) > 6),
        "the JSON keeps every digit: {full:?}"
    );
    let _ = std::fs::remove_dir_all(out);
}

/// The gain and its value in a note "kp = 1995.02 is on the upper bound 2000 ...".
fn noted_gain(note: &str) -> (&str, &str) {
    let (gain, rest) = note.split_once(" = ").expect(note);
    (gain, rest.split_once(" is on the ").expect(note).0)
}

/// `gain` of a law spec (`pid:1995.02,201.131,0.000122597`) as written in it.
fn gain_in_spec<'a>(spec: &'a str, gain: &str) -> &'a str {
    let (_, numbers) = spec.split_once(':').expect(spec);
    let at = ["kp", "ki", "kd"].iter().position(|g| *g == gain).unwrap();
    numbers.split(',').nth(at).expect(spec)
}

/// The notes under compare's table (a tuned gain on its search bound) and the laws
/// under closed-loop's print the gain exactly as the table's spec does.
#[test]
fn a_note_prints_a_gain_as_the_table_does() {
    let out = common::temp_dir("note-digits");
    let dir = out.to_str().unwrap();
    let o = kers(&["compare", "min-time-charge", "--quiet", "--out", dir]);
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert_eq!(o.status.code(), Some(0), "{text}");
    // The row's spec, by controller name.
    let spec = |name: &str| -> String {
        let row = text
            .lines()
            .find(|l| l.starts_with(&format!("| {name} |")))
            .unwrap_or_else(|| panic!("no row {name}: {text}"));
        row.split('|').nth(2).unwrap().trim().to_string()
    };
    let notes: Vec<&str> = text
        .lines()
        .skip_while(|l| *l != "Notes:")
        .filter_map(|l| l.strip_prefix("- "))
        .collect();
    // Minimum time wants the largest force: the tuned P ends on its upper bound.
    assert!(
        notes.iter().any(|n| n.starts_with("tuned p: kp = ")),
        "{text}"
    );
    for note in notes {
        let (name, what) = note.split_once(": ").unwrap();
        let (gain, value) = noted_gain(what);
        assert_eq!(value, gain_in_spec(&spec(name), gain), "{note}");
    }
    let text = nominal_closed_loop("tuned-p;tuned-pid", &out);
    let mut noted = 0;
    for law in text.lines().filter_map(|l| l.strip_prefix("- tuned-p")) {
        let mut parts = law.split("; ");
        let spec = parts.next().unwrap().split_once(": ").unwrap().1;
        for note in parts {
            let (gain, value) = noted_gain(note);
            assert_eq!(value, gain_in_spec(spec, gain), "{law}");
            noted += 1;
        }
    }
    assert!(noted > 0, "a gain on its bound: {text}");
    let _ = std::fs::remove_dir_all(out);
}

/// A sweep whose best point misses a constraint does not say the baseline meets them
/// "too" (on charge, no p gain up to 8 meets every constraint, while p:50 does).
#[test]
fn a_sweep_says_too_only_where_the_best_meets_every_constraint() {
    let dir = common::temp_dir("sweep-too");
    let o = kers(&[
        "sweep",
        "charge",
        "--controller",
        "p",
        "--kp",
        "1:8:8",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    let mut lines = out.lines();
    assert!(
        lines.next().unwrap().contains("it misses a constraint"),
        "{out}"
    );
    let baseline = lines.next().unwrap();
    assert!(baseline.starts_with("p:50 gives"), "{out}");
    assert!(baseline.ends_with("it meets every constraint"), "{out}");
    let _ = std::fs::remove_dir_all(dir);
}
