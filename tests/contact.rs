//! Contact module: Batchelor–Green pair functions, the LCP solvers, the asperity law
//! and its hard limit, the contact stress, and the rough-pair reference trajectory.
//! Run with `--nocapture` to see the measured numbers quoted in docs/validation.md ("Contact").

mod common;

use monolayer_sd::contact::asperity::{self, AsperityLaw};
use monolayer_sd::contact::lcp::{minimum_map_residual, solve_bbpgd, solve_brute_force, solve_dense, BbOptions};
use monolayer_sd::contact::stress::{contact_stress, contacts_per_particle};
use monolayer_sd::contact::{contact_pairs, ContactMap};
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lattice::Lattice;
use monolayer_sd::rheology::{flow_response, particle_stress};
use monolayer_sd::system::Domain;
use monolayer_sd::twobody::relative_motion::pair_functions_from;
use monolayer_sd::twobody::relative_motion::{
    pair_functions, pair_functions_exact, pair_trajectory_in_shear, TrajectoryOptions,
};
use monolayer_sd::twobody::{near_contact_scalars, resistance_scalars};

// ---------------------------------------------------------------- Batchelor–Green functions

#[test]
fn batchelor_green_far_field() {
    for s in [6.0, 8.0, 12.0, 20.0, 40.0] {
        let f = pair_functions_exact(s);
        let a_ff = 5.0 / s.powi(3) - 8.0 / s.powi(5);
        let b_ff = 16.0 / (3.0 * s.powi(5));
        println!(
            "BG far  s = {s:5.1}: A = {:.6e} (5/s³ − 8/s⁵ = {a_ff:.6e}), B = {:.6e} (16/3s⁵ = {b_ff:.6e})",
            f.a, f.b
        );
        // next terms are O(s⁻⁶) for A and O(s⁻⁷) for B (relative O(s⁻³), O(s⁻²))
        assert!((f.a - a_ff).abs() < 30.0 / s.powi(6), "A({s})");
        assert!((f.b - b_ff).abs() < 60.0 / s.powi(7), "B({s})");
        // the table agrees with direct evaluation
        let t = pair_functions(s);
        assert!((t.a - f.a).abs() < 1e-6 * f.a && (t.b - f.b).abs() < 1e-5 * f.b);
    }
}

#[test]
fn batchelor_green_near_contact() {
    for xi in [1e-5, 3e-5, 1e-4, 3e-4, 1e-3] {
        let f = pair_functions_exact(2.0 + xi);
        println!("BG near ξ = {xi:.0e}: (1 − A)/ξ = {:.5}, B = {:.5}", (1.0 - f.a) / xi, f.b);
    }
    let f = pair_functions_exact(2.0 + 1e-5);
    // Batchelor & Green (1972, JFM 56, 375): 1 − A ≈ 4.077 ξ; measured 4.0769 at ξ = 1e-5
    assert!(((1.0 - f.a) / 1e-5 - 4.077).abs() < 1e-3, "(1−A)/ξ = {}", (1.0 - f.a) / 1e-5);
    // B approaches its contact value only like 1/ln(1/ξ) (the transverse functions are
    // logarithmic): evaluate the near-contact forms at ln(1/ξ) = L₁, L₂ ≫ 1 (s = 2 in the
    // prefactor) and extrapolate linearly in 1/L.
    let b_at = |xi: f64| pair_functions_from(&near_contact_scalars(xi), 2.0).b;
    let (l1, l2) = (200.0f64, 600.0f64);
    let (b1, b2) = (b_at((-l1).exp()), b_at((-l2).exp()));
    let b_contact = (l2 * b2 - l1 * b1) / (l2 - l1);
    let f0 = pair_functions(2.0 + 1e-6);
    println!("BG contact: B(ξ = 1e-6) = {:.5}, B(L = 200) = {b1:.5}, B(L = 600) = {b2:.5}, extrapolated B(2) = {b_contact:.5}", f0.b);
    // Batchelor & Green (1972): B(2) = 0.406; measured 0.40592
    assert!((b_contact - 0.406).abs() < 5e-4, "B(contact) = {b_contact}");
    // physical bounds everywhere: 0 < A < 1, 0 < B < 1 (two free spheres in strain move with
    // the fluid less than it would carry them)
    for k in 0..200 {
        let s = 2.0 + 1e-6 * 10f64.powf(k as f64 * 7.0 / 199.0);
        let f = pair_functions(s);
        assert!(f.a > 0.0 && f.a < 1.0 && f.b > 0.0 && f.b < 1.0, "s = {s}: {f:?}");
    }
}

// ---------------------------------------------------------------- LCP solvers

/// SplitMix64: a small deterministic generator for the random test problems.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.next().max(1e-300), self.next());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

fn check_solution(w: &[f64], q: &[f64], lam: &[f64], tol: f64) -> f64 {
    let m = q.len();
    let wv: Vec<f64> = (0..m).map(|r| q[r] + (0..m).map(|c| w[r * m + c] * lam[c]).sum::<f64>()).collect();
    let omega = (0..m).fold(0.0f64, |a, i| a.max(w[i * m + i]));
    let res = minimum_map_residual(lam, &wv, q, omega);
    assert!(lam.iter().all(|&l| l >= 0.0), "λ not feasible");
    assert!(res <= tol, "residual {res:e} > {tol:e}");
    res
}

#[test]
fn the_minimum_map_residual_is_its_definition() {
    // r = ‖min(ω λ, w)‖∞ / ‖q‖∞ (contact::lcp module documentation), at a point that is not a
    // solution: min(2·1, −0.5) = −0.5, min(2·0.25, 3) = 0.5, min(0, 0.2) = 0; ‖q‖∞ = 4
    let (lam, w, q) = ([1.0, 0.25, 0.0], [-0.5, 3.0, 0.2], [4.0, -2.0, 1.0]);
    assert_eq!(minimum_map_residual(&lam, &w, &q, 2.0), 0.5 / 4.0);
    // with q = 0 it is the unnormalised minimum map (0 at λ = w = 0)
    assert_eq!(minimum_map_residual(&lam, &w, &[0.0; 3], 2.0), 0.5);
    assert_eq!(minimum_map_residual(&[0.0; 3], &[0.0; 3], &[0.0; 3], 2.0), 0.0);
}

#[test]
fn dense_lcp_matches_enumeration_and_is_exact() {
    let mut rng = Rng(7);
    let mut worst = 0.0f64;
    let mut worst_diff = 0.0f64;
    for m in 1..=8 {
        for trial in 0..40 {
            let w = common::random_w(|| rng.normal(), m, m + 2, 0.0);
            let q: Vec<f64> = if trial % 2 == 0 {
                (0..m).map(|_| rng.normal()).collect()
            } else {
                common::solvable_q(|| rng.next(), &w, m)
            };
            let s = solve_dense(&w, &q).unwrap();
            worst = worst.max(check_solution(&w, &q, &s.lambda, 1e-12));
            let b = solve_brute_force(&w, &q).expect("an SPD LCP has a solution");
            for (x, y) in s.lambda.iter().zip(&b.lambda) {
                worst_diff = worst_diff.max((x - y).abs() / (1.0 + y.abs()));
            }
        }
    }
    println!("LCP dense vs enumeration (m ≤ 8, 320 SPD problems): max |Δλ|/(1+|λ|) = {worst_diff:.1e}, max residual {worst:.1e}");
    // the same complementary set is found, so λ agrees to round-off (measured 0) and the
    // residual is at round-off (measured ≤ 1.9e-15)
    assert!(worst_diff < 1e-13 && worst < 2e-14, "{worst_diff:e} {worst:e}");
}

#[test]
fn dense_lcp_large_and_semidefinite() {
    let mut rng = Rng(11);
    let (mut worst_spd, mut worst_psd, mut pivots) = (0.0f64, 0.0f64, 0usize);
    for m in [10, 20, 40, 60] {
        for _ in 0..5 {
            let w = common::random_w(|| rng.normal(), m, m, 0.0); // SPD but ill-conditioned (k = m)
            let q: Vec<f64> = (0..m).map(|_| rng.normal()).collect();
            let s = solve_dense(&w, &q).unwrap();
            pivots = pivots.max(s.pivots);
            worst_spd = worst_spd.max(check_solution(&w, &q, &s.lambda, 1e-12));
            // rank-deficient PSD (rank m/2), solvable by construction
            let w = common::random_w(|| rng.normal(), m, m / 2, 0.0);
            let q = common::solvable_q(|| rng.next(), &w, m);
            let s = solve_dense(&w, &q).unwrap();
            worst_psd = worst_psd.max(check_solution(&w, &q, &s.lambda, 1e-12));
        }
    }
    println!("LCP dense m = 10…60: SPD max residual {worst_spd:.1e} (≤ {pivots} pivots), PSD rank m/2 max residual {worst_psd:.1e}");
    // malformed input is refused, an infeasible PSD problem fails instead of looping
    assert!(solve_dense(&[1.0, 2.0, 0.0, 1.0], &[0.0, 0.0]).is_err());
    assert!(solve_dense(&[f64::NAN], &[1.0]).is_err());
    // W = [[1, −1], [−1, 1]] (PSD), q = (−1, −1): no λ ≥ 0 gives w ≥ 0 → error, finitely
    assert!(solve_dense(&[1.0, -1.0, -1.0, 1.0], &[-1.0, -1.0]).is_err());
}

#[test]
fn bbpgd_matches_the_dense_reference() {
    let mut rng = Rng(5);
    for m in [1usize, 2, 5, 10, 20, 40, 60] {
        // |Δw|/‖q‖ for SPD and PSD problems, |Δλ|/(1 + |λ|) for SPD ones (λ unique)
        let (mut worst, mut worst_lambda, mut iters) = ([0.0f64; 2], 0.0f64, [0usize; 2]);
        for psd in [false, true] {
            // semidefinite problems (non-unique λ) converge more slowly: looser tolerance
            let opts = BbOptions { tolerance: if psd { 1e-7 } else { 1e-10 }, max_iterations: 100_000 };
            for _ in 0..4 {
                let w = if psd {
                    common::random_w(|| rng.normal(), m, m.div_ceil(2), 0.0)
                } else {
                    common::random_w(|| rng.normal(), m, 2 * m, 0.0)
                };
                let q = common::solvable_q(|| rng.next(), &w, m);
                let exact = solve_dense(&w, &q).unwrap();
                let mut lam = vec![0.0; m];
                let mut napply = 0;
                let rep = solve_bbpgd(
                    |x: &[f64], o: &mut [f64]| -> Result<(), String> {
                        napply += 1;
                        for r in 0..m {
                            o[r] = (0..m).map(|c| w[r * m + c] * x[c]).sum();
                        }
                        Ok(())
                    },
                    &q,
                    &mut lam,
                    opts,
                )
                .unwrap();
                assert!(rep.converged, "m = {m} psd = {psd}: {rep:?}");
                assert_eq!(napply, rep.applications);
                iters[psd as usize] = iters[psd as usize].max(rep.iterations);
                // velocities are unique (also for PSD W); forces unique for SPD
                let wv = |l: &[f64]| {
                    (0..m).map(|r| q[r] + (0..m).map(|c| w[r * m + c] * l[c]).sum::<f64>()).collect::<Vec<_>>()
                };
                let (wa, wb) = (wv(&lam), wv(&exact.lambda));
                let qn = q.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                for (x, y) in wa.iter().zip(&wb) {
                    worst[psd as usize] = worst[psd as usize].max((x - y).abs() / qn);
                }
                if !psd {
                    for (x, y) in lam.iter().zip(&exact.lambda) {
                        worst_lambda = worst_lambda.max((x - y).abs() / (1.0 + y.abs()));
                    }
                }
            }
        }
        println!(
            "BBPGD m = {m:2}: ≤ {:5} iterations (SPD, residual 1e-10), ≤ {:5} (PSD rank m/2, 1e-7); max |Δw|/‖q‖ vs dense: SPD {:.1e}, PSD {:.1e}; SPD max |Δλ|/(1 + |λ|) {worst_lambda:.1e}",
            iters[0], iters[1], worst[0], worst[1]
        );
        // measured ≤ 9.9e-11 (w) and ≤ 8.2e-10 (λ) at residual 1e-10; PSD ≤ 2.3e-5 at 1e-7
        assert!(worst[0] < 5e-10 && worst_lambda < 5e-9, "m = {m}: {worst:?} {worst_lambda:e}");
        // SPD: ≤ 44 iterations at every m (the documented ~40, the rate of the BB steps)
        assert!(iters[0] <= 60, "m = {m}: {} iterations", iters[0]);
        assert!(worst[1] < 1e-4, "m = {m}: {worst:?}");
    }
    let opts = BbOptions { tolerance: 1e-10, max_iterations: 1000 };
    // warm start at the answer: converged after the start-up applications
    let w = common::random_w(|| rng.normal(), 8, 16, 0.0);
    let q = common::solvable_q(|| rng.next(), &w, 8);
    let mut lam = solve_dense(&w, &q).unwrap().lambda;
    let rep = solve_bbpgd(
        |x: &[f64], o: &mut [f64]| -> Result<(), ()> {
            for r in 0..8 {
                o[r] = (0..8).map(|c| w[r * 8 + c] * x[c]).sum();
            }
            Ok(())
        },
        &q,
        &mut lam,
        opts,
    )
    .unwrap();
    assert!(rep.converged && rep.iterations == 0, "{rep:?}");
    // the caller's error passes through
    let mut l = vec![0.0; 2];
    let r = solve_bbpgd(|_: &[f64], _: &mut [f64]| Err("solve failed"), &[-1.0, 1.0], &mut l, opts);
    assert_eq!(r.unwrap_err(), "solve failed");
}

#[test]
fn a_contact_is_released_when_its_force_would_turn_tensile() {
    // two contacts sharing particle 1 in a chain 0–1–2 with a mobility M = I/(6π) per particle
    let pos = vec![[0.0, 0.0], [2.001, 0.0], [4.002, 0.0]];
    let pairs = contact_pairs(&Domain::Unbounded, &pos, 1.0, 0.01);
    assert_eq!(pairs.len(), 2);
    let map = ContactMap::new(pairs, 3);
    let mob = |f: &[[f64; 2]], u: &mut [[f64; 2]]| -> Result<(), ()> {
        for (v, g) in u.iter_mut().zip(f) {
            *v = [g[0] / (6.0 * std::f64::consts::PI), g[1] / (6.0 * std::f64::consts::PI)];
        }
        Ok(())
    };
    let w = map.dense_delassus(mob).unwrap();
    // pair 0 (0,1) approaching; pair 1 (1,2) opening fast enough (0.6 > the 0.5 that λ₀ pushing
    // particle 1 towards 2 costs it, W₁₀ = −1/6π): only the first is loaded
    let q = [-1.0, 0.6];
    let s = solve_dense(&w, &q).unwrap();
    assert!(s.lambda[0] > 0.0 && s.lambda[1] == 0.0 && s.w[1] > 0.0, "{s:?}");
    let mut lam = vec![5.0, 5.0]; // a stale warm start with both loaded
    let rep = solve_bbpgd(map.delassus(mob), &q, &mut lam, BbOptions::default()).unwrap();
    assert!(rep.converged && lam[1] == 0.0 && (lam[0] - s.lambda[0]).abs() < 1e-6 * s.lambda[0], "{lam:?}");
    // a separating pair alone: λ = 0
    let s = solve_dense(&w, &[0.2, 0.3]).unwrap();
    assert_eq!(s.lambda, vec![0.0, 0.0]);
}

// ---------------------------------------------------------------- geometry and stress

#[test]
fn approach_rates_across_a_lees_edwards_boundary() {
    // a sheared cell b2 = (0.3 L, L) in simple shear; particles moving affinely with the flow
    // must see every pair — images included — deform affinely: ḣ = n·(L d)
    let (l, g) = (12.0, 0.7);
    let lat = Lattice::new([l, 0.0], [0.3 * l, l]).unwrap();
    let flow = LinearFlow::new([[0.0, g], [0.0, 0.0]]).unwrap();
    let pos = vec![[5.0, 0.4], [5.0 + 0.3 * l - 1.0, l - 1.3], [1.0, 6.0]];
    let pairs = contact_pairs(&Domain::Periodic(lat), &pos, 1.0, 0.5);
    assert_eq!(pairs.len(), 1);
    let p = pairs[0];
    assert!(p.shift[1].abs() > 0.5 * l, "the pair is across the boundary: {p:?}");
    let map = ContactMap::new(pairs, 3);
    let u: Vec<[f64; 2]> = pos.iter().map(|&x| flow.velocity_at(x)).collect();
    let rate = map.approach_rates(&u, &flow)[0];
    let ld = flow.velocity_at(p.separation);
    let expect = p.normal[0] * ld[0] + p.normal[1] * ld[1];
    println!("LE pair: d = {:?}, shift = {:?}, ḣ = {rate:.12} (n·L·d = {expect:.12})", p.separation, p.shift);
    assert!((rate - expect).abs() < 1e-13 && expect.abs() > 1e-3);
    // without the image term the rate would be wrong by n·L·s
    let mut lin = [0.0];
    map.apply_gt(&u, &mut lin);
    assert!((lin[0] - rate).abs() > 1e-2);
}

#[test]
fn contact_stress_sign_and_contact_number() {
    // one pair pressed along x in pure strain compressing along x: E = diag(−1, 1)
    let pos = vec![[0.0, 0.0], [2.001, 0.0], [10.0, 10.0]];
    let pairs = contact_pairs(&Domain::Unbounded, &pos, 1.0, 0.01);
    let lam = vec![2.5];
    let area = 100.0;
    let s = contact_stress(&pairs, &lam, area);
    let p = pairs[0];
    let f = [lam[0] * p.normal[0], lam[0] * p.normal[1]];
    let reference = particle_stress(&[], &[(p.separation, f)], area);
    assert!((s.xx - reference.xx).abs() < 1e-15 && (s.xy - reference.xy).abs() < 1e-15);
    assert!((s.xx + 2.5 * 2.001 / area).abs() < 1e-14 && s.yy == 0.0);
    let strain = LinearFlow::new([[-1.0, 0.0], [0.0, 1.0]]).unwrap().strain_rate();
    let eta = flow_response(&s, &strain, 1.0, 1.0, 0.1).unwrap().viscosity;
    println!("contact stress: Σxx = {:.5e}, η contribution in strain compressing the pair = {eta:.5e} (> 0)", s.xx);
    assert!(eta > 0.0);
    assert_eq!(contacts_per_particle(&lam, 3, 0.0), 2.0 / 3.0);
}

#[test]
fn contact_stress_of_pairs_at_any_angle_is_the_force_dipole() {
    // two contacts at general angles (every component of n n and n t nonzero): the stress
    // against −(1/A) Σ r (λ n n + f (n t + t n)/2), with n, r from the positions, t = ẑ × n
    let (r1, a1, r2, a2) = (2.004, 0.3, 2.002, 2.0);
    let pos =
        vec![[0.0, 0.0], [r1 * f64::cos(a1), r1 * f64::sin(a1)], [r2 * f64::cos(a2), r2 * f64::sin(a2)], [9.0, 9.0]];
    let pairs = contact_pairs(&Domain::Unbounded, &pos, 1.0, 0.01);
    assert_eq!(pairs.len(), 2);
    let (lam, tang, area) = ([2.5, 0.8], [0.7, 0.3], 40.0);
    let mut expect = [[0.0; 3]; 2];
    for p in &pairs {
        // force on i from j, normal from j to i
        let d = [pos[p.i][0] - pos[p.j][0], pos[p.i][1] - pos[p.j][1]];
        let r = d[0].hypot(d[1]);
        let (n, t) = ([d[0] / r, d[1] / r], [-d[1] / r, d[0] / r]);
        let k = if p.i == 1 || p.j == 1 { 0 } else { 1 };
        for (friction, e) in expect.iter_mut().enumerate() {
            let f = if friction == 1 { tang[k] } else { 0.0 };
            e[0] -= r * (lam[k] * n[0] * n[0] + f * n[0] * t[0]) / area;
            e[1] -= r * (lam[k] * n[0] * n[1] + f * 0.5 * (n[0] * t[1] + t[0] * n[1])) / area;
            e[2] -= r * (lam[k] * n[1] * n[1] + f * n[1] * t[1]) / area;
        }
    }
    let order = |v: [f64; 2]| if pairs[0].i == 1 || pairs[0].j == 1 { v.to_vec() } else { vec![v[1], v[0]] };
    let frictionless = contact_stress(&pairs, &order(lam), area);
    let frictional = frictional_contact_stress(&pairs, &order(lam), &order(tang), area);
    for (s, e) in [(frictionless, expect[0]), (frictional, expect[1])] {
        let got = [s.xx, s.xy, s.yy];
        for k in 0..3 {
            assert!((got[k] - e[k]).abs() < 1e-15, "component {k}: {} against {}", got[k], e[k]);
            assert!(e[k].abs() > 1e-3, "component {k} is exercised: {e:?}");
        }
        assert_eq!(s.zz, 0.0);
    }
    assert!((frictional.xy - frictionless.xy).abs() > 1e-3, "the tangential forces change Σxy");
}

#[test]
fn contact_number_counts_the_forces_above_the_threshold() {
    // 2 N_c / N: of λ = 0, 1e-3 and 2.5 on 5 particles, two carry a force, one exceeds 1e-3
    let lam = [0.0, 1e-3, 2.5];
    assert_eq!(contacts_per_particle(&lam, 5, 0.0), 2.0 * 2.0 / 5.0);
    assert_eq!(contacts_per_particle(&lam, 5, 1e-3), 2.0 / 5.0);
    assert_eq!(contacts_per_particle(&[], 0, 0.0), 0.0);
}

// ---------------------------------------------------------------- asperities: the hard limit

/// Pair on the compressional axis of pure strain `L = G diag(−1, 1)` (a = μ = G = 1): free
/// approach `ξ̇ = −(1 − A) s`; a repulsive force `F` (units 6πμa²G) adds `2F/ΔX^A`.
fn squeeze_rate(xi: f64, force: f64) -> f64 {
    let s = 2.0 + xi;
    let r = resistance_scalars(s);
    let a = pair_functions_from(&r, s).a;
    -(1.0 - a) * s + 2.0 * force / (r.xa11 - r.xa12)
}

#[test]
fn asperities_tend_to_hard_contact_as_they_stiffen() {
    let delta = 1e-2;
    let law = AsperityLaw::Hyperbolic;
    // hard contact: the force that holds ξ = δ, λ = (1 − A) s ΔX/2
    let r = resistance_scalars(2.0 + delta);
    let hard_force = (1.0 - pair_functions_from(&r, 2.0 + delta).a) * (2.0 + delta) * (r.xa11 - r.xa12) / 2.0;
    // hard trajectory from ξ0 = 0.1: free until δ, then held (RK4, fine step)
    let (t_end, xi0) = (3.0, 0.1);
    let rk4 = |f: &dyn Fn(f64) -> f64, x: f64, h: f64| {
        let k1 = f(x);
        let k2 = f(x + 0.5 * h * k1);
        let k3 = f(x + 0.5 * h * k2);
        let k4 = f(x + h * k3);
        x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    };
    let hard = |dt: f64| {
        let n = (t_end / dt).round() as usize;
        let mut x = xi0;
        let mut out = vec![x];
        for _ in 0..n {
            x = rk4(&|x| squeeze_rate(x, 0.0), x, dt).max(delta);
            out.push(x);
        }
        out
    };
    let dt = 2e-5;
    let h_ref = hard(dt);
    println!(
        "hard contact: λ/(6πμa²G) = {hard_force:.5}, ξ(t = 1) = {:.6}, ξ(t = 3) = {:.6}",
        h_ref[50_000], h_ref[150_000]
    );
    let mut prev = (f64::INFINITY, f64::INFINITY);
    for ff in [1e-1, 1.0, 1e1, 1e2, 1e3] {
        let f0 = ff; // F0 = ff·6πμa²G in units of 6πμa²G
        let xi_eq = asperity::equilibrium_gap(law, delta, f0, hard_force);
        // the steady state of the ODE: bisection on ξ̇(ξ) = 0 below δ
        let (mut lo, mut hi) = (1e-9, delta);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if squeeze_rate(mid, asperity::force(law, mid, delta, f0)) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let xi_ode = 0.5 * (lo + hi);
        let compression = (delta - xi_ode) / delta;
        let force_ratio = asperity::force(law, xi_ode, delta, f0) / hard_force;
        // the transient: RK4 with a step below the asperity time scale
        let tau = asperity::time_scale(law, xi_ode, delta, f0 * 6.0 * std::f64::consts::PI, 1.0, 1.0);
        let every = (dt / (0.05 * tau)).ceil().max(1.0) as usize;
        let h = dt / every as f64;
        let n = h_ref.len().saturating_sub(1) * every;
        let mut x = xi0;
        let mut dev = 0.0f64;
        for k in 1..=n {
            x = rk4(&|x| squeeze_rate(x, asperity::force(law, x, delta, f0)), x, h);
            if k % every == 0 {
                dev = dev.max((x - h_ref[k / every]).abs());
            }
        }
        println!(
            "asperity ff = {ff:7.1e}: equilibrium gap {xi_ode:.6e} (law inverse {xi_eq:.6e}), compression (δ − ξ)/δ = {compression:.3e}, F/λ_hard = {force_ratio:.6}, τG = {tau:.2e}, max_t |ξ − ξ_hard|/δ = {:.3e}",
            dev / delta
        );
        // compression ~ λ_hard/ff → 0, the force → the hard contact force, the whole
        // trajectory → the hard one
        assert!(compression < prev.0 && dev < prev.1 && (force_ratio - 1.0).abs() < 3e-3);
        prev = (compression, dev);
    }
    // at ff = 1e3 the gap stays within 0.3 % of δ of the hard-contact gap at all times
    assert!(prev.0 < 3e-3 && prev.1 < 3e-3 * delta, "{prev:?}");
}

// ---------------------------------------------------------------- rough-pair trajectory

#[test]
fn rough_pairs_in_shear_leave_on_one_trajectory() {
    let x0 = 20.0;
    let opts = TrajectoryOptions::default();
    for delta in [1e-2, 1e-3] {
        let mut exits = Vec::new();
        for y0 in [0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.6, 0.8, 1.2] {
            let t = pair_trajectory_in_shear(x0, y0, Some(delta), opts).unwrap();
            let coarse =
                pair_trajectory_in_shear(x0, y0, Some(delta), TrajectoryOptions { tolerance: 1e-9, ..opts }).unwrap();
            println!(
                "δ = {delta:.0e}, y0 = {y0:4.2}: exit offset {:.9} (tol 1e-9: {:.9}), closest r = {:.6}, contact {}",
                t.exit_offset,
                coarse.exit_offset,
                t.closest_distance,
                t.contact.map_or("none".to_string(), |c| format!(
                    "from {:?} to {:?}, duration {:.3}",
                    c.entry, c.exit, c.duration
                ))
            );
            assert!((t.exit_offset - coarse.exit_offset).abs() < 1e-7);
            match t.contact {
                Some(c) => {
                    // leaves where the free radial velocity turns positive: the top, x = 0
                    assert!(c.exit[0].abs() < 1e-9 && (c.exit[1] - (2.0 + delta)).abs() < 1e-9, "{c:?}");
                    assert!(t.exit_offset > y0);
                    exits.push(t.exit_offset);
                }
                None => assert!((t.exit_offset - y0).abs() < 1e-7, "no contact: returns to y0"),
            }
        }
        assert!(exits.len() >= 3, "δ = {delta}: {} colliding", exits.len());
        let spread = exits.iter().fold(0.0f64, |m, e| m.max((e - exits[0]).abs()));
        println!("δ = {delta:.0e}: {} colliding starts, exit offsets agree to {spread:.1e}", exits.len());
        assert!(spread < 1e-7);
    }
    // smooth spheres: fore–aft symmetry
    for y0 in [0.6, 1.0, 1.5] {
        let t = pair_trajectory_in_shear(x0, y0, None, opts).unwrap();
        println!("smooth y0 = {y0}: exit offset {:.10}, closest gap {:.3e}", t.exit_offset, t.closest_distance - 2.0);
        assert!((t.exit_offset - y0).abs() < 1e-7);
    }
}

#[test]
fn asperity_pair_forces_and_time_scale() {
    use monolayer_sd::contact::AsperityContact;
    let s = AsperityContact::new(0.0044, 2e-4).unwrap();
    let (mu, a, g) = (2.0, 1.5, 0.5);
    let pos = vec![[0.0, 0.0], [2.0 * a + 0.002 * a, 0.0], [0.0, 2.0 * a + 0.01 * a]];
    let pairs = contact_pairs(&Domain::Unbounded, &pos, a, 0.05 * a);
    let f = s.pair_forces(&pairs, mu, a, g);
    // F0 = ff·6πμa²G/δ² (δ in radii)
    let f0 = 2e-4 * 6.0 * std::f64::consts::PI * mu * a * a * g / (0.0044 * 0.0044);
    let expect: Vec<f64> =
        pairs.iter().map(|p| if p.gap < 0.0044 * a { f0 * (0.0044 * a / p.gap - 1.0) } else { 0.0 }).collect();
    for (x, y) in f.iter().zip(&expect) {
        assert!((x - y).abs() <= 1e-12 * y.abs().max(1e-300));
    }
    assert!(f.iter().filter(|&&x| x > 0.0).count() == 1);
    let tau = s.shortest_time_scale(&pairs, mu, a, g);
    assert!(tau.is_finite() && tau > 0.0);
}

#[test]
fn lcp_with_the_exact_pair_mobility_gives_the_hard_contact_force() {
    // two spheres at gap δ on the compression axis of pure strain (a = μ = G = 1): the LCP with
    // W from the exact two-sphere axial mobility must return the force that holds the gap,
    // λ = 6π (1 − A) s ΔX^A / 2 (the asperity test's hard load)
    let delta = 1e-2;
    let s = 2.0 + delta;
    let r = resistance_scalars(s);
    let a_bg = pair_functions_from(&r, s).a;
    let pos = vec![[0.0, 0.0], [s, 0.0]];
    let pairs = contact_pairs(&Domain::Unbounded, &pos, 1.0, 2.0 * delta);
    let map = ContactMap::new(pairs, 2);
    // axial mobility = inverse of 6π [[X11, X12], [X12, X11]] on the x components (the forces
    // are along the line of centres, so the transverse block is not exercised)
    let six_pi = 6.0 * std::f64::consts::PI;
    let det = six_pi * six_pi * (r.xa11 * r.xa11 - r.xa12 * r.xa12);
    let mob = |f: &[[f64; 2]], u: &mut [[f64; 2]]| -> Result<(), ()> {
        u[0] = [six_pi * (r.xa11 * f[0][0] - r.xa12 * f[1][0]) / det, 0.0];
        u[1] = [six_pi * (-r.xa12 * f[0][0] + r.xa11 * f[1][0]) / det, 0.0];
        Ok(())
    };
    // free velocities of the pair (centre at s/2 on the x axis, flow L = diag(−1, 1))
    let flow = LinearFlow::new([[-1.0, 0.0], [0.0, 1.0]]).unwrap();
    let ur = -(1.0 - a_bg) * s; // ṙ along x of x² − x¹
    let u0 = vec![[-0.5 * ur, 0.0], [0.5 * ur, 0.0]];
    let rates0 = map.approach_rates(&u0, &flow);
    assert!((rates0[0] - ur).abs() < 1e-14, "ḣ⁰ = {} vs {ur}", rates0[0]);
    let q = map.drive(&rates0, delta, 0.1);
    let w = map.dense_delassus(mob).unwrap();
    let sol = solve_dense(&w, &q).unwrap();
    let expect = six_pi * (1.0 - a_bg) * s * (r.xa11 - r.xa12) / 2.0;
    println!("pair in strain at contact: LCP λ = {:.10}, lubrication balance {expect:.10}", sol.lambda[0]);
    assert!((sol.lambda[0] - expect).abs() < 1e-10 * expect);
    let mut lam = vec![0.0];
    let rep = solve_bbpgd(map.delassus(mob), &q, &mut lam, BbOptions::default()).unwrap();
    assert!(rep.converged && (lam[0] - expect).abs() < 1e-8 * expect, "{rep:?}");
}

// ---------------------------------------------------------------- Coulomb friction (LCP level)

use monolayer_sd::contact::friction::{self, FrictionSolution, StaggeredOptions};
use monolayer_sd::contact::stress::frictional_contact_stress;

/// A frictional test problem: `W` (2m × 2m, SPD or PSD of rank `k`) and a drive that pushes
/// about two thirds of the contacts together and shears all of them.
fn friction_problem(rng: &mut Rng, m: usize, k: usize, shift: f64) -> (Vec<f64>, Vec<f64>) {
    let w = common::random_w(|| rng.normal(), 2 * m, k, shift);
    let q: Vec<f64> = (0..2 * m)
        .map(|i| {
            if i < m {
                if rng.next() < 0.67 {
                    -rng.next()
                } else {
                    rng.next()
                }
            } else {
                rng.normal()
            }
        })
        .collect();
    (w, q)
}

/// Checks Coulomb's conditions on a solution from its own velocities `W x + q` (recomputed
/// here), to `tol` relative to `‖q‖∞` (velocities) and `max λ` (forces); returns the counts of
/// (separated, stick, slip) contacts.
fn check_coulomb(w: &[f64], q: &[f64], mu: f64, s: &FrictionSolution, tol: f64) -> (usize, usize, usize) {
    let m = q.len() / 2;
    let x: Vec<f64> = s.lambda.iter().chain(&s.tangential).copied().collect();
    let y: Vec<f64> = (0..2 * m).map(|r| q[r] + (0..2 * m).map(|c| w[r * 2 * m + c] * x[c]).sum::<f64>()).collect();
    let vq = q.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let fl = s.lambda.iter().fold(0.0f64, |a, v| a.max(*v)).max(f64::MIN_POSITIVE);
    let (mut sep, mut stick, mut slip) = (0, 0, 0);
    for k in 0..m {
        let (l, f, hd, v) = (s.lambda[k], s.tangential[k], y[k], y[m + k]);
        assert!(l >= 0.0 && hd >= -tol * vq, "contact {k}: λ = {l}, ḣ = {hd}");
        assert!((l * hd).abs() <= tol * vq * fl, "contact {k}: λḣ = {}", l * hd);
        assert!(f.abs() <= mu * l + tol * fl, "contact {k}: |f| = {} > μλ = {}", f.abs(), mu * l);
        if l <= tol * fl {
            sep += 1;
            assert!(f.abs() <= tol * fl);
        } else if f.abs() < mu * l * (1.0 - 1e-9) {
            stick += 1;
            assert!(v.abs() <= tol * vq, "sticking contact {k} slips at {v:e}");
        } else {
            slip += 1;
            assert!((f.abs() - mu * l).abs() <= tol * fl, "sliding contact {k}: |f| = {f} vs μλ = {}", mu * l);
            assert!(f * v <= tol * vq * fl, "sliding contact {k}: f v = {} > 0 (friction must oppose slip)", f * v);
        }
    }
    (sep, stick, slip)
}

#[test]
fn friction_lcp_at_zero_mu_is_the_frictionless_lcp() {
    let mut rng = Rng(11);
    for m in [1, 3, 8, 20] {
        let (w, q) = friction_problem(&mut rng, m, 2 * m, 0.05);
        let s = friction::solve_dense(&w, &q, 0.0).unwrap();
        let wnn: Vec<f64> = (0..m * m).map(|e| w[(e / m) * 2 * m + e % m]).collect();
        let r = solve_dense(&wnn, &q[..m]).unwrap();
        let scale = r.lambda.iter().fold(0.0f64, |a, v| a.max(*v)).max(1e-300);
        let d = s.lambda.iter().zip(&r.lambda).fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
        println!(
            "μ = 0, m = {m}: |λ(friction LCP) − λ(normal LCP)| = {:.1e} (relative), max |f| = {:e}",
            d / scale,
            s.tangential.iter().fold(0.0f64, |a, v| a.max(v.abs()))
        );
        assert!(d <= 1e-12 * scale && s.tangential.iter().all(|f| *f == 0.0));
    }
}

#[test]
fn dense_friction_lcp_satisfies_coulomb_and_matches_enumeration() {
    let mut rng = Rng(23);
    let mut counts = (0, 0, 0);
    for trial in 0..60 {
        let m = 1 + trial % 6;
        let mu = [0.1, 0.5, 1.0, 3.0][trial % 4];
        let (w, q) = friction_problem(&mut rng, m, 2 * m, 0.02);
        let s = friction::solve_dense(&w, &q, mu).unwrap();
        assert!(s.residual <= 1e-12, "residual {:e}", s.residual);
        let c = check_coulomb(&w, &q, mu, &s, 1e-12);
        counts = (counts.0 + c.0, counts.1 + c.1, counts.2 + c.2);
        // every state assignment: the dense solution is one of the solutions found
        let all = friction::solve_brute_force(&w, &q, mu, 1e-11);
        assert!(!all.is_empty(), "enumeration found no solution (m = {m}, μ = {mu})");
        let close = all.iter().any(|b| {
            b.lambda
                .iter()
                .chain(&b.tangential)
                .zip(s.lambda.iter().chain(&s.tangential))
                .all(|(x, y)| (x - y).abs() <= 1e-9 * (1.0 + y.abs()))
        });
        assert!(close, "Lemke's solution is not among the {} enumerated ones", all.len());
    }
    println!("dense friction LCP, 60 problems (m ≤ 6, μ = 0.1 … 3): contacts separated / stick / slip = {counts:?}");
    assert!(counts.1 > 20 && counts.2 > 20, "{counts:?}: both stick and slip must be exercised");
    // larger problems, SPD and rank-deficient
    for (m, k) in [(40, 80), (60, 120), (30, 40)] {
        let (w, q) = friction_problem(&mut rng, m, k, if k < 2 * m { 0.0 } else { 0.01 });
        let s = friction::solve_dense(&w, &q, 0.5).unwrap();
        let c = check_coulomb(&w, &q, 0.5, &s, 1e-12);
        println!(
            "dense friction LCP m = {m}, rank {k}: {} pivots, residual {:.1e}, separated/stick/slip {c:?}",
            s.iterations, s.residual
        );
    }
}

#[test]
fn staggered_friction_solve_matches_the_dense_reference() {
    let mut rng = Rng(5);
    for (m, mu) in [(5, 0.5), (20, 0.2), (40, 0.5), (40, 2.0)] {
        let (w, q) = friction_problem(&mut rng, m, 2 * m, 0.05);
        let d = friction::solve_dense(&w, &q, mu).unwrap();
        let (mut l, mut f) = (vec![0.0; m], vec![0.0; m]);
        let apply = |x: &[f64], o: &mut [f64]| -> Result<(), ()> {
            for r in 0..2 * m {
                o[r] = (0..2 * m).map(|c| w[r * 2 * m + c] * x[c]).sum();
            }
            Ok(())
        };
        let rep = friction::solve_staggered(
            apply,
            &q,
            mu,
            &mut l,
            &mut f,
            StaggeredOptions { tolerance: 1e-10, ..Default::default() },
        )
        .unwrap();
        let scale = d.lambda.iter().fold(0.0f64, |a, v| a.max(*v));
        let err =
            l.iter().chain(&f).zip(d.lambda.iter().chain(&d.tangential)).fold(0.0f64, |a, (x, y)| a.max((x - y).abs()))
                / scale;
        println!(
            "staggered m = {m}, μ = {mu}: {} rounds, {} applications, residual {:.1e}, |x − x_dense|/max λ = {err:.1e}",
            rep.rounds, rep.applications, rep.residual
        );
        assert!(rep.converged && err < 2e-9, "{rep:?} {err}");
    }
}

#[test]
fn frictional_contact_stress_is_the_symmetric_dipole() {
    // a pair along x: normal force λ and tangential force f (on i along t = ŷ)
    let pos = vec![[2.001, 0.0], [0.0, 0.0]];
    let pairs = contact_pairs(&Domain::Unbounded, &pos, 1.0, 0.01);
    let (lam, f, area) = (vec![2.5], vec![-0.7], 50.0);
    let s = frictional_contact_stress(&pairs, &lam, &f, area);
    let p = pairs[0];
    assert_eq!(p.normal, [1.0, 0.0]);
    // −(1/A) sym(d ⊗ F), d = (r, 0), F = (λ, f): xx = −rλ/A, xy = −r f/(2A), yy = 0
    assert!(
        (s.xx + 2.001 * 2.5 / area).abs() < 1e-15 && (s.xy + 2.001 * -0.7 / (2.0 * area)).abs() < 1e-15 && s.yy == 0.0
    );
    let reference = particle_stress(&[], &[(p.separation, [2.5, -0.7])], area);
    assert!(
        (s.xx - reference.xx).abs() < 1e-15
            && (s.xy - reference.xy).abs() < 1e-15
            && (s.yy - reference.yy).abs() < 1e-15
    );
    // without tangential force it is the frictionless stress bit for bit
    assert_eq!(frictional_contact_stress(&pairs, &lam, &[0.0], area), contact_stress(&pairs, &lam, area));
}

/// The dense LCP in the units a scene gives it: `λ(sW, q) = λ(W, q)/s` exactly in exact
/// arithmetic, so at `s = 1e-8 … 1e8` (mobilities of μ and a far from 1) the pivoting finds the
/// same complementary set in the same number of pivots and λ scales to round-off; the input
/// checks keep their meaning at every scale (a relative asymmetry of 1e-6 refused, a negative
/// diagonal refused, a zero row of a contact that cannot move accepted).
#[test]
fn the_dense_lcp_is_invariant_under_the_units_of_the_mobility() {
    let mut rng = Rng(23);
    for m in [3usize, 8, 20] {
        for _ in 0..4 {
            let w = common::random_w(|| rng.normal(), m, m + 2, 0.0);
            let q: Vec<f64> = (0..m).map(|_| rng.normal()).collect();
            let base = solve_dense(&w, &q).unwrap();
            for s in [1e-8, 1e8] {
                let ws: Vec<f64> = w.iter().map(|v| v * s).collect();
                let r = solve_dense(&ws, &q).unwrap();
                assert_eq!(r.pivots, base.pivots, "m = {m}, scale {s:e}: pivots");
                for (x, y) in r.lambda.iter().zip(&base.lambda) {
                    assert!((x * s - y).abs() <= 1e-12 * (1.0 + y.abs()), "m = {m}, scale {s:e}: {} vs {y}", x * s);
                }
                // an asymmetry of 1e-6 of the largest entry is refused at every scale
                let mut bad = ws.clone();
                bad[1] = ws[1] + 1e-6 * ws.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                assert!(solve_dense(&bad, &q).is_err(), "m = {m}, scale {s:e}: asymmetric W accepted");
            }
        }
    }
    // a negative diagonal is refused; a contact with no mobility (a zero row) is not
    assert!(solve_dense(&[-1.0, 0.0, 0.0, 1.0], &[1.0, 1.0]).is_err());
    let s = solve_dense(&[0.0, 0.0, 0.0, 1.0], &[1.0, -1.0]).unwrap();
    assert!((s.lambda[0]).abs() < 1e-15 && (s.lambda[1] - 1.0).abs() < 1e-14, "{:?}", s.lambda);
}
