//! SVG line plots and bar charts (plotters, SVG backend, no system fonts).

use plotters::prelude::*;

use crate::error::KersError;

/// Palette shared by every plot, so that one series keeps its colour across figures.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

pub fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// One line of a plot.
#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub color: usize,
    pub dashed: bool,
    /// Draw markers instead of a line.
    pub markers: bool,
}

impl Series {
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>, color: usize) -> Self {
        Series {
            name: name.into(),
            points,
            color,
            dashed: false,
            markers: false,
        }
    }
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
    pub fn markers(mut self) -> Self {
        self.markers = true;
        self
    }
}

/// A line plot with optional vertical markers (events such as lock-up).
#[derive(Debug, Clone, Default)]
pub struct LinePlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Vertical lines: (x, label).
    pub vlines: Vec<(f64, String)>,
    /// Horizontal lines: (y, label).
    pub hlines: Vec<(f64, String)>,
    /// Text next to a point: (x, y, label), for labelling markers without a legend.
    pub annotations: Vec<(f64, f64, String)>,
    /// Put the legend at the lower left instead of the upper right.
    pub legend_lower_left: bool,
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

fn err<E: std::fmt::Display>(e: E) -> KersError {
    KersError::output("a plot", e)
}

impl LinePlot {
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Self {
        LinePlot {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Default::default()
        }
    }

    /// Renders to SVG text.
    pub fn to_svg(&self) -> Result<String, KersError> {
        let mut out = String::new();
        {
            let root = SVGBackend::with_string(&mut out, (900, 520)).into_drawing_area();
            root.fill(&WHITE).map_err(err)?;
            let (x0, x1) = range_of(
                self.series
                    .iter()
                    .flat_map(|s| s.points.iter().map(|p| p.0))
                    .chain(self.vlines.iter().map(|v| v.0)),
            );
            let (y0, y1) = range_of(
                self.series
                    .iter()
                    .flat_map(|s| s.points.iter().map(|p| p.1))
                    .chain(self.hlines.iter().map(|h| h.0)),
            );
            let mut chart = ChartBuilder::on(&root)
                .caption(&self.title, ("sans-serif", 22))
                .margin(12)
                .x_label_area_size(48)
                .y_label_area_size(78)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc(&self.x_label)
                .y_desc(&self.y_label)
                .label_style(("sans-serif", 14))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(err)?;
            for (x, label) in &self.vlines {
                let style = ShapeStyle::from(&BLACK.mix(0.6)).stroke_width(1);
                chart
                    .draw_series(DashedLineSeries::new(vec![(*x, y0), (*x, y1)], 6, 4, style))
                    .map_err(err)?;
                chart
                    .draw_series(std::iter::once(Text::new(
                        label.clone(),
                        (*x, y1 - (y1 - y0) * 0.04),
                        ("sans-serif", 13).into_font().color(&BLACK),
                    )))
                    .map_err(err)?;
            }
            for (y, label) in &self.hlines {
                let style = ShapeStyle::from(&BLACK.mix(0.5)).stroke_width(1);
                chart
                    .draw_series(DashedLineSeries::new(vec![(x0, *y), (x1, *y)], 6, 4, style))
                    .map_err(err)?;
                chart
                    .draw_series(std::iter::once(Text::new(
                        label.clone(),
                        (x0 + (x1 - x0) * 0.01, *y),
                        ("sans-serif", 13).into_font().color(&BLACK),
                    )))
                    .map_err(err)?;
            }
            for s in &self.series {
                let c = color(s.color);
                let style = ShapeStyle::from(&c).stroke_width(2);
                let pts: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .collect();
                let anno = if s.markers {
                    chart
                        .draw_series(pts.iter().map(|p| Circle::new(*p, 4, style.filled())))
                        .map_err(err)?
                } else if s.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(pts, 8, 5, style))
                        .map_err(err)?
                } else {
                    chart
                        .draw_series(LineSeries::new(pts, style))
                        .map_err(err)?
                };
                if !s.name.is_empty() {
                    anno.label(s.name.clone()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3))
                    });
                }
            }
            for (x, y, label) in &self.annotations {
                chart
                    .draw_series(std::iter::once(Text::new(
                        label.clone(),
                        (*x + (x1 - x0) * 0.006, *y + (y1 - y0) * 0.012),
                        ("sans-serif", 12).into_font().color(&BLACK),
                    )))
                    .map_err(err)?;
            }
            if self.series.iter().any(|s| !s.name.is_empty()) {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK.mix(0.3))
                    .label_font(("sans-serif", 14))
                    .position(if self.legend_lower_left {
                        SeriesLabelPosition::LowerLeft
                    } else {
                        SeriesLabelPosition::UpperRight
                    })
                    .draw()
                    .map_err(err)?;
            }
            root.present().map_err(err)?;
        }
        Ok(out)
    }
}

/// A bar chart of labelled values (e.g. the objective per CFT ratio).
#[derive(Debug, Clone, Default)]
pub struct BarChart {
    pub title: String,
    pub y_label: String,
    /// (label, value, or why there is none: "infeasible", "max iterations", ...).
    pub bars: Vec<(String, Result<f64, String>)>,
    /// Index of a bar to highlight (the best).
    pub highlight: Option<usize>,
}

impl BarChart {
    pub fn to_svg(&self) -> Result<String, KersError> {
        let mut out = String::new();
        {
            let root = SVGBackend::with_string(&mut out, (900, 520)).into_drawing_area();
            root.fill(&WHITE).map_err(err)?;
            let n = self.bars.len().max(1);
            let ymax = self
                .bars
                .iter()
                .filter_map(|b| b.1.as_ref().ok())
                .fold(0.0f64, |a, v| a.max(*v))
                .max(1e-12)
                * 1.1;
            let labels: Vec<String> = self.bars.iter().map(|b| b.0.clone()).collect();
            let mut chart = ChartBuilder::on(&root)
                .caption(&self.title, ("sans-serif", 22))
                .margin(12)
                .x_label_area_size(48)
                .y_label_area_size(78)
                .build_cartesian_2d(-0.5f64..n as f64 - 0.5, 0f64..ymax)
                .map_err(err)?;
            // Bars centred on the integers, so that the ticks label them.
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(n)
                .x_label_formatter(&|x: &f64| {
                    let i = x.round();
                    if (x - i).abs() < 0.01 && i >= 0.0 && (i as usize) < labels.len() {
                        labels[i as usize].clone()
                    } else {
                        String::new()
                    }
                })
                .y_desc(&self.y_label)
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(err)?;
            for (i, (_, v)) in self.bars.iter().enumerate() {
                let x = i as f64 - 0.5;
                match v {
                    Ok(v) => {
                        let c = if Some(i) == self.highlight {
                            color(1)
                        } else {
                            color(0)
                        };
                        chart
                            .draw_series(std::iter::once(Rectangle::new(
                                [(x + 0.15, 0.0), (x + 0.85, *v)],
                                c.filled(),
                            )))
                            .map_err(err)?;
                        chart
                            .draw_series(std::iter::once(Text::new(
                                format!("{v:.4}"),
                                (x + 0.2, *v + ymax * 0.01),
                                ("sans-serif", 13).into_font().color(&BLACK),
                            )))
                            .map_err(err)?;
                    }
                    Err(why) => {
                        chart
                            .draw_series(std::iter::once(Text::new(
                                why.clone(),
                                (x + 0.15, ymax * 0.03),
                                ("sans-serif", 13).into_font().color(&color(1)),
                            )))
                            .map_err(err)?;
                    }
                }
            }
            root.present().map_err(err)?;
        }
        Ok(out)
    }
}

/// A heatmap over a grid of two gains (cells in index space, ticks show the values).
#[derive(Debug, Clone, Default)]
pub struct Heatmap {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_values: Vec<f64>,
    pub y_values: Vec<f64>,
    /// `z[iy][ix]`; None: no value (drawn grey, e.g. the target was missed).
    pub z: Vec<Vec<Option<f64>>>,
    /// Markers in value space: (x, y, label).
    pub marks: Vec<(f64, f64, String)>,
    /// Colour scale label, e.g. `"event time [s]"`.
    pub z_label: String,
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
    (i - 1) as f64 + w
}

impl Heatmap {
    pub fn to_svg(&self) -> Result<String, KersError> {
        let mut out = String::new();
        {
            let root = SVGBackend::with_string(&mut out, (900, 620)).into_drawing_area();
            root.fill(&WHITE).map_err(err)?;
            let (main, bar) = root.split_horizontally(790);
            let nx = self.x_values.len().max(1);
            let ny = self.y_values.len().max(1);
            let (z0, z1) = range_of(self.z.iter().flatten().flatten().copied());
            let mut chart = ChartBuilder::on(&main)
                .caption(&self.title, ("sans-serif", 22))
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
                .y_labels(ny.min(8))
                .x_label_formatter(&|x: &f64| tick(&xv, *x))
                .y_label_formatter(&|y: &f64| tick(&yv, *y))
                .x_desc(&self.x_label)
                .y_desc(&self.y_label)
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(err)?;
            let cell = |v: Option<f64>| match v {
                Some(v) if v.is_finite() => {
                    let h = if z1 > z0 { (v - z0) / (z1 - z0) } else { 0.5 };
                    ViridisRGB::get_color(h)
                }
                _ => RGBColor(200, 200, 200),
            };
            chart
                .draw_series(self.z.iter().enumerate().flat_map(|(iy, row)| {
                    row.iter().enumerate().map(move |(ix, v)| {
                        Rectangle::new(
                            [
                                (ix as f64 - 0.5, iy as f64 - 0.5),
                                (ix as f64 + 0.5, iy as f64 + 0.5),
                            ],
                            cell(*v).filled(),
                        )
                    })
                }))
                .map_err(err)?;
            for (i, (x, y, label)) in self.marks.iter().enumerate() {
                let p = (index_on(&self.x_values, *x), index_on(&self.y_values, *y));
                let c = if i == 0 { RGBColor(230, 30, 30) } else { WHITE };
                chart
                    .draw_series(std::iter::once(Cross::new(p, 8, c.stroke_width(3))))
                    .map_err(err)?;
                chart
                    .draw_series(std::iter::once(Text::new(
                        label.clone(),
                        (p.0 + 0.8, p.1 + 0.8),
                        ("sans-serif", 15).into_font().color(&c),
                    )))
                    .map_err(err)?;
            }
            // Colour bar.
            let mut cb = ChartBuilder::on(&bar)
                .margin_top(46)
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
            root.present().map_err(err)?;
        }
        Ok(out)
    }
}
