//! Keyword arguments as the library takes them. Python values are checked here only for
//! their type (numpy's scalars and 1-D arrays count as Python's ints, floats and lists);
//! ranges are checked by the library's own functions, under the argument's name (`cft`,
//! `gear`, `intervals`), as the CLI checks `--cft`.

use numpy::{PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyFloat, PyInt, PyList, PyString};

use kers_opt::error::InputError;
use kers_opt::problem::Problem;
use kers_opt::tune::sweep::AxisSpec;

use crate::errors::{input_error, OrPy};

/// `KersInputError` for argument `name`.
pub fn bad(py: Python<'_>, name: &str, value: &str, allowed: &str) -> PyErr {
    input_error(py, InputError::new(name, value, allowed))
}

/// The value as Python shows it, for a message.
pub fn shown(v: &Bound<'_, PyAny>) -> String {
    let text = v.repr().map(|r| r.to_string()).unwrap_or_default();
    kers_opt::error::ellipsize(&text, 60)
}

/// A boolean, Python's or numpy's (`numpy.bool_` is no int subclass, but has no
/// business where a number is asked for).
fn is_bool(v: &Bound<'_, PyAny>) -> bool {
    v.is_instance_of::<PyBool>()
        || v.get_type()
            .name()
            .is_ok_and(|n| n == "bool_" || n == "bool")
}

/// An int, Python's or numpy's (anything with `__index__`, not a bool), if it fits an
/// i64.
fn int(v: &Bound<'_, PyAny>) -> Option<i64> {
    if is_bool(v) {
        return None;
    }
    if v.is_instance_of::<PyInt>() {
        return v.extract().ok();
    }
    v.call_method0("__index__").ok()?.extract().ok()
}

/// A real number: an int or float, Python's or numpy's (not a bool, not a str).
fn real_value(v: &Bound<'_, PyAny>) -> Option<f64> {
    if is_bool(v) || v.is_instance_of::<PyString>() {
        return None;
    }
    let numeric = v.is_instance_of::<PyFloat>()
        || v.is_instance_of::<PyInt>()
        || v.hasattr("__float__").unwrap_or(false);
    numeric.then(|| v.extract().ok()).flatten()
}

/// A count or a seed: a whole number >= 0.
pub fn whole(py: Python<'_>, name: &str, v: &Bound<'_, PyAny>) -> PyResult<usize> {
    match int(v) {
        Some(i) if i >= 0 => Ok(i as usize),
        _ => Err(bad(py, name, &shown(v), "a whole number (int >= 0)")),
    }
}

/// A quantity: an int or a float.
pub fn real(py: Python<'_>, name: &str, v: &Bound<'_, PyAny>) -> PyResult<f64> {
    real_value(v).ok_or_else(|| bad(py, name, &shown(v), "a number (int or float)"))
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

/// An axis argument (a sweep's gain, a design study's field): the range text or the
/// values themselves.
pub enum Axis {
    /// `A:B:N[:log]`, parsed by the library.
    Range(String),
    /// A list (or 1-D numpy array) of numbers, in grid order.
    Values(Vec<f64>),
}

impl Axis {
    /// The axis as the sweep's grid takes it.
    pub fn spec(&self) -> AxisSpec<'_> {
        match self {
            Axis::Range(s) => AxisSpec::Range(s),
            Axis::Values(v) => AxisSpec::Values(v),
        }
    }
}

/// What an axis argument may be.
const AXIS: &str = "a list of the values, e.g. [10, 20, 30], or the range text \"A:B:N\" \
                    (N values from A to B) or \"A:B:N:log\"";

/// An axis argument `name`: a str is the range syntax, a list (or 1-D numpy array) the
/// values; anything else (a tuple among them: is (10, 20, 30) three values or a
/// range?) is refused.
pub fn axis(py: Python<'_>, name: &str, v: &Bound<'_, PyAny>) -> PyResult<Axis> {
    if v.is_instance_of::<PyString>() {
        return Ok(Axis::Range(v.extract()?));
    }
    let refused = || bad(py, name, &shown(v), AXIS);
    let list = if v.is_instance_of::<PyList>() {
        v.clone()
    } else if v.cast::<PyUntypedArray>().is_ok_and(|a| a.ndim() == 1) {
        v.call_method0("tolist")?
    } else {
        return Err(refused());
    };
    let values = list
        .try_iter()?
        .map(|x| x.ok().as_ref().and_then(real_value).ok_or_else(refused))
        .collect::<PyResult<Vec<f64>>>()?;
    Ok(Axis::Values(values))
}
