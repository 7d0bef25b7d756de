//! One right-hand side of rough-sphere dynamics: the hydrodynamic solve of a configuration with
//! the contact forces its pairs need (theory.md "Rough spheres: contact").
//!
//! * **Hard contact**, velocity level: the pairs within the landing band of contact
//!   (`h ≤ δ(1 + band)`, the time stepping steps onto `h = δ` as an event) get normal forces
//!   `λ ≥ 0 ⟂ ḣ = ḣ⁰ + Wλ ≥ 0` — a pair at contact may roll and separate but not approach; a
//!   force that would pull is released. `ḣ⁰` are the approach rates of the solve without contact
//!   forces; `W = Gᵀ M G` is applied through the prepared hydrodynamic problem (one solve with the
//!   flow off per product, [`crate::solver::PreparedProblem`]). The dense path forms `W` (one
//!   back-substitution per pair) and solves the LCP exactly ([`lcp::solve_dense`]); the fast path
//!   iterates projected Barzilai–Borwein ([`lcp::solve_bbpgd`]), one fast solve per iteration,
//!   started from zero so that an evaluation is a function of the configuration alone (a restart
//!   reproduces it bit for bit). The answer is a function of the configuration only, not of the
//!   step, so the stages of an embedded Runge–Kutta step and its FSAL reuse see one right-hand
//!   side. Drift below `δ` over a step is removed by the stepping's projection (counted).
//!   With friction `μ > 0` the same pairs get tangential forces too, `|f| ≤ μλ` with stick
//!   (`v = 0`) or slip (`f v ≤ 0`): the frictional problem of [`super::friction`] with the slip
//!   rates `v⁰` of the solve without contact forces, `W` now `2m × 2m` through solves with forces
//!   and torques; dense: Lemke + polish ([`friction::solve_dense`]); fast: staggered projections
//!   ([`friction::solve_staggered`]) from zero. At `μ = 0` none of this runs.
//! * **Compressible asperities**: the force law of every pair below `δ` added to the loads; one
//!   solve. With friction `μ > 0` the law's force `λ` bounds a tangential Coulomb force
//!   `|f| ≤ μλ` (stick/slip, [`super::friction::solve_tangential_dense`]), solved after that
//!   solve and applied with one more.
//! * **None**: one solve, nothing else.

use super::friction::{self, StaggeredOptions};
use super::geometry::{contact_pairs, ContactMap, ContactPair};
use super::lcp::{self, BbOptions};
use super::ContactModel;
use crate::error::SolveError;
use crate::solver::{HydrodynamicSettings, Method, PreparedProblem, Solution};
use crate::system::Suspension;

/// The contact pairs of one evaluation and their normal (and tangential) forces.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ContactForces {
    /// Pairs within reach of contact (minimum image).
    pub pairs: Vec<ContactPair>,
    /// Normal force on each pair (force, ≥ 0, repulsive).
    pub lambda: Vec<f64>,
    /// Tangential (Coulomb friction) force on each pair (force; on `i` along `t = ẑ × n`,
    /// `|f| ≤ μλ`, [`super::friction`]); **empty** when the model has no friction.
    pub tangential: Vec<f64>,
    /// LCP iterations (fast path) or pivots (dense); 0 without an LCP.
    pub iterations: usize,
    /// Relative minimum-map residual of the LCP (0 without one).
    pub residual: f64,
}

impl ContactForces {
    /// Pairs carrying a force (`λ > 0`).
    pub fn active(&self) -> usize {
        self.lambda.iter().filter(|l| **l > 0.0).count()
    }

    /// The contact stress of these forces in a cell of area `area` (length²; force/length):
    /// [`super::stress::contact_stress`] without friction, the symmetric part of the full
    /// dipole ([`super::stress::frictional_contact_stress`]) with it.
    pub fn stress(&self, area: f64) -> crate::sector::InPlaneTensor {
        if self.tangential.is_empty() {
            super::stress::contact_stress(&self.pairs, &self.lambda, area)
        } else {
            super::stress::frictional_contact_stress(&self.pairs, &self.lambda, &self.tangential, area)
        }
    }
}

/// How the LCP of hard contact is solved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LcpMethod {
    /// Form `W` and solve exactly (dense reference; small contact sets).
    Dense,
    /// Projected Barzilai–Borwein to this relative residual.
    Iterative(f64),
}

impl LcpMethod {
    /// The LCP method that matches a solver: exact on the dense path (the reference), projected
    /// Barzilai–Borwein on the fast path, to a third of the solver's tolerance so the contact
    /// forces' error stays below the hydrodynamic one.
    pub fn for_hydrodynamics(settings: &HydrodynamicSettings) -> Self {
        match settings.method {
            Method::Dense => Self::Dense,
            Method::Fast => Self::Iterative(settings.fast.tolerance / 3.0),
        }
    }
}

/// Solves the configuration `s` (its own external loads, imposed flow on) prepared as `problem`
/// with the contact forces of `model`; `band` is the relative width of the contact band of hard
/// contact (pairs with `h ≤ δ(1 + band)` are constrained).
pub fn solve_with_contact(
    model: &ContactModel,
    problem: &dyn PreparedProblem,
    s: &Suspension,
    band: f64,
    method: LcpMethod,
) -> Result<(Solution, ContactForces), SolveError> {
    let a = s.radius();
    let n = s.len();
    match model {
        ContactModel::None => Ok((problem.solve(s.forces(), s.torques(), true)?, ContactForces::default())),
        ContactModel::Asperity(asp) => {
            let rate = crate::lattice::reproducing::flow_rate_scale(s.flow());
            let rate = if rate > 0.0 { rate } else { 1.0 };
            let pairs = contact_pairs(s.domain(), s.positions(), a, asp.roughness() * a);
            if pairs.is_empty() {
                return Ok((problem.solve(s.forces(), s.torques(), true)?, ContactForces::default()));
            }
            let lambda = asp.pair_forces(&pairs, s.viscosity(), a, rate);
            let map = ContactMap::new(pairs, n);
            let forces = with_contact(&map, &lambda, s.forces());
            let sol = problem.solve(&forces, s.torques(), true)?;
            if asp.friction() > 0.0 && lambda.iter().any(|l| *l > 0.0) {
                return asperity_friction(asp.friction(), map, lambda, sol, problem, s, method);
            }
            Ok((
                sol,
                ContactForces { pairs: map.pairs().to_vec(), lambda, tangential: vec![], iterations: 0, residual: 0.0 },
            ))
        }
        ContactModel::Hard(hard) if hard.friction() > 0.0 => {
            solve_with_friction(hard.friction(), hard.contact_gap(a) * (1.0 + band), problem, s, method)
        }
        ContactModel::Hard(hard) => {
            let sol0 = problem.solve(s.forces(), s.torques(), true)?;
            let reach = hard.contact_gap(a) * (1.0 + band);
            let pairs = contact_pairs(s.domain(), s.positions(), a, reach);
            if pairs.is_empty() {
                return Ok((sol0, ContactForces::default()));
            }
            let map = ContactMap::new(pairs, n);
            let q = map.approach_rates(&sol0.velocities, s.flow());
            if q.iter().all(|v| *v >= 0.0) {
                let m = map.len();
                return Ok((
                    sol0,
                    ContactForces {
                        pairs: map.pairs().to_vec(),
                        lambda: vec![0.0; m],
                        tangential: vec![],
                        iterations: 0,
                        residual: 0.0,
                    },
                ));
            }
            let zero_t = vec![0.0; n];
            let mobility = |f: &[[f64; 2]], u: &mut [[f64; 2]]| -> Result<(), SolveError> {
                let r = problem.solve(f, &zero_t, false)?;
                u.copy_from_slice(&r.velocities);
                Ok(())
            };
            let (lambda, iterations, residual) = match method {
                LcpMethod::Dense => {
                    let w = map.dense_delassus(mobility)?;
                    let l = lcp::solve_dense(&w, &q)?;
                    (l.lambda, l.pivots, l.residual)
                }
                LcpMethod::Iterative(tolerance) => {
                    let mut l = vec![0.0; map.len()];
                    let rep = lcp::solve_bbpgd(
                        map.delassus(mobility),
                        &q,
                        &mut l,
                        BbOptions { tolerance, ..BbOptions::default() },
                    )?;
                    if !rep.converged {
                        return Err(SolveError::NotConverged(format!(
                            "the contact LCP ({} pairs) stopped after {} iterations at residual {:.2e} (asked {tolerance:.1e})",
                            map.len(),
                            rep.iterations,
                            rep.residual
                        )));
                    }
                    (l, rep.iterations, rep.residual)
                }
            };
            if lambda.iter().all(|l| *l == 0.0) {
                return Ok((
                    sol0,
                    ContactForces { pairs: map.pairs().to_vec(), lambda, tangential: vec![], iterations, residual },
                ));
            }
            let forces = with_contact(&map, &lambda, s.forces());
            let sol = problem.solve(&forces, s.torques(), true)?;
            Ok((sol, ContactForces { pairs: map.pairs().to_vec(), lambda, tangential: vec![], iterations, residual }))
        }
    }
}

/// Hard contact with Coulomb friction `mu > 0` among the pairs within `reach` (gap, length):
/// the approach and slip rates `(ḣ⁰, v⁰)` of the solve without contact forces drive the
/// frictional problem of [`super::friction`]; `W` maps `(λ, f)` to `(ḣ, v)` through solves with
/// the flow off (forces and torques); the dense path forms it (`2m` back-substitutions) and
/// solves exactly (Lemke + polish), the fast path iterates staggered projections (each product
/// one warm-started fast solve) to the relative residual asked. Without any approaching pair no
/// force acts (`λ = 0` forces `f = 0`).
fn solve_with_friction(
    mu: f64,
    reach: f64,
    problem: &dyn PreparedProblem,
    s: &Suspension,
    method: LcpMethod,
) -> Result<(Solution, ContactForces), SolveError> {
    let (a, n) = (s.radius(), s.len());
    let sol0 = problem.solve(s.forces(), s.torques(), true)?;
    let pairs = contact_pairs(s.domain(), s.positions(), a, reach);
    if pairs.is_empty() {
        return Ok((sol0, ContactForces::default()));
    }
    let map = ContactMap::new(pairs, n);
    let m = map.len();
    let qn = map.approach_rates(&sol0.velocities, s.flow());
    if qn.iter().all(|v| *v >= 0.0) {
        let c = ContactForces {
            pairs: map.pairs().to_vec(),
            lambda: vec![0.0; m],
            tangential: vec![0.0; m],
            iterations: 0,
            residual: 0.0,
        };
        return Ok((sol0, c));
    }
    let qt = map.slip_rates(&sol0.velocities, &sol0.angular_velocities, s.flow());
    let q: Vec<f64> = qn.iter().chain(&qt).copied().collect();
    let mobility = |f: &[[f64; 2]], t: &[f64], u: &mut [[f64; 2]], w: &mut [f64]| -> Result<(), SolveError> {
        let r = problem.solve(f, t, false)?;
        u.copy_from_slice(&r.velocities);
        w.copy_from_slice(&r.angular_velocities);
        Ok(())
    };
    let (lambda, tangential, iterations, residual) = match method {
        LcpMethod::Dense => {
            let w = map.dense_delassus_friction(mobility)?;
            let sol = friction::solve_dense(&w, &q, mu)?;
            (sol.lambda, sol.tangential, sol.iterations, sol.residual)
        }
        LcpMethod::Iterative(tolerance) => {
            let mut mob = mobility;
            let (mut l, mut f) = (vec![0.0; m], vec![0.0; m]);
            let rep = friction::solve_staggered(
                |x: &[f64], o: &mut [f64]| map.apply_delassus_friction(&mut mob, x, o),
                &q,
                mu,
                &mut l,
                &mut f,
                StaggeredOptions { tolerance, ..StaggeredOptions::default() },
            )?;
            if !rep.converged {
                return Err(SolveError::NotConverged(format!(
                    "the frictional contact problem ({m} pairs, μ = {mu}) stopped after {} staggered rounds at residual {:.2e} (asked {tolerance:.1e})",
                    rep.rounds, rep.residual
                )));
            }
            (l, f, rep.rounds, rep.residual)
        }
    };
    let contacts = ContactForces { pairs: map.pairs().to_vec(), lambda, tangential, iterations, residual };
    if contacts.lambda.iter().all(|l| *l == 0.0) {
        return Ok((sol0, contacts));
    }
    let mut forces = vec![[0.0; 2]; n];
    let mut torques = vec![0.0; n];
    map.apply_g_friction(&contacts.lambda, &contacts.tangential, &mut forces, &mut torques);
    for (fi, e) in forces.iter_mut().zip(s.forces()) {
        fi[0] += e[0];
        fi[1] += e[1];
    }
    for (ti, e) in torques.iter_mut().zip(s.torques()) {
        *ti += e;
    }
    let sol = problem.solve(&forces, &torques, true)?;
    Ok((sol, contacts))
}

/// Coulomb friction on top of the asperity forces `lambda` (given by the law): the tangential
/// problem with bounds `μλ` ([`friction::solve_tangential_dense`] on the formed `W_tt` on the
/// dense path, box-projected Barzilai–Borwein on the fast one, [`lcp::solve_bbpgd_box`]) driven
/// by the slip rates of `sol` (the solve with the asperity forces), then one more solve with
/// both forces and the friction torques.
fn asperity_friction(
    mu: f64,
    map: ContactMap,
    lambda: Vec<f64>,
    sol: Solution,
    problem: &dyn PreparedProblem,
    s: &Suspension,
    method: LcpMethod,
) -> Result<(Solution, ContactForces), SolveError> {
    let (m, n) = (map.len(), s.len());
    let v0 = map.slip_rates(&sol.velocities, &sol.angular_velocities, s.flow());
    let bound: Vec<f64> = lambda.iter().map(|l| mu * l).collect();
    let mut mobility = |f: &[[f64; 2]], t: &[f64], u: &mut [[f64; 2]], w: &mut [f64]| -> Result<(), SolveError> {
        let r = problem.solve(f, t, false)?;
        u.copy_from_slice(&r.velocities);
        w.copy_from_slice(&r.angular_velocities);
        Ok(())
    };
    // f ↦ W_tt f: the slip part of W(0, f)
    let mut x = vec![0.0; 2 * m];
    let mut y = vec![0.0; 2 * m];
    let mut apply = |f: &[f64], o: &mut [f64]| -> Result<(), SolveError> {
        x[..m].iter_mut().for_each(|v| *v = 0.0);
        x[m..].copy_from_slice(f);
        map.apply_delassus_friction(&mut mobility, &x, &mut y)?;
        o.copy_from_slice(&y[m..]);
        Ok(())
    };
    let (tangential, iterations, residual) = match method {
        LcpMethod::Dense => {
            let wtt = super::geometry::dense_symmetric(m, &mut apply)?;
            let t = friction::solve_tangential_dense(&wtt, &v0, &bound)?;
            (t.tangential, t.iterations, t.residual)
        }
        LcpMethod::Iterative(tolerance) => {
            let lo: Vec<f64> = bound.iter().map(|b| -b).collect();
            let mut f = vec![0.0; m];
            let rep =
                lcp::solve_bbpgd_box(apply, &v0, &lo, &bound, &mut f, BbOptions { tolerance, ..BbOptions::default() })?;
            if !rep.converged {
                return Err(SolveError::NotConverged(format!(
                    "the tangential asperity contact problem ({m} pairs) stopped after {} iterations at residual {:.2e} (asked {tolerance:.1e})",
                    rep.iterations, rep.residual
                )));
            }
            (f, rep.iterations, rep.residual)
        }
    };
    let mut forces = vec![[0.0; 2]; n];
    let mut torques = vec![0.0; n];
    map.apply_g_friction(&lambda, &tangential, &mut forces, &mut torques);
    for (fi, e) in forces.iter_mut().zip(s.forces()) {
        fi[0] += e[0];
        fi[1] += e[1];
    }
    for (ti, e) in torques.iter_mut().zip(s.torques()) {
        *ti += e;
    }
    let sol = problem.solve(&forces, &torques, true)?;
    Ok((sol, ContactForces { pairs: map.pairs().to_vec(), lambda, tangential, iterations, residual }))
}

/// External forces plus the contact forces `G λ`.
fn with_contact(map: &ContactMap, lambda: &[f64], external: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut f = vec![[0.0; 2]; map.particles()];
    map.apply_g(lambda, &mut f);
    for (fi, e) in f.iter_mut().zip(external) {
        fi[0] += e[0];
        fi[1] += e[1];
    }
    f
}
