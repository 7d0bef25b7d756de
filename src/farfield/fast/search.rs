//! The pair search of the real-space far field: the shared cell list on the fractional
//! coordinates of the reduced basis, its points packed cell by cell, and the candidate pair
//! images within the cut-off (the AVX2 distance test is in `super::avx2`).

use super::*;

/// The cell list of one pair search: the shared cell list ([`crate::geometry::CellList`]) on
/// the positions' fractional coordinates in the reduced basis (wrapped into the cell), and the
/// points packed cell by cell (members by increasing index, as the list visits them) with their
/// coordinates and cell offsets, so a search reads each neighbour cell as one contiguous run.
pub(super) struct PairSearch {
    /// `start[c]..start[c + 1]`: the packed points of cell `c`.
    pub(super) start: Vec<usize>,
    /// Packed: particle index, wrapped fractional coordinates (the two coordinates in separate
    /// arrays, so the distance test reads four members to a register), cell offset.
    pub(super) index: Vec<u32>,
    pub(super) frac0: Vec<f64>,
    pub(super) frac1: Vec<f64>,
    pub(super) offset: Vec<[i64; 2]>,
    pub(super) cells: CellList,
    pub(super) red: Lattice,
    pub(super) r2: f64,
    /// The distance test runs four points to an AVX2 register (the CPU has AVX2; tests clear it
    /// to compare with the plain form).
    pub(super) simd: bool,
}

impl PairSearch {
    pub(super) fn new(positions: &[[f64; 2]], lattice: &Lattice, radius: f64) -> Self {
        let red = lattice.reduced();
        let split: Vec<([f64; 2], [i64; 2])> = positions
            .iter()
            .map(|&x| {
                let s = red.fractional(x);
                let o = [s[0].floor(), s[1].floor()];
                ([s[0] - o[0], s[1] - o[1]], [o[0] as i64, o[1] as i64])
            })
            .collect();
        let wrapped: Vec<[f64; 2]> = split.iter().map(|f| f.0).collect();
        let cells = CellList::build(Torus::new(lattice).widths(), &wrapped, radius, true, Insertion::Reverse);
        let n = positions.len();
        let (mut start, mut index) = (Vec::with_capacity(cells.cells() + 1), Vec::with_capacity(n));
        start.push(0);
        for c in 0..cells.cells() {
            index.extend(cells.members(c).map(|j| u32::try_from(j).expect("more particles than u32 indices")));
            start.push(index.len());
        }
        let frac0 = index.iter().map(|&j| split[j as usize].0[0]).collect();
        let frac1 = index.iter().map(|&j| split[j as usize].0[1]).collect();
        let offset = index.iter().map(|&j| split[j as usize].1).collect();
        #[cfg(target_arch = "x86_64")]
        let simd = crate::cpu::has_avx2();
        #[cfg(not(target_arch = "x86_64"))]
        let simd = false;
        Self { start, index, frac0, frac1, offset, cells, red, r2: radius * radius, simd }
    }

    /// Number of cells.
    pub(super) fn cell_count(&self) -> usize {
        self.start.len() - 1
    }

    /// Number of points in the cells `range`.
    pub(super) fn members_in(&self, range: std::ops::Range<usize>) -> usize {
        self.start[range.end] - self.start[range.start]
    }

    /// Calls `visit` with every pair image `(a, b, n)` within the radius whose `a` is in cell
    /// `c` (members by increasing index), each unordered image pair once over all cells (`a < b`,
    /// or `a = b` with `n` in a half plane). The neighbours of a cell are in increasing index, so
    /// those below `a` are skipped by a binary search (and `b = a`, which can only come first,
    /// by the half-plane test); the distance test runs over the rest of the cell's members four at
    /// a time ([`Self::within`]).
    pub(super) fn visit_cell(&self, c: usize, mut visit: impl FnMut(Candidate)) {
        for ia in self.start[c]..self.start[c + 1] {
            let (a, sa, oa) = (self.index[ia], [self.frac0[ia], self.frac1[ia]], self.offset[ia]);
            self.cells.for_each_neighbour_cell(sa, |cell, q| {
                let run = self.start[cell]..self.start[cell + 1];
                let mut first = run.start + self.index[run.clone()].partition_point(|&b| b < a);
                if first < run.end && self.index[first] == a && !(q[0] > 0 || (q[0] == 0 && q[1] > 0)) {
                    first += 1;
                }
                self.within(first..run.end, sa, [q[0] as f64, q[1] as f64], &mut |i| {
                    let ob = self.offset[i];
                    let n = [ob[0] - oa[0] - q[0], ob[1] - oa[1] - q[1]]
                        .map(|v| i32::try_from(v).expect("image index beyond i32: positions far outside the cell"));
                    visit(Candidate { a, b: self.index[i], n });
                });
            });
        }
    }

    /// Calls `hit(i)`, in increasing `i`, for every packed point `i` in `range` whose image
    /// `x = B(s_a − s_i − q)` lies within the radius (`|x|² < r²`, the operations in this order).
    /// With AVX2 (chosen at run time, `simd`) four points are tested to a register; the same operations
    /// in the same order (no fused multiply-adds), so both forms find the same pairs, bit for bit
    /// (test `pair_search_paths_agree`).
    #[inline]
    pub(super) fn within(&self, range: std::ops::Range<usize>, sa: [f64; 2], q: [f64; 2], hit: &mut impl FnMut(usize)) {
        #[cfg(target_arch = "x86_64")]
        {
            if self.simd {
                // SAFETY: `simd` is set only when the CPU has AVX2 (`PairSearch::new`).
                unsafe { self.within_avx2(range, sa, q, hit) };
                return;
            }
        }
        self.within_generic(range, sa, q, hit);
    }

    /// The plain form of [`Self::within`] (also its tail of fewer than four points).
    #[inline(always)]
    pub(super) fn within_generic(
        &self,
        range: std::ops::Range<usize>,
        sa: [f64; 2],
        q: [f64; 2],
        hit: &mut impl FnMut(usize),
    ) {
        let (b1, b2) = self.red.basis();
        for i in range {
            let d = [sa[0] - self.frac0[i] - q[0], sa[1] - self.frac1[i] - q[1]];
            let x = [b1[0] * d[0] + b2[0] * d[1], b1[1] * d[0] + b2[1] * d[1]];
            if x[0] * x[0] + x[1] * x[1] < self.r2 {
                hit(i);
            }
        }
    }
}

/// All pair images `(a, b, n)` with `|x_a − x_b + n| < radius`, each unordered image pair once
/// (`a < b`, or `a = b` with `n` in a half plane), by the shared cell list
/// ([`crate::geometry::CellList`]) in the fractional coordinates of the reduced basis. Ordered
/// cell by cell (in the order of the cells, members by increasing index), so consecutive pairs
/// share their neighbourhoods and the real-space apply touches a narrow strip of `x` and `y` at a
/// time.
pub(super) fn candidate_pairs(positions: &[[f64; 2]], lattice: &Lattice, radius: f64) -> Vec<Candidate> {
    let search = PairSearch::new(positions, lattice, radius);
    (0..search.cell_count())
        .into_par_iter()
        .flat_map_iter(|c| {
            let mut out = Vec::new();
            search.visit_cell(c, |cand| out.push(cand));
            out.into_iter()
        })
        .collect()
}
