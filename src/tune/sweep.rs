//! Parallel gain sweeps: a grid over K_p (and K_i, K_d), every point one simulation,
//! evaluated with rayon. The result does not depend on the number of threads: each point
//! is computed alone and the rows are kept in grid order.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use std::time::Instant;

use crate::error::{InputError, KersError};
use crate::problem::constraints::Verdict;
use crate::problem::Problem;
use crate::sim::simulate::{EndReason, SimSetup};
use crate::tune::cost::{Evaluation, Evaluator, Metric};
use crate::tune::gains::ControllerKind;
use crate::tune::optimise::{robust_scenarios, RobustScenario};
use crate::tune::ratio::{choose, ChosenBy};

/// Largest grid one sweep accepts (a typo such as `1:100:1e9` must not run for days).
pub const MAX_POINTS: usize = 10_000_000;

/// Values `A:B:N` (N evenly spaced from A to B) or `A:B:N:log` (geometric), of a gain
/// (A >= 0).
pub fn parse_range(field: &str, s: &str) -> Result<Vec<f64>, InputError> {
    parse_values(field, s, true)
}

/// Values `A:B:N[:log]` of any finite quantity (a design study's axis: the problem's
/// validation then says which values the field allows).
pub fn parse_axis_range(field: &str, s: &str) -> Result<Vec<f64>, InputError> {
    parse_values(field, s, false)
}

fn parse_values(field: &str, s: &str, gains: bool) -> Result<Vec<f64>, InputError> {
    // Each refusal says the one rule broken, then the form.
    let bad = |why: &str| {
        InputError::new(
            field,
            s,
            format!("{why} (a range is A:B:N, N values from A to B, or A:B:N:log, geometric)"),
        )
    };
    let parts: Vec<&str> = s.split(':').collect();
    if parts.len() != 3 && !(parts.len() == 4 && parts[3] == "log") {
        return Err(bad("not three fields separated by ':'"));
    }
    let a: f64 = parts[0]
        .trim()
        .parse()
        .map_err(|_| bad("A is not a number"))?;
    let b: f64 = parts[1]
        .trim()
        .parse()
        .map_err(|_| bad("B is not a number"))?;
    let n: usize = parts[2]
        .trim()
        .parse()
        .ok()
        .filter(|n| (1..=MAX_POINTS).contains(n))
        .ok_or_else(|| {
            let rule = crate::problem::choice::whole_rule(1, Some(MAX_POINTS as u64));
            bad(&format!("N {rule}"))
        })?;
    let log = parts.len() == 4;
    if !(a.is_finite() && b.is_finite()) {
        return Err(bad("A and B must be finite numbers"));
    }
    if gains && (a < 0.0 || b < 0.0) {
        return Err(bad("gains must be 0 or more"));
    }
    if b < a {
        return Err(bad("B must not be below A"));
    }
    if n == 1 && a != b {
        return Err(bad("one point (N = 1) needs A = B"));
    }
    if log && a <= 0.0 {
        return Err(bad("a log range needs A > 0"));
    }
    Ok(range_values(a, b, n, log))
}

/// Explicit values of an axis, in the order given: at least one and at most
/// [`MAX_POINTS`], each finite (and >= 0 for a gain), none twice.
pub fn check_values(field: &str, values: &[f64], gains: bool) -> Result<Vec<f64>, InputError> {
    let shown = crate::error::ellipsize(&format!("{values:?}"), 60);
    let bad = |why: &str| InputError::new(field, &shown, why);
    if values.is_empty() || values.len() > MAX_POINTS {
        return Err(bad(&format!("1 to {MAX_POINTS} values")));
    }
    if let Some(v) = values
        .iter()
        .find(|v| !v.is_finite() || (gains && **v < 0.0))
    {
        let what = if gains {
            "finite gains >= 0"
        } else {
            "finite numbers"
        };
        return Err(bad(&format!("{what} (not {v})")));
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
        return Err(bad(&format!("each value once ({} is repeated)", w[0])));
    }
    Ok(values.to_vec())
}

/// One gain's axis as asked: a range or the values themselves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AxisSpec<'a> {
    /// `A:B:N[:log]` (see [`parse_range`]).
    Range(&'a str),
    /// These values, in this order (see [`check_values`]).
    Values(&'a [f64]),
}

impl AxisSpec<'_> {
    fn values(self, field: &str) -> Result<Vec<f64>, InputError> {
        match self {
            AxisSpec::Range(s) => parse_range(field, s),
            AxisSpec::Values(v) => check_values(field, v, true),
        }
    }

    fn shown(self) -> String {
        match self {
            AxisSpec::Range(s) => s.to_string(),
            AxisSpec::Values(v) => crate::error::ellipsize(&format!("{v:?}"), 60),
        }
    }
}

/// The `n` values of a range from `a` to `b`, evenly spaced or geometric (`log`): the
/// values [`parse_range`] gives, bit for bit.
pub fn range_values(a: f64, b: f64, n: usize, log: bool) -> Vec<f64> {
    (0..n)
        .map(|i| {
            if n == 1 {
                return a;
            }
            let w = i as f64 / (n - 1) as f64;
            if log {
                a * (b / a).powf(w)
            } else if on_integers(a, b, n) {
                // Whole steps between whole ends stay whole (0:22:23 gives 15, not
                // 14.999999999999998), so that integer fields can be varied.
                (a + w * (b - a)).round()
            } else {
                a + w * (b - a)
            }
        })
        .collect()
}

/// Both ends are whole numbers and so is the step between the `n` values.
fn on_integers(a: f64, b: f64, n: usize) -> bool {
    let whole = |v: f64| v.fract() == 0.0 && v.abs() < 1e15;
    n > 1 && whole(a) && whole(b) && whole((b - a) / (n - 1) as f64)
}

/// One grid point and its simulation summary (a CSV row).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// The point's index in the grid (K_p outermost, the last gain fastest).
    pub index: usize,
    /// K_p, N s/rad.
    pub kp: f64,
    /// K_i, N/rad (empty for P).
    pub ki: Option<f64>,
    /// K_d, N s²/rad (empty for P and PI).
    pub kd: Option<f64>,
    /// Why the KERS event ended.
    pub end_reason: EndReason,
    /// The run reached the target flywheel speed (see [`Evaluation::reached_target`]).
    pub reached_target: bool,
    /// Time from the trigger to lock-up, s (empty: it never locks).
    pub lockup_time_s: Option<f64>,
    /// Time from the trigger to the end of the KERS event, s (the horizon if it is still
    /// on).
    pub event_time_s: f64,
    /// Clutch slip loss up to lock-up (to the end of the run if it never locks), J.
    pub slip_loss_j: f64,
    /// Flywheel energy 1/2 J_f w_f² at the end of the run, J.
    pub flywheel_energy_j: f64,
    /// Flywheel energy gained (charge) or released (discharge) by the end of the run, J.
    pub energy_exchanged_j: f64,
    /// Vehicle speed at the end of the run, km/h.
    pub final_speed_kmh: f64,
    /// Highest vehicle speed from the trigger on, km/h.
    pub peak_speed_kmh: f64,
    /// Highest clamping force F_N applied while slipping, N (null: the clutch never
    /// slipped, as when it locks at the trigger; a locked clutch holds F_N,max).
    pub peak_normal_force_n: Option<f64>,
    /// Step in vehicle acceleration at lock-up, m/s² (empty: no lock-up).
    pub lockup_accel_step_m_s2: Option<f64>,
    /// The metric's raw value in its unit (the summary's `unit`), without penalties.
    pub value: f64,
    /// Total relative constraint violation: per missed constraint a step of 0.1 plus its
    /// relative violation (0 when feasible).
    pub violation: f64,
    /// The value with constraint penalties (what `best` ranks).
    pub cost: f64,
    /// Robust sweep: the index of the worst scenario of the set (whose run the row
    /// shows); empty for a nominal sweep.
    pub worst_scenario: Option<usize>,
    /// Robust sweep: the worst scenario by its factors, e.g. "mu_d ×0.8, mass ×1.05,
    /// v0 ×1.1"; empty for a nominal sweep.
    #[serde(default)]
    pub worst_scenario_factors: Option<String>,
    /// Robust sweep: in how many scenarios of the set the point meets every
    /// constraint; empty for a nominal sweep.
    #[serde(default)]
    pub feasible_scenarios: Option<usize>,
}

impl SweepRow {
    /// The row of grid point `index` with gains `g` (K_p, K_i, K_d as the family has
    /// them).
    pub fn new(index: usize, g: &[f64], e: &Evaluation) -> Self {
        SweepRow {
            index,
            kp: g[0],
            ki: g.get(1).copied(),
            kd: g.get(2).copied(),
            end_reason: e.end_reason,
            reached_target: e.reached_target,
            lockup_time_s: e.lockup_time_s,
            event_time_s: e.event_time_s,
            slip_loss_j: e.slip_loss_j,
            flywheel_energy_j: e.flywheel_energy_j,
            energy_exchanged_j: e.energy_exchanged_j,
            final_speed_kmh: e.final_speed_kmh,
            peak_speed_kmh: e.peak_speed_kmh,
            peak_normal_force_n: e.peak_normal_force_n,
            lockup_accel_step_m_s2: e.lockup_accel_step_m_s2,
            value: e.value,
            violation: e.violation,
            cost: e.cost,
            worst_scenario: None,
            worst_scenario_factors: None,
            feasible_scenarios: None,
        }
    }
    /// The row's gains as a vector (K_p, then K_i and K_d where present).
    pub fn gains(&self) -> Vec<f64> {
        let mut g = vec![self.kp];
        g.extend(self.ki);
        g.extend(self.kd);
        g
    }
}

/// The grid: one axis per gain of the controller family, K_p outermost.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// The controller family swept.
    pub kind: ControllerKind,
    /// The values of each gain of the family, K_p, K_i, K_d in that order.
    pub axes: Vec<Vec<f64>>,
}

impl Grid {
    /// The grid of `kind` from one range per gain, K_p, K_i, K_d in that order (each
    /// `A:B:N[:log]`, see [`parse_range`]; errors name `--kp`, `--ki`, `--kd`). A gain of
    /// the family without a range stays at its start value ([`ControllerKind::start`]);
    /// a range for a gain the family does not have is refused, as is a grid of more than
    /// [`MAX_POINTS`] points.
    pub fn from_ranges(
        kind: ControllerKind,
        ranges: [Option<&str>; 3],
    ) -> Result<Grid, InputError> {
        Self::from_axes(kind, ranges.map(|r| r.map(AxisSpec::Range)))
    }

    /// [`Grid::from_ranges`] with each axis a range or explicit values.
    pub fn from_axes(
        kind: ControllerKind,
        specs: [Option<AxisSpec<'_>>; 3],
    ) -> Result<Grid, InputError> {
        let start = kind.start();
        let mut axes = Vec::new();
        for (k, (flag, spec)) in ["--kp", "--ki", "--kd"].into_iter().zip(specs).enumerate() {
            match (spec, k < kind.dim()) {
                (Some(s), true) => axes.push(s.values(flag)?),
                (None, true) => axes.push(vec![start[k]]),
                (Some(s), false) => {
                    return Err(InputError::new(
                        flag,
                        s.shown(),
                        format!("only with a controller that has that gain (this is {kind})"),
                    ))
                }
                (None, false) => {}
            }
        }
        let grid = Grid { kind, axes };
        // The product in floating point: the axes may each be near MAX_POINTS.
        let n: f64 = grid.axes.iter().map(|a| a.len() as f64).product();
        if n > MAX_POINTS as f64 {
            return Err(InputError::new(
                "--kp/--ki/--kd",
                format!("{n:.0}"),
                format!("at most {MAX_POINTS} grid points"),
            ));
        }
        Ok(grid)
    }
    /// Number of points: the product of the axes' lengths.
    pub fn len(&self) -> usize {
        self.axes.iter().map(Vec::len).product()
    }
    /// Whether the grid has no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The gains of point `i` (K_p outermost, the last gain fastest); the first
    /// `axes.len()` entries are used. An array, so that a sweep does not allocate per point.
    pub fn point(&self, mut i: usize) -> [f64; 3] {
        let mut g = [0.0; 3];
        for (k, axis) in self.axes.iter().enumerate().rev() {
            g[k] = axis[i % axis.len()];
            i /= axis.len();
        }
        g
    }
    /// The axes that vary (more than one value), for plots.
    pub fn varying(&self) -> Vec<usize> {
        (0..self.axes.len())
            .filter(|&k| self.axes[k].len() > 1)
            .collect()
    }
}

/// A deterministic partition of a grid: shard `k` of `n` (1-based) takes a contiguous
/// block of indices, so that concatenating the shards in order gives the whole.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard's number, 1 to `n`.
    pub k: usize,
    /// How many shards the grid is cut into.
    pub n: usize,
}

impl Shard {
    /// Parses `--shard K/N`, 1 <= K <= N; anything else is an [`InputError`] naming
    /// `--shard`.
    pub fn parse(s: &str) -> Result<Shard, InputError> {
        let bad = || InputError::new("--shard", s, "K/N with 1 <= K <= N, e.g. 3/8");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let k: usize = k.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if n == 0 || k == 0 || k > n {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }
    /// The block of indices of this shard on a grid of `len` points (empty when there are
    /// more shards than points; see [`Shard::checked_range`]).
    pub fn range(self, len: usize) -> std::ops::Range<usize> {
        let a = (self.k - 1) * len / self.n;
        let b = self.k * len / self.n;
        a..b
    }
    /// [`Shard::range`] on a grid of `len` points, refused when there are more shards
    /// than points (some shards would have none: `--shard 5/20` on 10 points).
    pub fn checked_range(self, len: usize) -> Result<std::ops::Range<usize>, InputError> {
        if self.n > len {
            return Err(InputError::new(
                "--shard",
                format!("{}/{}", self.k, self.n),
                format!(
                    "at most as many shards as grid points: the grid has {len} point{}, so \
                     K/N with 1 <= K <= N <= {len}",
                    if len == 1 { "" } else { "s" }
                ),
            ));
        }
        Ok(self.range(len))
    }
}

/// A sweep as asked: the grid, the part of it to run, the cost and the ratio and gear.
/// Checked by [`SweepJob::new`]: the shard fits the grid.
#[derive(Debug, Clone)]
pub struct SweepJob {
    grid: Grid,
    shard: Option<Shard>,
    /// The metric (None: the problem's objective, or event-time).
    pub metric: Option<Metric>,
    /// The CFT ratio index j to sweep on (None: [`choose`]'s, the optimum's when the
    /// problem has an objective, else the scenario's).
    pub cft: Option<usize>,
    /// The gear to sweep in (None: chosen as the ratio is).
    pub gear: Option<usize>,
    /// Score each point by its worst case over the robust scenario set.
    pub robust: bool,
}

impl SweepJob {
    /// The job on `grid` (or one `shard` of it); refuses a shard past the grid.
    pub fn new(
        grid: Grid,
        shard: Option<Shard>,
        metric: Option<Metric>,
        cft: Option<usize>,
        gear: Option<usize>,
        robust: bool,
    ) -> Result<SweepJob, InputError> {
        if let Some(s) = shard {
            s.checked_range(grid.len())?;
        }
        Ok(SweepJob {
            grid,
            shard,
            metric,
            cft,
            gear,
            robust,
        })
    }
    /// The grid to sweep.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }
    /// The shard to run (None: the whole grid).
    pub fn shard(&self) -> Option<Shard> {
        self.shard
    }
    /// The grid indices this job runs (the whole grid, or the shard's block).
    pub fn indices(&self) -> std::ops::Range<usize> {
        self.shard
            .map_or(0..self.grid.len(), |s| s.range(self.grid.len()))
    }
}

/// What [`run_sweep`] computed.
#[derive(Debug, Clone)]
pub struct SweepRun {
    /// The cost and the plant (ratio, gear) the points were scored on.
    pub evaluator: Evaluator,
    /// Where the ratio and the gear came from.
    pub chosen_by: ChosenBy,
    /// One row per point run, in index order.
    pub rows: Vec<SweepRow>,
    /// The robust scenario set (empty for a nominal sweep).
    pub robust: Vec<RobustScenario>,
    /// The problem's baseline controller on the same cost: its nominal run, or its
    /// worst case over the robust set.
    pub baseline: Evaluation,
    /// The constraint set's verdict on that run: which constraints the baseline misses.
    pub baseline_verdict: Verdict,
    /// Robust sweep: the baseline's worst scenario (index into `robust`).
    pub baseline_worst_scenario: Option<usize>,
    /// Robust sweep: in how many scenarios the baseline meets every constraint.
    pub baseline_feasible_scenarios: Option<usize>,
    /// Seconds in the grid evaluation alone.
    pub sweep_s: f64,
    /// Seconds in the whole run (ratio, evaluator, robust set, baseline and grid).
    pub wall_time_s: f64,
}

impl SweepRun {
    /// Simulations per second in the grid evaluation (every scenario of every point).
    pub fn simulations_per_s(&self) -> f64 {
        (self.rows.len() * self.robust.len().max(1)) as f64 / self.sweep_s.max(1e-9)
    }
}

/// Runs `job` on `problem`: the evaluator on the job's ratio and gear (see [`choose`]),
/// the robust set when asked, every point of the grid (or shard) and the baseline on the
/// same cost. `observer` sees each point as it finishes.
pub fn run_sweep(
    problem: &Problem,
    job: &SweepJob,
    observer: &dyn SweepObserver,
) -> Result<SweepRun, KersError> {
    let t0 = Instant::now();
    let chosen = choose(problem, job.cft, job.gear)?;
    let (cft, gear) = chosen.args();
    let ev = Evaluator::new(problem, cft, gear, job.metric)?;
    let robust = if job.robust {
        robust_scenarios(problem, &ev)?
    } else {
        Vec::new()
    };
    let ts = Instant::now();
    let rows = sweep(&ev, &job.grid, job.shard, &robust, observer)?;
    let sweep_s = ts.elapsed().as_secs_f64();
    let setups: Vec<SimSetup> = robust.iter().map(|s| s.setup.clone()).collect();
    let worst = if robust.is_empty() {
        None
    } else {
        Some(ev.worst_case_on(&setups, problem.controller())?)
    };
    let judged = worst.map_or(&ev.setup, |w| &setups[w.index]);
    let (baseline, baseline_verdict) = ev.judge(judged, problem.controller())?;
    Ok(SweepRun {
        evaluator: ev,
        chosen_by: chosen.by,
        rows,
        robust,
        baseline,
        baseline_verdict,
        baseline_worst_scenario: worst.map(|w| w.index),
        baseline_feasible_scenarios: worst.map(|w| w.feasible),
        sweep_s,
        wall_time_s: t0.elapsed().as_secs_f64(),
    })
}

/// Watches a sweep (a progress bar), and may stop it. Called from worker threads.
pub trait SweepObserver: Sync {
    /// One grid point has been evaluated.
    fn point_done(&self);
    /// Asked before each point: true stops the sweep with [`KersError::Cancelled`]
    /// (Ctrl-C in the Python package). Never true by default.
    fn cancelled(&self) -> bool {
        false
    }
}

impl SweepObserver for () {
    fn point_done(&self) {}
}

/// Evaluates the grid (or one shard of it, refused past the grid) in parallel; rows in
/// index order. With `robust` scenarios each point is scored by its worst case over them
/// (the cost `tune --robust` minimises), and its row names the worst scenario.
pub fn sweep(
    ev: &Evaluator,
    grid: &Grid,
    shard: Option<Shard>,
    robust: &[RobustScenario],
    observer: &dyn SweepObserver,
) -> Result<Vec<SweepRow>, KersError> {
    let range = match shard {
        Some(s) => s.checked_range(grid.len())?,
        None => 0..grid.len(),
    };
    let setups: Vec<SimSetup> = robust.iter().map(|s| s.setup.clone()).collect();
    range
        .into_par_iter()
        .map(|i| {
            if observer.cancelled() {
                return Err(KersError::Cancelled);
            }
            let g = grid.point(i);
            let g = &g[..grid.axes.len()];
            let c = grid.kind.controller(g);
            let row = if robust.is_empty() {
                SweepRow::new(i, g, &ev.evaluate(&c)?)
            } else {
                let w = ev.worst_case_on(&setups, &c)?;
                SweepRow {
                    worst_scenario: Some(w.index),
                    worst_scenario_factors: Some(robust[w.index].label()),
                    feasible_scenarios: Some(w.feasible),
                    ..SweepRow::new(i, g, &w.evaluation)
                }
            };
            observer.point_done();
            Ok(row)
        })
        .collect()
}

/// Joins shard outputs into the whole grid: rows sorted by index, which must then run
/// 0, 1, ..., n−1 with no gap and no repeat (the shards of one sweep, all of them).
pub fn merge_rows(parts: Vec<Vec<SweepRow>>) -> Result<Vec<SweepRow>, InputError> {
    let mut rows: Vec<SweepRow> = parts.into_iter().flatten().collect();
    rows.sort_by_key(|r| r.index);
    for (i, r) in rows.iter().enumerate() {
        if r.index != i {
            let what = if r.index < i {
                "appears twice"
            } else {
                "is missing"
            };
            return Err(InputError::new(
                "merge",
                format!("grid point {}", r.index.min(i)),
                format!(
                    "every point of the grid exactly once: point {} {what}",
                    r.index.min(i)
                ),
            ));
        }
    }
    Ok(rows)
}

/// The best row: lowest penalised cost in the metric's sense, ties to the lower index.
pub fn best(rows: &[SweepRow], minimise: bool) -> Option<&SweepRow> {
    let key = |r: &SweepRow| if minimise { r.cost } else { -r.cost };
    rows.iter()
        .min_by(|a, b| key(a).total_cmp(&key(b)).then(a.index.cmp(&b.index)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_parse_and_reject() {
        assert_eq!(
            parse_range("--kp", "1:5:5").unwrap(),
            vec![1.0, 2.0, 3.0, 4.0, 5.0]
        );
        let g = parse_range("--kp", "1:100:3:log").unwrap();
        assert!((g[1] - 10.0).abs() < 1e-12);
        for bad in [
            "5:1:3",
            "5:1:0",
            "1:5:0",
            "-1:5:3",
            "1:5",
            "a:5:3",
            "1:5:2.5",
            "0:5:3:log",
            "1:5:1",
        ] {
            assert!(parse_range("--kp", bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn shards_partition_the_grid() {
        for len in [0, 1, 7, 100] {
            for n in 1..6 {
                let mut all = Vec::new();
                for k in 1..=n {
                    all.extend(Shard { k, n }.range(len));
                }
                assert_eq!(all, (0..len).collect::<Vec<_>>());
            }
        }
        assert!(Shard::parse("0/3").is_err() && Shard::parse("4/3").is_err());
    }

    #[test]
    fn more_shards_than_points_are_refused() {
        let s = Shard::parse("5/20").unwrap();
        let e = s.checked_range(10).unwrap_err();
        assert_eq!(e.path, "--shard");
        assert!(
            e.allowed.contains("10 points") && e.allowed.contains("N <= 10"),
            "{e}"
        );
        assert_eq!(
            Shard::parse("10/10").unwrap().checked_range(10).unwrap(),
            9..10
        );
        let grid = Grid::from_ranges(ControllerKind::P, [Some("1:10:10"), None, None]).unwrap();
        assert!(SweepJob::new(grid.clone(), Some(s), None, None, None, false).is_err());
        assert!(SweepJob::new(grid, Some(Shard { k: 5, n: 10 }), None, None, None, false).is_ok());
    }

    #[test]
    fn grids_from_ranges() {
        let g = Grid::from_ranges(ControllerKind::Pi, [Some("1:2:2"), None, None]).unwrap();
        assert_eq!(
            g.axes,
            vec![vec![1.0, 2.0], vec![ControllerKind::Pi.start()[1]]]
        );
        let e =
            Grid::from_ranges(ControllerKind::P, [Some("1:2:2"), Some("1:2:2"), None]).unwrap_err();
        assert_eq!(e.path, "--ki");
        let e = Grid::from_ranges(
            ControllerKind::Pi,
            [Some("1:2:10000000"), Some("1:2:10"), None],
        )
        .unwrap_err();
        assert_eq!(e.path, "--kp/--ki/--kd");
    }

    #[test]
    fn grids_from_explicit_values() {
        let kp = [30.0, 10.0, 20.0];
        let g = Grid::from_axes(
            ControllerKind::Pi,
            [
                Some(AxisSpec::Values(&kp)),
                Some(AxisSpec::Range("1:2:2")),
                None,
            ],
        )
        .unwrap();
        assert_eq!(g.axes, vec![kp.to_vec(), vec![1.0, 2.0]]);
        for bad in [&[][..], &[1.0, -1.0], &[1.0, f64::NAN], &[5.0, 2.0, 5.0]] {
            let e = Grid::from_axes(ControllerKind::P, [Some(AxisSpec::Values(bad)), None, None])
                .unwrap_err();
            assert_eq!(e.path, "--kp", "{e}");
        }
        let e = Grid::from_axes(
            ControllerKind::P,
            [
                Some(AxisSpec::Values(&kp)),
                Some(AxisSpec::Values(&kp)),
                None,
            ],
        )
        .unwrap_err();
        assert_eq!(
            (e.path.as_str(), e.value.as_str()),
            ("--ki", "[30.0, 10.0, 20.0]")
        );
    }

    #[test]
    fn a_cancelling_observer_stops_the_sweep() {
        struct Stop;
        impl SweepObserver for Stop {
            fn point_done(&self) {}
            fn cancelled(&self) -> bool {
                true
            }
        }
        let p = crate::problem::load_problem("charge", &[]).unwrap();
        let grid = Grid::from_ranges(ControllerKind::P, [Some("1:10:10"), None, None]).unwrap();
        let job = SweepJob::new(grid, None, None, None, None, false).unwrap();
        assert!(matches!(
            run_sweep(&p, &job, &Stop),
            Err(KersError::Cancelled)
        ));
        assert_eq!(run_sweep(&p, &job, &()).unwrap().rows.len(), 10);
    }

    #[test]
    fn grid_points_run_kp_outermost() {
        let g = Grid {
            kind: ControllerKind::Pi,
            axes: vec![vec![1.0, 2.0], vec![10.0, 20.0, 30.0]],
        };
        assert_eq!(g.len(), 6);
        assert_eq!(g.point(0)[..2], [1.0, 10.0]);
        assert_eq!(g.point(2)[..2], [1.0, 30.0]);
        assert_eq!(g.point(3)[..2], [2.0, 10.0]);
    }
}
