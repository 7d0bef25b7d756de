//! `solve` and its `Result`: one mobility solve with the GIL released, answered as numpy arrays
//! (the CLI's solve JSON, the same numbers) with the flow response of a periodic cell.

use crate::arrays::array_nk;
use crate::errors::solve_err;
use crate::flow::flow_arg;
use crate::hydrodynamics::Hydrodynamics;
use crate::pool::on_pool;
use crate::suspension::Suspension;
use monolayer_sd::output::SolveOutput;
use monolayer_sd::solver::fast::{FastReport, FastSolver, DEFAULT_TOLERANCE};
use monolayer_sd::solver::{HydrodynamicSettings, Method, Solution};
use monolayer_sd::system::Domain;
use monolayer_sd::system::Suspension as RsSuspension;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::time::Instant;

/// The answer of one solve, physical units of the input (the CLI's solve JSON as arrays).
#[pyclass(module = "monolayer_sd", name = "Result", frozen)]
pub struct SolveResult {
    out: SolveOutput,
    #[pyo3(get)]
    velocity: Py<PyArray2<f64>>,
    #[pyo3(get)]
    angular_velocity: Py<PyArray1<f64>>,
    #[pyo3(get)]
    stresslet: Py<PyArray2<f64>>,
    #[pyo3(get)]
    disturbance_velocity: Py<PyArray2<f64>>,
    #[pyo3(get)]
    disturbance_angular_velocity: Py<PyArray1<f64>>,
    #[pyo3(get)]
    particle_stress: Option<Py<PyArray1<f64>>>,
    #[pyo3(get)]
    positions: Py<PyArray2<f64>>,
    #[pyo3(get)]
    timings: Option<Py<PyDict>>,
    #[pyo3(get)]
    iterations: Option<usize>,
    #[pyo3(get)]
    residual: Option<f64>,
    #[pyo3(get)]
    response: Option<Py<PyDict>>,
}

#[pymethods]
impl SolveResult {
    #[getter]
    fn method(&self) -> &str {
        &self.out.method
    }
    #[getter]
    fn seconds(&self) -> f64 {
        self.out.seconds
    }
    #[getter]
    fn area(&self) -> Option<f64> {
        self.out.bulk.area
    }
    #[getter]
    fn area_fraction(&self) -> Option<f64> {
        self.out.bulk.area_fraction
    }
    /// The CLI's `solve` JSON (`monolayer-sd solve SCENE --output x.json`), the same text.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string_pretty(&self.out).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }
    fn __len__(&self) -> usize {
        self.out.particles.len()
    }
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let np = py.import("numpy")?;
        let short = |a: &Bound<'_, PyAny>| -> PyResult<String> {
            let kw = PyDict::new(py);
            kw.set_item("threshold", 12)?;
            kw.set_item("edgeitems", 2)?;
            Ok(np.call_method("array2string", (a,), Some(&kw))?.extract::<String>()?.replace('\n', "\n  "))
        };
        let v = short(self.velocity.bind(py).as_any())?;
        let w = short(self.angular_velocity.bind(py).as_any())?;
        let mut s = format!(
            "Result(N={}, method={:?}, seconds={:.3e}",
            self.out.particles.len(),
            self.out.method,
            self.out.seconds
        );
        if let (Some(it), Some(r)) = (self.iterations, self.residual) {
            s += &format!(", iterations={it}, residual={r:.2e}");
        }
        if let Some(p) = &self.particle_stress {
            s += &format!(",\n  particle_stress={}", short(p.bind(py).as_any())?);
        }
        s += &format!(",\n  velocity={v},\n  angular_velocity={w})");
        Ok(s)
    }
}

/// The flow response of a periodic solve in a straining flow, as a run's time series has it
/// (`monolayer_sd::rheology`: particle stress with the external-force dipoles).
fn response_of<'py>(py: Python<'py>, s: &RsSuspension, sol: &Solution) -> PyResult<Option<Bound<'py, PyDict>>> {
    use monolayer_sd::rheology::{flow_response, particle_stress};
    let (Some(area), Some(c)) = (s.cell_area(), s.area_fraction()) else { return Ok(None) };
    let moments: Vec<([f64; 2], [f64; 2])> = s.positions().iter().zip(s.forces()).map(|(x, f)| (*x, *f)).collect();
    let st = particle_stress(&sol.stresslets, &moments, area);
    let Some(r) = flow_response(&st, &s.flow().strain_rate(), s.viscosity(), s.radius(), c) else { return Ok(None) };
    let d = PyDict::new(py);
    d.set_item("viscosity", r.viscosity)?;
    d.set_item("viscosity_ratio", r.viscosity_ratio)?;
    d.set_item("normal_in_plane", r.normal_in_plane)?;
    d.set_item("normal_out_of_plane", r.normal_out_of_plane)?;
    Ok(Some(d))
}

pub(crate) fn make_result(
    py: Python<'_>,
    s: &RsSuspension,
    sol: &Solution,
    name: &str,
    seconds: f64,
    report: Option<FastReport>,
) -> PyResult<SolveResult> {
    let response = response_of(py, s, sol)?.map(Bound::unbind);
    let out = SolveOutput::new(s, sol, name, seconds);
    let n = out.particles.len();
    let mut vel = Vec::with_capacity(2 * n);
    let mut dvel = Vec::with_capacity(2 * n);
    let mut pos = Vec::with_capacity(2 * n);
    let mut st = Vec::with_capacity(4 * n);
    let (mut w, mut dw) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for p in &out.particles {
        vel.extend_from_slice(&p.velocity);
        dvel.extend_from_slice(&p.disturbance_velocity);
        pos.extend_from_slice(&p.position);
        st.extend_from_slice(&[p.stresslet.xx, p.stresslet.xy, p.stresslet.yy, p.stresslet.zz]);
        w.push(p.angular_velocity);
        dw.push(p.disturbance_angular_velocity);
    }
    let particle_stress =
        out.bulk.particle_stress.map(|t| PyArray1::from_vec(py, vec![t.xx, t.xy, t.yy, t.zz]).unbind());
    let (timings, iterations, residual) = match report {
        Some(r) => {
            let d = PyDict::new(py);
            d.set_item("far_field_setup", r.far_field_setup)?;
            d.set_item("near_field_setup", r.near_field_setup)?;
            d.set_item("krylov", r.krylov_seconds)?;
            d.set_item("factorisation", r.factorisation_seconds)?;
            d.set_item("iteration", r.iteration_seconds)?;
            d.set_item("iteration_far_field", r.iteration_far_field_seconds)?;
            d.set_item("iteration_near_field", r.iteration_near_field_seconds)?;
            d.set_item("apply", r.apply_seconds)?;
            d.set_item("apply_fft", r.apply_fft_seconds)?;
            d.set_item("mesh", (r.mesh[0], r.mesh[1]))?;
            d.set_item("restarts", r.krylov.restarts)?;
            (Some(d.unbind()), Some(r.krylov.iterations), Some(r.krylov.relative_residual))
        }
        None => (None, None, None),
    };
    Ok(SolveResult {
        velocity: array_nk(py, vel, 2)?.unbind(),
        angular_velocity: PyArray1::from_vec(py, w).unbind(),
        stresslet: array_nk(py, st, 4)?.unbind(),
        disturbance_velocity: array_nk(py, dvel, 2)?.unbind(),
        disturbance_angular_velocity: PyArray1::from_vec(py, dw).unbind(),
        positions: array_nk(py, pos, 2)?.unbind(),
        particle_stress,
        timings,
        iterations,
        residual,
        response,
        out,
    })
}

/// Solves `s` with `h`, GIL released; the fast method reports timings and the Krylov result.
pub(crate) fn solve_rs(
    py: Python<'_>,
    s: &RsSuspension,
    h: &HydrodynamicSettings,
    ewald_xi: Option<f64>,
) -> PyResult<(Solution, Option<FastReport>, &'static str, f64)> {
    if ewald_xi.is_some() && matches!(s.domain(), Domain::Unbounded) {
        return Err(PyValueError::new_err(
            "hydrodynamics.ewald_xi: is set but the domain is unbounded: free space has no Ewald sum (remove the key)",
        ));
    }
    py.detach(|| {
        on_pool(|| {
            let t0 = Instant::now();
            match h.method {
                Method::Fast => {
                    let f = FastSolver::from_settings(h.fast);
                    let f = match h.lubrication {
                        Some(p) => f.with_lubrication(p),
                        None => f,
                    };
                    let (sol, rep) = f.solve_with_report(s)?;
                    Ok((sol, Some(rep), "fast", t0.elapsed().as_secs_f64()))
                }
                Method::Dense => {
                    let solver = h.build();
                    let sol = solver.solve(s)?;
                    Ok((sol, None, solver.name(), t0.elapsed().as_secs_f64()))
                }
            }
        })
    })
    .map_err(solve_err)
}

/// `solve(suspension, flow=None, hydrodynamics=None) -> Result`.
#[pyfunction]
#[pyo3(signature = (suspension, flow = None, hydrodynamics = None))]
pub(crate) fn solve(
    py: Python<'_>,
    suspension: &Suspension,
    flow: Option<&Bound<'_, PyAny>>,
    hydrodynamics: Option<Hydrodynamics>,
) -> PyResult<SolveResult> {
    let h = match hydrodynamics {
        Some(h) => h,
        None => Hydrodynamics::py_new("FTS", true, "fast", DEFAULT_TOLERANCE, None, None)?,
    };
    let flow = flow_arg(flow)?;
    let s = suspension.with_cow(flow, h.level)?;
    let (sol, report, name, seconds) = solve_rs(py, &s, &h.settings, h.ewald_xi)?;
    make_result(py, &s, &sol, name, seconds, report)
}
