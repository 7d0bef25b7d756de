//! Shared scaffolding of the integration tests.
#![allow(dead_code)]

pub mod sweep;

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
    positions_apart(l, n, 2.05, seed)
}

/// `n` random centres in the cell of `l` (uniform fractional coordinates, the generator seeded
/// `seed`), rejected when a minimum-image centre distance is ≤ `dist`.
pub fn positions_apart(l: &monolayer_sd::lattice::Lattice, n: usize, dist: f64, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = Rng(seed);
    let mut out: Vec<[f64; 2]> = Vec::new();
    while out.len() < n {
        let p = l.cartesian([rng.next_f64(), rng.next_f64()]);
        if out.iter().all(|q| {
            let d = l.minimum_image([p[0] - q[0], p[1] - q[1]]);
            (d[0] * d[0] + d[1] * d[1]).sqrt() > dist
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

/// A jittered hexagonal patch of `nx × ny` spheres at area fraction `phi` (radius 1), with the
/// rectangular cell that makes it periodic; then `n_close` disjoint neighbour pairs moved to gap
/// `close_gap`.
#[allow(clippy::too_many_arguments)]
pub fn jittered_hex(
    nx: usize,
    ny: usize,
    phi: f64,
    jitter: f64,
    n_close: usize,
    close_gap: f64,
    periodic: bool,
    seed: u64,
) -> (Vec<[f64; 2]>, monolayer_sd::lattice::Lattice) {
    let spacing = (2.0 * std::f64::consts::PI / (3f64.sqrt() * phi)).sqrt();
    let (lx, ly) = (nx as f64 * spacing, ny as f64 * spacing * 3f64.sqrt() / 2.0);
    let lattice = monolayer_sd::lattice::Lattice::new([lx, 0.0], [0.0, ly]).unwrap();
    let mut rng = Rng(seed);
    let mut pos = Vec::new();
    for row in 0..ny {
        for col in 0..nx {
            let x = (col as f64 + 0.5 * (row % 2) as f64) * spacing + jitter * (2.0 * rng.next_f64() - 1.0);
            let y = row as f64 * spacing * 3f64.sqrt() / 2.0 + jitter * (2.0 * rng.next_f64() - 1.0);
            pos.push([x, y]);
        }
    }
    let sep = |pos: &[[f64; 2]], i: usize, j: usize| {
        let d = [pos[j][0] - pos[i][0], pos[j][1] - pos[i][1]];
        if periodic {
            lattice.minimum_image(d)
        } else {
            d
        }
    };
    let mut used = vec![false; pos.len()];
    let mut moved = 0;
    let mut tries = 0;
    while moved < n_close && tries < 10_000 {
        tries += 1;
        let i = (rng.next_f64() * pos.len() as f64) as usize;
        // nearest neighbour of i
        let (j, _) = (0..pos.len())
            .filter(|&j| j != i)
            .map(|j| {
                let d = sep(&pos, i, j);
                (j, (d[0] * d[0] + d[1] * d[1]).sqrt())
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        if used[i] || used[j] {
            continue;
        }
        let d = sep(&pos, j, i);
        let r = (d[0] * d[0] + d[1] * d[1]).sqrt();
        let f = (2.0 + close_gap) / r;
        let old = pos[i];
        pos[i] = [pos[j][0] + d[0] * f, pos[j][1] + d[1] * f];
        let ok = (0..pos.len()).filter(|&k| k != i && k != j).all(|k| {
            let d = sep(&pos, i, k);
            (d[0] * d[0] + d[1] * d[1]).sqrt() > 2.0 + 1e-3
        });
        if ok {
            used[i] = true;
            used[j] = true;
            moved += 1;
        } else {
            pos[i] = old;
        }
    }
    assert_eq!(moved, n_close, "could not make {n_close} close pairs");
    (pos, lattice)
}

/// A 12×12 pair matrix as a dense matrix.
pub fn to_mat(p: &monolayer_sd::lubrication::pair::PairMatrix) -> faer::Mat<f64> {
    use monolayer_sd::lubrication::pair::PAIR_DOF;
    faer::Mat::from_fn(PAIR_DOF, PAIR_DOF, |i, j| p[i][j])
}

/// The eigenvalues of a symmetric matrix, ascending.
pub fn eigenvalues(m: &faer::Mat<f64>) -> Vec<f64> {
    m.self_adjoint_eigenvalues(faer::Side::Lower).expect("eigenvalues converge")
}

/// Scales a 6N×6N (or 12×12) matrix by the isolated-sphere diagonal: D^{-1/2} R D^{-1/2}.
pub fn scaled(m: &faer::Mat<f64>) -> faer::Mat<f64> {
    use monolayer_sd::sector::DOF;
    let d = monolayer_sd::lubrication::pair::single_sphere_resistance_diagonal();
    faer::Mat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)] / (d[i % DOF] * d[j % DOF]).sqrt())
}

/// A periodic monolayer of `n` spheres (radius 1, viscosity 1, no flow) at area fraction `c`
/// (seed `s`) whose close pairs are pulled to gaps 1e-6 … 1e-2 a
/// (`seeding::squeeze_close_pairs`); returns it and its smallest gap.
pub fn squeezed_monolayer(n: usize, c: f64, s: u64) -> (Suspension, f64) {
    use monolayer_sd::seeding::{seed, squeeze_close_pairs, SeedOptions};
    let (cell, x) = seed(&SeedOptions::new(n, c, s)).unwrap();
    let mut rng = monolayer_sd::seeding::rng::Rng::seed_from_u64(s);
    let (x, gap, _) = squeeze_close_pairs(&cell, x, &mut rng).unwrap();
    (suspension(x, Domain::Periodic(cell), LinearFlow::quiescent(), 1.0, 1.0), gap)
}

/// The head of a scene file of `n` random spheres of radius 1 at area fraction `c` (seed `s`)
/// in a reproducing periodic cell, viscosity 1: the `[fluid]`, `[particles]` and `[domain]`
/// tables; the caller appends the rest.
pub fn random_cell_scene(n: usize, c: f64, s: u64) -> String {
    format!(
        "[fluid]\nviscosity = 1.0\n[particles]\nradius = 1.0\nrandom = {{ n = {n}, area_fraction = {c}, seed = {s} }}\n[domain]\nkind = \"reproducing\"\n"
    )
}

/// `W = BᵀB/k + shift·I` (`m × m`, row-major) with `B` of `k × m` draws of `normal`: SPD for
/// `k ≥ m` or a shift, PSD of rank `k` otherwise (the random contact matrices of the LCP tests).
pub fn random_w(mut normal: impl FnMut() -> f64, m: usize, k: usize, shift: f64) -> Vec<f64> {
    let b: Vec<f64> = (0..k * m).map(|_| normal()).collect();
    let mut w = vec![0.0; m * m];
    for r in 0..m {
        for c in 0..m {
            w[r * m + c] = (0..k).map(|t| b[t * m + r] * b[t * m + c]).sum::<f64>() / k as f64;
        }
        w[r * m + r] += shift;
    }
    w
}

/// A drive with a known complementary solution: `q = w* − Wλ*`, `λ* ⟂ w* ≥ 0` (draws of
/// `uniform` in `[0, 1)`), so the LCP is solvable even for PSD `W`; about half the contacts
/// loaded.
pub fn solvable_q(mut uniform: impl FnMut() -> f64, w: &[f64], m: usize) -> Vec<f64> {
    let mut lam = vec![0.0; m];
    let mut ws = vec![0.0; m];
    for i in 0..m {
        if uniform() < 0.5 {
            lam[i] = uniform();
        } else {
            ws[i] = uniform();
        }
    }
    (0..m).map(|r| ws[r] - (0..m).map(|c| w[r * m + c] * lam[c]).sum::<f64>()).collect()
}
