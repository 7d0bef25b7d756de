//! Property tests (proptest, bounded case counts; the whole file runs in well under 30 s):
//!
//! * the scene parser never panics on random scene texts and values — it loads or gives an
//!   `InputError`;
//! * physical invariances on random small periodic configurations (N = 2 … 20, random traceless
//!   gradients), with lubrication: rotating positions, flow and lattice together rotates every
//!   output; an equivalent lattice basis or a translation changes nothing; the response is linear in the flow gradient; a pure rotation
//!   disturbs nothing (zero stresslets); the dissipation `Σ S:E` is never negative. Dense to
//!   ~1e-11 relative, fast to its tolerance.

use monolayer_sd::prelude::*;
use proptest::prelude::*;
use proptest::test_runner::Config;

fn config(cases: u32) -> Config {
    Config { cases, failure_persistence: None, max_shrink_iters: 64, ..Config::default() }
}

// ---------------------------------------------------------------- parser

/// A number as a hostile user might write it.
fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        (-10.0f64..10.0).prop_map(|v| format!("{v}")),
        prop::sample::select(vec![
            "0", "-0.0", "1e308", "-1e308", "1e-320", "nan", "inf", "-inf", "1e6", "2", "0.5", "\"x\"", "[]", "true",
        ])
        .prop_map(str::to_string),
        (0u32..1_000_000).prop_map(|v| v.to_string()),
    ]
}

fn scene_text() -> impl Strategy<Value = String> {
    let particles = prop_oneof![
        (number(), number(), number(), number())
            .prop_map(|(a, b, c, d)| format!("positions = [[{a}, {b}], [{c}, {d}]]")),
        (0usize..40, number(), any::<u8>())
            .prop_map(|(n, c, s)| format!("random = {{ n = {n}, area_fraction = {c}, seed = {s} }}")),
        (0usize..40, any::<u8>()).prop_map(|(n, s)| format!("random = {{ n = {n}, seed = {s} }}")),
        Just("file = \"/nonexistent.csv\"".to_string()),
        Just(String::new()),
    ];
    let domain = prop_oneof![
        Just(String::new()),
        Just("[domain]\nkind = \"unbounded\"".to_string()),
        (number(), number(), number(), number())
            .prop_map(|(a, b, c, d)| format!("[domain]\nkind = \"periodic\"\nlattice = [[{a}, {b}], [{c}, {d}]]")),
        Just("[domain]\nkind = \"periodic\"\nlattice = [[12.0, 0.0], [3.0, 12.0]]".to_string()),
        number().prop_map(|a| format!("[domain]\nkind = \"reproducing\"\narea = {a}")),
        Just("[domain]\nkind = \"reproducing\"".to_string()),
    ];
    let flow = prop_oneof![
        Just(String::new()),
        (number(), number()).prop_map(|(l, r)| format!("[flow]\nfour_roll = {{ lambda = {l}, rate = {r} }}")),
        (number(), number(), number()).prop_map(|(a, b, c)| format!("[flow]\ngradient = [[{a}, {b}], [{c}, 0.0]]")),
    ];
    let hydro = (
        prop::option::of(number()),
        prop::option::of(number()),
        prop::option::of(number()),
        any::<bool>(),
        prop::sample::select(vec!["dense", "fast", "slow"]),
    )
        .prop_map(|(cut, tol, xi, lub, m)| {
            let mut s = format!("[hydrodynamics]\nmethod = \"{m}\"\nlubrication = {lub}\n");
            for (k, v) in [("lubrication_cutoff", cut), ("tolerance", tol), ("ewald_xi", xi)] {
                if let Some(v) = v {
                    s.push_str(&format!("{k} = {v}\n"));
                }
            }
            s
        });
    let run =
        prop::option::of((number(), number(), number(), number()).prop_map(|(s, e, m, g)| {
            format!("[run]\nstrain = {s}\noutput_every = {e}\nmax_step = {m}\ntolerance = {g}")
        }));
    (number(), number(), particles, domain, flow, hydro, run, prop::option::of("[a-z=\\[\\]\"0-9. \n]{0,30}")).prop_map(
        |(mu, a, p, d, f, h, r, junk)| {
            format!(
                "[fluid]\nviscosity = {mu}\n[particles]\nradius = {a}\n{p}\n{d}\n{f}\n{h}\n{}\n{}",
                r.unwrap_or_default(),
                junk.unwrap_or_default()
            )
        },
    )
}

proptest! {
    #![proptest_config(config(1000))]
    #[test]
    fn the_parser_never_panics(text in scene_text()) {
        // loads, or gives an error that names something
        if let Err(e) = Scene::from_toml_str(&text, std::path::Path::new(".")) {
            prop_assert!(!e.what.is_empty() && !e.why.is_empty(), "{e:?}");
        }
    }
}

// ---------------------------------------------------------------- physics

/// A small periodic configuration: `n` = 2 … 20 spheres on the first `n` nodes of a jittered
/// `k × k` grid (`k = ⌈√n⌉`) of a sheared cell (nearest centres ≥ 2.26 a apart, so gaps ≥ 0.26 a
/// and lubrication acts).
#[derive(Clone, Debug)]
struct Config2d {
    b1: [f64; 2],
    b2: [f64; 2],
    positions: Vec<[f64; 2]>,
}

fn configuration() -> impl Strategy<Value = Config2d> {
    (2usize..=20, -0.5f64..0.5, prop::collection::vec((-0.08f64..0.08, -0.08f64..0.08), 20)).prop_map(|(n, s, jit)| {
        let k = (1..).find(|k| k * k >= n).unwrap();
        let l = 3.2 * k as f64;
        let b1 = [l, 0.0];
        let b2 = [s * l, l];
        let positions = (0..n)
            .map(|i| {
                let f =
                    [(i % k) as f64 / k as f64 + jit[i].0 / k as f64, (i / k) as f64 / k as f64 + jit[i].1 / k as f64];
                [b1[0] * f[0] + b2[0] * f[1], b1[1] * f[0] + b2[1] * f[1]]
            })
            .collect();
        Config2d { b1, b2, positions }
    })
}

/// A traceless gradient.
fn gradient() -> impl Strategy<Value = [[f64; 2]; 2]> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0).prop_map(|(a, b, c)| [[a, b], [c, -a]])
}

fn settings(method: Method) -> HydrodynamicSettings {
    HydrodynamicSettings {
        method,
        fast: FastSettings::new(1e-6, None).unwrap(),
        lubrication: Some(LubricationParameters::default()),
        ..HydrodynamicSettings::default()
    }
}

fn suspension(b1: [f64; 2], b2: [f64; 2], positions: Vec<[f64; 2]>, g: [[f64; 2]; 2]) -> Suspension {
    let n = positions.len();
    Suspension::new(
        1.0,
        1.0,
        positions,
        vec![[0.0; 2]; n],
        vec![0.0; n],
        Domain::Periodic(Lattice::new(b1, b2).unwrap()),
        LinearFlow::new(g).unwrap(),
        HydrodynamicLevel::FTS,
    )
    .unwrap()
}

fn solve(method: Method, s: &Suspension) -> Solution {
    settings(method).build().solve(s).unwrap()
}

fn rot(t: f64, v: [f64; 2]) -> [f64; 2] {
    let (c, s) = (t.cos(), t.sin());
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// `R A Rᵀ` of a 2×2 matrix.
fn rot_matrix(t: f64, a: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let (c, s) = (t.cos(), t.sin());
    let r = [[c, -s], [s, c]];
    let mut out = [[0.0; 2]; 2];
    for i in 0..2 {
        for j in 0..2 {
            for k in 0..2 {
                for l in 0..2 {
                    out[i][j] += r[i][k] * a[k][l] * r[j][l];
                }
            }
        }
    }
    out
}

fn rot_tensor(t: f64, s: InPlaneTensor) -> InPlaneTensor {
    let m = rot_matrix(t, [[s.xx, s.xy], [s.xy, s.yy]]);
    InPlaneTensor { xx: m[0][0], xy: m[0][1], yy: m[1][1], zz: s.zz }
}

/// The disturbance `(U − u∞(x), Ω − Ω∞)` and the stresslets, flattened.
fn disturbance(s: &Suspension, sol: &Solution) -> (Vec<f64>, Vec<f64>) {
    let f = s.flow();
    let mut v = Vec::new();
    let mut st = Vec::new();
    for i in 0..s.len() {
        let u = f.velocity_at(s.positions()[i]);
        v.extend([
            sol.velocities[i][0] - u[0],
            sol.velocities[i][1] - u[1],
            sol.angular_velocities[i] - f.angular_velocity(),
        ]);
        let t = sol.stresslets[i];
        st.extend([t.xx, t.xy, t.yy, t.zz]);
    }
    (v, st)
}

fn scale(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// `max|a − b| ≤ tol · max(scale, floor)`.
fn close(a: &[f64], b: &[f64], tol: f64, floor: f64) -> Result<(), TestCaseError> {
    let s = scale(b).max(floor);
    let d = a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    prop_assert!(d <= tol * s, "difference {d:e} > {tol:e} × {s:e}");
    Ok(())
}

const DENSE_TOL: f64 = 1e-11;
const FAST_TOL: f64 = 1e-5; // the fast solver at tolerance 1e-6 (errors 0.1–0.5 tol, on each side)

fn tol(m: Method) -> f64 {
    if m == Method::Dense {
        DENSE_TOL
    } else {
        FAST_TOL
    }
}

fn check_rotation(m: Method, c: &Config2d, g: [[f64; 2]; 2], t: f64) -> Result<(), TestCaseError> {
    let s = suspension(c.b1, c.b2, c.positions.clone(), g);
    let sr = suspension(rot(t, c.b1), rot(t, c.b2), c.positions.iter().map(|p| rot(t, *p)).collect(), rot_matrix(t, g));
    let (a, b) = (solve(m, &s), solve(m, &sr));
    let mut expect = Vec::new();
    let mut got = Vec::new();
    for i in 0..s.len() {
        let u = rot(t, a.velocities[i]);
        let st = rot_tensor(t, a.stresslets[i]);
        expect.extend([u[0], u[1], a.angular_velocities[i], st.xx, st.xy, st.yy, st.zz]);
        let st = b.stresslets[i];
        got.extend([b.velocities[i][0], b.velocities[i][1], b.angular_velocities[i], st.xx, st.xy, st.yy, st.zz]);
    }
    close(&got, &expect, tol(m), 1e-3)
}

fn check_basis_and_translation(
    m: Method,
    c: &Config2d,
    g: [[f64; 2]; 2],
    shift: [f64; 2],
) -> Result<(), TestCaseError> {
    let s = suspension(c.b1, c.b2, c.positions.clone(), g);
    let (v0, s0) = disturbance(&s, &solve(m, &s));
    // b2 → b2 + b1, b1 → b1 − b2': the same lattice
    let b2 = [c.b2[0] + c.b1[0], c.b2[1] + c.b1[1]];
    let b1 = [c.b1[0] - 2.0 * b2[0], c.b1[1] - 2.0 * b2[1]];
    let e = suspension(b1, b2, c.positions.clone(), g);
    let (v1, s1) = disturbance(&e, &solve(m, &e));
    close(&v1, &v0, tol(m), 1e-3)?;
    close(&s1, &s0, tol(m), 1e-3)?;
    let tr = suspension(c.b1, c.b2, c.positions.iter().map(|p| [p[0] + shift[0], p[1] + shift[1]]).collect(), g);
    let (v2, s2) = disturbance(&tr, &solve(m, &tr));
    close(&v2, &v0, tol(m), 1e-3)?;
    close(&s2, &s0, tol(m), 1e-3)
}

fn check_superposition(m: Method, c: &Config2d, g1: [[f64; 2]; 2], g2: [[f64; 2]; 2]) -> Result<(), TestCaseError> {
    let sum = [[g1[0][0] + g2[0][0], g1[0][1] + g2[0][1]], [g1[1][0] + g2[1][0], g1[1][1] + g2[1][1]]];
    let parts: Vec<_> = [g1, g2, sum]
        .iter()
        .map(|g| {
            let s = suspension(c.b1, c.b2, c.positions.clone(), *g);
            let sol = solve(m, &s);
            let (v, st) = disturbance(&s, &sol);
            [v, st].concat()
        })
        .collect();
    let added: Vec<f64> = parts[0].iter().zip(&parts[1]).map(|(a, b)| a + b).collect();
    close(&parts[2], &added, 2.0 * tol(m), 1e-3)
}

fn check_rotation_flow_and_dissipation(m: Method, c: &Config2d, w: f64, g: [[f64; 2]; 2]) -> Result<(), TestCaseError> {
    // pure rotation: rigid-body motion with the fluid, no disturbance, no stresslets
    let s = suspension(c.b1, c.b2, c.positions.clone(), [[0.0, w], [-w, 0.0]]);
    let (v, st) = disturbance(&s, &solve(m, &s));
    let z = vec![0.0; v.len()];
    close(&v, &z, tol(m), w.abs())?;
    close(&st, &vec![0.0; st.len()], tol(m), w.abs())?;
    // dissipation Σ S:E ≥ 0 for force- and torque-free spheres
    let s = suspension(c.b1, c.b2, c.positions.clone(), g);
    let sol = solve(m, &s);
    let e = s.flow().strain_rate();
    let (mut diss, mut size) = (0.0, 0.0);
    for t in &sol.stresslets {
        let d = t.xx * e.xx + 2.0 * t.xy * e.xy + t.yy * e.yy + t.zz * e.zz;
        diss += d;
        size += d.abs();
    }
    prop_assert!(diss >= -tol(m) * size.max(1e-12), "Σ S:E = {diss:e}");
    Ok(())
}

proptest! {
    #![proptest_config(config(16))]
    #[test]
    fn dense_rotating_everything_rotates_every_output(c in configuration(), g in gradient(), t in 0.0f64..6.3) {
        check_rotation(Method::Dense, &c, g, t)?;
    }
    #[test]
    fn dense_an_equivalent_basis_or_a_translation_changes_nothing(c in configuration(), g in gradient(), dx in -5.0f64..5.0, dy in -5.0f64..5.0) {
        check_basis_and_translation(Method::Dense, &c, g, [dx, dy])?;
    }
    #[test]
    fn dense_the_response_is_linear_in_the_gradient(c in configuration(), g1 in gradient(), g2 in gradient()) {
        check_superposition(Method::Dense, &c, g1, g2)?;
    }
    #[test]
    fn dense_rotation_disturbs_nothing_and_dissipation_is_positive(c in configuration(), w in -2.0f64..2.0, g in gradient()) {
        check_rotation_flow_and_dissipation(Method::Dense, &c, w, g)?;
    }
}

proptest! {
    #![proptest_config(config(8))]
    #[test]
    fn fast_rotating_everything_rotates_every_output(c in configuration(), g in gradient(), t in 0.0f64..6.3) {
        check_rotation(Method::Fast, &c, g, t)?;
    }
    #[test]
    fn fast_an_equivalent_basis_or_a_translation_changes_nothing(c in configuration(), g in gradient(), dx in -5.0f64..5.0, dy in -5.0f64..5.0) {
        check_basis_and_translation(Method::Fast, &c, g, [dx, dy])?;
    }
    #[test]
    fn fast_the_response_is_linear_in_the_gradient(c in configuration(), g1 in gradient(), g2 in gradient()) {
        check_superposition(Method::Fast, &c, g1, g2)?;
    }
    #[test]
    fn fast_rotation_disturbs_nothing_and_dissipation_is_positive(c in configuration(), w in -2.0f64..2.0, g in gradient()) {
        check_rotation_flow_and_dissipation(Method::Fast, &c, w, g)?;
    }
}
