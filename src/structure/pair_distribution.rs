//! The anisotropic pair distribution function `g(r, θ)` of a periodic monolayer in the lab
//! (flow) frame, and its angular average `g(r)` (Hansen & McDonald, *Theory of Simple Liquids*,
//! 4th ed. 2013, §2.5; for sheared suspensions e.g. Morris & Katyal 2002, Phys. Fluids 14, 1920,
//! and Sierou & Brady 2002, J. Rheol. 46, 1031).
//!
//! Lengths in radii. `r = x_j + n − x_i` runs over every ordered pair `(i, j)`, `i ≠ j`, and every
//! periodic image `n` of the (sheared, strained) cell with `|r| < r_max`, plus each particle's own
//! images `(i, i, ±n)`: both `r_ij` and `r_ji = −r_ij` are counted, so the histogram is exactly
//! centrosymmetric, `count(r, θ) = count(r, θ + π)`. Since every image counts, `r_max` may
//! exceed half the cell (the minimum-image convention would cut it there). The pairs come from
//! [`crate::geometry::periodic_image_pairs`] (the shared cell list in the reduced basis of
//! [`Lattice::reduced`]). `θ` is the angle of `r` from the x axis (the flow direction of simple
//! shear), counter-clockwise, in `[0°, 360°)`.
//!
//! **Normalisation.** A bin `b` covers `r ∈ [r_b − Δr/2, r_b + Δr/2)` and
//! `θ ∈ [θ_b − Δθ/2, θ_b + Δθ/2)` (bin centres `θ_b = kΔθ`, so `0°, 60°, …` are centres when
//! `Δθ` divides `60°`). Its area is exactly `r_b Δr Δθ`, so an ideal gas of area density
//! `n = N/A` around each of the `N` particles puts `N n r_b Δr Δθ` counts in it per frame, and
//!
//! ```text
//!     g(r_b, θ_b) = count_b / (W r_b Δr Δθ),   W = Σ_frames N_f n_f = Σ_frames N_f² / A_f
//! ```
//!
//! i.e. `g = count / (N_frames · N · n · r Δr Δθ)` for a fixed `N` and area. With `n = N/A`
//! (not `(N − 1)/A`), uncorrelated positions give `g → 1 − 1/N`. The angular average is
//! `g(r_b) = Σ_θ count / (W · 2π r_b Δr)`, the mean of `g(r_b, θ)` over the `θ` bins. The
//! number of neighbours per particle between `r₁` and `r₂` is `∫ n g 2πr dr`, in bins
//! `Σ_b n g_b r_b Δr Δθ = Σ_b count_b / Σ_f N_f` (for constant `N`, `A`).

use crate::error::InputError;
use crate::geometry::pairs::check_positions;
use crate::geometry::periodic_image_pairs;
use crate::lattice::Lattice;
use std::f64::consts::PI;

/// The bins of a [`PairDistribution`]: `nr` radial bins of width `Δr = (r_max − r_min)/nr` from
/// `r_min` (radii), and `ntheta` angular bins of width `Δθ = 2π/ntheta` centred at `kΔθ`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairBins {
    r_min: f64,
    r_max: f64,
    nr: usize,
    ntheta: usize,
}

/// The standard bins of a run: `r ∈ [2, 8)` radii (contact to four diameters) in 60 bins of
/// `Δr = 0.1`, and 36 angular bins of `Δθ = 10°` (centres `0°, 10°, …, 350°`). A dense run of
/// 100 spheres at `c ≈ 0.5` puts about 3·10³ pair counts within `8a` into a frame, so 100 frames
/// give ~10² counts a bin (~10 % Poisson noise) in the 2160 bins.
pub const STANDARD_BINS: PairBins = PairBins { r_min: 2.0, r_max: 8.0, nr: 60, ntheta: 36 };

impl PairBins {
    /// Bins from `r_min ≥ 0` to `r_max > r_min` (radii, finite) in `nr ≥ 1` radial bins and an
    /// even `ntheta ≥ 2` of angular bins (even, so that `θ` and `θ + π` fall in bins exactly
    /// `ntheta/2` apart). At most 10⁷ bins in all.
    pub fn new(r_min: f64, r_max: f64, nr: usize, ntheta: usize) -> Result<Self, InputError> {
        if !(r_min.is_finite() && r_min >= 0.0) {
            return Err(InputError::new("r_min", format!("= {r_min} must be finite and ≥ 0 (radii)")));
        }
        if !(r_max.is_finite() && r_max > r_min) {
            return Err(InputError::new("r_max", format!("= {r_max} must be finite and above r_min = {r_min}")));
        }
        if nr == 0 {
            return Err(InputError::new("nr", "must be at least 1 radial bin"));
        }
        if ntheta < 2 || ntheta % 2 == 1 {
            return Err(InputError::new("ntheta", format!("= {ntheta} must be even and ≥ 2 (centrosymmetric bins)")));
        }
        if nr.saturating_mul(ntheta) > 10_000_000 {
            return Err(InputError::new("nr", format!("× ntheta = {nr} × {ntheta} exceeds 10⁷ bins")));
        }
        Ok(Self { r_min, r_max, nr, ntheta })
    }

    /// Inner edge of the first radial bin (radii).
    pub fn r_min(&self) -> f64 {
        self.r_min
    }
    /// Outer edge of the last radial bin (radii).
    pub fn r_max(&self) -> f64 {
        self.r_max
    }
    /// Number of radial bins.
    pub fn nr(&self) -> usize {
        self.nr
    }
    /// Number of angular bins.
    pub fn ntheta(&self) -> usize {
        self.ntheta
    }
    /// Radial bin width `Δr` (radii).
    pub fn dr(&self) -> f64 {
        (self.r_max - self.r_min) / self.nr as f64
    }
    /// Angular bin width `Δθ = 2π/ntheta` (radians).
    pub fn dtheta(&self) -> f64 {
        2.0 * PI / self.ntheta as f64
    }
    /// Centre `r_b` of radial bin `ir` (radii).
    pub fn r_centre(&self, ir: usize) -> f64 {
        self.r_min + (ir as f64 + 0.5) * self.dr()
    }
    /// Centre `θ_b = it·Δθ` of angular bin `it` (radians).
    pub fn theta_centre(&self, it: usize) -> f64 {
        it as f64 * self.dtheta()
    }
    /// Number of bins `nr · ntheta`; bin `ir·ntheta + it`.
    pub fn len(&self) -> usize {
        self.nr * self.ntheta
    }
    /// Never true (there is at least one bin); for clippy's `len` convention.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The radial bin of distance `r`, if `r_min ≤ r < r_max`.
    pub fn radial_bin(&self, r: f64) -> Option<usize> {
        if !(r >= self.r_min && r < self.r_max) {
            return None;
        }
        Some((((r - self.r_min) / self.dr()) as usize).min(self.nr - 1))
    }

    /// The angular bins of `d` and of `−d` (`ntheta/2` apart).
    fn angular_bins(&self, d: [f64; 2]) -> (usize, usize) {
        let t = d[1].atan2(d[0]) / self.dtheta() + 0.5;
        let it = (t.floor() as i64).rem_euclid(self.ntheta as i64) as usize;
        (it, (it + self.ntheta / 2) % self.ntheta)
    }
}

/// The pair counts of one configuration (what a run keeps per sample, to sum over a window known
/// only at the end).
#[derive(Clone, Debug, PartialEq)]
pub struct FrameCounts {
    /// Particles `N`.
    pub particles: u64,
    /// Cell area `A` (radii²).
    pub area: f64,
    /// Counts per bin, `ir·ntheta + it`.
    pub counts: Vec<u32>,
    /// Ordered pairs closer than `r_min` (not in any bin: overlapping or, for `r_min > 2`, close).
    pub below: u64,
}

impl FrameCounts {
    /// The counts of one configuration: `positions` in radii in the periodic cell `lattice`
    /// (any basis; positions need not be wrapped). Fails, naming `particles.positions`, for no
    /// or non-finite positions.
    pub fn of(bins: &PairBins, lattice: &Lattice, positions: &[[f64; 2]]) -> Result<Self, InputError> {
        check_positions(positions)?;
        let mut counts = vec![0u32; bins.len()];
        let mut below = 0u64;
        // (i, j, d), i < j: r_ij = d and r_ji = −d; (i, i, d): the own images at +d and −d
        for (_, _, d) in periodic_image_pairs(positions, lattice, bins.r_max) {
            let r = (d[0] * d[0] + d[1] * d[1]).sqrt();
            match bins.radial_bin(r) {
                Some(ir) => {
                    let (a, b) = bins.angular_bins(d);
                    counts[ir * bins.ntheta + a] += 1;
                    counts[ir * bins.ntheta + b] += 1;
                }
                None if r < bins.r_min => below += 2,
                None => {}
            }
        }
        Ok(Self { particles: positions.len() as u64, area: lattice.area(), counts, below })
    }
}

/// `g(r, θ)` accumulated over frames (see the module documentation for the normalisation).
#[derive(Clone, Debug, PartialEq)]
pub struct PairDistribution {
    bins: PairBins,
    counts: Vec<u64>,
    frames: u64,
    particles: u64,
    weight: f64,
    below: u64,
}

impl PairDistribution {
    /// An empty accumulator over `bins`.
    pub fn new(bins: PairBins) -> Self {
        Self { bins, counts: vec![0; bins.len()], frames: 0, particles: 0, weight: 0.0, below: 0 }
    }

    /// Adds one configuration (radii; see [`FrameCounts::of`]).
    pub fn add_frame(&mut self, lattice: &Lattice, positions: &[[f64; 2]]) -> Result<(), InputError> {
        let f = FrameCounts::of(&self.bins, lattice, positions)?;
        self.add(&f)
    }

    /// Adds the counts of one frame; fails when they are for other bins.
    pub fn add(&mut self, frame: &FrameCounts) -> Result<(), InputError> {
        if frame.counts.len() != self.counts.len() {
            return Err(InputError::new(
                "counts",
                format!("has {} bins, this distribution {}", frame.counts.len(), self.counts.len()),
            ));
        }
        if !(frame.area.is_finite() && frame.area > 0.0) {
            return Err(InputError::new("area", format!("= {} must be a finite positive cell area", frame.area)));
        }
        for (c, &f) in self.counts.iter_mut().zip(&frame.counts) {
            *c += f as u64;
        }
        self.frames += 1;
        self.particles += frame.particles;
        self.weight += (frame.particles as f64).powi(2) / frame.area;
        self.below += frame.below;
        Ok(())
    }

    /// The bins.
    pub fn bins(&self) -> &PairBins {
        &self.bins
    }
    /// Frames added.
    pub fn frames(&self) -> u64 {
        self.frames
    }
    /// `Σ_f N_f`: particle-frames (the centres the counts are around).
    pub fn particle_frames(&self) -> u64 {
        self.particles
    }
    /// Ordered pairs closer than `r_min`, summed over the frames.
    pub fn below(&self) -> u64 {
        self.below
    }
    /// Count of bin `(ir, it)`.
    pub fn count(&self, ir: usize, it: usize) -> u64 {
        self.counts[ir * self.bins.ntheta + it]
    }

    /// The ideal-gas count `W r_b Δr Δθ` of bin row `ir` (any `θ`), `W = Σ_f N_f²/A_f`.
    pub fn ideal_count(&self, ir: usize) -> f64 {
        self.weight * self.bins.r_centre(ir) * self.bins.dr() * self.bins.dtheta()
    }

    /// `g(r_b, θ_b)` of bin `(ir, it)`: count / ideal count (NaN before any frame).
    pub fn g(&self, ir: usize, it: usize) -> f64 {
        self.count(ir, it) as f64 / self.ideal_count(ir)
    }

    /// The angular average `g(r_b) = Σ_θ count / (W 2π r_b Δr)` of every radial bin.
    pub fn radial(&self) -> Vec<f64> {
        (0..self.bins.nr)
            .map(|ir| {
                let c: u64 = (0..self.bins.ntheta).map(|it| self.count(ir, it)).sum();
                c as f64 / (self.ideal_count(ir) * self.bins.ntheta as f64)
            })
            .collect()
    }

    /// Neighbours per particle with `r` in radial bins `from..to`: `∫ n g 2πr dr` over them,
    /// `Σ_b n g_b r_b Δr Δθ`, with `n = W/Σ_f N_f` the mean density.
    pub fn neighbours_in(&self, from: usize, to: usize) -> f64 {
        let n = self.weight / self.particles as f64;
        let (dr, dt) = (self.bins.dr(), self.bins.dtheta());
        let mut s = 0.0;
        for ir in from..to.min(self.bins.nr) {
            for it in 0..self.bins.ntheta {
                s += n * self.g(ir, it) * self.bins.r_centre(ir) * dr * dt;
            }
        }
        s
    }
}
