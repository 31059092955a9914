//! Shared helpers for the integration tests.
#![allow(dead_code)]

use kers_opt::problem::{load_problem, Problem};
use kers_opt::sim::{simulate, Controller, SimResult, SimSetup};

pub fn problem(name: &str, overrides: &[&str]) -> Problem {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    load_problem(name, &o).expect("built-in problem loads")
}

pub fn setup(p: &Problem, cft: Option<usize>) -> SimSetup {
    p.sim_setup(p.plant(cft, None).expect("plant"))
}

pub fn run(p: &Problem, cft: Option<usize>, c: &Controller) -> SimResult {
    simulate(&setup(p, cft), c, &p.sim_options(None)).expect("simulation runs")
}

pub fn run_rtol(
    p: &Problem,
    cft: Option<usize>,
    c: &Controller,
    rtol: f64,
    record: Option<f64>,
) -> SimResult {
    let mut o = p.sim_options(record);
    o.rtol = rtol;
    simulate(&setup(p, cft), c, &o).expect("simulation runs")
}

/// A folder under the system temp dir, unique to this test process and tag.
pub fn temp_dir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("kers-opt-test-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Runs the binary with extra environment variables.
pub fn kers_env(args: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_kers-opt"));
    c.args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("binary runs")
}

pub fn kers(args: &[&str]) -> std::process::Output {
    kers_env(args, &[])
}

/// Asserts success and parses stdout as JSON.
pub fn json(o: &std::process::Output) -> serde_json::Value {
    assert!(
        o.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("stdout is JSON")
}

/// A solved combination's profile re-simulated from the trigger state and judged by the
/// constraint set rebuilt from the limits it reports it ran under (`imposed`), at the
/// mesh tolerance: a second look at "solved", independent of the solver's own check.
pub fn resimulated_verdict(
    p: &Problem,
    c: &kers_opt::ocp::solve::Combination,
) -> kers_opt::problem::Verdict {
    use kers_opt::ocp::solve::{force_profile, resimulation_setup};
    use kers_opt::problem::constraints::{ConstraintSet, RESIMULATION_TOLERANCE};
    let at = p.trigger_state().expect("the trigger state");
    let plant = p.plant(Some(c.cft_index), Some(c.gear)).expect("plant");
    let setup = resimulation_setup(&p.event_setup(plant.clone(), &at), c);
    let opts = p.sim_options(Some(setup.horizon_s / 4000.0));
    let r = simulate(&setup, &force_profile(c), &opts).expect("the optimum re-simulates");
    let i = c
        .imposed
        .as_ref()
        .expect("a solved combination ran under limits");
    let set = ConstraintSet {
        rate_limit: i.rate_limit_n_per_s,
        clutch_energy_budget_j: i.clutch_energy_budget_j,
        lockup_deadline_s: i.lockup_deadline_s,
        smooth_lockup_force_n: i.smooth_lockup_force_n,
        power_cap_w: i.power_cap_w,
        target_w_f: i.target_flywheel_rpm.map(kers_opt::units::rpm_to_rad_s),
        horizon_s: i.horizon_s,
    };
    set.judge(&plant, &r, RESIMULATION_TOLERANCE)
}

/// The six built-in optimal-control problems (docs/model.md §5), by name.
pub const OCP_PROBLEMS: [&str; 6] = [
    "min-time-charge",
    "min-dissipation-charge",
    "max-recovery-charge",
    "min-time-discharge",
    "min-dissipation-discharge",
    "max-boost-discharge",
];

/// A three-point `sweep` of P gains on `charge` into `out` (a shard for `merge`).
pub fn small_sweep(out: &std::path::Path) {
    let o = kers(&[
        "sweep",
        "charge",
        "--controller",
        "p",
        "--kp",
        "5:200:3",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Every strategy's race lap on a built-in line with the defaults, computed once for the
/// whole test binary (several modules check the same results).
pub fn built_in_lap(track: &str) -> std::sync::Arc<kers_opt::lap::LapResult> {
    use kers_opt::lap::{LapProblem, LapSettings, Silent, Strategy, Track};
    type Laps = std::collections::BTreeMap<String, std::sync::Arc<kers_opt::lap::LapResult>>;
    static LAPS: std::sync::OnceLock<std::sync::Mutex<Laps>> = std::sync::OnceLock::new();
    let laps = LAPS.get_or_init(Default::default);
    if let Some(r) = laps.lock().unwrap().get(track) {
        return r.clone();
    }
    let t = Track::built_in(track, 15.0)
        .expect("built in")
        .expect("valid");
    let params = kers_opt::model::params::Params::default_preset();
    let p = LapProblem::new("lap", &params, Some(60e3), LapSettings::default(), t).unwrap();
    let r = std::sync::Arc::new(kers_opt::lap::run(&p, &Strategy::ALL, &Silent).unwrap());
    laps.lock().unwrap().insert(track.to_string(), r.clone());
    r
}

/// Relative slack between the OCP (50 + 50 intervals) and the simulator (rtol 1e-10):
/// the OCP's mesh error, measured at ~2e-5 on min-time-charge (tests/ocp.rs keeps the
/// N → 2N change below 1e-3).
pub const MESH_TOL: f64 = 1e-4;
