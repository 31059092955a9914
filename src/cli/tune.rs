//! `tune` and `sweep`: argument handling, progress bars (observers) and printing.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use kers_opt::error::KersError;
use kers_opt::report::tuning::{
    tune_line, write_sweep, write_tune, AxisSummary, BaselinePoint, SweepBest, SweepSummary,
    SweepTiming, GAIN_NAMES,
};
use kers_opt::report::{self, OutDir, OutPolicy};
use kers_opt::tune::job::{run_tune, TuneJob};
use kers_opt::tune::optimise::{robust_scenarios, TuneObserver};
use kers_opt::tune::sweep::{self, parse_range, Grid, Shard, SweepObserver};
use kers_opt::tune::{ControllerKind, Evaluator, Method, Metric, TuneSettings};

fn bar(len: Option<u64>, quiet: bool, msg: &str) -> ProgressBar {
    let pb = match len {
        Some(n) => ProgressBar::new(n),
        None => ProgressBar::new_spinner(),
    };
    if quiet || !std::io::stderr().is_terminal() {
        pb.set_draw_target(ProgressDrawTarget::hidden());
    }
    let style = match len {
        Some(_) => "{msg} [{bar:40}] {pos}/{len} ({per_sec}, eta {eta})",
        None => "{spinner} {msg} {wide_msg}",
    };
    if let Ok(s) = ProgressStyle::with_template(style) {
        pb.set_style(s.progress_chars("=> "));
    }
    pb.set_message(msg.to_string());
    pb
}

struct BarObserver(ProgressBar);

impl SweepObserver for BarObserver {
    fn point_done(&self) {
        self.0.inc(1);
    }
}

impl TuneObserver for BarObserver {
    fn iteration(&self, iteration: u64, best_cost: f64, simulations: usize) {
        self.0.set_message(format!(
            "iteration {iteration}: best cost {best_cost:.6}, {simulations} simulations"
        ));
        self.0.tick();
    }
}

#[derive(clap::Args)]
pub struct TuneArgs {
    #[command(flatten)]
    pub target: crate::ProblemChoice,
    /// Controller family: p, pi or pid.
    #[arg(long)]
    pub controller: String,
    /// nelder-mead (bounded log-gains) or pso (seeded, bounds on log-gains).
    #[arg(long, default_value = "nelder-mead")]
    pub method: String,
    /// Minimise the worst case over the robust scenario set.
    #[arg(long)]
    pub robust: bool,
    /// Cost for a problem without an objective (see below); default event-time.
    #[arg(long)]
    pub metric: Option<String>,
    /// PSO seed (the run is deterministic for a seed).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Iteration limit of the argmin solver (default 200 for nelder-mead, 40 for pso).
    #[arg(long)]
    pub max_iterations: Option<u64>,
    /// Search bounds, e.g. kp=1:5000,ki=0.01:100 (default kp 1:2000, ki 0.01:2000,
    /// kd 1e-4:10). A gain that ends on a bound is flagged: widen the bound and tune again.
    #[arg(long, value_name = "GAIN=LO:HI,...")]
    pub bounds: Option<String>,
    #[command(flatten)]
    pub out: crate::OutArgs,
    /// Print tune.json on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress display on stderr.
    #[arg(long)]
    pub quiet: bool,
}

pub fn cmd_tune(a: TuneArgs) -> Result<ExitCode, KersError> {
    let problem = a.target.load()?;
    let kind: ControllerKind = a.controller.parse()?;
    let method: Method = a.method.parse()?;
    let metric: Option<Metric> = a.metric.as_deref().map(str::parse).transpose()?;
    let max_iterations = a.max_iterations.unwrap_or(match method {
        Method::NelderMead => 200,
        Method::Pso => 40,
    });
    if max_iterations == 0 {
        return Err(kers_opt::InputError::new("--max-iterations", "0", "at least 1").into());
    }
    let mut out = a.out.open(
        "tune",
        || crate::results_dir(problem.name(), "tune"),
        &crate::problem_input(&a.target.problem),
    )?;
    let bounds = a
        .bounds
        .as_deref()
        .map(|b| kers_opt::tune::gains::parse_bounds(kind, b))
        .transpose()?;
    let job = TuneJob {
        kind,
        settings: TuneSettings {
            method,
            seed: a.seed,
            max_iterations,
            bounds,
            ..TuneSettings::default()
        },
        metric,
        cft: a.target.cft,
        gear: a.target.gear,
        robust: a.robust,
    };
    let pb = bar(None, a.quiet, &format!("tuning {kind} with {method}"));
    let r = run_tune(&problem, &job, Arc::new(BarObserver(pb.clone())))?;
    pb.finish_and_clear();
    write_tune(&out, &r)?;
    out.commit()?;
    if a.json {
        print!("{}", report::to_json(&r)?);
    } else {
        println!("{}", tune_line(&r));
        println!(
            "ratio cft {} (tau_k = {:.4}), gear {}; {} simulations, {} iterations ({}), {:.2} s",
            r.cft_index,
            r.tau_k,
            r.gear,
            r.run.simulations,
            r.run.iterations,
            r.run.termination,
            r.timing.wall_time_s
        );
        if let Some(rr) = &r.robust_report {
            println!(
                "robust set ({n} scenarios: mu_d ±20 %, mass ±5 %, v0 ±10 %): the robust tuning ({}) meets every constraint in {} of {n}, the nominal tuning ({}) in {} of {n}; worst-case tuner's cost (objective plus penalties) {:.6} against {:.6} {}",
                rr.robust_gains,
                rr.robust_tuning_feasible_scenarios,
                rr.nominal_gains,
                rr.nominal_tuning_feasible_scenarios,
                rr.robust_tuning_worst_cost,
                rr.nominal_tuning_worst_cost,
                r.unit,
                n = rr.scenarios.len(),
            );
        }
        println!("wrote {}", out.path.display());
    }
    if r.feasible && r.run.converged {
        Ok(ExitCode::SUCCESS)
    } else if r.feasible {
        eprintln!(
            "error: Nelder–Mead stopped at its iteration limit ({} iterations) before its \
             simplex converged: the gains may not be the best (raise --max-iterations); \
             results written, marked as such",
            r.run.iterations
        );
        Ok(ExitCode::from(3))
    } else {
        eprintln!(
            "error: no gains meet the constraints: {}{} (results written, marked as such)",
            r.constraints.summary(),
            r.diagnosis
                .as_ref()
                .map_or(String::new(), |d| format!("; {d}"))
        );
        Ok(ExitCode::from(3))
    }
}

#[derive(clap::Args)]
pub struct SweepArgs {
    #[command(flatten)]
    pub target: crate::ProblemChoice,
    /// Controller family: p, pi or pid.
    #[arg(long)]
    pub controller: String,
    /// K_p range A:B:N[:log].
    #[arg(long)]
    pub kp: String,
    /// K_i range (pi, pid).
    #[arg(long)]
    pub ki: Option<String>,
    /// K_d range (pid).
    #[arg(long)]
    pub kd: Option<String>,
    /// What to rank by (default: the objective, or event-time).
    #[arg(long)]
    pub metric: Option<String>,
    /// Run part K of N of the grid (deterministic contiguous blocks).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Score each point by its worst case over the robust scenario set of `tune --robust`
    /// (mu_d ±20 %, mass ±5 %, v0 ±10 %: 27 runs per point).
    #[arg(long)]
    pub robust: bool,
    #[command(flatten)]
    pub out: crate::OutArgs,
    /// Print sweep.json on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

pub fn cmd_sweep(a: SweepArgs) -> Result<ExitCode, KersError> {
    let t0 = Instant::now();
    let problem = a.target.load()?;
    let kind: ControllerKind = a.controller.parse()?;
    let metric: Option<Metric> = a.metric.as_deref().map(str::parse).transpose()?;
    let start = kind.start();
    let mut axes = vec![parse_range("--kp", &a.kp)?];
    for (k, (flag, v)) in [("--ki", &a.ki), ("--kd", &a.kd)].into_iter().enumerate() {
        match (v, k + 1 < kind.dim()) {
            (Some(s), true) => axes.push(parse_range(flag, s)?),
            (None, true) => axes.push(vec![start[k + 1]]),
            (Some(s), false) => {
                return Err(kers_opt::InputError::new(
                    flag,
                    s.as_str(),
                    format!("only with a controller that has that gain (this is {kind})"),
                )
                .into())
            }
            (None, false) => {}
        }
    }
    let grid = Grid { kind, axes };
    if grid.len() > sweep::MAX_POINTS {
        return Err(kers_opt::InputError::new(
            "--kp/--ki/--kd",
            grid.len().to_string(),
            format!("at most {} grid points", sweep::MAX_POINTS),
        )
        .into());
    }
    let shard = a.shard.as_deref().map(Shard::parse).transpose()?;
    let mut out = a.out.open(
        "sweep",
        || crate::results_dir(problem.name(), "sweep"),
        &crate::problem_input(&a.target.problem),
    )?;
    let ev = Evaluator::new(&problem, a.target.cft, a.target.gear, metric)?;
    let robust = if a.robust {
        robust_scenarios(&problem, &ev)?
    } else {
        Vec::new()
    };
    let robust_setups: Vec<_> = robust.iter().map(|s| s.setup.clone()).collect();
    let n_run = shard.map_or(grid.len(), |s| s.range(grid.len()).len());
    let pb = bar(Some(n_run as u64), a.quiet, "sweep");
    let ts = Instant::now();
    let rows = sweep::sweep(&ev, &grid, shard, &robust_setups, &BarObserver(pb.clone()))?;
    let sweep_s = ts.elapsed().as_secs_f64();
    pb.finish_and_clear();
    let base_e = if robust_setups.is_empty() {
        *ev.baseline()
    } else {
        ev.worst_on(&robust_setups, problem.controller())?.1
    };
    let p = ev.plant();
    let summary = SweepSummary {
        problem: problem.name().to_string(),
        provenance: problem.provenance().clone(),
        controller: kind.name().into(),
        metric: ev.spec.label.into(),
        unit: ev.spec.unit.into(),
        sense: ev.sense(),
        cft_index: p.cft_index,
        gear: p.gear,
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
        points: rows.len(),
        shard,
        robust_set: robust
            .iter()
            .map(|s| [s.friction_factor, s.mass_factor, s.speed_factor])
            .collect(),
        best: SweepBest::of(&rows, ev.spec.minimise),
        baseline: BaselinePoint {
            controller: problem.controller().to_string(),
            value: base_e.value,
            cost: base_e.cost,
        },
        timing: SweepTiming {
            wall_time_s: t0.elapsed().as_secs_f64(),
            threads: rayon::current_num_threads(),
            simulations_per_s: (rows.len() * robust_setups.len().max(1)) as f64 / sweep_s.max(1e-9),
        },
    };
    write_sweep(&out, &grid, &rows, &summary)?;
    out.commit()?;
    if a.json {
        print!("{}", report::to_json(&summary)?);
    } else {
        match &summary.best {
            Some(b) => println!(
                "best of {} points: {} = {:.6} {} at {}; {} gives {:.6} {}",
                summary.points,
                summary.metric,
                b.value,
                summary.unit,
                b.gains,
                summary.baseline.controller,
                summary.baseline.value,
                summary.unit
            ),
            None => println!("no points"),
        }
        println!(
            "{:.3} s on {} threads ({:.0} simulations/s)",
            summary.timing.wall_time_s, summary.timing.threads, summary.timing.simulations_per_s
        );
        println!("wrote {}", out.path.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// `merge OUT SHARD...`: joins the `sweep.csv`/`sweep.json` of shard folders.
pub fn cmd_merge(
    out: PathBuf,
    shards: &[PathBuf],
    json: bool,
    force: bool,
) -> Result<ExitCode, KersError> {
    use kers_opt::tune::sweep::{merge_rows, SweepRow};
    let inputs: Vec<&std::path::Path> = shards.iter().map(PathBuf::as_path).collect();
    let mut out = OutDir::create(
        out,
        &OutPolicy {
            option: "OUT",
            command: "merge",
            force,
            inputs: &inputs,
        },
    )?;
    let bad = |p: &std::path::Path, e: String| KersError::Parse(format!("{}: {e}", p.display()));
    let mut parts = Vec::new();
    let mut summaries = Vec::new();
    for d in shards {
        let csv_path = d.join("sweep.csv");
        let mut rd =
            csv::Reader::from_path(&csv_path).map_err(|e| bad(&csv_path, e.to_string()))?;
        let rows: Vec<SweepRow> = rd
            .deserialize()
            .collect::<Result<_, _>>()
            .map_err(|e| bad(&csv_path, e.to_string()))?;
        parts.push(rows);
        let jp = d.join("sweep.json");
        let text = std::fs::read_to_string(&jp).map_err(|e| bad(&jp, e.to_string()))?;
        summaries.push(
            serde_json::from_str::<SweepSummary>(&text).map_err(|e| bad(&jp, e.to_string()))?,
        );
    }
    let rows = merge_rows(parts)?;
    let summary = SweepSummary::merged(&summaries, &rows)?;
    let grid = summary.grid(&rows)?;
    write_sweep(&out, &grid, &rows, &summary)?;
    out.commit()?;
    if json {
        print!("{}", report::to_json(&summary)?);
    } else {
        println!(
            "merged {} shards, {} points; wrote {}",
            shards.len(),
            rows.len(),
            out.path.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
