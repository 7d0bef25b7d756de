//! Brownian velocities of fixed configurations (src/brownian): the Brownian resistance `R_B` as
//! the unbounded-net-force-mobility limit, the exact pieces (Cholesky, pair square roots), and
//! the fluctuation–dissipation theorem — sampled covariance = `M_B = R_B⁻¹` to sampling error,
//! dense and fast, periodic monolayers with lubrication and gaps below 0.05 a.

mod common;

use common::*;
use faer::linalg::solvers::DenseSolveCore;
use faer::{Mat, Side};
use monolayer_sd::brownian::sampling::{DenseBrownian, FastBrownian};
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lubrication::{LubricationMatrix, LubricationParameters};
use monolayer_sd::seeding::rng::Rng as StreamRng;
use monolayer_sd::solver::dense::DenseSolver;
use monolayer_sd::solver::fast::FastSolver;
use monolayer_sd::system::{Domain, Suspension};

use common::squeezed_monolayer as monolayer;

fn sym_eigenvalues(m: &Mat<f64>) -> Vec<f64> {
    let s = Mat::from_fn(m.nrows(), m.ncols(), |i, j| 0.5 * (m[(i, j)] + m[(j, i)]));
    s.self_adjoint_eigenvalues(Side::Lower).unwrap()
}

fn rigid_block(m: &Mat<f64>, n: usize) -> Mat<f64> {
    let idx: Vec<usize> = (0..n).flat_map(|p| (0..3).map(move |q| 6 * p + q)).collect();
    Mat::from_fn(3 * n, 3 * n, |i, j| m[(idx[i], idx[j])])
}

fn rel(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    (a - b).norm_l2() / b.norm_l2()
}

/// The whitened covariance statistic of samples `v` (rows) against `R_B = L Lᵀ`: with `y = Lᵀ v`
/// the samples are standard normal when their covariance is `R_B⁻¹`, and
/// `T = K ‖Ĉ_y − I‖²_F / (d(d + 1))` (`Ĉ_y = Σ y yᵀ / K`, `K` samples, dimension `d`) has
/// expectation 1; a covariance `s R_B⁻¹` raises it by about `K (s − 1)²/(d + 1)`.
fn whitened_statistic(samples: &[Vec<f64>], l: &Mat<f64>) -> f64 {
    let d = l.nrows();
    let k = samples.len() as f64;
    let mut c = Mat::<f64>::zeros(d, d);
    for v in samples {
        let y: Vec<f64> = (0..d).map(|i| (i..d).map(|j| l[(j, i)] * v[j]).sum()).collect();
        for i in 0..d {
            for j in 0..d {
                c[(i, j)] += y[i] * y[j] / k;
            }
        }
    }
    let id = Mat::<f64>::identity(d, d);
    k * (&c - &id).squared_norm_l2() / (d * (d + 1)) as f64
}

/// The entrywise statistic `max_ij |Ĉ_ij − C_ij| / √((C_ii C_jj + C_ij²)/K)` (each entry's
/// sampling standard deviation for Gaussian samples).
fn entrywise_statistic(samples: &[Vec<f64>], target: &Mat<f64>) -> f64 {
    let d = target.nrows();
    let k = samples.len() as f64;
    let mut c = Mat::<f64>::zeros(d, d);
    for v in samples {
        for i in 0..d {
            for j in 0..d {
                c[(i, j)] += v[i] * v[j] / k;
            }
        }
    }
    let mut worst = 0.0f64;
    for i in 0..d {
        for j in i..d {
            let t = target[(i, j)];
            let sd = ((target[(i, i)] * target[(j, j)] + t * t) / k).sqrt();
            worst = worst.max((c[(i, j)] - t).abs() / sd);
        }
    }
    worst
}

#[test]
fn brownian_resistance_is_the_unbounded_net_force_mobility_limit() {
    let params = LubricationParameters::default();
    for (n, c, s) in [(20, 0.35, 1u64), (30, 0.4, 2), (16, 0.3, 3)] {
        let (susp, gap) = monolayer(n, c, s);
        assert!(gap < 0.05, "a close pair: smallest gap {gap:e}");
        let m = DenseSolver::new().far_field_matrix(&susp);
        let ev = sym_eigenvalues(&m);
        // the k = 0 convention: exactly two negative eigenvalues (the net-force modes)
        assert!(ev[1] < 0.0 && ev[2] > 0.0, "N = {n}: eigenvalues of M∞ {:?}", &ev[..3]);
        let nf = LubricationMatrix::from_suspension(&susp, &params).unwrap().to_dense();
        let b = DenseBrownian::new(&susp, None, Some(&params)).unwrap();
        // (M∞ + X N U Uᵀ)⁻¹ + R_nf → R_B as X → ∞ (the error falls like 1/X)
        let mut errors = Vec::new();
        for x in [10.0, 100.0, 1000.0] {
            let mx = Mat::from_fn(6 * n, 6 * n, |i, j| m[(i, j)] + if i % 6 == j % 6 && i % 6 < 2 { x } else { 0.0 });
            let r = mx.partial_piv_lu().inverse() + &nf;
            errors.push(rel(&rigid_block(&r, n), b.resistance()));
        }
        // measured 1.3e-9 … 5.6e-7 at X = 10, falling exactly like 1/X
        assert!(errors[0] < 5e-6, "N = {n}: {errors:?}");
        for w in errors.windows(2) {
            assert!((w[0] / w[1] - 10.0).abs() < 0.5, "N = {n}: not 1/X: {errors:?}");
        }
        let er = sym_eigenvalues(b.resistance());
        // measured 0.115–0.163: positive definite
        assert!(er[0] > 0.05, "N = {n}: smallest eigenvalue of R_B {:e}", er[0]);
        // the Cholesky factor reproduces R_B to round-off
        let l = b.factor();
        let llt = l * l.transpose();
        let e = rel(&llt, b.resistance());
        assert!(e < 1e-14, "L Lᵀ vs R_B: {e:e}");
        // the pair square roots: Σ_p (E S)(E S)ᵀ = R_nf,rr (no block clipped)
        let noise = b.near_noise().unwrap();
        assert_eq!(noise.clipped(), 0, "indefinite pair blocks");
        let cols = 6 * noise.pair_count();
        let mut es = Mat::<f64>::zeros(3 * n, cols);
        for k in 0..cols {
            let mut w = vec![0.0; cols];
            w[k] = 1.0;
            let f = noise.load_from(&w).unwrap();
            for i in 0..3 * n {
                es[(i, k)] = f[i];
            }
        }
        let cov = &es * es.transpose();
        let e = rel(&cov, &rigid_block(&nf, n));
        assert!(e < 1e-13, "pair square roots vs R_nf,rr: {e:e}");
        println!(
            "N = {n}, c = {c}, smallest gap {gap:.2e}: M∞ eigenvalues {:.3e}, {:.3e}, {:.3e}; R_B smallest {:.3e}; \
             limit errors {:.2e}, {:.2e}, {:.2e}; {} pair images, smallest relative pair eigenvalue {:.2e}",
            ev[0],
            ev[1],
            ev[2],
            er[0],
            errors[0],
            errors[1],
            errors[2],
            noise.pair_count(),
            noise.smallest_relative_eigenvalue()
        );
    }
}

#[test]
fn deterministic_relative_velocities_differ_little_from_the_brownian_mobility() {
    // on loads without net force, R_rr⁻¹ of the solver and R_B⁻¹ give the same relative
    // velocities up to the k = 0 convention's effect on the net near-field force
    let params = LubricationParameters::default();
    let (susp, _) = monolayer(20, 0.35, 1);
    let n = susp.len();
    let m = DenseSolver::new().far_field_matrix(&susp);
    let nf = LubricationMatrix::from_suspension(&susp, &params).unwrap().to_dense();
    let r = m.partial_piv_lu().inverse() + &nf;
    let mx = rigid_block(&r, n).partial_piv_lu().inverse();
    let b = DenseBrownian::new(&susp, None, Some(&params)).unwrap();
    let mb = b.mobility();
    let mut rng = Rng(7);
    let mut f: Vec<f64> = (0..3 * n).map(|_| rng.next_f64() - 0.5).collect();
    monolayer_sd::brownian::remove_net_force(&mut f, 3);
    let fm = Mat::from_fn(3 * n, 1, |i, _| f[i]);
    let mut u = [&mx * &fm, &mb * &fm];
    for x in u.iter_mut() {
        let mut v: Vec<f64> = (0..3 * n).map(|i| x[(i, 0)]).collect();
        monolayer_sd::brownian::remove_net_force(&mut v, 3);
        *x = Mat::from_fn(3 * n, 1, |i, _| v[i]);
    }
    let d = rel(&u[0], &u[1]);
    // measured 2.5e-4
    assert!(d < 2.5e-3 && d > 2.5e-5, "relative-velocity difference {d:e}");
}

#[test]
fn dense_split_route_samples_have_the_fdt_covariance() {
    // the split F_B = K^{1/2} w₁ + Σ_p S_p w_p, v = R_B⁻¹ F_B, with exact pieces
    let params = LubricationParameters::default();
    let (susp, gap) = monolayer(20, 0.35, 1);
    let b = DenseBrownian::new(&susp, None, Some(&params)).unwrap();
    let pairs = b.near_noise().unwrap().pair_count();
    let mut rng = StreamRng::seed_from_u64(11);
    let k = 4000;
    let samples: Vec<Vec<f64>> = (0..k)
        .map(|_| {
            let w1: Vec<f64> = (0..6 * susp.len()).map(|_| rng.normal()).collect();
            let w2: Vec<f64> = (0..6 * pairs).map(|_| rng.normal()).collect();
            b.velocity_of(&b.far_velocity(&w1).unwrap(), &w2).unwrap()
        })
        .collect();
    let t = whitened_statistic(&samples, b.factor());
    let target = b.mobility();
    let z = entrywise_statistic(&samples, &target);
    // a target 20 % off: T rises by about K·0.04/61 ≈ 2.6
    let l_wrong = b.factor() * faer::Scale(1.2f64.sqrt());
    let t_wrong = whitened_statistic(&samples, &l_wrong);
    println!("dense split route, N = 20, gap {gap:.1e}, K = {k}: T = {t:.4} (1 expected), T for 1.2 R_B {t_wrong:.3}, max entry z {z:.3}");
    // the spread of T is about 2/d ≈ 0.03 (d = 60)
    assert!((t - 1.0).abs() < 0.15, "T = {t}");
    assert!(t_wrong > 2.0, "T for a wrong target {t_wrong}");
    // 1830 entries: the largest |z| of that many near-normal deviates is about 3.5–4
    assert!(z < 5.5, "max entry z {z}");
}

#[test]
fn fast_sampler_matches_the_dense_split_route_for_the_same_far_field_velocity() {
    // one fluctuating far-field velocity g and the same pair normals: the fast force-form solve
    // and the uniform-translation constraint against the dense R_B⁻¹ (K g + f₂)_r
    let params = LubricationParameters::default();
    for (n, c, s, tol) in [(20, 0.35, 1u64, 1e-4), (30, 0.4, 2, 1e-6)] {
        let (susp, gap) = monolayer(n, c, s);
        let b = DenseBrownian::new(&susp, None, Some(&params)).unwrap();
        let solver = FastSolver::new(tol).unwrap().with_lubrication(params);
        let problem = solver.prepare_fast(&susp).unwrap();
        let fast = FastBrownian::new(&problem, &susp, Some(&params)).unwrap();
        let pairs = b.near_noise().unwrap().pair_count();
        assert_eq!(pairs, fast.near_noise().unwrap().pair_count());
        let mut rng = StreamRng::seed_from_u64(s + 20);
        let mut worst = 0.0f64;
        for _ in 0..3 {
            let w1: Vec<f64> = (0..6 * n).map(|_| rng.normal()).collect();
            let w2: Vec<f64> = (0..6 * pairs).map(|_| rng.normal()).collect();
            let g = b.far_velocity(&w1).unwrap();
            let vd = b.velocity_of(&g, &w2).unwrap();
            let (vf, iterations) = fast.velocity_of(&g, &w2).unwrap();
            let e = rel_err(&vf, &vd);
            worst = worst.max(e);
            println!("N = {n}, tol {tol:e}, gap {gap:.1e}: relative error {e:.2e}, {iterations} GMRES iterations");
        }
        // measured 1.3e-5 … 7.6e-5 at tol 1e-4, 2.4e-7 … 7.9e-7 at 1e-6
        assert!(worst < tol, "fast vs dense Brownian velocity: {worst:e} at tolerance {tol:e}");
    }
}

#[test]
fn the_fast_far_field_velocity_is_the_positive_split_root() {
    // g = P [(P M_r P)^{1/2} P w_r + B ζ]: the real-space root by Lanczos against the exact
    // root of the fast operator's own M_r (column by column), the wave part exact (above)
    let params = LubricationParameters::default();
    for (n, c, s, tol) in [(20, 0.35, 1u64, 1e-4), (30, 0.4, 2, 1e-6)] {
        let (susp, _) = monolayer(n, c, s);
        let (mr, _, _) = split_far_field(&susp, monolayer_sd::solver::fast::FAR_FIELD_SHARE * tol);
        let q = monolayer_sd::brownian::zero_net_force_basis(n, 6);
        let a = q.transpose() * &mr * &q;
        let a = Mat::from_fn(a.nrows(), a.ncols(), |i, j| 0.5 * (a[(i, j)] + a[(j, i)]));
        let eig = a.self_adjoint_eigen(Side::Lower).unwrap();
        let (z, lam) = (eig.U(), eig.S());
        assert!((0..a.nrows()).all(|k| lam[k] > 0.0), "P M_r P positive definite");
        let zl = Mat::from_fn(z.nrows(), z.ncols(), |i, k| z[(i, k)] * lam[k].sqrt());
        let root = &q * (&zl * z.transpose()) * q.transpose();
        let solver = FastSolver::new(tol).unwrap().with_lubrication(params);
        let problem = solver.prepare_fast(&susp).unwrap();
        let fast = FastBrownian::new(&problem, &susp, Some(&params)).unwrap();
        let mut rng = StreamRng::seed_from_u64(s + 40);
        use monolayer_sd::solver::ResistanceOperators;
        let zeta = vec![0.0; problem.wave_normals()];
        // the modes' multipliers are positive semi-definite: what is clipped is round-off
        let roots = problem.wave_roots();
        assert!(roots.smallest_relative_eigenvalue > -1e-14, "{}", roots.smallest_relative_eigenvalue);
        let mut worst = 0.0f64;
        let mut steps = Vec::new();
        for _ in 0..3 {
            let w: Vec<f64> = (0..6 * n).map(|_| rng.normal()).collect();
            let (g, iterations, _) = fast.far_velocity(&w, &zeta).unwrap();
            let exact = &root * Mat::from_fn(6 * n, 1, |i, _| w[i]);
            let exact: Vec<f64> = (0..6 * n).map(|i| exact[(i, 0)]).collect();
            worst = worst.max(rel_err(&g, &exact));
            steps.push(iterations);
        }
        let er = sym_eigenvalues(&a);
        println!(
            "N = {n}, tol {tol:e}: P M_r P in [{:.3e}, {:.3e}], Lanczos {steps:?} steps, relative error {worst:.2e}",
            er[0],
            er[er.len() - 1]
        );
        assert!(worst < tol, "Lanczos root of M_r: {worst:e}");
    }
}

#[test]
fn fast_samples_have_the_fdt_covariance() {
    let params = LubricationParameters::default();
    let (susp, _) = monolayer(16, 0.3, 3);
    let b = DenseBrownian::new(&susp, None, Some(&params)).unwrap();
    let solver = FastSolver::new(1e-4).unwrap().with_lubrication(params);
    let problem = solver.prepare_fast(&susp).unwrap();
    let fast = FastBrownian::new(&problem, &susp, Some(&params)).unwrap();
    let mut rng = StreamRng::seed_from_u64(5);
    let k = 1000;
    let samples: Vec<Vec<f64>> = (0..k).map(|_| fast.sample(&mut rng).unwrap().0).collect();
    let t = whitened_statistic(&samples, b.factor());
    let z = entrywise_statistic(&samples, &b.mobility());
    println!("fast sampler, N = 16, K = {k}: T = {t:.4}, max entry z {z:.3}");
    assert!((t - 1.0).abs() < 0.15, "T = {t}");
    assert!(z < 5.5, "max entry z {z}");
}

/// `P A P` with `P` the projector removing the mean of the two translational slots (`3N`).
fn mean_free(a: &Mat<f64>, n: usize) -> Mat<f64> {
    let p = Mat::from_fn(3 * n, 3 * n, |i, j| {
        let id = if i == j { 1.0 } else { 0.0 };
        id - if i % 3 == j % 3 && i % 3 < 2 { 1.0 / n as f64 } else { 0.0 }
    });
    &p * a * &p
}

#[test]
fn without_near_pairs_the_mean_motion_is_held_and_the_relative_motion_is_the_limit() {
    // lubrication off, and a dilute layer (every centre distance > 4.5 a) whose near field has
    // no pair: the uniform translation meets no resistance, the samplers hold the mean motion
    let (squeezed, _) = monolayer(16, 0.3, 3);
    let lattice = monolayer_sd::lattice::Lattice::square((16.0 * std::f64::consts::PI / 0.02f64).sqrt()).unwrap();
    let dilute = suspension(
        positions_apart(&lattice, 16, 4.5, 9),
        Domain::Periodic(lattice),
        monolayer_sd::flow::LinearFlow::quiescent(),
        1.0,
        1.0,
    );
    let params = LubricationParameters::default();
    for (susp, lubrication) in [(&squeezed, None), (&dilute, Some(&params))] {
        let n = susp.len();
        let b = DenseBrownian::new(susp, None, lubrication).unwrap();
        assert!(b.mean_free_basis().is_some() && b.normals() == 3 * n - 2);
        let mb = b.mobility();
        // without a near field R_rr(X)⁻¹ is M∞'s rigid Schur complement, linear in the finite
        // net-force mobility X on the uniform translations only: P R_rr(X)⁻¹ P is the held
        // mobility at every X (to a round-off growing like X)
        let m = DenseSolver::new().far_field_matrix(susp);
        let xs = [10.0, 100.0, 1000.0];
        let mut errors = Vec::new();
        for x in xs {
            let mx = Mat::from_fn(6 * n, 6 * n, |i, j| m[(i, j)] + if i % 6 == j % 6 && i % 6 < 2 { x } else { 0.0 });
            let rr = rigid_block(&mx.partial_piv_lu().inverse(), n).partial_piv_lu().inverse();
            errors.push(rel(&mean_free(&rr, n), &mb));
        }
        println!(
            "held mean motion, lubrication {}: P R_rr(X)⁻¹ P vs M_B at X = 10, 100, 1000: {errors:?}",
            lubrication.is_some()
        );
        // measured 2.1e-13 … 1.4e-11 (about 2e-14 X)
        for (e, x) in errors.iter().zip(xs) {
            assert!(*e < 2e-13 * x, "X = {x}: {errors:?}");
        }
        // dense samples: covariance M_B (rank 3N − 2), zero mean translation
        let mut rng = StreamRng::seed_from_u64(21);
        let k = 3000;
        let samples: Vec<Vec<f64>> = (0..k).map(|_| b.sample(&mut rng)).collect();
        let z = entrywise_statistic(&samples, &mb);
        let drift = samples
            .iter()
            .flat_map(|v| (0..2).map(|c| v.iter().skip(c).step_by(3).sum::<f64>().abs()))
            .fold(0.0, f64::max);
        println!("  dense samples, K = {k}: max entry z {z:.3}, largest mean translation {drift:.1e}");
        assert!(z < 5.5, "max entry z {z}");
        assert!(drift < 1e-14, "mean translation {drift:e}");
        // the fast sampler with the same normals: the dense split route to its tolerance
        let solver = match lubrication {
            Some(p) => FastSolver::new(1e-6).unwrap().with_lubrication(*p),
            None => FastSolver::new(1e-6).unwrap(),
        };
        let problem = solver.prepare_fast(susp).unwrap();
        let fast = FastBrownian::new(&problem, susp, lubrication).unwrap();
        let mut worst = 0.0f64;
        for _ in 0..5 {
            let w1: Vec<f64> = (0..6 * n).map(|_| rng.normal()).collect();
            let g = b.far_velocity(&w1).unwrap();
            let (vf, _) = fast.velocity_of(&g, &[]).unwrap();
            let vd = b.velocity_of(&g, &[]).unwrap();
            worst = worst.max(rel_err(&vf, &vd));
            let f: Vec<f64> = (0..3 * n).map(|_| rng.normal()).collect();
            worst = worst.max(rel_err(&fast.mobility_times(&f).unwrap().0, &b.mobility_times(&f).unwrap()));
        }
        println!("  fast vs dense, tol 1e-6: {worst:.2e}");
        // measured 3.3e-7 (far field only), 5.0e-8 (lubrication, no pair)
        assert!(worst < 3e-6, "fast vs dense {worst:e}");
    }
}

fn free_pair(r: f64) -> Suspension {
    suspension(vec![[0.0, 0.0], [r, 0.0]], Domain::Unbounded, LinearFlow::quiescent(), 1.0, 1.0)
}

/// Relative mobilities `(G, H)` along and across the line of centres of a free pair at `r`
/// (reduced), from `M_B`: `M11 + M22 − M12 − M21` on x and on y.
fn relative_mobilities(r: f64, params: &LubricationParameters) -> (f64, f64) {
    let m = DenseBrownian::new(&free_pair(r), None, Some(params)).unwrap().mobility();
    let rel = |c: usize| m[(c, c)] + m[(3 + c, 3 + c)] - m[(c, 3 + c)] - m[(3 + c, c)];
    (rel(0), rel(1))
}

#[test]
fn rfd_drift_of_a_free_pair_is_the_divergence_of_its_relative_mobility() {
    // independent truth: for M_rel = G(r) d d + H(r)(I − d d) in the plane, the relative drift
    // is ∇·M_rel = (G′ + (G − H)/r) d; G′ by central differences in r alone
    use monolayer_sd::brownian::drift::{rfd_divergence, DEFAULT_RFD_DELTA};
    let params = LubricationParameters::default();
    for gap in [0.05, 0.5] {
        let r = 2.0 + gap;
        let h = 1e-4 * gap;
        let (g, hh) = relative_mobilities(r, &params);
        let (gp, _) = relative_mobilities(r + h, &params);
        let (gm, _) = relative_mobilities(r - h, &params);
        let exact = (gp - gm) / (2.0 * h) + (g - hh) / r;
        let s = free_pair(r);
        let mut mob = |s: &Suspension, w: &[f64]| DenseBrownian::new(s, None, Some(&params))?.mobility_times(w);
        let mut rng = StreamRng::seed_from_u64(3);
        let k = 20000;
        let (mut sum, mut sum2, mut across, mut total) = (0.0, 0.0, 0.0, 0.0);
        for _ in 0..k {
            let w: Vec<f64> = (0..6).map(|_| rng.normal()).collect();
            let d = rfd_divergence(&s, &w, DEFAULT_RFD_DELTA, &mut mob).unwrap();
            let rel_x = d[3] - d[0];
            sum += rel_x;
            sum2 += rel_x * rel_x;
            across += d[4] - d[1];
            total += d[3] + d[0];
        }
        let kf = k as f64;
        let mean = sum / kf;
        let se = ((sum2 / kf - mean * mean) / kf).sqrt();
        println!(
            "gap {gap}: exact relative drift {exact:.5e} (G = {g:.4e}, H = {hh:.4e}), RFD mean {mean:.5e} ± {se:.1e} (K = {k}); \
             across {:.2e}, sum {:.2e}",
            across / kf,
            total / kf
        );
        assert!((mean - exact).abs() < 4.0 * se, "gap {gap}: RFD {mean:e} ± {se:e} vs {exact:e}");
        // a wrong drift (e.g. G′ alone, the 1D formula) is many standard errors away
        assert!((mean - (gp - gm) / (2.0 * h)).abs() > 10.0 * se, "the (G − H)/r term is resolved");
        assert!((across / kf).abs() < 4.0 * se && (total / kf).abs() < 8.0 * se);
    }
}

#[test]
fn far_pair_coupling_mobilities_approach_the_rpy_limit() {
    // b_∥ = (1/6πμa)(3a/2r − a³/r³), b_⊥ = (1/6πμa)(3a/4r + a³/2r³): the 1/r coupling of two
    // spheres in the plane; M_B has in addition the stresslet constraint's O(r⁻⁴)
    let six_pi = 6.0 * std::f64::consts::PI;
    let mut prev = f64::INFINITY;
    for r in [6.0, 12.0, 24.0, 48.0] {
        let m = DenseBrownian::new(&free_pair(r), None, None).unwrap().mobility();
        let b_par = (1.5 / r - 1.0 / r.powi(3)) / six_pi;
        let b_perp = (0.75 / r + 0.5 / r.powi(3)) / six_pi;
        let e_par = (m[(0, 3)] - b_par).abs() / b_par;
        let e_perp = (m[(1, 4)] - b_perp).abs() / b_perp;
        let e_self = (m[(0, 0)] * six_pi - 1.0).abs();
        println!("r = {r}: coupling errors ∥ {e_par:.2e}, ⊥ {e_perp:.2e}; self {e_self:.2e}");
        let worst = e_par.max(e_perp);
        // measured: the relative coupling error is 10.9–12.5 r⁻⁶ (64× per doubling)
        assert!(worst < prev / 32.0, "r = {r}: {worst:e} after {prev:e}");
        assert!(worst * r.powi(6) < 20.0, "r = {r}: {worst:e}");
        // the self mobility along the line of centres: x^a_11 = 1 − 15/(4r⁴) + O(r⁻⁶)
        // (Batchelor 1976; measured 3.42 at r = 6, 3.67–3.72 beyond)
        if r >= 24.0 {
            assert!((e_self * r.powi(4) - 3.75).abs() < 0.1, "r = {r}: self {e_self:e}");
        }
        prev = worst;
    }
}

#[test]
fn short_time_self_diffusion_of_a_dilute_layer_is_the_stokes_einstein_value() {
    // nine spheres 30 radii apart in free space, physical units a = 1.5, μ = 2, kT = 0.7,
    // Δt = 0.01: ⟨Δx²⟩ = 2 D0 Δt per direction, D0 = kT/6πμa; ⟨Δθ²⟩ = 2 D_r Δt, D_r = kT/8πμa³
    let (a, mu, kt, dt) = (1.5, 2.0, 0.7, 0.01);
    let pos: Vec<[f64; 2]> = (0..9).map(|k| [30.0 * a * (k % 3) as f64, 30.0 * a * (k / 3) as f64]).collect();
    let s = suspension(pos, Domain::Unbounded, LinearFlow::quiescent(), a, mu);
    let b = DenseBrownian::new(&s, None, Some(&LubricationParameters::default())).unwrap();
    let scale = monolayer_sd::brownian::velocity_scale(kt, mu, a, dt);
    let mut rng = StreamRng::seed_from_u64(9);
    let k = 4000;
    let (mut msd, mut msr) = (0.0, 0.0);
    for _ in 0..k {
        let v = b.sample(&mut rng);
        for p in 0..9 {
            let (dx, dy) = (a * scale * v[3 * p] * dt, a * scale * v[3 * p + 1] * dt);
            msd += dx * dx + dy * dy;
            msr += (scale * v[3 * p + 2] * dt).powi(2);
        }
    }
    let pi = std::f64::consts::PI;
    let d = msd / (k as f64 * 9.0 * 4.0 * dt) / (kt / (6.0 * pi * mu * a));
    let dr = msr / (k as f64 * 9.0 * 2.0 * dt) / (kt / (8.0 * pi * mu * a.powi(3)));
    // sampling error √(2/(2·9K)) = 0.53 % (translation), √(2/(9K)) = 0.75 % (rotation)
    println!("D_s/D0 = {d:.4}, D_r/D_r0 = {dr:.4} (K = {k})");
    assert!((d - 1.0).abs() < 4.0 * 0.0053, "D_s/D0 = {d}");
    assert!((dr - 1.0).abs() < 4.0 * 0.0075, "D_r/D_r0 = {dr}");
}

#[test]
fn fast_rfd_follows_the_dense_one_to_the_solver_tolerance() {
    // the RFD divides the difference of two solves by δ; the fast solves' error does not blow up
    // by 1/δ because a cold-started solve's error is a smooth function of the configuration
    use monolayer_sd::brownian::drift::rfd_divergence;
    let params = LubricationParameters::default();
    let (susp, _) = monolayer(16, 0.3, 3);
    let mut rng = StreamRng::seed_from_u64(17);
    let w: Vec<f64> = (0..3 * susp.len()).map(|_| rng.normal()).collect();
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut dense_mob = |s: &Suspension, w: &[f64]| DenseBrownian::new(s, None, Some(&params))?.mobility_times(w);
    let mut errors = Vec::new();
    for delta in [1e-5, 1e-3] {
        let reference = rfd_divergence(&susp, &w, delta, &mut dense_mob).unwrap();
        for tol in [1e-4, 1e-8] {
            let solver = FastSolver::new(tol).unwrap().with_lubrication(params);
            let mut fast_mob = |s: &Suspension, w: &[f64]| {
                let problem = solver.prepare_fast(s)?;
                let b = FastBrownian::new(&problem, s, Some(&params))?;
                b.mobility_times(w).map(|(v, _)| v)
            };
            let d = rfd_divergence(&susp, &w, delta, &mut fast_mob).unwrap();
            let e = norm(&d.iter().zip(&reference).map(|(a, b)| a - b).collect::<Vec<_>>()) / norm(&reference);
            println!("δ = {delta:e}, tol {tol:e}: fast RFD vs dense {e:.2e}");
            errors.push((delta, tol, e));
        }
    }
    for (delta, tol, e) in errors {
        // measured 6.7e-4 … 6.8e-4 at tol 1e-4 and 2.3e-7 … 1.1e-6 at 1e-8 (the dense
        // reference's round-off over δ), the same for δ = 1e-5 and 1e-3
        let bound = if tol > 1e-6 { 5e-3 } else { 1e-5 };
        assert!(e < bound, "δ = {delta:e}, tol {tol:e}: {e:e}");
    }
}

// ---- Brownian runs (constrained Euler with the thermal velocities) ----

/// A scene of `n` spheres at area fraction `c` (seed `s`) in simple shear at rate 1, fast SD
/// with lubrication, constrained Euler steps of `step` strain to `strain`, and `brownian` (a
/// `[brownian]` table or nothing).
fn brownian_scene(n: usize, c: f64, s: u64, step: f64, strain: f64, brownian: &str) -> String {
    common::random_cell_scene(n, c, s)
        + &format!(
            r#"
[flow]
four_roll = {{ lambda = 0.0, rate = 1.0 }}
[hydrodynamics]
lubrication = true
method = "fast"
tolerance = 1e-4
[run]
strain = {strain}
output_every = {strain}
max_step = {step}
scheme = "euler"
{brownian}
"#
        )
}

/// Steps the scene `text` to its strain, calling `each(sim, before)` after every step with the
/// positions before it; returns the simulation's final positions and lattice.
fn run_scene(
    text: &str,
    mut each: impl FnMut(&monolayer_sd::dynamics::Simulation<'_>, &[[f64; 2]]),
) -> (Vec<[f64; 2]>, monolayer_sd::lattice::Lattice, u64) {
    use monolayer_sd::dynamics::{Cell, Simulation};
    use monolayer_sd::scene::Scene;
    let sc = Scene::from_toml_str(text, std::path::Path::new(".")).unwrap();
    let solver = sc.hydrodynamics.build();
    let settings = sc.run.unwrap();
    let mut sim =
        Simulation::new(solver.as_ref(), sc.suspension, Cell::Reproducing(sc.cell.unwrap()), settings.step).unwrap();
    if let Some(b) = sc.brownian {
        sim = sim.with_brownian(b, sc.hydrodynamics.lubrication).unwrap();
    }
    let t_end = settings.strain / sim.rate();
    while sim.state.time < t_end * (1.0 - 1e-12) {
        let before = sim.state.positions.clone();
        sim.step(t_end - sim.state.time).unwrap();
        each(&sim, &before);
    }
    (sim.state.positions.clone(), sim.lattice_now().unwrap(), sim.state.rejected)
}

#[test]
fn a_brownian_layer_without_a_near_field_runs_with_its_mean_motion_held() {
    // lubrication off in a periodic cell, no flow, kT = 1, steps of 0.0025 τ_B: the thermal
    // move is relative (zero mean); only a step that holds a pair at the gap floor moves the
    // mean, by the deterministic response to the contact forces
    let text = brownian_scene(24, 0.02, 4, 0.0025, 0.05, "[brownian]\nkt = 1.0")
        .replace("lubrication = true", "lubrication = false")
        .replace("four_roll = { lambda = 0.0, rate = 1.0 }", "gradient = [[0.0, 0.0], [0.0, 0.0]]");
    let smallest_gap = |x: &[[f64; 2]], lat: &monolayer_sd::lattice::Lattice| {
        let mut g = f64::INFINITY;
        for i in 0..x.len() {
            for j in 0..i {
                let d = lat.minimum_image([x[i][0] - x[j][0], x[i][1] - x[j][1]]);
                g = g.min(d[0].hypot(d[1]) - 2.0);
            }
        }
        g
    };
    let (mut free_steps, mut worst_mean, mut rms) = (0usize, 0.0f64, 0.0f64);
    let (_, _, rejected) = run_scene(&text, |sim, before| {
        let lat = sim.lattice_now().unwrap();
        let d: Vec<[f64; 2]> = sim
            .state
            .positions
            .iter()
            .zip(before)
            .map(|(a, b)| lat.minimum_image([a[0] - b[0], a[1] - b[1]]))
            .collect();
        let n = d.len() as f64;
        rms = rms.max((d.iter().map(|x| x[0] * x[0] + x[1] * x[1]).sum::<f64>() / n).sqrt());
        if smallest_gap(before, &lat).min(smallest_gap(&sim.state.positions, &lat)) > 0.05 {
            free_steps += 1;
            for c in 0..2 {
                worst_mean = worst_mean.max((d.iter().map(|x| x[c]).sum::<f64>() / n).abs());
            }
        }
    });
    // a step's thermal move is √(4 D0 Δt) = 0.1 a (D0 = kT/6πμa)
    println!(
        "{free_steps} steps without a pair held: largest mean displacement {worst_mean:.1e} a; rms move {rms:.3} a"
    );
    assert_eq!(rejected, 0);
    assert!(free_steps >= 15, "{free_steps} steps without a close pair");
    assert!(rms > 0.07 && rms < 0.15, "rms move {rms}");
    // measured 2.5e-13 (round-off of positions of order 50 a)
    assert!(worst_mean < 2e-12, "mean displacement {worst_mean:e}");
}

#[test]
fn brownian_scenes_are_validated() {
    use monolayer_sd::scene::Scene;
    let parse = |t: &str| Scene::from_toml_str(t, std::path::Path::new(".")).map(|s| s.brownian);
    let ok = brownian_scene(20, 0.1, 1, 0.01, 0.1, "[brownian]\npeclet = 2.0");
    let b = parse(&ok).unwrap().expect("a [brownian] table");
    assert_eq!(
        (b.temperature, b.seed),
        (monolayer_sd::brownian::motion::Temperature::Peclet(2.0), 1),
        "the seed defaults to 1"
    );
    let from = b.equilibration.expect("filled in");
    assert!((from - 0.01).abs() < 1e-15, "the self-diffusion statistics start at a tenth of run.strain: {from}");
    assert!(parse(&brownian_scene(20, 0.1, 1, 0.01, 0.1, "")).unwrap().is_none(), "off without the table");
    // the resolved scene writes it back
    let sc = Scene::from_toml_str(&ok, std::path::Path::new(".")).unwrap();
    let back = Scene::from_toml_str(&sc.to_toml(), std::path::Path::new(".")).unwrap();
    assert_eq!(back.brownian, sc.brownian);
    for (text, words) in [
        (ok.replace("peclet = 2.0", "peclet = -1.0"), "brownian.peclet"),
        (ok.replace("peclet = 2.0", "peclet = 2.0\nkt = 1.0"), "brownian.kt"),
        (ok.replace("peclet = 2.0", "kt = 0.0"), "brownian.kt"),
        (ok.replace("peclet = 2.0", "seed = 3"), "peclet"),
        (ok.replace("peclet = 2.0", "peclet = 2.0\nequilibration = 0.1"), "brownian.equilibration"),
        (ok.replace("peclet = 2.0", "peclet = 2.0\nequilibration = -0.01"), "brownian.equilibration"),
        (ok.replace("scheme = \"euler\"", "scheme = \"dp54\""), "run.scheme = \"euler\""),
        (ok.replace("scheme = \"euler\"", "scheme = \"midpoint\""), "run.scheme = \"euler\""),
        (ok.replace("scheme = \"euler\"", ""), "run.scheme = \"euler\""),
        (ok.replace("four_roll = { lambda = 0.0, rate = 1.0 }", "gradient = [[0.0, 0.0], [0.0, 0.0]]"), "flow"),
        (ok.replace("four_roll = { lambda = 0.0, rate = 1.0 }", "four_roll = { lambda = -1.0, rate = 1.0 }"), "flow"),
    ] {
        let err = parse(&text).err().unwrap_or_else(|| panic!("accepted:\n{text}")).to_string();
        assert!(err.contains(words), "{err}");
    }
    // frictional contact is refused; a periodic cell without lubrication is accepted
    use monolayer_sd::dynamics::{Cell, Simulation};
    let go = |text: &str| {
        let sc = Scene::from_toml_str(text, std::path::Path::new(".")).unwrap();
        let solver = sc.hydrodynamics.build();
        let lcp = monolayer_sd::contact::resolve::LcpMethod::for_hydrodynamics(&sc.hydrodynamics);
        let sim =
            Simulation::new(solver.as_ref(), sc.suspension, Cell::Reproducing(sc.cell.unwrap()), sc.run.unwrap().step)
                .unwrap()
                .with_contact(sc.contact, lcp)
                .unwrap();
        sim.with_brownian(sc.brownian.unwrap(), sc.hydrodynamics.lubrication).err().map(|e| e.to_string())
    };
    let hard = ok.replace("[brownian]", "[contact]\nmodel = \"hard\"\nroughness = 0.01\n[brownian]");
    assert!(go(&hard).is_none(), "hard contact is accepted");
    let rough = hard.replace("roughness = 0.01", "roughness = 0.01\nfriction = 0.5");
    assert!(go(&rough).expect("refused").contains("contact.friction"));
    let dry = ok.replace("lubrication = true", "lubrication = false");
    assert!(go(&dry).is_none(), "a periodic cell without lubrication is accepted");
    assert!(go(&ok).is_none());
    // without flow the temperature is kT and the time unit the Brownian time 6πμa³/kT
    let quiet = ok
        .replace("four_roll = { lambda = 0.0, rate = 1.0 }", "gradient = [[0.0, 0.0], [0.0, 0.0]]")
        .replace("peclet = 2.0", "kt = 0.5");
    let b = parse(&quiet).unwrap().expect("a [brownian] table");
    assert_eq!(b.temperature, monolayer_sd::brownian::motion::Temperature::ThermalEnergy(0.5));
    let sc = Scene::from_toml_str(&quiet, std::path::Path::new(".")).unwrap();
    let back = Scene::from_toml_str(&sc.to_toml(), std::path::Path::new(".")).unwrap();
    assert_eq!(back.brownian, sc.brownian);
    assert!(go(&quiet).is_none());
    let solver = sc.hydrodynamics.build();
    let sim =
        Simulation::new(solver.as_ref(), sc.suspension, Cell::Reproducing(sc.cell.unwrap()), sc.run.unwrap().step)
            .unwrap()
            .with_brownian(sc.brownian.unwrap(), sc.hydrodynamics.lubrication)
            .unwrap();
    let tau = 6.0 * std::f64::consts::PI / 0.5;
    assert!((sim.rate() * tau - 1.0).abs() < 1e-15, "1/τ_B: {}", sim.rate());
    // asperities' force scale is set by the flow rate: refused without flow
    let soft = quiet
        .replace("[brownian]", "[contact]\nmodel = \"asperity\"\nroughness = 0.01\nforce_factor = 3e-4\n[brownian]");
    assert!(go(&soft).expect("refused").contains("contact.model"));
}

#[test]
fn a_huge_peclet_number_reproduces_the_deterministic_run() {
    // the same seed draws the same normals, so the difference from the deterministic run is the
    // thermal displacement, ∝ Pe^{-1/2} (the drift, ∝ 1/Pe, is far below)
    let text = |b: &str| brownian_scene(20, 0.3, 2, 0.01, 0.1, b);
    let (det, lat, _) = run_scene(&text(""), |_, _| {});
    let diff = |pe: f64| {
        let (x, l, _) = run_scene(&text(&format!("[brownian]\npeclet = {pe:e}")), |_, _| {});
        assert!(l.same_lattice_as(&lat, 1e-12));
        let num: f64 = x
            .iter()
            .zip(&det)
            .map(|(a, b)| {
                let d = l.minimum_image([a[0] - b[0], a[1] - b[1]]);
                d[0] * d[0] + d[1] * d[1]
            })
            .sum();
        (num / det.iter().map(|p| p[0] * p[0] + p[1] * p[1]).sum::<f64>()).sqrt()
    };
    let (d12, d16) = (diff(1e12), diff(1e16));
    println!(
        "relative difference from the deterministic run: Pe = 1e12 {d12:.3e}, Pe = 1e16 {d16:.3e}, ratio {:.4}",
        d12 / d16
    );
    assert!(d16 < 1e-8, "{d16:e}");
    assert!((d12 / d16 / 100.0 - 1.0).abs() < 0.01, "{d12:e} / {d16:e}");
}

#[test]
fn dilute_sheared_layer_diffuses_transversely_at_the_short_time_self_diffusivity() {
    // 40 spheres at c = 0.04 in simple shear at Pe = 1: kT = 6πμa³γ̇, D0 = kT/6πμa = a²γ̇, so in
    // strain units ⟨Δy²⟩ relative to the centre of mass grows as 2 (D/D0) t, with D/D0 the
    // mobility's tr(P M_B P)_yy/(N − 1) · 6πμa (P: relative to the centre of mass); the
    // sampling error of Σ (Δy − Δȳ)² over K steps is √(2/(K(N − 1)))
    let (n, steps, step) = (40usize, 240usize, 0.0025);
    let text = brownian_scene(n, 0.04, 3, step, steps as f64 * step, "[brownian]\npeclet = 1.0");
    let (mut sum, mut time, mut samples) = (0.0, 0.0, 0usize);
    let mut reference = Vec::new();
    let mut t_prev = 0.0;
    let (_, _, rejected) = run_scene(&text, |sim, before| {
        let lat = sim.lattice_now().unwrap();
        let dy: Vec<f64> = sim
            .state
            .positions
            .iter()
            .zip(before)
            .map(|(a, b)| lat.minimum_image([a[0] - b[0], a[1] - b[1]])[1])
            .collect();
        let mean = dy.iter().sum::<f64>() / n as f64;
        sum += dy.iter().map(|d| (d - mean).powi(2)).sum::<f64>();
        time += (sim.state.time - t_prev) * (n - 1) as f64;
        t_prev = sim.state.time;
        samples += 1;
        if samples == 1 || samples == steps / 2 || samples == steps {
            // the mobility's value at this configuration: tr(P M_B P)_yy/(N − 1), times 6π
            let s = sim.initial_suspension();
            let susp = Suspension::new(
                1.0,
                1.0,
                sim.state.positions.clone(),
                vec![],
                vec![],
                Domain::Periodic(lat),
                *s.flow(),
                s.level(),
            )
            .unwrap();
            let m = DenseBrownian::new(&susp, None, Some(&LubricationParameters::default())).unwrap().mobility();
            let yy = |i: usize, j: usize| m[(3 * i + 1, 3 * j + 1)];
            let diag: f64 = (0..n).map(|i| yy(i, i)).sum();
            let all: f64 = (0..n).flat_map(|i| (0..n).map(move |j| (i, j))).map(|(i, j)| yy(i, j)).sum();
            reference.push((diag - all / n as f64) / (n - 1) as f64 * 6.0 * std::f64::consts::PI);
        }
    });
    let d = sum / (2.0 * time);
    let r = reference.iter().sum::<f64>() / reference.len() as f64;
    let sigma = (2.0 / (samples * (n - 1)) as f64).sqrt();
    println!(
        "D/D0 = {d:.4} ± {sigma:.4} over {samples} steps ({rejected} rejected); the mobility's {r:.4} ({reference:.4?})"
    );
    // measured over 600 steps: 0.9237 ± 0.0092 against the mobility's 0.9176 at a step of
    // 0.0025 strain; 0.9489 ± 0.0130 against 0.9157 at 0.005 — Euler–Maruyama's O(Δt) bias
    // (the RFD estimate adds its own noise, of variance O(Δt²) a step), about 1σ here. The
    // mobility's value is below 1 by the periodic images of the quasi-2D far field (measured
    // 0.913–0.919 along the run)
    assert!((d / r - 1.0).abs() < 4.0 * sigma, "D/D0 = {d} against the mobility's {r}");
    assert!(r > 0.85 && r < 1.0, "the mobility's short-time self-diffusivity at c = 0.04: {r}");
}

#[test]
fn a_brownian_run_resumes_bit_for_bit() {
    // the noise stream's state is in the checkpoint: a run resumed from its last checkpoint
    // rewrites the same files
    let d = std::env::temp_dir().join(format!("monolayer-sd-brownian-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let scene = d.join("scene.toml");
    let text = brownian_scene(20, 0.1, 5, 0.005, 0.12, "[brownian]\npeclet = 1.0\nseed = 7")
        .replace("output_every = 0.12", "output_every = 0.01\ncheckpoint_every = 5");
    std::fs::write(&scene, text).unwrap();
    let out = d.join("out");
    let run = |resume: bool| {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_monolayer-sd"));
        cmd.arg("run").arg(&scene).arg("--out").arg(&out);
        if resume {
            cmd.arg("--resume");
        }
        let o = cmd.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run(false);
    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap();
    let (series, traj, diffusion) = (read("timeseries.csv"), read("trajectory.xyz"), read("self_diffusion.csv"));
    assert_eq!(series.lines().count(), 1 + 13, "header + outputs at strain 0, 0.01, …, 0.12");
    let checkpoint: serde_json::Value = serde_json::from_str(&read("checkpoint.json")).unwrap();
    assert!(checkpoint.to_string().contains("\"noise\""), "the checkpoint holds the noise stream");
    run(true);
    assert_eq!(read("timeseries.csv"), series, "resumed time series differs from the uninterrupted run");
    assert_eq!(read("trajectory.xyz"), traj, "resumed trajectory differs");
    assert_eq!(read("self_diffusion.csv"), diffusion, "resumed self_diffusion.csv differs");
    // and the noise acts: another seed moves the particles elsewhere
    std::fs::write(&scene, std::fs::read_to_string(&scene).unwrap().replace("seed = 7", "seed = 8")).unwrap();
    let _ = std::fs::remove_dir_all(&out);
    run(false);
    assert_ne!(read("trajectory.xyz"), traj);
}

/// Steps the scene `text` (with its `[contact]` and `[brownian]`) to its strain; returns the
/// smallest gap over the ends of all steps (radii), the steps, the steps whose contact problem
/// had a pair under force, and the rejected steps.
fn run_rough_scene(text: &str) -> (f64, u64, u64, u64) {
    use monolayer_sd::dynamics::{Cell, Simulation};
    use monolayer_sd::scene::Scene;
    let sc = Scene::from_toml_str(text, std::path::Path::new(".")).unwrap();
    let solver = sc.hydrodynamics.build();
    let lcp = monolayer_sd::contact::resolve::LcpMethod::for_hydrodynamics(&sc.hydrodynamics);
    let settings = sc.run.unwrap();
    let cell = sc.cell.unwrap();
    let mut sim = Simulation::new(solver.as_ref(), sc.suspension, Cell::Reproducing(cell), settings.step)
        .unwrap()
        .with_contact(sc.contact, lcp)
        .unwrap()
        .with_brownian(sc.brownian.unwrap(), sc.hydrodynamics.lubrication)
        .unwrap();
    let t_end = settings.strain / sim.rate();
    let (mut smallest, mut pressed) = (f64::INFINITY, 0);
    while sim.state.time < t_end * (1.0 - 1e-12) {
        let r = sim.step(t_end - sim.state.time).unwrap();
        pressed += (r.contacts.active() > 0) as u64;
        let l = sim.lattice_now().unwrap();
        let x = &sim.state.positions;
        for i in 0..x.len() {
            for j in 0..i {
                let d = l.minimum_image([x[i][0] - x[j][0], x[i][1] - x[j][1]]);
                smallest = smallest.min(d[0].hypot(d[1]) - 2.0);
            }
        }
    }
    (smallest, sim.state.steps, pressed, sim.state.rejected)
}

#[test]
fn hard_contact_holds_brownian_pairs_at_the_roughness_height() {
    // Pe = 1 at c = 0.3: the thermal displacement of a step (√(2 D0 Δt) ≈ 0.03 a free, less
    // for a lubricated pair) is larger than the roughness 0.01 a, so pairs are pressed by the
    // noise; the contact problem sees it and every step ends with every gap at or above δ
    let text = brownian_scene(
        20,
        0.3,
        4,
        0.005,
        0.2,
        "[contact]\nmodel = \"hard\"\nroughness = 0.01\n[brownian]\npeclet = 1.0",
    );
    let (smallest, steps, pressed, rejected) = run_rough_scene(&text);
    println!("hard contact, Pe = 1: smallest gap {smallest:.6e} a over {steps} steps, {pressed} with forces, {rejected} rejected");
    assert!(smallest >= 0.01 * (1.0 - 1e-6), "a gap below δ: {smallest:e}");
    // measured: 9 of 42 steps with a pair under force
    assert!(pressed * 10 >= steps, "the noise presses pairs into contact: {pressed} of {steps} steps");
    assert_eq!(rejected, 0, "the contact problem sees the noise: no step ends below δ");
    // compressible asperities: the force follows the gap; no gap below the gap floor
    let soft = brownian_scene(
        20,
        0.3,
        4,
        0.005,
        0.1,
        "[contact]\nmodel = \"asperity\"\nroughness = 0.01\nforce_factor = 3e-4\n[brownian]\npeclet = 1.0",
    );
    let (smallest, steps, pressed, rejected) = run_rough_scene(&soft);
    println!("asperities, Pe = 1: smallest gap {smallest:.6e} a over {steps} steps, {pressed} with forces, {rejected} rejected");
    assert!(smallest > 0.0 && smallest < 0.01, "compressed asperities: {smallest:e}");
}

/// `(M_r, M_w)` of the fast far field of `s` at tolerance `tol`, column by column (`6N × 6N`).
fn split_far_field(s: &Suspension, tol: f64) -> (Mat<f64>, Mat<f64>, monolayer_sd::farfield::fast::FastFarField) {
    use monolayer_sd::farfield::fast::{FarFieldScratch, FastFarField, FastParameters};
    let Domain::Periodic(l) = s.domain() else { panic!("periodic") };
    let ff = FastFarField::new(s.positions(), l, FastParameters::from_tolerance(tol));
    let d = 6 * s.len();
    let (mut mr, mut mw) = (Mat::<f64>::zeros(d, d), Mat::<f64>::zeros(d, d));
    let mut scratch = FarFieldScratch::default();
    for j in 0..d {
        let mut x = vec![0.0; d];
        x[j] = 1.0;
        let (mut full, mut real) = (vec![0.0; d], vec![0.0; d]);
        ff.apply_with(&x, &mut full, &mut scratch);
        ff.apply_real_with(&x, &mut real, &mut scratch);
        for i in 0..d {
            mr[(i, j)] = real[i];
            mw[(i, j)] = full[i] - real[i];
        }
    }
    (mr, mw, ff)
}

#[test]
fn the_wave_space_sample_has_exactly_the_wave_space_mobility_as_covariance() {
    // B Bᵀ summed over every unit normal of the mesh against M_w applied to unit vectors
    use monolayer_sd::farfield::fast::FarFieldScratch;
    let (susp, _) = monolayer(6, 0.3, 2);
    let (_, mw, ff) = split_far_field(&susp, 1e-4);
    let roots = ff.wave_roots();
    let d = 6 * susp.len();
    let mut c = Mat::<f64>::zeros(d, d);
    let mut scratch = FarFieldScratch::default();
    let mut zeta = vec![0.0; ff.wave_normals()];
    for j in 0..zeta.len() {
        zeta[j] = 1.0;
        let mut b = vec![0.0; d];
        ff.wave_sample_add(&roots, &zeta, &mut b, &mut scratch);
        zeta[j] = 0.0;
        for p in 0..d {
            for q in 0..d {
                c[(p, q)] += b[p] * b[q];
            }
        }
    }
    let e = rel(&c, &mw);
    println!(
        "mesh {:?}: ‖B Bᵀ − M_w‖/‖M_w‖ = {e:.2e}; {} eigenvalues clipped, smallest relative {:.1e}",
        ff.mesh_size(),
        roots.clipped,
        roots.smallest_relative_eigenvalue
    );
    assert!(e < 1e-12, "B Bᵀ vs M_w: {e:e}");
}

#[test]
fn samplers_refuse_normals_and_velocities_of_the_wrong_length_by_name() {
    let params = LubricationParameters::default();
    let (susp, _) = monolayer(16, 0.3, 3);
    let n = susp.len();
    let dense = DenseBrownian::new(&susp, None, Some(&params)).unwrap();
    let err = dense.velocity_of_normals(&vec![0.0; 3 * n - 1]).unwrap_err().to_string();
    assert!(err.contains("Brownian normals"), "{err}");
    let err = dense.far_velocity(&vec![0.0; 6 * n + 1]).unwrap_err().to_string();
    assert!(err.contains("far-field Brownian normals"), "{err}");
    let err = dense.velocity_of(&[0.0; 5], &[]).unwrap_err().to_string();
    assert!(err.contains("far-field Brownian velocity"), "{err}");
    let solver = FastSolver::new(1e-4).unwrap().with_lubrication(params);
    let problem = solver.prepare_fast(&susp).unwrap();
    let fast = FastBrownian::new(&problem, &susp, Some(&params)).unwrap();
    use monolayer_sd::solver::ResistanceOperators;
    let zeta = vec![0.0; problem.wave_normals()];
    let err = fast.far_velocity(&vec![0.0; 6 * n - 6], &zeta).unwrap_err().to_string();
    assert!(err.contains("real-space Brownian normals"), "{err}");
    let err = fast.far_velocity(&vec![0.0; 6 * n], &zeta[1..]).unwrap_err().to_string();
    assert!(err.contains("wave-space Brownian normals"), "{err}");
    let err = fast.velocity_of(&vec![0.0; 3 * n], &[]).unwrap_err().to_string();
    assert!(err.contains("far-field Brownian velocity"), "{err}");
}
