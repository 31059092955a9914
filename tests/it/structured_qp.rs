//! The structured QP solver (Riccati interior point, `kers_opt::ocp::qp::ocpqp`) against
//! independent references: clarabel on the same QP, an LQR solved by the discrete
//! Riccati recursion, and KKT conditions evaluated here from the raw data.
//!
//! Instances are generated from seeds (proptest with a fixed RNG seed, so every run is
//! the same): feasible by construction around a reference trajectory, with strictly
//! convex or singular costs, active and inactive bounds, lb = ub rows, and infeasible
//! or unbounded instances built so for a known reason.

use kers_opt::ocp::qp::ocpqp::{
    solve_with_clarabel, IpmSettings, OcpQp, OcpQpError, OcpQpSolution, RiccatiIpm, SolvedBy,
    Stage, Status, MAX_NG,
};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use proptest::test_runner::{RngSeed, TestRunner};

/// SplitMix64: numbers from a seed, so an instance is reproducible from its seed alone.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unif(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [-1, 1).
    fn sym(&mut self) -> f64 {
        2.0 * self.unif() - 1.0
    }
    fn int(&mut self, lo: usize, hi: usize) -> usize {
        lo + (self.next() % (hi - lo + 1) as u64) as usize
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unif() < p
    }
    fn matrix(&mut self, r: usize, c: usize, scale: f64) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| scale * self.sym())
    }
    fn vector(&mut self, n: usize, scale: f64) -> DVector<f64> {
        DVector::from_fn(n, |_, _| scale * self.sym())
    }
}

/// One stage's raw data, kept here so the KKT checks read the data, not the solver.
#[derive(Debug, Clone)]
struct Raw {
    nx: usize,
    nu: usize,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    b_off: DVector<f64>,
    /// Hessian of [x; u]: [Q Sᵀ; S R].
    h: DMatrix<f64>,
    ql: DVector<f64>,
    rl: DVector<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    lg: DVector<f64>,
    ug: DVector<f64>,
    lbx: DVector<f64>,
    ubx: DVector<f64>,
    lbu: DVector<f64>,
    ubu: DVector<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// Strictly convex cost: unique primal, unique dual where LICQ holds.
    Regular,
    /// Singular Q, zero or singular R (sometimes an LP); finite boxes keep it bounded.
    Degenerate,
    /// A bound on x_{k+1} beyond what the boxes of x_k and u_k can reach.
    UnreachableBound,
    /// x_k, u_k and x_{k+1} all fixed by lb = ub, inconsistently with the dynamics.
    InconsistentEqualities,
    /// A control with zero cost curvature, no effect and no bound, but a linear cost.
    Unbounded,
}

impl Raw {
    fn stage(&self) -> Stage {
        let (nx, nu) = (self.nx, self.nu);
        let q = self.h.view((0, 0), (nx, nx)).into_owned();
        let s = self.h.view((nx, 0), (nu, nx)).into_owned();
        let r = self.h.view((nx, nx), (nu, nu)).into_owned();
        let mut st = Stage::new(nx, nu)
            .with_cost(q, s, r)
            .with_linear_cost(self.ql.clone(), self.rl.clone())
            .with_constraints(
                self.c.clone(),
                self.d.clone(),
                self.lg.clone(),
                self.ug.clone(),
            )
            .with_state_bounds(self.lbx.clone(), self.ubx.clone())
            .with_control_bounds(self.lbu.clone(), self.ubu.clone());
        if self.a.nrows() > 0 {
            st = st.with_dynamics(self.a.clone(), self.b.clone(), self.b_off.clone());
        }
        st
    }
}

fn build(raw: &[Raw]) -> OcpQp {
    OcpQp::new(raw.iter().map(Raw::stage).collect()).expect("generated QPs are valid")
}

/// Bounds around a reference value v: each side absent, at v (lb = ub when both are) or
/// a random distance away.
fn bounds_around(rng: &mut Rng, v: f64, p_inf: f64, p_eq: f64) -> (f64, f64) {
    if rng.chance(p_eq) {
        return (v, v);
    }
    let lo = if rng.chance(p_inf) {
        f64::NEG_INFINITY
    } else {
        v - 0.5 * rng.unif()
    };
    let hi = if rng.chance(p_inf) {
        f64::INFINITY
    } else {
        v + 0.5 * rng.unif()
    };
    (lo, hi)
}

/// Stage dimensions: one or two "phases" of constant (nx, nu), or random per stage.
fn dimensions(rng: &mut Rng, n: usize) -> Vec<(usize, usize)> {
    let pick = |rng: &mut Rng| {
        let nx = if rng.chance(0.1) {
            rng.int(1, 8)
        } else {
            rng.int(1, 5)
        };
        let nu = if rng.chance(0.1) {
            rng.int(0, 4)
        } else {
            rng.int(0, 2)
        };
        (nx, nu)
    };
    if rng.chance(0.2) {
        return (0..n).map(|_| pick(rng)).collect();
    }
    let first = pick(rng);
    let second = pick(rng);
    let switch = rng.int(0, n);
    (0..n)
        .map(|k| if k < switch { first } else { second })
        .collect()
}

/// A positive semidefinite Hessian of order n: LLᵀ (+0.1 I when strictly convex), rank
/// n − 1 or less when singular.
fn hessian(rng: &mut Rng, n: usize, strict: bool) -> DMatrix<f64> {
    if strict {
        let l = rng.matrix(n, n, 0.7);
        &l * l.transpose() + DMatrix::identity(n, n) * 0.1
    } else if n == 0 || rng.chance(0.2) {
        DMatrix::zeros(n, n)
    } else {
        let rank = rng.int(0, n - 1);
        let l = rng.matrix(n, rank, 0.7);
        &l * l.transpose()
    }
}

/// A QP feasible by construction: bounds and rows are placed around a trajectory of the
/// dynamics, which therefore satisfies them.
fn generate(seed: u64, kind: Kind) -> Vec<Raw> {
    let mut rng = Rng(seed);
    let n = rng.int(1, 60);
    let dims = dimensions(&mut rng, n);
    let strict = kind != Kind::Degenerate;
    let boxed = kind == Kind::Degenerate;
    let (p_inf, p_eq) = if boxed { (0.0, 0.03) } else { (0.2, 0.03) };
    let mut x = rng.vector(dims[0].0, 1.0);
    let fix_x0 = rng.chance(0.5);
    let mut raw = Vec::with_capacity(n);
    for k in 0..n {
        let (nx, nu) = dims[k];
        let u = rng.vector(nu, 1.0);
        let mut stage = Raw {
            nx,
            nu,
            a: DMatrix::zeros(0, nx),
            b: DMatrix::zeros(0, nu),
            b_off: DVector::zeros(0),
            h: hessian(&mut rng, nx + nu, strict),
            ql: rng.vector(nx, 3.0),
            rl: rng.vector(nu, 3.0),
            c: DMatrix::zeros(0, nx),
            d: DMatrix::zeros(0, nu),
            lg: DVector::zeros(0),
            ug: DVector::zeros(0),
            lbx: DVector::from_element(nx, f64::NEG_INFINITY),
            ubx: DVector::from_element(nx, f64::INFINITY),
            lbu: DVector::from_element(nu, f64::NEG_INFINITY),
            ubu: DVector::from_element(nu, f64::INFINITY),
        };
        for i in 0..nx {
            if k == 0 && fix_x0 {
                (stage.lbx[i], stage.ubx[i]) = (x[i], x[i]);
            } else if boxed || rng.chance(0.4) {
                (stage.lbx[i], stage.ubx[i]) = bounds_around(&mut rng, x[i], p_inf, p_eq);
            }
        }
        for i in 0..nu {
            if boxed || rng.chance(0.6) {
                (stage.lbu[i], stage.ubu[i]) = bounds_around(&mut rng, u[i], p_inf, p_eq);
            }
        }
        if rng.chance(0.4) {
            let m = rng.int(1, 2);
            stage.c = rng.matrix(m, nx, 1.0);
            stage.d = rng.matrix(m, nu, 1.0);
            let v = &stage.c * &x + &stage.d * &u;
            let (lg, ug): (Vec<f64>, Vec<f64>) = v
                .iter()
                .map(|&vi| bounds_around(&mut rng, vi, 0.3, 0.05))
                .unzip();
            stage.lg = DVector::from_vec(lg);
            stage.ug = DVector::from_vec(ug);
        }
        if k + 1 < n {
            let nn = dims[k + 1].0;
            let mut a = rng.matrix(nn, nx, 0.4 / (nx as f64).sqrt());
            for i in 0..nn.min(nx) {
                a[(i, i)] += 0.8;
            }
            stage.a = a;
            stage.b = rng.matrix(nn, nu, 0.5);
            stage.b_off = rng.vector(nn, 0.2);
            x = &stage.a * &x + &stage.b * &u + &stage.b_off;
        }
        raw.push(stage);
    }
    match kind {
        Kind::UnreachableBound => make_unreachable(&mut rng, &mut raw),
        Kind::InconsistentEqualities => make_inconsistent(&mut rng, &mut raw),
        Kind::Unbounded => make_unbounded(&mut rng, &mut raw),
        Kind::Regular | Kind::Degenerate => {}
    }
    raw
}

/// Boxes [-1, 1] on x_k and u_k make |x_{k+1,i} − b_i| ≤ Σ_j |A_ij| + Σ_j |B_ij|; a lower
/// bound one above that on x_{k+1,i} cannot be met.
fn make_unreachable(rng: &mut Rng, raw: &mut Vec<Raw>) {
    if raw.len() < 2 {
        raw.push(Raw { ..raw[0].clone() });
        let nx = raw[0].nx;
        raw[0].a = DMatrix::identity(nx, nx);
        raw[0].b = DMatrix::zeros(nx, raw[0].nu);
        raw[0].b_off = DVector::zeros(nx);
    }
    let k = rng.int(0, raw.len() - 2);
    let st = &mut raw[k];
    st.lbx.fill(-1.0);
    st.ubx.fill(1.0);
    st.lbu.fill(-1.0);
    st.ubu.fill(1.0);
    let i = rng.int(0, st.a.nrows() - 1);
    let reach: f64 = st.a.row(i).abs().sum() + st.b.row(i).abs().sum();
    let bound = st.b_off[i] + reach + 1.0;
    let next = &mut raw[k + 1];
    next.lbx[i] = bound;
    next.ubx[i] = next.ubx[i].max(bound + 1.0);
}

/// x_k = 0, u_k = 0 and x_{k+1,i} = b_i + 1 by lb = ub: the dynamics give b_i.
fn make_inconsistent(rng: &mut Rng, raw: &mut Vec<Raw>) {
    if raw.len() < 2 {
        make_unreachable(rng, raw);
        return;
    }
    let k = rng.int(0, raw.len() - 2);
    let st = &mut raw[k];
    st.lbx.fill(0.0);
    st.ubx.fill(0.0);
    st.lbu.fill(0.0);
    st.ubu.fill(0.0);
    // Rows on this stage could contradict the fixing first; drop them.
    st.c = DMatrix::zeros(0, st.nx);
    st.d = DMatrix::zeros(0, st.nu);
    st.lg = DVector::zeros(0);
    st.ug = DVector::zeros(0);
    let i = rng.int(0, st.a.nrows() - 1);
    let v = st.b_off[i] + 1.0;
    raw[k + 1].lbx[i] = v;
    raw[k + 1].ubx[i] = v;
}

/// A control with no curvature, no coupling, no bound and a cost 1·u: the objective
/// goes to −∞. A new control where a stage has room for one, else control 0 made so.
fn make_unbounded(rng: &mut Rng, raw: &mut [Raw]) {
    let k = rng.int(0, raw.len() - 1);
    let st = &mut raw[k];
    let (nx, nu) = (st.nx, st.nu);
    let j = if nu < 4 {
        let mut h = DMatrix::zeros(nx + nu + 1, nx + nu + 1);
        h.view_mut((0, 0), (nx + nu, nx + nu)).copy_from(&st.h);
        st.h = h;
        st.nu += 1;
        st.rl = st.rl.clone().insert_row(nu, 0.0);
        st.b = st.b.clone().insert_column(nu, 0.0);
        st.d = st.d.clone().insert_column(nu, 0.0);
        st.lbu = st.lbu.clone().insert_row(nu, 0.0);
        st.ubu = st.ubu.clone().insert_row(nu, 0.0);
        nu
    } else {
        0
    };
    let col = nx + j;
    st.h.row_mut(col).fill(0.0);
    st.h.column_mut(col).fill(0.0);
    st.rl[j] = 1.0;
    st.b.column_mut(j).fill(0.0);
    st.d.column_mut(j).fill(0.0);
    st.lbu[j] = f64::NEG_INFINITY;
    st.ubu[j] = f64::INFINITY;
}

/// ∞-norm residuals of the KKT conditions of a solution, from the raw data:
/// (stationarity, dynamics, bound violation, complementarity, wrong-signed multiplier).
fn kkt(raw: &[Raw], s: &OcpQpSolution) -> [f64; 5] {
    let mut r = [0.0f64; 5];
    for (k, st) in raw.iter().enumerate() {
        let (x, u) = (&s.x()[k], &s.u()[k]);
        let xu = DVector::from_iterator(st.nx + st.nu, x.iter().chain(u.iter()).copied());
        // [Q Sᵀ; S R][x; u] + [q; r] + [A B]ᵀπ_k − [π_{k−1}; 0] − [Cᵀ; Dᵀ]λ_g − λ_box.
        let mut grad = &st.h * &xu;
        grad.rows_mut(0, st.nx).add_assign(&st.ql);
        grad.rows_mut(st.nx, st.nu).add_assign(&st.rl);
        if k + 1 < raw.len() {
            let pi = &s.pi()[k];
            grad.rows_mut(0, st.nx).add_assign(&(st.a.transpose() * pi));
            grad.rows_mut(st.nx, st.nu)
                .add_assign(&(st.b.transpose() * pi));
            let next = &s.x()[k + 1];
            let dyn_res = &st.a * x + &st.b * u + &st.b_off - next;
            r[1] = r[1].max(dyn_res.amax());
        }
        if k > 0 {
            grad.rows_mut(0, st.nx).sub_assign(&s.pi()[k - 1]);
        }
        let lg = &s.lam_g()[k];
        grad.rows_mut(0, st.nx).sub_assign(&(st.c.transpose() * lg));
        grad.rows_mut(st.nx, st.nu)
            .sub_assign(&(st.d.transpose() * lg));
        grad.rows_mut(0, st.nx).sub_assign(&s.lam_x()[k]);
        grad.rows_mut(st.nx, st.nu).sub_assign(&s.lam_u()[k]);
        r[0] = r[0].max(grad.amax());
        let gv = &st.c * x + &st.d * u;
        let rows = [
            (
                x.clone(),
                st.lbx.clone(),
                st.ubx.clone(),
                s.lam_x()[k].clone(),
            ),
            (
                u.clone(),
                st.lbu.clone(),
                st.ubu.clone(),
                s.lam_u()[k].clone(),
            ),
            (gv, st.lg.clone(), st.ug.clone(), lg.clone()),
        ];
        for (v, lo, hi, lam) in rows {
            for i in 0..v.len() {
                r[2] = r[2].max(lo[i] - v[i]).max(v[i] - hi[i]);
                if lam[i] > 0.0 {
                    r[3] = r[3].max(lam[i] * (v[i] - lo[i]));
                    if lo[i] == f64::NEG_INFINITY {
                        r[4] = r[4].max(lam[i]);
                    }
                } else if lam[i] < 0.0 {
                    r[3] = r[3].max(-lam[i] * (hi[i] - v[i]));
                    if hi[i] == f64::INFINITY {
                        r[4] = r[4].max(-lam[i]);
                    }
                }
            }
        }
    }
    r
}

trait AddSub {
    fn add_assign(&mut self, v: &DVector<f64>);
    fn sub_assign(&mut self, v: &DVector<f64>);
}

impl AddSub for nalgebra::DVectorViewMut<'_, f64> {
    fn add_assign(&mut self, v: &DVector<f64>) {
        *self += v;
    }
    fn sub_assign(&mut self, v: &DVector<f64>) {
        *self -= v;
    }
}

/// Largest |a − b| / max(1, |b|) over stages.
fn rel_diff(a: &[DVector<f64>], b: &[DVector<f64>]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(a, b)| a.iter().zip(b.iter()))
        .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
        .fold(0.0, f64::max)
}

/// Every side of every row is either clearly active (multiplier > 1e-3) or clearly
/// inactive (distance > 1e-3) in clarabel's solution: clarabel leaves an active row
/// about gap/λ off its bound (gap ~ 1e-12 at its tightest), which with a smaller λ
/// already moves the multipliers by more than 1e-8.
fn strictly_complementary(raw: &[Raw], s: &OcpQpSolution) -> bool {
    raw.iter().enumerate().all(|(k, st)| {
        let gv = &st.c * &s.x()[k] + &st.d * &s.u()[k];
        let rows = [
            (&s.x()[k], &st.lbx, &st.ubx, &s.lam_x()[k]),
            (&s.u()[k], &st.lbu, &st.ubu, &s.lam_u()[k]),
            (&gv, &st.lg, &st.ug, &s.lam_g()[k]),
        ];
        rows.iter().all(|(v, lo, hi, lam)| {
            (0..v.len()).all(|i| {
                let clear = |dist: f64| dist > 1e-3 || lam[i].abs() > 1e-3;
                lo[i] == hi[i] || (clear(v[i] - lo[i]) && clear(hi[i] - v[i]))
            })
        })
    })
}

/// The gradients of the dynamics and of the active rows (clarabel's solution) are
/// linearly independent with some margin (LICQ, smallest singular value ≥ 1e-2 of the
/// largest): the multipliers are unique and a KKT residual ε moves them by at most
/// about ε/σ_min, so agreement to 1e-8 is a fair demand. Dense SVD, only called when
/// the multipliers of the two solvers differ.
fn well_conditioned_licq(raw: &[Raw], s: &OcpQpSolution) -> bool {
    let offsets: Vec<usize> = raw
        .iter()
        .scan(0, |o, st| {
            let v = *o;
            *o += st.nx + st.nu;
            Some(v)
        })
        .collect();
    let n: usize = raw.iter().map(|st| st.nx + st.nu).sum();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for (k, st) in raw.iter().enumerate() {
        let off = offsets[k];
        for i in 0..st.a.nrows() {
            let mut r = vec![0.0; n];
            (0..st.nx).for_each(|j| r[off + j] = st.a[(i, j)]);
            (0..st.nu).for_each(|j| r[off + st.nx + j] = st.b[(i, j)]);
            r[offsets[k + 1] + i] = -1.0;
            rows.push(r);
        }
        let gv = &st.c * &s.x()[k] + &st.d * &s.u()[k];
        // Active: near its bound or with a multiplier (the thresholds of
        // `strictly_complementary`), so that no row with a say in the dual is left out.
        let active = |v: f64, lo: f64, hi: f64, lam: f64| {
            (v - lo).abs() < 1e-6 || (hi - v).abs() < 1e-6 || lam.abs() > 1e-6
        };
        for i in 0..st.nx {
            if active(s.x()[k][i], st.lbx[i], st.ubx[i], s.lam_x()[k][i]) {
                let mut r = vec![0.0; n];
                r[off + i] = 1.0;
                rows.push(r);
            }
        }
        for i in 0..st.nu {
            if active(s.u()[k][i], st.lbu[i], st.ubu[i], s.lam_u()[k][i]) {
                let mut r = vec![0.0; n];
                r[off + st.nx + i] = 1.0;
                rows.push(r);
            }
        }
        for i in 0..st.c.nrows() {
            if active(gv[i], st.lg[i], st.ug[i], s.lam_g()[k][i]) {
                let mut r = vec![0.0; n];
                (0..st.nx).for_each(|j| r[off + j] = st.c[(i, j)]);
                (0..st.nu).for_each(|j| r[off + st.nx + j] = st.d[(i, j)]);
                rows.push(r);
            }
        }
    }
    if rows.len() > n {
        return false;
    }
    let m = DMatrix::from_fn(rows.len(), n, |i, j| rows[i][j]);
    let sv = m.transpose().svd(false, false).singular_values;
    sv.min() >= 1e-2 * sv.max().max(1.0)
}

/// Tolerances 1e-11; each complementarity product to 1e-13 where the dual is compared.
fn tight() -> IpmSettings {
    IpmSettings::default()
        .with_tolerance(1e-11)
        .unwrap()
        .with_max_iterations(100)
        .unwrap()
}

const CLARABEL_TOL: f64 = 1e-12;

/// Regular instances whose multipliers were compared with clarabel's.
static DUALS_COMPARED: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);

fn settings(dual_accuracy: bool) -> IpmSettings {
    if dual_accuracy {
        tight().with_complementarity_tolerance(1e-12).unwrap()
    } else {
        tight()
    }
}

/// Ours without fallback (the Riccati method alone, complementarity products to 1e-13
/// where the dual is compared) and clarabel (at 1e-12, or 1e-10 where it cannot reach
/// 1e-12: its status is the reference, so it gets the easier tolerance when needed).
fn both(raw: &[Raw], dual_accuracy: bool) -> (OcpQpSolution, OcpQpSolution) {
    let qp = build(raw);
    let mut ipm = RiccatiIpm::new(&qp, settings(dual_accuracy).with_fallback(false));
    ipm.solve(&qp).unwrap();
    let mut reference = solve_with_clarabel(&qp, CLARABEL_TOL, 400);
    if reference.status() == Status::NumericalError {
        reference = solve_with_clarabel(&qp, 1e-10, 400);
    }
    (ipm.solution().clone(), reference)
}

/// A feasible QP: clarabel solves it; the Riccati method alone either solves it, and
/// then agrees with clarabel (objective, KKT residuals from the raw data, primal where
/// unique, dual where strictly complementary and LICQ holds), or says it did not
/// (MaxIterations or NumericalError; the wrapper then returns clarabel's solution).
/// Returns whether the Riccati method solved it.
fn check_feasible(seed: u64, kind: Kind) -> Result<bool, TestCaseError> {
    let raw = generate(seed, kind);
    let (ours, reference) = both(&raw, kind == Kind::Regular);
    if reference.status() != Status::Solved {
        // Too ill-conditioned for clarabel at 1e-10 (seen on a few lb = ub-heavy
        // instances): it must still solve it loosely, and a Solved of ours must pass
        // the KKT test from the raw data.
        let loose = solve_with_clarabel(&build(&raw), 1e-6, 400);
        prop_assert_eq!(loose.status(), Status::Solved, "clarabel on a feasible QP");
        if ours.status() == Status::Solved {
            let res = kkt(&raw, &ours);
            prop_assert!(res.iter().all(|&v| v < 1e-9), "KKT residuals {:?}", res);
        }
        return Ok(ours.status() == Status::Solved);
    }
    if ours.status() != Status::Solved {
        prop_assert!(matches!(
            ours.status(),
            Status::MaxIterations | Status::NumericalError
        ));
        let qp = build(&raw);
        let mut wrapped = RiccatiIpm::new(&qp, settings(kind == Kind::Regular));
        prop_assert_eq!(wrapped.solve(&qp).unwrap(), Status::Solved);
        prop_assert_eq!(wrapped.solution().solved_by(), SolvedBy::Clarabel);
        return Ok(false);
    }
    prop_assert_eq!(ours.solved_by(), SolvedBy::Riccati);
    let res = kkt(&raw, &ours);
    prop_assert!(res.iter().all(|&v| v < 1e-9), "KKT residuals {:?}", res);
    let scale = reference.objective().abs().max(1.0);
    prop_assert!(
        (ours.objective() - reference.objective()).abs() < 1e-8 * scale,
        "objective {} vs clarabel {}",
        ours.objective(),
        reference.objective()
    );
    if kind == Kind::Degenerate {
        // Neither the primal nor the dual need be unique, so the two solutions need not
        // be the same point: agreement is that both are optimal primal-dual pairs to the
        // tolerance, ours above (KKT from the raw data to 1e-9, the same objective) and
        // clarabel's by the same test (to 1e-8: its complementarity is looser).
        let theirs = kkt(&raw, &reference);
        prop_assert!(
            theirs.iter().all(|&v| v < 1e-8),
            "clarabel's KKT residuals {:?}",
            theirs
        );
        return Ok(true);
    }
    // The reference must itself be accurate to be held to 1e-8: its KKT residuals
    // (complementarity above all) within 2e-12; otherwise the primal to 1e-6.
    let reference_accurate = kkt(&raw, &reference).iter().all(|&v| v <= 2e-12);
    let dx = rel_diff(ours.x(), reference.x()).max(rel_diff(ours.u(), reference.u()));
    let primal_tol = if reference_accurate { 1e-8 } else { 1e-6 };
    prop_assert!(
        dx < primal_tol,
        "primal differs from clarabel's by {:e}",
        dx
    );
    if reference_accurate && strictly_complementary(&raw, &reference) {
        let dl = [
            rel_diff(ours.pi(), reference.pi()),
            rel_diff(ours.lam_x(), reference.lam_x()),
            rel_diff(ours.lam_u(), reference.lam_u()),
            rel_diff(ours.lam_g(), reference.lam_g()),
        ];
        let worst = dl.iter().copied().fold(0.0, f64::max);
        let compared = worst < 1e-8 || well_conditioned_licq(&raw, &reference);
        DUALS_COMPARED.fetch_add(u32::from(compared), std::sync::atomic::Ordering::Relaxed);
        prop_assert!(
            worst < 1e-8 || !well_conditioned_licq(&raw, &reference),
            "dual differs from clarabel's by {:?} though LICQ holds with margin; KKT ours {:?} clarabel {:?}",
            dl,
            res,
            kkt(&raw, &reference)
        );
    }
    Ok(true)
}

/// An infeasible (or unbounded) QP: the Riccati method alone never claims a solution,
/// and the wrapper reports what clarabel reports. clarabel certifies every infeasible
/// instance; on the unbounded ones it sometimes stops with a numerical error instead
/// (`certified` false), which the wrapper then passes on: never a Solved.
fn check_infeasible(seed: u64, kind: Kind, expected: Status) -> Result<bool, TestCaseError> {
    let raw = generate(seed, kind);
    let (ours, reference) = both(&raw, false);
    prop_assert!(
        ours.status() != Status::Solved,
        "the Riccati method alone claims a solution"
    );
    let certified = reference.status() == expected;
    if !certified {
        prop_assert_eq!(kind, Kind::Unbounded, "clarabel: {:?}", reference.status());
        prop_assert_eq!(reference.status(), Status::NumericalError);
    }
    let qp = build(&raw);
    let mut ipm = RiccatiIpm::new(&qp, tight());
    prop_assert_eq!(ipm.solve(&qp).unwrap(), reference.status());
    prop_assert_eq!(ipm.solution().solved_by(), SolvedBy::Clarabel);
    Ok(certified)
}

fn config(cases: u32, seed: u64) -> ProptestConfig {
    ProptestConfig {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// Runs `cases` feasible instances of `kind`; the Riccati method must solve at least
/// `min_share` of them itself (the fallback is for the odd hard case, not the rule).
fn feasible_suite(cases: u32, seed: u64, kind: Kind, min_share: f64) {
    let mut runner = TestRunner::new(config(cases, seed));
    let solved = std::cell::Cell::new(0u32);
    runner
        .run(&any::<u64>(), |s| {
            solved.set(solved.get() + u32::from(check_feasible(s, kind)?));
            Ok(())
        })
        .unwrap();
    let share = f64::from(solved.get()) / f64::from(cases);
    eprintln!(
        "{kind:?}: the Riccati method solved {} of {cases}; duals compared on {}",
        solved.get(),
        DUALS_COMPARED.load(std::sync::atomic::Ordering::Relaxed)
    );
    assert!(
        share >= min_share,
        "{kind:?}: only {} of {cases} solved without clarabel",
        solved.get()
    );
}

#[test]
fn regular_qps_agree_with_clarabel() {
    feasible_suite(700, 1, Kind::Regular, 0.65);
}

#[test]
fn degenerate_qps_reach_clarabels_objective() {
    feasible_suite(200, 2, Kind::Degenerate, 0.9);
}

/// Runs `cases` instances of an infeasible `kind`; clarabel must certify at least
/// `min_share` of them.
fn infeasible_suite(cases: u32, seed: u64, kind: Kind, expected: Status, min_share: f64) {
    let mut runner = TestRunner::new(config(cases, seed));
    let certified = std::cell::Cell::new(0u32);
    runner
        .run(&any::<u64>(), |s| {
            certified.set(certified.get() + u32::from(check_infeasible(s, kind, expected)?));
            Ok(())
        })
        .unwrap();
    eprintln!(
        "{kind:?}: clarabel certified {} of {cases}",
        certified.get()
    );
    let share = f64::from(certified.get()) / f64::from(cases);
    assert!(
        share >= min_share,
        "{kind:?}: {} of {cases} certified",
        certified.get()
    );
}

#[test]
fn unreachable_bounds_are_infeasible() {
    infeasible_suite(60, 3, Kind::UnreachableBound, Status::PrimalInfeasible, 1.0);
}

#[test]
fn inconsistent_equalities_are_infeasible() {
    infeasible_suite(
        60,
        4,
        Kind::InconsistentEqualities,
        Status::PrimalInfeasible,
        1.0,
    );
}

#[test]
fn unbounded_costs_are_dual_infeasible() {
    infeasible_suite(40, 5, Kind::Unbounded, Status::DualInfeasible, 0.5);
}

/// An unconstrained LQR with a fixed initial state: the solution is u_k = K_k x_k with
/// the gains of the discrete Riccati recursion P_k = Q + AᵀP A − AᵀP B (R + BᵀP B)⁻¹ BᵀP A,
/// π_k = P_{k+1} x_{k+1} and the cost ½ x_0ᵀ P_0 x_0, computed here with nalgebra.
#[test]
fn an_unconstrained_lqr_matches_the_discrete_riccati_recursion() {
    let mut rng = Rng(7);
    let (nx, nu, n) = (3, 2, 30);
    let a = DMatrix::identity(nx, nx) + rng.matrix(nx, nx, 0.3);
    let b = rng.matrix(nx, nu, 1.0);
    let m = rng.matrix(nx, nx, 1.0);
    let q = &m * m.transpose() + DMatrix::identity(nx, nx);
    let r = DMatrix::identity(nu, nu) * 0.5;
    let qn = &q * 10.0;
    let x0 = rng.vector(nx, 1.0);
    // Backward recursion for the gains.
    let mut p = qn.clone();
    let mut gains = vec![DMatrix::zeros(nu, nx); n];
    let mut costs = vec![qn.clone(); n + 1];
    for k in (0..n).rev() {
        let rb = &r + b.transpose() * &p * &b;
        let kk = -rb
            .clone()
            .cholesky()
            .unwrap()
            .solve(&(b.transpose() * &p * &a));
        p = &q + a.transpose() * &p * &a + a.transpose() * &p * &b * &kk;
        p = (&p + p.transpose()) * 0.5;
        gains[k] = kk;
        costs[k] = p.clone();
    }
    let mut xs = vec![x0.clone()];
    let mut us = Vec::new();
    for k in 0..n {
        us.push(&gains[k] * &xs[k]);
        xs.push(&a * &xs[k] + &b * &us[k]);
    }
    us.push(DVector::zeros(0));
    let zero = |r, c| DMatrix::zeros(r, c);
    let mut stages: Vec<Stage> = (0..n)
        .map(|_| {
            Stage::new(nx, nu)
                .with_cost(q.clone(), zero(nu, nx), r.clone())
                .with_dynamics(a.clone(), b.clone(), DVector::zeros(nx))
        })
        .collect();
    stages[0] = stages[0].clone().with_state_bounds(x0.clone(), x0.clone());
    stages.push(Stage::new(nx, 0).with_cost(qn.clone(), zero(0, nx), zero(0, 0)));
    let qp = OcpQp::new(stages).unwrap();
    let mut ipm = RiccatiIpm::new(&qp, tight().with_fallback(false));
    assert_eq!(ipm.solve(&qp).unwrap(), Status::Solved);
    let s = ipm.solution();
    assert!(
        rel_diff(s.x(), &xs) < 1e-9,
        "states {:e}",
        rel_diff(s.x(), &xs)
    );
    assert!(
        rel_diff(s.u(), &us) < 1e-9,
        "controls {:e}",
        rel_diff(s.u(), &us)
    );
    let pis: Vec<DVector<f64>> = (0..n).map(|k| &costs[k + 1] * &xs[k + 1]).collect();
    assert!(
        rel_diff(s.pi(), &pis) < 1e-9,
        "costates {:e}",
        rel_diff(s.pi(), &pis)
    );
    let cost = 0.5 * x0.dot(&(&costs[0] * &x0));
    assert!((s.objective() - cost).abs() < 1e-9 * cost.max(1.0));
}

#[test]
fn a_solve_on_a_built_workspace_allocates_nothing() {
    let raw = generate(11, Kind::Regular);
    let qp = build(&raw);
    let mut ipm = RiccatiIpm::new(&qp, tight().with_fallback(false));
    assert_eq!(ipm.solve(&qp).unwrap(), Status::Solved);
    let previous = ipm.solution().clone();
    let before = crate::counting::allocations();
    assert_eq!(ipm.solve(&qp).unwrap(), Status::Solved);
    assert_eq!(ipm.solve_warm(&qp, &previous).unwrap(), Status::Solved);
    assert_eq!(
        crate::counting::allocations(),
        before,
        "allocations during the solves"
    );
}

/// The warm start from the solution of a neighbouring QP (clarabel's, so that the test
/// does not rest on a cold solve of this instance).
#[test]
fn a_warm_start_from_a_neighbouring_qp_reaches_clarabels_solution() {
    let raw = generate(21, Kind::Regular);
    let qp = build(&raw);
    let mut ipm = RiccatiIpm::new(&qp, tight().with_fallback(false));
    let previous = solve_with_clarabel(&qp, CLARABEL_TOL, 400);
    assert_eq!(previous.status(), Status::Solved);
    let mut shifted = raw.clone();
    for st in &mut shifted {
        st.ql.iter_mut().for_each(|v| *v += 0.01);
    }
    let qp2 = build(&shifted);
    assert_eq!(ipm.solve_warm(&qp2, &previous).unwrap(), Status::Solved);
    let reference = solve_with_clarabel(&qp2, CLARABEL_TOL, 400);
    assert!(rel_diff(ipm.solution().x(), reference.x()) < 1e-8);
    assert!(rel_diff(ipm.solution().u(), reference.u()) < 1e-8);
}

#[test]
fn invalid_qps_and_settings_are_refused_with_the_reason() {
    let ok = || {
        Stage::new(2, 1).with_dynamics(
            DMatrix::identity(2, 2),
            DMatrix::zeros(2, 1),
            DVector::zeros(2),
        )
    };
    let last = || Stage::new(2, 0);
    assert_eq!(OcpQp::new(vec![]).unwrap_err(), OcpQpError::NoStages);
    let wrong_b = Stage::new(2, 1).with_dynamics(
        DMatrix::identity(2, 2),
        DMatrix::zeros(3, 1),
        DVector::zeros(2),
    );
    assert!(matches!(
        OcpQp::new(vec![wrong_b, last()]),
        Err(OcpQpError::Shape {
            stage: 0,
            what: "B",
            ..
        })
    ));
    let missing = Stage::new(2, 1);
    assert!(matches!(
        OcpQp::new(vec![missing, last()]),
        Err(OcpQpError::Dynamics { stage: 0, .. })
    ));
    let nan = ok().with_linear_cost(DVector::from_vec(vec![f64::NAN, 0.0]), DVector::zeros(1));
    assert!(matches!(
        OcpQp::new(vec![nan, last()]),
        Err(OcpQpError::NotFinite {
            stage: 0,
            what: "q"
        })
    ));
    let empty = last().with_state_bounds(
        DVector::from_vec(vec![1.0, 0.0]),
        DVector::from_vec(vec![0.0, 0.0]),
    );
    assert!(matches!(
        OcpQp::new(vec![ok(), empty]),
        Err(OcpQpError::Bounds {
            stage: 1,
            row: 0,
            ..
        })
    ));
    let concave = last().with_cost(
        -DMatrix::identity(2, 2),
        DMatrix::zeros(0, 2),
        DMatrix::zeros(0, 0),
    );
    assert!(matches!(
        OcpQp::new(vec![ok(), concave]),
        Err(OcpQpError::NotConvex { stage: 1, .. })
    ));
    let big = Stage::new(9, 0);
    assert!(matches!(
        OcpQp::new(vec![big]),
        Err(OcpQpError::TooLarge { what: "nx", .. })
    ));
    let rows = MAX_NG + 1;
    let wide = last().with_constraints(
        DMatrix::zeros(rows, 2),
        DMatrix::zeros(rows, 0),
        DVector::zeros(rows),
        DVector::zeros(rows),
    );
    assert!(matches!(
        OcpQp::new(vec![ok(), wide]),
        Err(OcpQpError::TooLarge {
            stage: 1,
            what: "ng",
            ..
        })
    ));
    assert!(IpmSettings::default().with_tolerance(0.0).is_err());
    assert!(IpmSettings::default().with_tolerance(f64::NAN).is_err());
    assert!(IpmSettings::default().with_max_iterations(0).is_err());
    assert!(IpmSettings::default().with_regularization(1.0).is_err());
    let qp = OcpQp::new(vec![ok(), last()]).unwrap();
    let other = OcpQp::new(vec![last()]).unwrap();
    let mut ipm = RiccatiIpm::new(&qp, IpmSettings::default());
    assert_eq!(
        ipm.solve(&other).unwrap_err(),
        OcpQpError::StructureMismatch
    );
}
