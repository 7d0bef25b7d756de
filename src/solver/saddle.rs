//! The SD resistance problem solved without forming `M∞⁻¹`: the saddle-point system of Fiore &
//! Swan 2019 (J. Fluid Mech. 878, "Fast Stokesian dynamics"; theory.md §6), solved by
//! MINRES (Paige & Saunders 1975) or GMRES (Saad & Schultz 1986) from [`super::krylov`] with a
//! block-diagonal preconditioner whose Schur-complement block is factorised by faer's sparse
//! Cholesky (AMD fill-reducing ordering).
//!
//! # Units and unknowns
//!
//! Everything is reduced, `a = μ = 1` (as in [`super::dense`]): generalised forces
//! `(F/μa², T/μa³, s/μa³)`, generalised velocities `(U/a, Ω, e)` (1/time), per particle in the
//! even-sector order of [`crate::sector`]. `N` particles, `d = 6` unknowns each at the FTS level
//! (`d = 3`, no strain slots, at FT). `Σ` (`dN × 3N`) injects the rigid velocities into the rigid
//! slots.
//!
//! * `λ` (`dN`): the far-field generalised forces the particles exert on the fluid;
//! * `v` (`3N`): rigid velocities relative to the imposed flow, `v = ((U − u∞)/a, Ω − Ω∞)`;
//! * `e∞` (3 per particle, the same for all): components of the imposed rate of strain `E∞`
//!   on the basis `Y_α`; `ε = (v, −e∞)` (`dN`) is the generalised velocity of the particles
//!   relative to the flow in the sign convention of `M∞`;
//! * `R_nf` (`dN × dN`, symmetric positive semi-definite): the near-field correction
//!   `R2B − R2B∞`, with blocks `R_rr, R_rs, R_sr, R_ss` on rigid and strain slots.
//!
//! # Equations
//!
//! The far field is a mobility relation, `M∞ λ = ε = (v, −e∞)`; the total generalised force on
//! the fluid is `λ + R_nf ε`, whose rigid part balances the external load `f` (reduced `F, T`),
//! and whose strain part is the stresslet:
//!
//! ```text
//!   M∞ λ − Σ v            = (0, −e∞)            (far field, all dN slots)
//!   Σᵀλ + R_rr v − R_rs e∞ = f                  (force/torque balance, 3N)
//!   s = λ_s + R_sr v − R_ss e∞                  (stresslet exerted on the fluid, 3N)
//! ```
//!
//! Eliminating `λ = M∞⁻¹ (v, −e∞)` gives exactly the dense resistance problem with
//! `R = M∞⁻¹ + R_nf`: `R_UU v = f + R_UE e∞`, `s = R_SU v − R_SE e∞`. With `R_nf = 0` it is the
//! mobility problem. Multiplying the balance by `−1` makes the system symmetric indefinite,
//!
//! ```text
//!   [  M∞    −Σ   ] [λ]   [ (0, −e∞)        ]
//!   [ −Σᵀ  −R_rr  ] [v] = [ −f − R_rs e∞    ]
//! ```
//!
//! (`dN` positive and `3N` negative eigenvalues), which is what [`SaddlePointSystem`] applies.
//!
//! # Preconditioner
//!
//! `P = diag(D, S)` with `D` the self block of `M∞` (diagonal `1/(6π), 1/(6π), 1/(8π),
//! 3/(20π) ×3`; replaceable in [`SaddleOptions::self_mobility`]) and `S = R_rr + Σᵀ D⁻¹ Σ`
//! (`R_rr + diag(6π, 6π, 8π)`), an SPD approximation of minus the Schur complement
//! `R_rr + (M∞⁻¹)_rr`. `S` is factorised by sparse Cholesky with AMD ordering (a monolayer's
//! near-field graph is nearly planar, so the fill is small); if that fails its 3×3 diagonal
//! blocks are used (block Jacobi) and the report says so.
//!
//! # Why it is here
//!
//! No solver calls it: the fast solver uses the force form of [`super::force_form`], whose
//! module documentation ("Why not the saddle point") gives the measurement that decided it.
//! This module is that comparison, kept runnable: `tests/krylov.rs` checks it against the dense
//! resistance solve and measures its preconditioner.

use super::check_krylov_input;
use super::krylov::{
    gmres, minres, IdentityPreconditioner, KrylovOptions, KrylovReport, LinearOperator, Preconditioner,
};
use super::schur::NearFieldSchur;
pub use super::schur::{Preconditioning, SchurSolver};
use crate::error::{InputError, SolveError};
use crate::sector::{DOF, RIGID_DOF};
use faer::sparse::SparseColMat;
use std::collections::HashMap;

/// Which Krylov method solves the saddle-point system.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SaddleMethod {
    /// MINRES (symmetric indefinite, short recurrences; the default).
    Minres,
    /// Restarted GMRES(m) (robust to a slightly non-symmetric `M∞`, e.g. a mesh operator).
    Gmres,
}

/// Options of [`solve_saddle_point`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SaddleOptions {
    /// Krylov method.
    pub method: SaddleMethod,
    /// Preconditioner.
    pub preconditioning: Preconditioning,
    /// Tolerance (on the relative residual of the whole saddle system), iteration limit, restart.
    pub krylov: KrylovOptions,
    /// Diagonal of the self block of `M∞` used by the preconditioner (reduced units), in the
    /// order `(F_x, F_y, T_z, s1, s2, s3)`; only the first 3 are used at the FT level.
    pub self_mobility: [f64; DOF],
}

impl Default for SaddleOptions {
    /// MINRES, sparse-Cholesky preconditioner, `tol = 1e-10`, free-space self mobility.
    fn default() -> Self {
        let pi = std::f64::consts::PI;
        let t = 1.0 / (6.0 * pi);
        let s = 3.0 / (20.0 * pi);
        Self {
            method: SaddleMethod::Minres,
            preconditioning: Preconditioning::SparseCholesky,
            krylov: KrylovOptions { tol: 1e-10, max_iterations: 5000, restart: 100 },
            self_mobility: [t, t, 1.0 / (8.0 * pi), s, s, s],
        }
    }
}

/// What [`solve_saddle_point`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct SaddleReport {
    /// Krylov iterations and residuals (relative to the saddle right-hand side).
    pub krylov: KrylovReport,
    /// The Schur-block solver actually used.
    pub schur: SchurSolver,
    /// Dimension of the saddle system, `dN + 3N`.
    pub dimension: usize,
}

/// The answer of [`solve_saddle_point`], reduced units `a = μ = 1`.
#[derive(Clone, Debug, PartialEq)]
pub struct SaddleSolution {
    /// `v = ((U − u∞)/a, Ω − Ω∞)` per particle (`3N`: `v_x, v_y, ω_z`).
    pub velocities: Vec<f64>,
    /// Stresslet components `s_α` exerted by each particle **on the fluid** (`3N`; empty at FT).
    /// The physical stresslet of [`super::Solution`] is `−μa³ Σ s_α Y_α`.
    pub stresslets_on_fluid: Vec<f64>,
    /// The far-field generalised forces `λ` (`dN`).
    pub far_field_forces: Vec<f64>,
    /// Iterations, residuals and the preconditioner used.
    pub report: SaddleReport,
}

/// The symmetric indefinite saddle-point operator
/// `[[M∞, −Σ], [−Σᵀ, −R_rr]]` acting on `(λ, v)` (see the module documentation; Fiore & Swan
/// 2019), with `M∞` only as an operator and `R_nf` sparse.
pub struct SaddlePointSystem<'a> {
    m_inf: &'a dyn LinearOperator,
    r_nf: Option<&'a SparseColMat<usize, f64>>,
    n: usize,
    dof: usize,
}

impl<'a> SaddlePointSystem<'a> {
    /// The system for `n` particles; `m_inf` must be `6n` (FTS) or `3n` (FT) square and `r_nf`,
    /// if given, the same size, finite and symmetric.
    pub fn new(
        m_inf: &'a dyn LinearOperator,
        r_nf: Option<&'a SparseColMat<usize, f64>>,
        n: usize,
    ) -> Result<Self, SolveError> {
        let dim = m_inf.dim();
        let dof = if dim == DOF * n {
            DOF
        } else if dim == RIGID_DOF * n {
            RIGID_DOF
        } else {
            return Err(InputError::new(
                "saddle point M∞",
                format!("has dimension {dim}, expected {} (FTS) or {} (FT) for {n} particles", DOF * n, RIGID_DOF * n),
            )
            .into());
        };
        if n == 0 {
            return Err(InputError::new("saddle point forces", "are empty: at least one particle is needed").into());
        }
        if let Some(r) = r_nf {
            check_near_field(r, dim)?;
        }
        Ok(Self { m_inf, r_nf, n, dof })
    }

    /// Unknowns per particle in `λ` (6 at FTS, 3 at FT).
    pub fn dof(&self) -> usize {
        self.dof
    }

    fn embed_rigid(&self, v: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|t| *t = 0.0);
        for p in 0..self.n {
            for q in 0..RIGID_DOF {
                out[self.dof * p + q] = v[RIGID_DOF * p + q];
            }
        }
    }

    fn rigid_part(&self, x: &[f64], out: &mut [f64]) {
        for p in 0..self.n {
            for q in 0..RIGID_DOF {
                out[RIGID_DOF * p + q] = x[self.dof * p + q];
            }
        }
    }

    /// The right-hand side `[(0, −e∞); −f − R_rs e∞]` for reduced loads `f` (length `3N`, panics
    /// otherwise) and strain components `e∞` (ignored at FT).
    pub fn rhs(&self, forces_reduced: &[f64], einf: [f64; 3]) -> Vec<f64> {
        let (n, d) = (self.n, self.dof);
        let mut b = vec![0.0; d * n + RIGID_DOF * n];
        let mut estrain = vec![0.0; d * n]; // (0, e∞)
        if d == DOF {
            for p in 0..n {
                for q in 0..3 {
                    b[d * p + RIGID_DOF + q] = -einf[q];
                    estrain[d * p + RIGID_DOF + q] = einf[q];
                }
            }
        }
        let mut rse = vec![0.0; RIGID_DOF * n];
        if let (Some(r), true) = (self.r_nf, d == DOF) {
            let mut t = vec![0.0; d * n];
            r.apply(&estrain, &mut t);
            self.rigid_part(&t, &mut rse);
        }
        for i in 0..RIGID_DOF * n {
            b[d * n + i] = -forces_reduced[i] - rse[i];
        }
        b
    }
}

impl LinearOperator for SaddlePointSystem<'_> {
    fn dim(&self) -> usize {
        (self.dof + RIGID_DOF) * self.n
    }

    fn apply(&self, x: &[f64], y: &mut [f64]) {
        let m = self.dof * self.n;
        let (lam, v) = x.split_at(m);
        let (ylam, yv) = y.split_at_mut(m);
        // y_λ = M∞ λ − Σ v
        self.m_inf.apply(lam, ylam);
        for p in 0..self.n {
            for q in 0..RIGID_DOF {
                ylam[self.dof * p + q] -= v[RIGID_DOF * p + q];
            }
        }
        // y_v = −Σᵀ λ − R_rr v
        self.rigid_part(lam, yv);
        yv.iter_mut().for_each(|t| *t = -*t);
        if let Some(r) = self.r_nf {
            let mut sv = vec![0.0; m];
            let mut t = vec![0.0; m];
            self.embed_rigid(v, &mut sv);
            r.apply(&sv, &mut t);
            for p in 0..self.n {
                for q in 0..RIGID_DOF {
                    yv[RIGID_DOF * p + q] -= t[self.dof * p + q];
                }
            }
        }
    }
}

fn check_near_field(r: &SparseColMat<usize, f64>, dim: usize) -> Result<(), SolveError> {
    if r.nrows() != dim || r.ncols() != dim {
        return Err(InputError::new(
            "saddle point R_nf",
            format!("is {} × {}, expected {dim} × {dim} to match M∞", r.nrows(), r.ncols()),
        )
        .into());
    }
    let mut entries: HashMap<(usize, usize), f64> = HashMap::new();
    let mut scale = 0.0f64;
    for t in r.triplet_iter() {
        if !t.val.is_finite() {
            return Err(InputError::new(
                format!("saddle point R_nf[({}, {})]", t.row, t.col),
                format!("is not finite ({})", t.val),
            )
            .into());
        }
        *entries.entry((t.row, t.col)).or_insert(0.0) += *t.val;
        scale = scale.max(t.val.abs());
    }
    for (&(i, j), &val) in &entries {
        let other = entries.get(&(j, i)).copied().unwrap_or(0.0);
        if (val - other).abs() > 1e-12 * scale {
            return Err(InputError::new(
                "saddle point R_nf",
                format!("is not symmetric: entry ({i}, {j}) = {val:e} but ({j}, {i}) = {other:e}"),
            )
            .into());
        }
    }
    Ok(())
}

/// The block-diagonal SPD preconditioner `diag(D, S)⁻¹` of the saddle-point system (module
/// documentation).
pub struct SaddlePreconditioner {
    inv_self: Vec<f64>,
    schur: Option<NearFieldSchur>,
    n: usize,
}

impl SaddlePreconditioner {
    /// Builds the preconditioner for `system`; returns it and which Schur solver it uses.
    pub fn new(
        system: &SaddlePointSystem<'_>,
        kind: Preconditioning,
        self_mobility: &[f64; DOF],
    ) -> Result<(Self, SchurSolver), SolveError> {
        let (n, d) = (system.n, system.dof);
        if let Some(q) = self_mobility.iter().position(|m| !(m.is_finite() && *m > 0.0)) {
            return Err(InputError::new(
                format!("saddle point self_mobility[{q}]"),
                format!("must be positive and finite, got {}", self_mobility[q]),
            )
            .into());
        }
        let inv_self: Vec<f64> = (0..d * n).map(|i| 1.0 / self_mobility[i % d]).collect();
        if kind == Preconditioning::None {
            return Ok((Self { inv_self, schur: None, n }, SchurSolver::Identity));
        }
        // R_rr as entries on the 3N rigid unknowns
        let r_rr = system.r_nf.into_iter().flat_map(|r| r.triplet_iter()).filter_map(|t| {
            let (pi, qi, pj, qj) = (t.row / d, t.row % d, t.col / d, t.col % d);
            (qi < RIGID_DOF && qj < RIGID_DOF).then(|| (RIGID_DOF * pi + qi, RIGID_DOF * pj + qj, *t.val))
        });
        let self_rigid = [self_mobility[0], self_mobility[1], self_mobility[2]];
        let (schur, used) = NearFieldSchur::new(n, r_rr, &self_rigid, kind == Preconditioning::SparseCholesky);
        Ok((Self { inv_self, schur: Some(schur), n }, used))
    }
}

impl Preconditioner for SaddlePreconditioner {
    fn dim(&self) -> usize {
        self.inv_self.len() + RIGID_DOF * self.n
    }

    fn apply(&self, r: &[f64], z: &mut [f64]) {
        let m = self.inv_self.len();
        let (rl, rv) = r.split_at(m);
        let (zl, zv) = z.split_at_mut(m);
        zl.iter_mut().zip(rl).zip(&self.inv_self).for_each(|((z, r), d)| *z = r * d);
        zv.copy_from_slice(rv);
        if let Some(schur) = &self.schur {
            schur.solve_in_place(zv);
        }
    }
}

/// Solves the SD resistance problem `R = M∞⁻¹ + R_nf` through the saddle-point system of Fiore &
/// Swan 2019 (module documentation for the equations and signs), never forming `M∞⁻¹`.
///
/// * `m_inf`: the far-field grand mobility as an operator, `6N` square (FTS) or `3N` (FT),
///   reduced units, mapping forces on the fluid `(F, T, s)` to `(U − u∞, Ω − Ω∞, −E∞)`;
/// * `r_nf`: the near-field resistance `R2B − R2B∞`, same size, symmetric PSD, or `None`
///   (then this is the mobility solve);
/// * `forces_reduced`: external `(F_x/μa², F_y/μa², T_z/μa³)` per particle (`3N`);
/// * `einf_components`: the imposed rate of strain on the basis `Y_α` (1/time, `a = 1`);
///   must be zero at FT.
///
/// Returns `v = ((U − u∞)/a, Ω − Ω∞)` and the stresslets exerted on the fluid, `s`. A solve that
/// does not reach the tolerance is returned with `report.krylov.converged = false` (callers must
/// check it); the Krylov tolerance applies to the whole saddle residual.
pub fn solve_saddle_point(
    m_inf: &dyn LinearOperator,
    r_nf: Option<&SparseColMat<usize, f64>>,
    forces_reduced: &[f64],
    einf_components: [f64; 3],
    options: &SaddleOptions,
) -> Result<SaddleSolution, SolveError> {
    let (n, _) = check_krylov_input("saddle point", m_inf.dim(), forces_reduced, &einf_components)?;
    let system = SaddlePointSystem::new(m_inf, r_nf, n)?;
    let d = system.dof;
    let b = system.rhs(forces_reduced, einf_components);
    let (pre, schur) = SaddlePreconditioner::new(&system, options.preconditioning, &options.self_mobility)?;
    let mut x = vec![0.0; system.dim()];
    let identity = IdentityPreconditioner::new(system.dim());
    let p: &dyn Preconditioner = if options.preconditioning == Preconditioning::None { &identity } else { &pre };
    let krylov = match options.method {
        SaddleMethod::Minres => minres(&system, p, &b, &mut x, &options.krylov)?,
        SaddleMethod::Gmres => gmres(&system, p, &b, &mut x, &options.krylov)?,
    };
    let (lam, v) = x.split_at(d * n);
    let mut stresslets = Vec::new();
    if d == DOF {
        // s = λ_s + (R_nf (v, −e∞))_s
        let mut eps = vec![0.0; d * n];
        system.embed_rigid(v, &mut eps);
        for p in 0..n {
            for q in 0..3 {
                eps[d * p + RIGID_DOF + q] = -einf_components[q];
            }
        }
        let mut t = vec![0.0; d * n];
        if let Some(r) = r_nf {
            r.apply(&eps, &mut t);
        }
        stresslets = (0..n)
            .flat_map(|p| (0..3).map(move |q| (p, q)))
            .map(|(p, q)| {
                let i = d * p + RIGID_DOF + q;
                lam[i] + t[i]
            })
            .collect();
    }
    let sol = SaddleSolution {
        velocities: v.to_vec(),
        stresslets_on_fluid: stresslets,
        far_field_forces: lam.to_vec(),
        report: SaddleReport { krylov, schur, dimension: system.dim() },
    };
    if sol.velocities.iter().chain(&sol.stresslets_on_fluid).any(|t| !t.is_finite()) {
        return Err(SolveError::NonFinite("saddle-point velocities or stresslets".into()));
    }
    Ok(sol)
}
