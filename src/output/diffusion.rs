//! `self_diffusion.csv` of a Brownian run: the mean-square displacement and the self
//! intermediate scattering function against the lag time,
//!
//! ```text
//!   MSD(τ) = ⟨|Δr_i(t, τ) − Δr̄(t, τ)|²⟩ N/(N − 1),      F_s(k, τ) = ⟨cos(k·(Δr_i − Δr̄))⟩,
//! ```
//!
//! `Δr_i(t, τ)` particle `i`'s displacement from `t` to `t + τ` relative to the imposed flow's
//! advection ([`crate::dynamics::State::displacements`]: the integral of its velocity less
//! `u∞ = L x` at its position, continuous across the periodic boundaries; without flow the
//! plain unwrapped displacement), averaged over the particles and over every pair of samples
//! `τ` apart after the equilibration time (all time origins).
//!
//! **The layer's mean displacement** `Δr̄` is removed: a periodic cell's uniform translation
//! is resisted only by the pairwise near field, so the layer's mean moves fast and
//! meaninglessly (docs/brownian.md). With it removed `N − 1` relative degrees of freedom
//! remain, hence the factor `N/(N − 1)`: uncorrelated particles of self-diffusivity `D_s` give
//! `MSD = 4 D_s τ` unbiased. `F_s` is not rescaled: for Gaussian displacements it is
//! `exp(−k² D_s τ (N − 1)/N)`, an `O(1/N)` shift of the exponent.
//!
//! Columns: `lag_strain` (the lag in the run's units: strain, or Brownian times without flow),
//! `lag_time` (time), `origins` (sample pairs averaged), `msd`, its components `msd_x`, `msd_y`
//! (length²; in simple shear `u = γ̇ y x̂` the gradient component `msd_y` is the transverse one
//! of shear-induced diffusion), and `F_s` at `|k| a = 1, 2, π` (`fs_ka_1`, `fs_ka_2`,
//! `fs_ka_pi`), each the mean over [`DIRECTIONS`] directions of `k` evenly spaced on the half
//! circle (`cos` is even in `k`): an isotropic average exact for angular harmonics of the
//! displacement distribution below order `2·DIRECTIONS`. The displacements are unwrapped, so
//! `k` need not be a wavevector of the cell. Lags: the sample spacings `m = round(10^(j/10))`,
//! `j = 0, 1, …` (deduplicated; ten a decade), each row the mean of its pairs' time differences.
//!
//! Resumable like the microstructure: every sample's displacements go to the append-only
//! sidecar `self_diffusion.samples`, whose byte length is the checkpoint mark (hashed by the
//! checkpoint, [`Output::file`]). The statistics are kept up to date sample by sample
//! ([`Statistics`]: a sample costs one pass over the lags) and the CSV is written from them at
//! every checkpoint and at the end; a resume rebuilds them from the sidecar, so a resumed run
//! writes the same bytes. **Sidecar** (binary, little endian): the header
//! `MSD-SELF-DIFFUSION 1\n`, then one record a sample: `N: u32`, `time: f64`, `strain: f64`,
//! `2N` `f64` (`x, y` of each displacement).

use super::{write_atomically, AppendFile, Frame, Output, RunRecord, Sample};
use anyhow::{bail, Context};
use std::path::{Path, PathBuf};

const MAGIC: &[u8] = b"MSD-SELF-DIFFUSION 1\n";

/// The sidecar of per-sample displacements in the run directory.
pub const SAMPLES_FILE: &str = "self_diffusion.samples";

/// The output file in the run directory.
pub const CSV_FILE: &str = "self_diffusion.csv";

/// The columns of `self_diffusion.csv`.
pub const HEADER: &str = "lag_strain,lag_time,origins,msd,msd_x,msd_y,fs_ka_1,fs_ka_2,fs_ka_pi";

/// The wavenumbers `|k| a` of `F_s`.
pub const WAVENUMBERS: [f64; 3] = [1.0, 2.0, std::f64::consts::PI];

/// Directions of `k` in the isotropic average of `F_s` (evenly spaced on `[0, π)`).
pub const DIRECTIONS: usize = 8;

/// One sample's displacements (length), at its time and strain.
#[derive(Clone, Debug, PartialEq)]
pub struct Displacements {
    /// Time of the sample.
    pub time: f64,
    /// Strain (run units) of the sample.
    pub strain: f64,
    /// Each particle's displacement since time 0 relative to the flow's advection.
    pub d: Vec<[f64; 2]>,
}

/// One row of `self_diffusion.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct LagRow {
    /// Mean lag (run units).
    pub lag_strain: f64,
    /// Mean lag (time).
    pub lag_time: f64,
    /// Sample pairs averaged.
    pub origins: usize,
    /// `MSD` (length²).
    pub msd: f64,
    /// Its `x` component (length²).
    pub msd_x: f64,
    /// Its `y` component (length²).
    pub msd_y: f64,
    /// `F_s` at each of [`WAVENUMBERS`].
    pub fs: [f64; 3],
}

/// The lags in samples: `round(10^(j/10))`, deduplicated, below `samples`.
pub fn lag_grid(samples: usize) -> Vec<usize> {
    let mut out: Vec<usize> = Vec::new();
    for j in 0.. {
        let m = 10f64.powf(j as f64 / 10.0).round() as usize;
        if m >= samples {
            break;
        }
        if out.last() != Some(&m) {
            out.push(m);
        }
    }
    out
}

/// The sums of one lag over its sample pairs, in the order of their origins.
#[derive(Clone, Debug)]
struct LagSums {
    /// The lag in samples.
    m: usize,
    xx: f64,
    yy: f64,
    lag_t: f64,
    lag_s: f64,
    /// `Σ cos(k·r)/N` per wavevector of [`Statistics::ks`].
    fs: Vec<f64>,
    count: usize,
}

/// The statistics of `self_diffusion.csv` kept up to date sample by sample: every lag of
/// [`lag_grid`] with the sums over its sample pairs so far. A new sample `j` adds, for every
/// lag `m ≤ j`, the pair `(j − m, j)`, so each lag's pairs are summed in the order of their
/// origins whenever they arrive and the rows are those of all the samples at once, bit for bit;
/// the cost of a sample is one pass over the lags, not over the whole run.
#[derive(Clone, Debug)]
pub struct Statistics {
    ks: Vec<[f64; 2]>,
    samples: Vec<Displacements>,
    lags: Vec<LagSums>,
}

impl Statistics {
    /// No samples yet, of spheres of radius `radius` (length).
    pub fn new(radius: f64) -> Self {
        let ks = WAVENUMBERS
            .iter()
            .flat_map(|&ka| {
                (0..DIRECTIONS).map(move |j| {
                    let th = std::f64::consts::PI * j as f64 / DIRECTIONS as f64;
                    [ka / radius * th.cos(), ka / radius * th.sin()]
                })
            })
            .collect();
        Self { ks, samples: Vec::new(), lags: Vec::new() }
    }

    /// Adds the next sample (equally spaced after the others, the same `N ≥ 2` particles).
    pub fn push(&mut self, sample: Displacements) {
        self.samples.push(sample);
        let j = self.samples.len() - 1;
        let grid = lag_grid(j + 1);
        for &m in &grid[self.lags.len()..] {
            let fs = vec![0.0; self.ks.len()];
            self.lags.push(LagSums { m, xx: 0.0, yy: 0.0, lag_t: 0.0, lag_s: 0.0, fs, count: 0 });
        }
        let q = &self.samples[j];
        for lag in &mut self.lags {
            let p = &self.samples[j - lag.m];
            let n = p.d.len();
            let delta: Vec<[f64; 2]> = q.d.iter().zip(&p.d).map(|(b, a)| [b[0] - a[0], b[1] - a[1]]).collect();
            let mean = delta.iter().fold([0.0; 2], |acc, d| [acc[0] + d[0] / n as f64, acc[1] + d[1] / n as f64]);
            for d in &delta {
                let r = [d[0] - mean[0], d[1] - mean[1]];
                lag.xx += r[0] * r[0] / (n - 1) as f64;
                lag.yy += r[1] * r[1] / (n - 1) as f64;
                for (f, k) in lag.fs.iter_mut().zip(&self.ks) {
                    *f += (k[0] * r[0] + k[1] * r[1]).cos() / n as f64;
                }
            }
            lag.lag_t += q.time - p.time;
            lag.lag_s += q.strain - p.strain;
            lag.count += 1;
        }
    }

    /// The rows of `self_diffusion.csv`: one per lag of [`lag_grid`] of the samples so far.
    pub fn rows(&self) -> Vec<LagRow> {
        self.lags
            .iter()
            .map(|l| {
                let count = l.count as f64;
                let per_k: Vec<f64> =
                    l.fs.chunks(DIRECTIONS).map(|c| c.iter().sum::<f64>() / (DIRECTIONS as f64 * count)).collect();
                LagRow {
                    lag_strain: l.lag_s / count,
                    lag_time: l.lag_t / count,
                    origins: l.count,
                    msd: (l.xx + l.yy) / count,
                    msd_x: l.xx / count,
                    msd_y: l.yy / count,
                    fs: [per_k[0], per_k[1], per_k[2]],
                }
            })
            .collect()
    }
}

/// The text of `self_diffusion.csv` (numbers in `{:e}` form).
pub fn csv(rows: &[LagRow]) -> String {
    let mut out = format!("{HEADER}\n");
    for r in rows {
        out.push_str(&format!(
            "{:e},{:e},{},{:e},{:e},{:e},{:e},{:e},{:e}\n",
            r.lag_strain, r.lag_time, r.origins, r.msd, r.msd_x, r.msd_y, r.fs[0], r.fs[1], r.fs[2]
        ));
    }
    out
}

/// Writes `self_diffusion.csv` of a Brownian run (see the module documentation).
pub struct SelfDiffusion {
    csv: PathBuf,
    file: AppendFile,
    from: f64,
    radius: f64,
    statistics: Statistics,
}

impl SelfDiffusion {
    /// The self-diffusion output of a run into directory `dir`, of spheres of radius `radius`,
    /// from the samples at time `from` on (time units; the equilibration time).
    pub fn new(dir: &Path, radius: f64, from: f64) -> Self {
        let file = AppendFile::new(&dir.join(SAMPLES_FILE));
        Self { csv: dir.join(CSV_FILE), file, from, radius, statistics: Statistics::new(radius) }
    }

    /// The samples in the sidecar.
    fn read(&self) -> anyhow::Result<Vec<Displacements>> {
        let path = self.file.path();
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        if !bytes.starts_with(MAGIC) {
            bail!("{} is not a self-diffusion sidecar (its header is not {MAGIC:?})", path.display());
        }
        let mut at = MAGIC.len();
        let mut out = Vec::new();
        let f64_at = |k: usize| f64::from_le_bytes(bytes[k..k + 8].try_into().expect("8 bytes"));
        while at < bytes.len() {
            let n = if at + 4 <= bytes.len() {
                u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes")) as usize
            } else {
                usize::MAX
            };
            let len = n.saturating_mul(16).saturating_add(20);
            if at.saturating_add(len) > bytes.len() {
                bail!("{}: truncated record at byte {at}", path.display());
            }
            let (time, strain) = (f64_at(at + 4), f64_at(at + 12));
            let d = (0..n).map(|i| [f64_at(at + 20 + 16 * i), f64_at(at + 28 + 16 * i)]).collect();
            out.push(Displacements { time, strain, d });
            at += len;
        }
        Ok(out)
    }

    /// Writes `self_diffusion.csv` from the statistics of the samples so far.
    fn render(&self) -> anyhow::Result<()> {
        write_atomically(&self.csv, csv(&self.statistics.rows()).as_bytes())
            .with_context(|| format!("writing {}", self.csv.display()))
    }
}

impl Output for SelfDiffusion {
    fn start(&mut self) -> anyhow::Result<()> {
        match std::fs::remove_file(&self.csv) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                bail!("removing the stale {}: {e}", self.csv.display())
            }
            _ => {}
        }
        self.file.create()?;
        self.statistics = Statistics::new(self.radius);
        self.file.write_all(MAGIC)
    }
    fn resume(&mut self, mark: u64) -> anyhow::Result<()> {
        self.file.reopen_at(mark)?;
        self.statistics = Statistics::new(self.radius);
        self.read()?.into_iter().for_each(|d| self.statistics.push(d));
        Ok(())
    }
    fn write(&mut self, sample: &Sample, frame: &Frame) -> anyhow::Result<()> {
        let Some(d) = frame.displacements else {
            bail!("{} needs the displacements of a Brownian run", self.csv.display());
        };
        if sample.time < self.from * (1.0 - 1e-12) {
            return Ok(());
        }
        let mut rec = Vec::with_capacity(20 + 16 * d.len());
        rec.extend_from_slice(&(d.len() as u32).to_le_bytes());
        rec.extend_from_slice(&sample.time.to_le_bytes());
        rec.extend_from_slice(&sample.strain.to_le_bytes());
        for v in d {
            rec.extend_from_slice(&v[0].to_le_bytes());
            rec.extend_from_slice(&v[1].to_le_bytes());
        }
        self.file.write_all(&rec)?;
        self.statistics.push(Displacements { time: sample.time, strain: sample.strain, d: d.to_vec() });
        Ok(())
    }
    fn mark(&mut self) -> anyhow::Result<u64> {
        let len = self.file.sync_len()?;
        self.render()?;
        Ok(len)
    }
    fn finish(&mut self, _run: &RunRecord) -> anyhow::Result<()> {
        self.file.sync_len()?;
        self.render()
    }
    fn file(&self) -> Option<&Path> {
        Some(self.file.path())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rows from all the samples at once, origin by origin (the reference of [`Statistics`]): `s` (equally spaced, the same `N ≥ 2`
    /// particles each) of spheres of radius `a`: one per lag of [`lag_grid`].
    fn batch_statistics(s: &[Displacements], a: f64) -> Vec<LagRow> {
        let ks: Vec<[f64; 2]> = WAVENUMBERS
            .iter()
            .flat_map(|&ka| {
                (0..DIRECTIONS).map(move |j| {
                    let th = std::f64::consts::PI * j as f64 / DIRECTIONS as f64;
                    [ka / a * th.cos(), ka / a * th.sin()]
                })
            })
            .collect();
        lag_grid(s.len())
            .into_iter()
            .map(|m| {
                let origins = s.len() - m;
                let (mut xx, mut yy, mut lag_t, mut lag_s) = (0.0, 0.0, 0.0, 0.0);
                let mut fs = vec![0.0; ks.len()];
                let mut count = 0.0;
                for i in 0..origins {
                    let (p, q) = (&s[i], &s[i + m]);
                    let n = p.d.len();
                    let delta: Vec<[f64; 2]> = q.d.iter().zip(&p.d).map(|(b, a)| [b[0] - a[0], b[1] - a[1]]).collect();
                    let mean =
                        delta.iter().fold([0.0; 2], |acc, d| [acc[0] + d[0] / n as f64, acc[1] + d[1] / n as f64]);
                    for d in &delta {
                        let r = [d[0] - mean[0], d[1] - mean[1]];
                        xx += r[0] * r[0] / (n - 1) as f64;
                        yy += r[1] * r[1] / (n - 1) as f64;
                        for (f, k) in fs.iter_mut().zip(&ks) {
                            *f += (k[0] * r[0] + k[1] * r[1]).cos() / n as f64;
                        }
                    }
                    lag_t += q.time - p.time;
                    lag_s += q.strain - p.strain;
                    count += 1.0;
                }
                let per_k: Vec<f64> =
                    fs.chunks(DIRECTIONS).map(|c| c.iter().sum::<f64>() / (DIRECTIONS as f64 * count)).collect();
                LagRow {
                    lag_strain: lag_s / count,
                    lag_time: lag_t / count,
                    origins,
                    msd: (xx + yy) / count,
                    msd_x: xx / count,
                    msd_y: yy / count,
                    fs: [per_k[0], per_k[1], per_k[2]],
                }
            })
            .collect()
    }

    #[test]
    fn the_running_statistics_are_those_of_all_the_samples_bit_for_bit() {
        // 57 samples of 7 particles on a random walk, rows compared after every sample
        let mut x = 0x2545F4914F6CDD1Du64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut d = vec![[0.0; 2]; 7];
        let mut all = Vec::new();
        let mut st = Statistics::new(1.3);
        for j in 0..57 {
            d.iter_mut().for_each(|v| *v = [v[0] + next(), v[1] + next()]);
            let s = Displacements { time: 0.1 * j as f64, strain: 0.3 * j as f64, d: d.clone() };
            all.push(s.clone());
            st.push(s);
            assert_eq!(st.rows(), batch_statistics(&all, 1.3), "after {} samples", j + 1);
        }
        assert_eq!(st.rows().len(), lag_grid(57).len());
    }

    #[test]
    fn lag_grid_is_ten_a_decade_without_repeats() {
        assert_eq!(lag_grid(30), vec![1, 2, 3, 4, 5, 6, 8, 10, 13, 16, 20, 25]);
        assert!(lag_grid(1).is_empty());
    }

    #[test]
    fn a_uniform_translation_has_no_msd_and_a_pair_moving_apart_has_its_share() {
        // two particles: the layer's mean is removed, so opposite moves ±e give |Δr − Δr̄|² = 1
        // each, times N/(N − 1) = 2: MSD 2; F_s = cos(k·e) averaged over directions
        let s = |t: f64, d: Vec<[f64; 2]>| Displacements { time: t, strain: t, d };
        let rows_of = |samples: [Displacements; 2]| {
            let mut st = Statistics::new(1.0);
            samples.into_iter().for_each(|d| st.push(d));
            st.rows()
        };
        let rows = rows_of([s(0.0, vec![[0.0; 2], [0.0; 2]]), s(1.0, vec![[1.0, 0.0], [-1.0, 0.0]])]);
        assert_eq!(rows.len(), 1);
        assert!((rows[0].msd - 2.0).abs() < 1e-15 && (rows[0].msd_x - 2.0).abs() < 1e-15 && rows[0].msd_y == 0.0);
        let fs1 =
            (0..DIRECTIONS).map(|j| (std::f64::consts::PI * j as f64 / DIRECTIONS as f64).cos().cos()).sum::<f64>()
                / DIRECTIONS as f64;
        assert!((rows[0].fs[0] - fs1).abs() < 1e-15);
        let rows = rows_of([s(0.0, vec![[0.0; 2], [0.0; 2]]), s(1.0, vec![[3.0, 1.0], [3.0, 1.0]])]);
        assert_eq!((rows[0].msd, rows[0].fs), (0.0, [1.0; 3]));
    }
}
