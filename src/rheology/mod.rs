//! Rheology of a monolayer (theory.md §8): particle stress from stresslets and forces, the
//! effective viscosity and normal stress differences of any 2D linear flow, block-averaged means
//! with standard errors, and the exponential transient fit.
//!
//! The monolayer's particle stress is a 2D stress (force per length):
//! `Σᵖ = (1/A)[Σ_α S^α − Σ_α x^α F^α]` (Batchelor 1970; Brady & Bossis 1988 for the force term),
//! with `S` the stresslet as reported by the solvers (`+(20/3)πμa³E` for a free sphere) and `F`
//! external or interparticle forces on the particles. In the dilute limit
//! `Σᵖ = (20/3) μ a c E∞` with `c = Nπa²/A`.
//!
//! Normalisation (the output's): with `E∞` the imposed rate of strain and
//! `γ̇ = √(2 E∞:E∞)` (= the shear rate in simple shear),
//! * effective viscosity `η_E = Σᵖ:E∞ / (2 E∞:E∞)` (units μ·a), reported also as the ratio
//!   `η_E / η_dilute` with `η_dilute = (10/3) μ a c`, which → 1 as c → 0;
//! * in-plane normal stress difference `N_in = √2 Σᵖ:Ê⊥`, where `Ê = E∞/|E∞|` and `Ê⊥` is `Ê`
//!   rotated by −45° about z (for `Ê = [[p, q], [q, −p]]`, `Ê⊥ = [[q, −p], [−p, −q]]`), so that
//!   in simple shear `u = (γ̇y, 0)` it is the usual `N1 = Σxx − Σyy`;
//! * out-of-plane normal stress difference `N_out = Σzz − (Σxx + Σyy)/2`;
//! * `N_in` and `N_out` are reported divided by `μ a γ̇ c` (dimensionless).

pub mod dilute;

use crate::sector::InPlaneTensor;

/// `Σᵖ = (1/A)[Σ S − Σ x F]` (force/length). `positions` and `forces` may be empty (no force
/// term); with interparticle forces pass pair separations `r_αβ = x_α − x_β` and the force on α
/// from β instead (`Σ_pairs r_αβ F_αβ` is the same sum for pairwise forces).
pub fn particle_stress(stresslets: &[InPlaneTensor], moments: &[([f64; 2], [f64; 2])], area: f64) -> InPlaneTensor {
    let mut t = InPlaneTensor::default();
    for s in stresslets {
        t.xx += s.xx;
        t.xy += s.xy;
        t.yy += s.yy;
        t.zz += s.zz;
    }
    for (x, f) in moments {
        t.xx -= x[0] * f[0];
        t.yy -= x[1] * f[1];
        // the symmetric part of x F (the antisymmetric part is the torque, balanced separately)
        t.xy -= 0.5 * (x[0] * f[1] + x[1] * f[0]);
    }
    t.scaled(1.0 / area)
}

/// Viscosity and normal stress differences of one particle stress in one flow.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FlowResponse {
    /// `η_E = Σᵖ:E/(2E:E)` (μ·length; for the monolayer, a 2D viscosity).
    pub viscosity: f64,
    /// `η_E / ((10/3) μ a c)`.
    pub viscosity_ratio: f64,
    /// `N_in / (μ a γ̇ c)`.
    pub normal_in_plane: f64,
    /// `N_out / (μ a γ̇ c)`.
    pub normal_out_of_plane: f64,
}

/// Evaluates the measures of the module doc. Returns `None` when the flow has no strain
/// (pure rotation: no viscosity is defined).
pub fn flow_response(stress: &InPlaneTensor, strain: &InPlaneTensor, mu: f64, a: f64, c: f64) -> Option<FlowResponse> {
    let ee = strain.xx * strain.xx + 2.0 * strain.xy * strain.xy + strain.yy * strain.yy;
    if ee <= 0.0 {
        return None;
    }
    let se = stress.xx * strain.xx + 2.0 * stress.xy * strain.xy + stress.yy * strain.yy;
    let eta = se / (2.0 * ee);
    let norm = ee.sqrt();
    let (p, q) = (strain.xx / norm, strain.xy / norm);
    // Ê⊥ = [[q, −p], [−p, −q]]
    let n_in = std::f64::consts::SQRT_2 * (stress.xx * q - 2.0 * stress.xy * p - stress.yy * q);
    let n_out = stress.zz - 0.5 * (stress.xx + stress.yy);
    let gdot = (2.0 * ee).sqrt();
    let scale = mu * a * gdot * c;
    Some(FlowResponse {
        viscosity: eta,
        viscosity_ratio: eta / (10.0 / 3.0 * mu * a * c),
        normal_in_plane: n_in / scale,
        normal_out_of_plane: n_out / scale,
    })
}

/// Mean and standard error of a correlated time series by block averaging (Flyvbjerg &
/// Petersen 1989): the error is the plateau (largest value) of the naive standard error of block
/// means over block sizes 2^k that leave at least 8 blocks.
pub fn block_average(x: &[f64]) -> (f64, f64) {
    let n = x.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (mean, f64::NAN);
    }
    let mut blocks: Vec<f64> = x.to_vec();
    let mut best = 0.0f64;
    while blocks.len() >= 8 {
        let m = blocks.len() as f64;
        let bm = blocks.iter().sum::<f64>() / m;
        let var = blocks.iter().map(|v| (v - bm).powi(2)).sum::<f64>() / (m - 1.0);
        best = best.max((var / m).sqrt());
        blocks = blocks.chunks_exact(2).map(|c| 0.5 * (c[0] + c[1])).collect();
    }
    if best == 0.0 && n < 8 {
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n as f64 - 1.0);
        best = (var / n as f64).sqrt();
    }
    (mean, best)
}

/// Result of fitting `η(t) = η∞ + (η0 − η∞) exp(−α γ̇ t)` to a transient (strain `γ̇t` given).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TransientFit {
    /// Long-strain value η∞.
    pub eta_inf: f64,
    /// Initial value η0.
    pub eta_0: f64,
    /// Rate α (per unit strain).
    pub alpha: f64,
    /// Root-mean-square residual.
    pub rms: f64,
}

/// Least-squares fit of the exponential transient: for each α the model is linear in
/// (η∞, η0 − η∞); α is found by golden-section search on ln α ∈ [ln 1e-3, ln 1e3].
pub fn fit_transient(strain: &[f64], eta: &[f64]) -> Option<TransientFit> {
    if strain.len() != eta.len() || strain.len() < 4 {
        return None;
    }
    let solve = |alpha: f64| {
        // columns 1 and e^{−α s}
        let (mut s11, mut s12, mut s22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (&s, &y) in strain.iter().zip(eta) {
            let e = (-alpha * s).exp();
            s11 += 1.0;
            s12 += e;
            s22 += e * e;
            b1 += y;
            b2 += e * y;
        }
        let det = s11 * s22 - s12 * s12;
        if det.abs() < 1e-300 {
            return (f64::INFINITY, 0.0, 0.0);
        }
        let c0 = (s22 * b1 - s12 * b2) / det;
        let c1 = (s11 * b2 - s12 * b1) / det;
        let r: f64 = strain.iter().zip(eta).map(|(&s, &y)| (y - c0 - c1 * (-alpha * s).exp()).powi(2)).sum();
        (r, c0, c1)
    };
    let (mut lo, mut hi) = (1e-3f64.ln(), 1e3f64.ln());
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = hi - g * (hi - lo);
    let mut x2 = lo + g * (hi - lo);
    let (mut f1, mut f2) = (solve(x1.exp()).0, solve(x2.exp()).0);
    for _ in 0..200 {
        if f1 < f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = solve(x1.exp()).0;
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = solve(x2.exp()).0;
        }
        if hi - lo < 1e-10 {
            break;
        }
    }
    let alpha = (0.5 * (lo + hi)).exp();
    let (r, c0, c1) = solve(alpha);
    Some(TransientFit { eta_inf: c0, eta_0: c0 + c1, alpha, rms: (r / strain.len() as f64).sqrt() })
}

/// Where a time series becomes statistically steady, by the MSER-5 rule (White 1997, Simulation
/// 69:323; White, Cobb & Spratt 2000): batch means of 5 samples `z_j`, `j < m`; for each
/// truncation `d ≤ m/2` the marginal standard error `Σ_{j ≥ d} (z_j − z̄_d)² / (m − d)²`; the
/// start is the `d` that minimises it. A minimum at the edge of the search (`d` within one batch of
/// `m/2`) means the series never settled; so does a drift between the two halves of the window
/// beyond three standard errors (block-averaged, [`block_average`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SteadyWindow {
    /// First sample of the steady window.
    pub start: usize,
    /// Whether a steady state was detected; `false` comes with `warning`.
    pub steady: bool,
    /// Why the series is not taken as steady (`None` when it is).
    pub warning: Option<String>,
}

/// Samples per batch of [`steady_window`] (MSER-5).
pub const MSER_BATCH: usize = 5;

/// The steady window of `x` (see [`SteadyWindow`]). Series shorter than four batches are not
/// judged: the window is their second half, flagged as not steady.
pub fn steady_window(x: &[f64]) -> SteadyWindow {
    let n = x.len();
    let m = n / MSER_BATCH;
    if m < 4 || x.iter().any(|v| !v.is_finite()) {
        return SteadyWindow {
            start: n / 2,
            steady: false,
            warning: Some(format!("too short to judge ({n} samples; MSER-5 needs at least {})", 4 * MSER_BATCH)),
        };
    }
    let z: Vec<f64> = x.chunks_exact(MSER_BATCH).map(|c| c.iter().sum::<f64>() / MSER_BATCH as f64).collect();
    let (mut best, mut best_d) = (f64::INFINITY, 0);
    for d in 0..=m / 2 {
        let tail = &z[d..];
        let k = tail.len() as f64;
        let mean = tail.iter().sum::<f64>() / k;
        let mser = tail.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (k * k);
        if mser < best {
            best = mser;
            best_d = d;
        }
    }
    let start = best_d * MSER_BATCH;
    if best_d + 1 >= m / 2 && m / 2 > 1 {
        return SteadyWindow {
            start,
            steady: false,
            warning: Some(format!(
                "no steady state: MSER-5 puts the start at the edge of its search (sample {start} of {n}); run longer"
            )),
        };
    }
    let w = &x[start..];
    let h = w.len() / 2;
    let (m1, e1) = block_average(&w[..h]);
    let (m2, e2) = block_average(&w[h..]);
    let spread = (e1 * e1 + e2 * e2).sqrt();
    if h >= 8 && (m1 - m2).abs() > 3.0 * spread && spread.is_finite() {
        return SteadyWindow {
            start,
            steady: false,
            warning: Some(format!(
                "no steady state: the window drifts ({m1:.6} in its first half, {m2:.6} in its second, ±{spread:.2e})"
            )),
        };
    }
    SteadyWindow { start, steady: true, warning: None }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dilute_stress_gives_unit_viscosity_ratio_and_shear_normal_stress_is_n1() {
        let (mu, a, c, g) = (1.3, 0.7, 0.01, 2.0);
        let e = InPlaneTensor { xx: 0.0, xy: 0.5 * g, yy: 0.0, zz: 0.0 };
        let s = e.scaled(20.0 / 3.0 * mu * a * c);
        let r = flow_response(&s, &e, mu, a, c).unwrap();
        assert!((r.viscosity_ratio - 1.0).abs() < 1e-14);
        assert!(r.normal_in_plane.abs() < 1e-14 && r.normal_out_of_plane.abs() < 1e-14);
        let s = InPlaneTensor { xx: 3.0, xy: 0.0, yy: 1.0, zz: 0.5 };
        let r = flow_response(&s, &e, mu, a, c).unwrap();
        assert!((r.normal_in_plane * mu * a * g * c - 2.0).abs() < 1e-12);
        assert!((r.normal_out_of_plane * mu * a * g * c - (0.5 - 2.0)).abs() < 1e-12);
        assert!(flow_response(&s, &InPlaneTensor::default(), mu, a, c).is_none());
    }

    #[test]
    fn steady_window_cuts_the_transient_and_flags_a_drift() {
        let mut z = 7u64;
        let mut noise = || {
            z = z.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((z >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.02
        };
        // an exponential start-up (rate 1 per strain, outputs every 0.05) then white noise
        let x: Vec<f64> = (0..400).map(|i| 2.0 - (-(i as f64) * 0.05).exp() + noise()).collect();
        let w = steady_window(&x);
        assert!(w.steady, "{w:?}");
        // the transient has decayed to the noise level (0.006 rms) by strain ~5, sample ~100
        assert!(w.start > 40 && w.start < 160, "{w:?}");
        // a steady climb never settles
        let ramp: Vec<f64> = (0..400).map(|i| i as f64 * 1e-3 + noise()).collect();
        let r = steady_window(&ramp);
        assert!(!r.steady && r.warning.is_some(), "{r:?}");
        assert!(!steady_window(&x[..10]).steady);
    }

    #[test]
    fn transient_fit_recovers_its_parameters_and_block_errors_are_sane() {
        let s: Vec<f64> = (0..200).map(|i| i as f64 * 0.05).collect();
        let y: Vec<f64> = s.iter().map(|&t| 2.0 + (5.0 - 2.0) * (-0.7 * t).exp()).collect();
        let f = fit_transient(&s, &y).unwrap();
        assert!((f.eta_inf - 2.0).abs() < 1e-8 && (f.eta_0 - 5.0).abs() < 1e-8 && (f.alpha - 0.7).abs() < 1e-7);
        // white noise: block error ≈ σ/√n
        let mut z = 1u64;
        let x: Vec<f64> = (0..4096)
            .map(|_| {
                z = z.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (z >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        let (m, e) = block_average(&x);
        let sigma = (1.0f64 / 12.0).sqrt();
        assert!(m.abs() < 5.0 * sigma / 64.0);
        assert!(e > 0.7 * sigma / 64.0 && e < 1.6 * sigma / 64.0, "{e}");
    }
}
