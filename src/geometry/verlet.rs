//! Verlet (skin) lists in a deforming periodic cell: when a list of pair images built at one
//! configuration still holds every image within a cut-off at a later configuration, so that
//! the later pairs can be taken from it without a search.
//!
//! With `F = B'B⁻¹` the map of the build's cell basis `B` to the current one `B'` (a cell
//! deforming with the flow — shear, strain — carries every image with it) and
//! `δ_a = x'_a − F x_a` reduced to its shortest lattice image (a particle wrapped into the cell
//! is followed), a pair image at `x` at the build is at `F x + δ_b − δ_a` now. Every image now
//! within `r_c` was therefore within `(r_c + 2 max|δ|)/σ_min(F)` at the build, and the list is
//! kept while that is at most `r_c + skin` (Allen & Tildesley 1987, §5.3.1, for the fixed
//! cell). Used by the fast far field's real-space list ([`crate::farfield::fast`]) and the
//! lubrication pair list ([`crate::lubrication::skin`]). Lengths in the caller's unit.

use crate::lattice::Lattice;
use rayon::prelude::*;

/// 2×2 matrix `M` with `M v = [m[0][0] v₀ + m[0][1] v₁, …]`.
pub type Mat2 = [[f64; 2]; 2];

/// `m v`.
#[inline(always)]
pub fn mat_vec(m: &Mat2, v: [f64; 2]) -> [f64; 2] {
    [m[0][0] * v[0] + m[0][1] * v[1], m[1][0] * v[0] + m[1][1] * v[1]]
}

/// The linear map `F = B' B⁻¹` taking the basis `b` (columns `b₁`, `b₂`) to `b'`; it maps the
/// lattice of `b` onto that of `b'` exactly. `None` for a degenerate `b`.
pub fn cell_map(b: ([f64; 2], [f64; 2]), bp: ([f64; 2], [f64; 2])) -> Option<Mat2> {
    let det = b.0[0] * b.1[1] - b.1[0] * b.0[1];
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    // B⁻¹ = [[b2y, −b2x], [−b1y, b1x]] / det; F_ij = b'1_i (B⁻¹)_0j + b'2_i (B⁻¹)_1j
    let inv = [[b.1[1] / det, -b.1[0] / det], [-b.0[1] / det, b.0[0] / det]];
    let row = |i: usize| [bp.0[i] * inv[0][0] + bp.1[i] * inv[1][0], bp.0[i] * inv[0][1] + bp.1[i] * inv[1][1]];
    Some([row(0), row(1)])
}

/// Smallest singular value of `f`: `|det F| / σ_max`, `σ_max² = (T + √(T² − 4 det²))/2` with
/// `T = ‖F‖²_F` (no cancellation near `F = I`).
pub fn smallest_singular_value(f: &Mat2) -> f64 {
    let t = f[0][0] * f[0][0] + f[0][1] * f[0][1] + f[1][0] * f[1][0] + f[1][1] * f[1][1];
    let det = f[0][0] * f[1][1] - f[0][1] * f[1][0];
    let smax = (0.5 * (t + (t * t - 4.0 * det * det).max(0.0).sqrt())).sqrt();
    if smax > 0.0 {
        det.abs() / smax
    } else {
        0.0
    }
}

/// The shortest vector `d − u`, `u` a vector of the (reduced) lattice `red`.
pub fn shortest_image(red: &Lattice, d: [f64; 2]) -> [f64; 2] {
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

/// The keep-or-rebuild test (module documentation): for a list built at `reference_positions`
/// in the cell of basis `reference_basis`, holding the images within `cutoff + skin`, returns the
/// map `F` to `lattice` and every particle carried into the list's frame (`F x_a + δ_a`) when the
/// list still holds every image of `positions` within `cutoff`; `None` when it must be rebuilt
/// (or the particle numbers differ).
pub fn follow(
    reference_positions: &[[f64; 2]],
    reference_basis: ([f64; 2], [f64; 2]),
    positions: &[[f64; 2]],
    lattice: &Lattice,
    cutoff: f64,
    skin: f64,
) -> Option<(Mat2, Vec<[f64; 2]>)> {
    if positions.is_empty() || reference_positions.len() != positions.len() {
        return None;
    }
    let f = cell_map(reference_basis, lattice.basis())?;
    let smin = smallest_singular_value(&f);
    let red = lattice.reduced();
    let carried: Vec<([f64; 2], f64)> = positions
        .par_iter()
        .zip(reference_positions.par_iter())
        .with_min_len(1024)
        .map(|(p, q)| {
            let fq = mat_vec(&f, *q);
            let delta = shortest_image(&red, [p[0] - fq[0], p[1] - fq[1]]);
            ([fq[0] + delta[0], fq[1] + delta[1]], (delta[0] * delta[0] + delta[1] * delta[1]).sqrt())
        })
        .collect();
    let worst = carried.iter().map(|c| c.1).fold(0.0, f64::max);
    let outer = cutoff + skin;
    // a margin far above round-off in F and in the carried positions
    (smin * outer - 2.0 * worst >= cutoff + 1e-9 * outer).then(|| (f, carried.into_iter().map(|c| c.0).collect()))
}
