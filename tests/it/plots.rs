//! The plots: every SVG that every command writes parses, renders (resvg, pure Rust)
//! and stays under 2 MB, large sweeps included; on the pareto and compare plots no two
//! text labels overlap and none is cut at the canvas edge, by text boxes estimated from
//! the SVG (0.6 em a character, 1 em high, at the text's anchor and rotation).

use crate::common;

use std::sync::OnceLock;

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
                peak_normal_force_n: 1e4,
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
    assert!(
        svg.contains(&format!("best {:.4}", best.value)),
        "the best point is labelled"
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
