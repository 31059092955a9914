//! The active-set method for the SQP's plain QP, in two phases on one KKT matrix and
//! its factorisation: one sparse LDL solve instead of an interior-point run when the
//! active set of the previous QP still holds.
//!
//! The plain QP of the linear-curvature SQP is
//! min g'd + ½ μ‖d‖² s.t. J_E d = -c_E, J_I d <= -c_I, lo <= d <= hi,
//! strictly convex (μ > 0), so its solution is unique and the KKT conditions are
//! sufficient. Given a guess of the active rows W and the variables at a bound B, the
//! equality-constrained QP is one linear solve with the quasi-definite matrix
//!
//! ```text
//!   [D   J'] [d]   [-g on free variables, the bound value on B]
//!   [J  -E ] [z] = [-c - J_B d_B on W, 0 elsewhere           ]
//! ```
//!
//! where D = μ on free variables and 1 on B, the entries of J are kept on W × free
//! variables and zeroed elsewhere, and E = δ on W (a regularisation that refinement
//! against the exact matrix removes, GMRES where refinement converges slowly:
//! `krylov`) and 1 elsewhere (which makes z = 0 off W). The pattern is that of the full
//! KKT matrix whatever the guess, so clarabel's QDLDL orders and analyses it once per
//! solve and then only refactors numbers.
//!
//! A result is returned only when it passes every KKT test of the full QP (primal
//! feasibility of every row and bound, signs of the multipliers of active rows and
//! bounds, stationarity, complementarity) and its solve on W reached rounding level:
//! then it *is* the QP's solution, to the tolerance of clarabel's, and its certificate
//! holds the residuals. Otherwise the guess is put back as it came.
//!
//! [`ActiveSetQp::solve`] runs the phases in turn, within a [`Budget`]:
//! - `primal`: the guess, repaired a few times (a violated constraint joins, a
//!   multiplier of the wrong sign drops its constraint);
//! - `dual`: from the same guess, the dual method of Goldfarb and Idnani, one
//!   refactorisation per change of the working set: it ends certified optimal, or proves
//!   the QP infeasible, or gives up (its budget, a guess it cannot start from).

use clarabel::algebra::CscMatrix;
use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettingsBuilder};

use super::csc::CscPattern;
use super::outcome::{KktCertificate, QpMethod, QpOutcome, QP_TOL as KKT_TOL};
use super::problem::Qp;

mod dual;
mod elastic;
mod krylov;
mod primal;

pub(super) use elastic::ElasticActiveSet;

/// The regularisation δ of the active rows; refinement against the exact matrix
/// removes it.
const REGULARISATION: f64 = 1e-8;
/// At most; refinement stops once the residual is at rounding level, and GMRES takes
/// on a solve whose residual falls but has not reached it.
const REFINEMENT_STEPS: usize = 3;

/// Bounds closer than this are one fixed value (the initial state, F_N(0) = 0).
const FIXED_WIDTH: f64 = 1e-12;

/// Changes a guess may undergo in a cold SQP before it is given up (for the dual
/// active-set method, then the interior points).
pub(super) const MAX_CHANGES: usize = 6;

/// The work the method may do on one QP: repairs of the guess in the primal phase, and
/// working-set changes of the dual phase (None: no dual phase).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Budget {
    pub repairs: usize,
    pub dual_changes: Option<usize>,
}

/// Where a variable sits in the guessed active set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bound {
    Free,
    Lower,
    Upper,
    /// lo = hi: the step is fixed and the bound multiplier has either sign.
    Fixed,
}

/// The active set a solve ended with (which inequality rows hold with equality, which
/// variables sit on a bound), to seed another workspace of the same structure: an MPC's
/// first sample takes the nominal optimum's, computed before the event.
#[derive(Debug, Clone, PartialEq)]
pub struct ActiveSetGuess {
    ineq_active: Vec<bool>,
    bound: Vec<Bound>,
}

/// What the KKT tests found.
enum Verdict {
    Optimal,
    Fails,
    /// A row of W cannot hold: the guess fixes every variable it could move (at a
    /// degenerate vertex, more active constraints than free variables).
    Inconsistent,
    /// Only a multiplier has the wrong sign: drop that constraint and try again.
    DropRow(usize),
    FreeBound(usize),
    /// An inactive row is violated: it joins, and the bounds of its variables leave
    /// (they are what it now determines; if not, the next test puts them back).
    AddRow(usize),
    AddBound(usize, Bound),
}

/// The workspace: the guess, the full KKT matrix with its factorisation, and the
/// solution buffers; allocated once per workspace.
pub(super) struct ActiveSetQp {
    n: usize,
    me: usize,
    mi: usize,
    /// J' pattern: column i lists the variables of row i.
    jt: CscPattern,
    /// J pattern: column j lists the rows of variable j.
    rows_of: CscPattern,
    jt_nz: Vec<f64>,
    ineq_active: Vec<bool>,
    bound: Vec<Bound>,
    /// The guess as a solve found it, put back when the solve fails.
    saved_ineq: Vec<bool>,
    saved_bound: Vec<Bound>,
    have_guess: bool,
    /// Linearisation the Jacobian values belong to.
    values_for: Option<u64>,
    /// The factorisation holds the current guess at the current linearisation.
    factor_current: bool,
    kkt: CscMatrix<f64>,
    factor: Option<QDLDLFactorisation<f64>>,
    /// 0..nnz(kkt), for QDLDL's value update.
    all_entries: Vec<usize>,
    rhs: Vec<f64>,
    /// δ where the factorised matrix carries it (the rows of W), 0 elsewhere.
    delta: Vec<f64>,
    sol: Vec<f64>,
    corr: Vec<f64>,
    /// The last solve of a guess is exact: its residual reached rounding level, or is a
    /// rounding-sized inconsistency of dependent rows that neither refinement nor GMRES
    /// moves; false where refinement left it large, or GMRES reduced it but did not
    /// finish.
    exact: bool,
    krylov: krylov::Gmres,
    resid: Vec<f64>,
    /// The certified step and the multipliers in clarabel's row order: eq | ineq |
    /// d <= hi | -d <= -lo.
    pub d: Vec<f64>,
    pub z: Vec<f64>,
    /// The dual method's copy while it tries a batch join.
    kept: Kept,
    /// The residuals the last KKT tests found (meaningful where they passed).
    residuals: KktCertificate,
    /// The last solve certified its guess as it came, with no change.
    settled: bool,
}

/// A constraint outside the working set that the iterate violates.
#[derive(Debug, Clone, Copy)]
enum Candidate {
    /// Row `i` (in 0..me + mi, an inequality).
    Row(usize),
    /// Variable `j` on bound `b` (Lower or Upper).
    Bound(usize, Bound),
}

/// A copy of the working set and the iterate, kept while a batch join is tried
/// (allocated with the workspace).
#[derive(Debug, Clone)]
struct Kept {
    ineq_active: Vec<bool>,
    bound: Vec<Bound>,
    d: Vec<f64>,
    z: Vec<f64>,
    /// The constraints of the batch.
    joins: Vec<Candidate>,
}

impl Kept {
    /// For `n` variables, `mi` inequality rows and `nz` multipliers.
    fn new(n: usize, mi: usize, nz: usize) -> Kept {
        Kept {
            ineq_active: Vec::with_capacity(mi),
            bound: Vec::with_capacity(n),
            d: Vec::with_capacity(n),
            z: Vec::with_capacity(nz),
            joins: Vec::with_capacity(mi + n),
        }
    }

    fn save(&mut self, ineq: &[bool], bound: &[Bound], d: &[f64], z: &[f64]) {
        self.ineq_active.clear();
        self.ineq_active.extend_from_slice(ineq);
        self.bound.clear();
        self.bound.extend_from_slice(bound);
        self.d.clear();
        self.d.extend_from_slice(d);
        self.z.clear();
        self.z.extend_from_slice(z);
    }

    fn restore(&self, ineq: &mut [bool], bound: &mut [Bound], d: &mut [f64], z: &mut [f64]) {
        ineq.copy_from_slice(&self.ineq_active);
        bound.copy_from_slice(&self.bound);
        d.copy_from_slice(&self.d);
        z.copy_from_slice(&self.z);
    }
}

/// How iterative refinement of a solve ended.
enum Refinement {
    /// At rounding level.
    Exact,
    /// Small, but not at rounding level: nearly dependent rows of W, much growth in the
    /// factorisation at a small μ, or dependent rows inconsistent by rounding (which
    /// GMRES cannot move either).
    Slow,
    /// Large: K x = b has no solution (rows of W that cannot hold together, which the
    /// KKT tests find), or one too far to certify.
    Stalled,
}

/// A residual that refinement left above rounding level but below this, relative to
/// 1 + ‖b‖∞, is a few slow components (or a rounding-sized inconsistency of dependent
/// rows); above it, rows of W that cannot hold together, or a solve too far off for
/// the KKT tests' tolerance.
const SLOW_BELOW: f64 = KKT_TOL;

/// A GMRES run that leaves more than this share of its first residual made no progress.
const NO_PROGRESS: f64 = 0.5;

/// The residual ‖b - K x‖∞, relative to 1 + ‖b‖∞, at which a solve of K x = b is
/// exact: rounding level.
const ROUNDING: f64 = 1e-15;

/// 1 + ‖b‖∞, the scale of a solve's residual.
fn scale_of(b: &[f64]) -> f64 {
    1.0 + b.iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

/// max_i (|K| |x|)_i for the exact K (the factorised one less δ on W), stored as its
/// upper triangle; `a` is scratch of x's length.
fn abs_product_max(k: &CscMatrix<f64>, delta: &[f64], x: &[f64], a: &mut [f64]) -> f64 {
    for ((a, x), d) in a.iter_mut().zip(x).zip(delta) {
        *a = -d * x.abs();
    }
    for col in 0..k.n {
        for e in k.colptr[col]..k.colptr[col + 1] {
            let (row, v) = (k.rowval[e], k.nzval[e].abs());
            a[row] += v * x[col].abs();
            if row != col {
                a[col] += v * x[row].abs();
            }
        }
    }
    a.iter().fold(0.0f64, |m, v| m.max(*v))
}

/// y = K x for a symmetric matrix stored as its upper triangle.
fn symv(k: &CscMatrix<f64>, x: &[f64], y: &mut [f64]) {
    y.iter_mut().for_each(|v| *v = 0.0);
    for col in 0..k.n {
        for e in k.colptr[col]..k.colptr[col + 1] {
            let (row, v) = (k.rowval[e], k.nzval[e]);
            y[row] += v * x[col];
            if row != col {
                y[col] += v * x[row];
            }
        }
    }
}

impl ActiveSetQp {
    /// Forgets the guess and the Jacobian values of the last solve; the pattern, the
    /// ordering and the buffers stay.
    pub(super) fn reset(&mut self) {
        self.have_guess = false;
        self.values_for = None;
        self.factor_current = false;
        self.settled = false;
    }

    /// Copies the certified step and multipliers into `d`, `y`.
    pub(super) fn copy_solution(&self, d: &mut [f64], y: &mut [f64]) {
        d.copy_from_slice(&self.d);
        y.copy_from_slice(&self.z);
    }

    /// The current guess, if there is one.
    pub(super) fn guess(&self) -> Option<ActiveSetGuess> {
        self.have_guess.then(|| ActiveSetGuess {
            ineq_active: self.ineq_active.clone(),
            bound: self.bound.clone(),
        })
    }

    /// Takes `g` as the guess; false (nothing changed) when its sizes differ.
    pub(super) fn set_guess(&mut self, g: &ActiveSetGuess) -> bool {
        if g.ineq_active.len() != self.mi || g.bound.len() != self.n {
            return false;
        }
        self.ineq_active.copy_from_slice(&g.ineq_active);
        self.bound.copy_from_slice(&g.bound);
        self.have_guess = true;
        self.factor_current = false;
        true
    }

    pub(super) fn new(n: usize, me: usize, mi: usize, jac: &[(usize, usize, f64)]) -> Self {
        let m = me + mi;
        let e: Vec<(usize, usize)> = jac.iter().map(|&(r, c, _)| (c, r)).collect();
        let jt = CscPattern::new(n, m, &e);
        let by_var: Vec<(usize, usize)> = jac.iter().map(|&(r, c, _)| (r, c)).collect();
        let rows_of = CscPattern::new(m, n, &by_var);
        // Upper triangle: the diagonal of the variables, then per row its variables
        // (ascending) and its diagonal.
        let mut colptr = Vec::with_capacity(n + m + 1);
        let mut rowval = Vec::with_capacity(n + jt.nnz + m);
        colptr.push(0);
        for j in 0..n {
            rowval.push(j);
            colptr.push(rowval.len());
        }
        for i in 0..m {
            rowval.extend_from_slice(&jt.rowval[jt.colptr[i]..jt.colptr[i + 1]]);
            rowval.push(n + i);
            colptr.push(rowval.len());
        }
        let nnz = rowval.len();
        ActiveSetQp {
            n,
            me,
            mi,
            jt_nz: vec![0.0; jt.nnz],
            jt,
            rows_of,
            ineq_active: vec![false; mi],
            bound: vec![Bound::Free; n],
            saved_ineq: vec![false; mi],
            saved_bound: vec![Bound::Free; n],
            have_guess: false,
            values_for: None,
            factor_current: false,
            kkt: CscMatrix::new(n + m, n + m, colptr, rowval, vec![0.0; nnz]),
            factor: None,
            all_entries: (0..nnz).collect(),
            rhs: vec![0.0; n + m],
            delta: vec![0.0; n + m],
            sol: vec![0.0; n + m],
            corr: vec![0.0; n + m],
            exact: false,
            krylov: krylov::Gmres::new(n + m),
            resid: vec![0.0; n],
            d: vec![0.0; n],
            z: vec![0.0; m + 2 * n],
            kept: Kept::new(n, mi, m + 2 * n),
            residuals: KktCertificate {
                by: QpMethod::ActiveSetPrimal,
                primal: 0.0,
                dual: 0.0,
                complementarity: 0.0,
            },
            settled: false,
        }
    }

    /// Takes the active set of a QP solution in clarabel's row layout (s slacks, z duals):
    /// a row is active where its dual exceeds its slack. True when that is a new guess.
    pub(super) fn learn(&mut self, s: &[f64], z: &[f64], lo: &[f64], hi: &[f64]) -> bool {
        let (n, me, mi) = (self.n, self.me, self.mi);
        let m = me + mi;
        let mut changed = !self.have_guess;
        for i in 0..mi {
            let a = z[me + i] > s[me + i];
            changed |= a != self.ineq_active[i];
            self.ineq_active[i] = a;
        }
        for j in 0..n {
            let b = if hi[j] - lo[j] <= FIXED_WIDTH {
                Bound::Fixed
            } else if z[m + j] > s[m + j] {
                Bound::Upper
            } else if z[m + n + j] > s[m + n + j] {
                Bound::Lower
            } else {
                Bound::Free
            };
            changed |= b != self.bound[j];
            self.bound[j] = b;
        }
        self.factor_current &= !changed;
        self.have_guess = true;
        changed
    }

    /// Solves the QP from the current guess: the primal phase, then, when it did not
    /// certify and the budget allows, the dual phase from the same guess.
    pub(super) fn solve(&mut self, q: &Qp, budget: Budget) -> QpOutcome {
        self.settled = false;
        let outcome = self.primal_phase(q, budget.repairs);
        match budget.dual_changes {
            Some(changes) if !outcome.is_solved() => self.dual_phase(q, changes),
            _ => outcome,
        }
    }

    /// Whether the last solve certified its guess as it came: the active set had not
    /// moved since the QP before.
    pub(super) fn settled(&self) -> bool {
        self.settled
    }

    /// The outcome of KKT tests that passed, answered by `by`.
    fn certified(&self, by: QpMethod) -> QpOutcome {
        QpOutcome::Solved(KktCertificate {
            by,
            ..self.residuals
        })
    }

    /// Takes the Jacobian values of linearisation `model_id` unless they are loaded.
    fn load_values(&mut self, model_id: u64, jac: &[(usize, usize, f64)]) {
        if self.values_for != Some(model_id) {
            self.jt.scatter(jac.iter().map(|t| t.2), &mut self.jt_nz);
            self.values_for = Some(model_id);
            self.factor_current = false;
        }
    }

    fn on_w(&self, i: usize) -> bool {
        i < self.me || self.ineq_active[i - self.me]
    }

    /// Writes the values of the current guess into the KKT matrix and factors it (the
    /// ordering and analysis only the first time).
    fn factorise(&mut self, mu: f64) -> bool {
        let (n, m) = (self.n, self.me + self.mi);
        for j in 0..n {
            self.kkt.nzval[self.kkt.colptr[j]] = if self.bound[j] == Bound::Free {
                mu
            } else {
                1.0
            };
        }
        for i in 0..m {
            let on_w = self.on_w(i);
            let col = n + i;
            let (start, end) = (self.kkt.colptr[col], self.kkt.colptr[col + 1]);
            for (e, k) in (start..end - 1).zip(self.jt.colptr[i]..self.jt.colptr[i + 1]) {
                let free = self.bound[self.jt.rowval[k]] == Bound::Free;
                self.kkt.nzval[e] = if on_w && free { self.jt_nz[k] } else { 0.0 };
            }
            self.kkt.nzval[end - 1] = if on_w { -REGULARISATION } else { -1.0 };
            self.delta[col] = if on_w { REGULARISATION } else { 0.0 };
        }
        if let Some(f) = self.factor.as_mut() {
            f.update_values(&self.all_entries, &self.kkt.nzval);
            return f.refactor().is_ok();
        }
        let mut signs = vec![1i8; n + m];
        signs[n..].iter_mut().for_each(|s| *s = -1);
        let settings = QDLDLSettingsBuilder::default()
            .Dsigns(signs)
            .build()
            .expect("static QDLDL settings are valid"); // invariant
        match QDLDLFactorisation::new(&self.kkt, Some(settings)) {
            Ok(f) => {
                self.factor = Some(f);
                true
            }
            Err(_) => false,
        }
    }

    /// d and z of the equality-constrained QP of the current guess.
    fn solve_guess(&mut self, g: &[f64], c: &[f64], lo: &[f64], hi: &[f64]) -> bool {
        let (n, m) = (self.n, self.me + self.mi);
        for j in 0..n {
            self.d[j] = match self.bound[j] {
                Bound::Upper | Bound::Fixed => hi[j],
                Bound::Lower => lo[j],
                Bound::Free => 0.0,
            };
            self.rhs[j] = if self.bound[j] == Bound::Free {
                -g[j]
            } else {
                self.d[j]
            };
        }
        for i in 0..m {
            self.rhs[n + i] = if self.on_w(i) {
                let mut b = -c[i];
                for k in self.jt.colptr[i]..self.jt.colptr[i + 1] {
                    let j = self.jt.rowval[k];
                    if self.bound[j] != Bound::Free {
                        b -= self.jt_nz[k] * self.d[j];
                    }
                }
                b
            } else {
                0.0
            };
        }
        self.exact = match self.solve_refined(REFINEMENT_STEPS) {
            None => return false,
            Some(Refinement::Exact) => true,
            Some(Refinement::Slow) => self.solve_by_krylov(),
            Some(Refinement::Stalled) => false,
        };
        for j in 0..n {
            if self.bound[j] == Bound::Free {
                self.d[j] = self.sol[j];
            }
        }
        self.z.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..m {
            if self.on_w(i) {
                self.z[i] = self.sol[n + i];
            }
        }
        true
    }

    /// c_i + J_i d.
    fn row_value(&self, i: usize, c: &[f64]) -> f64 {
        let mut r = c[i];
        for k in self.jt.colptr[i]..self.jt.colptr[i + 1] {
            r += self.jt_nz[k] * self.d[self.jt.rowval[k]];
        }
        r
    }

    /// `resid` = g + μ d + J'z (rows' multipliers only), the stationarity residual.
    fn stationarity_residual(&mut self, g: &[f64], mu: f64) {
        for j in 0..self.n {
            self.resid[j] = g[j] + mu * self.d[j];
        }
        for i in 0..self.me + self.mi {
            if self.z[i] != 0.0 {
                for k in self.jt.colptr[i]..self.jt.colptr[i + 1] {
                    self.resid[self.jt.rowval[k]] += self.jt_nz[k] * self.z[i];
                }
            }
        }
    }

    /// `sol` = K⁻¹ `rhs` for the factorised guess: x = K_δ⁻¹ b, then x += K_δ⁻¹ (b - K x)
    /// against the exact K (no δ on W), at most `steps` times, or None when there is
    /// no factorisation or the result is not finite. Where a later step checks the
    /// residual, the first correction needs no product with K: b - K x ≈ -δ x on W, the
    /// regularisation's share of it; the factorisation's own error is left to the
    /// checked steps.
    fn solve_refined(&mut self, steps: usize) -> Option<Refinement> {
        let f = self.factor.as_mut()?;
        self.sol.copy_from_slice(&self.rhs);
        f.solve(&mut self.sol);
        let scale = scale_of(&self.rhs);
        let tol = ROUNDING * scale;
        let mut outcome = Refinement::Stalled;
        let known = steps > 1 && self.sol.iter().zip(&self.delta).any(|(x, d)| d * x != 0.0);
        if known {
            for ((r, x), d) in self.corr.iter_mut().zip(&self.sol).zip(&self.delta) {
                *r = -d * x;
            }
            f.solve(&mut self.corr);
            for (x, dx) in self.sol.iter_mut().zip(&self.corr) {
                *x += dx;
            }
        }
        for _ in usize::from(known)..steps {
            symv(&self.kkt, &self.sol, &mut self.corr);
            // b - K x for the exact K = K_δ + δ on W.
            let mut rn = 0.0f64;
            let rows = self
                .corr
                .iter_mut()
                .zip(&self.rhs)
                .zip(&self.sol)
                .zip(&self.delta);
            for (((r, b), x), delta) in rows {
                *r = b - (*r + delta * x);
                rn = rn.max(r.abs());
            }
            if rn <= tol {
                outcome = Refinement::Exact;
                break;
            }
            outcome = if rn <= SLOW_BELOW * scale {
                Refinement::Slow
            } else {
                Refinement::Stalled
            };
            f.solve(&mut self.corr);
            for (x, dx) in self.sol.iter_mut().zip(&self.corr) {
                *x += dx;
            }
        }
        self.sol.iter().all(|v| v.is_finite()).then_some(outcome)
    }

    /// Takes `sol` on from refinement that did not converge, by GMRES on the exact K
    /// preconditioned by the factorisation; false when GMRES reduced the residual but
    /// did not bring it to rounding level (the solve is not exact).
    fn solve_by_krylov(&mut self) -> bool {
        let Some(f) = self.factor.as_mut() else {
            return false;
        };
        let (kkt, delta) = (&self.kkt, &self.delta);
        let exact_k = |x: &[f64], y: &mut [f64]| {
            symv(kkt, x, y);
            for ((y, x), d) in y.iter_mut().zip(x).zip(delta) {
                *y += d * x;
            }
        };
        // Rounding in b - K x grows with the multipliers' size.
        let size = abs_product_max(kkt, delta, &self.sol, &mut self.corr);
        let tol = ROUNDING * (scale_of(&self.rhs) + size);
        // A solve GMRES cannot finish is left as refinement left it.
        self.corr.copy_from_slice(&self.sol);
        let (first, last) =
            self.krylov
                .improve(&mut self.sol, &self.rhs, exact_k, |v| f.solve(v), tol);
        let finite = self.sol.iter().all(|v| v.is_finite());
        if finite && last <= tol {
            return true;
        }
        self.sol.copy_from_slice(&self.corr);
        // A residual GMRES could not move is an inconsistency of dependent rows, which
        // the KKT tests judge; one it reduced but did not finish leaves the point open.
        let moved = finite && last < NO_PROGRESS * first;
        !moved
    }

    /// The KKT tests of the full QP at (d, z); fills the bound multipliers. A residual on
    /// W says the guess fixes more than the rows allow (an overdetermined system, repaired
    /// after a bound joined); one on the stationarity of a free variable condemns it; the
    /// most violated inactive row or bound names the constraint to add; failing that, the
    /// most negative multiplier of an inequality or a bound names the one to drop; a
    /// product of a multiplier and its row's value beyond the tolerance, or a solve on W
    /// short of rounding level, condemns the answer.
    fn certify(&mut self, g: &[f64], mu: f64, c: &[f64], lo: &[f64], hi: &[f64]) -> Verdict {
        let (n, me, mi) = (self.n, self.me, self.mi);
        let m = me + mi;
        let gn = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let dual_tol = KKT_TOL * (1.0 + gn);
        // The residuals, relative to their tests' scales, for the certificate.
        let (mut primal, mut dual, mut complementarity) = (0.0f64, 0.0f64, 0.0f64);
        let mut stationary = 0.0f64;
        let mut worst: Option<(f64, Verdict)> = None;
        let mut consider = |v: f64, what: Verdict| {
            dual = dual.max(-v / (1.0 + gn));
            if v < -dual_tol && worst.as_ref().is_none_or(|(w, _)| v < *w) {
                worst = Some((v, what));
            }
        };
        let mut worst_primal: Option<(f64, Verdict)> = None;
        let mut violated = |excess: f64, what: Verdict| {
            if worst_primal.as_ref().is_none_or(|(w, _)| excess > *w) {
                worst_primal = Some((excess, what));
            }
        };
        // Primal feasibility of every row (J d + c = 0 on W, <= 0 elsewhere).
        for i in 0..m {
            let r = self.row_value(i, c);
            let tol = KKT_TOL * (1.0 + c[i].abs());
            let on_w = self.on_w(i);
            if on_w && r.abs() > tol {
                return Verdict::Inconsistent;
            }
            let held = if on_w { r.abs() } else { r.max(0.0) };
            primal = primal.max(held / (1.0 + c[i].abs()));
            if r > tol {
                violated(r / (1.0 + c[i].abs()), Verdict::AddRow(i - me));
            }
            if i >= me && on_w {
                complementarity = complementarity.max((self.z[i] * r).abs() / (1.0 + gn));
                consider(self.z[i], Verdict::DropRow(i - me));
            }
        }
        for j in 0..n {
            let scale = 1.0 + lo[j].abs().max(hi[j].abs()).min(1.0);
            let tol = KKT_TOL * scale;
            primal = primal.max((lo[j] - self.d[j]).max(self.d[j] - hi[j]).max(0.0) / scale);
            if self.d[j] < lo[j] - tol {
                violated(
                    (lo[j] - self.d[j]) / scale,
                    Verdict::AddBound(j, Bound::Lower),
                );
            } else if self.d[j] > hi[j] + tol {
                violated(
                    (self.d[j] - hi[j]) / scale,
                    Verdict::AddBound(j, Bound::Upper),
                );
            }
        }
        if let Some((_, v)) = worst_primal {
            return v;
        }
        // Stationarity: r_j = g_j + μ d_j + (J'z)_j must vanish on free variables and
        // give bound multipliers of the right sign elsewhere.
        self.stationarity_residual(g, mu);
        for j in 0..n {
            let r = self.resid[j];
            if self.bound[j] == Bound::Free {
                if r.abs() > dual_tol {
                    return Verdict::Fails;
                }
                stationary = stationary.max(r.abs() / (1.0 + gn));
            }
            let (up, dn) = bound_multiplier_pair(self.bound[j], r);
            consider(up.min(dn), Verdict::FreeBound(j));
            self.z[m + j] = up;
            self.z[m + n + j] = dn;
        }
        self.residuals.primal = primal;
        self.residuals.dual = dual.max(stationary);
        self.residuals.complementarity = complementarity;
        match worst {
            Some((_, v)) => v,
            // Rows of W held within the tolerance by multipliers large enough that the
            // products are not: the solve on W is not exact (nearly dependent rows).
            None if complementarity > KKT_TOL => Verdict::Fails,
            None if !self.exact => Verdict::Fails,
            None => Verdict::Optimal,
        }
    }
}

/// (z_up, z_dn) of a variable at `bound` with stationarity residual `r`: row
/// d_j <= hi_j (coefficient +1) has z_up = -r, row -d_j <= -lo_j has z_dn = r; a fixed
/// variable splits r by sign, a free one has none.
fn bound_multiplier_pair(bound: Bound, r: f64) -> (f64, f64) {
    match bound {
        Bound::Free => (0.0, 0.0),
        Bound::Upper => (-r, 0.0),
        Bound::Lower => (0.0, r),
        Bound::Fixed => ((-r).max(0.0), r.max(0.0)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SupportedConeT};
    use proptest::prelude::*;

    /// A feasible plain QP: J (dense triplets), g, c, box, with a known feasible step d0.
    struct Qp {
        n: usize,
        me: usize,
        mi: usize,
        jac: Vec<(usize, usize, f64)>,
        g: Vec<f64>,
        mu: f64,
        c: Vec<f64>,
        lo: Vec<f64>,
        hi: Vec<f64>,
    }

    /// Numbers in [-1, 1] from a seed (xorshift), so a case is reproducible.
    fn numbers(seed: u64, k: usize) -> Vec<f64> {
        let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..k)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0
            })
            .collect()
    }

    fn qp(seed: u64, mu: f64, shift: f64) -> Qp {
        let (n, me, mi) = (8, 2, 5);
        let m = me + mi;
        let r = numbers(seed, m * n + 3 * n + 2 * m);
        let mut jac = Vec::new();
        for i in 0..m {
            for j in 0..n {
                let v = r[i * n + j];
                // About half the entries, and every row keeps one.
                if v.abs() > 0.4 || j == i % n {
                    jac.push((i, j, v));
                }
            }
        }
        let o = m * n;
        let g: Vec<f64> = r[o..o + n].to_vec();
        let d0: Vec<f64> = r[o + n..o + 2 * n].iter().map(|v| 0.3 * v).collect();
        let mut lo = vec![-0.5; n];
        let mut hi = vec![0.5; n];
        // One fixed variable, as the SQP's initial state.
        lo[n - 1] = d0[n - 1];
        hi[n - 1] = d0[n - 1];
        let mut jd0 = vec![0.0; m];
        for &(i, j, v) in &jac {
            jd0[i] += v * d0[j];
        }
        let slack = &r[o + 3 * n..o + 3 * n + m];
        let c: Vec<f64> = (0..m)
            .map(|i| {
                let s = if i < me { 0.0 } else { slack[i].max(0.0) * 0.2 };
                -jd0[i] - s + shift * r[o + 3 * n + m + i] * if i < me { 0.0 } else { 1.0 }
            })
            .collect();
        Qp {
            n,
            me,
            mi,
            jac,
            g,
            mu,
            c,
            lo,
            hi,
        }
    }

    /// clarabel's solution: (x, s, z) in the SQP's plain-QP layout.
    fn clarabel(q: &Qp) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>)> {
        let (n, m) = (q.n, q.me + q.mi);
        let mut a = vec![vec![0.0; n]; m + 2 * n];
        for &(i, j, v) in &q.jac {
            a[i][j] += v;
        }
        for j in 0..n {
            a[m + j][j] = 1.0;
            a[m + n + j][j] = -1.0;
        }
        let a = CscMatrix::from(&a);
        let p = CscMatrix::from(
            &(0..n)
                .map(|i| (0..n).map(|j| if i == j { q.mu } else { 0.0 }).collect())
                .collect::<Vec<Vec<f64>>>(),
        );
        let mut b: Vec<f64> = q.c.iter().map(|v| -v).collect();
        b.extend_from_slice(&q.hi);
        b.extend(q.lo.iter().map(|v| -v));
        let cones = [
            SupportedConeT::ZeroConeT(q.me),
            SupportedConeT::NonnegativeConeT(q.mi + 2 * n),
        ];
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-11)
            .tol_gap_rel(1e-11)
            .tol_feas(1e-11)
            .build()
            .unwrap();
        let mut s = DefaultSolver::new(&p.to_triu(), &q.g, &a, &b, &cones, settings).ok()?;
        s.solve();
        matches!(s.solution.status, clarabel::solver::SolverStatus::Solved).then(|| {
            (
                s.solution.x.clone(),
                s.solution.s.clone(),
                s.solution.z.clone(),
            )
        })
    }

    fn max_diff(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
    }

    /// The QP of `q` at the linearisation named `id`.
    fn values(q: &Qp, id: u64) -> super::Qp<'_> {
        super::Qp {
            linearisation: id,
            me: q.me,
            mi: q.mi,
            jac: &q.jac,
            hess: &[],
            g: &q.g,
            mu: q.mu,
            nu: 0.0,
            c: &q.c,
            lo: &q.lo,
            hi: &q.hi,
        }
    }

    fn predict(a: &mut ActiveSetQp, id: u64, q: &Qp) -> bool {
        a.primal_phase(&values(q, id), MAX_CHANGES).is_solved()
    }

    #[test]
    fn the_active_set_of_a_solution_reproduces_that_solution() {
        let mut certified = 0;
        for seed in 1..40 {
            for mu in [1e-6, 1e-2] {
                let q = qp(seed, mu, 0.0);
                let Some((x, s, z)) = clarabel(&q) else {
                    continue;
                };
                let mut a = ActiveSetQp::new(q.n, q.me, q.mi, &q.jac);
                assert!(!predict(&mut a, 0, &q), "no guess yet: nothing to certify");
                a.learn(&s, &z, &q.lo, &q.hi);
                if predict(&mut a, 0, &q) {
                    certified += 1;
                    assert!(max_diff(&a.d, &x) < 1e-6, "seed {seed}: step differs");
                }
            }
        }
        // Degenerate vertices may refuse; most must not.
        assert!(certified >= 70, "only {certified} of 78 certified");
    }

    fn dual(a: &mut ActiveSetQp, id: u64, q: &Qp) -> QpOutcome {
        a.dual_phase(&values(q, id), 200)
    }

    /// g'd + ½ μ‖d‖².
    fn objective(q: &Qp, d: &[f64]) -> f64 {
        d.iter()
            .zip(&q.g)
            .map(|(x, g)| g * x + 0.5 * q.mu * x * x)
            .sum()
    }

    /// The largest violation of a row or bound of `q` at `d`.
    fn violation(q: &Qp, d: &[f64]) -> f64 {
        let mut r = q.c.clone();
        for &(i, j, v) in &q.jac {
            r[i] += v * d[j];
        }
        let rows = r
            .iter()
            .enumerate()
            .map(|(i, v)| if i < q.me { v.abs() } else { v.max(0.0) });
        let bounds = (0..q.n).map(|j| (q.lo[j] - d[j]).max(d[j] - q.hi[j]).max(0.0));
        rows.chain(bounds).fold(0.0, f64::max)
    }

    /// `d` solves `q` as well as clarabel's `x`: feasible to 1e-9, the same objective to
    /// 1e-9, and the same point to 1e-5. (clarabel's point is the less accurate one: on
    /// ill-conditioned cases it sits up to 1e-6 off along a flat direction, at a higher
    /// objective.)
    fn same_solution(q: &Qp, d: &[f64], x: &[f64]) -> bool {
        let (fd, fx) = (objective(q, d), objective(q, x));
        violation(q, d) <= 1e-9
            && fd <= fx + 1e-9 * (1.0 + fx.abs())
            && fx <= fd + 1e-9 * (1.0 + fd.abs())
            && max_diff(d, x) < 1e-5
    }

    /// The net multipliers: those of the rows, and z_up - z_dn of each bound.
    fn net(q: &Qp, z: &[f64]) -> Vec<f64> {
        let (n, m) = (q.n, q.me + q.mi);
        z[..m]
            .iter()
            .copied()
            .chain((0..n).map(|j| z[m + j] - z[m + n + j]))
            .collect()
    }

    /// The one entry runs the primal phase, then the dual phase from the same guess
    /// when the budget has one: from an empty guess the primal repairs alone solve few
    /// of these QPs, the two phases together (nearly) all that clarabel solves, and a QP
    /// the primal phase misses is named the dual phase's.
    #[test]
    fn the_two_phases_run_in_turn_within_the_budget() {
        let (mut primal_only, mut both, mut feasible) = (0, 0, 0);
        for seed in 1..200 {
            let q = qp(seed, 1e-2, 0.0);
            if clarabel(&q).is_none() {
                continue;
            }
            feasible += 1;
            let m = q.me + q.mi + 2 * q.n;
            let mut a = ActiveSetQp::new(q.n, q.me, q.mi, &q.jac);
            a.learn(&vec![1.0; m], &vec![0.0; m], &q.lo, &q.hi);
            let primal = Budget {
                repairs: MAX_CHANGES,
                dual_changes: None,
            };
            let alone = a.solve(&values(&q, 1), primal);
            primal_only += usize::from(alone.is_solved());
            let with_dual = Budget {
                dual_changes: Some(200),
                ..primal
            };
            match a.solve(&values(&q, 1), with_dual) {
                QpOutcome::Solved(k) => {
                    both += 1;
                    if !alone.is_solved() {
                        assert_eq!(k.by, QpMethod::ActiveSetDual, "seed {seed}");
                    }
                }
                other => assert!(!alone.is_solved(), "seed {seed}: {other:?}"),
            }
        }
        assert!(both * 100 >= feasible * 99, "{both} of {feasible}");
        assert!(
            primal_only * 2 < both,
            "{primal_only} by the primal phase alone"
        );
    }

    #[test]
    fn the_dual_method_solves_from_an_empty_set_what_clarabel_solves() {
        let (mut solved, mut feasible, mut refused, mut proven) = (0, 0, 0, 0);
        for seed in 1..400 {
            for (mu, shift) in [(1e-2, 0.0), (1e-2, 0.4), (1e-6, 0.2)] {
                let q = qp(seed, mu, shift);
                let reference = clarabel(&q);
                let mut a = ActiveSetQp::new(q.n, q.me, q.mi, &q.jac);
                let m = q.me + q.mi + 2 * q.n;
                a.learn(&vec![1.0; m], &vec![0.0; m], &q.lo, &q.hi);
                let outcome = dual(&mut a, 1, &q);
                let ok = outcome.is_solved();
                let Some((x, _, z)) = reference else {
                    // clarabel finds no solution: the QP is infeasible (the generator's
                    // shift moves rows past the box), and the method must not solve it.
                    assert!(!outcome.is_solved(), "seed {seed} mu {mu}");
                    refused += 1;
                    proven += usize::from(outcome.is_infeasible());
                    continue;
                };
                assert!(
                    !outcome.is_infeasible(),
                    "seed {seed} mu {mu}: a feasible QP refused"
                );
                feasible += 1;
                if ok {
                    solved += 1;
                    assert!(
                        same_solution(&q, &a.d, &x),
                        "seed {seed} mu {mu}: {:?} vs {:?}",
                        a.d,
                        x
                    );
                    if mu > 1e-3 {
                        let dz = max_diff(&net(&q, &a.z), &net(&q, &z));
                        assert!(dz < 1e-5, "seed {seed}: duals differ by {dz:e}");
                    }
                    let QpOutcome::Solved(k) = outcome else {
                        unreachable!("ok is a solved outcome");
                    };
                    assert_eq!(k.by, QpMethod::ActiveSetDual, "seed {seed}");
                    let worst = k.primal.max(k.dual);
                    assert!(worst <= KKT_TOL, "seed {seed}: certificate {k:?}");
                }
            }
        }
        assert!(solved * 100 >= feasible * 99, "{solved} of {feasible}");
        // The generator's shifts make some QPs infeasible: the refusal path is walked.
        assert!(refused >= 20, "only {refused} infeasible QPs");
        // Most are proven infeasible (no constraint of W could give way); the rest fail
        // the KKT tests, and the SQP asks clarabel.
        assert!(proven * 10 >= refused * 8, "{proven} of {refused} proven");
    }

    /// A guess set by hand: these inequality rows active, these variables on a bound.
    fn set_guess(a: &mut ActiveSetQp, q: &Qp, rows: &[usize], bounds: &[(usize, Bound)]) {
        let m = q.me + q.mi + 2 * q.n;
        a.learn(&vec![1.0; m], &vec![0.0; m], &q.lo, &q.hi);
        for &i in rows {
            a.ineq_active[i] = true;
        }
        for &(j, b) in bounds {
            a.bound[j] = b;
        }
    }

    /// A QP and a guess: its active inequality rows, its variables on a bound.
    type Case<'a> = (&'a Qp, &'a [usize], &'a [(usize, Bound)]);

    /// Guesses a degenerate neighbour could leave (found by a reviewing helper): rows
    /// of W that cannot hold together, and a row that W nearly determines. The QPs are
    /// feasible; the method must not call them infeasible, and what it solves is
    /// clarabel's solution.
    #[test]
    fn a_bad_guess_of_a_feasible_qp_is_never_called_infeasible() {
        // d0 + d1 = 0 with d0 <= 1 and d1 <= 1 both active.
        let two = Qp {
            n: 2,
            me: 1,
            mi: 2,
            jac: vec![(0, 0, 1.0), (0, 1, 1.0), (1, 0, 1.0), (2, 1, 1.0)],
            g: vec![-1.0, -1.0],
            mu: 1e-2,
            c: vec![0.0, -1.0, -1.0],
            lo: vec![-5.0; 2],
            hi: vec![5.0; 2],
        };
        // d0 + d1 = 0 with d1 fixed at 0 and d0 <= 1 active.
        let fixed = Qp {
            n: 2,
            me: 1,
            mi: 1,
            jac: vec![(0, 0, 1.0), (0, 1, 1.0), (1, 0, 1.0)],
            g: vec![-1.0, 0.0],
            mu: 1e-2,
            c: vec![0.0, -1.0],
            lo: vec![-5.0, 0.0],
            hi: vec![5.0, 0.0],
        };
        // d0 + 5e-8 d1 <= 0.5 - 1e-6 with d0 on its lower bound 0.5: feasible at d1 = -20.
        let nearly = Qp {
            n: 2,
            me: 0,
            mi: 1,
            jac: vec![(0, 0, 1.0), (0, 1, 5e-8)],
            g: vec![1.0, 0.0],
            mu: 1.0,
            c: vec![-(0.5 - 1e-6)],
            lo: vec![0.5, -100.0],
            hi: vec![1.0, 100.0],
        };
        let cases: [Case; 3] = [
            (&two, &[0, 1], &[]),
            (&fixed, &[0], &[]),
            (&nearly, &[], &[(0, Bound::Lower)]),
        ];
        for (k, (q, rows, bounds)) in cases.into_iter().enumerate() {
            let mut a = ActiveSetQp::new(q.n, q.me, q.mi, &q.jac);
            set_guess(&mut a, q, rows, bounds);
            let outcome = a.dual_phase(&values(q, 1), DUAL_TEST_BUDGET);
            assert!(!outcome.is_infeasible(), "case {k}");
            if outcome.is_solved() {
                let (x, _, _) = clarabel(q).expect("a feasible case");
                assert!(same_solution(q, &a.d, &x), "case {k}: {:?} vs {:?}", a.d, x);
            }
        }
    }

    /// Two violated rows whose joint join gives one of them a negative multiplier: the
    /// batch drops that one and keeps the other (found by a reviewing helper: the retry
    /// never ran). The result is clarabel's.
    #[test]
    fn a_batch_join_keeps_the_rows_with_the_right_sign() {
        let q = Qp {
            n: 2,
            me: 0,
            mi: 2,
            jac: vec![(0, 0, 1.0), (1, 0, 1.0), (1, 1, 0.1)],
            g: vec![0.0, 0.0],
            mu: 1.0,
            c: vec![0.1, 1.0],
            lo: vec![-100.0; 2],
            hi: vec![100.0; 2],
        };
        let mut a = ActiveSetQp::new(q.n, q.me, q.mi, &q.jac);
        set_guess(&mut a, &q, &[], &[]);
        assert!(a.dual_phase(&values(&q, 1), DUAL_TEST_BUDGET).is_solved());
        let (x, _, _) = clarabel(&q).unwrap();
        assert!(same_solution(&q, &a.d, &x), "{:?} vs {:?}", a.d, x);
    }

    /// A QP whose solution is known: every row active at a point d0 inside the box,
    /// but the inequality rows in `slack` (held with slack 0.2), and g made from d0 and
    /// multipliers of the active rows (those of inequalities in [0.1, 1]), so that d0
    /// is the solution. `near`: the second inequality row is the first plus `near`
    /// times another random row (nearly dependent rows, both active).
    fn known_optimum(seed: u64, mu: f64, slack: &[usize], near: Option<f64>) -> (Qp, Vec<f64>) {
        let (n, me, mi) = (8, 2, 5);
        let m = me + mi;
        let r = numbers(seed, 2 * m * n + 2 * n + m);
        let mut a: Vec<Vec<f64>> = (0..m)
            .map(|i| (0..n).map(|j| r[i * n + j]).collect())
            .collect();
        if let Some(eps) = near {
            a[me + 1] = (0..n).map(|j| a[me][j] + eps * r[m * n + j]).collect();
        }
        let o = 2 * m * n;
        let d0: Vec<f64> = r[o..o + n].iter().map(|v| 0.3 * v).collect();
        let y: Vec<f64> = (0..m)
            .map(|i| match i {
                _ if i < me => r[o + n + i],
                _ if slack.contains(&(i - me)) => 0.0,
                _ => 0.1 + 0.45 * (1.0 + r[o + n + i]),
            })
            .collect();
        let mut jac = Vec::new();
        for (i, row) in a.iter().enumerate() {
            jac.extend(row.iter().enumerate().map(|(j, &v)| (i, j, v)));
        }
        let mut g: Vec<f64> = d0.iter().map(|v| -mu * v).collect();
        for &(i, j, v) in &jac {
            g[j] -= v * y[i];
        }
        let c = (0..m)
            .map(|i| {
                let jd0: f64 = (0..n).map(|j| a[i][j] * d0[j]).sum();
                let s = if i >= me && slack.contains(&(i - me)) {
                    0.2
                } else {
                    0.0
                };
                -jd0 - s
            })
            .collect();
        let q = Qp {
            n,
            me,
            mi,
            jac,
            g,
            mu,
            c,
            lo: vec![-0.5; n],
            hi: vec![0.5; n],
        };
        (q, d0)
    }

    /// The worst point error over 399 seeds of [`known_optimum`] QPs solved on their own
    /// active set, relative to 1 + ‖d0‖∞; every one must be solved.
    fn worst_on_known_active_set(mu: f64, slack: &[usize], near: Option<f64>) -> f64 {
        let mut worst = 0.0f64;
        for seed in 1..400 {
            let (q, d0) = known_optimum(seed, mu, slack, near);
            let active: Vec<usize> = (0..q.mi).filter(|i| !slack.contains(i)).collect();
            let mut a = ActiveSetQp::new(q.n, q.me, q.mi, &q.jac);
            set_guess(&mut a, &q, &active, &[]);
            let outcome = a.primal_phase(&values(&q, 1), MAX_CHANGES);
            assert!(outcome.is_solved(), "seed {seed}: {outcome:?}");
            let amax = d0.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            worst = worst.max(max_diff(&a.d, &d0) / (1.0 + amax));
        }
        worst
    }

    /// Two active rows nearly dependent (the second is the first plus ε times another
    /// row): refinement against the regularised factorisation contracts by about
    /// δ / (σ² / μ + δ) a step (σ the rows' least singular value, δ = 1e-8), so three
    /// steps leave the point up to 3e-5 off; the solve on W must still give the known
    /// solution to 1e-8.
    #[test]
    fn nearly_dependent_active_rows_give_the_known_solution() {
        for mu in [1e-3, 1e-1, 1.0] {
            for eps in [1e-4, 3e-5, 1e-5] {
                let worst = worst_on_known_active_set(mu, &[3, 4], Some(eps));
                assert!(worst <= 1e-8, "mu {mu:e}, eps {eps:e}: {worst:e}");
            }
        }
    }

    /// A QP of src/ocp/qp/joint_tests.rs (seed 903) at μ = 1e-6: two equality rows and
    /// a bound active, one free direction, a factorisation whose first residual is 4e-4;
    /// its solution is known by construction (g made from it and the multipliers of its
    /// active constraints). Three steps of refinement leave the point 5e-8 off (the
    /// stationarity residual 1e-13 over μ); the solve must give it to 1e-8.
    #[test]
    fn at_mu_1e_6_a_slowly_refined_solve_gives_the_known_solution() {
        let q = Qp {
            n: 5,
            me: 2,
            mi: 4,
            jac: vec![
                (0, 3, -0.78649605264411),
                (0, 1, 0.13234424193804106),
                (2, 2, 0.6195030781420263),
                (2, 3, -0.8064389578601535),
                (4, 4, 0.3436634346352657),
                (1, 0, 1.4607918039403178),
                (5, 2, 0.774199301072849),
                (1, 2, -0.973864703608475),
                (3, 0, 0.6657895730041653),
                (2, 0, 0.8600368994323109),
                (3, 1, -0.3208758418461106),
                (5, 3, -0.5016279666129816),
                (3, 3, -0.7419092765564094),
            ],
            g: vec![
                0.9988557255733138,
                0.863579422060649,
                -0.6659063475045662,
                0.5335595116001204,
                -0.5009204608692405,
            ],
            mu: 1e-6,
            c: vec![
                -0.4479369217375192,
                1.46320275265275,
                -0.4377314798459942,
                -0.5469074563497571,
                -0.4238073357446236,
                -1.1915360281046443,
            ],
            lo: vec![
                -0.9894380197486681,
                -0.6342882743683347,
                -0.08432429265907204,
                -1.4015492127669305,
                0.5469579006678174,
            ],
            hi: vec![
                0.40510614295001357,
                0.14414576665690815,
                1.4199803323849962,
                -0.6146317817806108,
                0.5469579006678174,
            ],
        };
        let d0 = [
            -0.6304185608141215,
            -0.6342882743683347,
            0.556845816420152,
            -0.676266995607747,
            0.5469579006678174,
        ];
        let mut a = ActiveSetQp::new(q.n, q.me, q.mi, &q.jac);
        set_guess(&mut a, &q, &[], &[(1, Bound::Lower)]);
        let outcome = a.primal_phase(&values(&q, 1), MAX_CHANGES);
        assert!(outcome.is_solved(), "{outcome:?}");
        let error = max_diff(&a.d, &d0) / (1.0 + 0.676266995607747);
        assert!(error <= 1e-8, "the point is {error:e} off");
    }

    /// One variable between two active rows, d ≤ 1 and -d ≤ -1 (multipliers z, z: the
    /// cost g = -1 at μ = 1 leaves them unique only in their difference), at d = 1 - 5e-10:
    /// every row held and stationarity met within the tolerance. Multipliers of 1 000
    /// make the products z · (J d + c) 5e-7, no solution of the QP: refused. Of 0.5 the
    /// products are within the tolerance and the answer is certified, unless the solve
    /// that gave it did not reach rounding level.
    #[test]
    fn certify_bounds_the_products_of_multipliers_and_slacks() {
        let q = Qp {
            n: 1,
            me: 0,
            mi: 2,
            jac: vec![(0, 0, 1.0), (1, 0, -1.0)],
            g: vec![-1.0],
            mu: 1.0,
            c: vec![-1.0, 1.0],
            lo: vec![-10.0],
            hi: vec![10.0],
        };
        let verdict = |z: f64, exact: bool| {
            let mut a = ActiveSetQp::new(q.n, q.me, q.mi, &q.jac);
            set_guess(&mut a, &q, &[0, 1], &[]);
            a.load_values(1, &q.jac);
            a.d[0] = 1.0 - 5e-10;
            a.z[..2].copy_from_slice(&[z, z]);
            a.exact = exact;
            a.certify(&q.g, q.mu, &q.c, &q.lo, &q.hi)
        };
        assert!(matches!(verdict(1000.0, true), Verdict::Fails));
        assert!(matches!(verdict(0.5, true), Verdict::Optimal));
        assert!(matches!(verdict(0.5, false), Verdict::Fails));
    }

    /// The SQP's budget.
    const DUAL_TEST_BUDGET: usize = 10;

    /// Warm-started from a neighbouring QP's active set at the SQP's budget of 10
    /// changes, over 8 000 cases: nothing wrong is solved or refused, and most are solved
    /// (the SQP asks clarabel for the rest, so a method that gives up often costs time,
    /// not answers: 95 % is the floor that keeps it worth trying first).
    #[test]
    fn at_the_sqp_budget_the_warm_dual_method_solves_most_qps() {
        let (mut solved, mut feasible) = (0, 0);
        for seed in 1..2000u64 {
            for (mu, shift) in [(1e-2, 0.1), (1e-2, 0.3), (1e-6, 0.2), (1e-2, 0.6)] {
                let (q0, q1) = (qp(seed, mu, 0.0), qp(seed, mu, shift));
                let Some((_, s0, z0)) = clarabel(&q0) else {
                    continue;
                };
                let mut a = ActiveSetQp::new(q0.n, q0.me, q0.mi, &q0.jac);
                a.learn(&s0, &z0, &q0.lo, &q0.hi);
                let outcome = a.dual_phase(&values(&q1, 3), DUAL_TEST_BUDGET);
                match clarabel(&q1) {
                    Some((x1, _, _)) => {
                        feasible += 1;
                        assert!(!outcome.is_infeasible(), "seed {seed}");
                        if outcome.is_solved() {
                            solved += 1;
                            assert!(same_solution(&q1, &a.d, &x1), "seed {seed}");
                        }
                    }
                    None => assert!(!outcome.is_solved(), "seed {seed}"),
                }
            }
        }
        assert!(feasible > 5_000, "{feasible}");
        assert!(solved * 100 >= feasible * 95, "{solved} of {feasible}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        /// The dual method warm-started from a neighbouring QP's active set (the SQP's
        /// case): it solves what clarabel solves and refuses what clarabel cannot.
        #[test]
        fn the_warm_dual_method_is_clarabel_or_refuses(seed in 1u64..10_000, shift in 0.0f64..0.6, small_mu in any::<bool>()) {
            let mu = if small_mu { 1e-6 } else { 1e-2 };
            let q0 = qp(seed, mu, 0.0);
            let q1 = qp(seed, mu, shift);
            let Some((_, s0, z0)) = clarabel(&q0) else {
                return Ok(());
            };
            let mut a = ActiveSetQp::new(q0.n, q0.me, q0.mi, &q0.jac);
            a.learn(&s0, &z0, &q0.lo, &q0.hi);
            let outcome = dual(&mut a, 3, &q1);
            match clarabel(&q1) {
                Some((x1, _, _)) => {
                    prop_assert!(!outcome.is_infeasible(), "a feasible QP refused");
                    if outcome.is_solved() {
                        prop_assert!(same_solution(&q1, &a.d, &x1), "step {:?} vs clarabel {:?}", a.d, x1);
                    }
                }
                None => prop_assert!(!outcome.is_solved()),
            }
        }

        /// Learned on one QP, asked about a shifted one (a different active set, often):
        /// whatever it certifies is clarabel's solution.
        #[test]
        fn a_certified_prediction_is_the_qp_solution(seed in 1u64..10_000, shift in 0.0f64..0.5, small_mu in any::<bool>()) {
            let mu = if small_mu { 1e-6 } else { 1e-2 };
            let q0 = qp(seed, mu, 0.0);
            let q1 = qp(seed, mu, shift);
            let (Some((_, s0, z0)), Some((x1, _, z1))) = (clarabel(&q0), clarabel(&q1)) else {
                return Ok(());
            };
            let mut a = ActiveSetQp::new(q0.n, q0.me, q0.mi, &q0.jac);
            a.learn(&s0, &z0, &q0.lo, &q0.hi);
            if predict(&mut a, 7, &q1) {
                prop_assert!(max_diff(&a.d, &x1) < 1e-6, "step {:?} vs clarabel {:?}", a.d, x1);
                // Multipliers agree where the solution is nondegenerate (mu = 1e-2): those
                // of the rows, and the net ones of the bounds (a fixed variable's two
                // bound rows split theirs arbitrarily).
                if !small_mu {
                    let (n, m) = (q1.n, q1.me + q1.mi);
                    let net = |z: &[f64]| -> Vec<f64> {
                        z[..m].iter().copied().chain((0..n).map(|j| z[m + j] - z[m + n + j])).collect()
                    };
                    prop_assert!(max_diff(&net(&a.z), &net(&z1)) < 1e-5, "z {:?} vs {:?}", a.z, z1);
                }
            }
        }
    }

    /// The elastic QP's slack form of `q` at the penalty `nu`, as a plain QP (the
    /// slacks' upper bounds far from any solution).
    fn slack_form(q: &Qp, nu: f64) -> Qp {
        let (n, me, mi) = (q.n, q.me, q.mi);
        // Written out here, not taken from `elastic_slack_entries`: the reference must
        // not share the code it checks.
        let mut jac = q.jac.clone();
        for i in 0..me {
            jac.push((i, n + i, -1.0));
            jac.push((i, n + me + i, 1.0));
        }
        for i in 0..mi {
            jac.push((me + i, n + 2 * me + i, -1.0));
        }
        let slacks = 2 * me + mi;
        let extend = |v: &[f64], x: f64| v.iter().copied().chain((0..slacks).map(|_| x)).collect();
        Qp {
            n: n + slacks,
            me,
            mi,
            jac,
            g: extend(&q.g, nu),
            mu: q.mu,
            c: q.c.clone(),
            lo: extend(&q.lo, 0.0),
            hi: extend(&q.hi, 1e3),
        }
    }

    /// A QP made infeasible (an inequality row that no step in the box meets, by 1):
    /// the active-set method on its elastic slack form, from the feasible QP's active
    /// set, finds clarabel's solution of the same slack form, with multipliers that make
    /// the step stationary, and the slack covers at least the row's shortfall. Within the
    /// real-time budget (5 repairs, 10 dual changes) it solves some and is out of budget
    /// on the rest, never wrong (the slack form is always feasible); with a larger
    /// budget it solves every one.
    #[test]
    fn the_slack_form_of_an_infeasible_qp_is_solved_as_clarabel_solves_it() {
        let (mut solved, mut real_time) = (0, 0);
        for seed in 1..40 {
            let feasible = qp(seed, 1e-2, 0.0);
            let Some((_, s, z)) = clarabel(&feasible) else {
                continue;
            };
            let bad = unreachable_row(&feasible);
            let mut plain = ActiveSetQp::new(bad.n, bad.me, bad.mi, &bad.jac);
            plain.learn(&s, &z, &feasible.lo, &feasible.hi);
            for (repairs, changes) in [(5, 10), (MAX_CHANGES, 60)] {
                let budget = Budget {
                    repairs,
                    dual_changes: Some(changes),
                };
                match elastic_solution(&bad, &plain, budget) {
                    Some((d, y, violation)) => {
                        check_elastic(seed, &bad, &d, &y, violation);
                        solved += usize::from(changes == 60);
                        real_time += usize::from(changes == 10);
                    }
                    None => assert!(changes == 10, "seed {seed}: not solved"),
                }
            }
        }
        assert!(solved >= 20, "{solved} feasible QPs to start from");
        assert!(
            real_time >= 10,
            "{real_time} solved within the real-time budget"
        );
    }

    /// `q` with its first inequality row out of reach of every step in the box, by 1.
    fn unreachable_row(q: &Qp) -> Qp {
        let mut bad = slack_form(q, 0.0);
        bad.n = q.n;
        bad.jac.clone_from(&q.jac);
        bad.g.clone_from(&q.g);
        bad.lo.clone_from(&q.lo);
        bad.hi.clone_from(&q.hi);
        let row = q.me;
        let reach: f64 = bad
            .jac
            .iter()
            .filter(|t| t.0 == row)
            .map(|t| 0.5 * t.2.abs())
            .sum();
        bad.c[row] = reach + 1.0;
        bad
    }

    /// The penalty of the elastic QPs of these tests.
    const NU: f64 = 10.0;

    /// The elastic QP of `bad` by the slack-form active set from `plain`'s guess, within
    /// `budget`: (step, multipliers, violation) when solved; None when out of budget, and
    /// never infeasible.
    fn elastic_solution(
        bad: &Qp,
        plain: &ActiveSetQp,
        budget: Budget,
    ) -> Option<(Vec<f64>, Vec<f64>, f64)> {
        let (n, m) = (bad.n, bad.me + bad.mi);
        let q = super::Qp {
            nu: NU,
            ..values(bad, 0)
        };
        let mut elastic = ElasticActiveSet::new(n, bad.me, bad.mi, &bad.jac);
        let (mut d, mut y) = (vec![0.0; n], vec![0.0; m + 2 * n]);
        let (outcome, violation) = elastic.solve(&q, plain, budget, (&mut d, &mut y));
        assert!(
            !outcome.is_infeasible(),
            "the slack form is feasible: {outcome:?}"
        );
        outcome.is_solved().then_some((d, y, violation))
    }

    /// The elastic answer (d, y, violation) of `bad` against clarabel's solution of the
    /// same slack form, and its multipliers' stationarity and signs.
    fn check_elastic(seed: u64, bad: &Qp, d: &[f64], y: &[f64], violation: f64) {
        let (n, m) = (bad.n, bad.me + bad.mi);
        let (x, _, _) = clarabel(&slack_form(bad, NU)).expect("the slack form is feasible");
        assert!(max_diff(d, &x[..n]) < 1e-7, "seed {seed}: step");
        let slack: f64 = x[n..].iter().map(|v| v.max(0.0)).sum();
        assert!(
            (violation - slack).abs() < 1e-7,
            "seed {seed}: {violation} vs {slack}"
        );
        assert!(violation >= 1.0 - 1e-9, "seed {seed}: {violation}");
        // The multipliers in the plain QP's layout (eq | ineq | d <= hi | -d <= -lo)
        // make the step stationary: g + mu d + J'y_rows + y_up - y_dn = 0.
        let mut r: Vec<f64> = (0..n).map(|j| bad.g[j] + bad.mu * d[j]).collect();
        for &(i, j, v) in &bad.jac {
            r[j] += v * y[i];
        }
        for j in 0..n {
            r[j] += y[m + j] - y[m + n + j];
        }
        let worst = r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        assert!(
            worst < 1e-8 * (1.0 + NU),
            "seed {seed}: stationarity {worst:e}"
        );
        assert!(
            y[bad.me..].iter().all(|&v| v >= -1e-9),
            "seed {seed}: a multiplier's sign"
        );
    }
}
