//! Tabulation of the 22 functions on a log-spaced gap grid with cubic
//! Hermite interpolation in t = ln ξ (values and exact-to-rounding
//! derivatives dX/dt); the shared table is the one embedded in the library
//! ([`super::data`], equal to [`Table::build`] to 1e-15, tested).
//!
//! In the variable t = ln ξ every function is smooth (1/ξ = e^{−t},
//! ln(1/ξ) = −t), so a uniform t grid gives uniform relative accuracy. The
//! interpolation error of cubic Hermite is h⁴ max|X''''|/384; with
//! [`N_NODES`] nodes between ξ = 1e-6 and ξ = 8 (s = 10) it is below 1e-8
//! relative (tested against direct evaluation on a dense set).

use super::eval::{far_series_with, lubrication_series_with, S_PLAIN};
use super::recurrence::{SeriesData, NFUN, N_TERMS};

/// Smallest tabulated gap ξ = s − 2 (see [`super::DEFAULT_MIN_GAP`]).
pub const XI_MIN: f64 = 1e-6;
/// Largest tabulated gap (s = 10); beyond it the plain series is summed.
pub const XI_MAX: f64 = 8.0;
/// Number of table nodes (uniform in ln ξ).
pub const N_NODES: usize = 640;

/// Tabulated values and t-derivatives at the nodes.
pub struct Table {
    t0: f64,
    h: f64,
    val: Vec<[f64; NFUN]>,
    der: Vec<[f64; NFUN]>,
}

/// Smooth direct evaluation used for building the table (no regime switch
/// near contact: the singularity-subtracted series is valid for all ξ > 0).
fn smooth_exact(data: &SeriesData, xi: f64) -> [f64; NFUN] {
    let s = 2.0 + xi;
    if s < S_PLAIN {
        lubrication_series_with(data, s)
    } else {
        far_series_with(data, s)
    }
}

impl Table {
    /// Build the table from the recurrences (fresh series data, not the embedded one).
    pub fn build() -> Self {
        Self::build_from(&SeriesData::new(N_TERMS))
    }

    /// Build the table from `data`: values at the nodes and dX/dt by a 4th-order central
    /// difference with step 1e-3 in t (truncation ~1e-14, rounding ~1e-13).
    pub fn build_from(data: &SeriesData) -> Self {
        let t0 = XI_MIN.ln();
        let t1 = XI_MAX.ln();
        let h = (t1 - t0) / (N_NODES - 1) as f64;
        let dt = 1e-3;
        let mut val = Vec::with_capacity(N_NODES);
        let mut der = Vec::with_capacity(N_NODES);
        for j in 0..N_NODES {
            let t = t0 + h * j as f64;
            let f = |k: f64| smooth_exact(data, (t + k * dt).exp());
            let (p1, m1, p2, m2) = (f(1.0), f(-1.0), f(2.0), f(-2.0));
            let mut d = [0.0; NFUN];
            for i in 0..NFUN {
                d[i] = (8.0 * (p1[i] - m1[i]) - (p2[i] - m2[i])) / (12.0 * dt);
            }
            val.push(smooth_exact(data, t.exp()));
            der.push(d);
        }
        Table { t0, h, val, der }
    }

    /// The table from node values and t-derivatives (as [`Self::nodes`] returns them).
    pub(crate) fn from_nodes(val: Vec<[f64; NFUN]>, der: Vec<[f64; NFUN]>) -> Self {
        let t0 = XI_MIN.ln();
        let h = (XI_MAX.ln() - t0) / (N_NODES - 1) as f64;
        Table { t0, h, val, der }
    }

    /// Node values and t-derivatives.
    pub(crate) fn nodes(&self) -> (&[[f64; NFUN]], &[[f64; NFUN]]) {
        (&self.val, &self.der)
    }

    /// The node spacing in t = ln ξ.
    pub(crate) fn step(&self) -> f64 {
        self.h
    }

    /// Cubic Hermite interpolation at gap ξ (clamped to the table range).
    pub fn interpolate(&self, xi: f64) -> [f64; NFUN] {
        let t = xi.clamp(XI_MIN, XI_MAX).ln();
        let (j, [h00, h10, h01, h11]) = hermite_basis((t - self.t0) / self.h);
        let (v0, v1, d0, d1) = (&self.val[j], &self.val[j + 1], &self.der[j], &self.der[j + 1]);
        let mut out = [0.0; NFUN];
        for i in 0..NFUN {
            out[i] = h00 * v0[i] + h10 * self.h * d0[i] + h01 * v1[i] + h11 * self.h * d1[i];
        }
        out
    }
}

/// The node interval `j` holding the scaled abscissa `x = (ln ξ − t₀)/h` (clamped to the table)
/// and the cubic Hermite basis `[h₀₀, h₁₀, h₀₁, h₁₁]` at its fraction `r = x − j`, shared by
/// [`Table::interpolate`] and [`MappedTable::interpolate`].
#[inline(always)]
fn hermite_basis(x: f64) -> (usize, [f64; 4]) {
    let x = x.max(0.0);
    // `as usize` truncates, which for x ≥ 0 is `⌊x⌋` without a call to `floor` (not an
    // instruction of the baseline x86-64 target)
    let j = (x as usize).min(N_NODES - 2);
    let r = (x - j as f64).clamp(0.0, 1.0);
    let r2 = r * r;
    let r3 = r2 * r;
    (j, [2.0 * r3 - 3.0 * r2 + 1.0, r3 - 2.0 * r2 + r, -2.0 * r3 + 3.0 * r2, r3 - r2])
}

/// The table composed with a fixed linear map of its 22 functions to `M` others (e.g. the
/// entries of a pair matrix in the pair frame, `crate::lubrication::pair`): node values and
/// derivatives mapped once, so that one Hermite interpolation gives the `M` mapped functions
/// directly. Hermite interpolation is linear in the node data, so this equals the map applied
/// to [`Table::interpolate`] up to round-off (the sums are taken in another order).
pub struct MappedTable<const M: usize> {
    t0: f64,
    inv_h: f64,
    /// Per node: the mapped values and the mapped t-derivatives times the node spacing.
    nodes: Vec<[[f64; M]; 2]>,
}

impl Table {
    /// The table of `map` applied to the 22 functions ([`MappedTable`]); `map` must be linear.
    pub(crate) fn mapped<const M: usize>(&self, map: impl Fn(&[f64; NFUN]) -> [f64; M]) -> MappedTable<M> {
        let nodes = self
            .val
            .iter()
            .zip(&self.der)
            .map(|(v, d)| {
                let hd: [f64; NFUN] = std::array::from_fn(|i| self.h * d[i]);
                [map(v), map(&hd)]
            })
            .collect();
        MappedTable { t0: self.t0, inv_h: 1.0 / self.h, nodes }
    }
}

impl<const M: usize> MappedTable<M> {
    /// Cubic Hermite interpolation of the mapped functions at gap ξ (clamped to the table
    /// range), the basis of [`Table::interpolate`].
    ///
    /// Compiled for AVX2 when the CPU has it (chosen at run time), four functions to a
    /// register; the same operations in the same order in both builds (no fused
    /// multiply-adds), so both give the same bits.
    #[inline]
    pub fn interpolate(&self, xi: f64) -> [f64; M] {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::cpu::has_avx2() {
                // SAFETY: the CPU has AVX2 (checked just above).
                return unsafe { self.interpolate_avx2(xi) };
            }
        }
        self.interpolate_generic(xi)
    }

    /// [`Self::interpolate_generic`] compiled for AVX2.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn interpolate_avx2(&self, xi: f64) -> [f64; M] {
        self.interpolate_generic(xi)
    }

    #[inline(always)]
    fn interpolate_generic(&self, xi: f64) -> [f64; M] {
        let t = xi.clamp(XI_MIN, XI_MAX).ln();
        let (j, [h00, h10, h01, h11]) = hermite_basis((t - self.t0) * self.inv_h);
        let ([v0, d0], [v1, d1]) = (&self.nodes[j], &self.nodes[j + 1]);
        let mut out = [0.0; M];
        for i in 0..M {
            out[i] = h00 * v0[i] + h10 * d0[i] + h01 * v1[i] + h11 * d1[i];
        }
        out
    }

    /// Memory held by the node data (bytes).
    pub fn bytes(&self) -> usize {
        std::mem::size_of_val(self.nodes.as_slice())
    }
}
