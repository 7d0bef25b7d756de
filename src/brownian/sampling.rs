//! Brownian velocities of one configuration, dense (exact) and fast (matrix-free), in reduced
//! units: `v = ((U_B)/a, Ω_B)` per particle (`3N`) with covariance `M_B = R_B⁻¹` (module
//! documentation of [`super`]); the physical velocities are `√(2kT/(μa³Δt))` times these (`a`
//! times for the translations).

use super::lanczos::{sqrt_times, LanczosSqrt};
use super::near_noise::NearFieldNoise;
use super::{remove_net_force, zero_net_force_basis};
use crate::error::{InputError, SolveError};
use crate::lubrication::{LubricationMatrix, LubricationParameters};
use crate::mesh::spectral::WaveRoots;
use crate::sector::{DOF, RIGID_DOF};
use crate::seeding::rng::Rng;
use crate::solver::dense::DenseSolver;
use crate::solver::ResistanceOperators;
use crate::system::{Domain, HydrodynamicLevel, Suspension};
use faer::linalg::solvers::Solve;
use faer::{Mat, Side};

/// Most Lanczos steps of one far-field square root.
pub const MAX_LANCZOS_STEPS: usize = 400;

/// The exact Brownian sampler of the dense reference: `R_B = (K + R_nf)_rr` formed and
/// factorised by Cholesky, `R_B = L Lᵀ`; a sample is `v = L⁻ᵀ w` (covariance
/// `L⁻ᵀ L⁻¹ = R_B⁻¹`). Also the split route of the fast sampler with exact pieces
/// ([`Self::velocity_from`]), against which the fast one is checked with the same normals.
pub struct DenseBrownian {
    n: usize,
    d: usize,
    /// `K = Q A⁻¹ Qᵀ` (`dN × dN`), `A = Qᵀ M∞ Q`: the far-field resistance.
    far_resistance: Mat<f64>,
    /// `Q A^{1/2} Qᵀ`: the root of `P M∞ P`, the map of normals to a far-field velocity.
    far_root: Mat<f64>,
    resistance: Mat<f64>,
    /// `(K + R_nf)_sr` (`3N × 3N`: the strain rows against the rigid columns; `None` at FT).
    strain_rigid: Option<Mat<f64>>,
    factor: faer::linalg::solvers::Llt<f64>,
    lower: Mat<f64>,
    near: Option<NearFieldNoise>,
    /// In a periodic cell without near pairs: the basis `Q₃` (`3N × (3N − 2)`) of rigid
    /// velocities with zero mean translation that the factor is in (module documentation of
    /// [`FastBrownian`]: the mean motion is held).
    mean_free: Option<Mat<f64>>,
}

/// The response of the Brownian mobility problem to a rigid load `f` (`3N`, reduced): rigid
/// particles, no imposed flow (`V = (v, 0)`), so `v = M_B f` and the stresslets exerted on the
/// fluid are `s_f = (K + R_nf)_sr v = R_SU R_FU⁻¹ f` (Phung, Brady & Bossis 1996: the map whose
/// divergence is the Brownian stress, [`super::stress`]).
#[derive(Clone, Debug, PartialEq)]
pub struct LoadResponse {
    /// `v = M_B f` (`3N`).
    pub velocities: Vec<f64>,
    /// `s_f` (`3N`, the basis components of each particle's stresslet on the fluid); empty at
    /// FT, which has no stresslets.
    pub stresslets_on_fluid: Vec<f64>,
}

impl LoadResponse {
    /// `velocities` then `stresslets_on_fluid`, one vector (what the RFD differences).
    pub fn concatenated(mut self) -> Vec<f64> {
        self.velocities.extend_from_slice(&self.stresslets_on_fluid);
        self.velocities
    }
}

impl DenseBrownian {
    /// Forms `R_B` for `s` with the far field of the dense reference (Ewald ξ `ewald_xi`, or its
    /// default) and the near field `lubrication`. Errors when `A = Qᵀ M∞ Q` or `R_B` is not
    /// positive definite.
    pub fn new(
        s: &Suspension,
        ewald_xi: Option<f64>,
        lubrication: Option<&LubricationParameters>,
    ) -> Result<Self, SolveError> {
        let n = s.len();
        if n > DenseSolver::MAX_PARTICLES {
            return Err(SolveError::TooLarge(format!(
                "{n} particles is too many for the dense Brownian sampler (at most {})",
                DenseSolver::MAX_PARTICLES
            )));
        }
        let solver = match ewald_xi {
            Some(xi) => DenseSolver::new().ewald_xi(xi),
            None => DenseSolver::new(),
        };
        let m6 = solver.far_field_matrix(s);
        let d = if s.level() == HydrodynamicLevel::FTS { DOF } else { RIGID_DOF };
        let keep: Vec<usize> = (0..n).flat_map(|p| (0..d).map(move |q| DOF * p + q)).collect();
        let m = Mat::from_fn(d * n, d * n, |i, j| 0.5 * (m6[(keep[i], keep[j])] + m6[(keep[j], keep[i])]));
        let q = match s.domain() {
            Domain::Periodic(_) => zero_net_force_basis(n, d),
            Domain::Unbounded => Mat::identity(d * n, d * n),
        };
        let a = q.transpose() * &m * &q;
        let a = Mat::from_fn(a.nrows(), a.ncols(), |i, j| 0.5 * (a[(i, j)] + a[(j, i)]));
        let eig = a.self_adjoint_eigen(Side::Lower).map_err(|_| SolveError::NonFinite("Qᵀ M∞ Q".into()))?;
        let (z, lam) = (eig.U(), eig.S());
        if !(0..a.nrows()).all(|k| lam[k] > 0.0) {
            return Err(SolveError::NotPositiveDefinite("the far-field mobility on zero net force, Qᵀ M∞ Q"));
        }
        let scaled = |p: f64| {
            let zl = Mat::from_fn(z.nrows(), z.ncols(), |i, k| z[(i, k)] * lam[k].powf(p));
            &q * (&zl * z.transpose()) * q.transpose()
        };
        let k = scaled(-1.0);
        let far_root = scaled(0.5);
        let rigid: Vec<usize> = (0..n).flat_map(|p| (0..RIGID_DOF).map(move |c| d * p + c)).collect();
        let nf = match lubrication {
            Some(p) => Some(LubricationMatrix::from_suspension(s, p)?),
            None => None,
        };
        let periodic = matches!(s.domain(), Domain::Periodic(_));
        let mean_free =
            (periodic && nf.as_ref().is_none_or(|r| r.pair_count() == 0)).then(|| zero_net_force_basis(n, RIGID_DOF));
        let nf = nf.map(|r| r.to_dense());
        let resistance = Mat::from_fn(RIGID_DOF * n, RIGID_DOF * n, |i, j| {
            let (pi, ci, pj, cj) = (i / RIGID_DOF, i % RIGID_DOF, j / RIGID_DOF, j % RIGID_DOF);
            let near = nf
                .as_ref()
                .map_or(0.0, |r| 0.5 * (r[(DOF * pi + ci, DOF * pj + cj)] + r[(DOF * pj + cj, DOF * pi + ci)]));
            0.5 * (k[(rigid[i], rigid[j])] + k[(rigid[j], rigid[i])]) + near
        });
        let strain_rigid = (d == DOF).then(|| {
            Mat::from_fn(RIGID_DOF * n, RIGID_DOF * n, |i, j| {
                let (pi, qi, pj, cj) = (i / RIGID_DOF, RIGID_DOF + i % RIGID_DOF, j / RIGID_DOF, j % RIGID_DOF);
                let near = nf
                    .as_ref()
                    .map_or(0.0, |r| 0.5 * (r[(DOF * pi + qi, DOF * pj + cj)] + r[(DOF * pj + cj, DOF * pi + qi)]));
                0.5 * (k[(d * pi + qi, d * pj + cj)] + k[(d * pj + cj, d * pi + qi)]) + near
            })
        });
        let reduced = match &mean_free {
            Some(q3) => q3.transpose() * &resistance * q3,
            None => resistance.clone(),
        };
        let factor =
            reduced.llt(Side::Lower).map_err(|_| SolveError::NotPositiveDefinite("the Brownian resistance R_B"))?;
        let lower = factor.L().to_owned();
        let near = match lubrication {
            Some(p) => Some(NearFieldNoise::new(s, p)?),
            None => None,
        };
        Ok(Self { n, d, far_resistance: k, far_root, resistance, strain_rigid, factor, lower, near, mean_free })
    }

    /// `M_B b` for rigid right-hand sides `b` (`3N` rows): `R_B⁻¹ b`, or `Q₃ (Q₃ᵀ R_B Q₃)⁻¹ Q₃ᵀ b`
    /// when the mean motion is held.
    fn mobility_of(&self, b: Mat<f64>) -> Mat<f64> {
        match &self.mean_free {
            Some(q3) => q3 * self.factor.solve(q3.transpose() * b),
            None => self.factor.solve(b),
        }
    }

    /// The basis `Q₃` of rigid velocities with zero mean translation when the mean motion is
    /// held (a periodic cell without near pairs: [`FastBrownian`]); the factor is then that of
    /// `Q₃ᵀ R_B Q₃` and a sample `Q₃ L⁻ᵀ w`.
    pub fn mean_free_basis(&self) -> Option<&Mat<f64>> {
        self.mean_free.as_ref()
    }

    /// Normals a sample draws: `3N`, or `3N − 2` when the mean motion is held.
    pub fn normals(&self) -> usize {
        self.lower.nrows()
    }

    /// `R_B` (`3N × 3N`, reduced units).
    pub fn resistance(&self) -> &Mat<f64> {
        &self.resistance
    }

    /// The Cholesky factor `L` (`R_B = L Lᵀ`; `Q₃ᵀ R_B Q₃ = L Lᵀ` when the mean motion is held).
    pub fn factor(&self) -> &Mat<f64> {
        &self.lower
    }

    /// `M_B = R_B⁻¹` (`3N × 3N`; `Q₃ (Q₃ᵀ R_B Q₃)⁻¹ Q₃ᵀ` when the mean motion is held).
    pub fn mobility(&self) -> Mat<f64> {
        self.mobility_of(Mat::<f64>::identity(RIGID_DOF * self.n, RIGID_DOF * self.n))
    }

    /// The pair noise of the near field, if any.
    pub fn near_noise(&self) -> Option<&NearFieldNoise> {
        self.near.as_ref()
    }

    /// `M_B f` for a rigid load `f` (`3N`).
    pub fn mobility_times(&self, f: &[f64]) -> Result<Vec<f64>, SolveError> {
        check_len("rigid load", f.len(), RIGID_DOF * self.n)?;
        let v = self.mobility_of(Mat::from_fn(f.len(), 1, |i, _| f[i]));
        Ok((0..v.nrows()).map(|i| v[(i, 0)]).collect())
    }

    /// The response to a rigid load `f` (`3N`): `v = M_B f` and `s_f = (K + R_nf)_sr v`.
    pub fn response(&self, f: &[f64]) -> Result<LoadResponse, SolveError> {
        let v = self.mobility_times(f)?;
        let stresslets_on_fluid = match &self.strain_rigid {
            Some(b) => (0..b.nrows()).map(|i| (0..b.ncols()).map(|j| b[(i, j)] * v[j]).sum()).collect(),
            None => Vec::new(),
        };
        Ok(LoadResponse { velocities: v, stresslets_on_fluid })
    }

    /// The map `R_SU R_FU⁻¹ = (K + R_nf)_sr M_B` from rigid loads to stresslets on the fluid
    /// (`3N × 3N`; `None` at FT).
    pub fn stresslet_map(&self) -> Option<Mat<f64>> {
        self.strain_rigid.as_ref().map(|b| b * self.mobility())
    }

    /// A sample `v = L⁻ᵀ w` for [`Self::normals`] fresh normals.
    pub fn sample(&self, rng: &mut Rng) -> Vec<f64> {
        let w: Vec<f64> = (0..self.normals()).map(|_| rng.normal()).collect();
        self.velocity_of_normals(&w).expect("as many normals as the factor's rows")
    }

    /// `v = L⁻ᵀ w` (back substitution; `Q₃ L⁻ᵀ w` when the mean motion is held) for
    /// [`Self::normals`] normals `w`.
    pub fn velocity_of_normals(&self, w: &[f64]) -> Result<Vec<f64>, SolveError> {
        check_len("Brownian normals", w.len(), self.normals())?;
        let l = &self.lower;
        let dim = w.len();
        let mut v = w.to_vec();
        for i in (0..dim).rev() {
            let mut acc = v[i];
            for j in i + 1..dim {
                acc -= l[(j, i)] * v[j];
            }
            v[i] = acc / l[(i, i)];
        }
        Ok(match &self.mean_free {
            Some(q3) => (0..q3.nrows()).map(|i| (0..dim).map(|k| q3[(i, k)] * v[k]).sum()).collect(),
            None => v,
        })
    }

    /// The split route's fluctuating far-field velocity with exact pieces: `g = Q A^{1/2} Qᵀ w`
    /// (`w`: `dN` normals; covariance `P M∞ P`).
    pub fn far_velocity(&self, w: &[f64]) -> Result<Vec<f64>, SolveError> {
        check_len("far-field Brownian normals", w.len(), self.d * self.n)?;
        let g = &self.far_root * Mat::from_fn(w.len(), 1, |i, _| w[i]);
        Ok((0..g.nrows()).map(|i| g[(i, 0)]).collect())
    }

    /// The split route's velocity: far-field Brownian force `K g` of the far-field velocity `g`
    /// (`dN`), near-field load `f₂` from `w_near` (6 a pair image), `v = M_B (K g + f₂)_r`.
    pub fn velocity_of(&self, g: &[f64], w_near: &[f64]) -> Result<Vec<f64>, SolveError> {
        check_len("far-field Brownian velocity", g.len(), self.d * self.n)?;
        let f = &self.far_resistance * Mat::from_fn(g.len(), 1, |i, _| g[i]);
        let f2 = match &self.near {
            Some(nn) => nn.load_from(w_near)?,
            None => vec![0.0; RIGID_DOF * self.n],
        };
        let rhs = Mat::from_fn(RIGID_DOF * self.n, 1, |i, _| f[(self.d * (i / RIGID_DOF) + i % RIGID_DOF, 0)] + f2[i]);
        let v = self.mobility_of(rhs);
        Ok((0..v.nrows()).map(|i| v[(i, 0)]).collect())
    }
}

fn check_len(what: &str, got: usize, want: usize) -> Result<(), SolveError> {
    if got != want {
        return Err(InputError::new(what, format!("are {got}, expected {want}")).into());
    }
    Ok(())
}

/// How one fast Brownian sample went.
#[derive(Clone, Debug, PartialEq)]
pub struct FastSampleReport {
    /// Lanczos steps of the real-space square root.
    pub lanczos_steps: usize,
    /// The relative change of its last step.
    pub lanczos_change: f64,
    /// GMRES iterations of the force-form solve.
    pub krylov_iterations: usize,
}

/// The Brownian sampler of the fast solver: never forms `M∞^{1/2}` or `R_B`.
///
/// 1. `g` of covariance `P M∞ P` by the positive split `M∞ = M_r + M_w` ([`Self::far_velocity`]):
///    `P (P M_r P)^{1/2} P w_r` by Lanczos on the real-space part ([`super::lanczos`]; `M_r` is
///    local and well conditioned, so the steps do not grow with `N`) plus `P B ζ`, the
///    wave-space part's exact root on the mesh (`B Bᵀ = M_w`); `P` the projector on zero net
///    force (`dN`): the far-field Brownian force is `K g`, whose covariance is
///    `K = (P M∞ P)⁺` (the Banchio–Brady term `M∞^{-1/2} w₁` with the net-force mode removed),
///    and `g` is the fluctuating far-field velocity it stands for.
/// 2. `f₂` from the pair square roots ([`NearFieldNoise`]).
/// 3. `R_B v = (K g)_r + f₂` solved in the force form with `λ = K (V − g)`, `V = (v, 0)`: `λ`
///    has zero net force and `M∞ λ = V − g − U α` for a uniform velocity `α` (2 unknowns: the
///    null space of `Qᵀ`), so
///    `λ_r + R_rr (M∞ λ)_r = f₂ − R_rr g_r − Σ_c α_c R_rr u_c`, `(M∞ λ)_s = −g_s`,
///    `v = (M∞ λ)_r + g_r + Σ_c α_c u_c` (`u_c`: unit velocity `c` of every particle). By
///    linearity `λ = λ₀ + Σ α_c λ_c`, the two `λ_c` solved once per configuration
///    ([`Self::new`]); `α` from the 2×2 system "net force of `λ` = 0".
///
/// A periodic cell without near pairs (no lubrication, or no pair within its cut-off) has
/// `R_B u_c = 0`: a uniform translation of the whole monolayer meets no resistance once the
/// net-force mode's mobility is unbounded, and its Brownian displacement is undefined. There the
/// mean motion is held: `v` is taken with zero mean translation (`α` so chosen) and the load with
/// zero net force, so `M_B = Q₃ (Q₃ᵀ R_B Q₃)⁻¹ Q₃ᵀ` (`Q₃` a basis of rigid velocities with zero
/// mean translation), the limit of the relative motion as the near field's resistance to a
/// uniform translation vanishes; the net force of `λ` is then zero by itself (`λ_r = f₂ = 0`).
pub struct FastBrownian<'a> {
    ops: &'a dyn ResistanceOperators,
    near: Option<NearFieldNoise>,
    /// Per uniform direction `c`: `v_c + u_c`, the net far-field force of `λ_c`, and `λ_c`.
    uniform: Vec<(Vec<f64>, [f64; 2], Vec<f64>)>,
    /// A periodic cell without near pairs: the mean motion is held.
    mean_held: bool,
    /// The wave-space part's mode-wise square roots, made at the first sample (mobility
    /// products do not need them).
    roots: std::cell::OnceCell<WaveRoots>,
    tol: f64,
}

impl<'a> FastBrownian<'a> {
    /// The sampler for the prepared operators `ops` of `s` and the near field `lubrication`
    /// they were built with (the same parameters: the pair noise is computed from them).
    pub fn new(
        ops: &'a dyn ResistanceOperators,
        s: &Suspension,
        lubrication: Option<&LubricationParameters>,
    ) -> Result<Self, SolveError> {
        let (n, d) = (ops.particles(), ops.unknowns());
        if n != s.len() || ops.near_field().is_some() != lubrication.is_some() {
            return Err(InputError::new(
                "Brownian sampler",
                format!(
                    "operators for {n} particles (near field: {}) do not match the suspension of {} (near field: {})",
                    ops.near_field().is_some(),
                    s.len(),
                    lubrication.is_some()
                ),
            )
            .into());
        }
        let periodic = matches!(s.domain(), Domain::Periodic(_));
        let near = match lubrication {
            Some(p) => Some(NearFieldNoise::new(s, p)?),
            None => None,
        };
        let mut uniform = Vec::new();
        let near_pairs = ops.near_field().is_some_and(|r| r.pair_count() > 0);
        let mean_held = periodic && !near_pairs;
        if let (true, Some(r)) = (periodic && near_pairs, ops.near_field()) {
            for c in 0..2 {
                let mut u = vec![0.0; RIGID_DOF * n];
                (0..n).for_each(|p| u[RIGID_DOF * p + c] = 1.0);
                let mut ru = vec![0.0; RIGID_DOF * n];
                r.mul_rigid(&u, &mut ru);
                let mut rhs = vec![0.0; d * n];
                for p in 0..n {
                    for q in 0..RIGID_DOF {
                        rhs[d * p + q] = -ru[RIGID_DOF * p + q];
                    }
                }
                let sol = ops.solve_rhs(rhs)?;
                let v: Vec<f64> = sol.velocities.iter().zip(&u).map(|(a, b)| a + b).collect();
                let net = net_force(&sol.far_field_forces, d);
                uniform.push((v, net, sol.far_field_forces));
            }
            let det = uniform[0].1[0] * uniform[1].1[1] - uniform[1].1[0] * uniform[0].1[1];
            let scale = uniform.iter().flat_map(|u| u.1).fold(0.0f64, |m, v| m.max(v.abs()));
            if det.is_nan() || det.abs() <= 1e-12 * scale * scale {
                return Err(SolveError::NotPositiveDefinite(
                    "the near-field resistance to a uniform translation of the monolayer",
                ));
            }
        }
        let tol = crate::solver::fast::KRYLOV_SHARE * ops.tolerance();
        Ok(Self { ops, near, uniform, mean_held, roots: std::cell::OnceCell::new(), tol })
    }

    /// The pair noise of the near field, if any.
    pub fn near_noise(&self) -> Option<&NearFieldNoise> {
        self.near.as_ref()
    }

    /// The fluctuating far-field velocity `g` (`dN`, zero net force, covariance `P M∞ P`) of
    /// the positive split `M∞ = M_r + M_w`: `g = P [(P M_r P)^{1/2} P w_r + B ζ]`, the real-space
    /// root by Lanczos (`w_r`: `dN` normals) and the wave-space one exact on the mesh
    /// (`ζ`: [`ResistanceOperators::wave_normals`] normals, `B Bᵀ = M_w`); with the Lanczos
    /// steps and their last relative change.
    pub fn far_velocity(&self, w_real: &[f64], zeta: &[f64]) -> Result<(Vec<f64>, usize, f64), SolveError> {
        let (n, d) = (self.ops.particles(), self.ops.unknowns());
        check_len("real-space Brownian normals", w_real.len(), d * n)?;
        check_len("wave-space Brownian normals", zeta.len(), self.ops.wave_normals())?;
        let periodic = !self.uniform.is_empty() || self.mean_held;
        let mut b = w_real.to_vec();
        if periodic {
            remove_net_force(&mut b, d);
        }
        let mut y = vec![0.0; d * n];
        let mut apply = |x: &[f64], out: &mut [f64]| {
            y.copy_from_slice(x);
            if periodic {
                remove_net_force(&mut y, d);
            }
            self.ops.far_field_real(&y, out);
            if periodic {
                remove_net_force(out, d);
            }
        };
        let LanczosSqrt { x: mut g, iterations, last_change } =
            sqrt_times(&mut apply, &b, self.tol, MAX_LANCZOS_STEPS)?;
        self.ops.wave_sample_add(self.wave_roots(), zeta, &mut g);
        if periodic {
            remove_net_force(&mut g, d);
        }
        Ok((g, iterations, last_change))
    }

    /// The Brownian velocity `v = R_B⁻¹ ((K g)_r + f₂)` of a fluctuating far-field velocity `g`
    /// (`dN`, zero net force) and the pair normals `w_near` (6 a pair image): one force-form
    /// solve; with its GMRES iterations.
    pub fn velocity_of(&self, g: &[f64], w_near: &[f64]) -> Result<(Vec<f64>, usize), SolveError> {
        let (n, d) = (self.ops.particles(), self.ops.unknowns());
        check_len("far-field Brownian velocity", g.len(), d * n)?;
        let f2 = match &self.near {
            Some(nn) => nn.load_from(w_near)?,
            None => vec![0.0; RIGID_DOF * n],
        };
        let (v, _, krylov_iterations) = self.solve_with(&f2, g)?;
        Ok((v, krylov_iterations))
    }

    /// `M_B f = R_B⁻¹ f` for a rigid load `f` (`3N`), one force-form solve; with the number of
    /// GMRES iterations.
    pub fn mobility_times(&self, f: &[f64]) -> Result<(Vec<f64>, usize), SolveError> {
        let (n, d) = (self.ops.particles(), self.ops.unknowns());
        check_len("rigid load", f.len(), RIGID_DOF * n)?;
        self.solve_with(f, &vec![0.0; d * n]).map(|(v, _, it)| (v, it))
    }

    /// The response to a rigid load `f` (`3N`), one force-form solve: `v = M_B f` and, at FTS,
    /// the stresslets on the fluid `s_f = λ_s + (R_nf V)_s` (`λ = K V` the far-field forces,
    /// `V = (v, 0)`); with the number of GMRES iterations.
    pub fn response(&self, f: &[f64]) -> Result<(LoadResponse, usize), SolveError> {
        let (n, d) = (self.ops.particles(), self.ops.unknowns());
        check_len("rigid load", f.len(), RIGID_DOF * n)?;
        let (v, lam, it) = self.solve_with(f, &vec![0.0; d * n])?;
        let mut stresslets_on_fluid = Vec::new();
        if d == DOF {
            let mut near = vec![0.0; DOF * n];
            if let Some(r) = self.ops.near_field() {
                let mut full = vec![0.0; DOF * n];
                for p in 0..n {
                    full[DOF * p..DOF * p + RIGID_DOF].copy_from_slice(&v[RIGID_DOF * p..RIGID_DOF * (p + 1)]);
                }
                r.mul_vec(&full, &mut near);
            }
            stresslets_on_fluid =
                (0..n).flat_map(|p| (RIGID_DOF..DOF).map(move |q| DOF * p + q)).map(|k| lam[k] + near[k]).collect();
        }
        Ok((LoadResponse { velocities: v, stresslets_on_fluid }, it))
    }

    /// `v = R_B⁻¹ ((K g)_r + f₂)` for the far-field velocity `g` (`dN`, zero net force) and the
    /// rigid load `f₂` (`3N`): the force-form solve and the net-force constraint of the type's
    /// documentation; with the far-field forces `λ` (`dN`, zero net force) and the GMRES
    /// iterations.
    fn solve_with(&self, f2: &[f64], g: &[f64]) -> Result<(Vec<f64>, Vec<f64>, usize), SolveError> {
        let (n, d) = (self.ops.particles(), self.ops.unknowns());
        let periodic = !self.uniform.is_empty();
        let mut f2 = f2.to_vec();
        if self.mean_held {
            remove_net_force(&mut f2, RIGID_DOF);
        }
        let gr: Vec<f64> =
            (0..n).flat_map(|p| (0..RIGID_DOF).map(move |q| (p, q))).map(|(p, q)| g[d * p + q]).collect();
        let mut rg = vec![0.0; RIGID_DOF * n];
        if let Some(r) = self.ops.near_field() {
            r.mul_rigid(&gr, &mut rg);
        }
        let mut rhs = vec![0.0; d * n];
        for p in 0..n {
            for q in 0..RIGID_DOF {
                rhs[d * p + q] = f2[RIGID_DOF * p + q] - rg[RIGID_DOF * p + q];
            }
            for q in RIGID_DOF..d {
                rhs[d * p + q] = -g[d * p + q];
            }
        }
        let sol = self.ops.solve_rhs(rhs)?;
        let mut v: Vec<f64> = sol.velocities.iter().zip(&gr).map(|(a, b)| a + b).collect();
        let mut lam = sol.far_field_forces;
        if periodic {
            // α from [net(λ_0) net(λ_1)] α = −net(λ₀)
            let n0 = net_force(&lam, d);
            let (g0, g1) = (self.uniform[0].1, self.uniform[1].1);
            let det = g0[0] * g1[1] - g1[0] * g0[1];
            let alpha = [(-n0[0] * g1[1] + n0[1] * g1[0]) / det, (-n0[1] * g0[0] + n0[0] * g0[1]) / det];
            for (c, (vc, _, lc)) in self.uniform.iter().enumerate() {
                v.iter_mut().zip(vc).for_each(|(a, b)| *a += alpha[c] * b);
                lam.iter_mut().zip(lc).for_each(|(a, b)| *a += alpha[c] * b);
            }
        }
        if self.mean_held {
            remove_net_force(&mut v, RIGID_DOF);
        }
        Ok((v, lam, sol.krylov.iterations))
    }

    /// A sample for fresh normals from `rng` (the real-space far-field ones first, then the
    /// wave-space ones, then the pairs').
    pub fn sample(&self, rng: &mut Rng) -> Result<(Vec<f64>, FastSampleReport), SolveError> {
        let (n, d) = (self.ops.particles(), self.ops.unknowns());
        let w_real: Vec<f64> = (0..d * n).map(|_| rng.normal()).collect();
        let zeta: Vec<f64> = (0..self.ops.wave_normals()).map(|_| rng.normal()).collect();
        let pairs = self.near.as_ref().map_or(0, |nn| nn.pair_count());
        let w_near: Vec<f64> = (0..6 * pairs).map(|_| rng.normal()).collect();
        let (g, lanczos_steps, lanczos_change) = self.far_velocity(&w_real, &zeta)?;
        let (v, krylov_iterations) = self.velocity_of(&g, &w_near)?;
        Ok((v, FastSampleReport { lanczos_steps, lanczos_change, krylov_iterations }))
    }

    /// The wave-space roots, made on first use.
    fn wave_roots(&self) -> &WaveRoots {
        self.roots.get_or_init(|| self.ops.wave_roots())
    }
}

/// The net far-field force `(Σ_p λ_{p,x}, Σ_p λ_{p,y})` of `λ` (`d` unknowns a particle).
fn net_force(lam: &[f64], d: usize) -> [f64; 2] {
    let mut s = [0.0; 2];
    for p in lam.chunks(d) {
        s[0] += p[0];
        s[1] += p[1];
    }
    s
}
