//! Far-field mobility in free space: the isolated sphere, the pair functions against their
//! closed forms (Kim & Karrila tensor forms, scalar functions of Durlofsky, Brady & Bossis 1987),
//! Batchelor & Green's far-field relative velocity, symmetry and positive definiteness; the
//! even-sector algebra (stresslet basis, rotation) against the Cartesian tensors written out.

mod common;

use common::*;
use monolayer_sd::farfield::kernel::{free_space_derivatives, pair_block};
use monolayer_sd::farfield::FarFieldMobility;
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::sector::{components_of, stresslet_basis};
use monolayer_sd::solver::dense::{DenseSolver, Formulation};
use monolayer_sd::solver::HydrodynamicSolver;
use monolayer_sd::system::Domain;
use std::f64::consts::PI;

fn flows() -> Vec<(&'static str, LinearFlow)> {
    vec![
        ("shear", LinearFlow::new([[0.0, 1.0], [0.0, 0.0]]).unwrap()),
        ("strain", LinearFlow::new([[0.7, 0.0], [0.0, -0.7]]).unwrap()),
        ("rotation", LinearFlow::four_roll(-1.0, 2.0).unwrap()),
        ("mixed", LinearFlow::new([[0.3, 1.2], [-0.4, -0.3]]).unwrap()),
    ]
}

#[test]
fn isolated_sphere_follows_the_flow_with_the_einstein_stresslet() {
    let (a, mu) = (0.7, 2.5);
    for (name, flow) in flows() {
        for form in [Formulation::Mobility, Formulation::Resistance] {
            let s = suspension(vec![[3.0, -1.0]], Domain::Unbounded, flow, a, mu);
            let sol = DenseSolver::new().formulation(form).solve(&s).unwrap();
            let uinf = flow.velocity_at([3.0, -1.0]);
            let e = flow.strain_rate();
            let st = sol.stresslets[0];
            let k = 20.0 / 3.0 * PI * mu * a.powi(3);
            assert!(
                (sol.velocities[0][0] - uinf[0]).abs() < 1e-12 && (sol.velocities[0][1] - uinf[1]).abs() < 1e-12,
                "{name}"
            );
            assert!((sol.angular_velocities[0] - flow.angular_velocity()).abs() < 1e-12, "{name}");
            for (got, want) in [(st.xx, e.xx), (st.xy, e.xy), (st.yy, e.yy), (st.zz, 0.0)] {
                assert!((got - k * want).abs() < 1e-12 * k.max(1.0), "{name}: S {got} vs {}", k * want);
            }
        }
    }
}

/// Kim & Karrila (1991) tensor forms with `d = (x_source − x_target)/r`, response at the target.
fn kk_response(
    d: [f64; 3],
    sc: &Scalars,
    f: [f64; 3],
    t: [f64; 3],
    s: [[f64; 3]; 3],
) -> ([f64; 3], [f64; 3], [[f64; 3]; 3]) {
    let del = |i: usize, j: usize| if i == j { 1.0 } else { 0.0 };
    let eps = |i: usize, j: usize, k: usize| {
        ((i as i32 - j as i32) * (j as i32 - k as i32) * (k as i32 - i as i32)) as f64 / 2.0
    };
    let mut u = [0.0; 3];
    let mut w = [0.0; 3];
    let mut e = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let a = sc.xa * d[i] * d[j] + sc.ya * (del(i, j) - d[i] * d[j]);
            let c = sc.xc * d[i] * d[j] + sc.yc * (del(i, j) - d[i] * d[j]);
            let mut b = 0.0;
            for k in 0..3 {
                b += sc.yb * eps(i, j, k) * d[k];
            }
            u[i] += a * f[j];
            w[i] += b * f[j] + c * t[j];
        }
    }
    for i in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                let g = sc.xg * (d[i] * d[j] - del(i, j) / 3.0) * d[k]
                    + sc.yg * (d[i] * del(j, k) + d[j] * del(i, k) - 2.0 * d[i] * d[j] * d[k]);
                let mut h = 0.0;
                for l in 0..3 {
                    h += sc.yh * (eps(i, k, l) * d[l] * d[j] + eps(j, k, l) * d[l] * d[i]);
                }
                e[i][j] += g * f[k] + h * t[k];
                for l in 0..3 {
                    let d0 = 1.5 * (d[i] * d[j] - del(i, j) / 3.0) * (d[k] * d[l] - del(k, l) / 3.0);
                    let d1 = 0.5
                        * (d[i] * del(j, l) * d[k]
                            + d[j] * del(i, l) * d[k]
                            + d[i] * del(j, k) * d[l]
                            + d[j] * del(i, k) * d[l]
                            - 4.0 * d[i] * d[j] * d[k] * d[l]);
                    let d2 = 0.5
                        * (del(i, k) * del(j, l) + del(j, k) * del(i, l) - del(i, j) * del(k, l)
                            + d[i] * d[j] * del(k, l)
                            + del(i, j) * d[k] * d[l]
                            - d[i] * del(j, l) * d[k]
                            - d[j] * del(i, l) * d[k]
                            - d[i] * del(j, k) * d[l]
                            - d[j] * del(i, k) * d[l]
                            + d[i] * d[j] * d[k] * d[l]);
                    e[i][j] += (sc.xm * d0 + sc.ym * d1 + sc.zm * d2) * s[k][l];
                }
            }
        }
    }
    (u, w, e)
}

/// The closed forms of theory.md §2 (6πμ scaling, a = 1), divided by 6π.
struct Scalars {
    xa: f64,
    ya: f64,
    yb: f64,
    xc: f64,
    yc: f64,
    xg: f64,
    yg: f64,
    yh: f64,
    xm: f64,
    ym: f64,
    zm: f64,
}

fn closed_forms(r: f64) -> Scalars {
    let k = 1.0 / (6.0 * PI);
    Scalars {
        xa: k * (1.5 / r - 1.0 / r.powi(3)),
        ya: k * (0.75 / r + 0.5 / r.powi(3)),
        yb: k * (-0.75 / r.powi(2)),
        xc: k * (0.75 / r.powi(3)),
        yc: k * (-0.375 / r.powi(3)),
        xg: k * (2.25 / r.powi(2) - 3.6 / r.powi(4)),
        yg: k * (1.2 / r.powi(4)),
        yh: k * (-1.125 / r.powi(3)),
        xm: k * (-4.5 / r.powi(3) + 10.8 / r.powi(5)),
        ym: k * (2.25 / r.powi(3) - 7.2 / r.powi(5)),
        zm: k * (1.8 / r.powi(5)),
    }
}

#[test]
fn pair_blocks_match_the_closed_form_scalar_functions() {
    let y = stresslet_basis();
    for &r in &[2.0, 2.3, 3.7, 10.0] {
        for &theta in &[0.0, 0.4, 2.1, -1.3] {
            let x = [r * f64::cos(theta), r * f64::sin(theta)];
            let blk = pair_block(x, &free_space_derivatives(r));
            let d = [-x[0] / r, -x[1] / r, 0.0];
            let sc = closed_forms(r);
            // columns that the KK forms give directly: F_x, F_y (all rows), T_z (Ω, E rows), S (E rows)
            for p in 0..6 {
                let (mut f, mut t, mut s) = ([0.0; 3], [0.0; 3], [[0.0; 3]; 3]);
                match p {
                    0 => f[0] = 1.0,
                    1 => f[1] = 1.0,
                    2 => t[2] = 1.0,
                    _ => s = y[p - 3],
                }
                let (u, w, e) = kk_response(d, &sc, f, t, s);
                let want = {
                    let c = components_of(&e);
                    [u[0], u[1], w[2], c[0], c[1], c[2]]
                };
                let rows: &[usize] = match p {
                    0 | 1 => &[0, 1, 2, 3, 4, 5],
                    2 => &[2, 3, 4, 5],
                    _ => &[3, 4, 5],
                };
                for &q in rows {
                    assert!(
                        (blk[q][p] - want[q]).abs() < 1e-14,
                        "r={r} θ={theta} M[{q}][{p}] = {} vs KK {}",
                        blk[q][p],
                        want[q]
                    );
                }
            }
            // symmetry of the pair: M_ab(x) = M_ba(−x)ᵀ
            let back = pair_block([-x[0], -x[1]], &free_space_derivatives(r));
            for q in 0..6 {
                for p in 0..6 {
                    assert!((blk[q][p] - back[p][q]).abs() < 1e-15);
                }
            }
        }
    }
}

#[test]
fn a_stokeslet_turns_fluid_the_way_physics_says() {
    // Force +y on a source at the origin; a target on the +x axis sees u_y > 0 and, as u_y
    // decays with x, a negative vorticity Ω_z = −1/(8π r²) (direct from the Oseen tensor).
    let r = 5.0;
    let blk = pair_block([r, 0.0], &free_space_derivatives(r));
    assert!(blk[1][1] > 0.0);
    assert!((blk[2][1] + 1.0 / (8.0 * PI * r * r)).abs() < 1e-15);
}

fn relative_velocity(r: f64, dir: [f64; 2], flow: LinearFlow) -> [f64; 2] {
    let h = [0.5 * r * dir[0], 0.5 * r * dir[1]];
    let s = suspension(vec![[-h[0], -h[1]], h], Domain::Unbounded, flow, 1.0, 1.0);
    let sol = DenseSolver::new().formulation(Formulation::Mobility).solve(&s).unwrap();
    [sol.velocities[1][0] - sol.velocities[0][0], sol.velocities[1][1] - sol.velocities[0][1]]
}

#[test]
fn force_free_pair_in_strain_has_the_batchelor_green_far_field() {
    // Batchelor & Green (1972): V = E·r − [A r̂r̂ + B(I − r̂r̂)]·E·r with
    // A = 5/r³ − 8/r⁵ + O(r⁻⁶), B = (16/3)/r⁵ + O(r⁻⁸) for equal spheres (r in radii).
    let flow = LinearFlow::new([[1.0, 0.0], [0.0, -1.0]]).unwrap();
    for &r in &[20.0, 40.0, 80.0] {
        let v = relative_velocity(r, [1.0, 0.0], flow);
        let a = 1.0 - v[0] / r;
        let c5 = (a * r.powi(3) - 5.0) * r * r;
        assert!((c5 + 8.0).abs() < 30.0 / r, "r={r}: (A r³ − 5) r² = {c5}, want → −8");
        // along the diagonal E·r̂ ⟂ r̂, so V = (1 − B) E·r
        let d = std::f64::consts::FRAC_1_SQRT_2;
        let v = relative_velocity(r, [d, d], flow);
        let er = [r * d, -r * d];
        let b = 1.0 - (v[0] * er[0] + v[1] * er[1]) / (er[0] * er[0] + er[1] * er[1]);
        assert!((b * r.powi(5) - 16.0 / 3.0).abs() < 0.05, "r={r}: B r⁵ = {}", b * r.powi(5));
    }
    // the leading coefficient itself, to the precision the expansion allows
    let r = 200.0;
    let a = 1.0 - relative_velocity(r, [1.0, 0.0], flow)[0] / r;
    assert!((a * r.powi(3) - 5.0).abs() < 1e-3);
}

#[test]
fn free_space_mobility_is_symmetric_positive_definite() {
    for seed in [1u64, 2, 3] {
        let pos = random_positions(60, 30.0, 0.01, false, seed);
        let m = FarFieldMobility::unbounded(&pos).into_matrix();
        let asym = {
            let mt = m.transpose().to_owned();
            max_abs_diff(&m, &mt)
        };
        assert!(asym < 1e-15 * max_abs(&m) * 10.0, "asymmetry {asym}");
        let ev = m.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
        let (lo, hi) = (ev[0], ev[ev.len() - 1]);
        println!("seed {seed}: eigenvalues of M∞ in [{lo:.3e}, {hi:.3e}], condition {:.1}", hi / lo);
        assert!(lo > 0.0);
    }
}

// ---------------------------------------------------------------- even-sector algebra

/// `Q(θ)`, the Cartesian rotation about `z`.
fn rotation_z(th: f64) -> [[f64; 3]; 3] {
    [[th.cos(), -th.sin(), 0.0], [th.sin(), th.cos(), 0.0], [0.0, 0.0, 1.0]]
}

fn mat3_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

/// `(s1, s2, s3)` of a symmetric tensor written out from the basis definition
/// `Y1 = (xx − yy)/√2, Y2 = (xy + yx)/√2, Y3 = (2zz − xx − yy)/√6`.
fn basis_components(t: &[[f64; 3]; 3]) -> [f64; 3] {
    let (r2, r6) = (2f64.sqrt(), 6f64.sqrt());
    [(t[0][0] - t[1][1]) / r2, (t[0][1] + t[1][0]) / r2, (2.0 * t[2][2] - t[0][0] - t[1][1]) / r6]
}

/// The traceless tensor `Σ c_α Y_α` written out entry by entry.
fn basis_tensor(c: &[f64; 3]) -> [[f64; 3]; 3] {
    let (r2, r6) = (2f64.sqrt(), 6f64.sqrt());
    let (xx, yy, zz, xy) = (c[0] / r2 - c[2] / r6, -c[0] / r2 - c[2] / r6, 2.0 * c[2] / r6, c[1] / r2);
    [[xx, xy, 0.0], [xy, yy, 0.0], [0.0, 0.0, zz]]
}

/// The lab-frame sector vector of `(F, T_z, S)` turned by `Q(θ)`: `F → QF`, `T_z` stays,
/// `S → Q S Qᵀ` (Cartesian, through `basis_tensor` and `basis_components`).
fn turned(v: &[f64; 6], th: f64) -> [f64; 6] {
    let q = rotation_z(th);
    let mut qt = q;
    for (i, row) in qt.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = q[j][i];
        }
    }
    let s = basis_components(&mat3_mul(&mat3_mul(&q, &basis_tensor(&[v[3], v[4], v[5]])), &qt));
    [q[0][0] * v[0] + q[0][1] * v[1], q[1][0] * v[0] + q[1][1] * v[1], v[2], s[0], s[1], s[2]]
}

/// The 6×6 matrix of [`turned`] (its columns are the turned unit vectors).
fn turning_matrix(th: f64) -> [[f64; 6]; 6] {
    let cols: [[f64; 6]; 6] = std::array::from_fn(|k| turned(&std::array::from_fn(|i| f64::from(i == k)), th));
    std::array::from_fn(|i| std::array::from_fn(|k| cols[k][i]))
}

#[test]
fn the_stresslet_basis_and_its_components_are_the_written_out_tensors() {
    use monolayer_sd::sector::{tensor_of, InPlaneTensor};
    let y = stresslet_basis();
    for a in 0..3 {
        let e: [f64; 3] = std::array::from_fn(|b| f64::from(a == b));
        let want = basis_tensor(&e);
        for i in 0..3 {
            for j in 0..3 {
                assert!((y[a][i][j] - want[i][j]).abs() < 1e-15, "Y{} [{i}][{j}]", a + 1);
            }
        }
    }
    // a general (non-symmetric, non-traceless) tensor: the components see its symmetric
    // traceless part only
    let t = [[0.3, -1.1, 0.4], [0.8, 0.5, -0.2], [0.7, 0.9, -1.4]];
    let (got, want) = (components_of(&t), basis_components(&t));
    assert!((0..3).all(|a| (got[a] - want[a]).abs() < 1e-15), "{got:?} vs {want:?}");
    let c = [0.7, -1.3, 0.45];
    let (got, want) = (tensor_of(&c), basis_tensor(&c));
    assert!((0..3).all(|i| (0..3).all(|j| (got[i][j] - want[i][j]).abs() < 1e-15)), "{got:?} vs {want:?}");
    let p = InPlaneTensor::from_components(&c);
    assert!(
        [p.xx - want[0][0], p.xy - want[0][1], p.yy - want[1][1], p.zz - want[2][2]].iter().all(|d| d.abs() < 1e-15),
        "{p:?}"
    );
    let q = InPlaneTensor { xx: 0.3, xy: -1.1, yy: 0.5, zz: -0.6 };
    let (got, want) = (q.components(), basis_components(&[[0.3, -1.1, 0.0], [-1.1, 0.5, 0.0], [0.0, 0.0, -0.6]]));
    assert!((0..3).all(|a| (got[a] - want[a]).abs() < 1e-15), "{got:?} vs {want:?}");
    let s = q.scaled(-1.7);
    assert_eq!([s.xx, s.xy, s.yy, s.zz], [0.3 * -1.7, -1.1 * -1.7, 0.5 * -1.7, -0.6 * -1.7]);
}

#[test]
fn the_sector_rotation_is_the_cartesian_rotation_of_forces_torques_and_stresslets() {
    use monolayer_sd::sector::SectorRotation;
    let v = [0.3, -1.1, 0.5, 0.9, -0.2, 1.7];
    let b: [[f64; 6]; 6] = std::array::from_fn(|i| std::array::from_fn(|j| ((i * 7 + j * 3) % 11) as f64 - 4.5));
    for th in [0.7, 2.3, -1.1] {
        let r = SectorRotation::new(f64::cos(th), f64::sin(th));
        let m = turning_matrix(th);
        let close = |a: &[f64], b: &[f64], what: &str| {
            assert!(a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-14), "θ={th} {what}: {a:?} vs {b:?}");
        };
        close(&r.back(&v), &turned(&v, th), "R v");
        close(&r.to_frame(&v), &turned(&v, -th), "Rᵀ v");
        // R B Rᵀ and B Rᵀ against the products with the Cartesian turning matrix
        let bt: [[f64; 6]; 6] =
            std::array::from_fn(|i| std::array::from_fn(|j| (0..6).map(|k| b[i][k] * m[j][k]).sum()));
        let rbt: [[f64; 6]; 6] =
            std::array::from_fn(|i| std::array::from_fn(|j| (0..6).map(|k| m[i][k] * bt[k][j]).sum()));
        let mut cols = b;
        r.rotate_columns(&mut cols);
        let conj = r.conjugate(&b);
        for i in 0..6 {
            close(&cols[i], &bt[i], "B Rᵀ");
            close(&conj[i], &rbt[i], "R B Rᵀ");
        }
    }
}

#[test]
fn the_fourier_kernel_is_the_transform_of_the_real_space_kernel() {
    // For ψ̂(K) = w e^{−K²/4} (so b = K² ψ̂ in `fourier_block`) the generating function is the
    // Gaussian ψ(r) = w π^{−3/2} e^{−r²}, whose radial derivatives are ψ_m = (−2)^m ψ: the
    // real-space block `pair_block(x)` must be (2π)⁻³ ∫ [Re M̂(K) cos K·x − Im M̂(K) sin K·x] d³K.
    // The integrand is smooth and decays as a Gaussian, so the midpoint rule on a cube
    // |K_i| ≤ 14 converges spectrally; its aliases sit at x + 8.5 m (weight e^{−49}).
    use monolayer_sd::farfield::kernel::{fourier_block, KernelDerivatives};
    let weights = [1.0, 0.7, 1.3]; // UF, UC, DC
    let (period, kmax) = (8.5, 14.0);
    let h = 2.0 * PI / period;
    let n = (kmax / h).ceil() as i32;
    let nodes: Vec<f64> = (-n..n).map(|i| (f64::from(i) + 0.5) * h).collect();
    for x in [[1.1f64, -0.7], [0.3, 1.6]] {
        let r2 = x[0] * x[0] + x[1] * x[1];
        let gauss = |w: f64| -> [f64; 5] {
            let psi = w * PI.powf(-1.5) * (-r2).exp();
            std::array::from_fn(|m| if m == 0 { 0.0 } else { (-2f64).powi(m as i32) * psi })
        };
        let d = KernelDerivatives { uf: gauss(weights[0]), uc: gauss(weights[1]), dc: gauss(weights[2]) };
        let real = pair_block(x, &d);
        let mut sum = [[0.0; 6]; 6];
        for &kx in &nodes {
            for &ky in &nodes {
                for &kz in &nodes {
                    let k2 = kx * kx + ky * ky + kz * kz;
                    let g = k2 * (-k2 / 4.0).exp();
                    let (re, im) = fourier_block([kx, ky, kz], weights.map(|w| w * g));
                    let (c, s) = ((kx * x[0] + ky * x[1]).cos(), (kx * x[0] + ky * x[1]).sin());
                    for q in 0..6 {
                        for p in 0..6 {
                            sum[q][p] += c * re[q][p] - s * im[q][p];
                        }
                    }
                }
            }
        }
        let norm = h.powi(3) / (2.0 * PI).powi(3);
        let scale = real.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let err = (0..36).map(|i| (sum[i / 6][i % 6] * norm - real[i / 6][i % 6]).abs()).fold(0.0, f64::max);
        println!("x = {x:?}: max |transform − pair_block| = {:.1e} of the largest entry {scale:.3e}", err / scale);
        // every entry, so that a NaN fails too
        assert!(
            (0..36).all(|i| (sum[i / 6][i % 6] * norm - real[i / 6][i % 6]).abs() < 5e-14 * scale),
            "x = {x:?}: {:.1e}",
            err / scale
        );
    }
}

#[test]
fn an_isolated_sphere_has_the_stokes_mobilities() {
    // U = F/(6πμa), Ω = T/(8πμa³), E = S/((20/3)πμa³) (Stokes; Kim & Karrila ch. 2), a = μ = 1,
    // and no coupling between them
    let m = FarFieldMobility::unbounded(&[[0.4, -2.0]]).into_matrix();
    let want = [6.0, 6.0, 8.0, 20.0 / 3.0, 20.0 / 3.0, 20.0 / 3.0].map(|k| 1.0 / (k * PI));
    for q in 0..6 {
        for p in 0..6 {
            let w = if p == q { want[q] } else { 0.0 };
            assert!((m[(q, p)] - w).abs() < 1e-16, "M[{q}][{p}] = {} vs {w}", m[(q, p)]);
        }
    }
}
