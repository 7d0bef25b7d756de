//! The linear complementarity problem of hard contact:
//!
//! ```text
//! find λ ∈ ℝᵐ:   λ ≥ 0,   w = Wλ + q ≥ 0,   λ·w = 0,
//! ```
//!
//! with `W = GᵀMG` the Delassus operator (velocity per force, symmetric positive definite or
//! semidefinite) and `q = ḣ⁰ + (h − δ)/Δt` the drive (velocity) — Yan, Corona, Malhotra,
//! Veerapaneni & Shelley 2020, J. Comput. Phys. 416:109524. For symmetric `W` it is the
//! optimality condition of the convex quadratic programme `min ½λᵀWλ + qᵀλ, λ ≥ 0`; for SPD `W`
//! the solution is unique (W is a P-matrix), for PSD `W` the velocities `w` are unique.
//!
//! **Residual.** Both solvers measure `r = ‖min(ω λ, w)‖∞ / ‖q‖∞` (the minimum map, made
//! dimensionless: `ω` is a scale of `W` — its largest diagonal entry for the dense solver, the
//! Rayleigh quotient `gᵀWg/gᵀg` of the first gradient for the matrix-free one — so `ωλ` is a
//! velocity like `w`). `r = 0` exactly at a solution; `q ≥ 0` gives `λ = 0`, `r = 0`.
//!
//! * [`solve_dense`]: exact reference on a formed `W` — block principal pivoting (Júdice &
//!   Pires 1994, Comput. Oper. Res. 21:587) with Murty's least-index single-pivot fallback, which
//!   terminates finitely for P-matrices (Murty 1974); each pivot is an exact Cholesky solve on the
//!   free set. PSD `W` is handled by proximal-point regularisation (each outer step an SPD LCP for
//!   `W + ρI`, anchored at the last iterate) until the exact residual is met.
//! * [`solve_bbpgd`]: matrix-free projected Barzilai–Borwein gradient (Yan et al. 2020, Alg. 1)
//!   — every iteration one application of `W`.
//! * [`solve_brute_force`]: enumeration of the `2ᵐ` complementary sets (tests, `m ≤ 16`).

use crate::error::SolveError;

/// Solution of an LCP.
#[derive(Clone, Debug, PartialEq)]
pub struct LcpSolution {
    /// The complementary forces `λ ≥ 0` (force).
    pub lambda: Vec<f64>,
    /// `w = Wλ + q ≥ 0` (velocity).
    pub w: Vec<f64>,
    /// Principal pivots (dense solver) taken.
    pub pivots: usize,
    /// The relative minimum-map residual (module documentation).
    pub residual: f64,
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// `‖min(ω λ, w)‖∞ / ‖q‖∞` (0 when `q = 0` and `λ = w = 0`); module documentation.
pub fn minimum_map_residual(lambda: &[f64], w: &[f64], q: &[f64], omega: f64) -> f64 {
    let m = lambda.iter().zip(w).fold(0.0f64, |m, (l, x)| m.max((omega * l).min(*x).abs()));
    let qn = inf_norm(q);
    if qn > 0.0 {
        m / qn
    } else {
        m
    }
}

fn matvec(w: &[f64], x: &[f64], q: &[f64]) -> Vec<f64> {
    let m = q.len();
    (0..m).map(|r| q[r] + (0..m).map(|c| w[r * m + c] * x[c]).sum::<f64>()).collect()
}

/// Cholesky solve of the principal subsystem `W_FF x = b` (`F` = `idx`); `None` if not
/// numerically positive definite.
fn cholesky_solve(w: &[f64], m: usize, idx: &[usize], b: &[f64]) -> Option<Vec<f64>> {
    let k = idx.len();
    let mut l = vec![0.0; k * k];
    let dmax = idx.iter().fold(0.0f64, |a, &i| a.max(w[i * m + i]));
    for r in 0..k {
        for c in 0..=r {
            let mut s = w[idx[r] * m + idx[c]];
            for t in 0..c {
                s -= l[r * k + t] * l[c * k + t];
            }
            if r == c {
                if s.is_nan() || s <= 1e-13 * dmax {
                    return None;
                }
                l[r * k + r] = s.sqrt();
            } else {
                l[r * k + c] = s / l[c * k + c];
            }
        }
    }
    let mut y = b.to_vec();
    for r in 0..k {
        for t in 0..r {
            y[r] -= l[r * k + t] * y[t];
        }
        y[r] /= l[r * k + r];
    }
    for r in (0..k).rev() {
        for t in r + 1..k {
            y[r] -= l[t * k + r] * y[t];
        }
        y[r] /= l[r * k + r];
    }
    Some(y)
}

fn check_dense(w: &[f64], q: &[f64]) -> Result<usize, SolveError> {
    let m = q.len();
    if w.len() != m * m {
        return Err(SolveError::Input(crate::error::InputError::new(
            "contact.delassus",
            format!("has {} entries for {m} contacts (expected {})", w.len(), m * m),
        )));
    }
    if w.iter().chain(q).any(|v| !v.is_finite()) {
        return Err(SolveError::NonFinite("the contact LCP data W or q".into()));
    }
    let scale = inf_norm(w);
    for r in 0..m {
        for c in r + 1..m {
            if (w[r * m + c] - w[c * m + r]).abs() > 1e-10 * scale {
                return Err(SolveError::Input(crate::error::InputError::new(
                    "contact.delassus",
                    format!("is not symmetric (W[{r}][{c}] ≠ W[{c}][{r}]); the mobility is not self-adjoint"),
                )));
            }
        }
        if w[r * m + r] < 0.0 {
            return Err(SolveError::NotPositiveDefinite("the contact Delassus operator"));
        }
    }
    Ok(m)
}

/// Block principal pivoting for SPD `w`; `None` when a principal subsystem is not positive
/// definite, `Err` on the pivot cap.
fn bpp(w: &[f64], q: &[f64]) -> Result<Option<(Vec<f64>, usize)>, SolveError> {
    let m = q.len();
    let qn = inf_norm(q);
    let tol = 1e-14 * qn;
    let mut free = vec![false; m];
    let mut lambda = vec![0.0; m];
    let (mut ninf, mut backup) = (m + 1, 3usize);
    let cap = 50 * m + 100;
    for pivots in 0..cap {
        let idx: Vec<usize> = (0..m).filter(|&i| free[i]).collect();
        let b: Vec<f64> = idx.iter().map(|&i| -q[i]).collect();
        let x = match cholesky_solve(w, m, &idx, &b) {
            Some(x) => x,
            None => return Ok(None),
        };
        lambda.iter_mut().for_each(|v| *v = 0.0);
        for (k, &i) in idx.iter().enumerate() {
            lambda[i] = x[k];
        }
        let wv = matvec(w, &lambda, q);
        let bad: Vec<usize> = (0..m).filter(|&i| if free[i] { lambda[i] < -tol } else { wv[i] < -tol }).collect();
        if bad.is_empty() {
            return Ok(Some((lambda, pivots)));
        }
        if bad.len() < ninf {
            ninf = bad.len();
            backup = 3;
            bad.iter().for_each(|&i| free[i] = !free[i]);
        } else if backup > 0 {
            backup -= 1;
            bad.iter().for_each(|&i| free[i] = !free[i]);
        } else {
            let i = *bad.last().unwrap();
            free[i] = !free[i];
        }
    }
    Err(SolveError::NotConverged(format!("block principal pivoting took more than {cap} pivots on {m} contacts")))
}

fn finish(w: &[f64], q: &[f64], mut lambda: Vec<f64>, pivots: usize) -> LcpSolution {
    let m = q.len();
    lambda.iter_mut().for_each(|v| *v = v.max(0.0));
    let wv = matvec(w, &lambda, q);
    let omega = (0..m).fold(0.0f64, |a, i| a.max(w[i * m + i]));
    let residual = minimum_map_residual(&lambda, &wv, q, omega);
    LcpSolution { lambda, w: wv, pivots, residual }
}

/// Exact solution of the LCP for a formed symmetric PSD/SPD `w` (row-major `m × m`, velocity
/// per force) and drive `q` (velocity). On return the residual is `≤ 1e-12` (relative, module
/// documentation) or an error is returned: `Input` for a malformed/non-symmetric `W`,
/// `NonFinite`, `NotPositiveDefinite` for a negative diagonal, `NotConverged` when the pivot
/// cap (`50m + 100` per solve) or the proximal cap (400 outer steps) is hit — e.g. an infeasible
/// PSD problem (no solution exists). Never loops without bound.
pub fn solve_dense(w: &[f64], q: &[f64]) -> Result<LcpSolution, SolveError> {
    let m = check_dense(w, q)?;
    if m == 0 {
        return Ok(LcpSolution { lambda: vec![], w: vec![], pivots: 0, residual: 0.0 });
    }
    if let Some((lambda, pivots)) = bpp(w, q)? {
        let s = finish(w, q, lambda, pivots);
        if s.residual <= 1e-12 {
            return Ok(s);
        }
    }
    // PSD (or ill-conditioned): proximal point λ_{k+1} = LCP(W + ρI, q − ρλ_k).
    let dmax = (0..m).fold(0.0f64, |a, i| a.max(w[i * m + i])).max(f64::MIN_POSITIVE);
    let rho = 1e-3 * dmax;
    let mut wr = w.to_vec();
    for i in 0..m {
        wr[i * m + i] += rho;
    }
    let mut lambda = vec![0.0; m];
    let mut pivots = 0;
    let mut best: Option<LcpSolution> = None;
    for _ in 0..400 {
        let qr: Vec<f64> = (0..m).map(|i| q[i] - rho * lambda[i]).collect();
        let (l, p) =
            bpp(&wr, &qr)?.ok_or(SolveError::NotPositiveDefinite("the regularised contact operator W + ρI"))?;
        pivots += p;
        lambda = l;
        let s = finish(w, q, lambda.clone(), pivots);
        if s.residual <= 1e-13 {
            return Ok(s);
        }
        if best.as_ref().is_none_or(|b| s.residual < b.residual) {
            best = Some(s);
        }
    }
    match best {
        Some(b) if b.residual <= 1e-12 => Ok(b),
        b => Err(SolveError::NotConverged(format!(
            "the semidefinite contact LCP reached residual {:e} after 400 proximal steps (infeasible or nearly so)",
            b.map_or(f64::NAN, |b| b.residual)
        ))),
    }
}

/// Brute force: tries every complementary set `F ⊆ {0..m}` (`W_FF λ_F = −q_F`, `λ_G = 0`) and
/// returns the feasible one with the smallest residual (tests; `m ≤ 16`). `None` if none is
/// feasible to `1e-10`.
pub fn solve_brute_force(w: &[f64], q: &[f64]) -> Option<LcpSolution> {
    let m = q.len();
    assert!(m <= 16 && w.len() == m * m);
    let qn = inf_norm(q).max(f64::MIN_POSITIVE);
    let mut best: Option<LcpSolution> = None;
    for mask in 0u32..(1 << m) {
        let idx: Vec<usize> = (0..m).filter(|&i| mask >> i & 1 == 1).collect();
        let b: Vec<f64> = idx.iter().map(|&i| -q[i]).collect();
        let Some(x) = cholesky_solve(w, m, &idx, &b) else { continue };
        let mut lambda = vec![0.0; m];
        for (k, &i) in idx.iter().enumerate() {
            lambda[i] = x[k];
        }
        let wv = matvec(w, &lambda, q);
        if lambda.iter().chain(&wv).all(|&v| v >= -1e-10 * qn) {
            let s = finish(w, q, lambda, 0);
            if best.as_ref().is_none_or(|b| s.residual < b.residual) {
                best = Some(s);
            }
        }
    }
    best
}

/// Memory of the non-monotone acceptance test in [`solve_bbpgd`] (Grippo, Lampariello &
/// Lucidi 1986; Birgin, Martínez & Raydan 2000).
pub const NONMONOTONE_MEMORY: usize = 10;

/// Settings of [`solve_bbpgd`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BbOptions {
    /// Stop when the relative minimum-map residual is `≤ tolerance` (default `1e-8`).
    pub tolerance: f64,
    /// Most iterations (applications of `W` after the first two; default 2000).
    pub max_iterations: usize,
}

impl Default for BbOptions {
    fn default() -> Self {
        Self { tolerance: 1e-8, max_iterations: 2000 }
    }
}

/// What [`solve_bbpgd`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BbReport {
    /// Gradient-projection iterations taken.
    pub iterations: usize,
    /// Applications of `W` (iterations + 2 start-up applications, or 1 when the warm start
    /// already satisfies the tolerance).
    pub applications: usize,
    /// Final relative minimum-map residual `‖min(ωλ, Wλ + q)‖∞/‖q‖∞`.
    pub residual: f64,
    /// True when `residual ≤ tolerance`.
    pub converged: bool,
}

/// Projected Barzilai–Borwein gradient descent for `min ½λᵀWλ + qᵀλ, λ ≥ 0` (Yan et al. 2020,
/// Alg. 1, "BBPGD"), matrix-free: `apply(x, out)` must set `out = W x` (velocity per force; in
/// production one warm-started hydrodynamic solve) and may fail with the caller's error `E`,
/// which is passed through.
///
/// `lambda` holds the warm start on entry (negative entries are projected to 0) and the result
/// on return. Iteration: `λ ← max(λ − α g, 0)`, `g = Wλ + q`, with BB step lengths alternating
/// `α = sᵀs/sᵀy` and `sᵀy/yᵀy` (`s`, `y` the changes of `λ` and `g`), the first one
/// `α₀ = gᵀg/gᵀWg`; a non-positive curvature `sᵀy ≤ 0` (a step in the null space of a PSD `W`)
/// keeps the last step length. Safeguard (spectral projected gradient, Birgin, Martínez &
/// Raydan 2000): the full step to `λ⁺` is taken when the objective `f = ½λᵀWλ + qᵀλ` passes the
/// non-monotone Armijo test against the last [`NONMONOTONE_MEMORY`] values, otherwise the exact
/// minimiser along the feasible segment `[λ, λ⁺]`. Since `W(λ⁺ − λ) = g⁺ − g` this costs no
/// extra application and makes the iteration globally convergent (Birgin et al. 2000). On
/// rank-deficient `W` (more contacts than particle degrees of freedom) convergence is much
/// slower than on SPD `W` (tests/contact.rs: ~40 iterations to 1e-10 for SPD up to 60
/// contacts, up to ~10⁴ to 1e-8 for rank m/2); the dense solver is the fallback there. Stops when the residual (module documentation, with
/// `ω = 1/α₀`) is `≤ options.tolerance` or after `options.max_iterations`; `converged` in the
/// report says which.
pub fn solve_bbpgd<E>(
    apply: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
    q: &[f64],
    lambda: &mut [f64],
    options: BbOptions,
) -> Result<BbReport, E> {
    let m = q.len();
    solve_bbpgd_box(apply, q, &vec![0.0; m], &vec![f64::INFINITY; m], lambda, options)
}

/// The box-constrained form of [`solve_bbpgd`]: `min ½xᵀWx + qᵀx` over `lower ≤ x ≤ upper`
/// (`lower` finite, `upper` possibly `+∞`, `lower ≤ upper`, and `0` in every box), by the same
/// projected Barzilai–Borwein iteration with the projection `clamp(x, lower, upper)` and the
/// residual `‖mid(ω(x − lower), g, ω(x − upper))‖∞ / ‖q‖∞` (the natural map; `mid` the median).
/// With `lower = 0`, `upper = ∞` every operation is that of the LCP iteration, bit for bit
/// (`mid(ωx, g, −∞) = min(ωx, g)`). Used for the tangential Coulomb problem `|f| ≤ μλ`
/// ([`super::friction`]); its optimality conditions are Coulomb's stick/slip conditions.
pub fn solve_bbpgd_box<E>(
    mut apply: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
    q: &[f64],
    lower: &[f64],
    upper: &[f64],
    lambda: &mut [f64],
    options: BbOptions,
) -> Result<BbReport, E> {
    let m = q.len();
    assert_eq!(lambda.len(), m);
    assert!(lower.len() == m && upper.len() == m);
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let clamp = |v: f64, i: usize| v.max(lower[i]).min(upper[i]);
    for (i, v) in lambda.iter_mut().enumerate() {
        *v = if v.is_finite() { clamp(*v, i) } else { clamp(0.0, i) };
    }
    if m == 0 || inf_norm(q) == 0.0 {
        for (i, v) in lambda.iter_mut().enumerate() {
            *v = clamp(0.0, i);
        }
        return Ok(BbReport { iterations: 0, applications: 0, residual: 0.0, converged: true });
    }
    let residual_of = |l: &[f64], g: &[f64], omega: f64| {
        let r = (0..m).fold(0.0f64, |r, i| {
            let (a, c) = (omega * (l[i] - lower[i]), omega * (l[i] - upper[i]));
            r.max(a.min(g[i]).max(a.max(g[i]).min(c)).abs())
        });
        let qn = inf_norm(q);
        if qn > 0.0 {
            r / qn
        } else {
            r
        }
    };
    let mut g = vec![0.0; m];
    apply(lambda, &mut g)?;
    g.iter_mut().zip(q).for_each(|(x, b)| *x += b);
    let mut applications = 1;
    // ω for the residual and α₀ from the Rayleigh quotient of the first gradient (of the
    // projected gradient at the bounds, so a pure release costs nothing)
    let pg: Vec<f64> = (0..m)
        .map(|i| {
            let (l, x) = (lambda[i], g[i]);
            if (l > lower[i] || x < 0.0) && (l < upper[i] || x > 0.0) {
                x
            } else {
                0.0
            }
        })
        .collect();
    if inf_norm(&pg) == 0.0 {
        return Ok(BbReport { iterations: 0, applications, residual: 0.0, converged: true });
    }
    let mut wg = vec![0.0; m];
    apply(&pg, &mut wg)?;
    applications += 1;
    let curv = dot(&pg, &wg);
    let mut alpha = if curv > 0.0 { dot(&pg, &pg) / curv } else { 1.0 };
    let omega = 1.0 / alpha;
    let mut residual = residual_of(lambda, &g, omega);
    if residual <= options.tolerance {
        return Ok(BbReport { iterations: 0, applications, residual, converged: true });
    }
    let mut new = vec![0.0; m];
    let mut gnew = vec![0.0; m];
    // objective f(λ) = ½λᵀWλ + qᵀλ = ½ λ·(g + q): free, given g
    let objective =
        |l: &[f64], g: &[f64]| 0.5 * l.iter().zip(g.iter().zip(q)).map(|(l, (g, q))| l * (g + q)).sum::<f64>();
    let mut recent = std::collections::VecDeque::with_capacity(NONMONOTONE_MEMORY);
    recent.push_back(objective(lambda, &g));
    for k in 1..=options.max_iterations {
        for i in 0..m {
            new[i] = clamp(lambda[i] - alpha * g[i], i);
        }
        apply(&new, &mut gnew)?;
        applications += 1;
        gnew.iter_mut().zip(q).for_each(|(x, b)| *x += b);
        // d = λ⁺ − λ, Wd = g⁺ − g: f along the (feasible) segment λ + t d is the quadratic
        // f + t g·d + ½t² d·Wd, so the safeguard costs no extra application
        // (held in `new` and `gnew`)
        let (mut gd, mut dwd) = (0.0, 0.0);
        for i in 0..m {
            let (d, wd) = (new[i] - lambda[i], gnew[i] - g[i]);
            (new[i], gnew[i]) = (d, wd);
            gd += g[i] * d;
            dwd += d * wd;
        }
        let t = step_length(&recent, recent.back().copied().unwrap_or(0.0) + gd + 0.5 * dwd, gd, dwd);
        let moved = advance(lambda, &mut g, t, &new, &gnew);
        if t < 1.0 {
            for (i, v) in lambda.iter_mut().enumerate() {
                *v = clamp(*v, i);
            }
        }
        if recent.len() == NONMONOTONE_MEMORY {
            recent.pop_front();
        }
        recent.push_back(objective(lambda, &g));
        residual = residual_of(lambda, &g, omega);
        if residual <= options.tolerance {
            return Ok(BbReport { iterations: k, applications, residual, converged: true });
        }
        alpha = next_alpha(k, alpha, moved);
    }
    Ok(BbReport { iterations: options.max_iterations, applications, residual, converged: false })
}

/// What [`solve_bbpgd_warm`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WarmReport {
    /// Gradient-projection iterations taken (each one application of `W`).
    pub iterations: usize,
    /// Applications of `W`: the iterations, plus one when no step length was given.
    pub applications: usize,
    /// Final residual `‖min(ωλ, g)‖∞ / scale`.
    pub residual: f64,
    /// True when `residual ≤ tolerance`.
    pub converged: bool,
    /// The first step length `α₀` used (`1/ω`): pass it to the next, similar problem.
    pub alpha0: f64,
}

/// Projected Barzilai–Borwein for `min ½λᵀWλ + qᵀλ, λ ≥ 0` continued from a warm start whose
/// gradient is already known — the iteration of [`solve_bbpgd`] written on the *changes* of `λ`,
/// so that a caller who has solved the configuration with the warm-start forces applied (one
/// hydrodynamic solve gives both `Wλ + q` and the velocities) pays one application of `W` per
/// iteration and none to start.
///
/// On entry `lambda` is the warm start (`≥ 0`) and `g = Wλ + q` its gradient; on return both
/// hold the result. `step(d, out)` must set `out = W d` for a change `d` of the forces and
/// remember what it needs to apply it (in production the velocity change `M G d`);
/// `accept(t)` then says that `λ + t d` was taken (`0 < t ≤ 1`), so the caller adds `t` times
/// that remembered change. `alpha0` is the first step length (`α₀ = gᵀg/gᵀWg` of a similar
/// problem, e.g. the previous time step's); `None` measures it on the projected gradient with
/// one application of `step` that is *not* accepted. Residual: `‖min(ωλ, g)‖∞ / scale`,
/// `ω = 1/α₀` and `scale` the caller's velocity scale (the tolerance on `g` in its units).
/// Safeguard as in [`solve_bbpgd`] (non-monotone Armijo on the objective tracked by its
/// changes, `Δf = t g·d + ½t² d·Wd`, else the exact minimiser on the segment).
#[allow(clippy::too_many_arguments)]
pub fn solve_bbpgd_warm<E>(
    mut step: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
    mut accept: impl FnMut(f64),
    scale: f64,
    lambda: &mut [f64],
    g: &mut [f64],
    alpha0: Option<f64>,
    options: BbOptions,
) -> Result<WarmReport, E> {
    let m = lambda.len();
    assert_eq!(g.len(), m);
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    for v in lambda.iter_mut() {
        *v = if v.is_finite() { v.max(0.0) } else { 0.0 };
    }
    let scale = if scale > 0.0 && scale.is_finite() { scale } else { 1.0 };
    let residual_of =
        |l: &[f64], g: &[f64], omega: f64| (0..m).fold(0.0f64, |r, i| r.max((omega * l[i]).min(g[i]).abs())) / scale;
    let mut applications = 0;
    // the projected gradient: zero where a released pair is held at λ = 0 by g ≥ 0
    let pg: Vec<f64> = (0..m).map(|i| if lambda[i] > 0.0 || g[i] < 0.0 { g[i] } else { 0.0 }).collect();
    if pg.iter().all(|v| *v == 0.0) {
        return Ok(WarmReport {
            iterations: 0,
            applications,
            residual: 0.0,
            converged: true,
            alpha0: alpha0.unwrap_or(0.0),
        });
    }
    let mut alpha = match alpha0 {
        Some(a) if a > 0.0 && a.is_finite() => a,
        _ => {
            let mut wg = vec![0.0; m];
            step(&pg, &mut wg)?;
            applications += 1;
            let curv = dot(&pg, &wg);
            if curv > 0.0 {
                dot(&pg, &pg) / curv
            } else {
                1.0
            }
        }
    };
    let alpha_first = alpha;
    let omega = 1.0 / alpha;
    let mut residual = residual_of(lambda, g, omega);
    if residual <= options.tolerance {
        return Ok(WarmReport { iterations: 0, applications, residual, converged: true, alpha0: alpha_first });
    }
    let mut d = vec![0.0; m];
    let mut wd = vec![0.0; m];
    let mut f = 0.0;
    let mut recent = std::collections::VecDeque::with_capacity(NONMONOTONE_MEMORY);
    recent.push_back(f);
    for k in 1..=options.max_iterations {
        for i in 0..m {
            d[i] = (lambda[i] - alpha * g[i]).max(0.0) - lambda[i];
        }
        step(&d, &mut wd)?;
        applications += 1;
        let gd = dot(g, &d);
        let dwd = dot(&d, &wd);
        let t = step_length(&recent, f + gd + 0.5 * dwd, gd, dwd);
        accept(t);
        f += t * gd + 0.5 * t * t * dwd;
        let moved = advance(lambda, g, t, &d, &wd);
        if t < 1.0 {
            // λ + t d stays in the box exactly up to rounding; entries that rounding took
            // below zero are already at zero to that precision
            for v in lambda.iter_mut() {
                *v = v.max(0.0);
            }
        }
        if recent.len() == NONMONOTONE_MEMORY {
            recent.pop_front();
        }
        recent.push_back(f);
        residual = residual_of(lambda, g, omega);
        if residual <= options.tolerance {
            return Ok(WarmReport { iterations: k, applications, residual, converged: true, alpha0: alpha_first });
        }
        alpha = next_alpha(k, alpha, moved);
    }
    Ok(WarmReport { iterations: options.max_iterations, applications, residual, converged: false, alpha0: alpha_first })
}

/// The step length along `d` of a projected Barzilai–Borwein iteration: the full step when the
/// objective after it, `f_full`, stays within the non-monotone Armijo margin (`1e-4 g·d`) of the
/// largest of the `recent` objectives, or when `W` shows no positive curvature along `d`
/// (`d·Wd ≤ 0`); else the exact minimiser `−g·d / d·Wd` of the quadratic on the segment,
/// clamped to `[0, 1]`.
fn step_length(recent: &std::collections::VecDeque<f64>, f_full: f64, gd: f64, dwd: f64) -> f64 {
    let fmax = recent.iter().fold(f64::NEG_INFINITY, |a: f64, &b| a.max(b));
    if f_full <= fmax + 1e-4 * gd || dwd <= 0.0 {
        1.0
    } else {
        (-gd / dwd).clamp(0.0, 1.0)
    }
}

/// Takes the step `s = t d`: `λ += s` and, the objective being quadratic, its gradient
/// `g += y` with `y = t Wd` (`wd`); returns `(s·s, s·y, y·y)`, what the next Barzilai–Borwein
/// step length is made of.
fn advance(lambda: &mut [f64], g: &mut [f64], t: f64, d: &[f64], wd: &[f64]) -> (f64, f64, f64) {
    let (mut ss, mut sy, mut yy) = (0.0, 0.0, 0.0);
    for i in 0..lambda.len() {
        let (s, y) = (t * d[i], t * wd[i]);
        lambda[i] += s;
        g[i] += y;
        ss += s * s;
        sy += s * y;
        yy += y * y;
    }
    (ss, sy, yy)
}

/// The Barzilai–Borwein step length after iteration `k`, alternating BB1 `s·s / s·y` (odd `k`)
/// and BB2 `s·y / y·y` (even `k`); `alpha` is kept when the step measured no positive
/// curvature (`s·y ≤ 0`).
fn next_alpha(k: usize, alpha: f64, (ss, sy, yy): (f64, f64, f64)) -> f64 {
    if sy > 0.0 {
        if k % 2 == 1 {
            ss / sy
        } else {
            sy / yy
        }
    } else {
        alpha
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_single_contact_is_held_or_released() {
        // approaching (q < 0): λ = −q/W, w = 0; separating (q > 0): released, λ = 0
        let s = solve_dense(&[2.0], &[-3.0]).unwrap();
        assert!((s.lambda[0] - 1.5).abs() < 1e-15 && s.w[0].abs() < 1e-15);
        let s = solve_dense(&[2.0], &[0.5]).unwrap();
        assert_eq!(s.lambda[0], 0.0);
        let mut l = vec![10.0];
        let r = solve_bbpgd(
            |x: &[f64], o: &mut [f64]| -> Result<(), ()> {
                o[0] = 2.0 * x[0];
                Ok(())
            },
            &[0.5],
            &mut l,
            BbOptions::default(),
        )
        .unwrap();
        assert!(r.converged && l[0] == 0.0, "{r:?} {l:?}");
    }

    #[test]
    fn the_warm_iteration_reaches_the_dense_answer_from_any_start() {
        // an SPD 3×3 W with one pair released at the solution: the warm iteration, started from
        // a wrong active set, ends at the exact LCP answer and its gradient
        let w = [4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0];
        let q = [-2.0, 1.5, -1.0];
        let exact = solve_dense(&w, &q).unwrap();
        let apply = |x: &[f64], o: &mut [f64]| {
            for r in 0..3 {
                o[r] = (0..3).map(|c| w[3 * r + c] * x[c]).sum();
            }
        };
        for start in [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [0.0, 2.0, 0.1]] {
            let mut l = start.to_vec();
            let mut g = vec![0.0; 3];
            apply(&l, &mut g);
            g.iter_mut().zip(&q).for_each(|(a, b)| *a += b);
            let mut accepted = 0.0;
            let r = solve_bbpgd_warm(
                |d: &[f64], o: &mut [f64]| -> Result<(), ()> {
                    apply(d, o);
                    Ok(())
                },
                |t| accepted += t,
                1.0,
                &mut l,
                &mut g,
                None,
                BbOptions { tolerance: 1e-12, max_iterations: 200 },
            )
            .unwrap();
            assert!(r.converged && accepted > 0.0, "{r:?}");
            for i in 0..3 {
                assert!((l[i] - exact.lambda[i]).abs() < 1e-10, "{l:?} vs {:?}", exact.lambda);
                assert!((g[i] - exact.w[i]).abs() < 1e-10, "{g:?} vs {:?}", exact.w);
            }
        }
    }
}
