//! Problem files: JSON in, validated typed problem out. Built-in problems are the files
//! of `problems/`, embedded in the binary.
//!
//! Loading goes: text → JSON value (syntax errors with line and column) → `--set`
//! overrides → `params` merged onto the chosen preset → typed structs with unknown fields
//! refused (errors carry the JSON path) → validation of every value.

pub mod bounds;
pub mod choice;
pub mod constraints;
pub mod lap;
pub mod run;
pub mod shape;
mod validate;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::error::{ellipsize, InputError, KersError};
use crate::lap::LapSettings;
use crate::model::params::{Params, Preset};
use crate::model::plant::{Braking, Direction, Formulation, Plant};
use crate::sim::controller::Controller;
use crate::sim::simulate::{lead_in, SimOptions, SimResult, SimSetup};
use crate::units::{kmh_to_m_s, m_s_to_kmh, rad_s_to_rpm, rpm_to_rad_s};

pub use constraints::{ConstraintCheck, ConstraintKind, ConstraintSet, Verdict};

/// The built-in problems: (name, one-line description, file text).
pub const BUILTIN: &[(&str, &str, &str)] = &[
    (
        "seed-charge",
        "the report's charge (eq 38, seed preset): 300 km/h, tau_k = 1/12, p:50",
        include_str!("../../problems/seed-charge.json"),
    ),
    (
        "seed-discharge",
        "the report's discharge (eq 41, seed preset): 315 km/h, 64 000 rpm, tau_k = 11/12, p:50",
        include_str!("../../problems/seed-discharge.json"),
    ),
    (
        "charge",
        "consistent-formulation charge from 300 km/h with an empty flywheel, tau_k = 1/12",
        include_str!("../../problems/charge.json"),
    ),
    (
        "charge-warm",
        "charge from 300 km/h with the flywheel left at 0.3 w_f,max by the last discharge",
        include_str!("../../problems/charge-warm.json"),
    ),
    (
        "discharge",
        "consistent-formulation discharge at 315 km/h, 64 000 rpm, tau_k = 11/12, trigger at 30 s",
        include_str!("../../problems/discharge.json"),
    ),
    (
        "min-time-charge",
        "fastest full charge from 300 km/h, every CFT ratio, actuator rate limit 200 kN/s (the main job)",
        include_str!("../../problems/min-time-charge.json"),
    ),
    (
        "min-dissipation-charge",
        "least slip loss for a full charge, locking up no later than p:50",
        include_str!("../../problems/min-dissipation-charge.json"),
    ),
    (
        "max-recovery-charge",
        "most flywheel energy stored in a 2 s window of braking from 300 km/h",
        include_str!("../../problems/max-recovery-charge.json"),
    ),
    (
        "min-time-discharge",
        "fastest discharge to 30 % at 315 km/h, every CFT ratio and gear",
        include_str!("../../problems/min-time-discharge.json"),
    ),
    (
        "min-dissipation-discharge",
        "least slip loss for a discharge, locking up no later than p:50",
        include_str!("../../problems/min-dissipation-discharge.json"),
    ),
    (
        "max-boost-discharge",
        "highest speed 2 s after the trigger at 315 km/h, every CFT ratio and gear",
        include_str!("../../problems/max-boost-discharge.json"),
    ),
    (
        "lap",
        "a race lap of Monza, 2009 rules (60 kW at the driveline, 400 kJ a lap): the lap time the KERS gains, where to harvest and deploy",
        include_str!("../../problems/lap.json"),
    ),
];

/// The scenario of docs/model.md §5, in the units of the edges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Which way the event goes: charge (regenerative braking, report §6.2.1) or
    /// discharge (boost, §6.2.2).
    pub direction: Direction,
    /// v_0, km/h.
    pub initial_speed_kmh: f64,
    /// w_f,0, rpm.
    pub initial_flywheel_rpm: f64,
    /// Gear 1..7 (the engine stays in gear in both phases).
    pub gear: usize,
    /// CFT ratio index 0..7 (0 = 1/12).
    pub cft_index: usize,
    /// Time of the KERS trigger, s (discharge: the driver's button at 30 s).
    pub trigger_time_s: f64,
    /// Simulated time after the trigger, s.
    pub horizon_s: f64,
    /// Friction brakes during slip (charge): additive (the report) or blended.
    #[serde(default = "default_braking")]
    pub braking: Braking,
    /// KERS torque at the wheels while locked, N m; `null` = |T_b| (charge) or T_a.
    #[serde(default)]
    pub locked_torque_nm: Option<f64>,
}

fn default_braking() -> Braking {
    Braking::Additive
}

/// Integrator settings of a problem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct IntegratorSettings {
    /// Relative tolerance of Dormand–Prince 5(4); the absolute tolerances scale with it.
    pub rtol: f64,
    /// Step budget per phase segment.
    pub max_steps: usize,
}

impl Default for IntegratorSettings {
    fn default() -> Self {
        IntegratorSettings {
            rtol: 1e-10,
            max_steps: 200_000,
        }
    }
}

/// A problem file as written (after the preset merge).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ProblemFile {
    /// Names the results folder: `results/<name>/<command>/`.
    pub name: String,
    /// One line for `kers-opt problems` and the reports.
    #[serde(default)]
    pub description: String,
    /// Parameter set the `params` overrides apply to (docs/model.md §2 default, or the
    /// report's seed values).
    #[serde(default = "default_preset")]
    pub preset: Preset,
    /// Model formulation (docs/model.md §4): the report's seed equations or the consistent one.
    #[serde(default = "default_formulation")]
    pub formulation: Formulation,
    /// Overrides of the preset's parameters; any subset, nested as in the preset.
    pub params: Params,
    /// The event: direction, start speeds, gear, CFT ratio, trigger and horizon. Every
    /// problem without a `lap` section has one; a lap problem has none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "Scenario")]
    pub scenario: Option<Scenario>,
    /// Baseline controller spec, e.g. `p:50` (docs/model.md §6).
    #[serde(default = "default_controller")]
    pub controller: String,
    /// Tolerance and step budget of every simulation.
    #[serde(default)]
    pub integrator: IntegratorSettings,
    /// What `solve` optimises (docs/model.md §7); `null` for a scenario without an objective.
    #[serde(default)]
    pub objective: Option<Objective>,
    /// Constraints of the optimal-control problem; `rate_limit` also limits the
    /// simulated actuator.
    #[serde(default)]
    pub constraints: Constraints,
    /// Terminal flywheel speed as a fraction of w_f,max; `null`: full charge (1.0) on
    /// charge, `params.discharge_end_fraction` on discharge.
    #[serde(default)]
    pub target_flywheel_fraction: Option<f64>,
    /// Fixed time window of max-recovery / max-boost, s.
    #[serde(default)]
    pub window_s: Option<f64>,
    /// Discrete choices `solve` ranks.
    #[serde(default)]
    pub choices: Choices,
    /// Mesh of the optimiser's transcription (`solve`).
    #[serde(default)]
    pub mesh: MeshSettings,
    /// Settings of the SQP (`solve`).
    #[serde(default)]
    pub solver: SolverSettings,
    /// The lap (docs/lap.md): a problem with this section is a lap problem, run by
    /// `kers-opt lap`, and has no `scenario`; it reads `params`, `preset`,
    /// `constraints.power_cap_w` (required) and this section.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "LapSettings")]
    pub lap: Option<LapSettings>,
}

/// Objectives of docs/model.md §7.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// Minimise the time to the target.
    MinTime,
    /// Minimise the clutch slip loss, with lock-up by a deadline and the same target.
    MinDissipation,
    /// Maximise the flywheel energy at the end of a fixed window (charge).
    MaxRecovery,
    /// Maximise the vehicle speed at the end of a fixed window (discharge).
    MaxBoost,
}

impl Objective {
    /// The objective as problem files and outputs write it: `min-time`, ...
    pub fn name(self) -> &'static str {
        match self {
            Objective::MinTime => "min-time",
            Objective::MinDissipation => "min-dissipation",
            Objective::MaxRecovery => "max-recovery",
            Objective::MaxBoost => "max-boost",
        }
    }
    /// The objective's unit as reported (s, J, J, km/h).
    pub fn unit(self) -> &'static str {
        match self {
            Objective::MinTime => "s",
            Objective::MinDissipation | Objective::MaxRecovery => "J",
            Objective::MaxBoost => "km/h",
        }
    }
    /// Is the objective minimised (min-time, min-dissipation)? The others are maximised.
    pub fn minimises(self) -> bool {
        matches!(self, Objective::MinTime | Objective::MinDissipation)
    }

    /// Does the objective ask for a target flywheel speed (min-time, min-dissipation)?
    pub fn has_target(self) -> bool {
        matches!(self, Objective::MinTime | Objective::MinDissipation)
    }

    /// Is the objective read at the end of a fixed window (max-recovery, max-boost)?
    pub fn windowed(self) -> bool {
        !self.has_target()
    }

    /// The objective's value for a simulated run, in its unit: the time to the target,
    /// the slip loss, or the flywheel energy / speed at the end of a run that ends at its
    /// window ([`Problem::event_setup`]). Whether the run meets the constraints is the
    /// constraint set's to say.
    pub fn value_of_run(self, r: &SimResult) -> f64 {
        match self {
            Objective::MinTime => r.extremes.target_time_s.unwrap_or(r.end_time_s),
            Objective::MinDissipation => r.slip_loss_j,
            Objective::MaxRecovery => r.flywheel_energy_j,
            Objective::MaxBoost => r.final_speed_kmh,
        }
    }
}

/// Whether an objective is minimised or maximised (JSON: "minimise", "maximise").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sense {
    /// Smaller is better (min-time, min-dissipation).
    Minimise,
    /// Larger is better (max-recovery, max-boost).
    Maximise,
}

impl Sense {
    /// The sense of "minimise?".
    pub fn of(minimise: bool) -> Sense {
        if minimise {
            Sense::Minimise
        } else {
            Sense::Maximise
        }
    }
    /// Is it [`Sense::Minimise`]?
    pub fn minimises(self) -> bool {
        self == Sense::Minimise
    }
    /// "minimise" or "maximise".
    pub fn name(self) -> &'static str {
        match self {
            Sense::Minimise => "minimise",
            Sense::Maximise => "maximise",
        }
    }
}

impl std::fmt::Display for Sense {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

/// A number, or "baseline": computed from the problem's baseline controller (docs/model.md §7).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(untagged, expecting = "a number > 0, \"baseline\", or null")]
pub enum Limit {
    /// A number, in the unit of the field.
    Value(f64),
    /// "baseline": the baseline controller's value on each combination.
    Baseline(BaselineTag),
}

/// The word "baseline" of a `Limit`, its only value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum BaselineTag {
    /// Written `"baseline"`.
    Baseline,
}

/// "all", or one index.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(untagged, expecting = "an index (a whole number >= 0) or \"all\"")]
pub enum Choice {
    /// One index: a CFT ratio index (0-based) or a gear (1-based).
    One(usize),
    /// "all": every CFT ratio or every gear.
    All(AllTag),
}

/// The word "all" of a `Choice`, its only value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum AllTag {
    /// Written `"all"`.
    All,
}

/// Constraints of the optimal-control problem (docs/model.md §7).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Constraints {
    /// Actuator rate limit Fdot_max, N/s, with F_N(trigger) = 0; `null`: none.
    #[serde(default)]
    pub rate_limit: Option<f64>,
    /// Clutch-energy budget Q_max, J, or "baseline" (the baseline controller's slip loss).
    #[serde(default)]
    pub clutch_energy_budget_j: Option<Limit>,
    /// Lock-up deadline, s after the trigger, or "baseline" (its lock-up time).
    #[serde(default)]
    pub lockup_deadline_s: Option<Limit>,
    /// Smooth lock-up: F_N at lock-up at most this, N.
    #[serde(default)]
    pub smooth_lockup_force_n: Option<f64>,
    /// Power cap on the locked KERS path, T_kw w_w <= P_max, W.
    #[serde(default)]
    pub power_cap_w: Option<f64>,
}

/// Which CFT ratios and gears `solve` tries.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Choices {
    /// CFT ratio index (0 = the smallest ratio), or "all".
    pub cft: Choice,
    /// Gear 1..7 or "all": the gears the event runs in, on charge and discharge alike
    /// (`--gear` means the same). Gears past the rev limit at the trigger speed are
    /// listed as inadmissible, never solved (docs/model.md §5).
    pub gear: Choice,
}

impl Default for Choices {
    fn default() -> Self {
        Choices {
            cft: Choice::All(AllTag::All),
            gear: Choice::All(AllTag::All),
        }
    }
}

/// Most shooting intervals in a phase (`mesh.slip_intervals`, `mesh.locked_intervals`).
pub const MAX_INTERVALS: usize = 2000;

/// Mesh of the multiple-shooting transcription.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct MeshSettings {
    /// Shooting intervals of phase 1 (slip, control F_N).
    pub slip_intervals: usize,
    /// Shooting intervals of phase 2 (locked, control T_kw).
    pub locked_intervals: usize,
    /// RK4 sub-steps per interval.
    pub substeps: usize,
}

impl Default for MeshSettings {
    fn default() -> Self {
        MeshSettings {
            slip_intervals: 50,
            locked_intervals: 50,
            substeps: 4,
        }
    }
}

/// SQP settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSettings {
    /// KKT (stationarity) tolerance; feasibility is held to 1e-8 of the scales.
    pub tol: f64,
    /// SQP iteration limit; reaching it is reported as max_iterations, never as solved.
    pub max_iterations: usize,
    /// Solve a QP first by the previous QP's active set (one sparse LDL solve, kept only
    /// when it passes the QP's KKT tests) and run clarabel only when that fails. false:
    /// clarabel on every QP (same results to the tolerances, about twice the time).
    pub active_set_prediction: bool,
}

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings {
            tol: 1e-6,
            max_iterations: 100,
            active_set_prediction: true,
        }
    }
}

fn default_preset() -> Preset {
    Preset::Default
}
fn default_formulation() -> Formulation {
    Formulation::Consistent
}
pub(crate) fn default_controller() -> String {
    "p:50".to_string()
}

/// Shortest horizon or window, s: ten lock-up transients of the actuator's 2 ms loop.
pub const MIN_DURATION_S: f64 = 0.01;

/// Where a problem came from, for every summary: the `--set` overrides and a hash of
/// the problem's content after them (FNV-1a 64 of its canonical JSON), so that two
/// results can be told apart or matched.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// [`content_hash`] of the problem: 16 hex digits.
    pub content_hash: String,
    /// The `--set KEY=VALUE` overrides, in the order they were applied.
    pub overrides: Vec<String>,
}

/// The state the KERS event starts from (docs/model.md §5): the scenario's speeds, or where
/// the lead-in before the trigger left the car in the scenario's own gear. Every
/// (ratio, gear) combination starts its event from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriggerState {
    /// Wheel speed, rad/s.
    pub w_w: f64,
    /// Flywheel speed, rad/s.
    pub w_f: f64,
}

/// A gear the car cannot be in at the trigger speed: the engine would be past its rev
/// limit (docs/model.md §5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inadmissible {
    /// The gear, 1-based.
    pub gear: usize,
    /// Vehicle speed it was checked at (the trigger's), km/h.
    pub speed_kmh: f64,
    /// Engine speed the gear would give there, rpm.
    pub engine_rpm: f64,
    /// The engine rev limit, rpm.
    pub limit_rpm: f64,
}

impl std::fmt::Display for Inadmissible {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "gear {} at {:.1} km/h puts the engine at {:.0} rpm, above the {:.0} rpm rev limit \
             (params.engine_rev_limit_rpm)",
            self.gear, self.speed_kmh, self.engine_rpm, self.limit_rpm
        )
    }
}

/// What a problem file describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProblemKind {
    /// One engagement (charge or discharge) from a `scenario`: simulate, solve, tune, ...
    Event,
    /// A lap of a race line (the `lap` section): `kers-opt lap`.
    Lap,
}

/// The scenario a lap problem stands on where event code reads one; see
/// [`Problem::scenario`].
const NO_SCENARIO: Scenario = Scenario {
    direction: Direction::Charge,
    initial_speed_kmh: 0.0,
    initial_flywheel_rpm: 0.0,
    gear: 1,
    cft_index: 0,
    trigger_time_s: 0.0,
    horizon_s: 1.0,
    braking: Braking::Additive,
    locked_torque_nm: None,
};

/// A loaded, validated problem. Its fields are read through accessors and changed only
/// through [`Problem::edited`], which validates again: a `Problem` is always valid.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    file: ProblemFile,
    controller: Controller,
    provenance: Provenance,
}

impl Problem {
    /// A problem built in code: the controller spec parsed and every value validated,
    /// exactly as for a file.
    pub fn from_file(file: ProblemFile) -> Result<Problem, KersError> {
        let controller: Controller = file
            .controller
            .parse()
            .map_err(|e: InputError| InputError::new("controller", e.value, e.allowed))?;
        let provenance = Provenance {
            content_hash: content_hash(&file),
            overrides: Vec::new(),
        };
        let problem = Problem {
            file,
            controller,
            provenance,
        };
        problem.validate()?;
        Ok(problem)
    }

    /// The problem's name, which names its results folder.
    pub fn name(&self) -> &str {
        &self.file.name
    }

    /// The problem as written (after the preset merge and the `--set` overrides).
    pub fn file(&self) -> &ProblemFile {
        &self.file
    }

    /// The problem's baseline controller (the report's p:50 by default).
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// Where the problem came from: the overrides and the content hash.
    pub fn provenance(&self) -> &Provenance {
        &self.provenance
    }

    /// A changed copy of the problem, validated again (the changed content gets its own
    /// hash; the overrides are kept): how studies derive one problem from another.
    pub fn edited(&self, edit: impl FnOnce(&mut ProblemFile)) -> Result<Problem, KersError> {
        let mut file = self.file.clone();
        edit(&mut file);
        let mut p = Problem::from_file(file)?;
        p.provenance.overrides = self.provenance.overrides.clone();
        Ok(p)
    }

    /// An event problem (a `scenario`) or a lap problem (a `lap` section).
    pub fn kind(&self) -> ProblemKind {
        match self.file.lap {
            Some(_) => ProblemKind::Lap,
            None => ProblemKind::Event,
        }
    }

    /// Refuses a lap problem where an event is run (simulate, solve, tune, ...), naming
    /// the command that runs it.
    pub fn require_event(&self) -> Result<(), InputError> {
        match self.kind() {
            ProblemKind::Event => Ok(()),
            ProblemKind::Lap => Err(InputError::new(
                "PROBLEM",
                self.name(),
                format!(
                    "a lap problem (it has a lap section, no event scenario): run it with \
                     `kers-opt lap {}`; simulate, solve, tune, sweep, compare, pareto, \
                     closed-loop and design run event problems (kers-opt problems lists both)",
                    self.name()
                ),
            )),
        }
    }

    /// The event's scenario. A lap problem has none: it gets [`NO_SCENARIO`], which
    /// never reaches a result, since every event run starts at [`Problem::plant`] and
    /// that refuses a lap problem.
    pub(crate) fn scenario(&self) -> &Scenario {
        self.file.scenario.as_ref().unwrap_or(&NO_SCENARIO)
    }

    /// The plant for this problem's scenario, with optional CFT/gear overrides; refused
    /// for a lap problem.
    pub fn plant(
        &self,
        cft_index: Option<usize>,
        gear: Option<usize>,
    ) -> Result<Plant, InputError> {
        self.require_event()?;
        let sc = self.scenario();
        Plant::new(
            &self.file.params,
            sc.direction,
            self.file.formulation,
            sc.braking,
            cft_index.unwrap_or(sc.cft_index),
            gear.unwrap_or(sc.gear),
        )
    }

    /// The simulator set-up of this problem as written: from t = 0, with the lead-in
    /// before the trigger (in `plant`'s gear). For the scenario's own gear this is the
    /// report's run; combinations are compared from [`Problem::event_setup`].
    pub fn sim_setup(&self, plant: Plant) -> SimSetup {
        let sc = self.scenario();
        let p = &self.file.params;
        let mut setup = SimSetup {
            w_w0: kmh_to_m_s(sc.initial_speed_kmh) / p.wheel_radius_m,
            w_f0: rpm_to_rad_s(sc.initial_flywheel_rpm),
            trigger_s: sc.trigger_time_s,
            horizon_s: sc.horizon_s,
            actuator_time_constant_s: p.actuator.time_constant_s,
            rate_limit: None,
            power_cap_w: None,
            target_w_f: None,
            budget_j: None,
            kers_off_at: None,
            pre_trigger_cvt: None,
            locked_torque: sc.locked_torque_nm,
            locked_torque_profile: None,
            breakpoints: Vec::new(),
            kers_enabled: true,
            plant,
        };
        // The stated limits ("baseline" ones need a run first: `ConstraintSet::arm`).
        self.constraint_set(self.goal().ok(), None).arm(&mut setup);
        setup
    }

    /// The set-up of the event alone, from the trigger state (no lead-in; t = 0 is the
    /// trigger): what every combination of `solve`, `tune` and `compare` runs.
    /// A fixed-window objective (max-recovery, max-boost) runs exactly to its window,
    /// where its value is read.
    pub fn event_setup(&self, plant: Plant, at: &TriggerState) -> SimSetup {
        let horizon_s = self.event_time_limit(self.file.objective);
        let written = self.sim_setup(plant);
        SimSetup {
            w_w0: at.w_w,
            w_f0: at.w_f,
            trigger_s: 0.0,
            horizon_s,
            // The ratio the CVT held through the lead-in, as in the run as written.
            pre_trigger_cvt: Some(written.pre_trigger_ratio()),
            ..written
        }
    }

    /// The state at the trigger (docs/model.md §5): the lead-in, if there is one, is run in
    /// the scenario's own gear and ratio, once; every combination starts from it.
    pub fn trigger_state(&self) -> Result<TriggerState, KersError> {
        let setup = self.sim_setup(self.plant(None, None)?);
        let (w_w, w_f) = lead_in(&setup, &self.sim_options(None))
            .map_err(|e| KersError::integration("the lead-in before the trigger", e))?;
        if w_w <= 0.0 && self.scenario().trigger_time_s > 0.0 {
            // Nothing to recover or boost: the car is at rest when the KERS would engage.
            let sc = self.scenario();
            return Err(KersError::Input(InputError::range(
                "scenario.trigger_time_s",
                sc.trigger_time_s,
                &format!(
                    "a trigger before the car stops: from {:.1} km/h in gear {} the lead-in \
                     brings it to rest first (an earlier trigger, or a higher initial speed)",
                    sc.initial_speed_kmh, sc.gear
                ),
            )));
        }
        Ok(TriggerState { w_w, w_f })
    }

    /// Whether `plant`'s gear is admissible at wheel speed `w_w` (docs/model.md §5).
    pub fn admissible(plant: &Plant, w_w: f64) -> Result<(), Inadmissible> {
        let w_e = plant.engine_speed(w_w);
        if w_e <= plant.engine_speed_max * (1.0 + 1e-12) {
            return Ok(());
        }
        Err(Inadmissible {
            gear: plant.gear,
            speed_kmh: m_s_to_kmh(w_w * plant.wheel_radius),
            engine_rpm: rad_s_to_rpm(w_e),
            limit_rpm: rad_s_to_rpm(plant.engine_speed_max),
        })
    }

    /// The gears admissible at wheel speed `w_w`, as "4–7" for a message.
    pub fn admissible_gears(&self, w_w: f64) -> String {
        let ok: Vec<usize> = (1..=self.file.params.gear_ratios.len())
            .filter(|&g| {
                self.plant(None, Some(g))
                    .is_ok_and(|p| Self::admissible(&p, w_w).is_ok())
            })
            .collect();
        match (ok.first(), ok.last()) {
            (Some(a), Some(b)) if a == b => format!("gear {a}"),
            (Some(a), Some(b)) if b - a + 1 == ok.len() => format!("gears {a} to {b}"),
            (Some(_), Some(_)) => format!(
                "gears {}",
                ok.iter()
                    .map(|g| g.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            _ => "no gear".into(),
        }
    }

    /// The plant of (`cft`, `gear`), refused as bad input when the gear is not admissible
    /// at the trigger speed: what `simulate` runs.
    pub fn admissible_plant(
        &self,
        cft: Option<usize>,
        gear: Option<usize>,
        at: &TriggerState,
    ) -> Result<Plant, InputError> {
        let plant = self.plant(cft, gear)?;
        Self::admissible(&plant, at.w_w).map_err(|e| {
            InputError::new(
                if gear.is_some() {
                    "--gear"
                } else {
                    "scenario.gear"
                },
                plant.gear.to_string(),
                format!(
                    "{e}; at this speed the admissible gears are {}",
                    self.admissible_gears(at.w_w)
                ),
            )
        })?;
        Ok(plant)
    }

    /// The target flywheel speed of the event, rad/s: `target_flywheel_fraction` of
    /// w_f,max, by default full charge or the discharge end (docs/model.md §7).
    pub fn target_w_f(&self) -> f64 {
        let f = &self.file;
        let frac = f
            .target_flywheel_fraction
            .unwrap_or(match self.scenario().direction {
                Direction::Charge => 1.0,
                Direction::Discharge => f.params.discharge_end_fraction,
            });
        frac * f.params.flywheel_max_rad_s()
    }

    /// How long the event may last after the trigger, s: the window of a windowed
    /// objective (where its value is read), else the scenario's horizon.
    pub fn event_time_limit(&self, goal: Option<Objective>) -> f64 {
        match (goal.is_some_and(Objective::windowed), self.file.window_s) {
            (true, Some(w)) => w,
            _ => self.scenario().horizon_s,
        }
    }

    /// The problem's objective; an error naming `objective` when it has none.
    pub fn goal(&self) -> Result<Objective, InputError> {
        self.file.objective.ok_or_else(|| {
            InputError::new(
                "objective",
                "null",
                "this problem has no objective: use min-time, min-dissipation, max-recovery or \
                 max-boost (or one of the built-in min-time-charge, ...)",
            )
        })
    }

    /// Does a constraint of this problem read "baseline" (computed from a run of the
    /// baseline controller, docs/model.md §7)?
    pub fn needs_baseline(&self) -> bool {
        let c = &self.file.constraints;
        matches!(c.lockup_deadline_s, Some(Limit::Baseline(_)))
            || matches!(c.clutch_energy_budget_j, Some(Limit::Baseline(_)))
    }

    /// The one constraint set (docs/model.md §5): every constraint the problem states, with
    /// "baseline" resolved from `baseline`, the run of the baseline controller on the
    /// same combination (a "baseline" limit without it is left out). `goal` None: the
    /// event's own target (a problem without an objective still has one).
    pub fn constraint_set(
        &self,
        goal: Option<Objective>,
        baseline: Option<&SimResult>,
    ) -> ConstraintSet {
        let c = &self.file.constraints;
        let resolve = |l: Option<Limit>, from: fn(&SimResult) -> Option<f64>| match l {
            Some(Limit::Value(v)) => Some(v),
            Some(Limit::Baseline(_)) => baseline.and_then(from),
            None => None,
        };
        ConstraintSet {
            rate_limit: c.rate_limit,
            clutch_energy_budget_j: resolve(c.clutch_energy_budget_j, |r| Some(r.slip_loss_j)),
            lockup_deadline_s: resolve(c.lockup_deadline_s, |r| r.lockup_time_s),
            smooth_lockup_force_n: c.smooth_lockup_force_n,
            power_cap_w: c.power_cap_w,
            target_w_f: goal
                .is_none_or(Objective::has_target)
                .then(|| self.target_w_f()),
            horizon_s: self.event_time_limit(goal),
        }
    }

    /// The simulator options of the problem's `integrator` section, recording a sample
    /// every `record_dt` s (`None`: no trajectory).
    pub fn sim_options(&self, record_dt: Option<f64>) -> SimOptions {
        SimOptions {
            rtol: self.file.integrator.rtol,
            max_steps: self.file.integrator.max_steps,
            record_dt,
        }
    }
}

/// The built-in problem of that name, if any.
pub fn builtin_text(name: &str) -> Option<&'static str> {
    BUILTIN
        .iter()
        .find(|(n, _, _)| *n == name)
        .map(|(_, _, t)| *t)
}

fn builtin_names() -> String {
    BUILTIN
        .iter()
        .map(|(n, _, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

/// PROBLEM as a file: `None` for a built-in name (which is read first, whatever files
/// exist), else the path.
pub fn problem_file(spec: &str) -> Option<&std::path::Path> {
    builtin_text(spec)
        .is_none()
        .then(|| std::path::Path::new(spec))
}

/// Reads PROBLEM: a built-in name, or a path to a JSON file.
pub fn read_problem_text(spec: &str) -> Result<(String, String), KersError> {
    if let Some(text) = builtin_text(spec) {
        return Ok((text.to_string(), format!("built-in problem '{spec}'")));
    }
    let path = std::path::Path::new(spec);
    if path.is_dir() {
        return Err(InputError::new(
            "PROBLEM",
            spec,
            "a folder, not a problem file: name a .json file or a built-in problem",
        )
        .into());
    }
    if path.exists() {
        let text = std::fs::read_to_string(path)
            .map_err(|e| KersError::io(format!("reading {spec}"), e))?;
        return Ok((text, spec.to_string()));
    }
    Err(InputError::new(
        "PROBLEM",
        spec,
        format!(
            "not a built-in problem ({}) nor an existing file",
            builtin_names()
        ),
    )
    .into())
}

/// A relative `lap.track` path in a problem file names a race line beside the file (as
/// `--track` and `--set lap.track=` name one from the working folder): it is joined to
/// the file's folder. `origin` is the file's path when the text was read from one.
fn track_beside_the_file(v: &mut Value, origin: &str) {
    let file = std::path::Path::new(origin);
    let Some(dir) = file.parent().filter(|_| file.is_file()) else {
        return;
    };
    let Some(track) = v.pointer_mut("/lap/track") else {
        return;
    };
    let Some(t) = track.as_str() else { return };
    let built_in = crate::lap::track::BUILT_IN.iter().any(|(n, _)| *n == t);
    if !built_in && std::path::Path::new(t).is_relative() && !dir.as_os_str().is_empty() {
        *track = Value::String(dir.join(t).to_string_lossy().into_owned());
    }
}

/// A lap problem with a scenario is refused before the scenario's own fields are
/// checked: it is an event's field, not an incomplete one.
fn refuse_lap_scenario(v: &Value) -> Result<(), InputError> {
    match (v.get("lap"), v.get("scenario")) {
        (Some(l), Some(sc)) if !l.is_null() && !sc.is_null() => Err(InputError::new(
            "scenario",
            shape::shown(sc),
            format!(
                "a field of event problems; a lap problem (it has a lap section, and \
                 kers-opt lap runs it) reads only {}: leave it out",
                lap::LAP_FIELDS.join(", ")
            ),
        )),
        _ => Ok(()),
    }
}

/// Parses and validates a problem from its text, with `--set KEY=VALUE` overrides.
pub fn parse_problem(text: &str, origin: &str, overrides: &[String]) -> Result<Problem, KersError> {
    let mut v = shape::parse(text, origin)?;
    if !v.is_object() {
        return Err(InputError::new(
            "",
            shape::shown(&v),
            format!(
                "a problem file must be a JSON object {{\"name\": ..., \"scenario\": {{...}}, \
                 ...}}, got {}",
                shape::given(&v)
            ),
        )
        .into());
    }
    if let Some(o) = v.as_object_mut() {
        o.remove("$schema");
    }
    track_beside_the_file(&mut v, origin);
    for o in overrides {
        refuse_element_override(&v, o)?;
        apply_override(&mut v, o)?;
    }
    refuse_lap_scenario(&v)?;
    let schema = cached_schema();
    with_preset(&mut v, schema)?;
    shape::check(&v, schema, "a problem file")?;
    let file: ProblemFile = serde_path_to_error::deserialize(&v).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner().to_string();
        KersError::Input(InputError::new(
            if path == "." { String::new() } else { path },
            "",
            inner,
        ))
    })?;
    let mut problem = Problem::from_file(file)?;
    problem.provenance.overrides = overrides.to_vec();
    Ok(problem)
}

/// Replaces the problem's `params` (overrides of its preset) by the preset with the
/// overrides merged in: every parameter written out.
fn with_preset(v: &mut Value, schema: &Value) -> Result<(), KersError> {
    let preset: Preset = match v.get("preset") {
        None => Preset::Default,
        Some(p) => {
            shape::check_as(p, &schema["properties"]["preset"], schema, "preset")?;
            serde_json::from_value(p.clone()).map_err(|e| KersError::Parse(e.to_string()))?
        }
    };
    let mut params = serde_json::to_value(Params::preset(preset))
        .map_err(|e| KersError::Parse(e.to_string()))?;
    if let Some(over) = v.get("params") {
        if !over.is_object() {
            return Err(InputError::new(
                "params",
                shape::shown(over),
                format!(
                    "must be an object {{...}} of parameter overrides, got {}",
                    shape::given(over)
                ),
            )
            .into());
        }
        merge(&mut params, over);
    }
    v["params"] = params;
    Ok(())
}

/// `--set` of an array element (`params.cft_ratios.3=0.5`) is refused: an array is set
/// whole. The message shows how, with the array's values (the element replaced).
fn refuse_element_override(v: &Value, spec: &str) -> Result<(), InputError> {
    let Some((key, raw)) = spec.split_once('=') else {
        return Ok(());
    };
    let parts: Vec<&str> = key.trim().split('.').collect();
    let Some(i) = parts.iter().position(|p| p.parse::<usize>().is_ok()) else {
        return Ok(());
    };
    let mut view = v.clone();
    if i == 0 || with_preset(&mut view, cached_schema()).is_err() {
        return Ok(());
    }
    let array = parts[..i].iter().try_fold(&view, |at, p| at.get(p));
    let Some(Value::Array(current)) = array else {
        return Ok(());
    };
    let name = parts[..i].join(".");
    let mut example = current.clone();
    let how = match example.get_mut(parts[i].parse::<usize>().unwrap_or(usize::MAX)) {
        Some(element) if i + 1 == parts.len() => {
            *element = serde_json::from_str(raw).unwrap_or_else(|_| Value::String(raw.into()));
            format!(
                "with element {} replaced: --set '{name}={}'",
                parts[i],
                Value::Array(example)
            )
        }
        _ => format!(
            "it holds {} elements, {}: --set '{name}=[...]'",
            current.len(),
            ellipsize(&Value::Array(current.clone()).to_string(), 200)
        ),
    };
    Err(InputError::new(
        "--set",
        spec,
        format!("{name} is an array, which is set whole, not element by element; {how}"),
    ))
}

/// FNV-1a 64 of the problem's canonical JSON (after overrides and the preset merge), as
/// 16 hex digits: the same content gives the same hash on every machine.
pub fn content_hash(file: &ProblemFile) -> String {
    let text = serde_json::to_string(file).unwrap_or_default();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Loads PROBLEM (built-in name or path) with overrides.
pub fn load_problem(spec: &str, overrides: &[String]) -> Result<Problem, KersError> {
    let (text, origin) = read_problem_text(spec)?;
    parse_problem(&text, &origin, overrides)
}

/// Deep merge: objects merge key by key, anything else replaces.
fn merge(base: &mut Value, over: &Value) {
    match (base, over) {
        (Value::Object(b), Value::Object(o)) => {
            for (k, ov) in o {
                match b.get_mut(k) {
                    Some(bv) if bv.is_object() && ov.is_object() => merge(bv, ov),
                    _ => {
                        b.insert(k.clone(), ov.clone());
                    }
                }
            }
        }
        (b, o) => *b = o.clone(),
    }
}

/// Applies `KEY=VALUE`, KEY a dotted JSON path; VALUE parsed as JSON, else as a string.
pub fn apply_override(v: &mut Value, spec: &str) -> Result<(), InputError> {
    let (key, raw) = spec
        .split_once('=')
        .ok_or_else(|| InputError::new("--set", spec, "KEY=VALUE, e.g. params.mass_kg=800"))?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(|s| s.is_empty()) {
        return Err(InputError::new(
            "--set",
            spec,
            "KEY is a dotted path such as scenario.gear",
        ));
    }
    let value: Value = match serde_json::from_str(raw) {
        Ok(v) => v,
        // NaN, inf and 1e400 are numbers to Rust but not to JSON: refuse them here, with
        // the key, rather than as a string where a number was expected.
        Err(_) if raw.trim().parse::<f64>().is_ok_and(|x| !x.is_finite()) => {
            return Err(InputError::new(
                key,
                raw,
                "must be a finite number (JSON has no NaN or infinity)",
            ))
        }
        Err(_) => Value::String(raw.to_string()),
    };
    let mut cur = v;
    let parts: Vec<&str> = key.split('.').collect();
    for (i, part) in parts.iter().enumerate() {
        let what = shape::given(cur);
        let obj = cur.as_object_mut().ok_or_else(|| {
            InputError::new(
                "--set",
                spec,
                format!(
                    "{} is {what}, which has no fields; KEY is the dotted path of a field, \
                     e.g. params.clutch.friction_coefficient",
                    parts[..i].join(".")
                ),
            )
        })?;
        if i + 1 == parts.len() {
            obj.insert(part.to_string(), value);
            return Ok(());
        }
        cur = obj
            .entry(part.to_string())
            .or_insert_with(|| Value::Object(Default::default()));
    }
    Ok(())
}

/// [`schema`], built once: every problem parsed is checked against it.
fn cached_schema() -> &'static Value {
    static SCHEMA: std::sync::OnceLock<Value> = std::sync::OnceLock::new();
    SCHEMA.get_or_init(schema)
}

/// The JSON Schema of problem files. `params` holds overrides of the preset, so no
/// parameter is required there.
pub fn schema() -> Value {
    let mut s = serde_json::to_value(schemars::schema_for!(ProblemFile))
        .expect("a schema serialises to JSON");
    if let Some(req) = s.get_mut("required").and_then(Value::as_array_mut) {
        req.retain(|r| r != "params");
    }
    // An event problem has a scenario; a lap problem (a lap section) has none.
    if let Some(root) = s.as_object_mut() {
        root.insert("if".into(), serde_json::json!({"required": ["lap"]}));
        root.insert(
            "then".into(),
            serde_json::json!({"not": {"required": ["scenario"]}}),
        );
        root.insert("else".into(), serde_json::json!({"required": ["scenario"]}));
    }
    if let Some(props) = s.get_mut("properties").and_then(Value::as_object_mut) {
        props.insert(
            "$schema".into(),
            serde_json::json!({
                "description": "Optional: where editors find this schema (problems/schema.json); ignored by kers-opt.",
                "type": "string"
            }),
        );
    }
    // Every type reachable from `Params` (its sub-structs, whatever they are called).
    let params_types = s
        .get("$defs")
        .map(|defs| reachable_defs(defs, "Params"))
        .unwrap_or_default();
    if let Some(defs) = s.get_mut("$defs").and_then(Value::as_object_mut) {
        for n in &params_types {
            if let Some(o) = defs.get_mut(n).and_then(Value::as_object_mut) {
                o.remove("required");
            }
        }
    }
    s
}

/// `root` and every `$defs` entry its definition refers to, directly or not.
fn reachable_defs(defs: &Value, root: &str) -> Vec<String> {
    fn refs(v: &Value, out: &mut Vec<String>) {
        match v {
            Value::Object(m) => {
                if let Some(r) = m.get("$ref").and_then(Value::as_str) {
                    out.push(r.trim_start_matches("#/$defs/").to_string());
                }
                m.values().for_each(|c| refs(c, out));
            }
            Value::Array(a) => a.iter().for_each(|c| refs(c, out)),
            _ => {}
        }
    }
    let mut seen = vec![root.to_string()];
    let mut i = 0;
    while i < seen.len() {
        let mut found = Vec::new();
        if let Some(d) = defs.get(&seen[i]) {
            refs(d, &mut found);
        }
        for f in found {
            if !seen.contains(&f) {
                seen.push(f);
            }
        }
        i += 1;
    }
    seen
}
