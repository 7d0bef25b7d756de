//! The "exponential of semicircle" (ES) spreading window of FINUFFT (Barnett, Magland &
//! af Klinteberg 2019, SIAM J. Sci. Comput. 41, C479) and its Fourier transform.
//!
//! In grid units (mesh spacing 1) the window of integer width `w` is
//!
//! ```text
//! φ(t) = exp(β (√(1 − (2t/w)²) − 1))   for |t| < w/2,   0 otherwise,
//! ```
//!
//! with `β ≈ 0.97 π w (1 − 1/(2σ))` for an oversampling factor `σ` (mesh points per retained
//! Fourier mode). Its aliasing error, the relative error of one spread-then-FFT (type-1 NUFFT),
//! is about `exp(−π w √(1 − 1/σ))` (Barnett et al. 2019, §4; e.g. σ = 2: w = 6 → 3e-5,
//! w = 8 → 4e-7, w = 10 → 7e-9, theory.md §4). The Fourier transform
//! `φ̂(ω) = ∫ φ(t) e^{−iωt} dt` has no closed form; it is computed by Gauss–Legendre quadrature
//! after the substitution `2t/w = sin θ`, which removes the square-root endpoint singularity
//! (the integrand becomes entire and the rule converges geometrically).

use crate::quadrature::PanelRule;
use std::f64::consts::PI;

/// An ES window of integer width `w` (in mesh spacings) and shape parameter `β`.
#[derive(Clone, Debug)]
pub struct EsWindow {
    width: usize,
    beta: f64,
    rule: PanelRule,
}

impl EsWindow {
    /// A window of width `w` points and shape `β`.
    pub fn new(width: usize, beta: f64) -> Self {
        assert!(width >= 2, "the ES window needs at least two points");
        let rule = PanelRule::new(-0.5 * PI, 0.5 * PI, 8, 16);
        Self { width, beta, rule }
    }

    /// FINUFFT's choice for a requested relative accuracy `eps` at oversampling `sigma`:
    /// `w = ⌈ln(1/ε) / (π √(1 − 1/σ))⌉` (at least 2, at most 16) and
    /// `β = 0.97 π w (1 − 1/(2σ))` (Barnett et al. 2019, eq. 4.1 and §4.1).
    pub fn for_tolerance(eps: f64, sigma: f64) -> Self {
        let w = ((1.0 / eps).ln() / (PI * (1.0 - 1.0 / sigma).sqrt())).ceil().clamp(2.0, 16.0) as usize;
        Self::new(w, Self::default_beta(w, sigma))
    }

    /// The standard shape parameter `β = 0.97 π w (1 − 1/(2σ))`.
    pub fn default_beta(width: usize, sigma: f64) -> f64 {
        0.97 * PI * width as f64 * (1.0 - 0.5 / sigma)
    }

    /// Width `w` in mesh spacings.
    pub fn width(&self) -> usize {
        self.width
    }

    /// `φ(t)` in grid units.
    #[inline]
    pub fn value(&self, t: f64) -> f64 {
        let z = 2.0 * t / self.width as f64;
        let s = 1.0 - z * z;
        if s > 0.0 {
            (self.beta * (s.sqrt() - 1.0)).exp()
        } else {
            0.0
        }
    }

    /// The `w` weights `φ(m − u)` for the mesh points `m = m0 … m0 + w − 1` around the (unwrapped)
    /// mesh coordinate `u`, where `m0 = ⌈u − w/2⌉`. Returns `m0`.
    #[inline]
    pub fn weights(&self, u: f64, out: &mut [f64]) -> i64 {
        let m0 = (u - 0.5 * self.width as f64).ceil() as i64;
        for (i, o) in out.iter_mut().enumerate().take(self.width) {
            *o = self.value((m0 + i as i64) as f64 - u);
        }
        m0
    }

    /// `φ̂(ω) = ∫ φ(t) e^{−iωt} dt` (real and even), for ω in radians per mesh spacing.
    pub fn fourier(&self, omega: f64) -> f64 {
        let hw = 0.5 * self.width as f64;
        hw * self.rule.integrate(|th| {
            let (s, c) = th.sin_cos();
            (self.beta * (c - 1.0)).exp() * (omega * hw * s).cos() * c
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fourier_transform_matches_a_fine_riemann_sum() {
        let w = EsWindow::new(7, EsWindow::default_beta(7, 2.0));
        for &om in &[0.0, 0.3, 1.2, 2.5] {
            // the periodised trapezoid rule with spacing 1/512 is spectrally accurate for the
            // smooth part; the edge jump e^{−β} limits it to ~1e-9 relative
            let n = 4096;
            let h = 7.0 / n as f64;
            let mut s = 0.0;
            for i in 0..n {
                let t = -3.5 + (i as f64 + 0.5) * h;
                s += h * w.value(t) * (om * t).cos();
            }
            assert!((s - w.fourier(om)).abs() < 1e-6 * w.fourier(0.0), "ω = {om}");
        }
    }
}
