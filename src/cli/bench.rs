//! `monolayer-sd bench`: the accelerated solver ([`FastSolver`]) measured against the dense
//! reference on random monolayers in simple shear — scaling with `N`, achieved error against
//! time over a range of tolerances, and the hard case of a dense monolayer with near-contact
//! gaps — printed as Markdown tables and, with a plot directory, drawn as PNGs.
//!
//! Every number is a wall-clock measurement on the machine that runs it (not asserted anywhere);
//! errors are relative 2-norms against the dense solve of the same suspension: disturbance
//! velocities `(U − u∞, Ω − Ω∞)` and stresslets.

use anyhow::Context;
use monolayer_sd::contact::resolve::LcpMethod;
use monolayer_sd::dynamics::{Cell, Simulation};
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lattice::Lattice;
use monolayer_sd::lubrication::LubricationParameters;
use monolayer_sd::output::plots;
use monolayer_sd::scene::Scene;
use monolayer_sd::seeding::{seed, squeeze_close_pairs, Rng, SeedOptions};
use monolayer_sd::solver::dense::dense_solver_with;
use monolayer_sd::solver::fast::{FastReport, FastSettings, FastSolver, WarmStart};
use monolayer_sd::solver::schur::Preconditioning;
use monolayer_sd::solver::{relative_errors, HydrodynamicSolver, Method, Solution};
use monolayer_sd::system::Domain;
use monolayer_sd::system::{HydrodynamicLevel, Suspension};
use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of `monolayer-sd bench`.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Particle numbers of the scaling table.
    pub sizes: Vec<usize>,
    /// Area fraction of the random monolayers.
    pub area_fraction: f64,
    /// Tolerance of the fast solver in the scaling table.
    pub tolerance: f64,
    /// Largest N also solved densely in the scaling table (error and crossover).
    pub dense_max: usize,
    /// `N` of the error-against-time sweep over tolerances 1e-2 … 1e-8 (`None`: skipped).
    pub accuracy_n: Option<usize>,
    /// `N` of the hard case (area fraction 0.7, gaps down to 1e-6 a; `None`: skipped).
    pub hard_n: Option<usize>,
    /// Directory for `scaling.png`, `error_vs_time.png`, `error_vs_tolerance.png` (`None`: no
    /// plots).
    pub plot_dir: Option<PathBuf>,
    /// Ewald splitting parameter ξ (1/a) of every fast solve of the tables, overriding the
    /// far field's rule (`FastSettings::ewald_xi`, scene key `ewald_xi`; `None`: the rule).
    pub xi: Option<f64>,
}

/// Peak resident memory of this process so far (MB, Linux `VmHWM`; NaN elsewhere).
fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmHWM")).map(|l| l.to_string()))
        .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse::<f64>().ok()))
        .map(|kb| kb / 1024.0)
        .unwrap_or(f64::NAN)
}

/// A random monolayer (sphere radius 1, viscosity 1) at area fraction `c` in simple shear of
/// unit rate, FTS.
fn sheared(lattice: Lattice, positions: Vec<[f64; 2]>) -> anyhow::Result<Suspension> {
    Ok(Suspension::new(
        1.0,
        1.0,
        positions,
        vec![],
        vec![],
        Domain::Periodic(lattice),
        LinearFlow::new([[0.0, 1.0], [0.0, 0.0]])?,
        HydrodynamicLevel::FTS,
    )?)
}

fn random_sheared(n: usize, c: f64, seed_value: u64) -> anyhow::Result<Suspension> {
    let (lat, pos) = seed(&SeedOptions::new(n, c, seed_value))?;
    sheared(lat, pos)
}

fn timed_fast(
    tol: f64,
    xi: Option<f64>,
    s: &Suspension,
    p: Preconditioning,
) -> anyhow::Result<(Solution, FastReport, f64)> {
    let t0 = Instant::now();
    let (sol, rep) = FastSolver::from_settings(FastSettings::new(tol, xi)?)
        .with_lubrication(LubricationParameters::default())
        .with_preconditioning(p)
        .solve_with_report(s)?;
    Ok((sol, rep, t0.elapsed().as_secs_f64()))
}

fn timed_dense(s: &Suspension) -> anyhow::Result<(Solution, f64)> {
    let t0 = Instant::now();
    let sol = dense_solver_with(LubricationParameters::default()).solve(s)?;
    Ok((sol, t0.elapsed().as_secs_f64()))
}

/// Least-squares slope of `ln y` against `ln x`.
fn fitted_exponent(points: &[(f64, f64)]) -> f64 {
    let l: Vec<(f64, f64)> = points.iter().map(|p| (p.0.ln(), p.1.ln())).collect();
    let m = l.len() as f64;
    let (sx, sy) = l.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mx, my) = (sx / m, sy / m);
    let (num, den) = l.iter().fold((0.0, 0.0), |a, p| (a.0 + (p.0 - mx) * (p.1 - my), a.1 + (p.0 - mx).powi(2)));
    num / den
}

/// Checks every size before anything is seeded: the scaling sizes and the hard case at most
/// [`monolayer_sd::scene::MAX_RANDOM_SPHERES`] (the fast solver's tested range), the accuracy
/// table's N at most the dense solver's limit (it is solved densely), all at least 1, and the
/// tolerance and area fraction in their ranges.
fn check_options(o: &BenchOptions) -> anyhow::Result<()> {
    use monolayer_sd::scene::MAX_RANDOM_SPHERES;
    use monolayer_sd::solver::dense::DenseSolver;
    let in_range = |what: &str, n: usize, most: usize, why: &str| {
        if (1..=most).contains(&n) {
            Ok(())
        } else {
            Err(anyhow::anyhow!("{what} {n} must lie in [1, {most}] ({why})"))
        }
    };
    for &n in &o.sizes {
        in_range("--sizes:", n, MAX_RANDOM_SPHERES, "the fast solver's tested range")?;
    }
    if let Some(n) = o.accuracy_n {
        in_range("--accuracy", n, DenseSolver::MAX_PARTICLES, "it is solved densely too")?;
    }
    if let Some(n) = o.hard_n {
        in_range("--hard", n, MAX_RANDOM_SPHERES, "the fast solver's tested range")?;
    }
    if !(o.area_fraction > 0.0 && o.area_fraction < 0.9) {
        anyhow::bail!("--area-fraction {} must lie in (0, 0.9)", o.area_fraction);
    }
    FastSettings::new(o.tolerance, o.xi).context("--tolerance / --xi")?;
    Ok(())
}

/// Runs the benchmark and returns its report (Markdown).
pub fn bench(o: &BenchOptions) -> anyhow::Result<String> {
    check_options(o)?;
    let mut out = String::new();
    if let Some(dir) = &o.plot_dir {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    // the two-body resistance table is decoded from the embedded data once a process, on first use: time it apart
    let t0 = Instant::now();
    let _ = monolayer_sd::twobody::resistance_scalars(2.5);
    writeln!(
        out,
        "two-body resistance table, decoded once a process from the embedded data: {:.4} s\n",
        t0.elapsed().as_secs_f64()
    )?;
    // ---- scaling
    let mut fast_points = Vec::new();
    let mut dense_points = Vec::new();
    let mut apply_points = Vec::new();
    if !o.sizes.is_empty() {
        writeln!(
            out,
            "## Scaling: random monolayers in shear, c = {}, tol {:.0e}, lubrication cut-off 4a{}\n",
            o.area_fraction,
            o.tolerance,
            o.xi.map_or(String::new(), |xi| format!(", ξ = {xi}"))
        )?;
        out.push_str("| N | fast solve (s) | far-field set-up (s) | near-field set-up (s) | factorisation (s) | GMRES (s) | of which far / near (s) | iterations | one M∞ apply (ms, mean over the solve) | its FFTs (ms) | apply / FFTs | peak RSS (MB) | dense (s) | error U | error S |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    }
    for &n in &o.sizes {
        let s = random_sheared(n, o.area_fraction, 1)?;
        let (fast, rep, tf) = timed_fast(o.tolerance, o.xi, &s, Preconditioning::SparseCholesky)?;
        fast_points.push((n as f64, tf));
        apply_points.push((n as f64, rep.apply_seconds));
        let (td, eu, es) = if n <= o.dense_max {
            let (dense, td) = timed_dense(&s)?;
            dense_points.push((n as f64, td));
            let (eu, es) = relative_errors(&fast, &dense, &s);
            (format!("{td:.2}"), format!("{eu:.1e}"), format!("{es:.1e}"))
        } else {
            ("—".into(), "—".into(), "—".into())
        };
        writeln!(
            out,
            "| {n} | {tf:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} / {:.3} | {} | {:.2} | {:.2} | {:.2} | {:.0} | {td} | {eu} | {es} |",
            rep.far_field_setup,
            rep.near_field_setup,
            rep.factorisation_seconds,
            rep.iteration_seconds,
            rep.iteration_far_field_seconds,
            rep.iteration_near_field_seconds,
            rep.krylov.iterations,
            1e3 * rep.apply_seconds,
            1e3 * rep.apply_fft_seconds,
            rep.apply_seconds / rep.apply_fft_seconds,
            peak_rss_mb()
        )?;
    }
    let large: Vec<(f64, f64)> = fast_points.iter().copied().filter(|p| p.0 >= 1000.0).collect();
    if large.len() >= 2 {
        writeln!(out, "\nfast solve time ∝ N^{:.2} (least squares over N ≥ 1000)", fitted_exponent(&large))?;
    }
    if let Some(&(n, td)) = dense_points.iter().find(|d| fast_points.iter().any(|f| f.0 == d.0 && f.1 < d.1)) {
        let tf = fast_points.iter().find(|f| f.0 == n).map(|f| f.1).unwrap_or(f64::NAN);
        writeln!(
            out,
            "fast beats dense from the smallest N measured with both where it does: N = {n} ({:.1}× faster)",
            td / tf
        )?;
    }
    // ---- error against time
    let mut err_time_u = Vec::new();
    let mut err_time_s = Vec::new();
    let mut err_tol_u = Vec::new();
    let mut err_tol_s = Vec::new();
    if let Some(n) = o.accuracy_n {
        let s = random_sheared(n, o.area_fraction, 3)?;
        let (dense, td) = timed_dense(&s)?;
        writeln!(
            out,
            "\n## Error against time: N = {n}, c = {}, shear, against dense SD ({td:.1} s)\n",
            o.area_fraction
        )?;
        out.push_str("| tolerance | error U | error S | fast solve (s, best of 3) | one M∞ apply (ms, mean) | its FFTs (ms) | mesh | iterations |\n|---|---|---|---|---|---|---|---|\n");
        for k in 2..=8 {
            let tol = 10f64.powi(-k);
            // best of three: single solves of a few ms are at the mercy of the machine
            let (fast, rep, mut tf) = timed_fast(tol, o.xi, &s, Preconditioning::SparseCholesky)?;
            for _ in 0..2 {
                tf = tf.min(timed_fast(tol, o.xi, &s, Preconditioning::SparseCholesky)?.2);
            }
            let (eu, es) = relative_errors(&fast, &dense, &s);
            err_time_u.push((tf, eu));
            err_time_s.push((tf, es));
            err_tol_u.push((tol, eu));
            err_tol_s.push((tol, es));
            writeln!(
                out,
                "| {tol:.0e} | {eu:.1e} | {es:.1e} | {tf:.3} | {:.2} | {:.2} | {}² | {} |",
                1e3 * rep.apply_seconds,
                1e3 * rep.apply_fft_seconds,
                rep.mesh[0],
                rep.krylov.iterations
            )?;
        }
    }
    // ---- hard case
    if let Some(n) = o.hard_n {
        let (lat, pos) = seed(&SeedOptions::new(n, 0.7, 2))?;
        let (pos, smallest, below) = squeeze_close_pairs(&lat, pos, &mut Rng::seed_from_u64(5))?;
        let s = sheared(lat, pos)?;
        writeln!(
            out,
            "\n## Hard case: N = {n}, c = 0.7, smallest gap {smallest:.1e} a, {below} gaps below 1e-4 a, tol {:.0e}\n",
            o.tolerance
        )?;
        out.push_str(
            "| preconditioner | iterations | converged | factorisation (s) | GMRES (s) |\n|---|---|---|---|---|\n",
        );
        for (name, p) in [
            ("sparse Cholesky of S", Preconditioning::SparseCholesky),
            ("block Jacobi of S", Preconditioning::BlockJacobi),
            ("none", Preconditioning::None),
        ] {
            match timed_fast(o.tolerance, o.xi, &s, p) {
                Ok((_, rep, _)) => writeln!(
                    out,
                    "| {name} | {} | yes | {:.3} | {:.3} |",
                    rep.krylov.iterations, rep.factorisation_seconds, rep.iteration_seconds
                )?,
                Err(e) => writeln!(out, "| {name} | — | no: {e} | — | — |")?,
            }
        }
    }
    // ---- plots
    if let Some(dir) = &o.plot_dir {
        let e = |err: Box<dyn std::error::Error>| anyhow::anyhow!("plotting: {err}");
        if !fast_points.is_empty() {
            plots::log_log_plot(
                &dir.join("scaling.png"),
                &format!("Full FTS solve with lubrication, c = {}, tol {:.0e}", o.area_fraction, o.tolerance),
                "N",
                "wall time (s)",
                &[("fast solve", fast_points), ("dense solve", dense_points), ("one far-field apply", apply_points)],
                plots::Legend::LowerRight,
            )
            .map_err(e)?;
        }
        if !err_time_u.is_empty() {
            plots::log_log_plot(
                &dir.join("error_vs_time.png"),
                &format!("Error against dense SD, N = {}", o.accuracy_n.unwrap_or(0)),
                "fast solve time (s)",
                "relative error",
                &[("velocities", err_time_u), ("stresslets", err_time_s)],
                plots::Legend::UpperRight,
            )
            .map_err(e)?;
            let diag: Vec<(f64, f64)> = err_tol_u.iter().map(|p| (p.0, p.0)).collect();
            plots::log_log_plot(
                &dir.join("error_vs_tolerance.png"),
                &format!("Achieved against requested error, N = {}", o.accuracy_n.unwrap_or(0)),
                "tolerance",
                "relative error",
                &[("velocities", err_tol_u), ("stresslets", err_tol_s), ("error = tolerance", diag)],
                plots::Legend::UpperLeft,
            )
            .map_err(e)?;
        }
    }
    Ok(out)
}

/// CPU time of this process so far (user + system, s; `getrusage`): all its threads, so a run
/// on one thread gives its own cost and a parallel one the total it paid.
fn process_cpu_seconds() -> f64 {
    // SAFETY: `getrusage` writes the struct it is given and nothing else.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
        return f64::NAN;
    }
    let s = |t: libc::timeval| t.tv_sec as f64 + 1e-6 * t.tv_usec as f64;
    s(u.ru_utime) + s(u.ru_stime)
}

/// One row of `bench --run`: a variant of the fast solver's plan.
struct RunVariant {
    name: &'static str,
    reuse: bool,
    warm: WarmStart,
    near_reuse: bool,
    /// End steps at the output times of the scene (as `monolayer-sd run` does) and, with
    /// `Some(true)`, reset the plan there (as it also does).
    outputs: Option<bool>,
}

/// `monolayer-sd bench --run SCENE [--strain S]`: the scene's time stepping (its cell, flow,
/// contact model and step control; no outputs) over the first `strain` (default: the scene's
/// `run.strain`), timed by phase per evaluation. With the environment variable
/// `MONOLAYER_BENCH_RUN_SHORT=run` only the variant `monolayer-sd run` uses; with it set
/// otherwise, only the linearly extrapolated variants are run (the
/// near field rebuilt every evaluation; kept within a skin, the default; the
/// default with its steps ending at the scene's output times, and also with the plan reset
/// there, both as `monolayer-sd run` does). A fast scene is otherwise run eight times side by
/// side in
/// this process: the far field built afresh for every evaluation with cold GMRES starts (the
/// work of a one-off `prepare`), then the plan reused (far field updated, neighbour list within
/// its skin) with cold starts, with the previous configuration's far-field forces, with their
/// linear extrapolation and the near field rebuilt every evaluation, with linear
/// extrapolation and the near field's pair list and symbolic factorisation kept (the default),
/// the default with steps ending at output times, and also reset there (the difference is what
/// a run pays for `--resume`'s bit-identity), and with quadratic extrapolation. Strain per hour is measured over the stretch run
/// and extrapolated to strain 10 at that rate.
pub fn bench_run(scene: &Path, strain: Option<f64>) -> anyhow::Result<String> {
    let sc = Scene::from_path(scene)?;
    let Some(settings) = sc.run else {
        anyhow::bail!("{}: the scene has no [run] table", scene.display());
    };
    let strain = strain.unwrap_or(settings.strain);
    anyhow::ensure!(strain.is_finite() && strain > 0.0, "--strain must be positive and finite, got {strain}");
    let cell = match (&sc.cell, sc.suspension.domain()) {
        (Some(r), _) => Cell::Reproducing(r.clone()),
        (None, Domain::Unbounded) => Cell::Unbounded,
        (None, Domain::Periodic(_)) => anyhow::bail!("{}: a run needs domain.kind = \"reproducing\"", scene.display()),
    };
    let hydro = sc.hydrodynamics.clone();
    hydro.check_cost(&sc.suspension).map_err(|e| e.under("hydrodynamics"))?;
    let mut out = String::new();
    // the two-body table is decoded once a process: not in the first variant's times
    let _ = monolayer_sd::twobody::resistance_scalars(2.5);
    writeln!(
        out,
        "## Run: {} — N = {}, {}, to strain {strain}\n",
        scene.display(),
        sc.suspension.len(),
        hydro.describe()
    )?;
    out.push_str("| plan | evaluations | steps | GMRES iterations / solve | neighbour-list builds (far / near) | symbolic factorisations | far-field set-up (ms/eval) | near-field set-up (ms/eval) | factorisation (ms/eval) | GMRES (ms/eval) | rest of solve (ms/eval) | rest of step (ms/eval) | wall per evaluation (ms) | strain / hour | strain 10 (h, extrapolated) | evaluations / strain | solves / strain | solves / evaluation | events | rejected | CPU s per sphere-strain |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let one = |solver: &dyn HydrodynamicSolver,
               name: &str,
               outputs: Option<bool>,
               out: &mut String|
     -> anyhow::Result<()> {
        let lcp = match hydro.method {
            Method::Dense => LcpMethod::Dense,
            Method::Fast => LcpMethod::Iterative(hydro.fast.tolerance / 3.0),
        };
        let mut sim = Simulation::new(solver, sc.suspension.clone(), cell.clone(), settings.step)?
            .with_contact(sc.contact, lcp)?;
        if let Some(b) = sc.brownian {
            sim = sim.with_brownian(b, hydro.lubrication)?;
        }
        let g = sim.rate();
        let t_end = strain / g;
        let t0 = Instant::now();
        let cpu0 = process_cpu_seconds();
        let every = settings.cadence.output_every / g;
        let mut next_output = if outputs.is_some() { every } else { f64::INFINITY };
        while sim.state.time < t_end * (1.0 - 1e-12) {
            let bound = t_end.min(next_output);
            sim.step(bound - sim.state.time)?;
            if sim.state.time >= next_output * (1.0 - 1e-12) {
                if outputs == Some(true) {
                    // as `monolayer-sd run` at every output time: warm starts, lists, kept stage dropped
                    sim.reset_plan();
                }
                next_output += every;
            }
        }
        let wall = t0.elapsed().as_secs_f64();
        let cpu = process_cpu_seconds() - cpu0;
        let t = sim.plan_timings();
        let ev = sim.state.evaluations.max(1) as f64;
        let per = |x: f64| 1e3 * x / ev;
        let hydro_total = t.far_field_setup + t.near_field_setup + t.factorisation + t.iterations + t.solve_other;
        let rate = strain / wall * 3600.0;
        writeln!(
            out,
            "| {name} | {} | {} | {:.1} | {} / {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {:.2} | {:.0} | {:.0} | {:.2} | {} | {} | {:.4} |",
            sim.state.evaluations,
            sim.state.steps,
            t.krylov_iterations as f64 / t.solves.max(1) as f64,
            t.neighbour_list_builds,
            t.near_list_builds,
            t.schur_symbolic_builds,
            per(t.far_field_setup),
            per(t.near_field_setup),
            per(t.factorisation),
            per(t.iterations),
            per(t.solve_other),
            per(wall - hydro_total),
            per(wall),
            rate,
            10.0 / rate,
            sim.state.evaluations as f64 / strain,
            sim.state.solves as f64 / strain,
            sim.state.solves as f64 / ev,
            sim.state.events,
            sim.state.rejected,
            cpu / (sim.state.positions.len() as f64 * strain)
        )?;
        Ok(())
    };
    match hydro.method {
        Method::Dense => one(hydro.build().as_ref(), "dense (prepared afresh)", None, &mut out)?,
        Method::Fast => {
            let short = std::env::var("MONOLAYER_BENCH_RUN_SHORT").ok();
            let only_default = short.is_some();
            let as_run_only = short.as_deref() == Some("run");
            for v in [
                RunVariant {
                    name: "afresh each evaluation, cold start",
                    reuse: false,
                    warm: WarmStart::Cold,
                    near_reuse: false,
                    outputs: None,
                },
                RunVariant {
                    name: "reused, cold start",
                    reuse: true,
                    warm: WarmStart::Cold,
                    near_reuse: true,
                    outputs: None,
                },
                RunVariant {
                    name: "reused, previous λ",
                    reuse: true,
                    warm: WarmStart::Previous,
                    near_reuse: true,
                    outputs: None,
                },
                RunVariant {
                    name: "reused far field, linearly extrapolated λ, near field rebuilt",
                    reuse: true,
                    warm: WarmStart::Linear,
                    near_reuse: false,
                    outputs: None,
                },
                RunVariant {
                    name: "reused, linearly extrapolated λ, near field within a skin (default)",
                    reuse: true,
                    warm: WarmStart::Linear,
                    near_reuse: true,
                    outputs: None,
                },
                RunVariant {
                    name: "default, steps ending at output times",
                    reuse: true,
                    warm: WarmStart::Linear,
                    near_reuse: true,
                    outputs: Some(false),
                },
                RunVariant {
                    name: "default, plan reset at every output time (as `run` does)",
                    reuse: true,
                    warm: WarmStart::Linear,
                    near_reuse: true,
                    outputs: Some(true),
                },
                RunVariant {
                    name: "reused, quadratically extrapolated λ",
                    reuse: true,
                    warm: WarmStart::Quadratic,
                    near_reuse: true,
                    outputs: None,
                },
            ]
            .into_iter()
            .filter(|v| !only_default || v.warm == WarmStart::Linear)
            .filter(|v| !as_run_only || v.outputs == Some(true))
            {
                let mut f = FastSolver::from_settings(hydro.fast)
                    .with_warm_start(v.warm)
                    .with_reuse(v.reuse)
                    .with_near_field_reuse(v.near_reuse);
                if let Some(p) = hydro.lubrication {
                    f = f.with_lubrication(p);
                }
                one(&f, v.name, v.outputs, &mut out)?;
            }
        }
    }
    writeln!(
        out,
        "\nEvaluations and hydrodynamic solves per unit strain (a contact problem costs solves within an evaluation), \
         events (steps cut to land a pair on contact or the gap floor), rejected trial steps, and the process's CPU time \
         (user + system, all threads) per sphere and unit strain.\n\nPer evaluation: the solver plan's phases (set-ups, factorisation, GMRES iterations, the rest of the solves), \
         the rest of the step (suspension checks, pair searches of the integrator, contact); wall time over the \
         evaluations of the stretch. Strain 10 extrapolated at the measured strain per hour."
    )?;
    Ok(out)
}
