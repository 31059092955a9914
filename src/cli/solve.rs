//! `solve`: the optimal profile of every (ratio, gear) combination, ranked.

use std::path::Path;
use std::process::ExitCode;

use kers_opt::error::KersError;
use kers_opt::ocp;
use kers_opt::problem::{self, choice, MAX_INTERVALS};
use kers_opt::report;

use crate::cli::{OutTarget, ResultsCommand, RunArgs};

#[derive(clap::Args)]
pub struct Args {
    /// Built-in problem name or path to a problem JSON file.
    pub problem: String,
    /// CFT ratio index 0..7, or all (default: the problem's choices).
    #[arg(long, allow_hyphen_values = true)]
    pub cft: Option<String>,
    /// Gear 1..7, or all (discharge; default: the problem's choices).
    #[arg(long, allow_hyphen_values = true)]
    pub gear: Option<String>,
    /// Intervals in each phase (slip and locked), 1 to 2000.
    #[arg(long, allow_hyphen_values = true)]
    pub intervals: Option<String>,
    /// Override a problem field by its JSON path, e.g. --set constraints.rate_limit=null
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[command(flatten)]
    pub run: RunArgs,
}

impl ResultsCommand for Args {
    fn out_target(&self) -> OutTarget<'_> {
        self.run.out.target()
    }
    fn inputs(&self) -> Vec<&Path> {
        problem::problem_file(&self.problem).into_iter().collect()
    }
}

pub fn run(a: Args) -> Result<ExitCode, KersError> {
    let intervals = a
        .intervals
        .as_deref()
        .map(|v| choice::parse_whole("--intervals", v, 1, Some(MAX_INTERVALS as u64)))
        .transpose()?
        .map(|n| n as usize);
    let (text, origin) = problem::read_problem_text(&a.problem)?;
    // A lap problem is refused as such, before --intervals sets its mesh.
    problem::parse_problem(&text, &origin, &a.set)?.require_event()?;
    let problem =
        choice::parse_problem_with_intervals(&text, &origin, &a.set, intervals, "--intervals")?;
    let (cft, gear) =
        problem.parse_cft_gear(["--cft", "--gear"], a.cft.as_deref(), a.gear.as_deref())?;
    problem.goal()?;
    let mut out = a.open_for("solve", &problem)?;
    let progress = a
        .run
        .progress(None, &format!("solve {}", problem.name()), "set-up");
    let sol = ocp::solve_problem_observed(&problem, cft, gear, &progress.bar())?;
    progress.finish();
    report::solution::write_solution(&out, &sol)?;
    out.commit()?;
    if a.run.json.json {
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
                "no combination solved (the first listed: {})",
                b.status.label()
            ),
            (None, None) => "no combination to rank".into(),
        };
        eprintln!("error: {why} (results written, marked as such)");
        Ok(ExitCode::from(3))
    }
}
