//! The far-field mobility `M∞` and the near-field resistance `R_nf` as matrix-free operators for
//! users' own solvers (the Python side wraps them in `scipy.sparse.linalg.LinearOperator`).
//!
//! Both act on the reduced 6-unknown sector of the library, in units `a = μ = 1`: per particle
//! the generalised forces `(F_x, F_y, T_z, s1, s2, s3)` exerted on the fluid and the generalised
//! velocities `(U_x − u∞_x, U_y − u∞_y, Ω_z − Ω∞_z, e1, e2, e3)` (`monolayer_sd::sector`).

use crate::errors::{input_err, solve_err};
use crate::pool::on_pool;
use crate::suspension::Suspension;
use monolayer_sd::error::InputError;
use monolayer_sd::farfield::fast::{FastFarField, FastParameters};
use monolayer_sd::farfield::kernel::{free_space_derivatives, pair_block, self_block};
use monolayer_sd::lubrication::{LubricationMatrix, LubricationParameters, DEFAULT_CUTOFF, DEFAULT_MIN_GAP};
use monolayer_sd::sector::DOF;
use monolayer_sd::solver::dense::DenseSolver;
use monolayer_sd::system::Domain;
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

enum FarKind {
    /// Free space, every pair block evaluated on the fly (exact; O(N²) an apply).
    Pairwise(Vec<[f64; 2]>),
    /// The explicit matrix, row-major.
    Dense(Vec<f64>),
    /// The particle-mesh Ewald far field (periodic; accurate to its tolerance).
    Fast(Box<FastFarField>),
}

/// `M∞` of a configuration, applied without Python in the loop (GIL released).
#[pyclass(module = "monolayer_sd", name = "FarFieldOperator", frozen)]
pub struct FarFieldOperator {
    kind: FarKind,
    n: usize,
}

fn pairwise_apply(pos: &[[f64; 2]], x: &[f64], y: &mut [f64]) {
    let own = self_block();
    y.par_chunks_mut(DOF).enumerate().for_each(|(a, ya)| {
        let mut acc = [0.0; DOF];
        for (b, pb) in pos.iter().enumerate() {
            let blk = if a == b {
                own
            } else {
                let d = [pos[a][0] - pb[0], pos[a][1] - pb[1]];
                let r = (d[0] * d[0] + d[1] * d[1]).sqrt();
                pair_block(d, &free_space_derivatives(r))
            };
            let xb = &x[DOF * b..DOF * b + DOF];
            for q in 0..DOF {
                acc[q] += blk[q].iter().zip(xb).map(|(m, v)| m * v).sum::<f64>();
            }
        }
        ya.copy_from_slice(&acc);
    });
}

fn dense_apply(m: &[f64], x: &[f64], y: &mut [f64]) {
    let dim = x.len();
    y.par_iter_mut().enumerate().for_each(|(i, yi)| {
        *yi = m[dim * i..dim * (i + 1)].iter().zip(x).map(|(a, b)| a * b).sum();
    });
}

fn read_vector(x: &Bound<'_, PyAny>, dim: usize) -> PyResult<Vec<f64>> {
    let arr: PyReadonlyArray1<'_, f64> = match x.extract() {
        Ok(a) => a,
        Err(_) => {
            x.py().import("numpy")?.call_method1("ravel", (x,))?.call_method1("astype", ("float64",))?.extract()?
        }
    };
    let v = match arr.as_slice() {
        Ok(s) => s.to_vec(),
        Err(_) => arr.as_array().to_vec(),
    };
    if v.len() != dim {
        return Err(PyValueError::new_err(format!("x: has length {}, expected {dim} (6 per particle)", v.len())));
    }
    Ok(v)
}

#[pymethods]
impl FarFieldOperator {
    /// `(6N, 6N)`.
    #[getter]
    fn shape(&self) -> (usize, usize) {
        (DOF * self.n, DOF * self.n)
    }
    /// `"pairwise"`, `"dense"` or `"fast"`.
    #[getter]
    fn method(&self) -> &'static str {
        match self.kind {
            FarKind::Pairwise(_) => "pairwise",
            FarKind::Dense(_) => "dense",
            FarKind::Fast(_) => "fast",
        }
    }
    /// The parameters the fast far field resolved (ξ, cut-offs, mesh), or None.
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let FarKind::Fast(ff) = &self.kind else { return Ok(None) };
        let r = ff.resolved();
        let d = PyDict::new(py);
        d.set_item("ewald_xi", r.xi)?;
        d.set_item("real_cutoff", r.real_cutoff)?;
        d.set_item("wave_cutoff", r.wave_cutoff)?;
        d.set_item("mesh", (r.mesh[0], r.mesh[1]))?;
        d.set_item("window_width", r.window_width)?;
        Ok(Some(d))
    }
    /// `y = M∞ x` (`x` of length `6N`).
    fn matvec<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let dim = DOF * self.n;
        let x = read_vector(x, dim)?;
        let y = py.detach(|| {
            on_pool(|| {
                let mut y = vec![0.0; dim];
                match &self.kind {
                    FarKind::Pairwise(p) => pairwise_apply(p, &x, &mut y),
                    FarKind::Dense(m) => dense_apply(m, &x, &mut y),
                    FarKind::Fast(ff) => ff.apply(&x, &mut y),
                }
                y
            })
        });
        Ok(PyArray1::from_vec(py, y))
    }
    /// The explicit `(6N, 6N)` matrix (pairwise and dense operators only).
    fn to_dense<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let dim = DOF * self.n;
        let m = match &self.kind {
            FarKind::Dense(m) => m.clone(),
            FarKind::Pairwise(p) => {
                let own = self_block();
                let mut m = vec![0.0; dim * dim];
                for a in 0..self.n {
                    for b in 0..self.n {
                        let blk = if a == b {
                            own
                        } else {
                            let d = [p[a][0] - p[b][0], p[a][1] - p[b][1]];
                            pair_block(d, &free_space_derivatives((d[0] * d[0] + d[1] * d[1]).sqrt()))
                        };
                        for q in 0..DOF {
                            for r in 0..DOF {
                                m[(DOF * a + q) * dim + DOF * b + r] = blk[q][r];
                            }
                        }
                    }
                }
                m
            }
            FarKind::Fast(_) => {
                return Err(PyValueError::new_err(
                    "to_dense: the fast far field is matrix-free; use method=\"dense\" for the explicit matrix",
                ))
            }
        };
        PyArray1::from_vec(py, m).reshape([dim, dim])
    }
}

/// `far_field_operator(suspension, method=None, tolerance=1e-4, ewald_xi=None)`.
#[pyfunction]
#[pyo3(signature = (suspension, method = None, tolerance = 1e-4, ewald_xi = None))]
pub fn far_field_operator(
    py: Python<'_>,
    suspension: &Suspension,
    method: Option<&str>,
    tolerance: f64,
    ewald_xi: Option<f64>,
) -> PyResult<FarFieldOperator> {
    let s = &suspension.inner;
    let a = s.radius();
    let pos: Vec<[f64; 2]> = s.positions().iter().map(|p| [p[0] / a, p[1] / a]).collect();
    let periodic = matches!(s.domain(), Domain::Periodic(_));
    let method = method.unwrap_or(if periodic { "fast" } else { "pairwise" });
    let n = s.len();
    if ewald_xi.is_some() && !periodic {
        return Err(PyValueError::new_err("ewald_xi: is set but the domain is unbounded: free space has no Ewald sum"));
    }
    monolayer_sd::solver::dense::DenseSettings::new(ewald_xi).map_err(input_err)?;
    let kind = match method {
        "pairwise" if periodic => {
            return Err(PyValueError::new_err(
                "method: \"pairwise\" is free space only; a periodic cell needs \"fast\" or \"dense\" (Ewald sums)",
            ))
        }
        "pairwise" => FarKind::Pairwise(pos),
        "dense" => {
            let d = match ewald_xi {
                Some(xi) => DenseSolver::new().ewald_xi(xi),
                None => DenseSolver::new(),
            };
            let m = py.detach(|| on_pool(|| d.far_field_matrix(s)));
            let dim = DOF * n;
            let mut rows = vec![0.0; dim * dim];
            for i in 0..dim {
                for j in 0..dim {
                    rows[i * dim + j] = m[(i, j)];
                }
            }
            FarKind::Dense(rows)
        }
        "fast" => {
            let Domain::Periodic(l) = s.domain() else {
                return Err(input_err(InputError::new(
                    "method",
                    "= \"fast\" needs a periodic domain (its far field is a particle-mesh Ewald sum); use \"pairwise\" or \"dense\" in free space",
                )));
            };
            if !(tolerance.is_finite() && tolerance > 0.0 && tolerance < 1.0) {
                return Err(PyValueError::new_err(format!("tolerance: must lie in (0, 1), got {tolerance}")));
            }
            let l = l.scaled(1.0 / a);
            let mut params = FastParameters::from_tolerance(tolerance);
            params.xi = ewald_xi;
            FarKind::Fast(Box::new(py.detach(|| on_pool(|| FastFarField::new(&pos, &l, params)))))
        }
        other => {
            return Err(PyValueError::new_err(format!(
                "method: must be \"pairwise\" (free space), \"dense\" or \"fast\" (periodic), got {other:?}"
            )))
        }
    };
    Ok(FarFieldOperator { kind, n })
}

/// `R_nf` of a configuration (sparse, block-CSR of 6×6 blocks), applied without Python.
#[pyclass(module = "monolayer_sd", name = "NearFieldOperator", frozen)]
pub struct NearFieldOperator {
    r: LubricationMatrix,
}

#[pymethods]
impl NearFieldOperator {
    /// `(6N, 6N)`.
    #[getter]
    fn shape(&self) -> (usize, usize) {
        (DOF * self.r.particles(), DOF * self.r.particles())
    }
    /// Interacting pairs (periodic images counted separately).
    #[getter]
    fn pair_count(&self) -> usize {
        self.r.pair_count()
    }
    /// `y = R_nf x`.
    fn matvec<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let dim = DOF * self.r.particles();
        let x = read_vector(x, dim)?;
        let y = py.detach(|| {
            on_pool(|| {
                let mut y = vec![0.0; dim];
                self.r.mul_vec(&x, &mut y);
                y
            })
        });
        Ok(PyArray1::from_vec(py, y))
    }
    /// `(data, indices, indptr)` of the block-CSR storage (`data` of shape `(blocks, 6, 6)`),
    /// what `scipy.sparse.bsr_matrix((data, indices, indptr))` takes.
    #[allow(clippy::type_complexity)]
    fn bsr_parts<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyArray3<f64>>, Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>)> {
        let n = self.r.particles();
        let nb = self.r.block_count();
        let mut data = Vec::with_capacity(nb * DOF * DOF);
        let mut indices = Vec::with_capacity(nb);
        let mut indptr = Vec::with_capacity(n + 1);
        indptr.push(0i64);
        for i in 0..n {
            for (j, b) in self.r.row(i) {
                indices.push(j as i64);
                data.extend(b.iter().flatten());
            }
            indptr.push(indices.len() as i64);
        }
        let nb = indices.len();
        Ok((
            PyArray1::from_vec(py, data).reshape([nb, DOF, DOF])?,
            PyArray1::from_vec(py, indices),
            PyArray1::from_vec(py, indptr),
        ))
    }
}

/// `near_field_operator(suspension, lubrication_cutoff=None)`.
#[pyfunction]
#[pyo3(signature = (suspension, lubrication_cutoff = None))]
pub fn near_field_operator(
    py: Python<'_>,
    suspension: &Suspension,
    lubrication_cutoff: Option<f64>,
) -> PyResult<NearFieldOperator> {
    let params = LubricationParameters::new(lubrication_cutoff.unwrap_or(DEFAULT_CUTOFF), DEFAULT_MIN_GAP)
        .map_err(|e| input_err(e.under("hydrodynamics")))?;
    let s = &suspension.inner;
    let r = py.detach(|| on_pool(|| LubricationMatrix::from_suspension(s, &params))).map_err(solve_err)?;
    Ok(NearFieldOperator { r })
}
