//! The `monolayer-sd` command line: argument parsing and the commands, assembled from the
//! library's parts (scene → settings → solver → run → outputs). Nothing here does physics.

/// `eprintln!` that ignores a failing stderr (a note is never worth a panic).
macro_rules! note {
    ($($t:tt)*) => {{
        let _ = std::io::Write::write_fmt(&mut std::io::stderr(), format_args!("{}\n", format_args!($($t)*)));
    }};
}

mod bench;
mod lattice_report;
mod lock;
mod report;
mod run;
mod sweep;

use anyhow::Context;
use bench::{bench, bench_run, BenchOptions};
use clap::{Parser, Subcommand};
use lattice_report::try_lattice_report;
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::output::{write_atomically, SolveOutput};
use monolayer_sd::scene::Scene;
use monolayer_sd::solver::Method;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

#[derive(Parser)]
#[command(name = "monolayer-sd", version, about = "Stokesian Dynamics of a monolayer of spheres in a 2D linear flow")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Solve one scene: velocities, angular velocities and stresslets, as JSON.
    Solve {
        /// The scene file (TOML).
        scene: PathBuf,
        /// Solver method (overrides the scene's `hydrodynamics.method`).
        #[arg(long, value_enum)]
        method: Option<Method>,
        /// Write the JSON here (atomically) instead of to standard output.
        #[arg(long)]
        output: Option<PathBuf>,
    },
    /// Run a scene's [run] table: time stepping with rheology. Writes into OUT: timeseries.csv,
    /// trajectory.xyz, viscosity.png, normal_stress.png, snapshot.png, microstructure.json,
    /// pair_distribution.csv/.png (with the per-sample microstructure.samples), for Brownian
    /// runs self_diffusion.csv (with self_diffusion.samples), checkpoint.json, and summary.json
    /// last (its presence marks a finished run).
    Run {
        /// The scene file (TOML) with a [run] table.
        scene: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Continue from OUT/checkpoint.json.
        #[arg(long)]
        resume: bool,
        /// Solver method (overrides the scene's `hydrodynamics.method`).
        #[arg(long, value_enum)]
        method: Option<Method>,
        /// With --resume: continue even if the method, tolerance, ξ or lubrication differ from
        /// the checkpoint's (otherwise refused); summary.json records every change.
        #[arg(long, requires = "resume")]
        allow_change: bool,
        /// Start afresh in an OUT that holds a run (checkpoint.json or summary.json), replacing
        /// it (otherwise refused: continue it with --resume).
        #[arg(long, conflicts_with = "resume")]
        overwrite: bool,
        /// Threads (default: RAYON_NUM_THREADS, else SLURM_CPUS_PER_TASK, else one per core;
        /// at most 4 per core).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Run a sweep: one run per point of a sweep file (a base scene and axes of values). Writes
    /// DIR/manifest.json and DIR/points/NAME/{scene.toml, params.json, run outputs}; completed
    /// points (summary.json present) are skipped, interrupted ones resumed. SIGTERM/SIGINT: the
    /// running points checkpoint, exit code 75.
    Sweep {
        /// The sweep file (TOML; docs/studies.md).
        sweep: PathBuf,
        /// The sweep directory.
        #[arg(long, required_unless_present = "dry_run")]
        out: Option<PathBuf>,
        /// Points run at once (each gets threads/jobs threads; default: one point per thread,
        /// each on one thread, docs/performance.md "Threads"); with --emit slurm the array
        /// throttle %K.
        #[arg(long)]
        jobs: Option<usize>,
        /// Threads in all (default: RAYON_NUM_THREADS, else SLURM_CPUS_PER_TASK, else the
        /// cores); with --emit, the CPUs of one task.
        #[arg(long)]
        threads: Option<usize>,
        /// Validate every point, print the point count and a cost estimate; write nothing.
        #[arg(long)]
        dry_run: bool,
        /// With --dry-run: no probe runs (no estimate).
        #[arg(long)]
        no_estimate: bool,
        /// With --out: print the study's state (points done, remaining; CPU-hours spent and
        /// the estimate of what remains, calibrated per contact model on the finished points)
        /// and exit; nothing runs or is written.
        #[arg(long, requires = "out")]
        status: bool,
        /// Write cluster files instead of running: `slurm` (sweep.slurm, an array job) or `row`
        /// (workflow.toml for glotzerlab's row); both with run_point.sh.
        #[arg(long, value_enum)]
        emit: Option<sweep::Emit>,
        /// Start at most this many points in this invocation (the rest stay for the next).
        #[arg(long)]
        max_points: Option<usize>,
        /// Run only these points, in this order (names as in DIR/points, comma-separated, e.g.
        /// `p012,p013`); the others are left as they are for a later invocation.
        #[arg(long, value_delimiter = ',')]
        points: Option<Vec<String>>,
        /// With --emit: wall-time limit of one task (Slurm format, e.g. 24:00:00); overrides
        /// the sweep file's [slurm] time.
        #[arg(long)]
        time: Option<String>,
    },
    /// Gather a sweep directory's finished points into report.csv, report.md and plots
    /// (averaged over the seed axis, with standard errors); prints the Markdown table.
    Report {
        /// The sweep directory.
        dir: PathBuf,
        /// Where to write (default DIR/report).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Time full resistance solves (fast vs dense) on random monolayers and print a table.
    Bench {
        /// Particle numbers of the scaling table (comma-separated; `--sizes` alone skips it).
        #[arg(long, value_delimiter = ',', num_args = 0.., default_values_t = vec![100usize, 1000, 10000])]
        sizes: Vec<usize>,
        /// Area fraction.
        #[arg(long, default_value_t = 0.4)]
        area_fraction: f64,
        /// Fast-solver tolerance of the scaling table and the hard case.
        #[arg(long, default_value_t = 1e-4)]
        tolerance: f64,
        /// Largest N of the scaling table also solved densely.
        #[arg(long, default_value_t = 500)]
        dense_max: usize,
        /// Also sweep tolerances 1e-2 … 1e-8 at this N against the dense reference.
        #[arg(long)]
        accuracy: Option<usize>,
        /// Also run the hard case (c = 0.7, gaps down to 1e-6 a) at this N, with and without
        /// the preconditioner.
        #[arg(long)]
        hard: Option<usize>,
        /// Write scaling.png, error_vs_time.png and error_vs_tolerance.png into this directory.
        #[arg(long)]
        plots: Option<PathBuf>,
        /// Ewald splitting parameter ξ (1/a) of every fast solve of the tables (default: the
        /// far field's rule, 0.35 √(c/0.4)).
        #[arg(long)]
        xi: Option<f64>,
        /// Instead: time this scene's run (time stepping, no outputs) by phase per evaluation,
        /// the fast solver's plan reused and not (the other tables are skipped).
        #[arg(long, value_name = "SCENE")]
        run: Option<PathBuf>,
        /// With --run: the strain to run to (default: the scene's run.strain).
        #[arg(long, requires = "run")]
        strain: Option<f64>,
    },
    /// Print the reproducing periodic cell of a flow: basis, period, map, worst image spacing.
    Lattice {
        /// Four-roll parameter λ (L = rate·[[0,1],[λ,0]]); or give --gradient.
        #[arg(long, allow_hyphen_values = true)]
        lambda: Option<f64>,
        /// Rate G of the four-roll flow.
        #[arg(long, default_value_t = 1.0)]
        rate: f64,
        /// Velocity gradient as four numbers L_xx,L_xy,L_yx,L_yy.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        gradient: Option<Vec<f64>>,
        /// Cell area (length²).
        #[arg(long, default_value_t = 1.0)]
        area: f64,
    },
}

/// Signals closer together than this (ms) are one stop request: Slurm sends SIGTERM to every
/// process of a job (the batch shell, `run_point.sh`, the run) and the scripts forward what
/// they get, so one scancel or time limit reaches the run two or three times within
/// milliseconds.
pub const SIGNAL_WINDOW_MS: u64 = 2000;

/// Monotonic clock in ms (`clock_gettime(CLOCK_MONOTONIC)`, async-signal-safe), at least 1.
fn monotonic_ms() -> u64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes into the timespec we own
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut t) };
    (t.tv_sec as u64).saturating_mul(1000).saturating_add(t.tv_nsec as u64 / 1_000_000).max(1)
}

/// A flag set by SIGTERM, SIGINT or SIGUSR1 (Slurm's warning before the time limit). Every
/// such signal within [`SIGNAL_WINDOW_MS`] of the first is the same request; one that comes
/// later ends the process at once (exit 1: a second Ctrl-C, or the time limit's SIGTERM long
/// after the warning's SIGUSR1 when no checkpoint could be reached).
fn stop_flag() -> anyhow::Result<Arc<AtomicBool>> {
    use signal_hook::consts::{SIGINT, SIGTERM, SIGUSR1};
    use std::sync::atomic::{AtomicU64, Ordering};
    let flag = Arc::new(AtomicBool::new(false));
    let first = Arc::new(AtomicU64::new(0));
    for sig in [SIGTERM, SIGINT, SIGUSR1] {
        let (flag, first) = (flag.clone(), first.clone());
        let action = move || {
            let now = monotonic_ms();
            match first.compare_exchange(0, now, Ordering::SeqCst, Ordering::SeqCst) {
                Ok(_) => flag.store(true, Ordering::SeqCst),
                Err(t0) if now.saturating_sub(t0) > SIGNAL_WINDOW_MS => signal_hook::low_level::exit(1),
                Err(_) => {}
            }
        };
        // SAFETY: the action only reads the monotonic clock, touches atomics and calls _exit,
        // all async-signal-safe
        unsafe { signal_hook::low_level::register(sig, action) }.context("installing signal handlers")?;
    }
    Ok(flag)
}

/// The most threads a process runs per core: more only adds switching (and `--threads 100000`
/// would start a hundred thousand threads).
pub const MAX_THREADS_PER_CORE: usize = 4;

/// The threads asked for: `--threads`, else `RAYON_NUM_THREADS` (0 or empty: unset, as rayon
/// reads it), else `SLURM_CPUS_PER_TASK`; `None` when none is given (one per core). Refuses 0,
/// a value that is not a whole number, and more than [`MAX_THREADS_PER_CORE`] per core of this
/// machine, naming where the value came from.
pub fn requested_threads(explicit: Option<usize>) -> anyhow::Result<Option<usize>> {
    let env = |k: &str| -> anyhow::Result<Option<usize>> {
        match std::env::var(k) {
            Ok(v) if v.trim().is_empty() => Ok(None),
            Ok(v) => match v.trim().parse::<usize>() {
                Ok(0) => Ok(None),
                Ok(n) => Ok(Some(n)),
                Err(_) => anyhow::bail!("{k} = {v:?} is not a whole number of threads"),
            },
            Err(std::env::VarError::NotPresent) => Ok(None),
            Err(std::env::VarError::NotUnicode(v)) => anyhow::bail!("{k} = {v:?} is not a whole number of threads"),
        }
    };
    let (n, source) = match explicit {
        Some(0) => anyhow::bail!("--threads must be at least 1"),
        Some(n) => (n, "--threads"),
        None => match env("RAYON_NUM_THREADS")? {
            Some(n) => (n, "RAYON_NUM_THREADS"),
            None => match env("SLURM_CPUS_PER_TASK")? {
                Some(n) => (n, "SLURM_CPUS_PER_TASK"),
                None => return Ok(None),
            },
        },
    };
    let cores = std::thread::available_parallelism().map(|c| c.get()).unwrap_or(1);
    let most = MAX_THREADS_PER_CORE * cores;
    if n > most {
        anyhow::bail!(
            "{source} = {n} threads is more than {MAX_THREADS_PER_CORE} per core of this machine ({cores} cores: at most {most})"
        );
    }
    Ok(Some(n))
}

/// Sets rayon's global pool to [`requested_threads`] (rayon's default, one per core, when
/// none is asked for).
fn configure_threads(threads: Option<usize>) -> anyhow::Result<()> {
    if let Some(n) = requested_threads(threads)? {
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("setting the threads")?;
    }
    Ok(())
}

/// Runs `f` on a worker thread of rayon's global pool (after [`configure_threads`]). Every
/// parallel loop of the solver then starts from inside the pool, where rayon runs it directly;
/// called from the main thread instead, each loop is injected into the pool and the caller
/// sleeps on a futex until it ends. A run makes thousands of such loops per unit strain: at
/// N = 100 with one thread that cost 22 000 context switches and a quarter of the CPU time as
/// system time (`configs/rough_shear.toml` to strain 0.3: 0.18 s system of 0.65 s, against
/// 0.02 s on the pool; docs/performance.md "Runs on the pool"). Same results bit for bit.
fn on_pool<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    rayon::scope(|_| f())
}

fn run() -> anyhow::Result<i32> {
    let cli = Cli::parse();
    match cli.command {
        Command::Solve { scene, method, output } => {
            let sc = Scene::from_path(&scene)?;
            let settings = match method {
                Some(m) => sc.hydrodynamics.clone().with_method(m),
                None => sc.hydrodynamics.clone(),
            };
            settings.check_cost(&sc.suspension).map_err(|e| e.under("hydrodynamics"))?;
            if let Some(p) = &settings.lubrication {
                warn_gap_floor(&sc.suspension, p.min_gap());
            }
            let solver = settings.build();
            let t0 = Instant::now();
            let sol = on_pool(|| solver.solve(&sc.suspension))?;
            let out = SolveOutput::new(&sc.suspension, &sol, solver.name(), t0.elapsed().as_secs_f64());
            let json = serde_json::to_string_pretty(&out)?;
            match output {
                Some(path) => {
                    write_atomically(&path, json.as_bytes()).context("writing the solution")?;
                    note!("wrote {}", path.display());
                }
                None => print_stdout(&json)?,
            }
        }
        Command::Run { scene, out, resume, method, allow_change, overwrite, threads } => {
            configure_threads(threads)?;
            let stop = stop_flag()?;
            let opts = run::RunOptions {
                out_dir: out.clone(),
                resume,
                progress: true,
                method,
                allow_change,
                stop: Some(stop),
                overwrite,
            };
            match on_pool(|| run::run(&scene, &opts))? {
                run::RunEnd::Finished(summary) => {
                    print_stdout(&summary)?;
                    note!(
                        "wrote {} (timeseries.csv, trajectory.xyz, microstructure.json, pair_distribution.csv, summary.json, PNG plots, checkpoint.json)",
                        out.display()
                    );
                }
                run::RunEnd::Interrupted { strain } => {
                    note!(
                        "stopped by a signal at strain {strain}: checkpoint written to {}; continue with --resume (exit code {})",
                        out.join("checkpoint.json").display(),
                        run::EXIT_INTERRUPTED
                    );
                    return Ok(run::EXIT_INTERRUPTED);
                }
            }
        }
        Command::Sweep { sweep, out, jobs, threads, dry_run, no_estimate, status, emit, max_points, points, time } => {
            let o = sweep::SweepOptions {
                file: sweep,
                out,
                jobs,
                threads,
                dry_run,
                no_estimate,
                status,
                emit,
                max_points,
                points,
                time,
                command_line: std::env::args().collect(),
                stop: stop_flag()?,
            };
            return sweep::sweep(&o);
        }
        Command::Report { dir, out } => {
            let out = out.unwrap_or_else(|| dir.join("report"));
            print_stdout(&report::report(&dir, &out)?)?;
        }
        Command::Bench { run: Some(scene), strain, .. } => print_stdout(&on_pool(|| bench_run(&scene, strain))?)?,
        Command::Bench {
            sizes,
            area_fraction,
            tolerance,
            dense_max,
            accuracy,
            hard,
            plots,
            xi,
            run: None,
            strain: _,
        } => {
            let o = BenchOptions {
                sizes,
                area_fraction,
                tolerance,
                dense_max,
                accuracy_n: accuracy,
                hard_n: hard,
                plot_dir: plots,
                xi,
            };
            print_stdout(&on_pool(|| bench(&o))?)?;
        }
        Command::Lattice { lambda, rate, gradient, area } => {
            let flow = match (lambda, gradient) {
                (Some(l), None) => LinearFlow::four_roll(l, rate)?,
                (None, Some(g)) if g.len() == 4 => LinearFlow::new([[g[0], g[1]], [g[2], g[3]]])?,
                (None, Some(g)) => anyhow::bail!("--gradient needs 4 numbers L_xx,L_xy,L_yx,L_yy, got {}", g.len()),
                _ => anyhow::bail!("give exactly one of --lambda or --gradient"),
            };
            print_stdout(&try_lattice_report(&flow, area)?)?;
        }
    }
    Ok(0)
}

/// Prints `text` and a newline to standard output; a closed pipe or a full disk is an error with
/// a message (exit 2), never a panic.
fn print_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    writeln!(out, "{text}").and_then(|_| out.flush()).context("writing to standard output")
}

/// Warns on stderr when a pair's gap is below the floor `min_gap` (radii), where the
/// lubrication functions are held at their value at the floor.
fn warn_gap_floor(s: &monolayer_sd::system::Suspension, min_gap: f64) {
    let a = s.radius();
    let smallest = monolayer_sd::system::close_pairs(s.domain(), s.positions(), a * (2.0 + min_gap))
        .into_iter()
        .map(|(i, j)| {
            let d = s.separation(i, j);
            (d[0] * d[0] + d[1] * d[1]).sqrt() / a - 2.0
        })
        .fold(f64::INFINITY, f64::min);
    if smallest < min_gap {
        note!(
            "warning: the smallest gap is {smallest:e} radii, below the lubrication floor {min_gap:e}: such pairs are treated as pairs at the floor"
        );
    }
}

/// Exit codes: 0 done; 2 an error (bad input, a failed run: the message says which); 75
/// (`EX_TEMPFAIL`) stopped by a signal after a checkpoint (`run --resume` / `sweep` again
/// continues); 1 a second signal before the checkpoint.
fn main() {
    match run() {
        Ok(0) => {}
        Ok(code) => std::process::exit(code),
        Err(e) => {
            // never panic on a closed or full stderr either
            let _ = std::io::Write::write_fmt(&mut std::io::stderr(), format_args!("error: {e:#}\n"));
            std::process::exit(2);
        }
    }
}
