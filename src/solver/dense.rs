//! Dense Stokesian Dynamics: the explicit far-field grand mobility `M∞` (free-space pairs or the
//! quasi-2D Ewald sum), factorised by Cholesky (faer).
//!
//! Two formulations give the same answer without a near field and are both kept:
//!
//! * **mobility** (`(U − u∞, Ω − Ω∞, −E∞) = M∞ (F, T, S)`): the stresslets follow from the SPD
//!   block `M_SS S = −E∞ − M_SF (F, T)`, then the velocities from the rigid rows;
//! * **resistance** (`R = M∞⁻¹ + R_nf`, Durlofsky, Brady & Bossis 1987) with an optional
//!   near-field matrix `R_nf` (added by [`DenseSolver::with_near_field`]):
//!   `R_UU v = F + R_UE E∞`, `S = R_SU v − R_SE E∞` with `v = (U − u∞, Ω − Ω∞)`, solved without
//!   forming `M∞⁻¹`, as the one mixed system `M∞ (F, S) = (I + M∞ R_nf)(v, −E∞)` for `(v, S)`
//!   (one LU of `6N × 6N`, a third of the flops of the explicit inverse).
//!
//! Internally units are `a = μ = 1`: generalised forces `(F/μa², T/μa³, S/μa³)` and velocities
//! `(U/a, Ω, E)` (both 1/time), positions in radii.

use super::{physical_solution_in, reduced, HydrodynamicSolver, PreparedProblem, Solution};
use crate::error::SolveError;
use crate::farfield::ewald::{EwaldParameters, QuasiTwoDEwald};
use crate::farfield::FarFieldMobility;
use crate::lubrication::{LubricationMatrix, LubricationParameters};
use crate::sector::{DOF, RIGID_DOF};
use crate::system::Domain;
use crate::system::{HydrodynamicLevel, Suspension};
use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use std::time::Instant;

/// Which equivalent linear system the dense reference solves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Formulation {
    /// Solve with `M∞` directly (only without a near field).
    Mobility,
    /// Invert `M∞` explicitly and solve the resistance problem (required with a near field).
    Resistance,
}

/// A near-field correction in reduced units, `6N × 6N`, added to `M∞⁻¹`.
pub type NearFieldProvider = dyn Fn(&Suspension) -> Result<Mat<f64>, SolveError> + Sync;

/// Settings of the dense reference (scene table `[hydrodynamics]`), validated once.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct DenseSettings {
    /// Ewald splitting parameter ξ of the periodic sum, in units of `1/a` (scene key
    /// `ewald_xi`); `None`: the default `6/√(A/a²)` ([`EwaldParameters::for_lattice`]). The
    /// answer does not depend on it (to 1e-14); only the cost does.
    pub ewald_xi: Option<f64>,
}

impl DenseSettings {
    /// Checks `ewald_xi`: positive and finite when given.
    pub fn new(ewald_xi: Option<f64>) -> Result<Self, crate::error::InputError> {
        check_ewald_xi(ewald_xi)?;
        Ok(Self { ewald_xi })
    }
}

/// `ewald_xi` (units of `1/a`) must be positive and finite when given; shared by the dense and
/// fast settings, which read the same scene key.
pub(crate) fn check_ewald_xi(ewald_xi: Option<f64>) -> Result<(), crate::error::InputError> {
    match ewald_xi {
        Some(xi) if !(xi.is_finite() && xi > 0.0) => Err(crate::error::InputError::new(
            "ewald_xi",
            format!("is the Ewald splitting parameter in units of 1/a and must be positive and finite, got {xi}"),
        )),
        _ => Ok(()),
    }
}

/// What a periodic dense far field would cost, estimated before anything is allocated (lengths
/// in radii): the Ewald sum's real-space images per pair and reciprocal vectors, the terms of
/// the whole matrix and the memory it needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EwaldCost {
    /// The splitting parameter ξ (1/a) the estimate is for.
    pub xi: f64,
    /// Real-space images within `r_c` of one pair (≈ `π r_c²/A + 1`).
    pub images_per_pair: f64,
    /// Reciprocal vectors within `k_max` (≈ `k_max² A/4π`), each a 6×6 block kept in memory and
    /// a numerical `k_z` integral at set-up.
    pub wave_vectors: f64,
    /// Kernel evaluations of the whole matrix, `N(N+1)/2 · (images + wave vectors)`.
    pub terms: f64,
    /// Bytes: the wave-space blocks and the `6N × 6N` matrix (twice, for the factorisation).
    pub bytes: f64,
    /// Cell area (a²).
    pub area: f64,
}

/// Largest estimated set-up time of the dense Ewald sum accepted when ξ is given, as a multiple
/// of the estimate at the default ξ: 30 (and never less than [`EWALD_FLOOR_SECONDS`]). The
/// answer does not depend on ξ (to 1e-14), so a ξ that costs more than that buys nothing.
pub const MAX_EWALD_COST_RATIO: f64 = 30.0;
/// Set-up time (estimated seconds) any ξ may take whatever the default costs: 10 s.
pub const EWALD_FLOOR_SECONDS: f64 = 10.0;

impl EwaldCost {
    /// The estimate for `n` particles in `lattice` (radii) at splitting parameter `xi` (`None`:
    /// the default `6/√A`).
    pub fn estimate(lattice: &crate::lattice::Lattice, n: usize, xi: Option<f64>) -> Self {
        let params = match xi {
            Some(xi) => EwaldParameters::with_xi(xi),
            None => EwaldParameters::for_lattice(lattice),
        };
        let area = lattice.area();
        let images_per_pair = std::f64::consts::PI * params.real_cutoff.powi(2) / area + 1.0;
        let wave_vectors = params.wave_cutoff.powi(2) * area / (4.0 * std::f64::consts::PI);
        let n = n as f64;
        let terms = 0.5 * n * (n + 1.0) * (images_per_pair + wave_vectors);
        let bytes = wave_vectors * 576.0 + 2.0 * (6.0 * n).powi(2) * 8.0;
        Self { xi: params.xi, images_per_pair, wave_vectors, terms, bytes, area }
    }

    /// Estimated set-up seconds on two cores (measured on 16 spheres, A = 256a², with the exact
    /// real-space quadrature: about 55 µs a real-space pair image, 0.15–0.35 ms a reciprocal
    /// vector's `k_z` integral, 0.2 µs a pair's term of the wave sum). With the real-space
    /// functions tabulated and the wave sum on per-particle phases (docs/performance.md "Two-body
    /// table and dense reference") a pair image costs about 1 µs and a wave term about 15 ns:
    /// the estimate is a conservative upper bound, which keeps the limits on `ewald_xi` where
    /// the quadrature's costs put them.
    pub fn seconds(&self) -> f64 {
        let pairs = self.terms / (self.images_per_pair + self.wave_vectors);
        5.5e-5 * pairs * self.images_per_pair + 2.5e-4 * self.wave_vectors + 2e-7 * pairs * self.wave_vectors
    }

    /// Refuses a ξ whose Ewald sum would cost more than [`MAX_EWALD_COST_RATIO`] times the
    /// default's (and more than [`EWALD_FLOOR_SECONDS`]), or more memory than 4 GB, with the
    /// estimate. `default` is the estimate at the default ξ.
    pub fn check_against(&self, default: &EwaldCost) -> Result<(), crate::error::InputError> {
        let (t, t0) = (self.seconds(), default.seconds());
        if (t > MAX_EWALD_COST_RATIO * t0 && t > EWALD_FLOOR_SECONDS) || self.bytes > 4e9 || !t.is_finite() {
            return Err(crate::error::InputError::new(
                "ewald_xi",
                format!(
                    "= {} (1/a) makes the periodic sum too costly for this cell (area {:.4} a²): {:.3e} real-space \
                     images a pair and {:.3e} reciprocal vectors, about {t:.3e} s and {:.3e} GB to set up, against \
                     {t0:.2e} s at the default ξ = {:.4} (at most {MAX_EWALD_COST_RATIO}× that, or {EWALD_FLOOR_SECONDS} s); \
                     the answer does not depend on ξ, so leave it out or choose one nearer the default",
                    self.xi,
                    self.area,
                    self.images_per_pair,
                    self.wave_vectors,
                    self.bytes / 1e9,
                    default.xi
                ),
            ));
        }
        Ok(())
    }

    /// [`Self::check_against`] the default ξ of the same cell and particle number.
    pub fn check_for(
        lattice: &crate::lattice::Lattice,
        n: usize,
        xi: Option<f64>,
    ) -> Result<(), crate::error::InputError> {
        if xi.is_none() {
            return Ok(());
        }
        Self::estimate(lattice, n, xi).check_against(&Self::estimate(lattice, n, None))
    }
}

/// The dense O(N³) SD reference.
pub struct DenseSolver {
    formulation: Formulation,
    ewald_xi: Option<f64>,
    near_field: Option<Box<NearFieldProvider>>,
}

impl Default for DenseSolver {
    fn default() -> Self {
        Self::new()
    }
}

impl DenseSolver {
    /// Largest number of particles the dense reference accepts (a `6N × 6N` matrix:
    /// 2000 particles is 1.1 GB and minutes of factorisation).
    pub const MAX_PARTICLES: usize = 2000;

    /// The mobility formulation (exact without a near field) with the default Ewald ξ.
    pub fn new() -> Self {
        Self { formulation: Formulation::Mobility, ewald_xi: None, near_field: None }
    }

    /// Chooses the formulation.
    pub fn formulation(mut self, f: Formulation) -> Self {
        self.formulation = f;
        self
    }

    /// Overrides the Ewald splitting parameter ξ (in units of `1/a`).
    pub fn ewald_xi(mut self, xi: f64) -> Self {
        self.ewald_xi = Some(xi);
        self
    }

    /// Adds a near-field resistance `R_nf` (reduced units) to `M∞⁻¹`; forces the resistance
    /// formulation.
    pub fn with_near_field(mut self, provider: Box<NearFieldProvider>) -> Self {
        self.near_field = Some(provider);
        self.formulation = Formulation::Resistance;
        self
    }

    /// The far-field mobility of `s` in reduced units.
    pub fn far_field_matrix(&self, s: &Suspension) -> Mat<f64> {
        self.far_field_matrix_timed(s, &mut DensePhaseTimes::default())
    }

    fn far_field_matrix_timed(&self, s: &Suspension, times: &mut DensePhaseTimes) -> Mat<f64> {
        let a = s.radius();
        let pos: Vec<[f64; 2]> = s.positions().iter().map(|p| [p[0] / a, p[1] / a]).collect();
        match s.domain() {
            Domain::Unbounded => {
                let t = Instant::now();
                let m = FarFieldMobility::unbounded(&pos).into_matrix();
                times.real_space = t.elapsed().as_secs_f64();
                m
            }
            Domain::Periodic(l) => {
                let l = l.scaled(1.0 / a);
                let params = match self.ewald_xi {
                    Some(xi) => EwaldParameters::with_xi(xi),
                    None => EwaldParameters::for_lattice(&l),
                };
                let t = Instant::now();
                let ewald = QuasiTwoDEwald::new(l, params);
                times.ewald_setup = t.elapsed().as_secs_f64();
                let (m, at) = ewald.mobility_matrix(&pos);
                times.wave_space = at.wave_seconds;
                times.real_space = at.real_seconds;
                times.mirror = at.mirror_seconds;
                m
            }
        }
    }

    /// [`HydrodynamicSolver::prepare`] with the wall-clock times of its phases.
    pub fn prepare_timed<'s>(
        &'s self,
        s: &'s Suspension,
    ) -> Result<(Box<dyn PreparedProblem + 's>, DensePhaseTimes), SolveError> {
        let mut times = DensePhaseTimes::default();
        let p = self.prepare_into(s, &mut times)?;
        Ok((p, times))
    }
}

/// Wall-clock seconds of the phases of one dense prepare ([`DenseSolver::prepare_timed`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DensePhaseTimes {
    /// Ewald set-up: radial quadrature, real-space table, reciprocal-space blocks (periodic only).
    pub ewald_setup: f64,
    /// Wave-space sum of `M∞` over all pairs (periodic only).
    pub wave_space: f64,
    /// Real-space sum of `M∞` over all pair images (free space: all pair blocks).
    pub real_space: f64,
    /// Filling the lower triangle of `M∞` from the upper one (periodic only).
    pub mirror: f64,
    /// The Cholesky factor of `M_SS` (mobility formulation).
    pub inversion: f64,
    /// Building the near-field matrix `R_nf` (resistance formulation).
    pub near_field: f64,
    /// Resistance formulation: forming `[M∞_{·S} | −(I + M∞ R_nf)_{·U}]` and its LU.
    pub factorisation: f64,
}

impl DensePhaseTimes {
    /// The far-field assembly: set-up, wave space, real space and mirror.
    pub fn assembly(&self) -> f64 {
        self.ewald_setup + self.wave_space + self.real_space + self.mirror
    }
}

fn indices(n: usize, range: std::ops::Range<usize>) -> Vec<usize> {
    (0..n).flat_map(|a| range.clone().map(move |q| DOF * a + q)).collect()
}

fn sub(m: &Mat<f64>, rows: &[usize], cols: &[usize]) -> Mat<f64> {
    Mat::from_fn(rows.len(), cols.len(), |i, j| m[(rows[i], cols[j])])
}

/// How the dense reference solves one prepared configuration (reduced units).
enum DenseFactors {
    /// No near field, FT level: `v = M_UU f`.
    MobilityFt { m_uu: Mat<f64> },
    /// No near field, FTS: `M_SS s = −E∞ − M_SF f` (Cholesky of `M_SS`), `v = M_UF f + M_US s`.
    MobilityFts { m: Mat<f64>, llt: faer::linalg::solvers::Llt<f64> },
    /// Resistance `R = M∞⁻¹ + R_nf`, solved without the explicit inverse (see [`MixedSystem`]).
    Resistance(MixedSystem),
}

/// The resistance problem `(f, s) = (M∞⁻¹ + R_nf)(v, −E∞)` (known rigid loads `f` and strain,
/// unknown velocities `v` and stresslets `s`) multiplied through by `M∞`:
/// `M∞ (f, s) = (I + M∞ R_nf)(v, −E∞)`, i.e. with `P = M∞ R_nf`, `e′ = −E∞`,
///
/// ```text
/// [M∞_{·S} | −(I + P)_{·U}] (s, v) = e′ + M∞ (R_nf,{·S} e′ − f),
/// ```
///
/// one LU of a `6N × 6N` matrix (`2/3 (6N)³` flops) instead of the explicit inverse of `M∞`
/// (`2 (6N)³`) and an LU of `R_UU`. `R_nf` is block-sparse (one 6×6 block a pair within the
/// cut-off), so `P` costs `O(N² · neighbours)`. Mathematically the same as the inverse route
/// (Durlofsky, Brady & Bossis 1987); agrees with it to round-off times the condition number.
/// Indices are within the `D` unknowns (`6N` at FTS, `3N` at FT, where `S` is empty).
struct MixedSystem {
    /// `M∞` restricted to the `D` unknowns' rows and columns.
    m: Mat<f64>,
    lu: faer::linalg::solvers::PartialPivLu<f64>,
    /// Velocity unknowns (rigid indices) and stresslet unknowns (strain indices) within `D`.
    u: Vec<usize>,
    s: Vec<usize>,
    /// The non-zeros of the `S` columns of `R_nf`: `(row, value)` for each column of `s`.
    nf_s: Vec<Vec<(usize, f64)>>,
}

impl MixedSystem {
    fn new(m: Mat<f64>, nf: Option<&Mat<f64>>, u: Vec<usize>, s: Vec<usize>) -> Result<Self, SolveError> {
        use rayon::prelude::*;
        let d = m.nrows();
        let nonzeros = |j: usize| -> Vec<(usize, f64)> {
            nf.map(|nf| (0..d).filter(|&i| nf[(i, j)] != 0.0).map(|i| (i, nf[(i, j)])).collect()).unwrap_or_default()
        };
        let nf_s: Vec<Vec<(usize, f64)>> = s.par_iter().map(|&j| nonzeros(j)).collect();
        let mut is_u = vec![false; d];
        for &j in &u {
            is_u[j] = true;
        }
        let mut a = m.clone();
        a.par_col_chunks_mut(1).enumerate().for_each(|(j, mut col)| {
            if !is_u[j] {
                return;
            }
            let mut acc = vec![0.0; d];
            acc[j] = 1.0;
            for (i, v) in nonzeros(j) {
                for (x, y) in acc.iter_mut().zip(m.col_as_slice(i)) {
                    *x += v * y;
                }
            }
            for (r, x) in acc.into_iter().enumerate() {
                col[(r, 0)] = -x;
            }
        });
        let lu = a.partial_piv_lu();
        drop(a);
        Ok(Self { m, lu, u, s, nf_s })
    }

    /// Velocities (in the order of `u`) and stresslets (order of `s`) for rigid loads `f` (order
    /// of `u`) and `e′ = −E∞` (order of `s`).
    fn solve(&self, f: &[f64], e_prime: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let d = self.m.nrows();
        let mut z = Mat::<f64>::zeros(d, 1);
        for (k, &j) in self.u.iter().enumerate() {
            z[(j, 0)] = -f[k];
        }
        for (k, col) in self.nf_s.iter().enumerate() {
            for &(i, v) in col {
                z[(i, 0)] += v * e_prime[k];
            }
        }
        let mut rhs = &self.m * &z;
        for (k, &j) in self.s.iter().enumerate() {
            rhs[(j, 0)] += e_prime[k];
        }
        let x = self.lu.solve(&rhs);
        (self.u.iter().map(|&j| x[(j, 0)]).collect(), self.s.iter().map(|&j| x[(j, 0)]).collect())
    }
}

/// A configuration prepared by [`DenseSolver`]: `M∞` built and factorised once.
struct DenseProblem<'s> {
    suspension: &'s Suspension,
    factors: DenseFactors,
}

impl DenseProblem<'_> {
    fn rigid(&self) -> Vec<usize> {
        indices(self.suspension.len(), 0..RIGID_DOF)
    }
    fn strain(&self) -> Vec<usize> {
        indices(self.suspension.len(), RIGID_DOF..DOF)
    }
}

impl PreparedProblem for DenseProblem<'_> {
    fn solve(&self, forces: &[[f64; 2]], torques: &[f64], with_flow: bool) -> Result<Solution, SolveError> {
        let s = self.suspension;
        let n = s.len();
        let loads = reduced(s, forces, torques)?;
        let f = Mat::from_fn(RIGID_DOF * n, 1, |i, _| loads[i]);
        let e = if with_flow { s.flow().strain_rate().components() } else { [0.0; 3] };
        let einf = Mat::from_fn(3 * n, 1, |i, _| e[i % 3]);
        let (rigid, strain) = (self.rigid(), self.strain());
        let (v, sl) = match &self.factors {
            DenseFactors::MobilityFt { m_uu } => (m_uu * &f, None),
            DenseFactors::MobilityFts { m, llt } => {
                let msf = sub(m, &strain, &rigid);
                let rhs = -(&einf) - &msf * &f;
                let sv = llt.solve(&rhs);
                let v = sub(m, &rigid, &rigid) * &f + sub(m, &rigid, &strain) * &sv;
                (v, Some(sv))
            }
            DenseFactors::Resistance(sys) => {
                let fv: Vec<f64> = (0..f.nrows()).map(|i| f[(i, 0)]).collect();
                let ev: Vec<f64> = (0..sys.s.len()).map(|i| -einf[(i, 0)]).collect();
                let (v, sv) = sys.solve(&fv, &ev);
                let v = Mat::from_fn(v.len(), 1, |i, _| v[i]);
                let sv = (!sys.s.is_empty()).then(|| Mat::from_fn(sv.len(), 1, |i, _| sv[i]));
                (v, sv)
            }
        };
        let vv: Vec<f64> = (0..v.nrows()).map(|i| v[(i, 0)]).collect();
        let ss: Option<Vec<f64>> = sl.map(|m| (0..m.nrows()).map(|i| m[(i, 0)]).collect());
        physical_solution_in(s, &vv, ss.as_deref(), with_flow)
    }
}

impl HydrodynamicSolver for DenseSolver {
    fn name(&self) -> &'static str {
        "dense"
    }

    fn prepare<'s>(&'s self, s: &'s Suspension) -> Result<Box<dyn PreparedProblem + 's>, SolveError> {
        self.prepare_into(s, &mut DensePhaseTimes::default())
    }
}

impl DenseSolver {
    fn prepare_into<'s>(
        &'s self,
        s: &'s Suspension,
        times: &mut DensePhaseTimes,
    ) -> Result<Box<dyn PreparedProblem + 's>, SolveError> {
        let n = s.len();
        if n > Self::MAX_PARTICLES {
            return Err(SolveError::TooLarge(format!(
                "{n} particles is too many for the dense reference (at most {}); use the fast method",
                Self::MAX_PARTICLES
            )));
        }
        if let Domain::Periodic(l) = s.domain() {
            EwaldCost::check_for(&l.scaled(1.0 / s.radius()), n, self.ewald_xi)?;
        }
        let m = self.far_field_matrix_timed(s, times);
        let t = Instant::now();
        let rigid = indices(n, 0..RIGID_DOF);
        let strain = indices(n, RIGID_DOF..DOF);
        let fts = s.level() == HydrodynamicLevel::FTS;
        let factors = match (self.formulation, fts) {
            (Formulation::Mobility, false) if self.near_field.is_none() => {
                DenseFactors::MobilityFt { m_uu: sub(&m, &rigid, &rigid) }
            }
            (Formulation::Mobility, true) if self.near_field.is_none() => {
                let mss = sub(&m, &strain, &strain);
                let llt = mss
                    .llt(Side::Lower)
                    .map_err(|_| SolveError::NotPositiveDefinite("the far-field stresslet mobility M_SS"))?;
                times.inversion = t.elapsed().as_secs_f64();
                DenseFactors::MobilityFts { m, llt }
            }
            _ => {
                let (mm, rows) =
                    if fts { (m, (0..DOF * n).collect::<Vec<_>>()) } else { (sub(&m, &rigid, &rigid), rigid.clone()) };
                let nf = match &self.near_field {
                    Some(nf) if fts => Some(nf(s)?),
                    Some(nf) => Some(sub(&nf(s)?, &rows, &rows)),
                    None => None,
                };
                times.near_field = t.elapsed().as_secs_f64();
                let t = Instant::now();
                // LU, not Cholesky: in a periodic cell the k = 0 convention (farfield::ewald) makes
                // the net-force mode of M∞ finite and of either sign, so M∞ need not be positive
                // definite on that one unphysical mode.
                let (u, sv) = if fts { (rigid, strain) } else { ((0..rows.len()).collect(), Vec::new()) };
                let sys = MixedSystem::new(mm, nf.as_ref(), u, sv)?;
                times.factorisation = t.elapsed().as_secs_f64();
                DenseFactors::Resistance(sys)
            }
        };
        Ok(Box::new(DenseProblem { suspension: s, factors }))
    }
}

/// The near-field provider for [`DenseSolver::with_near_field`]: builds [`crate::lubrication::LubricationMatrix`]
/// for the suspension and returns it dense (reduced units).
pub fn near_field_provider(params: LubricationParameters) -> Box<NearFieldProvider> {
    Box::new(move |s: &Suspension| LubricationMatrix::from_suspension(s, &params).map(|m| m.to_dense()))
}

/// Dense Stokesian Dynamics with lubrication: the resistance formulation
/// `R = (M∞)⁻¹ + R_nf` (Durlofsky, Brady & Bossis 1987) with [`crate::lubrication::LubricationMatrix`] for pairs
/// closer than `cutoff` (centre distance, units of `a`; default 4) and the functions held below
/// gap `min_gap` (units of `a`; default [`crate::twobody::DEFAULT_MIN_GAP`]); overlapping pairs are refused.
pub fn dense_solver_with_lubrication(cutoff: f64, min_gap: f64) -> Result<DenseSolver, crate::error::InputError> {
    Ok(dense_solver_with(LubricationParameters::new(cutoff, min_gap)?))
}

/// [`dense_solver_with_lubrication`] with full parameters (e.g. [`crate::lubrication::OverlapPolicy::HoldAtMinGap`]).
pub fn dense_solver_with(params: LubricationParameters) -> DenseSolver {
    DenseSolver::new().with_near_field(near_field_provider(params))
}
