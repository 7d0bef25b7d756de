//! Shared helpers for the integration tests.
#![allow(dead_code)]

use monolayer_sd::flow::LinearFlow;
use monolayer_sd::system::Domain;
use monolayer_sd::system::{HydrodynamicLevel, Suspension};

/// A tiny reproducible generator (SplitMix64) so tests need no extra crate.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Random non-overlapping centres (gap ≥ `min_gap` radii) in a box `[0, l)²`, radius 1,
/// with minimum-image distances when `periodic` (square lattice of side l).
pub fn random_positions(n: usize, l: f64, min_gap: f64, periodic: bool, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = Rng(seed);
    let mut out: Vec<[f64; 2]> = Vec::new();
    let mut tries = 0;
    while out.len() < n {
        tries += 1;
        assert!(tries < 1_000_000, "could not place {n} spheres in a box of side {l}");
        let p = [rng.next_f64() * l, rng.next_f64() * l];
        let ok = out.iter().all(|q| {
            let mut d = [p[0] - q[0], p[1] - q[1]];
            if periodic {
                d = [d[0] - l * (d[0] / l).round(), d[1] - l * (d[1] / l).round()];
            }
            (d[0] * d[0] + d[1] * d[1]).sqrt() >= 2.0 + min_gap
        });
        if ok {
            out.push(p);
        }
    }
    out
}

pub fn suspension(positions: Vec<[f64; 2]>, domain: Domain, flow: LinearFlow, radius: f64, mu: f64) -> Suspension {
    Suspension::new(radius, mu, positions, vec![], vec![], domain, flow, HydrodynamicLevel::FTS).unwrap()
}

pub fn max_abs_diff(a: &faer::Mat<f64>, b: &faer::Mat<f64>) -> f64 {
    let mut m = 0.0f64;
    for i in 0..a.nrows() {
        for j in 0..a.ncols() {
            m = m.max((a[(i, j)] - b[(i, j)]).abs());
        }
    }
    m
}

pub fn max_abs(a: &faer::Mat<f64>) -> f64 {
    let mut m = 0.0f64;
    for i in 0..a.nrows() {
        for j in 0..a.ncols() {
            m = m.max(a[(i, j)].abs());
        }
    }
    m
}

/// Random centres in the cell of `l` (uniform fractional coordinates), rejected when a
/// minimum-image centre distance is ≤ 2.05 radii; radius 1.
pub fn positions_in(l: &monolayer_sd::lattice::Lattice, n: usize, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = Rng(seed);
    let mut out: Vec<[f64; 2]> = Vec::new();
    while out.len() < n {
        let p = l.cartesian([rng.next_f64(), rng.next_f64()]);
        if out.iter().all(|q| {
            let d = l.minimum_image([p[0] - q[0], p[1] - q[1]]);
            (d[0] * d[0] + d[1] * d[1]).sqrt() > 2.05
        }) {
            out.push(p);
        }
    }
    out
}

/// Relative 2-norm error `‖a − b‖ / ‖b‖`.
pub fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    (num / den).sqrt()
}

/// The release binary under test.
pub fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_monolayer-sd"))
}

/// The repository root (configs/, docs/).
pub fn root() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A scratch directory of this test process, `name` distinguishing the tests; kept if it exists.
pub fn tmpdir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("monolayer-sd-test-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// As [`tmpdir`], emptied first.
pub fn fresh_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("monolayer-sd-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
