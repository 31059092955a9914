//! Output of `tune` and `sweep`: JSON, CSV and the sweep's SVG (a line in one gain, a
//! heatmap in two), with the best point and the report's p:50 marked.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{InputError, KersError};
use crate::problem::shape::without_bom;
use crate::problem::{Problem, Provenance, Sense};
use crate::report::plot::{Aggregate, Heatmap, LinePlot, Role, Series};
use crate::report::ticks::{display_unit, quantity};
use crate::report::OutDir;
use crate::sim::controller::Controller;
use crate::tune::gains::{ControllerKind, Gains};
use crate::tune::job::TuneReport;
use crate::tune::optimise::ROBUST_SET;
use crate::tune::ratio::ChosenBy;
use crate::tune::sweep::{
    best, merge_rows, range_values, Grid, Shard, SweepJob, SweepRow, SweepRun,
};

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
                "; nominal {:.6} {}, optimum {:.6} {}, {}",
                r.evaluation.value,
                r.unit,
                o,
                r.unit,
                super::signed_percent(g, 2)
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
            "\nnote: {b} of the search: the best may lie beyond it (widen it with --bounds \
             {}=LO:HI)",
            b.gain
        ));
    }
    let flat: Vec<String> = r
        .run
        .flat_ranges
        .iter()
        .map(|f| {
            let g = crate::sim::controller::shown;
            format!("{} {}..{}", f.gain, g(f.from), g(f.to))
        })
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
    /// The problem's name.
    pub problem: String,
    /// The `--set` overrides and the content hash of the problem swept.
    pub provenance: Provenance,
    /// The controller family swept: `p`, `pi` or `pid`.
    pub controller: String,
    /// What each point is scored by: the objective's name (`min-time`, ...) or a metric's
    /// (`event-time`, ...).
    pub metric: String,
    /// Unit of `value` and `cost` (here and in `sweep.csv`): "s", "J" or "km/h".
    pub unit: String,
    /// Whether the metric is minimised or maximised.
    pub sense: Sense,
    /// The CFT ratio index j swept on.
    pub cft_index: usize,
    /// Its CFT ratio tau_k,j (−).
    pub tau_k: f64,
    /// The gear swept in.
    pub gear: usize,
    /// Where the ratio and the gear came from (`cft_source`, `gear_source`: `asked`,
    /// `optimum`, `scenario`, `scenario-optimum-unsolved`).
    #[serde(flatten)]
    pub chosen_by: ChosenBy,
    /// The grid: one axis per gain of the family, K_p, K_i, K_d in that order.
    pub axes: Vec<AxisSummary>,
    /// Points in this output: the shard's, or the whole grid's after `merge`.
    pub points: usize,
    /// How many of them meet every constraint (robust sweep: in their worst scenario).
    pub feasible_points: usize,
    /// The shard this output holds (null: the whole grid).
    pub shard: Option<Shard>,
    /// Robust sweep: the scenario set, as (friction, mass, initial-speed) factors; each
    /// point is scored by its worst case over it. Empty for a nominal sweep.
    pub robust_set: Vec<[f64; 3]>,
    /// The best point of this output by penalised cost (null when it has no points).
    pub best: Option<SweepBest>,
    /// The problem's baseline controller (the report's p:50) on the same cost.
    pub baseline: BaselinePoint,
    /// Where the time went.
    pub timing: SweepTiming,
}

/// One axis of a sweep's grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisSummary {
    /// The gain: `kp`, `ki` or `kd`.
    pub gain: String,
    /// Its first value (unit of the gain: N s/rad, N/rad, N s²/rad).
    pub from: f64,
    /// Its last value, in the same unit.
    pub to: f64,
    /// Number of values (1: one value, the start value when no range was given).
    pub n: usize,
}

/// The best point of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepBest {
    /// Its index in the grid.
    pub index: usize,
    /// Its gains.
    pub gains: Gains,
    /// The metric (robust sweep: on the point's worst scenario).
    pub value: f64,
    /// The value with constraint penalties, what the ranking uses.
    pub cost: f64,
    /// It meets every constraint (robust sweep: in its worst scenario).
    pub feasible: bool,
    /// Robust sweep: the point's worst scenario by its factors, e.g. "mu_d ×0.8,
    /// mass ×1.05, v0 ×1.1" (absent for a nominal sweep).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub worst_scenario_factors: Option<String>,
    /// Robust sweep: in how many scenarios it meets every constraint (absent for a
    /// nominal sweep).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub feasible_scenarios: Option<usize>,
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
            feasible: b.violation == 0.0,
            worst_scenario_factors: b.worst_scenario_factors.clone(),
            feasible_scenarios: b.feasible_scenarios,
        })
    }
}

/// The problem's baseline controller scored on the sweep's cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaselinePoint {
    /// Its spec (the report's `p:50` by default).
    pub controller: String,
    /// The metric (robust sweep: on the baseline's worst scenario).
    pub value: f64,
    /// The value with constraint penalties.
    pub cost: f64,
    /// It meets every constraint (robust sweep: in its worst scenario).
    pub feasible: bool,
    /// The constraints it misses there, in words, worst first (empty when feasible).
    pub missed: String,
    /// Robust sweep: the baseline's worst scenario by its factors (absent for a nominal
    /// sweep).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub worst_scenario_factors: Option<String>,
    /// Robust sweep: in how many scenarios it meets every constraint (absent for a
    /// nominal sweep).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub feasible_scenarios: Option<usize>,
}

/// Where the time of a sweep went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepTiming {
    /// The whole run, s (after `merge`: the sum over the shards).
    pub wall_time_s: f64,
    /// Worker threads (after `merge`: the most any shard had).
    pub threads: usize,
    /// Simulations per second in the grid evaluation, every robust scenario counted
    /// (after `merge`: all the shards' simulations over the sum of their evaluation
    /// times).
    pub simulations_per_s: f64,
}

/// The timing of merged shards: wall times summed, the rate over all shards' work.
fn merged_timing(parts: &[SweepSummary]) -> SweepTiming {
    let runs = |s: &SweepSummary| (s.points * s.robust_set.len().max(1)) as f64;
    let seconds: f64 = parts
        .iter()
        .map(|s| runs(s) / s.timing.simulations_per_s.max(1e-300))
        .sum();
    SweepTiming {
        wall_time_s: parts.iter().map(|s| s.timing.wall_time_s).sum(),
        threads: parts.iter().map(|s| s.timing.threads).max().unwrap_or(1),
        simulations_per_s: parts.iter().map(runs).sum::<f64>() / seconds.max(1e-9),
    }
}

pub use crate::tune::gains::GAIN_NAMES;

/// How two sweep summaries differ: the first field that does, and its two values.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SweepDifference {
    /// The field, in words ("controller", "grid", "robust set", ...).
    pub field: &'static str,
    /// Its value in this summary.
    pub this: String,
    /// Its value in the other summary.
    pub other: String,
}

/// What shards of one sweep share.
const ONE_SWEEP: &str = "the shards of one sweep (the same problem, --set, controller, metric, \
ratio, gear, grid, robust set and baseline)";

impl SweepSummary {
    /// The summary of a sweep `run` of `job` on `problem`.
    pub fn new(problem: &Problem, job: &SweepJob, run: &SweepRun) -> SweepSummary {
        let ev = &run.evaluator;
        let p = ev.plant();
        let grid = job.grid();
        SweepSummary {
            problem: problem.name().to_string(),
            provenance: problem.provenance().clone(),
            controller: grid.kind.name().into(),
            metric: ev.spec.label.into(),
            unit: ev.spec.unit.into(),
            sense: ev.sense(),
            cft_index: p.cft_index,
            tau_k: p.tau_k,
            gear: p.gear,
            chosen_by: run.chosen_by,
            axes: grid
                .axes
                .iter()
                .enumerate()
                .map(|(k, ax)| AxisSummary {
                    gain: GAIN_NAMES[k].into(),
                    from: ax[0],
                    to: ax[ax.len() - 1],
                    n: ax.len(),
                })
                .collect(),
            points: run.rows.len(),
            feasible_points: feasible_points(&run.rows),
            shard: job.shard(),
            robust_set: run
                .robust
                .iter()
                .map(|s| [s.friction_factor, s.mass_factor, s.speed_factor])
                .collect(),
            best: SweepBest::of(&run.rows, ev.spec.minimise),
            baseline: BaselinePoint {
                controller: problem.controller().to_string(),
                value: run.baseline.value,
                cost: run.baseline.cost,
                feasible: run.baseline_verdict.met,
                missed: run.baseline_verdict.summary(),
                worst_scenario_factors: run.baseline_worst_scenario.map(|w| run.robust[w].label()),
                feasible_scenarios: run.baseline_feasible_scenarios,
            },
            timing: SweepTiming {
                wall_time_s: run.wall_time_s,
                threads: rayon::current_num_threads(),
                simulations_per_s: run.simulations_per_s(),
            },
        }
    }

    /// The first way `other` is a different sweep from `self` (None: the same sweep,
    /// whatever the shard, points, best and timing).
    pub fn difference(&self, other: &SweepSummary) -> Option<SweepDifference> {
        let d = |field, a: String, b: String| {
            (a != b).then_some(SweepDifference {
                field,
                this: a,
                other: b,
            })
        };
        let provenance = |s: &SweepSummary| {
            let sets = if s.provenance.overrides.is_empty() {
                "without --set".to_string()
            } else {
                format!("with --set {}", s.provenance.overrides.join(" --set "))
            };
            format!("hash {} {sets}", s.provenance.content_hash)
        };
        let axes = |s: &SweepSummary| {
            s.axes
                .iter()
                .map(|a| format!("{} {}:{}:{}", a.gain, a.from, a.to, a.n))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let robust = |s: &SweepSummary| match s.robust_set.len() {
            0 => "none (a nominal sweep)".to_string(),
            n => {
                let span = |k: usize, name: &str| {
                    let f = s.robust_set.iter().map(|f| f[k]);
                    let lo = f.clone().fold(f64::INFINITY, f64::min);
                    let hi = f.fold(f64::NEG_INFINITY, f64::max);
                    format!("{name} ×{lo} to ×{hi}")
                };
                format!(
                    "{n} scenarios ({}, {}, {})",
                    span(0, "mu_d"),
                    span(1, "mass"),
                    span(2, "v0"),
                )
            }
        };
        let baseline = |s: &SweepSummary| {
            format!(
                "{}: {} {} (cost {})",
                s.baseline.controller, s.baseline.value, s.unit, s.baseline.cost
            )
        };
        d("problem", self.problem.clone(), other.problem.clone())
            .or_else(|| d("problem content", provenance(self), provenance(other)))
            .or_else(|| {
                d(
                    "controller",
                    self.controller.clone(),
                    other.controller.clone(),
                )
            })
            .or_else(|| d("metric", self.metric.clone(), other.metric.clone()))
            .or_else(|| {
                d(
                    "ratio (cft)",
                    self.cft_index.to_string(),
                    other.cft_index.to_string(),
                )
            })
            .or_else(|| d("gear", self.gear.to_string(), other.gear.to_string()))
            .or_else(|| d("grid", axes(self), axes(other)))
            .or_else(|| d("robust set", robust(self), robust(other)))
            .or_else(|| d("baseline", baseline(self), baseline(other)))
            .or_else(|| {
                // Anything else the summaries hold apart from the shard, its points, best
                // and timing (the unit and sense follow from the metric).
                // How the ratio was chosen does not make another sweep of it.
                let norm = |s: &SweepSummary| SweepSummary {
                    points: 0,
                    feasible_points: 0,
                    chosen_by: ChosenBy::ASKED,
                    shard: None,
                    best: None,
                    timing: SweepTiming {
                        wall_time_s: 0.0,
                        threads: 0,
                        simulations_per_s: 0.0,
                    },
                    ..s.clone()
                };
                (norm(self) != norm(other)).then(|| SweepDifference {
                    field: "unit or sense",
                    this: format!("{} ({})", self.unit, self.sense.name()),
                    other: format!("{} ({})", other.unit, other.sense.name()),
                })
            })
    }

    /// The summary of the whole sweep from the summaries of its shards and the merged
    /// rows: the shards must come from one sweep (same problem, controller, cost, ratio,
    /// grid and baseline). The wall time is the sum over the shards.
    pub fn merged(parts: &[SweepSummary], rows: &[SweepRow]) -> Result<SweepSummary, InputError> {
        let first = parts
            .first()
            .ok_or_else(|| InputError::new("SHARD", "none", "one or more shard folders"))?;
        if let Some((i, d)) = parts
            .iter()
            .enumerate()
            .find_map(|(i, s)| first.difference(s).map(|d| (i, d)))
        {
            return Err(different_sweep(&format!("shard {}", i + 1), "shard 1", &d));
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
            feasible_points: feasible_points(rows),
            shard: None,
            best: SweepBest::of(rows, first.sense.minimises()),
            timing: merged_timing(parts),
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

/// How many rows meet every constraint (on the run each row shows).
fn feasible_points(rows: &[SweepRow]) -> usize {
    rows.iter().filter(|r| r.violation == 0.0).count()
}

/// "SHARD = b: a different sweep from a: controller pi in b, p in a; ...".
fn different_sweep(this: &str, first: &str, d: &SweepDifference) -> InputError {
    InputError::new(
        "SHARD",
        this,
        format!(
            "a different sweep from {first}: {field} {other} in {this}, {first_value} in \
             {first}; merge joins {ONE_SWEEP}",
            field = d.field,
            other = d.other,
            first_value = d.this,
        ),
    )
}

/// A sweep joined from its shards by [`merge_shards`].
#[derive(Debug, Clone, PartialEq)]
pub struct MergedSweep {
    /// The grid the rows were computed on, read back from the rows.
    pub grid: Grid,
    /// Every point of the grid, in index order.
    pub rows: Vec<SweepRow>,
    /// The whole sweep's summary: the shards' shared fields, the best over all points.
    pub summary: SweepSummary,
}

/// Reads the `sweep.csv` and `sweep.json` a sweep (or shard) wrote into `dir`.
pub fn read_sweep(dir: &Path) -> Result<(Vec<SweepRow>, SweepSummary), KersError> {
    let bad = |p: &Path, e: String| KersError::Parse(format!("{}: {e}", p.display()));
    let csv_path = dir.join("sweep.csv");
    let mut rd = csv::Reader::from_path(&csv_path).map_err(|e| bad(&csv_path, e.to_string()))?;
    let rows: Vec<SweepRow> = rd
        .deserialize()
        .collect::<Result<_, _>>()
        .map_err(|e| bad(&csv_path, e.to_string()))?;
    let jp = dir.join("sweep.json");
    let text = std::fs::read_to_string(&jp).map_err(|e| bad(&jp, e.to_string()))?;
    let summary = serde_json::from_str::<SweepSummary>(without_bom(&text))
        .map_err(|e| bad(&jp, e.to_string()))?;
    Ok((rows, summary))
}

/// Joins the shard folders `dirs` (each written by `sweep --shard K/N`) into the whole
/// sweep: they must be shards of one sweep (else "a different sweep", naming the field
/// and its two values), together holding every grid point exactly once. The result is
/// what a single run of the whole grid computes, apart from the timing.
pub fn merge_shards(dirs: &[PathBuf]) -> Result<MergedSweep, KersError> {
    let mut parts = Vec::new();
    let mut summaries = Vec::new();
    for d in dirs {
        let (rows, summary) = read_sweep(d)?;
        parts.push(rows);
        summaries.push(summary);
    }
    let (Some(first), Some(first_dir)) = (summaries.first(), dirs.first()) else {
        return Err(InputError::new("SHARD", "none", "one or more shard folders").into());
    };
    for (s, d) in summaries.iter().zip(dirs) {
        if let Some(diff) = first.difference(s) {
            return Err(different_sweep(
                &d.display().to_string(),
                &first_dir.display().to_string(),
                &diff,
            )
            .into());
        }
    }
    // The same axes summary can hide different values: a linear against a log range.
    let mut spacing_of: Vec<Option<(&'static str, &Path)>> = vec![None; first.axes.len()];
    for (rows, d) in parts.iter().zip(dirs) {
        for (k, spacing) in spacings(&first.axes, rows).into_iter().enumerate() {
            match (spacing, spacing_of[k]) {
                (Some(sp), Some((seen, seen_dir))) if sp != seen => {
                    let gain = &first.axes[k].gain;
                    return Err(different_sweep(
                        &d.display().to_string(),
                        &seen_dir.display().to_string(),
                        &SweepDifference {
                            field: "grid spacing",
                            this: format!("{gain} {seen}"),
                            other: format!("{gain} {sp}"),
                        },
                    )
                    .into());
                }
                (Some(sp), None) => spacing_of[k] = Some((sp, d.as_path())),
                _ => {}
            }
        }
    }
    let rows = merge_rows(parts)?;
    let summary = SweepSummary::merged(&summaries, &rows)?;
    let grid = summary.grid(&rows)?;
    Ok(MergedSweep {
        grid,
        rows,
        summary,
    })
}

/// How each axis of `axes` is spaced in `rows` (some points of the grid): "linear",
/// "log", or None when the rows fit both (or neither: merge then finds the gap).
fn spacings(axes: &[AxisSummary], rows: &[SweepRow]) -> Vec<Option<&'static str>> {
    let mut stride = 1;
    let mut out = vec![None; axes.len()];
    for (k, a) in axes.iter().enumerate().rev() {
        let n = a.n.max(1);
        let lin = range_values(a.from, a.to, n, false);
        let log = range_values(a.from, a.to, n, true);
        let fits = |values: &[f64]| {
            rows.iter()
                .all(|r| r.gains().get(k) == values.get((r.index / stride) % n))
        };
        out[k] = match (fits(&lin), a.from > 0.0 && fits(&log)) {
            (true, false) => Some("linear"),
            (false, true) => Some("log"),
            _ => None,
        };
        stride *= n;
    }
    out
}

/// The answer of a sweep: the best point, whether it meets every constraint, and the
/// baseline on the same cost ("the worst case over N scenarios" for a robust sweep,
/// naming each worst scenario). The two compare by the metric when both meet every
/// constraint, else by cost (the metric plus the penalties), and the lines say which and
/// what the one that misses misses. Then the ratio and gear, and where they came from.
pub fn sweep_line(s: &SweepSummary) -> String {
    let robust = !s.robust_set.is_empty();
    let (what, value) = if robust {
        (
            format!(
                "best of {} points by the worst case over {} scenarios ({ROBUST_SET})",
                s.points,
                s.robust_set.len()
            ),
            format!("worst-case {}", s.metric),
        )
    } else {
        (format!("best of {} points", s.points), s.metric.clone())
    };
    let on = format!("on {}", s.chosen_by.describe(s.cft_index, s.tau_k, s.gear));
    let Some(b) = &s.best else {
        return format!("{what}: no points\n{on}");
    };
    format!(
        "{what}: {value} = {:.6} {} at {}{}; it {}\n{}\n{}\n{on}",
        b.value,
        s.unit,
        b.gains,
        worst_scenario(&b.worst_scenario_factors),
        best_verdict(s, b),
        baseline_line(s),
        comparison(s, b, &value),
    )
}

/// " (worst scenario: mu_d ×0.8, ...)" for a robust sweep's point, else nothing.
fn worst_scenario(factors: &Option<String>) -> String {
    factors
        .as_ref()
        .map_or(String::new(), |w| format!(" (worst scenario: {w})"))
}

/// " in 14 of 27 scenarios" for a robust sweep's count, else nothing.
fn in_scenarios(s: &SweepSummary, k: Option<usize>) -> String {
    k.map_or(String::new(), |k| {
        format!(" in {k} of {} scenarios", s.robust_set.len())
    })
}

/// Whether the best point meets every constraint, and how many points do when it does
/// not (it is the best by cost).
fn best_verdict(s: &SweepSummary, b: &SweepBest) -> String {
    if b.feasible {
        return format!(
            "meets every constraint{}",
            in_scenarios(s, b.feasible_scenarios)
        );
    }
    format!(
        "misses a constraint{}; {} of the {} points meet every one",
        if s.robust_set.is_empty() {
            ""
        } else {
            " in its worst scenario"
        },
        s.feasible_points,
        s.points
    )
}

/// "p:50 gives 44998.198107 J; it meets every constraint too" (too: where the best
/// point meets them as well), or what it misses.
fn baseline_line(s: &SweepSummary) -> String {
    let base = &s.baseline;
    let robust = !s.robust_set.is_empty();
    let too = if s.best.as_ref().is_some_and(|b| b.feasible) {
        " too"
    } else {
        ""
    };
    let verdict = if base.feasible {
        format!(
            "meets every constraint{}{too}",
            in_scenarios(s, base.feasible_scenarios)
        )
    } else {
        format!(
            "misses{}: {}{}",
            if robust { " there" } else { "" },
            base.missed,
            base.feasible_scenarios.map_or(String::new(), |k| format!(
                "; it meets every constraint{}",
                in_scenarios(s, Some(k))
            ))
        )
    };
    format!(
        "{}{} {:.6} {}{}; it {verdict}",
        base.controller,
        if robust { "'s worst case is" } else { " gives" },
        base.value,
        s.unit,
        worst_scenario(&base.worst_scenario_factors),
    )
}

/// How the best and the baseline compare: by `value` when both meet every constraint,
/// else by cost, and why.
fn comparison(s: &SweepSummary, b: &SweepBest, value: &str) -> String {
    let base = &s.baseline;
    let who = match (b.feasible, base.feasible) {
        (true, true) => return format!("compared by {value}: both meet every constraint"),
        (false, false) => "both miss".to_string(),
        (false, true) => "the best misses".to_string(),
        (true, false) => format!("{} misses", base.controller),
    };
    format!(
        "compared by cost ({} plus the penalty for missed constraints), as {who} a \
         constraint: the best {:.6} {u}, {} {:.6} {u}",
        s.metric,
        b.cost,
        base.controller,
        base.cost,
        u = s.unit
    )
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
    // Values in the unit that suits their size (J to kJ).
    let top = rows
        .iter()
        .filter_map(shown)
        .fold(s.baseline.value.abs(), |m, v| m.max(v.abs()));
    let (vf, unit) = display_unit(&s.unit, top);
    let shown = |r: &SweepRow| shown(r).map(|v| v * vf);
    let (title, z_label) = if s.robust_set.is_empty() {
        (
            format!(
                "{} sweep of {} ({}), cft {}",
                s.controller, s.metric, s.problem, s.cft_index
            ),
            format!("{} [{unit}]", s.metric),
        )
    } else {
        (
            format!(
                "{} sweep, worst case over {} scenarios, of {} ({}), cft {}",
                s.controller,
                s.robust_set.len(),
                s.metric,
                s.problem,
                s.cft_index
            ),
            format!("worst-case {} [{unit}]", s.metric),
        )
    };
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
            marks.push((g[kx], g[ky], format!("best {}", quantity(b.value, &s.unit))));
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
            ..Heatmap::default()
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
        .map(|r| (r.gains()[k], r.value * vf))
        .collect();
    plot.no_data = "no grid point has a value".into();
    plot.series
        .push(Series::line(format!("{} (target met)", s.metric), pts, 0));
    if !missed.is_empty() {
        plot.series
            .push(Series::line("target or constraint missed", missed, 7).markers());
    }
    if let Some(b) = &s.best {
        let at = vec![(b.gains.to_vec()[k], b.value * vf)];
        plot.series
            .push(Series::of(Role::Tuned(0), format!("best {}", b.gains), at).markers());
    }
    let at = vec![(bg[k], s.baseline.value * vf)];
    plot.series
        .push(Series::of(Role::Baseline(1), s.baseline.controller.clone(), at).markers());
    plot.to_svg()
}
