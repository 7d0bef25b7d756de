//! The O(c²) particle stress of a dilute monolayer in simple shear from pair theory: the
//! pair distribution that the two-sphere trajectories set up (smooth, or rough with
//! frictionless hard contact at gap δ), integrated against the exact pair stresslets.
//!
//! This is the route independent of the many-body runs: no time stepping, no periodic cell,
//! only the exact two-sphere problem (`twobody`; the dense SD solver of an isolated pair with
//! the near field out to [`crate::lubrication::MAX_CUTOFF`], which *is* the exact two-body
//! resistance problem, since `M∞⁻¹ = R2B∞` for a lone pair).
//!
//! # Pair distribution
//!
//! Units `a = μ = γ̇ = 1`, shear `u∞ = (y, 0)`, `E = [[0, ½], [½, 0]]`, `r = x² − x¹ = r(cos θ, sin θ)`.
//! Off contact the relative velocity is Batchelor & Green's (1972, JFM 56:375),
//! `ṙ = α (d·E·d) r + β [E·r − (d·E·d) r] + Ω∞ × r` with `α = 1 − A(r)`, `β = 1 − B(r)`
//! (`twobody::relative_motion`). The steady pair probability `g` obeys the *two-dimensional*
//! conservation law `∇·(g ṙ) = 0` (the monolayer's pairs stay in the plane), whose radial
//! solution with `g → 1` upstream is, by the same steps as Batchelor & Green's in 3D (there the
//! exponent has 3 where the plane has 2; derived in docs/theory.md "Dilute pair theory"),
//!
//! ```text
//! g_BG(r) = (1/α(r)) exp( ∫_r^∞ 2(α − β)/(α r') dr' ).
//! ```
//!
//! Because `g_BG ṙ` is divergence-free it has a stream function, constant on every trajectory:
//!
//! ```text
//! ψ(r, θ) = F(r) − G(r) cos 2θ,   F' = g_BG r/2,   G = g_BG α r²/4,
//! ```
//!
//! (far away `ψ → y²/2 + K∞`, `K∞ = lim (F − r²/4)`). `ψ` grows with `r` on every ray, so the
//! level sets are the trajectories: a level `ψ > K∞` comes from and goes to `x = ∓∞`; a level
//! `ψ < K∞` is a closed orbit around the reference sphere (they extend to infinity along the
//! flow axis in the plane of shear). The smallest centre distance of an orbit is on the `y` axis,
//! `ψ(r, π/2) = F + G`, so the limiting open trajectory `F + G = K∞` fixes the **critical gap**
//! `h_c`: roughness `δ > h_c` destroys every closed orbit and deflects the open ones with
//! upstream offset `y∞ < y_c`, `y_c² = 2(ψ_c − K∞)`, `ψ_c = ψ(2 + δ, π/2)`.
//!
//! With hard contact at `r_c = 2 + δ` (da Cunha & Hinch 1996, JFM 309:211; Wilson & Davis 2002,
//! JFM 452:425 for the monolayer) the picture is:
//!
//! * **bulk**, `r > r_c`: `g = g_BG(r)` wherever the trajectory through the point comes from
//!   upstream without having touched: `ψ ≥ ψ_c`, or `K∞ < ψ < ψ_c` on the approach side (`θ`
//!   between `π/2` and `π` in the upper half plane); `g = 0` elsewhere — the wake behind the
//!   contact (a band of height `y_c` downstream) and the remnants of the closed orbits;
//! * **contact ring** `r = r_c`: pairs arrive where the free radial velocity is negative,
//!   `j(θ) = −g_BG(r_c) ṙ_r`, for `θ ∈ (π/2, θ_K)` (`ψ(r_c, θ_K) = K∞`), slide with the free
//!   tangential velocity `ṙ_θ < 0` and leave at `θ = π/2`. The flux along the ring is
//!   `Φ(θ) = G(r_c)(cos 2θ_K − cos 2θ)` and the density per unit arc `σ = Φ/|ṙ_θ|`; the contact
//!   force `λ = −ṙ_r/m` (`m` the separation rate per unit pair of forces) keeps `ṙ_r = 0`;
//! * **exit line**: the flux `Q = Φ(π/2) = ψ_c − K∞` leaves on the single trajectory
//!   `ψ = ψ_c` through `(r_c, π/2)`, a line density `Q/|ṙ|` along it.
//!
//! The smooth case has `g = g_BG` everywhere, closed orbits included (their population is not
//! set by the flow; filling them with `g_BG` is the usual convention, stated in the result).
//!
//! # Stress
//!
//! With `n` the number density (`c = nπ`), `Σᵖ = n S₀ + n² Σ₂ + O(n³)`, `S₀ = (20/3)π E`, and
//! (both half planes contribute equally; the ½ of pair counting cancels the 2)
//!
//! ```text
//! Σ₂ = ∫_{upper half} ΔS g d²r + ∫_{π/2}^{θ_K} σ [ΔS + λ (S^λ − r_c d d)] r_c dθ + Q ∫_exit ΔS dt,
//! ```
//!
//! `ΔS = S¹ + S² − 2S₀` the pair's excess stresslet, `S^λ` the stresslets the pair of contact
//! forces `±d` induces and `−r_c d d` its force moment (`rheology::particle_stress`). Then
//! `η/η_dilute = 1 + k_η c`, `N_in/(μaγ̇c) = k_in c`, `N_out/(μaγ̇c) = k_out c` with
//! `k_η = 3Σ₂,xy/(10π²)`, `k_in = (Σ₂,xx − Σ₂,yy)/π²`, `k_out = (Σ₂,zz − (Σ₂,xx + Σ₂,yy)/2)/π²`.

use crate::chebyshev::ChebTable;
use crate::error::{InputError, SolveError};
use crate::flow::LinearFlow;
use crate::lubrication::{LubricationParameters, MAX_CUTOFF};
use crate::quadrature::gauss_legendre;
use crate::sector::InPlaneTensor;
use crate::solver::{dense, HydrodynamicSolver};
use crate::system::{Domain, HydrodynamicLevel, Suspension};
use crate::twobody::relative_motion::pair_functions;
use std::f64::consts::PI;

/// Settings of [`dilute_shear_stress`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiluteShearSettings {
    /// Hard-contact roughness δ (gap at contact, radii); `None`: smooth spheres.
    pub roughness: Option<f64>,
    /// Largest gap the integrals reach (radii, default 1e4); beyond it the `r⁻³` tail is
    /// extrapolated from the last node.
    pub far_gap: f64,
    /// Nodes of the radial (Simpson, in `ln(r − 2)`) quadrature of the bulk (default 1201).
    pub radial_nodes: usize,
}

impl Default for DiluteShearSettings {
    fn default() -> Self {
        Self { roughness: None, far_gap: 1e4, radial_nodes: 1201 }
    }
}

/// The O(c²) stress coefficients of a dilute monolayer in simple shear (module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct DiluteShearStress {
    /// `Σ₂`, the O(n²) stress per squared number density (`μ γ̇ a⁵`; in-plane components, `zz`).
    pub sigma2: InPlaneTensor,
    /// Its bulk part (pairs off contact, `g = g_BG` where populated).
    pub bulk: InPlaneTensor,
    /// Its contact-ring part (hydrodynamic stresslets and contact forces of the pairs at contact).
    pub ring: InPlaneTensor,
    /// Of the ring part, the contact forces' dipole `−λ r_c d d` — what a run reports as the
    /// contact stress (`contact::stress`; `zz = 0`).
    pub contact: InPlaneTensor,
    /// Of the ring part, the stresslets the contact forces induce, `λ S^λ` (a run counts them in
    /// the hydrodynamic part).
    pub contact_induced: InPlaneTensor,
    /// Its exit-line part.
    pub exit_line: InPlaneTensor,
    /// `k_η`: `η/η_dilute = 1 + k_η c + O(c²)`.
    pub viscosity_coefficient: f64,
    /// `k_in`: `N_in/(μaγ̇c) = k_in c + O(c²)` (`N_in = N1 = Σxx − Σyy` in this shear).
    pub n_in_coefficient: f64,
    /// `k_out`: `N_out/(μaγ̇c) = k_out c + O(c²)`.
    pub n_out_coefficient: f64,
    /// The contact dipole's share of `k_in` (as a run's contact part of `N_in`).
    pub contact_n_in_coefficient: f64,
    /// The contact dipole's share of `k_η` (as a run's contact part of `η/η_dilute`).
    pub contact_viscosity_coefficient: f64,
    /// `k_z`: mean number of contacts per particle `= k_z c + O(c²)`.
    pub contact_number_coefficient: f64,
    /// Smallest gap (radii) of the limiting open trajectory in the plane of shear: the
    /// critical roughness below which hard contact touches no open trajectory.
    pub critical_gap: f64,
    /// Downstream offset `y_c` (radii) of the one trajectory every colliding pair leaves on
    /// (rough spheres).
    pub exit_offset: Option<f64>,
    /// Flux of pairs through contact `Q = ψ_c − K∞` (per unit pair density and shear rate).
    pub contact_flux: Option<f64>,
    /// Size of the extrapolated tails of the bulk (`xy` component, relative to `Σ₂,xy`): beyond
    /// `far_gap`, and for smooth spheres below the gap floor of the two-body table (1e-6 a).
    pub tail_fraction: f64,
}

/// The responses of an isolated pair along `x̂` at centre distance `r` (pair frame):
/// `[p_xx, p_yy, p_zz, q_xy, f_xx, f_yy, f_zz, m, v]` where `p` is the excess stresslet
/// `S¹ + S² − 2S₀` per unit `E_xx = −E_yy` (in-plane strain along the line of centres), `q_xy`
/// the excess per unit `E_xy`, `f` the stresslets per unit pair of forces `F² = −F¹ = x̂`, `m`
/// the separation rate per unit such pair and `v` the separation rate per unit `E_xx`.
fn pair_frame_response(solver: &dyn HydrodynamicSolver, r: f64) -> Result<[f64; 9], SolveError> {
    let pos = vec![[-0.5 * r, 0.0], [0.5 * r, 0.0]];
    let s0 = 20.0 / 3.0 * PI;
    let make = |l: [[f64; 2]; 2]| -> Result<Suspension, SolveError> {
        let flow = LinearFlow::new(l)?;
        Ok(Suspension::new(1.0, 1.0, pos.clone(), vec![], vec![], Domain::Unbounded, flow, HydrodynamicLevel::FTS)?)
    };
    let strain_along = make([[1.0, 0.0], [0.0, -1.0]])?;
    let problem = solver.prepare(&strain_along)?;
    let flow = problem.solve(&[[0.0; 2]; 2], &[0.0; 2], true)?;
    let pushed = problem.solve(&[[-1.0, 0.0], [1.0, 0.0]], &[0.0; 2], false)?;
    let strain_across = make([[0.0, 1.0], [1.0, 0.0]])?;
    let across = solver.prepare(&strain_across)?.solve(&[[0.0; 2]; 2], &[0.0; 2], true)?;
    let sum = |s: &[InPlaneTensor]| (s[0].xx + s[1].xx, s[0].xy + s[1].xy, s[0].yy + s[1].yy, s[0].zz + s[1].zz);
    let (pxx, _, pyy, pzz) = sum(&flow.stresslets);
    let (_, qxy, _, _) = sum(&across.stresslets);
    let (fxx, _, fyy, fzz) = sum(&pushed.stresslets);
    let m = pushed.velocities[1][0] - pushed.velocities[0][0];
    let v = flow.velocities[1][0] - flow.velocities[0][0];
    Ok([pxx - 2.0 * s0, pyy + 2.0 * s0, pzz, qxy - 2.0 * s0, fxx, fyy, fzz, m, v])
}

/// A symmetric in-plane tensor given in the frame of `d = (c, s)` turned into the lab frame.
fn to_lab(c: f64, s: f64, xx: f64, xy: f64, yy: f64, zz: f64) -> InPlaneTensor {
    InPlaneTensor {
        xx: c * c * xx - 2.0 * c * s * xy + s * s * yy,
        yy: s * s * xx + 2.0 * c * s * xy + c * c * yy,
        xy: c * s * (xx - yy) + (c * c - s * s) * xy,
        zz,
    }
}

fn add(a: &mut InPlaneTensor, b: &InPlaneTensor, w: f64) {
    a.xx += w * b.xx;
    a.xy += w * b.xy;
    a.yy += w * b.yy;
    a.zz += w * b.zz;
}

/// The pair's excess stresslet in the lab frame at angle `θ` (simple shear), from the pair-frame
/// responses `p`: the strain seen along the line of centres is `d·E·d = sin 2θ/2`, across it
/// `cos 2θ/2`.
fn excess_stresslet(p: &[f64; 9], theta: f64) -> InPlaneTensor {
    let (s, c) = theta.sin_cos();
    let (e1, e2) = (s * c, 0.5 * (c * c - s * s));
    to_lab(c, s, e1 * p[0], e2 * p[3], e1 * p[1], e1 * p[2])
}

/// The radial functions of the pair distribution on a fine grid in `u = ln(r − 2)`:
/// `g_BG`, `α`, `β`, `F̃ = F − (r² − r_lo²)/4` (with `F(r_lo) = 0`) and `K∞` (same origin).
#[derive(Clone, Debug)]
struct RadialFunctions {
    u0: f64,
    du: f64,
    r_lo: f64,
    g: Vec<f64>,
    alpha: Vec<f64>,
    beta: Vec<f64>,
    f: Vec<f64>,
    k_inf: f64,
}

impl RadialFunctions {
    fn new(gap_lo: f64, gap_hi: f64, nodes: usize) -> Self {
        let (u0, u1) = (gap_lo.ln(), gap_hi.ln());
        let du = (u1 - u0) / (nodes - 1) as f64;
        let mut alpha = Vec::with_capacity(nodes);
        let mut beta = Vec::with_capacity(nodes);
        for i in 0..nodes {
            let r = 2.0 + (u0 + du * i as f64).exp();
            let pf = pair_functions(r);
            alpha.push(1.0 - pf.a);
            beta.push(1.0 - pf.b);
        }
        // I(r) = ∫_r^∞ 2(α − β)/(α r') dr' by the trapezoidal rule in u (dr = ξ du), from the far
        // end with its tail: α − β = B − A ≈ −5/r³, so the tail is −10/(3R³).
        let r_of = |i: usize| 2.0 + (u0 + du * i as f64).exp();
        let h = |i: usize| 2.0 * (alpha[i] - beta[i]) / (alpha[i] * r_of(i)) * (r_of(i) - 2.0);
        let rr = r_of(nodes - 1);
        let mut integral = vec![0.0; nodes];
        integral[nodes - 1] = -10.0 / (3.0 * rr.powi(3));
        for i in (0..nodes - 1).rev() {
            integral[i] = integral[i + 1] + 0.5 * du * (h(i) + h(i + 1));
        }
        let g: Vec<f64> = (0..nodes).map(|i| integral[i].exp() / alpha[i]).collect();
        // F(r) = ∫_{r_lo}^r g r'/2 dr' = (r² − r_lo²)/4 + F̃(r), F̃ = ∫_{r_lo}^r (g − 1) r'/2 dr'
        // (tabulated: F itself grows like r² and its quadrature error with it);
        // K∞ = lim F − r²/4 = F̃(R) − r_lo²/4 + ∫_R^∞ (g − 1) r/2, with g − 1 ≈ 5/(3r³) far away
        // (tail 5/(6R)).
        let q = |i: usize| (g[i] - 1.0) * r_of(i) / 2.0 * (r_of(i) - 2.0);
        let mut f = vec![0.0; nodes];
        for i in 1..nodes {
            f[i] = f[i - 1] + 0.5 * du * (q(i - 1) + q(i));
        }
        let r_lo = r_of(0);
        let k_inf = f[nodes - 1] - r_lo * r_lo / 4.0 + 5.0 / (6.0 * rr);
        Self { u0, du, r_lo, g, alpha, beta, f, k_inf }
    }

    /// The largest tabulated gap.
    fn far_gap(&self) -> f64 {
        (self.u0 + self.du * (self.g.len() - 1) as f64).exp()
    }

    /// Linear interpolation of one of the tables at `r`.
    fn at(&self, table: &[f64], r: f64) -> f64 {
        let x = ((r - 2.0).ln() - self.u0) / self.du;
        let i = (x.floor().max(0.0) as usize).min(table.len() - 2);
        let t = x - i as f64;
        table[i] * (1.0 - t) + table[i + 1] * t
    }

    /// `(F, G)` of the stream function at `r`.
    fn stream(&self, r: f64) -> (f64, f64) {
        let g = self.at(&self.g, r);
        let a = self.at(&self.alpha, r);
        (self.at(&self.f, r) + (r * r - self.r_lo * self.r_lo) / 4.0, g * a * r * r / 4.0)
    }
}

/// Smallest gap (radii) at which smooth pairs are integrated: the two-body table's floor; below
/// it `g_BG ~ ξ^{−p}` is integrated analytically.
const SMOOTH_GAP_FLOOR: f64 = 1e-6;

/// The steady pair distribution `g(r)` of a dilute monolayer in simple shear `u∞ = (γ̇y, 0)`
/// (module documentation): `g_BG` where the trajectory through the point comes from upstream
/// untouched, 0 in the wake of hard contact and on the emptied closed orbits (rough), `g_BG`
/// everywhere off contact (smooth, closed orbits filled by convention). The contact ring and the
/// exit line carry singular densities not included in [`Self::g`].
#[derive(Clone, Debug)]
pub struct DilutePairDistribution {
    radial: RadialFunctions,
    rc: f64,
    psi_c: f64,
    rough: bool,
    critical_gap: f64,
}

impl DilutePairDistribution {
    /// The distribution for `roughness` δ (radii; `None`: smooth), its radial functions tabulated
    /// to the gap `far_gap`. Errors: a roughness outside (0, 1), or at or below the critical
    /// gap (closed orbits outside contact would survive and the flow would not set `g`).
    pub fn new(roughness: Option<f64>, far_gap: f64) -> Result<Self, SolveError> {
        if let Some(d) = roughness {
            if !(d.is_finite() && d > 0.0 && d < 1.0) {
                return Err(InputError::new("roughness", format!("must be a gap in (0, 1) radii, got {d}")).into());
            }
        }
        if !(far_gap.is_finite() && far_gap >= 100.0) {
            return Err(InputError::new("far_gap", format!("must be at least 100 radii, got {far_gap}")).into());
        }
        let gap_lo = roughness.unwrap_or(SMOOTH_GAP_FLOOR).min(1e-5);
        let radial = RadialFunctions::new(gap_lo, far_gap, 40_001);
        // critical gap: F + G = K∞ on the y axis (F + G grows with r)
        let on_axis = |r: f64| {
            let (f, g) = radial.stream(r);
            f + g - radial.k_inf
        };
        let (mut lo, mut hi) = (2.0 + gap_lo, 2.5);
        let critical_gap = if on_axis(lo) >= 0.0 {
            0.0
        } else {
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if on_axis(mid) < 0.0 {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            0.5 * (lo + hi) - 2.0
        };
        let rc = 2.0 + roughness.unwrap_or(0.0);
        if roughness.is_some() && rc - 2.0 <= critical_gap {
            return Err(InputError::new(
                "roughness",
                format!(
                    "{} is at or below the critical gap {critical_gap:.3e} of the limiting open trajectory: closed \
                     orbits outside contact survive and the pair distribution is not set by the flow",
                    rc - 2.0
                ),
            )
            .into());
        }
        let (f_c, g_c) = radial.stream(rc);
        Ok(Self { radial, rc, psi_c: f_c + g_c, rough: roughness.is_some(), critical_gap })
    }

    /// Smallest gap of the limiting open trajectory in the plane of shear (radii).
    pub fn critical_gap(&self) -> f64 {
        self.critical_gap
    }

    /// The populated interval `(θ_a, θ_b)` of the upper half plane at centre distance `r > r_c`.
    fn populated(&self, r: f64) -> (f64, f64) {
        if !self.rough {
            return (0.0, PI);
        }
        let (f, g) = self.radial.stream(r);
        let c1 = (f - self.psi_c) / g;
        let c2 = (f - self.radial.k_inf) / g;
        let half_acos = |c: f64| if c >= 1.0 { 0.0 } else { 0.5 * c.max(-1.0).acos() };
        (half_acos(c1), PI - half_acos(c2))
    }

    /// `g` at the relative position `x = x² − x¹` (radii): 0 inside contact (`|x| ≤ 2 + δ`, or 2
    /// smooth) and beyond the tabulated range, else as described on the type. The lower half
    /// plane is the point image of the upper.
    pub fn g(&self, x: [f64; 2]) -> f64 {
        let r = x[0].hypot(x[1]);
        // (NaN positions fall through to 0 as well)
        if r.is_nan() || r <= self.rc.max(2.0 + SMOOTH_GAP_FLOOR) || r - 2.0 > self.radial.far_gap() {
            return 0.0;
        }
        let mut th = x[1].atan2(x[0]);
        if th < 0.0 {
            th += PI;
        }
        let (a, b) = self.populated(r);
        if th >= a && th <= b {
            self.radial.at(&self.radial.g, r)
        } else {
            0.0
        }
    }
}

/// The O(c²) stress of a dilute monolayer in simple shear (module documentation): smooth
/// spheres, or frictionless hard contact at `settings.roughness`. Errors: a roughness that is
/// not a positive finite gap, or one below the critical gap (closed orbits would survive and
/// the pair distribution would not be set by the flow), or a failed pair solve.
pub fn dilute_shear_stress(settings: &DiluteShearSettings) -> Result<DiluteShearStress, SolveError> {
    if !(settings.far_gap.is_finite() && settings.far_gap >= 100.0) || settings.radial_nodes < 101 {
        return Err(InputError::new("far_gap", "the integrals need far_gap ≥ 100 radii and ≥ 101 radial nodes").into());
    }
    let pairs = DilutePairDistribution::new(settings.roughness, settings.far_gap)?;
    let (radial, rc, psi_c, critical_gap) = (&pairs.radial, pairs.rc, pairs.psi_c, pairs.critical_gap);
    let lub = LubricationParameters::new(MAX_CUTOFF, crate::lubrication::DEFAULT_MIN_GAP)?;
    let solver = dense::dense_solver_with(lub);
    // pair-frame responses tabulated in ln(r − 2), from contact (smooth: the table's gap floor)
    let lo_u = (rc - 2.0).max(SMOOTH_GAP_FLOOR).ln();
    let hi_u = settings.far_gap.ln();
    let table = {
        let solver = &solver;
        let err = std::sync::Mutex::new(None);
        let t = ChebTable::<9>::new(lo_u, hi_u, 48, 16, |u| match pair_frame_response(solver, 2.0 + u.exp()) {
            Ok(v) => v,
            Err(e) => {
                *err.lock().unwrap() = Some(e);
                [f64::NAN; 9]
            }
        });
        if let Some(e) = err.into_inner().unwrap() {
            return Err(e);
        }
        t
    };
    let response = |r: f64| table.eval((r - 2.0).ln());
    let (gl_x, gl_w) = gauss_legendre(24);
    let integrate_angle = |p: &[f64; 9], a: f64, b: f64| {
        let mut t = InPlaneTensor::default();
        for (x, w) in gl_x.iter().zip(&gl_w) {
            let th = a + 0.5 * (b - a) * (x + 1.0);
            add(&mut t, &excess_stresslet(p, th), 0.5 * (b - a) * w);
        }
        t
    };
    let (f_c, g_c) = radial.stream(rc);
    let rough = pairs.rough;
    let populated = |r: f64| pairs.populated(r);
    // bulk: Simpson in u = ln(r − 2) from r_c (the smooth case from the table's gap floor)
    let n = settings.radial_nodes | 1;
    let du = (hi_u - lo_u) / (n - 1) as f64;
    let mut bulk = InPlaneTensor::default();
    let mut last = InPlaneTensor::default();
    for i in 0..n {
        let r = 2.0 + (lo_u + du * i as f64).exp();
        let (a, b) = populated(r);
        let t = integrate_angle(&response(r), a, b);
        let w = if i == 0 || i == n - 1 {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        } * du
            / 3.0;
        // d²r = r dr dθ, dr = (r − 2) du
        add(&mut bulk, &t, w * radial.at(&radial.g, r) * r * (r - 2.0));
        last = t.scaled(radial.at(&radial.g, r));
    }
    // tail beyond R: T(r) ~ T(R)(R/r)³, ∫_R^∞ T r dr = T(R) R²
    let big_r = 2.0 + settings.far_gap;
    let tail = last.scaled(big_r * big_r);
    add(&mut bulk, &tail, 1.0);
    // smooth: the gaps below the table's floor ξ₀, where g ~ ξ^{−p}: ∫_0^{ξ₀} T r dξ = T(ξ₀) r ξ₀/(1 − p)
    let mut near_tail = InPlaneTensor::default();
    if !rough {
        let (x0, x1) = (SMOOTH_GAP_FLOOR, 2.0 * SMOOTH_GAP_FLOOR);
        let p = -(radial.at(&radial.g, 2.0 + x1) / radial.at(&radial.g, 2.0 + x0)).ln() / 2f64.ln();
        let r0 = 2.0 + x0;
        let (a, b) = populated(r0);
        near_tail = integrate_angle(&response(r0), a, b).scaled(radial.at(&radial.g, r0) * r0 * x0 / (1.0 - p));
        add(&mut bulk, &near_tail, 1.0);
    }
    let mut ring = InPlaneTensor::default();
    let mut contact = InPlaneTensor::default();
    let mut contact_induced = InPlaneTensor::default();
    let mut ring_population = 0.0;
    let mut exit_line = InPlaneTensor::default();
    let (mut exit_offset, mut contact_flux) = (None, None);
    if rough {
        let alpha_c = radial.at(&radial.alpha, rc);
        let beta_c = radial.at(&radial.beta, rc);
        let p = response(rc);
        let cos_k = ((f_c - radial.k_inf) / g_c).clamp(-1.0, 1.0);
        let theta_k = PI - 0.5 * cos_k.acos();
        let (x, w) = gauss_legendre(48);
        for (xi, wi) in x.iter().zip(&w) {
            let th = 0.5 * PI + 0.5 * (theta_k - 0.5 * PI) * (xi + 1.0);
            let wt = 0.5 * (theta_k - 0.5 * PI) * wi;
            let (s, c) = th.sin_cos();
            let flux = g_c * (cos_k - (2.0 * th).cos());
            let v_theta = (rc * (-0.5 + 0.5 * beta_c * (2.0 * th).cos())).abs();
            let sigma = flux / v_theta;
            // free radial velocity α r (d·E·d); the force keeps it at zero
            let v_r = alpha_c * rc * s * c;
            let lambda = -v_r / p[7];
            let hydro = excess_stresslet(&p, th);
            let forced = to_lab(c, s, lambda * p[4], 0.0, lambda * p[5], lambda * p[6]);
            let moment =
                InPlaneTensor { xx: -lambda * rc * c * c, xy: -lambda * rc * c * s, yy: -lambda * rc * s * s, zz: 0.0 };
            let weight = sigma * rc * wt;
            add(&mut ring, &hydro, weight);
            add(&mut ring, &forced, weight);
            add(&mut ring, &moment, weight);
            add(&mut contact_induced, &forced, weight);
            add(&mut contact, &moment, weight);
            ring_population += weight;
        }
        let q = psi_c - radial.k_inf;
        contact_flux = Some(q);
        exit_offset = Some((2.0 * q).sqrt());
        // exit line: Q ∫ ΔS dt along ψ = ψ_c, θ*(r) = acos(C1)/2, dt = dr/ṙ_r; r = r_c + w², and
        // ṙ_r = α r sin2θ*/2 ∝ w near the exit, so 2w/ṙ_r stays finite.
        let theta_star = |r: f64| {
            let (f, g) = radial.stream(r);
            0.5 * ((f - psi_c) / g).clamp(-1.0, 1.0).acos()
        };
        let w_max = (big_r - rc).sqrt();
        let rule = crate::quadrature::PanelRule::new(0.0, w_max, 400, 16);
        for (&wq, &ww) in rule.nodes.iter().zip(&rule.weights) {
            let r = rc + wq * wq;
            let th = theta_star(r);
            let v_r = radial.at(&radial.alpha, r) * r * 0.5 * (2.0 * th).sin();
            if v_r <= 0.0 {
                continue;
            }
            add(&mut exit_line, &excess_stresslet(&response(r), th), q * ww * 2.0 * wq / v_r);
        }
    }
    let mut sigma2 = bulk;
    add(&mut sigma2, &ring, 1.0);
    add(&mut sigma2, &exit_line, 1.0);
    let pi2 = PI * PI;
    Ok(DiluteShearStress {
        viscosity_coefficient: 3.0 * sigma2.xy / (10.0 * pi2),
        n_in_coefficient: (sigma2.xx - sigma2.yy) / pi2,
        n_out_coefficient: (sigma2.zz - 0.5 * (sigma2.xx + sigma2.yy)) / pi2,
        contact_n_in_coefficient: (contact.xx - contact.yy) / pi2,
        contact_viscosity_coefficient: 3.0 * contact.xy / (10.0 * pi2),
        // partners in contact per particle: n · (both half rings) = (c/π) · 2 ∫ σ r_c dθ
        contact_number_coefficient: 2.0 * ring_population / PI,
        tail_fraction: (tail.xy.abs() + near_tail.xy.abs()) / sigma2.xy.abs(),
        sigma2,
        bulk,
        ring,
        contact,
        contact_induced,
        exit_line,
        critical_gap,
        exit_offset,
        contact_flux,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pair_solve_separation_rate_is_batchelor_green() {
        // the dense SD pair solve (near field to r = 20) against the exact-scalar A(r)
        let lub = LubricationParameters::new(MAX_CUTOFF, crate::lubrication::DEFAULT_MIN_GAP).unwrap();
        let solver = dense::dense_solver_with(lub);
        for r in [2.001, 2.01, 2.1, 3.0, 6.0, 30.0] {
            let p = pair_frame_response(&solver, r).unwrap();
            let alpha = 1.0 - pair_functions(r).a;
            assert!((p[8] - alpha * r).abs() < 1e-6 * r, "r = {r}: {} vs {}", p[8], alpha * r);
        }
    }
}
