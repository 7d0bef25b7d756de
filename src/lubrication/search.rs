//! Neighbour search by cell list: all pairs (with all periodic images) closer than a cutoff.
//!
//! Free space: square bins of side `cutoff` in a hash map. Periodic: bins in the fractional
//! coordinates of the Gauss–Lagrange reduced lattice ([`Lattice::reduced`]), `m_i =
//! ⌊h_i/cutoff⌋` bins along basis vector `b_i` (`h_i` the cell width across the other basis
//! vector), so two points within the cutoff lie in bins at most one apart; when a cell is thinner
//! than three cutoffs every bin along that direction is searched and every lattice image within
//! the cutoff is kept ([`Lattice::images_within`]) — a small cell can hold several images of one
//! pair, and a sphere can be near its own image.

use crate::farfield::Domain;
use crate::lattice::Lattice;
use rayon::prelude::*;
use std::collections::HashMap;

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
        (self.x[0] * self.x[0] + self.x[1] * self.x[1]).sqrt()
    }
}

/// All pairs with centre distance `< cutoff` (each image separately in a periodic domain),
/// sorted by `(i, j)`. Positions and the lattice in the same length unit.
pub fn near_pairs(positions: &[[f64; 2]], domain: &Domain, cutoff: f64) -> Vec<NearPair> {
    let mut out = match domain {
        Domain::Unbounded => free_space(positions, cutoff),
        Domain::Periodic(l) => periodic(positions, l, cutoff),
    };
    out.sort_by(|a, b| (a.i, a.j).cmp(&(b.i, b.j)).then(a.x[0].total_cmp(&b.x[0])).then(a.x[1].total_cmp(&b.x[1])));
    out
}

fn free_space(positions: &[[f64; 2]], cutoff: f64) -> Vec<NearPair> {
    let key = |p: &[f64; 2]| ((p[0] / cutoff).floor() as i64, (p[1] / cutoff).floor() as i64);
    let mut bins: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for (i, p) in positions.iter().enumerate() {
        bins.entry(key(p)).or_default().push(i);
    }
    let c2 = cutoff * cutoff;
    let mut out = Vec::new();
    for (i, p) in positions.iter().enumerate() {
        let (kx, ky) = key(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                if let Some(list) = bins.get(&(kx + dx, ky + dy)) {
                    for &j in list {
                        if j <= i {
                            continue;
                        }
                        let x = [positions[j][0] - p[0], positions[j][1] - p[1]];
                        if x[0] * x[0] + x[1] * x[1] < c2 {
                            out.push(NearPair { i, j, x });
                        }
                    }
                }
            }
        }
    }
    out
}

fn periodic(positions: &[[f64; 2]], lattice: &Lattice, cutoff: f64) -> Vec<NearPair> {
    let r = lattice.reduced();
    let (b1, b2) = r.basis();
    let area = r.area();
    let len = |v: [f64; 2]| (v[0] * v[0] + v[1] * v[1]).sqrt();
    let m1 = ((area / len(b2)) / cutoff).floor().max(1.0) as usize;
    let m2 = ((area / len(b1)) / cutoff).floor().max(1.0) as usize;
    if m1 >= 3 && m2 >= 3 {
        return periodic_wide(positions, &r, cutoff, m1, m2);
    }
    let bin_of = |p: &[f64; 2]| {
        let s = r.fractional(*p);
        let f = |v: f64, m: usize| (((v - v.floor()) * m as f64).floor() as usize).min(m - 1);
        (f(s[0], m1), f(s[1], m2))
    };
    let mut bins: Vec<Vec<usize>> = vec![Vec::new(); m1 * m2];
    let mut home = Vec::with_capacity(positions.len());
    for (i, p) in positions.iter().enumerate() {
        let (a, b) = bin_of(p);
        bins[a * m2 + b].push(i);
        home.push((a, b));
    }
    let neighbours = |c: usize, m: usize| -> Vec<usize> {
        if m >= 3 {
            vec![(c + m - 1) % m, c, (c + 1) % m]
        } else {
            (0..m).collect()
        }
    };
    let mut out = Vec::new();
    for (i, p) in positions.iter().enumerate() {
        let (a, b) = home[i];
        for na in neighbours(a, m1) {
            for nb in neighbours(b, m2) {
                for &j in &bins[na * m2 + nb] {
                    if j < i {
                        continue;
                    }
                    let d = [positions[j][0] - p[0], positions[j][1] - p[1]];
                    for n in r.images_within(d, cutoff) {
                        let x = [d[0] + n[0], d[1] + n[1]];
                        if i == j {
                            // own images: keep one of each ±n pair (and never n = 0)
                            if !(x[0] > 0.0 || (x[0] == 0.0 && x[1] > 0.0)) {
                                continue;
                            }
                        }
                        out.push(NearPair { i, j, x });
                    }
                }
            }
        }
    }
    out
}

/// The periodic search when the cell is at least three cutoffs wide across both (reduced) basis
/// vectors. Then a vector shorter than the cutoff has fractional components in `(−1/3, 1/3)`, so
/// of all images of a pair at most one is within the cutoff — the one whose fractional separation
/// is rounded into `[−1/2, 1/2]` — and no sphere is near its own image. Bins as in the general
/// search (counting-sorted), particles in parallel; each particle's pairs sorted by `j`.
fn periodic_wide(positions: &[[f64; 2]], r: &Lattice, cutoff: f64, m1: usize, m2: usize) -> Vec<NearPair> {
    let n = positions.len();
    let wrapped: Vec<[f64; 2]> = positions
        .iter()
        .map(|p| {
            let s = r.fractional(*p);
            [s[0] - s[0].floor(), s[1] - s[1].floor()]
        })
        .collect();
    let bin_of = |w: &[f64; 2]| {
        let f = |v: f64, m: usize| ((v * m as f64).floor() as usize).min(m - 1);
        (f(w[0], m1), f(w[1], m2))
    };
    let mut start = vec![0usize; m1 * m2 + 1];
    let home: Vec<(usize, usize)> = wrapped.iter().map(bin_of).collect();
    for &(a, b) in &home {
        start[a * m2 + b + 1] += 1;
    }
    for k in 0..m1 * m2 {
        start[k + 1] += start[k];
    }
    let mut items = vec![0usize; n];
    let mut fill = start.clone();
    for (i, &(a, b)) in home.iter().enumerate() {
        items[fill[a * m2 + b]] = i;
        fill[a * m2 + b] += 1;
    }
    let (b1, b2) = r.basis();
    let c2 = cutoff * cutoff;
    let chunk = 256;
    let parts: Vec<Vec<NearPair>> = (0..n.div_ceil(chunk))
        .into_par_iter()
        .map(|c| {
            let mut out = Vec::new();
            for i in c * chunk..((c + 1) * chunk).min(n) {
                let first = out.len();
                let (a, b) = home[i];
                let wi = wrapped[i];
                for na in [(a + m1 - 1) % m1, a, (a + 1) % m1] {
                    for nb in [(b + m2 - 1) % m2, b, (b + 1) % m2] {
                        let bin = na * m2 + nb;
                        for &j in &items[start[bin]..start[bin + 1]] {
                            if j <= i {
                                continue;
                            }
                            let mut f = [wrapped[j][0] - wi[0], wrapped[j][1] - wi[1]];
                            f[0] -= f[0].round();
                            f[1] -= f[1].round();
                            let x = [b1[0] * f[0] + b2[0] * f[1], b1[1] * f[0] + b2[1] * f[1]];
                            if x[0] * x[0] + x[1] * x[1] < c2 {
                                out.push(NearPair { i, j, x });
                            }
                        }
                    }
                }
                out[first..].sort_unstable_by_key(|p| p.j);
            }
            out
        })
        .collect();
    parts.concat()
}
