//! Neighbour search for the lubrication pairs: all pairs (with all periodic images) closer than a
//! cutoff, from the shared cell list of [`crate::geometry`].
//!
//! Free space: [`geometry::free_space_pairs`] (cells of side ≥ cutoff over the bounding box).
//! Periodic: [`geometry::periodic_image_pairs`], bins in the fractional coordinates of the
//! Gauss–Lagrange reduced lattice ([`crate::lattice::Lattice::reduced`]); when a cell is thinner than the cutoff
//! every image within the cutoff is visited and kept — a small cell can hold several images of
//! one pair, and a sphere can be near its own image.

use crate::geometry;
use crate::system::Domain;
use crate::vec2::norm;
use rayon::slice::ParallelSliceMut;

/// One interacting pair (one periodic image of it): particles `i ≤ j` and the separation
/// `x = x_j + n − x_i` of the image of `j` involved (units of the positions). `i == j` is a
/// sphere and one of its own images (each `±n` pair of images counted once).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NearPair {
    /// First particle.
    pub i: usize,
    /// Second particle (`j ≥ i`).
    pub j: usize,
    /// Separation `x_j + n − x_i` (vector from `i` to the image of `j`).
    pub x: [f64; 2],
}

impl NearPair {
    /// Centre distance `|x|`.
    pub fn distance(&self) -> f64 {
        norm(self.x)
    }
}

/// All pairs with centre distance `< cutoff` (each image separately in a periodic domain),
/// sorted by `(i, j)`. Positions and the lattice in the same length unit.
pub fn near_pairs(positions: &[[f64; 2]], domain: &Domain, cutoff: f64) -> Vec<NearPair> {
    let mut out = match domain {
        Domain::Unbounded => geometry::free_space_pairs(positions, cutoff),
        Domain::Periodic(l) => geometry::periodic_image_pairs(positions, l, cutoff),
    }
    .into_iter()
    .map(|(i, j, x)| NearPair { i, j, x })
    .collect::<Vec<_>>();
    // a parallel stable sort: the same order as a sequential one (every key is distinct)
    out.par_sort_by(|a, b| (a.i, a.j).cmp(&(b.i, b.j)).then(a.x[0].total_cmp(&b.x[0])).then(a.x[1].total_cmp(&b.x[1])));
    out
}
