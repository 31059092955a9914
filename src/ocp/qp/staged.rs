//! The SQP's plain QP in stage form, for the Riccati interior point of `riccati` (a
//! recursion over the shooting intervals in fixed-size kernels, linear in their number,
//! where clarabel's sparse LDL is not), at the sizes [`NU`], [`NX`], [`NG`] and with the
//! diagonal stage Hessian μI that the SQP's QPs have.
//!
//! The NLP names which of its variables make up each stage ([`StageLayout`]); the map is
//! read off the Jacobian's pattern once per workspace (`StagedQp::new`):
//! - a state of stage k + 1 that stage k also holds (a phase duration, the node force
//!   F_{k+1} that is stage k's control) is carried by an identity row of the dynamics;
//! - every other state of stage k + 1 is defined by the one equality row (a continuity
//!   or junction row of docs/model.md §7) that holds it and otherwise only variables of
//!   stage k (at least one: a row of that state alone, the flywheel target, is a
//!   general row): that row is the stage's dynamics;
//! - every other row is a general row of the first stage that holds all its variables.
//!
//! A layout that does not fit this shape (the clutch-open phase 3, which has no stages)
//! has no map, and its QPs stay with clarabel. (The power cap at an interval's end node
//! spans two stages unless the next stage carries the interval's T_kw, which the
//! transcription's layout does when the cap is set.)
//!
//! The interior point's solution is used for its active set only: the active-set
//! prediction then solves the QP on that set and certifies it by the full QP's KKT
//! tests, so that what the SQP receives is exact, in its own row order, or nothing.

use super::problem::Qp;
use super::riccati::{Complementarity, End, FixedIpm, FixedStage, Settings, Tolerances};
use super::stages::{StageLayout, StageVars};

/// Controls per stage at most.
const NU: usize = 1;
/// States per stage at most: the transcription's stages have five (w_w, w_f, Q, F_k and
/// T1 while slipping; w_w, w_f, T1, T2 and, under a power cap, the carried T_kw while
/// locked). Six cost the cold solve 0.2 ms (results/performance.md).
const NX: usize = 5;
/// General rows per stage at most: four with every limit of docs/model.md §5 set (a locked
/// stage under a power cap: the CVT's two ratio bounds and the cap at both ends of an
/// interval); a stage with more has no stage form, and its QPs stay with clarabel.
/// Five cost 2–3 % of a cold solve (results/performance.md).
const NG: usize = 4;
/// Stage variables w = [u; x].
const NW: usize = NU + NX;
/// Rows per stage: the NW simple bounds, then the general rows.
const NR: usize = NW + NG;

type Stage = FixedStage<NU, NX, NG, NW, NR>;
type Ipm = FixedIpm<NU, NX, NG, NW, NR>;

/// How the interior point runs on the SQP's QPs: it aims at [`IPM_TOL`]; 40 iterations
/// at most; the cold start's least slack 0.1 (a floor of 1 started the SQP's
/// trust-region sides, radius 0.175 scaled, infeasible and cost 3 of 11 iterations;
/// results/performance.md); complementarity per side on the slacks (the active-set
/// method certifies what the SQP receives).
const IPM_SETTINGS: Settings = Settings {
    aim: Tolerances {
        stationarity: IPM_TOL,
        feasibility: IPM_TOL,
        complementarity: IPM_TOL,
    },
    max_iterations: 40,
    regularization: 1e-12,
    step_fraction: 0.995,
    slack_floor: 0.1,
    complementarity: Complementarity::PerSide,
};

/// A variable's place in its stage's w = [u; x].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    U(usize),
    X(usize),
}

/// How a state of stage k + 1 is determined from stage k.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Next {
    /// The same variable in stage k.
    Copy(Slot),
    /// By the equality row `row`.
    Row(usize),
}

/// Where one Jacobian entry goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Dest {
    /// The coefficient of the state a dynamics row defines (stage k + 1, component c).
    Defined { k: usize, c: usize },
    /// A coefficient of a dynamics row on a variable of stage k.
    Dynamics { k: usize, c: usize, slot: Slot },
    /// A coefficient of general row `g` of stage k.
    General { k: usize, g: usize, slot: Slot },
}

/// The map and the solver: built once per QP structure.
pub(super) struct StagedQp {
    n: usize,
    me: usize,
    stages: Vec<StageVars>,
    /// Per variable: its home stage and slot.
    home: Vec<(usize, Slot)>,
    /// Per stage k < N: how each state of stage k + 1 is found.
    next: Vec<Vec<Next>>,
    /// Per stage: its general rows (constraint row indices).
    general: Vec<Vec<usize>>,
    /// Per constraint row: (stage, index) of its general row, if it is one.
    row_general: Vec<Option<(usize, usize)>>,
    /// Per constraint row: (stage k, component of x_{k+1}) of the dynamics it is.
    row_dynamics: Vec<Option<(usize, usize)>>,
    /// Per Jacobian entry, in the NLP's fixed order.
    dest: Vec<Dest>,
    /// The stage data, refilled for each QP.
    data: Vec<Stage>,
    /// Per stage k < N: the coefficient of each state of stage k + 1 in its defining
    /// row.
    defined: Vec<[f64; NX]>,
    ipm: Ipm,
    /// The last solution's slacks and multipliers in clarabel's row layout.
    s: Vec<f64>,
    z: Vec<f64>,
    /// Runs in a row, since the last [`StagedQp::reset`], that gave no certified
    /// solution (the stages did not fit, the interior point failed, or its set did not
    /// certify).
    misses: usize,
}

fn slot_in(st: &StageVars, j: usize) -> Option<Slot> {
    if let Some(i) = st.u.iter().position(|&v| v == j) {
        return Some(Slot::U(i));
    }
    st.x.iter().position(|&v| v == j).map(Slot::X)
}

/// Lists of items per key in one flat array (a row's variables, a variable's rows):
/// a `Vec` per row and per variable cost about 40 µs of a 2 ms cold solve.
struct Incidence {
    start: Vec<usize>,
    items: Vec<usize>,
}

impl Incidence {
    fn of(&self, k: usize) -> &[usize] {
        &self.items[self.start[k]..self.start[k + 1]]
    }

    fn keys(&self) -> usize {
        self.start.len() - 1
    }

    /// The `(key, item)` pairs grouped by key, each pair once, in first-seen order.
    fn new(
        keys: usize,
        item_count: usize,
        pairs: impl Iterator<Item = (usize, usize)> + Clone,
    ) -> Self {
        let mut start = vec![0usize; keys + 1];
        for (k, _) in pairs.clone() {
            start[k + 1] += 1;
        }
        for k in 0..keys {
            start[k + 1] += start[k];
        }
        let mut fill = start.clone();
        let mut flat = vec![0usize; start[keys]];
        for (k, j) in pairs {
            flat[fill[k]] = j;
            fill[k] += 1;
        }
        // Each item once per key, in first-seen order: `seen[j] == k` once j is kept
        // under key k.
        let mut seen = vec![usize::MAX; item_count];
        let mut out = Vec::with_capacity(flat.len());
        let mut packed = vec![0usize; keys + 1];
        for k in 0..keys {
            for &j in &flat[start[k]..start[k + 1]] {
                if seen[j] != k {
                    seen[j] = k;
                    out.push(j);
                }
            }
            packed[k + 1] = out.len();
        }
        Incidence {
            start: packed,
            items: out,
        }
    }

    /// The transposed incidence: per item, its keys in ascending order.
    fn transposed(&self, item_count: usize) -> Incidence {
        let pairs = (0..self.keys()).flat_map(|k| self.of(k).iter().map(move |&j| (j, k)));
        Incidence::new(item_count, self.keys(), pairs)
    }
}

/// The variables of each row, from the Jacobian's pattern.
fn row_vars(m: usize, n: usize, pattern: &[(usize, usize)]) -> Incidence {
    Incidence::new(m, n, pattern.iter().copied())
}

impl StagedQp {
    /// The map of an NLP with `n` variables, `me` equality and `mi` inequality rows and
    /// this Jacobian pattern onto `layout`; None when the layout does not fit.
    pub(super) fn new(
        layout: StageLayout,
        n: usize,
        me: usize,
        mi: usize,
        pattern: &[(usize, usize)],
    ) -> Option<StagedQp> {
        let stages = layout.stages;
        let count = stages.len();
        let fits = |st: &StageVars| st.u.len() <= NU && st.x.len() <= NX;
        if !stages.iter().all(fits) {
            return None;
        }
        let home = homes(&stages, n)?;
        let vars = row_vars(me + mi, n, pattern);
        let mut used = vec![false; me + mi];
        let next = dynamics_rows(&stages, &home, &vars, me, &mut used)?;
        let (general, row_general) = general_rows(&stages, &home, &vars, &used)?;
        if general.iter().any(|g| g.len() > NG) {
            return None;
        }
        let mut row_dynamics = vec![None; me + mi];
        for (k, nk) in next.iter().enumerate() {
            for (c, how) in nk.iter().enumerate() {
                if let Next::Row(r) = *how {
                    row_dynamics[r] = Some((k, c));
                }
            }
        }
        let mut s = StagedQp {
            n,
            me,
            stages,
            home,
            next,
            general,
            row_general,
            row_dynamics,
            dest: Vec::with_capacity(pattern.len()),
            data: vec![Stage::empty(); count],
            defined: vec![[0.0; NX]; count],
            ipm: Ipm::new(count, IPM_SETTINGS),
            s: vec![0.0; me + mi + 2 * n],
            z: vec![0.0; me + mi + 2 * n],
            misses: 0,
        };
        s.dest = pattern
            .iter()
            .map(|&(r, j)| s.destination(r, j))
            .collect::<Option<Vec<_>>>()?;
        Some(s)
    }

    fn destination(&self, r: usize, j: usize) -> Option<Dest> {
        if let Some((k, g)) = self.row_general[r] {
            return Some(Dest::General {
                k,
                g,
                slot: slot_in(&self.stages[k], j)?,
            });
        }
        let (k, c) = self.row_dynamics[r]?;
        if self.stages[k + 1].x[c] == j {
            return Some(Dest::Defined { k, c });
        }
        let slot = slot_in(&self.stages[k], j)?;
        Some(Dest::Dynamics { k, c, slot })
    }
}

/// The interior point's tolerance: its solution only names the active set, which the
/// prediction then solves exactly and certifies.
const IPM_TOL: f64 = 1e-7;

/// Runs in a row without a certified solution before an SQP run stops trying: on
/// min-dissipation-discharge the interior point converges but its set misses the
/// degenerate bounds of a lock-up at the deadline (a force on F_N,max with a zero
/// multiplier) more often than the repairs can add them, and clarabel solves those QPs.
const MISSES_BEFORE_REST: usize = 2;

/// The tolerances at which the interior point's active set is tried, in turn, on one
/// run: a set may show before IPM_TOL (min-time-charge j = 3: the first QP's at 1e-5,
/// iteration 11 of 12; 1e-4 did not certify), and a set that does not certify costs a
/// refactorisation and its repairs.
pub(super) const ACTIVE_SET_TOLERANCES: [f64; 2] = [1e-5, IPM_TOL];

/// Each variable's first stage and slot; None when a variable is in no stage, or leaves
/// its stages and comes back.
fn homes(stages: &[StageVars], n: usize) -> Option<Vec<(usize, Slot)>> {
    let mut home: Vec<Option<(usize, Slot)>> = vec![None; n];
    let mut last = vec![usize::MAX; n];
    for (k, st) in stages.iter().enumerate() {
        for &j in st.u.iter().chain(&st.x) {
            if j >= n {
                return None;
            }
            if home[j].is_none() {
                home[j] = Some((k, slot_in(st, j)?));
            } else if last[j] + 1 != k {
                return None;
            }
            last[j] = k;
        }
    }
    home.into_iter().collect()
}

/// For each stage k < N, how each state of stage k + 1 is found; marks the rows used.
fn dynamics_rows(
    stages: &[StageVars],
    home: &[(usize, Slot)],
    vars: &Incidence,
    me: usize,
    used: &mut [bool],
) -> Option<Vec<Vec<Next>>> {
    let rows_of = vars.transposed(home.len());
    let mut next = Vec::with_capacity(stages.len().saturating_sub(1));
    for k in 0..stages.len().saturating_sub(1) {
        let (now, then) = (&stages[k], &stages[k + 1]);
        let mut nk = Vec::with_capacity(then.x.len());
        for &j in &then.x {
            if let Some(slot) = slot_in(now, j) {
                nk.push(Next::Copy(slot));
                continue;
            }
            if home[j].0 != k + 1 {
                return None;
            }
            let mut defining = rows_of
                .of(j)
                .iter()
                .copied()
                .filter(|&r| r < me && !used[r])
                .filter(|&r| vars.of(r).len() > 1)
                .filter(|&r| {
                    vars.of(r)
                        .iter()
                        .all(|&v| v == j || slot_in(now, v).is_some())
                });
            let (Some(r), None) = (defining.next(), defining.next()) else {
                return None;
            };
            used[r] = true;
            nk.push(Next::Row(r));
        }
        next.push(nk);
    }
    Some(next)
}

/// Per stage its general rows, and per row its (stage, index); None when a row's
/// variables lie in no single stage.
#[allow(clippy::type_complexity)]
fn general_rows(
    stages: &[StageVars],
    home: &[(usize, Slot)],
    vars: &Incidence,
    used: &[bool],
) -> Option<(Vec<Vec<usize>>, Vec<Option<(usize, usize)>>)> {
    let mut general = vec![Vec::new(); stages.len()];
    let mut row_general = vec![None; vars.keys()];
    for r in 0..vars.keys() {
        let vs = vars.of(r);
        if used[r] {
            continue;
        }
        // No stage before the latest home of its variables holds them all.
        let first = vs.iter().map(|&j| home[j].0).max().unwrap_or(0);
        let k = (first..stages.len())
            .find(|&k| vs.iter().all(|&j| slot_in(&stages[k], j).is_some()))?;
        row_general[r] = Some((k, general[k].len()));
        general[k].push(r);
    }
    Some((general, row_general))
}

impl StagedQp {
    /// Whether the structured QP is still worth a try in this SQP run: not after
    /// [`MISSES_BEFORE_REST`] runs in a row that gave no certified solution.
    pub(super) fn worth_trying(&self) -> bool {
        self.misses < MISSES_BEFORE_REST
    }

    /// Counts a run that certified (`ok`) or did not.
    pub(super) fn record(&mut self, ok: bool) {
        self.misses = if ok { 0 } else { self.misses + 1 };
    }

    /// A new SQP run (`Sqp::init`; an MPC sample's iteration is one): worth a try again.
    pub(super) fn reset(&mut self) {
        self.misses = 0;
    }

    /// Fills the stages and starts the interior point on them; [`Self::advance`] then
    /// runs it, and on success keeps, in clarabel's row layout (eq | ineq | d <= hi |
    /// -d <= -lo), the step's slacks and multipliers for
    /// `ActiveSetQp::learn`. False when the stages do not fit.
    pub(super) fn begin(&mut self, qp: &Qp) -> bool {
        self.fill(qp) && self.ipm.start(&self.data)
    }

    /// Continues the interior point until its residuals are within `tol` and reads its
    /// point into clarabel's row layout; false when it failed.
    pub(super) fn advance(&mut self, qp: &Qp, tol: f64) -> bool {
        if self.ipm.advance(&self.data, &Tolerances::all(tol)) != End::Converged {
            return false;
        }
        self.read(qp);
        true
    }

    /// The last solve's slacks and multipliers in clarabel's row layout.
    pub(super) fn slacks_and_multipliers(&self) -> (&[f64], &[f64]) {
        (&self.s, &self.z)
    }

    /// Writes the QP into the stage data: cost, bounds and general rows' sides where a
    /// variable is at home; the Jacobian's entries into the dynamics and general rows;
    /// the dynamics rows divided by the coefficient of the state they define; the copies.
    fn fill(&mut self, qp: &Qp) -> bool {
        for (k, (d, st)) in self.data.iter_mut().zip(&self.stages).enumerate() {
            *d = Stage::empty();
            let slots = st.u.iter().enumerate().map(|(i, &j)| (j, Slot::U(i)));
            let slots = slots.chain(st.x.iter().enumerate().map(|(i, &j)| (j, Slot::X(i))));
            for (j, slot) in slots {
                let i = index(slot);
                let home = self.home[j] == (k, slot);
                d.h[(i, i)] = if home { qp.mu } else { 0.0 };
                if home {
                    d.g[i] = qp.g[j];
                    d.lo[i] = qp.lo[j];
                    d.hi[i] = qp.hi[j];
                }
            }
            for (gi, &r) in self.general[k].iter().enumerate() {
                d.hi[NW + gi] = -qp.c[r];
                if r < self.me {
                    d.lo[NW + gi] = -qp.c[r];
                }
            }
        }
        self.defined.iter_mut().for_each(|v| *v = [0.0; NX]);
        for (&(r, _, v), dest) in qp.jac.iter().zip(&self.dest) {
            match *dest {
                Dest::Defined { k, c } => {
                    self.defined[k][c] += v;
                    self.data[k].b[c] = -qp.c[r];
                }
                Dest::Dynamics { k, c, slot } => self.data[k].ba[(c, index(slot))] -= v,
                Dest::General { k, g, slot } => self.data[k].gr[(g, index(slot))] += v,
            }
        }
        for (k, next) in self.next.iter().enumerate() {
            let d = &mut self.data[k];
            for (c, how) in next.iter().enumerate() {
                match *how {
                    Next::Copy(slot) => d.ba[(c, index(slot))] = 1.0,
                    Next::Row(_) => {
                        let a = self.defined[k][c];
                        if a == 0.0 || !a.is_finite() {
                            return false;
                        }
                        d.ba.row_mut(c).unscale_mut(a);
                        d.b[c] /= a;
                    }
                }
            }
        }
        true
    }

    /// The solution's slacks and multipliers in clarabel's layout.
    fn read(&mut self, qp: &Qp) {
        let (mut s, mut z) = (std::mem::take(&mut self.s), std::mem::take(&mut self.z));
        let (n, me) = (self.n, self.me);
        let m = self.row_general.len();
        let value = |j: usize| {
            let (k, slot) = self.home[j];
            let i = index(slot);
            (self.ipm.w(k)[i], self.ipm.lambda(k, i))
        };
        // The inequality rows' slacks -(J d + c).
        s[me..m].fill(0.0);
        for &(r, j, v) in qp.jac {
            if r >= me {
                s[r] -= v * value(j).0;
            }
        }
        for r in me..m {
            let lam = self.row_general[r].map_or(0.0, |(k, g)| self.ipm.lambda(k, NW + g));
            s[r] = (s[r] - qp.c[r]).max(0.0);
            z[r] = (-lam).max(0.0);
        }
        for j in 0..n {
            let (d, lam) = value(j);
            s[m + j] = (qp.hi[j] - d).max(0.0);
            z[m + j] = (-lam).max(0.0);
            s[m + n + j] = (d - qp.lo[j]).max(0.0);
            z[m + n + j] = lam.max(0.0);
        }
        (self.s, self.z) = (s, z);
    }
}

/// A slot's index in w = [u; x].
fn index(slot: Slot) -> usize {
    match slot {
        Slot::U(i) => i,
        Slot::X(i) => NU + i,
    }
}
