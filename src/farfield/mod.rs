//! Far-field grand mobility `M∞` (RPY + Faxén, degenerate quadrupole; Durlofsky, Brady &
//! Bossis 1987) of a monolayer, in the reduced 6-unknown even sector (theory.md §1–3).
//!
//! `FarFieldMobility` assembles the explicit dense `6N × 6N` matrix: pairwise in free space, or
//! by the quasi-2D Ewald sum (`ewald`) in a doubly periodic cell. It maps the generalised forces
//! `(F_x, F_y, T_z, s1, s2, s3)` each particle exerts on the fluid to the generalised velocities
//! `(U − u∞, Ω − Ω∞, −E∞)` projected on the same basis, in units `a = μ = 1`.

pub mod ewald;
pub mod fast;
pub mod kernel;

use crate::sector::DOF;
use ewald::{EwaldParameters, QuasiTwoDEwald};
use faer::Mat;
use kernel::{free_space_derivatives, pair_block, self_block};
use rayon::prelude::*;

use crate::lattice::Lattice;

/// The far-field mobility of a configuration, as an explicit dense matrix.
pub struct FarFieldMobility {
    matrix: Mat<f64>,
}

impl FarFieldMobility {
    /// Free-space pairwise mobility of particles at `positions` (units of `a`, all pairs `r ≥ 2a`).
    pub fn unbounded(positions: &[[f64; 2]]) -> Self {
        let n = positions.len();
        let mut matrix = Mat::<f64>::zeros(DOF * n, DOF * n);
        let rows: Vec<Vec<[[f64; DOF]; DOF]>> = (0..n)
            .into_par_iter()
            .map(|a| {
                (0..n)
                    .map(|b| {
                        if a == b {
                            self_block()
                        } else {
                            let x = [positions[a][0] - positions[b][0], positions[a][1] - positions[b][1]];
                            let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
                            pair_block(x, &free_space_derivatives(r))
                        }
                    })
                    .collect()
            })
            .collect();
        fill(&mut matrix, &rows);
        Self { matrix }
    }

    /// Doubly periodic mobility by the quasi-2D Ewald sum with parameters `params`.
    pub fn periodic(positions: &[[f64; 2]], lattice: &Lattice, params: EwaldParameters) -> Self {
        let ewald = QuasiTwoDEwald::new(*lattice, params);
        Self::periodic_with(positions, &ewald)
    }

    /// Doubly periodic mobility with a precomputed Ewald decomposition
    /// ([`QuasiTwoDEwald::mobility_matrix`]).
    pub fn periodic_with(positions: &[[f64; 2]], ewald: &QuasiTwoDEwald) -> Self {
        Self { matrix: ewald.mobility_matrix(positions).0 }
    }

    /// The explicit matrix (`6N × 6N`, units `a = μ = 1`).
    pub fn matrix(&self) -> &Mat<f64> {
        &self.matrix
    }

    /// Consumes `self`, returning the matrix.
    pub fn into_matrix(self) -> Mat<f64> {
        self.matrix
    }
}

fn fill(m: &mut Mat<f64>, rows: &[Vec<[[f64; DOF]; DOF]>]) {
    for (a, row) in rows.iter().enumerate() {
        for (b, blk) in row.iter().enumerate() {
            for q in 0..DOF {
                for p in 0..DOF {
                    m[(DOF * a + q, DOF * b + p)] = blk[q][p];
                }
            }
        }
    }
}
