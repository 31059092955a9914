//! The sampled closed loop: with no mismatch the replayed optimum and ff+pi reproduce
//! the optimum; under the robust set the replayed optimum misses the hard deadline where
//! a feedback design meets it; results do not depend on the thread count.

use kers_opt::control::{LoopSettings, ScenarioSet};
use kers_opt::problem::load_problem;
use kers_opt::study::closed_loop::{
    run_closed_loop, ClosedLoopJob, ClosedLoopStudy, LoopControllerSpec,
};

fn study(problem: &str, controllers: Vec<LoopControllerSpec>, set: ScenarioSet) -> ClosedLoopStudy {
    let p = load_problem(problem, &[]).unwrap();
    let job = ClosedLoopJob {
        controllers,
        cft: Some(3),
        gear: None,
        scenarios: set,
        settings: LoopSettings::default(),
    };
    run_closed_loop(&p, &job).unwrap()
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
    for c in &s.controllers {
        let r = &c.results[0];
        assert!(r.feasible, "{}: {}", c.name, r.missed);
        let rel = (r.objective - optimum) / optimum;
        // The 1 ms zero-order hold of a piecewise-linear optimum costs a little; 0.5 %
        // is the bound.
        assert!(
            rel.abs() < 5e-3,
            "{}: {} against {optimum} ({rel:e})",
            c.name,
            r.objective
        );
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
                serde_json::to_string(&s).unwrap()
            })
    };
    assert_eq!(run(1), run(2));
}
