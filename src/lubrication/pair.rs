//! Two-sphere resistance matrices in the reduced even sector: the exact `R2B` (Jeffrey & Onishi
//! 1984; Jeffrey 1992), its far-field counterpart `R2B∞` (inverse of the two-sphere RPY + Faxén
//! mobility of Durlofsky, Brady & Bossis 1987, exactly the blocks of [`crate::farfield`]) and
//! their difference `R_nf = R2B − R2B∞`.
//!
//! # Layout and units
//!
//! A pair matrix is `12 × 12`: rows `(F_x, F_y, T_z, s1, s2, s3)` of sphere 1 then of sphere 2,
//! columns `(U_x, U_y, Ω_z, e1, e2, e3)` of sphere 1 then of sphere 2 ([`crate::sector`]).
//! Units `a = μ = 1`. The forces are those **exerted by the spheres on the fluid**, the velocities
//! are relative to the imposed flow, and the strain slot is `E_particle − E∞ = −E∞`: the same
//! convention as `M∞` ([`crate::farfield`]) and as the two-body module ([`crate::twobody`]), so that
//! `R2B∞ = (M∞ of the pair)⁻¹` exactly and for a lone pair `M∞⁻¹ + R_nf = R2B`.
//!
//! # Tensor forms (Kim & Karrila 1991 ch. 11, Jeffrey 1992 eq. 7, `d = (x² − x¹)/r`)
//!
//! With scalars `X_αβ, Y_αβ, Z_αβ` of [`crate::twobody::ResistanceScalars`] (the 21 and 22 blocks
//! from equal-sphere symmetry keeping the same `d`: the functions of A, C, M and H (forms even in
//! `d`) have `X_22 = X_11`, `X_21 = X_12`; those of B and G (odd forms) `Y_22 = −Y_11`,
//! `Y_21 = −Y_12`; see `block_scalars`):
//!
//! ```text
//! F^α_i  ∋ A^{αβ}_ij U^β_j          A_ij  = 6π [X^A d_i d_j + Y^A (δ_ij − d_i d_j)]
//! T^α_i  ∋ B^{αβ}_ij U^β_j          B_ij  = 4π Y^B ε_ijk d_k
//! T^α_i  ∋ C^{αβ}_ij Ω^β_j          C_ij  = 8π [X^C d_i d_j + Y^C (δ_ij − d_i d_j)]
//! S^α_ij ∋ G^{αβ}_ijk U^β_k         G_ijk = 4π [X^G (d_i d_j − δ_ij/3) d_k + Y^G (d_i δ_jk + d_j δ_ik − 2 d_i d_j d_k)]
//! S^α_ij ∋ H^{αβ}_ijk Ω^β_k         H_ijk = 8π Y^H (ε_ikl d_l d_j + ε_jkl d_l d_i)
//! S^α_ij ∋ M^{αβ}_ijkl (−E∞)_kl     M     = (20/3)π [X^M d⁽⁰⁾ + Y^M d⁽¹⁾ + Z^M d⁽²⁾]
//! ```
//!
//! and the remaining (tilde) couplings are the transposes required by the symmetry of the grand
//! resistance matrix: `F^α ∋ B^{βα}ᵀ Ω^β`, `F^α_i ∋ G^{βα}_jki (−E∞)_jk`,
//! `T^α_i ∋ H^{βα}_jki (−E∞)_jk`. The even sector keeps `U = (U_x, U_y, 0)`, `Ω = Ω_z ẑ`,
//! `E = Σ e_γ Y_γ` and projects `s_γ = Y_γ : S`.
//!
//! # Fast route (pair frame)
//!
//! `R2B` and `R2B∞` depend on the direction `d = (cos θ, sin θ)` only through an in-plane rotation:
//! `R(d) = Q(θ) R(x̂) Q(θ)ᵀ` per 6×6 block, `Q` rotating `(U_x, U_y)` by θ, the spin-2 pair
//! `(e1, e2)` by 2θ and leaving `Ω_z`, `e3` alone. In the pair frame (`d = x̂`) reflection
//! `y → −y` leaves 18 non-zero entries per block, 12 independent ones in each of the blocks (1,1)
//! and (1,2); the blocks (2,2), (2,1) follow by the half-turn ([`parity_conjugate`]) and by
//! symmetry. [`pair_frame`] evaluates these 24 functions: `R2B` as a fixed linear map of the 22
//! tabulated scalars (read off the tensor forms once and folded into the nodes of the two-body
//! Hermite table, so that one interpolation gives the 24 functions; outside the table's range,
//! the map of the scalars), `R2B∞` from a piecewise-Chebyshev table in
//! `r` on `[2, 10]` ([`FAR_TABLE_PANELS`] panels of degree [`FAR_TABLE_DEGREE`], built once from
//! the 12×12 inversions, ~150 kB; direct inversion beyond `r = 10`). About 0.1 µs per pair, 0.2
//! µs with the rotation, against ~5 µs for the direct [`near_field_pair_exact`], which stays as
//! the reference.

use crate::chebyshev::ChebTable;
use crate::farfield::kernel::{free_space_derivatives, pair_block, self_block};
use crate::sector::{stresslet_basis, SectorRotation, DOF};
use crate::twobody::{
    mapped_table, resistance_scalars, resistance_scalars_exact, MappedTable, ResistanceScalars, DEFAULT_MIN_GAP, NFUN,
    TABLE_XI_MAX,
};
use std::f64::consts::PI;
use std::sync::OnceLock;

/// Size of a pair matrix (two particles × [`DOF`]).
pub const PAIR_DOF: usize = 2 * DOF;

/// A `12 × 12` two-sphere matrix in the reduced even sector (see the module documentation).
pub type PairMatrix = [[f64; PAIR_DOF]; PAIR_DOF];

/// The scalar functions of one block `(α, β)`.
#[derive(Clone, Copy)]
struct BlockScalars {
    xa: f64,
    ya: f64,
    yb: f64,
    xc: f64,
    yc: f64,
    xg: f64,
    yg: f64,
    yh: f64,
    xm: f64,
    ym: f64,
    zm: f64,
}

/// Scalars of block `(α, β)` (0-based) from the 11/12 functions, by equal-sphere symmetry.
///
/// Under inversion through the pair's midpoint (which swaps the spheres and maps `d → −d`) true
/// vectors `U, F` change sign while pseudovectors `Ω, T` and the tensors `S, E` do not. Hence
/// with the same `d` in every block: `A, C, M` (even forms) have `X_22 = X_11`, `X_21 = X_12`;
/// `B` (`T ← U`, form `ε·d`) and `G` (`S ← U`, forms odd in `d`) change sign,
/// `Y^B_22 = −Y^B_11`, `X^G_22 = −X^G_11`, `Y^G_22 = −Y^G_11` (and 21 = −12); but `H`
/// (`S ← Ω`, form `ε d d`, **even** in `d`) does not: `Y^H_22 = Y^H_11`, `Y^H_21 = Y^H_12`
/// (Jeffrey 1992 eq. 8 at λ = 1). [The twobody module doc lists Y^H among the odd functions;
/// the far-field limit test of this module shows it must be even.]
fn block_scalars(sc: &ResistanceScalars, alpha: usize, beta: usize) -> BlockScalars {
    let self_block = alpha == beta;
    // functions of odd forms (B, G) change sign between the (1,·) and (2,·) rows
    let sign = if alpha == 0 { 1.0 } else { -1.0 };
    if self_block {
        BlockScalars {
            xa: sc.xa11,
            ya: sc.ya11,
            yb: sign * sc.yb11,
            xc: sc.xc11,
            yc: sc.yc11,
            xg: sign * sc.xg11,
            yg: sign * sc.yg11,
            yh: sc.yh11,
            xm: sc.xm11,
            ym: sc.ym11,
            zm: sc.zm11,
        }
    } else {
        BlockScalars {
            xa: sc.xa12,
            ya: sc.ya12,
            yb: sign * sc.yb12,
            xc: sc.xc12,
            yc: sc.yc12,
            xg: sign * sc.xg12,
            yg: sign * sc.yg12,
            yh: sc.yh12,
            xm: sc.xm12,
            ym: sc.ym12,
            zm: sc.zm12,
        }
    }
}

fn delta(i: usize, j: usize) -> f64 {
    if i == j {
        1.0
    } else {
        0.0
    }
}

fn eps(i: usize, j: usize, k: usize) -> f64 {
    ((i as i64 - j as i64) * (j as i64 - k as i64) * (k as i64 - i as i64)) as f64 / 2.0
}

/// The untilded couplings of one block: `(F,U)`, `(T,U)`, `(T,Ω)`, `(S,U)`, `(S,Ω)`, `(S,E)`,
/// written into rows/columns of the 6×6 block (the tilde entries are left at zero).
fn untilded_block(d: &[f64; 3], b: &BlockScalars) -> [[f64; DOF]; DOF] {
    let y = stresslet_basis();
    let mut out = [[0.0; DOF]; DOF];
    // A: in-plane force per in-plane velocity
    for i in 0..2 {
        for j in 0..2 {
            out[i][j] = 6.0 * PI * (b.xa * d[i] * d[j] + b.ya * (delta(i, j) - d[i] * d[j]));
        }
    }
    // B: T_z per U_j,  B_zj = 4π Y^B ε_zjk d_k
    for j in 0..2 {
        let mut v = 0.0;
        for (k, dk) in d.iter().enumerate() {
            v += eps(2, j, k) * dk;
        }
        out[2][j] = 4.0 * PI * b.yb * v;
    }
    // C: T_z per Ω_z (d_z = 0)
    out[2][2] = 8.0 * PI * (b.xc * d[2] * d[2] + b.yc * (1.0 - d[2] * d[2]));
    // G: s_γ per U_k
    let g = |i: usize, j: usize, k: usize| {
        4.0 * PI
            * (b.xg * (d[i] * d[j] - delta(i, j) / 3.0) * d[k]
                + b.yg * (d[i] * delta(j, k) + d[j] * delta(i, k) - 2.0 * d[i] * d[j] * d[k]))
    };
    // H: s_γ per Ω_z
    let h = |i: usize, j: usize, k: usize| {
        let mut v = 0.0;
        for l in 0..3 {
            v += eps(i, k, l) * d[l] * d[j] + eps(j, k, l) * d[l] * d[i];
        }
        8.0 * PI * b.yh * v
    };
    // M: s_γ per e_δ
    let m = |i: usize, j: usize, k: usize, l: usize| {
        let (dij, dik, dil, djk, djl, dkl) =
            (delta(i, j), delta(i, k), delta(i, l), delta(j, k), delta(j, l), delta(k, l));
        let d0 = 1.5 * (d[i] * d[j] - dij / 3.0) * (d[k] * d[l] - dkl / 3.0);
        let d1 = 0.5
            * (d[i] * djl * d[k] + d[j] * dil * d[k] + d[i] * djk * d[l] + d[j] * dik * d[l]
                - 4.0 * d[i] * d[j] * d[k] * d[l]);
        let d2 = 0.5
            * (dik * djl + djk * dil - dij * dkl + d[i] * d[j] * dkl + dij * d[k] * d[l]
                - d[i] * djl * d[k]
                - d[j] * dil * d[k]
                - d[i] * djk * d[l]
                - d[j] * dik * d[l]
                + d[i] * d[j] * d[k] * d[l]);
        20.0 / 3.0 * PI * (b.xm * d0 + b.ym * d1 + b.zm * d2)
    };
    for (ga, yg) in y.iter().enumerate() {
        for i in 0..3 {
            for j in 0..3 {
                if yg[i][j] == 0.0 {
                    continue;
                }
                for k in 0..2 {
                    out[3 + ga][k] += yg[i][j] * g(i, j, k);
                }
                out[3 + ga][2] += yg[i][j] * h(i, j, 2);
                for (de, yd) in y.iter().enumerate() {
                    for k in 0..3 {
                        for l in 0..3 {
                            if yd[k][l] != 0.0 {
                                out[3 + ga][3 + de] += yg[i][j] * m(i, j, k, l) * yd[k][l];
                            }
                        }
                    }
                }
            }
        }
    }
    out
}

/// Whether entry `(row p, column q)` of a 6×6 block is a tilde (transposed) coupling:
/// `(F,Ω)`, `(F,E)` or `(T,E)`.
fn is_tilde(p: usize, q: usize) -> bool {
    let kind = |i: usize| match i {
        0 | 1 => 0,
        2 => 1,
        _ => 2,
    };
    kind(q) > kind(p)
}

/// The exact two-sphere resistance matrix `R2B` (12×12, reduced, `a = μ = 1`) for the pair at
/// in-plane separation `x = x² − x¹` (units of `a`), from the given resistance scalars (which the
/// caller evaluates at the desired — possibly held — gap; only the direction of `x` is used here).
///
/// Forms: Jeffrey & Onishi 1984 (A, B, C), Jeffrey 1992 (G, H, M), Kim & Karrila 1991 ch. 11; see
/// the module documentation. The result is symmetric (grand resistance reciprocity) and positive
/// definite.
pub fn exact_pair_resistance_with(x: [f64; 2], sc: &ResistanceScalars) -> PairMatrix {
    let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
    let d = [x[0] / r, x[1] / r, 0.0];
    let mut out = [[0.0; PAIR_DOF]; PAIR_DOF];
    for alpha in 0..2 {
        for beta in 0..2 {
            let blk = untilded_block(&d, &block_scalars(sc, alpha, beta));
            for p in 0..DOF {
                for q in 0..DOF {
                    if !is_tilde(p, q) {
                        out[DOF * alpha + p][DOF * beta + q] = blk[p][q];
                    }
                }
            }
        }
    }
    // tilde couplings by reciprocity: R[(α,p),(β,q)] = R[(β,q),(α,p)]
    for alpha in 0..2 {
        for beta in 0..2 {
            for p in 0..DOF {
                for q in 0..DOF {
                    if is_tilde(p, q) {
                        out[DOF * alpha + p][DOF * beta + q] = out[DOF * beta + q][DOF * alpha + p];
                    }
                }
            }
        }
    }
    out
}

/// The twobody scalars at centre distance `s = r/a`, held at `s = 2 + min_gap` below it.
///
/// Uses the fast table ([`resistance_scalars`]) when the held gap is at least
/// [`DEFAULT_MIN_GAP`] and the direct near-contact evaluation ([`resistance_scalars_exact`]: the
/// asymptotic forms of Jeffrey & Onishi 1984 / Jeffrey 1992 with series constants) below it.
pub fn held_scalars(s: f64, min_gap: f64) -> ResistanceScalars {
    let s_eval = s.max(2.0 + min_gap);
    if s_eval - 2.0 >= DEFAULT_MIN_GAP {
        resistance_scalars(s_eval)
    } else {
        resistance_scalars_exact(s_eval)
    }
}

/// The exact two-sphere resistance `R2B` at separation `x = x² − x¹` (units of `a`), with the
/// scalar functions held at gap `min_gap` when the gap `|x| − 2` is smaller (see
/// [`held_scalars`]). Reduced units `a = μ = 1`; layout of [`PairMatrix`].
pub fn exact_pair_resistance(x: [f64; 2], min_gap: f64) -> PairMatrix {
    let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
    exact_pair_resistance_with(x, &held_scalars(r, min_gap))
}

/// The two-sphere far-field mobility (12×12, `a = μ = 1`): `[[M_self, M(x¹−x²)], [M(x²−x¹),
/// M_self]]` from [`self_block`] and [`pair_block`] with the free-space RPY + Faxén derivatives
/// (Durlofsky, Brady & Bossis 1987), i.e. exactly the blocks of the dense `M∞` for this pair.
/// `x = x² − x¹`.
pub fn far_field_pair_mobility(x: [f64; 2]) -> PairMatrix {
    let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
    let dv = free_space_derivatives(r);
    let m12 = pair_block([-x[0], -x[1]], &dv); // target 1, source 2: x¹ − x²
    let m21 = pair_block(x, &dv);
    let s = self_block();
    let mut out = [[0.0; PAIR_DOF]; PAIR_DOF];
    for p in 0..DOF {
        for q in 0..DOF {
            out[p][q] = s[p][q];
            out[DOF + p][DOF + q] = s[p][q];
            out[p][DOF + q] = m12[p][q];
            out[DOF + p][q] = m21[p][q];
        }
    }
    out
}

/// `R2B∞`: the two-sphere far-field resistance, the inverse of [`far_field_pair_mobility`]
/// (symmetrised), at separation `x = x² − x¹`. This is the part of the exact two-body resistance
/// that `M∞⁻¹` already contains to the order of the far field (Durlofsky, Brady & Bossis 1987).
pub fn far_field_pair_resistance(x: [f64; 2]) -> PairMatrix {
    let inv = invert(far_field_pair_mobility(x));
    let mut out = [[0.0; PAIR_DOF]; PAIR_DOF];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = 0.5 * (inv[i][j] + inv[j][i]);
        }
    }
    out
}

/// Gauss–Jordan inverse with partial pivoting of a 12×12 matrix (on the stack: ~20× faster than
/// a general dense LU for this size, which matters at one inverse per near pair).
fn invert(mut a: PairMatrix) -> PairMatrix {
    let n = PAIR_DOF;
    let mut inv = [[0.0; PAIR_DOF]; PAIR_DOF];
    for (i, row) in inv.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs())).unwrap_or(c);
        a.swap(c, p);
        inv.swap(c, p);
        let d = 1.0 / a[c][c];
        for j in 0..n {
            a[c][j] *= d;
            inv[c][j] *= d;
        }
        for i in 0..n {
            if i != c {
                let f = a[i][c];
                if f != 0.0 {
                    for j in 0..n {
                        a[i][j] -= f * a[c][j];
                        inv[i][j] -= f * inv[c][j];
                    }
                }
            }
        }
    }
    inv
}

/// The near-field pair correction `R_nf = R2B − R2B∞` (12×12, reduced, `a = μ = 1`) for the pair
/// at separation `x = x² − x¹`, with `R2B` held at `min_gap` ([`exact_pair_resistance`]).
///
/// `R2B∞` is evaluated at the actual separation (so that `M∞⁻¹ + R_nf = R2B` for a lone pair, to
/// the accuracy of its table), except for overlapping pairs (`|x| < 2`), where both parts are
/// evaluated at the held distance `2 + min_gap` along `x` (the far-field polynomial forms are not
/// valid there).
///
/// Fast route ([`pair_frame`]): both parts in the pair frame (`d = x̂`), `R2B` from the two-body
/// table with the map of its 22 scalars folded in, `R2B∞` from a piecewise-Chebyshev table in
/// `r`, then an in-plane rotation. Agrees with the direct [`near_field_pair_exact`] to
/// round-off: largest entry difference ≤ 1e-14 of the parts `R2B`, `R2B∞` (isolated-sphere
/// scaling) and ≈ 1e-12 of the largest entry of `R_nf` itself inside the default cutoff; both
/// are off the untabulated pair by the table's own error, 1.5e-9 of the largest entry of `R2B`
/// (tests/lubrication.rs).
pub fn near_field_pair(x: [f64; 2], min_gap: f64) -> PairMatrix {
    let f = pair_frame(x, min_gap);
    let (b11, b12) = f.rotated();
    let b22 = parity_conjugate(&b11);
    let mut out = [[0.0; PAIR_DOF]; PAIR_DOF];
    for p in 0..DOF {
        for q in 0..DOF {
            out[p][q] = b11[p][q];
            out[p][DOF + q] = b12[p][q];
            out[DOF + p][q] = b12[q][p];
            out[DOF + p][DOF + q] = b22[p][q];
        }
    }
    out
}

/// The near-field pair correction `R_nf = R2B − R2B∞` (12×12, reduced, `a = μ = 1`) for the pair
/// at separation `x = x² − x¹`, with `R2B` held at `min_gap` ([`exact_pair_resistance`]), by the
/// direct route: the tensor forms at the direction of `x` and a 12×12 inversion for `R2B∞`
/// (the reference for the fast [`near_field_pair`]).
///
/// `R2B∞` is evaluated at the actual separation (so that `M∞⁻¹ + R_nf = R2B` exactly for a lone
/// pair), except for overlapping pairs (`|x| < 2`), where both parts are evaluated at the held
/// distance `2 + min_gap` along `x` (the far-field polynomial forms are not valid there).
pub fn near_field_pair_exact(x: [f64; 2], min_gap: f64) -> PairMatrix {
    let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
    let exact = exact_pair_resistance(x, min_gap);
    let xf = if r < 2.0 {
        let f = (2.0 + min_gap) / r;
        [x[0] * f, x[1] * f]
    } else {
        x
    };
    let far = far_field_pair_resistance(xf);
    let mut out = [[0.0; PAIR_DOF]; PAIR_DOF];
    for i in 0..PAIR_DOF {
        for j in 0..PAIR_DOF {
            out[i][j] = exact[i][j] - far[i][j];
        }
    }
    out
}

/// The isolated-sphere resistance diagonal `(6π, 6π, 8π, 20π/3 ×3)` (`a = μ = 1`), the scale
/// against which near-field entries are measured.
pub fn single_sphere_resistance_diagonal() -> [f64; DOF] {
    let k = 20.0 / 3.0 * PI;
    [6.0 * PI, 6.0 * PI, 8.0 * PI, k, k, k]
}

/// The truncation error of a lubrication cutoff: `‖D^{-1/2} R_nf(r) D^{-1/2}‖_F` at centre
/// distance `r = cutoff` (units of `a`), `D` the isolated-sphere diagonal
/// ([`single_sphere_resistance_diagonal`]) — the relative size of the pair correction that the
/// cut drops for a pair just beyond it. It is independent of the pair orientation (in-plane
/// rotations act orthogonally on the scaled sector).
pub fn cutoff_truncation_error(cutoff: f64) -> f64 {
    let r = near_field_pair_exact([cutoff, 0.0], DEFAULT_MIN_GAP);
    let dg = single_sphere_resistance_diagonal();
    let mut s = 0.0;
    for i in 0..PAIR_DOF {
        for j in 0..PAIR_DOF {
            let v = r[i][j] / (dg[i % DOF] * dg[j % DOF]).sqrt();
            s += v * v;
        }
    }
    s.sqrt()
}

// ---------------------------------------------------------------------------------------------
// Fast route: pair frame + rotation
// ---------------------------------------------------------------------------------------------

/// A 6×6 block of a pair matrix.
pub type Block6 = [[f64; DOF]; DOF];

/// Entries `(p, q)`, `p ≤ q`, of a 6×6 block that can be non-zero in the pair frame `d = x̂`:
/// reflection `y → −y` keeps `(U_x, e1, e3)` and flips `(U_y, Ω_z, e2)`, so only even–even and
/// odd–odd couplings survive (18 of 36), and of those the upper triangle determines the rest:
/// block (1,1) is symmetric, and block (1,2) satisfies `(B¹²)ᵀ = B²¹ = P B¹² P`
/// ([`parity_conjugate`]), i.e. `B¹²_qp = σ_p σ_q B¹²_pq` with `σ = −1` on `U_x, U_y`.
const FRAME_NZ: [(usize, usize); 12] =
    [(0, 0), (0, 3), (0, 5), (3, 3), (3, 5), (5, 5), (1, 1), (1, 2), (1, 4), (2, 2), (2, 4), (4, 4)];

/// Parity sign `σ_p` of sector entry `p` under the half-turn (−1 for `U_x, U_y`).
fn parity(p: usize) -> f64 {
    if p < 2 {
        -1.0
    } else {
        1.0
    }
}

/// Number of pair-frame functions (the independent non-zero entries of blocks (1,1) and (1,2),
/// [`PairFrame::values`]).
pub const N_FRAME: usize = 2 * FRAME_NZ.len();

/// Blocks (1,1) and (1,2) of a pair matrix in the pair frame, by their independent entries, with
/// the direction of the pair.
#[derive(Clone, Copy, Debug)]
pub struct PairFrame {
    /// The entries `(p, q)` of `FRAME_NZ` of block (1,1) (`d = x̂`), then those of block (1,2)
    /// (reduced units `a = μ = 1`, layout of [`PairMatrix`]).
    pub values: [f64; N_FRAME],
    /// `cos θ` of the pair direction `d = (cos θ, sin θ)`.
    pub cos: f64,
    /// `sin θ`.
    pub sin: f64,
}

impl PairFrame {
    /// Blocks (1,1) and (1,2) in the pair frame (`d = x̂`): block (1,1) symmetric, block (1,2)
    /// with `B¹²_qp = σ_p σ_q B¹²_pq` (`FRAME_NZ`), the entries coupling `(U_x, e1, e3)` to
    /// `(U_y, Ω_z, e2)` zero.
    pub fn blocks(&self) -> (Block6, Block6) {
        let mut b11 = [[0.0; DOF]; DOF];
        let mut b12 = [[0.0; DOF]; DOF];
        let nz = FRAME_NZ.len();
        for (k, &(p, q)) in FRAME_NZ.iter().enumerate() {
            let (v11, v12) = (self.values[k], self.values[nz + k]);
            b11[p][q] = v11;
            b11[q][p] = v11;
            b12[p][q] = v12;
            b12[q][p] = parity(p) * parity(q) * v12;
        }
        (b11, b12)
    }

    /// Blocks (1,1) and (1,2) rotated to the pair's direction: `Q B Q^T` with `Q` rotating
    /// `(U_x, U_y)` by θ, `(e1, e2)` by 2θ (the spin-2 pair `Y1, Y2` of [`crate::sector`]) and
    /// leaving `Ω_z`, `e3` alone ([`crate::sector::SectorRotation::conjugate`] of [`Self::blocks`],
    /// from the 24 values without the products with the frame blocks' zeros: the same values).
    /// The other blocks: (2,2) = [`parity_conjugate`] of (1,1), (2,1) = transpose of (1,2).
    #[inline]
    pub fn rotated(&self) -> (Block6, Block6) {
        let nz = FRAME_NZ.len();
        let (v11, v12) = self.values.split_at(nz);
        (rotate_frame_block(self.cos, self.sin, v11, 1.0), rotate_frame_block(self.cos, self.sin, v12, -1.0))
    }
}

/// `Q B Qᵀ` ([`crate::sector::SectorRotation::conjugate`] at the angle of `(c, s)`) of the
/// pair-frame block `B` with the entries `v` at [`FRAME_NZ`] (`p ≤ q`) and `B_qp = B_pq`, but
/// `B_qp = sign · B_pq` where `p` is a velocity slot and `q` not (`sign = −1` for block (1,2):
/// [`PairFrame::blocks`]). The entries coupling the even slots `(U_x, e1, e3)` to the odd ones
/// `(U_y, Ω_z, e2)` are zero, so of each pair of rows rotated only the one not zero in the
/// column is read (`c·a − s·0` is `c·a`): the rows' rotation costs a third of the dense one's
/// products, with the same values; then the columns' rotation, as there.
#[inline(always)]
fn rotate_frame_block(c: f64, s: f64, v: &[f64], sign: f64) -> Block6 {
    let (c2, s2) = (c * c - s * s, 2.0 * c * s);
    // FRAME_NZ: (0,0) (0,3) (0,5) (3,3) (3,5) (5,5) | (1,1) (1,2) (1,4) (2,2) (2,4) (4,4)
    let (f00, f03, f05, f33, f35, f55) = (v[0], v[1], v[2], v[3], v[4], v[5]);
    let (f11, f12, f14, f22, f24, f44) = (v[6], v[7], v[8], v[9], v[10], v[11]);
    let (f30, f50, f21, f41) = (sign * f03, sign * f05, sign * f12, sign * f14);
    // rows rotated: t = Q B, column by column (even columns 0, 3, 5 read rows 0, 3, 5; odd
    // columns 1, 2, 4 read rows 1, 2, 4)
    let mut t = [[0.0; DOF]; DOF];
    for (col, a0, a3, a5) in [(0, f00, f30, f50), (3, f03, f33, f35), (5, f05, f35, f55)] {
        t[0][col] = c * a0;
        t[1][col] = s * a0;
        t[3][col] = c2 * a3;
        t[4][col] = s2 * a3;
        t[5][col] = a5;
    }
    for (col, a1, a2, a4) in [(1, f11, f21, f41), (2, f12, f22, f24), (4, f14, f24, f44)] {
        t[0][col] = -(s * a1);
        t[1][col] = c * a1;
        t[2][col] = a2;
        t[3][col] = -(s2 * a4);
        t[4][col] = c2 * a4;
    }
    // columns rotated: t Qᵀ
    SectorRotation::new(c, s).rotate_columns(&mut t);
    t
}

/// `P B P` with `P = diag(−1, −1, 1, 1, 1, 1)`: the block (2,2) of a pair matrix from its block
/// (1,1). The half-turn about the midpoint swaps the spheres and maps `d → −d`; it flips `U, F`
/// and leaves `Ω_z`, `T_z` and the in-plane tensors alone, so `R^{22}(d) = R^{11}(−d) = P R^{11}(d) P`.
pub fn parity_conjugate(b: &Block6) -> Block6 {
    let mut t = *b;
    for p in 0..DOF {
        for q in 0..DOF {
            if (p < 2) != (q < 2) {
                t[p][q] = -t[p][q];
            }
        }
    }
    t
}

/// One term of the linear map from the 22 scalars to the pair-frame `R2B`.
#[derive(Clone, Copy)]
struct Term {
    entry: u8,
    scalar: u8,
    coef: f64,
}

/// The pair-frame `R2B` (blocks (1,1) and (1,2), the [`N_FRAME`] functions) is linear in the
/// 22 scalars: the coefficients, read off [`exact_pair_resistance_with`] at `x = (1, 0)` with one
/// scalar at 1 and the others at 0.
fn r2b_terms() -> &'static [Term] {
    static TERMS: OnceLock<Vec<Term>> = OnceLock::new();
    TERMS.get_or_init(|| {
        let mut terms = Vec::new();
        for k in 0..22 {
            let mut v = [0.0; 22];
            v[k] = 1.0;
            let m = exact_pair_resistance_with([1.0, 0.0], &ResistanceScalars::from_array(v));
            for (e, &(p, q)) in FRAME_NZ.iter().enumerate() {
                for (blk, off) in [(0usize, 0usize), (1, DOF)] {
                    let c = m[p][off + q];
                    if c != 0.0 {
                        terms.push(Term { entry: (blk * FRAME_NZ.len() + e) as u8, scalar: k as u8, coef: c });
                    }
                }
            }
        }
        terms.sort_by_key(|t| (t.entry, t.scalar));
        terms
    })
}

/// The pair-frame functions (blocks (1,1), (1,2) at the [`FRAME_NZ`] entries) of a 12×12 matrix.
fn frame_values(m: &PairMatrix) -> [f64; N_FRAME] {
    let mut out = [0.0; N_FRAME];
    for (e, &(p, q)) in FRAME_NZ.iter().enumerate() {
        out[e] = m[p][q];
        out[FRAME_NZ.len() + e] = m[p][DOF + q];
    }
    out
}

/// Smallest centre distance of the `R2B∞` table (contact).
pub const FAR_TABLE_R_MIN: f64 = 2.0;
/// Largest centre distance of the `R2B∞` table; beyond it `R2B∞` is inverted directly.
pub const FAR_TABLE_R_MAX: f64 = 10.0;
/// Number of table panels (uniform in `r`).
pub const FAR_TABLE_PANELS: usize = 64;
/// Chebyshev degree per panel.
pub const FAR_TABLE_DEGREE: usize = 11;

/// Piecewise-Chebyshev table ([`ChebTable`]) of the pair-frame `R2B∞(r)` on
/// `[FAR_TABLE_R_MIN, FAR_TABLE_R_MAX]`, built once a process.
fn far_table() -> &'static ChebTable<N_FRAME> {
    static TABLE: OnceLock<ChebTable<N_FRAME>> = OnceLock::new();
    TABLE.get_or_init(|| {
        ChebTable::new(FAR_TABLE_R_MIN, FAR_TABLE_R_MAX, FAR_TABLE_PANELS, FAR_TABLE_DEGREE + 1, |r| {
            frame_values(&far_field_pair_resistance([r, 0.0]))
        })
    })
}

/// Memory of the fast route's tables in bytes (the `R2B∞` Chebyshev table, the `R2B` map and
/// the two-body table with the map folded in).
pub fn frame_table_bytes() -> usize {
    far_table().coefficient_bytes() + std::mem::size_of_val(r2b_terms()) + r2b_table().bytes()
}

/// The pair-frame `R2B∞` functions at centre distance `r`: table in its range, direct inversion
/// beyond.
fn far_frame(r: f64) -> [f64; N_FRAME] {
    if (FAR_TABLE_R_MIN..=FAR_TABLE_R_MAX).contains(&r) {
        far_table().eval(r)
    } else {
        frame_values(&far_field_pair_resistance([r, 0.0]))
    }
}

/// The pair-frame `R2B` functions of the 22 scalars (storage order of
/// [`ResistanceScalars::to_array`]): the linear map [`r2b_terms`].
fn map_r2b(v: &[f64; NFUN]) -> [f64; N_FRAME] {
    let mut out = [0.0; N_FRAME];
    for t in r2b_terms() {
        out[t.entry as usize] += t.coef * v[t.scalar as usize];
    }
    out
}

/// The pair-frame `R2B` functions from the scalars.
fn exact_frame(sc: &ResistanceScalars) -> [f64; N_FRAME] {
    map_r2b(&sc.to_array())
}

/// The two-body table with the map [`map_r2b`] folded into its nodes (built once a process
/// from the embedded table: 640 nodes × 48 values, 246 kB): one Hermite interpolation gives
/// the 24 pair-frame `R2B` functions, instead of the 22 scalars and then the map.
fn r2b_table() -> &'static MappedTable<N_FRAME> {
    static TABLE: OnceLock<MappedTable<N_FRAME>> = OnceLock::new();
    TABLE.get_or_init(|| mapped_table(map_r2b))
}

/// The pair-frame `R2B` functions at centre distance `r`, held at `2 + min_gap` below it (the
/// rules of [`held_scalars`]): from [`r2b_table`] where [`held_scalars`] interpolates the
/// two-body table, else the map of [`held_scalars`]. Equal to `exact_frame(&held_scalars(r,
/// min_gap))` up to round-off (tests/lubrication.rs and the unit tests below).
fn r2b_frame(r: f64, min_gap: f64) -> [f64; N_FRAME] {
    let xi = r.max(2.0 + min_gap) - 2.0;
    if (DEFAULT_MIN_GAP..=TABLE_XI_MAX).contains(&xi) {
        r2b_table().interpolate(xi)
    } else {
        exact_frame(&held_scalars(r, min_gap))
    }
}

/// `R_nf = R2B − R2B∞` of the pair at separation `x = x² − x¹` in the pair frame (blocks (1,1),
/// (1,2)) and its direction; same holding rules as [`near_field_pair_exact`].
pub fn pair_frame(x: [f64; 2], min_gap: f64) -> PairFrame {
    let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
    let e = r2b_frame(r, min_gap);
    let rf = if r < 2.0 { 2.0 + min_gap } else { r };
    let f = far_frame(rf);
    PairFrame { values: std::array::from_fn(|k| e[k] - f[k]), cos: x[0] / r, sin: x[1] / r }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sector::SectorRotation;

    #[test]
    fn frame_rotation_equals_the_dense_conjugation() {
        // the rotation that skips the frame blocks' zeros against the dense one: equal values
        for k in 0..200 {
            let theta = 0.1 + 0.7 * k as f64;
            let r = 2.0 + 1e-6 + 0.02 * k as f64;
            let f = pair_frame([r * theta.cos(), r * theta.sin()], DEFAULT_MIN_GAP);
            let (b11, b12) = f.blocks();
            let q = SectorRotation::new(f.cos, f.sin);
            let (r11, r12) = f.rotated();
            for (fast, dense) in [(r11, q.conjugate(&b11)), (r12, q.conjugate(&b12))] {
                for p in 0..DOF {
                    for c in 0..DOF {
                        assert_eq!(fast[p][c], dense[p][c], "entry ({p}, {c}) at r = {r}, θ = {theta}");
                    }
                }
            }
        }
    }

    #[test]
    fn folded_table_equals_the_map_of_the_interpolated_scalars() {
        // the table with the map in its nodes against the map of the 22 interpolated scalars:
        // round-off of the O(1)…O(1/ξ) entries, relative to the largest entry of the pair
        let mut worst = 0.0f64;
        for k in 0..2000 {
            let xi = (1e-7f64.ln() + (k as f64 + 0.5) / 2000.0 * (12.0f64.ln() - 1e-7f64.ln())).exp();
            let folded = r2b_frame(2.0 + xi, DEFAULT_MIN_GAP);
            let mapped = exact_frame(&held_scalars(2.0 + xi, DEFAULT_MIN_GAP));
            let big = mapped.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (a, b) in folded.iter().zip(&mapped) {
                worst = worst.max((a - b).abs() / big);
            }
        }
        println!("folded table against the map of the scalars: {worst:.2e} of the largest entry");
        assert!(worst < 1e-14, "folded table off by {worst:.2e}");
    }
}

#[cfg(test)]
mod timing {
    use super::*;

    /// The cost of each part of the pair-frame near field over 200 000 distances. Ignored: a
    /// timing report that asserts nothing (a few seconds).
    #[test]
    #[ignore]
    fn frame_parts_timing() {
        let n = 200_000;
        let rs: Vec<f64> = (0..n).map(|k| 2.0 + 2.0 * ((k as f64 * 0.618).fract()).powi(2)).collect();
        let _ = pair_frame([3.0, 0.0], 1e-6);
        println!("r2b terms: {}", r2b_terms().len());
        let time = |name: &str, f: &dyn Fn(f64) -> f64| {
            let t0 = std::time::Instant::now();
            let mut acc = 0.0;
            for &r in &rs {
                acc += f(r);
            }
            println!("{name}: {:.1} ns/pair ({acc:.3e})", t0.elapsed().as_nanos() as f64 / n as f64);
        };
        for _ in 0..2 {
            time("held_scalars", &|r| held_scalars(r, 1e-6).xa11);
            time("held+exact_frame", &|r| exact_frame(&held_scalars(r, 1e-6))[3]);
            time("far_frame", &|r| far_frame(r)[5]);
            time("r2b_frame", &|r| r2b_frame(r, 1e-6)[3]);
            time("pair_frame", &|r| pair_frame([r * 0.6, r * 0.8], 1e-6).values[0]);
            time("pair_frame+rotated", &|r| pair_frame([r * 0.6, r * 0.8], 1e-6).rotated().0[1][0]);
            time("near_field_pair_exact", &|r| near_field_pair_exact([r * 0.6, r * 0.8], 1e-6)[1][0]);
        }
    }
}
