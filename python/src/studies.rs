//! `design`, `static` and `report`: the library calls of the CLI commands of the same
//! names, returning their data instead of writing files.

use std::sync::atomic::AtomicBool;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use kers_opt::error::KersError;
use kers_opt::lap::Strategy;
use kers_opt::model::params::{Params, Preset};
use kers_opt::model::plant::Direction;
use kers_opt::problem::choice::parse_choice;
use kers_opt::report::design::DesignSummary;
use kers_opt::report::to_json;
use kers_opt::sim::Controller;
use kers_opt::statics;
use kers_opt::study::design::{run_design, Axis, DesignJob, DesignRun, DesignStudy};
use kers_opt::study::seed_figures::seed_figures;
use kers_opt::tune::job::TuneJob;
use kers_opt::tune::sweep::Shard;
use kers_opt::tune::{ControllerKind, Method, Metric, TuneSettings};

use crate::args::{self, bad, choice};
use crate::columns::table;
use crate::errors::OrPy;
use crate::problem::NativeProblem;
use crate::run::released;

/// A design study: (design JSON, each point's headline value or None), the values in
/// point order ([`kers_opt::study::design::DesignPoint::value`]).
#[pyfunction]
#[pyo3(signature = (problem, vary, run="solve", cft=None, gear=None, controller=None,
                    method="nelder-mead", metric=None, shard=None, compare_cold=false,
                    strategy=None))]
#[allow(clippy::too_many_arguments)]
pub fn design<'py>(
    py: Python<'py>,
    problem: &NativeProblem,
    vary: Bound<'py, PyAny>,
    run: &str,
    cft: Option<Bound<'py, PyAny>>,
    gear: Option<Bound<'py, PyAny>>,
    controller: Option<&str>,
    method: &str,
    metric: Option<&str>,
    shard: Option<&str>,
    compare_cold: bool,
    strategy: Option<&str>,
) -> PyResult<(String, Vec<Option<f64>>)> {
    // The order of the CLI's `design`: axes, the run, the shard, the job, the study.
    let axes = design_axes(py, &vary)?;
    let p = &problem.problem;
    let parse_metric = || metric.map(str::parse::<Metric>).transpose().or_py(py);
    if run != "lap" && strategy.is_some() {
        return Err(bad(py, "strategy", "given", "only with run=\"lap\""));
    }
    let run = match run {
        "lap" => {
            refuse_given(
                py,
                &[
                    ("cft", cft.is_some()),
                    ("gear", gear.is_some()),
                    ("controller", controller.is_some()),
                    ("metric", metric.is_some()),
                ],
                "not with run=\"lap\" (the lap chooses ratios and gears itself)",
            )?;
            DesignRun::Lap {
                strategy: strategy
                    .unwrap_or("optimal")
                    .parse::<Strategy>()
                    .or_py(py)?,
            }
        }
        "solve" => {
            refuse_given(
                py,
                &[
                    ("controller", controller.is_some()),
                    ("metric", metric.is_some()),
                ],
                "not with run=\"solve\" (tune and simulate take it)",
            )?;
            let params = &p.file().params;
            let one = |name: &str, v: Option<Bound<'py, PyAny>>, lo: usize, n: usize| {
                let text = v.map(|v| choice(py, name, &v)).transpose()?;
                parse_choice(name, text.as_deref(), lo, n).or_py(py)
            };
            DesignRun::Solve {
                cft: one("cft", cft, 0, params.cft_ratios.len())?,
                gear: one("gear", gear, 1, params.gear_ratios.len())?,
            }
        }
        "tune" => {
            let (cft, gear) = args::cft_gear(py, p, cft, gear)?;
            DesignRun::Tune(TuneJob {
                kind: controller
                    .unwrap_or("pi")
                    .parse::<ControllerKind>()
                    .or_py(py)?,
                settings: TuneSettings::new(method.parse::<Method>().or_py(py)?),
                metric: parse_metric()?,
                cft,
                gear,
                robust: false,
            })
        }
        "simulate" => {
            let (cft, gear) = args::cft_gear(py, p, cft, gear)?;
            DesignRun::Simulate {
                controller: match controller {
                    Some(c) => c.parse::<Controller>().or_py(py)?,
                    None => p.controller().clone(),
                },
                metric: parse_metric()?,
                cft,
                gear,
            }
        }
        other => {
            return Err(bad(
                py,
                "run",
                other,
                "\"solve\", \"tune\", \"simulate\" or \"lap\"",
            ))
        }
    };
    let shard = shard.map(Shard::parse).transpose().or_py(py)?;
    let job = DesignJob::new(axes, run, shard, compare_cold).or_py(py)?;
    let (text, origin, sets) = problem.source();
    let study = DesignStudy::from_text(text, origin, sets, job).or_py(py)?;
    let cancel = AtomicBool::new(false);
    released(py, &cancel, || -> Result<_, KersError> {
        let result = run_design(&study, &())?;
        let values = result.points.iter().map(|pt| pt.value()).collect();
        Ok((to_json(&DesignSummary::new(&study, result)?)?, values))
    })?
    .or_py(py)
}

/// The first of `options` that was given, refused with `why`.
fn refuse_given(py: Python<'_>, options: &[(&str, bool)], why: &str) -> PyResult<()> {
    match options.iter().find(|(_, given)| *given) {
        Some((name, _)) => Err(bad(py, name, "given", why)),
        None => Ok(()),
    }
}

/// `vary`: a dict of field path to axis (a list of values or the range text), in axis
/// order.
fn design_axes(py: Python<'_>, vary: &Bound<'_, PyAny>) -> PyResult<Vec<Axis>> {
    let allowed = "a dict of one or two problem fields to their values: a list, or the range \
                   text \"A:B:N[:log]\", e.g. {\"params.inertia.flywheel_kgm2\": [0.02, 0.03]}";
    let Ok(d) = vary.cast::<PyDict>() else {
        return Err(bad(py, "vary", &args::shown(vary), allowed));
    };
    d.iter()
        .map(|(k, v)| {
            let path: String = match k.cast::<PyString>() {
                Ok(s) => s.extract()?,
                Err(_) => return Err(bad(py, "vary", &args::shown(&k), allowed)),
            };
            let axis = match args::axis(py, &format!("vary[{path}]"), &v)? {
                args::Axis::Range(r) => Axis::parse(&format!("{path}={r}")),
                args::Axis::Values(values) => Axis::with_values(&path, &values),
            };
            axis.or_py(py)
        })
        .collect()
}

/// One curve of a report figure: (label, dashed, x, y).
type PyCurve<'py> = (String, bool, Bound<'py, PyAny>, Bound<'py, PyAny>);

/// A report figure: (name, title, x label, y label, curves).
type PyFigure<'py> = (String, String, String, String, Vec<PyCurve<'py>>);

/// `report seed`'s figures, as data.
#[pyfunction]
#[pyo3(signature = (which="seed"))]
pub fn report<'py>(py: Python<'py>, which: &str) -> PyResult<Vec<PyFigure<'py>>> {
    if which != "seed" {
        return Err(bad(
            py,
            "which",
            which,
            "\"seed\" (the design report's runs)",
        ));
    }
    let charge = kers_opt::problem::load_problem("seed-charge", &[]).or_py(py)?;
    let discharge = kers_opt::problem::load_problem("seed-discharge", &[]).or_py(py)?;
    let cancel = AtomicBool::new(false);
    let figs = released(py, &cancel, || seed_figures(&charge, &discharge))?.or_py(py)?;
    figs.into_iter()
        .map(|f| {
            let curves = f
                .curves
                .into_iter()
                .map(|c| {
                    let (x, y): (Vec<f64>, Vec<f64>) = c.points.into_iter().unzip();
                    let array = |v: Vec<f64>| numpy::PyArray1::from_vec(py, v).into_any();
                    (c.label, c.dashed, array(x), array(y))
                })
                .collect();
            Ok((f.name, f.title, f.x_label, f.y_label, curves))
        })
        .collect()
}

/// `static MODE`: (the analysis's JSON without its curves, the curves as columns, the
/// bivariate view as columns).
#[pyfunction]
#[pyo3(name = "static", signature = (mode, preset="default", gear=None))]
pub fn static_analysis<'py>(
    py: Python<'py>,
    mode: &str,
    preset: &str,
    gear: Option<Bound<'py, PyAny>>,
) -> PyResult<(String, Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let direction: Direction = named(py, "mode", mode, "\"charge\" or \"discharge\"")?;
    let preset: Preset = named(py, "preset", preset, "\"default\" or \"seed\"")?;
    let gear = gear
        .map(|g| args::whole(py, "gear", &g))
        .transpose()?
        .unwrap_or(7);
    let params = Params::preset(preset);
    let s = statics::analyse(&params, direction, gear, statics::CURVE_POINTS).or_py(py)?;
    let summary = statics::StaticSummary::of(&s, preset);
    let curves = table(&s.curves).or_py(py)?.into_py(py)?;
    let bivariate = table(&s.bivariate).or_py(py)?.into_py(py)?;
    Ok((to_json(&summary).or_py(py)?, curves, bivariate))
}

/// A name as problem files write it (`charge`, `seed`), read by the type's own
/// deserialiser.
pub fn named<T: serde::de::DeserializeOwned>(
    py: Python<'_>,
    name: &str,
    v: &str,
    allowed: &str,
) -> PyResult<T> {
    serde_json::from_value(serde_json::Value::String(v.into()))
        .map_err(|_| bad(py, name, v, allowed))
}
