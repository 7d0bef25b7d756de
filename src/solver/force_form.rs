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
//! balance, soft ones from the mobility. It is computed as the correction
//! `v̂ = v + S⁻¹ [f + R_rs e∞ − λ_r − R_rr v]` by the force-balance residual, which stays exact at
//! convergence when `S⁻¹` is only approximate (block Jacobi). One more near-field product and
//! Schur solve; measured errors at N = 150, tol 1e-3: velocities 4.8e-4 → 2.8e-4, stresslets
//! 4.4e-3 → 1.4e-4.
//!
//! One iteration costs one far-field application, one near-field product on the rigid slots and
//! one sparse triangular solve pair; no inner iterations and no `M∞⁻¹`.

use super::check_krylov_input;
use super::krylov::{gmres, IdentityPreconditioner, KrylovOptions, KrylovReport, LinearOperator};
use super::schur::{NearFieldSchur, Preconditioning, SchurBlocks, SchurCache, SchurSolver};
use crate::error::{InputError, SolveError};
use crate::lubrication::{LubricationMatrix, RigidUpper};
use crate::sector::{DOF, RIGID_DOF};
use rayon::prelude::*;
use std::borrow::Cow;
use std::cell::{Cell, RefCell};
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
    /// Off-diagonal 3×3 blocks of `R_rr` with Frobenius norm below `schur_coupling · 6π` are
    /// dropped from `S` before factorising (0: keep all). Dropping the coupling block of a
    /// pair keeps its diagonal blocks, and a pair matrix `[[A, B], [Bᵀ, C]] ⪰ 0` implies
    /// `diag(A, C) ⪰ 0`, so the sparsified `S` stays SPD; weak (far) pairs cost fill and do
    /// little for the preconditioner. Default 1: measured at N = 10⁴, c = 0.4 (13 iterations)
    /// and N = 10³, c = 0.7 with gaps to 1e-6 a (24–25), the iteration counts are those of the
    /// full `S` up to a threshold of 3 (16 at 10, 22 at 30), while factorising costs 15× less
    /// (0.275 → 0.018 s at N = 10⁴).
    pub schur_coupling: f64,
}

impl Default for ForceFormOptions {
    /// GMRES(50) to `1e-10`, free-space self mobility, sparse Cholesky of `S` without its
    /// couplings weaker than the self resistance.
    fn default() -> Self {
        let pi = std::f64::consts::PI;
        let t = 1.0 / (6.0 * pi);
        let s = 3.0 / (20.0 * pi);
        Self {
            krylov: KrylovOptions { tol: 1e-10, max_iterations: 2000, restart: 50 },
            self_mobility: [t, t, 1.0 / (8.0 * pi), s, s, s],
            preconditioning: Preconditioning::SparseCholesky,
            schur_coupling: 1.0,
        }
    }
}

pub use super::schur::PATTERN_MARGIN;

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
    /// Wall time of the GMRES iterations and of recovering `v = (M∞ λ)_r` at the end (s), of which
    pub iteration_seconds: f64,
    /// in far-field applications `M∞ λ` alone (s) and
    pub far_field_seconds: f64,
    /// in near-field products and Schur solves, with the copies of the rigid slots they read and
    /// write (s); the rest is GMRES's own vector work.
    pub near_field_seconds: f64,
}

/// A near-field resistance `R_nf` (`6N × 6N`, reduced units, symmetric positive semi-definite)
/// given by its 6×6 blocks, as [`LubricationMatrix`] stores it. Implemented by the lubrication
/// matrix; tests implement it for dense matrices.
pub trait NearFieldBlocks: Sync {
    /// Number of particles `N`.
    fn particles(&self) -> usize;
    /// `y = R_nf x` (`6N`).
    fn mul_vec(&self, x: &[f64], y: &mut [f64]);
    /// Calls `f(j, block)` for every non-zero block `(i, j)` of block row `i`, by `j`.
    fn visit_row(&self, i: usize, f: &mut dyn FnMut(usize, &[[f64; DOF]; DOF]));
    /// `y = R_rr x` on the rigid slots (`3N`: `(U_x, U_y, Ω_z)` per particle in,
    /// `(F_x, F_y, T_z)` out), the product every force-form iteration needs. By default from
    /// the blocks of [`Self::visit_row`], row after row (serial; for small test matrices).
    fn mul_rigid(&self, x: &[f64], y: &mut [f64]) {
        for (i, yi) in y.chunks_mut(RIGID_DOF).enumerate() {
            let mut acc = [0.0; 3];
            self.visit_row(i, &mut |c, b| {
                for q in 0..3 {
                    acc[q] += b[q][0] * x[3 * c] + b[q][1] * x[3 * c + 1] + b[q][2] * x[3 * c + 2];
                }
            });
            yi.copy_from_slice(&acc);
        }
    }
    /// The upper triangle of `R_rr` in block-CSR if the matrix holds it as such (row starts,
    /// column `j ≥ i` of every block, diagonal block first in each row, and the 3×3 corners),
    /// for [`RigidNearField`] to borrow instead of copying; `None` by default.
    fn rigid_upper(&self) -> Option<RigidUpper<'_>> {
        None
    }
}

impl NearFieldBlocks for LubricationMatrix {
    fn particles(&self) -> usize {
        LubricationMatrix::particles(self)
    }
    fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        LubricationMatrix::mul_vec(self, x, y)
    }
    fn visit_row(&self, i: usize, f: &mut dyn FnMut(usize, &[[f64; DOF]; DOF])) {
        for (j, b) in self.row(i) {
            f(j, &b)
        }
    }
    fn mul_rigid(&self, x: &[f64], y: &mut [f64]) {
        LubricationMatrix::mul_rigid(self, x, y)
    }
    fn rigid_upper(&self) -> Option<RigidUpper<'_>> {
        Some(LubricationMatrix::rigid_upper(self))
    }
}

/// The upper triangle (with the diagonal) of the rigid–rigid 3×3 blocks `R_rr` of `R_nf`
/// (reduced units; the `(F_x, F_y, T_z)` × `(U_x, U_y, Ω_z)` corner of each 6×6 block) in
/// block-CSR, rows in particle order, the blocks `(i, j)`, `j ≥ i`, of row `i` by `j`: what the
/// Schur block `S = D_r⁻¹ + R_rr` of the force-form preconditioner is assembled from. Borrowed
/// from a [`LubricationMatrix`] (which stores it so), copied from other matrices. Only the
/// set-up reads it: the iterations multiply by `R_rr` through [`NearFieldBlocks::mul_rigid`].
pub struct RigidNearField<'a> {
    row_ptr: Cow<'a, [usize]>,
    col: Cow<'a, [usize]>,
    blocks: Cow<'a, [[[f64; 3]; 3]]>,
}

impl<'a> RigidNearField<'a> {
    /// The rigid corners of the blocks `(i, j)`, `j ≥ i`, of `r`.
    pub fn new(r: &'a dyn NearFieldBlocks) -> Self {
        if let Some((row_ptr, col, blocks)) = r.rigid_upper() {
            return Self { row_ptr: Cow::Borrowed(row_ptr), col: Cow::Borrowed(col), blocks: Cow::Borrowed(blocks) };
        }
        let n = r.particles();
        let mut row_ptr = Vec::with_capacity(n + 1);
        let mut col = Vec::new();
        let mut blocks = Vec::new();
        row_ptr.push(0);
        for i in 0..n {
            r.visit_row(i, &mut |j, b| {
                if j >= i {
                    let mut rr = [[0.0; 3]; 3];
                    for q in 0..3 {
                        rr[q].copy_from_slice(&b[q][..3]);
                    }
                    col.push(j);
                    blocks.push(rr);
                }
            });
            row_ptr.push(col.len());
        }
        Self { row_ptr: Cow::Owned(row_ptr), col: Cow::Owned(col), blocks: Cow::Owned(blocks) }
    }

    /// Start of each block row in [`Self::col`] and [`Self::blocks`] (`N + 1` entries).
    pub fn row_ptr(&self) -> &[usize] {
        &self.row_ptr
    }

    /// The particle `j ≥ i` of each stored block `(i, j)`.
    pub fn col(&self) -> &[usize] {
        &self.col
    }

    /// The stored 3×3 blocks.
    pub fn blocks(&self) -> &[[[f64; 3]; 3]] {
        &self.blocks
    }

    /// Which stored blocks enter a sparsified Schur block `S` (one flag per stored block): the
    /// diagonal blocks always, an off-diagonal block `(i, j)` (for itself and its transpose
    /// `(j, i)`) when its Frobenius norm is at least `threshold` (reduced units; the solver's
    /// is [`ForceFormOptions::schur_coupling`] · 6π). Dropping a coupling keeps `S` SPD
    /// ([`ForceFormOptions::schur_coupling`]).
    pub fn schur_mask(&self, threshold: f64) -> Vec<bool> {
        self.schur_masks(threshold, threshold).0
    }

    /// The masks of [`Self::schur_mask`] at two thresholds, with each block's norm computed once
    /// (the kept blocks of `S` and those of a pattern made with a margin).
    pub fn schur_masks(&self, first: f64, second: f64) -> (Vec<bool>, Vec<bool>) {
        let n = self.row_ptr.len() - 1;
        let mut a = vec![false; self.col.len()];
        let mut b = vec![false; self.col.len()];
        for i in 0..n {
            for k in self.row_ptr[i]..self.row_ptr[i + 1] {
                let norm = self.blocks[k].iter().flatten().map(|v| v * v).sum::<f64>().sqrt();
                let diagonal = self.col[k] == i;
                a[k] = diagonal || norm >= first;
                b[k] = diagonal || norm >= second;
            }
        }
        (a, b)
    }
}

/// The left-preconditioned operator `Ã⁻¹ A` of the module documentation, on `λ` (`dN`).
struct PreconditionedForceForm<'a> {
    m_inf: &'a dyn LinearOperator,
    /// The near field, whose rigid corners `R_rr` every application multiplies by.
    r_nf: Option<&'a dyn NearFieldBlocks>,
    schur: Option<&'a NearFieldSchur>,
    inv_self: [f64; DOF],
    n: usize,
    dof: usize,
    /// Seconds spent in `M∞` applications and in the near-field product + Schur solves.
    far_seconds: Cell<f64>,
    /// Scratch vectors on the rigid slots (`3N`), reused by every application.
    scratch: RefCell<[Vec<f64>; 2]>,
    near_seconds: Cell<f64>,
    /// The rigid part of `ε = M∞ λ` followed through GMRES by linearity (see [`FarFieldTrack`]).
    track: RefCell<FarFieldTrack>,
}

/// Most bytes of far-field outputs a force-form solve keeps to follow `ε = M∞ λ` of the GMRES
/// iterate (128 MiB). Keeping the rigid part of each application's output (`3N` doubles,
/// `24 N` bytes) saves the one far-field application that would otherwise recompute `ε` at the
/// solution. At N = 10⁴ (~4 applications a solve in a run) that apply is ~20 % of GMRES and
/// costs 0.24 MB an iteration to avoid; at 10⁵ (14 iterations) 34 MB; at 10⁶ it would be 24 MB
/// an iteration, 0.43 GB for 18 iterations against one apply (~0.9 s, ~3 % of the solve) — there
/// memory is the scarcer resource (the 10⁶ solve's peak is 5 GB), so past this budget the outputs are dropped
/// and `ε` is recomputed with one application.
pub const KEPT_FAR_FIELD_BYTES: usize = 128 << 20;

/// The rigid part of `M∞ λ` of GMRES's iterate, followed without applying `M∞` at the end:
/// GMRES applies the operator once at the initial guess (`base` = its far-field output), then
/// only to the basis of its cycles (`products`: their far-field outputs) and says after each
/// cycle how the iterate moved ([`LinearOperator::iterate_moved`]), so `base ← base + Σ y_j
/// products_j` is `M∞ λ` of the new iterate up to round-off (`M∞` is linear).
struct FarFieldTrack {
    base: Option<Vec<f64>>,
    products: Vec<Vec<f64>>,
    /// Buffers of products already folded into `base` (after a restart), reused by the next
    /// cycle's applications instead of allocating `3N` doubles for each.
    spare: Vec<Vec<f64>>,
    /// How many products the budget [`KEPT_FAR_FIELD_BYTES`] allows.
    capacity: usize,
    /// Set when the budget was exceeded (or the sequence of calls was not GMRES's): `ε` is then
    /// recomputed at the end.
    dropped: bool,
}

impl FarFieldTrack {
    fn new(rigid_len: usize) -> Self {
        let capacity = KEPT_FAR_FIELD_BYTES / (8 * rigid_len.max(1));
        Self { base: None, products: Vec::new(), spare: Vec::new(), capacity, dropped: capacity == 0 }
    }

    /// Keeps the rigid slots of one far-field output `y` (`d` unknowns per particle) and returns
    /// the kept copy (which the near-field product then reads), or `None` when nothing is kept.
    fn keep(&mut self, y: &[f64], d: usize) -> Option<&[f64]> {
        if self.dropped {
            return None;
        }
        if self.base.is_some() && self.products.len() >= self.capacity {
            self.drop_all();
            return None;
        }
        let mut rigid = self.spare.pop().unwrap_or_default();
        rigid.resize(y.len() / d * RIGID_DOF, 0.0);
        rigid_slots(y, d, &mut rigid);
        let kept = match self.base {
            None => self.base.insert(rigid),
            Some(_) => {
                self.products.push(rigid);
                self.products.last_mut().expect("just pushed")
            }
        };
        Some(kept.as_slice())
    }

    fn drop_all(&mut self) {
        self.dropped = true;
        self.base = None;
        self.products = Vec::new();
        self.spare = Vec::new();
    }

    /// `base ← base + Σ_j y_j products_j` over the latest `y.len()` products (GMRES's cycle).
    fn moved(&mut self, y: &[f64]) {
        if self.dropped {
            return;
        }
        let (Some(base), true) = (self.base.as_mut(), self.products.len() == y.len()) else {
            self.drop_all();
            return;
        };
        let products = &self.products;
        base.par_chunks_mut(4096).enumerate().for_each(|(c, bc)| {
            let (start, len) = (c * 4096, bc.len());
            for (yj, pj) in y.iter().zip(products) {
                bc.iter_mut().zip(&pj[start..start + len]).for_each(|(b, p)| *b += yj * p);
            }
        });
        self.spare.append(&mut self.products);
    }

    /// The followed rigid part of `M∞ λ` at the end of GMRES, if it holds.
    fn take(&mut self) -> Option<Vec<f64>> {
        if self.dropped || !self.products.is_empty() {
            return None;
        }
        self.base.take()
    }
}

/// Particles per task of the parallel copies between `dN` and rigid (`3N`) vectors: below
/// this many a copy stays on the calling thread (a task of 4096 particles moves ~200 kB).
const PARTICLES_PER_TASK: usize = 4096;

/// `rigid ← ` the rigid slots (the first [`RIGID_DOF`] of every `d`) of `x`, in parallel.
fn rigid_slots(x: &[f64], d: usize, rigid: &mut [f64]) {
    if d == RIGID_DOF {
        rigid.copy_from_slice(x);
    } else {
        rigid.par_chunks_mut(RIGID_DOF).zip(x.par_chunks(d)).with_min_len(PARTICLES_PER_TASK).for_each(|(r, c)| {
            r.copy_from_slice(&c[..RIGID_DOF]);
        });
    }
}

impl PreconditionedForceForm<'_> {
    /// `A λ` (unpreconditioned) into `y`. The far-field time is that of the `M∞` application
    /// alone; copying its rigid slots (kept by [`FarFieldTrack`], read by `R_rr`) is near-field
    /// time.
    fn apply_a(&self, lam: &[f64], y: &mut [f64]) {
        let d = self.dof;
        let t0 = Instant::now();
        if lam.iter().all(|v| *v == 0.0) {
            y.fill(0.0); // M 0 = 0: a cold start's first residual costs no far-field apply
        } else {
            self.m_inf.apply(lam, y); // y = M λ
        }
        self.far_seconds.set(self.far_seconds.get() + t0.elapsed().as_secs_f64());
        let t0 = Instant::now();
        let mut track = self.track.borrow_mut();
        let kept = track.keep(y, d);
        if let Some(r) = self.r_nf {
            let mut scratch = self.scratch.borrow_mut();
            let [mr, rm] = &mut *scratch;
            // R_rr reads the kept copy of (M∞ λ)_r, or a scratch copy when none is kept
            let ur: &[f64] = match kept {
                Some(k) => k,
                None => {
                    rigid_slots(y, d, mr);
                    mr
                }
            };
            r.mul_rigid(ur, rm);
            y.par_chunks_mut(d)
                .zip(lam.par_chunks(d))
                .zip(rm.par_chunks(RIGID_DOF))
                .with_min_len(PARTICLES_PER_TASK)
                .for_each(|((yp, lp), rp)| {
                    for q in 0..RIGID_DOF {
                        yp[q] = lp[q] + rp[q];
                    }
                });
        } else {
            y.par_chunks_mut(d).zip(lam.par_chunks(d)).with_min_len(PARTICLES_PER_TASK).for_each(|(yp, lp)| {
                yp[..RIGID_DOF].copy_from_slice(&lp[..RIGID_DOF]);
            });
        }
        self.near_seconds.set(self.near_seconds.get() + t0.elapsed().as_secs_f64());
    }

    /// `z = Ã⁻¹ g` in place.
    fn precondition(&self, g: &mut [f64]) {
        let d = self.dof;
        let Some(schur) = self.schur else { return };
        let t0 = Instant::now();
        let mut scratch = self.scratch.borrow_mut();
        let gr = &mut scratch[0];
        rigid_slots(g, d, gr);
        schur.solve_in_place(gr);
        let inv_self = &self.inv_self;
        g.par_chunks_mut(d).zip(gr.par_chunks(RIGID_DOF)).with_min_len(PARTICLES_PER_TASK).for_each(|(gp, rp)| {
            for q in 0..RIGID_DOF {
                gp[q] = inv_self[q] * rp[q];
            }
            for q in RIGID_DOF..d {
                gp[q] *= inv_self[q];
            }
        });
        self.near_seconds.set(self.near_seconds.get() + t0.elapsed().as_secs_f64());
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
    fn iterate_moved(&self, coefficients: &[f64]) {
        self.track.borrow_mut().moved(coefficients);
    }
}

/// The configuration-dependent part of the force-form solve, built once and reused for any
/// number of load cases: the factorised Schur block `S = D_r⁻¹ + R_rr` of the preconditioner
/// (the near field itself is given again to every solve, and `R_rr` read from it). Contact forces (one solve per iteration of
/// the complementarity problem) and the two load cases of a time step share one plan.
pub struct ForceFormPlan {
    n: usize,
    dof: usize,
    /// Whether the plan was made with a near field.
    near: bool,
    schur: Option<NearFieldSchur>,
    used: SchurSolver,
    inv_self: [f64; DOF],
    options: ForceFormOptions,
    /// Wall time of assembling and factorising `S` (s).
    pub factorisation_seconds: f64,
}

impl ForceFormPlan {
    /// Plans the solve for `n` particles with `dof` unknowns each (6 at FTS, 3 at FT) and the
    /// near field `r_nf` (or none: the mobility problem). Checks the options and the sizes.
    pub fn new(
        n: usize,
        dof: usize,
        r_nf: Option<&dyn NearFieldBlocks>,
        options: &ForceFormOptions,
    ) -> Result<Self, SolveError> {
        Self::with_cache(n, dof, r_nf, options, None)
    }

    /// As [`ForceFormPlan::new`]; with sparse Cholesky and a `cache`, the Schur block `S` is
    /// assembled directly in compressed columns and factorised reusing the symbolic
    /// factorisation kept in `cache` while its pattern holds every block of `S`
    /// ([`NearFieldSchur::with_cache`]; the pattern made holds the blocks of norm at least
    /// [`SchurCache::margin`] — by default [`PATTERN_MARGIN`] — times the threshold of
    /// [`ForceFormOptions::schur_coupling`], as explicit zeros while below it). `S` has the same values either way; the factor differs
    /// in round-off when the elimination order of a larger pattern differs.
    pub fn with_cache(
        n: usize,
        dof: usize,
        r_nf: Option<&dyn NearFieldBlocks>,
        options: &ForceFormOptions,
        cache: Option<&mut SchurCache>,
    ) -> Result<Self, SolveError> {
        if !(options.schur_coupling.is_finite() && options.schur_coupling >= 0.0) {
            return Err(InputError::new(
                "force-form schur_coupling",
                format!("must be finite and ≥ 0, got {}", options.schur_coupling),
            )
            .into());
        }
        if let Some(q) = options.self_mobility.iter().position(|m| !(m.is_finite() && *m > 0.0)) {
            return Err(InputError::new(
                format!("force-form self_mobility[{q}]"),
                format!("must be positive and finite, got {}", options.self_mobility[q]),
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
        // the upper triangle of R_rr: borrowed from a LubricationMatrix, only for the set-up
        let r_rr = r_nf.map(RigidNearField::new);
        let self_rigid = [options.self_mobility[0], options.self_mobility[1], options.self_mobility[2]];
        // off-diagonal blocks weaker than `schur_coupling · 6π` are left out of S (S stays SPD:
        // see `ForceFormOptions::schur_coupling`)
        let keep = options.schur_coupling * 6.0 * std::f64::consts::PI;
        let t0 = Instant::now();
        let (schur, used) = match (options.preconditioning, &r_rr, cache) {
            (Preconditioning::None, _, _) => (None, SchurSolver::Identity),
            (Preconditioning::SparseCholesky, Some(r), Some(cache)) => {
                // which blocks enter S, decided on block (i, j), i ≤ j, for both triangles
                let (keep_mask, pattern_mask) = r.schur_masks(keep, cache.margin * keep);
                let blocks = SchurBlocks {
                    row_ptr: r.row_ptr(),
                    col: r.col(),
                    blocks: r.blocks(),
                    keep: &keep_mask,
                    pattern: &pattern_mask,
                };
                let (schur, used) = NearFieldSchur::with_cache(&blocks, &self_rigid, cache);
                (Some(schur), used)
            }
            (p, _, _) => {
                let masks = r_rr.as_ref().map(|r| r.schur_mask(keep));
                // both triangles of every kept block (i, j), i ≤ j
                let entries = r_rr.iter().zip(&masks).flat_map(move |(r, mask)| {
                    (0..n).flat_map(move |i| {
                        (r.row_ptr()[i]..r.row_ptr()[i + 1]).filter(move |&k| mask[k]).flat_map(move |k| {
                            let (j, b) = (r.col()[k], r.blocks()[k]);
                            (0..3).flat_map(move |q| {
                                (0..3).flat_map(move |t| {
                                    let upper = (3 * i + q, 3 * j + t, b[q][t]);
                                    let lower = (j != i).then_some((3 * j + t, 3 * i + q, b[q][t]));
                                    std::iter::once(upper).chain(lower)
                                })
                            })
                        })
                    })
                });
                let (schur, used) = NearFieldSchur::new(n, entries, &self_rigid, p == Preconditioning::SparseCholesky);
                (Some(schur), used)
            }
        };
        drop(r_rr);
        let factorisation_seconds = t0.elapsed().as_secs_f64();
        let mut inv_self = [0.0; DOF];
        for q in 0..DOF {
            inv_self[q] = 1.0 / options.self_mobility[q];
        }
        Ok(Self { n, dof, near: r_nf.is_some(), schur, used, inv_self, options: *options, factorisation_seconds })
    }

    /// Solves one load case with the far field `m_inf` and the near field `r_nf` the plan was
    /// built for (arguments as [`solve_force_form`]).
    pub fn solve(
        &self,
        m_inf: &dyn LinearOperator,
        r_nf: Option<&dyn NearFieldBlocks>,
        forces_reduced: &[f64],
        einf_components: [f64; 3],
        initial: Option<&[f64]>,
    ) -> Result<ForceFormSolution, SolveError> {
        let (n, d) = check_krylov_input("force-form", m_inf.dim(), forces_reduced, &einf_components)?;
        if n != self.n || d != self.dof || r_nf.is_some() != self.near || r_nf.is_some_and(|r| r.particles() != n) {
            return Err(InputError::new(
                "force-form plan",
                format!(
                    "was built for {} particles × {} unknowns (near field: {}), asked {n} × {d} (near field: {})",
                    self.n,
                    self.dof,
                    self.near,
                    r_nf.map_or("none".to_string(), |r| format!("{} particles", r.particles()))
                ),
            )
            .into());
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
        drop(r_e);
        let it = self.iterate(m_inf, r_nf, b, initial, n, d)?;
        let (lam, velocities) = (&it.lam, &it.velocities);
        let mut stresslets = Vec::new();
        if d == DOF {
            // s = λ_s + (R_nf (v, −e∞))_s
            let mut t = vec![0.0; DOF * n];
            if let Some(r) = r_nf {
                let mut full = vec![0.0; DOF * n];
                for p in 0..n {
                    full[DOF * p..DOF * p + RIGID_DOF]
                        .copy_from_slice(&velocities[RIGID_DOF * p..RIGID_DOF * p + RIGID_DOF]);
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
        self.solution(it, stresslets)
    }

    /// Solves the force form for a general right-hand side: `λ_r + R_rr (M∞ λ)_r = rhs_r`,
    /// `(M∞ λ)_s = rhs_s` (`rhs` is `dN`, the rigid rows first in each particle's `d`), with
    /// `v = (M∞ λ)_r` recovered as in the module documentation. The Brownian velocities
    /// (`crate::brownian`) are such solves: a fluctuating far-field velocity enters as a
    /// per-particle strain and a near-field load. The answer's `stresslets_on_fluid` is empty
    /// (what the stresslet is depends on what `rhs` stands for).
    pub fn solve_rhs(
        &self,
        m_inf: &dyn LinearOperator,
        r_nf: Option<&dyn NearFieldBlocks>,
        rhs: Vec<f64>,
        initial: Option<&[f64]>,
    ) -> Result<ForceFormSolution, SolveError> {
        let (n, d) = (self.n, self.dof);
        if m_inf.dim() != d * n || rhs.len() != d * n || r_nf.is_some() != self.near {
            return Err(InputError::new(
                "force-form plan",
                format!(
                    "was built for {n} particles × {d} unknowns (near field: {}), given M∞ of dimension {} and a \
                     right-hand side of {} (near field: {})",
                    self.near,
                    m_inf.dim(),
                    rhs.len(),
                    r_nf.is_some()
                ),
            )
            .into());
        }
        if let Some(i) = rhs.iter().position(|v| !v.is_finite()) {
            return Err(InputError::new(format!("force-form right-hand side[{i}]"), "is not finite").into());
        }
        let it = self.iterate(m_inf, r_nf, rhs, initial, n, d)?;
        self.solution(it, Vec::new())
    }

    /// The answer of one iteration with its stresslets (empty: not computed), refused when a
    /// velocity or a stresslet is not finite.
    fn solution(&self, it: Iterated, stresslets: Vec<f64>) -> Result<ForceFormSolution, SolveError> {
        let Iterated { lam, velocities, krylov, iteration_seconds, far_field_seconds, near_field_seconds } = it;
        if velocities.iter().chain(&stresslets).any(|t| !t.is_finite()) {
            let what =
                if stresslets.is_empty() { "force-form velocities" } else { "force-form velocities or stresslets" };
            return Err(SolveError::NonFinite(what.into()));
        }
        Ok(ForceFormSolution {
            velocities,
            stresslets_on_fluid: stresslets,
            far_field_forces: lam,
            krylov,
            schur: self.used.clone(),
            factorisation_seconds: self.factorisation_seconds,
            iteration_seconds,
            far_field_seconds,
            near_field_seconds,
        })
    }

    /// GMRES on the force form for the right-hand side `b` (`dN`: rigid rows `f + R_rs e∞`,
    /// strain rows `−e∞`, or those of [`Self::solve_rhs`]), then the velocities `v̂` of the module documentation.
    fn iterate(
        &self,
        m_inf: &dyn LinearOperator,
        r_nf: Option<&dyn NearFieldBlocks>,
        b: Vec<f64>,
        initial: Option<&[f64]>,
        n: usize,
        d: usize,
    ) -> Result<Iterated, SolveError> {
        // the rigid part of b, kept for the velocity correction; b itself becomes Ã⁻¹ b (fewer
        // vectors of dN held through GMRES)
        let mut b_rigid = vec![0.0; RIGID_DOF * n];
        rigid_slots(&b, d, &mut b_rigid);
        let op = PreconditionedForceForm {
            m_inf,
            r_nf,
            schur: self.schur.as_ref(),
            inv_self: self.inv_self,
            n,
            dof: d,
            far_seconds: Cell::new(0.0),
            scratch: RefCell::new([vec![0.0; RIGID_DOF * n], vec![0.0; RIGID_DOF * n]]),
            near_seconds: Cell::new(0.0),
            track: RefCell::new(FarFieldTrack::new(RIGID_DOF * n)),
        };
        let mut rhs = b;
        op.precondition(&mut rhs);
        let mut lam = match initial {
            Some(x0) if x0.len() == d * n && x0.iter().all(|v| v.is_finite()) => x0.to_vec(),
            Some(x0) => {
                return Err(InputError::new(
                    "force-form initial guess",
                    format!(
                        "must be {} finite values, got {} (finite: {})",
                        d * n,
                        x0.len(),
                        x0.iter().all(|v| v.is_finite())
                    ),
                )
                .into())
            }
            None => vec![0.0; d * n],
        };
        let t0 = Instant::now();
        let krylov = gmres(&op, &IdentityPreconditioner::new(d * n), &rhs, &mut lam, &self.options.krylov)?;
        // v = (M∞ λ)_r: followed through GMRES from the far-field outputs of its applications
        // (FarFieldTrack), or recomputed with one application when they were not kept
        let followed = op.track.borrow_mut().take();
        let mut velocities: Vec<f64> = match followed {
            Some(v) => v,
            None if lam.iter().all(|v| *v == 0.0) => vec![0.0; RIGID_DOF * n],
            None => {
                let t1 = Instant::now();
                let mut eps = vec![0.0; d * n];
                m_inf.apply(&lam, &mut eps);
                op.far_seconds.set(op.far_seconds.get() + t1.elapsed().as_secs_f64());
                let mut v = vec![0.0; RIGID_DOF * n];
                rigid_slots(&eps, d, &mut v);
                v
            }
        };
        // the GMRES iterations and, in place of its former closing true residual, v
        let iteration_seconds = t0.elapsed().as_secs_f64();
        if let (Some(schur), Some(r)) = (self.schur.as_ref(), r_nf) {
            // v̂ = v + S⁻¹ [f + R_rs e∞ − λ_r − R_rr v] (module documentation)
            let mut g = vec![0.0; RIGID_DOF * n];
            r.mul_rigid(&velocities, &mut g);
            for p in 0..n {
                for q in 0..RIGID_DOF {
                    let i = RIGID_DOF * p + q;
                    g[i] = b_rigid[i] - lam[d * p + q] - g[i];
                }
            }
            schur.solve_in_place(&mut g);
            velocities.iter_mut().zip(&g).for_each(|(v, c)| *v += c);
        }
        Ok(Iterated {
            lam,
            velocities,
            krylov,
            iteration_seconds,
            far_field_seconds: op.far_seconds.get(),
            near_field_seconds: op.near_seconds.get(),
        })
    }
}

/// What [`ForceFormPlan::iterate`] returns: the far-field forces, the velocities, the Krylov
/// report and the times.
struct Iterated {
    lam: Vec<f64>,
    velocities: Vec<f64>,
    krylov: KrylovReport,
    iteration_seconds: f64,
    far_field_seconds: f64,
    near_field_seconds: f64,
}

/// Solves the SD resistance problem `R = M∞⁻¹ + R_nf` for the far-field forces (module
/// documentation), never forming `M∞⁻¹`: one [`ForceFormPlan`] and one solve.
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
    r_nf: Option<&dyn NearFieldBlocks>,
    forces_reduced: &[f64],
    einf_components: [f64; 3],
    initial: Option<&[f64]>,
    options: &ForceFormOptions,
) -> Result<ForceFormSolution, SolveError> {
    let (n, d) = check_krylov_input("force-form", m_inf.dim(), forces_reduced, &einf_components)?;
    let plan = ForceFormPlan::new(n, d, r_nf, options)?;
    plan.solve(m_inf, r_nf, forces_reduced, einf_components, initial)
}
