//! The `[run]` and `[brownian]` tables of a time-dependent simulation: resolved into
//! [`RunSettings`], written back ([`run_table`]), and the cell a run moves in ([`run_cell`]).

use super::write::{f, table};
use super::Scene;
use crate::dynamics::{Cell, StepControl};
use crate::error::InputError;
use crate::lattice::reproducing::ReproducingLattice;
use crate::run::{OutputCadence, RunSettings};
use crate::system::Domain;
use crate::system::Suspension;
use serde::Deserialize;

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
    /// [`StepControl::displacement_quantile`].
    pub displacement_quantile: Option<f64>,
    /// [`crate::run::RunFiles::trajectory`] (default true).
    pub trajectory: Option<bool>,
    /// [`crate::run::RunFiles::plots`] (default true).
    pub plots: Option<bool>,
    /// Not a setting (steps are error-controlled): rejected with a message naming
    /// `run.tolerance`, the step's accuracy.
    pub gap_fraction: Option<f64>,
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
/// The `[run]` table as typed settings (defaults from [`OutputCadence`] and [`StepControl`]).
pub(super) fn resolve_run(r: &RunSection) -> Result<RunSettings, InputError> {
    let under = |e: InputError| e.under("run");
    if r.gap_fraction.is_some() {
        return Err(InputError::new(
            "run.gap_fraction",
            "is not a setting: steps are error-controlled, set run.tolerance (relative error per step) instead",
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
        displacement_quantile: r.displacement_quantile.unwrap_or(d.displacement_quantile),
        ..d
    };
    step.validate().map_err(under)?;
    let mut settings = RunSettings::new(r.strain, cadence, step).map_err(under)?;
    let d = crate::run::RunFiles::default();
    settings.files =
        crate::run::RunFiles { trajectory: r.trajectory.unwrap_or(d.trajectory), plots: r.plots.unwrap_or(d.plots) };
    Ok(settings)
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
        ("displacement_quantile", f(r.step.displacement_quantile)),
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
impl Scene {
    /// The cell a run of this scene moves in ([`run_cell`]).
    pub fn run_cell(&self) -> Result<Cell, InputError> {
        run_cell(self.cell.as_ref(), &self.suspension)
    }
}
