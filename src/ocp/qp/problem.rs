//! The QP every method reads: one SQP iteration's linearisation and the constraint
//! values of the QP at hand.

/// One QP of the SQP, in sparse form: the plain QP
/// min g'd + ½ d'(H + μI)d s.t. J_E d + c_E = 0, J_I d + c_I ≤ 0, lo ≤ d ≤ hi,
/// or its elastic form, which adds the l1 slacks at the penalty ν (always feasible).
/// H is empty for the linear curvature. A second-order correction is the same QP with
/// other constraint values `c`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Qp<'a> {
    /// Names the linearisation (J, H, μ): a method keeps its factorisation while it
    /// stands.
    pub linearisation: u64,
    /// Equality rows (the first of J's rows).
    pub me: usize,
    /// Inequality rows (after the equalities).
    pub mi: usize,
    /// J as (row, column, value) triplets, in the NLP's fixed order.
    pub jac: &'a [(usize, usize, f64)],
    /// The Lagrangian's curvature H as upper-triangle triplets (empty when linear).
    pub hess: &'a [(usize, usize, f64)],
    /// The objective's gradient g.
    pub g: &'a [f64],
    /// The proximal weight μ > 0 (the plain QP is strictly convex).
    pub mu: f64,
    /// The elastic form's l1 penalty ν.
    pub nu: f64,
    /// The constraint values c = (c_E, c_I).
    pub c: &'a [f64],
    /// The step's bounds (the variables' bounds and the trust region).
    pub lo: &'a [f64],
    pub hi: &'a [f64],
}

/// The l1 slacks' entries in the rows of the elastic form, as (row, column, value) for a
/// QP of `n` variables and `me` + `mi` rows: the slacks [p; n; t] are the columns after
/// d, with J_E d − p + n = −c_E and J_I d − t ≤ −c_I (every method that takes the
/// elastic form builds its rows from these).
pub(crate) fn elastic_slack_entries(
    n: usize,
    me: usize,
    mi: usize,
) -> impl Iterator<Item = (usize, usize, f64)> {
    let equalities = (0..me).flat_map(move |i| [(i, n + i, -1.0), (i, n + me + i, 1.0)]);
    let inequalities = (0..mi).map(move |i| (me + i, n + 2 * me + i, -1.0));
    equalities.chain(inequalities)
}

impl Qp<'_> {
    /// Variables of the step.
    pub fn n(&self) -> usize {
        self.lo.len()
    }
}
