//! A spatial numbering of the particles: the order of their cell positions along a Hilbert
//! curve, so that particles close in space are close in memory.
//!
//! Every pass over pairs — the far field's real-space pairs, the lubrication pair search and
//! assembly, the near-field products — reads the data of the partner particle; numbered along a
//! space-filling curve, the partners of a particle are mostly its neighbours in memory too (the
//! Hilbert curve keeps every run of consecutive indices within a compact patch, which Morton
//! order does not at its jumps; Bader, *Space-Filling Curves*, Springer 2013, ch. 2 and 12).
//!
//! **Not used by the solver yet.** Measured (docs/performance.md "Spatial numbering",
//! `examples/ordering_experiment.rs`): seeding already numbers the
//! particles cell by cell (mean step 4.1 a against 3.1 a along the curve), and renumbering a
//! seeded scene gains nothing measurable; a scrambled numbering costs 25–40 % at N = 10⁵, and a
//! shear run's numbering decays with strain (by strain 10 about a third of that loss). This is
//! the permutation a renumbering inside [`super::fast::FastSolver`] would use for such inputs.

use crate::lattice::Lattice;

/// Bits of the Hilbert grid along each axis: `2¹⁶` cells across the longer side of the cell, far
/// below a particle's size at any N this code runs (ties are broken by the caller's index).
const HILBERT_BITS: u32 = 16;

/// The index along the Hilbert curve of order [`HILBERT_BITS`] of the grid cell `(x, y)`
/// (`0 ≤ x, y < 2¹⁶`): the classical iterative conversion (Warren, *Hacker's Delight*, 2nd ed.,
/// §16-2; the same as Wikipedia's `xy2d`).
fn hilbert_index(mut x: u32, mut y: u32) -> u64 {
    let side = 1u32 << HILBERT_BITS;
    let mut d = 0u64;
    let mut s = side >> 1;
    while s > 0 {
        let rx = u32::from(x & s > 0);
        let ry = u32::from(y & s > 0);
        d += u64::from(s) * u64::from(s) * u64::from((3 * rx) ^ ry);
        // rotate the quadrant so that the sub-curve starts and ends where the whole one does
        if ry == 0 {
            if rx == 1 {
                x = side - 1 - x;
                y = side - 1 - y;
            }
            std::mem::swap(&mut x, &mut y);
        }
        s >>= 1;
    }
    d
}

/// A permutation of `N` particles: position `k` of the new (solver) order holds the caller's
/// particle [`Self::caller_index`]`(k)`, and the caller's particle `i` sits at
/// [`Self::solver_index`]`(i)`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParticleOrder {
    /// Solver index → caller index.
    caller: Vec<usize>,
    /// Caller index → solver index.
    solver: Vec<usize>,
}

impl ParticleOrder {
    /// The identity on `n` particles.
    pub fn identity(n: usize) -> Self {
        Self { caller: (0..n).collect(), solver: (0..n).collect() }
    }

    /// The particles `positions` (any length unit, that of `lattice`) in the order of their
    /// positions in the periodic cell along a Hilbert curve. The positions are taken in
    /// fractional coordinates of the reduced basis of `lattice` (wrapped into `[0, 1)²`, so the
    /// order does not depend on which image a position is stored as), scaled by the lengths of
    /// the basis vectors so that a grid cell is about square, and binned on a `2¹⁶ × 2¹⁶` grid
    /// over the longer side; ties (the same grid cell) keep the caller's order. A deterministic
    /// function of the positions and the lattice.
    pub fn hilbert(positions: &[[f64; 2]], lattice: &Lattice) -> Self {
        let reduced = lattice.reduced();
        let (b1, b2) = reduced.basis();
        let (l1, l2) = ((b1[0] * b1[0] + b1[1] * b1[1]).sqrt(), (b2[0] * b2[0] + b2[1] * b2[1]).sqrt());
        let longer = l1.max(l2);
        let cells = f64::from(1u32 << HILBERT_BITS);
        let max = (1u32 << HILBERT_BITS) - 1;
        let bin = |s: f64, l: f64| {
            let w = s - s.floor();
            // a non-finite position sorts last (the solver reports it elsewhere)
            if w.is_finite() {
                ((w * l / longer * cells) as u32).min(max)
            } else {
                max
            }
        };
        let mut keyed: Vec<(u64, usize)> = positions
            .iter()
            .enumerate()
            .map(|(i, &p)| {
                let s = reduced.fractional(p);
                (hilbert_index(bin(s[0], l1), bin(s[1], l2)), i)
            })
            .collect();
        keyed.sort_unstable();
        Self::from_caller_indices(keyed.into_iter().map(|(_, i)| i).collect())
    }

    /// The permutation whose solver index `k` holds the caller's particle `caller[k]`; `caller`
    /// must be a permutation of `0..caller.len()` (panics otherwise).
    pub fn from_caller_indices(caller: Vec<usize>) -> Self {
        let n = caller.len();
        let mut solver = vec![usize::MAX; n];
        for (k, &i) in caller.iter().enumerate() {
            assert!(i < n && solver[i] == usize::MAX, "not a permutation: caller index {i} at {k}");
            solver[i] = k;
        }
        Self { caller, solver }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.caller.len()
    }

    /// True for no particles.
    pub fn is_empty(&self) -> bool {
        self.caller.is_empty()
    }

    /// True when the solver order is the caller's.
    pub fn is_identity(&self) -> bool {
        self.caller.iter().enumerate().all(|(k, &i)| k == i)
    }

    /// The caller's index of the particle at solver index `k`.
    pub fn caller_index(&self, k: usize) -> usize {
        self.caller[k]
    }

    /// The solver index of the caller's particle `i`.
    pub fn solver_index(&self, i: usize) -> usize {
        self.solver[i]
    }

    /// Per-particle data in the caller's order (`stride` entries a particle) rearranged into the
    /// solver's order.
    pub fn to_solver<T: Copy>(&self, caller_data: &[T], stride: usize) -> Vec<T> {
        assert_eq!(caller_data.len(), stride * self.len(), "per-particle data of the wrong length");
        let mut out = Vec::with_capacity(caller_data.len());
        for &i in &self.caller {
            out.extend_from_slice(&caller_data[stride * i..stride * (i + 1)]);
        }
        out
    }

    /// Per-particle data in the solver's order (`stride` entries a particle) rearranged into the
    /// caller's order (the inverse of [`Self::to_solver`]).
    pub fn to_caller<T: Copy>(&self, solver_data: &[T], stride: usize) -> Vec<T> {
        assert_eq!(solver_data.len(), stride * self.len(), "per-particle data of the wrong length");
        let mut out = Vec::with_capacity(solver_data.len());
        for &k in &self.solver {
            out.extend_from_slice(&solver_data[stride * k..stride * (k + 1)]);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hilbert_index_is_a_bijection_with_unit_steps_on_a_small_grid() {
        // on the whole 2¹⁶ grid the curve visits cells at unit steps; check the first 4096
        // indices (a 64 × 64 block, which the curve fills before leaving it)
        let mut seen = std::collections::HashMap::new();
        for x in 0..64u32 {
            for y in 0..64u32 {
                assert!(seen.insert(hilbert_index(x, y), (x, y)).is_none());
            }
        }
        for d in 0..4096u64 {
            let (x, y) = seen[&d];
            if let Some(&(x2, y2)) = seen.get(&(d + 1)) {
                assert_eq!(x.abs_diff(x2) + y.abs_diff(y2), 1, "step {d}");
            }
        }
        assert_eq!((0..4096u64).filter(|d| seen.contains_key(d)).count(), 4096);
    }

    /// `n` pseudo-random positions in `lattice` (a fixed linear congruential sequence).
    fn scattered(n: usize, lattice: &Lattice) -> Vec<[f64; 2]> {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n).map(|_| lattice.cartesian([next(), next()])).collect()
    }

    #[test]
    fn the_order_is_a_bijection_and_its_two_directions_are_inverse() {
        let lattice = Lattice::new([40.0, 0.0], [7.0, 31.0]).unwrap();
        let pos = scattered(2000, &lattice);
        let order = ParticleOrder::hilbert(&pos, &lattice);
        assert_eq!(order.len(), 2000);
        assert!(!order.is_identity());
        let mut seen = vec![false; 2000];
        for k in 0..2000 {
            let i = order.caller_index(k);
            assert!(!seen[i]);
            seen[i] = true;
            assert_eq!(order.solver_index(i), k);
        }
        let data: Vec<f64> = (0..3 * 2000).map(|v| v as f64).collect();
        let there = order.to_solver(&data, 3);
        assert_eq!(there[3 * 5..3 * 6], data[3 * order.caller_index(5)..3 * order.caller_index(5) + 3]);
        assert_eq!(order.to_caller(&there, 3), data);
        assert!(ParticleOrder::identity(7).is_identity());
    }

    #[test]
    #[should_panic(expected = "not a permutation")]
    fn a_repeated_index_is_refused() {
        let _ = ParticleOrder::from_caller_indices(vec![0, 2, 2]);
    }

    #[test]
    fn the_order_does_not_depend_on_the_stored_image() {
        let lattice = Lattice::new([40.0, 0.0], [7.0, 31.0]).unwrap();
        let pos = scattered(500, &lattice);
        let shifted: Vec<[f64; 2]> = pos
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let n = lattice.vector(i as i64 % 3 - 1, 2 - i as i64 % 5);
                [p[0] + n[0], p[1] + n[1]]
            })
            .collect();
        assert_eq!(ParticleOrder::hilbert(&pos, &lattice), ParticleOrder::hilbert(&shifted, &lattice));
    }

    #[test]
    fn neighbours_along_the_order_are_neighbours_in_space() {
        // 10⁴ points in a 100 × 100 cell (spacing ~1): consecutive points of the Hilbert order are
        // about one spacing apart (the curve visits every cell of a grid at unit steps); in the
        // caller's (random) order they are a third of the cell apart on average
        let lattice = Lattice::square(100.0).unwrap();
        let pos = scattered(10_000, &lattice);
        let order = ParticleOrder::hilbert(&pos, &lattice);
        let mean_step = |seq: &[[f64; 2]]| {
            seq.windows(2)
                .map(|w| {
                    let d = lattice.minimum_image([w[1][0] - w[0][0], w[1][1] - w[0][1]]);
                    (d[0] * d[0] + d[1] * d[1]).sqrt()
                })
                .sum::<f64>()
                / (seq.len() - 1) as f64
        };
        let random = mean_step(&pos);
        let sorted = mean_step(&order.to_solver(&pos, 1));
        assert!(random > 30.0, "random order: mean step {random}");
        assert!(sorted < 1.5, "Hilbert order: mean step {sorted}");
        // and a window of 100 consecutive indices stays within a patch of a few spacings
        let sp = order.to_solver(&pos, 1);
        let worst = sp
            .chunks(100)
            .map(|c| {
                c.iter()
                    .map(|p| {
                        let d = lattice.minimum_image([p[0] - c[0][0], p[1] - c[0][1]]);
                        (d[0] * d[0] + d[1] * d[1]).sqrt()
                    })
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        assert!(worst < 30.0, "a run of 100 consecutive particles spans {worst}");
    }
}
