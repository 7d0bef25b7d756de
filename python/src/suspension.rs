//! `Suspension`: the spheres, their cell and the flow a reproducing cell is made for (scene
//! tables `[fluid]`, `[particles]`, `[domain]`), given explicitly or seeded at random.

use crate::arrays::{array_n2, matrix2, matrix2_from, pairs_from, vector_from};
use crate::errors::input_err;
use crate::flow::{flow_arg, Flow};
use crate::pool::on_pool;
use monolayer_sd::error::InputError;
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lattice::reproducing::ReproducingLattice;
use monolayer_sd::lattice::Lattice;
use monolayer_sd::system::Domain;
use monolayer_sd::system::{HydrodynamicLevel, Suspension as RsSuspension};
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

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
