//! An online estimate of the clutch friction coefficient from the measured slip dynamics:
//! recursive least squares on ds/dt = a(x) + θ b(x) F_N, where a and b are the nominal
//! model's slip-rate terms at the measured state (docs/model.md §4: the clutch torque is
//! k F_N with k ∝ mu_d) and θ = mu_d / mu_d,nominal.

use crate::control::Measurement;
use crate::model::dynamics::rates;
use crate::model::plant::{Phase, Plant};
use crate::sim::simulate::slip_rate;

/// θ = mu_d / mu_d,nominal by recursive least squares (no forgetting: mu_d is constant
/// over one engagement), together with α, the scale of the slip's drift a(x) (the rate at
/// zero force: drag, rolling and the car's inertia, which a mass the model does not know
/// changes). Without α, a drift the model has wrong is read as friction: over a light
/// probe the two regressors are nearly parallel, and a few percent of drift becomes a
/// few percent of mu_d. The samples at zero force that follow the probe fix α, and with
/// it θ.
#[derive(Debug, Clone)]
pub struct FrictionRls {
    /// (α, θ).
    x: [f64; 2],
    /// Their covariance, in units of the measurement noise's variance.
    p: [[f64; 2]; 2],
    /// Sum of squared prediction residuals y - φ·x and their count: the noise's variance.
    residuals: (f64, u32),
    last: Option<(f64, f64, f64, f64)>,
}

/// The prior: (α, θ) = (1, 1), each of variance [`PRIOR_VARIANCE`] (in units of the
/// measurement noise's variance): a pull towards the nominal model that keeps the first
/// noisy samples from throwing the estimate about.
const PRIOR: [f64; 2] = [1.0, 1.0];
/// See [`PRIOR`].
const PRIOR_VARIANCE: f64 = 1e2;

impl Default for FrictionRls {
    fn default() -> Self {
        FrictionRls {
            x: PRIOR,
            p: [[PRIOR_VARIANCE, 0.0], [0.0, PRIOR_VARIANCE]],
            residuals: (0.0, 0),
            last: None,
        }
    }
}

impl FrictionRls {
    /// The estimate of mu_d / mu_d,nominal.
    pub fn theta(&self) -> f64 {
        self.x[1]
    }

    /// θ from the data alone, without the prior's pull towards 1: the least-squares fit
    /// of the samples so far, x0 + (I - P/P0)⁻¹ (x - x0). Over a light probe the prior
    /// still holds the estimate a good part of the way to the nominal friction (half of
    /// it after 50 ms of probe and drift on a clutch 20 % weak); the data's own fit does
    /// not, and the gap between the two is the prior's share of the estimate. None while
    /// the data do not determine both parameters.
    pub fn theta_data_only(&self) -> Option<f64> {
        let p = &self.p;
        let a = [
            [1.0 - p[0][0] / PRIOR_VARIANCE, -p[0][1] / PRIOR_VARIANCE],
            [-p[1][0] / PRIOR_VARIANCE, 1.0 - p[1][1] / PRIOR_VARIANCE],
        ];
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        if det.abs() < 1e-6 {
            return None;
        }
        let d = [self.x[0] - PRIOR[0], self.x[1] - PRIOR[1]];
        let theta = PRIOR[1] + (a[0][0] * d[1] - a[1][0] * d[0]) / det;
        Some(theta.clamp(0.2, 5.0))
    }

    /// The estimate's standard deviation: √(p σ²), σ² the mean squared residual of
    /// the samples so far (0 before any).
    pub fn theta_std(&self) -> f64 {
        let (sum, n) = self.residuals;
        if n == 0 {
            return 0.0;
        }
        (self.p[1][1] * sum / f64::from(n)).sqrt()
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
                let phi = [a * dt, b * force_since_last * dt];
                let y = slip - s0;
                let r = y - phi[0] * self.x[0] - phi[1] * self.x[1];
                self.residuals = (self.residuals.0 + r * r, self.residuals.1 + 1);
                self.gain(phi, y);
            }
        }
        self.last = Some((m.t, slip, m.w_w, m.w_f));
    }

    /// The RLS step on y = φ·x.
    fn gain(&mut self, phi: [f64; 2], y: f64) {
        let p = &self.p;
        let pphi = [
            p[0][0] * phi[0] + p[0][1] * phi[1],
            p[1][0] * phi[0] + p[1][1] * phi[1],
        ];
        let denom = 1.0 + phi[0] * pphi[0] + phi[1] * pphi[1];
        let k = [pphi[0] / denom, pphi[1] / denom];
        let e = y - phi[0] * self.x[0] - phi[1] * self.x[1];
        for i in 0..2 {
            self.x[i] += k[i] * e;
            for j in 0..2 {
                self.p[i][j] -= k[i] * pphi[j];
            }
        }
        self.x[1] = self.x[1].clamp(0.2, 5.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A light probe (the force term a third of the drift), then zero force, the drift
    /// 5 % off the model's: a fit of θ alone reads the probe's samples as θ = 0.95; with
    /// the drift's scale, the samples at zero force fix α and θ follows, up to the pull
    /// of the prior (a weight of 1/100 against the probe's 100 samples of 0.01).
    #[test]
    fn a_drift_the_model_has_wrong_is_not_read_as_friction() {
        let (alpha, theta) = (1.05, 0.8);
        let mut rls = FrictionRls::default();
        let (a_dt, b_dt) = (-0.3, -0.1);
        for k in 0..300 {
            let force = if k < 100 { 1.0 } else { 0.0 };
            let phi = [a_dt, b_dt * force];
            rls.gain(phi, alpha * phi[0] + theta * phi[1]);
        }
        assert!((rls.theta() - theta).abs() < 5e-3, "{}", rls.theta());
        assert!((rls.x[0] - alpha).abs() < 5e-3, "{:?}", rls.x);
    }

    /// Exact data, a few samples of probe and of drift: the estimate is still held
    /// towards the prior, the data's own fit is not.
    #[test]
    fn the_data_alone_fit_the_friction_the_prior_still_pulls_at() {
        let (alpha, theta) = (1.0, 0.8);
        let mut rls = FrictionRls::default();
        assert_eq!(rls.theta_data_only(), None);
        for k in 0..20 {
            let force = if k < 10 { 1.0 } else { 0.0 };
            let phi = [-0.08, -0.03 * force];
            rls.gain(phi, alpha * phi[0] + theta * phi[1]);
        }
        assert!(rls.theta() - theta > 1e-2, "{}", rls.theta());
        let fit = rls.theta_data_only().unwrap();
        assert!((fit - theta).abs() < 1e-9, "{fit}");
    }
}
