//! Matrix-free far-field mobility `M∞` of a doubly periodic monolayer: real-space neighbour pairs
//! plus the particle-mesh wave-space part (theory.md §3–4; the "A" of accelerated SD).
//!
//! `y = M∞ x` on 6N-vectors in the reduced even sector `(F_x, F_y, T_z, s1, s2, s3) ↦
//! (U_x, U_y, Ω_z, e1, e2, e3)`, units `a = μ = 1`, is evaluated as the same quasi-2D Ewald sum as
//! the dense `FarFieldMobility::periodic` (Hasimoto / PSE split of Fiore & Swan 2019, J. Fluid
//! Mech. 878, 544, "Fast Stokesian dynamics"):
//!
//! ```text
//! y_a = [M_self − M_wave3D(0)] x_a                               (self)
//!     + X Σ_b (F_x, F_y)_b  on (U_x, U_y)                         (k = 0 finite part)
//!     + Σ_{b, n: |x_ab + n| < r_c} M_real(x_ab + n) x_b           (real space, cell list)
//!     + (1/A) Σ_{0<|k|<k_max} e^{ik·x_a} Ĝ₂D(k) Σ_b e^{−ik·x_b} x_b  (wave space, mesh)
//! ```
//!
//! * Real space: the 12 radial derivatives `ψ_m(r)` of the three real-space generating functions
//!   (`QuasiTwoDEwald::real_derivatives`) are tabulated once per ξ on `[2a, r_c]` by piecewise
//!   Chebyshev interpolation (`chebyshev::ChebTable`); every pair image within `r_c` is stored once per
//!   configuration, for one orientation only (`M(−x) = M(x)ᵀ` by reciprocity), in its pair frame:
//!   the direction `x̂` and the 12 independent entries of the block `M₀(r)` of `x = r ê_x`
//!   (`PairFrameBasis`: 120 bytes per pair instead of 36 doubles, 64 with the entries and the
//!   direction in `f32` at far-field tolerances ≥ [`SINGLE_PRECISION_TOLERANCE`]), from which
//!   `M(x) = R(θ) M₀(r) R(θ)ᵀ` is applied on the fly in vector lanes (structure-of-arrays
//!   blocks): four pairs at a time in `f64` (an AVX2 build of the generic kernel chosen at run
//!   time; no fused multiply-adds), or, at tolerances ≥ [`SINGLE_PRECISION_TOLERANCE`], eight
//!   at a time in `f32` arithmetic by a hand-written AVX2 + FMA kernel (`x` read a particle a
//!   register and transposed in registers, the sums for a particle `a` kept in registers across
//!   its blocks, per-thread `f32` sums; 40 instructions a pair, 140 for the compiler's
//!   vectorisation of the generic form); each kernel gives the same bits as its generic form
//!   (fused multiply-adds by `mul_add` there). The blocks are written in one pass,
//!   each work chunk into its own run of the store (reused at an update: no second copy, no
//!   counting pass). The pairs are found
//!   with a Verlet list (cutoff `r_c + skin`) built by a cell list in the reduced lattice's
//!   fractional coordinates, so sheared and strained cells, and cells smaller than `2r_c`
//!   (several images of one pair) are handled; they are ordered cell by cell, so the apply works
//!   on a narrow strip of `x` and `y` at a time (cache locality at N = 10⁵).
//! * Wave space: `mesh::spectral::SpectralMesh` with the ES window (Barnett, Magland &
//!   af Klinteberg 2019) — spectral Ewald (Lindbo & Tornberg 2011) / PSE (Fiore, Balboa
//!   Usabiaga, Donev & Swan 2017) style spread–FFT–multiply–FFT–interpolate.
//!
//! The three error sources (real-space truncation, wave-space truncation, window aliasing) are
//! each controlled from one tolerance by [`FastParameters::from_tolerance`]; the tests measure the
//! achieved relative 2-norm error against the dense matrix.

use super::ewald::{k0_finite_part, EwaldParameters, QuasiTwoDEwald, REAL_TABLE_DEGREE};
use super::kernel::{pair_block, self_block, KernelDerivatives};
use crate::chebyshev::ChebTable;
use crate::geometry::verlet::{follow, mat_vec, Mat2};
use crate::geometry::{CellList, Insertion, Torus};
use crate::lattice::Lattice;
use crate::mesh::q2d::Q2dKernel;
pub use crate::mesh::spectral::MeshTiming;
use crate::mesh::spectral::{next_smooth_even, MeshWorkspace, SpectralMesh, WaveRoots};
use crate::mesh::window::EsWindow;
use crate::sector::DOF;
use rayon::prelude::*;
use std::f64::consts::PI;
use std::time::Instant;

#[cfg(target_arch = "x86_64")]
mod avx2;
mod pair_blocks;
mod search;

pub use pair_blocks::SINGLE_PRECISION_TOLERANCE;
use pair_blocks::*;
use search::*;

/// Accuracy knob and optional overrides for [`FastFarField`]. Lengths in units of `a`.
///
/// Every `None` is chosen by the rules of [`FastParameters::resolve`] from `tolerance`.
#[derive(Clone, Debug, PartialEq)]
pub struct FastParameters {
    /// Requested relative 2-norm error of `M∞ x` (for generic `x`).
    pub tolerance: f64,
    /// Ewald splitting parameter ξ (1/length).
    pub xi: Option<f64>,
    /// Real-space cut-off `r_c`.
    pub real_cutoff: Option<f64>,
    /// Wave-space cut-off `k_max` (modes with `|k| ≥ k_max` are dropped).
    pub wave_cutoff: Option<f64>,
    /// Mesh oversampling `σ = M_i / (number of retained modes along i)`; default
    /// [`DEFAULT_OVERSAMPLING`].
    pub oversampling: f64,
    /// ES window width `w` in mesh points.
    pub window_width: Option<usize>,
    /// ES window shape `β`.
    pub window_beta: Option<f64>,
    /// Mesh size `[M₁, M₂]` along the reduced basis vectors (even numbers).
    pub mesh: Option<[usize; 2]>,
    /// Verlet skin: the neighbour list holds the pair images within `r_c + skin` and is kept
    /// while it provably still holds every image within `r_c` (see
    /// [`FastFarField::update_positions`]: the cell's deformation and each particle's motion
    /// relative to it, wrapping into the cell allowed). Default `1.0`. At `0` no list is kept:
    /// every update searches the pairs within `r_c` afresh and writes their blocks directly (no
    /// candidates held: the least memory, for one-off solves).
    pub skin: f64,
}

/// The parameters actually used (all rules applied).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResolvedParameters {
    /// Splitting parameter ξ.
    pub xi: f64,
    /// Real-space cut-off `r_c`.
    pub real_cutoff: f64,
    /// Wave-space cut-off `k_max`.
    pub wave_cutoff: f64,
    /// Mesh size `[M₁, M₂]`.
    pub mesh: [usize; 2],
    /// ES window width.
    pub window_width: usize,
    /// ES window shape β.
    pub window_beta: f64,
    /// Oversampling σ.
    pub oversampling: f64,
}

/// Reference splitting parameter at area fraction 0.4: the apply time at N = 10⁴ on 2 cores is
/// flat for ξ ∈ [0.30, 0.35] and grows by ~30 % at 0.45 (test `xi_and_oversampling_balance`);
/// smaller ξ costs setup time and memory (pair blocks ∝ r_c²). ξ scales as √(c/0.4)
/// (real-space work ∝ c r_c², mesh work ∝ ξ²A).
pub const XI_REFERENCE: f64 = 0.35;

/// Default mesh oversampling σ: 1.5 beats 2 by 20–40 % in apply time at equal achieved error
/// (the ES window is one point wider, the FFTs (2/1.5)² ≈ 1.8× smaller).
pub const DEFAULT_OVERSAMPLING: f64 = 1.5;

impl FastParameters {
    /// Parameters for a requested relative error `tol` (1e-2 … 1e-10 tested), all else automatic.
    pub fn from_tolerance(tol: f64) -> Self {
        assert!(tol > 0.0 && tol < 1.0, "tolerance must be in (0, 1)");
        Self {
            tolerance: tol,
            xi: None,
            real_cutoff: None,
            wave_cutoff: None,
            oversampling: DEFAULT_OVERSAMPLING,
            window_width: None,
            window_beta: None,
            mesh: None,
            skin: 1.0,
        }
    }

    /// Overrides ξ.
    pub fn with_xi(mut self, xi: f64) -> Self {
        self.xi = Some(xi);
        self
    }

    /// Overrides the mesh size.
    pub fn with_mesh(mut self, m: [usize; 2]) -> Self {
        self.mesh = Some(m);
        self
    }

    /// The rules, for `n` particles in the cell of `lattice` (ε = tolerance, `L = ln(1/ε)`,
    /// `c = nπ/A` the area fraction):
    ///
    /// * `ξ = 0.35 √(c/0.4)` ([`XI_REFERENCE`], clamped to `[4/√A, 1]`), balancing the
    ///   real-space work (∝ c r_c²) against the mesh work (∝ ξ²A) — theory.md §4 (in a cell
    ///   smaller than 16 a², 4/√A > 1, the lower bound wins);
    /// * `r_c = 2 + √(L − 1)/ξ` (`L − 1` at least 1): the real-space kernel decays like
    ///   `exp(−ξ²(r − 2a)²)`; this `r_c` leaves a real-space truncation error of 0.03–0.07 ε
    ///   (relative, `‖ΔM∞ x‖/‖M∞ x‖` for random `x`, measured at ε = 3.3e-3 … 3.3e-9 and
    ///   c = 0.1 … 0.5; docs/performance.md "The real-space cut-off"),
    ///   about the wave-space truncation's share and below the window's, which dominates;
    /// * `k_max = 2ξ √(L + 1)`: the wave-space kernel decays like `exp(−k²/4ξ²)`;
    /// * ES window for ε at oversampling σ (`EsWindow::for_tolerance`, FINUFFT's rule
    ///   `w = ⌈ln(1/ε)/(π√(1 − 1/σ))⌉`, `β = 0.97πw(1 − 1/2σ)`);
    /// * mesh `M_i = smooth_even(σ (2 n_i + 1))`, `n_i = ⌊k_max |b_i|/2π⌋` the largest retained
    ///   mode along the reduced basis vector `b_i`, and at least `2w`.
    pub fn resolve(&self, n: usize, lattice: &Lattice) -> ResolvedParameters {
        let eps = self.tolerance;
        let l = (1.0 / eps).ln();
        let area = lattice.area();
        let c = (n.max(1) as f64 * PI / area).min(0.9);
        // at most 1, but never below 4/√A (a cell smaller than 16 a², e.g. one or two spheres)
        let xi = self.xi.unwrap_or_else(|| (XI_REFERENCE * (c / 0.4).sqrt()).min(1.0).max(4.0 / area.sqrt()));
        let real_cutoff = self.real_cutoff.unwrap_or(2.0 + (l - 1.0).max(1.0).sqrt() / xi);
        let wave_cutoff = self.wave_cutoff.unwrap_or(2.0 * xi * (l + 1.0).sqrt());
        let sigma = self.oversampling;
        let base = EsWindow::for_tolerance(eps, sigma);
        let window_width = self.window_width.unwrap_or(base.width());
        let window_beta = self.window_beta.unwrap_or(EsWindow::default_beta(window_width, sigma));
        let mesh = self.mesh.unwrap_or_else(|| mesh_for(lattice, wave_cutoff, sigma, window_width));
        ResolvedParameters { xi, real_cutoff, wave_cutoff, mesh, window_width, window_beta, oversampling: sigma }
    }
}

fn mesh_for(lattice: &Lattice, kmax: f64, sigma: f64, w: usize) -> [usize; 2] {
    let (b1, b2) = lattice.reduced().basis();
    let m = |b: [f64; 2]| {
        let nmax = (kmax * (b[0] * b[0] + b[1] * b[1]).sqrt() / (2.0 * PI)).floor();
        next_smooth_even(((sigma * (2.0 * nmax + 1.0)).ceil() as usize).max(2 * w))
    };
    [m(b1), m(b2)]
}

/// Wall-clock split of one [`FastFarField::apply_with`], in seconds.
#[derive(Clone, Copy, Debug, Default)]
pub struct FastTiming {
    /// Self term, `k = 0` part and real-space pairs.
    pub real: f64,
    /// Wave space (spread, FFT, multiply, interpolate).
    pub mesh: MeshTiming,
    /// Whole apply.
    pub total: f64,
}

#[derive(Clone, Copy, Debug)]
struct Candidate {
    a: u32,
    b: u32,
    /// The image's lattice vector `v = n₁b₁ + n₂b₂` in the reduced basis of the list's build:
    /// `x = x_a − x_b + v` with the positions and the cell of that build (16 bytes a candidate
    /// instead of 24 with `v` stored).
    n: [i32; 2],
}

/// Reusable buffers of [`FastFarField::apply_with`] (the per-thread accumulators of the
/// real-space sum and the mesh fields), owned by the caller: repeated applies reuse them without
/// a lock, and the result never depends on what they held. Empty when made.
#[derive(Default)]
pub struct FarFieldScratch {
    /// Per-thread accumulators of the `f64` pair kernel (all threads but the first).
    pairs: Vec<Vec<f64>>,
    /// `x` in `f32`, one [`Lane8`] a particle, for the single-precision pair kernel.
    single: Vec<Lane8>,
    /// Per-thread `f32` accumulators of the single-precision pair kernel, one [`Lane8`] a
    /// particle (zeroed by their thread before use).
    single_sums: Vec<Vec<Lane8>>,
    mesh: MeshWorkspace,
}

/// The matrix-free far-field mobility `M∞` of a doubly periodic monolayer (see the module docs).
pub struct FastFarField {
    params: FastParameters,
    resolved: ResolvedParameters,
    lattice: Lattice,
    ewald: QuasiTwoDEwald,
    real_table: ChebTable<12>,
    /// The 12 pair-frame entries `M₀(r)` on `[2a, r_c]` (the real-space table composed with
    /// [`PairFrameBasis`], refitted on the same panels): one interpolation a pair at update.
    frame_table: ChebTable<12>,
    kernel: Q2dKernel,
    mesh: SpectralMesh,
    self_real: [[f64; DOF]; DOF],
    /// The diagonal of `self_real` when its other entries are exact zeros (a sphere's own
    /// mobility less the wave part at `x = 0` is isotropic: it is), so that the self term is six
    /// products; `None` keeps the full rows.
    self_diagonal: Option<[f64; DOF]>,
    k0: f64,
    positions: Vec<[f64; 2]>,
    /// Positions and cell basis (as given) at the last build of the neighbour list.
    reference_positions: Vec<[f64; 2]>,
    reference_basis: ([f64; 2], [f64; 2]),
    /// The reduced lattice of the list's build (the candidates' images are its vectors).
    reference_reduced: Lattice,
    candidates: Vec<Candidate>,
    /// The 12 slot bases of [`PairFrameBasis`] (the block of `x = r x̂` per unit radial slot).
    frame_basis: PairFrameBasis,
    /// The pair images within `r_c`, four to a [`PairBlock`] (in candidate order; each chunk of
    /// the fill padded with empty lanes), and their number.
    blocks: PairStore,
    pair_count: usize,
    rebuilds: usize,
    setup_time: f64,
}

impl FastFarField {
    /// Builds the operator for `positions` (units of `a`, any image) in the cell of `lattice`.
    /// ξ, `r_c`, `k_max` and the window are fixed here; the mesh follows the cell in
    /// [`Self::update_positions`].
    pub fn new(positions: &[[f64; 2]], lattice: &Lattice, params: FastParameters) -> Self {
        let t0 = Instant::now();
        let resolved = params.resolve(positions.len(), lattice);
        let xi = resolved.xi;
        let rc = resolved.real_cutoff;
        let single = params.tolerance >= SINGLE_PRECISION_TOLERANCE;
        // the wave-vector list of the direct Ewald sum is not needed: wave_cutoff = 0
        let ewald = QuasiTwoDEwald::with_real_table_degree(
            *lattice,
            EwaldParameters { xi, real_cutoff: rc, wave_cutoff: 0.0 },
            if single { WAVE_TABLE_NODES_SINGLE } else { REAL_TABLE_DEGREE },
        );
        let real_table = real_space_table(&ewald, rc);
        let frame_basis = PairFrameBasis::new();
        let nodes = if single { FRAME_NODES_SINGLE } else { FRAME_NODES_DOUBLE };
        let frame_table = frame_space_table(&real_table, &frame_basis, nodes);
        let kernel = Q2dKernel::new(xi, resolved.wave_cutoff * 1.001);
        let window = EsWindow::new(resolved.window_width, resolved.window_beta);
        let mesh = SpectralMesh::new(lattice, resolved.mesh, window, &kernel, resolved.wave_cutoff);
        let mut self_real = self_block();
        let w0 = pair_block([0.0, 0.0], ewald.self_wave_derivatives());
        for q in 0..DOF {
            for p in 0..DOF {
                self_real[q][p] -= w0[q][p];
            }
        }
        let off_diagonal_zero = (0..DOF).all(|q| (0..DOF).all(|p| p == q || self_real[q][p] == 0.0));
        let self_diagonal = off_diagonal_zero.then(|| std::array::from_fn(|q| self_real[q][q]));
        let k0 = k0_finite_part(xi) / lattice.area();
        let mut me = Self {
            params,
            resolved,
            lattice: *lattice,
            ewald,
            real_table,
            frame_table,
            kernel,
            mesh,
            self_real,
            self_diagonal,
            k0,
            positions: Vec::new(),
            reference_positions: Vec::new(),
            reference_basis: lattice.basis(),
            reference_reduced: lattice.reduced(),
            candidates: Vec::new(),
            frame_basis,
            blocks: if single { PairStore::Single(Vec::new()) } else { PairStore::Double(Vec::new()) },
            pair_count: 0,
            rebuilds: 0,
            setup_time: 0.0,
        };
        me.update_positions(positions, lattice);
        me.setup_time = t0.elapsed().as_secs_f64();
        me
    }

    /// New positions and/or cell (same particles, same cell area: ξ, `r_c`, `k_max` and the
    /// window stay). The mode table is recomputed when the cell changed (and the mesh remade only
    /// when the cell needs another size); the pair blocks and window weights always.
    ///
    /// The neighbour list (pair images within `r_c + skin` at its build) is kept while it
    /// provably still holds every pair image within `r_c`: with `F = B'B⁻¹` the map of the
    /// build's cell basis `B` to the current one `B'` (it maps the old lattice onto the new
    /// one, so a deforming cell — shear, strain — moves every image with it) and
    /// `δ_a = x'_a − F x_a` reduced to its shortest image (a particle wrapped into the cell is
    /// followed), a pair image at `x` then is at `F x + δ_a − δ_b` now, so every image now
    /// within `r_c` was within `(r_c + 2 max|δ|)/σ_min(F)` then; the list is kept while that
    /// is at most `r_c + skin`, and rebuilt otherwise. The pairs found are exactly those a
    /// fresh list would give; their order (and so the last bits of the real-space sum) depends
    /// on when the list was built.
    pub fn update_positions(&mut self, positions: &[[f64; 2]], lattice: &Lattice) {
        let n = positions.len();
        if *lattice != self.lattice {
            assert!(
                (lattice.area() - self.lattice.area()).abs() < 1e-9 * self.lattice.area(),
                "FastFarField keeps ξ fixed: the cell area must not change (build a new operator)"
            );
            self.lattice = *lattice;
            let m = self.params.mesh.unwrap_or_else(|| {
                mesh_for(lattice, self.resolved.wave_cutoff, self.resolved.oversampling, self.resolved.window_width)
            });
            if m != self.mesh.size() {
                let window = EsWindow::new(self.resolved.window_width, self.resolved.window_beta);
                self.mesh = SpectralMesh::new(lattice, m, window, &self.kernel, self.resolved.wave_cutoff);
                self.resolved.mesh = m;
            } else {
                self.mesh.set_lattice(lattice, &self.kernel);
            }
            self.k0 = k0_finite_part(self.resolved.xi) / lattice.area();
        }
        let rc = self.resolved.real_cutoff;
        let skin = self.params.skin.max(0.0);
        self.positions = positions.to_vec();
        self.mesh.set_positions(positions);
        if skin == 0.0 {
            // no list kept: search the pairs within r_c and write their blocks straight away
            self.candidates = Vec::new();
            self.reference_positions = Vec::new();
            self.rebuilds += 1;
            self.fill_pairs_afresh(positions, lattice, rc);
            return;
        }
        let followed = if self.reference_positions.len() == n && n > 0 {
            follow(&self.reference_positions, self.reference_basis, positions, lattice, rc, skin)
        } else {
            None
        };
        let (map, carried) = match followed {
            Some((f, u)) => (Some(f), u),
            None => {
                // the old list is dropped first (peak memory at N = 10⁶)
                self.candidates = Vec::new();
                self.candidates = candidate_pairs(positions, lattice, rc + skin);
                self.reference_positions = positions.to_vec();
                self.reference_basis = lattice.basis();
                self.reference_reduced = lattice.reduced();
                self.rebuilds += 1;
                (None, Vec::new())
            }
        };
        // the list's build: positions as given, images as found; later: carried positions, the
        // images mapped by F
        let pos: &[[f64; 2]] = if map.is_some() { &carried } else { positions };
        self.fill_pairs(pos, map.as_ref(), rc);
    }

    /// The pair-frame entries of the image `x = x_a − x_b + v` at `r = |x| < r_c`: the table
    /// above `2a`, the exact quadrature below (overlapping pairs).
    fn pair_entry(&self, c: &Candidate, x: [f64; 2], r: f64) -> PairEntry {
        let m = if r >= 2.0 {
            self.frame_table.eval(r)
        } else {
            self.frame_basis.frame_block(r, &slots_of(&self.ewald.real_derivatives(r)))
        };
        (c.a, c.b, x[0] / r, x[1] / r, m)
    }

    /// Evaluates the pair blocks of every candidate image within `rc` (positions `pos`, images
    /// mapped by `map`) into the reused runs of the pair store, one pass: each chunk of
    /// candidates writes its own run of blocks (padded with empty lanes to a whole block), the
    /// runs' buffers kept from the last update.
    fn fill_pairs(&mut self, pos: &[[f64; 2]], map: Option<&Mat2>, rc: f64) {
        let mut blocks = std::mem::replace(&mut self.blocks, PairStore::Double(Vec::new()));
        let red = &self.reference_reduced;
        let image = |c: &Candidate| -> Option<([f64; 2], f64)> {
            let (pa, pb) = (pos[c.a as usize], pos[c.b as usize]);
            let v0 = red.vector(c.n[0] as i64, c.n[1] as i64);
            let v = match map {
                Some(f) => mat_vec(f, v0),
                None => v0,
            };
            let x = [pa[0] - pb[0] + v[0], pa[1] - pb[1] + v[1]];
            let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
            (r < rc).then_some((x, r))
        };
        let cands = &self.candidates;
        let chunk = cands.len().div_ceil(16 * rayon::current_num_threads().max(1)).max(1024);
        let chunks = cands.len().div_ceil(chunk);
        let range = |k: usize| k * chunk..((k + 1) * chunk).min(cands.len());
        // the candidates lie within r_c + skin: about (r_c/(r_c + skin))² of them are kept
        let kept = (rc / (rc + self.params.skin.max(0.0))).powi(2);
        let estimate = |k: usize| (range(k).len() as f64 * kept * 1.03) as usize + 8;
        let this = &*self;
        let entries = |k: usize, emit: &mut dyn FnMut(PairEntry)| {
            for c in &cands[range(k)] {
                if let Some((x, r)) = image(c) {
                    emit(this.pair_entry(c, x, r));
                }
            }
        };
        self.pair_count = match &mut blocks {
            PairStore::Double(b) => write_runs(b, chunks, estimate, entries),
            PairStore::Single(b) => write_runs(b, chunks, estimate, entries),
        };
        self.blocks = blocks;
    }

    /// The pair blocks of every image within `rc` found afresh (no list kept, skin 0), in one
    /// pass over the cell list: each chunk of cells writes the pairs it finds straight into its
    /// own run of blocks, so no candidate list is ever held (16 bytes a pair image less at the
    /// peak) and the cell list is searched once. Pair order as a list built at these positions.
    fn fill_pairs_afresh(&mut self, positions: &[[f64; 2]], lattice: &Lattice, rc: f64) {
        self.reference_reduced = lattice.reduced();
        let mut blocks = std::mem::replace(&mut self.blocks, PairStore::Double(Vec::new()));
        let search = PairSearch::new(positions, lattice, rc);
        let red = &self.reference_reduced;
        let image = |c: &Candidate| -> ([f64; 2], f64) {
            let (pa, pb) = (positions[c.a as usize], positions[c.b as usize]);
            let v = red.vector(c.n[0] as i64, c.n[1] as i64);
            let x = [pa[0] - pb[0] + v[0], pa[1] - pb[1] + v[1]];
            (x, (x[0] * x[0] + x[1] * x[1]).sqrt())
        };
        let ncells = search.cell_count();
        let per = ncells.div_ceil(16 * rayon::current_num_threads().max(1)).max(1);
        let chunks = ncells.div_ceil(per);
        let range = |k: usize| k * per..((k + 1) * per).min(ncells);
        // each pair image once: about π r_c² n / 2A a particle
        let per_particle = PI * rc * rc * positions.len() as f64 / (2.0 * lattice.area());
        let estimate = |k: usize| (search.members_in(range(k)) as f64 * per_particle * 1.03) as usize + 8;
        let this = &*self;
        let entries = |k: usize, emit: &mut dyn FnMut(PairEntry)| {
            for c in range(k) {
                search.visit_cell(c, |cand| {
                    // the search tested |x| < r_c in the fractional frame; the image here is the
                    // same vector in Cartesian form (round-off apart: tested again)
                    let (x, r) = image(&cand);
                    if r < rc {
                        emit(this.pair_entry(&cand, x, r));
                    }
                });
            }
        };
        self.pair_count = match &mut blocks {
            PairStore::Double(b) => write_runs(b, chunks, estimate, entries),
            PairStore::Single(b) => write_runs(b, chunks, estimate, entries),
        };
        self.blocks = blocks;
    }

    /// Radial derivatives of the real-space generating functions at `2 ≤ r ≤ r_c`, interpolated.
    pub fn table_derivatives(&self, r: f64) -> KernelDerivatives {
        let t = self.real_table.eval(r);
        KernelDerivatives {
            uf: [0.0, t[0], t[1], t[2], t[3]],
            uc: [0.0, t[4], t[5], t[6], t[7]],
            dc: [0.0, t[8], t[9], t[10], t[11]],
        }
    }

    /// The exact (quadrature) real-space radial derivatives, for comparison with the table.
    pub fn exact_derivatives(&self, r: f64) -> KernelDerivatives {
        self.ewald.real_derivatives_exact(r)
    }

    /// `y = M∞ x` (`x`, `y` of length 6N, units `a = μ = 1`), in fresh buffers (one-off use;
    /// repeated applies: [`Self::apply_with`]).
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.apply_with(x, y, &mut FarFieldScratch::default());
    }

    /// `y = M∞ x` in the caller's buffers `scratch`; returns the wall-clock split of this apply.
    pub fn apply_with(&self, x: &[f64], y: &mut [f64], scratch: &mut FarFieldScratch) -> FastTiming {
        let t0 = Instant::now();
        self.apply_real_with(x, y, scratch);
        let real = t0.elapsed().as_secs_f64();
        let mesh = self.mesh.apply_add(x, y, &mut scratch.mesh);
        FastTiming { real, mesh, total: t0.elapsed().as_secs_f64() }
    }

    /// `y = M_r x`, the far field without its wave-space part: the self term less the wave
    /// part at `x = 0`, the `k = 0` finite part and the real-space pairs. With
    /// [`Self::wave_sample_add`] the positive split of the Brownian far field (`M∞ = M_r +
    /// M_wave`, each part positive semi-definite on zero net force: docs/brownian.md).
    pub fn apply_real_with(&self, x: &[f64], y: &mut [f64], scratch: &mut FarFieldScratch) {
        let n = self.positions.len();
        assert!(x.len() == DOF * n && y.len() == DOF * n, "apply: vectors must have length 6N");
        // self term and k = 0 finite part: `y_a = [M_self − M_wave3D(0)] x_a + X (F_x, F_y)`
        let (fx, fy) = x.chunks(DOF).fold((0.0, 0.0), |acc, c| (acc.0 + c[0], acc.1 + c[1]));
        // (with a diagonal self block six products: the same values as the full row sums,
        // whose other terms are exact zeros)
        let self_part = |xp: &[f64]| -> [f64; DOF] {
            let mut v: [f64; DOF] = match &self.self_diagonal {
                Some(d) => std::array::from_fn(|q| d[q] * xp[q]),
                None => std::array::from_fn(|q| self.self_real[q].iter().zip(xp).map(|(m, v)| m * v).sum()),
            };
            v[0] += self.k0 * fx;
            v[1] += self.k0 * fy;
            v
        };
        match &self.blocks {
            PairStore::Double(b) => {
                y.par_chunks_mut(DOF).zip(x.par_chunks(DOF)).for_each(|(yp, xp)| {
                    yp.copy_from_slice(&self_part(xp));
                });
                // real-space pairs, split in one contiguous range per thread; the first range
                // adds into `y`, the others into the reusable accumulators, summed at the end
                real_space_apply(b, self.pair_count, x, y, &mut scratch.pairs, blocks_apply)
            }
            PairStore::Single(b) => {
                // the single-precision kernel reads `x` rounded to `f32` once, eight floats a
                // particle, and sums into its threads' `f32` accumulators; one pass then writes
                // `y` = self term + the accumulators (no pass over `y` before the pairs)
                // (both passes in chunks of particles: one closure call a chunk, not a particle)
                const CHUNK: usize = 1024;
                scratch.single.resize(n, Lane8::ZERO);
                scratch.single.par_chunks_mut(CHUNK).zip(x.par_chunks(DOF * CHUNK)).for_each(|(s, xc)| {
                    for (s, xp) in s.iter_mut().zip(xc.chunks_exact(DOF)) {
                        *s = Lane8::of(xp);
                    }
                });
                let used = real_space_apply_single(b, &scratch.single, &mut scratch.single_sums);
                let sums = &scratch.single_sums[..used];
                y.par_chunks_mut(DOF * CHUNK).zip(x.par_chunks(DOF * CHUNK)).enumerate().for_each(|(k, (yc, xc))| {
                    for (j, (yp, xp)) in yc.chunks_exact_mut(DOF).zip(xc.chunks_exact(DOF)).enumerate() {
                        let mut v = self_part(xp);
                        for part in sums {
                            let s = &part[k * CHUNK + j].0;
                            for q in 0..DOF {
                                v[q] += s[q] as f64;
                            }
                        }
                        yp.copy_from_slice(&v);
                    }
                });
            }
        }
    }

    /// The mode-wise square roots of the wave-space part (`mesh::spectral::SpectralMesh::wave_roots`).
    pub fn wave_roots(&self) -> WaveRoots {
        self.mesh.wave_roots()
    }

    /// `y += B ζ` for [`Self::wave_normals`] standard normals `ζ`, with `B Bᵀ` the wave-space
    /// part of [`Self::apply_with`] exactly (`mesh::spectral::SpectralMesh::sample_add`; `roots`
    /// from [`Self::wave_roots`] of this operator's cell).
    pub fn wave_sample_add(&self, roots: &WaveRoots, normals: &[f64], y: &mut [f64], scratch: &mut FarFieldScratch) {
        self.mesh.sample_add(roots, normals, y, &mut scratch.mesh);
    }

    /// Normals a wave-space sample takes: six real fields on the mesh.
    pub fn wave_normals(&self) -> usize {
        self.mesh.sample_normals()
    }

    /// Seconds spent in [`Self::new`] (tables, mode table, first neighbour list and blocks).
    pub fn setup_time(&self) -> f64 {
        self.setup_time
    }

    /// The parameters in use.
    pub fn resolved(&self) -> &ResolvedParameters {
        &self.resolved
    }

    /// The requested parameters.
    pub fn parameters(&self) -> &FastParameters {
        &self.params
    }

    /// The cell (radii) of the latest update.
    pub fn lattice(&self) -> &Lattice {
        &self.lattice
    }

    /// Mesh size `[M₁, M₂]`.
    pub fn mesh_size(&self) -> [usize; 2] {
        self.mesh.size()
    }

    /// Number of retained wave-space modes (half spectrum).
    pub fn mode_count(&self) -> usize {
        self.mesh.mode_count()
    }

    /// Splitting parameter ξ.
    pub fn xi(&self) -> f64 {
        self.resolved.xi
    }

    /// Real-space cut-off `r_c`.
    pub fn real_cutoff(&self) -> f64 {
        self.resolved.real_cutoff
    }

    /// Number of stored pair images (each unordered pair image within `r_c` once).
    pub fn neighbour_count(&self) -> usize {
        self.pair_count
    }

    /// How many times the Verlet list was (re)built.
    pub fn neighbour_list_builds(&self) -> usize {
        self.rebuilds
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
}

/// Upper end and panel count of the real-space tables on `[2, r_c]` (panels of width ≤ 0.25).
fn real_space_panels(rc: f64) -> (f64, usize) {
    let hi = rc.max(2.5);
    (hi, (((hi - 2.0) / 0.25).ceil() as usize).max(1))
}

/// Chebyshev nodes a panel of the wave part of the real-space derivatives
/// (`QuasiTwoDEwald::with_real_table_degree`, panels of width `0.4/ξ`) when the pair store is
/// `f32` (far-field tolerance ≥ [`SINGLE_PRECISION_TOLERANCE`]) instead of the dense
/// reference's 20: each node is one radial quadrature of the set-up. The frame table built on it
/// errs by ≤ 1e-9 relative to the block scale against the exact quadrature (test
/// `frame_table_matches_the_exact_pair_frame_block`, which prints 8 … 20 nodes), far below the
/// `f32` rounding of the stored entries (6e-8) and so below any tolerance it serves.
const WAVE_TABLE_NODES_SINGLE: usize = 10;

/// Chebyshev nodes a panel of the pair-frame table when the pair store is `f64`: error
/// ≲ 1e-15 relative (below).
const FRAME_NODES_DOUBLE: usize = 8;

/// Chebyshev nodes a panel of the pair-frame table when the pair store is `f32` (far-field
/// tolerance ≥ [`SINGLE_PRECISION_TOLERANCE`]): 6 nodes on panels of width 1/16 err by 4e-11
/// (ξ ≤ 0.35) … 9e-11 (ξ = 0.45) … 2e-10 (ξ = 1) relative to the block scale (test
/// `frame_table_matches_the_exact_pair_frame_block`, which prints 4 … 8 nodes — 5 nodes: 3e-9 …
/// 2e-8 — and asserts ≤ 1e-9), ≥ 300× below the `f32` rounding of the stored entries (6e-8) and
/// so below any tolerance it serves; five Clenshaw steps a pair image instead of seven.
const FRAME_NODES_SINGLE: usize = 6;

/// The pair-frame entries `M₀(r)` tabulated on `[2, r_c]` from the interpolated derivatives of
/// `real` (a fit of a smooth function, error as the derivative table's: the test
/// `frame_table_matches_the_exact_pair_frame_block`), with `nodes` Chebyshev nodes a panel
/// ([`FRAME_NODES_DOUBLE`], [`FRAME_NODES_SINGLE`]). This table is evaluated once per pair image
/// at every update (it was the largest single cost of the set-up), so it trades memory for
/// work: panels of width ≤ 1/16 (≈ 120 kB at `r_c` = 11.7 with 8 nodes) instead of width 1/4
/// with 16 — half the Clenshaw steps or fewer. Chebyshev interpolation of degree `n − 1` on a
/// panel of width `h` errs by ≈ `2 (h/4)ⁿ max|f⁽ⁿ⁾|/n!`; for the `1/rᵏ` parts at `r ≥ 2` that is
/// ≲ `(h/8)ⁿ` (1e-17 at 8 nodes) and for the Gaussian parts (`ξ ≤ 1`) ≲ 1e-15 relative.
fn frame_space_table(real: &ChebTable<12>, basis: &PairFrameBasis, nodes: usize) -> ChebTable<12> {
    let hi = real.hi();
    let panels = (((hi - 2.0) * 16.0).ceil() as usize).max(1);
    ChebTable::new(2.0, hi, panels, nodes, |r| basis.frame_block(r, &real.eval(r)))
}

/// Bytes of the two real-space tables on `[2, r_c]` (`real_space_table` and
/// `frame_space_table`: 12 values a node, 16 nodes a panel of width 1/4, and 8 (`f64` pair
/// store) or 6 (`single`) nodes a panel of width 1/16): ≈ 18 kB per radius of `r_c`, so a
/// cut-off that follows a huge dilute cell (`r_c` ∝ its side) is paid for here.
pub fn real_space_table_bytes(real_cutoff: f64, single: bool) -> f64 {
    let (hi, panels) = real_space_panels(real_cutoff);
    let frame_panels = ((hi - 2.0) * 16.0).ceil().max(1.0);
    let frame_nodes = if single { FRAME_NODES_SINGLE } else { FRAME_NODES_DOUBLE } as f64;
    (panels as f64 * 16.0 + frame_panels * frame_nodes) * 12.0 * 8.0
}

/// Chebyshev table of the 12 real-space radial derivatives on `[2, r_c]`: panels of width ≤ 0.25,
/// 16 nodes each (interpolation error ≲ 1e-14 relative to the block scale, see the tests).
fn real_space_table(ewald: &QuasiTwoDEwald, rc: f64) -> ChebTable<12> {
    let (hi, panels) = real_space_panels(rc);
    ChebTable::new(2.0, hi, panels, 16, |r| {
        let d = ewald.real_derivatives(r);
        [d.uf[1], d.uf[2], d.uf[3], d.uf[4], d.uc[1], d.uc[2], d.uc[3], d.uc[4], d.dc[1], d.dc[2], d.dc[3], d.dc[4]]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotation(c: f64, s: f64) -> [[f64; DOF]; DOF] {
        let (c2, s2) = (c * c - s * s, 2.0 * c * s);
        let mut r = [[0.0; DOF]; DOF];
        r[0][0] = c;
        r[0][1] = -s;
        r[1][0] = s;
        r[1][1] = c;
        r[2][2] = 1.0;
        r[3][3] = c2;
        r[3][4] = -s2;
        r[4][3] = s2;
        r[4][4] = c2;
        r[5][5] = 1.0;
        r
    }

    #[test]
    fn frame_table_matches_the_exact_pair_frame_block() {
        let l = Lattice::square(40.0).unwrap();
        let pos: Vec<[f64; 2]> = (0..20).map(|i| [8.0 * (i % 5) as f64, 8.0 * (i / 5) as f64]).collect();
        for (tol, xi) in [
            (1e-2, None),
            (1e-4, None),
            (1e-6, None),
            (1e-4, Some(0.25)),
            (1e-4, Some(0.45)),
            (1e-3, Some(1.0)),
            (1e-8, None),
            (1e-11, None),
            (1e-8, Some(0.45)),
            (1e-11, Some(1.0)),
        ] {
            let mut p = FastParameters::from_tolerance(tol);
            p.xi = xi;
            let ff = FastFarField::new(&pos, &l, p);
            let rc = ff.real_cutoff();
            let exact = |r: f64| ff.frame_basis.frame_block(r, &slots_of(&ff.ewald.real_derivatives_exact(r)));
            let scale = exact(2.0).iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let error = |t: &ChebTable<12>| {
                let mut worst: f64 = 0.0;
                for i in 0..=2000 {
                    let r = 2.0 + (rc - 2.0) * i as f64 / 2000.0;
                    for (a, b) in t.eval(r).iter().zip(exact(r)) {
                        worst = worst.max((a - b).abs() / scale);
                    }
                }
                worst
            };
            let by_nodes: Vec<String> = (4..=8)
                .map(|k| format!("{k}: {:.1e}", error(&frame_space_table(&ff.real_table, &ff.frame_basis, k))))
                .collect();
            println!("tol {tol:.0e} ξ {:.3}: error by nodes {}", ff.xi(), by_nodes.join(", "));
            if tol >= SINGLE_PRECISION_TOLERANCE {
                // the frame table on a wave table of fewer nodes a panel (the f32 store's choice)
                let by_wave: Vec<String> = [8, 10, 12, 14, 20]
                    .iter()
                    .map(|&d| {
                        let e = QuasiTwoDEwald::with_real_table_degree(l, *ff.ewald.parameters(), d);
                        let t = frame_space_table(&real_space_table(&e, rc), &ff.frame_basis, FRAME_NODES_SINGLE);
                        format!("{d}: {:.1e}", error(&t))
                    })
                    .collect();
                println!("tol {tol:.0e} ξ {:.3}: error by wave-table nodes {}", ff.xi(), by_wave.join(", "));
            }
            let worst = error(&ff.frame_table);
            let nodes = ff.frame_table.degree();
            println!(
                "tol {tol:.0e} ξ {:.3}: frame table ({nodes} nodes) error (max |ΔM₀| / max|M₀(2a)|) {worst:.2e}",
                ff.xi()
            );
            // f64 store: at the table's round-off; f32 store: far below its 6e-8 rounding
            let bound = if tol >= SINGLE_PRECISION_TOLERANCE { 1e-9 } else { 1e-12 };
            assert!(worst < bound, "tol {tol:e}: frame table error {worst:e}");
        }
    }

    #[test]
    fn single_precision_kernel_paths_agree() {
        // runs of blocks that share their `a` (continued across blocks), blocks whose lanes
        // change `a` once or several times (back to an earlier `a` too), a self image `a = b`,
        // padded lanes: the dispatched kernel (AVX2 + FMA intrinsics here) and the generic form
        // give the same bits, and both agree with the `f64` kernel on the same pairs within the
        // `f32` rounding
        let basis = PairFrameBasis::new();
        let mut seed = 0.71f64;
        let mut rnd = || {
            seed = (seed * 9301.0 + 0.49297).fract();
            seed - 0.5
        };
        let n = 40u32;
        let mut blocks = Vec::new();
        let mut doubles = Vec::new();
        for k in 0..40 {
            let mut blk = PairBlock::<f32, LANES_SINGLE>::EMPTY;
            let mut dbl = [PairBlock::<f64, LANES>::EMPTY; 2];
            let lanes = LANES_SINGLE - (k % 3);
            for l in 0..lanes {
                let a = match k % 4 {
                    0 | 1 => (k / 4 % 7) as u32,
                    2 => (k / 4 % 7 + usize::from(l >= 5)) as u32,
                    _ => ((k + 3 * l) % 40) as u32,
                };
                let b = if k == 5 && l == 0 { a } else { ((k * 11 + 5 * l + 1) % 40) as u32 };
                let b = if k % 4 != 3 && b == a && k != 5 { (b + 1) % n } else { b };
                let x = [6.0 * rnd() + 2.5, 6.0 * rnd()];
                let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
                let slots: [f64; 12] = std::array::from_fn(|_| rnd() / r.powi(3));
                let m = basis.frame_block(r, &slots);
                blk.set_lane(l, a, b, x[0] / r, x[1] / r, &m);
                // the f64 twin from the rounded entries (the f64 kernel's own arithmetic)
                let m32 = m.map(|v| v as f32 as f64);
                let (c, sn) = ((x[0] / r) as f32 as f64, (x[1] / r) as f32 as f64);
                dbl[l / LANES].set_lane(l % LANES, a, b, c, sn, &m32);
            }
            for l in lanes..LANES_SINGLE {
                blk.clear_lane(l, blk.a[lanes - 1]);
            }
            blocks.push(blk);
            doubles.extend(dbl);
        }
        let x: Vec<Lane8> = (0..n).map(|_| Lane8::of(&std::array::from_fn::<f64, DOF, _>(|_| rnd()))).collect();
        let y0: Vec<Lane8> = (0..n).map(|_| Lane8::of(&std::array::from_fn::<f64, DOF, _>(|_| rnd()))).collect();
        let (mut y1, mut y2) = (y0.clone(), y0.clone());
        blocks_apply_single(&blocks, &x, &mut y1);
        blocks_apply_single_generic(&blocks, &x, &mut y2);
        let bits = |v: &[Lane8]| v.iter().flat_map(|l| l.0.map(f32::to_bits)).collect::<Vec<_>>();
        assert_eq!(bits(&y1), bits(&y2));
        let xd: Vec<f64> = x.iter().flat_map(|l| l.0[..DOF].iter().map(|&v| v as f64)).collect();
        let mut yd: Vec<f64> = y0.iter().flat_map(|l| l.0[..DOF].iter().map(|&v| v as f64)).collect();
        blocks_apply_generic(&doubles, &xd, &mut yd);
        let scale = yd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let single: Vec<f64> = y1.iter().flat_map(|l| l.0[..DOF].iter().map(|&v| v as f64)).collect();
        let worst = single.iter().zip(&yd).fold(0.0f64, |m, (a, b)| m.max((a - b).abs())) / scale;
        println!("f32 kernel against f64 on the same pairs: max |Δy| / max |y| {worst:.1e}");
        assert!(worst < 1e-6, "f32 kernel off the f64 one by {worst:e}");
        assert!(y1.iter().zip(&y0).filter(|(a, b)| a != b).count() > (n as usize) / 2);
        assert!(y1.iter().all(|l| l.0[6] == 0.0 && l.0[7] == 0.0));
    }

    #[test]
    fn pair_frame_form_reproduces_pair_block() {
        let basis = PairFrameBasis::new();
        let mut seed = 0.37f64;
        let mut rnd = || {
            seed = (seed * 9301.0 + 0.49297).fract();
            seed - 0.5
        };
        for _ in 0..50 {
            let x = [6.0 * rnd(), 6.0 * rnd()];
            let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
            let slots: [f64; 12] = std::array::from_fn(|_| rnd() / r.powi(3));
            let mut d = KernelDerivatives::default();
            d.uf[1..].copy_from_slice(&slots[..4]);
            d.uc[1..].copy_from_slice(&slots[4..8]);
            d.dc[1..].copy_from_slice(&slots[8..]);
            let reference = pair_block(x, &d);
            let scale = reference.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
            let m0 = frame_matrix(&basis.frame_block(r, &slots));
            let rot = rotation(x[0] / r, x[1] / r);
            // pattern: the frame block holds the 12 entries only
            let direct = pair_block([r, 0.0], &d);
            for q in 0..DOF {
                for p in 0..DOF {
                    assert!((direct[q][p] - m0[q][p]).abs() < 1e-13 * scale, "frame ({q},{p})");
                    let mut v = 0.0;
                    for i in 0..DOF {
                        for j in 0..DOF {
                            v += rot[q][i] * m0[i][j] * rot[p][j];
                        }
                    }
                    assert!((v - reference[q][p]).abs() < 1e-13 * scale, "x = {x:?} ({q},{p})");
                }
            }
            // the matrix-free pair kernel against the dense block and its transpose
            let xv: Vec<f64> = (0..2 * DOF).map(|_| rnd()).collect();
            let mut y = vec![0.0; 2 * DOF];
            let mut e = PairBlock::<f64, LANES>::EMPTY;
            e.set_lane(2, 0, 1, x[0] / r, x[1] / r, &basis.frame_block(r, &slots));
            blocks_apply(&[e], &xv, &mut y);
            // the single-precision kernel: the same within the f32 rounding of the entries, of
            // `x` and of the arithmetic
            let mut e32 = PairBlock::<f32, LANES_SINGLE>::EMPTY;
            e32.set_lane(1, 0, 1, x[0] / r, x[1] / r, &basis.frame_block(r, &slots));
            let mut y32 = vec![Lane8::ZERO; 2];
            let xv32: Vec<Lane8> = xv.chunks(DOF).map(Lane8::of).collect();
            blocks_apply_single(&[e32], &xv32, &mut y32);
            for (i, a) in y.iter().enumerate() {
                let b = y32[i / DOF].0[i % DOF] as f64;
                assert!((a - b).abs() < 1e-6 * scale, "f32 store: {a} vs {b}");
            }
            for q in 0..DOF {
                let ya: f64 = (0..DOF).map(|p| reference[q][p] * xv[DOF + p]).sum();
                let yb: f64 = (0..DOF).map(|p| reference[p][q] * xv[p]).sum();
                assert!((y[q] - ya).abs() < 1e-13 * scale && (y[DOF + q] - yb).abs() < 1e-13 * scale);
            }
        }
    }

    /// The pair search against a brute-force sum over images, and its AVX2 distance test against
    /// the plain one (the same candidates in the same order), in a skewed cell, a thin one (the
    /// reach wraps onto the same cells) and with positions outside the cell.
    #[test]
    fn pair_search_paths_agree() {
        let cells = [
            (Lattice::new([23.0, 0.0], [7.3, 19.1]).unwrap(), 160, 6.3),
            (Lattice::new([9.0, 0.0], [3.1, 30.0]).unwrap(), 60, 7.9),
        ];
        let mut seed = 0.137_f64;
        let mut next = || {
            seed = (seed * 9301.0 + 0.49297).fract();
            seed
        };
        for (lattice, n, radius) in cells {
            let (b1, b2) = lattice.basis();
            let positions: Vec<[f64; 2]> = (0..n)
                .map(|_| {
                    let s = [3.0 * next() - 1.0, 3.0 * next() - 1.0];
                    [b1[0] * s[0] + b2[0] * s[1], b1[1] * s[0] + b2[1] * s[1]]
                })
                .collect();
            let mut search = PairSearch::new(&positions, &lattice, radius);
            let found = |search: &PairSearch| {
                let mut out = Vec::new();
                for c in 0..search.cell_count() {
                    search.visit_cell(c, |p| out.push((p.a, p.b, p.n)));
                }
                out
            };
            let fast = found(&search);
            search.simd = false;
            let plain = found(&search);
            assert_eq!(fast, plain, "AVX2 and plain distance tests differ");
            // brute force: every a ≤ b and image v(n) = n₁b₁ + n₂b₂ of the reduced basis with
            // |x_a − x_b + v| < radius, an image of a particle with itself once (±n)
            let red = lattice.reduced();
            let canonical = |(a, b, n): (u32, u32, [i32; 2])| {
                if a == b && (n[0] < 0 || (n[0] == 0 && n[1] < 0)) {
                    (a, b, [-n[0], -n[1]])
                } else {
                    (a, b, n)
                }
            };
            let mut brute = Vec::new();
            let k = 12;
            for a in 0..n {
                for b in a..n {
                    for n1 in -k..=k {
                        for n2 in -k..=k {
                            if a == b && (n1 < 0 || (n1 == 0 && n2 <= 0)) {
                                continue;
                            }
                            let v = red.vector(n1, n2);
                            let (pa, pb) = (positions[a], positions[b]);
                            let x = [pa[0] - pb[0] + v[0], pa[1] - pb[1] + v[1]];
                            if x[0] * x[0] + x[1] * x[1] < radius * radius {
                                assert!(n1.abs() < k && n2.abs() < k, "image range too small");
                                brute.push((a as u32, b as u32, [n1 as i32, n2 as i32]));
                            }
                        }
                    }
                }
            }
            let mut got: Vec<_> = fast.into_iter().map(canonical).collect();
            got.sort_unstable();
            brute.sort_unstable();
            assert!(!brute.is_empty());
            assert_eq!(got, brute, "pair search against brute force");
        }
    }
}
