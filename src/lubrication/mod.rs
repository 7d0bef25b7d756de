//! Near-field lubrication: the sparse matrix `R_nf = Σ_pairs (R2B − R2B∞)` of Stokesian Dynamics
//! (Durlofsky, Brady & Bossis 1987; theory.md §5) for a monolayer, in the reduced 6-unknown even
//! sector, and the dense SD solver with lubrication.
//!
//! # Physics
//!
//! The SD grand resistance is `R = (M∞)⁻¹ + R_nf`. `M∞` (the far-field mobility, RPY + Faxén,
//! [`crate::farfield`]) captures the many-body far field but misses the lubrication singularities
//! of near-touching pairs. For every pair closer than a cutoff, `R_nf` adds the exact two-sphere
//! resistance `R2B` (Jeffrey & Onishi 1984, JFM 139; Jeffrey 1992, Phys. Fluids A 4; computed in
//! [`crate::twobody`]) minus the two-sphere far-field resistance `R2B∞` — the inverse of the
//! 12×12 far-field mobility of that pair alone, built from exactly the blocks of `M∞` — so that
//! what `(M∞)⁻¹` already counts is not counted twice. For two spheres alone `R = R2B` exactly.
//!
//! # Conventions and units
//!
//! Units `a = μ = 1` (positions in radii); per particle the generalised forces
//! `(F_x, F_y, T_z, s1, s2, s3)` exerted on the fluid and the generalised velocities
//! `(U_x − u∞, U_y − u∞, Ω_z − Ω∞, e1, e2, e3)` with the strain slot `e = E_particle − E∞ = −E∞`
//! ([`crate::sector`], [`crate::farfield`]). Pair matrices: [`pair`].
//!
//! # Near contact and overlaps
//!
//! Below a minimum gap `ξ_min` ([`LubricationParameters::min_gap`], default
//! [`DEFAULT_MIN_GAP`] = 1e-6 a) the scalar functions are held at their value at `ξ_min`.
//! Overlapping pairs (`r < 2a`) are an error naming the pair ([`OverlapPolicy::Error`], the
//! default); a dynamics code may instead ask for [`OverlapPolicy::HoldAtMinGap`], which treats an
//! overlapping pair as a pair at gap `ξ_min` along the same direction, and count them with
//! [`overlapping_pairs`].
//!
//! # Cutoff
//!
//! Pairs at centre distance `≥ cutoff` (default 4a) are left out. The relative size of what is
//! dropped, `‖D^{-1/2} R_nf D^{-1/2}‖_F` at the cutoff (`D` = isolated-sphere diagonal), is
//! [`pair::cutoff_truncation_error`]: 6.4e-3 at 4a (largest scaled entry 2.3e-3), 1.2e-3 at 5a,
//! 3.4e-4 at 6a; it falls like r⁻⁶ (tests/lubrication.rs, docs/validation.md).
//!
//! # Storage
//!
//! Block-CSR of 6×6 blocks ([`LubricationMatrix`]), symmetric (both `(i, j)` and `(j, i)`
//! stored, a diagonal block for every particle); [`LubricationMatrix::to_sparse`] converts to
//! `faer::sparse::SparseColMat` for the sparse-Cholesky / saddle-point solvers.
//!
//! # Construction cost
//!
//! Pair search by cell list ([`search`]), the pair blocks by the pair-frame route
//! ([`pair::pair_frame`]: one table look-up and one rotation per pair) in parallel, then every
//! block row gathered in parallel from the pairs it takes part in. At N = 10⁴, area fraction
//! 0.4, cutoff 4a (27 600 pairs) ≈ 20 ms on 2 threads (the direct pair route with a sorted
//! assembly, [`LubricationMatrix::new_direct`], ≈ 0.3 s); N = 10⁵ ≈ 0.37 s, bound by memory
//! (the 190 MB of blocks). Over a sequence of configurations the pair search is skipped while a
//! list of the pairs within `cutoff + skin` still holds them all ([`NearPairList`]).

pub mod pair;
pub mod search;
pub mod skin;

use crate::error::{InputError, SolveError};
use crate::sector::DOF;
use crate::system::Domain;
use crate::system::Suspension;
pub use crate::twobody::DEFAULT_MIN_GAP;
use faer::sparse::{SparseColMat, Triplet};
use faer::Mat;
use pair::{near_field_pair_exact, pair_frame, parity_conjugate, PairMatrix};
use rayon::prelude::*;
pub use search::{near_pairs, NearPair};
pub use skin::{NearPairList, DEFAULT_NEAR_SKIN};

/// A 6×6 block (target particle row, source particle column).
pub type Block = [[f64; DOF]; DOF];

/// Default lubrication cutoff: centre distance 4a.
pub const DEFAULT_CUTOFF: f64 = 4.0;

/// Largest lubrication cutoff accepted: centre distance 20a. The near-field correction dropped
/// at a cutoff falls like r⁻⁶ (6.4e-3 at 4a, so below 1e-6 beyond 20a), while the cost — pairs
/// and periodic images a pair, each a 6×6 block — grows like cutoff².
pub const MAX_CUTOFF: f64 = 20.0;

/// What to do with overlapping pairs (`r < 2a`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum OverlapPolicy {
    /// Refuse: building the matrix fails with an error naming the first overlapping pair.
    #[default]
    Error,
    /// Treat an overlapping pair as a pair at gap `min_gap` in the same direction (both `R2B`
    /// and `R2B∞` evaluated at `r = 2 + min_gap`). For dynamics codes, which should count such
    /// pairs ([`overlapping_pairs`]) and report them.
    HoldAtMinGap,
}

/// Parameters of the near-field matrix (lengths in units of the sphere radius `a`), validated
/// once by [`LubricationParameters::new`] (the only way to make other than the default ones).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LubricationParameters {
    cutoff: f64,
    min_gap: f64,
    overlap: OverlapPolicy,
}

impl Default for LubricationParameters {
    /// Cutoff [`DEFAULT_CUTOFF`] = 4a, minimum gap [`DEFAULT_MIN_GAP`] = 1e-6 a, overlaps refused.
    fn default() -> Self {
        Self { cutoff: DEFAULT_CUTOFF, min_gap: DEFAULT_MIN_GAP, overlap: OverlapPolicy::Error }
    }
}

impl LubricationParameters {
    /// Parameters with the given cutoff and minimum gap (units of `a`) and overlaps refused.
    /// `cutoff` (scene key `lubrication_cutoff`): pairs with centre distance `r < cutoff` get the
    /// near-field correction; must exceed contact (2). `min_gap`: the resistance functions are
    /// held at their value at gap `ξ_min = (r − 2a)/a` below it; positive and below `cutoff − 2`.
    pub fn new(cutoff: f64, min_gap: f64) -> Result<Self, InputError> {
        if !(cutoff.is_finite() && cutoff > 2.0 && cutoff <= MAX_CUTOFF) {
            return Err(InputError::new(
                "lubrication_cutoff",
                format!(
                    "is a centre distance in sphere radii and must lie in (2, {MAX_CUTOFF}] (above 2: contact; at most \
                     {MAX_CUTOFF}: beyond it the near field left out is below 1e-6, while pairs and images grow like \
                     cutoff²), got {cutoff}"
                ),
            ));
        }
        if !(min_gap.is_finite() && min_gap > 0.0 && min_gap < cutoff - 2.0) {
            return Err(InputError::new(
                "min_gap",
                format!("must be a positive gap (radii) below lubrication_cutoff − 2, got {min_gap}"),
            ));
        }
        Ok(Self { cutoff, min_gap, overlap: OverlapPolicy::Error })
    }

    /// Same parameters with another overlap policy.
    pub fn with_overlap(mut self, overlap: OverlapPolicy) -> Self {
        self.overlap = overlap;
        self
    }

    /// Centre distance (radii) below which pairs get the near-field correction.
    pub fn cutoff(&self) -> f64 {
        self.cutoff
    }

    /// Gap (radii) below which the resistance functions are held constant.
    pub fn min_gap(&self) -> f64 {
        self.min_gap
    }

    /// What happens to overlapping pairs.
    pub fn overlap(&self) -> OverlapPolicy {
        self.overlap
    }
}

/// One overlapping pair: particles `i < j` (or `i == j`, a sphere and its own periodic image),
/// and their centre distance `r < 2a` (units of the positions given).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Overlap {
    /// First particle.
    pub i: usize,
    /// Second particle.
    pub j: usize,
    /// Centre distance (of the image involved).
    pub distance: f64,
}

/// All overlapping pairs (centre distance `< 2 radius`, every periodic image), by cell list.
/// `positions`, `domain` and `radius` in one length unit (physical, or radii with `radius = 1`).
pub fn overlapping_pairs(positions: &[[f64; 2]], domain: &Domain, radius: f64) -> Vec<Overlap> {
    near_pairs(positions, domain, 2.0 * radius)
        .into_iter()
        .map(|p| Overlap { i: p.i, j: p.j, distance: p.distance() })
        .collect()
}

fn overlap_error(o: &Overlap) -> SolveError {
    let what = if o.i == o.j {
        format!("positions[{}] and its own periodic image", o.i)
    } else {
        format!("positions[{}] and [{}]", o.i, o.j)
    };
    SolveError::Input(InputError::new(
        what,
        format!(
            "overlap: centre distance {} radii < 2; the lubrication matrix is undefined for overlapping spheres",
            o.distance
        ),
    ))
}

/// The sparse near-field resistance `R_nf` of a monolayer (`6N × 6N`, reduced units
/// `a = μ = 1`, ordering of [`crate::sector`]), stored as symmetric block-CSR of 6×6 blocks.
///
/// `R_nf = Σ_{pairs r < cutoff} (R2B − R2B∞)` scattered into the blocks `(i,i), (i,j), (j,i),
/// (j,j)` of each pair (each periodic image of a pair separately; a sphere near its own image
/// adds all four 6×6 blocks of that pair to its diagonal block). Durlofsky, Brady & Bossis 1987;
/// pair matrices in [`pair`].
#[derive(Clone, Debug)]
pub struct LubricationMatrix {
    n: usize,
    row_ptr: Vec<usize>,
    col: Vec<usize>,
    blocks: Vec<Block>,
    pairs: usize,
}

impl LubricationMatrix {
    /// Builds `R_nf` for particles at `positions` (units of `a`) in `domain` (lattice in units of
    /// `a`). Fails on invalid parameters and, with [`OverlapPolicy::Error`], on the first
    /// overlapping pair (named in the error).
    pub fn new(positions: &[[f64; 2]], domain: &Domain, params: &LubricationParameters) -> Result<Self, SolveError> {
        let pairs = near_pairs(positions, domain, params.cutoff);
        Self::from_pairs(positions.len(), &pairs, params)
    }

    /// Builds `R_nf` for `n` particles from their pair images closer than the cutoff (as
    /// [`near_pairs`] gives them: sorted by `(i, j)`; e.g. from a [`NearPairList`] kept within
    /// a skin), units of `a`. Fails, with [`OverlapPolicy::Error`], on the first overlapping
    /// pair (named in the error).
    pub fn from_pairs(n: usize, pairs: &[NearPair], params: &LubricationParameters) -> Result<Self, SolveError> {
        if params.overlap == OverlapPolicy::Error {
            if let Some(p) = pairs.iter().find(|p| p.distance() < 2.0) {
                return Err(overlap_error(&Overlap { i: p.i, j: p.j, distance: p.distance() }));
            }
        }
        let min_gap = params.min_gap;
        Ok(Self::assemble(n, pairs, |p| pair_frame(p.x, min_gap).rotated()))
    }

    /// Reference construction (slow; for tests and timing comparisons): the same matrix as
    /// [`LubricationMatrix::new`] with every pair matrix by the direct route
    /// ([`pair::near_field_pair_exact`]: tensor forms and a 12×12 inversion per pair) and the
    /// original assembly (one entry per pair block, sorted and merged sequentially).
    pub fn new_direct(
        positions: &[[f64; 2]],
        domain: &Domain,
        params: &LubricationParameters,
    ) -> Result<Self, SolveError> {
        let n = positions.len();
        let pairs = near_pairs(positions, domain, params.cutoff);
        if params.overlap == OverlapPolicy::Error {
            if let Some(p) = pairs.iter().find(|p| p.distance() < 2.0) {
                return Err(overlap_error(&Overlap { i: p.i, j: p.j, distance: p.distance() }));
            }
        }
        let mats: Vec<PairMatrix> = pairs.par_iter().map(|p| near_field_pair_exact(p.x, params.min_gap)).collect();
        // scatter into (row, col, block) entries, then merge duplicates
        let mut entries: Vec<(usize, usize, Block)> = Vec::with_capacity(4 * pairs.len() + n);
        for i in 0..n {
            entries.push((i, i, [[0.0; DOF]; DOF]));
        }
        for (p, m) in pairs.iter().zip(&mats) {
            for (a, ia) in [(0, p.i), (1, p.j)] {
                for (b, ib) in [(0, p.i), (1, p.j)] {
                    let mut blk = [[0.0; DOF]; DOF];
                    for (q, row) in blk.iter_mut().enumerate() {
                        for (r, v) in row.iter_mut().enumerate() {
                            *v = m[DOF * a + q][DOF * b + r];
                        }
                    }
                    entries.push((ia, ib, blk));
                }
            }
        }
        entries.sort_by_key(|e| (e.0, e.1));
        let mut row_ptr = vec![0usize; n + 1];
        let mut col = Vec::with_capacity(entries.len());
        let mut blocks: Vec<Block> = Vec::with_capacity(entries.len());
        let mut last: Option<(usize, usize)> = None;
        for (r, c, blk) in entries {
            if last == Some((r, c)) {
                let b = blocks.last_mut().expect("a block exists");
                for q in 0..DOF {
                    for s in 0..DOF {
                        b[q][s] += blk[q][s];
                    }
                }
            } else {
                col.push(c);
                blocks.push(blk);
                row_ptr[r + 1] += 1;
                last = Some((r, c));
            }
        }
        for i in 0..n {
            row_ptr[i + 1] += row_ptr[i];
        }
        Ok(Self { n, row_ptr, col, blocks, pairs: pairs.len() })
    }

    /// Block-CSR from the pair list (sorted by `(i, j)`, as [`near_pairs`] returns it) and the
    /// rotated blocks (1,1), (1,2) of each pair: blocks (2,2) by [`parity_conjugate`], (2,1) by
    /// transposition. Every pair's blocks are evaluated once and written straight into the
    /// matrix, in three parallel passes over the block rows (no sort, no merge, and no list of
    /// pair blocks beside the matrix — that list, 576 bytes a pair, was the largest transient
    /// of the near field):
    ///
    /// 1. row `i`, for each group of images of a pair `(i, j)`, `j > i`: `Σ B¹²` into block
    ///    `(i, j)` and `Σ B¹¹` into block `(j, i)` (of row `j`, which holds it until pass 2);
    /// 2. row `i`: its diagonal block `P (Σ_{k<i} B¹¹_{ki}) P + Σ_{j>i} B¹¹_{ij}` from the
    ///    blocks `(i, k)` of its own row and `(j, i)` of the rows after it, plus the four blocks
    ///    of every image of itself (evaluated here: no other row needs them);
    /// 3. row `j`: block `(j, i)`, `i < j`, becomes `(Σ B¹²_{ij})ᵀ` from block `(i, j)`.
    ///
    /// The sums are in the order of the earlier single-pass gather (images of a group, then
    /// groups by particle), so the matrix is the same to the bit when no pair has more than one
    /// image within the cut-off (any cell at least twice the cut-off across), and equal in
    /// round-off otherwise.
    fn assemble<F>(n: usize, pairs: &[NearPair], blocks_of: F) -> Self
    where
        F: Fn(&NearPair) -> (Block, Block) + Sync + Send,
    {
        let zero: Block = [[0.0; DOF]; DOF];
        // groups of consecutive pairs with the same (i, j): pairs[gs[g]..gs[g + 1]]
        let mut gs: Vec<usize> = Vec::with_capacity(pairs.len() + 1);
        for (k, p) in pairs.iter().enumerate() {
            if k == 0 || (pairs[k - 1].i, pairs[k - 1].j) != (p.i, p.j) {
                gs.push(k);
            }
        }
        let ng = gs.len();
        gs.push(pairs.len());
        let key = |g: usize| (pairs[gs[g]].i, pairs[gs[g]].j);
        // groups with first particle i: up_ptr[i]..up_ptr[i + 1] (contiguous, by j; a group
        // (i, i) first); groups with second particle i > first: low[low_ptr[i]..low_ptr[i + 1]]
        // (by first particle), and low_slot[g] the place of group g in that list
        let mut up_ptr = vec![0usize; n + 1];
        let mut low_ptr = vec![0usize; n + 1];
        let mut own = vec![0usize; n];
        for g in 0..ng {
            let (i, j) = key(g);
            up_ptr[i + 1] += 1;
            if i < j {
                low_ptr[j + 1] += 1;
            } else {
                own[i] += 1;
            }
        }
        for i in 0..n {
            up_ptr[i + 1] += up_ptr[i];
            low_ptr[i + 1] += low_ptr[i];
        }
        let mut low = vec![0usize; low_ptr[n]];
        let mut low_slot = vec![usize::MAX; ng];
        let mut fill = low_ptr.clone();
        for g in 0..ng {
            let (i, j) = key(g);
            if i < j {
                low[fill[j]] = g;
                low_slot[g] = fill[j] - low_ptr[j];
                fill[j] += 1;
            }
        }
        drop(fill);
        // row i: [blocks (i, k), k < i, by k] [diagonal] [blocks (i, j), j > i, by j]
        let mut row_ptr = vec![0usize; n + 1];
        for i in 0..n {
            row_ptr[i + 1] = row_ptr[i] + (low_ptr[i + 1] - low_ptr[i]) + 1 + (up_ptr[i + 1] - up_ptr[i]) - own[i];
        }
        let diag_slot = |i: usize| row_ptr[i] + (low_ptr[i + 1] - low_ptr[i]);
        let total = row_ptr[n];
        let mut col = vec![0usize; total];
        let mut blocks: Vec<Block> = vec![zero; total];
        advise_huge_pages(&mut blocks);
        {
            // column indices, row by row (each row its own slice)
            let mut rows: Vec<&mut [usize]> = Vec::with_capacity(n);
            let mut rest = &mut col[..];
            for i in 0..n {
                let (c, r) = std::mem::take(&mut rest).split_at_mut(row_ptr[i + 1] - row_ptr[i]);
                rows.push(c);
                rest = r;
            }
            rows.into_par_iter().enumerate().with_min_len(256).for_each(|(i, cols)| {
                let mut k = 0;
                for &g in &low[low_ptr[i]..low_ptr[i + 1]] {
                    cols[k] = key(g).0;
                    k += 1;
                }
                cols[k] = i;
                k += 1;
                for g in up_ptr[i]..up_ptr[i + 1] {
                    let j = key(g).1;
                    if j != i {
                        cols[k] = j;
                        k += 1;
                    }
                }
                debug_assert_eq!(k, cols.len());
            });
        }
        let add = |acc: &mut Block, b: &Block| {
            for q in 0..DOF {
                for r in 0..DOF {
                    acc[q][r] += b[q][r];
                }
            }
        };
        let add_t = |acc: &mut Block, b: &Block| {
            for q in 0..DOF {
                for r in 0..DOF {
                    acc[q][r] += b[r][q];
                }
            }
        };
        let out = SharedBlocks(blocks.as_mut_ptr(), total);
        // pass 1: the groups (i, j), j > i, of row i
        (0..n).into_par_iter().with_min_len(64).for_each(|i| {
            let mut k = diag_slot(i) + 1;
            for g in up_ptr[i]..up_ptr[i + 1] {
                let j = key(g).1;
                if j == i {
                    continue;
                }
                let (mut s11, mut s12) = (zero, zero);
                for p in &pairs[gs[g]..gs[g + 1]] {
                    let (b11, b12) = blocks_of(p);
                    add(&mut s12, &b12);
                    add(&mut s11, &b11);
                }
                // SAFETY: block (i, j) (slot k of row i) and block (j, i) (slot low_slot[g] of
                // row j) belong to group g alone, and every group is handled by one task.
                unsafe {
                    out.write(k, s12);
                    out.write(row_ptr[j] + low_slot[g], s11);
                }
                k += 1;
            }
        });
        // pass 2: the diagonal blocks
        (0..n).into_par_iter().with_min_len(64).for_each(|i| {
            let mut as_second = zero;
            for t in 0..low_ptr[i + 1] - low_ptr[i] {
                // SAFETY: pass 2 writes diagonal slots only, and reads off-diagonal ones.
                add(&mut as_second, unsafe { out.get(row_ptr[i] + t) });
            }
            let mut diag = parity_conjugate(&as_second);
            for g in up_ptr[i]..up_ptr[i + 1] {
                let j = key(g).1;
                if j == i {
                    // a sphere and its own images: all four blocks on the diagonal
                    for p in &pairs[gs[g]..gs[g + 1]] {
                        let (b11, b12) = blocks_of(p);
                        add(&mut diag, &b11);
                        add(&mut diag, &b12);
                        add_t(&mut diag, &b12);
                        add(&mut diag, &parity_conjugate(&b11));
                    }
                } else {
                    // SAFETY: as above (block (j, i) holds Σ B¹¹ of group g since pass 1)
                    add(&mut diag, unsafe { out.get(row_ptr[j] + low_slot[g]) });
                }
            }
            // SAFETY: the diagonal slot of row i is written by this task alone and read by none.
            unsafe { out.write(diag_slot(i), diag) };
        });
        // pass 3: blocks (j, i), i < j, are the transposes of (i, j)
        (0..n).into_par_iter().with_min_len(64).for_each(|j| {
            for (t, &g) in low[low_ptr[j]..low_ptr[j + 1]].iter().enumerate() {
                let i = key(g).0;
                // the place of group g among the blocks (i, ·) after the diagonal of row i
                let kk = diag_slot(i) + 1 + (g - up_ptr[i]) - own[i];
                let mut b = zero;
                // SAFETY: pass 3 reads blocks (i, j), i < j, and writes blocks (j, i) only.
                add_t(&mut b, unsafe { out.get(kk) });
                unsafe { out.write(row_ptr[j] + t, b) };
            }
        });
        Self { n, row_ptr, col, blocks, pairs: pairs.len() }
    }

    /// Builds `R_nf` for a suspension (physical positions and lattice scaled by its radius; the
    /// matrix is in reduced units `a = μ = 1`, as the dense solver expects).
    pub fn from_suspension(s: &Suspension, params: &LubricationParameters) -> Result<Self, SolveError> {
        let a = s.radius();
        let pos: Vec<[f64; 2]> = s.positions().iter().map(|p| [p[0] / a, p[1] / a]).collect();
        let domain = match s.domain() {
            Domain::Unbounded => Domain::Unbounded,
            Domain::Periodic(l) => Domain::Periodic(l.scaled(1.0 / a)),
        };
        Self::new(&pos, &domain, params)
    }

    /// Number of particles `N` (the matrix is `6N × 6N`).
    pub fn particles(&self) -> usize {
        self.n
    }

    /// Number of interacting pairs (periodic images counted separately).
    pub fn pair_count(&self) -> usize {
        self.pairs
    }

    /// Number of stored 6×6 blocks (including one diagonal block per particle).
    pub fn block_count(&self) -> usize {
        self.blocks.len()
    }

    /// The stored blocks of block-row `i` as `(column particle, block)`.
    pub fn row(&self, i: usize) -> impl Iterator<Item = (usize, &Block)> {
        let r = self.row_ptr[i]..self.row_ptr[i + 1];
        self.col[r.clone()].iter().copied().zip(&self.blocks[r])
    }

    /// `y = R_nf x` (`x`, `y` of length `6N`), parallel over block rows.
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), DOF * self.n, "R_nf · x: x has the wrong length");
        assert_eq!(y.len(), DOF * self.n, "R_nf · x: y has the wrong length");
        y.par_chunks_mut(DOF).enumerate().with_min_len(256).for_each(|(i, yi)| {
            let mut acc = [0.0; DOF];
            for k in self.row_ptr[i]..self.row_ptr[i + 1] {
                let c = self.col[k];
                let xb = &x[DOF * c..DOF * c + DOF];
                let b = &self.blocks[k];
                for q in 0..DOF {
                    let mut s = 0.0;
                    for r in 0..DOF {
                        s += b[q][r] * xb[r];
                    }
                    acc[q] += s;
                }
            }
            yi.copy_from_slice(&acc);
        });
    }

    /// The dense `6N × 6N` matrix (reduced units).
    pub fn to_dense(&self) -> Mat<f64> {
        let mut m = Mat::<f64>::zeros(DOF * self.n, DOF * self.n);
        for i in 0..self.n {
            for (j, b) in self.row(i) {
                for q in 0..DOF {
                    for r in 0..DOF {
                        m[(DOF * i + q, DOF * j + r)] = b[q][r];
                    }
                }
            }
        }
        m
    }

    /// The matrix as `faer::sparse::SparseColMat` (`6N × 6N`, all 36 entries of every stored
    /// block, both triangles; reduced units).
    pub fn to_sparse(&self) -> SparseColMat<usize, f64> {
        let mut trip = Vec::with_capacity(DOF * DOF * self.blocks.len());
        for i in 0..self.n {
            for (j, b) in self.row(i) {
                for (q, row) in b.iter().enumerate() {
                    for (r, &v) in row.iter().enumerate() {
                        trip.push(Triplet::new(DOF * i + q, DOF * j + r, v));
                    }
                }
            }
        }
        SparseColMat::try_new_from_triplets(DOF * self.n, DOF * self.n, &trip)
            .expect("block-CSR indices are in range and unique")
    }
}

/// The blocks of a matrix under assembly, shared by the tasks of one pass of
/// [`LubricationMatrix::assemble`], each of which writes slots no other task of that pass reads
/// or writes (the invariant stated at every use).
struct SharedBlocks(*mut Block, usize);

// SAFETY: the pointer is only dereferenced within `assemble`, under the invariant above.
unsafe impl Sync for SharedBlocks {}
unsafe impl Send for SharedBlocks {}

impl SharedBlocks {
    /// Writes slot `k`. Safety: no other task of the pass reads or writes slot `k`.
    unsafe fn write(&self, k: usize, b: Block) {
        assert!(k < self.1);
        unsafe { self.0.add(k).write(b) }
    }

    /// Reads slot `k`. Safety: no task of the pass writes slot `k`.
    unsafe fn get(&self, k: usize) -> &Block {
        assert!(k < self.1);
        unsafe { &*self.0.add(k) }
    }
}

/// Asks Linux to back a large, freshly allocated (untouched) buffer with transparent huge pages
/// (`madvise(MADV_HUGEPAGE)`; this machine's kernel gives them only on request). The block
/// store is written once, right after its allocation, in parallel: with 4 KiB pages its first
/// touch costs one page fault per 14 blocks (measured: the largest single cost of the assembly
/// at N = 10⁵ on a loaded machine); with 2 MiB pages one per 7 000. Nothing changes but the
/// page size; other systems, or a refusal, leave the buffer as it is.
fn advise_huge_pages<T>(v: &mut [T]) {
    #[cfg(target_os = "linux")]
    {
        const PAGE: usize = 4096;
        let bytes = std::mem::size_of_val(v);
        if bytes >= 4 << 20 {
            let start = v.as_mut_ptr() as usize;
            let (lo, hi) = ((start + PAGE - 1) & !(PAGE - 1), (start + bytes) & !(PAGE - 1));
            // SAFETY: advice on whole pages inside the buffer `v` owns; it moves no data.
            unsafe {
                libc::madvise(lo as *mut libc::c_void, hi - lo, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = v;
}
