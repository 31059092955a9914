//! `closed-loop` output: `closed_loop.json`, `closed_loop.csv` (a row per controller and
//! scenario), `closed_loop.md` (the table), and the plots: F_N and slip on the worst
//! scenario, the gap to the clairvoyant optimum per scenario, and the compute time per
//! sample against the sample period.

use serde::Serialize;

use crate::control::clock::CpuClock;
use crate::control::MissPolicy;
use crate::error::KersError;
use crate::report::plot::{Dash, LinePlot, Role, Series};
use crate::report::ticks::time_label;
use crate::report::OutDir;
use crate::study::closed_loop::ClosedLoopStudy;

/// One row of `closed_loop.csv`.
#[derive(Debug, Clone, Serialize)]
struct Row<'a> {
    controller: &'a str,
    scenario: usize,
    scenario_name: &'a str,
    friction_factor: f64,
    mass_factor: f64,
    speed_factor: f64,
    lockup_time_s: Option<f64>,
    slip_loss_j: f64,
    objective: f64,
    feasible: bool,
    clairvoyant_objective: Option<f64>,
    gap_to_clairvoyant_rel: Option<f64>,
    missed: &'a str,
    missed_qp: Option<usize>,
}

fn rows(s: &ClosedLoopStudy) -> Vec<Row<'_>> {
    let mut out = Vec::new();
    for c in &s.controllers {
        for r in &c.results {
            let sc = &s.scenarios[r.scenario];
            out.push(Row {
                controller: &c.name,
                scenario: r.scenario,
                scenario_name: &sc.name,
                friction_factor: sc.friction_factor,
                mass_factor: sc.mass_factor,
                speed_factor: sc.speed_factor,
                lockup_time_s: r.lockup_time_s,
                slip_loss_j: r.slip_loss_j,
                objective: r.objective,
                feasible: r.feasible,
                clairvoyant_objective: sc.clairvoyant_objective,
                gap_to_clairvoyant_rel: r.gap_to_clairvoyant_rel,
                missed: &r.missed,
                missed_qp: r.missed_qp,
            });
        }
    }
    out
}

fn pct(v: Option<f64>) -> String {
    v.map_or("-".into(), |g| super::signed_percent(g, 2))
}

/// The table the command prints: [`table_md`] with each controller's compute time.
pub fn table(s: &ClosedLoopStudy) -> String {
    table_of(s, true)
}

/// `closed_loop.md`: a row per controller, with nothing that varies from run to run
/// (compute times are in the JSON's timing and `compute_time.svg`).
pub fn table_md(s: &ClosedLoopStudy) -> String {
    table_of(s, false)
}

fn table_of(s: &ClosedLoopStudy, compute: bool) -> String {
    let mut t = format!(
        "{} on {}; {} scenario{}, sample {} ms{}; {} [{}], {}\n\n",
        s.problem,
        s.chosen_by.describe(s.cft_index, s.tau_k, s.gear),
        s.scenarios.len(),
        if s.scenarios.len() == 1 { "" } else { "s" },
        s.sample_ms,
        if s.delay {
            " with a one-sample delay"
        } else {
            ""
        },
        s.objective_name,
        s.unit,
        if s.minimise { "minimised" } else { "maximised" },
    );
    t.push_str(
        "| controller | constraints met | mean | worst | mean gap | worst gap | QP missed |",
    );
    t.push_str(if compute {
        " CPU median / p99 / max [µs] | QP samples' CPU median / max [µs] | CPU over T/2 | \
         wall p99 / max [µs] | pre-empted |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n"
    } else {
        "\n|---|---|---|---|---|---|---|\n"
    });
    for (c, ct) in s.controllers.iter().zip(&s.timing.controllers) {
        t.push_str(&format!(
            "| {} | {}/{} | {:.6} | {:.6} | {} | {} | {} |",
            c.name,
            c.feasible_scenarios,
            c.results.len(),
            c.mean_objective,
            c.worst_objective,
            pct(c.mean_gap_rel),
            pct(c.worst_gap_rel),
            c.missed_qp.map_or("-".into(), |n| n.to_string()),
        ));
        if compute {
            let (cpu, wall) = (&ct.cpu, &ct.wall);
            let qp = ct.cpu_qp.as_ref().map_or("-".into(), |q| {
                format!("{:.2} / {:.2}", q.median_us, q.max_us)
            });
            t.push_str(&format!(
                " {:.2} / {:.2} / {:.2} | {qp} | {}/{} | {:.2} / {:.2} | {} |",
                cpu.median_us,
                cpu.p99_us,
                cpu.max_us,
                cpu.over_half_period,
                ct.samples,
                wall.p99_us,
                wall.max_us,
                ct.preempted
            ));
        }
        t.push('\n');
    }
    t.push_str(
        "\nGap: to the clairvoyant optimum (a solve with the scenario's true parameters), \
         over the scenarios where every constraint is met. QP missed: the MPC's samples \
         whose QP its bounded real-time step did not solve (see --mpc-on-miss).\n",
    );
    if compute {
        t.push_str(&format!(
            "Compute time per sample: the thread's CPU time{}, the real-time bound (T/2) \
             judged on it; QP samples: the MPC's samples that ran its real-time step, not a \
             clamp; pre-empted: samples over T/2 on the wall clock only (the host ran \
             something else meanwhile).\n",
            match s.timing.cpu_clock {
                CpuClock::Thread => "",
                CpuClock::Wall => " (this system has no thread clock: the wall clock)",
            }
        ));
    }
    t.push_str("\nLaws:\n");
    for c in &s.controllers {
        t.push_str(&format!("- {}: {}\n", c.name, c.law_shown));
    }
    t
}

fn worst_plots(s: &ClosedLoopStudy) -> (LinePlot, LinePlot) {
    let sc = &s.scenarios[s.worst_scenario];
    let title = |what: &str| format!("{what}, worst scenario: {}", sc.name);
    let mut force = LinePlot::new(
        &title("F_N command"),
        "time since the trigger [s]",
        "F_N [N]",
    );
    let mut slip = LinePlot::new(&title("Slip"), "time since the trigger [s]", "slip [rad/s]");
    for (i, (c, run)) in s.controllers.iter().zip(&s.worst_runs).enumerate() {
        let f = run.samples.iter().map(|x| (x.t_s, x.command_n)).collect();
        let sl = run.samples.iter().map(|x| (x.t_s, x.slip_rad_s)).collect();
        force
            .series
            .push(Series::of(Role::Peer(i), c.name.clone(), f));
        slip.series
            .push(Series::of(Role::Peer(i), c.name.clone(), sl));
    }
    if !s.worst_reference.is_empty() {
        let f = s.worst_reference.iter().map(|x| (x.0, x.1)).collect();
        let sl = s.worst_reference.iter().map(|x| (x.0, x.2)).collect();
        let name = "clairvoyant optimum";
        force.series.push(Series::of(Role::Optimum, name, f));
        slip.series.push(Series::of(Role::Optimum, name, sl));
    }
    (force, slip)
}

fn gap_plot(s: &ClosedLoopStudy) -> LinePlot {
    let mut p = LinePlot::new(
        &format!(
            "Gap to the clairvoyant optimum, {} (no point: a constraint missed)",
            s.problem
        ),
        "scenario",
        "gap [%]",
    );
    for (i, c) in s.controllers.iter().enumerate() {
        let pts = c
            .results
            .iter()
            .filter_map(|r| {
                r.gap_to_clairvoyant_rel
                    .map(|g| (r.scenario as f64, 100.0 * g))
            })
            .collect();
        p.series
            .push(Series::of(Role::Peer(i), c.name.clone(), pts).markers());
    }
    p.hlines.push((0.0, "clairvoyant".into()));
    p
}

/// Bins of the compute-time histogram: four a decade on a log axis, log10 of the time
/// in seconds from `LOG_RANGE.0` to `LOG_RANGE.1` (slower samples fall in the last bin).
const BINS: usize = 32;
const LOG_RANGE: (f64, f64) = (-9.0, -1.0);

/// The share of `times` (s) per bin, % at each bin's centre; each hump down to zero at
/// both sides, the empty stretches between left out.
fn histogram(times: impl Iterator<Item = f64>) -> Vec<(f64, f64)> {
    let (lo, hi) = LOG_RANGE;
    let w = (hi - lo) / BINS as f64;
    let mut counts = [0usize; BINS];
    let mut n = 0usize;
    for t in times {
        let x = t.max(1e-12).log10();
        counts[(((x - lo) / w).max(0.0) as usize).min(BINS - 1)] += 1;
        n += 1;
    }
    let near = |k: usize| {
        counts[k.saturating_sub(1)..(k + 2).min(BINS)]
            .iter()
            .any(|c| *c > 0)
    };
    (0..BINS)
        .map(|k| {
            let centre = 10f64.powf(lo + (k as f64 + 0.5) * w);
            let share = 100.0 * counts[k] as f64 / n.max(1) as f64;
            (centre, if near(k) { share } else { f64::NAN })
        })
        .collect()
}

/// Share of samples per bin of compute time, each controller's CPU time (solid) and wall
/// time (dotted, in the same colour), against the sample period.
fn compute_plot(s: &ClosedLoopStudy) -> LinePlot {
    let mut p = LinePlot::new(
        &format!(
            "Compute time per sample, {} (MPC misses: {}); CPU solid, wall dotted",
            s.problem,
            match s.mpc_on_miss {
                MissPolicy::Hold => "hold the plan",
                MissPolicy::Solve => "clarabel",
            }
        ),
        "compute time per sample (log scale; a CPU-clock reading itself takes about 1 µs)",
        "share of samples [%]",
    );
    for (i, (c, times)) in s.controllers.iter().zip(&s.compute).enumerate() {
        let cpu = histogram(times.iter().map(|t| t.cpu_s));
        let wall = histogram(times.iter().map(|t| t.wall_s));
        let look = Series::of(Role::Peer(i), c.name.clone(), cpu);
        let wall = Series {
            name: format!("{} (wall)", c.name),
            points: wall,
            ..look.clone()
        };
        p.series.push(look.dash(Dash::Solid));
        p.series.push(wall.dash(Dash::Dotted));
    }
    let period = s.sample_ms * 1e-3;
    p.vlines
        .push((period, format!("sample period T = {}", time_label(period))));
    p.vlines
        .push((0.5 * period, format!("T/2 = {}", time_label(0.5 * period))));
    p.log_x = true;
    p.x_format = Some(time_label);
    p.x_range = Some((10f64.powf(LOG_RANGE.0), 10f64.powf(LOG_RANGE.1)));
    p
}

/// Writes the study's files into `out` (rendered first, so a failure leaves none).
pub fn write_closed_loop(out: &OutDir, s: &ClosedLoopStudy) -> Result<(), KersError> {
    let (force, slip) = worst_plots(s);
    let plots = [
        ("worst_normal_force.svg", force),
        ("worst_slip.svg", slip),
        ("gap.svg", gap_plot(s)),
        ("compute_time.svg", compute_plot(s)),
    ];
    let rendered: Vec<(&str, String)> = plots
        .into_iter()
        .map(|(n, p)| p.to_svg().map(|svg| (n, svg)))
        .collect::<Result<_, _>>()?;
    let csv = crate::report::to_csv(&rows(s))?;
    let json = crate::report::to_json(s)?;
    out.write("closed_loop.csv", &csv)?;
    out.write("closed_loop.md", table_md(s).as_bytes())?;
    for (n, svg) in rendered {
        out.write(n, svg.as_bytes())?;
    }
    out.write("closed_loop.json", json.as_bytes())?;
    Ok(())
}
