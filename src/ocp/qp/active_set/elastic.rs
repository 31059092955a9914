//! The elastic QP in slack form, for the active-set method: the real-time step's answer
//! to an inconsistent linearisation, within the same bounded work as the plain QP.
//!
//! The variables are [d; p; n; t] ≥ (lo, 0, 0, 0), with the rows of clarabel's elastic
//! form: J_E d + c_E = p − n and J_I d + c_I ≤ t, and the cost
//! g'd + ν Σ(p + n + t) + ½ μ ‖[d; p; n; t]‖². The proximal term on the slacks (μ is
//! about 1e-6 of ν) makes the QP strictly convex, as the method needs, and moves a
//! slack by μ s / ν of itself against clarabel's form.

use super::{ActiveSetQp, Bound, Budget};
use crate::ocp::qp::outcome::{QpFailure, QpOutcome};
use crate::ocp::qp::problem::{elastic_slack_entries, Qp};

/// The slack form's data, its active-set workspace, and the map back to the QP's step
/// and multipliers.
pub(in crate::ocp::qp) struct ElasticActiveSet {
    n: usize,
    me: usize,
    mi: usize,
    /// J with the slacks' columns, in the NLP's order, then the slacks'.
    jac: Vec<(usize, usize, f64)>,
    g: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    method: ActiveSetQp,
    /// Linearisation whose Jacobian values `jac` holds.
    jac_for: Option<u64>,
}

impl ElasticActiveSet {
    /// The workspace for QPs of `n` variables, `me` + `mi` rows and Jacobian `jac`
    /// (its pattern is fixed).
    pub fn new(n: usize, me: usize, mi: usize, jac: &[(usize, usize, f64)]) -> Self {
        let slacks = 2 * me + mi;
        let mut ext = Vec::with_capacity(jac.len() + slacks);
        ext.extend_from_slice(jac);
        ext.extend(elastic_slack_entries(n, me, mi));
        let nv = n + slacks;
        ElasticActiveSet {
            n,
            me,
            mi,
            method: ActiveSetQp::new(nv, me, mi, &ext),
            jac: ext,
            g: vec![0.0; nv],
            lo: vec![0.0; nv],
            hi: vec![f64::INFINITY; nv],
            jac_for: None,
        }
    }

    /// Solves the elastic form of `qp` within `budget`, from the last elastic solve's
    /// active set, or else from `plain`'s guess with every slack at zero. Solved: the
    /// step and the multipliers (eq | ineq | d ≤ hi | −d ≤ −lo) are in `d`, `y`, and the
    /// linearised violation Σ slack is returned beside the outcome. `plain` keeps its
    /// own guess: the elastic solution's active set on d may not hold without slack,
    /// and the plain QP's dual phase could not start from it.
    pub fn solve(
        &mut self,
        qp: &Qp,
        plain: &ActiveSetQp,
        budget: Budget,
        (d, y): (&mut [f64], &mut [f64]),
    ) -> (QpOutcome, f64) {
        self.load(qp);
        if !self.method.have_guess && !self.seed_from(plain) {
            return (QpOutcome::Failed(QpFailure::NoStart), 0.0);
        }
        let ext = Qp {
            jac: &self.jac,
            hess: &[],
            g: &self.g,
            lo: &self.lo,
            hi: &self.hi,
            ..*qp
        };
        let outcome = self.method.solve(&ext, budget);
        if !outcome.is_solved() {
            return (outcome, 0.0);
        }
        (outcome, self.read(d, y))
    }

    /// Writes `qp`'s data into the slack form.
    fn load(&mut self, qp: &Qp) {
        let n = self.n;
        if self.jac_for != Some(qp.linearisation) {
            for (e, t) in self.jac.iter_mut().zip(qp.jac) {
                e.2 = t.2;
            }
            self.jac_for = Some(qp.linearisation);
        }
        self.g[..n].copy_from_slice(qp.g);
        self.g[n..].iter_mut().for_each(|v| *v = qp.nu);
        self.lo[..n].copy_from_slice(qp.lo);
        self.hi[..n].copy_from_slice(qp.hi);
    }

    /// Takes `plain`'s guess for d and the rows, every slack at zero; false without one.
    fn seed_from(&mut self, plain: &ActiveSetQp) -> bool {
        if !plain.have_guess {
            return false;
        }
        let n = self.n;
        let m = &mut self.method;
        m.ineq_active.copy_from_slice(&plain.ineq_active);
        m.bound[..n].copy_from_slice(&plain.bound);
        m.bound[n..].iter_mut().for_each(|b| *b = Bound::Lower);
        m.have_guess = true;
        m.factor_current = false;
        true
    }

    /// Copies the solution's step and multipliers into `d`, `y`; the linearised
    /// violation Σ slack.
    fn read(&self, d: &mut [f64], y: &mut [f64]) -> f64 {
        let (n, m) = (self.n, self.me + self.mi);
        let nv = self.lo.len();
        let (x, z) = (&self.method.d, &self.method.z);
        d.copy_from_slice(&x[..n]);
        y[..m + n].copy_from_slice(&z[..m + n]);
        y[m + n..m + 2 * n].copy_from_slice(&z[m + nv..m + nv + n]);
        x[n..].iter().map(|v| v.max(0.0)).sum()
    }
}
