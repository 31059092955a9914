//! The lap's plots (docs/lap.md §6), SVG, 900 pixels wide: speed over distance with and
//! without the KERS and what each strategy gains along the lap (speed.svg), KERS power
//! and stored energy (kers.svg), the track map coloured by KERS power (track.svg), the
//! lap-time gain by strategy (gain.svg) and the race line's curvature (curvature.svg).
//!
//! Each strategy keeps one look in every figure (the style table of [`super::style`]):
//! optimal is the bold black optimum, the baselines (none among them) are dashed with
//! outline markers, ideal is solid in a colour of its own. A strategy that was not run is
//! left out; a panel with nothing to draw says why.

use std::path::{Path, PathBuf};

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::error::KersError;
use crate::lap::result::{LapResult, LapTrace, StrategyRun, ZoneKind};
use crate::lap::settings::Strategy;
use crate::report::layout::{
    err, fit_font, font_px, label, leader, text_size, Bx, Occupancy, Placer,
};
use crate::report::plot::{area_of, to_px, wrap};
use crate::report::style::{color, look, Look, Role};
use crate::report::ticks::{axis_number, round_ticks, sig};
use crate::report::write_files_into;

type Svg<'a> = DrawingArea<SVGBackend<'a>, Shift>;
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Canvas width, pixels.
const W: u32 = 900;
/// plotters font sizes (SVG size × 1.24), those of the other plots.
const TITLE_FONT: f64 = 22.0;
const TICK_FONT: f64 = 14.0;
const LEGEND_FONT: f64 = 13.0;
const NOTE_FONT: f64 = 12.0;
/// Left edge of every panel's plotting area, pixels (the y tick labels and the axis
/// title fit left of it).
const Y_AXIS: u32 = 78;
/// Space between stacked panels, pixels (their tick labels do not meet).
const PANEL_GAP: f64 = 14.0;
/// The shade of a braking zone.
const SHADE: RGBColor = RGBColor(225, 225, 225);
/// The light grid lines of every plot.
const GRID: RGBColor = RGBColor(235, 235, 235);
/// The x axis of every plot over distance.
const DISTANCE: &str = "distance from the line [km]";

/// Writes the lap's plots into `dir` (created if missing), each file moved into place
/// whole; returns the files written.
pub fn write_lap_plots(dir: &Path, result: &LapResult) -> Result<Vec<PathBuf>, KersError> {
    let svgs = lap_svgs(result)?;
    let files: Vec<(String, &[u8])> = svgs
        .iter()
        .map(|(n, s)| (n.to_string(), s.as_bytes()))
        .collect();
    write_files_into(dir, &files)
}

/// The lap's plots as (file name, SVG text), for a caller that stages them itself (an
/// [`OutDir`](crate::report::OutDir)).
pub fn lap_svgs(result: &LapResult) -> Result<Vec<(&'static str, String)>, KersError> {
    Ok(vec![
        ("speed.svg", speed_svg(result)?),
        ("kers.svg", kers_svg(result)?),
        ("track.svg", track_svg(result)?),
        ("gain.svg", gain_svg(result)?),
        ("curvature.svg", curvature_svg(result)?),
    ])
}

// ---------------------------------------------------------------------------------------
// What the figures show: strategies, their looks and names, the data over distance.

/// The look of a strategy in every lap plot.
fn role(s: Strategy) -> Role {
    match s {
        Strategy::Optimal => Role::Optimum,
        Strategy::Ideal => Role::Tuned(0),
        Strategy::None => Role::Baseline(0),
        Strategy::Fcfb => Role::Baseline(1),
        Strategy::Lbp => Role::Baseline(2),
        Strategy::Ls => Role::Baseline(3),
    }
}

/// "Monza, race": the track (its first letter upper case) and the mode.
fn heading(r: &LapResult) -> String {
    let mut c = r.track.name.chars();
    let track: String = match c.next() {
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => "a track".into(),
    };
    format!("{track}, {}", r.mode.name())
}

/// A lap time as race timing writes it: "1:21.235" (seconds alone under a minute).
fn lap_time(t: f64) -> String {
    if !t.is_finite() {
        return format!("{t} s");
    }
    let ms = (t * 1000.0).round() as i64;
    let (m, rest) = (ms / 60_000, ms % 60_000);
    let sec = format!("{}.{:03}", rest / 1000, rest % 1000);
    if m > 0 {
        format!("{m}:{sec:0>6}")
    } else {
        format!("{sec} s")
    }
}

/// "0.312 s faster" / "0.020 s slower" than the lap without the KERS.
fn gain_text(g: f64) -> String {
    if g >= 0.0 {
        format!("{g:.3} s faster")
    } else {
        format!("{:.3} s slower", -g)
    }
}

/// A strategy's legend name: its name, lap time and gain.
fn run_name(run: &StrategyRun) -> String {
    if run.strategy == Strategy::None {
        return format!("none (no KERS): {}", lap_time(run.lap_time_s));
    }
    format!(
        "{}: {}, {}",
        run.strategy.name(),
        lap_time(run.lap_time_s),
        gain_text(run.gain_s)
    )
}

/// The fastest baseline with a KERS that ran (the result's, else by lap time).
fn best_baseline(r: &LapResult) -> Option<&StrategyRun> {
    if let Some(run) = r.best_baseline.and_then(|s| r.run(s)) {
        return Some(run);
    }
    r.runs
        .iter()
        .filter(|x| x.strategy.is_baseline() && x.strategy != Strategy::None)
        .min_by(|a, b| a.lap_time_s.total_cmp(&b.lap_time_s))
}

/// The run the KERS figures are about: optimal, else the bound, else the best baseline,
/// else whatever ran.
fn headline(r: &LapResult) -> Option<&StrategyRun> {
    r.run(Strategy::Optimal)
        .or_else(|| r.run(Strategy::Ideal))
        .or_else(|| best_baseline(r))
        .or_else(|| r.runs.first())
}

/// The braking zones (km from the line, from–to) of the lap without the KERS, else of the
/// headline run.
fn braking_spans(r: &LapResult) -> Vec<(f64, f64)> {
    let zones = r
        .run(Strategy::None)
        .or_else(|| headline(r))
        .map_or(&[][..], |x| &x.zones[..]);
    zones
        .iter()
        .filter(|z| z.kind == ZoneKind::Braking)
        .map(|z| (z.s_from_m / 1e3, z.s_to_m / 1e3))
        .collect()
}

/// `f` at every point of the trace against distance in km, closed at the lap's end with
/// the value at the line (a flying lap is periodic in it).
fn closed(t: &LapTrace, length_m: f64, f: impl Fn(usize) -> f64) -> Vec<(f64, f64)> {
    ended(t, length_m, &f, f(0))
}

/// `f` at every point of the trace against distance in km, and `end` at the lap's end.
fn ended(t: &LapTrace, length_m: f64, f: impl Fn(usize) -> f64, end: f64) -> Vec<(f64, f64)> {
    let n = t.s_m.len();
    let mut p: Vec<(f64, f64)> = (0..n).map(|i| (t.s_m[i] / 1e3, f(i))).collect();
    if n > 0 && length_m > t.s_m[n - 1] {
        p.push((length_m / 1e3, end));
    }
    p
}

/// Speed in km/h against distance in km.
fn speed_kmh(t: &LapTrace, length_m: f64) -> Vec<(f64, f64)> {
    closed(t, length_m, |i| {
        t.v_m_s.get(i).map_or(f64::NAN, |v| v * 3.6)
    })
}

/// Time since the line against distance in km, each segment at 2 ds / (v_i + v_i+1)
/// (the lap time's own rule, docs/lap.md §3).
fn elapsed(t: &LapTrace, length_m: f64) -> Vec<(f64, f64)> {
    let v = speed_kmh(t, length_m);
    let mut out = Vec::with_capacity(v.len());
    let mut time = 0.0;
    for (k, p) in v.iter().enumerate() {
        if k > 0 {
            let q = v[k - 1];
            time += 2.0 * (p.0 - q.0) * 1e3 / ((p.1 + q.1) / 3.6);
        }
        out.push((p.0, time));
    }
    out
}

/// A tick's text, ticks about `step` apart (a value rounding left near zero is 0).
fn tick(v: f64, step: f64) -> String {
    axis_number(if v.abs() < 1e-9 * step { 0.0 } else { v }, step)
}

/// The piecewise-linear `line` (x increasing) at `x`; NaN off its ends.
fn interp(line: &[(f64, f64)], x: f64) -> f64 {
    let i = line.partition_point(|p| p.0 < x);
    match (i.checked_sub(1).and_then(|k| line.get(k)), line.get(i)) {
        (_, Some(b)) if b.0 == x => b.1,
        (Some(a), Some(b)) => a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0),
        _ => f64::NAN,
    }
}

/// `line` less `reference` at each of its points.
fn minus(line: &[(f64, f64)], reference: &[(f64, f64)]) -> Vec<(f64, f64)> {
    line.iter()
        .map(|p| (p.0, p.1 - interp(reference, p.0)))
        .collect()
}

/// KERS power in kW as steps (the power holds over the segment that starts at a point).
fn power_steps(t: &LapTrace, length_m: f64) -> Vec<(f64, f64)> {
    let p = closed(t, length_m, |i| {
        t.kers_power_w.get(i).map_or(f64::NAN, |w| w / 1e3)
    });
    let mut out = Vec::with_capacity(2 * p.len());
    for (k, q) in p.iter().enumerate() {
        if k > 0 {
            out.push((q.0, p[k - 1].1));
        }
        out.push(*q);
    }
    out
}

// ---------------------------------------------------------------------------------------
// The frame of a figure: title, notes, a legend strip, stacked panels.

/// What a legend entry shows beside its name.
#[derive(Debug, Clone, Copy)]
enum Swatch {
    /// A line in a series' look.
    Line(Look),
    /// A filled block (a shaded zone, a colour of the track map).
    Fill(RGBColor),
}

/// A legend entry.
#[derive(Debug, Clone)]
struct Key {
    name: String,
    swatch: Swatch,
}

/// A line of a panel: its legend name, its points and its look.
#[derive(Debug, Clone)]
struct Line {
    points: Vec<(f64, f64)>,
    look: Look,
}

impl Line {
    fn of(s: Strategy, points: Vec<(f64, f64)>) -> Line {
        Line {
            points,
            look: look(role(s)),
        }
    }
    fn width(&self) -> u32 {
        if self.look.bold {
            4
        } else {
            2
        }
    }
}

/// One panel of stacked panels over distance.
#[derive(Debug, Clone, Default)]
struct Panel {
    /// The y axis's title, with its unit.
    y_label: String,
    lines: Vec<Line>,
    /// Dashed reference lines: (y, label).
    hlines: Vec<(f64, String)>,
    /// Values the y axis shows whatever the lines (0, the power cap).
    include: Vec<f64>,
    /// Areas filled under the lines: (outline, colour).
    fills: Vec<(Vec<(f64, f64)>, RGBColor)>,
    /// Said in the panel when no line has a point.
    no_data: String,
    /// Height, pixels, plotting area and its x tick labels.
    height: u32,
}

const ROW: f64 = 16.0;
const PAD: f64 = 6.0;
const SWATCH: f64 = 30.0;
const KEY_GAP: f64 = 18.0;

/// Draws the title (shrunk to fit) and the note lines under it; returns the y below.
fn draw_title(root: &Svg, title: &str, notes: &[String]) -> Result<f64, KersError> {
    let mut y = 8.0;
    for (k, text) in std::iter::once(title)
        .chain(notes.iter().map(String::as_str))
        .enumerate()
    {
        let font = if k == 0 { TITLE_FONT } else { NOTE_FONT };
        let size = fit_font(text, font, W as f64 - 24.0);
        root.draw(&Text::new(
            text.to_string(),
            px(W as f64 / 2.0, y),
            ("sans-serif", size)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Top)),
        ))
        .map_err(err)?;
        y += font_px(size) + if k == 0 { 6.0 } else { 4.0 };
    }
    Ok(y + 2.0)
}

/// The legend's rows: each entry's x offset within its row, wrapped at `width`.
fn key_rows(keys: &[Key], width: f64) -> Vec<Vec<(usize, f64)>> {
    let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new()];
    let mut x = 0.0;
    for (i, k) in keys.iter().enumerate() {
        let w = SWATCH + 6.0 + text_size(&k.name, LEGEND_FONT).0;
        if x > 0.0 && x + w > width {
            rows.push(Vec::new());
            x = 0.0;
        }
        if let Some(r) = rows.last_mut() {
            r.push((i, x));
        }
        x += w + KEY_GAP;
    }
    rows
}

/// Draws the legend in a box centred under the title, entries in rows; returns the y
/// below it.
fn draw_keys(root: &Svg, top: f64, keys: &[Key]) -> Result<f64, KersError> {
    if keys.is_empty() {
        return Ok(top);
    }
    let rows = key_rows(keys, W as f64 - 40.0 - 2.0 * PAD);
    let width = |k: usize| SWATCH + 6.0 + text_size(&keys[k].name, LEGEND_FONT).0;
    let widest = rows
        .iter()
        .filter_map(|r| r.last().map(|(i, x)| x + width(*i)))
        .fold(0.0, f64::max);
    let fh = font_px(LEGEND_FONT);
    let b = Bx::new(
        ((W as f64 - widest) / 2.0 - PAD).round(),
        top,
        widest + 2.0 * PAD,
        2.0 * PAD + (rows.len() - 1) as f64 * ROW + fh,
    );
    legend_box(root, &b)?;
    for (r, row) in rows.iter().enumerate() {
        for &(i, x) in row {
            let (x, y) = (b.x0 + PAD + x, b.y0 + PAD + r as f64 * ROW);
            draw_key(root, (x, y), &keys[i])?;
        }
    }
    Ok(b.y1 + 8.0)
}

/// The white box of a legend, edged in grey (as every plot's legend).
fn legend_box(root: &Svg, b: &Bx) -> Result<(), KersError> {
    let r = [px(b.x0, b.y0), px(b.x1, b.y1)];
    root.draw(&Rectangle::new(r, WHITE.mix(0.9).filled()))
        .map_err(err)?;
    root.draw(&Rectangle::new(r, BLACK.mix(0.3).stroke_width(1)))
        .map_err(err)
}

/// One legend entry with its top left corner at `at`: the swatch, then the name.
fn draw_key(root: &Svg, at: (f64, f64), k: &Key) -> Result<(), KersError> {
    let fh = font_px(LEGEND_FONT);
    let mid = at.1 + fh / 2.0;
    let (a, b) = (at.0, at.0 + SWATCH);
    match k.swatch {
        Swatch::Line(l) => {
            let line = Line {
                points: Vec::new(),
                look: l,
            };
            stroke(root, &[(a, mid), (b, mid)], &line)?;
            if let (Some(m), true) = (l.mark, l.along) {
                m.draw(root, ((a + b) / 2.0, mid), color(l.color))?;
            }
        }
        Swatch::Fill(c) => {
            root.draw(&Rectangle::new(
                [px(a, mid - 5.0), px(b, mid + 5.0)],
                c.filled(),
            ))
            .map_err(err)?;
        }
    }
    label(
        root,
        &Bx::new(b + 6.0, at.1, 0.0, fh),
        &k.name,
        LEGEND_FONT,
        &BLACK,
        false,
    )
}

fn px(x: f64, y: f64) -> (i32, i32) {
    (x.round() as i32, y.round() as i32)
}

/// A polyline in pixels in a line's look.
fn stroke(root: &Svg, pts: &[(f64, f64)], line: &Line) -> Result<(), KersError> {
    let style = ShapeStyle::from(&color(line.look.color)).stroke_width(line.width());
    let p: Vec<(i32, i32)> = pts.iter().map(|q| px(q.0, q.1)).collect();
    match line.look.dash.pattern() {
        None => root.draw(&PathElement::new(p, style)),
        Some((on, off)) => root.draw(&DashedPathElement::new(p, on, off, style)),
    }
    .map_err(err)
}

/// Draws `panels` stacked from `top` down, sharing the x axis `x` (km) and its braking
/// zones; only the last has x tick labels and the axis title.
fn draw_panels(
    root: &Svg,
    top: f64,
    panels: &[Panel],
    x: (f64, f64),
    spans: &[(f64, f64)],
) -> Result<(), KersError> {
    let mut y = top;
    for (k, p) in panels.iter().enumerate() {
        let last = k + 1 == panels.len();
        let h = p.height + if last { 48 } else { 0 };
        let area = root.clone().shrink((0, y.round() as u32), (W, h));
        draw_panel(root, &area, p, x, spans, last)?;
        y += h as f64 + PANEL_GAP;
    }
    Ok(())
}

/// The y span of a panel: its data, reference lines and `include`, widened by 6 %.
fn y_range(p: &Panel) -> (f64, f64) {
    let ys = p
        .lines
        .iter()
        .flat_map(|l| l.points.iter().map(|q| q.1))
        .chain(p.hlines.iter().map(|h| h.0))
        .chain(p.include.iter().copied())
        .filter(|v| v.is_finite());
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi - lo > 1e-9 * hi.abs().max(1.0) {
        0.06 * (hi - lo)
    } else {
        0.05 * hi.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

/// One panel: grid, braking zones, reference lines, the lines and their markers.
fn draw_panel(
    root: &Svg,
    area: &Svg,
    p: &Panel,
    x: (f64, f64),
    spans: &[(f64, f64)],
    x_axis: bool,
) -> Result<(), KersError> {
    let y = y_range(p);
    let desc = fit_font(&p.y_label, TICK_FONT, p.height as f64 - 8.0);
    let mut chart = ChartBuilder::on(area)
        .margin_left(12)
        .margin_right(28)
        .margin_top(6)
        .x_label_area_size(if x_axis { 48 } else { 0 })
        .y_label_area_size(Y_AXIS - 12)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(err)?;
    let x_tick = |v: &f64| tick(*v, (x.1 - x.0) / 10.0);
    let y_tick = |v: &f64| tick(*v, (y.1 - y.0) / 10.0);
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(&p.y_label)
        .axis_desc_style(("sans-serif", desc))
        .label_style(("sans-serif", TICK_FONT))
        .light_line_style(GRID)
        .y_label_formatter(&y_tick)
        .y_labels(if p.height < 200 { 5 } else { 10 });
    if x_axis {
        mesh.x_desc(DISTANCE).x_label_formatter(&x_tick);
    } else {
        mesh.x_labels(0);
    }
    mesh.draw().map_err(err)?;
    chart
        .draw_series(
            spans
                .iter()
                .map(|(a, b)| Rectangle::new([(*a, y.0), (*b, y.1)], SHADE.mix(0.6).filled())),
        )
        .map_err(err)?;
    for (v, _) in &p.hlines {
        let style = ShapeStyle::from(&BLACK.mix(0.55)).stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(x.0, *v), (x.1, *v)],
                6,
                4,
                style,
            ))
            .map_err(err)?;
    }
    for (outline, c) in &p.fills {
        let px: Vec<(i32, i32)> = pixels(&chart, outline)
            .into_iter()
            .map(|q| px(q.0, q.1))
            .collect();
        root.draw(&Polygon::new(px, c.mix(0.6).filled()))
            .map_err(err)?;
    }
    let mut occ = Occupancy::new(W, root.dim_in_pixel().1);
    draw_lines(root, &chart, &p.lines, &mut occ)?;
    let mut placer = Placer::new(area_of(&chart), occ);
    for (v, text) in &p.hlines {
        let (_, py) = to_px(&chart, (x.0, *v));
        if let Some(b) = placer.on_hline(py, text_size(text, NOTE_FONT)) {
            label(root, &b, text, NOTE_FONT, &BLACK, true)?;
        }
    }
    if p.lines.iter().all(|l| l.points.len() < 2) {
        say(root, &placer.area, &p.no_data)?;
    }
    Ok(())
}

/// `text` centred in `area` on a white ground.
fn say(root: &Svg, area: &Bx, text: &str) -> Result<(), KersError> {
    let size = fit_font(text, LEGEND_FONT, area.width() - 20.0);
    let (w, h) = text_size(text, size);
    let c = ((area.x0 + area.x1) / 2.0, (area.y0 + area.y1) / 2.0);
    label(root, &Bx::centred(c.0, c.1, w, h), text, size, &BLACK, true)
}

/// Points (x increasing) in pixels, thinned to four a pixel column.
fn pixels(chart: &Chart, points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let p: Vec<(f64, f64)> = points
        .iter()
        .filter(|q| q.0.is_finite() && q.1.is_finite())
        .map(|q| to_px(chart, *q))
        .collect();
    if p.len() <= 4 * W as usize {
        return p;
    }
    // First, lowest, highest and last of each column draw the same.
    let mut out = Vec::new();
    for col in p.chunk_by(|a, b| a.0.floor() == b.0.floor()) {
        let lo = col
            .iter()
            .copied()
            .fold(col[0], |m, q| if q.1 < m.1 { q } else { m });
        let hi = col
            .iter()
            .copied()
            .fold(col[0], |m, q| if q.1 > m.1 { q } else { m });
        let mut keep = vec![col[0], lo, hi, col[col.len() - 1]];
        keep.dedup();
        out.extend(keep);
    }
    out
}

/// Draws the lines, solid first, dashed over them and the bold last, then the markers
/// spaced along the lines whose look has them (each line's offset from the others', so
/// that lines on one another all show); marks what they cover in `occ`.
fn draw_lines(
    root: &Svg,
    chart: &Chart,
    lines: &[Line],
    occ: &mut Occupancy,
) -> Result<(), KersError> {
    let mut order: Vec<&Line> = lines.iter().collect();
    order.sort_by_key(|l| (l.look.bold, l.look.dash.pattern().is_some()));
    let pixels: Vec<Vec<(f64, f64)>> = order.iter().map(|l| pixels(chart, &l.points)).collect();
    for (l, p) in order.iter().zip(&pixels) {
        if p.len() > 1 {
            stroke(root, p, l)?;
        }
        for w in p.windows(2) {
            occ.segment(w[0], w[1], if l.look.bold { 2 } else { 1 });
        }
    }
    let with_marks: Vec<usize> = (0..order.len())
        .filter(|&k| order[k].look.along && order[k].look.mark.is_some())
        .collect();
    let spacing = 110.0;
    for (j, &k) in with_marks.iter().enumerate() {
        let phase = (j as f64 + 0.5) / with_marks.len() as f64 * spacing;
        let (Some(m), Some(first)) = (order[k].look.mark, pixels[k].first()) else {
            continue;
        };
        let mut next = first.0 + phase;
        for q in &pixels[k] {
            if q.0 >= next {
                m.draw(root, *q, color(order[k].look.color))?;
                occ.disc(*q, 6.0, 8);
                next += spacing;
            }
        }
    }
    Ok(())
}

/// The figure's canvas height for `panels` under a head of `top` pixels.
fn canvas_height(top: f64, panels: &[Panel]) -> u32 {
    let body: u32 = panels.iter().map(|p| p.height).sum();
    let gaps = PANEL_GAP * (panels.len().max(1) - 1) as f64;
    (top + gaps) as u32 + body + 48 + 8
}

/// A figure of stacked panels over the lap: title, notes, legend, panels.
fn panel_figure(
    r: &LapResult,
    title: &str,
    notes: &[String],
    keys: &[Key],
    panels: &[Panel],
) -> Result<String, KersError> {
    // The head's height, from a dry run (the legend may wrap).
    let mut dry = String::new();
    let top = {
        let root = SVGBackend::with_string(&mut dry, (W, 200)).into_drawing_area();
        let t = draw_title(&root, title, notes)?;
        draw_keys(&root, t, keys)?
    };
    let mut out = String::new();
    {
        let h = canvas_height(top, panels);
        let root = SVGBackend::with_string(&mut out, (W, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let t = draw_title(&root, title, notes)?;
        let top = draw_keys(&root, t, keys)?;
        draw_panels(&root, top, panels, distance_axis(r), &braking_spans(r))?;
        root.present().map_err(err)?;
    }
    Ok(out)
}

/// The x axis of the plots over distance, km: the lap.
fn distance_axis(r: &LapResult) -> (f64, f64) {
    let km = r.track.length_m / 1e3;
    (0.0, if km.is_finite() && km > 0.0 { km } else { 1.0 })
}

/// The legend entry of a strategy.
fn key_of(run: &StrategyRun) -> Key {
    Key {
        name: run_name(run),
        swatch: Swatch::Line(look(role(run.strategy))),
    }
}

/// The legend entry of the shaded braking zones, if there are any.
fn braking_key(r: &LapResult) -> Option<Key> {
    (!braking_spans(r).is_empty()).then(|| Key {
        name: "braking zone (shaded)".into(),
        swatch: Swatch::Fill(SHADE),
    })
}

// ---------------------------------------------------------------------------------------
// The five figures.

/// Runs in the order they are drawn: the lap without the KERS first, optimal last (on
/// top).
fn drawing_order(r: &LapResult) -> Vec<&StrategyRun> {
    let mut runs: Vec<&StrategyRun> = r.runs.iter().collect();
    runs.sort_by_key(|x| match x.strategy {
        Strategy::None => 0,
        Strategy::Optimal => 2,
        _ => 1,
    });
    runs
}

/// speed.svg: speed over distance; under it, where the lap without the KERS ran, each
/// strategy's speed difference to it and the time gained on it since the line.
fn speed_svg(r: &LapResult) -> Result<String, KersError> {
    let len = r.track.length_m;
    let speed = Panel {
        y_label: "speed [km/h]".into(),
        lines: drawing_order(r)
            .into_iter()
            .map(|x| Line::of(x.strategy, speed_kmh(&x.trace, len)))
            .collect(),
        no_data: "no strategy ran".into(),
        height: 330,
        ..Panel::default()
    };
    let mut keys: Vec<Key> = drawing_order(r).into_iter().map(key_of).collect();
    keys.extend(braking_key(r));
    let Some(reference) = r.run(Strategy::None) else {
        let title = format!("{}: speed over distance", heading(r));
        let note =
            "the lap without the KERS (strategy none) did not run: no difference to it is drawn";
        return panel_figure(r, &title, &[note.to_string()], &keys, &[speed]);
    };
    let (dv, dt) = differences(r, reference);
    let title = format!("{}: speed with and without the KERS", heading(r));
    let note = "middle: the speed difference to the lap without the KERS; bottom: the time gained on it since the line";
    panel_figure(r, &title, &[note.to_string()], &keys, &[speed, dv, dt])
}

/// The panels of each strategy's speed less the reference's and of the time it has
/// gained on the reference since the line.
fn differences(r: &LapResult, reference: &StrategyRun) -> (Panel, Panel) {
    let len = r.track.length_m;
    let v_ref = speed_kmh(&reference.trace, len);
    let t_ref = elapsed(&reference.trace, len);
    let panel = |y_label: &str| Panel {
        y_label: y_label.into(),
        include: vec![0.0],
        no_data: "no strategy with a KERS ran".into(),
        height: 160,
        ..Panel::default()
    };
    let (mut dv, mut dt) = (panel("Δv to no KERS [km/h]"), panel("time gained [s]"));
    for run in drawing_order(r)
        .into_iter()
        .filter(|x| x.strategy != Strategy::None)
    {
        dv.lines.push(Line::of(
            run.strategy,
            minus(&speed_kmh(&run.trace, len), &v_ref),
        ));
        let behind = minus(&elapsed(&run.trace, len), &t_ref);
        let gained = behind.into_iter().map(|(s, d)| (s, -d)).collect();
        dt.lines.push(Line::of(run.strategy, gained));
    }
    (dv, dt)
}

/// The runs kers.svg shows: optimal and the best baseline, else the headline run.
fn kers_runs(r: &LapResult) -> Vec<&StrategyRun> {
    let shown: Vec<&StrategyRun> = [best_baseline(r), r.run(Strategy::Optimal)]
        .into_iter()
        .flatten()
        .collect();
    if shown.is_empty() {
        headline(r).into_iter().collect()
    } else {
        shown
    }
}

/// The areas between zero and the positive (deploy) and the negative (harvest) part of
/// a power trace, in the track map's colours.
fn power_fills(steps: &[(f64, f64)]) -> Vec<(Vec<(f64, f64)>, RGBColor)> {
    let part = |keep: fn(f64) -> f64| -> Vec<(f64, f64)> {
        let inner = steps
            .iter()
            .filter(|p| p.1.is_finite())
            .map(|p| (p.0, keep(p.1)));
        let (Some(a), Some(b)) = (steps.first(), steps.last()) else {
            return Vec::new();
        };
        std::iter::once((a.0, 0.0))
            .chain(inner)
            .chain(std::iter::once((b.0, 0.0)))
            .collect()
    };
    vec![
        (part(|p| p.max(0.0)), DEPLOY[0]),
        (part(|p| p.min(0.0)), HARVEST[0]),
    ]
}

/// kers.svg: KERS power at the driveline and stored energy over distance.
fn kers_svg(r: &LapResult) -> Result<String, KersError> {
    let len = r.track.length_m;
    let cap = r.power_cap_w / 1e3;
    let runs = kers_runs(r);
    let cap_text = |sign: &str| format!("{sign}{} kW, the rules' cap", sig(cap, 3));
    let lines: Vec<Line> = runs
        .iter()
        .map(|x| Line::of(x.strategy, power_steps(&x.trace, len)))
        .collect();
    // The headline run's deploy and harvest filled, as on the track map.
    let fills = lines
        .last()
        .map_or_else(Vec::new, |l| power_fills(&l.points));
    let power = Panel {
        y_label: "KERS power [kW]".into(),
        lines,
        hlines: vec![(cap, cap_text("+")), (-cap, cap_text("−"))],
        include: vec![0.0],
        fills,
        no_data: "no strategy ran".into(),
        height: 250,
    };
    let energy = Panel {
        y_label: "stored energy [kJ]".into(),
        lines: runs
            .iter()
            .map(|x| {
                // Qualifying is not periodic in it: the lap ends on its own stored energy.
                let e = |i: usize| x.trace.stored_j.get(i).map_or(f64::NAN, |j| j / 1e3);
                Line::of(x.strategy, ended(&x.trace, len, e, x.stored_end_j / 1e3))
            })
            .collect(),
        include: vec![0.0],
        no_data: "no strategy ran".into(),
        height: 220,
        ..Panel::default()
    };
    let mut keys: Vec<Key> = runs
        .iter()
        .map(|x| Key {
            name: format!(
                "{}: harvested {:.0} kJ, deployed {:.0} kJ, slip loss {:.0} kJ",
                x.strategy.name(),
                x.harvested_j / 1e3,
                x.deployed_j / 1e3,
                x.slip_loss_j / 1e3
            ),
            swatch: Swatch::Line(look(role(x.strategy))),
        })
        .collect();
    keys.extend(braking_key(r));
    let title = format!(
        "{}: KERS power at the driveline and stored energy",
        heading(r)
    );
    let notes = [format!(
        "power > 0 deploys (orange), < 0 harvests (blue), filled for {}; the rules allow {} kJ released per lap",
        runs.last().map_or("none", |x| x.strategy.name()),
        sig(r.energy_per_lap_j / 1e3, 4)
    )];
    panel_figure(r, &title, &notes, &keys, &[power, energy])
}

/// curvature.svg: the smoothed curvature over distance.
fn curvature_svg(r: &LapResult) -> Result<String, KersError> {
    let t = &r.track;
    let s = LapTrace {
        s_m: r
            .runs
            .first()
            .map_or_else(|| arc_length(&t.x_m, &t.y_m), |x| x.trace.s_m.clone()),
        ..LapTrace::default()
    };
    let kappa = closed(&s, t.length_m, |i| {
        t.kappa_1_m.get(i).copied().unwrap_or(f64::NAN)
    });
    let panel = Panel {
        y_label: "curvature, + left [1/m]".into(),
        lines: vec![Line {
            points: kappa,
            look: look(Role::Optimum),
        }],
        include: vec![0.0],
        no_data: "the track has no points".into(),
        height: 400,
        ..Panel::default()
    };
    let title = format!(
        "{}: curvature of the race line (moving average over {} m)",
        heading(r),
        sig(t.curvature_window_m, 3)
    );
    let keys: Vec<Key> = braking_key(r).into_iter().collect();
    let note = "positive turning left; 0.01 /m is a corner of 100 m radius".to_string();
    panel_figure(r, &title, &[note], &keys, &[panel])
}

/// Distance from the first point along the polyline, m.
fn arc_length(x: &[f64], y: &[f64]) -> Vec<f64> {
    let mut s = vec![0.0; x.len().min(y.len())];
    for i in 1..s.len() {
        s[i] = s[i - 1] + (x[i] - x[i - 1]).hypot(y[i] - y[i - 1]);
    }
    s
}

// ---------------------------------------------------------------------------------------
// gain.svg: bars.

/// The runs with a KERS in the bars' order: the baselines, optimal, the bound.
fn gain_runs(r: &LapResult) -> Vec<&StrategyRun> {
    let order = [
        Strategy::Fcfb,
        Strategy::Lbp,
        Strategy::Ls,
        Strategy::Optimal,
        Strategy::Ideal,
    ];
    order.iter().filter_map(|s| r.run(*s)).collect()
}

/// The lines under gain.svg's title: the lap without the KERS, the optimum against the
/// best baseline and against the bound.
fn gain_notes(r: &LapResult) -> Vec<String> {
    let mut parts = vec![format!(
        "lap without the KERS {}",
        lap_time(r.no_kers_lap_time_s)
    )];
    if let (Some(d), Some(b)) = (r.optimal_over_best_baseline_s, r.best_baseline) {
        parts.push(format!(
            "optimal over the best baseline ({}): {d:.3} s",
            b.name()
        ));
    }
    if let Some(g) = r.optimal_gap_to_ideal_s {
        parts.push(format!("optimal's gap to the ideal bound: {g:.3} s"));
    }
    vec![parts.join("; ")]
}

/// gain.svg: lap-time gain by strategy, the value on each bar, ideal drawn as the bound
/// it is.
fn gain_svg(r: &LapResult) -> Result<String, KersError> {
    let runs = gain_runs(r);
    let h = 560;
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (W, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let title = format!("{}: lap-time gain by strategy", heading(r));
        let top = draw_title(&root, &title, &gain_notes(r))?;
        let area = root
            .clone()
            .shrink((0, top.round() as u32), (W, h - top.round() as u32));
        // Room for four bars at least, the bars centred: one bar is not a wall.
        let n = runs.len().max(4);
        let first = (n - runs.len()) as f64 / 2.0;
        let (lo, hi) = runs.iter().fold((0.0f64, 0.0f64), |(a, b), x| {
            (a.min(x.gain_s), b.max(x.gain_s))
        });
        let (lo, hi) = if hi - lo > 0.0 {
            (lo * 1.15, hi * 1.15)
        } else {
            (0.0, 0.1)
        };
        let mut chart = ChartBuilder::on(&area)
            .margin_left(12)
            .margin_right(28)
            .margin_top(10)
            .x_label_area_size(80)
            .y_label_area_size(Y_AXIS - 12)
            .build_cartesian_2d(-0.5f64..n as f64 - 0.5, lo..hi)
            .map_err(err)?;
        let y_tick = |v: &f64| tick(*v, (hi - lo) / 10.0);
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .x_desc("strategy")
            .y_desc("lap-time gain over no KERS [s]")
            .label_style(("sans-serif", TICK_FONT))
            .light_line_style(GRID)
            .y_label_formatter(&y_tick)
            .draw()
            .map_err(err)?;
        let plot = area_of(&chart);
        if runs.is_empty() {
            say(&root, &plot, "no strategy with a KERS ran")?;
        }
        for (i, run) in runs.iter().enumerate() {
            draw_bar(
                &root,
                &chart,
                first + i as f64,
                run,
                plot.width() / n as f64,
            )?;
        }
        root.present().map_err(err)?;
    }
    Ok(out)
}

/// The bar at `x`: filled in its strategy's colour (ideal as a tinted outline, the
/// bound), its value at its end, its name and what it does under the axis.
fn draw_bar(
    root: &Svg,
    chart: &Chart,
    x: f64,
    run: &StrategyRun,
    slot: f64,
) -> Result<(), KersError> {
    let g = run.gain_s;
    let l = look(role(run.strategy));
    let c = color(l.color);
    let corners = [(x - 0.32, 0.0), (x + 0.32, g)];
    let bound = run.strategy == Strategy::Ideal;
    let fill = if bound {
        c.mix(0.25).filled()
    } else {
        c.filled()
    };
    let draw = |s: ShapeStyle| {
        let pts = [to_px(chart, corners[0]), to_px(chart, corners[1])];
        root.draw(&Rectangle::new(
            [px(pts[0].0, pts[0].1), px(pts[1].0, pts[1].1)],
            s,
        ))
        .map_err(err)
    };
    draw(fill)?;
    if bound {
        draw(c.stroke_width(2))?;
    }
    let text = format!("{g:.3} s");
    let (w, h) = text_size(&text, NOTE_FONT);
    let (cx, end) = to_px(chart, (x, g));
    let y = if g >= 0.0 { end - 3.0 - h } else { end + 3.0 };
    label(
        root,
        &Bx::new(cx - w / 2.0, y, w, h),
        &text,
        NOTE_FONT,
        &BLACK,
        false,
    )?;
    let (_, base) = to_px(chart, (x, chart.y_range().start));
    let name = if bound {
        "ideal (the bound)".to_string()
    } else {
        run.strategy.name().to_string()
    };
    let (w, h) = text_size(&name, TICK_FONT);
    label(
        root,
        &Bx::new(cx - w / 2.0, base + 6.0, w, h),
        &name,
        TICK_FONT,
        &BLACK,
        false,
    )?;
    let mut y = base + 6.0 + h + 4.0;
    for line in wrap(run.strategy.describe(), NOTE_FONT, slot - 10.0)
        .iter()
        .take(3)
    {
        let (w, h) = text_size(line, NOTE_FONT);
        label(
            root,
            &Bx::new(cx - w / 2.0, y, w, h),
            line,
            NOTE_FONT,
            &RGBColor(70, 70, 70),
            false,
        )?;
        y += h + 2.0;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// track.svg: the map.

/// The colour classes of the map: (upper bound of |P| over the cap, or None for idle).
/// Harvest in blues, deploy in oranges, darker at more power (ColorBrewer Blues and
/// Oranges, apart for colour-blind readers); idle grey.
const HARVEST: [RGBColor; 3] = [
    RGBColor(158, 202, 225),
    RGBColor(66, 146, 198),
    RGBColor(8, 69, 148),
];
const DEPLOY: [RGBColor; 3] = [
    RGBColor(253, 174, 107),
    RGBColor(241, 105, 19),
    RGBColor(166, 54, 3),
];
const IDLE: RGBColor = RGBColor(175, 175, 175);
/// Power below this share of the cap draws as idle.
const IDLE_SHARE: f64 = 0.01;

/// The colour class of a KERS power: (sign: -1 harvest, 0 idle, 1 deploy; third 0..=2).
fn power_class(w: f64, cap: f64) -> (i8, usize) {
    let share = if cap > 0.0 { w.abs() / cap } else { 0.0 };
    if share.is_nan() || share < IDLE_SHARE {
        return (0, 0);
    }
    let third = ((share * 3.0).ceil() as usize).clamp(1, 3) - 1;
    (if w < 0.0 { -1 } else { 1 }, third)
}

fn class_colour(c: (i8, usize)) -> RGBColor {
    match c.0 {
        -1 => HARVEST[c.1],
        1 => DEPLOY[c.1],
        _ => IDLE,
    }
}

/// The map's legend: harvest strongest first, idle, deploy weakest first.
fn map_keys(cap_w: f64) -> Vec<Key> {
    let kw = |k: usize| sig(cap_w / 1e3 * k as f64 / 3.0, 3);
    let band = |k: usize| match k {
        0 => format!("up to {} kW", kw(1)),
        1 => format!("{}–{} kW", kw(1), kw(2)),
        _ => format!("over {} kW", kw(2)),
    };
    let mut keys: Vec<Key> = (0..3)
        .rev()
        .map(|k| Key {
            name: format!("harvest {}", band(k)),
            swatch: Swatch::Fill(HARVEST[k]),
        })
        .collect();
    keys.push(Key {
        name: "idle".into(),
        swatch: Swatch::Fill(IDLE),
    });
    keys.extend((0..3).map(|k| Key {
        name: format!("deploy {}", band(k)),
        swatch: Swatch::Fill(DEPLOY[k]),
    }));
    keys
}

/// The box of a legend column of `keys` with its top left corner at `at`.
fn key_column(at: (f64, f64), keys: &[Key]) -> Bx {
    let text_w = keys
        .iter()
        .map(|k| text_size(&k.name, LEGEND_FONT).0)
        .fold(0.0, f64::max);
    let fh = font_px(LEGEND_FONT);
    Bx::new(
        at.0,
        at.1,
        2.0 * PAD + SWATCH + 6.0 + text_w,
        2.0 * PAD + (keys.len().max(1) - 1) as f64 * ROW + fh,
    )
}

/// The legend entries in a column at `at` (top left); returns its box.
fn draw_key_column(root: &Svg, at: (f64, f64), keys: &[Key]) -> Result<Bx, KersError> {
    let b = key_column(at, keys);
    legend_box(root, &b)?;
    for (k, key) in keys.iter().enumerate() {
        draw_key(root, (b.x0 + PAD, b.y0 + PAD + k as f64 * ROW), key)?;
    }
    Ok(b)
}

/// Width of the map's legend column, pixels.
const MAP_LEGEND_W: f64 = 190.0;
/// Width and height of the map's plotting area, pixels, at most.
const MAP_MAX: (f64, f64) = (W as f64 - MAP_LEGEND_W - 40.0 - Y_AXIS as f64, 640.0);

/// The map's span in metres, (x0, x1, y0, y1), the same metres a pixel both ways, and
/// its plotting area's size in pixels.
fn map_frame(r: &LapResult) -> ((f64, f64, f64, f64), (f64, f64)) {
    let t = &r.track;
    let span = |v: &[f64]| {
        v.iter()
            .filter(|a| a.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(*x), b.max(*x))
            })
    };
    let ((x0, x1), (y0, y1)) = (span(&t.x_m), span(&t.y_m));
    if !(x0.is_finite() && y0.is_finite()) {
        return ((-1.0, 1.0, -1.0, 1.0), (MAP_MAX.0, MAP_MAX.0));
    }
    let (dx, dy) = ((x1 - x0).max(1.0) * 1.08, (y1 - y0).max(1.0) * 1.08);
    let scale = (MAP_MAX.0 / dx).min(MAP_MAX.1 / dy);
    // The track's own shape, at least 300 pixels either way.
    let (pw, ph) = ((dx * scale).max(300.0), (dy * scale).max(300.0));
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (hx, hy) = (pw / scale / 2.0, ph / scale / 2.0);
    ((cx - hx, cx + hx, cy - hy, cy + hy), (pw, ph))
}

/// track.svg: the race line coloured by the headline run's KERS power.
fn track_svg(r: &LapResult) -> Result<String, KersError> {
    let run = headline(r);
    let what = match run.map(|x| x.strategy) {
        Some(s) if s != Strategy::None => format!("coloured by the KERS power of {}", s.name()),
        _ => "no strategy with a KERS ran".into(),
    };
    let title = format!("{}: race line, {what}", heading(r));
    let notes = [format!(
        "{} km, {} points; distances from the line in km; the arrow shows the direction of travel",
        axis_number(r.track.length_m / 1e3, 0.01),
        r.track.points
    )];
    let ((x0, x1, y0, y1), (pw, ph)) = map_frame(r);
    let mut dry = String::new();
    let top = draw_title(
        &SVGBackend::with_string(&mut dry, (W, 100)).into_drawing_area(),
        &title,
        &notes,
    )?;
    let h = (top + ph + 6.0 + 48.0 + 8.0).ceil() as u32;
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (W, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        draw_title(&root, &title, &notes)?;
        // The map and its legend centred on the canvas.
        let keys = map_keys(r.power_cap_w);
        let cw = (12.0 + Y_AXIS as f64 - 12.0 + pw + 12.0).round();
        let lw = key_column((0.0, 0.0), &keys).width();
        let left = ((W as f64 - cw - 24.0 - lw) / 2.0).max(0.0).round() as u32;
        let area = root.clone().shrink(
            (left, top.round() as u32),
            (cw as u32, h - top.round() as u32),
        );
        let mut chart = ChartBuilder::on(&area)
            .margin_left(12)
            .margin_right(12)
            .margin_top(6)
            .x_label_area_size(48)
            .y_label_area_size(Y_AXIS - 12)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        let x_tick = |v: &f64| tick(*v, (x1 - x0) / 10.0);
        let y_tick = |v: &f64| tick(*v, (y1 - y0) / 10.0);
        chart
            .configure_mesh()
            .x_desc("x [m]")
            .y_desc("y [m]")
            .label_style(("sans-serif", TICK_FONT))
            .light_line_style(GRID)
            .x_label_formatter(&x_tick)
            .y_label_formatter(&y_tick)
            .draw()
            .map_err(err)?;
        let plot = area_of(&chart);
        let pts: Vec<(f64, f64)> = r
            .track
            .x_m
            .iter()
            .zip(&r.track.y_m)
            .map(|(x, y)| to_px(&chart, (*x, *y)))
            .collect();
        let mut occ = Occupancy::new(W, h);
        draw_coloured_line(&root, &pts, run, r.power_cap_w, &mut occ)?;
        let mut placer = Placer::new(plot, occ);
        let legend = draw_key_column(&root, (plot.x1 + 24.0, plot.y0), &keys)?;
        placer.take(legend);
        draw_start(&root, &pts, &mut placer)?;
        draw_distances(&root, &pts, r, &mut placer)?;
        if pts.len() < 2 {
            say(&root, &plot, "the track has no points")?;
        }
        root.present().map_err(err)?;
    }
    Ok(out)
}

/// The race line, closed, in runs of one colour class, over a dark casing that keeps the
/// light classes visible on white.
fn draw_coloured_line(
    root: &Svg,
    pts: &[(f64, f64)],
    run: Option<&StrategyRun>,
    cap_w: f64,
    occ: &mut Occupancy,
) -> Result<(), KersError> {
    let n = pts.len();
    if n < 2 {
        return Ok(());
    }
    let power = |i: usize| {
        run.and_then(|x| x.trace.kers_power_w.get(i))
            .copied()
            .unwrap_or(0.0)
    };
    // Segment i runs from point i to the next (the last back to the first).
    let class: Vec<(i8, usize)> = (0..n).map(|i| power_class(power(i), cap_w)).collect();
    let kept = map_points(pts, &class);
    let at = |k: usize| px(pts[k % n].0, pts[k % n].1);
    let mut ring: Vec<(i32, i32)> = kept.iter().map(|&k| at(k)).collect();
    ring.push(ring[0]);
    root.draw(&PathElement::new(
        ring,
        RGBColor(60, 60, 60).stroke_width(8),
    ))
    .map_err(err)?;
    // Runs of one class, each from its first point to the next run's first.
    let mut starts: Vec<usize> = (0..kept.len())
        .filter(|&k| k == 0 || class[kept[k]] != class[kept[k - 1]])
        .collect();
    starts.push(kept.len());
    for w in starts.windows(2) {
        let mut run_pts: Vec<(i32, i32)> = kept[w[0]..w[1]].iter().map(|&k| at(k)).collect();
        run_pts.push(at(kept.get(w[1]).copied().unwrap_or(n)));
        let style = class_colour(class[kept[w[0]]]).stroke_width(5);
        root.draw(&PathElement::new(run_pts, style)).map_err(err)?;
    }
    for k in 0..n {
        occ.segment(pts[k], pts[(k + 1) % n], 4);
    }
    Ok(())
}

/// The points of the map worth drawing: each at least a pixel from the one kept before
/// it, and each where the colour class changes.
fn map_points(pts: &[(f64, f64)], class: &[(i8, usize)]) -> Vec<usize> {
    let mut kept = vec![0];
    for k in 1..pts.len() {
        let last = pts[kept[kept.len() - 1]];
        if class[k] != class[k - 1] || (pts[k].0 - last.0).hypot(pts[k].1 - last.1) >= 1.0 {
            kept.push(k);
        }
    }
    kept
}

/// The index of the first point at least `d` pixels along the line from the first.
fn along(pts: &[(f64, f64)], d: f64) -> usize {
    let mut acc = 0.0;
    for k in 1..pts.len() {
        acc += (pts[k].0 - pts[k - 1].0).hypot(pts[k].1 - pts[k - 1].1);
        if acc >= d {
            return k;
        }
    }
    pts.len().saturating_sub(1)
}

/// The start/finish line across the track at the first point, its label, and an arrow
/// beside the track after it in the direction of travel (on the side with less drawn).
fn draw_start(root: &Svg, pts: &[(f64, f64)], placer: &mut Placer) -> Result<(), KersError> {
    if pts.len() < 2 {
        return Ok(());
    }
    let p = pts[0];
    // Across the chord to a point 15 pixels on (neighbouring points may be under a pixel
    // apart).
    let q = pts[along(pts, 15.0)];
    let l = (q.0 - p.0).hypot(q.1 - p.1).max(1e-9);
    let (nx, ny) = (-(q.1 - p.1) / l, (q.0 - p.0) / l);
    let bar = [
        px(p.0 - 13.0 * nx, p.1 - 13.0 * ny),
        px(p.0 + 13.0 * nx, p.1 + 13.0 * ny),
    ];
    root.draw(&PathElement::new(bar.to_vec(), BLACK.stroke_width(4)))
        .map_err(err)?;
    placer.occ.disc(p, 14.0, 8);
    // Straight, parallel to the chord of the line from 30 to 90 pixels after the line.
    let (a, b) = (pts[along(pts, 30.0)], pts[along(pts, 90.0)]);
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l = dx.hypot(dy).max(1e-9);
    let side = |s: f64| -> [(f64, f64); 2] {
        let (ox, oy) = (-s * 16.0 * dy / l, s * 16.0 * dx / l);
        [(a.0 + ox, a.1 + oy), (b.0 + ox, b.1 + oy)]
    };
    let cost = |line: &[(f64, f64); 2]| {
        (0..=10)
            .map(|k| {
                let t = k as f64 / 10.0;
                let q = (
                    line[0].0 + t * (line[1].0 - line[0].0),
                    line[0].1 + t * (line[1].1 - line[0].1),
                );
                placer.occ.cost(&Bx::centred(q.0, q.1, 10.0, 10.0))
            })
            .sum::<u32>()
    };
    let (left, right) = (side(1.0), side(-1.0));
    let arrow = if cost(&left) <= cost(&right) {
        left
    } else {
        right
    };
    draw_arrow(root, &arrow)?;
    for w in arrow.windows(2) {
        placer.occ.segment(w[0], w[1], 8);
    }
    let text = "start/finish";
    if let Some((bx, tied)) = placer.near(p, text_size(text, LEGEND_FONT)) {
        if tied {
            leader(root, p, &bx)?;
        }
        label(root, &bx, text, LEGEND_FONT, &BLACK, true)?;
    }
    Ok(())
}

/// A black arrow from the first point to the second.
fn draw_arrow(root: &Svg, line: &[(f64, f64); 2]) -> Result<(), KersError> {
    let [back, end] = *line;
    let (dx, dy) = (end.0 - back.0, end.1 - back.1);
    let l = dx.hypot(dy).max(1e-9);
    let (ux, uy) = (dx / l, dy / l);
    let head = [
        px(end.0 - 11.0 * ux + 6.0 * uy, end.1 - 11.0 * uy - 6.0 * ux),
        px(end.0 + 2.0 * ux, end.1 + 2.0 * uy),
        px(end.0 - 11.0 * ux - 6.0 * uy, end.1 - 11.0 * uy + 6.0 * ux),
    ];
    let shaft = vec![px(back.0, back.1), px(end.0 - 8.0 * ux, end.1 - 8.0 * uy)];
    root.draw(&PathElement::new(shaft, BLACK.stroke_width(3)))
        .map_err(err)?;
    root.draw(&Polygon::new(head.to_vec(), BLACK.filled()))
        .map_err(err)
}

/// A dot on the track at each round distance from the line, labelled in km.
fn draw_distances(
    root: &Svg,
    pts: &[(f64, f64)],
    r: &LapResult,
    placer: &mut Placer,
) -> Result<(), KersError> {
    let s = arc_length(&r.track.x_m, &r.track.y_m);
    let len_km = r.track.length_m / 1e3;
    if pts.len() < 2 || len_km.is_nan() || len_km <= 0.0 {
        return Ok(());
    }
    let (marks, step) = round_ticks(0.0, len_km);
    let at: Vec<(f64, (f64, f64))> = marks
        .into_iter()
        .filter(|d| *d > 0.0 && *d < len_km - 0.3 * step)
        .map(|d| {
            let i = s.partition_point(|x| *x < d * 1e3).min(pts.len() - 1);
            (d, pts[i])
        })
        .collect();
    for (_, p) in &at {
        root.draw(&Circle::new(px(p.0, p.1), 4, BLACK.filled()))
            .map_err(err)?;
        placer.occ.disc(*p, 5.0, 8);
    }
    for (d, p) in &at {
        let text = format!("{} km", axis_number(*d, step));
        if let Some((bx, tied)) = placer.near(*p, text_size(&text, NOTE_FONT)) {
            if tied {
                leader(root, *p, &bx)?;
            }
            label(root, &bx, &text, NOTE_FONT, &BLACK, true)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lap_times_read_as_race_timing() {
        assert_eq!(lap_time(81.2346), "1:21.235");
        assert_eq!(lap_time(59.9996), "1:00.000");
        assert_eq!(lap_time(75.05), "1:15.050");
        assert_eq!(lap_time(42.5), "42.500 s");
    }

    #[test]
    fn power_classes_split_the_cap_in_thirds() {
        let cap = 60e3;
        assert_eq!(power_class(0.0, cap), (0, 0));
        assert_eq!(power_class(-100.0, cap), (0, 0));
        assert_eq!(power_class(-60e3, cap), (-1, 2));
        assert_eq!(power_class(-65e3, cap), (-1, 2));
        assert_eq!(power_class(40e3, cap), (1, 1));
        assert_eq!(power_class(10e3, cap), (1, 0));
        assert_eq!(power_class(f64::NAN, cap), (0, 0));
    }

    #[test]
    fn the_time_gained_is_the_integral_of_ds_over_v() {
        // 1000 m at 50 m/s against 40 m/s: 25 s against 20 s, 5 s gained at the end.
        let trace = |v: f64| LapTrace {
            s_m: (0..100).map(|i| i as f64 * 10.0).collect(),
            v_m_s: vec![v; 100],
            ..LapTrace::default()
        };
        let slow = elapsed(&trace(40.0), 1000.0);
        let fast = elapsed(&trace(50.0), 1000.0);
        let end = slow.last().unwrap();
        assert_eq!(end.0, 1.0);
        assert!((end.1 - 25.0).abs() < 1e-9);
        let gained = minus(&slow, &fast);
        assert!((gained.last().unwrap().1 - 5.0).abs() < 1e-9);
        assert!((interp(&slow, 0.5) - 12.5).abs() < 1e-9);
        assert!(interp(&slow, 2.0).is_nan());
    }
}
