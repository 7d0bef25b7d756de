//! The series sums of the equal-sphere resistance functions for given series data (the
//! singularity-subtracted and the plain series); `super::exact` applies them to the embedded data.

use super::asymptotic::{basis_closed, G};
use super::recurrence::{is_even, plain_series, tail_model, SeriesData, NFUN};

/// Centre separation s = r/a at and beyond which the plain power series in
/// u = 2/s is summed (u ≤ 2/3: 400 terms converge to rounding).
pub const S_PLAIN: f64 = 3.0;

/// Gap below which the pure near-contact asymptotic form (with the contact
/// constant computed from the series) replaces the singularity-subtracted
/// series; there the two agree to better than 1e-7 relative (tested).
pub const XI_ASYMPTOTIC: f64 = 1e-7;

/// All 22 functions at s by the singularity-subtracted ("lubrication") series with the given
/// series data, valid for every s > 2 (J&O 1984 eqs 3.20–3.23 form): X = Σ_k g_k B_k(ξ) + Σ_m d_m u^m + tail.
pub fn lubrication_series_with(data: &SeriesData, s: f64) -> [f64; NFUN] {
    let xi = s - 2.0;
    let u = 2.0 / s;
    let kappa = (s / 2.0).ln();
    let n = data.n_terms();
    let mut out = [0.0; NFUN];
    let be = basis_closed(true, xi);
    let bo = basis_closed(false, xi);
    for (i, o) in out.iter_mut().enumerate() {
        let even = is_even(i);
        let b = if even { be } else { bo };
        let g = G[i];
        *o = g[0] * b[0]
            + g[1] * b[1]
            + g[2] * b[2]
            + plain_series(&data.d[i], even, u)
            + tail_model(data.k_tail[i], n, kappa);
    }
    out
}

/// All 22 functions by the plain series Σ c_m u^m (s ≥ 2.5) with the given series data.
pub fn far_series_with(data: &SeriesData, s: f64) -> [f64; NFUN] {
    let u = 2.0 / s;
    let mut out = [0.0; NFUN];
    for (i, o) in out.iter_mut().enumerate() {
        *o = plain_series(&data.c[i], is_even(i), u);
    }
    out
}
