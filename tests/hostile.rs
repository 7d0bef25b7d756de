//! A hostile user's inputs, each refused or bounded — never a panic, a hang, an
//! unbounded allocation, a silently ignored setting or a checkpoint that lies. Every case runs
//! the release binary (or the library) and states the expected outcome.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;

use common::{bin, fresh_dir as tmpdir};

/// 16 spheres on a 4×4 grid in a 16×16 periodic cell (as configs/periodic_mixed_flow.toml).
fn periodic16(hydro: &str) -> String {
    let pos: Vec<String> =
        (0..16).map(|k| format!("[{}, {}]", 2.0 + 4.0 * (k % 4) as f64, 2.0 + 4.0 * (k / 4) as f64)).collect();
    format!(
        "[fluid]\nviscosity = 1.0\n[particles]\nradius = 1.0\npositions = [{}]\n[domain]\nkind = \"periodic\"\n\
         lattice = [[16.0, 0.0], [0.0, 16.0]]\n[flow]\nfour_roll = {{ lambda = 0.5, rate = 1.0 }}\n[hydrodynamics]\n{hydro}\n",
        pos.join(", ")
    )
}

/// A small, quick run: 6 spheres in a Lees–Edwards cell to strain 0.2.
fn small_run(hydro: &str, run: &str) -> String {
    format!(
        "[fluid]\nviscosity = 1.0\n[particles]\nradius = 1.0\nrandom = {{ n = 6, area_fraction = 0.2, seed = 3 }}\n\
         [domain]\nkind = \"reproducing\"\n[flow]\nfour_roll = {{ lambda = 0.0, rate = 1.0 }}\n[hydrodynamics]\n{hydro}\n\
         [run]\n{run}\n"
    )
}

const RUN: &str = "strain = 0.2\noutput_every = 0.05\ncheckpoint_every = 2";

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Runs `cmd`, returning its output and wall time.
fn timed(cmd: &mut Command) -> (Output, Duration) {
    let t = Instant::now();
    let o = cmd.output().unwrap();
    (o, t.elapsed())
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Expects exit code 2 (never the 101 of a panic) and a message containing every `needle`.
fn refused(o: &Output, needles: &[&str]) -> String {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "expected a refusal (exit 2), got {:?}: {e}", o.status);
    for n in needles {
        assert!(e.contains(n), "message lacks {n:?}: {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
    e
}

fn solve(scene: &Path) -> (Output, Duration) {
    timed(bin().arg("solve").arg(scene))
}

#[test]
fn a_huge_lubrication_cutoff_is_refused_at_once_with_its_range() {
    let d = tmpdir("cutoff");
    for cutoff in ["1e6", "1000", "20.5"] {
        let p = write(&d, "s.toml", &periodic16(&format!("lubrication = true\nlubrication_cutoff = {cutoff}")));
        let (o, t) = solve(&p);
        refused(&o, &["hydrodynamics.lubrication_cutoff", "(2, 20]"]);
        assert!(t < Duration::from_secs(5), "{cutoff}: {t:?}");
    }
    // the largest accepted cutoff is quick (and the library guard: LubricationParameters::new)
    let p = write(&d, "s.toml", &periodic16("lubrication = true\nlubrication_cutoff = 20"));
    let (o, t) = solve(&p);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(t < Duration::from_secs(20), "{t:?}");
    assert!(monolayer_sd::lubrication::LubricationParameters::new(1e6, 1e-6).is_err());
}

#[test]
fn a_costly_ewald_xi_is_refused_with_its_estimate_before_any_work() {
    // (fast ξ = 1e-3 on these 16 spheres is not refused: its 1.8e7 pair images in the
    // present storage need ~1.7 GB (`MeshCost`), within the 8 GB allowed; it solves in ~5 s. ξ = 1e-4 needs ~114 GB.)
    let d = tmpdir("xi");
    for (method, xi) in
        [("dense", "100"), ("dense", "10"), ("dense", "1e-3"), ("dense", "0.003"), ("fast", "100"), ("fast", "1e-4")]
    {
        let p = write(&d, "s.toml", &periodic16(&format!("method = \"{method}\"\newald_xi = {xi}")));
        let (o, t) = solve(&p);
        let e = refused(&o, &["hydrodynamics.ewald_xi", "GB"]);
        assert!(t < Duration::from_secs(5), "{method} {xi}: {t:?}: {e}");
    }
    // the same bound holds when the CLI switches the method (checked for the method used)
    let p = write(&d, "s.toml", &periodic16("method = \"fast\"\newald_xi = 10"));
    let (o, _) = timed(bin().arg("solve").arg(&p).arg("--method").arg("dense"));
    refused(&o, &["ewald_xi"]);
    // and in the library, in the solver's prepare (no scene involved)
    let sc = monolayer_sd::scene::Scene::from_toml_str(&periodic16(""), Path::new(".")).unwrap();
    let solver = monolayer_sd::solver::dense::DenseSolver::new().ewald_xi(100.0);
    let t = Instant::now();
    assert!(monolayer_sd::solver::HydrodynamicSolver::solve(&solver, &sc.suspension).is_err());
    assert!(t.elapsed() < Duration::from_secs(2));
    // a ξ near the default still works
    let p = write(&d, "s.toml", &periodic16("ewald_xi = 0.5"));
    assert!(solve(&p).0.status.success());
}

#[test]
fn ewald_xi_in_free_space_is_refused() {
    let d = tmpdir("xi-free");
    let p = write(
        &d,
        "s.toml",
        "[fluid]\nviscosity = 1.0\n[particles]\nradius = 1.0\npositions = [[-1.5, 0.0], [1.5, 0.0]]\n[hydrodynamics]\newald_xi = 0.5\n",
    );
    refused(&solve(&p).0, &["hydrodynamics.ewald_xi", "unbounded"]);
}

#[test]
fn an_output_cadence_longer_than_the_run_is_refused_not_run_for_zero_steps() {
    let d = tmpdir("every");
    let p = write(&d, "s.toml", &small_run("", "strain = 0.2\noutput_every = 1e9"));
    let (o, _) = timed(bin().arg("run").arg(&p).arg("--out").arg(d.join("o")));
    refused(&o, &["run.output_every", "strain"]);
    // too many outputs: refused with the count
    let p = write(&d, "s.toml", &small_run("", "strain = 1e6\noutput_every = 1e-3"));
    let (o, _) = timed(bin().arg("run").arg(&p).arg("--out").arg(d.join("o")));
    refused(&o, &["run.output_every", "1e9 outputs"]);
    // the library type refuses it too
    use monolayer_sd::run::{OutputCadence, RunSettings};
    let c = OutputCadence::new(1e9, 10).unwrap();
    assert_eq!(RunSettings::new(0.2, c, Default::default()).unwrap_err().what, "output_every");
}

fn run_ok(scene: &Path, out: &Path, extra: &[&str]) -> Output {
    let o = bin().arg("run").arg(scene).arg("--out").arg(out).args(extra).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    o
}

fn edit_checkpoint(out: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let p = out.join("checkpoint.json");
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
}

/// Rewrites the checkpoint's checksum to match its (edited) contents, as a forger would.
fn reseal(out: &Path) {
    let p = out.join("checkpoint.json");
    let mut ck: monolayer_sd::run::Checkpoint = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    ck.checksum = ck.compute_checksum().unwrap();
    std::fs::write(&p, serde_json::to_string(&ck).unwrap()).unwrap();
}

#[test]
fn an_edited_checkpoint_is_refused_and_nothing_is_padded() {
    let d = tmpdir("ck-edit");
    let scene = write(&d, "s.toml", &small_run("", RUN));
    let out = d.join("o");
    run_ok(&scene, &out, &[]);
    let ts = out.join("timeseries.csv");
    let len = std::fs::metadata(&ts).unwrap().len();
    let resume = || bin().arg("run").arg(&scene).arg("--out").arg(&out).arg("--resume").output().unwrap();
    let ck_text = std::fs::read_to_string(out.join("checkpoint.json")).unwrap();

    // 1. a mark set to 1e9: the checksum fails
    edit_checkpoint(&out, |v| v["marks"][0] = serde_json::json!(1_000_000_000u64));
    refused(&resume(), &["checkpoint.json", "checksum", "edited or corrupted"]);
    assert_eq!(std::fs::metadata(&ts).unwrap().len(), len, "no padding");

    // 2. the same edit, resealed: the mark no longer agrees with what the checkpoint vouches for
    reseal(&out);
    refused(&resume(), &["timeseries.csv", "vouches"]);
    assert_eq!(std::fs::metadata(&ts).unwrap().len(), len);

    // 3. mark and vouched length both 1e9, resealed: the file is shorter — refused, not padded
    std::fs::write(out.join("checkpoint.json"), &ck_text).unwrap();
    edit_checkpoint(&out, |v| {
        v["marks"][0] = serde_json::json!(1_000_000_000u64);
        v["files"][0]["bytes"] = serde_json::json!(1_000_000_000u64);
    });
    reseal(&out);
    refused(&resume(), &["timeseries.csv", "1000000000"]);
    assert_eq!(std::fs::metadata(&ts).unwrap().len(), len);

    // 4. a byte of the time series changed within the vouched part: the hash disagrees
    std::fs::write(out.join("checkpoint.json"), &ck_text).unwrap();
    let mut bytes = std::fs::read(&ts).unwrap();
    let k = bytes.iter().position(|&b| b == b'\n').unwrap() + 1; // first digit of the first row
    bytes[k] = if bytes[k] == b'7' { b'8' } else { b'7' };
    std::fs::write(&ts, &bytes).unwrap();
    refused(&resume(), &["timeseries.csv", "hash", "changed after the checkpoint"]);

    // 5. the time series deleted: refused, naming the file
    std::fs::remove_file(&ts).unwrap();
    refused(&resume(), &["timeseries.csv", "No such file"]);

    // 6. a checkpoint without a checksum is refused, naming what is missing
    edit_checkpoint(&out, |v| {
        v.as_object_mut().unwrap().remove("checksum");
    });
    refused(&resume(), &["not a valid checkpoint", "checksum"]);
}

#[test]
fn a_clean_resume_still_reproduces_the_run() {
    let d = tmpdir("ck-ok");
    let scene = write(&d, "s.toml", &small_run("", RUN));
    let out = d.join("o");
    run_ok(&scene, &out, &[]);
    let first = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    run_ok(&scene, &out, &["--resume"]);
    assert_eq!(std::fs::read_to_string(out.join("timeseries.csv")).unwrap(), first);
}

#[test]
fn resuming_with_another_method_needs_allow_change_and_is_recorded() {
    let d = tmpdir("ck-method");
    let scene = write(&d, "s.toml", &small_run("method = \"fast\"", RUN));
    let out = d.join("o");
    run_ok(&scene, &out, &[]);
    let o =
        bin().arg("run").arg(&scene).arg("--out").arg(&out).args(["--resume", "--method", "dense"]).output().unwrap();
    refused(&o, &["fast, tolerance", "dense", "--allow-change"]);
    let o = run_ok(&scene, &out, &["--resume", "--method", "dense", "--allow-change"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["method"], "fast then dense");
    assert_eq!(v["solvers"].as_array().unwrap().len(), 2);
    assert_eq!(v["solvers"][1]["method"], "dense");
    // another tolerance is a change too
    let scene2 = write(&d, "s2.toml", &small_run("method = \"fast\"\ntolerance = 1e-6", RUN));
    let o = bin().arg("run").arg(&scene2).arg("--out").arg(&out).arg("--resume").output().unwrap();
    refused(&o, &[]); // (a different scene text: refused either way)
}

#[test]
fn outputs_refuse_devices_and_directories_write_through_links_and_leave_no_temporaries() {
    let d = tmpdir("io");
    let scene = write(&d, "s.toml", &periodic16(""));
    // a device: refused, and the device node is still a device
    if Path::new("/dev/full").exists() {
        let o = bin().arg("solve").arg(&scene).args(["--output", "/dev/full"]).output().unwrap();
        refused(&o, &["/dev/full", "character device"]);
        use std::os::unix::fs::FileTypeExt;
        assert!(std::fs::metadata("/dev/full").unwrap().file_type().is_char_device());
    }
    // a directory: refused, and nothing left behind in its parent
    let target = d.join("adir");
    std::fs::create_dir(&target).unwrap();
    let o = bin().arg("solve").arg(&scene).arg("--output").arg(&target).output().unwrap();
    refused(&o, &["adir", "directory"]);
    let left: Vec<_> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert!(left.iter().all(|n| !n.to_string_lossy().contains(".tmp")), "{left:?}");
    // a symlink: written through to its target, the link kept
    let real = d.join("real.json");
    let link = d.join("link.json");
    std::fs::write(&real, "old").unwrap();
    std::os::unix::fs::symlink("real.json", &link).unwrap();
    let o = bin().arg("solve").arg(&scene).arg("--output").arg(&link).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&real).unwrap()).unwrap();
    assert_eq!(v["particles"].as_array().unwrap().len(), 16);
    // a failing write (missing directory): the error names the path, nothing left behind
    let o = bin().arg("solve").arg(&scene).arg("--output").arg(d.join("nodir/x.json")).output().unwrap();
    refused(&o, &["nodir"]);
    // the library function directly
    let e = monolayer_sd::output::write_atomically(&target, b"x").unwrap_err();
    assert!(e.to_string().contains("directory"), "{e}");
}

#[test]
fn a_full_or_closed_stdout_is_an_error_not_a_panic() {
    let d = tmpdir("stdout");
    let scene = write(&d, "s.toml", &periodic16(""));
    if Path::new("/dev/full").exists() {
        let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
        let o = bin().arg("solve").arg(&scene).stdout(full).output().unwrap();
        refused(&o, &["standard output", "No space left"]);
    }
    // a closed pipe (EPIPE): the reader is gone before the solve finishes
    let mut child = bin().arg("solve").arg(&scene).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    refused(&o, &["standard output"]);
}

#[test]
fn an_area_fraction_the_cell_decides_is_never_silently_ignored() {
    let d = tmpdir("area");
    let base =
        "[fluid]\nviscosity = 1.0\n[flow]\nfour_roll = { lambda = 0.0, rate = 1.0 }\n[particles]\nradius = 1.0\n";
    // fixed lattice: 16 spheres in 256 a² fill 0.196; asking 0.4 is refused
    let lattice = "[domain]\nkind = \"periodic\"\nlattice = [[16.0, 0.0], [0.0, 16.0]]\n";
    let p = write(&d, "s.toml", &format!("{base}random = {{ n = 16, area_fraction = 0.4, seed = 1 }}\n{lattice}"));
    refused(&solve(&p).0, &["particles.random.area_fraction", "domain.lattice", "0.19"]);
    // reproducing cell with its own area: same
    let area = "[domain]\nkind = \"reproducing\"\narea = 1600.0\n";
    let p = write(&d, "s.toml", &format!("{base}random = {{ n = 16, area_fraction = 0.4, seed = 1 }}\n{area}"));
    refused(&solve(&p).0, &["particles.random.area_fraction", "domain.area"]);
    // leaving it out, or giving the value the cell implies, is fine
    let p = write(&d, "s.toml", &format!("{base}random = {{ n = 16, seed = 1 }}\n{lattice}"));
    assert!(solve(&p).0.status.success());
    let c = 16.0 * std::f64::consts::PI / 256.0;
    let p = write(&d, "s.toml", &format!("{base}random = {{ n = 16, area_fraction = {c}, seed = 1 }}\n{lattice}"));
    assert!(solve(&p).0.status.success());
    // a reproducing cell without area needs it, in (0, 0.9)
    let p = write(
        &d,
        "s.toml",
        &format!("{base}random = {{ n = 16, area_fraction = 0.95 }}\n[domain]\nkind = \"reproducing\"\n"),
    );
    refused(&solve(&p).0, &["particles.random.area_fraction", "(0, 0.9)"]);
    let p = write(
        &d,
        "s.toml",
        &format!("{base}random = {{ n = 0, area_fraction = 0.3 }}\n[domain]\nkind = \"reproducing\"\n"),
    );
    refused(&solve(&p).0, &["particles.random.n"]);
}

#[test]
fn a_gap_fraction_of_one_or_more_is_refused() {
    let d = tmpdir("gapfrac");
    let p = write(&d, "s.toml", &small_run("", &format!("{RUN}\ngap_fraction = 2")));
    let o = bin().arg("run").arg(&p).arg("--out").arg(d.join("o")).output().unwrap();
    // not a setting (steps are error-controlled): refused by name, pointing at run.tolerance
    refused(&o, &["run.gap_fraction", "run.tolerance"]);
}

#[test]
fn absurd_units_are_refused_by_name_not_as_a_non_finite_solution() {
    let d = tmpdir("units");
    let scene = |radius: &str, viscosity: &str, x: f64| {
        format!(
            "[fluid]\nviscosity = {viscosity}\n[particles]\nradius = {radius}\npositions = [[{:e}, 0.0], [{x:e}, 0.0]]\n\
             [flow]\ngradient = [[0.0, 1.0], [0.0, 0.0]]\n",
            -x
        )
    };
    for (r, mu, x, key) in [
        ("1e-300", "1.0", 1.05e-300, "particles.radius"),
        ("1e200", "1.0", 1.05e200, "particles.radius"),
        ("1.0", "1e308", 1.05, "fluid.viscosity"),
        ("1.0", "1e-200", 1.05, "fluid.viscosity"),
    ] {
        let p = write(&d, "s.toml", &scene(r, mu, x));
        let e = refused(&solve(&p).0, &[key]);
        assert!(!e.contains("non-finite"), "{e}");
    }
    // loads whose reduced size (|F|/μa²) is beyond 1e250
    let text = "[fluid]\nviscosity = 1e-10\n[particles]\nradius = 1.0\npositions = [[-1.5, 0.0], [1.5, 0.0]]\nforces = [[1e260, 0.0], [0.0, 0.0]]\n";
    let p = write(&d, "s.toml", text);
    let e = refused(&solve(&p).0, &["particles.forces", "1e250"]);
    assert!(!e.contains("non-finite"), "{e}");
}

#[test]
fn io_errors_name_the_path() {
    let d = tmpdir("paths");
    let scene = write(&d, "s.toml", &small_run("", RUN));
    // an output directory that cannot be created (its parent is a file)
    let file = write(&d, "plain", "x");
    let o = bin().arg("run").arg(&scene).arg("--out").arg(file.join("out")).output().unwrap();
    refused(&o, &["plain/out"]);
    // a resume with no checkpoint
    let o = bin().arg("run").arg(&scene).arg("--out").arg(d.join("empty")).arg("--resume").output().unwrap();
    refused(&o, &["empty/checkpoint.json"]);
    // an output file that is a directory
    let out = d.join("o");
    std::fs::create_dir_all(out.join("timeseries.csv")).unwrap();
    let o = bin().arg("run").arg(&scene).arg("--out").arg(&out).output().unwrap();
    refused(&o, &["timeseries.csv", "directory"]);
}

#[test]
fn gaps_below_the_floor_are_reported() {
    let d = tmpdir("floor");
    // a pair 1e-8 a apart: solve warns on stderr
    let p = write(
        &d,
        "s.toml",
        "[fluid]\nviscosity = 1.0\n[particles]\nradius = 1.0\npositions = [[-1.000000005, 0.0], [1.000000005, 0.0]]\n\
         [flow]\ngradient = [[0.0, 1.0], [0.0, 0.0]]\n[hydrodynamics]\nlubrication = true\n",
    );
    let o = bin().arg("solve").arg(&p).output().unwrap();
    assert!(o.status.success());
    let e = stderr(&o);
    assert!(e.contains("warning") && e.contains("floor") && e.contains("9.99999993922529e-9"), "{e}");
    // a run starting from such a pair: stderr and summary.json say so, with the smallest gap
    let p = write(
        &d,
        "r.toml",
        "[fluid]\nviscosity = 1.0\n[particles]\nradius = 1.0\npositions = [[4.0, 5.0], [6.00000001, 5.0]]\n\
         [domain]\nkind = \"reproducing\"\narea = 100.0\n[flow]\nfour_roll = { lambda = 0.0, rate = 1.0 }\n\
         [hydrodynamics]\nlubrication = true\n[run]\nstrain = 0.02\noutput_every = 0.01\n",
    );
    let o = run_ok(&p, &d.join("o"), &[]);
    assert!(stderr(&o).contains("below the floor"), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["gap_floor"]["applied"], true);
    let g = v["gap_floor"]["smallest_gap"].as_f64().unwrap();
    assert!(g < 1e-6, "{g}");
}

#[test]
fn a_plot_path_that_is_a_directory_is_refused_by_name_and_leaves_no_temporary() {
    let d = tmpdir("plot");
    let scene = write(&d, "s.toml", &small_run("", RUN));
    let out = d.join("o");
    std::fs::create_dir_all(out.join("snapshot.png")).unwrap();
    let o = bin().arg("run").arg(&scene).arg("--out").arg(&out).output().unwrap();
    refused(&o, &["snapshot.png", "directory"]);
    let left: Vec<_> = std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert!(left.iter().all(|n| !n.to_string_lossy().contains(".tmp")), "{left:?}");
    assert!(!out.join("summary.json").exists(), "an unfinished run has no summary");
}

#[test]
fn the_readme_example_says_where_its_output_went_and_keeps_it_out_of_the_repository() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let cmd = "solve configs/periodic_mixed_flow.toml --output target/out.json";
    assert!(readme.contains(cmd), "README's example changed: update this test");
    assert!(readme.contains("rust-version") && readme.contains("target/release/monolayer-sd"));
    let d = tmpdir("readme");
    let out = d.join("out.json");
    let o = bin()
        .current_dir(&root)
        .args(["solve", "configs/periodic_mixed_flow.toml", "--output"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(stderr(&o).contains(&format!("wrote {}", out.display())), "{}", stderr(&o));
    let o = bin().args(["run", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&o.stdout);
    for f in ["timeseries.csv", "trajectory.xyz", "summary.json", "snapshot.png", "checkpoint.json"] {
        assert!(help.contains(f), "run --help lacks {f}");
    }
}

#[test]
fn a_cell_too_elongated_for_the_mesh_is_refused_by_name() {
    // 400 000 spheres in 70 000 a × 20 a (c ≈ 0.9) at tol 1e-4: mesh points within MAX_MESH_POINTS, but
    // beyond the mode table's i16 indices along the long side — refused before anything is built,
    // while a square cell of the same area passes
    use monolayer_sd::farfield::fast::FastParameters;
    use monolayer_sd::lattice::Lattice;
    use monolayer_sd::solver::fast::MeshCost;
    let params = FastParameters::from_tolerance(1e-4);
    let long = Lattice::new([7e4, 0.0], [0.0, 20.0]).unwrap();
    let cost = MeshCost::estimate(&long, 400_000, &params);
    assert!(cost.mesh[0].max(cost.mesh[1]) > 65_533, "{:?}", cost.mesh);
    assert!(cost.mesh_points <= monolayer_sd::solver::fast::MAX_MESH_POINTS, "{:?}", cost.mesh);
    let e = cost.check().unwrap_err().to_string();
    assert!(e.contains("domain") && e.contains("elongated"), "{e}");
    let square = Lattice::square((7e4f64 * 20.0).sqrt()).unwrap();
    MeshCost::estimate(&square, 400_000, &params).check().unwrap();
}

// ---- ownership of output directories, content fingerprints, bounded costs

/// A dense run of 6 spheres to strain 0.6 (12 outputs, a checkpoint every 2): seconds long, so
/// a second process can meet it.
fn long_run() -> String {
    small_run("", "strain = 0.6\noutput_every = 0.05\ncheckpoint_every = 2")
}

fn lines(p: &Path) -> usize {
    std::fs::read_to_string(p).map(|t| t.lines().count()).unwrap_or(0)
}

fn spawn_run(scene: &Path, out: &Path, extra: &[&str]) -> std::process::Child {
    bin()
        .arg("run")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .args(["--threads", "1"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn wait_for_samples(p: &Path, n: usize, child: &mut std::process::Child) {
    let t0 = Instant::now();
    while lines(p) < n {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before writing {n} lines");
        assert!(t0.elapsed() < Duration::from_secs(120), "the run wrote no samples");
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn a_second_run_into_a_directory_in_use_is_refused_naming_the_holder_and_the_first_stays_whole() {
    let d = tmpdir("two-runs");
    let scene = write(&d, "s.toml", &long_run());
    let reference = d.join("alone");
    run_ok(&scene, &reference, &["--threads", "1"]);
    let out = d.join("shared");
    let mut first = spawn_run(&scene, &out, &[]);
    wait_for_samples(&out.join("timeseries.csv"), 3, &mut first);
    for extra in [&[][..], &["--resume"], &["--overwrite"]] {
        let o = bin().arg("run").arg(&scene).arg("--out").arg(&out).args(extra).output().unwrap();
        let e = refused(&o, &["is in use", &format!("pid {}", first.id()), "run.lock", "nothing was written"]);
        assert!(!e.contains("started"), "{e}");
    }
    let o = first.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    // the first run's files are those of the run alone, and its checkpoint vouches for them
    for f in ["timeseries.csv", "trajectory.xyz", "microstructure.samples"] {
        assert_eq!(std::fs::read(out.join(f)).unwrap(), std::fs::read(reference.join(f)).unwrap(), "{f}");
    }
    run_ok(&scene, &out, &["--resume", "--threads", "1"]);
    assert_eq!(
        std::fs::read(out.join("timeseries.csv")).unwrap(),
        std::fs::read(reference.join("timeseries.csv")).unwrap()
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_finished_or_interrupted_run_is_never_started_over_without_overwrite() {
    let d = tmpdir("overwrite");
    let scene = write(&d, "s.toml", &small_run("", RUN));
    let other = write(&d, "o.toml", &small_run("", RUN).replace("seed = 3", "seed = 4"));
    let out = d.join("o");
    run_ok(&scene, &out, &[]);
    let before = std::fs::read(out.join("summary.json")).unwrap();
    let o = bin().arg("run").arg(&other).arg("--out").arg(&out).output().unwrap();
    refused(&o, &["holds a run", "--resume", "--overwrite", "nothing was written"]);
    assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), before, "the finished run was touched");
    // the same with only a checkpoint (an interrupted run)
    std::fs::remove_file(out.join("summary.json")).unwrap();
    let o = bin().arg("run").arg(&other).arg("--out").arg(&out).output().unwrap();
    refused(&o, &["holds a run (checkpoint.json)"]);
    run_ok(&other, &out, &["--overwrite"]);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(s["provenance"]["scene_file"].as_str().unwrap().ends_with("o.toml"));
    let o = bin().arg("run").arg(&scene).arg("--out").arg(&out).args(["--resume", "--overwrite"]).output().unwrap();
    refused(&o, &["cannot be used with"]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn sigkill_at_varied_moments_then_resume_reproduces_the_run_with_the_lock_in_place() {
    let d = tmpdir("sigkill");
    let scene = write(&d, "s.toml", &long_run());
    let reference = d.join("alone");
    run_ok(&scene, &reference, &["--threads", "1"]);
    let ts = std::fs::read(reference.join("timeseries.csv")).unwrap();
    let total = String::from_utf8_lossy(&ts).lines().count();
    // kill after 2, 5 and 9 samples of a fresh start, then after 2 more samples of each resume
    for at in [3, 6, 10] {
        let out = d.join(format!("killed-{at}"));
        let mut child = spawn_run(&scene, &out, &[]);
        wait_for_samples(&out.join("timeseries.csv"), at, &mut child);
        child.kill().unwrap();
        child.wait().unwrap();
        let mut kills = 1;
        loop {
            // the lock died with the process: the resume (or a fresh start when no checkpoint
            // was written yet) is never refused as "in use"
            let resume = out.join("checkpoint.json").is_file();
            let extra: &[&str] = if resume { &["--resume"] } else { &[] };
            let mut child = spawn_run(&scene, &out, extra);
            let done = lines(&out.join("timeseries.csv"));
            let t0 = Instant::now();
            while child.try_wait().unwrap().is_none() && lines(&out.join("timeseries.csv")) < done + 2 {
                assert!(t0.elapsed() < Duration::from_secs(120));
                std::thread::sleep(Duration::from_millis(5));
            }
            if kills < 3 && child.try_wait().unwrap().is_none() {
                child.kill().unwrap();
                child.wait().unwrap();
                kills += 1;
                continue;
            }
            let o = child.wait_with_output().unwrap();
            assert!(o.status.success(), "after {kills} kills: {}", stderr(&o));
            break;
        }
        for f in ["timeseries.csv", "trajectory.xyz", "microstructure.samples"] {
            assert_eq!(
                std::fs::read(out.join(f)).unwrap(),
                std::fs::read(reference.join(f)).unwrap(),
                "{f} after kills at {at}"
            );
        }
        assert_eq!(lines(&out.join("timeseries.csv")), total);
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn an_edited_positions_file_is_another_scene_to_a_resume() {
    let d = tmpdir("positions-content");
    let pos: Vec<String> =
        (0..6).map(|k| format!("{}, {}", 2.5 * (k % 3) as f64 + 1.2, 4.0 * (k / 3) as f64 + 1.5)).collect();
    std::fs::write(d.join("p.csv"), pos.join("\n")).unwrap();
    let scene = write(
        &d,
        "s.toml",
        "[fluid]\nviscosity = 1.0\n[particles]\nradius = 1.0\nfile = \"p.csv\"\n[domain]\nkind = \"reproducing\"\narea = 60.0\n\
         [flow]\nfour_roll = { lambda = 0.0, rate = 1.0 }\n[run]\nstrain = 0.1\noutput_every = 0.05\n",
    );
    let out = d.join("o");
    run_ok(&scene, &out, &[]);
    run_ok(&scene, &out, &["--resume"]);
    std::fs::write(d.join("p.csv"), pos.join("\n").replacen("1.2, 1.5", "1.25, 1.5", 1)).unwrap();
    let o = bin().arg("run").arg(&scene).arg("--out").arg(&out).arg("--resume").output().unwrap();
    refused(&o, &["scene"]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn input_files_are_read_with_a_limit_devices_refused_and_a_byte_order_mark_dropped() {
    let (o, t) = solve(Path::new("/dev/zero"));
    refused(&o, &["/dev/zero", "is a device"]);
    assert!(t < Duration::from_secs(20));
    let d = tmpdir("input-files");
    let big = d.join("big.toml");
    let f = std::fs::File::create(&big).unwrap();
    f.set_len(monolayer_sd::scene::MAX_INPUT_BYTES + 1).unwrap();
    refused(&solve(&big).0, &["larger than 256 MiB"]);
    // a BOM before the first centre: all 16 spheres are read (the first is not a header)
    let pos: Vec<String> =
        (0..16).map(|k| format!("{}, {}", 2.0 + 4.0 * (k % 4) as f64, 2.0 + 4.0 * (k / 4) as f64)).collect();
    std::fs::write(d.join("p.csv"), format!("\u{feff}{}\n", pos.join("\n"))).unwrap();
    let scene = periodic16("").replace(&format!("positions = [{}]", periodic16_positions()), "file = \"p.csv\"");
    let p = write(&d, "s.toml", &scene);
    let o = solve(&p).0;
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["particles"].as_array().unwrap().len(), 16);
    // a first line that is neither a header of names nor two numbers is an error, not a header
    std::fs::write(d.join("p.csv"), format!("2.0; 2.0\n{}\n", pos[1..].join("\n"))).unwrap();
    refused(&solve(&p).0, &["particles.file", "line 1"]);
    let _ = std::fs::remove_dir_all(&d);
}

fn periodic16_positions() -> String {
    let pos: Vec<String> =
        (0..16).map(|k| format!("[{}, {}]", 2.0 + 4.0 * (k % 4) as f64, 2.0 + 4.0 * (k / 4) as f64)).collect();
    pos.join(", ")
}

#[test]
fn one_or_two_random_spheres_solve_fast_without_a_panic() {
    let d = tmpdir("tiny-fast");
    for n in [1, 2] {
        let p = write(&d, "s.toml", &small_run("method = \"fast\"", RUN).replace("n = 6", &format!("n = {n}")));
        let (o, _) = solve(&p);
        assert!(o.status.success(), "n = {n}: {}", stderr(&o));
        let o = bin()
            .arg("sweep")
            .arg("--dry-run")
            .arg("--no-estimate")
            .arg(write(&d, "w.toml", "base = \"s.toml\"\n[axes]\n\"particles.random.seed\" = [1, 2]\n"))
            .output()
            .unwrap();
        assert!(o.status.success(), "n = {n}: {}", stderr(&o));
    }
    for args in
        [&["--sizes", "1,2", "--dense-max", "2"][..], &["--sizes", "--accuracy", "1"], &["--sizes", "--hard", "2"]]
    {
        let o = bin().arg("bench").args(args).output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn thread_counts_and_bench_sizes_are_bounded_before_any_work() {
    let d = tmpdir("threads");
    let p = write(&d, "s.toml", &small_run("", RUN));
    let cores = std::thread::available_parallelism().unwrap().get();
    let too_many = (4 * cores + 1).to_string();
    let o = bin().arg("run").arg(&p).arg("--out").arg(d.join("o")).args(["--threads", &too_many]).output().unwrap();
    refused(&o, &["--threads", "more than 4 per core"]);
    for (k, v) in [("RAYON_NUM_THREADS", "abc"), ("RAYON_NUM_THREADS", "100000"), ("SLURM_CPUS_PER_TASK", "-3")] {
        let o = bin()
            .arg("run")
            .arg(&p)
            .arg("--out")
            .arg(d.join("o"))
            .env_remove("RAYON_NUM_THREADS")
            .env(k, v)
            .output()
            .unwrap();
        refused(&o, &[k]);
    }
    assert!(!d.join("o").join("timeseries.csv").exists(), "nothing runs before the threads are settled");
    for (args, needle) in [
        (&["--sizes", "1000000000"][..], "--sizes: 1000000000 must lie in [1, 1000000]"),
        (&["--sizes", "0"], "must lie in [1,"),
        (&["--sizes", "--accuracy", "100000000"], "--accuracy 100000000 must lie in [1, 2000]"),
        (&["--sizes", "--hard", "1000000000"], "--hard"),
        (&["--sizes", "--tolerance", "1e-300"], "--tolerance"),
    ] {
        let (o, t) = timed(bin().arg("bench").args(args));
        refused(&o, &[needle]);
        assert!(t < Duration::from_secs(20), "{args:?}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn rates_at_both_ends_of_the_range_give_the_rate_one_cell_and_beyond_are_refused() {
    let cell = |rate: &str| {
        let o = bin().args(["lattice", "--lambda", "0.5", "--rate", rate]).output().unwrap();
        assert!(o.status.success(), "{rate}: {}", stderr(&o));
        let t = String::from_utf8_lossy(&o.stdout).into_owned();
        // the basis lines: the cell is a function of λ alone; the period scales as 1/rate
        t.lines()
            .filter(|l| l.contains("b1") || l.contains("b2") || l.contains("τ·G"))
            .map(|l| l.split("(G =").next().unwrap_or(l).to_string())
            .collect::<Vec<_>>()
    };
    let one = cell("1");
    assert!(!one.is_empty());
    assert_eq!(cell("1e100"), one);
    assert_eq!(cell("1e-100"), one);
    for rate in ["1e160", "1e-200", "1e300"] {
        let o = bin().args(["lattice", "--lambda", "0.5", "--rate", rate]).output().unwrap();
        refused(&o, &["outside [1e-100, 1e100]"]);
    }
    let d = tmpdir("rates");
    let p = write(&d, "s.toml", &periodic16("").replace("rate = 1.0", "rate = 1e160"));
    refused(&solve(&p).0, &["flow.", "1e160", "outside [1e-100, 1e100]"]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_stop_request_is_honoured_within_one_step_and_the_resume_is_bit_for_bit() {
    use monolayer_sd::dynamics::Simulation;
    use monolayer_sd::run::{digest, Outcome, Run};
    use monolayer_sd::scene::Scene;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let d = tmpdir("stop-within-a-step");
    // two output intervals of at least 10 steps each (max_step 0.05); no regular checkpoint
    let text = small_run("", "strain = 1.0\noutput_every = 0.5\ncheckpoint_every = 100");
    // runs into `out`; `stop_at = Some(k)`: a stop is requested while output k is recorded,
    // i.e. during the first step of interval k
    let go = |out: &Path, stop_at: Option<u64>, resume: bool| {
        let sc = Scene::from_toml_str(&text, &d).unwrap();
        let solver = sc.hydrodynamics.build();
        let settings = sc.run.unwrap();
        let cell = sc.run_cell().unwrap();
        let sim = Simulation::new(solver.as_ref(), sc.suspension, cell, settings.step).unwrap();
        let mut run = Run::from_simulation(sim, settings);
        std::fs::create_dir_all(out).unwrap();
        run.add_standard_outputs(out, &digest(&text));
        let flag = Arc::new(AtomicBool::new(false));
        run.stop_when(flag.clone());
        if let Some(k) = stop_at {
            let mut seen = 0;
            run.observe(Box::new(move |_, _| {
                if seen == k {
                    flag.store(true, Ordering::SeqCst);
                }
                seen += 1;
                true
            }));
        }
        if resume {
            run.resume().unwrap();
        } else {
            run.start().unwrap();
        }
        let outcome = run.run().unwrap();
        let s = &run.simulation().state;
        (outcome, s.steps, s.time)
    };
    let reference = d.join("alone");
    let (outcome, steps, _) = go(&reference, None, false);
    assert!(matches!(outcome, Outcome::Finished { .. }), "{outcome:?}");
    assert!(steps >= 20, "{steps} steps");
    let files = ["timeseries.csv", "trajectory.xyz", "microstructure.samples"];
    for k in [0u64, 1] {
        let out = d.join(format!("stopped-{k}"));
        let (outcome, steps_then, time) = go(&out, Some(k), false);
        // stopped after the step under way, not at the end of the interval: the checkpoint is
        // that of output k, where the interval began
        let Outcome::Interrupted { outputs_done, strain, .. } = outcome else { panic!("{outcome:?}") };
        assert_eq!((outputs_done, strain), (k, 0.5 * k as f64));
        assert!(time < 0.5 * (k + 1) as f64 - 1e-9, "the interval was not finished: t = {time}");
        if k == 0 {
            assert_eq!(steps_then, 1, "one step, then the stop");
        }
        let ck: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("checkpoint.json")).unwrap()).unwrap();
        assert_eq!(ck["outputs_done"], k);
        assert!(!out.join("summary.json").exists());
        let (outcome, _, _) = go(&out, None, true);
        assert!(matches!(outcome, Outcome::Finished { .. }), "{outcome:?}");
        for f in files {
            assert_eq!(
                std::fs::read(out.join(f)).unwrap(),
                std::fs::read(reference.join(f)).unwrap(),
                "{f}, stop at {k}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn settings_that_would_be_ignored_or_never_finish_are_refused_by_name() {
    let d = tmpdir("silent");
    let contact = |c: &str| small_run("lubrication = true", RUN) + "[contact]\n" + c + "\n";
    let cases: Vec<(String, &[&str])> = vec![
        // 2·10¹³ steps at max_step 0.05
        (small_run("", "strain = 1e12\noutput_every = 1e7"), &["run.strain", "steps", "cannot finish"]),
        (small_run("", "strain = 0.2\ntolerance = 1e-300"), &["run.tolerance", "below 1e-12"]),
        (small_run("method = \"dense\"\ntolerance = 1e-3", RUN), &["hydrodynamics.tolerance", "dense"]),
        (contact("model = \"hard\"\nroughness = 1e-12"), &["contact.roughness", "gap floor"]),
        (
            contact("model = \"asperity\"\nroughness = 0.01\nforce_factor = 1e-300"),
            &["contact.force_factor", "gap floor"],
        ),
    ];
    for (scene, needles) in &cases {
        let p = write(&d, "s.toml", scene);
        let (o, t) = solve(&p);
        refused(&o, needles);
        assert!(t < Duration::from_secs(20));
    }
    // the studied asperities pass the softness check
    let p = write(&d, "s.toml", &contact("model = \"asperity\"\nroughness = 0.0034\nforce_factor = 1e-4"));
    assert!(solve(&p).0.status.success());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_huge_dilute_cell_is_refused_by_its_cost_before_anything_is_allocated() {
    // 16 spheres in a 10⁸ a × 10⁸ a cell: ξ follows the cell (4/√A), r_c ≈ 7.5·10⁷ a and the
    // real-space tables on [2, r_c] would take ≈ 1.4 TB
    let d = tmpdir("huge-cell");
    let p = write(
        &d,
        "s.toml",
        &periodic16("method = \"fast\"").replace("[[16.0, 0.0], [0.0, 16.0]]", "[[1e8, 0.0], [0.0, 1e8]]"),
    );
    let (o, t) = solve(&p);
    refused(&o, &["hydrodynamics.domain", "too large for its spheres", "GB", "method = \"dense\""]);
    assert!(t < Duration::from_secs(5), "{t:?}");
    // the estimate covers the tables: measured peak RSS of a solve of this cell at side 10⁵ a
    // (r_c ≈ 7.5·10⁴ a) 1.32 GB, estimated 1.17 GB
    use monolayer_sd::farfield::fast::FastParameters;
    use monolayer_sd::lattice::Lattice;
    use monolayer_sd::solver::fast::{MeshCost, FAR_FIELD_SHARE};
    let params = FastParameters::from_tolerance(FAR_FIELD_SHARE * 1e-4);
    let cost = MeshCost::estimate(&Lattice::square(1e5).unwrap(), 16, &params);
    assert!((1.0e9..1.5e9).contains(&cost.bytes), "{:.3e} bytes", cost.bytes);
    cost.check().unwrap();
    let _ = std::fs::remove_dir_all(&d);
}
