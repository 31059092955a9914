//! Keyword arguments as the library takes them. Python ints and strs are checked here
//! only for their type; ranges are checked by the library's own functions, under the
//! argument's name (`cft`, `gear`, `intervals`), as the CLI checks `--cft`.

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyInt, PyString};

use kers_opt::error::InputError;
use kers_opt::problem::Problem;

use crate::errors::{input_error, OrPy};

/// `KersInputError` for argument `name`.
pub fn bad(py: Python<'_>, name: &str, value: &str, allowed: &str) -> PyErr {
    input_error(py, InputError::new(name, value, allowed))
}

fn shown(v: &Bound<'_, PyAny>) -> String {
    v.repr().map(|r| r.to_string()).unwrap_or_default()
}

/// A Python int (not a bool), if it fits an i64.
fn int(v: &Bound<'_, PyAny>) -> Option<i64> {
    if v.is_instance_of::<PyBool>() || !v.is_instance_of::<PyInt>() {
        return None;
    }
    v.extract().ok()
}

/// A count or a seed: a whole number >= 0.
pub fn whole(py: Python<'_>, name: &str, v: &Bound<'_, PyAny>) -> PyResult<usize> {
    match int(v) {
        Some(i) if i >= 0 => Ok(i as usize),
        _ => Err(bad(py, name, &shown(v), "a whole number (int >= 0)")),
    }
}

/// A solve's `cft` or `gear`: an index or "all", as the CLI's text.
pub fn choice(py: Python<'_>, name: &str, v: &Bound<'_, PyAny>) -> PyResult<String> {
    if v.is_instance_of::<PyString>() {
        return v.extract();
    }
    match int(v) {
        Some(i) => Ok(i.to_string()),
        None => Err(bad(py, name, &shown(v), "an int index or \"all\"")),
    }
}

/// One combination's `cft` and `gear` (None: the problem's), checked against the
/// problem's ratio and gear lists.
pub fn cft_gear(
    py: Python<'_>,
    problem: &Problem,
    cft: Option<Bound<'_, PyAny>>,
    gear: Option<Bound<'_, PyAny>>,
) -> PyResult<(Option<usize>, Option<usize>)> {
    let params = &problem.file().params;
    let one = |name: &str, v: Option<Bound<'_, PyAny>>, lo: usize, n: usize| match v {
        None => Ok(None),
        Some(v) => match int(&v) {
            Some(i) if i >= 0 => Ok(Some(i as usize)),
            _ => Err(bad(
                py,
                name,
                &shown(&v),
                &format!("must be {lo} to {}", lo + n - 1),
            )),
        },
    };
    let cft = one("cft", cft, 0, params.cft_ratios.len())?;
    let gear = one("gear", gear, 1, params.gear_ratios.len())?;
    problem
        .check_cft_gear(["cft", "gear"], cft, gear)
        .or_py(py)?;
    Ok((cft, gear))
}
