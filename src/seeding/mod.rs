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
//!   amorphous (see [`crate::structure::bond_order`]). The radius is the target one throughout, so `N` and `c` are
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
//! Layout: [`rng`] (the random stream), `rsa` and `compression` (the two methods),
//! [`lattices`] (regular hexagonal and square starts for tests). The bond-orientational order
//! that tells a random packing from a crystal is structure analysis, in [`crate::structure`]
//! (Steinhardt, Nelson & Ronchetti 1983, PRB 28, 784; the 2D ψ₆ of Nelson & Halperin 1979). The
//! torus, the cell list and the overlap check [`crate::geometry::pairs_within`] are shared
//! geometry, in [`crate::geometry`].

mod compression;
pub mod lattices;
pub mod rng;
mod rsa;

pub use rng::Rng;

use crate::error::InputError;
use crate::geometry::{pairs_within, Torus};
use crate::lattice::Lattice;
use compression::compress;
use rsa::rsa;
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
/// It is the two-body table's smallest gap ([`crate::twobody::DEFAULT_MIN_GAP`], the same
/// `10⁻⁶`), so a seeded pair never lies below what the resistance table resolves. Raise it if the
/// time integrator needs a larger minimum separation.
pub const DEFAULT_MIN_GAP: f64 = crate::twobody::DEFAULT_MIN_GAP;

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
    /// The default method for an area fraction with the default gap [`DEFAULT_MIN_GAP`]: RSA up
    /// to [`RSA_MAX_AREA_FRACTION`], compression above ([`Self::for_seeding`] with that gap).
    pub fn for_area_fraction(area_fraction: f64) -> Self {
        Self::for_seeding(area_fraction, DEFAULT_MIN_GAP)
    }

    /// The default method for area fraction `c` seeded with relative gap `min_gap`: RSA when
    /// the *effective* fraction `c(1 + min_gap)²` of the gap-widened disks is within RSA's reach
    /// (the same test [`seed`] applies to RSA), compression otherwise. A widened gap (rough
    /// spheres, [`min_gap_for_roughness`]) thus moves the choice to compression before RSA
    /// would refuse it.
    ///
    /// ```
    /// use monolayer_sd::seeding::{min_gap_for_roughness, SeedMethod};
    /// assert_eq!(SeedMethod::for_area_fraction(0.5), SeedMethod::RandomSequentialAddition);
    /// // δ = 0.01 widens the disks: c = 0.5 becomes 0.52, beyond RSA
    /// let gap = min_gap_for_roughness(Some(0.01));
    /// assert_eq!(SeedMethod::for_seeding(0.5, gap), SeedMethod::Compression);
    /// ```
    pub fn for_seeding(area_fraction: f64, min_gap: f64) -> Self {
        if within_reach(area_fraction, min_gap, RSA_MAX_AREA_FRACTION) {
            Self::RandomSequentialAddition
        } else {
            Self::Compression
        }
    }
}

/// The relative gap ([`SeedOptions::min_gap`]) a random start is seeded with: for rough
/// spheres of roughness height `δ` (radii) `1.01 δ` — centre distances `r ≥ 2a(1 + 1.01 δ)`,
/// surface gaps of at least `2.02 δ a`, so no pair starts with its asperities in contact —
/// and [`DEFAULT_MIN_GAP`] for smooth ones. Scene files and the Python module both seed with it.
pub fn min_gap_for_roughness(roughness: Option<f64>) -> f64 {
    roughness.map_or(DEFAULT_MIN_GAP, |d| 1.01 * d)
}

/// Whether area fraction `c`, widened by the relative gap `min_gap`, is within a method's
/// `limit`: `c ≤ limit` and the effective fraction `c(1 + min_gap)² ≤ limit + 0.005` (a tiny
/// gap, as the default, must not push a request at the limit over it).
fn within_reach(c: f64, min_gap: f64, limit: f64) -> bool {
    let effective = c * (1.0 + min_gap) * (1.0 + min_gap);
    c <= limit && effective <= limit + 0.005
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
    check_area_fraction(c, method, min_gap).map_err(|e| match e.what.as_str() {
        "seeding.area_fraction" => InputError::new(
            "seeding.n",
            format!("= {n} in a cell of area {:.6} gives area fraction {}", lattice.area(), e.why),
        ),
        _ => e,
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
    // The gap makes the disks effectively larger (`within_reach`).
    let effective = c * (1.0 + min_gap) * (1.0 + min_gap);
    let over = |limit: f64| !within_reach(c, min_gap, limit);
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
                 (limit {COMPRESSION_MAX_AREA_FRACTION}; monodisperse soft disks jam at ≈ 0.84); use lattices::hexagonal() \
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

/// Rough-sphere test configurations: pulls close pairs of a seeded monolayer (positions in units
/// of the radius) to one surface gap `gap` (radii) — e.g. just inside the contact band of
/// roughness `δ` — moving one sphere of each pair with centre distance below `reach` (radii)
/// along the line of centres; a move is kept only if the moved sphere stays at a gap of at least
/// `clearance` (radii) from every other sphere. Each sphere moves at most once and at most
/// `max_pairs` pairs are placed. Returns the positions and the number of pairs placed.
pub fn place_pairs_at_gap(
    lattice: &Lattice,
    mut pos: Vec<[f64; 2]>,
    gap: f64,
    reach: f64,
    clearance: f64,
    max_pairs: usize,
) -> Result<(Vec<[f64; 2]>, usize), InputError> {
    let target = 2.0 + gap;
    // a move is at most reach − target, so these neighbours cover every sphere it can meet
    let mut near = vec![Vec::new(); pos.len()];
    for (i, j, _) in pairs_within(lattice, &pos, 2.0 * reach - target + 2.0 + clearance)? {
        near[i].push(j);
        near[j].push(i);
    }
    let mut moved = vec![false; pos.len()];
    let mut placed = 0;
    for (i, j, _) in pairs_within(lattice, &pos, reach)? {
        if moved[i] || moved[j] || placed >= max_pairs {
            continue;
        }
        let d = lattice.minimum_image([pos[j][0] - pos[i][0], pos[j][1] - pos[i][1]]);
        let r = (d[0] * d[0] + d[1] * d[1]).sqrt();
        let s = target / r - 1.0;
        let trial = [pos[j][0] + s * d[0], pos[j][1] + s * d[1]];
        let clear = near[j].iter().filter(|&&k| k != i).all(|&k| {
            let e = lattice.minimum_image([trial[0] - pos[k][0], trial[1] - pos[k][1]]);
            (e[0] * e[0] + e[1] * e[1]).sqrt() >= 2.0 + clearance
        });
        if clear {
            pos[j] = trial;
            moved[i] = true;
            moved[j] = true;
            placed += 1;
        }
    }
    Ok((pos, placed))
}
