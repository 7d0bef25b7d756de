//! Two-dimensional Bravais lattices for doubly periodic monolayers.
//!
//! A lattice is given by a basis `B = [b1 b2]` (lengths in units of the sphere radius inside the
//! library); its cell area is `A = |det B|` and its reciprocal vectors are `k = 2π B⁻ᵀ n`,
//! `n ∈ Z²` (theory.md §3). Minimum-image and neighbour searches use the Gauss–Lagrange reduced
//! basis (Nguyen & Stehlé's "Lagrange's algorithm"), for which the shortest vectors are found by
//! checking a small neighbourhood.

pub mod reproducing;

use crate::error::InputError;

/// A 2D Bravais lattice with basis vectors `b1`, `b2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lattice {
    b1: [f64; 2],
    b2: [f64; 2],
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

fn norm2(a: [f64; 2]) -> f64 {
    dot(a, a)
}

impl Lattice {
    /// A lattice from two basis vectors; fails when they are non-finite or (nearly) parallel.
    pub fn new(b1: [f64; 2], b2: [f64; 2]) -> Result<Self, InputError> {
        if b1.iter().chain(&b2).any(|v| !v.is_finite()) {
            return Err(InputError::new("basis", "has a non-finite entry"));
        }
        let det = b1[0] * b2[1] - b1[1] * b2[0];
        let scale = norm2(b1).sqrt() * norm2(b2).sqrt();
        if scale == 0.0 || det.abs() <= 1e-10 * scale {
            return Err(InputError::new(
                "basis",
                "is degenerate: the two basis vectors are zero or parallel, so they span no cell",
            ));
        }
        Ok(Self { b1, b2 })
    }

    /// A square lattice of side `l`.
    pub fn square(l: f64) -> Result<Self, InputError> {
        Self::new([l, 0.0], [0.0, l])
    }

    /// The basis vectors `(b1, b2)`.
    pub fn basis(&self) -> ([f64; 2], [f64; 2]) {
        (self.b1, self.b2)
    }

    /// Cell area `A = |det B|`.
    pub fn area(&self) -> f64 {
        (self.b1[0] * self.b2[1] - self.b1[1] * self.b2[0]).abs()
    }

    /// The same lattice scaled by `f` (all lengths times `f`).
    pub fn scaled(&self, f: f64) -> Self {
        Self { b1: [self.b1[0] * f, self.b1[1] * f], b2: [self.b2[0] * f, self.b2[1] * f] }
    }

    /// Fractional coordinates `s = B⁻¹ x`.
    pub fn fractional(&self, x: [f64; 2]) -> [f64; 2] {
        let det = self.b1[0] * self.b2[1] - self.b1[1] * self.b2[0];
        [(self.b2[1] * x[0] - self.b2[0] * x[1]) / det, (-self.b1[1] * x[0] + self.b1[0] * x[1]) / det]
    }

    /// Cartesian position `x = B s`.
    pub fn cartesian(&self, s: [f64; 2]) -> [f64; 2] {
        [self.b1[0] * s[0] + self.b2[0] * s[1], self.b1[1] * s[0] + self.b2[1] * s[1]]
    }

    /// The lattice vector `n1 b1 + n2 b2`.
    pub fn vector(&self, n1: i64, n2: i64) -> [f64; 2] {
        self.cartesian([n1 as f64, n2 as f64])
    }

    /// Reciprocal basis `(g1, g2)` with `g_i · b_j = 2π δ_ij`.
    pub fn reciprocal_basis(&self) -> ([f64; 2], [f64; 2]) {
        let det = self.b1[0] * self.b2[1] - self.b1[1] * self.b2[0];
        let f = 2.0 * std::f64::consts::PI / det;
        ([self.b2[1] * f, -self.b2[0] * f], [-self.b1[1] * f, self.b1[0] * f])
    }

    /// The Gauss–Lagrange reduced basis of the same lattice: `|b1| ≤ |b2|` and
    /// `|b1·b2| ≤ |b1|²/2`, so `b1` is a shortest non-zero vector and `b2` the shortest
    /// independent of it.
    pub fn reduced(&self) -> Self {
        let (mut u, mut v) = (self.b1, self.b2);
        if norm2(u) > norm2(v) {
            std::mem::swap(&mut u, &mut v);
        }
        for _ in 0..10_000 {
            let m = (dot(u, v) / norm2(u)).round();
            v = [v[0] - m * u[0], v[1] - m * u[1]];
            if norm2(v) >= norm2(u) {
                break;
            }
            std::mem::swap(&mut u, &mut v);
        }
        // keep a right-handed basis
        if u[0] * v[1] - u[1] * v[0] < 0.0 {
            v = [-v[0], -v[1]];
        }
        Self { b1: u, b2: v }
    }

    /// Length of the shortest non-zero lattice vector.
    pub fn shortest_vector(&self) -> f64 {
        norm2(self.reduced().b1).sqrt()
    }

    /// True when the two lattices are the same point set (bases related by a unimodular
    /// integer matrix), to relative tolerance `tol`.
    pub fn same_lattice_as(&self, other: &Lattice, tol: f64) -> bool {
        let f1 = self.fractional(other.b1);
        let f2 = self.fractional(other.b2);
        let close = |v: f64| (v - v.round()).abs() < tol;
        let det = f1[0].round() * f2[1].round() - f1[1].round() * f2[0].round();
        f1.iter().chain(&f2).all(|&v| close(v)) && det.abs() == 1.0
    }

    /// Wraps `x` into the cell `B·[0, 1)²`.
    pub fn wrap(&self, x: [f64; 2]) -> [f64; 2] {
        let s = self.fractional(x);
        self.cartesian([s[0] - s[0].floor(), s[1] - s[1].floor()])
    }

    /// The minimum image of a separation `d`: `d + n` of least length over lattice vectors `n`.
    pub fn minimum_image(&self, d: [f64; 2]) -> [f64; 2] {
        let r = self.reduced();
        let s = r.fractional(d);
        let base =
            [d[0] - r.cartesian([s[0].round(), s[1].round()])[0], d[1] - r.cartesian([s[0].round(), s[1].round()])[1]];
        let mut best = base;
        for n1 in -1..=1 {
            for n2 in -1..=1 {
                let v = r.vector(n1, n2);
                let c = [base[0] + v[0], base[1] + v[1]];
                if norm2(c) < norm2(best) {
                    best = c;
                }
            }
        }
        best
    }

    /// All lattice vectors `n` with `|d + n| < radius`, for a separation `d` (any image).
    pub fn images_within(&self, d: [f64; 2], radius: f64) -> Vec<[f64; 2]> {
        let r = self.reduced();
        let m = r.minimum_image(d);
        let shift = [m[0] - d[0], m[1] - d[1]];
        // |n1 g|·|b| bound: |s_i| ≤ radius·|g_i|/(2π) for points inside the disc.
        let (g1, g2) = r.reciprocal_basis();
        let two_pi = 2.0 * std::f64::consts::PI;
        let n1max = (radius * norm2(g1).sqrt() / two_pi).ceil() as i64 + 1;
        let n2max = (radius * norm2(g2).sqrt() / two_pi).ceil() as i64 + 1;
        let mut out = Vec::new();
        for n1 in -n1max..=n1max {
            for n2 in -n2max..=n2max {
                let v = r.vector(n1, n2);
                let n = [shift[0] + v[0], shift[1] + v[1]];
                let c = [d[0] + n[0], d[1] + n[1]];
                if norm2(c) < radius * radius {
                    out.push(n);
                }
            }
        }
        out
    }

    /// All non-zero reciprocal vectors `k` with `|k| < kmax`.
    pub fn reciprocal_vectors_within(&self, kmax: f64) -> Vec<[f64; 2]> {
        let r = self.reduced();
        let (g1, g2) = r.reciprocal_basis();
        // the reciprocal basis of a reduced basis is close to reduced; bound as above
        let two_pi = 2.0 * std::f64::consts::PI;
        let (b1, b2) = r.basis();
        let n1max = (kmax * norm2(b1).sqrt() / two_pi).ceil() as i64 + 1;
        let n2max = (kmax * norm2(b2).sqrt() / two_pi).ceil() as i64 + 1;
        let mut out = Vec::new();
        for n1 in -n1max..=n1max {
            for n2 in -n2max..=n2max {
                if n1 == 0 && n2 == 0 {
                    continue;
                }
                let k = [n1 as f64 * g1[0] + n2 as f64 * g2[0], n1 as f64 * g1[1] + n2 as f64 * g2[1]];
                if norm2(k) < kmax * kmax {
                    out.push(k);
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reduction_keeps_the_lattice_and_finds_short_vectors() {
        let l = Lattice::new([3.0, 0.0], [7.3, 2.0]).unwrap();
        let r = l.reduced();
        assert!(l.same_lattice_as(&r, 1e-9));
        assert!((l.area() - r.area()).abs() < 1e-12);
        let (u, v) = r.basis();
        assert!(norm2(u) <= norm2(v) + 1e-12);
        assert!(dot(u, v).abs() <= 0.5 * norm2(u) + 1e-12);
        let d = l.minimum_image([10.0, 3.9]);
        for n in l.images_within([10.0, 3.9], 30.0) {
            let c = [10.0 + n[0], 3.9 + n[1]];
            assert!(norm2(d) <= norm2(c) + 1e-12);
        }
        assert!(Lattice::new([1.0, 2.0], [2.0, 4.0]).is_err());
    }

    #[test]
    fn reciprocal_vectors_are_dual() {
        let l = Lattice::new([3.0, 0.5], [1.0, 2.0]).unwrap();
        let (g1, g2) = l.reciprocal_basis();
        let (b1, b2) = l.basis();
        let tp = 2.0 * std::f64::consts::PI;
        assert!((dot(g1, b1) - tp).abs() < 1e-12 && dot(g1, b2).abs() < 1e-12);
        assert!((dot(g2, b2) - tp).abs() < 1e-12 && dot(g2, b1).abs() < 1e-12);
        // count of k inside a disc ~ area · πk²/(4π²)
        let n = l.reciprocal_vectors_within(40.0).len() as f64;
        let expect = l.area() * 40.0 * 40.0 / (4.0 * std::f64::consts::PI);
        assert!((n - expect).abs() / expect < 0.05);
    }
}
