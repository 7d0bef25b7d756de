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

#[cfg(target_arch = "x86_64")]
mod avx2;
mod lanes;
mod portable;

#[cfg(target_arch = "x86_64")]
use crate::cpu::has_avx2_fma;
use lanes::*;
use portable::{prefetch_particle, PREFETCH_AHEAD};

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

/// The square roots of the multipliers of a mesh's retained modes ([`SpectralMesh::wave_roots`]).
#[derive(Clone, Debug, Default)]
pub struct WaveRoots {
    /// Per retained mode (in the mesh's order), `(C/(M₁M₂))^{1/2}` of [`mode_root`].
    roots: Vec<[[f64; DOF]; DOF]>,
    /// Eigenvalues below zero (round-off), clipped.
    pub clipped: usize,
    /// The smallest eigenvalue of a mode's multiplier relative to its largest.
    pub smallest_relative_eigenvalue: f64,
}

/// The symmetric square root of `C/points`, `C` the real symmetric form `J* Ĝ J` of a mode's
/// block coefficients `c` (`q2d::BlockCoefficients`: `Ĝ_qp = c_qp`, or `i c_qp` between a
/// force-kind and a couplet-kind index), with the count of its negative eigenvalues (clipped to
/// zero) and its smallest eigenvalue relative to the largest.
fn mode_root(c: &super::q2d::BlockCoefficients, points: f64) -> ([[f64; DOF]; DOF], usize, f64) {
    // (J* Ĝ J)_qp = conj(j_q) Ĝ_qp j_p with j = (1, 1, i, i, i, i): −c_qp for q < 2 ≤ p, c_qp else
    let entry = |q: usize, p: usize| if q < 2 && p >= 2 { -c[q][p] } else { c[q][p] };
    let m = faer::Mat::from_fn(DOF, DOF, |q, p| 0.5 * (entry(q, p) + entry(p, q)) / points);
    let Ok(eig) = m.self_adjoint_eigen(faer::Side::Lower) else {
        return ([[f64::NAN; DOF]; DOF], DOF, f64::NAN);
    };
    let (z, lam) = (eig.U(), eig.S());
    let largest = (0..DOF).map(|k| lam[k]).fold(0.0f64, f64::max);
    let smallest = (0..DOF).map(|k| lam[k]).fold(f64::INFINITY, f64::min);
    let mut root = [[0.0; DOF]; DOF];
    let mut clipped = 0;
    for k in 0..DOF {
        if lam[k] < 0.0 {
            clipped += 1;
            continue;
        }
        let sq = lam[k].sqrt();
        for (q, row) in root.iter_mut().enumerate() {
            for (p, v) in row.iter_mut().enumerate() {
                *v += z[(q, k)] * sq * z[(p, k)];
            }
        }
    }
    (root, clipped, smallest / largest)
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
        let mut timing = MeshTiming::default();
        let zero = Complex::new(0.0, 0.0);
        ws.spectra.resize_with(DOF, Vec::new);
        let MeshWorkspace { fields, zeroed, .. } = &mut *ws;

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
        self.transform_back(y, ws, &mut timing, |lo, part| self.multiply(lo, part));
        timing
    }

    /// Stages 2–5 of [`Self::apply_add`] on the six fields in `ws`: forward FFT, `multiply`
    /// (in place on the pieces of the six spectra starting at an index, every entry that is not
    /// a retained mode zeroed), inverse FFT, interpolation added to `y`.
    fn transform_back<F>(&self, y: &mut [f64], ws: &mut MeshWorkspace, timing: &mut MeshTiming, multiply: F)
    where
        F: Fn(usize, &mut [&mut [Complex<f64>]]) + Sync,
    {
        let n = self.starts.len();
        let m2 = self.m[1];
        let used1 = self.used1;
        let zero = Complex::new(0.0, 0.0);
        let MeshWorkspace { fields, spectra, .. } = ws;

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
        parts.into_par_iter().enumerate().for_each(|(k, mut part)| multiply(k * block, &mut part));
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
    }

    /// Normals a wave-space sample takes ([`Self::sample_add`]): six real fields on the mesh.
    pub fn sample_normals(&self) -> usize {
        DOF * self.m[0] * self.m[1]
    }

    /// `y += B ζ` for standard normals `ζ` ([`Self::sample_normals`] of them: six real white
    /// fields on the mesh), with `B Bᵀ` exactly the operator of [`Self::apply_add`]: that
    /// operator is `S* G S` (`S` the spreading, its adjoint the interpolation) with `G` the
    /// mesh convolution whose multiplier at a retained mode is `Ĝ₂D(k)/(A φ̂₁² φ̂₂²)`, positive
    /// semi-definite at every `k` (a `k_z` integral of the screened Oseen kernel between the
    /// moments' force densities, `B^UC² = B^UF B^DC`: `crate::screening`), so
    /// `B = S* G^{1/2}`, `G^{1/2}` the convolution by the mode-wise square root of the
    /// multiplier divided by `M₁M₂` (the transforms are unnormalised). The positively split
    /// Ewald sampling of Fiore, Balboa Usabiaga, Donev & Swan (2017), here in quasi-2D: no
    /// iteration on the wave part. The square root per mode: `Ĝ = J C J*` with
    /// `J = diag(1, 1, i, i, i, i)` and `C` real symmetric, `C^{1/2}` by its eigenvectors,
    /// eigenvalues below zero (round-off) clipped and counted.
    pub fn sample_add(&self, roots: &WaveRoots, normals: &[f64], y: &mut [f64], ws: &mut MeshWorkspace) -> MeshTiming {
        let n = self.starts.len();
        assert!(normals.len() == self.sample_normals() && y.len() == DOF * n);
        assert!(roots.roots.len() == self.modes.len(), "the roots of another mesh");
        let mut timing = MeshTiming::default();
        ws.spectra.resize_with(DOF, Vec::new);
        ws.fields.clear();
        ws.fields.extend(normals.chunks_exact(2).map(|z| Complex::new(z[0], z[1])));
        let roots = &roots.roots;
        let modes = &self.modes;
        self.transform_back(y, ws, &mut timing, |lo, part| {
            let zero = Complex::new(0.0, 0.0);
            let len = part[0].len();
            let first = modes.partition_point(|md| (md.idx as usize) < lo);
            let last = modes.partition_point(|md| (md.idx as usize) < lo + len);
            let mut cursor = 0;
            for (md, root) in modes[first..last].iter().zip(&roots[first..last]) {
                let i = md.idx as usize - lo;
                for piece in part.iter_mut() {
                    piece[cursor..i].fill(zero);
                }
                // t = J* s, u = C^{1/2} t, o = J u
                let t: [Complex<f64>; DOF] =
                    std::array::from_fn(
                        |q| if q < 2 { part[q][i] } else { Complex::new(part[q][i].im, -part[q][i].re) },
                    );
                for q in 0..DOF {
                    let u: Complex<f64> = (0..DOF).map(|p| t[p] * root[q][p]).sum();
                    part[q][i] = if q < 2 { u } else { Complex::new(-u.im, u.re) };
                }
                cursor = i + 1;
            }
            for piece in part.iter_mut() {
                piece[cursor..].fill(zero);
            }
        });
        timing
    }

    /// The mode-wise square roots [`Self::sample_add`] multiplies by (the cell's and the
    /// mesh's: positions do not enter), computed in parallel.
    pub fn wave_roots(&self) -> WaveRoots {
        let points = (self.m[0] * self.m[1]) as f64;
        let all: Vec<([[f64; DOF]; DOF], usize, f64)> = self
            .modes
            .par_iter()
            .map(|md| mode_root(&super::q2d::assemble_block(self.wave_vector(md.n), &md.a), points))
            .collect();
        WaveRoots {
            clipped: all.iter().map(|r| r.1).sum(),
            smallest_relative_eigenvalue: all.iter().map(|r| r.2).fold(f64::INFINITY, f64::min),
            roots: all.into_iter().map(|r| r.0).collect(),
        }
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
            if crate::cpu::has_avx2() {
                // SAFETY: the CPU has AVX2 (checked just above).
                unsafe { self.forward_block_avx2(block, j0, scratch, outs) };
                return;
            }
        }
        self.forward_block_any(block, j0, scratch, outs);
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
            if crate::cpu::has_avx2() {
                // SAFETY: the CPU has AVX2 (checked just above).
                unsafe { self.inverse_block_avx2(spectra, j0, scratch, block) };
                return;
            }
        }
        self.inverse_block_any(spectra, j0, scratch, block);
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
