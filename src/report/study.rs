//! Output of `compare`, `pareto` and `report seed`.

use std::path::PathBuf;

use crate::problem::constraints::{quantity, ConstraintKind};

use crate::error::KersError;
use crate::model::plant::Phase;
use crate::report::plot::{Dash, LinePlot, Role, Series};
use crate::report::OutDir;
use crate::sim::simulate::Sample;
use crate::study::compare::{CompareRun, Comparison};
use crate::study::pareto::Front;
use crate::study::seed_figures::Figure;
use crate::study::RowKind;
use crate::tune::gains::ControllerKind;

fn opt_num(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |v| format!("{v:.digits$}"))
}

/// Why a row's peak F_N while slipping is blank.
const NO_SLIP_NOTE: &str = "- peak F_N slipping –: the clutch never slips after the trigger \
     (it locks at once, or never engages); a locked clutch holds F_N,max";

/// The comparison as a Markdown table.
pub fn compare_table(c: &Comparison) -> String {
    let mut s = format!(
        "{}: {} [{}] on {}; optimum {}\n\n",
        c.problem,
        c.objective_name,
        c.unit,
        c.chosen_by.describe(c.cft_index, c.tau_k, c.gear),
        c.optimum_status
    );
    let kinds = constraint_columns(c);
    let mut head = format!(
        "| controller | spec | lock-up [s] | to target [s] | slip loss [kJ] | energy [kJ] | peak F_N slipping [N] | accel step at lock-up [m/s²] | {} [{}] | gap to optimum |",
        c.objective_name, c.unit
    );
    for k in &kinds {
        head.push_str(&format!(" {} [{}] |", k.label(), limit_of(c, *k)));
    }
    s.push_str(&head);
    s.push('\n');
    s.push_str(&"|---".repeat(10 + kinds.len()));
    s.push_str("|\n");
    for r in &c.rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {:.2} | {:.2} | {} | {} | {} | {} |",
            r.name,
            r.controller_short,
            opt_num(r.lockup_time_s, 4),
            opt_num(r.time_to_target_s, 4),
            r.slip_loss_j / 1e3,
            r.energy_exchanged_j / 1e3,
            opt_num(r.peak_normal_force_n, 0),
            opt_num(r.lockup_accel_step_m_s2, 2),
            // A run that misses a constraint has no objective to set against the optimum.
            opt_num(r.objective.filter(|_| r.feasible), 6),
            match (r.feasible, r.gap_to_optimum_rel) {
                (false, _) => "misses (see below)".into(),
                (true, g) => g.map_or("–".into(), |g| super::signed_percent(g, 2)),
            },
        ));
        for k in &kinds {
            let cell = r
                .constraints
                .iter()
                .find(|x| x.constraint == *k)
                .map_or("–".into(), |x| x.cell());
            s.push_str(&format!(" {cell} |"));
        }
        s.push('\n');
    }
    // Rows that miss the same way share a line.
    let mut by_reason: Vec<(&str, Vec<&str>)> = Vec::new();
    for r in &c.rows {
        let Some(m) = r.missed.as_deref() else {
            continue;
        };
        match by_reason.iter_mut().find(|(reason, _)| *reason == m) {
            Some((_, names)) => names.push(&r.name),
            None => by_reason.push((m, vec![&r.name])),
        }
    }
    let missed: Vec<String> = by_reason
        .iter()
        .map(|(m, names)| format!("- {}: {m}", names.join(", ")))
        .collect();
    if !missed.is_empty() {
        s.push_str(&format!(
            "\nMissed (no {} and no gap for these rows):\n{}\n",
            c.objective_name,
            missed.join("\n")
        ));
    }
    let mut notes: Vec<String> = c
        .rows
        .iter()
        .filter_map(|r| r.note.as_ref().map(|n| format!("- {}: {n}", r.name)))
        .collect();
    if c.rows.iter().any(|r| r.peak_normal_force_n.is_none()) {
        notes.push(NO_SLIP_NOTE.into());
    }
    if !notes.is_empty() {
        s.push_str(&format!("\nNotes:\n{}\n", notes.join("\n")));
    }
    s
}

/// The constraints the table shows a column for: every one the problem states, and the
/// plant's own limits where some row misses them.
fn constraint_columns(c: &Comparison) -> Vec<ConstraintKind> {
    let mut kinds: Vec<ConstraintKind> = Vec::new();
    for r in &c.rows {
        for x in &r.constraints {
            let plant_limit = matches!(
                x.constraint,
                ConstraintKind::FlywheelSpeedLimit | ConstraintKind::RevLimit
            );
            if (!plant_limit || !x.met) && !kinds.contains(&x.constraint) {
                kinds.push(x.constraint);
            }
        }
    }
    kinds
}

/// The limit of a constraint column, for its header ("0.237 s").
fn limit_of(c: &Comparison, k: ConstraintKind) -> String {
    c.rows
        .iter()
        .flat_map(|r| r.constraints.iter())
        .find(|x| x.constraint == k)
        .map_or(String::new(), |x| quantity(x.limit, x.unit))
}

/// `table.csv`: the table's columns, one per constraint after the fixed ones.
pub fn compare_csv(c: &Comparison) -> Result<Vec<u8>, KersError> {
    let kinds = constraint_columns(c);
    let mut w = csv::Writer::from_writer(Vec::new());
    let err = |e: csv::Error| KersError::output("table.csv", e);
    let mut head: Vec<String> = [
        "name",
        "kind",
        "controller",
        "end_reason",
        "lockup_time_s",
        "time_to_target_s",
        "slip_loss_j",
        "energy_exchanged_j",
        "peak_normal_force_n",
        "lockup_accel_step_m_s2",
        "objective",
        "feasible",
        "gap_to_optimum_rel",
        "missed",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for k in &kinds {
        head.push(format!("{}_met", k.key()));
        head.push(format!(
            "{}_violation_{}",
            k.key(),
            k.unit().replace('/', "_per_")
        ));
    }
    w.write_record(&head).map_err(err)?;
    let o = |v: Option<f64>| v.map_or(String::new(), |x| x.to_string());
    for r in &c.rows {
        let mut rec = vec![
            r.name.clone(),
            r.kind.name().to_string(),
            r.controller.clone(),
            r.end_reason.name().to_string(),
            o(r.lockup_time_s),
            o(r.time_to_target_s),
            r.slip_loss_j.to_string(),
            r.energy_exchanged_j.to_string(),
            o(r.peak_normal_force_n),
            o(r.lockup_accel_step_m_s2),
            o(r.objective),
            r.feasible.to_string(),
            o(r.gap_to_optimum_rel),
            r.missed.clone().unwrap_or_default(),
        ];
        for k in &kinds {
            let x = r.constraints.iter().find(|x| x.constraint == *k);
            rec.push(x.map_or(String::new(), |x| x.met.to_string()));
            rec.push(x.map_or(String::new(), |x| x.violation.to_string()));
        }
        w.write_record(&rec).map_err(err)?;
    }
    w.into_inner()
        .map_err(|e| KersError::output("table.csv", e))
}

/// The role of each run in the comparison plots (its look is the style table's): the
/// optimum, the report's baselines and the tuned controllers, each numbered in its kind.
fn run_roles(c: &Comparison) -> Vec<Role> {
    let (mut nb, mut nt) = (0, 0);
    c.runs
        .iter()
        .map(|run| match run.row.kind {
            RowKind::Optimum => Role::Optimum,
            RowKind::Baseline => {
                nb += 1;
                Role::Baseline(nb - 1)
            }
            RowKind::Tuned => {
                nt += 1;
                Role::Tuned(nt - 1)
            }
        })
        .collect()
}

/// When a run's event ends: the last sample with the clutch engaged (or the target, if
/// later).
fn event_end(run: &CompareRun) -> f64 {
    let engaged = run
        .samples
        .iter()
        .rev()
        .find(|s| s.phase != Phase::Off)
        .map_or(0.0, |s| s.t_since_trigger_s);
    engaged.max(run.row.time_to_target_s.unwrap_or(0.0))
}

/// The time the comparison plots show: 1.25 × the latest event end among the runs,
/// within the recorded horizon (a discharge records 30 s, its slip phase lasts 0.1 s).
fn shown_span(c: &Comparison) -> f64 {
    let horizon = c
        .runs
        .iter()
        .filter_map(|r| r.samples.last())
        .map(|s| s.t_since_trigger_s)
        .fold(0.0, f64::max);
    let end = c.runs.iter().map(event_end).fold(0.0, f64::max);
    if end > 0.0 {
        (1.25 * end).min(horizon)
    } else {
        horizon
    }
}

/// The time the slip plots show: 1.25 × the latest lock-up (the whole span when some
/// run never locks up or none slips).
fn slip_span(c: &Comparison) -> f64 {
    let all = shown_span(c);
    let locks: Option<Vec<f64>> = c.rows.iter().map(|r| r.lockup_time_s).collect();
    match locks.map(|l| l.into_iter().fold(0.0, f64::max)) {
        Some(t) if t > 0.0 => (1.25 * t).min(all),
        _ => all,
    }
}

fn overlay(
    c: &Comparison,
    title: &str,
    y: &str,
    span: f64,
    f: &dyn Fn(&CompareRun) -> Vec<(f64, f64)>,
) -> LinePlot {
    let mut p = LinePlot::new(
        &format!("{title} ({}, cft {})", c.problem, c.cft_index),
        "time since trigger [s]",
        y,
    );
    for (run, role) in c.runs.iter().zip(run_roles(c)) {
        p.series
            .push(Series::of(role, run.row.name.clone(), f(run)));
    }
    p.x_range = Some((0.0, span));
    p
}

/// A sample quantity over time, from the trigger on.
fn trace(f: fn(&Sample) -> f64) -> impl Fn(&CompareRun) -> Vec<(f64, f64)> {
    move |run| {
        run.samples
            .iter()
            .filter(|s| s.t_since_trigger_s >= 0.0)
            .map(|s| (s.t_since_trigger_s, f(s)))
            .collect()
    }
}

/// F_N of every controller up to its lock-up (the slip phase, where the controllers
/// differ; each then holds F_N,max, which would bury the curves).
fn slip_overlay(c: &Comparison) -> LinePlot {
    overlay(
        c,
        "Clutch normal force until lock-up (F_N,max is held after it)",
        "F_N [N]",
        slip_span(c),
        &|run| {
            run.samples
                .iter()
                .filter(|x| x.phase == Phase::Slip)
                .map(|x| (x.t_since_trigger_s, x.normal_force_n))
                .collect()
        },
    )
}

/// Writes `table.md`, `table.csv`, `compare.json` and the overlay plots.
pub fn write_compare(out: &OutDir, c: &Comparison) -> Result<Vec<PathBuf>, KersError> {
    let mut files = vec![
        out.write("table.md", compare_table(c).as_bytes())?,
        out.write("table.csv", &compare_csv(c)?)?,
        out.write_json("compare.json", c)?,
    ];
    let span = shown_span(c);
    let plots = [
        ("normal_force.svg", slip_overlay(c)),
        (
            "vehicle_speed.svg",
            overlay(
                c,
                "Vehicle speed",
                "v [km/h]",
                span,
                &trace(|s| s.speed_kmh),
            ),
        ),
        (
            "flywheel_energy.svg",
            overlay(
                c,
                "KERS-side kinetic energy (flywheel, CFT, plate)",
                "E_kers [kJ]",
                span,
                &trace(|s| s.e_kers_j / 1e3),
            ),
        ),
        (
            "slip.svg",
            overlay(
                c,
                "Clutch slip (plate speed difference)",
                "s [rad/s]",
                slip_span(c),
                &trace(|s| s.slip_rad_s),
            ),
        ),
    ];
    for (name, p) in plots {
        files.push(out.write(name, p.to_svg()?.as_bytes())?);
    }
    // Plate speeds: both plates of the optimum, the report's p:50 and the tuned PI.
    let mut p = LinePlot::new(
        &format!("Plate speeds ({}, cft {})", c.problem, c.cft_index),
        "time since trigger [s]",
        "plate speed [rad/s]",
    );
    for (run, role) in c.runs.iter().zip(run_roles(c)) {
        // The optimum, the problem's baseline and the tuned PI.
        let r = &run.row;
        let shown = r.kind == RowKind::Optimum
            || (r.kind == RowKind::Baseline && r.controller == c.baseline_controller)
            || r.tuned == Some(ControllerKind::Pi);
        if !shown {
            continue;
        }
        for (plate, f, dash) in [
            (
                "w_cv",
                (|s: &Sample| s.w_cv_rad_s) as fn(&Sample) -> f64,
                Dash::Solid,
            ),
            ("w_ck", |s: &Sample| s.w_ck_rad_s, Dash::Dashed),
        ] {
            p.series
                .push(Series::of(role, format!("{} {plate}", r.name), trace(f)(run)).dash(dash));
        }
    }
    p.x_range = Some((0.0, span));
    files.push(out.write("plate_speeds.svg", p.to_svg()?.as_bytes())?);
    Ok(files)
}

/// Writes `front.json`, `front.csv`, `controllers.csv` and `pareto.svg`.
pub fn write_pareto(out: &OutDir, f: &Front) -> Result<Vec<PathBuf>, KersError> {
    let mut files = vec![
        out.write_json("front.json", f)?,
        out.write_csv("front.csv", &f.points)?,
        out.write_csv("controllers.csv", &f.controllers)?,
    ];
    let mut p = LinePlot::new(
        &format!(
            "Lock-up time vs slip loss ({}, cft {}): the optimal front and the controllers",
            f.problem, f.cft_index
        ),
        "lock-up time [s]",
        "slip loss [kJ]",
    );
    let front: Vec<(f64, f64)> = f
        .points
        .iter()
        .filter_map(|p| p.slip_loss_j.map(|q| (p.deadline_s, q / 1e3)))
        .collect();
    p.series.push(Series::line(
        "optimal front (min slip loss by the deadline)",
        front,
        0,
    ));
    // Tuned points filled, baselines as larger outlines over them: a baseline and a
    // tuned controller on the same spot both show.
    let (mut base, mut tuned) = (Vec::new(), Vec::new());
    for c in &f.controllers {
        if let (Some(t), true) = (c.lockup_time_s, c.reached_target) {
            let pt = (t, c.slip_loss_j / 1e3);
            let label = match c.above_front_rel {
                Some(a) => format!("{} {}", c.name, super::signed_percent(a, 1)),
                None => c.name.clone(),
            };
            p.annotations.push((pt.0, pt.1, label));
            if c.kind == RowKind::Tuned {
                tuned.push(pt);
            } else {
                base.push(pt);
            }
        }
    }
    let points = |role, name: &str, pts| Series::of(role, name, pts).markers();
    p.series.push(points(
        Role::Baseline(1),
        "report baselines (percent above the front)",
        base,
    ));
    p.series
        .push(points(Role::Tuned(0), "tuned P and PI", tuned));
    p.vlines
        .push((f.fastest_lockup_s, "fastest lock-up (F_N,max)".into()));
    files.push(out.write("pareto.svg", p.to_svg()?.as_bytes())?);
    Ok(files)
}

/// Writes one SVG per figure.
pub fn write_figures(out: &OutDir, figs: &[Figure]) -> Result<Vec<PathBuf>, KersError> {
    figs.iter()
        .map(|f| {
            let mut p = LinePlot::new(&f.title, &f.x_label, &f.y_label);
            for (i, c) in f.curves.iter().enumerate() {
                let mut s = Series::of(Role::Peer(i), c.label.clone(), c.points.clone());
                if c.dashed {
                    s = s.dashed();
                }
                p.series.push(s);
            }
            out.write(&format!("{}.svg", f.name), p.to_svg()?.as_bytes())
        })
        .collect()
}
