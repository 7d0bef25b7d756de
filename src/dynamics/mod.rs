//! Time stepping of rigid spheres in the monolayer (theory.md §7): positions advected by the SD
//! velocities, `dx_i/dt = U_i(x, t)`, the periodic cell deforming with the flow and remapped each
//! period. Every right-hand side is one full hydrodynamic solve ([`Simulation::evaluate`]).
//!
//! Two families of scheme ([`Scheme`], [`StepControl`]: `control`): the adaptive embedded
//! Runge–Kutta pairs with error control and exact event location (`adaptive`, whose module doc
//! states the scheme, error norm, controller and events), and the constrained schemes, with
//! contacts a complementarity problem over each step (`constrained`).

mod adaptive;
mod constrained;
mod control;

pub use control::{ErrorNorm, Scheme, StepControl};

use crate::contact::resolve::{solve_with_contact, ContactForces, ContactWarmStart, LcpMethod};
use crate::contact::ContactModel;
use crate::error::{InputError, SolveError};
use crate::lattice::reproducing::{flow_rate_scale, ReproducingLattice};
use crate::lattice::Lattice;
use crate::sector::InPlaneTensor;
use crate::solver::{HydrodynamicSolver, PlanTimings, Solution, SolverPlan};
use crate::system::Domain;
use crate::system::{close_pairs, Suspension};

/// Relative width `ε` of the landing band `[h_floor, h_floor(1 + ε)]` of the gap-floor event.
pub const FLOOR_BAND: f64 = 1e-2;
/// The landing band `ε` of hard contact ([`Simulation::with_contact`]): pairs touch at
/// `h ∈ [δ, δ(1 + ε)]`. Narrow, because a colliding pair leaves contact from the gap it was held
/// at, and its outgoing offset moves by ~0.15 a per unit change of `ln h` (δ = 1e-2 … 1e-3).
pub const CONTACT_BAND: f64 = 1e-3;
/// The band `ε` of hard contact in the constrained Euler scheme ([`Scheme::ConstrainedEuler`]):
/// the contact problem of a step holds pairs at `δ(1 + ε/2)` and ends every gap in
/// `[δ, δ(1 + ε)]`. Ten times [`CONTACT_BAND`]: a gap error `εδ` moves a colliding pair's exit
/// offset by ~0.15 ε a = 1.5e-3 a, below the first-order scheme's own error at half its default
/// step (0.013 a, tests/rough.rs), and the step's contact problem, warm-started from the last
/// step's forces, then meets its tolerance at the first solve on more steps (solves per
/// evaluation 1.6–1.9 in sheared hard-contact suspensions at c = 0.4 against 2.2–2.6 at
/// [`CONTACT_BAND`], both with the warm start cold at every output time; 1.4–1.6 with it
/// carried in the state, docs/performance.md "Whole runs"). The second-order midpoint rule keeps
/// [`CONTACT_BAND`]: its error at a quarter of the default step is 0.0025 a.
pub const CONSTRAINED_CONTACT_BAND: f64 = 1e-2;
/// Pairs with a gap below this many radii enter the `ln h` part of the error norm.
pub const CLOSE_PAIR_GAP: f64 = 2.0;
/// Safety factor of the step-size controller.
pub const SAFETY: f64 = 0.9;
/// Largest growth of the step from one step to the next.
pub const MAX_GROWTH: f64 = 5.0;
/// Largest shrink of the step on a rejection.
pub const MAX_SHRINK: f64 = 0.2;
/// Default [`StepControl::max_displacement`] (radii).
pub const DEFAULT_MAX_DISPLACEMENT: f64 = 0.01;
/// The largest move of a particle in one step, in units of `max_displacement`, when the
/// constrained step follows a quantile of the moves ([`StepControl::displacement_quantile`]).
pub const MAX_MOVE_SPREAD: f64 = 4.0;
/// Trials spent locating one gap-floor crossing before the step is accepted as it is.
pub const MAX_EVENT_TRIALS: u32 = 12;

/// A prepared problem whose solves are counted ([`Evaluation::solves`]).
struct Counted<'p> {
    problem: &'p dyn crate::solver::PreparedProblem,
    solves: std::cell::Cell<u64>,
}

impl crate::solver::PreparedProblem for Counted<'_> {
    fn solve(&self, forces: &[[f64; 2]], torques: &[f64], with_flow: bool) -> Result<Solution, SolveError> {
        self.solves.set(self.solves.get() + 1);
        self.problem.solve(forces, torques, with_flow)
    }
}

/// The periodic cell (if any) the particles live in, in physical lengths.
#[derive(Clone, Debug)]
pub enum Cell {
    /// Free space.
    Unbounded,
    /// A doubly periodic cell moving with the flow and reproducing itself.
    Reproducing(ReproducingLattice),
}

/// The dynamical state: everything a restart needs (a restart from it continues bit for bit).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct State {
    /// Time (1/rate units of the scene).
    pub time: f64,
    /// Centres (length), wrapped into the current cell when periodic.
    pub positions: Vec<[f64; 2]>,
    /// Accepted steps.
    pub steps: u64,
    /// Trial steps rejected by the error test.
    pub rejected: u64,
    /// Separations of pairs held at the gap floor (see the `adaptive` module doc, "Events").
    pub overlaps: u64,
    /// The controller's proposal for the next step (time units), unclipped by output times or
    /// events; `None` before the first step.
    #[serde(default)]
    pub next_step: Option<f64>,
    /// Trial steps cut to land a pair on the gap floor.
    #[serde(default)]
    pub events: u64,
    /// Steps accepted at `min_step` although the error test failed.
    #[serde(default)]
    pub forced: u64,
    /// Hard contact: held pairs whose gap drifted below the roughness height over a step and
    /// were projected back to it (a constraint projection, not an overlap).
    #[serde(default)]
    pub projections: u64,
    /// Hydrodynamic solves spent by the integrator (one more after each restart, which
    /// re-evaluates the first stage).
    #[serde(default)]
    pub evaluations: u64,
    /// Hydrodynamic solves spent by the evaluations (several per evaluation when a contact
    /// problem is solved).
    #[serde(default)]
    pub solves: u64,
    /// The state of the Brownian noise stream (`seeding::rng::Rng::state`); `None` for a
    /// deterministic run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise: Option<[u64; 4]>,
    /// The constrained scheme's contact forces after the last accepted step, the warm start of
    /// the next step's contact problem (empty for the other schemes and models): carried
    /// through output times and checkpoints, so that neither costs the contact problem its
    /// start.
    #[serde(default, skip_serializing_if = "ContactWarmStart::is_empty")]
    pub contact_warm: ContactWarmStart,
    /// Brownian runs: each particle's displacement since time 0 relative to the imposed flow's
    /// advection, `Σ_steps (Δx − Δt u∞(x))` over the constrained Euler steps (`Δx` the step's
    /// whole move, contact and thermal parts included, before the positions are wrapped into
    /// the cell; `u∞(x) = L x` at the step's start), so continuous across the periodic
    /// boundaries (length). Empty for a deterministic run.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub displacements: Vec<[f64; 2]>,
}

/// One right-hand side: the hydrodynamics of a configuration at a time.
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// The SD solution (velocities in length/time, including the imposed flow), contact forces
    /// included.
    pub solution: Solution,
    /// The cell lattice at that time (`None` in free space).
    pub lattice: Option<Lattice>,
    /// The contact pairs and their normal (and, with friction, tangential) forces (empty for
    /// smooth spheres).
    pub contacts: ContactForces,
    /// Hydrodynamic solves this evaluation took.
    pub solves: u64,
}

/// The first stage of the next step, kept from the last stage of the previous one (FSAL);
/// valid only while the state is the one it was evaluated at.
struct Fsal {
    time: f64,
    positions: Vec<[f64; 2]>,
    eval: Evaluation,
}

/// A monolayer evolving in time.
pub struct Simulation<'a> {
    solver: &'a dyn HydrodynamicSolver,
    /// The suspension at time 0: radius, viscosity, flow, level, loads (positions live in the
    /// state).
    template: Suspension,
    cell: Cell,
    control: StepControl,
    contact: ContactModel,
    lcp: LcpMethod,
    band: f64,
    fsal: Option<Fsal>,
    /// The contact forces of the last evaluation of the constrained scheme (its warm start;
    /// [`State::contact_warm`] holds those of the last accepted step).
    warm: std::cell::RefCell<ContactWarmStart>,
    /// The solver's plan, updated to every evaluated configuration (reused tables, neighbour
    /// lists, warm starts); its history is forgotten by [`Simulation::reset_plan`].
    plan: std::cell::RefCell<Box<dyn SolverPlan + 'a>>,
    /// Brownian motion (`None`: deterministic).
    thermal: Option<crate::brownian::motion::Thermal>,
    /// Current state.
    pub state: State,
}

/// Most wavevectors of [`Simulation::collective_at`] (the shortest of the cell).
pub const COLLECTIVE_WAVEVECTORS: usize = 12;

/// Largest `|k| a` of [`Simulation::collective_at`].
pub const COLLECTIVE_KA_MAX: f64 = 2.0;

/// What one accepted step saw at its start.
pub struct StepReport {
    /// Step taken (time).
    pub dt: f64,
    /// The SD solution at the start of the step.
    pub start: Solution,
    /// The contact forces at the start of the step.
    pub contacts: ContactForces,
    /// The cell at the start of the step (`None` in free space).
    pub lattice: Option<Lattice>,
    /// Smallest surface gap `r − 2a` at the start (length; ∞ for one free sphere).
    pub min_gap: f64,
    /// Brownian runs at FTS: `Σ_α S_B,α` at the start (force × length; one RFD estimate from
    /// the drift's solves, [`crate::brownian::stress`]); `None` otherwise.
    pub brownian_stress: Option<InPlaneTensor>,
}

/// A pair `(i, j)` with its separation `x_i − x_j` (minimum image) and gap `r − 2a` (length).
#[derive(Clone, Copy, Debug)]
struct PairGap {
    i: usize,
    j: usize,
    d: [f64; 2],
    h: f64,
}

impl<'a> Simulation<'a> {
    /// A simulation of `suspension` (radius, viscosity, flow, level, positions at time 0, external
    /// loads) in `cell`, stepped under `control`. Errors if the control is invalid or the cell does
    /// not match the suspension's domain (free space with `Cell::Unbounded`; a periodic domain
    /// equal to the reproducing cell's lattice at time 0).
    pub fn new(
        solver: &'a dyn HydrodynamicSolver,
        suspension: Suspension,
        cell: Cell,
        control: StepControl,
    ) -> Result<Self, InputError> {
        control.validate()?;
        match (&cell, suspension.domain()) {
            (Cell::Unbounded, Domain::Unbounded) => {}
            (Cell::Reproducing(r), Domain::Periodic(l)) => {
                if !l.same_lattice_as(&r.basis_at(0.0), 1e-9) {
                    return Err(InputError::new("lattice", "differs from the reproducing cell's lattice at time 0"));
                }
            }
            (Cell::Unbounded, Domain::Periodic(_)) => {
                return Err(InputError::new("cell", "is free space but the suspension is periodic"))
            }
            (Cell::Reproducing(_), Domain::Unbounded) => {
                return Err(InputError::new("cell", "is a reproducing one but the suspension is in free space"))
            }
        }
        let positions = suspension.positions().to_vec();
        let state = State {
            time: 0.0,
            positions,
            steps: 0,
            rejected: 0,
            overlaps: 0,
            next_step: None,
            events: 0,
            forced: 0,
            projections: 0,
            evaluations: 0,
            solves: 0,
            noise: None,
            contact_warm: ContactWarmStart::default(),
            displacements: Vec::new(),
        };
        Ok(Self {
            solver,
            template: suspension,
            cell,
            control,
            contact: ContactModel::None,
            lcp: LcpMethod::Dense,
            band: FLOOR_BAND,
            fsal: None,
            warm: std::cell::RefCell::new(ContactWarmStart::default()),
            plan: std::cell::RefCell::new(solver.plan()),
            thermal: None,
            state,
        })
    }

    /// Rough spheres: contact forces of `model` at every evaluation, the hard-contact
    /// complementarity problem solved by `lcp` ([`LcpMethod::Dense`] with the dense solver,
    /// [`LcpMethod::Iterative`] with the fast one). With hard contact the gap floor becomes the
    /// roughness height: pairs reaching it are landed in the band `[δ, δ(1 + ε)]`, `ε` =
    /// [`CONTACT_BAND`] (an event; [`CONSTRAINED_CONTACT_BAND`] for the constrained Euler
    /// scheme's contact problem), and
    /// held there by the contact forces; the drift of a held pair below `δ` over a step is
    /// projected back and counted in [`State::projections`]. Errors when a starting gap is
    /// below `δ`.
    pub fn with_contact(mut self, model: ContactModel, lcp: LcpMethod) -> Result<Self, InputError> {
        if let ContactModel::Hard(h) = &model {
            self.control.min_gap = h.roughness();
            self.band =
                if self.control.scheme == Scheme::ConstrainedEuler { CONSTRAINED_CONTACT_BAND } else { CONTACT_BAND };
            self.control.validate()?;
            let floor = self.floor();
            if let Some(g) =
                self.pairs_below(&self.state.positions, self.state.time, h.roughness()).iter().find(|g| g.h < floor)
            {
                return Err(InputError::new(
                    format!("positions[{}] and [{}]", g.i, g.j),
                    format!("are at gap {:e} a, below the roughness height {}", g.h / self.radius(), h.roughness()),
                ));
            }
        }
        if let ContactModel::Asperity(asp) = &model {
            // the relaxation time of a pair under the flow's contact load (about 2·6πμa²G,
            // theory.md "Compressible asperities"): a layer no step can resolve is refused
            let (mu, a, g) = (self.template.viscosity(), self.radius(), self.rate());
            let f0 = asp.force_scale(mu, a, g);
            let load = 2.0 * 6.0 * std::f64::consts::PI * mu * a * a * g;
            let xi = crate::contact::asperity::equilibrium_gap(asp.law(), asp.roughness(), f0, load);
            let tau = crate::contact::asperity::time_scale(asp.law(), xi, asp.roughness(), f0, mu, a);
            if xi > 0.0 && tau * g < self.control.min_step {
                return Err(InputError::new(
                    "contact.force_factor",
                    format!(
                        "= {} makes the asperity layer too stiff for any step: its relaxation time under the flow's \
                         contact load is τ = {:.2e} strain, below run.min_step = {:e}; use [contact] model = \"hard\" \
                         (the stiff limit) or a smaller force_factor",
                        asp.force_factor(),
                        tau * g,
                        self.control.min_step
                    ),
                ));
            }
        }
        self.contact = model;
        self.lcp = lcp;
        self.fsal = None;
        Ok(self)
    }

    /// Brownian motion at the settings `b` (`docs/brownian.md`): each constrained Euler step adds
    /// the Brownian velocity and the Itô drift of the mobility with the near field
    /// `lubrication` (the solver's) to the solved velocity; the contact problem (hard contact,
    /// the floor of smooth spheres) holds the pairs against the whole move, and asperity forces
    /// follow the gaps. Refused (call after [`Self::with_contact`]): Coulomb friction (the slip
    /// rates would need the thermal rotations), schemes other than Euler, and a periodic cell
    /// without a near field (its Brownian mobility is unbounded). The noise stream starts at
    /// `b.seed` and lives in [`State::noise`]; the displacements relative to the flow accumulate in
    /// [`State::displacements`].
    pub fn with_brownian(
        mut self,
        b: crate::brownian::motion::BrownianSettings,
        lubrication: Option<crate::lubrication::LubricationParameters>,
    ) -> Result<Self, InputError> {
        if self.control.scheme != Scheme::ConstrainedEuler {
            return Err(InputError::new("brownian", "needs run.scheme = \"euler\""));
        }
        if matches!(self.contact, ContactModel::Asperity(_)) && flow_rate_scale(self.template.flow()) == 0.0 {
            return Err(InputError::new(
                "contact.model",
                "= \"asperity\" with [brownian] needs an imposed flow: the asperity force scale is set by the flow \
                 rate; use model = \"hard\"",
            ));
        }
        if self.contact.friction() > 0.0 {
            return Err(InputError::new(
                "contact.friction",
                "must be 0 with [brownian]: frictional contact with Brownian motion is not supported (the slip \
                 rates would need the thermal rotations)",
            ));
        }
        let kt = b.thermal_energy(self.template.viscosity(), self.radius(), self.template.flow());
        self.state.noise = Some(crate::seeding::rng::Rng::seed_from_u64(b.seed).state());
        self.state.displacements = vec![[0.0; 2]; self.state.positions.len()];
        self.thermal = Some(crate::brownian::motion::Thermal { settings: b, kt, lubrication });
        self.fsal = None;
        Ok(self)
    }

    /// The Brownian part of the simulation, if any.
    pub fn thermal(&self) -> Option<&crate::brownian::motion::Thermal> {
        self.thermal.as_ref()
    }

    /// Forgets everything carried between evaluations that the state does not hold — the
    /// solver plan's history (neighbour lists, GMRES warm starts) and the kept first stage of
    /// the next step — and restarts the contact problem from the state's warm start
    /// ([`State::contact_warm`]), so that what follows is exactly what a simulation restarted
    /// from [`Self::state`] computes. A run calls it at every output time, which keeps
    /// `--resume` bit-identical (costs the plan's set-up, and the adaptive schemes one
    /// evaluation).
    pub fn reset_plan(&mut self) {
        self.plan.get_mut().reset();
        *self.warm.get_mut() = self.state.contact_warm.clone();
        self.fsal = None;
    }

    /// Time spent by the solver plan so far, by phase, and its counts.
    pub fn plan_timings(&self) -> PlanTimings {
        self.plan.borrow().timings()
    }

    /// The contact model.
    pub fn contact(&self) -> &ContactModel {
        &self.contact
    }

    /// The solver's name (`"dense"`, `"fast"`).
    pub fn solver_name(&self) -> &'static str {
        self.solver.name()
    }

    /// The flow's rate scale `G` (1/time); strain = `G t`. For a quiescent fluid 1, or with
    /// Brownian motion `1/τ_B = kT/6πμa³` (the run's time unit is then the Brownian time).
    pub fn rate(&self) -> f64 {
        let g = flow_rate_scale(self.template.flow());
        if g > 0.0 {
            g
        } else if let Some(th) = &self.thermal {
            th.kt / (6.0 * std::f64::consts::PI * self.template.viscosity() * self.radius().powi(3))
        } else {
            1.0
        }
    }

    /// The cell.
    pub fn cell(&self) -> &Cell {
        &self.cell
    }

    /// The step control.
    pub fn control(&self) -> &StepControl {
        &self.control
    }

    /// The suspension the simulation was built from (its positions are those at time 0).
    pub fn initial_suspension(&self) -> &Suspension {
        &self.template
    }

    fn domain_at(&self, t: f64) -> Domain {
        match &self.cell {
            Cell::Unbounded => Domain::Unbounded,
            Cell::Reproducing(r) => Domain::Periodic(r.basis_at(t)),
        }
    }

    fn radius(&self) -> f64 {
        self.template.radius()
    }

    fn floor(&self) -> f64 {
        self.control.min_gap * self.radius()
    }

    /// The one evaluation entry point: builds the suspension of `positions` (length) at time `t`
    /// (the cell deformed to `t`) and solves it through the solver plan (which it updates: what
    /// the plan carries to the next evaluation — neighbour lists, warm starts — depends on the
    /// sequence of evaluations since [`Self::reset_plan`]). `stage_dt` (time) is the step the
    /// evaluation belongs to: the constrained scheme's contact problem is posed over it (0 for
    /// the state itself means the next proposed step); the adaptive schemes' right-hand side does
    /// not depend on it.
    pub fn evaluate(&self, positions: &[[f64; 2]], t: f64, stage_dt: f64) -> Result<Evaluation, SolveError> {
        if self.control.scheme.is_constrained() && !matches!(self.contact, ContactModel::Asperity(_)) {
            // the state itself: the first stage of the next proposed step
            let dt = if stage_dt > 0.0 { stage_dt } else { self.first_stage_horizon(self.proposed_step()) };
            return self.evaluate_constrained(positions, t, &self.step_constraint(dt), None, None);
        }
        let s = &self.template;
        let domain = self.domain_at(t);
        let lattice = match domain {
            Domain::Periodic(l) => Some(l),
            Domain::Unbounded => None,
        };
        let susp = Suspension::new(
            s.radius(),
            s.viscosity(),
            positions.to_vec(),
            s.forces().to_vec(),
            s.torques().to_vec(),
            domain,
            *s.flow(),
            s.level(),
        )?;
        let mut plan = self.plan.borrow_mut();
        let problem = plan.update(&susp, t)?;
        if matches!(self.contact, ContactModel::None) {
            let solution = problem.solve(susp.forces(), susp.torques(), true)?;
            return Ok(Evaluation { solution, lattice, contacts: ContactForces::default(), solves: 1 });
        }
        let counted = Counted { problem: problem.as_ref(), solves: std::cell::Cell::new(0) };
        let (solution, contacts) = solve_with_contact(&self.contact, &counted, &susp, self.band, self.lcp)?;
        Ok(Evaluation { solution, lattice, contacts, solves: counted.solves.get() })
    }

    fn separation(domain: &Domain, p: &[[f64; 2]], i: usize, j: usize) -> [f64; 2] {
        let d = [p[i][0] - p[j][0], p[i][1] - p[j][1]];
        match domain {
            Domain::Unbounded => d,
            Domain::Periodic(l) => l.minimum_image(d),
        }
    }

    /// Pairs with a gap below `gap_radii·a` at time `t` (minimum image).
    fn pairs_below(&self, p: &[[f64; 2]], t: f64, gap_radii: f64) -> Vec<PairGap> {
        let domain = self.domain_at(t);
        let a = self.radius();
        let reach = a * (2.0 + gap_radii);
        close_pairs(&domain, p, reach)
            .into_iter()
            .filter_map(|(i, j)| {
                let d = Self::separation(&domain, p, i, j);
                let r = (d[0] * d[0] + d[1] * d[1]).sqrt();
                (r < reach).then_some(PairGap { i, j, d, h: r - 2.0 * a })
            })
            .collect()
    }

    /// Smallest gap `r − 2a` at time `t` (all pairs are searched when none is within `2a`).
    fn smallest_gap(&self, p: &[[f64; 2]], t: f64) -> f64 {
        let close = self.pairs_below(p, t, 2.0);
        if !close.is_empty() {
            return close.iter().map(|g| g.h).fold(f64::INFINITY, f64::min);
        }
        let domain = self.domain_at(t);
        let mut m = f64::INFINITY;
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let d = Self::separation(&domain, p, i, j);
                m = m.min((d[0] * d[0] + d[1] * d[1]).sqrt() - 2.0 * self.radius());
            }
        }
        m
    }

    /// The pairs held at the gap floor in configuration `p` at time `t`: gap at most
    /// `h_floor(1 + ε)`. A pair leaves this set (contact release) when its gap grows out of the
    /// band; contact forces and a release event would hook in here.
    pub fn held_pairs(&self, p: &[[f64; 2]], t: f64) -> Vec<(usize, usize)> {
        let top = self.floor() * (1.0 + self.band);
        self.pairs_below(p, t, top / self.radius()).into_iter().filter(|g| g.h <= top).map(|g| (g.i, g.j)).collect()
    }

    /// One accepted step of at most `dt_cap` (time units): by the constrained scheme
    /// (`constrained`) or the adaptive pair, error-controlled and landing on the gap floor when
    /// a pair would cross it (`adaptive`).
    pub fn step(&mut self, dt_cap: f64) -> Result<StepReport, SolveError> {
        if self.control.scheme.is_constrained() {
            return self.step_constrained(dt_cap);
        }
        self.step_adaptive(dt_cap)
    }

    /// Smallest surface gap `r − 2a` of the current state (length; minimum image when periodic).
    pub fn smallest_gap_now(&self) -> f64 {
        self.smallest_gap(&self.state.positions, self.state.time)
    }

    /// The suspension of `positions` (length) at time `t`: the template's everything else, the
    /// domain the cell at `t`.
    fn suspension_at(&self, positions: &[[f64; 2]], t: f64) -> Result<Suspension, SolveError> {
        let s = &self.template;
        Ok(Suspension::new(
            s.radius(),
            s.viscosity(),
            positions.to_vec(),
            s.forces().to_vec(),
            s.torques().to_vec(),
            self.domain_at(t),
            *s.flow(),
            s.level(),
        )?)
    }

    /// The SD solution of the current state (for a final output): the kept first stage of the
    /// next step when there is one, else a solve.
    pub fn solution_now(&self) -> Result<Solution, SolveError> {
        if let Some(f) = &self.fsal {
            if f.time.to_bits() == self.state.time.to_bits() && f.positions == self.state.positions {
                return Ok(f.eval.solution.clone());
            }
        }
        Ok(self.evaluate(&self.state.positions, self.state.time, 0.0)?.solution)
    }

    /// The evaluation (solution and contact forces) of the current state, as [`Self::solution_now`].
    pub fn evaluation_now(&self) -> Result<Evaluation, SolveError> {
        if let Some(f) = &self.fsal {
            if f.time.to_bits() == self.state.time.to_bits() && f.positions == self.state.positions {
                return Ok(f.eval.clone());
            }
        }
        self.evaluate(&self.state.positions, self.state.time, 0.0)
    }

    /// Brownian runs at FTS: `Σ_α S_B,α` of the current state (force × length), one RFD
    /// estimate ([`crate::brownian::motion::rfd_estimate`]) in a direction drawn from a copy of
    /// the noise stream (the state's stream does not advance); `None` without Brownian motion.
    pub fn brownian_stress_now(&self) -> Result<Option<InPlaneTensor>, SolveError> {
        let (Some(th), Some(noise)) = (&self.thermal, self.state.noise) else {
            return Ok(None);
        };
        let mut rng = crate::seeding::rng::Rng::from_state(noise);
        let susp = self.suspension_at(&self.state.positions, self.state.time)?;
        let (_, stresslets) =
            crate::brownian::motion::rfd_estimate(self.solver, &susp, th.lubrication.as_ref(), th.kt, &mut rng)?;
        Ok(stresslets.map(|s| crate::brownian::stress::total(&s)))
    }

    /// Brownian runs without flow in a periodic cell: the hydrodynamic function `H(k)` and
    /// `S(k)` of `positions` (length) at time `t` on the cell's [`COLLECTIVE_WAVEVECTORS`]
    /// shortest wavevectors with `ka ≤` [`COLLECTIVE_KA_MAX`]
    /// ([`crate::brownian::collective`]; two solves each on one prepared problem); `None`
    /// otherwise.
    pub fn collective_at(
        &self,
        positions: &[[f64; 2]],
        t: f64,
    ) -> Result<Option<Vec<crate::brownian::collective::CollectivePoint>>, SolveError> {
        let quiescent = self.template.flow().gradient().iter().flatten().all(|v| *v == 0.0);
        let Domain::Periodic(lattice) = self.domain_at(t) else {
            return Ok(None);
        };
        if self.thermal.is_none() || !quiescent {
            return Ok(None);
        }
        use crate::brownian::collective::{cell_wavevectors, hydrodynamic_function};
        let a = self.radius();
        let ks = cell_wavevectors(&lattice, a, COLLECTIVE_KA_MAX, COLLECTIVE_WAVEVECTORS);
        let susp = self.suspension_at(positions, t)?;
        let problem = self.solver.prepare(&susp)?;
        Ok(Some(hydrodynamic_function(problem.as_ref(), positions, a, self.template.viscosity(), &ks)?))
    }

    /// The current cell lattice (physical lengths), if periodic.
    pub fn lattice_now(&self) -> Option<Lattice> {
        match self.domain_at(self.state.time) {
            Domain::Periodic(l) => Some(l),
            Domain::Unbounded => None,
        }
    }
}
