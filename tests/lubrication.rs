//! Near-field lubrication (theory.md §5; Durlofsky, Brady & Bossis 1987): the exact pair
//! resistance R2B in the reduced even sector (symmetry, positive definiteness, far-field limit),
//! dense SD with lubrication = R2B for two spheres, Batchelor & Green's near-contact relative
//! motion, positive definiteness of R = M∞⁻¹ + R_nf for dense monolayers, the pair search, and
//! the overlap error.

mod common;

use common::*;
use faer::linalg::solvers::DenseSolveCore;
use faer::{Mat, Side};
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lattice::Lattice;
use monolayer_sd::lubrication::pair::{
    cutoff_truncation_error, exact_pair_resistance, exact_pair_resistance_with, far_field_pair_resistance,
    frame_table_bytes, near_field_pair, near_field_pair_exact, single_sphere_resistance_diagonal, PairMatrix, PAIR_DOF,
};
use monolayer_sd::lubrication::{
    near_pairs, overlapping_pairs, LubricationMatrix, LubricationParameters, NearPairList, OverlapPolicy,
    DEFAULT_CUTOFF, DEFAULT_MIN_GAP,
};
use monolayer_sd::sector::DOF;
use monolayer_sd::solver::dense::{dense_solver_with, dense_solver_with_lubrication, near_field_provider};
use monolayer_sd::solver::force_form::RigidNearField;
use monolayer_sd::solver::schur::{
    CholeskyOptions, FactorLayout, NearFieldSchur, SchurBlocks, SchurCache, SchurSolver,
};
use monolayer_sd::solver::HydrodynamicSolver;
use monolayer_sd::system::Domain;
use monolayer_sd::system::{HydrodynamicLevel, Suspension};
use monolayer_sd::twobody::{resistance_scalars, resistance_scalars_exact, ResistanceScalars};
use std::f64::consts::PI;

fn to_mat(p: &PairMatrix) -> Mat<f64> {
    Mat::from_fn(PAIR_DOF, PAIR_DOF, |i, j| p[i][j])
}

fn eigenvalues(m: &Mat<f64>) -> Vec<f64> {
    m.self_adjoint_eigenvalues(Side::Lower).expect("eigenvalues converge")
}

/// Scales a 6N×6N (or 12×12) matrix by the isolated-sphere diagonal: D^{-1/2} R D^{-1/2}.
fn scaled(m: &Mat<f64>) -> Mat<f64> {
    let d = single_sphere_resistance_diagonal();
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)] / (d[i % DOF] * d[j % DOF]).sqrt())
}

fn angles() -> [f64; 6] {
    [0.0, 0.3, PI / 4.0, 1.1, 2.5, -0.7]
}

fn gaps() -> [f64; 8] {
    [1e-4, 1e-3, 1e-2, 0.05, 0.2, 0.5, 1.0, 2.0]
}

fn dir(theta: f64, r: f64) -> [f64; 2] {
    [r * theta.cos(), r * theta.sin()]
}

// ---------------------------------------------------------------------------------------------
// 1. The pair resistance R2B
// ---------------------------------------------------------------------------------------------

/// `n` random centres in the cell of `l`, all at least `dist` apart (minimum image), by
/// rejection with the test generator seeded `seed`.
fn random_in_cell(l: &Lattice, n: usize, dist: f64, seed: u64) -> Vec<[f64; 2]> {
    let (b1, b2) = l.basis();
    let mut rng = Rng(seed);
    let mut pos: Vec<[f64; 2]> = Vec::new();
    while pos.len() < n {
        let s = [rng.next_f64(), rng.next_f64()];
        let p = [s[0] * b1[0] + s[1] * b2[0], s[0] * b1[1] + s[1] * b2[1]];
        if pos.iter().all(|q| {
            let d = l.minimum_image([p[0] - q[0], p[1] - q[1]]);
            (d[0] * d[0] + d[1] * d[1]).sqrt() > dist
        }) {
            pos.push(p);
        }
    }
    pos
}

#[test]
fn pair_resistance_is_symmetric_and_positive_definite() {
    let mut worst_asym = 0.0f64;
    for &theta in &angles() {
        for &xi in gaps().iter().chain(&[1e-6, 5.0, 20.0]) {
            let r = exact_pair_resistance(dir(theta, 2.0 + xi), DEFAULT_MIN_GAP);
            let m = to_mat(&r);
            let asym = max_abs_diff(&m, &m.transpose().to_owned()) / max_abs(&m);
            worst_asym = worst_asym.max(asym);
            let ev = eigenvalues(&m);
            assert!(ev[0] > 0.0, "R2B not positive definite at θ = {theta}, ξ = {xi}: λ_min = {}", ev[0]);
        }
    }
    println!("R2B relative asymmetry (all angles, gaps): {worst_asym:.2e}");
    assert!(worst_asym < 1e-14);
}

#[test]
fn pair_resistance_tends_to_isolated_spheres_and_to_the_inverse_far_field_mobility() {
    // isolated limit: the 12×12 tends to diag(6π, 6π, 8π, 20π/3 ×3) twice
    let r = to_mat(&exact_pair_resistance([400.0, 0.0], DEFAULT_MIN_GAP));
    let d = single_sphere_resistance_diagonal();
    let iso = Mat::from_fn(PAIR_DOF, PAIR_DOF, |i, j| if i == j { d[i % DOF] } else { 0.0 });
    let e_iso = max_abs_diff(&r, &iso) / (6.0 * PI);
    println!("R2B at s = 400 vs two isolated spheres: {e_iso:.2e} (relative to 6π)");
    assert!(e_iso < 1e-2);
    // far-field limit: R2B − (M2∞)⁻¹ decays with s (the far field is exact to its own order);
    // scaled by the isolated diagonal, measured at several orientations.
    println!("   s     max|D^-1/2 (R2B − R2B∞) D^-1/2|   local slope");
    let ss = [3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0, 32.0];
    let mut errs = Vec::new();
    for &s in &ss {
        let mut worst = 0.0f64;
        for &theta in &angles() {
            let x = dir(theta, s);
            let diff =
                scaled(&(to_mat(&exact_pair_resistance(x, DEFAULT_MIN_GAP)) - to_mat(&far_field_pair_resistance(x))));
            worst = worst.max(max_abs(&diff));
        }
        errs.push(worst);
    }
    for k in 0..ss.len() {
        let slope = if k > 0 { (errs[k] / errs[k - 1]).ln() / (ss[k] / ss[k - 1]).ln() } else { f64::NAN };
        println!("{:6.1}   {:12.4e}                  {:6.2}", ss[k], errs[k], slope);
    }
    // the difference falls monotonically, asymptotically like s⁻⁶ (measured): the FTS far field
    // reproduces the exact two-sphere resistance through O(s⁻⁵). (A parity error in any coupling
    // shows up as s⁻² or s⁻³ here: this is how the Y^H parity was caught.)
    for k in 1..ss.len() {
        assert!(errs[k] < errs[k - 1], "R2B − R2B∞ does not fall between s = {} and {}", ss[k - 1], ss[k]);
    }
    let tail = (errs[ss.len() - 1] / errs[ss.len() - 3]).ln() / (ss[ss.len() - 1] / ss[ss.len() - 3]).ln();
    assert!(tail < -5.9, "far-field agreement decays only like s^{tail:.2}");
}

#[test]
fn pair_blocks_follow_the_twobody_scalars_on_the_line_of_centres() {
    // pair along x: direct read-out of a few entries against the scalar functions and prefactors
    let s = 2.3;
    let sc = resistance_scalars(s);
    let r = exact_pair_resistance([s, 0.0], DEFAULT_MIN_GAP);
    let r2 = std::f64::consts::FRAC_1_SQRT_2;
    let r6 = 1.0 / 6f64.sqrt();
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12 * b.abs().max(1.0);
    // F_x per U_x (axial), F_y per U_y (transverse)
    assert!(close(r[0][0], 6.0 * PI * sc.xa11) && close(r[0][6], 6.0 * PI * sc.xa12));
    assert!(close(r[1][1], 6.0 * PI * sc.ya11) && close(r[1][7], 6.0 * PI * sc.ya12));
    // T_z per U_y: B_zy = 4π Y^B ε_zyx d_x = −4π Y^B (d = x̂)
    assert!(close(r[2][1], -4.0 * PI * sc.yb11) && close(r[2][7], -4.0 * PI * sc.yb12));
    // sphere 2's own block: Y^B_22 = −Y^B_11
    assert!(close(r[8][7], 4.0 * PI * sc.yb11) && close(r[8][1], 4.0 * PI * sc.yb12));
    // T_z per Ω_z
    assert!(close(r[2][2], 8.0 * PI * sc.yc11) && close(r[2][8], 8.0 * PI * sc.yc12));
    // s1 = Y1:S per U_x: G_xxx − G_yyx over √2 = 4π X^G (2/3 + 1/3)/√2
    assert!(close(r[3][0], 4.0 * PI * sc.xg11 * r2) && close(r[3][6], 4.0 * PI * sc.xg12 * r2));
    // s3 per U_x: (2G_zzx − G_xxx − G_yyx)/√6 = 4π X^G (−2/3 − 2/3 + 1/3)/√6 = −4π X^G/√6
    assert!(close(r[5][0], -4.0 * PI * sc.xg11 * r6));
    // s2 = √2 S_xy per U_y: G_xyy + G_yxy = 2 Y^G·4π → √2·4π Y^G... (Y2 = (xy+yx)/√2)
    assert!(close(r[4][1], 2.0 * r2 * 4.0 * PI * sc.yg11));
    // s2 per Ω_z: (H_xyz + H_yxz)/√2 with H_xyz = 8π Y^H (ε_xzl d_l d_y + ε_yzl d_l d_x) = 8π Y^H ε_yzx
    assert!(close(r[4][2], 2.0 * r2 * 8.0 * PI * sc.yh11));
    // s2 per e2: for d = x̂, Y2 ∝ d t + t d is the azimuthal-order-1 (Y^M) mode: Y2:M:Y2 = (20/3)π Y^M
    assert!(close(r[4][4], 20.0 / 3.0 * PI * sc.ym11) && close(r[4][10], 20.0 / 3.0 * PI * sc.ym12));
    // (yy − zz)/√2 = −(Y1 + √3 Y3)/2 is the order-2 (Z^M) mode for d = x̂
    let w = [-0.5, 0.0, -0.5 * 3f64.sqrt()];
    let mut zz = 0.0;
    for p in 0..3 {
        for q in 0..3 {
            zz += w[p] * r[3 + p][3 + q] * w[q];
        }
    }
    assert!(close(zz, 20.0 / 3.0 * PI * sc.zm11), "{zz} vs {}", 20.0 / 3.0 * PI * sc.zm11);
    // tilde couplings are transposes
    for i in 0..PAIR_DOF {
        for j in 0..PAIR_DOF {
            assert!((r[i][j] - r[j][i]).abs() <= 1e-14 * r[i][j].abs().max(1.0), "R2B[{i}][{j}] ≠ R2B[{j}][{i}]");
        }
    }
}

/// The largest entry error of the fast pair matrix against the direct one, both scaled by the
/// isolated-sphere diagonal: (relative to the largest scaled entry of the direct `R_nf`,
/// relative to the larger of that and the isolated-sphere resistance, i.e. to the size of the
/// parts `R2B` and `R2B∞` whose difference it is).
fn fast_pair_error(x: [f64; 2], min_gap: f64) -> (f64, f64) {
    let d = single_sphere_resistance_diagonal();
    let (f, e) = (near_field_pair(x, min_gap), near_field_pair_exact(x, min_gap));
    let (mut err, mut big) = (0.0f64, 0.0f64);
    for i in 0..PAIR_DOF {
        for j in 0..PAIR_DOF {
            let s = (d[i % DOF] * d[j % DOF]).sqrt();
            err = err.max((f[i][j] - e[i][j]).abs() / s);
            big = big.max(e[i][j].abs() / s);
        }
    }
    (err / big, err / big.max(1.0))
}

#[test]
fn fast_pair_route_matches_the_direct_one() {
    // random orientations, gaps 1e-8 … 8 (log-uniform), overlaps, several minimum gaps; the fast
    // route (pair frame: R2B by a linear map of the scalars, R2B∞ from its Chebyshev table, one
    // rotation) against the direct tensor forms + 12×12 inversion. R_nf = R2B − R2B∞ is a
    // difference of O(1) scaled matrices that falls like r⁻⁶ (2e-3 at r = 4), so beyond the
    // default cutoff its relative error is bounded by round-off of the O(1) parts (~1e-15
    // absolute): the relative bound is asserted inside r < 4, the one relative to the parts
    // everywhere.
    let mut rng = Rng(11);
    println!("table memory: {} bytes", frame_table_bytes());
    for &min_gap in &[DEFAULT_MIN_GAP, 1e-8, 1e-3] {
        let (mut rel_in, mut abs_all, mut at) = (0.0f64, 0.0f64, 0.0);
        let mut check = |x: [f64; 2]| {
            let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
            let (rel, abs) = fast_pair_error(x, min_gap);
            if r < DEFAULT_CUTOFF && rel > rel_in {
                rel_in = rel;
                at = r;
            }
            abs_all = abs_all.max(abs);
        };
        for k in 0..4000 {
            let theta = 2.0 * PI * rng.next_f64();
            let r = if k % 10 == 0 {
                2.0 - 0.3 * rng.next_f64() // overlapping: held at 2 + min_gap
            } else {
                2.0 + (1e-8f64.ln() + rng.next_f64() * (8.0f64.ln() - 1e-8f64.ln())).exp()
            };
            check(dir(theta, r));
        }
        // beyond the table (direct far part) and at its ends
        for &r in &[2.0, 2.0 + 1e-12, 3.999, 10.0, 10.5, 12.0] {
            check(dir(0.37, r));
        }
        println!(
            "min_gap {min_gap:.0e}: fast vs direct, max entry error relative to the pair's largest entry (r < 4) \
             {rel_in:.2e} (at r = {at:.6}); relative to the parts (all r) {abs_all:.2e}"
        );
        assert!(
            rel_in < 1e-10 && abs_all < 1e-13,
            "fast pair route off: {rel_in:.2e} relative, {abs_all:.2e} absolute"
        );
    }
}

#[test]
fn tabulated_pair_has_the_error_of_the_two_body_table() {
    // Truth: R2B from the untabulated twin-multipole scalars (`resistance_scalars_exact`, the
    // tensor forms of `exact_pair_resistance_with`) minus R2B∞ by the 12×12 inversion. Against
    // it, the fast route (the two-body table with the scalars → pair-frame map folded into its
    // nodes, R2B∞ from its Chebyshev table, one rotation) and the direct route with the tabulated
    // scalars (`near_field_pair_exact`: interpolated scalars, then the tensor forms). Both carry
    // the Hermite table's error; folding the map into the nodes must not add to it beyond
    // round-off. Errors in scaled units, relative to the pair's largest scaled entry of R2B.
    let d = single_sphere_resistance_diagonal();
    let err = |a: &PairMatrix, b: &PairMatrix, scale: f64| {
        let mut e = 0.0f64;
        for i in 0..PAIR_DOF {
            for j in 0..PAIR_DOF {
                e = e.max((a[i][j] - b[i][j]).abs() / (d[i % DOF] * d[j % DOF]).sqrt());
            }
        }
        e / scale
    };
    let mut rng = Rng(23);
    let (mut worst_fast, mut worst_direct, mut worst_gap, mut at) = (0.0f64, 0.0f64, 0.0f64, 0.0);
    for k in 0..300 {
        let theta = 2.0 * PI * rng.next_f64();
        // gaps log-uniform over the table, 1e-6 … 8 (r = 10), and a few held below it
        let xi = if k % 30 == 0 { 1e-7 } else { (1e-6f64.ln() + rng.next_f64() * (8.0f64.ln() - 1e-6f64.ln())).exp() };
        let x = dir(theta, 2.0 + xi);
        let r = 2.0 + xi;
        let r2b = exact_pair_resistance_with(x, &resistance_scalars_exact(r.max(2.0 + DEFAULT_MIN_GAP)));
        let far = far_field_pair_resistance(x);
        let mut truth = r2b;
        let mut scale = 0.0f64;
        for i in 0..PAIR_DOF {
            for j in 0..PAIR_DOF {
                truth[i][j] -= far[i][j];
                scale = scale.max(r2b[i][j].abs() / (d[i % DOF] * d[j % DOF]).sqrt());
            }
        }
        let fast = err(&near_field_pair(x, DEFAULT_MIN_GAP), &truth, scale);
        let direct = err(&near_field_pair_exact(x, DEFAULT_MIN_GAP), &truth, scale);
        if fast > worst_fast {
            (worst_fast, at) = (fast, r);
        }
        worst_direct = worst_direct.max(direct);
        worst_gap = worst_gap.max(fast - direct);
    }
    println!(
        "against the untabulated pair, largest entry error relative to the largest of R2B: fast route \
         {worst_fast:.2e} (at r = {at:.6}), tabulated scalars + tensor forms {worst_direct:.2e}; fast − direct at \
         most {worst_gap:.1e}"
    );
    assert!(worst_fast < 1e-8, "the fast pair is off the untabulated one by {worst_fast:.2e}");
    assert!(worst_gap < 1e-14, "the fast pair adds {worst_gap:.1e} to the table's error");
}

/// Largest difference between two near-field matrices of the same pattern, block by block, in
/// scaled units relative to the larger of the block's largest scaled entry and 1.
fn block_difference(a: &LubricationMatrix, b: &LubricationMatrix) -> f64 {
    assert_eq!(a.particles(), b.particles());
    assert_eq!(a.pair_count(), b.pair_count());
    assert_eq!(a.block_count(), b.block_count());
    let d = single_sphere_resistance_diagonal();
    let mut worst = 0.0f64;
    for i in 0..a.particles() {
        for ((ja, ba), (jb, bb)) in a.row(i).zip(b.row(i)) {
            assert_eq!(ja, jb, "block pattern differs in row {i}");
            let (mut err, mut big) = (0.0f64, 0.0f64);
            for q in 0..DOF {
                for r in 0..DOF {
                    let s = (d[q] * d[r]).sqrt();
                    err = err.max((ba[q][r] - bb[q][r]).abs() / s);
                    big = big.max(bb[q][r].abs() / s);
                }
            }
            worst = worst.max(err / big.max(1.0));
        }
    }
    worst
}

#[test]
fn fast_matrix_matches_the_direct_construction() {
    let params = LubricationParameters::default();
    let check = |pos: &[[f64; 2]], domain: &Domain, params: &LubricationParameters, what: &str| {
        let fast = LubricationMatrix::new(pos, domain, params).unwrap();
        let direct = LubricationMatrix::new_direct(pos, domain, params).unwrap();
        let e = block_difference(&fast, &direct);
        println!("{what}: {} pairs, {} blocks, max block difference {e:.2e}", fast.pair_count(), fast.block_count());
        assert!(e < 1e-13, "{what}: fast and direct R_nf differ by {e:.2e}");
    };
    // dense periodic monolayer with near-touching pairs (wide cell: one image per pair)
    let (pos, lattice) = jittered_hex(12, 12, 0.6, 0.1, 6, 1e-7, true, 5);
    check(&pos, &Domain::Periodic(lattice), &params, "periodic 12×12, φ = 0.6");
    // the same, free space, other minimum gaps
    check(
        &pos,
        &Domain::Unbounded,
        &LubricationParameters::new(5.0, 1e-3).unwrap(),
        "free space, cutoff 5, min_gap 1e-3",
    );
    check(&pos, &Domain::Unbounded, &LubricationParameters::new(4.0, 1e-8).unwrap(), "free space, min_gap 1e-8");
    // small cells: several images of one pair, spheres near their own images
    for (l, n) in
        [(Lattice::new([5.5, 0.0], [1.7, 5.0]).unwrap(), 3usize), (Lattice::new([3.6, 0.0], [0.0, 3.9]).unwrap(), 1)]
    {
        let pos = random_in_cell(&l, n, 2.05, 9);
        check(&pos, &Domain::Periodic(l), &params, &format!("small cell, N = {n}"));
    }
    // overlaps held at the minimum gap
    let (mut pos, lattice) = jittered_hex(8, 8, 0.5, 0.1, 0, 0.0, true, 8);
    let d = lattice.minimum_image([pos[1][0] - pos[0][0], pos[1][1] - pos[0][1]]);
    pos[1] = [
        pos[0][0] + 0.95 * d[0] * 2.0 / (d[0] * d[0] + d[1] * d[1]).sqrt(),
        pos[0][1] + 0.95 * d[1] * 2.0 / (d[0] * d[0] + d[1] * d[1]).sqrt(),
    ];
    let held = params.with_overlap(OverlapPolicy::HoldAtMinGap);
    assert_eq!(overlapping_pairs(&pos, &Domain::Periodic(lattice), 1.0).len(), 1);
    check(&pos, &Domain::Periodic(lattice), &held, "periodic with an overlap held at min_gap");
}

// ---------------------------------------------------------------------------------------------
// 2. Dense SD with lubrication = R2B for two spheres
// ---------------------------------------------------------------------------------------------

fn pair_suspension(
    x: [f64; 2],
    a: f64,
    mu: f64,
    flow: LinearFlow,
    forces: Vec<[f64; 2]>,
    torques: Vec<f64>,
) -> Suspension {
    let c = [0.37 * a, -1.3 * a];
    let p1 = [c[0] - 0.5 * a * x[0], c[1] - 0.5 * a * x[1]];
    let p2 = [c[0] + 0.5 * a * x[0], c[1] + 0.5 * a * x[1]];
    Suspension::new(a, mu, vec![p1, p2], forces, torques, Domain::Unbounded, flow, HydrodynamicLevel::FTS).unwrap()
}

/// Motions from R2B directly (reduced): R_UU v = f + R_UE e∞, S_fluid = R_SU v − R_SE e∞.
fn motions_from(r: &Mat<f64>, f: &[f64; 6], einf: [f64; 3]) -> (Vec<f64>, Vec<f64>) {
    let rig = [0usize, 1, 2, 6, 7, 8];
    let st = [3usize, 4, 5, 9, 10, 11];
    let ruu = Mat::from_fn(6, 6, |i, j| r[(rig[i], rig[j])]);
    let rhs = Mat::from_fn(6, 1, |i, _| f[i] + (0..6).map(|k| r[(rig[i], st[k])] * einf[k % 3]).sum::<f64>());
    use faer::linalg::solvers::Solve;
    let v = ruu.partial_piv_lu().solve(&rhs);
    let s: Vec<f64> = (0..6)
        .map(|i| {
            (0..6).map(|k| r[(st[i], rig[k])] * v[(k, 0)]).sum::<f64>()
                - (0..6).map(|k| r[(st[i], st[k])] * einf[k % 3]).sum::<f64>()
        })
        .collect();
    ((0..6).map(|i| v[(i, 0)]).collect(), s)
}

/// For two spheres inside the cutoff `M∞⁻¹ + R_nf = M∞⁻¹ + R2B − R2B∞` and `R2B∞` is the
/// inverse of the same pair far-field mobility the dense `M∞` is built from, so the sum is `R2B`
/// by construction: this checks the assembly (blocks, indices, units `a`, `μ`, the inversion and
/// the dense solve), not the physics of `R2B` itself (tested above against the tensor forms and
/// the far-field limit).
#[test]
fn dense_sd_with_lubrication_reproduces_the_exact_two_sphere_resistance() {
    let (a, mu) = (0.8, 1.3);
    let flow = LinearFlow::new([[0.3, 1.2], [-0.4, -0.3]]).unwrap();
    // cutoff 5a so that the widest pair (ξ = 2, r = 4a) is inside it
    let provider = near_field_provider(LubricationParameters::new(5.0, DEFAULT_MIN_GAP).unwrap());
    let solver = dense_solver_with_lubrication(5.0, DEFAULT_MIN_GAP).unwrap();
    let mut worst_r = 0.0f64;
    let mut worst_motion = 0.0f64;
    for &theta in &angles() {
        for &xi in &gaps() {
            let x = dir(theta, 2.0 + xi);
            let forces = vec![[0.7, -0.2], [-0.1, 0.4]];
            let torques = vec![0.3, -0.5];
            let s = pair_suspension(x, a, mu, flow, forces.clone(), torques.clone());
            // the resistance matrix the dense solver forms: M∞⁻¹ + R_nf
            let minf = solver.far_field_matrix(&s);
            let r = minf.partial_piv_lu().inverse() + provider(&s).unwrap();
            let r2b = to_mat(&exact_pair_resistance(x, DEFAULT_MIN_GAP));
            let err = max_abs_diff(&r, &r2b) / max_abs(&r2b);
            worst_r = worst_r.max(err);
            assert!(err < 4e-11, "θ = {theta}, ξ = {xi}: |M∞⁻¹ + R_nf − R2B|/|R2B| = {err:e}");
            // motions of the pair (loaded and in a linear flow) from the dense solver vs from R2B
            let sol = solver.solve(&s).unwrap();
            let f = [
                forces[0][0] / (mu * a * a),
                forces[0][1] / (mu * a * a),
                torques[0] / (mu * a.powi(3)),
                forces[1][0] / (mu * a * a),
                forces[1][1] / (mu * a * a),
                torques[1] / (mu * a.powi(3)),
            ];
            let (v, st) = motions_from(&r2b, &f, flow.strain_rate().components());
            let mut scale = 0.0f64;
            let mut diff = 0.0f64;
            for p in 0..2 {
                let uinf = flow.velocity_at(s.positions()[p]);
                let got = [
                    (sol.velocities[p][0] - uinf[0]) / a,
                    (sol.velocities[p][1] - uinf[1]) / a,
                    sol.angular_velocities[p] - flow.angular_velocity(),
                ];
                for q in 0..3 {
                    scale = scale.max(v[3 * p + q].abs());
                    diff = diff.max((got[q] - v[3 * p + q]).abs());
                }
                // reported stresslet is the one exerted on the particle: −s in physical units
                let c = sol.stresslets[p].components();
                for q in 0..3 {
                    let want = -st[3 * p + q] * mu * a.powi(3);
                    diff = diff.max((c[q] - want).abs() / (mu * a.powi(3)));
                    scale = scale.max(want.abs() / (mu * a.powi(3)));
                }
            }
            worst_motion = worst_motion.max(diff / scale);
            assert!(diff < 1e-11 * scale, "θ = {theta}, ξ = {xi}: motions differ by {:e} (relative)", diff / scale);
        }
    }
    println!("two spheres, 6 angles × 8 gaps 1e-4..2: max |M∞⁻¹ + R_nf − R2B|/max|R2B| = {worst_r:.2e}");
    println!("                                  max relative difference of motions/stresslets = {worst_motion:.2e}");
}

// ---------------------------------------------------------------------------------------------
// 3. Batchelor & Green (1972): relative motion of two force-free spheres in a pure strain
// ---------------------------------------------------------------------------------------------
//
// Two torque- and force-free spheres in u∞ = E·x move apart with relative velocity
// V = E·r − [A r̂ r̂ + B (I − r̂ r̂)]·E·r (Batchelor & Green 1972, JFM 56, 375; Kim & Karrila 1991
// ch. 11), i.e. V = (1 − A) E·r when E·r̂ ∥ r̂ (pair on the extension axis) and V = (1 − B) E·r
// when E·r̂ ⟂ r̂ (pair at 45°). Force balance along r̂ with the resistance tensors (Jeffrey &
// Onishi 1984, Jeffrey 1992; s = r/a, sphere 2 moving by +w r̂ and sphere 1 by −w r̂ relative to
// the flow) gives
//
//   A = (4/(3s)) (X^G_11 − X^G_12)/(X^A_11 − X^A_12),
//
// and with X^A_11 − X^A_12 = 1/(2ξ) + (9/20) ln(1/ξ) + C_A, X^G_11 − X^G_12 = 3/(4ξ) +
// (27/40) ln(1/ξ) + C_G (C_A = 0.99542 + 0.35015, C_G = −0.46921 − 0.19551, theory.md §5 table),
// the logarithms cancel at first order and
//
//   1 − A = [1/2 + 2 C_A − (4/3) C_G] ξ + O(ξ² ln² ξ) = 4.0774 ξ,
//
// Batchelor & Green's "1 − A ≈ 4.077 ξ". B involves only the Y functions, which are logarithmic
// near contact (g2 ln(1/ξ) + C), so B is a ratio of functions of L = ln(1/ξ) and approaches its
// contact value only like 1/L: B(2) = 0.406 (Batchelor & Green 1972; Kim & Karrila 1991 ch. 11;
// the leading log terms cancel in the determinant below, so the constants C matter). For the
// transverse problem (t = E·r̂, |t| = 1, sphere 2 moving by +w t, sphere 1 by
// −w t relative to the flow, both rotating with Ω∞ + ω), force and torque balance read
//
//   −6π (Y^A_11 − Y^A_12) w + 4π (Y^B_11 − Y^B_12) ω − 8π (Y^G_11 − Y^G_12) = 0
//   −4π (Y^B_11 − Y^B_12) w + 8π (Y^C_11 + Y^C_12) ω + 16π (Y^H_11 + Y^H_12) = 0
//
// (Y^B_21 = −Y^B_12, Y^G_21 = −Y^G_12 but Y^H_21 = +Y^H_12: the H form ε d d is even in d)
// and 1 − B = 1 + 2w/s.

fn one_minus_a_from_scalars(s: f64, sc: &ResistanceScalars) -> f64 {
    1.0 - 4.0 / (3.0 * s) * (sc.xg11 - sc.xg12) / (sc.xa11 - sc.xa12)
}

fn b_from_scalars(s: f64, sc: &ResistanceScalars) -> f64 {
    let (a11, a12) = (-6.0 * PI * (sc.ya11 - sc.ya12), 4.0 * PI * (sc.yb11 - sc.yb12));
    let (a21, a22) = (-4.0 * PI * (sc.yb11 - sc.yb12), 8.0 * PI * (sc.yc11 + sc.yc12));
    let (b1, b2) = (8.0 * PI * (sc.yg11 - sc.yg12), -16.0 * PI * (sc.yh11 + sc.yh12));
    let det = a11 * a22 - a12 * a21;
    let w = (b1 * a22 - a12 * b2) / det;
    -2.0 * w / s
}

/// Relative velocity `V = U² − U¹` of a force-free pair in planar strain L = diag(1, −1) from dense
/// SD with lubrication, pair at angle θ and gap ξ: returns `(V·r̂/s, V·p̂/(s|E·r̂|))` with
/// `p̂ = ẑ × r̂` (for θ = 0 the first is 1 − A; for θ = 45°, E·r̂ = −|E·r̂| p̂ and the second is
/// −(1 − B)).
fn strain_pair_relative_velocity(theta: f64, xi: f64, min_gap: f64) -> [f64; 2] {
    let flow = LinearFlow::new([[1.0, 0.0], [0.0, -1.0]]).unwrap();
    let s = 2.0 + xi;
    let x = dir(theta, s);
    let sus = pair_suspension(x, 1.0, 1.0, flow, vec![], vec![]);
    let sol = dense_solver_with_lubrication(DEFAULT_CUTOFF, min_gap).unwrap().solve(&sus).unwrap();
    let v = [sol.velocities[1][0] - sol.velocities[0][0], sol.velocities[1][1] - sol.velocities[0][1]];
    let d = [theta.cos(), theta.sin()];
    let t = [d[0], -d[1]]; // E·d
    let tn = (t[0] * t[0] + t[1] * t[1]).sqrt();
    let along_d = (v[0] * d[0] + v[1] * d[1]) / s;
    let perp = [-d[1], d[0]];
    let along_perp = (v[0] * perp[0] + v[1] * perp[1]) / (s * tn.max(1e-300));
    [along_d, along_perp]
}

#[test]
fn batchelor_green_near_contact_along_the_extension_axis() {
    // pair on the extension axis (θ = 0): V = (1 − A) E·r; 1 − A ≈ 4.077 ξ
    println!("    ξ        1 − A (dense SD)   (1 − A)/ξ   from scalars");
    let mut slopes = Vec::new();
    for &xi in &[1e-4, 2e-4, 5e-4, 1e-3] {
        let [along, perp] = strain_pair_relative_velocity(0.0, xi, DEFAULT_MIN_GAP);
        let s = 2.0 + xi;
        let formula = one_minus_a_from_scalars(s, &resistance_scalars(s));
        println!("{xi:8.1e}   {along:14.6e}   {:9.4}   {formula:14.6e}", along / xi);
        assert!(perp.abs() < 1e-12, "no transverse motion on the extension axis");
        assert!((along - formula).abs() < 1e-8 * formula.abs(), "dense SD vs the scalar formula");
        slopes.push(along / xi);
    }
    // Batchelor & Green (1972, JFM 56, 375, the near-contact form of A) give 1 − A ≈ 4.077 ξ
    // at contact. The slope of the code's own scalars at ξ = 1e-6 (measured
    // 4.0774; the next term is O(ξ ln ξ)) and the linear extrapolation ξ → 0 of the dense-SD
    // secant slopes at 1e-4 and 2e-4 (measured 4.0768) both reproduce it to the printed digits.
    let s6 = 2.0 + 1e-6;
    let slope6 = one_minus_a_from_scalars(s6, &resistance_scalars(s6)) / 1e-6;
    let extrapolated = 2.0 * slopes[0] - slopes[1];
    println!("(1 − A)/ξ from the scalars at ξ = 1e-6: {slope6:.4}; dense SD extrapolated to ξ → 0: {extrapolated:.4} (Batchelor & Green: 4.077)");
    assert!((slope6 - 4.077).abs() < 1e-3, "{slope6}");
    assert!((extrapolated - 4.077).abs() < 2e-3, "{extrapolated}");
    assert!((slopes[0] - 4.0728).abs() < 1e-3, "(1 − A)/ξ at ξ = 1e-4 is {}", slopes[0]);
    // and the sign physics: force-free spheres approach slower than the fluid: 0 < A < 1
    for &xi in &[1e-3, 0.1, 1.0] {
        let [along, _] = strain_pair_relative_velocity(0.0, xi, DEFAULT_MIN_GAP);
        assert!(along > 0.0 && along < 1.0, "1 − A = {along} at ξ = {xi}");
    }
}

#[test]
fn batchelor_green_transverse_b_at_contact() {
    // pair at 45°: E·r̂ ⟂ r̂, V = (1 − B) E·r
    println!("    ξ        B (dense SD)     B (scalars)");
    for &xi in &[1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6] {
        let [along, perp] = strain_pair_relative_velocity(PI / 4.0, xi, DEFAULT_MIN_GAP);
        let s = 2.0 + xi;
        let b_formula = b_from_scalars(s, &resistance_scalars(s));
        // V·t̂ with t̂ = −perp direction here: E·d = (d_x, −d_y) = (1, −1)/√2 = −(−d_y, d_x)
        let b = 1.0 + perp;
        println!("{xi:8.1e}   {b:12.6}   {b_formula:12.6}");
        assert!(along.abs() < 1e-10, "no motion along the line of centres when E:r̂r̂ = 0 (got {along:e})");
        assert!((b - b_formula).abs() < 1e-8, "dense SD B = {b} vs scalar formula {b_formula}");
    }
    // contact value. Near contact every Y function is g2 ln(1/ξ) + C (+ O(ξ ln ξ)), so B is a
    // ratio of functions linear in L = ln(1/ξ) and reaches its contact value only like 1/L. Read
    // (g2, C) of each function off the near-contact forms (resistance_scalars_exact uses them for
    // ξ < 1e-7) at two gaps, then take L → ∞ (only the g2 survive).
    let (xa, xb) = (1e-9f64, 1e-10f64);
    let (sa, sb) = (resistance_scalars_exact(2.0 + xa).to_array(), resistance_scalars_exact(2.0 + xb).to_array());
    let (la, lb) = (-((2.0 + xa) - 2.0f64).ln(), -((2.0 + xb) - 2.0f64).ln());
    let g2: Vec<f64> = (0..sa.len()).map(|k| (sb[k] - sa[k]) / (lb - la)).collect();
    let c0: Vec<f64> = (0..sa.len()).map(|k| sa[k] - g2[k] * la).collect();
    let at_l = |l: f64| {
        let v: Vec<f64> = (0..sa.len()).map(|k| g2[k] * l + c0[k]).collect();
        b_from_scalars(2.0, &ResistanceScalars::from_array(v.try_into().unwrap()))
    };
    // (the log terms cancel at leading order in the determinant, so the limit needs the
    // constants too: evaluate at very large L, where B − B(contact) = O(1/L))
    let b0 = at_l(1e9);
    println!(
        "B from the near-contact forms at L = ln(1/ξ) = 10, 30, 100, 1e4, 1e6: {:.4}, {:.4}, {:.4}, {:.5}, {:.5}; L = 1e9 (contact): {b0:.5} (Batchelor & Green 0.406)",
        at_l(10.0),
        at_l(30.0),
        at_l(100.0),
        at_l(1e4),
        at_l(1e6)
    );
    assert!((at_l(-(1e-6f64).ln()) - b_from_scalars(2.0 + 1e-6, &resistance_scalars(2.0 + 1e-6))).abs() < 2e-3);
    assert!((b0 - 0.406).abs() < 1.5e-3, "B at contact {b0}");
    // the dense solver itself down to ξ = 1e-10 (functions from the near-contact forms)
    let [_, perp] = strain_pair_relative_velocity(PI / 4.0, 1e-10, 1e-12);
    let b_dense = 1.0 + perp;
    let b_formula = b_from_scalars(2.0 + 1e-10, &resistance_scalars_exact(2.0 + 1e-10));
    println!("dense SD at ξ = 1e-10 (min_gap 1e-12): B = {b_dense:.6}, scalar formula {b_formula:.6}");
    assert!((b_dense - b_formula).abs() < 1e-6);
}

// ---------------------------------------------------------------------------------------------
// 4. Positive definiteness of R = M∞⁻¹ + R_nf for dense monolayers
// ---------------------------------------------------------------------------------------------

/// A jittered hexagonal patch of `nx × ny` spheres at area fraction `phi` (radius 1), with the
/// rectangular cell that makes it periodic; then `n_close` disjoint neighbour pairs moved to gap
/// `close_gap`.
#[allow(clippy::too_many_arguments)]
fn jittered_hex(
    nx: usize,
    ny: usize,
    phi: f64,
    jitter: f64,
    n_close: usize,
    close_gap: f64,
    periodic: bool,
    seed: u64,
) -> (Vec<[f64; 2]>, Lattice) {
    let spacing = (2.0 * PI / (3f64.sqrt() * phi)).sqrt();
    let (lx, ly) = (nx as f64 * spacing, ny as f64 * spacing * 3f64.sqrt() / 2.0);
    let lattice = Lattice::new([lx, 0.0], [0.0, ly]).unwrap();
    let mut rng = Rng(seed);
    let mut pos = Vec::new();
    for row in 0..ny {
        for col in 0..nx {
            let x = (col as f64 + 0.5 * (row % 2) as f64) * spacing + jitter * (2.0 * rng.next_f64() - 1.0);
            let y = row as f64 * spacing * 3f64.sqrt() / 2.0 + jitter * (2.0 * rng.next_f64() - 1.0);
            pos.push([x, y]);
        }
    }
    let sep = |pos: &[[f64; 2]], i: usize, j: usize| {
        let d = [pos[j][0] - pos[i][0], pos[j][1] - pos[i][1]];
        if periodic {
            lattice.minimum_image(d)
        } else {
            d
        }
    };
    let mut used = vec![false; pos.len()];
    let mut moved = 0;
    let mut tries = 0;
    while moved < n_close && tries < 10_000 {
        tries += 1;
        let i = (rng.next_f64() * pos.len() as f64) as usize;
        // nearest neighbour of i
        let (j, _) = (0..pos.len())
            .filter(|&j| j != i)
            .map(|j| {
                let d = sep(&pos, i, j);
                (j, (d[0] * d[0] + d[1] * d[1]).sqrt())
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        if used[i] || used[j] {
            continue;
        }
        let d = sep(&pos, j, i);
        let r = (d[0] * d[0] + d[1] * d[1]).sqrt();
        let f = (2.0 + close_gap) / r;
        let old = pos[i];
        pos[i] = [pos[j][0] + d[0] * f, pos[j][1] + d[1] * f];
        let ok = (0..pos.len()).filter(|&k| k != i && k != j).all(|k| {
            let d = sep(&pos, i, k);
            (d[0] * d[0] + d[1] * d[1]).sqrt() > 2.0 + 1e-3
        });
        if ok {
            used[i] = true;
            used[j] = true;
            moved += 1;
        } else {
            pos[i] = old;
        }
    }
    assert_eq!(moved, n_close, "could not make {n_close} close pairs");
    (pos, lattice)
}

fn min_gap_of(pos: &[[f64; 2]], domain: &Domain) -> f64 {
    near_pairs(pos, domain, 4.0).iter().map(|p| p.distance() - 2.0).fold(f64::INFINITY, f64::min)
}

fn resistance_of(s: &Suspension) -> Mat<f64> {
    let solver = dense_solver_with_lubrication(DEFAULT_CUTOFF, DEFAULT_MIN_GAP).unwrap();
    let m = solver.far_field_matrix(s);
    let r = m.partial_piv_lu().inverse() + near_field_provider(LubricationParameters::default())(s).unwrap();
    // symmetrise (round-off of the inverse)
    Mat::from_fn(r.nrows(), r.ncols(), |i, j| 0.5 * (r[(i, j)] + r[(j, i)]))
}

#[test]
fn grand_resistance_is_positive_definite_for_dense_free_space_clusters() {
    for (phi, seed) in [(0.5, 1u64), (0.6, 2), (0.7, 3)] {
        let (pos, _) = jittered_hex(8, 8, phi, 0.08, 6, 1e-6, false, seed);
        let gap = min_gap_of(&pos, &Domain::Unbounded);
        let s = suspension(pos, Domain::Unbounded, LinearFlow::quiescent(), 1.0, 1.0);
        let ev = eigenvalues(&scaled(&resistance_of(&s)));
        let (lo, hi) = (ev[0], ev[ev.len() - 1]);
        println!(
            "free-space cluster N = 64, local φ = {phi}, min gap {gap:.1e}: scaled eigenvalues [{lo:.3e}, {hi:.3e}], condition number {:.3e}",
            hi / lo
        );
        // measured 0.101–0.107
        assert!(lo > 0.05, "R not positive definite enough: λ_min = {lo:e}");
    }
}

/// Orthonormal basis of the zero-net-force subspace (both in-plane force components summing to
/// zero over the particles), 6N × (6N − 2): Helmert vectors for the F_x and F_y slots.
fn zero_net_force_basis(n: usize) -> Mat<f64> {
    let dim = DOF * n;
    let mut z = Mat::<f64>::zeros(dim, dim - 2);
    let mut c = 0;
    for q in 0..DOF {
        if q < 2 {
            for k in 1..n {
                let norm = ((k * (k + 1)) as f64).sqrt();
                for p in 0..k {
                    z[(DOF * p + q, c)] = 1.0 / norm;
                }
                z[(DOF * k + q, c)] = -(k as f64) / norm;
                c += 1;
            }
        } else {
            for p in 0..n {
                z[(DOF * p + q, c)] = 1.0;
                c += 1;
            }
        }
    }
    assert_eq!(c, dim - 2);
    z
}

#[test]
fn grand_resistance_is_positive_definite_for_dense_periodic_monolayers() {
    for (phi, seed) in [(0.5, 11u64), (0.7, 12)] {
        let (pos, lattice) = jittered_hex(8, 8, phi, 0.08, 6, 1e-6, true, seed);
        let domain = Domain::Periodic(lattice);
        let gap = min_gap_of(&pos, &domain);
        let s = suspension(pos, domain, LinearFlow::quiescent(), 1.0, 1.0);
        let phi_cell = s.area_fraction().unwrap();
        let r = scaled(&resistance_of(&s));
        let ev = eigenvalues(&r);
        let negatives = ev.iter().filter(|&&v| v <= 0.0).count();
        let z = zero_net_force_basis(s.len());
        let rz = z.transpose() * &r * &z;
        let rz = Mat::from_fn(rz.nrows(), rz.ncols(), |i, j| 0.5 * (rz[(i, j)] + rz[(j, i)]));
        let evz = eigenvalues(&rz);
        let (lo, hi) = (evz[0], evz[evz.len() - 1]);
        println!(
            "periodic N = 64, φ = {phi_cell:.3}, min gap {gap:.1e}: full R scaled eigenvalues [{:.3e}, {:.3e}] ({negatives} ≤ 0); \
             on zero net force [{lo:.3e}, {hi:.3e}], condition number {:.3e}",
            ev[0],
            ev[ev.len() - 1],
            hi / lo
        );
        // exactly the two net-force modes are non-positive (the k = 0 convention of the Ewald M∞)
        assert_eq!(negatives, 2, "non-positive eigenvalues of the full R: {:?}", &ev[..4]);
        assert!(ev[2] > 0.0);
        // measured 0.213–0.229
        assert!(lo > 0.1, "R not positive definite on zero net force: λ_min = {lo:e}");
    }
}

// ---------------------------------------------------------------------------------------------
// 5. The matrix: pair search, storage, products, periodic images
// ---------------------------------------------------------------------------------------------

fn brute_force_pairs(pos: &[[f64; 2]], lattice: &Lattice, cutoff: f64) -> Vec<(usize, usize, [f64; 2])> {
    let mut out = Vec::new();
    for i in 0..pos.len() {
        for j in i..pos.len() {
            let d = [pos[j][0] - pos[i][0], pos[j][1] - pos[i][1]];
            for n in lattice.images_within(d, cutoff) {
                let x = [d[0] + n[0], d[1] + n[1]];
                if i == j && !(x[0] > 0.0 || (x[0] == 0.0 && x[1] > 0.0)) {
                    continue;
                }
                out.push((i, j, x));
            }
        }
    }
    out
}

#[test]
fn cell_list_finds_every_pair_and_image() {
    // large cell, small cell (several images per pair, own images) and a skewed cell
    let cases: Vec<(Lattice, usize, f64)> = vec![
        (Lattice::new([30.0, 0.0], [0.0, 25.0]).unwrap(), 80, 4.0),
        (Lattice::new([5.0, 0.0], [0.0, 4.5]).unwrap(), 3, 4.0),
        (Lattice::new([7.0, 0.0], [13.3, 6.1]).unwrap(), 6, 4.0),
        (Lattice::new([21.0, 0.0], [35.0, 9.0]).unwrap(), 25, 3.0),
        (Lattice::new([3.3, 0.0], [0.0, 40.0]).unwrap(), 8, 4.0),
        (Lattice::new([3.2, 0.0], [1.0, 3.5]).unwrap(), 1, 4.0),
        (Lattice::new([3.9, 0.0], [1.5, 4.0]).unwrap(), 2, 4.0),
    ];
    for (k, (lattice, n, cutoff)) in cases.into_iter().enumerate() {
        let (b1, b2) = lattice.basis();
        let mut rng = Rng(100 + k as u64);
        let mut pos: Vec<[f64; 2]> = Vec::new();
        let mut tries = 0;
        while pos.len() < n && tries < 100_000 {
            tries += 1;
            let s = [rng.next_f64(), rng.next_f64()];
            let p = [s[0] * b1[0] + s[1] * b2[0], s[0] * b1[1] + s[1] * b2[1]];
            if pos.iter().all(|q| {
                let d = lattice.minimum_image([p[0] - q[0], p[1] - q[1]]);
                (d[0] * d[0] + d[1] * d[1]).sqrt() > 2.05
            }) {
                pos.push(p);
            }
        }
        let found = near_pairs(&pos, &Domain::Periodic(lattice), cutoff);
        let mut brute = brute_force_pairs(&pos, &lattice, cutoff);
        brute.sort_by(|a, b| {
            (a.0, a.1).cmp(&(b.0, b.1)).then(a.2[0].total_cmp(&b.2[0])).then(a.2[1].total_cmp(&b.2[1]))
        });
        assert_eq!(
            found.len(),
            brute.len(),
            "case {k}: cell list found {} pairs, brute force {}",
            found.len(),
            brute.len()
        );
        for (f, b) in found.iter().zip(&brute) {
            assert!(f.i == b.0 && f.j == b.1 && (f.x[0] - b.2[0]).abs() < 1e-12 && (f.x[1] - b.2[1]).abs() < 1e-12);
        }
        let own = found.iter().filter(|p| p.i == p.j).count();
        if k >= 4 {
            assert!(own > 0, "case {k} should have own images");
        }
        println!("case {k}: N = {}, {} pair images within {cutoff} ({own} with own images)", pos.len(), found.len());
    }
    // free space against brute force
    let pos = random_positions(150, 40.0, 0.01, false, 5);
    let found = near_pairs(&pos, &Domain::Unbounded, 4.0);
    let mut count = 0;
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            let d = [pos[j][0] - pos[i][0], pos[j][1] - pos[i][1]];
            if d[0] * d[0] + d[1] * d[1] < 16.0 {
                count += 1;
                assert!(found.iter().any(|p| p.i == i && p.j == j));
            }
        }
    }
    assert_eq!(found.len(), count);
}

/// The pair list kept within a skin gives, along a sheared trajectory with random non-affine
/// moves and particles wrapped back into the cell, exactly the pairs (and images) of a fresh
/// search, with separations equal to round-off; it is kept while the moves stay within half
/// the skin and rebuilt when one goes beyond.
/// Every ordering and layout of the sparse Cholesky factor of the Schur block
/// `S = D_r⁻¹ + R_rr` ([`CholeskyOptions`]) solves `S x = b` to round-off, against `S` formed
/// explicitly from the same blocks: with all couplings kept (fill in the factor) and with the
/// solver's threshold (no fill: nnz(L) = nnz of the lower triangle of `S`); the simplicial
/// factor with the particle ordering through its block copy (`FactorStats::blocked`).
#[test]
fn schur_factor_variants_solve_s_to_round_off() {
    let lat = Lattice::new([30.0, 0.0], [0.0, 26.0]).unwrap();
    let n = 90;
    let pos = random_in_cell(&lat, n, 2.02, 11);
    let m = LubricationMatrix::new(&pos, &Domain::Periodic(lat), &LubricationParameters::default()).unwrap();
    let rigid = RigidNearField::new(&m);
    let (row_ptr, col, rr) = (rigid.row_ptr(), rigid.col(), rigid.blocks());
    let self_rigid = [1.0 / (6.0 * PI), 1.0 / (6.0 * PI), 1.0 / (8.0 * PI)];
    let b: Vec<f64> = (0..3 * n).map(|i| (0.7 * i as f64).sin() + 0.3).collect();
    // every coupling kept; the strong ones (most particles then coupled to none: the split
    // factor's 3×3 inverses and a Cholesky factor of the rest); none (S block-diagonal)
    for threshold in [0.0, 6.0 * PI, f64::INFINITY] {
        let keep = rigid.schur_mask(threshold);
        // S explicitly: both triangles of every kept block (i, j), j ≥ i
        let mut s = Mat::<f64>::zeros(3 * n, 3 * n);
        for i in 0..n {
            for q in 0..3 {
                s[(3 * i + q, 3 * i + q)] += 1.0 / self_rigid[q];
            }
            for k in row_ptr[i]..row_ptr[i + 1] {
                if keep[k] {
                    let j = col[k];
                    for q in 0..3 {
                        for t in 0..3 {
                            s[(3 * i + q, 3 * j + t)] += rr[k][q][t];
                            if j != i {
                                s[(3 * j + t, 3 * i + q)] += rr[k][q][t];
                            }
                        }
                    }
                }
            }
        }
        let s_norm = s.norm_l2();
        let blocks = SchurBlocks { row_ptr, col, blocks: rr, keep: &keep, pattern: &keep };
        for particle_ordering in [false, true] {
            for layout in [FactorLayout::Auto, FactorLayout::Simplicial, FactorLayout::Supernodal] {
                let mut cache = SchurCache::with_margin(1.0);
                cache.cholesky = CholeskyOptions { particle_ordering, layout };
                let (schur, used) = NearFieldSchur::with_cache(&blocks, &self_rigid, &mut cache);
                assert!(matches!(used, SchurSolver::SparseCholesky { .. }), "{used:?}");
                let stats = schur.factor_stats().expect("a Cholesky factor");
                assert!(stats.l_entries >= stats.s_lower_entries, "{stats:?}");
                let mut x = b.clone();
                schur.solve_in_place(&mut x);
                let (mut r2, mut x2) = (0.0, 0.0);
                for i in 0..3 * n {
                    let sx: f64 = (0..3 * n).map(|j| s[(i, j)] * x[j]).sum();
                    r2 += (sx - b[i]).powi(2);
                    x2 += x[i] * x[i];
                }
                let rel = r2.sqrt() / (s_norm * x2.sqrt());
                println!(
                    "threshold {threshold:.1}, particle ordering {particle_ordering}, {layout:?}: {} with {} values \
                     for {} entries of S's lower triangle, ‖Sx − b‖/(‖S‖‖x‖) = {rel:.1e}",
                    stats.kind, stats.l_entries, stats.s_lower_entries
                );
                assert!(rel < 1e-14, "residual {rel:e}");
                assert_eq!(stats.kind == "block-diagonal", threshold.is_infinite(), "{stats:?}");
                if particle_ordering && layout == FactorLayout::Simplicial && threshold.is_finite() {
                    assert!(stats.blocked, "the simplicial factor with the particle ordering solves by blocks");
                }
                if layout == FactorLayout::Supernodal {
                    assert!(!stats.blocked, "{stats:?}");
                }
                if layout == FactorLayout::Simplicial && threshold > 0.0 {
                    assert!(stats.l_entries <= 2 * stats.s_lower_entries, "{stats:?}");
                }
            }
        }
    }
}

#[test]
fn pair_list_within_a_skin_matches_a_fresh_search() {
    // a large cell and a small one (several images of a pair, own images)
    let cases =
        [(Lattice::new([30.0, 0.0], [0.0, 26.0]).unwrap(), 70), (Lattice::new([7.0, 0.0], [0.5, 6.5]).unwrap(), 4)];
    for (k, (lat0, n)) in cases.into_iter().enumerate() {
        let pos0 = random_in_cell(&lat0, n, 2.05, 40 + k as u64);
        let (b1, b2) = lat0.basis();
        let mut list = NearPairList::new(4.0, 1.0);
        let mut rng = Rng(7 + k as u64);
        let mut jitter = vec![[0.0; 2]; n];
        for step in 0..12 {
            let gamma = 0.02 * step as f64;
            let lat = Lattice::new(b1, [b2[0] + gamma * b2[1], b2[1]]).unwrap();
            for d in jitter.iter_mut() {
                *d = [d[0] + 0.02 * (rng.next_f64() - 0.5), d[1] + 0.02 * (rng.next_f64() - 0.5)];
            }
            if step == 8 {
                jitter[0][0] += 0.6; // beyond half the skin: the list must be rebuilt
            }
            let pos: Vec<[f64; 2]> =
                pos0.iter().zip(&jitter).map(|(q, d)| lat.wrap([q[0] + gamma * q[1] + d[0], q[1] + d[1]])).collect();
            let kept = list.pairs(&pos, &lat);
            let fresh = near_pairs(&pos, &Domain::Periodic(lat), 4.0);
            assert_eq!(kept.len(), fresh.len(), "case {k}, step {step}: pair counts");
            for (a, b) in kept.iter().zip(&fresh) {
                assert!(
                    a.i == b.i && a.j == b.j && (a.x[0] - b.x[0]).abs() < 1e-10 && (a.x[1] - b.x[1]).abs() < 1e-10,
                    "case {k}, step {step}: kept {a:?}, fresh {b:?}"
                );
            }
            let expected_builds = if step < 8 { 1 } else { 2 };
            assert_eq!(list.builds(), expected_builds, "case {k}, step {step}: list builds");
        }
        println!("case {k}: N = {n}, list built {} times over 12 sheared configurations", list.builds());
    }
}

#[test]
fn matrix_is_symmetric_and_products_agree() {
    let (pos, lattice) = jittered_hex(6, 6, 0.6, 0.1, 3, 1e-5, true, 21);
    let m = LubricationMatrix::new(&pos, &Domain::Periodic(lattice), &LubricationParameters::default()).unwrap();
    let d = m.to_dense();
    assert!(max_abs_diff(&d, &d.transpose().to_owned()) < 1e-12 * max_abs(&d));
    let sp = m.to_sparse();
    let mut rng = Rng(3);
    let x: Vec<f64> = (0..DOF * pos.len()).map(|_| rng.next_f64() - 0.5).collect();
    let mut y = vec![0.0; x.len()];
    m.mul_vec(&x, &mut y);
    let xd = Mat::from_fn(x.len(), 1, |i, _| x[i]);
    let yd = &d * &xd;
    let mut ys = Mat::<f64>::zeros(x.len(), 1);
    faer::sparse::linalg::matmul::sparse_dense_matmul(
        ys.as_mut(),
        faer::Accum::Replace,
        sp.as_ref(),
        xd.as_ref(),
        1.0,
        faer::Par::Seq,
    );
    for i in 0..x.len() {
        assert!((y[i] - yd[(i, 0)]).abs() < 1e-9 * max_abs(&yd));
        assert!((ys[(i, 0)] - yd[(i, 0)]).abs() < 1e-9 * max_abs(&yd));
    }
    // R_nf alone is not guaranteed positive semi-definite in general (R2B − R2B∞ at moderate
    // gaps); for this scene it is, with the spread of docs/validation.md
    let ev = eigenvalues(&scaled(&d));
    println!("R_nf (periodic N = 36, φ = 0.6) scaled eigenvalues: [{:.3e}, {:.3e}]", ev[0], ev[ev.len() - 1]);
    assert!(
        (1e-2..2e-2).contains(&ev[0]) && (7e4..9e4).contains(&ev[ev.len() - 1]),
        "[{}, {}]",
        ev[0],
        ev[ev.len() - 1]
    );
}

/// One triangle stored: the matrix seen through its rows is symmetric (off the diagonal blocks
/// exactly: the lower triangle is the stored upper one transposed), holds one stored block per pair of particles
/// within the cut-off and one per particle, and its products — the whole `R_nf x` and the
/// rigid corner `R_rr x` — equal the dense matrix's to round-off and are the same bits with
/// 1, 2 and 3 threads (rows of several tasks: N = 800).
#[test]
fn one_triangle_store_products_match_dense_with_any_threads() {
    let lat = Lattice::new([80.0, 0.0], [0.0, 80.0]).unwrap();
    let n = 800;
    let pos = random_in_cell(&lat, n, 2.02, 29);
    let m = LubricationMatrix::new(&pos, &Domain::Periodic(lat), &LubricationParameters::default()).unwrap();
    let d = m.to_dense();
    let big = max_abs(&d);
    for i in 0..DOF * n {
        for j in 0..i {
            if i / DOF != j / DOF {
                // an off-diagonal block is the transpose of the one stored: exactly
                assert_eq!(d[(i, j)].to_bits(), d[(j, i)].to_bits(), "entry ({i}, {j}) against its transpose");
            } else {
                // a diagonal block, a sum of pair blocks, is symmetric to round-off
                assert!((d[(i, j)] - d[(j, i)]).abs() < 1e-13 * big, "entry ({i}, {j}) against its transpose");
            }
        }
    }
    let mut groups: Vec<(usize, usize)> = near_pairs(&pos, &Domain::Periodic(lat), DEFAULT_CUTOFF)
        .iter()
        .filter(|p| p.i != p.j)
        .map(|p| (p.i, p.j))
        .collect();
    groups.dedup();
    assert_eq!(m.stored_block_count(), n + groups.len());
    assert_eq!(m.block_count(), n + 2 * groups.len());
    println!(
        "N = {n}: {} pair images, {} stored blocks, {} bytes a pair image",
        m.pair_count(),
        m.stored_block_count(),
        m.stored_bytes() / m.pair_count()
    );
    let mut rng = Rng(41);
    let x: Vec<f64> = (0..DOF * n).map(|_| rng.next_f64() - 0.5).collect();
    let xr: Vec<f64> = (0..3 * n).map(|_| rng.next_f64() - 0.5).collect();
    let products = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let (mut y, mut yr) = (vec![0.0; DOF * n], vec![0.0; 3 * n]);
            m.mul_vec(&x, &mut y);
            m.mul_rigid(&xr, &mut yr);
            (y, yr)
        })
    };
    let (y1, yr1) = products(1);
    for i in 0..DOF * n {
        let yd: f64 = (0..DOF * n).map(|j| d[(i, j)] * x[j]).sum();
        assert!((y1[i] - yd).abs() < 1e-12 * big, "R_nf x at {i}: {} against {yd}", y1[i]);
    }
    for p in 0..n {
        for q in 0..3 {
            let yd: f64 = (0..n)
                .flat_map(|c| (0..3).map(move |r| (c, r)))
                .map(|(c, r)| d[(DOF * p + q, DOF * c + r)] * xr[3 * c + r])
                .sum();
            assert!((yr1[3 * p + q] - yd).abs() < 1e-12 * big, "R_rr x at {p}, {q}: {} against {yd}", yr1[3 * p + q]);
        }
    }
    for threads in [2, 3] {
        let (y, yr) = products(threads);
        assert!(y.iter().zip(&y1).all(|(a, b)| a.to_bits() == b.to_bits()), "R_nf x with {threads} threads");
        assert!(yr.iter().zip(&yr1).all(|(a, b)| a.to_bits() == b.to_bits()), "R_rr x with {threads} threads");
    }
}

#[test]
fn periodic_images_sum_like_a_supercell() {
    // R_nf of a cell equals the image-summed R_nf of the 2×1 supercell that repeats it:
    // R_small(i, j) = Σ_{copies j'} R_super(i, j'). Checks own images and multiple images.
    for (l, n) in
        [(Lattice::new([5.5, 0.0], [1.7, 5.0]).unwrap(), 3usize), (Lattice::new([3.6, 0.0], [0.0, 3.9]).unwrap(), 1)]
    {
        let (b1, b2) = l.basis();
        let pos = random_in_cell(&l, n, 2.1, 7);
        let small =
            LubricationMatrix::new(&pos, &Domain::Periodic(l), &LubricationParameters::default()).unwrap().to_dense();
        let sup_l = Lattice::new([2.0 * b1[0], 2.0 * b1[1]], b2).unwrap();
        let mut sup_pos = pos.clone();
        sup_pos.extend(pos.iter().map(|p| [p[0] + b1[0], p[1] + b1[1]]));
        let sup = LubricationMatrix::new(&sup_pos, &Domain::Periodic(sup_l), &LubricationParameters::default())
            .unwrap()
            .to_dense();
        let mut folded = Mat::<f64>::zeros(DOF * n, DOF * n);
        for i in 0..DOF * n {
            for j in 0..DOF * n {
                folded[(i, j)] = sup[(i, j)] + sup[(i, j + DOF * n)];
            }
        }
        let err = max_abs_diff(&small, &folded) / max_abs(&small).max(1e-300);
        println!("supercell folding, N = {n}: relative difference {err:.1e}, max |R_nf| = {:.3e}", max_abs(&small));
        assert!(max_abs(&small) > 0.0 && err < 1e-12);
    }
}

#[test]
fn cutoff_error_is_reported_and_small() {
    println!("cutoff (a)   ‖D^-1/2 R_nf D^-1/2‖_F at the cutoff   max scaled entry");
    let mut prev = f64::INFINITY;
    for &c in &[2.5, 3.0, 3.5, 4.0, 5.0, 6.0, 8.0] {
        let e = cutoff_truncation_error(c);
        let max_entry = max_abs(&scaled(&to_mat(&near_field_pair([c, 0.0], DEFAULT_MIN_GAP))));
        println!("{c:8.1}     {e:12.3e}                         {max_entry:12.3e}");
        assert!(e < prev);
        prev = e;
    }
    assert!(cutoff_truncation_error(DEFAULT_CUTOFF) < 1e-2);
    // pairs beyond the cutoff are left out: a pair at 4.01 gives R_nf = 0
    let m = LubricationMatrix::new(&[[0.0, 0.0], [4.01, 0.0]], &Domain::Unbounded, &LubricationParameters::default())
        .unwrap();
    assert_eq!(max_abs(&m.to_dense()), 0.0);
    assert_eq!(m.pair_count(), 0);
}

#[test]
fn min_gap_holds_the_functions() {
    let params = LubricationParameters::new(4.0, 1e-3).unwrap();
    let at = |xi: f64| {
        LubricationMatrix::new(&[[0.0, 0.0], [2.0 + xi, 0.0]], &Domain::Unbounded, &params).unwrap().to_dense()
    };
    // below the minimum gap the exact part is frozen; only R2B∞ (actual geometry) varies, by O(ξ)
    let (a, b) = (at(1e-4), at(1e-3));
    let diff = max_abs_diff(&a, &b) / max_abs(&b);
    println!("R_nf at ξ = 1e-4 vs 1e-3 with min_gap = 1e-3: relative difference {diff:.1e}");
    assert!(diff < 5e-5, "{diff:e}");
    // and it does vary (R2B∞ follows the geometry): the held part is not the whole matrix
    assert!(diff > 1e-7, "{diff:e}");
    // with the default minimum gap they differ strongly
    let c =
        LubricationMatrix::new(&[[0.0, 0.0], [2.0 + 1e-4, 0.0]], &Domain::Unbounded, &LubricationParameters::default())
            .unwrap()
            .to_dense();
    assert!(max_abs(&c) > 5.0 * max_abs(&b));
}

// ---------------------------------------------------------------------------------------------
// 6. Overlaps
// ---------------------------------------------------------------------------------------------

#[test]
fn overlapping_pairs_are_an_error_that_names_the_pair() {
    let pos = vec![[0.0, 0.0], [10.0, 0.0], [11.9, 0.3], [30.0, 0.0]];
    let err = LubricationMatrix::new(&pos, &Domain::Unbounded, &LubricationParameters::default()).unwrap_err();
    let msg = err.to_string();
    println!("overlap error: {msg}");
    assert!(msg.contains("positions[1] and [2]") && msg.contains("overlap"), "{msg}");
    // periodic: overlap across the boundary (minimum image)
    let l = Lattice::square(20.0).unwrap();
    let pos = vec![[0.5, 5.0], [19.0, 5.2], [10.0, 10.0]];
    let err = LubricationMatrix::new(&pos, &Domain::Periodic(l), &LubricationParameters::default()).unwrap_err();
    assert!(err.to_string().contains("positions[0] and [1]"), "{err}");
    // the list for a dynamics code, and the documented hold option
    let ov = overlapping_pairs(&pos, &Domain::Periodic(l), 1.0);
    assert_eq!(ov.len(), 1);
    assert!(ov[0].i == 0 && ov[0].j == 1 && (ov[0].distance - (1.5f64 * 1.5 + 0.2 * 0.2).sqrt()).abs() < 1e-12);
    let params = LubricationParameters::default().with_overlap(OverlapPolicy::HoldAtMinGap);
    let held = LubricationMatrix::new(&pos, &Domain::Periodic(l), &params).unwrap().to_dense();
    // equals the pair at gap min_gap along the same direction
    let d = l.minimum_image([pos[1][0] - pos[0][0], pos[1][1] - pos[0][1]]);
    let r = (d[0] * d[0] + d[1] * d[1]).sqrt();
    let f = (2.0 + DEFAULT_MIN_GAP) / r;
    let want = near_field_pair([d[0] * f, d[1] * f], DEFAULT_MIN_GAP);
    let mut err = 0.0f64;
    for p in 0..2 {
        for q in 0..2 {
            for i in 0..DOF {
                for j in 0..DOF {
                    err = err.max((held[(DOF * p + i, DOF * q + j)] - want[DOF * p + i][DOF * q + j]).abs());
                }
            }
        }
    }
    assert!(err < 1e-9 * want[0][0].abs());
    // the solver refuses overlapping scenes too (the Suspension itself does; the provider when
    // handed positions that overlap)
    let s = Suspension::new(
        1.0,
        1.0,
        vec![[0.0, 0.0], [1.9, 0.0]],
        vec![],
        vec![],
        Domain::Unbounded,
        LinearFlow::quiescent(),
        HydrodynamicLevel::FTS,
    );
    let msg = s.unwrap_err().to_string();
    assert!(msg.contains("positions[0] and [1]") && msg.contains("overlap"), "{msg}");
    // the hold policy changes nothing for a scene without overlaps: the same solve bit for bit
    let near = free_pair_suspension([2.0005, 0.0]);
    let held = dense_solver_with(params).solve(&near).unwrap();
    let plain = dense_solver_with(LubricationParameters::default()).solve(&near).unwrap();
    assert_eq!(held.velocities, plain.velocities);
    assert_eq!(held.angular_velocities, plain.angular_velocities);
}

fn free_pair_suspension(x: [f64; 2]) -> Suspension {
    let flow = LinearFlow::new([[0.3, 1.2], [-0.4, -0.3]]).unwrap();
    Suspension::new(1.0, 1.0, vec![[0.0, 0.0], x], vec![], vec![], Domain::Unbounded, flow, HydrodynamicLevel::FTS)
        .unwrap()
}

// ---------------------------------------------------------------------------------------------
// 7. Longer checks (#[ignore])
// ---------------------------------------------------------------------------------------------

#[test]
#[ignore]
fn block_csr_versus_faer_sparse_matvec_timing() {
    let (pos, lattice) = jittered_hex(120, 120, 0.5, 0.1, 0, 0.0, true, 31);
    let t0 = std::time::Instant::now();
    let m = LubricationMatrix::new(&pos, &Domain::Periodic(lattice), &LubricationParameters::default()).unwrap();
    let t_build = t0.elapsed();
    let t0 = std::time::Instant::now();
    let sp = m.to_sparse();
    let t_conv = t0.elapsed();
    let n = DOF * pos.len();
    let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
    let mut y = vec![0.0; n];
    let reps = 20;
    let t0 = std::time::Instant::now();
    for _ in 0..reps {
        m.mul_vec(&x, &mut y);
    }
    let t_bcsr = t0.elapsed() / reps;
    let xd = Mat::from_fn(n, 1, |i, _| x[i]);
    let mut yd = Mat::<f64>::zeros(n, 1);
    let t0 = std::time::Instant::now();
    for _ in 0..reps {
        faer::sparse::linalg::matmul::sparse_dense_matmul(
            yd.as_mut(),
            faer::Accum::Replace,
            sp.as_ref(),
            xd.as_ref(),
            1.0,
            faer::Par::Seq,
        );
    }
    let t_faer = t0.elapsed() / reps;
    let t0 = std::time::Instant::now();
    for _ in 0..reps {
        faer::sparse::linalg::matmul::sparse_dense_matmul(
            yd.as_mut(),
            faer::Accum::Replace,
            sp.as_ref(),
            xd.as_ref(),
            1.0,
            faer::Par::rayon(0),
        );
    }
    let t_faer_par = t0.elapsed() / reps;
    println!(
        "N = {}, {} pairs, {} blocks: build {t_build:?}, to_sparse {t_conv:?}; matvec block-CSR {t_bcsr:?}, faer CSC seq {t_faer:?}, faer CSC rayon {t_faer_par:?}",
        pos.len(),
        m.pair_count(),
        m.block_count()
    );
    for i in 0..n {
        assert!((y[i] - yd[(i, 0)]).abs() < 1e-9 * (1.0 + y[i].abs()));
    }
}

#[test]
fn grand_resistance_positive_definite_n100_many_seeds() {
    for seed in 0..5u64 {
        let (pos, _) = jittered_hex(10, 10, 0.7, 0.1, 10, 1e-6, false, 50 + seed);
        let s = suspension(pos, Domain::Unbounded, LinearFlow::quiescent(), 1.0, 1.0);
        let ev = eigenvalues(&scaled(&resistance_of(&s)));
        println!(
            "N = 100, φ = 0.7, seed {seed}: λ ∈ [{:.3e}, {:.3e}], cond {:.3e}",
            ev[0],
            ev[ev.len() - 1],
            ev[ev.len() - 1] / ev[0]
        );
        // measured 0.083–0.084 over the five seeds
        assert!(ev[0] > 0.04, "λ_min = {:e}", ev[0]);
    }
}

/// Build time of `LubricationMatrix::new` against the direct reference construction at
/// `c = 0.4` (N from `LUB_BENCH_N`, default 10⁴; repetitions from `LUB_BENCH_REPS`, default 5;
/// minimum over the repetitions, the variants interleaved).
#[test]
#[ignore]
fn near_field_build_timing() {
    use monolayer_sd::seeding::{seed, SeedOptions};
    let env = |k: &str, d: usize| std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d);
    let (n, reps) = (env("LUB_BENCH_N", 10_000), env("LUB_BENCH_REPS", 5));
    let (lattice, pos) = seed(&SeedOptions::new(n, 0.4, 1)).unwrap();
    let domain = Domain::Periodic(lattice);
    let params = LubricationParameters::default();
    let m = LubricationMatrix::new(&pos, &domain, &params).unwrap(); // tables built here
    let md = LubricationMatrix::new_direct(&pos, &domain, &params).unwrap();
    let diff = block_difference(&m, &md);
    println!(
        "N = {n}: {} pairs, {} blocks; fast vs direct: max block difference {diff:.2e}",
        m.pair_count(),
        m.block_count()
    );
    // measured 1.0e-14 at N = 10⁵ (docs/validation.md, "Matrix, search, images")
    assert!(diff < 1e-13, "pair-frame vs direct near field: {diff:e}");
    drop((m, md));
    let (mut t_search, mut t_new, mut t_direct) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for _ in 0..reps {
        let t0 = std::time::Instant::now();
        let pairs = near_pairs(&pos, &domain, params.cutoff());
        t_search = t_search.min(t0.elapsed().as_secs_f64());
        drop(pairs);
        let t0 = std::time::Instant::now();
        let m = LubricationMatrix::new(&pos, &domain, &params).unwrap();
        t_new = t_new.min(t0.elapsed().as_secs_f64());
        drop(m);
        let t0 = std::time::Instant::now();
        let m = LubricationMatrix::new_direct(&pos, &domain, &params).unwrap();
        t_direct = t_direct.min(t0.elapsed().as_secs_f64());
        drop(m);
    }
    println!(
        "min over {reps}: pair search {t_search:.4} s; LubricationMatrix::new {t_new:.4} s; new_direct {t_direct:.4} s \
         (same search; direct pairs, sorted assembly)"
    );
}
