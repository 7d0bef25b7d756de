//! The hydrodynamic function `H(k)` of periodic monolayers (src/brownian/collective.rs): dilute
//! random configurations against the quasi-2D far-field limit `H ≈ h∞ + 3φ/(2ka)`, `S(k)`
//! against its direct sum, and the `1/k` rise of a layer at c = 0.3 with and without the near
//! field.

mod common;

use common::*;
use monolayer_sd::brownian::collective::{cell_wavevectors, hydrodynamic_function};
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lattice::Lattice;
use monolayer_sd::solver::fast::FastSolver;
use monolayer_sd::solver::HydrodynamicSolver;
use monolayer_sd::system::Domain;

#[test]
fn dilute_hydrodynamic_function_rises_as_one_over_k() {
    // N = 64 at c = 0.002 (a = 1, cell side 317), far field alone, 12 random configurations
    // without overlaps; H averaged over them on each shell |k| of the cell, k a ≤ 0.15, then the
    // least-squares fit H = h∞ + b/(ka). Corrections to b = 3φ/2: the excluded disk r < 2a
    // lowers H by 4.5φ (= 0.009 here: ∫_{r<2a} k̂·M·k̂ d²r/μ0 = 9πa²/2 per particle at small
    // k), which varies with k only as (2ka)² (< 1 % of it here); the Faxén factors as (ka)²
    let (n, c) = (64, 0.002);
    let l = (n as f64 * std::f64::consts::PI / c).sqrt();
    let lattice = Lattice::square(l).unwrap();
    let ks = cell_wavevectors(&lattice, 1.0, 0.15, 100);
    let solver = FastSolver::new(1e-8).unwrap();
    let mut shells: Vec<(f64, f64, usize)> = Vec::new();
    let mut s_err: f64 = 0.0;
    for seed in 0..12u64 {
        let x = random_positions(n, l, 0.0, true, 100 + seed);
        let s = suspension(x.clone(), Domain::Periodic(lattice), LinearFlow::quiescent(), 1.0, 1.0);
        let problem = solver.prepare(&s).unwrap();
        for p in hydrodynamic_function(problem.as_ref(), &x, 1.0, 1.0, &ks).unwrap() {
            match shells.iter_mut().find(|sh| (sh.0 - p.ka).abs() < 1e-9) {
                Some(sh) => {
                    sh.1 += p.h;
                    sh.2 += 1;
                }
                None => shells.push((p.ka, p.h, 1)),
            }
            // S(k) by the direct double sum
            let direct: f64 = x
                .iter()
                .flat_map(|a| x.iter().map(move |b| (p.k[0] * (a[0] - b[0]) + p.k[1] * (a[1] - b[1])).cos()))
                .sum::<f64>()
                / n as f64;
            s_err = s_err.max((p.s - direct).abs());
        }
    }
    assert!(s_err < 1e-10, "S(k): {s_err:e}");
    let pts: Vec<(f64, f64)> = shells.iter().map(|&(ka, h, m)| (1.0 / ka, h / m as f64)).collect();
    // fit h = h∞ + b x, x = 1/(ka)
    let m = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    let (mx, my) = (sx / m, sy / m);
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let b = sxy / sxx;
    let h_inf = my - b * mx;
    let rms = (pts.iter().map(|p| (p.1 - h_inf - b * p.0).powi(2)).sum::<f64>() / m).sqrt();
    let phi = (n - 1) as f64 * std::f64::consts::PI / (l * l);
    for (x, h) in &pts {
        println!("ka = {:.4}: H = {h:.4} (fit {:.4})", 1.0 / x, h_inf + b * x);
    }
    println!(
        "fit: h∞ = {h_inf:.4}, b = {b:.5} against 3φ/2 = {:.5} (ratio {:.3}), rms {rms:.1e}",
        1.5 * phi,
        b / (1.5 * phi)
    );
    assert!((b / (1.5 * phi) - 1.0).abs() < 0.1, "b = {b}, 3φ/2 = {}", 1.5 * phi);
    // measured 0.967: the self mobility of the periodic cell less the excluded disk's 4.5φ
    assert!(h_inf < 0.99 && h_inf > 0.95, "h∞ = {h_inf}");
}

#[test]
fn concentrated_layer_keeps_the_one_over_k_rise_of_the_dilute_limit() {
    // N = 400 at c = 0.3 (random sequential placement, every gap ≥ 0.01 a), 12 configurations,
    // the 7 shells of ka ≤ 0.32 (from ka = 0.097), far field alone and with lubrication. The
    // 1/k part of H is the transform of the far field's 1/r tail at the density n,
    // n T̂_L(k)·6πμa = 3φ/(2ka), whatever the structure (h(r) decays fast, so its part of H is
    // regular at k = 0), so D_c = D0 H/S rises like 1/(k S). Each configuration's fit
    // H = h0 + b/(ka) + q (ka)² gives one b. Far field alone the fit's b is 0.952 of 3φ/2
    // here (the regular part's higher terms: 0.983 at N = 1600, ka ≤ 0.2). The pairwise near
    // field lowers it further, to 0.914 (0.913 at N = 1600): R_nf = R2B − R2B∞ resists a
    // uniform translation, so the far-field forces λ = F − R_nf U of a long-wave motion carry
    // less than the applied force density (Stokesian dynamics' near field does not conserve
    // momentum), a loss that grows with U ∝ H
    let (n, c, configurations) = (400, 0.3, 12u64);
    let l = (n as f64 * std::f64::consts::PI / c).sqrt();
    let lattice = Lattice::square(l).unwrap();
    let ks = cell_wavevectors(&lattice, 1.0, 0.32, 100);
    let lubrication = monolayer_sd::lubrication::LubricationParameters::default();
    let solvers = [FastSolver::new(1e-6).unwrap(), FastSolver::new(1e-6).unwrap().with_lubrication(lubrication)];
    let phi = (n - 1) as f64 * std::f64::consts::PI / (l * l);
    let mut ratios = Vec::new();
    for (label, solver) in ["far field", "lubrication"].iter().zip(&solvers) {
        let mut bs = Vec::new();
        let mut shells: Vec<(f64, f64, f64, usize)> = Vec::new();
        for seed in 0..configurations {
            let x = random_positions(n, l, 0.01, true, 300 + seed);
            let s = suspension(x.clone(), Domain::Periodic(lattice), LinearFlow::quiescent(), 1.0, 1.0);
            let problem = solver.prepare(&s).unwrap();
            let mut own: Vec<(f64, f64, usize)> = Vec::new();
            for p in hydrodynamic_function(problem.as_ref(), &x, 1.0, 1.0, &ks).unwrap() {
                match own.iter_mut().find(|sh| (sh.0 - p.ka).abs() < 1e-9) {
                    Some(sh) => {
                        sh.1 += p.h;
                        sh.2 += 1;
                    }
                    None => own.push((p.ka, p.h, 1)),
                }
                match shells.iter_mut().find(|sh| (sh.0 - p.ka).abs() < 1e-9) {
                    Some(sh) => {
                        sh.1 += p.h;
                        sh.2 += p.s;
                        sh.3 += 1;
                    }
                    None => shells.push((p.ka, p.h, p.s, 1)),
                }
            }
            let pts: Vec<(f64, f64)> = own.iter().map(|&(ka, h, m)| (ka, h / m as f64)).collect();
            bs.push(fit_rise(&pts)[1]);
        }
        let m = bs.len() as f64;
        let mean = bs.iter().sum::<f64>() / m;
        let se = (bs.iter().map(|b| (b - mean).powi(2)).sum::<f64>() / (m * (m - 1.0))).sqrt();
        let dc: Vec<(f64, f64)> = shells.iter().map(|&(ka, h, s, _)| (ka, h / s)).collect();
        for &(ka, h, s, k) in &shells {
            println!("{label}: ka = {ka:.4}: H = {:.4}, S = {:.4}, D_c/D0 = {:.3}", h / k as f64, s / k as f64, h / s);
        }
        println!("{label}: b = {mean:.4} ± {se:.4} against 3φ/2 = {:.4} (ratio {:.3})", 1.5 * phi, mean / (1.5 * phi));
        assert_eq!(shells.len(), 7);
        // D_c rises as k falls: measured 19.6 at ka = 0.097 against 3.95 at 0.31 (far field)
        assert!(dc[0].1 > 4.0 * dc[6].1, "{label}: D_c/D0 {dc:?}");
        ratios.push(mean / (1.5 * phi));
    }
    assert!((ratios[0] - 0.952).abs() < 0.02, "far field: b/(3φ/2) = {}", ratios[0]);
    assert!((ratios[1] - 0.914).abs() < 0.02, "lubrication: b/(3φ/2) = {}", ratios[1]);
}

/// The least-squares fit `H = h0 + b/(ka) + q (ka)²` through `(ka, H)` points: `[h0, b, q]`
/// (normal equations, 3×3 by Cramer's rule).
fn fit_rise(pts: &[(f64, f64)]) -> [f64; 3] {
    let basis = |ka: f64| [1.0, 1.0 / ka, ka * ka];
    let mut a = [[0.0; 3]; 3];
    let mut r = [0.0; 3];
    for &(ka, h) in pts {
        let f = basis(ka);
        for i in 0..3 {
            r[i] += f[i] * h;
            for j in 0..3 {
                a[i][j] += f[i] * f[j];
            }
        }
    }
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&a);
    std::array::from_fn(|c| {
        let mut m = a;
        for (row, v) in m.iter_mut().zip(r) {
            row[c] = v;
        }
        det(&m) / d
    })
}
