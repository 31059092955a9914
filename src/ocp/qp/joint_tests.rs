//! The QP methods against each other on random stage-structured QPs: the active-set
//! method (its primal repairs, then its dual phase, from an empty set), the Riccati
//! interior point as the cascade runs it (its active set solved on and certified by the
//! active-set method) and clarabel. Each answer's KKT conditions are measured here from
//! the QP's data, not taken from the method's certificate.
//!
//! A QP is a multiple-shooting structure as the transcription's: stages of at most five
//! states (own states, the previous stage's control carried on, the parameters every
//! stage shares, as the phase durations are) and one control; dynamics rows
//! a x_{k+1,i} + (stage k's variables) + c = 0; up to four general rows per stage; a
//! box on every variable, the first stage's own states fixed. Four kinds:
//! - `Optimum`: the cost is made from a chosen point and multipliers of its active
//!   constraints (some zero: weakly active), so the solution is known beforehand;
//! - `Cost`: a random cost on a feasible set;
//! - `Shifted`: the same with inequality rows tightened at random (feasible or not:
//!   clarabel's verdict, its Farkas certificate checked here, decides);
//! - `Unreachable`: a state bounded beyond what the dynamics can reach from the fixed
//!   initial state within the control bounds (infeasible by construction).
//!
//! Some stages repeat a row (scaled) or restate a bound as a row: redundant active rows.
//!
//! The reference solution is the known one, or clarabel's polished (its active set
//! solved densely and exactly); clarabel's own point, an interior point's stopped at its
//! tolerance, is held to what its residuals allow. What the methods get wrong is listed
//! in `FINDINGS`.
//!
//! `KERS_QP_JOINT_CASES` sets the number of QPs (default 300, a second in release):
//! `KERS_QP_JOINT_CASES=2000 cargo test --release --lib joint_tests -- --nocapture`.

use nalgebra::DMatrix;
use rand_xoshiro::rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::active_set::{ActiveSetQp, Budget, MAX_CHANGES};
use super::cascade::{Attempt, Cascade, QpMethods};
use super::clarabel::Clarabel;
use super::outcome::{Infeasibility, QpMethod, QpOutcome};
use super::problem::Qp;
use super::staged::StagedQp;
use super::stages::{StageLayout, StageVars};
use crate::ocp::timing::SqpTiming;

/// The agreement asked of every answer: objective, point, KKT residuals and the unique
/// multipliers, each relative to the scale its check names.
const TOL: f64 = 1e-8;

/// Working-set changes the dual phase may make from an empty set: every active
/// constraint of these QPs (at most a few hundred) is one change, and more is a method
/// that cycles.
const DUAL_CHANGES: usize = 1000;

/// A deterministic generator: a case is its seed.
struct Rng(Xoshiro256PlusPlus);

impl Rng {
    fn new(seed: u64) -> Rng {
        Rng(Xoshiro256PlusPlus::seed_from_u64(seed))
    }

    fn next(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// In [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// In [-1, 1).
    fn sym(&mut self) -> f64 {
        2.0 * self.unit() - 1.0
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    /// Magnitude in [0.1, 1], either sign.
    fn coefficient(&mut self) -> f64 {
        let v = 0.1 + 0.9 * self.unit();
        if self.chance(0.5) {
            v
        } else {
            -v
        }
    }

    fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            v.swap(i, self.below(i + 1));
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Optimum,
    Cost,
    Shifted,
    Unreachable,
}

/// The stages in logical numbering: the parameters, then per stage its own states and
/// its control.
struct Structure {
    n: usize,
    own: Vec<Vec<usize>>,
    control: Vec<Option<usize>>,
    stages: Vec<StageVars>,
}

impl Structure {
    fn new(r: &mut Rng) -> Structure {
        let count = 2 + r.below(10);
        let params: Vec<usize> = (0..r.below(3)).collect();
        let mut n = params.len();
        let (mut own, mut control, mut stages) = (Vec::new(), Vec::new(), Vec::new());
        let mut carried: Option<usize> = None;
        for k in 0..count {
            let room = 5 - params.len() - usize::from(carried.is_some());
            let states: Vec<usize> = (n..n + 1 + r.below(room)).collect();
            n += states.len();
            let last = k + 1 == count;
            let u = (r.chance(if last { 0.2 } else { 0.9 })).then(|| {
                n += 1;
                n - 1
            });
            let mut x = states.clone();
            x.extend(carried);
            x.extend(&params);
            stages.push(StageVars {
                x,
                u: u.into_iter().collect(),
            });
            carried = u.filter(|_| !last && r.chance(0.3));
            own.push(states);
            control.push(u);
        }
        Structure {
            n,
            own,
            control,
            stages,
        }
    }

    /// The variables of stage k that no earlier stage holds.
    fn at_home(&self, k: usize) -> Vec<usize> {
        let mut v = self.own[k].clone();
        v.extend(self.control[k]);
        v
    }

    fn all(&self, k: usize) -> Vec<usize> {
        let st = &self.stages[k];
        st.x.iter().chain(&st.u).copied().collect()
    }
}

/// A row in logical numbering, with its slack at the feasible point (0: active there).
struct Row {
    eq: bool,
    entries: Vec<(usize, f64)>,
    slack: f64,
}

/// Random coefficients on `required` and on each of `others` with probability `p`.
fn entries(r: &mut Rng, required: &[usize], others: &[usize], p: f64) -> Vec<(usize, f64)> {
    let mut e: Vec<(usize, f64)> = required.iter().map(|&j| (j, r.coefficient())).collect();
    for &j in others {
        if !required.contains(&j) && r.chance(p) {
            e.push((j, r.coefficient()));
        }
    }
    e
}

/// Dynamics rows: each own state of stage k + 1 by one equality row on it and on some of
/// stage k's variables; the first one's (`chain`) on stage k's first own state and
/// control only, so that its reach is an interval.
fn dynamics(r: &mut Rng, s: &Structure, chain: bool) -> Vec<Row> {
    let mut rows = Vec::new();
    for k in 0..s.stages.len() - 1 {
        let now = s.all(k);
        for (i, &j) in s.own[k + 1].iter().enumerate() {
            let defined = (j, (0.5 + 1.5 * r.unit()) * r.coefficient().signum());
            let mut e = if chain && i == 0 {
                let mut e = vec![(s.own[k][0], r.coefficient())];
                e.extend(s.control[k].map(|u| (u, r.coefficient())));
                e
            } else {
                let pick = now[r.below(now.len())];
                entries(r, &[pick], &now, 0.5)
            };
            e.push(defined);
            rows.push(Row {
                eq: true,
                entries: e,
                slack: 0.0,
            });
        }
    }
    rows
}

/// General rows of stage k (at most four): inequalities on a variable at home there and
/// some of the stage's others; rarely an equality on variables at home (a state of its
/// own, with one more of its own or its control, is never mistaken for dynamics);
/// sometimes a redundant row, an inequality repeated (scaled) or a bound restated.
fn general(
    r: &mut Rng,
    s: &Structure,
    k: usize,
    hi: &[f64],
    d0: &[f64],
    degenerate: bool,
) -> Vec<Row> {
    let (home, all) = (s.at_home(k), s.all(k));
    let mut rows: Vec<Row> = Vec::new();
    for _ in 0..r.below(4) {
        let pick = home[r.below(home.len())];
        let row = if r.chance(0.1) {
            Row {
                eq: true,
                entries: entries(r, &[pick], &home, 0.3),
                slack: 0.0,
            }
        } else {
            let slack = if r.chance(0.4) { 0.0 } else { 0.5 * r.unit() };
            Row {
                eq: false,
                entries: entries(r, &[pick], &all, 0.4),
                slack,
            }
        };
        rows.push(row);
    }
    if degenerate && rows.len() < 4 && r.chance(0.5) {
        let ineq: Vec<&Row> = rows.iter().filter(|row| !row.eq).collect();
        let scale = 0.5 + 1.5 * r.unit();
        let redundant = if !ineq.is_empty() && r.chance(0.5) {
            let row = ineq[r.below(ineq.len())];
            Row {
                eq: false,
                entries: row.entries.iter().map(|&(j, v)| (j, scale * v)).collect(),
                slack: scale * row.slack,
            }
        } else {
            let j = home[r.below(home.len())];
            Row {
                eq: false,
                entries: vec![(j, scale)],
                slack: scale * (hi[j] - d0[j]),
            }
        };
        rows.push(redundant);
    }
    rows
}

/// One random stage-structured QP, in the SQP's form, with what is known of it.
struct Case {
    seed: u64,
    kind: Kind,
    /// Built with redundant rows and weakly active constraints.
    degenerate: bool,
    me: usize,
    mi: usize,
    jac: Vec<(usize, usize, f64)>,
    g: Vec<f64>,
    mu: f64,
    c: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    layout: StageLayout,
    /// The solution and its multipliers (eq | ineq | d ≤ hi | −d ≤ −lo), of `Optimum`.
    known: Option<(Vec<f64>, Vec<f64>)>,
}

impl Case {
    fn new(seed: u64) -> Case {
        let mut r = Rng::new(seed);
        let kind = match r.below(20) {
            0..=8 => Kind::Optimum,
            9..=13 => Kind::Cost,
            14..=16 => Kind::Shifted,
            _ => Kind::Unreachable,
        };
        let mu = [1e-6, 1e-3, 1e-1, 1.0][r.below(4)];
        let degenerate = r.chance(0.35);
        let s = Structure::new(&mut r);
        let n = s.n;
        let d0: Vec<f64> = (0..n).map(|_| r.sym()).collect();
        let width = |r: &mut Rng| if r.chance(0.15) { 0.0 } else { 0.05 + r.unit() };
        let mut lo: Vec<f64> = d0.iter().map(|v| v - width(&mut r)).collect();
        let mut hi: Vec<f64> = d0.iter().map(|v| v + width(&mut r)).collect();
        for &j in &s.own[0] {
            (lo[j], hi[j]) = (d0[j], d0[j]);
        }
        let mut rows = dynamics(&mut r, &s, kind == Kind::Unreachable);
        for k in 0..s.stages.len() {
            rows.extend(general(&mut r, &s, k, &hi, &d0, degenerate));
        }
        if kind == Kind::Unreachable {
            unreachable_bounds(&mut r, &s, &rows, (&mut lo, &mut hi), &d0);
        }
        let (y_rows, y_bounds) = multipliers(&mut r, &rows, (&lo, &hi), &d0, degenerate);
        let g: Vec<f64> = if kind == Kind::Optimum {
            // Stationarity at d0: g + μ d0 + J'y + y_up − y_lo = 0.
            let mut g: Vec<f64> = (0..n).map(|j| -mu * d0[j] - y_bounds[j]).collect();
            for (row, y) in rows.iter().zip(&y_rows) {
                for &(j, v) in &row.entries {
                    g[j] -= v * y;
                }
            }
            g
        } else {
            (0..n).map(|_| r.sym()).collect()
        };
        let mut c: Vec<f64> = rows
            .iter()
            .map(|row| -row.entries.iter().map(|&(j, v)| v * d0[j]).sum::<f64>() - row.slack)
            .collect();
        if kind == Kind::Shifted {
            for (row, c) in rows.iter().zip(&mut c) {
                if !row.eq && r.chance(0.3) {
                    *c += 0.5 * r.unit();
                }
            }
        }
        let data = Logical {
            g,
            c,
            lo,
            hi,
            d0,
            y_rows,
            y_bounds,
        };
        let mut case = assemble(&mut r, &s, &rows, data, mu, kind == Kind::Optimum);
        case.seed = seed;
        case.kind = kind;
        case.degenerate = degenerate;
        case
    }

    fn qp(&self) -> Qp<'_> {
        Qp {
            linearisation: self.seed,
            me: self.me,
            mi: self.mi,
            jac: &self.jac,
            hess: &[],
            g: &self.g,
            mu: self.mu,
            nu: 0.0,
            c: &self.c,
            lo: &self.lo,
            hi: &self.hi,
        }
    }
}

/// Multipliers of the constraints active at d0 (eq rows any sign; active inequalities
/// and bounds ≥ 0, in a `degenerate` QP some of them 0: weakly active; a fixed
/// variable's either sign):
/// per row, and per variable the net y_up − y_lo.
fn multipliers(
    r: &mut Rng,
    rows: &[Row],
    (lo, hi): (&[f64], &[f64]),
    d0: &[f64],
    degenerate: bool,
) -> (Vec<f64>, Vec<f64>) {
    let weak = |r: &mut Rng| {
        if degenerate && r.chance(0.3) {
            0.0
        } else {
            0.05 + r.unit()
        }
    };
    let y_rows = rows
        .iter()
        .map(|row| match (row.eq, row.slack == 0.0) {
            (true, _) => r.sym(),
            (false, true) => weak(r),
            (false, false) => 0.0,
        })
        .collect();
    let y_bounds = (0..d0.len())
        .map(|j| match (lo[j] == d0[j], hi[j] == d0[j]) {
            (true, true) => r.sym(),
            (false, true) => weak(r),
            (true, false) => -weak(r),
            (false, false) => 0.0,
        })
        .collect();
    (y_rows, y_bounds)
}

/// Bounds the chain's state at a late stage beyond its reach: the interval of the
/// first own state propagated through the chain's rows from the fixed initial state,
/// over the controls' boxes (the other rows only narrow it).
fn unreachable_bounds(
    r: &mut Rng,
    s: &Structure,
    rows: &[Row],
    (lo, hi): (&mut [f64], &mut [f64]),
    d0: &[f64],
) {
    let count = s.stages.len();
    let mut reach = (d0[s.own[0][0]], d0[s.own[0][0]]);
    let target = 1 + r.below(count - 1);
    for k in 1..=target {
        let j = s.own[k][0];
        let row = rows
            .iter()
            .find(|row| row.eq && row.entries.last().map(|e| e.0) == Some(j))
            .expect("every own state after the first stage has its dynamics row");
        // a x_j + Σ v_i x_i + c = 0 at d0: x_j = x_j(d0) − Σ v_i (x_i − x_i(d0)) / a.
        let a = row.entries.last().map_or(1.0, |e| e.1);
        let (mut low, mut high) = (d0[j], d0[j]);
        for &(i, v) in &row.entries[..row.entries.len() - 1] {
            let range = if i == s.own[k - 1][0] {
                reach
            } else {
                (lo[i], hi[i])
            };
            let ends = [-(v / a) * (range.0 - d0[i]), -(v / a) * (range.1 - d0[i])];
            low += ends[0].min(ends[1]);
            high += ends[0].max(ends[1]);
        }
        reach = (low, high);
    }
    let j = s.own[target][0];
    let gap = 10f64.powf(-5.0 + 4.5 * r.unit());
    let width = 0.5 * r.unit();
    if r.chance(0.5) {
        lo[j] = reach.1 + gap;
        hi[j] = lo[j] + width;
    } else {
        hi[j] = reach.0 - gap;
        lo[j] = hi[j] - width;
    }
}

/// A QP's vectors in logical numbering: per variable g, lo, hi, the feasible point d0
/// and the net multiplier of its bounds; per row c and its multiplier.
struct Logical {
    g: Vec<f64>,
    c: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    d0: Vec<f64>,
    y_rows: Vec<f64>,
    y_bounds: Vec<f64>,
}

/// The QP in the SQP's form: variables renumbered at random, equality rows then
/// inequality rows, each group shuffled, the Jacobian's triplets in a random order;
/// `known`: d0 and the multipliers are its solution.
fn assemble(r: &mut Rng, s: &Structure, rows: &[Row], v: Logical, mu: f64, known: bool) -> Case {
    let n = s.n;
    let mut perm: Vec<usize> = (0..n).collect();
    r.shuffle(&mut perm);
    let place = |v: &[f64]| {
        let mut out = vec![0.0; n];
        for (i, &p) in perm.iter().enumerate() {
            out[p] = v[i];
        }
        out
    };
    let mut eq: Vec<usize> = (0..rows.len()).filter(|&i| rows[i].eq).collect();
    let mut ineq: Vec<usize> = (0..rows.len()).filter(|&i| !rows[i].eq).collect();
    r.shuffle(&mut eq);
    r.shuffle(&mut ineq);
    let order: Vec<usize> = eq.iter().chain(&ineq).copied().collect();
    let mut jac: Vec<(usize, usize, f64)> = order
        .iter()
        .enumerate()
        .flat_map(|(i, &o)| rows[o].entries.iter().map(move |&(j, v)| (i, j, v)))
        .map(|(i, j, v)| (i, perm[j], v))
        .collect();
    r.shuffle(&mut jac);
    let m = rows.len();
    let known = known.then(|| {
        let mut y: Vec<f64> = order.iter().map(|&o| v.y_rows[o]).collect();
        let net = place(&v.y_bounds);
        y.extend(net.iter().map(|v| v.max(0.0)));
        y.extend(net.iter().map(|v| (-v).max(0.0)));
        debug_assert_eq!(y.len(), m + 2 * n);
        (place(&v.d0), y)
    });
    let stages = s
        .stages
        .iter()
        .map(|st| StageVars {
            x: st.x.iter().map(|&j| perm[j]).collect(),
            u: st.u.iter().map(|&j| perm[j]).collect(),
        })
        .collect();
    Case {
        seed: 0,
        kind: Kind::Cost,
        degenerate: false,
        me: eq.len(),
        mi: ineq.len(),
        jac,
        g: place(&v.g),
        mu,
        c: order.iter().map(|&o| v.c[o]).collect(),
        lo: place(&v.lo),
        hi: place(&v.hi),
        layout: StageLayout { stages },
        known,
    }
}

/// One method's answer: its outcome, and where solved its step and multipliers
/// (eq | ineq | d ≤ hi | −d ≤ −lo).
struct Answer {
    outcome: QpOutcome,
    d: Vec<f64>,
    y: Vec<f64>,
}

impl Answer {
    fn empty(qp: &Qp, outcome: QpOutcome) -> Answer {
        let n = qp.n();
        Answer {
            outcome,
            d: vec![0.0; n],
            y: vec![0.0; qp.me + qp.mi + 2 * n],
        }
    }
}

/// clarabel on the plain QP, as the cascade builds it.
fn by_clarabel(qp: &Qp) -> Answer {
    let mut solver = Clarabel::new(qp, false);
    let mut a = Answer::empty(qp, solver.run(qp, &mut SqpTiming::default()));
    if a.outcome.is_solved() {
        solver.read(&mut a.d, &mut a.y);
    }
    a
}

/// The active-set method alone from an empty set: no repair can start it, so its dual
/// phase solves the QP, or proves it infeasible, or gives up.
fn by_active_set(qp: &Qp) -> Answer {
    let rows = qp.me + qp.mi + 2 * qp.n();
    let mut method = ActiveSetQp::new(qp.n(), qp.me, qp.mi, qp.jac);
    method.learn(&vec![1.0; rows], &vec![0.0; rows], qp.lo, qp.hi);
    let budget = Budget {
        repairs: MAX_CHANGES,
        dual_changes: Some(DUAL_CHANGES),
    };
    let mut a = Answer::empty(qp, method.solve(qp, budget));
    if a.outcome.is_solved() {
        method.copy_solution(&mut a.d, &mut a.y);
    }
    a
}

/// The Riccati interior point as the SQP's first QP meets it: a new cascade has no
/// active set to start the active-set method from, so the interior point runs first and
/// the active-set method certifies its set; an answer by clarabel is the interior
/// point's miss.
fn by_riccati(qp: &Qp, layout: &StageLayout) -> Answer {
    let pattern: Vec<(usize, usize)> = qp.jac.iter().map(|&(r, c, _)| (r, c)).collect();
    let sizes = (qp.n(), qp.me, qp.mi);
    let layout = Some(layout.clone());
    let mut cascade = Cascade::new(QpMethods::ActiveSetRiccati, layout, sizes, qp.jac, &pattern);
    let mut a = Answer::empty(qp, QpOutcome::OutOfBudget);
    a.outcome = cascade.plain(
        qp,
        Attempt::Cold,
        &mut SqpTiming::default(),
        (&mut a.d, &mut a.y),
    );
    a
}

/// g'd + ½ μ‖d‖².
fn objective(qp: &Qp, d: &[f64]) -> f64 {
    d.iter()
        .zip(qp.g)
        .map(|(x, g)| g * x + 0.5 * qp.mu * x * x)
        .sum()
}

/// J d + c.
fn row_values(qp: &Qp, d: &[f64]) -> Vec<f64> {
    let mut r = qp.c.to_vec();
    for &(i, j, v) in qp.jac {
        r[i] += v * d[j];
    }
    r
}

fn amax(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
}

/// The worst KKT residual of (d, y) on the QP, each relative to its scale: a row's
/// violation to 1 + |c_i|, a bound's to 1 + |bound| (at most 2), stationarity
/// g + μd + J'y + y_up − y_lo, a wrong-signed multiplier and a multiplier times its
/// slack to 1 + ‖g‖∞.
fn kkt_residual(qp: &Qp, d: &[f64], y: &[f64]) -> f64 {
    let (n, me, m) = (qp.n(), qp.me, qp.me + qp.mi);
    let gs = 1.0 + amax(qp.g);
    let rows = row_values(qp, d);
    let mut worst = 0.0f64;
    for (i, &r) in rows.iter().enumerate() {
        let violation = if i < me { r.abs() } else { r.max(0.0) };
        worst = worst.max(violation / (1.0 + qp.c[i].abs()));
        if i >= me {
            worst = worst.max((-y[i]).max(0.0) / gs).max((y[i] * r).abs() / gs);
        }
    }
    let mut stationarity: Vec<f64> = (0..n)
        .map(|j| qp.g[j] + qp.mu * d[j] + y[m + j] - y[m + n + j])
        .collect();
    for &(i, j, v) in qp.jac {
        stationarity[j] += v * y[i];
    }
    worst = worst.max(amax(&stationarity) / gs);
    for j in 0..n {
        let scale = 1.0 + qp.lo[j].abs().max(qp.hi[j].abs()).min(1.0);
        let (up, down) = (y[m + j], y[m + n + j]);
        let violation = (qp.lo[j] - d[j]).max(d[j] - qp.hi[j]).max(0.0);
        worst = worst.max(violation / scale);
        worst = worst.max((-up).max(0.0) / gs).max((-down).max(0.0) / gs);
        worst = worst.max((up * (qp.hi[j] - d[j])).abs() / gs);
        worst = worst.max((down * (d[j] - qp.lo[j])).abs() / gs);
    }
    worst
}

/// The multipliers as unique numbers: those of the rows, and y_up − y_lo of each
/// variable (a fixed variable's two bounds share one).
fn net(qp: &Qp, y: &[f64]) -> Vec<f64> {
    let (n, m) = (qp.n(), qp.me + qp.mi);
    y[..m]
        .iter()
        .copied()
        .chain((0..n).map(|j| y[m + j] - y[m + n + j]))
        .collect()
}

/// Least margin of strict complementarity, and least singular value of the active
/// gradients (each row of unit length), below which the multipliers are not compared.
const UNIQUE_MARGIN: f64 = 1e-5;
const LICQ_MARGIN: f64 = 1e-3;

/// Whether the multipliers at (d, y) are unique: strict complementarity (each
/// inequality and bound either active with multiplier ≥ UNIQUE_MARGIN or inactive with
/// slack ≥ UNIQUE_MARGIN; active where its multiplier exceeds its slack) and LICQ (the
/// gradients of the equalities, the fixed variables and the active constraints have
/// least singular value ≥ LICQ_MARGIN once each is of unit length).
fn duals_unique(qp: &Qp, d: &[f64], y: &[f64]) -> bool {
    let (n, me, m) = (qp.n(), qp.me, qp.me + qp.mi);
    let rows = row_values(qp, d);
    let mut active: Vec<Vec<(usize, f64)>> = Vec::new();
    let mut gradient_of = vec![Vec::new(); m];
    for &(i, j, v) in qp.jac {
        gradient_of[i].push((j, v));
    }
    let clear = |slack: f64, z: f64| {
        let on = z > slack;
        (on, if on { z } else { slack } >= UNIQUE_MARGIN)
    };
    for i in 0..m {
        let (on, ok) = if i < me {
            (true, true)
        } else {
            clear(-rows[i], y[i])
        };
        if !ok {
            return false;
        }
        if on {
            active.push(std::mem::take(&mut gradient_of[i]));
        }
    }
    for j in 0..n {
        let fixed = qp.hi[j] - qp.lo[j] <= 1e-12;
        let up = clear(qp.hi[j] - d[j], y[m + j]);
        let down = clear(d[j] - qp.lo[j], y[m + n + j]);
        let clear_bounds = up.1 && down.1;
        if !(fixed || clear_bounds) {
            return false;
        }
        if fixed || up.0 || down.0 {
            active.push(vec![(j, 1.0)]);
        }
    }
    if active.is_empty() {
        return true;
    }
    if active.len() > n {
        return false;
    }
    let mut a = DMatrix::<f64>::zeros(active.len(), n);
    for (r, row) in active.iter().enumerate() {
        for &(j, v) in row {
            a[(r, j)] += v;
        }
        let norm = a.row(r).norm();
        if norm == 0.0 {
            return false;
        }
        a.row_mut(r).unscale_mut(norm);
    }
    a.singular_values().min() >= LICQ_MARGIN
}

/// Whether clarabel's Farkas multipliers z prove the QP infeasible. With the rows
/// A d + s = b (s_E = 0, s ≥ 0 elsewhere; b = (−c, hi, −lo)) and z's inequality part
/// clipped at 0, any feasible d has z'b − (A'z)'d = z's ≥ 0; so b'z < 0 and
/// ‖A'z‖₁ · max |d| < −b'z over the box leave no feasible d.
fn farkas_proves(qp: &Qp, z: &[f64]) -> bool {
    let (n, me, m) = (qp.n(), qp.me, qp.me + qp.mi);
    let z: Vec<f64> = z
        .iter()
        .enumerate()
        .map(|(i, &v)| if i < me { v } else { v.max(0.0) })
        .collect();
    let mut atz: Vec<f64> = (0..n).map(|j| z[m + j] - z[m + n + j]).collect();
    for &(i, j, v) in qp.jac {
        atz[j] += v * z[i];
    }
    let bz: f64 = (0..m).map(|i| -qp.c[i] * z[i]).sum::<f64>()
        + (0..n)
            .map(|j| qp.hi[j] * z[m + j] - qp.lo[j] * z[m + n + j])
            .sum::<f64>();
    let reach = qp
        .lo
        .iter()
        .chain(qp.hi)
        .fold(0.0f64, |a, v| a.max(v.abs()));
    let residual: f64 = atz.iter().map(|v| v.abs()).sum();
    bz < 0.0 && residual * reach < -bz
}

/// The three methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Method {
    Clarabel,
    ActiveSet,
    Riccati,
}

const METHODS: [Method; 3] = [Method::Clarabel, Method::ActiveSet, Method::Riccati];

/// Per method: what it answered, and the worst errors of its solved answers.
#[derive(Debug, Default, Clone, Copy)]
struct Record {
    solved: usize,
    infeasible: usize,
    out_of_budget: usize,
    failed: usize,
    /// Of the feasible QPs, those it did not solve.
    missed: usize,
    /// Of those solved, answered by clarabel (the interior point's set did not certify).
    by_clarabel: usize,
    /// Solved QPs whose multipliers were compared.
    duals_compared: usize,
    /// The worst errors over its solved answers, as [`compare`] measures them.
    objective: f64,
    primal: f64,
    kkt: f64,
    duals: f64,
    /// The worst point error of its answers by clarabel.
    clarabel_point: f64,
}

#[derive(Debug, Default)]
struct Tally {
    feasible: usize,
    infeasible: usize,
    /// QPs clarabel neither solved nor proved infeasible.
    undecided: usize,
    /// Feasible QPs whose multipliers are unique at the reference solution.
    unique: usize,
    records: [Record; 3],
    /// What went wrong, per QP and method.
    failures: Vec<Failure>,
}

/// What a failure broke.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Check {
    Kkt,
    Objective,
    Point,
    Multipliers,
    /// A feasible QP called infeasible.
    CalledInfeasible,
    /// An infeasible QP solved.
    SolvedInfeasible,
    /// A Farkas certificate that proves nothing.
    Certificate,
    /// clarabel neither solved a feasible QP nor proved an infeasible one.
    Verdict,
    /// The interior point's answer named another method.
    AnsweredBy,
}

/// One failure: the QP's seed, the method, the check, and what was found.
struct Failure {
    seed: u64,
    method: Method,
    check: Check,
    detail: String,
}

impl std::fmt::Debug for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let Failure {
            seed,
            method,
            check,
            detail,
        } = self;
        write!(f, "seed {seed}, {method:?}, {check:?}: {detail}")
    }
}

impl Tally {
    fn record(&mut self, m: Method) -> &mut Record {
        &mut self.records[m as usize]
    }

    /// Notes a failure of `check` unless `ok`.
    fn expect(&mut self, ok: bool, (seed, method, check): (u64, Method, Check), detail: String) {
        if !ok {
            self.failures.push(Failure {
                seed,
                method,
                check,
                detail,
            });
        }
    }
}

/// What the QP is: feasible, with the reference solution (`exact`: the known one or
/// clarabel's polished, else clarabel's own) and whether its multipliers are unique; or
/// infeasible; or neither shown.
enum Truth {
    Feasible {
        d: Vec<f64>,
        y: Vec<f64>,
        exact: bool,
        unique: bool,
    },
    Infeasible,
    Undecided,
}

fn truth(case: &Case, qp: &Qp, clarabel: &Answer) -> Truth {
    let proven = matches!(&clarabel.outcome,
        QpOutcome::Infeasible(Infeasibility::Farkas(z)) if farkas_proves(qp, z));
    let feasible = |(d, y): (Vec<f64>, Vec<f64>), exact: bool| {
        let unique = duals_unique(qp, &d, &y);
        Truth::Feasible {
            d,
            y,
            exact,
            unique,
        }
    };
    let solved = clarabel.outcome.is_solved();
    match (case.kind, &case.known) {
        (Kind::Optimum, Some(known)) => feasible(known.clone(), true),
        (Kind::Unreachable, _) => Truth::Infeasible,
        (Kind::Cost, _) | (Kind::Shifted, _) if solved => {
            match polished(qp, &clarabel.d, &clarabel.y) {
                Some(p) => feasible(p, true),
                None => feasible((clarabel.d.clone(), clarabel.y.clone()), false),
            }
        }
        (Kind::Shifted, _) if proven => Truth::Infeasible,
        (Kind::Shifted, _) => Truth::Undecided,
        // A feasible QP clarabel did not solve: the check reports it.
        _ => Truth::Undecided,
    }
}

/// How exactly the polished solution must pass the KKT tests to be the reference.
const POLISHED_TOL: f64 = 1e-12;

/// clarabel's solution polished: its active set (each inequality and bound whose
/// multiplier exceeds its slack, the equalities, the fixed variables) solved densely
/// and exactly, [μI A'; A 0] [d; λ] = [−g; b] by SVD (dependent rows: the least-norm
/// multipliers). The QP's solution when it passes the KKT tests to [`POLISHED_TOL`].
fn polished(qp: &Qp, d: &[f64], y: &[f64]) -> Option<(Vec<f64>, Vec<f64>)> {
    let (n, me, m) = (qp.n(), qp.me, qp.me + qp.mi);
    let rows = row_values(qp, d);
    let mut gradients = vec![Vec::new(); m];
    for &(i, j, v) in qp.jac {
        gradients[i].push((j, v));
    }
    // (gradient, right-hand side, where its multiplier goes: index in y, sign).
    type Active = (Vec<(usize, f64)>, f64, usize, f64);
    let mut active: Vec<Active> = Vec::new();
    for i in 0..m {
        if i < me || y[i] > -rows[i] {
            active.push((std::mem::take(&mut gradients[i]), -qp.c[i], i, 1.0));
        }
    }
    for j in 0..n {
        let fixed = qp.hi[j] - qp.lo[j] <= 1e-12;
        if fixed || y[m + j] > qp.hi[j] - d[j] {
            active.push((vec![(j, 1.0)], qp.hi[j], m + j, 1.0));
        } else if y[m + n + j] > d[j] - qp.lo[j] {
            active.push((vec![(j, 1.0)], qp.lo[j], m + n + j, -1.0));
        }
    }
    let size = n + active.len();
    let mut k = DMatrix::<f64>::zeros(size, size);
    let mut rhs = nalgebra::DVector::<f64>::zeros(size);
    for j in 0..n {
        k[(j, j)] = qp.mu;
        rhs[j] = -qp.g[j];
    }
    for (a, (gradient, b, _, _)) in active.iter().enumerate() {
        for &(j, v) in gradient {
            k[(n + a, j)] += v;
            k[(j, n + a)] += v;
        }
        rhs[n + a] = *b;
    }
    let x = k.svd(true, true).solve(&rhs, 1e-13).ok()?;
    let dp: Vec<f64> = x.iter().take(n).copied().collect();
    let mut yp = vec![0.0; m + 2 * n];
    for (a, &(_, _, at, sign)) in active.iter().enumerate() {
        let v = sign * x[n + a];
        // A fixed variable's one row carries the net multiplier of its two bounds.
        if at >= m && at < m + n && qp.hi[at - m] - qp.lo[at - m] <= 1e-12 && v < 0.0 {
            yp[at + n] = -v;
        } else {
            yp[at] = v;
        }
    }
    (kkt_residual(qp, &dp, &yp) <= POLISHED_TOL).then_some((dp, yp))
}

/// How far from the solution (d*, y*) a point d with multipliers y can lie, given its
/// residuals and the cost's strong convexity μ: with r the stationarity residual, p a
/// constraint's value at d (row or bound, ≤ 0 when met) and q at d*,
/// μ‖d − d*‖² ≤ ‖r‖‖d − d*‖ + C, C = Σ |y p| + Σ y* max(p, 0) + Σ max(−y, 0) |q| (and
/// for the equalities Σ (|y| + |y*|) |p|); so ‖d − d*‖ ≤ ‖r‖/μ + √(C/μ).
fn distance_bound(qp: &Qp, (d, y): (&[f64], &[f64]), (ds, ys): (&[f64], &[f64])) -> f64 {
    let (n, me, m) = (qp.n(), qp.me, qp.me + qp.mi);
    let (rows, rows_s) = (row_values(qp, d), row_values(qp, ds));
    let mut r: Vec<f64> = (0..n)
        .map(|j| qp.g[j] + qp.mu * d[j] + y[m + j] - y[m + n + j])
        .collect();
    for &(i, j, v) in qp.jac {
        r[j] += v * y[i];
    }
    let norm = r.iter().map(|v| v * v).sum::<f64>().sqrt();
    let term =
        |y: f64, ys: f64, p: f64, q: f64| (y * p).abs() + ys * p.max(0.0) + (-y).max(0.0) * q.abs();
    let mut c = 0.0;
    for i in 0..m {
        c += if i < me {
            (y[i].abs() + ys[i].abs()) * rows[i].abs()
        } else {
            term(y[i], ys[i], rows[i], rows_s[i])
        };
    }
    for j in 0..n {
        c += term(y[m + j], ys[m + j], d[j] - qp.hi[j], ds[j] - qp.hi[j]);
        c += term(
            y[m + n + j],
            ys[m + n + j],
            qp.lo[j] - d[j],
            qp.lo[j] - ds[j],
        );
    }
    norm / qp.mu + (c / qp.mu).sqrt()
}

/// Solves the case by the three methods and checks each answer against the truth.
fn check(case: &Case, tally: &mut Tally) {
    let qp = case.qp();
    let seed = case.seed;
    let pattern: Vec<(usize, usize)> = case.jac.iter().map(|&(r, c, _)| (r, c)).collect();
    let fits = StagedQp::new(case.layout.clone(), qp.n(), qp.me, qp.mi, &pattern).is_some();
    assert!(
        fits,
        "seed {seed}: the generator's stages do not fit the stage form"
    );
    let clarabel = by_clarabel(&qp);
    let answers = [clarabel, by_active_set(&qp), by_riccati(&qp, &case.layout)];
    let truth = truth(case, &qp, &answers[0]);
    match truth {
        Truth::Feasible { unique, .. } => {
            tally.feasible += 1;
            tally.unique += usize::from(unique);
        }
        Truth::Infeasible => tally.infeasible += 1,
        Truth::Undecided => tally.undecided += 1,
    }
    let what = format!(
        "{:?}{}, mu {:e}, unique multipliers {}",
        case.kind,
        if case.degenerate { ", degenerate" } else { "" },
        case.mu,
        matches!(truth, Truth::Feasible { unique: true, .. })
    );
    for (method, a) in METHODS.into_iter().zip(&answers) {
        let rec = tally.record(method);
        match &a.outcome {
            QpOutcome::Solved(k) => {
                rec.solved += 1;
                rec.by_clarabel += usize::from(k.by == QpMethod::Clarabel);
            }
            QpOutcome::Infeasible(_) => rec.infeasible += 1,
            QpOutcome::OutOfBudget => rec.out_of_budget += 1,
            QpOutcome::Failed(_) => rec.failed += 1,
        }
        let detail = |d: String| format!("{what}: {d}");
        match &truth {
            Truth::Feasible { .. } if a.outcome.is_solved() => {
                for (check, value, allowed) in compare(&qp, a, &truth, rec) {
                    let d = format!("{value:e} (allowed {allowed:e})");
                    tally.expect(false, (seed, method, check), detail(d));
                }
            }
            Truth::Feasible { .. } => {
                rec.missed += 1;
                let d = format!("{:?}", a.outcome);
                let called = a.outcome.is_infeasible();
                tally.expect(!called, (seed, method, Check::CalledInfeasible), detail(d));
            }
            Truth::Infeasible => {
                let d = format!("{:?}", a.outcome);
                let solved = a.outcome.is_solved();
                tally.expect(!solved, (seed, method, Check::SolvedInfeasible), detail(d));
                if let QpOutcome::Infeasible(Infeasibility::Farkas(z)) = &a.outcome {
                    let ok = farkas_proves(&qp, z);
                    let d = String::from("a Farkas certificate that proves nothing");
                    tally.expect(ok, (seed, method, Check::Certificate), detail(d));
                }
            }
            Truth::Undecided => {}
        }
    }
    // Undecided: a QP feasible by construction that clarabel did not solve, or one it
    // neither solved nor proved infeasible.
    let clarabel_ok = match truth {
        Truth::Feasible { .. } => answers[0].outcome.is_solved(),
        Truth::Infeasible => answers[0].outcome.is_infeasible(),
        Truth::Undecided => false,
    };
    let d = format!("{what}: {:?}", answers[0].outcome);
    tally.expect(clarabel_ok, (seed, Method::Clarabel, Check::Verdict), d);
    if let QpOutcome::Solved(k) = &answers[2].outcome {
        let by = matches!(k.by, QpMethod::Riccati | QpMethod::Clarabel);
        let d = format!("answered by {:?}", k.by);
        tally.expect(by, (seed, Method::Riccati, Check::AnsweredBy), d);
    }
}

/// A solved answer against the truth; what exceeds [`TOL`]. Every answer: the
/// objective (relative to 1 + |f|) and the KKT residuals. An exact method's answer
/// (the active-set method's, the interior point's certified set): the point (relative
/// to 1 + ‖d‖∞) and, where unique, the net multipliers (to 1 + ‖y‖∞), against an exact
/// reference. clarabel's point, an interior point's stopped at its tolerance, lies
/// within what its residuals allow ([`distance_bound`]) of the exact solution; so does
/// clarabel's unpolished reference from an exact method's point.
fn compare(qp: &Qp, a: &Answer, truth: &Truth, rec: &mut Record) -> Vec<(Check, f64, f64)> {
    let Truth::Feasible {
        d,
        y,
        exact,
        unique,
    } = truth
    else {
        return Vec::new();
    };
    let by_clarabel = matches!(a.outcome, QpOutcome::Solved(k) if k.by == QpMethod::Clarabel);
    let f = objective(qp, d);
    let objective_error = (objective(qp, &a.d) - f).abs() / (1.0 + f.abs());
    let primal_error = max_diff(&a.d, d) / (1.0 + amax(d));
    let kkt = kkt_residual(qp, &a.d, &a.y);
    rec.objective = rec.objective.max(objective_error);
    rec.kkt = rec.kkt.max(kkt);
    let mut errors = Vec::new();
    let mut over = |check: Check, v: f64, tol: f64| {
        if v > tol {
            errors.push((check, v, tol));
        }
    };
    over(Check::Kkt, kkt, TOL);
    over(Check::Objective, objective_error, TOL);
    let allowed = match (by_clarabel, *exact) {
        (false, true) => TOL,
        (true, true) => TOL + distance_bound(qp, (&a.d, &a.y), (d, y)) / (1.0 + amax(d)),
        (false, false) => TOL + distance_bound(qp, (d, y), (&a.d, &a.y)) / (1.0 + amax(d)),
        (true, false) => f64::INFINITY,
    };
    if by_clarabel {
        rec.clarabel_point = rec.clarabel_point.max(primal_error);
    } else {
        rec.primal = rec.primal.max(primal_error);
    }
    over(Check::Point, primal_error, allowed);
    if *unique && *exact {
        let reference = net(qp, y);
        let dual_error = max_diff(&net(qp, &a.y), &reference) / (1.0 + amax(&reference));
        rec.duals_compared += 1;
        rec.duals = rec.duals.max(dual_error);
        if !by_clarabel {
            over(Check::Multipliers, dual_error, TOL);
        }
    }
    errors
}

/// Seeds of mended findings past the default count, run every time so that the fixes
/// stay: wrong infeasibility verdicts (536, 816, 1721); points off at μ = 1e-6 where
/// refinement converged slowly (836, 903; 88 is within the default count) and on
/// nearly dependent working sets (872; 93 is within the default count); a
/// complementarity product beyond the tolerance certified (1601).
const MENDED: &[u64] = &[536, 816, 836, 872, 903, 1601, 1721];

fn cases() -> u64 {
    std::env::var("KERS_QP_JOINT_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(300)
}

/// The three methods on random stage-structured QPs: every answer that says solved has
/// KKT residuals within 1e-8 and is the reference solution to 1e-8 (objective; point
/// and multipliers as [`compare`] says); none solves an infeasible QP or calls a
/// feasible one infeasible; clarabel solves every feasible QP and proves every
/// infeasible one (its Farkas certificate checked); the active-set method and the
/// interior point each answer most QPs (floors, so that the test cannot pass by
/// answering nothing). Failures listed in [`FINDINGS`] are printed, not failed.
#[test]
fn the_three_methods_agree_on_random_stage_structured_qps() {
    let count = cases();
    let mut tally = Tally::default();
    let mended = MENDED.iter().copied().filter(|&s| s >= count);
    for seed in (0..count).chain(mended) {
        check(&Case::new(seed), &mut tally);
    }
    eprintln!("{:#?}", tally.records);
    eprintln!(
        "{count} QPs: feasible {}, unique multipliers {}, infeasible {}, undecided {}",
        tally.feasible, tally.unique, tally.infeasible, tally.undecided
    );
    let key = |f: &Failure| (f.seed, f.method, f.check);
    let (listed, new): (Vec<&Failure>, Vec<&Failure>) = tally
        .failures
        .iter()
        .partition(|f| FINDINGS.contains(&key(f)));
    for f in &listed {
        eprintln!("finding: {f:?}");
    }
    let mended: Vec<_> = FINDINGS
        .iter()
        .filter(|&&(seed, ..)| seed < count)
        .filter(|&&k| !tally.failures.iter().any(|f| key(f) == k))
        .collect();
    assert!(new.is_empty(), "{} failures: {new:#?}", new.len());
    assert!(
        mended.is_empty(),
        "listed findings that no longer fail (strike them off): {mended:?}"
    );
    let [_, active, riccati] = tally.records;
    let feasible = tally.feasible;
    assert!(
        active.solved * 100 >= feasible * 97,
        "the active-set method solved {} of {feasible}",
        active.solved
    );
    let by_riccati = riccati.solved - riccati.by_clarabel;
    assert!(
        by_riccati * 10 >= feasible * 9,
        "the interior point answered {by_riccati} of {feasible}"
    );
    assert!(
        active.infeasible * 10 >= tally.infeasible * 7,
        "the active-set method proved {} of {} infeasible",
        active.infeasible,
        tally.infeasible
    );
    assert!(
        tally.infeasible * 10 >= count as usize,
        "only {} infeasible QPs",
        tally.infeasible
    );
    assert!(
        tally.unique * 20 >= feasible,
        "multipliers unique on only {} of {feasible}",
        tally.unique
    );
}

/// What the methods get wrong, found by this test, by seed (below 2 000): each listed
/// failure is printed and does not fail the test, an unlisted one does, and so does a
/// listed one that no longer fails (the method was mended: strike it off). None at
/// 2 000 QPs.
const FINDINGS: &[(u64, Method, Check)] = &[];
