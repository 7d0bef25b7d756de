//! Scene files (TOML) → a validated [`Suspension`] and typed settings with every default filled
//! ([`HydrodynamicSettings`], [`RunSettings`]). This is the only place that knows the file
//! format: the rest of the library takes the typed values, and each setting is validated once,
//! by its own type's constructor, with this module adding the key path (`hydrodynamics.`,
//! `run.`) to the message.
//!
//! Every table rejects unknown keys (`deny_unknown_fields`), so a misspelt key is an error that
//! names it rather than a silently ignored setting. Lengths and forces are in the user's units;
//! the library converts to radius/viscosity units itself.
//!
//! ```toml
//! [fluid]
//! viscosity = 1.0
//! [particles]
//! radius = 1.0
//! positions = [[-1.05, 0.0], [1.05, 0.0]]   # or: file = "positions.csv"
//! # forces = [[fx, fy], ...]   torques = [tz, ...]   (external; default zero)
//! [domain]
//! kind = "unbounded"          # or "periodic", with lattice = [[b1x, b1y], [b2x, b2y]]
//! [flow]
//! gradient = [[0.0, 1.0], [0.0, 0.0]]   # L_ij = du_i/dx_j; or four_roll = { lambda = 0.0, rate = 1.0 }
//! [hydrodynamics]
//! level = "FTS"               # or "FT"
//! lubrication = false
//! ```

use crate::brownian::motion::{BrownianSettings, Temperature};
use crate::contact::asperity::AsperityLaw;
use crate::contact::{AsperityContact, ContactModel, HardContact};
use crate::dynamics::{Cell, StepControl};
use crate::error::InputError;
use crate::flow::LinearFlow;
use crate::lattice::reproducing::ReproducingLattice;
use crate::lattice::Lattice;
use crate::lubrication::{LubricationParameters, DEFAULT_CUTOFF, DEFAULT_MIN_GAP};
use crate::run::{OutputCadence, RunSettings};
use crate::seeding::{min_gap_for_roughness, seed_in, SeedMethod};
use crate::solver::dense::DenseSettings;
use crate::solver::fast::{FastSettings, DEFAULT_TOLERANCE};
use crate::solver::{HydrodynamicSettings, Method};
use crate::system::Domain;
use crate::system::{HydrodynamicLevel, Suspension};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Most spheres a random start may ask for (`particles.random.n`): 10⁶.
pub const MAX_RANDOM_SPHERES: usize = 1_000_000;

/// The `[fluid]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSection {
    /// Dynamic viscosity μ (force·time/length²).
    pub viscosity: f64,
}

/// The `[particles]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesSection {
    /// Sphere radius `a` (length).
    pub radius: f64,
    /// Centres `[x, y]` (length); exclusive with `file`.
    pub positions: Option<Vec<Vec<f64>>>,
    /// A CSV file of centres, one `x, y` per line (relative to the scene file).
    pub file: Option<PathBuf>,
    /// A random start instead of `positions`/`file` (needs a periodic or reproducing domain).
    pub random: Option<RandomStart>,
    /// External forces `[f_x, f_y]` (force), one per particle; default zero.
    pub forces: Option<Vec<Vec<f64>>>,
    /// External torques `t_z` (force·length), one per particle; default zero.
    pub torques: Option<Vec<f64>>,
}

/// A reproducible random start (`crate::seeding`).
#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields)]
pub struct RandomStart {
    /// Number of spheres.
    pub n: usize,
    /// Area fraction `c = Nπa²/A`, in (0, 0.9): sets the area of a reproducing cell without
    /// `domain.area`; with a fixed lattice or `domain.area` it may be left out, and if given must
    /// agree with the cell (it is never silently ignored).
    pub area_fraction: Option<f64>,
    /// Random seed.
    #[serde(default)]
    pub seed: u64,
    /// `"rsa"` (up to 0.5) or `"compression"` (amorphous, up to 0.8); default by the fraction the
    /// seeding gap widens `c` to ([`SeedMethod::for_seeding`]).
    pub method: Option<SeedMethodName>,
}

/// Seeding method names.
#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum SeedMethodName {
    /// Random sequential addition.
    Rsa,
    /// Force-biased compression.
    Compression,
}

/// Domain kind.
#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum DomainKind {
    /// Free space.
    #[default]
    Unbounded,
    /// Doubly periodic with a fixed, given lattice.
    Periodic,
    /// Doubly periodic in the cell that reproduces itself under the flow (Kraynik–Reinelt,
    /// Lees–Edwards or rotating; `crate::lattice::reproducing`), of area `area` or `Nπa²/c`.
    Reproducing,
}

/// The `[domain]` table.
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct DomainSection {
    /// `"unbounded"` (default) or `"periodic"`.
    #[serde(default)]
    pub kind: DomainKind,
    /// Basis `[[b1x, b1y], [b2x, b2y]]` (length) of a periodic cell.
    pub lattice: Option<Vec<Vec<f64>>>,
    /// Cell area (length²) of a reproducing cell (default from `particles.random`).
    pub area: Option<f64>,
}

/// The four-roll-mill parameters `L = rate·[[0, 1], [lambda, 0]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FourRoll {
    /// λ ∈ [−1, 1]: 1 pure strain, 0 simple shear, −1 pure rotation.
    pub lambda: f64,
    /// G (1/time).
    pub rate: f64,
}

/// The `[flow]` table (no table: quiescent fluid).
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FlowSection {
    /// `L_ij = ∂u_i/∂x_j` (1/time), traceless.
    pub gradient: Option<Vec<Vec<f64>>>,
    /// The four-roll family instead of a gradient.
    pub four_roll: Option<FourRoll>,
}

/// Hydrodynamic level as written in a scene.
#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq, Default)]
pub enum LevelName {
    /// Forces, torques, stresslets.
    #[default]
    FTS,
    /// Forces and torques only.
    FT,
}

/// The `[hydrodynamics]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HydrodynamicsSection {
    /// `"FTS"` (default) or `"FT"`.
    #[serde(default)]
    pub level: LevelName,
    /// Exact two-sphere near field on top of the far field.
    #[serde(default)]
    pub lubrication: bool,
    /// [`LubricationParameters::new`]'s `cutoff` (default [`DEFAULT_CUTOFF`]).
    pub lubrication_cutoff: Option<f64>,
    /// `"dense"` (default) or `"fast"`.
    #[serde(default)]
    pub method: Method,
    /// [`FastSettings::tolerance`] (default [`DEFAULT_TOLERANCE`]).
    pub tolerance: Option<f64>,
    /// [`DenseSettings::ewald_xi`] / [`FastSettings::ewald_xi`] (periodic domains only).
    pub ewald_xi: Option<f64>,
}

impl HydrodynamicsSection {
    /// The table as typed settings, every default filled from the settings types; `domain`
    /// (when known) refuses `ewald_xi` in free space. Errors name the key
    /// (`hydrodynamics.tolerance`). The Python module's `Hydrodynamics` calls this too.
    pub fn resolve(&self, domain: Option<&Domain>) -> Result<HydrodynamicSettings, InputError> {
        let h = self;
        let under = |e: InputError| e.under("hydrodynamics");
        if h.lubrication_cutoff.is_some() && !h.lubrication {
            return Err(InputError::new("hydrodynamics.lubrication_cutoff", "is set but lubrication is off"));
        }
        if h.ewald_xi.is_some() && matches!(domain, Some(Domain::Unbounded)) {
            return Err(InputError::new(
                "hydrodynamics.ewald_xi",
                "is set but the domain is unbounded: free space has no Ewald sum (remove the key)",
            ));
        }
        let lubrication = if h.lubrication {
            Some(
                LubricationParameters::new(h.lubrication_cutoff.unwrap_or(DEFAULT_CUTOFF), DEFAULT_MIN_GAP)
                    .map_err(under)?,
            )
        } else {
            None
        };
        Ok(HydrodynamicSettings {
            method: h.method,
            dense: DenseSettings::new(h.ewald_xi).map_err(under)?,
            fast: FastSettings::new(h.tolerance.unwrap_or(DEFAULT_TOLERANCE), h.ewald_xi).map_err(under)?,
            lubrication,
        })
    }
}

impl Default for HydrodynamicsSection {
    fn default() -> Self {
        Self {
            level: LevelName::FTS,
            lubrication: false,
            lubrication_cutoff: None,
            method: Method::Dense,
            tolerance: None,
            ewald_xi: None,
        }
    }
}

/// The `[run]` table of a time-dependent simulation (`monolayer-sd run`). Strains are the flow's
/// rate scale `G` times time.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// [`RunSettings::strain`].
    pub strain: f64,
    /// [`OutputCadence::output_every`].
    pub output_every: Option<f64>,
    /// [`OutputCadence::checkpoint_every`].
    pub checkpoint_every: Option<u64>,
    /// [`StepControl::max_step`].
    pub max_step: Option<f64>,
    /// [`StepControl::tolerance`].
    pub tolerance: Option<f64>,
    /// [`StepControl::min_step`].
    pub min_step: Option<f64>,
    /// [`StepControl::scheme`] (`"dp54"`, `"bs32"`, `"euler"` or `"midpoint"`).
    pub scheme: Option<crate::dynamics::Scheme>,
    /// [`StepControl::error_norm`] (`"gaps"` or `"positions"`).
    pub error_norm: Option<crate::dynamics::ErrorNorm>,
    /// [`StepControl::max_displacement`] (radii).
    pub max_displacement: Option<f64>,
    /// [`crate::run::RunFiles::trajectory`] (default true).
    pub trajectory: Option<bool>,
    /// [`crate::run::RunFiles::plots`] (default true).
    pub plots: Option<bool>,
    /// Retired (the gap-limited midpoint scheme's setting): rejected with a message naming
    /// `run.tolerance`, which replaces it.
    pub gap_fraction: Option<f64>,
}

/// Contact model names (`[contact] model = ...`).
#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum ContactModelName {
    /// Smooth spheres (default).
    #[default]
    None,
    /// Hard contact at the roughness height.
    Hard,
    /// Compressible asperities.
    Asperity,
}

/// Asperity law names (`[contact] law = ...`).
#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum AsperityLawName {
    /// `g = δ/ξ − 1` (default).
    #[default]
    Hyperbolic,
    /// `g = ((δ/ξ)^p − 1)/p` with `exponent = p`.
    InversePower,
    /// `g = (δ − ξ)/δ`.
    Linear,
}

/// The `[contact]` table (rough spheres; [`crate::contact`]).
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ContactSection {
    /// `"none"` (default), `"hard"` or `"asperity"`.
    #[serde(default)]
    pub model: ContactModelName,
    /// Roughness height `δ/a` (required with a model).
    pub roughness: Option<f64>,
    /// Coulomb friction coefficient `μ ≥ 0` (default 0; `"hard"` and `"asperity"`).
    pub friction: Option<f64>,
    /// Asperity force factor `ff` (asperity model; required there).
    pub force_factor: Option<f64>,
    /// Asperity law (default `"hyperbolic"`).
    pub law: Option<AsperityLawName>,
    /// Exponent of the `"inverse_power"` law.
    pub exponent: Option<f64>,
}

/// The `[brownian]` table (Brownian motion; [`crate::brownian::motion`]).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BrownianSection {
    /// `Pe = 6πμa³γ̇/kT`, `γ̇ = √(2E:E)` of the imposed flow (this or `kt`).
    pub peclet: Option<f64>,
    /// `kT` (force × length; this or `peclet`); without flow the run's time unit (`run.strain`,
    /// `max_step`, `output_every`) is the Brownian time `6πμa³/kT`.
    pub kt: Option<f64>,
    /// Seed of the noise stream (default [`crate::brownian::motion::DEFAULT_SEED`]).
    pub seed: Option<u64>,
}

/// A whole scene file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// `[fluid]`
    pub fluid: FluidSection,
    /// `[particles]`
    pub particles: ParticlesSection,
    /// `[domain]`
    #[serde(default)]
    pub domain: DomainSection,
    /// `[flow]`
    #[serde(default)]
    pub flow: FlowSection,
    /// `[hydrodynamics]`
    #[serde(default)]
    pub hydrodynamics: HydrodynamicsSection,
    /// `[contact]` (rough spheres; default none)
    #[serde(default)]
    pub contact: ContactSection,
    /// `[run]` (only for `monolayer-sd run`)
    pub run: Option<RunSection>,
    /// `[brownian]` (Brownian motion; default off)
    pub brownian: Option<BrownianSection>,
}

/// A parsed and validated scene: the system and its resolved settings.
#[derive(Debug)]
pub struct Scene {
    /// The physical system.
    pub suspension: Suspension,
    /// The `[hydrodynamics]` settings, every default filled.
    pub hydrodynamics: HydrodynamicSettings,
    /// The reproducing cell (physical lengths) when `domain.kind = "reproducing"`.
    pub cell: Option<ReproducingLattice>,
    /// The `[run]` settings, every default filled, if the scene has a `[run]` table.
    pub run: Option<RunSettings>,
    /// The contact model of rough spheres (`[contact]`; default none).
    pub contact: ContactModel,
    /// How the random start was seeded (`particles.random`; `None` for given centres).
    pub seeding: Option<Seeding>,
    /// Brownian motion (`[brownian]`; `None`: deterministic).
    pub brownian: Option<BrownianSettings>,
}

/// How a scene's random start was seeded: the method (given or chosen by
/// [`SeedMethod::for_seeding`]) and the relative gap ([`crate::seeding::min_gap_for_roughness`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Seeding {
    /// The seeding method used.
    pub method: SeedMethod,
    /// Every pair was seeded at centre distance `r ≥ 2a(1 + min_gap)`.
    pub min_gap: f64,
}

impl Seeding {
    /// As JSON, in the scene file's words: `{"method": "rsa" | "compression", "min_gap": …}`.
    pub fn to_json(&self) -> serde_json::Value {
        let method = match self.method {
            SeedMethod::RandomSequentialAddition => "rsa",
            SeedMethod::Compression => "compression",
        };
        serde_json::json!({ "method": method, "min_gap": self.min_gap })
    }
}

/// The largest input file read (bytes): a scene, a sweep file or a positions file. 256 MiB
/// holds the centres of 10⁶ spheres several times over (≈ 40 bytes a line).
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

/// Reads an input file as UTF-8 text, at most [`MAX_INPUT_BYTES`], a leading byte-order mark
/// dropped; refuses devices (`/dev/zero` would never end) and directories. `what` names the
/// file in the error (`scene file`, `particles.file`, ...).
pub fn read_input(path: &Path, what: &str) -> Result<String, InputError> {
    use std::io::Read;
    let what = format!("{what} {}", path.display());
    let fail = |why: String| InputError::new(&what, why);
    let meta = std::fs::metadata(path).map_err(|e| fail(format!("cannot be read: {e}")))?;
    let ft = meta.file_type();
    if ft.is_dir() {
        return Err(fail("is a directory, not a file".into()));
    }
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_char_device() || ft.is_block_device() || ft.is_socket() {
            return Err(fail("is a device or a socket, not a file".into()));
        }
    }
    let too_big = || fail(format!("is larger than {} MiB, the limit of an input file", MAX_INPUT_BYTES >> 20));
    if meta.len() > MAX_INPUT_BYTES {
        return Err(too_big());
    }
    let f = std::fs::File::open(path).map_err(|e| fail(format!("cannot be read: {e}")))?;
    let mut bytes = Vec::new();
    f.take(MAX_INPUT_BYTES + 1).read_to_end(&mut bytes).map_err(|e| fail(format!("cannot be read: {e}")))?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(too_big());
    }
    let text = String::from_utf8(bytes).map_err(|e| fail(format!("is not UTF-8 text: {e}")))?;
    Ok(match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_string(),
        None => text,
    })
}

/// The input files a scene text names (`particles.file`, resolved against `base_dir`), each
/// with the FNV-1a hash of its bytes: what a checkpoint and a sweep manifest fingerprint
/// besides the scene's text, so an edited positions file is another scene.
pub fn input_files(text: &str, base_dir: &Path) -> Result<Vec<(PathBuf, String)>, InputError> {
    let f: SceneFile = toml::from_str(text).map_err(|e| InputError::new("scene", e.to_string().trim().to_string()))?;
    let Some(file) = f.particles.file else { return Ok(Vec::new()) };
    let path = base_dir.join(file);
    let text = read_input(&path, "particles.file")?;
    let mut h = crate::output::Fnv64::default();
    h.update(text.as_bytes());
    Ok(vec![(path, h.hex())])
}

/// Reads a CSV file of centres: one `x, y` per line (comma or white space), `#` comments,
/// an optional header line of names (no field of it a number; a first line with a number in
/// it is data, and an error if it does not parse). A byte-order mark is dropped.
pub fn read_positions_csv(path: &Path) -> Result<Vec<[f64; 2]>, InputError> {
    let what = format!("particles.file ({})", path.display());
    let text = read_input(path, "particles.file")?;
    let mut out = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(|c: char| c == ',' || c.is_whitespace()).filter(|s| !s.is_empty()).collect();
        let nums: Result<Vec<f64>, _> = fields.iter().map(|s| s.parse::<f64>()).collect();
        match nums {
            Ok(v) if v.len() == 2 => out.push([v[0], v[1]]),
            Ok(v) => {
                return Err(InputError::new(
                    &what,
                    format!("line {}: expected 2 numbers (x, y), found {}", ln + 1, v.len()),
                ))
            }
            // a header: no field of it is a number
            Err(_) if out.is_empty() && ln == 0 && fields.iter().all(|f| f.parse::<f64>().is_err()) => continue,
            Err(e) => return Err(InputError::new(&what, format!("line {}: {e}", ln + 1))),
        }
    }
    Ok(out)
}

/// Checks that every row of `rows` has exactly two entries (serde's fixed arrays would silently
/// accept longer rows from TOML) and, when `count` is given, that there are that many rows.
fn pairs(key: &str, rows: &[Vec<f64>], count: Option<usize>) -> Result<Vec<[f64; 2]>, InputError> {
    if let Some(c) = count {
        if rows.len() != c {
            return Err(InputError::new(key, format!("must have {c} rows, found {} (wrong array length)", rows.len())));
        }
    }
    rows.iter()
        .enumerate()
        .map(|(i, r)| match r.as_slice() {
            [x, y] => Ok([*x, *y]),
            _ => Err(InputError::new(
                format!("{key}[{i}]"),
                format!("must have 2 entries, found {} (wrong array length)", r.len()),
            )),
        })
        .collect()
}

/// The `[run]` table as typed settings (defaults from [`OutputCadence`] and [`StepControl`]).
fn resolve_run(r: &RunSection) -> Result<RunSettings, InputError> {
    let under = |e: InputError| e.under("run");
    if r.gap_fraction.is_some() {
        return Err(InputError::new(
            "run.gap_fraction",
            "is no longer used: steps are error-controlled, set run.tolerance (relative error per step) instead",
        ));
    }
    let d = OutputCadence::default();
    let cadence =
        OutputCadence::new(r.output_every.unwrap_or(d.output_every), r.checkpoint_every.unwrap_or(d.checkpoint_every))
            .map_err(under)?;
    let d = StepControl::default();
    let step = StepControl {
        max_step: r.max_step.unwrap_or(d.max_step),
        tolerance: r.tolerance.unwrap_or(d.tolerance),
        min_step: r.min_step.unwrap_or(d.min_step),
        scheme: r.scheme.unwrap_or(d.scheme),
        error_norm: r.error_norm.unwrap_or(d.error_norm),
        max_displacement: r.max_displacement.unwrap_or(d.max_displacement),
        ..d
    };
    step.validate().map_err(under)?;
    let mut settings = RunSettings::new(r.strain, cadence, step).map_err(under)?;
    let d = crate::run::RunFiles::default();
    settings.files =
        crate::run::RunFiles { trajectory: r.trajectory.unwrap_or(d.trajectory), plots: r.plots.unwrap_or(d.plots) };
    Ok(settings)
}

/// The `[contact]` table as a [`ContactModel`].
fn resolve_contact(c: &ContactSection, lubrication: bool) -> Result<ContactModel, InputError> {
    let under = |e: InputError| e.under("contact");
    let unused = |key: &str, v: bool| {
        if v {
            Err(InputError::new(
                format!("contact.{key}"),
                format!(
                    "is not used by model = \"{}\"",
                    match c.model {
                        ContactModelName::None => "none",
                        ContactModelName::Hard => "hard",
                        ContactModelName::Asperity => "asperity",
                    }
                ),
            ))
        } else {
            Ok(())
        }
    };
    let model = match c.model {
        ContactModelName::None => {
            unused("roughness", c.roughness.is_some())?;
            unused("friction", c.friction.is_some())?;
            unused("force_factor", c.force_factor.is_some())?;
            unused("law", c.law.is_some())?;
            unused("exponent", c.exponent.is_some())?;
            return Ok(ContactModel::None);
        }
        ContactModelName::Hard => {
            unused("force_factor", c.force_factor.is_some())?;
            unused("law", c.law.is_some())?;
            unused("exponent", c.exponent.is_some())?;
            let delta = c.roughness.ok_or_else(|| {
                InputError::new("contact.roughness", "is required with model = \"hard\" (δ/a, e.g. 0.01)")
            })?;
            ContactModel::Hard(HardContact::with_friction(delta, c.friction.unwrap_or(0.0)).map_err(under)?)
        }
        ContactModelName::Asperity => {
            let delta = c.roughness.ok_or_else(|| {
                InputError::new("contact.roughness", "is required with model = \"asperity\" (δ/a, e.g. 0.0034)")
            })?;
            let ff = c.force_factor.ok_or_else(|| {
                InputError::new("contact.force_factor", "is required with model = \"asperity\" (e.g. 1e-4)")
            })?;
            let law = match (c.law.unwrap_or_default(), c.exponent) {
                (AsperityLawName::Hyperbolic, None) => AsperityLaw::Hyperbolic,
                (AsperityLawName::Linear, None) => AsperityLaw::Linear,
                (AsperityLawName::InversePower, Some(p)) => AsperityLaw::InversePower { exponent: p },
                (AsperityLawName::InversePower, None) => {
                    return Err(InputError::new("contact.exponent", "is required with law = \"inverse_power\""))
                }
                (_, Some(_)) => {
                    return Err(InputError::new("contact.exponent", "is only used with law = \"inverse_power\""))
                }
            };
            ContactModel::Asperity(AsperityContact::with_law(delta, ff, law, c.friction.unwrap_or(0.0)).map_err(under)?)
        }
    };
    if !lubrication {
        return Err(InputError::new(
            "contact.model",
            "needs hydrodynamics.lubrication = true: rough spheres are smooth-sphere hydrodynamics (with the exact near field) at gaps ≥ δ",
        ));
    }
    Ok(model)
}

impl Scene {
    /// The cell a run of this scene moves in ([`run_cell`]).
    pub fn run_cell(&self) -> Result<Cell, InputError> {
        run_cell(self.cell.as_ref(), &self.suspension)
    }

    /// The resolved scene as TOML: every default filled in, the centres explicit (a random start
    /// written out), the flow as its gradient and a reproducing cell by its area. Parsing it
    /// back ([`Scene::from_toml_str`]) gives the same suspension, settings and run bit for bit
    /// (floats are written in Rust's shortest round-trip form), so it is the scene's
    /// provenance record and a way to hand a scene built in code to the CLI.
    pub fn to_toml(&self) -> String {
        use toml::{Table, Value};
        fn rows(v: &[[f64; 2]]) -> Value {
            Value::Array(v.iter().map(|p| Value::Array(vec![f(p[0]), f(p[1])])).collect())
        }
        let s = &self.suspension;
        let mut doc = Table::new();
        doc.insert("fluid".into(), table(vec![("viscosity", f(s.viscosity()))]));
        let mut particles = vec![("radius", f(s.radius())), ("positions", rows(s.positions()))];
        if s.forces().iter().flatten().any(|v| *v != 0.0) {
            particles.push(("forces", rows(s.forces())));
        }
        if s.torques().iter().any(|v| *v != 0.0) {
            particles.push(("torques", Value::Array(s.torques().iter().map(|t| f(*t)).collect())));
        }
        doc.insert("particles".into(), table(particles));
        let domain = match (&self.cell, s.domain()) {
            (Some(r), _) => table(vec![("kind", "reproducing".into()), ("area", f(r.area()))]),
            (None, Domain::Unbounded) => table(vec![("kind", "unbounded".into())]),
            (None, Domain::Periodic(l)) => {
                let (b1, b2) = l.basis();
                table(vec![("kind", "periodic".into()), ("lattice", rows(&[b1, b2]))])
            }
        };
        doc.insert("domain".into(), domain);
        doc.insert("flow".into(), table(vec![("gradient", rows(&s.flow().gradient()))]));
        let h = &self.hydrodynamics;
        let mut hydro = vec![
            (
                "level",
                match s.level() {
                    HydrodynamicLevel::FTS => "FTS",
                    HydrodynamicLevel::FT => "FT",
                }
                .into(),
            ),
            ("lubrication", Value::Boolean(h.lubrication.is_some())),
            (
                "method",
                match h.method {
                    Method::Dense => "dense",
                    Method::Fast => "fast",
                }
                .into(),
            ),
        ];
        // the fast solver's tolerance; a dense scene refuses the key
        if h.method == Method::Fast {
            hydro.push(("tolerance", f(h.fast.tolerance)));
        }
        if let Some(l) = &h.lubrication {
            hydro.push(("lubrication_cutoff", f(l.cutoff())));
        }
        if let Some(xi) = h.fast.ewald_xi {
            hydro.push(("ewald_xi", f(xi)));
        }
        doc.insert("hydrodynamics".into(), table(hydro));
        if let Some(c) = contact_table(&self.contact) {
            doc.insert("contact".into(), c);
        }
        if let Some(r) = &self.run {
            doc.insert("run".into(), run_table(r));
        }
        if let Some(b) = &self.brownian {
            // a seed read from TOML fits an i64
            let seed = toml::Value::Integer(i64::try_from(b.seed).unwrap_or(i64::MAX));
            let temperature = match b.temperature {
                Temperature::Peclet(pe) => ("peclet", f(pe)),
                Temperature::ThermalEnergy(kt) => ("kt", f(kt)),
            };
            doc.insert("brownian".into(), table(vec![temperature, ("seed", seed)]));
        }
        let body = toml::to_string(&doc).expect("a table of numbers, strings and arrays serialises");
        format!(
            "# the resolved scene (monolayer-sd {}): every default filled in, centres explicit\n{body}",
            env!("CARGO_PKG_VERSION")
        )
    }
}

fn f(v: f64) -> toml::Value {
    toml::Value::Float(v)
}

fn table(items: Vec<(&str, toml::Value)>) -> toml::Value {
    toml::Value::Table(items.into_iter().map(|(k, v)| (k.to_string(), v)).collect())
}

/// The contact model a scene's TOML text names in `[contact] model`: `"smooth"` when it names
/// none (no `[contact]` table, or `model = "none"`), else the name as written (`"hard"`,
/// `"asperity"`). Text that does not parse reads as smooth: the name groups the points of a
/// sweep by model (their cost per sphere and unit strain), it validates nothing.
pub fn contact_model_name(scene_text: &str) -> String {
    let t: toml::Table = toml::from_str(scene_text).unwrap_or_default();
    match t.get("contact").and_then(|c| c.get("model")).and_then(|m| m.as_str()) {
        None | Some("none") => "smooth".into(),
        Some(m) => m.into(),
    }
}

/// The `[contact]` table of a contact model, every default filled (`None` for smooth spheres);
/// as in [`Scene::to_toml`], which writes it.
pub fn contact_table(contact: &ContactModel) -> Option<toml::Value> {
    let items = match contact {
        ContactModel::None => None,
        ContactModel::Hard(c) => {
            Some(vec![("model", "hard".into()), ("roughness", f(c.roughness())), ("friction", f(c.friction()))])
        }
        ContactModel::Asperity(c) => {
            let mut t = vec![
                ("model", "asperity".into()),
                ("roughness", f(c.roughness())),
                ("friction", f(c.friction())),
                ("force_factor", f(c.force_factor())),
            ];
            match c.law() {
                AsperityLaw::Hyperbolic => t.push(("law", "hyperbolic".into())),
                AsperityLaw::Linear => t.push(("law", "linear".into())),
                AsperityLaw::InversePower { exponent } => {
                    t.push(("law", "inverse_power".into()));
                    t.push(("exponent", f(exponent)));
                }
            }
            Some(t)
        }
    };
    items.map(table)
}

/// The `[run]` table of run settings, every default filled; as in [`Scene::to_toml`], which
/// writes it.
pub fn run_table(r: &RunSettings) -> toml::Value {
    let scheme = match r.step.scheme {
        crate::dynamics::Scheme::BogackiShampine32 => "bs32",
        crate::dynamics::Scheme::DormandPrince54 => "dp54",
        crate::dynamics::Scheme::ConstrainedEuler => "euler",
        crate::dynamics::Scheme::ConstrainedMidpoint => "midpoint",
    };
    let error_norm = match r.step.error_norm {
        crate::dynamics::ErrorNorm::Gaps => "gaps",
        crate::dynamics::ErrorNorm::Positions => "positions",
    };
    table(vec![
        ("strain", f(r.strain)),
        ("output_every", f(r.cadence.output_every)),
        ("checkpoint_every", toml::Value::Integer(r.cadence.checkpoint_every as i64)),
        ("max_step", f(r.step.max_step)),
        ("tolerance", f(r.step.tolerance)),
        ("min_step", f(r.step.min_step)),
        ("scheme", scheme.into()),
        ("error_norm", error_norm.into()),
        ("max_displacement", f(r.step.max_displacement)),
        ("trajectory", r.files.trajectory.into()),
        ("plots", r.files.plots.into()),
    ])
}

/// The cell a run of `suspension` moves in: the reproducing cell of a `domain.kind =
/// "reproducing"` scene, or free space. A fixed periodic lattice is refused (a flow would not
/// reproduce it), naming `domain.kind`.
pub fn run_cell(cell: Option<&ReproducingLattice>, suspension: &Suspension) -> Result<Cell, InputError> {
    match (cell, suspension.domain()) {
        (Some(r), _) => Ok(Cell::Reproducing(r.clone())),
        (None, Domain::Unbounded) => Ok(Cell::Unbounded),
        (None, Domain::Periodic(_)) if !suspension.flow().gradient().iter().flatten().any(|v| *v != 0.0) => Err(
            InputError::new("domain.kind", "use \"reproducing\" for periodic runs (the cell must move with the flow)"),
        ),
        (None, Domain::Periodic(_)) => Err(InputError::new(
            "domain.kind",
            "= \"periodic\" has a fixed cell, which a flow would not reproduce; use kind = \"reproducing\" for runs",
        )),
    }
}

/// Where a model-layer parameter sits in a scene file: the model types ([`Suspension::new`],
/// [`LinearFlow`], [`Lattice`], [`ReproducingLattice`]) name their own parameters (`radius`,
/// `positions[3]`, `gradient`, `area`, ...); this maps the first component of an error's item to
/// its scene key (`particles.radius`, `particles.positions[3]`, `flow.gradient`, `domain.area`).
/// Items it does not know are returned unchanged. The Python module uses it too, so both name
/// the same keys.
pub fn scene_key(e: InputError) -> InputError {
    let head_len = e.what.find(['[', '.', ' ']).unwrap_or(e.what.len());
    let (head, rest) = e.what.split_at(head_len);
    let key = match head {
        "radius" | "positions" | "forces" | "torques" => format!("particles.{head}"),
        "viscosity" => "fluid.viscosity".to_string(),
        "level" => "hydrodynamics.level".to_string(),
        "lattice" | "basis" => "domain.lattice".to_string(),
        "area" => "domain.area".to_string(),
        "cell" => "domain.kind".to_string(),
        "gradient" => "flow.gradient".to_string(),
        "four_roll" => "flow.four_roll".to_string(),
        "lambda" => "flow.four_roll.lambda".to_string(),
        _ => return e,
    };
    InputError { what: format!("{key}{rest}"), why: e.why }
}

impl Scene {
    /// Parses TOML text; relative `particles.file` paths are resolved against `base_dir`.
    ///
    /// ```
    /// use monolayer_sd::scene::Scene;
    /// use monolayer_sd::solver::Method;
    /// let text = r#"
    ///     [fluid]
    ///     viscosity = 1.0
    ///     [particles]
    ///     radius = 1.0
    ///     random = { n = 30, area_fraction = 0.3, seed = 1 }
    ///     [domain]
    ///     kind = "reproducing"
    ///     [flow]
    ///     four_roll = { lambda = 0.5, rate = 1.0 }
    ///     [hydrodynamics]
    ///     method = "fast"
    /// "#;
    /// let scene = Scene::from_toml_str(text, std::path::Path::new("."))?;
    /// assert_eq!(scene.suspension.len(), 30);
    /// assert_eq!(scene.hydrodynamics.method, Method::Fast);
    /// assert_eq!(scene.hydrodynamics.fast.tolerance, 1e-4); // the default, filled in
    /// // a bad value names its key
    /// let bad = Scene::from_toml_str(&text.replace("method = \"fast\"", "tolerance = 2.0"), ".".as_ref());
    /// assert_eq!(bad.unwrap_err().what, "hydrodynamics.tolerance");
    /// # Ok::<(), monolayer_sd::error::InputError>(())
    /// ```
    pub fn from_toml_str(text: &str, base_dir: &Path) -> Result<Self, InputError> {
        let f: SceneFile =
            toml::from_str(text).map_err(|e| InputError::new("scene", e.to_string().trim().to_string()))?;
        Self::from_file_struct(f, base_dir)
    }

    /// Reads and parses a scene file.
    pub fn from_path(path: &Path) -> Result<Self, InputError> {
        let text = read_input(path, "scene file")?;
        let base = path.parent().unwrap_or(Path::new("."));
        Self::from_toml_str(&text, base)
    }

    fn from_file_struct(f: SceneFile, base_dir: &Path) -> Result<Self, InputError> {
        let given = match (&f.particles.positions, &f.particles.file, &f.particles.random) {
            (Some(p), None, None) => Some(pairs("particles.positions", p, None)?),
            (None, Some(file), None) => Some(read_positions_csv(&base_dir.join(file))?),
            (None, None, Some(r)) => {
                if !(1..=MAX_RANDOM_SPHERES).contains(&r.n) {
                    return Err(InputError::new(
                        "particles.random.n",
                        format!("must lie in [1, {MAX_RANDOM_SPHERES}] (the fast solver's tested range), got {}", r.n),
                    ));
                }
                None
            }
            (None, None, None) => {
                return Err(InputError::new("particles", "needs one of `positions`, `file` or `random`"));
            }
            _ => return Err(InputError::new("particles", "give only one of `positions`, `file` and `random`")),
        };
        let lattice = match &f.domain.lattice {
            Some(rows) => Some(pairs("domain.lattice", rows, Some(2))?),
            None => None,
        };
        let gradient = match &f.flow.gradient {
            Some(rows) => {
                let g = pairs("flow.gradient", rows, Some(2))?;
                Some([g[0], g[1]])
            }
            None => None,
        };
        let forces = match &f.particles.forces {
            Some(rows) => pairs("particles.forces", rows, None)?,
            None => Vec::new(),
        };
        let flow = match (gradient, &f.flow.four_roll) {
            (Some(_), Some(_)) => {
                return Err(InputError::new("flow", "give either `gradient` or `four_roll`, not both"))
            }
            (Some(g), None) => LinearFlow::new(g).map_err(scene_key)?,
            (None, Some(fr)) => LinearFlow::four_roll(fr.lambda, fr.rate).map_err(scene_key)?,
            (None, None) => LinearFlow::quiescent(),
        };
        let radius = f.particles.radius;
        if !(radius.is_finite() && radius > 0.0) {
            return Err(InputError::new("particles.radius", format!("must be a positive finite length, got {radius}")));
        }
        if f.domain.area.is_some() && f.domain.kind != DomainKind::Reproducing {
            return Err(InputError::new("domain.area", "is only used with domain.kind = \"reproducing\""));
        }
        let mut cell = None;
        let domain = match (f.domain.kind, lattice) {
            (DomainKind::Unbounded, None) => Domain::Unbounded,
            (DomainKind::Unbounded, Some(_)) => {
                return Err(InputError::new("domain.lattice", "is given but domain.kind is \"unbounded\""));
            }
            (DomainKind::Periodic, Some(b)) => Domain::Periodic(Lattice::new(b[0], b[1]).map_err(scene_key)?),
            (DomainKind::Periodic, None) => {
                return Err(InputError::new("domain.lattice", "is required when domain.kind = \"periodic\""));
            }
            (DomainKind::Reproducing, Some(_)) => {
                return Err(InputError::new(
                    "domain.lattice",
                    "is chosen by the flow when domain.kind = \"reproducing\"; give `area` instead",
                ));
            }
            (DomainKind::Reproducing, None) => {
                let area = match (f.domain.area, &f.particles.random) {
                    (Some(a), _) => a,
                    (None, Some(r)) => match r.area_fraction {
                        Some(c) if c > 0.0 && c < 0.9 => r.n as f64 * std::f64::consts::PI * radius * radius / c,
                        Some(c) => {
                            return Err(InputError::new(
                                "particles.random.area_fraction",
                                format!("must lie in (0, 0.9) (0.9069 is hexagonal close packing), got {c}"),
                            ))
                        }
                        None => {
                            return Err(InputError::new(
                                "particles.random.area_fraction",
                                "is required for a reproducing cell without domain.area",
                            ))
                        }
                    },
                    (None, None) => {
                        return Err(InputError::new(
                            "domain.area",
                            "is required for a reproducing cell without a random start",
                        ))
                    }
                };
                let r = ReproducingLattice::new(&flow, area).map_err(scene_key)?;
                let b0 = r.initial_basis();
                cell = Some(r);
                Domain::Periodic(b0)
            }
        };
        let contact = resolve_contact(&f.contact, f.hydrodynamics.lubrication)?;
        let mut seeding = None;
        let positions = match (given, &f.particles.random) {
            (Some(p), _) => p,
            (None, Some(r)) => {
                if let (Some(c), Domain::Periodic(l)) = (r.area_fraction, &domain) {
                    let actual = r.n as f64 * std::f64::consts::PI * radius * radius / l.area();
                    if !c.is_finite() || (c - actual).abs() > 1e-9 * actual {
                        let cell = if f.domain.area.is_some() { "domain.area" } else { "domain.lattice" };
                        return Err(InputError::new(
                            "particles.random.area_fraction",
                            format!(
                                "= {c} disagrees with the cell: {} spheres of radius {radius} in the {cell} of area {} fill {actual:.6}; give only one of the two",
                                r.n,
                                l.area()
                            ),
                        ));
                    }
                }
                let lattice = match &domain {
                    Domain::Periodic(l) => l.scaled(1.0 / radius),
                    Domain::Unbounded => {
                        return Err(InputError::new("particles.random", "needs a periodic or reproducing domain"));
                    }
                };
                // rough spheres start with every gap above their roughness height
                let min_gap = min_gap_for_roughness(contact.roughness());
                let method = match r.method {
                    Some(SeedMethodName::Rsa) => SeedMethod::RandomSequentialAddition,
                    Some(SeedMethodName::Compression) => SeedMethod::Compression,
                    None => SeedMethod::for_seeding(r.n as f64 * std::f64::consts::PI / lattice.area(), min_gap),
                };
                seeding = Some(Seeding { method, min_gap });
                let p = seed_in(&lattice, r.n, r.seed, method, min_gap).map_err(|e| {
                    match (e.what.as_str(), contact.roughness()) {
                        ("seeding.min_gap", Some(d)) => InputError::new(
                            "contact.roughness",
                            format!(
                                "= {d} a is too high for a random start, whose gaps are seeded above it: min_gap {}",
                                e.why
                            ),
                        ),
                        _ => InputError::new(format!("particles.random ({})", e.what), e.why),
                    }
                })?;
                p.into_iter().map(|x| [x[0] * radius, x[1] * radius]).collect()
            }
            (None, None) => unreachable!("one of positions, file, random was checked to be present"),
        };
        let h = f.hydrodynamics;
        if h.method == Method::Dense && h.tolerance.is_some() {
            return Err(InputError::new(
                "hydrodynamics.tolerance",
                "is the fast solver's (GMRES) tolerance, but method = \"dense\" solves directly: remove the key or set method = \"fast\"",
            ));
        }
        let hydrodynamics = h.resolve(Some(&domain))?;
        let level = match h.level {
            LevelName::FTS => HydrodynamicLevel::FTS,
            LevelName::FT => HydrodynamicLevel::FT,
        };
        let suspension = Suspension::new(
            radius,
            f.fluid.viscosity,
            positions,
            forces,
            f.particles.torques.unwrap_or_default(),
            domain,
            flow,
            level,
        )
        .map_err(scene_key)?;
        hydrodynamics.check_cost(&suspension).map_err(|e| e.under("hydrodynamics"))?;
        let run = f.run.as_ref().map(resolve_run).transpose()?;
        if let Some(delta) = contact.roughness() {
            let reach = radius * (2.0 + delta);
            if let Some((i, j, r)) = crate::system::close_pairs(suspension.domain(), suspension.positions(), reach)
                .into_iter()
                .map(|(i, j)| {
                    let d = suspension.separation(i, j);
                    (i, j, (d[0] * d[0] + d[1] * d[1]).sqrt())
                })
                .find(|&(_, _, r)| r < reach)
            {
                return Err(InputError::new(
                    format!("particles.positions[{i}] and [{j}]"),
                    format!(
                        "are at gap {:e} a, below the roughness height contact.roughness = {delta}: rough spheres cannot start with their asperities overlapping (a random start seeded for this roughness keeps every gap above it: particles.random with this [contact] table, or Suspension.random(..., roughness = δ) in Python)",
                        r / radius - 2.0
                    ),
                ));
            }
        }
        let brownian = match &f.brownian {
            None => None,
            Some(b) => {
                let Some(r) = &run else {
                    return Err(InputError::new(
                        "brownian",
                        "needs a [run] table (Brownian motion is a time integration)",
                    ));
                };
                let euler = r.step.scheme == crate::dynamics::Scheme::ConstrainedEuler;
                let seed = b.seed.unwrap_or(crate::brownian::motion::DEFAULT_SEED);
                let temperature = match (b.peclet, b.kt) {
                    (Some(pe), None) => Temperature::Peclet(pe),
                    (None, Some(kt)) => Temperature::ThermalEnergy(kt),
                    (Some(_), Some(_)) => {
                        return Err(InputError::new("brownian.kt", "and brownian.peclet both set: give one of them"))
                    }
                    (None, None) => {
                        return Err(InputError::new(
                            "brownian",
                            "needs the temperature: peclet (Pe = 6πμa³γ̇/kT, with a flow) or kt (force × length)",
                        ))
                    }
                };
                Some(
                    BrownianSettings::new(temperature, seed, suspension.flow(), euler)
                        .map_err(|e| e.under("brownian"))?,
                )
            }
        };
        Ok(Self { suspension, hydrodynamics, cell, run, contact, seeding, brownian })
    }
}
