//! Table rows (a trajectory's samples, a profile, a sweep's grid points) as columns: the
//! CSV the command line writes (`kers_opt::report::to_csv`), read back column by column,
//! so that Python gets exactly the file's values. Numbers are written by ryu (shortest
//! round-trip form) and parsed back exactly, so every float64 equals the library's f64
//! to the bit. [`Table::from_csv`] runs on the worker thread, without the GIL; only
//! [`Table::into_py`], which copies finished vectors into numpy arrays, holds it.

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use kers_opt::error::KersError;

/// One column, typed.
enum Column {
    /// Every cell a number or empty (NaN), at least one a number.
    Float(Vec<f64>),
    /// Every cell true or false.
    Bool(Vec<bool>),
    /// Anything else; None for an empty cell.
    Text(Vec<Option<String>>),
}

/// Named columns in file order.
pub struct Table(Vec<(String, Column)>);

impl Table {
    /// The columns of `csv` (header and rows; empty: no rows, no columns).
    pub fn from_csv(csv: &[u8]) -> Result<Table, KersError> {
        if csv.is_empty() {
            return Ok(Table(Vec::new()));
        }
        let bad = |e: csv::Error| KersError::output("columns", e);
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
        Ok(Table(
            names
                .into_iter()
                .zip(cells.into_iter().map(column))
                .collect(),
        ))
    }

    /// The columns as a dict: float64 and bool numpy arrays, lists of str.
    pub fn into_py(self, py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let out = PyDict::new(py);
        for (name, col) in self.0 {
            let v = match col {
                Column::Float(v) => PyArray1::from_vec(py, v).into_any(),
                Column::Bool(v) => PyArray1::from_vec(py, v).into_any(),
                Column::Text(v) => PyList::new(py, v)?.into_any(),
            };
            out.set_item(name, v)?;
        }
        Ok(out)
    }
}

/// Rows in the CLI's CSV form, as columns.
pub fn table<T: serde::Serialize>(rows: &[T]) -> Result<Table, KersError> {
    Table::from_csv(&kers_opt::report::to_csv(rows)?)
}

fn column(cells: Vec<String>) -> Column {
    if let Some(v) = floats(&cells) {
        return Column::Float(v);
    }
    if !cells.is_empty() && cells.iter().all(|c| c == "true" || c == "false") {
        return Column::Bool(cells.iter().map(|c| c == "true").collect());
    }
    Column::Text(
        cells
            .into_iter()
            .map(|c| if c.is_empty() { None } else { Some(c) })
            .collect(),
    )
}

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
