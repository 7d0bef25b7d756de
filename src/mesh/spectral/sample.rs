//! Brownian sampling of the wave-space part: `B ζ` with `B Bᵀ` exactly the operator of
//! [`SpectralMesh::apply_add`] (the positively split Ewald sum of Fiore, Balboa Usabiaga, Donev &
//! Swan 2017, J. Chem. Phys. 146, 124116, in quasi-2D).

use super::{MeshTiming, MeshWorkspace, SpectralMesh};
use crate::sector::DOF;
use rayon::prelude::*;
use rustfft::num_complex::Complex;

/// The square roots of the multipliers of a mesh's retained modes ([`SpectralMesh::wave_roots`]).
#[derive(Clone, Debug, Default)]
pub struct WaveRoots {
    /// Per retained mode (in the mesh's order), `(C/(M₁M₂))^{1/2}` of [`mode_root`].
    roots: Vec<[[f64; DOF]; DOF]>,
    /// Eigenvalues below zero (round-off), clipped.
    pub clipped: usize,
    /// The smallest eigenvalue of a mode's multiplier relative to its largest.
    pub smallest_relative_eigenvalue: f64,
}

/// The symmetric square root of `C/points`, `C` the real symmetric form `J* Ĝ J` of a mode's
/// block coefficients `c` (`crate::mesh::q2d::BlockCoefficients`: `Ĝ_qp = c_qp`, or `i c_qp` between a
/// force-kind and a couplet-kind index), with the count of its negative eigenvalues (clipped to
/// zero) and its smallest eigenvalue relative to the largest.
fn mode_root(c: &crate::mesh::q2d::BlockCoefficients, points: f64) -> ([[f64; DOF]; DOF], usize, f64) {
    // (J* Ĝ J)_qp = conj(j_q) Ĝ_qp j_p with j = (1, 1, i, i, i, i): −c_qp for q < 2 ≤ p, c_qp else
    let entry = |q: usize, p: usize| if q < 2 && p >= 2 { -c[q][p] } else { c[q][p] };
    let m = faer::Mat::from_fn(DOF, DOF, |q, p| 0.5 * (entry(q, p) + entry(p, q)) / points);
    let Ok(eig) = m.self_adjoint_eigen(faer::Side::Lower) else {
        return ([[f64::NAN; DOF]; DOF], DOF, f64::NAN);
    };
    let (z, lam) = (eig.U(), eig.S());
    let largest = (0..DOF).map(|k| lam[k]).fold(0.0f64, f64::max);
    let smallest = (0..DOF).map(|k| lam[k]).fold(f64::INFINITY, f64::min);
    let mut root = [[0.0; DOF]; DOF];
    let mut clipped = 0;
    for k in 0..DOF {
        if lam[k] < 0.0 {
            clipped += 1;
            continue;
        }
        let sq = lam[k].sqrt();
        for (q, row) in root.iter_mut().enumerate() {
            for (p, v) in row.iter_mut().enumerate() {
                *v += z[(q, k)] * sq * z[(p, k)];
            }
        }
    }
    (root, clipped, smallest / largest)
}

impl SpectralMesh {
    /// Normals a wave-space sample takes ([`Self::sample_add`]): six real fields on the mesh.
    pub fn sample_normals(&self) -> usize {
        DOF * self.m[0] * self.m[1]
    }

    /// `y += B ζ` for standard normals `ζ` ([`Self::sample_normals`] of them: six real white
    /// fields on the mesh), with `B Bᵀ` exactly the operator of [`Self::apply_add`]: that
    /// operator is `S* G S` (`S` the spreading, its adjoint the interpolation) with `G` the
    /// mesh convolution whose multiplier at a retained mode is `Ĝ₂D(k)/(A φ̂₁² φ̂₂²)`, positive
    /// semi-definite at every `k` (a `k_z` integral of the screened Oseen kernel between the
    /// moments' force densities, `B^UC² = B^UF B^DC`: `crate::screening`), so
    /// `B = S* G^{1/2}`, `G^{1/2}` the convolution by the mode-wise square root of the
    /// multiplier divided by `M₁M₂` (the transforms are unnormalised). The positively split
    /// Ewald sampling of Fiore, Balboa Usabiaga, Donev & Swan (2017), here in quasi-2D: no
    /// iteration on the wave part. The square root per mode: `Ĝ = J C J*` with
    /// `J = diag(1, 1, i, i, i, i)` and `C` real symmetric, `C^{1/2}` by its eigenvectors,
    /// eigenvalues below zero (round-off) clipped and counted.
    pub fn sample_add(&self, roots: &WaveRoots, normals: &[f64], y: &mut [f64], ws: &mut MeshWorkspace) -> MeshTiming {
        let n = self.starts.len();
        assert!(normals.len() == self.sample_normals() && y.len() == DOF * n);
        assert!(roots.roots.len() == self.modes.len(), "the roots of another mesh");
        let mut timing = MeshTiming::default();
        ws.spectra.resize_with(DOF, Vec::new);
        ws.fields.clear();
        ws.fields.extend(normals.chunks_exact(2).map(|z| Complex::new(z[0], z[1])));
        let roots = &roots.roots;
        let modes = &self.modes;
        self.transform_back(y, ws, &mut timing, |lo, part| {
            let zero = Complex::new(0.0, 0.0);
            let len = part[0].len();
            let first = modes.partition_point(|md| (md.idx as usize) < lo);
            let last = modes.partition_point(|md| (md.idx as usize) < lo + len);
            let mut cursor = 0;
            for (md, root) in modes[first..last].iter().zip(&roots[first..last]) {
                let i = md.idx as usize - lo;
                for piece in part.iter_mut() {
                    piece[cursor..i].fill(zero);
                }
                // t = J* s, u = C^{1/2} t, o = J u
                let t: [Complex<f64>; DOF] =
                    std::array::from_fn(
                        |q| if q < 2 { part[q][i] } else { Complex::new(part[q][i].im, -part[q][i].re) },
                    );
                for q in 0..DOF {
                    let u: Complex<f64> = (0..DOF).map(|p| t[p] * root[q][p]).sum();
                    part[q][i] = if q < 2 { u } else { Complex::new(-u.im, u.re) };
                }
                cursor = i + 1;
            }
            for piece in part.iter_mut() {
                piece[cursor..].fill(zero);
            }
        });
        timing
    }

    /// The mode-wise square roots [`Self::sample_add`] multiplies by (the cell's and the
    /// mesh's: positions do not enter), computed in parallel.
    pub fn wave_roots(&self) -> WaveRoots {
        let points = (self.m[0] * self.m[1]) as f64;
        let all: Vec<([[f64; DOF]; DOF], usize, f64)> = self
            .modes
            .par_iter()
            .map(|md| mode_root(&crate::mesh::q2d::assemble_block(self.wave_vector(md.n), &md.a), points))
            .collect();
        WaveRoots {
            clipped: all.iter().map(|r| r.1).sum(),
            smallest_relative_eigenvalue: all.iter().map(|r| r.2).fold(f64::INFINITY, f64::min),
            roots: all.into_iter().map(|r| r.0).collect(),
        }
    }
}
