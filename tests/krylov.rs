//! Krylov solvers (GMRES, MINRES) against dense LU, their breakdown and error handling, and the
//! Fiore–Swan saddle-point solve against the dense resistance reference with a random
//! pair-structured near field. Run with `--nocapture` to see iteration counts.

mod common;

use common::*;
use faer::sparse::{SparseColMat, Triplet};
use faer::Mat;
use monolayer_sd::error::SolveError;
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lattice::Lattice;
use monolayer_sd::sector::{DOF, RIGID_DOF};
use monolayer_sd::solver::dense::{DenseSolver, Formulation};
use monolayer_sd::solver::force_form::{solve_force_form, ForceFormOptions, NearFieldBlocks};
use monolayer_sd::solver::krylov::{
    gmres, gmres_with, minres, FnOperator, FnPreconditioner, IdentityPreconditioner, KrylovOptions, LinearOperator,
    Orthogonalisation, CHUNK, SERIAL_CHUNKS,
};
use monolayer_sd::solver::saddle::{solve_saddle_point, Preconditioning, SaddleMethod, SaddleOptions, SchurSolver};
use monolayer_sd::solver::{HydrodynamicSolver, Solution};
use monolayer_sd::system::Domain;
use monolayer_sd::system::{HydrodynamicLevel, Suspension};
use std::cell::RefCell;

// ---------------------------------------------------------------- small dense systems

fn random_mat(n: usize, rng: &mut Rng) -> Mat<f64> {
    Mat::from_fn(n, n, |_, _| 2.0 * rng.next_f64() - 1.0)
}

fn spd(n: usize, seed: u64) -> Mat<f64> {
    let mut rng = Rng(seed);
    let b = random_mat(n, &mut rng);
    let mut a = b.transpose() * &b;
    for i in 0..n {
        a[(i, i)] += 0.5;
    }
    a
}

fn nonsymmetric(n: usize, seed: u64) -> Mat<f64> {
    let mut rng = Rng(seed);
    let mut a = random_mat(n, &mut rng);
    for i in 0..n {
        a[(i, i)] += 2.0 * (n as f64).sqrt();
    }
    a
}

/// Symmetric indefinite: `Qᵀ diag(±(0.5..2.5)) Q` style via a random symmetric matrix with a
/// signed diagonal shift.
fn symmetric_indefinite(n: usize, seed: u64) -> Mat<f64> {
    let mut rng = Rng(seed);
    let b = random_mat(n, &mut rng);
    let mut a = Mat::from_fn(n, n, |i, j| 0.5 * (b[(i, j)] + b[(j, i)]));
    for i in 0..n {
        a[(i, i)] += if i % 2 == 0 { 1.5 } else { -1.5 } * (n as f64).sqrt();
    }
    a
}

fn random_vec(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = Rng(seed);
    (0..n).map(|_| 2.0 * rng.next_f64() - 1.0).collect()
}

fn lu_solve(a: &Mat<f64>, b: &[f64]) -> Vec<f64> {
    use faer::linalg::solvers::Solve;
    let rhs = Mat::from_fn(b.len(), 1, |i, _| b[i]);
    let x = a.partial_piv_lu().solve(&rhs);
    (0..b.len()).map(|i| x[(i, 0)]).collect()
}

fn opts(tol: f64, max_iterations: usize, restart: usize) -> KrylovOptions {
    KrylovOptions { tol, max_iterations, restart }
}

#[test]
fn gmres_matches_lu_on_spd_and_nonsymmetric_systems() {
    for (name, a) in [("SPD", spd(60, 1)), ("nonsymmetric", nonsymmetric(60, 2))] {
        let b = random_vec(60, 3);
        let xr = lu_solve(&a, &b);
        let mut x = vec![0.0; 60];
        let rep = gmres(&a, &IdentityPreconditioner::new(60), &b, &mut x, &opts(1e-13, 500, 60)).unwrap();
        let e = rel_err(&x, &xr);
        println!(
            "GMRES {name}: {} iterations, true residual {:.2e}, error vs LU {e:.2e}",
            rep.iterations, rep.relative_residual
        );
        assert!(rep.converged && rep.relative_residual <= 1e-13, "{rep:?}");
        assert!(e < 1e-10, "{name}: error {e}");
        assert_eq!(rep.history.len(), rep.iterations + 1 + rep.restarts);
    }
}

#[test]
fn gmres_with_jacobi_preconditioner_and_closure_operator() {
    let a = nonsymmetric(50, 4);
    let b = random_vec(50, 5);
    let xr = lu_solve(&a, &b);
    let op = FnOperator::new(50, |x: &[f64], y: &mut [f64]| a.apply(x, y));
    let diag: Vec<f64> = (0..50).map(|i| a[(i, i)]).collect();
    let pre = FnPreconditioner::new(50, |r: &[f64], z: &mut [f64]| {
        z.iter_mut().zip(r).zip(&diag).for_each(|((z, r), d)| *z = r / d)
    });
    let mut x = vec![0.0; 50];
    let rep = gmres(&op, &pre, &b, &mut x, &opts(1e-13, 500, 30)).unwrap();
    println!("GMRES Jacobi-preconditioned: {} iterations", rep.iterations);
    assert!(rep.converged);
    assert!(rel_err(&x, &xr) < 1e-10);
}

#[test]
fn minres_matches_lu_on_spd_and_symmetric_indefinite_systems() {
    for (name, a) in [("SPD", spd(60, 6)), ("indefinite", symmetric_indefinite(60, 7))] {
        let b = random_vec(60, 8);
        let xr = lu_solve(&a, &b);
        let mut x = vec![0.0; 60];
        let rep = minres(&a, &IdentityPreconditioner::new(60), &b, &mut x, &opts(1e-13, 2000, 1)).unwrap();
        let e = rel_err(&x, &xr);
        println!(
            "MINRES {name}: {} iterations ({} restarts), true residual {:.2e}, error vs LU {e:.2e}",
            rep.iterations, rep.restarts, rep.relative_residual
        );
        assert!(rep.converged && rep.relative_residual <= 1e-13, "{rep:?}");
        assert!(e < 1e-10, "{name}: error {e}");
        // recursively updated residual tracks the true one
        let last = *rep.history.last().unwrap();
        assert!((last - rep.relative_residual).abs() < 1e-12, "{last} vs {}", rep.relative_residual);
    }
}

#[test]
fn minres_with_spd_preconditioner_on_indefinite_system() {
    let a = symmetric_indefinite(60, 9);
    let b = random_vec(60, 10);
    let xr = lu_solve(&a, &b);
    let diag: Vec<f64> = (0..60).map(|i| a[(i, i)].abs()).collect();
    let pre = FnPreconditioner::new(60, |r: &[f64], z: &mut [f64]| {
        z.iter_mut().zip(r).zip(&diag).for_each(|((z, r), d)| *z = r / d)
    });
    let mut x = vec![0.0; 60];
    let rep = minres(&a, &pre, &b, &mut x, &opts(1e-13, 2000, 1)).unwrap();
    let mut x0 = vec![0.0; 60];
    let rep0 = minres(&a, &IdentityPreconditioner::new(60), &b, &mut x0, &opts(1e-13, 2000, 1)).unwrap();
    println!("MINRES |diag| preconditioned: {} iterations (unpreconditioned {})", rep.iterations, rep0.iterations);
    assert!(rep.converged);
    assert!(rel_err(&x, &xr) < 1e-10);
    // an indefinite "preconditioner" is refused with a named error
    let bad = FnPreconditioner::new(60, |r: &[f64], z: &mut [f64]| z.iter_mut().zip(r).for_each(|(z, r)| *z = -r));
    let err = minres(&a, &bad, &b, &mut vec![0.0; 60], &opts(1e-13, 100, 1)).unwrap_err();
    assert!(err.to_string().contains("MINRES preconditioner"), "{err}");
}

#[test]
fn gmres_restarts_and_finite_termination() {
    let n = 80;
    let a = nonsymmetric(n, 11);
    let b = random_vec(n, 12);
    let xr = lu_solve(&a, &b);
    let mut full_x = vec![0.0; n];
    let full = gmres(&a, &IdentityPreconditioner::new(n), &b, &mut full_x, &opts(1e-12, 1000, n)).unwrap();
    assert!(full.iterations <= n && full.restarts == 0, "{full:?}");
    for m in [1usize, 5, 20] {
        let mut x = vec![0.0; n];
        let rep = gmres(&a, &IdentityPreconditioner::new(n), &b, &mut x, &opts(1e-12, 20000, m)).unwrap();
        println!(
            "GMRES({m}): {} iterations, {} restarts (full GMRES: {})",
            rep.iterations, rep.restarts, full.iterations
        );
        assert!(rep.converged, "GMRES({m}) {rep:?}");
        assert!(rep.restarts > 0 && rep.iterations >= full.iterations, "GMRES({m}) {rep:?}");
        assert!(rel_err(&x, &xr) < 1e-10);
    }
    // restarting from a good initial guess takes fewer iterations
    let mut x = xr.iter().map(|v| v * (1.0 + 1e-6)).collect::<Vec<_>>();
    let warm = gmres(&a, &IdentityPreconditioner::new(n), &b, &mut x, &opts(1e-12, 1000, 20)).unwrap();
    assert!(warm.converged && warm.iterations < full.iterations);
    // not converging within the limit is reported, not an error
    let mut x = vec![0.0; n];
    let short = gmres(&a, &IdentityPreconditioner::new(n), &b, &mut x, &opts(1e-14, 3, 2)).unwrap();
    assert!(!short.converged && short.iterations == 3 && short.relative_residual.is_finite());
}

#[test]
fn zero_rhs_happy_breakdown_and_bad_input() {
    let a = spd(10, 13);
    let id = IdentityPreconditioner::new(10);
    for solver in [gmres, minres] {
        let mut x = vec![1.0; 10];
        let rep = solver(&a, &id, &[0.0; 10], &mut x, &KrylovOptions::default()).unwrap();
        assert!(rep.converged && rep.iterations == 0 && rep.relative_residual == 0.0);
        assert!(x.iter().all(|v| *v == 0.0));
        // happy breakdown: A = 3 I, and a diagonal with 3 distinct eigenvalues
        let eye = Mat::<f64>::from_fn(10, 10, |i, j| if i == j { 3.0 } else { 0.0 });
        let b = random_vec(10, 14);
        let mut x = vec![0.0; 10];
        let rep = solver(&eye, &id, &b, &mut x, &KrylovOptions::default()).unwrap();
        assert!(rep.converged && rep.iterations == 1, "{rep:?}");
        assert!(x.iter().zip(&b).all(|(x, b)| (x - b / 3.0).abs() < 1e-15));
        let d3 = Mat::<f64>::from_fn(10, 10, |i, j| if i == j { [1.0, -2.0, 5.0][i % 3] } else { 0.0 });
        let mut x = vec![0.0; 10];
        let rep = solver(&d3, &id, &b, &mut x, &KrylovOptions::default()).unwrap();
        assert!(rep.converged && rep.iterations <= 3 && x.iter().all(|v| v.is_finite()), "{rep:?}");
        // non-finite input is named
        let mut bad = b.clone();
        bad[4] = f64::NAN;
        let err = solver(&a, &id, &bad, &mut [0.0; 10], &KrylovOptions::default()).unwrap_err();
        assert!(err.to_string().contains("right-hand side b[4]"), "{err}");
        let mut x0 = vec![0.0; 10];
        x0[2] = f64::INFINITY;
        let err = solver(&a, &id, &b, &mut x0, &KrylovOptions::default()).unwrap_err();
        assert!(err.to_string().contains("initial guess x[2]"), "{err}");
        // an operator producing NaN is reported, not propagated
        let nan_op = FnOperator::new(10, |x: &[f64], y: &mut [f64]| {
            y.copy_from_slice(x);
            y[0] = f64::NAN;
        });
        let err = solver(&nan_op, &id, &b, &mut [0.0; 10], &KrylovOptions::default()).unwrap_err();
        assert!(matches!(err, SolveError::NonFinite(_)), "{err}");
        // wrong sizes
        assert!(solver(&a, &id, &b[..9], &mut [0.0; 10], &KrylovOptions::default()).is_err());
    }
}

// ---------------------------------------------------------------- saddle point vs dense

/// A random symmetric positive semi-definite near field with pair structure:
/// `R_nf = Σ_pairs Cᵀ C`, `C = B_ij [I, −I]` on the unknowns of particles `i, j` with centres
/// closer than `cutoff` radii, `B_ij` a random `d × d` block of size `scale`.
fn random_near_field(pos: &[[f64; 2]], cutoff: f64, scale: f64, d: usize, seed: u64) -> (Mat<f64>, usize) {
    let n = pos.len();
    let mut rng = Rng(seed);
    let mut r = Mat::<f64>::zeros(d * n, d * n);
    let mut pairs = 0;
    for i in 0..n {
        for j in i + 1..n {
            let dx = [pos[i][0] - pos[j][0], pos[i][1] - pos[j][1]];
            if (dx[0] * dx[0] + dx[1] * dx[1]).sqrt() > cutoff {
                continue;
            }
            pairs += 1;
            let b = Mat::from_fn(d, d, |_, _| scale * (2.0 * rng.next_f64() - 1.0));
            let btb = b.transpose() * &b;
            for p in 0..d {
                for q in 0..d {
                    let v = btb[(p, q)];
                    r[(d * i + p, d * i + q)] += v;
                    r[(d * j + p, d * j + q)] += v;
                    r[(d * i + p, d * j + q)] -= v;
                    r[(d * j + p, d * i + q)] -= v;
                }
            }
        }
    }
    (r, pairs)
}

fn to_sparse(m: &Mat<f64>) -> SparseColMat<usize, f64> {
    let mut t = Vec::new();
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            if m[(i, j)] != 0.0 {
                t.push(Triplet::new(i, j, m[(i, j)]));
            }
        }
    }
    SparseColMat::try_new_from_triplets(m.nrows(), m.ncols(), &t).unwrap()
}

struct Scene {
    s: Suspension,
    forces: Vec<f64>,
    einf: [f64; 3],
}

fn scene(n: usize, periodic: bool, level: HydrodynamicLevel, seed: u64) -> Scene {
    let (a, mu) = (1.3, 0.7);
    let box_side = 4.5 * (n as f64).sqrt();
    let pos: Vec<[f64; 2]> =
        random_positions(n, box_side, 0.05, periodic, seed).iter().map(|p| [a * p[0], a * p[1]]).collect();
    let mut rng = Rng(seed + 100);
    let mut f: Vec<[f64; 2]> = (0..n).map(|_| [rng.next_f64() - 0.5, rng.next_f64() - 0.5]).collect();
    if periodic {
        let mean = f.iter().fold([0.0, 0.0], |m, v| [m[0] + v[0] / n as f64, m[1] + v[1] / n as f64]);
        f.iter_mut().for_each(|v| *v = [v[0] - mean[0], v[1] - mean[1]]);
    }
    let t: Vec<f64> = (0..n).map(|_| rng.next_f64() - 0.5).collect();
    let (domain, flow) = match (periodic, level) {
        (true, _) => {
            (Domain::Periodic(Lattice::square(a * box_side).unwrap()), LinearFlow::new([[0.3, 1.0], [-0.2, -0.3]]))
        }
        (false, HydrodynamicLevel::FTS) => (Domain::Unbounded, LinearFlow::new([[0.3, 1.0], [-0.2, -0.3]])),
        (false, HydrodynamicLevel::FT) => (Domain::Unbounded, LinearFlow::four_roll(-1.0, 0.8)),
    };
    let s = Suspension::new(a, mu, pos, f.clone(), t.clone(), domain, flow.unwrap(), level).unwrap();
    let forces =
        (0..n).flat_map(|p| [f[p][0] / (mu * a * a), f[p][1] / (mu * a * a), t[p] / (mu * a * a * a)]).collect();
    let einf = if level == HydrodynamicLevel::FTS { s.flow().strain_rate().components() } else { [0.0; 3] };
    Scene { s, forces, einf }
}

/// Reduced `v` and `s` (on the fluid) from a physical [`Solution`].
fn reduced(sol: &Solution, s: &Suspension) -> (Vec<f64>, Vec<f64>) {
    let (a, mu) = (s.radius(), s.viscosity());
    let mut v = Vec::new();
    let mut st = Vec::new();
    for p in 0..s.len() {
        let u = s.flow().velocity_at(s.positions()[p]);
        v.push((sol.velocities[p][0] - u[0]) / a);
        v.push((sol.velocities[p][1] - u[1]) / a);
        v.push(sol.angular_velocities[p] - s.flow().angular_velocity());
        st.extend(sol.stresslets[p].components().iter().map(|c| -c / (mu * a * a * a)));
    }
    (v, st)
}

fn max_rel(x: &[f64], y: &[f64]) -> f64 {
    let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    x.iter().zip(y).fold(0.0f64, |m, (a, b)| m.max((a - b).abs())) / scale
}

fn rigid_sub(m: &Mat<f64>) -> Mat<f64> {
    let n = m.nrows() / DOF;
    let idx = |i: usize| DOF * (i / RIGID_DOF) + i % RIGID_DOF;
    Mat::from_fn(RIGID_DOF * n, RIGID_DOF * n, |i, j| m[(idx(i), idx(j))])
}

/// The dense reference of a scene with a random pair-structured near field (`6N`, scale
/// `nf_scale`): the full `M∞` (`6N`), `R_nf`, its pair count, and the dense solution's reduced
/// velocities and stresslets (with `R_nf` if `with_near_field`, else the mobility solve).
struct DenseReference {
    m_full: Mat<f64>,
    r_full: Mat<f64>,
    pairs: usize,
    v_ref: Vec<f64>,
    s_ref: Vec<f64>,
}

fn dense_reference(sc: &Scene, with_near_field: bool, nf_scale: f64) -> DenseReference {
    let m_full = DenseSolver::new().far_field_matrix(&sc.s);
    let (r_full, pairs) = random_near_field(
        &sc.s.positions().iter().map(|p| [p[0] / sc.s.radius(), p[1] / sc.s.radius()]).collect::<Vec<_>>(),
        5.0,
        nf_scale,
        DOF,
        77,
    );
    let dense = if with_near_field {
        let r = r_full.clone();
        DenseSolver::new().with_near_field(Box::new(move |_s: &Suspension| Ok(r.clone())))
    } else {
        DenseSolver::new().formulation(Formulation::Mobility)
    };
    let (v_ref, s_ref) = reduced(&dense.solve(&sc.s).unwrap(), &sc.s);
    DenseReference { m_full, r_full, pairs, v_ref, s_ref }
}

fn check_against_dense(name: &str, sc: &Scene, with_near_field: bool, nf_scale: f64, restart: usize) -> Vec<usize> {
    let n = sc.s.len();
    let DenseReference { m_full, r_full, pairs, v_ref, s_ref } = dense_reference(sc, with_near_field, nf_scale);
    let fts = sc.s.level() == HydrodynamicLevel::FTS;
    let (m, r) = if fts { (m_full, r_full) } else { (rigid_sub(&m_full), rigid_sub(&r_full)) };
    let r_sparse = to_sparse(&r);
    let rnf = if with_near_field { Some(&r_sparse) } else { None };
    // M∞ only as a closure operator, as the fast mesh operator will be
    let m_op = FnOperator::new(m.nrows(), |x: &[f64], y: &mut [f64]| m.apply(x, y));
    println!(
        "{name}: N = {n}, {} near-field pairs, saddle dimension {}",
        if with_near_field { pairs } else { 0 },
        m.nrows() + 3 * n
    );
    // iteration counts to a common tolerance 1e-10 (printed; the unpreconditioned MINRES may
    // not get there within the limit), then accuracy of the preconditioned solves at 1e-13
    let mut its = Vec::new();
    for method in [SaddleMethod::Minres, SaddleMethod::Gmres] {
        for pre in [Preconditioning::None, Preconditioning::BlockJacobi, Preconditioning::SparseCholesky] {
            let run = |tol: f64, max_iterations: usize| {
                let options = SaddleOptions {
                    method,
                    preconditioning: pre,
                    krylov: KrylovOptions { tol, max_iterations, restart },
                    ..SaddleOptions::default()
                };
                solve_saddle_point(&m_op, rnf, &sc.forces, sc.einf, &options).unwrap()
            };
            let count = run(1e-10, 4000);
            let k = &count.report.krylov;
            let accurate = if pre == Preconditioning::None { None } else { Some(run(1e-13, 20000)) };
            let (ev, es) = match &accurate {
                Some(out) => {
                    assert!(out.report.krylov.converged, "{name} {method:?} {pre:?} did not converge");
                    let ev = max_rel(&out.velocities, &v_ref);
                    let es = if fts { max_rel(&out.stresslets_on_fluid, &s_ref) } else { 0.0 };
                    (ev, es)
                }
                None => (0.0, 0.0),
            };
            let schur = match &count.report.schur {
                SchurSolver::Identity => "identity".to_string(),
                SchurSolver::SparseCholesky { nnz } => format!("sparse Cholesky (nnz S = {nnz})"),
                SchurSolver::BlockJacobi { fallback_reason } => format!("block Jacobi {fallback_reason:?}"),
            };
            let accuracy = if accurate.is_some() {
                format!("error vs dense at tol 1e-13: velocities {ev:.1e}, stresslets {es:.1e}")
            } else {
                String::new()
            };
            println!(
                "  {method:?}({restart}) / {pre:?} [{schur}]: {:>5} iterations to 1e-10{} ({} restarts, residual {:.1e}) {accuracy}",
                k.iterations,
                if k.converged { "" } else { " NOT CONVERGED" },
                k.restarts,
                k.relative_residual,
            );
            if accurate.is_some() {
                assert!(k.converged, "{name} {method:?} {pre:?} did not reach 1e-10");
                assert!(ev < 1e-10, "{name} {method:?} {pre:?}: velocity error {ev}");
                assert!(es < 1e-10, "{name} {method:?} {pre:?}: stresslet error {es}");
            }
            if pre == Preconditioning::SparseCholesky {
                assert!(matches!(count.report.schur, SchurSolver::SparseCholesky { .. }));
            }
            if !fts {
                assert!(count.stresslets_on_fluid.is_empty());
            }
            its.push(k.iterations);
        }
    }
    // with a stiff near field the preconditioner must pay off (none vs sparse Cholesky)
    if with_near_field {
        assert!(its[2] < its[0] && its[5] < its[3], "{name}: iterations {its:?}");
    }
    its
}

#[test]
fn saddle_point_matches_dense_resistance_unbounded() {
    check_against_dense("unbounded FTS", &scene(14, false, HydrodynamicLevel::FTS, 21), true, 3.0, 200);
}

#[test]
fn saddle_point_matches_dense_resistance_periodic() {
    check_against_dense("periodic FTS", &scene(10, true, HydrodynamicLevel::FTS, 22), true, 3.0, 200);
}

#[test]
fn saddle_point_without_near_field_is_the_mobility_solve() {
    check_against_dense("unbounded FTS, R_nf = 0", &scene(12, false, HydrodynamicLevel::FTS, 23), false, 0.0, 200);
    check_against_dense("periodic FTS, R_nf = 0", &scene(8, true, HydrodynamicLevel::FTS, 24), false, 0.0, 200);
}

#[test]
fn saddle_point_at_ft_level() {
    check_against_dense("unbounded FT", &scene(12, false, HydrodynamicLevel::FT, 25), true, 3.0, 200);
}

/// A larger scene with a stiff near field (pair blocks up to ~10³, as lubrication near
/// contact) and a realistic restart length: the preconditioner must cut the iterations.
#[test]
fn saddle_point_preconditioner_pays_off_with_a_stiff_near_field() {
    let its =
        check_against_dense("unbounded FTS, stiff", &scene(60, false, HydrodynamicLevel::FTS, 26), true, 12.0, 50);
    assert!(2 * its[2] < its[0] && 2 * its[5] < its[3], "iterations {its:?}");
    let its = check_against_dense("periodic FTS, stiff", &scene(40, true, HydrodynamicLevel::FTS, 27), true, 12.0, 50);
    assert!(2 * its[2] < its[0] && 2 * its[5] < its[3], "iterations {its:?}");
}

#[test]
fn saddle_point_rejects_bad_input() {
    let m = Mat::<f64>::from_fn(12, 12, |i, j| if i == j { 0.05 } else { 0.0 });
    let o = SaddleOptions::default();
    // wrong force length
    assert!(solve_saddle_point(&m, None, &[0.0; 5], [0.0; 3], &o).is_err());
    // non-finite force named
    let mut f = vec![0.0; 6];
    f[4] = f64::NAN;
    let err = solve_saddle_point(&m, None, &f, [0.0; 3], &o).unwrap_err();
    assert!(err.to_string().contains("forces[4]"), "{err}");
    // asymmetric R_nf
    let r = SparseColMat::try_new_from_triplets(12, 12, &[Triplet::new(0usize, 1usize, 1.0)]).unwrap();
    let err = solve_saddle_point(&m, Some(&r), &[0.0; 6], [0.0; 3], &o).unwrap_err();
    assert!(err.to_string().contains("not symmetric"), "{err}");
    // strain with an FT-sized mobility
    let m3 = Mat::<f64>::from_fn(6, 6, |i, j| if i == j { 0.05 } else { 0.0 });
    assert!(solve_saddle_point(&m3, None, &[0.0; 6], [1.0, 0.0, 0.0], &o).is_err());
    // zero load and no strain: zero motion, no NaN
    let out = solve_saddle_point(&m, None, &[0.0; 6], [0.0; 3], &o).unwrap();
    assert!(out.velocities.iter().chain(&out.stresslets_on_fluid).all(|v| *v == 0.0));
}

/// A near field whose rigid Schur block is not positive definite (unphysical, to exercise the
/// fallback): sparse Cholesky fails, block Jacobi is used and reported, and the solve still
/// converges.
#[test]
fn saddle_point_falls_back_to_block_jacobi() {
    let sc = scene(6, false, HydrodynamicLevel::FTS, 28);
    let m = DenseSolver::new().far_field_matrix(&sc.s);
    let t: Vec<Triplet<usize, usize, f64>> = (0..3).map(|q| Triplet::new(q, q, -40.0)).collect();
    let r = SparseColMat::try_new_from_triplets(6 * DOF, 6 * DOF, &t).unwrap();
    let options = SaddleOptions { method: SaddleMethod::Gmres, ..SaddleOptions::default() };
    let out = solve_saddle_point(&m, Some(&r), &sc.forces, sc.einf, &options).unwrap();
    println!("fallback: {:?}, {} iterations", out.report.schur, out.report.krylov.iterations);
    assert!(matches!(out.report.schur, SchurSolver::BlockJacobi { fallback_reason: Some(_) }));
    assert!(out.report.krylov.converged && out.report.krylov.relative_residual <= 1e-10);
}

// ---------------------------------------------------------------- force form vs dense

/// A dense `6N × 6N` near field seen through its 6×6 blocks.
struct DenseNearField(Mat<f64>);

impl NearFieldBlocks for DenseNearField {
    fn particles(&self) -> usize {
        self.0.nrows() / DOF
    }
    fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        self.0.apply(x, y)
    }
    fn visit_row(&self, i: usize, f: &mut dyn FnMut(usize, &[[f64; DOF]; DOF])) {
        for j in 0..self.particles() {
            let mut b = [[0.0; DOF]; DOF];
            for q in 0..DOF {
                for r in 0..DOF {
                    b[q][r] = self.0[(DOF * i + q, DOF * j + r)];
                }
            }
            if b.iter().flatten().any(|v| *v != 0.0) {
                f(j, &b);
            }
        }
    }
}

/// The force-form GMRES (Sierou & Brady) with each preconditioner against the dense
/// reference at tolerance 1e-13 (preconditioned runs); returns the iteration counts to 1e-10 for
/// `[none, block Jacobi, sparse Cholesky]`.
fn check_force_form(name: &str, sc: &Scene, with_near_field: bool, nf_scale: f64, accuracy: f64) -> Vec<usize> {
    let n = sc.s.len();
    let DenseReference { m_full, r_full, pairs, v_ref, s_ref } = dense_reference(sc, with_near_field, nf_scale);
    let fts = sc.s.level() == HydrodynamicLevel::FTS;
    let m = if fts { m_full } else { rigid_sub(&m_full) };
    let near = DenseNearField(r_full);
    let nf: Option<&dyn NearFieldBlocks> = if with_near_field { Some(&near) } else { None };
    let m_op = FnOperator::new(m.nrows(), |x: &[f64], y: &mut [f64]| m.apply(x, y));
    let mut its = Vec::new();
    for pre in [Preconditioning::None, Preconditioning::BlockJacobi, Preconditioning::SparseCholesky] {
        let run = |tol: f64| {
            let options = ForceFormOptions {
                krylov: KrylovOptions { tol, max_iterations: 20000, restart: 100 },
                preconditioning: pre,
                ..ForceFormOptions::default()
            };
            solve_force_form(&m_op, nf, &sc.forces, sc.einf, None, &options).unwrap()
        };
        let count = run(1e-10);
        its.push(count.krylov.iterations);
        if pre == Preconditioning::None {
            // the baseline only: unpreconditioned, a stiff near field leaves it at round-off
            // far above 1e-13
            println!(
                "{name}: {pre:?}: {} iterations to 1e-10 (converged: {})",
                count.krylov.iterations, count.krylov.converged
            );
            continue;
        }
        let out = run(1e-13);
        assert!(count.krylov.converged && out.krylov.converged, "{name} {pre:?} did not converge");
        let ev = max_rel(&out.velocities, &v_ref);
        let es = if fts { max_rel(&out.stresslets_on_fluid, &s_ref) } else { 0.0 };
        println!(
            "{name}: N = {n}, {} pairs, {pre:?}: {} iterations to 1e-10; at 1e-13 error velocities {ev:.1e}, stresslets {es:.1e}",
            if with_near_field { pairs } else { 0 },
            count.krylov.iterations
        );
        assert!(ev < accuracy && es < accuracy, "{name} {pre:?}: errors {ev:e} {es:e}");
        if !fts {
            assert!(out.stresslets_on_fluid.is_empty());
        }
    }
    its
}

#[test]
fn force_form_matches_dense_resistance() {
    check_force_form("unbounded FTS", &scene(14, false, HydrodynamicLevel::FTS, 21), true, 3.0, 1e-10);
    check_force_form("periodic FTS", &scene(10, true, HydrodynamicLevel::FTS, 22), true, 3.0, 1e-10);
    check_force_form("unbounded FTS, R_nf = 0", &scene(12, false, HydrodynamicLevel::FTS, 23), false, 0.0, 1e-10);
    check_force_form("periodic FTS, R_nf = 0", &scene(8, true, HydrodynamicLevel::FTS, 24), false, 0.0, 1e-10);
    check_force_form("unbounded FT", &scene(12, false, HydrodynamicLevel::FT, 25), true, 3.0, 1e-10);
}

/// With a stiff near field (pair blocks up to ~10⁴, i.e. 10²–10³ times the self resistance, as
/// lubrication near contact) the sparse Cholesky preconditioner must keep the iterations few,
/// and far below none. The stiffness makes the condition number of `R` about 10⁴–10⁵, so a
/// residual of 1e-13 bounds the error only to about 1e-8 (measured: 8e-10 with block Jacobi).
#[test]
fn force_form_preconditioner_pays_off_with_a_stiff_near_field() {
    for (name, sc) in [
        ("unbounded FTS, stiff", scene(60, false, HydrodynamicLevel::FTS, 26)),
        ("periodic FTS, stiff", scene(40, true, HydrodynamicLevel::FTS, 27)),
    ] {
        let its = check_force_form(name, &sc, true, 40.0, 1e-8);
        assert!(its[2] <= 40 && 20 * its[2] < its[0], "{name}: iterations {its:?}");
    }
}

#[test]
fn force_form_rejects_bad_input() {
    let m = Mat::<f64>::from_fn(12, 12, |i, j| if i == j { 0.05 } else { 0.0 });
    let o = ForceFormOptions::default();
    assert!(solve_force_form(&m, None, &[0.0; 5], [0.0; 3], None, &o).is_err());
    let mut f = vec![0.0; 6];
    f[4] = f64::NAN;
    let err = solve_force_form(&m, None, &f, [0.0; 3], None, &o).unwrap_err();
    assert!(err.to_string().contains("forces[4]"), "{err}");
    let m3 = Mat::<f64>::from_fn(6, 6, |i, j| if i == j { 0.05 } else { 0.0 });
    assert!(solve_force_form(&m3, None, &[0.0; 6], [1.0, 0.0, 0.0], None, &o).is_err());
    let bad = ForceFormOptions { schur_coupling: f64::NAN, ..ForceFormOptions::default() };
    let err = solve_force_form(&m, None, &[0.0; 6], [0.0; 3], None, &bad).unwrap_err();
    assert!(err.to_string().contains("schur_coupling"), "{err}");
    let err = solve_force_form(&m, None, &[0.0; 6], [0.0; 3], Some(&[0.0; 3]), &o).unwrap_err();
    assert!(err.to_string().contains("initial guess"), "{err}");
    let out = solve_force_form(&m, None, &[0.0; 6], [0.0; 3], None, &o).unwrap();
    assert!(out.velocities.iter().chain(&out.stresslets_on_fluid).all(|v| *v == 0.0));
}

/// A warm start at the solution needs no iteration.
#[test]
fn force_form_warm_start_from_the_solution() {
    let sc = scene(10, true, HydrodynamicLevel::FTS, 29);
    let m = DenseSolver::new().far_field_matrix(&sc.s);
    let o = ForceFormOptions {
        krylov: KrylovOptions { tol: 1e-10, ..ForceFormOptions::default().krylov },
        ..Default::default()
    };
    let cold = solve_force_form(&m, None, &sc.forces, sc.einf, None, &o).unwrap();
    let warm = solve_force_form(&m, None, &sc.forces, sc.einf, Some(&cold.far_field_forces), &o).unwrap();
    println!("cold {} iterations, warm {}", cold.krylov.iterations, warm.krylov.iterations);
    assert!(
        cold.krylov.iterations > 3 && warm.krylov.iterations == 0,
        "{} {}",
        cold.krylov.iterations,
        warm.krylov.iterations
    );
}

// ---------------------------------------------------------------- GMRES without extra applies

/// `‖b − A x‖ / ‖b‖` computed directly.
fn true_residual(a: &dyn LinearOperator, b: &[f64], x: &[f64]) -> f64 {
    let mut ax = vec![0.0; b.len()];
    a.apply(x, &mut ax);
    let r: f64 = ax.iter().zip(b).map(|(ax, b)| (b - ax) * (b - ax)).sum::<f64>().sqrt();
    r / b.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// GMRES forms each cycle's residual from the Arnoldi relation, never applying `A` at the end:
/// the residual it reports (and stops on) must be `b − A x` computed directly, to round-off, with
/// and without restarts, preconditioning and a warm start, for both orthogonalisations.
#[test]
fn gmres_reported_residual_is_the_true_residual() {
    let n = 80;
    let a = nonsymmetric(n, 31);
    let b = random_vec(n, 32);
    let diag: Vec<f64> = (0..n).map(|i| a[(i, i)]).collect();
    let jacobi = FnPreconditioner::new(n, |r: &[f64], z: &mut [f64]| {
        z.iter_mut().zip(r).zip(&diag).for_each(|((z, r), d)| *z = r / d)
    });
    let id = IdentityPreconditioner::new(n);
    for orth in [Orthogonalisation::ClassicalTwice, Orthogonalisation::Modified] {
        for (name, p) in [("identity", &id as &dyn monolayer_sd::solver::krylov::Preconditioner), ("Jacobi", &jacobi)] {
            for (restart, tol, warm) in [(80, 1e-8, false), (5, 1e-8, false), (3, 1e-11, true), (1, 1e-6, false)] {
                let mut x = if warm { random_vec(n, 33) } else { vec![0.0; n] };
                let rep = gmres_with(&a, p, &b, &mut x, &opts(tol, 20000, restart), orth).unwrap();
                let t = true_residual(&a, &b, &x);
                println!(
                    "{orth:?} {name} GMRES({restart}) to {tol:e}: {} iterations, {} restarts, reported {:.3e}, \
                     true {t:.3e}",
                    rep.iterations, rep.restarts, rep.relative_residual
                );
                assert!(rep.converged, "{rep:?}");
                assert!(
                    (rep.relative_residual - t).abs() <= 1e-13 + 1e-6 * t,
                    "reported {:e} true {t:e}",
                    rep.relative_residual
                );
                assert!(t <= tol * (1.0 + 1e-6), "true residual {t:e} above the tolerance {tol:e}");
            }
        }
    }
}

/// An operator that keeps its outputs and follows `A x` of GMRES's iterate by linearity through
/// [`LinearOperator::iterate_moved`] (as the force form follows `M∞ λ`).
struct Following<'a> {
    a: &'a Mat<f64>,
    base: RefCell<Option<Vec<f64>>>,
    products: RefCell<Vec<Vec<f64>>>,
}

impl LinearOperator for Following<'_> {
    fn dim(&self) -> usize {
        self.a.nrows()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.a.apply(x, y);
        let mut base = self.base.borrow_mut();
        if base.is_none() {
            *base = Some(y.to_vec());
        } else {
            self.products.borrow_mut().push(y.to_vec());
        }
    }
    fn iterate_moved(&self, c: &[f64]) {
        let mut products = self.products.borrow_mut();
        assert_eq!(products.len(), c.len(), "one coefficient per application of the cycle");
        let mut base = self.base.borrow_mut();
        let base = base.as_mut().expect("the initial guess was applied first");
        for (cj, pj) in c.iter().zip(products.iter()) {
            base.iter_mut().zip(pj).for_each(|(b, p)| *b += cj * p);
        }
        products.clear();
    }
}

#[test]
fn gmres_tells_the_operator_how_the_iterate_moved() {
    let n = 70;
    let a = nonsymmetric(n, 34);
    let b = random_vec(n, 35);
    let diag: Vec<f64> = (0..n).map(|i| a[(i, i)]).collect();
    let jacobi = FnPreconditioner::new(n, |r: &[f64], z: &mut [f64]| {
        z.iter_mut().zip(r).zip(&diag).for_each(|((z, r), d)| *z = r / d)
    });
    for restart in [70, 4] {
        let op = Following { a: &a, base: RefCell::new(None), products: RefCell::new(Vec::new()) };
        let mut x = random_vec(n, 36);
        let rep = gmres(&op, &jacobi, &b, &mut x, &opts(1e-10, 20000, restart)).unwrap();
        assert!(rep.converged && (restart == 70 || rep.restarts > 0), "{rep:?}");
        let followed = op.base.borrow().clone().unwrap();
        let mut ax = vec![0.0; n];
        a.apply(&x, &mut ax);
        let e = rel_err(&followed, &ax);
        println!(
            "GMRES({restart}): {} iterations, {} restarts: followed A x within {e:.1e}",
            rep.iterations, rep.restarts
        );
        assert!(op.products.borrow().is_empty());
        assert!(e < 1e-13, "followed A x off by {e:e}");
    }
}

/// The vector work runs over fixed chunks summed in order: the same bits with 1, 2 and 3
/// threads (vectors of a few chunks, worked through on one thread, and of more than
/// [`SERIAL_CHUNKS`], split into tasks; a sparse non-symmetric operator, restarts).
#[test]
fn gmres_gives_the_same_bits_with_any_number_of_threads() {
    // below SERIAL_CHUNKS chunks (one task) and above it (split into tasks)
    for n in [3 * CHUNK + 17, 2 * SERIAL_CHUNKS * CHUNK + 3 * CHUNK + 17] {
        let op = FnOperator::new(n, move |x: &[f64], y: &mut [f64]| {
            for i in 0..n {
                let l = if i > 0 { x[i - 1] } else { 0.0 };
                let r = if i + 1 < n { x[i + 1] } else { 0.0 };
                y[i] = (3.0 + (i % 7) as f64 * 0.1) * x[i] - 1.2 * l - 0.7 * r;
            }
        });
        let b = random_vec(n, 37);
        let solve = |threads: usize, orth: Orthogonalisation| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut x = vec![0.0; n];
                let rep =
                    gmres_with(&op, &IdentityPreconditioner::new(n), &b, &mut x, &opts(1e-10, 2000, 8), orth).unwrap();
                (x, rep)
            })
        };
        for orth in [Orthogonalisation::ClassicalTwice, Orthogonalisation::Modified] {
            let (x1, r1) = solve(1, orth);
            assert!(r1.converged && r1.restarts > 0, "{r1:?}");
            for threads in [2, 3] {
                let (x, r) = solve(threads, orth);
                assert_eq!(r, r1, "{orth:?}, n = {n}: report with {threads} threads");
                assert!(
                    x.iter().zip(&x1).all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{orth:?}, n = {n}: x with {threads} threads"
                );
            }
            println!(
                "{orth:?}, n = {n}: {} iterations, {} restarts, same bits with 1, 2, 3 threads",
                r1.iterations, r1.restarts
            );
        }
    }
}

/// Classical Gram–Schmidt twice and modified Gram–Schmidt take the same iterations and agree to
/// round-off.
#[test]
fn classical_twice_and_modified_gram_schmidt_agree() {
    for (n, restart, seed) in [(60, 60, 38), (80, 7, 39)] {
        let a = nonsymmetric(n, seed);
        let b = random_vec(n, seed + 100);
        let id = IdentityPreconditioner::new(n);
        let mut xc = vec![0.0; n];
        let mut xm = vec![0.0; n];
        let rc =
            gmres_with(&a, &id, &b, &mut xc, &opts(1e-12, 20000, restart), Orthogonalisation::ClassicalTwice).unwrap();
        let rm = gmres_with(&a, &id, &b, &mut xm, &opts(1e-12, 20000, restart), Orthogonalisation::Modified).unwrap();
        let e = rel_err(&xc, &xm);
        println!(
            "n {n} GMRES({restart}): CGS2 {} / MGS {} iterations, solutions within {e:.1e}",
            rc.iterations, rm.iterations
        );
        assert_eq!((rc.iterations, rc.restarts), (rm.iterations, rm.restarts));
        assert!(e < 1e-11, "{e:e}");
    }
}

/// The force form follows `(M∞ λ)_r` through GMRES instead of applying `M∞` at the end: without
/// a near field the velocities are exactly that, so they must equal `M∞ λ` of the returned `λ`
/// computed directly, to round-off (cold and warm starts, with restarts).
#[test]
fn force_form_velocities_are_the_far_field_of_the_returned_forces() {
    let sc = scene(10, true, HydrodynamicLevel::FTS, 40);
    let m = DenseSolver::new().far_field_matrix(&sc.s);
    let n = sc.s.len();
    let cold_o = ForceFormOptions::default();
    let cold = solve_force_form(&m, None, &sc.forces, sc.einf, None, &cold_o).unwrap();
    let guess: Vec<f64> =
        cold.far_field_forces.iter().enumerate().map(|(i, v)| v * (1.0 + 0.3 * ((i % 5) as f64 - 2.0))).collect();
    for (name, o, initial) in [
        ("cold GMRES(50)", cold_o, None),
        ("cold GMRES(3)", ForceFormOptions { krylov: KrylovOptions { restart: 3, ..cold_o.krylov }, ..cold_o }, None),
        (
            "warm GMRES(4)",
            ForceFormOptions { krylov: KrylovOptions { restart: 4, ..cold_o.krylov }, ..cold_o },
            Some(guess.as_slice()),
        ),
    ] {
        let out = solve_force_form(&m, None, &sc.forces, sc.einf, initial, &o).unwrap();
        assert!(out.krylov.converged);
        let mut eps = vec![0.0; DOF * n];
        m.apply(&out.far_field_forces, &mut eps);
        let v: Vec<f64> = (0..n).flat_map(|p| eps[DOF * p..DOF * p + RIGID_DOF].to_vec()).collect();
        let e = rel_err(&out.velocities, &v);
        println!(
            "{name}: {} iterations, {} restarts: velocities within {e:.1e} of M∞ λ",
            out.krylov.iterations, out.krylov.restarts
        );
        assert!(e < 1e-13, "{name}: {e:e}");
    }
}
