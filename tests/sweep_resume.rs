//! Runs and sweeps stopped and continued: SIGTERM stops a run with a checkpoint and exit code 75
//! and `--resume` reproduces the uninterrupted time series; one writer per sweep directory;
//! Slurm's SIGTERM to a point's process group checkpoints; a study kept in a repository and
//! moved to a fresh checkout continues from its files and reports the same bytes.

mod common;

use common::sweep::{bin, dir, report, sweep, sweep_command, sweep_text, text, SWEEP};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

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
    sweep_command(file, out).stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped()).spawn().unwrap()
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
