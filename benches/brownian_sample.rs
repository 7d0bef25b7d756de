//! Criterion bench of the fast Brownian sampler (`brownian::sampling::FastBrownian`) on random
//! periodic monolayers at area fraction 0.4 without flow, lubrication on, tolerance 1e-4,
//! N = 100, 1600 and 6400: setting the sampler up (the pair square roots and the two solves
//! of the uniform translations), the mode-wise roots of the wave-space part (once a
//! configuration, at its first sample), one sample (the Lanczos root of the real-space part,
//! the wave-space root on the mesh, one force-form solve) and one mobility product (one solve,
//! what each RFD response costs).
//! Before timing it prints the deterministic counts: Lanczos steps and GMRES iterations.
//! Run: `cargo bench --bench brownian_sample`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use monolayer_sd::brownian::sampling::FastBrownian;
use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lubrication::LubricationParameters;
use monolayer_sd::seeding::rng::Rng;
use monolayer_sd::seeding::{seed, SeedOptions};
use monolayer_sd::solver::fast::FastSolver;
use monolayer_sd::system::{Domain, HydrodynamicLevel, Suspension};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("brownian_sample");
    g.sample_size(10);
    let _ = monolayer_sd::twobody::resistance_scalars(2.5);
    let params = LubricationParameters::default();
    let solver = FastSolver::new(1e-4).unwrap().with_lubrication(params);
    for n in [100usize, 1600, 6400] {
        let (lat, pos) = seed(&SeedOptions::new(n, 0.4, 1)).unwrap();
        let s = Suspension::new(
            1.0,
            1.0,
            pos,
            vec![],
            vec![],
            Domain::Periodic(lat),
            LinearFlow::quiescent(),
            HydrodynamicLevel::FTS,
        )
        .unwrap();
        let problem = solver.prepare_fast(&s).unwrap();
        let sampler = FastBrownian::new(&problem, &s, Some(&params)).unwrap();
        let mut rng = Rng::seed_from_u64(3);
        let (_, report) = sampler.sample(&mut rng).unwrap();
        let f: Vec<f64> = (0..3 * n).map(|_| rng.normal()).collect();
        let (_, mobility_iterations) = sampler.mobility_times(&f).unwrap();
        eprintln!(
            "N = {n}: Lanczos steps {}, sample GMRES iterations {}, mobility product GMRES iterations {mobility_iterations}",
            report.lanczos_steps, report.krylov_iterations
        );
        g.bench_with_input(BenchmarkId::new("set_up", n), &s, |b, s| {
            b.iter(|| black_box(FastBrownian::new(&problem, s, Some(&params)).unwrap().near_noise().is_some()))
        });
        g.bench_with_input(BenchmarkId::new("wave_roots", n), &n, |b, _| {
            b.iter(|| black_box(monolayer_sd::solver::ResistanceOperators::wave_roots(&problem)))
        });
        g.bench_with_input(BenchmarkId::new("sample", n), &n, |b, _| {
            b.iter(|| black_box(sampler.sample(&mut rng).unwrap()))
        });
        g.bench_with_input(BenchmarkId::new("mobility_product", n), &f, |b, f| {
            b.iter(|| black_box(sampler.mobility_times(f).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
