//! `monolayer-sd run`: a scene's `[run]` with the standard outputs in one directory.

use anyhow::{bail, Context};
use monolayer_sd::contact::resolve::LcpMethod;
use monolayer_sd::dynamics::Simulation;
use monolayer_sd::error::InputError;
use monolayer_sd::run::{digest, Run};
use monolayer_sd::scene::Scene;
use monolayer_sd::solver::Method;
use std::io::Write;
use std::path::{Path, PathBuf};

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
}

/// Runs a scene's `[run]` and writes `timeseries.csv`, `trajectory.xyz`, PNG plots,
/// `checkpoint.json` and, last, `summary.json` into the output directory. Returns the
/// summary's JSON text.
pub fn run(scene_path: &Path, opts: &RunOptions) -> anyhow::Result<String> {
    let text = std::fs::read_to_string(scene_path).with_context(|| format!("reading {}", scene_path.display()))?;
    let sc = Scene::from_path(scene_path)?;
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
    let sim = Simulation::new(solver.as_ref(), s, cell, settings.step)?.with_contact(sc.contact, lcp)?;
    let mut run = Run::from_simulation(sim, settings);
    run.describe_solver(&hydro.describe());
    run.allow_solver_change(opts.allow_change);
    let dir = &opts.out_dir;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    run.add_standard_outputs(dir, &digest(&text));
    run.show_progress(opts.progress);
    if opts.resume {
        run.resume()?;
    } else {
        run.start()?;
    }
    run.run_to_end()?;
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
    Ok(summary)
}
