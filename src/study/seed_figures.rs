//! `report seed`: the report's comparison figures (report §7.1.1 Figs 24–30, §7.2.1
//! Figs 35–37) re-run on the seed preset and formulation, each with the minimum-time
//! optimal profile added where one applies (the same scenario and ratio, solved by the
//! OCP and re-simulated by the simulator).
//!
//! The report does not print its K_i values or force levels; the series here are
//! chosen to span its description ("the greater this term is the faster the charge").

use rayon::prelude::*;

use crate::error::KersError;
use crate::ocp::solve::{force_profile, resimulation_setup, solve_problem};
use crate::problem::{Choice, Objective, Problem};
use crate::sim::controller::Controller;
use crate::sim::simulate::{simulate, Sample, SimSetup};

/// One curve of a figure: label, (x, y) points, dashed.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub dashed: bool,
}

/// A figure named after the report's.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// File stem, e.g. `fig26_kp_series`.
    pub name: String,
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub curves: Vec<Curve>,
}

/// What a figure plots of a run.
#[derive(Clone, Copy)]
enum Quantity {
    Speed,
    FlywheelRpm,
    NormalForce,
}

impl Quantity {
    fn of(self, s: &Sample) -> f64 {
        match self {
            Quantity::Speed => s.speed_kmh,
            Quantity::FlywheelRpm => s.flywheel_rpm,
            Quantity::NormalForce => s.normal_force_n,
        }
    }
    fn label(self) -> &'static str {
        match self {
            Quantity::Speed => "vehicle speed [km/h]",
            Quantity::FlywheelRpm => "flywheel speed [rpm]",
            Quantity::NormalForce => "normal force F_N [N]",
        }
    }
}

/// A run's samples, computed once and shared by the figures that use it.
struct Runs {
    labels: Vec<String>,
    samples: Vec<Vec<Sample>>,
}

impl Runs {
    fn get(&self, label: &str) -> &[Sample] {
        let i = self.labels.iter().position(|l| l == label).unwrap_or(0);
        &self.samples[i]
    }
}

fn run_all(
    setup: &SimSetup,
    opts: &crate::sim::simulate::SimOptions,
    specs: &[(String, Controller, Option<SimSetup>)],
) -> Result<Runs, KersError> {
    let samples = specs
        .par_iter()
        .map(|(_, c, s)| {
            simulate(s.as_ref().unwrap_or(setup), c, opts)
                .map(|r| r.samples)
                .map_err(|e| KersError::Numerical(format!("{c}: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Runs {
        labels: specs.iter().map(|s| s.0.clone()).collect(),
        samples,
    })
}

/// The min-time optimum on the problem's own ratio and gear, as a simulator input.
fn optimum_spec(
    problem: &Problem,
) -> Result<Option<(String, Controller, Option<SimSetup>)>, KersError> {
    let mut p = problem.clone();
    p.file.objective = Some(Objective::MinTime);
    p.file.choices.cft = Choice::One(p.file.scenario.cft_index);
    p.file.choices.gear = Choice::One(p.file.scenario.gear);
    let sol = solve_problem(&p, None, None)?;
    let c = &sol.combinations[0];
    if c.status != "solved" {
        return Ok(None);
    }
    let base = p.sim_setup(p.plant(None, None)?);
    Ok(Some((
        "optimum (min-time)".to_string(),
        force_profile(c),
        Some(resimulation_setup(&base, c)),
    )))
}

fn controllers(specs: &[&str]) -> Result<Vec<(String, Controller, Option<SimSetup>)>, KersError> {
    specs
        .iter()
        .map(|s| Ok((s.to_string(), s.parse::<Controller>()?, None)))
        .collect()
}

fn figure(
    runs: &Runs,
    name: &str,
    title: &str,
    q: Quantity,
    labels: &[&str],
    rename: &dyn Fn(&str) -> String,
) -> Figure {
    Figure {
        name: name.into(),
        title: title.into(),
        x_label: "time [s]".into(),
        y_label: q.label().into(),
        curves: labels
            .iter()
            .map(|l| Curve {
                label: rename(l),
                points: runs.get(l).iter().map(|s| (s.t_s, q.of(s))).collect(),
                dashed: l.starts_with("optimum"),
            })
            .collect(),
    }
}

/// Every figure of `report seed`, from the seed-charge and seed-discharge problems.
pub fn seed_figures(charge: &Problem, discharge: &Problem) -> Result<Vec<Figure>, KersError> {
    let mut figs = Vec::new();
    // Charge, report §7.1.1.
    let setup = charge.sim_setup(charge.plant(None, None)?);
    let opts = charge.sim_options(Some(setup.horizon_s / 1500.0));
    let mut specs = controllers(&[
        "const:0",
        "p:10",
        "p:25",
        "p:50",
        "p:100",
        "const:2500",
        "const:5000",
        "const:10000",
        "pi:50,1",
        "pi:50,50",
        "pi:50,200",
        "pi:50,1000",
        "p2:10",
        "p3:10",
    ])?;
    let opt = optimum_spec(charge)?;
    specs.extend(opt.clone());
    let runs = run_all(&setup, &opts, &specs)?;
    let o: Vec<&str> = opt.iter().map(|_| "optimum (min-time)").collect();
    let with_opt =
        |v: &[&'static str]| -> Vec<&str> { v.iter().copied().chain(o.iter().copied()).collect() };
    let kers_label = |l: &str| match l {
        "const:0" => "without KERS".to_string(),
        "p:50" => "with KERS (p:50)".to_string(),
        _ => l.to_string(),
    };
    figs.push(figure(
        &runs,
        "fig24_with_without_kers",
        "Fig. 24: vehicle speed during braking, with and without KERS",
        Quantity::Speed,
        &with_opt(&["const:0", "p:50"]),
        &kers_label,
    ));
    figs.push(figure(
        &runs,
        "fig25_const_vs_p_speed",
        "Fig. 25: vehicle speed, P control against constant force",
        Quantity::Speed,
        &with_opt(&["p:50", "const:2500", "const:5000", "const:10000"]),
        &|l| l.to_string(),
    ));
    figs.push(figure(
        &runs,
        "fig26_kp_series",
        "Fig. 26: KERS charge with different proportional gains",
        Quantity::FlywheelRpm,
        &with_opt(&["p:10", "p:25", "p:50", "p:100"]),
        &|l| l.to_string(),
    ));
    figs.push(figure(
        &runs,
        "fig27_const_vs_p_charge",
        "Fig. 27: KERS charge, P control against constant force",
        Quantity::FlywheelRpm,
        &with_opt(&["p:50", "const:2500", "const:5000", "const:10000"]),
        &|l| l.to_string(),
    ));
    let ki = ["pi:50,1", "pi:50,50", "pi:50,200", "pi:50,1000"];
    figs.push(figure(
        &runs,
        "fig28_ki_series",
        "Fig. 28: KERS charge with different integral gains",
        Quantity::FlywheelRpm,
        &with_opt(&ki),
        &|l| l.to_string(),
    ));
    figs.push(figure(
        &runs,
        "fig29_ki_effort",
        "Fig. 29: control effort with different integral gains",
        Quantity::NormalForce,
        &with_opt(&ki),
        &|l| l.to_string(),
    ));
    figs.push(figure(
        &runs,
        "fig30_nonlinear_errors",
        "Fig. 30: KERS charge with the error s, s|s| and s^3 (K_p = 10)",
        Quantity::FlywheelRpm,
        &with_opt(&["p:10", "p2:10", "p3:10"]),
        &|l| match l {
            "p:10" => "e = s (p:10)".into(),
            "p2:10" => "e = s|s| (p2:10)".into(),
            "p3:10" => "e = s^3 (p3:10)".into(),
            _ => l.into(),
        },
    ));
    // Discharge, report §7.2.1.
    let setup = discharge.sim_setup(discharge.plant(None, None)?);
    let opts = discharge.sim_options(Some((setup.trigger_s + setup.horizon_s) / 3000.0));
    let mut specs = controllers(&[
        "const:0",
        "p:10",
        "p:25",
        "p:50",
        "p:100",
        "const:2500",
        "const:5000",
        "const:10000",
    ])?;
    let opt = optimum_spec(discharge)?;
    specs.extend(opt.clone());
    let runs = run_all(&setup, &opts, &specs)?;
    figs.push(figure(
        &runs,
        "fig35_with_without_kers",
        "Fig. 35: vehicle speed with and without the KERS boost",
        Quantity::Speed,
        &with_opt(&["const:0", "p:50"]),
        &kers_label,
    ));
    for (name, title, set) in [
        (
            "fig36",
            "Fig. 36: discharge with different proportional gains",
            ["p:10", "p:25", "p:50", "p:100"],
        ),
        (
            "fig37",
            "Fig. 37: discharge with constant forces",
            ["p:50", "const:2500", "const:5000", "const:10000"],
        ),
    ] {
        figs.push(figure(
            &runs,
            &format!("{name}a_flywheel"),
            &format!("{title} (a) flywheel speed"),
            Quantity::FlywheelRpm,
            &with_opt(&set),
            &|l| l.to_string(),
        ));
        figs.push(figure(
            &runs,
            &format!("{name}b_vehicle"),
            &format!("{title} (b) vehicle speed"),
            Quantity::Speed,
            &with_opt(&set),
            &|l| l.to_string(),
        ));
    }
    Ok(figs)
}
