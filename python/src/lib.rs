//! `monolayer_sd._native`: the Python module (PyO3) over the `monolayer-sd` library — numpy in,
//! numpy out, the same solvers as the command line. The Python package `monolayer_sd`
//! (`python/python/monolayer_sd/`) re-exports these classes and adds the pure-Python parts
//! (`read_run`, `Simulation`, the `scipy.sparse.linalg.LinearOperator` wrappers).
//!
//! Names follow the scene keys (`particles.radius`, `hydrodynamics.tolerance`, …): one set of
//! names across TOML, CLI and Python, and the library's messages reach Python unchanged
//! (`ValueError` for an `InputError`, `RuntimeError` for a failed solve).

mod arrays;
mod errors;
mod flow;
mod hydrodynamics;
mod operators;
mod pool;
mod scene;
mod solve;
mod states;
mod suspension;

use flow::Flow;
use hydrodynamics::Hydrodynamics;
use pyo3::prelude::*;
use scene::Scene;
use solve::SolveResult;
use suspension::Suspension;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Flow>()?;
    m.add_class::<Suspension>()?;
    m.add_class::<Hydrodynamics>()?;
    m.add_class::<SolveResult>()?;
    m.add_class::<Scene>()?;
    m.add_class::<operators::FarFieldOperator>()?;
    m.add_class::<operators::NearFieldOperator>()?;
    m.add_function(wrap_pyfunction!(solve::solve, m)?)?;
    m.add_function(wrap_pyfunction!(scene::load_scene, m)?)?;
    m.add_function(wrap_pyfunction!(scene::run_scene, m)?)?;
    m.add_function(wrap_pyfunction!(scene::run_states, m)?)?;
    m.add_class::<states::RunStates>()?;
    m.add_function(wrap_pyfunction!(pool::set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(pool::get_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(operators::far_field_operator, m)?)?;
    m.add_function(wrap_pyfunction!(operators::near_field_operator, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
