//! numpy ↔ library conversion: `(N, 2)` rows, 1-D vectors and 2×2 matrices in, numpy arrays
//! out, each named by the scene key it fills so a wrong shape is refused naming it.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Rows `[x, y]` of an `(N, 2)` array-like named `key`: a C-contiguous float64 numpy array is
/// read in place (the one copy is into the library's `Vec`); anything else goes through
/// `numpy.asarray(obj, dtype=float64)` first.
pub(crate) fn pairs_from(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<Vec<[f64; 2]>> {
    let arr: PyReadonlyArray2<'_, f64> = match obj.extract() {
        Ok(a) => a,
        Err(_) => {
            let np = obj.py().import("numpy")?;
            let conv = np
                .call_method1("asarray", (obj, "float64"))
                .map_err(|e| PyValueError::new_err(format!("{key}: is not an array of numbers ({e})")))?;
            conv.extract().map_err(|_| {
                let ndim: usize = conv.getattr("ndim").and_then(|d| d.extract()).unwrap_or(0);
                PyValueError::new_err(format!("{key}: must be an (N, 2) array, got {ndim} dimension(s)"))
            })?
        }
    };
    let shape = arr.shape();
    if shape[1] != 2 {
        return Err(PyValueError::new_err(format!(
            "{key}: must be an (N, 2) array (rows [x, y]), got shape ({}, {}) (wrong array length)",
            shape[0], shape[1]
        )));
    }
    Ok(match arr.as_slice() {
        Ok(s) => s.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
        Err(_) => arr.as_array().rows().into_iter().map(|r| [r[0], r[1]]).collect(),
    })
}

/// A 1-D array-like of numbers named `key`.
pub(crate) fn vector_from(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<Vec<f64>> {
    let np = obj.py().import("numpy")?;
    let conv = np
        .call_method1("asarray", (obj, "float64"))
        .map_err(|e| PyValueError::new_err(format!("{key}: is not an array of numbers ({e})")))?;
    let arr: numpy::PyReadonlyArray1<'_, f64> = conv.extract().map_err(|_| {
        let ndim: usize = conv.getattr("ndim").and_then(|d| d.extract()).unwrap_or(0);
        PyValueError::new_err(format!("{key}: must be a 1-D array (one value per particle), got {ndim} dimension(s)"))
    })?;
    Ok(arr.as_array().to_vec())
}

/// A 2×2 matrix `[[a, b], [c, d]]` named `key`.
pub(crate) fn matrix2_from(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<[[f64; 2]; 2]> {
    let rows = pairs_from(obj, key)?;
    if rows.len() != 2 {
        return Err(PyValueError::new_err(format!(
            "{key}: must have 2 rows, found {} (wrong array length)",
            rows.len()
        )));
    }
    Ok([rows[0], rows[1]])
}

pub(crate) fn array_n2<'py>(py: Python<'py>, v: &[[f64; 2]]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = v.iter().flatten().copied().collect();
    PyArray1::from_vec(py, flat).reshape([v.len(), 2])
}

pub(crate) fn array_nk<'py>(py: Python<'py>, flat: Vec<f64>, k: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let n = flat.len() / k;
    PyArray1::from_vec(py, flat).reshape([n, k])
}

pub(crate) fn matrix2<'py>(py: Python<'py>, m: [[f64; 2]; 2]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    array_n2(py, &m)
}
