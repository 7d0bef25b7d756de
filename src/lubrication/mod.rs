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
//! 3.4e-4 at 6a; it falls like r⁻⁶ (tests/lubrication_matrix.rs, docs/validation.md).
//!
//! # Storage
//!
//! Symmetric block-CSR of 6×6 blocks ([`LubricationMatrix`]): the upper triangle with a
//! diagonal block for every particle, each block as its rigid–rigid 3×3 corner and the rest,
//! and an index of the transposed positions for the lower triangle (products row by row, no
//! atomics); [`LubricationMatrix::to_sparse`] converts to `faer::sparse::SparseColMat` for the
//! sparse-Cholesky / saddle-point solvers.
//!
//! # Construction cost
//!
//! Pair search by cell list ([`search`]), the pair blocks by the pair-frame route
//! ([`pair::pair_frame`]: one table look-up and one rotation per pair) in parallel, then every
//! block row of the upper triangle written in parallel from the pairs it takes part in. At N = 10⁴, area fraction
//! 0.4, cutoff 4a (27 600 pairs) ≈ 11 ms on 2 threads, ~1 800 instructions a pair (the direct
//! pair route with a sorted assembly, [`LubricationMatrix::new_direct`], ≈ 0.3 s); N = 10⁵
//! ≈ 0.11 s, bound by memory (the 115 MB of blocks; docs/performance.md "Scaling"). Over a sequence of configurations the pair search is skipped while a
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

pub(crate) fn overlap_error(o: &Overlap) -> SolveError {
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

/// A 3×3 sub-block of a 6×6 block: rows and columns either the rigid slots `(F_x, F_y, T_z)` ×
/// `(U_x, U_y, Ω_z)` or the strain slots of [`crate::sector`].
pub type Corner = [[f64; 3]; 3];

/// The upper triangle of the rigid–rigid corners of a block-CSR matrix: row starts (`N + 1`),
/// the column particle `j ≥ i` of every stored block `(i, j)` (the diagonal block first in each
/// row), and the 3×3 corners ([`LubricationMatrix::rigid_upper`]).
pub type RigidUpper<'a> = (&'a [usize], &'a [usize], &'a [Corner]);

/// The three 3×3 sub-blocks of a 6×6 block besides its rigid–rigid corner, in the order
/// `[rs, sr, ss]` (row slots × column slots; `r` rigid, `s` strain).
type OuterCorners = [Corner; 3];

/// A 6×6 block as its rigid–rigid corner and the other three corners.
fn split_block(b: &Block) -> (Corner, OuterCorners) {
    let mut rr = [[0.0; 3]; 3];
    let mut outer = [[[0.0; 3]; 3]; 3];
    for q in 0..3 {
        for r in 0..3 {
            rr[q][r] = b[q][r];
            outer[0][q][r] = b[q][3 + r];
            outer[1][q][r] = b[3 + q][r];
            outer[2][q][r] = b[3 + q][3 + r];
        }
    }
    (rr, outer)
}

/// The 6×6 block of a rigid–rigid corner and the other three ([`split_block`] inverted).
fn join_block(rr: &Corner, outer: &OuterCorners) -> Block {
    let mut b = [[0.0; DOF]; DOF];
    for q in 0..3 {
        for r in 0..3 {
            b[q][r] = rr[q][r];
            b[q][3 + r] = outer[0][q][r];
            b[3 + q][r] = outer[1][q][r];
            b[3 + q][3 + r] = outer[2][q][r];
        }
    }
    b
}

fn transposed(b: &Block) -> Block {
    let mut t = [[0.0; DOF]; DOF];
    for q in 0..DOF {
        for r in 0..DOF {
            t[q][r] = b[r][q];
        }
    }
    t
}

/// The sparse near-field resistance `R_nf` of a monolayer (`6N × 6N`, reduced units
/// `a = μ = 1`, ordering of [`crate::sector`]), symmetric, of which one triangle is stored.
///
/// `R_nf = Σ_{pairs r < cutoff} (R2B − R2B∞)` scattered into the blocks `(i,i), (i,j), (j,i),
/// (j,j)` of each pair (each periodic image of a pair separately; a sphere near its own image
/// adds all four 6×6 blocks of that pair to its diagonal block). Durlofsky, Brady & Bossis 1987;
/// pair matrices in [`pair`].
///
/// # Storage
///
/// The upper triangle in block-CSR: block row `i` holds its diagonal block `(i, i)`, then the
/// blocks `(i, j)`, `j > i`, by `j`. Each 6×6 block is kept as its rigid–rigid 3×3 corner
/// `R_rr` (an array of its own, read alone by [`LubricationMatrix::mul_rigid`] and the Schur
/// block of the force-form solver) and the other three corners. The lower triangle is an index
/// of its transposed positions: for block row `i`, the blocks `(k, i)`, `k < i`, by `k` — the
/// particle `k` and the place of block `(k, i)` in the store. Products read the matrix row by
/// row through both (each output row written by one task: no atomics, and the same sums in the
/// same order at any number of threads). 304 bytes a pair of particles (one 288-byte block, its
/// column and the two `u32` of the lower index) and 312 a particle (its diagonal block and three
/// indices): 417 bytes a pair image in a random monolayer at area fraction 0.4 with the 4a
/// cut-off (425 with `usize` lower indices), against 702 with both triangles stored.
#[derive(Clone, Debug)]
pub struct LubricationMatrix {
    n: usize,
    /// Upper triangle: start of block row `i` (its diagonal block) in `col`, `rigid`, `outer`.
    row_ptr: Vec<usize>,
    col: Vec<usize>,
    rigid: Vec<Corner>,
    outer: Vec<OuterCorners>,
    /// Lower triangle: row `i`'s blocks `(k, i)`, `k < i`, at `lower_ptr[i]..lower_ptr[i + 1]`
    /// of `lower_col` (`k`) and `lower_slot` (place of block `(k, i)` in the store), as `u32`
    /// (half the bytes of `usize`, read by every product: [`LowerIndex`]).
    lower_ptr: Vec<usize>,
    lower_col: Vec<LowerIndex>,
    lower_slot: Vec<LowerIndex>,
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
    /// original assembly (one entry per pair block, sorted and merged sequentially; the blocks
    /// `(i, j)`, `j ≥ i`, are kept).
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
        // scatter into (row, col, block) entries of the upper triangle, then merge duplicates
        let mut entries: Vec<(usize, usize, Block)> = Vec::with_capacity(3 * pairs.len() + n);
        for i in 0..n {
            entries.push((i, i, [[0.0; DOF]; DOF]));
        }
        for (p, m) in pairs.iter().zip(&mats) {
            for (a, ia) in [(0, p.i), (1, p.j)] {
                for (b, ib) in [(0, p.i), (1, p.j)] {
                    if ia > ib {
                        continue; // a lower-triangle block (the transpose of the one kept)
                    }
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
        // the lower triangle's index: blocks (k, i), k < i, by k
        let mut lower_ptr = vec![0usize; n + 1];
        for i in 0..n {
            for &j in &col[row_ptr[i]..row_ptr[i + 1]] {
                if j > i {
                    lower_ptr[j + 1] += 1;
                }
            }
        }
        for i in 0..n {
            lower_ptr[i + 1] += lower_ptr[i];
        }
        let mut lower_col = vec![0; lower_ptr[n]];
        let mut lower_slot = vec![0; lower_ptr[n]];
        let mut fill = lower_ptr.clone();
        for i in 0..n {
            for k in row_ptr[i]..row_ptr[i + 1] {
                let j = col[k];
                if j > i {
                    lower_col[fill[j]] = lower_index(i);
                    lower_slot[fill[j]] = lower_index(k);
                    fill[j] += 1;
                }
            }
        }
        let (rigid, outer): (Vec<Corner>, Vec<OuterCorners>) = blocks.iter().map(split_block).unzip();
        Ok(Self { n, row_ptr, col, rigid, outer, lower_ptr, lower_col, lower_slot, pairs: pairs.len() })
    }

    /// Block-CSR of the upper triangle from the pair list (sorted by `(i, j)`, as
    /// [`near_pairs`] returns it) and the rotated blocks (1,1), (1,2) of each pair: blocks (2,2)
    /// by [`parity_conjugate`]. Every pair's blocks are evaluated once and written straight into
    /// the store, in two parallel passes over the block rows (no sort, no merge):
    ///
    /// 1. row `i`, for each group of images of a pair `(i, j)`, `j > i`: `Σ B¹²` into block
    ///    `(i, j)`, and `Σ B¹¹` parked (in the order of the lower-triangle index, until pass 2);
    /// 2. row `i`: its diagonal block `P (Σ_{k<i} B¹¹_{ki}) P + Σ_{j>i} B¹¹_{ij}` from the
    ///    parked sums, plus the four blocks of every image of itself (evaluated here: no other
    ///    row needs them).
    ///
    /// The sums are those of an assembly storing both triangles, in the same order: the blocks
    /// are the same to the bit. The parked sums (288 bytes a pair
    /// image) are the largest transient, freed before returning.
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
        // row i: [diagonal] [blocks (i, j), j > i, by j]
        let mut row_ptr = vec![0usize; n + 1];
        for i in 0..n {
            row_ptr[i + 1] = row_ptr[i] + 1 + (up_ptr[i + 1] - up_ptr[i]) - own[i];
        }
        // the place in the store of the block (i, j) of group g, i < j
        let upper_slot = |g: usize| {
            let i = key(g).0;
            row_ptr[i] + 1 + (g - up_ptr[i]) - own[i]
        };
        let total = row_ptr[n];
        let mut col = vec![0usize; total];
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
                cols[0] = i;
                let mut k = 1;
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
        // the lower triangle's index (kept) and the parked Σ B¹¹ of each group (transient)
        let lower_col: Vec<LowerIndex> = low.par_iter().with_min_len(4096).map(|&g| lower_index(key(g).0)).collect();
        let lower_slot: Vec<LowerIndex> =
            low.par_iter().with_min_len(4096).map(|&g| lower_index(upper_slot(g))).collect();
        drop(low);
        let mut rigid: Vec<Corner> = vec![[[0.0; 3]; 3]; total];
        let mut outer: Vec<OuterCorners> = vec![[[[0.0; 3]; 3]; 3]; total];
        let mut parked: Vec<Block> = vec![zero; low_ptr[n]];
        advise_huge_pages(&mut rigid);
        advise_huge_pages(&mut outer);
        advise_huge_pages(&mut parked);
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
        let rigid_out = Shared(rigid.as_mut_ptr(), total);
        let outer_out = Shared(outer.as_mut_ptr(), total);
        let park = Shared(parked.as_mut_ptr(), low_ptr[n]);
        let write_block = |k: usize, b: &Block| {
            let (rr, rest) = split_block(b);
            // SAFETY: slot k of the store is written by the one task that owns its block (the
            // invariant stated where this is called), and read by no task of the pass.
            unsafe {
                rigid_out.write(k, rr);
                outer_out.write(k, rest);
            }
        };
        // pass 1: the groups (i, j), j > i, of row i
        (0..n).into_par_iter().with_min_len(64).for_each(|i| {
            let mut k = row_ptr[i] + 1;
            for g in up_ptr[i]..up_ptr[i + 1] {
                let j = key(g).1;
                if j == i {
                    continue;
                }
                // the first image's blocks start the sums (`0 + b` is `b`: the same values)
                let (mut s11, mut s12) = blocks_of(&pairs[gs[g]]);
                for p in &pairs[gs[g] + 1..gs[g + 1]] {
                    let (b11, b12) = blocks_of(p);
                    add(&mut s12, &b12);
                    add(&mut s11, &b11);
                }
                // block (i, j) (slot k of row i) and the parked sum of group g (slot
                // low_slot[g] of row j's list) belong to group g alone, and every group is
                // handled by one task.
                write_block(k, &s12);
                // SAFETY: as just said.
                unsafe { park.write(low_ptr[j] + low_slot[g], s11) };
                k += 1;
            }
        });
        // pass 2: the diagonal blocks
        (0..n).into_par_iter().with_min_len(64).for_each(|i| {
            let mut as_second = zero;
            for t in low_ptr[i]..low_ptr[i + 1] {
                // SAFETY: pass 2 writes diagonal slots of the store only, and reads parked sums.
                add(&mut as_second, unsafe { park.get(t) });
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
                    // SAFETY: as above (parked since pass 1)
                    add(&mut diag, unsafe { park.get(low_ptr[j] + low_slot[g]) });
                }
            }
            // the diagonal slot of row i is written by this task alone and read by none
            write_block(row_ptr[i], &diag);
        });
        drop(parked);
        Self { n, row_ptr, col, rigid, outer, lower_ptr: low_ptr, lower_col, lower_slot, pairs: pairs.len() }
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

    /// Number of non-zero 6×6 blocks of the matrix, both triangles (one diagonal block per
    /// particle; two blocks for every pair of particles within the cut-off).
    pub fn block_count(&self) -> usize {
        self.col.len() + self.lower_col.len()
    }

    /// Number of 6×6 blocks held in the store: the upper triangle with the diagonal.
    pub fn stored_block_count(&self) -> usize {
        self.col.len()
    }

    /// Bytes the matrix holds (its store and its indices).
    pub fn stored_bytes(&self) -> usize {
        use std::mem::size_of;
        size_of::<usize>() * (self.row_ptr.len() + self.col.len())
            + (size_of::<Corner>() + size_of::<OuterCorners>()) * self.rigid.len()
            + size_of::<usize>() * self.lower_ptr.len()
            + size_of::<LowerIndex>() * (self.lower_col.len() + self.lower_slot.len())
    }

    /// The 6×6 block at place `k` of the store.
    fn stored_block(&self, k: usize) -> Block {
        join_block(&self.rigid[k], &self.outer[k])
    }

    /// The blocks of block-row `i` as `(column particle, block)`, by column: the blocks
    /// `(i, k)`, `k < i` (transposes of stored ones), the diagonal block, the blocks `(i, j)`,
    /// `j > i`.
    pub fn row(&self, i: usize) -> impl Iterator<Item = (usize, Block)> + '_ {
        let lower = self.lower_ptr[i]..self.lower_ptr[i + 1];
        let upper = self.row_ptr[i]..self.row_ptr[i + 1];
        let lower = self.lower_col[lower.clone()]
            .iter()
            .zip(&self.lower_slot[lower])
            .map(|(&k, &slot)| (k as usize, transposed(&self.stored_block(slot as usize))));
        lower.chain(upper.map(|k| (self.col[k], self.stored_block(k))))
    }

    /// The stored upper triangle of the rigid–rigid corner `R_rr` (the `(F_x, F_y, T_z)` ×
    /// `(U_x, U_y, Ω_z)` 3×3 corner of every block) in block-CSR: row starts (`N + 1`), the
    /// particle `j ≥ i` of every stored block `(i, j)` (the diagonal block first in each row),
    /// and the 3×3 corners. The blocks `(j, i)` are their transposes.
    pub fn rigid_upper(&self) -> RigidUpper<'_> {
        (&self.row_ptr, &self.col, &self.rigid)
    }

    /// `y = R_nf x` (`x`, `y` of length `6N`), parallel over block rows; each row's sum in
    /// the order of [`Self::row`].
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), DOF * self.n, "R_nf · x: x has the wrong length");
        assert_eq!(y.len(), DOF * self.n, "R_nf · x: y has the wrong length");
        y.par_chunks_mut(DOF).enumerate().with_min_len(256).for_each(|(i, yi)| {
            let mut acc = [0.0; DOF];
            for t in self.lower_ptr[i]..self.lower_ptr[i + 1] {
                // block (i, k) = (block (k, i))ᵀ
                let c = self.lower_col[t] as usize;
                let xb = &x[DOF * c..DOF * c + DOF];
                let b = self.stored_block(self.lower_slot[t] as usize);
                for q in 0..DOF {
                    let mut s = 0.0;
                    for r in 0..DOF {
                        s += b[r][q] * xb[r];
                    }
                    acc[q] += s;
                }
            }
            for k in self.row_ptr[i]..self.row_ptr[i + 1] {
                let c = self.col[k];
                let xb = &x[DOF * c..DOF * c + DOF];
                let b = self.stored_block(k);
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

    /// `y = R_rr x` on the rigid slots (`x`, `y` of length `3N`, per particle
    /// `(U_x, U_y, Ω_z)` in, `(F_x, F_y, T_z)` out), parallel over block rows, each row's sum
    /// in the order of [`Self::row`]; reads the rigid corners alone.
    pub fn mul_rigid(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), 3 * self.n, "R_rr · x: x has the wrong length");
        assert_eq!(y.len(), 3 * self.n, "R_rr · x: y has the wrong length");
        y.par_chunks_mut(3).enumerate().with_min_len(512).for_each(|(i, yi)| {
            let mut acc = [0.0; 3];
            for t in self.lower_ptr[i]..self.lower_ptr[i + 1] {
                let c = self.lower_col[t] as usize;
                let b = &self.rigid[self.lower_slot[t] as usize];
                for q in 0..3 {
                    acc[q] += b[0][q] * x[3 * c] + b[1][q] * x[3 * c + 1] + b[2][q] * x[3 * c + 2];
                }
            }
            for k in self.row_ptr[i]..self.row_ptr[i + 1] {
                let c = self.col[k];
                let b = &self.rigid[k];
                for q in 0..3 {
                    acc[q] += b[q][0] * x[3 * c] + b[q][1] * x[3 * c + 1] + b[q][2] * x[3 * c + 2];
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

    /// The matrix as `faer::sparse::SparseColMat` (`6N × 6N`, all 36 entries of every block,
    /// both triangles; reduced units).
    pub fn to_sparse(&self) -> SparseColMat<usize, f64> {
        let mut trip = Vec::with_capacity(DOF * DOF * self.block_count());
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

/// The index type of the lower triangle's index of a [`LubricationMatrix`] (particles and places
/// in the store): `u32`, so at most 2³² − 1 particles and stored blocks (a store of 1.2 TB).
type LowerIndex = u32;

/// `v` as a [`LowerIndex`]; panics past its range (see there).
fn lower_index(v: usize) -> LowerIndex {
    LowerIndex::try_from(v).expect("a near-field matrix of fewer than 2³² particles and stored blocks")
}

/// A buffer under assembly, shared by the tasks of one pass of [`LubricationMatrix::assemble`],
/// each of which writes slots no other task of that pass reads or writes (the invariant stated
/// at every use).
struct Shared<T>(*mut T, usize);

// SAFETY: the pointer is only dereferenced within `assemble`, under the invariant above.
unsafe impl<T: Send> Sync for Shared<T> {}
unsafe impl<T: Send> Send for Shared<T> {}

impl<T> Shared<T> {
    /// Writes slot `k`. Safety: no other task of the pass reads or writes slot `k`.
    unsafe fn write(&self, k: usize, b: T) {
        assert!(k < self.1);
        unsafe { self.0.add(k).write(b) }
    }

    /// Reads slot `k`. Safety: no task of the pass writes slot `k`.
    unsafe fn get(&self, k: usize) -> &T {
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
