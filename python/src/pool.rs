//! The module's thread pool: every solve, run and operator apply runs on one rayon pool whose
//! size Python sets (`set_num_threads`).

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use std::sync::{Arc, RwLock};

static POOL: RwLock<Option<Arc<rayon::ThreadPool>>> = RwLock::new(None);

/// Runs `f` on the module's rayon pool (set by `set_num_threads`; rayon's global pool until
/// then), on one of its worker threads: the solver's parallel loops then start inside the pool
/// instead of each being injected into it from the caller's thread (a futex wait each time;
/// docs/performance.md "Runs on the pool"). Call inside `py.detach` so the GIL is released.
pub(crate) fn on_pool<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    let pool = POOL.read().ok().and_then(|p| p.clone());
    match pool {
        Some(p) => p.install(f),
        None => rayon::scope(|_| f()),
    }
}

/// Sets the number of threads every solve and operator apply uses from now on (a rayon pool of
/// `n` threads; `0` returns to rayon's default, `RAYON_NUM_THREADS` or one per core).
#[pyfunction]
pub(crate) fn set_num_threads(n: usize) -> PyResult<()> {
    let mut guard = POOL.write().map_err(|_| PyRuntimeError::new_err("thread pool lock poisoned"))?;
    if n == 0 {
        *guard = None;
        return Ok(());
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start {n} threads: {e}")))?;
    *guard = Some(Arc::new(pool));
    Ok(())
}

/// The number of threads solves use now.
#[pyfunction]
pub(crate) fn get_num_threads() -> usize {
    on_pool(rayon::current_num_threads)
}
