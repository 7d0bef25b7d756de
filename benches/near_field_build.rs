//! Criterion bench of the near-field build of one fast solve, in its three steps: the pair
//! search (`lubrication::near_pairs`, cut-off 4a), the sparse matrix `R2B − R2B∞` from the pairs
//! (`LubricationMatrix::from_pairs`: Jeffrey & Onishi two-body functions from the embedded table,
//! one block per pair image), and the force-form plan (`ForceFormPlan::with_cache`: the masks of
//! `R_rr` and the sparse Cholesky factorisation of `S = D_r⁻¹ + R_rr`), on random monolayers
//! (`seeding::seed`, seed 1) at area fraction 0.4, reduced units, N = 10³ and 10⁴.
//!
//! Run: `cargo bench --bench near_field_build`. The phase table with memory and the factor's
//! layouts, at 10⁴ and 10⁵, is `cargo bench --bench near_field`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use monolayer_sd::lubrication::{near_pairs, LubricationMatrix, LubricationParameters};
use monolayer_sd::seeding::{seed, SeedOptions};
use monolayer_sd::solver::force_form::{ForceFormOptions, ForceFormPlan, NearFieldBlocks};
use monolayer_sd::solver::schur::SchurCache;
use monolayer_sd::system::Domain;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("near_field_build_c04");
    g.sample_size(10);
    // the two-body table is decoded once a process: not part of a build
    let _ = monolayer_sd::twobody::resistance_scalars(2.5);
    let params = LubricationParameters::default();
    for n in [1000usize, 10000] {
        let (lattice, pos) = seed(&SeedOptions::new(n, 0.4, 1)).expect("seeding");
        let domain = Domain::Periodic(lattice);
        g.bench_function(BenchmarkId::new("pair_search", n), |b| {
            b.iter(|| near_pairs(black_box(&pos), &domain, params.cutoff()))
        });
        let pairs = near_pairs(&pos, &domain, params.cutoff());
        g.bench_function(BenchmarkId::new("matrix_from_pairs", n), |b| {
            b.iter(|| LubricationMatrix::from_pairs(n, black_box(&pairs), &params).expect("no overlaps"))
        });
        let m = LubricationMatrix::from_pairs(n, &pairs, &params).expect("no overlaps");
        let options = ForceFormOptions::default();
        g.bench_function(BenchmarkId::new("force_form_plan", n), |b| {
            b.iter(|| {
                ForceFormPlan::with_cache(
                    n,
                    6,
                    Some(&m as &dyn NearFieldBlocks),
                    &options,
                    Some(&mut SchurCache::with_margin(1.0)),
                )
                .expect("plan")
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
