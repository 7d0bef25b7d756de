//! Spread → FFT → multiply → inverse FFT → interpolate: the wave-space part of the quasi-2D
//! Ewald sum on a periodic mesh in the lattice's fractional coordinates.
//!
//! With fractional coordinates `s = B⁻¹x ∈ [0,1)²` of the (reduced) lattice basis `B` and reciprocal
//! vectors `k = n₁g₁ + n₂g₂` (`g_i·b_j = 2πδ_ij`), `k·x = 2π n·s`, so the wave-space sum
//!
//! ```text
//! y_i = (1/A) Σ_{k≠0} e^{ik·x_i} Ĝ₂D(k) Σ_j e^{−ik·x_j} x_j
//! ```
//!
//! is a unit-periodic 2D problem whatever the shape of the cell (sheared and strained cells are
//! exact). It is evaluated as in the spectral Ewald method (Lindbo & Tornberg 2011, J. Comput.
//! Phys. 230, 8744) and PSE (Fiore, Balboa Usabiaga, Donev & Swan 2017, J. Chem. Phys. 146,
//! 124116), but with the ES window of FINUFFT (Barnett, Magland & af Klinteberg 2019) instead of a
//! Gaussian: each of the six even-sector source moments is spread as a scalar field onto an
//! `M₁ × M₂` mesh with the tensor-product window `φ(m₁ − M₁s₁)φ(m₂ − M₂s₂)`, transformed
//! (along `s₁` two real fields packed into one complex transform, then complex along `s₂`,
//! keeping the half spectrum `n₁ ≥ 0`), multiplied at every retained mode by
//! `Ĝ₂D(k)/(A φ̂₁(n₁)² φ̂₂(n₂)²)` (deconvolution of both the spreading and the interpolation),
//! transformed back and interpolated with the same window. `Ĝ₂D` already contains the `ik`
//! factors of the couplet couplings, so no derivative windows are needed, and the operator is
//! symmetric by construction (interpolation is the adjoint of spreading).
//!
//! Implementation notes: particles are processed in mesh order (a counting sort by mesh cell of
//! the window's row band, then column) for cache locality, their sources read from and their
//! results added to the particle-ordered vectors through that permutation (no gathered copy);
//! the six fields live on one mesh, each row stored as the three complex lines
//! `g_{2p} + i g_{2p+1}` the row transforms take, so spreading and interpolation are one pass
//! over the particles each (one window product per mesh point for all six; with AVX2 + FMA a
//! register kernel for each window width, the products or partial sums held in registers and
//! one fused multiply-add a register a row, round-off apart from the portable loops), spreading runs in
//! parallel without atomics over strips of rows in two colours and zeroes each row when it first
//! spreads into it (no separate zeroing pass); the row transforms run in place on the field in
//! parallel over blocks of rows (three complex FFTs a row, no packing copy), unpacked for the
//! retained columns only, straight into the transposed half spectra; the inverse packs the
//! spectra straight into the field's lines and transforms them in place; the multiply is one
//! pass over the retained modes, two adjacent modes at a time (one AVX2 register, fused
//! multiply-adds with FMA), each block
//! assembled on the fly from the mode's six scaled radial values and its `k` (56 bytes a mode),
//! in place on the six spectra;
//! all mesh buffers are kept between applies (80 bytes a mesh point).
//!
//! Retained modes: `|k| < k_max`, `k ≠ 0` (the `k = 0` term is handled by the caller). The mesh
//! must hold them with oversampling `σ = M_i / (2 max|n_i| + 1) ≳ 2` for the ES error estimate.

#[cfg(test)]
use super::q2d::is_imaginary;
use super::q2d::Q2dKernel;
use super::window::EsWindow;
use crate::lattice::Lattice;
use crate::sector::DOF;
use rayon::prelude::*;
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;
use std::time::Instant;

/// One retained mode: its index `n₁ M₂ + j₂` in the transposed half spectrum and the six radial
/// values `[A0ᵁᶠ, A1ᵁᶠ, A0ᵁᶜ, A1ᵁᶜ, A0ᴰᶜ, A1ᴰᶜ]` at `|k|` times the deconvolution and area
/// factor `1/(A φ̂₁² φ̂₂²)` (56 bytes a mode instead of the 176 of the 21 Hermitian-packed block
/// coefficients: the block is assembled from them and `k` in [`mode_multiply`]).
#[derive(Clone, Copy, Debug)]
struct Mode {
    idx: u32,
    /// `(n₁, n₂)`, `k = n₁g₁ + n₂g₂` (in the padding beside `idx`: no division in the multiply).
    n: [i16; 2],
    a: [f64; 6],
}

/// `N / 2` complex numbers stored as `N` reals `(re, im, re, im, …)`, with lane-wise
/// arithmetic, so that [`mode_multiply_lanes`] runs one mode (`N = 2`) or two (`N = 4`, one AVX2
/// register) through the same expressions, hence to the same bits. Real coefficients are
/// broadcast over a number's two lanes.
#[derive(Clone, Copy, Debug)]
struct Lanes<const N: usize>([f64; N]);

impl<const N: usize> Lanes<N> {
    /// Every lane `c`.
    #[inline(always)]
    fn splat(c: f64) -> Self {
        Self([c; N])
    }

    /// `i z` for each complex number `z`.
    #[inline(always)]
    fn i_times(self) -> Self {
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
trait PairLanes:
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
struct Avx4(std::arch::x86_64::__m256d);

/// One mode's complex number in one 128-bit register, with the fused `mul_add` of [`Avx4`] (the
/// lone modes of [`SpectralMesh::multiply_fma`], so that they get the bits a pair would). Values
/// exist only where [`Avx4`]'s do.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct Fma2(std::arch::x86_64::__m128d);

#[cfg(target_arch = "x86_64")]
mod avx4_ops {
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

/// `o = Ĝ₂D(k) s` at one mode from its scaled radial values `a` (the formulas of
/// `crate::mesh::q2d`, applied to the six complex source moments at once instead of assembling
/// the 6×6 block, `q2d::assemble_block`, first): the in-plane force `F = (s₀, s₁)`, the couplet
/// `D₂ = s₂ [[0, −½], [½, 0]] + Σ_α s₃₊α Y_α` (2×2 part) with `D_zz = 2 s₅/√6`, and the
/// projections of the velocity gradient `ĝ` on `Ω_z` and the stresslet basis `Y_α`
/// (`crate::sector::stresslet_basis`). One mode (see [`mode_multiply_lanes`]).
#[cfg(test)]
fn mode_multiply(k: [f64; 2], a: &[f64; 6], s: &[Complex<f64>; DOF]) -> [Complex<f64>; DOF] {
    let k = k.map(Lanes::<2>::splat);
    let a = a.map(Lanes::<2>::splat);
    let s = s.map(|z| Lanes([z.re, z.im]));
    mode_multiply_lanes(k, &a, &s).map(|v| Complex::new(v.0[0], v.0[1]))
}

/// The mode multiply of [`mode_multiply`] for one mode or two at once (`k`, `a` broadcast over
/// each mode's two lanes; see [`Lanes`], [`PairLanes`]); every lane goes through the same
/// operations in the same order, the sums of two products as `mul_add`/`nmul_add` (fused in
/// the FMA types), so one mode and a pair of one lane family give the same bits.
#[inline(always)]
fn mode_multiply_lanes<V: PairLanes>(k: [V; 2], a: &[V; 6], s: &[V; DOF]) -> [V; DOF] {
    let c = V::splat;
    let r2 = c(std::f64::consts::FRAC_1_SQRT_2);
    let r6 = c(1.0 / 6f64.sqrt());
    let (a0u, a1u, a0c, a1c, a0d, a1d) = (a[0], a[1], a[2], a[3], a[4], a[5]);
    let k2 = k[0].mul_add(k[0], k[1] * k[1]);
    let (a2c, a2d) = (k2.nmul_add(a1c, a0c), k2.nmul_add(a1d, a0d));
    let f = [s[0], s[1]];
    let (t, y1, y2, y3) = (s[2], s[3], s[4], s[5]);
    let y3r6 = y3 * r6;
    let d00 = y1.mul_add(r2, -y3r6);
    let d11 = y1.nmul_add(r2, -y3r6);
    let d01 = y2.mul_add(r2, t * c(-0.5));
    let d10 = y2.mul_add(r2, t * c(0.5));
    let dzz = y3 * (c(2.0) * r6);
    let kf = f[0].mul_add(k[0], f[1] * k[1]);
    let d2k = [d00.mul_add(k[0], d01 * k[1]), d10.mul_add(k[0], d11 * k[1])];
    let kdk = d2k[0].mul_add(k[0], d2k[1] * k[1]);
    let mut o = [c(0.0); DOF];
    for i in 0..2 {
        let uf = kf.nmul_add(k[i] * a1u, f[i] * a0u);
        // −(D₂k)_i A0ᵁᶜ + (kᵀD₂k) k_i A1ᵁᶜ + D_zz k_i A2ᵁᶜ
        let ud = kdk.mul_add(k[i] * a1c, dzz.mul_add(k[i] * a2c, -(d2k[i] * a0c)));
        o[i] = uf + ud.i_times();
    }
    // ĝ_im = i [A0ᵁᶜ F_i k_m − k_i k_m (k·F) A1ᵁᶜ] + A0ᴰᶜ (D₂k)_i k_m − k_i k_m (kᵀD₂k A1ᴰᶜ + D_zz A2ᴰᶜ)
    let kk = kdk.mul_add(a1d, dzz * a2d);
    // (a macro, not a closure: a closure was not inlined into the AVX2 build)
    macro_rules! g {
        ($i:expr, $m:expr) => {{
            let gf = kf.nmul_add(k[$i] * k[$m] * a1c, f[$i] * (a0c * k[$m]));
            let gd = kk.nmul_add(k[$i] * k[$m], d2k[$i] * (a0d * k[$m]));
            gf.i_times() + gd
        }};
    }
    let (g00, g01, g10, g11) = (g!(0, 0), g!(0, 1), g!(1, 0), g!(1, 1));
    // Ω_z = ½(ĝ_yx − ĝ_xy); Y₁ : ĝ, Y₂ : ĝ; Y₃ : ĝ with ĝ_zz = −tr ĝ₂
    o[2] = (g10 - g01) * c(0.5);
    o[3] = (g00 - g11) * r2;
    o[4] = (g01 + g10) * r2;
    o[5] = (g00 + g11) * (c(-3.0) * r6);
    o
}

/// Buffers of one wave-space evaluation ([`SpectralMesh::apply_add`]), owned by the caller and
/// handed in explicitly so that repeated applies reuse them (no page faults, no zeroing of fresh
/// memory) without any lock. Empty when made; sized on first use.
#[derive(Default)]
pub struct MeshWorkspace {
    /// The six real fields, two to a complex number, row by row as the row transforms take
    /// them: `fields[M₁ (PAIRS j₂ + p) + j₁] = g_{2p} + i g_{2p+1}` at `(j₁, j₂)` (48 bytes a
    /// mesh point). The row FFTs run in place on it (no packing copy).
    fields: Vec<Complex<f64>>,
    /// The six half spectra, transposed, retained columns only (`used1 M₂` entries each).
    spectra: Vec<Vec<Complex<f64>>>,
    /// Per mesh row: whether the spreading has zeroed it yet in this apply (see [`SharedField`]).
    zeroed: Vec<bool>,
}

/// Smallest `m ≥ n` of the form `2^a 3^b 5^c` that is even (mesh sides: the even size keeps the
/// Nyquist column out of the retained modes).
pub fn next_smooth_even(n: usize) -> usize {
    let mut m = n.max(2);
    loop {
        if m % 2 == 0 {
            let mut r = m;
            for p in [2, 3, 5] {
                while r % p == 0 {
                    r /= p;
                }
            }
            if r == 1 {
                return m;
            }
        }
        m += 1;
    }
}

/// Wall-clock split of one wave-space evaluation, in seconds.
#[derive(Clone, Copy, Debug, Default)]
pub struct MeshTiming {
    /// Spreading the six source fields.
    pub spread: f64,
    /// Forward and inverse FFTs (including the transposes).
    pub fft: f64,
    /// The 6×6 kernel multiplication over the retained modes.
    pub multiply: f64,
    /// Interpolating the six result fields back.
    pub interpolate: f64,
}

/// The four FFT plans of one mesh: complex transforms of length `M₁` (rows, two real fields
/// packed in one line) and `M₂` (columns), forward and inverse.
struct Plans {
    fwd1: Arc<dyn Fft<f64>>,
    inv1: Arc<dyn Fft<f64>>,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
}

/// The wave-space operator of one lattice and one set of particle positions.
pub struct SpectralMesh {
    m: [usize; 2],
    h1: usize,
    /// Number of `n₁` columns holding retained modes (`max n₁ + 1`); the column FFTs of the
    /// others are skipped (pruned FFT).
    used1: usize,
    window: EsWindow,
    plans: Plans,
    /// Retained modes, sorted by their index `n₁·M₂ + j₂` in the transposed half spectrum, with
    /// their deconvolved radial values.
    modes: Vec<Mode>,
    /// The reciprocal basis `g₁, g₂` of the reduced lattice (`k = n₁g₁ + n₂g₂`).
    recip: [[f64; 2]; 2],
    /// Particles in mesh order (sorted by window start, for cache locality): `order[i]` is the
    /// particle at sorted position `i` (a permutation: spreading reads and interpolation adds
    /// straight through it, no gathered copy).
    order: Vec<u32>,
    /// Per sorted position: window start indices (wrapped) and the `2w` weights.
    starts: Vec<[usize; 2]>,
    /// Boundaries (in mesh order) of the spreading strips, `S + 1` of them, `S` = 1 or even
    /// (see [`Self::spread`]).
    strips: Vec<usize>,
    weights: Vec<f64>,
    lattice: Lattice,
    kmax: f64,
}

impl SpectralMesh {
    /// A mesh of `m = [M₁, M₂]` points (both even) over the cell of `lattice` (reduced basis
    /// inside), window `window`, kernel `kernel`, modes `|k| < kmax`.
    pub fn new(lattice: &Lattice, m: [usize; 2], window: EsWindow, kernel: &Q2dKernel, kmax: f64) -> Self {
        assert!(m[0] % 2 == 0 && m[1] % 2 == 0, "mesh sizes must be even");
        assert!(window.width() <= MAX_WIDTH, "the ES window is at most {MAX_WIDTH} points wide");
        assert!(window.width() <= m[0].min(m[1]), "the mesh must be at least one window wide");
        let mut cp = FftPlanner::<f64>::new();
        let plans = Plans {
            fwd1: cp.plan_fft_forward(m[0]),
            inv1: cp.plan_fft_inverse(m[0]),
            fwd: cp.plan_fft_forward(m[1]),
            inv: cp.plan_fft_inverse(m[1]),
        };
        let mut me = Self {
            m,
            h1: m[0] / 2 + 1,
            used1: 1,
            window,
            plans,
            modes: Vec::new(),
            recip: [[0.0; 2]; 2],
            order: Vec::new(),
            starts: Vec::new(),
            strips: vec![0, 0],
            weights: Vec::new(),
            lattice: lattice.reduced(),
            kmax,
        };
        me.set_lattice(lattice, kernel);
        me
    }

    /// Recomputes the mode table for a new cell (same mesh size).
    pub fn set_lattice(&mut self, lattice: &Lattice, kernel: &Q2dKernel) {
        let red = lattice.reduced();
        self.lattice = red;
        let (g1, g2) = red.reciprocal_basis();
        self.recip = [g1, g2];
        let area = red.area();
        let [m1, m2] = self.m;
        let two_pi = 2.0 * std::f64::consts::PI;
        let ph1: Vec<f64> = (0..self.h1).map(|n| self.window.fourier(two_pi * n as f64 / m1 as f64)).collect();
        let ph2: Vec<f64> = (0..m2)
            .map(|j| {
                let n = if j < m2 / 2 { j as f64 } else { j as f64 - m2 as f64 };
                self.window.fourier(two_pi * n / m2 as f64)
            })
            .collect();
        let kmax = self.kmax;
        let h1 = self.h1;
        assert!(m1.max(m2) <= MAX_MESH_SIDE, "mesh too large for the mode table's indices");
        self.modes = (0..h1)
            .into_par_iter()
            .flat_map_iter(|n1| {
                let ph1 = &ph1;
                let ph2 = &ph2;
                (0..m2).filter_map(move |j| {
                    let n2 = if j < m2 / 2 { j as i64 } else { j as i64 - m2 as i64 };
                    if (n1 == 0 && n2 == 0) || n1 >= m1 / 2 || j == m2 / 2 {
                        return None;
                    }
                    let k = [n1 as f64 * g1[0] + n2 as f64 * g2[0], n1 as f64 * g1[1] + n2 as f64 * g2[1]];
                    if k[0] * k[0] + k[1] * k[1] >= kmax * kmax {
                        return None;
                    }
                    let scale = 1.0 / (area * (ph1[n1] * ph2[j]).powi(2));
                    let a = kernel.radial((k[0] * k[0] + k[1] * k[1]).sqrt()).map(|v| v * scale);
                    let n = [n1 as i16, n2 as i16];
                    Some(Mode { idx: (n1 * m2 + j) as u32, n, a })
                })
            })
            .collect();
        self.used1 = self.modes.iter().map(|md| md.idx as usize / m2 + 1).max().unwrap_or(1);
    }

    /// The wave vector `k = n₁g₁ + n₂g₂` of the mode `n` (the same expression as in
    /// [`Self::set_lattice`], so the same bits).
    #[inline(always)]
    fn wave_vector(&self, n: [i16; 2]) -> [f64; 2] {
        let (n1, n2) = (n[0] as i64, n[1] as i64);
        let [g1, g2] = self.recip;
        [n1 as f64 * g1[0] + n2 as f64 * g2[0], n1 as f64 * g1[1] + n2 as f64 * g2[1]]
    }

    /// Mesh size `[M₁, M₂]` (along the reduced basis vectors `b₁`, `b₂`).
    pub fn size(&self) -> [usize; 2] {
        self.m
    }

    /// Number of retained (non-zero, `|k| < k_max`) modes of the half spectrum.
    pub fn mode_count(&self) -> usize {
        self.modes.len()
    }

    /// Computes the window weights of every particle (call after the positions change).
    pub fn set_positions(&mut self, positions: &[[f64; 2]]) {
        let w = self.window.width();
        let [m1, m2] = self.m;
        let lat = self.lattice;
        let win = &self.window;
        let n = positions.len();
        let frac: Vec<[f64; 2]> = positions
            .par_iter()
            .map(|x| {
                let s = lat.fractional(*x);
                [s[0] - s[0].floor(), s[1] - s[1].floor()]
            })
            .collect();
        // mesh order: by row band of width w, then along the row, i.e. by the mesh cell
        // `(band, column)`; a counting sort over the cells (O(N + cells), particles of one cell
        // in index order) instead of a comparison sort (O(N log N), the key recomputed at
        // every comparison)
        let bands = m2.div_ceil(w);
        let cells = bands * m1;
        assert!(cells < u32::MAX as usize && n < u32::MAX as usize, "mesh or particle count too large");
        let key = |s: &[f64; 2]| {
            let band = ((s[1] * m2 as f64) as usize).min(m2 - 1) / w;
            (band * m1 + ((s[0] * m1 as f64) as usize).min(m1 - 1)) as u32
        };
        let keys: Vec<u32> = frac.par_iter().map(key).collect();
        // begin[c + 1] counts cell c, then (prefix sums) begin[c] is its first position; the
        // scatter advances begin[c] to the cell's end, i.e. to the start of cell c + 1
        let mut begin = vec![0u32; cells + 1];
        for &k in &keys {
            begin[k as usize + 1] += 1;
        }
        for c in 0..cells {
            begin[c + 1] += begin[c];
        }
        let mut order = vec![0u32; n];
        for (p, &k) in keys.iter().enumerate() {
            let at = &mut begin[k as usize];
            order[*at as usize] = p as u32;
            *at += 1;
        }
        // start of the cells of band `b` in mesh order
        let band_start = |b: usize| if b == 0 { 0 } else { begin[b * m1 - 1] as usize };
        let mut starts = vec![[0usize; 2]; n];
        let mut weights = vec![0.0; n * 2 * w];
        starts.par_iter_mut().zip(weights.par_chunks_mut(2 * w)).zip(order.par_iter()).for_each(|((st, wt), &p)| {
            let s = frac[p as usize];
            let (w1, w2) = wt.split_at_mut(w);
            let a = win.weights(s[0] * m1 as f64, w1);
            let b = win.weights(s[1] * m2 as f64, w2);
            *st = [a.rem_euclid(m1 as i64) as usize, b.rem_euclid(m2 as i64) as usize];
        });
        // strips of whole row bands: S even with at least two bands a strip (or one strip);
        // S depends on the mesh only, so the sums do not depend on the number of threads
        let s = (bands / 2).min(MAX_STRIPS) & !1;
        let strips = if s < 2 { vec![0, n] } else { (0..=s).map(|k| band_start(k * bands / s)).collect() };
        self.strips = strips;
        self.order = order;
        self.starts = starts;
        self.weights = weights;
    }

    /// `y += M_wave x` for 6N-vectors `x`, `y` (sources and targets are the positions last set),
    /// in the buffers `ws`; returns the time split. The result does not depend on what `ws` held,
    /// nor on the number of threads.
    pub fn apply_add(&self, x: &[f64], y: &mut [f64], ws: &mut MeshWorkspace) -> MeshTiming {
        let n = self.starts.len();
        assert!(x.len() == DOF * n && y.len() == DOF * n);
        let [m1, m2] = self.m;
        let used1 = self.used1;
        let mut timing = MeshTiming::default();
        let zero = Complex::new(0.0, 0.0);
        ws.spectra.resize_with(DOF, Vec::new);
        let MeshWorkspace { fields, spectra, zeroed } = ws;

        // 1. spread the six moments in one pass (two fields to a complex point), particles in
        //    mesh order (read straight from `x` through `order`), strip by strip in two
        //    colours; each row is zeroed when first spread into (while in cache), the rows no
        //    window touches afterwards
        let t0 = Instant::now();
        fields.resize(PAIRS * m1 * m2, zero);
        zeroed.clear();
        zeroed.resize(m2, false);
        self.spread(x, fields, zeroed);
        fields.par_chunks_mut(PAIRS * m1).zip(zeroed.par_iter()).for_each(|(row, &z)| {
            if !z {
                row.fill(zero);
            }
        });
        timing.spread = t0.elapsed().as_secs_f64();

        // 2. forward FFT: rows (in place, three complex lines a row, a block of rows a task)
        //    then columns, stored transposed as [n1][j2], columns n1 < used1 only
        let t0 = Instant::now();
        for t in spectra.iter_mut() {
            t.resize(used1 * m2, zero);
        }
        self.forward_rows(fields, spectra);
        self.columns(spectra, &self.plans.fwd);
        timing.fft += t0.elapsed().as_secs_f64();

        // 3. multiply in place, mode by mode (all six fields at once), in column blocks
        let t0 = Instant::now();
        let cols = used1.div_ceil(4 * rayon::current_num_threads().max(1)).max(1);
        let block = cols * m2;
        let nblocks = (used1 * m2).div_ceil(block);
        let mut parts: Vec<Vec<&mut [Complex<f64>]>> = (0..nblocks).map(|_| Vec::with_capacity(DOF)).collect();
        for sp in spectra.iter_mut() {
            for (part, piece) in parts.iter_mut().zip(sp.chunks_mut(block)) {
                part.push(piece);
            }
        }
        parts.into_par_iter().enumerate().for_each(|(k, mut part)| self.multiply(k * block, &mut part));
        timing.multiply = t0.elapsed().as_secs_f64();

        // 4. inverse FFT back into the field (in place on its rows)
        let t0 = Instant::now();
        self.columns(spectra, &self.plans.inv);
        self.inverse_rows(spectra, fields);
        timing.fft += t0.elapsed().as_secs_f64();

        // 5. interpolate the six fields in one pass, in mesh order, a chunk of particles a
        //    task, each chunk's values added to `y` through `order` (a permutation: the chunks
        //    write disjoint particles)
        let t0 = Instant::now();
        let g = reals(fields);
        let out = SharedTargets(y.as_mut_ptr(), y.len());
        let chunks = n.div_ceil(INTERP_CHUNK);
        (0..chunks).into_par_iter().for_each(|k| {
            let first = k * INTERP_CHUNK;
            let count = INTERP_CHUNK.min(n - first);
            let mut vals = [[0.0; DOF]; INTERP_CHUNK];
            self.interpolate(g, first, &mut vals[..count]);
            let ahead = self.order.get(first + PREFETCH_AHEAD..).unwrap_or(&[]);
            for (j, (&p, v)) in self.order[first..first + count].iter().zip(&vals).enumerate() {
                if let Some(&q) = ahead.get(j) {
                    prefetch_particle(out.0, q as usize);
                }
                // SAFETY: `order` is a permutation, so particle `p` belongs to this chunk only.
                let yp = unsafe { out.particle(p as usize) };
                for (t, a) in yp.iter_mut().zip(v) {
                    *t += a;
                }
            }
        });
        timing.interpolate = t0.elapsed().as_secs_f64();
        timing
    }

    /// `Ĝ s` in place on the pieces `part` (one a field) of the six spectra that start at index
    /// `lo`: the retained modes multiplied, every other entry zeroed; with AVX2 and FMA the
    /// register build [`Self::multiply_fma`] (fused multiply-adds: round-off apart from the
    /// portable build).
    fn multiply(&self, lo: usize, part: &mut [&mut [Complex<f64>]]) {
        #[cfg(target_arch = "x86_64")]
        {
            if has_avx2_fma() {
                // SAFETY: the CPU has AVX2 and FMA (checked just above).
                unsafe { self.multiply_fma(lo, part) };
                return;
            }
        }
        self.multiply_generic::<Lanes<4>, Lanes<2>>(lo, part);
    }

    /// [`Self::multiply_generic`] compiled for AVX2 and FMA, the pairs of modes in one register
    /// ([`Avx4`]), the lone modes in a half ([`Fma2`]).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn multiply_fma(&self, lo: usize, part: &mut [&mut [Complex<f64>]]) {
        self.multiply_generic::<Avx4, Fma2>(lo, part);
    }

    /// See [`Self::multiply`]. Modes adjacent in the spectrum (most: a column's retained modes
    /// are two runs of consecutive `j₂`) are multiplied two at a time, four lanes wide
    /// ([`mode_multiply_lanes`]) in `V`, the others one at a time in `S` (of the same lane
    /// family: the same bits as two at a time).
    #[inline(always)]
    fn multiply_generic<V: PairLanes, S: PairLanes>(&self, lo: usize, part: &mut [&mut [Complex<f64>]]) {
        let zero = Complex::new(0.0, 0.0);
        let len = part[0].len();
        let first = self.modes.partition_point(|md| (md.idx as usize) < lo);
        let last = self.modes.partition_point(|md| (md.idx as usize) < lo + len);
        let modes = &self.modes[first..last];
        let mut cursor = 0;
        let mut m = 0;
        while m < modes.len() {
            let md = &modes[m];
            let i = md.idx as usize - lo;
            if i > cursor {
                // (most modes follow the previous one: no call for an empty gap)
                for piece in part.iter_mut() {
                    piece[cursor..i].fill(zero);
                }
            }
            match modes.get(m + 1) {
                Some(me) if me.idx == md.idx + 1 => {
                    let (ka, kb) = (self.wave_vector(md.n), self.wave_vector(me.n));
                    let k = [0, 1].map(|d| V::from_array([ka[d], ka[d], kb[d], kb[d]]));
                    let a = std::array::from_fn(|c| V::from_array([md.a[c], md.a[c], me.a[c], me.a[c]]));
                    let sv = std::array::from_fn(|f| {
                        let (u, v) = (part[f][i], part[f][i + 1]);
                        V::from_array([u.re, u.im, v.re, v.im])
                    });
                    let o = mode_multiply_lanes(k, &a, &sv);
                    for (piece, v) in part.iter_mut().zip(o) {
                        let v = v.to_array();
                        piece[i] = Complex::new(v[0], v[1]);
                        piece[i + 1] = Complex::new(v[2], v[3]);
                    }
                    cursor = i + 2;
                    m += 2;
                }
                _ => {
                    let k = self.wave_vector(md.n).map(S::splat);
                    let a = md.a.map(S::splat);
                    let sv = std::array::from_fn(|f| S::from_array([part[f][i].re, part[f][i].im, 0.0, 0.0]));
                    let o = mode_multiply_lanes(k, &a, &sv);
                    for (piece, v) in part.iter_mut().zip(o) {
                        let v = v.to_array();
                        piece[i] = Complex::new(v[0], v[1]);
                    }
                    cursor = i + 1;
                    m += 1;
                }
            }
        }
        for piece in part.iter_mut() {
            piece[cursor..].fill(zero);
        }
    }

    /// Adds the six moments `sources` (in mesh order) onto the interleaved field `g`
    /// (`g[DOF (j₂ M₁ + j₁) + f]`), without atomics: the particles fall into `S` strips of whole
    /// row bands ([`Self::set_positions`]); the rows a strip's windows touch lie within half a
    /// window of its bands, so two strips of one colour (even or odd index), at least one band of
    /// the other colour apart, never write the same row (the wrap included, `S` even), and each
    /// colour's strips run in parallel. Each mesh point sums its particles' contributions in a
    /// fixed order (by strip colour, then mesh order), whatever the number of threads.
    ///
    /// `x` holds the moments in particle order (read through `order`); the rows of `g` are
    /// zeroed when first written and marked in `zeroed` (see [`SharedField::row`]).
    fn spread(&self, x: &[f64], g: &mut [Complex<f64>], zeroed: &mut [bool]) {
        let strips = self.strips.len() - 1;
        let shared = SharedField::new(g, zeroed, self.m[0]);
        let spread_strip = |s: usize| self.spread_range(x, self.strips[s]..self.strips[s + 1], &shared);
        if strips == 1 {
            spread_strip(0);
            return;
        }
        for colour in 0..2 {
            (colour..strips).into_par_iter().step_by(2).for_each(spread_strip);
        }
    }

    /// Spreads the particles `range` (mesh order) of `sources` onto the shared field (the rows
    /// they touch must be written by no other task meanwhile, see [`Self::spread`]): with AVX2
    /// and FMA the register kernel [`Self::spread_range_fma`] (fused multiply-adds: the field
    /// differs from the portable [`Self::spread_range_any`] in round-off only), else the
    /// portable loops.
    fn spread_range(&self, x: &[f64], range: std::ops::Range<usize>, shared: &SharedField) {
        #[cfg(target_arch = "x86_64")]
        {
            if has_avx2_fma() {
                // SAFETY: the CPU has AVX2 and FMA (checked just above).
                unsafe { self.spread_range_fma(x, range, shared) };
                return;
            }
        }
        self.spread_range_any(x, range, shared);
    }

    /// [`Self::spread_range_fma_w`] for the window width (a compile-time width, so that the
    /// products stay in registers and the row loops unroll).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn spread_range_fma(&self, x: &[f64], range: std::ops::Range<usize>, shared: &SharedField) {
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
    unsafe fn spread_range_fma_w<const W: usize>(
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

    /// [`Self::spread_range_generic`] for the window width (a constant row length for the
    /// common widths, so the row loops unroll).
    #[inline(always)]
    fn spread_range_any(&self, x: &[f64], range: std::ops::Range<usize>, shared: &SharedField) {
        match self.window.width() {
            4 => self.spread_range_generic::<8>(x, range, shared),
            5 => self.spread_range_generic::<10>(x, range, shared),
            6 => self.spread_range_generic::<12>(x, range, shared),
            7 => self.spread_range_generic::<14>(x, range, shared),
            8 => self.spread_range_generic::<16>(x, range, shared),
            _ => self.spread_range_generic::<0>(x, range, shared),
        }
    }

    /// Per particle: the `6w` products `φ(a) v_f` of its first-axis weights and six moments
    /// (laid out as the field's three complex lines are, `p[2w q + 2a + c]` for `f = 2q + c`)
    /// once, then each of its `w` rows adds `φ(b) p` to three runs of `2w` consecutive entries
    /// of the field (one contiguous vector loop a line). `L` is `2w` when known at compile
    /// time, else 0.
    #[inline(always)]
    fn spread_range_generic<const L: usize>(&self, x: &[f64], range: std::ops::Range<usize>, shared: &SharedField) {
        let [m1, m2] = self.m;
        let (w, len) = if L == 0 { (self.window.width(), 2 * self.window.width()) } else { (L / 2, L) };
        let mut prod = [0.0; DOF * MAX_WIDTH];
        let prod = &mut prod[..PAIRS * len];
        for i in range {
            // the sources are read in mesh order, scattered in `x`: fetch ahead
            if let Some(&q) = self.order.get(i + PREFETCH_AHEAD) {
                prefetch_particle(x.as_ptr(), q as usize);
            }
            let p = self.order[i] as usize;
            let v: &[f64; DOF] = x[DOF * p..DOF * (p + 1)].try_into().unwrap();
            if v.iter().all(|&c| c == 0.0) {
                continue;
            }
            let [a0, b0] = self.starts[i];
            let wt = &self.weights[2 * w * i..2 * w * (i + 1)];
            let (w1, w2) = wt.split_at(w);
            // φ(a) twice (for the two fields of a complex point), then each line's products
            // as one elementwise loop (written per (a, f) the compiler built them scalar)
            let mut wdup = [0.0; 2 * MAX_WIDTH];
            for (j, d) in wdup[..len].iter_mut().enumerate() {
                *d = w1[j / 2];
            }
            for q in 0..PAIRS {
                let vq = [v[2 * q], v[2 * q + 1]];
                for (j, pq) in prod[len * q..len * (q + 1)].iter_mut().enumerate() {
                    *pq = wdup[j] * vq[j & 1];
                }
            }
            if a0 + w > m1 {
                // the window wraps around the row's end (a few particles in M₁/w)
                spread_wrapped(shared, prod, a0, b0, w2, m2);
                continue;
            }
            let mut row = b0;
            for &wb in w2 {
                // SAFETY: row `row` is written only by this task while its colour runs (see
                // `spread`), and lies inside the buffer.
                let line = unsafe { shared.row(row) };
                // (the three lines by index: a loop over chunks of the row was not unrolled)
                for q in 0..PAIRS {
                    let lo = 2 * (m1 * q + a0);
                    add_scaled(&mut line[lo..lo + len], wb, &prod[len * q..len * (q + 1)]);
                }
                row += 1;
                if row == m2 {
                    row = 0;
                }
            }
        }
    }

    /// Interpolates the six fields of `g` at the particles `first .. first + out.len()` (mesh
    /// order) into `out`: with AVX2 and FMA the register kernel [`Self::interpolate_fma`]
    /// (round-off apart from the portable [`Self::interpolate_any`]), else the portable loops.
    fn interpolate(&self, g: &[f64], first: usize, out: &mut [[f64; DOF]]) {
        #[cfg(target_arch = "x86_64")]
        {
            if has_avx2_fma() {
                // SAFETY: the CPU has AVX2 and FMA (checked just above).
                unsafe { self.interpolate_fma(g, first, out) };
                return;
            }
        }
        self.interpolate_any(g, first, out);
    }

    /// [`Self::interpolate_fma_w`] for the window width (see [`Self::spread_range_fma`]).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn interpolate_fma(&self, g: &[f64], first: usize, out: &mut [[f64; DOF]]) {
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
    unsafe fn interpolate_fma_w<const W: usize>(&self, g: &[f64], first: usize, out: &mut [[f64; DOF]]) {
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

    /// [`Self::interpolate_generic`] for the window width (see [`Self::spread_range_any`]).
    #[inline(always)]
    fn interpolate_any(&self, g: &[f64], first: usize, out: &mut [[f64; DOF]]) {
        match self.window.width() {
            4 => self.interpolate_generic::<8>(g, first, out),
            5 => self.interpolate_generic::<10>(g, first, out),
            6 => self.interpolate_generic::<12>(g, first, out),
            7 => self.interpolate_generic::<14>(g, first, out),
            8 => self.interpolate_generic::<16>(g, first, out),
            _ => self.interpolate_generic::<0>(g, first, out),
        }
    }

    /// Per particle: the `w` rows of its window, weighted by `φ(b)`, summed into `6w` partial
    /// sums (three contiguous vector loops a row, one a complex line: the transpose of the
    /// spreading), then the six values `Σ_a φ(a) s[2w q + 2a + c]`, `f = 2q + c`. `L` is `2w`
    /// when known at compile time, else 0.
    #[inline(always)]
    fn interpolate_generic<const L: usize>(&self, g: &[f64], first: usize, out: &mut [[f64; DOF]]) {
        let [m1, m2] = self.m;
        let (w, len) = if L == 0 { (self.window.width(), 2 * self.window.width()) } else { (L / 2, L) };
        let mut sums = [0.0; DOF * MAX_WIDTH];
        let sums = &mut sums[..PAIRS * len];
        for (i, val) in (first..).zip(out.iter_mut()) {
            let [a0, b0] = self.starts[i];
            let wt = &self.weights[2 * w * i..2 * w * (i + 1)];
            let (w1, w2) = wt.split_at(w);
            if a0 + w > m1 {
                // the window wraps around the row's end (a few particles in M₁/w)
                interpolate_wrapped(g, sums, a0, b0, w2, [m1, m2]);
            } else {
                sums.fill(0.0);
                let mut row = b0;
                for &wb in w2 {
                    let line = &g[DOF * row * m1..DOF * (row + 1) * m1];
                    for q in 0..PAIRS {
                        let (lo, sq) = (2 * (m1 * q + a0), &mut sums[len * q..len * (q + 1)]);
                        for (s, &v) in sq.iter_mut().zip(&line[lo..lo + len]) {
                            *s += wb * v;
                        }
                    }
                    row += 1;
                    if row == m2 {
                        row = 0;
                    }
                }
            }
            let mut acc = [0.0; DOF];
            for (q, sq) in sums.chunks_exact(len).enumerate() {
                for (sa, &wa) in sq.chunks_exact(2).zip(w1) {
                    acc[2 * q] += wa * sa[0];
                    acc[2 * q + 1] += wa * sa[1];
                }
            }
            *val = acc;
        }
    }

    /// The forward transforms of every row of the six fields `g`, written transposed into the
    /// spectra (`t[n₁ M₂ + j₂]`, `n₁ < used1`), in parallel over blocks of rows. The fields are
    /// transformed in pairs `(2p, 2p + 1)`, stored as one complex line `z = g_{2p} + i g_{2p+1}`
    /// (the field's layout, so the length-`M₁` complex FFT runs in place on it, no packing):
    /// one FFT gives both real transforms, `Ĝ_{2p}(n) = (Z(n) + Z̄(−n))/2`,
    /// `Ĝ_{2p+1}(n) = −i (Z(n) − Z̄(−n))/2`, unpacked for the retained columns `n₁ < used1`
    /// only, straight into the transposed spectra. (Three complex transforms a row instead of
    /// six real ones with realfft's twiddled post-processing, which is scalar and cost a third
    /// of the row transforms' instructions.) The field is overwritten by its row transforms.
    fn forward_rows(&self, g: &mut [Complex<f64>], spectra: &mut [Vec<Complex<f64>>]) {
        let m1 = self.m[0];
        let zero = Complex::new(0.0, 0.0);
        let plan = &self.plans.fwd1;
        let outs: Vec<SharedSpectrum> = spectra.iter_mut().map(|t| SharedSpectrum(t.as_mut_ptr(), t.len())).collect();
        let outs = &outs;
        g.par_chunks_mut(PAIRS * m1 * ROW_BLOCK).enumerate().for_each_init(
            || vec![zero; plan.get_inplace_scratch_len()],
            |scratch, (k, block)| self.forward_block(block, k * ROW_BLOCK, scratch, outs),
        );
    }

    /// One block of rows of [`Self::forward_rows`] (rows `j0 ..` of the field in `block`; `outs`
    /// the six spectra); an AVX2 build of the same arithmetic when the CPU has it (moves,
    /// additions and halvings only: same bits).
    fn forward_block(
        &self,
        block: &mut [Complex<f64>],
        j0: usize,
        scratch: &mut [Complex<f64>],
        outs: &[SharedSpectrum],
    ) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2 (checked just above).
                unsafe { self.forward_block_avx2(block, j0, scratch, outs) };
                return;
            }
        }
        self.forward_block_any(block, j0, scratch, outs);
    }

    /// [`Self::forward_block_any`] compiled for AVX2.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn forward_block_avx2(
        &self,
        block: &mut [Complex<f64>],
        j0: usize,
        scratch: &mut [Complex<f64>],
        outs: &[SharedSpectrum],
    ) {
        self.forward_block_any(block, j0, scratch, outs);
    }

    /// See [`Self::forward_block`].
    #[inline(always)]
    fn forward_block_any(
        &self,
        lines: &mut [Complex<f64>],
        j0: usize,
        scratch: &mut [Complex<f64>],
        outs: &[SharedSpectrum],
    ) {
        let [m1, m2] = self.m;
        let used1 = self.used1;
        let plan = &self.plans.fwd1;
        let rows = lines.len() / (PAIRS * m1);
        // lines[(PAIRS r + p) M₁ + j₁] = g_{2p} + i g_{2p+1} at (j₁, j₀ + r)
        plan.process_with_scratch(lines, scratch);
        for n1 in 0..used1 {
            let nm = (m1 - n1) % m1;
            for p in 0..PAIRS {
                // SAFETY: entries j₂ ∈ [j0, j0 + rows) of every column belong to this
                // block of rows only; they lie inside the spectrum (n₁ < used1, j₂ < M₂).
                let (ca, cb) =
                    unsafe { (outs[2 * p].range(n1 * m2 + j0, rows), outs[2 * p + 1].range(n1 * m2 + j0, rows)) };
                for (r, (a, b)) in ca.iter_mut().zip(cb.iter_mut()).enumerate() {
                    let o = (PAIRS * r + p) * m1;
                    let (z, w) = (lines[o + n1], lines[o + nm].conj());
                    *a = (z + w) * 0.5;
                    let d = (z - w) * 0.5;
                    *b = Complex::new(d.im, -d.re);
                }
            }
        }
    }

    /// Inverse of [`Self::forward_rows`] (unnormalised): per block of rows, the two real fields
    /// of a pair packed as `Z(n) = Ĝ_{2p}(n) + i Ĝ_{2p+1}(n)` over the whole row (`Z(−n)` from
    /// the Hermitian symmetry of a real field's transform, the pruned columns `n₁ ≥ used1` zero,
    /// the `n₁ = 0` entries taken real) straight into the field's line, and one complex inverse
    /// FFT a pair in place there: its real and imaginary parts are the pair of fields.
    fn inverse_rows(&self, spectra: &[Vec<Complex<f64>>], g: &mut [Complex<f64>]) {
        let m1 = self.m[0];
        let zero = Complex::new(0.0, 0.0);
        let plan = &self.plans.inv1;
        g.par_chunks_mut(PAIRS * m1 * ROW_BLOCK).enumerate().for_each_init(
            || vec![zero; plan.get_inplace_scratch_len()],
            |scratch, (k, block)| self.inverse_block(spectra, k * ROW_BLOCK, scratch, block),
        );
    }

    /// One block of rows of [`Self::inverse_rows`] (rows `j0 ..` of the field, into `block`); an
    /// AVX2 build of the same arithmetic when the CPU has it (moves and additions only: same
    /// bits).
    fn inverse_block(
        &self,
        spectra: &[Vec<Complex<f64>>],
        j0: usize,
        scratch: &mut [Complex<f64>],
        block: &mut [Complex<f64>],
    ) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2 (checked just above).
                unsafe { self.inverse_block_avx2(spectra, j0, scratch, block) };
                return;
            }
        }
        self.inverse_block_any(spectra, j0, scratch, block);
    }

    /// [`Self::inverse_block_any`] compiled for AVX2.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn inverse_block_avx2(
        &self,
        spectra: &[Vec<Complex<f64>>],
        j0: usize,
        scratch: &mut [Complex<f64>],
        block: &mut [Complex<f64>],
    ) {
        self.inverse_block_any(spectra, j0, scratch, block);
    }

    /// See [`Self::inverse_block`].
    #[inline(always)]
    fn inverse_block_any(
        &self,
        spectra: &[Vec<Complex<f64>>],
        j0: usize,
        scratch: &mut [Complex<f64>],
        lines: &mut [Complex<f64>],
    ) {
        let [m1, m2] = self.m;
        let used1 = self.used1;
        let zero = Complex::new(0.0, 0.0);
        let plan = &self.plans.inv1;
        let rows = lines.len() / (PAIRS * m1);
        for line in lines.chunks_exact_mut(m1) {
            line[used1..m1 + 1 - used1].fill(zero);
        }
        for n1 in 0..used1 {
            for p in 0..PAIRS {
                let ca = &spectra[2 * p][n1 * m2 + j0..n1 * m2 + j0 + rows];
                let cb = &spectra[2 * p + 1][n1 * m2 + j0..n1 * m2 + j0 + rows];
                for (r, (&a, &b)) in ca.iter().zip(cb).enumerate() {
                    let o = (PAIRS * r + p) * m1;
                    if n1 == 0 {
                        // the n₁ = 0 entries of a real signal are real (round-off aside)
                        lines[o] = Complex::new(a.re, b.re);
                    } else {
                        lines[o + n1] = Complex::new(a.re - b.im, a.im + b.re);
                        lines[o + m1 - n1] = Complex::new(a.re + b.im, b.re - a.im);
                    }
                }
            }
        }
        plan.process_with_scratch(lines, scratch);
    }

    /// The length-`M₂` FFTs of `plan` over the `used1` columns of every spectrum, in parallel.
    fn columns(&self, spectra: &mut [Vec<Complex<f64>>], plan: &Arc<dyn Fft<f64>>) {
        let m2 = self.m[1];
        let cols = self.used1.div_ceil(2 * rayon::current_num_threads().max(1)).max(1);
        let zero = Complex::new(0.0, 0.0);
        spectra.par_iter_mut().flat_map(|t| t.par_chunks_mut(cols * m2)).for_each_init(
            || vec![zero; plan.get_inplace_scratch_len()],
            |scratch, chunk| plan.process_with_scratch(chunk, scratch),
        );
    }
}

/// `d += w p` entry by entry, four at a time (all four loaded before any is stored, so that the
/// compiler vectorises it: written as one loop it stayed scalar, the field reached through a raw
/// pointer, see [`SharedField`]).
#[inline(always)]
fn add_scaled(d: &mut [f64], w: f64, p: &[f64]) {
    let mut dc = d.chunks_exact_mut(4);
    let mut pc = p.chunks_exact(4);
    for (d4, p4) in (&mut dc).zip(&mut pc) {
        let v: [f64; 4] = std::array::from_fn(|i| d4[i] + w * p4[i]);
        d4.copy_from_slice(&v);
    }
    for (x, &y) in dc.into_remainder().iter_mut().zip(pc.remainder()) {
        *x += w * y;
    }
}

/// The rows of [`SpectralMesh::spread_range_generic`] for a window that wraps around the end of
/// the rows (start `a0`, first row `b0`, row weights `w2`, products `prod` of the three lines,
/// `M₂` rows): the same additions entry by entry, the column index wrapped. Kept out of line so
/// that the common path is not burdened with its set-up.
#[inline(never)]
fn spread_wrapped(shared: &SharedField, prod: &[f64], a0: usize, b0: usize, w2: &[f64], m2: usize) {
    let m1 = shared.m1;
    let len = prod.len() / PAIRS;
    let mut row = b0;
    for &wb in w2 {
        // SAFETY: as in `spread_range_generic`.
        let line = unsafe { shared.row(row) };
        for (q, pq) in prod.chunks_exact(len).enumerate() {
            let lq = &mut line[2 * m1 * q..2 * m1 * (q + 1)];
            let (head, tail) = pq.split_at(2 * (m1 - a0));
            for (d, &p) in lq[2 * a0..].iter_mut().zip(head) {
                *d += wb * p;
            }
            for (d, &p) in lq.iter_mut().zip(tail) {
                *d += wb * p;
            }
        }
        row = if row + 1 == m2 { 0 } else { row + 1 };
    }
}

/// The partial sums of [`SpectralMesh::interpolate_generic`] for a window that wraps around the
/// end of the rows (see [`spread_wrapped`]): `sums` set to `Σ_b φ(b) g(b, a)` line by line, in
/// the same order as the common path.
#[inline(never)]
fn interpolate_wrapped(g: &[f64], sums: &mut [f64], a0: usize, b0: usize, w2: &[f64], m: [usize; 2]) {
    let [m1, m2] = m;
    let len = sums.len() / PAIRS;
    sums.fill(0.0);
    let mut row = b0;
    for &wb in w2 {
        let line = &g[DOF * row * m1..DOF * (row + 1) * m1];
        for (q, sq) in sums.chunks_exact_mut(len).enumerate() {
            let lq = &line[2 * m1 * q..2 * m1 * (q + 1)];
            let (head, tail) = sq.split_at_mut(2 * (m1 - a0));
            for (s, &v) in head.iter_mut().zip(&lq[2 * a0..]) {
                *s += wb * v;
            }
            for (s, &v) in tail.iter_mut().zip(lq) {
                *s += wb * v;
            }
        }
        row = if row + 1 == m2 { 0 } else { row + 1 };
    }
}

/// For a window of `W` points starting at column `a0` that wraps around the end of a row of
/// `M₁ = m1` points: the offsets (in reals, within one complex line) of the two points of each
/// of the `⌊W/2⌋` registers of [`SpectralMesh::spread_range_fma_w`] and of its odd last point.
/// A register's points are adjacent (`o[1] = o[0] + 2`) except the one that straddles the end.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn wrapped_offsets<const W: usize>(a0: usize, m1: usize) -> ([[usize; 2]; MAX_WIDTH / 2], usize) {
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
unsafe fn paired_weights<const W: usize>(w1: *const f64) -> [std::arch::x86_64::__m256d; MAX_WIDTH / 2] {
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
unsafe fn load_pair(base: *const f64, o: [usize; 2]) -> std::arch::x86_64::__m256d {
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
unsafe fn store_pair(base: *mut f64, o: [usize; 2], v: std::arch::x86_64::__m256d) {
    use std::arch::x86_64::*;
    if o[1] == o[0] + 2 {
        _mm256_storeu_pd(base.add(o[0]), v);
    } else {
        _mm_storeu_pd(base.add(o[0]), _mm256_castpd256_pd128(v));
        _mm_storeu_pd(base.add(o[1]), _mm256_extractf128_pd::<1>(v));
    }
}

/// Particles ahead (in mesh order) whose entries of the particle-ordered `x` or `y` are
/// prefetched while spreading or adding the interpolated values (the mesh order visits `x`, `y`
/// in a scattered order, and at N = 10⁵ two thirds of the spreading's time was that load's miss).
const PREFETCH_AHEAD: usize = 8;

/// Hints the CPU to fetch the six entries of particle `p` of the 6N-vector at `base` into the
/// cache (both cache lines they may span). No effect on any value: a prefetch never faults and
/// the address is only computed (wrapping), never dereferenced.
#[inline(always)]
fn prefetch_particle(base: *const f64, p: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let at = base.wrapping_add(DOF * p);
        // SAFETY: `_mm_prefetch` (SSE, part of x86_64) is a hint; it has no architectural
        // effect and does not fault on any address.
        unsafe {
            _mm_prefetch(at.cast::<i8>(), _MM_HINT_T0);
            _mm_prefetch(at.wrapping_add(DOF - 1).cast::<i8>(), _MM_HINT_T0);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (base, p);
}

/// Whether the CPU has AVX2 and FMA (the register kernels of spreading and interpolation).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn has_avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// Most mesh points along either axis: a mode's `(n₁, n₂)`, `|n| ≤ M/2`, is stored in `i16`
/// ([`Mode`]), so `M ≤ 2·32767 − 1` (far beyond any square cell: `MAX_MESH_POINTS` of the
/// solver allows 4096², so only a very elongated cell reaches it; the solver refuses it first).
pub const MAX_MESH_SIDE: usize = 2 * i16::MAX as usize - 1;

/// Pairs of real fields packed into one complex row transform (`DOF / 2`).
const PAIRS: usize = DOF / 2;

/// Rows a task transforms at a time in [`SpectralMesh::forward_rows`] and
/// [`SpectralMesh::inverse_rows`].
const ROW_BLOCK: usize = 16;

/// Widest ES window ([`EsWindow::for_tolerance`] clamps at 16 points).
const MAX_WIDTH: usize = 16;

/// Particles a task interpolates at a time in [`SpectralMesh::apply_add`].
const INTERP_CHUNK: usize = 256;

/// Strips of [`SpectralMesh::spread`]: at most this many (even), at least two row bands each.
const MAX_STRIPS: usize = 64;

/// The field shared by the strips of one colour in [`SpectralMesh::spread`] (they write
/// disjoint rows: the borrow checker cannot see that the rows of a strip, wrapped, are disjoint
/// from another's, so the rows are handed out through a raw pointer), with the per-row flags of
/// the rows zeroed so far in this apply (a row is zeroed when first handed out: spreading needs
/// no separate zeroing pass over the whole field, and the row is in cache when the windows add
/// into it).
struct SharedField {
    /// The field's reals (`2 PAIRS M₁` a row).
    data: *mut f64,
    /// Rows `M₂`.
    rows: usize,
    /// Points a row `M₁`.
    m1: usize,
    /// `M₂` flags: row zeroed yet.
    zeroed: *mut bool,
}

// SAFETY: the pointers are used only for disjoint rows by concurrent tasks (see `spread`).
unsafe impl Sync for SharedField {}

impl SharedField {
    /// Shares the field `g` (`PAIRS M₁` complex points a row) and its row flags `zeroed`.
    fn new(g: &mut [Complex<f64>], zeroed: &mut [bool], m1: usize) -> Self {
        let rows = zeroed.len();
        assert_eq!(g.len(), PAIRS * m1 * rows);
        Self { data: g.as_mut_ptr().cast::<f64>(), rows, m1, zeroed: zeroed.as_mut_ptr() }
    }

    /// Row `row` (`DOF M₁` reals: three complex lines) as a mutable slice, zeroed first if this
    /// is the first time it is handed out.
    ///
    /// # Safety
    /// No other live reference may cover the row or its flag.
    #[allow(clippy::mut_from_ref)]
    unsafe fn row(&self, row: usize) -> &mut [f64] {
        assert!(row < self.rows);
        let len = DOF * self.m1;
        // `Complex<f64>` is `#[repr(C)]` `{ re, im }`: the field is `2 PAIRS M₁ M₂` reals
        let line = std::slice::from_raw_parts_mut(self.data.add(len * row), len);
        let zeroed = &mut *self.zeroed.add(row);
        if !*zeroed {
            line.fill(0.0);
            *zeroed = true;
        }
        line
    }
}

/// The reals `(re, im, re, im, …)` of complex numbers.
fn reals(z: &[Complex<f64>]) -> &[f64] {
    // SAFETY: `Complex<f64>` is `#[repr(C)]` `{ re: f64, im: f64 }` (num-complex documents it),
    // so `z` is `2 len` contiguous, aligned `f64`, borrowed for as long as `z`.
    unsafe { std::slice::from_raw_parts(z.as_ptr().cast::<f64>(), 2 * z.len()) }
}

/// The 6N-vector `y` of [`SpectralMesh::apply_add`] shared by the interpolation's chunks (each
/// adds to the particles of its chunk of mesh order, disjoint since `order` is a permutation).
struct SharedTargets(*mut f64, usize);

// SAFETY: the pointer is used only for disjoint particles by concurrent tasks (see `apply_add`).
unsafe impl Sync for SharedTargets {}

impl SharedTargets {
    /// The six entries of particle `p`.
    ///
    /// # Safety
    /// No other live reference may cover them.
    #[allow(clippy::mut_from_ref)]
    unsafe fn particle(&self, p: usize) -> &mut [f64] {
        assert!(DOF * (p + 1) <= self.1);
        std::slice::from_raw_parts_mut(self.0.add(DOF * p), DOF)
    }
}

/// One spectrum written by the row blocks of [`SpectralMesh::forward_rows`] (each block owns the
/// entries of its rows in every column: strided, hence a raw pointer).
struct SharedSpectrum(*mut Complex<f64>, usize);

// SAFETY: the pointer is used only for disjoint ranges by concurrent tasks (see `forward_rows`).
unsafe impl Sync for SharedSpectrum {}

impl SharedSpectrum {
    /// Entries `lo .. lo + len` as a mutable slice.
    ///
    /// # Safety
    /// No other live reference may cover the range.
    #[allow(clippy::mut_from_ref)]
    unsafe fn range(&self, lo: usize, len: usize) -> &mut [Complex<f64>] {
        assert!(lo + len <= self.1);
        std::slice::from_raw_parts_mut(self.0.add(lo), len)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sparse scene on a sheared cell (most mesh rows touched by no window, one particle at
    /// each wrap of the rows and columns): an apply in a workspace that holds the fields of an
    /// earlier apply gives the bits of one in a fresh workspace (the rows no window touches are
    /// zeroed, the rows are zeroed when first spread into), and renumbering the particles
    /// renumbers the result (the sources are read, the results added, through `order`) up to
    /// the round-off of the changed order of the sums.
    #[test]
    fn reused_workspace_and_renumbering_give_the_same_result() {
        let lattice = Lattice::new([24.0, 0.0], [5.0, 22.0]).unwrap();
        let kernel = Q2dKernel::new(0.35, 3.0);
        let window = EsWindow::for_tolerance(1e-5, 2.0);
        let mesh_of = |pos: &[[f64; 2]]| {
            let mut mesh = SpectralMesh::new(&lattice, [64, 60], window.clone(), &kernel, 3.0);
            mesh.set_positions(pos);
            mesh
        };
        // fractional (0.999, 0.5), (0.3, 0.9995), (0.0004, 0.0002), (0.5, 0.25), (0.52, 0.26)
        let pos: Vec<[f64; 2]> = [[0.999, 0.5], [0.3, 0.9995], [0.0004, 0.0002], [0.5, 0.25], [0.52, 0.26]]
            .iter()
            .map(|s| [s[0] * 24.0 + s[1] * 5.0, s[1] * 22.0])
            .collect();
        let n = pos.len();
        let x: Vec<f64> = (0..DOF * n).map(|i| ((i * 7919) % 13) as f64 / 13.0 - 0.4).collect();
        let x_other: Vec<f64> = x.iter().map(|v| 3.0 - 2.0 * v).collect();
        let mesh = mesh_of(&pos);
        let mut fresh = vec![0.0; DOF * n];
        mesh.apply_add(&x, &mut fresh, &mut MeshWorkspace::default());
        assert!(fresh.iter().all(|v| v.is_finite()) && fresh.iter().any(|&v| v != 0.0));
        let mut ws = MeshWorkspace::default();
        let mut scrap = vec![0.0; DOF * n];
        mesh.apply_add(&x_other, &mut scrap, &mut ws);
        let mut reused = vec![0.0; DOF * n];
        mesh.apply_add(&x, &mut reused, &mut ws);
        assert_eq!(fresh, reused);
        // the particles numbered backwards
        let rev: Vec<[f64; 2]> = pos.iter().rev().copied().collect();
        let x_rev: Vec<f64> = x.chunks(DOF).rev().flatten().copied().collect();
        let mut y_rev = vec![0.0; DOF * n];
        mesh_of(&rev).apply_add(&x_rev, &mut y_rev, &mut MeshWorkspace::default());
        let scale = fresh.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (a, b) in fresh.chunks(DOF).rev().flatten().zip(&y_rev) {
            assert!((a - b).abs() <= 1e-14 * scale, "{a} vs {b}");
        }
    }

    /// The AVX2 + FMA register kernels of spreading and interpolation against the portable
    /// loops, for even and odd window widths, on a sheared 64 × 60 mesh with windows wrapping
    /// around both axes: every field point and every interpolated value agrees to the round-off
    /// of its sum, `|Δ| ≤ 16 ε Σ|terms|` (the terms' absolute values spread or interpolated by the
    /// portable loops).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn fused_kernels_match_the_portable_loops_to_round_off() {
        if !has_avx2_fma() {
            return;
        }
        let lattice = Lattice::new([24.0, 0.0], [5.0, 22.0]).unwrap();
        let kernel = Q2dKernel::new(0.35, 3.0);
        let [m1, m2] = [64, 60];
        let n = 300;
        let frac: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                let h = |k: usize| ((i * 7919 + k * 104_729) % 10_007) as f64 / 10_007.0;
                // every tenth particle within a window of the rows' and columns' ends
                if i % 10 == 0 {
                    [1.0 - 0.05 * h(1), 0.03 * h(2)]
                } else {
                    [h(1), h(2)]
                }
            })
            .collect();
        let pos: Vec<[f64; 2]> = frac.iter().map(|s| [s[0] * 24.0 + s[1] * 5.0, s[1] * 22.0]).collect();
        let x: Vec<f64> = (0..DOF * n).map(|i| ((i * 7919) % 13) as f64 / 13.0 - 0.4).collect();
        let x_abs: Vec<f64> = x.iter().map(|v| v.abs()).collect();
        let g: Vec<f64> = (0..DOF * m1 * m2).map(|i| ((i * 6151) % 17) as f64 / 17.0 - 0.45).collect();
        let g_abs: Vec<f64> = g.iter().map(|v| v.abs()).collect();
        let eps = 16.0 * f64::EPSILON;
        for w in [3, 6, 7] {
            let window = EsWindow::new(w, EsWindow::default_beta(w, 1.5));
            let mut mesh = SpectralMesh::new(&lattice, [m1, m2], window, &kernel, 3.0);
            mesh.set_positions(&pos);
            // wrapped windows with a register straddling the row's end and without
            for parity in 0..2 {
                let wraps = |i: usize| mesh.starts[i][0] + w > m1 && (m1 - mesh.starts[i][0]) % 2 == parity;
                assert!((0..n).any(wraps), "w = {w}: no window wraps the rows with parity {parity}");
            }
            let spread_with = |x: &[f64], fused: bool| {
                let mut field = vec![Complex::new(f64::NAN, 0.0); PAIRS * m1 * m2];
                let mut zeroed = vec![false; m2];
                let shared = SharedField::new(&mut field, &mut zeroed, m1);
                if fused {
                    // SAFETY: the CPU has AVX2 and FMA (checked at the top).
                    unsafe { mesh.spread_range_fma(x, 0..n, &shared) };
                } else {
                    mesh.spread_range_any(x, 0..n, &shared);
                }
                for (row, &z) in field.chunks_mut(PAIRS * m1).zip(&zeroed) {
                    if !z {
                        row.fill(Complex::new(0.0, 0.0));
                    }
                }
                reals(&field).to_vec()
            };
            let (fused, plain, bound) = (spread_with(&x, true), spread_with(&x, false), spread_with(&x_abs, false));
            assert!(plain.iter().any(|&v| v != 0.0));
            for (j, ((a, b), t)) in fused.iter().zip(&plain).zip(&bound).enumerate() {
                assert!((a - b).abs() <= eps * t, "w = {w}, spread, entry {j}: {a} vs {b}");
            }
            let interp_with = |g: &[f64], fused: bool| {
                let mut out = vec![[0.0; DOF]; n];
                if fused {
                    // SAFETY: as above.
                    unsafe { mesh.interpolate_fma(g, 0, &mut out) };
                } else {
                    mesh.interpolate_any(g, 0, &mut out);
                }
                out.concat()
            };
            let (fused, plain, bound) = (interp_with(&g, true), interp_with(&g, false), interp_with(&g_abs, false));
            for (j, ((a, b), t)) in fused.iter().zip(&plain).zip(&bound).enumerate() {
                assert!((a - b).abs() <= eps * t, "w = {w}, interpolation, value {j}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn two_modes_at_once_give_the_bits_of_one_at_a_time() {
        let kern = Q2dKernel::new(0.4, 3.0);
        let (ka, kb) = ([0.31, -0.17], [-1.2, 0.45]);
        let (aa, ab) = (kern.radial(0.35), kern.radial(1.28));
        let sa: [Complex<f64>; DOF] = std::array::from_fn(|p| Complex::new(0.3 + p as f64, 1.0 - 0.7 * p as f64));
        let sb: [Complex<f64>; DOF] = std::array::from_fn(|p| Complex::new(-0.2 * p as f64, 0.9 + 0.1 * p as f64));
        let k = [0, 1].map(|d| [ka[d], ka[d], kb[d], kb[d]]);
        let a: [[f64; 4]; 6] = std::array::from_fn(|c| [aa[c], aa[c], ab[c], ab[c]]);
        let s: [[f64; 4]; DOF] = std::array::from_fn(|f| [sa[f].re, sa[f].im, sb[f].re, sb[f].im]);
        let (oa, ob) = (mode_multiply(ka, &aa, &sa), mode_multiply(kb, &ab, &sb));
        let check = |o: [[f64; 4]; DOF], path: &str, [oa, ob]: [[Complex<f64>; DOF]; 2]| {
            for f in 0..DOF {
                assert_eq!([o[f][0], o[f][1]], [oa[f].re, oa[f].im], "{path}: field {f}, first mode");
                assert_eq!([o[f][2], o[f][3]], [ob[f].re, ob[f].im], "{path}: field {f}, second mode");
            }
        };
        let o = mode_multiply_lanes(k.map(Lanes::<4>), &a.map(Lanes::<4>), &s.map(Lanes::<4>));
        check(o.map(|v| v.0), "generic", [oa, ob]);
        #[cfg(target_arch = "x86_64")]
        {
            if has_avx2_fma() {
                // the fused family: a pair in `Avx4` against one mode at a time in `Fma2`
                let one = |k: [f64; 2], a: &[f64; 6], s: &[Complex<f64>; DOF]| {
                    let s = s.map(|z| Fma2::from_array([z.re, z.im, 0.0, 0.0]));
                    mode_multiply_lanes(k.map(Fma2::splat), &a.map(Fma2::splat), &s).map(|v| {
                        let v = v.to_array();
                        Complex::new(v[0], v[1])
                    })
                };
                let (fa, fb) = (one(ka, &aa, &sa), one(kb, &ab, &sb));
                let o =
                    mode_multiply_lanes(k.map(Avx4::from_array), &a.map(Avx4::from_array), &s.map(Avx4::from_array));
                check(o.map(Avx4::to_array), "AVX2 + FMA", [fa, fb]);
                // and the fused single mode differs from the portable one in round-off only
                let scale = oa.iter().chain(&ob).fold(0.0f64, |m, z| m.max(z.norm()));
                for (x, y) in fa.iter().chain(&fb).zip(oa.iter().chain(&ob)) {
                    assert!((x - y).norm() <= 1e-14 * scale, "fused {x} vs portable {y}");
                }
            }
        }
    }

    #[test]
    fn mode_multiply_matches_the_full_block() {
        let kern = Q2dKernel::new(0.4, 3.0);
        for k in [[0.3, -0.1], [1.2, 0.7], [-0.05, 2.1], [2.0, 0.0], [0.0, -0.9]] {
            let c = kern.block(k);
            let scale = c.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
            let s: [Complex<f64>; DOF] =
                std::array::from_fn(|p| Complex::new(0.3 + p as f64, 1.0 - 0.7 * p as f64 * p as f64));
            let o = mode_multiply(k, &kern.radial((k[0] * k[0] + k[1] * k[1]).sqrt()), &s);
            for q in 0..DOF {
                let mut r = Complex::new(0.0, 0.0);
                for p in 0..DOF {
                    let v = s[p] * c[q][p];
                    r += if is_imaginary(q, p) { Complex::new(-v.im, v.re) } else { v };
                }
                assert!((r - o[q]).norm() < 1e-13 * scale * 40.0, "k = {k:?} q = {q}: {r} vs {}", o[q]);
            }
        }
    }
}
