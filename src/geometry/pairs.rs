//! Pair searches on the shared [`CellList`]: all pairs (all periodic images) closer than a
//! distance, in the three forms the crate needs.
//!
//! * [`pairs_within`]: `(i, j, r)`, `i < j`, through [`Torus`] coordinates — the overlap check of
//!   the seeds and [`crate::system::close_pairs`] (periodic);
//! * [`periodic_image_pairs`]: `(i, j, x)`, `i ≤ j`, every image separately, own images included
//!   — the lubrication pair list;
//! * [`free_space_pairs`]: `(i, j, x)`, `i < j`, in unbounded space (bounding box, no wrapping).
//!
//! All are `O(N)` for bounded density. Lengths in the unit of the positions.

use super::cell_list::{CellList, Insertion, Torus};
use crate::error::InputError;
use crate::lattice::Lattice;
use crate::vec2::norm;
use rayon::prelude::*;

/// `Err` naming `positions` when there are none or one is not finite.
pub(crate) fn check_positions(positions: &[[f64; 2]]) -> Result<(), InputError> {
    if positions.is_empty() {
        return Err(InputError::new("positions", "is empty"));
    }
    if let Some(i) = positions.iter().position(|p| !p[0].is_finite() || !p[1].is_finite()) {
        return Err(InputError::new(format!("positions[{i}]"), "has a non-finite coordinate"));
    }
    Ok(())
}

/// `Err` naming `what` unless `r` is a finite positive distance.
pub(crate) fn check_radius(r: f64, what: &str) -> Result<(), InputError> {
    if !r.is_finite() || r <= 0.0 {
        return Err(InputError::new(what, format!("= {r} must be a finite positive distance")));
    }
    Ok(())
}

/// All pairs `(i, j, r)`, `i < j`, whose centres are closer than `distance` in some periodic
/// image; a pair close in several images is listed once per image. Self-images (a disk and its
/// own copy) are not listed: compare `distance` with [`Lattice::shortest_vector`] for those.
/// Cell list, `O(N)` for bounded density. With `distance = 2(1 + min_gap)` (radii) this is the
/// overlap check of the seeds. Fails for no or non-finite positions or a distance that is not
/// finite and positive.
pub fn pairs_within(
    lattice: &Lattice,
    positions: &[[f64; 2]],
    distance: f64,
) -> Result<Vec<(usize, usize, f64)>, InputError> {
    check_positions(positions)?;
    check_radius(distance, "distance")?;
    let torus = Torus::new(lattice);
    let frac: Vec<[f64; 2]> = positions.iter().map(|&p| torus.frac_wrapped(p)).collect();
    let grid = CellList::build(torus.widths(), &frac, distance, true, Insertion::Forward);
    let mut out = Vec::new();
    for (i, &s) in frac.iter().enumerate() {
        grid.visit(&torus, &frac, s, distance, |j, d, _| {
            if j > i {
                out.push((i, j, norm(d)));
            }
            false
        });
    }
    Ok(out)
}

/// All pair images `(i, j, x)` with `|x| < cutoff`, `x = x_j + n − x_i` the vector from `i` to
/// the image of `j` (`n` a vector of `lattice`), `i ≤ j`; `i == j` is a sphere and one of its own
/// images, each `±n` pair counted once (`x` in the half plane `x₁ > 0 or (x₁ = 0, x₂ > 0)`).
/// Computed as `x = B((s_j − s_i) + k)` in the reduced basis `B` (fractional coordinates
/// `s ∈ [0, 1)²`, integer image shift `k`), particles in parallel. Order: by `i`, then as the
/// cell list visits; callers that need another order sort.
pub fn periodic_image_pairs(positions: &[[f64; 2]], lattice: &Lattice, cutoff: f64) -> Vec<(usize, usize, [f64; 2])> {
    let r = lattice.reduced();
    let torus = Torus::new(lattice);
    let wrapped: Vec<[f64; 2]> = positions
        .iter()
        .map(|p| {
            let s = r.fractional(*p);
            [s[0] - s[0].floor(), s[1] - s[1].floor()]
        })
        .collect();
    let grid = CellList::build(torus.widths(), &wrapped, cutoff, true, Insertion::Reverse);
    let (b1, b2) = r.basis();
    let c2 = cutoff * cutoff;
    (0..positions.len())
        .into_par_iter()
        .flat_map_iter(|i| {
            let wi = wrapped[i];
            let mut out = Vec::new();
            grid.for_each_candidate(wi, |j, k| {
                if j >= i {
                    let mut f = [wrapped[j][0] - wi[0], wrapped[j][1] - wi[1]];
                    f[0] += k[0] as f64;
                    f[1] += k[1] as f64;
                    let x = [b1[0] * f[0] + b2[0] * f[1], b1[1] * f[0] + b2[1] * f[1]];
                    let own_half = x[0] > 0.0 || (x[0] == 0.0 && x[1] > 0.0);
                    if x[0] * x[0] + x[1] * x[1] < c2 && (j > i || own_half) {
                        out.push((i, j, x));
                    }
                }
                false
            });
            out.into_iter()
        })
        .collect()
}

/// All pairs `(i, j, x)`, `i < j`, with `|x| < cutoff`, `x = x_j − x_i`, in unbounded space: the
/// cell list over the bounding box of the positions, without wrapping. Order: by `i`, then as
/// the cell list visits.
pub fn free_space_pairs(positions: &[[f64; 2]], cutoff: f64) -> Vec<(usize, usize, [f64; 2])> {
    if positions.is_empty() {
        return Vec::new();
    }
    let lo = positions.iter().fold([f64::INFINITY; 2], |m, p| [m[0].min(p[0]), m[1].min(p[1])]);
    let hi = positions.iter().fold([f64::NEG_INFINITY; 2], |m, p| [m[0].max(p[0]), m[1].max(p[1])]);
    let size = [(hi[0] - lo[0]).max(cutoff), (hi[1] - lo[1]).max(cutoff)];
    let frac: Vec<[f64; 2]> =
        positions.iter().map(|p| [((p[0] - lo[0]) / size[0]).min(1.0), ((p[1] - lo[1]) / size[1]).min(1.0)]).collect();
    let grid = CellList::build(size, &frac, cutoff, false, Insertion::Reverse);
    let c2 = cutoff * cutoff;
    let mut out = Vec::new();
    for (i, p) in positions.iter().enumerate() {
        grid.for_each_candidate(frac[i], |j, _| {
            if j > i {
                let x = [positions[j][0] - p[0], positions[j][1] - p[1]];
                if x[0] * x[0] + x[1] * x[1] < c2 {
                    out.push((i, j, x));
                }
            }
            false
        });
    }
    out
}
