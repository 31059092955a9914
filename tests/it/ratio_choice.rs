//! One default ratio and gear for every command that runs one combination: the optimum's
//! where the problem has an objective, else the scenario's; `--cft`/`--gear` win; every
//! summary says which and where it came from.

use crate::common::{json, kers, temp_dir};

use serde_json::Value;

/// A short sweep of min-dissipation-charge.
const SWEEP: [&str; 6] = [
    "sweep",
    "min-dissipation-charge",
    "--controller",
    "p",
    "--kp",
    "10:100:3",
];

/// `args` run with `--json` (and `--quiet` where the command shows progress) into a
/// fresh folder, parsed.
fn run_json(tag: &str, args: &[&str]) -> Value {
    let out = temp_dir(&format!("ratio-{tag}"));
    let mut a = args.to_vec();
    if a[0] != "simulate" {
        a.push("--quiet");
    }
    a.extend(["--json", "--out", out.to_str().unwrap()]);
    let v = json(&kers(&a));
    let _ = std::fs::remove_dir_all(&out);
    v
}

/// The ratio, gear and their sources a command's JSON names (a design study's first
/// point's).
fn chosen(v: &Value) -> (u64, u64, String, String) {
    let v = match v.get("points") {
        Some(p) if v.get("run").is_some() => {
            let o = &p[0]["outcome"];
            o.get("tune").or(o.get("simulate")).unwrap().clone()
        }
        _ => v.clone(),
    };
    (
        v["cft_index"].as_u64().unwrap(),
        v["gear"].as_u64().unwrap(),
        v["cft_source"].as_str().unwrap_or("not said").to_string(),
        v["gear_source"].as_str().unwrap_or("not said").to_string(),
    )
}

/// Every command that runs one combination, on `problem` with `extra` options; with
/// `objective`, also those that need the problem to have one.
fn commands<'a>(
    problem: &'a str,
    extra: &[&'a str],
    objective: bool,
) -> Vec<(&'static str, Vec<&'a str>)> {
    let design = |run| vec!["design", "--vary", "params.mass_kg=700:720:2", "--run", run];
    let mut c = vec![
        ("simulate", vec!["simulate"]),
        ("tune", vec!["tune", "--controller", "p"]),
        (
            "sweep",
            vec!["sweep", "--controller", "p", "--kp", "10:100:3"],
        ),
        ("pareto", vec!["pareto", "--points", "2"]),
        ("design-simulate", design("simulate")),
        (
            "design-tune",
            [design("tune"), vec!["--controller", "p"]].concat(),
        ),
    ];
    if objective {
        c.push(("compare", vec!["compare"]));
        c.push((
            "closed-loop",
            vec![
                "closed-loop",
                "--controller",
                "p:50",
                "--scenarios",
                "nominal",
            ],
        ));
    }
    for (_, a) in &mut c {
        a.insert(1, problem);
        a.extend(extra);
    }
    c
}

#[test]
fn every_command_runs_on_the_optimum_ratio_and_says_so() {
    // The optimum's combination, as `solve` ranks them.
    let sol = run_json("solve", &["solve", "min-dissipation-charge"]);
    let best = &sol["best"];
    let (j, g) = (
        best["cft_index"].as_u64().unwrap(),
        best["gear"].as_u64().unwrap(),
    );
    // The problem's scenario names another ratio, so the test tells the two apart.
    assert_ne!(j, 0, "scenario.cft_index of min-dissipation-charge is 0");
    for (name, args) in commands("min-dissipation-charge", &[], true) {
        let v = run_json(name, &args);
        assert_eq!(
            chosen(&v),
            (j, g, "optimum".into(), "optimum".into()),
            "{name}"
        );
    }
    // The text names the ratio, tau_k, the gear and where they came from.
    let out = temp_dir("ratio-sweep-text");
    let mut args = SWEEP.to_vec();
    args.extend(["--quiet", "--out", out.to_str().unwrap()]);
    let o = kers(&args);
    let text = String::from_utf8_lossy(&o.stdout);
    let tau = best["tau_k"].as_f64().unwrap();
    let on = format!("j = {j} (tau_k = {tau:.4}), gear {g}: the optimum's ratio and gear");
    assert!(text.contains(&on), "{on} in {text}");
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn the_sweep_baseline_is_the_simulated_baseline_on_that_ratio() {
    // A second path to the same number: the sweep scores p:50 from the trigger state on
    // the chosen ratio; simulate runs the scenario as written (lead-in included) there.
    let sweep = run_json("sweep-base", &SWEEP);
    let sim = run_json("sim-base", &["simulate", "min-dissipation-charge"]);
    let (a, b) = (
        sweep["baseline"]["value"].as_f64().unwrap(),
        sim["slip_loss_j"].as_f64().unwrap(),
    );
    assert!((a - b).abs() <= 1e-6 * b, "sweep {a} J, simulate {b} J");
}

#[test]
fn without_an_objective_the_scenario_ratio() {
    // charge has no objective: scenario.cft_index (moved off 0, so not a default).
    let set = ["--set", "scenario.cft_index=2"];
    for (name, args) in commands("charge", &set, false) {
        let v = run_json(name, &args);
        assert_eq!(
            chosen(&v),
            (2, 7, "scenario".into(), "scenario".into()),
            "{name}"
        );
    }
}

#[test]
fn cft_wins_and_the_gear_is_the_optimum_on_it() {
    // min-time-discharge ranks every gear: the best gear on j = 6, as solve finds it.
    let sol = run_json("solve-6", &["solve", "min-time-discharge", "--cft", "6"]);
    let g = sol["best"]["gear"].as_u64().unwrap();
    assert_ne!(g, 7, "scenario.gear of min-time-discharge is 7");
    for (name, args) in commands("min-time-discharge", &["--cft", "6"], true) {
        let v = run_json(name, &args);
        assert_eq!(
            chosen(&v),
            (6, g, "asked".into(), "optimum".into()),
            "{name}"
        );
    }
    let mut args = SWEEP.to_vec();
    args.extend(["--cft", "1", "--gear", "7"]);
    let v = run_json("both", &args);
    assert_eq!(chosen(&v), (1, 7, "asked".into(), "asked".into()));
}
