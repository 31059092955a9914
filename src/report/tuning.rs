//! Output of `tune` and `sweep`: JSON, CSV and the sweep's SVG (a line in one gain, a
//! heatmap in two), with the best point and the report's p:50 marked.

use std::path::PathBuf;

use serde::Serialize;

use crate::error::KersError;
use crate::report::plot::{Heatmap, LinePlot, Series};
use crate::report::OutDir;
use crate::tune::cost::Evaluation;
use crate::tune::job::TuneReport;
use crate::tune::sweep::{Grid, Shard, SweepRow};

/// Writes `tune.json` (and `robust.csv` for a robust run).
pub fn write_tune(out: &OutDir, r: &TuneReport) -> Result<Vec<PathBuf>, KersError> {
    // The CSV first: if it fails, nothing is written.
    let robust = match &r.robust_report {
        Some(rr) => {
            let rows: Vec<RobustCsvRow> = rr
                .scenarios
                .iter()
                .map(|s| RobustCsvRow {
                    friction_factor: s.scenario.friction_factor,
                    mass_factor: s.scenario.mass_factor,
                    speed_factor: s.scenario.speed_factor,
                    nominal_tuning_cost: s.nominal_tuning_cost,
                    robust_tuning_cost: s.robust_tuning_cost,
                })
                .collect();
            Some(crate::report::to_csv(&rows)?)
        }
        None => None,
    };
    let mut files = Vec::new();
    if let Some(bytes) = robust {
        files.push(out.write("robust.csv", &bytes)?);
    }
    files.push(out.write_json("tune.json", r)?);
    Ok(files)
}

/// One robust scenario as a CSV row.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
struct RobustCsvRow {
    friction_factor: f64,
    mass_factor: f64,
    speed_factor: f64,
    nominal_tuning_cost: f64,
    robust_tuning_cost: f64,
}

/// The one-line answer: "tuned pi: 1.31 s, optimum 1.12 s, +17 %".
pub fn tune_line(r: &TuneReport) -> String {
    let mut s = format!(
        "tuned {} ({}, {}): {} {:.6} {} (start {:.6}) with {}",
        r.controller,
        r.method,
        r.metric,
        if r.robust { "worst case" } else { "cost" },
        r.cost,
        r.unit,
        r.start_cost,
        r.gains
    );
    match (r.optimum_cost, r.gap_to_optimum_rel) {
        (Some(o), Some(g)) => s.push_str(&format!(
            "; nominal {:.6} {}, optimum {:.6} {}, {:+.2} %",
            r.evaluation.cost,
            r.unit,
            o,
            r.unit,
            100.0 * g
        )),
        _ => s.push_str("; no optimum to compare with"),
    }
    s
}

/// What `sweep --json` prints and `sweep.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepSummary {
    pub problem: String,
    pub controller: &'static str,
    pub metric: &'static str,
    pub unit: &'static str,
    pub sense: &'static str,
    pub cft_index: usize,
    pub gear: usize,
    pub axes: Vec<AxisSummary>,
    pub points: usize,
    pub shard: Option<Shard>,
    pub best: Option<SweepBest>,
    /// The problem's baseline controller (the report's p:50) on the same cost.
    pub baseline: BaselinePoint,
    pub timing: SweepTiming,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AxisSummary {
    pub gain: &'static str,
    pub from: f64,
    pub to: f64,
    pub n: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepBest {
    pub index: usize,
    pub gains: crate::tune::gains::Gains,
    pub value: f64,
    pub cost: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BaselinePoint {
    pub controller: String,
    pub value: f64,
    pub cost: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepTiming {
    pub wall_time_s: f64,
    pub threads: usize,
    pub simulations_per_s: f64,
}

pub const GAIN_NAMES: [&str; 3] = ["kp", "ki", "kd"];

/// Writes `sweep.csv`, `sweep.json` and `sweep.svg`.
pub fn write_sweep(
    out: &OutDir,
    grid: &Grid,
    rows: &[SweepRow],
    summary: &SweepSummary,
    baseline: (&[f64], &Evaluation),
) -> Result<Vec<PathBuf>, KersError> {
    let mut files = vec![
        out.write_csv("sweep.csv", rows)?,
        out.write_json("sweep.json", summary)?,
    ];
    if summary.shard.is_none() {
        let svg = sweep_plot(grid, rows, summary, baseline)?;
        files.push(out.write("sweep.svg", svg.as_bytes())?);
    }
    Ok(files)
}

fn shown(r: &SweepRow) -> Option<f64> {
    (r.violation == 0.0).then_some(r.value)
}

fn sweep_plot(
    grid: &Grid,
    rows: &[SweepRow],
    s: &SweepSummary,
    (bg, _be): (&[f64], &Evaluation),
) -> Result<String, KersError> {
    let varying = grid.varying();
    let label = |k: usize| match k {
        0 => "K_p [N s/rad]",
        1 => "K_i [N/rad]",
        _ => "K_d [N s²/rad]",
    };
    let title = format!(
        "{} sweep of {} ({}), cft {}",
        s.controller, s.metric, s.problem, s.cft_index
    );
    let z_label = format!("{} [{}]", s.metric, s.unit);
    if varying.len() >= 2 {
        let (kx, ky) = (varying[0], varying[1]);
        let (xs, ys) = (&grid.axes[kx], &grid.axes[ky]);
        // Best over the other gains at each (x, y) cell.
        let mut z = vec![vec![None::<f64>; xs.len()]; ys.len()];
        for r in rows {
            let g = r.gains();
            let ix = xs.iter().position(|&v| v == g[kx]).unwrap_or(0);
            let iy = ys.iter().position(|&v| v == g[ky]).unwrap_or(0);
            if let Some(v) = shown(r) {
                let better = |old: f64| {
                    if s.sense == "minimise" {
                        v < old
                    } else {
                        v > old
                    }
                };
                if z[iy][ix].is_none_or(better) {
                    z[iy][ix] = Some(v);
                }
            }
        }
        let mut marks = Vec::new();
        if let Some(b) = &s.best {
            let g = b.gains.to_vec();
            marks.push((g[kx], g[ky], format!("best {:.4}", b.value)));
        }
        marks.push((
            bg[kx],
            *bg.get(ky).unwrap_or(&0.0),
            s.baseline.controller.clone(),
        ));
        return Heatmap {
            title,
            x_label: label(kx).into(),
            y_label: label(ky).into(),
            x_values: xs.clone(),
            y_values: ys.clone(),
            z,
            marks,
            z_label: format!("{z_label} (grey: constraint or target missed)"),
        }
        .to_svg();
    }
    let k = varying.first().copied().unwrap_or(0);
    let mut plot = LinePlot::new(&title, label(k), &z_label);
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .filter_map(|r| shown(r).map(|v| (r.gains()[k], v)))
        .collect();
    let missed: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.violation > 0.0)
        .map(|r| (r.gains()[k], r.value))
        .collect();
    plot.series
        .push(Series::line(format!("{} (target met)", s.metric), pts, 0));
    if !missed.is_empty() {
        plot.series
            .push(Series::line("target or constraint missed", missed, 7).markers());
    }
    if let Some(b) = &s.best {
        plot.series.push(
            Series::line(
                format!("best {}", b.gains),
                vec![(b.gains.to_vec()[k], b.value)],
                1,
            )
            .markers(),
        );
    }
    plot.series.push(
        Series::line(
            s.baseline.controller.clone(),
            vec![(bg[k], s.baseline.value)],
            2,
        )
        .markers(),
    );
    plot.to_svg()
}
