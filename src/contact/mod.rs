//! Contact between rough spheres (docs/theory.md "Rough spheres: contact").
//!
//! A library layer between the hydrodynamics (which supplies a mobility) and the time stepping
//! (which decides when to call it). It imports only lower modules (system, lattice, flow, sector,
//! twobody, error, and the solver's `PreparedProblem` in [`resolve`]).
//!
//! * [`ContactModel`]: the settings (`None`, hard contact at roughness height δ, compressible
//!   asperities), with validating constructors;
//! * [`geometry`]: contact pairs (minimum image, with the lattice shift), the approach-rate map
//!   `Gᵀ` and its transpose `G`, the Delassus operator `W = Gᵀ M G`;
//! * [`lcp`]: the linear complementarity problem `0 ≤ λ ⟂ Wλ + q ≥ 0` of hard contact (Yan et al.
//!   2020, J. Comput. Phys. 416:109524): a dense exact reference and the matrix-free projected
//!   Barzilai–Borwein gradient;
//! * [`friction`]: Coulomb friction at hard contacts (roll–slip, `|f| ≤ μλ`): the exact
//!   Stewart–Trinkle LCP by Lemke's method (dense) and staggered projections (matrix-free);
//! * [`asperity`]: the soft-contact force law, its stiffness and time scale;
//! * [`stress`]: the contact contribution to the particle stress and the contact number;
//! * [`resolve`]: one hydrodynamic evaluation with the contact forces it needs.
//!
//! Units: lengths physical (the sphere radius `a` sets them), forces physical, time physical;
//! roughness is given in radii (`δ/a`). Sign conventions: pair `(i, j)`, normal `n` **from j to
//! i**, a normal contact force `λ ≥ 0` is repulsive, `+λ n` on `i` and `−λ n` on `j`; a
//! tangential (friction) force `f` acts as `+f t` on `i`, `−f t` on `j`, `t = ẑ × n`, at the
//! middle of the line of centres (torques `−(r/2) f` on both; [`friction`]).

pub mod asperity;
pub mod friction;
pub mod geometry;
pub mod lcp;
pub mod resolve;
pub mod stress;

pub use asperity::AsperityLaw;
pub use geometry::{contact_pairs, ContactMap, ContactPair};

use crate::error::InputError;

/// Largest roughness accepted, in radii: beyond `δ = 0.5 a` the "asperities" are no longer a
/// small-scale perturbation of smooth-sphere hydrodynamics (the studied values are 1e-3 … 1e-2).
pub const MAX_ROUGHNESS: f64 = 0.5;

/// Largest Coulomb friction coefficient accepted (a guard against typing errors; measured
/// values for the studied particles are O(0.1–1), Davis et al. 2003).
pub const MAX_FRICTION: f64 = 100.0;

fn check_roughness(roughness: f64) -> Result<(), InputError> {
    if !roughness.is_finite() || roughness <= 0.0 {
        return Err(InputError::new(
            "roughness",
            format!("must be a positive finite height in sphere radii (δ/a, e.g. 1e-2 or 1e-3), got {roughness}"),
        ));
    }
    let floor = crate::twobody::DEFAULT_MIN_GAP;
    if roughness <= floor {
        return Err(InputError::new(
            "roughness",
            format!("is {roughness:e} radii, not above the gap floor {floor:e} a that the time stepping holds every pair at: no contact could occur"),
        ));
    }
    if roughness >= MAX_ROUGHNESS {
        return Err(InputError::new(
            "roughness",
            format!("is {roughness} radii; it must be below {MAX_ROUGHNESS} a (roughness is a small surface height; the studied values are 1e-3 … 1e-2)"),
        ));
    }
    Ok(())
}

fn check_friction(friction: f64) -> Result<(), InputError> {
    if !friction.is_finite() || friction < 0.0 {
        return Err(InputError::new(
            "friction",
            format!("the Coulomb coefficient μ_f must be finite and ≥ 0 (0 = frictionless), got {friction}"),
        ));
    }
    if friction > MAX_FRICTION {
        return Err(InputError::new(
            "friction",
            format!("is {friction}; values above {MAX_FRICTION} are not physical"),
        ));
    }
    Ok(())
}

/// Hard contact: surfaces touch when the gap `h = r − 2a` reaches the roughness height `δ`; a
/// normal force `λ ≥ 0` acts then, just large enough to stop further approach, and is released
/// when it would turn tensile (da Cunha & Hinch 1996 JFM 309:211; Wilson & Davis 2000 JFM
/// 421:339). With `friction = μ > 0` a tangential Coulomb force `|f| ≤ μλ` acts too: the
/// contact sticks (rolls without slip) below the bound and slides at it ([`friction`]; Wilson &
/// Davis 2002 JFM 452:425). Defaults: none for `roughness` (must be given), `friction = 0`
/// (frictionless).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HardContact {
    roughness: f64,
    friction: f64,
}

impl HardContact {
    /// Frictionless hard contact at roughness `δ/a` (dimensionless, `0 < δ/a < 0.5`).
    pub fn new(roughness: f64) -> Result<Self, InputError> {
        Self::with_friction(roughness, 0.0)
    }

    /// Hard contact at roughness `δ/a` with Coulomb coefficient `μ_f ≥ 0` (`|F_t| ≤ μ_f λ`).
    /// Errors name `roughness` or `friction`.
    pub fn with_friction(roughness: f64, friction: f64) -> Result<Self, InputError> {
        check_roughness(roughness)?;
        check_friction(friction)?;
        Ok(Self { roughness, friction })
    }

    /// Roughness height `δ/a` (radii).
    pub fn roughness(&self) -> f64 {
        self.roughness
    }

    /// Contact gap `δ` in physical length for spheres of radius `a`.
    pub fn contact_gap(&self, radius: f64) -> f64 {
        self.roughness * radius
    }

    /// Coulomb friction coefficient `μ_f` (dimensionless).
    pub fn friction(&self) -> f64 {
        self.friction
    }
}

/// Compressible asperities (soft contact): below the roughness height the asperity layer is
/// compressed and pushes the spheres apart with `F(h) = F0 g((δ − h)/δ)`, `F0 = ff·6πμa²G/δ²`
/// ([`asperity`] states the law, its source status and its hard limit), optionally with Coulomb
/// friction `|f| ≤ μλ` on the asperity force `λ`. Defaults: `law =`
/// [`AsperityLaw::Hyperbolic`], `friction = 0`; `roughness` and `force_factor` must be given
/// (studied: δ/a = 0.0034, 0.0044; ff = 1e-4 … 3e-4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AsperityContact {
    roughness: f64,
    force_factor: f64,
    law: AsperityLaw,
    friction: f64,
}

/// Largest force factor accepted (beyond it the asperity time scale is far below any step the
/// integrator could take; use hard contact instead).
pub const MAX_FORCE_FACTOR: f64 = 1e12;

impl AsperityContact {
    /// Asperities of height `δ/a` and force factor `ff > 0` (dimensionless), with the default
    /// law and no friction.
    pub fn new(roughness: f64, force_factor: f64) -> Result<Self, InputError> {
        Self::with_law(roughness, force_factor, AsperityLaw::default(), 0.0)
    }

    /// Full constructor. Errors name `roughness`, `force_factor`, `law.exponent` or `friction`.
    /// With `friction = μ > 0` the asperity force `λ` of a compressed pair bounds a tangential
    /// Coulomb force `|f| ≤ μλ` (the same roll–slip law as hard contact, with λ the law's force).
    pub fn with_law(roughness: f64, force_factor: f64, law: AsperityLaw, friction: f64) -> Result<Self, InputError> {
        check_roughness(roughness)?;
        if !force_factor.is_finite() || force_factor <= 0.0 {
            return Err(InputError::new(
                "force_factor",
                format!(
                    "must be a positive finite number (ff: the asperity force scale is ff·6πμa²G/δ²), got {force_factor}"
                ),
            ));
        }
        if force_factor > MAX_FORCE_FACTOR {
            return Err(InputError::new(
                "force_factor",
                format!("is {force_factor:e}; above {MAX_FORCE_FACTOR:e} the asperities are rigid for any step: use hard contact"),
            ));
        }
        law.validate()?;
        // too soft: the typical contact load 2·6πμa²G ([`asperity`], "Normalisation") would
        // squeeze a pair to the gap floor, and the law would hold nothing apart
        let floor = crate::twobody::DEFAULT_MIN_GAP;
        let squeezed = asperity::equilibrium_gap(law, roughness, force_factor / (roughness * roughness), 2.0);
        if squeezed.is_nan() || squeezed <= floor {
            return Err(InputError::new(
                "force_factor",
                format!(
                    "is {force_factor:e}: the typical contact load 2·6πμa²G would squeeze the asperities of height {roughness} a to a gap of {squeezed:.3e} a, not above the gap floor {floor:e} a (they would hold nothing apart); raise it (studied: 1e-4 … 3e-4)"
                ),
            ));
        }
        check_friction(friction)?;
        Ok(Self { roughness, force_factor, law, friction })
    }

    /// Roughness height `δ/a` (radii): asperities touch at gap `h = δ`.
    pub fn roughness(&self) -> f64 {
        self.roughness
    }

    /// Force factor `ff` (dimensionless).
    pub fn force_factor(&self) -> f64 {
        self.force_factor
    }

    /// The law `g`.
    pub fn law(&self) -> AsperityLaw {
        self.law
    }

    /// Coulomb friction coefficient `μ_f`.
    pub fn friction(&self) -> f64 {
        self.friction
    }

    /// The force scale `F0 = ff·6πμa²G/δ²` (force; `δ` in radii) for viscosity `μ`, radius `a`
    /// and flow rate scale `G` (1/time). The `1/δ²` is our normalisation choice (see
    /// [`asperity`], "Normalisation"): with it the studied `ff = 1e-4 … 3e-4` at `δ = 3.4e-3,
    /// 4.4e-3 a` compress the layer by 7–28 % under the typical contact load `2·6πμa²G`.
    pub fn force_scale(&self, viscosity: f64, radius: f64, rate: f64) -> f64 {
        self.force_factor * 6.0 * std::f64::consts::PI * viscosity * radius * radius * rate
            / (self.roughness * self.roughness)
    }

    /// The repulsive asperity force (force, ≥ 0) at surface gap `h` (physical length), see
    /// [`asperity::force`].
    pub fn force(&self, gap: f64, viscosity: f64, radius: f64, rate: f64) -> f64 {
        asperity::force(self.law, gap / radius, self.roughness, self.force_scale(viscosity, radius, rate))
    }

    /// The asperity normal force of every pair of `pairs` (force, ≥ 0, repulsive; apply to the
    /// particles with [`ContactMap::apply_g`]). `+∞` for a divergent law at `h ≤ 0` (an overlap
    /// the step control should have rejected).
    pub fn pair_forces(&self, pairs: &[ContactPair], viscosity: f64, radius: f64, rate: f64) -> Vec<f64> {
        pairs.iter().map(|p| self.force(p.gap, viscosity, radius, rate)).collect()
    }

    /// The shortest asperity relaxation time over `pairs` ([`asperity::time_scale`]; time),
    /// `+∞` when no pair is compressed: a bound for the time step.
    pub fn shortest_time_scale(&self, pairs: &[ContactPair], viscosity: f64, radius: f64, rate: f64) -> f64 {
        let f0 = self.force_scale(viscosity, radius, rate);
        pairs
            .iter()
            .map(|p| asperity::time_scale(self.law, p.gap / radius, self.roughness, f0, viscosity, radius))
            .fold(f64::INFINITY, f64::min)
    }
}

/// The contact model of a scene. Default: [`ContactModel::None`] (smooth spheres: lubrication
/// alone keeps them apart).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum ContactModel {
    /// Smooth spheres, no contact forces.
    #[default]
    None,
    /// Rigid asperities: complementarity contact at `h = δ`.
    Hard(HardContact),
    /// Compressible asperities: a repulsive force law below `h = δ`.
    Asperity(AsperityContact),
}

impl ContactModel {
    /// Roughness height `δ/a` (radii), if the model has one.
    pub fn roughness(&self) -> Option<f64> {
        match self {
            ContactModel::None => None,
            ContactModel::Hard(h) => Some(h.roughness()),
            ContactModel::Asperity(s) => Some(s.roughness()),
        }
    }

    /// Coulomb friction coefficient (0 when there is no contact model).
    pub fn friction(&self) -> f64 {
        match self {
            ContactModel::None => 0.0,
            ContactModel::Hard(h) => h.friction(),
            ContactModel::Asperity(s) => s.friction(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constructors_validate_and_name_the_parameter() {
        assert!(HardContact::new(1e-2).is_ok());
        for bad in [0.0, -1e-3, f64::NAN, f64::INFINITY, 0.5, 2.0] {
            let e = HardContact::new(bad).unwrap_err();
            assert_eq!(e.what, "roughness", "{bad}");
        }
        assert_eq!(HardContact::with_friction(1e-3, -0.1).unwrap_err().what, "friction");
        assert_eq!(HardContact::with_friction(1e-3, f64::NAN).unwrap_err().what, "friction");
        assert_eq!(AsperityContact::new(0.0034, 0.0).unwrap_err().what, "force_factor");
        assert_eq!(AsperityContact::new(0.0034, f64::INFINITY).unwrap_err().what, "force_factor");
        assert_eq!(
            AsperityContact::with_law(0.0034, 1e-4, AsperityLaw::InversePower { exponent: 0.0 }, 0.0).unwrap_err().what,
            "law.exponent"
        );
        let s = AsperityContact::new(0.0044, 2e-4).unwrap();
        assert_eq!(s.law(), AsperityLaw::Hyperbolic);
        assert_eq!(ContactModel::default(), ContactModel::None);
        assert_eq!(ContactModel::Asperity(s).roughness(), Some(0.0044));
    }
}
