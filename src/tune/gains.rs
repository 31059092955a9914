//! Controller families the tuner and the sweeps search over, their gain vectors, bounds
//! and the maps that keep Nelder–Mead inside the bounds.

use std::fmt;
use std::str::FromStr;

use serde::Serialize;

use crate::error::InputError;
use crate::sim::controller::{shown, Controller};

/// P, PI or PID with the linear error e = s (docs/model.md §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// Proportional: F_N = K_p s.
    P,
    /// Proportional-integral: F_N = K_p s + K_i ∫s dt.
    Pi,
    /// Proportional-integral-derivative: F_N = K_p s + K_i ∫s dt + K_d ds/dt.
    Pid,
}

impl ControllerKind {
    /// The family's name as `--controller` takes it and the JSON shows it: `p`, `pi`,
    /// `pid`.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::P => "p",
            ControllerKind::Pi => "pi",
            ControllerKind::Pid => "pid",
        }
    }
    /// Number of gains: 1 (K_p), 2 (K_p, K_i) or 3 (K_p, K_i, K_d).
    pub fn dim(self) -> usize {
        match self {
            ControllerKind::P => 1,
            ControllerKind::Pi => 2,
            ControllerKind::Pid => 3,
        }
    }
    /// The report's gains as the start: K_p = 50, K_i = 1 (report §7.1.1), and a small
    /// K_d for the PID.
    pub fn start(self) -> Vec<f64> {
        [50.0, 1.0, 0.01][..self.dim()].to_vec()
    }
    /// Search bounds, (lower, upper). K_p in N s/rad: 1 N per rad/s of slip up to F_N,max
    /// at 5 rad/s of slip. K_i in N/rad, K_d in N s²/rad (the slip rate of a charge is
    /// ~10³ rad/s², so K_d = 10 is a full-scale derivative action).
    pub fn bounds(self) -> (Vec<f64>, Vec<f64>) {
        let lo = [1.0, 1e-2, 1e-4];
        let hi = [2000.0, 2000.0, 10.0];
        (lo[..self.dim()].to_vec(), hi[..self.dim()].to_vec())
    }
    /// The controller with gains `g` (K_p, K_i, K_d in that order; at least [`Self::dim`]
    /// of them), its force clamped to 0 … F_N,max (docs/model.md §6).
    pub fn controller(self, g: &[f64]) -> Controller {
        match self {
            ControllerKind::P => Controller::p(g[0]),
            ControllerKind::Pi => Controller::pi(g[0], g[1]),
            ControllerKind::Pid => Controller::pid(g[0], g[1], g[2]),
        }
    }
    /// The gains `g` (K_p, K_i, K_d in that order) as the JSON shows them.
    pub fn gains(self, g: &[f64]) -> Gains {
        Gains {
            kp: g[0],
            ki: g.get(1).copied(),
            kd: g.get(2).copied(),
        }
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ControllerKind {
    type Err = InputError;
    fn from_str(s: &str) -> Result<Self, InputError> {
        match s.to_ascii_lowercase().as_str() {
            "p" => Ok(ControllerKind::P),
            "pi" => Ok(ControllerKind::Pi),
            "pid" => Ok(ControllerKind::Pid),
            _ => Err(InputError::new(
                "--controller",
                s,
                "p, pi or pid: the family alone, without gains (its gains are what is \
                 tuned or swept)",
            )),
        }
    }
}

/// Gains as the JSON shows them, e.g. `{"kp": 61.2, "ki": 0.8}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Gains {
    /// K_p, N s/rad: clamping force per rad/s of slip.
    pub kp: f64,
    /// K_i, N/rad (absent for P).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ki: Option<f64>,
    /// K_d, N s²/rad (absent for P and PI).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kd: Option<f64>,
}

impl Gains {
    /// [K_p, K_i, K_d] without the absent gains, as [`ControllerKind::controller`] takes
    /// them.
    pub fn to_vec(self) -> Vec<f64> {
        let mut v = vec![self.kp];
        v.extend(self.ki);
        v.extend(self.kd);
        v
    }
}

impl fmt::Display for Gains {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "kp = {}", shown(self.kp))?;
        if let Some(ki) = self.ki {
            write!(f, ", ki = {}", shown(ki))?;
        }
        if let Some(kd) = self.kd {
            write!(f, ", kd = {}", shown(kd))?;
        }
        Ok(())
    }
}

/// Unbounded coordinates for Nelder–Mead: g = lo (hi/lo)^σ(x), σ the logistic function.
/// Every x maps strictly inside the bounds, and equal steps in x are equal factors in g
/// near the middle of the range (gains matter by ratio, not by difference).
#[derive(Debug, Clone, PartialEq)]
pub struct BoundedLog {
    /// Lower bound of each gain, > 0.
    pub lo: Vec<f64>,
    /// Upper bound of each gain, above its lower bound.
    pub hi: Vec<f64>,
}

impl BoundedLog {
    /// The gains of solver coordinates `x`, each within its bounds.
    pub fn to_gains(&self, x: &[f64]) -> Vec<f64> {
        x.iter()
            .zip(self.lo.iter().zip(&self.hi))
            .map(|(&x, (&lo, &hi))| {
                let s = 1.0 / (1.0 + (-x).exp());
                (lo * (hi / lo).powf(s)).clamp(lo, hi)
            })
            .collect()
    }
    /// The solver coordinates of gains `g` (the inverse of [`Self::to_gains`]); a gain on
    /// or beyond a bound maps just inside it.
    pub fn from_gains(&self, g: &[f64]) -> Vec<f64> {
        g.iter()
            .zip(self.lo.iter().zip(&self.hi))
            .map(|(&g, (&lo, &hi))| {
                let s = ((g / lo).ln() / (hi / lo).ln()).clamp(1e-9, 1.0 - 1e-9);
                (s / (1.0 - s)).ln()
            })
            .collect()
    }
}

/// Gain names in order.
pub const GAIN_NAMES: [&str; 3] = ["kp", "ki", "kd"];

/// Parses `--bounds kp=LO:HI,ki=LO:HI,kd=LO:HI` (any subset) over `kind`'s defaults.
pub fn parse_bounds(kind: ControllerKind, s: &str) -> Result<(Vec<f64>, Vec<f64>), InputError> {
    let (mut lo, mut hi) = kind.bounds();
    let bad = |why: String| InputError::new("--bounds", s, why);
    let mut given = [false; 3];
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (name, range) = part
            .split_once('=')
            .ok_or_else(|| bad("GAIN=LO:HI, e.g. kp=1:5000,ki=0.01:100".into()))?;
        let i = GAIN_NAMES[..kind.dim()]
            .iter()
            .position(|g| g.eq_ignore_ascii_case(name.trim()))
            .ok_or_else(|| {
                bad(format!(
                    "{} is not a gain of {kind}; its gains: {}",
                    name.trim(),
                    GAIN_NAMES[..kind.dim()].join(", ")
                ))
            })?;
        if std::mem::replace(&mut given[i], true) {
            return Err(bad(format!(
                "{} is given twice: each gain must be given once",
                GAIN_NAMES[i]
            )));
        }
        (lo[i], hi[i]) = bound_pair(range).map_err(|why| bad(format!("{}: {why}", name.trim())))?;
    }
    Ok((lo, hi))
}

/// `LO:HI` of one gain; a refusal says the one rule broken.
fn bound_pair(range: &str) -> Result<(f64, f64), String> {
    let nums: Vec<f64> = range
        .split(':')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| "LO:HI must be two numbers, e.g. kp=1:5000".to_string())?;
    match nums[..] {
        [l, h] if !(l.is_finite() && h.is_finite()) => Err("LO and HI must be finite".into()),
        [l, _] if l <= 0.0 => Err("LO must be above 0 (the search runs on log-gains)".into()),
        [l, h] if h <= l => Err("HI must be above LO".into()),
        [_, h] if h > 1e9 => Err("HI must be at most 1e9".into()),
        [l, h] => Ok((l, h)),
        _ => Err("LO:HI must be two numbers, e.g. kp=1:5000".into()),
    }
}

/// Checks user-given gains against the default bounds, naming the field.
pub fn check_gains(kind: ControllerKind, g: &[f64], field: &str) -> Result<(), InputError> {
    let (lo, hi) = kind.bounds();
    check_gains_within(g, &lo, &hi, field)
}

/// Checks gains against explicit bounds, naming the field.
pub fn check_gains_within(
    g: &[f64],
    lo: &[f64],
    hi: &[f64],
    field: &str,
) -> Result<(), InputError> {
    for (i, (&v, (&l, &h))) in g.iter().zip(lo.iter().zip(hi)).enumerate() {
        if !(v.is_finite() && v >= l && v <= h) {
            return Err(InputError::new(
                format!("{field}[{i}]"),
                format!("{v}"),
                format!("a gain within [{l}, {h}]"),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounded_log_round_trips_and_stays_inside() {
        let (lo, hi) = ControllerKind::Pid.bounds();
        let m = BoundedLog {
            lo: lo.clone(),
            hi: hi.clone(),
        };
        let g = vec![50.0, 1.0, 0.01];
        let back = m.to_gains(&m.from_gains(&g));
        for (a, b) in g.iter().zip(&back) {
            assert!((a - b).abs() < 1e-9 * a, "{a} {b}");
        }
        for x in [-1e3, -30.0, 0.0, 30.0, 1e3] {
            let g = m.to_gains(&[x, x, x]);
            for i in 0..3 {
                assert!(g[i] >= lo[i] && g[i] <= hi[i]);
            }
        }
    }
}
