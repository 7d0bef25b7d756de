//! Solvers of the Stokesian Dynamics problem: given the external forces and torques on every
//! particle and the imposed linear flow, find the particle velocities, angular velocities and
//! stresslets.
//!
//! [`HydrodynamicSolver`] is the interface every method implements; [`dense::DenseSolver`] is
//! the O(N³) reference that checks all others.

pub mod dense;
pub mod fast;
pub mod force_form;
pub mod krylov;
pub mod saddle;
pub mod schur;

use crate::error::SolveError;
use crate::sector::InPlaneTensor;
use crate::system::Suspension;

/// The answer to one hydrodynamic solve, in physical units.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// Particle velocities `U` (length/time), including the imposed flow.
    pub velocities: Vec<[f64; 2]>,
    /// Angular velocities `Ω_z` (1/time), including the fluid's.
    pub angular_velocities: Vec<f64>,
    /// Stresslets `S` (force × length), signed so that a force-free sphere alone in a flow with
    /// rate of strain `E` has `S = +(20/3)πμa³E` and the particle stress is `n⟨S⟩`.
    /// Zero at the FT level.
    pub stresslets: Vec<InPlaneTensor>,
}

impl Solution {
    /// Errors if any entry is not finite (a solver never reports garbage).
    pub fn check_finite(&self) -> Result<(), SolveError> {
        for (i, u) in self.velocities.iter().enumerate() {
            if !u.iter().all(|v| v.is_finite()) {
                return Err(SolveError::NonFinite(format!("velocity of particle {i}")));
            }
        }
        if let Some(i) = self.angular_velocities.iter().position(|w| !w.is_finite()) {
            return Err(SolveError::NonFinite(format!("angular velocity of particle {i}")));
        }
        for (i, s) in self.stresslets.iter().enumerate() {
            if ![s.xx, s.xy, s.yy, s.zz].iter().all(|v| v.is_finite()) {
                return Err(SolveError::NonFinite(format!("stresslet of particle {i}")));
            }
        }
        Ok(())
    }
}

/// A method that solves the SD problem for a suspension.
pub trait HydrodynamicSolver {
    /// Short name reported in output (`"dense"`, `"fast"`).
    fn name(&self) -> &'static str;
    /// Solves for the motion and stresslets of the particles of `suspension`.
    fn solve(&self, suspension: &Suspension) -> Result<Solution, SolveError>;
}

/// Checks the reduced loads and imposed strain handed to a Krylov-based solve (`what` names the
/// solve in messages) and returns the number of particles `N` and the unknowns a particle of the
/// far-field operator of dimension `dim` (6 at FTS, 3 at FT).
pub(crate) fn check_krylov_input(
    what: &str,
    dim: usize,
    forces_reduced: &[f64],
    einf_components: &[f64; 3],
) -> Result<(usize, usize), SolveError> {
    use crate::error::InputError;
    use crate::sector::{DOF, RIGID_DOF};
    if forces_reduced.len() % RIGID_DOF != 0 || forces_reduced.is_empty() {
        return Err(InputError::new(
            format!("{what} forces"),
            format!("have length {}, expected 3 (F_x, F_y, T_z) per particle", forces_reduced.len()),
        )
        .into());
    }
    if let Some(i) = forces_reduced.iter().position(|f| !f.is_finite()) {
        return Err(InputError::new(format!("{what} forces[{i}]"), "is not finite").into());
    }
    if let Some(q) = einf_components.iter().position(|e| !e.is_finite()) {
        return Err(InputError::new(format!("{what} E∞ component {q}"), "is not finite").into());
    }
    let n = forces_reduced.len() / RIGID_DOF;
    let d = if dim == DOF * n {
        DOF
    } else if dim == RIGID_DOF * n {
        RIGID_DOF
    } else {
        return Err(InputError::new(
            format!("{what} M∞"),
            format!("has dimension {dim}, expected {} (FTS) or {} (FT) for {n} particles", DOF * n, RIGID_DOF * n),
        )
        .into());
    };
    if d == RIGID_DOF && einf_components.iter().any(|e| *e != 0.0) {
        return Err(InputError::new(
            format!("{what} E∞"),
            "is non-zero but M∞ is FT-sized (3N): a straining flow needs the FTS mobility (6N)",
        )
        .into());
    }
    Ok((n, d))
}

/// External loads of `s` in reduced units (`a = μ = 1`): `(F/μa², T/μa³)` per particle, `3N`.
pub fn reduced_loads(s: &Suspension) -> Vec<f64> {
    let (a, mu) = (s.radius(), s.viscosity());
    (0..s.len())
        .flat_map(|p| {
            [s.forces()[p][0] / (mu * a * a), s.forces()[p][1] / (mu * a * a), s.torques()[p] / (mu * a * a * a)]
        })
        .collect()
}

/// Physical [`Solution`] from reduced rigid velocities `v = ((U − u∞)/a, Ω − Ω∞)` (`3N`) and,
/// at the FTS level, the stresslet components exerted on the fluid `s_α` (`3N`).
pub fn physical_solution(
    s: &Suspension,
    v: &[f64],
    stresslets_on_fluid: Option<&[f64]>,
) -> Result<Solution, SolveError> {
    let (a, mu) = (s.radius(), s.viscosity());
    let omega_inf = s.flow().angular_velocity();
    let n = s.len();
    let mut sol = Solution {
        velocities: Vec::with_capacity(n),
        angular_velocities: Vec::with_capacity(n),
        stresslets: Vec::with_capacity(n),
    };
    for p in 0..n {
        let uinf = s.flow().velocity_at(s.positions()[p]);
        sol.velocities.push([uinf[0] + a * v[3 * p], uinf[1] + a * v[3 * p + 1]]);
        sol.angular_velocities.push(omega_inf + v[3 * p + 2]);
        let st = match stresslets_on_fluid {
            // internal s is exerted on the fluid: report −s in physical units
            Some(sv) => {
                InPlaneTensor::from_components(&[sv[3 * p], sv[3 * p + 1], sv[3 * p + 2]]).scaled(-mu * a * a * a)
            }
            None => InPlaneTensor::default(),
        };
        sol.stresslets.push(st);
    }
    sol.check_finite()?;
    Ok(sol)
}
