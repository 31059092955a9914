//! `report seed`: the report's comparison figures, with the optimum added.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::ValueEnum;

use kers_opt::error::KersError;
use kers_opt::problem;
use kers_opt::report::study::write_figures;
use kers_opt::study::seed_figures::seed_figures;

use crate::cli::{OutArgs, OutTarget, ResultsCommand};

/// Which report.
#[derive(Clone, Copy, ValueEnum)]
pub enum ReportArg {
    /// The design report's runs (seed preset and formulation).
    Seed,
}

#[derive(clap::Args)]
pub struct Args {
    /// Which report: seed.
    #[arg(value_enum)]
    pub which: ReportArg,
    #[command(flatten)]
    pub out: OutArgs,
}

impl ResultsCommand for Args {
    fn out_target(&self) -> OutTarget<'_> {
        self.out.target()
    }
    fn inputs(&self) -> Vec<&Path> {
        // The seed problems are built in: no file.
        Vec::new()
    }
}

pub fn run(a: Args) -> Result<ExitCode, KersError> {
    match a.which {
        ReportArg::Seed => seed(&a),
    }
}

fn seed(a: &Args) -> Result<ExitCode, KersError> {
    let charge = problem::load_problem("seed-charge", &[])?;
    let discharge = problem::load_problem("seed-discharge", &[])?;
    let mut out = a.open("report seed", || {
        Ok(PathBuf::from("results").join("report-seed"))
    })?;
    let figs = seed_figures(&charge, &discharge)?;
    let files = write_figures(&out, &figs)?;
    out.commit()?;
    for f in &files {
        println!("wrote {}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}
