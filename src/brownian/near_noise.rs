//! The near-field part of the Brownian force: a random rigid load `f₂` (`3N`, reduced units)
//! with covariance `R_nf,rr`, the rigid–rigid block of the near-field resistance, pair by pair.
//!
//! `R_nf = Σ_p R_p` over the pair images `p` within the lubrication cut-off
//! ([`crate::lubrication`]), each `R_p` the pair's `R2B − R2B∞`. With an independent standard
//! normal 6-vector `w_p` per pair image and `S_p` a square root of the pair's rigid 6×6 block
//! (`S_p S_pᵀ = R_p,rr`), `f₂ = Σ_p E_p S_p w_p` (`E_p` scatters the pair's two particles'
//! rigid slots) has covariance exactly `R_nf,rr` when every `R_p,rr` is positive semi-definite
//! (the pairs are independent). `S_p` is the symmetric square root by the eigen-decomposition
//! of `R_p,rr`; a negative eigenvalue (an indefinite pair block) is set to zero and counted
//! ([`NearFieldNoise::clipped`]), which drops that direction from the covariance. Measured on
//! random monolayers at c = 0.3–0.4 with gaps down to 2.6e-6 a (tests/brownian.rs): no pair
//! block is indefinite, the smallest eigenvalue relative to the largest being 1.6e-8.
//!
//! Only the rigid slots are sampled: the Brownian *velocities* see only the rigid part of the
//! Brownian force (the particles are rigid, so the strain rows of the resistance problem are
//! constraints); the strain part belongs to the Brownian stress, not computed here.

use crate::error::SolveError;
use crate::lubrication::pair::{pair_frame, parity_conjugate};
use crate::lubrication::{near_pairs, overlap_error, LubricationParameters, Overlap, OverlapPolicy};
use crate::sector::RIGID_DOF;
use crate::seeding::rng::Rng;
use crate::system::{Domain, Suspension};
use faer::{Mat, Side};

/// The square roots of the rigid pair blocks of `R_nf` of one configuration (reduced units).
#[derive(Clone, Debug)]
pub struct NearFieldNoise {
    n: usize,
    /// `(i, j, S_p)`: the pair image's particles and the symmetric square root of its rigid
    /// 6×6 block, rows `(i: F_x, F_y, T_z, j: F_x, F_y, T_z)`.
    pairs: Vec<(usize, usize, [[f64; 6]; 6])>,
    clipped: usize,
    smallest_relative: f64,
}

impl NearFieldNoise {
    /// The pair blocks of the near field of `s` with `params` (the same pair images and the
    /// same pair functions as [`crate::lubrication::LubricationMatrix`]). Overlapping pairs are
    /// an error unless `params` holds them at the minimum gap.
    pub fn new(s: &Suspension, params: &LubricationParameters) -> Result<Self, SolveError> {
        let a = s.radius();
        let pos: Vec<[f64; 2]> = s.positions().iter().map(|p| [p[0] / a, p[1] / a]).collect();
        let domain = match s.domain() {
            Domain::Unbounded => Domain::Unbounded,
            Domain::Periodic(l) => Domain::Periodic(l.scaled(1.0 / a)),
        };
        let found = near_pairs(&pos, &domain, params.cutoff());
        let mut pairs = Vec::with_capacity(found.len());
        let (mut clipped, mut smallest_relative) = (0, f64::INFINITY);
        for p in &found {
            if p.distance() < 2.0 && params.overlap() == OverlapPolicy::Error {
                return Err(overlap_error(&Overlap { i: p.i, j: p.j, distance: p.distance() }));
            }
            let (b11, b12) = pair_frame(p.x, params.min_gap()).rotated();
            let b22 = parity_conjugate(&b11);
            let block = Mat::from_fn(6, 6, |r, c| {
                let (pr, qr) = (r / RIGID_DOF, r % RIGID_DOF);
                let (pc, qc) = (c / RIGID_DOF, c % RIGID_DOF);
                match (pr, pc) {
                    (0, 0) => b11[qr][qc],
                    (0, 1) => b12[qr][qc],
                    (1, 0) => b12[qc][qr],
                    _ => b22[qr][qc],
                }
            });
            let eig = block
                .self_adjoint_eigen(Side::Lower)
                .map_err(|_| SolveError::NonFinite(format!("near-field block of pair ({}, {})", p.i, p.j)))?;
            let (z, lam) = (eig.U(), eig.S());
            let largest = (0..6).map(|k| lam[k].abs()).fold(0.0f64, f64::max);
            let mut root = [[0.0; 6]; 6];
            for k in 0..6 {
                let l = lam[k];
                if largest > 0.0 {
                    smallest_relative = smallest_relative.min(l / largest);
                }
                if l < 0.0 {
                    clipped += 1;
                    continue;
                }
                let sq = l.sqrt();
                for r in 0..6 {
                    for c in 0..6 {
                        root[r][c] += z[(r, k)] * sq * z[(c, k)];
                    }
                }
            }
            pairs.push((p.i, p.j, root));
        }
        Ok(Self { n: s.len(), pairs, clipped, smallest_relative })
    }

    /// Pair images sampled (each takes six normal deviates).
    pub fn pair_count(&self) -> usize {
        self.pairs.len()
    }

    /// Negative eigenvalues of the rigid pair blocks set to zero (0: the covariance is exactly
    /// `R_nf,rr`).
    pub fn clipped(&self) -> usize {
        self.clipped
    }

    /// The smallest eigenvalue of a rigid pair block relative to that block's largest
    /// (negative: an indefinite block; `∞` without pairs).
    pub fn smallest_relative_eigenvalue(&self) -> f64 {
        self.smallest_relative
    }

    /// `f₂ = Σ_p E_p S_p w_p` (`3N`) for the normals `w` (6 per pair image, in pair order).
    pub fn load_from(&self, w: &[f64]) -> Result<Vec<f64>, SolveError> {
        if w.len() != 6 * self.pairs.len() {
            return Err(crate::error::InputError::new(
                "near-field Brownian normals",
                format!("are {}, expected 6 for each of {} pair images", w.len(), self.pairs.len()),
            )
            .into());
        }
        let mut f = vec![0.0; RIGID_DOF * self.n];
        for ((i, j, root), wp) in self.pairs.iter().zip(w.chunks(6)) {
            for r in 0..6 {
                let y: f64 = (0..6).map(|c| root[r][c] * wp[c]).sum();
                let particle = if r < RIGID_DOF { *i } else { *j };
                f[RIGID_DOF * particle + r % RIGID_DOF] += y;
            }
        }
        Ok(f)
    }

    /// `f₂` for fresh normals from `rng`.
    pub fn sample(&self, rng: &mut Rng) -> Vec<f64> {
        let w: Vec<f64> = (0..6 * self.pairs.len()).map(|_| rng.normal()).collect();
        self.load_from(&w).expect("the normals are as many as the pairs need")
    }
}
