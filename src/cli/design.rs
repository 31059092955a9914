//! `design`: a design study, one or two problem fields varied over a grid, every point
//! run through solve, tune, simulate or a lap.

use std::path::Path;
use std::process::ExitCode;

use kers_opt::error::{InputError, KersError};
use kers_opt::lap::Strategy;
use kers_opt::report;
use kers_opt::report::design::{design_lines, write_design, DesignSummary};
use kers_opt::study::design::{run_design, Axis, DesignJob, DesignRun, DesignStudy, RunKind};
use kers_opt::tune::job::TuneJob;
use kers_opt::tune::sweep::Shard;
use kers_opt::tune::{ControllerKind, Method, Metric, TuneSettings};

use kers_opt::problem::choice::{parse_choice, parse_index};
use kers_opt::problem::ProblemKind;

use crate::cli::{OutTarget, ResultsCommand, RunArgs};

#[derive(clap::Args)]
pub struct Args {
    /// Built-in problem name (see `kers-opt problems`) or path to a problem JSON file.
    pub problem: String,
    /// An axis: PATH=A:B:N[:log], PATH a problem field as --set takes it (once or twice).
    #[arg(
        long,
        value_name = "PATH=A:B:N[:log]",
        required = true,
        allow_hyphen_values = true
    )]
    pub vary: Vec<String>,
    /// What each point runs: solve (the OCP over the ratios), tune (argmin on the gains),
    /// simulate (one controller), or lap (one strategy's lap of a lap problem).
    #[arg(long, value_enum, default_value_t = RunArg::Solve)]
    pub run: RunArg,
    /// lap: the strategy each point drives (default optimal; none, fcfb, lbp, ls, ideal).
    #[arg(long)]
    pub strategy: Option<String>,
    /// CFT ratio index 0..7 (solve: or all; default: the problem's choices; tune,
    /// simulate: default the optimum's at each point, else scenario.cft_index).
    #[arg(long, allow_hyphen_values = true)]
    pub cft: Option<String>,
    /// Gear 1..7 (solve: or all; default: the problem's choices; tune, simulate: chosen
    /// as the ratio is).
    #[arg(long, allow_hyphen_values = true)]
    pub gear: Option<String>,
    /// tune: the family (p, pi, pid; default pi). simulate: the controller, e.g. p:50
    /// (default: the problem's).
    #[arg(long)]
    pub controller: Option<String>,
    /// tune: nelder-mead (the default) or pso.
    #[arg(long)]
    pub method: Option<String>,
    /// tune and simulate: what a point is scored by (default: the objective, or
    /// event-time).
    #[arg(long)]
    pub metric: Option<String>,
    /// Run part K of N of the study (whole chains, in order; N at most the number of
    /// chains).
    #[arg(long, value_name = "K/N", allow_hyphen_values = true)]
    pub shard: Option<String>,
    /// solve: also solve every point from the cold start, to measure what continuation
    /// saved and check that it changed no status (twice the work).
    #[arg(long)]
    pub compare_cold: bool,
    /// Override a problem field by its JSON path, for every point, e.g. --set
    /// constraints.rate_limit=null
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[command(flatten)]
    pub output: RunArgs,
}

/// What each point of a study runs.
#[derive(clap::ValueEnum, Clone, Copy, PartialEq, Eq, Debug)]
pub enum RunArg {
    Solve,
    Tune,
    Simulate,
    Lap,
}

impl ResultsCommand for Args {
    fn out_target(&self) -> OutTarget<'_> {
        self.output.out.target()
    }
    fn inputs(&self) -> Vec<&Path> {
        kers_opt::problem::problem_file(&self.problem)
            .into_iter()
            .collect()
    }
}

pub fn run(a: Args) -> Result<ExitCode, KersError> {
    let axes: Vec<Axis> = a
        .vary
        .iter()
        .map(|s| Axis::parse(s))
        .collect::<Result<_, _>>()?;
    let base = kers_opt::problem::load_problem(&a.problem, &a.set)?;
    let run = design_run(&a, &base)?;
    let shard = a.shard.as_deref().map(Shard::parse).transpose()?;
    let job = DesignJob::new(axes, run, shard, a.compare_cold)?;
    let study = DesignStudy::new(&a.problem, &a.set, job)?;
    let mut out = a.open_for("design", &base)?;
    let progress = a.output.progress(
        Some(study.points() as u64),
        &format!("design {}", base.name()),
        "points",
    );
    let result = run_design(&study, &progress.bar())?;
    progress.finish();
    let summary = DesignSummary::new(&study, result)?;
    write_design(&out, &summary)?;
    out.commit()?;
    if a.output.json.json {
        print!("{}", report::to_json(&summary)?);
    } else {
        for l in design_lines(&summary) {
            println!("{l}");
        }
        println!(
            "{:.3} s on {} threads; wrote {}",
            summary.timing.wall_time_s,
            summary.timing.threads,
            out.path.display()
        );
    }
    // As solve and tune: nothing solved (or no gains met the constraints) is exit 3,
    // with the results written and marked as such.
    if summary.best.is_none() && summary.run != RunKind::Simulate {
        eprintln!(
            "error: no point {} (results written, marked as such)",
            match summary.run {
                RunKind::Solve => "solved",
                RunKind::Lap => "ran its lap",
                _ => "met the constraints",
            }
        );
        return Ok(ExitCode::from(3));
    }
    Ok(ExitCode::SUCCESS)
}

/// What every point runs, from the flags, refusing those the run does not take.
fn design_run(a: &Args, base: &kers_opt::problem::Problem) -> Result<DesignRun, KersError> {
    if a.run != RunArg::Lap {
        if base.kind() == ProblemKind::Lap {
            return Err(InputError::new(
                "--run",
                a.run.name(),
                format!(
                    "lap: {0} is a lap problem, and each point then runs its lap, as \
                     `kers-opt lap {0}` does",
                    base.name()
                ),
            )
            .into());
        }
        refuse_unused(
            "--strategy",
            a.strategy.is_some(),
            a.run.name(),
            "lap takes it",
        )?;
    }
    if a.run != RunArg::Tune {
        refuse_unused(
            "--method",
            a.method.is_some(),
            a.run.name(),
            "tune takes it",
        )?;
    }
    let params = &base.file().params;
    let (n_cft, n_gear) = (params.cft_ratios.len(), params.gear_ratios.len());
    Ok(match a.run {
        RunArg::Lap => lap_run(a)?,
        RunArg::Solve => {
            for (flag, given) in [
                ("--controller", a.controller.is_some()),
                ("--metric", a.metric.is_some()),
            ] {
                refuse_unused(flag, given, "solve", TUNE_SIMULATE)?;
            }
            DesignRun::Solve {
                cft: parse_choice("--cft", a.cft.as_deref(), 0, n_cft)?,
                gear: parse_choice("--gear", a.gear.as_deref(), 1, n_gear)?,
            }
        }
        RunArg::Tune => DesignRun::Tune(TuneJob {
            kind: a
                .controller
                .as_deref()
                .unwrap_or("pi")
                .parse::<ControllerKind>()?,
            settings: TuneSettings::new(
                a.method
                    .as_deref()
                    .unwrap_or("nelder-mead")
                    .parse::<Method>()?,
            ),
            metric: metric(a)?,
            cft: one("--cft", a.cft.as_deref(), 0, n_cft)?,
            gear: one("--gear", a.gear.as_deref(), 1, n_gear)?,
            robust: false,
        }),
        RunArg::Simulate => DesignRun::Simulate {
            controller: match &a.controller {
                Some(c) => c.parse()?,
                None => base.controller().clone(),
            },
            metric: metric(a)?,
            cft: one("--cft", a.cft.as_deref(), 0, n_cft)?,
            gear: one("--gear", a.gear.as_deref(), 1, n_gear)?,
        },
    })
}

/// `--run lap`: one strategy's lap at every point; the lap picks ratios and gears.
fn lap_run(a: &Args) -> Result<DesignRun, KersError> {
    for (flag, given, why) in [
        ("--cft", a.cft.is_some(), "the lap chooses ratios itself"),
        ("--gear", a.gear.is_some(), "the lap chooses gears itself"),
        (
            "--controller",
            a.controller.is_some(),
            "the lap drives --strategy",
        ),
        (
            "--metric",
            a.metric.is_some(),
            "a lap is scored by its lap time",
        ),
    ] {
        refuse_unused(flag, given, "lap", why)?;
    }
    Ok(DesignRun::Lap {
        strategy: a
            .strategy
            .as_deref()
            .unwrap_or("optimal")
            .parse::<Strategy>()?,
    })
}

impl RunArg {
    fn name(self) -> &'static str {
        match self {
            RunArg::Solve => "solve",
            RunArg::Tune => "tune",
            RunArg::Simulate => "simulate",
            RunArg::Lap => "lap",
        }
    }
}

fn metric(a: &Args) -> Result<Option<Metric>, InputError> {
    a.metric.as_deref().map(str::parse).transpose()
}

/// `--cft`/`--gear` of tune and simulate: one index (no `all`).
fn one(flag: &str, v: Option<&str>, lo: usize, n: usize) -> Result<Option<usize>, InputError> {
    parse_index(flag, v, lo, n).map_err(|mut e| {
        e.allowed.push_str(" (all only with --run solve)");
        e
    })
}

/// Who takes --controller and --metric.
const TUNE_SIMULATE: &str = "tune and simulate take it";

fn refuse_unused(flag: &str, given: bool, run: &str, why: &str) -> Result<(), InputError> {
    if given {
        return Err(InputError::new(
            flag,
            "given",
            format!("not with --run {run} ({why})"),
        ));
    }
    Ok(())
}
