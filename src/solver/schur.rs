//! The near-field Schur block `S = D_r⁻¹ + R_rr` shared by the saddle-point and force-form
//! preconditioners: `D_r` is the rigid self mobility (diagonal, reduced units), `R_rr` the
//! rigid–rigid part of the near-field resistance `R2B − R2B∞` (`3N × 3N`, symmetric positive
//! semi-definite), so `S` is symmetric positive definite.
//!
//! `S` is factorised by faer's sparse Cholesky with its AMD fill-reducing ordering (a
//! monolayer's near-field graph is nearly planar, so the fill is small); if assembly or
//! factorisation fails, its 3×3 diagonal blocks are inverted instead (block Jacobi) and
//! [`SchurSolver`] says so.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::Llt;
use faer::sparse::{SparseColMat, Triplet};
use faer::{ColMut, Side};

/// Which preconditioner a near-field Krylov solve uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preconditioning {
    /// None (identity).
    None,
    /// `S` replaced by its 3×3 diagonal blocks.
    BlockJacobi,
    /// `S` by sparse Cholesky (falls back to block Jacobi on failure).
    SparseCholesky,
}

/// How the Schur block was applied.
#[derive(Clone, Debug, PartialEq)]
pub enum SchurSolver {
    /// No preconditioner.
    Identity,
    /// Sparse Cholesky of `S` (`nnz` stored entries of `S`, both triangles).
    SparseCholesky {
        /// Stored entries of `S`.
        nnz: usize,
    },
    /// 3×3 diagonal blocks of `S`; `fallback_reason` is set when sparse Cholesky was asked for
    /// and failed.
    BlockJacobi {
        /// Why the sparse Cholesky was not used, if it was requested.
        fallback_reason: Option<String>,
    },
}

enum Factor {
    Cholesky(Llt<usize, f64>),
    BlockJacobi(Vec<[[f64; 3]; 3]>),
}

/// `S⁻¹` for `S = D_r⁻¹ + R_rr` (`3N × 3N`, reduced units), factorised once.
pub struct NearFieldSchur {
    factor: Factor,
}

/// Cholesky of a 3×3 SPD matrix and its inverse (`None` if not SPD or not finite).
#[allow(clippy::needless_range_loop)] // index arithmetic of a 3×3 Cholesky reads best as loops
pub(crate) fn invert_spd3(a: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let mut l = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..=i {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if !(s > 0.0 && s.is_finite()) {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut inv = [[0.0; 3]; 3];
    for c in 0..3 {
        let mut y = [0.0; 3];
        for i in 0..3 {
            let mut s = if i == c { 1.0 } else { 0.0 };
            for k in 0..i {
                s -= l[i][k] * y[k];
            }
            y[i] = s / l[i][i];
        }
        for i in (0..3).rev() {
            let mut s = y[i];
            for k in i + 1..3 {
                s -= l[k][i] * inv[k][c];
            }
            inv[i][c] = s / l[i][i];
        }
    }
    Some(inv)
}

impl NearFieldSchur {
    /// Builds `S` for `n` particles from the entries `(row, col, value)` of `R_rr` (`3N`
    /// indices, both triangles, duplicates summed) and the rigid self mobility
    /// `(D_Fx, D_Fy, D_Tz)`; `sparse_cholesky = false` asks for block Jacobi.
    pub fn new(
        n: usize,
        r_rr: impl Iterator<Item = (usize, usize, f64)>,
        self_rigid: &[f64; 3],
        sparse_cholesky: bool,
    ) -> (Self, SchurSolver) {
        let mut trip: Vec<Triplet<usize, usize, f64>> =
            (0..3 * n).map(|i| Triplet::new(i, i, 1.0 / self_rigid[i % 3])).collect();
        trip.extend(r_rr.map(|(i, j, v)| Triplet::new(i, j, v)));
        let block_jacobi = |reason: Option<String>| {
            let mut blocks = vec![[[0.0; 3]; 3]; n];
            for t in &trip {
                let (pi, pj) = (t.row / 3, t.col / 3);
                if pi == pj {
                    blocks[pi][t.row % 3][t.col % 3] += t.val;
                }
            }
            let inv: Vec<[[f64; 3]; 3]> = blocks
                .iter()
                .map(|b| {
                    invert_spd3(b).unwrap_or_else(|| {
                        let mut d = [[0.0; 3]; 3];
                        for (q, row) in d.iter_mut().enumerate() {
                            row[q] = self_rigid[q];
                        }
                        d
                    })
                })
                .collect();
            (Self { factor: Factor::BlockJacobi(inv) }, SchurSolver::BlockJacobi { fallback_reason: reason })
        };
        if !sparse_cholesky {
            return block_jacobi(None);
        }
        match SparseColMat::<usize, f64>::try_new_from_triplets(3 * n, 3 * n, &trip) {
            Err(e) => block_jacobi(Some(format!("assembling S failed: {e:?}"))),
            Ok(s) => match s.sp_cholesky(Side::Lower) {
                Ok(llt) => {
                    let nnz = s.compute_nnz();
                    (Self { factor: Factor::Cholesky(llt) }, SchurSolver::SparseCholesky { nnz })
                }
                Err(e) => block_jacobi(Some(format!("sparse Cholesky of S failed: {e}"))),
            },
        }
    }

    /// `x ← S⁻¹ x` (`3N`).
    pub fn solve_in_place(&self, x: &mut [f64]) {
        match &self.factor {
            Factor::Cholesky(llt) => llt.solve_in_place(ColMut::from_slice_mut(x).as_mat_mut()),
            Factor::BlockJacobi(inv) => {
                for (p, b) in inv.iter().enumerate() {
                    let r = [x[3 * p], x[3 * p + 1], x[3 * p + 2]];
                    for i in 0..3 {
                        x[3 * p + i] = b[i][0] * r[0] + b[i][1] * r[1] + b[i][2] * r[2];
                    }
                }
            }
        }
    }
}
