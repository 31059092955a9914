//! kers-opt command line. Only argument handling, printing and exit codes live here.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

use kers_opt::error::{InputError, KersError};
use kers_opt::model::params::{Params, Preset};
use kers_opt::model::plant::{Direction, Formulation};
use kers_opt::ocp;
use kers_opt::problem::{self, AllTag, Choice, Problem};
use kers_opt::report::{self, simulation, OutDir, OutPolicy};
use kers_opt::sim::Controller;
use kers_opt::statics;

/// The paragraph on the results folder at the end of every such command's --help.
macro_rules! results_note {
    () => {
        "The folder (or --out) is replaced whole by a run that writes its results (exit code 0
or 3): no file of an earlier run is left beside the new ones. It carries a .kers-opt
marker file. A run that fails or is killed leaves the previous folder as it was. A
non-empty folder without the marker is refused (exit code 2, nothing written) unless
--force; the root, home and current folders (or one holding them) are always refused."
    };
}

#[path = "cli/study.rs"]
mod study;
#[path = "cli/tuning.rs"]
mod tuning;

const EXIT_CODES: &str =
    "Exit codes: 0 success; 2 bad usage or bad input (the message names the field, \
the value and what is allowed; nothing is written), an --out folder kers-opt may not replace \
included; 3 a solver that did not converge or an infeasible problem (results \
still written, marked as such); 1 anything else (for example an unwritable --out). \
A panic (101) would be a bug: please report it with the problem file.

First steps:
  kers-opt problems                              # the built-in problems
  kers-opt solve min-time-charge                 # the main job: optimal F_N and CFT ratio
  kers-opt simulate seed-charge                  # the report's charge, plotted
  kers-opt init my-charge --from charge          # a problem file of your own, every field explained
  kers-opt <command> --help                      # each command, with examples";

#[derive(Parser)]
#[command(
    name = "kers-opt",
    version,
    about = "Optimal control and controller tuning for the clutch of a flywheel KERS",
    long_about = "kers-opt simulates, optimises and tunes the clutch engagement of a mechanical \
flywheel KERS (flywheel - CFT - clutch - CVT - driveline), after the design report and \
MODEL.md. Units: km/h and rpm in files and reports, SI inside.",
    after_help = EXIT_CODES
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Mode {
    Charge,
    Discharge,
}

#[derive(Clone, Copy, ValueEnum)]
enum PresetArg {
    Default,
    Seed,
}

#[derive(Clone, Copy, ValueEnum)]
enum FormulationArg {
    Seed,
    Consistent,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a charge or discharge event with a clutch controller.
    #[command(after_help = concat!("Examples:
  kers-opt simulate seed-charge                 # the report's Fig. 20-23 run
  kers-opt simulate charge --controller pi:50,1 --cft 2
  kers-opt simulate discharge --controller const:5000 --json
  kers-opt simulate my-problem.json --set scenario.initial_speed_kmh=250

PROBLEM is a built-in name (see `kers-opt problems`) or a JSON file.
Controllers: p:KP, pi:KP,KI, pid:KP,KI,KD, const:FN (N), p2:KP, p3:KP (error s|s|, s^3).
Writes results/<problem>/simulate/: summary.json, trajectory.csv, plate_speeds.svg,
vehicle_speed.svg, flywheel_rpm.svg, normal_force.svg, tau_cvt.svg, energy_ledger.svg.
", results_note!()))]
    Simulate {
        #[command(flatten)]
        target: ProblemChoice,
        /// Controller spec; default: the problem's (the report's p:50).
        #[arg(long)]
        controller: Option<String>,
        /// Model formulation; default: the problem's.
        #[arg(long, value_enum)]
        formulation: Option<FormulationArg>,
        #[command(flatten)]
        out: OutArgs,
        /// Print the summary as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Static analysis of the engagement as an inelastic collision (report §5, Figs 16-19).
    #[command(after_help = concat!("Examples:
  kers-opt static charge --preset seed          # the report's 70 % recharge
  kers-opt static discharge --gear 5 --json

Writes results/static-<mode>-<preset>/: curves.csv, bivariate.csv and the figures.
", results_note!()))]
    Static {
        #[arg(value_enum)]
        mode: Mode,
        #[arg(long, value_enum, default_value = "default")]
        preset: PresetArg,
        /// Gear 1..7 (the engine inertia depends on it).
        #[arg(long, default_value_t = 7)]
        gear: usize,
        #[command(flatten)]
        out: OutArgs,
        /// Print the conclusions as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Optimal clutch normal-force profile and CFT ratio (and gear): two-phase multiple
    /// shooting, SQP on clarabel, every combination in parallel, ranked.
    #[command(after_help = concat!("Examples:
  kers-opt solve min-time-charge                      # the main job
  kers-opt solve min-time-charge --cft 3 --intervals 100
  kers-opt solve min-time-charge --set constraints.rate_limit=null   # analytic case: F_N = F_max
  kers-opt solve min-dissipation-charge --json
  kers-opt solve min-time-discharge --gear 7

Problems: min-time-charge, min-dissipation-charge, max-recovery-charge, min-time-discharge,
min-dissipation-discharge, max-boost-discharge, or a JSON file with an \"objective\".
Writes results/<problem>/solve/: solution.json, profile_cft<J>_gear<G>.csv per combination,
normal_force.svg (optimal F_N with the baseline overlaid), plate_speeds.svg, vehicle_speed.svg,
flywheel_energy.svg, objective_by_cft.svg. Exit code 3 when the best combination is not solved.
", results_note!()))]
    Solve {
        /// Built-in problem name or path to a problem JSON file.
        problem: String,
        /// CFT ratio index 0..7, or all (default: the problem's choices).
        #[arg(long)]
        cft: Option<String>,
        /// Gear 1..7, or all (discharge; default: the problem's choices).
        #[arg(long)]
        gear: Option<String>,
        /// Intervals in each phase (slip and locked).
        #[arg(long)]
        intervals: Option<usize>,
        /// Override a problem field by its JSON path, e.g. --set constraints.rate_limit=null
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        #[command(flatten)]
        out: OutArgs,
        /// Print solution.json on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Tune P/PI/PID gains with argmin (Nelder–Mead or particle swarm) against the
    /// simulator, on the problem's own objective and constraints.
    #[command(after_help = concat!("Examples:
  kers-opt tune min-time-charge --controller pi            # gap to the optimum printed
  kers-opt tune charge --controller p --method pso --seed 7
  kers-opt tune min-dissipation-charge --controller pid --json
  kers-opt tune min-time-charge --controller p --robust    # worst case over mu_d, mass, v0
  kers-opt tune discharge --controller p --metric final-speed

The cost is the problem's objective with its constraints (lock-up deadline, clutch-energy
budget, target, smooth lock-up) as penalties; the actuator limits, rate limit included, are
in the simulator. A scenario without an objective (charge, discharge) is tuned on --metric,
by default event-time (time to full charge, or to 30 % left on discharge). Metrics:
objective, event-time, lockup-time, slip-loss, energy-exchanged, final-speed.
Gains stay in K_p [1, 2000], K_i [0.01, 2000], K_d [1e-4, 10] unless --bounds widens or
narrows them (e.g. --bounds kp=1:20000); a gain that ends on a bound is flagged, and the
range of each gain with the cost within 0.1 % of the best is printed (a flat optimum). The
start is the report's p:50 / pi:50,1 (pid: 50,1,0.01). The printed objective is the
problem's own (no penalty); when the tuned gains miss a constraint, the constraint and the
miss are printed, with the physical bound behind it, and the exit code is 3.
The ratio is the optimum's (solved first) unless --cft.
--robust: the worst case over mu_d ±20 %, mass ±5 %, v0 ±10 % (27 scenarios), and how the
nominal tuning fares on the same set.
Writes results/<problem>/tune/: tune.json (and robust.csv).
", results_note!()))]
    Tune(tuning::TuneArgs),
    /// Evaluate a grid of gains in parallel (rayon): CSV of every point and an SVG (line
    /// in one gain, heatmap in two) with the best point and the baseline marked.
    #[command(after_help = concat!("Examples:
  kers-opt sweep charge --controller p --kp 5:200:40
  kers-opt sweep charge --controller pi --kp 10:200:100 --ki 0.1:100:100:log
  kers-opt sweep min-time-charge --controller p --kp 1:2000:60:log --json
  kers-opt sweep charge --controller p --kp 5:200:1000 --shard 2/4   # one part of four
  kers-opt sweep charge --controller pi --kp 10:200:30 --ki 0.1:100:30:log --robust --shard 1/8

Ranges: A:B:N (N evenly spaced values from A to B) or A:B:N:log (geometric). A controller's
gains without a range stay at the start values (K_i = 1, K_d = 0.01). Results do not depend
on the number of threads (RAYON_NUM_THREADS). The progress bar shows on a terminal only.
--robust scores every point by its worst case over the scenario set of `tune --robust`
(mu_d ±20 %, mass ±5 %, v0 ±10 %; 27 runs per point; sweep.csv names the worst scenario).
Shards (--shard K/N, robust or not) are joined by `kers-opt merge`, byte-identical to one run.
Writes results/<problem>/sweep/: sweep.csv, sweep.json, sweep.svg (not for a shard).
", results_note!()))]
    Sweep(tuning::SweepArgs),
    /// Compare the optimum, the report's baselines and the tuned P, PI, PID on one problem.
    #[command(after_help = concat!("Examples:
  kers-opt compare min-time-charge
  kers-opt compare min-dissipation-charge --cft 0
  kers-opt compare max-boost-discharge --json

Runs the OCP (on the problem's choices, or --cft/--gear), then on the optimum's ratio and gear:
the baselines p:10, p:25, p:50, p:100, pi:50,1, const 2.5/5/10 kN, p2:10, p3:10, and P, PI, PID tuned
by Nelder-Mead on the same objective. Columns: time to lock-up, time to target, slip loss,
energy exchanged, peak F_N, the acceleration step at lock-up, the objective and the gap.
Writes results/<problem>/compare/: table.md, table.csv, compare.json, normal_force.svg,
plate_speeds.svg, vehicle_speed.svg, flywheel_energy.svg, slip.svg.
", results_note!()))]
    Compare {
        #[command(flatten)]
        target: ProblemChoice,
        #[command(flatten)]
        out: OutArgs,
        /// Print compare.json on stdout.
        #[arg(long)]
        json: bool,
    },
    /// The lock-up-time versus slip-loss front (epsilon constraint on the lock-up
    /// deadline), with every baseline and tuned controller on the same axes.
    #[command(after_help = concat!("Examples:
  kers-opt pareto min-time-charge --points 8
  kers-opt pareto min-dissipation-charge --points 12 --cft 0

Each point is a min-dissipation solve with lock-up by the deadline, on the ratio the
problem's optimum chose (or --cft). The deadlines run from just after the fastest possible
lock-up (F_N,max through the actuator) to the latest baseline lock-up, plus every
controller's own lock-up time, so each controller is checked against the front at exactly
its lock-up time. Writes results/<problem>/pareto/: front.json, front.csv, controllers.csv,
pareto.svg. Exit code 3 if a point does not solve or the front is not monotone.
", results_note!()))]
    Pareto {
        #[command(flatten)]
        target: ProblemChoice,
        /// Grid points on the deadline axis (2 to 200).
        #[arg(long, default_value_t = 8)]
        points: usize,
        #[command(flatten)]
        out: OutArgs,
        /// Print front.json on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Reproduce the report's figures.
    #[command(after_help = concat!("Examples:
  kers-opt report seed
  kers-opt report seed --out /tmp/figs

Re-runs the report's comparison figures on the seed preset and formulation, each as an SVG
named after the figure: fig24 (with/without KERS), fig25/fig27 (constant force against P),
fig26 (K_p series), fig28/fig29 (K_i series and effort), fig30 (nonlinear errors), fig35-37
(discharge). The minimum-time optimum on the same scenario and ratio is added, dashed.
Writes results/report-seed/.
", results_note!()))]
    Report {
        /// Which report: seed.
        #[arg(value_enum)]
        which: ReportArg,
        #[command(flatten)]
        out: OutArgs,
    },
    /// Join the outputs of `sweep --shard K/N` runs into the whole sweep.
    #[command(after_help = concat!("Examples:
  for k in 1 2 3 4; do kers-opt sweep charge --controller p --kp 5:200:1000 --shard $k/4 --out part$k; done
  kers-opt merge whole part1 part2 part3 part4

The merged sweep.csv is byte-identical to the one a single run of the whole grid writes;
sweep.json too, apart from its timing section. Every grid point must appear exactly once.
OUT gets sweep.csv, sweep.json and sweep.svg; like --out of the other commands:
", results_note!()))]
    Merge {
        /// Output folder for the merged sweep (replaced whole, like --out of the other
        /// commands; it may not hold a shard folder).
        out: PathBuf,
        /// The shard folders (each with sweep.csv and sweep.json).
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// Print the merged sweep.json on stdout.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        force: ForceArg,
    },
    /// List the built-in problems, one line each.
    #[command(after_help = "Examples:
  kers-opt problems
  kers-opt init my-charge --from min-time-charge     # then edit my-charge.json

Every name works wherever a PROBLEM is asked for (simulate, solve, tune, sweep, compare, pareto).
The files are in problems/ of the source tree and embedded in the binary.")]
    Problems,
    /// Write a new problem file NAME.json, every field written out, copied from a
    /// built-in problem (or a file), with NAME.md describing each field.
    #[command(after_help = "Examples:
  kers-opt init my-charge --from min-time-charge
  kers-opt init wet-track --from charge --out problems-local
  kers-opt simulate my-charge.json --set params.clutch.friction_coefficient=0.3

The JSON loads back to the same problem; edit any value. JSON has no comments, so the
field guide (path, value, meaning, from the schema) is written next to it as NAME.md.
Existing files are not overwritten unless --force. Unlike the results folders of the other
commands, the --out folder of init is not replaced: its other files are left alone.")]
    Init {
        /// Name of the new problem (letters, digits, '-' and '_'); names the results folder.
        name: String,
        /// Built-in problem name or path to a problem JSON file to copy.
        #[arg(long, default_value = "min-time-charge")]
        from: String,
        /// Folder for NAME.json and NAME.md (created if missing; its other files are left
        /// alone: this folder is not replaced); default the current folder.
        #[arg(long, default_value = ".")]
        out: PathBuf,
        /// Overwrite existing NAME.json and NAME.md.
        #[arg(long)]
        force: bool,
    },
    /// Print the JSON Schema of problem files (the same as problems/schema.json).
    #[command(after_help = "Examples:
  kers-opt schema > schema.json
  kers-opt schema | python3 -c 'import json,sys; print(list(json.load(sys.stdin)[\"properties\"]))'

Editors that read JSON Schema (VS Code: \"$schema\" or json.schemas) then complete and check
problem files. Field descriptions are the documentation of the Rust types.")]
    Schema,
}

#[derive(Clone, Copy, ValueEnum)]
enum ReportArg {
    Seed,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(exit_code(&e))
        }
    }
}

fn exit_code(e: &KersError) -> u8 {
    e.exit_code()
}

fn run(cli: Cli) -> Result<ExitCode, KersError> {
    match cli.command {
        Command::Simulate {
            target,
            controller,
            formulation,
            out,
            json,
        } => cmd_simulate(&target, controller, formulation, &out, json),
        Command::Static {
            mode,
            preset,
            gear,
            out,
            json,
        } => cmd_static(mode, preset, gear, &out, json),
        Command::Solve {
            problem,
            cft,
            gear,
            intervals,
            set,
            out,
            json,
        } => cmd_solve(&problem, cft, gear, intervals, set, &out, json),
        Command::Tune(a) => tuning::cmd_tune(a),
        Command::Sweep(a) => tuning::cmd_sweep(a),
        Command::Compare { target, out, json } => study::cmd_compare(&target, &out, json),
        Command::Pareto {
            target,
            points,
            out,
            json,
        } => study::cmd_pareto(&target, points, &out, json),
        Command::Report { which, out } => match which {
            ReportArg::Seed => study::cmd_report_seed(&out),
        },
        Command::Merge {
            out,
            shards,
            json,
            force,
        } => tuning::cmd_merge(out, &shards, json, force.force),
        Command::Init {
            name,
            from,
            out,
            force,
        } => cmd_init(&name, &from, &out, force),
        Command::Schema => {
            print!("{}", report::to_json(&problem::schema())?);
            Ok(ExitCode::SUCCESS)
        }
        Command::Problems => {
            for (name, desc, _) in problem::BUILTIN {
                println!("{name:<28} {desc}");
            }
            Ok(ExitCode::SUCCESS)
        }
    }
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

impl OutArgs {
    /// Checks and stages the results folder of `command`: `--out`, or `default()`. Before
    /// any work; refusals are bad input and write nothing (see [`OutDir::create`]).
    /// `inputs` are the files the run reads, which the folder may not hold.
    pub fn open(
        &self,
        command: &str,
        default: impl FnOnce() -> Result<PathBuf, KersError>,
        inputs: &[&Path],
    ) -> Result<OutDir, KersError> {
        let path = match &self.out {
            Some(p) => p.clone(),
            None => default()?,
        };
        OutDir::create(
            path,
            &OutPolicy {
                option: "--out",
                command,
                force: self.force.force,
                inputs,
            },
        )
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

/// PROBLEM as a path the run reads, if it is a file rather than a built-in name.
pub fn problem_input(spec: &str) -> Vec<&Path> {
    let p = Path::new(spec);
    if problem::builtin_text(spec).is_none() && p.exists() {
        vec![p]
    } else {
        Vec::new()
    }
}

/// PROBLEM and the ratio and gear to run it on: the arguments every command that runs
/// one combination shares (solve, which ranks them, takes "all" instead).
#[derive(clap::Args)]
pub struct ProblemChoice {
    /// Built-in problem name (see `kers-opt problems`) or path to a problem JSON file.
    pub problem: String,
    /// CFT ratio index 0..7 (0 = 1/12); default: the problem's, or the optimum's.
    #[arg(long)]
    pub cft: Option<usize>,
    /// Gear 1..7; default: the problem's, or the optimum's.
    #[arg(long)]
    pub gear: Option<usize>,
    /// Override a problem field by its JSON path, e.g. --set scenario.horizon_s=8
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl ProblemChoice {
    /// Loads the problem and checks `--cft`/`--gear` against its ratio and gear lists.
    pub fn load(&self) -> Result<Problem, KersError> {
        let problem = problem::load_problem(&self.problem, &self.set)?;
        let p = &problem.file().params;
        check_index("--cft", self.cft, 0, p.cft_ratios.len())?;
        check_index("--gear", self.gear, 1, p.gear_ratios.len())?;
        Ok(problem)
    }
}

fn check_index(flag: &str, v: Option<usize>, lo: usize, n: usize) -> Result<(), InputError> {
    match v {
        Some(i) if i < lo || i >= lo + n => Err(InputError::new(
            flag,
            i.to_string(),
            format!("must be {lo} to {}", lo + n - 1),
        )),
        _ => Ok(()),
    }
}

fn cmd_simulate(
    target: &ProblemChoice,
    controller: Option<String>,
    formulation: Option<FormulationArg>,
    out: &OutArgs,
    json: bool,
) -> Result<ExitCode, KersError> {
    let mut problem = target.load()?;
    if let Some(f) = formulation {
        problem = problem.with_formulation(match f {
            FormulationArg::Seed => Formulation::Seed,
            FormulationArg::Consistent => Formulation::Consistent,
        })?;
    }
    let controller: Controller = match controller {
        Some(s) => s.parse()?,
        None => problem.controller().clone(),
    };
    let mut out = out.open(
        "simulate",
        || results_dir(problem.name(), "simulate"),
        &problem_input(&target.problem),
    )?;
    let run = problem.simulate_event(&controller, target.cft, target.gear, 2000.0)?;
    let r = &run.result;
    let summary = simulation::SimSummary::new(
        &problem,
        &run.plant,
        &controller.to_string(),
        r,
        run.verdict.clone(),
        run.start.clone(),
    );
    simulation::write_simulation(&out, &summary, r, run.setup.trigger_s)?;
    out.commit()?;
    if json {
        print!("{}", report::to_json(&summary)?);
    } else {
        println!("{}", simulation::headline(&summary));
        println!("wrote {}", out.path.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// The JSON `static --json` prints.
#[derive(serde::Serialize)]
struct StaticJson<'a> {
    mode: &'static str,
    preset: &'static str,
    gear: usize,
    feasible_tau_cvt: f64,
    best_cft_index: usize,
    best_tau_k: f64,
    max_recharge_fraction: Option<f64>,
    max_speed_gain_kmh: Option<f64>,
    energy_by_cft_j: &'a [f64],
    files: Vec<String>,
}

fn cmd_static(
    mode: Mode,
    preset: PresetArg,
    gear: usize,
    out: &OutArgs,
    json: bool,
) -> Result<ExitCode, KersError> {
    let preset = match preset {
        PresetArg::Default => Preset::Default,
        PresetArg::Seed => Preset::Seed,
    };
    let direction = match mode {
        Mode::Charge => Direction::Charge,
        Mode::Discharge => Direction::Discharge,
    };
    let params = Params::preset(preset);
    let mut out = out.open(
        "static",
        || {
            Ok(PathBuf::from("results").join(format!(
                "static-{}-{}",
                direction.name(),
                preset.name()
            )))
        },
        &[],
    )?;
    let a = statics::analyse(&params, direction, gear, 181)?;
    let files = report::statics::write_static(&out, &a, preset.name())?;
    out.commit()?;
    if json {
        let j = StaticJson {
            mode: direction.name(),
            preset: preset.name(),
            gear,
            feasible_tau_cvt: a.feasible_tau_cvt,
            best_cft_index: a.best_cft_index,
            best_tau_k: a.best_tau_k,
            max_recharge_fraction: a.max_recharge_fraction,
            max_speed_gain_kmh: a.max_speed_gain_kmh,
            energy_by_cft_j: &a.energy_by_cft_j,
            files,
        };
        print!("{}", report::to_json(&j)?);
    } else {
        println!(
            "static {} ({} preset, gear {}): feasible CVT curve tau_cvt = {} (the bound the \
             kinematic ratio starts beyond); best CFT ratio j = {} (tau_k = {:.4})",
            direction.name(),
            preset.name(),
            gear,
            a.feasible_tau_cvt,
            a.best_cft_index,
            a.best_tau_k
        );
        if let Some(f) = a.max_recharge_fraction {
            println!(
                "the engagement alone recharges the flywheel to {:.1} % of full at 360 km/h",
                100.0 * f
            );
        }
        if let Some(v) = a.max_speed_gain_kmh {
            println!("the engagement alone takes the car from standstill to {v:.1} km/h (w_f,0 = w_f,max)");
        }
        let ranking: Vec<String> = a
            .energy_by_cft_j
            .iter()
            .enumerate()
            .map(|(j, e)| format!("j={j}: {:.1} kJ", e / 1e3))
            .collect();
        println!("energy by CFT ratio: {}", ranking.join(", "));
        println!("wrote {}", out.path.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn parse_choice(
    flag: &str,
    v: Option<String>,
    lo: usize,
    n: usize,
) -> Result<Option<Choice>, InputError> {
    let Some(v) = v else { return Ok(None) };
    if v.eq_ignore_ascii_case("all") {
        return Ok(Some(Choice::All(AllTag::All)));
    }
    match v.parse::<usize>() {
        Ok(i) if i >= lo && i < lo + n => Ok(Some(Choice::One(i))),
        _ => Err(InputError::new(
            flag,
            v,
            format!("must be {lo} to {} or all", lo + n - 1),
        )),
    }
}

fn cmd_solve(
    spec: &str,
    cft: Option<String>,
    gear: Option<String>,
    intervals: Option<usize>,
    mut set: Vec<String>,
    out: &OutArgs,
    json: bool,
) -> Result<ExitCode, KersError> {
    if let Some(n) = intervals {
        set.push(format!("mesh.slip_intervals={n}"));
        set.push(format!("mesh.locked_intervals={n}"));
    }
    let problem = problem::load_problem(spec, &set).map_err(|e| match e {
        KersError::Input(mut ie) if intervals.is_some() && ie.path.starts_with("mesh.") => {
            ie.path = "--intervals".into();
            KersError::Input(ie)
        }
        e => e,
    })?;
    let cft = parse_choice("--cft", cft, 0, problem.file().params.cft_ratios.len())?;
    let gear = parse_choice("--gear", gear, 1, problem.file().params.gear_ratios.len())?;
    problem.goal()?;
    let mut out = out.open(
        "solve",
        || results_dir(problem.name(), "solve"),
        &problem_input(spec),
    )?;
    let sol = ocp::solve_problem(&problem, cft, gear)?;
    report::solution::write_solution(&out, &sol)?;
    out.commit()?;
    if json {
        print!("{}", report::to_json(&sol)?);
    } else {
        print!("{}", report::solution::table(&sol));
        println!("wrote {}", out.path.display());
    }
    if sol.converged() {
        Ok(ExitCode::SUCCESS)
    } else {
        let why = match (&sol.caveat, &sol.best) {
            (Some(c), _) => c.clone(),
            (None, Some(b)) => format!(
                "the best combination is {} (no combination solved)",
                b.status.name().replace('_', " ")
            ),
            (None, None) => "no combination to rank".into(),
        };
        eprintln!("error: {why} (results written, marked as such)");
        Ok(ExitCode::from(3))
    }
}

fn cmd_init(
    name: &str,
    from: &str,
    out: &std::path::Path,
    force: bool,
) -> Result<ExitCode, KersError> {
    let t = kers_opt::template::template(name, from)?;
    let json_path = out.join(format!("{name}.json"));
    let guide_path = out.join(format!("{name}.md"));
    for p in [&json_path, &guide_path] {
        if p.exists() && !force {
            return Err(InputError::new(
                "NAME",
                name,
                format!(
                    "{} exists; choose another name or pass --force",
                    p.display()
                ),
            )
            .into());
        }
    }
    report::write_files_into(
        out,
        &[
            (format!("{name}.json"), t.json.as_bytes()),
            (format!("{name}.md"), t.guide.as_bytes()),
        ],
    )?;
    println!(
        "wrote {} and {} (from {from}); try: kers-opt simulate {}",
        json_path.display(),
        guide_path.display(),
        json_path.display()
    );
    Ok(ExitCode::SUCCESS)
}
