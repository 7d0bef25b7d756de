//! Quasi-2D Ewald summation of the FTS mobility for a doubly periodic monolayer (theory.md §3).
//!
//! The 3D Fourier kernels `B(K)` are split with Hasimoto's screening (Fiore & Swan 2019 form)
//! `H(K) = (1 + K²/4ξ²) e^{−K²/4ξ²} / K²` into a wave part `H·(Faxén factors)` and a real part
//! `(1/K² − H)·(Faxén factors)`:
//!
//! * **real space**: `M_real(r) = M_full(r) − M_wave3D(r)` summed over 2D images within `r_c`;
//!   `M_wave3D` comes from the radial derivatives
//!   `ψ_m(r) = ((−1)^m / 2π²) ∫₀^∞ K^{2m} B(K) j_m(Kr)/(Kr)^m dK` (exact Hankel transforms,
//!   evaluated by panel Gauss–Legendre), smooth down to `r = 0` for the self term;
//! * **wave space**: `(1/A) Σ_{k≠0} e^{ik·ρ} Ĝ₂D(k)` with `Ĝ₂D(k) = (1/2π) ∫ dk_z Ĝ₃D(k, k_z)`,
//!   the fluid's `z` integrated analytically away (numerically here, by the substitution
//!   `k_z = k sinh t` that resolves the `1/K²` peak at small `k`);
//! * **k = 0**: the velocity of a periodic monolayer due to a net force per cell diverges (theory.md
//!   §3), so only force-free problems are physical. The divergent `1/(2k)` part of the `k → 0`
//!   limit is dropped and its ξ-dependent finite part kept,
//!   `X = (1/πA) ∫₀^∞ [B^UF_wave(t) − 1/t²] dt` on the in-plane translational block of every pair.
//!   This makes the matrix itself independent of ξ; it is the "finite part" convention for the
//!   uniform mode, and has no effect on any problem whose far-field forces sum to zero.

use super::kernel::{fourier_block, free_space_derivatives, pair_block, self_block, KernelDerivatives};
use crate::chebyshev::ChebTable;
use crate::lattice::Lattice;
use crate::quadrature::PanelRule;
pub use crate::screening::{screening, wave_kernels};
use crate::sector::DOF;
use crate::special::bessel_j_over_xm;
use faer::Mat;
use rayon::prelude::*;
use std::f64::consts::PI;
use std::time::Instant;

/// The splitting parameter and cut-offs of the Ewald sum (lengths in units of `a`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EwaldParameters {
    /// Splitting parameter ξ (1/length). The result does not depend on it.
    pub xi: f64,
    /// Real-space cut-off `r_c`: images with `|ρ + n| ≥ r_c` are left out.
    pub real_cutoff: f64,
    /// Wave-space cut-off: reciprocal vectors with `|k| ≥ k_max` are left out.
    pub wave_cutoff: f64,
}

impl EwaldParameters {
    /// Cut-offs that reach round-off (≈1e-16 relative) for a given ξ: the real-space kernel
    /// decays like `exp(−ξ²(r − 2a)²)`, the wave-space one like `k² exp(−k²/4ξ²)`.
    pub fn with_xi(xi: f64) -> Self {
        Self { xi, real_cutoff: 2.0 + 6.6 / xi, wave_cutoff: 2.0 * xi * 46f64.sqrt() }
    }

    /// A ξ that balances real- and wave-space work for a cell of area `A`: `ξ = 6/√A`
    /// (about 4 real-space images per pair against `≈ 500` reciprocal vectors).
    pub fn for_lattice(lattice: &Lattice) -> Self {
        Self::with_xi(6.0 / lattice.area().sqrt())
    }
}

/// One reciprocal vector and its (real, imaginary) 6×6 q2D block divided by the cell area.
type WaveTerm = ([f64; 2], [[f64; DOF]; DOF], [[f64; DOF]; DOF]);

/// The Ewald decomposition for one lattice and one ξ: everything that does not depend on the
/// particle positions, precomputed.
pub struct QuasiTwoDEwald {
    lattice: Lattice,
    params: EwaldParameters,
    /// Gauss–Legendre nodes in K with the factors `w K^{2m} B(K) (−1)^m/(2π²)` for each kernel.
    radial_nodes: Vec<f64>,
    radial_weights: Vec<[[f64; 5]; 3]>,
    /// Reciprocal vectors and their (real, imaginary) 6×6 blocks, already divided by the area.
    wave: Vec<WaveTerm>,
    /// The k = 0 finite part on the translational block.
    k0: f64,
    self_wave: KernelDerivatives,
    /// Chebyshev table of the wave-space derivatives `ψ_m^wave(r)` on `[2a, r_c]` (`None` when
    /// `r_c ≤ 2a`: no pair image reaches the table range).
    wave_table: Option<ChebTable<N_TABULATED>>,
}

/// Upper-triangle entries `(q, p)` of a 6×6 block between like slots (both translational,
/// `q, p < 2`, or both gradient-type, `q, p ≥ 2`): real in the wave sum.
const SAME: [(usize, usize); N_SAME] =
    [(0, 0), (0, 1), (1, 1), (2, 2), (2, 3), (2, 4), (2, 5), (3, 3), (3, 4), (3, 5), (4, 4), (4, 5), (5, 5)];
const N_SAME: usize = 13;
/// Entries `(q, p)`, `q < 2 ≤ p`, across the two kinds of slot: imaginary in the wave sum.
const CROSS: [(usize, usize); N_CROSS] = [(0, 2), (0, 3), (0, 4), (0, 5), (1, 2), (1, 3), (1, 4), (1, 5)];
const N_CROSS: usize = 8;

/// Number of tabulated radial functions: `ψ_m`, `m = 1..=4`, of the three generating functions
/// (UF, UC, DC), in that order.
pub const N_TABULATED: usize = 12;

/// Chebyshev nodes per panel of the real-space table ([`QuasiTwoDEwald::real_derivatives`]).
pub const REAL_TABLE_DEGREE: usize = 20;

/// Smallest centre distance of the real-space table (contact, `2a`); closer images (only
/// overlapping ones) are evaluated by the exact quadrature.
pub const REAL_TABLE_R_MIN: f64 = 2.0;

/// Panel width of the real-space table for splitting parameter ξ: `0.4/ξ`. Only the wave part
/// `ψ_m^wave` is tabulated (the free-space part is exact): it is band-limited by the screening
/// `e^{−K²/4ξ²}`, smooth on the scale `1/ξ` for `r ≲ 1/ξ` and beyond following the power laws
/// `r^{1−2m}` of the free kernel, smooth on the scale `r`. With [`REAL_TABLE_DEGREE`] nodes a panel
/// both are resolved to about 1e-15 (measured in `tests/farfield_periodic.rs`), and the table has
/// `6.6/0.4 ≈ 17` panels whatever ξ.
pub fn real_table_panel_width(xi: f64) -> f64 {
    0.4 / xi
}

fn pack(d: &KernelDerivatives) -> [f64; N_TABULATED] {
    let mut out = [0.0; N_TABULATED];
    out[0..4].copy_from_slice(&d.uf[1..5]);
    out[4..8].copy_from_slice(&d.uc[1..5]);
    out[8..12].copy_from_slice(&d.dc[1..5]);
    out
}

fn unpack(v: &[f64; N_TABULATED]) -> KernelDerivatives {
    let mut d = KernelDerivatives::default();
    d.uf[1..5].copy_from_slice(&v[0..4]);
    d.uc[1..5].copy_from_slice(&v[4..8]);
    d.dc[1..5].copy_from_slice(&v[8..12]);
    d
}

/// The radial Hankel-transform quadrature of the wave-space derivatives at `r` (see
/// [`QuasiTwoDEwald::wave_derivatives`]).
fn wave_quadrature(nodes: &[f64], weights: &[[[f64; 5]; 3]], r: f64) -> KernelDerivatives {
    let mut out = KernelDerivatives::default();
    for (&k, wts) in nodes.iter().zip(weights) {
        let j = bessel_j_over_xm(k * r);
        for m in 1..5 {
            out.uf[m] += wts[0][m] * j[m];
            out.uc[m] += wts[1][m] * j[m];
            out.dc[m] += wts[2][m] * j[m];
        }
    }
    out
}

/// Wall-clock seconds of the phases of one dense periodic assembly
/// ([`QuasiTwoDEwald::mobility_matrix`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AssemblyTimes {
    /// The wave-space sum over all pairs (reciprocal vectors × pairs).
    pub wave_seconds: f64,
    /// The real-space sum over all pair images (tabulated radial functions, 6×6 pair blocks).
    pub real_seconds: f64,
    /// Filling the lower triangle from the upper one.
    pub mirror_seconds: f64,
}

impl QuasiTwoDEwald {
    /// Precomputes the radial quadrature, the reciprocal-space blocks and the `k = 0` term; the
    /// real-space table with [`REAL_TABLE_DEGREE`] nodes a panel (≈ 1e-15, for the dense reference).
    pub fn new(lattice: Lattice, params: EwaldParameters) -> Self {
        Self::with_real_table_degree(lattice, params, REAL_TABLE_DEGREE)
    }

    /// [`Self::new`] with `degree` Chebyshev nodes a panel of the real-space table instead of
    /// [`REAL_TABLE_DEGREE`]: a cheaper, less accurate table for callers that need less (each
    /// node is one radial quadrature, the set-up's cost). The matrix-free far field takes 10 at
    /// far-field tolerances ≥ 1e-6 (its `f32` store), whose error `farfield::fast` measures
    /// against [`Self::real_derivatives_exact`].
    pub fn with_real_table_degree(lattice: Lattice, params: EwaldParameters, degree: usize) -> Self {
        let xi = params.xi;
        let kmax = 16.0 * xi;
        // panels resolve the oscillation of j_m(K r) up to r = r_c and of sinc(K a)
        let h = (PI / (2.0 * params.real_cutoff)).min(0.5);
        let panels = ((kmax / h).ceil() as usize).max(8);
        let rule = PanelRule::new(0.0, kmax, panels, 10);
        let mut radial_weights = Vec::with_capacity(rule.nodes.len());
        for (&k, &w) in rule.nodes.iter().zip(&rule.weights) {
            let b = wave_kernels(k, xi);
            let mut row = [[0.0; 5]; 3];
            for (c, bc) in b.iter().enumerate() {
                for m in 1..5 {
                    let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
                    row[c][m] = sign * w * k.powi(2 * m as i32) * bc / (2.0 * PI * PI);
                }
            }
            radial_weights.push(row);
        }
        let area = lattice.area();
        let wave = lattice
            .reciprocal_vectors_within(params.wave_cutoff)
            .into_iter()
            .map(|k| {
                let (re, im) = q2d_block(k, xi);
                let scale = |m: [[f64; DOF]; DOF]| m.map(|row| row.map(|v| v / area));
                (k, scale(re), scale(im))
            })
            .collect();
        let k0 = k0_finite_part(xi) / area;
        let self_wave = wave_quadrature(&rule.nodes, &radial_weights, 0.0);
        let rc = params.real_cutoff;
        let wave_table = (rc > REAL_TABLE_R_MIN).then(|| {
            let panels = ((rc - REAL_TABLE_R_MIN) / real_table_panel_width(xi)).ceil().max(1.0) as usize;
            ChebTable::new(REAL_TABLE_R_MIN, rc, panels, degree, |r| {
                pack(&wave_quadrature(&rule.nodes, &radial_weights, r))
            })
        });
        Self { lattice, params, radial_nodes: rule.nodes, radial_weights, wave, k0, self_wave, wave_table }
    }

    /// The lattice.
    pub fn lattice(&self) -> &Lattice {
        &self.lattice
    }

    /// The parameters.
    pub fn parameters(&self) -> &EwaldParameters {
        &self.params
    }

    /// Number of reciprocal vectors in the wave-space sum.
    pub fn wave_vector_count(&self) -> usize {
        self.wave.len()
    }

    /// Radial derivatives of the wave-space (smooth) part of the three kernels at distance `r`,
    /// by the exact radial quadrature (panel Gauss–Legendre of the Hankel transforms, about
    /// 50 µs; the reference for the table of [`Self::real_derivatives`]).
    pub fn wave_derivatives(&self, r: f64) -> KernelDerivatives {
        wave_quadrature(&self.radial_nodes, &self.radial_weights, r)
    }

    /// Radial derivatives of the real-space part `full − wave` at `r ≥ 2a`: the free-space
    /// functions minus the wave part read from a piecewise-Chebyshev table ([`ChebTable`],
    /// built once per decomposition on `[2a, r_c]`, panels of [`real_table_panel_width`] with
    /// [`REAL_TABLE_DEGREE`] nodes) instead of the quadrature; agrees with
    /// [`Self::real_derivatives_exact`] to 1e-13 of the free-space terms (tested). Outside the
    /// table (overlapping images, `r > r_c`) the quadrature is used.
    pub fn real_derivatives(&self, r: f64) -> KernelDerivatives {
        match &self.wave_table {
            Some(t) if (REAL_TABLE_R_MIN..=t.hi()).contains(&r) => free_space_derivatives(r).minus(&unpack(&t.eval(r))),
            _ => self.real_derivatives_exact(r),
        }
    }

    /// [`Self::real_derivatives`] by the exact radial quadrature (the reference of the table).
    pub fn real_derivatives_exact(&self, r: f64) -> KernelDerivatives {
        free_space_derivatives(r).minus(&self.wave_derivatives(r))
    }

    /// The interval `[2a, r_c]` covered by the real-space table (`None`: no table).
    pub fn real_table_range(&self) -> Option<(f64, f64)> {
        self.wave_table.as_ref().map(|t| (t.lo(), t.hi()))
    }

    /// The 6×6 block `M[a][b]` of the periodic mobility for separation `d = x_a − x_b`: the
    /// wave-space sum ([`Self::wave_sum`]) plus the real-space images within `r_c`
    /// (tabulated radial functions; the `r = 0` image is the self term `M_self − M_wave3D(0)`).
    pub fn pair_sum(&self, d: [f64; 2]) -> [[f64; DOF]; DOF] {
        let mut blk = self.wave_sum(d);
        self.add_real_images(d, &mut blk);
        blk
    }

    fn add_real_images(&self, d: [f64; 2], blk: &mut [[f64; DOF]; DOF]) {
        for shift in self.lattice.images_within(d, self.params.real_cutoff) {
            let x = [d[0] + shift[0], d[1] + shift[1]];
            let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
            let add = if r < 1e-9 {
                let mut s = self_block();
                let w = pair_block([0.0, 0.0], self.self_wave_derivatives());
                for q in 0..DOF {
                    for p in 0..DOF {
                        s[q][p] -= w[q][p];
                    }
                }
                s
            } else {
                pair_block(x, &self.real_derivatives(r))
            };
            for q in 0..DOF {
                for p in 0..DOF {
                    blk[q][p] += add[q][p];
                }
            }
        }
    }

    /// The dense periodic mobility `M∞` (`6N × 6N`, rows and columns particle by particle in the
    /// even sector, units `a = μ = 1`) of particles at `positions` (radii), and the times of its
    /// phases. Blocks `(a, b)` with `a < b` are [`Self::pair_sum`] of `x_a − x_b` (the wave sum
    /// through per-particle phases `e^{ik·x_a}`, `cos k·(x_a − x_b) = c_a c_b + s_a s_b`), the
    /// lower triangle their transposes (`M` is symmetric), every diagonal block the one
    /// symmetrised self sum (it does not depend on the position).
    pub fn mobility_matrix(&self, positions: &[[f64; 2]]) -> (Mat<f64>, AssemblyTimes) {
        let n = positions.len();
        let nk = self.wave.len();
        let mut times = AssemblyTimes::default();
        let t = Instant::now();
        let phases: Vec<[f64; 2]> = positions
            .par_iter()
            .flat_map_iter(|x| {
                self.wave.iter().map(move |(k, _, _)| {
                    let (s, c) = (k[0] * x[0] + k[1] * x[1]).sin_cos();
                    [c, s]
                })
            })
            .collect();
        // Ĝ₂D(k) is Hermitian with, in the even sector, real entries between like slots
        // (translation–translation, gradient–gradient) and imaginary ones across: 13 + 8 entries
        // of the upper triangle carry the whole block (symmetrised, as the matrix is).
        let (re, im): (Vec<[f64; N_SAME]>, Vec<[f64; N_CROSS]>) = self
            .wave
            .iter()
            .map(|(_, r, i)| {
                (SAME.map(|(q, p)| 0.5 * (r[q][p] + r[p][q])), CROSS.map(|(q, p)| 0.5 * (i[q][p] - i[p][q])))
            })
            .unzip();
        let diag = {
            let s = self.pair_sum([0.0, 0.0]);
            let mut d = s;
            for q in 0..DOF {
                for p in 0..DOF {
                    d[q][p] = 0.5 * (s[q][p] + s[p][q]);
                }
            }
            d
        };
        let k0 = self.k0;
        let mut matrix = Mat::<f64>::zeros(DOF * n, DOF * n);
        matrix.par_col_chunks_mut(DOF).enumerate().for_each(|(b, mut cols)| {
            let pb = &phases[b * nk..(b + 1) * nk];
            for a in 0..b {
                let pa = &phases[a * nk..(a + 1) * nk];
                let (mut acc_c, mut acc_s) = ([0.0; N_SAME], [0.0; N_CROSS]);
                for k in 0..nk {
                    let ([ca, sa], [cb, sb]) = (pa[k], pb[k]);
                    let (c, s) = (ca * cb + sa * sb, sa * cb - ca * sb);
                    let (r, i) = (&re[k], &im[k]);
                    for e in 0..N_SAME {
                        acc_c[e] += c * r[e];
                    }
                    for e in 0..N_CROSS {
                        acc_s[e] += s * i[e];
                    }
                }
                acc_c[0] += k0;
                acc_c[2] += k0;
                for (e, &(q, p)) in SAME.iter().enumerate() {
                    cols[(DOF * a + q, p)] = acc_c[e];
                    cols[(DOF * a + p, q)] = acc_c[e];
                }
                for (e, &(q, p)) in CROSS.iter().enumerate() {
                    cols[(DOF * a + q, p)] = -acc_s[e];
                    cols[(DOF * a + p, q)] = acc_s[e];
                }
            }
            for q in 0..DOF {
                for p in 0..DOF {
                    cols[(DOF * b + q, p)] = diag[q][p];
                }
            }
        });
        times.wave_seconds = t.elapsed().as_secs_f64();
        let t = Instant::now();
        matrix.par_col_chunks_mut(DOF).enumerate().for_each(|(b, mut cols)| {
            for a in 0..b {
                let d = [positions[a][0] - positions[b][0], positions[a][1] - positions[b][1]];
                let mut blk = [[0.0; DOF]; DOF];
                self.add_real_images(d, &mut blk);
                for q in 0..DOF {
                    for p in 0..DOF {
                        cols[(DOF * a + q, p)] += blk[q][p];
                    }
                }
            }
        });
        times.real_seconds = t.elapsed().as_secs_f64();
        let t = Instant::now();
        for b in 0..n {
            for a in 0..b {
                for p in 0..DOF {
                    for q in 0..DOF {
                        matrix[(DOF * b + p, DOF * a + q)] = matrix[(DOF * a + q, DOF * b + p)];
                    }
                }
            }
        }
        times.mirror_seconds = t.elapsed().as_secs_f64();
        (matrix, times)
    }

    /// Wave-space derivatives at `r = 0` (the self term of the real-space sum is
    /// `M_self − M_wave3D(0)`).
    pub fn self_wave_derivatives(&self) -> &KernelDerivatives {
        &self.self_wave
    }

    /// `(1/A) Σ_{k≠0} Re[e^{ik·ρ} Ĝ₂D(k)]` plus the `k = 0` finite part, for separation `ρ`.
    pub fn wave_sum(&self, rho: [f64; 2]) -> [[f64; DOF]; DOF] {
        let mut out = [[0.0; DOF]; DOF];
        for (k, re, im) in &self.wave {
            let (s, c) = (k[0] * rho[0] + k[1] * rho[1]).sin_cos();
            for q in 0..DOF {
                for p in 0..DOF {
                    out[q][p] += c * re[q][p] - s * im[q][p];
                }
            }
        }
        out[0][0] += self.k0;
        out[1][1] += self.k0;
        out
    }
}

/// `Ĝ₂D(k) = (1/2π) ∫ dk_z Ĝ₃D(k, k_z)` for the wave part, as (real, imaginary) 6×6 blocks.
/// The substitution `k_z = k sinh t` turns the `1/(k² + k_z²)` peak into a smooth integrand.
pub fn q2d_block(k: [f64; 2], xi: f64) -> ([[f64; DOF]; DOF], [[f64; DOF]; DOF]) {
    let kn = (k[0] * k[0] + k[1] * k[1]).sqrt();
    let kzmax = 16.0 * xi;
    let tmax = (kzmax / kn).asinh();
    let dt = (PI / kzmax.max(1.0)).min(0.25);
    let panels = ((tmax / dt).ceil() as usize).max(4);
    let rule = PanelRule::new(0.0, tmax, panels, 10);
    let mut re = [[0.0; DOF]; DOF];
    let mut im = [[0.0; DOF]; DOF];
    for (&t, &w) in rule.nodes.iter().zip(&rule.weights) {
        let kz = kn * t.sinh();
        let jac = kn * t.cosh();
        let kk = (kn * kn + kz * kz).sqrt();
        let b = wave_kernels(kk, xi);
        for sign in [1.0, -1.0] {
            let (r, i) = fourier_block([k[0], k[1], sign * kz], b);
            for q in 0..DOF {
                for p in 0..DOF {
                    re[q][p] += w * jac * r[q][p] / (2.0 * PI);
                    im[q][p] += w * jac * i[q][p] / (2.0 * PI);
                }
            }
        }
    }
    (re, im)
}

/// `(1/π) ∫₀^∞ [B^UF_wave(t) − 1/t²] dt`: the finite part of `Ĝ₂D(k → 0)` beyond the bare
/// q2D Oseen kernel `(I − k̂k̂/2)/(2k)` (multiply by `1/A` for the k = 0 term).
pub fn k0_finite_part(xi: f64) -> f64 {
    let tmax = 16.0 * xi;
    let panels = ((tmax / 0.25).ceil() as usize).max(16);
    let rule = PanelRule::new(0.0, tmax, panels, 12);
    let f = |t: f64| {
        if t < 1e-3 * xi.min(1.0) {
            -1.0 / 3.0 + t * t * (2.0 / 45.0 - 1.0 / (32.0 * xi.powi(4)))
        } else {
            wave_kernels(t, xi)[0] - 1.0 / (t * t)
        }
    };
    (rule.integrate(f) - 1.0 / tmax) / PI
}
