//! Kinematics of the time stepping: the passing of a pair in shear (far field and lubricated,
//! with the default step control), reversibility and tolerance convergence, closed orbits, the
//! gap-floor event, bit-for-bit continuation from a saved state, bad step controls.

use monolayer_sd::dynamics::{Cell, Simulation, State, StepControl, FLOOR_BAND};
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::solver::dense::{dense_solver_with_lubrication, DenseSolver};
use monolayer_sd::solver::HydrodynamicSolver;
use monolayer_sd::system::Domain;
use monolayer_sd::system::{HydrodynamicLevel, Suspension};

fn free(positions: Vec<[f64; 2]>, flow: LinearFlow) -> Suspension {
    Suspension::new(1.0, 1.0, positions, vec![], vec![], Domain::Unbounded, flow, HydrodynamicLevel::FTS).unwrap()
}

fn relative(sim: &Simulation) -> [f64; 2] {
    let p = &sim.state.positions;
    [p[1][0] - p[0][0], p[1][1] - p[0][1]]
}

fn run_free(
    flow: LinearFlow,
    positions: Vec<[f64; 2]>,
    strain: f64,
    control: StepControl,
) -> (Vec<[f64; 2]>, Vec<[f64; 2]>, u64) {
    let solver = DenseSolver::new();
    let mut sim = Simulation::new(&solver, free(positions, flow), Cell::Unbounded, control).unwrap();
    let mut path = Vec::new();
    while sim.state.time < strain - 1e-12 {
        sim.step(strain - sim.state.time).unwrap();
        path.push(relative(&sim));
    }
    (sim.state.positions.clone(), path, sim.state.overlaps)
}

#[test]
fn force_free_pair_in_shear_passes_on_a_fore_aft_symmetric_trajectory() {
    // Stokes flow is reversible and the pair problem is symmetric under (x, t) → (−x, −t):
    // a pair that approaches with offset y0 leaves with the same offset (no net displacement),
    // and the closest approach lies at x = 0.
    let shear = LinearFlow::new([[0.0, 1.0], [0.0, 0.0]]).unwrap();
    let (y0, x0) = (2.5, 12.0);
    let strain = 2.0 * x0 / y0 * 1.05;
    let (_, path, overlaps) = run_free(shear, vec![[0.0, 0.0], [-x0, y0]], strain, StepControl::default());
    assert_eq!(overlaps, 0);
    let last = path.last().unwrap();
    assert!(last[0] > x0, "pair did not pass: {last:?}");
    // offset when it crosses back out to |x| = x0
    let cross = path.windows(2).find(|w| w[0][0] < x0 && w[1][0] >= x0).unwrap();
    let t = (x0 - cross[0][0]) / (cross[1][0] - cross[0][0]);
    let y_out = cross[0][1] + t * (cross[1][1] - cross[0][1]);
    let closest = path.iter().map(|r| (r[0] * r[0] + r[1] * r[1]).sqrt()).fold(f64::INFINITY, f64::min);
    println!("offset in {y0}, out {y_out:.9}; closest approach {closest:.4}");
    assert!(closest < 3.2 && closest > 2.0, "the pair should interact closely");
    // measured 3.5e-7
    assert!((y_out - y0).abs() < 3e-6, "net cross-stream displacement {}", y_out - y0);
}

#[test]
fn reversing_the_flow_brings_the_suspension_back() {
    let flow = LinearFlow::new([[0.2, 1.0], [-0.3, -0.2]]).unwrap();
    let back = LinearFlow::new([[-0.2, -1.0], [0.3, 0.2]]).unwrap();
    let start = vec![[0.0, 0.0], [2.4, 0.3], [-0.5, 2.3], [2.1, 2.6], [-2.6, -0.8], [0.4, -2.5]];
    let mut errors = Vec::new();
    for tolerance in [1e-4, 1e-6] {
        // a loose cap: the step is set by the tolerance alone
        let c = StepControl { tolerance, max_step: 0.5, ..Default::default() };
        let (mid, _, o1) = run_free(flow, start.clone(), 1.5, c);
        let (end, _, o2) = run_free(back, mid, 1.5, c);
        assert_eq!(o1 + o2, 0);
        let err = start
            .iter()
            .zip(&end)
            .map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt())
            .fold(0.0, f64::max);
        println!("tolerance {tolerance:e}: largest return error {err:.2e}");
        errors.push(err);
    }
    // measured 3.9e-6 and 1.4e-7
    assert!(errors[0] < 3e-5, "return error {}", errors[0]);
    assert!(errors[1] < 1e-6, "return error {}", errors[1]);
    // tolerance proportionality: 100× tighter gives a much smaller error
    assert!(errors[1] < errors[0] / 10.0, "{errors:?}");
}

#[test]
fn lubricated_pair_in_a_rotation_dominated_flow_follows_a_closed_orbit() {
    // In an elliptic flow (four-roll λ = −0.5) every relative trajectory of a force-free pair
    // winds round: Stokes reversibility and the flow's symmetry make it close on itself after
    // one revolution. (In simple shear, in-plane pairs separate: near contact the gap grows by
    // exp(∫(1 − A)…) ≈ e^{10} between the gradient and flow directions, with 1 − A ≈ 4.08ξ and
    // B ≈ 0.3, so pairs in the plane of shear pass rather than orbit — see the passing test.)
    let solver = monolayer_sd::solver::dense::dense_solver_with_lubrication(4.0, 1e-6).unwrap();
    let flow = LinearFlow::four_roll(-0.5, 1.0).unwrap();
    let start = [0.0, 2.3];
    // a small cap only to sample the orbit finely enough to see where it closes
    let c = StepControl { max_step: 0.005, ..Default::default() };
    let mut sim = Simulation::new(&solver, free(vec![[0.0, 0.0], start], flow), Cell::Unbounded, c).unwrap();
    let mut angle = 0.0f64;
    let mut prev = relative(&sim);
    let mut rmax = 0.0f64;
    let mut last_step = (prev, prev, 0.0, 0.0);
    while sim.state.time < 60.0 && angle.abs() < 2.0 * std::f64::consts::PI {
        sim.step(f64::INFINITY).unwrap();
        let r = relative(&sim);
        rmax = rmax.max((r[0] * r[0] + r[1] * r[1]).sqrt());
        let before = angle;
        angle += (prev[0] * r[1] - prev[1] * r[0]).atan2(prev[0] * r[0] + prev[1] * r[1]);
        last_step = (prev, r, before, angle);
        prev = r;
    }
    // interpolate the crossing of the start direction (angle 2π) linearly between the two steps
    // around it
    let (p, q, a0, a1) = last_step;
    let f = (2.0 * std::f64::consts::PI - a0.abs()) / (a1.abs() - a0.abs());
    let r = [p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])];
    let miss = ((r[0] - start[0]).powi(2) + (r[1] - start[1]).powi(2)).sqrt();
    // the affine orbit through (0, 2.3) is the ellipse x²/2 + y² = 2.3², of half-width 2.3√2
    let affine = 2.3 * std::f64::consts::SQRT_2;
    println!(
        "pair in λ = −0.5: one revolution by strain {:.3}, widest {rmax:.4} (affine {affine:.4}), off its start by {miss:.2e}",
        sim.state.time
    );
    assert!(angle.abs() >= 2.0 * std::f64::consts::PI, "no orbit: turned {angle}");
    // the interaction narrows the orbit by 10.8 % (widest 2.9013 against 3.2527)
    let narrower = 1.0 - rmax / affine;
    assert!((0.10..0.12).contains(&narrower), "orbit narrower than the affine one by {narrower}");
    // measured 6.9e-7 interpolated (the step is 0.005; the sampling error of the crossing is O(step²))
    assert!(miss < 1e-5, "orbit does not close: {miss}");
    assert_eq!(sim.state.overlaps, 0);
}

/// The offset `y` at which the relative position of a pair crosses `x = x_out` (linear
/// interpolation between steps), and the evaluations and steps spent.
fn lubricated_pass(control: StepControl, start: [f64; 2], x_out: f64) -> (f64, u64, u64, u64) {
    let solver = dense_solver_with_lubrication(4.0, 1e-6).unwrap();
    let shear = LinearFlow::new([[0.0, 1.0], [0.0, 0.0]]).unwrap();
    let mut sim = Simulation::new(&solver, free(vec![[0.0, 0.0], start], shear), Cell::Unbounded, control).unwrap();
    let mut prev = relative(&sim);
    loop {
        sim.step(f64::INFINITY).unwrap();
        let r = relative(&sim);
        if prev[0] < x_out && r[0] >= x_out {
            let f = (x_out - prev[0]) / (r[0] - prev[0]);
            let s = &sim.state;
            return (prev[1] + f * (r[1] - prev[1]), s.evaluations, s.steps, s.rejected);
        }
        assert!(sim.state.time < 100.0, "the pair never passed");
        prev = r;
    }
}

#[test]
fn lubricated_pair_in_shear_comes_back_to_its_offset_with_the_default_step_control() {
    // a user's case: smooth spheres, relative start (−8, 0.5), a; they pass within
    // ~1e-3 a of contact, so the outgoing offset is exponentially sensitive to the gap; the
    // midpoint scheme's defaults gave 0.582 at x = 9.01. Fore-aft symmetry: 0.5 at x = +8.
    let (y, evals, steps, rejected) = lubricated_pass(StepControl::default(), [-8.0, 0.5], 8.0);
    println!("offset out {y:.6} ({evals} solves, {steps} steps, {rejected} rejected)");
    // measured 0.5000299 (3.0e-5; docs/validation.md, Time stepping)
    assert!((y - 0.5).abs() < 2e-4, "outgoing offset {y}");
}

/// The tolerance table of docs/validation.md (Time stepping): 12 passes, ≈ 45 000 two-sphere
/// dense solves (≈ 15 s); `--nocapture` prints the table.
#[test]
fn pair_offset_against_tolerance_follows_the_documented_table() {
    use monolayer_sd::dynamics::Scheme;
    println!("| scheme | tolerance | offset at x = +8 | error | solves | steps | rejected |");
    println!("|---|---|---|---|---|---|---|");
    // the errors of the table in docs/validation.md (Time stepping), each asserted within a
    // factor 3 (the scatter of an adaptive integration from one tolerance to the next)
    let documented = [
        (Scheme::BogackiShampine32, [-3.7e-2, -5.8e-3, -8.2e-4, -1.1e-4, -1.9e-5, -2.1e-6]),
        (Scheme::DormandPrince54, [4.5e-5, 4.5e-5, 3.0e-5, 6.1e-7, 1.3e-6, 5.4e-6]),
    ];
    for (scheme, errors) in documented {
        for (tolerance, documented) in [1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7].into_iter().zip(errors) {
            let c = StepControl { tolerance, scheme, ..Default::default() };
            let (y, evals, steps, rejected) = lubricated_pass(c, [-8.0, 0.5], 8.0);
            println!("| {scheme:?} | {tolerance:e} | {y:.7} | {:.1e} | {evals} | {steps} | {rejected} |", y - 0.5);
            let e = y - 0.5;
            assert!(
                e.signum() == f64::signum(documented) && (e / documented) < 3.0 && (documented / e) < 3.0,
                "{scheme:?} at {tolerance:e}: error {e:e}, table {documented:e}"
            );
        }
    }
}

#[test]
fn a_pair_squeezed_by_strain_lands_on_the_gap_floor_and_stays_there_without_stalling() {
    // pure strain u = (y, x) pushes a pair on the axis x = −y together; lubrication slows the gap to
    // an exponential decay, which reaches the floor 1e-6 a at strain ≈ 4; the step that would
    // cross is cut to land in [h_floor, h_floor(1 + ε)], after which the pair is held there
    let solver = dense_solver_with_lubrication(4.0, 1e-6).unwrap();
    let strain = LinearFlow::four_roll(1.0, 1.0).unwrap();
    let c = StepControl::default();
    let floor = c.min_gap;
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let mut sim =
        Simulation::new(&solver, free(vec![[1.6 * h, -1.6 * h], [-1.6 * h, 1.6 * h]], strain), Cell::Unbounded, c)
            .unwrap();
    let gap = |s: &Simulation| {
        let r = relative(s);
        (r[0] * r[0] + r[1] * r[1]).sqrt() - 2.0
    };
    let mut landed_at = None;
    while sim.state.time < 8.0 {
        sim.step(8.0 - sim.state.time).unwrap();
        let h = gap(&sim);
        if std::env::var_os("SQUEEZE_TRACE").is_some() {
            println!("t {:.5} h {h:e} dt {:e}", sim.state.time, sim.state.next_step.unwrap());
        }
        assert!(h >= floor * (1.0 - 1e-9), "gap {h:e} below the floor at t = {}", sim.state.time);
        if landed_at.is_none() && h <= floor * (1.0 + FLOOR_BAND) {
            landed_at = Some((sim.state.time, sim.state.steps, sim.state.events));
        }
        assert!(sim.state.steps < 3000, "the run stalls");
    }
    let (t, steps, events) = landed_at.expect("the pair never reached the floor");
    println!(
        "landed at t = {t:.4} after {steps} steps ({events} event trials); end: gap {:e}, {} steps, {} separations, {} rejected, {} solves",
        gap(&sim),
        sim.state.steps,
        sim.state.overlaps,
        sim.state.rejected,
        sim.state.evaluations
    );
    assert!(events > 0, "the landing should cut a step");
    assert!(gap(&sim) <= floor * (1.0 + FLOOR_BAND), "the pair should be held at the floor");
    assert!(sim.state.overlaps > 0, "holding the pair separates it (counted)");
}

#[test]
fn continuing_from_a_saved_state_is_bit_for_bit_the_uninterrupted_run() {
    // stop half way (at an output time, as a checkpoint does), serialise the state, rebuild the
    // simulation from scratch and continue: the adaptive proposal travels in the state
    let solver = dense_solver_with_lubrication(4.0, 1e-6).unwrap();
    let shear = LinearFlow::new([[0.0, 1.0], [0.0, 0.0]]).unwrap();
    let start = vec![[0.0, 0.0], [-4.0, 0.5], [3.0, -0.4]];
    fn make<'a>(s: &'a dyn HydrodynamicSolver, start: &[[f64; 2]], shear: LinearFlow) -> Simulation<'a> {
        Simulation::new(s, free(start.to_vec(), shear), Cell::Unbounded, StepControl::default()).unwrap()
    }
    let run_to = |sim: &mut Simulation, t_end: f64| {
        let every = 0.7;
        while sim.state.time < t_end * (1.0 - 1e-12) {
            let next = ((sim.state.time / every + 1e-9).floor() + 1.0) * every;
            let cap = next.min(t_end) - sim.state.time;
            sim.step(cap).unwrap();
        }
    };
    let mut whole = make(&solver, &start, shear);
    run_to(&mut whole, 14.0);
    let mut first = make(&solver, &start, shear);
    run_to(&mut first, 7.0);
    let saved = serde_json::to_string(&first.state).unwrap();
    drop(first);
    let mut second = make(&solver, &start, shear);
    second.state = serde_json::from_str::<State>(&saved).unwrap();
    run_to(&mut second, 14.0);
    assert_eq!(second.state.steps, whole.state.steps);
    assert_eq!(second.state.rejected, whole.state.rejected);
    assert_eq!(second.state.time.to_bits(), whole.state.time.to_bits());
    for (a, b) in second.state.positions.iter().zip(&whole.state.positions) {
        assert_eq!(a[0].to_bits(), b[0].to_bits());
        assert_eq!(a[1].to_bits(), b[1].to_bits());
    }
    assert_eq!(second.state.next_step.map(f64::to_bits), whole.state.next_step.map(f64::to_bits));
    // only the re-evaluated first stage after the restart differs
    assert_eq!(second.state.evaluations, whole.state.evaluations + 1);
}

#[test]
fn bad_step_controls_are_named() {
    let d = StepControl::default();
    assert!(d.validate().is_ok());
    let cases = [
        (StepControl { max_step: 0.0, ..d }, "max_step"),
        (StepControl { tolerance: f64::NAN, ..d }, "tolerance"),
        (StepControl { tolerance: 0.5, ..d }, "tolerance"),
        (StepControl { min_step: 1.0, ..d }, "min_step"),
        (StepControl { min_gap: -1.0, ..d }, "min_gap"),
    ];
    for (c, what) in cases {
        assert_eq!(c.validate().unwrap_err().what, what);
    }
    let solver = DenseSolver::new();
    let shear = LinearFlow::new([[0.0, 1.0], [0.0, 0.0]]).unwrap();
    let s = free(vec![[0.0, 0.0]], shear);
    assert!(Simulation::new(&solver, s.clone(), Cell::Unbounded, cases[0].0).is_err());
    let cell = monolayer_sd::lattice::reproducing::ReproducingLattice::new(&shear, 100.0).unwrap();
    let err = Simulation::new(&solver, s, Cell::Reproducing(cell), d).err().unwrap();
    assert_eq!(err.what, "cell");
}
