//! The periodic cell as a torus in fractional coordinates, and a cell list over those
//! coordinates (Allen & Tildesley 1987, §5.3.2).
//!
//! [`Torus`] holds the reduced basis `B = [b1 b2]` of a lattice, `B⁻¹`, and the widths of the
//! cell (the distances between opposite sides, `A/|b2|` and `A/|b1|`, `A` the area).
//! [`CellList`] bins points given by fractional coordinates `s ∈ [0, 1)²` into `m₁ × m₂` cells
//! at least the search radius `r_c` across, so two points within `r_c` of each other (in any
//! periodic image) are at most `reach` cells apart along each axis; when the torus is thinner
//! than `r_c` the reach exceeds the number of cells and every image within `r_c` is visited,
//! each with its own integer image shift `k ∈ Z²`. The lists are linked (`head`/`next`), so
//! points can be added one at a time (random sequential addition) as well as all at once.

use crate::lattice::Lattice;
use crate::vec2::norm;

/// The reduced basis of a periodic cell, with its inverse (lengths in the caller's unit).
#[derive(Clone, Copy, Debug)]
pub struct Torus {
    b1: [f64; 2],
    b2: [f64; 2],
    /// rows of B⁻¹
    inv: [[f64; 2]; 2],
    /// distances between opposite sides of the cell: A/|b2| (across the b1 direction), A/|b1|
    widths: [f64; 2],
}

impl Torus {
    /// The torus of `lattice`, in its Gauss–Lagrange reduced basis.
    pub fn new(lattice: &Lattice) -> Self {
        let (b1, b2) = lattice.reduced().basis();
        let det = b1[0] * b2[1] - b1[1] * b2[0];
        let inv = [[b2[1] / det, -b2[0] / det], [-b1[1] / det, b1[0] / det]];
        let area = det.abs();
        let widths = [area / norm(b2), area / norm(b1)];
        Self { b1, b2, inv, widths }
    }

    /// Cell area `A = |det B|`.
    pub fn area(&self) -> f64 {
        (self.b1[0] * self.b2[1] - self.b1[1] * self.b2[0]).abs()
    }

    /// An upper bound on the size of the cell, `|b1| + |b2|`.
    pub fn diameter(&self) -> f64 {
        norm(self.b1) + norm(self.b2)
    }

    /// The widths of the cell across `b1` and across `b2` (`A/|b2|`, `A/|b1|`).
    pub fn widths(&self) -> [f64; 2] {
        self.widths
    }

    /// Cartesian position `B s` of fractional coordinates `s`.
    pub fn cart(&self, s: [f64; 2]) -> [f64; 2] {
        [self.b1[0] * s[0] + self.b2[0] * s[1], self.b1[1] * s[0] + self.b2[1] * s[1]]
    }

    /// Fractional coordinates `B⁻¹ x` of `x`, wrapped into `[0, 1)²`.
    pub fn frac_wrapped(&self, x: [f64; 2]) -> [f64; 2] {
        let s = [self.inv[0][0] * x[0] + self.inv[0][1] * x[1], self.inv[1][0] * x[0] + self.inv[1][1] * x[1]];
        [wrap01(s[0]), wrap01(s[1])]
    }
}

/// `s − ⌊s⌋`, and 0 where a slightly negative `s` would round to exactly 1.
fn wrap01(s: f64) -> f64 {
    let w = s - s.floor();
    if w >= 1.0 {
        0.0
    } else {
        w
    }
}

const NONE: usize = usize::MAX;

/// The order in which [`CellList::build`] inserts the points, and so the order in which a cell's
/// members are visited (a linked list visits the point inserted last first).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Insertion {
    /// Points `0, 1, …, n − 1`: each cell is visited in decreasing index.
    Forward,
    /// Points `n − 1, …, 0`: each cell is visited in increasing index.
    Reverse,
}

/// A cell list over fractional coordinates `[0, 1)²` built for a search radius `rc`: points
/// closer than `rc` (in any image, when periodic) are at most `reach` cells apart along each axis.
/// Cells are numbered row-major, `c₁·m₂ + c₂`.
#[derive(Clone, Debug)]
pub struct CellList {
    dims: [usize; 2],
    reach: [i64; 2],
    periodic: bool,
    head: Vec<usize>,
    next: Vec<usize>,
}

impl CellList {
    /// An empty list for a cell of the given `widths` (the distances between its opposite sides,
    /// [`Torus::widths`], or the sides of a bounding box) and search radius `rc`, sized for about
    /// `n_expected` points. Cells are at least `rc` across (a hair more, against rounding at the
    /// cell boundaries), and not many more than the points (at most `4n + 64`, for dilute
    /// systems). `periodic`: neighbour cells wrap around (with an image shift); otherwise cells
    /// beyond the edges do not exist.
    pub fn new(widths: [f64; 2], rc: f64, n_expected: usize, periodic: bool) -> Self {
        let mut dims = [0usize; 2];
        for (d, w) in dims.iter_mut().zip(widths) {
            *d = ((w / (rc * (1.0 + 1e-9))).floor() as usize).clamp(1, 1 << 15);
        }
        let cap = 4 * n_expected + 64;
        if dims[0] * dims[1] > cap {
            let f = ((dims[0] * dims[1]) as f64 / cap as f64).sqrt();
            for d in dims.iter_mut() {
                *d = ((*d as f64 / f).floor() as usize).max(1);
            }
        }
        let mut reach = [1i64; 2];
        for k in 0..2 {
            let cell = widths[k] / dims[k] as f64;
            reach[k] = ((rc / cell) * (1.0 + 1e-9)).ceil().max(1.0) as i64;
            if !periodic {
                reach[k] = reach[k].min(dims[k] as i64);
            }
        }
        Self { dims, reach, periodic, head: vec![NONE; dims[0] * dims[1]], next: Vec::with_capacity(n_expected) }
    }

    /// A list of all points `frac` (fractional coordinates in `[0, 1]²`), inserted in the given
    /// order; see [`CellList::new`] for the other arguments.
    pub fn build(widths: [f64; 2], frac: &[[f64; 2]], rc: f64, periodic: bool, order: Insertion) -> Self {
        let mut g = Self::new(widths, rc, frac.len(), periodic);
        g.next = vec![NONE; frac.len()];
        match order {
            Insertion::Forward => frac.iter().enumerate().for_each(|(j, &s)| g.insert(j, s)),
            Insertion::Reverse => frac.iter().enumerate().rev().for_each(|(j, &s)| g.insert(j, s)),
        }
        g
    }

    /// The cell `[c₁, c₂]` holding fractional coordinates `s` (`s = 1` counts as the last cell).
    pub fn coords(&self, s: [f64; 2]) -> [i64; 2] {
        [
            ((s[0] * self.dims[0] as f64) as i64).min(self.dims[0] as i64 - 1),
            ((s[1] * self.dims[1] as f64) as i64).min(self.dims[1] as i64 - 1),
        ]
    }

    /// Number of cells `m₁ m₂`.
    pub fn cells(&self) -> usize {
        self.head.len()
    }

    /// Adds point `j` at fractional coordinates `s` (each index at most once).
    pub fn insert(&mut self, j: usize, s: [f64; 2]) {
        if j >= self.next.len() {
            self.next.resize(j + 1, NONE);
        }
        let c = self.coords(s);
        let cell = c[0] as usize * self.dims[1] + c[1] as usize;
        self.next[j] = self.head[cell];
        self.head[cell] = j;
    }

    /// The points of cell `cell`, the one inserted last first.
    pub fn members(&self, cell: usize) -> impl Iterator<Item = usize> + '_ {
        let mut j = self.head[cell];
        std::iter::from_fn(move || {
            (j != NONE).then(|| {
                let out = j;
                j = self.next[j];
                out
            })
        })
    }

    /// The stored points `frac` reordered cell by cell (row-major), a cheap space-filling order
    /// that keeps neighbours close in memory.
    pub fn spatial_order(&self, frac: &[[f64; 2]]) -> Vec<[f64; 2]> {
        (0..self.cells()).flat_map(|c| self.members(c)).map(|j| frac[j]).collect()
    }

    /// Calls `f(cell, k)` for every cell within reach of the cell of `s`, with its image shift
    /// `k ∈ Z²` (as in [`CellList::for_each_candidate`], in the same order: row-major in the
    /// offsets; a cell is visited once per image when the torus is thinner than the reach).
    /// For callers that keep the members in their own, packed order.
    pub fn for_each_neighbour_cell(&self, s: [f64; 2], mut f: impl FnMut(usize, [i64; 2])) {
        self.visit_cells(s, |cell, k| {
            f(cell, k);
            false
        });
    }

    /// The cells within reach of the cell of `s` with their image shifts, in the order of
    /// [`CellList::for_each_neighbour_cell`]; stops early, returning true, when `f` does.
    #[inline]
    fn visit_cells(&self, s: [f64; 2], mut f: impl FnMut(usize, [i64; 2]) -> bool) -> bool {
        let c = self.coords(s);
        let (n0, n1) = (self.dims[0] as i64, self.dims[1] as i64);
        for d0 in -self.reach[0]..=self.reach[0] {
            let raw0 = c[0] + d0;
            if !self.periodic && !(0..n0).contains(&raw0) {
                continue;
            }
            let (w0, k0) = (raw0.rem_euclid(n0), raw0.div_euclid(n0));
            for d1 in -self.reach[1]..=self.reach[1] {
                let raw1 = c[1] + d1;
                if !self.periodic && !(0..n1).contains(&raw1) {
                    continue;
                }
                let (w1, k1) = (raw1.rem_euclid(n1), raw1.div_euclid(n1));
                if f((w0 * n1 + w1) as usize, [k0, k1]) {
                    return true;
                }
            }
        }
        false
    }

    /// Calls `f(j, k)` for every stored point `j` in the cells within reach of the cell of `s`,
    /// with the image shift `k ∈ Z²` of the neighbour cell (its image of `j` is at `s_j + k`;
    /// always `[0, 0]` when not periodic). Neighbour cells in row-major order of their offsets,
    /// members as in [`CellList::members`]. Every point within `rc` of `s` (every image of it) is
    /// among the candidates; no distance is tested. Stops early, returning true, when `f` does.
    pub fn for_each_candidate(&self, s: [f64; 2], mut f: impl FnMut(usize, [i64; 2]) -> bool) -> bool {
        self.visit_cells(s, |cell, k| {
            let mut j = self.head[cell];
            while j != NONE {
                if f(j, k) {
                    return true;
                }
                j = self.next[j];
            }
            false
        })
    }

    /// Calls `f(j, d, k)` for every stored point `j` and image shift `k` with
    /// `d = B(s_j + k − s)`, `|d| < rc` (`frac` the stored fractional coordinates, `torus` their
    /// cell). Stops early, returning true, when `f` returns true.
    pub fn visit(
        &self,
        torus: &Torus,
        frac: &[[f64; 2]],
        s: [f64; 2],
        rc: f64,
        mut f: impl FnMut(usize, [f64; 2], [i64; 2]) -> bool,
    ) -> bool {
        let rc2 = rc * rc;
        self.for_each_candidate(s, |j, k| {
            let sj = frac[j];
            let d = torus.cart([sj[0] + k[0] as f64 - s[0], sj[1] + k[1] as f64 - s[1]]);
            d[0] * d[0] + d[1] * d[1] < rc2 && f(j, d, k)
        })
    }
}
