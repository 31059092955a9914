//! Refusals in the user's words: a value of the wrong kind names the field, the value,
//! what is allowed and what was given, with no Rust type in sight; an array element
//! set alone is shown how to set the array; a scenario file of the wrong shape is shown
//! the right one; a byte-order mark is accepted; each controller law says what it
//! takes; each rule is stated once.

use crate::common::{self, kers};

use kers_opt::error::KersError;
use kers_opt::problem::parse_problem;
use serde_json::Value;

/// Words of serde and Rust that a user should never read.
const RUST_WORDS: [&str; 12] = [
    "invalid type",
    "expected",
    "f64",
    "usize",
    "u64",
    "struct",
    "sequence",
    "map,",
    "variant",
    "floating point",
    "invalid digit",
    "float literal",
];

fn no_rust(msg: &str) {
    for w in RUST_WORDS {
        assert!(!msg.contains(w), "{w:?} in {msg}");
    }
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// The refusal of the built-in `charge` with these overrides.
fn refusal(sets: &[&str]) -> String {
    let text = kers_opt::problem::builtin_text("charge").unwrap();
    let o: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    match parse_problem(text, "charge", &o) {
        Err(KersError::Input(e)) => e.to_string(),
        other => panic!("{sets:?}: {other:?}"),
    }
}

#[test]
fn a_value_of_the_wrong_kind_is_named_in_words() {
    for (set, says) in [
        (
            r#"params.mass_kg="770""#,
            r#"params.mass_kg = "770": must be a number, got a text (a number is written without quotes: 770)"#,
        ),
        (
            "params.mass_kg=true",
            "params.mass_kg = true: must be a number, got a true/false value",
        ),
        (
            "params.clutch=5",
            "params.clutch = 5: must be an object {...} with the fields friction_coefficient, \
             lock_band_rad_s, normal_force_max_n, plate_radius_m, got a number",
        ),
        (
            r#"params.clutch={"mu":1}"#,
            "params.clutch.mu = 1: unknown field; the fields of params.clutch are \
             friction_coefficient, lock_band_rad_s, normal_force_max_n, plate_radius_m",
        ),
        (
            "mesh=[10,10,4]",
            "mesh = [10,10,4]: must be an object {...} with the fields locked_intervals, \
             slip_intervals, substeps, got an array",
        ),
        (
            "scenario.gear=2.5",
            "scenario.gear = 2.5: must be a whole number (0 or more)",
        ),
        (
            "params.cft_ratios=abc",
            r#"params.cft_ratios = "abc": must be an array [...] of numbers, got a text"#,
        ),
        (
            r#"params.gear_ratios=[3,"x"]"#,
            r#"params.gear_ratios[1] = "x": must be a number, got a text"#,
        ),
        (
            "objective=3",
            r#"objective = 3: must be one of "min-time", "min-dissipation", "max-recovery", "max-boost" or null, got a number"#,
        ),
        (
            "constraints.lockup_deadline_s=soon",
            r#"constraints.lockup_deadline_s = "soon": must be a number, "baseline" or null"#,
        ),
        (
            "choices.cft=-1",
            r#"choices.cft = -1: must be a whole number (0 or more) or "all""#,
        ),
        (
            "solver.active_set_prediction=1",
            "solver.active_set_prediction = 1: must be true or false, got a number",
        ),
        ("name=5", "name = 5: must be a text in quotes, got a number"),
        (
            "scenario.direction=up",
            r#"scenario.direction = "up": must be "charge" or "discharge""#,
        ),
    ] {
        let msg = refusal(&[set]);
        assert!(msg.contains(says), "--set {set}:\n{msg}\nlacks\n{says}");
        no_rust(&msg);
    }
}

/// Every field of a problem, set to a value of each other kind: every refusal names the
/// field's path and no Rust type.
#[test]
fn every_field_of_the_wrong_kind_is_refused_in_words() {
    let t = kers_opt::template::template("x", "min-time-charge").unwrap();
    let v: Value = serde_json::from_str(&t.json).unwrap();
    let mut leaves = Vec::new();
    fn walk(v: &Value, path: String, out: &mut Vec<String>) {
        if let Value::Object(o) = v {
            for (k, x) in o {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                walk(x, p.clone(), out);
                out.push(p);
            }
        }
    }
    walk(&v, String::new(), &mut leaves);
    assert!(leaves.len() > 60, "{}", leaves.len());
    let mut refused = 0;
    for path in &leaves {
        for bad in [r#""770""#, "true", "[1]", r#"{"a":1}"#, "2.5"] {
            let set = format!("{path}={bad}");
            let o = vec![set.clone()];
            let Err(e) = parse_problem(&t.json, "x.json", &o) else {
                continue;
            };
            refused += 1;
            let msg = e.to_string();
            no_rust(&msg);
            assert!(matches!(e, KersError::Input(_)), "{set}: {msg}");
            // A value of another kind than the field's is refused for that field (a value
            // of its kind may make another field invalid: fewer gears, the gear).
            let current = v.pointer(&format!("/{}", path.replace('.', "/"))).unwrap();
            let given: Value = serde_json::from_str(bad).unwrap();
            if std::mem::discriminant(current) != std::mem::discriminant(&given) {
                assert!(msg.contains(path.as_str()), "{set}: {msg}");
            }
        }
    }
    assert!(refused > 200, "{refused}");
}

#[test]
fn an_array_element_is_shown_how_to_set_the_array() {
    let msg = refusal(&["params.cft_ratios.3=0.5"]);
    let preset = kers_opt::model::params::Preset::Default;
    let ratios = kers_opt::model::params::Params::preset(preset).cft_ratios;
    let mut whole = ratios.clone();
    whole[3] = 0.5;
    let shown = serde_json::to_string(&whole).unwrap();
    for needle in [
        "params.cft_ratios is an array, which is set whole",
        &format!("--set 'params.cft_ratios={shown}'"),
    ] {
        assert!(msg.contains(needle), "{needle:?} not in {msg}");
    }
    // The suggestion works.
    let text = kers_opt::problem::builtin_text("charge").unwrap();
    let p = parse_problem(text, "charge", &[format!("params.cft_ratios={shown}")]).unwrap();
    assert_eq!(p.file().params.cft_ratios, whole);
    // An element past the end: the array's values and its length.
    let msg = refusal(&["params.gear_ratios.9=1"]);
    assert!(
        msg.contains("it holds 7 elements") && msg.contains("--set 'params.gear_ratios=[...]'"),
        "{msg}"
    );
}

#[test]
fn a_byte_order_mark_is_accepted_in_every_json_file() {
    let d = common::temp_dir("bom");
    std::fs::create_dir_all(&d).unwrap();
    let bom = |name: &str, text: &str| {
        let p = d.join(name);
        std::fs::write(&p, format!("\u{feff}{text}")).unwrap();
        p.to_str().unwrap().to_string()
    };
    let t = kers_opt::template::template("bom", "min-dissipation-charge").unwrap();
    let problem = bom("problem.json", &t.json);
    let plants = bom(
        "plants.json",
        r#"{"scenarios": [{"friction_factor": 0.9}]}"#,
    );
    let out = d.join("out");
    let o = kers(&[
        "closed-loop",
        &problem,
        "--cft",
        "3",
        "--scenarios",
        &plants,
        "--controller",
        "p:50",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let j = common::json(&o);
    assert_eq!(j["scenarios"][0]["friction_factor"], 0.9);
    // A shard's JSON with a byte-order mark merges as without.
    let part = d.join("part");
    common::small_sweep(&part);
    let sj = part.join("sweep.json");
    let text = std::fs::read_to_string(&sj).unwrap();
    std::fs::write(&sj, format!("\u{feff}{text}")).unwrap();
    let merged = d.join("merged");
    let o = kers(&["merge", merged.to_str().unwrap(), part.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn a_scenario_file_of_the_wrong_shape_is_shown_the_right_one() {
    let d = common::temp_dir("scenario-shape");
    std::fs::create_dir_all(&d).unwrap();
    let cases = [
        (
            "list.json",
            r#"[{"friction_factor": 0.8}]"#,
            r#"the top level of a scenario file must be an object with "scenarios", the list of scenarios: {"scenarios": [{"name": "hot clutch", "friction_factor": 0.8}, ...]}; this file is an array"#,
        ),
        (
            "text.json",
            r#"{"scenarios": [{"friction_factor": "0.8"}]}"#,
            r#"scenarios[0].friction_factor = "0.8": must be a number, got a text"#,
        ),
        (
            "typo.json",
            r#"{"scenarios": [{"friction": 0.8}]}"#,
            "scenarios[0].friction = 0.8: unknown field; the fields of scenarios[0] are",
        ),
        (
            "none.json",
            "{}",
            "scenarios: missing; must be given, as an array [...] of objects",
        ),
        (
            "far.json",
            r#"{"scenarios": [{"friction_factor": 20}]}"#,
            "scenarios[0].friction_factor = 20: must be 0.1 to 10",
        ),
    ];
    for (name, text, says) in cases {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        let out = d.join("out");
        let o = kers(&[
            "closed-loop",
            "min-dissipation-charge",
            "--cft",
            "3",
            "--scenarios",
            p.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(says), "{name}: {err}\nlacks\n{says}");
        assert!(err.contains(p.to_str().unwrap()), "{name}: {err}");
        no_rust(&err);
        assert!(!out.exists());
    }
    let _ = std::fs::remove_dir_all(d);
}

/// Each fixed law with the wrong numbers says what it takes, with an example, in simulate
/// and in closed-loop alike; a closed-loop controller that takes no numbers says so.
#[test]
fn each_controller_law_says_what_it_takes() {
    for (spec, says) in [
        (
            "pi:50",
            "pi takes KP,KI (two numbers), e.g. pi:50,1; got one number",
        ),
        ("p", "p takes KP (one number), e.g. p:50; got no number"),
        (
            "pid:1,2",
            "pid takes KP,KI,KD (three numbers), e.g. pid:50,1,0.01",
        ),
        ("p2:1,2", "p2 takes KP (one number), e.g. p2:10"),
        (
            "p3:x",
            "p3 takes KP (one number), e.g. p3:10; KP = x is not a number",
        ),
        (
            "const:-1",
            "const takes FN, the normal force in N (one number), e.g. const:5000",
        ),
    ] {
        for cmd in ["simulate", "closed-loop"] {
            let o = kers(&[cmd, "min-time-charge", "--controller", spec]);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{cmd} {spec}: {err}");
            assert!(err.contains(says), "{cmd} {spec}: {err}");
        }
    }
    let o = kers(&["closed-loop", "min-time-charge", "--controller", "mpc:3"]);
    assert!(
        stderr(&o).contains("mpc takes no numbers: write it alone"),
        "{}",
        stderr(&o)
    );
    let o = kers(&["tune", "charge", "--controller", "pi:50,1"]);
    assert!(
        stderr(&o).contains("p, pi or pid: the family alone, without gains"),
        "{}",
        stderr(&o)
    );
}

/// A refusal says what is allowed once: the one rule broken.
#[test]
fn each_rule_is_stated_once() {
    let msg = refusal(&["params.mass_kg=-5"]);
    assert_eq!(msg, "params.mass_kg = -5: must be 1 to 100000");
    let msg = refusal(&["params.clutch.lock_band_rad_s=0"]);
    assert!(msg.ends_with("must be 1e-9 to 100"), "{msg}");
    for (args, says) in [
        (
            &["sweep", "charge", "--controller", "p", "--kp", "1:2:0"][..],
            "--kp = 1:2:0: N must be a whole number from 1 to 10000000 (a range is A:B:N, N \
             values from A to B, or A:B:N:log, geometric)",
        ),
        (
            &["tune", "charge", "--controller", "p", "--bounds", "kp=0:5"],
            "--bounds = kp=0:5: kp: LO must be above 0 (the search runs on log-gains)",
        ),
        (
            &["tune", "charge", "--controller", "p", "--bounds", "kp=9:5"],
            "--bounds = kp=9:5: kp: HI must be above LO",
        ),
        (
            &[
                "tune",
                "charge",
                "--controller",
                "pi",
                "--bounds",
                "kp=1:5,KP=2:6",
            ],
            "--bounds = kp=1:5,KP=2:6: kp is given twice: each gain must be given once",
        ),
    ] {
        let o = kers(args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert_eq!(err.matches("must").count(), 1, "{args:?}: {err}");
    }
}

/// A number option given something else says what it takes, in words (not Rust's
/// parse errors); a negative number reaches the check instead of clap's flag hint.
#[test]
fn a_number_option_is_refused_in_words() {
    for (args, says) in [
        (
            &["simulate", "charge", "--cft", "1.5"][..],
            "--cft = 1.5: must be 0 to 7",
        ),
        (
            &["simulate", "charge", "--gear", "-1"],
            "--gear = -1: must be 1 to 7",
        ),
        (
            &["pareto", "min-time-charge", "--points", "x"],
            "--points = x: must be a whole number from 2 to 200",
        ),
        (
            &["closed-loop", "min-time-charge", "--sample-ms", "fast"],
            "--sample-ms = fast: must be a number from 0.01 to 50 (the sample period, ms)",
        ),
        (
            &["tune", "charge", "--controller", "p", "--seed", "1e3"],
            "--seed = 1e3: must be a whole number, 0 or more",
        ),
    ] {
        let o = kers(args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        no_rust(&err);
    }
}

/// An unknown problem name lists the built-in ones, wherever a PROBLEM is taken.
#[test]
fn an_unknown_problem_lists_the_built_in_ones() {
    for args in [
        &["simulate", "min-time-chrage"][..],
        &["solve", "min-time-chrage"],
        &["init", "x", "--from", "min-time-chrage"],
    ] {
        let o = kers(args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        for (name, _, _) in kers_opt::problem::BUILTIN {
            assert!(err.contains(name), "{args:?}: {name} not in {err}");
        }
    }
}

#[test]
fn a_negative_number_given_apart_from_its_option_gets_the_range_allowed() {
    // The car has 8 CFT ratios (j = 0..7) and 7 gears (docs/model.md): -1 is refused in
    // the same words as 9, whether written `--cft -1` or `--cft=-1`.
    let horizon = "scenario.horizon_s=1:2:2";
    for (args, says) in [
        (
            vec!["solve", "min-time-charge", "--cft", "-1"],
            "--cft = -1: must be 0 to 7 or all",
        ),
        (
            vec!["solve", "min-time-discharge", "--gear", "-1"],
            "--gear = -1: must be 1 to 7 or all",
        ),
        (
            vec!["simulate", "min-time-charge", "--cft", "-1"],
            "--cft = -1: must be 0 to 7",
        ),
        (
            vec!["compare", "min-time-discharge", "--gear", "-2"],
            "--gear = -2: must be 1 to 7",
        ),
        (
            vec!["static", "discharge", "--gear", "-2"],
            "--gear = -2: must be 1 to 7",
        ),
        (
            vec![
                "design",
                "min-time-charge",
                "--vary",
                horizon,
                "--cft",
                "-1",
            ],
            "--cft = -1: must be 0 to 7 or all",
        ),
        (
            vec!["sweep", "charge", "--controller", "p", "--kp", "-1:2:3"],
            "--kp = -1:2:3: gains must be 0 or more",
        ),
        (
            vec![
                "sweep",
                "charge",
                "--controller",
                "p",
                "--kp",
                "1:2:3",
                "--shard",
                "-1/2",
            ],
            "--shard = -1/2: K/N with 1 <= K <= N",
        ),
        (
            vec!["closed-loop", "min-time-charge", "--sample-ms", "-1"],
            "--sample-ms = -1: must be a number from 0.01 to 50 (the sample period, ms)",
        ),
    ] {
        for joined in [false, true] {
            let mut a = args.clone();
            let glued;
            if joined {
                let value = a.pop().unwrap();
                let option = a.pop().unwrap();
                glued = format!("{option}={value}");
                a.push(&glued);
            }
            let o = kers(&a);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
            assert!(err.contains(says), "{a:?}: {says:?} not in {err}");
            assert!(!err.contains("tip:"), "{a:?}: {err}");
        }
    }
}

/// Every option that takes an index, a number or a list of numbers reads a value that
/// starts with '-' as its value, whatever follows the '-': refused by that option in its
/// own words, not by clap's "to pass '-x' as a value" tip; and an option where its value
/// should be is named as such.
#[test]
fn a_value_with_a_leading_minus_is_refused_by_its_option() {
    let vary = "params.mass_kg=700:800:2";
    let sweep = ["sweep", "charge", "--controller", "p", "--kp", "1:2:2"];
    let tune = ["tune", "charge", "--controller", "p"];
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["solve", "min-time-charge"], "--cft"),
        (vec!["solve", "min-time-discharge"], "--gear"),
        (vec!["solve", "min-time-charge"], "--intervals"),
        (vec!["simulate", "charge"], "--cft"),
        (vec!["simulate", "charge"], "--gear"),
        (vec!["compare", "min-time-charge"], "--gear"),
        (vec!["static", "charge"], "--gear"),
        (vec!["design", "min-time-charge", "--vary", vary], "--cft"),
        (vec!["design", "min-time-charge", "--vary", vary], "--gear"),
        (vec!["design", "min-time-charge"], "--vary"),
        (vec!["pareto", "min-time-charge"], "--points"),
        (vec!["pareto", "min-time-charge"], "--cft"),
        (tune.to_vec(), "--seed"),
        (tune.to_vec(), "--max-iterations"),
        (tune.to_vec(), "--bounds"),
        (tune.to_vec(), "--cft"),
        (sweep.to_vec(), "--ki"),
        (sweep.to_vec(), "--shard"),
        (sweep.to_vec(), "--gear"),
        (vec!["closed-loop", "min-time-charge"], "--sample-ms"),
        (vec!["closed-loop", "min-time-charge"], "--seed"),
        (vec!["closed-loop", "min-time-charge"], "--cft"),
    ];
    for (args, option) in cases {
        for value in ["-x", "-", "-all", "-é"] {
            let mut a = args.clone();
            a.extend([option, value]);
            let o = kers(&a);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
            let says = format!("error: invalid input: {option} = {value}: ");
            assert!(err.starts_with(&says), "{a:?}: {says:?} not in {err}");
            assert!(
                !err.contains("tip:") && !err.contains("'--"),
                "{a:?}: {err}"
            );
            assert_eq!(err.lines().count(), 1, "{a:?}: {err}");
            no_rust(&err);
        }
        // Another option where the value should be: the value is missing, whatever the
        // option after it takes.
        let mut a = args.clone();
        a.extend([option, "--out", "x"]);
        let err = stderr(&kers(&a));
        let says = format!("error: invalid input: {option} has no value: --out follows it");
        assert!(err.starts_with(&says), "{a:?}: {says:?} not in {err}");
    }
}

/// Every whole-number option says what it allows the same way, with the limits the run
/// enforces: a mesh of 1 to 2000 intervals (the problem file's mesh.slip_intervals), a
/// front of 2 to 200 points (`pareto --help`), at least one iteration, any seed.
#[test]
fn every_count_option_states_its_range_the_same_way() {
    let tune = ["tune", "charge", "--controller", "p"];
    let cases: Vec<(Vec<&str>, &str, &str, &[&str])> = vec![
        (
            vec!["solve", "min-time-charge"],
            "--intervals",
            "from 1 to 2000",
            &["-5", "0", "2001", "2.5", "x", "1e3"],
        ),
        (
            vec!["pareto", "min-time-charge"],
            "--points",
            "from 2 to 200",
            &["-5", "0", "1", "201", "2.5", "x"],
        ),
        (
            tune.to_vec(),
            "--max-iterations",
            ", 1 or more",
            &["-5", "0", "2.5", "x"],
        ),
        (tune.to_vec(), "--seed", ", 0 or more", &["-5", "2.5", "x"]),
        (
            vec!["closed-loop", "min-time-charge"],
            "--seed",
            ", 0 or more",
            &["-5", "2.5", "x"],
        ),
    ];
    for (args, option, range, values) in cases {
        for value in values {
            let mut a = args.clone();
            a.extend([option, value]);
            let o = kers(&a);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
            let says = format!(
                "error: invalid input: {option} = {value}: must be a whole number{}{range}\n",
                if range.starts_with(',') { "" } else { " " }
            );
            assert_eq!(err, says, "{a:?}");
        }
    }
}
