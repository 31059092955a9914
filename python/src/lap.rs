//! `lap` and `tracks`: the library calls of `kers-opt lap` and of the race lines'
//! listing in `kers-opt problems`, in the CLI's order: the strategies, the lap problem
//! (its overrides, then the mode), the race line, the results folder if one is asked
//! for, the run, the files.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use serde::Serialize;

use kers_opt::error::{InputError, KersError};
use kers_opt::lap::result::{LapTrace, StrategyRun};
use kers_opt::lap::track::{Track, BUILT_IN, BUILT_IN_LICENCE, DEFAULT_SMOOTHING_M};
use kers_opt::lap::{LapProblem, LapResult, Mode, Silent, Strategy};
use kers_opt::problem::lap::not_a_lap;
use kers_opt::problem::ProblemKind;
use kers_opt::report::lap::{write_lap, zone_rows, LapJson};
use kers_opt::report::{to_json, OutDir, OutPolicy};
use kers_opt::units::m_s_to_kmh;

use crate::args::{self, bad};
use crate::columns::{table, Table};
use crate::errors::{to_py, OrPy};
use crate::problem::NativeProblem;
use crate::run::released;
use crate::studies::named;

/// kW per W, kJ per J.
const KILO: f64 = 1e-3;

/// A lap run: (lap.json, lap.csv as columns, [(strategy, trace columns)], files written).
type LapOut<'py> = (
    String,
    Bound<'py, PyDict>,
    Vec<(String, Bound<'py, PyDict>)>,
    Vec<String>,
);

/// The KERS over a lap, each strategy asked for; the results folder `out` (None: no
/// files) is checked before the run and written after it.
#[pyfunction]
#[pyo3(signature = (problem, track=None, strategy=None, mode=None, out=None, force=false,
                    threads=None))]
#[allow(clippy::too_many_arguments)]
pub fn lap<'py>(
    py: Python<'py>,
    problem: &NativeProblem,
    track: Option<String>,
    strategy: Option<Bound<'py, PyAny>>,
    mode: Option<String>,
    out: Option<PathBuf>,
    force: bool,
    threads: Option<Bound<'py, PyAny>>,
) -> PyResult<LapOut<'py>> {
    let strategies = strategies(py, strategy)?;
    let moded = with_mode(py, problem, mode.as_deref())?;
    let problem = moded.as_ref().unwrap_or(problem);
    let p = problem.problem.lap(track.as_deref()).or_py(py)?;
    let pool = thread_pool(py, threads)?;
    let mut folder = out
        .map(|path| open_out(py, path, force, problem, &p))
        .transpose()?;
    let cancel = AtomicBool::new(false);
    let run = || kers_opt::lap::run(&p, &strategies, &Silent);
    let result = released(py, &cancel, || match &pool {
        Some(pool) => pool.install(run),
        None => run(),
    })?
    .or_py(py)?;
    let cft_ratios = &problem.problem.file().params.cft_ratios;
    let provenance = problem.problem.provenance();
    let (json, zones, traces, files) = released(py, &cancel, || -> Result<_, KersError> {
        let files = match folder.as_mut() {
            Some(out) => {
                let files = write_lap(out, &result, provenance, cft_ratios)?;
                out.commit()?;
                files
            }
            None => Vec::new(),
        };
        Ok((
            to_json(&LapJson {
                result: &result,
                provenance,
            })?,
            table(&zone_rows(&result, cft_ratios))?,
            traces(&result)?,
            files,
        ))
    })?
    .or_py(py)?;
    let traces = traces
        .into_iter()
        .map(|(name, cols)| Ok((name, cols.into_py(py)?)))
        .collect::<PyResult<_>>()?;
    let files = files.iter().map(|f| f.display().to_string()).collect();
    Ok((json, zones.into_py(py)?, traces, files))
}

/// `strategy`: "all" (None), a name, names separated by ',' (as `--strategy` takes
/// them), or a list of names; in the order reports list them, each once.
fn strategies(py: Python<'_>, v: Option<Bound<'_, PyAny>>) -> PyResult<Vec<Strategy>> {
    let allowed = "\"all\", a strategy (optimal, none, fcfb, lbp, ls, ideal), several \
                   separated by ',' (\"optimal,none\"), or a list of them";
    let names: Vec<String> = match v {
        None => vec!["all".into()],
        Some(v) if v.is_instance_of::<PyString>() => v
            .extract::<String>()?
            .split(',')
            .map(|s| s.trim().to_string())
            .collect(),
        Some(v) => match v.cast::<PyList>() {
            Ok(l) if !l.is_empty() => l
                .extract()
                .map_err(|_| bad(py, "strategy", &args::shown(&v), allowed))?,
            _ => return Err(bad(py, "strategy", &args::shown(&v), allowed)),
        },
    };
    let mut out = Vec::new();
    for name in &names {
        match name.as_str() {
            "all" => out.extend(Strategy::ALL),
            s => out.push(
                s.parse::<Strategy>()
                    .map_err(|_| bad(py, "strategy", s, allowed))?,
            ),
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

/// The problem checked to be a lap problem (an event's is refused by name), and with
/// the mode, when given, applied last as `lap.mode`, as `--mode` is (None: the problem
/// as it is).
fn with_mode(
    py: Python<'_>,
    problem: &NativeProblem,
    mode: Option<&str>,
) -> PyResult<Option<NativeProblem>> {
    let p = &problem.problem;
    if p.kind() != ProblemKind::Lap {
        return Err(to_py(py, not_a_lap(p.name()).into()));
    }
    let Some(m) = mode else {
        return Ok(None);
    };
    let m: Mode = named(py, "mode", m, "\"race\" or \"qualifying\"")?;
    problem
        .with_override_text(py, &format!("lap.mode={}", m.name()), "mode")
        .map(Some)
}

/// `threads`: None for rayon's pool (RAYON_NUM_THREADS, else every core), else a pool
/// of that many threads.
fn thread_pool(
    py: Python<'_>,
    threads: Option<Bound<'_, PyAny>>,
) -> PyResult<Option<rayon::ThreadPool>> {
    let Some(v) = threads else {
        return Ok(None);
    };
    let allowed = "a whole number of threads, 1 to 1024 (None: RAYON_NUM_THREADS, else \
                   every core); the results do not depend on it";
    let n = args::whole(py, "threads", &v)
        .map_err(|_| bad(py, "threads", &args::shown(&v), allowed))?;
    if !(1..=1024).contains(&n) {
        return Err(bad(py, "threads", &n.to_string(), allowed));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .map(Some)
        .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))
}

/// The results folder, checked and staged before the run as the CLI's `--out` is: it
/// may not hold the problem file or the race line the run reads.
fn open_out(
    py: Python<'_>,
    path: PathBuf,
    force: bool,
    problem: &NativeProblem,
    p: &LapProblem,
) -> PyResult<OutDir> {
    let track = &p.settings().track;
    let track_file = (!BUILT_IN.iter().any(|(n, _)| n == track)).then(|| Path::new(track));
    let inputs: Vec<&Path> = problem.file().into_iter().chain(track_file).collect();
    let policy = OutPolicy {
        option: "out",
        command: "lap",
        force,
        inputs: &inputs,
    };
    OutDir::create(path, &policy).map_err(|e| to_py(py, as_keyword(e)))
}

/// The folder's refusals say `--force` where Python's argument is `force=True`.
fn as_keyword(e: KersError) -> KersError {
    match e {
        KersError::Input(ie) => KersError::Input(InputError {
            allowed: ie.allowed.replace("--force", "force=True"),
            ..ie
        }),
        e => e,
    }
}

/// One point of a strategy's trace, in the units of the plots.
#[derive(Serialize)]
struct TracePoint {
    s_m: f64,
    speed_kmh: f64,
    gear: usize,
    kers_power_kw: f64,
    stored_kj: f64,
}

fn trace_points(t: &LapTrace) -> Vec<TracePoint> {
    (0..t.s_m.len())
        .map(|i| TracePoint {
            s_m: t.s_m[i],
            speed_kmh: m_s_to_kmh(t.v_m_s[i]),
            gear: t.gear[i],
            kers_power_kw: t.kers_power_w[i] * KILO,
            stored_kj: t.stored_j[i] * KILO,
        })
        .collect()
}

/// Each run's trace as columns, by strategy name.
fn traces(result: &LapResult) -> Result<Vec<(String, Table)>, KersError> {
    result
        .runs
        .iter()
        .map(|r: &StrategyRun| {
            Ok((
                r.strategy.name().to_string(),
                table(&trace_points(&r.trace))?,
            ))
        })
        .collect()
}

/// A built-in race line: (name, length in m, points, source and licence as its file
/// states them).
type RaceLine = (&'static str, f64, usize, String);

/// The built-in race lines, as `kers-opt problems` lists them.
#[pyfunction]
pub fn tracks(py: Python<'_>) -> PyResult<Vec<RaceLine>> {
    BUILT_IN
        .iter()
        .map(|(name, _)| {
            let t = Track::load(name, "track", DEFAULT_SMOOTHING_M).or_py(py)?;
            Ok((*name, t.length(), t.len(), t.source().to_string()))
        })
        .collect()
}

/// The built-in race lines' licence, as `kers-opt problems --licence` prints it.
#[pyfunction]
pub fn track_licence() -> &'static str {
    BUILT_IN_LICENCE
}
