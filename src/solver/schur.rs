//! The near-field Schur block `S = D_r⁻¹ + R_rr` shared by the saddle-point and force-form
//! preconditioners: `D_r` is the rigid self mobility (diagonal, reduced units), `R_rr` the
//! rigid–rigid part of the near-field resistance `R2B − R2B∞` (`3N × 3N`, symmetric positive
//! semi-definite), so `S` is symmetric positive definite.
//!
//! `S` is factorised by faer's sparse Cholesky (its lower-level interface, so that the ordering
//! and the factor's layout can be chosen: [`CholeskyOptions`]) with an approximate minimum
//! degree fill-reducing ordering (a monolayer's near-field graph is nearly planar, so the fill
//! is small); if assembly or factorisation fails, its 3×3 diagonal blocks are inverted instead
//! (block Jacobi) and [`SchurSolver`] says so.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::perm::PermRef;
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky, SymbolicCholeskyRaw,
    SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMat, SparseColMatRef, SymbolicSparseColMat, SymbolicSparseColMatRef, Triplet};
use faer::{Conj, MatMut, Side};
use std::sync::Arc;
use std::time::Instant;

/// Which preconditioner a near-field Krylov solve uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preconditioning {
    /// None (identity).
    None,
    /// `S` replaced by its 3×3 diagonal blocks.
    BlockJacobi,
    /// `S` by sparse Cholesky (falls back to block Jacobi on failure).
    SparseCholesky,
}

/// How the Schur block was applied.
#[derive(Clone, Debug, PartialEq)]
pub enum SchurSolver {
    /// No preconditioner.
    Identity,
    /// Sparse Cholesky of `S` (`nnz` stored entries of `S`, both triangles).
    SparseCholesky {
        /// Stored entries of `S`.
        nnz: usize,
    },
    /// 3×3 diagonal blocks of `S`; `fallback_reason` is set when sparse Cholesky was asked for
    /// and failed.
    BlockJacobi {
        /// Why the sparse Cholesky was not used, if it was requested.
        fallback_reason: Option<String>,
    },
}

enum Factor {
    Cholesky(CholeskyFactor),
    Split(SplitFactor),
    BlockJacobi(Vec<[[f64; 3]; 3]>),
}

/// `S⁻¹` of an `S` none of whose off-diagonal blocks touch some of the particles (most of them
/// in a monolayer: `S` keeps only the strongest couplings, ~0.26 a particle at c = 0.4): `S` is
/// then block-diagonal between those particles and the others, so its inverse is, exactly, the
/// inverses of their 3×3 diagonal blocks and the sparse Cholesky factor of `S` restricted to the
/// coupled particles — an ordering, a symbolic and a numeric factorisation, and triangular
/// solves on the coupled particles alone.
struct SplitFactor {
    /// The particles no off-diagonal block of the pattern touches, ascending.
    isolated: Arc<[usize]>,
    /// The inverses of their 3×3 diagonal blocks of `S`.
    isolated_inv: Vec<[[f64; 3]; 3]>,
    /// The other particles, ascending: the unknowns `3k + q` of the factor are `3 coupled[k] + q`.
    coupled: Arc<[usize]>,
    /// The sparse Cholesky factor of `S` on the coupled particles (`None` if there are none).
    factor: Option<CoupledFactor>,
}

/// The Cholesky factor of `S` on the coupled particles of a [`SplitFactor`]: as faer made it,
/// or (when its pattern is one of 3×3 blocks, as it is with the particle ordering and the
/// simplicial layout) copied into [`BlockLower`], which the solves then read instead.
enum CoupledFactor {
    Faer(CholeskyFactor),
    Blocks { lower: BlockLower, stats: FactorStats },
}

impl CoupledFactor {
    /// The block copy of `f` when its pattern allows one (`f` is then dropped), else `f`.
    fn new(f: CholeskyFactor, coupled: &[usize]) -> Self {
        match BlockLower::from_factor(&f, coupled) {
            Some(lower) => Self::Blocks { lower, stats: FactorStats { blocked: true, ..f.stats() } },
            None => Self::Faer(f),
        }
    }

    fn stats(&self) -> FactorStats {
        match self {
            Self::Faer(f) => f.stats(),
            Self::Blocks { stats, .. } => *stats,
        }
    }
}

/// A simplicial Cholesky factor `L` of `S` (on `m` particles, `3m` unknowns) whose pattern is
/// one of 3×3 blocks, stored by block columns in elimination order: the reciprocals of the
/// diagonal of `L` and its two sub-diagonal entries in each diagonal block, and the 3×3 blocks
/// below the diagonal with their block rows. The triangular solves then run block by block
/// (one 3×3 product per stored block, no per-entry row index), gathering the right-hand side
/// straight from the particles' slots in elimination order (faer's permutation and the
/// coupled particles' gather in one).
///
/// Why by hand: faer's sparse triangular solves are generic over scalars and read a row index
/// per entry (about 15 instructions an entry of `L` at N = 10⁴); no crate solves with a block
/// pattern. The operations are faer's own, in its order (forward: `x_j ← x_j · (1/l_jj)`, then
/// `x_i ← x_i − l_ij x_j` by column; backward: `x_j ← (x_j − Σ_i l_ij x_i) · (1/l_jj)`, the sum
/// from zero over the column's rows from the last), so the solution has the same bits as
/// `LltRef::solve_in_place_with_conj` on the same factor (unit test
/// `block_solve_has_the_bits_of_faers`).
struct BlockLower {
    /// The particle of each block column in elimination order (index into the `3N` slots / 3).
    order: Vec<u32>,
    /// Per block column `[1/l00, l10, l20, 1/l11, l21, 1/l22]` of its diagonal block.
    diag: Vec<[f64; 6]>,
    /// Start of each block column's sub-diagonal blocks in `rows` and `blocks` (`m + 1`).
    ptr: Vec<u32>,
    /// Block row (elimination order) of each sub-diagonal block, ascending within a column.
    rows: Vec<u32>,
    /// The sub-diagonal blocks, `b[q][s] = L(3i + q, 3k + s)` for block row `i`, column `k`.
    blocks: Vec<[[f64; 3]; 3]>,
}

impl BlockLower {
    /// The block copy of `f` (simplicial, the permutation keeping each particle's three
    /// unknowns consecutive, the pattern of `L` one of 3×3 blocks), the unknowns `3k + q` of
    /// `f` being `3 coupled[k] + q`; `None` if `f` is not of that form.
    fn from_factor(f: &CholeskyFactor, coupled: &[usize]) -> Option<Self> {
        let SymbolicCholeskyRaw::Simplicial(s) = f.symbolic.raw() else { return None };
        let n3 = s.nrows();
        let m = n3 / 3;
        if n3 % 3 != 0 || m != coupled.len() || coupled.iter().any(|&p| p > u32::MAX as usize / 3) {
            return None;
        }
        let order: Vec<u32> = match f.symbolic.perm() {
            Some(perm) => {
                let fwd = perm.arrays().0;
                let mut order = Vec::with_capacity(m);
                for k in 0..m {
                    let p = fwd[3 * k];
                    if p % 3 != 0 || fwd[3 * k + 1] != p + 1 || fwd[3 * k + 2] != p + 2 {
                        return None;
                    }
                    order.push(coupled[p / 3] as u32);
                }
                order
            }
            None => coupled.iter().map(|&p| p as u32).collect(),
        };
        let (cp, ri, v) = (s.col_ptr(), s.row_idx(), &f.values);
        let mut diag = Vec::with_capacity(m);
        let mut ptr = Vec::with_capacity(m + 1);
        let mut rows = Vec::new();
        let mut blocks = Vec::new();
        ptr.push(0u32);
        for k in 0..m {
            let c = [cp[3 * k], cp[3 * k + 1], cp[3 * k + 2]];
            let len = cp[3 * k + 1] - c[0];
            if len < 3 || (len - 3) % 3 != 0 || cp[3 * k + 2] - c[1] != len - 1 || cp[3 * k + 3] - c[2] != len - 2 {
                return None;
            }
            let nb = (len - 3) / 3;
            // the diagonal block's rows, then the same block rows below it in all three columns
            for (t, &cs) in c.iter().enumerate() {
                if (t..3).enumerate().any(|(o, q)| ri[cs + o] != 3 * k + q) {
                    return None;
                }
                let below = cs + 3 - t;
                for b in 0..nb {
                    let r = ri[c[0] + 3 + 3 * b];
                    if r % 3 != 0 || r <= 3 * k + 2 || (0..3).any(|q| ri[below + 3 * b + q] != r + q) {
                        return None;
                    }
                }
            }
            diag.push([1.0 / v[c[0]], v[c[0] + 1], v[c[0] + 2], 1.0 / v[c[1]], v[c[1] + 1], 1.0 / v[c[2]]]);
            for b in 0..nb {
                rows.push((ri[c[0] + 3 + 3 * b] / 3) as u32);
                let mut blk = [[0.0; 3]; 3];
                for (t, &cs) in c.iter().enumerate() {
                    for q in 0..3 {
                        blk[q][t] = v[cs + 3 - t + 3 * b + q];
                    }
                }
                blocks.push(blk);
            }
            if rows.len() > u32::MAX as usize {
                return None;
            }
            ptr.push(rows.len() as u32);
        }
        Some(Self { order, diag, ptr, rows, blocks })
    }

    /// `x ← S⁻¹ x` on the coupled particles' slots of `x` (`3N`), the others untouched.
    fn solve_in_place(&self, x: &mut [f64]) {
        let m = self.order.len();
        let mut w = Vec::with_capacity(3 * m);
        for &p in &self.order {
            let p = 3 * p as usize;
            w.extend_from_slice(&x[p..p + 3]);
        }
        // L y = w, block column by block column
        for k in 0..m {
            let d = &self.diag[k];
            let y0 = w[3 * k] * d[0];
            let y1 = (w[3 * k + 1] - d[1] * y0) * d[3];
            let y2 = ((w[3 * k + 2] - d[2] * y0) - d[4] * y1) * d[5];
            w[3 * k..3 * k + 3].copy_from_slice(&[y0, y1, y2]);
            let span = self.ptr[k] as usize..self.ptr[k + 1] as usize;
            for (b, &i) in self.blocks[span.clone()].iter().zip(&self.rows[span]) {
                let wi = &mut w[3 * i as usize..3 * i as usize + 3];
                for q in 0..3 {
                    wi[q] = ((wi[q] - b[q][0] * y0) - b[q][1] * y1) - b[q][2] * y2;
                }
            }
        }
        // Lᵀ x = y, backwards; each column's sum over its rows from the last
        for k in (0..m).rev() {
            let span = self.ptr[k] as usize..self.ptr[k + 1] as usize;
            let mut acc = [0.0f64; 3];
            for (b, &i) in self.blocks[span.clone()].iter().zip(&self.rows[span]).rev() {
                let wi = &w[3 * i as usize..3 * i as usize + 3];
                for t in 0..3 {
                    acc[t] = ((acc[t] + b[2][t] * wi[2]) + b[1][t] * wi[1]) + b[0][t] * wi[0];
                }
            }
            let d = &self.diag[k];
            let x2 = (w[3 * k + 2] - acc[2]) * d[5];
            let x1 = (w[3 * k + 1] - (acc[1] + d[4] * x2)) * d[3];
            let x0 = (w[3 * k] - ((acc[0] + d[2] * x2) + d[1] * x1)) * d[0];
            w[3 * k..3 * k + 3].copy_from_slice(&[x0, x1, x2]);
        }
        for (k, &p) in self.order.iter().enumerate() {
            let p = 3 * p as usize;
            x[p..p + 3].copy_from_slice(&w[3 * k..3 * k + 3]);
        }
    }
}

impl SplitFactor {
    fn solve_in_place(&self, x: &mut [f64]) {
        for (b, &p) in self.isolated_inv.iter().zip(self.isolated.iter()) {
            let r = [x[3 * p], x[3 * p + 1], x[3 * p + 2]];
            for i in 0..3 {
                x[3 * p + i] = b[i][0] * r[0] + b[i][1] * r[1] + b[i][2] * r[2];
            }
        }
        match &self.factor {
            Some(CoupledFactor::Blocks { lower, .. }) => lower.solve_in_place(x),
            Some(CoupledFactor::Faer(f)) => {
                let mut y: Vec<f64> =
                    self.coupled.iter().flat_map(|&p| [x[3 * p], x[3 * p + 1], x[3 * p + 2]]).collect();
                f.solve_in_place(&mut y);
                for (k, &p) in self.coupled.iter().enumerate() {
                    x[3 * p..3 * p + 3].copy_from_slice(&y[3 * k..3 * k + 3]);
                }
            }
            None => {}
        }
    }

    /// The factor's sizes with the isolated particles' blocks counted as a factor of their own
    /// (6 entries of a 3×3 lower triangle each).
    fn stats(&self) -> FactorStats {
        let own = 6 * self.isolated.len();
        match &self.factor {
            Some(f) => {
                let s = f.stats();
                FactorStats {
                    l_entries: s.l_entries + own,
                    s_lower_entries: s.s_lower_entries + own,
                    isolated: self.isolated.len(),
                    ..s
                }
            }
            None => FactorStats {
                kind: "block-diagonal",
                l_entries: own,
                s_lower_entries: own,
                supernodes: None,
                isolated: self.isolated.len(),
                blocked: false,
            },
        }
    }
}

/// The storage layout of the sparse Cholesky factor (faer's two kinds).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FactorLayout {
    /// faer decides from the ratio of flops to entries of `L` (supernodal when it is above 40).
    Auto,
    /// Column by column (up-looking; sequential).
    Simplicial,
    /// Dense supernodes (blocks of columns with one pattern; dense kernels inside each, which
    /// faer runs in parallel with rayon where they are large enough).
    Supernodal,
}

/// How the sparse Cholesky factor of `S` is made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CholeskyOptions {
    /// `true`: the fill-reducing ordering is AMD on the graph of the `N` particles (each
    /// particle's three rigid unknowns kept consecutive); `false`: AMD on the `3N` unknowns.
    pub particle_ordering: bool,
    /// Layout of the factor.
    pub layout: FactorLayout,
}

impl Default for CholeskyOptions {
    /// AMD on the particles, simplicial. Measured at N = 10⁴ and 10⁵, c = 0.4 (`cargo bench
    /// --bench near_field`): `S` keeps 0.26 couplings a particle and its factor has no fill
    /// (nnz(L) = nnz of the lower triangle of `S`), so AMD on the `N` particles halves the
    /// symbolic factorisation against AMD on the `3N` unknowns (same `L`), and a supernodal
    /// layout (80 000 supernodes of ~4 columns at 10⁵) stores 1.6× the values and solves
    /// 1.5–4× slower.
    fn default() -> Self {
        Self { particle_ordering: true, layout: FactorLayout::Simplicial }
    }
}

/// Sizes of a sparse Cholesky factor of `S` (for reports and benches).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FactorStats {
    /// `"simplicial"` or `"supernodal"` (`"block-diagonal"` when `S` couples no particles).
    pub kind: &'static str,
    /// Values stored for `L` (its entries; for a supernodal factor, with the zeros of the
    /// dense supernode blocks; 6 for each particle that `S` couples to none).
    pub l_entries: usize,
    /// Stored entries of the lower triangle of `S` (with the diagonal).
    pub s_lower_entries: usize,
    /// Number of supernodes (supernodal factors only).
    pub supernodes: Option<usize>,
    /// Particles that `S` couples to none, solved by the inverses of their 3×3 blocks outside
    /// the sparse factor ([`NearFieldSchur::with_cache`]).
    pub isolated: usize,
    /// Whether the triangular solves run on 3×3 blocks of `L` (a simplicial factor with the
    /// particle ordering, copied out of faer's layout) instead of faer's entry by entry.
    pub blocked: bool,
}

/// A numeric sparse Cholesky factor `S = L Lᵀ` (faer, permuted by the symbolic ordering).
struct CholeskyFactor {
    symbolic: Arc<SymbolicCholesky<usize>>,
    values: Vec<f64>,
    s_lower_entries: usize,
}

impl CholeskyFactor {
    /// Numeric factorisation of `mat` (its lower triangle is read) on `symbolic`.
    fn new(
        symbolic: Arc<SymbolicCholesky<usize>>,
        mat: SparseColMatRef<'_, usize, f64>,
        s_lower_entries: usize,
    ) -> Result<Self, String> {
        let par = faer::get_global_parallelism();
        let mut values = Vec::new();
        values.try_reserve_exact(symbolic.len_val()).map_err(|e| format!("out of memory for L: {e}"))?;
        values.resize(symbolic.len_val(), 0.0);
        let mut mem = MemBuffer::try_new(symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()))
            .map_err(|e| format!("out of memory for the factorisation's workspace: {e:?}"))?;
        symbolic
            .factorize_numeric_llt(
                &mut values,
                mat,
                Side::Lower,
                LltRegularization::default(),
                par,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|e| format!("{e}"))?;
        Ok(Self { symbolic, values, s_lower_entries })
    }

    fn solve_in_place(&self, x: &mut [f64]) {
        let par = faer::get_global_parallelism();
        let mut mem = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(1, par));
        let n = x.len();
        LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(x, n, 1),
            par,
            MemStack::new(&mut mem),
        );
    }

    fn stats(&self) -> FactorStats {
        let (kind, supernodes) = match self.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(_) => ("simplicial", None),
            SymbolicCholeskyRaw::Supernodal(s) => ("supernodal", Some(s.n_supernodes())),
        };
        FactorStats {
            kind,
            l_entries: self.values.len(),
            s_lower_entries: self.s_lower_entries,
            supernodes,
            isolated: 0,
            blocked: false,
        }
    }
}

/// The symbolic Cholesky factorisation of the lower triangle `csc` of `S` (`3N`; `blocks`:
/// its lower block pattern by block columns, `(ptr, rows)`, for the particle ordering).
fn symbolic_cholesky(
    csc: SymbolicSparseColMatRef<'_, usize>,
    blocks: Option<(&[usize], &[usize])>,
    options: &CholeskyOptions,
) -> Result<SymbolicCholesky<usize>, String> {
    let params = CholeskySymbolicParams {
        supernodal_flop_ratio_threshold: match options.layout {
            FactorLayout::Auto => SupernodalThreshold::AUTO,
            FactorLayout::Simplicial => SupernodalThreshold::FORCE_SIMPLICIAL,
            FactorLayout::Supernodal => SupernodalThreshold::FORCE_SUPERNODAL,
        },
        ..Default::default()
    };
    let fail = |e| format!("symbolic Cholesky of S failed: {e:?}");
    match (options.particle_ordering, blocks) {
        (true, Some((ptr, rows))) => {
            let (fwd, inv) = particle_amd(ptr, rows).map_err(fail)?;
            let perm = PermRef::new_checked(&fwd, &inv, fwd.len());
            factorize_symbolic_cholesky(csc, Side::Lower, SymmetricOrdering::Custom(perm), params).map_err(fail)
        }
        _ => factorize_symbolic_cholesky(csc, Side::Lower, SymmetricOrdering::Amd, params).map_err(fail),
    }
}

/// AMD on the particle graph (lower block pattern `ptr`, `rows` of `N` block columns, diagonal
/// implied), expanded to the `3N` unknowns with each particle's three kept consecutive:
/// `(forward, inverse)` permutations.
fn particle_amd(ptr: &[usize], rows: &[usize]) -> Result<(Vec<usize>, Vec<usize>), faer::sparse::FaerError> {
    let n = ptr.len() - 1;
    let graph = SymbolicSparseColMat::new_checked(n, n, ptr.to_vec(), None, rows.to_vec());
    let (mut fwd, mut inv) = (vec![0usize; n], vec![0usize; n]);
    let mut mem = MemBuffer::try_new(amd::order_scratch::<usize>(n, rows.len()))?;
    amd::order(&mut fwd, &mut inv, graph.as_ref(), amd::Control::default(), MemStack::new(&mut mem))?;
    let f3: Vec<usize> = fwd.iter().flat_map(|&p| [3 * p, 3 * p + 1, 3 * p + 2]).collect();
    let mut i3 = vec![0usize; 3 * n];
    for (k, &p) in f3.iter().enumerate() {
        i3[p] = k;
    }
    Ok((f3, i3))
}

/// `S⁻¹` for `S = D_r⁻¹ + R_rr` (`3N × 3N`, reduced units), factorised once.
pub struct NearFieldSchur {
    factor: Factor,
}

/// The 3×3 diagonal block `S_ii = D_r⁻¹ + (R_rr)_ii` of particle `i` (reduced units), from the
/// stored blocks of row `i` (zero if `R_rr` has no diagonal block there).
fn diagonal_block(blocks: &SchurBlocks<'_>, i: usize, self_rigid: &[f64; 3]) -> [[f64; 3]; 3] {
    let mut d = [[0.0; 3]; 3];
    for k in blocks.row_ptr[i]..blocks.row_ptr[i + 1] {
        if blocks.col[k] == i {
            d = blocks.blocks[k];
        }
    }
    for (q, row) in d.iter_mut().enumerate() {
        row[q] += 1.0 / self_rigid[q];
    }
    d
}

/// Cholesky of a 3×3 SPD matrix and its inverse (`None` if not SPD or not finite).
#[allow(clippy::needless_range_loop)] // index arithmetic of a 3×3 Cholesky reads best as loops
pub(crate) fn invert_spd3(a: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let mut l = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..=i {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if !(s > 0.0 && s.is_finite()) {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut inv = [[0.0; 3]; 3];
    for c in 0..3 {
        let mut y = [0.0; 3];
        for i in 0..3 {
            let mut s = if i == c { 1.0 } else { 0.0 };
            for k in 0..i {
                s -= l[i][k] * y[k];
            }
            y[i] = s / l[i][i];
        }
        for i in (0..3).rev() {
            let mut s = y[i];
            for k in i + 1..3 {
                s -= l[k][i] * inv[k][c];
            }
            inv[i][c] = s / l[i][i];
        }
    }
    Some(inv)
}

impl NearFieldSchur {
    /// Builds `S` for `n` particles from the entries `(row, col, value)` of `R_rr` (`3N`
    /// indices, both triangles, duplicates summed) and the rigid self mobility
    /// `(D_Fx, D_Fy, D_Tz)`; `sparse_cholesky = false` asks for block Jacobi.
    pub fn new(
        n: usize,
        r_rr: impl Iterator<Item = (usize, usize, f64)>,
        self_rigid: &[f64; 3],
        sparse_cholesky: bool,
    ) -> (Self, SchurSolver) {
        let mut trip: Vec<Triplet<usize, usize, f64>> =
            (0..3 * n).map(|i| Triplet::new(i, i, 1.0 / self_rigid[i % 3])).collect();
        trip.extend(r_rr.map(|(i, j, v)| Triplet::new(i, j, v)));
        let block_jacobi = |reason: Option<String>| {
            let mut blocks = vec![[[0.0; 3]; 3]; n];
            for t in &trip {
                let (pi, pj) = (t.row / 3, t.col / 3);
                if pi == pj {
                    blocks[pi][t.row % 3][t.col % 3] += t.val;
                }
            }
            let inv: Vec<[[f64; 3]; 3]> = blocks
                .iter()
                .map(|b| {
                    invert_spd3(b).unwrap_or_else(|| {
                        let mut d = [[0.0; 3]; 3];
                        for (q, row) in d.iter_mut().enumerate() {
                            row[q] = self_rigid[q];
                        }
                        d
                    })
                })
                .collect();
            (Self { factor: Factor::BlockJacobi(inv) }, SchurSolver::BlockJacobi { fallback_reason: reason })
        };
        if !sparse_cholesky {
            return block_jacobi(None);
        }
        match SparseColMat::<usize, f64>::try_new_from_triplets(3 * n, 3 * n, &trip) {
            Err(e) => block_jacobi(Some(format!("assembling S failed: {e:?}"))),
            Ok(s) => {
                let lower = (0..3 * n).map(|j| s.row_idx_of_col(j).filter(|&i| i >= j).count()).sum();
                let factor = symbolic_cholesky(
                    s.symbolic(),
                    None,
                    &CholeskyOptions { particle_ordering: false, layout: FactorLayout::Auto },
                )
                .and_then(|sym| {
                    CholeskyFactor::new(Arc::new(sym), s.as_ref(), lower)
                        .map_err(|e| format!("sparse Cholesky of S failed: {e}"))
                });
                match factor {
                    Ok(f) => {
                        let nnz = s.compute_nnz();
                        (Self { factor: Factor::Cholesky(f) }, SchurSolver::SparseCholesky { nnz })
                    }
                    Err(e) => block_jacobi(Some(e)),
                }
            }
        }
    }

    /// Builds `S` from its rigid near-field blocks by block rows ([`SchurBlocks`]: the blocks
    /// of `R_rr` kept in `S`, both triangles) and factorises it by sparse Cholesky, reusing the
    /// symbolic factorisation (pattern and AMD ordering) in `cache` when every kept block lies
    /// in its pattern; otherwise the pattern is made anew from the blocks `blocks.pattern`
    /// marks (a superset of the kept ones, held as explicit zeros while not kept) and kept in
    /// `cache`. The particles that no off-diagonal block of the pattern touches are solved by
    /// the inverses of their 3×3 blocks, the others by the sparse Cholesky factor of `S`
    /// restricted to them (exact: `S` is block-diagonal between the two sets; `SplitFactor`).
    /// `S` is assembled directly in compressed columns (lower triangle, the only one
    /// the factorisation reads), with the same values as [`NearFieldSchur::new`]; the factor
    /// differs from that of [`NearFieldSchur::new`] only in round-off (the explicit zeros of
    /// the pattern change the elimination order). Falls back to block Jacobi, as
    /// [`NearFieldSchur::new`], if the factorisation fails (and forgets the pattern).
    pub fn with_cache(blocks: &SchurBlocks<'_>, self_rigid: &[f64; 3], cache: &mut SchurCache) -> (Self, SchurSolver) {
        let n = blocks.row_ptr.len() - 1;
        let t0 = Instant::now();
        let reusable = cache.pattern.as_ref().is_some_and(|p| p.n == n && p.covers(blocks));
        if !reusable {
            match BlockPattern::new(blocks, &cache.cholesky) {
                Ok(p) => {
                    cache.pattern = Some(p);
                    cache.symbolic_builds += 1;
                }
                Err(reason) => {
                    cache.pattern = None;
                    return Self::block_jacobi_from(blocks, self_rigid, Some(reason));
                }
            }
        } else {
            cache.reuses += 1;
        }
        cache.symbolic_seconds += if reusable { 0.0 } else { t0.elapsed().as_secs_f64() };
        let p = cache.pattern.as_ref().expect("made above");
        let (values, isolated_blocks) = p.values(blocks, self_rigid);
        let nnz = values.len() + 6 * isolated_blocks.len();
        let factor = match (isolated_blocks.iter().map(invert_spd3).collect::<Option<Vec<_>>>(), &p.symbolic) {
            (None, _) => Err("a diagonal block of S is not positive definite".to_string()),
            (Some(inv), None) => Ok((inv, None)),
            (Some(inv), Some(symbolic)) => {
                let mat = SparseColMatRef::new(p.csc.as_ref(), &values);
                CholeskyFactor::new(symbolic.clone(), mat, values.len())
                    .map(|f| (inv, Some(CoupledFactor::new(f, &p.coupled))))
            }
        };
        match factor {
            Ok((isolated_inv, factor)) => {
                let split =
                    SplitFactor { isolated: p.isolated.clone(), isolated_inv, coupled: p.coupled.clone(), factor };
                (Self { factor: Factor::Split(split) }, SchurSolver::SparseCholesky { nnz: 2 * nnz - 3 * n })
            }
            Err(e) => {
                cache.pattern = None;
                Self::block_jacobi_from(blocks, self_rigid, Some(format!("sparse Cholesky of S failed: {e}")))
            }
        }
    }

    /// Block Jacobi from the diagonal blocks of `blocks`.
    fn block_jacobi_from(
        blocks: &SchurBlocks<'_>,
        self_rigid: &[f64; 3],
        reason: Option<String>,
    ) -> (Self, SchurSolver) {
        let n = blocks.row_ptr.len() - 1;
        let inv = (0..n)
            .map(|i| {
                let b = diagonal_block(blocks, i, self_rigid);
                invert_spd3(&b).unwrap_or_else(|| {
                    let mut d = [[0.0; 3]; 3];
                    for (q, row) in d.iter_mut().enumerate() {
                        row[q] = self_rigid[q];
                    }
                    d
                })
            })
            .collect();
        (Self { factor: Factor::BlockJacobi(inv) }, SchurSolver::BlockJacobi { fallback_reason: reason })
    }

    /// Sizes of the sparse Cholesky factor (`None` for block Jacobi).
    pub fn factor_stats(&self) -> Option<FactorStats> {
        match &self.factor {
            Factor::Cholesky(f) => Some(f.stats()),
            Factor::Split(f) => Some(f.stats()),
            Factor::BlockJacobi(_) => None,
        }
    }

    /// `x ← S⁻¹ x` (`3N`).
    pub fn solve_in_place(&self, x: &mut [f64]) {
        match &self.factor {
            Factor::Cholesky(f) => f.solve_in_place(x),
            Factor::Split(f) => f.solve_in_place(x),
            Factor::BlockJacobi(inv) => {
                for (p, b) in inv.iter().enumerate() {
                    let r = [x[3 * p], x[3 * p + 1], x[3 * p + 2]];
                    for i in 0..3 {
                        x[3 * p + i] = b[i][0] * r[0] + b[i][1] * r[1] + b[i][2] * r[2];
                    }
                }
            }
        }
    }
}

/// The rigid–rigid near-field blocks `R_rr` of one configuration by block rows (`3×3`, reduced
/// units, symmetric: block `(j, i)` is the transpose of `(i, j)`), with per stored block whether
/// it enters `S` (`keep`) and whether it belongs to a new pattern (`pattern`, a superset of
/// `keep` by construction of the caller: blocks that may enter `S` in the configurations
/// to come). Column indices ascending in every row; every row holds its diagonal block.
pub struct SchurBlocks<'a> {
    /// Row starts (`N + 1`).
    pub row_ptr: &'a [usize],
    /// Block column of every stored block.
    pub col: &'a [usize],
    /// The blocks.
    pub blocks: &'a [[[f64; 3]; 3]],
    /// Whether the block enters `S` now (off-diagonal blocks; the diagonal always does).
    pub keep: &'a [bool],
    /// Whether a pattern made now holds the block.
    pub pattern: &'a [bool],
}

/// The symbolic Cholesky factorisation of `S` kept between configurations by
/// [`NearFieldSchur::with_cache`] (with counters), and the margin its patterns are made with.
pub struct SchurCache {
    pattern: Option<BlockPattern>,
    /// A pattern made holds the blocks of `R_rr` of norm at least this fraction of the
    /// threshold of `S` (in (0, 1]; 1: the kept blocks alone).
    pub margin: f64,
    /// Symbolic factorisations made.
    pub symbolic_builds: u64,
    /// Factorisations that reused the symbolic one.
    pub reuses: u64,
    /// Seconds spent making patterns and symbolic factorisations.
    pub symbolic_seconds: f64,
    /// How the factors are made (ordering, layout).
    pub cholesky: CholeskyOptions,
}

/// A cached pattern of the Schur block `S` ([`super::force_form::ForceFormPlan::with_cache`]) holds the blocks of
/// `R_rr` whose norm is at least this fraction of the threshold
/// ([`super::force_form::ForceFormOptions::schur_coupling`]) when it is made: a pair's coupling grows like the inverse
/// gap as it closes, so the pattern still holds it when it crosses the threshold, until the
/// pair has closed to about half the gap at which it was held.
pub const PATTERN_MARGIN: f64 = 0.5;

impl Default for SchurCache {
    /// An empty cache for a sequence of configurations: margin [`PATTERN_MARGIN`].
    fn default() -> Self {
        Self::with_margin(PATTERN_MARGIN)
    }
}

impl SchurCache {
    /// An empty cache whose patterns hold the blocks of norm at least `margin` times the
    /// threshold of `S` (clamped to (0, 1]); a one-off factorisation uses 1 (no explicit zeros).
    pub fn with_margin(margin: f64) -> Self {
        let margin = if margin > 0.0 { margin.min(1.0) } else { 1.0 };
        Self {
            pattern: None,
            margin,
            symbolic_builds: 0,
            reuses: 0,
            symbolic_seconds: 0.0,
            cholesky: CholeskyOptions::default(),
        }
    }

    /// Forgets the pattern (the next factorisation makes one).
    pub fn clear(&mut self) {
        self.pattern = None;
    }
}

/// The block pattern of the lower triangle of `S` (for block column `j`, the block rows
/// `i > j`, ascending), the particles it couples to none (`isolated`) and the others
/// (`coupled`), and the compressed-column form (`3 · coupled`) and symbolic factorisation of `S`
/// restricted to the coupled particles ([`SplitFactor`]; `None` if there are none).
struct BlockPattern {
    n: usize,
    ptr: Vec<usize>,
    rows: Vec<usize>,
    isolated: Arc<[usize]>,
    coupled: Arc<[usize]>,
    csc: SymbolicSparseColMat<usize>,
    symbolic: Option<Arc<SymbolicCholesky<usize>>>,
}

impl BlockPattern {
    fn new(b: &SchurBlocks<'_>, options: &CholeskyOptions) -> Result<Self, String> {
        let n = b.row_ptr.len() - 1;
        let mut ptr = Vec::with_capacity(n + 1);
        let mut rows = Vec::new();
        ptr.push(0);
        for j in 0..n {
            for k in b.row_ptr[j]..b.row_ptr[j + 1] {
                if b.col[k] > j && (b.pattern[k] || b.keep[k]) {
                    rows.push(b.col[k]);
                }
            }
            ptr.push(rows.len());
        }
        // the particles some off-diagonal block touches, numbered in order
        let mut linked = vec![false; n];
        for j in 0..n {
            linked[j] |= ptr[j + 1] > ptr[j];
            for &i in &rows[ptr[j]..ptr[j + 1]] {
                linked[i] = true;
            }
        }
        let mut index = vec![usize::MAX; n];
        let (mut coupled, mut isolated) = (Vec::new(), Vec::new());
        for (i, &l) in linked.iter().enumerate() {
            if l {
                index[i] = coupled.len();
                coupled.push(i);
            } else {
                isolated.push(i);
            }
        }
        // the pattern on the coupled particles (numbering in order keeps the rows ascending)
        let m = coupled.len();
        let mut rptr = Vec::with_capacity(m + 1);
        let mut rrows = Vec::with_capacity(rows.len());
        rptr.push(0);
        for &j in &coupled {
            rrows.extend(rows[ptr[j]..ptr[j + 1]].iter().map(|&i| index[i]));
            rptr.push(rrows.len());
        }
        let mut col_ptr = Vec::with_capacity(3 * m + 1);
        let mut row_idx = Vec::with_capacity(3 * (3 * m + 3 * rrows.len()));
        col_ptr.push(0);
        for j in 0..m {
            for s in 0..3 {
                for q in s..3 {
                    row_idx.push(3 * j + q);
                }
                for &i in &rrows[rptr[j]..rptr[j + 1]] {
                    row_idx.extend([3 * i, 3 * i + 1, 3 * i + 2]);
                }
                col_ptr.push(row_idx.len());
            }
        }
        let csc = SymbolicSparseColMat::new_checked(3 * m, 3 * m, col_ptr, None, row_idx);
        let symbolic = if m == 0 {
            None
        } else {
            Some(Arc::new(symbolic_cholesky(csc.as_ref(), Some((&rptr, &rrows)), options)?))
        };
        Ok(Self { n, ptr, rows, isolated: isolated.into(), coupled: coupled.into(), csc, symbolic })
    }

    /// Whether every kept off-diagonal block `(j, i)`, `i > j`, is in the pattern.
    fn covers(&self, b: &SchurBlocks<'_>) -> bool {
        (0..self.n).all(|j| {
            let pat = &self.rows[self.ptr[j]..self.ptr[j + 1]];
            let mut t = 0;
            (b.row_ptr[j]..b.row_ptr[j + 1]).filter(|&k| b.col[k] > j && b.keep[k]).all(|k| {
                while t < pat.len() && pat[t] < b.col[k] {
                    t += 1;
                }
                t < pat.len() && pat[t] == b.col[k]
            })
        })
    }

    /// The values of the lower triangle of `S = D_r⁻¹ + R_rr` on the coupled particles, in the
    /// order of this pattern's compressed columns (blocks not kept: explicit zeros; entry
    /// `(3i+q, 3j+s)`, `i > j`, is `(R_rr)_{ji}[s][q]`, row `j`), and the 3×3 diagonal blocks of
    /// `S` of the isolated particles.
    fn values(&self, b: &SchurBlocks<'_>, self_rigid: &[f64; 3]) -> (Vec<f64>, Vec<[[f64; 3]; 3]>) {
        let isolated = self.isolated.iter().map(|&j| diagonal_block(b, j, self_rigid)).collect();
        let mut v = Vec::with_capacity(self.csc.compute_nnz());
        let mut row_blocks: Vec<Option<&[[f64; 3]; 3]>> = Vec::new();
        for &j in self.coupled.iter() {
            let pat = &self.rows[self.ptr[j]..self.ptr[j + 1]];
            row_blocks.clear();
            row_blocks.resize(pat.len(), None);
            let mut diag = [[0.0; 3]; 3];
            let mut t = 0;
            for k in b.row_ptr[j]..b.row_ptr[j + 1] {
                let c = b.col[k];
                if c == j {
                    diag = b.blocks[k];
                } else if c > j && b.keep[k] {
                    while pat[t] < c {
                        t += 1;
                    }
                    row_blocks[t] = Some(&b.blocks[k]);
                }
            }
            for s in 0..3 {
                for q in s..3 {
                    v.push(if q == s { 1.0 / self_rigid[q] + diag[q][s] } else { diag[q][s] });
                }
                for blk in &row_blocks {
                    match blk {
                        Some(m) => v.extend([m[s][0], m[s][1], m[s][2]]),
                        None => v.extend([0.0; 3]),
                    }
                }
            }
        }
        (v, isolated)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::Lattice;
    use crate::lubrication::{LubricationMatrix, LubricationParameters};
    use crate::solver::force_form::RigidNearField;
    use crate::system::Domain;
    use std::f64::consts::PI;

    /// Particles on a jittered 10 × 9 grid of spacing 2.2 in a periodic cell (gaps 0.04–0.36).
    fn jittered_grid() -> (Vec<[f64; 2]>, Lattice) {
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut pos = Vec::new();
        for i in 0..10 {
            for j in 0..9 {
                pos.push([2.2 * i as f64 + 0.16 * (next() - 0.5), 2.2 * j as f64 + 0.16 * (next() - 0.5)]);
            }
        }
        (pos, Lattice::new([22.0, 0.0], [0.0, 19.8]).unwrap())
    }

    /// The block triangular solves of [`BlockLower`] give the bits of faer's solve on the same
    /// factor (with the coupled particles' gather and scatter), leave the other particles'
    /// slots alone, and the block copy is made for the simplicial factor with the particle
    /// ordering (with fill, every coupling kept, and without, the solver's threshold) and not
    /// for a supernodal one.
    #[test]
    fn block_solve_has_the_bits_of_faers() {
        let (pos, lat) = jittered_grid();
        let n = pos.len();
        let m = LubricationMatrix::new(&pos, &Domain::Periodic(lat), &LubricationParameters::default()).unwrap();
        let rigid = RigidNearField::new(&m);
        let self_rigid = [1.0 / (6.0 * PI), 1.0 / (6.0 * PI), 1.0 / (8.0 * PI)];
        let b: Vec<f64> = (0..3 * n).map(|i| (0.7 * i as f64).sin() + 0.3).collect();
        for threshold in [0.0, 6.0 * PI] {
            let keep = rigid.schur_mask(threshold);
            let blocks = SchurBlocks {
                row_ptr: rigid.row_ptr(),
                col: rigid.col(),
                blocks: rigid.blocks(),
                keep: &keep,
                pattern: &keep,
            };
            for layout in [FactorLayout::Simplicial, FactorLayout::Supernodal] {
                let options = CholeskyOptions { particle_ordering: true, layout };
                let p = BlockPattern::new(&blocks, &options).unwrap();
                assert!(
                    p.coupled.len() > 10 && (threshold == 0.0 || p.coupled.len() < n),
                    "threshold {threshold}: {} coupled",
                    p.coupled.len()
                );
                let (values, _) = p.values(&blocks, &self_rigid);
                let mat = SparseColMatRef::new(p.csc.as_ref(), &values);
                let f = CholeskyFactor::new(p.symbolic.clone().unwrap(), mat, values.len()).unwrap();
                let lower = BlockLower::from_factor(&f, &p.coupled);
                if layout == FactorLayout::Supernodal {
                    assert!(lower.is_none());
                    continue;
                }
                let lower = lower.expect("a block copy of the simplicial factor");
                if threshold == 0.0 {
                    assert!(f.values.len() > f.s_lower_entries, "no fill to test with");
                }
                let mut x = b.clone();
                lower.solve_in_place(&mut x);
                let mut y: Vec<f64> = p.coupled.iter().flat_map(|&q| [b[3 * q], b[3 * q + 1], b[3 * q + 2]]).collect();
                f.solve_in_place(&mut y);
                let mut expected = b.clone();
                for (k, &q) in p.coupled.iter().enumerate() {
                    expected[3 * q..3 * q + 3].copy_from_slice(&y[3 * k..3 * k + 3]);
                }
                let differing = x.iter().zip(&expected).filter(|(a, e)| a.to_bits() != e.to_bits()).count();
                assert_eq!(differing, 0, "threshold {threshold}: {differing} of {} entries differ", 3 * n);
                assert!(x.iter().zip(&b).filter(|(a, e)| a != e).count() >= 3 * p.coupled.len() - 3);
            }
        }
    }
}
