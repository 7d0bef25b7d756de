//! The near-field set-up and the Schur factorisation of one fast solve, phase by phase, with the
//! memory each structure holds: random monolayers (`seeding::seed`, seed 1) at area fraction 0.4,
//! lubrication cut-off 4a, reduced units (radius 1) — the configurations of `monolayer-sd bench`.
//!
//! Phases (minimum wall time over the repetitions, s): the pair search (`near_pairs`), the pair
//! blocks alone (`pair_frame` + rotation of every pair, as the assembly computes them), the whole
//! `LubricationMatrix::from_pairs` (so its assembly is the difference), the force-form plan
//! (`ForceFormPlan::with_cache` with a one-off pattern, as a single solve makes it: the masks
//! of `R_rr`'s blocks, read in place from the matrix, and the factorisation of `S`), the factorisation of `S`
//! alone with a new pattern (symbolic + numeric) and with the pattern kept (numeric only), and
//! one `S⁻¹ x` (`NearFieldSchur::solve_in_place`, once per GMRES iteration), for each
//! choice of ordering and layout ([`CholeskyOptions`]).
//! Memory: the peak resident set of each phase over what was resident before it (Linux
//! `/proc/self/status`, peak reset through `/proc/self/clear_refs`), and the bytes of each kept
//! structure counted from its sizes.
//!
//! Run: `cargo bench --bench near_field` (environment: `NEAR_BENCH_N`, comma-separated sizes,
//! default `10000,100000`; `NEAR_BENCH_REPS`, default 3). Threads: `RAYON_NUM_THREADS`.

use monolayer_sd::lubrication::pair::{held_scalars, pair_frame};
use monolayer_sd::lubrication::{near_pairs, LubricationMatrix, LubricationParameters};
use monolayer_sd::seeding::{seed, SeedOptions};
use monolayer_sd::solver::force_form::{ForceFormOptions, ForceFormPlan, NearFieldBlocks, RigidNearField};
use monolayer_sd::solver::schur::{CholeskyOptions, FactorLayout, NearFieldSchur, SchurBlocks, SchurCache};
use monolayer_sd::system::Domain;
use rayon::prelude::*;
use std::hint::black_box;
use std::time::Instant;

/// `(VmRSS, VmHWM)` of this process in MB.
fn rss_mb() -> (f64, f64) {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |k: &str| {
        s.lines()
            .find(|l| l.starts_with(k))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<f64>().ok())
            .map_or(f64::NAN, |kb| kb / 1024.0)
    };
    (field("VmRSS:"), field("VmHWM:"))
}

/// Resets the peak resident set to the current one (Linux ≥ 4.0).
fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// Runs `f` `reps` times; the minimum wall time and the largest rise of the peak resident set
/// over the resident set before a run (MB), with the last result.
fn timed<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, f64, T) {
    let (mut best, mut rise) = (f64::INFINITY, 0.0f64);
    let mut out = None;
    for _ in 0..reps {
        drop(out.take());
        let before = rss_mb().0;
        reset_peak();
        let t0 = Instant::now();
        let v = f();
        best = best.min(t0.elapsed().as_secs_f64());
        rise = rise.max(rss_mb().1 - before);
        out = Some(v);
    }
    (best, rise, out.expect("reps ≥ 1"))
}

fn main() {
    let env = |k: &str| std::env::var(k).ok();
    let sizes: Vec<usize> = env("NEAR_BENCH_N")
        .unwrap_or_else(|| "10000,100000".into())
        .split(',')
        .filter_map(|v| v.trim().parse().ok())
        .collect();
    let reps: usize = env("NEAR_BENCH_REPS").and_then(|v| v.parse().ok()).unwrap_or(3).max(1);
    println!("threads: {}, repetitions: {reps} (minimum time, largest peak rise)", rayon::current_num_threads());
    let _ = pair_frame([3.0, 0.0], 1e-6); // tables built once a process: not part of a phase
    for n in sizes {
        let (lattice, pos) = seed(&SeedOptions::new(n, 0.4, 1)).expect("seeding");
        let domain = Domain::Periodic(lattice);
        let params = LubricationParameters::default();
        println!("\n## N = {n}");
        let (t_search, m_search, pairs) = timed(reps, || near_pairs(&pos, &domain, params.cutoff()));
        println!(
            "pair search          {t_search:8.4} s  peak +{m_search:7.1} MB  ({} pair images, {} B each)",
            pairs.len(),
            std::mem::size_of_val(&pairs[0])
        );
        let (t_blocks, m_blocks, pb) = timed(reps, || {
            pairs.par_iter().with_min_len(64).map(|p| pair_frame(p.x, params.min_gap()).rotated()).collect::<Vec<_>>()
        });
        println!("pair blocks alone    {t_blocks:8.4} s  peak +{m_blocks:7.1} MB");
        let (t_scalars, _, _) = timed(reps, || {
            pairs
                .par_iter()
                .with_min_len(64)
                .map(|p| held_scalars(p.distance(), params.min_gap()).to_array()[0])
                .sum::<f64>()
        });
        let (t_frames, _, _) = timed(reps, || {
            pairs.par_iter().with_min_len(64).map(|p| pair_frame(p.x, params.min_gap()).values[0]).sum::<f64>()
        });
        println!(
            "  per pair: two-body scalars {:.0} ns, pair frame {:.0} ns, with the rotation {:.0} ns (thread-seconds)",
            1e9 * t_scalars * rayon::current_num_threads() as f64 / pairs.len() as f64,
            1e9 * t_frames * rayon::current_num_threads() as f64 / pairs.len() as f64,
            1e9 * t_blocks * rayon::current_num_threads() as f64 / pairs.len() as f64
        );
        drop(pb);
        let (t_matrix, m_matrix, m) =
            timed(reps, || LubricationMatrix::from_pairs(n, &pairs, &params).expect("no overlaps"));
        let matrix_bytes = m.stored_bytes();
        println!(
            "from_pairs           {t_matrix:8.4} s  peak +{m_matrix:7.1} MB  (assembly ≈ {:.4} s; {} blocks of which {} \
             stored, {:.1} MB stored, {:.0} bytes a pair image)",
            t_matrix - t_blocks,
            m.block_count(),
            m.stored_block_count(),
            matrix_bytes as f64 / 1e6,
            matrix_bytes as f64 / pairs.len() as f64
        );
        let options = ForceFormOptions::default();
        let (t_plan, m_plan, plan) = timed(reps, || {
            ForceFormPlan::with_cache(
                n,
                6,
                Some(&m as &dyn NearFieldBlocks),
                &options,
                Some(&mut SchurCache::with_margin(1.0)),
            )
            .expect("plan")
        });
        println!(
            "force-form plan      {t_plan:8.4} s  peak +{m_plan:7.1} MB  (of which S assembled and factorised {:.4} s)",
            plan.factorisation_seconds
        );
        drop(plan);
        // S alone, from the rigid blocks as the plan takes them
        let rigid = RigidNearField::new(&m);
        let (row_ptr, col, rr) = (rigid.row_ptr(), rigid.col(), rigid.blocks());
        let threshold = options.schur_coupling * 6.0 * std::f64::consts::PI;
        let keep = rigid.schur_mask(threshold);
        let blocks = SchurBlocks { row_ptr, col, blocks: rr, keep: &keep, pattern: &keep };
        let self_rigid = [options.self_mobility[0], options.self_mobility[1], options.self_mobility[2]];
        let kept = keep.iter().filter(|&&k| k).count() - n;
        println!("S: {kept} kept couplings of {} (3N = {})", col.len() - n, 3 * n);
        let x0: Vec<f64> = (0..3 * n).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut reference: Option<Vec<f64>> = None;
        for (name, particle_ordering, layout) in [
            ("AMD on 3N, auto", false, FactorLayout::Auto),
            ("AMD on N, auto", true, FactorLayout::Auto),
            ("AMD on 3N, supernodal", false, FactorLayout::Supernodal),
            ("AMD on N, supernodal", true, FactorLayout::Supernodal),
            ("AMD on N, simplicial", true, FactorLayout::Simplicial),
        ] {
            let cholesky = CholeskyOptions { particle_ordering, layout };
            let fresh = || {
                let mut c = SchurCache::with_margin(1.0);
                c.cholesky = cholesky;
                c
            };
            let (t_sym, m_sym, (schur, _)) =
                timed(reps, || NearFieldSchur::with_cache(&blocks, &self_rigid, &mut fresh()));
            let mut cache = fresh();
            let _ = NearFieldSchur::with_cache(&blocks, &self_rigid, &mut cache);
            let (t_num, _, _) = timed(reps, || NearFieldSchur::with_cache(&blocks, &self_rigid, &mut cache));
            let mut x = x0.clone();
            let (t_solve, _, _) = timed(5 * reps, || {
                x.copy_from_slice(&x0);
                schur.solve_in_place(&mut x);
                black_box(x[0])
            });
            let diff = reference.as_ref().map_or(0.0, |r| {
                let num = r.iter().zip(&x).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
                num / r.iter().map(|a| a * a).sum::<f64>().sqrt()
            });
            reference.get_or_insert_with(|| x.clone());
            let f = schur.factor_stats().expect("a Cholesky factor");
            println!(
                "S {name:22} symbolic + numeric {t_sym:7.4} s (peak +{m_sym:6.1} MB), numeric {t_num:7.4} s, \
                 S⁻¹x {:7.3} ms; {} L values {} ({:.2} per entry of S's lower triangle, {:.1} MB){}; \
                 S⁻¹x against the first: {diff:.1e}",
                1e3 * t_solve,
                f.kind,
                f.l_entries,
                f.l_entries as f64 / f.s_lower_entries as f64,
                (f.l_entries * 8) as f64 / 1e6,
                f.supernodes.map_or(String::new(), |s| format!(", {s} supernodes"))
                    + &format!(", {} particles coupled to none", f.isolated),
            );
        }
        let (r0, h0) = rss_mb();
        println!("resident {r0:.1} MB (peak {h0:.1} MB) with the pairs, the matrix and the factor held");
    }
}
