//! Accelerated Stokesian Dynamics: the same problem as [`super::dense::DenseSolver`], solved
//! without ever forming `M∞` or its inverse.
//!
//! `M∞` is the matrix-free [`FastFarField`] (real-space pairs + quasi-2D particle-mesh wave
//! space), the near field the sparse [`LubricationMatrix`], and the two are combined in the
//! force form of Sierou & Brady (2001) ([`super::force_form`], theory.md "Accelerated solve"),
//! solved by GMRES preconditioned with the sparse Cholesky factor of the near-field Schur block:
//! iteration counts independent of `N` and of the gaps. One tolerance `tol` controls the
//! accuracy of the *solution*: the far field is built for `tol/3` and GMRES run to `tol/3`
//! ([`FAR_FIELD_SHARE`]); measured against dense SD the error is then 0.1–0.5 `tol`.
//! FTS and FT levels (FT: forces and torques only, no stresslets, no imposed strain).
//!
//! Over a sequence of configurations (time stepping) a [`FastPlan`] keeps the far field — its
//! tables, mesh and FFT plans, neighbour list (within a skin, following the deforming cell) and
//! buffers — and starts each configuration's first GMRES solve from the far-field forces of the
//! earlier ones ([`WarmStart`]); the near-field matrix is evaluated for every configuration (it is
//! a function of the configuration) from a pair list kept within a skin
//! ([`crate::lubrication::NearPairList`]), and its Schur block is factorised numerically every
//! time but symbolically only when its pattern no longer holds it ([`SchurCache`]).

use super::force_form::{ForceFormOptions, ForceFormPlan, NearFieldBlocks};
use super::krylov::{KrylovOptions, KrylovReport, LinearOperator};
use super::schur::{Preconditioning, SchurCache, SchurSolver};
use super::{
    physical_solution_in, reduced, HydrodynamicSolver, PlanTimings, PreparedProblem, ResistanceOperators, Solution,
    SolverPlan,
};
use crate::error::{InputError, SolveError};
use crate::farfield::fast::{FarFieldScratch, FastFarField, FastParameters};
use crate::lattice::Lattice;
use crate::lubrication::{LubricationMatrix, LubricationParameters, NearPairList, DEFAULT_NEAR_SKIN};
use crate::mesh::spectral::WaveRoots;
use crate::sector::{DOF, RIGID_DOF};
use crate::system::Domain;
use crate::system::{HydrodynamicLevel, Suspension};
use std::cell::{Cell, RefCell};
use std::time::Instant;

/// Shares of the tolerance: the far field is built for `FAR_FIELD_SHARE · tol` and GMRES run to `KRYLOV_SHARE · tol`.
/// Measured against dense SD with lubrication (N = 100 and 250, c = 0.4, shear,
/// `monolayer-sd bench`): the velocity error is about the GMRES tolerance plus the far-field
/// tolerance (no amplification by the near field in the force form); with both shares at 1/3
/// the error is 0.2–0.5 `tol` over `tol` = 1e-2 … 1e-6.
pub const FAR_FIELD_SHARE: f64 = 1.0 / 3.0;
/// See [`FAR_FIELD_SHARE`].
pub const KRYLOV_SHARE: f64 = 1.0 / 3.0;

/// Wall time of the far-field applies of one solve: their sum, the sum of their FFT stages, and
/// their number (so the report gives the mean apply, not one noisy sample).
#[derive(Clone, Copy, Debug, Default)]
struct ApplyTally {
    total: f64,
    fft: f64,
    applies: u32,
}

/// Adapter: the fast far field as a Krylov operator (`6N`, reduced units), applied in the
/// buffers `scratch`; each apply's time and its FFTs' are added to `timing`.
struct FarFieldOperator<'a> {
    ff: &'a FastFarField,
    scratch: &'a RefCell<FarFieldScratch>,
    timing: &'a Cell<ApplyTally>,
}

impl LinearOperator for FarFieldOperator<'_> {
    fn dim(&self) -> usize {
        6 * self.ff.len()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        let t = self.ff.apply_with(x, y, &mut self.scratch.borrow_mut());
        let mut tally = self.timing.get();
        tally.total += t.total;
        tally.fft += t.mesh.fft;
        tally.applies += 1;
        self.timing.set(tally);
    }
}

/// The FT block of the fast far field (`3N`: forces and torques to velocities and rotations,
/// no stresslets), applied through the FTS operator with the stresslet slots zero: the FT
/// level's `M∞` is exactly the rigid–rigid block of the FTS one.
struct FtFarFieldOperator<'a> {
    fts: FarFieldOperator<'a>,
    x6: RefCell<Vec<f64>>,
    y6: RefCell<Vec<f64>>,
}

impl LinearOperator for FtFarFieldOperator<'_> {
    fn dim(&self) -> usize {
        RIGID_DOF * self.fts.ff.len()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        let (mut x6, mut y6) = (self.x6.borrow_mut(), self.y6.borrow_mut());
        let n = self.fts.ff.len();
        for p in 0..n {
            x6[DOF * p..DOF * p + RIGID_DOF].copy_from_slice(&x[RIGID_DOF * p..RIGID_DOF * p + RIGID_DOF]);
        }
        self.fts.apply(&x6, &mut y6);
        for p in 0..n {
            y[RIGID_DOF * p..RIGID_DOF * p + RIGID_DOF].copy_from_slice(&y6[DOF * p..DOF * p + RIGID_DOF]);
        }
    }
}

/// How a [`FastPlan`] starts the first solve (imposed flow on) of a configuration from the
/// far-field forces `λ` of the earlier configurations. Later solves of one configuration (the
/// contact problem's) always start from that configuration's own earlier solves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WarmStart {
    /// From `λ = 0`.
    Cold,
    /// From the latest configuration's `λ`.
    Previous,
    /// Linear extrapolation in time from the two latest configurations (the latest alone when
    /// their times coincide or the extrapolation would reach beyond twice their spacing).
    #[default]
    Linear,
    /// Quadratic (Lagrange) extrapolation from the three latest, linear when the weights of the
    /// three exceed 10 in sum of magnitudes (close or distant times).
    Quadratic,
}

/// The far-field forces of the latest configurations of a plan, with their times (oldest
/// first, at most three).
#[derive(Default)]
struct WarmHistory {
    points: Vec<(f64, Vec<f64>)>,
}

impl WarmHistory {
    /// The initial `λ` (`len` entries) for a configuration at `time`.
    fn guess(&self, time: f64, mode: WarmStart, len: usize) -> Option<Vec<f64>> {
        let (t1, l1) = self.points.last()?;
        if mode == WarmStart::Cold || l1.len() != len || self.points.iter().any(|p| p.1.len() != len) {
            return None;
        }
        if let (WarmStart::Quadratic, [.., (ta, la), (tb, lb), (tc, lc)]) = (mode, self.points.as_slice()) {
            let w = [
                (time - tb) * (time - tc) / ((ta - tb) * (ta - tc)),
                (time - ta) * (time - tc) / ((tb - ta) * (tb - tc)),
                (time - ta) * (time - tb) / ((tc - ta) * (tc - tb)),
            ];
            if w.iter().all(|v| v.is_finite()) && w.iter().map(|v| v.abs()).sum::<f64>() <= 10.0 {
                return Some((0..len).map(|i| w[0] * la[i] + w[1] * lb[i] + w[2] * lc[i]).collect());
            }
        }
        if let (WarmStart::Linear | WarmStart::Quadratic, [.., (t0, l0), _]) = (mode, self.points.as_slice()) {
            let w = (time - t1) / (t1 - t0);
            if w.is_finite() && w.abs() <= 2.0 {
                return Some(l1.iter().zip(l0).map(|(b, a)| b + w * (b - a)).collect());
            }
        }
        Some(l1.clone())
    }

    /// Keeps `lam` as the configuration at `time` (replacing one at the same time).
    fn record(&mut self, time: f64, lam: &[f64]) {
        if let Some(last) = self.points.last_mut() {
            if last.0.to_bits() == time.to_bits() {
                last.1.clear();
                last.1.extend_from_slice(lam);
                return;
            }
        }
        self.points.push((time, lam.to_vec()));
        if self.points.len() > 3 {
            self.points.remove(0);
        }
    }
}

/// Default relative accuracy of a fast solve (scene key `hydrodynamics.tolerance`).
pub const DEFAULT_TOLERANCE: f64 = 1e-4;

/// Settings of the fast solver (scene table `[hydrodynamics]`), validated once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FastSettings {
    /// Relative accuracy of the *solution* (velocities and stresslets against the dense
    /// reference, 2-norm): the far field is built for `FAR_FIELD_SHARE · tolerance` and GMRES
    /// run to `KRYLOV_SHARE · tolerance`; measured errors are 0.1–0.5 `tolerance`. In (0, 1);
    /// default [`DEFAULT_TOLERANCE`].
    pub tolerance: f64,
    /// Ewald splitting parameter ξ of the mesh far field, in units of `1/a` (scene key
    /// `ewald_xi`); `None`: `0.35 √(c/0.4)` at area fraction `c`
    /// ([`crate::farfield::fast::XI_REFERENCE`]), the mesh then from the tolerance. Changes the
    /// cost split between real and wave space, not the accuracy target.
    pub ewald_xi: Option<f64>,
}

impl Default for FastSettings {
    fn default() -> Self {
        Self { tolerance: DEFAULT_TOLERANCE, ewald_xi: None }
    }
}

impl FastSettings {
    /// Checks the tolerance (in (0, 1)) and `ewald_xi` (positive, finite).
    pub fn new(tolerance: f64, ewald_xi: Option<f64>) -> Result<Self, InputError> {
        // below 1e-14 a relative residual is round-off: GMRES would iterate to its cap
        if !(tolerance.is_finite() && (1e-14..1.0).contains(&tolerance)) {
            return Err(InputError::new("tolerance", format!("must lie in [1e-14, 1), got {tolerance}")));
        }
        super::dense::check_ewald_xi(ewald_xi)?;
        Ok(Self { tolerance, ewald_xi })
    }
}

/// What a fast far field would cost, estimated from its resolved parameters before anything is
/// allocated (lengths in radii).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshCost {
    /// The splitting parameter ξ (1/a).
    pub xi: f64,
    /// Real-space cut-off `r_c` (radii).
    pub real_cutoff: f64,
    /// Mesh points `M₁ M₂`.
    pub mesh_points: f64,
    /// Mesh points along each reduced basis vector, `[M₁, M₂]`.
    pub mesh: [usize; 2],
    /// Real-space pair images within `r_c` (≈ `N²π r_c²/2A + N`), each stored as a block.
    pub pair_images: f64,
    /// Candidates of the kept neighbour list: pair images within `r_c` + the skin (none at skin
    /// 0, where no list is kept).
    pub candidates: f64,
    /// Bytes: the mesh (six interleaved real fields, 48 bytes a point, and six transposed half
    /// spectra of the retained columns, 16 bytes an entry) and its mode table (56 bytes a
    /// retained mode: six scaled radial values and the indices), per particle its window
    /// weights and mesh-order buffers (and a 24-byte `f32` copy of the sources in `f32` mode),
    /// per pair image its stored block (64 bytes with the entries and direction in `f32` at
    /// far-field tolerances ≥ [`crate::farfield::fast::SINGLE_PRECISION_TOLERANCE`], else 120)
    /// and per candidate 16 bytes (twice while the list is collected), and the real-space
    /// tables on `[2, r_c]` ([`crate::farfield::fast::real_space_table_bytes`]).
    pub bytes: f64,
    /// Whether ξ was given (`ewald_xi`) rather than chosen from the tolerance and the cell:
    /// what a refusal blames.
    pub xi_given: bool,
}

/// Largest memory a fast far field may need: 8 GB (a 10⁶-sphere far field at c = 0.4, tol 1e-4,
/// docs/performance.md "Memory").
pub const MAX_FAST_BYTES: f64 = 8e9;
/// Largest mesh: 2²⁴ points (16.8 million).
pub const MAX_MESH_POINTS: f64 = 16_777_216.0;

impl MeshCost {
    /// The estimate for `n` particles in `lattice` (radii) with the far-field parameters `params`.
    pub fn estimate(lattice: &crate::lattice::Lattice, n: usize, params: &FastParameters) -> Self {
        let r = params.resolve(n, lattice);
        let area = lattice.area();
        let nf = n as f64;
        let mesh_points = r.mesh[0] as f64 * r.mesh[1] as f64;
        let images = |radius: f64| nf * nf * std::f64::consts::PI * radius * radius / (2.0 * area) + nf;
        let pair_images = images(r.real_cutoff);
        let skin = params.skin.max(0.0);
        let candidates = if skin > 0.0 { images(r.real_cutoff + skin) } else { 0.0 };
        // retained columns of the half spectra: n₁ = 0 … ⌊k_max |b₁|/2π⌋
        let b1 = lattice.reduced().basis().0;
        let used1 =
            (r.wave_cutoff * (b1[0] * b1[0] + b1[1] * b1[1]).sqrt() / (2.0 * std::f64::consts::PI)).floor() + 1.0;
        let mesh = mesh_points * 48.0 + used1.min(r.mesh[0] as f64) * r.mesh[1] as f64 * 6.0 * 16.0;
        // the mode table: the half disc |k| < k_max (k_max² A/8π modes), 56 bytes a mode (six
        // scaled radial values and (n₁, n₂); the block is assembled in the multiply)
        let modes = r.wave_cutoff * r.wave_cutoff * area / (8.0 * std::f64::consts::PI) * 56.0;
        let single = params.tolerance >= crate::farfield::fast::SINGLE_PRECISION_TOLERANCE;
        // per particle: 2w window weights, window starts, order and rank, the six values (and
        // their f32 copy for the f32 pair kernel)
        let particles = nf * (16.0 * r.window_width as f64 + 16.0 + 8.0 + 48.0 + if single { 24.0 } else { 0.0 });
        // a stored pair image: 12 entries + direction and indices (64 bytes in f32, 120 in f64)
        // (measured: 1.6 GB for 1.8e7 images with their candidates)
        let pair = if single { 64.0 } else { 120.0 };
        // a candidate: 16 bytes, twice while the list is collected (measured at N = 10⁶, skin 1:
        // 3.88 GB, skin 0: 3.18 GB)
        // the real-space tables on [2, r_c]: r_c grows with the side of a dilute cell
        let tables = crate::farfield::fast::real_space_table_bytes(r.real_cutoff, single);
        let bytes = mesh + modes + particles + pair_images * pair + candidates * 32.0 + tables;
        let xi_given = params.xi.is_some();
        Self {
            xi: r.xi,
            real_cutoff: r.real_cutoff,
            mesh_points,
            mesh: r.mesh,
            pair_images,
            candidates,
            bytes,
            xi_given,
        }
    }

    /// Refuses a far field too large for memory, with the estimate, and a cell so elongated
    /// that its mesh is longer than 65 533 points (the mode table's `i16` indices) along one side.
    pub fn check(&self) -> Result<(), InputError> {
        let side = crate::mesh::spectral::MAX_MESH_SIDE;
        if self.mesh[0].max(self.mesh[1]) > side {
            return Err(InputError::new(
                "domain",
                format!(
                    "is too elongated for the fast solver: its mesh would be {} × {} points, at most {side} along \
                     a side; use a cell closer to square or method = \"dense\"",
                    self.mesh[0], self.mesh[1]
                ),
            ));
        }
        if self.mesh_points > MAX_MESH_POINTS || self.bytes > MAX_FAST_BYTES || !self.bytes.is_finite() {
            let cost = format!(
                "mesh of {:.3e} points (at most {MAX_MESH_POINTS:e}), {:.3e} real-space pair images within r_c = {:.4e} a, \
                 about {:.3e} GB (at most {:.0} GB)",
                self.mesh_points,
                self.pair_images,
                self.real_cutoff,
                self.bytes / 1e9,
                MAX_FAST_BYTES / 1e9
            );
            return Err(if self.xi_given {
                InputError::new(
                    "ewald_xi",
                    format!(
                        "= {} (1/a) makes the fast far field too large for this cell: {cost}; leave ewald_xi out \
                         (chosen from the tolerance) or choose one nearer 0.35",
                        self.xi
                    ),
                )
            } else {
                InputError::new(
                    "domain",
                    format!(
                        "is too large for its spheres for the fast far field (ξ = {:.3e}/a chosen for its area fraction): \
                         {cost}; use a smaller cell, more spheres, or method = \"dense\"",
                        self.xi
                    ),
                )
            });
        }
        Ok(())
    }
}

/// The accelerated solver (periodic domains, FTS or FT level).
#[derive(Clone, Debug)]
pub struct FastSolver {
    settings: FastSettings,
    lubrication: Option<LubricationParameters>,
    preconditioning: Preconditioning,
    warm_start: WarmStart,
    reuse: bool,
    near_reuse: bool,
}

/// Where the time of one fast solve went, and how the Krylov solve went.
#[derive(Clone, Debug)]
pub struct FastReport {
    /// Building (or, in a plan, updating) the mesh far field (s).
    pub far_field_setup: f64,
    /// Building the lubrication matrix (s).
    pub near_field_setup: f64,
    /// The whole preconditioned Krylov solve, factorisation included (s).
    pub krylov_seconds: f64,
    /// Assembling and factorising the near-field Schur block `S` (s).
    pub factorisation_seconds: f64,
    /// The GMRES iterations and the recovery of the far-field velocities at their end (s), of which
    pub iteration_seconds: f64,
    /// far-field applications (s) and
    pub iteration_far_field_seconds: f64,
    /// near-field products and Schur solves (s).
    pub iteration_near_field_seconds: f64,
    /// GMRES iterations and residuals.
    pub krylov: KrylovReport,
    /// How the near-field Schur block of the preconditioner was solved.
    pub schur: SchurSolver,
    /// Time of one far-field application (s): the mean over the solve's applies.
    pub apply_seconds: f64,
    /// Of which the FFTs of the wave-space part (s, the mean over the same applies).
    pub apply_fft_seconds: f64,
    /// The wave-space mesh (points along the two lattice vectors).
    pub mesh: [usize; 2],
}

impl FastSolver {
    /// A fast solver with relative accuracy `tolerance` (e.g. `1e-4`; [`FastSettings::tolerance`]).
    pub fn new(tolerance: f64) -> Result<Self, InputError> {
        FastSettings::new(tolerance, None).map(Self::from_settings)
    }

    /// A fast solver with validated settings, far field only.
    pub fn from_settings(settings: FastSettings) -> Self {
        Self {
            settings,
            lubrication: None,
            preconditioning: Preconditioning::SparseCholesky,
            warm_start: WarmStart::default(),
            reuse: true,
            near_reuse: true,
        }
    }

    /// Chooses the force-form preconditioner (default: sparse Cholesky of the Schur block `S`).
    pub fn with_preconditioning(mut self, p: Preconditioning) -> Self {
        self.preconditioning = p;
        self
    }

    /// Chooses how a [`FastPlan`] warm-starts each configuration (default [`WarmStart::Linear`]).
    pub fn with_warm_start(mut self, w: WarmStart) -> Self {
        self.warm_start = w;
        self
    }

    /// With `false`, a [`FastPlan`] builds the far field afresh at every update (tables, mesh,
    /// neighbour list: the work of a one-off [`HydrodynamicSolver::prepare`]); for comparisons
    /// (`monolayer-sd bench --run`). Default `true`.
    pub fn with_reuse(mut self, reuse: bool) -> Self {
        self.reuse = reuse;
        self
    }

    /// With `false`, a [`FastPlan`] that reuses its far field still builds the near field's
    /// pair list and the symbolic factorisation of its Schur block afresh at every update; for
    /// comparisons (`monolayer-sd bench --run`). Default
    /// `true`: the lubrication pair list is kept within a skin ([`NearPairList`]) and the
    /// symbolic factorisation while its pattern holds every block of `S`
    /// ([`super::force_form::ForceFormPlan::with_cache`]).
    pub fn with_near_field_reuse(mut self, reuse: bool) -> Self {
        self.near_reuse = reuse;
        self
    }

    /// Adds the exact near field.
    pub fn with_lubrication(mut self, params: LubricationParameters) -> Self {
        self.lubrication = Some(params);
        self
    }
}

/// A value owned by a prepared problem (one-off [`HydrodynamicSolver::prepare`]) or borrowed
/// from the [`FastPlan`] that prepared it.
enum Held<'p, T> {
    Own(T),
    Lent(&'p T),
}

impl<T> std::ops::Deref for Held<'_, T> {
    type Target = T;
    fn deref(&self) -> &T {
        match self {
            Held::Own(t) => t,
            Held::Lent(t) => t,
        }
    }
}

/// What a problem prepared by a [`FastPlan`] hands back to it.
struct Carry<'p> {
    history: &'p RefCell<WarmHistory>,
    mode: WarmStart,
    time: f64,
    timings: &'p Cell<PlanTimings>,
}

/// A configuration prepared by [`FastSolver`]: the mesh far field, the near-field matrix and the
/// factorised preconditioner, reused by every load case.
pub struct FastProblem<'s> {
    suspension: &'s Suspension,
    far_field: Held<'s, FastFarField>,
    scratch: Held<'s, RefCell<FarFieldScratch>>,
    timing: Cell<ApplyTally>,
    near_field: Option<LubricationMatrix>,
    plan: ForceFormPlan,
    tolerance: f64,
    far_field_setup: f64,
    near_field_setup: f64,
    /// Far-field forces of the latest solve with the flow on and of the latest without: the
    /// warm start of the next solve (linearity: a solve with the flow and loads `F + f` starts
    /// from their sum). Filled only by this configuration's own solves, in their order, so the
    /// answers stay a function of the configuration and the sequence of load cases.
    warm: RefCell<[Option<Vec<f64>>; 2]>,
    carry: Option<Carry<'s>>,
}

impl FastProblem<'_> {
    /// The initial far-field forces of the next solve (see `warm`; the first solve with the flow
    /// from the plan's earlier configurations).
    fn initial_guess(&self, with_flow: bool, len: usize) -> Option<Vec<f64>> {
        let w = self.warm.borrow();
        match (with_flow, &w[0], &w[1]) {
            (true, Some(a), Some(b)) => Some(a.iter().zip(b).map(|(x, y)| x + y).collect()),
            (true, Some(a), None) => Some(a.clone()),
            (true, None, None) => self.carry.as_ref().and_then(|c| c.history.borrow().guess(c.time, c.mode, len)),
            (false, _, Some(b)) => Some(b.clone()),
            _ => None,
        }
    }

    /// Calls `f` with the far field `M∞` at the suspension's level: the FTS operator (`6N`), or
    /// its FT block (`3N`, [`FtFarFieldOperator`]).
    fn with_far_field<R>(&self, f: impl FnOnce(&dyn LinearOperator) -> R) -> R {
        let op = FarFieldOperator { ff: &self.far_field, scratch: &self.scratch, timing: &self.timing };
        if self.suspension.level() == HydrodynamicLevel::FTS {
            f(&op)
        } else {
            let n = self.suspension.len();
            f(&FtFarFieldOperator {
                fts: op,
                x6: RefCell::new(vec![0.0; DOF * n]),
                y6: RefCell::new(vec![0.0; DOF * n]),
            })
        }
    }

    /// Refuses a GMRES solve that stopped short of its share of the tolerance.
    fn converged(&self, krylov: &KrylovReport) -> Result<(), SolveError> {
        if krylov.converged {
            return Ok(());
        }
        Err(SolveError::NotConverged(format!(
            "GMRES stopped after {} iterations at relative residual {:.2e} (asked {:.1e})",
            krylov.iterations,
            krylov.relative_residual,
            KRYLOV_SHARE * self.tolerance
        )))
    }

    /// One load case (as [`PreparedProblem::solve`]) with the timings and the Krylov report.
    pub fn solve_with_report(
        &self,
        forces: &[[f64; 2]],
        torques: &[f64],
        with_flow: bool,
    ) -> Result<(Solution, FastReport), SolveError> {
        let s = self.suspension;
        let loads = reduced(s, forces, torques)?;
        let near = self.near_field.as_ref().map(|r| r as &dyn NearFieldBlocks);
        let fts = s.level() == HydrodynamicLevel::FTS;
        let d = if fts { DOF } else { RIGID_DOF };
        let t0 = Instant::now();
        let first_with_flow = with_flow && self.warm.borrow()[0].is_none();
        let guess = self.initial_guess(with_flow, d * s.len());
        self.timing.set(ApplyTally::default());
        // FT: no stresslets, and the imposed strain does not enter (as in the dense FT solve)
        let e = if fts && with_flow { s.flow().strain_rate().components() } else { [0.0; 3] };
        let sol = self.with_far_field(|op| self.plan.solve(op, near, &loads, e, guess.as_deref()))?;
        let solve_seconds = t0.elapsed().as_secs_f64();
        let krylov_seconds = solve_seconds + self.plan.factorisation_seconds;
        if let Some(c) = &self.carry {
            let mut t = c.timings.get();
            t.solves += 1;
            t.iterations += sol.iteration_seconds;
            t.solve_other += solve_seconds - sol.iteration_seconds;
            t.krylov_iterations += sol.krylov.iterations as u64;
            c.timings.set(t);
        }
        self.converged(&sol.krylov)?;
        if let (Some(c), true) = (&self.carry, first_with_flow) {
            c.history.borrow_mut().record(c.time, &sol.far_field_forces);
        }
        self.warm.borrow_mut()[usize::from(!with_flow)] = Some(sol.far_field_forces.clone());
        let timing = self.timing.get();
        let report = FastReport {
            far_field_setup: self.far_field_setup,
            near_field_setup: self.near_field_setup,
            krylov_seconds,
            apply_seconds: timing.total / f64::from(timing.applies.max(1)),
            apply_fft_seconds: timing.fft / f64::from(timing.applies.max(1)),
            mesh: self.far_field.mesh_size(),
            factorisation_seconds: sol.factorisation_seconds,
            iteration_seconds: sol.iteration_seconds,
            iteration_far_field_seconds: sol.far_field_seconds,
            iteration_near_field_seconds: sol.near_field_seconds,
            krylov: sol.krylov.clone(),
            schur: sol.schur.clone(),
        };
        let stresslets = if fts { Some(sol.stresslets_on_fluid.as_slice()) } else { None };
        Ok((physical_solution_in(s, &sol.velocities, stresslets, with_flow)?, report))
    }
}

impl PreparedProblem for FastProblem<'_> {
    fn solve(&self, forces: &[[f64; 2]], torques: &[f64], with_flow: bool) -> Result<Solution, SolveError> {
        self.solve_with_report(forces, torques, with_flow).map(|(sol, _)| sol)
    }

    fn operators(&self) -> Option<&dyn ResistanceOperators> {
        Some(self)
    }
}

impl ResistanceOperators for FastProblem<'_> {
    fn particles(&self) -> usize {
        self.suspension.len()
    }

    fn unknowns(&self) -> usize {
        if self.suspension.level() == HydrodynamicLevel::FTS {
            DOF
        } else {
            RIGID_DOF
        }
    }

    fn far_field(&self, x: &[f64], y: &mut [f64]) {
        self.with_far_field(|op| op.apply(x, y));
    }

    fn near_field(&self) -> Option<&LubricationMatrix> {
        self.near_field.as_ref()
    }

    fn solve_rhs(&self, rhs: Vec<f64>) -> Result<super::force_form::ForceFormSolution, SolveError> {
        let near = self.near_field.as_ref().map(|r| r as &dyn NearFieldBlocks);
        let sol = self.with_far_field(|op| self.plan.solve_rhs(op, near, rhs, None))?;
        self.converged(&sol.krylov)?;
        Ok(sol)
    }

    fn tolerance(&self) -> f64 {
        self.tolerance
    }

    fn far_field_real(&self, x: &[f64], y: &mut [f64]) {
        let ff: &FastFarField = &self.far_field;
        let mut scratch = self.scratch.borrow_mut();
        if self.suspension.level() == HydrodynamicLevel::FTS {
            ff.apply_real_with(x, y, &mut scratch);
            return;
        }
        let n = self.suspension.len();
        let (mut x6, mut y6) = (vec![0.0; DOF * n], vec![0.0; DOF * n]);
        for p in 0..n {
            x6[DOF * p..DOF * p + RIGID_DOF].copy_from_slice(&x[RIGID_DOF * p..RIGID_DOF * (p + 1)]);
        }
        ff.apply_real_with(&x6, &mut y6, &mut scratch);
        for p in 0..n {
            y[RIGID_DOF * p..RIGID_DOF * (p + 1)].copy_from_slice(&y6[DOF * p..DOF * p + RIGID_DOF]);
        }
    }

    fn wave_roots(&self) -> WaveRoots {
        self.far_field.wave_roots()
    }

    fn wave_normals(&self) -> usize {
        self.far_field.wave_normals()
    }

    fn wave_sample_add(&self, roots: &WaveRoots, normals: &[f64], y: &mut [f64]) {
        let ff: &FastFarField = &self.far_field;
        let mut scratch = self.scratch.borrow_mut();
        let n = self.suspension.len();
        let mut y6 = vec![0.0; DOF * n];
        ff.wave_sample_add(roots, normals, &mut y6, &mut scratch);
        let d = self.unknowns();
        for p in 0..n {
            for q in 0..d {
                y[d * p + q] += y6[DOF * p + q];
            }
        }
    }
}

impl HydrodynamicSolver for FastSolver {
    fn name(&self) -> &'static str {
        "fast"
    }

    fn prepare<'s>(&'s self, s: &'s Suspension) -> Result<Box<dyn PreparedProblem + 's>, SolveError> {
        Ok(Box::new(self.prepare_fast(s)?))
    }

    fn plan(&self) -> Box<dyn SolverPlan + '_> {
        Box::new(self.fast_plan())
    }
}

/// The positions (radii) and the cell (radii) of `s`, or the error of a free-space suspension.
fn reduced_configuration(s: &Suspension) -> Result<(Vec<[f64; 2]>, Lattice), SolveError> {
    let lattice = match s.domain() {
        Domain::Periodic(l) => l.scaled(1.0 / s.radius()),
        Domain::Unbounded => {
            return Err(InputError::new(
                "hydrodynamics.method",
                "= \"fast\" needs a periodic domain (its far field is a particle-mesh Ewald sum); use \"dense\" in free space",
            )
            .into())
        }
    };
    let a = s.radius();
    Ok((s.positions().iter().map(|p| [p[0] / a, p[1] / a]).collect(), lattice))
}

impl FastSolver {
    /// A plan for a sequence of configurations ([`HydrodynamicSolver::plan`] with the concrete
    /// type).
    pub fn fast_plan(&self) -> FastPlan<'_> {
        FastPlan {
            solver: self,
            far_field: None,
            scratch: RefCell::new(FarFieldScratch::default()),
            history: RefCell::new(WarmHistory::default()),
            schur_cache: SchurCache::default(),
            near_list: None,
            near_list_builds: 0,
            timings: Cell::new(PlanTimings::default()),
        }
    }

    /// A new far field for `pos` in `lattice` (radii), its cost checked first. `kept`: it will
    /// be updated in place for later configurations (a plan's), so it keeps its neighbour list
    /// within the default skin; a one-off solve's keeps none (skin 0: the pairs are searched and
    /// written directly, the same operator — tests/fast_farfield.rs
    /// `no_skin_gives_the_same_operator_as_a_kept_list` — with 0.7 GB less at N = 10⁶).
    fn far_field(&self, pos: &[[f64; 2]], lattice: &Lattice, kept: bool) -> Result<FastFarField, SolveError> {
        let mut params = FastParameters::from_tolerance(FAR_FIELD_SHARE * self.settings.tolerance);
        params.xi = self.settings.ewald_xi;
        if !kept {
            params.skin = 0.0;
        }
        MeshCost::estimate(lattice, pos.len(), &params).check()?;
        Ok(FastFarField::new(pos, lattice, params))
    }

    /// The near field of `pos` (radii) with its build time, and the factorised force-form plan.
    fn near_field(
        &self,
        s: &Suspension,
        pos: &[[f64; 2]],
        lattice: &Lattice,
        list: Option<&mut Option<NearPairList>>,
        cache: Option<&mut SchurCache>,
    ) -> Result<(Option<LubricationMatrix>, f64, ForceFormPlan), SolveError> {
        let t0 = Instant::now();
        let near_field = match (&self.lubrication, list) {
            (Some(p), Some(list)) => {
                let list = list.get_or_insert_with(|| NearPairList::new(p.cutoff(), DEFAULT_NEAR_SKIN));
                let pairs = list.pairs(pos, lattice);
                Some(LubricationMatrix::from_pairs(pos.len(), &pairs, p)?)
            }
            (Some(p), None) => Some(LubricationMatrix::new(pos, &Domain::Periodic(*lattice), p)?),
            (None, _) => None,
        };
        let near_field_setup = t0.elapsed().as_secs_f64();
        let options = ForceFormOptions {
            krylov: KrylovOptions { tol: KRYLOV_SHARE * self.settings.tolerance, ..ForceFormOptions::default().krylov },
            preconditioning: self.preconditioning,
            ..ForceFormOptions::default()
        };
        let d = if s.level() == HydrodynamicLevel::FTS { DOF } else { RIGID_DOF };
        let plan = ForceFormPlan::with_cache(
            s.len(),
            d,
            near_field.as_ref().map(|r| r as &dyn NearFieldBlocks),
            &options,
            cache,
        )?;
        Ok((near_field, near_field_setup, plan))
    }

    /// Prepares the configuration of `s` on its own ([`HydrodynamicSolver::prepare`] with the
    /// concrete type: everything built afresh, cold start).
    pub fn prepare_fast<'s>(&self, s: &'s Suspension) -> Result<FastProblem<'s>, SolveError> {
        let (pos, lattice) = reduced_configuration(s)?;
        let t0 = Instant::now();
        let far_field = self.far_field(&pos, &lattice, false)?;
        let far_field_setup = t0.elapsed().as_secs_f64();
        let (near_field, near_field_setup, plan) =
            self.near_field(s, &pos, &lattice, None, Some(&mut SchurCache::with_margin(1.0)))?;
        Ok(FastProblem {
            suspension: s,
            far_field: Held::Own(far_field),
            scratch: Held::Own(RefCell::new(FarFieldScratch::default())),
            timing: Cell::new(ApplyTally::default()),
            near_field,
            plan,
            tolerance: self.settings.tolerance,
            far_field_setup,
            near_field_setup,
            warm: RefCell::new([None, None]),
            carry: None,
        })
    }

    /// [`HydrodynamicSolver::solve`] with timings and the Krylov report.
    pub fn solve_with_report(&self, s: &Suspension) -> Result<(Solution, FastReport), SolveError> {
        self.prepare_fast(s)?.solve_with_report(s.forces(), s.torques(), true)
    }
}

/// The fast solver's plan over a sequence of configurations of one suspension
/// ([`SolverPlan`]): the far field is made at the first update and then only updated
/// ([`FastFarField::update_positions`]: tables, mesh and FFT plans kept, the neighbour list kept
/// within its skin), its buffers are reused, and the first solve of each configuration starts
/// from the earlier configurations' far-field forces ([`WarmStart`]). The near field is evaluated
/// afresh each time from a pair list kept within [`DEFAULT_NEAR_SKIN`], and its Schur block
/// factorised reusing the symbolic factorisation while its pattern holds it ([`SchurCache`];
/// round-off changes only, see [`FastSolver::with_near_field_reuse`]). Everything is deterministic: the same sequence of
/// updates and solves after [`SolverPlan::reset`] (or from a new plan) gives the same bits.
pub struct FastPlan<'a> {
    solver: &'a FastSolver,
    far_field: Option<FastFarField>,
    scratch: RefCell<FarFieldScratch>,
    history: RefCell<WarmHistory>,
    schur_cache: SchurCache,
    near_list: Option<NearPairList>,
    /// Builds of the lubrication pair lists dropped by resets.
    near_list_builds: u64,
    timings: Cell<PlanTimings>,
}

impl FastPlan<'_> {
    /// The configuration `s` at `time` prepared ([`SolverPlan::update`] with the concrete type).
    pub fn problem<'p>(&'p mut self, s: &'p Suspension, time: f64) -> Result<FastProblem<'p>, SolveError> {
        let (pos, lattice) = reduced_configuration(s)?;
        let t0 = Instant::now();
        let mut timings = self.timings.get();
        let reuse = self.solver.reuse;
        let same = |ff: &FastFarField| {
            reuse && ff.len() == pos.len() && (ff.lattice().area() - lattice.area()).abs() <= 1e-9 * lattice.area()
        };
        let builds_before = match self.far_field.as_mut().filter(|ff| same(ff)) {
            Some(ff) => {
                let b = ff.neighbour_list_builds();
                ff.update_positions(&pos, &lattice);
                b
            }
            None => {
                self.far_field = Some(self.solver.far_field(&pos, &lattice, true)?);
                self.history.borrow_mut().points.clear();
                0
            }
        };
        let far_field = self.far_field.as_ref().expect("made above");
        timings.neighbour_list_builds += (far_field.neighbour_list_builds() - builds_before) as u64;
        let far_field_setup = t0.elapsed().as_secs_f64();
        let mut one_off = SchurCache::with_margin(1.0);
        let (list, cache) = match (reuse, self.solver.near_reuse) {
            (true, true) => (Some(&mut self.near_list), Some(&mut self.schur_cache)),
            (false, _) => (None, Some(&mut one_off)), // as a one-off `prepare`
            (true, false) => (None, None),            // triplets, a new symbolic factorisation
        };
        let (near_field, near_field_setup, plan) = self.solver.near_field(s, &pos, &lattice, list, cache)?;
        timings.schur_symbolic_builds = self.schur_cache.symbolic_builds;
        timings.near_list_builds = self.near_list_builds + self.near_list.as_ref().map_or(0, |l| l.builds());
        timings.updates += 1;
        timings.far_field_setup += far_field_setup;
        timings.near_field_setup += near_field_setup;
        timings.factorisation += plan.factorisation_seconds;
        self.timings.set(timings);
        Ok(FastProblem {
            suspension: s,
            far_field: Held::Lent(far_field),
            scratch: Held::Lent(&self.scratch),
            timing: Cell::new(ApplyTally::default()),
            near_field,
            plan,
            tolerance: self.solver.settings.tolerance,
            far_field_setup,
            near_field_setup,
            warm: RefCell::new([None, None]),
            carry: Some(Carry { history: &self.history, mode: self.solver.warm_start, time, timings: &self.timings }),
        })
    }
}

impl SolverPlan for FastPlan<'_> {
    fn update<'p>(&'p mut self, s: &'p Suspension, time: f64) -> Result<Box<dyn PreparedProblem + 'p>, SolveError> {
        Ok(Box::new(self.problem(s, time)?))
    }

    fn reset(&mut self) {
        self.far_field = None;
        self.history.borrow_mut().points.clear();
        self.schur_cache.clear();
        self.near_list_builds += self.near_list.take().map_or(0, |l| l.builds());
    }

    fn timings(&self) -> PlanTimings {
        self.timings.get()
    }
}
