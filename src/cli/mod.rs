//! The commands, one module each (`run` takes the parsed arguments, calls the library and
//! prints), and what they share: the output options, PROBLEM with `--cft`/`--gear`, the
//! default results folder and the progress display.

pub mod closed_loop;
pub mod compare;
pub mod design;
pub mod init;
pub mod lap;
pub mod merge;
pub mod pareto;
pub mod problems;
pub mod progress;
pub mod report;
pub mod schema;
pub mod signals;
pub mod simulate;
pub mod solve;
pub mod r#static;
pub mod sweep;
pub mod tune;

use std::path::{Path, PathBuf};

use kers_opt::error::{InputError, KersError};
use kers_opt::problem::{self, Problem};
use kers_opt::report::{OutDir, OutPolicy};

/// An option whose value may start with '-' (so that `--cft -1` meets its own range
/// check) would take the next option as its value (`--cft --out x`): the message for
/// that, naming both, or None.
pub fn option_taken_as_value(cmd: &clap::Command, args: &[std::ffi::OsString]) -> Option<String> {
    let mut takes_hyphen = Vec::new();
    let mut cmd = cmd;
    for (i, arg) in args.iter().enumerate().skip(1) {
        let Some(arg) = arg.to_str() else { continue };
        if let Some(sub) = cmd.find_subcommand(arg) {
            cmd = sub;
            takes_hyphen.extend(
                sub.get_arguments()
                    .filter(|a| a.is_allow_hyphen_values_set())
                    .filter_map(|a| a.get_long()),
            );
            continue;
        }
        let Some(name) = arg.strip_prefix("--") else {
            continue;
        };
        let next = args.get(i + 1).and_then(|n| n.to_str());
        if let Some(next) = next.filter(|n| n.starts_with("--") && takes_hyphen.contains(&name)) {
            return Some(format!(
                "--{name} has no value: {next} follows it (a value that starts with '-' is \
                 written --{name}=VALUE)"
            ));
        }
    }
    None
}

/// `--force`, declared once for every command that writes a results folder.
#[derive(clap::Args)]
pub struct ForceArg {
    /// Replace the output folder even if it is not empty and kers-opt did not write it (it
    /// has no .kers-opt marker): everything in it is deleted. Never the root, home or
    /// current folder, nor one that holds them.
    #[arg(long)]
    pub force: bool,
}

/// The results folder of a command: `--out` and `--force`.
#[derive(clap::Args)]
pub struct OutArgs {
    /// Output folder, replaced whole by a successful run; default: the folder named at the
    /// end of this help (results/...).
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub force: ForceArg,
}

/// `--json`, declared once for every command that writes a JSON summary.
#[derive(clap::Args)]
pub struct JsonArg {
    /// Print the run's JSON (the .json file it writes, named at the end of this help) on
    /// stdout instead of the text summary.
    #[arg(long)]
    pub json: bool,
}

/// `--quiet`, declared once for every command that can run long.
#[derive(clap::Args)]
pub struct QuietArg {
    /// No progress display on stderr. (It shows only when stderr is a terminal, and only
    /// once a run has lasted a second; never on a pipe or in a file.)
    #[arg(long)]
    pub quiet: bool,
}

/// The output options of a command that writes a results folder and can run long
/// (solve, compare, pareto, tune, sweep): `--out`, `--force`, `--json`, `--quiet`.
#[derive(clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub out: OutArgs,
    #[command(flatten)]
    pub json: JsonArg,
    #[command(flatten)]
    pub quiet: QuietArg,
}

impl RunArgs {
    /// The progress display of `label`, hidden with `--quiet` (`len`: a bar of that many
    /// steps; `None`: a spinner showing `what` is under way).
    pub fn progress(&self, len: Option<u64>, label: &str, what: &str) -> progress::Progress {
        progress::Progress::new(len, self.quiet.quiet, label, what)
    }
}

/// Where a command's results folder goes: the folder named (`--out`, merge's OUT) or the
/// default, the option that names it (for messages) and `--force`.
pub struct OutTarget<'a> {
    pub path: Option<&'a Path>,
    pub option: &'static str,
    pub force: bool,
}

impl OutArgs {
    /// `--out` and `--force` as a [`ResultsCommand`] returns them.
    pub fn target(&self) -> OutTarget<'_> {
        OutTarget {
            path: self.out.as_deref(),
            option: "--out",
            force: self.force.force,
        }
    }
}

/// A command that writes a results folder. The folder is opened only through
/// [`ResultsCommand::open`], which refuses a folder that holds any of the command's
/// [`inputs`](ResultsCommand::inputs) (replacing the folder whole would delete them): each
/// command lists, beside its arguments, every file its run reads.
pub trait ResultsCommand {
    /// The command's results folder as given on the command line.
    fn out_target(&self) -> OutTarget<'_>;

    /// Every file or folder the run reads (a problem file, a scenario file, shard
    /// folders), as named on the command line; built-in names and keywords are not files.
    fn inputs(&self) -> Vec<&Path>;

    /// Checks and stages the results folder of `command`: the one named, or `default()`.
    /// Before any work; refusals are bad input and write nothing (see [`OutDir::create`]).
    fn open(
        &self,
        command: &str,
        default: impl FnOnce() -> Result<PathBuf, KersError>,
    ) -> Result<OutDir, KersError> {
        let target = self.out_target();
        let path = match target.path {
            Some(p) => p.to_path_buf(),
            None => default()?,
        };
        OutDir::create(
            path,
            &OutPolicy {
                option: target.option,
                command,
                force: target.force,
                inputs: &self.inputs(),
            },
        )
    }

    /// [`ResultsCommand::open`] with the default folder `results/<problem>/<command>`.
    fn open_for(&self, command: &str, problem: &Problem) -> Result<OutDir, KersError> {
        self.open(command, || results_dir(problem.name(), command))
    }
}

/// `results/<name>/<command>`, the default folder of a command on a problem. The name
/// comes from the problem file, so it must be one plain folder name: a name such as
/// `../..` or `/` would put the results somewhere the user did not mean.
pub fn results_dir(name: &str, command: &str) -> Result<PathBuf, KersError> {
    let mut parts = Path::new(name).components();
    match (parts.next(), parts.next()) {
        (Some(std::path::Component::Normal(n)), None) if n == name && !name.contains('\0') => {
            Ok(PathBuf::from("results").join(name).join(command))
        }
        _ => Err(InputError::new(
            "name",
            name,
            format!(
                "a plain folder name (no '/', not '.' or '..') for the default folder \
                 results/<name>/{command}; or pass --out"
            ),
        )
        .into()),
    }
}

/// PROBLEM and the ratio and gear to run it on: the arguments every command that runs
/// one combination shares (solve, which ranks them, takes "all" instead).
#[derive(clap::Args)]
pub struct ProblemChoice {
    /// Built-in problem name (see `kers-opt problems`) or path to a problem JSON file.
    pub problem: String,
    /// CFT ratio index 0..7 (0 = 1/12); default: the optimum's where the problem has an
    /// objective (solved first), else scenario.cft_index.
    // Text, read against the problem's lists: a refused -1 or -x gets the range allowed,
    // as 9 does (a value may start with '-').
    #[arg(long, allow_hyphen_values = true)]
    pub cft: Option<String>,
    /// Gear 1..7; default: the optimum's where the problem has an objective, else
    /// scenario.gear.
    #[arg(long, allow_hyphen_values = true)]
    pub gear: Option<String>,
    /// Override a problem field by its JSON path, e.g. --set scenario.horizon_s=8
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// A loaded problem with the ratio index and the gear asked for.
pub struct Loaded {
    pub problem: Problem,
    /// `--cft`, checked against the problem's ratios.
    pub cft: Option<usize>,
    /// `--gear`, checked against the problem's gears.
    pub gear: Option<usize>,
}

impl ProblemChoice {
    /// Loads the (event) problem and reads `--cft`/`--gear` against its ratio and gear
    /// lists.
    pub fn load(&self) -> Result<Loaded, KersError> {
        let problem = problem::load_problem(&self.problem, &self.set)?;
        problem.require_event()?;
        let (cft, gear) = problem.parse_cft_gear_index(
            ["--cft", "--gear"],
            self.cft.as_deref(),
            self.gear.as_deref(),
        )?;
        Ok(Loaded { problem, cft, gear })
    }

    /// PROBLEM as a file the run reads; none for a built-in name.
    pub fn inputs(&self) -> Vec<&Path> {
        problem::problem_file(&self.problem).into_iter().collect()
    }
}
