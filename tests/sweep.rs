//! `monolayer-sd sweep` and `report` end to end on tiny runs (9 spheres, fast solver, strain
//! 0.15): a 3 λ × 2 c × 2 seed sweep run with `--jobs 2`, cut short and signalled, then
//! restarted, reports byte for byte what an uninterrupted one does; the emitted Slurm array
//! script run by a stand-in `sbatch` does too; the row workflow follows row's documented
//! schema (and, when a `row` binary is found, row itself reads it); SIGTERM stops a run with a
//! checkpoint and exit code 75 and `--resume` reproduces the uninterrupted time series; bad
//! sweep files are refused naming the axis or point; the project's study files validate.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_monolayer-sd"));
    c.env_remove("RAYON_NUM_THREADS").env_remove("SLURM_CPUS_PER_TASK").env_remove("CI");
    c
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("monolayer-sd-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// A sweep file of 9 lubricated spheres at c = 0.3 in a four-roll flow (λ = 0.5), solved by the
/// fast method: `head` before the scene (name, discard), `run` the `[scene.run]` keys past
/// `strain` (which is `strain`), `axes` the `[axes]` table.
fn sweep_text(head: &str, strain: f64, run: &str, axes: &str) -> String {
    format!(
        r#"{head}
[scene.fluid]
viscosity = 1.0
[scene.particles]
radius = 1.0
random = {{ n = 9, area_fraction = 0.3, seed = 1 }}
[scene.domain]
kind = "reproducing"
[scene.flow]
four_roll = {{ lambda = 0.5, rate = 1.0 }}
[scene.hydrodynamics]
lubrication = true
method = "fast"
[scene.run]
strain = {strain}
output_every = 0.05
checkpoint_every = 1
{run}[axes]
{axes}"#
    )
}

/// The tiny sweep: 3 λ × 2 c × 2 seeds = 12 runs of 9 spheres to strain 0.15.
static SWEEP: std::sync::LazyLock<String> = std::sync::LazyLock::new(|| {
    sweep_text(
        r#"name = "tiny""#,
        0.15,
        "",
        r#""flow.four_roll.lambda" = [1, 0.5, 0]
particles.random.area_fraction = [0.2, 0.3]
"particles.random.seed" = [1, 2]
"#,
    )
});

fn sweep_file(d: &Path) -> PathBuf {
    let f = d.join("tiny.toml");
    std::fs::write(&f, SWEEP.as_str()).unwrap();
    f
}

fn sweep(file: &Path, out: &Path, extra: &[&str]) -> Output {
    bin()
        .arg("sweep")
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(["--jobs", "2", "--threads", "2"])
        .args(extra)
        .output()
        .unwrap()
}

fn report(d: &Path) -> ReportFiles {
    let o = bin().arg("report").arg(d).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let mut files: ReportFiles = std::fs::read_dir(d.join("report"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect();
    files.sort();
    files
}

fn summaries(d: &Path) -> usize {
    (0..12).filter(|i| d.join(format!("points/p{i:03}/summary.json")).is_file()).count()
}

/// The uninterrupted sweep and its report, made once for the tests that compare against it.
/// The files of a report: (name, bytes), sorted.
type ReportFiles = Vec<(String, Vec<u8>)>;

fn reference() -> &'static (PathBuf, ReportFiles) {
    static R: OnceLock<(PathBuf, ReportFiles)> = OnceLock::new();
    R.get_or_init(|| {
        let d = dir("reference");
        let out = d.join("out");
        let o = sweep(&sweep_file(&d), &out, &[]);
        assert!(o.status.success(), "{}", text(&o));
        assert!(text(&o).contains("12 ran, 0 already complete, 0 failed"), "{}", text(&o));
        (out.clone(), report(&out))
    })
}

#[test]
fn an_interrupted_and_restarted_sweep_runs_only_what_was_missing_and_reports_the_same() {
    let (ref_dir, ref_report) = reference();
    let names: Vec<&str> = ref_report.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "normal_stress_vs_c.png",
            "order_vs_c.png",
            "report.csv",
            "report.md",
            "viscosity_vs_c.png",
            "viscosity_vs_lambda.png"
        ]
    );
    let csv = String::from_utf8_lossy(&ref_report[2].1).into_owned();
    // 6 groups (3 λ × 2 c), each of 2 finished seeds, averaged across them
    assert_eq!(csv.lines().count(), 7, "{csv}");
    assert!(csv
        .lines()
        .next()
        .unwrap()
        .starts_with("flow.four_roll.lambda,particles.random.area_fraction,seeds,finished,"));
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!((f[2], f[3]), ("2", "2"), "{line}");
        let runs = f[8]; // viscosity_ratio_runs
        assert_eq!(runs, "2", "{line}");
    }
    // the across-seed error agrees with the two points' own numbers
    let point = |name: &str| -> f64 {
        let s: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(ref_dir.join(format!("points/{name}/summary.json"))).unwrap(),
        )
        .unwrap();
        s["terminal"]["viscosity_ratio"]["mean"].as_f64().unwrap()
    };
    let (a, b) = (point("p000"), point("p001"));
    let f: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(f[6], format!("{:.6e}", (a + b) / 2.0));
    assert_eq!(f[7], format!("{:.6e}", (a - b).abs() / 2.0), "s/√2 of two values is |a − b|/2");
    // the runs are too short for MSER-5: every group is flagged, not silently averaged
    let md = String::from_utf8_lossy(&ref_report[3].1).into_owned();
    assert!(md.contains("p000: not steady (too short to judge"), "{md}");

    // the same sweep, cut after 5 points
    let d = dir("restart");
    let file = sweep_file(&d);
    let out = d.join("out");
    let o = sweep(&file, &out, &["--max-points", "5"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("5 ran, 0 already complete, 0 failed, 0 interrupted, 7 not started"), "{}", text(&o));
    let partial = bin().arg("report").arg(&out).output().unwrap();
    assert!(text(&partial).contains("5 of 12 points finished"), "{}", text(&partial));
    assert!(text(&partial).contains("p005: missing (never ran)"), "{}", text(&partial));
    let kept: Vec<Vec<u8>> =
        (0..5).map(|i| std::fs::read(out.join(format!("points/p{i:03}/summary.json"))).unwrap()).collect();

    // restarted, then stopped by SIGTERM once one more point has finished: the running points
    // checkpoint and the sweep exits 75
    let child = bin()
        .arg("sweep")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args(["--jobs", "2", "--threads", "2"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while summaries(&out) < 6 {
        assert!(t0.elapsed() < Duration::from_secs(120), "no point finished");
        std::thread::sleep(Duration::from_millis(10));
    }
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(75), "{}", text(&o));
    let done = summaries(&out);
    assert!(done < 12, "the signal came too late to stop anything");

    // and restarted again: only the missing points run, the interrupted ones resume
    let o = sweep(&file, &out, &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains(&format!("{} ran, {done} already complete, 0 failed", 12 - done)), "{}", text(&o));
    for (i, k) in kept.iter().enumerate() {
        assert_eq!(
            &std::fs::read(out.join(format!("points/p{i:03}/summary.json"))).unwrap(),
            k,
            "p{i:03} was run again"
        );
    }
    assert_eq!(&report(&out), ref_report, "the report differs from the uninterrupted sweep's");
    assert!(
        String::from_utf8_lossy(&ref_report[2].1).contains("psi6"),
        "every run writes microstructure.json: a ψ6 column"
    );
    // ψ6 is picked up from each point's microstructure.json (here two overwritten by hand)
    for (name, psi) in [("p000", 0.25), ("p001", 0.75)] {
        let m = format!(
            r#"{{"psi6_mean": {psi}, "psi6_stderr": 0.01, "contact_number_distribution": [1.0], "window": {{}}}}"#
        );
        std::fs::write(out.join(format!("points/{name}/microstructure.json")), m).unwrap();
    }
    let with_psi = report(&out);
    let csv = String::from_utf8_lossy(&with_psi.iter().find(|(n, _)| n == "report.csv").unwrap().1).into_owned();
    let col = csv.lines().next().unwrap().split(',').position(|h| h == "psi6").expect("a psi6 column");
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!((rows[0][col], rows[0][col + 1], rows[0][col + 2]), ("5.000000e-1", "2.500000e-1", "2"));
    assert!(
        !rows[1][col].is_empty() && rows[1][col + 2] == "2",
        "the next group keeps its runs' own ψ6: {:?}",
        rows[1]
    );
    // the manifest records every command line
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    let inv = m["invocations"].as_array().unwrap();
    assert_eq!(inv.len(), 3);
    assert!(inv[0]["command_line"].as_array().unwrap().iter().any(|a| a == "--max-points"));
    // provenance in every summary
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("points/p007/summary.json")).unwrap()).unwrap();
    let p = &s["provenance"];
    assert_eq!(p["version"], env!("CARGO_PKG_VERSION"));
    assert!(p["git_commit"].as_str().is_some_and(|c| c == "unknown" || c.len() == 40), "{p}");
    assert_eq!(p["threads"], 1, "--threads 2 over --jobs 2: one thread a point");
    assert_eq!(p["scene"]["flow"]["four_roll"]["lambda"], 0.5);
    let scene = std::fs::read_to_string(out.join("points/p007/scene.toml")).unwrap();
    assert_eq!(p["scene_fnv1a64"], monolayer_sd::run::digest(&scene));
    assert!(p["wall_seconds"].as_f64().unwrap() > 0.0);
    let _ = std::fs::remove_dir_all(&d);
}

/// A stand-in for Slurm's `sbatch`: runs every array task of the script, one after another,
/// with the task's environment.
const SBATCH: &str = r#"#!/bin/bash
script=$1
range=$(sed -n 's/^#SBATCH --array=\([0-9]*-[0-9]*\).*/\1/p' "$script")
cpus=$(sed -n 's/^#SBATCH --cpus-per-task=\([0-9]*\).*/\1/p' "$script")
for i in $(seq "${range%-*}" "${range#*-}"); do
    SLURM_ARRAY_TASK_ID=$i SLURM_ARRAY_JOB_ID=1 SLURM_JOB_ID=1 SLURM_CPUS_PER_TASK=$cpus bash "$script" || exit $?
done
echo "Submitted batch job 1"
"#;

#[test]
fn the_slurm_array_script_run_by_a_stand_in_sbatch_reports_what_jobs_does() {
    use std::os::unix::fs::PermissionsExt;
    let (_, ref_report) = reference();
    let d = dir("slurm");
    let out = d.join("out");
    let o = bin()
        .arg("sweep")
        .arg(sweep_file(&d))
        .arg("--out")
        .arg(&out)
        .args(["--emit", "slurm", "--jobs", "2", "--threads", "1", "--time", "0:10:00"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let script = std::fs::read_to_string(out.join("sweep.slurm")).unwrap();
    for line in ["#SBATCH --array=0-11%2", "#SBATCH --cpus-per-task=1", "#SBATCH --time=0:10:00", "#SBATCH --requeue"] {
        assert!(script.contains(line), "{line} missing:\n{script}");
    }
    assert!(script.contains("#SBATCH --signal=B:USR1@300"), "{script}");
    assert!(script.contains("scontrol requeue"), "{script}");
    assert_eq!(summaries(&out), 0, "--emit runs nothing");
    let bindir = d.join("bin");
    std::fs::create_dir_all(&bindir).unwrap();
    std::fs::write(bindir.join("sbatch"), SBATCH).unwrap();
    std::fs::set_permissions(bindir.join("sbatch"), std::fs::Permissions::from_mode(0o755)).unwrap();
    let path = format!("{}:{}", bindir.display(), std::env::var("PATH").unwrap_or_default());
    let o = Command::new("sbatch")
        .arg(out.join("sweep.slurm"))
        .env("PATH", &path)
        .env_remove("RAYON_NUM_THREADS")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(summaries(&out), 12);
    assert_eq!(&report(&out), ref_report, "the Slurm sweep's report differs from --jobs'");
    // a requeued task of a complete point does nothing
    let o = Command::new("bash").arg(out.join("sweep.slurm")).env("SLURM_ARRAY_TASK_ID", "3").output().unwrap();
    assert!(o.status.success() && text(&o).contains("points/p003: complete"), "{}", text(&o));
    let _ = std::fs::remove_dir_all(&d);
}

/// row's documented `workflow.toml` schema (row 1.x docs: workflow/workspace, workflow/action,
/// action/group, action/resources): the keys each table accepts.
fn check_row_schema(t: &toml::Table) -> Result<(), String> {
    let only = |what: &str, tab: &toml::Table, keys: &[&str]| -> Result<(), String> {
        match tab.keys().find(|k| !keys.contains(&k.as_str())) {
            Some(k) => Err(format!("{what}: `{k}` is not a key row documents")),
            None => Ok(()),
        }
    };
    only("workflow.toml", t, &["workspace", "action", "default"])?;
    let ws = t["workspace"].as_table().ok_or("workspace must be a table")?;
    only("workspace", ws, &["path", "value_file"])?;
    for (k, v) in ws {
        v.as_str().ok_or(format!("workspace.{k} must be a string"))?;
    }
    let actions = t["action"].as_array().ok_or("action must be an array of tables")?;
    for a in actions {
        let a = a.as_table().ok_or("an action must be a table")?;
        only(
            "action",
            a,
            &[
                "name",
                "command",
                "products",
                "previous_actions",
                "launchers",
                "group",
                "resources",
                "submit_options",
                "from",
            ],
        )?;
        a.get("name").and_then(|v| v.as_str()).ok_or("action.name: a string is required")?;
        let cmd = a.get("command").and_then(|v| v.as_str()).ok_or("action.command: a string is required")?;
        if !(cmd.contains("{directory}") || cmd.contains("{directories}")) {
            return Err("action.command must contain {directory} or {directories}".into());
        }
        for p in a.get("products").and_then(|v| v.as_array()).into_iter().flatten() {
            p.as_str().ok_or("action.products: strings")?;
        }
        if let Some(g) = a.get("group") {
            let g = g.as_table().ok_or("action.group must be a table")?;
            only(
                "action.group",
                g,
                &["include", "sort_by", "split_by_sort_key", "reverse_sort", "maximum_size", "submit_whole"],
            )?;
            if let Some(m) = g.get("maximum_size") {
                m.as_integer().filter(|&n| n > 0).ok_or("action.group.maximum_size: a positive integer")?;
            }
        }
        if let Some(r) = a.get("resources") {
            let r = r.as_table().ok_or("action.resources must be a table")?;
            only("action.resources", r, &["processes", "threads_per_process", "gpus_per_process", "walltime"])?;
            for key in ["processes", "walltime"] {
                if let Some(p) = r.get(key) {
                    let p = p.as_table().ok_or(format!("resources.{key} must be a table"))?;
                    only(&format!("resources.{key}"), p, &["per_submission", "per_directory"])?;
                    if p.len() != 1 {
                        return Err(format!("resources.{key}: exactly one of per_submission, per_directory"));
                    }
                }
            }
            if let Some(w) = r.get("walltime").and_then(|w| w.as_table()) {
                let s = w.values().next().and_then(|v| v.as_str()).ok_or("walltime: a string")?;
                let ok =
                    s.split(':').count() == 3 && s.split([':', '-']).all(|p| p.chars().all(|c| c.is_ascii_digit()));
                if !ok {
                    return Err(format!("walltime {s:?} is not [D-]HH:MM:SS"));
                }
            }
            if let Some(n) = r.get("threads_per_process") {
                n.as_integer().filter(|&n| n > 0).ok_or("threads_per_process: a positive integer")?;
            }
        }
    }
    Ok(())
}

/// A `row` binary: `$ROW`, or `row` on the PATH.
fn row_binary() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("ROW") {
        return Some(PathBuf::from(p));
    }
    std::env::split_paths(&std::env::var_os("PATH")?).map(|d| d.join("row")).find(|p| p.is_file())
}

#[test]
fn the_row_workflow_follows_row_s_schema_and_row_reads_it() {
    let (ref_dir, _) = reference();
    // emitting into a finished sweep directory of the same sweep is allowed (the hash agrees)
    let o = bin()
        .arg("sweep")
        .arg(sweep_file(&dir("row")))
        .arg("--out")
        .arg(ref_dir)
        .args(["--emit", "row", "--threads", "2", "--time", "01:30:00"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let t: toml::Table = toml::from_str(&std::fs::read_to_string(ref_dir.join("workflow.toml")).unwrap()).unwrap();
    check_row_schema(&t).unwrap();
    let a = t["action"][0].as_table().unwrap();
    assert_eq!(a["products"].as_array().unwrap()[0].as_str(), Some("summary.json"));
    assert_eq!(a["resources"]["threads_per_process"].as_integer(), Some(2));
    assert_eq!(a["resources"]["walltime"]["per_directory"].as_str(), Some("01:30:00"));
    // the workspace and every directory's value file are there
    let ws = ref_dir.join(t["workspace"]["path"].as_str().unwrap());
    for i in 0..12 {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(ws.join(format!("p{i:03}/params.json"))).unwrap()).unwrap();
        assert_eq!(v["index"], i);
    }
    // the schema check refuses what row would not read
    let mut bad = t.clone();
    bad["action"].as_array_mut().unwrap()[0].as_table_mut().unwrap().insert("product".into(), toml::Value::Integer(1));
    assert!(check_row_schema(&bad).unwrap_err().contains("`product`"));
    // row itself, when installed (`cargo install row`; or ROW=/path/to/row)
    match row_binary() {
        Some(row) => {
            let o = Command::new(&row)
                .args(["show", "status", "--no-progress"])
                .current_dir(ref_dir)
                .env("ROW_COLOR", "never")
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", text(&o));
            let line = text(&o).lines().find(|l| l.starts_with("run")).unwrap_or_default().to_string();
            let counts: Vec<&str> = line.split_whitespace().collect();
            assert_eq!(counts.get(1..3), Some(&["12", "0"][..]), "row sees 12 completed points: {}", text(&o));
        }
        None => eprintln!("row is not installed: only the schema of workflow.toml was checked"),
    }
}

const RUN: &str = r#"
[fluid]
viscosity = 1.0
[particles]
radius = 1.0
random = { n = 9, area_fraction = 0.3, seed = 3 }
[domain]
kind = "reproducing"
[flow]
four_roll = { lambda = 0.5, rate = 1.0 }
[hydrodynamics]
lubrication = true
method = "fast"
[run]
strain = 0.4
output_every = 0.025
checkpoint_every = 1000
"#;

#[test]
fn sigterm_checkpoints_exits_75_and_resume_reproduces_the_uninterrupted_run() {
    let d = dir("sigterm");
    let scene = d.join("scene.toml");
    std::fs::write(&scene, RUN).unwrap();
    let full = d.join("full");
    let o = bin().arg("run").arg(&scene).arg("--out").arg(&full).args(["--threads", "1"]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let cut = d.join("cut");
    let child = bin()
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(&cut)
        .args(["--threads", "1"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    // header + 4 samples: well inside the 17 outputs
    while std::fs::read_to_string(cut.join("timeseries.csv")).map(|t| t.lines().count()).unwrap_or(0) < 5 {
        assert!(t0.elapsed() < Duration::from_secs(60), "the run wrote no samples");
        std::thread::sleep(Duration::from_millis(5));
    }
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(75), "{}", text(&o));
    assert!(text(&o).contains("continue with --resume"), "{}", text(&o));
    assert!(!cut.join("summary.json").exists(), "an interrupted run has no summary");
    let ck: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cut.join("checkpoint.json")).unwrap()).unwrap();
    let at = ck["outputs_done"].as_u64().unwrap();
    assert!((4..16).contains(&at), "checkpoint at output {at}: not the start (checkpoint_every = 1000)");
    let o = bin().arg("run").arg(&scene).arg("--out").arg(&cut).args(["--resume", "--threads", "1"]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    for f in ["timeseries.csv", "trajectory.xyz"] {
        assert_eq!(std::fs::read(cut.join(f)).unwrap(), std::fs::read(full.join(f)).unwrap(), "{f} differs");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cut.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["provenance"]["resumed"], true);
    let _ = std::fs::remove_dir_all(&d);
}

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

// ---- one writer per sweep directory; Slurm's signals; values that reach a script

/// A sweep of 4 points of 9 spheres, each to strain 1 with an output every 0.025: long enough
/// for a second process to meet the first.
fn slow_sweep(d: &Path) -> PathBuf {
    let f = d.join("slow.toml");
    std::fs::write(
        &f,
        SWEEP.replace("strain = 0.15", "strain = 1.0").replace("output_every = 0.05", "output_every = 0.025").replace(
            "\"flow.four_roll.lambda\" = [1, 0.5, 0]\nparticles.random.area_fraction = [0.2, 0.3]\n",
            "\"flow.four_roll.lambda\" = [1, 0.5]\n",
        ),
    )
    .unwrap();
    f
}

fn spawn_sweep(file: &Path, out: &Path) -> std::process::Child {
    bin()
        .arg("sweep")
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(["--jobs", "2", "--threads", "2"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

fn wait_until(what: &str, mut f: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !f() {
        assert!(t0.elapsed() < Duration::from_secs(120), "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn started(out: &Path) -> bool {
    std::fs::read_to_string(out.join("points/p000/timeseries.csv")).map(|t| t.lines().count() >= 3).unwrap_or(false)
}

#[test]
fn a_second_sweep_into_a_directory_in_use_is_refused_and_a_killed_sweep_leaves_no_point_running_twice() {
    let d = dir("two-sweeps");
    let f = slow_sweep(&d);
    let alone = d.join("alone");
    let o = sweep(&f, &alone, &[]);
    assert!(o.status.success(), "{}", text(&o));
    let out = d.join("shared");
    let mut first = spawn_sweep(&f, &out);
    wait_until("the first sweep's first samples", || started(&out));
    let o = sweep(&f, &out, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("is in use") && text(&o).contains(&format!("pid {}", first.id())), "{}", text(&o));
    // SIGKILL: the sweep cannot forward anything; its runs get SIGTERM from the kernel and keep
    // the directory locked until they have checkpointed and exited
    first.kill().unwrap();
    first.wait().unwrap();
    let mut refusals = 0;
    let o = loop {
        let o = sweep(&f, &out, &[]);
        if o.status.code() == Some(2) && text(&o).contains("is in use") {
            refusals += 1;
            std::thread::sleep(Duration::from_millis(100));
            continue;
        }
        break o;
    };
    assert!(o.status.success(), "after {refusals} refusals: {}", text(&o));
    assert!(text(&o).contains("0 failed"), "{}", text(&o));
    for i in 0..4 {
        let p = out.join(format!("points/p{i:03}"));
        assert!(!p.join("failed.json").exists(), "p{i:03} failed: a run met another in its directory");
        for file in ["timeseries.csv", "trajectory.xyz"] {
            assert_eq!(
                std::fs::read(p.join(file)).unwrap(),
                std::fs::read(alone.join(format!("points/p{i:03}/{file}"))).unwrap(),
                "p{i:03}/{file}"
            );
        }
    }
    assert_eq!(report(&out), report(&alone));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn slurm_s_sigterm_to_the_whole_process_group_of_a_point_checkpoints_and_exits_75() {
    let d = dir("slurm-term");
    let f = slow_sweep(&d);
    let out = d.join("out");
    let o = sweep(&f, &out, &["--emit", "slurm", "--time", "0:10:00"]);
    assert!(o.status.success(), "{}", text(&o));
    // run_point.sh in its own process group, as Slurm runs a job's processes: the signal
    // reaches the script and the run at once, and the script forwards it once more
    let mut cmd = Command::new("bash");
    cmd.arg(out.join("run_point.sh")).arg(out.join("points/p000")).env("SLURM_CPUS_PER_TASK", "1");
    std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
    let child = cmd.stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    wait_until("the point's first samples", || started(&out));
    // SAFETY: kill(2) of the process group we created
    unsafe {
        libc::kill(-(child.id() as libc::pid_t), libc::SIGTERM);
    }
    let o = child.wait_with_output().unwrap();
    let log = std::fs::read_to_string(out.join("points/p000/run.log")).unwrap();
    assert_eq!(o.status.code(), Some(75), "{}\n{log}", text(&o));
    assert!(log.contains("stopped by a signal") && log.contains("continue with --resume"), "{log}");
    assert!(out.join("points/p000/checkpoint.json").is_file());
    assert!(!out.join("points/p000/summary.json").exists());
    // and the point resumes from it
    let o = Command::new("bash").arg(out.join("run_point.sh")).arg(out.join("points/p000")).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let _ = std::fs::remove_dir_all(&d);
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

#[test]
fn report_flags_what_it_could_not_use() {
    let (reference_dir, _) = reference();
    let d = dir("report-flags");
    let out = d.join("out");
    let cp = Command::new("cp").arg("-r").arg(reference_dir).arg(&out).status().unwrap();
    assert!(cp.success());
    let _ = std::fs::remove_dir_all(out.join("report"));
    std::fs::write(out.join("points/p000/summary.json"), "{}").unwrap();
    let p1 = out.join("points/p001/summary.json");
    let mut s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p1).unwrap()).unwrap();
    s["terminal"]["viscosity_ratio"]["mean"] = serde_json::Value::Null;
    std::fs::write(&p1, serde_json::to_string(&s).unwrap()).unwrap();
    std::fs::write(out.join("points/p002/microstructure.json"), "garbage").unwrap();
    let o = bin().arg("report").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let md = std::fs::read_to_string(out.join("report/report.md")).unwrap();
    assert!(md.contains("11 of 12 points finished"), "{md}");
    assert!(md.contains("p000: not counted as finished: summary.json holds no results"), "{md}");
    assert!(md.contains("p001: viscosity_ratio: no finite mean"), "{md}");
    assert!(md.contains("p002: microstructure.json is not JSON"), "{md}");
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

/// A study kept in a repository: trajectory and plots off, and the files a finished point does
/// not need discarded (2 λ × 2 c = 4 runs of 9 spheres to strain 0.3).
fn study_text() -> String {
    sweep_text(
        "name = \"kept\"\ndiscard = [\"checkpoint.json\", \"microstructure.samples\", \"pair_distribution.csv\"]",
        0.3,
        "trajectory = false\nplots = false\n",
        "\"flow.four_roll.lambda\" = [1, 0.5]\nparticles.random.area_fraction = [0.2, 0.3]\n",
    )
}

/// Copies a directory tree (the files of a study as a fresh clone has them).
fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if p.is_dir() {
            copy_tree(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

#[test]
fn a_study_moved_to_a_fresh_checkout_continues_from_its_files_and_reports_the_same_bytes() {
    let d = dir("kept");
    let file = d.join("kept.toml");
    std::fs::write(&file, study_text()).unwrap();
    // the uninterrupted study
    let whole = d.join("whole");
    let o = sweep(&file, &whole, &[]);
    assert!(o.status.success(), "{}", text(&o));
    let reference = report(&whole);
    for i in 0..4 {
        let pd = whole.join(format!("points/p{i:03}"));
        for f in ["summary.json", "timeseries.csv", "microstructure.json", "scene.toml", "params.json", "run.log"] {
            assert!(pd.join(f).is_file(), "p{i}: {f} missing");
        }
        for f in
            ["checkpoint.json", "microstructure.samples", "pair_distribution.csv", "trajectory.xyz", "viscosity.png"]
        {
            assert!(!pd.join(f).exists(), "p{i}: {f} kept although finished (discard) or switched off");
        }
    }
    // the same study cut after two points, and a third point stopped hard after a checkpoint
    let cut = d.join("cut");
    let o = sweep(&file, &cut, &["--max-points", "2"]);
    assert!(o.status.success(), "{}", text(&o));
    let p2 = cut.join("points/p002");
    let mut child = bin()
        .arg("run")
        .arg(p2.join("scene.toml"))
        .arg("--out")
        .arg(&p2)
        .args(["--threads", "1"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while std::fs::read_to_string(p2.join("timeseries.csv")).map(|t| t.lines().count()).unwrap_or(0) < 3 {
        assert!(t0.elapsed() < Duration::from_secs(60), "p2 wrote no samples");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(p2.join("checkpoint.json").is_file());
    // a SIGKILL at the last output may come after the summary: the point then counts as done
    let p2_done = p2.join("summary.json").is_file();
    let status = bin().arg("sweep").arg(&file).arg("--out").arg(&cut).arg("--status").output().unwrap();
    assert!(status.status.success(), "{}", text(&status));
    let expect = if p2_done { "3/4 points done, 1 remaining" } else { "2/4 points done, 2 remaining (1 interrupted" };
    assert!(text(&status).contains(expect), "{}", text(&status));
    assert!(text(&status).contains("calibrated on the finished points: smooth "), "{}", text(&status));
    // moved, with its sweep file, to another place (another absolute path), and continued there
    let clone = d.join("clone");
    copy_tree(&cut, &clone.join("data"));
    std::fs::copy(&file, clone.join("kept.toml")).unwrap();
    let o = sweep(&clone.join("kept.toml"), &clone.join("data"), &[]);
    assert!(o.status.success(), "{}", text(&o));
    if !p2_done {
        assert!(text(&o).contains("resumed from checkpoints: p002"), "{}", text(&o));
    }
    for i in 0..4 {
        let (a, b) = (whole.join(format!("points/p{i:03}")), clone.join(format!("data/points/p{i:03}")));
        assert_eq!(
            std::fs::read(a.join("timeseries.csv")).unwrap(),
            std::fs::read(b.join("timeseries.csv")).unwrap(),
            "p{i}: the time series differs from the uninterrupted study's"
        );
        assert!(!b.join("checkpoint.json").exists(), "p{i}: checkpoint kept after finishing");
    }
    assert_eq!(report(&clone.join("data")), reference, "the report differs from the uninterrupted study's");
    let _ = std::fs::remove_dir_all(&d);
}
