//! The step control of a [`super::Simulation`]: the scheme ([`Scheme`]), what the adaptive pairs'
//! error test controls ([`ErrorNorm`]), their Butcher tableaux, and the limits of the step
//! ([`StepControl`], scene keys `run.*`).

use super::DEFAULT_MAX_DISPLACEMENT;
use crate::error::InputError;

/// The time-stepping scheme (scene key `run.scheme`: `"dp54"`, `"bs32"`, `"euler"` or `"midpoint"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
pub enum Scheme {
    /// Bogacki–Shampine 3(2), FSAL: 3 solves per accepted step.
    #[serde(rename = "bs32")]
    BogackiShampine32,
    /// Dormand–Prince 5(4), FSAL: 6 solves per accepted step (the default).
    #[default]
    #[serde(rename = "dp54")]
    DormandPrince54,
    /// First-order constrained stepping (`constrained`): one evaluation per step, the step
    /// limited by `max_step` and `max_displacement`, hard contact and the gap floor enforced by
    /// a complementarity problem over the step inside every evaluation — no events, no
    /// separations.
    #[serde(rename = "euler")]
    ConstrainedEuler,
    /// Second-order constrained stepping (`constrained`): the explicit midpoint rule, two
    /// evaluations per step, both stages' contact problems posed on the gaps at the step's
    /// start.
    #[serde(rename = "midpoint")]
    ConstrainedMidpoint,
}

impl Scheme {
    /// The constrained (event-free) schemes.
    pub fn is_constrained(self) -> bool {
        matches!(self, Scheme::ConstrainedEuler | Scheme::ConstrainedMidpoint)
    }
}

/// What the adaptive pairs' error test controls (scene key `run.error_norm`; `adaptive` module doc, "Error
/// norm"). Not used by the constrained schemes ([`Scheme::is_constrained`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
pub enum ErrorNorm {
    /// Positions relative to the radius and the gap of every close pair relative to itself
    /// (the error in `ln h`): for the trajectory of a pair (exit offsets), the default.
    #[default]
    #[serde(rename = "gaps")]
    Gaps,
    /// Positions relative to the radius only: for ensemble statistics of many-body runs, where
    /// the error in one pair's `ln h` does not matter once the floor keeps it apart.
    #[serde(rename = "positions")]
    Positions,
}

/// Butcher tableau of an FSAL embedded pair: stages `0..s`, the last one at the new state.
pub(super) struct Tableau {
    /// Stage times (fractions of the step).
    pub(super) c: &'static [f64],
    /// `a[s]`: coefficients of stage `s` (row `s` has `s` entries); the last row is `b`.
    pub(super) a: &'static [&'static [f64]],
    /// `b − b̂` over all stages (the error estimate).
    pub(super) e: &'static [f64],
    /// Order of the embedded (lower-order) solution.
    pub(super) q: u32,
}

const BS32: Tableau = Tableau {
    c: &[0.0, 0.5, 0.75, 1.0],
    a: &[&[], &[0.5], &[0.0, 0.75], &[2.0 / 9.0, 1.0 / 3.0, 4.0 / 9.0]],
    e: &[-5.0 / 72.0, 1.0 / 12.0, 1.0 / 9.0, -1.0 / 8.0],
    q: 2,
};

const DP54: Tableau = Tableau {
    c: &[0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0],
    a: &[
        &[],
        &[0.2],
        &[3.0 / 40.0, 9.0 / 40.0],
        &[44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0],
        &[19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0],
        &[9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0],
        &[35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
    ],
    e: &[71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0],
    q: 4,
};

impl Scheme {
    pub(super) fn tableau(self) -> &'static Tableau {
        match self {
            Scheme::BogackiShampine32 => &BS32,
            Scheme::DormandPrince54 | Scheme::ConstrainedEuler | Scheme::ConstrainedMidpoint => &DP54,
        }
    }
}

/// Step-size control. Steps are in strain units (time × the flow's rate scale `G`; time itself
/// for a quiescent fluid). Every default is in [`StepControl::default`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepControl {
    /// Largest step (strain), scene key `run.max_step`.
    pub max_step: f64,
    /// Relative local-error tolerance per step (dimensionless), scene key `run.tolerance`: on
    /// positions in units of the radius and on the gap of every close pair relative to that gap
    /// (`adaptive` module doc, "Error norm").
    pub tolerance: f64,
    /// Smallest step (strain), scene key `run.min_step`: the controller never goes below it; a
    /// step at `min_step` is accepted even above tolerance (counted in [`super::State::forced`]).
    pub min_step: f64,
    /// The gap floor `h_floor / a` (radii): the gap-floor event (`adaptive` module doc, "Events") keeps
    /// every pair at or above it. Matches the gap below which the lubrication functions are
    /// held constant (so the near field can no longer keep a pair apart by itself).
    pub min_gap: f64,
    /// The scheme, scene key `run.scheme`.
    pub scheme: Scheme,
    /// What the error test of an adaptive scheme controls, scene key `run.error_norm`.
    pub error_norm: ErrorNorm,
    /// The constrained schemes: the largest move of a particle relative to the imposed
    /// flow in one step (radii), scene key `run.max_displacement`.
    pub max_displacement: f64,
    /// The constrained schemes: the fraction of the particles whose move relative to the
    /// imposed flow in one step is held within `max_displacement` (dimensionless, in (0, 1];
    /// scene key `run.displacement_quantile`). 1 limits the largest move; below 1 the step
    /// follows that quantile of the moves, whose distribution does not depend on `N` (the
    /// largest of `N` grows with `N`), and no particle moves more than
    /// [`super::MAX_MOVE_SPREAD`] × `max_displacement`.
    pub displacement_quantile: f64,
}

impl Default for StepControl {
    /// The defaults, each stated once here:
    /// `max_step = 0.05` (strain), `tolerance = 1e-4` (reproduces the pass of a lubricated pair
    /// in shear to better than 1e-3 a in its outgoing offset, docs/validation.md "Time stepping"),
    /// `min_step = 1e-6` (strain), `min_gap = 1e-6` (radii, = the lubrication functions' floor
    /// [`crate::twobody::DEFAULT_MIN_GAP`]), `scheme = Dormand–Prince 5(4)`.
    fn default() -> Self {
        Self {
            max_step: 0.05,
            tolerance: 1e-4,
            min_step: 1e-6,
            min_gap: crate::twobody::DEFAULT_MIN_GAP,
            scheme: Scheme::DormandPrince54,
            error_norm: ErrorNorm::Gaps,
            max_displacement: DEFAULT_MAX_DISPLACEMENT,
            displacement_quantile: 1.0,
        }
    }
}

impl StepControl {
    /// The largest move of a particle relative to the imposed flow in one step that the step
    /// rule allows (radii): `max_displacement`, times [`super::MAX_MOVE_SPREAD`] when the step
    /// follows a quantile of the moves.
    pub fn largest_move(&self) -> f64 {
        if self.displacement_quantile < 1.0 {
            super::MAX_MOVE_SPREAD * self.max_displacement
        } else {
            self.max_displacement
        }
    }

    /// The speed (length/time) relative to the imposed flow that sets the next step from
    /// `speeds` (each particle's, reordered in place): the `displacement_quantile` of them by
    /// nearest rank (the largest at 1), or the largest over [`super::MAX_MOVE_SPREAD`] if that
    /// is more.
    pub fn step_speed(&self, speeds: &mut [f64]) -> f64 {
        if speeds.is_empty() {
            return 0.0;
        }
        let largest = speeds.iter().copied().fold(0.0, f64::max);
        if self.displacement_quantile >= 1.0 {
            return largest;
        }
        let rank = ((self.displacement_quantile * speeds.len() as f64).ceil() as usize).clamp(1, speeds.len());
        let (_, q, _) = speeds.select_nth_unstable_by(rank - 1, f64::total_cmp);
        q.max(largest / super::MAX_MOVE_SPREAD)
    }

    /// Checks the settings; the error names the field (`max_step`, `tolerance`, `min_step`,
    /// `min_gap`) without a prefix (the scene parser adds `run.`).
    pub fn validate(&self) -> Result<(), InputError> {
        let pos = |what: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(InputError::new(what, format!("must be positive and finite, got {v}")))
            }
        };
        pos("max_step", self.max_step)?;
        pos("tolerance", self.tolerance)?;
        pos("min_step", self.min_step)?;
        pos("min_gap", self.min_gap)?;
        pos("max_displacement", self.max_displacement)?;
        if self.max_displacement > 0.1 {
            return Err(InputError::new(
                "max_displacement",
                format!(
                    "= {} radii is too large a move per step for the linearised gaps; use 0.1 or less",
                    self.max_displacement
                ),
            ));
        }
        let q = self.displacement_quantile;
        if !(q > 0.0 && q <= 1.0) {
            return Err(InputError::new(
                "displacement_quantile",
                format!("= {q} is not a fraction of the particles: it must lie in (0, 1]"),
            ));
        }
        if self.tolerance < 1e-12 {
            return Err(InputError::new(
                "tolerance",
                format!(
                    "= {:e} is below 1e-12, the round-off of a step's error estimate: no step would pass (every one forced at min_step)",
                    self.tolerance
                ),
            ));
        }
        if self.tolerance >= 0.1 {
            return Err(InputError::new(
                "tolerance",
                format!("= {} is not a usable relative error per step; use 1e-2 or smaller", self.tolerance),
            ));
        }
        if self.min_step > self.max_step {
            return Err(InputError::new(
                "min_step",
                format!("= {} exceeds max_step = {}", self.min_step, self.max_step),
            ));
        }
        if self.min_gap >= 1.0 {
            return Err(InputError::new(
                "min_gap",
                format!("= {} radii is not a floor near contact; it must be below 1", self.min_gap),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The step's speed is the nearest-rank quantile of the speeds, never below the largest
    /// over the spread, and the largest itself at `displacement_quantile = 1`.
    #[test]
    fn the_step_follows_the_quantile_of_the_speeds_within_the_spread() {
        let speeds: Vec<f64> = (1..=100).map(f64::from).collect();
        let at = |q: f64, v: &[f64]| {
            let c = StepControl { displacement_quantile: q, ..StepControl::default() };
            c.step_speed(&mut v.to_vec())
        };
        let mut shuffled = speeds.clone();
        shuffled.reverse();
        shuffled.swap(3, 70);
        assert_eq!(at(1.0, &shuffled), 100.0);
        assert_eq!(at(0.9, &shuffled), 90.0);
        assert_eq!(at(0.901, &shuffled), 91.0);
        assert_eq!(at(0.5, &shuffled), 50.0);
        // the largest over the spread binds when the quantile is far below it
        assert_eq!(at(0.1, &shuffled), 100.0 / super::super::MAX_MOVE_SPREAD);
        assert_eq!(at(0.9, &[]), 0.0);
        assert_eq!(at(0.9, &[3.0]), 3.0);
        let c = StepControl { displacement_quantile: 0.9, ..StepControl::default() };
        assert_eq!(c.largest_move(), super::super::MAX_MOVE_SPREAD * c.max_displacement);
        assert_eq!(StepControl::default().largest_move(), StepControl::default().max_displacement);
    }

    #[test]
    fn a_quantile_outside_zero_to_one_is_refused_naming_the_key() {
        for q in [0.0, -0.5, 1.5, f64::NAN] {
            let e = StepControl { displacement_quantile: q, ..StepControl::default() }.validate().unwrap_err();
            assert!(e.to_string().contains("displacement_quantile"), "{e}");
        }
        assert!(StepControl { displacement_quantile: 1e-3, ..StepControl::default() }.validate().is_ok());
        assert!(StepControl::default().validate().is_ok());
    }
}
