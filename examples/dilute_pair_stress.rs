//! The O(c²) stress of a dilute monolayer in simple shear from pair theory
//! (`rheology::dilute`): smooth spheres and frictionless hard contact at δ = 1e-2 and 1e-3.
//!
//!     cargo run --release --example dilute_pair_stress [PNG]
//!
//! prints the table of docs/rheology.md "Dilute pairs" and, with a path, draws the pair
//! distribution of δ = 1e-2 there (docs/img/dilute_pair_distribution.png).

use monolayer_sd::output::microstructure::polar_map_of;
use monolayer_sd::rheology::dilute::{dilute_shear_stress, DilutePairDistribution, DiluteShearSettings};
use monolayer_sd::structure::PairBins;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("| roughness δ | k_η | contact part of k_η | k_in (N1) | contact part of k_in | k_out | contacts per particle k_z | exit offset y_c | contact flux Q | critical gap | tail |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for roughness in [None, Some(1e-2), Some(3.4e-3), Some(1e-3), Some(1e-4)] {
        let t0 = std::time::Instant::now();
        let r = dilute_shear_stress(&DiluteShearSettings { roughness, ..Default::default() })?;
        let opt = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.5}"));
        println!(
            "| {} | {:.4} | {:+.4} | {:+.4} | {:+.4} | {:+.4} | {:.4} | {} | {} | {:.3e} | {:.1e} |",
            roughness.map_or("smooth".to_string(), |d| format!("{d:e}")),
            r.viscosity_coefficient,
            r.contact_viscosity_coefficient,
            r.n_in_coefficient,
            r.contact_n_in_coefficient,
            r.n_out_coefficient,
            r.contact_number_coefficient,
            opt(r.exit_offset),
            opt(r.contact_flux),
            r.critical_gap,
            r.tail_fraction,
        );
        eprintln!("{:.2} s", t0.elapsed().as_secs_f64());
    }
    if let Some(path) = std::env::args().nth(1) {
        let g = DilutePairDistribution::new(Some(1e-2), 1e4)?;
        let bins = PairBins::new(2.0, 8.0, 120, 180)?;
        polar_map_of(
            std::path::Path::new(&path),
            "dilute pair theory, shear, hard contact δ = 0.01 a",
            &bins,
            |ir, it| {
                let (r, t) = (bins.r_centre(ir), bins.theta_centre(it));
                g.g([r * t.cos(), r * t.sin()])
            },
        )?;
        eprintln!("wrote {path}");
    }
    Ok(())
}
