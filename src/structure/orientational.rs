//! Six-fold bond-orientational order ψ₆ (Nelson & Halperin 1979, PRB 19, 2457; Steinhardt,
//! Nelson & Ronchetti 1983, PRB 28, 784): local and global, with distance-based neighbours.

use crate::error::InputError;
use crate::geometry::pairs::{check_positions, check_radius};
use crate::geometry::{CellList, Insertion, Torus};
use crate::lattice::Lattice;
use crate::vec2::norm;
use std::f64::consts::PI;

/// The local six-fold bond-orientational order of one disk (Nelson & Halperin 1979;
/// Steinhardt, Nelson & Ronchetti 1983): `ψ₆ⱼ = (1/n_j) Σ_k e^{6iθ_jk}` over its `n_j`
/// neighbours, `θ_jk` the angle of the bond to neighbour `k`; 0 when it has none.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalOrder {
    /// `ψ₆ⱼ` as `[re, im]`.
    pub psi6: [f64; 2],
    /// Number of neighbours `n_j` (distance-based; every periodic image counts).
    pub neighbours: usize,
}

/// Summary of six-fold bond-orientational order (Steinhardt, Nelson & Ronchetti 1983).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BondOrder {
    /// Global order `|(1/N) Σⱼ ψ₆ⱼ|`: 1 for a single hexagonal crystal, `O(N^{-1/2})` without
    /// long-range orientational order (liquid, amorphous or polycrystalline packing).
    pub global: f64,
    /// Mean local order `(1/N) Σⱼ |ψ₆ⱼ|`: 1 for a perfect hexagonal lattice, 0 for a square
    /// one, ≈ 0.4–0.6 in dense amorphous packings of disks, rising towards 0.8–1 in
    /// crystallites.
    pub mean_local: f64,
    /// Mean number of neighbours within the cutoff.
    pub mean_neighbours: f64,
    /// The neighbour cutoff used (radii).
    pub cutoff: f64,
}

/// The default neighbour cutoff for [`bond_order`]: `1.3 d_hex`, where
/// `d_hex = √(2π/(√3 c))` is the spacing of the hexagonal lattice at the same area fraction.
/// It lies between the first (`d_hex`) and second (`√3 d_hex`) hexagonal shells, and at
/// `c ≈ 0.75` (`≈ 2.86` radii) near the first minimum of `g(r)` of dense disk packings
/// (≈ 1.4 diameters); it scales with density so dilute systems are treated alike.
pub fn default_bond_cutoff(area_fraction: f64) -> f64 {
    1.3 * (2.0 * PI / (3f64.sqrt() * area_fraction)).sqrt()
}

/// Local ψ₆ of every disk, with distance-based neighbours: all centres (every periodic image)
/// within `cutoff` radii. Distance-based rather than Voronoi neighbours: no tessellation is
/// needed, and for the perfect lattices and the dense packings here the two agree closely. The
/// bond phase `e^{6iθ}` is computed as `((dx + i dy)/r)⁶` without trigonometric functions.
pub fn local_bond_order(lattice: &Lattice, positions: &[[f64; 2]], cutoff: f64) -> Result<Vec<LocalOrder>, InputError> {
    check_positions(positions)?;
    check_radius(cutoff, "cutoff")?;
    let torus = Torus::new(lattice);
    let frac: Vec<[f64; 2]> = positions.iter().map(|&p| torus.frac_wrapped(p)).collect();
    let grid = CellList::build(torus.widths(), &frac, cutoff, true, Insertion::Forward);
    let mut out = Vec::with_capacity(positions.len());
    for (i, &s) in frac.iter().enumerate() {
        let (mut re, mut im, mut count) = (0.0, 0.0, 0usize);
        grid.visit(&torus, &frac, s, cutoff, |j, d, k| {
            if j == i && k == [0, 0] {
                return false;
            }
            let r = norm(d);
            if r > 0.0 {
                let (a, b) = (d[0] / r, d[1] / r);
                let (a2, b2) = (a * a - b * b, 2.0 * a * b);
                let (a3, b3) = (a2 * a - b2 * b, a2 * b + b2 * a);
                re += a3 * a3 - b3 * b3;
                im += 2.0 * a3 * b3;
                count += 1;
            }
            false
        });
        let psi6 = if count > 0 { [re / count as f64, im / count as f64] } else { [0.0, 0.0] };
        out.push(LocalOrder { psi6, neighbours: count });
    }
    Ok(out)
}

/// Global and mean local six-fold bond-orientational order (see [`BondOrder`]) with
/// [`default_bond_cutoff`] at the configuration's area fraction `Nπ/A`.
pub fn bond_order(lattice: &Lattice, positions: &[[f64; 2]]) -> Result<BondOrder, InputError> {
    let c = positions.len() as f64 * PI / lattice.area();
    bond_order_with_cutoff(lattice, positions, default_bond_cutoff(c))
}

/// As [`bond_order`] with an explicit neighbour cutoff (radii).
pub fn bond_order_with_cutoff(lattice: &Lattice, positions: &[[f64; 2]], cutoff: f64) -> Result<BondOrder, InputError> {
    let local = local_bond_order(lattice, positions, cutoff)?;
    let n = local.len() as f64;
    let (mut re, mut im, mut mean, mut nb) = (0.0, 0.0, 0.0, 0.0);
    for l in &local {
        re += l.psi6[0];
        im += l.psi6[1];
        mean += norm(l.psi6);
        nb += l.neighbours as f64;
    }
    Ok(BondOrder { global: norm([re / n, im / n]), mean_local: mean / n, mean_neighbours: nb / n, cutoff })
}
