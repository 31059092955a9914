//! The structured interior point of [`super::staged`] in fixed-size kernels: every stage
//! padded to w = [u; x] with at most [`NU`] controls and [`NX`] states, nalgebra's stack
//! matrices for its Riccati step (the general [`super::ocpqp::RiccatiIpm`] takes
//! dynamic sizes and spends about 1.9 µs per stage and iteration on this QP; results/
//! performance.md).
//!
//! The method is that of [`super::ocpqp::RiccatiIpm`] (Mehrotra predictor–corrector,
//! the Newton system reduced to an LQ problem and factorised by a backward Riccati
//! recursion, Rao, Wright & Rawlings 1998; Frison & Diehl 2020), with two differences
//! that the SQP's QPs allow: the simple bounds of w are rows of the identity, so they
//! enter the stage Hessian as a diagonal; and a padded slot (a control or state the stage
//! does not have) carries the cost ½ w², no row and no dynamics, so it stays 0.
//!
//! It reports only whether it converged; its point names the active set that the
//! prediction then solves exactly and certifies.

use nalgebra::{SMatrix, SVector};

use super::ocpqp::{add, backward_solve, centring, forward_solve, partial_cholesky, Side};

/// Controls per stage at most.
pub(super) const NU: usize = 1;
/// States per stage at most: the transcription's stages have five (w_w, w_f, Q, F_k and
/// T1 while slipping; w_w, w_f, T1, T2 and, under a power cap, the carried T_kw while
/// locked). Six cost the cold solve 0.2 ms (results/performance.md, session 11).
pub(super) const NX: usize = 5;
/// Stage variables w = [u; x].
pub(super) const NW: usize = NU + NX;
/// General rows per stage at most: four with every limit of docs/model.md §5 set (a locked
/// stage under a power cap: the CVT's two ratio bounds and the cap at both ends of an
/// interval); a stage with more has no stage form, and its QPs stay with clarabel.
/// Five cost 2–3 % of a cold solve (results/performance.md, session 11).
pub(super) const NG: usize = 4;
/// Rows per stage: the NW simple bounds, then the general rows.
const NR: usize = NW + NG;

type W = SVector<f64, NW>;
type X = SVector<f64, NX>;
type R = SVector<f64, NR>;

/// Iterations at most.
const MAX_ITERATIONS: usize = 40;
/// Iterates this large mean divergence.
const DIVERGENCE: f64 = 1e12;
/// Added to the Newton matrix only.
const REGULARIZATION: f64 = 1e-12;
/// The cold start's least slack (a side starts at its gap, or at this): a floor of 1
/// started the SQP's trust-region sides (radius 0.175, scaled) infeasible and cost 3 of
/// 11 iterations (results/performance.md, session 10).
const SLACK_FLOOR: f64 = 0.1;
/// Fraction of the step to the boundary.
const STEP_FRACTION: f64 = 0.995;
/// The centring target's floor, as a fraction of the tolerance.
const MU_FLOOR: f64 = 0.1;
/// Refinement steps on the corrector's direction at most: the Newton matrix grows
/// ill-conditioned as slacks vanish (and at once for a row with equal bounds).
const REFINEMENT_STEPS: usize = 2;

/// One stage's data: diagonal Hessian, gradient, dynamics x_{k+1} = BA w + b, simple
/// bounds of w and general rows lo ≤ G w ≤ hi.
#[derive(Debug, Clone)]
pub(super) struct FixedStage {
    pub h: W,
    pub g: W,
    pub ba: SMatrix<f64, NX, NW>,
    pub b: X,
    pub gr: SMatrix<f64, NG, NW>,
    /// Bounds of the NR rows (±∞ where absent).
    pub lo: R,
    pub hi: R,
}

impl FixedStage {
    /// No cost on the real slots (the caller sets it), ½ w² on the padded ones, no
    /// dynamics, no bounds.
    pub fn empty() -> FixedStage {
        FixedStage {
            h: W::repeat(1.0),
            g: W::zeros(),
            ba: SMatrix::zeros(),
            b: X::zeros(),
            gr: SMatrix::zeros(),
            lo: R::repeat(f64::NEG_INFINITY),
            hi: R::repeat(f64::INFINITY),
        }
    }
}

/// Per-stage iterate, residuals, step and factors.
#[derive(Debug, Clone, Default)]
struct Work {
    w: W,
    pi: X,
    tl: R,
    th: R,
    ll: R,
    lh: R,
    onl: R,
    onh: R,
    /// on / t per side, set by the factorisation: the step's divisions, done once.
    itl: R,
    ith: R,
    rw: W,
    re: X,
    rl: R,
    rh: R,
    rcl: R,
    rch: R,
    dw: W,
    dpi: X,
    dtl: R,
    dth: R,
    dll: R,
    dlh: R,
    m: SMatrix<f64, NW, NW>,
    p: SMatrix<f64, NX, NX>,
    pv: X,
    l: W,
    /// Iterative refinement: the step's error in the stationarity rows; in the backward
    /// pass of [`FixedIpm::refine`], on stages ≥ 1, its x part carries the correction's
    /// Δx from the stage before.
    e: W,
}

/// The solver: a workspace for a number of stages, reused across solves.
#[derive(Debug, Clone)]
pub(super) struct FixedIpm {
    work: Vec<Work>,
    tol: f64,
    progress: Progress,
}

/// How far a run has come: the best of its worst residual and mean product, the
/// iterations since it improved, the iterations done, and whether it failed (then it
/// stays failed until the next start).
#[derive(Debug, Clone, Copy)]
struct Progress {
    best: f64,
    since_best: usize,
    iterations: usize,
    failed: bool,
}

impl Default for Progress {
    fn default() -> Progress {
        Progress {
            best: f64::INFINITY,
            since_best: 0,
            iterations: 0,
            failed: false,
        }
    }
}

/// [w; G w] of a stage.
fn rows(st: &FixedStage, w: &W) -> R {
    let gw = st.gr * w;
    R::from_fn(|i, _| if i < NW { w[i] } else { gw[i - NW] })
}

/// Gᵀ ρ over the NR rows.
fn rows_tr(st: &FixedStage, rho: &R) -> W {
    let rg = SVector::<f64, NG>::from_fn(|i, _| rho[NW + i]);
    rho.fixed_rows::<NW>(0).into_owned() + st.gr.transpose() * rg
}

/// The longest step in [0, alpha] that keeps v + α dv ≥ 0 (an absent side has dv = 0).
fn max_step(v: &R, dv: &R, alpha: f64) -> f64 {
    let mut a = alpha;
    for i in 0..NR {
        // Only where α would cut (-v / dv < a, tested without the division).
        if dv[i] < 0.0 && v[i] < -a * dv[i] {
            a = a.min(-v[i] / dv[i]);
        }
    }
    a
}

/// base + H w + [B A]ᵀπ_k − Gᵀλ − [0; π_{k−1}]: the stationarity residual at a point
/// (base = the gradient) or the error of a step in it (base = the residual).
fn stationarity(st: &FixedStage, base: &W, w: &W, pi: &X, lam: &R, prev_pi: &X) -> W {
    let mut r = base + st.h.component_mul(w) + st.ba.transpose() * pi - rows_tr(st, lam);
    let mut xpart = r.fixed_rows_mut::<NX>(NU);
    xpart -= prev_pi;
    r
}

/// The forward half of a Riccati solve at stage k: l ← L⁻¹ l on the stage's pivots
/// (all of w on stage 0, the controls elsewhere); the x part left for P, returned.
fn forward(m: &SMatrix<f64, NW, NW>, k: usize, l: &mut W) -> X {
    let np = if k == 0 { NW } else { NU };
    forward_solve(m, np, l);
    X::from_fn(|r, _| {
        let mut v = l[NU + r];
        for j in 0..NU {
            v -= m[(NU + r, j)] * l[j];
        }
        v
    })
}

/// The backward half: Δw of stage k from its forward result `l`, its x part already in
/// `dw` (from the stage before; stage 0 solves for all of w).
fn backward(m: &SMatrix<f64, NW, NW>, k: usize, l: &W, dw: &mut W) {
    if k == 0 {
        *dw = -l;
        backward_solve(m, NW, dw);
        return;
    }
    for j in 0..NU {
        let mut v = -l[j];
        for r in 0..NX {
            v -= m[(NU + r, j)] * dw[NU + r];
        }
        dw[j] = v;
    }
    backward_solve(m, NU, dw);
}

/// The x part of w.
fn x_of(w: &W) -> X {
    w.fixed_rows::<NX>(NU).into_owned()
}

impl FixedIpm {
    /// A solver for `n` stages aiming at tolerance `tol` (its centring floor and
    /// refinement target; [`FixedIpm::advance`] says when to stop).
    pub fn new(n: usize, tol: f64) -> FixedIpm {
        FixedIpm {
            work: vec![Work::default(); n],
            tol,
            progress: Progress::default(),
        }
    }

    /// The point of the last solve, per stage.
    pub fn w(&self, k: usize) -> &W {
        &self.work[k].w
    }

    /// The net multiplier λ_l − λ_h of row `i` of stage `k` (> 0: the lower side holds).
    pub fn lambda(&self, k: usize, i: usize) -> f64 {
        self.work[k].ll[i] - self.work[k].lh[i]
    }

    /// The cold start of a run that [`FixedIpm::advance`] then continues; false when
    /// the stages are not the solver's.
    pub fn start(&mut self, stages: &[FixedStage]) -> bool {
        if stages.len() != self.work.len() {
            return false;
        }
        self.cold_start(stages);
        self.progress = Progress::default();
        true
    }

    /// Iterates until every residual is within `tol` (the centring target still aims
    /// at the solver's tolerance, so that a run stopped early continues as one run);
    /// false when the run fails, and from then on until the next start.
    pub fn advance(&mut self, stages: &[FixedStage], tol: f64) -> bool {
        if self.progress.failed {
            return false;
        }
        let done = self.run_to(stages, tol);
        self.progress.failed = !done;
        done
    }

    fn run_to(&mut self, stages: &[FixedStage], tol: f64) -> bool {
        while self.progress.iterations <= MAX_ITERATIONS {
            let (infeasibility, product, mu) = self.residuals(stages);
            if infeasibility <= tol && product <= tol {
                return true;
            }
            // Progress by the mean product: one row's may rise on the way.
            let p = &mut self.progress;
            let worst = infeasibility.max(mu);
            if worst < 0.9 * p.best {
                (p.best, p.since_best) = (worst, 0);
            } else {
                p.since_best += 1;
            }
            if !worst.is_finite() || p.since_best >= 5 || self.diverged() {
                return false;
            }
            if !self.iterate(stages, mu) {
                return false;
            }
            self.progress.iterations += 1;
        }
        false
    }

    fn cold_start(&mut self, stages: &[FixedStage]) {
        for (ws, st) in self.work.iter_mut().zip(stages) {
            ws.w = W::zeros();
            ws.pi = X::zeros();
            let gw = rows(st, &ws.w);
            for i in 0..NR {
                ws.onl[i] = f64::from(u8::from(st.lo[i].is_finite()));
                ws.onh[i] = f64::from(u8::from(st.hi[i].is_finite()));
                ws.tl[i] = if ws.onl[i] > 0.0 {
                    (gw[i] - st.lo[i]).max(SLACK_FLOOR)
                } else {
                    1.0
                };
                ws.th[i] = if ws.onh[i] > 0.0 {
                    (st.hi[i] - gw[i]).max(SLACK_FLOOR)
                } else {
                    1.0
                };
                ws.ll[i] = ws.onl[i];
                ws.lh[i] = ws.onh[i];
            }
        }
    }

    fn diverged(&self) -> bool {
        self.work.iter().any(|ws| {
            ws.w.amax() > DIVERGENCE || ws.ll.amax() > DIVERGENCE || ws.lh.amax() > DIVERGENCE
        })
    }

    /// The residuals; (the largest of them, the largest complementarity product, the
    /// mean one).
    fn residuals(&mut self, stages: &[FixedStage]) -> (f64, f64, f64) {
        let n = self.work.len();
        let (mut worst, mut comp, mut sides, mut product) = (0.0f64, 0.0, 0.0, 0.0f64);
        for k in 0..n {
            let st = &stages[k];
            let prev_pi = if k > 0 {
                self.work[k - 1].pi
            } else {
                X::zeros()
            };
            let next_x = self.work.get(k + 1).map(|nx| x_of(&nx.w));
            let ws = &mut self.work[k];
            ws.rw = stationarity(st, &st.g, &ws.w, &ws.pi, &(ws.ll - ws.lh), &prev_pi);
            worst = worst.max(ws.rw.amax());
            if let Some(xn) = next_x {
                ws.re = st.ba * ws.w + st.b - xn;
                worst = worst.max(ws.re.amax());
            }
            let gw = rows(st, &ws.w);
            for i in 0..NR {
                ws.rl[i] = if ws.onl[i] > 0.0 {
                    gw[i] - st.lo[i] - ws.tl[i]
                } else {
                    0.0
                };
                ws.rh[i] = if ws.onh[i] > 0.0 {
                    st.hi[i] - gw[i] - ws.th[i]
                } else {
                    0.0
                };
                let (cl, ch) = (
                    ws.tl[i] * ws.ll[i] * ws.onl[i],
                    ws.th[i] * ws.lh[i] * ws.onh[i],
                );
                comp += cl + ch;
                sides += ws.onl[i] + ws.onh[i];
                worst = worst.max(ws.rl[i].abs()).max(ws.rh[i].abs());
                product = product.max(cl).max(ch);
            }
        }
        (worst, product, if sides > 0.0 { comp / sides } else { 0.0 })
    }

    fn iterate(&mut self, stages: &[FixedStage], mu: f64) -> bool {
        if !self.factorise(stages) {
            return false;
        }
        for ws in &mut self.work {
            ws.rcl = ws.onl.component_mul(&ws.tl.component_mul(&ws.ll));
            ws.rch = ws.onh.component_mul(&ws.th.component_mul(&ws.lh));
        }
        self.step_direction(stages);
        let alpha_aff = self.step_length(1.0);
        let (comp, sides) = self.work.iter().fold((0.0, 0.0), |acc, ws| {
            let lower = Side::of(&ws.tl, &ws.dtl, &ws.ll, &ws.dll, &ws.onl);
            let upper = Side::of(&ws.th, &ws.dth, &ws.lh, &ws.dlh, &ws.onh);
            add(add(acc, lower.after(alpha_aff)), upper.after(alpha_aff))
        });
        let sigma = centring(comp, sides, mu);
        let target = (sigma * mu).max(MU_FLOOR * self.tol);
        for ws in &mut self.work {
            for i in 0..NR {
                ws.rcl[i] = ws.onl[i] * (ws.tl[i] * ws.ll[i] + ws.dtl[i] * ws.dll[i] - target);
                ws.rch[i] = ws.onh[i] * (ws.th[i] * ws.lh[i] + ws.dth[i] * ws.dlh[i] - target);
            }
        }
        self.step_direction(stages);
        for _ in 0..REFINEMENT_STEPS {
            if self.newton_error(stages) <= 0.1 * self.tol {
                break;
            }
            self.refine(stages);
        }
        let alpha = (STEP_FRACTION * self.step_length(1.0 / STEP_FRACTION)).min(1.0);
        for ws in &mut self.work {
            ws.w += alpha * ws.dw;
            ws.pi += alpha * ws.dpi;
            ws.tl += alpha * ws.dtl;
            ws.th += alpha * ws.dth;
            ws.ll += alpha * ws.dll;
            ws.lh += alpha * ws.dlh;
        }
        true
    }

    /// e = H Δw + [B A]ᵀΔπ_k − [0; Δπ_{k−1}] − Gᵀ(Δλ_l − Δλ_h) + r_w, the step's error in
    /// the stationarity rows of the unregularised Newton system (the other rows hold by
    /// construction); its ∞-norm.
    fn newton_error(&mut self, stages: &[FixedStage]) -> f64 {
        let mut worst = 0.0f64;
        for k in 0..self.work.len() {
            let prev = if k > 0 {
                self.work[k - 1].dpi
            } else {
                X::zeros()
            };
            let (ws, st) = (&mut self.work[k], &stages[k]);
            ws.e = stationarity(st, &ws.rw, &ws.dw, &ws.dpi, &(ws.dll - ws.dlh), &prev);
            worst = worst.max(ws.e.amax());
        }
        worst
    }

    /// One refinement step: the correction for the error e with the same factors (the
    /// Newton system with e as the only right-hand side), added to the step.
    fn refine(&mut self, stages: &[FixedStage]) {
        let n = self.work.len();
        for k in (0..n).rev() {
            let st = &stages[k];
            let pv_next = self.work.get(k + 1).map(|nx| nx.pv);
            let ws = &mut self.work[k];
            ws.l = ws.e;
            if let Some(pv) = pv_next {
                ws.l += st.ba.transpose() * pv;
            }
            ws.pv = forward(&ws.m, k, &mut ws.l);
        }
        for k in 0..n {
            let st = &stages[k];
            let ws = &mut self.work[k];
            let mut cw = ws.e;
            backward(&ws.m, k, &ws.l, &mut cw);
            let gw = rows(st, &cw);
            for i in 0..NR {
                let (ctl, cth) = (ws.onl[i] * gw[i], -ws.onh[i] * gw[i]);
                ws.dtl[i] += ctl;
                ws.dth[i] += cth;
                ws.dll[i] -= ws.itl[i] * ws.ll[i] * ctl;
                ws.dlh[i] -= ws.ith[i] * ws.lh[i] * cth;
            }
            ws.dw += cw;
            if k + 1 < n {
                let dx = st.ba * cw;
                let (p, pv) = (self.work[k + 1].p, self.work[k + 1].pv);
                self.work[k].dpi += pv + p * dx;
                self.work[k + 1].e.fixed_rows_mut::<NX>(NU).copy_from(&dx);
            }
        }
    }

    fn step_length(&self, cap: f64) -> f64 {
        self.work.iter().fold(cap, |a, ws| {
            let a = max_step(&ws.tl, &ws.dtl, a);
            let a = max_step(&ws.th, &ws.dth, a);
            let a = max_step(&ws.ll, &ws.dll, a);
            max_step(&ws.lh, &ws.dlh, a)
        })
    }

    /// Backward Riccati: M_k = H + reg + Gᵀ Σ G + [B A]ᵀ P_{k+1} [B A], its first NU
    /// pivots (all on stage 0), P_k the Schur complement.
    fn factorise(&mut self, stages: &[FixedStage]) -> bool {
        let n = self.work.len();
        for k in (0..n).rev() {
            let st = &stages[k];
            let p_next = self.work.get(k + 1).map(|nx| nx.p);
            let ws = &mut self.work[k];
            ws.itl = ws.onl.component_div(&ws.tl);
            ws.ith = ws.onh.component_div(&ws.th);
            let sig = ws.ll.component_mul(&ws.itl) + ws.lh.component_mul(&ws.ith);
            let mut m = SMatrix::<f64, NW, NW>::from_diagonal(
                &(st.h + W::from_fn(|i, _| sig[i] + REGULARIZATION)),
            );
            let sg = SVector::<f64, NG>::from_fn(|i, _| sig[NW + i]);
            let mut sgr = st.gr;
            for (i, mut row) in sgr.row_iter_mut().enumerate() {
                row *= sg[i];
            }
            m += st.gr.transpose() * sgr;
            if let Some(p) = p_next {
                m += st.ba.transpose() * (p * st.ba);
            }
            let np = if k == 0 { NW } else { NU };
            if !partial_cholesky(&mut m, np) {
                return false;
            }
            for c in 0..NX {
                for r in c..NX {
                    let v = m[(NU + r, NU + c)];
                    ws.p[(r, c)] = v;
                    ws.p[(c, r)] = v;
                }
            }
            ws.m = m;
        }
        true
    }

    /// The Newton step for the complementarity right-hand sides (rcl, rch).
    fn step_direction(&mut self, stages: &[FixedStage]) {
        let n = self.work.len();
        for k in (0..n).rev() {
            let st = &stages[k];
            let next = self.work.get(k + 1).map(|nx| (nx.p, nx.pv));
            let ws = &mut self.work[k];
            let rho = R::from_fn(|i, _| {
                ws.itl[i] * (ws.rcl[i] + ws.ll[i] * ws.rl[i])
                    - ws.ith[i] * (ws.rch[i] + ws.lh[i] * ws.rh[i])
            });
            ws.l = ws.rw + rows_tr(st, &rho);
            if let Some((p, pv)) = next {
                ws.l += st.ba.transpose() * (pv + p * ws.re);
            }
            ws.pv = forward(&ws.m, k, &mut ws.l);
        }
        for k in 0..n {
            let st = &stages[k];
            let ws = &mut self.work[k];
            backward(&ws.m, k, &ws.l, &mut ws.dw);
            let gw = rows(st, &ws.dw);
            for i in 0..NR {
                ws.dtl[i] = ws.onl[i] * (gw[i] + ws.rl[i]);
                ws.dth[i] = ws.onh[i] * (ws.rh[i] - gw[i]);
                ws.dll[i] = -ws.itl[i] * (ws.rcl[i] + ws.ll[i] * ws.dtl[i]);
                ws.dlh[i] = -ws.ith[i] * (ws.rch[i] + ws.lh[i] * ws.dth[i]);
            }
            if k + 1 < n {
                let dx = st.ba * ws.dw + ws.re;
                let (p, pv) = (self.work[k + 1].p, self.work[k + 1].pv);
                self.work[k].dpi = pv + p * dx;
                self.work[k + 1].dw.fixed_rows_mut::<NX>(NU).copy_from(&dx);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ocp::qp::ocpqp::{IpmSettings, OcpQp, RiccatiIpm, Stage, Status};
    use nalgebra::{DMatrix, DVector};
    use proptest::prelude::*;
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;

    /// Numbers in [-1, 1] from proptest, used in turn.
    struct Numbers(Vec<f64>, usize);

    impl Numbers {
        fn next(&mut self) -> f64 {
            self.1 += 1;
            self.0[self.1 % self.0.len()]
        }
    }

    /// A random feasible QP of `n` full stages (NU controls, NX states, 2 general rows;
    /// the last stage without dynamics), the initial state fixed, boxes around a random
    /// feasible trajectory, in both forms.
    fn qp(numbers: Vec<f64>, n: usize) -> (Vec<FixedStage>, OcpQp) {
        let mut r = Numbers(numbers, 0);
        let mut fixed = Vec::with_capacity(n);
        let mut general = Vec::with_capacity(n);
        let mut x: X = X::from_fn(|_, _| r.next());
        for k in 0..n {
            let mut st = FixedStage::empty();
            let u = SVector::<f64, NU>::from_fn(|_, _| r.next());
            let w = W::from_fn(|i, _| if i < NU { u[i] } else { x[i - NU] });
            st.h = W::from_fn(|_, _| 0.05 + 0.5 * r.next().abs());
            st.g = W::from_fn(|_, _| r.next());
            for i in 0..NW {
                let (lo, hi) = (w[i] - 0.5 * r.next().abs(), w[i] + 0.5 * r.next().abs());
                (st.lo[i], st.hi[i]) = if k == 0 && i >= NU {
                    (w[i], w[i])
                } else {
                    (lo, hi)
                };
            }
            for g in 0..2 {
                for c in 0..NW {
                    st.gr[(g, c)] = r.next();
                }
                let v = (st.gr * w)[g];
                st.hi[NW + g] = v + 0.3 * r.next().abs();
            }
            if k + 1 < n {
                st.ba = SMatrix::from_fn(|i, j| f64::from(u8::from(j == i + NU)) + 0.1 * r.next());
                st.b = X::from_fn(|_, _| 0.05 * r.next());
                x = st.ba * w + st.b;
            }
            let d = |m: &dyn Fn(usize, usize) -> f64, rows, cols| DMatrix::from_fn(rows, cols, m);
            let nn = if k + 1 < n { NX } else { 0 };
            general.push(
                Stage::new(NX, NU)
                    .with_dynamics(
                        d(&|i, j| st.ba[(i, NU + j)], nn, NX),
                        d(&|i, j| st.ba[(i, j)], nn, NU),
                        DVector::from_fn(nn, |i, _| st.b[i]),
                    )
                    .with_cost(
                        d(&|i, j| if i == j { st.h[NU + i] } else { 0.0 }, NX, NX),
                        DMatrix::zeros(NU, NX),
                        d(&|i, j| if i == j { st.h[i] } else { 0.0 }, NU, NU),
                    )
                    .with_linear_cost(
                        DVector::from_fn(NX, |i, _| st.g[NU + i]),
                        DVector::from_fn(NU, |i, _| st.g[i]),
                    )
                    .with_state_bounds(
                        DVector::from_fn(NX, |i, _| st.lo[NU + i]),
                        DVector::from_fn(NX, |i, _| st.hi[NU + i]),
                    )
                    .with_control_bounds(
                        DVector::from_fn(NU, |i, _| st.lo[i]),
                        DVector::from_fn(NU, |i, _| st.hi[i]),
                    )
                    .with_constraints(
                        d(&|i, j| st.gr[(i, NU + j)], 2, NX),
                        d(&|i, j| st.gr[(i, j)], 2, NU),
                        DVector::from_element(2, f64::NEG_INFINITY),
                        DVector::from_fn(2, |i, _| st.hi[NW + i]),
                    ),
            );
            fixed.push(st);
        }
        (fixed, OcpQp::new(general).unwrap())
    }

    /// How close the point of a run to 1e-9 is to the reference's (see below).
    const POINT_TOL: f64 = 4e-5;

    /// The fixed-size method finds the objective and the primal solution of the
    /// general (tested against clarabel) Riccati interior point on 1 000 random QPs; the
    /// point to [`POINT_TOL`] only: at a weakly active row (multiplier and slack
    /// both vanishing) an interior point's iterate converges as the square root of
    /// its complementarity, √1e-9 ≈ 3.2e-5, at an objective equal to 1e-8. (Its own
    /// multipliers pass its KKT test, or it reports failure; where the active rows are
    /// dependent they are not unique, so they are not compared.) It may give up on a
    /// hard instance (the SQP then asks clarabel), but on at most 1 %.
    #[test]
    fn the_fixed_size_method_agrees_with_the_general_one() {
        let mut runner = TestRunner::deterministic();
        let strategy = (prop::collection::vec(-1.0f64..1.0, 997), 2usize..12);
        let mut gave_up = 0;
        for case in 0..1000 {
            let (numbers, n) = strategy.new_tree(&mut runner).unwrap().current();
            let (fixed, general) = qp(numbers, n);
            let mut reference = RiccatiIpm::new(&general, IpmSettings::default());
            assert_eq!(
                reference.solve(&general).unwrap(),
                Status::Solved,
                "case {case}"
            );
            let sol = reference.solution();
            let mut ipm = FixedIpm::new(n, 1e-9);
            // One run stopped early and continued is one run.
            let mut once = FixedIpm::new(n, 1e-9);
            let whole = once.start(&fixed) && once.advance(&fixed, 1e-9);
            let staged = ipm.start(&fixed) && ipm.advance(&fixed, 1e-5);
            if whole != (staged && ipm.advance(&fixed, 1e-9)) {
                panic!("case {case}: one run and a run in two parts disagree");
            }
            if !whole {
                gave_up += 1;
                continue;
            }
            assert!((0..n).all(|k| ipm.w(k) == once.w(k)), "case {case}");
            let objective: f64 = (0..n)
                .map(|k| {
                    let (w, st) = (ipm.w(k), &fixed[k]);
                    (0..NW)
                        .map(|i| (0.5 * st.h[i] * w[i] + st.g[i]) * w[i])
                        .sum::<f64>()
                })
                .sum();
            let scale = 1.0 + objective.abs();
            assert!(
                (objective - sol.objective()).abs() < 1e-8 * scale,
                "case {case}"
            );
            for k in 0..n {
                let w = ipm.w(k);
                for i in 0..NU {
                    assert!(
                        (w[i] - sol.u()[k][i]).abs() < POINT_TOL,
                        "case {case}: u {k} {i}: {} against {}",
                        w[i],
                        sol.u()[k][i]
                    );
                }
                for i in 0..NX {
                    let x = sol.x()[k][i];
                    assert!((w[NU + i] - x).abs() < POINT_TOL, "case {case}: x {k} {i}");
                }
            }
        }
        assert!(gave_up <= 10, "gave up on {gave_up} of 1000");
    }
}
