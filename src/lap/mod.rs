//! The lap (docs/lap.md): a closed race line, the car on it as a quasi-steady-state
//! point mass, the speed profile of a flying lap, and the KERS driven over it by a
//! strategy under the rules.
//!
//! [`track`] reads and checks race lines and gives their curvature; [`car`] is the car
//! of docs/model.md §2 with what a lap adds (downforce, tyres, rolling resistance), its
//! engine and inertia taken from the same [`Plant`](crate::model::plant::Plant) as
//! every event; [`qss`] is the forward–backward speed profile and the lap time;
//! [`settings`] the lap section of a problem file; [`result`] what a run gives.

pub mod car;
pub mod qss;
pub mod result;
pub mod settings;
pub mod track;

pub use car::{LapCar, LapCarParams};
pub use qss::{speed_profile, SpeedProfile};
pub use result::LapResult;
pub use settings::{LapSettings, Mode, Strategy};
pub use track::Track;

use crate::error::{InputError, KersError};
use crate::model::params::Params;

/// A checked lap problem: the car, the race line, the rules and the mode.
#[derive(Debug, Clone)]
pub struct LapProblem {
    name: String,
    params: Params,
    power_cap_w: f64,
    settings: LapSettings,
    track: Track,
    car: LapCar,
}

impl LapProblem {
    /// The lap of `params` on `track` under `settings`, with the rules' power limit
    /// `power_cap_w` (the problem's `constraints.power_cap_w`, required on a lap).
    pub fn new(
        name: &str,
        params: &Params,
        power_cap_w: Option<f64>,
        settings: LapSettings,
        track: Track,
    ) -> Result<LapProblem, InputError> {
        settings.validate()?;
        let cap = power_cap(power_cap_w)?;
        let car = LapCar::new(params, settings.car)?;
        Ok(LapProblem {
            name: name.to_string(),
            params: params.clone(),
            power_cap_w: cap,
            settings,
            track,
            car,
        })
    }

    /// The problem's name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// The event model's parameters (docs/model.md §2).
    pub fn params(&self) -> &Params {
        &self.params
    }
    /// The rules' power at the driveline, W.
    pub fn power_cap_w(&self) -> f64 {
        self.power_cap_w
    }
    /// The lap section.
    pub fn settings(&self) -> &LapSettings {
        &self.settings
    }
    /// The race line.
    pub fn track(&self) -> &Track {
        &self.track
    }
    /// The car on the lap.
    pub fn car(&self) -> &LapCar {
        &self.car
    }
}

/// The rules' power limit of a lap, checked: `constraints.power_cap_w` is required on a
/// lap, more than 0 and at most 1e6 W.
pub fn power_cap(power_cap_w: Option<f64>) -> Result<f64, InputError> {
    let cap = power_cap_w.ok_or_else(|| {
        InputError::new(
            "constraints.power_cap_w",
            "null",
            "a lap needs the rules' power limit at the driveline, W (the 2009 rules: 60000)",
        )
    })?;
    if !(cap.is_finite() && cap > 0.0 && cap <= 1e6) {
        return Err(InputError::range(
            "constraints.power_cap_w",
            cap,
            "more than 0 and at most 1e6 W on a lap (the 2009 rules: 60000)",
        ));
    }
    Ok(cap)
}

/// Watches a lap run (progress bars are observers); every method has a default that
/// does nothing.
pub trait LapObserver: Sync {
    /// `strategy` starts.
    fn strategy(&self, _strategy: Strategy) {}
    /// `done` of `total` per-zone outcomes computed for the optimiser.
    fn outcomes(&self, _done: usize, _total: usize) {}
}

/// An observer that watches nothing.
pub struct Silent;
impl LapObserver for Silent {}

/// Runs `strategies` on the lap (each once; the lap without the KERS is always computed
/// as the reference) and gives their results in [`Strategy::ALL`]'s order.
pub fn run(
    problem: &LapProblem,
    strategies: &[Strategy],
    observer: &dyn LapObserver,
) -> Result<LapResult, KersError> {
    run_reusing(problem, strategies, observer, &Reuse::default())
}

/// The optimiser's per-zone outcomes kept from one run to the next (a design study's
/// points): a point whose change leaves a zone's outcomes as they were (the mode, the
/// qualifying flywheel speed, the rules' energy where it leaves the optimiser's grid as it
/// was: at or above two thirds of a full flywheel) reuses them. The results are the same
/// as without it.
#[derive(Default)]
pub struct Reuse(engine::Cache);

/// [`run`], reusing and adding to `reuse`.
pub fn run_reusing(
    problem: &LapProblem,
    strategies: &[Strategy],
    observer: &dyn LapObserver,
    reuse: &Reuse,
) -> Result<LapResult, KersError> {
    engine::run(problem, strategies, observer, &reuse.0)
}

mod engine;

/// Laps a race lap is marched at most to reach its periodic state (the stored energy at
/// the line the same, to 1 J, lap after lap).
pub const MAX_LAPS: usize = 40;
