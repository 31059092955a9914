//! `sweep`: a grid of gains evaluated in parallel (or one shard of it).

use std::path::Path;
use std::process::ExitCode;

use kers_opt::error::KersError;
use kers_opt::report;
use kers_opt::report::tuning::{sweep_line, write_sweep, SweepSummary};
use kers_opt::tune::sweep::{run_sweep, Grid, Shard, SweepJob};
use kers_opt::tune::{ControllerKind, Metric};

use crate::cli::{Loaded, OutTarget, ProblemChoice, ResultsCommand, RunArgs};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub target: ProblemChoice,
    /// Controller family: p, pi or pid.
    #[arg(long)]
    pub controller: String,
    /// K_p range A:B:N[:log].
    #[arg(long, allow_hyphen_values = true)]
    pub kp: String,
    /// K_i range (pi, pid).
    #[arg(long, allow_hyphen_values = true)]
    pub ki: Option<String>,
    /// K_d range (pid).
    #[arg(long, allow_hyphen_values = true)]
    pub kd: Option<String>,
    /// What to rank by (default: the objective, or event-time).
    #[arg(long)]
    pub metric: Option<String>,
    /// Run part K of N of the grid (deterministic contiguous blocks; N at most the number
    /// of grid points).
    #[arg(long, value_name = "K/N", allow_hyphen_values = true)]
    pub shard: Option<String>,
    /// Score each point by its worst case over the robust scenario set of `tune --robust`
    /// (mu_d ±20 %, mass ±5 %, v0 ±10 %: 27 runs per point).
    #[arg(long)]
    pub robust: bool,
    #[command(flatten)]
    pub run: RunArgs,
}

impl ResultsCommand for Args {
    fn out_target(&self) -> OutTarget<'_> {
        self.run.out.target()
    }
    fn inputs(&self) -> Vec<&Path> {
        self.target.inputs()
    }
}

pub fn run(a: Args) -> Result<ExitCode, KersError> {
    let Loaded { problem, cft, gear } = a.target.load()?;
    let kind: ControllerKind = a.controller.parse()?;
    let metric: Option<Metric> = a.metric.as_deref().map(str::parse).transpose()?;
    let grid = Grid::from_ranges(
        kind,
        [Some(&a.kp), a.ki.as_ref(), a.kd.as_ref()].map(|r| r.map(String::as_str)),
    )?;
    let shard = a.shard.as_deref().map(Shard::parse).transpose()?;
    let job = SweepJob::new(grid, shard, metric, cft, gear, a.robust)?;
    let mut out = a.open_for("sweep", &problem)?;
    let progress = a.run.progress(
        Some(job.indices().len() as u64),
        &format!("sweep {}", problem.name()),
        "points",
    );
    let run = run_sweep(&problem, &job, &progress.bar())?;
    progress.finish();
    let summary = SweepSummary::new(&problem, &job, &run);
    write_sweep(&out, job.grid(), &run.rows, &summary)?;
    out.commit()?;
    if a.run.json.json {
        print!("{}", report::to_json(&summary)?);
    } else {
        println!("{}", sweep_line(&summary));
        println!(
            "{:.3} s on {} threads ({:.0} simulations/s)",
            summary.timing.wall_time_s, summary.timing.threads, summary.timing.simulations_per_s
        );
        println!("wrote {}", out.path.display());
    }
    Ok(ExitCode::SUCCESS)
}
