//! `monolayer-sd run` end to end: outputs, bit-for-bit resume from a checkpoint (also after a
//! torn write), and the dilute limit of the particle stress.

use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lattice::Lattice;
use monolayer_sd::rheology::{flow_response, particle_stress};
use monolayer_sd::solver::dense::DenseSolver;
use monolayer_sd::solver::HydrodynamicSolver;
use monolayer_sd::system::Domain;
use monolayer_sd::system::{HydrodynamicLevel, Suspension};
use std::path::PathBuf;

const SCENE: &str = r#"
[fluid]
viscosity = 1.0
[particles]
radius = 1.0
random = { n = 20, area_fraction = 0.3, seed = 4 }
[domain]
kind = "reproducing"
[flow]
four_roll = { lambda = 0.5, rate = 1.0 }
[hydrodynamics]
lubrication = true
method = "fast"
tolerance = 1e-5
[run]
strain = 0.6
output_every = 0.05
checkpoint_every = 5
"#;

/// Options of one `monolayer-sd run` invocation.
#[derive(Clone)]
struct RunOptions {
    out_dir: PathBuf,
    resume: bool,
}

/// Runs the binary's `run` command; the error is its standard error.
fn run(scene: &std::path::Path, opts: &RunOptions) -> Result<(), String> {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_monolayer-sd"));
    cmd.arg("run").arg(scene).arg("--out").arg(&opts.out_dir);
    if opts.resume {
        cmd.arg("--resume");
    }
    let out = cmd.output().map_err(|e| e.to_string())?;
    if out.status.success() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&out.stderr).into_owned())
    }
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("monolayer-sd-run-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn run_writes_its_outputs_and_resumes_bit_for_bit() {
    let d = dir("resume");
    let scene = d.join("scene.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let out = d.join("out");
    let opts = RunOptions { out_dir: out.clone(), resume: false };
    run(&scene, &opts).unwrap();
    for f in [
        "timeseries.csv",
        "trajectory.xyz",
        "summary.json",
        "checkpoint.json",
        "viscosity.png",
        "normal_stress.png",
        "snapshot.png",
    ] {
        assert!(out.join(f).metadata().map(|m| m.len() > 0).unwrap_or(false), "{f} missing");
    }
    let full = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let traj = std::fs::read_to_string(out.join("trajectory.xyz")).unwrap();
    assert_eq!(full.lines().count(), 1 + 13, "header + outputs at strain 0, 0.05, …, 0.6");
    // a kill after the last checkpoint: a torn, half-written line at the end of the files
    let mut f = std::fs::OpenOptions::new().append(true).open(out.join("timeseries.csv")).unwrap();
    std::io::Write::write_all(&mut f, b"99,1.0,garb").unwrap();
    run(&scene, &RunOptions { resume: true, ..opts }).unwrap();
    let resumed = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert_eq!(resumed, full, "resumed time series differs from the uninterrupted run");
    assert_eq!(std::fs::read_to_string(out.join("trajectory.xyz")).unwrap(), traj);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    // smooth spheres in strain approach exponentially; the few pairs that reach the 1e-6 a floor
    // are separated and counted (identically in both runs, as the equal files show)
    assert!(summary["overlaps_resolved"].as_u64().is_some());
    assert!(summary["terminal"]["viscosity_ratio"]["mean"].as_f64().unwrap() > 1.0);
    // the cost block: the particles, the run's counts per unit strain, the resumed process's CPU
    // time per sphere over the strain it covered (from the last checkpoint)
    assert_eq!(summary["particles"].as_u64(), Some(20));
    let (evals, solves) = (summary["evaluations"].as_u64().unwrap(), summary["solves"].as_u64().unwrap());
    assert!(solves >= evals && evals > 0, "{solves} solves, {evals} evaluations");
    let cost = &summary["cost"];
    assert_eq!(cost["evaluations_per_strain"].as_f64(), Some(evals as f64 / 0.6));
    assert_eq!(cost["solves_per_strain"].as_f64(), Some(solves as f64 / 0.6));
    let cpu = summary["provenance"]["cpu_seconds"].as_f64().unwrap();
    let from = summary["provenance"]["from_strain"].as_f64().unwrap();
    assert!(from < 0.6, "resumed from strain {from}");
    let per = cost["cpu_seconds_per_sphere_strain"].as_f64().unwrap();
    assert!((per - cpu / (20.0 * (0.6 - from))).abs() <= 1e-12 * per, "{per} against {cpu} CPU s from strain {from}");
}

#[test]
fn resuming_with_a_different_scene_is_refused() {
    let d = dir("other");
    let scene = d.join("scene.toml");
    std::fs::write(&scene, SCENE.replace("strain = 0.6", "strain = 0.1")).unwrap();
    let opts = RunOptions { out_dir: d.join("out"), resume: false };
    run(&scene, &opts).unwrap();
    std::fs::write(&scene, SCENE.replace("strain = 0.6", "strain = 0.2")).unwrap();
    let err = run(&scene, &RunOptions { resume: true, ..opts }).unwrap_err();
    assert!(err.contains("different scene"), "{err}");
}

#[test]
fn dilute_particle_stress_is_the_einstein_monolayer_value() {
    // Σᵖ = (20/3) μ a c E with corrections O(c): nine spheres at c ≈ 0.003
    let l = 3.0 * (std::f64::consts::PI / 0.003f64).sqrt();
    let lat = Lattice::square(l).unwrap();
    let pos: Vec<[f64; 2]> =
        (0..9).map(|k| [(k % 3) as f64 * l / 3.0 + 0.3 * k as f64, (k / 3) as f64 * l / 3.0]).collect();
    let c = 9.0 * std::f64::consts::PI / lat.area();
    for flow in [LinearFlow::new([[0.0, 1.0], [0.0, 0.0]]).unwrap(), LinearFlow::four_roll(0.5, 1.0).unwrap()] {
        let s =
            Suspension::new(1.0, 1.0, pos.clone(), vec![], vec![], Domain::Periodic(lat), flow, HydrodynamicLevel::FTS)
                .unwrap();
        let sol = DenseSolver::new().solve(&s).unwrap();
        let st = particle_stress(&sol.stresslets, &[], lat.area());
        let r = flow_response(&st, &flow.strain_rate(), 1.0, 1.0, c).unwrap();
        println!("c = {c:.4}: viscosity ratio {:.6}", r.viscosity_ratio);
        // measured 0.999906 in both flows: the O(c) correction is −9.4e-5 here, so a 1e-3 band
        // catches an error of 0.1 % in the normalisation or in any stresslet component
        assert!((r.viscosity_ratio - 1.0).abs() < 1e-3, "{}", r.viscosity_ratio);
    }
}

/// A fast run whose solver plan is reused between evaluations (far field updated, neighbour list
/// within its skin, GMRES warm starts) resumes bit for bit from a checkpoint in the middle of the
/// run: the plan's history is dropped at every checkpoint, in the uninterrupted run as in the
/// resumed one.
#[test]
fn fast_run_reusing_its_plan_resumes_bit_for_bit() {
    use monolayer_sd::dynamics::{Cell, Simulation};
    use monolayer_sd::run::{digest, Run};
    use monolayer_sd::scene::Scene;
    let d = dir("plan");
    let scene = d.join("scene.toml");
    let text = SCENE
        .replace("n = 20, area_fraction = 0.3, seed = 4", "n = 60, area_fraction = 0.4, seed = 8")
        .replace("lambda = 0.5", "lambda = 0.0")
        .replace("tolerance = 1e-5", "tolerance = 1e-4")
        .replace("strain = 0.6", "strain = 0.3")
        .replace("checkpoint_every = 5", "checkpoint_every = 4");
    std::fs::write(&scene, &text).unwrap();
    let out = d.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let go = |resume: bool| {
        let sc = Scene::from_path(&scene).unwrap();
        let solver = sc.hydrodynamics.build();
        let settings = sc.run.unwrap();
        let sim = Simulation::new(solver.as_ref(), sc.suspension, Cell::Reproducing(sc.cell.unwrap()), settings.step)
            .unwrap();
        let mut run = Run::from_simulation(sim, settings);
        run.add_standard_outputs(&out, &digest(&text));
        if resume {
            run.resume().unwrap();
        } else {
            run.start().unwrap();
        }
        run.run_to_end().unwrap();
        let t = run.simulation().plan_timings();
        let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap();
        (read("timeseries.csv"), read("trajectory.xyz"), run.simulation().state.evaluations, t)
    };
    let (series, traj, evaluations, t) = go(false);
    assert!(series.lines().count() == 1 + 7, "header + outputs at strain 0, 0.05, …, 0.3");
    assert!(t.updates > 20 && t.neighbour_list_builds < t.updates / 4, "the plan was reused: {t:?}");
    let (series2, traj2, evaluations2, _) = go(true);
    assert_eq!(series2, series, "resumed time series differs from the uninterrupted run");
    assert_eq!(traj2, traj, "resumed trajectory differs");
    assert_eq!(evaluations2, evaluations, "the same evaluations");
}

/// A hard-contact run by the constrained Euler scheme carries its contact problem's warm start
/// (the last accepted step's forces) through output times in its state, and so in every
/// checkpoint: the checkpoint holds the forces, and a run resumed from it rewrites the same
/// files and spends the same hydrodynamic solves as the uninterrupted run.
#[test]
fn a_hard_contact_euler_run_keeps_its_contact_warm_start_in_the_checkpoint_and_resumes_bit_for_bit() {
    let d = dir("contact-warm");
    let scene = d.join("scene.toml");
    let text = SCENE
        .replace("n = 20, area_fraction = 0.3, seed = 4", "n = 40, area_fraction = 0.55, seed = 3")
        .replace("lambda = 0.5", "lambda = 0.8")
        .replace("tolerance = 1e-5", "tolerance = 1e-4\n[contact]\nmodel = \"hard\"\nroughness = 0.01")
        .replace("strain = 0.6", "strain = 0.5\nscheme = \"euler\"\nmax_step = 0.025")
        .replace("checkpoint_every = 5", "checkpoint_every = 3");
    std::fs::write(&scene, &text).unwrap();
    let out = d.join("out");
    let opts = RunOptions { out_dir: out.clone(), resume: false };
    run(&scene, &opts).unwrap();
    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap();
    let (series, traj) = (read("timeseries.csv"), read("trajectory.xyz"));
    assert_eq!(series.lines().count(), 1 + 11, "header + outputs at strain 0, 0.05, …, 0.5");
    let summary = |s: &str| -> serde_json::Value { serde_json::from_str(s).unwrap() };
    let first = summary(&read("summary.json"));
    let checkpoint = summary(&read("checkpoint.json"));
    let warm = &checkpoint["state"]["contact_warm"];
    let forces = warm["lambda"].as_array().map_or(0, |l| l.len());
    assert!(forces > 0 && warm["alpha0"].as_f64().is_some(), "the checkpoint's warm start: {warm}");
    run(&scene, &RunOptions { resume: true, ..opts }).unwrap();
    assert_eq!(read("timeseries.csv"), series, "resumed time series differs from the uninterrupted run");
    assert_eq!(read("trajectory.xyz"), traj, "resumed trajectory differs");
    let resumed = summary(&read("summary.json"));
    assert!(resumed["provenance"]["from_strain"].as_f64().unwrap() > 0.0, "resumed from a checkpoint");
    for k in ["evaluations", "solves", "steps"] {
        assert_eq!(resumed[k], first[k], "{k}");
    }
}

/// The constrained Euler step following a quantile of the particles' moves
/// (`run.displacement_quantile`) rather than the largest: fewer steps (measured 39 against 57),
/// no pair below the roughness height at any output, and `displacement_quantile = 1` the
/// default's run bit for bit.
#[test]
fn a_step_following_a_quantile_of_the_moves_takes_fewer_steps_and_holds_every_contact() {
    let d = dir("quantile");
    let text = SCENE
        .replace("n = 20, area_fraction = 0.3, seed = 4", "n = 40, area_fraction = 0.55, seed = 3")
        .replace("lambda = 0.5", "lambda = 0.8")
        .replace("tolerance = 1e-5", "tolerance = 1e-4\n[contact]\nmodel = \"hard\"\nroughness = 0.01")
        .replace(
            "strain = 0.6",
            "strain = 0.3\nscheme = \"euler\"\nmax_step = 0.025\ntrajectory = false\nplots = false",
        );
    let go = |name: &str, extra: &str| -> serde_json::Value {
        let scene = d.join(format!("{name}.toml"));
        std::fs::write(&scene, text.replace("scheme = \"euler\"", &format!("scheme = \"euler\"{extra}"))).unwrap();
        let out = d.join(name);
        run(&scene, &RunOptions { out_dir: out.clone(), resume: false }).unwrap();
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
    };
    let (largest, one, q) =
        (go("largest", ""), go("one", "\ndisplacement_quantile = 1.0"), go("q", "\ndisplacement_quantile = 0.8"));
    assert_eq!(one["terminal"], largest["terminal"], "displacement_quantile = 1 is the default");
    assert_eq!(one["evaluations"], largest["evaluations"]);
    let evals = |s: &serde_json::Value| s["evaluations"].as_u64().unwrap();
    println!("evaluations: largest {}, 0.8 quantile {}", evals(&largest), evals(&q));
    assert!((evals(&q) as f64) < 0.9 * evals(&largest) as f64, "{} vs {}", evals(&q), evals(&largest));
    for s in [&largest, &q] {
        let h = s["gap_floor"]["smallest_gap"].as_f64().unwrap();
        assert!(h >= 0.01 * (1.0 - 1e-6), "smallest gap {h} below the roughness height");
    }
}
