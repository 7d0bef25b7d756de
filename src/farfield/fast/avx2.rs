//! The AVX2/FMA forms of the far field's real-space kernels: the single-precision pair kernel
//! by hand with intrinsics, the generic pair kernel compiled for AVX2, and the four-wide
//! distance test of the pair search. Each has a portable twin (`super::pair_blocks`,
//! `super::search`) with the same operations in the same order, and is called only when
//! [`crate::cpu`] reports the CPU features it is compiled for.

use super::*;

/// Blocks ahead of the current one whose cache lines [`blocks_apply_single_avx2`] prefetches.
#[cfg(target_arch = "x86_64")]
pub(super) const BLOCK_AHEAD: usize = 8;

/// Blocks ahead of the current one whose `b` rows of `x` and of the sums
/// [`blocks_apply_single_avx2`] prefetches.
#[cfg(target_arch = "x86_64")]
pub(super) const ROWS_AHEAD: usize = 3;

/// [`blocks_apply_single_generic`] in AVX2 and FMA intrinsics, eight pairs a register. Written
/// by hand because the compiler's vectorisation of the generic form leaves the gathers and the
/// scatter-adds lane by lane: here the `x` of the lanes are loaded a particle a register and
/// transposed (one broadcast for `x_a` when the block's lanes share `a`, as most do), the
/// running sums of the current `a` stay in six registers across blocks (one horizontal sum a
/// particle instead of a transpose and eight additions a block), and the results for `b` are
/// transposed in registers (8×8) and added to `acc_b` one aligned register a lane. The block
/// stream and the scattered `b` rows are prefetched in software ([`BLOCK_AHEAD`],
/// [`ROWS_AHEAD`]): the store (64 bytes a pair, 17 MB at N = 10⁴) is read once an apply, and the
/// hardware prefetcher stops at every 4 kB page (eight blocks); docs/performance.md "The real-space
/// kernel" measures it (−30 % time at 10⁴, +6.5 instructions a pair).
///
/// # Safety
/// The CPU must support AVX2 and FMA; `x.len() == acc.len() ≤ i32::MAX / 8` (checked by the
/// caller).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn blocks_apply_single_avx2(blocks: &[PairBlock<f32, LANES_SINGLE>], x: &[Lane8], acc: &mut [Lane8]) {
    use std::arch::x86_64::*;
    if blocks.is_empty() {
        return;
    }
    assert!(!x.is_empty(), "pair index beyond the vector");
    let last = _mm256_set1_epi32((x.len() - 1) as i32);
    let xp = x.as_ptr() as *const f32;
    let yp = acc.as_mut_ptr() as *mut f32;
    /// 8×8 transpose of the rows `r` (register `l` of the result holds element `l` of every row).
    #[inline(always)]
    unsafe fn transpose8(r: &[__m256; 8]) -> [__m256; 8] {
        let (t0, t1) = (_mm256_unpacklo_ps(r[0], r[1]), _mm256_unpackhi_ps(r[0], r[1]));
        let (t2, t3) = (_mm256_unpacklo_ps(r[2], r[3]), _mm256_unpackhi_ps(r[2], r[3]));
        let (t4, t5) = (_mm256_unpacklo_ps(r[4], r[5]), _mm256_unpackhi_ps(r[4], r[5]));
        let (t6, t7) = (_mm256_unpacklo_ps(r[6], r[7]), _mm256_unpackhi_ps(r[6], r[7]));
        let u0 = _mm256_shuffle_ps::<0x44>(t0, t2);
        let u1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
        let u2 = _mm256_shuffle_ps::<0x44>(t1, t3);
        let u3 = _mm256_shuffle_ps::<0xEE>(t1, t3);
        let u4 = _mm256_shuffle_ps::<0x44>(t4, t6);
        let u5 = _mm256_shuffle_ps::<0xEE>(t4, t6);
        let u6 = _mm256_shuffle_ps::<0x44>(t5, t7);
        let u7 = _mm256_shuffle_ps::<0xEE>(t5, t7);
        [
            _mm256_permute2f128_ps::<0x20>(u0, u4),
            _mm256_permute2f128_ps::<0x20>(u1, u5),
            _mm256_permute2f128_ps::<0x20>(u2, u6),
            _mm256_permute2f128_ps::<0x20>(u3, u7),
            _mm256_permute2f128_ps::<0x31>(u0, u4),
            _mm256_permute2f128_ps::<0x31>(u1, u5),
            _mm256_permute2f128_ps::<0x31>(u2, u6),
            _mm256_permute2f128_ps::<0x31>(u3, u7),
        ]
    }
    /// The six components `r` of eight lanes as eight particle rows (two zero rows padded).
    #[inline(always)]
    unsafe fn transpose(r: &[__m256; DOF]) -> [__m256; 8] {
        let z = _mm256_setzero_ps();
        transpose8(&[r[0], r[1], r[2], r[3], r[4], r[5], z, z])
    }
    /// The six components of the particles `idx` as lanes: their eight rows (one aligned load
    /// each) transposed in registers (8×8, the six columns needed) — cheaper than six
    /// `vgatherdps` of eight loads each on this machine (AMD Zen 3), and a particle's `x` is
    /// then read as one half cache line.
    #[inline(always)]
    unsafe fn load_lanes(xp: *const f32, idx: &[u32; 8]) -> [__m256; DOF] {
        let r: [__m256; 8] = std::array::from_fn(|l| _mm256_load_ps(xp.add(8 * idx[l] as usize)));
        let t = transpose8(&r);
        [t[0], t[1], t[2], t[3], t[4], t[5]]
    }
    /// `acc_i += ((r₀ + r₁) + (r₂ + r₃)) + ((r₄ + r₅) + (r₆ + r₇))`, lanes `r` of each component.
    #[inline(always)]
    unsafe fn flush(yp: *mut f32, i: u32, r: &[__m256; DOF]) {
        let h01 = _mm256_hadd_ps(r[0], r[1]);
        let h23 = _mm256_hadd_ps(r[2], r[3]);
        let h45 = _mm256_hadd_ps(r[4], r[5]);
        let q0 = _mm256_hadd_ps(h01, h23);
        let q1 = _mm256_hadd_ps(h45, _mm256_setzero_ps());
        let lo = _mm_add_ps(_mm256_castps256_ps128(q0), _mm256_extractf128_ps::<1>(q0));
        let hi = _mm_add_ps(_mm256_castps256_ps128(q1), _mm256_extractf128_ps::<1>(q1));
        let d = yp.add(8 * i as usize);
        _mm256_store_ps(d, _mm256_add_ps(_mm256_load_ps(d), _mm256_set_m128(hi, lo)));
    }
    let (mul, fma, fms) = (_mm256_mul_ps, _mm256_fmadd_ps, _mm256_fmsub_ps);
    let lane_bits = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    let mut cur = u32::MAX;
    let mut run = [_mm256_setzero_ps(); DOF];
    let bp = blocks.as_ptr();
    for (i, p) in blocks.iter().enumerate() {
        // software prefetch (no effect on the arithmetic): the block `BLOCK_AHEAD` on (its eight
        // cache lines: the hardware prefetcher stops at every 4 kB page, eight blocks) and the
        // `x` and `acc` rows of the `b` of the block `ROWS_AHEAD` on (scattered rows, read and
        // written below; `ROWS_AHEAD < BLOCK_AHEAD`, so its indices are already on their way)
        let ahead = bp.wrapping_add(i + BLOCK_AHEAD) as *const i8;
        for line in 0..8 {
            _mm_prefetch::<_MM_HINT_T0>(ahead.wrapping_add(64 * line));
        }
        if i + ROWS_AHEAD < blocks.len() {
            let next = &*bp.add(i + ROWS_AHEAD);
            for &b in &next.b {
                _mm_prefetch::<_MM_HINT_T0>(xp.add(8 * b as usize) as *const i8);
                _mm_prefetch::<_MM_HINT_T0>(yp.add(8 * b as usize) as *const i8);
            }
        }
        let av = _mm256_loadu_si256(p.a.as_ptr() as *const __m256i);
        let bv = _mm256_loadu_si256(p.b.as_ptr() as *const __m256i);
        // every index ≤ n − 1 (unsigned), or the gathers below would read outside `x`
        let top = _mm256_max_epu32(av, bv);
        let inside = _mm256_cmpeq_epi32(_mm256_min_epu32(top, last), top);
        assert!(_mm256_movemask_epi8(inside) == -1, "pair index beyond the vector");
        let a0 = p.a[0];
        let shared = _mm256_movemask_epi8(_mm256_cmpeq_epi32(av, _mm256_set1_epi32(a0 as i32))) == -1;
        let xa = if shared {
            std::array::from_fn(|q| _mm256_broadcast_ss(&*xp.add(8 * a0 as usize + q)))
        } else {
            load_lanes(xp, &p.a)
        };
        // the 12 entries are read from the block where they are used (memory operands of the
        // products: no copies of them in registers to spill)
        let m = |j: usize| _mm256_load_ps(p.m[j].as_ptr());
        let c = _mm256_load_ps(p.c.as_ptr());
        let s = _mm256_load_ps(p.s.as_ptr());
        let c2 = fms(c, c, mul(s, s));
        let s2 = mul(mul(_mm256_set1_ps(2.0), c), s);
        let to_frame = |v: &[__m256; DOF]| -> [__m256; DOF] {
            [
                fma(c, v[0], mul(s, v[1])),
                fms(c, v[1], mul(s, v[0])),
                v[2],
                fma(c2, v[3], mul(s2, v[4])),
                fms(c2, v[4], mul(s2, v[3])),
                v[5],
            ]
        };
        let back = |w: [__m256; DOF]| -> [__m256; DOF] {
            [
                fms(c, w[0], mul(s, w[1])),
                fma(s, w[0], mul(c, w[1])),
                w[2],
                fms(c2, w[3], mul(s2, w[4])),
                fma(s2, w[3], mul(c2, w[4])),
                w[5],
            ]
        };
        let multiply = |u: &[__m256; DOF]| -> [__m256; DOF] {
            [
                fma(m(0), u[0], fma(m(4), u[3], mul(m(5), u[5]))),
                fma(m(6), u[1], fma(m(10), u[2], mul(m(11), u[4]))),
                fma(m(7), u[2], fms(m(8), u[4], mul(m(10), u[1]))),
                fma(m(1), u[3], fms(m(2), u[5], mul(m(4), u[0]))),
                fma(m(8), u[2], fms(m(9), u[4], mul(m(11), u[1]))),
                fma(m(2), u[3], fms(m(3), u[5], mul(m(5), u[0]))),
            ]
        };
        // `multiply` with M₀ᵀ (m₄, m₅, m₁₀, m₁₁ negated, as the generic form does) written with
        // the signs moved into the operations, exactly: `fma(−a, b, c) = fnmadd(a, b, c)`,
        // `−(a·b)` rounds to `−round(a·b)`, `fnmadd(a, b, −c) = fnmsub(a, b, c)` (round to
        // nearest is odd-symmetric) — the same bits with no negated copies
        let fnms = _mm256_fnmsub_ps;
        let multiply_t = |u: &[__m256; DOF]| -> [__m256; DOF] {
            [
                fma(m(0), u[0], fnms(m(4), u[3], mul(m(5), u[5]))),
                fma(m(6), u[1], fnms(m(10), u[2], mul(m(11), u[4]))),
                fma(m(7), u[2], fma(m(8), u[4], mul(m(10), u[1]))),
                fma(m(1), u[3], fma(m(2), u[5], mul(m(4), u[0]))),
                fma(m(8), u[2], fma(m(9), u[4], mul(m(11), u[1]))),
                fma(m(2), u[3], fma(m(3), u[5], mul(m(5), u[0]))),
            ]
        };
        // the results for `b` first (fewer registers live at a time), then those for `a`
        let wb = back(multiply_t(&to_frame(&xa)));
        for (l, v) in transpose(&wb).iter().enumerate() {
            let d = yp.add(8 * p.b[l] as usize);
            _mm256_store_ps(d, _mm256_add_ps(_mm256_load_ps(d), *v));
        }
        let wa = back(multiply(&to_frame(&load_lanes(xp, &p.b))));
        // the lanes' results for `a` into the running sums, particle by particle
        let mut rem: i32 = 0xFF;
        loop {
            let same = _mm256_castsi256_ps(_mm256_cmpeq_epi32(av, _mm256_set1_epi32(cur as i32)));
            let eq = _mm256_movemask_ps(same) & rem;
            if eq == 0xFF {
                for q in 0..DOF {
                    run[q] = _mm256_add_ps(run[q], wa[q]);
                }
            } else if eq != 0 {
                let bits = _mm256_and_si256(_mm256_set1_epi32(eq), lane_bits);
                let mask = _mm256_castsi256_ps(_mm256_cmpeq_epi32(bits, lane_bits));
                for q in 0..DOF {
                    run[q] = _mm256_add_ps(run[q], _mm256_and_ps(wa[q], mask));
                }
            }
            rem &= !eq;
            if rem == 0 {
                break;
            }
            if cur != u32::MAX {
                flush(yp, cur, &run);
            }
            run = [_mm256_setzero_ps(); DOF];
            cur = p.a[rem.trailing_zeros() as usize];
        }
    }
    if cur != u32::MAX {
        flush(yp, cur, &run);
    }
}

/// [`blocks_apply_generic`] compiled for AVX2 (four lanes of `f64`, eight of `f32`, a register).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn blocks_apply_avx2<T: Entry, const L: usize>(blocks: &[PairBlock<T, L>], x: &[T], y: &mut [f64]) {
    blocks_apply_generic(blocks, x, y);
}

impl PairSearch {
    /// [`Self::within`] with four points to an AVX2 register.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn within_avx2(
        &self,
        range: std::ops::Range<usize>,
        sa: [f64; 2],
        q: [f64; 2],
        hit: &mut impl FnMut(usize),
    ) {
        use std::arch::x86_64::*;
        let (b1, b2) = self.red.basis();
        let (b10, b11, b20, b21) =
            (_mm256_set1_pd(b1[0]), _mm256_set1_pd(b1[1]), _mm256_set1_pd(b2[0]), _mm256_set1_pd(b2[1]));
        let (sa0, sa1, q0, q1) =
            (_mm256_set1_pd(sa[0]), _mm256_set1_pd(sa[1]), _mm256_set1_pd(q[0]), _mm256_set1_pd(q[1]));
        let r2 = _mm256_set1_pd(self.r2);
        let (f0, f1) = (self.frac0.as_ptr(), self.frac1.as_ptr());
        assert!(range.end <= self.frac0.len() && range.end <= self.frac1.len());
        let mut i = range.start;
        while i + 4 <= range.end {
            // SAFETY: i + 4 ≤ range.end ≤ the arrays' length (asserted above)
            let d0 = _mm256_sub_pd(_mm256_sub_pd(sa0, _mm256_loadu_pd(f0.add(i))), q0);
            let d1 = _mm256_sub_pd(_mm256_sub_pd(sa1, _mm256_loadu_pd(f1.add(i))), q1);
            let x0 = _mm256_add_pd(_mm256_mul_pd(b10, d0), _mm256_mul_pd(b20, d1));
            let x1 = _mm256_add_pd(_mm256_mul_pd(b11, d0), _mm256_mul_pd(b21, d1));
            let rr = _mm256_add_pd(_mm256_mul_pd(x0, x0), _mm256_mul_pd(x1, x1));
            let mut m = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(rr, r2)) as u32;
            while m != 0 {
                hit(i + m.trailing_zeros() as usize);
                m &= m - 1;
            }
            i += 4;
        }
        self.within_generic(i..range.end, sa, q, hit);
    }
}
