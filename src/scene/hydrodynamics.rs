//! The `[hydrodynamics]` and `[contact]` tables: resolved into [`HydrodynamicSettings`] and a
//! [`ContactModel`], and written back ([`contact_table`]).

use super::write::{f, table};
#[cfg(doc)]
use super::Scene;
use crate::contact::asperity::AsperityLaw;
use crate::contact::{AsperityContact, ContactModel, HardContact};
use crate::error::InputError;
use crate::lubrication::{LubricationParameters, DEFAULT_CUTOFF, DEFAULT_MIN_GAP};
use crate::solver::dense::DenseSettings;
use crate::solver::fast::{FastSettings, DEFAULT_TOLERANCE};
use crate::solver::{HydrodynamicSettings, Method};
use crate::system::Domain;
use serde::Deserialize;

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
/// The `[contact]` table as a [`ContactModel`].
pub(super) fn resolve_contact(c: &ContactSection, lubrication: bool) -> Result<ContactModel, InputError> {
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
