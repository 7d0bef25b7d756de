//! `monolayer-sd sweep` expansion and validation: bad sweep files are refused naming the axis or
//! point before any work and nothing is overwritten, counts and Slurm values are bounded, a
//! sweep's hash covers its positions file, and the project's study files validate with their
//! point counts.

mod common;

use common::root;
use common::sweep::{bin, dir, text, SWEEP};
use std::path::Path;
use std::time::{Duration, Instant};

/// Runs `sweep --dry-run` on a sweep text next to a base scene; returns (success, output).
fn dry(d: &Path, sweep: &str) -> (bool, String) {
    let f = d.join("s.toml");
    std::fs::write(&f, sweep).unwrap();
    let o = bin().arg("sweep").arg(&f).args(["--dry-run", "--no-estimate"]).output().unwrap();
    (o.status.success(), text(&o))
}

#[test]
fn bad_sweeps_are_refused_naming_the_axis_or_point_and_nothing_is_overwritten() {
    let d = dir("bad");
    std::fs::write(
        d.join("base.toml"),
        SWEEP[SWEEP.find("[scene.fluid]").unwrap()..SWEEP.find("[axes]").unwrap()].replace("[scene.", "["),
    )
    .unwrap();
    let with = |axes: &str| format!("base = \"base.toml\"\n[axes]\n{axes}\n");
    let (ok, out) = dry(&d, &with("\"flow.four_roll.lambda\" = [1, 0.5]"));
    assert!(ok && out.contains("2 points, every scene valid"), "{out}");
    // the estimate runs a probe of the first and of the last point from their start
    let o = bin().arg("sweep").arg(d.join("s.toml")).arg("--dry-run").output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("estimate: probe runs from the start")
            && text(&o).contains("p000 (N = 9, to strain")
            && text(&o).contains("p001 (N = 9, to strain")
            && text(&o).contains(" core-seconds")
            && !text(&o).contains("hard contact"),
        "{}",
        text(&o)
    );
    // a few CPU-seconds read as such, not as "0.00 core-hours"; the estimate's caveat about
    // the growing cost of hard contact only for a sweep with hard contact
    let base = std::fs::read_to_string(d.join("base.toml")).unwrap();
    std::fs::write(d.join("base.toml"), format!("{base}[contact]\nmodel = \"hard\"\nroughness = 0.01\n")).unwrap();
    std::fs::write(d.join("s.toml"), with("\"flow.four_roll.lambda\" = [1, 0.5]")).unwrap();
    let o = bin().arg("sweep").arg(d.join("s.toml")).arg("--dry-run").output().unwrap();
    assert!(
        o.status.success() && text(&o).contains(" core-seconds — measured at the start of a run: with hard contact"),
        "{}",
        text(&o)
    );
    std::fs::write(d.join("base.toml"), base).unwrap();
    let cases: [(&str, &[&str]); 8] = [
        // an unknown key in an existing table: the scene's deny_unknown_fields names it
        ("\"run.max_stpe\" = [0.1]", &["point p000 (run.max_stpe = 0.1)", "unknown field `max_stpe`"]),
        // a table the base scene does not have is never created
        ("\"contact.roughness\" = [0.01]", &["axis `contact.roughness`", "no table `contact`"]),
        ("\"particles.random.seed\" = [\"a\", \"b\"]", &["particles.random.seed", "is a string but the base scene's"]),
        ("\"particles.random.seed\" = [1, \"b\"]", &["axes.particles.random.seed", "mixes types"]),
        ("\"particles.random.seed\" = [1.5]", &["point p000", "particles.random.seed"]),
        ("\"particles.random.seed\" = []", &["axes.particles.random.seed", "is empty"]),
        ("\"flow.four_roll.lambda\" = [1, 2]", &["point p001 (flow.four_roll.lambda = 2)"]),
        ("\"run.strain\" = 0.5", &["axes.run.strain", "must be an array"]),
    ];
    for (axes, needles) in cases {
        let (ok, out) = dry(&d, &with(axes));
        assert!(!ok, "{axes} was accepted: {out}");
        for n in needles {
            assert!(out.contains(n), "{axes}: `{n}` not in\n{out}");
        }
    }
    let (ok, out) = dry(&d, "base = \"base.toml\"\n");
    assert!(!ok && out.contains("nothing to vary"), "{out}");
    // one bad point: nothing is written
    let f = d.join("s.toml");
    std::fs::write(&f, with("\"flow.four_roll.lambda\" = [1, 2]")).unwrap();
    let o = bin().arg("sweep").arg(&f).arg("--out").arg(d.join("never")).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(!d.join("never").exists(), "a directory was made for a sweep with a bad point");
    // a directory holding another sweep is refused and left as it was
    std::fs::write(&f, with("\"flow.four_roll.lambda\" = [1, 0.5]")).unwrap();
    let out_dir = d.join("out");
    let o = bin().arg("sweep").arg(&f).arg("--out").arg(&out_dir).args(["--emit", "row"]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let manifest = std::fs::read(out_dir.join("manifest.json")).unwrap();
    std::fs::write(&f, with("\"flow.four_roll.lambda\" = [1, 0]")).unwrap();
    let o = bin().arg("sweep").arg(&f).arg("--out").arg(&out_dir).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("holds another sweep"), "{}", text(&o));
    assert_eq!(std::fs::read(out_dir.join("manifest.json")).unwrap(), manifest);
    assert!(std::fs::read_to_string(out_dir.join("points/p001/scene.toml")).unwrap().contains("lambda = 0.5"));
    // a non-empty directory that is not a sweep is refused
    let o = bin().arg("sweep").arg(&f).arg("--out").arg(&d).output().unwrap();
    assert!(text(&o).contains("holds no sweep"), "{}", text(&o));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_project_s_study_files_validate_with_their_point_counts() {
    let files = [
        ("smooth_beta_c.toml", 14 * 7 * 3),
        ("rough_beta_c.toml", 4 * 6 * 2 * 2 * 2),
        ("rough_beta_pilot.toml", 4),
        ("calibrate_smooth_pilot.toml", 3),
        ("calibrate_rough_pilot.toml", 3),
        ("calibrate_dense_pilot.toml", 3),
        ("transient_beta_pilot.toml", 3 * 6),
        ("crystal_beta_pilot.toml", 4 * 3),
        ("crystal_long_pilot.toml", 2 * 3),
        ("size_pilot.toml", 2 * 3),
        ("smooth_cost_pilot.toml", 2 * 3),
        ("large_n.toml", 3 * 2 * 3 * 2),
    ];
    // every sweep file of configs/studies is checked here
    let mut listed: Vec<String> = std::fs::read_dir(root().join("configs/studies"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    listed.sort();
    let mut named: Vec<String> = files.iter().map(|(f, _)| f.to_string()).collect();
    named.sort();
    assert_eq!(listed, named, "configs/studies holds a sweep file this test does not check");
    for (file, points) in files {
        let o = bin()
            .arg("sweep")
            .arg(root().join("configs/studies").join(file))
            .args(["--dry-run", "--no-estimate"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{file}: {}", text(&o));
        assert!(text(&o).contains(&format!("{points} points, every scene valid")), "{file}: {}", text(&o));
    }
}

#[test]
fn sweep_counts_repeats_and_slurm_values_are_checked_before_any_work() {
    let d = dir("bounds");
    std::fs::write(
        d.join("base.toml"),
        SWEEP[SWEEP.find("[scene.fluid]").unwrap()..SWEEP.find("[axes]").unwrap()].replace("[scene.", "["),
    )
    .unwrap();
    // 64 axes of 2 values wrap a 64-bit count to 0
    let wrap: String = (0..64).map(|i| format!("\"run.k{i}\" = [1, 2]\n")).collect();
    // 3·10⁶ values: the limit comes before the duplicate check
    let long = format!(
        "\"particles.random.seed\" = [{}]\n",
        (0..3_000_000).map(|i| i.to_string()).collect::<Vec<_>>().join(",")
    );
    let with = |top: &str, axes: &str| format!("base = \"base.toml\"\n{top}\n[axes]\n{axes}\n");
    let seeds = "\"particles.random.seed\" = [1, 2]";
    let cases: Vec<(String, &[&str])> = vec![
        (with("", &wrap), &["axes", "more than 1000000 points"]),
        (with("", &long), &["axes", "more than 1000000 points"]),
        (with("", "\"particles.random.seed\" = [1, 2, 1]"), &["lists the value 1 twice"]),
        (
            "base = \"base.toml\"\n[[points]]\n\"flow.four_roll.lambda\" = 1\n[[points]]\n\"flow.four_roll.lambda\" = 1\n"
                .to_string(),
            &["points[1]", "repeats points[0]"],
        ),
        (with("name = \"a\\nrm -rf ~\"", seeds), &["name", "not a sweep name"]),
        (with("[slurm]\npartition = \"x\\nrm -rf ~\"", seeds), &["slurm.partition"]),
        (with("[slurm]\nextra = [\"--mem=1G\\nrm -rf ~\"]", seeds), &["slurm.extra[0]"]),
        (with("[slurm]\nextra = [\"mem=1G\"]", seeds), &["slurm.extra[0]", "not an sbatch option"]),
        (with("[slurm]\ntime = \"99:99:99\"", seeds), &["slurm.time", "minutes must be below 60"]),
        (with("[slurm]\ntime = \"0\"", seeds), &["slurm.time", "zero"]),
        (with("[slurm]\nmax_running = 0", seeds), &["slurm.max_running", "at least 1"]),
        (with("[slurm]\ncpus_per_task = 0", seeds), &["slurm.cpus_per_task", "at least 1"]),
        (with("[slurm]\ntime = \"0:10:00\"\nsignal_lead_seconds = 600", seeds), &["slurm.signal_lead_seconds"]),
        // a periodic cell that does not move with the flow fails now, not when the point runs
        (with("", "\"domain.kind\" = [\"periodic\"]"), &["point p000", "domain"]),
    ];
    for (sweep_text, needles) in &cases {
        let f = d.join("s.toml");
        std::fs::write(&f, sweep_text).unwrap();
        let t0 = Instant::now();
        let o = bin().arg("sweep").arg(&f).args(["--dry-run", "--no-estimate"]).output().unwrap();
        let shown = &sweep_text[..sweep_text.len().min(120)];
        assert_eq!(o.status.code(), Some(2), "{shown}: {}", text(&o));
        assert!(t0.elapsed() < Duration::from_secs(60), "{shown}");
        for n in *needles {
            assert!(text(&o).contains(n), "{shown}: `{n}` not in {}", text(&o));
        }
    }
    // --time on the command line gets the same check; nothing is written for it
    let f = d.join("s.toml");
    std::fs::write(&f, with("", seeds)).unwrap();
    let o = bin()
        .arg("sweep")
        .arg(&f)
        .arg("--out")
        .arg(d.join("o"))
        .args(["--emit", "slurm", "--time", "1-25"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("hours must be below 24"), "{}", text(&o));
    assert!(!d.join("o/sweep.slurm").exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_sweep_s_hash_covers_the_contents_of_its_positions_file() {
    let d = dir("positions-hash");
    let pos: Vec<String> =
        (0..6).map(|k| format!("{}, {}", 2.5 * (k % 3) as f64 + 1.2, 4.0 * (k / 3) as f64 + 1.5)).collect();
    std::fs::write(d.join("p.csv"), pos.join("\n")).unwrap();
    std::fs::write(
        d.join("base.toml"),
        "[fluid]\nviscosity = 1.0\n[particles]\nradius = 1.0\nfile = \"p.csv\"\n[domain]\nkind = \"reproducing\"\narea = 60.0\n\
         [flow]\nfour_roll = { lambda = 0.0, rate = 1.0 }\n[run]\nstrain = 0.1\noutput_every = 0.05\n",
    )
    .unwrap();
    let f = d.join("s.toml");
    std::fs::write(&f, "base = \"base.toml\"\n[axes]\n\"flow.four_roll.lambda\" = [0, 0.5]\n").unwrap();
    let out = d.join("out");
    let o = bin().arg("sweep").arg(&f).arg("--out").arg(&out).args(["--emit", "row"]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    std::fs::write(d.join("p.csv"), pos.join("\n").replacen("1.2, 1.5", "1.25, 1.5", 1)).unwrap();
    let o = bin().arg("sweep").arg(&f).arg("--out").arg(&out).args(["--emit", "row"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("holds another sweep"), "{}", text(&o));
    let _ = std::fs::remove_dir_all(&d);
}

/// The studies kept in the repository (docs/studies.md "Studies kept in the repository"): each
/// `docs/studies/<study>/sweep.toml` validates with its documented point count, and its `data/`
/// (when committed) is that sweep's directory: `--status` reads it without refusing it.
#[test]
fn the_studies_kept_in_the_repository_validate_with_their_point_counts() {
    let studies = [
        ("rough_asperity", 2 * 3 * 4 * 6),
        ("rough_hard", 2 * 4 * 6),
        ("rough_hard_dp54", 2 * 4 * 6),
        ("smooth", 14 * 7),
        ("smooth_size", 3 * 4),
        ("smooth_crystal", 3 * 3 * 6),
        ("smooth_dilute", 4 * 3),
        ("smooth_dp54", 14 * 7),
        ("smooth_scheme", 2 * 2 * 2 * 2),
        ("smooth_step", 5 * 3),
        ("smooth_corner", 2 * 3 * 2),
        ("smooth_corner_dp54", 2 * 3),
        ("smooth_crystal_n300", 4),
        ("smooth_transient", 4 * 14),
        ("smooth_dilute_long", 4 * 2),
        ("smooth_dilute_tol", 4 * 2),
        ("smooth_crystal_long", 3),
        ("smooth_crystal_dense", 3 * 2 * 6),
        ("smooth_snapshot", 2 * 2),
        ("smooth_crystal_dense_n300", 5),
        ("corner_roughness", 2 * 5),
        ("brownian_shear", 4 * 3),
        ("brownian_shear_long", 2 * 3),
    ];
    let base = root().join("docs/studies");
    let mut listed: Vec<String> = std::fs::read_dir(&base)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("sweep.toml").is_file())
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    listed.sort();
    let mut named: Vec<String> = studies.iter().map(|(s, _)| s.to_string()).collect();
    named.sort();
    assert_eq!(listed, named, "docs/studies holds a study this test does not check");
    for (study, points) in studies {
        let file = base.join(study).join("sweep.toml");
        let o = bin().arg("sweep").arg(&file).args(["--dry-run", "--no-estimate"]).output().unwrap();
        assert!(o.status.success(), "{study}: {}", text(&o));
        assert!(text(&o).contains(&format!("{points} points, every scene valid")), "{study}: {}", text(&o));
        let data = base.join(study).join("data");
        if data.join("manifest.json").is_file() {
            let o = bin().arg("sweep").arg(&file).arg("--out").arg(&data).arg("--status").output().unwrap();
            assert!(o.status.success(), "{study}: {}", text(&o));
            assert!(text(&o).contains(&format!("/{points} points done")), "{study}: {}", text(&o));
        }
    }
}

/// The time-stepping checks kept in the repository (docs/performance.md "Whole runs"): each
/// `docs/scheme_check/*.toml` validates with its point count, and each committed data directory
/// is its sweep's: `--status` reads it without refusing it, every point done.
#[test]
fn the_scheme_checks_kept_in_the_repository_validate_and_their_data_is_theirs() {
    let base = root().join("docs/scheme_check");
    let mut files: Vec<std::path::PathBuf> = std::fs::read_dir(&base)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 20, "{files:?}");
    for file in files {
        let name = file.file_stem().unwrap().to_string_lossy().into_owned();
        let points = if name == "cost_vs_n" { 27 } else { 8 };
        let o = bin().arg("sweep").arg(&file).args(["--dry-run", "--no-estimate"]).output().unwrap();
        assert!(o.status.success(), "{name}: {}", text(&o));
        assert!(text(&o).contains(&format!("{points} points, every scene valid")), "{name}: {}", text(&o));
        let data = base.join("data").join(&name);
        if data.join("manifest.json").is_file() {
            let o = bin().arg("sweep").arg(&file).arg("--out").arg(&data).arg("--status").output().unwrap();
            assert!(o.status.success(), "{name}: {}", text(&o));
            assert!(text(&o).contains(&format!("{points}/{points} points done")), "{name}: {}", text(&o));
        }
    }
}
