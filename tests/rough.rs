//! Rough spheres in the time stepping and the solvers: hard-contact collisions of a pair in shear
//! against the independent Batchelor–Green integration, the fast contact solve against the dense
//! reference, asperities, bad input.

use monolayer_sd::contact::resolve::{solve_with_contact, LcpMethod};
use monolayer_sd::contact::{AsperityContact, ContactModel, HardContact};
use monolayer_sd::dynamics::{Cell, Simulation, StepControl, CONTACT_BAND};
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lattice::Lattice;
use monolayer_sd::lubrication::LubricationParameters;
use monolayer_sd::seeding::{place_pairs_at_gap, seed_in, SeedMethod};
use monolayer_sd::solver::dense::{dense_solver_with, dense_solver_with_lubrication};
use monolayer_sd::solver::fast::FastSolver;
use monolayer_sd::solver::{relative_errors, HydrodynamicSolver};
use monolayer_sd::system::{Domain, HydrodynamicLevel, Suspension};
use monolayer_sd::twobody::relative_motion::{pair_trajectory_in_shear, TrajectoryOptions};

fn shear() -> LinearFlow {
    LinearFlow::new([[0.0, 1.0], [0.0, 0.0]]).unwrap()
}

/// Two spheres of radius 1 in free space in simple shear, the second at (−x0, y0) from the first.
fn pair_in_shear(x0: f64, y0: f64) -> Suspension {
    Suspension::new(
        1.0,
        1.0,
        vec![[0.0, 0.0], [-x0, y0]],
        vec![],
        vec![],
        Domain::Unbounded,
        shear(),
        HydrodynamicLevel::FTS,
    )
    .unwrap()
}

/// A pair started at relative position (−x0, y0) in simple shear, stepped with the default
/// controls until it crosses x = +x0: the outgoing offset, the smallest gap seen (radii) and the
/// counters (overlaps, projections).
fn pass(model: ContactModel, x0: f64, y0: f64) -> (f64, f64, u64, u64) {
    pass_with(model, x0, y0, StepControl::default())
}

fn pass_with(model: ContactModel, x0: f64, y0: f64, control: StepControl) -> (f64, f64, u64, u64) {
    let solver = dense_solver_with_lubrication(4.0, 1e-6).unwrap();
    let s = pair_in_shear(x0, y0);
    let mut sim =
        Simulation::new(&solver, s, Cell::Unbounded, control).unwrap().with_contact(model, LcpMethod::Dense).unwrap();
    let rel = |sim: &Simulation| {
        let p = &sim.state.positions;
        [p[1][0] - p[0][0], p[1][1] - p[0][1]]
    };
    let mut prev = rel(&sim);
    let mut smallest = f64::INFINITY;
    loop {
        sim.step(f64::INFINITY).unwrap();
        smallest = smallest.min(sim.smallest_gap_now());
        let r = rel(&sim);
        if prev[0] < x0 && r[0] >= x0 {
            let f = (x0 - prev[0]) / (r[0] - prev[0]);
            return (prev[1] + f * (r[1] - prev[1]), smallest, sim.state.overlaps, sim.state.projections);
        }
        assert!(sim.state.time < 200.0, "the pair never passed");
        prev = r;
    }
}

#[test]
fn colliding_rough_pairs_leave_on_one_trajectory_that_matches_the_pair_equations() {
    let delta = 1e-2;
    let x0 = 8.0;
    // The reference integrates the Batchelor–Green pair equations with the contact rule of
    // da Cunha & Hinch (`twobody::relative_motion`). It is independent of the many-body solver
    // (no M∞, no R_nf assembly, no LCP, no step control or contact projection), but it uses the
    // same two-body resistance scalars (`twobody`) the solver's lubrication is built from; those
    // are tested against exact solutions in src/twobody/tests.rs.
    let reference = pair_trajectory_in_shear(x0, 0.3, Some(delta), TrajectoryOptions::default()).unwrap();
    assert!(reference.contact.is_some());
    let mut exits = Vec::new();
    for y0 in [0.1, 0.3, 0.6] {
        let (y_out, smallest, overlaps, projections) =
            pass(ContactModel::Hard(HardContact::new(delta).unwrap()), x0, y0);
        println!(
            "δ = {delta}: y0 = {y0}: exit offset {y_out:.6} (pair equations {:.6}), smallest gap {smallest:.6e}, projections {projections}",
            reference.exit_offset
        );
        assert_eq!(overlaps, 0);
        assert!(smallest >= delta * (1.0 - 1e-6), "gap {smallest} below the roughness height");
        assert!(y_out > y0);
        assert!((y_out - reference.exit_offset).abs() < 1e-3, "exit {y_out} vs {}", reference.exit_offset);
        exits.push(y_out);
    }
    let spread =
        exits.iter().fold(f64::NEG_INFINITY, |m, v| m.max(*v)) - exits.iter().fold(f64::INFINITY, |m, v| m.min(*v));
    // measured 9e-5
    assert!(spread < 5e-4, "exit offsets {exits:?}");
    // Friction turns a lone rough pair but does not move its exit: for two equal spheres the
    // tangential contact load (force pair ±f t with equal torques −(r/2) f) drives only
    // transverse motion and rotation — by the point symmetry of the pair it has no component
    // along the line of centres (W_nt = 0). So the normal force, the contact arc r = 2a + δ and
    // the release at θ = π/2 are those of frictionless contact, and so is the exit offset;
    // friction changes how the doublet turns and spins (rolling instead of slipping).
    let (y, smallest, overlaps, projections) =
        pass(ContactModel::Hard(HardContact::with_friction(delta, 1.0).unwrap()), x0, 0.3);
    println!(
        "with friction μ = 1: y0 = 0.3: exit offset {y:.6} (frictionless {:.6}, Δ = {:.1e}), smallest gap {smallest:.6e}, projections {projections}",
        exits[1],
        y - exits[1]
    );
    assert_eq!(overlaps, 0);
    assert!(smallest >= delta * (1.0 - 1e-6));
    // within the step convergence of the collision (the_rough_collision_is_converged_in_the_step_tolerance)
    // measured 6.7e-5
    assert!((y - exits[1]).abs() < 5e-4, "exit {y} vs frictionless {}", exits[1]);
    // smooth spheres on the same start return to their offset (fore-aft symmetry)
    let (y_out, _, _, _) = pass(ContactModel::None, x0, 0.3);
    println!("smooth: y0 = 0.3 → {y_out:.6}");
    assert!((y_out - 0.3).abs() < 1e-3);
}

/// A periodic monolayer at area fraction `c` with many pairs placed just inside the contact band
/// of roughness `delta` (gap δ(1 + ε/2)).
fn crowded(n: usize, c: f64, delta: f64) -> (Lattice, Vec<[f64; 2]>) {
    let l = (n as f64 * std::f64::consts::PI / c).sqrt();
    let lat = Lattice::new([l, 0.0], [0.3 * l, l]).unwrap();
    let pos = seed_in(&lat, n, 5, SeedMethod::Compression, 1.01 * delta).unwrap();
    let (pos, _) = place_pairs_at_gap(&lat, pos, delta * (1.0 + 0.5 * CONTACT_BAND), 2.1, 1.05 * delta, n).unwrap();
    (lat, pos)
}

/// The crowded check scene: 200 spheres at c = 0.6 in the four-roll flow λ = 0.5, many pairs in
/// the contact band (see [`crowded`]).
fn crowded_scene(delta: f64) -> Suspension {
    let (lat, pos) = crowded(200, 0.6, delta);
    Suspension::new(
        1.0,
        1.0,
        pos,
        vec![],
        vec![],
        Domain::Periodic(lat),
        LinearFlow::four_roll(0.5, 1.0).unwrap(),
        HydrodynamicLevel::FTS,
    )
    .unwrap()
}

#[test]
fn fast_contact_solve_agrees_with_the_dense_reference() {
    let delta = 1e-2;
    let s = crowded_scene(delta);
    let model = ContactModel::Hard(HardContact::new(delta).unwrap());
    let dense = dense_solver_with(LubricationParameters::default());
    let p = dense.prepare(&s).unwrap();
    let (sd, cd) = solve_with_contact(&model, p.as_ref(), &s, CONTACT_BAND, LcpMethod::Dense).unwrap();
    let tol = 1e-5;
    let fast = FastSolver::new(tol).unwrap().with_lubrication(LubricationParameters::default());
    let p = fast.prepare(&s).unwrap();
    let (sf, cf) = solve_with_contact(&model, p.as_ref(), &s, CONTACT_BAND, LcpMethod::Iterative(tol / 3.0)).unwrap();
    assert_eq!(cd.pairs.len(), cf.pairs.len());
    let (eu, es) = relative_errors(&sf, &sd, &s);
    let (mut dl, mut nl) = (0.0f64, 0.0f64);
    for (a, b) in cf.lambda.iter().zip(&cd.lambda) {
        dl = dl.max((a - b).abs());
        nl = nl.max(b.abs());
    }
    println!(
        "{} pairs in contact band, {} loaded (dense) / {} (fast, {} BB iterations); dense LCP residual {:.1e}; errors: velocities {eu:.2e}, stresslets {es:.2e}, forces {:.2e}",
        cd.pairs.len(),
        cd.active(),
        cf.active(),
        cf.iterations,
        cd.residual,
        dl / nl
    );
    assert!(cd.active() >= 30, "only {} contacts carry a force", cd.active());
    assert!(cd.residual <= 1e-12);
    // complementarity of the dense solution, checked from the solved velocities themselves
    let rates = monolayer_sd::contact::geometry::ContactMap::new(cd.pairs.clone(), s.len())
        .approach_rates(&sd.velocities, s.flow());
    let scale = rates.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    for (l, w) in cd.lambda.iter().zip(&rates) {
        assert!(*l >= 0.0 && *w >= -1e-9 * scale, "λ = {l}, ḣ = {w}");
        assert!((l * w).abs() <= 1e-9 * scale * nl, "λ ḣ = {}", l * w);
    }
    // measured 2.0e-6, 1.3e-6 and 5.2e-6
    assert!(eu < 2.0 * tol && es < 2.0 * tol && dl / nl < 5.0 * tol, "{eu} {es} {}", dl / nl);
}

#[test]
fn stiff_asperities_approach_hard_contact_in_a_collision() {
    // the exit offset of a colliding pair with compressible asperities tends to the hard one
    let delta = 1e-2;
    let (hard, _, _, _) = pass(ContactModel::Hard(HardContact::new(delta).unwrap()), 8.0, 0.3);
    let mut prev = f64::INFINITY;
    for ff in [1e-5, 1e-4, 1e-3] {
        let (y, smallest, _, _) = pass(ContactModel::Asperity(AsperityContact::new(delta, ff).unwrap()), 8.0, 0.3);
        let diff = (y - hard).abs();
        println!("asperity ff = {ff:e}: exit {y:.6} (hard {hard:.6}), |Δ| = {diff:.2e}, smallest gap {smallest:.3e}");
        assert!(diff < prev, "no convergence to the hard limit");
        prev = diff;
    }
    // measured 5.7e-4 at ff = 1e-3
    assert!(prev < 5e-3, "{prev}");
}

#[test]
fn the_rough_collision_is_converged_in_the_step_tolerance() {
    // the default tolerance (1e-4) against 1e-5 and 1e-6: the exit offset agrees to 3e-5 (measured)
    let hard = ContactModel::Hard(HardContact::new(1e-2).unwrap());
    let at = |tolerance: f64| pass_with(hard, 8.0, 0.3, StepControl { tolerance, ..StepControl::default() }).0;
    let (y4, y5, y6) = (at(1e-4), at(1e-5), at(1e-6));
    println!("exit offset at tolerance 1e-4 {y4:.6}, 1e-5 {y5:.6}, 1e-6 {y6:.6}");
    assert!((y4 - y6).abs() < 3e-4 && (y5 - y6).abs() < 3e-4, "{y4} {y5} {y6}");
}

#[test]
fn bad_contact_input_is_refused_naming_the_key() {
    use monolayer_sd::scene::Scene;
    let base = |contact: &str, lubrication: bool, positions: &str| {
        format!(
            "[fluid]\nviscosity = 1.0\n[particles]\nradius = 1.0\npositions = {positions}\n[flow]\ngradient = [[0.0, 1.0], [0.0, 0.0]]\n[hydrodynamics]\nlubrication = {lubrication}\n[contact]\n{contact}\n"
        )
    };
    let far = "[[-1.5, 0.0], [1.5, 0.0]]";
    let cases = [
        (base("model = \"hard\"\nroughness = -0.01", true, far), "contact.roughness"),
        (base("model = \"hard\"\nroughness = nan", true, far), "contact.roughness"),
        (base("model = \"hard\"", true, far), "contact.roughness"),
        (base("model = \"hard\"\nroughness = 0.01\nfriction = -1.0", true, far), "contact.friction"),
        (base("model = \"hard\"\nroughness = 0.01\nfriction = nan", true, far), "contact.friction"),
        (base("model = \"hard\"\nroughness = 0.01\nfriction = 1e3", true, far), "contact.friction"),
        (
            base("model = \"asperity\"\nroughness = 0.01\nforce_factor = 1e-4\nfriction = -0.5", true, far),
            "contact.friction",
        ),
        (base("model = \"none\"\nfriction = 0.5", true, far), "contact.friction"),
        (base("model = \"asperity\"\nroughness = 0.01\nforce_factor = -1e-4", true, far), "contact.force_factor"),
        (base("model = \"asperity\"\nroughness = 0.01", true, far), "contact.force_factor"),
        (base("model = \"hard\"\nroughness = 0.01\nforce_factor = 1e-4", true, far), "contact.force_factor"),
        (base("model = \"hard\"\nroughness = 0.01", false, far), "contact.model"),
        (
            base("model = \"hard\"\nroughness = 0.01", true, "[[-1.002, 0.0], [1.002, 0.0]]"),
            "particles.positions[0] and [1]",
        ),
    ];
    for (text, key) in cases {
        let e = Scene::from_toml_str(&text, std::path::Path::new(".")).unwrap_err();
        println!("{}: {}", e.what, e.why);
        assert_eq!(e.what, key, "{}", e.why);
    }
    // valid rough scenes load, with and without friction
    for ok in [
        "model = \"hard\"\nroughness = 0.01",
        "model = \"hard\"\nroughness = 0.01\nfriction = 0.5",
        "model = \"asperity\"\nroughness = 0.01\nforce_factor = 1e-4\nfriction = 0.5",
    ] {
        let sc = Scene::from_toml_str(&base(ok, true, far), std::path::Path::new(".")).unwrap();
        assert_eq!(sc.contact.roughness(), Some(0.01));
    }
    let sc = Scene::from_toml_str(
        &base("model = \"hard\"\nroughness = 0.01\nfriction = 0.5", true, far),
        std::path::Path::new("."),
    )
    .unwrap();
    assert_eq!(sc.contact.friction(), 0.5);
}

// ---------------------------------------------------------------- Coulomb friction

/// The in-plane two-sphere problem of a pair at `x` in simple shear `u = (y, 0)` (a = μ = 1),
/// solved by hand from the exact resistance functions (src/twobody conventions: `d = (x² −
/// x¹)/r`, F, T the force and torque each sphere exerts on the fluid, equal to the contact loads
/// on it), with `constraints` = 0 (free), 1 (no approach: `ḣ = 0`, unknown λ) or 2 (no approach
/// and no slip: `ḣ = 0`, `v = 0`, unknowns λ and f). Returns `(U⁰, U¹, Ω⁰, Ω¹, λ, f)` in the
/// solver's pair convention (`n` from particle 1 to particle 0, `t = ẑ × n`, contact point at
/// `r/2`). With `given_lambda` (and `constraints = 2`) the normal force is that value instead of
/// the unknown that stops approach (compressible asperities).
fn pair_in_shear_by_hand(
    x: [[f64; 2]; 2],
    constraints: usize,
    given_lambda: Option<f64>,
) -> ([[f64; 2]; 2], [f64; 2], f64, f64) {
    use monolayer_sd::twobody::resistance_scalars;
    let pi = std::f64::consts::PI;
    let dv = [x[1][0] - x[0][0], x[1][1] - x[0][1]];
    let r = dv[0].hypot(dv[1]);
    let d = [dv[0] / r, dv[1] / r];
    let rs = resistance_scalars(r);
    let even = |a: usize, b: usize, v11: f64, v12: f64| if a == b { v11 } else { v12 };
    // odd functions: Y_22 = −Y_11, Y_21 = −Y_12 (same d for every block)
    let odd =
        |a: usize, b: usize, v11: f64, v12: f64| (if a == 0 { 1.0 } else { -1.0 }) * if a == b { v11 } else { v12 };
    let e = [[0.0, 0.5], [0.5, 0.0]];
    let omega_inf = -0.5;
    let uinf = |p: [f64; 2]| [p[1], 0.0];
    let ed = [e[0][0] * d[0] + e[0][1] * d[1], e[1][0] * d[0] + e[1][1] * d[1]];
    let ded = d[0] * ed[0] + d[1] * ed[1];
    // unknowns: u' = U − U∞(x) (4), ω' = Ω − Ω∞ (2), then λ, f
    let k = 6 + constraints;
    let mut a = vec![0.0; k * k];
    let mut b = vec![0.0; k];
    for al in 0..2 {
        for be in 0..2 {
            let (xa, ya) = (even(al, be, rs.xa11, rs.xa12), even(al, be, rs.ya11, rs.ya12));
            for i in 0..2 {
                for j in 0..2 {
                    let dd = d[i] * d[j];
                    let id = if i == j { 1.0 } else { 0.0 };
                    a[(2 * al + i) * k + 2 * be + j] = 6.0 * pi * (xa * dd + ya * (id - dd));
                }
            }
            // F^α from Ω^β: 4π Y^B_βα (d × ẑ) = 4π Y^B_βα (d_y, −d_x); T^α from U^β: 4π Y^B_αβ (d_y, −d_x)·U
            let ybt = odd(be, al, rs.yb11, rs.yb12);
            a[(2 * al) * k + 4 + be] = 4.0 * pi * ybt * d[1];
            a[(2 * al + 1) * k + 4 + be] = -4.0 * pi * ybt * d[0];
            let yb = odd(al, be, rs.yb11, rs.yb12);
            a[(4 + al) * k + 2 * be] = 4.0 * pi * yb * d[1];
            a[(4 + al) * k + 2 * be + 1] = -4.0 * pi * yb * d[0];
            a[(4 + al) * k + 4 + be] = 8.0 * pi * even(al, be, rs.yc11, rs.yc12);
            // the strain terms F^α = −Σ_β G^{βα}:E, T^α = −Σ_β H^{βα}:E, moved to the right
            let (xg, yg) = (odd(be, al, rs.xg11, rs.xg12), odd(be, al, rs.yg11, rs.yg12));
            for i in 0..2 {
                b[2 * al + i] += 4.0 * pi * (xg * ded * d[i] + yg * (2.0 * ed[i] - 2.0 * ded * d[i]));
            }
            b[4 + al] += 16.0 * pi * even(be, al, rs.yh11, rs.yh12) * (d[0] * ed[1] - d[1] * ed[0]);
        }
    }
    // contact loads: n from 1 to 0, on 0: λn + f t and torque −(r/2) f; on 1 the opposite force
    // and the same torque
    let n = [-d[0], -d[1]];
    let t = [-n[1], n[0]];
    let l = 0.5 * r;
    let du_inf = [uinf(x[0])[0] - uinf(x[1])[0], uinf(x[0])[1] - uinf(x[1])[1]];
    if constraints >= 1 {
        for i in 0..2 {
            a[i * k + 6] = -n[i];
            a[(2 + i) * k + 6] = n[i];
        }
        // ḣ = n·(U⁰ − U¹) = 0
        a[6 * k] = n[0];
        a[6 * k + 1] = n[1];
        a[6 * k + 2] = -n[0];
        a[6 * k + 3] = -n[1];
        b[6] = -(n[0] * du_inf[0] + n[1] * du_inf[1]);
    }
    if constraints >= 2 {
        for i in 0..2 {
            a[i * k + 7] = -t[i];
            a[(2 + i) * k + 7] = t[i];
        }
        a[4 * k + 7] = l;
        a[5 * k + 7] = l;
        // v = t·(U⁰ − U¹) − (r/2)(Ω⁰ + Ω¹) = 0
        a[7 * k] = t[0];
        a[7 * k + 1] = t[1];
        a[7 * k + 2] = -t[0];
        a[7 * k + 3] = -t[1];
        a[7 * k + 4] = -l;
        a[7 * k + 5] = -l;
        b[7] = -(t[0] * du_inf[0] + t[1] * du_inf[1]) + 2.0 * l * omega_inf;
    }
    if let Some(l0) = given_lambda {
        // the normal force is given: the row ḣ = 0 becomes λ = l0
        a[6 * k..7 * k].iter_mut().for_each(|v| *v = 0.0);
        a[6 * k + 6] = 1.0;
        b[6] = l0;
    }
    // Gaussian elimination with partial pivoting
    for c in 0..k {
        let p = (c..k).max_by(|&i, &j| a[i * k + c].abs().total_cmp(&a[j * k + c].abs())).unwrap();
        for j in 0..k {
            a.swap(p * k + j, c * k + j);
        }
        b.swap(p, c);
        for rr in c + 1..k {
            let fac = a[rr * k + c] / a[c * k + c];
            for j in c..k {
                a[rr * k + j] -= fac * a[c * k + j];
            }
            b[rr] -= fac * b[c];
        }
    }
    for rr in (0..k).rev() {
        let mut v = b[rr];
        for j in rr + 1..k {
            v -= a[rr * k + j] * b[j];
        }
        b[rr] = v / a[rr * k + rr];
    }
    let u0 = uinf(x[0]);
    let u1 = uinf(x[1]);
    let u = [[b[0] + u0[0], b[1] + u0[1]], [b[2] + u1[0], b[3] + u1[1]]];
    let w = [b[4] + omega_inf, b[5] + omega_inf];
    (u, w, if constraints >= 1 { b[6] } else { 0.0 }, if constraints >= 2 { b[7] } else { 0.0 })
}

#[test]
fn a_rough_pair_with_large_friction_rolls_without_slip_as_the_two_sphere_problem() {
    // a pair held at the roughness height on the compressional side of simple shear: with
    // μ = 100 the contact sticks, and the full solver (dense SD with lubrication, friction LCP by
    // Lemke) must give the motion of the two-sphere problem solved by hand with the no-slip
    // constraint; the free and the frictionless cases check the hand route itself
    let delta = 1e-2;
    let r = 2.0 + delta * (1.0 + 0.5 * CONTACT_BAND);
    let theta = 2.0f64; // d = x¹ − x⁰ at 115°: approaching in u = (y, 0)
    let x = [[0.3, -0.2], [0.3 + r * theta.cos(), -0.2 + r * theta.sin()]];
    let solver = dense_solver_with_lubrication(4.0, 1e-6).unwrap();
    let s = Suspension::new(1.0, 1.0, x.to_vec(), vec![], vec![], Domain::Unbounded, shear(), HydrodynamicLevel::FTS)
        .unwrap();
    let p = solver.prepare(&s).unwrap();
    let rel = |u: &[[f64; 2]], w: &[f64], hand: &([[f64; 2]; 2], [f64; 2], f64, f64)| {
        let mut e = 0.0f64;
        let mut scale = 0.0f64;
        for i in 0..2 {
            for c in 0..2 {
                e = e.max((u[i][c] - hand.0[i][c]).abs());
                scale = scale.max(hand.0[i][c].abs());
            }
            e = e.max((w[i] - hand.1[i]).abs());
            scale = scale.max(hand.1[i].abs());
        }
        e / scale
    };
    let free = p.solve(s.forces(), s.torques(), true).unwrap();
    let hand0 = pair_in_shear_by_hand(x, 0, None);
    let e0 = rel(&free.velocities, &free.angular_velocities, &hand0);
    let frictionless = ContactModel::Hard(HardContact::new(delta).unwrap());
    let (s1, c1) = solve_with_contact(&frictionless, p.as_ref(), &s, CONTACT_BAND, LcpMethod::Dense).unwrap();
    let hand1 = pair_in_shear_by_hand(x, 1, None);
    let e1 = rel(&s1.velocities, &s1.angular_velocities, &hand1);
    let el1 = (c1.lambda[0] - hand1.2).abs() / hand1.2;
    let sticky = ContactModel::Hard(HardContact::with_friction(delta, 100.0).unwrap());
    let (s2, c2) = solve_with_contact(&sticky, p.as_ref(), &s, CONTACT_BAND, LcpMethod::Dense).unwrap();
    let hand2 = pair_in_shear_by_hand(x, 2, None);
    let e2 = rel(&s2.velocities, &s2.angular_velocities, &hand2);
    let el2 = (c2.lambda[0] - hand2.2).abs() / hand2.2;
    let ef2 = (c2.tangential[0] - hand2.3).abs() / hand2.2;
    println!(
        "pair at 115° in shear, gap {:.4e}: free |ΔU, ΔΩ| {e0:.1e}; frictionless λ = {:.10} (hand {:.10}), |ΔU, ΔΩ| {e1:.1e}; μ = 100: λ = {:.10} (hand {:.10}), f = {:.10} (hand {:.10}), f/λ = {:.4}, |ΔU, ΔΩ| {e2:.1e}",
        r - 2.0, c1.lambda[0], hand1.2, c2.lambda[0], hand2.2, c2.tangential[0], hand2.3, c2.tangential[0] / c2.lambda[0]
    );
    assert!(hand1.2 > 0.0 && hand2.2 > 0.0, "the pair must be pressed together");
    // measured ≤ 1.7e-15 (motions) and to the ten printed digits (forces)
    assert!(e0 < 1e-13 && e1 < 1e-13 && el1 < 1e-10, "{e0} {e1} {el1}");
    assert!(e2 < 1e-13 && el2 < 1e-10 && ef2 < 1e-10, "{e2} {el2} {ef2}");
    // a lone equal pair: the tangential load does not act along the line of centres, so the
    // normal force is the frictionless one
    assert!((c2.lambda[0] - c1.lambda[0]).abs() < 1e-10 * c1.lambda[0], "{} vs {}", c2.lambda[0], c1.lambda[0]);
    assert!(c2.tangential[0].abs() < 100.0 * c2.lambda[0], "the contact must stick");
    // sticking is rolling without slip: the slip rate of the solved motion vanishes
    let map = monolayer_sd::contact::ContactMap::new(c2.pairs.clone(), 2);
    let v = map.slip_rates(&s2.velocities, &s2.angular_velocities, s.flow());
    let v1 = map.slip_rates(&s1.velocities, &s1.angular_velocities, s.flow());
    println!("slip rate: frictionless {:.3e}, μ = 100 {:.1e}", v1[0], v[0]);
    assert!(v[0].abs() < 1e-9 * v1[0].abs() && v1[0].abs() > 1e-2);
    // and with a small coefficient the same contact slides at the bound, opposing the slip
    let slippery = ContactModel::Hard(HardContact::with_friction(delta, 0.01).unwrap());
    let (s3, c3) = solve_with_contact(&slippery, p.as_ref(), &s, CONTACT_BAND, LcpMethod::Dense).unwrap();
    let v3 = map.slip_rates(&s3.velocities, &s3.angular_velocities, s.flow());
    assert!(
        (c3.tangential[0].abs() - 0.01 * c3.lambda[0]).abs() < 1e-12 * c3.lambda[0] && c3.tangential[0] * v3[0] < 0.0
    );
}

#[test]
fn fast_frictional_contact_solve_agrees_with_the_dense_reference() {
    fast_against_dense_with_friction(0.5, true);
}

/// The crowded scene with large friction (most contacts stick; the staggered iteration needs
/// more rounds).
#[test]
fn fast_frictional_contact_solve_at_large_friction() {
    fast_against_dense_with_friction(5.0, false);
}

fn fast_against_dense_with_friction(mu: f64, both_states: bool) {
    let delta = 1e-2;
    let s = crowded_scene(delta);
    let model = ContactModel::Hard(HardContact::with_friction(delta, mu).unwrap());
    let dense = dense_solver_with(LubricationParameters::default());
    let p = dense.prepare(&s).unwrap();
    let (sd, cd) = solve_with_contact(&model, p.as_ref(), &s, CONTACT_BAND, LcpMethod::Dense).unwrap();
    let tol = 1e-5;
    let fast = FastSolver::new(tol).unwrap().with_lubrication(LubricationParameters::default());
    let p = fast.prepare(&s).unwrap();
    let (sf, cf) = solve_with_contact(&model, p.as_ref(), &s, CONTACT_BAND, LcpMethod::Iterative(tol / 3.0)).unwrap();
    assert_eq!(cd.pairs.len(), cf.pairs.len());
    let (eu, es) = relative_errors(&sf, &sd, &s);
    let nl = cd.lambda.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let dl = cf
        .lambda
        .iter()
        .chain(&cf.tangential)
        .zip(cd.lambda.iter().chain(&cd.tangential))
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    let (mut stick, mut slip) = (0, 0);
    for (l, f) in cd.lambda.iter().zip(&cd.tangential) {
        if *l > 0.0 {
            if f.abs() < mu * l * (1.0 - 1e-9) {
                stick += 1;
            } else {
                slip += 1;
            }
        }
    }
    println!(
        "μ = {mu}: {} pairs in contact band, {} loaded (dense: {stick} stick, {slip} slip; {} Lemke pivots, residual {:.1e}) / {} (fast, {} staggered rounds); errors: velocities {eu:.2e}, stresslets {es:.2e}, forces {:.2e}",
        cd.pairs.len(), cd.active(), cd.iterations, cd.residual, cf.active(), cf.iterations, dl / nl
    );
    assert!(
        cd.active() >= 30 && stick > 0 && (slip > 0 || !both_states),
        "{} loaded, {stick} stick, {slip} slip",
        cd.active()
    );
    assert!(cd.residual <= 1e-12);
    // Coulomb's conditions from the solved velocities themselves
    let map = monolayer_sd::contact::ContactMap::new(cd.pairs.clone(), s.len());
    let rates = map.approach_rates(&sd.velocities, s.flow());
    let slips = map.slip_rates(&sd.velocities, &sd.angular_velocities, s.flow());
    let scale = rates.iter().chain(&slips).fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    for k in 0..cd.pairs.len() {
        let (l, f, w, v) = (cd.lambda[k], cd.tangential[k], rates[k], slips[k]);
        assert!(l >= 0.0 && w >= -1e-9 * scale && (l * w).abs() <= 1e-9 * scale * nl, "λ = {l}, ḣ = {w}");
        assert!(f.abs() <= mu * l * (1.0 + 1e-12));
        if l > 0.0 && f.abs() < mu * l * (1.0 - 1e-9) {
            assert!(v.abs() <= 1e-9 * scale, "sticking contact {k} slips at {v:e}");
        } else if l > 0.0 {
            assert!(f * v <= 1e-9 * scale * nl, "sliding contact {k}: f v = {}", f * v);
        }
    }
    // measured (μ = 0.5 / μ = 5): velocities 2.0e-6 / 1.1e-5, stresslets 1.9e-6 / 4.8e-6,
    // forces 5.8e-6 / 3.9e-5
    assert!(eu < 2.0 * tol && es < 2.0 * tol && dl / nl < 10.0 * tol, "{eu} {es} {}", dl / nl);
}

/// The exit offset of the rough collision (δ = 0.01, start (−8, 0.3)) against μ, for
/// docs/validation.md ("Friction"): for a lone equal pair the exit offset does not depend on μ
/// (`W_nt = 0`), so every exit lies within the scatter of the integration (measured spread
/// 2.5e-4 over the ten passes).
#[test]
fn exit_offset_against_friction() {
    let delta = 1e-2;
    let mut exits = Vec::new();
    for mu in [0.0, 0.1, 0.5, 1.0, 100.0] {
        for y0 in [0.1, 0.3] {
            let (y, smallest, overlaps, projections) =
                pass(ContactModel::Hard(HardContact::with_friction(delta, mu).unwrap()), 8.0, y0);
            println!("μ = {mu:5}: y0 = {y0}: exit offset {y:.6}, smallest gap {smallest:.6e}, overlaps {overlaps}, projections {projections}");
            assert_eq!(overlaps, 0);
            assert!(smallest >= delta * (1.0 - 1e-6), "gap {smallest} below the roughness height");
            exits.push(y);
        }
    }
    let spread =
        exits.iter().fold(f64::NEG_INFINITY, |m, v| m.max(*v)) - exits.iter().fold(f64::INFINITY, |m, v| m.min(*v));
    assert!(spread < 1e-3, "exit offsets {exits:?}");
}

#[test]
fn friction_on_compressed_asperities_matches_the_two_sphere_problem() {
    // the same pair compressed into its asperity layer (gap 0.8 δ): the law gives λ, and with
    // μ = 100 the tangential force makes the contact roll without slip — against the hand
    // solution with λ given and v = 0; with μ = 0.01 it slides at |f| = μλ opposing the slip
    let delta = 1e-2;
    let r = 2.0 + 0.8 * delta;
    let theta = 2.0f64;
    let x = [[0.3, -0.2], [0.3 + r * theta.cos(), -0.2 + r * theta.sin()]];
    let solver = dense_solver_with_lubrication(4.0, 1e-6).unwrap();
    let s = Suspension::new(1.0, 1.0, x.to_vec(), vec![], vec![], Domain::Unbounded, shear(), HydrodynamicLevel::FTS)
        .unwrap();
    let p = solver.prepare(&s).unwrap();
    let law = monolayer_sd::contact::asperity::AsperityLaw::default();
    let sticky = ContactModel::Asperity(AsperityContact::with_law(delta, 1e-4, law, 100.0).unwrap());
    let (sol, c) = solve_with_contact(&sticky, p.as_ref(), &s, CONTACT_BAND, LcpMethod::Dense).unwrap();
    let hand = pair_in_shear_by_hand(x, 2, Some(c.lambda[0]));
    let mut e = 0.0f64;
    let mut scale = 0.0f64;
    for i in 0..2 {
        for k in 0..2 {
            e = e.max((sol.velocities[i][k] - hand.0[i][k]).abs());
            scale = scale.max(hand.0[i][k].abs());
        }
        e = e.max((sol.angular_velocities[i] - hand.1[i]).abs());
    }
    let ef = (c.tangential[0] - hand.3).abs() / c.lambda[0];
    println!(
        "asperity pair at gap 0.8 δ: λ = {:.6} (law), f = {:.10} (hand {:.10}), |ΔU, ΔΩ| = {:.1e}, dense residual {:.1e}",
        c.lambda[0],
        c.tangential[0],
        hand.3,
        e / scale,
        c.residual
    );
    assert!(c.lambda[0] > 0.0 && e / scale < 1e-8 && ef < 1e-8, "{} {ef}", e / scale);
    assert!(c.tangential[0].abs() < 100.0 * c.lambda[0]);
    let map = monolayer_sd::contact::ContactMap::new(c.pairs.clone(), 2);
    let v = map.slip_rates(&sol.velocities, &sol.angular_velocities, s.flow());
    assert!(v[0].abs() < 1e-10, "slip {v:?}");
    let slippery = ContactModel::Asperity(AsperityContact::with_law(delta, 1e-4, law, 0.01).unwrap());
    let (s3, c3) = solve_with_contact(&slippery, p.as_ref(), &s, CONTACT_BAND, LcpMethod::Dense).unwrap();
    let v3 = map.slip_rates(&s3.velocities, &s3.angular_velocities, s.flow());
    assert!(
        (c3.tangential[0].abs() - 0.01 * c3.lambda[0]).abs() < 1e-12 * c3.lambda[0] && c3.tangential[0] * v3[0] < 0.0
    );
}

#[test]
fn fast_asperity_friction_agrees_with_the_dense_reference() {
    // a crowded periodic scene with pairs pressed into the asperity layer (gap 0.8 δ), μ = 0.5
    let delta = 1e-2;
    let n = 120;
    let c = 0.55;
    let l = (n as f64 * std::f64::consts::PI / c).sqrt();
    let lat = Lattice::new([l, 0.0], [0.3 * l, l]).unwrap();
    let pos = seed_in(&lat, n, 5, SeedMethod::Compression, 1.01 * delta).unwrap();
    let (pos, placed) = place_pairs_at_gap(&lat, pos, 0.8 * delta, 2.1, 1.05 * delta, n).unwrap();
    let s = Suspension::new(
        1.0,
        1.0,
        pos,
        vec![],
        vec![],
        Domain::Periodic(lat),
        LinearFlow::four_roll(0.5, 1.0).unwrap(),
        HydrodynamicLevel::FTS,
    )
    .unwrap();
    let law = monolayer_sd::contact::asperity::AsperityLaw::default();
    let model = ContactModel::Asperity(AsperityContact::with_law(delta, 1e-4, law, 0.5).unwrap());
    let dense = dense_solver_with(LubricationParameters::default());
    let p = dense.prepare(&s).unwrap();
    let (sd, cd) = solve_with_contact(&model, p.as_ref(), &s, CONTACT_BAND, LcpMethod::Dense).unwrap();
    let tol = 1e-5;
    let fast = FastSolver::new(tol).unwrap().with_lubrication(LubricationParameters::default());
    let p = fast.prepare(&s).unwrap();
    let (sf, cf) = solve_with_contact(&model, p.as_ref(), &s, CONTACT_BAND, LcpMethod::Iterative(tol / 3.0)).unwrap();
    let (eu, es) = relative_errors(&sf, &sd, &s);
    let nl = cd.lambda.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let df = cf.tangential.iter().zip(&cd.tangential).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    let slip = cd.lambda.iter().zip(&cd.tangential).filter(|(l, f)| f.abs() >= 0.5 * **l * (1.0 - 1e-9)).count();
    println!(
        "asperity friction: {placed} pairs placed, {} compressed ({slip} sliding), dense residual {:.1e}; fast {} iterations; errors: velocities {eu:.2e}, stresslets {es:.2e}, tangential forces {:.2e}",
        cd.pairs.len(),
        cd.residual,
        cf.iterations,
        df / nl
    );
    assert!(cd.pairs.len() >= 20 && cd.residual <= 1e-12);
    // measured 1.9e-6, 1.0e-6 and 8.7e-6
    assert!(eu < 2.0 * tol && es < 2.0 * tol && df / nl < 5.0 * tol, "{eu} {es} {}", df / nl);
}

/// The constrained schemes on the colliding pair: no events, every gap at or above δ, the
/// contact held by its force; the exit offset converges to the pair equations' at first order
/// in the step for Euler (errors 0.18, 0.10 at max_displacement 0.01, 0.005) and at second
/// order for the midpoint rule (0.030, 0.0085, 0.0025 at 0.01, 0.005, 0.0025). The 1e-3 answer
/// of a two-sphere scene needs the adaptive scheme with events (`dp54`, the default).
#[test]
fn the_constrained_schemes_hold_a_colliding_pair_at_contact_and_converge_at_their_order() {
    use monolayer_sd::dynamics::Scheme;
    let delta = 1e-2;
    let x0 = 8.0;
    let reference = pair_trajectory_in_shear(x0, 0.3, Some(delta), TrajectoryOptions::default()).unwrap();
    let mut errors = Vec::new();
    for (scheme, k) in [
        (Scheme::ConstrainedEuler, 0.01),
        (Scheme::ConstrainedEuler, 0.005),
        (Scheme::ConstrainedMidpoint, 0.01),
        (Scheme::ConstrainedMidpoint, 0.005),
        (Scheme::ConstrainedMidpoint, 0.0025),
    ] {
        let control = StepControl { scheme, max_displacement: k, max_step: 5.0 * k, ..StepControl::default() };
        let (y, smallest, overlaps, projections) =
            pass_with(ContactModel::Hard(HardContact::new(delta).unwrap()), x0, 0.3, control);
        let e = y - reference.exit_offset;
        println!("{scheme:?} max_displacement {k}: exit {y:.6} (pair equations {:.6}, error {e:.2e}), smallest gap {smallest:.6e}", reference.exit_offset);
        assert_eq!((overlaps, projections), (0, 0));
        assert!(smallest >= delta, "gap {smallest} below the roughness height");
        errors.push(e.abs());
    }
    println!("errors {errors:?}");
    // measured: Euler 0.029, 0.013 (the gap-consistent step; a straight move is off by 0.18, 0.10)
    assert!(errors[0] / errors[1] > 1.5 && errors[0] / errors[1] < 2.5 && errors[0] < 0.06, "Euler: {errors:?}");
    assert!(errors[2] / errors[3] > 3.0 && errors[3] / errors[4] > 3.0, "midpoint: {errors:?}");
    assert!(errors[4] < 5e-3, "midpoint at 0.0025: {errors:?}");
}

/// A stiff asperity layer never ends a run with an overlap. A law no step can resolve (force
/// factor 1e4: relaxation time ≈ 3e-9 strain under the flow's contact load, below `min_step`)
/// is refused up front, naming the key and its time scale; a stiff one that can be integrated
/// (force factor 0.01 and 0.1, 50 and 500 times the 2e-4 of the studies) runs through the
/// collision in the adaptive scheme and in the constrained one — a stage that overlaps rejects
/// the step — with every gap positive and the exit close to the hard-contact one (its stiff
/// limit).
#[test]
fn stiff_asperities_are_refused_or_reject_the_step_instead_of_ending_the_run() {
    use monolayer_sd::dynamics::Scheme;
    let delta = 1e-2;
    let solver = dense_solver_with_lubrication(4.0, 1e-6).unwrap();
    let s = pair_in_shear(8.0, 0.3);
    let too_stiff = ContactModel::Asperity(AsperityContact::new(delta, 1e4).unwrap());
    let msg = match Simulation::new(&solver, s, Cell::Unbounded, StepControl::default())
        .unwrap()
        .with_contact(too_stiff, LcpMethod::Dense)
    {
        Ok(_) => panic!("a law too stiff for any step was accepted"),
        Err(e) => e.to_string(),
    };
    println!("{msg}");
    assert!(msg.contains("contact.force_factor") && msg.contains("relaxation time"), "{msg}");
    // each scheme against its own hard-contact exit: dp54 meets the pair equations to 1e-3,
    // Euler's first-order error at the default step is ≈ 0.18 (the test above)
    for (scheme, within) in [(Scheme::DormandPrince54, 1e-4), (Scheme::ConstrainedEuler, 0.1)] {
        let control = StepControl { scheme, ..StepControl::default() };
        let (hard, _, _, _) = pass_with(ContactModel::Hard(HardContact::new(delta).unwrap()), 8.0, 0.3, control);
        for ff in [1e-2, 1e-1] {
            let model = ContactModel::Asperity(AsperityContact::new(delta, ff).unwrap());
            let (y, smallest, overlaps, _) = pass_with(model, 8.0, 0.3, control);
            println!("ff = {ff:e}, {scheme:?}: exit {y:.6} (hard {hard:.6}), smallest gap {smallest:.3e}, overlaps {overlaps}");
            assert!(smallest > 0.0 && overlaps == 0);
            assert!((y - hard).abs() < within, "exit {y} against hard {hard}");
        }
    }
}

/// A smooth pair passing its partner at a gap of 8.8e-5 a in simple shear (entry offset 0.3 a,
/// just outside the limiting trajectory): the constrained Euler step follows the pair equations
/// through the close approach, converging at first order in its exit offset (equal to the entry
/// offset by the smooth pair's reversibility) and its closest gap, because each step ends a
/// hindered pair's gap at its linearised value. (A straight move, which opens the gap by
/// `(v_⊥Δt)²/4a` a step while the pair turns about its partner, passes at 1.9e-3 a and leaves at
/// 1.11 a at the default step, 0.79e-3 a and 0.90 a at a quarter of it.)
#[test]
fn the_euler_step_follows_a_smooth_pair_through_a_close_approach() {
    use monolayer_sd::dynamics::Scheme;
    let (x0, y0) = (8.0, 0.3);
    let reference = pair_trajectory_in_shear(x0, y0, None, TrajectoryOptions::default()).unwrap();
    let h_ref = reference.closest_distance - 2.0;
    assert!((reference.exit_offset - y0).abs() < 1e-6 && (h_ref - 8.81e-5).abs() < 1e-7, "{reference:?}");
    let mut exit_errors = Vec::new();
    let mut gap_errors = Vec::new();
    for k in [0.01, 0.005, 0.0025] {
        let control = StepControl {
            scheme: Scheme::ConstrainedEuler,
            max_displacement: k,
            max_step: 2.5 * k,
            ..StepControl::default()
        };
        let (y, smallest, overlaps, projections) = pass_with(ContactModel::None, x0, y0, control);
        println!(
            "max_displacement {k}: exit {y:.6} (entry {y0}), closest gap {smallest:.4e} (pair equations {h_ref:.4e})"
        );
        assert_eq!((overlaps, projections), (0, 0));
        exit_errors.push((y - y0).abs());
        gap_errors.push((smallest / h_ref - 1.0).abs());
    }
    // measured: exit errors 0.198, 0.077, 0.035; closest gap 28 %, 15 %, 7.7 % low
    assert!(exit_errors.windows(2).all(|e| e[0] / e[1] > 1.7 && e[0] / e[1] < 3.5), "exit {exit_errors:?}");
    assert!(exit_errors[2] < 0.05 && gap_errors[0] < 0.35 && gap_errors[2] < 0.1, "{exit_errors:?} {gap_errors:?}");
    assert!(gap_errors.windows(2).all(|e| e[0] > e[1]), "closest gap {gap_errors:?}");
}
