//! Krylov solvers for the SD linear systems: restarted, right-preconditioned GMRES(m)
//! (Saad & Schultz 1986) and preconditioned MINRES for symmetric (indefinite) systems with a
//! symmetric positive definite preconditioner (Paige & Saunders 1975).
//!
//! They are hand-written because faer (the crate's dense/sparse linear algebra) has direct
//! factorisations but no GMRES or MINRES. Both solvers see the matrix only through
//! [`LinearOperator::apply`], so the fast mesh far-field operator plugs in where a dense matrix
//! is used in the tests.
//!
//! Both stop on the relative residual `‖b − A x‖₂ / ‖b‖₂ ≤ tol`. MINRES confirms it on the
//! true residual, recomputed with one extra operator application at the end. GMRES obtains the
//! residual *vector* of each cycle's new iterate without an application: by the Arnoldi relation
//! `A M⁻¹ V_k = V_{k+1} H̄_k`, `b − A(x₀ + M⁻¹V_k y) = V_{k+1}(β e₁ − H̄_k y)`, formed explicitly
//! from the basis and its norm taken (not the Givens estimate `|g_{k+1}|`, which assumes `V`
//! orthonormal). It differs from `b − A x` computed directly by the residual gap of the Arnoldi
//! relation, round-off of order `ε ‖A‖ ‖x‖` per cycle (tests/krylov.rs compares the two). The
//! solvers are unit-agnostic: `x` has the units of `b` divided by those of `A`.
//!
//! The vector work (dot products, norms, the Gram–Schmidt projections) runs in parallel over
//! fixed chunks of [`CHUNK`] entries whose partial sums are added in chunk order, so the results
//! are the same bits whatever the number of threads; vectors of up to [`SERIAL_CHUNKS`] chunks
//! are worked through on one thread, in the same chunks and order (the same bits).
//!
//! Breakdowns are handled without producing NaN: a zero right-hand side returns `x = 0` at once;
//! a (happy) breakdown of the Arnoldi/Lanczos process ends the cycle with the exact solution of
//! the Krylov space; non-finite input (`b`, the initial guess) is an input error naming the entry,
//! and a non-finite value produced by the operator or the preconditioner is reported as
//! [`SolveError::NonFinite`] naming which application produced it.

use crate::error::{InputError, SolveError};
use faer::sparse::SparseColMat;
use faer::{Accum, ColMut, ColRef, Mat, Par};
use rayon::prelude::*;

/// A square linear map `y = A x` on `ℝⁿ` (`n = dim()`), given only by its action.
pub trait LinearOperator {
    /// The dimension `n` (the operator is `n × n`).
    fn dim(&self) -> usize;
    /// Overwrites `y` with `A x`. Both slices have length `dim()`.
    fn apply(&self, x: &[f64], y: &mut [f64]);
    /// [`gmres`]'s notice at the end of each cycle: the iterate moved from `x` to
    /// `x + Σ_j coefficients[j] u_j`, where `u_j` are the inputs of this operator's latest
    /// `coefficients.len()` applications, in order (the cycle's preconditioned basis vectors).
    /// [`gmres`] applies the operator once to the initial guess and afterwards only inside its
    /// cycles, so an operator that keeps (part of) its outputs can follow `A x` of the iterate by
    /// linearity, without another application (the force form keeps its far-field velocities
    /// this way). Default: nothing.
    fn iterate_moved(&self, coefficients: &[f64]) {
        let _ = coefficients;
    }
}

impl<T: LinearOperator + ?Sized> LinearOperator for &T {
    fn dim(&self) -> usize {
        (**self).dim()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        (**self).apply(x, y)
    }
    fn iterate_moved(&self, coefficients: &[f64]) {
        (**self).iterate_moved(coefficients)
    }
}

/// A dense square matrix as an operator (`dim()` is the number of rows; the matrix must be
/// square).
impl LinearOperator for Mat<f64> {
    fn dim(&self) -> usize {
        debug_assert_eq!(self.nrows(), self.ncols(), "a LinearOperator matrix must be square");
        self.nrows()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        faer::linalg::matmul::matmul(
            ColMut::from_slice_mut(y).as_mat_mut(),
            Accum::Replace,
            self.as_ref(),
            ColRef::from_slice(x).as_mat(),
            1.0,
            Par::Seq,
        );
    }
}

/// A sparse square matrix (compressed columns) as an operator; duplicate entries are summed.
impl LinearOperator for SparseColMat<usize, f64> {
    fn dim(&self) -> usize {
        debug_assert_eq!(self.nrows(), self.ncols(), "a LinearOperator matrix must be square");
        self.nrows()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        let a = self.as_ref();
        for (j, &xj) in x.iter().enumerate() {
            if xj == 0.0 {
                continue;
            }
            for (i, v) in a.row_idx_of_col(j).zip(a.val_of_col(j)) {
                y[i] += v * xj;
            }
        }
    }
}

/// An operator given by a closure `f(x, y)` that overwrites `y` with `A x`, with dimension `dim`.
pub struct FnOperator<F> {
    dim: usize,
    f: F,
}

impl<F: Fn(&[f64], &mut [f64])> FnOperator<F> {
    /// Wraps the closure `f` (which must overwrite all of `y`) as an `dim × dim` operator.
    pub fn new(dim: usize, f: F) -> Self {
        Self { dim, f }
    }
}

impl<F: Fn(&[f64], &mut [f64])> LinearOperator for FnOperator<F> {
    fn dim(&self) -> usize {
        self.dim
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        (self.f)(x, y)
    }
}

/// A preconditioner: applies an approximation of `A⁻¹`, `z = M⁻¹ r`. For MINRES `M` must be
/// symmetric positive definite.
pub trait Preconditioner {
    /// The dimension `n`.
    fn dim(&self) -> usize;
    /// Overwrites `z` with `M⁻¹ r`. Both slices have length `dim()`.
    fn apply(&self, r: &[f64], z: &mut [f64]);
    /// Whether `M = I` exactly (GMRES then works on `r` itself: no copy, no buffer for `z`).
    fn is_identity(&self) -> bool {
        false
    }
}

impl<T: Preconditioner + ?Sized> Preconditioner for &T {
    fn dim(&self) -> usize {
        (**self).dim()
    }
    fn apply(&self, r: &[f64], z: &mut [f64]) {
        (**self).apply(r, z)
    }
    fn is_identity(&self) -> bool {
        (**self).is_identity()
    }
}

/// No preconditioning: `M = I`.
#[derive(Clone, Copy, Debug)]
pub struct IdentityPreconditioner {
    dim: usize,
}

impl IdentityPreconditioner {
    /// The identity on `ℝ^dim`.
    pub fn new(dim: usize) -> Self {
        Self { dim }
    }
}

impl Preconditioner for IdentityPreconditioner {
    fn dim(&self) -> usize {
        self.dim
    }
    fn apply(&self, r: &[f64], z: &mut [f64]) {
        z.copy_from_slice(r);
    }
    fn is_identity(&self) -> bool {
        true
    }
}

/// A preconditioner given by a closure `f(r, z)` that overwrites `z` with `M⁻¹ r`.
pub struct FnPreconditioner<F> {
    dim: usize,
    f: F,
}

impl<F: Fn(&[f64], &mut [f64])> FnPreconditioner<F> {
    /// Wraps the closure `f` as a preconditioner on `ℝ^dim`.
    pub fn new(dim: usize, f: F) -> Self {
        Self { dim, f }
    }
}

impl<F: Fn(&[f64], &mut [f64])> Preconditioner for FnPreconditioner<F> {
    fn dim(&self) -> usize {
        self.dim
    }
    fn apply(&self, r: &[f64], z: &mut [f64]) {
        (self.f)(r, z)
    }
}

/// Stopping and restart parameters of the Krylov solvers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KrylovOptions {
    /// Target relative residual `‖b − A x‖₂ / ‖b‖₂` (dimensionless, finite, ≥ 0).
    pub tol: f64,
    /// Largest total number of iterations (operator applications inside the Krylov process,
    /// not counting the residual recomputations at restarts).
    pub max_iterations: usize,
    /// GMRES restart length `m` (Krylov vectors kept per cycle, ≥ 1); ignored by MINRES.
    pub restart: usize,
}

impl Default for KrylovOptions {
    /// `tol = 1e-10`, at most 2000 iterations, GMRES(50).
    fn default() -> Self {
        Self { tol: 1e-10, max_iterations: 2000, restart: 50 }
    }
}

/// What a Krylov solve did.
#[derive(Clone, Debug, PartialEq)]
pub struct KrylovReport {
    /// Total Krylov iterations (each one operator and one preconditioner application).
    pub iterations: usize,
    /// Whether the relative residual reached the tolerance.
    pub converged: bool,
    /// The relative residual `‖b − A x‖₂ / ‖b‖₂` of the returned `x` (0 for a zero right-hand
    /// side): for MINRES recomputed with one application at the end, for GMRES the norm of the
    /// residual vector formed from the Arnoldi relation (equal to the directly computed one to
    /// round-off; module documentation).
    pub relative_residual: f64,
    /// Relative residual after each iteration (`history[0]` is that of the initial guess): for
    /// GMRES the Givens estimate `|g_{j+1}|/‖b‖`, for MINRES the recursively updated residual
    /// `‖r_k‖₂/‖b‖`; restarts insert the recomputed true residual.
    pub history: Vec<f64>,
    /// Number of restarts (new cycles begun from a recomputed residual).
    pub restarts: usize,
}

/// Entries per chunk of the parallel vector work. Partial sums are taken per chunk and added in
/// chunk order, so a dot product or a norm is the same bits with any number of threads (and a
/// vector shorter than one chunk is summed exactly as serially). 2048 doubles are 16 kB: a
/// chunk's task still outweighs rayon's scheduling, and the chunks of ~20 basis vectors (the
/// iterations of a 10⁶-sphere solve) fit a 512 kB L2 cache, which the fused Gram–Schmidt sweep
/// of [`Orthogonalisation::ClassicalTwice`] relies on.
pub const CHUNK: usize = 2048;

/// Fewest chunks a task of the parallel vector work takes ([`CHUNK`] · 64 = 131 072 entries,
/// 1 MB): a vector of up to this many chunks is worked through on the calling thread alone, in
/// the same chunks and the same order of partial sums — the same bits as in parallel. Below
/// it rayon's fork–join costs more than a second thread gains (measured: GMRES's own vector
/// work at N = 10⁴, 6·10⁴ unknowns, ~0.01 s a solve more in parallel than serially); a
/// longer vector is split into tasks of at least this many chunks.
pub const SERIAL_CHUNKS: usize = 64;

/// `Σ a_i b_i`, summed per [`CHUNK`] and the partial sums in chunk order.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    if a.len() <= CHUNK {
        return a.iter().zip(b).map(|(x, y)| x * y).sum();
    }
    let partial: Vec<f64> = a
        .par_chunks(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .with_min_len(SERIAL_CHUNKS)
        .map(|(a, b)| a.iter().zip(b).map(|(x, y)| x * y).sum())
        .collect();
    partial.iter().sum()
}

fn norm(a: &[f64]) -> f64 {
    // scaled to avoid overflow/underflow for extreme vectors (the maximum is exact in any order)
    let scale = if a.len() <= CHUNK {
        a.iter().fold(0.0f64, |m, v| m.max(v.abs()))
    } else {
        a.par_chunks(CHUNK)
            .with_min_len(SERIAL_CHUNKS)
            .map(|c| c.iter().fold(0.0f64, |m, v| m.max(v.abs())))
            .reduce(|| 0.0, f64::max)
    };
    if scale == 0.0 || !scale.is_finite() {
        return scale;
    }
    let squares = |c: &[f64]| -> f64 { c.iter().map(|v| (v / scale) * (v / scale)).sum() };
    let s: f64 = if a.len() <= CHUNK {
        squares(a)
    } else {
        let partial: Vec<f64> = a.par_chunks(CHUNK).with_min_len(SERIAL_CHUNKS).map(squares).collect();
        partial.iter().sum()
    };
    scale * s.sqrt()
}

/// `y ← y + α x` (element-wise: the same bits with any chunking).
fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    y.par_chunks_mut(CHUNK).zip(x.par_chunks(CHUNK)).with_min_len(SERIAL_CHUNKS).for_each(|(y, x)| {
        y.iter_mut().zip(x).for_each(|(y, x)| *y += alpha * x);
    });
}

/// `(v · w, w · w)` in one sweep (each summed per [`CHUNK`], the partial sums in chunk order:
/// `v · w` is the bits of [`dot`]). The squares are not scaled, so `w · w` may overflow or
/// underflow; [`norm_from_squares`] falls back to [`norm`] then.
fn dot_and_squares(v: &[f64], w: &[f64]) -> (f64, f64) {
    let pair = |v: &[f64], w: &[f64]| -> (f64, f64) {
        (v.iter().zip(w).map(|(x, y)| x * y).sum(), w.iter().map(|x| x * x).sum())
    };
    if w.len() <= CHUNK {
        return pair(v, w);
    }
    let partial: Vec<(f64, f64)> =
        v.par_chunks(CHUNK).zip(w.par_chunks(CHUNK)).with_min_len(SERIAL_CHUNKS).map(|(v, w)| pair(v, w)).collect();
    (partial.iter().map(|p| p.0).sum(), partial.iter().map(|p| p.1).sum())
}

/// `‖w‖₂` from `squares = w · w` summed without scaling when that is safe (finite and far
/// from underflow: then every entry is finite and the sum is accurate to round-off), else the
/// scaled [`norm`] (which also is non-finite exactly when an entry is).
fn norm_from_squares(squares: f64, w: &[f64]) -> f64 {
    if squares.is_finite() && squares >= 1e-200 {
        squares.sqrt()
    } else {
        norm(w)
    }
}

/// One step of modified Gram–Schmidt fused with the next step's dot product, in one parallel
/// sweep: `w ← w − c v`, then returns `next · w` of the updated `w` (0 without `next`). The
/// update is element-wise and the dot product is summed per [`CHUNK`] with the partial sums in
/// chunk order, so this is the same bits as [`axpy`] followed by [`dot`], with one sweep over
/// `w` and one fork–join instead of two each.
fn subtract_then_dot(c: f64, v: &[f64], w: &mut [f64], next: Option<&[f64]>) -> f64 {
    let step = |v: &[f64], w: &mut [f64], next: Option<&[f64]>| -> f64 {
        w.iter_mut().zip(v).for_each(|(w, v)| *w += -c * v);
        next.map_or(0.0, |u| w.iter().zip(u).map(|(x, y)| x * y).sum())
    };
    if w.len() <= CHUNK {
        return step(v, w, next);
    }
    let partial: Vec<f64> = w
        .par_chunks_mut(CHUNK)
        .zip(v.par_chunks(CHUNK))
        .enumerate()
        .with_min_len(SERIAL_CHUNKS)
        .map(|(ci, (wc, vc))| step(vc, wc, next.map(|u| &u[ci * CHUNK..ci * CHUNK + wc.len()])))
        .collect();
    partial.iter().sum()
}

/// One pass of modified Gram–Schmidt against the basis `v`, `w ← Π_i (I − v_i v_iᵀ) w`
/// (sequential over `i`), given `first = v₀ · w`; calls `coefficient(i, v_i · w)` with each
/// projection coefficient. `v.len()` fused sweeps ([`subtract_then_dot`]): the bits of the
/// `dot`–`axpy` loop.
fn modified_gram_schmidt(v: &[Vec<f64>], w: &mut [f64], first: f64, mut coefficient: impl FnMut(usize, f64)) {
    let mut c = first;
    for (i, vi) in v.iter().enumerate() {
        coefficient(i, c);
        c = subtract_then_dot(c, vi, w, v.get(i + 1).map(|u| u.as_slice()));
    }
}

/// The dot products `Vᵀw` (partial sums per chunk, added in chunk order).
fn basis_dots(v: &[Vec<f64>], w: &[f64]) -> Vec<f64> {
    let k = v.len();
    let partial: Vec<f64> = w
        .par_chunks(CHUNK)
        .enumerate()
        .with_min_len(SERIAL_CHUNKS)
        .flat_map_iter(|(ci, wc)| chunk_dots(v, wc, ci * CHUNK))
        .collect();
    sum_chunk_partials(&partial, k)
}

/// The dot products `v_i[chunk] · w_chunk` of every basis vector with the chunk `wc` of `w`
/// that starts at `start` (one partial sum per basis vector, in basis order).
fn chunk_dots<'a>(v: &'a [Vec<f64>], wc: &'a [f64], start: usize) -> impl Iterator<Item = f64> + 'a {
    v.iter().map(move |vi| vi[start..start + wc.len()].iter().zip(wc).map(|(a, b)| a * b).sum::<f64>())
}

/// `Σ_chunks partial[chunk][i]` in chunk order.
fn sum_chunk_partials(partial: &[f64], k: usize) -> Vec<f64> {
    let mut c = vec![0.0; k];
    for chunk in partial.chunks(k) {
        c.iter_mut().zip(chunk).for_each(|(c, p)| *c += p);
    }
    c
}

/// `w_chunk ← w_chunk − Σ_i c_i v_i[chunk]` for the chunk starting at `start`.
fn subtract_basis(v: &[Vec<f64>], c: &[f64], wc: &mut [f64], start: usize) {
    let len = wc.len();
    for (vi, ci) in v.iter().zip(c) {
        wc.iter_mut().zip(&vi[start..start + len]).for_each(|(w, v)| *w -= ci * v);
    }
}

/// Classical Gram–Schmidt twice: `w ← (I − VVᵀ)² w`, `h ← h + c₁ + c₂` (`c₁ = Vᵀw`, `c₂` the
/// second pass's). Three parallel sweeps over the chunks instead of four: the first pass's
/// update of a chunk and the second pass's dot products of that chunk are done together, while
/// the chunk of the basis is in cache ([`CHUNK`] is sized so that it is at ~20 basis vectors).
fn cgs2(v: &[Vec<f64>], w: &mut [f64], h: &mut [f64]) {
    if v.is_empty() {
        return;
    }
    let k = v.len();
    let c1 = basis_dots(v, w);
    let partial: Vec<f64> = w
        .par_chunks_mut(CHUNK)
        .enumerate()
        .with_min_len(SERIAL_CHUNKS)
        .flat_map_iter(|(ci, wc)| {
            let start = ci * CHUNK;
            subtract_basis(v, &c1, wc, start);
            chunk_dots(v, wc, start).collect::<Vec<f64>>()
        })
        .collect();
    let c2 = sum_chunk_partials(&partial, k);
    w.par_chunks_mut(CHUNK)
        .enumerate()
        .with_min_len(SERIAL_CHUNKS)
        .for_each(|(ci, wc)| subtract_basis(v, &c2, wc, ci * CHUNK));
    for ((h, a), b) in h.iter_mut().zip(&c1).zip(&c2) {
        *h += a;
        *h += b;
    }
}

/// How GMRES orthogonalises each new Krylov vector against the basis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Orthogonalisation {
    /// Classical Gram–Schmidt with one reorthogonalisation, always (CGS2, "twice is enough":
    /// Giraud, Langou & Rozložník 2005, orthogonal to working precision for numerically
    /// non-singular Krylov matrices): two passes of `Vᵀw` in three parallel sweeps (the first
    /// update fused with the second pass's dot products).
    ClassicalTwice,
    /// Modified Gram–Schmidt (sequential over the basis vectors; each step's update fused with
    /// the next step's dot product in one parallel sweep), reorthogonalised once when the norm
    /// drops below [`MGS_REORTHOGONALISE_BELOW`] of its value (most of `w` cancelled). The
    /// default: measured (`cargo bench --bench full_solve -- gmres_vector_work`, 2 threads)
    /// 0.24 s against CGS2's 0.35 s at 6·10⁵ unknowns (10⁵ spheres, 14 iterations: a vector fits
    /// the 32 MB L3, which favours MGS's many passes over `w`), 5.5 s against 5.1 s at 6·10⁶
    /// (10⁶, 18 iterations) — both with the former criterion `1/√2`.
    #[default]
    Modified,
}

/// [`Orthogonalisation::Modified`] reorthogonalises when the norm of the new Krylov vector
/// after one pass is below this fraction of its norm before (0.1: more than 90 % of `w`
/// cancelled). One pass of modified Gram–Schmidt amplifies the rounding errors of the
/// projection by at most `‖w‖/‖w − VVᵀw‖`, so the basis stays orthogonal to ~`10 k ε`, and
/// MGS-GMRES is backward stable without any reorthogonalisation (Paige, Rozložník & Strakoš
/// 2006, SIAM J. Matrix Anal. Appl. 28, 264). The usual criterion `1/√2` (Daniel, Gragg,
/// Kaufman & Stewart 1976, which keeps orthogonality to working precision) does not suit the
/// force form: whose preconditioned operator is the identity plus a bounded
/// perturbation, `A v_j ≈ v_j + …` loses 60–75 % of its norm to `v_j` at every iteration
/// (measured: norm ratios 0.24–0.41 at N = 10⁴ and 10⁵, 0.25–1 in the hard case of 786
/// iterations), so every iteration would pay a second pass; none does at 0.1.
pub const MGS_REORTHOGONALISE_BELOW: f64 = 0.1;

fn check_finite_input(v: &[f64], what: &str) -> Result<(), SolveError> {
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(InputError::new(format!("{what}[{i}]"), format!("is not finite ({})", v[i])).into());
    }
    Ok(())
}

fn check_finite_output(v: &[f64], what: impl FnOnce() -> String) -> Result<(), SolveError> {
    if v.iter().any(|x| !x.is_finite()) {
        return Err(SolveError::NonFinite(what()));
    }
    Ok(())
}

fn check_setup(
    method: &str,
    a: &dyn LinearOperator,
    p: &dyn Preconditioner,
    b: &[f64],
    x: &[f64],
    opts: &KrylovOptions,
) -> Result<(), SolveError> {
    let n = a.dim();
    if p.dim() != n {
        return Err(InputError::new(
            format!("{method} preconditioner"),
            format!("has dimension {} but the operator has {n}", p.dim()),
        )
        .into());
    }
    if b.len() != n {
        return Err(InputError::new(
            format!("{method} right-hand side b"),
            format!("has length {} but the operator has dimension {n}", b.len()),
        )
        .into());
    }
    if x.len() != n {
        return Err(InputError::new(
            format!("{method} initial guess x"),
            format!("has length {} but the operator has dimension {n}", x.len()),
        )
        .into());
    }
    if !(opts.tol.is_finite() && opts.tol >= 0.0) {
        return Err(
            InputError::new(format!("{method} tol"), format!("must be finite and ≥ 0, got {}", opts.tol)).into()
        );
    }
    if opts.restart == 0 {
        return Err(InputError::new(format!("{method} restart"), "must be at least 1").into());
    }
    check_finite_input(b, &format!("{method} right-hand side b"))?;
    check_finite_input(x, &format!("{method} initial guess x"))?;
    Ok(())
}

/// `r = b − A x`; returns `‖r‖₂`.
fn residual(a: &dyn LinearOperator, b: &[f64], x: &[f64], r: &mut [f64], method: &str) -> Result<f64, SolveError> {
    a.apply(x, r);
    check_finite_output(r, || format!("{method}: the operator applied to the current iterate"))?;
    r.iter_mut().zip(b).for_each(|(r, b)| *r = b - *r);
    Ok(norm(r))
}

/// A plane rotation `(c, s)` with `c a + s b = ρ ≥ 0`, `−s a + c b = 0`.
fn givens(a: f64, b: f64) -> (f64, f64) {
    if b == 0.0 {
        (if a < 0.0 { -1.0 } else { 1.0 }, 0.0)
    } else {
        let r = a.hypot(b);
        (a / r, b / r)
    }
}

/// Common start of both solvers: checks the set-up, an empty report and `‖b‖`; a zero right-hand
/// side is solved at once (`x = 0`, report marked converged).
fn begin(
    method: &'static str,
    a: &dyn LinearOperator,
    p: &dyn Preconditioner,
    b: &[f64],
    x: &mut [f64],
    opts: &KrylovOptions,
) -> Result<(KrylovReport, f64), SolveError> {
    check_setup(method, a, p, b, x, opts)?;
    let mut report =
        KrylovReport { iterations: 0, converged: false, relative_residual: 0.0, history: Vec::new(), restarts: 0 };
    let bnorm = norm(b);
    if bnorm == 0.0 {
        x.iter_mut().for_each(|v| *v = 0.0);
        report.converged = true;
        report.history.push(0.0);
    }
    Ok((report, bnorm))
}

/// Solves `A x = b` by restarted right-preconditioned GMRES(m) (Saad & Schultz 1986): each
/// cycle builds an orthonormal basis `V` of the Krylov space of `A M⁻¹` by Arnoldi with
/// modified Gram–Schmidt ([`Orthogonalisation::Modified`], parallel over chunks), reduces the
/// Hessenberg matrix by Givens rotations, and updates `x ← x + M⁻¹ V y`. Right preconditioning
/// means the minimised residual is the true one.
///
/// `x` holds the initial guess on entry and the solution on return. Stops when
/// `‖b − A x‖₂ ≤ tol ‖b‖₂` or after `max_iterations` iterations (then `converged = false`, not an
/// error). The residual of the initial guess costs one operator application; the residual of each
/// cycle's end is formed from the Arnoldi relation (module documentation), so a solve costs one
/// application per iteration plus one for the initial guess (which an operator may short-cut,
/// as the force form does at `x = 0`), and [`LinearOperator::iterate_moved`] tells the operator
/// how each cycle moved the iterate.
pub fn gmres(
    a: &dyn LinearOperator,
    p: &dyn Preconditioner,
    b: &[f64],
    x: &mut [f64],
    opts: &KrylovOptions,
) -> Result<KrylovReport, SolveError> {
    gmres_with(a, p, b, x, opts, Orthogonalisation::default())
}

/// [`gmres`] with the orthogonalisation chosen (for comparisons: the answers differ in
/// round-off).
pub fn gmres_with(
    a: &dyn LinearOperator,
    p: &dyn Preconditioner,
    b: &[f64],
    x: &mut [f64],
    opts: &KrylovOptions,
    orthogonalisation: Orthogonalisation,
) -> Result<KrylovReport, SolveError> {
    const METHOD: &str = "GMRES";
    let (mut report, bnorm) = begin(METHOD, a, p, b, x, opts)?;
    if report.converged {
        return Ok(report);
    }
    let n = a.dim();
    let m = opts.restart.min(n.max(1));
    let mut r = vec![0.0; n];
    let mut beta = residual(a, b, x, &mut r, METHOD)?;
    report.history.push(beta / bnorm);
    let mut v: Vec<Vec<f64>> = Vec::with_capacity(m);
    let mut h = vec![0.0; (m + 1) * m]; // column-major (m+1) × m
    let (mut cs, mut sn, mut g) = (vec![0.0; m], vec![0.0; m], vec![0.0; m + 1]);
    // z = M⁻¹ v (not held when M = I: 8n bytes less, e.g. 48 MB at 10⁶ spheres, FTS)
    let identity = p.is_identity();
    let (mut z, mut w) = (if identity { Vec::new() } else { vec![0.0; n] }, vec![0.0; n]);
    let mut spare: Vec<Vec<f64>> = Vec::new();
    let mut stagnant_cycles = 0;
    while beta > opts.tol * bnorm && report.iterations < opts.max_iterations {
        // the basis vectors of the last cycle are reused as buffers (every entry is overwritten)
        spare.append(&mut v);
        let mut v0 = spare.pop().unwrap_or_else(|| vec![0.0; n]);
        v0.par_chunks_mut(CHUNK).zip(r.par_chunks(CHUNK)).with_min_len(SERIAL_CHUNKS).for_each(|(v, r)| {
            v.iter_mut().zip(r).for_each(|(v, r)| *v = r / beta);
        });
        v.push(v0);
        g.iter_mut().for_each(|gi| *gi = 0.0);
        g[0] = beta;
        h.iter_mut().for_each(|hi| *hi = 0.0);
        let mut k = 0; // columns of H built this cycle
        let mut wn = 0.0; // ‖w‖ of the latest (not yet normalised) Arnoldi vector, held in w
        while k < m && report.iterations < opts.max_iterations {
            let j = k;
            let it = report.iterations + 1;
            let zj: &[f64] = if identity {
                &v[j]
            } else {
                p.apply(&v[j], &mut z);
                check_finite_output(&z, || format!("{METHOD}: the preconditioner output at iteration {it}"))?;
                &z
            };
            a.apply(zj, &mut w);
            let hcol = &mut h[j * (m + 1)..(j + 1) * (m + 1)];
            let output_error = || format!("{METHOD}: the operator output at iteration {it}");
            let w0;
            match orthogonalisation {
                Orthogonalisation::ClassicalTwice => {
                    check_finite_output(&w, output_error)?;
                    w0 = norm(&w);
                    cgs2(&v, &mut w, &mut hcol[..=j]);
                    wn = norm(&w);
                }
                Orthogonalisation::Modified => {
                    // ‖w‖ with the first projection's dot product, in one sweep; a finite,
                    // non-zero ‖w‖ means every entry is finite (see `norm_from_squares`), so
                    // only otherwise is `w` scanned for the entry to name
                    let (h0, squares) = dot_and_squares(&v[0], &w);
                    w0 = norm_from_squares(squares, &w);
                    if !(w0.is_finite() && w0 > 0.0) {
                        check_finite_output(&w, output_error)?;
                    }
                    modified_gram_schmidt(&v, &mut w, h0, |i, c| hcol[i] = c);
                    wn = norm(&w);
                    if wn < MGS_REORTHOGONALISE_BELOW * w0 {
                        let c0 = dot(&w, &v[0]);
                        modified_gram_schmidt(&v, &mut w, c0, |i, c| hcol[i] += c);
                        wn = norm(&w);
                    }
                }
            }
            hcol[j + 1] = wn;
            // apply the previous rotations, then a new one to zero H[j+1, j]
            for i in 0..j {
                let t = cs[i] * hcol[i] + sn[i] * hcol[i + 1];
                hcol[i + 1] = -sn[i] * hcol[i] + cs[i] * hcol[i + 1];
                hcol[i] = t;
            }
            let (c, s) = givens(hcol[j], hcol[j + 1]);
            cs[j] = c;
            sn[j] = s;
            hcol[j] = c * hcol[j] + s * hcol[j + 1];
            hcol[j + 1] = 0.0;
            g[j + 1] = -s * g[j];
            g[j] *= c;
            k += 1;
            report.iterations += 1;
            report.history.push(g[j + 1].abs() / bnorm);
            let happy = wn <= 4.0 * f64::EPSILON * w0 || wn == 0.0;
            if happy || g[j + 1].abs() <= opts.tol * bnorm || k == m || report.iterations >= opts.max_iterations {
                break;
            }
            let mut next = spare.pop().unwrap_or_else(|| vec![0.0; n]);
            next.par_chunks_mut(CHUNK).zip(w.par_chunks(CHUNK)).with_min_len(SERIAL_CHUNKS).for_each(|(v, w)| {
                v.iter_mut().zip(w).for_each(|(v, w)| *v = w / wn);
            });
            v.push(next);
        }
        // back-substitution R y = g (drop directions with a zero pivot: singular A)
        let mut y = vec![0.0; k];
        for i in (0..k).rev() {
            let mut s = g[i];
            for (jj, yj) in y.iter().enumerate().skip(i + 1) {
                s -= h[jj * (m + 1) + i] * yj;
            }
            let d = h[i * (m + 1) + i];
            y[i] = if d.abs() > f64::MIN_POSITIVE * 1e4 { s / d } else { 0.0 };
        }
        // the residual's coordinates t = β e₁ − H̄ y = Qᵀ (g − [R; 0] y) on V_{k+1}
        let mut t = vec![0.0; k + 1];
        for i in 0..k {
            let ry: f64 = (i..k).map(|jj| h[jj * (m + 1) + i] * y[jj]).sum();
            t[i] = g[i] - ry;
        }
        t[k] = g[k];
        for i in (0..k).rev() {
            let (a0, a1) = (t[i], t[i + 1]);
            t[i] = cs[i] * a0 - sn[i] * a1;
            t[i + 1] = sn[i] * a0 + cs[i] * a1;
        }
        // one sweep over the basis: r = V_k t[..k] + t[k] w/‖w‖ and (in w's place) V_k y
        let last = if wn > 0.0 { t[k] / wn } else { 0.0 };
        r.par_chunks_mut(CHUNK).zip(w.par_chunks_mut(CHUNK)).enumerate().with_min_len(SERIAL_CHUNKS).for_each(
            |(ci, (rc, wc))| {
                let start = ci * CHUNK;
                rc.iter_mut().zip(wc.iter()).for_each(|(r, w)| *r = last * w);
                wc.fill(0.0);
                for (i, vi) in v.iter().enumerate().take(k) {
                    let vc = &vi[start..start + rc.len()];
                    for ((r, u), v) in rc.iter_mut().zip(wc.iter_mut()).zip(vc) {
                        *r += t[i] * v;
                        *u += y[i] * v;
                    }
                }
            },
        );
        if identity {
            axpy(1.0, &w, x);
        } else {
            p.apply(&w, &mut z);
            check_finite_output(&z, || format!("{METHOD}: the preconditioner applied to the update"))?;
            axpy(1.0, &z, x);
        }
        a.iterate_moved(&y);
        let previous = beta;
        beta = norm(&r);
        // a finite, non-zero norm means every entry is finite (`norm`); scan only otherwise
        if !(beta.is_finite() && beta > 0.0) {
            check_finite_output(&r, || format!("{METHOD}: the residual after a cycle"))?;
        }
        if beta > opts.tol * bnorm && report.iterations < opts.max_iterations {
            report.restarts += 1;
            report.history.push(beta / bnorm);
            // a cycle that gained nothing (singular or round-off-limited system) three times
            // running: stop rather than spin
            stagnant_cycles = if beta >= 0.999 * previous { stagnant_cycles + 1 } else { 0 };
            if stagnant_cycles >= 3 {
                break;
            }
        }
    }
    report.relative_residual = beta / bnorm;
    report.converged = beta <= opts.tol * bnorm;
    Ok(report)
}

/// Solves `A x = b` for symmetric (possibly indefinite) `A` by preconditioned MINRES (Paige &
/// Saunders 1975): the Lanczos process on `M⁻¹A` in the `M`-inner product with a symmetric
/// positive definite preconditioner `M`, QR of the tridiagonal matrix by Givens rotations, and
/// short recurrences for `x`. The unpreconditioned residual `b − A x` is carried by the same
/// recurrence (the images `A w` of the search directions), so the stopping test is on
/// `‖b − A x‖₂ ≤ tol ‖b‖₂`; it is confirmed on the recomputed true residual, and MINRES is
/// restarted from the current `x` if round-off made the two disagree.
///
/// `x` holds the initial guess on entry and the solution on return. Symmetry of `A` is not
/// checked (a non-symmetric `A` gives a wrong answer or slow convergence); a preconditioner
/// found not to be positive definite (`r·M⁻¹r < 0`) is an input error.
pub fn minres(
    a: &dyn LinearOperator,
    p: &dyn Preconditioner,
    b: &[f64],
    x: &mut [f64],
    opts: &KrylovOptions,
) -> Result<KrylovReport, SolveError> {
    const METHOD: &str = "MINRES";
    let (mut report, bnorm) = begin(METHOD, a, p, b, x, opts)?;
    if report.converged {
        return Ok(report);
    }
    let n = a.dim();
    let eps = f64::EPSILON;
    let mut r = vec![0.0; n]; // the tracked residual b − A x
    let mut rnorm = residual(a, b, x, &mut r, METHOD)?;
    report.history.push(rnorm / bnorm);
    let (mut r1, mut r2, mut y, mut v) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut w, mut w1, mut w2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut aw, mut aw1, mut aw2, mut av) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut stagnant_cycles = 0;
    let not_spd = |val: f64| -> SolveError {
        InputError::new(
            "MINRES preconditioner",
            format!("is not positive definite (r·M⁻¹r = {val:e} < 0), or the operator is not symmetric"),
        )
        .into()
    };
    'outer: while rnorm > opts.tol * bnorm && report.iterations < opts.max_iterations {
        // (re)start the Lanczos process from the current residual
        r1.copy_from_slice(&r);
        p.apply(&r1, &mut y);
        check_finite_output(&y, || format!("{METHOD}: the preconditioner applied to the residual"))?;
        let mut beta1 = dot(&r1, &y);
        if beta1 < 0.0 {
            return Err(not_spd(beta1));
        }
        beta1 = beta1.sqrt();
        if beta1 == 0.0 {
            break;
        }
        r2.copy_from_slice(&r1);
        let (mut oldb, mut beta, mut dbar, mut epsln, mut phibar) = (0.0, beta1, 0.0, 0.0, beta1);
        let (mut cs, mut sn, mut tnorm2) = (-1.0f64, 0.0f64, 0.0f64);
        for buf in [&mut w, &mut w2, &mut aw, &mut aw2] {
            buf.iter_mut().for_each(|t| *t = 0.0);
        }
        let mut itn = 0;
        let previous = rnorm;
        loop {
            itn += 1;
            let it = report.iterations + 1;
            let s = 1.0 / beta;
            v.iter_mut().zip(&y).for_each(|(v, y)| *v = s * y);
            a.apply(&v, &mut y);
            check_finite_output(&y, || format!("{METHOD}: the operator output at iteration {it}"))?;
            av.copy_from_slice(&y);
            if itn >= 2 {
                axpy(-beta / oldb, &r1, &mut y);
            }
            let alfa = dot(&v, &y);
            axpy(-alfa / beta, &r2, &mut y);
            std::mem::swap(&mut r1, &mut r2);
            r2.copy_from_slice(&y);
            p.apply(&r2, &mut y);
            check_finite_output(&y, || format!("{METHOD}: the preconditioner output at iteration {it}"))?;
            oldb = beta;
            let mut beta2 = dot(&r2, &y);
            if beta2 < 0.0 {
                if -beta2 <= 100.0 * eps * norm(&r2) * norm(&y) {
                    beta2 = 0.0;
                } else {
                    return Err(not_spd(beta2));
                }
            }
            beta = beta2.sqrt();
            tnorm2 += alfa * alfa + oldb * oldb + beta * beta;
            // previous rotation, then the new one
            let oldeps = epsln;
            let delta = cs * dbar + sn * alfa;
            let gbar = sn * dbar - cs * alfa;
            epsln = sn * beta;
            dbar = -cs * beta;
            let gamma = gbar.hypot(beta).max(eps * tnorm2.sqrt()).max(f64::MIN_POSITIVE);
            cs = gbar / gamma;
            sn = beta / gamma;
            let phi = cs * phibar;
            phibar *= sn;
            let denom = 1.0 / gamma;
            std::mem::swap(&mut w1, &mut w2);
            std::mem::swap(&mut w2, &mut w);
            std::mem::swap(&mut aw1, &mut aw2);
            std::mem::swap(&mut aw2, &mut aw);
            for i in 0..n {
                w[i] = (v[i] - oldeps * w1[i] - delta * w2[i]) * denom;
                aw[i] = (av[i] - oldeps * aw1[i] - delta * aw2[i]) * denom;
                x[i] += phi * w[i];
                r[i] -= phi * aw[i];
            }
            rnorm = norm(&r);
            report.iterations += 1;
            report.history.push(rnorm / bnorm);
            let invariant = beta <= 10.0 * eps * tnorm2.sqrt();
            if rnorm <= opts.tol * bnorm || invariant || report.iterations >= opts.max_iterations {
                break;
            }
        }
        check_finite_output(x, || format!("{METHOD}: the iterate"))?;
        rnorm = residual(a, b, x, &mut r, METHOD)?;
        if rnorm > opts.tol * bnorm && report.iterations < opts.max_iterations {
            report.restarts += 1;
            report.history.push(rnorm / bnorm);
            stagnant_cycles = if rnorm >= 0.999 * previous { stagnant_cycles + 1 } else { 0 };
            if stagnant_cycles >= 3 {
                break 'outer;
            }
        }
    }
    report.relative_residual = rnorm / bnorm;
    report.converged = rnorm <= opts.tol * bnorm;
    Ok(report)
}

/// The sparse near-field matrix as a Krylov operator (`6N`, reduced units).
impl LinearOperator for crate::lubrication::LubricationMatrix {
    fn dim(&self) -> usize {
        crate::sector::DOF * self.particles()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.mul_vec(x, y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vector(n: usize, seed: usize) -> Vec<f64> {
        (0..n).map(|i| (((i * 7919 + seed * 104_729) % 1013) as f64 / 1013.0 - 0.5) * (1.0 + seed as f64)).collect()
    }

    /// The fused sweeps of modified Gram–Schmidt give the bits of the `dot`–`axpy` loop they
    /// replace, on one chunk, on the serial chunked path and on the parallel one (with 1 and 3
    /// threads), and `dot_and_squares` the bits of `dot`.
    #[test]
    fn fused_modified_gram_schmidt_is_the_bits_of_dot_then_axpy() {
        for n in [1000, 5 * CHUNK + 17, (SERIAL_CHUNKS + 3) * CHUNK * 2 + 5] {
            let v: Vec<Vec<f64>> = (0..5).map(|s| vector(n, s + 1)).collect();
            let w0 = vector(n, 9);
            let mut plain = w0.clone();
            let mut h_plain = Vec::new();
            for vi in &v {
                let c = dot(&plain, vi);
                axpy(-c, vi, &mut plain);
                h_plain.push(c);
            }
            for threads in [1, 3] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let (fused, h_fused, first) = pool.install(|| {
                    let mut w = w0.clone();
                    let (first, squares) = dot_and_squares(&v[0], &w);
                    assert_eq!(squares.to_bits(), dot(&w, &w).to_bits());
                    let mut h = vec![0.0; v.len()];
                    modified_gram_schmidt(&v, &mut w, first, |i, c| h[i] = c);
                    (w, h, first)
                });
                assert_eq!(first.to_bits(), dot(&w0, &v[0]).to_bits(), "n = {n}");
                assert!(
                    fused.iter().zip(&plain).all(|(a, b)| a.to_bits() == b.to_bits()),
                    "n = {n}, {threads} threads"
                );
                assert!(h_fused.iter().zip(&h_plain).all(|(a, b)| a.to_bits() == b.to_bits()), "n = {n}");
            }
        }
    }

    /// `norm_from_squares` is the norm of ordinary vectors to round-off, and falls back to the
    /// scaled norm where the unscaled squares overflow or underflow; it is non-finite exactly
    /// when an entry is (so GMRES may skip its scan for non-finite output when it is finite).
    #[test]
    fn norm_from_squares_is_safe_at_the_extremes() {
        let n = 3 * CHUNK;
        for scale in [1.0, 1e200, 1e-200, 1e-310] {
            let w: Vec<f64> = vector(n, 2).iter().map(|x| x * scale).collect();
            let (_, squares) = dot_and_squares(&w, &w);
            let (fast, exact) = (norm_from_squares(squares, &w), norm(&w));
            assert!(fast.is_finite() && fast > 0.0, "scale {scale}: {fast}");
            assert!((fast - exact).abs() <= 1e-14 * exact, "scale {scale}: {fast} against {exact}");
        }
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut w = vector(n, 3);
            w[n - 5] = bad;
            let (_, squares) = dot_and_squares(&w, &w);
            assert!(!norm_from_squares(squares, &w).is_finite(), "{bad}");
            // the residual's check: `norm` alone is non-finite too
            assert!(!norm(&w).is_finite(), "{bad}");
        }
        // all NaN: the scaled norm is 0 (the maximum skips NaN), which GMRES treats as "scan"
        let w = vec![f64::NAN; n];
        let (_, squares) = dot_and_squares(&w, &w);
        let r = norm_from_squares(squares, &w);
        assert!(!(r.is_finite() && r > 0.0), "{r}");
    }

    /// A non-finite operator output inside a cycle (not at the initial residual) is still
    /// reported, naming the iteration (GMRES scans a vector only when its norm is not finite).
    #[test]
    fn gmres_reports_a_non_finite_operator_output_inside_a_cycle() {
        let n = (SERIAL_CHUNKS + 1) * CHUNK * 2;
        let b = vector(n, 4);
        for (bad, everywhere) in [(f64::NAN, false), (f64::INFINITY, false), (f64::NAN, true)] {
            let calls = std::cell::Cell::new(0);
            let op = FnOperator::new(n, |x: &[f64], y: &mut [f64]| {
                calls.set(calls.get() + 1);
                y.iter_mut().zip(x).enumerate().for_each(|(i, (y, x))| *y = (2.0 + (i % 7) as f64) * x);
                if calls.get() == 4 {
                    if everywhere {
                        y.fill(bad);
                    } else {
                        y[n - 3] = bad;
                    }
                }
            });
            let mut x = vec![0.0; n];
            let opts = KrylovOptions { tol: 1e-14, max_iterations: 50, restart: 50 };
            let err = gmres(&op, &IdentityPreconditioner::new(n), &b, &mut x, &opts).unwrap_err();
            assert!(
                matches!(&err, SolveError::NonFinite(m) if m.contains("operator output at iteration 3")),
                "{bad} (everywhere: {everywhere}): {err}"
            );
        }
    }
}
