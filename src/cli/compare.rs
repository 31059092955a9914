//! `compare`, `pareto` and `report seed`.

use std::path::PathBuf;
use std::process::ExitCode;

use kers_opt::error::KersError;
use kers_opt::problem;
use kers_opt::report;
use kers_opt::report::study::{compare_table, write_compare, write_figures, write_pareto};
use kers_opt::study::compare::compare;
use kers_opt::study::pareto::pareto;
use kers_opt::study::seed_figures::seed_figures;

pub fn cmd_compare(
    target: &crate::ProblemChoice,
    out: &crate::OutArgs,
    json: bool,
) -> Result<ExitCode, KersError> {
    let problem = target.load()?;
    let (cft, gear) = (target.cft, target.gear);
    problem.goal()?;
    let mut out = out.open(
        "compare",
        || crate::results_dir(problem.name(), "compare"),
        &crate::problem_input(&target.problem),
    )?;
    let c = compare(&problem, cft, gear)?;
    write_compare(&out, &c)?;
    out.commit()?;
    if json {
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

pub fn cmd_pareto(
    target: &crate::ProblemChoice,
    points: usize,
    out: &crate::OutArgs,
    json: bool,
) -> Result<ExitCode, KersError> {
    let problem = target.load()?;
    let (cft, gear) = (target.cft, target.gear);
    if !(2..=200).contains(&points) {
        return Err(kers_opt::InputError::new("--points", points.to_string(), "2 to 200").into());
    }
    let mut out = out.open(
        "pareto",
        || crate::results_dir(problem.name(), "pareto"),
        &crate::problem_input(&target.problem),
    )?;
    let f = pareto(&problem, points, cft, gear)?;
    write_pareto(&out, &f)?;
    out.commit()?;
    if json {
        print!("{}", report::to_json(&f)?);
    } else {
        println!(
            "{}: lock-up time vs slip loss on cft {} (tau_k = {:.4}), gear {}; fastest lock-up {:.4} s",
            f.problem, f.cft_index, f.tau_k, f.gear, f.fastest_lockup_s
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
                    (true, Some(a)) => format!("{:+.2} % above the front", 100.0 * a),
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

pub fn cmd_report_seed(out: &crate::OutArgs) -> Result<ExitCode, KersError> {
    let charge = problem::load_problem("seed-charge", &[])?;
    let discharge = problem::load_problem("seed-discharge", &[])?;
    let mut out = out.open(
        "report seed",
        || Ok(PathBuf::from("results").join("report-seed")),
        &[],
    )?;
    let figs = seed_figures(&charge, &discharge)?;
    let files = write_figures(&out, &figs)?;
    out.commit()?;
    for f in &files {
        println!("wrote {}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}
