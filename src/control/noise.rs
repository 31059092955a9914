//! Seeded speed-sensor noise: Gaussian, one deterministic stream per scenario, so that a
//! run does not depend on the thread it runs on.

use rand_xoshiro::rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// White Gaussian noise on the wheel and flywheel speed sensors.
pub struct SensorNoise {
    rng: Xoshiro256PlusPlus,
    /// Standard deviations (wheel, flywheel), rad/s.
    sigma: (f64, f64),
}

impl SensorNoise {
    /// The stream of scenario `index` for `seed`, with standard deviations `sigma`
    /// (wheel, flywheel) in rad/s.
    pub fn new(seed: u64, index: u64, sigma: (f64, f64)) -> SensorNoise {
        let mixed = seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        SensorNoise {
            rng: Xoshiro256PlusPlus::seed_from_u64(mixed),
            sigma,
        }
    }

    /// One draw (wheel, flywheel), rad/s; exactly 0 without noise.
    pub fn draw(&mut self) -> (f64, f64) {
        if self.sigma == (0.0, 0.0) {
            return (0.0, 0.0);
        }
        let (a, b) = self.standard_pair();
        (a * self.sigma.0, b * self.sigma.1)
    }

    /// Two independent standard normals (Box–Muller).
    fn standard_pair(&mut self) -> (f64, f64) {
        let u1 = self.uniform_open();
        let u2 = self.uniform_open();
        let r = (-2.0 * u1.ln()).sqrt();
        let phi = std::f64::consts::TAU * u2;
        (r * phi.cos(), r * phi.sin())
    }

    /// Uniform on (0, 1].
    fn uniform_open(&mut self) -> f64 {
        ((self.rng.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_noise_has_the_asked_mean_and_deviation() {
        let mut n = SensorNoise::new(7, 3, (2.0, 0.5));
        let draws: Vec<(f64, f64)> = (0..200_000).map(|_| n.draw()).collect();
        let k = draws.len() as f64;
        let mean: f64 = draws.iter().map(|d| d.0).sum::<f64>() / k;
        let var: f64 = draws.iter().map(|d| (d.0 - mean).powi(2)).sum::<f64>() / k;
        let var_f: f64 = draws.iter().map(|d| d.1 * d.1).sum::<f64>() / k;
        // Standard errors: 2/sqrt(2e5) ~ 0.0045 on the mean, ~0.3 % on the variance.
        assert!(mean.abs() < 0.02, "{mean}");
        assert!((var.sqrt() - 2.0).abs() < 0.02, "{}", var.sqrt());
        assert!((var_f.sqrt() - 0.5).abs() < 0.005, "{}", var_f.sqrt());
    }

    #[test]
    fn streams_are_reproducible_and_differ_between_scenarios() {
        let a: Vec<_> = {
            let mut n = SensorNoise::new(1, 0, (1.0, 1.0));
            (0..5).map(|_| n.draw()).collect()
        };
        let b: Vec<_> = {
            let mut n = SensorNoise::new(1, 0, (1.0, 1.0));
            (0..5).map(|_| n.draw()).collect()
        };
        let c: Vec<_> = {
            let mut n = SensorNoise::new(1, 1, (1.0, 1.0));
            (0..5).map(|_| n.draw()).collect()
        };
        assert_eq!(a, b);
        assert_ne!(a, c);
    }
}
