//! Piecewise Chebyshev interpolation of smooth vector-valued functions of one variable.
//!
//! The one Chebyshev table of the crate, below every physics module. Used to tabulate, once per
//! splitting parameter ξ, the radial functions of the Ewald split: the real-space
//! generating-function derivatives `ψ_m(r)` on `[2a, r_c]` (`farfield::fast`; their wave part for the
//! dense Ewald sum, `farfield::ewald`) and the quasi-2D
//! wave-space radial functions `k·A0(k)`, `k³·A1(k)` (`mesh::q2d`, theory.md §3); and, once a
//! process, the pair-frame far-field resistance `R2B∞(r)` of the lubrication
//! (`lubrication::pair`). The interval is cut into equal panels;
//! on each, the function is sampled at the `n` Chebyshev points of the first kind and stored as
//! Chebyshev coefficients (Trefethen, *Approximation Theory and Approximation Practice*, ch. 3),
//! evaluated by Clenshaw's recurrence. For functions analytic in a neighbourhood of each panel the
//! error decays geometrically in `n`; the tests measure it against direct evaluation.

/// A piecewise Chebyshev table of `NF` functions on `[lo, hi]`.
#[derive(Clone, Debug)]
pub struct ChebTable<const NF: usize> {
    lo: f64,
    inv_h: f64,
    panels: usize,
    degree: usize,
    /// `coef[(panel · degree + k)][f]`
    coef: Vec<[f64; NF]>,
}

impl<const NF: usize> ChebTable<NF> {
    /// Tabulates `f` on `[lo, hi]` with `panels` equal panels of `degree` Chebyshev nodes each.
    /// `f` is called `panels · degree` times, possibly in parallel (it must be `Sync`).
    pub fn new(lo: f64, hi: f64, panels: usize, degree: usize, f: impl Fn(f64) -> [f64; NF] + Sync) -> Self {
        use rayon::prelude::*;
        assert!(hi > lo && panels >= 1 && degree >= 2, "a Chebyshev table needs a non-empty interval");
        let h = (hi - lo) / panels as f64;
        let n = degree;
        let theta: Vec<f64> = (0..n).map(|j| std::f64::consts::PI * (j as f64 + 0.5) / n as f64).collect();
        let coef: Vec<[f64; NF]> = (0..panels)
            .into_par_iter()
            .flat_map_iter(|p| {
                let a = lo + h * p as f64;
                let vals: Vec<[f64; NF]> = theta.iter().map(|t| f(a + 0.5 * h * (1.0 - t.cos()))).collect();
                // x_j = −cos θ_j maps to a + h(1 − cos θ_j)/2 ∈ (a, a + h); T_k(−cos θ) = (−1)^k cos kθ
                (0..n)
                    .map(|k| {
                        let mut c = [0.0; NF];
                        for (j, v) in vals.iter().enumerate() {
                            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                            let w = sign * (k as f64 * theta[j]).cos();
                            for q in 0..NF {
                                c[q] += w * v[q];
                            }
                        }
                        let scale = if k == 0 { 1.0 } else { 2.0 } / n as f64;
                        c.map(|v| v * scale)
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
        Self { lo, inv_h: 1.0 / h, panels, degree, coef }
    }

    /// Lower end of the tabulated interval.
    pub fn lo(&self) -> f64 {
        self.lo
    }

    /// Memory held by the coefficients (bytes).
    pub fn coefficient_bytes(&self) -> usize {
        std::mem::size_of_val(self.coef.as_slice())
    }

    /// Upper end of the tabulated interval.
    pub fn hi(&self) -> f64 {
        self.lo + self.panels as f64 / self.inv_h
    }

    /// Chebyshev nodes per panel (the degree plus one).
    pub fn degree(&self) -> usize {
        self.degree
    }

    /// The interpolant at `x` (clamped to the tabulated panels; callers stay inside `[lo, hi]`).
    ///
    /// Compiled for AVX2 when the CPU has it (chosen at run time): the `NF` functions' Clenshaw
    /// steps then run four to a register instead of one or two. The operations and their order
    /// are the same in both builds (no fused multiply-adds), so both give the same bits.
    #[inline]
    pub fn eval(&self, x: f64) -> [f64; NF] {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::cpu::has_avx2() {
                // SAFETY: the CPU has AVX2 (checked just above).
                return unsafe { self.eval_avx2(x) };
            }
        }
        self.eval_generic(x)
    }

    /// [`Self::eval_generic`] compiled for AVX2.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn eval_avx2(&self, x: f64) -> [f64; NF] {
        self.eval_generic(x)
    }

    /// Clenshaw's recurrence on the panel of `x`, `f = Σ c_k T_k(t)`.
    #[inline(always)]
    fn eval_generic(&self, x: f64) -> [f64; NF] {
        let u = (x - self.lo) * self.inv_h;
        // `as usize` saturates (negative and NaN give 0), so for the clamped index it is
        // `⌊u⌋` without a call to `floor` (not an instruction of the baseline x86-64 target)
        let p = (u as usize).min(self.panels - 1);
        let t = 2.0 * (u - p as f64) - 1.0;
        let c = &self.coef[p * self.degree..(p + 1) * self.degree];
        let mut b1 = [0.0; NF];
        let mut b2 = [0.0; NF];
        let t2 = 2.0 * t;
        // b_k = c_k + 2t b_{k+1} − b_{k+2}, two steps at a time with the roles of the two
        // buffers swapped in between (no copies; the same operations in the same order)
        let steps = &c[1..];
        let odd = steps.len() % 2;
        for pair in steps[odd..].chunks_exact(2).rev() {
            for q in 0..NF {
                b2[q] = pair[1][q] + t2 * b1[q] - b2[q];
            }
            for q in 0..NF {
                b1[q] = pair[0][q] + t2 * b2[q] - b1[q];
            }
        }
        if odd == 1 {
            for q in 0..NF {
                let b0 = steps[0][q] + t2 * b1[q] - b2[q];
                b2[q] = b1[q];
                b1[q] = b0;
            }
        }
        let mut out = [0.0; NF];
        for q in 0..NF {
            out[q] = c[0][q] + t * b1[q] - b2[q];
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chebyshev_table_reproduces_smooth_functions() {
        // sin(3x): |f⁽ⁿ⁾| ≤ 3ⁿ, so the interpolation error is below 3¹⁶(h/4)¹⁶/(2¹⁵ 16!) ≈ 1e-20
        let t = ChebTable::<2>::new(0.5, 3.0, 5, 16, |x| [(3.0 * x).sin(), 1.0 / x]);
        for i in 0..=1000 {
            let x = 0.5 + 2.5 * i as f64 / 1000.0;
            let v = t.eval(x);
            assert!((v[0] - (3.0 * x).sin()).abs() < 1e-14, "x = {x}: {} vs {}", v[0], (3.0 * x).sin());
            // 1/x has a pole at 0: on the first panel [0.5, 1] the Bernstein-ellipse bound is
            // ~ρ⁻ⁿ/x with ρ = 3 + √8, n = 16, i.e. a few 1e-12
            assert!((v[1] - 1.0 / x).abs() < 1e-11, "x = {x}: {} vs {}", v[1], 1.0 / x);
        }
    }
}
