//! Phase times of the dense periodic reference with lubrication on random monolayers in shear
//! (c = 0.4, the `monolayer-sd bench` scenes): Ewald set-up (with the real-space table), the
//! wave- and real-space sums of `M∞`, the mirror of its triangle, the near field, forming and
//! factorising the mixed resistance system (one LU of `6N × 6N`) and one solve.
//!
//!     cargo run --release --example dense_phases -- 500 1000 2000

use monolayer_sd::flow::LinearFlow;
use monolayer_sd::lubrication::LubricationParameters;
use monolayer_sd::seeding::{seed, SeedOptions};
use monolayer_sd::solver::dense::dense_solver_with;
use monolayer_sd::system::{Domain, HydrodynamicLevel, Suspension};
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let sizes: Vec<usize> = std::env::args().skip(1).map(|a| a.parse()).collect::<Result<_, _>>()?;
    println!("| N | Ewald set-up (s) | wave space (s) | real space (s) | mirror (s) | near field (s) | mixed system + LU (s) | solve (s) | total (s) |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for n in sizes {
        let (lat, pos) = seed(&SeedOptions::new(n, 0.4, 1))?;
        let s = Suspension::new(
            1.0,
            1.0,
            pos,
            vec![],
            vec![],
            Domain::Periodic(lat),
            LinearFlow::new([[0.0, 1.0], [0.0, 0.0]])?,
            HydrodynamicLevel::FTS,
        )?;
        let solver = dense_solver_with(LubricationParameters::default());
        let t0 = Instant::now();
        let (p, t) = solver.prepare_timed(&s)?;
        let t1 = Instant::now();
        let _ = p.solve(&vec![[0.0; 2]; n], &vec![0.0; n], true)?;
        let solve = t1.elapsed().as_secs_f64();
        println!(
            "| {n} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
            t.ewald_setup,
            t.wave_space,
            t.real_space,
            t.mirror,
            t.near_field,
            t.factorisation,
            solve,
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
