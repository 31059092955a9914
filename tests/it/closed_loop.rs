//! The sampled closed loop: with no mismatch the replayed optimum and ff+pi reproduce
//! the optimum; under the robust set the replayed optimum misses the hard deadline where
//! a feedback design meets it; results do not depend on the thread count.

use kers_opt::control::{LoopSettings, ScenarioSet};
use kers_opt::problem::{load_problem, ConstraintKind};
use kers_opt::study::closed_loop::{
    run_closed_loop, run_closed_loop_observed, ClosedLoopJob, ClosedLoopObserver, ClosedLoopStudy,
    LoopControllerSpec,
};

fn study(problem: &str, controllers: Vec<LoopControllerSpec>, set: ScenarioSet) -> ClosedLoopStudy {
    study_on(problem, 3, controllers, set)
}

fn study_on(
    problem: &str,
    cft: usize,
    controllers: Vec<LoopControllerSpec>,
    set: ScenarioSet,
) -> ClosedLoopStudy {
    let p = load_problem(problem, &[]).unwrap();
    let job = ClosedLoopJob {
        controllers,
        cft: Some(cft),
        gear: None,
        scenarios: set,
        settings: LoopSettings::default(),
    };
    run_closed_loop(&p, &job).unwrap()
}

/// What a study reported to its observer.
#[derive(Default)]
struct Counts {
    optimum: std::sync::Mutex<Vec<(usize, usize)>>,
    started: std::sync::Mutex<Vec<usize>>,
    controllers: std::sync::Mutex<Vec<(String, usize, usize)>>,
    runs: std::sync::atomic::AtomicUsize,
}

impl ClosedLoopObserver for Counts {
    fn optimum(&self, done: usize, total: usize) {
        self.optimum.lock().unwrap().push((done, total));
    }
    fn runs_started(&self, total: usize) {
        self.started.lock().unwrap().push(total);
    }
    fn controller(&self, name: &str, index: usize, count: usize) {
        let c = (name.to_string(), index, count);
        self.controllers.lock().unwrap().push(c);
    }
    fn run_done(&self) {
        self.runs.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    }
}

/// The progress a study reports counts the runs of its table (a clairvoyant optimum and
/// every controller per scenario), not the tuner's: ff+pi is tuned by running the loop
/// on every scenario many times.
#[test]
fn the_observer_sees_every_run_of_the_table_once() {
    let p = load_problem("min-time-charge", &[]).unwrap();
    let file = crate::common::temp_dir("observed").with_extension("json");
    let two = r#"{"scenarios": [{"friction_factor": 0.9}, {"friction_factor": 1.1}]}"#;
    std::fs::write(&file, two).unwrap();
    let scenarios = ScenarioSet::parse(file.to_str().unwrap()).unwrap();
    let _ = std::fs::remove_file(&file);
    let controllers = vec![
        LoopControllerSpec::Fixed("p:50".parse().unwrap()),
        LoopControllerSpec::FfPi,
    ];
    let job = ClosedLoopJob {
        controllers,
        cft: Some(3),
        gear: None,
        scenarios,
        settings: LoopSettings::default(),
    };
    let counts = Counts::default();
    let s = run_closed_loop_observed(&p, &job, &counts).unwrap();
    // One ratio asked for: one combination.
    assert_eq!(*counts.optimum.lock().unwrap(), [(0, 1), (1, 1)]);
    // 2 scenarios x (the clairvoyant optimum + 2 controllers).
    assert_eq!(*counts.started.lock().unwrap(), [6]);
    assert_eq!(counts.runs.load(std::sync::atomic::Ordering::SeqCst), 6);
    assert_eq!(
        *counts.controllers.lock().unwrap(),
        [("p:50".to_string(), 1, 2), ("ff+pi".to_string(), 2, 2)]
    );
    // Watching changes nothing.
    let unwatched = run_closed_loop(&p, &job).unwrap();
    assert_eq!(
        serde_json::to_value(&s.controllers).unwrap(),
        serde_json::to_value(&unwatched.controllers).unwrap()
    );
}

#[test]
fn without_mismatch_the_replayed_optimum_and_ff_pi_reproduce_the_optimum() {
    let s = study(
        "min-time-charge",
        vec![LoopControllerSpec::OpenLoop, LoopControllerSpec::FfPi],
        ScenarioSet::Nominal,
    );
    let optimum = s.nominal_optimum.unwrap();
    let clairvoyant = s.scenarios[0].clairvoyant_objective.unwrap();
    // The nominal scenario's clairvoyant optimum is the nominal optimum itself.
    assert!(
        (clairvoyant - optimum).abs() <= 1e-9 * optimum,
        "{clairvoyant} {optimum}"
    );
    each_reproduces_the_optimum(&s);
}

/// Every controller of a nominal study meets the constraints and comes within 0.5 % of
/// the optimum (the issue's bound; the 1 ms hold of a piecewise-linear optimum costs a
/// little).
fn each_reproduces_the_optimum(s: &ClosedLoopStudy) {
    let optimum = s.nominal_optimum.unwrap();
    for c in &s.controllers {
        let r = &c.results[0];
        assert!(r.feasible, "{}: {}", c.name, r.missed);
        let rel = (r.objective - optimum) / optimum;
        assert!(
            rel.abs() < 5e-3,
            "{}: {} against {optimum} ({rel:e})",
            c.name,
            r.objective
        );
    }
}

/// The replayed optimum on the nominal plant at a sample period of `ms`: the deadline
/// check and the slip phase's duration.
fn nominal_replay(ms: f64) -> (serde_json::Value, f64) {
    let p = load_problem("min-dissipation-charge", &[]).unwrap();
    let job = ClosedLoopJob {
        controllers: vec![LoopControllerSpec::OpenLoop],
        cft: Some(3),
        gear: None,
        scenarios: ScenarioSet::Nominal,
        settings: LoopSettings::default().with_sample_s(ms * 1e-3).unwrap(),
    };
    let s = run_closed_loop(&p, &job).unwrap();
    let r = &s.controllers[0].results[0];
    let check = serde_json::to_value(r.constraints.get(ConstraintKind::LockupDeadline)).unwrap();
    (check, r.lockup_time_s.unwrap())
}

/// The min-dissipation optimum locks up exactly at its deadline. Each sample holds the
/// profile's mean over the period, so the held command has the profile's impulse and the
/// slip phase ends where the optimum's does, up to a residual second order in the period
/// (the shift of the impulse within a period moves the speeds the slip rate depends on):
/// within T_s² / T_slip. A hold of the value at the sample lags a rising force by half a
/// period and locks up about T_s / 2 late.
#[test]
fn on_the_nominal_plant_the_replayed_optimum_locks_up_at_its_deadline() {
    for ms in [1.0, 0.7, 5.0] {
        let (check, lockup) = nominal_replay(ms);
        let ts = ms * 1e-3;
        let deadline = check["limit"].as_f64().unwrap();
        let late = lockup - deadline;
        assert!(
            late.abs() <= ts * ts / lockup,
            "{ms} ms: locks up {late:e} s after the deadline"
        );
        if ms <= 1.0 {
            assert_eq!(check["met"], true, "{ms} ms: {check}");
        }
    }
}

#[test]
fn under_mismatch_the_replayed_optimum_misses_the_deadline_and_feedback_meets_it() {
    let s = study(
        "min-dissipation-charge",
        vec![
            LoopControllerSpec::OpenLoop,
            LoopControllerSpec::RobustPi,
            LoopControllerSpec::FfPi,
        ],
        ScenarioSet::Robust,
    );
    assert_eq!(s.scenarios.len(), 27);
    let feasible_refs: Vec<bool> = s
        .scenarios
        .iter()
        .map(|sc| sc.clairvoyant_objective.is_some())
        .collect();
    let open = &s.controllers[0];
    // A weaker clutch (mu_d x 0.8) slips longer than the model: the replay locks late.
    let missed: Vec<usize> = open
        .results
        .iter()
        .filter(|r| !r.feasible && feasible_refs[r.scenario])
        .map(|r| r.scenario)
        .collect();
    assert!(
        !missed.is_empty(),
        "the replayed optimum met every deadline"
    );
    for i in 0..9 {
        assert!(
            missed.contains(&i),
            "mu x0.8 scenario {i} met the deadline open loop"
        );
    }
    for c in &s.controllers[1..] {
        for r in &c.results {
            if feasible_refs[r.scenario] {
                assert!(
                    r.feasible,
                    "{} on scenario {}: {}",
                    c.name, r.scenario, r.missed
                );
            }
            // No causal controller beats the clairvoyant optimum.
            if let Some(g) = r.gap_to_clairvoyant_rel {
                assert!(g > -1e-3, "{} on scenario {}: gap {g}", c.name, r.scenario);
            }
        }
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let s = study(
                    "min-dissipation-charge",
                    vec![LoopControllerSpec::RobustPi, LoopControllerSpec::OpenLoop],
                    ScenarioSet::Robust,
                );
                let mut v = serde_json::to_value(&s).unwrap();
                // Compute times and wall time vary by nature; everything else may not.
                v.as_object_mut().unwrap().remove("timing");
                v.to_string()
            })
    };
    assert_eq!(run(1), run(2));
}

use crate::common;

use crate::common::{json, kers};

#[test]
fn the_command_refuses_bad_requests_before_anything_runs() {
    let base = common::temp_dir("closed-loop-bad");
    let out = base.join("out");
    let bad_file = base.join("plants.json");
    std::fs::create_dir_all(&base).unwrap();
    std::fs::write(&bad_file, r#"{"scenarios": [{"friction_factor": 0.0}]}"#).unwrap();
    let typo = base.join("typo.json");
    std::fs::write(&typo, r#"{"scenarios": [{"friction": 0.8}]}"#).unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["--sample-ms", "0"], "--sample-ms"),
        (&["--sample-ms", "NaN"], "--sample-ms"),
        (
            &["--sample-ms", "51"],
            "--sample-ms = 51: must be a number from 0.01 to 50",
        ),
        (&["--controller", "mpcc"], "--controller = mpcc"),
        (&["--controller", "p:50;wobble"], "--controller = wobble"),
        (&["--controller", "pïd:1,2,3"], "--controller"),
        (&["--scenarios", "/no/such/file.json"], "--scenarios"),
        (
            &["--scenarios", bad_file.to_str().unwrap()],
            "scenarios[0].friction_factor",
        ),
        (&["--scenarios", typo.to_str().unwrap()], "unknown field"),
        (&["--cft", "9"], "--cft"),
        (&["--mpc-on-miss", "never"], "--mpc-on-miss"),
        (&["--mpc-on-miss", "hôld"], "--mpc-on-miss"),
    ];
    for (extra, says) in cases {
        let mut a = vec![
            "closed-loop",
            "min-dissipation-charge",
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        let o = kers(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(says), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?} wrote {}", out.display());
    }
    // A problem without an objective has nothing to compare with.
    let o = kers(&["closed-loop", "charge", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    // A ratio whose plates are in sync at the trigger (min-dissipation-discharge's best,
    // j = 3 in gear 4, locks at once: docs/model.md §5) leaves a clutch controller nothing to do.
    let o = kers(&[
        "closed-loop",
        "min-dissipation-discharge",
        "--controller",
        "p:50",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("the optimum's ratio = j = 3") && err.contains("in sync"),
        "{err}"
    );
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn noise_and_actuator_lag_come_from_a_scenario_file_and_are_seeded() {
    let base = common::temp_dir("closed-loop-noise");
    std::fs::create_dir_all(&base).unwrap();
    let file = base.join("plants.json");
    std::fs::write(
        &file,
        r#"{"scenarios": [
            {"name": "clean"},
            {"name": "noisy", "wheel_speed_noise_rad_s": 0.5, "flywheel_speed_noise_rad_s": 5.0},
            {"name": "lagging", "actuator_time_constant_s": 0.02}
        ]}"#,
    )
    .unwrap();
    let run = |seed: &str, tag: &str| {
        let out = base.join(tag);
        let o = kers(&[
            "closed-loop",
            "min-time-charge",
            "--cft",
            "3",
            "--controller",
            "open-loop;robust-pi",
            "--scenarios",
            file.to_str().unwrap(),
            "--seed",
            seed,
            "--json",
            "--out",
            out.to_str().unwrap(),
        ]);
        let mut v = json(&o);
        v.as_object_mut().unwrap().remove("timing");
        v
    };
    let (a, b, c) = (run("1", "a"), run("1", "b"), run("2", "c"));
    assert_eq!(a, b, "the same seed gives the same study");
    let obj = |v: &serde_json::Value, ctl: usize, sc: usize| {
        v["controllers"][ctl]["results"][sc]["objective"]
            .as_f64()
            .unwrap()
    };
    // The replayed profile ignores the sensors, so noise cannot change it ...
    assert_eq!(obj(&a, 0, 1), obj(&a, 0, 0));
    // ... but a feedback law sees it, and another seed is another draw.
    assert_ne!(obj(&a, 1, 1), obj(&a, 1, 0));
    assert_ne!(obj(&a, 1, 1), obj(&c, 1, 1));
    assert_eq!(
        obj(&a, 1, 0),
        obj(&c, 1, 0),
        "no noise, no dependence on the seed"
    );
    // A lagging actuator delays the engagement of the replayed optimum.
    assert!(
        obj(&a, 0, 2) > obj(&a, 0, 0),
        "{} {}",
        obj(&a, 0, 2),
        obj(&a, 0, 0)
    );
    let _ = std::fs::remove_dir_all(&base);
}

/// The sampled loop converges to the continuous-time simulation as the sample period
/// shrinks, at first order (a zero-order hold lags by half a period): an independent
/// check of the hold, the sample times and the sign of the law.
#[test]
fn the_sampled_pi_converges_to_the_continuous_one() {
    use kers_opt::control::controllers::SampledPid;
    use kers_opt::control::run_loop;
    use kers_opt::ocp::solve::CombinationSolver;
    use kers_opt::problem::Objective;
    use kers_opt::sim::controller::Controller;
    use kers_opt::sim::simulate::{simulate, SimOptions};

    let p = load_problem("min-dissipation-charge", &[]).unwrap();
    let set = CombinationSolver::new(&p, 3, 7).unwrap().constraints();
    let at = p.trigger_state().unwrap();
    let sc = ScenarioSet::Nominal
        .build(&p, 3, 7, &at, &set)
        .unwrap()
        .remove(0);
    let Controller::Pid(pid) = Controller::pi(50.0, 1.0) else {
        unreachable!()
    };
    let continuous = simulate(&sc.setup, &Controller::Pid(pid), &SimOptions::default())
        .unwrap()
        .lockup_time_s
        .unwrap();
    let err = |ts: f64, delay: bool| {
        let settings = LoopSettings::default()
            .with_sample_s(ts)
            .unwrap()
            .with_delay(delay);
        let mut c = SampledPid::new(pid, sc.model.clone(), ts);
        let r = run_loop(&sc, &mut c, &settings, &set, Objective::MinDissipation).unwrap();
        r.result.lockup_time_s.unwrap() - continuous
    };
    let (e1, e2, e3) = (err(1e-3, false), err(1e-4, false), err(1e-5, false));
    assert!(e1.abs() < 1e-2, "{e1}");
    // First order: each tenfold finer sample cuts the error about tenfold.
    assert!((e1 / e2 - 10.0).abs() < 3.0, "{e1} {e2}");
    assert!((e2 / e3 - 10.0).abs() < 3.0, "{e2} {e3}");
    // A one-sample delay applies the force of the previous sample. The slip only falls,
    // so that older force of K_p s is the larger one and the clutch locks earlier than
    // without the delay, by about a period (the first period's 0 N costs less).
    let d = err(1e-3, true) - e1;
    assert!(d < 0.0 && d > -5e-3, "{d}");
}

/// The friction estimator converges to the true mu_d before lock-up on every robust
/// plant (each slips for 0.36 to 0.44 s): within 1 % without noise and 5 % with the
/// default sensor noise. It runs beside a fixed PI that drives the clutch.
#[test]
fn the_friction_estimator_converges_before_lock_up() {
    use kers_opt::control::controllers::SampledPid;
    use kers_opt::control::estimator::FrictionRls;
    use kers_opt::control::{run_loop, Measurement, SampledController};
    use kers_opt::model::plant::Plant;
    use kers_opt::ocp::solve::CombinationSolver;
    use kers_opt::problem::Objective;
    use kers_opt::sim::controller::Controller;

    struct Watched {
        pi: SampledPid,
        rls: FrictionRls,
        nominal: Plant,
        last: f64,
        log: Vec<(f64, f64)>,
    }
    impl SampledController for Watched {
        fn command(&mut self, m: &Measurement) -> f64 {
            self.rls
                .update(&self.nominal, m, m.applied_force.unwrap_or(self.last));
            self.log.push((m.t, self.rls.theta()));
            self.last = self.pi.command(m).clamp(0.0, self.nominal.f_max);
            self.last
        }
    }
    let p = load_problem("min-dissipation-charge", &[]).unwrap();
    let set = CombinationSolver::new(&p, 3, 7).unwrap().constraints();
    let at = p.trigger_state().unwrap();
    let Controller::Pid(pid) = Controller::pi(1.0, 70.0) else {
        unreachable!()
    };
    for (plants, tol) in [
        (ScenarioSet::Robust, 0.01),
        (ScenarioSet::RobustNoisy, 0.05),
    ] {
        for sc in plants.build(&p, 3, 7, &at, &set).unwrap() {
            let mut w = Watched {
                pi: SampledPid::new(pid, sc.model.clone(), 1e-3),
                rls: FrictionRls::default(),
                nominal: sc.model.clone(),
                last: 0.0,
                log: Vec::new(),
            };
            let s = LoopSettings::default();
            let r = run_loop(&sc, &mut w, &s, &set, Objective::MinDissipation).unwrap();
            let lock = r.result.lockup_time_s.unwrap();
            assert!(lock > 0.05, "{}: slips {lock} s", sc.name);
            let truth = sc.spec.friction_factor;
            // Every estimate over the last 10 ms of the slip.
            for &(t, theta) in w.log.iter().filter(|(t, _)| *t > lock - 0.01) {
                let err = (theta - truth).abs() / truth;
                assert!(
                    err < tol,
                    "{} at {t:.3} s: {theta} against {truth}",
                    sc.name
                );
            }
        }
    }
}

/// The ratios of `problem` whose nominal optimum solves, with a slip phase.
fn feasible_ratios(problem: &str) -> Vec<usize> {
    let p = load_problem(problem, &[]).unwrap();
    let sol = kers_opt::ocp::solve::solve_problem(&p, None, None).unwrap();
    let mut js: Vec<usize> = sol
        .combinations
        .iter()
        .filter(|c| c.status.is_solved() && c.phase_durations_s[0] > 0.0)
        .map(|c| c.cft_index)
        .collect();
    js.sort_unstable();
    js.dedup();
    js
}

/// With no mismatch and no noise, at 1 ms samples, the MPC (with and without the
/// estimator) meets every constraint and comes within 0.5 % of the clairvoyant optimum
/// on every ratio whose optimum exists, on both problems the MPC serves (issue #25): a
/// deadline margin that grows only with a measured mismatch costs nothing here, and a
/// long slip phase is predicted on intervals of at most 25 ms.
#[test]
fn without_mismatch_the_mpc_reproduces_the_optimum_on_every_ratio() {
    for problem in ["min-dissipation-charge", "min-time-charge"] {
        let ratios = feasible_ratios(problem);
        assert_eq!(ratios, [0, 1, 2, 3], "{problem}");
        for j in ratios {
            let s = study_on(
                problem,
                j,
                vec![LoopControllerSpec::Mpc, LoopControllerSpec::MpcEstimator],
                ScenarioSet::Nominal,
            );
            for c in &s.controllers {
                let r = &c.results[0];
                assert!(r.feasible, "{problem} j = {j}, {}: {}", c.name, r.missed);
                let gap = r.gap_to_clairvoyant_rel.unwrap();
                assert!(
                    gap.abs() < 5e-3,
                    "{problem} j = {j}, {}: gap {:+.3} %",
                    c.name,
                    100.0 * gap
                );
            }
        }
    }
}

#[test]
fn a_request_without_a_solved_optimum_says_why_in_physical_terms() {
    // j = 7 cannot reach the target flywheel speed: there is no profile to start from.
    let out = common::temp_dir("closed-loop-infeasible");
    let o = kers(&[
        "closed-loop",
        "min-time-charge",
        "--cft",
        "7",
        "--scenarios",
        "nominal",
        "--controller",
        "open-loop",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("j = 7") && err.contains("infeasible") && err.contains("rpm"),
        "{err}"
    );
    assert!(!out.exists());
}

/// The MPC with the friction estimator meets the hard lock-up deadline on every robust
/// plant where the clairvoyant optimum is feasible, its worst slip loss is below the
/// robustly tuned PI's (issue #13's test), and its worst gap to the clairvoyant optimum
/// is below 1 % (issue #25).
#[test]
fn the_mpc_with_the_estimator_meets_every_deadline_and_beats_the_robust_pi() {
    let s = study(
        "min-dissipation-charge",
        vec![
            LoopControllerSpec::RobustPi,
            LoopControllerSpec::MpcEstimator,
        ],
        ScenarioSet::Robust,
    );
    let (pi, mpc) = (&s.controllers[0], &s.controllers[1]);
    for r in &mpc.results {
        if s.scenarios[r.scenario].clairvoyant_objective.is_some() {
            assert!(r.feasible, "scenario {}: {}", r.scenario, r.missed);
        }
    }
    assert!(
        mpc.worst_objective < pi.worst_objective,
        "MPC worst {} against robust PI worst {}",
        mpc.worst_objective,
        pi.worst_objective
    );
    meets_every_feasible_scenario_within(&s, 1, 1e-2);
}

/// Controller `c` of `s` meets every constraint wherever the clairvoyant optimum is
/// feasible, with a worst gap to it below `worst`.
fn meets_every_feasible_scenario_within(s: &ClosedLoopStudy, c: usize, worst: f64) {
    let c = &s.controllers[c];
    for r in &c.results {
        if s.scenarios[r.scenario].clairvoyant_objective.is_some() {
            assert!(
                r.feasible,
                "{}, scenario {}: {}",
                c.name, r.scenario, r.missed
            );
        }
    }
    let gap = c.worst_gap_rel.unwrap();
    assert!(gap < worst, "{}: worst gap {:+.3} %", c.name, 100.0 * gap);
}

/// On the robust set, on every ratio whose nominal optimum exists, of min-time-charge (a
/// rate-limited ramp, a speed to reach) and min-dissipation-charge (a hard deadline),
/// the MPC with the estimator meets every constraint wherever the clairvoyant optimum
/// is feasible and stays within 1 % of it.
#[test]
fn the_mpc_with_the_estimator_stays_within_one_percent_on_every_robust_ratio() {
    for problem in ["min-time-charge", "min-dissipation-charge"] {
        for j in feasible_ratios(problem) {
            let s = study_on(
                problem,
                j,
                vec![LoopControllerSpec::MpcEstimator],
                ScenarioSet::Robust,
            );
            assert_eq!(s.scenarios.len(), 27);
            meets_every_feasible_scenario_within(&s, 0, 1e-2);
        }
    }
}

/// With sensor noise and the estimator (robust+noise, min-dissipation-charge j = 3), the
/// bounded real-time step keeps the plan fresh: fewer than 1 % of the samples hold a
/// stale plan, every constraint is met wherever the clairvoyant optimum is feasible, and
/// the mean gap stays below the 3.4 % that handing every missed QP to clarabel reached
/// (issue #25's bound). On j = 0, where the deadline is tightest against the slip phase,
/// an elastic plan (one that relaxes the deadline it cannot meet) is not followed when
/// the model can no longer lock up in time: the MPC clamps, and every deadline holds.
#[test]
fn with_sensor_noise_the_real_time_step_keeps_the_plan_fresh() {
    let s = study(
        "min-dissipation-charge",
        vec![LoopControllerSpec::MpcEstimator],
        ScenarioSet::RobustNoisy,
    );
    let c = &s.controllers[0];
    let (held, samples) = (c.missed_qp.unwrap(), s.timing.controllers[0].samples);
    assert!(held * 100 < samples, "{held} of {samples} samples held");
    meets_every_feasible_scenario_within(&s, 0, 0.10);
    let mean = c.mean_gap_rel.unwrap();
    assert!(mean < 0.034, "mean gap {:+.2} %", 100.0 * mean);
    let s = study_on(
        "min-dissipation-charge",
        0,
        vec![LoopControllerSpec::MpcEstimator],
        ScenarioSet::RobustNoisy,
    );
    meets_every_feasible_scenario_within(&s, 0, 0.5);
}

/// An MPC on j = 3, gear 7, 1 ms samples, of a problem with a deadline
/// (min-dissipation-charge) and one with a rate-limited ramp (min-time-charge), with the
/// problem's constraints and its robust set of plants.
struct RobustMpc {
    name: &'static str,
    goal: kers_opt::problem::Objective,
    set: kers_opt::problem::constraints::ConstraintSet,
    scenarios: Vec<kers_opt::control::LoopScenario>,
    mpc: kers_opt::control::mpc::Mpc,
}

fn robust_mpcs() -> Vec<RobustMpc> {
    use kers_opt::control::mpc::Mpc;
    use kers_opt::ocp::solve::CombinationSolver;
    use kers_opt::problem::Objective;
    [
        ("min-dissipation-charge", Objective::MinDissipation),
        ("min-time-charge", Objective::MinTime),
    ]
    .into_iter()
    .map(|(name, goal)| {
        let p = load_problem(name, &[]).unwrap();
        let set = CombinationSolver::new(&p, 3, 7).unwrap().constraints();
        let at = p.trigger_state().unwrap();
        let scenarios = ScenarioSet::Robust.build(&p, 3, 7, &at, &set).unwrap();
        let mpc = Mpc::new(&p, 3, 7, set, 1e-3, 1).unwrap();
        RobustMpc {
            name,
            goal,
            set,
            scenarios,
            mpc,
        }
    })
    .collect()
}

/// Real time without a clock: on the robust set of min-dissipation-charge (a hard
/// deadline) and min-time-charge (a rate-limited ramp), with and without the estimator,
/// every sample's QP is certified by the active-set prediction (a few factorisations)
/// or the MPC clamps: none holds its last plan for want of a solution. (The compute
/// times themselves are in benches/mpc.rs and results/performance.md.)
#[test]
fn every_mpc_sample_is_solved_by_the_prediction_or_a_clamp() {
    use kers_opt::control::run_loop;

    for RobustMpc {
        name,
        goal,
        set,
        scenarios,
        mpc: base,
    } in robust_mpcs()
    {
        for estimator in [false, true] {
            let mut samples = 0;
            for sc in &scenarios {
                let mut mpc = if estimator {
                    base.clone().with_estimator()
                } else {
                    base.clone()
                };
                let r = run_loop(sc, &mut mpc, &LoopSettings::default(), &set, goal).unwrap();
                samples += r.compute.len();
                assert_eq!(
                    mpc.missed(),
                    0,
                    "{name}, estimator {estimator}, {}",
                    sc.name
                );
            }
            assert!(samples > 5_000, "{samples}");
        }
    }
}

/// The multi-level real-time iteration (a sample whose active set holds keeps the last
/// linearisation and its factorisation) is the same controller as linearising at every
/// sample, to the convergence of one SQP iteration per sample: on the robust set of
/// min-dissipation-charge and min-time-charge, j = 3, with the estimator, every scenario
/// meets the same constraints and its objective agrees to 1e-5 relative (the tolerance
/// of `benches/compare_solve.py` where iteration paths differ), while most samples keep
/// the Jacobian.
#[test]
fn keeping_the_jacobian_changes_no_closed_loop_figure() {
    use kers_opt::control::mpc::Mpc;
    use kers_opt::control::run_loop;

    for RobustMpc {
        name,
        goal,
        set,
        scenarios,
        mpc,
    } in robust_mpcs()
    {
        let base = mpc.with_estimator();
        let (mut kept, mut samples) = (0, 0);
        for sc in &scenarios {
            let run =
                |mpc: &mut Mpc| run_loop(sc, mpc, &LoopSettings::default(), &set, goal).unwrap();
            let (mut multi, mut every) = (base.clone(), base.clone().linearising_every_sample());
            let (a, b) = (run(&mut multi), run(&mut every));
            let tag = format!("{name}, {}", sc.name);
            assert_eq!(every.kept_jacobians(), 0, "{tag}");
            assert_eq!(a.verdict.met, b.verdict.met, "{tag}");
            let (x, y) = (a.objective, b.objective);
            assert!((x - y).abs() <= 1e-5 * y.abs(), "{tag}: {x} against {y}");
            kept += multi.kept_jacobians();
            samples += a.compute.len();
        }
        assert!(
            2 * kept > samples,
            "{name}: {kept} of {samples} samples kept the Jacobian"
        );
    }
}

/// Where the prediction misses most (min-dissipation-discharge, j = 6: about 5 % of the
/// samples on the robust set), holding the last plan costs next to nothing against
/// asking clarabel for every missed QP, the unbounded alternative: the same constraints
/// met in the same scenarios, and the mean and worst slip loss within 0.1 %. The hold
/// policy never runs clarabel in a sample, so its work per sample is bounded by the
/// prediction's factorisations.
#[test]
fn holding_the_plan_on_a_missed_qp_costs_next_to_nothing() {
    use kers_opt::control::MissPolicy;
    let p = load_problem("min-dissipation-discharge", &[]).unwrap();
    let run = |policy| {
        let job = ClosedLoopJob {
            controllers: vec![LoopControllerSpec::Mpc],
            cft: Some(6),
            gear: None,
            scenarios: ScenarioSet::Robust,
            settings: LoopSettings::default().with_on_miss(policy),
        };
        run_closed_loop(&p, &job).unwrap()
    };
    let (hold, solve) = (run(MissPolicy::Hold), run(MissPolicy::Solve));
    let (h, s) = (&hold.controllers[0], &solve.controllers[0]);
    let missed = h.missed_qp.unwrap();
    let samples = hold.timing.controllers[0].samples;
    assert!(
        missed > 0 && missed * 10 < samples,
        "{missed} of {samples} missed"
    );
    for (a, b) in h.results.iter().zip(&s.results) {
        assert_eq!(a.feasible, b.feasible, "scenario {}", a.scenario);
    }
    for (x, y) in [
        (h.mean_objective, s.mean_objective),
        (h.worst_objective, s.worst_objective),
    ] {
        assert!((x - y).abs() <= 1e-3 * y, "{x} against {y}");
    }
}

/// The significant digits of a number as written (`0.00012` has 2, `1917.01` has 6).
fn significant_digits(number: &str) -> usize {
    let digits: String = number.chars().filter(char::is_ascii_digit).collect();
    digits
        .trim_start_matches('0')
        .trim_end_matches('0')
        .len()
        .max(1)
}

/// The numbers of a spec (`pi:1.5,2` gives 1.5 and 2), as written.
fn spec_numbers(spec: &str) -> Vec<&str> {
    spec.split_once(':').unwrap().1.split(',').collect()
}

#[test]
fn a_tuned_law_reads_in_six_digits_and_its_json_keeps_every_bit() {
    use kers_opt::sim::Controller;
    use kers_opt::tune::ControllerKind;
    let tuned = [ControllerKind::P, ControllerKind::Pi];
    let s = study(
        "min-dissipation-charge",
        tuned.map(LoopControllerSpec::Tuned).to_vec(),
        ScenarioSet::Nominal,
    );
    let md = kers_opt::report::closed_loop::table_md(&s);
    let json: serde_json::Value = serde_json::to_value(&s).unwrap();
    for c in json["controllers"].as_array().unwrap() {
        let law = c["law"].as_str().unwrap();
        let (spec, notes) = law.split_once(';').unwrap_or((law, ""));
        // The JSON's spec round-trips: the law the loop ran, to the last bit.
        let ran: Controller = spec.parse().unwrap();
        assert_eq!(ran.to_string(), spec);
        let name = c["name"].as_str().unwrap();
        let line = md
            .lines()
            .find_map(|l| l.strip_prefix(&format!("- {name}: ")))
            .unwrap_or_else(|| panic!("{name} in {md}"));
        let (shown, shown_notes) = line.split_once(';').unwrap_or((line, ""));
        assert_eq!(shown_notes, notes, "{line}");
        assert_eq!(
            shown.split_once(':').unwrap().0,
            spec.split_once(':').unwrap().0
        );
        for (n, full) in spec_numbers(shown).into_iter().zip(spec_numbers(spec)) {
            let (n_v, full_v): (f64, f64) = (n.parse().unwrap(), full.parse().unwrap());
            assert!(significant_digits(n) <= 6, "{n} in {line}");
            // Rounded to 6 significant digits: within half a unit of the sixth.
            assert!(
                (n_v - full_v).abs() <= 5e-6 * full_v.abs(),
                "{n} against {full}"
            );
        }
    }
}
