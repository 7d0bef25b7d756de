//! Validation of the equal-sphere two-body resistance functions
//! (`crate::twobody`, unit tests: they use its crate-private parts) against independent truth: exact bispherical /
//! image solutions, published contact constants, far-field reflection
//! results, the lubrication coefficients recovered from the series itself,
//! and the table interpolation against direct evaluation.

// The 22 functions are addressed by their storage index throughout.
#![allow(clippy::needless_range_loop)]

use super::{
    asymptotic::G,
    data::series_data,
    eval, exact,
    recurrence::{is_even, SeriesData, NFUN, N_TERMS},
    resistance_scalars, resistance_scalars_exact, table, DEFAULT_MIN_GAP, NAMES,
};

/// Stimson & Jeffery (1926) exact bispherical solution for two equal spheres
/// translating with equal velocities along their line of centres: drag
/// factor λ = X^A_11 + X^A_12, cosh α = s/2.
fn stimson_jeffery(s: f64) -> f64 {
    let a = (s / 2.0).acosh();
    let sh = a.sinh();
    let mut sum = 0.0;
    for n in 1..100_000 {
        let nf = n as f64;
        let k = 2.0 * nf + 1.0;
        let num = 4.0 * ((nf + 0.5) * a).sinh().powi(2) - k * k * sh * sh;
        let den = 2.0 * (k * a).sinh() + k * (2.0 * a).sinh();
        if !den.is_finite() {
            break;
        }
        let term = nf * (nf + 1.0) / ((2.0 * nf - 1.0) * (2.0 * nf + 3.0)) * (1.0 - num / den);
        sum += term;
        if n > 10 && term.abs() < 1e-18 {
            break;
        }
    }
    4.0 / 3.0 * sh * sum
}

/// Exact rotlet-image solution (Jeffery 1915) for rotation about the line of
/// centres: X^C_11 = Σ_{n≥0} (sinh α / sinh (2n+1)α)³,
/// X^C_12 = −Σ_{n≥1} (sinh α / sinh 2nα)³.
fn xc_images(s: f64) -> (f64, f64) {
    let a = (s / 2.0).acosh();
    let sh = a.sinh();
    let (mut x11, mut x12) = (0.0, 0.0);
    for n in 0..1_000_000 {
        let t = (sh / ((2 * n + 1) as f64 * a).sinh()).powi(3);
        x11 += t;
        if n > 0 {
            x12 -= (sh / ((2 * n) as f64 * a).sinh()).powi(3);
        }
        if t < 1e-18 {
            break;
        }
    }
    (x11, x12)
}

#[test]
fn stimson_jeffery_exact_solution() {
    for &(s, tol) in &[
        (2.001, 2e-6),
        (2.01, 3e-7),
        (2.05, 1e-8),
        (2.1, 1e-9),
        (2.5, 1e-10),
        (3.0, 1e-10),
        (4.0, 1e-10),
        (8.0, 1e-10),
    ] {
        let e = resistance_scalars_exact(s);
        let ours = e.xa11 + e.xa12;
        let sj = stimson_jeffery(s);
        assert!((ours - sj).abs() < tol * sj, "s={s}: ours {ours} SJ {sj}");
    }
    // Classic printed contact value of Stimson & Jeffery: 0.645.
    let e = resistance_scalars_exact(2.0 + 1e-6);
    assert!(((e.xa11 + e.xa12) - 0.645).abs() < 5e-4);
}

#[test]
fn xc_against_rotlet_images_and_zeta3() {
    for &(s, tol) in &[(2.001, 3e-7), (2.01, 1e-7), (2.1, 1e-9), (2.5, 1e-10), (4.0, 1e-10)] {
        let e = resistance_scalars_exact(s);
        let (x11, x12) = xc_images(s);
        assert!((e.xc11 - x11).abs() < tol, "XC11 s={s}: {} vs {x11}", e.xc11);
        assert!((e.xc12 - x12).abs() < tol, "XC12 s={s}: {} vs {x12}", e.xc12);
    }
    let zeta3 = 1.202_056_903_159_594_3_f64;
    let d = series_data();
    assert!((d.contact_constant[6] - 7.0 * zeta3 / 8.0).abs() < 5e-8);
    assert!((d.contact_constant[7] + zeta3 / 8.0).abs() < 5e-8);
}

/// Contact constants C of the near-contact forms for equal spheres (sign of the function itself):
/// Townsend 2018, "Generating, from scratch, the near-field asymptotic forms of scalar resistance
/// functions for two unequal rigid spheres in low-Reynolds-number flow" (arXiv:1802.08226), which
/// agree with Ichiki et al. 2013 (JFM 727); X^C as the exact ±ζ(3)/8 forms. The same values, with
/// ours beside them, are the "published" column of docs/validation.md ("Contact constants").
const PUBLISHED_C: [(usize, f64); 12] = [
    (0, 0.995_419_166_0),
    (1, -0.350_153_491_2),
    (2, 0.998_317_113_0),
    (3, -0.273_652_012_7),
    (4, 0.238_919_574_4),
    (5, -0.001_622_681_7),
    (6, 1.051_799_790_3),
    (7, -0.150_257_112_9),
    (10, -0.469_210_672_7),
    (11, 0.195_508_064_3),
    (16, 0.716_800_111_3),
    (17, -0.145_424_156_0),
];

#[test]
fn contact_constants_against_published() {
    let d = series_data();
    let d100 = SeriesData::new(100);
    for &(i, c) in &PUBLISHED_C {
        let ours = d.contact_constant[i];
        // Converged constants: agree with the published ones to the published
        // codes' own truncation error (100 terms: ~1e-4 for A, B, G; ~6e-4 M).
        let tol = if i >= 16 { 1e-3 } else { 1.5e-4 };
        assert!((ours - c).abs() < tol, "{}: ours {ours} published {c}", NAMES[i]);
        // The X^A_11 and Y^A_11 values are reproduced to all 10 printed digits
        // by truncating our series at 100 terms, as the published code does.
        if i == 0 || i == 2 {
            let t = d100.contact_constant_truncated[i];
            assert!((t - c).abs() < 2e-10, "{}: N=100 {t} vs {c}", NAMES[i]);
        }
    }
}

#[test]
fn series_convergence_in_number_of_terms() {
    let d = series_data();
    let d300 = SeriesData::new(300);
    for i in 0..NFUN {
        let diff = (d.contact_constant[i] - d300.contact_constant[i]).abs();
        let tol = if i >= 10 { 3e-5 } else { 3e-6 };
        assert!(diff < tol, "{}: C(400)-C(300) = {diff}", NAMES[i]);
    }
    assert_eq!(d.n_terms(), N_TERMS);
}

#[test]
fn lubrication_coefficients_from_series() {
    // Darboux: the singular behaviour at contact fixes the large-m behaviour
    // of the series coefficients, c_m → g1 + 2 g2/m − 4 g3/m² + o(m⁻²).
    // Estimate g1, g2 from the raw coefficients and verify that removing
    // g3 leaves a remainder decaying faster than m⁻².
    let d = series_data();
    for i in 0..NFUN {
        let even = is_even(i);
        let c = &d.c[i];
        let m1 = if (N_TERMS % 2 == 0) == even { N_TERMS } else { N_TERMS - 1 };
        let m0 = m1 - 100;
        let (f0, f1) = (m0 as f64, m1 as f64);
        // two-point fit of c_m ≈ g1 + 2 g2/m after removing −4 g3/m²
        let r0 = c[m0] + 4.0 * G[i][2] / (f0 * (f0 - 2.0));
        let r1 = c[m1] + 4.0 * G[i][2] / (f1 * (f1 - 2.0));
        let g2 = 0.5 * (r0 - r1) / (1.0 / f0 - 1.0 / f1);
        let g1 = r1 - 2.0 * g2 / f1;
        assert!((g1 - G[i][0]).abs() < 1e-5, "{}: g1 {g1} vs {}", NAMES[i], G[i][0]);
        assert!((g2 - G[i][1]).abs() < 1e-3, "{}: g2 {g2} vs {}", NAMES[i], G[i][1]);
        let rem = d.d[i][m1] * f1 * f1;
        assert!(rem.abs() < 0.06, "{}: m² d_m = {rem}", NAMES[i]);
    }
    // From the function itself: X^A_11 − [1/(4ξ) + (9/40) ln(1/ξ)] → C and
    // Y^A_11 − (1/6) ln(1/ξ) → C, X^C_11 → 7ζ(3)/8, with O(ξ ln ξ) rate.
    let c = &d.contact_constant;
    for &xi in &[1e-3, 1e-4, 1e-5] {
        let e = resistance_scalars_exact(2.0 + xi);
        let l = (1.0 / xi).ln();
        let rate = 2.0 * xi * l + 2.0 * xi;
        assert!((e.xa11 - 0.25 / xi - 0.225 * l - c[0]).abs() < rate);
        assert!((e.ya11 - l / 6.0 - c[2]).abs() < rate);
        assert!((e.xc11 - 1.051_799_790_3).abs() < rate);
    }
}

#[test]
fn far_field_reflections() {
    // Leading far-field terms from Stokeslet / rotlet / stresslet
    // reflections (method of reflections, Kim & Karrila ch. 8; X^A from
    // inverting x^a_11 = 1 − 15/(4s⁴), x^a_12 = 3/(2s) − 1/s³).
    for &s in &[20.0_f64, 40.0] {
        let e = resistance_scalars_exact(s);
        let tol = |p: i32| 60.0 / s.powi(p);
        assert!((e.xa11 - (1.0 + 9.0 / (4.0 * s * s) + 93.0 / (16.0 * s.powi(4)))).abs() < tol(6));
        assert!((e.xa12 - (-1.5 / s - 19.0 / (8.0 * s.powi(3)))).abs() < tol(5));
        assert!((e.ya12 + 0.75 / s).abs() < tol(3));
        assert!((e.yb12 - 1.5 / (s * s)).abs() < tol(4));
        assert!((e.xc12 + 1.0 / s.powi(3)).abs() < tol(5));
        assert!((e.yc12 - 0.5 / s.powi(3)).abs() < tol(5));
        assert!((e.xg12 + 15.0 / (4.0 * s * s)).abs() < tol(4));
        assert!((e.yh12 - 1.25 / s.powi(3)).abs() < tol(5));
        assert!((e.xm11 - 1.0).abs() < tol(4));
        assert!((e.ym11 - 1.0).abs() < tol(4));
        assert!((e.zm11 - 1.0).abs() < tol(4));
    }
}

#[test]
fn joins_are_continuous() {
    let rel = |a: &[f64; NFUN], b: &[f64; NFUN]| {
        (0..NFUN).map(|i| (a[i] - b[i]).abs() / b[i].abs().max(1e-3)).fold(0.0, f64::max)
    };
    // series / asymptotic join
    let s = 2.0 + eval::XI_ASYMPTOTIC;
    let j = rel(&exact::asymptotic_forms(s), &exact::lubrication_series(s));
    assert!(j < 1e-7, "asymptotic join jump {j}");
    // at the table's minimum gap the two still agree to 1e-6
    let s = 2.0 + DEFAULT_MIN_GAP;
    let j = rel(&exact::asymptotic_forms(s), &exact::lubrication_series(s));
    assert!(j < 1e-6, "asymptotic vs series at min gap {j}");
    // singularity-subtracted / plain series join
    let j = rel(&exact::far_series(eval::S_PLAIN), &exact::lubrication_series(eval::S_PLAIN));
    assert!(j < 1e-12, "series join jump {j}");
    // table / direct far series at s = 10
    let a = resistance_scalars(2.0 + table::XI_MAX).to_array();
    let b = resistance_scalars(2.0 + table::XI_MAX + 1e-12).to_array();
    assert!(rel(&a, &b) < 1e-9);
}

#[test]
fn table_interpolation_error() {
    let t0 = std::time::Instant::now();
    let data = SeriesData::new(N_TERMS);
    let t1 = std::time::Instant::now();
    let _tab = table::Table::build();
    let t2 = std::time::Instant::now();
    eprintln!("series coefficients {:?}, table build {:?} ({} values of each)", t1 - t0, t2 - t1, data.n_terms());
    let n = 4001;
    let (l0, l1) = (DEFAULT_MIN_GAP.ln(), table::XI_MAX.ln());
    let mut worst = (0.0, 0.0, 0);
    for k in 0..n {
        // dense, deliberately off-node points
        let t = l0 + (l1 - l0) * (k as f64 + 0.37) / n as f64;
        let s = 2.0 + t.exp();
        let a = resistance_scalars(s).to_array();
        let b = if s < eval::S_PLAIN { exact::lubrication_series(s) } else { exact::far_series(s) };
        for i in 0..NFUN {
            let e = (a[i] - b[i]).abs() / b[i].abs().max(1e-2);
            if e > worst.0 {
                worst = (e, s, i);
            }
        }
    }
    eprintln!("worst table error {:.2e} at s = {} ({})", worst.0, worst.1, NAMES[worst.2]);
    // measured 1.5e-8 (docs/validation.md, "Joins and table")
    assert!(worst.0 < 1e-7, "{:e}", worst.0);
}

#[test]
fn held_below_min_gap_and_symmetric_use() {
    let a = resistance_scalars(2.0 + 1.0000001 * DEFAULT_MIN_GAP);
    let b = resistance_scalars(2.0);
    let c = resistance_scalars(1.9);
    assert_eq!(b, c);
    assert!((a.xa11 - b.xa11).abs() < 1e-6 * a.xa11);
    // exact vs table at the minimum gap (asymptotically dominant 1/ξ terms)
    let e = resistance_scalars_exact(2.0 + DEFAULT_MIN_GAP);
    assert!((a.xa11 - e.xa11).abs() < 1e-6 * e.xa11);
}

#[test]
fn near_contact_scalars_join_the_series() {
    // the public near-contact forms against the singularity-subtracted series at the join
    let xi = eval::XI_ASYMPTOTIC;
    let a = super::near_contact_scalars(xi).to_array();
    let b = exact::lubrication_series(2.0 + xi);
    for i in 0..NFUN {
        assert!((a[i] - b[i]).abs() <= 1e-7 * b[i].abs().max(1e-3), "{}: {} vs {}", NAMES[i], a[i], b[i]);
    }
}
