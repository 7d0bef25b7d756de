//! `Flow`: the imposed linear flow `u∞ = L·x` (scene table `[flow]`).

use crate::arrays::{matrix2, matrix2_from};
use crate::errors::input_err;
use monolayer_sd::flow::LinearFlow;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

/// An imposed linear flow `u∞ = L·x` (scene table `[flow]`).
#[pyclass(module = "monolayer_sd", name = "Flow", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct Flow {
    pub(crate) inner: LinearFlow,
}

#[pymethods]
impl Flow {
    /// `Flow.gradient(L)`: `L_ij = du_i/dx_j` (2×2, traceless; scene key `flow.gradient`).
    #[staticmethod]
    #[pyo3(name = "gradient")]
    pub(crate) fn from_gradient(l: &Bound<'_, PyAny>) -> PyResult<Self> {
        let g = matrix2_from(l, "flow.gradient")?;
        Ok(Self { inner: LinearFlow::new(g).map_err(input_err)? })
    }

    /// `Flow.four_roll(lam, rate)`: `L = rate·[[0, 1], [lam, 0]]` (scene key `flow.four_roll`).
    #[staticmethod]
    #[pyo3(signature = (lam, rate = 1.0))]
    fn four_roll(lam: f64, rate: f64) -> PyResult<Self> {
        Ok(Self { inner: LinearFlow::four_roll(lam, rate).map_err(input_err)? })
    }

    /// No imposed flow.
    #[staticmethod]
    fn quiescent() -> Self {
        Self { inner: LinearFlow::quiescent() }
    }

    /// The velocity gradient `L` as a 2×2 array.
    #[getter]
    fn velocity_gradient<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix2(py, self.inner.gradient())
    }

    /// `Ω∞_z = (L_yx − L_xy)/2`.
    #[getter]
    fn angular_velocity(&self) -> f64 {
        self.inner.angular_velocity()
    }

    /// The rate of strain `E∞` as `(xx, xy, yy, zz)`.
    #[getter]
    fn strain_rate<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let e = self.inner.strain_rate();
        PyArray1::from_vec(py, vec![e.xx, e.xy, e.yy, e.zz])
    }

    fn __repr__(&self) -> String {
        let g = self.inner.gradient();
        format!("Flow.gradient([[{}, {}], [{}, {}]])", g[0][0], g[0][1], g[1][0], g[1][1])
    }
}

/// A `flow=` argument: None, a `Flow`, or a 2×2 velocity gradient.
pub(crate) fn flow_arg(flow: Option<&Bound<'_, PyAny>>) -> PyResult<Option<LinearFlow>> {
    match flow {
        None => Ok(None),
        Some(f) if f.is_none() => Ok(None),
        Some(f) => match f.extract::<Flow>() {
            Ok(fl) => Ok(Some(fl.inner)),
            Err(_) => Ok(Some(Flow::from_gradient(f)?.inner)),
        },
    }
}
