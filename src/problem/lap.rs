//! Lap problems (docs/lap.md): a problem file with a `lap` section, checked here and
//! turned into the [`LapProblem`] that `kers_opt::lap::run` drives.
//!
//! A lap problem reads `name`, `description`, `preset`, `params`,
//! `constraints.power_cap_w` (required) and `lap`. It has no `scenario`, and every other
//! field, which only an event uses, must be left out (or at its default): a value there
//! would be ignored by the lap, so it is refused instead.

use crate::error::{ellipsize, InputError, KersError};
use crate::lap::{self, LapProblem, Mode, Track};
use crate::model::plant::Formulation;
use crate::problem::{
    default_controller, parse_problem, read_problem_text, Choices, IntegratorSettings,
    MeshSettings, Problem, ProblemKind, SolverSettings, BUILTIN,
};

/// The fields of a problem file a lap problem reads; every other one is an event's.
pub const LAP_FIELDS: [&str; 6] = [
    "name",
    "description",
    "preset",
    "params",
    "constraints",
    "lap",
];

impl Problem {
    /// The lap problem on `track` (a built-in name or a CSV path; `None`: `lap.track`),
    /// its race line read and checked. Refused for an event problem.
    pub fn lap(&self, track: Option<&str>) -> Result<LapProblem, KersError> {
        let Some(settings) = &self.file.lap else {
            return Err(not_a_lap(self.name()).into());
        };
        let mut settings = settings.clone();
        let field = if track.is_some() {
            "--track"
        } else {
            "lap.track"
        };
        if let Some(t) = track {
            settings.track = t.to_string();
        }
        let built_in = crate::lap::track::BUILT_IN
            .iter()
            .any(|(n, _)| *n == settings.track);
        if !built_in && std::path::Path::new(&settings.track).is_dir() {
            return Err(InputError::new(
                field,
                settings.track.as_str(),
                "a folder, not a race line: name a CSV file or a built-in race line",
            )
            .into());
        }
        let line = Track::load(&settings.track, field, settings.curvature_window_m)?;
        Ok(LapProblem::new(
            self.name(),
            &self.file.params,
            self.file.constraints.power_cap_w,
            settings,
            line,
        )?)
    }

    /// The lap section and the power cap checked, and no event field stated (see the
    /// module's note).
    pub(super) fn validate_lap(&self) -> Result<(), InputError> {
        let f = &self.file;
        if let Some((field, value)) = self.event_field() {
            return Err(InputError::new(
                field,
                value,
                format!(
                    "a field of event problems; a lap problem (it has a lap section, and \
                     kers-opt lap runs it) reads only {}: leave it out",
                    LAP_FIELDS.join(", ")
                ),
            ));
        }
        if let Some(l) = &f.lap {
            l.validate()?;
        }
        lap::power_cap(f.constraints.power_cap_w).map(|_| ())
    }

    /// The first event field the problem states (a value other than its default), with
    /// its value as JSON.
    fn event_field(&self) -> Option<(&'static str, String)> {
        let f = &self.file;
        let c = &f.constraints;
        let stated = [
            ("scenario", f.scenario.is_some(), json(&f.scenario)),
            (
                "formulation",
                f.formulation != Formulation::Consistent,
                json(&f.formulation),
            ),
            (
                "controller",
                f.controller != default_controller(),
                json(&f.controller),
            ),
            (
                "integrator",
                f.integrator != IntegratorSettings::default(),
                json(&f.integrator),
            ),
            ("objective", f.objective.is_some(), json(&f.objective)),
            (
                "target_flywheel_fraction",
                f.target_flywheel_fraction.is_some(),
                json(&f.target_flywheel_fraction),
            ),
            ("window_s", f.window_s.is_some(), json(&f.window_s)),
            ("choices", f.choices != Choices::default(), json(&f.choices)),
            ("mesh", f.mesh != MeshSettings::default(), json(&f.mesh)),
            (
                "solver",
                f.solver != SolverSettings::default(),
                json(&f.solver),
            ),
            (
                "constraints.rate_limit",
                c.rate_limit.is_some(),
                json(&c.rate_limit),
            ),
            (
                "constraints.clutch_energy_budget_j",
                c.clutch_energy_budget_j.is_some(),
                json(&c.clutch_energy_budget_j),
            ),
            (
                "constraints.lockup_deadline_s",
                c.lockup_deadline_s.is_some(),
                json(&c.lockup_deadline_s),
            ),
            (
                "constraints.smooth_lockup_force_n",
                c.smooth_lockup_force_n.is_some(),
                json(&c.smooth_lockup_force_n),
            ),
        ];
        stated
            .into_iter()
            .find(|s| s.1)
            .map(|(field, _, value)| (field, ellipsize(&value, 60)))
    }
}

/// A value as its JSON text, for a message.
fn json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_default()
}

/// The built-in lap problems' names.
pub fn built_in_laps() -> Vec<&'static str> {
    BUILTIN
        .iter()
        .filter(|(_, _, text)| {
            serde_json::from_str::<serde_json::Value>(text).is_ok_and(|v| v.get("lap").is_some())
        })
        .map(|(n, _, _)| *n)
        .collect()
}

/// PROBLEM (a built-in name or a path) as a lap problem, with `--set` overrides and the
/// mode given apart (`--mode`, applied last as `lap.mode`); an event problem is refused,
/// naming the lap problems.
pub fn load_lap_problem(
    spec: &str,
    overrides: &[String],
    mode: Option<Mode>,
) -> Result<Problem, KersError> {
    let (text, origin) = read_problem_text(spec)?;
    let problem = parse_problem(&text, &origin, overrides)?;
    if problem.kind() != ProblemKind::Lap {
        return Err(not_a_lap(problem.name()).into());
    }
    let Some(mode) = mode else {
        return Ok(problem);
    };
    let mut all = overrides.to_vec();
    all.push(format!("lap.mode={}", mode.name()));
    parse_problem(&text, &origin, &all)
}

/// The refusal of an event problem where a lap is asked for, naming the lap problems.
pub fn not_a_lap(name: &str) -> InputError {
    InputError::new(
        "PROBLEM",
        name,
        format!(
            "an event problem (it has a scenario, no lap section); kers-opt lap runs a lap \
             problem: the built-in {}, or a file with a lap section (kers-opt init my-lap \
             --from lap)",
            built_in_laps().join(", ")
        ),
    )
}
