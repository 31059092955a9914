//! The cascade: which method answers which QP, in what order, within what budget.
//!
//! A plain QP (a consistent linearisation) goes, as [`QpMethods`] allows:
//! 1. to the active-set method's primal phase on the last QP's active set (one LDL
//!    solve, and a few repairs of the guess, each a refactorisation);
//! 2. then to its dual phase (Goldfarb–Idnani) from the same guess on the same
//!    factorisation, within [`DUAL_BUDGET`] changes;
//! 3. then, for an NLP with stages, to the Riccati interior point, whose active set the
//!    active-set method solves on and certifies;
//! 4. then to clarabel, whose active set becomes the next QP's guess.
//!
//! A plain QP no method solves (clarabel finds it infeasible) makes the SQP take the
//! elastic QP, which clarabel solves. A real-time step ([`Attempt::RealTime`]) stops
//! after the active-set method, with [`REAL_TIME_REPAIRS`] repairs and then
//! [`REAL_TIME_DUAL_CHANGES`] changes of the dual phase (skipped for
//! [`REAL_TIME_DUAL_REST`] steps after it missed), on the plain QP and, where that is
//! infeasible, on the elastic QP's slack form; the step after a miss
//! ([`Attempt::AfterMiss`]) goes to clarabel at once.

use std::time::Instant;

use super::active_set::{ActiveSetGuess, ActiveSetQp, Budget, ElasticActiveSet, MAX_CHANGES};
use super::clarabel::Clarabel;
use super::outcome::{KktCertificate, QpFailure, QpMethod, QpOutcome};
use super::problem::Qp;
use super::staged::{StagedQp, ACTIVE_SET_TOLERANCES};
use super::stages::StageLayout;
use crate::ocp::timing::SqpTiming;

/// Which QP methods the SQP may use: the QP layer's one setting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum QpMethods {
    /// clarabel on every QP.
    Clarabel,
    /// The active-set method first on each plain QP (its primal, then its dual phase),
    /// clarabel on what it does not certify. Only with the linear curvature (the
    /// method factorises P = μI); otherwise clarabel alone.
    ActiveSet,
    /// As [`QpMethods::ActiveSet`], and a plain QP it misses goes to the Riccati
    /// interior point (an NLP with stages) before clarabel.
    #[default]
    ActiveSetRiccati,
}

impl QpMethods {
    /// The methods that apply to QPs with (`linear`) or without the linear curvature.
    pub fn effective(self, linear: bool) -> QpMethods {
        if linear {
            self
        } else {
            QpMethods::Clarabel
        }
    }
}

/// How far the plain QP's cascade may go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Attempt {
    /// Every method the settings allow, in the cascade's order.
    Cold,
    /// The active-set method alone, within [`real_time_budget`] (a real-time step of
    /// bounded work), on the plain QP and, where it is infeasible, the elastic one.
    RealTime,
    /// clarabel alone: the active-set method has just missed on this linearisation.
    AfterMiss,
}

/// Changes the prediction may make to its guess in a real-time step (one
/// refactorisation each): the bound on an MPC sample's work. Measured on the robust
/// sets (results/performance.md): 5 certifies every QP of
/// min-dissipation-charge with and without the estimator, as 6 does; 4 leaves 157 of
/// 10 787 samples with the estimator to hold their plan.
const REAL_TIME_REPAIRS: usize = 5;

/// Working-set changes (each one refactorisation) the dual phase may make in a
/// real-time step, after the repairs: with the estimator on min-dissipation-charge j =
/// 3, robust+noise, before the elastic form and the rest (results/performance.md), 5
/// left 15 of 9 977 samples to hold their plan, 10 left 3 of 10 018, 20 none, at the
/// same largest CPU time per sample.
const REAL_TIME_DUAL_CHANGES: usize = 10;

/// Real-time steps that skip the dual phase after it missed (their repairs still run):
/// where the active set moves by more than the budget reaches at every sample (min-
/// dissipation-discharge j = 6, robust, with the estimator), a dual phase at each
/// sample spends the budget for nothing, and 1 561 of 3 611 samples took over half the
/// period. Measured (results/performance.md): rests of 5, 10 and 20 leave 264, 150 and
/// 85 of those samples over T/2, and hold 7, 12 and 219 of about 10 600 samples of
/// min-dissipation-charge j = 3, robust+noise.
const REAL_TIME_DUAL_REST: usize = 10;

/// Working-set changes (each one refactorisation) the dual active-set method may make
/// on a plain QP the prediction's repairs missed. Measured on the six problems' solves
/// (results/performance.md): 10 gives max-boost-discharge 0.67 s against
/// 1.04 s without the method, 5 gives 0.73 s and 20 gives 0.76 s (a failed attempt
/// costs its changes before the interior point runs).
const DUAL_BUDGET: usize = 10;

/// The methods' workspaces for one QP structure, and the order they are tried in.
pub(crate) struct Cascade {
    methods: QpMethods,
    active_set: Option<ActiveSetQp>,
    /// The plain QP in stage form, where the NLP has stages.
    riccati: Option<StagedQp>,
    /// Built on first need: the other methods may solve every plain QP.
    plain: Option<Clarabel>,
    /// Built on first need: consistent linearisations never need the slack.
    elastic: Option<Clarabel>,
    /// The elastic QP's slack form for the active-set method (real-time steps), built
    /// on first need.
    elastic_active_set: Option<ElasticActiveSet>,
    /// The method that answered each solved QP of the run, in order.
    answers: Vec<QpMethod>,
    /// Real-time steps left before the dual phase is tried again, after it failed.
    dual_rest: usize,
}

impl Cascade {
    /// The cascade of `methods` (already [effective](QpMethods::effective)) for QPs of
    /// `n` variables, `me` equality and `mi` inequality rows with the Jacobian `jac`
    /// and its `pattern` (fixed), on the NLP's stages `layout` if it has them.
    pub fn new(
        methods: QpMethods,
        layout: Option<StageLayout>,
        (n, me, mi): (usize, usize, usize),
        jac: &[(usize, usize, f64)],
        pattern: &[(usize, usize)],
    ) -> Cascade {
        let active_set = (methods != QpMethods::Clarabel).then(|| ActiveSetQp::new(n, me, mi, jac));
        let riccati = layout
            .filter(|_| methods == QpMethods::ActiveSetRiccati)
            .and_then(|l| StagedQp::new(l, n, me, mi, pattern));
        Cascade {
            methods,
            active_set,
            riccati,
            plain: None,
            elastic: None,
            elastic_active_set: None,
            answers: Vec::new(),
            dual_rest: 0,
        }
    }

    /// Whether the last plain QP was certified by the active-set method on its guess as
    /// it came (the active set had settled).
    pub fn settled(&self) -> bool {
        self.active_set.as_ref().is_some_and(ActiveSetQp::settled)
    }

    /// The methods this cascade was built for.
    pub fn methods(&self) -> QpMethods {
        self.methods
    }

    /// The active set the last QP ended with (None without the active-set method or
    /// before any QP).
    pub fn guess(&self) -> Option<ActiveSetGuess> {
        self.active_set.as_ref().and_then(ActiveSetQp::guess)
    }

    /// Seeds the next QP's active set with `guess`; false without the active-set method
    /// or when the sizes differ.
    pub fn set_guess(&mut self, guess: &ActiveSetGuess) -> bool {
        self.active_set.as_mut().is_some_and(|a| a.set_guess(guess))
    }

    /// Forgets what the QPs taught: the active set, clarabel's set-ups (their
    /// equilibration would carry one solve's data into the next).
    pub fn reset(&mut self) {
        if let Some(a) = self.active_set.as_mut() {
            a.reset();
        }
        for c in [self.plain.as_mut(), self.elastic.as_mut()]
            .into_iter()
            .flatten()
        {
            c.solver = None;
        }
        self.elastic_active_set = None;
        self.dual_rest = 0;
    }

    /// A new SQP run: the Riccati interior point is worth a try again, and no QP has
    /// been answered.
    pub fn new_run(&mut self) {
        if let Some(r) = self.riccati.as_mut() {
            r.reset();
        }
        self.answers.clear();
    }

    /// The method that answered each solved plain QP since the run began (second-order
    /// corrections included; the elastic QPs are not listed), in order.
    pub fn answers(&self) -> &[QpMethod] {
        &self.answers
    }

    /// Notes who answered a solved `outcome`; passes it on.
    fn noted(&mut self, outcome: QpOutcome) -> QpOutcome {
        if let QpOutcome::Solved(k) = &outcome {
            self.answers.push(k.by);
        }
        outcome
    }

    /// The plain QP through the cascade as `attempt` allows; solved: the step and the
    /// multipliers (eq | ineq | d ≤ hi | -d ≤ -lo) are in `d`, `y`.
    pub fn plain(
        &mut self,
        qp: &Qp,
        attempt: Attempt,
        timing: &mut SqpTiming,
        (d, y): (&mut [f64], &mut [f64]),
    ) -> QpOutcome {
        let outcome = self.plain_cascade(qp, attempt, timing, (d, y));
        self.noted(outcome)
    }

    /// [`Cascade::plain`]'s order.
    fn plain_cascade(
        &mut self,
        qp: &Qp,
        attempt: Attempt,
        timing: &mut SqpTiming,
        (d, y): (&mut [f64], &mut [f64]),
    ) -> QpOutcome {
        let mut outcome = QpOutcome::Failed(QpFailure::NoStart);
        if let (Some(a), false) = (self.active_set.as_mut(), attempt == Attempt::AfterMiss) {
            let budget = match attempt {
                Attempt::RealTime => real_time_budget(self.dual_rest == 0),
                _ => cold_budget(attempt),
            };
            outcome = active_set_phases(a, qp, budget, timing);
            if attempt == Attempt::RealTime {
                self.dual_rest = next_dual_rest(self.dual_rest, &outcome);
            }
            if outcome.is_solved() {
                a.copy_solution(d, y);
                return outcome;
            }
        }
        if attempt == Attempt::RealTime {
            return outcome;
        }
        if let (Some(a), Some(r), Attempt::Cold) =
            (self.active_set.as_mut(), self.riccati.as_mut(), attempt)
        {
            let outcome = riccati_step(a, r, qp, timing);
            if outcome.is_solved() {
                a.copy_solution(d, y);
                return outcome;
            }
        }
        let plain = self.plain.get_or_insert_with(|| Clarabel::new(qp, false));
        let outcome = plain.run(qp, timing);
        if !outcome.is_solved() {
            return outcome;
        }
        plain.read(d, y);
        if let (Some(a), Some(s)) = (self.active_set.as_mut(), plain.solver.as_ref()) {
            a.learn(&s.solution.s, &s.solution.z, qp.lo, qp.hi);
        }
        outcome
    }

    /// The elastic QP: by clarabel, or in a real-time step by the active-set method on
    /// its slack form within the real-time budget; solved: the step and the multipliers
    /// are in `d`, `y`, and the linearised violation Σ slack is returned beside the
    /// outcome.
    pub fn elastic(
        &mut self,
        qp: &Qp,
        attempt: Attempt,
        timing: &mut SqpTiming,
        (d, y): (&mut [f64], &mut [f64]),
    ) -> (QpOutcome, f64) {
        if attempt == Attempt::RealTime {
            return self.elastic_active_set(qp, timing, (d, y));
        }
        let e = self.elastic.get_or_insert_with(|| Clarabel::new(qp, true));
        let outcome = e.run(qp, timing);
        let violation = if outcome.is_solved() {
            e.read(d, y)
        } else {
            0.0
        };
        (outcome, violation)
    }

    /// [`Cascade::elastic`] in a real-time step.
    fn elastic_active_set(
        &mut self,
        qp: &Qp,
        timing: &mut SqpTiming,
        out: (&mut [f64], &mut [f64]),
    ) -> (QpOutcome, f64) {
        let Some(plain) = self.active_set.as_ref() else {
            return (QpOutcome::Failed(QpFailure::NoStart), 0.0);
        };
        let t = Instant::now();
        let e = self
            .elastic_active_set
            .get_or_insert_with(|| ElasticActiveSet::new(qp.n(), qp.me, qp.mi, qp.jac));
        let (outcome, violation) = e.solve(qp, plain, real_time_budget(true), out);
        timing.book_elastic_active_set(t.elapsed().as_secs_f64(), outcome.is_solved());
        (outcome, violation)
    }

    /// What clarabel's elastic QP ended on, for a failure's message.
    pub fn elastic_failure(&self) -> String {
        let status = self.elastic.as_ref().map(|e| e.status);
        format!("clarabel: {:?}", status.unwrap_or_default())
    }
}

/// The active-set method's work on one QP of a real-time step, with or without the
/// dual phase.
fn real_time_budget(dual: bool) -> Budget {
    Budget {
        repairs: REAL_TIME_REPAIRS,
        dual_changes: dual.then_some(REAL_TIME_DUAL_CHANGES),
    }
}

/// The active-set method's work on one QP of a cold step (every phase) or of the step
/// after a miss (the repairs alone).
fn cold_budget(attempt: Attempt) -> Budget {
    Budget {
        repairs: MAX_CHANGES,
        dual_changes: (attempt == Attempt::Cold).then_some(DUAL_BUDGET),
    }
}

/// The dual phase's rest after a real-time step that ended `outcome` from `rest`: none
/// after a solve; [`REAL_TIME_DUAL_REST`] after a miss with the dual phase, one less
/// after a miss without it.
fn next_dual_rest(rest: usize, outcome: &QpOutcome) -> usize {
    match (outcome.is_solved(), rest) {
        (true, _) => 0,
        (false, 0) => REAL_TIME_DUAL_REST,
        (false, r) => r - 1,
    }
}

/// The active-set method's phases on a plain QP: the primal repairs of the guess, then
/// (not after a miss) the dual phase from the same guess, within its budget. (On an
/// infeasible verdict the cascade still runs clarabel on the plain QP: the active set it
/// leaves is the next QP's guess, which made min-dissipation-discharge 0.65 s against
/// 0.86 s going straight to the elastic QP.)
fn active_set_phases(
    a: &mut ActiveSetQp,
    qp: &Qp,
    budget: Budget,
    timing: &mut SqpTiming,
) -> QpOutcome {
    let t = Instant::now();
    let outcome = a.solve(qp, budget);
    timing.book_prediction(t.elapsed().as_secs_f64(), outcome.is_solved(), false);
    outcome
}

/// The plain QP by the Riccati interior point, whose solution's active set the
/// active-set method then solves on and certifies; solved when it did (the solution is
/// in `a.d`, `a.z`).
fn riccati_step(
    a: &mut ActiveSetQp,
    r: &mut StagedQp,
    qp: &Qp,
    timing: &mut SqpTiming,
) -> QpOutcome {
    if !r.worth_trying() {
        return QpOutcome::Failed(QpFailure::NoStart);
    }
    let t = Instant::now();
    let outcome = if r.begin(qp) {
        certified_on_the_way(a, r, qp)
    } else {
        QpOutcome::Failed(QpFailure::NoStart)
    };
    r.record(outcome.is_solved());
    timing.book_prediction(t.elapsed().as_secs_f64(), outcome.is_solved(), true);
    outcome
}

/// Runs the interior point through [`ACTIVE_SET_TOLERANCES`]; at each the active-set
/// method tries the set it names, unless it has just tried that set. Solved when one
/// certified.
fn certified_on_the_way(a: &mut ActiveSetQp, r: &mut StagedQp, qp: &Qp) -> QpOutcome {
    let mut outcome = QpOutcome::Failed(QpFailure::Numerical);
    for (i, tol) in ACTIVE_SET_TOLERANCES.into_iter().enumerate() {
        if !r.advance(qp, tol) {
            return QpOutcome::Failed(QpFailure::Numerical);
        }
        let (s, z) = r.slacks_and_multipliers();
        let new_set = a.learn(s, z, qp.lo, qp.hi);
        if i == 0 || new_set {
            outcome = a.solve(
                qp,
                Budget {
                    repairs: MAX_CHANGES,
                    dual_changes: None,
                },
            );
            if let QpOutcome::Solved(kkt) = outcome {
                return QpOutcome::Solved(KktCertificate {
                    by: QpMethod::Riccati,
                    ..kkt
                });
            }
        }
    }
    outcome
}
