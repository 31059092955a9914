//! Unit conversions at the edges (docs/model.md: SI inside, km/h and rpm only in files,
//! reports and plots). Every conversion in the crate goes through here, and so does the
//! rounding of a number to significant digits for people ([`sig`]).

use std::f64::consts::PI;

/// rad/s per rpm.
pub const RAD_S_PER_RPM: f64 = 2.0 * PI / 60.0;
/// m/s per km/h.
pub const M_S_PER_KMH: f64 = 1.0 / 3.6;

/// rpm to rad/s.
pub fn rpm_to_rad_s(rpm: f64) -> f64 {
    rpm * RAD_S_PER_RPM
}
/// rad/s to rpm.
pub fn rad_s_to_rpm(w: f64) -> f64 {
    w / RAD_S_PER_RPM
}
/// km/h to m/s.
pub fn kmh_to_m_s(kmh: f64) -> f64 {
    kmh * M_S_PER_KMH
}
/// m/s to km/h.
pub fn m_s_to_kmh(v: f64) -> f64 {
    v / M_S_PER_KMH
}

/// A value with `sig` significant digits, without trailing zeros after the point.
pub fn sig(v: f64, sig: usize) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor() as i32;
    let digits = (sig as i32 - 1 - mag).max(0) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}
