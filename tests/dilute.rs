//! The O(c²) pair theory of a dilute monolayer in simple shear (`rheology::dilute`), checked
//! against routes that share nothing with its stream-function construction: direct
//! integration of the pair trajectory equations, an exact identity between its two quadratures,
//! Stokes reversibility, and its own convergence.

use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lubrication::{LubricationParameters, DEFAULT_MIN_GAP, MAX_CUTOFF};
use monolayer_sd::rheology::dilute::{
    dilute_shear_stress, DilutePairDistribution, DiluteShearSettings, DiluteShearStress,
};
use monolayer_sd::rheology::flow_response;
use monolayer_sd::sector::InPlaneTensor;
use monolayer_sd::solver::dense::dense_solver_with;
use monolayer_sd::solver::HydrodynamicSolver;
use monolayer_sd::system::{Domain, HydrodynamicLevel, Suspension};
use monolayer_sd::twobody::relative_motion::{pair_trajectory_in_shear, TrajectoryOptions};
use std::f64::consts::PI;

fn theory(roughness: Option<f64>) -> DiluteShearStress {
    dilute_shear_stress(&DiluteShearSettings { roughness, ..Default::default() }).unwrap()
}

/// Gauss–Legendre nodes and weights on [−1, 1] (Newton on the Legendre recurrence).
fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let (mut x, mut w) = (vec![0.0; n], vec![0.0; n]);
    for i in 0..n {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let dp = n as f64 * (z * p1 - p0) / (z * z - 1.0);
            let dz = p1 / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                let (mut q0, mut q1) = (1.0, z);
                for k in 2..=n {
                    let q2 = ((2 * k - 1) as f64 * z * q1 - (k - 1) as f64 * q0) / k as f64;
                    q0 = q1;
                    q1 = q2;
                }
                let dq = n as f64 * (z * q1 - q0) / (z * z - 1.0);
                x[i] = z;
                w[i] = 2.0 / ((1.0 - z * z) * dq * dq);
                break;
            }
        }
    }
    (x, w)
}

#[test]
fn critical_gap_is_the_closest_approach_of_the_limiting_open_trajectory() {
    // stream function: F + G = K∞ on the y axis; trajectories: the closest gap of smooth pairs
    // as the upstream offset goes to zero (RK45 on the Batchelor–Green equations)
    let h_c = theory(None).critical_gap;
    let closest = |y0: f64| {
        pair_trajectory_in_shear(60.0, y0, None, TrajectoryOptions::default()).unwrap().closest_distance - 2.0
    };
    let (a, b) = (closest(0.003), closest(0.001));
    assert!(a > b && b > h_c * 0.999, "closest gaps fall towards h_c from above: {a:e}, {b:e}, h_c {h_c:e}");
    assert!((b - h_c).abs() < 1e-3 * h_c, "closest gap at offset 1e-3 {b:e} against the critical gap {h_c:e}");
    assert!(h_c > 4e-5 && h_c < 5e-5, "h_c = {h_c:e}");
}

#[test]
fn every_colliding_pair_leaves_on_the_stream_function_exit_trajectory() {
    for delta in [1e-2, 1e-3] {
        let y_c = theory(Some(delta)).exit_offset.unwrap();
        for y0 in [0.3, 0.05] {
            let t = pair_trajectory_in_shear(60.0, y0, Some(delta), TrajectoryOptions::default()).unwrap();
            assert!(t.contact.is_some(), "δ = {delta}, y0 = {y0}: the pair must touch");
            // at x = 60 the trajectory is within O(x⁻²) of its far offset
            assert!((t.exit_offset - y_c).abs() < 1e-4, "δ = {delta}, y0 = {y0}: {} against y_c {y_c}", t.exit_offset);
        }
    }
}

#[test]
fn the_exit_line_carries_exactly_the_out_of_plane_stress_the_wake_lost() {
    // ΔS_zz = (d·E·d) p_zz(r) and (d·E·d) dt = dr/(α r) on any trajectory, so ∫ΔS_zz dt from the
    // contact ring outwards is the same on every trajectory leaving it: the wake's missing
    // bulk zz (the smooth bulk has none) equals the exit line's, computed by a different
    // (one-dimensional) quadrature
    for delta in [1e-2, 1e-3] {
        let t = theory(Some(delta));
        let (b, e) = (t.bulk.zz, t.exit_line.zz);
        assert!(b.abs() > 1.0, "δ = {delta}: bulk zz {b}");
        assert!((b + e).abs() < 1e-5 * b.abs(), "δ = {delta}: bulk zz {b} against exit zz {e}");
    }
}

#[test]
fn smooth_pairs_have_no_normal_stress_differences_and_rough_pairs_a_negative_n1() {
    let smooth = theory(None);
    assert!(smooth.n_in_coefficient.abs() < 1e-12 && smooth.n_out_coefficient.abs() < 1e-12);
    assert!(smooth.viscosity_coefficient > 1.0 && smooth.viscosity_coefficient < 3.0);
    let (d2, d3) = (theory(Some(1e-2)), theory(Some(1e-3)));
    // Wilson & Davis (2002, JFM 452:425, abstract): N1 < 0 at O(c²), |N1| growing with the roughness
    assert!(d2.n_in_coefficient < 0.0 && d3.n_in_coefficient < 0.0);
    assert!(d2.n_in_coefficient < d3.n_in_coefficient);
    // roughness lowers the viscosity (same source)
    assert!(
        d2.viscosity_coefficient < d3.viscosity_coefficient && d3.viscosity_coefficient < smooth.viscosity_coefficient
    );
    // the flux through contact is the stream-function difference, and the offset its square root
    assert!((d2.exit_offset.unwrap().powi(2) - 2.0 * d2.contact_flux.unwrap()).abs() < 1e-12);
}

#[test]
fn the_coefficients_are_converged_in_the_quadrature() {
    for roughness in [None, Some(1e-2)] {
        let fine = theory(roughness);
        let coarse = dilute_shear_stress(&DiluteShearSettings { roughness, far_gap: 1e3, radial_nodes: 601 }).unwrap();
        for (a, b) in [
            (fine.viscosity_coefficient, coarse.viscosity_coefficient),
            (fine.n_in_coefficient, coarse.n_in_coefficient),
            (fine.n_out_coefficient, coarse.n_out_coefficient),
        ] {
            eprintln!("{roughness:?}: fine {a}, coarse {b}, difference {:.1e}", (a - b).abs());
            assert!((a - b).abs() < 1e-5 * fine.viscosity_coefficient, "{roughness:?}: {a} against {b}");
        }
    }
}

#[test]
fn a_roughness_below_the_critical_gap_or_out_of_range_is_refused() {
    for bad in [2e-5, -1e-3, f64::NAN] {
        let e = dilute_shear_stress(&DiluteShearSettings { roughness: Some(bad), ..Default::default() }).unwrap_err();
        assert!(e.to_string().contains("roughness"), "{bad}: {e}");
    }
}

#[test]
fn the_contact_ring_holds_the_pairs_the_trajectories_spend_in_contact() {
    // g d²r = dψ dt, so the ring's population ∫σ ds (upper half) is ∫ T_contact dψ over the
    // colliding trajectories, ψ = y∞²/2 + K∞ upstream: ∫_0^{y_c} T_contact(y) y dy, with the
    // contact time T_contact of each trajectory from the RK45 integration of the pair equations
    let delta = 1e-2;
    let t = theory(Some(delta));
    let population = t.contact_number_coefficient * std::f64::consts::PI / 2.0;
    let y_c = t.exit_offset.unwrap();
    // y = y_c (1 − s²): T_contact ∝ √(y_c − y) near the grazing trajectory, smooth in s
    let n = 40;
    let (mut sum, mut prev) = (0.0, 0.0);
    for i in 1..=n {
        let s = i as f64 / n as f64;
        let y = y_c * (1.0 - s * s);
        let f = if y <= 0.0 {
            0.0
        } else {
            let tr = pair_trajectory_in_shear(200.0, y, Some(delta), TrajectoryOptions::default()).unwrap();
            tr.contact.map_or(0.0, |c| c.duration) * y * 2.0 * y_c * s
        };
        sum += 0.5 * (f + prev) / n as f64;
        prev = f;
    }
    eprintln!("ring population: trajectories {sum}, ring {population}");
    assert!((sum - population).abs() < 3e-3 * population, "trajectories {sum} against the ring {population}");
}
#[test]
fn the_bulk_stress_is_the_lab_frame_pair_stresslet_integrated_over_the_pair_distribution() {
    // Σ₂ bulk = ∫ (S¹ + S² − 2S₀) g d²r over the upper half plane off contact, by a route that
    // shares only the two-sphere solver and g with the module: each stresslet solved directly
    // in the lab frame (a force- and torque-free pair at angle θ in the simple shear u = (y, 0);
    // the rotation part of the flow adds no stresslet), no pair-frame decomposition, no table of
    // responses; θ between the populated bounds found by bisection on g, Gauss–Legendre panels
    // in v = √(ln(r − 2) − ln ξ_lo) (rough: the bounds open like √(r − r_c) at contact), the r⁻³
    // tail of the excess stresslet beyond the table. Smooth spheres are integrated from the
    // two-body table's gap floor 1e-6: what the module adds below it is its near tail.
    for roughness in [Some(1e-2), None] {
        bulk_against_the_lab_frame(roughness);
    }
}

fn bulk_against_the_lab_frame(roughness: Option<f64>) {
    let t = theory(roughness);
    let far_gap = DiluteShearSettings::default().far_gap;
    let pairs = DilutePairDistribution::new(roughness, far_gap).unwrap();
    let solver = dense_solver_with(LubricationParameters::new(MAX_CUTOFF, DEFAULT_MIN_GAP).unwrap());
    let s0_xy = 20.0 / 3.0 * PI * 0.5;
    let excess = |r: f64, th: f64| -> [f64; 4] {
        let (s, c) = th.sin_cos();
        let pos = vec![[-0.5 * r * c, -0.5 * r * s], [0.5 * r * c, 0.5 * r * s]];
        let shear = LinearFlow::new([[0.0, 1.0], [0.0, 0.0]]).unwrap();
        let pair =
            Suspension::new(1.0, 1.0, pos, vec![], vec![], Domain::Unbounded, shear, HydrodynamicLevel::FTS).unwrap();
        let sol = solver.prepare(&pair).unwrap().solve(&[[0.0; 2]; 2], &[0.0; 2], true).unwrap();
        let (a, b) = (&sol.stresslets[0], &sol.stresslets[1]);
        [a.xx + b.xx, a.xy + b.xy - 2.0 * s0_xy, a.yy + b.yy, a.zz + b.zz]
    };
    let g_at = |r: f64, th: f64| pairs.g([r * th.cos(), r * th.sin()]);
    let bisect = |r: f64, mut inside: f64, mut outside: f64| {
        for _ in 0..60 {
            let mid = 0.5 * (inside + outside);
            if g_at(r, mid) > 0.0 {
                inside = mid
            } else {
                outside = mid
            }
        }
        0.5 * (inside + outside)
    };
    let (gx, gw) = gauss_legendre(12);
    // ∫_{θa}^{θb} ΔS g dθ at r (g depends on r only where populated)
    let ring_integral = |r: f64| -> [f64; 4] {
        let (a, b) = if roughness.is_some() { (bisect(r, 0.5 * PI, 0.0), bisect(r, 0.5 * PI, PI)) } else { (0.0, PI) };
        let g = g_at(r, 0.5 * PI);
        let mut sum = [0.0; 4];
        for (x, w) in gx.iter().zip(&gw) {
            let th = a + 0.5 * (b - a) * (x + 1.0);
            let e = excess(r, th);
            for k in 0..4 {
                sum[k] += 0.5 * (b - a) * w * g * e[k];
            }
        }
        sum
    };
    let (u0, u1) = (roughness.unwrap_or(1e-6).ln(), far_gap.ln());
    let v_max = (u1 - u0).sqrt();
    let panels = 12;
    let (px, pw) = gauss_legendre(8);
    let mut bulk = [0.0; 4];
    for p in 0..panels {
        let (va, vb) = (v_max * p as f64 / panels as f64, v_max * (p + 1) as f64 / panels as f64);
        for (x, w) in px.iter().zip(&pw) {
            let v = va + 0.5 * (vb - va) * (x + 1.0);
            let xi = (u0 + v * v).exp();
            let r = 2.0 + xi;
            // d²r = r dr dθ, dr = ξ du, du = 2v dv
            let jac = 0.5 * (vb - va) * w * r * xi * 2.0 * v;
            let ti = ring_integral(r);
            for k in 0..4 {
                bulk[k] += jac * ti[k];
            }
        }
    }
    // beyond R the angular integral falls like r⁻³ (the excess stresslet of a distant pair):
    // ∫_R^∞ T(R)(R/r)³ r dr = T(R) R²
    let big_r = 2.0 + far_gap;
    // (just inside the table, where g is defined)
    let last = ring_integral(big_r * (1.0 - 1e-12));
    for k in 0..4 {
        bulk[k] += last[k] * big_r * big_r;
    }
    let far_tail = (last[1] * big_r * big_r).abs();
    let module = [t.bulk.xx, t.bulk.xy, t.bulk.yy, t.bulk.zz];
    let scale = t.bulk.xy.abs();
    for (k, name) in ["xx", "xy", "yy", "zz"].iter().enumerate() {
        let d = (bulk[k] - module[k]).abs() / scale;
        eprintln!("{roughness:?} bulk {name}: lab frame {:.8}, module {:.8}, difference {d:.1e}", bulk[k], module[k]);
    }
    if roughness.is_some() {
        for k in 0..4 {
            let d = (bulk[k] - module[k]).abs();
            assert!(d < 1e-6 * scale, "component {k}: lab frame {} against the module {}", bulk[k], module[k]);
        }
        // the only extrapolated part is the far tail
        let tails = far_tail / t.sigma2.xy.abs();
        eprintln!("tail fraction {:.6e} against {tails:.6e}", t.tail_fraction);
        assert!((t.tail_fraction - tails).abs() < 3e-4 * tails, "tail fraction {} against {tails}", t.tail_fraction);
    } else {
        // smooth: the module's bulk below the gap floor (in xy; the in-plane normal parts
        // vanish by the fore-aft symmetry of g, zz by that of the strain along the line of centres)
        let near = t.bulk.xy - bulk[1];
        for k in [0, 2, 3] {
            assert!((bulk[k] - module[k]).abs() < 1e-5 * scale, "component {k}: {} against {}", bulk[k], module[k]);
        }
        let tails = (far_tail + near.abs()) / t.sigma2.xy.abs();
        // k_η from the pairs above the floor alone (docs/results.md: 2.016 of the 2.19)
        let above = 3.0 * (bulk[1]) / (10.0 * PI * PI);
        eprintln!(
            "smooth: near tail {:.4} of Σ₂xy, far tail {:.1e}; tail fraction {:.6e} against {tails:.6e}; k_η {:.4}, {above:.4} above the floor",
            near / t.sigma2.xy,
            far_tail / t.sigma2.xy.abs(),
            t.tail_fraction,
            t.viscosity_coefficient
        );
        assert!((t.tail_fraction - tails).abs() < 2e-5 * tails, "tail fraction {} against {tails}", t.tail_fraction);
        assert!((above - 2.016).abs() < 1e-3, "k_η above the gap floor {above}");
    }
}

#[test]
fn the_contact_ring_stress_is_the_stress_of_the_held_pairs_along_the_colliding_trajectories() {
    // g d²r = dψ dt: the ring's stress is ∫ dψ ∫_contact S_held dt over the colliding
    // trajectories (ψ = y∞²/2 upstream), with each trajectory's contact arc from the RK45
    // integration of the pair equations, and the pair at contact solved in the lab frame:
    // the free relative velocity in shear gives the sliding rate and the radial rate the
    // contact force λ must cancel (a second solve, the unit force pair, gives the mobility);
    // S_held = stresslets of the held pair − 2S₀ − λ r_c n n (the force dipole)
    let delta = 1e-2;
    let rc = 2.0 + delta;
    let t = theory(Some(delta));
    let y_c = t.exit_offset.unwrap();
    let solver = dense_solver_with(LubricationParameters::new(MAX_CUTOFF, DEFAULT_MIN_GAP).unwrap());
    let s0_xy = 20.0 / 3.0 * PI * 0.5;
    // at contact angle θ: (|dθ/dt|, the held pair's stress [xx, xy, yy, zz], its dipole part)
    let held = |th: f64| -> (f64, [f64; 4], [f64; 3]) {
        let (s, c) = th.sin_cos();
        let pos = vec![[-0.5 * rc * c, -0.5 * rc * s], [0.5 * rc * c, 0.5 * rc * s]];
        let shear = LinearFlow::new([[0.0, 1.0], [0.0, 0.0]]).unwrap();
        let pair =
            Suspension::new(1.0, 1.0, pos, vec![], vec![], Domain::Unbounded, shear, HydrodynamicLevel::FTS).unwrap();
        let problem = solver.prepare(&pair).unwrap();
        let free = problem.solve(&[[0.0; 2]; 2], &[0.0; 2], true).unwrap();
        // unit repulsive pair: +n on sphere 2, −n on sphere 1
        let push = problem.solve(&[[-c, -s], [c, s]], &[0.0; 2], false).unwrap();
        let rel = |u: &[[f64; 2]]| [u[1][0] - u[0][0], u[1][1] - u[0][1]];
        let (vf, vp) = (rel(&free.velocities), rel(&push.velocities));
        let radial = |v: [f64; 2]| v[0] * c + v[1] * s;
        let lambda = (-radial(vf) / radial(vp)).max(0.0);
        let slide = (-vf[0] * s + vf[1] * c).abs() / rc;
        let st = |k: usize| -> [f64; 4] {
            let (a, b) = (&free.stresslets[k], &push.stresslets[k]);
            [a.xx + lambda * b.xx, a.xy + lambda * b.xy, a.yy + lambda * b.yy, a.zz + lambda * b.zz]
        };
        let (s1, s2) = (st(0), st(1));
        let dipole = [-lambda * rc * c * c, -lambda * rc * c * s, -lambda * rc * s * s];
        let stress = [
            s1[0] + s2[0] + dipole[0],
            s1[1] + s2[1] - 2.0 * s0_xy + dipole[1],
            s1[2] + s2[2] + dipole[2],
            s1[3] + s2[3],
        ];
        (slide, stress, dipole)
    };
    let (gx, gw) = gauss_legendre(16);
    let (mut ring, mut dipole) = ([0.0; 4], [0.0; 3]);
    // y∞ = y_c (1 − s²): the contact arc shrinks like √(y_c − y∞) at the grazing trajectory
    for (xs, ws) in gx.iter().zip(&gw) {
        let sv = 0.5 * (xs + 1.0);
        let y = y_c * (1.0 - sv * sv);
        let weight = 0.5 * ws * y * 2.0 * y_c * sv;
        let arc =
            pair_trajectory_in_shear(200.0, y, Some(delta), TrajectoryOptions::default()).unwrap().contact.unwrap();
        let (ta, tb) = (arc.entry[1].atan2(arc.entry[0]), arc.exit[1].atan2(arc.exit[0]));
        for (xt, wt) in gx.iter().zip(&gw) {
            let th = ta + 0.5 * (tb - ta) * (xt + 1.0);
            let (slide, stress, dip) = held(th);
            // dt = dθ / |dθ/dt|
            let w = weight * 0.5 * (ta - tb).abs() * wt / slide;
            for k in 0..4 {
                ring[k] += w * stress[k];
            }
            for k in 0..3 {
                dipole[k] += w * dip[k];
            }
        }
    }
    let scale = t.ring.xx.abs().max(t.ring.xy.abs());
    let module = [t.ring.xx, t.ring.xy, t.ring.yy, t.ring.zz];
    let module_dipole = [t.contact.xx, t.contact.xy, t.contact.yy];
    for k in 0..4 {
        eprintln!(
            "ring [{k}]: trajectories {:.6}, module {:.6}, difference {:.1e}",
            ring[k],
            module[k],
            (ring[k] - module[k]).abs() / scale
        );
    }
    for k in 0..3 {
        eprintln!(
            "dipole [{k}]: trajectories {:.6}, module {:.6}, difference {:.1e}",
            dipole[k],
            module_dipole[k],
            (dipole[k] - module_dipole[k]).abs() / scale
        );
    }
    for k in 0..4 {
        assert!(
            (ring[k] - module[k]).abs() < 1e-3 * scale,
            "ring component {k}: {} against the module {}",
            ring[k],
            module[k]
        );
    }
    for k in 0..3 {
        assert!(
            (dipole[k] - module_dipole[k]).abs() < 1e-3 * scale,
            "dipole component {k}: {} against {}",
            dipole[k],
            module_dipole[k]
        );
    }
}

#[test]
fn the_coefficients_are_the_measures_of_the_einstein_plus_pair_stress() {
    // Σᵖ = n S₀ + n² Σ₂ with n = c/π (unit radius) and S₀ = (20/3)π E in the shear
    // E = [[0, ½], [½, 0]], read through the product's stress measures (`flow_response`, the
    // definitions in docs/theory.md): η/η_dil = 1 + k_η c, N_in/(μaγ̇c) = k_in c,
    // N_out/(μaγ̇c) = k_out c; the contact dipole alone gives its shares of k_η and k_in
    let strain = InPlaneTensor { xx: 0.0, xy: 0.5, yy: 0.0, zz: 0.0 };
    let c = 1e-3;
    let n = c / PI;
    for roughness in [None, Some(1e-2)] {
        let t = theory(roughness);
        let mut total = strain.scaled(n * 20.0 / 3.0 * PI);
        for (a, b) in [
            (&mut total.xx, t.sigma2.xx),
            (&mut total.xy, t.sigma2.xy),
            (&mut total.yy, t.sigma2.yy),
            (&mut total.zz, t.sigma2.zz),
        ] {
            *a += n * n * b;
        }
        let m = flow_response(&total, &strain, 1.0, 1.0, c).unwrap();
        let contact = flow_response(&t.contact.scaled(n * n), &strain, 1.0, 1.0, c).unwrap();
        let pairs = [
            ((m.viscosity_ratio - 1.0) / c, t.viscosity_coefficient),
            (m.normal_in_plane / c, t.n_in_coefficient),
            (m.normal_out_of_plane / c, t.n_out_coefficient),
            (contact.viscosity_ratio / c, t.contact_viscosity_coefficient),
            (contact.normal_in_plane / c, t.contact_n_in_coefficient),
        ];
        for (k, (measured, coefficient)) in pairs.iter().enumerate() {
            eprintln!(
                "{roughness:?} [{k}]: measures {measured:.12}, coefficient {coefficient:.12}, difference {:.1e}",
                (measured - coefficient).abs()
            );
            assert!(
                (measured - coefficient).abs() < 5e-13 * t.viscosity_coefficient,
                "{roughness:?} [{k}]: measures {measured} against {coefficient}"
            );
        }
        if roughness.is_some() {
            // every one of them is exercised
            assert!(pairs.iter().all(|(m, _)| m.abs() > 1e-3), "{pairs:?}");
        }
    }
}
