//! The CPU features the hand-written SIMD kernels are compiled for, detected at run time: the
//! one place every kernel asks (the far field's pair kernels and pair search, the mesh's
//! spread, interpolation, FFT passes and mode multiply, the Chebyshev tables). Each such kernel
//! has a portable twin with the same operations in the same order (or, for the FMA kernels,
//! the same fused operations through `f64::mul_add`), so which one runs changes no bits;
//! the tests of each module compare the two.
//!
//! The standard library caches the detection (`std::arch::is_x86_feature_detected!`), so a
//! call costs a load and a test.

/// `true` when the CPU has AVX2 (256-bit integer and floating-point vectors).
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn has_avx2() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

/// `true` when the CPU has AVX2 and FMA (fused multiply-add on 256-bit vectors).
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn has_avx2_fma() -> bool {
    has_avx2() && std::arch::is_x86_feature_detected!("fma")
}
