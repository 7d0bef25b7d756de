//! Direct ("exact") evaluation of the equal-sphere resistance functions with the embedded series
//! data ([`super::data`]): the singularity-subtracted series, the plain series and the
//! near-contact asymptotic forms, pieced together by separation.

use super::asymptotic::{near_contact, G};
use super::data::series_data;
use super::eval::{far_series_with, lubrication_series_with, S_PLAIN, XI_ASYMPTOTIC};
use super::recurrence::NFUN;

/// Evaluate all 22 functions at s by the singularity-subtracted
/// ("lubrication") series, valid for every s > 2 (J&O 1984 eqs 3.20–3.23
/// form): X = Σ_k g_k B_k(ξ) + Σ_m d_m u^m + tail.
pub fn lubrication_series(s: f64) -> [f64; NFUN] {
    lubrication_series_with(series_data(), s)
}

/// Evaluate all 22 functions by the plain series Σ c_m u^m (s ≥ 2.5).
pub fn far_series(s: f64) -> [f64; NFUN] {
    far_series_with(series_data(), s)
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
