//! `monolayer_sd._native`: the Python module (PyO3) over the `monolayer-sd` library — numpy in,
//! numpy out, the same solvers as the command line. The Python package `monolayer_sd`
//! (`python/python/monolayer_sd/`) re-exports these classes and adds the pure-Python parts
//! (`read_run`, `Simulation`, the `scipy.sparse.linalg.LinearOperator` wrappers).
//!
//! Names follow the scene keys (`particles.radius`, `hydrodynamics.tolerance`, …): one set of
//! names across TOML, CLI and Python, and the library's messages reach Python unchanged
//! (`ValueError` for an `InputError`, `RuntimeError` for a failed solve).

mod operators;
mod states;

use monolayer_sd::error::{InputError, SolveError};
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lattice::reproducing::ReproducingLattice;
use monolayer_sd::lattice::Lattice;
use monolayer_sd::output::SolveOutput;
use monolayer_sd::run::RunSettings;
use monolayer_sd::solver::fast::{FastReport, FastSolver, DEFAULT_TOLERANCE};
use monolayer_sd::solver::{HydrodynamicSettings, Method, Solution};
use monolayer_sd::system::Domain;
use monolayer_sd::system::{HydrodynamicLevel, Suspension as RsSuspension};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};
use std::sync::{Arc, RwLock};
use std::time::Instant;

// ---------------------------------------------------------------------------------------------
// errors and threads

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
fn set_num_threads(n: usize) -> PyResult<()> {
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
fn get_num_threads() -> usize {
    on_pool(rayon::current_num_threads)
}

// ---------------------------------------------------------------------------------------------
// array conversion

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
fn vector_from(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<Vec<f64>> {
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
fn matrix2_from(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<[[f64; 2]; 2]> {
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

fn array_nk<'py>(py: Python<'py>, flat: Vec<f64>, k: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let n = flat.len() / k;
    PyArray1::from_vec(py, flat).reshape([n, k])
}

fn matrix2<'py>(py: Python<'py>, m: [[f64; 2]; 2]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    array_n2(py, &m)
}

// ---------------------------------------------------------------------------------------------
// Flow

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
    fn from_gradient(l: &Bound<'_, PyAny>) -> PyResult<Self> {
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

// ---------------------------------------------------------------------------------------------
// Suspension

/// Identical rigid spheres with centres in the plane `z = 0` (scene tables `[fluid]`,
/// `[particles]`, `[domain]`, and the `[flow]` a reproducing cell is made for).
#[pyclass(module = "monolayer_sd", name = "Suspension", frozen)]
#[derive(Clone)]
pub struct Suspension {
    pub(crate) inner: RsSuspension,
    pub(crate) cell: Option<ReproducingLattice>,
}

fn area_for(n: usize, radius: f64, area: Option<f64>, area_fraction: Option<f64>, key_prefix: &str) -> PyResult<f64> {
    match (area, area_fraction) {
        (Some(_), Some(_)) => {
            Err(PyValueError::new_err(format!("{key_prefix}area: give either area or area_fraction, not both")))
        }
        (Some(a), None) => Ok(a),
        (None, Some(c)) if c.is_finite() && c > 0.0 => Ok(n as f64 * std::f64::consts::PI * radius * radius / c),
        (None, Some(c)) => Err(PyValueError::new_err(format!("area_fraction: must be positive, got {c}"))),
        (None, None) => Err(PyValueError::new_err(
            "domain.area: is required for a reproducing cell (give area= or area_fraction=)".to_string(),
        )),
    }
}

enum LatticeArg {
    None,
    Reproducing,
    Basis([[f64; 2]; 2]),
}

fn lattice_arg(obj: Option<&Bound<'_, PyAny>>) -> PyResult<LatticeArg> {
    match obj {
        None => Ok(LatticeArg::None),
        Some(o) if o.is_none() => Ok(LatticeArg::None),
        Some(o) => {
            if let Ok(s) = o.extract::<String>() {
                return match s.as_str() {
                    "reproducing" => Ok(LatticeArg::Reproducing),
                    other => Err(PyValueError::new_err(format!(
                        "domain.lattice: must be None (free space), a 2×2 basis [[b1x, b1y], [b2x, b2y]] or \"reproducing\", got {other:?}"
                    ))),
                };
            }
            Ok(LatticeArg::Basis(matrix2_from(o, "domain.lattice")?))
        }
    }
}

fn flow_arg(flow: Option<&Bound<'_, PyAny>>) -> PyResult<Option<LinearFlow>> {
    match flow {
        None => Ok(None),
        Some(f) if f.is_none() => Ok(None),
        Some(f) => match f.extract::<Flow>() {
            Ok(fl) => Ok(Some(fl.inner)),
            Err(_) => Ok(Some(Flow::from_gradient(f)?.inner)),
        },
    }
}

#[pymethods]
impl Suspension {
    #[new]
    #[pyo3(signature = (positions, radius = 1.0, viscosity = 1.0, lattice = None, forces = None, torques = None, flow = None, area = None, area_fraction = None))]
    #[allow(clippy::too_many_arguments)]
    fn py_new(
        py: Python<'_>,
        positions: &Bound<'_, PyAny>,
        radius: f64,
        viscosity: f64,
        lattice: Option<&Bound<'_, PyAny>>,
        forces: Option<&Bound<'_, PyAny>>,
        torques: Option<&Bound<'_, PyAny>>,
        flow: Option<&Bound<'_, PyAny>>,
        area: Option<f64>,
        area_fraction: Option<f64>,
    ) -> PyResult<Self> {
        let pos = pairs_from(positions, "particles.positions")?;
        let forces = match forces {
            Some(f) if !f.is_none() => pairs_from(f, "particles.forces")?,
            _ => Vec::new(),
        };
        let torques = match torques {
            Some(t) if !t.is_none() => vector_from(t, "particles.torques")?,
            _ => Vec::new(),
        };
        let flow = flow_arg(flow)?;
        let lat = lattice_arg(lattice)?;
        if !matches!(lat, LatticeArg::Reproducing) && (area.is_some() || area_fraction.is_some()) {
            return Err(PyValueError::new_err("domain.area: is only used with lattice=\"reproducing\"".to_string()));
        }
        if !(radius.is_finite() && radius > 0.0) {
            return Err(PyValueError::new_err(format!(
                "particles.radius: must be a positive finite length, got {radius}"
            )));
        }
        let (domain, cell) = match lat {
            LatticeArg::None => (Domain::Unbounded, None),
            LatticeArg::Basis(b) => (Domain::Periodic(Lattice::new(b[0], b[1]).map_err(input_err)?), None),
            LatticeArg::Reproducing => {
                let Some(fl) = flow else {
                    return Err(PyValueError::new_err(
                        "flow: a reproducing cell is made for a flow; give flow= (Flow.gradient or Flow.four_roll)"
                            .to_string(),
                    ));
                };
                let a = area_for(pos.len(), radius, area, area_fraction, "domain.")?;
                let r = ReproducingLattice::new(&fl, a).map_err(input_err)?;
                let b0 = r.initial_basis();
                (Domain::Periodic(b0), Some(r))
            }
        };
        let flow = flow.unwrap_or_else(LinearFlow::quiescent);
        let inner = py
            .detach(|| RsSuspension::new(radius, viscosity, pos, forces, torques, domain, flow, HydrodynamicLevel::FTS))
            .map_err(input_err)?;
        Ok(Self { inner, cell })
    }

    /// A random non-overlapping monolayer (scene key `particles.random = { n, area_fraction,
    /// seed, method }`) in the reproducing cell of `flow` (default) or a square cell
    /// (`lattice="square"`), of area `n π a² / area_fraction`. For rough spheres give their
    /// `roughness` δ/a (the `[contact]` table's): every gap is then seeded above it, as a scene
    /// file with that `[contact]` table seeds it, and the default method is chosen from the
    /// gap-widened fraction.
    #[staticmethod]
    #[pyo3(signature = (n, area_fraction, flow = None, seed = 0, method = None, lattice = "reproducing", radius = 1.0, viscosity = 1.0, roughness = None))]
    #[allow(clippy::too_many_arguments)]
    fn random(
        py: Python<'_>,
        n: usize,
        area_fraction: f64,
        flow: Option<&Bound<'_, PyAny>>,
        seed: u64,
        method: Option<&str>,
        lattice: &str,
        radius: f64,
        viscosity: f64,
        roughness: Option<f64>,
    ) -> PyResult<Self> {
        use monolayer_sd::seeding::{min_gap_for_roughness, seed_in, SeedMethod};
        if let Some(d) = roughness {
            if !(d.is_finite() && d > 0.0 && d < 0.05) {
                return Err(PyValueError::new_err(format!(
                    "contact.roughness: must be a finite roughness height δ/a in (0, 0.05) for a random start, got {d}"
                )));
            }
        }
        let seed_gap = min_gap_for_roughness(roughness);
        if !(radius.is_finite() && radius > 0.0) {
            return Err(PyValueError::new_err(format!(
                "particles.radius: must be a positive finite length, got {radius}"
            )));
        }
        if !(area_fraction.is_finite() && area_fraction > 0.0) {
            return Err(PyValueError::new_err(format!(
                "particles.random.area_fraction: must be positive, got {area_fraction}"
            )));
        }
        let flow = flow_arg(flow)?;
        let area = n as f64 * std::f64::consts::PI * radius * radius / area_fraction;
        let (domain, cell) = match lattice {
            "reproducing" => {
                let Some(fl) = flow else {
                    return Err(PyValueError::new_err(
                        "flow: a reproducing cell is made for a flow; give flow= or lattice=\"square\"".to_string(),
                    ));
                };
                let r = ReproducingLattice::new(&fl, area).map_err(input_err)?;
                (Domain::Periodic(r.initial_basis()), Some(r))
            }
            "square" => (Domain::Periodic(Lattice::square(area.sqrt()).map_err(input_err)?), None),
            other => {
                return Err(PyValueError::new_err(format!(
                    "domain.kind: must be \"reproducing\" or \"square\" for a random start, got {other:?}"
                )))
            }
        };
        let Domain::Periodic(l) = &domain else { unreachable!("random starts are periodic") };
        let reduced = l.scaled(1.0 / radius);
        let method = match method {
            None => SeedMethod::for_seeding(n as f64 * std::f64::consts::PI / reduced.area(), seed_gap),
            Some("rsa") => SeedMethod::RandomSequentialAddition,
            Some("compression") => SeedMethod::Compression,
            Some(other) => {
                return Err(PyValueError::new_err(format!(
                    "particles.random.method: must be \"rsa\" or \"compression\", got {other:?}"
                )))
            }
        };
        let flow = flow.unwrap_or_else(LinearFlow::quiescent);
        let inner = py.detach(|| {
            on_pool(|| {
                let p = seed_in(&reduced, n, seed, method, seed_gap)
                    .map_err(|e| InputError::new(format!("particles.random ({})", e.what), e.why))?;
                let p = p.into_iter().map(|x| [x[0] * radius, x[1] * radius]).collect();
                RsSuspension::new(radius, viscosity, p, vec![], vec![], domain, flow, HydrodynamicLevel::FTS)
            })
        });
        Ok(Self { inner: inner.map_err(input_err)?, cell })
    }

    /// Centres `(N, 2)` (a copy).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        array_n2(py, self.inner.positions())
    }
    /// External forces `(N, 2)`.
    #[getter]
    fn forces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        array_n2(py, self.inner.forces())
    }
    /// External torques `(N,)`.
    #[getter]
    fn torques<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.torques())
    }
    #[getter]
    fn radius(&self) -> f64 {
        self.inner.radius()
    }
    #[getter]
    fn viscosity(&self) -> f64 {
        self.inner.viscosity()
    }
    /// The flow given at construction (quiescent if none).
    #[getter]
    fn flow(&self) -> Flow {
        Flow { inner: *self.inner.flow() }
    }
    /// The cell basis `[[b1x, b1y], [b2x, b2y]]` (a reproducing cell: at time 0), or None.
    #[getter]
    fn lattice<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        match self.inner.domain() {
            Domain::Unbounded => Ok(None),
            Domain::Periodic(l) => {
                let (b1, b2) = l.basis();
                Ok(Some(matrix2(py, [b1, b2])?))
            }
        }
    }
    /// True if the cell is the flow's reproducing cell.
    #[getter]
    fn reproducing(&self) -> bool {
        self.cell.is_some()
    }
    /// Cell area, or None in free space.
    #[getter]
    fn area(&self) -> Option<f64> {
        self.inner.cell_area()
    }
    /// `N π a² / A`, or None in free space.
    #[getter]
    fn area_fraction(&self) -> Option<f64> {
        self.inner.area_fraction()
    }
    fn __len__(&self) -> usize {
        self.inner.len()
    }
    fn __repr__(&self) -> String {
        let dom = match (self.inner.domain(), &self.cell) {
            (Domain::Unbounded, _) => "free space".to_string(),
            (Domain::Periodic(_), Some(_)) => {
                format!("reproducing cell, c = {:.4}", self.inner.area_fraction().unwrap_or(0.0))
            }
            (Domain::Periodic(_), None) => {
                format!("periodic cell, c = {:.4}", self.inner.area_fraction().unwrap_or(0.0))
            }
        };
        format!(
            "Suspension(N={}, radius={}, viscosity={}, {dom})",
            self.inner.len(),
            self.inner.radius(),
            self.inner.viscosity()
        )
    }
}

impl Suspension {
    /// The library's suspension with `flow` (default: its own) and `level`: borrowed when both
    /// agree with the stored one, else a re-validated copy. A reproducing cell keeps its flow.
    pub(crate) fn with_cow(
        &self,
        flow: Option<LinearFlow>,
        level: HydrodynamicLevel,
    ) -> PyResult<std::borrow::Cow<'_, RsSuspension>> {
        let s = &self.inner;
        let flow = flow.unwrap_or(*s.flow());
        if let Some(c) = &self.cell {
            if c.flow() != &flow {
                return Err(PyValueError::new_err(
                    "flow: differs from the flow this suspension's reproducing cell was made for (pass that flow, or build the suspension with the new one)",
                ));
            }
        }
        if flow == *s.flow() && level == s.level() {
            return Ok(std::borrow::Cow::Borrowed(s));
        }
        RsSuspension::new(
            s.radius(),
            s.viscosity(),
            s.positions().to_vec(),
            s.forces().to_vec(),
            s.torques().to_vec(),
            s.domain().clone(),
            flow,
            level,
        )
        .map(std::borrow::Cow::Owned)
        .map_err(input_err)
    }
}

// ---------------------------------------------------------------------------------------------
// Hydrodynamics

/// The hydrodynamic settings (scene table `[hydrodynamics]`), validated by the library's own
/// constructors.
#[pyclass(module = "monolayer_sd", name = "Hydrodynamics", frozen)]
#[derive(Clone)]
pub struct Hydrodynamics {
    pub(crate) settings: HydrodynamicSettings,
    pub(crate) level: HydrodynamicLevel,
    pub(crate) ewald_xi: Option<f64>,
}

pub(crate) fn parse_level(level: &str) -> PyResult<HydrodynamicLevel> {
    match level {
        "FTS" => Ok(HydrodynamicLevel::FTS),
        "FT" => Ok(HydrodynamicLevel::FT),
        other => Err(PyValueError::new_err(format!("hydrodynamics.level: must be \"FTS\" or \"FT\", got {other:?}"))),
    }
}

pub(crate) fn parse_method(method: &str) -> PyResult<Method> {
    match method {
        "dense" => Ok(Method::Dense),
        "fast" => Ok(Method::Fast),
        other => {
            Err(PyValueError::new_err(format!("hydrodynamics.method: must be \"dense\" or \"fast\", got {other:?}")))
        }
    }
}

#[pymethods]
impl Hydrodynamics {
    #[new]
    #[pyo3(signature = (level = "FTS", lubrication = true, method = "fast", tolerance = DEFAULT_TOLERANCE, lubrication_cutoff = None, ewald_xi = None))]
    fn py_new(
        level: &str,
        lubrication: bool,
        method: &str,
        tolerance: f64,
        lubrication_cutoff: Option<f64>,
        ewald_xi: Option<f64>,
    ) -> PyResult<Self> {
        let level = parse_level(level)?;
        let section = monolayer_sd::scene::HydrodynamicsSection {
            level: match level {
                HydrodynamicLevel::FTS => monolayer_sd::scene::LevelName::FTS,
                HydrodynamicLevel::FT => monolayer_sd::scene::LevelName::FT,
            },
            lubrication,
            lubrication_cutoff,
            method: parse_method(method)?,
            tolerance: Some(tolerance),
            ewald_xi,
        };
        // the scene's own resolver: one place for defaults and checks (the domain is not known
        // yet: `ewald_xi` in free space is refused at the solve)
        let settings = section.resolve(None).map_err(input_err)?;
        Ok(Self { settings, level, ewald_xi })
    }

    #[getter]
    fn level(&self) -> &'static str {
        match self.level {
            HydrodynamicLevel::FTS => "FTS",
            HydrodynamicLevel::FT => "FT",
        }
    }
    #[getter]
    fn lubrication(&self) -> bool {
        self.settings.lubrication.is_some()
    }
    #[getter]
    fn method(&self) -> &'static str {
        self.settings.method.name()
    }
    #[getter]
    fn tolerance(&self) -> f64 {
        self.settings.fast.tolerance
    }
    #[getter]
    fn lubrication_cutoff(&self) -> Option<f64> {
        self.settings.lubrication.map(|p| p.cutoff())
    }
    #[getter]
    fn ewald_xi(&self) -> Option<f64> {
        self.ewald_xi
    }
    /// The same settings solved by `method` (`"dense"` or `"fast"`).
    fn with_method(&self, method: &str) -> PyResult<Self> {
        let mut h = self.clone();
        h.settings.method = parse_method(method)?;
        Ok(h)
    }
    fn __repr__(&self) -> String {
        format!(
            "Hydrodynamics(level={:?}, lubrication={}, method={:?}, tolerance={:e}, lubrication_cutoff={}, ewald_xi={})",
            self.level(),
            if self.lubrication() { "True" } else { "False" },
            self.method(),
            self.tolerance(),
            self.lubrication_cutoff().map(|v| v.to_string()).unwrap_or("None".into()),
            self.ewald_xi.map(|v| v.to_string()).unwrap_or("None".into()),
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Result and solve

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

fn make_result(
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
fn solve_rs(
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
fn solve(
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

// ---------------------------------------------------------------------------------------------
// Scene and runs

/// A scene file parsed and validated by the library (`monolayer_sd.load_scene(path)`).
#[pyclass(module = "monolayer_sd", name = "Scene", frozen)]
pub struct Scene {
    #[pyo3(get)]
    suspension: Py<Suspension>,
    #[pyo3(get)]
    hydrodynamics: Py<Hydrodynamics>,
    /// The TOML text (for the run's fingerprint).
    #[pyo3(get)]
    text: String,
    /// The file it came from, if any.
    #[pyo3(get)]
    path: Option<PathBuf>,
    run: Option<RunSettings>,
    contact: monolayer_sd::contact::ContactModel,
}

fn scene_from(py: Python<'_>, text: String, base: &Path, path: Option<PathBuf>) -> PyResult<Scene> {
    let sc = monolayer_sd::scene::Scene::from_toml_str(&text, base).map_err(input_err)?;
    let level = sc.suspension.level();
    let xi = sc.hydrodynamics.fast.ewald_xi;
    let susp = Suspension { inner: sc.suspension, cell: sc.cell };
    let hydro = Hydrodynamics { settings: sc.hydrodynamics, level, ewald_xi: xi };
    Ok(Scene {
        suspension: Py::new(py, susp)?,
        hydrodynamics: Py::new(py, hydro)?,
        text,
        path,
        run: sc.run,
        contact: sc.contact,
    })
}

impl Scene {
    /// The library's scene of this one (for `to_toml`).
    fn resolved(&self) -> monolayer_sd::scene::Scene {
        let susp = self.suspension.get();
        monolayer_sd::scene::Scene {
            suspension: susp.inner.clone(),
            hydrodynamics: self.hydrodynamics.get().settings.clone(),
            cell: susp.cell.clone(),
            run: self.run,
            contact: self.contact,
            seeding: None,
            brownian: None,
        }
    }
}

/// A dict of scene keys → a TOML table (numbers, strings, booleans); other values are refused
/// naming `table.key`.
fn table_of(table: &str, d: &Bound<'_, PyDict>) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let key: String = k.extract().map_err(|_| PyValueError::new_err(format!("{table}: keys must be strings")))?;
        let val = if let Ok(b) = v.extract::<bool>() {
            toml::Value::Boolean(b)
        } else if let (true, Ok(i)) = (v.is_instance_of::<pyo3::types::PyInt>(), v.extract::<i64>()) {
            toml::Value::Integer(i)
        } else if let Ok(x) = v.extract::<f64>() {
            toml::Value::Float(x)
        } else if let Ok(s) = v.extract::<String>() {
            toml::Value::String(s)
        } else {
            return Err(PyValueError::new_err(format!("{table}.{key}: must be a number, a string or a bool")));
        };
        t.insert(key, val);
    }
    Ok(t)
}

#[pymethods]
impl Scene {
    /// A scene from TOML text; relative `particles.file` paths are resolved against `base_dir`.
    #[staticmethod]
    #[pyo3(signature = (text, base_dir = None))]
    fn from_toml(py: Python<'_>, text: String, base_dir: Option<PathBuf>) -> PyResult<Self> {
        let base = base_dir.unwrap_or_else(|| PathBuf::from("."));
        scene_from(py, text, &base, None)
    }
    /// The imposed flow (`[flow]`).
    #[getter]
    fn flow(&self) -> Flow {
        Flow { inner: *self.suspension.get().inner.flow() }
    }
    /// The `[run]` table, resolved (every default filled), or None.
    #[getter]
    fn run<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        match &self.run {
            None => Ok(None),
            Some(r) => {
                let d = PyDict::new(py);
                d.set_item("strain", r.strain)?;
                d.set_item("output_every", r.cadence.output_every)?;
                d.set_item("checkpoint_every", r.cadence.checkpoint_every)?;
                d.set_item("max_step", r.step.max_step)?;
                d.set_item("tolerance", r.step.tolerance)?;
                Ok(Some(d))
            }
        }
    }
    /// Solves the scene as `monolayer-sd solve` does (method overridable).
    #[pyo3(signature = (method = None))]
    fn solve(&self, py: Python<'_>, method: Option<&str>) -> PyResult<SolveResult> {
        let mut h = self.hydrodynamics.get().clone();
        if let Some(m) = method {
            h.settings.method = parse_method(m)?;
        }
        let s = &self.suspension.get().inner;
        let (sol, report, name, seconds) = solve_rs(py, s, &h.settings, None)?;
        make_result(py, s, &sol, name, seconds, report)
    }
    /// The resolved scene as TOML (every default filled in, centres explicit): parses back to
    /// the same scene bit for bit, and `monolayer-sd run` reads it.
    fn to_toml(&self) -> String {
        self.resolved().to_toml()
    }
    /// A scene built in Python: `suspension` and `hydrodynamics` objects plus the scene file's
    /// `[run]` and `[contact]` tables as dicts of their keys (``{"strain": 2.0, "max_step":
    /// 0.025}``, ``{"model": "hard", "roughness": 0.01}``); validated as a scene file is, errors
    /// naming the key (``run.strain``).
    #[staticmethod]
    #[pyo3(signature = (suspension, hydrodynamics = None, run = None, contact = None))]
    fn from_parts(
        py: Python<'_>,
        suspension: &Suspension,
        hydrodynamics: Option<&Hydrodynamics>,
        run: Option<&Bound<'_, PyDict>>,
        contact: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let default_h;
        let h = match hydrodynamics {
            Some(h) => h,
            None => {
                default_h = Hydrodynamics::py_new("FTS", true, "fast", DEFAULT_TOLERANCE, None, None)?;
                &default_h
            }
        };
        let base = monolayer_sd::scene::Scene {
            suspension: suspension.inner.clone(),
            hydrodynamics: h.settings.clone(),
            cell: suspension.cell.clone(),
            run: None,
            contact: monolayer_sd::contact::ContactModel::None,
            seeding: None,
            brownian: None,
        };
        let text = base.to_toml();
        let mut doc: toml::Table = text.parse().map_err(|e| PyRuntimeError::new_err(format!("{e}")))?;
        if h.level == HydrodynamicLevel::FT {
            if let Some(toml::Value::Table(t)) = doc.get_mut("hydrodynamics") {
                t.insert("level".into(), toml::Value::String("FT".into()));
            }
        }
        for (name, d) in [("run", run), ("contact", contact)] {
            if let Some(d) = d {
                doc.insert(name.into(), toml::Value::Table(table_of(name, d)?));
            }
        }
        let text = toml::to_string(&doc).map_err(|e| PyRuntimeError::new_err(format!("{e}")))?;
        scene_from(py, text, Path::new("."), None)
    }
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "Scene({}, {}, run={})",
            self.suspension.bind(py).repr()?,
            self.hydrodynamics.bind(py).repr()?,
            if self.run.is_some() { "yes" } else { "None" }
        ))
    }
}

/// `load_scene(path) -> Scene`.
#[pyfunction]
fn load_scene(py: Python<'_>, path: PathBuf) -> PyResult<Scene> {
    let text = std::fs::read_to_string(&path).map_err(|e| {
        input_err(InputError::new(format!("scene file {}", path.display()), format!("cannot be read: {e}")))
    })?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
    scene_from(py, text, &base, Some(path))
}

/// Runs the scene's `[run]` into `out_dir` (as `monolayer-sd run`); returns `summary.json`'s text.
#[pyfunction]
#[pyo3(signature = (scene, out_dir, resume = false, method = None, progress = false, strain = None))]
fn run_scene(
    py: Python<'_>,
    scene: &Scene,
    out_dir: PathBuf,
    resume: bool,
    method: Option<&str>,
    progress: bool,
    strain: Option<f64>,
) -> PyResult<String> {
    let job = states::job_of(scene, Some(out_dir), resume, method, progress, strain)?;
    let summary = py.detach(move || on_pool(move || states::execute(job, None))).map_err(run_err)?;
    Ok(summary.unwrap_or_default())
}

/// The states of the scene's `[run]` as an iterator (the run on its own thread, writing into
/// `out_dir` when given).
#[pyfunction]
#[pyo3(signature = (scene, out_dir = None, resume = false, method = None, strain = None))]
fn run_states(
    scene: &Scene,
    out_dir: Option<PathBuf>,
    resume: bool,
    method: Option<&str>,
    strain: Option<f64>,
) -> PyResult<states::RunStates> {
    let job = states::job_of(scene, out_dir, resume, method, false, strain)?;
    Ok(states::RunStates::spawn(job))
}

// ---------------------------------------------------------------------------------------------

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Flow>()?;
    m.add_class::<Suspension>()?;
    m.add_class::<Hydrodynamics>()?;
    m.add_class::<SolveResult>()?;
    m.add_class::<Scene>()?;
    m.add_class::<operators::FarFieldOperator>()?;
    m.add_class::<operators::NearFieldOperator>()?;
    m.add_function(wrap_pyfunction!(solve, m)?)?;
    m.add_function(wrap_pyfunction!(load_scene, m)?)?;
    m.add_function(wrap_pyfunction!(run_scene, m)?)?;
    m.add_function(wrap_pyfunction!(run_states, m)?)?;
    m.add_class::<states::RunStates>()?;
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(get_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(operators::far_field_operator, m)?)?;
    m.add_function(wrap_pyfunction!(operators::near_field_operator, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
