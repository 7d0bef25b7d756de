//! The accelerated solver against the dense reference: full FTS resistance solves with
//! lubrication in a periodic cell, velocities and stresslets within the requested tolerance.

use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lattice::Lattice;
use monolayer_sd::lubrication::LubricationParameters;
use monolayer_sd::seeding::{seed, SeedOptions};
use monolayer_sd::solver::dense::dense_solver_with;
use monolayer_sd::solver::fast::FastSolver;
use monolayer_sd::solver::relative_errors;
use monolayer_sd::solver::HydrodynamicSolver;
use monolayer_sd::system::Domain;
use monolayer_sd::system::{HydrodynamicLevel, Suspension};
use std::time::Instant;

#[test]
fn fast_solve_with_lubrication_matches_dense_sd() {
    let (lat, pos) = seed(&SeedOptions::new(200, 0.4, 11)).unwrap();
    let (b1, b2) = lat.basis();
    // a sheared description of the cell (same lattice), to exercise fractional coordinates
    let lat = Lattice::new(b1, [b2[0] + 2.0 * b1[0], b2[1] + 2.0 * b1[1]]).unwrap();
    let flow = LinearFlow::new([[0.3, 1.0], [-0.2, -0.3]]).unwrap();
    let s = Suspension::new(1.0, 1.0, pos.clone(), vec![], vec![], Domain::Periodic(lat), flow, HydrodynamicLevel::FTS)
        .unwrap();
    let params = LubricationParameters::default();
    let t0 = Instant::now();
    let dense = dense_solver_with(params).solve(&s).unwrap();
    let td = t0.elapsed().as_secs_f64();
    for tol in [1e-3, 1e-5] {
        let t0 = Instant::now();
        let fast = FastSolver::new(tol).unwrap().with_lubrication(params).solve(&s).unwrap();
        let tf = t0.elapsed().as_secs_f64();
        let (eu, es) = relative_errors(&fast, &dense, &s);
        println!("N = 200, c = 0.4, tol {tol:.0e}: velocity error {eu:.2e}, stresslet error {es:.2e} (fast {tf:.2} s, dense {td:.2} s)");
        assert!(eu < tol && es < tol, "tol {tol}: {eu:e} {es:e}");
    }
}

fn sheared(lat: Lattice, pos: Vec<[f64; 2]>) -> Suspension {
    let flow = LinearFlow::new([[0.0, 1.0], [0.0, 0.0]]).unwrap();
    Suspension::new(1.0, 1.0, pos, vec![], vec![], Domain::Periodic(lat), flow, HydrodynamicLevel::FTS).unwrap()
}

/// The force-form preconditioner removes both the lubrication stiffness and the `√N` growth of
/// the monolayer's collective far-field modes: the iteration count must not grow with `N`
/// (the saddle-point MINRES it replaced went 152 → 348 from N = 10³ to 4·10³).
#[test]
fn iterations_do_not_grow_with_n() {
    let mut its = Vec::new();
    for n in [300, 3000] {
        let (lat, pos) = seed(&SeedOptions::new(n, 0.4, 1)).unwrap();
        let (_, rep) = FastSolver::new(1e-4)
            .unwrap()
            .with_lubrication(LubricationParameters::default())
            .solve_with_report(&sheared(lat, pos))
            .unwrap();
        println!("N = {n}: {} iterations, residual {:.1e}", rep.krylov.iterations, rep.krylov.relative_residual);
        its.push(rep.krylov.iterations);
    }
    assert!(its[1] <= its[0] + 2, "iterations {its:?}");
}

/// Area fraction 0.7 with gaps pulled down to 1e-6 a: the iteration count stays bounded with the
/// sparse-Cholesky preconditioner, and far above it without.
#[test]
fn hard_case_iterations_are_bounded() {
    use monolayer_sd::seeding::{squeeze_close_pairs, Rng};
    use monolayer_sd::solver::schur::Preconditioning;
    let (lat, pos) = seed(&SeedOptions::new(400, 0.7, 2)).unwrap();
    let (pos, smallest, below) = squeeze_close_pairs(&lat, pos, &mut Rng::seed_from_u64(5)).unwrap();
    assert!(smallest < 1e-5 && below > 20, "smallest gap {smallest:e}, {below} gaps below 1e-4");
    let s = sheared(lat, pos);
    let mut its = Vec::new();
    for p in [Preconditioning::SparseCholesky, Preconditioning::BlockJacobi] {
        let (_, rep) = FastSolver::new(1e-4)
            .unwrap()
            .with_lubrication(LubricationParameters::default())
            .with_preconditioning(p)
            .solve_with_report(&s)
            .unwrap();
        println!(
            "c = 0.7, smallest gap {smallest:.1e}, {below} gaps < 1e-4: {p:?} {} iterations",
            rep.krylov.iterations
        );
        its.push(rep.krylov.iterations);
    }
    assert!(its[0] <= 40 && 4 * its[0] < its[1], "iterations {its:?}");
}

/// The FT level (no stresslets; the FT mobility is the rigid block of the FTS one) against the
/// dense FT solve with lubrication: pure rotation (FT is exact only without strain) and
/// external forces (zero net, as a periodic cell needs) and torques.
#[test]
fn fast_ft_solve_matches_dense() {
    use monolayer_sd::seeding::Rng;
    let n = 120;
    let (lat, pos) = seed(&SeedOptions::new(n, 0.4, 13)).unwrap();
    let flow = LinearFlow::new([[0.0, 1.0], [-1.0, 0.0]]).unwrap();
    let mut rng = Rng::seed_from_u64(3);
    let mut f: Vec<[f64; 2]> = (0..n).map(|_| [rng.uniform() - 0.5, rng.uniform() - 0.5]).collect();
    let mean = f.iter().fold([0.0, 0.0], |m, v| [m[0] + v[0] / n as f64, m[1] + v[1] / n as f64]);
    f.iter_mut().for_each(|v| *v = [v[0] - mean[0], v[1] - mean[1]]);
    let t: Vec<f64> = (0..n).map(|_| rng.uniform() - 0.5).collect();
    let s = Suspension::new(1.0, 1.0, pos.clone(), f, t, Domain::Periodic(lat), flow, HydrodynamicLevel::FT).unwrap();
    let params = LubricationParameters::default();
    let dense = dense_solver_with(params).solve(&s).unwrap();
    let fast = FastSolver::new(1e-4).unwrap().with_lubrication(params).solve(&s).unwrap();
    let (eu, _) = relative_errors(&fast, &dense, &s);
    println!("FT, N = 120, tol 1e-4: velocity error {eu:.2e}");
    assert!(eu < 1e-4, "{eu:e}");
    assert!(fast.stresslets.iter().all(|t| t.xx == 0.0 && t.xy == 0.0 && t.yy == 0.0 && t.zz == 0.0));
}

/// The same 100 spheres (c = 0.4, seed 13) in a cell sheared by `step` per configuration,
/// `count` configurations `(γ, suspension)` in simple shear; `modify(k, cell, positions)` may
/// move particles of configuration `k`.
fn sheared_trajectory(
    count: usize,
    step: f64,
    mut modify: impl FnMut(usize, &Lattice, Vec<[f64; 2]>) -> Vec<[f64; 2]>,
) -> Vec<(f64, Suspension)> {
    let (lat, pos0) = seed(&SeedOptions::new(100, 0.4, 13)).unwrap();
    let (b1, b2) = lat.basis();
    let flow = LinearFlow::new([[0.0, 1.0], [0.0, 0.0]]).unwrap();
    (0..count)
        .map(|k| {
            let gamma = step * k as f64;
            let l = Lattice::new(b1, [b2[0] + gamma * b2[1], b2[1]]).unwrap();
            let pos = modify(k, &l, pos0.iter().map(|q| [q[0] + gamma * q[1], q[1]]).collect());
            let s = Suspension::new(1.0, 1.0, pos, vec![], vec![], Domain::Periodic(l), flow, HydrodynamicLevel::FTS)
                .unwrap();
            (gamma, s)
        })
        .collect()
}

/// A plan updated along a sheared trajectory (cell and particles moving together, warm starts
/// from the earlier configurations) stays within the tolerance of dense SD, and after a reset
/// the same sequence of configurations gives the same bits (what `--resume` relies on).
#[test]
fn a_plan_along_a_trajectory_matches_dense_and_repeats_bit_for_bit_after_reset() {
    use monolayer_sd::solver::{Solution, SolverPlan};
    let tol = 1e-4;
    let configs = sheared_trajectory(5, 0.004, |_, _, pos| pos);
    let params = LubricationParameters::default();
    let solver = FastSolver::new(tol).unwrap().with_lubrication(params);
    let mut plan = solver.plan();
    let along = |plan: &mut dyn SolverPlan| -> Vec<Solution> {
        configs.iter().map(|(t, s)| plan.update(s, *t).unwrap().solve(s.forces(), s.torques(), true).unwrap()).collect()
    };
    let first = along(plan.as_mut());
    let t = plan.timings();
    assert_eq!((t.updates, t.solves), (5, 5));
    assert_eq!(t.neighbour_list_builds, 1, "the list follows the shear");
    assert_eq!((t.near_list_builds, t.schur_symbolic_builds), (1, 1), "the near field's list and pattern are kept");
    plan.reset();
    let again = along(plan.as_mut());
    assert_eq!(first, again, "after a reset the plan repeats itself bit for bit");
    assert_eq!(plan.timings().neighbour_list_builds, 2);
    assert_eq!((plan.timings().near_list_builds, plan.timings().schur_symbolic_builds), (2, 2));
    let (_, last) = &configs[4];
    let dense = dense_solver_with(params).solve(last).unwrap();
    let (eu, es) = relative_errors(&first[4], &dense, last);
    println!("plan after 4 updates against dense: velocity error {eu:.2e}, stresslet error {es:.2e}");
    assert!(eu < tol && es < tol, "{eu:e} {es:e}");
}

/// Keeping the near field's pair list (within a skin) and the symbolic factorisation of its
/// Schur block (pattern with explicit zeros) changes the answers only in round-off against a
/// plan that rebuilds both for every configuration, including when a pair closes so far that
/// its coupling enters `S` outside the kept pattern (the pattern is then made anew; the move
/// also exceeds half the list's skin, so the list is rebuilt).
#[test]
fn near_field_kept_within_a_skin_changes_the_answers_only_in_round_off() {
    use monolayer_sd::solver::fast::WarmStart;
    use monolayer_sd::solver::Solution;
    let configs = sheared_trajectory(6, 0.003, |k, l, mut pos| {
        if k >= 4 {
            // a pair at a gap of about 0.8 a (far too weak for S, so outside the pattern)
            // closed to 0.01 a by moving its second particle along the line of centres, the
            // first such move that leaves every other gap above 0.05 a
            let gap = |p: &[[f64; 2]], i: usize, j: usize| {
                let d = l.minimum_image([p[j][0] - p[i][0], p[j][1] - p[i][1]]);
                (d, d[0].hypot(d[1]) - 2.0)
            };
            let mut pairs: Vec<(usize, usize, f64)> = (0..pos.len())
                .flat_map(|i| (i + 1..pos.len()).map(move |j| (i, j)))
                .map(|(i, j)| (i, j, gap(&pos, i, j).1))
                .filter(|p| p.2 > 0.6 && p.2 < 1.0)
                .collect();
            pairs.sort_by(|a, b| (a.2 - 0.8).abs().total_cmp(&(b.2 - 0.8).abs()));
            let moved = pairs
                .iter()
                .find_map(|&(i, j, g)| {
                    let (d, _) = gap(&pos, i, j);
                    let s = (g - 0.01) / (g + 2.0);
                    let mut p = pos.clone();
                    p[j] = [p[j][0] - s * d[0], p[j][1] - s * d[1]];
                    (0..p.len()).all(|k| k == j || k == i || gap(&p, j, k).1 > 0.05).then_some(p)
                })
                .expect("a pair that can be closed");
            pos = moved;
        }
        pos
    });
    let params = LubricationParameters::default();
    let run = |near_reuse: bool| -> (Vec<Solution>, monolayer_sd::solver::PlanTimings) {
        let solver = FastSolver::new(1e-6)
            .unwrap()
            .with_lubrication(params)
            .with_warm_start(WarmStart::Cold)
            .with_near_field_reuse(near_reuse);
        let mut plan = solver.plan();
        let sols = configs
            .iter()
            .map(|(t, s)| plan.update(s, *t).unwrap().solve(s.forces(), s.torques(), true).unwrap())
            .collect();
        (sols, plan.timings())
    };
    let (kept, tk) = run(true);
    let (fresh, tf) = run(false);
    println!(
        "kept: {} list builds, {} symbolic factorisations; rebuilt: {} / {}",
        tk.near_list_builds, tk.schur_symbolic_builds, tf.near_list_builds, tf.schur_symbolic_builds
    );
    assert_eq!(tk.near_list_builds, 2, "the list is kept under the shear and rebuilt after the move of 0.79 a");
    assert_eq!(tk.schur_symbolic_builds, 2, "kept under the shear, made anew when the closed pair enters S");
    assert_eq!((tf.near_list_builds, tf.schur_symbolic_builds), (0, 0));
    for (k, ((a, b), (_, s))) in kept.iter().zip(&fresh).zip(&configs).enumerate() {
        let (eu, es) = relative_errors(a, b, s);
        println!("configuration {k}: velocities differ by {eu:.1e}, stresslets by {es:.1e} (relative)");
        assert!(eu < 1e-9 && es < 1e-9, "configuration {k}: {eu:e} {es:e}");
    }
}
