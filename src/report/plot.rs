//! SVG line plots, bar charts and heatmaps (plotters, SVG backend, no system fonts).
//!
//! Labels are laid out by [`super::layout`]: annotations and event labels go where their
//! estimated boxes meet no other label and stay inside the plotting area, and a legend
//! goes into the corner of the plotting area that has no data under it, or beside the
//! plotting area when every corner has. Every series is drawn so that it can be seen:
//! its own colour, dash and marker (from the style table of [`super::style`]), markers at
//! its points where it has too few for a line, markers spaced along it where it may lie
//! on another series, a band of its range where it chatters, and the lines in order of
//! weight (solid, then dashed over them, then the bold optimum, then every marker). A
//! plot with nothing to draw says so. Large inputs stay small: a line is thinned to a few
//! points per pixel column, markers to one per pixel, and a heatmap of more than
//! [`HEATMAP_MAX_CELLS`] cells is drawn in blocks of grid points.

use std::collections::HashSet;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use crate::error::KersError;
use crate::report::layout::{
    err, fit_font, font_px, label, leader, text_size, Bx, Occupancy, Placer,
};
use crate::report::style::look;
pub use crate::report::style::{color, Dash, Mark, Role, Shape, PALETTE_LEN};
use crate::report::ticks::{
    axis_number, geometric, log_ticks, round_ticks, scale_ticks, sig, tick_text,
};
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Canvas of a line plot or bar chart, pixels.
const W: u32 = 900;
const H: u32 = 520;
/// plotters font sizes (SVG size × 1.24).
const TITLE_FONT: f64 = 22.0;
const TICK_FONT: f64 = 14.0;
const LEGEND_FONT: f64 = 13.0;
const NOTE_FONT: f64 = 12.0;

/// A line with fewer points than this is drawn with a marker at each (unless it has
/// markers along it).
const SPARSE_POINTS: usize = 25;
/// A line that swings over a tenth of the plot's height at least this many times
/// chatters: it is drawn as the band of its range, which would otherwise be a solid
/// block of strokes over every other series.
const CHATTER_SWINGS: usize = 30;
/// A line whose cells lie under later lines in at least this share gets markers along.
const BURIED_SHARE: f64 = 0.6;
/// Width of a band's columns, pixels.
const BAND_COLUMN: f64 = 4.0;

/// One series of a plot: a line or a set of markers.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text; an empty name leaves the series out of the legend.
    pub name: String,
    /// (x, y) in the axes' units; a point that is not finite breaks the line there.
    pub points: Vec<(f64, f64)>,
    /// Index into the palette ([`color`], cyclic).
    pub color: usize,
    /// The stroke pattern (changed to a free one when an earlier named series has the
    /// same colour and pattern).
    pub dash: Dash,
    /// Draw markers instead of a line.
    pub markers: bool,
    /// The marker (None: a filled circle) at the points of a marker series, of a sparse
    /// line, of a line's isolated points, and along the line where `along`.
    pub mark: Option<Mark>,
    /// Markers spaced along the line, offset from the other series' (curves that lie on
    /// one another stay visible).
    pub along: bool,
    /// Thickest, and drawn over every other line (the optimum).
    pub bold: bool,
}

impl Series {
    /// A solid line of `points` in palette colour `color`.
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>, color: usize) -> Self {
        Series {
            name: name.into(),
            points,
            color,
            dash: Dash::Solid,
            markers: false,
            mark: None,
            along: false,
            bold: false,
        }
    }
    /// A line in the look the style table gives `role`.
    pub fn of(role: Role, name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        let l = look(role);
        Series {
            dash: l.dash,
            mark: l.mark,
            along: l.along,
            bold: l.bold,
            ..Series::line(name, points, l.color)
        }
    }
    /// The same series, dashed.
    pub fn dashed(self) -> Self {
        self.dash(Dash::Dashed)
    }
    /// The same series in stroke pattern `dash`.
    pub fn dash(mut self, dash: Dash) -> Self {
        self.dash = dash;
        self
    }
    /// The same series drawn as markers.
    pub fn markers(mut self) -> Self {
        self.markers = true;
        self
    }
    /// The same series drawn last and thickest.
    pub fn bold(mut self) -> Self {
        self.bold = true;
        self
    }
    fn width(&self) -> u32 {
        if self.bold {
            4
        } else {
            2
        }
    }
    fn marker(&self) -> Mark {
        self.mark.unwrap_or_default()
    }
}

/// A line plot with optional vertical markers (events such as lock-up).
#[derive(Debug, Clone, Default)]
pub struct LinePlot {
    /// Title above the plot (its font shrunk to fit the width).
    pub title: String,
    /// The x axis's label, with its unit.
    pub x_label: String,
    /// The y axis's label, with its unit.
    pub y_label: String,
    /// The lines and marker sets.
    pub series: Vec<Series>,
    /// Vertical lines: (x, label).
    pub vlines: Vec<(f64, String)>,
    /// Horizontal lines: (y, label).
    pub hlines: Vec<(f64, String)>,
    /// Text next to a point: (x, y, label), for labelling markers without a legend.
    pub annotations: Vec<(f64, f64, String)>,
    /// The x axis's span; None: the data's. Lines are cut at its ends.
    pub x_range: Option<(f64, f64)>,
    /// A log x axis (ticks at the powers of ten; points with x <= 0 are left out).
    pub log_x: bool,
    /// The text of an x tick at value x (None: the number).
    pub x_format: Option<fn(f64) -> String>,
    /// Why there may be no data, said in the plot when no series has a point.
    pub no_data: String,
}

fn range_of(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 * hi.abs().max(1.0) {
        let pad = hi.abs().max(1.0) * 0.05;
        return (lo - pad, hi + pad);
    }
    let pad = (hi - lo) * 0.05;
    (lo - pad, hi + pad)
}

/// The points of a line within x0..=x1, with the crossings of the ends added.
fn clip_x(p: &[(f64, f64)], x0: f64, x1: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(p.len());
    for (k, &q) in p.iter().enumerate() {
        if k > 0 {
            let a = p[k - 1];
            let mut cuts: Vec<f64> = [x0, x1]
                .into_iter()
                .filter(|b| (a.0 - b) * (q.0 - b) < 0.0)
                .collect();
            if q.0 < a.0 {
                cuts.reverse();
            }
            for b in cuts {
                let t = (b - a.0) / (q.0 - a.0);
                out.push((b, a.1 + t * (q.1 - a.1)));
            }
        }
        if q.0 >= x0 && q.0 <= x1 {
            out.push(q);
        }
    }
    out
}

/// A line of many points cut to at most four per pixel column (first, lowest, highest,
/// last), which draws the same.
fn thin(p: Vec<(f64, f64)>, x0: f64, x1: f64, columns: usize) -> Vec<(f64, f64)> {
    if p.len() <= 4 * columns || x1 <= x0 {
        return p;
    }
    let col = |x: f64| ((x - x0) / (x1 - x0) * columns as f64).floor() as i64;
    let mut out = Vec::new();
    let mut i = 0;
    while i < p.len() {
        let c = col(p[i].0);
        let (mut j, mut lo, mut hi) = (i, i, i);
        while j < p.len() && col(p[j].0) == c {
            if p[j].1 < p[lo].1 {
                lo = j;
            }
            if p[j].1 > p[hi].1 {
                hi = j;
            }
            j += 1;
        }
        let mut keep = [i, lo, hi, j - 1];
        keep.sort_unstable();
        let mut last = usize::MAX;
        for k in keep {
            if k != last {
                out.push(p[k]);
                last = k;
            }
        }
        i = j;
    }
    out
}

/// Markers cut to one per pixel.
fn one_per_pixel(p: Vec<(f64, f64)>, x: (f64, f64), y: (f64, f64)) -> Vec<(f64, f64)> {
    if p.len() <= 2000 {
        return p;
    }
    let mut seen = HashSet::new();
    p.into_iter()
        .filter(|q| {
            let c = ((q.0 - x.0) / (x.1 - x.0) * W as f64) as i64;
            let r = ((q.1 - y.0) / (y.1 - y.0) * H as f64) as i64;
            seen.insert((c, r))
        })
        .collect()
}

/// The runs of finite points of a line (a point that is not finite breaks it).
fn runs_of(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    points
        .split(|p| !(p.0.is_finite() && p.1.is_finite()))
        .filter(|r| !r.is_empty())
        .map(|r| r.to_vec())
        .collect()
}

/// How often a line swings by more than `amplitude` (a reversal of direction after
/// a rise or fall of at least that much).
fn swings(p: &[(f64, f64)], amplitude: f64) -> usize {
    let Some(first) = p.first() else { return 0 };
    let (mut ext, mut dir, mut n) = (first.1, 0i8, 0);
    for &(_, v) in p {
        match dir {
            1 if v > ext => ext = v,
            -1 if v < ext => ext = v,
            1 | -1 if (v - ext).abs() > amplitude => {
                dir = -dir;
                ext = v;
                n += 1;
            }
            0 if (v - ext).abs() > amplitude => {
                dir = if v > ext { 1 } else { -1 };
                ext = v;
            }
            _ => {}
        }
    }
    n
}

/// The band of a line's range: (x, low, high) per column of [`BAND_COLUMN`] pixels,
/// each widened to its neighbours' so that the band closes over the swings.
fn band_of(p: &[(f64, f64)], x0: f64, x1: f64) -> Vec<(f64, f64, f64)> {
    let columns = (W as f64 / BAND_COLUMN) as i64;
    let col = |x: f64| ((x - x0) / (x1 - x0) * columns as f64).floor() as i64;
    let mut cols: Vec<(i64, f64, f64, f64)> = Vec::new();
    for (k, &(x, y)) in p.iter().enumerate() {
        let c = col(x);
        // The segment from the previous point reaches into this column too.
        let prev = if k > 0 { p[k - 1].1 } else { y };
        match cols.last_mut() {
            Some(last) if last.0 == c => {
                last.2 = last.2.min(y);
                last.3 = last.3.max(y);
            }
            _ => cols.push((c, x, y.min(prev), y.max(prev))),
        }
    }
    (0..cols.len())
        .map(|i| {
            let near = &cols[i.saturating_sub(1)..(i + 2).min(cols.len())];
            let lo = near.iter().map(|c| c.2).fold(f64::INFINITY, f64::min);
            let hi = near.iter().map(|c| c.3).fold(f64::NEG_INFINITY, f64::max);
            (cols[i].1, lo, hi)
        })
        .collect()
}

/// Points every 2 pixels along a polyline, each with its distance along the line.
fn arc_points(px: &[(f64, f64)]) -> Vec<ArcPoint> {
    const STEP: f64 = 2.0;
    let mut out: Vec<ArcPoint> = px.first().map(|p| (0.0, *p)).into_iter().collect();
    let (mut walked, mut next) = (0.0, STEP);
    for w in px.windows(2) {
        let l = (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1);
        while next <= walked + l {
            let t = (next - walked) / l;
            let p = (
                w[0].0 + t * (w[1].0 - w[0].0),
                w[0].1 + t * (w[1].1 - w[0].1),
            );
            out.push((next, p));
            next += STEP;
        }
        walked += l;
    }
    out
}

/// Closest two markers placed along lines come, centre to centre, pixels.
const MARK_GAP: f64 = 12.0;

/// A point of a line (distance along it, pixel position).
type ArcPoint = (f64, (f64, f64));

/// How far `p` is from the nearest of `placed`, pixels.
fn clearance(p: (f64, f64), placed: &[(f64, f64)]) -> f64 {
    placed
        .iter()
        .map(|q| (p.0 - q.0).hypot(p.1 - q.1))
        .fold(f64::INFINITY, f64::min)
}

/// The first marker of a line: the first place from `start` along it that meets no
/// marker placed, else the first such place before it, else the freest place.
fn first_mark(line: &[ArcPoint], start: f64, placed: &[(f64, f64)]) -> Option<ArcPoint> {
    let free = |a: &&ArcPoint| clearance(a.1, placed) >= MARK_GAP;
    line.iter()
        .filter(|a| a.0 >= start)
        .find(free)
        .or_else(|| line.iter().find(free))
        .or_else(|| {
            line.iter()
                .max_by(|a, b| clearance(a.1, placed).total_cmp(&clearance(b.1, placed)))
        })
        .copied()
}

/// Further markers of a line that has `own`: each at least `spacing` along it from
/// the others and clear of every marker placed.
fn more_marks(
    line: &[ArcPoint],
    spacing: f64,
    own: &mut Vec<ArcPoint>,
    placed: &mut Vec<(f64, f64)>,
) {
    for &(arc, p) in line {
        let apart = own.iter().all(|o| (o.0 - arc).abs() >= spacing);
        if apart && clearance(p, placed) >= MARK_GAP {
            own.push((arc, p));
            placed.push(p);
        }
    }
}

/// The dash of each series: its own, unless a series before it has the same colour and
/// dash, in which case the first pattern that makes it distinct.
fn distinct_dashes(series: &[Series]) -> Vec<Dash> {
    let mut used: Vec<(usize, Dash)> = Vec::new();
    series
        .iter()
        .map(|s| {
            if s.markers || s.name.is_empty() {
                return s.dash;
            }
            let c = s.color % PALETTE_LEN;
            let d = std::iter::once(s.dash)
                .chain(Dash::ALL)
                .find(|d| !used.contains(&(c, *d)))
                .unwrap_or(s.dash);
            used.push((c, d));
            d
        })
        .collect()
}

/// What a series draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ink {
    /// Its line (and markers at its points where it is sparse).
    Line,
    /// Markers only.
    Points,
    /// The band of its range (a chattering line).
    Band,
}

/// One row of a legend.
#[derive(Debug, Clone)]
struct Entry {
    name: String,
    color: RGBColor,
    dash: Dash,
    ink: Ink,
    /// The marker drawn on the swatch, if the series shows one.
    mark: Option<Mark>,
    width: u32,
    /// The series has nothing to draw (its name says so, no swatch).
    empty: bool,
}

/// A legend: its rows and its size in pixels.
#[derive(Debug, Clone)]
struct Legend {
    entries: Vec<Entry>,
    w: f64,
    h: f64,
}

const ROW: f64 = 15.0;
const PAD: f64 = 6.0;
const SWATCH: f64 = 30.0;

impl Legend {
    fn new(entries: Vec<Entry>) -> Option<Legend> {
        if entries.is_empty() {
            return None;
        }
        let text_w = entries
            .iter()
            .map(|e| text_size(&e.name, LEGEND_FONT).0)
            .fold(0.0, f64::max);
        let n = entries.len() as f64;
        Some(Legend {
            w: PAD + SWATCH + 6.0 + text_w + PAD,
            h: 2.0 * PAD + (n - 1.0) * ROW + font_px(LEGEND_FONT),
            entries,
        })
    }
    /// The first place inside `area` (corners first, then the middles of the sides)
    /// with no data under it.
    fn inside(&self, area: Bx, occ: &Occupancy) -> Option<Bx> {
        let m = 8.0;
        let (l, r, c) = (
            area.x0 + m,
            area.x1 - m - self.w,
            (area.x0 + area.x1 - self.w) / 2.0,
        );
        let (t, b, mid) = (
            area.y0 + m,
            area.y1 - m - self.h,
            (area.y0 + area.y1 - self.h) / 2.0,
        );
        [
            (r, t),
            (l, t),
            (r, b),
            (l, b),
            (c, t),
            (c, b),
            (r, mid),
            (l, mid),
        ]
        .into_iter()
        .map(|(x, y)| Bx::new(x, y, self.w, self.h))
        .find(|b| b.within(&area) && occ.cost(&b.grow(4.0)) == 0)
    }
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        at: Bx,
    ) -> Result<(), KersError> {
        let px = |x: f64, y: f64| (x.round() as i32, y.round() as i32);
        root.draw(&Rectangle::new(
            [px(at.x0, at.y0), px(at.x1, at.y1)],
            WHITE.mix(0.9).filled(),
        ))
        .map_err(err)?;
        root.draw(&Rectangle::new(
            [px(at.x0, at.y0), px(at.x1, at.y1)],
            BLACK.mix(0.3).stroke_width(1),
        ))
        .map_err(err)?;
        let fh = font_px(LEGEND_FONT);
        for (k, e) in self.entries.iter().enumerate() {
            let y = at.y0 + PAD + k as f64 * ROW;
            let mid = y + fh / 2.0;
            let (a, b) = (at.x0 + PAD, at.x0 + PAD + SWATCH);
            let style = ShapeStyle::from(&e.color).stroke_width(e.width.max(2));
            match e.ink {
                _ if e.empty => {}
                Ink::Points => {}
                Ink::Line => swatch(root, (a, mid), (b, mid), e.dash, style)?,
                Ink::Band => {
                    let r = [px(a, mid - 4.0), px(b, mid + 4.0)];
                    root.draw(&Rectangle::new(r, e.color.mix(BAND_ALPHA).filled()))
                        .map_err(err)?;
                    root.draw(&Rectangle::new(r, e.color.stroke_width(1)))
                        .map_err(err)?;
                }
            }
            if let (Some(m), false) = (e.mark, e.empty) {
                m.draw(root, ((a + b) / 2.0, mid), e.color)?;
            }
            label(
                root,
                &Bx::new(b + 6.0, y, 0.0, fh),
                &e.name,
                LEGEND_FONT,
                &BLACK,
                false,
            )?;
        }
        Ok(())
    }
}

/// Opacity of a chattering series' band.
const BAND_ALPHA: f64 = 0.3;

/// A short line from a to b in a dash pattern (pixels).
fn swatch<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    a: (f64, f64),
    b: (f64, f64),
    dash: Dash,
    style: ShapeStyle,
) -> Result<(), KersError> {
    let px = |p: (f64, f64)| (p.0.round() as i32, p.1.round() as i32);
    match dash.pattern() {
        None => root.draw(&PathElement::new(vec![px(a), px(b)], style)),
        Some((on, off)) => root.draw(&DashedPathElement::new(vec![px(a), px(b)], on, off, style)),
    }
    .map_err(err)
}

/// The plotting area of a chart, in canvas pixels.
pub(crate) fn area_of<DB: DrawingBackend>(
    chart: &ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
) -> Bx {
    let (xr, yr) = chart.plotting_area().get_pixel_range();
    Bx {
        x0: xr.start as f64,
        y0: yr.start as f64,
        x1: xr.end as f64,
        y1: yr.end as f64,
    }
}

/// A data point's pixel position in a chart.
pub(crate) fn to_px<DB: DrawingBackend>(
    chart: &ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    p: (f64, f64),
) -> (f64, f64) {
    let (x, y) = chart.backend_coord(&p);
    (x as f64, y as f64)
}

/// Groups of points (indices) each within `d` pixels of another of its group, in the
/// order of their first member.
fn clusters(points: &[(f64, f64)], d: f64) -> Vec<Vec<usize>> {
    let mut group: Vec<usize> = (0..points.len()).collect();
    for i in 0..points.len() {
        for j in 0..i {
            let (a, b) = (points[i], points[j]);
            if (a.0 - b.0).hypot(a.1 - b.1) <= d {
                let (gi, gj) = (group[i], group[j]);
                for g in group.iter_mut() {
                    if *g == gi {
                        *g = gj;
                    }
                }
            }
        }
    }
    let mut out: Vec<Vec<usize>> = Vec::new();
    for i in 0..points.len() {
        match out.iter_mut().find(|g| group[g[0]] == group[i]) {
            Some(g) => g.push(i),
            None => out.push(vec![i]),
        }
    }
    out
}

/// A series as drawn: its dash, what it inks and where.
#[derive(Debug, Clone)]
struct Drawn<'a> {
    s: &'a Series,
    dash: Dash,
    ink: Ink,
    /// The pieces of its line (clipped, thinned).
    runs: Vec<Vec<(f64, f64)>>,
    /// Its band: (x, low, high).
    band: Vec<(f64, f64, f64)>,
    /// Where a marker goes at a data point.
    dots: Vec<(f64, f64)>,
    /// Its line lies mostly under lines drawn after it: markers go along it.
    buried: bool,
}

impl Drawn<'_> {
    fn is_empty(&self) -> bool {
        self.runs.iter().all(|r| r.len() < 2) && self.band.is_empty() && self.dots.is_empty()
    }
    /// Whether markers go along its line.
    fn along(&self) -> bool {
        self.ink == Ink::Line && (self.s.along || self.buried) && self.dots.is_empty()
    }
    /// The marker its legend swatch shows.
    fn swatch_mark(&self) -> Option<Mark> {
        match self.ink {
            Ink::Points => Some(self.s.marker()),
            Ink::Line if self.along() || !self.dots.is_empty() => Some(self.s.marker()),
            _ => None,
        }
    }
}

/// What a line plot draws, ready: points clipped and thinned, dashes made distinct.
struct Prepared<'a> {
    series: Vec<Drawn<'a>>,
    vlines: Vec<(f64, &'a str)>,
    annotations: Vec<&'a (f64, f64, String)>,
    x: (f64, f64),
    y: (f64, f64),
}

impl Prepared<'_> {
    fn is_empty(&self) -> bool {
        self.series.iter().all(Drawn::is_empty)
    }
    /// The series in the order they are drawn: bands first, then solid lines, dashed
    /// lines over them, and the bold ones last.
    fn draw_order(&self) -> Vec<&Drawn<'_>> {
        let mut order: Vec<&Drawn> = self.series.iter().collect();
        order.sort_by_key(|d| (d.ink != Ink::Band, d.s.bold, d.dash != Dash::Solid));
        order
    }
}

/// The x of a point on the plot's axis.
fn axis_x(log: bool, x: f64) -> f64 {
    match (log, x > 0.0) {
        (false, _) => x,
        (true, true) => x.log10(),
        (true, false) => f64::NAN,
    }
}

impl LinePlot {
    /// An empty plot with this title and these axis labels.
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Self {
        LinePlot {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Default::default()
        }
    }

    /// Each series' runs of points on the plot's axes, clipped to the x span.
    fn clipped(&self, x0: f64, x1: f64) -> Vec<Vec<Vec<(f64, f64)>>> {
        self.series
            .iter()
            .map(|s| {
                let p: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .map(|q| (axis_x(self.log_x, q.0), q.1))
                    .collect();
                runs_of(&p)
                    .into_iter()
                    .map(|r| {
                        if s.markers {
                            r.into_iter().filter(|q| q.0 >= x0 && q.0 <= x1).collect()
                        } else {
                            clip_x(&r, x0, x1)
                        }
                    })
                    .filter(|r: &Vec<(f64, f64)>| !r.is_empty())
                    .collect()
            })
            .collect()
    }

    fn prepare(&self) -> Prepared<'_> {
        let (x0, x1) = match self.x_range {
            // A log axis a little wider than asked, so that its end ticks stay on the canvas.
            Some((a, b)) if self.log_x => {
                let (a, b) = (axis_x(true, a), axis_x(true, b));
                let pad = 0.03 * (b - a);
                (a - pad, b + pad)
            }
            Some((a, b)) => (a, b),
            None => range_of(
                self.series
                    .iter()
                    .flat_map(|s| s.points.iter().map(|p| p.0))
                    .chain(self.vlines.iter().map(|v| v.0))
                    .map(|x| axis_x(self.log_x, x)),
            ),
        };
        let clipped = self.clipped(x0, x1);
        let (y0, y1) = range_of(
            clipped
                .iter()
                .flatten()
                .flatten()
                .map(|p| p.1)
                .chain(self.hlines.iter().map(|h| h.0)),
        );
        let dashes = distinct_dashes(&self.series);
        let series = self
            .series
            .iter()
            .zip(dashes)
            .zip(clipped)
            .map(|((s, dash), runs)| self.drawn(s, dash, runs, (x0, x1), (y0, y1)))
            .collect();
        let inside = |x: f64| x >= x0 && x <= x1;
        Prepared {
            series,
            vlines: self
                .vlines
                .iter()
                .map(|v| (axis_x(self.log_x, v.0), v.1.as_str()))
                .filter(|v| inside(v.0))
                .collect(),
            annotations: self.annotations.iter().filter(|a| inside(a.0)).collect(),
            x: (x0, x1),
            y: (y0, y1),
        }
    }

    /// How series `s` with these runs of points is drawn.
    fn drawn<'a>(
        &self,
        s: &'a Series,
        dash: Dash,
        runs: Vec<Vec<(f64, f64)>>,
        x: (f64, f64),
        y: (f64, f64),
    ) -> Drawn<'a> {
        let mut d = Drawn {
            s,
            dash,
            ink: Ink::Line,
            runs: Vec::new(),
            band: Vec::new(),
            dots: Vec::new(),
            buried: false,
        };
        if s.markers {
            d.ink = Ink::Points;
            d.dots = one_per_pixel(runs.concat(), x, y);
            return d;
        }
        let amplitude = 0.1 * (y.1 - y.0);
        if runs.iter().map(|r| swings(r, amplitude)).sum::<usize>() >= CHATTER_SWINGS {
            d.ink = Ink::Band;
            d.band = runs.iter().flat_map(|r| band_of(r, x.0, x.1)).collect();
            return d;
        }
        let n: usize = runs.iter().map(Vec::len).sum();
        // A sparse line's points are marked, unless markers go along it (the points of
        // curves that lie on one another would share their markers' places).
        d.dots = if n < SPARSE_POINTS && !s.along {
            runs.concat()
        } else {
            runs.iter()
                .filter(|r| r.len() == 1)
                .flatten()
                .copied()
                .collect()
        };
        d.runs = runs
            .into_iter()
            .map(|r| thin(r, x.0, x.1, W as usize))
            .collect();
        d
    }

    fn legend(prep: &Prepared) -> Option<Legend> {
        if prep.is_empty() {
            return None;
        }
        Legend::new(
            prep.series
                .iter()
                .filter(|d| !d.s.name.is_empty())
                .map(|d| {
                    let empty = d.is_empty();
                    let name = match (empty, d.ink) {
                        (true, _) => format!("{} (no data)", d.s.name),
                        (false, Ink::Band) => format!("{} (chatters; band: its range)", d.s.name),
                        _ => d.s.name.clone(),
                    };
                    Entry {
                        name,
                        color: color(d.s.color),
                        dash: d.dash,
                        ink: d.ink,
                        mark: d.swatch_mark(),
                        width: d.s.width(),
                        empty,
                    }
                })
                .collect(),
        )
    }

    fn chart<'a, DB: DrawingBackend>(
        &self,
        root: &'a DrawingArea<DB, Shift>,
        prep: &Prepared,
        right: f64,
    ) -> Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>, KersError> {
        // plotters centres the caption over the chart, left of the legend's margin.
        let size = fit_font(&self.title, TITLE_FONT, W as f64 - 40.0 - right);
        ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", size))
            .margin(12)
            // Room for half the last x tick's label, centred on the right edge.
            .margin_right(28 + right.ceil() as u32)
            .x_label_area_size(48)
            .y_label_area_size(78)
            .build_cartesian_2d(prep.x.0..prep.x.1, prep.y.0..prep.y.1)
            .map_err(err)
    }

    /// Whether each series' line lies, in most of the 4-pixel cells it passes, under
    /// lines drawn after it (a line of another series on the same curve).
    fn buried<DB: DrawingBackend>(
        chart: &ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        prep: &Prepared,
    ) -> Vec<bool> {
        let cells = |d: &Drawn| -> HashSet<(i64, i64)> {
            let mut set = HashSet::new();
            for r in &d.runs {
                let px: Vec<(f64, f64)> = r.iter().map(|q| to_px(chart, *q)).collect();
                for (_, p) in arc_points(&px) {
                    set.insert(((p.0 / 4.0).floor() as i64, (p.1 / 4.0).floor() as i64));
                }
            }
            set
        };
        let order = prep.draw_order();
        let sets: Vec<HashSet<(i64, i64)>> = order.iter().map(|d| cells(d)).collect();
        let mut buried = vec![false; prep.series.len()];
        for (k, d) in order.iter().enumerate() {
            if d.ink != Ink::Line || sets[k].is_empty() {
                continue;
            }
            let covered = sets[k]
                .iter()
                .filter(|c| sets[k + 1..].iter().any(|s| s.contains(c)))
                .count();
            let i = prep.series.iter().position(|e| std::ptr::eq(e, *d));
            if let Some(i) = i {
                buried[i] = covered as f64 >= BURIED_SHARE * sets[k].len() as f64;
            }
        }
        buried
    }

    /// Pixel positions of the markers spaced along each series' line (empty for a
    /// series without them), each series offset from the others by a share of the
    /// spacing, and kept clear of the markers placed before (the shortest lines place
    /// theirs first, having the fewest places).
    fn along_marks<DB: DrawingBackend>(
        chart: &ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        prep: &Prepared,
    ) -> Vec<Vec<(f64, f64)>> {
        let lines: Vec<Option<Vec<ArcPoint>>> = prep
            .series
            .iter()
            .map(|d| {
                d.along().then(|| {
                    let px: Vec<(f64, f64)> =
                        d.runs.concat().iter().map(|q| to_px(chart, *q)).collect();
                    arc_points(&px)
                })
            })
            .collect();
        let n = lines.iter().flatten().count();
        let spacing = (14.0 * n as f64).max(100.0);
        let mut placed: Vec<(f64, f64)> = prep
            .series
            .iter()
            .flat_map(|d| d.dots.iter().map(|q| to_px(chart, *q)))
            .collect();
        let mut order: Vec<(usize, usize)> = lines
            .iter()
            .enumerate()
            .filter_map(|(i, l)| l.as_ref().map(|_| i))
            .enumerate()
            .collect();
        let length = |i: usize| {
            lines[i]
                .as_ref()
                .and_then(|l| l.last())
                .map_or(0.0, |p| p.0)
        };
        order.sort_by(|a, b| length(a.1).total_cmp(&length(b.1)));
        // One marker for every line first, then the rest: lines that lie on one
        // another share the places.
        let mut own: Vec<Vec<ArcPoint>> = vec![Vec::new(); prep.series.len()];
        for &(k, i) in &order {
            let line = lines[i].as_deref().unwrap_or(&[]);
            let length = length(i);
            let phase = (k as f64 + 0.5) / n as f64;
            if let Some(m) = first_mark(line, phase * spacing.min(length), &placed) {
                own[i].push(m);
                placed.push(m.1);
            }
        }
        for &(_, i) in &order {
            let line = lines[i].as_deref().unwrap_or(&[]);
            // A short line gets room for more than one.
            let spacing = spacing.min(length(i) / 3.0).max(MARK_GAP);
            more_marks(line, spacing, &mut own[i], &mut placed);
        }
        own.into_iter()
            .map(|m| m.into_iter().map(|a| a.1).collect())
            .collect()
    }

    /// Where the data of the plot lies on the canvas.
    fn occupancy<DB: DrawingBackend>(
        &self,
        chart: &ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        prep: &Prepared,
        marks: &[Vec<(f64, f64)>],
    ) -> Occupancy {
        let mut occ = Occupancy::new(W, H);
        let (y0, y1) = prep.y;
        let (x0, x1) = prep.x;
        for (d, along) in prep.series.iter().zip(marks) {
            for r in &d.runs {
                let p: Vec<(f64, f64)> = r.iter().map(|q| to_px(chart, *q)).collect();
                for w in p.windows(2) {
                    occ.segment(w[0], w[1], if d.s.bold { 2 } else { 1 });
                }
            }
            for &(x, lo, hi) in &d.band {
                occ.segment(to_px(chart, (x, lo)), to_px(chart, (x, hi)), 1);
            }
            let dots = d.dots.iter().map(|q| to_px(chart, *q));
            for q in dots.chain(along.iter().copied()) {
                occ.disc(q, 6.0, 8);
            }
        }
        for (x, _) in &prep.vlines {
            occ.segment(to_px(chart, (*x, y0)), to_px(chart, (*x, y1)), 1);
        }
        for (y, _) in &self.hlines {
            occ.segment(to_px(chart, (x0, *y)), to_px(chart, (x1, *y)), 1);
        }
        for (x, y, _) in &prep.annotations {
            occ.disc(to_px(chart, (*x, *y)), 5.0, 8);
        }
        occ
    }

    /// The text of an x tick at axis position `x`, ticks `step` apart: the formatter's
    /// or the number (a log axis: at the powers of ten only, of the value there).
    fn x_tick(&self, x: f64, step: f64) -> String {
        let (value, step) = if self.log_x {
            if (x - x.round()).abs() > 1e-6 {
                return String::new();
            }
            let v = 10f64.powf(x.round());
            (v, v)
        } else {
            (x, step)
        };
        match self.x_format {
            Some(f) => f(value),
            None => axis_number(value, step),
        }
    }

    /// Draws the bands, the lines and the markers, in that order.
    fn draw_series<DB: DrawingBackend>(
        root: &DrawingArea<DB, Shift>,
        chart: &mut ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        prep: &Prepared,
        marks: &[Vec<(f64, f64)>],
    ) -> Result<(), KersError> {
        for d in prep.draw_order() {
            let c = color(d.s.color);
            let style = ShapeStyle::from(&c).stroke_width(d.s.width());
            if d.ink == Ink::Band {
                let upper = d.band.iter().map(|b| (b.0, b.2));
                let lower = d.band.iter().rev().map(|b| (b.0, b.1));
                let outline: Vec<(f64, f64)> = upper.chain(lower).collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        outline.clone(),
                        c.mix(BAND_ALPHA).filled(),
                    )))
                    .map_err(err)?;
                chart
                    .draw_series(LineSeries::new(outline, c.stroke_width(1)))
                    .map_err(err)?;
                continue;
            }
            for run in d.runs.iter().filter(|r| r.len() > 1) {
                match d.dash.pattern() {
                    Some((on, off)) => chart
                        .draw_series(DashedLineSeries::new(run.clone(), on, off, style))
                        .map(|_| ()),
                    None => chart
                        .draw_series(LineSeries::new(run.clone(), style))
                        .map(|_| ()),
                }
                .map_err(err)?;
            }
        }
        // Markers over every line: filled ones first, outlines (larger) over them.
        let index = |d: &Drawn| prep.series.iter().position(|e| std::ptr::eq(e, d));
        for hollow in [false, true] {
            for d in prep.draw_order() {
                let m = d.s.marker();
                if m.hollow != hollow {
                    continue;
                }
                let c = color(d.s.color);
                let along = index(d).map_or(&[][..], |i| &marks[i][..]);
                let dots = d.dots.iter().map(|q| to_px(chart, *q));
                for p in dots.chain(along.iter().copied()) {
                    m.draw(root, p, c)?;
                }
            }
        }
        Ok(())
    }

    /// Renders to SVG text.
    pub fn to_svg(&self) -> Result<String, KersError> {
        let mut prep = self.prepare();
        // Which lines lie under others, and where the legend goes: found on a dry run
        // of the same layout.
        let mut dry = String::new();
        let root = SVGBackend::with_string(&mut dry, (W, H)).into_drawing_area();
        let chart = self.chart(&root, &prep, 0.0)?;
        for (d, buried) in Self::buried(&chart, &prep).into_iter().enumerate() {
            prep.series[d].buried = buried;
        }
        let legend = Self::legend(&prep);
        let inside = legend.as_ref().and_then(|l| {
            let marks = Self::along_marks(&chart, &prep);
            l.inside(area_of(&chart), &self.occupancy(&chart, &prep, &marks))
        });
        drop(chart);
        drop(root);
        let right = match (&legend, inside) {
            (Some(l), None) => l.w + 14.0,
            _ => 0.0,
        };
        let mut out = String::new();
        {
            let root = SVGBackend::with_string(&mut out, (W, H)).into_drawing_area();
            root.fill(&WHITE).map_err(err)?;
            let mut chart = self.chart(&root, &prep, right)?;
            let decades = (prep.x.1.floor() - prep.x.0.ceil()).max(0.0) as usize + 1;
            // Tick texts to the digits of a tenth of the span (plotters' tick step).
            let x_tick = |x: &f64| self.x_tick(*x, (prep.x.1 - prep.x.0) / 10.0);
            let y_tick = |y: &f64| axis_number(*y, (prep.y.1 - prep.y.0) / 10.0);
            let mut mesh = chart.configure_mesh();
            mesh.x_desc(&self.x_label)
                .y_desc(&self.y_label)
                .label_style(("sans-serif", TICK_FONT))
                .light_line_style(RGBColor(235, 235, 235))
                .x_label_formatter(&x_tick)
                .y_label_formatter(&y_tick);
            if self.log_x {
                mesh.x_labels(decades.clamp(2, 12));
            }
            mesh.draw().map_err(err)?;
            let (x0, x1) = prep.x;
            let (y0, y1) = prep.y;
            for (x, _) in &prep.vlines {
                let style = ShapeStyle::from(&BLACK.mix(0.6)).stroke_width(1);
                chart
                    .draw_series(DashedLineSeries::new(vec![(*x, y0), (*x, y1)], 6, 4, style))
                    .map_err(err)?;
            }
            for (y, _) in &self.hlines {
                let style = ShapeStyle::from(&BLACK.mix(0.5)).stroke_width(1);
                chart
                    .draw_series(DashedLineSeries::new(vec![(x0, *y), (x1, *y)], 6, 4, style))
                    .map_err(err)?;
            }
            let marks = Self::along_marks(&chart, &prep);
            Self::draw_series(&root, &mut chart, &prep, &marks)?;
            let area = area_of(&chart);
            let mut placer = Placer::new(area, self.occupancy(&chart, &prep, &marks));
            if prep.is_empty() {
                self.say_no_data(&root, &mut placer)?;
            }
            if let Some(l) = &legend {
                let at = inside.unwrap_or(Bx::new(area.x1 + 14.0, area.y0, l.w, l.h));
                placer.take(at);
                l.draw(&root, at)?;
            }
            Self::draw_annotations(&root, &chart, &prep, &mut placer)?;
            let line_xs: Vec<f64> = prep
                .vlines
                .iter()
                .map(|(x, _)| to_px(&chart, (*x, y0)).0)
                .collect();
            for (x, text) in &prep.vlines {
                let (px, _) = to_px(&chart, (*x, y0));
                let others: Vec<f64> = line_xs.iter().copied().filter(|o| *o != px).collect();
                if let Some(b) = placer.beside_vline(px, text_size(text, LEGEND_FONT), &others) {
                    label(&root, &b, text, LEGEND_FONT, &BLACK, true)?;
                }
            }
            for (y, text) in &self.hlines {
                let (_, py) = to_px(&chart, (x0, *y));
                if let Some(b) = placer.on_hline(py, text_size(text, LEGEND_FONT)) {
                    label(&root, &b, text, LEGEND_FONT, &BLACK, true)?;
                }
            }
            root.present().map_err(err)?;
        }
        Ok(out)
    }

    /// "no data to plot" (and why, if the plot knows) in the middle of the plotting area.
    fn say_no_data<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        placer: &mut Placer,
    ) -> Result<(), KersError> {
        let area = placer.area;
        let mut lines = vec!["no data to plot".to_string()];
        lines.extend(wrap(&self.no_data, LEGEND_FONT, area.width() - 40.0));
        let h = font_px(LEGEND_FONT) + 4.0;
        let top = (area.y0 + area.y1) / 2.0 - h * lines.len() as f64 / 2.0;
        for (k, line) in lines.iter().enumerate() {
            let (w, fh) = text_size(line, LEGEND_FONT);
            let b = Bx::new((area.x0 + area.x1 - w) / 2.0, top + k as f64 * h, w, fh);
            placer.take(b);
            label(root, &b, line, LEGEND_FONT, &BLACK, true)?;
        }
        Ok(())
    }

    /// The annotations: points that lie on one another share one block of labels, a
    /// line each.
    fn draw_annotations<DB: DrawingBackend>(
        root: &DrawingArea<DB, Shift>,
        chart: &ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        prep: &Prepared,
        placer: &mut Placer,
    ) -> Result<(), KersError> {
        let anchors: Vec<(f64, f64)> = prep
            .annotations
            .iter()
            .map(|(x, y, _)| to_px(chart, (*x, *y)))
            .collect();
        for group in clusters(&anchors, 5.0) {
            let lines: Vec<&str> = group
                .iter()
                .map(|&i| prep.annotations[i].2.as_str())
                .collect();
            let line_h = font_px(NOTE_FONT) + 2.0;
            let w = lines
                .iter()
                .map(|t| text_size(t, NOTE_FONT).0)
                .fold(0.0, f64::max);
            let h = line_h * lines.len() as f64 - 2.0;
            let anchor = anchors[group[0]];
            if let Some((b, tied)) = placer.near(anchor, (w, h)) {
                if tied {
                    leader(root, anchor, &b)?;
                }
                for (k, t) in lines.iter().enumerate() {
                    let line = Bx::new(b.x0, b.y0 + k as f64 * line_h, w, font_px(NOTE_FONT));
                    label(root, &line, t, NOTE_FONT, &BLACK, true)?;
                }
            }
        }
        Ok(())
    }
}

/// A bar of a [`BarChart`].
#[derive(Debug, Clone)]
pub struct Bar {
    /// Under the bar, first line (e.g. `j = 3 (0.233)`).
    pub label: String,
    /// Under the bar, second line (e.g. `gear 7`); may be empty.
    pub note: String,
    /// The value, or why there is none ("infeasible", "iteration limit", ...).
    pub value: Result<f64, String>,
}

/// A bar chart of labelled values (e.g. the objective per CFT ratio), with one bar
/// highlighted and a legend that says what the highlight means.
#[derive(Debug, Clone, Default)]
pub struct BarChart {
    /// Title above the chart (its font shrunk to fit the width).
    pub title: String,
    /// The category axis's label, under the bars' own labels.
    pub x_label: String,
    /// The value axis's label, with its unit.
    pub y_label: String,
    /// The bars, left to right.
    pub bars: Vec<Bar>,
    /// Index of a bar to highlight (the best).
    pub highlight: Option<usize>,
    /// The legend's text for the highlighted bar (e.g. "best: j = 3, gear 7").
    pub highlight_label: String,
    /// The legend's text for the other bars.
    pub others_label: String,
}

/// A value for a label, to six significant digits.
fn short(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (5 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
    if v.abs() < 1e-3 {
        format!("{v:.3e}")
    } else {
        format!("{v:.digits$}")
    }
}

/// Words of `text` in lines of at most `width` pixels at font `size`.
pub(crate) fn wrap(text: &str, size: f64, width: f64) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for w in text.split_whitespace() {
        match lines.last_mut() {
            Some(l) if text_size(&format!("{l} {w}"), size).0 <= width => {
                l.push(' ');
                l.push_str(w);
            }
            _ => lines.push(w.to_string()),
        }
    }
    lines
}

impl BarChart {
    /// Renders to SVG text.
    pub fn to_svg(&self) -> Result<String, KersError> {
        let mut out = String::new();
        {
            let root = SVGBackend::with_string(&mut out, (W, H)).into_drawing_area();
            root.fill(&WHITE).map_err(err)?;
            let n = self.bars.len().max(1);
            let values = self.bars.iter().filter_map(|b| b.value.as_ref().ok());
            let (lo, hi) = values.fold((0.0f64, 0.0f64), |(a, b), v| (a.min(*v), b.max(*v)));
            let (lo, hi) = if hi - lo > 0.0 {
                (lo * 1.12, hi * 1.12)
            } else {
                (0.0, 1.0)
            };
            let size = fit_font(&self.title, TITLE_FONT, W as f64 - 24.0);
            let below_title = root
                .titled(&self.title, ("sans-serif", size))
                .map_err(err)?;
            let (strip, rest) = below_title.split_vertically(22);
            let mut chart = ChartBuilder::on(&rest)
                .margin(12)
                .margin_top(4)
                .x_label_area_size(62)
                .y_label_area_size(78)
                .build_cartesian_2d(-0.5f64..n as f64 - 0.5, lo..hi)
                .map_err(err)?;
            // Bars centred on the integers; their labels are drawn below, in two lines.
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(0)
                .x_desc(&self.x_label)
                .y_desc(&self.y_label)
                .label_style(("sans-serif", TICK_FONT))
                .draw()
                .map_err(err)?;
            let area = area_of(&chart);
            let slot = area.width() / n as f64;
            let (best, other) = (color(1), color(0));
            for (i, bar) in self.bars.iter().enumerate() {
                let x = i as f64;
                let (cx, _) = to_px(&chart, (x, 0.0));
                for (k, line) in [&bar.label, &bar.note].into_iter().enumerate() {
                    if line.is_empty() {
                        continue;
                    }
                    let (w, h) = text_size(line, TICK_FONT);
                    let b = Bx::new(cx - w / 2.0, area.y1 + 6.0 + k as f64 * (h + 3.0), w, h);
                    label(&root, &b, line, TICK_FONT, &BLACK, false)?;
                }
                match &bar.value {
                    Ok(v) => {
                        let c = if Some(i) == self.highlight {
                            best
                        } else {
                            other
                        };
                        chart
                            .draw_series(std::iter::once(Rectangle::new(
                                [(x - 0.35, 0.0), (x + 0.35, *v)],
                                c.filled(),
                            )))
                            .map_err(err)?;
                        // The value above the bar's top (below it for a negative bar).
                        let text = short(*v);
                        let (w, h) = text_size(&text, NOTE_FONT);
                        let (_, top) = to_px(&chart, (x, *v));
                        let y = if *v >= 0.0 { top - 3.0 - h } else { top + 3.0 };
                        label(
                            &root,
                            &Bx::new(cx - w / 2.0, y, w, h),
                            &text,
                            NOTE_FONT,
                            &BLACK,
                            false,
                        )?;
                    }
                    Err(why) => {
                        let lines = wrap(why, NOTE_FONT, slot - 8.0);
                        let h = font_px(NOTE_FONT) + 2.0;
                        let (_, zero) = to_px(&chart, (x, 0.0));
                        let base = zero.min(area.y1) - 6.0 - lines.len() as f64 * h;
                        for (k, line) in lines.iter().enumerate() {
                            let (w, fh) = text_size(line, NOTE_FONT);
                            let b = Bx::new(cx - w / 2.0, base + k as f64 * h, w, fh);
                            label(&root, &b, line, NOTE_FONT, &color(1), false)?;
                        }
                    }
                }
            }
            // The legend, in one row between the title and the chart.
            let mut entries = Vec::new();
            if self.highlight.is_some() && !self.highlight_label.is_empty() {
                entries.push((best, self.highlight_label.as_str()));
            }
            if !self.others_label.is_empty() {
                entries.push((other, self.others_label.as_str()));
            }
            let widths: Vec<f64> = entries
                .iter()
                .map(|(_, t)| 18.0 + text_size(t, LEGEND_FONT).0)
                .collect();
            let total = widths.iter().sum::<f64>() + 24.0 * (entries.len().max(1) - 1) as f64;
            let (sx, sy) = strip.get_base_pixel();
            let mut x = sx as f64 + (W as f64 - total) / 2.0;
            let y = sy as f64 + 4.0;
            for ((c, t), w) in entries.iter().zip(widths) {
                let fh = font_px(LEGEND_FONT);
                root.draw(&Rectangle::new(
                    [
                        (x.round() as i32, y.round() as i32),
                        ((x + 12.0).round() as i32, (y + fh).round() as i32),
                    ],
                    c.filled(),
                ))
                .map_err(err)?;
                label(
                    &root,
                    &Bx::new(x + 18.0, y, w - 18.0, fh),
                    t,
                    LEGEND_FONT,
                    &BLACK,
                    false,
                )?;
                x += w + 24.0;
            }
            root.present().map_err(err)?;
        }
        Ok(out)
    }
}

/// How a heatmap too large to draw cell by cell joins the grid points of a block.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Aggregate {
    /// The mean of the block's values.
    #[default]
    Mean,
    /// The lowest value of the block (the best, when lower is better).
    Min,
    /// The highest value of the block.
    Max,
}

/// A heatmap draws at most this many cells along an axis...
pub const HEATMAP_MAX_AXIS: usize = 200;
/// ...and at most this many in all (about 85 bytes of SVG each): larger grids are drawn
/// in blocks of grid points.
pub const HEATMAP_MAX_CELLS: usize = 16_384;

/// The block of grid points (along x, along y) one drawn cell of an `nx` × `ny`
/// heatmap stands for.
pub fn heatmap_blocks(nx: usize, ny: usize) -> (usize, usize) {
    let (nx, ny) = (nx.max(1), ny.max(1));
    let mut fx = nx.div_ceil(HEATMAP_MAX_AXIS);
    let mut fy = ny.div_ceil(HEATMAP_MAX_AXIS);
    while nx.div_ceil(fx) * ny.div_ceil(fy) > HEATMAP_MAX_CELLS {
        if nx.div_ceil(fx) >= ny.div_ceil(fy) {
            fx += 1;
        } else {
            fy += 1;
        }
    }
    (fx, fy)
}

/// A heatmap over a grid of two gains (cells in index space, ticks show the values).
#[derive(Debug, Clone, Default)]
pub struct Heatmap {
    /// Title above the heatmap (with the block size added when the grid is drawn in
    /// blocks).
    pub title: String,
    /// The x axis's label, with its unit.
    pub x_label: String,
    /// The y axis's label, with its unit.
    pub y_label: String,
    /// Grid values along x, in increasing order (the ticks show them).
    pub x_values: Vec<f64>,
    /// Grid values along y, in increasing order.
    pub y_values: Vec<f64>,
    /// `z[iy][ix]`; None: no value (drawn grey, e.g. the target was missed).
    pub z: Vec<Vec<Option<f64>>>,
    /// Markers in value space: (x, y, label); the first is the highlighted one (the
    /// best). A marker off the grid is drawn at its edge.
    pub marks: Vec<(f64, f64, String)>,
    /// Colour scale label, e.g. `"event time [s]"`.
    pub z_label: String,
    /// How grid points join when the grid is drawn in blocks.
    pub aggregate: Aggregate,
    /// Categories (name, palette colour): when not empty, `z` holds indices into them,
    /// each cell is drawn in its category's colour and a legend of the names replaces the
    /// colour bar (a block of a large grid takes its most common category).
    pub categories: Vec<(String, usize)>,
    /// Text written in each cell, `cell_text[iy][ix]` (empty: none); drawn only when the
    /// grid is drawn cell by cell and the text fits its cell.
    pub cell_text: Vec<Vec<String>>,
}

/// Fractional index of `v` on a sorted axis (between grid values: linear, or linear in
/// the logarithm on a geometric axis), for markers and ticks.
fn index_on(axis: &[f64], v: f64) -> f64 {
    if axis.len() < 2 {
        return 0.0;
    }
    let log = geometric(axis) && v > 0.0;
    let t = |x: f64| if log { x.ln() } else { x };
    let i = axis.partition_point(|&a| a < v).clamp(1, axis.len() - 1);
    let (a, b) = (t(axis[i - 1]), t(axis[i]));
    let w = if b > a {
        ((t(v) - a) / (b - a)).clamp(-1.0, 2.0)
    } else {
        0.0
    };
    ((i - 1) as f64 + w).clamp(-0.5, axis.len() as f64 - 0.5)
}

/// A grid of at most this many values along an axis, each written in three significant
/// digits, has each value labelled.
const LABEL_EVERY: usize = 12;

/// The ticks of a heatmap axis, (fractional index, text): each grid value of a short
/// axis of short values; else round values (1-2-5 per decade on a geometric axis) and
/// both ends of the grid, the top one included, a round value within a tenth of the
/// axis of an end giving way to the end.
fn grid_ticks(axis: &[f64]) -> Vec<(f64, String)> {
    let n = axis.len();
    let short = |v: &f64| {
        let back: f64 = sig(*v, 3).parse().unwrap_or(f64::NAN);
        (back - v).abs() <= 1e-9 * v.abs()
    };
    if n < 2 || (n <= LABEL_EVERY && axis.iter().all(short)) {
        return axis
            .iter()
            .enumerate()
            .map(|(i, v)| (i as f64, sig(*v, 4)))
            .collect();
    }
    let (a, b) = (axis[0], axis[n - 1]);
    let (round, step) = if geometric(axis) {
        (log_ticks(a, b), None)
    } else {
        let (t, s) = round_ticks(a.min(b), a.max(b));
        (t, Some(s))
    };
    let text = |v: f64| match step {
        Some(s) if ((v / s) - (v / s).round()).abs() < 1e-6 => tick_text(v, s),
        _ => sig(v, 4),
    };
    let room = 0.1 * (n - 1) as f64;
    let mut ticks = vec![(0.0, text(a))];
    for v in round {
        let i = index_on(axis, v);
        if i - 0.0 >= room && (n - 1) as f64 - i >= room {
            ticks.push((i, text(v)));
        }
    }
    ticks.push(((n - 1) as f64, text(b)));
    ticks
}

impl Heatmap {
    /// The block size (fx, fy) and the drawn cells, `z[by][bx]` over blocks of fx × fy
    /// grid points (the grid itself when it is small enough).
    fn blocks(&self) -> (usize, usize, Vec<Vec<Option<f64>>>) {
        let (nx, ny) = (self.x_values.len(), self.y_values.len());
        let (fx, fy) = heatmap_blocks(nx, ny);
        if fx == 1 && fy == 1 {
            return (1, 1, self.z.clone());
        }
        let (bx, by) = (nx.div_ceil(fx), ny.div_ceil(fy));
        if !self.categories.is_empty() {
            return (fx, fy, self.category_blocks(fx, fy, bx, by));
        }
        let mut acc = vec![vec![(0usize, 0.0f64, f64::INFINITY, f64::NEG_INFINITY); bx]; by];
        for (iy, row) in self.z.iter().enumerate() {
            for (ix, v) in row.iter().enumerate() {
                if let Some(v) = v.filter(|v| v.is_finite()) {
                    let a = &mut acc[(iy / fy).min(by - 1)][(ix / fx).min(bx - 1)];
                    a.0 += 1;
                    a.1 += v;
                    a.2 = a.2.min(v);
                    a.3 = a.3.max(v);
                }
            }
        }
        let z = acc
            .into_iter()
            .map(|row| {
                row.into_iter()
                    .map(|(n, s, lo, hi)| {
                        (n > 0).then(|| match self.aggregate {
                            Aggregate::Mean => s / n as f64,
                            Aggregate::Min => lo,
                            Aggregate::Max => hi,
                        })
                    })
                    .collect()
            })
            .collect();
        (fx, fy, z)
    }

    /// Blocks of a categorical grid: each the most common category of its points (ties
    /// to the lower index).
    fn category_blocks(&self, fx: usize, fy: usize, bx: usize, by: usize) -> Vec<Vec<Option<f64>>> {
        let k = self.categories.len();
        let mut count = vec![vec![vec![0usize; k]; bx]; by];
        for (iy, row) in self.z.iter().enumerate() {
            for (ix, v) in row.iter().enumerate() {
                if let Some(c) = v.filter(|c| *c >= 0.0 && (*c as usize) < k) {
                    count[(iy / fy).min(by - 1)][(ix / fx).min(bx - 1)][c as usize] += 1;
                }
            }
        }
        count
            .into_iter()
            .map(|row| {
                row.into_iter()
                    .map(|n| {
                        let (c, m) = n
                            .iter()
                            .enumerate()
                            .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(&a.0)))?;
                        (*m > 0).then_some(c as f64)
                    })
                    .collect()
            })
            .collect()
    }

    /// The colour of a drawn cell (grey: no value).
    fn cell_colour(&self, v: Option<f64>, z0: f64, z1: f64) -> RGBColor {
        match v {
            Some(c) if !self.categories.is_empty() && c >= 0.0 => self
                .categories
                .get(c as usize)
                .map_or(RGBColor(200, 200, 200), |k| color(k.1)),
            Some(v) if v.is_finite() && self.categories.is_empty() => {
                let h = if z1 > z0 { (v - z0) / (z1 - z0) } else { 0.5 };
                ViridisRGB::get_color(h)
            }
            _ => RGBColor(200, 200, 200),
        }
    }

    /// Renders to SVG text.
    pub fn to_svg(&self) -> Result<String, KersError> {
        let (fw, fh) = (900u32, 620u32);
        let (fx, fy, cells) = self.blocks();
        let title = if fx * fy > 1 {
            let how = match self.aggregate {
                Aggregate::Mean => "mean",
                Aggregate::Min => "lowest",
                Aggregate::Max => "highest",
            };
            format!(
                "{} (a cell: the {how} of {fx} × {fy} grid points)",
                self.title
            )
        } else {
            self.title.clone()
        };
        let mut out = String::new();
        {
            let root = SVGBackend::with_string(&mut out, (fw, fh)).into_drawing_area();
            root.fill(&WHITE).map_err(err)?;
            let (main, _) = root.split_horizontally(790);
            let nx = self.x_values.len().max(1);
            let ny = self.y_values.len().max(1);
            let values = || self.z.iter().flatten().flatten().filter(|v| v.is_finite());
            let lo = values().copied().fold(f64::INFINITY, f64::min);
            let hi = values().copied().fold(f64::NEG_INFINITY, f64::max);
            let (z0, z1, z_ticks, z_step) = scale_ticks(lo, hi);
            let no_data = lo > hi;
            let size = fit_font(&title, TITLE_FONT, fw as f64 - 24.0);
            let below_title = root.titled(&title, ("sans-serif", size)).map_err(err)?;
            let (_, top) = below_title.get_base_pixel();
            let (_, main) = main.split_vertically(top);
            let mut chart = ChartBuilder::on(&main)
                .margin(12)
                .x_label_area_size(48)
                .y_label_area_size(78)
                .build_cartesian_2d(-0.5f64..nx as f64 - 0.5, -0.5f64..ny as f64 - 0.5)
                .map_err(err)?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_labels(0)
                .y_labels(0)
                .x_desc(&self.x_label)
                .y_desc(&self.y_label)
                .label_style(("sans-serif", TICK_FONT))
                .draw()
                .map_err(err)?;
            self.draw_ticks(&root, &chart)?;
            let cell = |v: Option<f64>| self.cell_colour(v, z0, z1);
            // One rectangle per run of equal colour along a row of blocks.
            let mut rects = Vec::new();
            for (by, row) in cells.iter().enumerate() {
                let y0 = (by * fy) as f64 - 0.5;
                let y1 = ((by + 1) * fy).min(ny) as f64 - 0.5;
                let mut bx = 0;
                while bx < row.len() {
                    let c = cell(row[bx]);
                    let mut end = bx + 1;
                    while end < row.len() && cell(row[end]) == c {
                        end += 1;
                    }
                    let x0 = (bx * fx) as f64 - 0.5;
                    let x1 = (end * fx).min(nx) as f64 - 0.5;
                    rects.push(Rectangle::new([(x0, y0), (x1, y1)], c.filled()));
                    bx = end;
                }
            }
            chart.draw_series(rects).map_err(err)?;
            if fx * fy == 1 {
                self.draw_cell_text(&root, &chart, z0, z1)?;
            }
            // The markers: the best as a white-and-black ring around a red dot, the
            // others as a white cross edged in black; readable on any colour.
            let area = area_of(&chart);
            let mut occ = Occupancy::new(fw, fh);
            let spots: Vec<(f64, f64)> = self
                .marks
                .iter()
                .map(|(x, y, _)| {
                    to_px(
                        &chart,
                        (index_on(&self.x_values, *x), index_on(&self.y_values, *y)),
                    )
                })
                .collect();
            for (i, p) in spots.iter().enumerate() {
                let q = (p.0.round() as i32, p.1.round() as i32);
                if i == 0 {
                    root.draw(&Circle::new(q, 9, BLACK.stroke_width(5)))
                        .map_err(err)?;
                    root.draw(&Circle::new(q, 9, WHITE.stroke_width(3)))
                        .map_err(err)?;
                    root.draw(&Circle::new(q, 3, RGBColor(230, 30, 30).filled()))
                        .map_err(err)?;
                } else {
                    root.draw(&Cross::new(q, 7, BLACK.stroke_width(5)))
                        .map_err(err)?;
                    root.draw(&Cross::new(q, 7, WHITE.stroke_width(2)))
                        .map_err(err)?;
                }
                occ.disc(*p, 12.0, 8);
            }
            let mut placer = Placer::new(area, occ);
            for (p, (_, _, text)) in spots
                .iter()
                .zip(&self.marks)
                .filter(|(_, m)| !m.2.is_empty())
            {
                if let Some((b, tied)) = placer.near(*p, text_size(text, TICK_FONT)) {
                    if tied {
                        leader(&root, *p, &b)?;
                    }
                    root.draw(&Rectangle::new(
                        [
                            ((b.x0 - 3.0).round() as i32, (b.y0 - 2.0).round() as i32),
                            ((b.x1 + 3.0).round() as i32, (b.y1 + 2.0).round() as i32),
                        ],
                        BLACK.mix(0.6).stroke_width(1),
                    ))
                    .map_err(err)?;
                    label(&root, &b, text, TICK_FONT, &BLACK, true)?;
                }
            }
            if no_data {
                let lines = ["no data to plot", "(no grid point has a value)"];
                let h = font_px(LEGEND_FONT) + 4.0;
                for (k, line) in lines.iter().enumerate() {
                    let (w, fh) = text_size(line, LEGEND_FONT);
                    let c = ((area.x0 + area.x1 - w) / 2.0, (area.y0 + area.y1) / 2.0);
                    let b = Bx::new(c.0, c.1 + (k as f64 - 1.0) * h, w, fh);
                    label(&root, &b, line, LEGEND_FONT, &BLACK, true)?;
                }
            } else if self.categories.is_empty() {
                let bar_box = Bx {
                    x0: 800.0,
                    y0: area.y0,
                    x1: 816.0,
                    y1: area.y1,
                };
                self.draw_colour_bar(&root, bar_box, (z0, z1), &z_ticks, z_step)?;
            } else {
                self.draw_categories(&root, 790.0, top as f64 + 12.0)?;
            }
            root.present().map_err(err)?;
        }
        Ok(out)
    }

    /// The colour bar of a continuous heatmap in box `at` (right of the cells): its
    /// round ticks and their values right of it, its title right of those.
    fn draw_colour_bar<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        at: Bx,
        (z0, z1): (f64, f64),
        ticks: &[f64],
        step: f64,
    ) -> Result<(), KersError> {
        let steps = 100;
        let px = |x: f64, y: f64| (x.round() as i32, y.round() as i32);
        for k in 0..steps {
            let y = |k: usize| at.y1 - at.height() * k as f64 / steps as f64;
            root.draw(&Rectangle::new(
                [px(at.x0, y(k + 1)), px(at.x1, y(k))],
                ViridisRGB::get_color(k as f64 / steps as f64).filled(),
            ))
            .map_err(err)?;
        }
        let font = NOTE_FONT;
        let mut right = at.x1;
        for v in ticks {
            let y = at.y1 - at.height() * (v - z0) / (z1 - z0);
            root.draw(&PathElement::new(
                vec![px(at.x1, y), px(at.x1 + 4.0, y)],
                BLACK.stroke_width(1),
            ))
            .map_err(err)?;
            let text = tick_text(*v, step);
            let (w, h) = text_size(&text, font);
            let b = Bx::new(at.x1 + 6.0, y - h / 2.0, w, h);
            label(root, &b, &text, font, &BLACK, false)?;
            right = right.max(b.x1);
        }
        // The title, turned to read upwards, clear of the tick values.
        let size = fit_font(&self.z_label, font, at.height());
        let (_, h) = text_size(&self.z_label, size);
        let (cx, cy) = (right + 6.0 + h / 2.0, (at.y0 + at.y1) / 2.0);
        root.draw(&Text::new(
            self.z_label.clone(),
            px(cx, cy),
            ("sans-serif", size)
                .into_font()
                .transform(FontTransform::Rotate270)
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Center)),
        ))
        .map_err(err)?;
        Ok(())
    }

    /// The ticks of both axes, at round values and at the ends of the grid.
    fn draw_ticks<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        chart: &ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    ) -> Result<(), KersError> {
        let px = |p: (f64, f64)| (p.0.round() as i32, p.1.round() as i32);
        let tick = |a: (f64, f64), b: (f64, f64)| {
            root.draw(&PathElement::new(vec![px(a), px(b)], BLACK.stroke_width(1)))
                .map_err(err)
        };
        for (i, text) in grid_ticks(&self.x_values) {
            let p = to_px(chart, (i, -0.5));
            tick(p, (p.0, p.1 + 5.0))?;
            let (w, h) = text_size(&text, TICK_FONT);
            label(
                root,
                &Bx::new(p.0 - w / 2.0, p.1 + 8.0, w, h),
                &text,
                TICK_FONT,
                &BLACK,
                false,
            )?;
        }
        if self.y_label.is_empty() {
            return Ok(());
        }
        for (i, text) in grid_ticks(&self.y_values) {
            let p = to_px(chart, (-0.5, i));
            tick(p, (p.0 - 5.0, p.1))?;
            let (w, h) = text_size(&text, TICK_FONT);
            label(
                root,
                &Bx::new(p.0 - 8.0 - w, p.1 - h / 2.0, w, h),
                &text,
                TICK_FONT,
                &BLACK,
                false,
            )?;
        }
        Ok(())
    }

    /// The legend of a categorical heatmap: a swatch and a name per category, from
    /// pixel row `top` down, at `x0` (as many as fit; the rest counted).
    fn draw_categories<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        x0: f64,
        top: f64,
    ) -> Result<(), KersError> {
        let row = 22.0;
        let room = ((560.0 - top) / row).floor().max(1.0) as usize;
        let shown = if self.categories.len() > room {
            room - 1
        } else {
            self.categories.len()
        };
        let font = LEGEND_FONT - 1.0;
        for (k, (name, c)) in self.categories.iter().take(shown).enumerate() {
            let y = top + k as f64 * row;
            root.draw(&Rectangle::new(
                [(x0 as i32, y as i32), (x0 as i32 + 14, y as i32 + 14)],
                color(*c).filled(),
            ))
            .map_err(err)?;
            let size = fit_font(name, font, 900.0 - x0 - 26.0);
            label(
                root,
                &Bx::new(x0 + 20.0, y, 0.0, 0.0),
                name,
                size,
                &BLACK,
                false,
            )?;
        }
        if shown < self.categories.len() {
            let more = format!("+{} more", self.categories.len() - shown);
            let y = top + shown as f64 * row;
            label(root, &Bx::new(x0, y, 0.0, 0.0), &more, font, &BLACK, false)?;
        }
        Ok(())
    }

    /// The text of each cell, centred, black or white to stand out from the cell, in
    /// the largest font up to the tick font at which every text fits its cell.
    fn draw_cell_text<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        chart: &ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        z0: f64,
        z1: f64,
    ) -> Result<(), KersError> {
        let (nx, ny) = (self.x_values.len(), self.y_values.len());
        if self.cell_text.is_empty() || nx == 0 || ny == 0 {
            return Ok(());
        }
        let a = to_px(chart, (0.0, 0.0));
        let b = to_px(chart, (1.0, 1.0));
        let (cw, ch) = ((b.0 - a.0).abs() - 4.0, (b.1 - a.1).abs() - 2.0);
        let longest = self
            .cell_text
            .iter()
            .flatten()
            .max_by_key(|t| t.chars().count())
            .cloned()
            .unwrap_or_default();
        let size = fit_font(&longest, TICK_FONT, cw);
        if font_px(size) > ch || text_size(&longest, size).0 > cw {
            return Ok(());
        }
        for (iy, row) in self.cell_text.iter().enumerate().take(ny) {
            for (ix, text) in row
                .iter()
                .enumerate()
                .take(nx)
                .filter(|(_, t)| !t.is_empty())
            {
                let v = self.z.get(iy).and_then(|r| r.get(ix)).copied().flatten();
                let c = self.cell_colour(v, z0, z1);
                let light = 0.299 * c.0 as f64 + 0.587 * c.1 as f64 + 0.114 * c.2 as f64 > 140.0;
                let ink = if light { BLACK } else { WHITE };
                let p = to_px(chart, (ix as f64, iy as f64));
                let (w, h) = text_size(text, size);
                let bx = Bx::centred(p.0, p.1, w, h);
                label(root, &bx, text, size, &ink, false)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_keep_large_heatmaps_small() {
        assert_eq!(heatmap_blocks(100, 100), (1, 1));
        let (fx, fy) = heatmap_blocks(1000, 1000);
        assert!(1000usize.div_ceil(fx) * 1000usize.div_ceil(fy) <= HEATMAP_MAX_CELLS);
        assert!(1000usize.div_ceil(fx) <= HEATMAP_MAX_AXIS);
        let (fx, fy) = heatmap_blocks(5000, 3);
        assert_eq!(fy, 1);
        assert!(5000usize.div_ceil(fx) <= HEATMAP_MAX_AXIS);
    }

    #[test]
    fn repeated_styles_become_distinct() {
        let s = |c| Series::line("a", vec![(0.0, 0.0)], c);
        let d = distinct_dashes(&[s(1), s(1), s(1).dashed(), s(2)]);
        assert_eq!(d[0], Dash::Solid);
        assert_ne!(d[1], Dash::Solid);
        assert_ne!(d[2], d[1]);
        assert_eq!(d[3], Dash::Solid);
    }

    #[test]
    fn a_single_point_gets_a_marker_and_an_empty_plot_says_so() {
        let mut p = LinePlot::new("t", "x", "y");
        p.series.push(Series::line("one", vec![(1.0, 2.0)], 0));
        assert!(p.to_svg().unwrap().contains("<circle"));
        // A point between two breaks of a long line is marked too.
        let mut line: Vec<(f64, f64)> = (0..100).map(|i| (i as f64, 1.0)).collect();
        line[50] = (50.0, 5.0);
        line[49].1 = f64::NAN;
        line[51].1 = f64::NAN;
        let mut p = LinePlot::new("t", "x", "y");
        p.series.push(Series::line("broken", line, 0));
        assert_eq!(
            p.to_svg().unwrap().matches("<circle").count(),
            2,
            "its swatch and it"
        );
        let mut p = LinePlot::new("t", "x", "y");
        p.series.push(Series::line("none", Vec::new(), 0));
        p.no_data = "no point solved".into();
        let svg = p.to_svg().unwrap();
        assert!(svg.contains("no data to plot") && svg.contains("no point solved"));
    }

    #[test]
    fn a_chattering_line_is_drawn_as_its_band() {
        let chatter: Vec<(f64, f64)> = (0..400)
            .map(|i| (i as f64, if i % 4 < 2 { 0.0 } else { 1.0 }))
            .collect();
        let smooth: Vec<(f64, f64)> = (0..400).map(|i| (i as f64, i as f64 / 400.0)).collect();
        let mut p = LinePlot::new("t", "x", "y");
        p.series.push(Series::line("pid", chatter, 0));
        p.series.push(Series::line("pi", smooth, 1));
        let svg = p.to_svg().unwrap();
        assert!(svg.contains("pid (chatters; band: its range)"));
        assert!(!svg.contains("pi (chatters"));
        assert!(svg.contains(r#"<polygon opacity="0.3""#));
    }

    #[test]
    fn lines_on_one_another_keep_their_markers_apart() {
        let line: Vec<(f64, f64)> = (0..200).map(|i| (i as f64, (i as f64).sqrt())).collect();
        let mut p = LinePlot::new("t", "x", "y");
        for k in 0..4 {
            p.series
                .push(Series::of(Role::Peer(k), format!("c{k}"), line.clone()));
        }
        let prep = p.prepare();
        let mut svg = String::new();
        let root = SVGBackend::with_string(&mut svg, (W, H)).into_drawing_area();
        let chart = p.chart(&root, &prep, 0.0).unwrap();
        let marks: Vec<(f64, f64)> = LinePlot::along_marks(&chart, &prep).concat();
        assert!(marks.len() >= 8, "{marks:?}");
        for (i, a) in marks.iter().enumerate() {
            for b in &marks[i + 1..] {
                assert!(
                    (a.0 - b.0).hypot(a.1 - b.1) >= MARK_GAP - 1e-9,
                    "{a:?} {b:?}"
                );
            }
        }
    }

    #[test]
    fn a_line_under_another_gets_markers_along_it() {
        let line: Vec<(f64, f64)> = (0..200).map(|i| (i as f64, (i as f64).sqrt())).collect();
        let other: Vec<(f64, f64)> = line.iter().map(|p| (p.0, 20.0 - p.1)).collect();
        let mut p = LinePlot::new("t", "x", "y");
        p.series.push(Series::line("under", line.clone(), 0));
        p.series.push(Series::line("over", line, 1));
        p.series.push(Series::line("apart", other, 2));
        let prep = p.prepare();
        let mut svg = String::new();
        let root = SVGBackend::with_string(&mut svg, (W, H)).into_drawing_area();
        let chart = p.chart(&root, &prep, 0.0).unwrap();
        assert_eq!(LinePlot::buried(&chart, &prep), vec![true, false, false]);
    }

    #[test]
    fn a_log_axis_is_labelled_by_its_values() {
        let mut p = LinePlot::new("t", "time", "share");
        p.series.push(Series::line(
            "a",
            vec![(1e-9, 0.0), (1e-6, 1.0), (1e-3, 0.0)],
            0,
        ));
        p.log_x = true;
        p.x_format = Some(crate::report::ticks::time_label);
        let svg = p.to_svg().unwrap();
        for t in ["1 ns", "1 µs", "1 ms"] {
            assert!(svg.contains(&format!("\n{t}\n")), "{t}");
        }
        assert!(!svg.contains("\n-6\n") && !svg.contains("\n-6.0\n"));
    }

    #[test]
    fn heatmap_axes_tick_round_values_and_both_ends() {
        let kp: Vec<f64> = (0..100).map(|i| 10.0 + 190.0 * i as f64 / 99.0).collect();
        let t = grid_ticks(&kp);
        let texts: Vec<&str> = t.iter().map(|x| x.1.as_str()).collect();
        assert_eq!(texts, ["10", "50", "100", "150", "200"]);
        let ki: Vec<f64> = (0..100)
            .map(|i| 0.1 * 1000f64.powf(i as f64 / 99.0))
            .collect();
        let t = grid_ticks(&ki);
        let texts: Vec<&str> = t.iter().map(|x| x.1.as_str()).collect();
        assert_eq!(texts, ["0.1", "1", "10", "100"]);
        // On a log grid a decade sits where its logarithm does.
        assert!((t[1].0 - 33.0).abs() < 1e-6, "{t:?}");
        // A short grid of short values: each value.
        let t = grid_ticks(&[0.02, 0.03]);
        assert_eq!(
            t,
            vec![(0.0, "0.02".to_string()), (1.0, "0.03".to_string())]
        );
    }

    #[test]
    fn clipping_and_thinning_keep_the_shape() {
        let p: Vec<(f64, f64)> = (0..=10).map(|i| (i as f64, i as f64)).collect();
        let c = clip_x(&p, 2.5, 7.5);
        assert_eq!(c.first(), Some(&(2.5, 2.5)));
        assert_eq!(c.last(), Some(&(7.5, 7.5)));
        let many: Vec<(f64, f64)> = (0..100_000)
            .map(|i| (i as f64, (i as f64 * 0.01).sin()))
            .collect();
        let t = thin(many, 0.0, 100_000.0, 900);
        assert!(t.len() <= 4 * 901);
        let hi = t.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        assert!(hi > 0.9999);
    }
}
