//! Table rows (a trajectory's samples, a profile, a sweep's grid points) as columns: the
//! CSV the command line writes, read back column by column, so that Python gets exactly
//! the file's values. Numbers are written by ryu (shortest round-trip form) and parsed
//! back exactly, so every float64 equals the library's f64 to the bit.

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
/// The CSV `csv` (header and rows, as `kers_opt::report::to_csv` writes them) as a dict of columns in file order: numbers as float64
/// arrays (an empty cell, a missing value, as NaN), true/false as bool arrays, anything
/// else as a list of str (None for an empty cell).
pub fn columns<'py>(py: Python<'py>, csv: &[u8]) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    if csv.is_empty() {
        return Ok(out);
    }
    let bad = |e: csv::Error| pyo3::exceptions::PyRuntimeError::new_err(e.to_string());
    let mut reader = csv::Reader::from_reader(csv);
    let names: Vec<String> = reader
        .headers()
        .map_err(bad)?
        .iter()
        .map(String::from)
        .collect();
    let mut cells: Vec<Vec<String>> = vec![Vec::new(); names.len()];
    for record in reader.records() {
        for (col, field) in cells.iter_mut().zip(record.map_err(bad)?.iter()) {
            col.push(field.to_string());
        }
    }
    for (name, col) in names.into_iter().zip(cells) {
        out.set_item(name, column(py, col)?)?;
    }
    Ok(out)
}

fn column(py: Python<'_>, cells: Vec<String>) -> PyResult<Bound<'_, PyAny>> {
    if let Some(v) = floats(&cells) {
        return Ok(PyArray1::from_vec(py, v).into_any());
    }
    if cells.iter().all(|c| c == "true" || c == "false") && !cells.is_empty() {
        let v: Vec<bool> = cells.iter().map(|c| c == "true").collect();
        return Ok(PyArray1::from_vec(py, v).into_any());
    }
    let v: Vec<Option<String>> = cells
        .into_iter()
        .map(|c| if c.is_empty() { None } else { Some(c) })
        .collect();
    Ok(PyList::new(py, v)?.into_any())
}

/// Every cell a number or empty (NaN), at least one a number; else None.
fn floats(cells: &[String]) -> Option<Vec<f64>> {
    if cells.iter().all(String::is_empty) {
        return None;
    }
    cells
        .iter()
        .map(|c| {
            if c.is_empty() {
                Some(f64::NAN)
            } else {
                c.parse().ok()
            }
        })
        .collect()
}
