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

mod files;
mod hydrodynamics;
mod particles;
mod run;
mod write;

pub use files::{input_files, read_input, read_positions_csv, MAX_INPUT_BYTES};
pub use hydrodynamics::{
    contact_model_name, contact_table, AsperityLawName, ContactModelName, ContactSection, HydrodynamicsSection,
    LevelName,
};
pub use particles::{
    scene_key, DomainKind, DomainSection, FlowSection, FluidSection, FourRoll, ParticlesSection, RandomStart,
    SeedMethodName, MAX_RANDOM_SPHERES,
};
pub use run::{run_cell, run_table, BrownianSection, RunSection};

use crate::brownian::motion::{BrownianSettings, Temperature};
use crate::contact::ContactModel;
use crate::error::InputError;
use crate::flow::LinearFlow;
use crate::lattice::reproducing::ReproducingLattice;
use crate::lattice::Lattice;
use crate::run::RunSettings;
use crate::seeding::{min_gap_for_roughness, seed_in, SeedMethod};
use crate::solver::{HydrodynamicSettings, Method};
use crate::system::Domain;
use crate::system::{HydrodynamicLevel, Suspension};
use hydrodynamics::resolve_contact;
use particles::pairs;
use run::resolve_run;
use serde::Deserialize;
use std::path::Path;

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
                let mut settings = BrownianSettings::new(temperature, seed, suspension.flow(), euler)
                    .map_err(|e| e.under("brownian"))?;
                let t = b.equilibration.unwrap_or(crate::brownian::motion::DEFAULT_EQUILIBRATION * r.strain);
                if !(t.is_finite() && t >= 0.0 && t < r.strain) {
                    return Err(InputError::new(
                        "brownian.equilibration",
                        format!(
                            "must be at least 0 and below run.strain = {} (the run time the self-diffusion \
                             statistics start from), got {t}",
                            r.strain
                        ),
                    ));
                }
                settings.equilibration = Some(t);
                Some(settings)
            }
        };
        Ok(Self { suspension, hydrodynamics, cell, run, contact, seeding, brownian })
    }
}
