//! The lap without a KERS (issue #26's target: at most 5 ms on a 5 km track at 5 m
//! spacing). `cargo bench --bench lap`.

use criterion::{criterion_group, criterion_main, Criterion};
use kers_opt::lap::{speed_profile, LapCar, LapCarParams, Track};
use kers_opt::model::params::Params;
use std::hint::black_box;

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
}

criterion_group!(benches, bench);
criterion_main!(benches);
