//! Contact pairs and the maps between pair normal forces and particle velocities.
//!
//! For a pair `α = (i, j)`, `i < j`, with minimum-image separation `d_α = x_i − x_j + s_α`
//! (`s_α` the lattice vector that makes it the minimum image; zero in free space), distance
//! `r_α = |d_α|`, normal `n_α = d_α/r_α` (unit, from `j` to `i`) and surface gap
//! `h_α = r_α − 2a`:
//!
//! * **approach-rate map** `Gᵀ`: `ḣ_α = n_α·(U_i − U_j + L·s_α)`. The image of `j` that `i`
//!   sees sits at `x_j − s_α`; in a cell deforming with the flow `u∞ = L·x` (Lees–Edwards in
//!   shear) it moves at `U_j − L·s_α`, hence the `L·s_α` term. `U` are absolute (lab-frame)
//!   velocities; `ḣ > 0` is opening.
//! * **its transpose** `G`: pair normal forces `λ_α ≥ 0` (repulsive) give `+λ_α n_α` on `i` and
//!   `−λ_α n_α` on `j` (the forces on the particles; in the resistance convention of
//!   `twobody` these are the external forces the particles exert on the fluid).
//! * **Delassus operator** `W = Gᵀ M G` with `M` the symmetric positive (semi)definite mobility
//!   from particle forces to particle velocities that the caller supplies (in production, the
//!   full hydrodynamic solve with lubrication; `W` is then SPD for independent contacts).
//!
//! The `L·s_α` term is affine, not linear in `U`: it belongs to the drive `q`, not to `W`
//! ([`ContactMap::apply_gt`] is the linear part, [`ContactMap::approach_rates`] the full rate).

use crate::flow::LinearFlow;
use crate::system::close_pairs;
use crate::system::Domain;

/// One candidate contact (lengths physical).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactPair {
    /// First particle (`i < j`).
    pub i: usize,
    /// Second particle.
    pub j: usize,
    /// Unit normal from `j` to `i` (`d/|d|`).
    pub normal: [f64; 2],
    /// Separation `d = x_i − x_j + shift` (minimum image; length).
    pub separation: [f64; 2],
    /// Centre distance `r = |d|` (length).
    pub distance: f64,
    /// Surface gap `h = r − 2a` (length; negative means overlap).
    pub gap: f64,
    /// Lattice shift `s = d − (x_i − x_j)` (length; zero in free space).
    pub shift: [f64; 2],
}

/// All pairs whose surface gap is below `reach` (length), `i < j`, sorted by `(i, j)`, each with
/// its minimum image (periodic cells: one image per pair, so `reach` must be below half the
/// shortest period minus `2a` for the list to be complete; [`crate::system::close_pairs`]).
/// `radius` is `a` (length).
pub fn contact_pairs(domain: &Domain, positions: &[[f64; 2]], radius: f64, reach: f64) -> Vec<ContactPair> {
    let cut = 2.0 * radius + reach;
    close_pairs(domain, positions, cut)
        .into_iter()
        .filter_map(|(i, j)| {
            let raw = [positions[i][0] - positions[j][0], positions[i][1] - positions[j][1]];
            let d = match domain {
                Domain::Unbounded => raw,
                Domain::Periodic(l) => l.minimum_image(raw),
            };
            let r = d[0].hypot(d[1]);
            let gap = r - 2.0 * radius;
            (gap < reach && r > 0.0).then(|| ContactPair {
                i,
                j,
                normal: [d[0] / r, d[1] / r],
                separation: d,
                distance: r,
                gap,
                shift: [d[0] - raw[0], d[1] - raw[1]],
            })
        })
        .collect()
}

/// The contact maps `G`, `Gᵀ` for a fixed set of pairs among `particles` particles.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactMap {
    pairs: Vec<ContactPair>,
    particles: usize,
}

impl ContactMap {
    /// The maps for `pairs` among `particles` particles.
    ///
    /// # Panics
    /// If a pair index is `≥ particles` or a pair joins a particle to itself (a programming
    /// error: pairs come from [`contact_pairs`] on the same positions). The apply methods panic
    /// likewise on slices of the wrong length.
    pub fn new(pairs: Vec<ContactPair>, particles: usize) -> Self {
        assert!(pairs.iter().all(|p| p.i < particles && p.j < particles && p.i != p.j), "pair index out of range");
        Self { pairs, particles }
    }

    /// The pairs.
    pub fn pairs(&self) -> &[ContactPair] {
        &self.pairs
    }

    /// Number of pairs (contacts).
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// True when there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// Number of particles.
    pub fn particles(&self) -> usize {
        self.particles
    }

    /// Linear part of `Gᵀ`: `out_α = n_α·(U_i − U_j)` (velocity; `velocities` per particle).
    pub fn apply_gt(&self, velocities: &[[f64; 2]], out: &mut [f64]) {
        assert_eq!(velocities.len(), self.particles);
        assert_eq!(out.len(), self.pairs.len());
        for (o, p) in out.iter_mut().zip(&self.pairs) {
            let (u, v) = (velocities[p.i], velocities[p.j]);
            *o = p.normal[0] * (u[0] - v[0]) + p.normal[1] * (u[1] - v[1]);
        }
    }

    /// The full approach rates `ḣ_α = n_α·(U_i − U_j + L·s_α)` (velocity) for absolute
    /// particle velocities `velocities` in the flow `flow`.
    pub fn approach_rates(&self, velocities: &[[f64; 2]], flow: &LinearFlow) -> Vec<f64> {
        let mut out = vec![0.0; self.pairs.len()];
        self.apply_gt(velocities, &mut out);
        for (o, p) in out.iter_mut().zip(&self.pairs) {
            let ls = flow.velocity_at(p.shift);
            *o += p.normal[0] * ls[0] + p.normal[1] * ls[1];
        }
        out
    }

    /// `G`: particle forces (force) from pair normal forces `lambda` (force, `≥ 0` repulsive):
    /// `+λ n` on `i`, `−λ n` on `j`. `forces` is overwritten.
    pub fn apply_g(&self, lambda: &[f64], forces: &mut [[f64; 2]]) {
        assert_eq!(lambda.len(), self.pairs.len());
        assert_eq!(forces.len(), self.particles);
        forces.iter_mut().for_each(|f| *f = [0.0; 2]);
        for (&l, p) in lambda.iter().zip(&self.pairs) {
            let f = [l * p.normal[0], l * p.normal[1]];
            forces[p.i][0] += f[0];
            forces[p.i][1] += f[1];
            forces[p.j][0] -= f[0];
            forces[p.j][1] -= f[1];
        }
    }

    /// The drive of the hard-contact LCP (Yan et al. 2020): `q_α = ḣ⁰_α + (h_α − δ)/Δt`
    /// (velocity), with `rates0` the approach rates without contact forces, `contact_gap` the
    /// physical gap `δ` at which surfaces touch and `dt` the step (time). With `λ` the LCP
    /// solution, a first-order step gives `h(t + Δt) = h + Δt (ḣ⁰ + Wλ) = δ + Δt w ≥ δ`, with
    /// equality on the loaded pairs.
    pub fn drive(&self, rates0: &[f64], contact_gap: f64, dt: f64) -> Vec<f64> {
        assert_eq!(rates0.len(), self.pairs.len());
        rates0.iter().zip(&self.pairs).map(|(r, p)| r + (p.gap - contact_gap) / dt).collect()
    }

    /// `out = W λ = Gᵀ M G λ` through one application of the caller's mobility
    /// `mobility(forces, velocities)` (forces → velocity changes, both per particle).
    pub fn apply_delassus<E>(
        &self,
        mobility: &mut impl FnMut(&[[f64; 2]], &mut [[f64; 2]]) -> Result<(), E>,
        lambda: &[f64],
        out: &mut [f64],
    ) -> Result<(), E> {
        let mut f = vec![[0.0; 2]; self.particles];
        let mut u = vec![[0.0; 2]; self.particles];
        self.apply_g(lambda, &mut f);
        mobility(&f, &mut u)?;
        self.apply_gt(&u, out);
        Ok(())
    }

    /// The operator `λ ↦ Wλ` as a closure for [`super::lcp::solve_bbpgd`]: each call is one
    /// application of `mobility`.
    pub fn delassus<'a, E, M>(&'a self, mut mobility: M) -> impl FnMut(&[f64], &mut [f64]) -> Result<(), E> + 'a
    where
        M: FnMut(&[[f64; 2]], &mut [[f64; 2]]) -> Result<(), E> + 'a,
    {
        move |l: &[f64], o: &mut [f64]| self.apply_delassus(&mut mobility, l, o)
    }

    /// The dense `W` (row-major, `len × len`) by `len` applications of `mobility`, symmetrised
    /// (`(W + Wᵀ)/2`); for small systems and for the dense reference solver.
    pub fn dense_delassus<E>(
        &self,
        mut mobility: impl FnMut(&[[f64; 2]], &mut [[f64; 2]]) -> Result<(), E>,
    ) -> Result<Vec<f64>, E> {
        dense_symmetric(self.pairs.len(), |e, col| self.apply_delassus(&mut mobility, e, col))
    }
}

/// Tangential maps for Coulomb friction ([`super::friction`]). For pair `α` the tangent is
/// `t = ẑ × n = (−n_y, n_x)` and the contact point sits at the middle of the line of centres,
/// a lever `ℓ = r/2` from each centre (`x_i − ℓn` on `i`, `x_j + ℓn` on `j`; `ℓ = a + h/2`, so
/// it differs from `a` by `O(δ)`). Choosing one point for both spheres makes the pair of contact
/// forces free of any net couple (the angular momentum of the pair is untouched, and the total
/// stress stays symmetric, [`super::stress`]).
///
/// * `G` (tangential column): a tangential force `f` (on `i` along `t`) gives `+f t` on `i`,
///   `−f t` on `j`, and the torques `(−ℓn) × (f t) = −ℓ f ẑ` on `i` and `(ℓn) × (−f t) = −ℓ f ẑ`
///   on `j`.
/// * `Gᵀ` (slip rate): the velocity of `i`'s contact point is `U_i + Ω_i ẑ × (−ℓn) = U_i − ℓΩ_i t`,
///   of `j`'s (its image at `x_j − s` moving with `U_j − L·s`) `U_j − L·s + ℓΩ_j t`, so the slip of
///   `i` relative to `j` along `t` is `v = t·(U_i − U_j + L·s) − ℓ(Ω_i + Ω_j)`. The power of the
///   contact forces is `λ ḣ + f v`, so these maps are transposes of each other and Coulomb's
///   force opposes `v`.
impl ContactMap {
    /// Linear part of the tangential `Gᵀ`: `out_α = t_α·(U_i − U_j) − ℓ_α(Ω_i + Ω_j)` (velocity)
    /// for particle velocities and angular velocities `Ω_z` (1/time).
    pub fn apply_gt_tangential(&self, velocities: &[[f64; 2]], omegas: &[f64], out: &mut [f64]) {
        assert_eq!(velocities.len(), self.particles);
        assert_eq!(omegas.len(), self.particles);
        assert_eq!(out.len(), self.pairs.len());
        for (o, p) in out.iter_mut().zip(&self.pairs) {
            let (u, v) = (velocities[p.i], velocities[p.j]);
            let t = [-p.normal[1], p.normal[0]];
            *o = t[0] * (u[0] - v[0]) + t[1] * (u[1] - v[1]) - 0.5 * p.distance * (omegas[p.i] + omegas[p.j]);
        }
    }

    /// The full slip rates `v_α = t_α·(U_i − U_j + L·s_α) − ℓ_α(Ω_i + Ω_j)` (velocity) for
    /// absolute velocities and angular velocities in the flow `flow`.
    pub fn slip_rates(&self, velocities: &[[f64; 2]], omegas: &[f64], flow: &LinearFlow) -> Vec<f64> {
        let mut out = vec![0.0; self.pairs.len()];
        self.apply_gt_tangential(velocities, omegas, &mut out);
        for (o, p) in out.iter_mut().zip(&self.pairs) {
            let ls = flow.velocity_at(p.shift);
            *o += -p.normal[1] * ls[0] + p.normal[0] * ls[1];
        }
        out
    }

    /// `G` with friction: particle forces (force) and torques (force × length) from normal
    /// forces `lambda` and tangential forces `tangential` (both force; [`Self::apply_g`] plus the
    /// tangential column above). `forces` and `torques` are overwritten.
    pub fn apply_g_friction(&self, lambda: &[f64], tangential: &[f64], forces: &mut [[f64; 2]], torques: &mut [f64]) {
        assert_eq!(tangential.len(), self.pairs.len());
        assert_eq!(torques.len(), self.particles);
        self.apply_g(lambda, forces);
        torques.iter_mut().for_each(|t| *t = 0.0);
        for (&f, p) in tangential.iter().zip(&self.pairs) {
            let t = [-p.normal[1] * f, p.normal[0] * f];
            forces[p.i][0] += t[0];
            forces[p.i][1] += t[1];
            forces[p.j][0] -= t[0];
            forces[p.j][1] -= t[1];
            let torque = -0.5 * p.distance * f;
            torques[p.i] += torque;
            torques[p.j] += torque;
        }
    }

    /// `out = W x` for `x = (λ, f)` (length `2m`; `out` likewise `(ḣ, v)`) through one
    /// application of `mobility(forces, torques, velocities, angular velocities)`.
    pub fn apply_delassus_friction<E>(
        &self,
        mobility: &mut impl FnMut(&[[f64; 2]], &[f64], &mut [[f64; 2]], &mut [f64]) -> Result<(), E>,
        x: &[f64],
        out: &mut [f64],
    ) -> Result<(), E> {
        let m = self.pairs.len();
        assert!(x.len() == 2 * m && out.len() == 2 * m);
        let mut f = vec![[0.0; 2]; self.particles];
        let mut t = vec![0.0; self.particles];
        let mut u = vec![[0.0; 2]; self.particles];
        let mut w = vec![0.0; self.particles];
        self.apply_g_friction(&x[..m], &x[m..], &mut f, &mut t);
        mobility(&f, &t, &mut u, &mut w)?;
        let (on, ot) = out.split_at_mut(m);
        self.apply_gt(&u, on);
        self.apply_gt_tangential(&u, &w, ot);
        Ok(())
    }

    /// The dense frictional `W` (row-major `2m × 2m`, unknowns `(λ, f)`) by `2m` applications
    /// of `mobility`, symmetrised (`(W + Wᵀ)/2`); for the dense reference
    /// ([`super::friction::solve_dense`]).
    pub fn dense_delassus_friction<E>(
        &self,
        mut mobility: impl FnMut(&[[f64; 2]], &[f64], &mut [[f64; 2]], &mut [f64]) -> Result<(), E>,
    ) -> Result<Vec<f64>, E> {
        dense_symmetric(2 * self.pairs.len(), |e, col| self.apply_delassus_friction(&mut mobility, e, col))
    }
}

/// The dense symmetric matrix (row-major, `n × n`) of a linear map known only through `apply`
/// (one application per column, then symmetrised `(W + Wᵀ)/2` against round-off): the dense
/// Delassus operators of the reference solvers are formed this way.
pub(crate) fn dense_symmetric<E>(
    n: usize,
    mut apply: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
) -> Result<Vec<f64>, E> {
    let mut w = vec![0.0; n * n];
    let mut e = vec![0.0; n];
    let mut col = vec![0.0; n];
    for k in 0..n {
        e.iter_mut().for_each(|v| *v = 0.0);
        e[k] = 1.0;
        apply(&e, &mut col)?;
        for r in 0..n {
            w[r * n + k] = col[r];
        }
    }
    for r in 0..n {
        for c in r + 1..n {
            let s = 0.5 * (w[r * n + c] + w[c * n + r]);
            w[r * n + c] = s;
            w[c * n + r] = s;
        }
    }
    Ok(w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::Lattice;

    #[test]
    fn g_is_the_transpose_of_gt_and_images_carry_the_flow() {
        let l = Lattice::square(10.0).unwrap();
        let pos = vec![[0.5, 5.0], [9.7, 5.3], [3.0, 3.0], [5.1, 3.0]];
        let pairs = contact_pairs(&Domain::Periodic(l), &pos, 1.0, 0.5);
        assert_eq!(pairs.len(), 2);
        let p = pairs.iter().find(|p| p.i == 0 && p.j == 1).unwrap();
        assert!((p.separation[0] - 0.8).abs() < 1e-12 && (p.shift[0] - 10.0).abs() < 1e-12);
        assert!((p.gap - (0.8f64.hypot(0.3) - 2.0)).abs() < 1e-12);
        let map = ContactMap::new(pairs, 4);
        let u = vec![[0.3, -0.2], [1.0, 0.5], [-0.4, 0.1], [0.2, 0.7]];
        let lam = vec![0.7, 1.3];
        let mut gtu = vec![0.0; 2];
        map.apply_gt(&u, &mut gtu);
        let mut gl = vec![[0.0; 2]; 4];
        map.apply_g(&lam, &mut gl);
        let a: f64 = gtu.iter().zip(&lam).map(|(x, y)| x * y).sum();
        let b: f64 = gl.iter().zip(&u).map(|(f, v)| f[0] * v[0] + f[1] * v[1]).sum();
        assert!((a - b).abs() < 1e-14);
        // rigid co-motion with the affine flow: every pair (images included) has ḣ = n·L·d, and
        // zero rate for a rotation (d ⟂ L d)
        let rot = LinearFlow::new([[0.0, -1.0], [1.0, 0.0]]).unwrap();
        let uu: Vec<[f64; 2]> = pos.iter().map(|&x| rot.velocity_at(x)).collect();
        for r in map.approach_rates(&uu, &rot) {
            assert!(r.abs() < 1e-12, "{r}");
        }
    }
}
