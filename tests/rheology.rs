//! The rheology of `rheology` (theory.md §8) against its exact properties: the measures of a
//! stress in a flow do not depend on the frame the two are written in, the particle stress of
//! rigid spheres is traceless, and the dilute monolayer has the Einstein-like stress
//! `Σᵖ = (20/3) μ a c E∞` in every flow, component by component.

use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lattice::Lattice;
use monolayer_sd::rheology::{flow_response, particle_stress};
use monolayer_sd::sector::InPlaneTensor;
use monolayer_sd::seeding::{seed, SeedOptions};
use monolayer_sd::solver::dense::DenseSolver;
use monolayer_sd::solver::HydrodynamicSolver;
use monolayer_sd::system::{Domain, HydrodynamicLevel, Suspension};

/// `R T Rᵀ` for the rotation `R` by `theta` about z (`T_zz` unchanged).
fn rotated(t: &InPlaneTensor, theta: f64) -> InPlaneTensor {
    let (c, s) = (theta.cos(), theta.sin());
    InPlaneTensor {
        xx: c * c * t.xx - 2.0 * c * s * t.xy + s * s * t.yy,
        xy: c * s * (t.xx - t.yy) + (c * c - s * s) * t.xy,
        yy: s * s * t.xx + 2.0 * c * s * t.xy + c * c * t.yy,
        zz: t.zz,
    }
}

fn max_abs(t: &InPlaneTensor) -> f64 {
    [t.xx, t.xy, t.yy, t.zz].iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// In simple shear `u = (γ̇y, 0)` the measures are the textbook ones — `η = Σxy/γ̇`,
/// `N_in = Σxx − Σyy`, `N_out = Σzz − (Σxx + Σyy)/2`, the normal stresses over `μ a γ̇ c` — and
/// rotating the stress and the flow together (any angle, so every mix of extension along the
/// axes and along the diagonals) leaves all of them unchanged.
#[test]
fn flow_measures_are_the_shear_ones_and_do_not_depend_on_the_frame() {
    let (mu, a, c, gdot) = (1.3, 0.7, 0.2, 3.0);
    let stress = InPlaneTensor { xx: 2.3, xy: 0.9, yy: -0.4, zz: -1.9 };
    let shear = InPlaneTensor { xx: 0.0, xy: 0.5 * gdot, yy: 0.0, zz: 0.0 };
    let r0 = flow_response(&stress, &shear, mu, a, c).unwrap();
    let scale = mu * a * gdot * c;
    assert!((r0.viscosity - stress.xy / gdot).abs() < 1e-15, "{r0:?}");
    assert!((r0.viscosity_ratio - stress.xy / gdot / (10.0 / 3.0 * mu * a * c)).abs() < 1e-14, "{r0:?}");
    assert!((r0.normal_in_plane - (stress.xx - stress.yy) / scale).abs() < 1e-14, "{r0:?}");
    assert!((r0.normal_out_of_plane - (stress.zz - 0.5 * (stress.xx + stress.yy)) / scale).abs() < 1e-14, "{r0:?}");
    for theta in [0.3, std::f64::consts::FRAC_PI_4, 1.2, 2.0, -0.7] {
        let r = flow_response(&rotated(&stress, theta), &rotated(&shear, theta), mu, a, c).unwrap();
        for (got, want) in [
            (r.viscosity, r0.viscosity),
            (r.viscosity_ratio, r0.viscosity_ratio),
            (r.normal_in_plane, r0.normal_in_plane),
            (r.normal_out_of_plane, r0.normal_out_of_plane),
        ] {
            assert!((got - want).abs() < 1e-14 * want.abs().max(1.0), "θ = {theta}: {r:?} against {r0:?}");
        }
    }
}

/// The stresslet of a rigid sphere is traceless (incompressible fluid, rigid particle), so is the
/// particle stress of any configuration: 20 spheres at c = 0.4 in a four-roll mill, where `Σzz`
/// is measured at 0.021 of the largest component, have `Σxx + Σyy + Σzz = 0` to round-off
/// (measured 1.7e-17 of it).
#[test]
fn the_particle_stress_of_rigid_spheres_is_traceless() {
    let (lat, pos) = seed(&SeedOptions::new(20, 0.4, 3)).unwrap();
    let flow = LinearFlow::four_roll(0.3, 1.0).unwrap();
    let s =
        Suspension::new(1.0, 1.0, pos, vec![], vec![], Domain::Periodic(lat), flow, HydrodynamicLevel::FTS).unwrap();
    let sol = DenseSolver::new().solve(&s).unwrap();
    let st = particle_stress(&sol.stresslets, &[], lat.area());
    let trace = st.xx + st.yy + st.zz;
    println!("Σ = {st:?}, trace {trace:.2e}, Σzz / max {:.3}", st.zz.abs() / max_abs(&st));
    assert!(trace.abs() < 1e-15 * max_abs(&st), "trace {trace:e} of {st:?}");
    assert!(st.zz.abs() > 0.01 * max_abs(&st), "Σzz too small to test the trace: {st:?}");
}

/// Nine spheres at c ≈ 0.003 in four flows — simple shear, planar extension along the axes and
/// along the diagonals, a four-roll mill — have `Σᵖ = (20/3) μ a c E∞` in every in-plane
/// component to the O(c) correction (measured 9.5e-5 of `(20/3) μ a c |E∞|` in shear, 4.3e-4 in
/// the extensions along the axes), and the viscosity ratio is 1 to the same.
#[test]
fn the_dilute_particle_stress_is_the_einstein_monolayer_value_in_every_flow() {
    let l = 3.0 * (std::f64::consts::PI / 0.003f64).sqrt();
    let lat = Lattice::square(l).unwrap();
    let pos: Vec<[f64; 2]> =
        (0..9).map(|k| [(k % 3) as f64 * l / 3.0 + 0.3 * k as f64, (k / 3) as f64 * l / 3.0]).collect();
    let c = 9.0 * std::f64::consts::PI / lat.area();
    let flows = [
        LinearFlow::new([[0.0, 1.0], [0.0, 0.0]]).unwrap(),
        LinearFlow::new([[1.0, 0.0], [0.0, -1.0]]).unwrap(),
        LinearFlow::new([[0.0, 1.0], [1.0, 0.0]]).unwrap(),
        LinearFlow::new([[0.6, 0.3], [-0.5, -0.6]]).unwrap(),
    ];
    for flow in flows {
        let s =
            Suspension::new(1.0, 1.0, pos.clone(), vec![], vec![], Domain::Periodic(lat), flow, HydrodynamicLevel::FTS)
                .unwrap();
        let sol = DenseSolver::new().solve(&s).unwrap();
        let st = particle_stress(&sol.stresslets, &[], lat.area());
        let e = flow.strain_rate();
        let einstein = e.scaled(20.0 / 3.0 * c);
        let size = max_abs(&einstein);
        let dev =
            [st.xx - einstein.xx, st.xy - einstein.xy, st.yy - einstein.yy].iter().fold(0.0f64, |m, v| m.max(v.abs()))
                / size;
        let r = flow_response(&st, &e, 1.0, 1.0, c).unwrap();
        println!("L = {:?}: deviation {dev:.2e}, viscosity ratio {:.6}", flow.gradient(), r.viscosity_ratio);
        assert!(dev < 1e-3, "L = {:?}: Σ = {st:?} against {einstein:?}", flow.gradient());
        assert!((r.viscosity_ratio - 1.0).abs() < 1e-3, "L = {:?}: {}", flow.gradient(), r.viscosity_ratio);
    }
}

/// The force part of the particle stress, `−(1/A) Σ sym(x F)` (Brady & Bossis 1988), for a pair
/// at separation `r = d r̂`, `r̂ = (cos θ, sin θ)`, held by a normal force `f r̂` and a tangential
/// one `g t̂` (`t̂ = (−sin θ, cos θ)`): `−(d/A)[f r̂r̂ + g (r̂t̂ + t̂r̂)/2]`, written out by hand for
/// each component; a force moment has no `zz` part.
#[test]
fn the_force_dipole_of_a_pair_is_its_symmetric_moment() {
    let (d, theta, f, g, area) = (2.01, 0.4f64, 1.7, -0.6, 50.0);
    let (c, s) = (theta.cos(), theta.sin());
    let force = [f * c - g * s, f * s + g * c];
    let st = particle_stress(&[], &[([d * c, d * s], force)], area);
    let k = -d / area;
    let want = InPlaneTensor {
        xx: k * (f * c * c - g * c * s),
        xy: k * (f * c * s + 0.5 * g * (c * c - s * s)),
        yy: k * (f * s * s + g * s * c),
        zz: 0.0,
    };
    for (got, w) in [(st.xx, want.xx), (st.xy, want.xy), (st.yy, want.yy), (st.zz, want.zz)] {
        assert!((got - w).abs() < 1e-15, "{st:?} against {want:?}");
    }
}
