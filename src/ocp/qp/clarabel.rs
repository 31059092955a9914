//! clarabel on the SQP's QP, plain or elastic: the method that answers every QP (a
//! certified interior point, and the only one that solves the elastic form), set up once
//! per structure and then only updated.

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::csc::CscPattern;
use super::outcome::{Infeasibility, KktCertificate, QpFailure, QpMethod, QpOutcome, QP_TOL};
use super::problem::{elastic_slack_entries, Qp};
use crate::ocp::timing::SqpTiming;

/// The QP workspace: patterns, value buffers and the clarabel solver, reused across
/// iterations (and across solves of the same NLP structure). `elastic` adds the l1
/// slacks (always feasible); the plain form has the step only, half the size, for
/// iterations whose linearisation is consistent.
pub(super) struct Clarabel {
    n: usize,
    me: usize,
    mi: usize,
    elastic: bool,
    /// P holds Lagrangian curvature besides the proximal term.
    curved: bool,
    nv: usize,
    rows: usize,
    a: CscPattern,
    a_nz: Vec<f64>,
    p: CscPattern,
    p_nz: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    pub(super) solver: Option<DefaultSolver<f64>>,
    cones: Vec<SupportedConeT<f64>>,
    /// clarabel's status on the last QP.
    pub(super) status: SolverStatus,
}

fn hessian_pattern(n: usize, hess: &[(usize, usize, f64)]) -> Vec<(usize, usize)> {
    // Upper triangle: Lagrangian entries plus the proximal diagonal of d (first n).
    let mut e: Vec<(usize, usize)> = hess.iter().map(|&(r, c, _)| (r.min(c), r.max(c))).collect();
    e.extend((0..n).map(|i| (i, i)));
    e
}

impl Clarabel {
    /// The workspace of `qp`'s structure, in the plain or the `elastic` form.
    pub(super) fn new(qp: &Qp, elastic: bool) -> Self {
        let Qp {
            me, mi, jac, hess, ..
        } = *qp;
        let n = qp.n();
        // Variables: d (n), then if elastic p (me), nn (me), t (mi).
        let n_slack = if elastic { 2 * me + mi } else { 0 };
        let nv = n + n_slack;
        // Rows: eq (me) | ineq (mi) | d <= u (n) | -d <= -l (n) | -p,-nn,-t <= 0.
        let rows = me + mi + 2 * n + n_slack;
        let mut e: Vec<(usize, usize)> = Vec::with_capacity(jac.len() + 6 * n + 4 * me + 2 * mi);
        e.extend(jac.iter().map(|&(r, c, _)| (r, c)));
        if elastic {
            e.extend(elastic_slack_entries(n, me, mi).map(|(r, c, _)| (r, c)));
        }
        let box0 = me + mi;
        for j in 0..n {
            e.push((box0 + j, j));
            e.push((box0 + n + j, j));
        }
        let s0 = box0 + 2 * n;
        for k in 0..n_slack {
            e.push((s0 + k, n + k));
        }
        let a = CscPattern::new(rows, nv, &e);
        let p = CscPattern::new(nv, nv, &hessian_pattern(n, hess));
        Clarabel {
            n,
            me,
            mi,
            elastic,
            curved: !hess.is_empty(),
            nv,
            rows,
            a_nz: vec![0.0; a.nnz],
            p_nz: vec![0.0; p.nnz],
            a,
            p,
            q: vec![0.0; nv],
            b: vec![0.0; rows],
            solver: None,
            status: SolverStatus::Unsolved,
            cones: vec![
                SupportedConeT::ZeroConeT(me),
                SupportedConeT::NonnegativeConeT(rows - me),
            ],
        }
    }

    /// Writes the QP's data.
    fn fill(&mut self, qp: &Qp) {
        let Qp {
            jac,
            hess,
            g,
            mu,
            nu,
            c,
            lo,
            hi,
            ..
        } = *qp;
        let (n, me, mi) = (self.n, self.me, self.mi);
        let (ne, ni) = if self.elastic { (me, mi) } else { (0, 0) };
        let vals = jac
            .iter()
            .map(|t| t.2)
            .chain(elastic_slack_entries(n, ne, ni).map(|t| t.2))
            .chain((0..n).flat_map(|_| [1.0, -1.0]))
            .chain((0..(2 * ne + ni)).map(|_| -1.0));
        self.a.scatter(vals, &mut self.a_nz);
        self.p.scatter(
            hess.iter().map(|t| t.2).chain((0..n).map(|_| mu)),
            &mut self.p_nz,
        );
        self.q[..n].copy_from_slice(g);
        self.q[n..].iter_mut().for_each(|v| *v = nu);
        for i in 0..me {
            self.b[i] = -c[i];
        }
        for i in 0..mi {
            self.b[me + i] = -c[me + i];
        }
        let box0 = me + mi;
        for j in 0..n {
            self.b[box0 + j] = hi[j];
            self.b[box0 + n + j] = -lo[j];
        }
        let s0 = box0 + 2 * n;
        self.b[s0..].iter_mut().for_each(|v| *v = 0.0);
    }

    /// Fills the QP, solves it, and books the time and the counts.
    pub(super) fn run(&mut self, qp: &Qp, timing: &mut SqpTiming) -> QpOutcome {
        let ta = Instant::now();
        self.fill(qp);
        timing.qp_assembly_s += ta.elapsed().as_secs_f64();
        let tq = Instant::now();
        let (qs, qit) = self.solve();
        timing.qp_solve_s += tq.elapsed().as_secs_f64();
        timing.qp_iterations += qit;
        timing.qp_solves += 1;
        timing.qp_plain_solves += u32::from(!self.elastic);
        self.status = qs;
        self.outcome()
    }

    /// The last solve's outcome: clarabel's residuals certify a solution, its dual
    /// variables an infeasibility (Farkas).
    fn outcome(&self) -> QpOutcome {
        let Some(s) = self.solver.as_ref().map(|s| &s.solution) else {
            return QpOutcome::Failed(QpFailure::Numerical);
        };
        match self.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                QpOutcome::Solved(KktCertificate {
                    by: QpMethod::Clarabel,
                    primal: s.r_prim,
                    dual: s.r_dual,
                    complementarity: (s.obj_val - s.obj_val_dual).abs() / (1.0 + s.obj_val.abs()),
                })
            }
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                QpOutcome::Infeasible(Infeasibility::Farkas(s.z.clone()))
            }
            SolverStatus::MaxIterations | SolverStatus::MaxTime => QpOutcome::OutOfBudget,
            SolverStatus::NumericalError => QpOutcome::Failed(QpFailure::Numerical),
            _ => QpOutcome::Failed(QpFailure::Solver),
        }
    }

    /// Copies the last solution's step and multipliers (eq | ineq | box rows); returns
    /// the linearised violation Σ slack (0 for the plain form).
    pub(super) fn read(&self, d: &mut [f64], y: &mut [f64]) -> f64 {
        let Some(s) = self.solver.as_ref() else {
            return 0.0;
        };
        let x = &s.solution.x;
        d.copy_from_slice(&x[..self.n]);
        y.copy_from_slice(&s.solution.z[..y.len()]);
        x[self.n..].iter().map(|v| v.max(0.0)).sum()
    }

    fn solve(&mut self) -> (SolverStatus, u32) {
        if self.solver.is_none() {
            let a = CscMatrix::new(
                self.rows,
                self.nv,
                self.a.colptr.clone(),
                self.a.rowval.clone(),
                self.a_nz.clone(),
            );
            let p = CscMatrix::new(
                self.nv,
                self.nv,
                self.p.colptr.clone(),
                self.p.rowval.clone(),
                self.p_nz.clone(),
            );
            let settings = DefaultSettingsBuilder::default()
                .verbose(false)
                .presolve_enable(false)
                .input_sparse_dropzeros(false)
                .max_iter(200)
                .tol_gap_abs(QP_TOL)
                .tol_gap_rel(QP_TOL)
                .tol_feas(QP_TOL)
                // Off, it halves the time per interior-point iteration on the
                // well-scaled QPs of the linear model; the SQP checks stationarity and
                // feasibility itself. With Lagrangian curvature P's entries are orders
                // above the proximal μ, and without refinement clarabel stalls
                // (InsufficientProgress on HS002 with the quasi-Newton model).
                .iterative_refinement_enable(self.curved)
                .build()
                .expect("static clarabel settings are valid"); // invariant
            match DefaultSolver::new(&p, &self.q, &a, &self.b, &self.cones, settings) {
                Ok(s) => self.solver = Some(s),
                Err(_) => return (SolverStatus::NumericalError, 0),
            }
        } else if let Some(s) = self.solver.as_mut() {
            let ok = s.update_P(&self.p_nz).is_ok()
                && s.update_A(&self.a_nz).is_ok()
                && s.update_q(&self.q).is_ok()
                && s.update_b(&self.b).is_ok();
            if !ok {
                return (SolverStatus::NumericalError, 0);
            }
        }
        match self.solver.as_mut() {
            Some(s) => {
                s.solve();
                (s.solution.status, s.solution.iterations)
            }
            None => (SolverStatus::NumericalError, 0),
        }
    }
}
