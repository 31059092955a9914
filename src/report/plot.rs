//! SVG line plots, bar charts and heatmaps (plotters, SVG backend, no system fonts).
//!
//! Labels are laid out by [`super::layout`]: annotations and event labels go where their
//! estimated boxes meet no other label and stay inside the plotting area, and a legend
//! goes into the corner of the plotting area that has no data under it, or beside the
//! plotting area when every corner has. Every series has its own colour and dash, and
//! the legend draws each with its own. Large inputs stay small: a line is thinned to a
//! few points per pixel column, markers to one per pixel, and a heatmap of more than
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

/// Palette shared by every plot, so that one series keeps its colour across figures:
/// the ten of matplotlib's tab10 with indigo for its grey (grey means "no value" in the
/// heatmaps), then six darker ones (black first).
const PALETTE: [RGBColor; 16] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(75, 0, 130),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(0, 0, 0),
    RGBColor(0, 0, 139),
    RGBColor(139, 0, 90),
    RGBColor(0, 110, 110),
    RGBColor(128, 110, 0),
    RGBColor(250, 128, 114),
];

/// How many distinct colours [`color`] gives.
pub const PALETTE_LEN: usize = PALETTE.len();

/// The palette's colour `i` (cyclic).
pub fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Canvas of a line plot or bar chart, pixels.
const W: u32 = 900;
const H: u32 = 520;
/// plotters font sizes (SVG size × 1.24).
const TITLE_FONT: f64 = 22.0;
const TICK_FONT: f64 = 14.0;
const LEGEND_FONT: f64 = 13.0;
const NOTE_FONT: f64 = 12.0;

/// The stroke pattern of a line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Dash {
    /// An unbroken line.
    #[default]
    Solid,
    /// Dashes of 8 pixels, gaps of 5.
    Dashed,
    /// Dashes of 16 pixels, gaps of 5.
    LongDash,
    /// Dashes of 4 pixels, gaps of 3.
    ShortDash,
    /// Dots of 2 pixels, gaps of 3.
    Dotted,
}

impl Dash {
    const ALL: [Dash; 5] = [
        Dash::Solid,
        Dash::Dashed,
        Dash::LongDash,
        Dash::ShortDash,
        Dash::Dotted,
    ];
    /// (dash, gap) in pixels; None: solid.
    fn pattern(self) -> Option<(u32, u32)> {
        match self {
            Dash::Solid => None,
            Dash::Dashed => Some((8, 5)),
            Dash::LongDash => Some((16, 5)),
            Dash::ShortDash => Some((4, 3)),
            Dash::Dotted => Some((2, 3)),
        }
    }
}

/// One line of a plot.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text; an empty name leaves the series out of the legend.
    pub name: String,
    /// (x, y) in the axes' units; points that are not finite are left out.
    pub points: Vec<(f64, f64)>,
    /// Index into the palette ([`color`], cyclic).
    pub color: usize,
    /// The stroke pattern (changed to a free one when an earlier named series has the
    /// same colour and pattern).
    pub dash: Dash,
    /// Draw markers instead of a line.
    pub markers: bool,
    /// Drawn last and thickest (the optimum among baselines).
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
            bold: false,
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
    /// The lines and marker sets, drawn in order (bold ones last).
    pub series: Vec<Series>,
    /// Vertical lines: (x, label).
    pub vlines: Vec<(f64, String)>,
    /// Horizontal lines: (y, label).
    pub hlines: Vec<(f64, String)>,
    /// Text next to a point: (x, y, label), for labelling markers without a legend.
    pub annotations: Vec<(f64, f64, String)>,
    /// The x axis's span; None: the data's. Lines are cut at its ends.
    pub x_range: Option<(f64, f64)>,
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
            let c = s.color % PALETTE.len();
            let d = std::iter::once(s.dash)
                .chain(Dash::ALL)
                .find(|d| !used.contains(&(c, *d)))
                .unwrap_or(s.dash);
            used.push((c, d));
            d
        })
        .collect()
}

/// One row of a legend.
#[derive(Debug, Clone)]
struct Entry {
    name: String,
    color: RGBColor,
    dash: Dash,
    markers: bool,
    width: u32,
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
            if e.markers {
                root.draw(&Circle::new(px((a + b) / 2.0, mid), 4, style.filled()))
                    .map_err(err)?;
            } else {
                swatch(root, (a, mid), (b, mid), e.dash, style)?;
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
fn area_of<DB: DrawingBackend>(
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

fn to_px<DB: DrawingBackend>(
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

/// A series with the dash it is drawn with and the points drawn.
type Drawn<'a> = (&'a Series, Dash, Vec<(f64, f64)>);

/// What a line plot draws, ready: points clipped and thinned, dashes made distinct.
struct Prepared<'a> {
    series: Vec<Drawn<'a>>,
    vlines: Vec<&'a (f64, String)>,
    annotations: Vec<&'a (f64, f64, String)>,
    x: (f64, f64),
    y: (f64, f64),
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

    fn prepare(&self) -> Prepared<'_> {
        let (x0, x1) = self.x_range.unwrap_or_else(|| {
            range_of(
                self.series
                    .iter()
                    .flat_map(|s| s.points.iter().map(|p| p.0))
                    .chain(self.vlines.iter().map(|v| v.0)),
            )
        });
        let finite: Vec<Vec<(f64, f64)>> = self
            .series
            .iter()
            .map(|s| {
                let p: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .collect();
                if s.markers {
                    p.into_iter().filter(|q| q.0 >= x0 && q.0 <= x1).collect()
                } else {
                    clip_x(&p, x0, x1)
                }
            })
            .collect();
        let (y0, y1) = range_of(
            finite
                .iter()
                .flatten()
                .map(|p| p.1)
                .chain(self.hlines.iter().map(|h| h.0)),
        );
        let dashes = distinct_dashes(&self.series);
        let series = self
            .series
            .iter()
            .zip(dashes)
            .zip(finite)
            .map(|((s, d), p)| {
                let p = if s.markers {
                    one_per_pixel(p, (x0, x1), (y0, y1))
                } else {
                    thin(p, x0, x1, W as usize)
                };
                (s, d, p)
            })
            .collect();
        let inside = |x: f64| x >= x0 && x <= x1;
        Prepared {
            series,
            vlines: self.vlines.iter().filter(|v| inside(v.0)).collect(),
            annotations: self.annotations.iter().filter(|a| inside(a.0)).collect(),
            x: (x0, x1),
            y: (y0, y1),
        }
    }

    fn legend(prep: &Prepared) -> Option<Legend> {
        Legend::new(
            prep.series
                .iter()
                .filter(|(s, _, _)| !s.name.is_empty())
                .map(|(s, d, _)| Entry {
                    name: s.name.clone(),
                    color: color(s.color),
                    dash: *d,
                    markers: s.markers,
                    width: s.width(),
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
        let size = fit_font(&self.title, TITLE_FONT, W as f64 - 24.0 - right);
        ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", size))
            .margin(12)
            .margin_right(12 + right.ceil() as u32)
            .x_label_area_size(48)
            .y_label_area_size(78)
            .build_cartesian_2d(prep.x.0..prep.x.1, prep.y.0..prep.y.1)
            .map_err(err)
    }

    /// Where the data of the plot lies on the canvas.
    fn occupancy<DB: DrawingBackend>(
        &self,
        chart: &ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        prep: &Prepared,
    ) -> Occupancy {
        let mut occ = Occupancy::new(W, H);
        let (y0, y1) = prep.y;
        let (x0, x1) = prep.x;
        for (s, _, p) in &prep.series {
            let p: Vec<(f64, f64)> = p.iter().map(|q| to_px(chart, *q)).collect();
            if s.markers {
                for q in p {
                    occ.disc(q, 5.0, 8);
                }
            } else {
                for w in p.windows(2) {
                    occ.segment(w[0], w[1], if s.bold { 2 } else { 1 });
                }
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

    /// Renders to SVG text.
    pub fn to_svg(&self) -> Result<String, KersError> {
        let prep = self.prepare();
        let legend = Self::legend(&prep);
        // Where the legend goes: found on a dry run of the same layout.
        let inside = match &legend {
            None => None,
            Some(l) => {
                let mut dry = String::new();
                let root = SVGBackend::with_string(&mut dry, (W, H)).into_drawing_area();
                let chart = self.chart(&root, &prep, 0.0)?;
                l.inside(area_of(&chart), &self.occupancy(&chart, &prep))
            }
        };
        let right = match (&legend, inside) {
            (Some(l), None) => l.w + 14.0,
            _ => 0.0,
        };
        let mut out = String::new();
        {
            let root = SVGBackend::with_string(&mut out, (W, H)).into_drawing_area();
            root.fill(&WHITE).map_err(err)?;
            let mut chart = self.chart(&root, &prep, right)?;
            chart
                .configure_mesh()
                .x_desc(&self.x_label)
                .y_desc(&self.y_label)
                .label_style(("sans-serif", TICK_FONT))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(err)?;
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
            // The bold series last, on top.
            let order = prep
                .series
                .iter()
                .filter(|s| !s.0.bold)
                .chain(prep.series.iter().filter(|s| s.0.bold));
            for (s, dash, pts) in order {
                let style = ShapeStyle::from(&color(s.color)).stroke_width(s.width());
                if s.markers {
                    chart
                        .draw_series(pts.iter().map(|p| Circle::new(*p, 4, style.filled())))
                        .map_err(err)?;
                } else if let Some((on, off)) = dash.pattern() {
                    chart
                        .draw_series(DashedLineSeries::new(pts.clone(), on, off, style))
                        .map_err(err)?;
                } else {
                    chart
                        .draw_series(LineSeries::new(pts.clone(), style))
                        .map_err(err)?;
                }
            }
            let area = area_of(&chart);
            let mut placer = Placer::new(area, self.occupancy(&chart, &prep));
            if let Some(l) = &legend {
                let at = inside.unwrap_or(Bx::new(area.x1 + 14.0, area.y0, l.w, l.h));
                placer.take(at);
                l.draw(&root, at)?;
            }
            // Points that lie on one another share one block of labels, a line each.
            let anchors: Vec<(f64, f64)> = prep
                .annotations
                .iter()
                .map(|(x, y, _)| to_px(&chart, (*x, *y)))
                .collect();
            for group in clusters(&anchors, 5.0) {
                let a = group[0];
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
                let anchor = anchors[a];
                if let Some((b, tied)) = placer.near(anchor, (w, h)) {
                    if tied {
                        leader(&root, anchor, &b)?;
                    }
                    for (k, t) in lines.iter().enumerate() {
                        let line = Bx::new(b.x0, b.y0 + k as f64 * line_h, w, font_px(NOTE_FONT));
                        label(&root, &line, t, NOTE_FONT, &BLACK, true)?;
                    }
                }
            }
            for (x, text) in &prep.vlines {
                let (px, _) = to_px(&chart, (*x, y0));
                if let Some(b) = placer.beside_vline(px, text_size(text, LEGEND_FONT)) {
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
fn wrap(text: &str, size: f64, width: f64) -> Vec<String> {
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

/// Fractional index of `v` on a sorted axis (linear between grid values), for markers.
fn index_on(axis: &[f64], v: f64) -> f64 {
    if axis.len() < 2 {
        return 0.0;
    }
    let i = axis.partition_point(|&a| a < v).clamp(1, axis.len() - 1);
    let (a, b) = (axis[i - 1], axis[i]);
    let w = if b > a {
        ((v - a) / (b - a)).clamp(-1.0, 2.0)
    } else {
        0.0
    };
    ((i - 1) as f64 + w).clamp(-0.5, axis.len() as f64 - 0.5)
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
            let (main, bar) = root.split_horizontally(790);
            let nx = self.x_values.len().max(1);
            let ny = self.y_values.len().max(1);
            let (z0, z1) = range_of(self.z.iter().flatten().flatten().copied());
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
            let xv = self.x_values.clone();
            let yv = self.y_values.clone();
            let tick = |axis: &Vec<f64>, x: f64| {
                let i = x.round();
                if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < axis.len() {
                    let v = axis[i as usize];
                    match v.abs() {
                        a if a >= 100.0 => format!("{v:.0}"),
                        a if a >= 10.0 => format!("{v:.1}"),
                        a if a >= 1.0 => format!("{v:.2}"),
                        _ => format!("{v:.3}"),
                    }
                } else {
                    String::new()
                }
            };
            chart
                .configure_mesh()
                .disable_mesh()
                .x_labels(nx.min(8))
                .y_labels(if self.y_label.is_empty() {
                    0
                } else {
                    ny.min(8)
                })
                .x_label_formatter(&|x: &f64| tick(&xv, *x))
                .y_label_formatter(&|y: &f64| tick(&yv, *y))
                .x_desc(&self.x_label)
                .y_desc(&self.y_label)
                .label_style(("sans-serif", TICK_FONT))
                .draw()
                .map_err(err)?;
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
            if self.categories.is_empty() {
                self.draw_colour_bar(&bar, top as u32 + 12, z0, z1)?;
            } else {
                self.draw_categories(&root, 790.0, top as f64 + 12.0)?;
            }
            root.present().map_err(err)?;
        }
        Ok(out)
    }

    /// The colour bar of a continuous heatmap, in the area right of the cells.
    fn draw_colour_bar<DB: DrawingBackend>(
        &self,
        bar: &DrawingArea<DB, Shift>,
        top: u32,
        z0: f64,
        z1: f64,
    ) -> Result<(), KersError> {
        let mut cb = ChartBuilder::on(bar)
            .margin_top(top)
            .margin_bottom(60)
            .y_label_area_size(56)
            .build_cartesian_2d(0f64..1.0, z0..z1)
            .map_err(err)?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(&self.z_label)
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(err)?;
        let steps = 100;
        cb.draw_series((0..steps).map(|k| {
            let a = z0 + (z1 - z0) * k as f64 / steps as f64;
            let b = z0 + (z1 - z0) * (k + 1) as f64 / steps as f64;
            Rectangle::new(
                [(0.0, a), (1.0, b)],
                ViridisRGB::get_color(k as f64 / steps as f64).filled(),
            )
        }))
        .map_err(err)?;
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
