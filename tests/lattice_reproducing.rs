//! Reproducing periodic lattices (theory.md §7, lattice-table.md): `exp(Lτ)B0 = B0·M` for every
//! flow class and for random traceless `L`; the tabulated periods, axes angles, aspect ratios and
//! minimum image spacings of the four-roll family; Kraynik & Reinelt (1992) for planar
//! elongation; Lees & Edwards (1972) for shear; no drift of area, shape or particles over 1000
//! periods with remaps; bad input.

use monolayer_sd::flow::{FlowClass, LinearFlow};
use monolayer_sd::lattice::reproducing::*;
use monolayer_sd::lattice::Lattice;
use std::f64::consts::PI;

type Mat = [[f64; 2]; 2];

fn mat_mul(a: Mat, b: Mat) -> Mat {
    let mut c = [[0.0; 2]; 2];
    for i in 0..2 {
        for j in 0..2 {
            c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j];
        }
    }
    c
}

fn mat_vec(a: Mat, x: [f64; 2]) -> [f64; 2] {
    [a[0][0] * x[0] + a[0][1] * x[1], a[1][0] * x[0] + a[1][1] * x[1]]
}

fn matrix_of(l: &Lattice) -> Mat {
    let (b1, b2) = l.basis();
    [[b1[0], b2[0]], [b1[1], b2[1]]]
}

fn norm(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

fn line_angle_deg(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] * b[1] - a[1] * b[0]).abs().atan2((a[0] * b[0] + a[1] * b[1]).abs()).to_degrees()
}

fn max_abs_diff(a: Mat, b: Mat) -> f64 {
    let mut m = 0.0f64;
    for i in 0..2 {
        for j in 0..2 {
            m = m.max((a[i][j] - b[i][j]).abs());
        }
    }
    m
}

/// A small deterministic generator (xorshift64*), uniform in [−1, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (v >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// `exp(Lt)` by scaling and squaring of a long Taylor series (independent reference).
fn expm_reference(l: Mat, t: f64) -> Mat {
    let size = l.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs())) * t.abs() * 2.0;
    let k = if size > 0.25 { (size / 0.25).log2().ceil() as i32 } else { 0 };
    let h = t / f64::powi(2.0, k);
    let a = [[l[0][0] * h, l[0][1] * h], [l[1][0] * h, l[1][1] * h]];
    let mut e = [[1.0, 0.0], [0.0, 1.0]];
    let mut term = e;
    for n in 1..20 {
        term = mat_mul(term, a);
        term = [[term[0][0] / n as f64, term[0][1] / n as f64], [term[1][0] / n as f64, term[1][1] / n as f64]];
        for i in 0..2 {
            for j in 0..2 {
                e[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..k {
        e = mat_mul(e, e);
    }
    e
}

fn max_entry(a: Mat) -> f64 {
    a.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// Misfit `max |exp(Lτ)B0 − B0·M|` relative to the round-off scale of the product,
/// `max|exp(Lτ)|·max|B0|` (which is `~√A·max|M|` unless the cell is very elongated, as it is close
/// to shear), and the same misfit over `√A`.
fn reproduction_error(r: &ReproducingLattice) -> (f64, f64) {
    let b0 = matrix_of(&r.initial_basis());
    let m = r.map();
    let mf = [[m[0][0] as f64, m[0][1] as f64], [m[1][0] as f64, m[1][1] as f64]];
    let f = deformation(r.flow(), r.period());
    let lhs = mat_mul(f, b0);
    let rhs = mat_mul(b0, mf);
    let d = max_abs_diff(lhs, rhs);
    (d / (max_entry(f) * max_entry(b0)), d / r.area().sqrt())
}

fn rotated(l: Mat, angle: f64) -> Mat {
    let (c, s) = (angle.cos(), angle.sin());
    let r = [[c, -s], [s, c]];
    let rt = [[c, s], [-s, c]];
    mat_mul(mat_mul(r, l), rt)
}

fn check_reproduces(name: &str, r: &ReproducingLattice, tol: f64) -> f64 {
    let m = r.map();
    assert_eq!(m[0][0] * m[1][1] - m[0][1] * m[1][0], 1, "{name}: det M");
    let b0 = r.initial_basis();
    assert!((b0.area() - r.area()).abs() <= 1e-12 * r.area(), "{name}: area {} vs {}", b0.area(), r.area());
    let (err, abs) = reproduction_error(r);
    assert!(err < tol, "{name}: |exp(Lτ)B0 − B0M| = {err:e} relative, {abs:e}·√A");
    // the cell just before the remap spans the same lattice as B0
    let before = r.basis_at(r.period() * (1.0 - 1e-9));
    assert!(before.same_lattice_as(&b0, 1e-6), "{name}: advected cell is not the B0 lattice");
    err
}

#[test]
fn deformation_is_the_matrix_exponential_across_all_classes() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut worst = 0.0f64;
    let mut flows: Vec<Mat> = vec![
        [[0.0, 1.0], [1.0, 0.0]],
        [[0.0, 1.0], [0.0, 0.0]],
        [[0.0, 1.0], [-1.0, 0.0]],
        [[0.3, 1.2], [-0.4, -0.3]],
        [[0.0, 1.0], [1e-14, 0.0]],
        [[0.0, 1.0], [-1e-14, 0.0]],
        [[0.0, 1.0], [1e-7, 0.0]],
    ];
    for _ in 0..40 {
        let a = rng.next();
        flows.push([[a, 2.0 * rng.next()], [2.0 * rng.next(), -a]]);
    }
    for l in flows {
        let f = LinearFlow::new(l).unwrap();
        for t in [0.0, 1e-3, 0.3, 1.0, 2.7, -1.3] {
            let e = deformation(&f, t);
            let r = expm_reference(l, t);
            let scale = r.iter().flatten().fold(1.0f64, |m, v| m.max(v.abs()));
            let err = max_abs_diff(e, r) / scale;
            worst = worst.max(err);
            assert!(err < 1e-11, "L = {l:?}, t = {t}: {err:e}");
            let d = e[0][0] * e[1][1] - e[0][1] * e[1][0];
            assert!((d - 1.0).abs() < 1e-12 * scale * scale, "det exp(Lt) = {d}");
            // group law
            let e2 = mat_mul(deformation(&f, 0.5 * t), deformation(&f, 0.5 * t));
            assert!(max_abs_diff(e, e2) < 1e-12 * scale, "group law");
        }
    }
    // no 0/0 at Δ = 0 and continuity through it: Δ = ±1e-20 against the parabolic I + tL
    for d in [1e-20, -1e-20, 0.0] {
        let f = LinearFlow::new([[0.0, 1.0], [d, 0.0]]).unwrap();
        let e = deformation(&f, 5.0);
        assert!(max_abs_diff(e, [[1.0, 5.0], [0.0, 1.0]]) < 1e-15, "{e:?}");
    }
    println!("max relative |deformation − reference exp| = {worst:e}");
}

#[test]
fn every_class_and_random_flows_reproduce() {
    let mut cases: Vec<(String, ReproducingLattice)> = Vec::new();
    for lam in [1.0, 0.75, 0.5, 0.25, 0.1, 0.05, 0.01, 1e-4, 0.0, -1e-4, -0.1, -0.25, -0.5, -0.75, -1.0] {
        for rate in [1.0, 0.37, -2.0] {
            let f = LinearFlow::four_roll(lam, rate).unwrap();
            cases.push((format!("four-roll λ={lam} G={rate}"), ReproducingLattice::new(&f, 2.5).unwrap()));
        }
    }
    let named: Vec<(&str, Mat)> = vec![
        ("mixed [[0.3,1.2],[-0.4,-0.3]]", [[0.3, 1.2], [-0.4, -0.3]]),
        ("shear, positive vorticity", [[0.0, 0.0], [1.5, 0.0]]),
        ("rotated shear 0.3 rad", rotated([[0.0, 2.0], [0.0, 0.0]], 0.3)),
        ("rotated shear 2.1 rad", rotated([[0.0, -0.7], [0.0, 0.0]], 2.1)),
        ("rotated strain", rotated([[0.5, 0.0], [0.0, -0.5]], 0.77)),
        ("rotated four-roll λ=0.3", rotated([[0.0, 1.0], [0.3, 0.0]], -1.1)),
        ("rotated four-roll λ=-0.4", rotated([[0.0, 1.0], [-0.4, 0.0]], 0.4)),
        ("quiescent", [[0.0, 0.0], [0.0, 0.0]]),
    ];
    for (name, l) in named {
        let f = LinearFlow::new(l).unwrap();
        cases.push((name.to_string(), ReproducingLattice::new(&f, 7.0).unwrap()));
    }
    let mut rng = Rng(12345);
    let mut classes = [0usize; 4];
    for i in 0..300 {
        let a = rng.next();
        let l = [[a, 2.0 * rng.next()], [2.0 * rng.next(), -a]];
        let f = LinearFlow::new(l).unwrap();
        classes[f.class() as usize] += 1;
        let area = 0.5 + 10.0 * (rng.next() + 1.0);
        cases.push((format!("random #{i} {l:?}"), ReproducingLattice::new(&f, area).unwrap()));
        if f.class() == FlowClass::Elliptic {
            let o = ReproducingOptions { elliptic_cell: EllipticCell::Hexagonal, ..Default::default() };
            cases.push((format!("random hex #{i}"), ReproducingLattice::with_options(&f, area, o).unwrap()));
        }
    }
    assert!(classes[1] > 50 && classes[3] > 50, "random flows cover both classes: {classes:?}");
    for lam in [-0.1, -0.6, -1.0] {
        let f = LinearFlow::four_roll(lam, 1.3).unwrap();
        let o = ReproducingOptions { elliptic_cell: EllipticCell::Hexagonal, ..Default::default() };
        cases.push((format!("hexagonal λ={lam}"), ReproducingLattice::with_options(&f, 3.0, o).unwrap()));
    }
    for aspect in [0.5, 1.0, 3.0] {
        let f = LinearFlow::new(rotated([[0.0, 1.0], [0.0, 0.0]], 0.9)).unwrap();
        let o = ReproducingOptions { shear_aspect: aspect, ..Default::default() };
        cases.push((format!("Lees–Edwards aspect {aspect}"), ReproducingLattice::with_options(&f, 3.0, o).unwrap()));
    }
    let mut worst = [0.0f64; 4];
    for (name, r) in &cases {
        if r.class() == FlowClass::Quiescent {
            assert!(r.period().is_infinite());
            assert_eq!(r.basis_at(123.0), r.initial_basis());
            continue;
        }
        let e = check_reproduces(name, r, 1e-13);
        worst[r.class() as usize] = worst[r.class() as usize].max(e);
    }
    println!(
        "{} cases; max |exp(Lτ)B0 − B0M|/(max|exp(Lτ)|·max|B0|): hyperbolic {:e}, parabolic {:e}, elliptic {:e}",
        cases.len(),
        worst[1],
        worst[2],
        worst[3]
    );
}

/// The worst image spacing over one period by brute force, independent of the library's
/// lattice reduction and of its deformation: `exp(Lt)` from the closed form of a traceless 2×2
/// `L` (`L² = s² I`: `cosh(st) I + sinh(st) L/s`, or `cos(ωt) I + sin(ωt) L/ω` for `s² = −ω² < 0`),
/// every lattice vector `n1 b1 + n2 b2` with |n1|, |n2| ≤ 8 of the advected cell, at 2001 times
/// over `[0, τ]`, then golden-section refinement in `t` for the winning vector; divided by `√A`.
fn brute_force_worst_spacing(f: &LinearFlow, r: &ReproducingLattice) -> f64 {
    let l = f.gradient();
    let s2 = l[0][0] * l[0][0] + l[0][1] * l[1][0];
    let expm = |t: f64| -> Mat {
        let (c, k) = if s2 > 0.0 {
            let s = s2.sqrt();
            ((s * t).cosh(), (s * t).sinh() / s)
        } else {
            let w = (-s2).sqrt();
            ((w * t).cos(), (w * t).sin() / w)
        };
        [[c + k * l[0][0], k * l[0][1]], [k * l[1][0], c + k * l[1][1]]]
    };
    let b0 = matrix_of(&r.initial_basis());
    let length = |n: [f64; 2], t: f64| norm(mat_vec(mat_mul(expm(t), b0), n));
    let (samples, tau) = (2000, r.period());
    let mut best = (f64::INFINITY, [0.0; 2], 0);
    for k in 0..=samples {
        let t = tau * k as f64 / samples as f64;
        for n1 in -8..=8 {
            for n2 in -8..=8 {
                if (n1, n2) != (0, 0) {
                    let n = [n1 as f64, n2 as f64];
                    let d = length(n, t);
                    if d < best.0 {
                        best = (d, n, k);
                    }
                }
            }
        }
    }
    let (_, n, k) = best;
    let (mut a, mut b) =
        (tau * (k.max(1) - 1) as f64 / samples as f64, tau * (k + 1).min(samples) as f64 / samples as f64);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..80 {
        let (c, d) = (b - g * (b - a), a + g * (b - a));
        if length(n, c) < length(n, d) {
            b = d;
        } else {
            a = c;
        }
    }
    length(n, 0.5 * (a + b)).min(best.0) / r.area().sqrt()
}

/// tests/data/lattice_table.md, hyperbolic rows: (λ, s/G, τG, angle(e+,e−), rectangle aspect,
/// min spacing), transcribed to the table's four decimals (the closed-form columns checked against
/// their formulas below, the min spacing against a brute-force search over lattice vectors and
/// times).
#[allow(clippy::approx_constant)]
const HYPERBOLIC_TABLE: [(f64, f64, f64, f64, f64, f64); 7] = [
    (1.00, 1.0000, 0.9624, 90.00, 1.0000, 0.9457),
    (0.75, 0.8660, 1.1113, 81.79, 1.1743, 0.8801),
    (0.50, 0.7071, 1.3611, 70.53, 1.4706, 0.7953),
    (0.25, 0.5000, 1.9248, 53.13, 2.1436, 0.6687),
    (0.10, 0.3162, 3.0435, 35.10, 3.4702, 0.5318),
    (0.05, 0.2236, 4.3041, 25.21, 4.9519, 0.4472),
    (0.01, 0.1000, 9.6242, 11.42, 11.1582, 0.2991),
];

#[test]
fn hyperbolic_four_roll_table_is_reproduced() {
    for (lam, s_g, tau_g, angle, aspect, spacing) in HYPERBOLIC_TABLE {
        for (g, area) in [(1.0, 1.0), (2.5, 40.0)] {
            let f = LinearFlow::four_roll(lam, g).unwrap();
            let r = ReproducingLattice::new(&f, area).unwrap();
            assert_eq!(r.class(), FlowClass::Hyperbolic);
            assert_eq!(r.map(), KRAYNIK_REINELT_MAP);
            let s = f.discriminant().sqrt();
            // the closed forms of the table's columns (tests/data/lattice_table.md)
            let hencky = ((3.0 + 5f64.sqrt()) / 2.0).ln();
            assert!((s_g - lam.sqrt()).abs() < 5e-5 && (tau_g - hencky / lam.sqrt()).abs() < 5e-5);
            assert!((angle - 2.0 * lam.sqrt().atan().to_degrees()).abs() < 5e-3);
            assert!((spacing - 0.9457 * lam.powf(0.25)).abs() < 1e-4);
            assert!((s / g - s_g).abs() < 5e-5, "λ={lam}: s/G = {}", s / g);
            assert!((r.period() * g - tau_g).abs() < 5e-5, "λ={lam}: τG = {}", r.period() * g);
            let (ep, em) = r.eigenvectors().unwrap();
            let a = line_angle_deg(ep, em);
            assert!((a - angle).abs() < 5e-3, "λ={lam}: angle(e+,e−) = {a}");
            let (b1, b2) = r.initial_basis().basis();
            let cos = (b1[0] * b2[0] + b1[1] * b2[1]) / (norm(b1) * norm(b2));
            assert!(cos.abs() < 1e-12, "λ={lam}: cell not rectangular, cos = {cos:e}");
            let asp = norm(b1).max(norm(b2)) / norm(b1).min(norm(b2));
            assert!((asp - aspect).abs() < 5e-5 * aspect, "λ={lam}: aspect = {asp}");
            let w = r.worst_image_spacing();
            assert!((w - spacing).abs() < 5e-5, "λ={lam}: min spacing = {w}");
            if g == 1.0 {
                let bf = brute_force_worst_spacing(&f, &r);
                assert!((w - bf).abs() < 1e-9, "λ={lam}: min spacing {w} vs brute force {bf}");
            }
            println!("λ={lam:5} G={g}: τG={:.4} angle={a:.2}° aspect={asp:.4} min spacing={w:.4}", r.period() * g);
        }
    }
}

/// tests/data/lattice_table.md, elliptic rows: (λ, aspect, τG, min spacing), transcribed to four
/// decimals; each column is a closed form, checked below.
#[allow(clippy::approx_constant)]
const ELLIPTIC_TABLE: [(f64, f64, f64, f64); 5] = [
    (-0.10, 3.1623, 4.9673, 0.5623),
    (-0.25, 2.0000, 3.1416, 0.7071),
    (-0.50, 1.4142, 2.2214, 0.8409),
    (-0.75, 1.1547, 1.8138, 0.9306),
    (-1.00, 1.0000, 1.5708, 1.0000),
];

#[test]
fn elliptic_four_roll_table_is_reproduced() {
    for (lam, aspect, tau_g, spacing) in ELLIPTIC_TABLE {
        let g = 1.7;
        assert!((tau_g - PI / (2.0 * (-lam).sqrt())).abs() < 5e-5 && (spacing - (-lam).powf(0.25)).abs() < 5e-5);
        let f = LinearFlow::four_roll(lam, g).unwrap();
        let r = ReproducingLattice::new(&f, 5.0).unwrap();
        assert_eq!(r.class(), FlowClass::Elliptic);
        let (b1, b2) = r.initial_basis().basis();
        let asp = norm(b1).max(norm(b2)) / norm(b1).min(norm(b2));
        assert!((asp - aspect).abs() < 5e-5, "λ={lam}: aspect {asp}");
        assert!((asp - 1.0 / (-lam).sqrt()).abs() < 1e-12, "λ={lam}: aspect 1/√−λ");
        assert!((r.period() * g - tau_g).abs() < 5e-5, "λ={lam}: τG {}", r.period() * g);
        let w = r.worst_image_spacing();
        assert!((w - spacing).abs() < 5e-5, "λ={lam}: min spacing {w}");
        let bf = brute_force_worst_spacing(&f, &r);
        assert!((w - bf).abs() < 1e-9, "λ={lam}: min spacing {w} vs brute force {bf}");
        // quarter turn: M is a rotation by ±90°, and four periods are the full period 2π/ω
        let m = r.map();
        assert!(m == [[0, -1], [1, 0]] || m == [[0, 1], [-1, 0]], "{m:?}");
        let omega = (-f.discriminant()).sqrt();
        assert!((4.0 * r.period() - 2.0 * PI / omega).abs() < 1e-12);
        let full = deformation(&f, 2.0 * PI / omega);
        assert!(max_abs_diff(full, [[1.0, 0.0], [0.0, 1.0]]) < 1e-13);
        // hexagonal variant: τ = π/(3ω)
        let o = ReproducingOptions { elliptic_cell: EllipticCell::Hexagonal, ..Default::default() };
        let h = ReproducingLattice::with_options(&f, 5.0, o).unwrap();
        assert!((h.period() - PI / (3.0 * omega)).abs() < 1e-12);
        check_reproduces("hexagonal", &h, 1e-13);
        println!(
            "λ={lam:5}: aspect={asp:.4} τG={:.4} min spacing={w:.4}; hexagonal min spacing={:.4}",
            r.period() * g,
            h.worst_image_spacing()
        );
    }
}

#[test]
fn kraynik_reinelt_planar_elongation() {
    let mu = 0.5 * (3.0 + 5f64.sqrt());
    // planar elongation with extension along x: L = diag(ε, −ε); and the four-roll λ = 1 form
    for (l, ext) in [([[0.8, 0.0], [0.0, -0.8]], [1.0, 0.0]), ([[0.0, 1.0], [1.0, 0.0]], [1.0, 1.0])] {
        let f = LinearFlow::new(l).unwrap();
        let r = ReproducingLattice::new(&f, 4.0).unwrap();
        let s = f.discriminant().sqrt();
        let hencky = s * r.period();
        assert!((hencky - mu.ln()).abs() < 1e-14);
        assert!((hencky - 0.962424).abs() < 5e-7, "Hencky strain per period {hencky}");
        let (ep, _) = r.eigenvectors().unwrap();
        assert!(line_angle_deg(ep, ext) < 1e-12, "extension axis {ep:?}");
        let (b1, b2) = r.initial_basis().basis();
        // a square cell
        assert!((norm(b1) - 2.0).abs() < 1e-12 && (norm(b2) - 2.0).abs() < 1e-12);
        // tilted 31.7175° (= atan((√5 − 1)/2)) from the extension axis
        let tilt = line_angle_deg(ep, b1).min(line_angle_deg(ep, b2));
        assert!((tilt - 31.7175).abs() < 5e-5, "tilt {tilt}");
        assert!((tilt - ((5f64.sqrt() - 1.0) / 2.0).atan().to_degrees()).abs() < 1e-10);
        check_reproduces("Kraynik–Reinelt", &r, 1e-14);
        println!("Kraynik–Reinelt: tilt {tilt:.6}°, Hencky strain per period {hencky:.6}");
    }
}

#[test]
fn lees_edwards_shear() {
    for (gamma, aspect) in [(1.0, 1.0), (2.0, 1.0), (0.5, 3.0), (-1.5, 0.5)] {
        let f = LinearFlow::new([[0.0, gamma], [0.0, 0.0]]).unwrap();
        let o = ReproducingOptions { shear_aspect: aspect, ..Default::default() };
        let r = ReproducingLattice::with_options(&f, 9.0, o).unwrap();
        assert_eq!(r.class(), FlowClass::Parabolic);
        let m = r.map();
        assert_eq!(m, [[1, if gamma > 0.0 { 1 } else { -1 }], [0, 1]]);
        let (b1, b2) = r.initial_basis().basis();
        let (lx, ly) = ((9.0 * aspect).sqrt(), (9.0 / aspect).sqrt());
        assert!(max_abs_diff([b1, b2], [[lx, 0.0], [0.0, ly]]) < 1e-14, "{b1:?} {b2:?}");
        // repeat at γt = Lx/Ly
        assert!((gamma.abs() * r.period() - lx / ly).abs() < 1e-14);
        check_reproduces("Lees–Edwards", &r, 1e-15);
        // a rotated shear gives the rotated cell and the same period
        let rot = LinearFlow::new(rotated([[0.0, gamma], [0.0, 0.0]], 0.6)).unwrap();
        let rr = ReproducingLattice::with_options(&rot, 9.0, o).unwrap();
        assert!((rr.period() - r.period()).abs() < 1e-12);
        check_reproduces("rotated Lees–Edwards", &rr, 1e-13);
    }
    // square Lees–Edwards: the shortest vector is the flow-direction side throughout
    let f = LinearFlow::four_roll(0.0, 1.0).unwrap();
    let r = ReproducingLattice::new(&f, 1.0).unwrap();
    assert!((r.period() - 1.0).abs() < 1e-15);
    assert!((r.worst_image_spacing() - 1.0).abs() < 1e-12);
}

#[test]
fn larger_trace_maps_keep_nearly_shear_cells_fat() {
    let f = LinearFlow::four_roll(0.1, 1.0).unwrap();
    let given = ReproducingLattice::with_map(&f, 1.0, [[1, 4], [1, 5]]).unwrap();
    check_reproduces("M = [[1,4],[1,5]]", &given, 1e-13);
    // tests/data/lattice_table.md: M of trace 6 has the eigenvalue 3 + 2√2, so
    // τG = ln(3 + 2√2)/√λ = 5.574; min spacing 0.669, computed here by brute force too
    let tau = (3.0 + 2.0 * 2f64.sqrt()).ln() / 0.1f64.sqrt();
    assert!((given.period() - tau).abs() < 1e-12 * tau, "τG = {} vs {tau}", given.period());
    let w = given.worst_image_spacing();
    assert!((w - 0.669).abs() < 5e-4, "min spacing {w}");
    let bf = brute_force_worst_spacing(&f, &given);
    println!("[[1,4],[1,5]]: min spacing {w:.12} (library), {bf:.12} (brute force)");
    assert!((w - bf).abs() < 1e-9, "min spacing {w} vs brute force {bf}");
    let default = ReproducingLattice::new(&f, 1.0).unwrap();
    let auto = ReproducingLattice::automatic(&f, 1.0).unwrap();
    check_reproduces("automatic λ=0.1", &auto, 1e-12);
    let wa = auto.worst_image_spacing();
    assert!(wa >= w - 1e-12 && wa > default.worst_image_spacing() + 0.1, "automatic {wa}");
    println!(
        "λ=0.1: default {:.4}, [[1,4],[1,5]] {w:.4} (τG {:.4}), automatic {:?} {wa:.4} (τG {:.4})",
        default.worst_image_spacing(),
        given.period(),
        auto.map(),
        auto.period()
    );
    // never worse than Kraynik–Reinelt, for every row of the table and close to shear
    for lam in [1.0, 0.5, 0.1, 0.01, 1e-3] {
        let f = LinearFlow::four_roll(lam, 1.0).unwrap();
        let d = ReproducingLattice::new(&f, 1.0).unwrap().worst_image_spacing();
        let a = ReproducingLattice::automatic(&f, 1.0).unwrap();
        check_reproduces("automatic", &a, 1e-11);
        let wa = a.worst_image_spacing();
        assert!(wa >= d - 1e-9, "λ={lam}: automatic {wa} < default {d}");
        println!("λ={lam}: Kraynik–Reinelt {d:.4}, automatic {:?} {wa:.4}", a.map());
    }
    // bad maps
    assert_eq!(ReproducingLattice::with_map(&f, 1.0, [[2, 1], [2, 1]]).unwrap_err().what, "map");
    assert_eq!(ReproducingLattice::with_map(&f, 1.0, [[1, 1], [0, 1]]).unwrap_err().what, "map");
    let shear = LinearFlow::four_roll(0.0, 1.0).unwrap();
    assert_eq!(ReproducingLattice::with_map(&shear, 1.0, [[2, 1], [1, 1]]).unwrap_err().what, "map");
}

fn test_flows() -> Vec<(&'static str, ReproducingLattice)> {
    let hex = ReproducingOptions { elliptic_cell: EllipticCell::Hexagonal, ..Default::default() };
    vec![
        ("strain", ReproducingLattice::new(&LinearFlow::four_roll(1.0, 1.0).unwrap(), 10.0).unwrap()),
        ("λ=0.25", ReproducingLattice::new(&LinearFlow::four_roll(0.25, 0.8).unwrap(), 10.0).unwrap()),
        ("λ=0.1 auto", ReproducingLattice::automatic(&LinearFlow::four_roll(0.1, 1.0).unwrap(), 10.0).unwrap()),
        (
            "shear",
            ReproducingLattice::new(&LinearFlow::new(rotated([[0.0, 1.0], [0.0, 0.0]], 0.4)).unwrap(), 10.0).unwrap(),
        ),
        ("mixed", ReproducingLattice::new(&LinearFlow::new([[0.3, 1.2], [-0.4, -0.3]]).unwrap(), 10.0).unwrap()),
        (
            "rotation hex",
            ReproducingLattice::with_options(&LinearFlow::four_roll(-0.5, 1.0).unwrap(), 10.0, hex).unwrap(),
        ),
    ]
}

#[test]
fn a_thousand_periods_without_drift_of_area_or_shape() {
    for (name, r) in test_flows() {
        let b0 = matrix_of(&r.initial_basis());
        let mid = matrix_of(&r.basis_at(0.37 * r.period()));
        let mut worst = (0.0f64, 0.0f64, 0.0f64);
        for n in 0..=1000 {
            let t = n as f64 * r.period();
            assert_eq!(r.period_index(t), n, "{name}: period index at t = {n}τ");
            let b = r.basis_at(t);
            worst.0 = worst.0.max(max_abs_diff(matrix_of(&b), b0) / r.area().sqrt());
            worst.1 = worst.1.max((b.area() - r.area()).abs() / r.area());
            let bm = r.basis_at(t + 0.37 * r.period());
            worst.2 = worst.2.max(max_abs_diff(matrix_of(&bm), mid) / r.area().sqrt());
            assert!(bm.same_lattice_as(&r.basis_at(0.37 * r.period()), 1e-9));
        }
        assert!(worst.0 < 1e-12 && worst.1 < 1e-12 && worst.2 < 1e-10, "{name}: drift {worst:?}");
        // the reduced basis is reduced and spans the current lattice
        let t = 1000.3 * r.period();
        let red = r.reduced_basis_at(t);
        assert!(red.same_lattice_as(&r.basis_at(t), 1e-9));
        let (u, v) = red.basis();
        assert!(norm(u) <= norm(v) + 1e-12);
        println!(
            "{name}: after 1000 periods |B − B0|/√A = {:e}, area {:e}, mid-period shape {:e}",
            worst.0, worst.1, worst.2
        );
    }
}

/// Dyadic fractional coordinates `p/2^10` are remapped exactly by `s' = M s mod 1`, so 1000 remaps
/// can be compared exactly with integer arithmetic modulo 2^10 (no round-off, even for the
/// chaotic cat map of a hyperbolic flow).
#[test]
fn remapped_fractional_coordinates_follow_the_exact_map() {
    let q: i64 = 1 << 10;
    for (name, r) in test_flows() {
        let m = r.map();
        let mut p: Vec<[i64; 2]> = (0..64).map(|i| [(37 * i + 5) % q, (101 * i + 17) % q]).collect();
        let mut s: Vec<[f64; 2]> = p.iter().map(|v| [v[0] as f64 / q as f64, v[1] as f64 / q as f64]).collect();
        for _ in 0..1000 {
            for (pi, si) in p.iter_mut().zip(s.iter_mut()) {
                let a = (m[0][0] * pi[0] + m[0][1] * pi[1]).rem_euclid(q);
                let b = (m[1][0] * pi[0] + m[1][1] * pi[1]).rem_euclid(q);
                *pi = [a, b];
                *si = r.remap_fractional(*si);
                assert!((0.0..1.0).contains(&si[0]) && (0.0..1.0).contains(&si[1]));
            }
        }
        for (pi, si) in p.iter().zip(&s) {
            assert_eq!([pi[0] as f64 / q as f64, pi[1] as f64 / q as f64], *si, "{name}");
        }
    }
}

/// Particles carried by the flow (`u = Lx`, advected exactly by `exp(Lτ)` over each period), with a
/// remap at every period: they stay in the cell, their number is unchanged, and each remapped
/// position equals the advected one modulo the lattice. For the non-chaotic classes the whole
/// trajectory is also compared with `exp(L·nτ)x0` modulo the lattice; for hyperbolic flows (whose
/// remap is a cat map, amplifying round-off by μ per period) this is done while μⁿ < 10⁶.
#[test]
fn particles_stay_in_the_cell_and_in_their_lattice_class_through_1000_remaps() {
    for (name, r) in test_flows() {
        let b0l = r.initial_basis();
        let b0 = matrix_of(&b0l);
        let f_tau = deformation(r.flow(), r.period());
        let mut rng = Rng(777);
        let x0: Vec<[f64; 2]> =
            (0..50).map(|_| b0l.cartesian([0.5 * (rng.next() + 1.0), 0.5 * (rng.next() + 1.0)])).collect();
        let mut x = x0.clone();
        // hyperbolic: the remap is a cat map amplifying round-off by μ per period; compare while
        // μ^n < 1e6
        let n_exact = if r.class() == FlowClass::Hyperbolic {
            let m = r.map();
            let tr = (m[0][0] + m[1][1]) as f64;
            let mu = 0.5 * (tr + (tr * tr - 4.0).sqrt());
            (6.0 * 10f64.ln() / mu.ln()).floor() as usize
        } else {
            1000
        };
        let (mut worst_step, mut worst_exact) = (0.0f64, 0.0f64);
        for n in 1..=1000 {
            // advect over one period (the cell is carried along: fractional coordinates wrt
            // exp(Lt)B0 are constant), check the particles are in the deformed cell
            for xi in x.iter_mut() {
                *xi = mat_vec(f_tau, *xi);
            }
            let before = r.basis_at(n as f64 * r.period() - 1e-7 * r.period());
            let advected = x.clone();
            let cell_end = mat_mul(f_tau, b0);
            let end = Lattice::new([cell_end[0][0], cell_end[1][0]], [cell_end[0][1], cell_end[1][1]]).unwrap();
            for xi in &x {
                let s = end.fractional(*xi);
                assert!(s.iter().all(|v| (-1e-9..1.0 + 1e-9).contains(v)), "{name}: left the advected cell {s:?}");
            }
            assert!(end.same_lattice_as(&before, 1e-6));
            r.remap_positions(&mut x);
            assert_eq!(x.len(), 50);
            for (xi, ai) in x.iter().zip(&advected) {
                let s = b0l.fractional(*xi);
                assert!(s.iter().all(|v| (0.0..1.0).contains(v)), "{name}: outside B0 after remap {s:?}");
                let d = b0l.fractional([xi[0] - ai[0], xi[1] - ai[1]]);
                let e = (d[0] - d[0].round()).abs().max((d[1] - d[1].round()).abs());
                worst_step = worst_step.max(e);
                assert!(e < 1e-9, "{name}: remap moved a particle by a non-lattice vector ({e:e})");
            }
            if n <= n_exact {
                let fe = deformation(r.flow(), n as f64 * r.period());
                for (xi, x0i) in x.iter().zip(&x0) {
                    let exact = mat_vec(fe, *x0i);
                    let d = b0l.minimum_image([xi[0] - exact[0], xi[1] - exact[1]]);
                    worst_exact = worst_exact.max(norm(d) / r.area().sqrt());
                }
            }
        }
        let tol = if r.class() == FlowClass::Hyperbolic { 1e-6 } else { 1e-9 };
        assert!(worst_exact < tol, "{name}: trajectory drifted from exact advection mod lattice: {worst_exact:e}");
        // the Cartesian remap agrees with the fractional rule s' = M s mod 1
        let bm =
            mat_mul(b0, [[r.map()[0][0] as f64, r.map()[0][1] as f64], [r.map()[1][0] as f64, r.map()[1][1] as f64]]);
        let old = Lattice::new([bm[0][0], bm[1][0]], [bm[0][1], bm[1][1]]).unwrap();
        for xi in &x0 {
            let s_old = old.wrap(*xi);
            let s_old = old.fractional(s_old);
            let s_new = r.remap_fractional(s_old);
            let mut y = [old.cartesian(s_old)];
            r.remap_positions(&mut y);
            let s_y = b0l.fractional(y[0]);
            let e = (s_y[0] - s_new[0]).abs().max((s_y[1] - s_new[1]).abs());
            assert!(e < 1e-9 || (1.0 - e) < 1e-9, "{name}: fractional and Cartesian remaps differ");
        }
        println!("{name}: per-remap class error {worst_step:e}; |x − exp(Lnτ)x0| mod lattice /√A over {n_exact} periods {worst_exact:e}");
    }
}

#[test]
fn period_index_and_phase() {
    let r = ReproducingLattice::new(&LinearFlow::four_roll(0.5, 1.0).unwrap(), 1.0).unwrap();
    let tau = r.period();
    assert_eq!(r.period_index(0.0), 0);
    assert_eq!(r.period_index(0.5 * tau), 0);
    assert_eq!(r.period_index(2.5 * tau), 2);
    assert_eq!(r.period_index(-0.5 * tau), -1);
    assert!((r.phase(3.25 * tau) - 0.25 * tau).abs() < 1e-12);
    // negative times are the same lattice as the advected one
    let t = -1.3 * tau;
    let direct = mat_mul(deformation(r.flow(), t), matrix_of(&r.initial_basis()));
    let direct = Lattice::new([direct[0][0], direct[1][0]], [direct[0][1], direct[1][1]]).unwrap();
    assert!(direct.same_lattice_as(&r.basis_at(t), 1e-9));
    let q = ReproducingLattice::new(&LinearFlow::quiescent(), 2.0).unwrap();
    assert_eq!(q.period_index(1e9), 0);
    assert!((q.worst_image_spacing() - 1.0).abs() < 1e-15);
}

#[test]
fn bad_input_is_rejected_with_a_named_error() {
    let f = LinearFlow::four_roll(0.5, 1.0).unwrap();
    for area in [f64::NAN, f64::INFINITY, -f64::INFINITY, 0.0, -1.0] {
        let e = ReproducingLattice::new(&f, area).unwrap_err();
        assert_eq!(e.what, "area");
        assert!(e.why.contains("finite") || e.why.contains("positive"), "{}", e.why);
    }
    let shear = LinearFlow::four_roll(0.0, 1.0).unwrap();
    for aspect in [0.0, -2.0, f64::NAN] {
        let o = ReproducingOptions { shear_aspect: aspect, ..Default::default() };
        assert_eq!(ReproducingLattice::with_options(&shear, 1.0, o).unwrap_err().what, "shear_aspect");
    }
}
