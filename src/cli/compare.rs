//! `compare`: the optimum, the report's baselines and the tuned P, PI, PID on one
//! problem; `table.md`, `table.csv`, `compare.json` and overlay plots.

use std::path::Path;
use std::process::ExitCode;

use kers_opt::error::KersError;
use kers_opt::report;
use kers_opt::report::study::{compare_table, write_compare};
use kers_opt::study::compare::compare_observed;

use crate::cli::{Loaded, OutTarget, ProblemChoice, ResultsCommand, RunArgs};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub target: ProblemChoice,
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
    problem.goal()?;
    let mut out = a.open_for("compare", &problem)?;
    let progress = a
        .run
        .progress(None, &format!("compare {}", problem.name()), "set-up");
    let c = compare_observed(&problem, cft, gear, &progress.bar())?;
    progress.finish();
    write_compare(&out, &c)?;
    out.commit()?;
    if a.run.json.json {
        print!("{}", report::to_json(&c)?);
    } else {
        print!("{}", compare_table(&c));
        println!("wrote {}", out.path.display());
    }
    Ok(if c.optimum_status.is_solved() {
        ExitCode::SUCCESS
    } else {
        eprintln!(
            "error: the optimum did not solve (status {}{}); the table is written, marked as such",
            c.optimum_status,
            c.optimum_reason
                .as_ref()
                .map_or(String::new(), |r| format!(": {r}"))
        );
        ExitCode::from(3)
    })
}
