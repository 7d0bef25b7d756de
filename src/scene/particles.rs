//! The `[fluid]`, `[particles]`, `[domain]` and `[flow]` tables, and the map from a model-layer
//! parameter's name to its scene key ([`scene_key`]).

use crate::error::InputError;
#[cfg(doc)]
use crate::{
    flow::LinearFlow, lattice::reproducing::ReproducingLattice, lattice::Lattice, seeding::SeedMethod,
    system::Suspension,
};
use serde::Deserialize;
use std::path::PathBuf;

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
/// Checks that every row of `rows` has exactly two entries (serde's fixed arrays would silently
/// accept longer rows from TOML) and, when `count` is given, that there are that many rows.
pub(super) fn pairs(key: &str, rows: &[Vec<f64>], count: Option<usize>) -> Result<Vec<[f64; 2]>, InputError> {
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
