//! Imposed two-dimensional linear flows `u∞(x) = L·x`.
//!
//! `L_ij = ∂u_i/∂x_j` is a traceless 2×2 velocity gradient acting in the plane. Its symmetric
//! part is the rate of strain `E∞`, its antisymmetric part the vorticity,
//! `Ω∞_z = (L_yx − L_xy)/2`. The four-roll-mill family `L = G[[0, 1], [λ, 0]]` (theory.md §7)
//! runs from pure strain (λ = 1) through simple shear (λ = 0) to pure rotation (λ = −1).

use crate::error::InputError;
use crate::sector::InPlaneTensor;

/// Kind of a linear flow, by the sign of `Δ = −det L` (theory.md §7): streamlines are
/// hyperbolae (Δ > 0, strain-dominated), straight lines (Δ = 0, shear-like) or ellipses
/// (Δ < 0, rotation-dominated).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FlowClass {
    /// No flow at all (`L = 0`).
    Quiescent,
    /// `Δ > 0`: strain-dominated.
    Hyperbolic,
    /// `Δ = 0`, `L ≠ 0`: simple shear and its rotations.
    Parabolic,
    /// `Δ < 0`: rotation-dominated.
    Elliptic,
}

/// An imposed linear flow `u∞ = L·x` (units: 1/time).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearFlow {
    gradient: [[f64; 2]; 2],
}

impl LinearFlow {
    /// Relative tolerance on `tr L` (relative to the largest entry).
    pub const TRACE_TOLERANCE: f64 = 1e-12;

    /// The range of the flow's rate, the largest `|L_ij|` (1/time; 0, no flow, apart): a
    /// product of two rates (`Δ = −det L`, `|L|²`) stays inside the normal floats at both ends
    /// (1e±200), and a rate's inverse (the time scale) too.
    pub const RATE_RANGE: (f64, f64) = (1e-100, 1e100);

    /// A flow from its velocity gradient `L_ij = ∂u_i/∂x_j`; it must be finite and traceless
    /// (the in-plane flow of a monolayer is incompressible in the imposed part).
    pub fn new(gradient: [[f64; 2]; 2]) -> Result<Self, InputError> {
        if gradient.iter().flatten().any(|v| !v.is_finite()) {
            return Err(InputError::new("gradient", "has a non-finite entry"));
        }
        let scale = gradient.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        if scale != 0.0 && !(Self::RATE_RANGE.0..=Self::RATE_RANGE.1).contains(&scale) {
            return Err(InputError::new(
                "gradient",
                format!(
                    "has its largest entry {scale:e}, outside [{:e}, {:e}] (1/time): products of two rates (Δ = −det L, the cell's period) must neither overflow nor underflow",
                    Self::RATE_RANGE.0,
                    Self::RATE_RANGE.1
                ),
            ));
        }
        let tr = gradient[0][0] + gradient[1][1];
        if tr.abs() > Self::TRACE_TOLERANCE * scale.max(f64::MIN_POSITIVE) && tr != 0.0 {
            return Err(InputError::new(
                "gradient",
                format!("must be traceless (L_xx + L_yy = {tr:e}); an in-plane linear flow that is not is not incompressible"),
            ));
        }
        Ok(Self { gradient })
    }

    /// The four-roll-mill flow `L = rate·[[0, 1], [λ, 0]]` (λ = 1 strain, 0 shear, −1 rotation).
    ///
    /// ```
    /// use monolayer_sd::flow::{FlowClass, LinearFlow};
    /// // λ = 0 is simple shear u = (G y, 0): vorticity −G/2, rate of strain E_xy = G/2
    /// let shear = LinearFlow::four_roll(0.0, 2.0)?;
    /// assert_eq!(shear, LinearFlow::new([[0.0, 2.0], [0.0, 0.0]])?);
    /// assert_eq!(shear.class(), FlowClass::Parabolic);
    /// assert_eq!(shear.angular_velocity(), -1.0);
    /// assert_eq!(shear.strain_rate().xy, 1.0);
    /// assert_eq!(shear.velocity_at([0.0, 3.0]), [6.0, 0.0]);
    /// assert_eq!(LinearFlow::four_roll(1.0, 1.0)?.class(), FlowClass::Hyperbolic);
    /// assert_eq!(LinearFlow::four_roll(-0.5, 1.0)?.class(), FlowClass::Elliptic);
    /// // a gradient with a trace is not an incompressible in-plane flow
    /// assert!(LinearFlow::new([[1.0, 0.0], [0.0, 0.0]]).unwrap_err().to_string().contains("traceless"));
    /// # Ok::<(), monolayer_sd::error::InputError>(())
    /// ```
    pub fn four_roll(lambda: f64, rate: f64) -> Result<Self, InputError> {
        if !lambda.is_finite() || !rate.is_finite() {
            return Err(InputError::new("four_roll", "lambda and rate must be finite"));
        }
        if !(-1.0..=1.0).contains(&lambda) {
            return Err(InputError::new("lambda", format!("must lie in [−1, 1], got {lambda}")));
        }
        Self::new([[0.0, rate], [lambda * rate, 0.0]])
    }

    /// No imposed flow.
    pub fn quiescent() -> Self {
        Self { gradient: [[0.0; 2]; 2] }
    }

    /// `L_ij`.
    pub fn gradient(&self) -> [[f64; 2]; 2] {
        self.gradient
    }

    /// `u∞(x) = L·x`.
    pub fn velocity_at(&self, x: [f64; 2]) -> [f64; 2] {
        let l = self.gradient;
        [l[0][0] * x[0] + l[0][1] * x[1], l[1][0] * x[0] + l[1][1] * x[1]]
    }

    /// `Ω∞_z = (L_yx − L_xy)/2`, the angular velocity of the fluid.
    pub fn angular_velocity(&self) -> f64 {
        0.5 * (self.gradient[1][0] - self.gradient[0][1])
    }

    /// The rate of strain `E∞ = (L + Lᵀ)/2` (with `E∞_zz = 0`).
    pub fn strain_rate(&self) -> InPlaneTensor {
        let l = self.gradient;
        InPlaneTensor { xx: l[0][0], xy: 0.5 * (l[0][1] + l[1][0]), yy: l[1][1], zz: 0.0 }
    }

    /// True when the flow has a non-zero rate of strain.
    pub fn has_strain(&self) -> bool {
        let e = self.strain_rate();
        e.xx != 0.0 || e.xy != 0.0 || e.yy != 0.0
    }

    /// `Δ = −det L` (theory.md §7: `L² = Δ I`).
    pub fn discriminant(&self) -> f64 {
        let l = self.gradient;
        -(l[0][0] * l[1][1] - l[0][1] * l[1][0])
    }

    /// Hyperbolic, parabolic or elliptic (relative tolerance `1e-12` on Δ against `|L|²`),
    /// decided on `L` divided by the power of two nearest its largest entry — an exact
    /// rescaling, so a flow and any multiple of it by a power of two get the same class, and
    /// no rate is squared out of range.
    pub fn class(&self) -> FlowClass {
        let m = self.gradient.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        if m == 0.0 {
            return FlowClass::Quiescent;
        }
        let k = 2f64.powi(-(m.log2().round() as i32));
        let unit = Self { gradient: self.gradient.map(|r| r.map(|v| v * k)) };
        let scale: f64 = unit.gradient.iter().flatten().map(|v| v * v).sum();
        let d = unit.discriminant();
        if d.abs() <= 1e-12 * scale {
            FlowClass::Parabolic
        } else if d > 0.0 {
            FlowClass::Hyperbolic
        } else {
            FlowClass::Elliptic
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_roll_family_classifies_and_rejects_bad_input() {
        assert_eq!(LinearFlow::four_roll(1.0, 1.0).unwrap().class(), FlowClass::Hyperbolic);
        assert_eq!(LinearFlow::four_roll(0.0, 1.0).unwrap().class(), FlowClass::Parabolic);
        assert_eq!(LinearFlow::four_roll(-1.0, 1.0).unwrap().class(), FlowClass::Elliptic);
        let shear = LinearFlow::new([[0.0, 1.0], [0.0, 0.0]]).unwrap();
        assert_eq!(shear.velocity_at([0.0, 2.0]), [2.0, 0.0]);
        assert_eq!(shear.angular_velocity(), -0.5);
        assert!(LinearFlow::new([[1.0, 0.0], [0.0, 0.0]]).is_err());
        assert!(LinearFlow::new([[f64::NAN, 0.0], [0.0, 0.0]]).is_err());
        assert!(LinearFlow::four_roll(2.0, 1.0).is_err());
    }

    #[test]
    fn the_class_is_the_rate_one_class_at_both_ends_of_the_rate_range_and_beyond_is_refused() {
        let (lo, hi) = LinearFlow::RATE_RANGE;
        for lambda in [-1.0, -0.5, -1e-13, 0.0, 1e-13, 1e-3, 0.5, 1.0] {
            let one = LinearFlow::four_roll(lambda, 1.0).unwrap().class();
            for rate in [lo, 3.7 * lo, 1e-50, 1e50, hi / 3.7, hi, -hi] {
                assert_eq!(LinearFlow::four_roll(lambda, rate).unwrap().class(), one, "λ = {lambda}, rate {rate:e}");
            }
        }
        let g = [[0.3, 1.0], [0.2, -0.3]];
        let one = LinearFlow::new(g).unwrap().class();
        assert_eq!(LinearFlow::new(g.map(|r| r.map(|v| v * hi))).unwrap().class(), one);
        assert_eq!(LinearFlow::new(g.map(|r| r.map(|v| v * lo / 0.2))).unwrap().class(), one);
        for rate in [1e160, 1e-200, 1e300, 2.0 * hi, 0.5 * lo] {
            let e = LinearFlow::four_roll(0.5, rate).unwrap_err();
            assert!(e.why.contains("outside [1e-100, 1e100]"), "{rate:e}: {}", e.why);
        }
    }
}
