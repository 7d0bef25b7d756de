//! The contact solvers against exact answers: projected Barzilai–Borwein on the LCP and on the
//! box QP (`contact::lcp::solve_bbpgd_box`) against enumeration and closed forms, its
//! warm-started form (`solve_bbpgd_warm`) against the cold one, the enumeration reference
//! (`solve_brute_force`) under a change of units; the Coulomb residual, the input checks, the
//! state equalities and the tangential problem of `contact::friction`.
//! Run with `--nocapture` to see the measured numbers quoted in docs/validation.md ("Contact").

mod common;

use common::Rng;
use monolayer_sd::contact::friction::{self, coulomb_residual, ContactState, FrictionSolution};
use monolayer_sd::contact::lcp::{
    minimum_map_residual, solve_bbpgd, solve_bbpgd_box, solve_bbpgd_warm, solve_brute_force, solve_dense, BbOptions,
    NONMONOTONE_MEMORY,
};
use monolayer_sd::error::SolveError;

fn normal(rng: &mut Rng) -> f64 {
    let (u, v) = (rng.next_f64().max(1e-300), rng.next_f64());
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

/// `W x + q` (row-major `m × m`).
fn affine(w: &[f64], x: &[f64], q: &[f64]) -> Vec<f64> {
    let m = q.len();
    (0..m).map(|r| q[r] + (0..m).map(|c| w[r * m + c] * x[c]).sum::<f64>()).collect()
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Gaussian elimination with partial pivoting of the `k × k` system `a x = b`.
fn gauss(mut a: Vec<f64>, mut b: Vec<f64>, k: usize) -> Vec<f64> {
    for c in 0..k {
        let p = (c..k).max_by(|&x, &y| a[x * k + c].abs().total_cmp(&a[y * k + c].abs())).unwrap();
        for j in 0..k {
            a.swap(p * k + j, c * k + j);
        }
        b.swap(p, c);
        for r in c + 1..k {
            let f = a[r * k + c] / a[c * k + c];
            for j in c..k {
                a[r * k + j] -= f * a[c * k + j];
            }
            b[r] -= f * b[c];
        }
    }
    for r in (0..k).rev() {
        let s = b[r] - (r + 1..k).map(|j| a[r * k + j] * b[j]).sum::<f64>();
        b[r] = s / a[r * k + r];
    }
    b
}

/// The minimiser of `½xᵀWx + qᵀx` over `lower ≤ x ≤ upper` for SPD `W`, by enumeration of the
/// `3ᵐ` assignments (at the lower bound, free, at the upper bound): the free entries solve
/// `(Wx + q)_F = 0`, and the assignment whose point is in the box with the gradient pointing
/// out of it at every bound (the KKT conditions, which hold at one point only) is returned.
fn box_by_enumeration(w: &[f64], q: &[f64], lower: &[f64], upper: &[f64]) -> Vec<f64> {
    let m = q.len();
    let qn = inf_norm(q);
    let mut best: Option<(f64, Vec<f64>)> = None;
    for code in 0..3usize.pow(m as u32) {
        let state: Vec<usize> = (0..m).map(|i| code / 3usize.pow(i as u32) % 3).collect();
        if (0..m).any(|i| state[i] == 2 && upper[i].is_infinite()) {
            continue;
        }
        let mut x: Vec<f64> = (0..m).map(|i| [lower[i], 0.0, upper[i]][state[i]]).collect();
        let free: Vec<usize> = (0..m).filter(|&i| state[i] == 1).collect();
        for &i in &free {
            x[i] = 0.0;
        }
        let k = free.len();
        let a: Vec<f64> = free.iter().flat_map(|&r| free.iter().map(move |&c| w[r * m + c])).collect();
        let rhs: Vec<f64> = free.iter().map(|&r| -affine(w, &x, q)[r]).collect();
        for (u, v) in free.iter().zip(gauss(a, rhs, k)) {
            x[*u] = v;
        }
        let g = affine(w, &x, q);
        // the largest violation of the KKT conditions, relative to the drive
        let violation = (0..m).fold(0.0f64, |a, i| {
            let v = match state[i] {
                0 => (-g[i]).max(0.0),
                2 => g[i].max(0.0),
                _ => (lower[i] - x[i]).max(x[i] - upper[i]).max(0.0),
            };
            a.max(v)
        }) / qn;
        if best.as_ref().is_none_or(|b| violation < b.0) {
            best = Some((violation, x));
        }
    }
    let (violation, x) = best.unwrap();
    assert!(violation < 1e-12, "no assignment satisfies the KKT conditions ({violation:e})");
    x
}

/// `‖mid(ω(x − lower), g, ω(x − upper))‖∞ / ‖q‖∞` (`solve_bbpgd_box` documentation).
fn natural_map_residual(x: &[f64], g: &[f64], lower: &[f64], upper: &[f64], omega: f64, qn: f64) -> f64 {
    (0..x.len()).fold(0.0f64, |r, i| {
        let (a, b, c) = (omega * (x[i] - lower[i]), g[i], omega * (x[i] - upper[i]));
        r.max(a.min(b).max(a.max(b).min(c)).abs())
    }) / qn
}

#[test]
fn box_bbpgd_matches_the_enumerated_box_qp() {
    // boxes of every kind a contact problem has: [0, ∞) (normal force), [−b, b] (Coulomb, the
    // tangential force), and asymmetric ones, some with an upper bound 0; SPD W, the minimiser
    // unique
    let mut rng = Rng(41);
    let (mut worst_x, mut worst_r, mut most) = (0.0f64, 0.0f64, 0usize);
    for m in 1..=6 {
        for _ in 0..12 {
            let w = common::random_w(|| normal(&mut rng), m, 2 * m, 0.0);
            let q: Vec<f64> = (0..m).map(|_| normal(&mut rng)).collect();
            let (mut lower, mut upper) = (vec![0.0; m], vec![f64::INFINITY; m]);
            for i in 0..m {
                match (rng.next_f64() * 4.0) as usize {
                    0 => {}
                    1 => {
                        let b = 0.5 * rng.next_f64();
                        (lower[i], upper[i]) = (-b, b);
                    }
                    2 => (lower[i], upper[i]) = (-rng.next_f64(), 0.3 * rng.next_f64()),
                    _ => (lower[i], upper[i]) = (-rng.next_f64(), 0.0),
                }
            }
            let exact = box_by_enumeration(&w, &q, &lower, &upper);
            let mut x = vec![0.0; m];
            let mut napply = 0;
            let tolerance = 1e-12;
            let rep = solve_bbpgd_box(
                |v: &[f64], o: &mut [f64]| -> Result<(), ()> {
                    napply += 1;
                    o.copy_from_slice(&affine(&w, v, &vec![0.0; m]));
                    Ok(())
                },
                &q,
                &lower,
                &upper,
                &mut x,
                BbOptions { tolerance, max_iterations: 10_000 },
            )
            .unwrap();
            let g = affine(&w, &x, &q);
            // ω = gᵀWg/gᵀg of the projected gradient at the start x = 0: g = q, held at a bound
            // only where the bound is 0 and q pushes against it
            let pg: Vec<f64> = (0..m)
                .map(|i| {
                    let held = (lower[i] == 0.0 && q[i] >= 0.0) || (upper[i] == 0.0 && q[i] <= 0.0);
                    if held {
                        0.0
                    } else {
                        q[i]
                    }
                })
                .collect();
            if inf_norm(&pg) == 0.0 {
                assert!(rep.applications == 1 && rep.iterations == 0 && x.iter().all(|v| *v == 0.0), "{rep:?}");
                continue;
            }
            let omega = dot(&pg, &affine(&w, &pg, &vec![0.0; m])) / dot(&pg, &pg);
            let r = natural_map_residual(&x, &g, &lower, &upper, omega, inf_norm(&q));
            assert!(rep.converged && rep.residual <= tolerance, "m = {m}: {rep:?}");
            assert!(
                (rep.residual - r).abs() <= 1e-14,
                "m = {m}: reported residual {:e}, by definition {r:e}",
                rep.residual
            );
            // every application counted: the two start-up ones and one per iteration
            assert!(napply == rep.applications && rep.applications == rep.iterations + 2, "{rep:?} ({napply})");
            assert!((0..m).all(|i| x[i] >= lower[i] && x[i] <= upper[i]), "{x:?} outside the box");
            worst_x = worst_x.max(x.iter().zip(&exact).fold(0.0f64, |a, (u, v)| a.max((u - v).abs())));
            worst_r = worst_r.max(r);
            most = most.max(rep.iterations);
        }
    }
    println!("box BBPGD vs enumeration (m ≤ 6, 72 problems): max |Δx| = {worst_x:.1e}, residual ≤ {worst_r:.1e}, ≤ {most} iterations");
    // measured 5.2e-12 (the residual 1e-12 times the conditioning) in ≤ 33 iterations
    assert!(worst_x < 2e-11 && most <= 60, "{worst_x:e}, {most} iterations");
}

#[test]
fn bbpgd_on_a_multiple_of_the_identity_takes_one_exact_step() {
    // W = cI: the first step length α₀ = gᵀg/gᵀWg = 1/c lands on the answer x = clamp(−q/c)
    // in one iteration (three applications of W), for the LCP and for a box alike
    let c = 2.5;
    let q = [-1.0, 0.7, -0.2, 3.0, -4.0];
    let m = q.len();
    let apply = |v: &[f64], o: &mut [f64]| -> Result<(), ()> {
        v.iter().zip(o.iter_mut()).for_each(|(a, b)| *b = c * a);
        Ok(())
    };
    let opts = BbOptions { tolerance: 1e-14, max_iterations: 100 };
    let mut l = vec![0.0; m];
    let rep = solve_bbpgd(apply, &q, &mut l, opts).unwrap();
    assert!(rep.converged && rep.iterations == 1 && rep.applications == 3, "{rep:?}");
    for i in 0..m {
        assert!((l[i] - (-q[i] / c).max(0.0)).abs() <= 1e-15, "{l:?}");
    }
    let (lower, upper) = (vec![-0.3; m], vec![0.5; m]);
    let mut x = vec![0.0; m];
    let rep = solve_bbpgd_box(apply, &q, &lower, &upper, &mut x, opts).unwrap();
    assert!(rep.converged && rep.iterations == 1 && rep.applications == 3, "{rep:?}");
    for i in 0..m {
        assert!((x[i] - (-q[i] / c).clamp(-0.3, 0.5)).abs() <= 1e-15, "{x:?}");
    }
    // the warm form: one application to measure α₀ = 1/c, then one step
    let mut l = vec![0.0; m];
    let mut g = q.to_vec();
    let rep = solve_bbpgd_warm(apply, |_| {}, inf_norm(&q), &mut l, &mut g, None, opts).unwrap();
    assert!(rep.converged && rep.iterations == 1 && rep.applications == 2, "{rep:?}");
    assert!((rep.alpha0 - 1.0 / c).abs() <= 1e-16, "α₀ = {}", rep.alpha0);
    for i in 0..m {
        assert!((l[i] - (-q[i] / c).max(0.0)).abs() <= 1e-15 && (g[i] - q[i].max(0.0)).abs() <= 1e-15, "{l:?} {g:?}");
    }
}

#[test]
fn a_drive_of_zero_gives_zero_forces_without_applying_w() {
    // q = 0: the LCP's (and the box QP's, 0 in every box) unique solution for SPD W is x = 0,
    // from any warm start, with no application of W
    let apply = |_: &[f64], _: &mut [f64]| -> Result<(), ()> { panic!("W applied for q = 0") };
    let mut l = vec![1.0, 2.0];
    let rep = solve_bbpgd(apply, &[0.0, 0.0], &mut l, BbOptions::default()).unwrap();
    assert!(l == [0.0, 0.0] && rep.converged && rep.applications == 0, "{l:?} {rep:?}");
    let mut x = vec![0.4, -0.2];
    let rep = solve_bbpgd_box(apply, &[0.0, 0.0], &[-1.0, 0.0], &[1.0, 1.0], &mut x, BbOptions::default()).unwrap();
    assert!(x == [0.0, 0.0] && rep.converged && rep.applications == 0, "{x:?} {rep:?}");
}

#[test]
fn the_warm_iteration_is_the_cold_one_written_on_changes() {
    // from λ = 0 (g = q) with α₀ measured, solve_bbpgd_warm takes the iterates of solve_bbpgd
    // (the same projected BB steps and safeguard); the caller's sum of the accepted changes
    // t·d is the returned λ; started again with the reported α₀ it spends no application on it
    let mut rng = Rng(17);
    let (mut worst, mut worst_sum) = (0.0f64, 0.0f64);
    // (on SPD W: on near-singular W the two round differently, W(λ + d) − Wλ against W d, and
    // the iteration counts drift apart after a few hundred iterations)
    for (m, k, shift) in [(3usize, 6usize, 0.0), (10, 20, 0.0), (30, 60, 0.0), (60, 120, 0.0), (20, 20, 1e-2)] {
        for _ in 0..4 {
            let w = common::random_w(|| normal(&mut rng), m, k, shift);
            let q = common::solvable_q(|| rng.next_f64(), &w, m);
            if q.iter().all(|v| *v >= 0.0) {
                continue;
            }
            let zero = vec![0.0; m];
            let opts = BbOptions { tolerance: 1e-10, max_iterations: 10_000 };
            let mut cold = vec![0.0; m];
            let rc = solve_bbpgd(
                |v: &[f64], o: &mut [f64]| -> Result<(), ()> {
                    o.copy_from_slice(&affine(&w, v, &zero));
                    Ok(())
                },
                &q,
                &mut cold,
                opts,
            )
            .unwrap();
            // the projected gradient at λ = 0 is min(q, 0): α₀ its inverse Rayleigh quotient
            let pg: Vec<f64> = q.iter().map(|v| v.min(0.0)).collect();
            let a0 = dot(&pg, &pg) / dot(&pg, &affine(&w, &pg, &zero));
            for alpha0 in [None, Some(a0)] {
                let (mut l, mut g) = (vec![0.0; m], q.clone());
                let (last, mut summed) = (std::cell::RefCell::new(vec![0.0; m]), vec![0.0; m]);
                let rw = solve_bbpgd_warm(
                    |d: &[f64], o: &mut [f64]| -> Result<(), ()> {
                        last.borrow_mut().copy_from_slice(d);
                        o.copy_from_slice(&affine(&w, d, &zero));
                        Ok(())
                    },
                    |t| summed.iter_mut().zip(last.borrow().iter()).for_each(|(s, d)| *s += t * d),
                    inf_norm(&q),
                    &mut l,
                    &mut g,
                    alpha0,
                    opts,
                )
                .unwrap();
                assert!(rw.converged && rw.residual <= 1e-10, "m = {m}: {rw:?}");
                assert!((rw.alpha0 - a0).abs() <= 1e-14 * a0, "α₀ {} vs {a0}", rw.alpha0);
                assert_eq!(rw.iterations, rc.iterations, "m = {m}: warm {rw:?} vs cold {rc:?}");
                assert_eq!(rw.applications, rw.iterations + usize::from(alpha0.is_none()), "{rw:?}");
                let gl = affine(&w, &l, &q);
                for i in 0..m {
                    worst = worst.max((l[i] - cold[i]).abs() / (1.0 + cold[i].abs()));
                    worst = worst.max((g[i] - gl[i]).abs() / inf_norm(&q));
                    worst_sum = worst_sum.max((summed[i] - l[i]).abs() / (1.0 + l[i].abs()));
                }
            }
        }
    }
    println!(
        "warm vs cold BBPGD (m ≤ 60): max |Δλ|/(1 + |λ|), |g − (Wλ + q)|/‖q‖ = {worst:.1e}; Σ t·d vs λ {worst_sum:.1e}"
    );
    // measured 1.6e-12 and 0 (the same steps, summed in the same order)
    assert!(worst < 1e-11 && worst_sum < 1e-15, "{worst:e} {worst_sum:e}");
}

#[test]
fn the_safeguard_keeps_the_objective_below_its_recent_maximum() {
    // non-monotone acceptance (Grippo et al. 1986): every accepted iterate has an objective
    // f = ½λᵀWλ + qᵀλ no larger than the largest of the last NONMONOTONE_MEMORY, recomputed
    // here from the accepted changes, and a step that fails that test is shortened to the exact
    // minimiser of f on its segment; near-singular W (rank m/2 + 10⁻³ I) makes the safeguard
    // shorten steps (42 of them here)
    let mut rng = Rng(3);
    let mut limited = 0usize;
    for (m, k) in [(20usize, 10usize), (40, 20), (60, 30)] {
        for _ in 0..4 {
            let w = common::random_w(|| normal(&mut rng), m, k, 1e-3);
            let q = common::solvable_q(|| rng.next_f64(), &w, m);
            let zero = vec![0.0; m];
            let f = |l: &[f64]| 0.5 * dot(l, &affine(&w, l, &zero)) + dot(&q, l);
            let (mut l, mut g) = (vec![0.0; m], q.clone());
            let last = std::cell::RefCell::new(vec![0.0; m]);
            let (mut lam, mut history) = (vec![0.0; m], vec![0.0]);
            let rep = solve_bbpgd_warm(
                |d: &[f64], o: &mut [f64]| -> Result<(), ()> {
                    last.borrow_mut().copy_from_slice(d);
                    o.copy_from_slice(&affine(&w, d, &zero));
                    Ok(())
                },
                |t| {
                    if t < 1.0 {
                        // a shortened step is the exact minimiser of f on the segment [λ, λ + d]
                        limited += 1;
                        let d = last.borrow();
                        let gd = dot(&affine(&w, &lam, &q), &d);
                        let exact = (-gd / dot(&d, &affine(&w, &d, &zero))).clamp(0.0, 1.0);
                        assert!((t - exact).abs() <= 1e-8 * exact, "step {t} vs the segment's minimiser {exact}");
                    }
                    lam.iter_mut().zip(last.borrow().iter()).for_each(|(s, d)| *s += t * d);
                    let recent =
                        history.iter().rev().take(NONMONOTONE_MEMORY).fold(f64::NEG_INFINITY, |a: f64, b| a.max(*b));
                    let now = f(&lam);
                    assert!(
                        now <= recent + 1e-12 * recent.abs().max(1.0),
                        "f = {now} above the recent maximum {recent}"
                    );
                    history.push(now);
                },
                inf_norm(&q),
                &mut l,
                &mut g,
                None,
                BbOptions { tolerance: 1e-9, max_iterations: 50_000 },
            )
            .unwrap();
            assert!(rep.converged, "m = {m}: {rep:?}");
        }
    }
    println!("safeguard: {limited} steps shortened");
    assert!(limited > 20, "the safeguard was not exercised ({limited} steps shortened)");
}

#[test]
fn enumeration_is_invariant_under_the_units_of_w_and_q() {
    // λ(sW, s'q) = (s'/s) λ(W, q): the enumeration's feasibility test is relative to ‖q‖∞, so
    // it finds the dense answer at drives and mobilities of any scale
    let mut rng = Rng(29);
    for m in [2usize, 5, 8] {
        for _ in 0..4 {
            let w = common::random_w(|| normal(&mut rng), m, m + 2, 0.0);
            let q: Vec<f64> = (0..m).map(|_| normal(&mut rng)).collect();
            let base = solve_dense(&w, &q).unwrap();
            for (sw, sq) in [(1.0, 1e8), (1.0, 1e-8), (1e8, 1e8), (1e-6, 1.0)] {
                let ws: Vec<f64> = w.iter().map(|v| v * sw).collect();
                let qs: Vec<f64> = q.iter().map(|v| v * sq).collect();
                let b = solve_brute_force(&ws, &qs).expect("an SPD LCP has a solution");
                for (x, y) in b.lambda.iter().zip(&base.lambda) {
                    let scaled = x * sw / sq;
                    assert!(
                        (scaled - y).abs() <= 1e-12 * (1.0 + y.abs()),
                        "m = {m}, W·{sw:e}, q·{sq:e}: {scaled} vs {y}"
                    );
                }
                assert!(b.residual <= 1e-14, "{:e}", b.residual);
            }
        }
    }
}

#[test]
fn enumeration_returns_the_exact_set_when_a_near_one_is_feasible() {
    // W = [[1, a], [a, 1]], q = (−1, −a − ε): the exact answer has both contacts loaded,
    // λ = (1 − aλ₂, λ₂) with λ₂ = ε/(1 − a²); the set {0} alone is feasible to the enumeration's
    // tolerance (its w₂ = −ε ≥ −1e-10‖q‖) but has residual ε: the smaller residual is returned
    let (a, eps) = (0.5, 1e-11);
    let w = [1.0, a, a, 1.0];
    let q = [-1.0, -a - eps];
    let l2 = eps / (1.0 - a * a);
    let b = solve_brute_force(&w, &q).unwrap();
    assert!((b.lambda[1] - l2).abs() <= 1e-15 && (b.lambda[0] - (1.0 - a * l2)).abs() <= 1e-15, "{:?}", b.lambda);
    assert!(b.residual <= 1e-15, "{:e}", b.residual);
}

// ---------------------------------------------------------------- Coulomb friction

#[test]
fn the_coulomb_residual_is_its_definition() {
    // r = max_α max(|min(ωλ, ḣ)|, |mid(ω(f + μλ), v, ω(f − μλ))|) / ‖q‖∞ (contact::friction
    // module documentation), at a point that is not a solution, ω = 2, μ = 0.5, ‖q‖ = 4:
    // contact 0: min(2, −0.5) = −0.5; mid(2(0.1 + 0.5), 0.3, 2(0.1 − 0.5)) = mid(1.2, 0.3, −0.8) = 0.3
    // contact 1: min(0.5, 3) = 0.5;   mid(2(0.2 + 0.125), −1, 2(0.2 − 0.125)) = mid(0.65, −1, 0.15) = 0.15
    // contact 2: a negative λ = −0.1 counts ω|λ| = 0.2 (min(−0.2, 0.05) = −0.2 too)
    let (lambda, f, hdot, v) = ([1.0, 0.25, -0.1], [0.1, 0.2, 0.0], [-0.5, 3.0, 0.05], [0.3, -1.0, 0.0]);
    assert_eq!(coulomb_residual(&lambda, &f, &hdot, &v, 0.5, 2.0, 4.0), 0.5 / 4.0);
    // one term at a time: the slip term of contact 0 alone (λḣ complementary)
    assert_eq!(coulomb_residual(&[1.0], &[0.1], &[0.0], &[0.3], 0.5, 2.0, 4.0), 0.3 / 4.0);
    assert_eq!(coulomb_residual(&[1.0], &[0.1], &[0.0], &[-3.0], 0.5, 2.0, 4.0), 0.8 / 4.0);
    assert_eq!(coulomb_residual(&[1.0], &[0.1], &[0.0], &[3.0], 0.5, 2.0, 4.0), 1.2 / 4.0);
    // a negative λ counts at least ω|λ|
    assert_eq!(coulomb_residual(&[-0.1], &[0.0], &[-0.3], &[0.0], 0.0, 2.0, 1.0), 0.3);
    assert_eq!(coulomb_residual(&[-0.1], &[0.0], &[1.0], &[0.0], 0.0, 2.0, 1.0), 0.2);
    // qnorm = 0: unnormalised
    assert_eq!(coulomb_residual(&lambda, &f, &hdot, &v, 0.5, 2.0, 0.0), 0.5);
    // at a solution (stick inside the bound, slip at it against v, separated) it is 0
    let r = coulomb_residual(&[1.0, 2.0, 0.0], &[0.2, -1.0, 0.0], &[0.0, 0.0, 0.7], &[0.0, 0.4, 0.1], 0.5, 2.0, 1.0);
    assert_eq!(r, 0.0);
}

#[test]
fn malformed_frictional_problems_are_refused_by_name() {
    let ok_w = [2.0, 0.1, 0.1, 1.0];
    let ok_q = [-1.0, 0.5];
    assert!(friction::solve_dense(&ok_w, &ok_q, 0.5).is_ok());
    let input = |r: Result<FrictionSolution, SolveError>, key: &str| match r {
        Err(SolveError::Input(e)) => assert!(e.to_string().contains(key), "{e}"),
        other => panic!("expected an input error naming {key}, got {other:?}"),
    };
    // an odd drive, a W of the wrong size
    input(friction::solve_dense(&[1.0; 9], &[1.0; 3], 0.5), "contact.delassus");
    input(friction::solve_dense(&[1.0; 9], &ok_q, 0.5), "contact.delassus");
    // μ negative or not finite; μ = 0 is frictionless, not an error
    for mu in [-0.1, f64::NAN, f64::INFINITY] {
        input(friction::solve_dense(&ok_w, &ok_q, mu), "contact.friction");
    }
    assert!(friction::solve_dense(&ok_w, &ok_q, 0.0).is_ok());
    assert!(matches!(
        friction::solve_dense(&[2.0, f64::NAN, f64::NAN, 1.0], &ok_q, 0.5),
        Err(SolveError::NonFinite(_))
    ));
    assert!(matches!(friction::solve_dense(&ok_w, &[f64::NAN, 0.0], 0.5), Err(SolveError::NonFinite(_))));
    // symmetry relative to the largest entry, at every scale of the units; the last pair of
    // entries checked too
    for s in [1e-8, 1.0, 1e8] {
        let w: Vec<f64> = [2.0, 0.1, 0.0, 0.3, 0.1, 1.0, 0.2, 0.0, 0.0, 0.2, 3.0, 0.1, 0.3, 0.0, 0.1, 1.5]
            .iter()
            .map(|v| v * s)
            .collect();
        let q = [-1.0, 0.5, 0.2, -0.3];
        assert!(friction::solve_dense(&w, &q, 0.5).is_ok(), "scale {s:e}");
        for (a, b) in [(1, 4), (11, 14)] {
            let mut bad = w.clone();
            bad[a] += 1e-6 * 3.0 * s;
            input(friction::solve_dense(&bad, &q, 0.5), "contact.delassus");
            let mut fine = w.clone();
            fine[b] += 1e-12 * 3.0 * s;
            assert!(friction::solve_dense(&fine, &q, 0.5).is_ok(), "scale {s:e}: an asymmetry of 1e-12 refused");
        }
    }
    // a negative diagonal entry (the last one too) is not a mobility
    for i in [0, 3] {
        let mut w = [1.0, 0.0, 0.0, 1.0];
        w[i] = -1.0;
        assert!(matches!(friction::solve_dense(&w, &ok_q, 0.5), Err(SolveError::NotPositiveDefinite(_))));
    }
    // a contact with no normal mobility (a zero row and column) is accepted: separating, it is
    // released (λ = 0, so f = 0, and it slips at v⁰)
    let s = friction::solve_dense(&[0.0, 0.0, 0.0, 1.0], &[1.0, -0.2], 0.5).unwrap();
    assert!(s.lambda == [0.0] && s.tangential == [0.0] && (s.slip_rates[0] + 0.2).abs() <= 1e-16, "{s:?}");
    // no contacts: nothing to solve
    let s = friction::solve_dense(&[], &[], 0.5).unwrap();
    assert!(s.lambda.is_empty() && s.residual == 0.0);
}

#[test]
fn the_forces_of_a_state_assignment_satisfy_its_equalities() {
    // forces_of_states solves, for any assignment of states, the equalities that define them:
    // ḣ = 0 at loaded contacts, v = 0 at sticking ones, f = ±μλ at sliding ones, λ = f = 0 at
    // separated ones — checked on the velocities W x + q recomputed here
    let mut rng = Rng(13);
    let all = [ContactState::Separated, ContactState::Stick, ContactState::SlipPositive, ContactState::SlipNegative];
    let mut worst = 0.0f64;
    for m in 1..=5 {
        for _ in 0..20 {
            let w = common::random_w(|| normal(&mut rng), 2 * m, 4 * m, 0.0);
            let q: Vec<f64> = (0..2 * m).map(|_| normal(&mut rng)).collect();
            let mu = 0.2 + rng.next_f64();
            let states: Vec<ContactState> = (0..m).map(|_| all[(rng.next_f64() * 4.0) as usize]).collect();
            let x = friction::forces_of_states(&w, &q, mu, &states).expect("an SPD W gives a regular system");
            let y = affine(&w, &x, &q);
            let scale = inf_norm(&q) + inf_norm(&x);
            for k in 0..m {
                let (l, f, hd, v) = (x[k], x[m + k], y[k], y[m + k]);
                let residuals = match states[k] {
                    ContactState::Separated => [l.abs(), f.abs()],
                    ContactState::Stick => [hd.abs(), v.abs()],
                    ContactState::SlipPositive => [hd.abs(), (f - mu * l).abs()],
                    ContactState::SlipNegative => [hd.abs(), (f + mu * l).abs()],
                };
                worst = worst.max(residuals[0].max(residuals[1]) / scale);
            }
        }
    }
    println!("forces_of_states: equalities of 100 random assignments hold to {worst:.1e}");
    // measured 2.0e-16 (LU with partial pivoting)
    assert!(worst < 2e-15, "{worst:e}");
}

#[test]
fn the_tangential_problem_is_the_box_qp_with_bounds_mu_lambda() {
    // solve_tangential_dense against the enumerated box QP min ½fᵀW_tt f + v⁰ᵀf, |f| ≤ b,
    // whose optimality conditions are Coulomb's stick (v = 0 inside) and slip (f v ≤ 0 at the
    // bound); some bounds 0 (an unloaded contact)
    let mut rng = Rng(31);
    let (mut worst, mut worst_r) = (0.0f64, 0.0f64);
    for m in 1..=6 {
        for _ in 0..10 {
            let w = common::random_w(|| normal(&mut rng), m, 2 * m, 0.0);
            let v0: Vec<f64> = (0..m).map(|_| normal(&mut rng)).collect();
            let b: Vec<f64> = (0..m).map(|_| if rng.next_f64() < 0.15 { 0.0 } else { 0.6 * rng.next_f64() }).collect();
            let lo: Vec<f64> = b.iter().map(|v| -v).collect();
            let exact = box_by_enumeration(&w, &v0, &lo, &b);
            let s = friction::solve_tangential_dense(&w, &v0, &b).unwrap();
            let v = affine(&w, &s.tangential, &v0);
            let omega = (0..m).fold(0.0f64, |a, i| a.max(w[i * m + i]));
            let r = natural_map_residual(&s.tangential, &v, &lo, &b, omega, inf_norm(&v0));
            assert!(
                s.residual <= 1e-12 && (s.residual - r).abs() <= 1e-15,
                "reported {:e}, by definition {r:e}",
                s.residual
            );
            for k in 0..m {
                assert!(s.tangential[k].abs() <= b[k] && (s.slip_rates[k] - v[k]).abs() <= 1e-15 * inf_norm(&v0));
                worst = worst.max((s.tangential[k] - exact[k]).abs() / (1.0 + exact[k].abs()));
            }
            worst_r = worst_r.max(r);
        }
    }
    println!(
        "tangential problem vs enumeration (m ≤ 6, 60 problems): max |Δf| = {worst:.1e}, residual ≤ {worst_r:.1e}"
    );
    // measured 4.4e-17: the polish solves the stick equalities exactly
    assert!(worst < 5e-16, "{worst:e}");
    // no drive: no force, residual 0 (unnormalised at ‖v⁰‖ = 0)
    let s = friction::solve_tangential_dense(&[2.0, 0.5, 0.5, 1.0], &[0.0, 0.0], &[0.3, 0.0]).unwrap();
    assert!(s.tangential == [0.0, 0.0] && s.residual == 0.0, "{s:?}");
    // bad input is refused
    assert!(matches!(friction::solve_tangential_dense(&[1.0], &[1.0, 2.0], &[1.0, 1.0]), Err(SolveError::Input(_))));
    assert!(matches!(friction::solve_tangential_dense(&[1.0], &[1.0], &[-1.0]), Err(SolveError::NonFinite(_))));
    assert!(matches!(friction::solve_tangential_dense(&[f64::NAN], &[1.0], &[1.0]), Err(SolveError::NonFinite(_))));
}

#[test]
fn the_dense_residual_is_measured_at_the_largest_diagonal_entry() {
    // semidefinite W (rank m/2) with its diagonal graded over four decades, D^½ W₀ D^½, the
    // largest entry last: the proximal iteration stops at the documented residual
    // ‖min(ωλ, w)‖∞/‖q‖∞ with ω = max W_ii, recomputed here, ≤ 1e-12
    let mut rng = Rng(37);
    let mut worst = 0.0f64;
    for m in [6usize, 12, 20] {
        for _ in 0..4 {
            let w0 = common::random_w(|| normal(&mut rng), m, m / 2, 0.0);
            let d: Vec<f64> = (0..m).map(|i| 10f64.powf(-4.0 * (m - 1 - i) as f64 / (m - 1) as f64).sqrt()).collect();
            let w: Vec<f64> = (0..m * m).map(|e| d[e / m] * w0[e] * d[e % m]).collect();
            let q = common::solvable_q(|| rng.next_f64(), &w, m);
            let s = solve_dense(&w, &q).unwrap();
            let omega = (0..m).fold(0.0f64, |a, i| a.max(w[i * m + i]));
            let r = minimum_map_residual(&s.lambda, &affine(&w, &s.lambda, &q), &q, omega);
            assert!(
                r <= 1e-12 && (s.residual - r).abs() <= 1e-15,
                "m = {m}: reported {:e}, by definition {r:e}",
                s.residual
            );
            worst = worst.max(r);
        }
    }
    println!("dense LCP, graded semidefinite W: residual ≤ {worst:.1e}");
}

#[test]
fn the_reported_residual_at_the_start_is_the_documented_one() {
    // with no iterations allowed the report holds the residual of the start, which tests its
    // scale ω: 1/α₀, α₀ = gᵀg/gᵀWg of the projected gradient (or the α₀ given to the warm form)
    let mut rng = Rng(47);
    for m in [3usize, 8] {
        let w = common::random_w(|| normal(&mut rng), m, 2 * m, 0.0);
        let zero = vec![0.0; m];
        let apply = |v: &[f64], o: &mut [f64]| -> Result<(), ()> {
            o.copy_from_slice(&affine(&w, v, &zero));
            Ok(())
        };
        // positive drives on loaded contacts: min(ωλ, g) = ωλ, the residual is ω max λ / ‖q‖
        let q: Vec<f64> = (0..m).map(|_| 0.5 + rng.next_f64()).collect();
        let start: Vec<f64> = (0..m).map(|_| 0.01 * rng.next_f64()).collect();
        let g0 = affine(&w, &start, &q);
        let rayleigh = |pg: &[f64]| dot(pg, &affine(&w, pg, &zero)) / dot(pg, pg);
        let none = BbOptions { tolerance: 1e-12, max_iterations: 0 };
        // the LCP (λ ≥ 0) and a Coulomb box [−b, b] around the same start
        let b: Vec<f64> = start.iter().map(|v| v + 0.02 * rng.next_f64()).collect();
        let lo: Vec<f64> = b.iter().map(|v| -v).collect();
        for (lower, upper) in [(zero.clone(), vec![f64::INFINITY; m]), (lo, b)] {
            let mut x = start.clone();
            let rep = solve_bbpgd_box(apply, &q, &lower, &upper, &mut x, none).unwrap();
            let omega = rayleigh(&g0);
            let r = natural_map_residual(&start, &g0, &lower, &upper, omega, inf_norm(&q));
            assert!(!rep.converged && rep.iterations == 0 && rep.applications == 2, "{rep:?}");
            assert!((rep.residual - r).abs() <= 1e-15 * r, "m = {m}: reported {:e}, by definition {r:e}", rep.residual);
        }
        for alpha0 in [None, Some(0.37)] {
            let (mut l, mut g) = (start.clone(), g0.clone());
            let rep = solve_bbpgd_warm(apply, |_| {}, 2.0, &mut l, &mut g, alpha0, none).unwrap();
            let omega = alpha0.map_or_else(|| rayleigh(&g0), |a| 1.0 / a);
            let r = (0..m).fold(0.0f64, |a, i| a.max((omega * start[i]).min(g0[i]).abs())) / 2.0;
            assert!(!rep.converged && rep.iterations == 0, "{rep:?}");
            assert!((rep.residual - r).abs() <= 1e-15 * r, "m = {m}: reported {:e}, by definition {r:e}", rep.residual);
        }
    }
}

#[test]
fn a_first_gradient_in_the_null_space_of_w_takes_the_unit_step() {
    // W = [[1, 1], [1, 1]] (semidefinite), start λ = (1, 0), q = (−½, −3/2): the projected
    // gradient (½, −½) has no curvature (gᵀWg = 0), the first step length is 1 and the step
    // (−½, ½) changes no velocity (s·y = 0, the step length kept); the unique answer of the
    // LCP is λ = (0, 3/2), w = (1, 0) (w₂ = 0 needs λ₁ + λ₂ = 3/2, then w₁ = 1 > 0 releases 1)
    let apply = |v: &[f64], o: &mut [f64]| -> Result<(), ()> {
        o[0] = v[0] + v[1];
        o[1] = v[0] + v[1];
        Ok(())
    };
    let q = [-0.5, -1.5];
    let opts = BbOptions { tolerance: 1e-14, max_iterations: 100 };
    let mut l = vec![1.0, 0.0];
    let rep = solve_bbpgd(apply, &q, &mut l, opts).unwrap();
    assert!(rep.converged && l[0].abs() <= 1e-15 && (l[1] - 1.5).abs() <= 1e-15, "{rep:?} {l:?}");
    let (mut l, mut g) = (vec![1.0, 0.0], vec![0.5, -0.5]);
    let rep = solve_bbpgd_warm(apply, |_| {}, 1.5, &mut l, &mut g, None, opts).unwrap();
    assert!(rep.converged && rep.alpha0 == 1.0, "{rep:?}");
    assert!(l[0].abs() <= 1e-15 && (l[1] - 1.5).abs() <= 1e-15 && (g[0] - 1.0).abs() <= 1e-15, "{l:?} {g:?}");
}

#[test]
fn the_warm_form_replaces_a_meaningless_scale_or_step_length() {
    // a scale that is not a positive number is 1; a given α₀ that is not positive and finite is
    // measured instead (one more application), as if none were given
    let w = [2.0, 0.5, 0.5, 1.0];
    let apply = |v: &[f64], o: &mut [f64]| -> Result<(), ()> {
        o[0] = w[0] * v[0] + w[1] * v[1];
        o[1] = w[2] * v[0] + w[3] * v[1];
        Ok(())
    };
    let (start, q) = ([0.3, 0.01], [0.8, 1.2]);
    let g0 = affine(&w, &start, &q);
    let none = BbOptions { tolerance: 1e-12, max_iterations: 0 };
    let run = |scale: f64, alpha0: Option<f64>| {
        let (mut l, mut g) = (start.to_vec(), g0.clone());
        solve_bbpgd_warm(apply, |_| {}, scale, &mut l, &mut g, alpha0, none).unwrap()
    };
    let unit = run(1.0, None);
    assert!(unit.residual > 0.0 && unit.applications == 1, "{unit:?}");
    for scale in [0.0, -2.0, f64::NAN, f64::INFINITY] {
        assert_eq!(run(scale, None), unit, "scale {scale}");
    }
    for alpha0 in [0.0, -0.5, f64::NAN, f64::INFINITY] {
        assert_eq!(run(1.0, Some(alpha0)), unit, "α₀ = {alpha0}");
    }
    // a valid α₀ is used as given, with no application
    let given = run(1.0, Some(0.25));
    assert!(given.applications == 0 && given.alpha0 == 0.25, "{given:?}");
    assert!((given.residual - (4.0 * 0.3f64).min(g0[0]).abs().max((4.0 * 0.01f64).min(g0[1]).abs())).abs() <= 1e-16);
}

#[test]
fn the_dense_friction_solution_satisfies_its_state_equalities_exactly() {
    // the states Lemke's answer shows are polished: a sliding contact carries |f| = μλ, a
    // sticking one slips at v = 0 and a loaded one approaches at ḣ = 0, each to the rounding
    // of one LU solve (measured ≤ 5.5e-16)
    let mut rng = Rng(53);
    let (mut worst, mut slipping, mut sticking) = (0.0f64, 0usize, 0usize);
    for trial in 0..40 {
        let m = 2 + trial % 5;
        let mu = [0.2, 0.5, 1.0, 2.0][trial % 4];
        let w = common::random_w(|| normal(&mut rng), 2 * m, 4 * m, 0.02);
        let q: Vec<f64> = (0..2 * m).map(|i| if i < m { -rng.next_f64() } else { normal(&mut rng) }).collect();
        let s = friction::solve_dense(&w, &q, mu).unwrap();
        let x: Vec<f64> = s.lambda.iter().chain(&s.tangential).copied().collect();
        let y = affine(&w, &x, &q);
        let (ls, qs) = (inf_norm(&s.lambda), inf_norm(&q));
        for k in 0..m {
            let (l, f) = (s.lambda[k], s.tangential[k]);
            if l <= 1e-9 * ls {
                continue;
            }
            let mut e = y[k].abs() / qs;
            if f.abs() >= mu * l * (1.0 - 1e-9) {
                slipping += 1;
                e = e.max((f.abs() - mu * l).abs() / ls);
            } else {
                sticking += 1;
                e = e.max(y[m + k].abs() / qs);
            }
            worst = worst.max(e);
        }
    }
    println!("dense friction: state equalities hold to {worst:.1e} ({slipping} sliding, {sticking} sticking contacts)");
    assert!(slipping > 20 && sticking > 20, "{slipping} {sticking}");
    assert!(worst < 4e-15, "{worst:e}");
}

#[test]
fn the_tangential_problem_is_the_same_in_any_units() {
    // f(v⁰ s, b s) = s f(v⁰, b) and f(W_tt/s, v⁰, b s) = s f: the residual is relative to ‖v⁰‖∞,
    // so the solve meets its 1e-12 at every scale
    let mut rng = Rng(59);
    for m in [2usize, 5] {
        let w = common::random_w(|| normal(&mut rng), m, 2 * m, 0.0);
        let v0: Vec<f64> = (0..m).map(|_| normal(&mut rng)).collect();
        let b: Vec<f64> = (0..m).map(|_| 0.5 * rng.next_f64()).collect();
        let base = friction::solve_tangential_dense(&w, &v0, &b).unwrap();
        for s in [1e-6, 1e6] {
            let vs: Vec<f64> = v0.iter().map(|v| v * s).collect();
            let bs: Vec<f64> = b.iter().map(|v| v * s).collect();
            let r = friction::solve_tangential_dense(&w, &vs, &bs).unwrap();
            let ws: Vec<f64> = w.iter().map(|v| v / s).collect();
            let r2 = friction::solve_tangential_dense(&ws, &v0, &bs).unwrap();
            for k in 0..m {
                let f = base.tangential[k];
                assert!((r.tangential[k] / s - f).abs() <= 1e-14 * (1.0 + f.abs()), "scale {s:e}: {:?}", r.tangential);
                assert!(
                    (r2.tangential[k] / s - f).abs() <= 1e-14 * (1.0 + f.abs()),
                    "scale {s:e}: {:?}",
                    r2.tangential
                );
            }
            assert!(r.residual <= 1e-15 && r2.residual <= 1e-15, "{:e} {:e}", r.residual, r2.residual);
        }
    }
}
