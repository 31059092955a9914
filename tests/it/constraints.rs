//! One constraint set (docs/model.md §5): a simulated controller that breaks the lock-up
//! deadline or the clutch-energy budget, or runs into the power cap, is reported the
//! same way by `simulate`, `compare` and `solve` (its baseline), to the bit, and the miss
//! agrees with the run's own numbers.

use crate::common;

use crate::common::{json, kers};
use serde_json::Value;

/// The check of `kind` in a list of constraint checks.
fn check<'a>(checks: &'a Value, kind: &str) -> &'a Value {
    checks
        .as_array()
        .expect("a list of checks")
        .iter()
        .find(|c| c["constraint"] == kind)
        .unwrap_or_else(|| panic!("no {kind} check in {checks}"))
}

/// The verdicts of simulate, compare (the controller's row) and solve (the baseline) for
/// `controller` on `problem` with `set`.
fn three_verdicts(tag: &str, problem: &str, controller: &str, set: &[&str]) -> [Value; 3] {
    verdicts_on(tag, problem, "3", controller, set)
}

fn verdicts_on(tag: &str, problem: &str, cft: &str, controller: &str, set: &[&str]) -> [Value; 3] {
    let dir = common::temp_dir(&format!("constraints-{tag}"));
    let base = |cmd: &str, extra: &[&str]| {
        let out = dir.join(cmd);
        let mut a = vec![cmd, problem, "--cft", cft, "--json", "--out"];
        let o = out.to_str().unwrap().to_string();
        let mut owned: Vec<String> = a.drain(..).map(String::from).collect();
        owned.push(o);
        for s in set {
            owned.push("--set".into());
            owned.push(s.to_string());
        }
        owned.extend(extra.iter().map(|s| s.to_string()));
        let refs: Vec<&str> = owned.iter().map(String::as_str).collect();
        kers(&refs)
    };
    let sim = json(&base("simulate", &["--controller", controller]));
    let cmp_out = base("compare", &[]);
    let cmp: Value = serde_json::from_slice(&cmp_out.stdout).expect("compare JSON");
    let row = cmp["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == controller)
        .unwrap_or_else(|| panic!("no {controller} row"))
        .clone();
    let with_baseline = format!("controller={controller}");
    let sol_out = base("solve", &["--set", &with_baseline]);
    let sol: Value = serde_json::from_slice(&sol_out.stdout).expect("solve JSON");
    let _ = std::fs::remove_dir_all(dir);
    [
        sim["constraints"]["checks"].clone(),
        row["constraints"].clone(),
        sol["combinations"][0]["baseline_constraints"]["checks"].clone(),
    ]
}

fn same_everywhere(v: &[Value; 3], kind: &str) -> Value {
    let c = check(&v[0], kind).clone();
    for (who, other) in [("compare", &v[1]), ("solve", &v[2])] {
        assert_eq!(&c, check(other, kind), "{kind}: simulate and {who} differ");
    }
    c
}

#[test]
fn a_missed_deadline_is_the_same_miss_in_simulate_compare_and_solve() {
    let v = three_verdicts(
        "deadline",
        "min-dissipation-charge",
        "p:25",
        &["constraints.lockup_deadline_s=0.3"],
    );
    let c = same_everywhere(&v, "lockup_deadline");
    assert_eq!(c["met"], false);
    // p:25 locks up at c.value; the miss is the lock-up time less the deadline.
    let lock = c["value"].as_f64().unwrap();
    assert!(lock > 0.3);
    assert!((c["violation"].as_f64().unwrap() - (lock - 0.3)).abs() < 1e-12);
    assert_eq!(c["at_s"].as_f64().unwrap(), lock);
}

#[test]
fn a_missed_budget_is_the_same_miss_in_simulate_compare_and_solve() {
    let v = three_verdicts(
        "budget",
        "min-time-charge",
        "p:50",
        &["constraints.clutch_energy_budget_j=40000"],
    );
    let c = same_everywhere(&v, "clutch_energy_budget");
    assert_eq!(c["met"], false);
    let loss = c["value"].as_f64().unwrap();
    assert!((c["violation"].as_f64().unwrap() - (loss - 40000.0)).abs() < 1e-9);
}

#[test]
fn the_power_cap_binds_in_the_plant_and_is_reported_alike() {
    let v = three_verdicts(
        "power-cap",
        "min-time-charge",
        "p:50",
        &["constraints.power_cap_w=150000"],
    );
    let c = same_everywhere(&v, "power_cap");
    // The plant holds T_kw w_w at the cap: met, binding, the peak at the cap.
    assert_eq!(c["met"], true);
    assert_eq!(c["enforced_by_plant"], true);
    assert!(c["note"].as_str().unwrap().contains("binding"));
    let peak = c["value"].as_f64().unwrap();
    assert!(
        (peak - 150_000.0).abs() <= 1e-6 * 150_000.0,
        "peak {peak} W"
    );
    // And its consequence, the target, is judged alike too.
    same_everywhere(&v, "target");
}

#[test]
fn a_discharge_after_its_lead_in_is_judged_alike_to_the_integrators_tolerance() {
    // simulate runs the report's discharge as written, 30 s of lead-in included; compare
    // and solve start the event from the lead-in's state at the trigger (the same state,
    // to the bit). The same miss, to the integrator's accuracy: the two runs take
    // different steps, and the slowly closing slip of p:25 makes its lock-up time
    // sensitive (at rtol 1e-10 the two agree to 7e-7 of it; at 1e-12 to 5e-9).
    let v = verdicts_on(
        "discharge",
        "min-dissipation-discharge",
        "7",
        "p:25",
        &["constraints.lockup_deadline_s=0.1", "choices.gear=7"],
    );
    let kind = "lockup_deadline";
    let c: Vec<&Value> = v.iter().map(|x| check(x, kind)).collect();
    for (who, other) in [("compare", c[1]), ("solve", c[2])] {
        assert_eq!(c[0]["met"], other["met"], "{who}");
        let (a, b) = (
            c[0]["violation"].as_f64().unwrap(),
            other["violation"].as_f64().unwrap(),
        );
        let lock = c[0]["value"].as_f64().unwrap();
        assert!((a - b).abs() <= 1e-5 * lock, "{who}: {a} vs {b}");
    }
    assert_eq!(c[0]["met"], false);
}

#[test]
fn a_small_miss_is_written_in_digits_that_can_be_read() {
    use kers_opt::problem::constraints::{ConstraintSet, SIM_TOLERANCE};
    use kers_opt::problem::ConstraintKind;
    use kers_opt::sim::Controller;

    let p = common::problem("min-dissipation-charge", &[]);
    let setup = common::setup(&p, Some(3));
    let r = common::run(&p, Some(3), &Controller::p(50.0));
    let lockup = r.lockup_time_s.unwrap();
    for (early, words) in [(5e-4, "0.500 ms"), (2e-6, "2.00 µs"), (0.25, "0.250 s")] {
        let set = ConstraintSet {
            lockup_deadline_s: Some(lockup - early),
            horizon_s: 5.0,
            ..Default::default()
        };
        let v = set.judge(&setup.plant, &r, SIM_TOLERANCE);
        let c = v.get(ConstraintKind::LockupDeadline).unwrap();
        assert!(
            c.describe().starts_with(&format!("missed by {words} (at ")),
            "{}",
            c.describe()
        );
        assert_eq!(c.cell(), format!("+{words}"));
    }
}
