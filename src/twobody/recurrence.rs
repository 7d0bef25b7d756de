//! Twin-multipole recurrences of Jeffrey & Onishi (1984) and Jeffrey (1992),
//! specialised (exactly) to equal spheres, λ = a2/a1 = 1.
//!
//! # The recurrences
//!
//! Jeffrey & Onishi (1984, JFM 139, §§3–7; corrected in Townsend 2018,
//! arXiv:1802.08226, eqs 5–8, 18) and Jeffrey (1992, Phys. Fluids A 4, eqs
//! 15, 23, 31, 44, 58, 73–76) write every resistance function as a power
//! series in 1/s,
//!
//! ```text
//!   f_k(λ) = 2^k Σ_{q=0}^{k} P_{1(k−q)q} λ^q ,      X(s) = Σ_k f_k(λ) [(1+λ) s]^{-k},
//! ```
//!
//! where the twin-multipole coefficients P_{npq}, V_{npq}, Q_{npq} obey linear
//! recurrences whose coefficients depend only on (n, s) and whose arguments
//! are (s, q−s−j, p−n+i). Because the coefficients do not depend on (p, q),
//! the λ = 1 sums A_{n,L} = Σ_{p+q=L} P_{npq} obey *closed* two-index
//! recurrences (summing the three-index recurrence over p + q = L maps the
//! set {(q−s−j, p−n+i)} one-to-one onto all splittings of the lower level).
//! We therefore carry the level sums A_{n,L} only, scaled by 2^{-L}, so that
//! the stored number is directly the coefficient of u^L with u = 2/s:
//!
//! ```text
//!   X_11(s) = Σ_{m} c_m u^m ,   c_m = 2^{-m} A_{n0,m}   (λ = 1, u = 2/s).
//! ```
//!
//! The scaled binomials C(n+s, n)/2^{n+s} are built by Pascal's rule
//! (no overflow, no cancellation), so the recurrence is evaluated in f64 up
//! to several hundred orders; its stability is checked by the contact
//! constants (11 digits against Townsend 2018 / Ichiki et al. 2013) and by the
//! exact bispherical / image solutions (tests).
//!
//! X^C is the axisymmetric-rotation problem; its recurrence is the m = 0
//! rotlet recurrence P_{npq} = Σ_s C(n+s, n) s/(n+1) P_{s(q−s−1)(p−n)}
//! (Jeffrey & Onishi 1984 §6), and it is validated against the exact rotlet
//! image (Jeffery 1915 bispherical) solution.

// Index-based loops mirror the (n, s, L) indices of the published recurrences.
#![allow(clippy::needless_range_loop)]

// The function list lives in `functions` (shared with `asymptotic`); re-exported for callers.
pub use super::functions::{is_even, NFUN};

/// Number of terms (highest power of u = 2/s) kept in every series.
///
/// With 400 terms the plain series is converged to 1e-15 for s ≥ 2.5 and
/// the singularity-subtracted ("lubrication") form is converged to about
/// 1e-9 down to contact (tests show convergence by comparison with 300
/// terms).
pub const N_TERMS: usize = 400;

/// Dense (n, L) grid of recurrence level sums, zero outside the index range.
struct Grid {
    nmax: usize,
    lmax: usize,
    v: Vec<f64>,
}

impl Grid {
    fn new(nmax: usize, lmax: usize) -> Self {
        Grid { nmax, lmax, v: vec![0.0; (nmax + 1) * (lmax + 1)] }
    }
    #[inline]
    fn get(&self, n: usize, l: isize) -> f64 {
        if l < 0 || n > self.nmax || l as usize > self.lmax {
            0.0
        } else {
            self.v[n * (self.lmax + 1) + l as usize]
        }
    }
    #[inline]
    fn set(&mut self, n: usize, l: usize, x: f64) {
        self.v[n * (self.lmax + 1) + l] = x;
    }
}

/// b[n][s] = C(n+s, n) / 2^(n+s) for 0 ≤ n, s ≤ m, by Pascal's rule.
fn scaled_binomials(m: usize) -> Vec<Vec<f64>> {
    let mut b = vec![vec![0.0; m + 1]; m + 1];
    for n in 0..=m {
        for s in 0..=m {
            b[n][s] = if n == 0 && s == 0 {
                1.0
            } else {
                let a = if n > 0 { b[n - 1][s] } else { 0.0 };
                let c = if s > 0 { b[n][s - 1] } else { 0.0 };
                0.5 * (a + c)
            };
        }
    }
    b
}

/// Axisymmetric (X^A-type) recurrence, Jeffrey & Onishi (1984) eqs 3.9–3.11,
/// Townsend (2018) eqs 5–8, Jeffrey (1992) eq 44 (X^M, initial n0 = 2).
/// Returns the scaled level sums of P.
fn x_family(n0: usize, lmax: usize) -> Grid {
    let nmax = lmax + 3;
    let b = scaled_binomials(nmax + 3);
    let mut p = Grid::new(nmax, lmax);
    let mut v = Grid::new(nmax, lmax);
    p.set(n0, 0, 1.0);
    v.set(n0, 0, 1.0);
    // Coefficient tables k[n][s] (they depend on n, s only).
    let w = nmax + 1;
    let mut k1 = vec![0.0; w * w];
    let mut k2 = vec![0.0; w * w];
    let mut k3 = vec![0.0; w * w];
    for n in 1..=nmax {
        let nf = n as f64;
        let a2 = nf * (2.0 * nf - 1.0) / (2.0 * (nf + 1.0));
        for s in 1..=nmax {
            let sf = s as f64;
            let a1 = nf * (2.0 * nf + 1.0) * (2.0 * nf * sf - nf - sf + 2.0)
                / (2.0 * (nf + 1.0) * (2.0 * sf - 1.0) * (nf + sf));
            let a3 = nf * (4.0 * nf * nf - 1.0) / (2.0 * (nf + 1.0) * (2.0 * sf + 1.0));
            let bx = b[n][s];
            k1[n * w + s] = 2.0 * a1 * bx;
            k2[n * w + s] = -0.5 * a2 * bx;
            k3[n * w + s] = -0.5 * a3 * bx;
        }
    }
    for l in 1..=lmax {
        for n in 1..=nmax {
            if n + l > lmax + 2 {
                break;
            }
            let nf = n as f64;
            let (mut acc, mut accv) = (0.0, 0.0);
            let stride = lmax + 1;
            let smax = (l + 1).saturating_sub(n);
            for s in 1..=smax {
                let l1 = smax - s;
                let base = s * stride;
                let i = n * w + s;
                acc += k1[i] * p.v[base + l1];
                if l1 >= 2 {
                    let ps2 = p.v[base + l1 - 2];
                    acc += k2[i] * ps2 + k3[i] * v.v[base + l1 - 2];
                    accv += b[n][s] * 0.5 * ps2;
                }
            }
            p.set(n, l, acc);
            v.set(n, l, acc - 2.0 * nf / ((nf + 1.0) * (2.0 * nf + 3.0)) * accv);
        }
    }
    p
}

/// Which coefficient carries the unit initial value in a Y-type recurrence.
#[derive(Clone, Copy)]
enum YInit {
    /// P_{n0 00} = V_{n0 00} = 1 (Y^A with n0 = 1, Y^M with n0 = 2).
    P(usize),
    /// Q_{100} = 1 (Y^C).
    Q1,
}

/// Transverse (Y^A-type) recurrence with coupled P, V, Q: Jeffrey & Onishi
/// (1984) eqs 4.6–4.11 (corrected: Townsend 2018 eq 18), Y^C initial
/// conditions J&O eqs 7.3–7.5, Y^M initial conditions Jeffrey (1992) eq 58.
/// Returns the scaled level sums (P, Q).
fn y_family(init: YInit, lmax: usize) -> (Grid, Grid) {
    let nmax = lmax + 3;
    let b = scaled_binomials(nmax + 4);
    let mut p = Grid::new(nmax, lmax);
    let mut q = Grid::new(nmax, lmax);
    let mut v = Grid::new(nmax, lmax);
    match init {
        YInit::P(n0) => {
            p.set(n0, 0, 1.0);
            v.set(n0, 0, 1.0);
        }
        YInit::Q1 => q.set(1, 0, 1.0),
    }
    let w = nmax + 1;
    let mut kp1 = vec![0.0; w * w];
    let mut kp2 = vec![0.0; w * w];
    let mut kp3 = vec![0.0; w * w];
    let mut kp4 = vec![0.0; w * w];
    let mut kq1 = vec![0.0; w * w];
    let mut kq2 = vec![0.0; w * w];
    let mut kv = vec![0.0; w * w];
    for n in 1..=nmax {
        let nf = n as f64;
        let b2 = nf * (2.0 * nf - 1.0) / (2.0 * (nf + 1.0));
        let b4 = 2.0 * (4.0 * nf * nf - 1.0) / (3.0 * (nf + 1.0));
        for s in 1..=nmax {
            let sf = s as f64;
            let b1 = (2.0 * nf + 1.0) / (2.0 * (nf + 1.0))
                * (3.0 * (nf + sf) - (nf * sf + 1.0) * (2.0 * nf * sf - sf - nf + 2.0))
                / (sf * (nf + sf) * (2.0 * sf - 1.0));
            let b3 = nf * (4.0 * nf * nf - 1.0) / (2.0 * (nf + 1.0) * (2.0 * sf + 1.0));
            let by = b[n + 1][s - 1];
            let i = n * w + s;
            kp1[i] = 2.0 * b1 * by;
            kp2[i] = 0.5 * b2 * by;
            kp3[i] = 0.5 * b3 * by;
            kp4[i] = -b4 * by;
            kq1[i] = 0.5 * sf / (nf + 1.0) * by;
            kq2[i] = -3.0 / (2.0 * nf * sf * (nf + 1.0)) * by;
            kv[i] = 0.5 * by;
        }
    }
    for l in 1..=lmax {
        for n in 1..=nmax {
            if n + l > lmax + 2 {
                break;
            }
            let nf = n as f64;
            let (mut accp, mut accq, mut accv) = (0.0, 0.0, 0.0);
            let stride = lmax + 1;
            let smax = (l + 1).saturating_sub(n);
            for s in 1..=smax {
                let l1 = smax - s;
                let base = s * stride;
                let i = n * w + s;
                accp += kp1[i] * p.v[base + l1];
                if l1 >= 1 {
                    accp += kp4[i] * q.v[base + l1 - 1];
                    accq += kq2[i] * p.v[base + l1 - 1];
                }
                if l1 >= 2 {
                    let ps2 = p.v[base + l1 - 2];
                    accp += kp2[i] * ps2 + kp3[i] * v.v[base + l1 - 2];
                    accq += kq1[i] * q.v[base + l1 - 2];
                    accv += kv[i] * ps2;
                }
            }
            p.set(n, l, accp);
            q.set(n, l, accq);
            v.set(n, l, accp + 2.0 * nf / ((nf + 1.0) * (2.0 * nf + 3.0)) * accv);
        }
    }
    (p, q)
}

/// Z^M recurrence (azimuthal order 2), Jeffrey (1992) eqs 73–76 with
/// P_{200} = V_{200} = 1. Returns the scaled level sums of P.
fn z_family(lmax: usize) -> Grid {
    let nmax = lmax + 3;
    let b = scaled_binomials(nmax + 5);
    let mut p = Grid::new(nmax, lmax);
    let mut q = Grid::new(nmax, lmax);
    let mut v = Grid::new(nmax, lmax);
    p.set(2, 0, 1.0);
    v.set(2, 0, 1.0);
    for l in 1..=lmax {
        for n in 2..=nmax {
            if n + l > lmax + 2 {
                break;
            }
            let nf = n as f64;
            let c1 = -2.0 * (2.0 * nf + 1.0) * (2.0 * nf - 1.0) / (nf + 1.0);
            let c4 = nf * (2.0 * nf - 1.0) / (2.0 * (nf + 1.0));
            let (mut accp, mut accq, mut accv) = (0.0, 0.0, 0.0);
            let mut s = 2usize;
            loop {
                let l1 = l as isize - n as isize - s as isize + 1;
                if l1 < 0 {
                    break;
                }
                let sf = s as f64;
                let c2 = nf * (2.0 * nf + 1.0) * (2.0 * nf - 1.0) / (2.0 * (nf + 1.0) * (2.0 * sf + 1.0));
                let c3 = (2.0 * nf + 1.0) / (nf + 1.0)
                    * (nf * sf * (nf + sf - 2.0 * nf * sf - 2.0) - 4.0 * (2.0 * nf * sf - 4.0 * sf - 4.0 * nf + 2.0))
                    / (2.0 * sf * (nf + sf) * (2.0 * sf - 1.0));
                let lq = l1 - 1;
                let l2 = l1 - 2;
                let bz = b[n + 2][s - 2];
                let ps2 = p.get(s, l2);
                accp += bz * (c1 * q.get(s, lq) + 0.5 * c2 * v.get(s, l2) + 2.0 * c3 * p.get(s, l1) + 0.5 * c4 * ps2);
                accq += bz * (0.5 * sf / (nf + 1.0) * q.get(s, l2) - 2.0 / (nf * sf * (nf + 1.0)) * p.get(s, lq));
                accv += bz * 0.5 * ps2;
                s += 1;
            }
            p.set(n, l, accp);
            q.set(n, l, accq);
            v.set(n, l, accp + 2.0 * nf / ((nf + 1.0) * (2.0 * nf + 3.0)) * accv);
        }
    }
    p
}

/// X^C (axisymmetric rotation) rotlet recurrence, Jeffrey & Onishi (1984) §6:
/// P_{npq} = Σ_{s=1}^{q} C(n+s, n) s/(n+1) P_{s(q−s−1)(p−n)}, P_{100} = 1.
fn xc_family(lmax: usize) -> Grid {
    let nmax = lmax + 3;
    let b = scaled_binomials(nmax + 3);
    let mut p = Grid::new(nmax, lmax);
    p.set(1, 0, 1.0);
    for l in 1..=lmax {
        for n in 1..=nmax {
            if n + l > lmax + 2 {
                break;
            }
            let nf = n as f64;
            let mut acc = 0.0;
            let mut s = 1usize;
            loop {
                let l3 = l as isize - n as isize - s as isize - 1;
                if l3 < 0 {
                    break;
                }
                acc += b[n][s] * 0.5 * (s as f64) / (nf + 1.0) * p.get(s, l3);
                s += 1;
            }
            p.set(n, l, acc);
        }
    }
    p
}

/// Power-series coefficients c_m (m = 0..=lmax) of all 22 functions in the
/// variable u = 2/s, for equal spheres, in Kim & Karrila / Jeffrey
/// normalisation (only the terms of the function's parity are non-zero).
///
/// Prefactors at λ = 1 (J&O 1984 eqs 3.15–3.16, 4.12–4.13, 5.5, 6.5, 7.6;
/// Jeffrey 1992 eqs 17, 25, 33, 46, 60, 78; Townsend 2018 eqs 9, 21, 29):
/// X^A_12, Y^A_12, Y^B_12, X^C_12, X^G_12, Y^G_12, Z^M_12 carry −1;
/// Y^C_12, Y^H_12, X^M_12, Y^M_12 carry +1; f^{YB} = 2 Q^{YA}_1,
/// f^{XG} = (3/4) P^{XA}_2, f^{YG} = (3/4) P^{YA}_2, f^{YH} = −(3/8) P^{YC}_2.
pub fn series_coefficients(lmax: usize) -> Vec<Vec<f64>> {
    let xa = x_family(1, lmax);
    let xm = x_family(2, lmax);
    let (ya_p, ya_q) = y_family(YInit::P(1), lmax);
    let (yc_p, yc_q) = y_family(YInit::Q1, lmax);
    let (ym_p, _) = y_family(YInit::P(2), lmax);
    let zm = z_family(lmax);
    let xc = xc_family(lmax);
    let mut c = vec![vec![0.0; lmax + 1]; NFUN];
    for m in 0..=lmax {
        let mi = m as isize;
        let even = m % 2 == 0;
        // (index of 11 function, value, 11 parity even?, sign of 12)
        let entries: [(usize, f64, bool, f64); 11] = [
            (0, xa.get(1, mi), true, -1.0),
            (2, ya_p.get(1, mi), true, -1.0),
            (4, 2.0 * ya_q.get(1, mi), false, -1.0),
            (6, xc.get(1, mi), true, -1.0),
            (8, yc_q.get(1, mi), true, 1.0),
            (10, 0.75 * xa.get(2, mi), false, -1.0),
            (12, 0.75 * ya_p.get(2, mi), false, -1.0),
            (14, -0.375 * yc_p.get(2, mi), true, 1.0),
            (16, xm.get(2, mi), true, 1.0),
            (18, ym_p.get(2, mi), true, 1.0),
            (20, zm.get(2, mi), true, -1.0),
        ];
        for (i11, val, even11, sign12) in entries {
            if even == even11 {
                c[i11][m] = val;
            } else {
                c[i11 + 1][m] = sign12 * val;
            }
        }
    }
    c
}

/// Evaluate the plain power series Σ c_m u^m (u = 2/s) with the stored
/// coefficients; exact to rounding for s ≥ 2.5 with [`N_TERMS`] terms.
pub fn plain_series(c: &[f64], even: bool, u: f64) -> f64 {
    let u2 = u * u;
    let start = if even { 0 } else { 1 };
    let mut pw = if even { 1.0 } else { u };
    let mut sum = 0.0;
    let mut m = start;
    while m < c.len() {
        if pw < 1e-300 {
            break;
        }
        sum += c[m] * pw;
        pw *= u2;
        m += 2;
    }
    sum
}

/// Per-function data derived once from the recurrences: series
/// coefficients, singularity-subtracted coefficients, tail model and the
/// O(1) contact constant.
pub struct SeriesData {
    /// Plain series coefficients c_m of u^m (u = 2/s), m = 0..=N_TERMS.
    pub c: Vec<Vec<f64>>,
    /// Remainder coefficients d_m = c_m − Σ_k g_k b_{k,m} after removing the
    /// three singular basis functions (see [`super::asymptotic`]).
    pub d: Vec<Vec<f64>>,
    /// Smooth tail model d_m ≈ K/m³ for m > N_TERMS (K averaged over the
    /// last 200 coefficients, which removes the slow oscillation of d_m).
    pub k_tail: Vec<f64>,
    /// Contact constants C of X = g1/ξ + g2 ln(1/ξ) + C + g3 ξ ln(1/ξ) + O(ξ),
    /// computed as Σ_m d_m + tail + basis offsets (J&O 1984 eq 3.22 form).
    pub contact_constant: Vec<f64>,
    /// The same constants without the tail model (plain truncation of the
    /// J&O sum at `n` terms, as in published codes).
    pub contact_constant_truncated: Vec<f64>,
}

impl SeriesData {
    /// Build the series data with `n` terms (`n` ≥ 250) from the recurrences.
    pub fn new(n: usize) -> Self {
        Self::from_coefficients(series_coefficients(n))
    }

    /// The series data from given power-series coefficients `c[i][m]` ([`series_coefficients`]).
    pub fn from_coefficients(c: Vec<Vec<f64>>) -> Self {
        use super::asymptotic::{basis_coefficient, basis_contact_offsets, G};
        let n = c[0].len() - 1;
        let mut d = vec![vec![0.0; n + 1]; NFUN];
        let mut k_tail = vec![0.0; NFUN];
        let mut cc = vec![0.0; NFUN];
        let mut ct = vec![0.0; NFUN];
        for i in 0..NFUN {
            let even = is_even(i);
            let g = G[i];
            let mut sum = 0.0;
            let (mut ksum, mut kcount) = (0.0, 0.0);
            for m in 0..=n {
                if (m % 2 == 0) != even {
                    continue;
                }
                let v = c[i][m] - (0..3).map(|k| g[k] * basis_coefficient(even, k, m)).sum::<f64>();
                d[i][m] = v;
                sum += v;
                if m + 200 > n {
                    ksum += v * (m as f64).powi(3);
                    kcount += 1.0;
                }
            }
            k_tail[i] = ksum / kcount;
            let (k1, k2) = basis_contact_offsets(even);
            ct[i] = sum + g[0] * k1 + g[1] * k2;
            cc[i] = ct[i] + tail_model(k_tail[i], n, 0.0);
        }
        SeriesData { c, d, k_tail, contact_constant: cc, contact_constant_truncated: ct }
    }

    /// Number of series terms.
    pub fn n_terms(&self) -> usize {
        self.c[0].len() - 1
    }
}

/// Tail model Σ_{m>N, one parity} K u^m / m³ ≈ (K / 2N²) e^{−κN}/(κN + 2),
/// κ = ln(1/u) (the E₃ exponential-integral approximation, exact at u = 1).
pub fn tail_model(k: f64, n: usize, kappa: f64) -> f64 {
    let nf = n as f64;
    k / (2.0 * nf * nf) * (-kappa * nf).exp() / (kappa * nf + 2.0)
}
