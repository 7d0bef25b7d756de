//! Criterion bench of one full accelerated FTS resistance solve with lubrication
//! (`solver::fast::FastSolver`: far-field and near-field set-up, Schur factorisation and GMRES)
//! on random monolayers at area fraction 0.4 in simple shear, tolerance 1e-4, N = 10³ and 10⁴.
//! Run: `cargo bench --bench full_solve` (the table of `monolayer-sd bench` splits the time).
//!
//! Group `gmres_vector_work`: GMRES's own vector work (orthogonalisation, updates, norms) at the
//! sizes of a 10⁴-, a 10⁵- and a 10⁶-sphere FTS solve (`6N` unknowns, 13, 14 and 18 iterations as measured
//! there), with an operator that costs one pass over the vector (a diagonal), classical
//! Gram–Schmidt twice against modified Gram–Schmidt.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lubrication::LubricationParameters;
use monolayer_sd::seeding::{seed, SeedOptions};
use monolayer_sd::solver::fast::FastSolver;
use monolayer_sd::solver::krylov::{gmres_with, FnOperator, IdentityPreconditioner, KrylovOptions, Orthogonalisation};
use monolayer_sd::solver::HydrodynamicSolver;
use monolayer_sd::system::Domain;
use monolayer_sd::system::{HydrodynamicLevel, Suspension};
use rayon::prelude::*;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("full_solve");
    g.sample_size(10);
    // the two-body table is built once a process: not part of a solve
    let _ = monolayer_sd::twobody::resistance_scalars(2.5);
    for n in [1000usize, 10000] {
        let (lat, pos) = seed(&SeedOptions::new(n, 0.4, 1)).unwrap();
        let flow = LinearFlow::new([[0.0, 1.0], [0.0, 0.0]]).unwrap();
        let s = Suspension::new(1.0, 1.0, pos, vec![], vec![], Domain::Periodic(lat), flow, HydrodynamicLevel::FTS)
            .unwrap();
        let solver = FastSolver::new(1e-4).unwrap().with_lubrication(LubricationParameters::default());
        g.bench_with_input(BenchmarkId::new("fast_tol1e-4", n), &s, |b, s| {
            b.iter(|| black_box(solver.solve(s).unwrap()))
        });
    }
    g.finish();
}

fn gmres_vector_work(c: &mut Criterion) {
    let mut g = c.benchmark_group("gmres_vector_work");
    g.sample_size(10);
    for (spheres, iterations) in [(10_000usize, 13usize), (100_000, 14), (1_000_000, 18)] {
        let n = 6 * spheres;
        let diag: Vec<f64> = (0..n).map(|i| 1.0 + 0.5 * (i as f64).sin()).collect();
        let op = FnOperator::new(n, |x: &[f64], y: &mut [f64]| {
            y.par_chunks_mut(8192).zip(x.par_chunks(8192)).zip(diag.par_chunks(8192)).for_each(|((y, x), d)| {
                y.iter_mut().zip(x).zip(d).for_each(|((y, x), d)| *y = d * x);
            })
        });
        let b: Vec<f64> = (0..n).map(|i| ((i * 7919) % 1013) as f64 / 1013.0 - 0.5).collect();
        // tol 0: exactly `iterations` iterations in one cycle
        let opts = KrylovOptions { tol: 0.0, max_iterations: iterations, restart: 50 };
        for (name, orth) in [("cgs2", Orthogonalisation::ClassicalTwice), ("mgs", Orthogonalisation::Modified)] {
            g.bench_function(BenchmarkId::new(name, format!("{spheres}_spheres_{iterations}_iterations")), |bch| {
                bch.iter(|| {
                    let mut x = vec![0.0; n];
                    let rep = gmres_with(&op, &IdentityPreconditioner::new(n), &b, &mut x, &opts, orth).unwrap();
                    black_box((x, rep))
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench, gmres_vector_work);
criterion_main!(benches);
