//! A run: time stepping to a target strain with outputs at a fixed strain cadence, checkpoints,
//! and an exact restart — the driver that ties a [`Simulation`] to its [`Output`]s.
//!
//! The driver owns the time loop and nothing else: it advances the simulation to each output
//! time (steps are cut to land on them), turns the state there into a [`Sample`] (particle
//! stress and flow response from [`crate::rheology`]), hands it to every output, and every
//! `checkpoint_every` outputs writes a [`Checkpoint`] atomically. A resumed run restores the
//! dynamical state, the samples so far and each output's mark, so it reproduces the
//! uninterrupted run bit for bit.

use crate::contact::resolve::ContactForces;
use crate::contact::stress::contacts_per_particle;
use crate::contact::ContactModel;
use crate::dynamics::{Cell, Simulation, State, StepControl};
use crate::error::InputError;
use crate::flow::LinearFlow;
use crate::lattice::Lattice;
use crate::output::{
    hash_file_range, write_atomically, BrownianSample, ContactSample, Fnv64, Frame, Output, RunRecord, Sample,
    SolverSegment,
};
use crate::rheology::{flow_response, particle_stress};
use crate::sector::InPlaneTensor;
use crate::solver::{HydrodynamicSolver, Solution};
use crate::system::Suspension;
use anyhow::{bail, Context};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// How a call of [`Run::run`] ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// The run reached its target strain and every output is finished (`summary.json` written).
    Finished {
        /// Wall time of this call (s).
        wall_seconds: f64,
    },
    /// A stop was requested ([`Run::stop_when`]): the run ended after its current step and
    /// wrote the checkpoint of the last output time passed; [`Run::resume`] continues it bit
    /// for bit from there.
    Interrupted {
        /// Outputs written (the checkpoint's `outputs_done`).
        outputs_done: u64,
        /// The strain reached (at that output).
        strain: f64,
        /// Wall time of this call (s).
        wall_seconds: f64,
    },
}

/// When a run writes (strain units: the flow's rate scale times time).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OutputCadence {
    /// Strain between samples (scene key `run.output_every`); default 0.1.
    pub output_every: f64,
    /// Samples between checkpoints (`run.checkpoint_every`); default 10.
    pub checkpoint_every: u64,
}

impl Default for OutputCadence {
    fn default() -> Self {
        Self { output_every: 0.1, checkpoint_every: 10 }
    }
}

impl OutputCadence {
    /// Checks: `output_every` positive and finite, `checkpoint_every` at least 1.
    pub fn new(output_every: f64, checkpoint_every: u64) -> Result<Self, InputError> {
        if !(output_every.is_finite() && output_every > 0.0) {
            return Err(InputError::new("output_every", format!("must be positive and finite, got {output_every}")));
        }
        if checkpoint_every == 0 {
            return Err(InputError::new("checkpoint_every", "must be at least 1"));
        }
        Ok(Self { output_every, checkpoint_every })
    }
}

/// Most outputs a run may write (`run.strain / run.output_every`): 10⁵.
pub const MAX_OUTPUTS: u64 = 100_000;

/// Most steps a run may need at the least (`run.strain / run.max_step`): 10⁸, beyond what any
/// run finishes (days at the cheapest step of a few spheres).
pub const MAX_LEAST_STEPS: f64 = 1e8;

/// Everything a run is told (scene table `[run]`), resolved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSettings {
    /// Total strain `G t` to simulate (`run.strain`).
    pub strain: f64,
    /// Output and checkpoint cadence.
    pub cadence: OutputCadence,
    /// Time-step control.
    pub step: StepControl,
    /// Which optional files [`Run::add_standard_outputs`] writes.
    pub files: RunFiles,
}

/// The optional files of a run directory (`[run] trajectory`, `[run] plots`): both on by
/// default. A study that keeps its finished points in the repository turns them off: the time
/// series, summary and microstructure are what its report and readers need, and a trajectory
/// is ~50 KB per unit strain at N = 100.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunFiles {
    /// `trajectory.xyz` (positions at every output time).
    pub trajectory: bool,
    /// The PNG plots (viscosity, normal stresses, snapshot, pair distribution).
    pub plots: bool,
}

impl Default for RunFiles {
    fn default() -> Self {
        Self { trajectory: true, plots: true }
    }
}

impl RunSettings {
    /// Checks the strain (positive and finite); the parts are checked by their own constructors.
    pub fn new(strain: f64, cadence: OutputCadence, step: StepControl) -> Result<Self, InputError> {
        if !(strain.is_finite() && strain > 0.0) {
            return Err(InputError::new("strain", format!("must be positive and finite, got {strain}")));
        }
        if cadence.output_every > strain {
            return Err(InputError::new(
                "output_every",
                format!(
                    "= {} is more than the whole run (strain = {strain}): no output would fall inside it; at most the strain",
                    cadence.output_every
                ),
            ));
        }
        let outputs = (strain / cadence.output_every).ceil();
        if outputs > MAX_OUTPUTS as f64 {
            return Err(InputError::new(
                "output_every",
                format!(
                    "= {} over strain {strain} gives {outputs:e} outputs, more than {MAX_OUTPUTS} (every sample is kept in memory and in each checkpoint, a trajectory frame each)",
                    cadence.output_every
                ),
            ));
        }
        let least = strain / step.max_step;
        if least > MAX_LEAST_STEPS {
            return Err(InputError::new(
                "strain",
                format!(
                    "= {strain} needs at least {least:e} steps of max_step = {}, more than {MAX_LEAST_STEPS:e}: a run that cannot finish",
                    step.max_step
                ),
            ));
        }
        Ok(Self { strain, cadence, step, files: RunFiles::default() })
    }
}

/// Where a run stands at an output time: what its checkpoint there holds.
struct OutputTime {
    state: State,
    outputs_done: u64,
    /// Samples recorded before this output time.
    samples: usize,
    /// One [`Output::mark`] per output.
    marks: Vec<u64>,
}

/// CPU time of this process so far (user + system, s), from `getrusage(RUSAGE_SELF)`; NaN if
/// the call fails.
pub fn process_cpu_seconds() -> f64 {
    // SAFETY: getrusage writes into the zeroed struct we own; no other memory is touched
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
        return f64::NAN;
    }
    let t = |v: libc::timeval| v.tv_sec as f64 + 1e-6 * v.tv_usec as f64;
    t(u.ru_utime) + t(u.ru_stime)
}

/// What a restart needs: the dynamical state, how far the outputs got (and where each output
/// file then ended), the samples so far, and a fingerprint of the scene.
#[derive(Serialize, Deserialize)]
pub struct Checkpoint {
    /// The dynamical state.
    pub state: State,
    /// Samples written.
    pub outputs_done: u64,
    /// One [`Output::mark`] per output, in the order they were added.
    pub marks: Vec<u64>,
    /// The samples so far (for the summary and plots at the end).
    pub samples: Vec<Sample>,
    /// Fingerprint of the scene the run was started from.
    pub scene_digest: String,
    /// What the checkpoint vouches for in each output file, one per output in the order of
    /// `marks` (`None`: the output keeps no file whose mark is a length).
    pub files: Vec<Option<FileMark>>,
    /// The solver of every stretch of the run so far (the last is the one in use).
    pub solvers: Vec<SolverSegment>,
    /// FNV-1a 64 ([`Fnv64`]) of this checkpoint's JSON written with `checksum` empty.
    pub checksum: String,
}

/// The part of an output file a checkpoint vouches for: its first `bytes` bytes, and their hash.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FileMark {
    /// The file's name in the run directory.
    pub file: String,
    /// Bytes the file held at the checkpoint (the output's mark).
    pub bytes: u64,
    /// FNV-1a 64 of those bytes, 16 hex digits.
    pub fnv1a64: String,
}

impl Checkpoint {
    /// The checksum of this checkpoint: FNV-1a 64 of its JSON with `checksum` empty.
    pub fn compute_checksum(&self) -> anyhow::Result<String> {
        let mut body = serde_json::to_value(self)?;
        body["checksum"] = serde_json::Value::String(String::new());
        let mut h = Fnv64::default();
        h.update(serde_json::to_string(&body)?.as_bytes());
        Ok(h.hex())
    }
}

/// A fingerprint of a scene text (FNV-1a, 64 bit): refuses resuming a run with another scene
/// (not cryptographic).
pub fn digest(text: &str) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

/// The time loop of one run with its outputs.
///
/// ```
/// use monolayer_sd::prelude::*;
/// // a pair of spheres in simple shear in free space, to strain 1 with a sample every 0.25
/// // (and one at the start)
/// let shear = LinearFlow::four_roll(0.0, 1.0)?;
/// let x = vec![[-3.0, 0.5], [3.0, -0.5]];
/// let pair = Suspension::new(1.0, 1.0, x, vec![], vec![], Domain::Unbounded, shear, HydrodynamicLevel::FTS)?;
/// let solver = DenseSolver::new();
/// let settings = RunSettings::new(1.0, OutputCadence::new(0.25, 10)?, StepControl::default())?;
/// let mut run = Run::new(&solver, pair, Cell::Unbounded, settings)?;
/// run.start()?;
/// run.run_to_end()?;
/// let strains: Vec<f64> = run.samples().iter().map(|s| s.strain).collect();
/// assert_eq!(strains, [0.0, 0.25, 0.5, 0.75, 1.0]);
/// // the flow is odd in x and so is the pair: it stays symmetric about the origin while the
/// // upper sphere is carried downstream (+x) and the lower one upstream
/// let p = &run.simulation().state.positions;
/// assert!((p[0][0] + p[1][0]).abs() < 1e-9 && (p[0][1] + p[1][1]).abs() < 1e-9);
/// assert!((p[0][0] - (-3.0 + 0.5)).abs() < 0.05, "{:?}", p[0]);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Run<'a> {
    sim: Simulation<'a>,
    method: &'static str,
    settings: RunSettings,
    radius: f64,
    viscosity: f64,
    flow: LinearFlow,
    forces: Vec<[f64; 2]>,
    outputs: Vec<Box<dyn Output + 'a>>,
    samples: Vec<Sample>,
    outputs_done: u64,
    checkpoint: Option<(PathBuf, String)>,
    progress: bool,
    solvers: Vec<SolverSegment>,
    allow_change: bool,
    /// Per output: the bytes hashed so far and their running hash.
    hashed: Vec<(u64, Fnv64)>,
    /// Callers watching the samples (not outputs: no file, nothing in the checkpoint).
    observers: Vec<Observer<'a>>,
    /// Set from outside (a signal handler) to stop after the current step with a checkpoint.
    stop: Option<Arc<AtomicBool>>,
    /// What `summary.json` records of where the run came from.
    provenance: Option<serde_json::Value>,
}

/// A caller's view of a run at every output time: it sees the sample and the configuration, and
/// returns `false` to stop the run there (the run then ends with [`Stopped`]).
pub type Observer<'a> = Box<dyn FnMut(&Sample, &Frame) -> bool + 'a>;

/// The error a run ends with when an [`Observer`] asked it to stop (downcast an
/// `anyhow::Error` to tell it from a failure). Outputs keep what they wrote; the checkpoint is
/// the last one taken, so `--resume` continues from there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the run was stopped by its observer at output {output}")]
pub struct Stopped {
    /// The index of the output at which the observer asked to stop.
    pub output: u64,
}

impl<'a> Run<'a> {
    /// A run of `suspension` in `cell` solved by `solver` (smooth spheres; see
    /// [`Self::from_simulation`] for any simulation, e.g. with contact).
    pub fn new(
        solver: &'a dyn HydrodynamicSolver,
        suspension: Suspension,
        cell: Cell,
        settings: RunSettings,
    ) -> Result<Self, InputError> {
        Ok(Self::from_simulation(Simulation::new(solver, suspension, cell, settings.step)?, settings))
    }

    /// A run of a prepared simulation to `settings.strain` (its step control is the
    /// simulation's own; `settings.step` is not used here).
    pub fn from_simulation(sim: Simulation<'a>, settings: RunSettings) -> Self {
        let s = sim.initial_suspension();
        let (radius, viscosity, flow, forces) = (s.radius(), s.viscosity(), *s.flow(), s.forces().to_vec());
        let method = sim.solver_name();
        Self {
            method,
            sim,
            settings,
            radius,
            viscosity,
            flow,
            forces,
            outputs: Vec::new(),
            samples: Vec::new(),
            outputs_done: 0,
            checkpoint: None,
            progress: false,
            solvers: vec![SolverSegment { from_output: 0, method: method.to_string(), settings: method.to_string() }],
            allow_change: false,
            hashed: Vec::new(),
            observers: Vec::new(),
            stop: None,
            provenance: None,
        }
    }

    /// A stop request: when `flag` is set (e.g. by a signal handler), [`Self::run`] ends after
    /// the step under way, writes the checkpoint of the output time the current interval began
    /// at and returns [`Outcome::Interrupted`]. The checkpoint sits at an output time like every
    /// other, so a resume redoes the interrupted interval and reproduces the uninterrupted run
    /// bit for bit; the delay is at most one step (the work lost at most one output interval).
    pub fn stop_when(&mut self, flag: Arc<AtomicBool>) {
        self.stop = Some(flag);
    }

    /// Provenance handed to the outputs' [`Output::finish`] (`RunRecord::provenance`; the
    /// summary writes it under `provenance`): e.g. version, git commit, the scene and its hash.
    pub fn set_provenance(&mut self, provenance: serde_json::Value) {
        self.provenance = Some(provenance);
    }

    fn stop_requested(&self) -> bool {
        self.stop.as_ref().is_some_and(|f| f.load(Ordering::SeqCst))
    }

    /// Describes the solver settings that change the numbers (method, tolerance, ξ,
    /// lubrication) for the checkpoint: a resume with other settings is refused unless
    /// [`Self::allow_solver_change`]. Default: the method's name.
    pub fn describe_solver(&mut self, settings: &str) {
        self.solvers.last_mut().expect("one segment at least").settings = settings.to_string();
    }

    /// Lets [`Self::resume`] continue with solver settings other than the checkpoint's, recording
    /// the change (the summary lists every stretch).
    pub fn allow_solver_change(&mut self, allow: bool) {
        self.allow_change = allow;
    }

    /// Adds an output (they are called in the order added).
    pub fn add_output(&mut self, output: Box<dyn Output + 'a>) {
        self.outputs.push(output);
    }

    /// The standard outputs of a run directory `dir`: `timeseries.csv`, `trajectory.xyz` (unless
    /// [`RunFiles::trajectory`] is off), the PNG plots (unless [`RunFiles::plots`] is off), the
    /// microstructure (`microstructure.json`, `pair_distribution.csv` and, with the plots,
    /// `.png`; contacts at the simulation's roughness height), for Brownian runs
    /// `self_diffusion.csv` (from the equilibration time on), and `summary.json` last (its
    /// presence marks a finished run), with checkpoints in `checkpoint.json` stamped with
    /// `scene_digest`.
    pub fn add_standard_outputs(&mut self, dir: &Path, scene_digest: &str) {
        use crate::brownian::motion::DEFAULT_EQUILIBRATION;
        use crate::output::diffusion::SelfDiffusion;
        use crate::output::microstructure::Microstructure;
        use crate::output::{plots::RunPlots, summary::Summary, timeseries::TimeSeries, trajectory::Trajectory};
        let series = dir.join("timeseries.csv");
        if self.sim.thermal().is_some() {
            self.add_output(Box::new(TimeSeries::with_brownian(&series)));
        } else {
            self.add_output(Box::new(TimeSeries::new(&series)));
        }
        let files = self.settings.files;
        if files.trajectory {
            self.add_output(Box::new(Trajectory::new(&dir.join("trajectory.xyz"))));
        }
        if files.plots {
            self.add_output(Box::new(RunPlots::new(dir)));
        }
        self.add_output(Box::new(Microstructure::new(dir, self.sim.contact().roughness()).with_plot(files.plots)));
        if let Some(th) = self.sim.thermal() {
            let from = th.settings.equilibration.unwrap_or(DEFAULT_EQUILIBRATION * self.settings.strain);
            self.add_output(Box::new(SelfDiffusion::new(dir, self.radius, from / self.sim.rate())));
        }
        self.add_output(Box::new(Summary::new(&dir.join("summary.json"))));
        self.checkpoint_to(&dir.join("checkpoint.json"), scene_digest);
    }

    /// Adds an observer, called after the outputs at every output time (e.g. a Python callback
    /// or an iterator of states). Observers are not outputs: a resume need not have the same ones.
    pub fn observe(&mut self, observer: Observer<'a>) {
        self.observers.push(observer);
    }

    /// Writes checkpoints to `path`, stamped with the fingerprint `scene_digest`.
    pub fn checkpoint_to(&mut self, path: &Path, scene_digest: &str) {
        self.checkpoint = Some((path.to_path_buf(), scene_digest.to_string()));
    }

    /// Shows a progress bar on a terminal (never in CI).
    pub fn show_progress(&mut self, on: bool) {
        self.progress = on;
    }

    /// The simulation.
    pub fn simulation(&self) -> &Simulation<'a> {
        &self.sim
    }

    /// The samples taken so far.
    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    fn sample(
        &self,
        sol: &Solution,
        contacts: &ContactForces,
        brownian: Option<InPlaneTensor>,
        lattice: Option<&Lattice>,
        state: &State,
        min_gap: f64,
    ) -> anyhow::Result<Sample> {
        let a = self.radius;
        let g = self.sim.rate();
        let n = state.positions.len();
        let rough = !matches!(self.sim.contact(), ContactModel::None);
        let (stress, response, contact, brownian) = match lattice {
            Some(l) => {
                let moments: Vec<([f64; 2], [f64; 2])> =
                    state.positions.iter().zip(&self.forces).map(|(x, f)| (*x, *f)).collect();
                let c = n as f64 * std::f64::consts::PI * a * a / l.area();
                let e = self.flow.strain_rate();
                let cs = contacts.stress(l.area());
                let mut st = particle_stress(&sol.stresslets, &moments, l.area());
                st.xx += cs.xx;
                st.xy += cs.xy;
                st.yy += cs.yy;
                st.zz += cs.zz;
                let contact =
                    rough.then(|| ContactSample { stress: cs, response: flow_response(&cs, &e, self.viscosity, a, c) });
                let brownian = brownian.map(|b| {
                    let bs = b.scaled(1.0 / l.area());
                    st.xx += bs.xx;
                    st.xy += bs.xy;
                    st.yy += bs.yy;
                    st.zz += bs.zz;
                    BrownianSample { stress: bs, response: flow_response(&bs, &e, self.viscosity, a, c) }
                });
                (Some(st), flow_response(&st, &e, self.viscosity, a, c), contact, brownian)
            }
            None => (None, None, None, None),
        };
        // global and mean local ψ₆, lengths in radii (not computed in free space)
        let (psi6, psi6_local) = match lattice {
            Some(l) => {
                let pos: Vec<[f64; 2]> = state.positions.iter().map(|p| [p[0] / a, p[1] / a]).collect();
                let order = crate::structure::bond_order(&l.scaled(1.0 / a), &pos)?;
                (order.global, order.mean_local)
            }
            None => (0.0, 0.0),
        };
        Ok(Sample {
            step: state.steps,
            time: state.time,
            strain: state.time * g,
            stress,
            response,
            min_gap: min_gap / a,
            overlaps: state.overlaps,
            contact,
            contacts_per_particle: if rough { contacts_per_particle(&contacts.lambda, n, 0.0) } else { 0.0 },
            brownian,
            collective: self.sim.collective_at(&state.positions, state.time)?,
            psi6,
            psi6_local,
        })
    }

    fn record(&mut self, sample: Sample, state: &State, lattice: Option<&Lattice>) -> anyhow::Result<()> {
        let displacements = (!state.displacements.is_empty()).then_some(state.displacements.as_slice());
        let frame = Frame { positions: &state.positions, lattice, radius: self.radius, displacements };
        for o in &mut self.outputs {
            o.write(&sample, &frame)?;
        }
        let mut go_on = true;
        for watch in &mut self.observers {
            go_on &= watch(&sample, &frame);
        }
        self.samples.push(sample);
        if go_on {
            Ok(())
        } else {
            Err(Stopped { output: self.outputs_done }.into())
        }
    }

    fn write_checkpoint(&mut self) -> anyhow::Result<()> {
        if self.checkpoint.is_none() {
            return Ok(());
        }
        let marks = self.outputs.iter_mut().map(|o| o.mark()).collect::<anyhow::Result<Vec<u64>>>()?;
        let at = OutputTime {
            state: self.sim.state.clone(),
            outputs_done: self.outputs_done,
            samples: self.samples.len(),
            marks,
        };
        self.write_checkpoint_at(at)
    }

    /// Where the outputs stand at this output time, without syncing them: the byte length of
    /// every file output (its [`Output::mark`] by that trait's contract), the mark of the others.
    fn output_time(&mut self, state: &State) -> anyhow::Result<OutputTime> {
        let mut marks = Vec::with_capacity(self.outputs.len());
        for o in &mut self.outputs {
            marks.push(match o.file() {
                Some(p) => {
                    std::fs::metadata(p).with_context(|| format!("reading the length of {}", p.display()))?.len()
                }
                None => o.mark()?,
            });
        }
        Ok(OutputTime { state: state.clone(), outputs_done: self.outputs_done, samples: self.samples.len(), marks })
    }

    /// Writes the checkpoint of the output time `at` (the current one, or the last one passed
    /// when a stop request cuts an interval short): the output files are synced first, and
    /// the checkpoint vouches for their first `at.marks` bytes only.
    fn write_checkpoint_at(&mut self, at: OutputTime) -> anyhow::Result<()> {
        let Some((path, digest)) = self.checkpoint.clone() else { return Ok(()) };
        // a resumed run starts from the state alone: so does this one from here
        self.sim.reset_plan();
        for o in &mut self.outputs {
            o.mark()?;
        }
        let marks = at.marks;
        self.hashed.resize(self.outputs.len(), (0, Fnv64::default()));
        let mut files = Vec::with_capacity(marks.len());
        for ((o, &m), (done, hash)) in self.outputs.iter().zip(&marks).zip(&mut self.hashed) {
            let Some(p) = o.file() else {
                files.push(None);
                continue;
            };
            if m < *done {
                (*done, *hash) = (0, Fnv64::default());
            }
            hash_file_range(p, *done, m, hash)?;
            *done = m;
            let file = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            files.push(Some(FileMark { file, bytes: m, fnv1a64: hash.hex() }));
        }
        let mut ck = Checkpoint {
            state: at.state,
            outputs_done: at.outputs_done,
            marks,
            samples: self.samples[..at.samples].to_vec(),
            scene_digest: digest,
            files,
            solvers: self.solvers.clone(),
            checksum: String::new(),
        };
        ck.checksum = ck.compute_checksum()?;
        write_atomically(&path, serde_json::to_string(&ck)?.as_bytes())
            .with_context(|| format!("writing {}", path.display()))
    }

    /// Starts every output afresh.
    pub fn start(&mut self) -> anyhow::Result<()> {
        for o in &mut self.outputs {
            o.start()?;
        }
        Ok(())
    }

    /// Restores the run from the checkpoint set by [`Self::checkpoint_to`], refusing — and
    /// naming what disagrees — a checkpoint whose checksum fails, one made for another scene,
    /// another set of outputs or (unless [`Self::allow_solver_change`]) other solver settings,
    /// and output files that no longer hold the bytes it vouches for (never padding them).
    pub fn resume(&mut self) -> anyhow::Result<()> {
        let Some((path, digest)) = self.checkpoint.clone() else {
            bail!("resume needs a checkpoint path (checkpoint_to)");
        };
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
        let ck: Checkpoint = serde_json::from_str(&text).with_context(|| {
            format!("{} is not a valid checkpoint (of this version: it needs files, solvers, checksum)", path.display())
        })?;
        let sum = ck.compute_checksum()?;
        if sum != ck.checksum {
            bail!(
                "{}: checksum {} does not match its contents ({sum}): the checkpoint was edited or corrupted; refusing to resume",
                path.display(),
                ck.checksum
            );
        }
        if ck.scene_digest != digest {
            bail!("{} was written for a different scene file; refusing to resume", path.display());
        }
        if ck.marks.len() != self.outputs.len() {
            bail!(
                "{} holds {} output marks but this run has {} outputs; refusing to resume",
                path.display(),
                ck.marks.len(),
                self.outputs.len()
            );
        }
        if ck.files.len() != ck.marks.len() || ck.samples.len() as u64 != ck.outputs_done {
            bail!(
                "{}: {} file marks, {} marks, {} samples for {} outputs do not agree; refusing to resume",
                path.display(),
                ck.files.len(),
                ck.marks.len(),
                ck.samples.len(),
                ck.outputs_done
            );
        }
        let last = ck
            .solvers
            .last()
            .ok_or_else(|| anyhow::anyhow!("{}: names no solver; refusing to resume", path.display()))?;
        let now = self.solvers.last().expect("one segment at least").clone();
        let mut solvers = ck.solvers.clone();
        if last.settings != now.settings {
            if !self.allow_change {
                bail!(
                    "{} was written by the solver `{}` but this run asks for `{}`; refusing to resume a run with \
                     another method or tolerance (pass --allow-change to continue with the new one; the summary then records the change)",
                    path.display(),
                    last.settings,
                    now.settings
                );
            }
            solvers.push(SolverSegment { from_output: ck.outputs_done, ..now });
        }
        let mut hashed = Vec::with_capacity(self.outputs.len());
        for (i, (o, m)) in self.outputs.iter().zip(&ck.marks).enumerate() {
            match (o.file(), &ck.files[i]) {
                (Some(p), Some(fm)) => {
                    let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                    if fm.file != name || fm.bytes != *m {
                        bail!(
                            "{}: output {i} is {name} with mark {m}, but the checkpoint vouches for {} ({} bytes); refusing to resume",
                            path.display(), fm.file, fm.bytes
                        );
                    }
                    let mut h = Fnv64::default();
                    hash_file_range(p, 0, *m, &mut h).with_context(|| {
                        format!(
                            "{} vouches for the first {m} bytes of {}; refusing to resume",
                            path.display(),
                            p.display()
                        )
                    })?;
                    if h.hex() != fm.fnv1a64 {
                        bail!(
                            "{}: its first {m} bytes hash to {} but {} vouches for {}: the file was changed after the checkpoint; refusing to resume",
                            p.display(), h.hex(), path.display(), fm.fnv1a64
                        );
                    }
                    hashed.push((*m, h));
                }
                (None, None) => hashed.push((0, Fnv64::default())),
                _ => bail!(
                    "{}: output {i} does not match the checkpoint's file marks; refusing to resume",
                    path.display()
                ),
            }
        }
        for (o, m) in self.outputs.iter_mut().zip(&ck.marks) {
            o.resume(*m)?;
        }
        self.hashed = hashed;
        self.solvers = solvers;
        self.sim.state = ck.state;
        self.outputs_done = ck.outputs_done;
        self.samples = ck.samples;
        Ok(())
    }

    /// Runs to the target strain (from where [`Self::start`] or [`Self::resume`] left it) and
    /// finishes every output. Returns the wall time of this call (s). A stop request
    /// ([`Self::stop_when`]) is an error here; use [`Self::run`] to tell it apart.
    pub fn run_to_end(&mut self) -> anyhow::Result<f64> {
        match self.run()? {
            Outcome::Finished { wall_seconds } => Ok(wall_seconds),
            Outcome::Interrupted { strain, .. } => {
                bail!("the run was stopped at strain {strain} (a checkpoint was written; resume to continue)")
            }
        }
    }

    /// Runs to the target strain, or until a stop is requested ([`Self::stop_when`]): then
    /// the run is checkpointed at the last output time passed and [`Outcome::Interrupted`]
    /// returned.
    pub fn run(&mut self) -> anyhow::Result<Outcome> {
        let g = self.sim.rate();
        let every = self.settings.cadence.output_every / g;
        let t_end = self.settings.strain / g;
        let n_out = ((t_end / every - 1e-9).ceil() as u64).max(1);
        let ck_every = self.settings.cadence.checkpoint_every;
        let bar = (self.progress
            && std::io::IsTerminal::is_terminal(&std::io::stderr())
            && std::env::var_os("CI").is_none())
        .then(|| {
            let b = indicatif::ProgressBar::new(n_out);
            b.set_style(
                indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} outputs  strain {msg}  eta {eta}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b
        });
        let t_wall = Instant::now();
        let (cpu_start, from_strain) = (process_cpu_seconds(), self.sim.state.time * g);
        while self.outputs_done <= n_out {
            // a stop request is honoured at an output time (before the final one), where a
            // checkpoint holds everything a resume needs: the state there, the samples before
            let stop = self.outputs_done < n_out && self.stop_requested();
            // a stop (signal) may checkpoint at any output time, and a resumed run starts from
            // the state alone: so every run starts its solver plan afresh at every output time
            // (its GMRES warm starts and neighbour lists then never depend on where it was
            // resumed); the contact problem's warm start is part of the state and carried on
            self.sim.reset_plan();
            if self.outputs_done % ck_every == 0 || stop {
                self.write_checkpoint()?;
            }
            if stop {
                if let Some(b) = bar {
                    b.finish_and_clear();
                }
                return Ok(Outcome::Interrupted {
                    outputs_done: self.outputs_done,
                    strain: self.sim.state.time * g,
                    wall_seconds: t_wall.elapsed().as_secs_f64(),
                });
            }
            // the state is at an output time: the next step's start evaluation is that output
            let state_now = self.sim.state.clone();
            // a stop request between the steps of this interval checkpoints here
            let here = if self.checkpoint.is_some() && self.outputs_done < n_out {
                Some(self.output_time(&state_now)?)
            } else {
                None
            };
            if self.outputs_done == n_out {
                let ev = self.sim.evaluation_now()?;
                let lat = self.sim.lattice_now();
                let gap = self.sim.smallest_gap_now();
                let brownian = self.sim.brownian_stress_now()?;
                let sample = self.sample(&ev.solution, &ev.contacts, brownian, lat.as_ref(), &state_now, gap)?;
                self.record(sample, &state_now, lat.as_ref())?;
                break;
            }
            let mut first = true;
            let t_next = ((self.outputs_done + 1) as f64 * every).min(t_end);
            let inside = |t: f64| t < t_next * (1.0 - 1e-12) - 1e-300;
            // a Brownian run's sample is the interval's first step with the Brownian stress
            // averaged over the interval's steps (weighted by their durations): recorded at
            // the interval's end
            let brownian_run = self.sim.thermal().is_some();
            let mut held: Option<crate::dynamics::StepReport> = None;
            let mut brownian_sum = (InPlaneTensor::default(), 0.0);
            while inside(self.sim.state.time) {
                let rep = self.sim.step(t_next - self.sim.state.time)?;
                if let Some(b) = &rep.brownian_stress {
                    let (sum, dt) = &mut brownian_sum;
                    sum.xx += rep.dt * b.xx;
                    sum.xy += rep.dt * b.xy;
                    sum.yy += rep.dt * b.yy;
                    sum.zz += rep.dt * b.zz;
                    *dt += rep.dt;
                }
                if first && brownian_run {
                    held = Some(rep);
                    first = false;
                } else if first {
                    let sample = self.sample(
                        &rep.start,
                        &rep.contacts,
                        rep.brownian_stress,
                        rep.lattice.as_ref(),
                        &state_now,
                        rep.min_gap,
                    )?;
                    self.record(sample, &state_now, rep.lattice.as_ref())?;
                    first = false;
                }
                if inside(self.sim.state.time) && self.stop_requested() {
                    // honoured within one step (at the interval's end, by the output time):
                    // the checkpoint of the output time this interval began at, from which a
                    // resume redoes the interval bit for bit
                    if let Some(at) = here {
                        self.write_checkpoint_at(at)?;
                    }
                    if let Some(b) = bar {
                        b.finish_and_clear();
                    }
                    return Ok(Outcome::Interrupted {
                        outputs_done: self.outputs_done,
                        strain: state_now.time * g,
                        wall_seconds: t_wall.elapsed().as_secs_f64(),
                    });
                }
            }
            if let Some(rep) = held {
                let (sum, dt) = brownian_sum;
                let mean = rep.brownian_stress.map(|b| if dt > 0.0 { sum.scaled(1.0 / dt) } else { b });
                let sample =
                    self.sample(&rep.start, &rep.contacts, mean, rep.lattice.as_ref(), &state_now, rep.min_gap)?;
                self.record(sample, &state_now, rep.lattice.as_ref())?;
            }
            self.outputs_done += 1;
            if let Some(b) = &bar {
                b.set_position(self.outputs_done);
                b.set_message(format!("{:.3}", self.sim.state.time * g));
            }
        }
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        let wall = t_wall.elapsed().as_secs_f64();
        let lattice = self.sim.lattice_now();
        let state = &self.sim.state;
        let record = RunRecord {
            samples: &self.samples,
            last: Frame {
                positions: &state.positions,
                lattice: lattice.as_ref(),
                radius: self.radius,
                displacements: (!state.displacements.is_empty()).then_some(state.displacements.as_slice()),
            },
            steps: state.steps,
            rejected_steps: state.rejected,
            overlaps_resolved: state.overlaps,
            contact_projections: state.projections,
            events: state.events,
            forced_steps: state.forced,
            evaluations: state.evaluations,
            solves: state.solves,
            wall_seconds: wall,
            cpu_seconds: process_cpu_seconds() - cpu_start,
            from_strain,
            method: self.method,
            solvers: &self.solvers,
            gap_floor: self.sim.control().min_gap,
            provenance: self.provenance.as_ref(),
        };
        for o in &mut self.outputs {
            o.finish(&record)?;
        }
        Ok(Outcome::Finished { wall_seconds: wall })
    }
}
