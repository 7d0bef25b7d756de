//! The even (in-plane) sector of a monolayer's unknowns.
//!
//! Reflection `z → −z` maps a monolayer (centres at `z = 0`) in an in-plane flow onto itself,
//! so the odd unknowns (`F_z, T_x, T_y, S_xz, S_yz`) vanish and each particle carries **six**
//! (theory.md §1): generalised forces `(F_x, F_y, T_z, s_1, s_2, s_3)` dual to generalised
//! velocities `(U_x, U_y, Ω_z, e_1, e_2, e_3)`. The stresslet (and rate of strain) components are
//! taken on the orthonormal symmetric traceless basis
//!
//! ```text
//! Y1 = (xx − yy)/√2,   Y2 = (xy + yx)/√2,   Y3 = (2zz − xx − yy)/√6,
//! ```
//!
//! so that `S:E = Σ s_α e_α` and the grand mobility stays symmetric. `Y3` carries `S_zz`, which is
//! generally non-zero (`S_zz = −S_xx − S_yy`).

/// Number of unknowns per particle in the even sector.
pub const DOF: usize = 6;
/// Translational and rotational unknowns per particle (`U_x, U_y, Ω_z`).
pub const RIGID_DOF: usize = 3;

const R2: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// The three basis tensors `Y_α` as 3×3 matrices.
pub fn stresslet_basis() -> [[[f64; 3]; 3]; 3] {
    let r6 = 1.0 / 6f64.sqrt();
    [
        [[R2, 0.0, 0.0], [0.0, -R2, 0.0], [0.0, 0.0, 0.0]],
        [[0.0, R2, 0.0], [R2, 0.0, 0.0], [0.0, 0.0, 0.0]],
        [[-r6, 0.0, 0.0], [0.0, -r6, 0.0], [0.0, 0.0, 2.0 * r6]],
    ]
}

/// Components `t_α = Y_α : T` of a 3×3 tensor (its symmetric traceless part on the basis).
pub fn components_of(t: &[[f64; 3]; 3]) -> [f64; 3] {
    let y = stresslet_basis();
    let mut c = [0.0; 3];
    for (a, ya) in y.iter().enumerate() {
        for i in 0..3 {
            for j in 0..3 {
                c[a] += ya[i][j] * t[i][j];
            }
        }
    }
    c
}

/// The symmetric traceless tensor `Σ c_α Y_α`.
pub fn tensor_of(c: &[f64; 3]) -> [[f64; 3]; 3] {
    let y = stresslet_basis();
    let mut t = [[0.0; 3]; 3];
    for (a, ya) in y.iter().enumerate() {
        for i in 0..3 {
            for j in 0..3 {
                t[i][j] += c[a] * ya[i][j];
            }
        }
    }
    t
}

/// The rotation `R(θ)` of the even sector about `z`, given by `(cos θ, sin θ)`: the in-plane
/// vectors `(F_x, F_y)` / `(U_x, U_y)` turn by `θ`, `T_z` / `Ω_z` and `s_3` / `e_3` stay, and the
/// tensor pair `(s_1, s_2)` / `(e_1, e_2)` on `Y1, Y2` turns by `2θ` (a second-rank tensor). A
/// pair's blocks are tabulated in the frame whose `x` axis is the line of centres and brought
/// to the lab by it (the far field's real-space pairs, the two-sphere resistance blocks).
#[derive(Clone, Copy, Debug)]
pub struct SectorRotation {
    c: f64,
    s: f64,
    c2: f64,
    s2: f64,
}

impl SectorRotation {
    /// The rotation by the angle whose cosine and sine are `c`, `s` (`c² + s² = 1`, not checked).
    #[inline(always)]
    pub fn new(c: f64, s: f64) -> Self {
        Self { c, s, c2: c * c - s * s, s2: 2.0 * c * s }
    }

    /// `R(θ)ᵀ v`: a lab-frame sector vector into the pair frame.
    #[inline(always)]
    pub fn to_frame(self, v: &[f64; DOF]) -> [f64; DOF] {
        let Self { c, s, c2, s2 } = self;
        [c * v[0] + s * v[1], c * v[1] - s * v[0], v[2], c2 * v[3] + s2 * v[4], c2 * v[4] - s2 * v[3], v[5]]
    }

    /// `R(θ) w`: a pair-frame sector vector back into the lab frame.
    #[inline(always)]
    pub fn back(self, w: &[f64; DOF]) -> [f64; DOF] {
        let Self { c, s, c2, s2 } = self;
        [c * w[0] - s * w[1], s * w[0] + c * w[1], w[2], c2 * w[3] - s2 * w[4], s2 * w[3] + c2 * w[4], w[5]]
    }

    /// `R(θ) B R(θ)ᵀ`: a pair-frame 6×6 block into the lab frame.
    pub fn conjugate(self, b: &[[f64; DOF]; DOF]) -> [[f64; DOF]; DOF] {
        let Self { c, s, c2, s2 } = self;
        let mut t = *b;
        for col in 0..DOF {
            let (a0, a1) = (t[0][col], t[1][col]);
            t[0][col] = c * a0 - s * a1;
            t[1][col] = s * a0 + c * a1;
            let (a3, a4) = (t[3][col], t[4][col]);
            t[3][col] = c2 * a3 - s2 * a4;
            t[4][col] = s2 * a3 + c2 * a4;
        }
        self.rotate_columns(&mut t);
        t
    }

    /// `T R(θ)ᵀ` in place: the columns of a 6×6 block turned (the second half of
    /// [`Self::conjugate`]; also used by the near field's sparse pair-frame rotation).
    #[inline(always)]
    pub fn rotate_columns(self, t: &mut [[f64; DOF]; DOF]) {
        let Self { c, s, c2, s2 } = self;
        for row in t.iter_mut() {
            let (a0, a1) = (row[0], row[1]);
            row[0] = c * a0 - s * a1;
            row[1] = s * a0 + c * a1;
            let (a3, a4) = (row[3], row[4]);
            row[3] = c2 * a3 - s2 * a4;
            row[4] = s2 * a3 + c2 * a4;
        }
    }
}

/// A symmetric traceless tensor by its four non-trivial Cartesian entries
/// (`xx, xy, yy, zz`; `xz = yz = 0` in the even sector).
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct InPlaneTensor {
    /// `T_xx`
    pub xx: f64,
    /// `T_xy = T_yx`
    pub xy: f64,
    /// `T_yy`
    pub yy: f64,
    /// `T_zz = −T_xx − T_yy`
    pub zz: f64,
}

impl InPlaneTensor {
    /// From basis components.
    pub fn from_components(c: &[f64; 3]) -> Self {
        let t = tensor_of(c);
        Self { xx: t[0][0], xy: t[0][1], yy: t[1][1], zz: t[2][2] }
    }

    /// Basis components of this tensor (its trace is ignored: only the traceless part is kept).
    pub fn components(&self) -> [f64; 3] {
        components_of(&[[self.xx, self.xy, 0.0], [self.xy, self.yy, 0.0], [0.0, 0.0, self.zz]])
    }

    /// `self · factor`.
    pub fn scaled(&self, f: f64) -> Self {
        Self { xx: self.xx * f, xy: self.xy * f, yy: self.yy * f, zz: self.zz * f }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sector_rotation_turns_vectors_by_theta_and_tensors_by_two_theta() {
        let th: f64 = 0.7;
        let r = SectorRotation::new(th.cos(), th.sin());
        let v = [0.3, -1.1, 0.5, 0.9, -0.2, 1.7];
        // to_frame undoes back, exactly up to round-off
        let w = r.to_frame(&r.back(&v));
        assert!(v.iter().zip(&w).all(|(a, b)| (a - b).abs() < 1e-15));
        // the stresslet components turn as the Cartesian tensor does: R T Rᵀ on Y1, Y2, Y3
        let t = tensor_of(&[v[3], v[4], v[5]]);
        let q = [[th.cos(), -th.sin(), 0.0], [th.sin(), th.cos(), 0.0], [0.0, 0.0, 1.0]];
        let mut rt = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                rt[i][j] =
                    (0..3).flat_map(|k| (0..3).map(move |l| (k, l))).map(|(k, l)| q[i][k] * t[k][l] * q[j][l]).sum();
            }
        }
        let back = r.back(&v);
        let want = components_of(&rt);
        assert!((0..3).all(|a| (back[3 + a] - want[a]).abs() < 1e-14), "{back:?} {want:?}");
        assert!((back[0] - (th.cos() * v[0] - th.sin() * v[1])).abs() < 1e-15 && back[2] == v[2]);
        // conjugate(B) v = back(B to_frame(v))
        let b: [[f64; DOF]; DOF] =
            std::array::from_fn(|i| std::array::from_fn(|j| ((i * 7 + j * 3) % 11) as f64 - 5.0));
        let lhs: Vec<f64> = r.conjugate(&b).iter().map(|row| row.iter().zip(&v).map(|(x, y)| x * y).sum()).collect();
        let u = r.to_frame(&v);
        let bu: [f64; DOF] = std::array::from_fn(|i| b[i].iter().zip(&u).map(|(x, y)| x * y).sum());
        let rhs = r.back(&bu);
        assert!(lhs.iter().zip(&rhs).all(|(a, b)| (a - b).abs() < 1e-12), "{lhs:?} {rhs:?}");
    }

    #[test]
    fn basis_is_orthonormal_symmetric_and_traceless() {
        let y = stresslet_basis();
        for a in 0..3 {
            for b in 0..3 {
                let mut dot = 0.0;
                for i in 0..3 {
                    for j in 0..3 {
                        dot += y[a][i][j] * y[b][i][j];
                        assert_eq!(y[a][i][j], y[a][j][i]);
                    }
                }
                assert!((dot - if a == b { 1.0 } else { 0.0 }).abs() < 1e-15);
            }
            assert!((y[a][0][0] + y[a][1][1] + y[a][2][2]).abs() < 1e-15);
        }
        let t = InPlaneTensor { xx: 0.3, xy: -1.1, yy: 0.5, zz: -0.8 };
        let back = InPlaneTensor::from_components(&t.components());
        assert!((back.xx - t.xx).abs() < 1e-15 && (back.zz - t.zz).abs() < 1e-15);
    }
}
