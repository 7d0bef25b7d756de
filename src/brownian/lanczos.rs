//! `A^{1/2} b` for a symmetric positive definite operator `A` given only by its products, by
//! the Lanczos method (Chow & Saad 2014, SIAM J. Sci. Comput. 36, A588; Ando, Chow, Saad &
//! Skolnick 2012 for Brownian dynamics).
//!
//! After `m` steps, `A V_m = V_m T_m + β_m v_{m+1} e_mᵀ` with `V_m` orthonormal and `T_m`
//! tridiagonal; `A^{1/2} b ≈ ‖b‖ V_m T_m^{1/2} e_1`, exact when the Krylov space is invariant.
//! `T_m^{1/2}` by the eigen-decomposition of the small `T_m`. The basis is kept and fully
//! re-orthogonalised (the vectors are few: tens of products at the tolerances of this code), so
//! `‖x_m − x_{m−1}‖ = ‖y_m − (y_{m−1}, 0)‖` on the coefficients `y` and the stopping rule
//! costs nothing: stop when the relative change of the iterate, `‖x_m − x_{m−1}‖ / ‖x_m‖`, is
//! below the tolerance.

use crate::error::SolveError;
use faer::{Mat, Side};

/// The answer of [`sqrt_times`]: `x ≈ A^{1/2} b` and how it was reached.
#[derive(Clone, Debug, PartialEq)]
pub struct LanczosSqrt {
    /// `A^{1/2} b`.
    pub x: Vec<f64>,
    /// Lanczos steps (products with `A`).
    pub iterations: usize,
    /// The relative change of the iterate at the last step (0 when the space became invariant).
    pub last_change: f64,
}

/// `A^{1/2} b` by Lanczos with the stopping rule of the module documentation (relative change
/// of the iterate below `tol`), at most `max_iterations` products (and never more than the
/// dimension). `apply(x, y)` sets `y = A x`. Errors when `T_m` has a non-positive eigenvalue
/// (`A` not positive definite on the Krylov space of `b`) or the tolerance is not reached.
pub fn sqrt_times(
    apply: &mut dyn FnMut(&[f64], &mut [f64]),
    b: &[f64],
    tol: f64,
    max_iterations: usize,
) -> Result<LanczosSqrt, SolveError> {
    let dim = b.len();
    let beta0 = norm(b);
    if beta0 == 0.0 {
        return Ok(LanczosSqrt { x: vec![0.0; dim], iterations: 0, last_change: 0.0 });
    }
    let cap = max_iterations.min(dim).max(1);
    let mut basis: Vec<Vec<f64>> = vec![b.iter().map(|v| v / beta0).collect()];
    let (mut alpha, mut beta): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
    let mut w = vec![0.0; dim];
    let mut previous: Vec<f64> = Vec::new();
    let mut change;
    loop {
        let j = alpha.len();
        apply(&basis[j], &mut w);
        let a = dot(&w, &basis[j]);
        alpha.push(a);
        // full re-orthogonalisation (twice is enough: Giraud, Langou & Rozložník 2005)
        for _ in 0..2 {
            for v in &basis {
                let c = dot(&w, v);
                w.iter_mut().zip(v).for_each(|(wi, vi)| *wi -= c * vi);
            }
        }
        let b_next = norm(&w);
        let y = coefficients(&alpha, &beta, beta0)?;
        let diff: f64 =
            y.iter().enumerate().map(|(k, yk)| (yk - previous.get(k).copied().unwrap_or(0.0)).powi(2)).sum::<f64>();
        let size: f64 = y.iter().map(|v| v * v).sum();
        change = (diff / size).sqrt();
        previous = y;
        let invariant = b_next <= 1e-14 * alpha.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if invariant {
            change = 0.0;
        }
        if change < tol || invariant || alpha.len() >= cap {
            break;
        }
        beta.push(b_next);
        basis.push(w.iter().map(|v| v / b_next).collect());
    }
    if change >= tol && alpha.len() < dim {
        return Err(SolveError::NotConverged(format!(
            "Lanczos square root: relative change {change:.2e} after {} steps (asked {tol:.1e})",
            alpha.len()
        )));
    }
    let mut x = vec![0.0; dim];
    for (v, yk) in basis.iter().zip(&previous) {
        x.iter_mut().zip(v).for_each(|(xi, vi)| *xi += yk * vi);
    }
    Ok(LanczosSqrt { x, iterations: alpha.len(), last_change: change })
}

/// `‖b‖ T^{1/2} e_1` for the tridiagonal `T` of diagonal `alpha` and off-diagonal `beta`.
fn coefficients(alpha: &[f64], beta: &[f64], beta0: f64) -> Result<Vec<f64>, SolveError> {
    let m = alpha.len();
    let t = Mat::from_fn(m, m, |i, j| {
        if i == j {
            alpha[i]
        } else if i == j + 1 {
            beta[j]
        } else if j == i + 1 {
            beta[i]
        } else {
            0.0
        }
    });
    let eig = t.self_adjoint_eigen(Side::Lower).map_err(|_| SolveError::NonFinite("Lanczos tridiagonal".into()))?;
    let (z, lam) = (eig.U(), eig.S());
    let mut y = vec![0.0; m];
    for k in 0..m {
        let l = lam[k];
        if l.is_nan() || l <= 0.0 {
            return Err(SolveError::NotPositiveDefinite("the operator of a Lanczos square root"));
        }
        let c = beta0 * l.sqrt() * z[(0, k)];
        for i in 0..m {
            y[i] += c * z[(i, k)];
        }
    }
    Ok(y)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_root_of_a_spd_matrix_matches_its_eigen_decomposition() {
        // A = Q diag(λ) Qᵀ with λ from 0.01 to 10 (condition number 1e3), dimension 40
        let n = 40;
        let q = Mat::from_fn(n, n, |i, j| ((i * 7 + j * 13) % 17) as f64 - 8.0 + if i == j { 30.0 } else { 0.0 });
        let qr = q.qr().compute_Q();
        let lam: Vec<f64> = (0..n).map(|k| 0.01 * 1000f64.powf(k as f64 / (n - 1) as f64)).collect();
        let a = Mat::from_fn(n, n, |i, j| (0..n).map(|k| qr[(i, k)] * lam[k] * qr[(j, k)]).sum::<f64>());
        let b: Vec<f64> = (0..n).map(|i| ((i * 31 % 11) as f64 - 5.0) / 3.0).collect();
        let exact: Vec<f64> = (0..n)
            .map(|i| {
                (0..n).map(|k| qr[(i, k)] * lam[k].sqrt() * (0..n).map(|j| qr[(j, k)] * b[j]).sum::<f64>()).sum::<f64>()
            })
            .collect();
        let mut apply = |x: &[f64], y: &mut [f64]| {
            for i in 0..n {
                y[i] = (0..n).map(|j| a[(i, j)] * x[j]).sum();
            }
        };
        for tol in [1e-3, 1e-6, 1e-10] {
            let r = sqrt_times(&mut apply, &b, tol, 200).unwrap();
            let err = (r.x.iter().zip(&exact).map(|(x, e)| (x - e).powi(2)).sum::<f64>()
                / exact.iter().map(|e| e * e).sum::<f64>())
            .sqrt();
            // the change of the last step bounds the error to within a small factor
            assert!(err < 10.0 * tol, "tol {tol:e}: error {err:e} after {} steps", r.iterations);
            assert!(r.iterations < n || tol < 1e-8, "tol {tol:e}: {} steps", r.iterations);
        }
    }

    #[test]
    fn an_indefinite_operator_is_refused() {
        let mut apply = |x: &[f64], y: &mut [f64]| {
            y[0] = x[0];
            y[1] = -x[1];
        };
        assert!(matches!(sqrt_times(&mut apply, &[1.0, 1.0], 1e-8, 10), Err(SolveError::NotPositiveDefinite(_))));
    }
}
