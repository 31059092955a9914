//! `closed-loop`: every controller in the same sampled loop against the true plants of a
//! scenario set; `closed_loop.md`, `closed_loop.csv`, `closed_loop.json` and plots.

use std::path::Path;
use std::process::ExitCode;

use kers_opt::control::SAMPLE_MS_RULE;
use kers_opt::control::{LoopSettings, MissPolicy, ScenarioSet};
use kers_opt::error::{InputError, KersError};
use kers_opt::problem::choice::parse_whole;
use kers_opt::report;
use kers_opt::report::closed_loop::{table, write_closed_loop};
use kers_opt::study::closed_loop::{parse_controllers, run_closed_loop_observed, ClosedLoopJob};

use crate::cli::{Loaded, OutTarget, ProblemChoice, ResultsCommand, RunArgs};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub target: ProblemChoice,
    /// Controllers: all, or specs separated by ';' (open-loop, ff+pi, tuned-p, tuned-pi,
    /// tuned-pid, robust-pi, mpc, mpc+estimator, p:50, pi:50,1, ...).
    #[arg(long, default_value = "all")]
    pub controller: String,
    /// The true plants: nominal, robust (mu_d ±20 %, mass ±5 %, trigger speed ±10 %: 27),
    /// robust+noise (the same with speed-sensor noise of 0.05 rad/s on the wheel and
    /// 0.5 rad/s on the flywheel), or a scenario file (see the help's end).
    #[arg(long, default_value = "robust")]
    pub scenarios: String,
    /// Sample period of the controller, ms (0.01 to 50).
    #[arg(long, default_value = "1", allow_hyphen_values = true)]
    pub sample_ms: String,
    /// A one-sample computation delay: the command from sample k acts from sample k + 1.
    #[arg(long)]
    pub delay: bool,
    /// Seed of the speed-sensor noise (a scenario file sets its size).
    #[arg(long, default_value = "1", allow_hyphen_values = true)]
    pub seed: String,
    /// For the mpc and mpc+estimator controllers (the others solve no QP): what a sample
    /// does when the real-time step (the last sample's active set, repaired by at most 5
    /// changes, then at most 10 changes of the dual active-set method, one factorisation
    /// each) does not solve its QP. hold: keep following the previous plan, shifted by
    /// the period, and solve no QP in that sample, so that every sample's work is
    /// bounded; the plan goes stale while the misses last. solve: hand that QP to
    /// clarabel, a fresh plan at a compute time of milliseconds for those samples. The
    /// table's "QP missed" column counts them.
    #[arg(long, value_enum, default_value_t = OnMiss::Hold)]
    pub mpc_on_miss: OnMiss,
    #[command(flatten)]
    pub run: RunArgs,
}

impl ResultsCommand for Args {
    fn out_target(&self) -> OutTarget<'_> {
        self.run.out.target()
    }
    fn inputs(&self) -> Vec<&Path> {
        let mut v = self.target.inputs();
        v.extend(ScenarioSet::file(&self.scenarios));
        v
    }
}

/// `--mpc-on-miss`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum OnMiss {
    Hold,
    Solve,
}

pub fn run(a: Args) -> Result<ExitCode, KersError> {
    let Loaded { problem, cft, gear } = a.target.load()?;
    problem.goal()?;
    let sample_ms = match a.sample_ms.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => v,
        _ => return Err(InputError::new("--sample-ms", &a.sample_ms, SAMPLE_MS_RULE).into()),
    };
    let settings = LoopSettings::default()
        .with_sample_s(sample_ms * 1e-3)?
        .with_delay(a.delay)
        .with_seed(parse_whole("--seed", &a.seed, 0, None)?)
        .with_on_miss(match a.mpc_on_miss {
            OnMiss::Hold => MissPolicy::Hold,
            OnMiss::Solve => MissPolicy::Solve,
        });
    let job = ClosedLoopJob {
        controllers: parse_controllers(&problem, &a.controller)?,
        cft,
        gear,
        scenarios: ScenarioSet::parse(&a.scenarios)?,
        settings,
    };
    let mut out = a.open_for("closed-loop", &problem)?;
    let progress = a.run.progress(
        None,
        &format!("closed-loop {}", problem.name()),
        "nominal optimum",
    );
    let study = run_closed_loop_observed(&problem, &job, &progress.bar())?;
    progress.finish();
    write_closed_loop(&out, &study)?;
    out.commit()?;
    if a.run.json.json {
        print!("{}", report::to_json(&study)?);
    } else {
        print!("{}", table(&study));
        println!("wrote {}", out.path.display());
    }
    Ok(ExitCode::SUCCESS)
}
