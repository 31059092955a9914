//! Optimiser timing (issue: optimal engagement). `cargo bench --bench solve`.
//! min-time-charge with 50 + 50 intervals: one ratio (j = 3, the best; and at 100 + 100
//! for the scaling), the same with
//! clarabel on every QP (`solver.active_set_prediction = false`), and all eight ratios in
//! parallel on the machine's threads. Then the SQP alone on j = 3 (the NLP and its start
//! built once), at 50 + 50 and 100 + 100, with the plain QPs the prediction misses by
//! clarabel or by the structured (Riccati) interior point.

use criterion::{criterion_group, criterion_main, Criterion};
use kers_opt::ocp::solve::combination_nlp;
use kers_opt::ocp::solve_problem;
use kers_opt::ocp::sqp::{solve, QpMethods, SqpSettings};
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
    let fine = load_problem(
        "min-time-charge",
        &[
            "mesh.slip_intervals=100".to_string(),
            "mesh.locked_intervals=100".to_string(),
        ],
    )
    .unwrap();
    g.bench_function("one_ratio_j3_100x100", |b| b.iter(|| one_ratio(&fine)));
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
    let mut g = c.benchmark_group("sqp_j3");
    g.sample_size(20);
    for n in [50, 100] {
        let mesh = [
            format!("mesh.slip_intervals={n}"),
            format!("mesh.locked_intervals={n}"),
        ];
        let p = load_problem("min-time-charge", &mesh).unwrap();
        let (tr, z0) = combination_nlp(&p, 3, 7).unwrap();
        for (name, methods) in [
            ("clarabel", QpMethods::ActiveSet),
            ("structured", QpMethods::ActiveSetRiccati),
        ] {
            let settings = SqpSettings::default().with_qp_methods(methods);
            g.bench_function(format!("{n}x{n}_{name}"), |b| {
                b.iter(|| solve(&tr, &z0, &settings, &mut ()).objective)
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
