//! `Hydrodynamics`: the hydrodynamic settings (scene table `[hydrodynamics]`), resolved by the
//! scene's own resolver so that defaults and checks are the scene file's.

use crate::errors::input_err;
use monolayer_sd::solver::fast::DEFAULT_TOLERANCE;
use monolayer_sd::solver::{HydrodynamicSettings, Method};
use monolayer_sd::system::HydrodynamicLevel;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The hydrodynamic settings (scene table `[hydrodynamics]`), validated by the library's own
/// constructors.
#[pyclass(module = "monolayer_sd", name = "Hydrodynamics", frozen)]
#[derive(Clone)]
pub struct Hydrodynamics {
    pub(crate) settings: HydrodynamicSettings,
    pub(crate) level: HydrodynamicLevel,
    pub(crate) ewald_xi: Option<f64>,
}

pub(crate) fn parse_level(level: &str) -> PyResult<HydrodynamicLevel> {
    match level {
        "FTS" => Ok(HydrodynamicLevel::FTS),
        "FT" => Ok(HydrodynamicLevel::FT),
        other => Err(PyValueError::new_err(format!("hydrodynamics.level: must be \"FTS\" or \"FT\", got {other:?}"))),
    }
}

pub(crate) fn parse_method(method: &str) -> PyResult<Method> {
    match method {
        "dense" => Ok(Method::Dense),
        "fast" => Ok(Method::Fast),
        other => {
            Err(PyValueError::new_err(format!("hydrodynamics.method: must be \"dense\" or \"fast\", got {other:?}")))
        }
    }
}

#[pymethods]
impl Hydrodynamics {
    #[new]
    #[pyo3(signature = (level = "FTS", lubrication = true, method = "fast", tolerance = DEFAULT_TOLERANCE, lubrication_cutoff = None, ewald_xi = None))]
    pub(crate) fn py_new(
        level: &str,
        lubrication: bool,
        method: &str,
        tolerance: f64,
        lubrication_cutoff: Option<f64>,
        ewald_xi: Option<f64>,
    ) -> PyResult<Self> {
        let level = parse_level(level)?;
        let section = monolayer_sd::scene::HydrodynamicsSection {
            level: match level {
                HydrodynamicLevel::FTS => monolayer_sd::scene::LevelName::FTS,
                HydrodynamicLevel::FT => monolayer_sd::scene::LevelName::FT,
            },
            lubrication,
            lubrication_cutoff,
            method: parse_method(method)?,
            tolerance: Some(tolerance),
            ewald_xi,
        };
        // the scene's own resolver: one place for defaults and checks (the domain is not known
        // yet: `ewald_xi` in free space is refused at the solve)
        let settings = section.resolve(None).map_err(input_err)?;
        Ok(Self { settings, level, ewald_xi })
    }

    #[getter]
    fn level(&self) -> &'static str {
        match self.level {
            HydrodynamicLevel::FTS => "FTS",
            HydrodynamicLevel::FT => "FT",
        }
    }
    #[getter]
    fn lubrication(&self) -> bool {
        self.settings.lubrication.is_some()
    }
    #[getter]
    fn method(&self) -> &'static str {
        self.settings.method.name()
    }
    #[getter]
    fn tolerance(&self) -> f64 {
        self.settings.fast.tolerance
    }
    #[getter]
    fn lubrication_cutoff(&self) -> Option<f64> {
        self.settings.lubrication.map(|p| p.cutoff())
    }
    #[getter]
    fn ewald_xi(&self) -> Option<f64> {
        self.ewald_xi
    }
    /// The same settings solved by `method` (`"dense"` or `"fast"`).
    fn with_method(&self, method: &str) -> PyResult<Self> {
        let mut h = self.clone();
        h.settings.method = parse_method(method)?;
        Ok(h)
    }
    fn __repr__(&self) -> String {
        format!(
            "Hydrodynamics(level={:?}, lubrication={}, method={:?}, tolerance={:e}, lubrication_cutoff={}, ewald_xi={})",
            self.level(),
            if self.lubrication() { "True" } else { "False" },
            self.method(),
            self.tolerance(),
            self.lubrication_cutoff().map(|v| v.to_string()).unwrap_or("None".into()),
            self.ewald_xi.map(|v| v.to_string()).unwrap_or("None".into()),
        )
    }
}
