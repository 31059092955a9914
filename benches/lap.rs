//! The lap (issue #26's targets, docs/lap.md): the lap without the KERS at most 5 ms on a
//! 5 km track at 5 m spacing; the optimal strategy at most 3 s cold with 2 threads; a
//! design study's point at most 0.5 s once the per-zone outcomes the varied field leaves
//! unchanged are reused. `cargo bench --bench lap`.

use criterion::{criterion_group, criterion_main, Criterion};
use kers_opt::lap::{self, speed_profile, LapCar, LapCarParams, LapProblem, LapSettings, Reuse};
use kers_opt::lap::{Silent, Strategy, Track};
use kers_opt::model::params::Params;
use std::hint::black_box;

fn problem(energy: f64) -> LapProblem {
    let monza = Track::built_in("monza", 15.0).unwrap().unwrap();
    let settings = LapSettings {
        energy_per_lap_j: energy,
        ..LapSettings::default()
    };
    LapProblem::new(
        "lap",
        &Params::default_preset(),
        Some(60e3),
        settings,
        monza,
    )
    .unwrap()
}

fn bench(c: &mut Criterion) {
    let car = LapCar::new(&Params::default_preset(), LapCarParams::default()).unwrap();
    // Monza: 5 758 m, 1 152 points.
    let monza = Track::built_in("monza", 15.0).unwrap().unwrap();
    c.bench_function("monza_no_kers_lap", |b| {
        b.iter(|| speed_profile(black_box(&car), black_box(&monza)).lap_time_s)
    });
    let text = kers_opt::lap::track::BUILT_IN[2].1;
    c.bench_function("monza_read_and_curvature", |b| {
        b.iter(|| {
            Track::from_csv("monza", "monza", black_box(text), 15.0)
                .unwrap()
                .length()
        })
    });
    let mut slow = c.benchmark_group("lap_kers");
    slow.sample_size(10);
    let p = problem(400e3);
    slow.bench_function("monza_optimal_cold", |b| {
        b.iter(|| lap::run(black_box(&p), &[Strategy::Optimal], &Silent).unwrap())
    });
    slow.bench_function("monza_all_strategies_cold", |b| {
        b.iter(|| lap::run(black_box(&p), &Strategy::ALL, &Silent).unwrap())
    });
    // A study over the rules' energy above two thirds of a full flywheel (617 kJ), where
    // the optimiser's grid stays as it is: every point after the first reuses the
    // outcomes.
    let reuse = Reuse::default();
    lap::run_reusing(&problem(500e3), &[Strategy::Optimal], &Silent, &reuse).unwrap();
    let other = problem(450e3);
    slow.bench_function("monza_optimal_design_point_reused", |b| {
        b.iter(|| {
            lap::run_reusing(black_box(&other), &[Strategy::Optimal], &Silent, &reuse).unwrap()
        })
    });
    slow.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
