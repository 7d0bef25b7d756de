//! The lubrication matrix R_nf of many spheres (theory.md §5): the pair search and its skin,
//! block storage and products, periodic images, the Schur factor variants, the cut-off and
//! min-gap limits, and the overlap error.

mod common;

use common::*;
use faer::Mat;
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lattice::Lattice;
use monolayer_sd::lubrication::pair::{cutoff_truncation_error, near_field_pair, single_sphere_resistance_diagonal};
use monolayer_sd::lubrication::{
    near_pairs, overlapping_pairs, LubricationMatrix, LubricationParameters, NearPairList, OverlapPolicy,
    DEFAULT_CUTOFF, DEFAULT_MIN_GAP,
};
use monolayer_sd::sector::DOF;
use monolayer_sd::solver::dense::dense_solver_with;
use monolayer_sd::solver::force_form::RigidNearField;
use monolayer_sd::solver::schur::{
    CholeskyOptions, FactorLayout, NearFieldSchur, SchurBlocks, SchurCache, SchurSolver,
};
use monolayer_sd::solver::HydrodynamicSolver;
use monolayer_sd::system::Domain;
use monolayer_sd::system::{HydrodynamicLevel, Suspension};
use std::f64::consts::PI;

// ---------------------------------------------------------------------------------------------
// 1. The matrix: pair search, storage, products, periodic images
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
        let pos = positions_apart(&l, n, 2.05, 9);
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
    let pos = positions_apart(&lat, n, 2.02, 11);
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
        let pos0 = positions_apart(&lat0, n, 2.05, 40 + k as u64);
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
    let pos = positions_apart(&lat, n, 2.02, 29);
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
        let pos = positions_apart(&l, n, 2.1, 7);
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
// 2. Overlaps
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
// 3. Large matrices: the block store against faer's sparse one, and the build time
// ---------------------------------------------------------------------------------------------

/// The block-CSR product of the near-field matrix of 14 400 spheres (φ = 0.5, periodic) agrees
/// with faer's sparse (CSC) product of the same matrix to 1e-9; the build, conversion and
/// product times are printed (docs/validation.md, "Storage timing"), not asserted. ≈ 6 s.
#[test]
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

/// Build time of `LubricationMatrix::new` against the direct reference construction at
/// `c = 0.4` (N from `LUB_BENCH_N`, default 10⁴; repetitions from `LUB_BENCH_REPS`, default 5;
/// minimum over the repetitions, the variants interleaved). Ignored: a timing study, ≈ 15 s at
/// the default N = 10⁴ and minutes at 10⁵; its accuracy check runs in the suite at small N
/// (`fast_matrix_matches_the_direct_construction`).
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
