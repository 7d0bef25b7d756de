//! Lane-wise complex arithmetic for the mesh's mode multiply: one mode or two through the same
//! expressions ([`PairLanes`]), portable ([`Lanes`]) or in AVX2/FMA registers ([`Avx4`],
//! [`Fma2`]; used only when [`crate::cpu::has_avx2_fma`] holds).

/// `N / 2` complex numbers stored as `N` reals `(re, im, re, im, …)`, with lane-wise
/// arithmetic, so that [`mode_multiply_lanes`] runs one mode (`N = 2`) or two (`N = 4`, one AVX2
/// register) through the same expressions, hence to the same bits. Real coefficients are
/// broadcast over a number's two lanes.
#[derive(Clone, Copy, Debug)]
pub(super) struct Lanes<const N: usize>(pub(super) [f64; N]);

impl<const N: usize> Lanes<N> {
    /// Every lane `c`.
    #[inline(always)]
    pub(super) fn splat(c: f64) -> Self {
        Self([c; N])
    }

    /// `i z` for each complex number `z`.
    #[inline(always)]
    pub(super) fn i_times(self) -> Self {
        let mut o = [0.0; N];
        for l in (0..N).step_by(2) {
            o[l] = -self.0[l + 1];
            o[l + 1] = self.0[l];
        }
        Self(o)
    }
}

impl<const N: usize> std::ops::Add for Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, r: Self) -> Self {
        Self(std::array::from_fn(|l| self.0[l] + r.0[l]))
    }
}

impl<const N: usize> std::ops::Sub for Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, r: Self) -> Self {
        Self(std::array::from_fn(|l| self.0[l] - r.0[l]))
    }
}

impl<const N: usize> std::ops::Mul for Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, r: Self) -> Self {
        Self(std::array::from_fn(|l| self.0[l] * r.0[l]))
    }
}

impl<const N: usize> std::ops::Neg for Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self(std::array::from_fn(|l| -self.0[l]))
    }
}

/// Lane-wise arithmetic on two modes' complex numbers at once (`(re, im, re, im)`, coefficients
/// broadcast over a number's two lanes), for [`mode_multiply_lanes`]: the portable [`Lanes`]
/// (every operation one IEEE operation a lane, `mul_add` unfused) and, with AVX2 and FMA, one
/// `__m256d` register for two modes ([`Avx4`]) or one `__m128d` for one mode ([`Fma2`]), whose
/// `mul_add` is the fused instruction. Within each family one mode and two give the same bits.
pub(super) trait PairLanes:
    Copy
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Neg<Output = Self>
{
    /// Every lane `c`.
    fn splat(c: f64) -> Self;
    /// `i z` for both complex numbers.
    fn i_times(self) -> Self;
    /// `self b + c` (fused, one rounding, in the FMA types; unfused in [`Lanes`]).
    fn mul_add(self, b: Self, c: Self) -> Self;
    /// `c − self b` (fused in the FMA types, as `mul_add`).
    fn nmul_add(self, b: Self, c: Self) -> Self;
    /// From four reals.
    fn from_array(v: [f64; 4]) -> Self;
    /// To four reals.
    fn to_array(self) -> [f64; 4];
}

impl<const N: usize> PairLanes for Lanes<N> {
    #[inline(always)]
    fn splat(c: f64) -> Self {
        Lanes::splat(c)
    }
    #[inline(always)]
    fn i_times(self) -> Self {
        Lanes::i_times(self)
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        self * b + c
    }
    #[inline(always)]
    fn nmul_add(self, b: Self, c: Self) -> Self {
        c - self * b
    }
    /// The first `N` of `v` (all four for the pair, `N = 4`).
    #[inline(always)]
    fn from_array(v: [f64; 4]) -> Self {
        Self(std::array::from_fn(|l| v[l]))
    }
    /// The `N` lanes, then zeros.
    #[inline(always)]
    fn to_array(self) -> [f64; 4] {
        std::array::from_fn(|l| if l < N { self.0[l] } else { 0.0 })
    }
}

/// Two modes' complex numbers in one AVX2 register (see [`PairLanes`]). Values exist only inside
/// [`SpectralMesh::multiply_fma`], which runs only on CPUs with AVX2 and FMA (the `unsafe`
/// blocks of the operations rely on that).
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(super) struct Avx4(pub(super) std::arch::x86_64::__m256d);

/// One mode's complex number in one 128-bit register, with the fused `mul_add` of [`Avx4`] (the
/// lone modes of [`SpectralMesh::multiply_fma`], so that they get the bits a pair would). Values
/// exist only where [`Avx4`]'s do.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(super) struct Fma2(pub(super) std::arch::x86_64::__m128d);

#[cfg(target_arch = "x86_64")]
pub(super) mod avx4_ops {
    use super::{Avx4, Fma2, PairLanes};
    use std::arch::x86_64::*;

    impl std::ops::Add for Fma2 {
        type Output = Self;
        #[inline(always)]
        fn add(self, r: Self) -> Self {
            // SAFETY: AVX2 and FMA are present wherever an `Fma2` exists (see `Fma2`).
            Self(unsafe { _mm_add_pd(self.0, r.0) })
        }
    }

    impl std::ops::Sub for Fma2 {
        type Output = Self;
        #[inline(always)]
        fn sub(self, r: Self) -> Self {
            // SAFETY: as in `add`.
            Self(unsafe { _mm_sub_pd(self.0, r.0) })
        }
    }

    impl std::ops::Mul for Fma2 {
        type Output = Self;
        #[inline(always)]
        fn mul(self, r: Self) -> Self {
            // SAFETY: as in `add`.
            Self(unsafe { _mm_mul_pd(self.0, r.0) })
        }
    }

    impl std::ops::Neg for Fma2 {
        type Output = Self;
        #[inline(always)]
        fn neg(self) -> Self {
            // SAFETY: as in `add`. Negation flips the sign bit, as the scalar `-x` does.
            Self(unsafe { _mm_xor_pd(self.0, _mm_set1_pd(-0.0)) })
        }
    }

    impl PairLanes for Fma2 {
        #[inline(always)]
        fn splat(c: f64) -> Self {
            // SAFETY: as in `add`.
            Self(unsafe { _mm_set1_pd(c) })
        }
        #[inline(always)]
        fn i_times(self) -> Self {
            // (re, im) → (−im, re): swap, then flip the sign of lane 0
            // SAFETY: as in `add`.
            Self(unsafe { _mm_xor_pd(_mm_permute_pd(self.0, 0b01), _mm_set_pd(0.0, -0.0)) })
        }
        #[inline(always)]
        fn mul_add(self, b: Self, c: Self) -> Self {
            // SAFETY: as in `add`.
            Self(unsafe { _mm_fmadd_pd(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn nmul_add(self, b: Self, c: Self) -> Self {
            // SAFETY: as in `add`.
            Self(unsafe { _mm_fnmadd_pd(self.0, b.0, c.0) })
        }
        /// The first two of `v`.
        #[inline(always)]
        fn from_array(v: [f64; 4]) -> Self {
            // SAFETY: as in `add`; `v` holds four f64.
            Self(unsafe { _mm_loadu_pd(v.as_ptr()) })
        }
        /// The two lanes, then zeros.
        #[inline(always)]
        fn to_array(self) -> [f64; 4] {
            let mut v = [0.0; 4];
            // SAFETY: as in `add`; `v` holds four f64.
            unsafe { _mm_storeu_pd(v.as_mut_ptr(), self.0) };
            v
        }
    }

    impl std::ops::Add for Avx4 {
        type Output = Self;
        #[inline(always)]
        fn add(self, r: Self) -> Self {
            // SAFETY: AVX2 is present wherever an `Avx4` exists (see `Avx4`).
            Self(unsafe { _mm256_add_pd(self.0, r.0) })
        }
    }

    impl std::ops::Sub for Avx4 {
        type Output = Self;
        #[inline(always)]
        fn sub(self, r: Self) -> Self {
            // SAFETY: as in `add`.
            Self(unsafe { _mm256_sub_pd(self.0, r.0) })
        }
    }

    impl std::ops::Mul for Avx4 {
        type Output = Self;
        #[inline(always)]
        fn mul(self, r: Self) -> Self {
            // SAFETY: as in `add`.
            Self(unsafe { _mm256_mul_pd(self.0, r.0) })
        }
    }

    impl std::ops::Neg for Avx4 {
        type Output = Self;
        #[inline(always)]
        fn neg(self) -> Self {
            // SAFETY: as in `add`. Negation flips the sign bit, as the scalar `-x` does.
            Self(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
        }
    }

    impl PairLanes for Avx4 {
        #[inline(always)]
        fn splat(c: f64) -> Self {
            // SAFETY: as in `add`.
            Self(unsafe { _mm256_set1_pd(c) })
        }
        #[inline(always)]
        fn i_times(self) -> Self {
            // (re, im) → (−im, re) in each 128-bit half: swap, then flip the sign of lanes 0, 2
            // SAFETY: as in `add`.
            Self(unsafe { _mm256_xor_pd(_mm256_permute_pd(self.0, 0b0101), _mm256_set_pd(0.0, -0.0, 0.0, -0.0)) })
        }
        #[inline(always)]
        fn mul_add(self, b: Self, c: Self) -> Self {
            // SAFETY: as in `add`.
            Self(unsafe { _mm256_fmadd_pd(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn nmul_add(self, b: Self, c: Self) -> Self {
            // SAFETY: as in `add`.
            Self(unsafe { _mm256_fnmadd_pd(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn from_array(v: [f64; 4]) -> Self {
            // SAFETY: as in `add`; `v` holds four f64.
            Self(unsafe { _mm256_loadu_pd(v.as_ptr()) })
        }
        #[inline(always)]
        fn to_array(self) -> [f64; 4] {
            let mut v = [0.0; 4];
            // SAFETY: as in `add`; `v` holds four f64.
            unsafe { _mm256_storeu_pd(v.as_mut_ptr(), self.0) };
            v
        }
    }
}
