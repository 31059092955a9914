//! The plots: every SVG that every command writes parses, renders (resvg, pure Rust)
//! and stays under 2 MB, large sweeps included; on the pareto and compare plots no two
//! text labels overlap and none is cut at the canvas edge, by text boxes estimated from
//! the SVG (0.6 em a character, 1 em high, at the text's anchor and rotation). Every
//! series named in a legend shows in the rendered plot (pixels of its colour inside the
//! plotting area, the legend left out), heatmap ticks are round numbers with the top of
//! the colour scale labelled, compute times are labelled in time units, and design axes
//! by quantity and unit. The lap's plots are checked the same way, on made-up results
//! with a KERS at work and on the engine's own result on every built-in track.

use crate::common;

use std::collections::HashSet;
use std::sync::OnceLock;

use kers_opt::lap::result::{LapResult, StrategyRun, ZoneKind};
use kers_opt::lap::settings::{Mode, Strategy};
use kers_opt::lap::{LapProblem, LapSettings, Silent, Track};
use kers_opt::report::lap_plots::{lap_svgs, write_lap_plots};
use kers_opt::report::plot::{Aggregate, Heatmap, HEATMAP_MAX_CELLS};
use kers_opt::report::tuning::{sweep_svg, SweepBest, SweepSummary};
use kers_opt::sim::simulate::EndReason;
use kers_opt::tune::sweep::{Grid, SweepRow};
use kers_opt::tune::ControllerKind;
use resvg::{tiny_skia, usvg};

const MAX_SVG_BYTES: usize = 2 * 1024 * 1024;

/// The commands, each writing into its own folder: one of every command that writes an
/// SVG (tune writes none), at the largest heatmap grid the README runs (100 × 100).
const COMMANDS: &[(&str, &[&str])] = &[
    ("simulate-charge", &["simulate", "seed-charge"]),
    (
        "simulate-discharge",
        &["simulate", "discharge", "--controller", "p:25"],
    ),
    ("static-charge", &["static", "charge", "--preset", "seed"]),
    ("static-discharge", &["static", "discharge"]),
    ("solve-charge", &["solve", "min-time-charge"]),
    ("solve-discharge", &["solve", "max-boost-discharge"]),
    (
        "sweep-heatmap",
        &[
            "sweep",
            "charge",
            "--controller",
            "pi",
            "--kp",
            "10:200:100",
            "--ki",
            "0.1:100:100:log",
        ],
    ),
    (
        "sweep-line",
        &["sweep", "charge", "--controller", "p", "--kp", "5:200:2000"],
    ),
    ("compare-min-time", &["compare", "min-time-charge"]),
    (
        "compare-min-dissipation",
        &["compare", "min-dissipation-charge", "--cft", "3"],
    ),
    ("compare-max-boost", &["compare", "max-boost-discharge"]),
    ("pareto", &["pareto", "min-time-charge", "--points", "8"]),
    ("report-seed", &["report", "seed"]),
    (
        "design-line",
        &[
            "design",
            "min-time-charge",
            "--vary",
            "params.clutch.normal_force_max_n=5000:15000:11",
        ],
    ),
    (
        "design-heatmap",
        &[
            "design",
            "min-time-charge",
            "--vary",
            "params.inertia.flywheel_kgm2=0.015:0.04:20",
            "--vary",
            "params.clutch.normal_force_max_n=5000:15000:20",
        ],
    ),
    (
        "closed-loop",
        &[
            "closed-loop",
            "min-dissipation-charge",
            "--cft",
            "3",
            "--controller",
            "open-loop;p:50;tuned-pi;tuned-pid;robust-pi;ff+pi",
        ],
    ),
    (
        "design-one-point",
        &[
            "design",
            "min-time-charge",
            "--vary",
            "params.clutch.friction_coefficient=0.3:0.3:1",
        ],
    ),
    (
        "sweep-robust",
        &[
            "sweep",
            "min-dissipation-charge",
            "--controller",
            "pi",
            "--kp",
            "10:200:10",
            "--ki",
            "0.1:100:10:log",
            "--robust",
        ],
    ),
    (
        "design-tune",
        &[
            "design",
            "charge",
            "--vary",
            "params.clutch.friction_coefficient=0.3:0.5:3",
            "--run",
            "tune",
            "--controller",
            "pi",
            "--cft",
            "0",
        ],
    ),
];

/// A file a command wrote: (command tag, file name, contents).
type Written = (&'static str, String, Vec<u8>);

/// Every SVG the commands wrote, and each `sweep.json`, read into memory (the folders
/// are removed again); the commands run once, in parallel.
fn outputs() -> &'static Vec<Written> {
    static OUT: OnceLock<Vec<Written>> = OnceLock::new();
    OUT.get_or_init(|| {
        std::thread::scope(|s| {
            let jobs: Vec<_> = COMMANDS
                .iter()
                .map(|(tag, args)| {
                    s.spawn(move || {
                        let dir = common::temp_dir(&format!("plots-{tag}"));
                        let mut a: Vec<&str> = args.to_vec();
                        a.extend(["--out", dir.to_str().unwrap()]);
                        let o = common::kers(&a);
                        assert!(
                            o.status.success(),
                            "{args:?}: {}",
                            String::from_utf8_lossy(&o.stderr)
                        );
                        let mut files: Vec<Written> = std::fs::read_dir(&dir)
                            .unwrap()
                            .map(|e| e.unwrap().path())
                            .filter(|p| {
                                p.extension().is_some_and(|x| x == "svg")
                                    || p.ends_with("sweep.json")
                            })
                            .map(|p| {
                                let name = p.file_name().unwrap().to_string_lossy().to_string();
                                (*tag, name, std::fs::read(&p).unwrap())
                            })
                            .collect();
                        std::fs::remove_dir_all(&dir).unwrap();
                        files.sort_by(|a, b| a.1.cmp(&b.1));
                        assert!(
                            files.iter().any(|f| f.1.ends_with(".svg")),
                            "{args:?} wrote no SVG"
                        );
                        files
                    })
                })
                .collect();
            jobs.into_iter()
                .flat_map(|j| j.join().expect("command thread"))
                .collect()
        })
    })
}

/// The SVGs among the outputs.
fn svgs() -> impl Iterator<Item = &'static Written> {
    outputs().iter().filter(|f| f.1.ends_with(".svg"))
}

fn options() -> &'static usvg::Options<'static> {
    // Without resvg's text feature, text is parsed and skipped; labels are checked from
    // the SVG source below.
    static OPT: OnceLock<usvg::Options<'static>> = OnceLock::new();
    OPT.get_or_init(usvg::Options::default)
}

/// Parses and renders an SVG; returns the number of pixels it inked.
fn render(svg: &[u8]) -> Result<usize, String> {
    let tree = usvg::Tree::from_data(svg, options()).map_err(|e| e.to_string())?;
    let size = tree.size().to_int_size();
    let mut pixmap =
        tiny_skia::Pixmap::new(size.width(), size.height()).ok_or("an empty canvas")?;
    resvg::render(&tree, tiny_skia::Transform::default(), &mut pixmap.as_mut());
    Ok(pixmap
        .pixels()
        .iter()
        .filter(|p| p.alpha() > 0 && (p.red() < 240 || p.green() < 240 || p.blue() < 240))
        .count())
}

fn check_svg(name: &str, svg: &[u8]) {
    assert!(
        svg.len() < MAX_SVG_BYTES,
        "{name}: {} bytes, over 2 MB",
        svg.len()
    );
    match render(svg) {
        Ok(inked) => assert!(inked > 1000, "{name}: rendered almost nothing ({inked} px)"),
        Err(e) => panic!("{name} does not render: {e}"),
    }
}

#[test]
fn every_svg_of_every_command_renders_and_is_under_2_mb() {
    let all: Vec<&Written> = svgs().collect();
    for (tag, _) in COMMANDS {
        assert!(all.iter().any(|f| f.0 == *tag), "{tag} wrote no SVG");
    }
    std::thread::scope(|s| {
        for chunk in all.chunks(all.len().div_ceil(2)) {
            s.spawn(move || {
                for (tag, name, bytes) in chunk {
                    check_svg(&format!("{tag}/{name}"), bytes);
                }
            });
        }
    });
}

/// A text element's estimated box on the canvas.
#[derive(Debug, Clone)]
struct TextBox {
    text: String,
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
}

fn attr(tag: &str, name: &str) -> Option<String> {
    let key = format!(" {name}=\"");
    let i = tag.find(&key)? + key.len();
    let j = tag[i..].find('"')?;
    Some(tag[i..i + j].to_string())
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

/// The canvas size and the estimated box of every non-empty text element.
fn text_boxes(svg: &str) -> ((f64, f64), Vec<TextBox>) {
    let head = &svg[..svg.find('>').expect("an svg element")];
    let num = |s: Option<String>| s.and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    let canvas = (num(attr(head, "width")), num(attr(head, "height")));
    let mut boxes = Vec::new();
    let mut rest = svg;
    while let Some(i) = rest.find("<text") {
        let after = &rest[i..];
        let close = after.find('>').expect("a closed text tag");
        let tag = &after[..close];
        let end = after.find("</text>").expect("a text end tag");
        let text = unescape(after[close + 1..end].trim());
        rest = &after[end..];
        if text.is_empty() {
            continue;
        }
        let fs = num(attr(tag, "font-size"));
        let (x, y) = (num(attr(tag, "x")), num(attr(tag, "y")));
        let dy = match attr(tag, "dy").as_deref() {
            Some(d) if d.ends_with("em") => d.trim_end_matches("em").parse::<f64>().unwrap() * fs,
            Some(d) if d.ends_with("ex") => {
                d.trim_end_matches("ex").parse::<f64>().unwrap() * fs / 2.0
            }
            Some(d) => d.parse().unwrap_or(0.0),
            None => 0.0,
        };
        let w = 0.6 * fs * text.chars().count() as f64;
        let x0 = match attr(tag, "text-anchor").as_deref() {
            Some("middle") => x - w / 2.0,
            Some("end") => x - w,
            _ => x,
        };
        // Glyphs reach about 0.8 em above the baseline and 0.2 em below it.
        let base = y + dy;
        let mut corners = [
            (x0, base - 0.8 * fs),
            (x0 + w, base - 0.8 * fs),
            (x0, base + 0.2 * fs),
            (x0 + w, base + 0.2 * fs),
        ];
        if let Some(t) = attr(tag, "transform") {
            let args: Vec<f64> = t
                .trim_start_matches("rotate(")
                .trim_end_matches(')')
                .split(',')
                .map(|v| v.trim().parse().unwrap())
                .collect();
            let (a, cx, cy) = (args[0].to_radians(), args[1], args[2]);
            for c in &mut corners {
                let (dx, dy) = (c.0 - cx, c.1 - cy);
                *c = (
                    cx + dx * a.cos() - dy * a.sin(),
                    cy + dx * a.sin() + dy * a.cos(),
                );
            }
        }
        let xs = corners.map(|c| c.0);
        let ys = corners.map(|c| c.1);
        boxes.push(TextBox {
            text,
            x0: xs.iter().copied().fold(f64::MAX, f64::min),
            y0: ys.iter().copied().fold(f64::MAX, f64::min),
            x1: xs.iter().copied().fold(f64::MIN, f64::max),
            y1: ys.iter().copied().fold(f64::MIN, f64::max),
        });
    }
    (canvas, boxes)
}

/// What is wrong with the labels of an SVG: pairs whose boxes overlap, boxes past the
/// canvas edge.
fn label_faults(svg: &str) -> Vec<String> {
    let ((w, h), boxes) = text_boxes(svg);
    // Half a pixel of slack, for rounding.
    let e = 0.5;
    let mut faults = Vec::new();
    for b in &boxes {
        if b.x0 < -e || b.y0 < -e || b.x1 > w + e || b.y1 > h + e {
            faults.push(format!(
                "{:?} is cut at the edge: box x {:.1}..{:.1}, y {:.1}..{:.1} on a {w} × {h} canvas",
                b.text, b.x0, b.x1, b.y0, b.y1
            ));
        }
    }
    for (i, a) in boxes.iter().enumerate() {
        for b in &boxes[i + 1..] {
            if a.x0 + e < b.x1 && b.x0 + e < a.x1 && a.y0 + e < b.y1 && b.y0 + e < a.y1 {
                faults.push(format!("{:?} overlaps {:?}", a.text, b.text));
            }
        }
    }
    faults
}

#[test]
fn no_label_overlaps_another_or_the_edge_on_any_plot() {
    // The pareto and compare plots (many labels, 14 series) above all, and every other.
    let mut crowded = 0;
    let mut faults = Vec::new();
    for (tag, name, bytes) in svgs() {
        if tag.starts_with("compare") || *tag == "pareto" {
            crowded += 1;
        }
        let svg = std::str::from_utf8(bytes).unwrap();
        faults.extend(
            label_faults(svg)
                .into_iter()
                .map(|f| format!("{tag}/{name}: {f}")),
        );
    }
    assert!(crowded >= 16, "only {crowded} pareto and compare plots");
    assert!(faults.is_empty(), "{}", faults.join("\n"));
}

#[test]
fn the_label_check_finds_overlaps_and_cut_labels() {
    let svg = r##"<svg width="300" height="100" viewBox="0 0 300 100" xmlns="http://www.w3.org/2000/svg">
<text x="10" y="10" dy="0.76em" text-anchor="start" font-family="sans-serif" font-size="10" fill="#000000">
p:50 +8.1 %
</text>
<text x="40" y="14" dy="0.76em" text-anchor="start" font-family="sans-serif" font-size="10" fill="#000000">
tuned p +8.1 %
</text>
<text x="260" y="60" dy="0.76em" text-anchor="start" font-family="sans-serif" font-size="10" fill="#000000">
const:2500 +11.0 %
</text>
<text x="150" y="95" dy="-0.5ex" text-anchor="middle" font-family="sans-serif" font-size="10" fill="#000000">
apart
</text>
<text x="5" y="50" dy="0.76em" text-anchor="middle" font-family="sans-serif" font-size="10" fill="#000000" transform="rotate(270, 5, 50)">
axis
</text>
</svg>"##;
    let f = label_faults(svg);
    assert!(f
        .iter()
        .any(|x| x.contains("overlaps") && x.contains("tuned p")));
    assert!(f
        .iter()
        .any(|x| x.contains("const:2500") && x.contains("cut")));
    assert!(!f
        .iter()
        .any(|x| x.contains("apart") || x.contains("\"axis\"")));
    assert_eq!(f.len(), 2, "{f:?}");
}

/// A synthetic sweep of `n` points per axis in the shape of the real one: a summary
/// from a small real sweep, the rows made up (a missed-target corner, a smooth valley).
fn synthetic_sweep(
    kind: ControllerKind,
    axes: Vec<Vec<f64>>,
) -> (Grid, Vec<SweepRow>, SweepSummary) {
    let json = outputs()
        .iter()
        .find(|f| f.0 == "sweep-heatmap" && f.1 == "sweep.json")
        .map(|f| &f.2)
        .unwrap();
    let mut summary: SweepSummary = serde_json::from_slice(json).unwrap();
    let grid = Grid { kind, axes };
    let rows: Vec<SweepRow> = (0..grid.len())
        .map(|i| {
            let g = grid.point(i);
            let (kp, ki) = (g[0], g[1]);
            let missed = kp < 20.0 && ki < 5.0;
            let value =
                2.4 + ((kp - 90.0) / 100.0).powi(2) + ((ki.max(1e-3)).ln() - 3.6).powi(2) / 20.0;
            SweepRow {
                index: i,
                kp,
                ki: (grid.axes.len() > 1).then_some(ki),
                kd: None,
                end_reason: EndReason::FullCharge,
                reached_target: !missed,
                lockup_time_s: Some(0.5),
                event_time_s: value,
                slip_loss_j: 4e4,
                flywheel_energy_j: 5e5,
                energy_exchanged_j: 5e5,
                final_speed_kmh: 200.0,
                peak_speed_kmh: 300.0,
                peak_normal_force_n: Some(1e4),
                lockup_accel_step_m_s2: Some(1.0),
                value,
                violation: if missed { 1.0 } else { 0.0 },
                cost: if missed { 100.0 } else { value },
                worst_scenario: None,
                worst_scenario_factors: None,
                feasible_scenarios: None,
            }
        })
        .collect();
    summary.controller = kind.to_string();
    summary.points = rows.len();
    summary.best = SweepBest::of(&rows, true);
    summary.axes.truncate(grid.axes.len());
    for (a, v) in summary.axes.iter_mut().zip(&grid.axes) {
        a.n = v.len();
        a.from = v[0];
        a.to = v[v.len() - 1];
    }
    (grid, rows, summary)
}

fn axis(from: f64, to: f64, n: usize, log: bool) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let t = i as f64 / (n - 1) as f64;
            if log {
                from * (to / from).powf(t)
            } else {
                from + t * (to - from)
            }
        })
        .collect()
}

#[test]
fn a_million_point_sweep_draws_as_a_small_heatmap_with_its_best_point_marked() {
    // The grid of `sweep charge --controller pi --kp 10:200:1000 --ki 0.1:100:1000:log`.
    let (grid, rows, summary) = synthetic_sweep(
        ControllerKind::Pi,
        vec![axis(10.0, 200.0, 1000, false), axis(0.1, 100.0, 1000, true)],
    );
    let svg = sweep_svg(&grid, &rows, &summary).unwrap();
    assert!(svg.matches("<rect").count() <= HEATMAP_MAX_CELLS + 200);
    let best = summary.best.as_ref().unwrap();
    let v = best_label(&svg, "s");
    assert!(
        (v - best.value).abs() <= 5e-4 * best.value,
        "best {v} s for {}",
        best.value
    );
    assert!(
        svg.contains("grid points"),
        "the title says cells are blocks"
    );
    check_svg("1000 × 1000 sweep", svg.as_bytes());
    assert!(label_faults(&svg).is_empty(), "{:?}", label_faults(&svg));
}

#[test]
fn a_large_heatmap_from_the_library_stays_small() {
    let n = 1000;
    let z: Vec<Vec<Option<f64>>> = (0..n)
        .map(|iy| {
            (0..n)
                .map(|ix| ((ix + iy) % 7 != 0).then_some((ix * iy) as f64))
                .collect()
        })
        .collect();
    let h = Heatmap {
        title: "noise".into(),
        x_label: "x".into(),
        y_label: "y".into(),
        x_values: (0..n).map(|i| i as f64).collect(),
        y_values: (0..n).map(|i| i as f64).collect(),
        z,
        marks: vec![(500.0, 500.0, "centre".into())],
        z_label: "z".into(),
        aggregate: Aggregate::Mean,
        ..Heatmap::default()
    };
    check_svg("1000 × 1000 heatmap", h.to_svg().unwrap().as_bytes());
}

#[test]
fn a_hundred_thousand_point_line_sweep_stays_small() {
    // The grid of the README's `sweep charge --controller p --kp 5:200:100000` (merged).
    let (grid, rows, summary) =
        synthetic_sweep(ControllerKind::P, vec![axis(5.0, 200.0, 100_000, false)]);
    let svg = sweep_svg(&grid, &rows, &summary).unwrap();
    check_svg("100 000-point sweep", svg.as_bytes());
}

/// The significant digits of a number as written ("0.015" 2, "200" 1, "12895" 5).
fn significant_digits(text: &str) -> usize {
    let t = text.trim_start_matches('-');
    let (int, frac) = t.split_once('.').unwrap_or((t, ""));
    let digits = format!("{int}{frac}");
    let d = digits.trim_start_matches('0');
    let d = if frac.is_empty() {
        d.trim_end_matches('0')
    } else {
        d
    };
    d.len().max(1)
}

/// An element of an SVG: its name, its opening tag and, for a text, its content.
struct Element {
    name: String,
    tag: String,
    text: String,
}

fn elements(svg: &str) -> Vec<Element> {
    let mut out = Vec::new();
    let mut rest = svg;
    while let Some(i) = rest.find('<') {
        let after = &rest[i + 1..];
        let close = after.find('>').expect("a closed tag");
        let tag = &after[..close];
        rest = &after[close + 1..];
        if tag.starts_with('/') {
            continue;
        }
        let name = tag.split_whitespace().next().unwrap_or("").to_string();
        let text = if name == "text" {
            unescape(rest[..rest.find("</text>").unwrap()].trim())
        } else {
            String::new()
        };
        out.push(Element {
            name,
            tag: format!(" {tag}"),
            text,
        });
    }
    out
}

fn num_attr(e: &Element, name: &str) -> f64 {
    attr(&e.tag, name)
        .and_then(|v| v.parse().ok())
        .unwrap_or(f64::NAN)
}

/// A box (x0, y0, x1, y1), pixels.
type Area = (f64, f64, f64, f64);

fn inside(a: Area, p: (f64, f64)) -> bool {
    p.0 >= a.0 && p.0 <= a.2 && p.1 >= a.1 && p.1 <= a.3
}

/// Where an element is drawn: its first point.
fn anchor(e: &Element) -> (f64, f64) {
    match e.name.as_str() {
        "circle" => (num_attr(e, "cx"), num_attr(e, "cy")),
        "polyline" | "polygon" => {
            let pts = attr(&e.tag, "points").unwrap_or_default();
            let first = pts.split_whitespace().next().unwrap_or("nan,nan");
            let (x, y) = first.split_once(',').unwrap();
            (x.parse().unwrap(), y.parse().unwrap())
        }
        "line" => (num_attr(e, "x1"), num_attr(e, "y1")),
        _ => (num_attr(e, "x"), num_attr(e, "y")),
    }
}

/// The colour an element paints, as it shows over white (its opacity applied).
fn ink(e: &Element) -> Option<[f64; 3]> {
    let c = ["stroke", "fill"]
        .into_iter()
        .filter_map(|k| attr(&e.tag, k))
        .find(|v| v.starts_with('#'))?;
    let a = attr(&e.tag, "opacity").map_or(1.0, |v| v.parse().unwrap());
    let ch = |k: usize| u8::from_str_radix(&c[1 + 2 * k..3 + 2 * k], 16).unwrap() as f64;
    Some([0, 1, 2].map(|k| a * ch(k) + (1.0 - a) * 255.0))
}

/// A legend entry: its text and the colour of its swatch (None: no swatch).
type Entry = (String, Option<[f64; 3]>);

/// A line plot's legend: its box and its entries.
fn legend(els: &[Element]) -> Option<(Area, Vec<Entry>)> {
    let i = els.iter().position(|e| {
        e.name == "rect"
            && attr(&e.tag, "opacity").as_deref() == Some("0.9")
            && attr(&e.tag, "fill").as_deref() == Some("#FFFFFF")
    })?;
    let b = &els[i];
    let (x, y) = (num_attr(b, "x"), num_attr(b, "y"));
    let area = (x, y, x + num_attr(b, "width"), y + num_attr(b, "height"));
    let mut entries = Vec::new();
    let mut swatch = None;
    // After the box and its border: swatches, each entry's name after its swatch.
    for e in els[i + 2..].iter() {
        if !inside(area, anchor(e)) {
            break;
        }
        if e.name == "text" {
            entries.push((e.text.clone(), swatch.take()));
        } else if swatch.is_none() {
            swatch = ink(e);
        }
    }
    Some((area, entries))
}

/// The plotting area of a line plot: the span of its light grid lines.
fn plotting_area(els: &[Element]) -> Area {
    let mut a = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for e in els
        .iter()
        .filter(|e| e.name == "line" && attr(&e.tag, "stroke").as_deref() == Some("#EBEBEB"))
    {
        for (x, y) in [
            (num_attr(e, "x1"), num_attr(e, "y1")),
            (num_attr(e, "x2"), num_attr(e, "y2")),
        ] {
            a = (a.0.min(x), a.1.min(y), a.2.max(x), a.3.max(y));
        }
    }
    a
}

/// Pixels of `colour` (within 24 a channel) in `area`, outside `legend`.
fn pixels_of(pixmap: &tiny_skia::Pixmap, colour: [f64; 3], area: Area, legend: Area) -> usize {
    let w = pixmap.width() as usize;
    pixmap
        .pixels()
        .iter()
        .enumerate()
        .filter(|(i, p)| {
            let q = ((i % w) as f64, (i / w) as f64);
            let legend = (
                legend.0 - 3.0,
                legend.1 - 3.0,
                legend.2 + 3.0,
                legend.3 + 3.0,
            );
            let inner = (area.0 + 2.0, area.1 + 2.0, area.2 - 2.0, area.3 - 2.0);
            let c = [p.red(), p.green(), p.blue()];
            inside(inner, q)
                && !inside(legend, q)
                && (0..3).all(|k| (c[k] as f64 - colour[k]).abs() <= 24.0)
        })
        .count()
}

fn rendered(svg: &[u8]) -> tiny_skia::Pixmap {
    let tree = usvg::Tree::from_data(svg, options()).unwrap();
    let size = tree.size().to_int_size();
    let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height()).unwrap();
    resvg::render(&tree, tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap
}

/// The box of a marker element (a circle, or a small polygon or closed polyline).
fn marker_box(e: &Element) -> Option<Area> {
    if e.name == "circle" {
        let (x, y, r) = (num_attr(e, "cx"), num_attr(e, "cy"), num_attr(e, "r"));
        return Some((x - r, y - r, x + r, y + r));
    }
    if e.name != "polygon" && e.name != "polyline" {
        return None;
    }
    let pts: Vec<(f64, f64)> = attr(&e.tag, "points")?
        .split_whitespace()
        .map(|p| {
            let (x, y) = p.split_once(',').unwrap();
            (x.parse().unwrap(), y.parse().unwrap())
        })
        .collect();
    let closed = e.name == "polygon" || (pts.len() > 3 && pts.first() == pts.last());
    let xs = pts.iter().map(|p| p.0);
    let ys = pts.iter().map(|p| p.1);
    let b = (
        xs.clone().fold(f64::MAX, f64::min),
        ys.clone().fold(f64::MAX, f64::min),
        xs.fold(f64::MIN, f64::max),
        ys.fold(f64::MIN, f64::max),
    );
    // A marker's size (a dash of a dashed line may close on itself, but has no width).
    let (w, h) = (b.2 - b.0, b.3 - b.1);
    (closed && (5.0..=16.0).contains(&w) && (5.0..=16.0).contains(&h)).then_some(b)
}

/// What is hidden in a line plot: each legend entry with a swatch whose colour shows in
/// fewer than 25 pixels of the plotting area (a marker's worth), each entry with no
/// swatch that does not say it has no data, and each marker of which no pixel of its
/// colour shows (one marker under another).
fn hidden_series(svg: &[u8]) -> Vec<String> {
    let els = elements(std::str::from_utf8(svg).unwrap());
    let Some((box_, entries)) = legend(&els) else {
        return Vec::new();
    };
    let area = plotting_area(&els);
    let pixmap = rendered(svg);
    let mut faults: Vec<String> = entries
        .into_iter()
        .filter_map(|(name, colour)| match colour {
            None if name.ends_with("(no data)") => None,
            None => Some(format!("{name:?} has no swatch and does not say why")),
            Some(c) => {
                let n = pixels_of(&pixmap, c, area, box_);
                (n < 25).then(|| format!("{name:?} shows in {n} pixels"))
            }
        })
        .collect();
    let none = (0.0, 0.0, -1.0, -1.0);
    for e in &els {
        let (Some(b), Some(c)) = (marker_box(e), ink(e)) else {
            continue;
        };
        let centre = ((b.0 + b.2) / 2.0, (b.1 + b.3) / 2.0);
        if !inside(area, centre) || inside(box_, centre) {
            continue;
        }
        let around = (b.0 - 1.0, b.1 - 1.0, b.2 + 1.0, b.3 + 1.0);
        if pixels_of(&pixmap, c, around, none) == 0 {
            faults.push(format!("the marker at {centre:?} is hidden"));
        }
    }
    faults
}

#[test]
fn every_series_in_a_legend_and_every_marker_shows_in_its_plot() {
    // Single points, curves on one another (compare, closed-loop), points on one
    // another (pareto), a chattering PID: each named series has its colour in the
    // rendered plot, and each marker some of its own.
    let all: Vec<&Written> = svgs().collect();
    let faults: Vec<String> = std::thread::scope(|s| {
        let jobs: Vec<_> = all
            .chunks(all.len().div_ceil(2))
            .map(|chunk| {
                s.spawn(move || {
                    chunk
                        .iter()
                        .flat_map(|(tag, name, bytes)| {
                            hidden_series(bytes)
                                .into_iter()
                                .map(move |f| format!("{tag}/{name}: {f}"))
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        jobs.into_iter().flat_map(|j| j.join().unwrap()).collect()
    });
    assert!(faults.is_empty(), "{}", faults.join("\n"));
}

#[test]
fn the_visibility_check_finds_a_hidden_series() {
    // A plotting area (its grid), a red line under a wider green one, a blue marker
    // under a green one, and a legend naming red and green.
    let svg = r##"<svg width="300" height="200" viewBox="0 0 300 200" xmlns="http://www.w3.org/2000/svg">
<rect x="0" y="0" width="300" height="200" opacity="1" fill="#FFFFFF" stroke="none"/>
<line opacity="1" stroke="#EBEBEB" stroke-width="1" x1="10" y1="190" x2="10" y2="10"/>
<line opacity="1" stroke="#EBEBEB" stroke-width="1" x1="290" y1="190" x2="290" y2="10"/>
<polyline fill="none" opacity="1" stroke="#D62728" stroke-width="2" points="20,100 280,120 "/>
<polyline fill="none" opacity="1" stroke="#2CA02C" stroke-width="4" points="20,100 280,120 "/>
<circle cx="150" cy="60" r="4" opacity="1" fill="#1F77B4" stroke="none"/>
<circle cx="150" cy="60" r="4" opacity="1" fill="#2CA02C" stroke="none"/>
<rect x="200" y="150" width="80" height="35" opacity="0.9" fill="#FFFFFF" stroke="none"/>
<rect x="200" y="150" width="80" height="35" opacity="0.3" fill="none" stroke="#000000"/>
<polyline fill="none" opacity="1" stroke="#D62728" stroke-width="2" points="205,158 225,158 "/>
<text x="230" y="153" dy="0.76em" font-size="10" fill="#000000">
under
</text>
<polyline fill="none" opacity="1" stroke="#2CA02C" stroke-width="4" points="205,173 225,173 "/>
<text x="230" y="168" dy="0.76em" font-size="10" fill="#000000">
over
</text>
</svg>"##;
    let f = hidden_series(svg.as_bytes());
    assert_eq!(f.len(), 2, "{f:?}");
    assert!(f[0].contains("\"under\" shows in"), "{f:?}");
    assert!(f[1].contains("(150.0, 60.0) is hidden"), "{f:?}");
}

/// The numbers written in a heatmap: (x, y, text) of each text that is one.
fn numbers(els: &[Element]) -> Vec<(f64, f64, String)> {
    els.iter()
        .filter(|e| e.name == "text" && e.text.parse::<f64>().is_ok())
        .map(|e| (num_attr(e, "x"), num_attr(e, "y"), e.text.clone()))
        .collect()
}

#[test]
fn heatmap_ticks_are_round_and_the_top_of_the_scale_is_labelled() {
    let mut continuous = 0;
    for (tag, name, bytes) in svgs() {
        let svg = std::str::from_utf8(bytes).unwrap();
        if !svg.starts_with(r#"<svg width="900" height="620""#) {
            continue;
        }
        let els = elements(svg);
        let nums = numbers(&els);
        // The axes' ticks (the grids of COMMANDS start and end on round values).
        for (_, _, t) in nums.iter().filter(|n| n.0 < 790.0) {
            assert!(
                significant_digits(t) <= 2,
                "{tag}/{name}: tick {t} is not round"
            );
        }
        // The colour bar's: equal round steps, the top one at the top of the bar.
        let bar: Vec<&Element> = els
            .iter()
            .filter(|e| e.name == "rect" && num_attr(e, "x") == 800.0)
            .collect();
        if bar.is_empty() {
            continue;
        }
        continuous += 1;
        let mut ticks: Vec<(f64, f64)> = nums
            .iter()
            .filter(|n| n.0 > 816.0)
            .map(|n| (n.2.parse().unwrap(), n.1))
            .collect();
        ticks.sort_by(|a, b| a.0.total_cmp(&b.0));
        assert!(ticks.len() >= 3, "{tag}/{name}: colour bar ticks {ticks:?}");
        let step = ticks[1].0 - ticks[0].0;
        let mantissa = step / 10f64.powf(step.log10().floor());
        assert!(
            [1.0, 2.0, 5.0].iter().any(|m| (mantissa - m).abs() < 1e-6),
            "{tag}/{name}: colour bar step {step}"
        );
        for w in ticks.windows(2) {
            assert!(
                ((w[1].0 - w[0].0) - step).abs() < 1e-6 * step,
                "{tag}/{name}: {ticks:?}"
            );
        }
        let bar_top = bar
            .iter()
            .map(|e| num_attr(e, "y"))
            .fold(f64::MAX, f64::min);
        let top = ticks.last().unwrap();
        let fs = 12.0 / 1.24;
        // Text drawn from its top: its middle half a font below.
        assert!(
            ((top.1 + fs / 2.0) - bar_top).abs() <= 3.0,
            "{tag}/{name}: top tick {} at y {} and the bar's top at {bar_top}",
            top.0,
            top.1
        );
    }
    assert!(
        continuous >= 3,
        "only {continuous} heatmaps with a colour bar"
    );
}

#[test]
fn the_robust_sweep_heatmap_says_worst_case_and_the_best_has_a_unit() {
    let (_, _, svg) = svgs()
        .find(|f| f.0 == "sweep-robust")
        .expect("the robust sweep's SVG");
    let (_, boxes) = text_boxes(std::str::from_utf8(svg).unwrap());
    assert!(
        boxes[0].text.contains("worst case"),
        "title {:?}",
        boxes[0].text
    );
    best_label(std::str::from_utf8(svg).unwrap(), "kJ");
}

/// The value of a heatmap's "best VALUE UNIT" label, checked to have its unit and at
/// most four significant digits.
fn best_label(svg: &str, unit: &str) -> f64 {
    let (_, boxes) = text_boxes(svg);
    let label = boxes
        .iter()
        .find_map(|b| b.text.strip_prefix("best "))
        .expect("the best point is labelled");
    let value = label
        .strip_suffix(&format!(" {unit}"))
        .unwrap_or_else(|| panic!("best {label}: not in {unit}"));
    assert!(
        significant_digits(value) <= 4,
        "best {label}: too many digits"
    );
    value.parse().unwrap()
}

#[test]
fn compute_times_are_on_a_log_axis_in_time_units_with_their_references_apart() {
    let (_, _, svg) = svgs()
        .find(|f| f.0 == "closed-loop" && f.1 == "compute_time.svg")
        .expect("compute_time.svg");
    let svg = std::str::from_utf8(svg).unwrap();
    let els = elements(svg);
    let texts: Vec<&str> = els.iter().map(|e| e.text.as_str()).collect();
    for t in ["1 ns", "1 µs", "1 ms", "100 ms"] {
        assert!(texts.contains(&t), "no tick {t}: {texts:?}");
    }
    let area = plotting_area(&els);
    let below: Vec<&Element> = els
        .iter()
        .filter(|e| {
            e.name == "text" && num_attr(e, "y") > area.3 && num_attr(e, "y") < area.3 + 30.0
        })
        .collect();
    assert!(
        below.iter().all(|e| e.text.parse::<f64>().is_err()),
        "a raw number under the x axis: {:?}",
        below.iter().map(|e| &e.text).collect::<Vec<_>>()
    );
    // The reference lines (dashed grey, vertical) and their labels: no label crosses one.
    let mut xs: Vec<f64> = els
        .iter()
        .filter(|e| e.name == "polyline" && attr(&e.tag, "opacity").as_deref() == Some("0.6"))
        .map(|e| anchor(e).0)
        .collect();
    xs.dedup();
    assert_eq!(xs.len(), 2, "two reference lines: {xs:?}");
    let (_, boxes) = text_boxes(svg);
    for b in boxes
        .iter()
        .filter(|b| b.text.starts_with("sample period") || b.text.starts_with("T/2"))
    {
        for x in &xs {
            assert!(
                !(b.x0 < *x && *x < b.x1),
                "{:?} crosses the line at x = {x}",
                b.text
            );
        }
    }
}

#[test]
fn design_axes_are_named_by_quantity_and_unit() {
    let mut labels = Vec::new();
    for (tag, name, bytes) in svgs().filter(|f| f.0.starts_with("design")) {
        let (_, boxes) = text_boxes(std::str::from_utf8(bytes).unwrap());
        for b in &boxes {
            assert!(!b.text.contains("params."), "{tag}/{name}: {:?}", b.text);
            labels.push(b.text.clone());
        }
    }
    for l in ["F_N,max [kN]", "J_f [kg m²]", "mu_d [-]"] {
        assert!(labels.iter().any(|t| t == l), "no axis {l}");
    }
}

// The lap's plots (kers_opt::report::lap_plots): written, valid, labelled, every series
// showing, on synthetic results with a KERS at work (the engine's placeholder runs none),
// on the real geometry of every built-in track, and with strategies missing.

const LAP_PLOTS: [&str; 5] = [
    "speed.svg",
    "kers.svg",
    "track.svg",
    "gain.svg",
    "curvature.svg",
];

/// The lap of `strategies` on the built-in `track` as the library runs it.
fn real_lap(track: &str, strategies: &[Strategy]) -> LapResult {
    let t = Track::built_in(track, 15.0)
        .expect("built in")
        .expect("loads");
    let params = kers_opt::model::params::Params::default_preset();
    let p = LapProblem::new("lap", &params, Some(60e3), LapSettings::default(), t).unwrap();
    kers_opt::lap::run(&p, strategies, &Silent).expect("the lap runs")
}

/// The gain a synthetic strategy is given, s, and the power it deploys, W.
fn made_up(s: Strategy) -> (f64, f64) {
    match s {
        Strategy::None => (0.0, 0.0),
        Strategy::Fcfb => (0.18, 60e3),
        Strategy::Lbp => (0.22, 60e3),
        Strategy::Ls => (0.15, 40e3),
        Strategy::Optimal => (0.31, 40e3),
        Strategy::Ideal => (0.37, 60e3),
    }
}

/// A run of `s` made up on the lap without the KERS: -60 kW in every braking zone until
/// 500 kJ are stored, the strategy's power in the acceleration zones entered above
/// 100 km/h until 400 kJ are out, the stored energy from 300 kJ on, the car 2 m/s faster
/// while it deploys, the gain and lap time set.
fn synthetic_run(reference: &StrategyRun, s: Strategy) -> StrategyRun {
    let (gain, deploy_w) = made_up(s);
    let mut run = reference.clone();
    run.strategy = s;
    if s == Strategy::None {
        return run;
    }
    let zones = reference.zones.clone();
    let t = &mut run.trace;
    let (mut stored, mut deployed, mut harvested) = (300e3f64, 0.0, 0.0);
    for i in 0..t.s_m.len() {
        let zone = zones
            .iter()
            .find(|z| t.s_m[i] >= z.s_from_m && t.s_m[i] <= z.s_to_m);
        let ds = t.s_m.get(i + 1).map_or(5.0, |n| n - t.s_m[i]);
        let dt = ds / t.v_m_s[i];
        let p = match zone {
            Some(z) if z.kind == ZoneKind::Braking && stored < 500e3 => -60e3,
            Some(z) if z.entry_speed_m_s > 100.0 / 3.6 && deployed < 400e3 => deploy_w,
            _ => 0.0,
        };
        t.stored_j[i] = stored;
        t.kers_power_w[i] = p;
        if p > 0.0 {
            t.v_m_s[i] += 2.0;
            deployed += p * dt;
        } else {
            harvested -= p * dt;
        }
        stored = (stored - p * dt).clamp(100e3, 500e3);
    }
    run.harvested_j = harvested;
    run.deployed_j = deployed;
    run.slip_loss_j = 0.1 * harvested;
    run.stored_start_j = 300e3;
    run.stored_end_j = stored;
    run.gain_s = gain;
    run.lap_time_s = reference.lap_time_s - gain;
    run
}

/// The lap of `strategies` on `track` with the KERS made up.
fn synthetic_lap(track: &str, strategies: &[Strategy]) -> LapResult {
    let mut r = real_lap(track, &[Strategy::None]);
    let reference = r.runs[0].clone();
    r.runs = strategies
        .iter()
        .map(|s| synthetic_run(&reference, *s))
        .collect();
    let baseline = [Strategy::Fcfb, Strategy::Lbp, Strategy::Ls]
        .into_iter()
        .filter(|s| strategies.contains(s))
        .max_by(|a, b| made_up(*a).0.total_cmp(&made_up(*b).0));
    r.best_baseline = baseline;
    let has = |s| strategies.contains(&s);
    r.optimal_over_best_baseline_s = baseline
        .filter(|_| has(Strategy::Optimal))
        .map(|b| made_up(Strategy::Optimal).0 - made_up(b).0);
    r.optimal_gap_to_ideal_s = (has(Strategy::Optimal) && has(Strategy::Ideal))
        .then(|| made_up(Strategy::Ideal).0 - made_up(Strategy::Optimal).0);
    r
}

/// The lap plots of `r` as (name, SVG text).
fn lap_plots(r: &LapResult) -> Vec<(&'static str, String)> {
    let svgs = lap_svgs(r).expect("the lap plots draw");
    let names: Vec<&str> = svgs.iter().map(|s| s.0).collect();
    assert_eq!(names, LAP_PLOTS);
    svgs
}

/// The texts of an SVG.
fn texts(svg: &str) -> Vec<String> {
    text_boxes(svg).1.into_iter().map(|b| b.text).collect()
}

fn has_text(svg: &str, name: &str, wanted: &str) {
    let t = texts(svg);
    assert!(
        t.iter().any(|x| x.contains(wanted)),
        "{name}: no text with {wanted:?} in {t:?}"
    );
}

#[test]
fn the_lap_plots_are_written_whole_and_valid() {
    let r = synthetic_lap("monza", &Strategy::ALL);
    let dir = common::temp_dir("lap-plots");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("lap.json"), "{}").unwrap();
    let files = write_lap_plots(&dir, &r).expect("the plots are written");
    let names: Vec<String> = files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().to_string())
        .collect();
    assert_eq!(names, LAP_PLOTS);
    let mut there: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    there.sort();
    let mut expected: Vec<String> = LAP_PLOTS.iter().map(|s| s.to_string()).collect();
    expected.push("lap.json".into());
    expected.sort();
    assert_eq!(
        there, expected,
        "the five plots, the folder's other files kept"
    );
    for f in &files {
        let svg = std::fs::read(f).unwrap();
        check_svg(&f.display().to_string(), &svg);
        let svg = String::from_utf8(svg).unwrap();
        assert!(
            svg.starts_with(r#"<svg width="900""#),
            "{}: not 900 px wide",
            f.display()
        );
        assert!(
            label_faults(&svg).is_empty(),
            "{}: {:?}",
            f.display(),
            label_faults(&svg)
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_lap_plots_name_the_track_the_mode_the_strategies_and_the_units() {
    let mut r = synthetic_lap("monza", &Strategy::ALL);
    r.mode = Mode::Qualifying;
    r.track.curvature_window_m = 7.5;
    let svgs = lap_plots(&r);
    for (name, svg) in &svgs {
        let title = &text_boxes(svg).1[0].text;
        assert!(
            title.starts_with("Monza, qualifying: "),
            "{name}: title {title:?}"
        );
    }
    let text: Vec<&str> = svgs.iter().map(|s| s.1.as_str()).collect();
    let [speed, kers, track, gain, curvature] = text[..] else {
        unreachable!("five plots")
    };
    for run in &r.runs {
        let entry = match run.strategy {
            Strategy::None => "none (no KERS): 1:".to_string(),
            s => format!("{}: 1:", s.name()),
        };
        has_text(speed, "speed.svg", &entry);
    }
    has_text(speed, "speed.svg", "0.310 s faster");
    for t in [
        "speed [km/h]",
        "Δv to no KERS [km/h]",
        "time gained [s]",
        "distance from the line [km]",
    ] {
        has_text(speed, "speed.svg", t);
    }
    // kers.svg: optimal against the best baseline (lbp here), the cap drawn both ways.
    for t in [
        "optimal: harvested",
        "lbp: harvested",
        "+60 kW, the rules' cap",
        "−60 kW, the rules' cap",
        "KERS power [kW]",
        "stored energy [kJ]",
        "400 kJ released per lap",
    ] {
        has_text(kers, "kers.svg", t);
    }
    assert!(
        !texts(kers).iter().any(|t| t.starts_with("fcfb")),
        "fcfb is not the best baseline"
    );
    for t in [
        "harvest over 40 kW",
        "harvest up to 20 kW",
        "idle",
        "deploy 20–40 kW",
        "start/finish",
        "1 km",
        "5 km",
        "x [m]",
        "y [m]",
        "KERS power of optimal",
    ] {
        has_text(track, "track.svg", t);
    }
    // gain.svg: each gain printed on its bar, ideal as the bound.
    for run in r.runs.iter().filter(|x| x.strategy != Strategy::None) {
        has_text(gain, "gain.svg", &format!("{:.3} s", run.gain_s));
    }
    for t in [
        "ideal (the bound)",
        "lap-time gain over no KERS [s]",
        "optimal over the best baseline (lbp): 0.090 s",
        "gap to the ideal bound: 0.060 s",
    ] {
        has_text(gain, "gain.svg", t);
    }
    has_text(curvature, "curvature.svg", "moving average over 7.5 m");
    has_text(curvature, "curvature.svg", "[1/m]");
}

#[test]
fn every_series_of_the_lap_plots_shows() {
    let r = synthetic_lap("silverstone", &Strategy::ALL);
    for (name, svg) in lap_plots(&r)
        .iter()
        .filter(|s| s.0 != "track.svg" && s.0 != "gain.svg")
    {
        let f = hidden_series(svg.as_bytes());
        assert!(f.is_empty(), "{name}: {f:?}");
    }
}

/// The stroke colours of an SVG's lines.
fn strokes(svg: &str) -> HashSet<String> {
    elements(svg)
        .iter()
        .filter(|e| e.name == "polyline")
        .filter_map(|e| attr(&e.tag, "stroke"))
        .collect()
}

#[test]
fn the_track_map_is_coloured_by_the_kers_power() {
    // Harvest (darkest blue, 60 kW), deploy (middle orange, 40 kW) and idle grey where the
    // KERS works; only grey where it does not.
    let (harvest, deploy, idle) = ("#084594", "#F16913", "#AFAFAF");
    let with = strokes(&lap_plots(&synthetic_lap("monza", &Strategy::ALL))[2].1);
    for c in [harvest, deploy, idle] {
        assert!(with.contains(c), "no {c} line in {with:?}");
    }
    let without = strokes(&lap_plots(&real_lap("monza", &[Strategy::None]))[2].1);
    assert!(without.contains(idle));
    assert!(
        !without.contains(harvest) && !without.contains(deploy),
        "{without:?}"
    );
}

#[test]
fn a_lap_with_one_strategy_or_none_still_plots() {
    for only in [
        &[Strategy::Optimal][..],
        &[Strategy::Lbp],
        &[Strategy::None],
        &[],
    ] {
        let r = synthetic_lap("budapest", only);
        let svgs = lap_plots(&r);
        for (name, svg) in &svgs {
            check_svg(&format!("{only:?} {name}"), svg.as_bytes());
            assert!(
                label_faults(svg).is_empty(),
                "{only:?} {name}: {:?}",
                label_faults(svg)
            );
        }
        let speed = &svgs[0].1;
        if !only.contains(&Strategy::None) {
            has_text(
                speed,
                "speed.svg",
                "did not run: no difference to it is drawn",
            );
        }
        if only.is_empty() || only == [Strategy::None] {
            has_text(&svgs[3].1, "gain.svg", "no strategy with a KERS ran");
        } else {
            has_text(
                &svgs[1].1,
                "kers.svg",
                &format!("{}: harvested", only[0].name()),
            );
        }
    }
}

#[test]
fn the_lap_plots_of_every_built_in_track_are_clean() {
    // The engine's own result on each race line (Suzuka crosses itself).
    for (track, _) in kers_opt::lap::track::BUILT_IN {
        for (name, svg) in lap_plots(&crate::common::built_in_lap(track)) {
            check_svg(&format!("{track}/{name}"), svg.as_bytes());
            assert!(
                label_faults(&svg).is_empty(),
                "{track}/{name}: {:?}",
                label_faults(&svg)
            );
        }
    }
}

#[test]
fn a_lap_of_twenty_thousand_points_plots_small() {
    // An ellipse of 2000 m by 400 m (80 m radius at its ends: braking zones), 0.3 m
    // between points: the lines are thinned, every SVG stays under 2 MB.
    let n = 20_000;
    let (x, y) = (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            (2000.0 * a.cos(), 400.0 * a.sin())
        })
        .unzip();
    let track = Track::new("ellipse", "", x, y, 15.0).expect("an ellipse is a track");
    let params = kers_opt::model::params::Params::default_preset();
    // A qualifying lap of the cheap strategies: the plots' size, not the optimum, is tested.
    let settings = LapSettings {
        mode: kers_opt::lap::Mode::Qualifying,
        ..LapSettings::default()
    };
    let p = LapProblem::new("lap", &params, Some(60e3), settings, track).unwrap();
    let r = kers_opt::lap::run(&p, &[Strategy::None, Strategy::Fcfb], &Silent).unwrap();
    assert!(r.runs[0].zones.iter().any(|z| z.kind == ZoneKind::Braking));
    for (name, svg) in lap_plots(&r) {
        check_svg(name, svg.as_bytes());
        assert!(
            label_faults(&svg).is_empty(),
            "{name}: {:?}",
            label_faults(&svg)
        );
    }
}
