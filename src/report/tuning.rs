//! Output of `tune` and `sweep`: JSON, CSV and the sweep's SVG (a line in one gain, a
//! heatmap in two), with the best point and the report's p:50 marked.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::error::{InputError, KersError};
use crate::problem::{Provenance, Sense};
use crate::report::plot::{Aggregate, Heatmap, LinePlot, Series};
use crate::report::OutDir;
use crate::sim::controller::Controller;
use crate::tune::gains::{ControllerKind, Gains};
use crate::tune::job::TuneReport;
use crate::tune::sweep::{best, Grid, Shard, SweepRow};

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
                    nominal_tuning_feasible: s.nominal_tuning_feasible,
                    robust_tuning_feasible: s.robust_tuning_feasible,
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
    nominal_tuning_feasible: bool,
    robust_tuning_feasible: bool,
}

/// The answer: "tuned pi: 1.31 s, optimum 1.12 s, +17 %", then what to know about it
/// (missed constraints, gains on a bound, flat optima), a line each.
pub fn tune_line(r: &TuneReport) -> String {
    let mut s = format!(
        "tuned {} ({}, {}): {} {} {} with {}",
        r.controller,
        r.method,
        r.metric,
        if r.robust {
            "worst-case objective"
        } else {
            "objective"
        },
        r.objective
            .map_or("– (the target is not reached)".into(), |v| format!(
                "{v:.6}"
            )),
        r.unit,
        r.run.gains
    );
    if r.feasible {
        match (r.optimum_cost, r.gap_to_optimum_rel) {
            (Some(o), Some(g)) => s.push_str(&format!(
                "; nominal {:.6} {}, optimum {:.6} {}, {:+.2} %",
                r.evaluation.value,
                r.unit,
                o,
                r.unit,
                100.0 * g
            )),
            _ => s.push_str("; no optimum to compare with"),
        }
    } else {
        s.push_str(&format!(
            " (infeasible: + a penalty of {:.6} in the tuner's cost)\nmissed: {}",
            r.penalty,
            r.constraints.summary()
        ));
        if let Some(d) = &r.diagnosis {
            s.push_str(&format!("\nwhy: {d}"));
        }
    }
    for b in &r.run.at_bounds {
        s.push_str(&format!(
            "\nnote: {} = {:.4} is on the {} bound {} of the search: the best may lie beyond it \
             (widen it with --bounds {}=LO:HI)",
            b.gain, b.value, b.side, b.bound, b.gain
        ));
    }
    let flat: Vec<String> = r
        .run
        .flat_ranges
        .iter()
        .map(|f| format!("{} {:.4}..{:.4}", f.gain, f.from, f.to))
        .collect();
    if !flat.is_empty() && r.feasible {
        s.push_str(&format!(
            "\nwithin 0.1 % of the best (one gain at a time): {}",
            flat.join(", ")
        ));
    }
    s
}

/// What `sweep --json` prints and `sweep.json` holds (read back by `merge`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepSummary {
    pub problem: String,
    /// The `--set` overrides and the content hash of the problem swept.
    pub provenance: Provenance,
    pub controller: String,
    pub metric: String,
    pub unit: String,
    pub sense: Sense,
    pub cft_index: usize,
    pub gear: usize,
    pub axes: Vec<AxisSummary>,
    pub points: usize,
    pub shard: Option<Shard>,
    /// Robust sweep: the scenario set, as (friction, mass, initial-speed) factors; each
    /// point is scored by its worst case over it. Empty for a nominal sweep.
    pub robust_set: Vec<[f64; 3]>,
    pub best: Option<SweepBest>,
    /// The problem's baseline controller (the report's p:50) on the same cost.
    pub baseline: BaselinePoint,
    pub timing: SweepTiming,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisSummary {
    pub gain: String,
    pub from: f64,
    pub to: f64,
    pub n: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepBest {
    pub index: usize,
    pub gains: Gains,
    pub value: f64,
    pub cost: f64,
}

impl SweepBest {
    /// The best row of `rows` in the metric's sense.
    pub fn of(rows: &[SweepRow], minimise: bool) -> Option<SweepBest> {
        best(rows, minimise).map(|b| SweepBest {
            index: b.index,
            gains: Gains {
                kp: b.kp,
                ki: b.ki,
                kd: b.kd,
            },
            value: b.value,
            cost: b.cost,
        })
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaselinePoint {
    pub controller: String,
    pub value: f64,
    pub cost: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepTiming {
    pub wall_time_s: f64,
    pub threads: usize,
    pub simulations_per_s: f64,
}

pub use crate::tune::gains::GAIN_NAMES;

impl SweepSummary {
    /// The summary of the whole sweep from the summaries of its shards and the merged
    /// rows: the shards must come from one sweep (same problem, controller, cost, ratio,
    /// grid and baseline). The wall time is the sum over the shards.
    pub fn merged(parts: &[SweepSummary], rows: &[SweepRow]) -> Result<SweepSummary, InputError> {
        let first = parts
            .first()
            .ok_or_else(|| InputError::new("SHARD", "none", "one or more shard folders"))?;
        let key = |s: &SweepSummary| {
            (
                s.problem.clone(),
                s.controller.clone(),
                s.metric.clone(),
                s.cft_index,
                s.gear,
                s.axes.clone(),
                s.baseline.clone(),
                s.robust_set.clone(),
                s.provenance.clone(),
            )
        };
        if let Some(odd) = parts.iter().find(|s| key(s) != key(first)) {
            return Err(InputError::new(
                "SHARD",
                format!("{} ({}, {})", odd.problem, odd.controller, odd.metric),
                format!(
                    "shards of one sweep: same problem, controller, metric, ratio, grid and robust set as the first ({}, {}, {})",
                    first.problem, first.controller, first.metric
                ),
            ));
        }
        let expected: usize = first.axes.iter().map(|a| a.n).product();
        if rows.len() != expected {
            return Err(InputError::new(
                "SHARD",
                format!("{} points", rows.len()),
                format!(
                    "all shards of the grid ({expected} points; {} are missing)",
                    expected.saturating_sub(rows.len())
                ),
            ));
        }
        Ok(SweepSummary {
            points: rows.len(),
            shard: None,
            best: SweepBest::of(rows, first.sense.minimises()),
            timing: SweepTiming {
                wall_time_s: parts.iter().map(|s| s.timing.wall_time_s).sum(),
                ..first.timing.clone()
            },
            ..first.clone()
        })
    }

    /// The grid the rows were computed on (each axis's values in grid order).
    pub fn grid(&self, rows: &[SweepRow]) -> Result<Grid, InputError> {
        let kind: ControllerKind = self.controller.parse()?;
        let mut axes: Vec<Vec<f64>> = vec![Vec::new(); self.axes.len()];
        let mut stride = 1;
        for (k, a) in self.axes.iter().enumerate().rev() {
            axes[k] = (0..a.n)
                .map(|i| rows.get(i * stride).map_or(f64::NAN, |r| r.gains()[k]))
                .collect();
            stride *= a.n;
        }
        Ok(Grid { kind, axes })
    }
}

/// Writes `sweep.csv`, `sweep.json` and `sweep.svg` (not for a shard).
pub fn write_sweep(
    out: &OutDir,
    grid: &Grid,
    rows: &[SweepRow],
    summary: &SweepSummary,
) -> Result<Vec<PathBuf>, KersError> {
    let svg = match summary.shard {
        None => Some(sweep_svg(grid, rows, summary)?),
        Some(_) => None,
    };
    let mut files = vec![
        out.write_csv("sweep.csv", rows)?,
        out.write_json("sweep.json", summary)?,
    ];
    if let Some(svg) = svg {
        files.push(out.write("sweep.svg", svg.as_bytes())?);
    }
    Ok(files)
}

/// K_p, K_i, K_d of a PID-family baseline (NaN for others: not placed on the plot).
fn baseline_gains(spec: &str) -> [f64; 3] {
    match spec.parse::<Controller>() {
        Ok(Controller::Pid(p)) => [p.kp, p.ki, p.kd],
        _ => [f64::NAN; 3],
    }
}

fn shown(r: &SweepRow) -> Option<f64> {
    (r.violation == 0.0).then_some(r.value)
}

fn short_name(k: usize) -> &'static str {
    ["K_p", "K_i", "K_d"][k.min(2)]
}

/// The sweep's SVG: a heatmap over the first two gains that vary (the best over any
/// third at each cell; a large grid drawn in blocks, each its best point), or a line
/// over the one gain that varies; the best point and the problem's baseline marked.
pub fn sweep_svg(grid: &Grid, rows: &[SweepRow], s: &SweepSummary) -> Result<String, KersError> {
    let bg = baseline_gains(&s.baseline.controller);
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
        // Best over the other gains at each (x, y) cell; a row's grid indices from its
        // index (K_p outermost, the last gain fastest).
        let mut stride = vec![1usize; grid.axes.len()];
        for k in (0..grid.axes.len().saturating_sub(1)).rev() {
            stride[k] = stride[k + 1] * grid.axes[k + 1].len();
        }
        let at = |r: &SweepRow, k: usize| (r.index / stride[k]) % grid.axes[k].len();
        let mut z = vec![vec![None::<f64>; xs.len()]; ys.len()];
        for r in rows {
            let (ix, iy) = (at(r, kx), at(r, ky));
            if let Some(v) = shown(r) {
                let better = |old: f64| {
                    if s.sense.minimises() {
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
        // The baseline, said to lie off the grid where it does (p:50 has K_i = 0).
        let mut name = s.baseline.controller.clone();
        let off: Vec<String> = [kx, ky]
            .into_iter()
            .filter(|&k| {
                let a = &grid.axes[k];
                let (lo, hi) = (a[0].min(a[a.len() - 1]), a[0].max(a[a.len() - 1]));
                !(bg[k] >= lo && bg[k] <= hi)
            })
            .map(|k| format!("{} = {}", short_name(k), bg[k]))
            .collect();
        if !off.is_empty() {
            name.push_str(&format!(" ({}: off the grid)", off.join(", ")));
        }
        marks.push((bg[kx], bg[ky], name));
        return Heatmap {
            title,
            x_label: label(kx).into(),
            y_label: label(ky).into(),
            x_values: xs.clone(),
            y_values: ys.clone(),
            z,
            marks,
            z_label: format!("{z_label} (grey: constraint or target missed)"),
            aggregate: if s.sense.minimises() {
                Aggregate::Min
            } else {
                Aggregate::Max
            },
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
