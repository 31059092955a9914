//! The lap problem kind and the `kers-opt lap` command (docs/lap.md): lap problems load,
//! convert and validate like every problem, the event problems serialise as before, the
//! event commands refuse a lap problem and `lap` refuses an event problem, naming what
//! to run instead.

use crate::common::{self, kers};

use kers_opt::lap::track::BUILT_IN;
use kers_opt::lap::Mode;
use kers_opt::problem::{load_problem, ProblemKind, BUILTIN};
use kers_opt::KersError;

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The fields of an event problem file, in the order they serialise (and so are hashed):
/// a lap section must not add a key to them.
const EVENT_KEYS: [&str; 15] = [
    "name",
    "description",
    "preset",
    "formulation",
    "params",
    "scenario",
    "controller",
    "integrator",
    "objective",
    "constraints",
    "target_flywheel_fraction",
    "window_s",
    "choices",
    "mesh",
    "solver",
];

#[test]
fn event_problems_serialise_and_hash_as_they_did_before_the_lap_kind() {
    for (name, _, _) in BUILTIN {
        let p = load_problem(name, &[]).unwrap();
        if p.kind() == ProblemKind::Lap {
            continue;
        }
        let text = serde_json::to_string(p.file()).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        let mut sorted = EVENT_KEYS.to_vec();
        sorted.sort();
        assert_eq!(keys, sorted, "{name}");
        // In serialisation order too (the hash reads the text).
        let at: Vec<usize> = EVENT_KEYS
            .iter()
            .map(|k| text.find(&format!("\"{k}\":")).unwrap())
            .collect();
        assert!(at.windows(2).all(|w| w[0] < w[1]), "{name}: {text}");
    }
    // The hashes of two built-in problems as kers-opt wrote them before the lap kind
    // existed (commit 4e24f0a, `simulate NAME --json`): results written then still match.
    for (name, hash) in [
        ("charge", "437fce3d3eaffd27"),
        ("min-time-charge", "9385d0990f13a49d"),
    ] {
        assert_eq!(
            load_problem(name, &[]).unwrap().provenance().content_hash,
            hash,
            "{name}"
        );
    }
}

#[test]
fn the_built_in_lap_problem_is_a_lap_under_the_2009_rules() {
    let p = load_problem("lap", &[]).unwrap();
    assert_eq!(p.kind(), ProblemKind::Lap);
    let v = serde_json::to_value(p.file()).unwrap();
    assert!(v.get("scenario").is_none(), "{v}");
    let lap = p.lap(None).unwrap();
    assert_eq!(lap.name(), "lap");
    assert_eq!(lap.power_cap_w(), 60e3);
    assert_eq!(lap.settings().energy_per_lap_j, 400e3);
    assert_eq!(lap.settings().mode, Mode::Race);
    assert_eq!(lap.track().name(), "monza");
    assert!(lap.track().source().contains("LGPL-3.0"));
    // --track replaces lap.track, the settings included; Suzuka crosses itself.
    let suzuka = p.lap(Some("suzuka")).unwrap();
    assert_eq!(suzuka.track().name(), "suzuka");
    assert_eq!(suzuka.settings().track, "suzuka");
    assert!(p.require_event().is_err());
}

fn input_error(r: Result<impl std::fmt::Debug, KersError>) -> kers_opt::error::InputError {
    match r {
        Err(KersError::Input(e)) => e,
        other => panic!("not an input error: {other:?}"),
    }
}

#[test]
fn a_lap_problem_refuses_the_fields_only_an_event_reads() {
    let scenario = serde_json::to_string(
        load_problem("charge", &[])
            .unwrap()
            .file()
            .scenario
            .as_ref()
            .unwrap(),
    )
    .unwrap();
    for (set, path) in [
        ("objective=min-time".to_string(), "objective"),
        (format!("scenario={scenario}"), "scenario"),
        ("controller=pi:50,1".into(), "controller"),
        ("formulation=seed".into(), "formulation"),
        (
            "constraints.rate_limit=200000".into(),
            "constraints.rate_limit",
        ),
        ("mesh.substeps=2".into(), "mesh"),
        ("window_s=2".into(), "window_s"),
        // A part of a scenario is refused as a scenario, not for what it lacks.
        ("scenario={\"initial_speed_kmh\": 300}".into(), "scenario"),
    ] {
        let e = input_error(load_problem("lap", std::slice::from_ref(&set)));
        assert_eq!(e.path, path, "{set}: {e}");
        assert!(
            e.allowed.contains("lap problem") && e.allowed.contains("leave it out"),
            "{set}: {e}"
        );
    }
    // Their defaults, written out, are no event field: the preset and name are the lap's.
    assert!(load_problem("lap", &["controller=p:50".into(), "preset=seed".into()]).is_ok());
}

#[test]
fn lap_rules_and_modes_are_checked_by_field() {
    for (set, path, allowed) in [
        ("lap.energy_per_lap_j=-1", "lap.energy_per_lap_j", "400000"),
        (
            "constraints.power_cap_w=null",
            "constraints.power_cap_w",
            "60000",
        ),
        (
            "constraints.power_cap_w=0",
            "constraints.power_cap_w",
            "60000",
        ),
        ("lap.mode=sprint", "lap.mode", "\"qualifying\""),
        ("lap.energy_levels=1", "lap.energy_levels", "3 to 201"),
        ("lap.car.mu_x=9", "lap.car.mu_x", "3"),
    ] {
        let e = input_error(load_problem("lap", &[set.into()]));
        assert_eq!(e.path, path, "{set}: {e}");
        assert!(e.allowed.contains(allowed), "{set}: {e}");
    }
    let p = load_problem("lap", &["lap.track=no-such-circuit".into()]).unwrap();
    let e = input_error(p.lap(None));
    assert_eq!(e.path, "lap.track");
    for (name, _) in BUILT_IN {
        assert!(e.allowed.contains(name), "{name} not in {e}");
    }
    let e = input_error(p.lap(Some("nürburgring")));
    assert_eq!(e.path, "--track");
    let e = input_error(p.lap(Some(env!("CARGO_MANIFEST_DIR"))));
    assert!(e.allowed.contains("a folder"), "{e}");
}

#[test]
fn an_event_problem_needs_its_scenario_and_is_no_lap() {
    let charge = load_problem("charge", &[]).unwrap();
    assert_eq!(charge.kind(), ProblemKind::Event);
    let e = input_error(charge.lap(None));
    assert_eq!(e.path, "PROBLEM");
    assert!(e.allowed.contains("the built-in lap"), "{e}");
    let text = r#"{"name": "x", "params": {}}"#;
    let e = input_error(kers_opt::problem::parse_problem(text, "x", &[]));
    assert_eq!(e.path, "scenario", "{e}");
    // In code too, where no schema is read first.
    let mut file = charge.file().clone();
    file.scenario = None;
    let e = input_error(kers_opt::problem::Problem::from_file(file));
    assert_eq!(e.path, "scenario", "{e}");
}

#[test]
fn the_schema_requires_a_scenario_of_an_event_and_a_lap_section_of_a_lap() {
    let s = kers_opt::problem::schema();
    assert_eq!(s["if"]["required"][0], "lap");
    assert_eq!(s["else"]["required"][0], "scenario");
    assert_eq!(s["then"]["not"]["required"][0], "scenario");
    assert_eq!(s["properties"]["lap"]["$ref"], "#/$defs/LapSettings");
    assert!(s["$defs"]["LapSettings"]["properties"]["energy_per_lap_j"].is_object());
    // The template of a lap writes only what a lap reads, and loads back.
    let t = kers_opt::template::template("my-lap", "lap").unwrap();
    let v: serde_json::Value = serde_json::from_str(&t.json).unwrap();
    let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    keys.sort();
    assert_eq!(
        keys,
        [
            "constraints",
            "description",
            "lap",
            "name",
            "params",
            "preset"
        ]
    );
    assert_eq!(t.command, "lap");
    assert!(t.guide.contains("`lap.energy_per_lap_j`") && t.guide.contains("kers-opt lap"));
}

#[test]
fn the_event_commands_refuse_a_lap_problem_and_write_nothing() {
    let d = common::temp_dir("lap-refused");
    let out = d.to_str().unwrap();
    for args in [
        &["simulate", "lap"][..],
        &["solve", "lap", "--intervals", "5"],
        &["tune", "lap", "--controller", "p"],
        &["sweep", "lap", "--controller", "p", "--kp", "1:2:2"],
        &["compare", "lap"],
        &["pareto", "lap"],
        &["closed-loop", "lap"],
        &["design", "lap", "--vary", "params.mass_kg=700:800:2"],
    ] {
        let mut a = args.to_vec();
        a.extend(["--out", out]);
        let o = kers(&a);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
        assert!(err.contains("kers-opt lap lap"), "{a:?}: {err}");
        assert!(!d.exists(), "{a:?} wrote {out}");
    }
}

#[test]
fn problems_lists_the_lap_and_every_race_line_with_its_licence() {
    let o = kers(&["problems"]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.lines().any(|l| l.starts_with("lap ")), "{text}");
    for (name, _) in BUILT_IN {
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("{name} ")))
            .unwrap_or_else(|| panic!("{name} not listed:\n{text}"));
        assert!(
            line.contains("TUM racetrack-database") && line.contains("LGPL-3.0"),
            "{line}"
        );
    }
    let o = kers(&["problems", "--licence"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("GNU LESSER GENERAL PUBLIC LICENSE"));
}

/// The built-in Monza line, as a CSV file to edit: (header comments, points).
fn monza_points() -> Vec<(f64, f64)> {
    BUILT_IN[2]
        .1
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let mut f = l.split(',').map(|x| x.trim().parse::<f64>().unwrap());
            (f.next().unwrap(), f.next().unwrap())
        })
        .collect()
}

fn write_line(path: &std::path::Path, pts: &[(f64, f64)]) {
    let mut text = String::from("# a test line\n# x_m,y_m\n");
    for (x, y) in pts {
        text.push_str(&format!("{x},{y}\n"));
    }
    std::fs::write(path, text).unwrap();
}

/// `lap lap ARGS --out OUT`, asked to fail: exit 2, each of `needles` in the message, and
/// OUT never created.
fn refused(base: &std::path::Path, args: &[&str], needles: &[&str]) {
    let out = base.join("out");
    let mut a = vec!["lap", "lap"];
    a.extend(args);
    a.extend(["--out", out.to_str().unwrap()]);
    let o = kers(&a);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{a:?}: {n:?} not in {err}");
    }
    assert!(!out.exists(), "{a:?} wrote {}", out.display());
    let stray: Vec<_> = std::fs::read_dir(base)
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .filter(|n| n.to_string_lossy().contains("out"))
        .collect();
    assert!(stray.is_empty(), "{a:?} left {stray:?}");
}

#[test]
fn bad_race_lines_are_refused_by_what_is_wrong_and_write_nothing() {
    let base = common::temp_dir("lap-bad-lines");
    std::fs::create_dir_all(&base).unwrap();
    let pts = monza_points();
    let few = base.join("few.csv");
    write_line(&few, &pts[..20]);
    let repeated = base.join("repeated.csv");
    let mut r = pts.clone();
    r[100] = r[99];
    write_line(&repeated, &r);
    let back = base.join("back.csv");
    let mut b = pts.clone();
    // Point 301 goes back towards point 299: the line turns by nearly 180° at 300.
    b[301] = (
        b[299].0 + 0.3 * (b[300].0 - b[299].0),
        b[299].1 + 0.3 * (b[300].1 - b[299].1),
    );
    write_line(&back, &b);
    let open = base.join("open.csv");
    write_line(&open, &pts[..pts.len() * 3 / 4]);
    let not_numbers = base.join("words.csv");
    std::fs::write(&not_numbers, "x,y\nnorth,south\n").unwrap();
    for (file, allowed) in [
        (&few, "at least 50 points"),
        (&repeated, "repeats point 99"),
        (&back, "doubling back"),
        (&open, "is the line open?"),
        (&not_numbers, "two numbers x, y"),
    ] {
        let f = file.to_str().unwrap();
        refused(&base, &["--track", f], &[f, allowed]);
    }
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn bad_rules_modes_strategies_and_names_are_refused_and_write_nothing() {
    let base = common::temp_dir("lap-bad-rules");
    std::fs::create_dir_all(&base).unwrap();
    for (args, needles) in [
        (
            &["--set", "lap.energy_per_lap_j=-1"][..],
            &["lap.energy_per_lap_j = -1", "400000"][..],
        ),
        (
            &["--set", "constraints.power_cap_w=null"],
            &["constraints.power_cap_w = null", "60000"],
        ),
        (
            &["--set", "constraints.power_cap_w=0"],
            &["constraints.power_cap_w = 0", "more than 0"],
        ),
        (&["--mode", "sprint"], &["--mode", "race", "qualifying"]),
        (
            &["--strategy", "optimal,greedy"],
            &["--strategy = greedy", "fcfb, lbp, ls, ideal, or all"],
        ),
        (
            &["--track", "monaco"],
            &["--track = monaco", "monza", "suzuka"],
        ),
        (
            &["--set", "lap.track=monaco"],
            &["lap.track = monaco", "silverstone"],
        ),
        (
            &["--set", "objective=min-time"],
            &["objective", "a field of event problems"],
        ),
    ] {
        refused(&base, args, needles);
    }
    // An event problem is no lap: the message names the lap problems.
    let out = base.join("out");
    let o = kers(&["lap", "min-time-charge", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("the built-in lap"), "{}", stderr(&o));
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&base);
}

/// The run of `strategy` in a lap.json.
fn run_of<'a>(lap: &'a serde_json::Value, strategy: &str) -> &'a serde_json::Value {
    lap["runs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["strategy"] == strategy)
        .unwrap_or_else(|| panic!("no {strategy} run"))
}

fn read(dir: &std::path::Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap()
}

#[test]
fn a_lap_writes_its_json_csv_and_tables_for_the_strategies_asked() {
    let base = common::temp_dir("lap-files");
    let out = base.join("suzuka");
    let o = kers(&[
        "lap",
        "lap",
        "--track",
        "suzuka",
        "--strategy",
        "optimal,ls",
        "--strategy",
        "ideal",
        "--mode",
        "qualifying",
        "--out",
        out.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&read(&out, "lap.json")).unwrap();
    // Suzuka crosses itself (the figure of eight): a valid line.
    assert_eq!(v["track"]["name"], "suzuka");
    assert_eq!(v["mode"], "qualifying");
    assert_eq!(v["power_cap_w"], 60000.0);
    assert_eq!(v["provenance"]["overrides"][0], "lap.mode=qualifying");
    let runs: Vec<&str> = v["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["strategy"].as_str().unwrap())
        .filter(|s| *s != "none")
        .collect();
    assert_eq!(runs, ["ls", "ideal", "optimal"], "in Strategy::ALL's order");
    // lap.csv: a row per zone of every run, speeds in km/h and energies in kJ of the JSON's
    // m/s and J.
    let csv = read(&out, "lap.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for col in [
        "strategy",
        "zone",
        "kind",
        "s_from_m",
        "s_to_m",
        "entry_speed_kmh",
        "exit_speed_kmh",
        "decision",
        "cft_index",
        "harvested_kj",
        "deployed_kj",
        "slip_loss_kj",
        "time_gained_s",
        "binding",
    ] {
        assert!(header.contains(&col), "{col} not in {header:?}");
    }
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let zones: usize = v["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["zones"].as_array().unwrap().len())
        .sum();
    assert!(zones > 10, "{zones} zones on Suzuka");
    assert_eq!(rows.len(), zones);
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let optimal = run_of(&v, "optimal");
    let first = &optimal["zones"][3];
    let row = rows
        .iter()
        .find(|r| r[col("strategy")] == "optimal" && r[col("zone")] == "3")
        .unwrap();
    let kmh: f64 = row[col("entry_speed_kmh")].parse().unwrap();
    let m_s = first["entry_speed_m_s"].as_f64().unwrap();
    assert!(
        (kmh - 3.6 * m_s).abs() < 1e-9 * kmh,
        "{kmh} km/h against {m_s} m/s"
    );
    let kj: f64 = row[col("harvested_kj")].parse().unwrap();
    assert_eq!(kj, first["harvested_j"].as_f64().unwrap() / 1000.0);
    assert_eq!(row[col("kind")], first["kind"].as_str().unwrap());
    // lap.md: the strategies with what they do, the ledgers, and optimal's zones.
    let md = read(&out, "lap.md");
    for needle in [
        "| ideal | lossless",
        "## Energy ledgers",
        "## Zones of optimal",
        "LGPL-3.0",
    ] {
        assert!(md.contains(needle), "{needle:?} not in lap.md:\n{md}");
    }
    // The summary names the lap without the KERS and every strategy run with its limit.
    assert!(text.contains("lap without KERS:"), "{text}");
    for r in v["runs"].as_array().unwrap() {
        let name = r["strategy"].as_str().unwrap();
        assert!(
            text.lines().any(|l| l.starts_with(&format!("{name} "))),
            "{name} not in {text}"
        );
    }
    assert!(text.contains(&format!("wrote {}", out.display())));
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_lap_is_byte_identical_between_runs_and_thread_counts() {
    let base = common::temp_dir("lap-determinism");
    let mut seen: Vec<(String, String)> = Vec::new();
    for (k, threads) in ["1", "2", "2"].iter().enumerate() {
        let out = base.join(format!("run{k}"));
        let o = common::kers_env(
            &[
                "lap",
                "lap",
                "--set",
                "lap.energy_levels=9",
                "--out",
                out.to_str().unwrap(),
                "--quiet",
            ],
            &[("RAYON_NUM_THREADS", threads)],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        seen.push((read(&out, "lap.json"), read(&out, "lap.csv")));
    }
    assert!(
        seen.windows(2).all(|w| w[0] == w[1]),
        "lap.json or lap.csv differ"
    );
    // --json prints lap.json itself.
    let out = base.join("json");
    let o = kers(&[
        "lap",
        "lap",
        "--set",
        "lap.energy_levels=9",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(String::from_utf8_lossy(&o.stdout), seen[0].0);
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn the_out_folder_may_not_hold_the_race_line() {
    let base = common::temp_dir("lap-out-on-line");
    let d = base.join("work");
    std::fs::create_dir_all(&d).unwrap();
    let line = d.join("monza-copy.csv");
    std::fs::write(&line, BUILT_IN[2].1).unwrap();
    let o = kers(&[
        "lap",
        "lap",
        "--track",
        line.to_str().unwrap(),
        "--out",
        d.to_str().unwrap(),
        "--force",
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("does not hold the input"), "{err}");
    assert_eq!(std::fs::read_to_string(&line).unwrap(), BUILT_IN[2].1);
    // The same line elsewhere is read, its name taken from the file.
    let out = base.join("out");
    let o = kers(&[
        "lap",
        "lap",
        "--track",
        line.to_str().unwrap(),
        "--strategy",
        "none",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let v = common::json(&o);
    assert_eq!(v["track"]["name"], "monza-copy");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_lap_design_study_runs_each_point_as_the_single_lap_and_merges_its_shards() {
    let base = common::temp_dir("lap-design");
    let dir = |n: &str| base.join(n).to_str().unwrap().to_string();
    // Two lines of the first axis: two chains, so two shards.
    let vary = [
        "--vary",
        "params.inertia.flywheel_kgm2=0.02:0.04:3",
        "--vary",
        "constraints.power_cap_w=50000:60000:2",
    ];
    // A coarse grid keeps the twelve laps quick; the point equals the lap either way.
    let coarse = [
        "--set",
        "lap.energy_levels=9",
        "--set",
        "lap.deploy_starts=2",
    ];
    let study = |out: &str, extra: &[&str]| {
        let mut a = vec!["design", "lap", "--run", "lap", "--quiet"];
        a.extend(coarse);
        a.extend(vary);
        a.extend(extra);
        a.extend(["--out", out]);
        kers(&a)
    };
    let whole = dir("whole");
    let v = common::json(&study(&whole, &["--json"]));
    assert_eq!(v["run"], "lap");
    assert_eq!(v["options"]["strategy"], "optimal");
    assert_eq!(v["scoring"]["name"], "lap time");
    assert_eq!(v["scoring"]["sense"], "minimise");
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 6);
    for p in points {
        let (j_f, cap) = (
            p["values"][0].as_f64().unwrap(),
            p["values"][1].as_f64().unwrap(),
        );
        // The point is the single lap with the same --set: the same problem, the same lap.
        let single = common::json(&kers(&[
            "lap",
            "lap",
            "--set",
            "lap.energy_levels=9",
            "--set",
            "lap.deploy_starts=2",
            "--strategy",
            "optimal",
            "--set",
            &format!("params.inertia.flywheel_kgm2={j_f}"),
            "--set",
            &format!("constraints.power_cap_w={cap}"),
            "--json",
            "--out",
            &dir("single"),
        ]));
        assert_eq!(p["content_hash"], single["provenance"]["content_hash"]);
        let lap = &p["outcome"]["lap"];
        let run = run_of(&single, "optimal");
        for (point_key, run_key) in [
            ("lap_time_s", "lap_time_s"),
            ("gain_s", "gain_s"),
            ("deployed_j", "deployed_j"),
            ("harvested_j", "harvested_j"),
            ("binding", "binding"),
        ] {
            assert_eq!(lap[point_key], run[run_key], "J_f = {j_f}: {point_key}");
        }
        assert_eq!(lap["no_kers_lap_time_s"], single["no_kers_lap_time_s"]);
    }
    let csv = read(&base.join("whole"), "design.csv");
    let header = csv.lines().next().unwrap();
    assert_eq!(
        header,
        "index,params.inertia.flywheel_kgm2,constraints.power_cap_w,strategy,lap_time_s,no_kers_lap_time_s,gain_s,\
         harvested_kj,deployed_kj,slip_loss_kj,binding,reason"
    );
    assert!(base.join("whole/objective.svg").exists());
    // Two shards, merged, are the whole study.
    for k in ["1/2", "2/2"] {
        let o = study(&dir(&format!("part{}", &k[..1])), &["--shard", k]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let o = kers(&["merge", &dir("merged"), &dir("part1"), &dir("part2")]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(read(&base.join("merged"), "design.csv"), csv);
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_lap_design_study_refuses_what_a_lap_cannot_run() {
    let base = common::temp_dir("lap-design-refused");
    let out = base.join("out");
    let o_s = out.to_str().unwrap();
    let vary = "params.inertia.flywheel_kgm2=0.02:0.04:3";
    for (args, needles) in [
        (
            &["design", "charge", "--vary", vary, "--run", "lap"][..],
            &["PROBLEM = charge", "the built-in lap"][..],
        ),
        (
            &[
                "design", "lap", "--vary", vary, "--run", "lap", "--cft", "3",
            ],
            &["--cft", "not with --run lap"],
        ),
        (
            &[
                "design",
                "lap",
                "--vary",
                vary,
                "--run",
                "lap",
                "--strategy",
                "greedy",
            ],
            &["--strategy = greedy"],
        ),
        (
            &["design", "charge", "--vary", vary, "--strategy", "ls"],
            &["--strategy", "lap takes it"],
        ),
        (
            &["design", "lap", "--vary", vary],
            &["a lap problem", "kers-opt lap lap"],
        ),
        (
            &[
                "design",
                "lap",
                "--vary",
                "lap.curvature_window_m=0:300:3",
                "--run",
                "lap",
            ],
            &["--vary lap.curvature_window_m = 300", "0 to 200 m"],
        ),
        (
            &[
                "design",
                "lap",
                "--vary",
                vary,
                "--run",
                "lap",
                "--set",
                "lap.track=monaco",
            ],
            &["lap.track = monaco", "suzuka"],
        ),
    ] {
        let mut a = args.to_vec();
        a.extend(["--out", o_s]);
        let o = kers(&a);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{a:?}: {n:?} not in {err}");
        }
        assert!(!out.exists(), "{a:?} wrote {o_s}");
    }
}

#[test]
fn a_relative_race_line_in_a_problem_file_is_read_beside_the_file() {
    let base = common::temp_dir("lap-beside");
    let sub = base.join("sub");
    std::fs::create_dir_all(&sub).unwrap();
    let pts: Vec<(f64, f64)> = monza_points().into_iter().step_by(2).collect();
    write_line(&sub.join("ring.csv"), &pts);
    let mut v: serde_json::Value =
        serde_json::to_value(load_problem("lap", &[]).unwrap().file()).unwrap();
    v["name"] = "beside".into();
    v["lap"]["track"] = "ring.csv".into();
    let file = sub.join("beside.json");
    std::fs::write(&file, v.to_string()).unwrap();
    let spec = file.to_str().unwrap();
    // The working folder is the crate's, which holds no ring.csv.
    let p = load_problem(spec, &[]).unwrap();
    let track = p.lap(None).expect("the line beside the file");
    assert_eq!(track.track().len(), pts.len());
    // --set and --track name a line from the working folder, as every path on the
    // command line does.
    let e =
        input_error(load_problem(spec, &["lap.track=ring.csv".into()]).and_then(|p| p.lap(None)));
    assert_eq!(e.value, "ring.csv");
    assert!(input_error(p.lap(Some("ring.csv"))).allowed.contains("CSV"));
    std::fs::remove_dir_all(&base).unwrap();
}
