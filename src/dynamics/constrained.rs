//! The constrained schemes ([`Scheme::ConstrainedEuler`], `run.scheme = "euler"`, and
//! [`Scheme::ConstrainedMidpoint`], `run.scheme = "midpoint"`): time stepping of contact
//! dynamics in the manner of Stewart & Trinkle (1996, Int. J. Numer. Meth. Eng. 39:2673),
//! Anitescu & Potra (1997, Nonlinear Dyn. 14:231) and, for Stokes suspensions, Yan, Corona,
//! Malhotra, Veerapaneni & Shelley (2020, J. Comput. Phys. 416:109524).
//!
//! Euler, one evaluation per step: at the state `x` the hydrodynamics is solved together with
//! the non-penetration problem over the coming step `Δt`,
//! `λ ≥ 0 ⟂ (h − h*)/Δt + ḣ ≥ 0` for every pair within reach
//! ([`crate::contact::resolve::solve_constrained`]), and the positions move by `Δt U`, each
//! hindered close pair's gap then set back to its linearised value
//! (`Simulation::remove_curvature`: a straight move would open a pair turning about its
//! partner by `(v_⊥Δt)²/4a`, as large as a lubricated gap). The gap
//! of two points moving at constant velocities is convex in time, so the linearised gap is a
//! lower bound and the step keeps every pair in reach at `h ≥ h*` up to the complementarity
//! tolerance. `h*` is the middle of a band `[floor, floor(1 + ε)]`: hard contact holds pairs at
//! `δ(1 + ε/2)`, `ε` = [`CONSTRAINED_CONTACT_BAND`] for Euler (ten times the adaptive
//! schemes' landing band, which a first-order step does not need) and [`CONTACT_BAND`] for the
//! midpoint rule, and the smooth spheres' floor at
//! `h_floor(1 + ε/2)`, `ε` = [`FLOOR_BAND`]; the tolerance is `ε/2` of the floor, so no gap ends
//! a step below it. A pair reaching contact is stopped by its force, not by cutting the step: the
//! step does not depend on how many pairs touch.
//!
//! Midpoint, two evaluations per step: the first stage as Euler over `Δt/2` to `x + Δt U₁/2`,
//! the second there over `Δt`, the step `x + Δt U₂`; both stages' contact problems are posed on
//! the pairs and gaps of the step's start, so the bound holds for the move the step makes.
//! Second order in the step for a colliding pair (tests/rough.rs), at twice the evaluations.
//!
//! Step: `Δt = min(max_step, max_displacement·a/max_i |U_i − u∞(x_i)|)/G` from the velocities of
//! the previous step (with `run.displacement_quantile` q < 1 the q-quantile of the speeds, or
//! the largest over [`MAX_MOVE_SPREAD`](super::MAX_MOVE_SPREAD) if more, in place of the largest) (kept in [`State::next_step`], so a restart continues bit for bit), for
//! compressible asperities also at most half the shortest asperity relaxation time of the
//! compressed pairs (explicit Euler is stable below twice it). A step that nevertheless ends
//! with a pair below the floor (a pair that was out of reach, or an asperity layer crushed), or
//! whose midpoint stage overlaps, or whose contact problem does not converge (its end gaps
//! are asked to an absolute tolerance, which a shorter step asks of a smaller velocity
//! residual), is rejected and retried at half the step (counted in [`State::rejected`]); at
//! `min_step` the run stops with an error naming the pair or the problem. The
//! statistics of a sheared suspension converge with the step (docs/performance.md "Whole runs").
//!
//! [`State::next_step`]: super::State::next_step
//! [`State::rejected`]: super::State::rejected
//! [`CONSTRAINED_CONTACT_BAND`]: super::CONSTRAINED_CONTACT_BAND
//! [`CONTACT_BAND`]: super::CONTACT_BAND
//! [`FLOOR_BAND`]: super::FLOOR_BAND

use super::{Cell, Evaluation, Scheme, Simulation, StepReport, CLOSE_PAIR_GAP};
use crate::brownian::motion::thermal_step;
use crate::contact::resolve::{solve_constrained, StepConstraint};
use crate::contact::{contact_pairs, ContactModel, ContactPair};
use crate::error::SolveError;
use crate::seeding::rng::Rng;
use crate::system::Domain;
use crate::twobody::relative_motion::pair_functions;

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
        let reach = target + 2.0 * (AFFINE_APPROACH * strain + 2.0 * self.control.largest_move()) * a;
        let l = self.template.flow().gradient();
        let image_curvature = match self.cell {
            Cell::Unbounded => [[0.0; 2]; 2],
            Cell::Reproducing(_) => exp_minus_linear(l, dt),
        };
        StepConstraint {
            target,
            reach: reach.min(CLOSE_PAIR_GAP * a),
            dt,
            gap_tolerance: 0.5 * self.band * floor,
            image_curvature,
        }
    }

    /// The horizon (time) of the first stage's contact problem in a step of `dt`: the whole
    /// step for Euler, half of it for the midpoint rule.
    pub(super) fn first_stage_horizon(&self, dt: f64) -> f64 {
        if self.control.scheme == Scheme::ConstrainedMidpoint {
            0.5 * dt
        } else {
            dt
        }
    }

    /// One evaluation of a constrained scheme: the suspension of `positions` at time `t` solved
    /// with the contact problem `c`, posed on `geometry` (the step's start) when given, else on
    /// the pairs of `positions` within reach; `thermal` (length/time) are the Brownian velocities
    /// the move adds, which the contact forces hold the pairs against.
    pub(super) fn evaluate_constrained(
        &self,
        positions: &[[f64; 2]],
        t: f64,
        c: &StepConstraint,
        geometry: Option<&[ContactPair]>,
        thermal: Option<&[[f64; 2]]>,
    ) -> Result<Evaluation, SolveError> {
        let susp = self.suspension_at(positions, t)?;
        let lattice = match susp.domain() {
            Domain::Periodic(l) => Some(*l),
            Domain::Unbounded => None,
        };
        let mut plan = self.plan.borrow_mut();
        let problem = plan.update(&susp, t)?;
        let (solution, contacts, solves) = solve_constrained(
            self.contact.friction(),
            c,
            problem.as_ref(),
            &susp,
            self.lcp,
            &mut self.warm.borrow_mut(),
            geometry,
            thermal,
        )?;
        Ok(Evaluation { solution, lattice, contacts, solves })
    }

    /// One step of the constrained scheme of at most `dt_cap` (time; module doc).
    pub(super) fn step_constrained(&mut self, dt_cap: f64) -> Result<StepReport, SolveError> {
        debug_assert!(self.control.scheme.is_constrained());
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
        // the noise stream: a rejected step's draws are not reused
        let mut noise = self.state.noise;
        loop {
            let midpoint = self.control.scheme == Scheme::ConstrainedMidpoint;
            let asperity = matches!(self.contact, ContactModel::Asperity(_));
            let mut c = self.step_constraint(dt);
            // Brownian motion: the thermal velocities of the step's start, drawn before the
            // contact problem, which holds the pairs against them (the step's controller below
            // sees the deterministic velocity only)
            let (thermal, brownian_stress) = match &self.thermal {
                Some(th) => {
                    let mut rng = Rng::from_state(noise.expect("a Brownian run's state holds its noise stream"));
                    let susp = self.suspension_at(&p0, t)?;
                    let step = thermal_step(self.solver, &susp, th.lubrication.as_ref(), th.kt, dt, &mut rng)?;
                    noise = Some(rng.state());
                    let ut = step.velocities;
                    c.reach = (c.reach + 2.0 * dt * largest_relative_speed(&ut)).min(CLOSE_PAIR_GAP * a);
                    (Some(ut), step.stresslets.map(|s| crate::brownian::stress::total(&s)))
                }
                None => (None, None),
            };
            // the pairs of the step's start: every stage's contact problem bounds the gaps of
            // x₀ + (stage fraction) Δt U through their linearisation there
            let geometry: Option<Vec<ContactPair>> = (!asperity && midpoint).then(|| {
                let domain = self.domain_at(t);
                contact_pairs(&domain, &p0, a, c.reach)
            });
            self.state.evaluations += 1;
            let ev = if asperity {
                Some(self.evaluate(&p0, t, dt)?)
            } else {
                let c1 = StepConstraint { dt: self.first_stage_horizon(dt), ..c };
                let r = self.evaluate_constrained(&p0, t, &c1, geometry.as_deref(), thermal.as_deref());
                retry_shorter(r, dt, dt_min)?
            };
            let Some(ev) = ev else {
                self.state.rejected += 1;
                dt = (0.5 * dt).max(dt_min);
                continue;
            };
            self.state.solves += ev.solves;
            let mut u = ev.solution.velocities.clone();
            if midpoint {
                let half: Vec<[f64; 2]> =
                    p0.iter().zip(&u).map(|(x, v)| [x[0] + 0.5 * dt * v[0], x[1] + 0.5 * dt * v[1]]).collect();
                if let Some(bad) = self.pairs_below(&half, t + 0.5 * dt, 0.0).into_iter().find(|p| p.h <= 0.0) {
                    if dt > dt_min * (1.0 + 1e-12) {
                        self.state.rejected += 1;
                        dt = (0.5 * dt).max(dt_min);
                        continue;
                    }
                    return Err(SolveError::NotConverged(format!(
                        "positions[{}] and [{}] overlap at the middle of a step at min_step",
                        bad.i, bad.j
                    )));
                }
                self.state.evaluations += 1;
                let ev2 = if asperity {
                    Some(self.evaluate(&half, t + 0.5 * dt, dt)?)
                } else {
                    let r = self.evaluate_constrained(&half, t + 0.5 * dt, &c, geometry.as_deref(), None);
                    retry_shorter(r, dt, dt_min)?
                };
                let Some(ev2) = ev2 else {
                    self.state.rejected += 1;
                    dt = (0.5 * dt).max(dt_min);
                    continue;
                };
                self.state.solves += ev2.solves;
                // the midpoint stage's velocities at the unwrapped point are these (no wrap in between)
                u = ev2.solution.velocities;
            }
            let u = &u;
            // the move: the solved velocity plus, for Brownian motion, the thermal velocity
            let mut moving = u.clone();
            if let Some(ut) = &thermal {
                moving.iter_mut().zip(ut).for_each(|(m, w)| *m = [m[0] + w[0], m[1] + w[1]]);
            }
            let mut y: Vec<[f64; 2]> =
                p0.iter().zip(&moving).map(|(x, v)| [x[0] + dt * v[0], x[1] + dt * v[1]]).collect();
            if y.iter().flatten().any(|v| !v.is_finite()) {
                return Err(SolveError::NonFinite("a particle position after a step".into()));
            }
            let ts = t + dt;
            if !midpoint {
                let thermal_move: Option<Vec<[f64; 2]>> =
                    thermal.as_ref().map(|ut| ut.iter().map(|w| [dt * w[0], dt * w[1]]).collect());
                self.remove_curvature(&p0, t, &mut y, ts, c.reach, thermal_move.as_deref());
            }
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
            // the next step: the largest move relative to the imposed flow (or the chosen
            // quantile of the moves) within max_displacement
            let mut speeds: Vec<f64> = p0
                .iter()
                .zip(u)
                .map(|(x, v)| {
                    let w = flow.velocity_at(*x);
                    (v[0] - w[0]).hypot(v[1] - w[1])
                })
                .collect();
            let v_step = self.control.step_speed(&mut speeds);
            let mut next = self.control.max_step / g;
            if v_step > 0.0 {
                next = next.min(self.control.max_displacement * a / v_step);
            }
            if let Cell::Reproducing(r) = &self.cell {
                r.wrap_positions(ts, &mut y);
            }
            self.state.time = ts;
            self.state.positions = y;
            self.state.steps += 1;
            self.state.next_step = Some(next.max(dt_min));
            self.state.noise = noise;
            self.state.contact_warm = self.warm.borrow().clone();
            self.fsal = None;
            return Ok(StepReport {
                dt,
                start: ev.solution,
                contacts: ev.contacts,
                lattice: ev.lattice,
                min_gap,
                brownian_stress,
            });
        }
    }
}

impl<'a> Simulation<'a> {
    /// The end of an Euler step with each hindered close pair's gap at its linearised value.
    ///
    /// A straight move `Δd` of a pair's separation `d₀` lengthens it by
    /// `e = |d₀ + Δd| − |d₀| − n̂₀·Δd ≈ |Δd_⊥|²/2r` beyond the linearised change `n̂₀·Δd`. The
    /// exact second-order change is `½Δt² d(n̂·v)/dt = ½Δt² (|v_⊥|²/r + n̂·v̇)`: the straight
    /// move is right where the relative motion is affine (`v̇ = L v`, zero in simple shear) and
    /// wrong where lubrication hinders the normal motion (`n̂·v = r(1 − A) n̂·E·n̂`, `A` the
    /// Batchelor–Green radial hindrance, → 1 at contact) and the pair turns about its partner
    /// (`n̂·v̇ ≈ −|v_⊥|²/r`). There `e ≈ (v_⊥Δt)²/4a` is 10⁻⁶–10⁻⁵ a a step in a sheared
    /// suspension, as large as a lubricated gap, and would open the gaps and bias the stress
    /// low. So each pair within `reach` (length) at the step's start gets the end gap
    /// `h₀ + n̂₀·Δd + (1 − A(r₀)) e`: the excess removed in proportion to the hindrance. The
    /// spheres move along the end lines of centres, half the difference each (Gauss–Seidel
    /// until every difference is below 10⁻³ of the floor, at most [`CURVATURE_PASSES`]
    /// passes). These gaps are at or above the linearised ones the contact problem bounds,
    /// `h ≥ h*`; a cluster with more pairs than freedoms ends at the passes' compromise, and
    /// where that leaves a pair below the floor the correction is halved back towards the
    /// straight move (down to 1/64, then dropped). `p0` are the positions at time `t`, `y` the
    /// straight move's ends at `ts`, corrected in place.
    ///
    /// With Brownian motion `thermal` holds the thermal displacements `Δt U_th` inside `y`, and
    /// only the deterministic move's excess `e_det` is removed (end gap
    /// `max(h₀ + n̂₀·Δd, |d₀ + Δd| − 2a − A e_det)`): the noisy move's own excess,
    /// `|Δd_⊥,th|²/2r` on average `D_⊥Δt/r`, is the Itô drift of the distance that turns into
    /// the 2D Jacobian of the equilibrium pair distribution, and removing it would pile pairs
    /// up at contact.
    fn remove_curvature(
        &self,
        p0: &[[f64; 2]],
        t: f64,
        y: &mut [[f64; 2]],
        ts: f64,
        reach: f64,
        thermal: Option<&[[f64; 2]]>,
    ) {
        let a = self.radius();
        let pairs = contact_pairs(&self.domain_at(t), p0, a, reach);
        if pairs.is_empty() {
            return;
        }
        let end = self.domain_at(ts);
        // (pair, the image shift at the end, the end gap the linearisation predicts)
        let targets: Vec<(usize, usize, [f64; 2], f64)> = pairs
            .iter()
            .map(|p| {
                let d1 = Self::separation(&end, y, p.i, p.j);
                let shift = [d1[0] - (y[p.i][0] - y[p.j][0]), d1[1] - (y[p.i][1] - y[p.j][1])];
                let dd = [d1[0] - p.separation[0], d1[1] - p.separation[1]];
                let linear = p.gap + p.normal[0] * dd[0] + p.normal[1] * dd[1];
                let excess = d1[0].hypot(d1[1]) - 2.0 * a - linear;
                let hindrance = pair_functions(p.distance / a).a.clamp(0.0, 1.0);
                let target = match thermal {
                    None => linear + (1.0 - hindrance) * excess,
                    Some(th) => {
                        // the deterministic part of the separation's move and its excess
                        let det = [dd[0] - (th[p.i][0] - th[p.j][0]), dd[1] - (th[p.i][1] - th[p.j][1])];
                        let e = [p.separation[0] + det[0], p.separation[1] + det[1]];
                        let e_det = e[0].hypot(e[1]) - p.distance - p.normal[0] * det[0] - p.normal[1] * det[1];
                        linear.max(d1[0].hypot(d1[1]) - 2.0 * a - hindrance * e_det)
                    }
                };
                (p.i, p.j, shift, target)
            })
            .collect();
        let straight = y.to_vec();
        let tolerance = 1e-3 * self.floor();
        for _ in 0..CURVATURE_PASSES {
            let mut worst: f64 = 0.0;
            for &(i, j, s, target) in &targets {
                let d = [y[i][0] - y[j][0] + s[0], y[i][1] - y[j][1] + s[1]];
                let r = d[0].hypot(d[1]);
                let excess = r - 2.0 * a - target;
                worst = worst.max(excess.abs());
                let k = 0.5 * excess / r;
                y[i][0] -= k * d[0];
                y[i][1] -= k * d[1];
                y[j][0] += k * d[0];
                y[j][1] += k * d[1];
            }
            if worst <= tolerance {
                break;
            }
        }
        // an over-constrained cluster's compromise may leave a pair below the floor, which the
        // straight move (every gap at or above its linearised value) never does: back off
        // towards the straight move until no pair in reach is below the floor
        let below = |y: &[[f64; 2]]| {
            targets.iter().any(|&(i, j, s, _)| {
                let d = [y[i][0] - y[j][0] + s[0], y[i][1] - y[j][1] + s[1]];
                d[0].hypot(d[1]) - 2.0 * a < self.floor()
            })
        };
        let corrected = y.to_vec();
        let mut share = 1.0;
        while below(y) && share > 0.0 {
            share = if share > 1.0 / 64.0 { 0.5 * share } else { 0.0 };
            for ((v, c), s) in y.iter_mut().zip(&corrected).zip(&straight) {
                *v = [s[0] + share * (c[0] - s[0]), s[1] + share * (c[1] - s[1])];
            }
        }
    }
}

/// The largest speed (length/time) of a particle relative to the mean of `u`: half the largest
/// rate at which velocities `u` can close a pair's gap.
fn largest_relative_speed(u: &[[f64; 2]]) -> f64 {
    let n = u.len().max(1) as f64;
    let m = u.iter().fold([0.0, 0.0], |s, v| [s[0] + v[0] / n, s[1] + v[1] / n]);
    u.iter().map(|v| (v[0] - m[0]).hypot(v[1] - m[1])).fold(0.0, f64::max)
}

/// Most Gauss–Seidel passes of [`Simulation::remove_curvature`] a step.
const CURVATURE_PASSES: usize = 50;

/// `exp(LΔt) − I − LΔt` for a 2×2 velocity gradient `l` (1/time) and a step `dt` (time), by its
/// series `Σ_{k≥2} (LΔt)^k/k!` summed to rounding (`|LΔt|` is at most a few hundredths here).
fn exp_minus_linear(l: [[f64; 2]; 2], dt: f64) -> [[f64; 2]; 2] {
    let a = [[l[0][0] * dt, l[0][1] * dt], [l[1][0] * dt, l[1][1] * dt]];
    let mul = |x: [[f64; 2]; 2], y: [[f64; 2]; 2]| {
        [
            [x[0][0] * y[0][0] + x[0][1] * y[1][0], x[0][0] * y[0][1] + x[0][1] * y[1][1]],
            [x[1][0] * y[0][0] + x[1][1] * y[1][0], x[1][0] * y[0][1] + x[1][1] * y[1][1]],
        ]
    };
    let mut term = mul(a, a);
    term.iter_mut().flatten().for_each(|v| *v *= 0.5);
    let mut sum = [[0.0; 2]; 2];
    for k in 3..40 {
        for (s, t) in sum.iter_mut().flatten().zip(term.iter().flatten()) {
            *s += t;
        }
        if term.iter().flatten().all(|v| v.abs() <= 1e-18 * (1.0 + sum[0][0].abs() + sum[1][1].abs())) {
            break;
        }
        term = mul(term, a);
        term.iter_mut().flatten().for_each(|v| *v /= k as f64);
    }
    sum
}

/// A constrained evaluation's result `r` for a step of `dt`: `Ok(None)` when the contact problem did
/// not converge and a shorter step is still allowed (its end gaps are asked to the same absolute
/// tolerance, so a shorter step asks a looser velocity residual of a problem on fewer pairs); the
/// error itself at `min_step`.
fn retry_shorter<T>(r: Result<T, SolveError>, dt: f64, dt_min: f64) -> Result<Option<T>, SolveError> {
    match r {
        Ok(ev) => Ok(Some(ev)),
        Err(SolveError::NotConverged(_)) if dt > dt_min * (1.0 + 1e-12) => Ok(None),
        Err(e) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_image_curvature_is_the_exponential_series() {
        // L = diag(e, −e): exp(LΔt) − I − LΔt = diag(e^x − 1 − x, e^{−x} − 1 + x); shear: 0
        let (e, dt) = (0.7, 0.03);
        let c = super::exp_minus_linear([[e, 0.0], [0.0, -e]], dt);
        let x: f64 = e * dt;
        // the references by exp_m1 (e^x − 1 − x ≈ x²/2 loses four digits to cancellation by exp);
        // the series agrees to 2.7e-15 relative
        let (p, m) = (x.exp_m1() - x, (-x).exp_m1() + x);
        assert!((c[0][0] - p).abs() < 1e-14 * p && (c[1][1] - m).abs() < 1e-14 * m, "{c:?} against {p:e}, {m:e}");
        assert_eq!(super::exp_minus_linear([[0.0, 1.0], [0.0, 0.0]], dt), [[0.0; 2]; 2]);
    }

    #[test]
    fn a_contact_problem_that_does_not_converge_asks_for_a_shorter_step_until_min_step() {
        use crate::error::SolveError;
        let stuck = || Err::<(), _>(SolveError::NotConverged("the contact LCP".into()));
        assert!(matches!(super::retry_shorter(stuck(), 2e-3, 1e-6), Ok(None)));
        assert!(matches!(super::retry_shorter(stuck(), 1e-6, 1e-6), Err(SolveError::NotConverged(_))));
        assert!(matches!(super::retry_shorter(Ok(7), 2e-3, 1e-6), Ok(Some(7))));
        let bad = Err::<(), _>(SolveError::NonFinite("a velocity".into()));
        assert!(matches!(super::retry_shorter(bad, 2e-3, 1e-6), Err(SolveError::NonFinite(_))));
    }
}
