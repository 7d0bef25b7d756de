//! `monolayer-sd run`: a scene's `[run]` with the standard outputs in one directory.

use anyhow::{bail, Context};
use monolayer_sd::contact::resolve::LcpMethod;
use monolayer_sd::dynamics::Simulation;
use monolayer_sd::error::InputError;
use monolayer_sd::run::{digest, Outcome, Run};
use monolayer_sd::scene::Scene;
use monolayer_sd::solver::Method;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Exit code of `monolayer-sd run` (and `sweep`) when a signal (SIGTERM, SIGINT, SIGUSR1)
/// stopped it after writing a checkpoint: 75, `EX_TEMPFAIL` of sysexits.h ("try again
/// later"); `--resume` continues the run bit for bit.
pub const EXIT_INTERRUPTED: i32 = 75;

/// How `monolayer-sd run` ended.
pub enum RunEnd {
    /// Finished: the summary's JSON text.
    Finished(String),
    /// Stopped by a request after a checkpoint at this strain.
    Interrupted {
        /// Strain of the checkpoint.
        strain: f64,
    },
}

/// Options of `monolayer-sd run`.
pub struct RunOptions {
    /// Output directory (created).
    pub out_dir: PathBuf,
    /// Continue from `out_dir/checkpoint.json`.
    pub resume: bool,
    /// Show a progress bar (only on a terminal).
    pub progress: bool,
    /// Solver method override.
    pub method: Option<Method>,
    /// Let a resume continue with other solver settings than the checkpoint's.
    pub allow_change: bool,
    /// Set to stop the run after its current step, with a checkpoint.
    pub stop: Option<Arc<AtomicBool>>,
    /// Start afresh over a directory that holds a run (a checkpoint or a summary).
    pub overwrite: bool,
}

/// Runs a scene's `[run]` and writes `timeseries.csv`, `trajectory.xyz`, PNG plots,
/// `checkpoint.json` and, last, `summary.json` into the output directory. Returns the
/// summary's JSON text (or that the run was stopped, after a checkpoint).
pub fn run(scene_path: &Path, opts: &RunOptions) -> anyhow::Result<RunEnd> {
    let text = monolayer_sd::scene::read_input(scene_path, "scene file")?;
    let sc = Scene::from_path(scene_path)?;
    let fingerprint = fingerprint(&text, scene_path)?;
    let Some(settings) = sc.run else {
        bail!(InputError::new("run", "the scene has no [run] table (strain, output_every, ...)"));
    };
    let cell = sc.run_cell()?;
    let s = sc.suspension;
    let hydro = match opts.method {
        Some(m) => sc.hydrodynamics.with_method(m),
        None => sc.hydrodynamics,
    };
    hydro.check_cost(&s).map_err(|e| e.under("hydrodynamics"))?;
    let solver = hydro.build();
    let lcp = LcpMethod::for_hydrodynamics(&hydro);
    let mut sim = Simulation::new(solver.as_ref(), s, cell, settings.step)?.with_contact(sc.contact, lcp)?;
    if let Some(b) = sc.brownian {
        sim = sim.with_brownian(b, hydro.lubrication)?;
    }
    let mut run = Run::from_simulation(sim, settings);
    run.describe_solver(&hydro.describe());
    run.allow_solver_change(opts.allow_change);
    let dir = &opts.out_dir;
    let _lock = own_run_dir(dir, opts)?;
    run.add_standard_outputs(dir, &fingerprint);
    run.set_provenance(provenance(
        scene_path,
        &text,
        &hydro.describe(),
        &settings,
        &sc.contact,
        sc.seeding,
        opts.resume,
    ));
    run.show_progress(opts.progress);
    if let Some(flag) = &opts.stop {
        run.stop_when(flag.clone());
    }
    if opts.resume {
        run.resume()?;
    } else {
        run.start()?;
    }
    if let Outcome::Interrupted { strain, .. } = run.run()? {
        return Ok(RunEnd::Interrupted { strain });
    }
    let path = dir.join("summary.json");
    let summary = std::fs::read_to_string(&path).with_context(|| format!("reading back {}", path.display()))?;
    if let Ok(v) = serde_json::from_str::<serde_json::Value>(&summary) {
        if let Some(w) = v["steady_state"]["warning"].as_str() {
            let _ = writeln!(std::io::stderr(), "warning: {w} (summary.json averages over the window it states)");
        }
        let g = &v["gap_floor"];
        if g["applied"] == true {
            let _ = writeln!(
                std::io::stderr(),
                "warning: a gap of {} radii was seen, below the floor {} radii: gaps below it are not resolved (lubrication held there, overlaps separated to it); see gap_floor in summary.json",
                g["smallest_gap"], g["floor"]
            );
        }
    }
    Ok(RunEnd::Finished(summary))
}

/// Takes the run directory's lock (`DIR/run.lock`, held until this process ends) and, for a
/// fresh start, refuses a directory that already holds a run — its `checkpoint.json` or
/// `summary.json` — unless `--overwrite` was given: a finished or interrupted run is continued
/// with `--resume` or replaced on purpose, never overwritten by accident.
fn own_run_dir(dir: &Path, opts: &RunOptions) -> anyhow::Result<crate::lock::DirLock> {
    let lock = crate::lock::DirLock::acquire(dir, "run.lock", "run directory")?;
    if !opts.resume && !opts.overwrite {
        for f in ["summary.json", "checkpoint.json"] {
            if dir.join(f).exists() {
                bail!(
                    "{} holds a run ({f}): continue it with --resume, or pass --overwrite to start afresh and replace it; nothing was written",
                    dir.display()
                );
            }
        }
    }
    Ok(lock)
}

/// The fingerprint a checkpoint carries of its scene: the FNV-1a of the scene's text and, when
/// it names a positions file (`particles.file`), of that file's bytes too — an edited
/// positions file is another scene.
fn fingerprint(text: &str, scene_path: &Path) -> anyhow::Result<String> {
    let base = scene_path.parent().unwrap_or(Path::new("."));
    let files = monolayer_sd::scene::input_files(text, base)?;
    if files.is_empty() {
        return Ok(digest(text));
    }
    let mut t = text.to_string();
    for (_, h) in &files {
        t += &format!("\n# input file fnv1a64 {h}");
    }
    Ok(digest(&t))
}

/// The provenance block of `summary.json`: version and git commit of this binary, the scene
/// file (its path, FNV-1a hash of its text — the fingerprint checkpoints carry — and its tables
/// as JSON), the resolved settings every default filled (the solver; the `[run]` and `[contact]`
/// tables as JSON objects of their scene keys; how a random start was seeded, the method chosen
/// by default included) and whether this process resumed a checkpoint. The summary adds the threads and the wall time.
fn provenance(
    path: &Path,
    text: &str,
    solver: &str,
    settings: &monolayer_sd::run::RunSettings,
    contact: &monolayer_sd::contact::ContactModel,
    seeding: Option<monolayer_sd::scene::Seeding>,
    resumed: bool,
) -> serde_json::Value {
    let json = |t: Option<toml::Value>| t.and_then(|t| serde_json::to_value(t).ok()).unwrap_or(serde_json::Value::Null);
    let scene = toml::from_str::<toml::Table>(text)
        .ok()
        .and_then(|t| serde_json::to_value(t).ok())
        .unwrap_or(serde_json::Value::Null);
    serde_json::json!({
        "version": monolayer_sd::output::summary::VERSION,
        "git_commit": monolayer_sd::output::summary::GIT_COMMIT,
        "scene_file": path.display().to_string(),
        "scene_fnv1a64": digest(text),
        "scene": scene,
        "resolved": {
            "solver": solver,
            "run": json(Some(monolayer_sd::scene::run_table(settings))),
            "contact": json(monolayer_sd::scene::contact_table(contact)),
            "seeding": seeding.map_or(serde_json::Value::Null, |s| s.to_json()),
        },
        "resumed": resumed,
    })
}
