//! Solvers of the Stokesian Dynamics problem: given the external forces and torques on every
//! particle and the imposed linear flow, find the particle velocities, angular velocities and
//! stresslets.
//!
//! [`HydrodynamicSolver`] is the interface every method implements; [`dense::DenseSolver`] is
//! the O(N³) reference that checks all others, [`fast::FastSolver`] the accelerated method.
//! A solver first *prepares* one configuration ([`HydrodynamicSolver::prepare`]: far field,
//! near field, factorisations) and then solves any number of load cases on it
//! ([`PreparedProblem::solve`]) — the imposed flow with external loads, and the responses to
//! contact forces that a complementarity solve asks for.
//!
//! A sequence of configurations of one suspension (the stages and steps of a time integration)
//! goes through a [`SolverPlan`] (FINUFFT's and rustfft's shape: plan → update → solve): made once
//! by [`HydrodynamicSolver::plan`], [`SolverPlan::update`]d to each configuration, reusing what
//! is still valid (tables, mesh and FFT plans, neighbour lists within a skin, warm starts), and
//! [`SolverPlan::reset`] to forget its history (a run does so at every checkpoint, which keeps
//! `--resume` bit-identical).
//!
//! [`HydrodynamicSettings`] is every hydrodynamic setting of a scene, resolved (defaults filled,
//! validated once) and turned into a solver by [`HydrodynamicSettings::build`].
//!
//! The fast solver's resistance problem is solved in the force form of [`force_form`] (Sierou &
//! Brady). [`saddle`] is the saddle-point formulation of Fiore & Swan that it was measured
//! against and replaced (MINRES iterations grow like `√N` in a monolayer: [`force_form`], "Why
//! not the saddle point"; theory.md, "Accelerated solve"); no solver calls it, it is kept with its tests
//! (`tests/krylov.rs`, against the dense resistance solve) so that the comparison can be rerun.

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

/// Any solver as a trait object (lets [`HydrodynamicSolver::plan`] have a default).
pub trait AsDynSolver {
    /// `self` as `&dyn HydrodynamicSolver`.
    fn as_dyn(&self) -> &dyn HydrodynamicSolver;
}

impl<T: HydrodynamicSolver> AsDynSolver for T {
    fn as_dyn(&self) -> &dyn HydrodynamicSolver {
        self
    }
}

/// A method that solves the SD problem for a suspension.
pub trait HydrodynamicSolver: AsDynSolver {
    /// Short name reported in output (`"dense"`, `"fast"`).
    fn name(&self) -> &'static str;
    /// Builds everything that depends on the configuration of `suspension` (positions, cell,
    /// radius, level) but not on the loads: the far-field operator, the near-field matrix and
    /// their factorisations.
    fn prepare<'s>(&'s self, suspension: &'s Suspension) -> Result<Box<dyn PreparedProblem + 's>, SolveError>;
    /// Solves for the motion and stresslets of the particles of `suspension` under its own
    /// external loads and imposed flow (one [`Self::prepare`], one solve).
    fn solve(&self, suspension: &Suspension) -> Result<Solution, SolveError> {
        self.prepare(suspension)?.solve(suspension.forces(), suspension.torques(), true)
    }
    /// A plan for a sequence of configurations of one suspension (same particles, radius,
    /// level and cell area). Default: every [`SolverPlan::update`] is a fresh
    /// [`Self::prepare`] (nothing carried over); the fast solver reuses its far field, buffers
    /// and warm starts.
    fn plan(&self) -> Box<dyn SolverPlan + '_> {
        Box::new(FreshPlan { solver: self.as_dyn(), timings: std::cell::Cell::new(PlanTimings::default()) })
    }
}

/// Wall-clock seconds and counts accumulated by a [`SolverPlan`] over its updates and solves
/// (never reset by [`SolverPlan::reset`]; `monolayer-sd bench --run` divides them by the
/// updates).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlanTimings {
    /// Configurations prepared ([`SolverPlan::update`]).
    pub updates: u64,
    /// Load cases solved.
    pub solves: u64,
    /// Building or updating the far field (s); for a plan without reuse, the whole preparation.
    pub far_field_setup: f64,
    /// Building the near-field (lubrication) matrix (s).
    pub near_field_setup: f64,
    /// Assembling and factorising the preconditioner's Schur block (s).
    pub factorisation: f64,
    /// Krylov (GMRES) iterations (s), far-field applications included.
    pub iterations: f64,
    /// The rest of the solves (s): right-hand sides, velocity recovery, stresslets; for a plan
    /// without reuse, the whole solves.
    pub solve_other: f64,
    /// Krylov iterations over all solves.
    pub krylov_iterations: u64,
    /// Times the far field's neighbour list was built.
    pub neighbour_list_builds: u64,
    /// Symbolic factorisations of the near-field Schur block made (the others reused one).
    pub schur_symbolic_builds: u64,
    /// Times the lubrication pair list was built (the others reused it within its skin).
    pub near_list_builds: u64,
}

/// A solver's state over a sequence of configurations of one suspension (plan → update →
/// solve). The answer of every solve is a deterministic function of the sequence of
/// configurations and load cases since the plan was made or last [`reset`](Self::reset) (warm
/// starts and reused neighbour lists change it at the tolerance level and in the last bits, and
/// never depend on timing or threads' scheduling).
///
/// ```
/// use monolayer_sd::prelude::*;
/// use monolayer_sd::seeding::{seed, SeedOptions};
/// use monolayer_sd::solver::relative_errors;
/// // gaps of at least 0.02 a, so that moving every sphere by 10⁻³ a overlaps none
/// let (cell, x) = seed(&SeedOptions { min_gap: 0.01, ..SeedOptions::new(40, 0.3, 7) })?;
/// let shear = LinearFlow::four_roll(0.0, 1.0)?;
/// let at = |x: Vec<[f64; 2]>| {
///     Suspension::new(1.0, 1.0, x, vec![], vec![], Domain::Periodic(cell.clone()), shear, HydrodynamicLevel::FTS)
/// };
/// let solver = FastSolver::new(1e-4)?;
/// let mut plan = solver.plan();
/// // plan → update → solve, for two configurations a small step apart
/// let first = at(x.clone())?;
/// let nudge = |i: usize, p: &[f64; 2]| [p[0] + 1e-3 * (i as f64).sin(), p[1] + 1e-3 * (i as f64).cos()];
/// let moved = at(x.iter().enumerate().map(|(i, p)| nudge(i, p)).collect())?;
/// for (time, s) in [(0.0, &first), (0.01, &moved)] {
///     let problem = plan.update(s, time)?;
///     let sol = problem.solve(s.forces(), s.torques(), true)?;
///     // the same answer as a fresh solve, to the tolerance (warm starts and reused lists)
///     let (dv, ds) = relative_errors(&sol, &solver.solve(s)?, s);
///     assert!(dv < 1e-4 && ds < 1e-4, "{dv:e} {ds:e}");
/// }
/// assert_eq!(plan.timings().updates, 2);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub trait SolverPlan {
    /// Prepares the configuration `s` at time `time` (any unit; used only to extrapolate the
    /// warm start of the first solve from earlier configurations), reusing what earlier
    /// configurations built where it is still valid; a suspension of another size, level or
    /// cell area starts afresh.
    fn update<'p>(&'p mut self, s: &'p Suspension, time: f64) -> Result<Box<dyn PreparedProblem + 'p>, SolveError>;
    /// Forgets everything carried between configurations: the next update is exactly that of a
    /// new plan.
    fn reset(&mut self);
    /// Timings and counts so far.
    fn timings(&self) -> PlanTimings;
}

/// The default plan: a fresh [`HydrodynamicSolver::prepare`] for every configuration, timed.
struct FreshPlan<'a> {
    solver: &'a dyn HydrodynamicSolver,
    timings: std::cell::Cell<PlanTimings>,
}

/// A prepared problem whose solves are added to a plan's timings.
struct TimedProblem<'p> {
    inner: Box<dyn PreparedProblem + 'p>,
    timings: &'p std::cell::Cell<PlanTimings>,
}

impl PreparedProblem for TimedProblem<'_> {
    fn solve(&self, forces: &[[f64; 2]], torques: &[f64], with_flow: bool) -> Result<Solution, SolveError> {
        let t0 = std::time::Instant::now();
        let sol = self.inner.solve(forces, torques, with_flow);
        let mut t = self.timings.get();
        t.solves += 1;
        t.solve_other += t0.elapsed().as_secs_f64();
        self.timings.set(t);
        sol
    }
}

impl SolverPlan for FreshPlan<'_> {
    fn update<'p>(&'p mut self, s: &'p Suspension, _time: f64) -> Result<Box<dyn PreparedProblem + 'p>, SolveError> {
        let t0 = std::time::Instant::now();
        let inner = self.solver.prepare(s)?;
        let mut t = self.timings.get();
        t.updates += 1;
        t.far_field_setup += t0.elapsed().as_secs_f64();
        self.timings.set(t);
        Ok(Box::new(TimedProblem { inner, timings: &self.timings }))
    }
    fn reset(&mut self) {}
    fn timings(&self) -> PlanTimings {
        self.timings.get()
    }
}

/// One configuration prepared by [`HydrodynamicSolver::prepare`]: the SD problem is linear in
/// the loads and the imposed flow, and every solve here reuses the operators built once.
///
/// ```
/// use monolayer_sd::prelude::*;
/// // two spheres in shear, one pushed: flow response + load response = the whole answer
/// let shear = LinearFlow::new([[0.0, 1.0], [0.0, 0.0]])?;
/// let f = vec![[1.0, 0.0], [0.0, 0.0]];
/// let s = Suspension::new(1.0, 1.0, vec![[-1.5, 0.0], [1.5, 0.3]], f.clone(), vec![], Domain::Unbounded, shear, HydrodynamicLevel::FTS)?;
/// let solver = DenseSolver::new();
/// let problem = solver.prepare(&s)?;
/// let both = problem.solve(&f, &[0.0; 2], true)?;
/// let flow_only = problem.solve(&[[0.0; 2]; 2], &[0.0; 2], true)?;
/// let load_only = problem.solve(&f, &[0.0; 2], false)?;
/// for i in 0..2 {
///     for c in 0..2 {
///         let sum = flow_only.velocities[i][c] + load_only.velocities[i][c];
///         assert!((both.velocities[i][c] - sum).abs() < 1e-12);
///     }
/// }
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub trait PreparedProblem {
    /// Motion and stresslets (physical units) under external `forces` (force, one per particle)
    /// and `torques` (force × length). With `with_flow` the imposed flow of the suspension acts
    /// and the velocities include it (as [`HydrodynamicSolver::solve`]); without, the fluid is
    /// quiescent and the answer is the pure response to the loads (`U = M F`), which is what a
    /// contact-force solve superposes.
    fn solve(&self, forces: &[[f64; 2]], torques: &[f64], with_flow: bool) -> Result<Solution, SolveError>;

    /// The reduced operators of this configuration, for right-hand sides other than loads and
    /// an imposed flow (the Brownian velocities of [`crate::brownian`]); `None` (the default)
    /// for a method that does not expose them (the dense reference, whose Brownian sampler
    /// factorises its own matrices).
    fn operators(&self) -> Option<&dyn ResistanceOperators> {
        None
    }
}

/// The operators of a prepared resistance problem in reduced units (`a = μ = 1`, `d` unknowns a
/// particle: 6 at FTS, 3 at FT), as the force form of [`force_form`] combines them.
pub trait ResistanceOperators {
    /// Number of particles `N`.
    fn particles(&self) -> usize;
    /// Unknowns a particle `d` of the far-field operator (6 at FTS, 3 at FT).
    fn unknowns(&self) -> usize;
    /// `y = M∞ x` (`dN`), the far-field grand mobility with the `k = 0` convention of
    /// `farfield::ewald`.
    fn far_field(&self, x: &[f64], y: &mut [f64]);
    /// The near-field resistance `R_nf`, if any.
    fn near_field(&self) -> Option<&crate::lubrication::LubricationMatrix>;
    /// The force form with right-hand side `rhs` (`dN`: `λ_r + R_rr (M∞ λ)_r = rhs_r`,
    /// `(M∞ λ)_s = rhs_s`; [`force_form::ForceFormPlan::solve_rhs`]): its far-field forces `λ`
    /// and rigid velocities `v = (M∞ λ)_r` (`3N`). Errors when the Krylov solve does not converge.
    fn solve_rhs(&self, rhs: Vec<f64>) -> Result<force_form::ForceFormSolution, SolveError>;
    /// The relative accuracy the solves are made to (the method's tolerance).
    fn tolerance(&self) -> f64;
    /// `y = M_r x` (`dN`): the far field without its wave-space part, the real-space half of
    /// the positive split `M∞ = M_r + M_w` (both positive semi-definite on zero net force;
    /// docs/brownian.md).
    fn far_field_real(&self, x: &[f64], y: &mut [f64]);
    /// The mode-wise square roots of the wave-space part `M_w` of the configuration's cell.
    fn wave_roots(&self) -> crate::mesh::spectral::WaveRoots;
    /// Normals one wave-space sample takes.
    fn wave_normals(&self) -> usize;
    /// `y += B ζ` (`dN`) for [`Self::wave_normals`] standard normals `ζ`, `B Bᵀ = M_w`
    /// exactly, `roots` from [`Self::wave_roots`].
    fn wave_sample_add(&self, roots: &crate::mesh::spectral::WaveRoots, normals: &[f64], y: &mut [f64]);
}

/// Which solver computes the hydrodynamics (scene key `hydrodynamics.method`, CLI `--method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Dense O(N³) reference ([`dense::DenseSolver`]), the default.
    #[default]
    #[value(help = "dense O(N³) reference, the default")]
    Dense,
    /// Accelerated solver ([`fast::FastSolver`]; periodic domains).
    #[value(help = "accelerated Stokesian Dynamics (periodic domains)")]
    Fast,
}

impl Method {
    /// The name written in scenes and outputs.
    pub fn name(self) -> &'static str {
        match self {
            Method::Dense => "dense",
            Method::Fast => "fast",
        }
    }
}

/// Every hydrodynamic setting of a scene, resolved: the method and the settings of both
/// methods (so that `--method` can switch between them), and the near field if any.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct HydrodynamicSettings {
    /// The solver used.
    pub method: Method,
    /// Settings of the dense reference.
    pub dense: dense::DenseSettings,
    /// Settings of the fast solver.
    pub fast: fast::FastSettings,
    /// The exact two-sphere near field (`None`: far field only).
    pub lubrication: Option<crate::lubrication::LubricationParameters>,
}

impl HydrodynamicSettings {
    /// The same settings solved by another method.
    pub fn with_method(mut self, method: Method) -> Self {
        self.method = method;
        self
    }

    /// Refuses settings whose far field would be too costly for the cell and particle number of
    /// `s` (estimated before anything is allocated: [`dense::EwaldCost`], [`fast::MeshCost`]),
    /// for the method chosen. Free space: nothing to check. The solvers' `prepare` checks again.
    pub fn check_cost(&self, s: &Suspension) -> Result<(), crate::error::InputError> {
        let crate::system::Domain::Periodic(l) = s.domain() else { return Ok(()) };
        let l = l.scaled(1.0 / s.radius());
        match self.method {
            Method::Dense => dense::EwaldCost::check_for(&l, s.len(), self.dense.ewald_xi),
            Method::Fast => {
                let mut p =
                    crate::farfield::fast::FastParameters::from_tolerance(fast::FAR_FIELD_SHARE * self.fast.tolerance);
                p.xi = self.fast.ewald_xi;
                fast::MeshCost::estimate(&l, s.len(), &p).check()
            }
        }
    }

    /// The settings that change the numbers of the method in use, as one line (checkpoints
    /// compare it on resume): the method, its tolerance or ξ, and the near field.
    pub fn describe(&self) -> String {
        let lub = match &self.lubrication {
            Some(p) => format!("lubrication cutoff {} min_gap {}", p.cutoff(), p.min_gap()),
            None => "no lubrication".to_string(),
        };
        match self.method {
            Method::Dense => format!("dense, ewald_xi {:?}, {lub}", self.dense.ewald_xi),
            Method::Fast => {
                format!("fast, tolerance {}, ewald_xi {:?}, {lub}", self.fast.tolerance, self.fast.ewald_xi)
            }
        }
    }

    /// The solver these settings describe.
    ///
    /// ```
    /// use monolayer_sd::prelude::*;
    /// use monolayer_sd::seeding::{seed, SeedOptions};
    /// use monolayer_sd::solver::relative_errors;
    /// // 40 spheres at area fraction 0.3 in a periodic cell, in simple shear, with lubrication
    /// let (cell, x) = seed(&SeedOptions::new(40, 0.3, 7))?;
    /// let shear = LinearFlow::four_roll(0.0, 1.0)?;
    /// let s = Suspension::new(1.0, 1.0, x, vec![], vec![], Domain::Periodic(cell), shear, HydrodynamicLevel::FTS)?;
    /// let settings = HydrodynamicSettings { lubrication: Some(LubricationParameters::default()), ..Default::default() };
    /// settings.check_cost(&s)?;
    /// let dense = settings.build().solve(&s)?;
    /// // the accelerated solver at its default tolerance 1e-4 agrees with the dense reference
    /// let fast = settings.clone().with_method(Method::Fast).build().solve(&s)?;
    /// let (velocity_error, stresslet_error) = relative_errors(&fast, &dense, &s);
    /// assert!(velocity_error < 1e-4 && stresslet_error < 1e-4, "{velocity_error:e} {stresslet_error:e}");
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn build(&self) -> Box<dyn HydrodynamicSolver + Sync> {
        match self.method {
            Method::Dense => {
                let d = match self.lubrication {
                    Some(p) => dense::dense_solver_with(p),
                    None => dense::DenseSolver::new(),
                };
                Box::new(match self.dense.ewald_xi {
                    Some(xi) => d.ewald_xi(xi),
                    None => d,
                })
            }
            Method::Fast => {
                let f = fast::FastSolver::from_settings(self.fast);
                Box::new(match self.lubrication {
                    Some(p) => f.with_lubrication(p),
                    None => f,
                })
            }
        }
    }
}

/// Relative errors of `approximate` against `reference` for the suspension `s`: the 2-norm of
/// the difference of the disturbance velocities `(U − u∞, Ω − Ω∞)` over that of the
/// reference's, and the same for the stresslets (`S:S` norm with `zz`). The measure of every
/// fast-vs-dense comparison (tests, `monolayer-sd bench`).
pub fn relative_errors(approximate: &Solution, reference: &Solution, s: &Suspension) -> (f64, f64) {
    let (mut du, mut nu, mut ds, mut ns) = (0.0, 0.0, 0.0, 0.0);
    let flow = s.flow();
    for i in 0..s.len() {
        let ui = flow.velocity_at(s.positions()[i]);
        for c in 0..2 {
            du += (approximate.velocities[i][c] - reference.velocities[i][c]).powi(2);
            nu += (reference.velocities[i][c] - ui[c]).powi(2);
        }
        du += (approximate.angular_velocities[i] - reference.angular_velocities[i]).powi(2);
        nu += (reference.angular_velocities[i] - flow.angular_velocity()).powi(2);
        let (x, y) = (approximate.stresslets[i], reference.stresslets[i]);
        ds += (x.xx - y.xx).powi(2) + 2.0 * (x.xy - y.xy).powi(2) + (x.yy - y.yy).powi(2) + (x.zz - y.zz).powi(2);
        ns += y.xx.powi(2) + 2.0 * y.xy.powi(2) + y.yy.powi(2) + y.zz.powi(2);
    }
    ((du / nu).sqrt(), (ds / ns).sqrt())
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
    reduced(s, s.forces(), s.torques()).expect("a suspension's own loads are checked")
}

/// Loads `forces` (force) and `torques` (force × length) on the particles of `s`, in reduced
/// units `(F/μa², T/μa³)` per particle (`3N`). Errors on a length mismatch or a non-finite load.
pub(crate) fn reduced(s: &Suspension, forces: &[[f64; 2]], torques: &[f64]) -> Result<Vec<f64>, SolveError> {
    use crate::error::InputError;
    let n = s.len();
    if forces.len() != n || torques.len() != n {
        return Err(InputError::new(
            "loads",
            format!("have {} forces and {} torques for {n} particles", forces.len(), torques.len()),
        )
        .into());
    }
    if let Some(i) = (0..n).find(|&i| !(forces[i].iter().all(|v| v.is_finite()) && torques[i].is_finite())) {
        return Err(InputError::new(format!("loads of particle {i}"), "are not finite").into());
    }
    let (a, mu) = (s.radius(), s.viscosity());
    Ok((0..n)
        .flat_map(|p| [forces[p][0] / (mu * a * a), forces[p][1] / (mu * a * a), torques[p] / (mu * a * a * a)])
        .collect())
}

/// Physical [`Solution`] from reduced rigid velocities `v = ((U − u∞)/a, Ω − Ω∞)` (`3N`) and,
/// at the FTS level, the stresslet components exerted on the fluid `s_α` (`3N`).
pub fn physical_solution(
    s: &Suspension,
    v: &[f64],
    stresslets_on_fluid: Option<&[f64]>,
) -> Result<Solution, SolveError> {
    physical_solution_in(s, v, stresslets_on_fluid, true)
}

/// [`physical_solution`] with the imposed flow added to the velocities (`with_flow`) or not
/// (the response to loads in a quiescent fluid, [`PreparedProblem::solve`]).
pub(crate) fn physical_solution_in(
    s: &Suspension,
    v: &[f64],
    stresslets_on_fluid: Option<&[f64]>,
    with_flow: bool,
) -> Result<Solution, SolveError> {
    let (a, mu) = (s.radius(), s.viscosity());
    let omega_inf = if with_flow { s.flow().angular_velocity() } else { 0.0 };
    let n = s.len();
    let mut sol = Solution {
        velocities: Vec::with_capacity(n),
        angular_velocities: Vec::with_capacity(n),
        stresslets: Vec::with_capacity(n),
    };
    for p in 0..n {
        let uinf = if with_flow { s.flow().velocity_at(s.positions()[p]) } else { [0.0; 2] };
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
