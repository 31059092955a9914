//! `static` output: the curves of report Figs 16–19 as CSV and SVG.

use crate::error::KersError;
use crate::model::plant::Direction;
use crate::report::plot::{LinePlot, Series};
use crate::report::OutDir;
use crate::statics::{StaticAnalysis, StaticPoint};

fn curve(
    points: &[StaticPoint],
    tau_cvt: f64,
    j: usize,
    y: impl Fn(&StaticPoint) -> f64,
) -> Vec<(f64, f64)> {
    points
        .iter()
        .filter(|p| p.tau_cvt == tau_cvt && p.cft_index == j)
        .map(|p| (p.x, y(p)))
        .collect()
}

/// Writes `curves.csv`, `bivariate.csv` and the figures; returns the file names.
pub fn write_static(
    out: &OutDir,
    a: &StaticAnalysis,
    preset: &str,
) -> Result<Vec<String>, KersError> {
    let (fig_a, fig_b, x_label, speed_label, energy_label) = match a.mode {
        Direction::Discharge => (
            "fig16",
            "fig17",
            "initial flywheel speed w_f,0 [rpm]",
            "vehicle speed gained [km/h]",
            "vehicle energy gained [kJ]",
        ),
        Direction::Charge => (
            "fig18",
            "fig19",
            "initial vehicle speed v_0 [km/h]",
            "flywheel speed after engagement [rpm]",
            "flywheel energy gained [kJ]",
        ),
    };
    let mut taus: Vec<f64> = a.curves.iter().map(|p| p.tau_cvt).collect();
    taus.dedup();
    let n_cft = a.energy_by_cft_j.len();
    let best = a.best_cft_index;
    let mut figs = Vec::new();
    for (name, label, f) in [
        (
            "energy",
            energy_label,
            (|p: &StaticPoint| p.energy_j * 1e-3) as fn(&StaticPoint) -> f64,
        ),
        ("speed", speed_label, |p: &StaticPoint| p.speed),
    ] {
        let mut p = LinePlot::new(
            &format!(
                "Static {} ({preset} preset, gear {}, best tau_k = {:.4})",
                a.mode.name(),
                a.gear,
                a.best_tau_k
            ),
            x_label,
            label,
        );
        for (i, &t) in taus.iter().enumerate() {
            let feasible = if t == a.feasible_tau_cvt {
                " (feasible)"
            } else {
                ""
            };
            p.series.push(Series::line(
                format!("tau_cvt = {t}{feasible}"),
                curve(&a.curves, t, best, f),
                i,
            ));
        }
        figs.push((format!("{fig_a}_{name}.svg"), p));
    }
    // Every CFT ratio on the feasible curve.
    let mut p = LinePlot::new(
        &format!(
            "Static {}: every CFT ratio at tau_cvt = {}",
            a.mode.name(),
            a.feasible_tau_cvt
        ),
        x_label,
        energy_label,
    );
    for j in 0..n_cft {
        let tau_k = a
            .curves
            .iter()
            .find(|q| q.cft_index == j)
            .map(|q| q.tau_k)
            .unwrap_or(f64::NAN);
        let mut s = Series::line(
            format!("j={j} tau_k={tau_k:.4}"),
            curve(&a.curves, a.feasible_tau_cvt, j, |q| q.energy_j * 1e-3),
            j,
        );
        if j == best {
            s.name.push_str(" (best)");
        } else {
            s = s.dashed();
        }
        p.series.push(s);
    }
    figs.push((format!("{fig_a}_by_cft.svg"), p));
    // Bivariate: energy over tau_cvt for each ratio at the top of the range.
    let top = match a.mode {
        Direction::Discharge => "w_f,0 = w_f,max",
        Direction::Charge => "v_0 = 360 km/h",
    };
    let mut p = LinePlot::new(
        &format!(
            "Static {}: energy over (tau_cvt, tau_k) at {top}",
            a.mode.name()
        ),
        "tau_cvt [-]",
        energy_label,
    );
    for j in 0..n_cft {
        let pts: Vec<(f64, f64)> = a
            .bivariate
            .iter()
            .filter(|q| q.cft_index == j)
            .map(|q| (q.tau_cvt, q.energy_j * 1e-3))
            .collect();
        let tau_k = a
            .bivariate
            .iter()
            .find(|q| q.cft_index == j)
            .map(|q| q.tau_k)
            .unwrap_or(f64::NAN);
        p.series
            .push(Series::line(format!("tau_k = {tau_k:.4}"), pts, j));
    }
    p.vlines.push((a.feasible_tau_cvt, "feasible".into()));
    figs.push((format!("{fig_b}_bivariate.svg"), p));

    let rendered: Vec<(String, String)> = figs
        .into_iter()
        .map(|(n, p)| p.to_svg().map(|s| (n, s)))
        .collect::<Result<_, _>>()?;
    let mut names = Vec::new();
    out.write_csv("curves.csv", &a.curves)?;
    out.write_csv("bivariate.csv", &a.bivariate)?;
    names.push("curves.csv".to_string());
    names.push("bivariate.csv".to_string());
    for (n, s) in rendered {
        out.write(&n, s.as_bytes())?;
        names.push(n);
    }
    Ok(names)
}
