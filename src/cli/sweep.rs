//! `monolayer-sd sweep`: prepare a sweep directory (one directory per point, a manifest), then
//! run its points here as child processes of this binary (`--jobs K`), or write what a cluster
//! needs to run them (`--emit slurm`: an array job script; `--emit row`: a `workflow.toml`).
//! Nothing here schedules cluster jobs; `docs/studies.md` has the usage.

use crate::run::EXIT_INTERRUPTED;
use anyhow::{bail, Context};
use monolayer_sd::output::summary::{GIT_COMMIT, VERSION};
use monolayer_sd::output::write_atomically;
use monolayer_sd::run::process_cpu_seconds;
use monolayer_sd::study::sweep::{self, point_dir, point_state, Invocation, PointState, Sweep};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// What `--emit` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Emit {
    /// `sweep.slurm`: a Slurm array job, one task per point (and `run_point.sh`).
    Slurm,
    /// `workflow.toml` for glotzerlab's row (and `run_point.sh`).
    Row,
}

/// Options of `monolayer-sd sweep`.
pub struct SweepOptions {
    /// The sweep file.
    pub file: PathBuf,
    /// The sweep directory (`None` only with `dry_run`).
    pub out: Option<PathBuf>,
    /// Points run at once (`None`: one per thread).
    pub jobs: Option<usize>,
    /// Threads in all (`--threads`, else `RAYON_NUM_THREADS`, `SLURM_CPUS_PER_TASK`, the cores).
    pub threads: Option<usize>,
    /// Validate and estimate only.
    pub dry_run: bool,
    /// Skip the timed solve of the estimate.
    pub no_estimate: bool,
    /// Print the study's state ([`status`]) and exit.
    pub status: bool,
    /// Write cluster files instead of running.
    pub emit: Option<Emit>,
    /// Start at most this many points in this invocation.
    pub max_points: Option<usize>,
    /// Run only these points, in this order (`--points`).
    pub points: Option<Vec<String>>,
    /// Wall-time limit of one cluster task (overrides `[slurm] time`).
    pub time: Option<String>,
    /// The whole command line (for the manifest).
    pub command_line: Vec<String>,
    /// Set by a signal: stop starting points and ask the running ones to checkpoint.
    pub stop: Arc<AtomicBool>,
}

/// Strain of the probe run of `--dry-run`'s estimate: each corner point is run this far, or
/// for [`PROBE_CPU_SECONDS`], whichever comes first. One unit of strain lets the first
/// contacts and their complementarity solves in (the hard-contact pilots of docs/studies.md
/// made their first contacts within strain 0.2–0.5).
const PROBE_STRAIN: f64 = 1.0;

/// CPU-time budget of one probe run (s).
const PROBE_CPU_SECONDS: f64 = 20.0;

/// The number of threads available to this sweep in all ([`crate::requested_threads`], else
/// the cores).
pub fn total_threads(explicit: Option<usize>) -> anyhow::Result<usize> {
    Ok(crate::requested_threads(explicit)?
        .unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)))
}

/// Runs `monolayer-sd sweep`; returns the process's exit code.
pub fn sweep(o: &SweepOptions) -> anyhow::Result<i32> {
    if o.jobs == Some(0) {
        bail!("--jobs must be at least 1");
    }
    if o.points.is_some() && (o.dry_run || o.status || o.emit.is_some()) {
        bail!("--points selects the points a local run works on; it does not apply to --dry-run, --status or --emit");
    }
    let sw = sweep::load(&o.file)?;
    let total_strain: f64 = sw.strains.iter().sum();
    let mut err = std::io::stderr();
    if o.dry_run {
        let mut text = format!(
            "sweep `{}`: {} points, every scene valid ({} axes: {}; seed axis {}); total strain {total_strain}\n",
            sw.name,
            sw.points.len(),
            sw.axes.len(),
            sw.axes.iter().map(|a| format!("{} ×{}", a.key, a.values.len())).collect::<Vec<_>>().join(", "),
            sw.seed_axis.as_deref().unwrap_or("none"),
        );
        if !o.no_estimate {
            text += &estimate(&sw)?;
        }
        crate::print_stdout(text.trim_end())?;
        return Ok(0);
    }
    let Some(dir) = &o.out else { bail!("--out DIR is required (except with --dry-run)") };
    if o.status {
        crate::print_stdout(&status(&sw, dir)?)?;
        return Ok(0);
    }
    // one process prepares and runs a sweep directory: held until this process and every
    // run it started have ended
    sweep::refuse_foreign(dir)?;
    let lock = crate::lock::DirLock::acquire(dir, sweep::LOCK_FILE, "sweep directory")?;
    let inv =
        Invocation { command_line: o.command_line.clone(), version: VERSION.into(), git_commit: GIT_COMMIT.into() };
    sweep::prepare(&sw, dir, &o.file.display().to_string(), inv)?;
    match o.emit {
        Some(e) => {
            let written = emit(&sw, dir, e, o)?;
            let _ = writeln!(err, "wrote {} ({} points)", written.join(", "), sw.points.len());
            Ok(0)
        }
        None => run_local(&sw, dir, o, &lock),
    }
}

/// A probe of one point: its scene run as `monolayer-sd run` would (solver, contact model,
/// step control), from its start to strain `min(PROBE_STRAIN, its strain)` or until it has used
/// [`PROBE_CPU_SECONDS`], on the calling thread's pool. Returns (CPU s per sphere and unit
/// strain, evaluations per unit strain, strain reached, whether the point has hard contact).
fn probe(text: &str, strain: f64) -> anyhow::Result<(f64, f64, f64, bool)> {
    use monolayer_sd::contact::resolve::LcpMethod;
    use monolayer_sd::dynamics::Simulation;
    use monolayer_sd::scene::Scene;
    let sc = Scene::from_toml_str(text, Path::new("."))?;
    let Some(settings) = sc.run else { bail!("the point has no [run] table") };
    let cell = sc.run_cell()?;
    let n = sc.suspension.len() as f64;
    let hard = matches!(sc.contact, monolayer_sd::contact::ContactModel::Hard(_));
    let solver = sc.hydrodynamics.build();
    let lcp = LcpMethod::for_hydrodynamics(&sc.hydrodynamics);
    let mut sim =
        Simulation::new(solver.as_ref(), sc.suspension, cell, settings.step)?.with_contact(sc.contact, lcp)?;
    if let Some(b) = sc.brownian {
        sim = sim.with_brownian(b, sc.hydrodynamics.lubrication)?;
    }
    let strain = strain.min(PROBE_STRAIN);
    let t_end = strain / sim.rate();
    let c0 = process_cpu_seconds();
    while sim.state.time < t_end * (1.0 - 1e-12) && process_cpu_seconds() - c0 < PROBE_CPU_SECONDS {
        sim.step(t_end - sim.state.time)?;
    }
    let cpu = process_cpu_seconds() - c0;
    let reached = sim.state.time * sim.rate();
    Ok((cpu / (n * reached), sim.state.evaluations as f64 / reached, reached, hard))
}

/// The cost estimate of `--dry-run`: a one-point pilot of the first and of the last point (the
/// ends of the axes: e.g. the most dilute and the densest), each run from its start to strain
/// [`PROBE_STRAIN`] (or for [`PROBE_CPU_SECONDS`]) with its own solver, contact model and step
/// control on one thread; the mean CPU time per sphere and unit strain of the two, times each
/// point's N and strain. Being a real run it sees what the model costs (the complementarity
/// solves of hard contact, the cheap evaluations of asperity runs, steps held at the gap
/// floor) — but only at the start: in the hard-contact pilots of docs/studies.md the cost per
/// unit strain kept growing over the first strain units as the contact network built up
/// (730 → 1840–2150 evaluations per unit strain between strain 1 and 4), so the estimate is
/// a lower bound there.
fn estimate(sw: &Sweep) -> anyhow::Result<String> {
    let mut probed = Vec::new();
    for i in [0, sw.points.len() - 1] {
        if probed.iter().any(|(j, _)| *j == i) {
            continue;
        }
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().context("a one-thread pool for the probe")?;
        let p = pool
            .install(|| probe(&sw.points[i].scene_text, sw.strains[i]))
            .with_context(|| format!("probing point {}", sw.points[i].name))?;
        probed.push((i, p));
    }
    let per_sphere_strain = probed.iter().map(|(_, p)| p.0).sum::<f64>() / probed.len() as f64;
    let core_seconds: f64 = sw.strains.iter().zip(&sw.sizes).map(|(s, n)| per_sphere_strain * *n as f64 * s).sum();
    let hard = probed.iter().any(|(_, p)| p.3);
    let shown = probed
        .iter()
        .map(|(i, (c, e, reached, _))| {
            format!(
                "{} (N = {}, to strain {:.2}) {:.3} CPU-s per sphere and unit strain, {:.0} evaluations per unit strain",
                sw.points[*i].name, sw.sizes[*i], reached, c, e
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    let caveat = if hard {
        " — measured at the start of a run: with hard contact the cost per unit strain kept growing over the first strain units in the pilots (docs/studies.md), so take it as a lower bound"
    } else {
        ""
    };
    Ok(format!(
        "estimate: probe runs from the start (to strain ≤ {PROBE_STRAIN} or {PROBE_CPU_SECONDS} CPU-s) on one thread: {shown}; at their mean rate, ∝ N × strain, the sweep needs ≈ {}{caveat}\n",
        core_time(core_seconds)
    ))
}

/// A cost in core time in the largest unit that keeps it at or above one (core-hours,
/// core-minutes, core-seconds; below one core-second, core-seconds), to two significant figures
/// or whole units: 0.004 core-hours reads "14 core-seconds".
fn core_time(core_seconds: f64) -> String {
    let (value, unit) = if core_seconds >= 3600.0 {
        (core_seconds / 3600.0, "core-hours")
    } else if core_seconds >= 60.0 {
        (core_seconds / 60.0, "core-minutes")
    } else {
        (core_seconds, "core-seconds")
    };
    // two significant figures below 10 (0.0034, 0.52, 4.7), whole units above
    let digits =
        if value > 0.0 && value.is_finite() { (1 - value.log10().floor() as i64).clamp(0, 9) as usize } else { 0 };
    format!("{value:.digits$} {unit}")
}

/// The strain a point's time series reached (its last row), 0 without one.
fn strain_reached(pd: &Path) -> f64 {
    let t = std::fs::read_to_string(pd.join("timeseries.csv")).unwrap_or_default();
    t.lines().last().and_then(|l| l.split(',').nth(2)).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0)
}

/// One line on a sweep directory's state: points finished, interrupted (with a checkpoint),
/// failed and not started; the CPU-hours its finished points cost; and the estimate of what
/// remains. Each finished point's summary records the CPU time of its last process and the
/// strain that process covered (`provenance.cpu_seconds`, `from_strain`): its rate in CPU s
/// per sphere and unit strain, which, averaged over the finished points of each contact model,
/// prices the strain the unfinished points of that model still need (× N). The spent hours of
/// a point resumed from a checkpoint are its last process's rate × its whole strain.
pub fn status(sw: &Sweep, dir: &Path) -> anyhow::Result<String> {
    use std::collections::BTreeMap;
    let (mut done, mut interrupted, mut failed, mut pending) = (0usize, 0usize, 0usize, 0usize);
    let mut spent = 0.0;
    let mut rates: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut todo: Vec<(String, f64)> = Vec::new();
    for (i, p) in sw.points.iter().enumerate() {
        let pd = point_dir(dir, &p.name);
        let (n, strain, model) =
            (sw.sizes[i] as f64, sw.strains[i], monolayer_sd::scene::contact_model_name(&p.scene_text));
        match point_state(&pd) {
            PointState::Complete => {
                done += 1;
                let v: serde_json::Value = std::fs::read_to_string(pd.join("summary.json"))
                    .ok()
                    .and_then(|t| serde_json::from_str(&t).ok())
                    .unwrap_or_default();
                let pr = &v["provenance"];
                let covered = v["final_strain"].as_f64().unwrap_or(strain) - pr["from_strain"].as_f64().unwrap_or(0.0);
                if let Some(cpu) = pr["cpu_seconds"].as_f64().filter(|_| covered > 0.0) {
                    let rate = cpu / (n * covered);
                    spent += rate * n * strain;
                    rates.entry(model).or_default().push(rate);
                }
            }
            state => {
                match state {
                    PointState::Interrupted => interrupted += 1,
                    PointState::Failed(_) => failed += 1,
                    _ => pending += 1,
                }
                todo.push((model, n * (strain - strain_reached(&pd)).max(0.0)));
            }
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let mut left = 0.0;
    let mut uncalibrated: BTreeMap<&str, usize> = BTreeMap::new();
    for (model, sphere_strain) in &todo {
        match rates.get(model) {
            Some(r) => left += mean(r) * sphere_strain,
            None => *uncalibrated.entry(model.as_str()).or_default() += 1,
        }
    }
    let calibration = rates
        .iter()
        .map(|(m, r)| format!("{m} {:.4} CPU-s per sphere and unit strain ({} points)", mean(r), r.len()))
        .collect::<Vec<_>>()
        .join(", ");
    let mut line = format!(
        "sweep `{}`: {done}/{} points done, {} remaining ({interrupted} interrupted with a checkpoint, {failed} failed, {pending} not started); spent {:.2} CPU-hours; remaining ≈ {:.2} CPU-hours",
        sw.name,
        sw.points.len(),
        todo.len(),
        spent / 3600.0,
        left / 3600.0
    );
    if !calibration.is_empty() {
        line += &format!(" (calibrated on the finished points: {calibration})");
    }
    if !uncalibrated.is_empty() {
        let u = uncalibrated.iter().map(|(m, k)| format!("{k} of model {m}")).collect::<Vec<_>>().join(", ");
        line += &format!("; not in the estimate, no finished point of their model yet: {u}");
    }
    Ok(line)
}

/// Sends SIGTERM to a child (it checkpoints and exits 75).
fn terminate(child: &Child) {
    // SAFETY: kill(2) with a pid we spawned and have not yet reaped; no memory is involved
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
}

fn tail(path: &Path) -> String {
    let t = std::fs::read_to_string(path).unwrap_or_default();
    t.lines().rev().find(|l| l.starts_with("error:")).unwrap_or_else(|| t.lines().last().unwrap_or("")).to_string()
}

/// The points a run works on: all of the sweep's, or those `--points` names, in its order; an
/// unknown name is an error listing the sweep's range.
fn chosen_points<'s>(sw: &'s Sweep, names: Option<&[String]>) -> anyhow::Result<Vec<&'s sweep::Point>> {
    let Some(names) = names else { return Ok(sw.points.iter().collect()) };
    let mut out: Vec<&sweep::Point> = Vec::new();
    for n in names {
        let n = n.trim();
        let Some(p) = sw.points.iter().find(|p| p.name == n) else {
            bail!(
                "--points: `{n}` is not a point of sweep `{}` (its points are {} … {})",
                sw.name,
                sw.points.first().map_or("", |p| p.name.as_str()),
                sw.points.last().map_or("", |p| p.name.as_str())
            );
        };
        if !out.iter().any(|q| q.name == p.name) {
            out.push(p);
        }
    }
    if out.is_empty() {
        bail!("--points names no point");
    }
    Ok(out)
}

/// Runs the sweep's unfinished points as child processes (`monolayer-sd run`, `--resume` when
/// a checkpoint is there), `jobs` at a time, each with its share of the threads.
fn run_local(sw: &Sweep, dir: &Path, o: &SweepOptions, lock: &crate::lock::DirLock) -> anyhow::Result<i32> {
    let exe = std::env::current_exe().context("finding this program (to run the points)")?;
    let total = total_threads(o.threads)?;
    // one thread a point unless asked: a second thread gains at most 1.15× up to N = 4000
    // (docs/performance.md "Threads"), two points at once use the cores fully
    let jobs = o.jobs.unwrap_or(total);
    if jobs > total {
        bail!("--jobs {jobs} is more than the {total} threads of this sweep: each point needs one");
    }
    let share = (total / jobs).max(1);
    for p in &sw.points {
        sweep::discard_finished(sw, &point_dir(dir, &p.name))
            .with_context(|| format!("discarding files of {}", p.name))?;
    }
    let chosen = chosen_points(sw, o.points.as_deref())?;
    let todo: Vec<&sweep::Point> =
        chosen.iter().copied().filter(|p| point_state(&point_dir(dir, &p.name)) != PointState::Complete).collect();
    let complete_before = chosen.len() - todo.len();
    let skipped = sw.points.len() - chosen.len();
    let limit = o.max_points.unwrap_or(usize::MAX);
    let bar = (std::io::IsTerminal::is_terminal(&std::io::stderr()) && std::env::var_os("CI").is_none()).then(|| {
        let b = indicatif::ProgressBar::new(chosen.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} points done  {msg}  {elapsed}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b.set_position(complete_before as u64);
        b
    });
    let mut queue = todo.iter();
    let mut running: Vec<(Child, &sweep::Point)> = Vec::new();
    let (mut started, mut ran, mut failed, mut interrupted) = (0usize, Vec::new(), Vec::new(), 0usize);
    let mut forwarded = false;
    let mut resumed = Vec::new();
    let mut elsewhere = Vec::new();
    loop {
        let stopping = o.stop.load(Ordering::SeqCst);
        while !stopping && running.len() < jobs && started < limit {
            let Some(p) = queue.next() else { break };
            let pd = point_dir(dir, &p.name);
            // finished since this sweep listed its points (a run of it started by hand)
            if point_state(&pd) == PointState::Complete {
                elsewhere.push(p.name.clone());
                continue;
            }
            let _ = std::fs::remove_file(pd.join("failed.json"));
            let log = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(pd.join("run.log"))
                .with_context(|| format!("opening {}", pd.join("run.log").display()))?;
            let mut cmd = Command::new(&exe);
            cmd.arg("run").arg(pd.join("scene.toml")).arg("--out").arg(&pd);
            if pd.join("checkpoint.json").is_file() {
                cmd.arg("--resume");
                resumed.push(p.name.clone());
            }
            cmd.env("RAYON_NUM_THREADS", share.to_string()).stdin(Stdio::null()).stdout(log.try_clone()?).stderr(log);
            // its own process group: a Ctrl-C reaches this process only, which forwards one SIGTERM
            std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
            // it keeps the sweep's lock open and gets SIGTERM if this process dies
            lock.share_with(&mut cmd);
            let child = cmd.spawn().with_context(|| format!("starting {} for point {}", exe.display(), p.name))?;
            running.push((child, p));
            started += 1;
        }
        if running.is_empty() {
            break;
        }
        if stopping && !forwarded {
            running.iter().for_each(|(c, _)| terminate(c));
            forwarded = true;
        }
        std::thread::sleep(Duration::from_millis(50));
        let mut k = 0;
        while k < running.len() {
            let Some(status) = running[k].0.try_wait()? else {
                k += 1;
                continue;
            };
            let (_, p) = running.swap_remove(k);
            let pd = point_dir(dir, &p.name);
            match status.code() {
                Some(0) => {
                    sweep::discard_finished(sw, &pd).with_context(|| format!("discarding files of {}", p.name))?;
                    ran.push(p.name.clone())
                }
                Some(EXIT_INTERRUPTED) => interrupted += 1,
                // a child stopped by the signal before its handlers were installed
                None if forwarded => interrupted += 1,
                code => {
                    let message = tail(&pd.join("run.log"));
                    let j = serde_json::json!({ "exit_code": code, "message": message, "log": "run.log" });
                    write_atomically(&pd.join("failed.json"), serde_json::to_string_pretty(&j)?.as_bytes())?;
                    failed.push(format!("{} ({message})", p.name));
                }
            }
        }
        if let Some(b) = &bar {
            b.set_position((complete_before + ran.len()) as u64);
            b.set_message(format!("running {}, failed {}", running.len(), failed.len()));
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let not_started = todo.len() - started - elsewhere.len();
    let _ = writeln!(
        std::io::stderr(),
        "sweep `{}`: {} points: {} ran, {complete_before} already complete, {} failed, {interrupted} interrupted, {not_started} not started{}{}{}{}",
        sw.name,
        sw.points.len(),
        ran.len(),
        failed.len(),
        if skipped == 0 { String::new() } else { format!(", {skipped} not chosen by --points") },
        if elsewhere.is_empty() {
            String::new()
        } else {
            format!(" (finished by another process meanwhile: {})", elsewhere.join(" "))
        },
        if ran.is_empty() { String::new() } else { format!(" (ran: {})", ran.join(" ")) },
        if resumed.is_empty() { String::new() } else { format!(" (resumed from checkpoints: {})", resumed.join(" ")) }
    );
    if !failed.is_empty() {
        bail!("{} points failed: {} (each point's run.log has the whole message)", failed.len(), failed.join("; "));
    }
    if o.stop.load(Ordering::SeqCst) {
        return Ok(EXIT_INTERRUPTED);
    }
    Ok(0)
}

/// Quotes a string for the shell (single quotes).
fn sh_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

/// `run_point.sh DIR`: runs one point — nothing when `DIR/summary.json` is there, `--resume`
/// when a checkpoint is — with the threads the scheduler granted, forwarding SIGUSR1/SIGTERM to
/// the run as SIGTERM (it checkpoints and exits 75), and exits with the run's code.
fn run_point_script(exe: &Path, discard: &[String]) -> String {
    let discard = if discard.is_empty() {
        String::new()
    } else {
        let files = discard.iter().map(|n| format!("\"$dir\"/{}", sh_quote(n))).collect::<Vec<_>>().join(" ");
        format!("# the sweep's `discard`: files a finished point does not keep\nif [ \"$rc\" -eq 0 ] && [ -f \"$dir/summary.json\" ]; then\n    rm -f {files}\nfi\n")
    };
    format!(
        r#"#!/bin/bash
# Runs one point of a monolayer-sd sweep (written by `monolayer-sd sweep --emit`; docs/studies.md).
#   run_point.sh points/NAME
# Complete (summary.json present): nothing to do. A checkpoint present: resume it.
# SIGUSR1 or SIGTERM: the run ends its current step, checkpoints and exits 75.
set -u
dir=$1
bin=${{MONOLAYER_SD:-{exe}}}
if [ -f "$dir/summary.json" ]; then
    echo "$dir: complete"
    exit 0
fi
threads=${{ACTION_THREADS_PER_PROCESS:-${{SLURM_CPUS_PER_TASK:-}}}}
if [ -n "$threads" ] && [ -z "${{RAYON_NUM_THREADS:-}}" ]; then
    export RAYON_NUM_THREADS=$threads
fi
args=(run "$dir/scene.toml" --out "$dir")
if [ -f "$dir/checkpoint.json" ]; then
    args+=(--resume)
fi
"$bin" "${{args[@]}}" >>"$dir/run.log" 2>&1 &
pid=$!
trap 'kill -TERM "$pid" 2>/dev/null' USR1 TERM INT
wait "$pid"
rc=$?
# a trapped signal interrupts wait (status > 128): wait again for the run's own status
while [ "$rc" -gt 128 ] && kill -0 "$pid" 2>/dev/null; do
    wait "$pid"
    rc=$?
done
{discard}echo "$dir: exit $rc"
exit "$rc"
"#,
        exe = sh_quote(&exe.display().to_string())
    )
}

/// Writes the cluster files of `e` into `dir`; returns their names.
fn emit(sw: &Sweep, dir: &Path, e: Emit, o: &SweepOptions) -> anyhow::Result<Vec<String>> {
    use std::os::unix::fs::PermissionsExt;
    let exe = std::env::current_exe().context("finding this program")?;
    let exe = std::fs::canonicalize(&exe).unwrap_or(exe);
    let script = dir.join("run_point.sh");
    write_atomically(&script, run_point_script(&exe, &sw.discard).as_bytes())?;
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755))
        .with_context(|| format!("making {} executable", script.display()))?;
    let s = &sw.slurm;
    let time = o.time.clone().or_else(|| s.time.clone()).unwrap_or_else(|| "24:00:00".into());
    let lead = s.signal_lead_seconds.unwrap_or(300);
    check_time(&time, lead)?;
    let cpus = o.threads.or(s.cpus_per_task).unwrap_or(1);
    if cpus == 0 {
        bail!("--threads must be at least 1");
    }
    let dir_abs = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    match e {
        Emit::Slurm => {
            let n = sw.points.len();
            let throttle = match (o.jobs.unwrap_or(1), s.max_running) {
                (1, None) => String::new(),
                (1, Some(k)) | (k, _) => format!("%{k}"),
            };
            let mut t = String::from("#!/bin/bash\n");
            t += &format!("#SBATCH --job-name={}\n", sw.name);
            t += &format!("#SBATCH --array=0-{}{throttle}\n", n - 1);
            t += "#SBATCH --ntasks=1\n";
            t += &format!("#SBATCH --cpus-per-task={cpus}\n");
            t += &format!("#SBATCH --time={time}\n");
            t += &format!("#SBATCH --signal=B:USR1@{lead}\n");
            t += "#SBATCH --requeue\n#SBATCH --open-mode=append\n";
            t += &format!("#SBATCH --output={}/points/slurm-%A_%a.out\n", dir_abs.display());
            if let Some(p) = &s.partition {
                t += &format!("#SBATCH --partition={p}\n");
            }
            if let Some(a) = &s.account {
                t += &format!("#SBATCH --account={a}\n");
            }
            for x in s.extra.iter().flatten() {
                t += &format!("#SBATCH {x}\n");
            }
            t += &format!(
                r#"# Sweep `{name}` ({n} points), written by `monolayer-sd sweep --emit slurm` (docs/studies.md).
# Submit: sbatch {script}
# Task i runs point i (run_point.sh: skipped when complete, resumed from its checkpoint if any).
# {lead} s before the time limit Slurm sends SIGUSR1: the run checkpoints after its current step and
# exits 75; the task then requeues itself and the requeued task resumes (bit for bit). Where
# self-requeue is not allowed, the task ends with exit 75 and its checkpoint: submit again.
set -u
cd {dir} || exit 1
points=({names})
point=${{points[$SLURM_ARRAY_TASK_ID]}}
./run_point.sh "points/$point" &
pid=$!
trap 'kill -USR1 "$pid" 2>/dev/null' USR1 TERM
wait "$pid"
rc=$?
while [ "$rc" -gt 128 ] && kill -0 "$pid" 2>/dev/null; do
    wait "$pid"
    rc=$?
done
if [ "$rc" -eq {code} ] && command -v scontrol >/dev/null 2>&1; then
    scontrol requeue "${{SLURM_ARRAY_JOB_ID:-$SLURM_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}"
fi
exit "$rc"
"#,
                name = sw.name,
                script = sh_quote(&dir_abs.join("sweep.slurm").display().to_string()),
                dir = sh_quote(&dir_abs.display().to_string()),
                names = sw.points.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(" "),
                code = EXIT_INTERRUPTED,
            );
            write_atomically(&dir.join("sweep.slurm"), t.as_bytes())?;
            Ok(vec!["run_point.sh".into(), "sweep.slurm".into()])
        }
        Emit::Row => {
            let t = row_workflow(&sw.name, &time, cpus);
            write_atomically(&dir.join("workflow.toml"), t.as_bytes())?;
            Ok(vec!["run_point.sh".into(), "workflow.toml".into()])
        }
    }
}

/// The `workflow.toml` of glotzerlab's row for a sweep directory: the workspace is `points/`
/// (each point's `params.json` its value), one action `run` per directory whose product is
/// `summary.json` (written atomically, last), with the threads and the wall time per directory.
pub fn row_workflow(name: &str, time: &str, threads: usize) -> String {
    format!(
        r#"# row workflow for sweep `{name}`, written by `monolayer-sd sweep --emit row` (docs/studies.md).
#   row show status        # completed / submitted / eligible points
#   row submit             # submit the eligible points to the cluster's scheduler
# A point is complete when its summary.json exists (written last, atomically); run_point.sh
# skips complete points and resumes interrupted ones from their checkpoints.
[workspace]
path = "points"
value_file = "params.json"

[[action]]
name = "run"
command = "./run_point.sh points/{{directory}}"
products = ["summary.json"]

[action.group]
maximum_size = 1

[action.resources]
processes.per_submission = 1
threads_per_process = {threads}
walltime.per_directory = "{time}"
"#
    )
}

/// Checks the time limit of one task (`--time` or `[slurm] time`, [`sweep::slurm_time_seconds`])
/// against the signal lead.
fn check_time(t: &str, lead: u64) -> anyhow::Result<()> {
    let secs = sweep::slurm_time_seconds(t).map_err(|e| anyhow::anyhow!("--time / [slurm] time = {e}"))?;
    if lead >= secs {
        bail!(
            "the time limit {t} is not longer than the signal lead {lead} s ([slurm] signal_lead_seconds, default 300)"
        );
    }
    Ok(())
}
