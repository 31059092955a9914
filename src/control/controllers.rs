//! Controllers of the sampled loop: the slip feedback laws of docs/model.md §6 run at the
//! sample rate, the optimal profile replayed open loop, and the two-degree-of-freedom
//! design (the optimal F_N(t) as feedforward plus a PI on the error to the optimal slip).

use crate::control::{Measurement, SampledController};
use crate::model::plant::Plant;
use crate::sim::controller::{ClutchController, ForceProfile, Pid};

/// The slip the controller's nominal model computes from a measurement (the CVT held at
/// the slip bound while the clutch slips, docs/model.md §4.1).
fn model_slip(model: &Plant, m: &Measurement) -> f64 {
    model.slip(m.w_w, m.w_f, model.slip_ratio())
}

/// A P/PI/PID law on the measured slip, discretised at the sample period: the integral
/// by the rectangle rule, the derivative by the backward difference of the error.
pub struct SampledPid {
    pid: Pid,
    model: Plant,
    sample_s: f64,
    integral: f64,
    last_error: Option<f64>,
}

impl SampledPid {
    /// `pid` on the slip of `model`, run every `sample_s` seconds.
    pub fn new(pid: Pid, model: Plant, sample_s: f64) -> SampledPid {
        SampledPid {
            pid,
            model,
            sample_s,
            integral: 0.0,
            last_error: None,
        }
    }
}

impl SampledController for SampledPid {
    fn command(&mut self, m: &Measurement) -> f64 {
        let e = self.pid.error(model_slip(&self.model, m));
        let de = self.last_error.map_or(0.0, |e0| (e - e0) / self.sample_s);
        self.last_error = Some(e);
        let u = self.pid.kp * e + self.pid.ki * self.integral + self.pid.kd * de;
        self.integral += e * self.sample_s;
        u
    }
}

/// A force profile F_N(t) replayed whatever the plant does (the nominal optimum, open
/// loop). Each sample holds the profile's mean over the coming period, so that the held
/// command has the profile's impulse: the slip rate is affine in F_N, and the value at
/// the sample would lag a rising profile by half a period.
pub struct Replay {
    profile: ForceProfile,
    sample_s: f64,
}

impl Replay {
    /// Replays `profile` (t since the trigger), held every `sample_s` seconds.
    pub fn new(profile: ForceProfile, sample_s: f64) -> Replay {
        Replay { profile, sample_s }
    }
}

impl SampledController for Replay {
    fn command(&mut self, m: &Measurement) -> f64 {
        self.profile.mean_over(m.t, m.t + self.sample_s)
    }
}

/// Gains of the PI of [`FeedforwardPi`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FfPiGains {
    /// N per rad/s of slip error.
    pub kp: f64,
    /// N per rad of integrated slip error.
    pub ki: f64,
}

/// Two degrees of freedom: F_N = F_opt(t) + K_p (s - s_opt(t)) + K_i ∫(s - s_opt) dt.
/// More slip than the optimum's (a weaker clutch, a faster car) clamps harder. The
/// feedforward is held at its mean over the coming period, as [`Replay`] holds it.
pub struct FeedforwardPi {
    feedforward: ForceProfile,
    slip_reference: ForceProfile,
    gains: FfPiGains,
    model: Plant,
    sample_s: f64,
    integral: f64,
}

impl FeedforwardPi {
    /// The feedforward F_opt(t) and the reference slip s_opt(t) (both t since the
    /// trigger, the reference in rad/s in the `forces` of its profile).
    pub fn new(
        feedforward: ForceProfile,
        slip_reference: ForceProfile,
        gains: FfPiGains,
        model: Plant,
        sample_s: f64,
    ) -> FeedforwardPi {
        FeedforwardPi {
            feedforward,
            slip_reference,
            gains,
            model,
            sample_s,
            integral: 0.0,
        }
    }
}

impl SampledController for FeedforwardPi {
    fn command(&mut self, m: &Measurement) -> f64 {
        let e = model_slip(&self.model, m) - self.slip_reference.at(m.t);
        let ff = self.feedforward.mean_over(m.t, m.t + self.sample_s);
        let u = ff + self.gains.kp * e + self.gains.ki * self.integral;
        self.integral += e * self.sample_s;
        u
    }
}
