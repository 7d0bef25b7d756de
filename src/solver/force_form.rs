//! The SD resistance problem solved for the far-field forces `λ`, in the form of Sierou & Brady
//! (2001, J. Fluid Mech. 448, "Accelerated Stokesian Dynamics simulations", eq. 2.13 and §2.3):
//! a system `(I + R_nf M∞) λ = …` whose preconditioned operator is the identity plus a
//! perturbation that is bounded independently of the lubrication stiffness *and* of `N`.
//!
//! # Why not the saddle point
//!
//! The saddle-point system of [`super::saddle`] preconditioned by `diag(D, S)` sees the whole
//! spectrum of `D⁻¹M∞`. In a monolayer that spectrum is not bounded: a force wave of wavenumber
//! `k` in the plane drives a velocity `n f / (2μk)` (the quasi-2D Oseen response, theory.md §3),
//! so the largest eigenvalue grows like the cell size, `√N`, and MINRES iterations grew from 243
//! (N = 10³) to 450 (N = 4·10³) for the mobility problem alone. In the form below those
//! collective modes enter only through `R_nf M∞`, and the near field sees only the *relative*
//! motion of neighbours, which is `O(ka)` for a wave: the `1/k` cancels.
//!
//! # Equations (reduced units `a = μ = 1`, notation of [`super::saddle`])
//!
//! `λ` (`dN`) are the generalised forces on the fluid of the far field, `ε = M∞ λ` the
//! generalised velocities relative to the imposed flow, `ε = (v, −e∞)`; the rigid part of the
//! total force `λ + R_nf ε` balances the load `f`, its strain part is the stresslet `s`.
//! Substituting `ε_s = −e∞` in the near-field term:
//!
//! ```text
//!   λ_r + R_rr (M∞ λ)_r = f + R_rs e∞          (3N force/torque balance)
//!         (M∞ λ)_s      = −e∞                  (3N: the particles are rigid)
//!   v = (M∞ λ)_r,   s = λ_s + R_sr v − R_ss e∞
//! ```
//!
//! With `M∞` replaced by its self block `D = diag(D_r, D_s)` this operator becomes
//! block-diagonal, `Ã = diag(I + R_rr D_r, D_s)`, inverted by one sparse Cholesky solve of
//! `S = D_r⁻¹ + R_rr` (the same matrix as the saddle point's Schur block):
//! `Ã⁻¹ (g_r, g_s) = (D_r⁻¹ S⁻¹ g_r, D_s⁻¹ g_s)`. Since `‖(I + R D)⁻¹ R‖ ≤ ‖D⁻¹‖`, the
//! preconditioned operator `Ã⁻¹ A = I + Ã⁻¹(A − Ã)` differs from the identity by a bounded
//! operator however small the gaps. It is not symmetric: GMRES, left-preconditioned so that the
//! residual it minimises is in units of force (`‖Ã⁻¹(b − Aλ)‖ / ‖Ã⁻¹b‖`).
//!
//! # Recovering the velocities
//!
//! `v = (M∞ λ)_r` is accurate in norm but not in the relative motion of close pairs, which the
//! stresslet `R_sr v` multiplies by the lubrication stiffness (measured: stresslet error 4.4 tol
//! at N = 150, c = 0.4). The velocities are therefore taken from the preconditioner's own
//! blend of the two equations that hold at the solution, `D_r⁻¹ v = D_r⁻¹ (M∞ λ)_r` and
//! `R_rr v = f + R_rs e∞ − λ_r`:
//!
//! ```text
//!   v̂ = S⁻¹ [ D_r⁻¹ (M∞ λ)_r + f + R_rs e∞ − λ_r ],    S = D_r⁻¹ + R_rr,
//! ```
//!
//! equal to `v` at the exact solution; stiff (near-contact) directions come from the force
//! balance, soft ones from the mobility. One more Cholesky solve; measured errors at N = 150,
//! tol 1e-3: velocities 4.8e-4 → 2.8e-4, stresslets 4.4e-3 → 1.4e-4.
//!
//! One iteration costs one far-field application, one near-field product on the rigid slots and
//! one sparse triangular solve pair; no inner iterations and no `M∞⁻¹`.

use super::krylov::{gmres, IdentityPreconditioner, KrylovOptions, KrylovReport, LinearOperator};
use super::schur::{NearFieldSchur, Preconditioning, SchurSolver};
use crate::error::{InputError, SolveError};
use crate::lubrication::LubricationMatrix;
use crate::sector::{DOF, RIGID_DOF};
use rayon::prelude::*;
use std::time::Instant;

/// Options of [`solve_force_form`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceFormOptions {
    /// Tolerance on the left-preconditioned relative residual, iteration limit, GMRES restart.
    pub krylov: KrylovOptions,
    /// Diagonal of the self block `D` of `M∞` (reduced units), order `(F_x, F_y, T_z, s1, s2, s3)`.
    pub self_mobility: [f64; DOF],
    /// How `Ã⁻¹` is applied: sparse Cholesky of `S` (default), its 3×3 diagonal blocks, or not
    /// at all (`Ã = I`: GMRES on `A` itself, for comparison only).
    pub preconditioning: Preconditioning,
}

impl Default for ForceFormOptions {
    /// GMRES(50) to `1e-10`, free-space self mobility, sparse Cholesky.
    fn default() -> Self {
        let pi = std::f64::consts::PI;
        let t = 1.0 / (6.0 * pi);
        let s = 3.0 / (20.0 * pi);
        Self {
            krylov: KrylovOptions { tol: 1e-10, max_iterations: 2000, restart: 50 },
            self_mobility: [t, t, 1.0 / (8.0 * pi), s, s, s],
            preconditioning: Preconditioning::SparseCholesky,
        }
    }
}

/// The answer of [`solve_force_form`] (reduced units, as [`super::saddle::SaddleSolution`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ForceFormSolution {
    /// `v = ((U − u∞)/a, Ω − Ω∞)` per particle (`3N`).
    pub velocities: Vec<f64>,
    /// Stresslets exerted on the fluid, `s` (`3N`; empty at FT).
    pub stresslets_on_fluid: Vec<f64>,
    /// The far-field forces `λ` (`dN`), e.g. the warm start of the next solve.
    pub far_field_forces: Vec<f64>,
    /// GMRES iterations and residuals (left-preconditioned).
    pub krylov: KrylovReport,
    /// How `S` was solved.
    pub schur: SchurSolver,
    /// Wall time of assembling and factorising `S` (s).
    pub factorisation_seconds: f64,
    /// Wall time of the GMRES iterations (s).
    pub iteration_seconds: f64,
}

/// The rigid–rigid 3×3 blocks of `R_nf` in block-CSR (the only part the iteration needs).
struct RigidNearField {
    row_ptr: Vec<usize>,
    col: Vec<usize>,
    blocks: Vec<[[f64; 3]; 3]>,
}

impl RigidNearField {
    fn new(r: &LubricationMatrix) -> Self {
        let n = r.particles();
        let mut row_ptr = Vec::with_capacity(n + 1);
        let mut col = Vec::with_capacity(r.block_count());
        let mut blocks = Vec::with_capacity(r.block_count());
        row_ptr.push(0);
        for i in 0..n {
            for (j, b) in r.row(i) {
                let mut rr = [[0.0; 3]; 3];
                for q in 0..3 {
                    rr[q].copy_from_slice(&b[q][..3]);
                }
                col.push(j);
                blocks.push(rr);
            }
            row_ptr.push(col.len());
        }
        Self { row_ptr, col, blocks }
    }

    /// `y = R_rr x` on `3N` vectors.
    fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        y.par_chunks_mut(RIGID_DOF).enumerate().with_min_len(512).for_each(|(i, yi)| {
            let mut acc = [0.0; 3];
            for k in self.row_ptr[i]..self.row_ptr[i + 1] {
                let c = self.col[k];
                let b = &self.blocks[k];
                for q in 0..3 {
                    acc[q] += b[q][0] * x[3 * c] + b[q][1] * x[3 * c + 1] + b[q][2] * x[3 * c + 2];
                }
            }
            yi.copy_from_slice(&acc);
        });
    }
}

/// The left-preconditioned operator `Ã⁻¹ A` of the module documentation, on `λ` (`dN`).
struct PreconditionedForceForm<'a> {
    m_inf: &'a dyn LinearOperator,
    r_rr: Option<&'a RigidNearField>,
    schur: Option<&'a NearFieldSchur>,
    inv_self: [f64; DOF],
    n: usize,
    dof: usize,
}

impl PreconditionedForceForm<'_> {
    /// `A λ` (unpreconditioned) into `y`.
    fn apply_a(&self, lam: &[f64], y: &mut [f64]) {
        let (n, d) = (self.n, self.dof);
        self.m_inf.apply(lam, y); // y = M λ
        if let Some(r) = self.r_rr {
            let mut mr = vec![0.0; RIGID_DOF * n];
            for p in 0..n {
                mr[RIGID_DOF * p..RIGID_DOF * p + RIGID_DOF].copy_from_slice(&y[d * p..d * p + RIGID_DOF]);
            }
            let mut rm = vec![0.0; RIGID_DOF * n];
            r.mul_vec(&mr, &mut rm);
            for p in 0..n {
                for q in 0..RIGID_DOF {
                    y[d * p + q] = lam[d * p + q] + rm[RIGID_DOF * p + q];
                }
            }
        } else {
            for p in 0..n {
                for q in 0..RIGID_DOF {
                    y[d * p + q] = lam[d * p + q];
                }
            }
        }
    }

    /// `z = Ã⁻¹ g` in place.
    fn precondition(&self, g: &mut [f64]) {
        let (n, d) = (self.n, self.dof);
        let Some(schur) = self.schur else { return };
        let mut gr = vec![0.0; RIGID_DOF * n];
        for p in 0..n {
            gr[RIGID_DOF * p..RIGID_DOF * p + RIGID_DOF].copy_from_slice(&g[d * p..d * p + RIGID_DOF]);
        }
        schur.solve_in_place(&mut gr);
        for p in 0..n {
            for q in 0..RIGID_DOF {
                g[d * p + q] = self.inv_self[q] * gr[RIGID_DOF * p + q];
            }
            for q in RIGID_DOF..d {
                g[d * p + q] *= self.inv_self[q];
            }
        }
    }
}

impl LinearOperator for PreconditionedForceForm<'_> {
    fn dim(&self) -> usize {
        self.dof * self.n
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.apply_a(x, y);
        self.precondition(y);
    }
}

/// Solves the SD resistance problem `R = M∞⁻¹ + R_nf` for the far-field forces (module
/// documentation), never forming `M∞⁻¹`.
///
/// * `m_inf`: the far-field grand mobility as an operator, `6N` (FTS) or `3N` (FT) square,
///   reduced units, forces on the fluid `(F, T, s)` to `(U − u∞, Ω − Ω∞, −E∞)`;
/// * `r_nf`: the near-field resistance `R2B − R2B∞` or `None` (the mobility problem);
/// * `forces_reduced`: external `(F_x/μa², F_y/μa², T_z/μa³)` per particle (`3N`);
/// * `einf_components`: the imposed rate of strain on the basis `Y_α` (zero at FT);
/// * `initial`: a guess for `λ` (`dN`), e.g. the previous step's `far_field_forces`.
///
/// A solve that does not reach the tolerance is returned with `krylov.converged = false`.
pub fn solve_force_form(
    m_inf: &dyn LinearOperator,
    r_nf: Option<&LubricationMatrix>,
    forces_reduced: &[f64],
    einf_components: [f64; 3],
    initial: Option<&[f64]>,
    options: &ForceFormOptions,
) -> Result<ForceFormSolution, SolveError> {
    if forces_reduced.len() % RIGID_DOF != 0 || forces_reduced.is_empty() {
        return Err(InputError::new(
            "force-form forces",
            format!("have length {}, expected 3 (F_x, F_y, T_z) per particle", forces_reduced.len()),
        )
        .into());
    }
    if let Some(i) = forces_reduced.iter().position(|f| !f.is_finite()) {
        return Err(InputError::new(format!("force-form forces[{i}]"), "is not finite").into());
    }
    if let Some(q) = einf_components.iter().position(|e| !e.is_finite()) {
        return Err(InputError::new(format!("force-form E∞ component {q}"), "is not finite").into());
    }
    if let Some(q) = options.self_mobility.iter().position(|m| !(m.is_finite() && *m > 0.0)) {
        return Err(InputError::new(
            format!("force-form self_mobility[{q}]"),
            format!("must be positive and finite, got {}", options.self_mobility[q]),
        )
        .into());
    }
    let n = forces_reduced.len() / RIGID_DOF;
    let dim = m_inf.dim();
    let d = if dim == DOF * n {
        DOF
    } else if dim == RIGID_DOF * n {
        RIGID_DOF
    } else {
        return Err(InputError::new(
            "force-form M∞",
            format!("has dimension {dim}, expected {} (FTS) or {} (FT) for {n} particles", DOF * n, RIGID_DOF * n),
        )
        .into());
    };
    if d == RIGID_DOF && einf_components.iter().any(|e| *e != 0.0) {
        return Err(InputError::new(
            "force-form E∞",
            "is non-zero but M∞ is FT-sized (3N): a straining flow needs the FTS mobility (6N)",
        )
        .into());
    }
    if let Some(r) = r_nf {
        if r.particles() != n {
            return Err(InputError::new(
                "force-form R_nf",
                format!("is for {} particles, the loads for {n}", r.particles()),
            )
            .into());
        }
    }
    // R_nf (0, e∞): the near-field loads of the imposed strain on rigid, fixed particles
    let mut r_e = vec![0.0; DOF * n];
    if let (Some(r), true) = (r_nf, d == DOF) {
        let mut e = vec![0.0; DOF * n];
        for p in 0..n {
            e[DOF * p + RIGID_DOF..DOF * p + DOF].copy_from_slice(&einf_components);
        }
        r.mul_vec(&e, &mut r_e);
    }
    let mut b = vec![0.0; d * n];
    for p in 0..n {
        for q in 0..RIGID_DOF {
            b[d * p + q] = forces_reduced[RIGID_DOF * p + q] + r_e[DOF * p + q];
        }
        for q in RIGID_DOF..d {
            b[d * p + q] = -einf_components[q - RIGID_DOF];
        }
    }
    let r_rr = r_nf.map(RigidNearField::new);
    let self_rigid = [options.self_mobility[0], options.self_mobility[1], options.self_mobility[2]];
    let entries = r_rr.iter().flat_map(|r| {
        (0..n).flat_map(move |i| {
            (r.row_ptr[i]..r.row_ptr[i + 1]).flat_map(move |k| {
                let j = r.col[k];
                (0..3).flat_map(move |q| (0..3).map(move |s| (3 * i + q, 3 * j + s, r.blocks[k][q][s])))
            })
        })
    });
    let t0 = Instant::now();
    let (schur, used) = match options.preconditioning {
        Preconditioning::None => (None, SchurSolver::Identity),
        p => {
            let (schur, used) = NearFieldSchur::new(n, entries, &self_rigid, p == Preconditioning::SparseCholesky);
            (Some(schur), used)
        }
    };
    let factorisation_seconds = t0.elapsed().as_secs_f64();
    let mut inv_self = [0.0; DOF];
    for q in 0..DOF {
        inv_self[q] = 1.0 / options.self_mobility[q];
    }
    let op = PreconditionedForceForm { m_inf, r_rr: r_rr.as_ref(), schur: schur.as_ref(), inv_self, n, dof: d };
    let mut rhs = b.clone();
    op.precondition(&mut rhs);
    let mut lam = match initial {
        Some(x0) if x0.len() == d * n && x0.iter().all(|v| v.is_finite()) => x0.to_vec(),
        Some(x0) => {
            return Err(InputError::new(
                "force-form initial guess",
                format!("must be {} finite values, got {} (finite: {})", d * n, x0.len(), x0.iter().all(|v| v.is_finite())),
            )
            .into())
        }
        None => vec![0.0; d * n],
    };
    let t0 = Instant::now();
    let krylov = gmres(&op, &IdentityPreconditioner::new(d * n), &rhs, &mut lam, &options.krylov)?;
    let iteration_seconds = t0.elapsed().as_secs_f64();
    // ε = M∞ λ: v is its rigid part
    let mut eps = vec![0.0; d * n];
    m_inf.apply(&lam, &mut eps);
    let mut velocities: Vec<f64> =
        (0..n).flat_map(|p| (0..RIGID_DOF).map(move |q| (p, q))).map(|(p, q)| eps[d * p + q]).collect();
    if let (Some(schur), Some(_)) = (schur.as_ref(), r_nf) {
        // v̂ = S⁻¹ [D_r⁻¹ (M∞λ)_r + f + R_rs e∞ − λ_r] (module documentation)
        let mut g = vec![0.0; RIGID_DOF * n];
        for p in 0..n {
            for q in 0..RIGID_DOF {
                g[RIGID_DOF * p + q] = inv_self[q] * velocities[RIGID_DOF * p + q] + b[d * p + q] - lam[d * p + q];
            }
        }
        schur.solve_in_place(&mut g);
        velocities = g;
    }
    let mut stresslets = Vec::new();
    if d == DOF {
        // s = λ_s + (R_nf (v, −e∞))_s
        let mut t = vec![0.0; DOF * n];
        if let Some(r) = r_nf {
            let mut full = vec![0.0; DOF * n];
            for p in 0..n {
                full[DOF * p..DOF * p + RIGID_DOF].copy_from_slice(&velocities[RIGID_DOF * p..RIGID_DOF * p + RIGID_DOF]);
                for q in 0..3 {
                    full[DOF * p + RIGID_DOF + q] = -einf_components[q];
                }
            }
            r.mul_vec(&full, &mut t);
        }
        stresslets = (0..n)
            .flat_map(|p| (0..3).map(move |q| (p, q)))
            .map(|(p, q)| lam[DOF * p + RIGID_DOF + q] + t[DOF * p + RIGID_DOF + q])
            .collect();
    }
    if velocities.iter().chain(&stresslets).any(|t| !t.is_finite()) {
        return Err(SolveError::NonFinite("force-form velocities or stresslets".into()));
    }
    Ok(ForceFormSolution {
        velocities,
        stresslets_on_fluid: stresslets,
        far_field_forces: lam,
        krylov,
        schur: used,
        factorisation_seconds,
        iteration_seconds,
    })
}
