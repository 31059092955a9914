//! Direct multiple shooting in two phases (docs/model.md §7).
//!
//! Phase 1 (slip, free duration T1 >= 0, N1 intervals): state (w_w, w_f, Q), control F_N
//! piecewise linear through its node values. Phase 2 (locked, free duration T2, N2
//! intervals): state (w_w, w_f), control T_kw piecewise constant. Each interval is
//! integrated by M fixed RK4 sub-steps of the simulator's right-hand side
//! ([`crate::model::rates`]) in dual numbers, which gives exact Jacobians.
//! When tau_kin already lies in the CVT range at the trigger, phase 1 is absent (T1 = 0).
//!
//! Every variable is scaled to O(1) ([`Scales`]); constraint rows are scaled likewise.

use crate::model::dynamics::rates;
use crate::model::plant::{Direction, Formulation, Phase, Plant};
use crate::model::scalar::{Dual, Dual2, Scalar};
use crate::ocp::qp::{StageLayout, StageVars};
use crate::ocp::sqp::{linear_objective, HessianBlocks, Nlp};

pub use crate::problem::constraints::ConstraintSet;
pub use crate::problem::Objective;

/// Mesh of the transcription.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mesh {
    /// N1, shooting intervals of the slip phase.
    pub slip_intervals: usize,
    /// N2, shooting intervals of the locked phase (the clutch-open phase of max-boost
    /// gets half as many, at least 2).
    pub locked_intervals: usize,
    /// M, RK4 sub-steps per interval.
    pub substeps: usize,
}

/// Variable scales (physical = scale × scaled).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scales {
    /// Wheel speed, rad/s: the `w_scale` of [`Transcription::new`].
    pub w_w: f64,
    /// Flywheel speed, rad/s: w_f,max.
    pub w_f: f64,
    /// Clutch loss, J: the loss of a lock-up jump from the trigger's slip, at least 1 kJ.
    pub q: f64,
    /// F_N, N: F_N,max.
    pub force: f64,
    /// T_kw, N m: the torque bound, at least 1.
    pub torque: f64,
    /// Time, s: 1 (durations are not scaled).
    pub time: f64,
}

/// Index layout of the decision vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// Intervals of phase 1 (0 without it).
    pub n1: usize,
    /// Intervals of phase 2.
    pub n2: usize,
    /// Start of phase-1 states (3 per node), forces (1 per node), T1.
    pub x1: usize,
    /// Start of the phase-1 forces F_N, one per node.
    pub f1: usize,
    /// Index of T1, the duration of phase 1.
    pub t1: usize,
    /// Start of phase-2 states (2 per node), torques (1 per interval), T2.
    pub x2: usize,
    /// Start of the phase-2 torques T_kw, one per interval.
    pub u2: usize,
    /// Index of T2, the duration of phase 2.
    pub t2: usize,
    /// Intervals of phase 3 (clutch open after the event, w_w only; 0 without it).
    pub n3: usize,
    /// Start of phase-3 states (1 per node: w_w), T3.
    pub x3: usize,
    /// Index of T3, the duration of phase 3 (the same as `t2` without phase 3).
    pub t3: usize,
    /// Number of decision variables.
    pub n: usize,
    /// Phase 1 exists: tau_kin lies outside the CVT range at the trigger.
    pub has_slip: bool,
    /// A phase 3 follows the event (max-boost: the speed at the end of a window that
    /// may outlast the event).
    pub has_off: bool,
}

impl Layout {
    fn new(n1: usize, n2: usize, n3: usize, has_slip: bool) -> Layout {
        let n1 = if has_slip { n1 } else { 0 };
        let (x1, f1, t1, p1) = if has_slip {
            let x1 = 0;
            let f1 = x1 + 3 * (n1 + 1);
            let t1 = f1 + n1 + 1;
            (x1, f1, t1, t1 + 1)
        } else {
            (0, 0, 0, 0)
        };
        let x2 = p1;
        let u2 = x2 + 2 * (n2 + 1);
        let t2 = u2 + n2;
        let x3 = t2 + 1;
        let t3 = if n3 > 0 { x3 + n3 + 1 } else { t2 };
        Layout {
            n1,
            n2,
            x1,
            f1,
            t1,
            x2,
            u2,
            t2,
            n3,
            x3,
            t3,
            n: t3 + 1,
            has_slip,
            has_off: n3 > 0,
        }
    }
    /// The shooting nodes as the stages of the structured QP: a slip node holds
    /// (w_w, w_f, Q, F_N, T1) and a locked node (w_w, w_f, T1, T2), the durations as
    /// constant states; the control of a slip stage is the next node's F_N (of the last
    /// one T2, which enters there), of a locked stage its interval's T_kw. With
    /// `carry_torque` a locked node after the
    /// first also holds the T_kw of the interval before it, so that the power cap at
    /// an interval's end node (T_kw of interval i against w_w of node i + 1) is a row of
    /// one stage. The clutch-open phase 3 has no stages (its rows then find none, and its
    /// QPs stay with clarabel).
    pub fn stages(&self, carry_torque: bool) -> StageLayout {
        let params: Vec<usize> = if self.has_slip {
            vec![self.t1, self.t2]
        } else {
            vec![self.t2]
        };
        let with = |mut x: Vec<usize>| {
            x.extend(&params);
            x
        };
        let mut stages = Vec::with_capacity(self.n1 + self.n2 + 2);
        if self.has_slip {
            for k in 0..=self.n1 {
                // No slip row holds T2: as the last slip stage's control it keeps every
                // stage at five states, not six.
                let x = vec![
                    self.x1(k, 0),
                    self.x1(k, 1),
                    self.x1(k, 2),
                    self.f1 + k,
                    self.t1,
                ];
                let u = if k < self.n1 {
                    vec![self.f1 + k + 1]
                } else {
                    vec![self.t2]
                };
                stages.push(StageVars { x, u });
            }
        }
        for k in 0..=self.n2 {
            let mut x = with(vec![self.x2(k, 0), self.x2(k, 1)]);
            if carry_torque && k > 0 {
                x.push(self.u2 + k - 1);
            }
            let u = if k < self.n2 {
                vec![self.u2 + k]
            } else {
                vec![]
            };
            stages.push(StageVars { x, u });
        }
        StageLayout { stages }
    }

    /// Index of w_w at phase-3 node `i`.
    pub fn x3(&self, i: usize) -> usize {
        self.x3 + i
    }
    /// Index of component `c` (0 w_w, 1 w_f, 2 Q) at phase-1 node `i`.
    pub fn x1(&self, i: usize, c: usize) -> usize {
        self.x1 + 3 * i + c
    }
    /// Index of component `c` (0 w_w, 1 w_f) at phase-2 node `i`.
    pub fn x2(&self, i: usize, c: usize) -> usize {
        self.x2 + 2 * i + c
    }
}

/// Kinds of constraint rows, for reports.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Row {
    Continuity1(usize, usize),
    Continuity2(usize, usize),
    /// Phase 3: w_w of node i + 1 from node i, the clutch open.
    Continuity3(usize),
    LockUp,
    Junction(usize),
    /// Phase 3 starts where phase 2 ends (w_w; w_f is frozen with the clutch open).
    Junction3,
    Target,
    Window,
    Horizon,
    SlipNonNegative(usize),
    TauMin(usize),
    TauMax(usize),
    RateUp(usize),
    RateDown(usize),
    /// T_kw of an interval against w_w at one of its two nodes.
    PowerCap {
        interval: usize,
        node: usize,
    },
    Budget,
}

/// The NLP of one (CFT ratio, gear) combination.
#[derive(Debug, Clone)]
pub struct Transcription {
    /// The combination's configuration.
    pub plant: Plant,
    /// The objective.
    pub goal: Objective,
    /// The constraint set, "baseline" resolved.
    pub limits: ConstraintSet,
    /// The mesh the NLP is built on.
    pub mesh: Mesh,
    /// Where each variable sits in the decision vector.
    pub layout: Layout,
    /// The variable scales.
    pub sc: Scales,
    /// State at the trigger (w_w, w_f).
    pub x0: [f64; 2],
    /// Upper bound of T_kw (|T_b| or T_a).
    pub torque_max: f64,
    tau_slip: f64,
    lb: Vec<f64>,
    ub: Vec<f64>,
    grad: Vec<f64>,
    eq_rows: Vec<Row>,
    ineq_rows: Vec<Row>,
}

/// Σ_c y_c ∇²c_c of one shooting interval in scaled variables, where the continuity
/// row c is x_{i+1}/ys_c - Φ_c(v)/ys_c and v_k = xs_k ẑ_k.
fn lagrangian_block<const K: usize, const C: usize>(
    out: &[Dual2<K>; C],
    y: &[f64],
    ys: &[f64; C],
    xs: &[f64; K],
) -> [[f64; K]; K] {
    let mut b = [[0.0; K]; K];
    for (cc, o) in out.iter().enumerate() {
        let w = -y[cc] / ys[cc];
        for a in 0..K {
            for c in 0..K {
                b[a][c] += w * o.h[a][c] * xs[a] * xs[c];
            }
        }
    }
    b
}

/// One RK4 sub-step of dx/dt = f(x, u(τ)) over h, generic for dual numbers.
#[inline]
fn rk4<S: Scalar, const K: usize>(x: [S; K], h: S, f: impl Fn([S; K], f64) -> [S; K]) -> [S; K] {
    let add = |a: [S; K], b: [S; K], w: S| -> [S; K] {
        let mut o = a;
        for i in 0..K {
            o[i] = a[i] + b[i] * w;
        }
        o
    };
    let half = h * 0.5;
    let k1 = f(x, 0.0);
    let k2 = f(add(x, k1, half), 0.5);
    let k3 = f(add(x, k2, half), 0.5);
    let k4 = f(add(x, k3, h), 1.0);
    let mut o = x;
    let h6 = h / 6.0;
    for i in 0..K {
        o[i] = x[i] + (k1[i] + k2[i] * 2.0 + k3[i] * 2.0 + k4[i]) * h6;
    }
    o
}

impl Transcription {
    /// The NLP of `plant` from the trigger state `x0` (after the entry). `torque_max`:
    /// the locked phase's torque demand, the upper bound of T_kw (the scenario's
    /// `locked_torque_nm`, or |T_b| / T_a).
    pub fn new(
        plant: Plant,
        goal: Objective,
        limits: ConstraintSet,
        mesh: Mesh,
        x0: [f64; 2],
        w_scale: f64,
        torque_max: f64,
    ) -> Transcription {
        let tau_kin0 = plant.tau_kin(x0[0], x0[1]);
        let has_slip = !(plant.tau_min..=plant.tau_max).contains(&tau_kin0);
        // A third phase, the clutch open, where the objective is read at the end of a
        // window that the KERS event may not last (max-boost: the engine goes on alone).
        let n3 = match goal {
            Objective::MaxBoost => (mesh.locked_intervals / 2).max(2),
            _ => 0,
        };
        let layout = Layout::new(mesh.slip_intervals, mesh.locked_intervals, n3, has_slip);
        let tau_slip = plant.slip_ratio();
        let (jv, jk) = plant.clutch_axis_inertias(tau_slip);
        let s0 = plant.slip(x0[0], x0[1], tau_slip).abs();
        let sc = Scales {
            w_w: w_scale,
            w_f: plant.wf_max,
            q: (0.5 * jv * jk / (jv + jk) * s0 * s0).max(1e3),
            force: plant.f_max,
            torque: torque_max.max(1.0),
            time: 1.0,
        };
        let mut t = Transcription {
            plant,
            goal,
            limits,
            mesh,
            layout,
            sc,
            x0,
            torque_max,
            tau_slip,
            lb: vec![],
            ub: vec![],
            grad: vec![],
            eq_rows: vec![],
            ineq_rows: vec![],
        };
        t.build();
        t
    }

    /// The same NLP with the clamping force at the start of the slip phase fixed to
    /// `force_n` (N) instead of 0: a prediction from the middle of an engagement, whose
    /// rate-limited actuator already applies that force. No effect without a slip phase.
    pub fn with_initial_force(mut self, force_n: f64) -> Transcription {
        self.set_initial_force(force_n);
        self
    }

    /// A least clamping force `floor_n` (N) on force nodes 1 to `nodes - 1` of the slip
    /// phase (the MPC's friction probe), node i's floor no higher than the rate limit
    /// lets the force rise from node 0 over i intervals of `dt` s; never above the
    /// upper bounds.
    pub fn set_force_floor(&mut self, nodes: usize, floor_n: f64, dt: f64) {
        if !self.layout.has_slip {
            return;
        }
        let f1 = self.layout.f1;
        let rise = self
            .limits
            .rate_limit
            .map_or(f64::INFINITY, |r| r * dt / self.sc.force);
        for i in 1..nodes.min(self.layout.n1 + 1) {
            let reach = self.lb[f1] + rise * i as f64;
            let v = (floor_n / self.sc.force).clamp(0.0, 1.0).min(reach);
            let j = f1 + i;
            self.lb[j] = self.lb[j].max(v.min(self.ub[j]));
        }
    }

    /// [`Transcription::with_initial_force`] in place.
    pub fn set_initial_force(&mut self, force_n: f64) {
        if self.layout.has_slip {
            let v = (force_n / self.sc.force).clamp(0.0, 1.0);
            self.lb[self.layout.f1] = v;
            self.ub[self.layout.f1] = v;
        }
    }

    /// Scale of variable j.
    fn scale_of(&self, j: usize) -> f64 {
        let l = &self.layout;
        let sc = &self.sc;
        if l.has_slip && j < l.x2 {
            if j < l.f1 {
                [sc.w_w, sc.w_f, sc.q][(j - l.x1) % 3]
            } else if j < l.t1 {
                sc.force
            } else {
                sc.time
            }
        } else if j < l.u2 {
            [sc.w_w, sc.w_f][(j - l.x2) % 2]
        } else if j < l.t2 {
            sc.torque
        } else if l.has_off && j > l.t2 && j < l.t3 {
            sc.w_w
        } else {
            sc.time
        }
    }

    /// The same NLP from another state `x0` under `limits`, built into this one's
    /// buffers (no allocation): an MPC's prediction from the next measurement. The
    /// scales stay those of construction. False, and nothing changed, when the layout
    /// would differ (the slip phase appears or vanishes, a constraint comes or goes).
    pub fn retarget(&mut self, x0: [f64; 2], limits: ConstraintSet) -> bool {
        let tau_kin0 = self.plant.tau_kin(x0[0], x0[1]);
        let has_slip = !(self.plant.tau_min..=self.plant.tau_max).contains(&tau_kin0);
        let same_rows = limits.rate_limit.is_some() == self.limits.rate_limit.is_some()
            && limits.clutch_energy_budget_j.is_some()
                == self.limits.clutch_energy_budget_j.is_some()
            && limits.target_w_f.is_some() == self.limits.target_w_f.is_some()
            && limits.power_cap_w.is_some() == self.limits.power_cap_w.is_some();
        if has_slip != self.layout.has_slip || !same_rows {
            return false;
        }
        self.x0 = x0;
        self.limits = limits;
        self.build();
        true
    }

    /// The bounds, the objective and the rows of the layout under the limits.
    fn build(&mut self) {
        self.build_bounds();
        self.build_objective();
        self.build_rows();
    }

    /// The variables' bounds (scaled; ±1e6 where there is none).
    fn build_bounds(&mut self) {
        let l = self.layout;
        let n = l.n;
        let inf = 1e6;
        let mut lb = std::mem::take(&mut self.lb);
        lb.clear();
        lb.resize(n, -inf);
        let mut ub = std::mem::take(&mut self.ub);
        ub.clear();
        ub.resize(n, inf);
        let p = &self.plant;
        let wf_cap = p.wf_max / self.sc.w_f;
        // A discharge ends at its end fraction of w_f,max (the simulator's event), so no
        // node goes below it.
        let wf_floor = match p.direction {
            Direction::Charge => 0.0,
            Direction::Discharge => p.wf_discharge_end / self.sc.w_f,
        };
        // The rev limit (docs/model.md §5) as a bound on the wheel speed of every node.
        let ww_cap = p.rev_limit_wheel_speed() / self.sc.w_w;
        // The slip phase leaves out bounds its dynamics imply: Q >= 0 (Q(0) = 0 and the
        // loss rate k F_N s is not negative for F_N >= 0 and s >= 0, which the
        // SlipNonNegative rows and the lock band hold at the nodes) and, on charge,
        // w_f >= 0 (dw_f/dt = k F_N tau_k / J_k >= 0: the clutch only speeds it up). Kept, they are active together with the
        // continuity rows wherever the clutch is open (a flywheel at rest, no loss), a
        // degenerate vertex on which the active-set prediction cannot certify a step.
        let wf_slip_floor = match p.direction {
            Direction::Charge => -inf,
            Direction::Discharge => wf_floor,
        };
        if l.has_slip {
            for i in 0..=l.n1 {
                ub[l.x1(i, 0)] = ww_cap;
                lb[l.x1(i, 0)] = 0.0;
                lb[l.x1(i, 1)] = wf_slip_floor;
                ub[l.x1(i, 1)] = wf_cap;
                lb[l.f1 + i] = 0.0;
                ub[l.f1 + i] = 1.0;
            }
            lb[l.x1(0, 0)] = self.x0[0] / self.sc.w_w;
            ub[l.x1(0, 0)] = lb[l.x1(0, 0)];
            lb[l.x1(0, 1)] = self.x0[1] / self.sc.w_f;
            ub[l.x1(0, 1)] = lb[l.x1(0, 1)];
            lb[l.x1(0, 2)] = 0.0;
            ub[l.x1(0, 2)] = 0.0;
            if self.limits.rate_limit.is_some() {
                ub[l.f1] = 0.0;
            }
            if let Some(f) = self.limits.smooth_lockup_force_n {
                ub[l.f1 + l.n1] = (f / self.sc.force).max(0.0);
            }
            lb[l.t1] = 0.0;
            ub[l.t1] = self.limits.lockup_deadline_s.unwrap_or(inf);
        }
        for i in 0..=l.n2 {
            lb[l.x2(i, 0)] = 0.0;
            ub[l.x2(i, 0)] = ww_cap;
            lb[l.x2(i, 1)] = wf_floor.max(1e-6);
            ub[l.x2(i, 1)] = wf_cap;
        }
        if l.has_off {
            for i in 0..=l.n3 {
                lb[l.x3(i)] = 0.0;
                ub[l.x3(i)] = ww_cap;
            }
            lb[l.t3] = 0.0;
            ub[l.t3] = self.window().unwrap_or(inf);
        }
        if !l.has_slip {
            for c in 0..2 {
                let v = self.x0[c] / [self.sc.w_w, self.sc.w_f][c];
                lb[l.x2(0, c)] = v;
                ub[l.x2(0, c)] = v;
            }
        }
        for i in 0..l.n2 {
            lb[l.u2 + i] = 0.0;
            ub[l.u2 + i] = self.torque_max / self.sc.torque;
        }
        lb[l.t2] = 1e-3;
        ub[l.t2] = 3600.0;
        self.lb = lb;
        self.ub = ub;
    }

    /// The objective's gradient (linear), in scaled variables.
    fn build_objective(&mut self) {
        let l = self.layout;
        let n = l.n;
        let mut g = std::mem::take(&mut self.grad);
        g.clear();
        g.resize(n, 0.0);
        match self.goal {
            Objective::MinTime => {
                if l.has_slip {
                    g[l.t1] = 1.0;
                }
                g[l.t2] = 1.0;
            }
            Objective::MinDissipation => {
                if l.has_slip {
                    g[l.x1(l.n1, 2)] = 1.0;
                }
            }
            Objective::MaxRecovery => g[l.x2(l.n2, 1)] = -1.0,
            Objective::MaxBoost if l.has_off => g[l.x3(l.n3)] = -1.0,
            Objective::MaxBoost => g[l.x2(l.n2, 0)] = -1.0,
        }
        self.grad = g;
    }

    /// The equality and inequality rows, in their fixed order.
    fn build_rows(&mut self) {
        let l = self.layout;
        let mut eq = std::mem::take(&mut self.eq_rows);
        eq.clear();
        let mut ineq = std::mem::take(&mut self.ineq_rows);
        ineq.clear();
        if l.has_slip {
            for i in 0..l.n1 {
                for c in 0..3 {
                    eq.push(Row::Continuity1(i, c));
                }
            }
            eq.push(Row::LockUp);
            eq.push(Row::Junction(0));
            eq.push(Row::Junction(1));
        }
        for i in 0..l.n2 {
            for c in 0..2 {
                eq.push(Row::Continuity2(i, c));
            }
        }
        if l.has_off {
            eq.push(Row::Junction3);
            for i in 0..l.n3 {
                eq.push(Row::Continuity3(i));
            }
        }
        if self.limits.target_w_f.is_some() {
            eq.push(Row::Target);
        }
        // The phases fill a window exactly where the objective is read at its end after
        // a phase 3; otherwise the event lasts no longer than the horizon (or a
        // max-recovery window: the flywheel keeps its energy once the event ends).
        if l.has_off {
            eq.push(Row::Window);
        } else {
            ineq.push(Row::Horizon);
        }
        if l.has_slip {
            for i in 1..l.n1 {
                ineq.push(Row::SlipNonNegative(i));
            }
            if self.limits.rate_limit.is_some() {
                for i in 0..l.n1 {
                    ineq.push(Row::RateUp(i));
                    ineq.push(Row::RateDown(i));
                }
            }
            if self.limits.clutch_energy_budget_j.is_some() {
                ineq.push(Row::Budget);
            }
        }
        for i in 0..=l.n2 {
            ineq.push(Row::TauMin(i));
            ineq.push(Row::TauMax(i));
        }
        // The power cap at both ends of every locked interval. On charge w_w only falls
        // (the brakes carry what the KERS does not); on discharge, with T_kw constant on
        // an interval and the capacity not binding, w_w follows a one-dimensional ODE and
        // is monotone: T_kw w_w <= P_max then holds throughout. (A cap inside the dynamics
        // would put a kink on every binding node; the replay of an optimum, without the
        // plant's cap, checks the rest.)
        for i in 0..l.n2 {
            if self.limits.power_cap_w.is_some() {
                ineq.push(Row::PowerCap {
                    interval: i,
                    node: i,
                });
                ineq.push(Row::PowerCap {
                    interval: i,
                    node: i + 1,
                });
            }
        }
        self.eq_rows = eq;
        self.ineq_rows = ineq;
    }

    /// Phase-1 interval map: (w_w, w_f, Q) after one interval from x with F from f0 to
    /// f1 linearly, over dt. Generic for dual numbers.
    pub fn slip_interval<S: Scalar>(&self, x: [S; 3], f0: S, f1: S, dt: S) -> [S; 3] {
        let m = self.mesh.substeps;
        let h = dt / m as f64;
        let p = &self.plant;
        let tau = self.tau_slip;
        let mut y = x;
        for j in 0..m {
            let a = j as f64 / m as f64;
            y = rk4(y, h, |s, frac| {
                let w = a + frac / m as f64;
                let f = f0 + (f1 - f0) * w;
                let r = rates(p, Phase::Slip, S::cst(tau), s[0], s[1], f);
                [r.dw_w, r.dw_f, r.p_clutch]
            });
        }
        y
    }

    /// The fixed window of max-recovery / max-boost, s: the constraint set's time limit
    /// for a windowed objective.
    fn window(&self) -> Option<f64> {
        self.goal.windowed().then_some(self.limits.horizon_s)
    }

    /// The longest the event may last: the horizon, or the window.
    fn time_limit(&self) -> f64 {
        self.limits.horizon_s
    }

    /// Phase-3 interval map: w_w after dt with the clutch open, the CVT frozen at the
    /// ratio the event ended with (tau_kin of phase 2's last node, clamped to the range),
    /// w_f frozen there too.
    pub fn off_interval<S: Scalar>(&self, w_w: S, end: [S; 2], dt: S) -> S {
        let m = self.mesh.substeps;
        let h = dt / m as f64;
        let p = &self.plant;
        let tau = (end[0] / (end[1] * (p.tau_f * p.tau_k)))
            .max_s(S::cst(p.tau_min))
            .min_s(S::cst(p.tau_max));
        let mut y = [w_w];
        for _ in 0..m {
            y = rk4(y, h, |s, _| {
                [rates(p, Phase::Off, tau, s[0], end[1], S::cst(0.0)).dw_w]
            });
        }
        y[0]
    }

    /// Decision variables of one phase-3 interval: w_w at its start, phase 2's last
    /// state (the frozen ratio and flywheel), T3.
    fn off_interval_vars(&self, i: usize) -> ([usize; 4], [f64; 4]) {
        let (l, sc) = (&self.layout, &self.sc);
        (
            [l.x3(i), l.x2(l.n2, 0), l.x2(l.n2, 1), l.t3],
            [sc.w_w, sc.w_w, sc.w_f, sc.time],
        )
    }

    /// Phase-2 interval map with T_kw = u over dt.
    pub fn locked_interval<S: Scalar>(&self, x: [S; 2], u: S, dt: S) -> [S; 2] {
        let m = self.mesh.substeps;
        let h = dt / m as f64;
        let p = &self.plant;
        let mut y = x;
        let capped = p.formulation == Formulation::Consistent;
        let kc = p.k * p.f_max * p.tau_k;
        for _ in 0..m {
            y = rk4(y, h, |s, _| {
                // As in the simulator: T_kw = min(u, k F_max / (tau_f tau_kin)), the clutch
                // capacity (docs/model.md §4.1), so that it holds inside every interval. (The
                // power cap is held by rows at both ends of the interval instead.)
                let u_eff = if capped { u.min_s(s[1] * kc / s[0]) } else { u };
                let r = rates(p, Phase::Locked, S::cst(0.0), s[0], s[1], u_eff);
                [r.dw_w, r.dw_f]
            });
        }
        y
    }

    /// Decision-variable indices and scales that one phase-1 interval depends on:
    /// (w_w, w_f, Q) at its start, F_N at both ends, T1.
    fn slip_interval_vars(&self, i: usize) -> ([usize; 6], [f64; 6]) {
        let (l, sc) = (&self.layout, &self.sc);
        (
            [
                l.x1(i, 0),
                l.x1(i, 1),
                l.x1(i, 2),
                l.f1 + i,
                l.f1 + i + 1,
                l.t1,
            ],
            [sc.w_w, sc.w_f, sc.q, sc.force, sc.force, sc.time],
        )
    }

    /// The same for a phase-2 interval: (w_w, w_f) at its start, T_kw, T2.
    fn locked_interval_vars(&self, i: usize) -> ([usize; 4], [f64; 4]) {
        let (l, sc) = (&self.layout, &self.sc);
        (
            [l.x2(i, 0), l.x2(i, 1), l.u2 + i, l.t2],
            [sc.w_w, sc.w_f, sc.torque, sc.time],
        )
    }

    /// Physical values of the decision vector.
    pub fn unscale(&self, z: &[f64]) -> Vec<f64> {
        let mut phys = Vec::with_capacity(z.len());
        self.unscale_into(z, &mut phys);
        phys
    }
    /// [`Transcription::unscale`] into `phys`, reusing its capacity.
    pub fn unscale_into(&self, z: &[f64], phys: &mut Vec<f64>) {
        phys.clear();
        phys.extend(z.iter().enumerate().map(|(j, v)| v * self.scale_of(j)));
    }
    /// Scaled values of a physical decision vector (the inverse of
    /// [`Transcription::unscale`]).
    pub fn scale(&self, phys: &[f64]) -> Vec<f64> {
        let mut z = Vec::with_capacity(phys.len());
        self.scale_into(phys, &mut z);
        z
    }
    /// [`Transcription::scale`] into `z`, reusing its capacity.
    pub fn scale_into(&self, phys: &[f64], z: &mut Vec<f64>) {
        z.clear();
        z.extend(phys.iter().enumerate().map(|(j, v)| v / self.scale_of(j)));
    }

    /// The lock-up jump (w_w, w_f) -> M (w_w, w_f) of [`crate::model::lockup_jump`],
    /// which is linear.
    pub fn jump_matrix(&self) -> [[f64; 2]; 2] {
        let p = &self.plant;
        let (jv, jk) = p.clutch_axis_inertias(self.tau_slip);
        let a = 1.0 / (p.tau_f * self.tau_slip);
        let js = jv + jk;
        [
            [jv / js, jk * p.tau_k / a / js],
            [jv * a / p.tau_k / js, jk / js],
        ]
    }

    /// Energy of the lock-up jump from a slip equal to the lock band, J.
    pub fn jump_loss(&self) -> f64 {
        let (jv, jk) = self.plant.clutch_axis_inertias(self.tau_slip);
        0.5 * jv * jk / (jv + jk) * self.plant.lock_band * self.plant.lock_band
    }

    /// Slip of a node, rad/s, as a linear form a w_w + b w_f (physical).
    fn slip_coeffs(&self) -> (f64, f64) {
        let p = &self.plant;
        let a = 1.0 / (p.tau_f * self.tau_slip);
        match p.direction {
            Direction::Charge => (a, -p.tau_k),
            Direction::Discharge => (-a, p.tau_k),
        }
    }

    /// Continuity row `r` of a shooting interval: its value and, in dual arithmetic
    /// (`A`), its Jacobian entries (each interval's rows at once, from its first
    /// component's row; the others are done).
    fn eval_shooting_row<A: Arithmetic>(
        &self,
        r: usize,
        row: Row,
        z: &[f64],
        c: &mut [f64],
        jac: &mut impl JacobianSink,
    ) {
        let l = &self.layout;
        let sc = &self.sc;
        match row {
            Row::Continuity1(i, 0) => {
                let (ix, xs) = self.slip_interval_vars(i);
                let v: [A::Of6; 6] = std::array::from_fn(|k| A::Of6::seed(z[ix[k]] * xs[k], k));
                let dt = v[5] / l.n1 as f64;
                let y = self.slip_interval([v[0], v[1], v[2]], v[3], v[4], dt);
                let next = [l.x1(i + 1, 0), l.x1(i + 1, 1), l.x1(i + 1, 2)];
                continuity_rows(
                    (r, c, jac),
                    z,
                    (&next, &[sc.w_w, sc.w_f, sc.q]),
                    &y,
                    (&ix, &xs),
                );
            }
            Row::Continuity2(i, 0) => {
                let (ix, xs) = self.locked_interval_vars(i);
                let v: [A::Of4; 4] = std::array::from_fn(|k| A::Of4::seed(z[ix[k]] * xs[k], k));
                let dt = v[3] / l.n2 as f64;
                let y = self.locked_interval([v[0], v[1]], v[2], dt);
                let next = [l.x2(i + 1, 0), l.x2(i + 1, 1)];
                continuity_rows((r, c, jac), z, (&next, &[sc.w_w, sc.w_f]), &y, (&ix, &xs));
            }
            Row::Continuity3(i) => {
                let (ix, xs) = self.off_interval_vars(i);
                let v: [A::Of4; 4] = std::array::from_fn(|k| A::Of4::seed(z[ix[k]] * xs[k], k));
                let y = self.off_interval(v[0], [v[1], v[2]], v[3] / l.n3 as f64);
                continuity_rows(
                    (r, c, jac),
                    z,
                    (&[l.x3(i + 1)], &[sc.w_w]),
                    &[y],
                    (&ix, &xs),
                );
            }
            // The later components of an interval: written with its first.
            _ => {}
        }
    }

    /// Row `r`, linear or bilinear in the variables: its value and Jacobian entries.
    fn eval_algebraic_row(
        &self,
        r: usize,
        row: Row,
        z: &[f64],
        c: &mut [f64],
        jac: &mut impl JacobianSink,
    ) {
        let l = &self.layout;
        let sc = &self.sc;
        let p = &self.plant;
        let (sa, sb) = self.slip_coeffs();
        match row {
            Row::Junction3 => {
                // The clutch opens with the plates at one speed: w_w is continuous.
                c[r] = z[l.x3(0)] - z[l.x2(l.n2, 0)];
                jac.push((r, l.x3(0), 1.0));
                jac.push((r, l.x2(l.n2, 0), -1.0));
            }
            Row::LockUp => {
                // s(T1) = lock band (the simulator's lock-up event), scaled by the
                // wheel-speed scale.
                let (a0, a1) = (sa * sc.w_w / sc.w_w, sb * sc.w_f / sc.w_w);
                let (j0, j1) = (l.x1(l.n1, 0), l.x1(l.n1, 1));
                c[r] = a0 * z[j0] + a1 * z[j1] - p.lock_band / sc.w_w;
                jac.push((r, j0, a0));
                jac.push((r, j1, a1));
            }
            Row::Junction(k) => {
                // The lock-up jump (momentum-conserving, linear in the state).
                let m = self.jump_matrix();
                let sc2 = [sc.w_w, sc.w_f];
                let (j0, j1) = (l.x1(l.n1, 0), l.x1(l.n1, 1));
                let (b0, b1) = (m[k][0] * sc.w_w / sc2[k], m[k][1] * sc.w_f / sc2[k]);
                c[r] = z[l.x2(0, k)] - b0 * z[j0] - b1 * z[j1];
                jac.push((r, l.x2(0, k), 1.0));
                jac.push((r, j0, -b0));
                jac.push((r, j1, -b1));
            }
            Row::Target => {
                let j = l.x2(l.n2, 1);
                c[r] = z[j] - self.limits.target_w_f.unwrap_or(0.0) / sc.w_f;
                jac.push((r, j, 1.0));
            }
            Row::Window => {
                let w = self.window().unwrap_or(0.0);
                let mut v = z[l.t2] * sc.time - w;
                jac.push((r, l.t2, sc.time));
                if l.has_slip {
                    v += z[l.t1] * sc.time;
                    jac.push((r, l.t1, sc.time));
                }
                if l.has_off {
                    v += z[l.t3] * sc.time;
                    jac.push((r, l.t3, sc.time));
                }
                c[r] = v;
            }
            Row::Horizon => {
                // T1 + T2 <= horizon: the event completes within the scenario's time.
                let mut v = z[l.t2] * sc.time - self.time_limit();
                jac.push((r, l.t2, sc.time));
                if l.has_slip {
                    v += z[l.t1] * sc.time;
                    jac.push((r, l.t1, sc.time));
                }
                c[r] = v;
            }
            Row::SlipNonNegative(i) => {
                // -s_i <= 0.
                let (j0, j1) = (l.x1(i, 0), l.x1(i, 1));
                let (a0, a1) = (-sa, -sb * sc.w_f / sc.w_w);
                c[r] = a0 * z[j0] + a1 * z[j1];
                jac.push((r, j0, a0));
                jac.push((r, j1, a1));
            }
            Row::TauMin(i) | Row::TauMax(i) => {
                // tau_min tau_f tau_k w_f - w_w <= 0 ; w_w - tau_max tau_f tau_k w_f <= 0.
                let (j0, j1) = (l.x2(i, 0), l.x2(i, 1));
                let k = p.tau_f * p.tau_k * sc.w_f / sc.w_w;
                let (a0, a1) = match row {
                    Row::TauMin(_) => (-1.0, p.tau_min * k),
                    _ => (1.0, -p.tau_max * k),
                };
                c[r] = a0 * z[j0] + a1 * z[j1];
                jac.push((r, j0, a0));
                jac.push((r, j1, a1));
            }
            Row::RateUp(i) | Row::RateDown(i) => {
                // ±(F_{i+1} - F_i) - Fdot T1 / N1 <= 0, in units of F_N,max.
                let rl = self.limits.rate_limit.unwrap_or(0.0) * sc.time / sc.force / l.n1 as f64;
                let sgn = if matches!(row, Row::RateUp(_)) {
                    1.0
                } else {
                    -1.0
                };
                c[r] = sgn * (z[l.f1 + i + 1] - z[l.f1 + i]) - rl * z[l.t1];
                jac.push((r, l.f1 + i + 1, sgn));
                jac.push((r, l.f1 + i, -sgn));
                jac.push((r, l.t1, -rl));
            }
            Row::PowerCap { interval, node } => {
                // T_kw w_w <= P_max at one node of the interval. (The clutch capacity
                // is inside the dynamics, as in the simulator.)
                let (j0, j1, ju) = (l.x2(node, 0), l.x2(node, 1), l.u2 + interval);
                let u = z[ju] * sc.torque;
                let ww = z[j0] * sc.w_w;
                let norm = self.torque_max.max(1.0) * sc.w_w;
                let pm = self.limits.power_cap_w.unwrap_or(f64::INFINITY);
                c[r] = (u * ww - pm) / norm;
                jac.push((r, j0, u * sc.w_w / norm));
                jac.push((r, j1, 0.0));
                jac.push((r, ju, ww * sc.torque / norm));
            }
            Row::Budget => {
                let j = l.x1(l.n1, 2);
                let b = self.limits.clutch_energy_budget_j.unwrap_or(f64::INFINITY);
                c[r] = z[j] + (self.jump_loss() - b) / sc.q;
                jac.push((r, j, 1.0));
            }
            Row::Continuity1(..) | Row::Continuity2(..) | Row::Continuity3(_) => {}
        }
    }
}

impl Nlp for Transcription {
    fn n(&self) -> usize {
        self.layout.n
    }
    fn m_eq(&self) -> usize {
        self.eq_rows.len()
    }
    fn m_ineq(&self) -> usize {
        self.ineq_rows.len()
    }
    fn bounds(&self) -> (&[f64], &[f64]) {
        (&self.lb, &self.ub)
    }
    fn stage_layout(&self) -> Option<StageLayout> {
        Some(self.layout.stages(self.limits.power_cap_w.is_some()))
    }
    fn objective(&self, z: &[f64], grad: &mut [f64]) -> f64 {
        linear_objective(&self.grad, z, grad)
    }

    fn eval(&self, z: &[f64], c: &mut [f64], jac: &mut Vec<(usize, usize, f64)>) {
        jac.clear();
        let rows = self.eq_rows.iter().chain(self.ineq_rows.iter());
        for (r, &row) in rows.enumerate() {
            match row {
                Row::Continuity1(..) | Row::Continuity2(..) | Row::Continuity3(_) => {
                    self.eval_shooting_row::<WithJacobian>(r, row, z, c, jac)
                }
                _ => self.eval_algebraic_row(r, row, z, c, jac),
            }
        }
    }

    fn values(&self, z: &[f64], c: &mut [f64]) {
        let rows = self.eq_rows.iter().chain(self.ineq_rows.iter());
        for (r, &row) in rows.enumerate() {
            match row {
                Row::Continuity1(..) | Row::Continuity2(..) | Row::Continuity3(_) => {
                    self.eval_shooting_row::<ValuesOnly>(r, row, z, c, &mut NoJacobian)
                }
                _ => self.eval_algebraic_row(r, row, z, c, &mut NoJacobian),
            }
        }
    }

    fn provides_hessian(&self) -> bool {
        true
    }

    fn hessian(&self, z: &[f64], y: &[f64], hess: &mut HessianBlocks) {
        // Σ y_r ∇²c_r (the objective is linear), block by block: one shooting interval,
        // or one bilinear row.
        let l = &self.layout;
        let sc = &self.sc;
        let rows = self.eq_rows.iter().chain(self.ineq_rows.iter());
        for (r, row) in rows.enumerate() {
            match *row {
                Row::Continuity1(i, 0) => {
                    let (ix, xs) = self.slip_interval_vars(i);
                    let v: [Dual2<6>; 6] = std::array::from_fn(|k| Dual2::var(z[ix[k]] * xs[k], k));
                    let out =
                        self.slip_interval([v[0], v[1], v[2]], v[3], v[4], v[5] / l.n1 as f64);
                    let b = lagrangian_block(&out, &y[r..r + 3], &[sc.w_w, sc.w_f, sc.q], &xs);
                    hess.add(&ix, &b);
                }
                Row::Continuity2(i, 0) => {
                    let (ix, xs) = self.locked_interval_vars(i);
                    let v: [Dual2<4>; 4] = std::array::from_fn(|k| Dual2::var(z[ix[k]] * xs[k], k));
                    let out = self.locked_interval([v[0], v[1]], v[2], v[3] / l.n2 as f64);
                    let b = lagrangian_block(&out, &y[r..r + 2], &[sc.w_w, sc.w_f], &xs);
                    hess.add(&ix, &b);
                }
                Row::Continuity3(i) => {
                    let (ix, xs) = self.off_interval_vars(i);
                    let v: [Dual2<4>; 4] = std::array::from_fn(|k| Dual2::var(z[ix[k]] * xs[k], k));
                    let out = [self.off_interval(v[0], [v[1], v[2]], v[3] / l.n3 as f64)];
                    let b = lagrangian_block(&out, &y[r..r + 1], &[sc.w_w], &xs);
                    hess.add(&ix, &b);
                }
                Row::PowerCap { interval, node } => {
                    // c = (T_kw w_w - ...)/norm: the only curvature is the cross term.
                    let norm = self.torque_max.max(1.0) * sc.w_w;
                    let a = y[r] * sc.torque * sc.w_w / norm;
                    hess.add(&[l.x2(node, 0), l.u2 + interval], &[[0.0, a], [a, 0.0]]);
                }
                _ => {}
            }
        }
    }

    fn describe_row(&self, i: usize, z: &[f64]) -> String {
        let row = self.eq_rows.iter().chain(self.ineq_rows.iter()).nth(i);
        let l = &self.layout;
        let t1 = if l.has_slip {
            z[l.t1] * self.sc.time
        } else {
            0.0
        };
        let t2 = z[l.t2] * self.sc.time;
        let at_node = |k: usize| t1 + t2 * k as f64 / l.n2 as f64;
        let lim = &self.limits;
        let q = crate::problem::constraints::quantity;
        match row {
            Some(Row::Target) => format!(
                "the target flywheel speed: w_f ends at {:.0} rpm against a target of {:.0} rpm",
                crate::units::rad_s_to_rpm(z[l.x2(l.n2, 1)] * self.sc.w_f),
                crate::units::rad_s_to_rpm(lim.target_w_f.unwrap_or(0.0))
            ),
            Some(Row::TauMin(k)) => format!(
                "the CVT range: tau_kin reaches tau_min = {} at t = {:.3} s",
                self.plant.tau_min,
                at_node(*k)
            ),
            Some(Row::TauMax(k)) => format!(
                "the CVT range: tau_kin reaches tau_max = {} at t = {:.3} s",
                self.plant.tau_max,
                at_node(*k)
            ),
            Some(Row::Budget) => format!(
                "the clutch-energy budget {}: the engagement loses {} here",
                q(lim.clutch_energy_budget_j.unwrap_or(0.0), "J"),
                q(z[l.x1(l.n1, 2)] * self.sc.q + self.jump_loss(), "J")
            ),
            Some(Row::PowerCap { node: k, .. }) => format!(
                "the power cap {} on the locked KERS torque at t = {:.3} s",
                q(lim.power_cap_w.unwrap_or(0.0), "W"),
                at_node(*k)
            ),
            Some(Row::RateUp(_) | Row::RateDown(_)) => format!(
                "the actuator rate limit {}",
                q(lim.rate_limit.unwrap_or(0.0), "N/s")
            ),
            Some(Row::Window) => "the fixed time window (window_s)".into(),
            Some(Row::Horizon) => format!(
                "the horizon: the event takes {:.3} s against scenario.horizon_s = {} s",
                t1 + t2,
                lim.horizon_s
            ),
            // The dynamics themselves (continuity, lock-up, the jump, positive slip): say
            // which of the user's limits hold the engagement back.
            Some(_) => format!(
                "the clutch engagement cannot be completed{}",
                self.active_limits(z)
            ),
            None => "an unknown constraint".into(),
        }
    }
}

impl Transcription {
    /// The gradient of the linear objective (the objective is g'z).
    pub fn gradient(&self) -> &[f64] {
        &self.grad
    }

    /// The user's limits that sit at their bound at z, as " under ...", for a diagnosis.
    fn active_limits(&self, z: &[f64]) -> String {
        let l = &self.layout;
        let lim = &self.limits;
        let q = crate::problem::constraints::quantity;
        let mut v = Vec::new();
        if let (true, Some(d)) = (l.has_slip, lim.lockup_deadline_s) {
            if z[l.t1] * self.sc.time >= d * (1.0 - 1e-6) {
                v.push(format!("the lock-up deadline {}", q(d, "s")));
            }
        }
        if let Some(b) = lim.clutch_energy_budget_j {
            v.push(format!("the clutch-energy budget {}", q(b, "J")));
        }
        if let Some(rl) = lim.rate_limit {
            v.push(format!("the actuator rate limit {}", q(rl, "N/s")));
        }
        if let Some(f) = lim.smooth_lockup_force_n {
            v.push(format!("the smooth lock-up force {}", q(f, "N")));
        }
        if v.is_empty() {
            " within the actuator range".into()
        } else {
            format!(" under {}", v.join(", "))
        }
    }
}

/// Jacobian entries (row, column, value).
type Triplets = Vec<(usize, usize, f64)>;

/// Where a row's Jacobian entries go: the triplets, or nowhere when only the values are
/// asked for ([`Nlp::values`]).
trait JacobianSink {
    fn push(&mut self, entry: (usize, usize, f64));
}

impl JacobianSink for Triplets {
    fn push(&mut self, entry: (usize, usize, f64)) {
        Vec::push(self, entry);
    }
}

/// The sink of a values-only evaluation.
struct NoJacobian;

impl JacobianSink for NoJacobian {
    fn push(&mut self, _: (usize, usize, f64)) {}
}

/// The continuity rows from row `r` of one shooting interval: row k is the next node's
/// scaled state `next[k]` less the interval's end state `y[k]` (scaled by `scale[k]`), its
/// Jacobian 1 at the next node and -dy/dz at the interval's variables `ix` (scaled `xs`).
fn continuity_rows<const N: usize, S: Seeded<N>>(
    (r, c, jac): (usize, &mut [f64], &mut impl JacobianSink),
    z: &[f64],
    (next, scale): (&[usize], &[f64]),
    y: &[S],
    (ix, xs): (&[usize; N], &[f64; N]),
) {
    for (k, yk) in y.iter().enumerate() {
        let row = r + k;
        c[row] = z[next[k]] - yk.value() / scale[k];
        if S::DERIVATIVES {
            jac.push((row, next[k], 1.0));
            for m in 0..N {
                jac.push((row, ix[m], -yk.derivative(m) * xs[m] / scale[k]));
            }
        }
    }
}

/// A scalar the interval maps can be seeded with: the k-th of N inputs at value v.
trait Seeded<const N: usize>: Scalar {
    /// It carries derivatives (dual numbers; plain f64 does not).
    const DERIVATIVES: bool;
    fn seed(v: f64, k: usize) -> Self;
    /// The derivative with respect to input k.
    fn derivative(&self, k: usize) -> f64;
}

impl<const N: usize> Seeded<N> for f64 {
    const DERIVATIVES: bool = false;
    fn seed(v: f64, _: usize) -> Self {
        v
    }
    fn derivative(&self, _: usize) -> f64 {
        0.0
    }
}

impl<const N: usize> Seeded<N> for Dual<N> {
    const DERIVATIVES: bool = true;
    fn seed(v: f64, k: usize) -> Self {
        Dual::var(v, k)
    }
    fn derivative(&self, k: usize) -> f64 {
        self.d[k]
    }
}

/// The arithmetic one evaluation runs the interval maps in (6 inputs on a slip interval,
/// 4 on a locked or clutch-open one).
trait Arithmetic {
    type Of6: Seeded<6>;
    type Of4: Seeded<4>;
}

/// Values and the Jacobian: forward-mode dual numbers.
struct WithJacobian;

impl Arithmetic for WithJacobian {
    type Of6 = Dual<6>;
    type Of4 = Dual<4>;
}

/// Values alone ([`Nlp::values`]): plain f64, the same numbers as the dual numbers'
/// values.
struct ValuesOnly;

impl Arithmetic for ValuesOnly {
    type Of6 = f64;
    type Of4 = f64;
}
