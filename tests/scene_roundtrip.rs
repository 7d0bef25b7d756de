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

/// The contact model a scene's text names (what a sweep's cost estimate groups its points by) is
/// the model the scene resolves to, for every example scene and for its resolved TOML; no
/// `[contact]` table and `model = "none"` both read as smooth.
#[test]
fn the_contact_model_named_in_a_scene_is_the_one_it_resolves_to() {
    use monolayer_sd::contact::ContactModel;
    use monolayer_sd::scene::contact_model_name;
    let mut seen = std::collections::BTreeSet::new();
    for p in configs() {
        let text = std::fs::read_to_string(&p).unwrap();
        let sc = Scene::from_path(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let resolved = match sc.contact {
            ContactModel::None => "smooth",
            ContactModel::Hard(_) => "hard",
            ContactModel::Asperity(_) => "asperity",
        };
        assert_eq!(contact_model_name(&text), resolved, "{}", p.display());
        assert_eq!(contact_model_name(&sc.to_toml()), resolved, "{}: resolved TOML", p.display());
        seen.insert(resolved);
    }
    assert!(seen.contains("smooth") && seen.contains("hard"), "the examples name {seen:?}");
    let asperity = "[contact]\nmodel = \"asperity\"\nroughness = 0.01\nforce_factor = 2e-4\n";
    assert_eq!(contact_model_name(asperity), "asperity");
    assert_eq!(contact_model_name("[contact]\nmodel = \"none\"\n"), "smooth");
    assert_eq!(contact_model_name("[fluid]\nviscosity = 1.0\n"), "smooth");
}
