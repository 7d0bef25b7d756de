//! The equilibrium test of the Brownian drift: hard-contact Brownian disks without flow reach
//! the hard-disk pair distribution whatever the hydrodynamics, and its contact value
//! `g(σ⁺) = (1 − 7η/16)/(1 − η)²` (Henderson 1975) is the first thing a wrong or missing drift
//! `kT ∇·M_B` changes: with lubrication the relative mobility of a pair vanishes at contact,
//! and without its divergence the pairs would pile up there.
//!
//! Disks of radius `a` with hard contact at roughness `δ` have the effective diameter
//! `σ = 2a + δ` and area fraction `η = c (1 + δ/2a)²`. Runs: fast SD with lubrication, a
//! reproducing (fixed, square) cell, `[brownian] kt = 1`, so the time unit is the Brownian time
//! `τ_B = a²/D0 = 6πμa³/kT`; a random sequential start, relaxed before the counts. The
//! contact value is the quadratic through the bins of 0.02 a from `σ` to `σ + 0.2a`, at `σ`;
//! errors are the scatter of the blocks' values. The runs take minutes and are ignored:
//! `cargo test --release --test brownian_equilibrium -- --ignored --nocapture`.

mod common;

use monolayer_sd::dynamics::{Cell, Simulation};
use monolayer_sd::scene::Scene;

/// The roughness height `δ/a`.
const DELTA: f64 = 0.01;

/// Henderson's (1975) contact value of the hard-disk pair distribution at area fraction `eta`.
fn henderson(eta: f64) -> f64 {
    (1.0 - 7.0 * eta / 16.0) / ((1.0 - eta) * (1.0 - eta))
}

/// A quiescent scene of `n` Brownian hard-contact spheres (radius 1) at area fraction `c`
/// (seed `s`), steps of `step` Brownian times to `time` Brownian times.
fn scene(n: usize, c: f64, s: u64, step: f64, time: f64) -> String {
    common::random_cell_scene(n, c, s)
        + &format!(
            r#"
[contact]
model = "hard"
roughness = {DELTA}
[hydrodynamics]
lubrication = true
method = "fast"
tolerance = 1e-4
[run]
strain = {time}
output_every = {time}
max_step = {step}
scheme = "euler"
[brownian]
kt = 1.0
seed = {s}
"#
        )
}

/// What a run counted: the pair distribution in `bins` bins of width `width` (radii) from
/// `σ = 2a + δ`, one row per block of `block` Brownian times, and the run's counters.
struct Counts {
    blocks: Vec<Vec<f64>>,
    steps: u64,
    rejected: u64,
    /// Steps whose contact problem had a pair under force.
    pressed: u64,
    /// Smallest gap at the end of any step (radii).
    smallest: f64,
}

/// Runs the scene of `n` spheres at `c` (seed `s`, steps `step` τ_B) for `warmup` Brownian
/// times, then `blocks` blocks of `block` Brownian times, counting after every step the pairs
/// (minimum image) in the bins.
#[allow(clippy::too_many_arguments)]
fn run(n: usize, c: f64, s: u64, step: f64, warmup: f64, blocks: usize, block: f64, bins: usize, width: f64) -> Counts {
    let total = warmup + blocks as f64 * block;
    let sc = Scene::from_toml_str(&scene(n, c, s, step, total), std::path::Path::new(".")).unwrap();
    let solver = sc.hydrodynamics.build();
    let lcp = monolayer_sd::contact::resolve::LcpMethod::for_hydrodynamics(&sc.hydrodynamics);
    let mut sim =
        Simulation::new(solver.as_ref(), sc.suspension, Cell::Reproducing(sc.cell.unwrap()), sc.run.unwrap().step)
            .unwrap()
            .with_contact(sc.contact, lcp)
            .unwrap()
            .with_brownian(sc.brownian.unwrap(), sc.hydrodynamics.lubrication)
            .unwrap();
    let tau = 1.0 / sim.rate();
    let sigma = 2.0 + DELTA;
    let edges: Vec<f64> = (0..=bins).map(|k| sigma + k as f64 * width).collect();
    let mut out = Counts { blocks: vec![], steps: 0, rejected: 0, pressed: 0, smallest: f64::INFINITY };
    let mut advance = |sim: &mut Simulation<'_>, until: f64, counts: Option<&mut Vec<f64>>| {
        let mut hist = vec![0u64; bins];
        let mut samples = 0u64;
        let mut area = 0.0;
        while sim.state.time < until * (1.0 - 1e-12) {
            let r = sim.step(until - sim.state.time).unwrap();
            out.pressed += (r.contacts.active() > 0) as u64;
            let l = sim.lattice_now().unwrap();
            let x = &sim.state.positions;
            for i in 0..x.len() {
                for j in 0..i {
                    let d = l.minimum_image([x[i][0] - x[j][0], x[i][1] - x[j][1]]);
                    let r = d[0].hypot(d[1]);
                    out.smallest = out.smallest.min(r - 2.0);
                    if r >= sigma && r < edges[bins] {
                        hist[((r - sigma) / width) as usize] += 1;
                    }
                }
            }
            samples += 1;
            area = l.area();
        }
        if let Some(g) = counts {
            let pairs = (n * (n - 1) / 2) as f64;
            *g = (0..bins)
                .map(|k| {
                    let shell = std::f64::consts::PI * (edges[k + 1] * edges[k + 1] - edges[k] * edges[k]);
                    hist[k] as f64 / (samples as f64 * pairs * shell / area)
                })
                .collect();
        }
    };
    advance(&mut sim, warmup * tau, None);
    for b in 0..blocks {
        let mut g = vec![];
        advance(&mut sim, (warmup + (b + 1) as f64 * block) * tau, Some(&mut g));
        eprintln!("N = {n}, Δt = {step:e} τ_B: block {b}, g(σ⁺) = {:.4}", contact_value(&g, width));
        out.blocks.push(g);
    }
    out.steps = sim.state.steps;
    out.rejected = sim.state.rejected;
    out
}

/// The contact value of bin averages `g` (bins of `width` from `σ`): the least-squares
/// quadratic in `r − σ` through the bin centres, at `r = σ` (a quadratic's bin average is its
/// value at the centre plus `g″w²/24`, below 1e-4 here).
fn contact_value(g: &[f64], width: f64) -> f64 {
    let mut a = [[0.0; 3]; 3];
    let mut b = [0.0; 3];
    for (k, gk) in g.iter().enumerate() {
        let x = (k as f64 + 0.5) * width;
        let p = [1.0, x, x * x];
        for i in 0..3 {
            b[i] += p[i] * gk;
            for j in 0..3 {
                a[i][j] += p[i] * p[j];
            }
        }
    }
    // Gaussian elimination (3 × 3, positive definite)
    for i in 0..3 {
        for r in i + 1..3 {
            let f = a[r][i] / a[i][i];
            for c in i..3 {
                a[r][c] -= f * a[i][c];
            }
            b[r] -= f * b[i];
        }
    }
    let mut x = [0.0; 3];
    for i in (0..3).rev() {
        x[i] = (b[i] - (i + 1..3).map(|j| a[i][j] * x[j]).sum::<f64>()) / a[i][i];
    }
    x[0]
}

/// The same bins of hard disks of diameter `σ = 2a + δ` by Metropolis Monte Carlo in the cell
/// of the scene of `n` spheres at `c` (seed `s`), started from its random start: single-disk
/// moves uniform in `[−0.3a, 0.3a]²` rejected on overlap, `warmup` sweeps, then `blocks` blocks
/// of `sweeps` sweeps, counted after every sweep (`n` moves). Independent of the dynamics:
/// the equilibrium it samples is the one the Brownian run must reach, at the same `N`.
#[allow(clippy::too_many_arguments)]
fn monte_carlo(
    n: usize,
    c: f64,
    s: u64,
    warmup: usize,
    blocks: usize,
    sweeps: usize,
    bins: usize,
    width: f64,
) -> Vec<Vec<f64>> {
    let sc = Scene::from_toml_str(&scene(n, c, s, 1e-3, 1.0), std::path::Path::new(".")).unwrap();
    let l = match sc.suspension.domain() {
        monolayer_sd::system::Domain::Periodic(l) => *l,
        monolayer_sd::system::Domain::Unbounded => unreachable!("a reproducing cell"),
    };
    let mut x = sc.suspension.positions().to_vec();
    let mut rng = monolayer_sd::seeding::rng::Rng::seed_from_u64(1000 + s);
    let sigma = 2.0 + DELTA;
    let distance = |a: [f64; 2], b: [f64; 2]| {
        let d = l.minimum_image([a[0] - b[0], a[1] - b[1]]);
        d[0].hypot(d[1])
    };
    let pairs = (n * (n - 1) / 2) as f64;
    let mut out = vec![];
    for b in 0..warmup.div_ceil(sweeps) + blocks {
        let mut hist = vec![0u64; bins];
        for _ in 0..sweeps {
            for _ in 0..n {
                let i = ((rng.uniform() * n as f64) as usize).min(n - 1);
                let y = [x[i][0] + 0.6 * (rng.uniform() - 0.5), x[i][1] + 0.6 * (rng.uniform() - 0.5)];
                if (0..n).all(|j| j == i || distance(y, x[j]) >= sigma) {
                    x[i] = y;
                }
            }
            for i in 0..n {
                for j in 0..i {
                    let r = distance(x[i], x[j]);
                    if r < sigma + bins as f64 * width {
                        hist[((r - sigma) / width) as usize] += 1;
                    }
                }
            }
        }
        if b >= warmup.div_ceil(sweeps) {
            out.push(
                (0..bins)
                    .map(|k| {
                        let (r0, r1) = (sigma + k as f64 * width, sigma + (k + 1) as f64 * width);
                        let shell = std::f64::consts::PI * (r1 * r1 - r0 * r0);
                        hist[k] as f64 / (sweeps as f64 * pairs * shell / l.area())
                    })
                    .collect(),
            );
        }
    }
    out
}

/// Mean and standard error of `v`.
fn mean_error(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

/// Reports a run: per-bin means, the contact value of the bin means and its block error.
fn report(label: &str, c: &Counts, width: f64, eta: f64) -> (f64, f64) {
    let bins = c.blocks[0].len();
    let means: Vec<f64> = (0..bins).map(|k| mean_error(&c.blocks.iter().map(|g| g[k]).collect::<Vec<_>>()).0).collect();
    let per_block: Vec<f64> = c.blocks.iter().map(|g| contact_value(g, width)).collect();
    let (g0, err) = mean_error(&per_block);
    println!(
        "{label}: g(σ⁺) = {g0:.4} ± {err:.4} ({} blocks; Henderson {:.4} at η = {eta:.5}); bins {:?}; {} steps, \
         {} rejected, {} with forces, smallest gap {:.6e} a",
        c.blocks.len(),
        henderson(eta),
        means.iter().map(|v| (v * 1000.0).round() / 1000.0).collect::<Vec<_>>(),
        c.steps,
        c.rejected,
        c.pressed,
        c.smallest
    );
    (g0, err)
}

#[test]
#[ignore = "about 2 CPU-minutes: the reference the Brownian run is measured against"]
fn monte_carlo_hard_disks_have_the_henderson_contact_value() {
    // measured: N = 100, 1.7843 ± 0.0121; N = 16 (the finite-size effect), 1.8111 ± 0.0113
    let width = 0.02;
    let eta = 0.3 * (1.0 + DELTA / 2.0) * (1.0 + DELTA / 2.0);
    for (n, sweeps) in [(16, 20000), (100, 2000)] {
        let blocks = monte_carlo(n, 0.3, 1, 5 * sweeps, 20, sweeps, 10, width);
        let c = Counts { blocks, steps: 0, rejected: 0, pressed: 0, smallest: 0.0 };
        let (g0, err) = report(&format!("Monte Carlo, N = {n}"), &c, width, eta);
        if n == 100 {
            assert!((g0 - henderson(eta)).abs() < 3.0 * err, "g(σ⁺) = {g0} ± {err}");
        }
    }
}

/// The N = 50 equilibrium run at c = 0.3 with steps of `step` Brownian times: 1 τ_B to relax,
/// 12 blocks of 1 τ_B; asserts no gap below δ, no rejected step and the contact value within
/// three block errors of Henderson's.
fn equilibrium_at_step(step: f64) {
    let (n, c, width) = (50, 0.3, 0.02);
    let eta = c * (1.0 + DELTA / 2.0) * (1.0 + DELTA / 2.0);
    let counts = run(n, c, 2, step, 1.0, 12, 1.0, 10, width);
    let (g0, err) = report(&format!("N = 50, Δt = {step:e} τ_B"), &counts, width, eta);
    assert!(counts.smallest >= DELTA * (1.0 - 1e-6), "a gap below δ: {:e}", counts.smallest);
    // a step ending below the floor is redrawn at half the step: rare (measured 0 and 1 in
    // 13 000 steps at Δt = 1e-3 τ_B for two noise streams)
    assert!(counts.rejected * 2000 <= counts.steps, "{} of {} steps rejected", counts.rejected, counts.steps);
    assert!((g0 - henderson(eta)).abs() < 3.0 * err, "g(σ⁺) = {g0} ± {err}");
}

#[test]
#[ignore = "about 6 CPU-minutes (13021 steps of 27 ms): the contact value to 5 %"]
fn quiescent_brownian_hard_disks_reach_the_hard_disk_contact_value() {
    // N = 50 at c = 0.3 (η = 0.30301), steps of 1e-3 τ_B, 1 τ_B to relax, 12 blocks of 1 τ_B;
    // measured 1.8821 ± 0.1053 against Henderson's 1.7856 (Monte Carlo, N = 100: 1.7843 ± 0.0121)
    equilibrium_at_step(1e-3);
}

#[test]
#[ignore = "about 15 CPU-minutes (26 000 steps): the step convergence of the contact value, half the step"]
fn contact_value_at_half_the_step() {
    // measured 1.9029 ± 0.1093 (bins 1.97, 1.69, 1.67, 1.67, 1.68, 1.65, 1.66, 1.63, 1.61, 1.62;
    // blocks 1.56 … 2.65), 26011 steps, none rejected
    equilibrium_at_step(5e-4);
}

#[test]
#[ignore = "about 30 CPU-minutes (52 000 steps): the step convergence of the contact value, a quarter of the step"]
fn contact_value_at_a_quarter_of_the_step() {
    // measured over its first 7 blocks: 1.868 ± 0.167 (blocks 1.47 … 2.81), 32 ms a step
    equilibrium_at_step(2.5e-4);
}
