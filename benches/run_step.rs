//! Criterion bench of one time step of a whole run: the scene `configs/run_shear_10k.toml`
//! (random monolayer, c = 0.4, simple shear in a Lees–Edwards cell, FTS with lubrication, fast
//! solver at tol 1e-4, Dormand–Prince 5(4) with `max_step` 0.025) at N = 10³ and 10⁴, stepping
//! one [`Simulation`] forward the way `monolayer-sd run` does between outputs: the plan (far-field
//! pair store, near-field pair list within a skin, symbolic Schur factorisation, warm starts) is
//! kept from step to step. Each measured iteration is one accepted-or-rejected step of at most
//! 0.0125 strain (several right-hand sides); `monolayer-sd bench --run` splits a run's time by
//! phase and compares plans.
//!
//!     cargo bench --bench run_step

use criterion::{criterion_group, BenchmarkId, Criterion};
use monolayer_sd::dynamics::{Cell, Simulation};
use monolayer_sd::scene::Scene;
use std::path::Path;
use std::time::Duration;

fn bench(c: &mut Criterion) {
    // the two-body table is decoded once a process: not part of a step
    let _ = monolayer_sd::twobody::resistance_scalars(2.5);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/run_shear_10k.toml");
    let text = std::fs::read_to_string(&path).expect("configs/run_shear_10k.toml");
    let mut g = c.benchmark_group("run_step_shear_c04");
    g.sample_size(10).measurement_time(Duration::from_secs(20)).warm_up_time(Duration::from_secs(2));
    for n in [1000usize, 10_000] {
        let scene_text = text.replace("n = 10000", &format!("n = {n}"));
        let sc = Scene::from_toml_str(&scene_text, path.parent().unwrap()).expect("scene");
        let cell = Cell::Reproducing(sc.cell.clone().expect("a reproducing cell"));
        let settings = sc.run.expect("a [run] table");
        let solver = sc.hydrodynamics.build();
        let mut sim = Simulation::new(solver.as_ref(), sc.suspension.clone(), cell, settings.step)
            .expect("simulation")
            .with_contact(sc.contact, monolayer_sd::contact::resolve::LcpMethod::Iterative(1e-4 / 3.0))
            .expect("contact model");
        // one step first: the plan is built, as in a run past its first step
        sim.step(0.0125).expect("first step");
        g.bench_function(BenchmarkId::new("step", n), |b| b.iter(|| sim.step(0.0125).expect("step")));
    }
    g.finish();
}

criterion_group!(benches, bench);

/// `criterion_main!`'s body, on a worker of rayon's pool as `monolayer-sd run` steps (a parallel
/// loop started from outside the pool waits on a futex: docs/architecture.md, threads).
fn main() {
    rayon::scope(|_| {
        benches();
        Criterion::default().configure_from_args().final_summary();
    });
}
