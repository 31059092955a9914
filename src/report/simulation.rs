//! `simulate` output: the summary (JSON), the trajectory (CSV) and its plots (SVG).

use serde::Serialize;

use crate::error::KersError;
use crate::model::ledger::Ledger;
use crate::model::plant::{Direction, Plant};
use crate::problem::constraints::Verdict;
use crate::problem::run::EventRun;
use crate::problem::{Problem, Provenance};
use crate::report::plot::{LinePlot, Series};
use crate::report::OutDir;
use crate::sim::simulate::{EndReason, Extremes};
use crate::sim::simulate::{Sample, SimResult};
use crate::sim::Controller;
use crate::tune::ratio::{choose, ChosenBy};

/// Integrator figures of a run.
#[derive(Debug, Clone, Serialize)]
pub struct IntegratorReport {
    /// The integrator: `dormand-prince-5(4)`, adaptive with dense output (docs/model.md §4).
    pub method: &'static str,
    /// Its relative tolerance (the problem file's `integrator.rtol`).
    pub rtol: f64,
    /// Accepted steps (rejected ones not counted).
    pub steps: usize,
    /// Evaluations of the right-hand side.
    pub rhs_evals: usize,
}

/// `summary.json` of `simulate`. Times are from the trigger.
#[derive(Debug, Clone, Serialize)]
pub struct SimSummary {
    /// The problem's name.
    pub problem: String,
    /// The `--set` overrides and the content hash of the problem run.
    pub provenance: Provenance,
    /// Parameter preset: `default` or `seed` (docs/model.md §2).
    pub preset: &'static str,
    /// Model formulation: `consistent` (docs/model.md §4.1) or `seed` (§4.2).
    pub formulation: &'static str,
    /// Charge or discharge.
    pub direction: Direction,
    /// The CFT ratio index j of the run.
    pub cft_index: usize,
    /// Its CFT ratio tau_k,j (−).
    pub tau_k: f64,
    /// The gear of the run.
    pub gear: usize,
    /// Where the ratio and the gear came from (`cft_source`, `gear_source`; see
    /// [`crate::tune::ratio`]).
    #[serde(flatten)]
    pub chosen_by: ChosenBy,
    /// The controller's spec, as `--controller` takes it.
    pub controller: String,
    /// The spec as people read it (the headline's, the plots').
    #[serde(skip)]
    pub controller_shown: String,
    /// The problem states an actuator rate limit, so F_N follows the command behind
    /// Fdot_max.
    pub rate_limited: bool,
    /// Time from the trigger to lock-up, s (0: locked at the trigger; null: never).
    pub lockup_time_s: Option<f64>,
    /// Time from the trigger to the end of the KERS event, s (the horizon when it is
    /// still on there).
    pub end_time_s: f64,
    /// Why the KERS event ended.
    pub end_reason: EndReason,
    /// Vehicle speed 1 s after the trigger, km/h (null when the run is shorter).
    pub speed_kmh_at_1s: Option<f64>,
    /// Vehicle speed at the end of the run, km/h.
    pub final_speed_kmh: f64,
    /// Highest vehicle speed from the trigger on, km/h.
    pub peak_speed_kmh: f64,
    /// 1/2 J_f w_f² at the end of the run, J.
    pub flywheel_energy_j: f64,
    /// Flywheel energy at the end of the run minus at the trigger, J: positive when
    /// charged, negative when given up (discharge).
    pub flywheel_energy_change_j: f64,
    /// Clutch loss of the slip phase (up to lock-up), J.
    pub slip_loss_j: f64,
    /// Highest clamping force F_N applied while slipping, N (null: the clutch never
    /// slipped, as when it locks at the trigger; a locked clutch holds F_N,max).
    pub peak_normal_force_n: Option<f64>,
    /// F_N just before lock-up, N (the smooth-lock-up measure; 0 when locked at the
    /// trigger, null when it never locks).
    pub lockup_normal_force_n: Option<f64>,
    /// Kinetic energy at the start of the run, vehicle side plus KERS side, J: the E(0)
    /// the ledger closes against (docs/model.md §4.3).
    pub initial_energy_j: f64,
    /// The energy ledger at the end of the run, J, and its imbalance (docs/model.md §4.3).
    pub ledger: Ledger,
    /// The trigger state, peaks and binding limits of the event.
    pub extremes: Extremes,
    /// Every constraint of the problem, judged on this run: met or missed, by how much
    /// and when (docs/model.md §5).
    pub constraints: Verdict,
    /// How the run starts: the scenario as written (with its lead-in), or the event from
    /// the trigger state when another gear than the scenario's is asked for.
    pub start: String,
    /// Integrator figures.
    pub integrator: IntegratorReport,
}

impl SimSummary {
    /// The summary of run `r` of `problem` on `plant` (its ratio and gear chosen by
    /// `chosen_by`) with `controller`, the verdict of its constraint set and
    /// how it started (`start`).
    pub fn new(
        problem: &Problem,
        plant: &Plant,
        chosen_by: ChosenBy,
        controller: &Controller,
        r: &SimResult,
        constraints: Verdict,
        start: String,
    ) -> Self {
        let f = &problem.file();
        SimSummary {
            problem: f.name.clone(),
            provenance: problem.provenance().clone(),
            preset: f.preset.name(),
            formulation: plant.formulation.name(),
            direction: plant.direction,
            cft_index: plant.cft_index,
            tau_k: plant.tau_k,
            gear: plant.gear,
            chosen_by,
            controller: controller.to_string(),
            controller_shown: controller.short_spec(),
            rate_limited: f.constraints.rate_limit.is_some(),
            lockup_time_s: r.lockup_time_s,
            end_time_s: r.end_time_s,
            end_reason: r.end_reason,
            speed_kmh_at_1s: r.speed_kmh_at_1s,
            final_speed_kmh: r.final_speed_kmh,
            peak_speed_kmh: r.peak_speed_kmh,
            flywheel_energy_j: r.flywheel_energy_j,
            flywheel_energy_change_j: r.flywheel_energy_j - r.flywheel_energy_start_j,
            slip_loss_j: r.slip_loss_j,
            peak_normal_force_n: r.peak_normal_force_n,
            lockup_normal_force_n: r.lockup_force_n,
            initial_energy_j: r.initial_energy_j,
            ledger: r.ledger,
            extremes: r.extremes,
            constraints,
            start,
            integrator: IntegratorReport {
                method: "dormand-prince-5(4)",
                rtol: f.integrator.rtol,
                steps: r.steps,
                rhs_evals: r.rhs_evals,
            },
        }
    }
}

/// Samples `simulate` records over the run (its trajectory and plots).
pub const SIM_SAMPLES: f64 = 2000.0;

/// The run of `simulate` (the command line's and the Python package's): one event of
/// `problem` with `controller` on (`cft`, `gear`), [`SIM_SAMPLES`] samples recorded, and
/// its summary (`summary.json`). What is not given is chosen as every command chooses
/// it ([`crate::tune::ratio`]): the optimum's where the problem has an objective, else
/// the scenario's.
pub fn simulate_summary(
    problem: &Problem,
    controller: &Controller,
    cft: Option<usize>,
    gear: Option<usize>,
) -> Result<(EventRun, SimSummary), KersError> {
    let chosen = choose(problem, cft, gear)?;
    let (cft, gear) = chosen.args();
    let run = problem.simulate_event(controller, cft, gear, SIM_SAMPLES)?;
    let summary = SimSummary::new(
        problem,
        &run.plant,
        chosen.by,
        controller,
        &run.result,
        run.verdict.clone(),
        run.start.clone(),
    );
    Ok((run, summary))
}

fn series(samples: &[Sample], f: impl Fn(&Sample) -> f64) -> Vec<(f64, f64)> {
    samples.iter().map(|s| (s.t_s, f(s))).collect()
}

/// Event markers shared by the trajectory plots.
fn markers(summary: &SimSummary, trigger_s: f64) -> Vec<(f64, String)> {
    let mut v = Vec::new();
    if trigger_s > 0.0 {
        v.push((trigger_s, "trigger".to_string()));
    }
    if let Some(t) = summary.lockup_time_s {
        v.push((trigger_s + t, format!("lock-up {t:.3} s")));
    }
    if !matches!(
        summary.end_reason,
        EndReason::HorizonWhileLocked | EndReason::HorizonWhileSlipping
    ) {
        v.push((
            trigger_s + summary.end_time_s,
            summary.end_reason.name().replace('_', " "),
        ));
    }
    v
}

/// Writes `summary.json`, `trajectory.csv` and the SVG plots into `out`.
pub fn write_simulation(
    out: &OutDir,
    summary: &SimSummary,
    r: &SimResult,
    trigger_s: f64,
) -> Result<(), KersError> {
    let s = &r.samples;
    let vl = markers(summary, trigger_s);
    let who = format!(
        "{} · {} · tau_k = {:.4} · gear {}",
        summary.problem, summary.controller_shown, summary.tau_k, summary.gear
    );
    let mut plots = Vec::new();

    let mut p = LinePlot::new(
        &format!("Clutch plate speeds ({who})"),
        "time [s]",
        "plate speed [rad/s]",
    );
    p.series.push(Series::line(
        "w_cv (vehicle side)",
        series(s, |x| x.w_cv_rad_s),
        0,
    ));
    p.series
        .push(Series::line("w_ck (KERS side)", series(s, |x| x.w_ck_rad_s), 1).dashed());
    p.vlines = vl.clone();
    plots.push(("plate_speeds.svg", p));

    let mut p = LinePlot::new(
        &format!("Vehicle speed ({who})"),
        "time [s]",
        "speed [km/h]",
    );
    p.series
        .push(Series::line("v", series(s, |x| x.speed_kmh), 0));
    p.vlines = vl.clone();
    plots.push(("vehicle_speed.svg", p));

    let mut p = LinePlot::new(
        &format!("Flywheel speed ({who})"),
        "time [s]",
        "flywheel [rpm]",
    );
    p.series
        .push(Series::line("w_f", series(s, |x| x.flywheel_rpm), 2));
    p.vlines = vl.clone();
    plots.push(("flywheel_rpm.svg", p));

    let mut p = LinePlot::new(
        &format!("Clutch normal force ({who})"),
        "time [s]",
        "F_N [N]",
    );
    p.series.push(Series::line(
        "F_N applied (F_N,max held while locked)",
        series(s, |x| x.normal_force_n),
        3,
    ));
    if s.iter().any(|x| {
        (x.normal_force_command_n - x.normal_force_n).abs() > 1e-6 * x.normal_force_n.abs().max(1.0)
    }) {
        p.series.push(
            Series::line("F_N commanded", series(s, |x| x.normal_force_command_n), 1).dashed(),
        );
    }
    p.vlines = vl.clone();
    plots.push(("normal_force.svg", p));

    let mut p = LinePlot::new(&format!("CVT ratio ({who})"), "time [s]", "tau_cvt [-]");
    p.series
        .push(Series::line("tau_cvt", series(s, |x| x.tau_cvt), 4));
    p.vlines = vl.clone();
    plots.push(("tau_cvt.svg", p));

    let kj = 1e-3;
    let mut p = LinePlot::new(&format!("Energy ledger ({who})"), "time [s]", "energy [kJ]");
    p.series.push(Series::line(
        "vehicle kinetic",
        series(s, |x| x.e_vehicle_j * kj),
        0,
    ));
    p.series.push(Series::line(
        "KERS kinetic",
        series(s, |x| x.e_kers_j * kj),
        2,
    ));
    p.series.push(Series::line(
        "clutch loss",
        series(s, |x| x.clutch_loss_j * kj),
        1,
    ));
    if r.ledger.brake_work_j > 0.0 {
        p.series.push(Series::line(
            "friction brakes",
            series(s, |x| x.brake_work_j * kj),
            5,
        ));
    }
    p.series
        .push(Series::line("aero", series(s, |x| x.aero_work_j * kj), 7));
    if r.ledger.engine_work_j > 0.0 {
        p.series.push(Series::line(
            "engine (delivered)",
            series(s, |x| x.engine_work_j * kj),
            3,
        ));
    }
    p.series.push(
        Series::line(
            format!("imbalance (end: {:.2e} of E0)", r.ledger.imbalance_rel),
            series(s, |x| x.imbalance_j * kj),
            4,
        )
        .dashed(),
    );
    p.vlines = vl;
    plots.push(("energy_ledger.svg", p));

    // Render everything first, so that a failing plot leaves no partial set.
    let rendered: Vec<(&str, String)> = plots
        .into_iter()
        .map(|(n, p)| p.to_svg().map(|svg| (n, svg)))
        .collect::<Result<_, _>>()?;
    let csv = crate::report::to_csv(s)?;
    let json = crate::report::to_json(summary)?;
    out.write("trajectory.csv", &csv)?;
    for (n, svg) in rendered {
        out.write(n, svg.as_bytes())?;
    }
    out.write("summary.json", json.as_bytes())?;
    Ok(())
}

/// The headline numbers of a run, one line for the terminal.
pub fn headline(summary: &SimSummary) -> String {
    let lock = summary
        .lockup_time_s
        .map(|t| format!("lock-up at {t:.3} s"))
        .unwrap_or_else(|| "never locks".into());
    let what = match summary.direction {
        Direction::Charge => "stored",
        Direction::Discharge => "given up",
    };
    let after_1s = summary
        .speed_kmh_at_1s
        .map_or("– (the run is shorter)".into(), |v| format!("{v:.1}"));
    format!(
        "{} [{} formulation, {}] on {}\n{lock}; KERS event ends at {:.3} s ({}); \
         flywheel energy {what} {:.1} kJ; slip loss {:.1} kJ; speed {after_1s} km/h after 1 s, peak {:.1}, final {:.1}; \
         ledger imbalance {:.2e} of E0",
        summary.problem,
        summary.formulation,
        summary.controller_shown,
        summary
            .chosen_by
            .describe(summary.cft_index, summary.tau_k, summary.gear),
        summary.end_time_s,
        summary.end_reason.name().replace('_', " "),
        summary.flywheel_energy_change_j.abs() / 1e3,
        summary.slip_loss_j / 1e3,
        summary.peak_speed_kmh,
        summary.final_speed_kmh,
        summary.ledger.imbalance_rel
    ) + &constraint_line(&summary.constraints)
}

/// "; constraints: all met" or what each missed constraint misses by.
pub fn constraint_line(v: &Verdict) -> String {
    let binding: Vec<String> = v
        .checks
        .iter()
        .filter(|c| c.met)
        .filter_map(|c| {
            c.note
                .as_ref()
                .map(|n| format!("{}: {n}", c.constraint.label()))
        })
        .collect();
    let binding = if binding.is_empty() {
        String::new()
    } else {
        format!(" ({})", binding.join("; "))
    };
    if v.met {
        format!("; constraints: all met{binding}")
    } else {
        format!("\nconstraints missed: {}{binding}", v.summary())
    }
}
