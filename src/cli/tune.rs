//! `tune`: argmin tuning of P/PI/PID gains against the simulator.

use std::path::Path;
use std::process::ExitCode;
use std::sync::Arc;

use kers_opt::error::KersError;
use kers_opt::problem::choice::parse_whole;
use kers_opt::report;
use kers_opt::report::tuning::{tune_line, write_tune};
use kers_opt::tune::job::{run_tune, TuneJob};
use kers_opt::tune::{ControllerKind, Method, Metric, TuneSettings};

use crate::cli::{Loaded, OutTarget, ProblemChoice, ResultsCommand, RunArgs};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub target: ProblemChoice,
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
    #[arg(long, default_value = "1", allow_hyphen_values = true)]
    pub seed: String,
    /// Iteration limit of the argmin solver (default 200 for nelder-mead, 40 for pso).
    #[arg(long, allow_hyphen_values = true)]
    pub max_iterations: Option<String>,
    /// Search bounds, e.g. kp=1:5000,ki=0.01:100 (default kp 1:2000, ki 0.01:2000,
    /// kd 1e-4:10). A gain that ends on a bound is flagged: widen the bound and tune again.
    #[arg(long, value_name = "GAIN=LO:HI,...", allow_hyphen_values = true)]
    pub bounds: Option<String>,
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
    let method: Method = a.method.parse()?;
    let metric: Option<Metric> = a.metric.as_deref().map(str::parse).transpose()?;
    let seed = parse_whole("--seed", &a.seed, 0, None)?;
    let mut settings = TuneSettings::new(method).with_seed(seed);
    if let Some(n) = a.max_iterations.as_deref() {
        settings = settings.with_max_iterations(parse_whole("--max-iterations", n, 1, None)?)?;
    }
    if let Some(b) = a.bounds.as_deref() {
        let (lo, hi) = kers_opt::tune::gains::parse_bounds(kind, b)?;
        settings = settings.with_bounds(lo, hi)?;
    }
    let mut out = a.open_for("tune", &problem)?;
    let job = TuneJob {
        kind,
        settings,
        metric,
        cft,
        gear,
        robust: a.robust,
    };
    let progress = a
        .run
        .progress(None, &format!("tune {kind} with {method}"), "starting");
    let r = run_tune(&problem, &job, Arc::new(progress.bar()))?;
    progress.finish();
    write_tune(&out, &r)?;
    out.commit()?;
    if a.run.json.json {
        print!("{}", report::to_json(&r)?);
    } else {
        println!("{}", tune_line(&r));
        println!(
            "on {}; {} simulations, {} iterations ({}), {:.2} s",
            r.chosen_by.describe(r.cft_index, r.tau_k, r.gear),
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
