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
