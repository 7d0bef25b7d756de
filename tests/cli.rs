//! The `monolayer-sd` command end to end: the README's example scenes, the JSON shape, and bad
//! scenes that must fail with a message naming the problem (never a panic, never a NaN).

mod common;

use common::{bin, root, tmpdir};

#[test]
fn example_scenes_run_end_to_end_and_write_the_documented_json() {
    for scene in ["configs/pair_in_shear.toml", "configs/periodic_mixed_flow.toml"] {
        let out = tmpdir("example").join("out.json");
        let st = bin().arg("solve").arg(root().join(scene)).arg("--output").arg(&out).status().unwrap();
        assert!(st.success(), "{scene}");
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        assert_eq!(v["method"], "dense");
        assert!(v["seconds"].as_f64().unwrap() >= 0.0);
        let parts = v["particles"].as_array().unwrap();
        for p in parts {
            for key in ["position", "velocity", "disturbance_velocity", "force"] {
                assert_eq!(p[key].as_array().unwrap().len(), 2, "{key}");
            }
            for key in ["angular_velocity", "disturbance_angular_velocity", "torque"] {
                assert!(p[key].as_f64().unwrap().is_finite(), "{key}");
            }
            for key in ["xx", "xy", "yy", "zz"] {
                assert!(p["stresslet"][key].as_f64().unwrap().is_finite());
            }
        }
        let periodic = scene.contains("periodic");
        assert_eq!(v["bulk"]["area"].is_null(), !periodic);
        assert_eq!(v["bulk"]["particle_stress"].is_null(), !periodic);
        if periodic {
            // the particle stress is the cell average of the stresslets
            let a = v["bulk"]["area"].as_f64().unwrap();
            let sxy: f64 = parts.iter().map(|p| p["stresslet"]["xy"].as_f64().unwrap()).sum();
            assert!((v["bulk"]["particle_stress"]["xy"].as_f64().unwrap() - sxy / a).abs() < 1e-12);
            let c = v["bulk"]["area_fraction"].as_f64().unwrap();
            assert!((c - 16.0 * std::f64::consts::PI / 256.0).abs() < 1e-12);
        } else {
            // a pair in shear: equal and opposite disturbance velocities, equal stresslets
            let u0 = parts[0]["disturbance_velocity"][1].as_f64().unwrap();
            let u1 = parts[1]["disturbance_velocity"][1].as_f64().unwrap();
            assert!((u0 + u1).abs() < 1e-13 && u1 < 0.0);
        }
    }
}

fn solve_text(name: &str, text: &str) -> (bool, String, String) {
    let d = tmpdir(name);
    let p = d.join("scene.toml");
    std::fs::write(&p, text).unwrap();
    let out = bin().arg("solve").arg(&p).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

const GOOD: &str = r#"
[fluid]
viscosity = 1.0
[particles]
radius = 1.0
positions = [[-1.05, 0.0], [1.05, 0.0]]
[domain]
kind = "unbounded"
[flow]
gradient = [[0.0, 1.0], [0.0, 0.0]]
"#;

#[test]
fn bad_scenes_fail_with_a_message_that_names_the_problem() {
    let cases: Vec<(&str, String, &str)> = vec![
        ("overlap", GOOD.replace("-1.05", "-0.9"), "overlap"),
        ("radius", GOOD.replace("radius = 1.0", "radius = -1.0"), "particles.radius"),
        ("viscosity", GOOD.replace("viscosity = 1.0", "viscosity = 0.0"), "fluid.viscosity"),
        ("trace", GOOD.replace("[[0.0, 1.0], [0.0, 0.0]]", "[[1.0, 1.0], [0.0, 0.0]]"), "traceless"),
        ("nan", GOOD.replace("[[0.0, 1.0], [0.0, 0.0]]", "[[nan, 1.0], [0.0, 0.0]]"), "non-finite"),
        ("unknown", GOOD.replace("[fluid]", "[fluid]\ndensity = 3.0"), "unknown field"),
        ("length", GOOD.replace("[1.05, 0.0]]", "[1.05, 0.0, 2.0]]"), "length"),
        ("flowkind", GOOD.replace("gradient = [[0.0, 1.0], [0.0, 0.0]]", "shear = 1.0"), "unknown field"),
        ("domainkind", GOOD.replace("kind = \"unbounded\"", "kind = \"toroidal\""), "unknown variant"),
        (
            "netforce",
            GOOD.replace("kind = \"unbounded\"", "kind = \"periodic\"\nlattice = [[20.0, 0.0], [0.0, 20.0]]")
                .replace("[domain]", "forces = [[1.0, 0.0], [0.0, 0.0]]\n[domain]"),
            "net force",
        ),
        (
            "degenerate",
            GOOD.replace("kind = \"unbounded\"", "kind = \"periodic\"\nlattice = [[2.0, 1.0], [4.0, 2.0]]"),
            "degenerate",
        ),
        (
            "tinycell",
            GOOD.replace("kind = \"unbounded\"", "kind = \"periodic\"\nlattice = [[1.5, 0.0], [0.0, 30.0]]"),
            "too small",
        ),
        ("far", GOOD.replace("[1.05, 0.0]]", "[1.0e12, 0.0]]"), "radii from the origin"),
        ("ftstrain", GOOD.replace("[domain]", "[hydrodynamics]\nlevel = \"FT\"\n[domain]"), "FT"),
        ("forcelen", GOOD.replace("[domain]", "forces = [[1.0, 0.0]]\n[domain]"), "particles.forces"),
        ("nofile", GOOD.replace("positions = [[-1.05, 0.0], [1.05, 0.0]]", "file = \"missing.csv\""), "cannot be read"),
    ];
    for (name, text, needle) in cases {
        let (ok, stdout, stderr) = solve_text(name, &text);
        assert!(!ok, "{name}: should fail");
        assert!(stdout.is_empty(), "{name}: printed output on failure");
        assert!(stderr.contains(needle), "{name}: message {stderr:?} should mention {needle:?}");
        assert!(!stderr.contains("panicked"), "{name}: panicked");
    }
}

#[test]
fn positions_can_come_from_a_csv_file() {
    let d = tmpdir("csv");
    std::fs::write(d.join("p.csv"), "x,y\n-1.05, 0.0\n1.05 0.0 # second\n").unwrap();
    let text = GOOD.replace("positions = [[-1.05, 0.0], [1.05, 0.0]]", "file = \"p.csv\"");
    std::fs::write(d.join("s.toml"), &text).unwrap();
    std::fs::write(d.join("inline.toml"), GOOD).unwrap();
    let a = bin().arg("solve").arg(d.join("s.toml")).output().unwrap();
    let b = bin().arg("solve").arg(d.join("inline.toml")).output().unwrap();
    assert!(a.status.success() && b.status.success());
    let va: serde_json::Value = serde_json::from_slice(&a.stdout).unwrap();
    let vb: serde_json::Value = serde_json::from_slice(&b.stdout).unwrap();
    assert_eq!(va["particles"], vb["particles"]);
}

#[test]
fn lattice_report_lists_the_lattice_and_refuses_a_bad_area() {
    let cases: [(&[&str], Vec<&str>); 5] = [
        (&["--lambda", "1", "--rate", "1"], vec!["hyperbolic", "[[2, 1], [1, 1]]", "0.962424", "0.9457", "90.0000°"]),
        (&["--lambda", "0.1", "--rate", "1"], vec!["hyperbolic", "3.0435", "0.5318", "35.0968", "3.4702", "automatic"]),
        (&["--lambda", "0", "--rate", "2"], vec!["parabolic", "Lees–Edwards", "[[1, 1], [0, 1]]", "0.5000"]),
        (&["--lambda", "-0.25", "--rate", "1"], vec!["elliptic", "3.1416", "0.7071"]),
        (&["--gradient", "0,0,0,0"], vec!["quiescent", "∞", "1.0000"]),
    ];
    for (args, needles) in cases {
        let out = bin().arg("lattice").args(args).args(["--area", "1"]).output().unwrap();
        assert!(out.status.success());
        let rep = String::from_utf8_lossy(&out.stdout);
        for n in needles {
            assert!(rep.contains(n), "report lacks {n:?}:\n{rep}");
        }
    }
    for area in ["-1", "0", "nan"] {
        let out = bin().args(["lattice", "--lambda", "0.5", &format!("--area={area}")]).output().unwrap();
        assert_eq!(out.status.code(), Some(2));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("--area: must be"), "{err}");
    }
}
