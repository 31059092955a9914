//! `solve` output: solution.json, one CSV per combination, and the plots of the best.

use crate::error::KersError;
use crate::ocp::solve::{Combination, Solution, Status};
use crate::report::plot::{Bar, BarChart, LinePlot, Role, Series};
use crate::report::{to_csv, to_json, OutDir};

fn pts(c: &Combination, f: impl Fn(&crate::ocp::solve::ProfileRow) -> f64) -> Vec<(f64, f64)> {
    c.profile.iter().map(|r| (r.t_s, f(r))).collect()
}

/// Writes everything; renders first so that a failure leaves no partial set.
pub fn write_solution(out: &OutDir, sol: &Solution) -> Result<Vec<String>, KersError> {
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    for c in &sol.combinations {
        if !c.profile.is_empty() {
            files.push((
                format!("profile_cft{}_gear{}.csv", c.cft_index, c.gear),
                to_csv(&c.profile)?,
            ));
        }
    }
    if let Some(best) = sol.combinations.first().filter(|c| !c.profile.is_empty()) {
        let base = best.baseline.as_ref();
        let t_show = 1.25
            * (best.phase_durations_s[0] + best.phase_durations_s[1])
                .max(base.map(|r| r.end_time_s).unwrap_or(0.0));
        let bs = |f: &dyn Fn(&crate::sim::Sample) -> f64| -> Vec<(f64, f64)> {
            base.map(|r| {
                r.samples
                    .iter()
                    .filter(|s| s.t_since_trigger_s >= 0.0 && s.t_since_trigger_s <= t_show)
                    .map(|s| (s.t_since_trigger_s, f(s)))
                    .collect()
            })
            .unwrap_or_default()
        };
        let who = format!(
            "{}: j = {} (tau_k = {:.4}), gear {}, {}",
            sol.problem, best.cft_index, best.tau_k, best.gear, best.status
        );
        let bname = format!("baseline {}", sol.baseline_controller);
        let lock = (
            best.lockup_time_s,
            format!("optimal lock-up {:.3} s", best.lockup_time_s),
        );
        let mut plots = Vec::new();
        let mut p = LinePlot::new(
            &format!("Clutch normal force ({who})"),
            "time since trigger [s]",
            "F_N [N]",
        );
        // The whole profile: the optimal F_N while slipping, then F_N,max held while
        // locked (the actuator clamps fully at lock-up).
        let force: Vec<(f64, f64)> = best
            .profile
            .iter()
            .map(|r| (r.t_s, r.normal_force_n))
            .collect();
        p.series.push(Series::of(
            Role::Optimum,
            "optimal F_N (F_N,max held while locked)",
            force,
        ));
        p.series.push(Series::of(
            Role::Baseline(0),
            bname.clone(),
            bs(&|s| s.normal_force_n),
        ));
        p.vlines.push(lock.clone());
        plots.push(("normal_force.svg", p));
        let mut p = LinePlot::new(
            &format!("Clutch plate speeds ({who})"),
            "time since trigger [s]",
            "rad/s",
        );
        p.series
            .push(Series::line("optimal w_cv", pts(best, |r| r.w_cv_rad_s), 0));
        p.series
            .push(Series::line("optimal w_ck", pts(best, |r| r.w_ck_rad_s), 1));
        p.series
            .push(Series::line(format!("{bname} w_cv"), bs(&|s| s.w_cv_rad_s), 2).dashed());
        p.series
            .push(Series::line(format!("{bname} w_ck"), bs(&|s| s.w_ck_rad_s), 3).dashed());
        p.vlines.push(lock.clone());
        plots.push(("plate_speeds.svg", p));
        let mut p = LinePlot::new(
            &format!("Vehicle speed ({who})"),
            "time since trigger [s]",
            "km/h",
        );
        p.series.push(Series::of(
            Role::Optimum,
            "optimal",
            pts(best, |r| r.speed_kmh),
        ));
        p.series.push(Series::of(
            Role::Baseline(0),
            bname.clone(),
            bs(&|s| s.speed_kmh),
        ));
        p.vlines.push(lock.clone());
        plots.push(("vehicle_speed.svg", p));
        let mut p = LinePlot::new(
            &format!("Flywheel energy ({who})"),
            "time since trigger [s]",
            "kJ",
        );
        p.series.push(Series::of(
            Role::Optimum,
            "optimal",
            pts(best, |r| r.flywheel_energy_j * 1e-3),
        ));
        let jf = 2.0 * best.flywheel_energy_j
            / best
                .profile
                .last()
                .map(|r| r.w_f_rad_s.powi(2))
                .unwrap_or(1.0)
                .max(1e-12);
        p.series.push(Series::of(
            Role::Baseline(0),
            bname.clone(),
            bs(&|s| 0.5 * jf * s.w_f_rad_s * s.w_f_rad_s * 1e-3),
        ));
        p.vlines.push(lock);
        plots.push(("flywheel_energy.svg", p));
        for (n, p) in plots {
            files.push((n.to_string(), p.to_svg()?.into_bytes()));
        }
    }
    files.push((
        "objective_by_cft.svg".into(),
        objective_chart(sol).to_svg()?.into_bytes(),
    ));
    files.push(("solution.json".into(), to_json(sol)?.into_bytes()));
    let mut names = Vec::new();
    for (n, bytes) in files {
        out.write(&n, &bytes)?;
        names.push(n);
    }
    Ok(names)
}

/// The objective of each CFT ratio in its best gear, the best combination highlighted.
fn objective_chart(sol: &Solution) -> BarChart {
    let n_cft = sol
        .combinations
        .iter()
        .map(|c| c.cft_index + 1)
        .max()
        .unwrap_or(0);
    let mut gears: Vec<usize> = sol
        .combinations
        .iter()
        .filter(|c| c.status != Status::Inadmissible)
        .map(|c| c.gear)
        .collect();
    gears.sort_unstable();
    gears.dedup();
    let unit = &sol.objective_unit;
    // The combinations are ranked, so the first of a ratio is its best gear.
    let bars = (0..n_cft)
        .map(|j| {
            let first = sol.combinations.iter().find(|c| c.cft_index == j);
            let label = first.map_or(format!("j = {j}"), |c| format!("j = {j} ({:.3})", c.tau_k));
            let (value, note) = match first {
                Some(c) if c.status.is_solved() && c.objective.is_some() => (
                    Ok(c.objective.unwrap_or_default()),
                    format!("gear {}", c.gear),
                ),
                Some(c) => (Err(c.status.label().to_string()), String::new()),
                None => (Err("not solved".to_string()), String::new()),
            };
            Bar { label, note, value }
        })
        .collect();
    let best = sol.best.as_ref().filter(|b| b.status.is_solved());
    BarChart {
        title: format!(
            "{}: {} [{}] by CFT ratio",
            sol.problem, sol.objective_name, unit
        ),
        x_label: "CFT ratio j (tau_k), and the gear of its bar".into(),
        y_label: format!("{} [{}]", sol.objective_name, unit),
        highlight: best.map(|b| b.cft_index),
        highlight_label: best.map_or(String::new(), |b| {
            format!(
                "best: j = {}, gear {} ({} {unit})",
                b.cft_index,
                b.gear,
                b.objective.map_or("–".into(), |v| format!("{v:.6}"))
            )
        }),
        others_label: if gears.len() > 1 {
            format!(
                "other ratios, each in its best gear (of gears {})",
                gears
                    .iter()
                    .map(|g| g.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        } else {
            "other ratios".into()
        },
        bars,
    }
}

/// The constraints the combination's baseline run misses, in words (None when it meets
/// them all, or did not run).
fn baseline_missed(c: &Combination) -> Option<String> {
    c.baseline_constraints
        .as_ref()
        .filter(|v| !v.met)
        .map(|v| v.summary())
}

/// A row's reason: why the OCP did not solve (when it did not), then why the baseline
/// shows no objective (when it misses a constraint).
fn reason(c: &Combination, baseline: &str) -> String {
    let base = baseline_missed(c).map(|m| format!("baseline {baseline}: {m}"));
    [c.reason.clone(), base]
        .into_iter()
        .flatten()
        .collect::<Vec<_>>()
        .join("; ")
}

/// The table `solve` prints.
pub fn table(sol: &Solution) -> String {
    let mut s = format!(
        "{} ({}, {} [{}]; baseline {}):\n  {:>3} {:>7} {:>4}  {:<15} {:>12} {:>12} {:>8} {:>8} {:>5}  {}\n",
        sol.problem,
        sol.sense,
        sol.objective_name,
        sol.objective_unit,
        sol.baseline_controller,
        "j",
        "tau_k",
        "gear",
        "status",
        "objective",
        "baseline",
        "T1 [s]",
        "T2 [s]",
        "iter",
        "reason"
    );
    let f = |v: Option<f64>| v.map(|x| format!("{x:.6}")).unwrap_or_else(|| "-".into());
    for c in &sol.combinations {
        // Durations only where an SQP ran (a refused combination has none).
        let ran = c.iterations > 0;
        let d = |v: f64| if ran { format!("{v:.4}") } else { "-".into() };
        s.push_str(&format!(
            "  {:>3} {:>7.4} {:>4}  {:<15} {:>12} {:>12} {:>8} {:>8} {:>5}  {}\n",
            c.cft_index,
            c.tau_k,
            c.gear,
            c.status,
            f(c.objective),
            f(c.baseline_objective),
            d(c.phase_durations_s[0]),
            d(c.phase_durations_s[1]),
            c.iterations,
            reason(c, &sol.baseline_controller)
        ));
    }
    if let Some(b) = &sol.best {
        let base = sol.combinations.first().and_then(|c| c.baseline_objective);
        let missed = sol.combinations.first().and_then(baseline_missed);
        let gap = match (b.objective, base, missed) {
            (Some(o), Some(bv), _) if bv != 0.0 => format!(
                " ({} against the baseline on the same ratio)",
                super::signed_percent((o - bv) / bv.abs(), 1)
            ),
            (_, _, Some(m)) => format!(
                " (the baseline {} on the same ratio misses: {m})",
                sol.baseline_controller
            ),
            _ => String::new(),
        };
        let which = format!(
            "j = {} (tau_k = {:.4}), gear {}",
            b.cft_index, b.tau_k, b.gear
        );
        if b.status.is_solved() {
            s.push_str(&format!(
                "best: {which}: solved {} [{}]{gap}; wall time {:.3} s\n",
                f(b.objective),
                sol.objective_unit,
                sol.timing.wall_time_s
            ));
        } else {
            s.push_str(&format!(
                "no combination solved (first listed: {which}, {}); wall time {:.3} s\n",
                b.status.label(),
                sol.timing.wall_time_s
            ));
        }
    }
    if let Some(c) = &sol.caveat {
        s.push_str(&format!("caveat: {c}\n"));
    }
    s
}
