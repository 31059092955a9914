//! Where one combination's solve time goes, as the median of 41 in-process solves (the
//! first, cold one included in the 41): wall, SQP, sensitivities, QP assembly, clarabel
//! and the active-set prediction, with the iteration and QP counts. For discharge every
//! gear of the problem's choices is solved (the wall time) and the first is broken down:
//! `choices.gear=G` picks one.
//!
//! `cargo run --release --example timing_breakdown -- [PROBLEM] [CFT] [KEY=VALUE ...]`,
//! e.g. `-- min-time-charge 3 solver.active_set_prediction=false` or
//! `-- min-time-discharge 7 choices.gear=2`.

use kers_opt::ocp::solve_problem;
use kers_opt::problem::{load_problem, Choice};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args.first().map_or("min-time-charge", |s| s.as_str());
    let cft: usize = args.get(1).map_or(Ok(3), |s| s.parse())?;
    let sets: Vec<String> = args.iter().skip(2).cloned().collect();
    let p = load_problem(name, &sets)?;
    let mut runs = Vec::new();
    for _ in 0..41 {
        let s = solve_problem(&p, Some(Choice::One(cft)), None)?;
        let iterations = s.combinations[0].iterations;
        runs.push((s.timing, iterations));
    }
    runs.sort_by(|a, b| a.0.wall_time_s.total_cmp(&b.0.wall_time_s));
    let (timing, iterations) = &runs[runs.len() / 2];
    let c = &timing.combinations[0];
    let t = &c.sqp;
    let ms = |s: f64| s * 1e3;
    println!(
        "{name}, j = {cft}, gear {}: the run with the median wall time of {}",
        c.gear,
        runs.len()
    );
    println!("  wall            {:8.3} ms", ms(timing.wall_time_s));
    println!("  SQP             {:8.3} ms", ms(c.solve_time_s));
    println!("  sensitivities   {:8.3} ms", ms(t.evaluation_s));
    println!("  QP assembly     {:8.3} ms", ms(t.qp_assembly_s));
    println!(
        "  QPs             {:8.3} ms: clarabel {:.3} ms, prediction {:.3} ms, structured {:.3} ms",
        ms(t.qp_solve_s),
        // The rest is clarabel's (0 up to rounding of the sum, never "-0.000").
        ms((t.qp_solve_s - t.qp_active_set_s - t.qp_structured_s).max(0.0)),
        ms(t.qp_active_set_s),
        ms(t.qp_structured_s)
    );
    println!(
        "  {iterations} SQP iterations, {} QPs ({} plain, {} by prediction, {} structured), {} clarabel interior-point iterations",
        t.qp_solves, t.qp_plain_solves, t.qp_active_set_solves, t.qp_structured_solves, t.qp_iterations
    );
    Ok(())
}
