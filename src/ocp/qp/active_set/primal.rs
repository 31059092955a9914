//! The active-set method's primal phase: the guessed active set solved on the KKT
//! matrix and tested, and a guess that is off by a few constraints repaired, one
//! refactorisation per change (the SQP's second-order corrections and last iterations,
//! where the active set has settled or moves by a node).

use super::{ActiveSetQp, Bound, Verdict};
use crate::ocp::qp::outcome::{QpFailure, QpMethod, QpOutcome};
use crate::ocp::qp::problem::Qp;

impl ActiveSetQp {
    /// Solves the QP by the guessed active set: solved when the result passes the KKT
    /// tests of the full QP (then `d` and `z` hold its solution). The factorisation is
    /// reused while the QP's linearisation (J, μ) and the guess stand.
    /// A guess that is off by a few constraints is repaired, at most `max_changes`
    /// times ([`MAX_CHANGES`] in an SQP run; out of budget past them): a violated
    /// constraint joins (the ramp of a rate-limited force that grows by a node per
    /// iteration), a multiplier of the wrong sign drops its constraint (a degenerate
    /// vertex, e.g. a CVT bound implied by lock-up), and a variable that has just joined
    /// a bound hands its freedom to a neighbour on the other bound when the active rows
    /// can no longer hold (see `neighbour_on_other_bound`).
    pub(super) fn primal_phase(&mut self, q: &Qp, max_changes: usize) -> QpOutcome {
        if !self.have_guess {
            return QpOutcome::Failed(QpFailure::NoStart);
        }
        // A guess the repairs could not certify is put back as it came, so that the
        // next QP starts from the last certified (or learned) active set.
        self.saved_ineq.copy_from_slice(&self.ineq_active);
        self.saved_bound.copy_from_slice(&self.bound);
        let outcome = self.repair(q, max_changes);
        if !outcome.is_solved() {
            self.ineq_active.copy_from_slice(&self.saved_ineq);
            self.bound.copy_from_slice(&self.saved_bound);
            self.factor_current = false;
        }
        outcome
    }

    /// [`ActiveSetQp::primal_phase`]'s loop: solve the guess, test it, change it.
    fn repair(&mut self, q: &Qp, max_changes: usize) -> QpOutcome {
        let Qp {
            jac,
            g,
            mu,
            c,
            lo,
            hi,
            ..
        } = *q;
        self.load_values(q.linearisation, jac);
        // The variable that joined a bound at the last change, if one did.
        let mut joined_last: Option<usize> = None;
        for k in 0..=max_changes {
            if !self.factor_current {
                if !self.factorise(mu) {
                    return QpOutcome::Failed(QpFailure::Numerical);
                }
                self.factor_current = true;
            }
            if !self.solve_guess(g, c, lo, hi) {
                return QpOutcome::Failed(QpFailure::Numerical);
            }
            let verdict = self.certify(g, mu, c, lo, hi);
            let joined = std::mem::take(&mut joined_last);
            match verdict {
                Verdict::Optimal => {
                    self.settled = k == 0;
                    return self.certified(QpMethod::ActiveSetPrimal);
                }
                Verdict::Fails => return QpOutcome::Failed(QpFailure::Refused),
                Verdict::Inconsistent => {
                    let Some(j) = joined else {
                        return QpOutcome::Failed(QpFailure::Refused);
                    };
                    if let Some(k) = self.neighbour_on_other_bound(j) {
                        self.bound[k] = Bound::Free;
                    } else if let Some(i) = self.first_active_row_of(j) {
                        self.ineq_active[i] = false;
                    } else {
                        return QpOutcome::Failed(QpFailure::Refused);
                    }
                }
                Verdict::DropRow(i) => self.ineq_active[i] = false,
                Verdict::FreeBound(j) => self.bound[j] = Bound::Free,
                Verdict::AddRow(i) => {
                    self.ineq_active[i] = true;
                    let r = self.me + i;
                    for k in self.jt.colptr[r]..self.jt.colptr[r + 1] {
                        let j = self.jt.rowval[k];
                        if matches!(self.bound[j], Bound::Lower | Bound::Upper) {
                            self.bound[j] = Bound::Free;
                        }
                    }
                }
                Verdict::AddBound(j, b) => {
                    self.bound[j] = b;
                    joined_last = Some(j);
                }
            }
            self.factor_current = false;
        }
        QpOutcome::OutOfBudget
    }

    /// When variable `j` has just joined a bound and the rows of W can no longer hold,
    /// the freedom it had passes to a variable of the same rows sitting on the other
    /// bound, the nearest in index: the switching point of a bang-bang profile (F_N off,
    /// then clamped) moving on by one node as the horizon shrinks.
    fn neighbour_on_other_bound(&self, j: usize) -> Option<usize> {
        let other = match self.bound[j] {
            Bound::Upper => Bound::Lower,
            Bound::Lower => Bound::Upper,
            _ => return None,
        };
        let rows = &self.rows_of.rowval[self.rows_of.colptr[j]..self.rows_of.colptr[j + 1]];
        rows.iter()
            .filter(|&&i| self.on_w(i))
            .flat_map(|&i| &self.jt.rowval[self.jt.colptr[i]..self.jt.colptr[i + 1]])
            .copied()
            .filter(|&k| k != j && self.bound[k] == other)
            .min_by_key(|&k| (k.abs_diff(j), k))
    }

    /// Failing a neighbour, the active inequality row of `j` that comes first: the bound
    /// `j` has just joined takes over from it (a rate-limited ramp of F_N reaching
    /// F_N,max: the ramp's last row, F_j - F_{j-1} <= rate · T1 / N1, gives way).
    fn first_active_row_of(&self, j: usize) -> Option<usize> {
        let rows = &self.rows_of.rowval[self.rows_of.colptr[j]..self.rows_of.colptr[j + 1]];
        rows.iter()
            .filter(|&&i| i >= self.me && self.ineq_active[i - self.me])
            .map(|&i| i - self.me)
            .min()
    }
}
