//! The SQP's plain QP in stage form, for the structured interior point of
//! [`super::ocpqp`] (a Riccati recursion over the shooting intervals, linear in their
//! number, where clarabel's sparse LDL is not).
//!
//! The NLP names which of its variables make up each stage ([`StageLayout`]); the map is
//! read off the Jacobian's pattern once per workspace ([`StagedQp::new`]):
//! - a state of stage k + 1 that stage k also holds (a phase duration, the node force
//!   F_{k+1} that is stage k's control) is carried by an identity row of the dynamics;
//! - every other state of stage k + 1 is defined by the one equality row (a continuity
//!   or junction row of MODEL.md §7) that holds it and otherwise only variables of
//!   stage k (at least one: a row of that state alone, the flywheel target, is a
//!   general row): that row is the stage's dynamics;
//! - every other row is a general row of the first stage that holds all its variables.
//!
//! A layout that does not fit this shape (a power-cap row spanning two stages, the
//! clutch-open phase 3) has no map, and its QPs stay with clarabel.
//!
//! The interior point's solution is used for its active set only: the active-set
//! prediction then solves the QP on that set and certifies it by the full QP's KKT
//! tests, so that what the SQP receives is exact, in its own row order, or nothing.

use nalgebra::{DMatrix, DVector};

use super::ocpqp::{IpmSettings, OcpQp, RiccatiIpm, Stage, Status};

/// The variables of one stage: its states x_k and controls u_k, as indices of the
/// decision vector.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StageVars {
    /// States, in the order the stage keeps them.
    pub x: Vec<usize>,
    /// Controls (none on the last stage, or where a phase ends).
    pub u: Vec<usize>,
}

/// Which decision variables make up each stage of a multiple-shooting NLP, in stage
/// order. A variable may belong to several consecutive stages (a global parameter such
/// as a phase duration); its first stage is its home, where its cost and bounds go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StageLayout {
    /// The stages 0..=N.
    pub stages: Vec<StageVars>,
}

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
    ipm: Option<RiccatiIpm>,
    settings: IpmSettings,
}

fn slot_in(st: &StageVars, j: usize) -> Option<Slot> {
    if let Some(i) = st.u.iter().position(|&v| v == j) {
        return Some(Slot::U(i));
    }
    st.x.iter().position(|&v| v == j).map(Slot::X)
}

/// The variables of each row, from the Jacobian's pattern.
fn row_vars(m: usize, pattern: &[(usize, usize)]) -> Vec<Vec<usize>> {
    let mut vars = vec![Vec::new(); m];
    for &(r, j) in pattern {
        if !vars[r].contains(&j) {
            vars[r].push(j);
        }
    }
    vars
}

impl StagedQp {
    /// The map of an NLP with `n` variables, `me` equality and `mi` inequality rows and
    /// this Jacobian pattern onto `layout`; None when the layout does not fit.
    pub(super) fn new(
        layout: &StageLayout,
        n: usize,
        me: usize,
        mi: usize,
        pattern: &[(usize, usize)],
    ) -> Option<StagedQp> {
        let stages = layout.stages.clone();
        let home = homes(&stages, n)?;
        let vars = row_vars(me + mi, pattern);
        let mut used = vec![false; me + mi];
        let next = dynamics_rows(&stages, &home, &vars, me, &mut used)?;
        let (general, row_general) = general_rows(&stages, &vars, &used)?;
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
            ipm: None,
            settings: IpmSettings::default()
                .with_fallback(false)
                .with_tolerance(IPM_TOL)
                .ok()?,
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
    vars: &[Vec<usize>],
    me: usize,
    used: &mut [bool],
) -> Option<Vec<Vec<Next>>> {
    let mut rows_of = vec![Vec::new(); home.len()];
    for (r, vs) in vars.iter().enumerate() {
        for &j in vs {
            rows_of[j].push(r);
        }
    }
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
            let defining: Vec<usize> = rows_of[j]
                .iter()
                .copied()
                .filter(|&r| r < me && !used[r])
                .filter(|&r| vars[r].len() > 1)
                .filter(|&r| vars[r].iter().all(|&v| v == j || slot_in(now, v).is_some()))
                .collect();
            let [r] = defining[..] else {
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
    vars: &[Vec<usize>],
    used: &[bool],
) -> Option<(Vec<Vec<usize>>, Vec<Option<(usize, usize)>>)> {
    let mut general = vec![Vec::new(); stages.len()];
    let mut row_general = vec![None; vars.len()];
    for (r, vs) in vars.iter().enumerate() {
        if used[r] {
            continue;
        }
        let k = stages
            .iter()
            .position(|st| vs.iter().all(|&j| slot_in(st, j).is_some()))?;
        row_general[r] = Some((k, general[k].len()));
        general[k].push(r);
    }
    Some((general, row_general))
}

/// The values of one QP: min g'd + ½ μ‖d‖² s.t. J_E d = -c_E, J_I d <= -c_I,
/// lo <= d <= hi.
pub(super) struct QpValues<'a> {
    pub jac: &'a [(usize, usize, f64)],
    pub g: &'a [f64],
    pub mu: f64,
    pub c: &'a [f64],
    pub lo: &'a [f64],
    pub hi: &'a [f64],
}

/// One stage's matrices while they are filled.
struct Parts {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    b_off: DVector<f64>,
    defined: Vec<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
}

impl StagedQp {
    /// Solves the QP by the structured interior point; on success writes, in clarabel's
    /// row layout (eq | ineq | d <= hi | -d <= -lo), the step's slacks `s` and the
    /// multipliers `z` for [`super::active_set::ActiveSetQp::learn`]. False when the
    /// method does not finish (the caller asks clarabel).
    pub(super) fn solve(&mut self, qp: &QpValues, s: &mut [f64], z: &mut [f64]) -> bool {
        let Some(ocp) = self.build(qp) else {
            return false;
        };
        let ipm = self
            .ipm
            .get_or_insert_with(|| RiccatiIpm::new(&ocp, self.settings));
        if !matches!(ipm.solve(&ocp), Ok(Status::Solved)) {
            return false;
        }
        self.read(qp, s, z);
        true
    }

    fn build(&self, qp: &QpValues) -> Option<OcpQp> {
        let mut parts: Vec<Parts> = self
            .stages
            .iter()
            .enumerate()
            .map(|(k, st)| {
                let nn = self.stages.get(k + 1).map_or(0, |t| t.x.len());
                let ng = self.general[k].len();
                Parts {
                    a: DMatrix::zeros(nn, st.x.len()),
                    b: DMatrix::zeros(nn, st.u.len()),
                    b_off: DVector::zeros(nn),
                    defined: vec![0.0; nn],
                    c: DMatrix::zeros(ng, st.x.len()),
                    d: DMatrix::zeros(ng, st.u.len()),
                }
            })
            .collect();
        for (&(r, _, v), dest) in qp.jac.iter().zip(&self.dest) {
            match *dest {
                Dest::Defined { k, c } => {
                    parts[k].defined[c] += v;
                    parts[k].b_off[c] = -qp.c[r];
                }
                Dest::Dynamics { k, c, slot } => match slot {
                    Slot::U(i) => parts[k].b[(c, i)] -= v,
                    Slot::X(i) => parts[k].a[(c, i)] -= v,
                },
                Dest::General { k, g, slot } => match slot {
                    Slot::U(i) => parts[k].d[(g, i)] += v,
                    Slot::X(i) => parts[k].c[(g, i)] += v,
                },
            }
        }
        let stages = parts
            .into_iter()
            .enumerate()
            .map(|(k, p)| self.stage(k, p, qp))
            .collect::<Option<Vec<_>>>()?;
        OcpQp::new(stages).ok()
    }

    /// Stage k from its filled parts: the dynamics rows divided by the coefficient of
    /// the state they define, the copies, the cost, the bounds and the general rows.
    fn stage(&self, k: usize, mut p: Parts, qp: &QpValues) -> Option<Stage> {
        let st = &self.stages[k];
        if let Some(next) = self.next.get(k) {
            for (c, how) in next.iter().enumerate() {
                match *how {
                    Next::Copy(Slot::U(i)) => p.b[(c, i)] = 1.0,
                    Next::Copy(Slot::X(i)) => p.a[(c, i)] = 1.0,
                    Next::Row(_) => {
                        let a = p.defined[c];
                        if a == 0.0 || !a.is_finite() {
                            return None;
                        }
                        p.a.row_mut(c).unscale_mut(a);
                        p.b.row_mut(c).unscale_mut(a);
                        p.b_off[c] /= a;
                    }
                }
            }
        }
        let own = |j: usize, slot: Slot| self.home[j] == (k, slot);
        // The variable's value where the stage is its home, `off` elsewhere.
        let fill =
            |ids: &[usize], as_slot: fn(usize) -> Slot, off: f64, v: &dyn Fn(usize) -> f64| {
                DVector::from_iterator(
                    ids.len(),
                    ids.iter()
                        .enumerate()
                        .map(|(i, &j)| if own(j, as_slot(i)) { v(j) } else { off }),
                )
            };
        let mu = |_: usize| qp.mu;
        let g = |j: usize| qp.g[j];
        let lo = |j: usize| qp.lo[j];
        let hi = |j: usize| qp.hi[j];
        let (lg, ug): (Vec<f64>, Vec<f64>) = self.general[k]
            .iter()
            .map(|&r| {
                let ub = -qp.c[r];
                (if r < self.me { ub } else { f64::NEG_INFINITY }, ub)
            })
            .unzip();
        let ng = lg.len();
        let stage = Stage::new(st.x.len(), st.u.len())
            .with_dynamics(p.a, p.b, p.b_off)
            .with_cost(
                DMatrix::from_diagonal(&fill(&st.x, Slot::X, 0.0, &mu)),
                DMatrix::zeros(st.u.len(), st.x.len()),
                DMatrix::from_diagonal(&fill(&st.u, Slot::U, 0.0, &mu)),
            )
            .with_linear_cost(fill(&st.x, Slot::X, 0.0, &g), fill(&st.u, Slot::U, 0.0, &g))
            .with_state_bounds(
                fill(&st.x, Slot::X, f64::NEG_INFINITY, &lo),
                fill(&st.x, Slot::X, f64::INFINITY, &hi),
            )
            .with_control_bounds(
                fill(&st.u, Slot::U, f64::NEG_INFINITY, &lo),
                fill(&st.u, Slot::U, f64::INFINITY, &hi),
            )
            .with_constraints(p.c, p.d, DVector::from_vec(lg), DVector::from_vec(ug));
        debug_assert_eq!(stage.ng(), ng);
        Some(stage)
    }

    /// The solution's step, slacks and multipliers in clarabel's layout.
    fn read(&self, qp: &QpValues, s: &mut [f64], z: &mut [f64]) {
        let Some(ipm) = self.ipm.as_ref() else {
            return;
        };
        let sol = ipm.solution();
        let (n, me) = (self.n, self.me);
        let m = self.row_general.len();
        let value = |j: usize| {
            let (k, slot) = self.home[j];
            match slot {
                Slot::U(i) => (sol.u()[k][i], sol.lam_u()[k][i]),
                Slot::X(i) => (sol.x()[k][i], sol.lam_x()[k][i]),
            }
        };
        // Row residuals J d + c.
        let mut resid: Vec<f64> = qp.c.to_vec();
        for &(r, j, v) in qp.jac {
            resid[r] += v * value(j).0;
        }
        for r in me..m {
            let lam = self.row_general[r].map_or(0.0, |(k, g)| sol.lam_g()[k][g]);
            s[r] = (-resid[r]).max(0.0);
            z[r] = (-lam).max(0.0);
        }
        for j in 0..n {
            let (d, lam) = value(j);
            s[m + j] = (qp.hi[j] - d).max(0.0);
            z[m + j] = (-lam).max(0.0);
            s[m + n + j] = (d - qp.lo[j]).max(0.0);
            z[m + n + j] = lam.max(0.0);
        }
    }
}
