//! Simulator throughput (issue: core). `cargo bench --bench simulate`.
//! One charge with p:50 at the default tolerance, and 10 000 charges over a Kp grid on
//! rayon pools of 1 and 2 threads.

use criterion::{criterion_group, criterion_main, Criterion};
use kers_opt::problem::load_problem;
use kers_opt::sim::{simulate, Controller};
use rayon::prelude::*;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let p = load_problem("charge", &[]).unwrap();
    let setup = p.sim_setup(p.plant(None, None).unwrap());
    let opts = p.sim_options(None);
    c.bench_function("charge_p50_one_simulation", |b| {
        b.iter(|| {
            simulate(black_box(&setup), &Controller::p(50.0), &opts)
                .unwrap()
                .end_time_s
        })
    });
    let gains: Vec<f64> = (0..10_000)
        .map(|i| 5.0 + 195.0 * i as f64 / 9_999.0)
        .collect();
    let mut g = c.benchmark_group("charge_kp_grid_10000");
    g.sample_size(10);
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        g.bench_function(format!("threads_{threads}"), |b| {
            b.iter(|| {
                pool.install(|| {
                    gains
                        .par_iter()
                        .map(|&kp| {
                            simulate(&setup, &Controller::p(kp), &opts)
                                .unwrap()
                                .end_time_s
                        })
                        .sum::<f64>()
                })
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
