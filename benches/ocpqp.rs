//! The structured QP solver against clarabel on a QP of the transcription's shape
//! (`cargo bench --bench ocpqp -- --warm-up-time 1 --measurement-time 3`).
//!
//! Phase 1 (slip): N1 stages with x = (w_w, w_f, Q, T1, T2), u = F_N; phase 2
//! (locked): N2 stages with x = (w_w, w_f, T1, T2), u = T_kw; the durations are the
//! parameter states (identity dynamics). Bounds on F_N, T_kw and w_f, the physical
//! initial state fixed, a terminal equality on w_w, a proximal Hessian as in the SQP and
//! the linear cost T1 + T2 of min-time. 50 + 50 and 100 + 100 stages. Its stages fit the
//! interior point's small fixed-size kernel (1 control, 5 states, 4 general rows).

use criterion::{criterion_group, criterion_main, Criterion};
use kers_opt::ocp::qp::ocpqp::{
    solve_with_clarabel, IpmSettings, OcpQp, RiccatiIpm, SolvedBy, Stage, Status,
};
use nalgebra::{DMatrix, DVector};

/// Deterministic numbers in [-1, 1] (xorshift), so both solvers see the same QP.
struct Numbers(u64);

impl Numbers {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// A linearised stage: A_x ≈ I + h·J (nx_next × nx_phys), A_p the duration sensitivity.
fn phase_stage(r: &mut Numbers, nx: usize, nx_next: usize, n: usize) -> Stage {
    let np = 2;
    let h = 1.0 / n as f64;
    let a_x = DMatrix::from_fn(nx_next, nx, |i, j| {
        f64::from(u8::from(i == j)) + 0.2 * h * r.next()
    });
    let a_p = DMatrix::from_fn(nx_next, np, |_, _| h * r.next());
    let b = DMatrix::from_fn(nx_next, 1, |_, _| h * r.next());
    let b_off = DVector::from_fn(nx_next, |_, _| 1e-3 * r.next());
    let nw = nx + np;
    let mut q = DMatrix::identity(nw, nw) * 1e-2;
    q[(0, 1)] = 2e-3;
    q[(1, 0)] = 2e-3;
    Stage::new(nw, 1)
        .with_parametric_dynamics(&a_x, &a_p, &b, &b_off)
        .with_cost(q, DMatrix::zeros(1, nw), DMatrix::identity(1, 1) * 1e-2)
        .with_control_bounds(DVector::from_element(1, 0.0), DVector::from_element(1, 1.0))
}

fn with_speed_bound(st: Stage, nx: usize) -> Stage {
    let mut lb = DVector::from_element(nx, f64::NEG_INFINITY);
    let mut ub = DVector::from_element(nx, f64::INFINITY);
    lb[1] = -0.4;
    ub[1] = 0.4;
    // Durations between 0.01 and 1.
    lb[nx - 2] = -0.5;
    ub[nx - 2] = 0.5;
    lb[nx - 1] = -0.5;
    ub[nx - 1] = 0.5;
    st.with_state_bounds(lb, ub)
}

/// The QP of one SQP iteration of the two-phase transcription with n1 + n2 intervals.
fn transcription_qp(n1: usize, n2: usize) -> OcpQp {
    let mut r = Numbers(0x2545_F491_4F6C_DD1D);
    let mut stages = Vec::with_capacity(n1 + n2 + 1);
    for k in 0..n1 {
        let next = if k + 1 < n1 { 3 } else { 2 };
        stages.push(with_speed_bound(phase_stage(&mut r, 3, next, n1), 5));
    }
    for _ in 0..n2 {
        stages.push(with_speed_bound(phase_stage(&mut r, 2, 2, n2), 4));
    }
    // Terminal stage: w_w fixed (the terminal condition), the min-time cost T1 + T2.
    let mut lb = DVector::from_element(4, f64::NEG_INFINITY);
    let mut ub = DVector::from_element(4, f64::INFINITY);
    (lb[0], ub[0]) = (0.05, 0.05);
    let terminal = Stage::new(4, 0)
        .with_cost(
            DMatrix::identity(4, 4) * 1e-2,
            DMatrix::zeros(0, 4),
            DMatrix::zeros(0, 0),
        )
        .with_linear_cost(
            DVector::from_vec(vec![0.0, 0.0, 1.0, 1.0]),
            DVector::zeros(0),
        )
        .with_state_bounds(lb, ub);
    stages.push(terminal);
    // Initial physical state fixed (the step from the current linearisation point).
    let first = stages[0].clone();
    let (mut lb, mut ub) = (
        DVector::from_element(5, -0.5),
        DVector::from_element(5, 0.5),
    );
    for i in 0..3 {
        (lb[i], ub[i]) = (0.0, 0.0);
    }
    lb[1] = -0.4;
    ub[1] = 0.4;
    (lb[1], ub[1]) = (0.0, 0.0);
    stages[0] = first.with_state_bounds(lb, ub);
    OcpQp::new(stages).expect("the benchmark QP is valid")
}

fn settings() -> IpmSettings {
    IpmSettings::default().with_tolerance(1e-8).unwrap()
}

fn bench(c: &mut Criterion) {
    for (n1, n2) in [(50, 50), (100, 100)] {
        let qp = transcription_qp(n1, n2);
        let mut ipm = RiccatiIpm::new(&qp, settings().with_fallback(false));
        assert_eq!(ipm.solve(&qp).unwrap(), Status::Solved);
        assert_eq!(ipm.solution().solved_by(), SolvedBy::Riccati);
        let reference = solve_with_clarabel(&qp, 1e-8, 200);
        assert_eq!(reference.status(), Status::Solved);
        eprintln!(
            "{n1}+{n2}: Riccati IPM {} iterations, objective {:.10}; clarabel {} iterations, objective {:.10}",
            ipm.solution().iterations(),
            ipm.solution().objective(),
            reference.iterations(),
            reference.objective()
        );
        let mut g = c.benchmark_group(format!("ocpqp_{n1}x{n2}"));
        g.bench_function("riccati_ipm", |b| b.iter(|| ipm.solve(&qp).unwrap()));
        let previous = ipm.solution().clone();
        g.bench_function("riccati_ipm_warm", |b| {
            b.iter(|| ipm.solve_warm(&qp, &previous).unwrap())
        });
        g.bench_function("clarabel", |b| {
            b.iter(|| solve_with_clarabel(&qp, 1e-8, 200).status())
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
