//! The library's errors as Python exceptions: bad input → `ValueError` with the library's
//! message (naming the scene key), a numerical failure → `RuntimeError`.

use monolayer_sd::error::{InputError, SolveError};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// An `InputError` as a `ValueError` carrying the library's message (`key: why`).
pub(crate) fn input_err(e: InputError) -> PyErr {
    // the model types name bare parameters (`radius`); Python names the scene keys, as the CLI does
    PyValueError::new_err(monolayer_sd::scene::scene_key(e).to_string())
}

/// A `SolveError`: bad input → `ValueError`, a numerical failure → `RuntimeError`.
pub(crate) fn solve_err(e: SolveError) -> PyErr {
    match e {
        SolveError::Input(i) => input_err(i),
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

/// An `anyhow` error of a run: an `InputError` inside → `ValueError`, else `RuntimeError`.
pub(crate) fn run_err(e: anyhow::Error) -> PyErr {
    if let Some(i) = e.downcast_ref::<InputError>() {
        return input_err(i.clone());
    }
    if let Some(SolveError::Input(i)) = e.downcast_ref::<SolveError>() {
        return input_err(i.clone());
    }
    PyRuntimeError::new_err(format!("{e:#}"))
}
