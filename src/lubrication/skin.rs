//! The lubrication pair list kept over a sequence of configurations within a skin (a Verlet
//! list): the pair images within `cutoff + skin` of the configuration it was built at, from
//! which every later configuration takes the images now within `cutoff` — without a search —
//! while the list provably still holds them all.
//!
//! The criterion is the far field's ([`crate::geometry::verlet::follow`], shared):
//! with `F = B'B⁻¹` the map of the build's cell basis `B` to the current one `B'` (a deforming
//! cell — shear, strain — carries every image with it) and `δ_a = x'_a − F x_a` reduced to its
//! shortest image (a particle wrapped into the cell is followed), a pair image at `x` then is at
//! `F x + δ_b − δ_a` now, so every image now within `cutoff` was within
//! `(cutoff + 2 max|δ|)/σ_min(F)`; the list is kept while that is at most `cutoff + skin`. The
//! pairs taken are exactly those [`super::near_pairs`] would find (in the same order, by
//! `(i, j)` and then as sorted at the build); their separations differ from a fresh search's in
//! round-off only (they are computed from the carried positions).

use super::search::{near_pairs, NearPair};
use crate::geometry::verlet::{follow, mat_vec};
use crate::lattice::Lattice;
use crate::system::Domain;
use rayon::prelude::*;

/// Default skin of the lubrication pair list (radii): the list holds the pair images within
/// `cutoff + 1` and is rebuilt once a particle has moved about half a radius away from the
/// cell's affine deformation.
pub const DEFAULT_NEAR_SKIN: f64 = 1.0;

/// One pair image of the list: particles `i ≤ j` and the image vector `v = x − (x_j − x_i)` at
/// the build (a vector of the build's lattice).
#[derive(Clone, Copy, Debug)]
struct Candidate {
    i: usize,
    j: usize,
    v: [f64; 2],
}

/// The lubrication pair list of a periodic monolayer kept within a skin (module documentation).
/// Lengths in one unit (radii in the solver).
#[derive(Clone, Debug)]
pub struct NearPairList {
    cutoff: f64,
    skin: f64,
    candidates: Vec<Candidate>,
    reference_positions: Vec<[f64; 2]>,
    reference_basis: ([f64; 2], [f64; 2]),
    builds: u64,
}

impl NearPairList {
    /// An empty list for pairs closer than `cutoff`, holding those within `cutoff + skin`
    /// (`skin ≥ 0`; 0: rebuilt whenever anything moved).
    pub fn new(cutoff: f64, skin: f64) -> Self {
        Self {
            cutoff,
            skin: skin.max(0.0),
            candidates: Vec::new(),
            reference_positions: Vec::new(),
            reference_basis: ([0.0; 2], [0.0; 2]),
            builds: 0,
        }
    }

    /// The pair cut-off (centre distance).
    pub fn cutoff(&self) -> f64 {
        self.cutoff
    }

    /// Times the list was built (searched) so far.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// Forgets the list (the next call searches afresh).
    pub fn clear(&mut self) {
        self.candidates.clear();
        self.reference_positions.clear();
    }

    /// All pair images with centre distance `< cutoff` of `positions` in the periodic cell
    /// `lattice`, sorted by `(i, j)` as [`near_pairs`] gives them: from the kept list while it
    /// still holds them all, else from a new search (kept for the next calls).
    pub fn pairs(&mut self, positions: &[[f64; 2]], lattice: &Lattice) -> Vec<NearPair> {
        let rc = self.cutoff;
        if let Some((f, carried)) =
            follow(&self.reference_positions, self.reference_basis, positions, lattice, rc, self.skin)
        {
            return self
                .candidates
                .par_iter()
                .with_min_len(1024)
                .filter_map(|c| {
                    let v = mat_vec(&f, c.v);
                    let (pi, pj) = (carried[c.i], carried[c.j]);
                    let x = [pj[0] - pi[0] + v[0], pj[1] - pi[1] + v[1]];
                    (x[0] * x[0] + x[1] * x[1] < rc * rc).then_some(NearPair { i: c.i, j: c.j, x })
                })
                .collect();
        }
        let found = near_pairs(positions, &Domain::Periodic(*lattice), rc + self.skin);
        self.candidates = found
            .iter()
            .map(|p| {
                let (pi, pj) = (positions[p.i], positions[p.j]);
                Candidate { i: p.i, j: p.j, v: [p.x[0] - (pj[0] - pi[0]), p.x[1] - (pj[1] - pi[1])] }
            })
            .collect();
        self.reference_positions = positions.to_vec();
        self.reference_basis = lattice.basis();
        self.builds += 1;
        found.into_iter().filter(|p| p.x[0] * p.x[0] + p.x[1] * p.x[1] < rc * rc).collect()
    }
}
