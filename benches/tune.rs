//! Tuning and sweep timing (issue: tuning and sweeps). `cargo bench --bench tune`.
//! A 100 × 100 PI sweep on `charge` on 1 and 2 threads (the speed-up is their ratio),
//! and one tuning run per method. The simulation counts are printed once.

use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use kers_opt::problem::load_problem;
use kers_opt::tune::optimise::{tune, Silent};
use kers_opt::tune::sweep::{parse_range, sweep, Grid};
use kers_opt::tune::{ControllerKind, Evaluator, Method, TuneSettings};

fn bench(c: &mut Criterion) {
    let p = load_problem("charge", &[]).unwrap();
    let ev = Evaluator::new(&p, None, None, None).unwrap();
    let grid = Grid {
        kind: ControllerKind::Pi,
        axes: vec![
            parse_range("--kp", "5:200:100").unwrap(),
            parse_range("--ki", "0.1:100:100:log").unwrap(),
        ],
    };
    let mut g = c.benchmark_group("pi_sweep_100x100_charge");
    g.sample_size(10);
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        g.bench_function(format!("{threads}_threads"), |b| {
            b.iter(|| pool.install(|| sweep(&ev, &grid, None, &[], &()).unwrap().len()))
        });
    }
    g.finish();
    let mut g = c.benchmark_group("tune_pi_charge");
    g.sample_size(10);
    for (method, iters) in [(Method::NelderMead, 200), (Method::Pso, 40)] {
        let s = TuneSettings::new(method)
            .with_max_iterations(iters)
            .unwrap();
        let r = tune(&ev, ControllerKind::Pi, &[], &s, Arc::new(Silent)).unwrap();
        eprintln!(
            "{method}: {} simulations, {} iterations, cost {:.6} s (start {:.6})",
            r.simulations, r.iterations, r.cost, r.start_cost
        );
        g.bench_function(method.name(), |b| {
            b.iter(|| {
                tune(&ev, ControllerKind::Pi, &[], &s, Arc::new(Silent))
                    .unwrap()
                    .cost
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
