//! Reproducing periodic lattices for two-dimensional linear flows (theory.md §7).
//!
//! A doubly periodic monolayer in an imposed flow `u∞ = L·x` must have a periodic cell that moves
//! with the fluid: the basis advects as `B(t) = exp(Lt)·B0`. For a steady flow this is only usable
//! for long times if the lattice *reproduces*: there is a period `τ` and an integer matrix `M` with
//! `det M = 1` such that
//!
//! ```text
//! exp(Lτ)·B0 = B0·M,
//! ```
//!
//! i.e. the advected cell spans the same point set as the initial one. At every period the basis
//! `B0·M` is replaced by `B0` and particles are re-wrapped through fractional coordinates
//! (`s' = M s mod 1`); the lattice — and so every particle position modulo the lattice — is
//! unchanged, nothing physical jumps.
//!
//! Constructions, by the sign of `Δ = −det L` (with `L² = Δ I`):
//!
//! * **hyperbolic** (`Δ > 0`, strain-dominated): Kraynik & Reinelt (1992), "Extensional motions of
//!   spatially periodic lattices", Int. J. Multiphase Flow 18, 1045, for planar elongation; Hunt,
//!   Bernardi & Todd (2010), "A new algorithm for extended nonequilibrium molecular dynamics
//!   simulations of mixed flow", J. Chem. Phys. 133, 154116, for mixed (strain + rotation) flows.
//!   `B0 = [e+ e−]·diag(ρ, 1)·[q+ q−]⁻¹` with `e±` the eigenvectors of `L`, `q±` those of `M`,
//!   and `ρ` chosen so that `b1 ⟂ b2` (a rectangular cell); `τ = ln μ / s` with `μ` the larger
//!   eigenvalue of `M` and `s = √Δ`.
//! * **parabolic** (`Δ = 0`, simple shear and its rotations): Lees & Edwards (1972), "The computer
//!   study of transport processes under extreme conditions", J. Phys. C 5, 1921.
//!   `M = [[1, ±1], [0, 1]]` in the flow's own frame, `γτ = Lx/Ly`.
//! * **elliptic** (`Δ < 0`, rotation-dominated): `exp(Lt)` is periodic with period `2π/ω`,
//!   `ω = √−Δ`; with `P = [v, Lv/ω]` a square cell in normal-form coordinates repeats at
//!   `π/(2ω)`, a hexagonal one at `π/(3ω)`.
//! * **quiescent** (`L = 0`): any fixed cell (square), `τ = ∞`.
//!
//! Close to shear the Kraynik–Reinelt map gives thin cells (minimum spacing `∝ λ^{1/4}`,
//! lattice-table.md); [`ReproducingLattice::with_map`] takes a caller's `M` of larger trace and
//! [`ReproducingLattice::automatic`] searches small integer maps for the fattest cell over a period.
//!
//! In a time stepper, call [`ReproducingLattice::wrap_positions`] with the new time after every step
//! (or [`ReproducingLattice::remap_positions`] when [`ReproducingLattice::period_index`] has
//! advanced): wrapping into the current cell is always legitimate because the lattice is the same
//! point set before and after a remap.
//!
//! Units: lengths are whatever the caller's area is in (the library uses the sphere radius),
//! times are in the units of `1/L`.

use super::Lattice;
use crate::error::InputError;
use crate::flow::{FlowClass, LinearFlow};
use std::f64::consts::PI;

type Mat = [[f64; 2]; 2];
/// An integer 2×2 matrix, row-major (`m[i][j]`), acting on column vectors of fractional
/// coordinates.
pub type IntMat = [[i64; 2]; 2];

/// The Kraynik–Reinelt map `M = [[2, 1], [1, 1]]` (trace 3, `μ = (3 + √5)/2`), the default for
/// hyperbolic flows (Kraynik & Reinelt 1992; theory.md §7).
pub const KRAYNIK_REINELT_MAP: IntMat = [[2, 1], [1, 1]];

/// Number of sample points per period used by [`ReproducingLattice::worst_image_spacing`] before
/// the minimum is refined by golden-section search.
pub const SPACING_SAMPLES: usize = 2000;

/// Largest `|M_ij|` tried by the automatic choice of map for hyperbolic flows.
pub const AUTO_MAX_ENTRY: i64 = 8;
/// Largest trace of `M` tried by the automatic choice of map for hyperbolic flows.
pub const AUTO_MAX_TRACE: i64 = 16;

fn mat_mul(a: Mat, b: Mat) -> Mat {
    [
        [a[0][0] * b[0][0] + a[0][1] * b[1][0], a[0][0] * b[0][1] + a[0][1] * b[1][1]],
        [a[1][0] * b[0][0] + a[1][1] * b[1][0], a[1][0] * b[0][1] + a[1][1] * b[1][1]],
    ]
}

fn mat_vec(a: Mat, x: [f64; 2]) -> [f64; 2] {
    [a[0][0] * x[0] + a[0][1] * x[1], a[1][0] * x[0] + a[1][1] * x[1]]
}

fn det(a: Mat) -> f64 {
    a[0][0] * a[1][1] - a[0][1] * a[1][0]
}

fn inverse(a: Mat) -> Mat {
    let d = det(a);
    [[a[1][1] / d, -a[0][1] / d], [-a[1][0] / d, a[0][0] / d]]
}

fn to_f64(m: IntMat) -> Mat {
    [[m[0][0] as f64, m[0][1] as f64], [m[1][0] as f64, m[1][1] as f64]]
}

fn int_det(m: IntMat) -> i64 {
    m[0][0] * m[1][1] - m[0][1] * m[1][0]
}

fn norm(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}

fn unit(a: [f64; 2]) -> [f64; 2] {
    let n = norm(a);
    [a[0] / n, a[1] / n]
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// Basis matrix `B = [b1 b2]` (columns) of a lattice.
fn matrix_of(l: &Lattice) -> Mat {
    let (b1, b2) = l.basis();
    [[b1[0], b2[0]], [b1[1], b2[1]]]
}

/// A lattice from a basis matrix, without the degeneracy check (used for advected cells, which
/// have `det = det B0` by construction).
fn lattice_of(b: Mat) -> Lattice {
    Lattice { b1: [b[0][0], b[1][0]], b2: [b[0][1], b[1][1]] }
}

/// `x − ⌊x⌋`, guaranteed to lie in `[0, 1)` (the naive form can round to `1.0` for tiny negative
/// `x`).
fn frac(x: f64) -> f64 {
    let f = x - x.floor();
    if f >= 1.0 {
        0.0
    } else {
        f
    }
}

/// Even and odd parts of `exp(Lt) = c(x)·I + t·S(x)·L`, `x = Δt²`: `c = cosh √x`,
/// `S = sinh √x / √x` (analytically continued to `x ≤ 0` as `cos`, `sin`). A Taylor series is used
/// for `|x| ≤ 1`, so the parabolic limit `Δ → 0` has no `0/0`.
fn even_odd(x: f64) -> (f64, f64) {
    if x.abs() <= 1.0 {
        // c = Σ x^k/(2k)!, S = Σ x^k/(2k+1)!; 14 terms reach 1/28! ≈ 3e-30.
        let (mut c, mut s) = (0.0, 0.0);
        let (mut tc, mut ts) = (1.0, 1.0);
        for k in 0..14 {
            c += tc;
            s += ts;
            let k2 = 2.0 * k as f64;
            tc *= x / ((k2 + 1.0) * (k2 + 2.0));
            ts *= x / ((k2 + 2.0) * (k2 + 3.0));
        }
        (c, s)
    } else if x > 0.0 {
        let r = x.sqrt();
        (r.cosh(), r.sinh() / r)
    } else {
        let r = (-x).sqrt();
        (r.cos(), r.sin() / r)
    }
}

/// The deformation gradient `F(t) = exp(Lt)` of the imposed flow `u∞ = L·x` (dimensionless; `t` in
/// units of `1/L`), in closed form from `L² = Δ I` (theory.md §7): `cosh(st) I + sinh(st)/s L`
/// (hyperbolic, `s = √Δ`), `I + tL` (parabolic), `cos(ωt) I + sin(ωt)/ω L` (elliptic,
/// `ω = √−Δ`). For `|Δ| t² ≤ 1` the even and odd parts are summed as Taylor series, so the result is
/// accurate to round-off as `Δ → 0`. `det F = 1` because `L` is traceless.
pub fn deformation(flow: &LinearFlow, t: f64) -> [[f64; 2]; 2] {
    let l = flow.gradient();
    let (c, s) = even_odd(flow.discriminant() * t * t);
    let ts = t * s;
    [[c + ts * l[0][0], ts * l[0][1]], [ts * l[1][0], c + ts * l[1][1]]]
}

/// Largest singular value of `L` (1/time): for the four-roll family `L = G[[0,1],[λ,0]]`, `|λ| ≤ 1`,
/// it is the rate `G`, so `τ·G` is the "period in strain units" of lattice-table.md.
pub fn flow_rate_scale(flow: &LinearFlow) -> f64 {
    // computed on L divided by the power of two nearest its largest entry (exact), so that
    // |L|⁴ neither overflows nor underflows anywhere in the accepted rate range
    let m = flow.gradient().iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    if m == 0.0 {
        return 0.0;
    }
    let k = 2f64.powi(-(m.log2().round() as i32));
    let l = flow.gradient().map(|r| r.map(|v| v * k));
    let f2: f64 = l.iter().flatten().map(|v| v * v).sum();
    let d = det(l).abs();
    let disc = (f2 * f2 - 4.0 * d * d).max(0.0).sqrt();
    (0.5 * (f2 + disc)).sqrt() / k
}

/// Cell shape used for elliptic (rotation-dominated) flows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum EllipticCell {
    /// A square in normal-form coordinates (a rectangle of aspect `|v|ω/|Lv|` in the plane),
    /// repeating after a quarter turn, `τ = π/(2ω)`.
    #[default]
    Square,
    /// A hexagonal lattice in normal-form coordinates, repeating after a sixth of a turn,
    /// `τ = π/(3ω)`.
    Hexagonal,
}

/// How the integer map `M` is chosen for hyperbolic (strain-dominated) flows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum HyperbolicMap {
    /// The Kraynik–Reinelt map `[[2, 1], [1, 1]]` (theory.md §7).
    #[default]
    KraynikReinelt,
    /// A caller-chosen integer `M` with `det M = 1` and `tr M ≥ 3` (larger traces suit
    /// nearly-shear flows; lattice-table.md: at λ = 0.1, `[[1, 4], [1, 5]]`).
    Given(IntMat),
    /// The automatic choice: among all integer `M` with `det M = 1`, `3 ≤ tr M ≤ AUTO_MAX_TRACE`
    /// and `|M_ij| ≤ AUTO_MAX_ENTRY`, and both rectangular cells of each, the one whose worst image
    /// spacing over a period is largest (ties to the smaller trace). See
    /// [`ReproducingLattice::automatic`].
    Automatic,
}

/// Options for building a [`ReproducingLattice`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReproducingOptions {
    /// Choice of `M` for hyperbolic flows.
    pub hyperbolic_map: HyperbolicMap,
    /// Aspect ratio `Lx/Ly` of the Lees–Edwards cell (parabolic flows): `Lx` along the flow
    /// direction, `Ly` along the gradient. Default 1 (square).
    pub shear_aspect: f64,
    /// Cell for elliptic flows.
    pub elliptic_cell: EllipticCell,
}

impl Default for ReproducingOptions {
    fn default() -> Self {
        Self { hyperbolic_map: HyperbolicMap::KraynikReinelt, shear_aspect: 1.0, elliptic_cell: EllipticCell::Square }
    }
}

/// A periodic cell that moves with the linear flow `u∞ = L·x` and reproduces itself:
/// `exp(Lτ)·B0 = B0·M` with `M` integer, `det M = 1` (theory.md §7; Kraynik & Reinelt 1992,
/// Lees & Edwards 1972, Hunt, Bernardi & Todd 2010). The cell area `A = |det B0|` is conserved
/// (the flow is area preserving). Lengths in the units of `A` (sphere radii inside the library),
/// times in units of `1/L`.
#[derive(Clone, Debug, PartialEq)]
pub struct ReproducingLattice {
    flow: LinearFlow,
    class: FlowClass,
    area: f64,
    b0: Mat,
    period: f64,
    map: IntMat,
    /// Unit eigenvectors `(e+, e−)` of `L` (hyperbolic flows only).
    eigenvectors: Option<([f64; 2], [f64; 2])>,
}

/// Build the hyperbolic cell for map `m`; `root` picks which root ρ of the rectangularity
/// condition is used (0: the positive one by preference, 1: the other one). When `b1 ⟂ b2` has no
/// real root, `fallback` scans ρ for the best worst-case spacing instead (else `None`).
fn hyperbolic_cell(
    flow: &LinearFlow,
    area: f64,
    m: IntMat,
    root: usize,
    fallback: bool,
) -> Option<(Mat, f64, [f64; 2], [f64; 2])> {
    let l = flow.gradient();
    let s = flow.discriminant().sqrt();
    let (a, b, c) = (l[0][0], l[0][1], l[1][0]);
    let eig = |lam: f64| {
        let u = [b, lam - a];
        let v = [lam + a, c];
        unit(if norm(u) >= norm(v) { u } else { v })
    };
    let mut ep = eig(s);
    if ep[0] < 0.0 || (ep[0] == 0.0 && ep[1] < 0.0) {
        ep = [-ep[0], -ep[1]];
    }
    let mut em = eig(-s);
    if cross(ep, em) < 0.0 {
        em = [-em[0], -em[1]];
    }
    let mf = to_f64(m);
    let tr = mf[0][0] + mf[1][1];
    let mu = 0.5 * (tr + (tr * tr - 4.0).sqrt());
    let meig = |lam: f64| {
        let u = [mf[0][1], lam - mf[0][0]];
        let v = [lam - mf[1][1], mf[1][0]];
        if norm(u) >= norm(v) {
            u
        } else {
            v
        }
    };
    let q = [[meig(mu)[0], meig(1.0 / mu)[0]], [meig(mu)[1], meig(1.0 / mu)[1]]];
    let w = inverse(q);
    // b1·b2 = ρ² w11 w12 + ρ cosθ (w11 w22 + w21 w12) + w21 w22 with cosθ = e+·e−.
    let cos = dot(ep, em);
    let a2 = w[0][0] * w[0][1];
    let a1 = cos * (w[0][0] * w[1][1] + w[1][0] * w[0][1]);
    let a0 = w[1][0] * w[1][1];
    let scale = a2.abs().max(a1.abs()).max(a0.abs());
    let mut roots: Vec<f64> = Vec::new();
    if a2.abs() <= 1e-14 * scale {
        if a1 != 0.0 {
            roots.push(-a0 / a1);
        }
    } else {
        let disc = a1 * a1 - 4.0 * a2 * a0;
        if disc >= 0.0 {
            let sq = disc.sqrt();
            let qq = -0.5 * (a1 + a1.signum() * sq);
            if qq != 0.0 {
                roots.push(qq / a2);
                roots.push(a0 / qq);
            } else {
                roots.push(0.0);
            }
        }
    }
    roots.retain(|r| r.is_finite() && *r != 0.0);
    // positive root first
    roots.sort_by(|x, y| y.partial_cmp(x).unwrap_or(std::cmp::Ordering::Equal));
    let rho = if roots.is_empty() {
        // No rectangular cell for this M: fall back to the ρ that maximises the worst spacing.
        if root > 0 || !fallback {
            return None;
        }
        let mut best = (f64::NEG_INFINITY, 1.0);
        for sign in [1.0, -1.0] {
            for k in -60..=60 {
                let r = sign * 10f64.powf(k as f64 / 20.0);
                let bb = scaled_cell(ep, em, r, w, area);
                let sp = coarse_worst_spacing(flow, bb, (mu.ln()) / s, area, 100);
                if sp > best.0 {
                    best = (sp, r);
                }
            }
        }
        best.1
    } else {
        *roots.get(root)?
    };
    let b0 = scaled_cell(ep, em, rho, w, area);
    Some((b0, mu.ln() / s, ep, em))
}

/// `[e+ e−]·diag(ρ, 1)·W`, scaled to area `area`.
fn scaled_cell(ep: [f64; 2], em: [f64; 2], rho: f64, w: Mat, area: f64) -> Mat {
    let e = [[ep[0] * rho, em[0]], [ep[1] * rho, em[1]]];
    let b = mat_mul(e, w);
    let f = (area / det(b).abs()).sqrt();
    [[b[0][0] * f, b[0][1] * f], [b[1][0] * f, b[1][1] * f]]
}

fn spacing_at(flow: &LinearFlow, b0: Mat, t: f64, area: f64) -> f64 {
    lattice_of(mat_mul(deformation(flow, t), b0)).shortest_vector() / area.sqrt()
}

fn coarse_worst_spacing(flow: &LinearFlow, b0: Mat, period: f64, area: f64, n: usize) -> f64 {
    (0..=n).map(|i| spacing_at(flow, b0, period * i as f64 / n as f64, area)).fold(f64::INFINITY, f64::min)
}

/// Minimum over `t ∈ [0, period]` of the image spacing: `n` samples, then golden-section
/// refinement of the bracket around the smallest sample. Returns `(t_min, spacing)`.
fn worst_spacing(flow: &LinearFlow, b0: Mat, period: f64, area: f64, n: usize) -> (f64, f64) {
    let f = |t: f64| spacing_at(flow, b0, t, area);
    let h = period / n as f64;
    let mut best = (0.0, f(0.0));
    for i in 1..=n {
        let t = h * i as f64;
        let v = f(t);
        if v < best.1 {
            best = (t, v);
        }
    }
    let (mut lo, mut hi) = ((best.0 - h).max(0.0), (best.0 + h).min(period));
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..80 {
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = f(x2);
        }
        if hi - lo <= 1e-15 * period {
            break;
        }
    }
    for (t, v) in [(x1, f1), (x2, f2)] {
        if v < best.1 {
            best = (t, v);
        }
    }
    best
}

impl ReproducingLattice {
    /// The default reproducing lattice for `flow` with cell area `area` (> 0, finite; units of
    /// length², the sphere radius squared inside the library): Kraynik–Reinelt map for hyperbolic
    /// flows, a square Lees–Edwards cell for shear, a square normal-form cell for elliptic flows, a
    /// fixed square for no flow (theory.md §7).
    pub fn new(flow: &LinearFlow, area: f64) -> Result<Self, InputError> {
        Self::with_options(flow, area, ReproducingOptions::default())
    }

    /// As [`ReproducingLattice::new`] but with the automatic choice of `M` for hyperbolic flows
    /// (other classes are unchanged). Rule: every integer `M` with `det M = 1`,
    /// `3 ≤ tr M ≤ AUTO_MAX_TRACE` (= 16) and `|M_ij| ≤ AUTO_MAX_ENTRY` (= 8) is tried with both
    /// rectangular cells (the two roots ρ of `b1·b2 = 0`); each is scored by its worst image
    /// spacing over one period (100 samples), the best ten are re-scored finely (as
    /// [`ReproducingLattice::worst_image_spacing`]) and the best of those is kept, ties going to the
    /// smaller trace. This keeps the cell fat close to shear, where the Kraynik–Reinelt map gives a
    /// cell whose spacing falls like λ^{1/4} (lattice-table.md).
    pub fn automatic(flow: &LinearFlow, area: f64) -> Result<Self, InputError> {
        Self::with_options(
            flow,
            area,
            ReproducingOptions { hyperbolic_map: HyperbolicMap::Automatic, ..Default::default() },
        )
    }

    /// A hyperbolic reproducing lattice with a caller-chosen integer map `map` (`det = 1`,
    /// `tr ≥ 3`). Errors if the flow is not hyperbolic or `map` is unsuitable.
    pub fn with_map(flow: &LinearFlow, area: f64, map: IntMat) -> Result<Self, InputError> {
        if flow.class() != FlowClass::Hyperbolic {
            return Err(InputError::new(
                "map",
                "a caller-chosen map M applies only to hyperbolic (strain-dominated, −det L > 0) flows",
            ));
        }
        Self::with_options(
            flow,
            area,
            ReproducingOptions { hyperbolic_map: HyperbolicMap::Given(map), ..Default::default() },
        )
    }

    /// The reproducing lattice for `flow`, cell area `area`, with the given options. Errors
    /// (naming the offending item) for non-finite or non-positive `area`, a non-finite or
    /// non-positive `shear_aspect`, or a given map with `det M ≠ 1` or `tr M < 3`.
    pub fn with_options(flow: &LinearFlow, area: f64, options: ReproducingOptions) -> Result<Self, InputError> {
        if !area.is_finite() {
            return Err(InputError::new("area", format!("must be finite, got {area}")));
        }
        if area <= 0.0 {
            return Err(InputError::new("area", format!("must be positive (a cell area), got {area}")));
        }
        let class = flow.class();
        let l = flow.gradient();
        let base = Self {
            flow: *flow,
            class,
            area,
            b0: [[0.0; 2]; 2],
            period: 0.0,
            map: [[1, 0], [0, 1]],
            eigenvectors: None,
        };
        match class {
            FlowClass::Quiescent => {
                let side = area.sqrt();
                Ok(Self { b0: [[side, 0.0], [0.0, side]], period: f64::INFINITY, ..base })
            }
            FlowClass::Parabolic => {
                let aspect = options.shear_aspect;
                if !aspect.is_finite() || aspect <= 0.0 {
                    return Err(InputError::new(
                        "shear_aspect",
                        format!("must be a finite positive ratio Lx/Ly, got {aspect}"),
                    ));
                }
                // L = γ e1 e2ᵀ with e1 the flow direction (range of L) and e2 = e1 rotated by +90°.
                let c0 = [l[0][0], l[1][0]];
                let c1 = [l[0][1], l[1][1]];
                let mut e1 = unit(if norm(c0) >= norm(c1) { c0 } else { c1 });
                if e1[0] < 0.0 || (e1[0] == 0.0 && e1[1] < 0.0) {
                    e1 = [-e1[0], -e1[1]];
                }
                let e2 = [-e1[1], e1[0]];
                let gamma = dot(e1, mat_vec(l, e2));
                let lx = (area * aspect).sqrt();
                let ly = (area / aspect).sqrt();
                let b0 = [[lx * e1[0], ly * e2[0]], [lx * e1[1], ly * e2[1]]];
                let sign = if gamma >= 0.0 { 1 } else { -1 };
                Ok(Self { b0, period: aspect / gamma.abs(), map: [[1, sign], [0, 1]], ..base })
            }
            FlowClass::Elliptic => {
                let omega = (-flow.discriminant()).sqrt();
                // v along a zero direction of the strain-rate form (v·Lv = 0), so P = [v, Lv/ω]
                // has orthogonal columns; of the two, the one with |Lv|/ω ≤ |v|.
                let e = flow.strain_rate();
                let phi = 0.5 * e.xy.atan2(e.xx);
                let cands = [phi + 0.25 * PI, phi - 0.25 * PI].map(|a| [a.cos(), a.sin()]);
                let lv = |v: [f64; 2]| norm(mat_vec(l, v));
                let v = if lv(cands[0]) <= lv(cands[1]) { cands[0] } else { cands[1] };
                let lvv = mat_vec(l, v);
                let sigma = if cross(v, lvv) >= 0.0 { 1.0 } else { -1.0 };
                let p = [[v[0], sigma * lvv[0] / omega], [v[1], sigma * lvv[1] / omega]];
                let (h, turn, period): (Mat, f64, f64) = match options.elliptic_cell {
                    EllipticCell::Square => ([[1.0, 0.0], [0.0, 1.0]], 0.5 * PI, 0.5 * PI / omega),
                    EllipticCell::Hexagonal => ([[1.0, 0.5], [0.0, 0.75f64.sqrt()]], PI / 3.0, PI / (3.0 * omega)),
                };
                let a = sigma * turn;
                let r = [[a.cos(), -a.sin()], [a.sin(), a.cos()]];
                let mf = mat_mul(inverse(h), mat_mul(r, h));
                let map = [
                    [mf[0][0].round() as i64, mf[0][1].round() as i64],
                    [mf[1][0].round() as i64, mf[1][1].round() as i64],
                ];
                let b = mat_mul(p, h);
                let f = (area / det(b).abs()).sqrt();
                let b0 = [[b[0][0] * f, b[0][1] * f], [b[1][0] * f, b[1][1] * f]];
                Ok(Self { b0, period, map, ..base })
            }
            FlowClass::Hyperbolic => {
                let map = match options.hyperbolic_map {
                    HyperbolicMap::KraynikReinelt => KRAYNIK_REINELT_MAP,
                    HyperbolicMap::Given(m) => {
                        if int_det(m) != 1 {
                            return Err(InputError::new(
                                "map",
                                format!("must have det M = 1 (got {}) to map the lattice onto itself", int_det(m)),
                            ));
                        }
                        if m[0][0] + m[1][1] < 3 {
                            return Err(InputError::new(
                                "map",
                                format!(
                                    "must have trace ≥ 3 (got {}) to reproduce a strain-dominated flow (eigenvalues μ, 1/μ > 0)",
                                    m[0][0] + m[1][1]
                                ),
                            ));
                        }
                        m
                    }
                    HyperbolicMap::Automatic => return Ok(Self::automatic_hyperbolic(flow, area, base)),
                };
                let (b0, period, ep, em) = hyperbolic_cell(flow, area, map, 0, true).ok_or_else(|| {
                    InputError::new("map", "gives no usable cell for this flow (internal construction failed)")
                })?;
                Ok(Self { b0, period, map, eigenvectors: Some((ep, em)), ..base })
            }
        }
    }

    fn automatic_hyperbolic(flow: &LinearFlow, area: f64, base: Self) -> Self {
        let mut scored: Vec<(f64, i64, IntMat, usize)> = Vec::new();
        let k = AUTO_MAX_ENTRY;
        for a in -k..=k {
            for d in -k..=k {
                let tr = a + d;
                if !(3..=AUTO_MAX_TRACE).contains(&tr) {
                    continue;
                }
                for b in -k..=k {
                    for c in -k..=k {
                        let m = [[a, b], [c, d]];
                        if int_det(m) != 1 {
                            continue;
                        }
                        for root in 0..2 {
                            if let Some((b0, period, _, _)) = hyperbolic_cell(flow, area, m, root, false) {
                                let sp = coarse_worst_spacing(flow, b0, period, area, 100);
                                if sp.is_finite() {
                                    scored.push((sp, tr, m, root));
                                }
                            }
                        }
                    }
                }
            }
        }
        scored.sort_by(|x, y| y.0.partial_cmp(&x.0).unwrap_or(std::cmp::Ordering::Equal).then(x.1.cmp(&y.1)));
        let mut finalists: Vec<(i64, IntMat, usize)> = vec![(3, KRAYNIK_REINELT_MAP, 0)];
        finalists.extend(scored.iter().take(10).map(|&(_, tr, m, root)| (tr, m, root)));
        let mut best: Option<(f64, i64, Self)> = None;
        for (tr, m, root) in finalists {
            let Some((b0, period, ep, em)) = hyperbolic_cell(flow, area, m, root, false) else { continue };
            let sp = worst_spacing(flow, b0, period, area, SPACING_SAMPLES).1;
            let better = match &best {
                None => true,
                Some((bs, btr, _)) => sp > bs + 1e-6 || ((sp - bs).abs() <= 1e-6 && tr < *btr),
            };
            if better {
                best = Some((sp, tr, Self { b0, period, map: m, eigenvectors: Some((ep, em)), ..base.clone() }));
            }
        }
        match best {
            Some((_, _, lat)) => lat,
            None => {
                let (b0, period, ep, em) = hyperbolic_cell(flow, area, KRAYNIK_REINELT_MAP, 0, true)
                    .expect("Kraynik–Reinelt cell always exists");
                Self { b0, period, map: KRAYNIK_REINELT_MAP, eigenvectors: Some((ep, em)), ..base }
            }
        }
    }

    /// The imposed flow.
    pub fn flow(&self) -> &LinearFlow {
        &self.flow
    }

    /// Class of the flow (by the sign of `Δ = −det L`), which decides the construction.
    pub fn class(&self) -> FlowClass {
        self.class
    }

    /// Cell area `A = |det B0|` (length², conserved by the flow).
    pub fn area(&self) -> f64 {
        self.area
    }

    /// The initial (and post-remap) cell `B0` (length units). Its handedness is whatever the
    /// construction gives for the fixed `M` (for hyperbolic flows `det B0 = −A` is common, e.g.
    /// for the four-roll family); [`Lattice::area`] is `|det B0|` and [`Lattice::reduced`] is always
    /// right-handed.
    pub fn initial_basis(&self) -> Lattice {
        lattice_of(self.b0)
    }

    /// The period `τ` (time, units of `1/L`) after which `exp(Lτ)·B0 = B0·M`; `∞` for no flow.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// The integer map `M` (`det M = 1`) with `exp(Lτ)·B0 = B0·M`.
    pub fn map(&self) -> IntMat {
        self.map
    }

    /// Unit eigenvectors `(e+, e−)` of `L` for eigenvalues `±√Δ` (hyperbolic flows only):
    /// the extension and compression axes.
    pub fn eigenvectors(&self) -> Option<([f64; 2], [f64; 2])> {
        self.eigenvectors
    }

    /// Index `n = ⌊t/τ⌋` of the period containing time `t` (0 for no flow). Times within a relative
    /// `1e-12` below a period boundary count as the next period, so that `t = nτ` computed in
    /// floating point gives the freshly remapped cell `B0`.
    pub fn period_index(&self, t: f64) -> i64 {
        if !self.period.is_finite() {
            return 0;
        }
        let x = t / self.period;
        let mut n = x.floor();
        if x - n > 1.0 - 1e-12 {
            n += 1.0;
        }
        n as i64
    }

    /// Time since the last remap, `t − nτ`, in `[0, τ)` (up to the boundary tolerance of
    /// [`ReproducingLattice::period_index`]).
    pub fn phase(&self, t: f64) -> f64 {
        if !self.period.is_finite() {
            return t;
        }
        let n = self.period_index(t) as f64;
        (t - n * self.period).max(0.0)
    }

    /// The current cell at time `t`: `exp(L(t − nτ))·B0` with `n` the period index, i.e. the
    /// advected cell with a remap `B0·M → B0` at every period (theory.md §7). Same lattice as
    /// `exp(Lt)·B0` for all `t`, but never more deformed than within one period. For no flow, `B0`.
    pub fn basis_at(&self, t: f64) -> Lattice {
        if !self.period.is_finite() {
            return lattice_of(self.b0);
        }
        lattice_of(mat_mul(deformation(&self.flow, self.phase(t)), self.b0))
    }

    /// The Gauss–Lagrange reduced form of [`ReproducingLattice::basis_at`] (for minimum-image and
    /// neighbour searches).
    pub fn reduced_basis_at(&self, t: f64) -> Lattice {
        self.basis_at(t).reduced()
    }

    /// Shortest lattice vector at time `t` divided by `√A` (dimensionless).
    pub fn image_spacing_at(&self, t: f64) -> f64 {
        self.basis_at(t).shortest_vector() / self.area.sqrt()
    }

    /// The worst (smallest) image spacing over a period: `min_t |shortest lattice vector| / √A`,
    /// sampled at [`SPACING_SAMPLES`] points per period and refined by golden-section search
    /// around the smallest sample (lattice-table.md, "min spacing"). Dimensionless; 1.0746 would
    /// be a hexagonal cell, 1 a square one.
    pub fn worst_image_spacing(&self) -> f64 {
        self.worst_image_spacing_with_time().1
    }

    /// As [`ReproducingLattice::worst_image_spacing`], also returning the time within the period
    /// at which it occurs: `(t, spacing)`.
    pub fn worst_image_spacing_with_time(&self) -> (f64, f64) {
        if !self.period.is_finite() {
            return (0.0, lattice_of(self.b0).shortest_vector() / self.area.sqrt());
        }
        worst_spacing(&self.flow, self.b0, self.period, self.area, SPACING_SAMPLES)
    }

    /// The remap of fractional coordinates at a period boundary: a particle at fractional
    /// coordinates `s` with respect to the old basis `B0·M` has `s' = M s mod 1` with respect to
    /// `B0`, each component in `[0, 1)`. The Cartesian position changes by a lattice vector only.
    pub fn remap_fractional(&self, s: [f64; 2]) -> [f64; 2] {
        let m = to_f64(self.map);
        let t = mat_vec(m, s);
        [frac(t[0]), frac(t[1])]
    }

    /// Re-wraps Cartesian particle positions (length units) into the cell `B0·[0, 1)²` at a period
    /// boundary (theory.md §7): each position moves by a lattice vector, so its equivalence class
    /// modulo the lattice — the physical configuration — is unchanged. Equivalent to
    /// [`ReproducingLattice::remap_fractional`] but computed directly from `B0⁻¹ x` for accuracy.
    pub fn remap_positions(&self, positions: &mut [[f64; 2]]) {
        self.wrap_positions(0.0, positions);
    }

    /// Wraps Cartesian positions into the current cell `basis_at(t)·[0, 1)²`.
    pub fn wrap_positions(&self, t: f64, positions: &mut [[f64; 2]]) {
        let b = matrix_of(&self.basis_at(t));
        let bi = inverse(b);
        for x in positions.iter_mut() {
            let s = mat_vec(bi, *x);
            *x = mat_vec(b, [frac(s[0]), frac(s[1])]);
        }
    }
}
