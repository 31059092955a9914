//! The one constraint set of a problem (docs/model.md §5): every constraint it states, with
//! "baseline" resolved to numbers, and the judgement of any simulated trajectory against
//! it. The simulator's summary, the baselines of `solve` and `compare`, the tuner's cost
//! and the optimiser's transcription all read this one type, so a constraint means the
//! same to each of them.

use serde::Serialize;

use crate::model::plant::{Direction, Plant};
use crate::sim::simulate::{SimResult, SimSetup};
use crate::units::rad_s_to_rpm;

/// Relative slack of a simulated run against a limit: the integrator's tolerance.
pub const SIM_TOLERANCE: f64 = 1e-9;

/// Least relative slack of a limit held against a state the simulator reached by an
/// event (w_f at the end of the event, a peak speed): the dense output that locates the
/// event is 4th order whatever the tolerance, about 1e-8 of the state.
pub const STATE_TOLERANCE: f64 = 1e-6;

/// Relative slack of a re-simulated optimal profile: the transcription's mesh error (RK4
/// on 50 intervals against Dormand–Prince at 1e-10; results/performance.md).
pub const RESIMULATION_TOLERANCE: f64 = 2e-3;

/// Every constraint of a problem, in SI, with "baseline" resolved (docs/model.md §5, §7).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ConstraintSet {
    /// |dF_N/dt| <= Fdot_max, N/s, with F_N(trigger) = 0.
    pub rate_limit: Option<f64>,
    /// Q (slip loss up to lock-up) <= budget, J.
    pub clutch_energy_budget_j: Option<f64>,
    /// Lock-up no later than this, s after the trigger.
    pub lockup_deadline_s: Option<f64>,
    /// F_N at lock-up at most this, N.
    pub smooth_lockup_force_n: Option<f64>,
    /// T_kw w_w <= P_max on the locked KERS path, W.
    pub power_cap_w: Option<f64>,
    /// The event must bring w_f to this, rad/s (min-time and min-dissipation).
    pub target_w_f: Option<f64>,
    /// The event must reach its target within this time after the trigger, s.
    pub horizon_s: f64,
}

/// Which constraint a check is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ConstraintKind {
    /// |dF_N/dt| within the actuator rate limit Fdot_max, N/s.
    RateLimit,
    /// T_kw w_w within the power cap P_max on the locked KERS path, W.
    PowerCap,
    /// The slip loss to lock-up within the clutch-energy budget, J.
    ClutchEnergyBudget,
    /// Lock-up by the deadline, s after the trigger.
    LockupDeadline,
    /// F_N at lock-up at most the smooth lock-up force, N.
    SmoothLockup,
    /// w_f brought to the target within the horizon, rpm.
    Target,
    /// w_f never above w_f,max, rpm (held by the event's end). Every run is judged by it.
    FlywheelSpeedLimit,
    /// The peak engine speed within the rev limit, rpm. Every run is judged by it.
    RevLimit,
}

impl ConstraintKind {
    /// The name a user reads ("lock-up deadline").
    pub fn label(self) -> &'static str {
        match self {
            ConstraintKind::RateLimit => "actuator rate limit",
            ConstraintKind::PowerCap => "power cap",
            ConstraintKind::ClutchEnergyBudget => "clutch-energy budget",
            ConstraintKind::LockupDeadline => "lock-up deadline",
            ConstraintKind::SmoothLockup => "smooth lock-up force",
            ConstraintKind::Target => "target flywheel speed",
            ConstraintKind::FlywheelSpeedLimit => "flywheel speed limit",
            ConstraintKind::RevLimit => "engine rev limit",
        }
    }

    /// The unit its limit and value are given in.
    pub fn unit(self) -> &'static str {
        match self {
            ConstraintKind::RateLimit => "N/s",
            ConstraintKind::PowerCap => "W",
            ConstraintKind::ClutchEnergyBudget => "J",
            ConstraintKind::LockupDeadline => "s",
            ConstraintKind::SmoothLockup => "N",
            ConstraintKind::Target
            | ConstraintKind::FlywheelSpeedLimit
            | ConstraintKind::RevLimit => "rpm",
        }
    }

    /// The column name of tables (`lockup_deadline`).
    pub fn key(self) -> &'static str {
        match self {
            ConstraintKind::RateLimit => "rate_limit",
            ConstraintKind::PowerCap => "power_cap",
            ConstraintKind::ClutchEnergyBudget => "clutch_energy_budget",
            ConstraintKind::LockupDeadline => "lockup_deadline",
            ConstraintKind::SmoothLockup => "smooth_lockup",
            ConstraintKind::Target => "target",
            ConstraintKind::FlywheelSpeedLimit => "flywheel_speed_limit",
            ConstraintKind::RevLimit => "rev_limit",
        }
    }
}

/// One constraint's verdict on a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConstraintCheck {
    /// Which constraint.
    pub constraint: ConstraintKind,
    /// The limit, in `unit`.
    pub limit: f64,
    /// The unit of `limit`, `value` and `violation`: N/s, W, J, s, N or rpm.
    pub unit: &'static str,
    /// The run's value that the limit is held against (its worst), in `unit`; null where
    /// it has none (a run that never locks up has no lock-up time).
    pub value: Option<f64>,
    /// Whether the run meets the limit, within the tolerance it was judged at.
    pub met: bool,
    /// By how much the limit is missed, in `unit` (0 when met).
    pub violation: f64,
    /// The violation relative to the limit's scale (0 when met).
    pub relative_violation: f64,
    /// When it was missed (or the value taken), s after the trigger.
    pub at_s: Option<f64>,
    /// The simulated plant holds this limit itself (actuator, power cap, the event's end
    /// at w_f,max): it can bind, not be broken.
    pub enforced_by_plant: bool,
    /// What happened, in words, where the numbers do not say it.
    pub note: Option<String>,
}

impl ConstraintCheck {
    fn new(kind: ConstraintKind, limit: f64, value: Option<f64>) -> Self {
        ConstraintCheck {
            constraint: kind,
            limit,
            unit: kind.unit(),
            value,
            met: true,
            violation: 0.0,
            relative_violation: 0.0,
            at_s: None,
            enforced_by_plant: false,
            note: None,
        }
    }

    /// Upper limit: `value <= limit` within `tol` of `scale`.
    fn upper(mut self, scale: f64, tol: f64) -> Self {
        if let Some(v) = self.value {
            let excess = v - self.limit;
            if excess > tol * scale.abs().max(f64::MIN_POSITIVE) {
                self.met = false;
                self.violation = excess;
                self.relative_violation = excess / scale.abs().max(f64::MIN_POSITIVE);
            }
        }
        self
    }

    fn at(mut self, t: Option<f64>) -> Self {
        self.at_s = t;
        self
    }

    fn plant(mut self) -> Self {
        self.enforced_by_plant = true;
        self
    }

    /// "met", or what was missed and by how much, for a table cell or a message.
    pub fn describe(&self) -> String {
        if self.met {
            return "met".into();
        }
        if let Some(n) = &self.note {
            return n.clone();
        }
        format!(
            "missed by {}{}",
            difference(self.violation, self.unit),
            self.at_s
                .map_or(String::new(), |t| format!(" (at {t:.3} s)"))
        )
    }

    /// A table cell: "met", or the miss ("+0.113 s", "not reached", "never locked").
    pub fn cell(&self) -> String {
        match (self.met, self.constraint, self.value) {
            (true, _, _) if self.note.is_some() && self.enforced_by_plant => "met (binding)".into(),
            (true, _, _) => "met".into(),
            (false, ConstraintKind::LockupDeadline, None) => "never locked".into(),
            (false, ConstraintKind::Target, Some(v)) => format!("not reached ({v:.0} rpm)"),
            (false, _, _) => format!("+{}", difference(self.violation, self.unit)),
        }
    }

    /// A sentence naming the constraint, its limit and the miss.
    pub fn sentence(&self) -> String {
        format!(
            "the {} {} is {}",
            self.constraint.label(),
            quantity(self.limit, self.unit),
            if self.met {
                "met".to_string()
            } else {
                self.describe()
            }
        )
    }
}

/// A value with its unit, written as a race engineer reads it (kJ, kW, kN/s).
pub fn quantity(v: f64, unit: &str) -> String {
    match unit {
        "J" if v.abs() >= 1e3 => format!("{:.2} kJ", v / 1e3),
        "W" if v.abs() >= 1e3 => format!("{:.1} kW", v / 1e3),
        "N/s" if v.abs() >= 1e3 => format!("{:.1} kN/s", v / 1e3),
        "s" => format!("{v:.3} s"),
        "rpm" => format!("{v:.0} rpm"),
        "N" => format!("{v:.0} N"),
        _ => format!("{v:.4} {unit}"),
    }
}

/// A miss with its unit, to three significant digits however small it is: a time under
/// 0.1 s in ms (µs, ns below 0.01 ms), the other units scaled as [`quantity`] scales them.
pub fn difference(v: f64, unit: &str) -> String {
    let a = v.abs();
    let (x, unit) = match unit {
        "s" if a < 1e-8 => (v * 1e9, "ns"),
        "s" if a < 1e-5 => (v * 1e6, "µs"),
        "s" if a < 0.1 => (v * 1e3, "ms"),
        "J" if a >= 1e3 => (v / 1e3, "kJ"),
        "W" if a >= 1e3 => (v / 1e3, "kW"),
        "N/s" if a >= 1e3 => (v / 1e3, "kN/s"),
        _ => (v, unit),
    };
    format!("{} {unit}", significant(x, 3))
}

/// `x` to `digits` significant digits (every integer digit kept).
fn significant(x: f64, digits: i32) -> String {
    let magnitude = if x == 0.0 || !x.is_finite() {
        0
    } else {
        x.abs().log10().floor() as i32
    };
    let decimals = (digits - 1 - magnitude).max(0) as usize;
    format!("{x:.decimals$}")
}

/// Every check of one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// Every check is met.
    pub met: bool,
    /// One check per constraint the problem states, then the flywheel speed limit and
    /// the rev limit, which every run is judged by.
    pub checks: Vec<ConstraintCheck>,
}

impl Verdict {
    /// The checks that are missed, worst (largest relative violation) first.
    pub fn missed(&self) -> Vec<&ConstraintCheck> {
        let mut v: Vec<&ConstraintCheck> = self.checks.iter().filter(|c| !c.met).collect();
        v.sort_by(|a, b| b.relative_violation.total_cmp(&a.relative_violation));
        v
    }

    /// The check of `kind`, if the problem states it.
    pub fn get(&self, kind: ConstraintKind) -> Option<&ConstraintCheck> {
        self.checks.iter().find(|c| c.constraint == kind)
    }

    /// The missed constraints as one sentence; empty when all are met.
    pub fn summary(&self) -> String {
        self.missed()
            .iter()
            .map(|c| c.sentence())
            .collect::<Vec<_>>()
            .join("; ")
    }
}

impl ConstraintSet {
    /// Arms a simulator set-up with this set: the plant's limits (actuator rate, power
    /// cap) and the crossings to locate (target, budget), so that a run of it is judged
    /// against exactly these numbers.
    pub fn arm(&self, setup: &mut SimSetup) {
        setup.rate_limit = self.rate_limit;
        setup.power_cap_w = self.power_cap_w;
        setup.target_w_f = self.target_w_f;
        setup.budget_j = self.clutch_energy_budget_j;
    }

    /// Judges a simulated run on `plant` against every constraint, each met within `tol`
    /// (relative; [`SIM_TOLERANCE`] for a simulation, [`RESIMULATION_TOLERANCE`] for a
    /// re-simulated optimum), with a note in words where the numbers do not say it.
    pub fn judge(&self, plant: &Plant, r: &SimResult, tol: f64) -> Verdict {
        let mut checks = Vec::with_capacity(8);
        self.each_check(plant, r, tol, |c| checks.push(c));
        for c in &mut checks {
            c.note = note_of(c, r);
        }
        Verdict {
            met: checks.iter().all(|c| c.met),
            checks,
        }
    }

    /// Σ (step + relative violation) over the missed constraints, and whether the target
    /// (when there is one) is met: what the tuner's cost needs, without allocating.
    pub fn violation(&self, plant: &Plant, r: &SimResult, tol: f64, step: f64) -> (f64, bool) {
        let (mut sum, mut target_met) = (0.0, true);
        self.each_check(plant, r, tol, |c| {
            if !c.met {
                sum += step + c.relative_violation;
                target_met &= c.constraint != ConstraintKind::Target;
            }
        });
        (sum, target_met)
    }

    /// Every check of a run, in a fixed order, without notes.
    fn each_check(
        &self,
        plant: &Plant,
        r: &SimResult,
        tol: f64,
        mut f: impl FnMut(ConstraintCheck),
    ) {
        let x = &r.extremes;
        if let Some(wt) = self.target_w_f {
            f(self.target_check(plant, r, wt, tol));
        }
        if let Some(d) = self.lockup_deadline_s {
            f(deadline_check(r, d, tol));
        }
        if let Some(b) = self.clutch_energy_budget_j {
            let at = x.budget_exceeded_s.or(r.lockup_time_s);
            f(
                ConstraintCheck::new(ConstraintKind::ClutchEnergyBudget, b, Some(r.slip_loss_j))
                    .upper(b.max(1.0), tol)
                    .at(at),
            );
        }
        if let Some(fs) = self.smooth_lockup_force_n {
            f(
                ConstraintCheck::new(ConstraintKind::SmoothLockup, fs, r.lockup_force_n)
                    .upper(fs.max(1.0), tol)
                    .at(r.lockup_time_s),
            );
        }
        if let Some(rl) = self.rate_limit {
            let mut c = ConstraintCheck::new(
                ConstraintKind::RateLimit,
                rl,
                Some(x.peak_force_rate_n_per_s),
            )
            .upper(rl, tol.max(1e-6))
            .at(Some(x.peak_force_rate_at_s));
            c.enforced_by_plant = r.rate_limited;
            f(c);
        }
        if let Some(cap) = self.power_cap_w {
            let mut c =
                ConstraintCheck::new(ConstraintKind::PowerCap, cap, Some(x.peak_kers_power_w))
                    .upper(cap, tol.max(STATE_TOLERANCE))
                    .at(x.power_cap_binding_s);
            c.enforced_by_plant = r.power_capped;
            f(c);
        }
        f(flywheel_check(plant, r, tol));
        f(rev_check(plant, r, tol));
    }

    fn target_check(&self, plant: &Plant, r: &SimResult, wt: f64, tol: f64) -> ConstraintCheck {
        let w_end = (2.0 * r.flywheel_energy_j / plant.j_f).max(0.0).sqrt();
        let w_start = (2.0 * r.flywheel_energy_start_j / plant.j_f)
            .max(0.0)
            .sqrt();
        let span = (wt - w_start).abs().max(1.0);
        let short = match plant.direction {
            Direction::Charge => wt - w_end,
            Direction::Discharge => w_end - wt,
        };
        let mut c = ConstraintCheck::new(
            ConstraintKind::Target,
            rad_s_to_rpm(wt),
            Some(rad_s_to_rpm(w_end)),
        );
        let crossed = r.extremes.target_time_s;
        let late = crossed.is_some_and(|t| t > self.horizon_s * (1.0 + tol));
        let short_of_it = crossed.is_none() && short > tol.max(STATE_TOLERANCE) * span;
        if short_of_it || late {
            c.met = false;
            c.violation = rad_s_to_rpm(short.max(0.0));
            c.relative_violation = (short / span).clamp(1e-6, 1.0);
            c.at_s = Some(r.end_time_s);
        } else {
            c.at_s = crossed.or(Some(r.end_time_s));
        }
        c
    }
}

/// What a check says in words where its numbers do not: a target not reached, a
/// deadline of a run that never locks up, a power cap the plant held.
fn note_of(c: &ConstraintCheck, r: &SimResult) -> Option<String> {
    match (c.constraint, c.met) {
        (ConstraintKind::Target, false) => Some(format!(
            "not reached: w_f ends at {:.0} rpm ({}, {:.3} s after the trigger)",
            c.value.unwrap_or(0.0),
            r.end_reason.name().replace('_', " "),
            r.end_time_s
        )),
        (ConstraintKind::LockupDeadline, false) if r.lockup_time_s.is_none() => Some(format!(
            "never locked up ({:.3} s run)",
            r.end_time_s
        )),
        (ConstraintKind::PowerCap, true) => r.extremes.power_cap_binding_s.map(|t| {
            format!(
                "binding: the plant held T_kw w_w at the cap from {t:.3} s (the demand peaked at {})",
                quantity(r.extremes.peak_kers_power_demand_w, "W")
            )
        }),
        _ => None,
    }
}

fn deadline_check(r: &SimResult, d: f64, tol: f64) -> ConstraintCheck {
    let c = ConstraintCheck::new(ConstraintKind::LockupDeadline, d, r.lockup_time_s);
    match r.lockup_time_s {
        Some(t) => c.upper(d.max(1e-3), tol).at(Some(t)),
        None => {
            // A run that never locks up misses the deadline by more than its length.
            let mut c = c;
            c.met = false;
            c.violation = r.end_time_s.max(d);
            c.relative_violation = c.violation / d.max(1e-3);
            c.at_s = Some(d);
            c
        }
    }
}

fn flywheel_check(plant: &Plant, r: &SimResult, tol: f64) -> ConstraintCheck {
    let lim = rad_s_to_rpm(plant.wf_max);
    ConstraintCheck::new(
        ConstraintKind::FlywheelSpeedLimit,
        lim,
        Some(r.extremes.peak_flywheel_rpm),
    )
    .upper(lim, tol.max(STATE_TOLERANCE))
    .plant()
}

fn rev_check(plant: &Plant, r: &SimResult, tol: f64) -> ConstraintCheck {
    let lim = rad_s_to_rpm(plant.engine_speed_max);
    let x = &r.extremes;
    ConstraintCheck::new(ConstraintKind::RevLimit, lim, Some(x.peak_engine_rpm))
        .upper(lim, tol.max(STATE_TOLERANCE))
        .at(x.rev_limit_reached_s)
}
