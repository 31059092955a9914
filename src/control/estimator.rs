//! An online estimate of the clutch friction coefficient from the measured slip dynamics:
//! recursive least squares on ds/dt = a(x) + θ b(x) F_N, where a and b are the nominal
//! model's slip-rate terms at the measured state (docs/model.md §4: the clutch torque is
//! k F_N with k ∝ mu_d) and θ = mu_d / mu_d,nominal.

use crate::control::Measurement;
use crate::model::dynamics::rates;
use crate::model::plant::{Phase, Plant};
use crate::sim::simulate::slip_rate;

/// θ = mu_d / mu_d,nominal by recursive least squares (no forgetting: mu_d is constant
/// over one engagement).
#[derive(Debug, Clone)]
pub struct FrictionRls {
    theta: f64,
    /// The estimate's variance, in units of the measurement noise's.
    p: f64,
    /// Sum of squared prediction residuals y - φθ and their count: the noise's variance.
    residuals: (f64, u32),
    last: Option<(f64, f64, f64, f64)>,
}

impl Default for FrictionRls {
    fn default() -> Self {
        FrictionRls {
            theta: 1.0,
            p: 1e2,
            residuals: (0.0, 0),
            last: None,
        }
    }
}

impl FrictionRls {
    /// The estimate of mu_d / mu_d,nominal.
    pub fn theta(&self) -> f64 {
        self.theta
    }

    /// The estimate's standard deviation: √(p σ²), σ² the mean squared residual of
    /// the samples so far (0 before any).
    pub fn theta_std(&self) -> f64 {
        let (sum, n) = self.residuals;
        if n == 0 {
            return 0.0;
        }
        (self.p * sum / f64::from(n)).sqrt()
    }

    /// One sample: the measurement and the force applied since the previous one (N).
    /// `nominal` is the controller's model with the nominal friction.
    pub fn update(&mut self, nominal: &Plant, m: &Measurement, force_since_last: f64) {
        let tau = nominal.slip_ratio();
        let slip = nominal.slip(m.w_w, m.w_f, tau);
        if let Some((t0, s0, w_w0, w_f0)) = self.last {
            let dt = m.t - t0;
            if dt > 0.0 {
                // The slip-rate terms at the middle of the period.
                let (ww, wf) = (0.5 * (w_w0 + m.w_w), 0.5 * (w_f0 + m.w_f));
                let r0 = rates(nominal, Phase::Slip, tau, ww, wf, 0.0);
                let r1 = rates(nominal, Phase::Slip, tau, ww, wf, nominal.f_max);
                let a = slip_rate(nominal, tau, &r0);
                let b = (slip_rate(nominal, tau, &r1) - a) / nominal.f_max;
                let phi = b * force_since_last * dt;
                let y = slip - s0 - a * dt;
                let r = y - phi * self.theta;
                self.residuals = (self.residuals.0 + r * r, self.residuals.1 + 1);
                self.gain(phi, y);
            }
        }
        self.last = Some((m.t, slip, m.w_w, m.w_f));
    }

    /// The scalar RLS step on y = θ φ, φ scaled to O(1) by the slip's own size.
    fn gain(&mut self, phi: f64, y: f64) {
        if phi.abs() < 1e-9 {
            return;
        }
        let k = self.p * phi / (1.0 + phi * phi * self.p);
        self.theta += k * (y - phi * self.theta);
        self.p -= k * phi * self.p;
        self.theta = self.theta.clamp(0.2, 5.0);
    }
}
