//! `monolayer-sd sweep` and `report` against one uninterrupted reference sweep (3 λ × 2 c × 2
//! seeds of 9 spheres, `--jobs 2`): cut short and signalled, then restarted, it reports byte for
//! byte the same; the emitted Slurm array script run by a stand-in `sbatch` does too; the row
//! workflow follows row's documented schema (and, when a `row` binary is found, row itself reads
//! it); and the report flags the points it could not use.

mod common;

use common::sweep::{bin, dir, report, summaries, sweep, sweep_command, sweep_file, text, ReportFiles};
use std::path::PathBuf;
use std::process::Command;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The uninterrupted sweep and its report, made once for the tests that compare against it.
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
    let child = sweep_command(&file, &out).stderr(std::process::Stdio::piped()).spawn().unwrap();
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
    let commit = p["git_commit"].as_str().unwrap();
    let hash = commit.strip_suffix("-dirty").unwrap_or(commit);
    assert!(commit == "unknown" || (hash.len() == 40 && hash.bytes().all(|b| b.is_ascii_hexdigit())), "{p}");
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

/// `--points` runs the named points only, in its order, each the same as in the whole sweep;
/// an unknown name is refused naming it, before anything runs. Without `--jobs` each point
/// runs on one thread.
#[test]
fn chosen_points_run_alone_and_equal_the_whole_sweeps() {
    let (ref_dir, _) = reference();
    let d = dir("chosen");
    let file = sweep_file(&d);
    let out = d.join("out");
    let o = sweep(&file, &out, &["--points", "p999"]);
    assert!(!o.status.success() && text(&o).contains("`p999` is not a point"), "{}", text(&o));
    let o = sweep(&file, &out, &["--points", "p001", "--status"]);
    assert!(!o.status.success() && text(&o).contains("--points selects the points a local run"), "{}", text(&o));
    let o = sweep(&file, &out, &["--points", "p007,p002"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("2 ran, 0 already complete, 0 failed, 0 interrupted, 0 not started, 10 not chosen"),
        "{}",
        text(&o)
    );
    assert_eq!(summaries(&out), 2);
    for p in ["p002", "p007"] {
        let read = |d: &std::path::Path| {
            let s: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(d.join(format!("points/{p}/summary.json"))).unwrap())
                    .unwrap();
            s["terminal"].clone()
        };
        assert_eq!(read(&out), read(ref_dir), "{p}");
    }
    // without --jobs: one point per thread, each run on one thread
    let o = bin()
        .arg("sweep")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args(["--threads", "2", "--points", "p004"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("points/p004/summary.json")).unwrap()).unwrap();
    assert_eq!(s["provenance"]["threads"], 1, "{}", s["provenance"]);
}
