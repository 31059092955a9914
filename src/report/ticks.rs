//! Axis ticks at round numbers (steps of 1, 2 or 5 × 10^k, or 1-2-5 per decade on a
//! log axis), numbers written to a sensible number of digits, and units scaled to the
//! size of the values shown (J to kJ, N to kN, s to ms).

pub use crate::units::sig;

/// The round step (1, 2 or 5 × 10^k) at or above `raw`.
fn step_at_least(raw: f64) -> f64 {
    let e = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * e)
        .find(|s| *s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * e)
}

/// The multiples of `step` within `lo..=hi`.
fn multiples(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// Whether `v` is a multiple of `step` (to rounding).
fn on_step(v: f64, step: f64) -> bool {
    let q = v / step;
    (q - q.round()).abs() < 1e-6
}

/// Round ticks over `lo..=hi`: the step of 1, 2 or 5 × 10^k that gives 3 to 8 ticks,
/// preferring one on which both ends fall, else the one nearest 5 ticks; with the step.
pub fn round_ticks(lo: f64, hi: f64) -> (Vec<f64>, f64) {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return (vec![lo], 1.0);
    }
    let mut s = step_at_least((hi - lo) / 10.0);
    let mut best: Option<(bool, usize, f64)> = None;
    while (hi - lo) / s >= 1.5 {
        let n = multiples(lo, hi, s).len();
        if (3..=8).contains(&n) {
            let aligned = on_step(lo, s) && on_step(hi, s);
            let score = n.abs_diff(5);
            let better = match best {
                None => true,
                Some((a, sc, _)) => (aligned && !a) || (aligned == a && score < sc),
            };
            if better {
                best = Some((aligned, score, s));
            }
        }
        s = step_at_least(s * 1.01);
    }
    let step = best.map_or(step_at_least((hi - lo) / 4.0), |b| b.2);
    (multiples(lo, hi, step), step)
}

/// Ticks of a colour scale: its range widened to the enclosing round ticks, so that
/// both ends, the top included, are round and labelled (at most 8 ticks). Returns (lo, hi, ticks, step).
pub fn scale_ticks(lo: f64, hi: f64) -> (f64, f64, Vec<f64>, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0, vec![0.0, 1.0], 1.0);
    }
    let (lo, hi) = if hi - lo > 1e-12 * hi.abs().max(lo.abs()).max(1e-300) {
        (lo, hi)
    } else {
        let pad = (hi.abs() * 0.01).max(1e-12);
        (lo - pad, hi + pad)
    };
    // The finest step that needs at most 8 ticks wastes the least of the scale.
    let mut step = step_at_least((hi - lo) / 8.0);
    loop {
        let (a, b) = ((lo / step).floor() * step, (hi / step).ceil() * step);
        let ticks = multiples(a, b, step);
        if ticks.len() <= 8 {
            return (a, b, ticks, step);
        }
        step = step_at_least(step * 1.01);
    }
}

/// Ticks of a log axis over `lo..=hi` (both > 0): the powers of ten, with 2 and 5 of
/// each decade when the axis spans fewer than three decades.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo) {
        return vec![lo];
    }
    let (a, b) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let mantissas: &[f64] = if hi / lo < 1000.0 {
        &[1.0, 2.0, 5.0]
    } else {
        &[1.0]
    };
    (a..=b)
        .flat_map(|e| mantissas.iter().map(move |m| m * 10f64.powi(e)))
        .filter(|v| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9))
        .collect()
}

/// Whether a grid axis is spaced by equal ratios rather than equal steps (a log axis).
pub fn geometric(axis: &[f64]) -> bool {
    if axis.len() < 3 || !axis.iter().all(|v| *v > 0.0) {
        return false;
    }
    let ratio = axis[1] / axis[0];
    let step = axis[1] - axis[0];
    let equal = |a: f64, b: f64| (a - b).abs() <= 1e-6 * a.abs().max(b.abs());
    axis.windows(2).all(|w| equal(w[1] / w[0], ratio))
        && !axis.windows(2).all(|w| equal(w[1] - w[0], step))
}

/// A tick value on an axis whose ticks are about `step` apart: to the step's digits
/// and one more, trailing zeros dropped ("0.25", "10000"), or as a power of ten
/// ("1e-8", "2.5e6") below 1e-3 and from 1e6 on.
pub fn axis_number(v: f64, step: f64) -> String {
    let trim = |s: String| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    let step = step.abs();
    if v == 0.0 {
        return "0".into();
    }
    if !v.is_finite() || step.is_nan() || step == 0.0 {
        return format!("{v}");
    }
    let a = v.abs();
    if !(1e-3..1e6).contains(&a) {
        let exp = a.log10().floor() as i32;
        let scale = 10f64.powi(exp);
        let digits = ((-(step / scale).log10() - 1e-9).ceil().max(0.0) as usize + 1).min(6);
        let m = trim(format!("{:.digits$}", v / scale));
        return format!("{m}e{exp}");
    }
    let digits = if step >= 1.0 {
        0
    } else {
        (-step.log10() - 1e-9).ceil() as usize + 1
    };
    trim(format!("{v:.digits$}"))
}

/// A tick value with the digits its step needs (none for a step of 1 or more).
pub fn tick_text(v: f64, step: f64) -> String {
    let digits = if step >= 1.0 {
        0
    } else {
        (-step.log10() - 1e-9).ceil() as usize
    };
    let v = if v.abs() < step * 1e-9 { 0.0 } else { v };
    format!("{v:.digits$}")
}

/// The unit to show values of `unit` in, at magnitude `magnitude`, and the factor
/// from the SI value to it: J, N and W to their kilo and mega multiples at a thousand
/// and a million, s to ms below 1 s. Other units stay as they are.
pub fn display_unit(unit: &str, magnitude: f64) -> (f64, String) {
    let m = magnitude.abs();
    match unit {
        "J" | "N" | "W" if m >= 1e6 => (1e-6, format!("M{unit}")),
        "J" | "N" | "W" if m >= 1e3 => (1e-3, format!("k{unit}")),
        "s" if m > 0.0 && m < 1.0 => (1e3, "ms".into()),
        _ => (1.0, unit.into()),
    }
}

/// `v` (in `unit`) scaled to its display unit and written to 4 significant digits, with
/// the unit: "290.3 kJ", "1.367 s".
pub fn quantity(v: f64, unit: &str) -> String {
    let (f, u) = display_unit(unit, v);
    format!("{} {u}", sig(v * f, 4))
}

/// A duration in seconds as a time label with its unit: "1 ns", "10 µs", "0.5 ms".
pub fn time_label(s: f64) -> String {
    let (f, u) = match s.abs() {
        a if a < 1e-6 => (1e9, "ns"),
        a if a < 1e-3 => (1e6, "µs"),
        a if a < 1.0 => (1e3, "ms"),
        _ => (1.0, "s"),
    };
    format!("{} {u}", sig(s * f, 3))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn is_round(v: f64, step: f64) -> bool {
        let m = step / 10f64.powf(step.log10().floor());
        [1.0, 2.0, 5.0].iter().any(|x| (m - x).abs() < 1e-9) && on_step(v, step)
    }

    #[test]
    fn ticks_fall_on_round_steps() {
        // The grids of the README's sweep and design (K_p, F_N,max in kN, J_f).
        for (lo, hi) in [(10.0, 200.0), (5.0, 15.0), (0.015, 0.04), (7632.0, 12895.0)] {
            let (t, step) = round_ticks(lo, hi);
            assert!((3..=8).contains(&t.len()), "{lo}..{hi}: {t:?}");
            assert!(t.iter().all(|v| is_round(*v, step) && *v >= lo && *v <= hi));
        }
        // Both ends on a step are preferred: 5, 10, 15 rather than 6, 8, ..., 14.
        assert_eq!(round_ticks(5.0, 15.0).0, vec![5.0, 10.0, 15.0]);
    }

    #[test]
    fn a_colour_scale_ends_on_round_ticks() {
        let (lo, hi, t, step) = scale_ticks(290_347.07, 322_418.0);
        assert!(lo <= 290_347.07 && hi >= 322_418.0);
        assert_eq!(t.first(), Some(&lo));
        assert_eq!(t.last(), Some(&hi));
        assert!(t.iter().all(|v| is_round(*v, step)));
        assert!((4..=8).contains(&t.len()), "{t:?}");
        // The design study's times: 0.5 to 4 s, not 0 to 4 s.
        assert_eq!(scale_ticks(0.78, 3.9).0, 0.5);
    }

    #[test]
    fn log_ticks_are_decades() {
        assert_eq!(log_ticks(0.1, 100.0), vec![0.1, 1.0, 10.0, 100.0]);
        assert_eq!(log_ticks(1.0, 20.0), vec![1.0, 2.0, 5.0, 10.0, 20.0]);
    }

    #[test]
    fn numbers_read_well() {
        assert_eq!(quantity(290_347.071, "J"), "290.3 kJ");
        assert_eq!(quantity(1.36703, "s"), "1.367 s");
        assert_eq!(quantity(0.4421, "s"), "442.1 ms");
        assert_eq!(time_label(1e-9), "1 ns");
        assert_eq!(time_label(5e-4), "500 µs");
        assert_eq!(time_label(1e-3), "1 ms");
        assert_eq!(tick_text(0.5, 0.5), "0.5");
        assert_eq!(tick_text(0.015, 0.005), "0.015");
        assert_eq!(tick_text(300_000.0, 5000.0), "300000");
        assert_eq!(axis_number(10_000.0, 1000.0), "10000");
        assert_eq!(axis_number(0.25, 0.25), "0.25");
        assert_eq!(axis_number(0.5, 0.25), "0.5");
        assert_eq!(axis_number(3e-7, 1e-7), "3e-7");
        assert_eq!(axis_number(2.5e-7, 5e-8), "2.5e-7");
        assert_eq!(axis_number(0.0, 1.0), "0");
    }
}
