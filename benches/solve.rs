//! Optimiser timing (issue: optimal engagement). `cargo bench --bench solve`.
//! min-time-charge with 50 + 50 intervals: one ratio (j = 3, the best), the same with
//! clarabel on every QP (`solver.active_set_prediction = false`), and all eight ratios in
//! parallel on the machine's threads.

use criterion::{criterion_group, criterion_main, Criterion};
use kers_opt::ocp::solve_problem;
use kers_opt::problem::{load_problem, Choice, Problem};

fn one_ratio(p: &Problem) -> Option<f64> {
    solve_problem(p, Some(Choice::One(3)), None)
        .unwrap()
        .combinations[0]
        .objective
}

fn bench(c: &mut Criterion) {
    let p = load_problem("min-time-charge", &[]).unwrap();
    // The same problem with clarabel on every QP (no active-set prediction), for the ratio.
    let clarabel_only = load_problem(
        "min-time-charge",
        &["solver.active_set_prediction=false".to_string()],
    )
    .unwrap();
    let mut g = c.benchmark_group("min_time_charge_50x50");
    g.sample_size(10);
    g.bench_function("one_ratio_j3", |b| b.iter(|| one_ratio(&p)));
    g.bench_function("one_ratio_j3_clarabel_only", |b| {
        b.iter(|| one_ratio(&clarabel_only))
    });
    g.bench_function("all_eight_ratios", |b| {
        b.iter(|| {
            solve_problem(&p, None, None)
                .unwrap()
                .best
                .unwrap()
                .objective
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
