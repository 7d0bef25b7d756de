//! The lubrication pair list kept over a sequence of configurations within a skin (a Verlet
//! list): the pair images within `cutoff + skin` of the configuration it was built at, from
//! which every later configuration takes the images now within `cutoff` — without a search —
//! while the list provably still holds them all.
//!
//! The criterion is the far field's ([`crate::farfield::fast::FastFarField::update_positions`]):
//! with `F = B'B⁻¹` the map of the build's cell basis `B` to the current one `B'` (a deforming
//! cell — shear, strain — carries every image with it) and `δ_a = x'_a − F x_a` reduced to its
//! shortest image (a particle wrapped into the cell is followed), a pair image at `x` then is at
//! `F x + δ_b − δ_a` now, so every image now within `cutoff` was within
//! `(cutoff + 2 max|δ|)/σ_min(F)`; the list is kept while that is at most `cutoff + skin`. The
//! pairs taken are exactly those [`super::near_pairs`] would find (in the same order, by
//! `(i, j)` and then as sorted at the build); their separations differ from a fresh search's in
//! round-off only (they are computed from the carried positions).

use super::search::{near_pairs, NearPair};
use crate::lattice::Lattice;
use crate::system::Domain;
use rayon::prelude::*;

/// Default skin of the lubrication pair list (radii): the list holds the pair images within
/// `cutoff + 1` and is rebuilt once a particle has moved about half a radius away from the
/// cell's affine deformation.
pub const DEFAULT_NEAR_SKIN: f64 = 1.0;

type Mat2 = [[f64; 2]; 2];

fn mat_vec(m: &Mat2, v: [f64; 2]) -> [f64; 2] {
    [m[0][0] * v[0] + m[0][1] * v[1], m[1][0] * v[0] + m[1][1] * v[1]]
}

/// `F = B' B⁻¹` (columns of `b`, `bp` the basis vectors); `None` for a degenerate `b`.
fn deformation(b: ([f64; 2], [f64; 2]), bp: ([f64; 2], [f64; 2])) -> Option<Mat2> {
    let det = b.0[0] * b.1[1] - b.1[0] * b.0[1];
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = [[b.1[1] / det, -b.1[0] / det], [-b.0[1] / det, b.0[0] / det]];
    let row = |i: usize| [bp.0[i] * inv[0][0] + bp.1[i] * inv[1][0], bp.0[i] * inv[0][1] + bp.1[i] * inv[1][1]];
    Some([row(0), row(1)])
}

/// Smallest singular value of `f` (`|det F| / σ_max`).
fn smallest_singular_value(f: &Mat2) -> f64 {
    let t = f[0][0] * f[0][0] + f[0][1] * f[0][1] + f[1][0] * f[1][0] + f[1][1] * f[1][1];
    let det = f[0][0] * f[1][1] - f[0][1] * f[1][0];
    let smax = (0.5 * (t + (t * t - 4.0 * det * det).max(0.0).sqrt())).sqrt();
    if smax > 0.0 {
        det.abs() / smax
    } else {
        0.0
    }
}

/// The shortest vector `d − u` over vectors `u` of the reduced lattice `red`.
fn shortest_image(red: &Lattice, d: [f64; 2]) -> [f64; 2] {
    let s = red.fractional(d);
    let c = red.cartesian([s[0].round(), s[1].round()]);
    let base = [d[0] - c[0], d[1] - c[1]];
    let mut best = base;
    let mut best2 = base[0] * base[0] + base[1] * base[1];
    for n1 in -1..=1 {
        for n2 in -1..=1 {
            let v = red.vector(n1, n2);
            let t = [base[0] + v[0], base[1] + v[1]];
            let t2 = t[0] * t[0] + t[1] * t[1];
            if t2 < best2 {
                best = t;
                best2 = t2;
            }
        }
    }
    best
}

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
        if let Some((f, carried)) = self.follow(positions, lattice) {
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

    /// The map `F` from the list's cell to `lattice` and every particle carried into the list's
    /// frame (`F x_a + δ_a`), when the list still holds every image within the cut-off.
    fn follow(&self, positions: &[[f64; 2]], lattice: &Lattice) -> Option<(Mat2, Vec<[f64; 2]>)> {
        let n = positions.len();
        if n == 0 || self.reference_positions.len() != n {
            return None;
        }
        let f = deformation(self.reference_basis, lattice.basis())?;
        let smin = smallest_singular_value(&f);
        let red = lattice.reduced();
        let carried: Vec<([f64; 2], f64)> = positions
            .par_iter()
            .zip(self.reference_positions.par_iter())
            .with_min_len(1024)
            .map(|(p, q)| {
                let fq = mat_vec(&f, *q);
                let delta = shortest_image(&red, [p[0] - fq[0], p[1] - fq[1]]);
                ([fq[0] + delta[0], fq[1] + delta[1]], (delta[0] * delta[0] + delta[1] * delta[1]).sqrt())
            })
            .collect();
        let worst = carried.iter().map(|c| c.1).fold(0.0, f64::max);
        let (rc, outer) = (self.cutoff, self.cutoff + self.skin);
        // a margin far above round-off in F and in the carried positions
        (smin * outer - 2.0 * worst >= rc + 1e-9 * outer).then(|| (f, carried.into_iter().map(|c| c.0).collect()))
    }
}
