//! `lap`: the KERS over a lap of a race line, driven by each strategy asked for.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use kers_opt::error::{InputError, KersError};
use kers_opt::lap::track::BUILT_IN;
use kers_opt::lap::{self, Mode, Strategy};
use kers_opt::problem::lap::load_lap_problem;
use kers_opt::problem::{self, Problem};
use kers_opt::report;

use crate::cli::{OutTarget, ResultsCommand, RunArgs};

#[derive(clap::Args)]
pub struct Args {
    /// Built-in lap problem (lap) or path to a lap problem JSON file.
    pub problem: String,
    /// Race line: a built-in name (monza, spa, ...; kers-opt problems lists them) or the
    /// path of a CSV file of x, y in metres; default: the problem's lap.track.
    #[arg(long, value_name = "NAME|FILE")]
    pub track: Option<String>,
    /// Strategies to run: optimal, none, fcfb, lbp, ls, ideal or all; several times or
    /// comma-separated (default all). The lap without the KERS is always computed as the
    /// reference.
    #[arg(long, value_name = "STRATEGY", value_delimiter = ',')]
    pub strategy: Vec<String>,
    /// race (periodic: the flywheel's state at the line is the same at the lap's start
    /// and end) or qualifying (a flying lap started with the flywheel at
    /// lap.qualifying_flywheel_fraction); default: the problem's lap.mode.
    #[arg(long, value_parser = ["race", "qualifying"])]
    pub mode: Option<String>,
    /// Override a problem field by its JSON path, e.g. --set lap.energy_per_lap_j=300000
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[command(flatten)]
    pub run: RunArgs,
}

/// The command's arguments with the race line the run reads, once the problem is loaded.
struct LapRun<'a> {
    args: &'a Args,
    track_file: Option<PathBuf>,
}

impl ResultsCommand for LapRun<'_> {
    fn out_target(&self) -> OutTarget<'_> {
        self.args.run.out.target()
    }
    fn inputs(&self) -> Vec<&Path> {
        problem::problem_file(&self.args.problem)
            .into_iter()
            .chain(self.track_file.as_deref())
            .collect()
    }
}

/// The strategies of `--strategy` (every one when none is given), refused by name.
pub fn strategies(given: &[String]) -> Result<Vec<Strategy>, InputError> {
    if given.is_empty() {
        return Ok(Strategy::ALL.to_vec());
    }
    let mut out = Vec::new();
    for s in given {
        match s.trim() {
            "all" => out.extend(Strategy::ALL),
            name => out.push(name.parse().map_err(|e: InputError| {
                InputError::new(
                    e.path,
                    e.value,
                    format!("{}, or all (several: a,b)", e.allowed),
                )
            })?),
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

fn mode(given: Option<&str>) -> Option<Mode> {
    match given? {
        "qualifying" => Some(Mode::Qualifying),
        _ => Some(Mode::Race),
    }
}

/// The race line as a file the run reads: the spec when it is no built-in name.
fn track_file(spec: &str) -> Option<PathBuf> {
    (!BUILT_IN.iter().any(|(n, _)| *n == spec)).then(|| PathBuf::from(spec))
}

pub fn run(a: Args) -> Result<ExitCode, KersError> {
    let strategies = strategies(&a.strategy)?;
    let problem: Problem = load_lap_problem(&a.problem, &a.set, mode(a.mode.as_deref()))?;
    let lap_problem = problem.lap(a.track.as_deref())?;
    let target = LapRun {
        args: &a,
        track_file: track_file(&lap_problem.settings().track),
    };
    let mut out = target.open_for("lap", &problem)?;
    let progress = a.run.progress(
        None,
        &format!("lap {} on {}", problem.name(), lap_problem.track().name()),
        "speed profile",
    );
    let result = lap::run(&lap_problem, &strategies, &progress.bar())?;
    progress.finish();
    report::lap::write_lap(
        &out,
        &result,
        problem.provenance(),
        &problem.file().params.cft_ratios,
    )?;
    out.commit()?;
    if a.run.json.json {
        print!(
            "{}",
            report::to_json(&report::lap::LapJson {
                result: &result,
                provenance: problem.provenance(),
            })?
        );
    } else {
        for l in report::lap::summary_lines(&result) {
            println!("{l}");
        }
        println!("wrote {}", out.path.display());
    }
    Ok(ExitCode::SUCCESS)
}
