//! The MPC's compute per sample in the closed loop (issue #13's real-time target:
//! median ≤ 100 µs, no sample above 500 µs at 1 ms samples).
//! `cargo bench --bench mpc -- --warm-up-time 1 --measurement-time 5`
//!
//! min-dissipation-charge, CFT ratio j = 3, gear 7, 1 ms samples. One criterion
//! iteration is one sample: the loops run whole (the plant, the prepared plan before the
//! event, every sample to lock-up), and only the controller's step of each sample is
//! counted (`LoopRun::compute_s`), so the figure is the mean step over the samples of
//! the runs: the nominal plant alone, or the 27 robust plants in turn; with the estimator
//! also linearising at every sample (no kept Jacobian), the multi-level iteration's
//! reference.

use std::cell::Cell;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use kers_opt::control::mpc::Mpc;
use kers_opt::control::{run_loop, LoopScenario, LoopSettings, SampledController, ScenarioSet};
use kers_opt::ocp::solve::CombinationSolver;
use kers_opt::problem::{load_problem, Objective};

/// Runs `mpc` (a fresh copy each run) over `scenarios` in turn, from `next` on, until
/// `iters` samples are timed; returns their total step time. `next` moves on, so that
/// criterion's successive samples walk through the whole set.
fn timed_samples(
    mpc: &Mpc,
    scenarios: &[LoopScenario],
    next: &Cell<usize>,
    iters: u64,
) -> Duration {
    let p = load_problem("min-dissipation-charge", &[]).unwrap();
    let set = CombinationSolver::new(&p, 3, 7).unwrap().constraints();
    let settings = LoopSettings::default();
    let (mut total, mut done) = (0.0, 0u64);
    loop {
        let sc = &scenarios[next.get() % scenarios.len()];
        next.set(next.get() + 1);
        let mut c = mpc.clone();
        let run = run_loop(
            sc,
            &mut c as &mut dyn SampledController,
            &settings,
            &set,
            Objective::MinDissipation,
        )
        .unwrap();
        for t in run.compute.iter().map(|t| t.wall_s) {
            if done == iters {
                return Duration::from_secs_f64(total);
            }
            total += t;
            done += 1;
        }
    }
}

fn bench(c: &mut Criterion) {
    let p = load_problem("min-dissipation-charge", &[]).unwrap();
    let set = CombinationSolver::new(&p, 3, 7).unwrap().constraints();
    let at = p.trigger_state().unwrap();
    let nominal = ScenarioSet::Nominal.build(&p, 3, 7, &at, &set).unwrap();
    let robust = ScenarioSet::Robust.build(&p, 3, 7, &at, &set).unwrap();
    let mpc = Mpc::new(&p, 3, 7, set, 1e-3, 1).unwrap();
    let with_estimator = mpc.clone().with_estimator();
    // The reference of the multi-level iteration: a linearisation at every sample.
    let every_sample = with_estimator.clone().linearising_every_sample();
    let mut g = c.benchmark_group("mpc_sample");
    for (name, m) in [
        ("mpc", &mpc),
        ("mpc+estimator", &with_estimator),
        ("mpc+estimator_linearising_every_sample", &every_sample),
    ] {
        let next = Cell::new(0);
        g.bench_function(format!("{name}/nominal"), |b| {
            b.iter_custom(|iters| timed_samples(m, &nominal, &next, iters))
        });
        g.bench_function(format!("{name}/robust27"), |b| {
            b.iter_custom(|iters| timed_samples(m, &robust, &next, iters))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
