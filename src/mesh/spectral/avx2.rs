//! The AVX2/FMA builds of the mesh's kernels: the mode multiply in registers, the spread and
//! the interpolation with fused multiply-adds over paired weights, and the FFT row passes
//! compiled for AVX2. Each is the portable kernel of `super` (or its twin written with
//! intrinsics, the same operations in the same order, FMA where the portable one calls
//! `mul_add`), called only when [`crate::cpu`] reports the features it is compiled for (tests
//! in `super`: `fused_kernels_match_the_portable_loops_to_round_off`,
//! `two_modes_at_once_give_the_bits_of_one_at_a_time`).

use super::*;

impl SpectralMesh {
    /// [`Self::multiply_generic`] compiled for AVX2 and FMA, the pairs of modes in one register
    /// ([`Avx4`]), the lone modes in a half ([`Fma2`]).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn multiply_fma(&self, lo: usize, part: &mut [&mut [Complex<f64>]]) {
        self.multiply_generic::<Avx4, Fma2>(lo, part);
    }

    /// [`Self::spread_range_fma_w`] for the window width (a compile-time width, so that the
    /// products stay in registers and the row loops unroll).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn spread_range_fma(&self, x: &[f64], range: std::ops::Range<usize>, shared: &SharedField) {
        macro_rules! by_width {
            ($($w:literal)*) => {
                match self.window.width() {
                    $($w => self.spread_range_fma_w::<$w>(x, range, shared),)*
                    w => unreachable!("window width {w} outside 2..={MAX_WIDTH}"),
                }
            };
        }
        by_width!(2 3 4 5 6 7 8 9 10 11 12 13 14 15 16)
    }

    /// Spreading with a window of `W` points, AVX2 + FMA. Per particle the `6W` products
    /// `φ(a) v_f` (the field's layout: line `q` holds `(v_{2q}, v_{2q+1})` at each of the `W`
    /// points) are formed once in `3 ⌊W/2⌋` registers of two points each (plus one 128-bit half
    /// a line for odd `W`: for `W = 6`, nine registers), and each of the `W` rows adds
    /// `φ(b) p` to them with one fused multiply-add a register. The same sums in the same order
    /// as [`Self::spread_range_generic`], with one rounding fewer a term (`fma(φ(b), p, g)`
    /// instead of `g + φ(b) p`). No test for all-zero sources (it saved nothing in GMRES's
    /// vectors and cost a compare a moment); windows that wrap around the row's end take the
    /// same registers, each register's two points at their wrapped columns ([`wrapped_offsets`]).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA; `W` must be the window's width.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub(super) unsafe fn spread_range_fma_w<const W: usize>(
        &self,
        x: &[f64],
        range: std::ops::Range<usize>,
        shared: &SharedField,
    ) {
        use std::arch::x86_64::*;
        let [m1, m2] = self.m;
        let regs = W / 2;
        let odd = W % 2 == 1;
        assert!(range.end <= self.starts.len() && x.len() == DOF * self.starts.len());
        for i in range {
            // the sources are read in mesh order, scattered in `x`: fetch ahead
            if let Some(&q) = self.order.get(i + PREFETCH_AHEAD) {
                prefetch_particle(x.as_ptr(), q as usize);
            }
            let p = self.order[i] as usize;
            let v = x.as_ptr().add(DOF * p);
            let [a0, b0] = self.starts[i];
            let w1 = self.weights.as_ptr().add(2 * W * i);
            let w2 = std::slice::from_raw_parts(w1.add(W), W);
            // (φ(a), φ(a), φ(a+1), φ(a+1)) for a = 0, 2, …
            let wd = paired_weights::<W>(w1);
            let mut prod = [[_mm256_setzero_pd(); MAX_WIDTH / 2]; PAIRS];
            let mut tail = [_mm_setzero_pd(); PAIRS];
            for q in 0..PAIRS {
                let vq = _mm_loadu_pd(v.add(2 * q));
                let vq2 = _mm256_set_m128d(vq, vq);
                for k in 0..regs {
                    prod[q][k] = _mm256_mul_pd(wd[k], vq2);
                }
                if odd {
                    tail[q] = _mm_mul_pd(_mm_set1_pd(*w1.add(W - 1)), vq);
                }
            }
            if a0 + W > m1 {
                // the window wraps around the row's end (a few particles in M₁/W): the same
                // fused multiply-adds, each register's two points at their wrapped columns
                let (offs, otail) = wrapped_offsets::<W>(a0, m1);
                let mut row = b0;
                for &wb in w2 {
                    // SAFETY: as below; the wrapped offsets lie inside each line.
                    let line = shared.row(row).as_mut_ptr();
                    let wbv = _mm256_set1_pd(wb);
                    for q in 0..PAIRS {
                        let base = line.add(2 * m1 * q);
                        for k in 0..regs {
                            let v = load_pair(base, offs[k]);
                            store_pair(base, offs[k], _mm256_fmadd_pd(wbv, prod[q][k], v));
                        }
                        if odd {
                            let dk = base.add(otail);
                            _mm_storeu_pd(dk, _mm_fmadd_pd(_mm256_castpd256_pd128(wbv), tail[q], _mm_loadu_pd(dk)));
                        }
                    }
                    row += 1;
                    if row == m2 {
                        row = 0;
                    }
                }
                continue;
            }
            let mut row = b0;
            for &wb in w2 {
                // SAFETY: row `row` is written only by this task while its colour runs (see
                // `spread`); `a0 + W ≤ M₁`, so each line's `2W` reals lie inside the row.
                let line = shared.row(row).as_mut_ptr();
                let wbv = _mm256_set1_pd(wb);
                for q in 0..PAIRS {
                    let d = line.add(2 * (m1 * q + a0));
                    for k in 0..regs {
                        let dk = d.add(4 * k);
                        _mm256_storeu_pd(dk, _mm256_fmadd_pd(wbv, prod[q][k], _mm256_loadu_pd(dk)));
                    }
                    if odd {
                        let dk = d.add(4 * regs);
                        _mm_storeu_pd(dk, _mm_fmadd_pd(_mm256_castpd256_pd128(wbv), tail[q], _mm_loadu_pd(dk)));
                    }
                }
                row += 1;
                if row == m2 {
                    row = 0;
                }
            }
        }
    }

    /// [`Self::interpolate_fma_w`] for the window width (see [`Self::spread_range_fma`]).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn interpolate_fma(&self, g: &[f64], first: usize, out: &mut [[f64; DOF]]) {
        macro_rules! by_width {
            ($($w:literal)*) => {
                match self.window.width() {
                    $($w => self.interpolate_fma_w::<$w>(g, first, out),)*
                    w => unreachable!("window width {w} outside 2..={MAX_WIDTH}"),
                }
            };
        }
        by_width!(2 3 4 5 6 7 8 9 10 11 12 13 14 15 16)
    }

    /// Interpolation with a window of `W` points, AVX2 + FMA: the transpose of
    /// [`Self::spread_range_fma_w`]. The `6W` partial sums `Σ_b φ(b) g(b, a)` stay in registers
    /// (one fused multiply-add a register a row), then each line's two values are
    /// `Σ_a φ(a) s(a)`, formed as fused multiply-adds over the registers (even `a` in the low
    /// half, odd `a` in the high half) and one final addition of the halves (plus the odd
    /// point). The same terms as [`Self::interpolate_generic`]; the final sum in another order
    /// and fused: round-off only. Wrapped windows read each register's two points from their
    /// wrapped columns ([`wrapped_offsets`]).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA; `W` must be the window's width.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub(super) unsafe fn interpolate_fma_w<const W: usize>(&self, g: &[f64], first: usize, out: &mut [[f64; DOF]]) {
        use std::arch::x86_64::*;
        let [m1, m2] = self.m;
        let regs = W / 2;
        let odd = W % 2 == 1;
        assert!(first + out.len() <= self.starts.len() && g.len() == DOF * m1 * m2);
        for (i, val) in (first..).zip(out.iter_mut()) {
            let [a0, b0] = self.starts[i];
            let w1 = self.weights.as_ptr().add(2 * W * i);
            let w2 = std::slice::from_raw_parts(w1.add(W), W);
            let mut s = [[_mm256_setzero_pd(); MAX_WIDTH / 2]; PAIRS];
            let mut st = [_mm_setzero_pd(); PAIRS];
            if a0 + W > m1 {
                // the window wraps around the row's end (a few particles in M₁/W): the same
                // fused multiply-adds, each register's two points from their wrapped columns
                let (offs, otail) = wrapped_offsets::<W>(a0, m1);
                let mut row = b0;
                for &wb in w2 {
                    let line = g.as_ptr().add(DOF * row * m1);
                    let wbv = _mm256_set1_pd(wb);
                    for q in 0..PAIRS {
                        let base = line.add(2 * m1 * q);
                        for k in 0..regs {
                            s[q][k] = _mm256_fmadd_pd(wbv, load_pair(base, offs[k]), s[q][k]);
                        }
                        if odd {
                            st[q] = _mm_fmadd_pd(_mm256_castpd256_pd128(wbv), _mm_loadu_pd(base.add(otail)), st[q]);
                        }
                    }
                    row += 1;
                    if row == m2 {
                        row = 0;
                    }
                }
            } else {
                let mut row = b0;
                for &wb in w2 {
                    // `a0 + W ≤ M₁`: each line's `2W` reals lie inside row `row` of `g`
                    let line = g.as_ptr().add(DOF * row * m1);
                    let wbv = _mm256_set1_pd(wb);
                    for q in 0..PAIRS {
                        let d = line.add(2 * (m1 * q + a0));
                        for k in 0..regs {
                            s[q][k] = _mm256_fmadd_pd(wbv, _mm256_loadu_pd(d.add(4 * k)), s[q][k]);
                        }
                        if odd {
                            st[q] = _mm_fmadd_pd(_mm256_castpd256_pd128(wbv), _mm_loadu_pd(d.add(4 * regs)), st[q]);
                        }
                    }
                    row += 1;
                    if row == m2 {
                        row = 0;
                    }
                }
            }
            let wd = paired_weights::<W>(w1);
            for q in 0..PAIRS {
                let mut t = _mm256_mul_pd(wd[0], s[q][0]);
                for k in 1..regs {
                    t = _mm256_fmadd_pd(wd[k], s[q][k], t);
                }
                let mut r = _mm_add_pd(_mm256_castpd256_pd128(t), _mm256_extractf128_pd::<1>(t));
                if odd {
                    r = _mm_fmadd_pd(_mm_set1_pd(*w1.add(W - 1)), st[q], r);
                }
                _mm_storeu_pd(val.as_mut_ptr().add(2 * q), r);
            }
        }
    }

    /// [`Self::forward_block_any`] compiled for AVX2.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn forward_block_avx2(
        &self,
        block: &mut [Complex<f64>],
        j0: usize,
        scratch: &mut [Complex<f64>],
        outs: &[SharedSpectrum],
    ) {
        self.forward_block_any(block, j0, scratch, outs);
    }

    /// [`Self::inverse_block_any`] compiled for AVX2.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn inverse_block_avx2(
        &self,
        spectra: &[Vec<Complex<f64>>],
        j0: usize,
        scratch: &mut [Complex<f64>],
        block: &mut [Complex<f64>],
    ) {
        self.inverse_block_any(spectra, j0, scratch, block);
    }
}

/// For a window of `W` points starting at column `a0` that wraps around the end of a row of
/// `M₁ = m1` points: the offsets (in reals, within one complex line) of the two points of each
/// of the `⌊W/2⌋` registers of [`SpectralMesh::spread_range_fma_w`] and of its odd last point.
/// A register's points are adjacent (`o[1] = o[0] + 2`) except the one that straddles the end.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(super) fn wrapped_offsets<const W: usize>(a0: usize, m1: usize) -> ([[usize; 2]; MAX_WIDTH / 2], usize) {
    // a0 < M₁ and j < W ≤ M₁: one subtraction wraps
    let col = |j: usize| 2 * if a0 + j >= m1 { a0 + j - m1 } else { a0 + j };
    let mut offs = [[0; 2]; MAX_WIDTH / 2];
    for (k, o) in offs.iter_mut().enumerate().take(W / 2) {
        *o = [col(2 * k), col(2 * k + 1)];
    }
    (offs, col(W - 1))
}

/// The first-axis weights `φ(a)` of a window of `W` points (`w1[a]`) as the registers of
/// [`SpectralMesh::spread_range_fma_w`] and [`SpectralMesh::interpolate_fma_w`]:
/// `(φ(a), φ(a), φ(a+1), φ(a+1))` for `a = 0, 2, …` (each weight over a complex point's two
/// reals), `⌊W/2⌋` of them, the rest zero.
///
/// # Safety
/// AVX2 must be present; `w1` must point at `W` weights.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(super) unsafe fn paired_weights<const W: usize>(w1: *const f64) -> [std::arch::x86_64::__m256d; MAX_WIDTH / 2] {
    use std::arch::x86_64::*;
    let mut wd = [_mm256_setzero_pd(); MAX_WIDTH / 2];
    for (k, d) in wd.iter_mut().enumerate().take(W / 2) {
        let pair = _mm256_castpd128_pd256(_mm_loadu_pd(w1.add(2 * k)));
        *d = _mm256_permute4x64_pd::<0b01_01_00_00>(pair);
    }
    wd
}

/// The two complex points at real offsets `o` of `base` as one register (one load when
/// adjacent).
///
/// # Safety
/// AVX must be present; both points must lie inside the buffer.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(super) unsafe fn load_pair(base: *const f64, o: [usize; 2]) -> std::arch::x86_64::__m256d {
    use std::arch::x86_64::*;
    if o[1] == o[0] + 2 {
        _mm256_loadu_pd(base.add(o[0]))
    } else {
        _mm256_set_m128d(_mm_loadu_pd(base.add(o[1])), _mm_loadu_pd(base.add(o[0])))
    }
}

/// Stores the register `v` to the two complex points at real offsets `o` of `base` (the
/// inverse of [`load_pair`]).
///
/// # Safety
/// As [`load_pair`], and no other live reference may cover the points.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(super) unsafe fn store_pair(base: *mut f64, o: [usize; 2], v: std::arch::x86_64::__m256d) {
    use std::arch::x86_64::*;
    if o[1] == o[0] + 2 {
        _mm256_storeu_pd(base.add(o[0]), v);
    } else {
        _mm_storeu_pd(base.add(o[0]), _mm256_castpd256_pd128(v));
        _mm_storeu_pd(base.add(o[1]), _mm256_extractf128_pd::<1>(v));
    }
}
