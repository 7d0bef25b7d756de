//! Does the numbering of the particles matter to the fast solver? Solve phases of one random
//! monolayer (the `monolayer-sd bench` scenes: c = 0.4, shear, tol 1e-4, lubrication cut-off 4a)
//! numbered three ways, alternated: as seeded (RSA returns its disks cell by cell, row-major),
//! shuffled (a random permutation: no locality at all) and along a Hilbert curve
//! ([`ParticleOrder::hilbert`]); with `STRAIN` (an integer, so that the sheared cell is the same
//! lattice) also "sheared": the numbering a seeded run in simple shear has reached at that strain
//! by the affine motion alone (the seeding's row-major cell order of the fractional coordinates in
//! the Lees–Edwards basis `[(L, 0), (γL, L)]`). Also prints how far the answers differ.
//!
//!     cargo run --release --example ordering_experiment -- N [REPEATS] [STRAIN] [ONLY_ORDER]

use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lattice::Lattice;
use monolayer_sd::lubrication::LubricationParameters;
use monolayer_sd::seeding::{seed, SeedOptions};
use monolayer_sd::solver::fast::FastSolver;
use monolayer_sd::solver::ordering::ParticleOrder;
use monolayer_sd::solver::Solution;
use monolayer_sd::system::{Domain, HydrodynamicLevel, Suspension};
use std::time::Instant;

/// A random permutation of `0..n` (Fisher–Yates on a fixed linear congruential sequence).
fn shuffled(n: usize) -> ParticleOrder {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut p: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        p.swap(i, ((state >> 33) % (i as u64 + 1)) as usize);
    }
    ParticleOrder::from_caller_indices(p)
}

/// Mean distance between particles consecutive in the numbering (radii).
fn mean_step(pos: &[[f64; 2]], lattice: &Lattice) -> f64 {
    let d: f64 = pos
        .windows(2)
        .map(|w| {
            let d = lattice.minimum_image([w[1][0] - w[0][0], w[1][1] - w[0][1]]);
            (d[0] * d[0] + d[1] * d[1]).sqrt()
        })
        .sum();
    d / (pos.len() - 1) as f64
}

/// The seeding's row-major order of cells of side ≈ 2 a in the fractional coordinates of the
/// square cell `lat` sheared by `strain` (`b₂ → b₂ + γ L e_x`).
fn sheared_order(pos: &[[f64; 2]], lat: &Lattice, strain: f64) -> ParticleOrder {
    let (b1, b2) = lat.basis();
    let skew = Lattice::new(b1, [b2[0] + strain * b1[0], b2[1]]).expect("a sheared square cell");
    let cells = (b1[0] / 2.0).floor().max(1.0);
    let mut keyed: Vec<(i64, i64, usize)> = pos
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let s = skew.fractional(p);
            let w = |v: f64| ((v - v.floor()) * cells) as i64;
            (w(s[0]), w(s[1]), i)
        })
        .collect();
    keyed.sort_unstable();
    ParticleOrder::from_caller_indices(keyed.into_iter().map(|k| k.2).collect())
}

/// Median of `|i − j|` over the pairs closer than 4 a among the first 500 particles' partners
/// (a cell list would be faster; 500 × N distances are enough here).
fn median_index_gap(pos: &[[f64; 2]], lattice: &Lattice) -> usize {
    let n = pos.len();
    let mut gaps = Vec::new();
    for i in (0..n).step_by((n / 500).max(1)) {
        for (j, q) in pos.iter().enumerate() {
            let d = lattice.minimum_image([q[0] - pos[i][0], q[1] - pos[i][1]]);
            if j != i && d[0] * d[0] + d[1] * d[1] < 16.0 {
                gaps.push(i.abs_diff(j));
            }
        }
    }
    gaps.sort_unstable();
    gaps.get(gaps.len() / 2).copied().unwrap_or(0)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).map(|a| a.parse()).transpose()?.unwrap_or(10_000);
    let reps: usize = args.get(2).map(|a| a.parse()).transpose()?.unwrap_or(3);
    let strain: Option<f64> = args.get(3).map(|a| a.parse()).transpose()?;
    let only = args.get(4).cloned();
    let (lat, pos) = seed(&SeedOptions::new(n, 0.4, 1))?;
    // each order as "solver index → seeded index"
    let mut orders = vec![
        ("seeded", ParticleOrder::identity(n)),
        ("shuffled", shuffled(n)),
        ("hilbert", ParticleOrder::hilbert(&pos, &lat)),
    ];
    if let Some(g) = strain {
        orders.push(("sheared", sheared_order(&pos, &lat, g)));
    }
    let flow = LinearFlow::new([[0.0, 1.0], [0.0, 0.0]])?;
    let scenes = orders
        .iter()
        .map(|(_, o)| {
            let p = o.to_solver(&pos, 1);
            Suspension::new(1.0, 1.0, p, vec![], vec![], Domain::Periodic(lat), flow, HydrodynamicLevel::FTS)
        })
        .collect::<Result<Vec<_>, _>>()?;
    // the locality statistics only when all orders run (they cost as much as a solve at N = 10⁵)
    for ((name, _), s) in orders.iter().zip(&scenes).filter(|_| only.is_none()) {
        println!(
            "{name}: mean distance between consecutive particles {:.2} a, median index distance of pairs within 4 a {}",
            mean_step(s.positions(), &lat),
            median_index_gap(s.positions(), &lat)
        );
    }
    let solver = FastSolver::new(1e-4)?.with_lubrication(LubricationParameters::default());
    println!("\n| order | solve (s) | far-field set-up | near-field set-up | factorisation | GMRES | far | near | iterations | one apply (ms) | its FFTs (ms) |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let mut first: Vec<Option<Solution>> = vec![None; orders.len()];
    for _ in 0..reps {
        for (k, ((name, _), s)) in orders.iter().zip(&scenes).enumerate() {
            if only.as_deref().is_some_and(|o| o != *name) {
                continue;
            }
            let t0 = Instant::now();
            let (sol, rep) = solver.solve_with_report(s)?;
            let t = t0.elapsed().as_secs_f64();
            println!(
                "| {name} | {t:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {:.2} | {:.2} |",
                rep.far_field_setup,
                rep.near_field_setup,
                rep.factorisation_seconds,
                rep.iteration_seconds,
                rep.iteration_far_field_seconds,
                rep.iteration_near_field_seconds,
                rep.krylov.iterations,
                1e3 * rep.apply_seconds,
                1e3 * rep.apply_fft_seconds
            );
            first[k].get_or_insert(sol);
        }
    }
    // the answers in the seeded numbering, against the seeded order's
    if let Some(reference) = &first[0] {
        for (k, (name, o)) in orders.iter().enumerate().skip(1) {
            let Some(sol) = &first[k] else { continue };
            let (mut d, mut m) = (0.0f64, 0.0f64);
            for j in 0..n {
                let i = o.caller_index(j);
                for c in 0..2 {
                    d += (sol.velocities[j][c] - reference.velocities[i][c]).powi(2);
                    m += reference.velocities[i][c].powi(2);
                }
                let (x, y) = (sol.stresslets[j], reference.stresslets[i]);
                d += (x.xx - y.xx).powi(2) + (x.xy - y.xy).powi(2) + (x.yy - y.yy).powi(2);
                m += y.xx.powi(2) + y.xy.powi(2) + y.yy.powi(2);
            }
            println!("{name} against seeded: relative 2-norm difference of (U, S) {:.2e}", (d / m).sqrt());
        }
    }
    Ok(())
}
