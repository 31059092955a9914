//! kers-opt command line: parses the arguments and dispatches to the command's module
//! in `cli/` (one per command), which calls the library and prints. Exit codes are
//! decided here.

use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand};

use kers_opt::error::KersError;

/// The paragraph on the results folder at the end of every such command's --help.
macro_rules! results_note {
    () => {
        "The folder (or --out) is replaced whole by a run that writes its results (exit code 0
or 3): no file of an earlier run is left beside the new ones. It carries a .kers-opt
marker file (its line begins \"written by kers-opt\"). A run that fails or is killed
leaves the previous folder as it was; stopped by Ctrl-C, SIGTERM or SIGHUP, nothing beside
it either (after a SIGKILL, the next run on the folder removes its hidden staging folder). A
non-empty folder without the marker (or whose .kers-opt is some other file) is refused
(exit code 2, nothing written) unless --force; the root, home and current folders (or one
holding them) are always refused, and so is a folder that holds a file the run reads (the
problem file, a scenario file, a shard)."
    };
}

mod cli;

/// `lap --help`'s closing text: examples, the strategies, the rules, the race lines and
/// the files.
fn lap_help() -> String {
    let strategies: String = kers_opt::lap::Strategy::ALL
        .iter()
        .map(|s| format!("  {:<9}{}\n", s.name(), s.describe()))
        .collect();
    format!(
        "Examples:
  kers-opt lap lap                                    # Monza, every strategy
  kers-opt lap lap --track suzuka --strategy optimal,fcfb
  kers-opt lap lap --mode qualifying --json
  kers-opt lap my-lap.json --track my_circuit.csv --set lap.energy_per_lap_j=300000
  kers-opt init my-lap --from lap                     # a lap problem of your own

Strategies (--strategy, default all; the lap without the KERS is always the reference):
{strategies}
The rules (2009-2013 F1): at most constraints.power_cap_w in or out at the driveline (60 kW on
the built-in lap), at most lap.energy_per_lap_j released to the driveline per lap (400 kJ),
the deploy torque at most T_a (params.kers_torque_nm) at the wheels. A race lap is periodic:
the flywheel's state at the line is the same at its start and end. A qualifying lap starts
with the flywheel at lap.qualifying_flywheel_fraction of w_f,max.
PROBLEM is a lap problem: the built-in lap or a file with a lap section (kers-opt init
my-lap --from lap); an event problem is refused. Race lines (--track, or lap.track): a
built-in name (kers-opt problems lists them with their source and licence) or a CSV file of
x, y in metres in driving order, the last point not repeating the first (the TUM
racetrack-database format: further columns are ignored, '#' lines are comments); a relative
path is read from the current folder. Results do not depend on the number of threads.
Writes results/<problem>/lap/: lap.json (every strategy: lap time, gain, energy ledger, a row
per zone, the trace over distance), lap.csv (a row per zone and strategy, km/h and kJ),
lap.md (the tables) and the plots. The summary: the lap without the KERS, each strategy's lap
time, gain, energy harvested, deployed and lost and what limits it, and optimal against the
best baseline and against ideal. A run over a second shows its progress on a terminal; never
on a pipe, nor with --quiet.
{}",
        results_note!()
    )
}

const EXIT_CODES: &str =
    "Exit codes: 0 success; 2 bad usage or bad input (the message names the field, \
the value and what is allowed; nothing is written), an --out folder kers-opt may not replace \
included; 3 a solver that did not converge or an infeasible problem (results \
still written, marked as such; closed-loop, whose controllers need the optimum, writes \
nothing); 1 anything else (for example an unwritable --out). \
A panic (101) would be a bug: please report it with the problem file.

First steps:
  kers-opt problems                              # the built-in problems
  kers-opt solve min-time-charge                 # the main job: optimal F_N and CFT ratio
  kers-opt simulate seed-charge                  # the report's charge, plotted
  kers-opt lap lap                               # what the KERS is worth over a lap of Monza
  kers-opt init my-charge --from charge          # a problem file of your own, every field explained
  kers-opt <command> --help                      # each command, with examples";

#[derive(Parser)]
#[command(
    name = "kers-opt",
    version,
    about = "Optimal control and controller tuning for the clutch of a flywheel KERS",
    long_about = "kers-opt simulates, optimises and tunes the clutch engagement of a mechanical \
flywheel KERS (flywheel - CFT - clutch - CVT - driveline), after the design report and \
docs/model.md. Units: km/h and rpm in files and reports, SI inside.",
    after_help = EXIT_CODES
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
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
The ratio and gear are the optimum's (the problem's OCP solved first) where the problem has
an objective, as tune, sweep and compare take them, else scenario.cft_index and
scenario.gear; --cft and --gear choose them. The first line names them and their source.
Controllers: p:KP, pi:KP,KI, pid:KP,KI,KD, const:FN (N), p2:KP, p3:KP (error s|s|, s^3).
Writes results/<problem>/simulate/: summary.json, trajectory.csv, plate_speeds.svg,
vehicle_speed.svg, flywheel_rpm.svg, normal_force.svg, tau_cvt.svg, energy_ledger.svg.
", results_note!()))]
    #[command(mut_arg("json", |a| a.help("Print the summary (summary.json) as JSON on stdout")))]
    Simulate(cli::simulate::Args),
    /// Static analysis of the engagement as an inelastic collision (report §5, Figs 16-19).
    #[command(after_help = concat!("Examples:
  kers-opt static charge --preset seed          # the report's 70 % recharge
  kers-opt static discharge --gear 5 --json

Writes results/static-<mode>-<preset>/: curves.csv, bivariate.csv and the figures.
", results_note!()))]
    #[command(mut_arg("json", |a| a.help("Print the conclusions as JSON on stdout")))]
    Static(cli::r#static::Args),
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
A run over a second shows its progress (combinations solved) on a terminal; never on a pipe,
nor with --quiet.
", results_note!()))]
    #[command(mut_arg("json", |a| a.help("Print solution.json on stdout")))]
    Solve(cli::solve::Args),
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
The ratio and gear are the optimum's (solved first) where the problem has an objective,
else scenario.cft_index and scenario.gear; --cft and --gear choose them.
--robust: the worst case over mu_d ±20 %, mass ±5 %, v0 ±10 % (27 scenarios), and how the
nominal tuning fares on the same set.
Writes results/<problem>/tune/: tune.json (and robust.csv).
", results_note!()))]
    #[command(mut_arg("json", |a| a.help("Print tune.json on stdout")))]
    Tune(cli::tune::Args),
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
on the number of threads (RAYON_NUM_THREADS). A run over a second shows a progress bar on a
terminal; never on a pipe, nor with --quiet.
--robust scores every point by its worst case over the scenario set of `tune --robust`
(mu_d ±20 %, mass ±5 %, v0 ±10 %; 27 runs per point): sweep.csv names each point's worst
scenario by its factors (worst_scenario_factors, e.g. \"mu_d ×0.8, mass ×1.05, v0 ×1.1\";
worst_scenario is its index in sweep.json's robust_set). The best point and the baseline are
compared (by their worst cases with --robust) by the metric when both meet every
constraint, else by cost (the metric plus the penalties), and the lines name what each
misses. The ratio and gear are the optimum's (solved first) where
the problem has an objective, else scenario.cft_index and scenario.gear; --cft and --gear
choose them.
Shards (--shard K/N, robust or not; 1 <= K <= N, N at most the number of grid points) are
joined by `kers-opt merge`, byte-identical to one run.
Writes results/<problem>/sweep/: sweep.csv, sweep.json, sweep.svg (not for a shard).
", results_note!()))]
    #[command(mut_arg("json", |a| a.help("Print sweep.json on stdout")))]
    Sweep(cli::sweep::Args),
    /// Compare the optimum, the report's baselines and the tuned P, PI, PID on one problem.
    #[command(after_help = concat!("Examples:
  kers-opt compare min-time-charge
  kers-opt compare min-dissipation-charge --cft 0
  kers-opt compare max-boost-discharge --json

Runs the OCP (on the problem's choices, or --cft/--gear), then on the optimum's ratio and gear:
the baselines p:10, p:25, p:50, p:100, pi:50,1, const 2.5/5/10 kN, p2:10, p3:10, and P, PI, PID tuned
by Nelder-Mead on the same objective. Columns: time to lock-up, time to target, slip loss,
energy exchanged, peak F_N while slipping (– when the clutch never slips after the trigger:
it locks at once, holding F_N,max, or never engages), the acceleration step at lock-up, the objective and the gap.
A run over a second shows its stage (optimum, tuning, simulations) on a terminal; never on a
pipe, nor with --quiet.
Writes results/<problem>/compare/: table.md, table.csv, compare.json, normal_force.svg,
plate_speeds.svg, vehicle_speed.svg, flywheel_energy.svg, slip.svg.
", results_note!()))]
    #[command(mut_arg("json", |a| a.help("Print compare.json on stdout")))]
    Compare(cli::compare::Args),
    /// The lock-up-time versus slip-loss front (epsilon constraint on the lock-up
    /// deadline), with every baseline and tuned controller on the same axes.
    #[command(after_help = concat!("Examples:
  kers-opt pareto min-time-charge --points 8
  kers-opt pareto min-dissipation-charge --points 12 --cft 0

Each point is a min-dissipation solve with lock-up by the deadline, on the optimum's ratio
and gear (or --cft/--gear; a problem without an objective, such as charge, runs on
scenario.cft_index and scenario.gear). The deadlines run from just after the fastest possible
lock-up (F_N,max through the actuator) to the latest baseline lock-up, plus every
controller's own lock-up time, so each controller is checked against the front at exactly
its lock-up time. Writes results/<problem>/pareto/: front.json, front.csv, controllers.csv,
pareto.svg. Exit code 3 if a point does not solve or the front is not monotone. A run over a
second shows its progress (front points solved) on a terminal; never on a pipe, nor with --quiet.
", results_note!()))]
    #[command(mut_arg("json", |a| a.help("Print front.json on stdout")))]
    Pareto(cli::pareto::Args),
    /// The KERS over a lap: what it is worth in lap time under the rules, and where to
    /// harvest and deploy, by each strategy (the optimum, the baselines, a lossless bound).
    #[command(after_help = lap_help())]
    #[command(mut_arg("json", |a| a.help("Print lap.json on stdout")))]
    Lap(cli::lap::Args),
    /// A design study: one or two problem fields varied over a grid (which flywheel,
    /// clutch, ratios), every point solved, tuned or simulated, in parallel.
    #[command(after_help = concat!("Examples:
  kers-opt design min-time-charge --vary params.inertia.flywheel_kgm2=0.015:0.04:6 \\
      --vary params.clutch.normal_force_max_n=5000:15000:5      # best ratio and time over J_f, F_N,max
  kers-opt design min-time-charge --vary params.clutch.normal_force_max_n=5000:15000:11 --compare-cold
  kers-opt design min-dissipation-charge --vary scenario.initial_speed_kmh=200:320:7 --cft all
  kers-opt design charge --vary params.clutch.friction_coefficient=0.2:0.5:7 --run tune --controller pi
  kers-opt design charge --vary params.mass_kg=650:800:16 --run simulate --controller p:50
  kers-opt design min-time-charge --vary params.inertia.flywheel_kgm2=0.015:0.04:20 --shard 1/2
  kers-opt design lap --vary params.inertia.flywheel_kgm2=0.02:0.04:5 --run lap   # lap time over J_f
  kers-opt design lap --vary constraints.power_cap_w=40000:80000:5 \\
      --vary params.clutch.normal_force_max_n=5000:15000:3 --run lap --strategy optimal

PATH is any problem field as --set takes it (params..., scenario..., constraints..., mesh...,
lap...);
every value of every axis is validated before anything runs, and an error names the axis and
the value. A point is the problem with --set PATH=VALUE for each axis: it equals the single
`solve --set` (or tune, simulate) run with the same values, its content hash too.
--run solve: at each point every asked ratio (and gear) is solved and ranked; each
combination starts from its own optimum at the previous point of the first axis
(continuation, chains of up to 10 points, the first cold); a warm start that does not solve
is solved again cold. Min-time problems, and min-dissipation ones with a lock-up deadline,
start instead from a simulated strategy that is closer (the fastest, or the least-loss
engagement), so they report 0 warm starts. --compare-cold solves every point cold as well and reports the SQP
iterations continuation saved and any status it changed.
--run tune: the tuned gains (--controller p, pi or pid; --method) at each point.
--run simulate: one controller (--controller SPEC, default the problem's) scored by --metric.
--run lap: a lap problem's lap (kers-opt lap) at each point, one strategy (--strategy, default
optimal), scored by its lap time; the row gives the lap time, the lap without the KERS, the
gain, the energy harvested, deployed and lost and what limits it. Each point's race line and
car are read before anything runs.
Results do not depend on the number of threads. Shards (--shard K/N: whole chains) are joined
by `kers-opt merge`, byte-identical to one run apart from the timing.
Writes results/<problem>/design/: design.json (every point), design.csv (a row per point and
combination), objective.svg (one axis: each ratio's objective, the best bold, dashed over
its ratio's line; two axes: a heatmap of the best with its ratio in each cell),
best_ratio.svg (solve: the best ratio over the axis, or the regions where each ratio is
best), gain_k*.svg (tune). A run over a second
shows its progress (points done) on a terminal; never on a pipe, nor with --quiet.
", results_note!()))]
    #[command(mut_arg("json", |a| a.help("Print design.json on stdout")))]
    Design(cli::design::Args),
    /// Which feedback controller to ship: every controller in the same sampled loop
    /// (zero-order hold, sensor noise, a mismatched plant) over a scenario set, against
    /// the clairvoyant optimum of each scenario.
    #[command(name = "closed-loop", after_help = concat!("Examples:
  kers-opt closed-loop min-dissipation-charge                 # every controller, robust set
  kers-opt closed-loop min-time-charge --scenarios nominal --controller 'open-loop;ff+pi'
  kers-opt closed-loop min-dissipation-charge --sample-ms 2 --delay --scenarios my_plants.json

The plant is the simulator with each scenario's true parameters; every controller keeps the
nominal model. It sees the wheel and flywheel speeds (and the actuator's force where the
actuator is a state: a rate limit or lag) at each sample, and its command is held until the
next (zero-order hold). Controllers: open-loop (the nominal optimum's F_N(t) replayed), the
problem's baseline (p:50), tuned-p / tuned-pi / tuned-pid (tuned on the nominal plant, as
`tune`), robust-pi (tuned for the worst of the robust set, as `tune --robust`), ff+pi (the
optimum's F_N(t) as feedforward plus a PI on the error to its slip; its gains, and a back-off
of the lock-up deadline for the reference, tuned by Nelder-Mead for the worst case over the
scenarios), mpc (nonlinear MPC by real-time iteration: one SQP iteration of the same
two-phase transcription per sample, on the nominal model; its margin on a deadline grows
with the measured slip rate's shortfall against the model's), mpc+estimator (the same, mu_d
estimated online by recursive least squares on the slip rate, with the drift's scale, after
a 30 ms probe at 3 % of F_N,max), or any fixed law (p:KP, pi:KP,KI, pid:..., const:F). The reference of each
scenario is the clairvoyant optimum: the same ratio solved with its true parameters from its
true trigger state, under the nominal problem's constraints; no causal controller beats it
by more than its mesh's error (a full clamp can, by a few µs, where the optimum clamps).
A scenario file: {\"scenarios\": [{\"name\": \"hot clutch\", \"friction_factor\": 0.8,
\"mass_factor\": 1.0, \"speed_factor\": 1.0, \"actuator_time_constant_s\": 0.01,
\"wheel_speed_noise_rad_s\": 0.05, \"flywheel_speed_noise_rad_s\": 1.0}]} (every field optional).
Noise is seeded (--seed), one stream per scenario: results do not depend on the threads.
Writes results/<problem>/closed-loop/: closed_loop.md (the table), closed_loop.csv (a row per
controller and scenario: lock-up time, slip loss, objective, constraints, gap), closed_loop.json,
worst_normal_force.svg and worst_slip.svg (every controller on the worst scenario, with its
clairvoyant optimum), gap.svg (the gap per scenario), compute_time.svg (compute time per
sample against the sample period: the thread's CPU time, which the real-time bound T/2 is
judged on, and the wall time; a sample over T/2 on the wall clock only is counted as
pre-empted by the host). A run over a second shows its progress on a terminal (runs
done out of all: each scenario's clairvoyant optimum, then every controller on every scenario,
with the controller under way and an ETA); never on a pipe, nor with --quiet.
", results_note!()))]
    #[command(mut_arg("json", |a| a.help("Print closed_loop.json on stdout")))]
    ClosedLoop(cli::closed_loop::Args),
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
    #[command(mut_arg("out", |a| a.help(
        "Folder for the figures (one SVG per figure, fig24_with_without_kers.svg to fig37_...), \
         replaced whole by a successful run; \
         default results/report-seed/"
    )))]
    Report(cli::report::Args),
    /// Join the outputs of `sweep --shard K/N` (or `design --shard K/N`) runs into the
    /// whole sweep (or study).
    #[command(after_help = concat!("Examples:
  for k in 1 2 3 4; do kers-opt sweep charge --controller p --kp 5:200:1000 --shard $k/4 --out part$k; done
  kers-opt merge whole part1 part2 part3 part4

The merged sweep.csv is byte-identical to the one a single run of the whole grid writes;
sweep.json too, apart from its timing section. Every grid point must appear exactly once, and
the shards must be of one sweep: the same problem (and --set), controller, metric, ratio,
gear, grid, robust set and baseline; otherwise merge says \"a different sweep\" and names
the field and its two values.
OUT gets sweep.csv, sweep.json and sweep.svg. Shards of `design` (folders with design.json)
merge the same way into design.json, design.csv and the study's plots.
Like --out of the other commands:
", results_note!()))]
    #[command(mut_arg("json", |a| a.help("Print the merged sweep.json on stdout: the whole sweep's summary (grid, best point, baseline, robust set), as `sweep --json` prints it for one run")))]
    Merge(cli::merge::Args),
    /// List the built-in problems, one line each, and the built-in race lines with their
    /// source and licence.
    #[command(after_help = "Examples:
  kers-opt problems
  kers-opt init my-charge --from min-time-charge     # then edit my-charge.json
  kers-opt problems --licence > LICENSE-tracks        # the race lines' licence text

Every event problem's name works wherever a PROBLEM is asked for (simulate, solve, tune,
sweep, compare, pareto, closed-loop, design); a lap problem's (lap) with kers-opt lap. The
race lines' names work as lap.track and kers-opt lap --track. The files are in problems/ and
problems/tracks/ of the source tree and embedded in the binary.")]
    Problems(cli::problems::Args),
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
    Init(cli::init::Args),
    /// Print the JSON Schema of problem files (the same as problems/schema.json).
    #[command(after_help = "Examples:
  kers-opt schema > schema.json
  kers-opt schema | python3 -c 'import json,sys; print(list(json.load(sys.stdin)[\"properties\"]))'

Editors that read JSON Schema (VS Code: \"$schema\" or json.schemas) then complete and check
problem files. Field descriptions are the documentation of the Rust types.")]
    Schema,
}

fn main() -> ExitCode {
    // A closed pipe (`kers-opt schema | head`) ends the process quietly, as it ends any
    // Unix tool, instead of a panic in print!.
    // SAFETY: sets the default action of one signal, before any other thread exists.
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    cli::signals::clean_up_on_termination();
    let args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if let Some(message) = cli::option_taken_as_value(&Cli::command(), &args) {
        eprintln!("error: invalid input: {message}");
        return ExitCode::from(2);
    }
    let cli = Cli::parse_from(args);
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
        Command::Simulate(a) => cli::simulate::run(a),
        Command::Static(a) => cli::r#static::run(a),
        Command::Solve(a) => cli::solve::run(a),
        Command::Tune(a) => cli::tune::run(a),
        Command::Sweep(a) => cli::sweep::run(a),
        Command::Compare(a) => cli::compare::run(a),
        Command::ClosedLoop(a) => cli::closed_loop::run(a),
        Command::Pareto(a) => cli::pareto::run(a),
        Command::Design(a) => cli::design::run(a),
        Command::Lap(a) => cli::lap::run(a),
        Command::Report(a) => cli::report::run(a),
        Command::Merge(a) => cli::merge::run(a),
        Command::Problems(a) => cli::problems::run(a),
        Command::Init(a) => cli::init::run(a),
        Command::Schema => cli::schema::run(),
    }
}
