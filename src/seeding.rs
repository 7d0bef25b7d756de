//! Random and regular starting configurations of monolayers.
//!
//! A monolayer here is a set of `N` identical disks (the equatorial sections of the spheres) of
//! radius `a = 1` — all lengths are in sphere radii, as everywhere inside the library — with
//! centres in a doubly periodic cell spanned by a [`Lattice`]. The area fraction is
//! `c = N π a² / A`, `A` the cell area. Any cell works: internally positions are handled in the
//! fractional coordinates of the Gauss–Lagrange reduced basis, and neighbours are found with a
//! cell list over those fractional coordinates (every periodic image within the search radius is
//! visited, so even cells smaller than a few diameters are handled exactly). Output positions are
//! wrapped into the caller's cell `B·[0, 1)²`.
//!
//! Two random methods, both reproducible bit for bit from a `u64` seed (single-threaded, only
//! `+ − × ÷ √`, which IEEE 754 rounds identically on every platform, and the hand-written [`Rng`]):
//!
//! * [`SeedMethod::RandomSequentialAddition`] (Widom 1966; Feder 1980, J. Theor. Biol. 87, 237;
//!   Hinrichsen, Feder & Jøssang 1986, J. Stat. Phys. 44, 793): uniform random trial centres,
//!   accepted if they overlap no disk already placed. The 2D jamming limit is `c∞ ≈ 0.547`,
//!   approached only as `t^{-1/2}`, so this method is restricted to
//!   `c ≤` [`RSA_MAX_AREA_FRACTION`] `= 0.5`.
//! * [`SeedMethod::Compression`]: a force-biased swelling in the spirit of Mościński, Bargieł,
//!   Rycerz & Jacobs 1989 (Mol. Simul. 3, 201) and Zinchenko 1994 (J. Comput. Phys. 114, 298).
//!   An RSA packing of shrunken disks (`c₀ = min(0.6 c, 0.45)`) is swollen in one step to the
//!   target radius, and the overlaps this creates are removed by minimising a soft harmonic
//!   overlap energy with the FIRE algorithm (Bitzek et al. 2006, PRL 97, 170201). This is the
//!   fastest possible compression — an athermal quench, as in O'Hern, Silbert, Liu & Nagel 2003
//!   (PRE 68, 011306) — so there is no time for the disks to order: monodisperse hard disks
//!   freeze at `c ≈ 0.70–0.72` in equilibrium, yet the quenched packings at `c = 0.75` stay
//!   amorphous (see [`bond_order`]). The radius is the target one throughout, so `N` and `c` are
//!   exact by construction and no final rescaling is needed. Reaches
//!   [`COMPRESSION_MAX_AREA_FRACTION`] `= 0.8`; the soft-disk quench jams at `c_J ≈ 0.84`
//!   (O'Hern et al.), where the relaxation time diverges.
//!
//! Both methods end with no overlap at all: every pair (every periodic image included) has
//! centre distance `r ≥ 2a(1 + min_gap)`, default [`DEFAULT_MIN_GAP`]. Lubachevsky–Stillinger
//! event-driven growth (Lubachevsky & Stillinger 1990, J. Stat. Phys. 60, 561) would be the
//! alternative for the dense case. It was not chosen: it needs an event calendar and collision
//! prediction for growing disks (several times the code), and at the fast growth rates needed
//! to keep monodisperse disks from crystallising it yields the same kind of amorphous packing
//! as the quench. Each method restarts from a fresh RSA (same random stream, so still
//! reproducible) when a small cell jams; it fails with an error naming the input after
//! 20 attempts.
//!
//! Regular starts for tests: [`hexagonal`] and [`square`]. Order parameter: [`bond_order`]
//! (Steinhardt, Nelson & Ronchetti 1983, PRB 28, 784; the 2D ψ₆ of Nelson & Halperin 1979).
//! Overlap checks: [`pairs_within`].

use crate::error::InputError;
use crate::lattice::Lattice;
use std::f64::consts::PI;

/// Largest area fraction [`SeedMethod::RandomSequentialAddition`] accepts. RSA of disks jams at
/// `c∞ ≈ 0.547` (Hinrichsen, Feder & Jøssang 1986) and the approach is algebraically slow
/// (`c∞ − c(t) ∝ t^{-1/2}`, Pomeau 1980 / Swendsen 1981), so beyond 0.5 the number of rejected
/// trials explodes; use [`SeedMethod::Compression`] there.
pub const RSA_MAX_AREA_FRACTION: f64 = 0.5;

/// The RSA jamming limit of disks, `c∞ ≈ 0.547` (Hinrichsen, Feder & Jøssang 1986), quoted in
/// error messages.
pub const RSA_JAMMING_AREA_FRACTION: f64 = 0.547;

/// Largest area fraction [`SeedMethod::Compression`] accepts. The quench of soft monodisperse
/// disks jams at `c_J ≈ 0.84` (O'Hern et al. 2003), where the minimisation time diverges and
/// monodisperse packings crystallise in patches; 0.8 keeps well clear of it.
pub const COMPRESSION_MAX_AREA_FRACTION: f64 = 0.8;

/// Hexagonal close packing `π/√12 ≈ 0.9069`, the densest packing of equal disks (Thue 1910,
/// Fejes Tóth 1940): no method can exceed it.
pub const HEXAGONAL_CLOSE_PACKING: f64 = 0.906_899_682_117_108_9;

/// Default relative gap: random starts have every centre distance `r ≥ 2a(1 + 10⁻⁶)`, i.e.
/// surface gaps of at least `2·10⁻⁶ a`. This is far above the rounding of positions (≈ 10⁻¹⁶ of
/// the cell size), so it survives wrapping and unit conversion, yet small enough not to bias
/// the structure; the lubrication resistances at such gaps (∝ 1/gap, log gap) are finite.
/// Raise it if the time integrator needs a larger minimum separation.
pub const DEFAULT_MIN_GAP: f64 = 1e-6;

/// How [`seed`] generates a random configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeedMethod {
    /// Random sequential addition (Widom 1966; Feder 1980): uniform, non-overlapping, up to
    /// [`RSA_MAX_AREA_FRACTION`]. Its pair statistics are those of RSA (not equilibrium).
    RandomSequentialAddition,
    /// Fast force-biased swelling of an RSA packing with FIRE relaxation of the overlaps
    /// (Mościński et al. 1989; Zinchenko 1994): amorphous packings up to
    /// [`COMPRESSION_MAX_AREA_FRACTION`].
    Compression,
}

impl SeedMethod {
    /// The default method for an area fraction: RSA up to [`RSA_MAX_AREA_FRACTION`],
    /// compression above.
    pub fn for_area_fraction(area_fraction: f64) -> Self {
        if area_fraction <= RSA_MAX_AREA_FRACTION {
            Self::RandomSequentialAddition
        } else {
            Self::Compression
        }
    }
}

/// What [`seed`] should make: `n` disks of radius 1 at area fraction `c = nπ/A` in a
/// rectangular cell of aspect ratio `aspect = L_x/L_y`, from the random stream `seed`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeedOptions {
    /// Number of disks `N ≥ 1`.
    pub n: usize,
    /// Area fraction `c = Nπa²/A`, `0 < c ≤` the method's limit.
    pub area_fraction: f64,
    /// Seed of the random stream; equal seeds (and options) give bit-identical output.
    pub seed: u64,
    /// The generation method.
    pub method: SeedMethod,
    /// Cell aspect ratio `L_x/L_y > 0` (1: square cell).
    pub aspect: f64,
    /// Relative gap: every pair ends at `r ≥ 2a(1 + min_gap)`; `0 ≤ min_gap < 0.1`.
    pub min_gap: f64,
}

impl SeedOptions {
    /// Options with a square cell, [`DEFAULT_MIN_GAP`] and the method
    /// [`SeedMethod::for_area_fraction`] picks.
    pub fn new(n: usize, area_fraction: f64, seed: u64) -> Self {
        Self {
            n,
            area_fraction,
            seed,
            method: SeedMethod::for_area_fraction(area_fraction),
            aspect: 1.0,
            min_gap: DEFAULT_MIN_GAP,
        }
    }
}

/// A random non-overlapping monolayer: the rectangular cell (`L_x = √(A·aspect)`,
/// `L_y = A/L_x`, `A = Nπ/c`, lengths in radii) and the `N` centres inside it.
///
/// The positions come out in a spatially sorted order (cell by cell of an internal cell list),
/// which keeps neighbours close in memory for later cell-list codes.
///
/// Fails (naming the `seeding.*` field) for `n = 0`, non-finite input, `c ≤ 0`, `c` beyond the
/// method's reach (RSA: 0.5; compression: 0.8; nothing beyond π/√12), a cell so thin that a
/// disk would overlap its own periodic image, or when the method does not finish (RSA stuck
/// close to jamming in a tiny cell).
pub fn seed(opts: &SeedOptions) -> Result<(Lattice, Vec<[f64; 2]>), InputError> {
    if opts.n == 0 {
        return Err(InputError::new("seeding.n", "is 0; a monolayer needs at least one sphere"));
    }
    check_area_fraction(opts.area_fraction, opts.method, opts.min_gap)?;
    if !opts.aspect.is_finite() || opts.aspect <= 0.0 {
        return Err(InputError::new(
            "seeding.aspect",
            format!("= {} must be a finite positive cell aspect ratio L_x/L_y", opts.aspect),
        ));
    }
    let area = opts.n as f64 * PI / opts.area_fraction;
    let lx = (area * opts.aspect).sqrt();
    let ly = area / lx;
    let lattice = Lattice::new([lx, 0.0], [0.0, ly]).map_err(|e| InputError::new("seeding.aspect", e.why))?;
    if lx.min(ly) < 2.0 * (1.0 + opts.min_gap) {
        return Err(InputError::new(
            "seeding.aspect",
            format!(
                "= {} makes the cell {lx:.4} × {ly:.4} radii: thinner than a diameter, so a sphere would overlap \
                 its own periodic image; use more spheres or an aspect ratio closer to 1",
                opts.aspect
            ),
        ));
    }
    let positions = generate(&lattice, opts.n, opts.seed, opts.method, opts.min_gap, "seeding.area_fraction")?;
    Ok((lattice, positions))
}

/// A random non-overlapping monolayer of `n` disks of radius 1 in a given cell (any
/// [`Lattice`], lengths in radii); the area fraction `c = nπ/A` follows from `n` and the cell.
/// Same methods, reproducibility and guarantees as [`seed`]; the positions are wrapped into
/// `B·[0, 1)²` of the given basis.
pub fn seed_in(
    lattice: &Lattice,
    n: usize,
    seed: u64,
    method: SeedMethod,
    min_gap: f64,
) -> Result<Vec<[f64; 2]>, InputError> {
    if n == 0 {
        return Err(InputError::new("seeding.n", "is 0; a monolayer needs at least one sphere"));
    }
    let c = n as f64 * PI / lattice.area();
    check_area_fraction(c, method, min_gap).map_err(|e| {
        InputError::new(
            "seeding.n",
            format!("= {n} in a cell of area {:.6} gives area fraction {}", lattice.area(), e.why),
        )
    })?;
    if lattice.shortest_vector() < 2.0 * (1.0 + min_gap) {
        return Err(InputError::new(
            "seeding.lattice",
            format!(
                "has a lattice vector of length {:.6} < one diameter (2 radii): a sphere would overlap its own \
                 periodic image",
                lattice.shortest_vector()
            ),
        ));
    }
    generate(lattice, n, seed, method, min_gap, "seeding.n")
}

fn check_area_fraction(c: f64, method: SeedMethod, min_gap: f64) -> Result<(), InputError> {
    if !min_gap.is_finite() || !(0.0..0.1).contains(&min_gap) {
        return Err(InputError::new(
            "seeding.min_gap",
            format!("= {min_gap} must be finite with 0 ≤ min_gap < 0.1 (relative to the diameter)"),
        ));
    }
    let what = "seeding.area_fraction";
    if !c.is_finite() || c <= 0.0 {
        return Err(InputError::new(what, format!("= {c} must be a finite positive area fraction Nπa²/A")));
    }
    if c >= HEXAGONAL_CLOSE_PACKING {
        return Err(InputError::new(
            what,
            format!(
                "= {c} is at or beyond hexagonal close packing π/√12 ≈ 0.9069: equal disks cannot be packed denser"
            ),
        ));
    }
    // The gap makes the disks effectively larger; a tiny gap (the default) may not push a
    // request at the limit over it, so the effective fraction gets a tolerance of 0.005.
    let effective = c * (1.0 + min_gap) * (1.0 + min_gap);
    let over = |limit: f64| c > limit || effective > limit + 0.005;
    let gap_note =
        if min_gap > 0.0 { format!(" (with min_gap = {min_gap}: effectively {effective:.6})") } else { String::new() };
    match method {
        SeedMethod::RandomSequentialAddition if over(RSA_MAX_AREA_FRACTION) => Err(InputError::new(
            what,
            format!(
                "= {c}{gap_note} is beyond what random sequential addition can reach: it jams at ≈ \
                 {RSA_JAMMING_AREA_FRACTION} in 2D and becomes impractically slow above {RSA_MAX_AREA_FRACTION}; use \
                 SeedMethod::Compression (method = \"compression\") for denser random packings"
            ),
        )),
        SeedMethod::Compression if over(COMPRESSION_MAX_AREA_FRACTION) => Err(InputError::new(
            what,
            format!(
                "= {c}{gap_note} is beyond what the compression can reach without jamming or crystallising \
                 (limit {COMPRESSION_MAX_AREA_FRACTION}; monodisperse soft disks jam at ≈ 0.84); use hexagonal() \
                 for a crystalline start at this density"
            ),
        )),
        _ => Ok(()),
    }
}

/// Shared driver: validated inputs, returns positions wrapped in the caller's cell.
fn generate(
    lattice: &Lattice,
    n: usize,
    seed: u64,
    method: SeedMethod,
    min_gap: f64,
    what: &str,
) -> Result<Vec<[f64; 2]>, InputError> {
    if n > u32::MAX as usize {
        return Err(InputError::new("seeding.n", format!("= {n} is more than 2³² − 1 spheres")));
    }
    let torus = Torus::new(lattice);
    // contact distance with a margin far above rounding of positions of size ~ the cell
    let size = torus.diameter();
    let sigma = 2.0 * (1.0 + min_gap) + 1e-12 * (1.0 + size);
    let mut rng = Rng::seed_from_u64(seed);
    let frac = match method {
        SeedMethod::RandomSequentialAddition => rsa(&torus, n, sigma, &mut rng, what)?,
        SeedMethod::Compression => compress(&torus, n, sigma, &mut rng, what)?,
    };
    Ok(frac.iter().map(|&s| lattice.wrap(torus.cart(s))).collect())
}

// ---------------------------------------------------------------------------------------------
// Random numbers

/// xoshiro256** (Blackman & Vigna 2018, ACM TOMS 47, 36), seeded through SplitMix64 (Steele,
/// Lea & Flood 2014), as their authors recommend.
///
/// Written by hand on purpose: it is twenty lines, so a dependency is not worth it, and a
/// generator that is part of this crate cannot change its stream between crate versions or
/// platforms — a seed in a scene file keeps meaning the same configuration forever. Not
/// cryptographic.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rng {
    s: [u64; 4],
}

/// One step of SplitMix64: advances `state` and returns the next output.
pub fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl Rng {
    /// A generator whose 256-bit state is four SplitMix64 outputs from `seed`.
    pub fn seed_from_u64(seed: u64) -> Self {
        let mut sm = seed;
        Self { s: [splitmix64(&mut sm), splitmix64(&mut sm), splitmix64(&mut sm), splitmix64(&mut sm)] }
    }

    /// A generator with the given raw state (not all zero; an all-zero state is replaced by
    /// the SplitMix64 seeding of 0).
    pub fn from_state(s: [u64; 4]) -> Self {
        if s == [0; 4] {
            Self::seed_from_u64(0)
        } else {
            Self { s }
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// A uniform double in `[0, 1)` (the top 53 bits).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

// ---------------------------------------------------------------------------------------------
// Geometry: the reduced cell and a cell list in its fractional coordinates

/// The reduced basis of the periodic cell, with its inverse.
struct Torus {
    b1: [f64; 2],
    b2: [f64; 2],
    /// rows of B⁻¹
    inv: [[f64; 2]; 2],
    /// distances between opposite sides of the cell: A/|b2| (across the b1 direction), A/|b1|
    widths: [f64; 2],
}

impl Torus {
    fn new(lattice: &Lattice) -> Self {
        let (b1, b2) = lattice.reduced().basis();
        let det = b1[0] * b2[1] - b1[1] * b2[0];
        let inv = [[b2[1] / det, -b2[0] / det], [-b1[1] / det, b1[0] / det]];
        let area = det.abs();
        let widths = [area / norm(b2), area / norm(b1)];
        Self { b1, b2, inv, widths }
    }

    fn area(&self) -> f64 {
        (self.b1[0] * self.b2[1] - self.b1[1] * self.b2[0]).abs()
    }

    /// An upper bound on the size of the cell (|b1| + |b2|).
    fn diameter(&self) -> f64 {
        norm(self.b1) + norm(self.b2)
    }

    fn cart(&self, s: [f64; 2]) -> [f64; 2] {
        [self.b1[0] * s[0] + self.b2[0] * s[1], self.b1[1] * s[0] + self.b2[1] * s[1]]
    }

    /// Fractional coordinates of `x`, wrapped into `[0, 1)²`.
    fn frac_wrapped(&self, x: [f64; 2]) -> [f64; 2] {
        let s = [self.inv[0][0] * x[0] + self.inv[0][1] * x[1], self.inv[1][0] * x[0] + self.inv[1][1] * x[1]];
        [wrap01(s[0]), wrap01(s[1])]
    }
}

/// Euclidean norm as `√(x² + y²)`: bit-identical on every platform, unlike libm's `hypot`.
fn norm(v: [f64; 2]) -> f64 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

fn wrap01(s: f64) -> f64 {
    let w = s - s.floor();
    // s slightly negative can round to exactly 1.0
    if w >= 1.0 {
        0.0
    } else {
        w
    }
}

const NONE: usize = usize::MAX;

/// A cell list over fractional coordinates `[0, 1)²` of a [`Torus`], built for a search radius
/// `rc`: points closer than `rc` (any image) are at most `reach` cells apart along each axis.
/// Linked lists (`head`/`next`) so that points can be added one at a time (RSA).
struct Grid {
    dims: [usize; 2],
    reach: [i64; 2],
    head: Vec<usize>,
    next: Vec<usize>,
}

impl Grid {
    fn new(torus: &Torus, rc: f64, n_expected: usize) -> Self {
        // cells at least rc (a hair more, against rounding at the cell boundaries) across
        let mut dims = [0usize; 2];
        for (d, w) in dims.iter_mut().zip(torus.widths) {
            *d = ((w / (rc * (1.0 + 1e-9))).floor() as usize).clamp(1, 1 << 15);
        }
        // not many more cells than points (dilute systems)
        let cap = 4 * n_expected + 64;
        if dims[0] * dims[1] > cap {
            let f = ((dims[0] * dims[1]) as f64 / cap as f64).sqrt();
            for d in dims.iter_mut() {
                *d = ((*d as f64 / f).floor() as usize).max(1);
            }
        }
        let mut reach = [1i64; 2];
        for k in 0..2 {
            let cell = torus.widths[k] / dims[k] as f64;
            reach[k] = ((rc / cell) * (1.0 + 1e-9)).ceil().max(1.0) as i64;
        }
        Self { dims, reach, head: vec![NONE; dims[0] * dims[1]], next: Vec::with_capacity(n_expected) }
    }

    fn coords(&self, s: [f64; 2]) -> [i64; 2] {
        [
            ((s[0] * self.dims[0] as f64) as i64).min(self.dims[0] as i64 - 1),
            ((s[1] * self.dims[1] as f64) as i64).min(self.dims[1] as i64 - 1),
        ]
    }

    /// Adds point `j` (which must be the next index, `j == next.len()`) at `s`.
    fn insert(&mut self, j: usize, s: [f64; 2]) {
        debug_assert_eq!(j, self.next.len());
        let c = self.coords(s);
        let cell = c[0] as usize * self.dims[1] + c[1] as usize;
        self.next.push(self.head[cell]);
        self.head[cell] = j;
    }

    fn build(torus: &Torus, frac: &[[f64; 2]], rc: f64) -> Self {
        let mut g = Self::new(torus, rc, frac.len());
        for (j, &s) in frac.iter().enumerate() {
            g.insert(j, s);
        }
        g
    }

    /// The stored points reordered cell by cell (row-major), a cheap space-filling order that
    /// keeps neighbours close in memory.
    fn spatial_order(&self, frac: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let mut out = Vec::with_capacity(frac.len());
        for &h in &self.head {
            let mut j = h;
            while j != NONE {
                out.push(frac[j]);
                j = self.next[j];
            }
        }
        out
    }

    /// Calls `f(j, d, k)` for every stored point `j` and image shift `k ∈ Z²` with
    /// `d = B(s_j + k − s)`, `|d| < rc`. Stops early (returning true) when `f` returns true.
    fn visit(
        &self,
        torus: &Torus,
        frac: &[[f64; 2]],
        s: [f64; 2],
        rc: f64,
        mut f: impl FnMut(usize, [f64; 2], [i64; 2]) -> bool,
    ) -> bool {
        let c = self.coords(s);
        let rc2 = rc * rc;
        let (n0, n1) = (self.dims[0] as i64, self.dims[1] as i64);
        for d0 in -self.reach[0]..=self.reach[0] {
            let raw0 = c[0] + d0;
            let (w0, k0) = (raw0.rem_euclid(n0), raw0.div_euclid(n0));
            for d1 in -self.reach[1]..=self.reach[1] {
                let raw1 = c[1] + d1;
                let (w1, k1) = (raw1.rem_euclid(n1), raw1.div_euclid(n1));
                let mut j = self.head[(w0 * n1 + w1) as usize];
                while j != NONE {
                    let sj = frac[j];
                    let d = torus.cart([sj[0] + k0 as f64 - s[0], sj[1] + k1 as f64 - s[1]]);
                    if d[0] * d[0] + d[1] * d[1] < rc2 && f(j, d, [k0, k1]) {
                        return true;
                    }
                    j = self.next[j];
                }
            }
        }
        false
    }
}

// ---------------------------------------------------------------------------------------------
// Random sequential addition

/// Independent restarts (continuing the same random stream, so still reproducible) before RSA
/// or the compression gives up: small periodic cells jam at lower density than large ones, so
/// an occasional attempt gets stuck (≈ 5 % of RSA runs with N = 5–20 at c = 0.5).
const RESTARTS: usize = 20;

/// RSA of `n` disks with exclusion (centre-to-centre) distance `sigma`; fractional coordinates
/// of the reduced cell, sorted by cell-list cell (spatial order, for cache locality later).
fn rsa(torus: &Torus, n: usize, sigma: f64, rng: &mut Rng, what: &str) -> Result<Vec<[f64; 2]>, InputError> {
    // At c = 0.5 a large system needs ≈ 52 trials per disk (measured, N = 10⁴–10⁵); a budget
    // of 500 per disk plus a floor for tiny cells is only exhausted when the packing is jammed.
    let budget = 500 * n as u64 + 100_000;
    let mut best = 0;
    for _ in 0..RESTARTS {
        match rsa_once(torus, n, sigma, rng, budget) {
            Ok(frac) => return Ok(frac),
            Err(placed) => best = best.max(placed),
        }
    }
    let c = best as f64 * PI * sigma * sigma / 4.0 / torus.area();
    Err(InputError::new(
        what,
        format!(
            "random sequential addition got stuck {RESTARTS} times, at best after {best} of {n} spheres (area              fraction {c:.4}, {budget} trials each): the cell is too small or too full to reach the target by RSA              (it jams at ≈ {RSA_JAMMING_AREA_FRACTION}, small cells earlier); use SeedMethod::Compression, another              seed, or more spheres"
        ),
    ))
}

/// One RSA attempt; `Err(placed)` when the trial budget runs out.
fn rsa_once(torus: &Torus, n: usize, sigma: f64, rng: &mut Rng, budget: u64) -> Result<Vec<[f64; 2]>, usize> {
    let mut frac: Vec<[f64; 2]> = Vec::with_capacity(n);
    let mut grid = Grid::new(torus, sigma, n);
    let mut trials = 0u64;
    while frac.len() < n {
        trials += 1;
        if trials > budget {
            return Err(frac.len());
        }
        let s = [rng.uniform(), rng.uniform()];
        if !grid.visit(torus, &frac, s, sigma, |_, _, _| true) {
            grid.insert(frac.len(), s);
            frac.push(s);
        }
    }
    Ok(grid.spatial_order(&frac))
}

// ---------------------------------------------------------------------------------------------
// Compression: swell an RSA packing to the target radius, remove overlaps by FIRE

/// Relative over-size of the disks in the relaxation energy: the soft disks have contact
/// distance `sigma·(1 + RELAX_MARGIN)`, so the minimiser (which only approaches zero overlap
/// exponentially) passes `r ≥ sigma` for every pair in finite time.
const RELAX_MARGIN: f64 = 2e-3;
/// Verlet skin (radii).
const SKIN: f64 = 0.4;
/// Iteration budget of one minimisation (measured: 110–140 iterations at c = 0.75 and 280 at
/// c = 0.8 for N = 10³–10⁵).
const MAX_ITERATIONS: usize = 20_000;

enum Relaxed {
    /// Every pair has `r ≥ sigma`.
    Done,
    /// A force-balanced state with overlaps left (jammed).
    Jammed,
    OutOfIterations,
}

fn compress(torus: &Torus, n: usize, sigma: f64, rng: &mut Rng, what: &str) -> Result<Vec<[f64; 2]>, InputError> {
    // effective area fraction of disks of diameter sigma, and that of the RSA start
    let c = n as f64 * PI * sigma * sigma / 4.0 / torus.area();
    let c0 = (0.6 * c).min(0.45);
    let mut jammed = 0;
    for _ in 0..RESTARTS {
        let frac = rsa(torus, n, sigma * (c0 / c).sqrt(), rng, what)?;
        let mut x: Vec<[f64; 2]> = frac.iter().map(|&s| torus.cart(s)).collect();
        match relax(torus, &mut x, sigma) {
            Relaxed::Done => return Ok(x.iter().map(|&p| torus.frac_wrapped(p)).collect()),
            Relaxed::Jammed => jammed += 1,
            Relaxed::OutOfIterations => {}
        }
    }
    let why = if jammed > 0 {
        format!("{jammed} of them jammed with overlaps left: the cell is too small for {n} spheres at this density")
    } else {
        format!("none finished within {MAX_ITERATIONS} iterations: the target is too close to jamming")
    };
    Err(InputError::new(
        what,
        format!(
            "the compression to area fraction {:.4} failed in {RESTARTS} attempts; {why} (equal disks jam at ≈ 0.84 \
             in large cells, small periodic cells earlier, and some small cells have no packing at this density at \
             all); use more spheres or a lower area fraction",
            n as f64 * PI / torus.area()
        ),
    ))
}

/// A pair `(i, j)` of the Verlet list with the image shift: `d = x_j − x_i + shift`.
struct ListPair {
    i: u32,
    j: u32,
    shift: [f64; 2],
}

/// Wraps `x` into the reduced cell and lists all pairs closer than `rl`.
fn verlet_list(torus: &Torus, x: &mut [[f64; 2]], rl: f64) -> Vec<ListPair> {
    let frac: Vec<[f64; 2]> = x.iter().map(|&p| torus.frac_wrapped(p)).collect();
    for (p, &s) in x.iter_mut().zip(&frac) {
        *p = torus.cart(s);
    }
    let grid = Grid::build(torus, &frac, rl);
    let mut pairs = Vec::with_capacity(4 * x.len());
    for (i, &s) in frac.iter().enumerate() {
        grid.visit(torus, &frac, s, rl, |j, _, k| {
            if j > i {
                let shift = torus.cart([k[0] as f64, k[1] as f64]);
                pairs.push(ListPair { i: i as u32, j: j as u32, shift });
            }
            false
        });
    }
    pairs
}

/// FIRE minimisation of `U = ½ Σ (σ_r − r)²` over overlapping pairs, `σ_r = sigma(1 + margin)`,
/// until every pair has `r ≥ sigma`. Unit masses and stiffness; standard FIRE parameters
/// (Bitzek et al. 2006) with `Δt_max = 0.3` (stable: ω_max ≲ √(2z) ≈ 3.5) and a per-step
/// displacement cap of a tenth of the skin.
fn relax(torus: &Torus, x: &mut [[f64; 2]], sigma: f64) -> Relaxed {
    let n = x.len();
    let sr = sigma * (1.0 + RELAX_MARGIN);
    let rl = sr + SKIN;
    let mut pairs = verlet_list(torus, x, rl);
    let mut xref = x.to_vec();
    let mut v = vec![[0.0f64; 2]; n];
    let mut f = vec![[0.0f64; 2]; n];
    let (dt_max, n_min, f_inc, f_dec, alpha0, f_alpha) = (0.3, 5usize, 1.1, 0.5, 0.1, 0.99);
    let mut dt: f64 = 0.05;
    let mut alpha = alpha0;
    let mut since_neg = 0usize;
    let step_cap = 0.1 * SKIN;
    let sigma2 = sigma * sigma;
    for _ in 0..MAX_ITERATIONS {
        // forces, and whether any pair is still closer than sigma
        f.iter_mut().for_each(|fi| *fi = [0.0, 0.0]);
        let mut done = true;
        for p in &pairs {
            let (i, j) = (p.i as usize, p.j as usize);
            let d = [x[j][0] - x[i][0] + p.shift[0], x[j][1] - x[i][1] + p.shift[1]];
            let r2 = d[0] * d[0] + d[1] * d[1];
            if r2 < sr * sr {
                if r2 < sigma2 {
                    done = false;
                }
                let r = r2.sqrt();
                let g = (sr - r) / r;
                f[i][0] -= g * d[0];
                f[i][1] -= g * d[1];
                f[j][0] += g * d[0];
                f[j][1] += g * d[1];
            }
        }
        if done {
            return Relaxed::Done;
        }
        // FIRE velocity mixing
        let (mut pw, mut vv, mut ff) = (0.0, 0.0, 0.0);
        for (vi, fi) in v.iter().zip(&f) {
            pw += vi[0] * fi[0] + vi[1] * fi[1];
            vv += vi[0] * vi[0] + vi[1] * vi[1];
            ff += fi[0] * fi[0] + fi[1] * fi[1];
        }
        // overlaps of ~ margin·sigma left yet (almost) no net force: a jammed state
        if ff < 1e-20 * n as f64 {
            return Relaxed::Jammed;
        }
        if pw > 0.0 {
            let scale = if ff > 0.0 { alpha * (vv / ff).sqrt() } else { 0.0 };
            for (vi, fi) in v.iter_mut().zip(&f) {
                vi[0] = (1.0 - alpha) * vi[0] + scale * fi[0];
                vi[1] = (1.0 - alpha) * vi[1] + scale * fi[1];
            }
            since_neg += 1;
            if since_neg > n_min {
                dt = (dt * f_inc).min(dt_max);
                alpha *= f_alpha;
            }
        } else {
            v.iter_mut().for_each(|vi| *vi = [0.0, 0.0]);
            dt *= f_dec;
            alpha = alpha0;
            since_neg = 0;
        }
        // semi-implicit Euler step with a displacement cap
        let mut max_disp2: f64 = 0.0;
        for ((xi, vi), (fi, ri)) in x.iter_mut().zip(v.iter_mut()).zip(f.iter().zip(&xref)) {
            vi[0] += dt * fi[0];
            vi[1] += dt * fi[1];
            let mut step = [dt * vi[0], dt * vi[1]];
            let s2 = step[0] * step[0] + step[1] * step[1];
            if s2 > step_cap * step_cap {
                let k = step_cap / s2.sqrt();
                step = [step[0] * k, step[1] * k];
            }
            xi[0] += step[0];
            xi[1] += step[1];
            let u = [xi[0] - ri[0], xi[1] - ri[1]];
            max_disp2 = max_disp2.max(u[0] * u[0] + u[1] * u[1]);
        }
        if max_disp2 > 0.25 * SKIN * SKIN {
            pairs = verlet_list(torus, x, rl);
            xref.copy_from_slice(x);
        }
    }
    Relaxed::OutOfIterations
}

// ---------------------------------------------------------------------------------------------
// Regular starts

/// A hexagonal (triangular) arrangement of `nx × ny` disks of radius 1 at area fraction `c`,
/// with the rectangular cell that fits it: nearest-neighbour distance
/// `d = √(2π/(√3 c))` (lengths in radii), rows along x spaced `d√3/2`, cell `nx·d × ny·d√3/2`.
/// `ny` must be even for the rows to be periodic. `0 < c ≤ π/√12` (touching disks at close
/// packing). Its bond-orientational order is ψ₆ = 1 exactly.
pub fn hexagonal(nx: usize, ny: usize, area_fraction: f64) -> Result<(Lattice, Vec<[f64; 2]>), InputError> {
    if nx == 0 || ny == 0 || ny % 2 == 1 {
        return Err(InputError::new(
            "seeding.hexagonal",
            format!("needs nx ≥ 1 and an even ny ≥ 2 (rows alternate their offset), got nx = {nx}, ny = {ny}"),
        ));
    }
    regular_check(area_fraction, HEXAGONAL_CLOSE_PACKING, "hexagonal close packing π/√12")?;
    let d = (2.0 * PI / (3f64.sqrt() * area_fraction)).sqrt();
    let h = d * 3f64.sqrt() / 2.0;
    let lattice = Lattice::new([nx as f64 * d, 0.0], [0.0, ny as f64 * h])?;
    let mut out = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            out.push([(i as f64 + 0.25 + 0.5 * (j % 2) as f64) * d, (j as f64 + 0.5) * h]);
        }
    }
    Ok((lattice, out))
}

/// A square arrangement of `nx × ny` disks of radius 1 at area fraction `c`, lattice spacing
/// `d = √(π/c)` (radii), in the `nx·d × ny·d` cell that fits it; `0 < c ≤ π/4` (touching at
/// π/4). Its ψ₆ is 0 (four bonds at right angles cancel).
pub fn square(nx: usize, ny: usize, area_fraction: f64) -> Result<(Lattice, Vec<[f64; 2]>), InputError> {
    if nx == 0 || ny == 0 {
        return Err(InputError::new("seeding.square", format!("needs nx, ny ≥ 1, got nx = {nx}, ny = {ny}")));
    }
    regular_check(area_fraction, PI / 4.0, "square close packing π/4")?;
    let d = (PI / area_fraction).sqrt();
    let lattice = Lattice::new([nx as f64 * d, 0.0], [0.0, ny as f64 * d])?;
    let mut out = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            out.push([(i as f64 + 0.5) * d, (j as f64 + 0.5) * d]);
        }
    }
    Ok((lattice, out))
}

fn regular_check(c: f64, max: f64, name: &str) -> Result<(), InputError> {
    if !c.is_finite() || c <= 0.0 || c > max * (1.0 + 1e-12) {
        return Err(InputError::new(
            "seeding.area_fraction",
            format!("= {c} must be finite with 0 < c ≤ {name} ≈ {max:.6} for this lattice"),
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Analysis: pairs and bond-orientational order

fn check_positions(positions: &[[f64; 2]]) -> Result<(), InputError> {
    if positions.is_empty() {
        return Err(InputError::new("particles.positions", "is empty"));
    }
    if let Some(i) = positions.iter().position(|p| !p[0].is_finite() || !p[1].is_finite()) {
        return Err(InputError::new(format!("particles.positions[{i}]"), "has a non-finite coordinate"));
    }
    Ok(())
}

fn check_radius(r: f64, what: &str) -> Result<(), InputError> {
    if !r.is_finite() || r <= 0.0 {
        return Err(InputError::new(what, format!("= {r} must be a finite positive distance")));
    }
    Ok(())
}

/// All pairs `(i, j, r)`, `i < j`, whose centres are closer than `distance` (radii) in some
/// periodic image; a pair close in several images is listed once per image. Self-images
/// (a disk and its own copy) are not listed: compare `distance` with
/// [`Lattice::shortest_vector`] for those. Cell list, `O(N)` for bounded density. With
/// `distance = 2(1 + min_gap)` this is the overlap check of the seeds.
pub fn pairs_within(
    lattice: &Lattice,
    positions: &[[f64; 2]],
    distance: f64,
) -> Result<Vec<(usize, usize, f64)>, InputError> {
    check_positions(positions)?;
    check_radius(distance, "distance")?;
    let torus = Torus::new(lattice);
    let frac: Vec<[f64; 2]> = positions.iter().map(|&p| torus.frac_wrapped(p)).collect();
    let grid = Grid::build(&torus, &frac, distance);
    let mut out = Vec::new();
    for (i, &s) in frac.iter().enumerate() {
        grid.visit(&torus, &frac, s, distance, |j, d, _| {
            if j > i {
                out.push((i, j, norm(d)));
            }
            false
        });
    }
    Ok(out)
}

/// A hard case for the solvers: pulls the close pairs (gap < 0.05, positions in units of the
/// radius) of a seeded monolayer to gaps log-uniform in
/// `[1e-6, 1e-2]` a, moving one sphere of each pair along the line of centres, a move kept only
/// if it overlaps nothing. Returns the positions, the smallest gap and how many gaps are below
/// `1e-4` a.
pub fn squeeze_close_pairs(
    lattice: &Lattice,
    mut pos: Vec<[f64; 2]>,
    rng: &mut Rng,
) -> Result<(Vec<[f64; 2]>, f64, usize), InputError> {
    let mut pairs = pairs_within(lattice, &pos, 2.05)?;
    pairs.sort_by(|a, b| a.2.total_cmp(&b.2));
    let mut moved = vec![false; pos.len()];
    for (i, j, _) in pairs {
        if moved[i] || moved[j] {
            continue;
        }
        let d = lattice.minimum_image([pos[j][0] - pos[i][0], pos[j][1] - pos[i][1]]);
        let r = (d[0] * d[0] + d[1] * d[1]).sqrt();
        let gap = 10f64.powf(-6.0 + 4.0 * rng.uniform());
        let s = (2.0 + gap) / r - 1.0;
        let trial = [pos[j][0] + s * d[0], pos[j][1] + s * d[1]];
        let clear = (0..pos.len()).filter(|&k| k != j).all(|k| {
            let e = lattice.minimum_image([trial[0] - pos[k][0], trial[1] - pos[k][1]]);
            let rk = (e[0] * e[0] + e[1] * e[1]).sqrt();
            rk >= 2.0 + if k == i { 0.5 * gap } else { 1e-6 }
        });
        if clear {
            pos[j] = trial;
            moved[i] = true;
            moved[j] = true;
        }
    }
    let gaps: Vec<f64> = pairs_within(lattice, &pos, 2.05)?.iter().map(|p| p.2 - 2.0).collect();
    let smallest = gaps.iter().copied().fold(f64::INFINITY, f64::min);
    Ok((pos, smallest, gaps.iter().filter(|g| **g < 1e-4).count()))
}

/// The local six-fold bond-orientational order of one disk (Nelson & Halperin 1979;
/// Steinhardt, Nelson & Ronchetti 1983): `ψ₆ⱼ = (1/n_j) Σ_k e^{6iθ_jk}` over its `n_j`
/// neighbours, `θ_jk` the angle of the bond to neighbour `k`; 0 when it has none.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalOrder {
    /// `ψ₆ⱼ` as `[re, im]`.
    pub psi6: [f64; 2],
    /// Number of neighbours `n_j` (distance-based; every periodic image counts).
    pub neighbours: usize,
}

/// Summary of six-fold bond-orientational order (Steinhardt, Nelson & Ronchetti 1983).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BondOrder {
    /// Global order `|(1/N) Σⱼ ψ₆ⱼ|`: 1 for a single hexagonal crystal, `O(N^{-1/2})` without
    /// long-range orientational order (liquid, amorphous or polycrystalline packing).
    pub global: f64,
    /// Mean local order `(1/N) Σⱼ |ψ₆ⱼ|`: 1 for a perfect hexagonal lattice, 0 for a square
    /// one, ≈ 0.4–0.6 in dense amorphous packings of disks, rising towards 0.8–1 in
    /// crystallites.
    pub mean_local: f64,
    /// Mean number of neighbours within the cutoff.
    pub mean_neighbours: f64,
    /// The neighbour cutoff used (radii).
    pub cutoff: f64,
}

/// The default neighbour cutoff for [`bond_order`]: `1.3 d_hex`, where
/// `d_hex = √(2π/(√3 c))` is the spacing of the hexagonal lattice at the same area fraction.
/// It lies between the first (`d_hex`) and second (`√3 d_hex`) hexagonal shells, and at
/// `c ≈ 0.75` (`≈ 2.86` radii) near the first minimum of `g(r)` of dense disk packings
/// (≈ 1.4 diameters); it scales with density so dilute systems are treated alike.
pub fn default_bond_cutoff(area_fraction: f64) -> f64 {
    1.3 * (2.0 * PI / (3f64.sqrt() * area_fraction)).sqrt()
}

/// Local ψ₆ of every disk, with distance-based neighbours: all centres (every periodic image)
/// within `cutoff` radii. Distance-based rather than Voronoi neighbours: no tessellation is
/// needed, and for the perfect lattices and the dense packings here the two agree closely. The
/// bond phase `e^{6iθ}` is computed as `((dx + i dy)/r)⁶` without trigonometric functions.
pub fn local_bond_order(lattice: &Lattice, positions: &[[f64; 2]], cutoff: f64) -> Result<Vec<LocalOrder>, InputError> {
    check_positions(positions)?;
    check_radius(cutoff, "cutoff")?;
    let torus = Torus::new(lattice);
    let frac: Vec<[f64; 2]> = positions.iter().map(|&p| torus.frac_wrapped(p)).collect();
    let grid = Grid::build(&torus, &frac, cutoff);
    let mut out = Vec::with_capacity(positions.len());
    for (i, &s) in frac.iter().enumerate() {
        let (mut re, mut im, mut count) = (0.0, 0.0, 0usize);
        grid.visit(&torus, &frac, s, cutoff, |j, d, k| {
            if j == i && k == [0, 0] {
                return false;
            }
            let r = norm(d);
            if r > 0.0 {
                let (a, b) = (d[0] / r, d[1] / r);
                let (a2, b2) = (a * a - b * b, 2.0 * a * b);
                let (a3, b3) = (a2 * a - b2 * b, a2 * b + b2 * a);
                re += a3 * a3 - b3 * b3;
                im += 2.0 * a3 * b3;
                count += 1;
            }
            false
        });
        let psi6 = if count > 0 { [re / count as f64, im / count as f64] } else { [0.0, 0.0] };
        out.push(LocalOrder { psi6, neighbours: count });
    }
    Ok(out)
}

/// Global and mean local six-fold bond-orientational order (see [`BondOrder`]) with
/// [`default_bond_cutoff`] at the configuration's area fraction `Nπ/A`.
pub fn bond_order(lattice: &Lattice, positions: &[[f64; 2]]) -> Result<BondOrder, InputError> {
    let c = positions.len() as f64 * PI / lattice.area();
    bond_order_with_cutoff(lattice, positions, default_bond_cutoff(c))
}

/// As [`bond_order`] with an explicit neighbour cutoff (radii).
pub fn bond_order_with_cutoff(lattice: &Lattice, positions: &[[f64; 2]], cutoff: f64) -> Result<BondOrder, InputError> {
    let local = local_bond_order(lattice, positions, cutoff)?;
    let n = local.len() as f64;
    let (mut re, mut im, mut mean, mut nb) = (0.0, 0.0, 0.0, 0.0);
    for l in &local {
        re += l.psi6[0];
        im += l.psi6[1];
        mean += norm(l.psi6);
        nb += l.neighbours as f64;
    }
    Ok(BondOrder { global: norm([re / n, im / n]), mean_local: mean / n, mean_neighbours: nb / n, cutoff })
}
