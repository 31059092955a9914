//! `pareto`: the lock-up-time versus slip-loss front, with every controller on the same
//! axes.

use std::path::Path;
use std::process::ExitCode;

use kers_opt::error::KersError;
use kers_opt::problem::choice::parse_whole;
use kers_opt::report;
use kers_opt::report::study::write_pareto;
use kers_opt::study::pareto::{pareto_observed, MAX_POINTS};

use crate::cli::{Loaded, OutTarget, ProblemChoice, ResultsCommand, RunArgs};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub target: ProblemChoice,
    /// Grid points on the deadline axis (2 to 200).
    #[arg(long, default_value = "8", allow_hyphen_values = true)]
    pub points: String,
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
    let points = parse_whole("--points", &a.points, 2, Some(MAX_POINTS as u64))? as usize;
    let Loaded { problem, cft, gear } = a.target.load()?;
    let mut out = a.open_for("pareto", &problem)?;
    let progress = a
        .run
        .progress(None, &format!("pareto {}", problem.name()), "set-up");
    let f = pareto_observed(&problem, points, cft, gear, &progress.bar())?;
    progress.finish();
    write_pareto(&out, &f)?;
    out.commit()?;
    if a.run.json.json {
        print!("{}", report::to_json(&f)?);
    } else {
        println!(
            "{}: lock-up time vs slip loss on {}; fastest lock-up {:.4} s",
            f.problem,
            f.chosen_by.describe(f.cft_index, f.tau_k, f.gear),
            f.fastest_lockup_s
        );
        println!("  deadline [s]  slip loss [kJ]  status");
        for p in &f.points {
            println!(
                "  {:>12.4}  {:>14}  {}{}",
                p.deadline_s,
                p.slip_loss_j
                    .map_or("–".into(), |q| format!("{:.3}", q / 1e3)),
                p.status,
                if p.grid {
                    ""
                } else {
                    " (a controller's lock-up time)"
                }
            );
        }
        println!("front monotone: {}", f.monotone);
        for c in &f.controllers {
            println!(
                "  {:<12} lock-up {:>8}  slip loss {:>9.3} kJ  {}",
                c.name,
                c.lockup_time_s.map_or("–".into(), |t| format!("{t:.4} s")),
                c.slip_loss_j / 1e3,
                match (c.reached_target, c.above_front_rel) {
                    (false, _) => "misses the target".to_string(),
                    (true, Some(a)) => format!("{} above the front", report::signed_percent(a, 2)),
                    (true, None) => "outside the front's range".to_string(),
                }
            );
        }
        println!("wrote {}", out.path.display());
    }
    let all_solved = f.points.iter().all(|p| p.status.is_solved());
    Ok(if all_solved && f.monotone {
        ExitCode::SUCCESS
    } else {
        eprintln!("error: not every front point solved, or the front is not monotone (results written, marked as such)");
        ExitCode::from(3)
    })
}
