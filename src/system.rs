//! The physical system: identical spheres in the plane, their external loads, the domain and the
//! imposed flow — validated once, in physical units, before any solver sees it.

use crate::error::InputError;
use crate::flow::LinearFlow;
use crate::lattice::Lattice;

/// Where the monolayer lives.
#[derive(Clone, Debug, PartialEq)]
pub enum Domain {
    /// A finite group of spheres in an unbounded fluid.
    Unbounded,
    /// Doubly periodic in the plane with this lattice; the fluid is unbounded in `z`.
    Periodic(Lattice),
}

/// How much of the multipole hierarchy the hydrodynamics keeps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HydrodynamicLevel {
    /// Forces and torques only (no stresslets): exact for problems without imposed strain.
    FT,
    /// Forces, torques and stresslets (standard Stokesian Dynamics).
    FTS,
}

/// A monolayer of identical rigid spheres in a linear flow (physical units throughout).
#[derive(Clone, Debug)]
pub struct Suspension {
    radius: f64,
    viscosity: f64,
    positions: Vec<[f64; 2]>,
    forces: Vec<[f64; 2]>,
    torques: Vec<f64>,
    domain: Domain,
    flow: LinearFlow,
    level: HydrodynamicLevel,
}

/// Largest coordinate magnitude accepted, in sphere radii: beyond it `f64` round-off in
/// separations would exceed the gaps the method resolves.
pub const MAX_COORDINATE_IN_RADII: f64 = 1e9;

/// Radii accepted (length units of the scene): `[1e-50, 1e50]`. Stresslets scale like `μa³`
/// and loads are turned into reduced units by `1/μa²` and `1/μa³`; inside this range (with
/// [`VISCOSITY_RANGE`]) those factors stay far from `f64` overflow and underflow (1e±308).
pub const RADIUS_RANGE: [f64; 2] = [1e-50, 1e50];
/// Viscosities accepted: `[1e-100, 1e100]` (see [`RADIUS_RANGE`]).
pub const VISCOSITY_RANGE: [f64; 2] = [1e-100, 1e100];
/// Largest magnitude of the physical scales `μa³G` (stresslet), `|F|/μa²` and `|T|/μa³`
/// (reduced loads): 1e250, so that sums and products of them stay finite.
pub const MAX_SCALE: f64 = 1e250;

impl Suspension {
    /// Builds and validates a suspension. `forces`/`torques` are the external loads on each
    /// particle (empty means zero). Errors name the offending input: non-positive radius or
    /// viscosity, non-finite or absurdly distant positions, overlapping spheres (`r < 2a`, with
    /// minimum images in a periodic cell), a cell too small for one sphere, wrong array lengths,
    /// a periodic scene with a net external force, or an FT scene in a straining flow.
    ///
    /// ```
    /// use monolayer_sd::prelude::*;
    /// // two spheres of radius 2 (any length unit) in a periodic cell of side 40, fluid at rest
    /// let cell = Lattice::new([40.0, 0.0], [0.0, 40.0])?;
    /// let at_rest = LinearFlow::quiescent();
    /// let s = Suspension::new(2.0, 1e-3, vec![[0.0, 0.0], [5.0, 0.0]], vec![], vec![], Domain::Periodic(cell), at_rest, HydrodynamicLevel::FTS)?;
    /// let c = 2.0 * std::f64::consts::PI * 2.0 * 2.0 / (40.0 * 40.0);
    /// assert!((s.area_fraction().unwrap() - c).abs() < 1e-15);
    /// // overlapping spheres are refused, naming the pair
    /// let err = Suspension::new(1.0, 1.0, vec![[0.0, 0.0], [1.5, 0.0]], vec![], vec![], Domain::Unbounded, at_rest, HydrodynamicLevel::FTS)
    ///     .unwrap_err();
    /// assert_eq!(err.to_string(), "positions[0] and [1]: overlap: centre distance 1.5 < 2a = 2");
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        radius: f64,
        viscosity: f64,
        positions: Vec<[f64; 2]>,
        forces: Vec<[f64; 2]>,
        torques: Vec<f64>,
        domain: Domain,
        flow: LinearFlow,
        level: HydrodynamicLevel,
    ) -> Result<Self, InputError> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(InputError::new("radius", format!("must be a positive finite length, got {radius}")));
        }
        if !(viscosity.is_finite() && viscosity > 0.0) {
            return Err(InputError::new("viscosity", format!("must be positive and finite, got {viscosity}")));
        }
        if !(RADIUS_RANGE[0]..=RADIUS_RANGE[1]).contains(&radius) {
            return Err(InputError::new(
                "radius",
                format!("= {radius:e} is outside [{:e}, {:e}]: stresslets scale like μa³ and would overflow or underflow f64; rescale the length unit", RADIUS_RANGE[0], RADIUS_RANGE[1]),
            ));
        }
        if !(VISCOSITY_RANGE[0]..=VISCOSITY_RANGE[1]).contains(&viscosity) {
            return Err(InputError::new(
                "viscosity",
                format!("= {viscosity:e} is outside [{:e}, {:e}]: forces and stresslets scale with μ and would overflow or underflow f64; rescale the units", VISCOSITY_RANGE[0], VISCOSITY_RANGE[1]),
            ));
        }
        let rate = flow.gradient().iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let stress_scale = viscosity * radius.powi(3) * rate;
        if rate > 0.0 && !(stress_scale > 1.0 / MAX_SCALE && stress_scale < MAX_SCALE) {
            return Err(InputError::new(
                "viscosity",
                format!("· radius³ · flow rate = {stress_scale:e} (the stresslet scale μa³G) is outside [1e-250, 1e250]; rescale the units"),
            ));
        }
        let load_scale = forces.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs())) / (viscosity * radius * radius)
            + torques.iter().fold(0.0f64, |m, v| m.max(v.abs())) / (viscosity * radius.powi(3));
        if load_scale.is_finite() && load_scale > MAX_SCALE {
            return Err(InputError::new(
                "forces",
                format!("in reduced units (|F|/μa², |T|/μa³) reach {load_scale:e}, beyond 1e250; rescale the units"),
            ));
        }
        let n = positions.len();
        if n == 0 {
            return Err(InputError::new("positions", "is empty: a scene needs at least one sphere"));
        }
        for (i, p) in positions.iter().enumerate() {
            if !p.iter().all(|v| v.is_finite()) {
                return Err(InputError::new(format!("positions[{i}]"), "is not finite"));
            }
            if p.iter().any(|v| v.abs() > MAX_COORDINATE_IN_RADII * radius) {
                return Err(InputError::new(
                    format!("positions[{i}]"),
                    format!("lies more than {MAX_COORDINATE_IN_RADII:e} radii from the origin; rescale or recentre the scene"),
                ));
            }
        }
        let forces = if forces.is_empty() { vec![[0.0; 2]; n] } else { forces };
        let torques = if torques.is_empty() { vec![0.0; n] } else { torques };
        if forces.len() != n {
            return Err(InputError::new("forces", format!("has {} entries for {n} particles", forces.len())));
        }
        if torques.len() != n {
            return Err(InputError::new("torques", format!("has {} entries for {n} particles", torques.len())));
        }
        for (i, f) in forces.iter().enumerate() {
            if !f.iter().all(|v| v.is_finite()) {
                return Err(InputError::new(format!("forces[{i}]"), "is not finite"));
            }
        }
        if let Some(i) = torques.iter().position(|t| !t.is_finite()) {
            return Err(InputError::new(format!("torques[{i}]"), "is not finite"));
        }
        if level == HydrodynamicLevel::FT && flow.has_strain() {
            return Err(InputError::new(
                "level",
                "is \"FT\" but the flow has a rate of strain; FT drops the stresslets a straining flow induces, so use \"FTS\" (FT is exact only for pure rotation or no flow)",
            ));
        }
        if let Domain::Periodic(lattice) = &domain {
            let shortest = lattice.shortest_vector();
            if shortest < 2.0 * radius {
                return Err(InputError::new(
                    "lattice",
                    format!("is too small: its shortest period {shortest} is less than a sphere diameter {}, so each sphere overlaps its own image", 2.0 * radius),
                ));
            }
            let (sx, sy, scale) = forces
                .iter()
                .fold((0.0, 0.0, 0.0), |(sx, sy, s), f| (sx + f[0], sy + f[1], s + f[0].abs() + f[1].abs()));
            if (sx * sx + sy * sy).sqrt() > 1e-12 * scale {
                return Err(InputError::new(
                    "forces",
                    format!("sum to ({sx:e}, {sy:e}) per cell; a doubly periodic monolayer cannot carry a net force (the flow it drives grows without bound away from the plane), so the external forces must sum to zero"),
                ));
            }
        }
        let s = Self { radius, viscosity, positions, forces, torques, domain, flow, level };
        if let Some((i, j, r)) = s.first_overlap() {
            return Err(InputError::new(
                format!("positions[{i}] and [{j}]"),
                format!("overlap: centre distance {r} < 2a = {}", 2.0 * radius),
            ));
        }
        Ok(s)
    }

    /// The overlapping pair `(i, j, r)`, `i < j`, with centre distance `r < 2a` (minimum image
    /// when periodic) that comes first in the order of `(i, j)`, if any. `O(N log N)` through
    /// [`close_pairs`].
    pub fn first_overlap(&self) -> Option<(usize, usize, f64)> {
        let d = 2.0 * self.radius;
        close_pairs(&self.domain, &self.positions, d).into_iter().find_map(|(i, j)| {
            let r = self.separation(i, j);
            let r = (r[0] * r[0] + r[1] * r[1]).sqrt();
            (r < d).then_some((i, j, r))
        })
    }

    /// `x_i − x_j` (the minimum image when periodic).
    pub fn separation(&self, i: usize, j: usize) -> [f64; 2] {
        let d = [self.positions[i][0] - self.positions[j][0], self.positions[i][1] - self.positions[j][1]];
        match &self.domain {
            Domain::Unbounded => d,
            Domain::Periodic(l) => l.minimum_image(d),
        }
    }

    /// Sphere radius `a`.
    pub fn radius(&self) -> f64 {
        self.radius
    }
    /// Fluid viscosity `μ`.
    pub fn viscosity(&self) -> f64 {
        self.viscosity
    }
    /// Centres (length).
    pub fn positions(&self) -> &[[f64; 2]] {
        &self.positions
    }
    /// External forces on the particles (force).
    pub fn forces(&self) -> &[[f64; 2]] {
        &self.forces
    }
    /// External torques about `z` (force × length).
    pub fn torques(&self) -> &[f64] {
        &self.torques
    }
    /// The domain (lattice in physical lengths).
    pub fn domain(&self) -> &Domain {
        &self.domain
    }
    /// The imposed flow.
    pub fn flow(&self) -> &LinearFlow {
        &self.flow
    }
    /// FT or FTS.
    pub fn level(&self) -> HydrodynamicLevel {
        self.level
    }
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.positions.len()
    }
    /// Never true: a suspension has at least one particle.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
    /// Area of the periodic cell, if any.
    pub fn cell_area(&self) -> Option<f64> {
        match &self.domain {
            Domain::Periodic(l) => Some(l.area()),
            Domain::Unbounded => None,
        }
    }
    /// Area fraction `c = Nπa²/A` of a periodic monolayer.
    pub fn area_fraction(&self) -> Option<f64> {
        self.cell_area().map(|a| self.len() as f64 * std::f64::consts::PI * self.radius * self.radius / a)
    }
}

/// Candidate pairs `(i, j)`, `i < j`, sorted and without repeats, that include every pair whose
/// centres are closer than `dist` (length; minimum image when periodic); callers measure the
/// distance themselves. The shared cell list of [`crate::geometry`]: [`crate::geometry::pairs_within`]
/// when periodic, [`crate::geometry::free_space_pairs`] in free space, `O(N)` for bounded density
/// instead of the `O(N²)` double loop (the fallback should the cell list refuse the positions).
pub fn close_pairs(domain: &Domain, positions: &[[f64; 2]], dist: f64) -> Vec<(usize, usize)> {
    let n = positions.len();
    let all = || (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).collect::<Vec<_>>();
    let mut out = match domain {
        Domain::Periodic(l) => match crate::geometry::pairs_within(l, positions, dist) {
            Ok(v) => v.into_iter().map(|(i, j, _)| (i, j)).collect(),
            Err(_) => all(),
        },
        Domain::Unbounded => {
            crate::geometry::free_space_pairs(positions, dist).into_iter().map(|(i, j, _)| (i, j)).collect()
        }
    };
    out.sort_unstable();
    out.dedup();
    out
}
