//! Positive definiteness of the grand resistance R = M∞⁻¹ + R_nf (theory.md §5) for dense
//! monolayers: jittered hexagonal clusters in free space and periodic cells, down to gaps of
//! 1e-6 radii.

mod common;

use common::*;
use faer::linalg::solvers::DenseSolveCore;
use faer::Mat;
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lubrication::{near_pairs, LubricationParameters, DEFAULT_CUTOFF, DEFAULT_MIN_GAP};
use monolayer_sd::sector::DOF;
use monolayer_sd::solver::dense::{dense_solver_with_lubrication, near_field_provider};
use monolayer_sd::system::Domain;
use monolayer_sd::system::Suspension;

// ---------------------------------------------------------------------------------------------
// Positive definiteness of R = M∞⁻¹ + R_nf for dense monolayers
// ---------------------------------------------------------------------------------------------

fn min_gap_of(pos: &[[f64; 2]], domain: &Domain) -> f64 {
    near_pairs(pos, domain, 4.0).iter().map(|p| p.distance() - 2.0).fold(f64::INFINITY, f64::min)
}

fn resistance_of(s: &Suspension) -> Mat<f64> {
    let solver = dense_solver_with_lubrication(DEFAULT_CUTOFF, DEFAULT_MIN_GAP).unwrap();
    let m = solver.far_field_matrix(s);
    let r = m.partial_piv_lu().inverse() + near_field_provider(LubricationParameters::default())(s).unwrap();
    // symmetrise (round-off of the inverse)
    Mat::from_fn(r.nrows(), r.ncols(), |i, j| 0.5 * (r[(i, j)] + r[(j, i)]))
}

#[test]
fn grand_resistance_is_positive_definite_for_dense_free_space_clusters() {
    for (phi, seed) in [(0.5, 1u64), (0.6, 2), (0.7, 3)] {
        let (pos, _) = jittered_hex(8, 8, phi, 0.08, 6, 1e-6, false, seed);
        let gap = min_gap_of(&pos, &Domain::Unbounded);
        let s = suspension(pos, Domain::Unbounded, LinearFlow::quiescent(), 1.0, 1.0);
        let ev = eigenvalues(&scaled(&resistance_of(&s)));
        let (lo, hi) = (ev[0], ev[ev.len() - 1]);
        println!(
            "free-space cluster N = 64, local φ = {phi}, min gap {gap:.1e}: scaled eigenvalues [{lo:.3e}, {hi:.3e}], condition number {:.3e}",
            hi / lo
        );
        // measured 0.101–0.107
        assert!(lo > 0.05, "R not positive definite enough: λ_min = {lo:e}");
    }
}

/// Orthonormal basis of the zero-net-force subspace (both in-plane force components summing to
/// zero over the particles), 6N × (6N − 2): Helmert vectors for the F_x and F_y slots.
fn zero_net_force_basis(n: usize) -> Mat<f64> {
    let dim = DOF * n;
    let mut z = Mat::<f64>::zeros(dim, dim - 2);
    let mut c = 0;
    for q in 0..DOF {
        if q < 2 {
            for k in 1..n {
                let norm = ((k * (k + 1)) as f64).sqrt();
                for p in 0..k {
                    z[(DOF * p + q, c)] = 1.0 / norm;
                }
                z[(DOF * k + q, c)] = -(k as f64) / norm;
                c += 1;
            }
        } else {
            for p in 0..n {
                z[(DOF * p + q, c)] = 1.0;
                c += 1;
            }
        }
    }
    assert_eq!(c, dim - 2);
    z
}

#[test]
fn grand_resistance_is_positive_definite_for_dense_periodic_monolayers() {
    for (phi, seed) in [(0.5, 11u64), (0.7, 12)] {
        let (pos, lattice) = jittered_hex(8, 8, phi, 0.08, 6, 1e-6, true, seed);
        let domain = Domain::Periodic(lattice);
        let gap = min_gap_of(&pos, &domain);
        let s = suspension(pos, domain, LinearFlow::quiescent(), 1.0, 1.0);
        let phi_cell = s.area_fraction().unwrap();
        let r = scaled(&resistance_of(&s));
        let ev = eigenvalues(&r);
        let negatives = ev.iter().filter(|&&v| v <= 0.0).count();
        let z = zero_net_force_basis(s.len());
        let rz = z.transpose() * &r * &z;
        let rz = Mat::from_fn(rz.nrows(), rz.ncols(), |i, j| 0.5 * (rz[(i, j)] + rz[(j, i)]));
        let evz = eigenvalues(&rz);
        let (lo, hi) = (evz[0], evz[evz.len() - 1]);
        println!(
            "periodic N = 64, φ = {phi_cell:.3}, min gap {gap:.1e}: full R scaled eigenvalues [{:.3e}, {:.3e}] ({negatives} ≤ 0); \
             on zero net force [{lo:.3e}, {hi:.3e}], condition number {:.3e}",
            ev[0],
            ev[ev.len() - 1],
            hi / lo
        );
        // exactly the two net-force modes are non-positive (the k = 0 convention of the Ewald M∞)
        assert_eq!(negatives, 2, "non-positive eigenvalues of the full R: {:?}", &ev[..4]);
        assert!(ev[2] > 0.0);
        // measured 0.213–0.229
        assert!(lo > 0.1, "R not positive definite on zero net force: λ_min = {lo:e}");
    }
}

#[test]
fn grand_resistance_positive_definite_n100_many_seeds() {
    for seed in 0..5u64 {
        let (pos, _) = jittered_hex(10, 10, 0.7, 0.1, 10, 1e-6, false, 50 + seed);
        let s = suspension(pos, Domain::Unbounded, LinearFlow::quiescent(), 1.0, 1.0);
        let ev = eigenvalues(&scaled(&resistance_of(&s)));
        println!(
            "N = 100, φ = 0.7, seed {seed}: λ ∈ [{:.3e}, {:.3e}], cond {:.3e}",
            ev[0],
            ev[ev.len() - 1],
            ev[ev.len() - 1] / ev[0]
        );
        // measured 0.083–0.084 over the five seeds
        assert!(ev[0] > 0.04, "λ_min = {:e}", ev[0]);
    }
}
