//! The structured QP as a sparse clarabel QP: the fallback and the tests' reference.
//!
//! Built from the stages as the user gave them ([`super::Stage`]'s A, B, Q, S, R, C, D
//! and bounds), not from the blocks the interior point method reads, so that a test
//! comparing the two solvers also checks that assembly.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolution, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::problem::{OcpQp, Stage};
use super::solution::{OcpQpSolution, SolvedBy, Status};

/// Where a clarabel row's multiplier goes in an [`OcpQpSolution`], and its sign.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    /// π_k[i].
    Dynamics(usize, usize),
    /// lam_x_k[i].
    State(usize, usize),
    /// lam_u_k[i].
    Control(usize, usize),
    /// lam_g_k[i].
    General(usize, usize),
}

/// The QP min ½ vᵀPv + qᵀv s.t. Av + s = b, s ∈ cones, in clarabel's form, with the
/// variables v = (x_0, u_0, x_1, u_1, …) and the rows: the dynamics and the equalities
/// lb = ub (zero cone), then every finite upper and lower bound (nonnegative cone).
#[derive(Debug, Clone)]
pub struct ClarabelQp {
    /// Upper triangle of the cost Hessian.
    pub p: CscMatrix<f64>,
    /// Linear cost.
    pub q: Vec<f64>,
    /// Constraint matrix.
    pub a: CscMatrix<f64>,
    /// Constraint right-hand side.
    pub b: Vec<f64>,
    /// The zero cone of the equalities, then the nonnegative cone.
    pub cones: Vec<SupportedConeT<f64>>,
    offsets: Vec<usize>,
    targets: Vec<(Target, f64)>,
}

/// Triplets of a sparse matrix under construction, row by row.
#[derive(Default)]
struct Rows {
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
    targets: Vec<(Target, f64)>,
}

impl Rows {
    /// Appends the row Σ coef·v_col + s = rhs, its multiplier going to `target` × `sign`.
    fn push(&mut self, entries: &[(usize, f64)], rhs: f64, target: Target, sign: f64) {
        let row = self.b.len();
        for &(col, val) in entries {
            if val != 0.0 {
                self.i.push(row);
                self.j.push(col);
                self.v.push(val);
            }
        }
        self.b.push(rhs);
        self.targets.push((target, sign));
    }
}

/// A row over v as (column, value) entries, its lower and upper bound, its multiplier.
type BoundedRow = (Vec<(usize, f64)>, f64, f64, Target);

/// Every bound and general row of stage k.
fn stage_rows(k: usize, st: &Stage, off: usize) -> Vec<BoundedRow> {
    let (nx, nu) = (st.nx, st.nu);
    let mut rows = Vec::new();
    for i in 0..nx {
        rows.push((
            vec![(off + i, 1.0)],
            st.lbx[i],
            st.ubx[i],
            Target::State(k, i),
        ));
    }
    for i in 0..nu {
        rows.push((
            vec![(off + nx + i, 1.0)],
            st.lbu[i],
            st.ubu[i],
            Target::Control(k, i),
        ));
    }
    for i in 0..st.c.nrows() {
        let e = (0..nx)
            .map(|j| (off + j, st.c[(i, j)]))
            .chain((0..nu).map(|j| (off + nx + j, st.d[(i, j)])))
            .collect();
        rows.push((e, st.lg[i], st.ug[i], Target::General(k, i)));
    }
    rows
}

/// Upper-triangle triplets of the stage Hessian [Q Sᵀ; S R] at offset `off`.
fn push_hessian(st: &Stage, off: usize, p: &mut Rows) {
    let (nx, nu) = (st.nx, st.nu);
    let mut put = |r: usize, c: usize, v: f64| {
        if v != 0.0 {
            p.i.push(off + r);
            p.j.push(off + c);
            p.v.push(v);
        }
    };
    for c in 0..nx {
        for r in 0..=c {
            put(r, c, st.q[(r, c)]);
        }
    }
    for c in 0..nu {
        for r in 0..nx {
            put(r, nx + c, st.s[(c, r)]);
        }
        for r in 0..=c {
            put(nx + r, nx + c, st.r[(r, c)]);
        }
    }
}

/// How rows with lb = ub reach clarabel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EqualityRows {
    /// As equalities (zero cone): unique multipliers, clarabel's usual form.
    ZeroCone,
    /// As two inequalities: clarabel certifies inconsistent equalities this way, where
    /// the zero-cone form can end in a numerical error (its equality block is then rank
    /// deficient), but solves feasible QPs with them less reliably.
    InequalityPair,
}

/// Converts the QP to clarabel's form (see [`ClarabelQp`]).
pub fn to_clarabel(qp: &OcpQp, equalities: EqualityRows) -> ClarabelQp {
    let st = qp.stages();
    let mut offsets = Vec::with_capacity(st.len() + 1);
    let mut n = 0;
    for s in st {
        offsets.push(n);
        n += s.nx + s.nu;
    }
    offsets.push(n);
    let mut eq = Rows::default();
    let mut ineq_hi = Rows::default();
    let mut ineq_lo = Rows::default();
    let mut p = Rows::default();
    let mut q = vec![0.0; n];
    for (k, s) in st.iter().enumerate() {
        let off = offsets[k];
        push_hessian(s, off, &mut p);
        q[off..off + s.nx].copy_from_slice(s.q_lin.as_slice());
        q[off + s.nx..off + s.nx + s.nu].copy_from_slice(s.r_lin.as_slice());
        for i in 0..s.a.nrows() {
            let e: Vec<(usize, f64)> = (0..s.nx)
                .map(|j| (off + j, s.a[(i, j)]))
                .chain((0..s.nu).map(|j| (off + s.nx + j, s.b[(i, j)])))
                .chain(std::iter::once((offsets[k + 1] + i, -1.0)))
                .collect();
            eq.push(&e, -s.b_off[i], Target::Dynamics(k, i), 1.0);
        }
        for (e, lo, hi, t) in stage_rows(k, s, off) {
            if lo == hi && equalities == EqualityRows::ZeroCone {
                eq.push(&e, lo, t, -1.0);
                continue;
            }
            if hi.is_finite() {
                ineq_hi.push(&e, hi, t, -1.0);
            }
            if lo.is_finite() {
                let neg: Vec<(usize, f64)> = e.iter().map(|&(c, v)| (c, -v)).collect();
                ineq_lo.push(&neg, -lo, t, 1.0);
            }
        }
    }
    let me = eq.b.len();
    for part in [ineq_hi, ineq_lo] {
        let shift = eq.b.len();
        eq.i.extend(part.i.iter().map(|r| r + shift));
        eq.j.extend(part.j);
        eq.v.extend(part.v);
        eq.b.extend(part.b);
        eq.targets.extend(part.targets);
    }
    let m = eq.b.len();
    ClarabelQp {
        p: CscMatrix::new_from_triplets(n, n, p.i, p.j, p.v),
        q,
        a: CscMatrix::new_from_triplets(m, n, eq.i, eq.j, eq.v),
        b: eq.b,
        cones: vec![
            SupportedConeT::ZeroConeT(me),
            SupportedConeT::NonnegativeConeT(m - me),
        ],
        offsets,
        targets: eq.targets,
    }
}

fn status_of(s: SolverStatus) -> Status {
    match s {
        SolverStatus::Solved => Status::Solved,
        SolverStatus::PrimalInfeasible => Status::PrimalInfeasible,
        SolverStatus::DualInfeasible => Status::DualInfeasible,
        SolverStatus::MaxIterations => Status::MaxIterations,
        // Reduced-accuracy answers are not trusted either way.
        _ => Status::NumericalError,
    }
}

impl ClarabelQp {
    /// Writes clarabel's solution into `out` (states, controls, multipliers in the
    /// structured solver's sign conventions, status, iterations, objective).
    pub fn read_solution(&self, qp: &OcpQp, sol: &DefaultSolution<f64>, out: &mut OcpQpSolution) {
        for (k, s) in qp.stages().iter().enumerate() {
            let off = self.offsets[k];
            out.x[k].copy_from_slice(&sol.x[off..off + s.nx]);
            out.u[k].copy_from_slice(&sol.x[off + s.nx..off + s.nx + s.nu]);
            out.lam_x[k].fill(0.0);
            out.lam_u[k].fill(0.0);
            out.lam_g[k].fill(0.0);
        }
        for (row, &(target, sign)) in self.targets.iter().enumerate() {
            let z = sign * sol.z[row];
            match target {
                Target::Dynamics(k, i) => out.pi[k][i] = z,
                Target::State(k, i) => out.lam_x[k][i] += z,
                Target::Control(k, i) => out.lam_u[k][i] += z,
                Target::General(k, i) => out.lam_g[k][i] += z,
            }
        }
        out.status = status_of(sol.status);
        out.solved_by = SolvedBy::Clarabel;
        out.iterations = sol.iterations;
        out.objective = qp.objective(&out.x, &out.u);
    }

    /// Solves with clarabel at gap and feasibility tolerance `tol` (absolute and
    /// relative), writing into `out`; a setup failure is a [`Status::NumericalError`].
    pub fn solve(&self, qp: &OcpQp, tol: f64, max_iter: u32, out: &mut OcpQpSolution) {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(max_iter)
            .tol_gap_abs(tol)
            .tol_gap_rel(tol)
            .tol_feas(tol)
            .tol_ktratio(tol.sqrt().min(1e-6))
            .build()
            .expect("clarabel settings from a validated tolerance"); // invariant
        let Ok(mut solver) =
            DefaultSolver::new(&self.p, &self.q, &self.a, &self.b, &self.cones, settings)
        else {
            out.status = Status::NumericalError;
            out.solved_by = SolvedBy::Clarabel;
            return;
        };
        solver.solve();
        self.read_solution(qp, &solver.solution, out);
    }
}

/// Solves the QP with clarabel alone (allocating; the reference of the tests and the
/// fallback): with the lb = ub rows as equalities, and if that ends in a numerical
/// error, as pairs of inequalities.
pub fn solve_with_clarabel(qp: &OcpQp, tol: f64, max_iter: u32) -> OcpQpSolution {
    let mut out = OcpQpSolution::zeros(qp);
    to_clarabel(qp, EqualityRows::ZeroCone).solve(qp, tol, max_iter, &mut out);
    if out.status == Status::NumericalError {
        let first = out.iterations;
        to_clarabel(qp, EqualityRows::InequalityPair).solve(qp, tol, max_iter, &mut out);
        out.iterations += first;
    }
    out
}
