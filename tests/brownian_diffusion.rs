//! `self_diffusion.csv` of Brownian runs (src/output/diffusion.rs): the mean-square
//! displacement and the self intermediate scattering function. Against a direct computation
//! from the trajectory of a small run (exact), and, for a dilute layer without flow, against
//! the short-time self-diffusivity of the mobility (`MSD = 4 D_s τ`) and free diffusion
//! (`F_s = exp(−k² D_s τ (N − 1)/N)`, the layer's mean displacement removed).

mod common;

use common::*;
use monolayer_sd::brownian::sampling::DenseBrownian;
use monolayer_sd::lubrication::LubricationParameters;
use monolayer_sd::scene::Scene;

/// A quiescent scene of `n` Brownian spheres (radius 1, `kt = 1`, so times in `τ_B`) at area
/// fraction `c` (seed `s`), fast SD with lubrication, steps of `step` to `time`, an output
/// every step, the statistics from `equilibration`.
fn scene(n: usize, c: f64, s: u64, step: f64, time: f64, equilibration: f64) -> String {
    common::random_cell_scene(n, c, s)
        + &format!(
            r#"
[hydrodynamics]
lubrication = true
method = "fast"
tolerance = 1e-4
[run]
strain = {time}
output_every = {step}
max_step = {step}
scheme = "euler"
plots = false
[brownian]
kt = 1.0
seed = {s}
equilibration = {equilibration}
"#
        )
}

/// Runs `text` in a fresh directory `name`; returns the directory.
fn run(name: &str, text: &str) -> std::path::PathBuf {
    let d = fresh_dir(name);
    std::fs::write(d.join("scene.toml"), text).unwrap();
    let o = bin().arg("run").arg(d.join("scene.toml")).arg("--out").arg(d.join("out")).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    d.join("out")
}

/// The rows of `self_diffusion.csv` as numbers, by column name.
fn rows(dir: &std::path::Path) -> Vec<std::collections::HashMap<String, f64>> {
    let text = std::fs::read_to_string(dir.join("self_diffusion.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines.map(|l| head.iter().cloned().zip(l.split(',').map(|v| v.parse().unwrap())).collect()).collect()
}

/// The frames of `trajectory.xyz`: (time, square cell side, positions).
fn frames(dir: &std::path::Path) -> Vec<(f64, f64, Vec<[f64; 2]>)> {
    let text = std::fs::read_to_string(dir.join("trajectory.xyz")).unwrap();
    let mut lines = text.lines();
    let mut out = vec![];
    while let Some(n) = lines.next() {
        let n: usize = n.parse().unwrap();
        let head = lines.next().unwrap();
        let lattice: Vec<f64> =
            head.split('"').nth(1).unwrap().split_whitespace().map(|v| v.parse().unwrap()).collect();
        let time: f64 = head.split("Time=").nth(1).unwrap().split_whitespace().next().unwrap().parse().unwrap();
        assert_eq!((lattice[1], lattice[3]), (0.0, 0.0), "a square cell without flow");
        let x = (0..n)
            .map(|_| {
                let v: Vec<f64> =
                    lines.next().unwrap().split_whitespace().skip(1).map(|v| v.parse().unwrap()).collect();
                [v[0], v[1]]
            })
            .collect();
        out.push((time, lattice[0], x));
    }
    out
}

#[test]
fn self_diffusion_output_is_the_msd_of_the_unwrapped_trajectory() {
    // 12 spheres at c = 0.2, 24 steps of 0.01 τ_B, statistics from 0.05 τ_B: the trajectory's
    // wrapped positions unwrapped frame to frame (minimum image: a step moves ≪ L/2), the
    // layer's mean displacement removed, MSD · N/(N − 1) and F_s over the same lags
    let (n, step) = (12usize, 0.01);
    let out = run("diffusion-exact", &scene(n, 0.2, 4, step, 0.24, 0.05));
    let f = frames(&out);
    let side = f[0].1;
    let image = |v: f64| v - side * (v / side).round();
    let mut unwrapped = vec![f[0].2.clone()];
    for k in 1..f.len() {
        let prev = unwrapped[k - 1].clone();
        let next: Vec<[f64; 2]> = f[k]
            .2
            .iter()
            .zip(f[k - 1].2.iter().zip(&prev))
            .map(|(x, (w, u))| [u[0] + image(x[0] - w[0]), u[1] + image(x[1] - w[1])])
            .collect();
        unwrapped.push(next);
    }
    // samples at t ≥ 0.05 τ_B (frame times in time units: τ_B = 6π)
    let tau_b = 6.0 * std::f64::consts::PI;
    let kept: Vec<usize> = (0..f.len()).filter(|&k| f[k].0 >= 0.05 * tau_b * (1.0 - 1e-12)).collect();
    let r = rows(&out);
    assert_eq!(kept.len(), 20, "samples at 0.05, 0.06, …, 0.24 τ_B");
    assert_eq!(r.len(), 10, "lags of 1, 2, 3, 4, 5, 6, 8, 10, 13, 16 samples");
    let mut worst: f64 = 0.0;
    for row in &r {
        let m = (row["lag_strain"] / step).round() as usize;
        let (mut msd, mut msd_y, mut fs_pi, mut count) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..kept.len() - m {
            let (p, q) = (&unwrapped[kept[i]], &unwrapped[kept[i + m]]);
            let d: Vec<[f64; 2]> = q.iter().zip(p).map(|(b, a)| [b[0] - a[0], b[1] - a[1]]).collect();
            let mean = [d.iter().map(|v| v[0]).sum::<f64>() / n as f64, d.iter().map(|v| v[1]).sum::<f64>() / n as f64];
            for v in &d {
                let (x, y) = (v[0] - mean[0], v[1] - mean[1]);
                msd += (x * x + y * y) / (n - 1) as f64;
                msd_y += y * y / (n - 1) as f64;
                // the isotropic average over 8 directions of k on the half circle, |k| a = π
                fs_pi += (0..8)
                    .map(|j| {
                        let th = std::f64::consts::PI * j as f64 / 8.0;
                        (std::f64::consts::PI * (th.cos() * x + th.sin() * y)).cos()
                    })
                    .sum::<f64>()
                    / (8.0 * n as f64);
            }
            count += 1.0;
        }
        assert_eq!(row["origins"], count);
        for (got, want) in [(row["msd"], msd / count), (row["msd_y"], msd_y / count), (row["fs_ka_pi"], fs_pi / count)]
        {
            worst = worst.max((got - want).abs() / want.abs());
        }
    }
    println!("largest relative difference to the trajectory's: {worst:e}");
    // measured 2e-13: the unwrapped trajectory's sums of rounded positions against the run's
    // sums of moves
    assert!(worst < 1e-10, "{worst:e}");
}

#[test]
fn dilute_layer_diffuses_at_the_short_time_self_diffusivity() {
    // 30 spheres at c = 0.04 (a layer sparse enough, and dense enough that every configuration
    // keeps a near-field pair, so the fast sampler's layer mean is resisted), 150 steps of
    // 0.0025 τ_B, all of them
    // sampled; D_s/D0 from the mobility of the initial configuration, tr(P M_B P)/(2(N − 1)) ·
    // 6πμa; in τ_B units MSD/(4τ) = D_s/D0
    let (n, step, steps) = (30usize, 0.0025, 150usize);
    let text = scene(n, 0.04, 3, step, steps as f64 * step, 0.0);
    let out = run("diffusion-dilute", &text);
    let sc = Scene::from_toml_str(&text, std::path::Path::new(".")).unwrap();
    let m = DenseBrownian::new(&sc.suspension, None, Some(&LubricationParameters::default())).unwrap().mobility();
    let (mut diag, mut all) = (0.0, 0.0);
    for c in 0..2 {
        for i in 0..n {
            diag += m[(3 * i + c, 3 * i + c)];
            for j in 0..n {
                all += m[(3 * i + c, 3 * j + c)];
            }
        }
    }
    let ds = (diag - all / n as f64) / (2.0 * (n - 1) as f64) * 6.0 * std::f64::consts::PI;
    let r = rows(&out);
    let samples = steps + 1;
    // one step: MSD's sampling error over (N − 1)(M − 1) independent squared 2D displacements
    let first = &r[0];
    let d1 = first["msd"] / (4.0 * first["lag_strain"]);
    let s1 = 1.0 / (((n - 1) * (samples - 1)) as f64).sqrt();
    println!("D_s/D0: MSD over one step {d1:.4} ± {:.4}; the mobility's {ds:.4}", s1 * d1);
    // measured 0.9144 ± 0.0139 against 0.9069 (0.5σ; the Euler–Maruyama bias at this step
    // is within the error, tests/brownian.rs)
    assert!((d1 / ds - 1.0).abs() < 4.0 * s1, "MSD/(4τ) = {d1} against the mobility's {ds}");
    assert!(ds > 0.85 && ds < 1.0, "{ds}");
    // F_s against free diffusion at the lag where k² D_s τ ≈ 0.5, 0.4, 0.25: the error of a mean of
    // cosines over (N − 1)(M − m)/m independent displacements (Var cos = (1 + F⁴)/2 − F² for a
    // Gaussian)
    for (column, ka, lag) in [("fs_ka_pi", std::f64::consts::PI, 0.05), ("fs_ka_2", 2.0, 0.1), ("fs_ka_1", 1.0, 0.25)] {
        let row =
            r.iter().min_by(|a, b| (a["lag_strain"] - lag).abs().total_cmp(&(b["lag_strain"] - lag).abs())).unwrap();
        let (t, fs) = (row["lag_strain"], row[column]);
        let want = (-ka * ka * ds * t * (n - 1) as f64 / n as f64).exp();
        let m = (t / step).round();
        let k = (n - 1) as f64 * (samples as f64 - m) / m;
        let sigma = (((1.0 + want.powi(4)) / 2.0 - want * want) / k).sqrt();
        // the same data's Gaussian relation F_s = exp(−k² MSD (N − 1)/4N)
        let gauss = (-ka * ka * row["msd"] * (n - 1) as f64 / (4.0 * n as f64)).exp();
        println!(
            "F_s(ka = {ka:.3}, τ = {t} τ_B) = {fs:.4} ± {sigma:.4}: free diffusion {want:.4}, Gaussian {gauss:.4}"
        );
        assert!((fs - want).abs() < 4.0 * sigma, "F_s(ka = {ka}) = {fs} against {want} ± {sigma}");
        // measured: 0.6246 ± 0.0297 against 0.6488, 0.6637 ± 0.0397 against 0.7042, 0.7816 ±
        // 0.0652 against 0.8032 (0.8, 1.0, 0.3σ); the Gaussian relation to 0.003
        assert!((fs - gauss).abs() < 0.02, "F_s(ka = {ka}) = {fs} against the Gaussian {gauss}");
    }
}
