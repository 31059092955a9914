//! The Riccati interior point of the QP layer: one method over fixed-size stages, for
//! the SQP's stage form (`staged`) and the general stage-structured QP
//! ([`super::ocpqp::RiccatiIpm`]).
//!
//! Every stage is padded to w = [u; x] with NU controls and NX states; its rows are the
//! NW simple bounds of w (rows of the identity) and NG general rows lo ≤ G w ≤ hi. A
//! padded slot (a control or state the stage does not have) carries the cost ½ w², no
//! row and no dynamics, so it stays 0. The sizes are const parameters, so that the
//! Riccati step runs on nalgebra's stack matrices; the derived sizes NW = NU + NX and
//! NR = NW + NG are parameters too (stable Rust cannot compute them), checked when a
//! stage or a solver is made.
//!
//! The method: every finite side of a row gets a slack and a multiplier,
//! G w − lo − t_l = 0, hi − G w − t_h = 0, t, λ ≥ 0 (Rao, Wright & Rawlings 1998, §3;
//! Frison & Diehl, "HPIPM", 2020, §3). Eliminating them from the Newton system leaves an
//! LQ problem in (Δw, Δπ) with the stage Hessians H + Gᵀ Σ G, Σ = Λ_l T_l⁻¹ + Λ_h T_h⁻¹;
//! the backward Riccati recursion in HPIPM's "classical" form (Frison 2016, PhD thesis,
//! Alg. 3) factorises it: M_k = H̃_k + [B A]ᵀ P_{k+1} [B A] by a Cholesky of its first
//! NU pivots (all NW on stage 0, whose state is free too), whose Schur complement is
//! P_k. Mehrotra's predictor and corrector share the factors (Mehrotra 1992; Wright,
//! "Primal-Dual Interior-Point Methods", 1997, ch. 10); the corrector's direction is
//! refined against the unregularised Newton system.
//!
//! A run can stop at a loose tolerance and continue to a tight one as one run
//! ([`FixedIpm::advance`]): the centring and the refinement aim at the settings'
//! tolerances throughout.

use nalgebra::{SMatrix, SVector};

type V<const N: usize> = SVector<f64, N>;
type M<const R: usize, const C: usize> = SMatrix<f64, R, C>;

/// Iterates this large mean divergence (an infeasible or unbounded QP, or a numerical
/// failure).
const DIVERGENCE: f64 = 1e12;
/// The centring target's floor, as a fraction of the complementarity tolerance: every
/// product t·λ then approaches that target together, and the Newton matrix is not driven
/// to the condition of μ → 0.
const MU_FLOOR: f64 = 0.1;
/// Refinement steps on the corrector's direction at most: the Newton matrix grows
/// ill-conditioned as slacks vanish (and at once for a row with equal bounds).
const REFINEMENT_STEPS: usize = 2;
/// Iterations without a 10 % decrease of the largest residual before a run stalls.
const STALL_ITERATIONS: usize = 5;

/// Absolute tolerances (∞-norm) on stationarity, on the dynamics and row residuals, and
/// on each complementarity product t·λ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Tolerances {
    pub stationarity: f64,
    pub feasibility: f64,
    pub complementarity: f64,
}

impl Tolerances {
    /// The same tolerance on every residual.
    pub fn all(tol: f64) -> Tolerances {
        Tolerances {
            stationarity: tol,
            feasibility: tol,
            complementarity: tol,
        }
    }
}

/// How a solver runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Settings {
    /// The tolerances a run aims at: a tenth of the complementarity one floors the
    /// centring target, a tenth of the stationarity one ends the refinement.
    pub aim: Tolerances,
    /// Iterations per run at most.
    pub max_iterations: usize,
    /// Added to the Newton matrix's diagonal only (the residuals stay exact).
    pub regularization: f64,
    /// Fraction of the step to the boundary.
    pub step_fraction: f64,
    /// The cold start's least slack (a side starts at its gap, or at this).
    pub slack_floor: f64,
    /// How convergence judges complementarity.
    pub complementarity: Complementarity,
}

/// How a run judges complementarity at convergence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Complementarity {
    /// Each side's product t·λ on the slacks.
    PerSide,
    /// The mean product t·λ on the slacks, and on the point itself: it meets its bounds
    /// to the feasibility tolerance, and each row's net multiplier times its distance
    /// to the bound it belongs to is within the complementarity tolerance (the QP's KKT
    /// conditions on the point; per side, λ_l and λ_h of a row with lo = hi both grow
    /// like μ/t, only their difference is meaningful).
    OnThePoint,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum End {
    /// Every residual within the tolerances asked for.
    Converged,
    /// The iteration limit reached first.
    OutOfIterations,
    /// A factorisation failed, the iterates diverged or stopped making progress.
    Failed,
}

/// One stage's data: Hessian, gradient, dynamics x_{k+1} = BA w + b, general rows G and
/// the bounds of the NR rows [w; G w] (±∞ where absent).
#[derive(Debug, Clone)]
pub(crate) struct FixedStage<
    const NU: usize,
    const NX: usize,
    const NG: usize,
    const NW: usize,
    const NR: usize,
> {
    /// The Hessian of w (symmetric); where `diagonal` is set only its diagonal is read.
    pub h: M<NW, NW>,
    pub diagonal: bool,
    pub g: V<NW>,
    pub ba: M<NX, NW>,
    pub b: V<NX>,
    pub gr: M<NG, NW>,
    pub lo: V<NR>,
    pub hi: V<NR>,
}

impl<const NU: usize, const NX: usize, const NG: usize, const NW: usize, const NR: usize>
    FixedStage<NU, NX, NG, NW, NR>
{
    const SIZES_AGREE: () = assert!(
        NW == NU + NX && NR == NW + NG,
        "the stage sizes must be NW = NU + NX and NR = NW + NG"
    );

    /// The cost ½ w² on every slot (the caller sets the real ones), a diagonal
    /// Hessian, no dynamics, no bounds.
    pub fn empty() -> Self {
        let () = Self::SIZES_AGREE;
        FixedStage {
            h: M::identity(),
            diagonal: true,
            g: V::zeros(),
            ba: M::zeros(),
            b: V::zeros(),
            gr: M::zeros(),
            lo: V::repeat(f64::NEG_INFINITY),
            hi: V::repeat(f64::INFINITY),
        }
    }

    /// H w.
    fn hessian_times(&self, w: &V<NW>) -> V<NW> {
        if self.diagonal {
            self.h.diagonal().component_mul(w)
        } else {
            self.h * w
        }
    }

    /// [w; G w].
    fn rows(&self, w: &V<NW>) -> V<NR> {
        let gw = self.gr * w;
        V::from_fn(|i, _| if i < NW { w[i] } else { gw[i - NW] })
    }

    /// Gᵀ ρ over the NR rows.
    fn rows_tr(&self, rho: &V<NR>) -> V<NW> {
        let rg = V::<NG>::from_fn(|i, _| rho[NW + i]);
        rho.fixed_rows::<NW>(0).into_owned() + self.gr.transpose() * rg
    }

    /// base + H w + [B A]ᵀπ_k − Gᵀλ − [0; π_{k−1}]: the stationarity residual at a point
    /// (base = the gradient) or the error of a step in it (base = the residual).
    fn stationarity(
        &self,
        base: &V<NW>,
        w: &V<NW>,
        pi: &V<NX>,
        lam: &V<NR>,
        prev_pi: &V<NX>,
    ) -> V<NW> {
        let mut r = base + self.hessian_times(w) + self.ba.transpose() * pi - self.rows_tr(lam);
        let mut xpart = r.fixed_rows_mut::<NX>(NU);
        xpart -= prev_pi;
        r
    }
}

/// Per-stage iterate, residuals, step and factors.
#[derive(Debug, Clone)]
struct Work<const NX: usize, const NW: usize, const NR: usize> {
    w: V<NW>,
    pi: V<NX>,
    tl: V<NR>,
    th: V<NR>,
    ll: V<NR>,
    lh: V<NR>,
    onl: V<NR>,
    onh: V<NR>,
    /// on / t per side, set by the factorisation: the step's divisions, done once.
    itl: V<NR>,
    ith: V<NR>,
    rw: V<NW>,
    re: V<NX>,
    rl: V<NR>,
    rh: V<NR>,
    rcl: V<NR>,
    rch: V<NR>,
    dw: V<NW>,
    dpi: V<NX>,
    dtl: V<NR>,
    dth: V<NR>,
    dll: V<NR>,
    dlh: V<NR>,
    m: M<NW, NW>,
    p: M<NX, NX>,
    pv: V<NX>,
    l: V<NW>,
    /// Iterative refinement: the step's error in the stationarity rows; in the backward
    /// pass of [`FixedIpm::refine`], on stages ≥ 1, its x part carries the correction's
    /// Δx from the stage before.
    e: V<NW>,
}

impl<const NX: usize, const NW: usize, const NR: usize> Work<NX, NW, NR> {
    fn zeros() -> Self {
        Work {
            w: V::zeros(),
            pi: V::zeros(),
            tl: V::zeros(),
            th: V::zeros(),
            ll: V::zeros(),
            lh: V::zeros(),
            onl: V::zeros(),
            onh: V::zeros(),
            itl: V::zeros(),
            ith: V::zeros(),
            rw: V::zeros(),
            re: V::zeros(),
            rl: V::zeros(),
            rh: V::zeros(),
            rcl: V::zeros(),
            rch: V::zeros(),
            dw: V::zeros(),
            dpi: V::zeros(),
            dtl: V::zeros(),
            dth: V::zeros(),
            dll: V::zeros(),
            dlh: V::zeros(),
            m: M::zeros(),
            p: M::zeros(),
            pv: V::zeros(),
            l: V::zeros(),
            e: V::zeros(),
        }
    }
}

/// How far a run has come: the best of its worst residual and mean product, the
/// iterations since it improved, the iterations done, and whether it ended without
/// converging (then it stays so until the next start).
#[derive(Debug, Clone, Copy)]
struct Progress {
    best: f64,
    since_best: usize,
    iterations: usize,
    ended: Option<End>,
}

impl Default for Progress {
    fn default() -> Progress {
        Progress {
            best: f64::INFINITY,
            since_best: 0,
            iterations: 0,
            ended: None,
        }
    }
}

/// The residuals of an iterate: ∞-norms of stationarity and of the dynamics and row
/// residuals, the largest and the mean complementarity product.
#[derive(Debug, Clone, Copy, Default)]
struct Residuals {
    stationarity: f64,
    feasibility: f64,
    product: f64,
    mu: f64,
}

/// The solver: a workspace for a number of stages, reused across solves without
/// allocation.
#[derive(Debug, Clone)]
pub(crate) struct FixedIpm<
    const NU: usize,
    const NX: usize,
    const NG: usize,
    const NW: usize,
    const NR: usize,
> {
    work: Vec<Work<NX, NW, NR>>,
    settings: Settings,
    progress: Progress,
}

/// Right-looking Cholesky of the first `np` pivots of the symmetric `m` (lower triangle
/// read and written): afterwards columns 0..np hold L, the trailing block the Schur
/// complement. False on a pivot that is not positive. Written out because nalgebra's
/// `Cholesky` neither stops after `np` pivots nor factorises in place.
fn partial_cholesky<const N: usize>(m: &mut M<N, N>, np: usize) -> bool {
    for j in 0..np {
        let piv = m[(j, j)];
        if !(piv > 0.0 && piv.is_finite()) {
            return false;
        }
        let d = piv.sqrt();
        m[(j, j)] = d;
        for i in j + 1..N {
            m[(i, j)] /= d;
        }
        for c in j + 1..N {
            let mcj = m[(c, j)];
            for i in c..N {
                m[(i, c)] -= m[(i, j)] * mcj;
            }
        }
    }
    true
}

/// v[0..np] ← L⁻¹ v[0..np] with L the leading np×np lower factor of `m`.
fn forward_solve<const N: usize>(m: &M<N, N>, np: usize, v: &mut V<N>) {
    for i in 0..np {
        let mut s = v[i];
        for j in 0..i {
            s -= m[(i, j)] * v[j];
        }
        v[i] = s / m[(i, i)];
    }
}

/// v[0..np] ← L⁻ᵀ v[0..np].
fn backward_solve<const N: usize>(m: &M<N, N>, np: usize, v: &mut V<N>) {
    for i in (0..np).rev() {
        let mut s = v[i];
        for j in i + 1..np {
            s -= m[(j, i)] * v[j];
        }
        v[i] = s / m[(i, i)];
    }
}

/// The longest step in [0, alpha] that keeps v + α dv ≥ 0 (an absent side has dv = 0).
fn max_step<const N: usize>(v: &V<N>, dv: &V<N>, alpha: f64) -> f64 {
    let mut a = alpha;
    for i in 0..N {
        // Only where α would cut (-v / dv < a, tested without the division).
        if dv[i] < 0.0 && v[i] < -a * dv[i] {
            a = a.min(-v[i] / dv[i]);
        }
    }
    a
}

/// (Σ (t + α dt)(λ + α dλ), sides) over the rows that have a side: its complementarity
/// after the affine step α, added to `acc`.
fn after_step<const N: usize>(
    acc: (f64, f64),
    (t, dt, l, dl, on): (&V<N>, &V<N>, &V<N>, &V<N>, &V<N>),
    alpha: f64,
) -> (f64, f64) {
    let side = (0..N).fold((0.0, 0.0), |(c, n), i| {
        let p = (t[i] + alpha * dt[i]) * (l[i] + alpha * dl[i]);
        (c + p * on[i], n + on[i])
    });
    (acc.0 + side.0, acc.1 + side.1)
}

/// Mehrotra's centring σ = (μ_aff / μ)³ from the complementarity after the affine step.
fn centring(comp: f64, sides: f64, mu: f64) -> f64 {
    let mu_aff = if sides > 0.0 { comp / sides } else { 0.0 };
    if mu > 0.0 {
        (mu_aff / mu).clamp(0.0, 1.0).powi(3)
    } else {
        0.0
    }
}

impl<const NU: usize, const NX: usize, const NG: usize, const NW: usize, const NR: usize>
    FixedIpm<NU, NX, NG, NW, NR>
{
    /// A solver for `n` stages.
    pub fn new(n: usize, settings: Settings) -> Self {
        let () = FixedStage::<NU, NX, NG, NW, NR>::SIZES_AGREE;
        FixedIpm {
            work: vec![Work::zeros(); n],
            settings,
            progress: Progress::default(),
        }
    }

    /// The point of the last solve, per stage.
    pub fn w(&self, k: usize) -> &V<NW> {
        &self.work[k].w
    }

    /// The multiplier of the dynamics of stage k (x_{k+1} = BA w_k + b).
    pub fn pi(&self, k: usize) -> &V<NX> {
        &self.work[k].pi
    }

    /// The net multiplier λ_l − λ_h of row `i` of stage `k` (> 0: the lower side holds).
    pub fn lambda(&self, k: usize, i: usize) -> f64 {
        self.work[k].ll[i] - self.work[k].lh[i]
    }

    /// Iterations of the current run.
    pub fn iterations(&self) -> usize {
        self.progress.iterations
    }

    /// The cold start of a run that [`FixedIpm::advance`] then continues: w = 0, π = 0,
    /// each slack its gap or the slack floor, multipliers 1; false when the stages are
    /// not the solver's.
    pub fn start(&mut self, stages: &[FixedStage<NU, NX, NG, NW, NR>]) -> bool {
        if stages.len() != self.work.len() {
            return false;
        }
        let floor = self.settings.slack_floor;
        for (ws, st) in self.work.iter_mut().zip(stages) {
            ws.w = V::zeros();
            ws.pi = V::zeros();
            let gw = st.rows(&ws.w);
            for i in 0..NR {
                ws.onl[i] = f64::from(u8::from(st.lo[i].is_finite()));
                ws.onh[i] = f64::from(u8::from(st.hi[i].is_finite()));
                ws.tl[i] = if ws.onl[i] > 0.0 {
                    (gw[i] - st.lo[i]).max(floor)
                } else {
                    1.0
                };
                ws.th[i] = if ws.onh[i] > 0.0 {
                    (st.hi[i] - gw[i]).max(floor)
                } else {
                    1.0
                };
                ws.ll[i] = ws.onl[i];
                ws.lh[i] = ws.onh[i];
            }
        }
        self.progress = Progress::default();
        true
    }

    /// The warm start of a run from a point: per stage, `point(k)` gives w, π and the net
    /// multiplier of each row; each slack is its gap and each multiplier the side's part
    /// of the net one, both at least `margin` (slacks at most 1e6). False when the stages
    /// are not the solver's.
    pub fn start_warm(
        &mut self,
        stages: &[FixedStage<NU, NX, NG, NW, NR>],
        point: impl Fn(usize) -> (V<NW>, V<NX>, V<NR>),
        margin: f64,
    ) -> bool {
        if stages.len() != self.work.len() {
            return false;
        }
        for (k, (ws, st)) in self.work.iter_mut().zip(stages).enumerate() {
            let lam;
            (ws.w, ws.pi, lam) = point(k);
            let gw = st.rows(&ws.w);
            for i in 0..NR {
                ws.onl[i] = f64::from(u8::from(st.lo[i].is_finite()));
                ws.onh[i] = f64::from(u8::from(st.hi[i].is_finite()));
                ws.tl[i] = if ws.onl[i] > 0.0 {
                    (gw[i] - st.lo[i]).max(margin).min(1e6)
                } else {
                    1.0
                };
                ws.th[i] = if ws.onh[i] > 0.0 {
                    (st.hi[i] - gw[i]).max(margin).min(1e6)
                } else {
                    1.0
                };
                ws.ll[i] = ws.onl[i] * lam[i].max(margin);
                ws.lh[i] = ws.onh[i] * (-lam[i]).max(margin);
            }
        }
        self.progress = Progress::default();
        true
    }

    /// Iterates until the residuals are within `stop` (the centring and the refinement
    /// still aim at the settings' tolerances, so that a run stopped early continues as
    /// one run); a run that ended otherwise stays ended until the next start.
    pub fn advance(&mut self, stages: &[FixedStage<NU, NX, NG, NW, NR>], stop: &Tolerances) -> End {
        if let Some(end) = self.progress.ended {
            return end;
        }
        let end = self.run_to(stages, stop);
        if end != End::Converged {
            self.progress.ended = Some(end);
        }
        end
    }

    fn run_to(&mut self, stages: &[FixedStage<NU, NX, NG, NW, NR>], stop: &Tolerances) -> End {
        loop {
            let r = self.residuals(stages);
            let within = r.stationarity <= stop.stationarity && r.feasibility <= stop.feasibility;
            let complementary = match self.settings.complementarity {
                Complementarity::PerSide => r.product <= stop.complementarity,
                Complementarity::OnThePoint => {
                    r.mu <= stop.complementarity && self.point_holds(stages, stop)
                }
            };
            if within && complementary {
                return End::Converged;
            }
            if self.progress.iterations >= self.settings.max_iterations {
                return End::OutOfIterations;
            }
            // Progress by the mean product: one row's may rise on the way.
            let p = &mut self.progress;
            let worst = r.stationarity.max(r.feasibility).max(r.mu);
            if worst < 0.9 * p.best {
                (p.best, p.since_best) = (worst, 0);
            } else {
                p.since_best += 1;
            }
            if !worst.is_finite() || p.since_best >= STALL_ITERATIONS || self.diverged() {
                return End::Failed;
            }
            if !self.iterate(stages, r.mu) {
                return End::Failed;
            }
            self.progress.iterations += 1;
        }
    }

    fn diverged(&self) -> bool {
        self.work.iter().any(|ws| {
            ws.w.amax() > DIVERGENCE || ws.ll.amax() > DIVERGENCE || ws.lh.amax() > DIVERGENCE
        })
    }

    /// The point meets its bounds to the feasibility tolerance and each row's net
    /// multiplier times its distance to the bound it belongs to is within the
    /// complementarity tolerance ([`Complementarity::OnThePoint`]).
    fn point_holds(&self, stages: &[FixedStage<NU, NX, NG, NW, NR>], tol: &Tolerances) -> bool {
        self.work.iter().zip(stages).all(|(ws, st)| {
            let gw = st.rows(&ws.w);
            (0..NR).all(|i| {
                let below = if ws.onl[i] > 0.0 {
                    gw[i] - st.lo[i]
                } else {
                    0.0
                };
                let above = if ws.onh[i] > 0.0 {
                    st.hi[i] - gw[i]
                } else {
                    0.0
                };
                let lam = ws.ll[i] - ws.lh[i];
                let gap = if lam > 0.0 { lam * below } else { -lam * above };
                below >= -tol.feasibility && above >= -tol.feasibility && gap <= tol.complementarity
            })
        })
    }

    /// The residuals of the iterate, kept in the workspace for the step.
    fn residuals(&mut self, stages: &[FixedStage<NU, NX, NG, NW, NR>]) -> Residuals {
        let n = self.work.len();
        let mut r = Residuals::default();
        let (mut comp, mut sides) = (0.0, 0.0);
        for k in 0..n {
            let st = &stages[k];
            let prev_pi = if k > 0 {
                self.work[k - 1].pi
            } else {
                V::zeros()
            };
            let next_x = self
                .work
                .get(k + 1)
                .map(|nx| nx.w.fixed_rows::<NX>(NU).into_owned());
            let ws = &mut self.work[k];
            ws.rw = st.stationarity(&st.g, &ws.w, &ws.pi, &(ws.ll - ws.lh), &prev_pi);
            r.stationarity = r.stationarity.max(ws.rw.amax());
            if let Some(xn) = next_x {
                ws.re = st.ba * ws.w + st.b - xn;
                r.feasibility = r.feasibility.max(ws.re.amax());
            }
            let gw = st.rows(&ws.w);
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
                r.feasibility = r.feasibility.max(ws.rl[i].abs()).max(ws.rh[i].abs());
                r.product = r.product.max(cl).max(ch);
            }
        }
        r.mu = if sides > 0.0 { comp / sides } else { 0.0 };
        r
    }

    /// One predictor–corrector step; false if the factorisation failed.
    fn iterate(&mut self, stages: &[FixedStage<NU, NX, NG, NW, NR>], mu: f64) -> bool {
        if !self.factorise(stages) {
            return false;
        }
        // Predictor (affine scaling): complementarity target 0.
        for ws in &mut self.work {
            ws.rcl = ws.onl.component_mul(&ws.tl.component_mul(&ws.ll));
            ws.rch = ws.onh.component_mul(&ws.th.component_mul(&ws.lh));
        }
        self.step_direction(stages);
        let alpha_aff = self.step_length(1.0);
        let (comp, sides) = self.work.iter().fold((0.0, 0.0), |acc, ws| {
            let lower = (&ws.tl, &ws.dtl, &ws.ll, &ws.dll, &ws.onl);
            let upper = (&ws.th, &ws.dth, &ws.lh, &ws.dlh, &ws.onh);
            after_step(after_step(acc, lower, alpha_aff), upper, alpha_aff)
        });
        // Corrector: centring σμ and Mehrotra's second-order term Δt_aff∘Δλ_aff.
        let sigma = centring(comp, sides, mu);
        let aim = self.settings.aim;
        let target = (sigma * mu).max(MU_FLOOR * aim.complementarity);
        for ws in &mut self.work {
            for i in 0..NR {
                ws.rcl[i] = ws.onl[i] * (ws.tl[i] * ws.ll[i] + ws.dtl[i] * ws.dll[i] - target);
                ws.rch[i] = ws.onh[i] * (ws.th[i] * ws.lh[i] + ws.dth[i] * ws.dlh[i] - target);
            }
        }
        self.step_direction(stages);
        for _ in 0..REFINEMENT_STEPS {
            if self.newton_error(stages) <= 0.1 * aim.stationarity {
                break;
            }
            self.refine(stages);
        }
        let fraction = self.settings.step_fraction;
        let alpha = (fraction * self.step_length(1.0 / fraction)).min(1.0);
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
    fn newton_error(&mut self, stages: &[FixedStage<NU, NX, NG, NW, NR>]) -> f64 {
        let mut worst = 0.0f64;
        for k in 0..self.work.len() {
            let prev = if k > 0 {
                self.work[k - 1].dpi
            } else {
                V::zeros()
            };
            let (ws, st) = (&mut self.work[k], &stages[k]);
            ws.e = st.stationarity(&ws.rw, &ws.dw, &ws.dpi, &(ws.dll - ws.dlh), &prev);
            worst = worst.max(ws.e.amax());
        }
        worst
    }

    /// One refinement step: the correction for the error e with the same factors (the
    /// Newton system with e as the only right-hand side), added to the step.
    fn refine(&mut self, stages: &[FixedStage<NU, NX, NG, NW, NR>]) {
        let n = self.work.len();
        for k in (0..n).rev() {
            let st = &stages[k];
            let pv_next = self.work.get(k + 1).map(|nx| nx.pv);
            let ws = &mut self.work[k];
            ws.l = ws.e;
            if let Some(pv) = pv_next {
                ws.l += st.ba.transpose() * pv;
            }
            ws.pv = Self::forward(&ws.m, k, &mut ws.l);
        }
        for k in 0..n {
            let st = &stages[k];
            let ws = &mut self.work[k];
            let mut cw = ws.e;
            Self::backward(&ws.m, k, &ws.l, &mut cw);
            let gw = st.rows(&cw);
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
    fn factorise(&mut self, stages: &[FixedStage<NU, NX, NG, NW, NR>]) -> bool {
        let n = self.work.len();
        let reg = self.settings.regularization;
        for k in (0..n).rev() {
            let st = &stages[k];
            let p_next = self.work.get(k + 1).map(|nx| nx.p);
            let ws = &mut self.work[k];
            ws.itl = ws.onl.component_div(&ws.tl);
            ws.ith = ws.onh.component_div(&ws.th);
            let sig = ws.ll.component_mul(&ws.itl) + ws.lh.component_mul(&ws.ith);
            let mut m = st.h;
            for i in 0..NW {
                m[(i, i)] += sig[i] + reg;
            }
            let sg = V::<NG>::from_fn(|i, _| sig[NW + i]);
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
    fn step_direction(&mut self, stages: &[FixedStage<NU, NX, NG, NW, NR>]) {
        let n = self.work.len();
        for k in (0..n).rev() {
            let st = &stages[k];
            let next = self.work.get(k + 1).map(|nx| (nx.p, nx.pv));
            let ws = &mut self.work[k];
            let rho = V::<NR>::from_fn(|i, _| {
                ws.itl[i] * (ws.rcl[i] + ws.ll[i] * ws.rl[i])
                    - ws.ith[i] * (ws.rch[i] + ws.lh[i] * ws.rh[i])
            });
            ws.l = ws.rw + st.rows_tr(&rho);
            if let Some((p, pv)) = next {
                ws.l += st.ba.transpose() * (pv + p * ws.re);
            }
            ws.pv = Self::forward(&ws.m, k, &mut ws.l);
        }
        for k in 0..n {
            let st = &stages[k];
            let ws = &mut self.work[k];
            Self::backward(&ws.m, k, &ws.l, &mut ws.dw);
            let gw = st.rows(&ws.dw);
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

    /// The forward half of a Riccati solve at stage k: l ← L⁻¹ l on the stage's pivots
    /// (all of w on stage 0, the controls elsewhere); the x part left for P, returned.
    fn forward(m: &M<NW, NW>, k: usize, l: &mut V<NW>) -> V<NX> {
        let np = if k == 0 { NW } else { NU };
        forward_solve(m, np, l);
        V::from_fn(|r, _| {
            let mut v = l[NU + r];
            for j in 0..NU {
                v -= m[(NU + r, j)] * l[j];
            }
            v
        })
    }

    /// The backward half: Δw of stage k from its forward result `l`, its x part already
    /// in `dw` (from the stage before; stage 0 solves for all of w).
    fn backward(m: &M<NW, NW>, k: usize, l: &V<NW>, dw: &mut V<NW>) {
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ocp::qp::ocpqp::clarabel_qp::solve_with_clarabel;
    use crate::ocp::qp::ocpqp::problem::{OcpQp, Stage};
    use crate::ocp::qp::ocpqp::solution::Status;
    use nalgebra::{DMatrix, DVector};
    use proptest::prelude::*;
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;

    const NU: usize = 1;
    const NX: usize = 5;
    const NG: usize = 4;
    const NW: usize = 6;
    const NR: usize = 10;
    type St = FixedStage<NU, NX, NG, NW, NR>;
    type Ipm = FixedIpm<NU, NX, NG, NW, NR>;

    const SETTINGS: Settings = Settings {
        aim: Tolerances {
            stationarity: 1e-9,
            feasibility: 1e-9,
            complementarity: 1e-9,
        },
        max_iterations: 40,
        regularization: 1e-12,
        step_fraction: 0.995,
        slack_floor: 0.1,
        complementarity: Complementarity::PerSide,
    };

    /// Numbers in [-1, 1] from proptest, used in turn.
    struct Numbers(Vec<f64>, usize);

    impl Numbers {
        fn next(&mut self) -> f64 {
            self.1 += 1;
            self.0[self.1 % self.0.len()]
        }
    }

    /// The stage Hessian: diagonal (the SQP's μI and padding) or a dense positive
    /// definite one.
    fn hessian(r: &mut Numbers, dense: bool) -> M<NW, NW> {
        if dense {
            let l = M::<NW, NW>::from_fn(|_, _| 0.4 * r.next());
            l * l.transpose() + M::<NW, NW>::identity() * 0.05
        } else {
            M::from_diagonal(&V::<NW>::from_fn(|_, _| 0.05 + 0.5 * r.next().abs()))
        }
    }

    /// The same stage in the general form, for clarabel.
    fn general(st: &St, last: bool) -> Stage {
        let d = |m: &dyn Fn(usize, usize) -> f64, rows, cols| DMatrix::from_fn(rows, cols, m);
        let nn = if last { 0 } else { NX };
        Stage::new(NX, NU)
            .with_dynamics(
                d(&|i, j| st.ba[(i, NU + j)], nn, NX),
                d(&|i, j| st.ba[(i, j)], nn, NU),
                DVector::from_fn(nn, |i, _| st.b[i]),
            )
            .with_cost(
                d(&|i, j| st.h[(NU + i, NU + j)], NX, NX),
                d(&|i, j| st.h[(i, NU + j)], NU, NX),
                d(&|i, j| st.h[(i, j)], NU, NU),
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
            )
    }

    /// A random feasible QP of `n` full stages (NU controls, NX states, 2 general rows;
    /// the last stage without dynamics), the initial state fixed, boxes around a random
    /// feasible trajectory, in both forms.
    fn qp(numbers: Vec<f64>, n: usize, dense: bool) -> (Vec<St>, OcpQp) {
        let mut r = Numbers(numbers, 0);
        let mut fixed = Vec::with_capacity(n);
        let mut stages = Vec::with_capacity(n);
        let mut x = V::<NX>::from_fn(|_, _| r.next());
        for k in 0..n {
            let mut st = St::empty();
            let u = V::<NU>::from_fn(|_, _| r.next());
            let w = V::<NW>::from_fn(|i, _| if i < NU { u[i] } else { x[i - NU] });
            st.h = hessian(&mut r, dense);
            st.diagonal = !dense;
            st.g = V::from_fn(|_, _| r.next());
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
                st.ba = M::from_fn(|i, j| f64::from(u8::from(j == i + NU)) + 0.1 * r.next());
                st.b = V::from_fn(|_, _| 0.05 * r.next());
                x = st.ba * w + st.b;
            }
            stages.push(general(&st, k + 1 == n));
            fixed.push(st);
        }
        (fixed, OcpQp::new(stages).unwrap())
    }

    /// How close the point of a run to 1e-9 is to clarabel's: at a weakly active row
    /// (multiplier and slack both vanishing) an interior point's iterate converges as the
    /// square root of its complementarity, √1e-9 ≈ 3.2e-5, at an objective equal to 1e-8.
    const POINT_TOL: f64 = 4e-5;

    /// On 1 000 random QPs (half with diagonal, half with dense stage Hessians) the
    /// method finds clarabel's objective and primal solution (the point to
    /// [`POINT_TOL`]; where the active rows are dependent the multipliers are not
    /// unique, so they are not compared), and a run stopped at 1e-5 and continued is the
    /// same run. It may give up on a hard instance (the SQP then asks clarabel, the
    /// general QP falls back to it), but on at most 1 %.
    #[test]
    fn the_method_agrees_with_clarabel() {
        let mut runner = TestRunner::deterministic();
        let strategy = (prop::collection::vec(-1.0f64..1.0, 997), 2usize..12);
        let mut gave_up = 0;
        let tight = Tolerances::all(1e-9);
        for case in 0..1000 {
            let (numbers, n) = strategy.new_tree(&mut runner).unwrap().current();
            let (fixed, general) = qp(numbers, n, case % 2 == 1);
            let reference = solve_with_clarabel(&general, 1e-11, 200);
            assert_eq!(reference.status(), Status::Solved, "case {case}");
            let mut ipm = Ipm::new(n, SETTINGS);
            let mut once = Ipm::new(n, SETTINGS);
            let whole = once.start(&fixed) && once.advance(&fixed, &tight) == End::Converged;
            let loose =
                ipm.start(&fixed) && ipm.advance(&fixed, &Tolerances::all(1e-5)) == End::Converged;
            let staged = loose && ipm.advance(&fixed, &tight) == End::Converged;
            assert_eq!(
                whole, staged,
                "case {case}: one run and a run in two parts disagree"
            );
            if !whole {
                gave_up += 1;
                continue;
            }
            assert!((0..n).all(|k| ipm.w(k) == once.w(k)), "case {case}");
            let objective: f64 = (0..n)
                .map(|k| {
                    let (w, st) = (ipm.w(k), &fixed[k]);
                    (0.5 * st.h * w + st.g).dot(w)
                })
                .sum();
            let scale = 1.0 + objective.abs();
            let gap = (objective - reference.objective()).abs();
            assert!(gap < 1e-8 * scale, "case {case}: objective off by {gap:e}");
            for k in 0..n {
                let w = ipm.w(k);
                for i in 0..NU {
                    let u = reference.u()[k][i];
                    assert!(
                        (w[i] - u).abs() < POINT_TOL,
                        "case {case}: u {k} {i}: {} against {u}",
                        w[i]
                    );
                }
                for i in 0..NX {
                    let x = reference.x()[k][i];
                    assert!((w[NU + i] - x).abs() < POINT_TOL, "case {case}: x {k} {i}");
                }
            }
        }
        assert!(gave_up <= 10, "gave up on {gave_up} of 1000");
    }
}
