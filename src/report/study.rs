//! Output of `compare`, `pareto` and `report seed`.

use std::path::PathBuf;

use crate::error::KersError;
use crate::report::plot::{LinePlot, Series};
use crate::report::OutDir;
use crate::sim::simulate::Sample;
use crate::study::compare::Comparison;
use crate::study::pareto::Front;
use crate::study::seed_figures::Figure;

fn opt_num(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |v| format!("{v:.digits$}"))
}

/// The comparison as a Markdown table.
pub fn compare_table(c: &Comparison) -> String {
    let mut s = format!(
        "{}: {} [{}], cft {} (tau_k = {:.4}), gear {}; optimum {}\n\n",
        c.problem, c.objective_name, c.unit, c.cft_index, c.tau_k, c.gear, c.optimum_status
    );
    s.push_str(
        "| controller | spec | lock-up [s] | to target [s] | slip loss [kJ] | energy [kJ] | peak F_N [N] | accel step at lock-up [m/s²] | objective | gap to optimum |\n",
    );
    s.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    for r in &c.rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {:.2} | {:.2} | {:.0} | {} | {:.6}{} | {} |\n",
            r.name,
            r.controller_short,
            opt_num(r.lockup_time_s, 4),
            opt_num(r.time_to_target_s, 4),
            r.slip_loss_j / 1e3,
            r.energy_exchanged_j / 1e3,
            r.peak_normal_force_n,
            opt_num(r.lockup_accel_step_m_s2, 2),
            r.objective,
            if r.feasible { "" } else { " (infeasible)" },
            r.gap_to_optimum_rel
                .map_or("–".into(), |g| format!("{:+.2} %", 100.0 * g)),
        ));
    }
    s
}

fn overlay(
    c: &Comparison,
    title: &str,
    y: &str,
    only: Option<&[&str]>,
    f: &dyn Fn(&Sample) -> f64,
) -> LinePlot {
    let mut p = LinePlot::new(
        &format!("{title} ({}, cft {})", c.problem, c.cft_index),
        "time since trigger [s]",
        y,
    );
    for (i, run) in c.runs.iter().enumerate() {
        if only.is_some_and(|o| !o.contains(&run.row.name.as_str())) {
            continue;
        }
        let pts = run
            .samples
            .iter()
            .map(|s| (s.t_since_trigger_s, f(s)))
            .collect();
        let mut s = Series::line(run.row.name.clone(), pts, i);
        if run.row.kind == "baseline" {
            s = s.dashed();
        }
        p.series.push(s);
    }
    p
}

/// Writes `table.md`, `table.csv`, `compare.json` and the overlay plots.
pub fn write_compare(out: &OutDir, c: &Comparison) -> Result<Vec<PathBuf>, KersError> {
    let mut files = vec![
        out.write("table.md", compare_table(c).as_bytes())?,
        out.write_csv("table.csv", &c.rows)?,
        out.write_json("compare.json", c)?,
    ];
    let plots = [
        (
            "normal_force.svg",
            overlay(c, "Clutch normal force", "F_N [N]", None, &|s| {
                s.normal_force_n
            }),
        ),
        (
            "vehicle_speed.svg",
            overlay(c, "Vehicle speed", "v [km/h]", None, &|s| s.speed_kmh),
        ),
        (
            "flywheel_energy.svg",
            overlay(
                c,
                "KERS-side kinetic energy (flywheel, CFT, plate)",
                "E_kers [kJ]",
                None,
                &|s| s.e_kers_j / 1e3,
            ),
        ),
        (
            "slip.svg",
            overlay(
                c,
                "Clutch slip (plate speed difference)",
                "s [rad/s]",
                None,
                &|s| s.slip_rad_s,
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
    for (i, run) in c.runs.iter().enumerate() {
        if !["optimum", "p:50", "tuned pi"].contains(&run.row.name.as_str()) {
            continue;
        }
        let pts = |f: fn(&Sample) -> f64| {
            run.samples
                .iter()
                .map(|s| (s.t_since_trigger_s, f(s)))
                .collect()
        };
        p.series.push(Series::line(
            format!("{} w_cv", run.row.name),
            pts(|s| s.w_cv_rad_s),
            i,
        ));
        p.series.push(
            Series::line(format!("{} w_ck", run.row.name), pts(|s| s.w_ck_rad_s), i).dashed(),
        );
    }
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
        front.clone(),
        0,
    ));
    p.series.push(Series::line("", front, 0).markers());
    let (mut base, mut tuned) = (Vec::new(), Vec::new());
    for c in &f.controllers {
        if let (Some(t), true) = (c.lockup_time_s, c.reached_target) {
            let pt = (t, c.slip_loss_j / 1e3);
            let label = match c.above_front_rel {
                Some(a) => format!("{} {:+.1} %", c.name, 100.0 * a),
                None => c.name.clone(),
            };
            p.annotations.push((pt.0, pt.1, label));
            if c.name.starts_with("tuned") {
                tuned.push(pt);
            } else {
                base.push(pt);
            }
        }
    }
    p.series
        .push(Series::line("report baselines (percent above the front)", base, 1).markers());
    p.series
        .push(Series::line("tuned P and PI", tuned, 2).markers());
    p.legend_lower_left = true;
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
                let mut s = Series::line(c.label.clone(), c.points.clone(), i);
                if c.dashed {
                    s = s.dashed();
                }
                p.series.push(s);
            }
            out.write(&format!("{}.svg", f.name), p.to_svg()?.as_bytes())
        })
        .collect()
}
