//! A baseline that misses a constraint is said to miss it, which one and by how much,
//! and is never set against a point or an optimum that meets them as if its number were
//! better: sweep's summary, solve's ranking table and compare's table.

use crate::common::{json, kers, temp_dir};

use serde_json::Value;

fn run_in(out: &std::path::Path, args: &[&str]) -> std::process::Output {
    let mut a = args.to_vec();
    a.extend(["--out", out.to_str().unwrap()]);
    let o = kers(&a);
    assert!(
        o.status.code().is_some_and(|c| c == 0 || c == 3),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn read_json(path: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn a_robust_sweep_compares_costs_when_the_baseline_misses() {
    let out = temp_dir("robust-baseline");
    let o = run_in(
        &out,
        &[
            "sweep",
            "min-dissipation-charge",
            "--controller",
            "p",
            "--kp",
            "10:200:20",
            "--robust",
            "--quiet",
        ],
    );
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    let s = read_json(&out.join("sweep.json"));
    let (best, base) = (&s["best"], &s["baseline"]);
    let f = |v: &Value, k: &str| v[k].as_f64().unwrap();
    // The trap: p:50's worst-case slip loss is below the best point's, because it locks
    // up late (past the deadline) where the slip is cheap.
    assert!(f(base, "value") < f(best, "value"), "{s}");
    assert_eq!(best["feasible"], true);
    assert_eq!(base["feasible"], false);
    let missed = base["missed"].as_str().unwrap();
    assert!(missed.contains("the lock-up deadline"), "{missed}");
    assert!(f(base, "cost") > f(best, "cost"));
    // The grid holds K_p = 50, scored on the grid's own path: the same run as p:50's.
    let mut rd = csv::Reader::from_path(out.join("sweep.csv")).unwrap();
    let head = rd.headers().unwrap().clone();
    let col = |name: &str| head.iter().position(|h| h == name).unwrap();
    let row = rd
        .records()
        .map(Result::unwrap)
        .find(|r| r[col("kp")].parse::<f64>().unwrap() == 50.0)
        .unwrap();
    let num = |name: &str| row[col(name)].parse::<f64>().unwrap();
    assert!(num("violation") > 0.0);
    assert_eq!(num("value"), f(base, "value"));
    assert_eq!(num("feasible_scenarios"), f(base, "feasible_scenarios"));
    // The text says so, and compares by cost.
    for needle in [
        "p:50's worst case is",
        "misses there: the lock-up deadline",
        "compared by cost (min-dissipation plus the penalty for missed constraints), as p:50 \
         misses a constraint",
        &format!("p:50 {:.6} J", f(base, "cost")),
    ] {
        assert!(text.contains(needle), "{needle:?} in {text}");
    }
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn a_nominal_sweep_compares_values_when_both_meet_the_constraints() {
    let out = temp_dir("nominal-baseline");
    let o = run_in(
        &out,
        &[
            "sweep",
            "min-dissipation-charge",
            "--controller",
            "pi",
            "--kp",
            "10:200:3",
            "--ki",
            "0:100:2",
            "--quiet",
        ],
    );
    let text = String::from_utf8_lossy(&o.stdout);
    let s = read_json(&out.join("sweep.json"));
    assert_eq!(
        (&s["best"]["feasible"], &s["baseline"]["feasible"]),
        (&true.into(), &true.into())
    );
    assert_eq!(s["baseline"]["missed"], "");
    assert!(
        text.contains("compared by min-dissipation: both meet every constraint"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(out);
}

/// The flywheel speed the target check of `controller`'s simulated run reports, rpm.
fn simulated_end_rpm(problem: &str, cft: &str, gear: &str, controller: &str) -> f64 {
    let out = temp_dir(&format!("sim-{problem}-{cft}-{gear}"));
    let o = run_in(
        &out,
        &[
            "simulate",
            problem,
            "--cft",
            cft,
            "--gear",
            gear,
            "--controller",
            controller,
            "--json",
        ],
    );
    let v = json(&o);
    let _ = std::fs::remove_dir_all(out);
    let target = v["constraints"]["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["constraint"] == "target")
        .unwrap()
        .clone();
    assert_eq!(target["met"], false, "{controller} misses the target");
    target["value"].as_f64().unwrap()
}

/// The number after `before` in `text`.
fn number_after(text: &str, before: &str) -> f64 {
    let rest = &text[text
        .find(before)
        .unwrap_or_else(|| panic!("{before:?} in {text}"))
        + before.len()..];
    let n: String = rest
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.')
        .collect();
    n.parse().unwrap()
}

#[test]
fn solve_says_why_the_baseline_has_no_objective() {
    // On j = 3 in gear 7 the optimum reaches the discharge end, p:50 does not.
    let out = temp_dir("solve-baseline-reason");
    let o = run_in(
        &out,
        &[
            "solve",
            "min-time-discharge",
            "--cft",
            "3",
            "--gear",
            "7",
            "--quiet",
        ],
    );
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    let row = text
        .lines()
        .find(|l| l.trim_start().starts_with("3  0.2329    7"))
        .unwrap_or_else(|| panic!("the row of j = 3, gear 7 in {text}"));
    assert!(row.contains("solved"), "{row}");
    let why = "baseline p:50: the target flywheel speed 19350 rpm is not reached: w_f ends at ";
    let rpm = number_after(row, why);
    let simulated = simulated_end_rpm("min-time-discharge", "3", "7", "p:50");
    assert!(
        (rpm - simulated).abs() <= 1.0,
        "{rpm} rpm against {simulated} rpm"
    );
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn compare_shows_no_objective_for_a_row_that_misses_and_says_why() {
    let out = temp_dir("compare-baseline-reason");
    run_in(
        &out,
        &[
            "compare",
            "min-dissipation-discharge",
            "--cft",
            "3",
            "--gear",
            "7",
            "--quiet",
        ],
    );
    let md = std::fs::read_to_string(out.join("table.md")).unwrap();
    let cells = |name: &str| -> Vec<String> {
        let line = md
            .lines()
            .find(|l| l.starts_with(&format!("| {name} |")))
            .unwrap_or_else(|| panic!("row {name} in {md}"));
        line.split('|').map(|c| c.trim().to_string()).collect()
    };
    // Columns: name, spec, lock-up, to target, slip, energy, peak F_N, step, objective, gap.
    let p10 = cells("p:10");
    assert_eq!(
        (p10[9].as_str(), p10[10].as_str()),
        ("–", "misses (see below)"),
        "{md}"
    );
    assert_eq!(
        cells("optimum")[9],
        "0.000000",
        "the optimum solves with no slip"
    );
    let reason = "the target flywheel speed 19350 rpm is not reached: w_f ends at ";
    let rpm = number_after(&md, reason);
    let simulated = simulated_end_rpm("min-dissipation-discharge", "3", "7", "p:10");
    assert!(
        (rpm - simulated).abs() <= 1.0,
        "{rpm} rpm against {simulated} rpm"
    );
    // The CSV and the JSON carry the same reason, empty for the optimum.
    let mut rd = csv::Reader::from_path(out.join("table.csv")).unwrap();
    let head = rd.headers().unwrap().clone();
    let col = head.iter().position(|h| h == "missed").unwrap();
    for rec in rd.records().map(Result::unwrap) {
        let missed = &rec[col];
        match &rec[0] {
            "optimum" => assert_eq!(missed, ""),
            _ => assert!(missed.contains(reason), "{:?}", rec),
        }
    }
    let v = read_json(&out.join("compare.json"));
    assert!(v["rows"][1]["missed"].as_str().unwrap().contains(reason));
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn compare_reports_no_slip_force_for_a_clutch_locked_from_the_trigger() {
    // On j = 3 in gear 4 tau_kin lies inside the CVT range at the trigger: every row locks
    // at once (docs/model.md §4.4), so no force is applied while slipping.
    let out = temp_dir("compare-locked-from-trigger");
    let o = run_in(
        &out,
        &[
            "compare",
            "min-dissipation-discharge",
            "--cft",
            "3",
            "--gear",
            "4",
            "--json",
            "--quiet",
        ],
    );
    let v = json(&o);
    for row in v["rows"].as_array().unwrap() {
        assert_eq!(row["lockup_time_s"], 0.0, "{row}");
        assert!(row["peak_normal_force_n"].is_null(), "{row}");
    }
    let md = std::fs::read_to_string(out.join("table.md")).unwrap();
    let optimum = md.lines().find(|l| l.starts_with("| optimum |")).unwrap();
    let cells: Vec<&str> = optimum.split('|').map(str::trim).collect();
    assert!(md.contains("| peak F_N slipping [N] |"), "{md}");
    assert_eq!(cells[7], "–", "{optimum}");
    assert!(md.contains("a locked clutch holds F_N,max"), "{md}");
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn compare_reports_a_constant_law_s_force_while_slipping() {
    // const:2500 applies exactly 2500 N until it locks (below F_N,max, no rate limit).
    let out = temp_dir("compare-slip-force");
    let o = run_in(
        &out,
        &["compare", "min-dissipation-charge", "--json", "--quiet"],
    );
    let v = json(&o);
    let rows = v["rows"].as_array().unwrap();
    let row = rows.iter().find(|r| r["name"] == "const:2500").unwrap();
    assert!(row["lockup_time_s"].as_f64().unwrap() > 0.0, "{row}");
    assert_eq!(row["peak_normal_force_n"], 2500.0, "{row}");
    let md = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(!md.contains("a locked clutch holds F_N,max"), "{md}");
    let _ = std::fs::remove_dir_all(out);
}
