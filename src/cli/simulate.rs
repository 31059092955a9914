//! `simulate`: one event with a controller; `summary.json`, `trajectory.csv` and plots.

use std::path::Path;
use std::process::ExitCode;

use clap::ValueEnum;

use kers_opt::error::KersError;
use kers_opt::model::plant::Formulation;
use kers_opt::report::{self, simulation};
use kers_opt::sim::Controller;

use crate::cli::{JsonArg, Loaded, OutArgs, OutTarget, ProblemChoice, ResultsCommand};

/// `--formulation`.
#[derive(Clone, Copy, ValueEnum)]
pub enum FormulationArg {
    Seed,
    Consistent,
}

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub target: ProblemChoice,
    /// Controller spec; default: the problem's (the report's p:50).
    #[arg(long)]
    pub controller: Option<String>,
    /// Model formulation; default: the problem's.
    #[arg(long, value_enum)]
    pub formulation: Option<FormulationArg>,
    #[command(flatten)]
    pub out: OutArgs,
    #[command(flatten)]
    pub json: JsonArg,
}

impl ResultsCommand for Args {
    fn out_target(&self) -> OutTarget<'_> {
        self.out.target()
    }
    fn inputs(&self) -> Vec<&Path> {
        self.target.inputs()
    }
}

pub fn run(a: Args) -> Result<ExitCode, KersError> {
    let Loaded {
        mut problem,
        cft,
        gear,
    } = a.target.load()?;
    if let Some(f) = a.formulation {
        problem = problem.with_formulation(match f {
            FormulationArg::Seed => Formulation::Seed,
            FormulationArg::Consistent => Formulation::Consistent,
        })?;
    }
    let controller: Controller = match &a.controller {
        Some(s) => s.parse()?,
        None => problem.controller().clone(),
    };
    let mut out = a.open_for("simulate", &problem)?;
    let (run, summary) = simulation::simulate_summary(&problem, &controller, cft, gear)?;
    let r = &run.result;
    simulation::write_simulation(&out, &summary, r, run.setup.trigger_s)?;
    out.commit()?;
    if a.json.json {
        print!("{}", report::to_json(&summary)?);
    } else {
        println!("{}", simulation::headline(&summary));
        println!("wrote {}", out.path.display());
    }
    Ok(ExitCode::SUCCESS)
}
