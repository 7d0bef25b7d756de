//! Coulomb friction at hard contacts (roll–slip; Wilson & Davis 2000 JFM 421:339, 2002 JFM
//! 452:425; Davis, Zhao, Galvin & Wilson 2003 Phil. Trans. R. Soc. A 361:871).
//!
//! # The problem
//! Per contact `α` a normal force `λ_α ≥ 0` (repulsive) and a tangential force `f_α` (force on
//! `i` along `t_α = ẑ × n_α`, `−f_α t_α` on `j`; [`super::geometry`] states the maps). With the
//! unknowns ordered `x = (λ_0 … λ_{m−1}, f_0 … f_{m−1})` the contact velocities are affine,
//!
//! ```text
//! (ḣ, v) = W x + q,     W = GᵀMG (2m × 2m, symmetric PSD),    q = (ḣ⁰, v⁰),
//! ```
//!
//! `ḣ` the approach rates (opening positive) and `v` the slip rates of the contact points (of
//! `i`'s relative to `j`'s, along `t`). Hard contact with Coulomb's law (`μ` the coefficient):
//!
//! ```text
//! 0 ≤ λ ⟂ ḣ ≥ 0;     |f| ≤ μλ;     |f| < μλ ⇒ v = 0 (stick);     |f| = μλ ⇒ f v ≤ 0 (slip).
//! ```
//!
//! The friction force opposes the slip of `i`'s contact point relative to `j`'s. The power the
//! contact forces put into the particles is `λḣ + f v`; at a solution `λḣ = 0` and `f v = 0`
//! (stick) or `−μλ|v|` (slip): friction only dissipates. (The sign of the tangential force is
//! what Wilson & Davis 2002 correct in their 2000 paper; here it follows from the slip
//! kinematics of [`super::geometry::ContactMap::apply_gt_tangential`].)
//!
//! In the monolayer the tangent plane of a contact meets the plane of motion in one line, so the
//! friction "cone" is the interval `[−μλ, μλ]` and the polyhedral formulation of Stewart &
//! Trinkle (1996, Int. J. Numer. Methods Eng. 39:2673) is **exact**: with `f = β⁺ − β⁻` and the
//! slip magnitude `γ`,
//!
//! ```text
//! 0 ≤ λ  ⟂ ḣ            ≥ 0
//! 0 ≤ β⁺ ⟂ γ + v        ≥ 0          (β⁺ > 0 ⇒ v = −γ ≤ 0)
//! 0 ≤ β⁻ ⟂ γ − v        ≥ 0          (β⁻ > 0 ⇒ v = +γ ≥ 0)
//! 0 ≤ γ  ⟂ μλ − β⁺ − β⁻ ≥ 0          (γ > 0 ⇒ sliding at the bound)
//! ```
//!
//! — an LCP of size `4m` with a non-symmetric matrix (the `μ` block). Stick: `γ = 0`, so
//! `|v| ≤ 0`; slip: `γ = |v|`, `β⁺ + β⁻ = μλ`. At `μ = 0` it reduces to the normal LCP of
//! [`super::lcp`] with `f = 0`.
//!
//! # Solvers
//! * [`solve_dense`] — the exact reference on a formed `W`: Lemke's complementary pivoting
//!   (Lemke 1965; Cottle, Pang & Stone, *The Linear Complementarity Problem*, 1992, §4.4) with
//!   the lexicographic ratio test (no cycling on the degenerate rows `γ`, whose drive is 0),
//!   which processes the Stewart–Trinkle LCP for PSD `W` (Anitescu & Potra 1997, Nonlinear Dyn.
//!   14:231). The contact states it finds (separated, stick, slip ±) are then **polished**: the
//!   equalities of those states (`ḣ = 0` loaded, `v = 0` stick, `f = ±μλ` slip) are solved as
//!   one linear system by LU with partial pivoting and every condition is checked; the result is
//!   returned only when its residual ([`coulomb_residual`]) is `≤ 1e-12`.
//! * [`solve_staggered`] — matrix-free, for the fast path: staggered projections (Kaufman,
//!   Sueda, James & Pai 2008, ACM Trans. Graph. 27:164): alternately the normal LCP with `f`
//!   fixed (SPD, projected Barzilai–Borwein, [`super::lcp::solve_bbpgd`]) and the tangential
//!   box-constrained QP `min ½fᵀW_tt f + (v⁰ + W_tn λ)ᵀf, |f| ≤ μλ` with `λ` fixed (convex; its
//!   optimality conditions are exactly Coulomb's law for that `λ`; box-projected
//!   Barzilai–Borwein, [`super::lcp::solve_bbpgd_box`]), each warm-started from the last
//!   iterate, to a fixed point — which is a solution of the full problem. Exact Coulomb is
//!   kept; the cone complementarity relaxation (Anitescu 2006), a single convex QP, was not
//!   chosen: it replaces the non-penetration condition by `ḣ = μ|v|` at sliding contacts, an
//!   artificial dilatancy.
//! * [`solve_brute_force`] — enumeration of the `4ᵐ` contact states (tests, `m ≤ 7`).
//!
//! # Residual
//! `r = max_α max(|min(ωλ, ḣ)|, |mid(ω(f + μλ), v, ω(f − μλ))|) / ‖q‖∞` — the minimum map of the
//! normal condition and the natural map of the box condition (`mid` the median), made
//! dimensionless with a scale `ω` of `W` (velocity per force). `r = 0` exactly at a solution.

use super::lcp::{solve_bbpgd, solve_bbpgd_box, BbOptions};
use crate::error::SolveError;

/// A solution of the frictional contact problem (units: forces as `λ`, velocities as `q`).
#[derive(Clone, Debug, PartialEq)]
pub struct FrictionSolution {
    /// Normal forces `λ ≥ 0`.
    pub lambda: Vec<f64>,
    /// Tangential forces `f` (`|f| ≤ μλ`; on `i` along `t`).
    pub tangential: Vec<f64>,
    /// Approach rates `ḣ = (Wx + q)_n ≥ 0`.
    pub normal_rates: Vec<f64>,
    /// Slip rates `v = (Wx + q)_t`.
    pub slip_rates: Vec<f64>,
    /// Lemke pivots (dense) or outer staggered iterations (matrix-free).
    pub iterations: usize,
    /// The relative residual ([`coulomb_residual`]).
    pub residual: f64,
}

/// The state of one contact in a solution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContactState {
    /// `λ = 0`, `f = 0`.
    Separated,
    /// Loaded, `v = 0`, `|f| ≤ μλ`.
    Stick,
    /// Loaded and sliding at `f = +μλ` (`v ≤ 0`).
    SlipPositive,
    /// Loaded and sliding at `f = −μλ` (`v ≥ 0`).
    SlipNegative,
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

fn median(a: f64, b: f64, c: f64) -> f64 {
    a.min(b).max(a.max(b).min(c))
}

/// The relative residual of the module documentation for normal forces `lambda`, tangential
/// forces `f`, approach rates `hdot`, slip rates `v`, coefficient `mu`, scale `omega` (velocity
/// per force) and drive norm `qnorm` (velocity; 1 is used when it is 0).
pub fn coulomb_residual(lambda: &[f64], f: &[f64], hdot: &[f64], v: &[f64], mu: f64, omega: f64, qnorm: f64) -> f64 {
    let mut r = 0.0f64;
    for k in 0..lambda.len() {
        let (l, t) = (lambda[k], f[k]);
        r = r.max((omega * l).min(hdot[k]).abs());
        let b = mu * l;
        r = r.max(median(omega * (t + b), v[k], omega * (t - b)).abs());
        if l < 0.0 {
            r = r.max(omega * l.abs());
        }
    }
    if qnorm > 0.0 {
        r / qnorm
    } else {
        r
    }
}

/// `W x + q` for a row-major `n × n` `w`.
fn affine(w: &[f64], x: &[f64], q: &[f64]) -> Vec<f64> {
    let n = q.len();
    (0..n).map(|r| q[r] + (0..n).map(|c| w[r * n + c] * x[c]).sum::<f64>()).collect()
}

fn check_input(w: &[f64], q: &[f64], mu: f64) -> Result<usize, SolveError> {
    let n = q.len();
    if n % 2 != 0 || w.len() != n * n {
        return Err(SolveError::Input(crate::error::InputError::new(
            "contact.delassus",
            format!("has {} entries and a drive of {n} for a frictional problem (expected 2m and (2m)²)", w.len()),
        )));
    }
    if !mu.is_finite() || mu < 0.0 {
        return Err(SolveError::Input(crate::error::InputError::new(
            "contact.friction",
            format!("must be finite and ≥ 0, got {mu}"),
        )));
    }
    if w.iter().chain(q).any(|v| !v.is_finite()) {
        return Err(SolveError::NonFinite("the frictional contact data W or q".into()));
    }
    let scale = inf_norm(w);
    for r in 0..n {
        for c in r + 1..n {
            if (w[r * n + c] - w[c * n + r]).abs() > 1e-10 * scale {
                return Err(SolveError::Input(crate::error::InputError::new(
                    "contact.delassus",
                    format!("is not symmetric (W[{r}][{c}] ≠ W[{c}][{r}]); the mobility is not self-adjoint"),
                )));
            }
        }
        if w[r * n + r] < 0.0 {
            return Err(SolveError::NotPositiveDefinite("the frictional contact Delassus operator"));
        }
    }
    Ok(n / 2)
}

/// The scale `ω` of a formed `W`: its largest diagonal entry of the normal block (velocity per
/// force; 1 if zero).
fn dense_omega(w: &[f64], m: usize) -> f64 {
    let n = 2 * m;
    let o = (0..m).fold(0.0f64, |a, i| a.max(w[i * n + i]));
    if o > 0.0 {
        o
    } else {
        1.0
    }
}

/// Builds the solution record (velocities from `w` and `q`, residual) of forces `x = (λ, f)`.
fn record(w: &[f64], q: &[f64], mu: f64, x: &[f64], iterations: usize) -> FrictionSolution {
    let m = q.len() / 2;
    let y = affine(w, x, q);
    let omega = dense_omega(w, m);
    let residual = coulomb_residual(&x[..m], &x[m..], &y[..m], &y[m..], mu, omega, inf_norm(q));
    FrictionSolution {
        lambda: x[..m].to_vec(),
        tangential: x[m..].to_vec(),
        normal_rates: y[..m].to_vec(),
        slip_rates: y[m..].to_vec(),
        iterations,
        residual,
    }
}

/// LU solve with partial pivoting of the dense `k × k` system `a x = b` (row-major); `None`
/// when singular to working precision.
fn lu_solve(mut a: Vec<f64>, mut b: Vec<f64>, k: usize) -> Option<Vec<f64>> {
    let scale = inf_norm(&a).max(f64::MIN_POSITIVE);
    for c in 0..k {
        let p = (c..k).max_by(|&x, &y| a[x * k + c].abs().total_cmp(&a[y * k + c].abs()))?;
        if a[p * k + c].abs() <= 1e-14 * scale {
            return None;
        }
        if p != c {
            for j in 0..k {
                a.swap(p * k + j, c * k + j);
            }
            b.swap(p, c);
        }
        let d = a[c * k + c];
        for r in c + 1..k {
            let f = a[r * k + c] / d;
            if f != 0.0 {
                for j in c..k {
                    a[r * k + j] -= f * a[c * k + j];
                }
                b[r] -= f * b[c];
            }
        }
    }
    for r in (0..k).rev() {
        let mut s = b[r];
        for j in r + 1..k {
            s -= a[r * k + j] * b[j];
        }
        b[r] = s / a[r * k + r];
    }
    Some(b)
}

/// The forces `x = (λ, f)` that satisfy the equalities of the contact states `states`
/// exactly (`ḣ = 0` on loaded contacts, `v = 0` on sticking ones, `f = ±μλ` on sliding ones,
/// `λ = f = 0` on separated ones); `None` when that system is singular.
pub fn forces_of_states(w: &[f64], q: &[f64], mu: f64, states: &[ContactState]) -> Option<Vec<f64>> {
    let m = states.len();
    let n = 2 * m;
    assert_eq!(q.len(), n);
    // unknowns: λ_k of every loaded contact, then f_k of every sticking one
    let loaded: Vec<usize> = (0..m).filter(|&k| states[k] != ContactState::Separated).collect();
    let stick: Vec<usize> = (0..m).filter(|&k| states[k] == ContactState::Stick).collect();
    let kk = loaded.len() + stick.len();
    let sign = |k: usize| match states[k] {
        ContactState::SlipPositive => mu,
        ContactState::SlipNegative => -mu,
        _ => 0.0,
    };
    // column of the unknown λ_k: W[:, k] + s_k W[:, m + k] (slip) or W[:, k]
    let col = |row: usize, u: usize| -> f64 {
        if u < loaded.len() {
            let k = loaded[u];
            w[row * n + k] + sign(k) * w[row * n + m + k]
        } else {
            let k = stick[u - loaded.len()];
            w[row * n + m + k]
        }
    };
    let rows: Vec<usize> = loaded.iter().copied().chain(stick.iter().map(|&k| m + k)).collect();
    let mut a = vec![0.0; kk * kk];
    let mut b = vec![0.0; kk];
    for (r, &row) in rows.iter().enumerate() {
        b[r] = -q[row];
        for u in 0..kk {
            a[r * kk + u] = col(row, u);
        }
    }
    let sol = if kk == 0 { vec![] } else { lu_solve(a, b, kk)? };
    let mut x = vec![0.0; n];
    for (u, &k) in loaded.iter().enumerate() {
        x[k] = sol[u];
        x[m + k] = sign(k) * sol[u];
    }
    for (u, &k) in stick.iter().enumerate() {
        x[m + k] = sol[loaded.len() + u];
    }
    Some(x)
}

/// The states of a (near-)solution read from its forces: separated when `λ ≤ tol`, slip when
/// `|f| ≥ μλ(1 − 1e-9)` and the slip rate opposes `f`, stick otherwise; at `μ = 0` every loaded
/// contact is `SlipPositive` (its force `f = μλ = 0`).
fn states_of(x: &[f64], mu: f64, v: &[f64], tol: f64) -> Vec<ContactState> {
    let m = x.len() / 2;
    (0..m)
        .map(|k| {
            let (l, f) = (x[k], x[m + k]);
            if l <= tol {
                ContactState::Separated
            } else if mu == 0.0 {
                // the bound is 0: a loaded contact carries f = ±μλ = 0
                ContactState::SlipPositive
            } else if mu > 0.0 && f.abs() >= mu * l * (1.0 - 1e-9) && f * v[k] <= 0.0 && v[k] != 0.0 {
                if f > 0.0 {
                    ContactState::SlipPositive
                } else {
                    ContactState::SlipNegative
                }
            } else {
                ContactState::Stick
            }
        })
        .collect()
}

/// Lemke's method with the lexicographic ratio test on `w = M z + p ≥ 0, z ≥ 0, zᵀw = 0`
/// (`M` row-major `n × n`), covering vector `e = 1`. Returns `z` and the pivots, or `None` on
/// ray termination or the pivot cap.
fn lemke(mmat: &[f64], p: &[f64]) -> Option<(Vec<f64>, usize)> {
    let n = p.len();
    if p.iter().all(|&v| v >= 0.0) {
        return Some((vec![0.0; n], 0));
    }
    // tableau rows: [B⁻¹ (w columns) | B⁻¹(−M) (z columns) | B⁻¹(−e) (z0) | B⁻¹ p]
    let width = 2 * n + 2;
    let (cz0, crhs) = (2 * n, 2 * n + 1);
    let mut t = vec![0.0; n * width];
    for i in 0..n {
        t[i * width + i] = 1.0;
        for j in 0..n {
            t[i * width + n + j] = -mmat[i * n + j];
        }
        t[i * width + cz0] = -1.0;
        t[i * width + crhs] = p[i];
    }
    // basis[i]: the variable basic in row i (0..n w, n..2n z, 2n z0)
    let mut basis: Vec<usize> = (0..n).collect();
    let pivot = |t: &mut Vec<f64>, r: usize, c: usize| {
        let d = t[r * width + c];
        for j in 0..width {
            t[r * width + j] /= d;
        }
        let prow: Vec<f64> = t[r * width..(r + 1) * width].to_vec();
        for i in 0..n {
            if i != r {
                let f = t[i * width + c];
                if f != 0.0 {
                    for j in 0..width {
                        t[i * width + j] -= f * prow[j];
                    }
                }
            }
        }
    };
    // first pivot: z0 enters, the row of the most negative p leaves
    let r0 = (0..n).min_by(|&a, &b| p[a].total_cmp(&p[b]).then(a.cmp(&b)))?;
    pivot(&mut t, r0, cz0);
    let mut leaving = basis[r0];
    basis[r0] = cz0;
    let cap = 50 * n + 100;
    let pscale = inf_norm(p).max(f64::MIN_POSITIVE);
    for pivots in 1..=cap {
        // the complement of the variable that just left enters
        let entering = if leaving < n { leaving + n } else { leaving - n };
        let colmax = (0..n).fold(0.0f64, |a, i| a.max(t[i * width + entering].abs()));
        let eps = 1e-11 * colmax.max(f64::MIN_POSITIVE);
        let mut cand: Vec<usize> = (0..n).filter(|&i| t[i * width + entering] > eps).collect();
        if cand.is_empty() {
            return None; // ray termination
        }
        // lexicographic minimum ratio: first the drive, then the columns of B⁻¹
        let ratio = |i: usize, c: usize| t[i * width + c] / t[i * width + entering];
        let rmin = cand.iter().map(|&i| ratio(i, crhs)).fold(f64::INFINITY, f64::min);
        let tie = 1e-12 * pscale / colmax.max(f64::MIN_POSITIVE) + 1e-14 * rmin.abs();
        cand.retain(|&i| ratio(i, crhs) <= rmin + tie);
        if let Some(&i) = cand.iter().find(|&&i| basis[i] == cz0) {
            cand = vec![i];
        }
        let mut c = 0;
        while cand.len() > 1 && c < n {
            let best = cand.iter().map(|&i| ratio(i, c)).fold(f64::INFINITY, f64::min);
            cand.retain(|&i| ratio(i, c) <= best);
            c += 1;
        }
        let r = cand[0];
        pivot(&mut t, r, entering);
        leaving = basis[r];
        basis[r] = entering;
        if leaving == cz0 {
            let mut z = vec![0.0; n];
            for i in 0..n {
                if basis[i] >= n && basis[i] < 2 * n {
                    z[basis[i] - n] = t[i * width + crhs].max(0.0);
                }
            }
            return Some((z, pivots));
        }
    }
    None
}

/// Exact solution of the frictional contact problem (module documentation) for a formed
/// symmetric PSD `w` (row-major `2m × 2m`, unknowns ordered `(λ, f)`, velocity per force), drive
/// `q = (ḣ⁰, v⁰)` (velocity) and coefficient `mu ≥ 0`. On return the residual is `≤ 1e-12`, or
/// an error says why not: `Input` (malformed or non-symmetric `W`, bad `μ`), `NonFinite`,
/// `NotConverged` (Lemke's ray termination or pivot cap — no solution found — or a polished
/// state set that does not verify).
pub fn solve_dense(w: &[f64], q: &[f64], mu: f64) -> Result<FrictionSolution, SolveError> {
    let m = check_input(w, q, mu)?;
    let n = 2 * m;
    if m == 0 {
        return Ok(FrictionSolution {
            lambda: vec![],
            tangential: vec![],
            normal_rates: vec![],
            slip_rates: vec![],
            iterations: 0,
            residual: 0.0,
        });
    }
    // scaled unknowns: λ' = ωλ, β' = ωβ (velocities), so every row of the LCP is a velocity
    let omega = dense_omega(w, m);
    let ws: Vec<f64> = w.iter().map(|v| v / omega).collect();
    let k = 4 * m;
    let mut mm = vec![0.0; k * k];
    let mut p = vec![0.0; k];
    // blocks: rows/cols [λ | β⁺ | β⁻ | γ]
    for r in 0..m {
        for c in 0..m {
            let (wnn, wnt, wtn, wtt) = (ws[r * n + c], ws[r * n + m + c], ws[(m + r) * n + c], ws[(m + r) * n + m + c]);
            mm[r * k + c] = wnn;
            mm[r * k + m + c] = wnt;
            mm[r * k + 2 * m + c] = -wnt;
            mm[(m + r) * k + c] = wtn;
            mm[(m + r) * k + m + c] = wtt;
            mm[(m + r) * k + 2 * m + c] = -wtt;
            mm[(2 * m + r) * k + c] = -wtn;
            mm[(2 * m + r) * k + m + c] = -wtt;
            mm[(2 * m + r) * k + 2 * m + c] = wtt;
        }
        mm[(m + r) * k + 3 * m + r] = 1.0;
        mm[(2 * m + r) * k + 3 * m + r] = 1.0;
        mm[(3 * m + r) * k + r] = mu;
        mm[(3 * m + r) * k + m + r] = -1.0;
        mm[(3 * m + r) * k + 2 * m + r] = -1.0;
        p[r] = q[r];
        p[m + r] = q[m + r];
        p[2 * m + r] = -q[m + r];
    }
    let (z, pivots) = lemke(&mm, &p).ok_or_else(|| {
        SolveError::NotConverged(format!(
            "Lemke's method found no solution of the frictional contact LCP ({m} contacts, μ = {mu})"
        ))
    })?;
    let raw: Vec<f64> = (0..m).map(|i| z[i] / omega).chain((0..m).map(|i| (z[m + i] - z[2 * m + i]) / omega)).collect();
    let first = record(w, q, mu, &raw, pivots);
    // polish: the equalities of the states found, solved exactly, then verified
    let lscale = inf_norm(&raw[..m]).max(f64::MIN_POSITIVE);
    let mut best = first.clone();
    for tol in [1e-9, 1e-7] {
        let states = states_of(&raw, mu, &first.slip_rates, tol * lscale);
        if let Some(x) = forces_of_states(w, q, mu, &states) {
            let s = record(w, q, mu, &x, pivots);
            if s.residual < best.residual {
                best = s;
            }
        }
        if best.residual <= 1e-13 {
            break;
        }
    }
    if best.residual <= 1e-12 {
        Ok(best)
    } else {
        Err(SolveError::NotConverged(format!(
            "the frictional contact LCP ({m} contacts, μ = {mu}) reached residual {:.2e} after {pivots} Lemke pivots and polishing",
            best.residual
        )))
    }
}

/// Every solution of the frictional problem found by trying all `4ᵐ` state assignments
/// ([`forces_of_states`]) and keeping those whose residual is `≤ tol` (tests; `m ≤ 7`).
pub fn solve_brute_force(w: &[f64], q: &[f64], mu: f64, tol: f64) -> Vec<FrictionSolution> {
    let m = q.len() / 2;
    assert!(m <= 7 && w.len() == 4 * m * m);
    let all = [ContactState::Separated, ContactState::Stick, ContactState::SlipPositive, ContactState::SlipNegative];
    let mut out = Vec::new();
    for code in 0..4usize.pow(m as u32) {
        let states: Vec<ContactState> = (0..m).map(|k| all[(code >> (2 * k)) & 3]).collect();
        // at μ = 0 a loaded contact has f = 0: only the state `SlipPositive` (f = μλ) says so
        if mu == 0.0 && states.iter().any(|s| matches!(s, ContactState::Stick | ContactState::SlipNegative)) {
            continue;
        }
        if let Some(x) = forces_of_states(w, q, mu, &states) {
            let s = record(w, q, mu, &x, 0);
            if s.residual <= tol {
                out.push(s);
            }
        }
    }
    out
}

/// Settings of [`solve_staggered`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StaggeredOptions {
    /// Stop when the relative residual ([`coulomb_residual`]) is `≤ tolerance`.
    pub tolerance: f64,
    /// Most outer (normal + tangential) rounds (default 200).
    pub max_rounds: usize,
    /// Most Barzilai–Borwein iterations of one sub-problem (default 2000).
    pub max_inner: usize,
}

impl Default for StaggeredOptions {
    fn default() -> Self {
        Self { tolerance: 1e-8, max_rounds: 200, max_inner: 2000 }
    }
}

/// What [`solve_staggered`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StaggeredReport {
    /// Outer rounds taken.
    pub rounds: usize,
    /// Applications of `W` in all (one hydrodynamic solve each in production).
    pub applications: usize,
    /// Final relative residual.
    pub residual: f64,
    /// True when `residual ≤ tolerance`.
    pub converged: bool,
}

/// Staggered projections (module documentation) for the frictional problem with drive
/// `q = (ḣ⁰, v⁰)` (length `2m`) and coefficient `mu`, matrix-free: `apply(x, out)` must set
/// `out = W x` for `x = (λ, f)` (one warm-started hydrodynamic solve in production) and may fail
/// with the caller's error. `lambda`, `f` hold the warm start on entry (projected onto the
/// feasible set) and the result on return. Each round: (1) `c = W(0, f)`, the normal LCP
/// `λ ≥ 0 ⟂ W_nn λ + ḣ⁰ + c_n ≥ 0` by projected Barzilai–Borwein from the last `λ`; (2)
/// `d = W(λ, 0)`, the box QP in `f` with bounds `±μλ` and linear term `v⁰ + d_t` from the last
/// `f` (clamped); (3) the residual of the full problem from `W(λ, f) = d + W(0, f)` (the `W(0, f)`
/// reused by the next round). The sub-problems are solved to a tenth of `tolerance`.
pub fn solve_staggered<E>(
    mut apply: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
    q: &[f64],
    mu: f64,
    lambda: &mut [f64],
    f: &mut [f64],
    options: StaggeredOptions,
) -> Result<StaggeredReport, E> {
    let m = lambda.len();
    assert_eq!(q.len(), 2 * m);
    assert_eq!(f.len(), m);
    let qnorm = inf_norm(q);
    lambda.iter_mut().for_each(|v| *v = if v.is_finite() { v.max(0.0) } else { 0.0 });
    for k in 0..m {
        let b = mu * lambda[k];
        f[k] = if f[k].is_finite() { f[k].clamp(-b, b) } else { 0.0 };
    }
    let mut applications = 0usize;
    let mut x = vec![0.0; 2 * m];
    let mut y = vec![0.0; 2 * m];
    // c = W(0, f)
    let mut c = vec![0.0; 2 * m];
    if f.iter().any(|v| *v != 0.0) {
        x[..m].iter_mut().for_each(|v| *v = 0.0);
        x[m..].copy_from_slice(f);
        apply(&x, &mut c)?;
        applications += 1;
    }
    let inner = BbOptions { tolerance: 0.1 * options.tolerance, max_iterations: options.max_inner };
    let mut residual = f64::INFINITY;
    let mut omega = 0.0f64;
    for round in 1..=options.max_rounds {
        // (1) normal LCP with f fixed
        let qn: Vec<f64> = (0..m).map(|k| q[k] + c[k]).collect();
        let rep = solve_bbpgd(
            |l: &[f64], o: &mut [f64]| {
                x[..m].copy_from_slice(l);
                x[m..].iter_mut().for_each(|v| *v = 0.0);
                apply(&x, &mut y)?;
                o.copy_from_slice(&y[..m]);
                Ok(())
            },
            &qn,
            lambda,
            inner,
        )?;
        applications += rep.applications;
        // (2) tangential box QP with λ fixed
        let mut d = vec![0.0; 2 * m];
        if lambda.iter().any(|v| *v != 0.0) {
            x[..m].copy_from_slice(lambda);
            x[m..].iter_mut().for_each(|v| *v = 0.0);
            apply(&x, &mut d)?;
            applications += 1;
        }
        let lo: Vec<f64> = lambda.iter().map(|l| -mu * l).collect();
        let hi: Vec<f64> = lambda.iter().map(|l| mu * l).collect();
        let qt: Vec<f64> = (0..m).map(|k| q[m + k] + d[m + k]).collect();
        let rep = solve_bbpgd_box(
            |t: &[f64], o: &mut [f64]| {
                x[..m].iter_mut().for_each(|v| *v = 0.0);
                x[m..].copy_from_slice(t);
                apply(&x, &mut y)?;
                o.copy_from_slice(&y[m..]);
                Ok(())
            },
            &qt,
            &lo,
            &hi,
            f,
            inner,
        )?;
        applications += rep.applications;
        // (3) the full residual: W(λ, f) = W(λ, 0) + W(0, f)
        c.iter_mut().for_each(|v| *v = 0.0);
        if f.iter().any(|v| *v != 0.0) {
            x[..m].iter_mut().for_each(|v| *v = 0.0);
            x[m..].copy_from_slice(f);
            apply(&x, &mut c)?;
            applications += 1;
        }
        let hdot: Vec<f64> = (0..m).map(|k| q[k] + d[k] + c[k]).collect();
        let v: Vec<f64> = (0..m).map(|k| q[m + k] + d[m + k] + c[m + k]).collect();
        if omega == 0.0 {
            // a scale of W from the first loaded round: ḣ response per unit λ
            let ln = inf_norm(lambda);
            let dn = inf_norm(&d[..m]);
            omega = if ln > 0.0 && dn > 0.0 { dn / ln } else { 0.0 };
        }
        let om = if omega > 0.0 { omega } else { 1.0 };
        residual = coulomb_residual(lambda, f, &hdot, &v, mu, om, qnorm);
        if residual <= options.tolerance {
            return Ok(StaggeredReport { rounds: round, applications, residual, converged: true });
        }
    }
    Ok(StaggeredReport { rounds: options.max_rounds, applications, residual, converged: false })
}

/// The tangential Coulomb problem with **given** normal forces (compressible asperities, where
/// the normal force is the law's): `v = v⁰ + W_tt f`, `|f_α| ≤ b_α = μλ_α`, stick `v = 0` inside
/// the bound, slip `f v ≤ 0` at it — the optimality conditions of the convex box QP
/// `min ½fᵀW_tt f + v⁰ᵀf, −b ≤ f ≤ b`. Its relative residual:
/// `max_α |mid(ω(f + b), v, ω(f − b))| / ‖v⁰‖∞` (`ω` the largest diagonal entry of `W_tt`).
#[derive(Clone, Debug, PartialEq)]
pub struct TangentialSolution {
    /// Tangential forces `f` (force).
    pub tangential: Vec<f64>,
    /// Slip rates `v = v⁰ + W_tt f` (velocity).
    pub slip_rates: Vec<f64>,
    /// Barzilai–Borwein iterations before the polish.
    pub iterations: usize,
    /// The relative residual above.
    pub residual: f64,
}

fn tangential_residual(f: &[f64], v: &[f64], b: &[f64], omega: f64, vnorm: f64) -> f64 {
    let r = (0..f.len()).fold(0.0f64, |r, k| r.max(median(omega * (f[k] + b[k]), v[k], omega * (f[k] - b[k])).abs()));
    if vnorm > 0.0 {
        r / vnorm
    } else {
        r
    }
}

/// Exact solution of the tangential problem with given bounds `bound = μλ ≥ 0` for a formed SPD
/// `wtt` (row-major `m × m`, velocity per force) and drive `v0` (velocity): box-projected
/// Barzilai–Borwein ([`solve_bbpgd_box`]) to `1e-11`, then the polish of [`solve_dense`] (the
/// stick equalities `v = 0` solved exactly by LU with the sliding forces at their bounds),
/// verified: the residual is `≤ 1e-12` on return, else `NotConverged`.
pub fn solve_tangential_dense(wtt: &[f64], v0: &[f64], bound: &[f64]) -> Result<TangentialSolution, SolveError> {
    let m = v0.len();
    if wtt.len() != m * m || bound.len() != m {
        return Err(SolveError::Input(crate::error::InputError::new(
            "contact.delassus",
            format!("has {} entries for {m} contacts (expected {})", wtt.len(), m * m),
        )));
    }
    if wtt.iter().chain(v0).chain(bound).any(|v| !v.is_finite()) || bound.iter().any(|b| *b < 0.0) {
        return Err(SolveError::NonFinite("the tangential contact data W_tt, v⁰ or the bounds μλ".into()));
    }
    let omega = (0..m).fold(0.0f64, |a, i| a.max(wtt[i * m + i])).max(f64::MIN_POSITIVE);
    let vnorm = inf_norm(v0);
    let lo: Vec<f64> = bound.iter().map(|b| -b).collect();
    let mut f = vec![0.0; m];
    let rep = solve_bbpgd_box(
        |x: &[f64], o: &mut [f64]| -> Result<(), SolveError> {
            for r in 0..m {
                o[r] = (0..m).map(|c| wtt[r * m + c] * x[c]).sum();
            }
            Ok(())
        },
        v0,
        &lo,
        bound,
        &mut f,
        BbOptions { tolerance: 1e-11, max_iterations: 100_000 },
    )?;
    let slip = |f: &[f64]| -> Vec<f64> {
        (0..m).map(|r| v0[r] + (0..m).map(|c| wtt[r * m + c] * f[c]).sum::<f64>()).collect()
    };
    let mut best = f.clone();
    let mut best_r = tangential_residual(&f, &slip(&f), bound, omega, vnorm);
    // polish: sticking contacts (strictly inside the bound) solve v = 0 exactly
    let stick: Vec<usize> = (0..m).filter(|&k| bound[k] > 0.0 && f[k].abs() < bound[k] * (1.0 - 1e-9)).collect();
    let mut x = f.clone();
    for k in 0..m {
        if !stick.contains(&k) {
            x[k] = if bound[k] == 0.0 { 0.0 } else { bound[k].copysign(f[k]) };
        }
    }
    let ks = stick.len();
    let mut a = vec![0.0; ks * ks];
    let mut rhs = vec![0.0; ks];
    for (r, &kr) in stick.iter().enumerate() {
        rhs[r] = -v0[kr] - (0..m).filter(|c| !stick.contains(c)).map(|c| wtt[kr * m + c] * x[c]).sum::<f64>();
        for (c, &kc) in stick.iter().enumerate() {
            a[r * ks + c] = wtt[kr * m + kc];
        }
    }
    if let Some(sol) = if ks == 0 { Some(vec![]) } else { lu_solve(a, rhs, ks) } {
        for (u, &k) in stick.iter().enumerate() {
            x[k] = sol[u];
        }
        let r = tangential_residual(&x, &slip(&x), bound, omega, vnorm);
        if r < best_r {
            best = x;
            best_r = r;
        }
    }
    if best_r > 1e-12 {
        return Err(SolveError::NotConverged(format!(
            "the tangential contact problem ({m} contacts) reached residual {best_r:.2e} after {} iterations and polishing",
            rep.iterations
        )));
    }
    let v = slip(&best);
    Ok(TangentialSolution { tangential: best, slip_rates: v, iterations: rep.iterations, residual: best_r })
}
