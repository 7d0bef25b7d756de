//! Exact two-body resistance functions for two **equal** rigid spheres
//! (λ = a2/a1 = 1) in Stokes flow, in the Kim & Karrila (Microhydrodynamics,
//! ch. 11) / Jeffrey & Onishi (1984) / Jeffrey (1992) normalisation.
//!
//! # What is computed
//!
//! The eleven scalar functions X^A, Y^A, Y^B, X^C, Y^C (Jeffrey & Onishi
//! 1984, JFM 139, 261) and X^G, Y^G, Y^H, X^M, Y^M, Z^M (Jeffrey 1992, Phys.
//! Fluids A 4, 16), each with its 11 and 12 part, as functions of
//! s = r/a (r centre-to-centre distance, a radius; contact at s = 2, gap
//! ξ = s − 2).
//!
//! * `recurrence`: the twin-multipole recurrences, summed exactly over the
//!   λ-power index at λ = 1, give the power-series coefficients in u = 2/s
//!   to order `N_TERMS` = 400.
//! * `asymptotic`: lubrication coefficients (g1, g2, g3) and the singular
//!   basis functions; the O(1) contact constants are computed from the
//!   series (Σ of singularity-subtracted coefficients, J&O eq 3.22 form).
//! * `eval`: direct evaluation — plain series for s ≥ 3, the
//!   singularity-subtracted series for 2 + 1e-7 ≤ s < 3, the pure
//!   asymptotic form g1/ξ + g2 ln(1/ξ) + C + g3 ξ ln(1/ξ) below.
//! * `table`: cubic-Hermite table in ln ξ on 1e-6 ≤ ξ ≤ 8.
//! * `data`: the series coefficients and the table, computed once and embedded in the library
//!   (`twobody_tables.bin`, with its hash and a test that recomputes it), so that a process does
//!   not pay the 0.3–0.6 s of the recurrences.
//!
//! # Resistance relation and sign conventions
//!
//! F^α, T^α, S^α are the force, torque and stresslet **exerted by sphere α
//! on the fluid** (minus the hydrodynamic force on the sphere); U^α, Ω^α its
//! velocity and angular velocity; U∞(x), Ω∞, E∞ the ambient linear flow
//! (Kim & Karrila eq 7.? / Jeffrey 1992 eq 1):
//!
//! ```text
//! ⎛F¹⎞     ⎛A¹¹ A¹² B̃¹¹ B̃¹² G̃¹¹ G̃¹²⎞ ⎛U¹ − U∞(x¹)⎞
//! ⎜F²⎟     ⎜A²¹ A²² B̃²¹ B̃²² G̃²¹ G̃²²⎟ ⎜U² − U∞(x²)⎟
//! ⎜T¹⎟ = μ ⎜B¹¹ B¹² C¹¹ C¹² H̃¹¹ H̃¹²⎟ ⎜Ω¹ − Ω∞   ⎟
//! ⎜T²⎟     ⎜B²¹ B²² C²¹ C²² H̃²¹ H̃²²⎟ ⎜Ω² − Ω∞   ⎟
//! ⎜S¹⎟     ⎜G¹¹ G¹² H¹¹ H¹² M¹¹ M¹²⎟ ⎜  −E∞      ⎟
//! ⎝S²⎠     ⎝G²¹ G²² H²¹ H²² M²¹ M²²⎠ ⎝  −E∞      ⎠
//! ```
//!
//! Isolated sphere: F = 6πμa(U − U∞), T = 8πμa³(Ω − Ω∞), S = −(20/3)πμa³E∞.
//!
//! With **d = (x² − x¹)/r** (unit vector from sphere 1 to sphere 2, used for
//! *every* block αβ, including 21 and 22) and α, β ∈ {1, 2}:
//!
//! ```text
//! A^{αβ}_ij  = 6πa  [X^A_αβ d_i d_j + Y^A_αβ (δ_ij − d_i d_j)]
//! B^{αβ}_ij  = 4πa² Y^B_αβ ε_ijk d_k
//! C^{αβ}_ij  = 8πa³ [X^C_αβ d_i d_j + Y^C_αβ (δ_ij − d_i d_j)]
//! G^{αβ}_ijk = 4πa² [X^G_αβ (d_i d_j − δ_ij/3) d_k
//!                    + Y^G_αβ (d_i δ_jk + d_j δ_ik − 2 d_i d_j d_k)]
//! H^{αβ}_ijk = 8πa³ Y^H_αβ (ε_ikl d_l d_j + ε_jkl d_l d_i)
//! M^{αβ}_ijkl = (20/3)πa³ [X^M_αβ d⁽⁰⁾_ijkl + Y^M_αβ d⁽¹⁾_ijkl + Z^M_αβ d⁽²⁾_ijkl]
//!   d⁽⁰⁾ = (3/2)(d_i d_j − δ_ij/3)(d_k d_l − δ_kl/3)
//!   d⁽¹⁾ = (1/2)(d_i δ_jl d_k + d_j δ_il d_k + d_i δ_jk d_l + d_j δ_ik d_l − 4 d_i d_j d_k d_l)
//!   d⁽²⁾ = (1/2)(δ_ik δ_jl + δ_jk δ_il − δ_ij δ_kl + d_i d_j δ_kl + δ_ij d_k d_l
//!                − d_i δ_jl d_k − d_j δ_il d_k − d_i δ_jk d_l − d_j δ_ik d_l + d_i d_j d_k d_l)
//! ```
//!
//! (prefactors 3π(a_α+a_β), π(a_α+a_β)², π(a_α+a_β)³, (5/6)π(a_α+a_β)³ of
//! J&O eq 1.6 / Jeffrey 1992 eq 7 at a_α = a_β = a).
//!
//! **The "12" part is the block (α, β) = (1, 2): the response of sphere 1
//! (row) to the motion of sphere 2 (column).** E.g. T¹ = μ B¹² · U² with
//! B¹²_ij U²_j = 4πa² Y^B_12 (U² × d)_i; S¹ = μ G¹² · U² with
//! G¹²_ijk U²_k; S¹ = μ H¹² · Ω²; S¹ = μ M¹² : (−E∞).
//!
//! The other blocks follow from equal-sphere symmetry (J&O eq 1.9, Jeffrey
//! 1992 eq 8 at λ = 1), **keeping the same d**:
//! X_22 = X_11, X_21 = X_12 for A, C, M and for Y^H (tensor forms even in d:
//! H carries ε d d);
//! Y^B_22 = −Y^B_11, Y^B_21 = −Y^B_12, and likewise X^G, Y^G (forms odd in d).
//! (Y^H with the odd ones would be wrong: R2B loses positive definiteness that
//! way, which the lubrication assembly's definiteness tests catch.)
//!
//! The tilde blocks are transposes (symmetry of the grand resistance matrix,
//! Kim & Karrila §7.2; Jeffrey 1992 eq 3):
//! B̃^{αβ}_ij = B^{βα}_ji,  G̃^{αβ}_ijk = G^{βα}_jki,  H̃^{αβ}_ijk = H^{βα}_jki,
//! i.e. F^α_i ∋ μ G̃^{αβ}_ijk (−E∞_jk) = μ G^{βα}_jki (−E∞_jk).
//!
//! Far-field signs that fix these conventions (verified in the tests from
//! Stokeslet/rotlet reflections): X^A_12 = −3/(2s) + …, Y^B_12 = +3/(2s²) + …,
//! X^C_12 = −1/s³ + …, Y^C_12 = +1/(2s³) + …, X^G_12 = −15/(4s²) + …,
//! Y^H_12 = +5/(4s³) + ….

// The series, asymptotic forms, direct evaluation and table are crate-private: the library's
// API is the scalars (`resistance_scalars`, `_exact`, `near_contact_scalars`) and
// `relative_motion` (Batchelor–Green functions and pair trajectories, used by tests/contact.rs
// and tests/rough.rs as physics results). Their validation lives in the unit tests (`tests.rs`).
// The recurrences, and the table's and the data file's construction, run only in the unit tests
// that recompute and check the embedded data (and regenerate it): dead code in the library.
pub(crate) mod asymptotic;
#[cfg_attr(not(test), allow(dead_code))]
mod data;
pub(crate) mod eval;
pub(crate) mod exact;
mod functions;
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) mod recurrence;
pub mod relative_motion;
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) mod table;
#[cfg(test)]
mod tests;

pub use functions::{NAMES, NFUN};
pub(crate) use table::MappedTable;

/// Default minimum gap ξ = s − 2 of the table; for smaller gaps
/// [`resistance_scalars`] returns the value at this gap.
pub const DEFAULT_MIN_GAP: f64 = 1e-6;

/// The 22 equal-sphere resistance scalars at one separation, in Kim &
/// Karrila / Jeffrey normalisation (see the module documentation for the
/// tensor forms and prefactors):
///
/// * `xa*`, `ya*`: force–velocity, F = 6πμa(…);
/// * `yb*`: torque–velocity, T = 4πμa²(…) (odd in d);
/// * `xc*`, `yc*`: torque–angular velocity, T = 8πμa³(…);
/// * `xg*`, `yg*`: stresslet–velocity, S = 4πμa²(…) (odd in d);
/// * `yh*`: stresslet–angular velocity, S = 8πμa³(…) (odd in d);
/// * `xm*`, `ym*`, `zm*`: stresslet–strain, S = (20/3)πμa³(…).
///
/// Suffix `11`: self block (sphere 1 responding to its own motion);
/// suffix `12`: sphere 1 responding to the motion of sphere 2, with
/// d = (x² − x¹)/r.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResistanceScalars {
    /// X^A_11: axial force on 1 per axial velocity of 1 (6πμa).
    pub xa11: f64,
    /// X^A_12: axial force on 1 per axial velocity of 2 (6πμa).
    pub xa12: f64,
    /// Y^A_11: transverse force on 1 per transverse velocity of 1 (6πμa).
    pub ya11: f64,
    /// Y^A_12: transverse force on 1 per transverse velocity of 2 (6πμa).
    pub ya12: f64,
    /// Y^B_11: torque on 1 per velocity of 1, T = 4πμa² Y^B (U × d).
    pub yb11: f64,
    /// Y^B_12: torque on 1 per velocity of 2, T = 4πμa² Y^B (U × d).
    pub yb12: f64,
    /// X^C_11: axial torque on 1 per axial rotation of 1 (8πμa³).
    pub xc11: f64,
    /// X^C_12: axial torque on 1 per axial rotation of 2 (8πμa³).
    pub xc12: f64,
    /// Y^C_11: transverse torque on 1 per transverse rotation of 1 (8πμa³).
    pub yc11: f64,
    /// Y^C_12: transverse torque on 1 per transverse rotation of 2 (8πμa³).
    pub yc12: f64,
    /// X^G_11: stresslet of 1 per axial velocity of 1 (4πμa²).
    pub xg11: f64,
    /// X^G_12: stresslet of 1 per axial velocity of 2 (4πμa²).
    pub xg12: f64,
    /// Y^G_11: stresslet of 1 per transverse velocity of 1 (4πμa²).
    pub yg11: f64,
    /// Y^G_12: stresslet of 1 per transverse velocity of 2 (4πμa²).
    pub yg12: f64,
    /// Y^H_11: stresslet of 1 per transverse rotation of 1 (8πμa³).
    pub yh11: f64,
    /// Y^H_12: stresslet of 1 per transverse rotation of 2 (8πμa³).
    pub yh12: f64,
    /// X^M_11: stresslet of 1 per strain at 1, axisymmetric mode ((20/3)πμa³).
    pub xm11: f64,
    /// X^M_12: stresslet of 1 per strain at 2, axisymmetric mode.
    pub xm12: f64,
    /// Y^M_11: stresslet of 1 per strain at 1, azimuthal order 1.
    pub ym11: f64,
    /// Y^M_12: stresslet of 1 per strain at 2, azimuthal order 1.
    pub ym12: f64,
    /// Z^M_11: stresslet of 1 per strain at 1, azimuthal order 2.
    pub zm11: f64,
    /// Z^M_12: stresslet of 1 per strain at 2, azimuthal order 2.
    pub zm12: f64,
}

impl ResistanceScalars {
    /// Build from the storage-order array ([`NAMES`]).
    pub fn from_array(v: [f64; NFUN]) -> Self {
        ResistanceScalars {
            xa11: v[0],
            xa12: v[1],
            ya11: v[2],
            ya12: v[3],
            yb11: v[4],
            yb12: v[5],
            xc11: v[6],
            xc12: v[7],
            yc11: v[8],
            yc12: v[9],
            xg11: v[10],
            xg12: v[11],
            yg11: v[12],
            yg12: v[13],
            yh11: v[14],
            yh12: v[15],
            xm11: v[16],
            xm12: v[17],
            ym11: v[18],
            ym12: v[19],
            zm11: v[20],
            zm12: v[21],
        }
    }

    /// The 22 values in storage order ([`NAMES`]).
    pub fn to_array(&self) -> [f64; NFUN] {
        [
            self.xa11, self.xa12, self.ya11, self.ya12, self.yb11, self.yb12, self.xc11, self.xc12, self.yc11,
            self.yc12, self.xg11, self.xg12, self.yg11, self.yg12, self.yh11, self.yh12, self.xm11, self.xm12,
            self.ym11, self.ym12, self.zm11, self.zm12,
        ]
    }
}

/// Tabulated resistance scalars at s = r/a (fast).
///
/// For 2 + 1e-6 ≤ s ≤ 10 cubic-Hermite interpolation in ln ξ of the table
/// built on first use (interpolation error < 1e-6 relative, tested); for
/// s > 10 the converged power series is summed directly; for
/// s < 2 + [`DEFAULT_MIN_GAP`] (including overlap, s ≤ 2) the value at the
/// minimum gap is returned (held).
pub fn resistance_scalars(s: f64) -> ResistanceScalars {
    let xi = s - 2.0;
    let v = if xi > table::XI_MAX { exact::far_series(s) } else { data::table().interpolate(xi.max(DEFAULT_MIN_GAP)) };
    ResistanceScalars::from_array(v)
}

/// The embedded table ([`resistance_scalars`]) composed with the fixed linear map `map` of the
/// 22 functions (in [`NAMES`] order) to `M` others, for `2 + DEFAULT_MIN_GAP ≤ s ≤ 2 +
/// TABLE_XI_MAX`: one interpolation gives the mapped functions (equal to `map` of
/// [`resistance_scalars`] up to round-off).
pub(crate) fn mapped_table<const M: usize>(map: impl Fn(&[f64; NFUN]) -> [f64; M]) -> MappedTable<M> {
    data::table().mapped(map)
}

/// Largest gap ξ = s − 2 at which [`resistance_scalars`] interpolates its table (beyond it the
/// series is summed).
pub const TABLE_XI_MAX: f64 = table::XI_MAX;

/// Direct ("exact") evaluation at s = r/a > 2 from the twin-multipole series
/// (slow; used to build and test the table): plain series for s ≥ 3,
/// singularity-subtracted series for 2 + 1e-7 ≤ s < 3, near-contact
/// asymptotic form with series-computed constants below.
pub fn resistance_scalars_exact(s: f64) -> ResistanceScalars {
    ResistanceScalars::from_array(exact::exact(s))
}

/// The pure near-contact forms at gap ξ = s − 2 > 0 (any ξ, also below the resolution of
/// `2 + ξ` in f64): X = g1/ξ + g2 ln(1/ξ) + C + g3 ξ ln(1/ξ) for each of the 22 functions, with
/// (g1, g2, g3) from lubrication theory (Jeffrey & Onishi 1984, Jeffrey 1992, Townsend 2018) and
/// the O(1) contact constants C summed from the series (J&O 1984 eq 3.22 form). Agrees with
/// [`resistance_scalars_exact`] to 1e-7 below ξ = 1e-7 (tested).
pub fn near_contact_scalars(xi: f64) -> ResistanceScalars {
    let data = data::series_data();
    ResistanceScalars::from_array(std::array::from_fn(|k| {
        asymptotic::near_contact(&asymptotic::G[k], data.contact_constant[k], xi)
    }))
}
