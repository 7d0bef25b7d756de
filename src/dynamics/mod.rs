//! Time stepping of rigid spheres in the monolayer (theory.md §7): positions advected by the SD
//! velocities, `dx_i/dt = U_i(x, t)`, the periodic cell deforming with the flow and remapped each
//! period. Every right-hand side is one full hydrodynamic solve ([`Simulation::evaluate`]).
//!
//! # Scheme
//! An explicit embedded Runge–Kutta pair with error control and local extrapolation (Hairer,
//! Nørsett & Wanner, *Solving Ordinary Differential Equations I*, 2nd ed., §II.4–II.5):
//! by default Dormand–Prince 5(4) (Dormand & Prince, J. Comput. Appl. Math. 6, 19, 1980; the
//! tableau of Hairer et al. Table II.5.2): fifth order propagated, fourth-order embedded solution
//! for the error estimate, seven stages of which the last is evaluated at the new state and
//! reused as the first stage of the next step (FSAL), so six solves per accepted step.
//! Bogacki–Shampine 3(2) (Bogacki & Shampine, Appl. Math. Lett. 2, 321, 1989; four stages, FSAL,
//! three solves per step) is the alternative ([`Scheme`]). docs/validation.md ("Time stepping")
//! measures both: close pairs squeezed at `d ln h/dγ ≈ 5` hold BS3(2) to steps of ~0.005 at
//! `tolerance = 1e-4` while DP5(4) takes the 0.025 cap, so DP5(4) needs fewer solves per unit
//! strain at the tolerances of interest.
//!
//! # Error norm
//! With `E_i = Δt Σ_s (b_s − b̂_s) k_s,i` the embedded error estimate of particle `i`:
//! `err = max( max_i |E_i| / (tol·a),  max_pairs |n̂·(E_i − E_j)| / (tol·h) )`,
//! the second maximum over pairs within `2a` of contact (gap `h = r − 2a` at the end of the
//! step, `n̂` their line of centres, minimum image) that are not held at the floor. So positions
//! are controlled relative to the radius and the gap of every close pair relative to itself —
//! the error in `ln h`, the variable in which near-contact pair trajectories are smooth (and to
//! which outgoing offsets are exponentially sensitive). A maximum, not an RMS: one pair must not
//! be averaged away among many particles.
//!
//! # Controller
//! A step is accepted when `err ≤ 1`. The next step is `Δt·min(5, max(0.2, 0.9·err^{-1/(q+1)}))`
//! (`q` the embedded order: 2 for BS3(2), 4 for DP5(4); Hairer et al. eq. II.4.13), without
//! growth directly after a rejection; a rejected step is retried with the same formula and
//! counted in [`State::rejected`]. Steps are capped at `max_step/G` and never below
//! `min_step/G`: a step the error test would reject at `min_step` is accepted and counted
//! ([`State::forced`]) rather than stalling the run. The proposal is part of [`State`]
//! ([`State::next_step`]) so a restart continues bit for bit. A step shortened to land on an
//! output time (the caller's cap) or on an event does not spoil the proposal: the next step
//! starts from the larger of the controller's answer and the unclipped proposal. A cap between
//! one and two proposals is split into two equal steps (no slivers).
//!
//! # Events: the gap floor
//! A floor `h_floor = min_gap·a` on the surface gap (default `1e-6 a`, where the lubrication
//! functions are held constant and so stop resisting approach; for rough spheres it becomes the
//! roughness height). A pair *not* already at the floor whose gap would fall below `h_floor`
//! at the end of a step (or overlap, `h ≤ 0`, at an inner stage, whose values may undershoot)
//! cuts the step: the crossing is located from
//! `ln h` (linear interpolation in time, then secant iterations on the retried steps, bracketed)
//! so that the pair lands in the band `[h_floor, h_floor(1 + ε)]`, `ε` = [`FLOOR_BAND`]. Such
//! cut trials are counted in [`State::events`]. A pair in the band at the start of a step is
//! *held*: it does not limit the step, and if it ends (or passes a stage) below the floor it is
//! moved apart symmetrically along its line of centres to `h_floor(1 + ε/2)` — for smooth
//! spheres this is the whole contact model; every such separation at the end of a step is
//! counted in [`State::overlaps`] (reported, never hidden, never NaN). Held pairs are excluded
//! from the gap part of the error norm. If an event cannot be resolved above `min_step`, the
//! step at `min_step` is taken and the crossing pair separated (counted) instead.
//!
//! The held set is a function of the positions (see [`Simulation::held_pairs`]): a held pair
//! whose gap grows out of the band is released — this is the place for a contact-release event
//! when contact forces arrive. The evaluation entry point ([`Simulation::evaluate`]) is separate
//! from the event logic: it builds the suspension at time `t` (cell deformed) and solves.

mod constrained;

use crate::contact::resolve::{solve_with_contact, ContactForces, ContactWarmStart, LcpMethod};
use crate::contact::ContactModel;
use crate::error::{InputError, SolveError};
use crate::lattice::reproducing::{flow_rate_scale, ReproducingLattice};
use crate::lattice::Lattice;
use crate::solver::{HydrodynamicSolver, PlanTimings, Solution, SolverPlan};
use crate::system::Domain;
use crate::system::{close_pairs, Suspension};

/// Relative width `ε` of the landing band `[h_floor, h_floor(1 + ε)]` of the gap-floor event.
pub const FLOOR_BAND: f64 = 1e-2;
/// The landing band `ε` of hard contact ([`Simulation::with_contact`]): pairs touch at
/// `h ∈ [δ, δ(1 + ε)]`. Narrow, because a colliding pair leaves contact from the gap it was held
/// at, and its outgoing offset moves by ~0.15 a per unit change of `ln h` (δ = 1e-2 … 1e-3).
pub const CONTACT_BAND: f64 = 1e-3;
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

/// The time-stepping scheme (scene key `run.scheme`: `"dp54"`, `"bs32"`, `"euler"` or `"midpoint"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
pub enum Scheme {
    /// Bogacki–Shampine 3(2), FSAL: 3 solves per accepted step.
    #[serde(rename = "bs32")]
    BogackiShampine32,
    /// Dormand–Prince 5(4), FSAL: 6 solves per accepted step (the default).
    #[default]
    #[serde(rename = "dp54")]
    DormandPrince54,
    /// First-order constrained stepping ([`constrained`]): one evaluation per step, the step
    /// limited by `max_step` and `max_displacement`, hard contact and the gap floor enforced by
    /// a complementarity problem over the step inside every evaluation — no events, no
    /// separations.
    #[serde(rename = "euler")]
    ConstrainedEuler,
    /// Second-order constrained stepping ([`constrained`]): the explicit midpoint rule, two
    /// evaluations per step, both stages' contact problems posed on the gaps at the step's
    /// start.
    #[serde(rename = "midpoint")]
    ConstrainedMidpoint,
}

impl Scheme {
    /// The constrained (event-free) schemes.
    pub fn is_constrained(self) -> bool {
        matches!(self, Scheme::ConstrainedEuler | Scheme::ConstrainedMidpoint)
    }
}

/// What the adaptive pairs' error test controls (scene key `run.error_norm`; module doc, "Error
/// norm"). Not used by the constrained schemes ([`Scheme::is_constrained`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
pub enum ErrorNorm {
    /// Positions relative to the radius and the gap of every close pair relative to itself
    /// (the error in `ln h`): for the trajectory of a pair (exit offsets), the default.
    #[default]
    #[serde(rename = "gaps")]
    Gaps,
    /// Positions relative to the radius only: for ensemble statistics of many-body runs, where
    /// the error in one pair's `ln h` does not matter once the floor keeps it apart.
    #[serde(rename = "positions")]
    Positions,
}

/// Butcher tableau of an FSAL embedded pair: stages `0..s`, the last one at the new state.
struct Tableau {
    /// Stage times (fractions of the step).
    c: &'static [f64],
    /// `a[s]`: coefficients of stage `s` (row `s` has `s` entries); the last row is `b`.
    a: &'static [&'static [f64]],
    /// `b − b̂` over all stages (the error estimate).
    e: &'static [f64],
    /// Order of the embedded (lower-order) solution.
    q: u32,
}

const BS32: Tableau = Tableau {
    c: &[0.0, 0.5, 0.75, 1.0],
    a: &[&[], &[0.5], &[0.0, 0.75], &[2.0 / 9.0, 1.0 / 3.0, 4.0 / 9.0]],
    e: &[-5.0 / 72.0, 1.0 / 12.0, 1.0 / 9.0, -1.0 / 8.0],
    q: 2,
};

const DP54: Tableau = Tableau {
    c: &[0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0],
    a: &[
        &[],
        &[0.2],
        &[3.0 / 40.0, 9.0 / 40.0],
        &[44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0],
        &[19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0],
        &[9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0],
        &[35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
    ],
    e: &[71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0],
    q: 4,
};

impl Scheme {
    fn tableau(self) -> &'static Tableau {
        match self {
            Scheme::BogackiShampine32 => &BS32,
            Scheme::DormandPrince54 | Scheme::ConstrainedEuler | Scheme::ConstrainedMidpoint => &DP54,
        }
    }
}

/// Step-size control. Steps are in strain units (time × the flow's rate scale `G`; time itself
/// for a quiescent fluid). Every default is in [`StepControl::default`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepControl {
    /// Largest step (strain), scene key `run.max_step`.
    pub max_step: f64,
    /// Relative local-error tolerance per step (dimensionless), scene key `run.tolerance`: on
    /// positions in units of the radius and on the gap of every close pair relative to that gap
    /// (module doc, "Error norm").
    pub tolerance: f64,
    /// Smallest step (strain), scene key `run.min_step`: the controller never goes below it; a
    /// step at `min_step` is accepted even above tolerance (counted in [`State::forced`]).
    pub min_step: f64,
    /// The gap floor `h_floor / a` (radii): the gap-floor event (module doc, "Events") keeps
    /// every pair at or above it. Matches the gap below which the lubrication functions are
    /// held constant (so the near field can no longer keep a pair apart by itself).
    pub min_gap: f64,
    /// The scheme, scene key `run.scheme`.
    pub scheme: Scheme,
    /// What the error test of an adaptive scheme controls, scene key `run.error_norm`.
    pub error_norm: ErrorNorm,
    /// The constrained schemes: the largest move of a particle relative to the imposed
    /// flow in one step (radii), scene key `run.max_displacement`.
    pub max_displacement: f64,
}

impl Default for StepControl {
    /// The defaults, each stated once here:
    /// `max_step = 0.05` (strain), `tolerance = 1e-4` (reproduces the pass of a lubricated pair
    /// in shear to better than 1e-3 a in its outgoing offset, docs/validation.md "Time stepping"),
    /// `min_step = 1e-6` (strain), `min_gap = 1e-6` (radii, = the lubrication functions' floor
    /// [`crate::twobody::DEFAULT_MIN_GAP`]), `scheme = Dormand–Prince 5(4)`.
    fn default() -> Self {
        Self {
            max_step: 0.05,
            tolerance: 1e-4,
            min_step: 1e-6,
            min_gap: crate::twobody::DEFAULT_MIN_GAP,
            scheme: Scheme::DormandPrince54,
            error_norm: ErrorNorm::Gaps,
            max_displacement: DEFAULT_MAX_DISPLACEMENT,
        }
    }
}

impl StepControl {
    /// Checks the settings; the error names the field (`max_step`, `tolerance`, `min_step`,
    /// `min_gap`) without a prefix (the scene parser adds `run.`).
    pub fn validate(&self) -> Result<(), InputError> {
        let pos = |what: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(InputError::new(what, format!("must be positive and finite, got {v}")))
            }
        };
        pos("max_step", self.max_step)?;
        pos("tolerance", self.tolerance)?;
        pos("min_step", self.min_step)?;
        pos("min_gap", self.min_gap)?;
        pos("max_displacement", self.max_displacement)?;
        if self.max_displacement > 0.1 {
            return Err(InputError::new(
                "max_displacement",
                format!(
                    "= {} radii is too large a move per step for the linearised gaps; use 0.1 or less",
                    self.max_displacement
                ),
            ));
        }
        if self.tolerance < 1e-12 {
            return Err(InputError::new(
                "tolerance",
                format!(
                    "= {:e} is below 1e-12, the round-off of a step's error estimate: no step would pass (every one forced at min_step)",
                    self.tolerance
                ),
            ));
        }
        if self.tolerance >= 0.1 {
            return Err(InputError::new(
                "tolerance",
                format!("= {} is not a usable relative error per step; use 1e-2 or smaller", self.tolerance),
            ));
        }
        if self.min_step > self.max_step {
            return Err(InputError::new(
                "min_step",
                format!("= {} exceeds max_step = {}", self.min_step, self.max_step),
            ));
        }
        if self.min_gap >= 1.0 {
            return Err(InputError::new(
                "min_gap",
                format!("= {} radii is not a floor near contact; it must be below 1", self.min_gap),
            ));
        }
        Ok(())
    }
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
    /// Separations of pairs held at the gap floor (see module doc, "Events").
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
    /// The contact forces of the last evaluation of the constrained scheme (its warm start).
    warm: std::cell::RefCell<ContactWarmStart>,
    /// The solver's plan, updated to every evaluated configuration (reused tables, neighbour
    /// lists, warm starts); its history is forgotten by [`Simulation::reset_plan`].
    plan: std::cell::RefCell<Box<dyn SolverPlan + 'a>>,
    /// Brownian motion (`None`: deterministic).
    thermal: Option<crate::brownian::motion::Thermal>,
    /// Current state.
    pub state: State,
}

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
}

/// A pair `(i, j)` with its separation `x_i − x_j` (minimum image) and gap `r − 2a` (length).
#[derive(Clone, Copy, Debug)]
struct PairGap {
    i: usize,
    j: usize,
    d: [f64; 2],
    h: f64,
}

/// What a trial step found.
enum Trial {
    /// A stage overlapped (a pair at `h ≤ 0` even after the held pairs were separated): the
    /// trial is rejected like one that failed the error test.
    Overlap { pair: (usize, usize), h: f64 },
    /// A free pair would go below the floor: the step fraction at which it is estimated to reach
    /// the landing target, the pair, and its gap at the trial point.
    Crossing { fraction: f64, pair: (usize, usize), h: f64 },
    /// The step went through: the new (separated, wrapped) positions, the last stage there, the
    /// error norm, the separations made, and the gaps at the end of the free pairs by pair.
    Done { positions: Vec<[f64; 2]>, last: Box<Evaluation>, err: f64, separations: u64, free_gaps: Vec<PairGap> },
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
    /// [`CONTACT_BAND`] (an event), and
    /// held there by the contact forces; the drift of a held pair below `δ` over a step is
    /// projected back and counted in [`State::projections`]. Errors when a starting gap is
    /// below `δ`.
    pub fn with_contact(mut self, model: ContactModel, lcp: LcpMethod) -> Result<Self, InputError> {
        if let ContactModel::Hard(h) = &model {
            self.control.min_gap = h.roughness();
            self.band = CONTACT_BAND;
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
    /// `b.seed` and lives in [`State::noise`].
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
        if lubrication.is_none() && matches!(self.template.domain(), Domain::Periodic(_)) {
            return Err(InputError::new(
                "brownian",
                "in a periodic cell needs hydrodynamics.lubrication = true: without a near field the mean motion \
                 of the monolayer is unresisted and its Brownian displacement undefined",
            ));
        }
        let kt = b.thermal_energy(self.template.viscosity(), self.radius(), self.template.flow());
        self.state.noise = Some(crate::seeding::rng::Rng::seed_from_u64(b.seed).state());
        self.thermal = Some(crate::brownian::motion::Thermal { settings: b, kt, lubrication });
        self.fsal = None;
        Ok(self)
    }

    /// The Brownian part of the simulation, if any.
    pub fn thermal(&self) -> Option<&crate::brownian::motion::Thermal> {
        self.thermal.as_ref()
    }

    /// Forgets everything carried between evaluations — the solver plan's history (neighbour
    /// lists, warm starts) and the kept first stage of the next step — so that what follows is
    /// exactly what a simulation restarted from [`Self::state`] computes. A run calls it at every
    /// checkpoint, which keeps `--resume` bit-identical (costs one evaluation).
    pub fn reset_plan(&mut self) {
        self.plan.get_mut().reset();
        self.warm.get_mut().clear();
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

    /// Moves the pairs of `held` that are below the floor apart, symmetrically along their line of
    /// centres, to `h_floor(1 + ε/2)`; repeats while the moves push pairs (held or not) below.
    /// Returns the number of moves.
    fn separate(&self, p: &mut [[f64; 2]], t: f64, held: &std::collections::HashSet<(usize, usize)>) -> u64 {
        let a = self.radius();
        let floor = self.floor();
        let target = 2.0 * a + floor * (1.0 + 0.5 * self.band);
        let mut moves = 0;
        for _ in 0..100 {
            // first the held pairs; then also any pair a move has pushed below the floor
            let below: Vec<PairGap> = self
                .pairs_below(p, t, self.control.min_gap)
                .into_iter()
                .filter(|g| g.h < floor && (moves > 0 || held.contains(&(g.i, g.j))))
                .collect();
            if below.is_empty() {
                break;
            }
            for g in below {
                let r = (g.d[0] * g.d[0] + g.d[1] * g.d[1]).sqrt();
                let n = if r > 1e-12 * a { [g.d[0] / r, g.d[1] / r] } else { [1.0, 0.0] };
                let push = 0.5 * (target - r);
                p[g.i] = [p[g.i][0] + push * n[0], p[g.i][1] + push * n[1]];
                p[g.j] = [p[g.j][0] - push * n[0], p[g.j][1] - push * n[1]];
                moves += 1;
            }
        }
        moves
    }

    /// The first stage at the current state: the cached last stage of the previous step when it
    /// was evaluated at exactly this state, else a fresh solve.
    fn first_stage(&mut self) -> Result<Evaluation, SolveError> {
        if let Some(f) = self.fsal.take() {
            let same = f.time.to_bits() == self.state.time.to_bits()
                && f.positions.len() == self.state.positions.len()
                && f.positions
                    .iter()
                    .zip(&self.state.positions)
                    .all(|(a, b)| a[0].to_bits() == b[0].to_bits() && a[1].to_bits() == b[1].to_bits());
            if same {
                return Ok(f.eval);
            }
        }
        self.state.evaluations += 1;
        let e = self.evaluate(&self.state.positions, self.state.time, 0.0)?;
        self.state.solves += e.solves;
        Ok(e)
    }

    /// Fraction of a trial of length `dt` (time) that took a gap from `h0` to `h1` at which the
    /// landing target `h_floor(1 + ε/2)` is reached: linear in `ln h` when both gaps are
    /// positive, else from the exponential approach `h0·exp(ḣ0 τ / h0)` with the initial rate
    /// `ḣ0` (length/time), else linear in `h`.
    fn crossing_fraction(&self, h0: f64, h1: f64, hdot0: f64, dt: f64) -> f64 {
        let target = self.floor() * (1.0 + 0.5 * self.band);
        let f = if h1 > 0.0 && h0 > 0.0 {
            (h0 / target).ln() / (h0 / h1).ln()
        } else if hdot0 < 0.0 && h0 > 0.0 {
            (h0 / hdot0) * (target / h0).ln() / dt
        } else {
            (h0 - target) / (h0 - h1)
        };
        if f.is_finite() {
            f.clamp(0.0, 1.0)
        } else {
            0.5
        }
    }

    /// One trial step of `dt` from the current state with first stage `k1`. `held` pairs are
    /// separated instead of raising events; with `force`, so is every pair.
    fn trial(
        &mut self,
        dt: f64,
        k1: &Evaluation,
        held: &std::collections::HashSet<(usize, usize)>,
        force: bool,
    ) -> Result<Trial, SolveError> {
        let tab = self.control.scheme.tableau();
        let t = self.state.time;
        let p0 = self.state.positions.clone();
        let p0 = &p0;
        let n = p0.len();
        let a = self.radius();
        let floor = self.floor();
        let domain0 = self.domain_at(t);
        let gap0 = |i: usize, j: usize| {
            let d = Self::separation(&domain0, p0, i, j);
            (d[0] * d[0] + d[1] * d[1]).sqrt() - 2.0 * a
        };
        // dh/dt at the start from the first stage (an image at x + s moves with U + L·s)
        let flow = *self.template.flow();
        let rate0 = |i: usize, j: usize| {
            let raw = [p0[i][0] - p0[j][0], p0[i][1] - p0[j][1]];
            let d = Self::separation(&domain0, p0, i, j);
            let ls = flow.velocity_at([d[0] - raw[0], d[1] - raw[1]]);
            let u = &k1.solution.velocities;
            let du = [u[i][0] - u[j][0] + ls[0], u[i][1] - u[j][1] + ls[1]];
            (du[0] * d[0] + du[1] * d[1]) / (d[0] * d[0] + d[1] * d[1]).sqrt()
        };
        let mut ks: Vec<Vec<[f64; 2]>> = vec![k1.solution.velocities.clone()];
        let stages = tab.c.len();
        let mut all_held = held.clone();
        for s in 1..stages {
            let mut y: Vec<[f64; 2]> = p0.clone();
            for (k, coef) in ks.iter().zip(tab.a[s]) {
                if *coef != 0.0 {
                    for (yi, ki) in y.iter_mut().zip(k) {
                        yi[0] += dt * coef * ki[0];
                        yi[1] += dt * coef * ki[1];
                    }
                }
            }
            let ts = t + tab.c[s] * dt;
            let last = s + 1 == stages;
            // events: free pairs below the floor at the end of the step; at an inner stage (an
            // internal value of the scheme, which may undershoot) only a real overlap cuts
            let below: Vec<PairGap> =
                self.pairs_below(&y, ts, self.control.min_gap).into_iter().filter(|g| g.h < floor).collect();
            if force {
                for g in &below {
                    all_held.insert((g.i, g.j));
                }
            } else if let Some((fraction, pair, h)) = below
                .iter()
                .filter(|g| !held.contains(&(g.i, g.j)) && (last || g.h <= 0.0))
                .map(|g| {
                    (
                        tab.c[s] * self.crossing_fraction(gap0(g.i, g.j), g.h, rate0(g.i, g.j), tab.c[s] * dt),
                        (g.i, g.j),
                        g.h,
                    )
                })
                .min_by(|a, b| a.0.total_cmp(&b.0))
            {
                return Ok(Trial::Crossing { fraction, pair, h: if last { h } else { f64::NAN } });
            }
            let mut separations = 0;
            if below.iter().any(|g| all_held.contains(&(g.i, g.j)) && (last || g.h <= 0.0)) {
                separations = self.separate(&mut y, ts, &all_held);
            }
            // a stage that still overlaps (a stiff asperity layer overshot within the step) has
            // no hydrodynamics: the step is rejected, not the run ended
            if let Some(g) = self.pairs_below(&y, ts, 0.0).into_iter().find(|g| g.h <= 0.0) {
                return Ok(Trial::Overlap { pair: (g.i, g.j), h: g.h });
            }
            if !last {
                self.state.evaluations += 1;
                let e = self.evaluate(&y, ts, dt)?;
                self.state.solves += e.solves;
                ks.push(e.solution.velocities);
                continue;
            }
            // the new state: wrapped into the cell, the last stage evaluated there (FSAL)
            let unwrapped = y.clone();
            if let Cell::Reproducing(r) = &self.cell {
                r.wrap_positions(ts, &mut y);
            }
            if y.iter().flatten().any(|v| !v.is_finite()) {
                return Err(SolveError::NonFinite("a particle position after a step".into()));
            }
            self.state.evaluations += 1;
            let eval = self.evaluate(&y, ts, dt)?;
            self.state.solves += eval.solves;
            // the last stage at the unwrapped point: an image at x + s moves with U + L·s
            let k_last: Vec<[f64; 2]> = eval
                .solution
                .velocities
                .iter()
                .zip(y.iter().zip(&unwrapped))
                .map(|(u, (w, x))| {
                    let ls = flow.velocity_at([w[0] - x[0], w[1] - x[1]]);
                    [u[0] - ls[0], u[1] - ls[1]]
                })
                .collect();
            ks.push(k_last);
            let mut e = vec![[0.0f64; 2]; n];
            for (k, coef) in ks.iter().zip(tab.e) {
                if *coef != 0.0 {
                    for (ei, ki) in e.iter_mut().zip(k) {
                        ei[0] += dt * coef * ki[0];
                        ei[1] += dt * coef * ki[1];
                    }
                }
            }
            let tol = self.control.tolerance;
            let mut err = e.iter().map(|v| (v[0] * v[0] + v[1] * v[1]).sqrt()).fold(0.0, f64::max) / (tol * a);
            let free_gaps: Vec<PairGap> = self
                .pairs_below(&unwrapped, ts, CLOSE_PAIR_GAP)
                .into_iter()
                .filter(|g| !all_held.contains(&(g.i, g.j)))
                .collect();
            let gap_norm = self.control.error_norm == ErrorNorm::Gaps;
            for g in free_gaps.iter().filter(|_| gap_norm) {
                let r = g.h + 2.0 * a;
                let de = [e[g.i][0] - e[g.j][0], e[g.i][1] - e[g.j][1]];
                let eh = (de[0] * g.d[0] + de[1] * g.d[1]) / r;
                err = err.max(eh.abs() / (tol * g.h.max(floor)));
            }
            return Ok(Trial::Done { positions: y, last: Box::new(eval), err, separations, free_gaps });
        }
        unreachable!("a tableau has at least two stages")
    }

    /// One accepted step of at most `dt_cap` (time units): error-controlled, landing on the gap
    /// floor when a pair would cross it (module doc).
    pub fn step(&mut self, dt_cap: f64) -> Result<StepReport, SolveError> {
        if self.control.scheme.is_constrained() {
            return self.step_constrained(dt_cap);
        }
        let t = self.state.time;
        let k1 = self.first_stage()?;
        let held: std::collections::HashSet<(usize, usize)> =
            self.held_pairs(&self.state.positions, t).into_iter().collect();
        let min_gap = self.smallest_gap(&self.state.positions, t);
        let g = self.rate();
        let (dt_max, dt_min) = (self.control.max_step / g, self.control.min_step / g);
        let q = self.control.scheme.tableau().q as f64;
        let proposal = self
            .state
            .next_step
            .unwrap_or_else(|| 0.2 * self.control.tolerance.powf(1.0 / (q + 1.0)) / g)
            .clamp(dt_min, dt_max);
        let mut dt = proposal;
        if dt_cap <= dt {
            dt = dt_cap;
        } else if dt_cap < 2.0 * dt {
            dt = 0.5 * dt_cap;
        }
        let mut cut = dt < proposal;
        let mut rejected_here = false;
        // bracket of a gap-floor crossing: the longest short trial, and the crossing trial (dt, pair, gap)
        let mut lo: Option<f64> = None;
        let mut hi: Option<(f64, (usize, usize), f64)> = None;
        let mut event_trials = 0u32;
        let mut force = false;
        loop {
            match self.trial(dt, &k1, &held, force)? {
                Trial::Crossing { fraction, pair, h } => {
                    self.state.events += 1;
                    event_trials += 1;
                    cut = true;
                    if dt <= dt_min * (1.0 + 1e-12) || event_trials > MAX_EVENT_TRIALS {
                        // cannot land above min_step: take the step and separate the pair
                        force = true;
                        continue;
                    }
                    hi = Some((dt, pair, h));
                    let lo_dt = lo.unwrap_or(0.0).min(dt);
                    let mut next = fraction * dt;
                    next = next.clamp(lo_dt + 0.05 * (dt - lo_dt), lo_dt + 0.95 * (dt - lo_dt));
                    dt = next.max(dt_min);
                }
                Trial::Overlap { pair, h } => {
                    if dt > dt_min * (1.0 + 1e-12) {
                        self.state.rejected += 1;
                        rejected_here = true;
                        lo = None;
                        dt = (dt * MAX_SHRINK).max(dt_min);
                        continue;
                    }
                    return Err(SolveError::NotConverged(format!(
                        "positions[{}] and [{}] overlap (gap {:e} a) within a step at min_step: no step keeps them apart \
                         (a compressible asperity law too stiff for the flow: use hard contact, its stiff limit)",
                        pair.0,
                        pair.1,
                        h / self.radius()
                    )));
                }
                Trial::Done { positions, last, err, separations, free_gaps } => {
                    if err > 1.0 && dt > dt_min * (1.0 + 1e-12) {
                        self.state.rejected += 1;
                        rejected_here = true;
                        lo = None; // the bracket's short end is longer than the retry
                        let fac = (SAFETY * err.powf(-1.0 / (q + 1.0))).clamp(MAX_SHRINK, 1.0);
                        dt = (dt * fac).max(dt_min);
                        continue;
                    }
                    if err > 1.0 {
                        self.state.forced += 1;
                    }
                    // an event seen at a longer trial: did this one land in the band?
                    if let (Some((dt_hi, pair, h_hi)), false) = (hi, force) {
                        let top = self.floor() * (1.0 + self.band);
                        let landed = free_gaps.iter().any(|p| p.h >= self.floor() && p.h <= top);
                        // a search that met an error rejection stops there: near the floor the
                        // lubrication functions are held (a kink in the right-hand side), so
                        // the longer trials fail the error test and the step stays short
                        if !landed && !rejected_here && event_trials <= MAX_EVENT_TRIALS {
                            if let Some(pg) = free_gaps.iter().find(|p| (p.i, p.j) == pair) {
                                // secant in ln h between this trial (short) and the crossing one
                                self.state.events += 1;
                                event_trials += 1;
                                lo = Some(dt);
                                let target = self.floor() * (1.0 + 0.5 * self.band);
                                let mut next = if h_hi > 0.0 {
                                    dt + (dt_hi - dt) * (pg.h / target).ln() / (pg.h / h_hi).ln()
                                } else {
                                    0.5 * (dt + dt_hi)
                                };
                                if !next.is_finite() {
                                    next = 0.5 * (dt + dt_hi);
                                }
                                dt = next.clamp(dt + 0.05 * (dt_hi - dt), dt + 0.95 * (dt_hi - dt));
                                continue;
                            }
                        }
                    }
                    let fac = if err > 0.0 {
                        (SAFETY * err.powf(-1.0 / (q + 1.0))).clamp(MAX_SHRINK, MAX_GROWTH)
                    } else {
                        MAX_GROWTH
                    };
                    let fac = if rejected_here { fac.min(1.0) } else { fac };
                    let mut next = dt * fac;
                    if cut && !rejected_here {
                        next = next.max(proposal);
                    }
                    if matches!(self.contact, ContactModel::Hard(_)) {
                        self.state.projections += separations;
                    } else {
                        self.state.overlaps += separations;
                    }
                    self.state.time = t + dt;
                    self.state.positions = positions;
                    self.state.steps += 1;
                    self.state.next_step = Some(next.clamp(dt_min, dt_max));
                    self.fsal =
                        Some(Fsal { time: self.state.time, positions: self.state.positions.clone(), eval: *last });
                    return Ok(StepReport {
                        dt,
                        start: k1.solution,
                        contacts: k1.contacts,
                        lattice: k1.lattice,
                        min_gap,
                    });
                }
            }
        }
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

    /// The current cell lattice (physical lengths), if periodic.
    pub fn lattice_now(&self) -> Option<Lattice> {
        match self.domain_at(self.state.time) {
            Domain::Periodic(l) => Some(l),
            Domain::Unbounded => None,
        }
    }
}
