//! Optimiser timing (issue: optimal engagement). `cargo bench --bench solve`.
//! min-time-charge with 50 + 50 intervals: one ratio (j = 3, the best), the same with
//! clarabel on every QP (`solver.active_set_prediction = false`), and all eight ratios in
//! parallel on the machine's threads.

use criterion::{criterion_group, criterion_main, Criterion};
use kers_opt::ocp::solve_problem;
use kers_opt::problem::{load_problem, Choice};

fn bench(c: &mut Criterion) {
    let p = load_problem("min-time-charge", &[]).unwrap();
    let mut g = c.benchmark_group("min_time_charge_50x50");
    g.sample_size(10);
    g.bench_function("one_ratio_j3", |b| {
        b.iter(|| {
            solve_problem(&p, Some(Choice::One(3)), None)
                .unwrap()
                .combinations[0]
                .objective
        })
    });
    // The same with clarabel on every QP (no active-set prediction), for the ratio.
    let clarabel_only = load_problem(
        "min-time-charge",
        &["solver.active_set_prediction=false".to_string()],
    )
    .unwrap();
    g.bench_function("one_ratio_j3_clarabel_only", |b| {
        b.iter(|| {
            solve_problem(&clarabel_only, Some(Choice::One(3)), None)
                .unwrap()
                .combinations[0]
                .objective
        })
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
