//! The library's errors as the package's Python exceptions (`kers_opt/_errors.py`), each
//! with the field path, the value and what is allowed where the library gives them.

use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError};
use pyo3::prelude::*;

use kers_opt::error::{InputError, KersError};

/// A path as Python names it: a command-line option (`--max-iterations`, and each part
/// of `--kp/--ki/--kd`) becomes the keyword argument (`max_iterations`), an option's
/// entry (`--vary params.mass_kg`) the argument's item (`vary[params.mass_kg]`), and the
/// `--set` overrides are the problem's; problem-field paths (`scenario.cft_index`) are
/// left as they are.
pub fn py_path(path: &str) -> String {
    match path {
        "PROBLEM" => return "problem".into(),
        "--set" => return "problem.overrides".into(),
        _ => {}
    }
    path.split('/')
        .map(|part| match part.strip_prefix("--") {
            Some(opt) => match opt.split_once(' ') {
                Some((opt, entry)) => format!("{}[{entry}]", opt.replace('-', "_")),
                None => opt.replace('-', "_"),
            },
            None => part.to_string(),
        })
        .collect::<Vec<_>>()
        .join("/")
}

/// An instance of the exception class `name` of `kers_opt._errors`, built from `args`.
fn raise<'py, A>(py: Python<'py>, name: &str, args: A) -> PyErr
where
    A: pyo3::call::PyCallArgs<'py>,
{
    let made = py
        .import("kers_opt._errors")
        .and_then(|m| m.getattr(name))
        .and_then(|class| class.call1(args));
    match made {
        Ok(exc) => PyErr::from_value(exc),
        Err(e) => e,
    }
}

/// `KersInputError(message, path, value, allowed)`, the path in Python's terms.
pub fn input_error(py: Python<'_>, e: InputError) -> PyErr {
    let e = InputError {
        path: py_path(&e.path),
        ..e
    };
    let message = e.to_string();
    raise(py, "KersInputError", (message, e.path, e.value, e.allowed))
}

/// [`input_error`] with `message` as written before the error's fields were completed
/// (the value filled in where the library left it out).
pub fn input_error_said(py: Python<'_>, e: InputError, message: String) -> PyErr {
    let path = py_path(&e.path);
    raise(py, "KersInputError", (message, path, e.value, e.allowed))
}

/// The exception for a library error. `Cancelled` only arises after Ctrl-C, whose
/// KeyboardInterrupt is raised by the caller instead; it maps to KeyboardInterrupt here
/// in case a run is cancelled some other way.
pub fn to_py(py: Python<'_>, e: KersError) -> PyErr {
    let message = e.to_string();
    match e {
        KersError::Input(ie) => input_error(py, ie),
        KersError::Parse(m) => raise(py, "KersParseError", (m,)),
        KersError::Io { .. } => raise(py, "KersIOError", (message,)),
        KersError::Integration { .. } | KersError::Numerical(_) => {
            raise(py, "KersNumericalError", (message,))
        }
        KersError::Output { .. } => raise(py, "KersOutputError", (message,)),
        KersError::Cancelled => PyKeyboardInterrupt::new_err(message),
    }
}

/// A panic of the worker thread: a bug, reported as such rather than crashing Python.
pub fn internal(payload: &(dyn std::any::Any + Send)) -> PyErr {
    let what = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    PyRuntimeError::new_err(format!(
        "kers-opt internal error (a bug; please report it with the problem): {what}"
    ))
}

/// Shorthand: a library result as a Python result.
pub trait OrPy<T> {
    /// The error converted by [`to_py`].
    fn or_py(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> OrPy<T> for Result<T, KersError> {
    fn or_py(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_py(py, e))
    }
}

impl<T> OrPy<T> for Result<T, InputError> {
    fn or_py(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| input_error(py, e))
    }
}

#[cfg(test)]
mod tests {
    use super::py_path;

    #[test]
    fn options_become_keywords() {
        assert_eq!(py_path("--max-iterations"), "max_iterations");
        assert_eq!(py_path("--kp/--ki/--kd"), "kp/ki/kd");
        assert_eq!(py_path("scenario.cft_index"), "scenario.cft_index");
        assert_eq!(py_path("params.cft_ratios[0]"), "params.cft_ratios[0]");
        assert_eq!(py_path(""), "");
        assert_eq!(py_path("--vary params.mass_kg"), "vary[params.mass_kg]");
        assert_eq!(py_path("--set"), "problem.overrides");
    }
}
