//! Direct ("exact") evaluation of the equal-sphere resistance functions from
//! the recurrence series, the singularity-subtracted series and the
//! near-contact asymptotic forms.

use super::asymptotic::{basis_closed, near_contact, G};
use super::recurrence::{is_even, plain_series, series_data, tail_model, SeriesData, NFUN};

/// Centre separation s = r/a at and beyond which the plain power series in
/// u = 2/s is summed (u ≤ 2/3: 400 terms converge to rounding).
pub const S_PLAIN: f64 = 3.0;

/// Gap below which the pure near-contact asymptotic form (with the contact
/// constant computed from the series) replaces the singularity-subtracted
/// series; there the two agree to better than 1e-7 relative (tested).
pub const XI_ASYMPTOTIC: f64 = 1e-7;

/// Evaluate all 22 functions at s by the singularity-subtracted
/// ("lubrication") series, valid for every s > 2 (J&O 1984 eqs 3.20–3.23
/// form): X = Σ_k g_k B_k(ξ) + Σ_m d_m u^m + tail.
pub fn lubrication_series(s: f64) -> [f64; NFUN] {
    lubrication_series_with(series_data(), s)
}

/// [`lubrication_series`] with given series data.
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

/// Evaluate all 22 functions by the plain series Σ c_m u^m (s ≥ 2.5).
pub fn far_series(s: f64) -> [f64; NFUN] {
    far_series_with(series_data(), s)
}

/// [`far_series`] with given series data.
pub fn far_series_with(data: &SeriesData, s: f64) -> [f64; NFUN] {
    let u = 2.0 / s;
    let mut out = [0.0; NFUN];
    for (i, o) in out.iter_mut().enumerate() {
        *o = plain_series(&data.c[i], is_even(i), u);
    }
    out
}

/// Pure near-contact forms g1/ξ + g2 ln(1/ξ) + C + g3 ξ ln(1/ξ) with C from
/// the series ([`super::recurrence::SeriesData::contact_constant`]).
pub fn asymptotic_forms(s: f64) -> [f64; NFUN] {
    let data = series_data();
    let xi = s - 2.0;
    let mut out = [0.0; NFUN];
    for (i, o) in out.iter_mut().enumerate() {
        *o = near_contact(&G[i], data.contact_constant[i], xi);
    }
    out
}

/// Piecewise exact evaluation: asymptotic form for ξ < [`XI_ASYMPTOTIC`],
/// singularity-subtracted series for s < [`S_PLAIN`], plain series beyond.
pub fn exact(s: f64) -> [f64; NFUN] {
    let xi = s - 2.0;
    if xi < XI_ASYMPTOTIC {
        asymptotic_forms(s)
    } else if s < S_PLAIN {
        lubrication_series(s)
    } else {
        far_series(s)
    }
}
