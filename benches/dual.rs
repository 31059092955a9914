//! Our dual numbers against num-dual's (issue: the code shaped like the best tools of the
//! field): the Jacobian of one phase-1 shooting interval (6 inputs: the state, F_N at
//! both ends, T1; 4 RK4 sub-steps of the right-hand side), as the transcription computes
//! 50 of them per SQP iteration. `cargo bench --features num-dual --bench dual`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use kers_opt::model::scalar::Dual;
use kers_opt::ocp::solve::combination_nlp;
use kers_opt::problem::load_problem;
use num_dual::DualSVec64;

fn bench(c: &mut Criterion) {
    let p = load_problem("min-time-charge", &[]).unwrap();
    let (tr, z0) = combination_nlp(&p, 3, 7).unwrap();
    let z = tr.unscale(&z0);
    let l = tr.layout;
    let x = [
        z[l.x1(10, 0)],
        z[l.x1(10, 1)],
        z[l.x1(10, 2)],
        z[l.f1 + 10],
        z[l.f1 + 11],
        z[l.t1],
    ];
    let dt_of = |t1: f64| t1 / l.n1 as f64;
    let mut g = c.benchmark_group("slip_interval_jacobian");
    g.bench_function("kers_opt_dual6", |b| {
        b.iter(|| {
            let v: [Dual<6>; 6] = std::array::from_fn(|k| Dual::var(black_box(x[k]), k));
            let dt = v[5] / l.n1 as f64;
            tr.slip_interval([v[0], v[1], v[2]], v[3], v[4], dt)
        })
    });
    g.bench_function("num_dual_dualsvec64_6", |b| {
        b.iter(|| {
            let v: [DualSVec64<6>; 6] =
                std::array::from_fn(|k| DualSVec64::from_re(black_box(x[k])).derivative(k));
            let dt = v[5] / l.n1 as f64;
            tr.slip_interval([v[0], v[1], v[2]], v[3], v[4], dt)
        })
    });
    // The same values in f64, the floor of any dual arithmetic.
    g.bench_function("f64_values_only", |b| {
        b.iter(|| tr.slip_interval([black_box(x[0]), x[1], x[2]], x[3], x[4], dt_of(x[5])))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
