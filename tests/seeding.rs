//! Starting configurations: random (RSA, compression) and regular (hexagonal, square) monolayers.

use monolayer_sd::geometry::pairs_within;
use monolayer_sd::lattice::Lattice;
use monolayer_sd::scene::Scene;
use monolayer_sd::seeding::lattices::{hexagonal, square};
use monolayer_sd::seeding::rng::splitmix64;
use monolayer_sd::seeding::{
    seed, seed_in, Rng, SeedMethod, SeedOptions, DEFAULT_MIN_GAP, HEXAGONAL_CLOSE_PACKING, RSA_MAX_AREA_FRACTION,
};
use monolayer_sd::structure::bond_order;
use std::f64::consts::PI;
use std::path::Path;
use std::time::Instant;

/// Smallest centre distance over all pairs, by brute force over minimum images (the minimum
/// image is the closest, so no other image can overlap if it does not).
fn min_distance_brute(lattice: &Lattice, x: &[[f64; 2]]) -> f64 {
    let mut m = f64::INFINITY;
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            let d = lattice.minimum_image([x[j][0] - x[i][0], x[j][1] - x[i][1]]);
            m = m.min((d[0] * d[0] + d[1] * d[1]).sqrt());
        }
    }
    m
}

fn area_fraction(lattice: &Lattice, n: usize) -> f64 {
    n as f64 * PI / lattice.area()
}

/// Every position inside the cell B·[0, 1)².
fn inside_cell(lattice: &Lattice, x: &[[f64; 2]]) -> bool {
    x.iter().all(|&p| {
        let s = lattice.fractional(p);
        (0.0..1.0 + 1e-12).contains(&s[0]) && (0.0..1.0 + 1e-12).contains(&s[1]) && s[0] >= -1e-12
    })
}

fn contact(gap: f64) -> f64 {
    2.0 * (1.0 + gap)
}

fn opts(n: usize, c: f64, seed: u64, method: SeedMethod) -> SeedOptions {
    SeedOptions { method, ..SeedOptions::new(n, c, seed) }
}

#[test]
fn rng_matches_the_reference_streams() {
    // Blackman & Vigna's reference xoshiro256** from the state {1, 2, 3, 4}
    let mut r = Rng::from_state([1, 2, 3, 4]);
    let expect = [
        11520,
        0,
        1509978240,
        1215971899390074240,
        1216172134540287360,
        607988272756665600,
        16172922978634559625,
        8476171486693032832,
        10595114339597558777,
        2904607092377533576,
    ];
    for e in expect {
        assert_eq!(r.next_u64(), e);
    }
    // SplitMix64 from 1234567 (Vigna's splitmix64.c)
    let mut s = 1234567u64;
    for e in [6457827717110365317, 3203168211198807973, 9817491932198370423, 4593380528125082431, 16408922859458223821]
    {
        assert_eq!(splitmix64(&mut s), e);
    }
    // uniform in [0, 1) with mean 1/2
    let mut r = Rng::seed_from_u64(7);
    let u: Vec<f64> = (0..100_000).map(|_| r.uniform()).collect();
    assert!(u.iter().all(|&v| (0.0..1.0).contains(&v)));
    let mean = u.iter().sum::<f64>() / u.len() as f64;
    assert!((mean - 0.5).abs() < 0.005, "mean {mean}");
}

#[test]
fn rsa_small_systems_have_no_overlaps_exact_n_and_area_fraction() {
    for (n, c) in [(1, 0.1), (2, 0.3), (7, 0.4), (50, 0.3), (300, 0.45), (800, 0.5)] {
        let (lat, x) = seed(&opts(n, c, 11, SeedMethod::RandomSequentialAddition)).unwrap();
        assert_eq!(x.len(), n);
        assert!((area_fraction(&lat, n) - c).abs() < 1e-12 * c);
        assert!(inside_cell(&lat, &x));
        if n > 1 {
            let m = min_distance_brute(&lat, &x);
            assert!(m >= contact(DEFAULT_MIN_GAP), "n = {n}, c = {c}: min distance {m}");
        }
        assert!(lat.shortest_vector() >= contact(DEFAULT_MIN_GAP));
    }
}

#[test]
fn same_seed_same_output_and_different_seeds_differ() {
    for method in [SeedMethod::RandomSequentialAddition, SeedMethod::Compression] {
        let c = if method == SeedMethod::Compression { 0.7 } else { 0.4 };
        let a = seed(&opts(200, c, 42, method)).unwrap();
        let b = seed(&opts(200, c, 42, method)).unwrap();
        let d = seed(&opts(200, c, 43, method)).unwrap();
        assert_eq!(a, b, "{method:?} not reproducible");
        assert_eq!(a.0, d.0);
        let same = a.1.iter().zip(&d.1).filter(|(p, q)| p == q).count();
        assert_eq!(same, 0, "{method:?}: seeds 42 and 43 share {same} positions");
    }
}

#[test]
fn rsa_refuses_beyond_half_and_points_to_compression() {
    assert!(seed(&opts(1000, RSA_MAX_AREA_FRACTION, 1, SeedMethod::RandomSequentialAddition)).is_ok());
    for c in [0.51, 0.55, 0.6] {
        let e = seed(&opts(1000, c, 1, SeedMethod::RandomSequentialAddition)).unwrap_err();
        assert_eq!(e.what, "seeding.area_fraction");
        assert!(e.why.contains("Compression") && e.why.contains("0.547"), "{}", e.why);
    }
    // the gap counts: c = 0.5 with a 1 % gap is effectively 0.51
    let o = SeedOptions { min_gap: 0.01, ..opts(100, 0.5, 1, SeedMethod::RandomSequentialAddition) };
    assert!(seed(&o).is_err());
    // the default method switches to compression above 0.5
    assert_eq!(SeedOptions::new(10, 0.5, 0).method, SeedMethod::RandomSequentialAddition);
    assert_eq!(SeedOptions::new(10, 0.6, 0).method, SeedMethod::Compression);
}

#[test]
fn compression_to_075_is_amorphous_and_has_no_overlaps() {
    let t = Instant::now();
    let (lat, x) = seed(&opts(1000, 0.75, 5, SeedMethod::Compression)).unwrap();
    let elapsed = t.elapsed();
    assert_eq!(x.len(), 1000);
    assert!((area_fraction(&lat, 1000) - 0.75).abs() < 1e-12);
    assert!(inside_cell(&lat, &x));
    let m = min_distance_brute(&lat, &x);
    assert!(m >= contact(DEFAULT_MIN_GAP), "min distance {m}");
    // the quench leaves many near-contacts: it is a packing, not a dilute gas
    assert!(m < 2.01, "min distance {m}");
    let order = bond_order(&lat, &x).unwrap();
    println!("compression N = 1000, c = 0.75: {elapsed:?}, min r = {m}, ψ6 {order:?}");
    // A single hexagonal crystal has ψ6 = 1. Dense disk liquids near freezing have mean local
    // |ψ6| ≈ 0.5–0.6; crystallites push it towards 0.8–1. The global value of an orientationally
    // disordered system is O(N^{-1/2}) ≈ 0.03 here.
    assert!(order.mean_local < 0.65, "{order:?}");
    assert!(order.global < 0.1, "{order:?}");
    assert!((5.0..7.0).contains(&order.mean_neighbours), "{order:?}");
}

#[test]
fn compression_works_at_several_densities_and_aspects() {
    for (n, c, aspect) in [(1, 0.6, 1.0), (3, 0.6, 1.0), (20, 0.7, 1.0), (400, 0.8, 1.0), (300, 0.75, 3.0)] {
        let o = SeedOptions { aspect, ..opts(n, c, 3, SeedMethod::Compression) };
        let (lat, x) = seed(&o).unwrap();
        assert_eq!(x.len(), n);
        let (b1, b2) = lat.basis();
        assert!((b1[0] / b2[1] - aspect).abs() < 1e-12 * aspect);
        assert!((area_fraction(&lat, n) - c).abs() < 1e-12);
        if n > 1 {
            let m = min_distance_brute(&lat, &x);
            assert!(m >= contact(DEFAULT_MIN_GAP), "n = {n}, c = {c}: min distance {m}");
        }
    }
    // a larger gap is respected
    let o = SeedOptions { min_gap: 0.01, ..opts(300, 0.7, 9, SeedMethod::Compression) };
    let (lat, x) = seed(&o).unwrap();
    assert!(min_distance_brute(&lat, &x) >= contact(0.01));
}

#[test]
fn seeding_in_a_skewed_cell_uses_every_periodic_image() {
    // a far-from-reduced basis of an oblique lattice
    let lat = Lattice::new([30.0, 0.0], [47.0, 25.0]).unwrap();
    for (method, c) in [(SeedMethod::RandomSequentialAddition, 0.45), (SeedMethod::Compression, 0.75)] {
        let n = (c * lat.area() / PI).round() as usize;
        let x = seed_in(&lat, n, 17, method, DEFAULT_MIN_GAP).unwrap();
        assert_eq!(x.len(), n);
        assert!(inside_cell(&lat, &x), "{method:?}");
        let m = min_distance_brute(&lat, &x);
        assert!(m >= contact(DEFAULT_MIN_GAP), "{method:?}: min distance {m}");
        assert!(pairs_within(&lat, &x, contact(DEFAULT_MIN_GAP)).unwrap().is_empty());
    }
    // a cell whose own lattice vector is shorter than a diameter
    let thin = Lattice::new([1.5, 0.0], [0.3, 40.0]).unwrap();
    let e = seed_in(&thin, 3, 1, SeedMethod::RandomSequentialAddition, 0.0).unwrap_err();
    assert_eq!(e.what, "seeding.lattice");
    // too many spheres for RSA in a given cell
    let sq = Lattice::square(20.0).unwrap();
    let e = seed_in(&sq, 80, 1, SeedMethod::RandomSequentialAddition, 0.0).unwrap_err();
    assert_eq!(e.what, "seeding.n");
    assert!(e.why.contains("Compression"), "{}", e.why);
}

#[test]
fn pairs_within_agrees_with_brute_force() {
    // a random, overlapping point set in an oblique cell, including a tiny cell where several
    // images of one pair are close
    for (lat, n, r) in [
        (Lattice::new([40.0, 0.0], [13.0, 35.0]).unwrap(), 2000, 1.7),
        (Lattice::new([3.0, 0.0], [1.0, 2.5]).unwrap(), 5, 4.0),
    ] {
        let mut rng = Rng::seed_from_u64(3);
        let x: Vec<[f64; 2]> = (0..n).map(|_| lat.cartesian([rng.uniform(), rng.uniform()])).collect();
        let mut got: Vec<(usize, usize, f64)> = pairs_within(&lat, &x, r).unwrap();
        let mut want = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                for k in lat.images_within([x[j][0] - x[i][0], x[j][1] - x[i][1]], r) {
                    let d = [x[j][0] - x[i][0] + k[0], x[j][1] - x[i][1] + k[1]];
                    want.push((i, j, (d[0] * d[0] + d[1] * d[1]).sqrt()));
                }
            }
        }
        let key =
            |a: &(usize, usize, f64), b: &(usize, usize, f64)| (a.0, a.1).cmp(&(b.0, b.1)).then(a.2.total_cmp(&b.2));
        got.sort_by(key);
        want.sort_by(key);
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(&want) {
            assert_eq!((g.0, g.1), (w.0, w.1));
            assert!((g.2 - w.2).abs() < 1e-9);
        }
    }
}

#[test]
fn hexagonal_and_square_starts() {
    for c in [0.3, 0.75, HEXAGONAL_CLOSE_PACKING] {
        let (lat, x) = hexagonal(6, 8, c).unwrap();
        assert_eq!(x.len(), 48);
        assert!((area_fraction(&lat, 48) - c).abs() < 1e-12);
        assert!(inside_cell(&lat, &x));
        let d = (2.0 * PI / (3f64.sqrt() * c)).sqrt();
        let m = min_distance_brute(&lat, &x);
        assert!((m - d).abs() < 1e-12, "hexagonal spacing {m} vs {d}");
        assert!(m >= 2.0 - 1e-12);
        // every disk has exactly six neighbours at distance d
        let near = pairs_within(&lat, &x, d * 1.01).unwrap();
        assert_eq!(near.len(), 48 * 3);
        let o = bond_order(&lat, &x).unwrap();
        assert!((o.global - 1.0).abs() < 1e-12 && (o.mean_local - 1.0).abs() < 1e-12, "{o:?}");
        assert!((o.mean_neighbours - 6.0).abs() < 1e-12);
    }
    for c in [0.2, 0.7, PI / 4.0] {
        let (lat, x) = square(5, 7, c).unwrap();
        assert_eq!(x.len(), 35);
        assert!((area_fraction(&lat, 35) - c).abs() < 1e-12);
        let d = (PI / c).sqrt();
        assert!((min_distance_brute(&lat, &x) - d).abs() < 1e-12);
        assert_eq!(pairs_within(&lat, &x, d * 1.01).unwrap().len(), 35 * 2);
        let o = bond_order(&lat, &x).unwrap();
        assert!(o.global < 1e-12 && o.mean_local < 1e-12, "{o:?}");
    }
    assert!(hexagonal(4, 3, 0.5).is_err());
    assert!(hexagonal(4, 4, 0.91).is_err());
    assert!(square(4, 4, 0.79).is_err());
    assert!(square(0, 4, 0.5).is_err());
}

#[test]
fn psi6_threshold_separates_amorphous_from_crystalline() {
    // Calibration of the 0.65 threshold used above: a hexagonal crystal at c = 0.75 with random
    // displacements, uniform in a disk of radius δ·d (d the lattice spacing; the surface gap is
    // 0.2 radii ≈ 0.09 d, so δ ≈ 0.1 is a strongly agitated crystal) keeps a mean local |ψ6|
    // well above it, while RSA (uncorrelated bond angles: |ψ6| ≈ 1/√n_b ≈ 0.43 for n_b ≈ 5.3)
    // lies far below.
    let (lat, x) = hexagonal(30, 30, 0.75).unwrap();
    let d = (2.0 * PI / (3f64.sqrt() * 0.75)).sqrt();
    let mut rng = Rng::seed_from_u64(1);
    for (delta, lo) in [(0.05, 0.95), (0.1, 0.85)] {
        let y: Vec<[f64; 2]> = x
            .iter()
            .map(|p| loop {
                let u = [2.0 * rng.uniform() - 1.0, 2.0 * rng.uniform() - 1.0];
                if u[0] * u[0] + u[1] * u[1] <= 1.0 {
                    break lat.wrap([p[0] + delta * d * u[0], p[1] + delta * d * u[1]]);
                }
            })
            .collect();
        let o = bond_order(&lat, &y).unwrap();
        println!("perturbed crystal δ = {delta}: {o:?}");
        assert!(o.mean_local > lo && o.global > lo, "δ = {delta}: {o:?}");
    }
    let (lat, x) = seed(&opts(2000, 0.45, 2, SeedMethod::RandomSequentialAddition)).unwrap();
    let o = bond_order(&lat, &x).unwrap();
    println!("RSA 0.45: {o:?}");
    assert!(o.mean_local < 0.5 && o.global < 0.1, "{o:?}");
}

#[test]
fn bad_input_is_named() {
    let base = SeedOptions::new(100, 0.4, 0);
    let cases = [
        (SeedOptions { n: 0, ..base }, "seeding.n"),
        (SeedOptions { area_fraction: 0.0, ..base }, "seeding.area_fraction"),
        (SeedOptions { area_fraction: -0.1, ..base }, "seeding.area_fraction"),
        (SeedOptions { area_fraction: f64::NAN, ..base }, "seeding.area_fraction"),
        (SeedOptions { area_fraction: 0.95, method: SeedMethod::Compression, ..base }, "seeding.area_fraction"),
        (SeedOptions { area_fraction: 0.85, method: SeedMethod::Compression, ..base }, "seeding.area_fraction"),
        (SeedOptions { aspect: 0.0, ..base }, "seeding.aspect"),
        (SeedOptions { aspect: f64::INFINITY, ..base }, "seeding.aspect"),
        (SeedOptions { aspect: 1e4, ..base }, "seeding.aspect"),
        (SeedOptions { min_gap: -1e-3, ..base }, "seeding.min_gap"),
        (SeedOptions { min_gap: f64::NAN, ..base }, "seeding.min_gap"),
    ];
    for (o, what) in cases {
        let e = seed(&o).unwrap_err();
        assert_eq!(e.what, what, "{o:?}: {e}");
    }
    let e = seed(&SeedOptions { area_fraction: 0.95, method: SeedMethod::Compression, ..base }).unwrap_err();
    assert!(e.why.contains("close packing"), "{}", e.why);
}

/// Timings and order parameters at N = 10², 10³, 10⁴ (and RSA at 10⁵). Ignored: a timing report
/// that asserts nothing, ≈ 65 s; run with
/// `cargo test --release --test seeding -- --ignored --nocapture`.
#[test]
#[ignore]
fn timings() {
    let cases = [
        (100, 0.4, SeedMethod::RandomSequentialAddition),
        (1000, 0.4, SeedMethod::RandomSequentialAddition),
        (10_000, 0.4, SeedMethod::RandomSequentialAddition),
        (100_000, 0.4, SeedMethod::RandomSequentialAddition),
        (10_000, 0.5, SeedMethod::RandomSequentialAddition),
        (100_000, 0.5, SeedMethod::RandomSequentialAddition),
        (100, 0.4, SeedMethod::Compression),
        (1000, 0.4, SeedMethod::Compression),
        (10_000, 0.4, SeedMethod::Compression),
        (100, 0.75, SeedMethod::Compression),
        (1000, 0.75, SeedMethod::Compression),
        (10_000, 0.75, SeedMethod::Compression),
        (100_000, 0.75, SeedMethod::Compression),
        (10_000, 0.8, SeedMethod::Compression),
    ];
    for (n, c, method) in cases {
        let t = Instant::now();
        let (lat, x) = seed(&opts(n, c, 1, method)).unwrap();
        let dt = t.elapsed();
        assert!(pairs_within(&lat, &x, contact(DEFAULT_MIN_GAP)).unwrap().is_empty());
        let o = bond_order(&lat, &x).unwrap();
        println!(
            "{method:?} N = {n}, c = {c}: {:.3} s; ψ6 global {:.4}, mean local {:.4}, ⟨n_b⟩ {:.2}",
            dt.as_secs_f64(),
            o.global,
            o.mean_local,
            o.mean_neighbours
        );
    }
    let (lat, x) = hexagonal(100, 100, 0.75).unwrap();
    println!("hexagonal 0.75: {:?}", bond_order(&lat, &x).unwrap());
}

/// Every default is accepted by the check it feeds: the seeding method chosen for an area
/// fraction `c` and a roughness height δ (gap-widened fraction `c(1 + 1.01δ)²`) seeds without
/// error wherever the widened fraction is within the compression's reach, and a scene that
/// leaves the method, the lubrication cut-off, ξ and the mesh to their defaults parses (its
/// cost checks included) and solves with either method.
#[test]
fn every_default_choice_passes_its_own_checks() {
    use monolayer_sd::seeding::{min_gap_for_roughness, COMPRESSION_MAX_AREA_FRACTION};
    let mut checked = 0;
    for roughness in [None, Some(0.001), Some(0.01), Some(0.03)] {
        let gap = min_gap_for_roughness(roughness);
        for k in 1..=40 {
            let c = 0.02 * k as f64;
            if c * (1.0 + gap) * (1.0 + gap) > COMPRESSION_MAX_AREA_FRACTION {
                continue;
            }
            let method = SeedMethod::for_seeding(c, gap);
            let o = SeedOptions { min_gap: gap, method, ..SeedOptions::new(40, c, 3) };
            let (lattice, x) = seed(&o).unwrap_or_else(|e| panic!("c = {c}, δ = {roughness:?}, {method:?}: {e}"));
            assert!(min_distance_brute(&lattice, &x) >= 2.0 * (1.0 + gap), "c = {c}, δ = {roughness:?}");
            checked += 1;
        }
    }
    assert!(checked > 140, "{checked} cases");
    // the rough scene at c = 0.5 (δ widens it past RSA's reach): seeded by compression, no error
    let scene = |extra: &str, c: f64| {
        format!(
            "[fluid]\nviscosity = 1.0\n[particles]\nradius = 1.0\nrandom = {{ n = 100, area_fraction = {c} }}\n\
             [domain]\nkind = \"reproducing\"\n[flow]\nfour_roll = {{ lambda = 0.0, rate = 1.0 }}\n{extra}"
        )
    };
    let rough = "[hydrodynamics]\nlubrication = true\n[contact]\nmodel = \"hard\"\nroughness = 0.01\n";
    let sc = Scene::from_toml_str(&scene(rough, 0.5), Path::new(".")).unwrap();
    assert_eq!(sc.seeding.map(|s| s.method), Some(SeedMethod::Compression));
    let smooth = Scene::from_toml_str(&scene("", 0.5), Path::new(".")).unwrap();
    assert_eq!(smooth.seeding.map(|s| s.method), Some(SeedMethod::RandomSequentialAddition));
    // default cut-off, ξ and mesh, dense and fast, dilute to dense
    for c in [0.05, 0.4, 0.7] {
        for method in ["dense", "fast"] {
            let h = format!("[hydrodynamics]\nlubrication = true\nmethod = \"{method}\"\n");
            let sc = Scene::from_toml_str(&scene(&h, c), Path::new("."))
                .unwrap_or_else(|e| panic!("c = {c}, {method}: the defaults are refused: {e}"));
            let sol =
                sc.hydrodynamics.build().solve(&sc.suspension).unwrap_or_else(|e| panic!("c = {c}, {method}: {e}"));
            assert!(sol.velocities.iter().flatten().all(|v| v.is_finite()), "c = {c}, {method}");
        }
    }
    // the fast far field's default ξ, cut-offs and mesh pass its cost check (what `check_cost`
    // applies) from 2 to 10⁶ spheres, dilute to dense, at tolerances 1e-2 … 1e-6, in the square
    // cell and in a cell of aspect ratio 4 (a reproducing cell is close to square)
    use monolayer_sd::farfield::fast::FastParameters;
    use monolayer_sd::solver::fast::{MeshCost, FAR_FIELD_SHARE};
    for n in [2usize, 10, 100, 10_000, 1_000_000] {
        for c in [0.05, 0.4, 0.8] {
            for tol in [1e-2, 1e-4, 1e-6] {
                for aspect in [1.0, 4.0] {
                    let area = n as f64 * PI / c;
                    let lx = (area * aspect).sqrt();
                    let lattice = Lattice::new([lx, 0.0], [0.0, area / lx]).unwrap();
                    let p = FastParameters::from_tolerance(FAR_FIELD_SHARE * tol);
                    let cost = MeshCost::estimate(&lattice, n, &p);
                    cost.check().unwrap_or_else(|e| panic!("N = {n}, c = {c}, tol {tol}, aspect {aspect}: {e}"));
                }
            }
        }
    }
}
