//! Race lines: a closed loop of points (x, y) in metres, in driving order, the last
//! point not repeating the first (the TUM racetrack-database format; a file with more
//! columns, a centre line with widths, is read by its first two). Point 0 is the
//! start/finish line.

use crate::error::{InputError, KersError};

/// Fewer points than this cannot describe a circuit at a few metres' spacing.
pub const MIN_POINTS: usize = 50;
/// Two consecutive points closer than this are one point written twice, m.
const REPEATED_M: f64 = 0.01;
/// Consecutive segments turning by more than this double back, rad (150°).
const DOUBLING_BACK_RAD: f64 = 150.0 * std::f64::consts::PI / 180.0;
/// The closing segment may be this many times the median spacing before the line is
/// taken as open.
const CLOSING_GAP_FACTOR: f64 = 4.0;
/// Default width of the curvature's moving average, m.
pub const DEFAULT_SMOOTHING_M: f64 = 15.0;

/// A checked closed race line with its distance and smoothed curvature at every point.
/// Made only by [`Track::new`] (or its readers), so it always holds a valid loop.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    name: String,
    source: String,
    x: Vec<f64>,
    y: Vec<f64>,
    s: Vec<f64>,
    ds: Vec<f64>,
    kappa: Vec<f64>,
    smoothing_m: f64,
    length: f64,
}

impl Track {
    /// Reads a race line from CSV text: `#` lines are comments (the first names the
    /// source), every other line holds at least two numbers, x and y in metres.
    /// `what` names the input in errors (a path, or `--track monza`).
    pub fn from_csv(
        name: &str,
        what: &str,
        text: &str,
        smoothing_m: f64,
    ) -> Result<Track, InputError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut source = String::new();
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if let Some(comment) = line.strip_prefix('#') {
                if source.is_empty() && !comment.trim().starts_with("x_m") {
                    source = comment.trim().to_string();
                }
                continue;
            }
            if line.is_empty() {
                continue;
            }
            let (px, py) = parse_point(line).ok_or_else(|| {
                InputError::new(
                    format!("{what}, line {}", n + 1),
                    line.chars().take(60).collect::<String>(),
                    "a point: two numbers x, y in metres, separated by a comma (a line starting with # is a comment)",
                )
            })?;
            x.push(px);
            y.push(py);
        }
        // A file's name is no JSON path: "few.csv, points", as "few.csv, line 3" above.
        Track::new(name, &source, x, y, smoothing_m).map_err(|mut e| {
            e.path = format!("{what}, {}", e.path);
            e
        })
    }

    /// A track from its points, checked: enough points, none repeated, no segment
    /// doubling back on the one before, and a closing gap of the order of the spacing.
    pub fn new(
        name: &str,
        source: &str,
        x: Vec<f64>,
        y: Vec<f64>,
        smoothing_m: f64,
    ) -> Result<Track, InputError> {
        check_points(&x, &y)?;
        if !(smoothing_m.is_finite() && (0.0..=200.0).contains(&smoothing_m)) {
            return Err(InputError::range(
                "smoothing_m",
                smoothing_m,
                "0 to 200 m (the width of the curvature's moving average)",
            ));
        }
        let n = x.len();
        let ds: Vec<f64> = (0..n)
            .map(|i| (x[(i + 1) % n] - x[i]).hypot(y[(i + 1) % n] - y[i]))
            .collect();
        let mut s = Vec::with_capacity(n);
        let mut acc = 0.0;
        for d in &ds {
            s.push(acc);
            acc += d;
        }
        let raw = raw_curvature(&x, &y);
        let kappa = smooth_periodic(&raw, &ds, smoothing_m);
        Ok(Track {
            name: name.to_string(),
            source: source.to_string(),
            x,
            y,
            s,
            ds,
            kappa,
            smoothing_m,
            length: acc,
        })
    }

    /// The track's name (a built-in name, or the file's).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Where the line comes from and under which licence (the file's first comment).
    pub fn source(&self) -> &str {
        &self.source
    }

    /// x of each point, m.
    pub fn x(&self) -> &[f64] {
        &self.x
    }

    /// y of each point, m.
    pub fn y(&self) -> &[f64] {
        &self.y
    }

    /// Distance from point 0 along the line at each point, m.
    pub fn s(&self) -> &[f64] {
        &self.s
    }

    /// Length of the segment from point i to point i + 1 (the last closes the loop), m.
    pub fn ds(&self) -> &[f64] {
        &self.ds
    }

    /// Signed curvature at each point (positive turning left), 1/m, smoothed.
    pub fn kappa(&self) -> &[f64] {
        &self.kappa
    }

    /// The width of the curvature's moving average, m.
    pub fn smoothing_m(&self) -> f64 {
        self.smoothing_m
    }

    /// Lap length, m.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Always false: a track has at least [`MIN_POINTS`].
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

fn parse_point(line: &str) -> Option<(f64, f64)> {
    let mut fields = line
        .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
        .filter(|f| !f.is_empty());
    let x: f64 = fields.next()?.parse().ok()?;
    let y: f64 = fields.next()?.parse().ok()?;
    (x.is_finite() && y.is_finite()).then_some((x, y))
}

fn check_points(x: &[f64], y: &[f64]) -> Result<(), InputError> {
    if x.len() != y.len() {
        return Err(InputError::new(
            "points",
            format!("{} x and {} y", x.len(), y.len()),
            "one y for every x",
        ));
    }
    if let Some(i) = (0..x.len()).find(|&i| !(x[i].is_finite() && y[i].is_finite())) {
        return Err(InputError::new(
            format!("point {i}"),
            format!("({}, {})", x[i], y[i]),
            "finite coordinates, m",
        ));
    }
    let n = x.len();
    if n < MIN_POINTS {
        return Err(InputError::new(
            "points",
            n.to_string(),
            format!("a closed race line needs at least {MIN_POINTS} points (about 5 m apart)"),
        ));
    }
    let seg = |i: usize| (x[(i + 1) % n] - x[i], y[(i + 1) % n] - y[i]);
    for i in 0..n - 1 {
        let (dx, dy) = seg(i);
        if dx.hypot(dy) < REPEATED_M {
            return Err(InputError::new(
                format!("point {}", i + 1),
                format!("({}, {})", x[i + 1], y[i + 1]),
                format!("repeats point {i}: every point must differ from the one before"),
            ));
        }
    }
    let mut lengths: Vec<f64> = (0..n - 1).map(|i| seg(i).0.hypot(seg(i).1)).collect();
    lengths.sort_by(f64::total_cmp);
    let median = lengths[lengths.len() / 2];
    let (gx, gy) = seg(n - 1);
    let gap = gx.hypot(gy);
    if gap > CLOSING_GAP_FACTOR * median {
        return Err(InputError::new(
            "the line's ends",
            format!("{gap:.1} m apart"),
            format!(
                "a closed loop: the last point within {:.0} m of the first ({CLOSING_GAP_FACTOR} times the median spacing of {median:.1} m); is the line open?",
                CLOSING_GAP_FACTOR * median
            ),
        ));
    }
    if gap < REPEATED_M {
        return Err(InputError::new(
            format!("point {}", n - 1),
            format!("({}, {})", x[n - 1], y[n - 1]),
            "the last point repeats the first: leave it out (the loop closes by itself)",
        ));
    }
    for i in 0..n {
        let (ax, ay) = seg((i + n - 1) % n);
        let (bx, by) = seg(i);
        let turn = (ax * by - ay * bx).atan2(ax * bx + ay * by).abs();
        if turn > DOUBLING_BACK_RAD {
            return Err(InputError::new(
                format!("point {i}"),
                format!("({}, {})", x[i], y[i]),
                format!(
                    "a line that runs on without turning back: the segments before and after it turn by {:.0}°, doubling back (at most 150°)",
                    turn.to_degrees()
                ),
            ));
        }
    }
    Ok(())
}

/// Signed curvature at each point from the circle through it and its two neighbours.
fn raw_curvature(x: &[f64], y: &[f64]) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|i| {
            let (p, q) = ((i + n - 1) % n, (i + 1) % n);
            let (ax, ay) = (x[i] - x[p], y[i] - y[p]);
            let (bx, by) = (x[q] - x[i], y[q] - y[i]);
            let (cx, cy) = (x[q] - x[p], y[q] - y[p]);
            2.0 * (ax * by - ay * bx) / (ax.hypot(ay) * bx.hypot(by) * cx.hypot(cy))
        })
        .collect()
}

/// The periodic moving average of `v` over `width` metres of line: each point stands for
/// the line from half-way to its neighbours, and weighs as much of it as lies inside the
/// window, so that the average moves continuously with the width.
fn smooth_periodic(v: &[f64], ds: &[f64], width: f64) -> Vec<f64> {
    let n = v.len();
    let half = width / 2.0;
    if half <= 0.0 {
        return v.to_vec();
    }
    (0..n)
        .map(|i| {
            let own = (0.5 * ds[i]).min(half) + (0.5 * ds[(i + n - 1) % n]).min(half);
            let (mut sum, mut w) = (v[i] * own, own);
            for forward in [true, false] {
                // Distance from point i to point k along the line, and k's half-segments
                // towards i and away from it.
                let (mut k, mut dist) = (i, 0.0);
                for _ in 1..n {
                    let (step, next) = if forward {
                        (ds[k], (k + 1) % n)
                    } else {
                        let prev = (k + n - 1) % n;
                        (ds[prev], prev)
                    };
                    dist += step;
                    k = next;
                    let near = dist - 0.5 * step;
                    if near >= half {
                        break;
                    }
                    let away = if forward { ds[k] } else { ds[(k + n - 1) % n] };
                    let inside = (dist + 0.5 * away).min(half) - near;
                    sum += v[k] * inside;
                    w += inside;
                }
            }
            sum / w
        })
        .collect()
}

/// The race lines built into the binary: (name, CSV text). Each file's first line names
/// its source and licence (LGPL-3.0, problems/tracks/LICENSE).
pub const BUILT_IN: [(&str, &str); 8] = [
    (
        "budapest",
        include_str!("../../problems/tracks/budapest.csv"),
    ),
    (
        "catalunya",
        include_str!("../../problems/tracks/catalunya.csv"),
    ),
    ("monza", include_str!("../../problems/tracks/monza.csv")),
    ("sakhir", include_str!("../../problems/tracks/sakhir.csv")),
    (
        "shanghai",
        include_str!("../../problems/tracks/shanghai.csv"),
    ),
    (
        "silverstone",
        include_str!("../../problems/tracks/silverstone.csv"),
    ),
    ("spa", include_str!("../../problems/tracks/spa.csv")),
    ("suzuka", include_str!("../../problems/tracks/suzuka.csv")),
];

/// The licence of the built-in race lines, to ship beside them.
pub const BUILT_IN_LICENCE: &str = include_str!("../../problems/tracks/LICENSE");

impl Track {
    /// A built-in race line by name (`monza`), or `None`.
    pub fn built_in(name: &str, smoothing_m: f64) -> Option<Result<Track, InputError>> {
        BUILT_IN
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(n, text)| Track::from_csv(n, &format!("--track {n}"), text, smoothing_m))
    }
}

impl Track {
    /// The race line `spec` names: a built-in name (`monza`) or the path of a CSV file.
    /// `field` names the input in errors (`lap.track`, `--track`).
    pub fn load(spec: &str, field: &str, smoothing_m: f64) -> Result<Track, KersError> {
        if let Some(t) = Track::built_in(spec, smoothing_m) {
            return Ok(t?);
        }
        let path = std::path::Path::new(spec);
        if !path.exists() {
            let names: Vec<&str> = BUILT_IN.iter().map(|(n, _)| *n).collect();
            return Err(InputError::new(
                field,
                spec,
                format!(
                    "a built-in race line ({}) or the path of a CSV file of x, y in metres",
                    names.join(", ")
                ),
            )
            .into());
        }
        let text = std::fs::read_to_string(path).map_err(|source| KersError::Io {
            context: format!("cannot read {}", path.display()),
            source,
        })?;
        let name = path
            .file_stem()
            .map_or_else(|| spec.to_string(), |s| s.to_string_lossy().into_owned());
        Ok(Track::from_csv(&name, spec, &text, smoothing_m)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(r: f64, n: usize) -> (Vec<f64>, Vec<f64>) {
        (0..n)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / n as f64;
                (r * a.cos(), r * a.sin())
            })
            .unzip()
    }

    #[test]
    fn a_circle_has_the_curvature_of_its_radius() {
        let (x, y) = circle(150.0, 200);
        let t = Track::new("circle", "", x, y, 15.0).unwrap();
        for k in t.kappa() {
            assert!((k - 1.0 / 150.0).abs() < 1e-4 / 150.0, "{k}");
        }
        let exact = std::f64::consts::TAU * 150.0;
        assert!((t.length() - exact).abs() / exact < 1e-3);
    }

    #[test]
    fn bad_lines_are_refused_by_what_is_wrong() {
        let (x, y) = circle(150.0, 20);
        assert!(Track::new("c", "", x, y, 15.0)
            .unwrap_err()
            .allowed
            .contains("at least"));
        let (mut x, mut y) = circle(150.0, 200);
        x[10] = x[9];
        y[10] = y[9];
        assert!(Track::new("c", "", x, y, 15.0)
            .unwrap_err()
            .allowed
            .contains("repeats"));
        let (x, y) = circle(150.0, 200);
        let (x, y) = (x[..150].to_vec(), y[..150].to_vec());
        assert!(Track::new("c", "", x, y, 15.0)
            .unwrap_err()
            .allowed
            .contains("open"));
        let (mut x, mut y) = circle(150.0, 200);
        (x[50], y[50]) = (x[48], y[48] + 0.5);
        assert!(Track::new("c", "", x, y, 15.0)
            .unwrap_err()
            .allowed
            .contains("doubling back"));
    }
}
