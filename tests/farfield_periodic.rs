//! Quasi-2D Ewald sum of the far-field mobility: ξ-independence, lattice-basis and translation
//! invariance, the large-cell limit, and direct image sums where they converge absolutely.

mod common;

use common::*;
use monolayer_sd::farfield::ewald::EwaldParameters;
use monolayer_sd::farfield::kernel::{free_space_derivatives, pair_block, self_block};
use monolayer_sd::farfield::FarFieldMobility;
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lattice::Lattice;
use monolayer_sd::solver::dense::{DenseSolver, Formulation};
use monolayer_sd::solver::HydrodynamicSolver;
use monolayer_sd::system::Domain;
use std::f64::consts::PI;

fn skewed() -> Lattice {
    Lattice::new([11.0, 0.0], [3.7, 9.5]).unwrap()
}

#[test]
fn ewald_sum_is_independent_of_xi() {
    let l = skewed();
    let pos = positions_in(&l, 6, 7);
    let base = EwaldParameters::for_lattice(&l).xi;
    let reference = FarFieldMobility::periodic(&pos, &l, EwaldParameters::with_xi(base)).into_matrix();
    let scale = max_abs(&reference);
    for f in [0.3, 0.6, 1.7, 3.0] {
        let m = FarFieldMobility::periodic(&pos, &l, EwaldParameters::with_xi(base * f)).into_matrix();
        let d = max_abs_diff(&m, &reference) / scale;
        println!("ξ = {:.3}: max relative difference {d:.2e}", base * f);
        assert!(d < 3e-13, "ξ factor {f}: {d:e}");
    }
}

#[test]
fn ewald_sum_is_invariant_under_basis_change_and_translation() {
    let l = skewed();
    let pos = positions_in(&l, 5, 11);
    let m0 = FarFieldMobility::periodic(&pos, &l, EwaldParameters::for_lattice(&l)).into_matrix();
    let scale = max_abs(&m0);
    // b1' = b1 + 2 b2, b2' = b1 + 3 b2 (unimodular) describes the same lattice
    let (b1, b2) = l.basis();
    let l2 =
        Lattice::new([b1[0] + 2.0 * b2[0], b1[1] + 2.0 * b2[1]], [b1[0] + 3.0 * b2[0], b1[1] + 3.0 * b2[1]]).unwrap();
    assert!(l.same_lattice_as(&l2, 1e-12));
    let m1 = FarFieldMobility::periodic(&pos, &l2, EwaldParameters::for_lattice(&l2)).into_matrix();
    let d = max_abs_diff(&m0, &m1) / scale;
    assert!(d < 1e-10, "basis change: {d:e}");
    // translating every particle, and moving one by a lattice vector
    let mut moved: Vec<[f64; 2]> = pos.iter().map(|p| [p[0] + 3.3, p[1] - 17.1]).collect();
    moved[2] = [moved[2][0] + b1[0] - 2.0 * b2[0], moved[2][1] + b1[1] - 2.0 * b2[1]];
    let m2 = FarFieldMobility::periodic(&moved, &l, EwaldParameters::for_lattice(&l)).into_matrix();
    let d = max_abs_diff(&m0, &m2) / scale;
    assert!(d < 1e-10, "translation: {d:e}");
    println!("basis change and translation: relative differences below 1e-10");
}

#[test]
fn periodic_mobility_is_symmetric_positive_definite() {
    let l = Lattice::new([40.0, 0.0], [6.0, 38.0]).unwrap();
    let pos = positions_in(&l, 50, 3);
    let m = FarFieldMobility::periodic(&pos, &l, EwaldParameters::for_lattice(&l)).into_matrix();
    let ev = m.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
    println!("periodic M∞ (N = 50): eigenvalues in [{:.3e}, {:.3e}]", ev[0], ev[ev.len() - 1]);
    assert!(ev[0] > 0.0);
}

#[test]
fn isolated_sphere_in_a_very_large_cell_has_the_dilute_answer() {
    // image corrections scale like (a/L)³ = 1e-15 for L = 1e5 a
    let (a, mu) = (1.3, 0.8);
    let l = Lattice::new([1.0e5 * a, 0.0], [0.0, 1.0e5 * a]).unwrap();
    for flow in [
        LinearFlow::new([[0.0, 1.0], [0.0, 0.0]]).unwrap(),
        LinearFlow::new([[1.0, 0.0], [0.0, -1.0]]).unwrap(),
        LinearFlow::four_roll(-1.0, 1.0).unwrap(),
        LinearFlow::new([[0.2, 0.9], [-0.5, -0.2]]).unwrap(),
    ] {
        let s = suspension(vec![[10.0, 20.0]], Domain::Periodic(l), flow, a, mu);
        let sol = DenseSolver::new().solve(&s).unwrap();
        let u = flow.velocity_at([10.0, 20.0]);
        let e = flow.strain_rate();
        let k = 20.0 / 3.0 * PI * mu * a.powi(3);
        assert!((sol.velocities[0][0] - u[0]).abs() < 1e-12 && (sol.velocities[0][1] - u[1]).abs() < 1e-12);
        assert!((sol.angular_velocities[0] - flow.angular_velocity()).abs() < 1e-12);
        let st = sol.stresslets[0];
        for (g, w) in [(st.xx, e.xx), (st.xy, e.xy), (st.yy, e.yy), (st.zz, 0.0)] {
            assert!((g - k * w).abs() < 1e-12 * k, "S {g} vs {}", k * w);
        }
    }
}

/// Direct image sum of one coupling block for one sphere per cell: Σ_{n≠0} M(n) over |n| < R.
fn direct_self_images(l: &Lattice, radius: f64) -> [[f64; 6]; 6] {
    let mut out = [[0.0; 6]; 6];
    for n in l.images_within([0.0, 0.0], radius) {
        let r = (n[0] * n[0] + n[1] * n[1]).sqrt();
        if r < 1e-9 {
            continue;
        }
        let b = pair_block(n, &free_space_derivatives(r));
        for q in 0..6 {
            for p in 0..6 {
                out[q][p] += b[q][p];
            }
        }
    }
    out
}

#[test]
fn one_sphere_per_cell_agrees_with_absolutely_convergent_image_sums() {
    // Rotation–torque (1/r³) and strain–stresslet (1/r³) couplings of a sphere with its own
    // images converge absolutely; the tail beyond R falls like 1/R, so extrapolate R → ∞.
    let l = Lattice::new([9.0, 0.0], [2.5, 8.0]).unwrap();
    let ew = FarFieldMobility::periodic(&[[0.0, 0.0]], &l, EwaldParameters::for_lattice(&l)).into_matrix();
    let s1 = direct_self_images(&l, 1500.0);
    let s2 = direct_self_images(&l, 3000.0);
    let sb = self_block();
    for &(q, p) in &[(2usize, 2usize), (2, 3), (2, 4), (2, 5), (3, 3), (3, 4), (4, 4), (5, 5), (3, 5), (4, 5)] {
        let extrap = 2.0 * s2[q][p] - s1[q][p] + sb[q][p];
        let got = ew[(q, p)];
        let err = (got - extrap).abs() / sb[q][q].abs();
        println!("M[{q}][{p}]: Ewald {got:.12e}, image sum {extrap:.12e}, difference/self {err:.1e}");
        assert!(err < 2e-7, "block ({q},{p})");
    }
    // couplings odd in the separation (velocity due to torque or stresslet) cancel between
    // the images n and −n of any lattice
    for &(q, p) in &[(0usize, 3usize), (1, 4), (0, 2), (1, 2)] {
        assert!(ew[(q, p)].abs() < 1e-13, "({q},{p}) = {}", ew[(q, p)]);
    }
}

#[test]
fn periodic_answers_approach_the_unbounded_ones_as_the_cell_grows() {
    // a force-free pair in strain, and a pair driven by equal and opposite forces
    let pos = vec![[0.0, 0.0], [2.6, 1.1]];
    let strain = LinearFlow::new([[1.0, 0.0], [0.0, -1.0]]).unwrap();
    let free = DenseSolver::new().solve(&suspension(pos.clone(), Domain::Unbounded, strain, 1.0, 1.0)).unwrap();
    let forced = |domain: Domain| {
        let s = monolayer_sd::system::Suspension::new(
            1.0,
            1.0,
            pos.clone(),
            vec![[1.0, 0.5], [-1.0, -0.5]],
            vec![0.2, -0.1],
            domain,
            LinearFlow::quiescent(),
            monolayer_sd::system::HydrodynamicLevel::FTS,
        )
        .unwrap();
        DenseSolver::new().solve(&s).unwrap()
    };
    let forced_free = forced(Domain::Unbounded);
    let mut last = (f64::INFINITY, f64::INFINITY);
    for &side in &[25.0, 50.0, 100.0, 200.0] {
        let l = Lattice::square(side).unwrap();
        let p = DenseSolver::new().solve(&suspension(pos.clone(), Domain::Periodic(l), strain, 1.0, 1.0)).unwrap();
        let es = (p.stresslets[1].xx - free.stresslets[1].xx).abs() / free.stresslets[1].xx.abs();
        let f = forced(Domain::Periodic(l));
        let ev = ((f.velocities[1][0] - forced_free.velocities[1][0]).powi(2)
            + (f.velocities[1][1] - forced_free.velocities[1][1]).powi(2))
        .sqrt()
            / (forced_free.velocities[1][0].powi(2) + forced_free.velocities[1][1].powi(2)).sqrt();
        println!("L = {side}: stresslet error {es:.2e}, force-dipole velocity error {ev:.2e}");
        if last.0.is_finite() {
            // the image corrections fall like L⁻³: each doubling of the side divides them by 8
            let (rs, rv) = (last.0 / es, last.1 / ev);
            assert!(
                (7.0..9.0).contains(&rs) && (7.0..9.0).contains(&rv),
                "L = {side}: ratios {rs}, {rv} (L⁻³ gives 8)"
            );
        }
        last = (es, ev);
    }
    // measured 3.9e-6 and 4.1e-6 at L = 200
    assert!(last.0 < 2e-5 && last.1 < 2e-5, "{last:?}");
}

#[test]
fn mobility_and_resistance_formulations_agree_in_a_crowded_cell() {
    // 16 spheres at area fraction 0.2: the explicit inverse (resistance path) and the direct
    // mobility solve must give the same motion and stresslets.
    let l = Lattice::square(16.0).unwrap();
    let pos = positions_in(&l, 16, 5);
    let flow = LinearFlow::new([[0.3, 1.2], [-0.4, -0.3]]).unwrap();
    let s = suspension(pos, Domain::Periodic(l), flow, 1.0, 1.0);
    let a = DenseSolver::new().formulation(Formulation::Mobility).solve(&s).unwrap();
    let b = DenseSolver::new().formulation(Formulation::Resistance).solve(&s).unwrap();
    for i in 0..16 {
        for c in 0..2 {
            assert!((a.velocities[i][c] - b.velocities[i][c]).abs() < 1e-10);
        }
        assert!((a.angular_velocities[i] - b.angular_velocities[i]).abs() < 1e-10);
        assert!((a.stresslets[i].xy - b.stresslets[i].xy).abs() < 1e-9 * a.stresslets[i].xy.abs().max(1.0));
        assert!((a.stresslets[i].zz - b.stresslets[i].zz).abs() < 1e-9);
    }
}

/// The real-space radial functions of the dense Ewald sum come from a Chebyshev table of the
/// wave part on `[2a, r_c]`; against the exact radial quadrature they must agree to 1e-13.
/// Error measure: for each of the 12 functions `ψ_m^real = ψ_m^free − ψ_m^wave` (m = 1..4 of
/// the UF, UC, DC kernels), `|table − quadrature|` divided by the size of the free-space terms
/// at that `r`, `(|(r⁻¹d/dr)^m r| + c |(r⁻¹d/dr)^m r⁻¹|)/8π` (the scale of the subtraction the
/// real-space function is, and the scale on which the quadrature itself is exact), maximised over
/// 2500 off-node points spread over the whole table range and its two ends, for ξ from that of
/// N = 2000 spheres at c = 0.4 (0.048) to a large user choice (3).
#[test]
fn real_space_table_matches_the_exact_quadrature() {
    use monolayer_sd::farfield::ewald::QuasiTwoDEwald;
    for (xi, area) in [(0.048f64, 15_700.0f64), (0.21, 785.0), (0.375, 256.0), (1.0, 36.0), (3.0, 4.0)] {
        let l = Lattice::new([area.sqrt(), 0.0], [0.3 * area.sqrt(), area.sqrt()]).unwrap();
        let e = QuasiTwoDEwald::new(l, EwaldParameters::with_xi(xi));
        let (lo, hi) = e.real_table_range().expect("a table for r_c > 2a");
        assert_eq!(lo, 2.0);
        assert!((hi - e.parameters().real_cutoff).abs() < 1e-12 * hi);
        let n = 2500;
        let mut worst = (0.0f64, 0.0, 0usize);
        for k in 0..=n + 1 {
            let r = match k {
                0 => lo,
                k if k == n + 1 => hi,
                k => lo + (hi - lo) * (k as f64 - 0.63) / n as f64,
            };
            let (t, x) = (e.real_derivatives(r), e.real_derivatives_exact(r));
            let lin = [0.0, 1.0 / r, 1.0 / r.powi(3), 3.0 / r.powi(5), 15.0 / r.powi(7)];
            let inv = [0.0, 1.0 / r.powi(3), 3.0 / r.powi(5), 15.0 / r.powi(7), 105.0 / r.powi(9)];
            for (i, (c, tk, xk)) in
                [(2.0 / 3.0, &t.uf, &x.uf), (8.0 / 15.0, &t.uc, &x.uc), (0.4, &t.dc, &x.dc)].into_iter().enumerate()
            {
                for m in 1..5 {
                    let scale = (lin[m] + c * inv[m]) / (8.0 * PI);
                    let err = (tk[m] - xk[m]).abs() / scale;
                    if err > worst.0 {
                        worst = (err, r, 4 * i + m);
                    }
                }
            }
        }
        println!(
            "ξ = {xi}: table [2, {hi:.2}], worst error {:.2e} at r = {:.3} (function {})",
            worst.0, worst.1, worst.2
        );
        assert!(worst.0 <= 1e-13, "ξ = {xi}: table error {:.3e} at r = {} (function {})", worst.0, worst.1, worst.2);
    }
}
