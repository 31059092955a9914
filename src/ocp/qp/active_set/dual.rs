//! The dual active-set method of Goldfarb and Idnani (1983) on the prediction's KKT
//! matrix: what the cold SQP runs when the prediction's repairs do not certify a plain
//! QP, before the interior points (a real-time step does not: its work is bounded by
//! the repairs).
//!
//! From a dual-feasible working set (the guess, less the constraints whose multipliers
//! have the wrong sign), the most violated constraint p is enforced by raising its
//! multiplier λ_p from 0. The iterate moves along (s, r): the step and the multipliers
//! of W per unit of λ_p, one solve with W's factorisation. Either p is met first (it
//! joins W) or a multiplier of W reaches 0 first (that constraint leaves, and λ_p keeps
//! rising on the smaller W). A p that W's constraints determine (s = 0) moves the
//! multipliers only: the case where new bounds make an active row redundant, which the
//! prediction's repairs cannot resolve. With no multiplier to give way, the QP is
//! infeasible (said only when the freedom left to p could not reach its violation).
//! The plain QP is strictly convex (μ > 0), so each change raises the dual
//! objective or shrinks W, and the method ends. Each change costs one refactorisation.

use super::{bound_multiplier_pair, ActiveSetQp, Bound, Candidate, Verdict, KKT_TOL};
use crate::ocp::qp::outcome::{Infeasibility, QpFailure, QpMethod, QpOutcome};
use crate::ocp::qp::problem::Qp;

/// The least margin of an infeasibility verdict, relative: ten times the KKT tests'
/// tolerance, as a violation of 1.6e-9 at μ = 1e-6 on a feasible QP was rounding
/// (src/ocp/qp/joint_tests.rs).
const BLOCKED_MARGIN: f64 = 10.0 * KKT_TOL;

/// (|P n_p| / |n_p|)² below this: W's constraints determine p (s = 0 up to rounding).
const DEPENDENT: f64 = 1e-14;

/// A multiplier's rate below this share of the largest is rounding, not a fall.
const RATE_FLOOR: f64 = 1e-12;

/// Factorisations a batch join may take: each try drops the joins whose multipliers
/// came out negative.
const BATCH_TRIES: usize = 3;

/// Refinement steps of a direction: its errors only bend the path, since the final
/// working set is solved afresh with full refinement and tested.
const DIRECTION_REFINEMENT: usize = 1;

/// A stage of the method: on, or stopped with the outcome.
type Step = Result<(), QpOutcome>;

/// Stops the method once `changes` exceeds `budget`.
fn within(changes: usize, budget: usize) -> Step {
    if changes > budget {
        Err(QpOutcome::OutOfBudget)
    } else {
        Ok(())
    }
}

/// ±1: the sign of the bound's row (d_j <= hi_j is +e_j, -d_j <= -lo_j is -e_j).
fn sign(b: Bound) -> f64 {
    if b == Bound::Upper {
        1.0
    } else {
        -1.0
    }
}

impl ActiveSetQp {
    /// Solves the QP from the current guess by the dual active-set method, with at most
    /// `budget` changes of the working set. When solved, the result has passed the KKT
    /// tests (`d`, `z` hold it and the working set is the next guess); otherwise the
    /// guess is put back.
    pub(super) fn dual_phase(&mut self, q: &Qp, budget: usize) -> QpOutcome {
        if !self.have_guess {
            return QpOutcome::Failed(QpFailure::NoStart);
        }
        self.saved_ineq.copy_from_slice(&self.ineq_active);
        self.saved_bound.copy_from_slice(&self.bound);
        self.load_values(q.linearisation, q.jac);
        let mut changes = 0;
        let outcome = match self.dual_run(q, &mut changes, budget) {
            Ok(()) => self.certified(QpMethod::ActiveSetDual),
            Err(stop) => stop,
        };
        if !outcome.is_solved() {
            self.ineq_active.copy_from_slice(&self.saved_ineq);
            self.bound.copy_from_slice(&self.saved_bound);
            self.factor_current = false;
        }
        outcome
    }

    /// [`ActiveSetQp::dual_phase`]'s loop.
    fn dual_run(&mut self, q: &Qp, changes: &mut usize, budget: usize) -> Step {
        self.dual_feasible_start(q, changes, budget)?;
        // The iterate is the working set's own solution (not moved along directions).
        let mut fresh = true;
        loop {
            within(*changes, budget)?;
            let Some((p, viol)) = self.most_violated(q) else {
                if fresh {
                    return match self.certify(q.g, q.mu, q.c, q.lo, q.hi) {
                        Verdict::Optimal => Ok(()),
                        _ => Err(QpOutcome::Failed(QpFailure::Refused)),
                    };
                }
                // Feasible along the directions: the working set's own solution decides.
                self.solve_working_set(q)?;
                self.bound_multipliers(q.g, q.mu);
                fresh = true;
                continue;
            };
            if self.join_all_violated(q, changes) {
                fresh = true;
                continue;
            }
            self.enforce(p, viol, q, changes, budget)?;
            fresh = false;
        }
    }

    /// Factorises the working set if it changed, and solves its equality-constrained QP.
    fn solve_working_set(&mut self, q: &Qp) -> Step {
        if self.refactorise(q.mu) && self.solve_guess(q.g, q.c, q.lo, q.hi) {
            Ok(())
        } else {
            Err(QpOutcome::Failed(QpFailure::Numerical))
        }
    }

    /// Every violated constraint joins W at once, kept when the new working set's
    /// solution has multipliers of the right signs (a dual-feasible state as a run of
    /// single joins would reach, in one factorisation: the constraints that a dependent
    /// join pushed off their bounds by rounding-sized amounts come back together).
    /// False, with W and the iterate as they were, when fewer than two are violated or
    /// the signs are wrong.
    fn join_all_violated(&mut self, q: &Qp, changes: &mut usize) -> bool {
        let mut joins = std::mem::take(&mut self.kept.joins);
        joins.clear();
        self.each_violated(q, |p, _, _| joins.push(p));
        if joins.len() < 2 {
            self.kept.joins = joins;
            return false;
        }
        self.kept
            .save(&self.ineq_active, &self.bound, &self.d, &self.z);
        for &p in &joins {
            match p {
                Candidate::Row(i) => self.ineq_active[i - self.me] = true,
                Candidate::Bound(j, b) => self.bound[j] = b,
            }
        }
        self.kept.joins = joins;
        for _ in 0..BATCH_TRIES {
            self.factor_current = false;
            *changes += 1;
            let solved = self.refactorise(q.mu) && self.solve_guess(q.g, q.c, q.lo, q.hi);
            if !solved || self.release_inconsistent_rows(q.c) != Some(false) {
                break;
            }
            self.bound_multipliers(q.g, q.mu);
            // The joins with the wrong sign leave and the rest try again; a constraint
            // that was in W before with the wrong sign ends the batch.
            if self.unjoin_wrong_signs(q.g) {
                continue;
            }
            if !self.signs_wrong_after_rounding(q.g) && self.kept_a_join() {
                return true;
            }
            break;
        }
        self.kept.restore(
            &mut self.ineq_active,
            &mut self.bound,
            &mut self.d,
            &mut self.z,
        );
        self.factor_current = false;
        false
    }

    /// Whether a constraint of the batch is still in W.
    fn kept_a_join(&self) -> bool {
        self.kept.joins.iter().any(|&p| match p {
            Candidate::Row(i) => self.ineq_active[i - self.me],
            Candidate::Bound(j, b) => self.bound[j] == b,
        })
    }

    /// The batch's constraints whose multipliers came out negative leave W again; false
    /// when none did (a constraint that was in W before has the wrong sign).
    fn unjoin_wrong_signs(&mut self, g: &[f64]) -> bool {
        let (n, m) = (self.n, self.me + self.mi);
        let gn = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let tol = KKT_TOL * (1.0 + gn);
        let mut left = false;
        for k in 0..self.kept.joins.len() {
            match self.kept.joins[k] {
                Candidate::Row(i) if self.ineq_active[i - self.me] && self.z[i] < -tol => {
                    self.ineq_active[i - self.me] = false;
                    left = true;
                }
                Candidate::Bound(j, b) if self.bound[j] == b => {
                    let at = if b == Bound::Upper { m + j } else { m + n + j };
                    if self.z[at] < -tol {
                        self.bound[j] = Bound::Free;
                        left = true;
                    }
                }
                _ => {}
            }
        }
        left
    }

    /// Factorises the working set if it changed since the last factorisation.
    fn refactorise(&mut self, mu: f64) -> bool {
        if !self.factor_current {
            if !self.factorise(mu) {
                return false;
            }
            self.factor_current = true;
        }
        true
    }

    /// The equality-constrained QP of the guess, shrunk until its multipliers have the
    /// right signs: rows of W that the guess's bounds leave no freedom to hold release
    /// those bounds (or leave), then every constraint with a multiplier of the wrong
    /// sign leaves, in one change.
    fn dual_feasible_start(&mut self, q: &Qp, changes: &mut usize, budget: usize) -> Step {
        loop {
            within(*changes, budget)?;
            self.solve_working_set(q)?;
            let changed = match self.release_inconsistent_rows(q.c) {
                // Rows of the guess that cannot hold together: not a proof that the QP
                // has no feasible point (other rows of W may be the conflict).
                None => return Err(QpOutcome::Failed(QpFailure::NoStart)),
                Some(true) => true,
                Some(false) => {
                    self.bound_multipliers(q.g, q.mu);
                    self.drop_wrong_signs(q.g)
                }
            };
            if !changed {
                return Ok(());
            }
            self.factor_current = false;
            *changes += 1;
        }
    }

    /// Rows of W whose residual the solve left (the guess's bounds fix all they could
    /// move): their bounds are freed, or an inequality row with none leaves W. Some(true)
    /// when something changed, None when an equality row cannot hold.
    fn release_inconsistent_rows(&mut self, c: &[f64]) -> Option<bool> {
        let mut changed = false;
        for i in 0..self.me + self.mi {
            if !self.on_w(i) || self.row_value(i, c).abs() <= KKT_TOL * (1.0 + c[i].abs()) {
                continue;
            }
            let mut freed = false;
            for k in self.jt.colptr[i]..self.jt.colptr[i + 1] {
                let j = self.jt.rowval[k];
                if matches!(self.bound[j], Bound::Lower | Bound::Upper) {
                    self.bound[j] = Bound::Free;
                    freed = true;
                }
            }
            if !freed {
                if i < self.me {
                    return None;
                }
                self.ineq_active[i - self.me] = false;
            }
            changed = true;
        }
        Some(changed)
    }

    /// The bound multipliers (clarabel's layout in `z`) from the stationarity of the
    /// variables on a bound: r_j = g_j + μ d_j + (J'z)_j, z_up = -r_j, z_dn = r_j.
    fn bound_multipliers(&mut self, g: &[f64], mu: f64) {
        let (n, m) = (self.n, self.me + self.mi);
        self.stationarity_residual(g, mu);
        for j in 0..n {
            let (up, dn) = bound_multiplier_pair(self.bound[j], self.resid[j]);
            self.z[m + j] = up;
            self.z[m + n + j] = dn;
        }
    }

    /// Rounds the multipliers of W that are negative within the tolerance to 0, and
    /// says whether one is negative beyond it.
    fn signs_wrong_after_rounding(&mut self, g: &[f64]) -> bool {
        self.sign_pass(g, false)
    }

    /// Every inequality row and bound of W whose multiplier is negative beyond the
    /// tolerance leaves W; true when one did. Those within it are set to 0.
    fn drop_wrong_signs(&mut self, g: &[f64]) -> bool {
        self.sign_pass(g, true)
    }

    /// [`Self::drop_wrong_signs`], dropping only when `drop`.
    fn sign_pass(&mut self, g: &[f64], drop: bool) -> bool {
        let (n, me, m) = (self.n, self.me, self.me + self.mi);
        let gn = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let tol = KKT_TOL * (1.0 + gn);
        let mut dropped = false;
        for i in me..m {
            if self.ineq_active[i - me] && self.z[i] < 0.0 {
                if self.z[i] < -tol {
                    self.ineq_active[i - me] &= !drop;
                    dropped = true;
                }
                self.z[i] = 0.0;
            }
        }
        for j in 0..n {
            let at = match self.bound[j] {
                Bound::Upper => m + j,
                Bound::Lower => m + n + j,
                _ => continue,
            };
            if self.z[at] < 0.0 {
                if self.z[at] < -tol {
                    if drop {
                        self.bound[j] = Bound::Free;
                    }
                    dropped = true;
                }
                self.z[at] = 0.0;
            }
        }
        dropped
    }

    /// Calls `f(candidate, scaled violation, violation)` for each constraint outside W
    /// that the iterate violates beyond the KKT tests' tolerance.
    fn each_violated(&self, q: &Qp, mut f: impl FnMut(Candidate, f64, f64)) {
        for i in self.me..self.me + self.mi {
            if self.ineq_active[i - self.me] {
                continue;
            }
            let r = self.row_value(i, q.c);
            if r > KKT_TOL * (1.0 + q.c[i].abs()) {
                f(Candidate::Row(i), r / (1.0 + q.c[i].abs()), r);
            }
        }
        for j in 0..self.n {
            if self.bound[j] != Bound::Free {
                continue;
            }
            let scale = 1.0 + q.lo[j].abs().max(q.hi[j].abs()).min(1.0);
            let tol = KKT_TOL * scale;
            if self.d[j] < q.lo[j] - tol {
                let v = q.lo[j] - self.d[j];
                f(Candidate::Bound(j, Bound::Lower), v / scale, v);
            } else if self.d[j] > q.hi[j] + tol {
                let v = self.d[j] - q.hi[j];
                f(Candidate::Bound(j, Bound::Upper), v / scale, v);
            }
        }
    }

    /// The most violated constraint outside W and its violation, unscaled; None when
    /// the iterate is primal feasible.
    fn most_violated(&self, q: &Qp) -> Option<(Candidate, f64)> {
        let mut worst: Option<(f64, Candidate, f64)> = None;
        self.each_violated(q, |cand, scaled, v| {
            if worst.as_ref().is_none_or(|(w, _, _)| scaled > *w) {
                worst = Some((scaled, cand, v));
            }
        });
        worst.map(|(_, cand, v)| (cand, v))
    }

    /// (s, r) per unit of λ_p into `sol` (s on the variables, r on the rows of W), the
    /// bound multipliers' rates into `resid`, and (n_p's, |n_p|²).
    fn direction(&mut self, p: Candidate) -> Option<(f64, f64)> {
        let (n, m) = (self.n, self.me + self.mi);
        self.rhs.iter_mut().for_each(|v| *v = 0.0);
        let mut norm2 = 0.0;
        match p {
            Candidate::Row(i) => {
                for k in self.jt.colptr[i]..self.jt.colptr[i + 1] {
                    let j = self.jt.rowval[k];
                    norm2 += self.jt_nz[k] * self.jt_nz[k];
                    if self.bound[j] == Bound::Free {
                        self.rhs[j] = -self.jt_nz[k];
                    }
                }
            }
            Candidate::Bound(j, b) => {
                norm2 = 1.0;
                self.rhs[j] = -sign(b);
            }
        }
        self.solve_refined(DIRECTION_REFINEMENT)?;
        // The rates of the bound multipliers: σ_j dζ_j = -(J'r)_j - n_pj where s_j = 0.
        self.resid.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..m {
            if !self.on_w(i) {
                continue;
            }
            let r = self.sol[n + i];
            for k in self.jt.colptr[i]..self.jt.colptr[i + 1] {
                self.resid[self.jt.rowval[k]] += self.jt_nz[k] * r;
            }
        }
        let mut rate = 0.0;
        match p {
            Candidate::Row(i) => {
                for k in self.jt.colptr[i]..self.jt.colptr[i + 1] {
                    let j = self.jt.rowval[k];
                    if self.bound[j] == Bound::Free {
                        rate += self.jt_nz[k] * self.sol[j];
                    } else {
                        self.resid[j] += self.jt_nz[k];
                    }
                }
            }
            Candidate::Bound(j, b) => rate = sign(b) * self.sol[j],
        }
        for j in 0..n {
            self.resid[j] = match self.bound[j] {
                Bound::Upper | Bound::Lower => -sign(self.bound[j]) * self.resid[j],
                _ => 0.0,
            };
        }
        Some((rate, norm2))
    }

    /// The first inequality of W whose multiplier reaches 0 as λ_p rises along the
    /// direction, and the rise of λ_p that takes it there.
    fn dual_blocking(&self) -> Option<(f64, Candidate)> {
        let (n, me, m) = (self.n, self.me, self.me + self.mi);
        let rates = (me..m)
            .filter(|&i| self.ineq_active[i - me])
            .map(|i| self.sol[n + i])
            .chain(
                (0..n)
                    .filter(|&j| matches!(self.bound[j], Bound::Upper | Bound::Lower))
                    .map(|j| self.resid[j]),
            );
        // A rate at rounding level is no rate: it would move every multiplier by a huge
        // step.
        let floor = -RATE_FLOOR * rates.fold(0.0f64, |a, r| a.max(r.abs()));
        // Ties (degenerate multipliers at 0 block at once) go to the fastest falling.
        let mut best: Option<(f64, f64, Candidate)> = None;
        let mut consider = |lam: f64, rate: f64, cand: Candidate| {
            if rate < floor {
                let t = lam.max(0.0) / -rate;
                if best
                    .as_ref()
                    .is_none_or(|(b, r, _)| t < *b || (t == *b && rate < *r))
                {
                    best = Some((t, rate, cand));
                }
            }
        };
        for i in me..m {
            if self.ineq_active[i - me] {
                consider(self.z[i], self.sol[n + i], Candidate::Row(i));
            }
        }
        for j in 0..n {
            match self.bound[j] {
                Bound::Upper => consider(
                    self.z[m + j],
                    self.resid[j],
                    Candidate::Bound(j, Bound::Upper),
                ),
                Bound::Lower => consider(
                    self.z[m + n + j],
                    self.resid[j],
                    Candidate::Bound(j, Bound::Lower),
                ),
                _ => {}
            }
        }
        best.map(|(t, _, cand)| (t, cand))
    }

    /// Moves the iterate by `t` units of λ_p along the direction.
    fn dual_step(&mut self, t: f64) {
        let (n, m) = (self.n, self.me + self.mi);
        for j in 0..n {
            if self.bound[j] == Bound::Free {
                self.d[j] += t * self.sol[j];
            }
        }
        for i in 0..m {
            if self.on_w(i) {
                self.z[i] += t * self.sol[n + i];
            }
        }
        for j in 0..n {
            match self.bound[j] {
                Bound::Upper => self.z[m + j] += t * self.resid[j],
                Bound::Lower => self.z[m + n + j] += t * self.resid[j],
                _ => {}
            }
        }
    }

    /// Enforces the violated constraint `p`: raises its multiplier until it holds (it
    /// joins W with that multiplier), dropping the constraints of W whose multipliers
    /// reach 0 on the way. Infeasible when nothing can give way.
    fn enforce(
        &mut self,
        p: Candidate,
        viol: f64,
        q: &Qp,
        changes: &mut usize,
        budget: usize,
    ) -> Step {
        let (mut viol, mut lambda) = (viol, 0.0);
        loop {
            if !self.refactorise(q.mu) {
                return Err(QpOutcome::Failed(QpFailure::Numerical));
            }
            let failed = QpOutcome::Failed(QpFailure::Numerical);
            let (rate, norm2) = self.direction(p).ok_or(failed)?;
            let full = (-rate > DEPENDENT * norm2 / q.mu).then(|| viol / -rate);
            let (t, leaving) = match (full, self.dual_blocking()) {
                (None, None) => return Err(self.verdict_on_blocked(p, viol, q)),
                (Some(t), None) => (t, None),
                (Some(t), Some((tb, _))) if t <= tb => (t, None),
                (_, Some((tb, k))) => (tb, Some(k)),
            };
            self.dual_step(t);
            viol -= t * -rate;
            lambda += t;
            self.factor_current = false;
            *changes += 1;
            within(*changes, budget)?;
            match leaving {
                Some(Candidate::Row(i)) => self.ineq_active[i - self.me] = false,
                Some(Candidate::Bound(j, _)) => self.bound[j] = Bound::Free,
                None => {
                    self.join(p, lambda, q);
                    return Ok(());
                }
            }
        }
    }

    /// `p` is determined by W (to the rounding-level test) and no multiplier of W can
    /// give way: infeasible when the Farkas certificate this makes holds. Its margin is
    /// p's violation less the part the iterate d adds through p's freedom left by W,
    /// P n_p = -μ s (s, p's primal direction per unit multiplier, in `sol`); it must
    /// exceed what that freedom can add anywhere in the box, else a nearly dependent
    /// row may have been misjudged and the method refuses. (The iterate may lie far
    /// outside the box, so its violation alone proves nothing.) A margin within
    /// [`BLOCKED_MARGIN`] is rounding: a violation just past the KKT tests' tolerance.
    fn verdict_on_blocked(&self, p: Candidate, viol: f64, q: &Qp) -> QpOutcome {
        let free = (0..self.n).filter(|&j| self.bound[j] == Bound::Free);
        let (mut margin, mut reach) = (viol, 0.0);
        for j in free {
            let residual = q.mu * self.sol[j];
            margin += residual * self.d[j];
            reach += residual.abs() * q.lo[j].abs().max(q.hi[j].abs());
        }
        if margin - reach > BLOCKED_MARGIN * (1.0 + viol.abs()) {
            QpOutcome::Infeasible(Infeasibility::Blocked {
                row: self.row_of(p),
            })
        } else {
            QpOutcome::Failed(QpFailure::Refused)
        }
    }

    /// The row of `p` in clarabel's layout: eq | ineq | d <= hi | -d <= -lo.
    fn row_of(&self, p: Candidate) -> usize {
        let m = self.me + self.mi;
        match p {
            Candidate::Row(i) => i,
            Candidate::Bound(j, Bound::Upper) => m + j,
            Candidate::Bound(j, _) => m + self.n + j,
        }
    }

    /// `p` holds: it joins W with the multiplier it has reached.
    fn join(&mut self, p: Candidate, lambda: f64, q: &Qp) {
        match p {
            Candidate::Row(i) => {
                self.ineq_active[i - self.me] = true;
                self.z[i] = lambda;
            }
            Candidate::Bound(j, b) => {
                self.bound[j] = b;
                self.d[j] = if b == Bound::Upper { q.hi[j] } else { q.lo[j] };
                let at = if b == Bound::Upper { j } else { self.n + j };
                self.z[self.me + self.mi + at] = lambda;
            }
        }
    }
}
