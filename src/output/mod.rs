//! Outputs: what a solve or a run writes, and how (atomically, resumably).
//!
//! A run's outputs are objects implementing [`Output`] (after lumol's output design: each
//! writer is set up once, writes one [`Sample`] at every output time, and is finished once with
//! the whole [`RunRecord`]); the run driver ([`crate::run::Run`]) owns them and knows none of
//! their formats. The rows are kept in memory by the driver (and in the checkpoint), so the
//! summary and the plots are made from the same numbers the time series holds, never re-parsed.
//!
//! * [`timeseries::TimeSeries`] — `timeseries.csv`, one row per sample;
//! * [`trajectory::Trajectory`] — `trajectory.xyz`, extended XYZ frames (OVITO);
//! * [`summary::Summary`] — `summary.json`, averages over the steady window;
//! * [`plots::RunPlots`] — `viscosity.png`, `normal_stress.png`, `snapshot.png`;
//! * [`microstructure::Microstructure`] — `microstructure.json`, `pair_distribution.csv`,
//!   `pair_distribution.png` over the steady window (per-sample counts in the sidecar
//!   `microstructure.samples`);
//! * [`diffusion::SelfDiffusion`] — `self_diffusion.csv` of Brownian runs: mean-square
//!   displacements and the self intermediate scattering function against the lag time (the
//!   per-sample displacements in the sidecar `self_diffusion.samples`);
//! * [`solve::SolveOutput`] — the JSON of one `solve`.

pub mod diffusion;
pub mod microstructure;
pub mod plots;
pub mod solve;
pub mod summary;
pub mod timeseries;
pub mod trajectory;

use crate::lattice::Lattice;
use crate::rheology::FlowResponse;
use crate::sector::InPlaneTensor;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

pub use solve::SolveOutput;

/// One observation of a run at an output time (physical units of the scene).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Accepted steps so far.
    pub step: u64,
    /// Time (1/rate units).
    pub time: f64,
    /// Strain `G t`.
    pub strain: f64,
    /// Particle stress `Σᵖ` (force/length; `None` in free space).
    pub stress: Option<InPlaneTensor>,
    /// Viscosity and normal stress differences of `stress` (`None` in free space or without strain).
    pub response: Option<FlowResponse>,
    /// Smallest surface gap `r − 2a`, in radii (`+∞` with no pair: `timeseries.csv` leaves
    /// it empty).
    pub min_gap: f64,
    /// Overlapping pairs resolved by separation so far.
    pub overlaps: u64,
    /// The contact part of the stress (rough spheres; `None` for smooth ones or in free space).
    #[serde(default)]
    pub contact: Option<ContactSample>,
    /// Mean number of load-bearing contacts per particle `2N_c/N` (0 for smooth spheres).
    #[serde(default)]
    pub contacts_per_particle: f64,
    /// The Brownian part of the stress (Brownian runs at FTS; `None` otherwise).
    #[serde(default)]
    pub brownian: Option<BrownianSample>,
    /// Brownian runs without flow: `H(k)` and `S(k)` of the configuration on the cell's
    /// shortest wavevectors ([`crate::brownian::collective`]; `None` otherwise).
    #[serde(default)]
    pub collective: Option<Vec<crate::brownian::collective::CollectivePoint>>,
    /// Global six-fold bond-orientational order `|⟨ψ₆⟩| = |(1/N) Σⱼ ψ₆ⱼ|` of the configuration
    /// ([`crate::structure::bond_order`], neighbours within `1.3 d_hex`): 1 for a hexagonal
    /// crystal, `O(N^{-1/2})` without orientational order; 0 in free space (not computed: no
    /// area fraction for the neighbour cutoff).
    #[serde(default)]
    pub psi6: f64,
    /// Mean local six-fold order `(1/N) Σⱼ |ψ₆ⱼ|` ([`crate::structure::BondOrder::mean_local`],
    /// the same neighbours): ≈ 0.4–0.6 in a dense liquid of disks, towards 1 where every disk sits
    /// in a hexagonal crystallite, whatever the crystallites' orientations; 0 in free space.
    #[serde(default)]
    pub psi6_local: f64,
}

/// The contact part of a sample: `Σᶜ = −(1/A) Σ_pairs sym(r ⊗ F)` and its flow response (the
/// hydrodynamic part is the total minus this).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactSample {
    /// Contact stress (force/length).
    pub stress: InPlaneTensor,
    /// Its viscosity and normal stress differences (same normalisation as the total).
    pub response: Option<FlowResponse>,
}

/// The Brownian part of a sample: `Σᴮ = (1/A) Σ_α S_B,α`, `S_B = −kT ∇·(R_SU R_FU⁻¹)`
/// ([`crate::brownian::stress`]: every step's random-finite-difference estimate from the
/// drift's solves, unbiased and noisy, averaged over the output interval the sample starts,
/// weighted by the steps' durations; the final sample has one estimate), and its flow response.
/// It is part of the total; the hydrodynamic part is the total minus the contact and the
/// Brownian parts.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BrownianSample {
    /// Brownian stress (force/length).
    pub stress: InPlaneTensor,
    /// Its viscosity and normal stress differences (same normalisation as the total).
    pub response: Option<FlowResponse>,
}

/// The configuration at a sample (what a trajectory frame or a snapshot draws).
pub struct Frame<'a> {
    /// Centres (length).
    pub positions: &'a [[f64; 2]],
    /// The cell at that time (`None` in free space).
    pub lattice: Option<&'a Lattice>,
    /// Sphere radius (length).
    pub radius: f64,
    /// Brownian runs: the displacements since time 0 relative to the flow's advection
    /// ([`crate::dynamics::State::displacements`], length); `None` otherwise.
    pub displacements: Option<&'a [[f64; 2]]>,
}

/// What a finished run hands to its outputs' [`Output::finish`].
pub struct RunRecord<'a> {
    /// Every sample of the run, resumed parts included.
    pub samples: &'a [Sample],
    /// The final configuration.
    pub last: Frame<'a>,
    /// Accepted steps.
    pub steps: u64,
    /// Rejected trial steps.
    pub rejected_steps: u64,
    /// Overlapping pairs resolved by separation.
    pub overlaps_resolved: u64,
    /// Hard contact: held pairs projected back to the roughness height after a step's drift.
    pub contact_projections: u64,
    /// Trial steps cut to land a pair on the gap floor (contact events).
    pub events: u64,
    /// Steps accepted at the smallest step above tolerance.
    pub forced_steps: u64,
    /// Hydrodynamic evaluations (right-hand sides) of the run (resumed parts included).
    pub evaluations: u64,
    /// Hydrodynamic solves of the run (resumed parts included; several per evaluation when a
    /// contact problem is solved).
    pub solves: u64,
    /// Wall time of this process's part of the run (s).
    pub wall_seconds: f64,
    /// CPU time (user + system, every thread) of this process's part of the run (s).
    pub cpu_seconds: f64,
    /// The strain this process's part of the run started from (0, or where it resumed).
    pub from_strain: f64,
    /// The solver's name (of the last stretch, see `solvers`).
    pub method: &'a str,
    /// Every stretch of the run with its solver (one unless a resume allowed a change).
    pub solvers: &'a [SolverSegment],
    /// The gap (radii) below which pairs are held or separated (`StepControl::min_gap`).
    pub gap_floor: f64,
    /// Where the run came from (version, git commit, the scene and its hash, …), as the
    /// driver was told it ([`crate::run::Run::set_provenance`]); the summary adds the threads
    /// and the wall time.
    pub provenance: Option<&'a serde_json::Value>,
}

/// A writer of run outputs.
pub trait Output {
    /// Starts a fresh run (creates the file, writes any header).
    fn start(&mut self) -> anyhow::Result<()>;
    /// Continues after a checkpoint: `mark` is what [`Output::mark`] returned when it was taken
    /// (e.g. the bytes of a file then); anything written after it is discarded.
    fn resume(&mut self, mark: u64) -> anyhow::Result<()>;
    /// Writes one sample and its configuration.
    fn write(&mut self, sample: &Sample, frame: &Frame) -> anyhow::Result<()>;
    /// Makes what was written durable and returns the mark a checkpoint stores.
    fn mark(&mut self) -> anyhow::Result<u64>;
    /// Called once at the end of the run.
    fn finish(&mut self, run: &RunRecord) -> anyhow::Result<()>;
    /// The file this output appends to, if its [`Output::mark`] is a byte length of it: a
    /// checkpoint then keeps the hash of those bytes, and a resume verifies it before
    /// [`Output::resume`]. Default: none.
    fn file(&self) -> Option<&Path> {
        None
    }
}

/// One stretch of a run solved with the same solver settings (a resume with `--allow-change`
/// starts a new one).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolverSegment {
    /// Outputs written before this stretch began.
    pub from_output: u64,
    /// The method's name (`"dense"`, `"fast"`).
    pub method: String,
    /// The settings that change the numbers (method, tolerance, ξ, lubrication), as text.
    pub settings: String,
}

/// An I/O error that names the path it concerns (`"{path}: {error}"`), of the same kind.
pub fn named(path: &Path, e: std::io::Error) -> std::io::Error {
    std::io::Error::new(e.kind(), format!("{}: {e}", path.display()))
}

fn kind_of(m: &std::fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = m.file_type();
    if t.is_dir() {
        "a directory"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_fifo() {
        "a named pipe"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// The regular file an output at `path` is to be written to: symbolic links are followed to
/// their target (so a link is written through, not replaced), a missing file is fine (it will
/// be created), and anything else — a directory, a device, a pipe — is refused with an error
/// naming it.
pub fn output_target(path: &Path) -> std::io::Result<std::path::PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = std::fs::read_link(&p).map_err(|e| named(&p, e))?;
                p = if link.is_absolute() { link } else { p.parent().unwrap_or(Path::new(".")).join(link) };
            }
            Ok(m) if m.is_file() => return Ok(p),
            Ok(m) => {
                let via = if p != path { format!(" (the target of {})", path.display()) } else { String::new() };
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!(
                        "{}{via} is {}, not a regular file; refusing to write an output onto it",
                        p.display(),
                        kind_of(&m)
                    ),
                ));
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(p),
            Err(e) => return Err(named(&p, e)),
        }
    }
    Err(std::io::Error::other(format!("{}: too many levels of symbolic links", path.display())))
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory as the target,
/// flushed and synced, then renamed over it, so a crash never leaves a half-written file. A
/// symbolic link is written through (its target is replaced, the link kept); a directory or a
/// device is refused ([`output_target`]); the temporary file is removed on every failure; every
/// error names the path.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let target = output_target(path)?;
    let dir = target.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    let k = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = dir.join(format!(".{name}.tmp{}-{k}", std::process::id()));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp).map_err(|e| named(&tmp, e))?;
        f.write_all(bytes).map_err(|e| named(&tmp, e))?;
        f.sync_all().map_err(|e| named(&tmp, e))?;
        drop(f);
        std::fs::rename(&tmp, &target).map_err(|e| named(&target, e))
    };
    let r = write();
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}

/// FNV-1a, 64 bit: the hash checkpoints keep of the files they vouch for and of themselves. It
/// catches edits, truncation and corruption; it is not a defence against a forger.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fnv64(u64);

impl Default for Fnv64 {
    fn default() -> Self {
        Self(0xcbf29ce484222325)
    }
}

impl Fnv64 {
    /// Feeds bytes.
    pub fn update(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= *b as u64;
            self.0 = self.0.wrapping_mul(0x100000001b3);
        }
    }
    /// The hash so far, as 16 hex digits.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// Feeds bytes `from..to` of the file at `path` to `hash`; fails, naming the file, when it
/// holds fewer than `to` bytes.
pub fn hash_file_range(path: &Path, from: u64, to: u64, hash: &mut Fnv64) -> std::io::Result<()> {
    use std::io::{Read, Seek};
    let mut f = std::fs::File::open(path).map_err(|e| named(path, e))?;
    let len = f.metadata().map_err(|e| named(path, e))?.len();
    if len < to {
        return Err(std::io::Error::new(
            std::io::ErrorKind::UnexpectedEof,
            format!("{}: holds {len} bytes, fewer than the {to} expected", path.display()),
        ));
    }
    f.seek(std::io::SeekFrom::Start(from)).map_err(|e| named(path, e))?;
    let mut left = to - from;
    let mut buf = vec![0u8; 1 << 16];
    while left > 0 {
        let k = (left as usize).min(buf.len());
        f.read_exact(&mut buf[..k]).map_err(|e| named(path, e))?;
        hash.update(&buf[..k]);
        left -= k as u64;
    }
    Ok(())
}

/// An append-only output file that can be cut back to a checkpointed length.
pub(crate) struct AppendFile {
    path: std::path::PathBuf,
    file: Option<std::fs::File>,
}

impl AppendFile {
    pub(crate) fn new(path: &Path) -> Self {
        Self { path: path.to_path_buf(), file: None }
    }

    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    pub(crate) fn create(&mut self) -> anyhow::Result<&mut std::fs::File> {
        use anyhow::Context;
        // refuse a directory or a device; a symbolic link is written through
        output_target(&self.path)?;
        let f = std::fs::File::create(&self.path).with_context(|| format!("creating {}", self.path.display()))?;
        Ok(self.file.insert(f))
    }

    /// Reopens the file to continue after a checkpoint that vouched for its first `len` bytes
    /// (the caller has checked their hash): never pads a file shorter than `len`.
    pub(crate) fn reopen_at(&mut self, len: u64) -> anyhow::Result<()> {
        use anyhow::Context;
        use std::io::Seek;
        output_target(&self.path)?;
        let mut f = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&self.path)
            .with_context(|| format!("opening {} to resume", self.path.display()))?;
        let have = f.metadata().with_context(|| format!("reading the length of {}", self.path.display()))?.len();
        if have < len {
            anyhow::bail!(
                "{} holds {have} bytes but the checkpoint vouches for {len}; refusing to resume (it would have to be padded)",
                self.path.display()
            );
        }
        f.set_len(len).with_context(|| format!("cutting {} back to its checkpoint", self.path.display()))?;
        f.seek(std::io::SeekFrom::End(0)).with_context(|| format!("seeking in {}", self.path.display()))?;
        self.file = Some(f);
        Ok(())
    }

    pub(crate) fn file(&mut self) -> anyhow::Result<&mut std::fs::File> {
        let path = self.path.display().to_string();
        self.file.as_mut().ok_or_else(|| anyhow::anyhow!("{path} was written before it was started"))
    }

    /// Writes `bytes` and flushes, naming the file on failure.
    pub(crate) fn write_all(&mut self, bytes: &[u8]) -> anyhow::Result<()> {
        use anyhow::Context;
        let path = self.path.clone();
        let f = self.file()?;
        f.write_all(bytes).and_then(|_| f.flush()).with_context(|| format!("writing {}", path.display()))
    }

    pub(crate) fn sync_len(&mut self) -> anyhow::Result<u64> {
        use anyhow::Context;
        let path = self.path.clone();
        let f = self.file()?;
        f.sync_all().with_context(|| format!("syncing {}", path.display()))?;
        Ok(f.metadata().with_context(|| format!("reading the length of {}", path.display()))?.len())
    }
}
