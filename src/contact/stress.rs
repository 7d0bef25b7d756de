//! Contact stress and contact number.
//!
//! The contact forces are interparticle forces, so they enter the particle stress through the
//! force-dipole term of `rheology::particle_stress` (Batchelor 1970; Brady & Bossis 1988):
//!
//! ```text
//! Σᶜ = −(1/A) Σ_pairs sym(d_α ⊗ F_α),     F_α = λ_α n_α  (force on i from j),  d_α = x_i − x_j,
//! ```
//!
//! i.e. `Σᶜ = −(1/A) Σ λ_α r_α n_α n_α` for normal contacts (force/length, a 2D stress; only the
//! in-plane entries, `zz = 0`). A repulsive contact (`λ > 0`) gives a **negative** (compressive)
//! stress along its normal. In pure strain `E = ε diag(−1, 1)` compressing along the line of
//! centres `n = x̂` its contribution to the dissipation is `Σᶜ:E = −(1/A) λ r (n·E·n) =
//! +λ r ε/A > 0`: contacts held by a compressive flow raise the viscosity `η = Σ:E/(2E:E)`.

use super::geometry::ContactPair;
use crate::sector::InPlaneTensor;

/// `Σᶜ = −(1/A) Σ_α λ_α r_α n_α n_α` (force/length) for pair normal forces `lambda` (force,
/// repulsive positive) and cell area `area` (length²). `zz` is left 0 (no out-of-plane force).
pub fn contact_stress(pairs: &[ContactPair], lambda: &[f64], area: f64) -> InPlaneTensor {
    assert_eq!(pairs.len(), lambda.len());
    let mut t = InPlaneTensor::default();
    for (p, &l) in pairs.iter().zip(lambda) {
        let (d, f) = (p.separation, [l * p.normal[0], l * p.normal[1]]);
        t.xx -= d[0] * f[0];
        t.yy -= d[1] * f[1];
        t.xy -= 0.5 * (d[0] * f[1] + d[1] * f[0]);
    }
    t.scaled(1.0 / area)
}

/// The contact stress with friction: `Σᶜ = −(1/A) Σ_α sym(d_α ⊗ F_α)`, `F_α = λ_α n_α + f_α t_α`
/// (force on `i` from `j`, `t = ẑ × n`), i.e. `−(1/A) Σ r (λ nn + f sym(nt))` (force/length;
/// `zz = 0`). **Only the symmetric part is reported**, and it is the whole contact contribution
/// to the (symmetric) suspension stress: the antisymmetric part of the dipole, `−(1/A) Σ r f
/// (nt − tn)/2`, is cancelled by the antisymmetric stress of the torques the particles pass to
/// the fluid — the particles are torque-free, so each carries a hydrodynamic torque equal and
/// opposite to the contact torques `−(r/2) f` on `i` and on `j`, and with the contact point at
/// `r/2` the pair of contact forces has no net couple (Batchelor 1970: the mean stress is
/// symmetric without external couples). The hydrodynamic stresslets returned by the solver
/// already contain the response to those torques.
pub fn frictional_contact_stress(
    pairs: &[ContactPair],
    lambda: &[f64],
    tangential: &[f64],
    area: f64,
) -> InPlaneTensor {
    assert_eq!(pairs.len(), lambda.len());
    assert_eq!(pairs.len(), tangential.len());
    let mut t = InPlaneTensor::default();
    for ((p, &l), &f) in pairs.iter().zip(lambda).zip(tangential) {
        let (n, tg) = (p.normal, [-p.normal[1], p.normal[0]]);
        let (d, force) = (p.separation, [l * n[0] + f * tg[0], l * n[1] + f * tg[1]]);
        t.xx -= d[0] * force[0];
        t.yy -= d[1] * force[1];
        t.xy -= 0.5 * (d[0] * force[1] + d[1] * force[0]);
    }
    t.scaled(1.0 / area)
}

/// Mean number of contacts per particle, `2 N_c / N`, counting pairs whose normal force exceeds
/// `threshold` (force; `0` counts every pair carrying any force).
pub fn contacts_per_particle(lambda: &[f64], particles: usize, threshold: f64) -> f64 {
    if particles == 0 {
        return 0.0;
    }
    2.0 * lambda.iter().filter(|&&l| l > threshold).count() as f64 / particles as f64
}
