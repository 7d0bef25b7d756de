//! The O(c²) pair theory of a dilute monolayer in simple shear (`rheology::dilute`), checked
//! against routes that share nothing with its stream-function construction: direct
//! integration of the pair trajectory equations, an exact identity between its two quadratures,
//! Stokes reversibility, and its own convergence.

use monolayer_sd::rheology::dilute::{dilute_shear_stress, DiluteShearSettings, DiluteShearStress};
use monolayer_sd::twobody::relative_motion::{pair_trajectory_in_shear, TrajectoryOptions};

fn theory(roughness: Option<f64>) -> DiluteShearStress {
    dilute_shear_stress(&DiluteShearSettings { roughness, ..Default::default() }).unwrap()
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
