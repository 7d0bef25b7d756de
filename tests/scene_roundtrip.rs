//! `Scene::to_toml`: the resolved scene parses back to the same suspension and settings, bit for
//! bit, for every example scene (random starts written out, reproducing cells by area, contact,
//! run tables); model-layer errors reach the user under their scene keys.

use monolayer_sd::scene::Scene;
use std::path::Path;

fn configs() -> Vec<std::path::PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let mut v: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        // the 10⁴-sphere run is the same code path as the 100-sphere ones, only slower to seed
        .filter(|p| !p.to_string_lossy().contains("10k"))
        .collect();
    v.sort();
    v
}

#[test]
fn resolved_scene_parses_back_bit_for_bit() {
    let paths = configs();
    assert!(paths.len() >= 8, "expected the example scenes, found {paths:?}");
    for p in paths {
        let a = Scene::from_path(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let text = a.to_toml();
        let b = Scene::from_toml_str(&text, Path::new("."))
            .unwrap_or_else(|e| panic!("{}: the resolved scene does not parse: {e}\n{text}", p.display()));
        let sa = &a.suspension;
        let sb = &b.suspension;
        assert_eq!(sa.positions(), sb.positions(), "{}: positions", p.display());
        assert_eq!(sa.forces(), sb.forces(), "{}", p.display());
        assert_eq!(sa.torques(), sb.torques(), "{}", p.display());
        assert_eq!(sa.radius().to_bits(), sb.radius().to_bits());
        assert_eq!(sa.viscosity().to_bits(), sb.viscosity().to_bits());
        assert_eq!(sa.flow(), sb.flow(), "{}: flow", p.display());
        assert_eq!(sa.domain(), sb.domain(), "{}: domain", p.display());
        assert_eq!(sa.level(), sb.level());
        assert_eq!(format!("{:?}", a.hydrodynamics), format!("{:?}", b.hydrodynamics), "{}", p.display());
        assert_eq!(format!("{:?}", a.run), format!("{:?}", b.run), "{}", p.display());
        assert_eq!(format!("{:?}", a.contact), format!("{:?}", b.contact), "{}", p.display());
        assert_eq!(format!("{:?}", a.cell), format!("{:?}", b.cell), "{}: cell", p.display());
        // and it is a fixed point
        assert_eq!(text, b.to_toml(), "{}", p.display());
    }
}

#[test]
fn model_errors_carry_their_scene_keys() {
    let base = r#"
        [fluid]
        viscosity = 1.0
        [particles]
        radius = 1.0
        positions = [[0.0, 0.0], [3.0, 0.0]]
    "#;
    let cases = [
        (base.replace("radius = 1.0", "radius = -1.0"), "particles.radius"),
        (base.replace("viscosity = 1.0", "viscosity = 0.0"), "fluid.viscosity"),
        (base.replace("[3.0, 0.0]", "[1.0, 0.0]"), "particles.positions[0] and [1]"),
        (format!("{base}\n[flow]\ngradient = [[1.0, 0.0], [0.0, 1.0]]"), "flow.gradient"),
        (format!("{base}\n[flow]\nfour_roll = {{ lambda = 2.0, rate = 1.0 }}"), "flow.four_roll.lambda"),
        (format!("{base}\n[domain]\nkind = \"periodic\"\nlattice = [[10.0, 0.0], [20.0, 0.0]]"), "domain.lattice"),
        (
            format!("{base}\n[domain]\nkind = \"reproducing\"\narea = -5.0\n[flow]\nfour_roll = {{ lambda = 0.0, rate = 1.0 }}"),
            "domain.area",
        ),
    ];
    for (text, key) in cases {
        let e = Scene::from_toml_str(&text, Path::new(".")).expect_err(key);
        assert!(e.to_string().starts_with(&format!("{key}:")), "expected `{key}: …`, got `{e}`");
    }
}
