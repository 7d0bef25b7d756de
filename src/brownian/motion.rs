//! The thermal velocities of one Euler–Maruyama step (Ermak & McCammon 1978):
//!
//! ```text
//!   U_th = √(2kT/Δt) M_B^{1/2} W + kT ∇·M_B,
//! ```
//!
//! the Brownian velocity from the configuration's sampler ([`super::sampling`]: the fast one on
//! a prepared problem's operators, the dense Cholesky reference otherwise) and the Itô drift by
//! one random finite difference ([`super::drift`]) whose two mobility products are cold-started
//! solves at the displaced configurations (so the solver error is smooth in the displacement
//! and is not divided by `δ`). Added to the deterministic velocity, `Δx = (U + U_th) Δt` is
//! weakly first order.
//!
//! The temperature is given by the Péclet number `Pe = 6πμa³γ̇/kT` of the imposed flow,
//! `γ̇ = √(2E:E)` (the shear rate of simple shear), so a run stays in strain units, or by `kT`
//! itself; without flow the run's time unit is the Brownian time `τ_B = a²/D0 = 6πμa³/kT`
//! ([`BrownianSettings::brownian_time`]).

use super::drift::{rfd_divergence, DEFAULT_RFD_DELTA};
use super::sampling::{DenseBrownian, FastBrownian};
use super::stress::brownian_stresslets;
use super::velocity_scale;
use crate::error::{InputError, SolveError};
use crate::flow::LinearFlow;
use crate::lubrication::LubricationParameters;
use crate::sector::{InPlaneTensor, RIGID_DOF};
use crate::seeding::rng::Rng;
use crate::solver::HydrodynamicSolver;
use crate::system::Suspension;

/// How the temperature of a run is given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Temperature {
    /// `Pe = 6πμa³γ̇/kT`, `γ̇ = √(2E:E)` the imposed flow's rate (positive, finite; needs a
    /// flow with a rate of strain).
    Peclet(f64),
    /// `kT` (force × length; positive, finite).
    ThermalEnergy(f64),
}

/// The Brownian settings of a run: the temperature and the seed of the noise stream.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BrownianSettings {
    /// The temperature.
    pub temperature: Temperature,
    /// Seed of the noise stream.
    pub seed: u64,
    /// The run time (strain units, Brownian times without flow) from which the samples enter
    /// the self-diffusion statistics (`self_diffusion.csv`, [`crate::output::diffusion`]);
    /// `None`: [`DEFAULT_EQUILIBRATION`] of the run.
    pub equilibration: Option<f64>,
}

/// The share of a run's length before the self-diffusion statistics start when
/// [`BrownianSettings::equilibration`] is not given: the relaxation of a random start.
pub const DEFAULT_EQUILIBRATION: f64 = 0.1;

/// The seed of the noise stream when none is given.
pub const DEFAULT_SEED: u64 = 1;

impl BrownianSettings {
    /// Validated settings for a run in `flow` stepped by the constrained Euler scheme
    /// (`euler_scheme`): the temperature positive and finite, a Péclet number only with a flow
    /// of `γ̇ = √(2E:E) > 0` (without a rate of strain `Pe` does not fix a temperature: give
    /// `kT`), and only the Euler scheme (the adaptive schemes' error control and the midpoint
    /// rule's second stage are not defined for a noisy right-hand side). Errors name `peclet`
    /// or `kt`.
    pub fn new(temperature: Temperature, seed: u64, flow: &LinearFlow, euler_scheme: bool) -> Result<Self, InputError> {
        let (key, value) = match temperature {
            Temperature::Peclet(pe) => ("peclet", pe),
            Temperature::ThermalEnergy(kt) => ("kt", kt),
        };
        if !(value.is_finite() && value > 0.0) {
            return Err(InputError::new(key, format!("must be positive and finite, got {value}")));
        }
        if matches!(temperature, Temperature::Peclet(_)) && strain_rate(flow) <= 0.0 {
            return Err(InputError::new(
                "peclet",
                "needs an imposed flow with a rate of strain (flow.gradient or flow.four_roll): Pe = 6πμa³γ̇/kT with \
                 γ̇ = √(2E:E) fixes the temperature; without flow give kt (the time unit is then a²/D0)",
            ));
        }
        if !euler_scheme {
            return Err(InputError::new(
                key,
                "needs run.scheme = \"euler\": the adaptive schemes (dp54, bs32) and the midpoint rule are not \
                 defined for Brownian motion",
            ));
        }
        Ok(Self { temperature, seed, equilibration: None })
    }

    /// `kT` (force × length) for viscosity `mu`, radius `a` and `flow`: given, or
    /// `6πμa³γ̇/Pe`.
    pub fn thermal_energy(&self, mu: f64, a: f64, flow: &LinearFlow) -> f64 {
        match self.temperature {
            Temperature::Peclet(pe) => 6.0 * std::f64::consts::PI * mu * a.powi(3) * strain_rate(flow) / pe,
            Temperature::ThermalEnergy(kt) => kt,
        }
    }

    /// The Brownian time `τ_B = a²/D0 = 6πμa³/kT` (time; `D0 = kT/6πμa` the Stokes–Einstein
    /// diffusivity): the time unit of a run without flow.
    pub fn brownian_time(&self, mu: f64, a: f64, flow: &LinearFlow) -> f64 {
        6.0 * std::f64::consts::PI * mu * a.powi(3) / self.thermal_energy(mu, a, flow)
    }
}

/// `γ̇ = √(2E:E)` of `flow` (1/time; `E` the in-plane rate of strain).
pub fn strain_rate(flow: &LinearFlow) -> f64 {
    let e = flow.strain_rate();
    (2.0 * (e.xx * e.xx + 2.0 * e.xy * e.xy + e.yy * e.yy)).sqrt()
}

/// What the thermal motion of one step adds: the translational velocities (length/time, one a
/// particle) and, at FTS, the Brownian stresslets (force × length, one a particle, [`super::stress`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ThermalStep {
    /// `U_th = √(2kT/Δt) M_B^{1/2} W + kT ∇·M_B` (translations).
    pub velocities: Vec<[f64; 2]>,
    /// `S_B = −kT ∇·(R_SU R_FU⁻¹)`, one RFD estimate from the drift's solves (`None` at FT).
    pub stresslets: Option<Vec<InPlaneTensor>>,
}

/// The thermal motion of `s` for a step `dt` (time) at temperature `kt` (force × length): the
/// Brownian velocity of covariance `2kT/Δt · M_B` plus the RFD drift `kT ∇·M_B`, and the
/// Brownian stresslets from the same two solves, `M_B` of the near field `lubrication` (which
/// must be the solver's). Normals are drawn from `rng`: `dN` far-field and 6 a near pair for the
/// fast sampler (`3N` for the dense one), then `3N` for the drift direction.
pub fn thermal_step(
    solver: &dyn HydrodynamicSolver,
    s: &Suspension,
    lubrication: Option<&LubricationParameters>,
    kt: f64,
    dt: f64,
    rng: &mut Rng,
) -> Result<ThermalStep, SolveError> {
    let (a, mu, n) = (s.radius(), s.viscosity(), s.len());
    let brownian = {
        let problem = solver.prepare(s)?;
        match problem.operators() {
            Some(ops) => FastBrownian::new(ops, s, lubrication)?.sample(rng)?.0,
            None => DenseBrownian::new(s, None, lubrication)?.sample(rng),
        }
    };
    let (drift, stresslets) = rfd_estimate(solver, s, lubrication, kt, rng)?;
    let noise = a * velocity_scale(kt, mu, a, dt);
    let drift_scale = kt / (mu * a * a);
    let u: Vec<[f64; 2]> = (0..n)
        .map(|p| {
            let k = RIGID_DOF * p;
            [noise * brownian[k] + drift_scale * drift[k], noise * brownian[k + 1] + drift_scale * drift[k + 1]]
        })
        .collect();
    if u.iter().flatten().any(|v| !v.is_finite()) {
        return Err(SolveError::NonFinite("a Brownian velocity".into()));
    }
    Ok(ThermalStep { velocities: u, stresslets })
}

/// One RFD estimate at `s` (direction: `3N` normals from `rng`): the reduced drift `∇·M_B`
/// (`3N`) and the Brownian stresslets `S_B` (physical, at FTS) of temperature `kt`. Both
/// mobility products are cold-started solves at the displaced configurations.
pub fn rfd_estimate(
    solver: &dyn HydrodynamicSolver,
    s: &Suspension,
    lubrication: Option<&LubricationParameters>,
    kt: f64,
    rng: &mut Rng,
) -> Result<(Vec<f64>, Option<Vec<InPlaneTensor>>), SolveError> {
    let n = s.len();
    let w: Vec<f64> = (0..RIGID_DOF * n).map(|_| rng.normal()).collect();
    let mut response = |sd: &Suspension, w: &[f64]| -> Result<Vec<f64>, SolveError> {
        let problem = solver.prepare(sd)?;
        match problem.operators() {
            Some(ops) => FastBrownian::new(ops, sd, lubrication)?.response(w).map(|(r, _)| r.concatenated()),
            None => DenseBrownian::new(sd, None, lubrication)?.response(w).map(|r| r.concatenated()),
        }
    };
    let mut d = rfd_divergence(s, &w, DEFAULT_RFD_DELTA, &mut response)?;
    let stresslets = (d.len() > RIGID_DOF * n).then(|| brownian_stresslets(&d[RIGID_DOF * n..], kt));
    d.truncate(RIGID_DOF * n);
    Ok((d, stresslets))
}

/// The Brownian part of a simulation: settings, temperature, the near field of the solver.
#[derive(Clone, Debug)]
pub struct Thermal {
    /// The scene's settings.
    pub settings: BrownianSettings,
    /// `kT` (force × length).
    pub kt: f64,
    /// The solver's near field (`None` without lubrication).
    pub lubrication: Option<LubricationParameters>,
}
