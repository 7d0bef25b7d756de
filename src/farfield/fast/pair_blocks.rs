//! The pair-image store of the real-space far field and its portable kernels: blocks of `L`
//! pair images laid out for vector lanes ([`PairBlock`]: `f64`, four lanes, or `f32`, eight),
//! their pair-frame form `M(r x̂_θ) = R(θ) M₀(r) R(θ)ᵀ` ([`PairFrameBasis`]), the runs the apply
//! walks in parallel, and the apply `y_a += M(x) x_b`, `y_b += M(x)ᵀ x_a` written across the
//! lanes so that it vectorises. The hand-written AVX2/FMA forms are in `super::avx2`, chosen at
//! run time through [`crate::cpu`]; both give the same bits (tests in `super`).

#[cfg(target_arch = "x86_64")]
use super::avx2::{blocks_apply_avx2, blocks_apply_single_avx2};
use super::*;

/// Lanes of a [`PairBlock`] of `f64` (the width of an AVX2 register of `f64`).
pub(super) const LANES: usize = 4;

/// Lanes of a [`PairBlock`] of `f32` (the width of an AVX2 register of `f32`).
pub(super) const LANES_SINGLE: usize = 8;

/// Far-field tolerances from which the real-space pass runs in single precision: the
/// pair-frame entries and the pair's direction `(cos θ, sin θ)` are stored in `f32` (64 bytes a
/// pair image instead of 120; at N = 10⁶, 1.7 GB instead of 3.2 GB) and the pair kernel's
/// arithmetic (rotations and `M₀` products) runs in `f32` too, eight pairs to an AVX2 register
/// (relative rounding 6e-8 an operation, ≥ 16× below the tolerance); so are the sums over the
/// pairs of a particle (per-thread `f32` accumulators, added to the `f64` result once): one
/// apply moves by 2e-8 relative, and the far-field error against dense is unchanged
/// (docs/performance.md "The real-space kernel"). Tighter tolerances
/// keep `f64` throughout.
pub const SINGLE_PRECISION_TOLERANCE: f64 = 1e-6;

/// Storage and arithmetic type of the pair kernel (`f64`, or `f32` above
/// [`SINGLE_PRECISION_TOLERANCE`]).
pub(super) trait Entry:
    Copy
    + Send
    + Sync
    + std::fmt::Debug
    + 'static
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Neg<Output = Self>
{
    const ZERO: Self;
    const ONE: Self;
    const TWO: Self;
    fn from_f64(v: f64) -> Self;
    fn to_f64(self) -> f64;
}

impl Entry for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const TWO: Self = 2.0;
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
}

impl Entry for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const TWO: Self = 2.0;
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
}

/// `L` pair images within `r_c`, structure of arrays: for lane `l`, `x = x_a − x_b = r (c, s)`
/// and the 12 independent entries of the block in the pair frame (see [`PairFrameBasis`]); 120
/// bytes a pair (`f64`, four lanes) or 64 (`f32`, eight lanes) instead of 36 doubles, laid out
/// so that the arithmetic of the `L` pairs runs in vector lanes. An empty lane (padding) has
/// zero entries, `b = 0` and the `a` of the lane before it: it adds exact zeros.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub(super) struct PairBlock<T: Entry, const L: usize> {
    pub(super) m: [[T; L]; 12],
    pub(super) c: [T; L],
    pub(super) s: [T; L],
    pub(super) a: [u32; L],
    pub(super) b: [u32; L],
}

/// The pair store of one precision: the blocks in runs, one a work chunk of the fill (each run
/// padded with empty lanes to whole blocks), applied as one sequence in run order. Runs let the
/// fill write every chunk's blocks in one pass without counting them first.
pub(super) enum PairStore {
    Double(Vec<Vec<PairBlock<f64, LANES>>>),
    Single(Vec<Vec<PairBlock<f32, LANES_SINGLE>>>),
}

impl<T: Entry, const L: usize> PairBlock<T, L> {
    pub(super) const EMPTY: Self =
        PairBlock { m: [[T::ZERO; L]; 12], c: [T::ONE; L], s: [T::ZERO; L], a: [0; L], b: [0; L] };

    pub(super) fn set_lane(&mut self, l: usize, a: u32, b: u32, c: f64, s: f64, m: &[f64; 12]) {
        self.a[l] = a;
        self.b[l] = b;
        self.c[l] = T::from_f64(c);
        self.s[l] = T::from_f64(s);
        for (row, v) in self.m.iter_mut().zip(m) {
            row[l] = T::from_f64(*v);
        }
    }

    /// Makes lane `l` empty (zero entries, `b = 0`) with particle `a`.
    pub(super) fn clear_lane(&mut self, l: usize, a: u32) {
        self.set_lane(l, a, 0, 1.0, 0.0, &[0.0; 12]);
    }
}

/// One pair image's block entries: its particles, `(cos θ, sin θ)` and `M₀`.
pub(super) type PairEntry = (u32, u32, f64, f64, [f64; 12]);

/// Writes the blocks of the pair images within `r_c` into the reused runs `runs`, one run per
/// work chunk `k` (of `chunks`), in parallel: chunk `k` emits its entries through
/// `chunk_entries(k, emit)` into its own run, padded with empty lanes to a whole block, with
/// room for `estimate(k)` pairs reserved first (the run's buffer is kept from the last fill when
/// it is large enough; unused room is given back at the end). Returns the number of pairs.
pub(super) fn write_runs<T: Entry, const L: usize>(
    runs: &mut Vec<Vec<PairBlock<T, L>>>,
    chunks: usize,
    estimate: impl Fn(usize) -> usize + Sync,
    chunk_entries: impl Fn(usize, &mut dyn FnMut(PairEntry)) + Sync,
) -> usize {
    runs.truncate(chunks);
    runs.resize_with(chunks, Vec::new);
    runs.par_iter_mut()
        .enumerate()
        .map(|(k, run)| {
            run.clear();
            let want = estimate(k).div_ceil(L);
            if run.capacity() < want {
                run.reserve_exact(want);
            }
            let mut block = PairBlock::EMPTY;
            let mut i = 0;
            chunk_entries(k, &mut |(a, b, cs, sn, m)| {
                block.set_lane(i % L, a, b, cs, sn, &m);
                i += 1;
                if i % L == 0 {
                    run.push(block);
                }
            });
            if i % L != 0 {
                // padding lanes take the last pair's `a` (so the block's lanes still share it)
                let a = block.a[i % L - 1];
                for l in i % L..L {
                    block.clear_lane(l, a);
                }
                run.push(block);
            }
            // the store holds no slack (giving back the tail of a large buffer is a cheap realloc)
            if run.capacity() > run.len() {
                run.shrink_to_fit();
            }
            i
        })
        .sum()
}

/// Calls `f` on the blocks `range` of the runs' sequence (the runs one after another, as one
/// sequence of blocks), in order, one slice a run it meets: how a thread of the real-space pass
/// walks its contiguous share of the pair store.
pub(super) fn for_each_piece<B>(runs: &[Vec<B>], range: std::ops::Range<usize>, mut f: impl FnMut(&[B])) {
    let mut start = 0;
    for run in runs {
        let end = start + run.len();
        if end > range.start && start < range.end {
            f(&run[range.start.max(start) - start..range.end.min(end) - start]);
        }
        start = end;
    }
}

/// `y += Σ_pairs` of the real-space blocks (the runs' blocks in order, as one sequence), split
/// in one contiguous range of blocks per thread; the first range adds into `y`, the others into
/// the reusable accumulators `bufs`, summed at the end.
pub(super) fn real_space_apply<T: Entry, const L: usize>(
    runs: &[Vec<PairBlock<T, L>>],
    pairs: usize,
    x: &[T],
    y: &mut [f64],
    bufs: &mut Vec<Vec<f64>>,
    kernel: fn(&[PairBlock<T, L>], &[T], &mut [f64]),
) {
    let threads = rayon::current_num_threads().max(1);
    if threads == 1 || pairs < 1000 {
        for run in runs {
            kernel(run, x, y);
        }
        return;
    }
    let len = y.len();
    let total: usize = runs.iter().map(Vec::len).sum();
    let chunk = total.div_ceil(threads);
    let used = total.div_ceil(chunk) - 1;
    bufs.resize_with(used.max(bufs.len()), Vec::new);
    bufs[..used].par_iter_mut().for_each(|b| {
        b.clear();
        b.resize(len, 0.0);
    });
    let mut outs: Vec<&mut [f64]> = Vec::with_capacity(used + 1);
    outs.push(&mut *y);
    outs.extend(bufs[..used].iter_mut().map(|b| b.as_mut_slice()));
    outs.into_par_iter().enumerate().for_each(|(t, acc)| {
        let (lo, hi) = (t * chunk, ((t + 1) * chunk).min(total));
        for_each_piece(runs, lo..hi, |piece| kernel(piece, x, acc));
    });
    let parts = &bufs[..used];
    y.par_chunks_mut(4096).enumerate().for_each(|(i, yc)| {
        for p in parts {
            for (v, a) in yc.iter_mut().zip(&p[4096 * i..]) {
                *v += a;
            }
        }
    });
}

/// The radial slots `[ψ₁..ψ₄ of UF, UC, DC]` (the real-space table order) of `d`.
pub(super) fn slots_of(d: &KernelDerivatives) -> [f64; 12] {
    let mut out = [0.0; 12];
    out[..4].copy_from_slice(&d.uf[1..]);
    out[4..8].copy_from_slice(&d.uc[1..]);
    out[8..].copy_from_slice(&d.dc[1..]);
    out
}

/// Pair-frame form of the real-space block. With `R(θ)` the rotation about `z` acting on
/// `(F_x, F_y)` by `θ`, on `(s1, s2)` by `2θ` and leaving `T_z`, `s3` alone (the stresslet basis
/// is orthonormal), `M(r x̂_θ) = R(θ) M₀(r) R(θ)ᵀ` with `M₀(r) = M(r x̂)`. The mirror `y → −y`
/// splits the six DOF into the even set `{0, 3, 5}` and the odd set `{1, 2, 4}`, and reciprocity
/// (`M(−x) = M(x)ᵀ`, `−x` = rotation by π) makes the U–U and g–g parts symmetric and the U–g
/// parts antisymmetric, so `M₀` has 12 independent entries
///
/// ```text
/// even: m0 = M₀₀, m1 = M₃₃, m2 = M₃₅ = M₅₃, m3 = M₅₅, m4 = M₀₃ = −M₃₀, m5 = M₀₅ = −M₅₀
/// odd:  m6 = M₁₁, m7 = M₂₂, m8 = M₂₄ = M₄₂, m9 = M₄₄, m10 = M₁₂ = −M₂₁, m11 = M₁₄ = −M₄₁
/// ```
///
/// Each is linear in the 12 radial slots `ψ_m` with a coefficient homogeneous in `r` of degree
/// `2m − 2` (UF), `2m − 3` (UC), `2m − 4` (DC) (`kernel::v_tensors`), so `M₀(r) = Σ_j ψ_j r^{deg_j}
/// B_j` with `B_j = M₀(1)` for unit slot `j`, computed once from `kernel::pair_block`.
#[derive(Clone, Debug)]
pub(super) struct PairFrameBasis {
    pub(super) b: [[f64; 12]; 12],
    pub(super) deg: [usize; 12],
}

pub(super) const EVEN: [usize; 3] = [0, 3, 5];
pub(super) const ODD: [usize; 3] = [1, 2, 4];

pub(super) fn compact_of(blk: &[[f64; DOF]; DOF]) -> [f64; 12] {
    let mut m = [0.0; 12];
    for (o, set) in [(0, EVEN), (6, ODD)] {
        m[o] = blk[set[0]][set[0]];
        m[o + 1] = blk[set[1]][set[1]];
        m[o + 2] = blk[set[1]][set[2]];
        m[o + 3] = blk[set[2]][set[2]];
        m[o + 4] = blk[set[0]][set[1]];
        m[o + 5] = blk[set[0]][set[2]];
    }
    m
}

/// The full pair-frame block `M₀` from its 12 entries.
#[cfg(test)]
pub(super) fn frame_matrix(m: &[f64; 12]) -> [[f64; DOF]; DOF] {
    let mut b = [[0.0; DOF]; DOF];
    for (o, set) in [(0, EVEN), (6, ODD)] {
        let [i, j, k] = set;
        b[i][i] = m[o];
        b[j][j] = m[o + 1];
        b[j][k] = m[o + 2];
        b[k][j] = m[o + 2];
        b[k][k] = m[o + 3];
        b[i][j] = m[o + 4];
        b[j][i] = -m[o + 4];
        b[i][k] = m[o + 5];
        b[k][i] = -m[o + 5];
    }
    b
}

impl PairFrameBasis {
    pub(super) fn new() -> Self {
        let mut b = [[0.0; 12]; 12];
        let mut deg = [0; 12];
        for j in 0..12 {
            let mut d = KernelDerivatives::default();
            let m = j % 4 + 1;
            match j / 4 {
                0 => d.uf[m] = 1.0,
                1 => d.uc[m] = 1.0,
                _ => d.dc[m] = 1.0,
            }
            b[j] = compact_of(&pair_block([1.0, 0.0], &d));
            // slots that do not enter the block (ψ₃, ψ₄ of UF, ψ₁ of UC and DC) have a zero basis
            deg[j] = if b[j].iter().all(|&v| v == 0.0) { 0 } else { 2 * m - 2 - j / 4 };
            assert!(deg[j] <= 4);
        }
        Self { b, deg }
    }

    /// The 12 pair-frame entries at distance `r` for radial slots `d`.
    #[inline]
    pub(super) fn frame_block(&self, r: f64, d: &[f64; 12]) -> [f64; 12] {
        let r2 = r * r;
        let pw = [1.0, r, r2, r2 * r, r2 * r2];
        let mut out = [0.0; 12];
        for j in 0..12 {
            let f = d[j] * pw[self.deg[j]];
            for (o, b) in out.iter_mut().zip(&self.b[j]) {
                *o += f * b;
            }
        }
        out
    }
}

/// `y_a += M(x) x_b`, `y_b += M(x)ᵀ x_a` for every pair image of `blocks`, in order, with `x`
/// in the kernel's precision `T` (the same arithmetic, pair by pair, whichever code path runs:
/// no fused multiply-adds, so the AVX2 and the generic paths give the same bits).
pub(super) fn blocks_apply<T: Entry, const L: usize>(blocks: &[PairBlock<T, L>], x: &[T], y: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if crate::cpu::has_avx2() {
            // SAFETY: the CPU has AVX2 (checked just above).
            unsafe { blocks_apply_avx2(blocks, x, y) };
            return;
        }
    }
    blocks_apply_generic(blocks, x, y);
}

/// Eight `f32`, 32-byte aligned (one AVX2 register): one particle's six components and two
/// zeros, the layout of `x` and of the sums of the single-precision pair kernel (whole aligned
/// registers a particle: one load, one add, one store, no partial overlaps between particles).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub(super) struct Lane8(pub(super) [f32; 8]);

impl Lane8 {
    pub(super) const ZERO: Self = Lane8([0.0; 8]);

    /// The six components of `v` rounded to `f32`, then two zeros.
    #[inline(always)]
    pub(super) fn of(v: &[f64]) -> Self {
        let mut out = [0.0f32; 8];
        for (o, &x) in out.iter_mut().zip(&v[..DOF]) {
            *o = x as f32;
        }
        Lane8(out)
    }
}

/// `sums[t] = Σ_pairs` of the single-precision blocks (the runs' blocks in order, as one
/// sequence), split in one contiguous range of blocks per thread `t`, each thread's sums in its
/// own `f32` accumulator (zeroed by that thread first; reused across applies). Returns the
/// number of accumulators written.
pub(super) fn real_space_apply_single(
    runs: &[Vec<PairBlock<f32, LANES_SINGLE>>],
    x: &[Lane8],
    sums: &mut Vec<Vec<Lane8>>,
) -> usize {
    let n = x.len();
    let total: usize = runs.iter().map(Vec::len).sum();
    let threads = if total * LANES_SINGLE < 1000 { 1 } else { rayon::current_num_threads().max(1) };
    let chunk = total.div_ceil(threads).max(1);
    let used = total.div_ceil(chunk).max(1);
    if sums.len() < used {
        sums.resize_with(used, Vec::new);
    }
    sums[..used].par_iter_mut().enumerate().for_each(|(t, acc)| {
        if acc.len() == n {
            acc.fill(Lane8::ZERO);
        } else {
            *acc = vec![Lane8::ZERO; n];
        }
        let (lo, hi) = (t * chunk, ((t + 1) * chunk).min(total));
        for_each_piece(runs, lo..hi, |piece| blocks_apply_single(piece, x, acc));
    });
    used
}

/// The single-precision pair kernel: `acc_a += M(x) x_b`, `acc_b += M(x)ᵀ x_a` for every pair
/// image of `blocks`, in `f32` (`x` and `acc` one [`Lane8`] a particle), by hand with AVX2 and
/// FMA intrinsics when the CPU has them, else the generic form [`blocks_apply_single_generic`]
/// (the same operations in the same order, fused multiply-adds included: the same bits, test
/// `single_precision_kernel_paths_agree`).
pub(super) fn blocks_apply_single(blocks: &[PairBlock<f32, LANES_SINGLE>], x: &[Lane8], acc: &mut [Lane8]) {
    assert!(x.len() == acc.len() && x.len() <= i32::MAX as usize / 8, "pair kernel: vectors of one length");
    #[cfg(target_arch = "x86_64")]
    {
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU has AVX2 and FMA (checked just above).
            unsafe { blocks_apply_single_avx2(blocks, x, acc) };
            return;
        }
    }
    blocks_apply_single_generic(blocks, x, acc);
}

/// `M₀ u` (or, with `m₄, m₅, m₁₀, m₁₁` negated, `M₀ᵀ u`) in the pair frame, `f32` with fused
/// multiply-adds, in the order the AVX2 kernel uses (see [`PairFrameBasis`] for the entries).
#[inline(always)]
pub(super) fn frame_multiply_fused(m: &[f32; 12], u: &[f32; DOF]) -> [f32; DOF] {
    [
        m[0].mul_add(u[0], m[4].mul_add(u[3], m[5] * u[5])),
        m[6].mul_add(u[1], m[10].mul_add(u[2], m[11] * u[4])),
        m[7].mul_add(u[2], m[8].mul_add(u[4], -(m[10] * u[1]))),
        m[1].mul_add(u[3], m[2].mul_add(u[5], -(m[4] * u[0]))),
        m[8].mul_add(u[2], m[9].mul_add(u[4], -(m[11] * u[1]))),
        m[2].mul_add(u[3], m[3].mul_add(u[5], -(m[5] * u[0]))),
    ]
}

/// The single-precision pair kernel in plain Rust (the reference of the AVX2 form, and the
/// path of CPUs without AVX2 and FMA; `mul_add` is exact there too, in software). Per pair:
/// rotate `x_b` and `x_a` into the pair frame, multiply by `M₀` and `M₀ᵀ`, rotate back; a
/// block's results for `b` are added to `acc_b` lane by lane, then its results for `a` summed
/// lane by lane in a running sum of the block sequence's current particle `a` (the pairs are
/// stored particle by particle, so most blocks continue it), added to `acc_a` once the sequence
/// moves on (lanes summed as a tree, `((0+1)+(2+3))+((4+5)+(6+7))`).
pub(super) fn blocks_apply_single_generic(blocks: &[PairBlock<f32, LANES_SINGLE>], x: &[Lane8], acc: &mut [Lane8]) {
    const L: usize = LANES_SINGLE;
    let mut cur = u32::MAX;
    let mut run = [[0.0f32; L]; DOF];
    let flush = |acc: &mut [Lane8], cur: u32, run: &[[f32; L]; DOF]| {
        for (q, r) in run.iter().enumerate() {
            acc[cur as usize].0[q] += ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        }
    };
    for p in blocks {
        let mut wa = [[0.0f32; L]; DOF];
        let mut wb = [[0.0f32; L]; DOF];
        for l in 0..L {
            let (xa, xb) = (&x[p.a[l] as usize].0, &x[p.b[l] as usize].0);
            let (c, s) = (p.c[l], p.s[l]);
            let c2 = c.mul_add(c, -(s * s));
            let s2 = (2.0 * c) * s;
            let to_frame = |v: &[f32; 8]| -> [f32; DOF] {
                [
                    c.mul_add(v[0], s * v[1]),
                    c.mul_add(v[1], -(s * v[0])),
                    v[2],
                    c2.mul_add(v[3], s2 * v[4]),
                    c2.mul_add(v[4], -(s2 * v[3])),
                    v[5],
                ]
            };
            let back = |w: [f32; DOF]| -> [f32; DOF] {
                [
                    c.mul_add(w[0], -(s * w[1])),
                    s.mul_add(w[0], c * w[1]),
                    w[2],
                    c2.mul_add(w[3], -(s2 * w[4])),
                    s2.mul_add(w[3], c2 * w[4]),
                    w[5],
                ]
            };
            let m: [f32; 12] = std::array::from_fn(|j| p.m[j][l]);
            let mut mt = m;
            for j in [4, 5, 10, 11] {
                mt[j] = -m[j];
            }
            let ya = back(frame_multiply_fused(&m, &to_frame(xb)));
            let yb = back(frame_multiply_fused(&mt, &to_frame(xa)));
            for q in 0..DOF {
                wa[q][l] = ya[q];
                wb[q][l] = yb[q];
            }
        }
        for l in 0..L {
            let t = &mut acc[p.b[l] as usize].0;
            for q in 0..DOF {
                t[q] += wb[q][l];
            }
        }
        // the lanes' results for `a` into the running sums, particle by particle
        let mut rem: u32 = (1 << L) - 1;
        loop {
            let eq = (0..L).filter(|&l| p.a[l] == cur).fold(0u32, |m, l| m | 1 << l) & rem;
            if eq == rem && rem == (1 << L) - 1 {
                for q in 0..DOF {
                    for l in 0..L {
                        run[q][l] += wa[q][l];
                    }
                }
            } else if eq != 0 {
                for q in 0..DOF {
                    for l in 0..L {
                        run[q][l] += if eq >> l & 1 == 1 { wa[q][l] } else { 0.0 };
                    }
                }
            }
            rem &= !eq;
            if rem == 0 {
                break;
            }
            if cur != u32::MAX {
                flush(acc, cur, &run);
            }
            run = [[0.0; L]; DOF];
            cur = p.a[rem.trailing_zeros() as usize];
        }
    }
    if cur != u32::MAX {
        flush(acc, cur, &run);
    }
}

/// The pair kernel on blocks of `L`: gather `x_a`, `x_b` of the lanes, rotate into the pair
/// frames (`R(θ)ᵀ`: `(F_x, F_y)` by `θ`, `(s1, s2)` by `2θ`), multiply by `M₀` and `M₀ᵀ`
/// (reciprocity: the U–g parts change sign), rotate back and scatter-add lane by lane in `f64`
/// (so lanes sharing a particle are summed in order). The arithmetic is written across the
/// lanes (one expression per lane, as `crate::sector::SectorRotation` writes it per pair) so
/// that it vectorises.
#[inline(always)]
pub(super) fn blocks_apply_generic<T: Entry, const L: usize>(blocks: &[PairBlock<T, L>], x: &[T], y: &mut [f64]) {
    for p in blocks {
        // the pairs are stored particle by particle, so most blocks share their `a` (and then
        // `x_a` is read and `y_a` written once; the sums run in the same order either way)
        let a0 = p.a[0];
        let shared_a = p.a.iter().all(|&a| a == a0) && p.b.iter().all(|&b| b != a0);
        let mut xa = [[T::ZERO; L]; DOF];
        let mut xb = [[T::ZERO; L]; DOF];
        if shared_a {
            let a = a0 as usize * DOF;
            for q in 0..DOF {
                xa[q] = [x[a + q]; L];
            }
            for l in 0..L {
                let b = p.b[l] as usize * DOF;
                let vb = &x[b..b + DOF];
                for q in 0..DOF {
                    xb[q][l] = vb[q];
                }
            }
        } else {
            for l in 0..L {
                let (a, b) = (p.a[l] as usize * DOF, p.b[l] as usize * DOF);
                let (va, vb) = (&x[a..a + DOF], &x[b..b + DOF]);
                for q in 0..DOF {
                    xa[q][l] = va[q];
                    xb[q][l] = vb[q];
                }
            }
        }
        let (c, s) = (p.c, p.s);
        // the rotation of `crate::sector::SectorRotation::new`, lane by lane
        let c2 = lanes(|l| c[l] * c[l] - s[l] * s[l]);
        let s2 = lanes(|l| T::TWO * c[l] * s[l]);
        let rot = (c, s, c2, s2);
        // M₀ᵀ: the U–g entries change sign
        let m = &p.m;
        let mut mt = *m;
        for j in [4, 5, 10, 11] {
            mt[j] = lanes(|l| -m[j][l]);
        }
        // w_a = M₀ u_b, w_b = M₀ᵀ u_a, in the pair frame
        let ya = lanes_back(rot, &lanes_frame_multiply(m, &lanes_to_frame(rot, &xb)));
        let yb = lanes_back(rot, &lanes_frame_multiply(&mt, &lanes_to_frame(rot, &xa)));
        if shared_a {
            let a = a0 as usize * DOF;
            for q in 0..DOF {
                let mut v = y[a + q];
                for l in 0..L {
                    v += ya[q][l].to_f64();
                }
                y[a + q] = v;
            }
            for l in 0..L {
                let b = p.b[l] as usize * DOF;
                for q in 0..DOF {
                    y[b + q] += yb[q][l].to_f64();
                }
            }
        } else {
            for l in 0..L {
                let (a, b) = (p.a[l] as usize * DOF, p.b[l] as usize * DOF);
                for q in 0..DOF {
                    y[a + q] += ya[q][l].to_f64();
                }
                for q in 0..DOF {
                    y[b + q] += yb[q][l].to_f64();
                }
            }
        }
    }
}

/// `[f(0), …, f(L − 1)]`.
#[inline(always)]
pub(super) fn lanes<T: Entry, const L: usize>(f: impl Fn(usize) -> T) -> [T; L] {
    std::array::from_fn(f)
}

/// A rotation `(c, s, c₂, s₂)` of `crate::sector::SectorRotation`, lane by lane.
pub(super) type LaneRotation<T, const L: usize> = ([T; L], [T; L], [T; L], [T; L]);

/// `crate::sector::SectorRotation::to_frame` lane by lane.
#[inline(always)]
pub(super) fn lanes_to_frame<T: Entry, const L: usize>(
    (c, s, c2, s2): LaneRotation<T, L>,
    v: &[[T; L]; DOF],
) -> [[T; L]; DOF] {
    [
        lanes(|l| c[l] * v[0][l] + s[l] * v[1][l]),
        lanes(|l| c[l] * v[1][l] - s[l] * v[0][l]),
        v[2],
        lanes(|l| c2[l] * v[3][l] + s2[l] * v[4][l]),
        lanes(|l| c2[l] * v[4][l] - s2[l] * v[3][l]),
        v[5],
    ]
}

/// `crate::sector::SectorRotation::back` lane by lane.
#[inline(always)]
pub(super) fn lanes_back<T: Entry, const L: usize>(
    (c, s, c2, s2): LaneRotation<T, L>,
    w: &[[T; L]; DOF],
) -> [[T; L]; DOF] {
    [
        lanes(|l| c[l] * w[0][l] - s[l] * w[1][l]),
        lanes(|l| s[l] * w[0][l] + c[l] * w[1][l]),
        w[2],
        lanes(|l| c2[l] * w[3][l] - s2[l] * w[4][l]),
        lanes(|l| s2[l] * w[3][l] + c2[l] * w[4][l]),
        w[5],
    ]
}

/// `M₀ u` in the pair frame from the 12 entries `m` (see [`PairFrameBasis`]; `M₀ᵀ u` with
/// `m₄, m₅, m₁₀, m₁₁` negated), lane by lane.
#[inline(always)]
pub(super) fn lanes_frame_multiply<T: Entry, const L: usize>(m: &[[T; L]; 12], u: &[[T; L]; DOF]) -> [[T; L]; DOF] {
    [
        lanes(|l| m[0][l] * u[0][l] + m[4][l] * u[3][l] + m[5][l] * u[5][l]),
        lanes(|l| m[6][l] * u[1][l] + m[10][l] * u[2][l] + m[11][l] * u[4][l]),
        lanes(|l| m[7][l] * u[2][l] + m[8][l] * u[4][l] - m[10][l] * u[1][l]),
        lanes(|l| m[1][l] * u[3][l] + m[2][l] * u[5][l] - m[4][l] * u[0][l]),
        lanes(|l| m[8][l] * u[2][l] + m[9][l] * u[4][l] - m[11][l] * u[1][l]),
        lanes(|l| m[2][l] * u[3][l] + m[3][l] * u[5][l] - m[5][l] * u[0][l]),
    ]
}
