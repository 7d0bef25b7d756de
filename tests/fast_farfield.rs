//! Matrix-free mesh far field (`farfield::fast`) against the dense quasi-2D Ewald matrix, and the
//! pieces it is built from: the A0/A1-assembled q2D kernel, the real-space Chebyshev table, the
//! lattice-basis independence and position updates. Big studies (N = 10³, 10⁴) are `#[ignore]`d:
//! `cargo test --release --test fast_farfield -- --ignored --nocapture`.

mod common;

use common::{positions_in, rel_err, Rng};
use monolayer_sd::farfield::ewald::{q2d_block, EwaldParameters};
use monolayer_sd::farfield::fast::{FarFieldScratch, FastFarField, FastParameters};
use monolayer_sd::farfield::kernel::pair_block;
use monolayer_sd::farfield::FarFieldMobility;
use monolayer_sd::lattice::Lattice;
use monolayer_sd::mesh::q2d::Q2dKernel;
use std::time::Instant;

/// A jittered square lattice of `n = k²` particles at area fraction `c` (never overlapping).
fn jittered(k: usize, c: f64, seed: u64) -> (Lattice, Vec<[f64; 2]>) {
    let n = k * k;
    let side = (n as f64 * std::f64::consts::PI / c).sqrt();
    let h = side / k as f64;
    let jit = 0.5 * (h - 2.05).max(0.0);
    let mut rng = Rng(seed);
    let mut pos = Vec::with_capacity(n);
    for i in 0..k {
        for j in 0..k {
            pos.push([
                (i as f64 + 0.5) * h + jit * (2.0 * rng.next_f64() - 1.0),
                (j as f64 + 0.5) * h + jit * (2.0 * rng.next_f64() - 1.0),
            ]);
        }
    }
    (Lattice::square(side).unwrap(), pos)
}

fn random_vector(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = Rng(seed);
    (0..n).map(|_| 2.0 * rng.next_f64() - 1.0).collect()
}

fn dense_apply(m: &faer::Mat<f64>, x: &[f64]) -> Vec<f64> {
    (0..m.nrows()).map(|i| (0..m.ncols()).map(|j| m[(i, j)] * x[j]).sum()).collect()
}

fn cell_with_area(kind: &str, area: f64) -> Lattice {
    let base = match kind {
        "square" => Lattice::new([1.0, 0.0], [0.0, 1.0]).unwrap(),
        // simple shear of a square cell, strain 0.37 (Lees–Edwards style)
        "sheared" => Lattice::new([1.0, 0.0], [0.37, 1.0]).unwrap(),
        // pure strain: stretched 1.8× along a 31.7° axis (Kraynik–Reinelt-like)
        _ => {
            let (s, c) = (31.7175f64.to_radians()).sin_cos();
            let st = |v: [f64; 2]| {
                let along = c * v[0] + s * v[1];
                let across = -s * v[0] + c * v[1];
                let (a, b) = (along * 1.8, across / 1.8);
                [c * a - s * b, s * a + c * b]
            };
            Lattice::new(st([1.0, 0.0]), st([0.0, 1.0])).unwrap()
        }
    };
    base.scaled((area / base.area()).sqrt())
}

#[test]
fn q2d_block_from_tabulated_a0_a1_matches_direct_kz_quadrature() {
    for &xi in &[0.2, 0.45, 1.0] {
        let kmax = 2.0 * xi * 40f64.sqrt();
        let kern = Q2dKernel::new(xi, kmax);
        let mut worst: f64 = 0.0;
        for &(kx, ky) in &[(0.013, 0.0), (0.05, -0.11), (0.3, 0.7), (1.1, -0.4), (-2.0, 1.3), (0.0, 3.9)] {
            let k = [kx * xi / 0.45, ky * xi / 0.45];
            if (k[0] * k[0] + k[1] * k[1]).sqrt() >= kmax {
                continue;
            }
            let (re, im) = q2d_block(k, xi);
            let (re2, im2) = kern.complex_block(k);
            let scale = re.iter().chain(&im).flatten().fold(0.0f64, |m, v| m.max(v.abs()));
            for q in 0..6 {
                for p in 0..6 {
                    let e = (re[q][p] - re2[q][p]).abs().max((im[q][p] - im2[q][p]).abs()) / scale;
                    worst = worst.max(e);
                    assert!(
                        e < 1e-12,
                        "ξ={xi} k={k:?} ({q},{p}): {} vs {} / {} vs {}",
                        re[q][p],
                        re2[q][p],
                        im[q][p],
                        im2[q][p]
                    );
                }
            }
        }
        println!("ξ = {xi}: max relative deviation of assembled q2D block {worst:.2e}");
    }
}

#[test]
fn real_space_table_interpolation_error() {
    let l = Lattice::square(40.0).unwrap();
    let pos = positions_in(&l, 20, 3);
    for (tol, xi) in [(1e-4, None), (1e-8, None), (1e-11, None), (1e-8, Some(0.45)), (1e-11, Some(1.0))] {
        let mut p = FastParameters::from_tolerance(tol);
        p.xi = xi;
        let ff = FastFarField::new(&pos, &l, p);
        let rc = ff.real_cutoff();
        let scale =
            pair_block([2.0, 0.0], &ff.exact_derivatives(2.0)).iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut worst: f64 = 0.0;
        for i in 0..=400 {
            let r = 2.0 + (rc - 2.0) * i as f64 / 400.0;
            let x = [r * 0.6, r * 0.8];
            let a = pair_block(x, &ff.table_derivatives(r));
            let b = pair_block(x, &ff.exact_derivatives(r));
            for q in 0..6 {
                for p in 0..6 {
                    worst = worst.max((a[q][p] - b[q][p]).abs() / scale);
                }
            }
        }
        println!(
            "tol {tol:.0e}: ξ = {:.3}, r_c = {rc:.2}, table error (max |Δblock| / max|block(2a)|) {worst:.2e}",
            ff.xi()
        );
        // the f32 store's table is matched to its rounding (6e-8): far below, not at round-off
        let bound = if tol >= monolayer_sd::farfield::fast::SINGLE_PRECISION_TOLERANCE { 1e-9 } else { 1e-12 };
        assert!(worst < bound, "table error {worst:e}");
    }
}

#[test]
fn pair_blocks_are_reciprocal() {
    let l = Lattice::square(40.0).unwrap();
    let ff = FastFarField::new(&positions_in(&l, 4, 1), &l, FastParameters::from_tolerance(1e-6));
    for x in [[2.3f64, 0.4], [-3.1, 5.0], [0.0, -7.7]] {
        let d = ff.table_derivatives((x[0] * x[0] + x[1] * x[1]).sqrt());
        let a = pair_block(x, &d);
        let b = pair_block([-x[0], -x[1]], &d);
        for q in 0..6 {
            for p in 0..6 {
                assert!((a[q][p] - b[p][q]).abs() < 1e-15, "M(−x) ≠ M(x)ᵀ at ({q},{p})");
            }
        }
    }
}

#[test]
fn mesh_far_field_matches_dense_on_periodic_configurations() {
    let c = 0.3;
    println!(
        "{:>8} {:>5} {:>8} {:>10} {:>6} {:>7} {:>7} {:>10} {:>6}",
        "cell", "N", "tol", "achieved", "ξ", "r_c", "k_max", "mesh", "w"
    );
    for (kind, n) in [("square", 64), ("sheared", 48), ("strained", 56)] {
        let area = n as f64 * std::f64::consts::PI / c;
        let l = cell_with_area(kind, area);
        let pos = positions_in(&l, n, 11 + n as u64);
        let dense = FarFieldMobility::periodic(&pos, &l, EwaldParameters::for_lattice(&l)).into_matrix();
        let x = random_vector(6 * n, 5);
        let reference = dense_apply(&dense, &x);
        for tol in [1e-3, 1e-5, 1e-7] {
            let ff = FastFarField::new(&pos, &l, FastParameters::from_tolerance(tol));
            let mut y = vec![0.0; 6 * n];
            ff.apply(&x, &mut y);
            let e = rel_err(&y, &reference);
            let rp = ff.resolved();
            println!(
                "{kind:>8} {n:>5} {tol:>8.0e} {e:>10.2e} {:>6.3} {:>7.2} {:>7.3} {:>10} {:>6}",
                rp.xi,
                rp.real_cutoff,
                rp.wave_cutoff,
                format!("{}x{}", rp.mesh[0], rp.mesh[1]),
                rp.window_width
            );
            assert!(e <= tol, "{kind}: tol {tol:e} achieved {e:e}");
        }
    }
}

#[test]
fn result_does_not_depend_on_the_lattice_basis() {
    let n = 80;
    let l = cell_with_area("sheared", n as f64 * std::f64::consts::PI / 0.3);
    let (b1, b2) = l.basis();
    // B·U with U = [[2, 1], [3, 2]] (det 1)
    let l2 = Lattice::new(
        [2.0 * b1[0] + 3.0 * b2[0], 2.0 * b1[1] + 3.0 * b2[1]],
        [b1[0] + 2.0 * b2[0], b1[1] + 2.0 * b2[1]],
    )
    .unwrap();
    assert!(l.same_lattice_as(&l2, 1e-9));
    let pos = positions_in(&l, n, 21);
    // the same particles, some shifted by lattice vectors
    let pos2: Vec<[f64; 2]> = pos
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let v = l2.vector((i % 3) as i64 - 1, (i % 5) as i64 - 2);
            [p[0] + v[0], p[1] + v[1]]
        })
        .collect();
    let x = random_vector(6 * n, 9);
    let p = FastParameters::from_tolerance(1e-8);
    let (mut y1, mut y2) = (vec![0.0; 6 * n], vec![0.0; 6 * n]);
    FastFarField::new(&pos, &l, p.clone()).apply(&x, &mut y1);
    FastFarField::new(&pos2, &l2, p).apply(&x, &mut y2);
    let e = rel_err(&y2, &y1);
    println!("basis B vs B·U (and shifted images): relative difference {e:.2e}");
    assert!(e < 1e-12, "{e:e}");
}

#[test]
fn position_updates_match_a_fresh_operator() {
    // the f32 store (tol 1e-6) and the f64 one (1e-7)
    for tol in [1e-6, 1e-7] {
        position_updates_match_a_fresh_operator_at(tol);
    }
}

/// The bound on the relative difference of two operators holding the same pair images in
/// another order: round-off of the real-space sums, `f64` below the single-precision tolerance,
/// `f32` (its sums included) from it on.
fn reordering_bound(tol: f64) -> f64 {
    if tol >= monolayer_sd::farfield::fast::SINGLE_PRECISION_TOLERANCE {
        1e-7
    } else {
        1e-13
    }
}

fn position_updates_match_a_fresh_operator_at(tol: f64) {
    let n = 100;
    let l = cell_with_area("square", n as f64 * std::f64::consts::PI / 0.3);
    let mut pos = positions_in(&l, n, 31);
    let p = FastParameters::from_tolerance(tol);
    let mut ff = FastFarField::new(&pos, &l, p.clone());
    let x = random_vector(6 * n, 2);
    let mut rng = Rng(77);
    let l_sheared = cell_with_area("sheared", l.area());
    for step in 0..3 {
        for q in pos.iter_mut() {
            q[0] += 0.1 * (rng.next_f64() - 0.5);
            q[1] += 0.1 * (rng.next_f64() - 0.5);
        }
        let cell = if step == 2 { l_sheared } else { l };
        ff.update_positions(&pos, &cell);
        let fresh = FastFarField::new(&pos, &cell, p.clone());
        let (mut y1, mut y2) = (vec![0.0; 6 * n], vec![0.0; 6 * n]);
        ff.apply(&x, &mut y1);
        fresh.apply(&x, &mut y2);
        let e = rel_err(&y1, &y2);
        println!("tol {tol:.0e} step {step}: kept list against a fresh operator {e:.1e}");
        assert!(e < reordering_bound(tol), "step {step}: {e:e}");
    }
    // two small moves reuse the list; the change of cell rebuilds it
    assert_eq!(ff.neighbour_list_builds(), 2);
}

/// Skin 0 keeps no neighbour list (the pairs within `r_c` are searched and written afresh at
/// every update, without a candidate list): the same pair images and the same operator as with
/// a list, before and after a move and a change of cell.
#[test]
fn no_skin_gives_the_same_operator_as_a_kept_list() {
    for tol in [1e-4, 1e-7] {
        no_skin_gives_the_same_operator_as_a_kept_list_at(tol);
    }
}

fn no_skin_gives_the_same_operator_as_a_kept_list_at(tol: f64) {
    let n = 150;
    let l = cell_with_area("square", n as f64 * std::f64::consts::PI / 0.4);
    let mut pos = positions_in(&l, n, 17);
    let with_list = FastParameters::from_tolerance(tol);
    let mut no_list = with_list.clone();
    no_list.skin = 0.0;
    let mut a = FastFarField::new(&pos, &l, with_list);
    let mut b = FastFarField::new(&pos, &l, no_list);
    let x = random_vector(6 * n, 9);
    let mut rng = Rng(5);
    for step in 0..3 {
        if step > 0 {
            for q in pos.iter_mut() {
                q[0] += 0.2 * (rng.next_f64() - 0.5);
                q[1] += 0.2 * (rng.next_f64() - 0.5);
            }
            let cell = if step == 2 { cell_with_area("sheared", l.area()) } else { l };
            a.update_positions(&pos, &cell);
            b.update_positions(&pos, &cell);
        }
        assert_eq!(a.neighbour_count(), b.neighbour_count(), "step {step}: the same pair images");
        let (mut ya, mut yb) = (vec![0.0; 6 * n], vec![0.0; 6 * n]);
        a.apply(&x, &mut ya);
        b.apply(&x, &mut yb);
        let e = rel_err(&ya, &yb);
        println!("tol {tol:.0e} step {step}: no list against a kept list {e:.1e}");
        assert!(e < reordering_bound(tol), "step {step}: {e:e}");
    }
    assert_eq!(b.neighbour_list_builds(), 3, "skin 0: a fresh search at every update");
}

/// The neighbour list follows a cell sheared with the particles (Lees–Edwards: every image moves
/// with the flow) and particles wrapped back into the cell, without a rebuild, and the operator
/// equals a fresh one; a shear beyond what the skin covers rebuilds it.
#[test]
fn neighbour_list_follows_a_shearing_cell_and_wrapped_particles() {
    for tol in [1e-6, 1e-7] {
        neighbour_list_follows_a_shearing_cell_and_wrapped_particles_at(tol);
    }
}

fn neighbour_list_follows_a_shearing_cell_and_wrapped_particles_at(tol: f64) {
    let n = 200;
    let l0 = cell_with_area("square", n as f64 * std::f64::consts::PI / 0.4);
    let (b1, b2) = l0.basis();
    // built from positions half a cell off the fundamental one: wrapping moves most of them
    let pos0: Vec<[f64; 2]> =
        positions_in(&l0, n, 41).iter().map(|q| [q[0] + 0.5 * (b1[0] + b2[0]), q[1] + 0.5 * (b1[1] + b2[1])]).collect();
    let p = FastParameters::from_tolerance(tol);
    let mut ff = FastFarField::new(&pos0, &l0, p.clone());
    let x = random_vector(6 * n, 5);
    let mut rng = Rng(3);
    let mut wrapped = 0;
    for gamma in [0.01, 0.02, 0.04, 0.5] {
        // simple shear x += γy of the cell and the particles, a small jitter, then every particle
        // wrapped into the sheared cell
        let l = Lattice::new(b1, [b2[0] + gamma * b2[1], b2[1]]).unwrap();
        let pos: Vec<[f64; 2]> = pos0
            .iter()
            .map(|q| {
                let y = [q[0] + gamma * q[1] + 0.02 * (rng.next_f64() - 0.5), q[1] + 0.02 * (rng.next_f64() - 0.5)];
                let s = l.fractional(y);
                let w = l.cartesian([s[0] - s[0].floor(), s[1] - s[1].floor()]);
                if (w[0] - y[0]).abs() + (w[1] - y[1]).abs() > 1e-9 {
                    wrapped += 1;
                }
                w
            })
            .collect();
        ff.update_positions(&pos, &l);
        let fresh = FastFarField::new(&pos, &l, p.clone());
        assert_eq!(ff.neighbour_count(), fresh.neighbour_count(), "γ = {gamma}: the same pair images");
        let (mut y1, mut y2) = (vec![0.0; 6 * n], vec![0.0; 6 * n]);
        ff.apply(&x, &mut y1);
        fresh.apply(&x, &mut y2);
        let e = rel_err(&y1, &y2);
        println!("tol {tol:.0e} γ = {gamma}: kept list against a fresh operator {e:.1e}");
        assert!(e < reordering_bound(tol), "γ = {gamma}: {e:e}");
        let expected = if gamma < 0.1 { 1 } else { 2 };
        assert_eq!(ff.neighbour_list_builds(), expected, "γ = {gamma}");
    }
    assert!(wrapped > n, "the test wraps particles ({wrapped})");
}

/// The real-space cut-off rule of `FastParameters::resolve` leaves a truncation error well
/// inside the tolerance's budget: `M∞ x` at the rule's `r_c` against the same far field (same ξ,
/// mesh, window) at `r_c + 4` (truncation ≈ 1e-5 of the rule's), random monolayers at c = 0.2
/// and 0.4. Measured 0.03–0.07 ε (docs/performance.md "The real-space
/// cut-off"); the bound 0.1 ε fails if the rule is loosened by ~0.5 a.
#[test]
fn real_space_cutoff_truncation_within_budget() {
    let n = 1500;
    for c in [0.2, 0.4] {
        let (l, pos) = random_monolayer(n, c, 11);
        let x = random_vector(6 * n, 3);
        for tol in [1e-3, 1e-5, 1e-7] {
            let rule = FastParameters::from_tolerance(tol);
            let ff = FastFarField::new(&pos, &l, rule.clone());
            let rc = ff.resolved().real_cutoff;
            let mut wide = rule.clone();
            wide.real_cutoff = Some(rc + 4.0);
            let reference = FastFarField::new(&pos, &l, wide);
            assert_eq!(reference.resolved().mesh, ff.resolved().mesh);
            let (mut y, mut yr) = (vec![0.0; 6 * n], vec![0.0; 6 * n]);
            ff.apply(&x, &mut y);
            reference.apply(&x, &mut yr);
            let e = rel_err(&y, &yr);
            println!("c {c} tol {tol:.0e}: r_c {rc:.2}, truncation {e:.2e} = {:.3} tol", e / tol);
            assert!(e <= 0.1 * tol, "c {c}, tol {tol:e}: real-space truncation {e:e} at r_c = {rc}");
        }
    }
}

/// The accuracy table of docs/validation.md ("Fast far field"): the achieved relative error of
/// `M∞x` at each requested tolerance, within a factor 3 of the value the document quotes (and
/// never above the tolerance).
#[test]
fn tolerance_sweep_against_dense() {
    const DOCUMENTED: [(f64, f64); 9] = [
        (1e-2, 3.27e-3),
        (1e-3, 4.65e-4),
        (1e-4, 1.45e-5),
        (1e-5, 1.33e-6),
        (1e-6, 1.79e-7),
        (1e-7, 2.32e-8),
        (1e-8, 7.37e-10),
        (1e-9, 6.71e-11),
        (1e-10, 7.55e-12),
    ];
    let c = 0.4;
    let n = 150;
    let l = cell_with_area("strained", n as f64 * std::f64::consts::PI / c);
    let pos = positions_in(&l, n, 5);
    let dense = FarFieldMobility::periodic(&pos, &l, EwaldParameters::for_lattice(&l)).into_matrix();
    let x = random_vector(6 * n, 5);
    let reference = dense_apply(&dense, &x);
    println!("{:>8} {:>10} {:>6} {:>7} {:>10} {:>4}", "tol", "achieved", "ξ", "r_c", "mesh", "w");
    for (tol, documented) in DOCUMENTED {
        let ff = FastFarField::new(&pos, &l, FastParameters::from_tolerance(tol));
        let mut y = vec![0.0; 6 * n];
        ff.apply(&x, &mut y);
        let e = rel_err(&y, &reference);
        let rp = ff.resolved();
        println!(
            "{tol:>8.0e} {e:>10.2e} {:>6.3} {:>7.2} {:>10} {:>4}",
            rp.xi,
            rp.real_cutoff,
            format!("{}x{}", rp.mesh[0], rp.mesh[1]),
            rp.window_width
        );
        assert!(e <= tol, "tol {tol:e}: {e:e}");
        assert!(
            e < 3.0 * documented && e > documented / 3.0,
            "tol {tol:e}: {e:e} against the documented {documented:e}"
        );
    }
}

fn time_apply(ff: &FastFarField, x: &[f64], reps: usize) -> f64 {
    // best of `reps` (the machine is shared), in reused buffers
    let mut y = vec![0.0; x.len()];
    let mut scratch = FarFieldScratch::default();
    ff.apply_with(x, &mut y, &mut scratch);
    (0..reps)
        .map(|_| {
            let t0 = Instant::now();
            ff.apply_with(x, &mut y, &mut scratch);
            t0.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Apply time and error against tolerance at N = 1024 and 10⁴ (c = 0.4). Ignored: a timing and
/// error study that asserts nothing, ≈ 16 s (the dense N = 1024 reference adds ~10 min).
#[test]
#[ignore]
fn large_systems_timing_and_error() {
    // the dense N = 1024 reference takes ~10 min on 2 busy cores: opt in with FAST_FF_DENSE=1
    let dense_ok = std::env::var("FAST_FF_DENSE").is_ok();
    for (k, check_dense) in [(32usize, dense_ok), (100, false)] {
        let (l, pos) = jittered(k, 0.4, 3);
        let n = pos.len();
        let x = random_vector(6 * n, 1);
        let reference = if check_dense {
            let t0 = Instant::now();
            let dense = FarFieldMobility::periodic(&pos, &l, EwaldParameters::for_lattice(&l)).into_matrix();
            println!("N = {n}: dense matrix built in {:.1} s", t0.elapsed().as_secs_f64());
            dense_apply(&dense, &x)
        } else {
            let ff = FastFarField::new(&pos, &l, FastParameters::from_tolerance(1e-11));
            let mut y = vec![0.0; 6 * n];
            ff.apply(&x, &mut y);
            y
        };
        for tol in [1e-3, 1e-5, 1e-7, 1e-9] {
            let ff = FastFarField::new(&pos, &l, FastParameters::from_tolerance(tol));
            let t = time_apply(&ff, &x, 5);
            let mut y = vec![0.0; 6 * n];
            let tm = ff.apply_with(&x, &mut y, &mut FarFieldScratch::default());
            let e = rel_err(&y, &reference);
            let rp = ff.resolved();
            println!(
                "N = {n:>6} tol {tol:.0e}: err {e:.2e} ({}) | apply {:.2} ms (real {:.2}, spread {:.2}, fft {:.2}, mult {:.2}, interp {:.2}) | setup {:.2} s | ξ {:.3} r_c {:.2} mesh {}x{} w {} pairs {} modes {}",
                if check_dense { "vs dense" } else { "vs tol 1e-11" },
                1e3 * t,
                1e3 * tm.real,
                1e3 * tm.mesh.spread,
                1e3 * tm.mesh.fft,
                1e3 * tm.mesh.multiply,
                1e3 * tm.mesh.interpolate,
                ff.setup_time(),
                rp.xi,
                rp.real_cutoff,
                rp.mesh[0],
                rp.mesh[1],
                rp.window_width,
                ff.neighbour_count(),
                ff.mode_count()
            );
        }
    }
}

/// Cost balance of ξ and the oversampling σ at N = 10⁴, c = 0.4 (used to set `XI_REFERENCE`).
/// Ignored: a timing study that asserts nothing, ≈ 45 s.
#[test]
#[ignore]
fn xi_and_oversampling_balance() {
    let (l, pos) = jittered(100, 0.4, 3);
    let n = pos.len();
    let x = random_vector(6 * n, 1);
    let ff = FastFarField::new(&pos, &l, FastParameters::from_tolerance(1e-11));
    let mut reference = vec![0.0; 6 * n];
    ff.apply(&x, &mut reference);
    for tol in [1e-4, 1e-7] {
        for sigma in [1.5, 2.0] {
            for xi in [0.3, 0.35, 0.4, 0.45, 0.5] {
                let mut p = FastParameters::from_tolerance(tol).with_xi(xi);
                p.oversampling = sigma;
                let ff = FastFarField::new(&pos, &l, p);
                let mut y = vec![0.0; 6 * n];
                let mut best = f64::INFINITY;
                let mut split = (0.0, 0.0);
                let mut scratch = FarFieldScratch::default();
                for _ in 0..4 {
                    let t = ff.apply_with(&x, &mut y, &mut scratch);
                    if t.total < best {
                        best = t.total;
                        split = (t.real, t.mesh.fft);
                    }
                }
                let e = rel_err(&y, &reference);
                let rp = ff.resolved();
                println!(
                    "tol {tol:.0e} σ {sigma} ξ {xi:.2}: err {e:.2e} apply {:.1} ms (real {:.1}, fft {:.1}) setup {:.2} s mesh {}x{} w {} pairs {}",
                    1e3 * best,
                    1e3 * split.0,
                    1e3 * split.1,
                    ff.setup_time(),
                    rp.mesh[0],
                    rp.mesh[1],
                    rp.window_width,
                    ff.neighbour_count()
                );
            }
        }
    }
}

/// Random sequential addition of `n` non-overlapping spheres (gap ≥ 0.05a) in a square periodic
/// cell at area fraction `c`, with a cell grid (fast for N = 10⁵).
fn random_monolayer(n: usize, c: f64, seed: u64) -> (Lattice, Vec<[f64; 2]>) {
    let side = (n as f64 * std::f64::consts::PI / c).sqrt();
    let nc = (side / 2.05).floor() as usize;
    let h = side / nc as f64;
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); nc * nc];
    let mut rng = Rng(seed);
    let mut out: Vec<[f64; 2]> = Vec::with_capacity(n);
    while out.len() < n {
        let p = [side * rng.next_f64(), side * rng.next_f64()];
        let (ci, cj) = (((p[0] / h) as usize).min(nc - 1), ((p[1] / h) as usize).min(nc - 1));
        let mut ok = true;
        'outer: for di in [nc - 1, 0, 1] {
            for dj in [nc - 1, 0, 1] {
                for &q in &grid[((ci + di) % nc) * nc + (cj + dj) % nc] {
                    let q = out[q as usize];
                    let mut d = [p[0] - q[0], p[1] - q[1]];
                    for v in d.iter_mut() {
                        *v -= side * (*v / side).round();
                    }
                    if d[0] * d[0] + d[1] * d[1] <= 2.05 * 2.05 {
                        ok = false;
                        break 'outer;
                    }
                }
            }
        }
        if ok {
            grid[ci * nc + cj].push(out.len() as u32);
            out.push(p);
        }
    }
    (Lattice::square(side).unwrap(), out)
}

fn vm_hwm_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM")).and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// Timing report for one configuration (one process, so VmHWM is meaningful):
/// `FF_N` (default 10⁴), `FF_TOL` (default 3e-5), `FF_REPS` (default 15), `FF_C` (area fraction of
/// the random monolayer, default 0.4);
/// `FF_XI`, `FF_RC`, `FF_KMAX`, `FF_W`, `FF_SKIN`, `FF_SIGMA`, `FF_MESH` (`M1xM2`) override ξ, the
/// real- and wave-space cut-offs, the window width, the skin, the oversampling and the mesh; `FF_TOL_REF=1` also
/// reports the relative error of `M∞ x` against the same far field at tol 1e-11 (built after
/// the timings, so VmHWM stays the operator's own); `FF_REF=file` writes `M∞ x` to `file`, or,
/// when it exists (written by another build), prints the difference from it. Ignored: a
/// measuring tool driven by those variables that asserts nothing, ≈ 5 s at its defaults.
#[test]
#[ignore]
fn perf_report() {
    let env = |k: &str, d: f64| std::env::var(k).ok().and_then(|v| v.parse::<f64>().ok()).unwrap_or(d);
    let n = env("FF_N", 1e4) as usize;
    let tol = env("FF_TOL", 3e-5);
    let reps = env("FF_REPS", 15.0) as usize;
    let (l, pos) = random_monolayer(n, env("FF_C", 0.4), 7);
    let x = random_vector(6 * n, 1);
    let hwm0 = vm_hwm_mb();
    let mut params = FastParameters::from_tolerance(tol);
    if let Ok(xi) = std::env::var("FF_XI") {
        params = params.with_xi(xi.parse().unwrap());
    }
    if let Ok(v) = std::env::var("FF_RC") {
        params.real_cutoff = Some(v.parse().unwrap());
    }
    if let Ok(v) = std::env::var("FF_KMAX") {
        params.wave_cutoff = Some(v.parse().unwrap());
    }
    if let Ok(v) = std::env::var("FF_W") {
        params.window_width = Some(v.parse().unwrap());
    }
    params.skin = env("FF_SKIN", params.skin);
    params.oversampling = env("FF_SIGMA", params.oversampling);
    if let Ok(m) = std::env::var("FF_MESH") {
        let m: Vec<usize> = m.split('x').map(|v| v.parse().unwrap()).collect();
        params = params.with_mesh([m[0], m[1]]);
    }
    let mut setups = Vec::new();
    let mut ff = FastFarField::new(&pos, &l, params.clone());
    setups.push(ff.setup_time());
    for _ in 0..2 {
        drop(ff);
        ff = FastFarField::new(&pos, &l, params.clone());
        setups.push(ff.setup_time());
    }
    let t0 = Instant::now();
    ff.update_positions(&pos, &l);
    let upd = t0.elapsed().as_secs_f64();
    let mut y = vec![0.0; 6 * n];
    let mut scratch = FarFieldScratch::default();
    let mut tot = Vec::new();
    // per-component minima over the repetitions (robust on a shared machine)
    let mut best = ff.apply_with(&x, &mut y, &mut scratch);
    for _ in 0..reps {
        let t0 = Instant::now();
        let tm = ff.apply_with(&x, &mut y, &mut scratch);
        let t = t0.elapsed().as_secs_f64();
        best.real = best.real.min(tm.real);
        best.mesh.spread = best.mesh.spread.min(tm.mesh.spread);
        best.mesh.fft = best.mesh.fft.min(tm.mesh.fft);
        best.mesh.multiply = best.mesh.multiply.min(tm.mesh.multiply);
        best.mesh.interpolate = best.mesh.interpolate.min(tm.mesh.interpolate);
        tot.push(t);
    }
    best.total = best.real + best.mesh.spread + best.mesh.fft + best.mesh.multiply + best.mesh.interpolate;
    tot.sort_by(f64::total_cmp);
    let rp = *ff.resolved();
    let setup_min = setups.iter().cloned().fold(f64::INFINITY, f64::min);
    println!(
        "PERF N={n} tol={tol:.0e}: setup {:.3} s (min of {:?}) update {:.3} s | apply min {:.2} med {:.2} ms | component minima: sum {:.2} real {:.2} spread {:.2} fft {:.2} mult {:.2} interp {:.2} ms | apply/fft {:.2} | VmHWM {:.0} MB (before ff {:.0}) | ξ {:.3} r_c {:.2} mesh {}x{} w {} pairs {} | checksum {:.12e}",
        setup_min,
        setups.iter().map(|s| (s * 1e3).round() / 1e3).collect::<Vec<_>>(),
        upd,
        1e3 * tot[0],
        1e3 * tot[tot.len() / 2],
        1e3 * best.total,
        1e3 * best.real,
        1e3 * best.mesh.spread,
        1e3 * best.mesh.fft,
        1e3 * best.mesh.multiply,
        1e3 * best.mesh.interpolate,
        best.total / best.mesh.fft,
        vm_hwm_mb(),
        hwm0,
        rp.xi,
        rp.real_cutoff,
        rp.mesh[0],
        rp.mesh[1],
        rp.window_width,
        ff.neighbour_count(),
        y.iter().map(|v| v * v).sum::<f64>().sqrt()
    );
    if std::env::var("FF_TOL_REF").is_ok() {
        drop(ff);
        let reference = FastFarField::new(&pos, &l, FastParameters::from_tolerance(1e-11));
        let mut yr = vec![0.0; 6 * n];
        reference.apply(&x, &mut yr);
        println!("ERROR N={n} tol={tol:.0e} ξ {:.3}: {:.2e} against tol 1e-11", rp.xi, rel_err(&y, &yr));
    }
    // FF_REF=file: the first run writes `y` there, a later one (another build) compares with it
    if let Ok(path) = std::env::var("FF_REF") {
        match std::fs::read(&path) {
            Ok(bytes) => {
                let r: Vec<f64> = bytes.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().unwrap())).collect();
                assert_eq!(r.len(), y.len(), "reference of another size");
                let ymax = r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let dmax = y.iter().zip(&r).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                let d2 = y.iter().zip(&r).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
                let r2 = r.iter().map(|v| v * v).sum::<f64>().sqrt();
                println!("AGAINST {path}: max |Δy| / max |y| {:.2e}, ‖Δy‖ / ‖y‖ {:.2e}", dmax / ymax, d2 / r2);
            }
            Err(_) => std::fs::write(&path, y.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>()).unwrap(),
        }
    }
}
