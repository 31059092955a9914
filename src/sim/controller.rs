//! Clutch controllers (docs/model.md §6; report §7.1.1, §7.2.1): F_N from the slip, clamped to
//! [0, F_N,max], acting only while the clutch slips.

use std::fmt;
use std::str::FromStr;

use crate::error::InputError;

/// What a controller sees at one instant of the slip phase.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlInput {
    /// Time since the trigger, s.
    pub t: f64,
    /// Slip s, rad/s (positive while slipping).
    pub slip: f64,
    /// Integral of the error since the trigger.
    pub integral: f64,
    /// ds/dt = a + b F_N: the affine slip-rate model at this state, (a, b).
    pub slip_rate_affine: (f64, f64),
    /// The force the actuator applies now, when it is a state of its own (rate-limited
    /// actuator); `None` when the command is applied directly.
    pub applied_force: Option<f64>,
}

/// One interface for every clutch controller.
pub trait ClutchController: Sync + Send {
    /// The command before the actuator clamp, N. The simulator tracks where it crosses
    /// 0 and F_N,max as events, so that each integration segment is smooth.
    fn command(&self, input: &ControlInput, f_max: f64) -> f64;
    /// The commanded normal force, N, clamped to [0, f_max].
    fn force(&self, input: &ControlInput, f_max: f64) -> f64 {
        self.command(input, f_max).clamp(0.0, f_max)
    }
    /// The integrand of the controller's integral state (its error e(s)).
    fn error(&self, slip: f64) -> f64;
    /// The spec string, e.g. `p:50`.
    fn spec(&self) -> String;
    /// Whether [`ControlInput::slip_rate_affine`] is used (a derivative term); the
    /// simulator skips computing it otherwise.
    fn needs_slip_rate(&self) -> bool {
        false
    }
}

/// F_N = clamp(K_p e + K_i ∫e dt + K_d de/dt, 0, F_N,max) with e = s, s|s| or s³.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    /// K_p, N per unit of the error e (N s/rad for the linear e = s).
    pub kp: f64,
    /// K_i, N per unit of ∫e dt (N/rad for e = s).
    pub ki: f64,
    /// K_d, N per unit of de/dt (N s²/rad for e = s).
    pub kd: f64,
    /// n in e = s^n (1 for the report's linear error; 2, 3 for Fig. 30).
    pub error_power: u8,
}

impl Pid {
    fn error_and_slope(&self, s: f64) -> (f64, f64) {
        match self.error_power {
            1 => (s, 1.0),
            // s|s|: the squared error keeps the sign of the slip, so that an overshoot
            // past zero slip releases the clutch instead of clamping it harder.
            2 => (s * s.abs(), 2.0 * s.abs()),
            _ => (s * s * s, 3.0 * s * s),
        }
    }
}

impl ClutchController for Pid {
    fn command(&self, inp: &ControlInput, _f_max: f64) -> f64 {
        let (e, de_ds) = self.error_and_slope(inp.slip);
        let (a, b) = inp.slip_rate_affine;
        let base = self.kp * e + self.ki * inp.integral;
        if self.kd == 0.0 {
            return base;
        }
        match inp.applied_force {
            Some(f) => base + self.kd * de_ds * (a + b * f),
            None => {
                // de/dt depends on F_N itself: F = clamp(u0 + c F). The clamp of a
                // decreasing affine map (c < 0) has one fixed point, clamp(u0 / (1 - c)).
                let u0 = base + self.kd * de_ds * a;
                let c = self.kd * de_ds * b;
                if 1.0 - c > 1e-12 {
                    u0 / (1.0 - c)
                } else {
                    u0
                }
            }
        }
    }
    fn error(&self, slip: f64) -> f64 {
        self.error_and_slope(slip).0
    }
    fn needs_slip_rate(&self) -> bool {
        self.kd != 0.0
    }
    fn spec(&self) -> String {
        self.spec_with(|v| format!("{v}"))
    }
}

impl Pid {
    /// The spec with each number written by `g` (full precision for [`spec`], rounded
    /// for tables).
    ///
    /// [`spec`]: ClutchController::spec
    fn spec_with(&self, g: impl Fn(f64) -> String) -> String {
        match (self.error_power, self.ki, self.kd) {
            (2, _, _) => format!("p2:{}", g(self.kp)),
            (3, _, _) => format!("p3:{}", g(self.kp)),
            (_, ki, kd) if ki == 0.0 && kd == 0.0 => format!("p:{}", g(self.kp)),
            (_, ki, 0.0) => format!("pi:{},{}", g(self.kp), g(ki)),
            (_, ki, kd) => format!("pid:{},{},{}", g(self.kp), g(ki), g(kd)),
        }
    }
}

/// Open-loop force F_N(t), piecewise linear through (t_i, F_i), t since the trigger.
/// Held at the end values outside the samples. Used to re-simulate optimal profiles.
#[derive(Debug, Clone, PartialEq)]
pub struct ForceProfile {
    /// Sample times, s since the trigger, ascending.
    pub times: Vec<f64>,
    /// The values at `times`: F_N, N (T_kw at the wheels, N m, when the profile is a
    /// locked-phase torque).
    pub forces: Vec<f64>,
}

impl ForceProfile {
    /// The value at `t` on the piece that contains `piece_start` (right-continuous), so
    /// that a step profile keeps its value up to the end of a piece.
    pub fn at_in_piece(&self, t: f64, piece_start: f64) -> f64 {
        let ts = &self.times;
        let n = ts.len();
        if n < 2 {
            return self.forces.first().copied().unwrap_or(0.0);
        }
        if piece_start >= ts[n - 1] {
            return self.forces[n - 1];
        }
        let i = ts.partition_point(|&x| x <= piece_start).clamp(1, n - 1);
        let (t0, t1) = (ts[i - 1], ts[i]);
        let w = if t1 > t0 {
            ((t - t0) / (t1 - t0)).clamp(0.0, 1.0)
        } else {
            1.0
        };
        self.forces[i - 1] + w * (self.forces[i] - self.forces[i - 1])
    }

    /// The value at `t`, s since the trigger: linear between samples, the end values
    /// outside them, 0 for an empty profile.
    pub fn at(&self, t: f64) -> f64 {
        let ts = &self.times;
        if ts.is_empty() {
            return 0.0;
        }
        if t <= ts[0] {
            return self.forces[0];
        }
        let n = ts.len();
        if t >= ts[n - 1] {
            return self.forces[n - 1];
        }
        let i = ts.partition_point(|&x| x <= t).min(n - 1);
        let (t0, t1) = (ts[i - 1], ts[i]);
        let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
        self.forces[i - 1] + w * (self.forces[i] - self.forces[i - 1])
    }

    /// The mean of the profile over [`t0`, `t1`] (its value at `t0` when the interval is
    /// empty): exact, by the trapezoid rule between the samples that fall inside (a step
    /// counted on its own side). A command held at it has the profile's integral.
    pub fn mean_over(&self, t0: f64, t1: f64) -> f64 {
        if t1 <= t0 {
            return self.at(t0);
        }
        // The samples strictly inside (t0, t1): one slice of the sorted times, found by
        // bisection, so a sample costs O(log n) however long the profile.
        let lo = self.times.partition_point(|&x| x <= t0);
        let hi = self.times.partition_point(|&x| x < t1).max(lo);
        let inside = self.times[lo..hi].iter().copied();
        let (mut area, mut prev) = (0.0, t0);
        for t in inside.chain(std::iter::once(t1)) {
            area += 0.5 * (self.at(prev) + self.at_in_piece(t, prev)) * (t - prev);
            prev = t;
        }
        area / (t1 - t0)
    }
}

/// The controllers kers-opt knows, by value (static dispatch in the hot loop).
#[derive(Debug, Clone, PartialEq)]
pub enum Controller {
    /// Feedback on the slip: P, PI, PID, or P on s|s| or s³ (`p2:`, `p3:`).
    Pid(Pid),
    /// Constant force, N.
    Constant(f64),
    /// Open-loop F_N(t), to re-simulate an optimal profile.
    Profile(ForceProfile),
}

impl Controller {
    /// P control on the linear error, F_N = K_p s (`p:KP`).
    pub fn p(kp: f64) -> Self {
        Controller::Pid(Pid {
            kp,
            ki: 0.0,
            kd: 0.0,
            error_power: 1,
        })
    }
    /// PI control on the linear error (`pi:KP,KI`).
    pub fn pi(kp: f64, ki: f64) -> Self {
        Controller::Pid(Pid {
            kp,
            ki,
            kd: 0.0,
            error_power: 1,
        })
    }
    /// PID control on the linear error (`pid:KP,KI,KD`).
    pub fn pid(kp: f64, ki: f64, kd: f64) -> Self {
        Controller::Pid(Pid {
            kp,
            ki,
            kd,
            error_power: 1,
        })
    }
}

impl ClutchController for Controller {
    #[inline]
    fn command(&self, inp: &ControlInput, f_max: f64) -> f64 {
        match self {
            Controller::Pid(p) => p.command(inp, f_max),
            Controller::Constant(f) => *f,
            Controller::Profile(p) => p.at(inp.t),
        }
    }
    #[inline]
    fn error(&self, slip: f64) -> f64 {
        match self {
            Controller::Pid(p) => p.error(slip),
            _ => slip,
        }
    }
    fn spec(&self) -> String {
        match self {
            Controller::Pid(p) => p.spec(),
            Controller::Constant(f) => format!("const:{f}"),
            Controller::Profile(p) => format!("profile:{}-points", p.times.len()),
        }
    }
    #[inline]
    fn needs_slip_rate(&self) -> bool {
        match self {
            Controller::Pid(p) => p.needs_slip_rate(),
            _ => false,
        }
    }
}

impl Controller {
    /// The spec as people read it, wherever a law is shown (tables, a report's text): each
    /// number to [`SHOWN_DIGITS`] significant digits, trailing zeros dropped (`p:50` for a
    /// tuned 50.00000000000002). The JSON keeps [`ClutchController::spec`], which
    /// round-trips.
    pub fn short_spec(&self) -> String {
        let g = shown;
        match self {
            Controller::Pid(p) => p.spec_with(g),
            Controller::Constant(f) => format!("const:{}", g(*f)),
            Controller::Profile(_) => self.spec(),
        }
    }
}

/// Significant digits of a gain or a force in a law shown to people.
pub const SHOWN_DIGITS: usize = 6;

/// A gain or a force as people read it wherever a law or a gain is shown (the tables'
/// laws, the notes under them, the summaries): [`SHOWN_DIGITS`] significant digits, in
/// powers of ten below 1e-3 and from 1e5 (`2.51538e-7`, not `0.000000251538`; `1e5`),
/// as a gain's search bounds are written.
pub fn shown(v: f64) -> String {
    let size = v.abs();
    if v != 0.0 && v.is_finite() && !(1e-3..1e5).contains(&size) {
        let s = format!("{v:.prec$e}", prec = SHOWN_DIGITS - 1);
        let (mantissa, exponent) = s.split_once('e').unwrap_or((&s, "0"));
        let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
        return format!("{mantissa}e{exponent}");
    }
    crate::units::sig(v, SHOWN_DIGITS)
}

impl fmt::Display for Controller {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.spec())
    }
}

const SPEC_HELP: &str = "one of p:KP, pi:KP,KI, pid:KP,KI,KD, const:FN, p2:KP, p3:KP \
                         (gains >= 0, FN in newtons >= 0), e.g. p:50";

/// The fixed laws a spec names: the name, the numbers it takes, an example.
const LAWS: [(&str, &str, &str); 6] = [
    ("p", "KP", "p:50"),
    ("pi", "KP,KI", "pi:50,1"),
    ("pid", "KP,KI,KD", "pid:50,1,0.01"),
    ("p2", "KP", "p2:10"),
    ("p3", "KP", "p3:10"),
    ("const", "FN", "const:5000"),
];

impl Controller {
    /// Whether `spec` starts with the name of a fixed law (`pi` in `pi:50`), so that its
    /// refusal is about that law's numbers rather than its name.
    pub fn names_a_law(spec: &str) -> bool {
        law(spec).is_some()
    }
}

/// The law `spec` names, if any.
fn law(spec: &str) -> Option<(&'static str, &'static str, &'static str)> {
    let name = spec
        .split(':')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    LAWS.into_iter().find(|(n, _, _)| *n == name)
}

/// `none`, `one number`, `two numbers`, ...
fn numbers(n: usize) -> String {
    let words = ["no number", "one number", "two numbers", "three numbers"];
    words
        .get(n)
        .map_or_else(|| format!("{n} numbers"), |w| w.to_string())
}

/// The numbers after the law's name in `spec`, as many as the law's `form` names, each
/// finite and 0 or more; a refusal says what the law takes, with an example.
fn law_numbers(
    spec: &str,
    (kind, form, example): (&str, &str, &str),
) -> Result<Vec<f64>, InputError> {
    let count = form.split(',').count();
    let what = if kind == "const" {
        "FN, the normal force in N"
    } else {
        form
    };
    let bad = |why: String| {
        let takes = format!("{kind} takes {what} ({}), e.g. {example}", numbers(count));
        InputError::new("--controller", spec, format!("{takes}; {why}"))
    };
    let args = spec.split_once(':').map_or("", |(_, a)| a.trim());
    let parts: Vec<&str> = args.split(',').map(str::trim).collect();
    if args.is_empty() {
        return Err(bad("got no number".into()));
    }
    if parts.len() != count {
        return Err(bad(format!("got {}", numbers(parts.len()))));
    }
    form.split(',')
        .zip(&parts)
        .map(|(name, a)| match a.parse::<f64>() {
            Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
            Ok(_) => Err(bad(format!("{name} = {a} must be finite and 0 or more"))),
            Err(_) => Err(bad(format!("{name} = {a} is not a number"))),
        })
        .collect()
}

impl FromStr for Controller {
    type Err = InputError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let Some(l) = law(s) else {
            return Err(InputError::new("--controller", s, SPEC_HELP));
        };
        let n = law_numbers(s, l)?;
        let pid = |kp, ki, kd, error_power| {
            Controller::Pid(Pid {
                kp,
                ki,
                kd,
                error_power,
            })
        };
        Ok(match l.0 {
            "p" => pid(n[0], 0.0, 0.0, 1),
            "pi" => pid(n[0], n[1], 0.0, 1),
            "pid" => pid(n[0], n[1], n[2], 1),
            "p2" => pid(n[0], 0.0, 0.0, 2),
            "p3" => pid(n[0], 0.0, 0.0, 3),
            _ => Controller::Constant(n[0]),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(slip: f64) -> ControlInput {
        ControlInput {
            t: 0.0,
            slip,
            integral: 0.0,
            slip_rate_affine: (-100.0, -0.03),
            applied_force: None,
        }
    }

    #[test]
    fn specs_round_trip() {
        for s in [
            "p:50",
            "pi:50,1",
            "pid:50,1,0.5",
            "const:5000",
            "p2:10",
            "p3:10",
        ] {
            let c: Controller = s.parse().unwrap();
            assert_eq!(c.spec(), s);
        }
        for s in ["p", "q:1", "p:-1", "pi:1", "p:nan", "const:1,2"] {
            assert!(s.parse::<Controller>().is_err(), "{s}");
        }
    }

    #[test]
    fn a_law_is_shown_to_six_significant_digits_and_kept_whole_in_its_spec() {
        // Powers of ten below 1e-3 and from 1e5, as the search bounds are written.
        // 50.00000000000002 is 50 + 5 ulp: what a tuner's arithmetic leaves of 50.
        for (c, shown) in [
            (Controller::p(50.00000000000002), "p:50"),
            (
                Controller::pi(1.000235291837525, 56.82526767911998),
                "pi:1.00024,56.8253",
            ),
            (
                Controller::pid(1917.0091234, 0.30000000000000004, 1e-4),
                "pid:1917.01,0.3,1e-4",
            ),
            (
                Controller::pid(2e5, 0.001, 2.515381234e-7),
                "pid:2e5,0.001,2.51538e-7",
            ),
            (Controller::Constant(2499.9999999), "const:2500"),
        ] {
            assert_eq!(c.short_spec(), shown);
            // What is shown reads back as a law, to six digits.
            assert!(shown.parse::<Controller>().is_ok(), "{shown}");
            assert_eq!(c.spec().parse::<Controller>().unwrap(), c, "{}", c.spec());
        }
    }

    /// A known law with the wrong numbers says what that law takes, with an example.
    #[test]
    fn a_law_with_the_wrong_numbers_says_what_it_takes() {
        let msg = |s: &str| s.parse::<Controller>().unwrap_err().to_string();
        for (spec, says) in [
            (
                "pi:50",
                "pi takes KP,KI (two numbers), e.g. pi:50,1; got one number",
            ),
            (
                "pi",
                "pi takes KP,KI (two numbers), e.g. pi:50,1; got no number",
            ),
            (
                "PID:1,2",
                "pid takes KP,KI,KD (three numbers), e.g. pid:50,1,0.01",
            ),
            (
                "p:5,3",
                "p takes KP (one number), e.g. p:50; got two numbers",
            ),
            ("p2:", "p2 takes KP (one number), e.g. p2:10; got no number"),
            ("p3:1,2", "p3 takes KP (one number), e.g. p3:10"),
            (
                "const:-4",
                "const takes FN, the normal force in N (one number), e.g. \
                          const:5000; FN = -4 must be finite and 0 or more",
            ),
            ("pi:50,x", "KI = x is not a number"),
            (
                "foo:3",
                "one of p:KP, pi:KP,KI, pid:KP,KI,KD, const:FN, p2:KP, p3:KP",
            ),
        ] {
            assert!(msg(spec).contains(says), "{spec}: {}", msg(spec));
        }
    }

    #[test]
    fn p_clamps_to_actuator_range() {
        let c = Controller::p(50.0);
        assert_eq!(c.force(&input(1000.0), 10_000.0), 10_000.0);
        assert_eq!(c.force(&input(-1.0), 10_000.0), 0.0);
        assert_eq!(c.force(&input(10.0), 10_000.0), 500.0);
    }

    #[test]
    fn derivative_term_solves_its_algebraic_loop() {
        let c = Controller::pid(10.0, 0.0, 2.0);
        let inp = input(100.0);
        let f = c.force(&inp, 1e9);
        let (a, b) = inp.slip_rate_affine;
        let expect = 10.0 * 100.0 + 2.0 * (a + b * f);
        assert!((f - expect).abs() < 1e-9);
    }

    #[test]
    fn the_mean_over_an_interval_is_the_profiles_integral() {
        // A ramp from 0 to 10 kN over [1, 2] s, then held.
        let ramp = ForceProfile {
            times: vec![1.0, 2.0],
            forces: vec![0.0, 10_000.0],
        };
        // Over [0.5, 1.5]: 0 for half a second, then a triangle of 0.5 s × 5 kN / 2.
        assert!((ramp.mean_over(0.5, 1.5) - 1_250.0).abs() < 1e-9);
        // Over [1.5, 2.5]: a trapezoid of 0.5 s from 5 to 10 kN, then 10 kN.
        assert!((ramp.mean_over(1.5, 2.5) - 8_750.0).abs() < 1e-9);
        assert_eq!(ramp.mean_over(3.0, 3.0), 10_000.0);
        // A step counts on its own side: 1 kN before t = 1, 3 kN from there.
        let step = ForceProfile {
            times: vec![0.0, 1.0, 1.0, 2.0],
            forces: vec![1_000.0, 1_000.0, 3_000.0, 3_000.0],
        };
        assert!((step.mean_over(0.5, 1.5) - 2_000.0).abs() < 1e-9);
    }
}
