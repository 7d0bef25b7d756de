//! The constrained first-order scheme ([`Scheme::ConstrainedEuler`], `run.scheme = "euler"`):
//! time stepping of contact dynamics in the manner of Stewart & Trinkle (1996, Int. J. Numer.
//! Meth. Eng. 39:2673), Anitescu & Potra (1997, Nonlinear Dyn. 14:231) and, for Stokes
//! suspensions, Yan, Corona, Malhotra, Veerapaneni & Shelley (2020, J. Comput. Phys.
//! 416:109524).
//!
//! One evaluation per step: at the state `x` the hydrodynamics is solved together with the
//! non-penetration problem over the coming step `Δt`,
//! `λ ≥ 0 ⟂ (h − h*)/Δt + ḣ ≥ 0` for every pair within reach
//! ([`crate::contact::resolve::solve_constrained`]), and the positions move by `Δt U`. The gap
//! of two points moving at constant velocities is convex in time, so the linearised gap is a
//! lower bound and the step keeps every pair in reach at `h ≥ h*` up to the complementarity
//! tolerance. `h*` is the middle of the landing band of the adaptive schemes' events, so hard
//! contact holds pairs at `δ(1 + ε/2)`, `ε` = [`CONTACT_BAND`], and the smooth spheres' floor at
//! `h_floor(1 + ε/2)`, `ε` = [`FLOOR_BAND`]; the tolerance is `ε/2` of the floor, so no gap ends
//! a step below it. A pair reaching contact is stopped by its force, not by cutting the step: the
//! step does not depend on how many pairs touch.
//!
//! Step: `Δt = min(max_step, max_displacement·a/max_i |U_i − u∞(x_i)|)/G` from the velocities of
//! the previous step (kept in [`State::next_step`], so a restart continues bit for bit), for
//! compressible asperities also at most half the shortest asperity relaxation time of the
//! compressed pairs (explicit Euler is stable below twice it). A step that nevertheless ends
//! with a pair below the floor (a pair that was out of reach, or an asperity layer crushed) is
//! rejected and retried at half the step (counted in [`State::rejected`]); at `min_step` the run
//! stops with an error naming the pair. Positions are first-order accurate; the statistics of a
//! sheared suspension converge with the step (docs/performance.md "Whole runs").

use super::{Cell, Scheme, Simulation, StepReport, CLOSE_PAIR_GAP};
use crate::contact::resolve::StepConstraint;
use crate::contact::{contact_pairs, ContactModel};
use crate::error::SolveError;

/// Largest relative step of a pair's gap per unit strain the reach of the contact problem
/// covers, beyond the particles' own non-affine moves: two touching spheres in a linear flow
/// separate at up to `2.2 a G` (the affine part, `|L r| ≤ 1.1 G r` in the flows of the scenes).
const AFFINE_APPROACH: f64 = 2.2;

impl<'a> Simulation<'a> {
    /// The step (time) the constrained scheme takes from the current state before output
    /// times: the state's proposal (or `max_step/G` at the start), at most half the shortest
    /// asperity relaxation time of the compressed pairs, never below `min_step/G`.
    pub(super) fn proposed_step(&self) -> f64 {
        let g = self.rate();
        let (dt_max, dt_min) = (self.control.max_step / g, self.control.min_step / g);
        let mut dt = self.state.next_step.unwrap_or(dt_max).min(dt_max);
        if let ContactModel::Asperity(asp) = &self.contact {
            let a = self.radius();
            let domain = self.domain_at(self.state.time);
            let pairs = contact_pairs(&domain, &self.state.positions, a, asp.roughness() * a);
            let tau = asp.shortest_time_scale(&pairs, self.template.viscosity(), a, g);
            dt = dt.min(0.5 * tau);
        }
        dt.max(dt_min)
    }

    /// The contact problem of a step of `dt` (time): pairs held at the middle of the landing
    /// band, reaching out as far as a pair can close in the step (twice the affine approach and
    /// the largest non-affine moves), end gaps to half the band.
    pub(super) fn step_constraint(&self, dt: f64) -> StepConstraint {
        let a = self.radius();
        let floor = self.floor();
        let strain = dt * self.rate();
        let target = floor * (1.0 + 0.5 * self.band);
        let reach = target + 2.0 * (AFFINE_APPROACH * strain + 2.0 * self.control.max_displacement) * a;
        StepConstraint { target, reach: reach.min(CLOSE_PAIR_GAP * a), dt, gap_tolerance: 0.5 * self.band * floor }
    }

    /// One step of the constrained scheme of at most `dt_cap` (time; module doc).
    pub(super) fn step_constrained(&mut self, dt_cap: f64) -> Result<StepReport, SolveError> {
        debug_assert_eq!(self.control.scheme, Scheme::ConstrainedEuler);
        let t = self.state.time;
        let g = self.rate();
        let dt_min = self.control.min_step / g;
        let proposal = self.proposed_step();
        let mut dt = proposal;
        if dt_cap <= dt {
            dt = dt_cap;
        } else if dt_cap < 2.0 * dt {
            dt = 0.5 * dt_cap;
        }
        let p0 = self.state.positions.clone();
        let min_gap = self.smallest_gap(&p0, t);
        let a = self.radius();
        let floor = self.floor();
        let flow = *self.template.flow();
        loop {
            self.state.evaluations += 1;
            let ev = self.evaluate(&p0, t, dt)?;
            self.state.solves += ev.solves;
            let u = &ev.solution.velocities;
            let mut y: Vec<[f64; 2]> = p0.iter().zip(u).map(|(x, v)| [x[0] + dt * v[0], x[1] + dt * v[1]]).collect();
            if y.iter().flatten().any(|v| !v.is_finite()) {
                return Err(SolveError::NonFinite("a particle position after a step".into()));
            }
            let ts = t + dt;
            // every gap must end at or above the floor (the contact problem's tolerance is
            // half its band above it; rounding of the positions is far below)
            let slack = 1e-6 * floor;
            if let Some(bad) = self
                .pairs_below(&y, ts, self.control.min_gap)
                .into_iter()
                .filter(|p| p.h < floor - slack)
                .min_by(|x, y| x.h.total_cmp(&y.h))
            {
                if dt > dt_min * (1.0 + 1e-12) {
                    self.state.rejected += 1;
                    dt = (0.5 * dt).max(dt_min);
                    continue;
                }
                return Err(SolveError::NotConverged(format!(
                    "positions[{}] and [{}] end a step at min_step with gap {:e} a, below the floor {:e} a: \
                     the step cannot keep them apart (for compressible asperities the law is too stiff \
                     for the flow; use hard contact)",
                    bad.i,
                    bad.j,
                    bad.h / a,
                    floor / a
                )));
            }
            // the next step: the largest move relative to the imposed flow within max_displacement
            let v_max = p0
                .iter()
                .zip(u)
                .map(|(x, v)| {
                    let w = flow.velocity_at(*x);
                    (v[0] - w[0]).hypot(v[1] - w[1])
                })
                .fold(0.0, f64::max);
            let mut next = self.control.max_step / g;
            if v_max > 0.0 {
                next = next.min(self.control.max_displacement * a / v_max);
            }
            if let Cell::Reproducing(r) = &self.cell {
                r.wrap_positions(ts, &mut y);
            }
            self.state.time = ts;
            self.state.positions = y;
            self.state.steps += 1;
            self.state.next_step = Some(next.max(dt_min));
            self.fsal = None;
            return Ok(StepReport { dt, start: ev.solution, contacts: ev.contacts, lattice: ev.lattice, min_gap });
        }
    }
}
