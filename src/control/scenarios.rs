//! The plants a closed loop runs against: the nominal one, the tuner's 27 robust
//! scenarios (mu_d ±20 %, mass ±5 %, trigger speed ±10 %), or a file that can also set an
//! actuator time constant and speed-sensor noise.

use serde::Deserialize;

use crate::control::noise::SensorNoise;
use crate::error::{InputError, KersError};
use crate::model::plant::Plant;
use crate::problem::constraints::ConstraintSet;
use crate::problem::shape::{check, given, parse};
use crate::problem::{Problem, TriggerState};
use crate::sim::simulate::SimSetup;

/// One scenario as a file states it; every field may be left out.
#[derive(Debug, Clone, PartialEq, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// A name for the tables; default: the factors.
    #[serde(default)]
    pub name: Option<String>,
    /// True mu_d over the nominal, 0.1 to 10.
    #[serde(default = "one")]
    pub friction_factor: f64,
    /// True vehicle mass over the nominal, 0.1 to 10.
    #[serde(default = "one")]
    pub mass_factor: f64,
    /// True wheel speed at the trigger over the nominal, 0.1 to 2.
    #[serde(default = "one")]
    pub speed_factor: f64,
    /// The actuator's first-order time constant, s (0 to 1 s); default: the problem's
    /// `params.actuator.time_constant_s` behind a rate limit, none without one.
    #[serde(default)]
    pub actuator_time_constant_s: Option<f64>,
    /// Standard deviation of the wheel-speed sensor's white noise, rad/s.
    #[serde(default)]
    pub wheel_speed_noise_rad_s: f64,
    /// Standard deviation of the flywheel-speed sensor's white noise, rad/s.
    #[serde(default)]
    pub flywheel_speed_noise_rad_s: f64,
}

fn one() -> f64 {
    1.0
}

/// The shape of a scenario file, for messages.
const SHAPE: &str = "{\"scenarios\": [{\"name\": \"hot clutch\", \"friction_factor\": 0.8}, ...]}";

/// A scenario file: `{"scenarios": [ {...}, ... ]}`.
#[derive(Debug, Clone, PartialEq, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    scenarios: Vec<ScenarioSpec>,
}

impl ScenarioSpec {
    fn factors(fk: f64, fm: f64, fv: f64) -> ScenarioSpec {
        ScenarioSpec {
            name: None,
            friction_factor: fk,
            mass_factor: fm,
            speed_factor: fv,
            actuator_time_constant_s: None,
            wheel_speed_noise_rad_s: 0.0,
            flywheel_speed_noise_rad_s: 0.0,
        }
    }

    fn label(&self) -> String {
        self.name.clone().unwrap_or_else(|| {
            format!(
                "mu x{} m x{} v x{}",
                self.friction_factor, self.mass_factor, self.speed_factor
            )
        })
    }

    fn validate(&self, at: &str) -> Result<(), InputError> {
        let check = |field: &str, v: f64, lo: f64, hi: f64, allowed: &str| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                let allowed = format!("must be {allowed}");
                Err(InputError::range(&format!("{at}.{field}"), v, &allowed))
            }
        };
        check(
            "friction_factor",
            self.friction_factor,
            0.1,
            10.0,
            "0.1 to 10",
        )?;
        check("mass_factor", self.mass_factor, 0.1, 10.0, "0.1 to 10")?;
        check("speed_factor", self.speed_factor, 0.1, 2.0, "0.1 to 2")?;
        if let Some(t) = self.actuator_time_constant_s {
            // Below 0.1 ms the lag is stiff for the explicit integrator and no different
            // from a direct actuator at a 1 ms sample.
            check("actuator_time_constant_s", t, 1e-4, 1.0, "1e-4 to 1 s")?;
        }
        let noise = "0 to 1000 rad/s";
        check(
            "wheel_speed_noise_rad_s",
            self.wheel_speed_noise_rad_s,
            0.0,
            1e3,
            noise,
        )?;
        check(
            "flywheel_speed_noise_rad_s",
            self.flywheel_speed_noise_rad_s,
            0.0,
            1e3,
            noise,
        )
    }
}

/// The default speed-sensor noise of `robust+noise`: standard deviations of the wheel and
/// flywheel speeds, rad/s (about 0.02 % and 0.01 % of their speeds at a 300 km/h charge).
pub const DEFAULT_NOISE_RAD_S: (f64, f64) = (0.05, 0.5);

/// Which plants to run against.
#[derive(Debug, Clone, PartialEq)]
pub enum ScenarioSet {
    /// The nominal plant alone.
    Nominal,
    /// The tuner's 27: mu_d x {0.8, 1, 1.2}, mass x {0.95, 1, 1.05}, trigger speed
    /// x {0.9, 1, 1.1}.
    Robust,
    /// The robust 27 with the default sensor noise ([`DEFAULT_NOISE_RAD_S`]).
    RobustNoisy,
    /// Scenarios from a file.
    File(Vec<ScenarioSpec>),
}

impl ScenarioSet {
    /// The set of that name: `nominal`, `robust` or `robust+noise`.
    fn named(s: &str) -> Option<ScenarioSet> {
        match s {
            "nominal" => Some(ScenarioSet::Nominal),
            "robust" => Some(ScenarioSet::Robust),
            "robust+noise" => Some(ScenarioSet::RobustNoisy),
            _ => None,
        }
    }

    /// The scenario file `s` names; `None` for a named set (whatever files exist).
    pub fn file(s: &str) -> Option<&std::path::Path> {
        Self::named(s).is_none().then(|| std::path::Path::new(s))
    }

    /// `nominal`, `robust`, `robust+noise`, or a path to a scenario file.
    pub fn parse(s: &str) -> Result<ScenarioSet, KersError> {
        if let Some(set) = Self::named(s) {
            return Ok(set);
        }
        let refuse = |why: String| {
            InputError::new(
                "--scenarios",
                s,
                format!("nominal, robust, robust+noise, or a scenario file; {why}"),
            )
        };
        if std::path::Path::new(s).is_dir() {
            return Err(refuse("this is a folder".into()).into());
        }
        let text =
            std::fs::read_to_string(s).map_err(|e| refuse(format!("cannot read it: {e}")))?;
        Self::from_json(&text, s)
    }

    /// The scenarios of a scenario file's text; `origin` (its path) prefixes every
    /// error's field path.
    pub fn from_json(text: &str, origin: &str) -> Result<ScenarioSet, KersError> {
        Self::from_value(parse(text, origin)?, origin)
    }

    /// [`ScenarioSet::from_json`] on the content as a JSON value (Python's list of
    /// dicts); `origin`, when not empty, prefixes every error's field path.
    pub fn from_value(v: serde_json::Value, origin: &str) -> Result<ScenarioSet, KersError> {
        let within = |mut e: InputError| {
            e.path = match (origin, e.path.as_str()) {
                (o, "") => o.to_string(),
                ("", p) => p.to_string(),
                (o, p) => format!("{o}: {p}"),
            };
            KersError::Input(e)
        };
        if !v.is_object() {
            return Err(within(InputError::new(
                "",
                "",
                format!(
                    "the top level of a scenario file must be an object with \"scenarios\", \
                     the list of scenarios: {SHAPE}; this file is {} (to keep it, write \
                     {{\"scenarios\": ...}} around it)",
                    given(&v)
                ),
            )));
        }
        let schema = serde_json::to_value(schemars::schema_for!(ScenarioFile))
            .map_err(|e| KersError::Parse(e.to_string()))?;
        check(&v, &schema, "a scenario file").map_err(within)?;
        let f: ScenarioFile = serde_path_to_error::deserialize(&v).map_err(|e| {
            within(InputError::new(
                e.path().to_string(),
                "",
                format!("a scenario file {SHAPE}: {}", e.inner()),
            ))
        })?;
        if f.scenarios.is_empty() || f.scenarios.len() > 1000 {
            return Err(within(InputError::new(
                "scenarios",
                f.scenarios.len().to_string(),
                "must hold 1 to 1000 scenarios",
            )));
        }
        for (i, sc) in f.scenarios.iter().enumerate() {
            sc.validate(&format!("scenarios[{i}]")).map_err(within)?;
        }
        Ok(ScenarioSet::File(f.scenarios))
    }

    fn specs(&self) -> Vec<ScenarioSpec> {
        match self {
            ScenarioSet::Nominal => {
                let mut s = ScenarioSpec::factors(1.0, 1.0, 1.0);
                s.name = Some("nominal".into());
                vec![s]
            }
            ScenarioSet::RobustNoisy => ScenarioSet::Robust
                .specs()
                .into_iter()
                .map(|mut s| {
                    (s.wheel_speed_noise_rad_s, s.flywheel_speed_noise_rad_s) = DEFAULT_NOISE_RAD_S;
                    s
                })
                .collect(),
            ScenarioSet::Robust => {
                let mut v = Vec::new();
                for fk in [0.8, 1.0, 1.2] {
                    for fm in [0.95, 1.0, 1.05] {
                        for fv in [0.9, 1.0, 1.1] {
                            v.push(ScenarioSpec::factors(fk, fm, fv));
                        }
                    }
                }
                v
            }
            ScenarioSet::File(v) => v.clone(),
        }
    }

    /// The scenarios on combination (`cft`, `gear`) of `nominal`, each from the nominal
    /// trigger state `at` (its speed scaled), armed with the nominal constraint set `set`.
    pub fn build(
        &self,
        nominal: &Problem,
        cft: usize,
        gear: usize,
        at: &TriggerState,
        set: &ConstraintSet,
    ) -> Result<Vec<LoopScenario>, KersError> {
        let model = nominal.plant(Some(cft), Some(gear))?;
        self.specs()
            .into_iter()
            .enumerate()
            .map(|(i, spec)| LoopScenario::new(i, spec, nominal, &model, at, set))
            .collect()
    }
}

/// One true plant of a closed loop and its sensors.
#[derive(Debug, Clone)]
pub struct LoopScenario {
    /// Position in its set (the noise stream's index).
    pub index: usize,
    /// Its name in tables: the factors, or the file's name.
    pub name: String,
    /// The scenario as stated.
    pub spec: ScenarioSpec,
    /// The problem with the true parameters (mu_d and mass changed).
    pub problem: Problem,
    /// The true trigger state (the nominal one, its wheel speed scaled).
    pub at: TriggerState,
    /// The true plant's event from the trigger, armed with the nominal constraint set.
    pub setup: SimSetup,
    /// The controller's model: the nominal plant.
    pub model: Plant,
}

impl LoopScenario {
    fn new(
        index: usize,
        spec: ScenarioSpec,
        nominal: &Problem,
        model: &Plant,
        at: &TriggerState,
        set: &ConstraintSet,
    ) -> Result<LoopScenario, KersError> {
        spec.validate(&format!("scenarios[{index}]"))?;
        let problem = nominal
            .edited(|f| {
                f.params.clutch.friction_coefficient *= spec.friction_factor;
                f.params.mass_kg *= spec.mass_factor;
            })
            .map_err(|e| match e {
                // The product left the parameter's range: name the factor that did it.
                KersError::Input(ie) => KersError::Input(InputError::new(
                    format!("scenarios[{index}]"),
                    format!(
                        "friction_factor {}, mass_factor {}",
                        spec.friction_factor, spec.mass_factor
                    ),
                    format!("factors that keep the true plant valid ({ie})"),
                )),
                e => e,
            })?;
        let plant = problem.plant(Some(model.cft_index), Some(model.gear))?;
        let at = TriggerState {
            w_w: at.w_w * spec.speed_factor,
            w_f: at.w_f,
        };
        Problem::admissible(&plant, at.w_w).map_err(|e| {
            InputError::new(
                format!("scenarios[{index}].speed_factor"),
                spec.speed_factor.to_string(),
                e.to_string(),
            )
        })?;
        let mut setup = problem.event_setup(plant, &at);
        set.arm(&mut setup);
        if let Some(tau) = spec.actuator_time_constant_s {
            setup.actuator_time_constant_s = tau;
            // A lag without a rate limit: the actuator is a state of its own.
            setup.rate_limit.get_or_insert(f64::INFINITY);
        }
        Ok(LoopScenario {
            index,
            name: spec.label(),
            spec,
            problem,
            at,
            setup,
            model: model.clone(),
        })
    }

    /// The scenario's sensor noise for `seed`.
    pub fn noise(&self, seed: u64) -> SensorNoise {
        let s = &self.spec;
        SensorNoise::new(
            seed,
            self.index as u64,
            (s.wheel_speed_noise_rad_s, s.flywheel_speed_noise_rad_s),
        )
    }
}
