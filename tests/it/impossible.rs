//! Impossible requests are refused in physical terms (issue: results that hold off the
//! tested path). A table of requests that no controller can meet, each run through
//! `solve`, `tune` and `compare`: each must say which of the user's constraints it runs
//! into and the physical bound that rules it out, with the numbers, never an internal
//! row name; and the numbers it quotes are checked by a second method.

use crate::common;

use crate::common::{json, kers};
use kers_opt::units::{kmh_to_m_s, rad_s_to_rpm};

/// One impossible request: what to run and what the diagnosis must say.
struct Case {
    tag: &'static str,
    problem: &'static str,
    cft: &'static str,
    gear: Option<&'static str>,
    set: &'static [&'static str],
    /// The physical diagnosis every command must give.
    says: &'static str,
    /// Exit code of tune and compare (3: nothing meets it; 2: a request the car cannot be
    /// in at all, refused as bad input).
    code: i32,
}

const CASES: &[Case] = &[
    Case {
        tag: "deadline",
        problem: "min-dissipation-charge",
        cft: "3",
        gear: None,
        set: &["constraints.lockup_deadline_s=0.1"],
        says: "the lock-up deadline 0.100 s is earlier than the fastest possible lock-up on j = 3",
        code: 3,
    },
    Case {
        tag: "budget",
        problem: "min-time-charge",
        cft: "3",
        gear: None,
        set: &["constraints.clutch_energy_budget_j=1"],
        says: "the clutch-energy budget 1.0000 J is below the least slip loss of a lock-up on j = 3",
        code: 3,
    },
    Case {
        tag: "power-cap",
        problem: "min-time-charge",
        cft: "3",
        gear: None,
        set: &["constraints.power_cap_w=1000"],
        says: "the power cap 1.0 kW is below the",
        code: 3,
    },
    Case {
        tag: "target",
        problem: "min-time-charge",
        cft: "5",
        gear: None,
        set: &[],
        says: "the target flywheel speed 64500 rpm is above the highest flywheel speed reachable on j = 5",
        code: 3,
    },
    Case {
        tag: "rev-limit",
        problem: "min-time-discharge",
        cft: "7",
        gear: Some("2"),
        set: &[],
        says: "above the 18000 rpm rev limit",
        code: 2,
    },
];

/// No internal transcription row names in what a user reads.
fn assert_physical(text: &str, who: &str) {
    for row in [
        "Continuity",
        "Junction",
        "LockUp",
        "SlipNonNegative",
        "RateUp",
        "TauMin(",
        "PowerCap(",
    ] {
        assert!(
            !text.contains(row),
            "{who} names an internal row {row}: {text}"
        );
    }
}

fn args<'a>(cmd: &'a str, c: &'a Case, out: &'a str) -> Vec<&'a str> {
    let mut a = vec![cmd, c.problem, "--cft", c.cft, "--out", out];
    if let Some(g) = c.gear {
        a.extend(["--gear", g]);
    }
    for s in c.set {
        a.extend(["--set", s]);
    }
    a
}

#[test]
fn solve_tune_and_compare_explain_impossible_requests_in_physical_terms() {
    for c in CASES {
        let dir = common::temp_dir(&format!("impossible-{}", c.tag));
        // solve: the combination refused with the diagnosis in solution.json (exit 3),
        // or, when no gear asked for is admissible, the request refused (exit 2).
        let out = dir.join("solve");
        let o = kers(&args("solve", c, out.to_str().unwrap()));
        assert_eq!(o.status.code(), Some(c.code), "{}: solve", c.tag);
        if c.code == 3 {
            let sol: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(out.join("solution.json")).unwrap())
                    .unwrap();
            let comb = &sol["combinations"][0];
            let reason = comb["reason"].as_str().unwrap_or_default();
            assert!(reason.contains(c.says), "{}: solve says {reason}", c.tag);
            assert_physical(reason, c.tag);
            assert_eq!(comb["status"], "infeasible", "{}", c.tag);
        } else {
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(err.contains(c.says), "{}: solve says {err}", c.tag);
            assert!(!out.exists(), "{}: nothing written", c.tag);
        }
        // tune and compare: the same diagnosis, the exit code of the case.
        for cmd in ["tune", "compare"] {
            let out = dir.join(cmd);
            let mut a = args(cmd, c, out.to_str().unwrap());
            if cmd == "tune" {
                a.extend(["--controller", "p"]);
            }
            let o = kers(&a);
            let err = String::from_utf8_lossy(&o.stderr).to_string();
            assert_eq!(o.status.code(), Some(c.code), "{}: {cmd}: {err}", c.tag);
            assert!(err.contains(c.says), "{}: {cmd} says {err}", c.tag);
            assert_physical(&err, c.tag);
        }
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// The number after `needle` in `text` (e.g. "..., 0.213 s" -> 0.213).
fn number_after(text: &str, needle: &str) -> f64 {
    let i = text.find(needle).expect("needle present") + needle.len();
    text[i..]
        .trim_start_matches([' ', ','])
        .split(|ch: char| !(ch.is_ascii_digit() || ch == '.'))
        .next()
        .and_then(|s| s.parse().ok())
        .expect("a number follows")
}

fn solve_reason(problem: &str, extra: &[&str]) -> String {
    let mut a = vec!["solve", problem, "--json", "--out"];
    let out = common::temp_dir(&format!("reason-{problem}-{}", extra.len()));
    let o_s = out.to_str().unwrap().to_string();
    a.push(&o_s);
    a.extend(extra);
    let o = kers(&a);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("solution JSON");
    let _ = std::fs::remove_dir_all(out);
    v["combinations"][0]["reason"]
        .as_str()
        .unwrap_or_default()
        .to_string()
}

#[test]
fn the_quoted_bounds_agree_with_a_second_method() {
    // Fastest lock-up: the simulator with F_N,max from the trigger (const:10000).
    let r = solve_reason(
        "min-dissipation-charge",
        &["--cft", "3", "--set", "constraints.lockup_deadline_s=0.1"],
    );
    let quoted = number_after(&r, "fastest possible lock-up on j = 3 (tau_k = 0.2329)");
    let out = common::temp_dir("bounds-sim");
    let sim = json(&kers(&[
        "simulate",
        "min-dissipation-charge",
        "--cft",
        "3",
        "--controller",
        "const:10000",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]));
    let lock = sim["lockup_time_s"].as_f64().unwrap();
    assert!(
        (quoted - lock).abs() < 1e-3,
        "fastest lock-up {quoted} vs {lock}"
    );

    // Least slip loss of a lock-up that still reaches the target: the min-dissipation
    // optimum with no deadline, solved by the OCP.
    let r = solve_reason(
        "min-time-charge",
        &[
            "--cft",
            "3",
            "--set",
            "constraints.clutch_energy_budget_j=1",
        ],
    );
    let least_kj = number_after(&r, "least slip loss of a lock-up on j = 3 (tau_k = 0.2329)");
    let o = kers(&[
        "solve",
        "min-dissipation-charge",
        "--cft",
        "3",
        "--set",
        "constraints.lockup_deadline_s=null",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let ocp_kj = v["best"]["objective"].as_f64().unwrap() / 1e3;
    assert!(
        (least_kj - ocp_kj).abs() <= 0.01 * ocp_kj,
        "least slip loss {least_kj} kJ vs the OCP's {ocp_kj} kJ"
    );

    // Highest reachable flywheel speed on j = 5: the max-recovery OCP, with the same
    // actuator, over a window that ends where the fastest engagement's event ends
    // (tau_kin at tau_min), stores as much.
    let r = solve_reason("min-time-charge", &["--cft", "5"]);
    let reach = number_after(&r, "reachable on j = 5 (tau_k = 0.4620)");
    let fast = json(&kers(&[
        "simulate",
        "min-time-charge",
        "--cft",
        "5",
        "--controller",
        "const:10000",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]));
    let window = format!("window_s={}", fast["end_time_s"].as_f64().unwrap());
    let o = kers(&[
        "solve",
        "max-recovery-charge",
        "--cft",
        "5",
        "--set",
        &window,
        // The same actuator as min-time-charge's bound.
        "--set",
        "constraints.rate_limit=200000",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let e = v["best"]["objective"]
        .as_f64()
        .expect("max-recovery solves");
    let j_f = 0.026;
    let ocp_rpm = rad_s_to_rpm((2.0 * e / j_f).sqrt());
    assert!(
        (ocp_rpm - reach).abs() <= 1e-3 * reach,
        "reachable {reach} rpm against the max-recovery optimum's {ocp_rpm} rpm"
    );

    // The engine speed of an inadmissible gear: w_e = w_w / (tau_f tau_gb) at the trigger
    // speed the solution states.
    let o = kers(&[
        "solve",
        "min-time-discharge",
        "--cft",
        "7",
        "--gear",
        "all",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let v_kmh = v["trigger_speed_kmh"].as_f64().unwrap();
    let w_e = kmh_to_m_s(v_kmh) / 0.33 / ((1.0 / 4.38) / 2.18);
    let gear2 = v["combinations"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["gear"] == 2)
        .unwrap();
    assert_eq!(gear2["status"], "inadmissible");
    let quoted = gear2["trigger_engine_rpm"].as_f64().unwrap();
    assert!((rad_s_to_rpm(w_e) - quoted).abs() < 1e-6 * quoted);
    let _ = std::fs::remove_dir_all(out);
}

/// The status and reason of `solve PROBLEM --cft 3 --set KEY=VALUE`.
fn solve_status(problem: &str, set: &str) -> (String, String) {
    let out = common::temp_dir(&format!("bracket-{problem}-{}", set.len()));
    let o = kers(&[
        "solve",
        problem,
        "--cft",
        "3",
        "--set",
        set,
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let _ = std::fs::remove_dir_all(out);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("solution JSON");
    let c = &v["combinations"][0];
    (
        c["status"].as_str().unwrap().to_string(),
        c["reason"].as_str().unwrap_or_default().to_string(),
    )
}

#[test]
fn each_quoted_bound_is_tight_the_optimiser_solves_just_beyond_it() {
    // A bound is only a bound if the optimiser cannot do better and can do as well: a
    // limit 3 % beyond it is refused, one 1 % on the feasible side solves.
    let cases: [(&str, &str, &str, f64); 3] = [
        (
            "min-dissipation-charge",
            "constraints.lockup_deadline_s",
            "fastest possible lock-up on j = 3 (tau_k = 0.2329),",
            1.0,
        ),
        (
            "min-time-charge",
            "constraints.clutch_energy_budget_j",
            "least slip loss of a lock-up on j = 3 (tau_k = 0.2329)",
            1e3,
        ),
        (
            "min-time-charge",
            "constraints.power_cap_w",
            "is below the",
            1e3,
        ),
    ];
    for (problem, key, needle, unit) in cases {
        let (_, reason) = solve_status(problem, &format!("{key}=0.001"));
        let bound = number_after(&reason, needle) * unit;
        let (status, why) = solve_status(problem, &format!("{key}={}", 0.97 * bound));
        assert_eq!(status, "infeasible", "{key} at 0.97 x {bound}: {why}");
        let (status, why) = solve_status(problem, &format!("{key}={}", 1.01 * bound));
        assert_eq!(status, "solved", "{key} at 1.01 x {bound}: {why}");
    }
}

#[test]
fn a_trigger_after_the_car_has_stopped_is_refused_as_bad_input() {
    // From 300 km/h the car brakes to rest in about 8 s: a trigger at 10 or 50 s finds it
    // stopped, and there is nothing to recover.
    let dir = std::env::temp_dir().join(format!("kers-late-trigger-{}", std::process::id()));
    for (cmd, t) in [("simulate", "10"), ("solve", "50")] {
        let set = format!("scenario.trigger_time_s={t}");
        let o = kers(&[
            cmd,
            "min-time-charge",
            "--set",
            &set,
            "--out",
            dir.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{cmd}: {err}");
        assert!(
            err.contains("scenario.trigger_time_s = ") && err.contains("stops"),
            "{err}"
        );
        assert!(!dir.exists(), "{cmd} wrote {}", dir.display());
    }
    // A trigger while the car still runs is fine.
    let o = kers(&[
        "simulate",
        "min-time-charge",
        "--set",
        "scenario.trigger_time_s=2",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let v = json(&o);
    assert!(
        v["extremes"]["trigger_speed_kmh"].as_f64().unwrap() > 100.0,
        "{v}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
