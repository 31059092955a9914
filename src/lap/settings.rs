//! The lap section of a problem file (docs/lap.md): the track, the car's lap
//! parameters, the rules and the mode. SI units; the power limit is the problem's
//! `constraints.power_cap_w`.

use serde::{Deserialize, Serialize};

use crate::error::InputError;
use crate::lap::car::LapCarParams;

/// Race (a periodic lap: the flywheel's state at the line is the same at the lap's start
/// and end) or qualifying (the lap starts at the line with a given flywheel speed).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema, Default,
)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// A lap of a race: periodic in speed and in the flywheel's state.
    #[default]
    Race,
    /// A flying lap started with the flywheel at `qualifying_flywheel_fraction` of w_f,max.
    Qualifying,
}

impl Mode {
    /// The mode as problem files and reports write it.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Race => "race",
            Mode::Qualifying => "qualifying",
        }
    }
}

/// How a lap's KERS is driven: the baselines, the lossless bound and the optimum of
/// docs/lap.md.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    Serialize,
    Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum Strategy {
    /// No KERS: the flying lap of the car alone.
    None,
    /// First come, first boost: full power from the first acceleration zone until the
    /// lap's energy is used.
    Fcfb,
    /// Longest time to the next brake point first.
    Lbp,
    /// Lowest speed first.
    Ls,
    /// A lossless source under the rules' power and energy in place of the flywheel: a
    /// bound.
    Ideal,
    /// The lap time minimised over the per-zone decisions.
    Optimal,
}

impl Strategy {
    /// Every strategy, in the order reports list them.
    pub const ALL: [Strategy; 6] = [
        Strategy::None,
        Strategy::Fcfb,
        Strategy::Lbp,
        Strategy::Ls,
        Strategy::Ideal,
        Strategy::Optimal,
    ];

    /// The strategy as the command line and reports write it.
    pub fn name(self) -> &'static str {
        match self {
            Strategy::None => "none",
            Strategy::Fcfb => "fcfb",
            Strategy::Lbp => "lbp",
            Strategy::Ls => "ls",
            Strategy::Ideal => "ideal",
            Strategy::Optimal => "optimal",
        }
    }

    /// One line on what the strategy does.
    pub fn describe(self) -> &'static str {
        match self {
            Strategy::None => "no KERS",
            Strategy::Fcfb => "first come, first boost",
            Strategy::Lbp => "longest time to the next brake point first",
            Strategy::Ls => "lowest speed first",
            Strategy::Ideal => "lossless source under the rules' power and energy (a bound)",
            Strategy::Optimal => "lap time minimised over the zones' decisions",
        }
    }

    /// The rule-based strategies a lap simulator offers (every one but ideal and optimal).
    pub fn is_baseline(self) -> bool {
        matches!(
            self,
            Strategy::None | Strategy::Fcfb | Strategy::Lbp | Strategy::Ls
        )
    }
}

impl std::str::FromStr for Strategy {
    type Err = InputError;
    fn from_str(s: &str) -> Result<Strategy, InputError> {
        Strategy::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                InputError::new(
                    "--strategy",
                    s,
                    "one of optimal, none, fcfb, lbp, ls, ideal",
                )
            })
    }
}

/// The lap section of a problem file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct LapSettings {
    /// A built-in race line (`monza`, `kers-opt problems` lists them) or the path of a
    /// CSV file in the TUM racetrack-database format.
    pub track: String,
    /// Width of the curvature's moving average, m.
    pub curvature_window_m: f64,
    /// What the car needs on a lap beyond docs/model.md §2.
    pub car: LapCarParams,
    /// The rules' limit on the energy released to the driveline in one lap, J.
    pub energy_per_lap_j: f64,
    /// Race (periodic) or qualifying (started with the flywheel at
    /// `qualifying_flywheel_fraction`).
    pub mode: Mode,
    /// The flywheel's speed at the start of a qualifying lap, as a fraction of w_f,max.
    pub qualifying_flywheel_fraction: f64,
    /// Spin-down loss of the flywheel in its vacuum housing, W.
    pub spin_down_w: f64,
    /// Levels of stored energy in the optimiser's grid, from empty to full.
    pub energy_levels: usize,
    /// Candidate points where a deployment may start in each acceleration zone.
    pub deploy_starts: usize,
}

impl Default for LapSettings {
    fn default() -> Self {
        LapSettings {
            track: "monza".into(),
            curvature_window_m: crate::lap::track::DEFAULT_SMOOTHING_M,
            car: LapCarParams::default(),
            energy_per_lap_j: 400e3,
            mode: Mode::Race,
            qualifying_flywheel_fraction: 1.0,
            spin_down_w: 0.0,
            energy_levels: 33,
            deploy_starts: 4,
        }
    }
}

impl LapSettings {
    /// Checks every field but the track, which [`crate::lap::LapProblem`] reads.
    pub fn validate(&self) -> Result<(), InputError> {
        let range = |field: &str, v: f64, lo: f64, hi: f64, what: &str| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(InputError::range(&format!("lap.{field}"), v, what))
            }
        };
        if self.track.trim().is_empty() {
            return Err(InputError::new(
                "lap.track",
                "",
                "a built-in race line (kers-opt problems lists them) or a CSV path",
            ));
        }
        range(
            "curvature_window_m",
            self.curvature_window_m,
            0.0,
            200.0,
            "0 to 200 m (0: the raw three-point curvature)",
        )?;
        self.car.validate("lap.car")?;
        range(
            "energy_per_lap_j",
            self.energy_per_lap_j,
            0.0,
            1e8,
            "0 to 1e8 J (the 2009 rules: 400000)",
        )?;
        range(
            "qualifying_flywheel_fraction",
            self.qualifying_flywheel_fraction,
            0.0,
            1.0,
            "0 to 1 of w_f,max",
        )?;
        range("spin_down_w", self.spin_down_w, 0.0, 1e5, "0 to 100000 W")?;
        let count = |field: &str, v: usize, lo: usize, hi: usize| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(InputError::new(
                    format!("lap.{field}"),
                    v.to_string(),
                    format!("{lo} to {hi}"),
                ))
            }
        };
        count("energy_levels", self.energy_levels, 3, 201)?;
        count("deploy_starts", self.deploy_starts, 1, 20)
    }
}
