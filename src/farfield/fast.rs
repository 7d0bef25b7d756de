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
use crate::mesh::spectral::{next_smooth_even, MeshWorkspace, SpectralMesh};
use crate::mesh::window::EsWindow;
use crate::sector::DOF;
use rayon::prelude::*;
use std::f64::consts::PI;
use std::time::Instant;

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
        let n = self.positions.len();
        assert!(x.len() == DOF * n && y.len() == DOF * n, "apply: vectors must have length 6N");
        let t0 = Instant::now();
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
        let real = t0.elapsed().as_secs_f64();
        let mesh = self.mesh.apply_add(x, y, &mut scratch.mesh);
        FastTiming { real, mesh, total: t0.elapsed().as_secs_f64() }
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

/// Lanes of a [`PairBlock`] of `f64` (the width of an AVX2 register of `f64`).
const LANES: usize = 4;

/// Lanes of a [`PairBlock`] of `f32` (the width of an AVX2 register of `f32`).
const LANES_SINGLE: usize = 8;

/// Far-field tolerances from which the real-space pass runs in single precision: the
/// pair-frame entries and the pair's direction `(cos θ, sin θ)` are stored in `f32` (64 bytes a
/// pair image instead of 120; at N = 10⁶, 1.7 GB instead of 3.2 GB) and the pair kernel's
/// arithmetic (rotations and `M₀` products) runs in `f32` too, eight pairs to an AVX2 register
/// (relative rounding 6e-8 an operation, ≥ 16× below the tolerance); so are the sums over the
/// pairs of a particle (per-thread `f32` accumulators, added to the `f64` result once): one
/// apply moves by 2e-8 relative, and the far-field error against dense is unchanged
/// (docs/performance.md "The real-space kernel"). Tighter tolerances
/// keep `f64` throughout.
pub const SINGLE_PRECISION_TOLERANCE: f64 = 1e-6;

/// Storage and arithmetic type of the pair kernel (`f64`, or `f32` above
/// [`SINGLE_PRECISION_TOLERANCE`]).
trait Entry:
    Copy
    + Send
    + Sync
    + std::fmt::Debug
    + 'static
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Neg<Output = Self>
{
    const ZERO: Self;
    const ONE: Self;
    const TWO: Self;
    fn from_f64(v: f64) -> Self;
    fn to_f64(self) -> f64;
}

impl Entry for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const TWO: Self = 2.0;
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
}

impl Entry for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const TWO: Self = 2.0;
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
}

/// `L` pair images within `r_c`, structure of arrays: for lane `l`, `x = x_a − x_b = r (c, s)`
/// and the 12 independent entries of the block in the pair frame (see [`PairFrameBasis`]); 120
/// bytes a pair (`f64`, four lanes) or 64 (`f32`, eight lanes) instead of 36 doubles, laid out
/// so that the arithmetic of the `L` pairs runs in vector lanes. An empty lane (padding) has
/// zero entries, `b = 0` and the `a` of the lane before it: it adds exact zeros.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
struct PairBlock<T: Entry, const L: usize> {
    m: [[T; L]; 12],
    c: [T; L],
    s: [T; L],
    a: [u32; L],
    b: [u32; L],
}

/// The pair store of one precision: the blocks in runs, one a work chunk of the fill (each run
/// padded with empty lanes to whole blocks), applied as one sequence in run order. Runs let the
/// fill write every chunk's blocks in one pass without counting them first.
enum PairStore {
    Double(Vec<Vec<PairBlock<f64, LANES>>>),
    Single(Vec<Vec<PairBlock<f32, LANES_SINGLE>>>),
}

impl<T: Entry, const L: usize> PairBlock<T, L> {
    const EMPTY: Self = PairBlock { m: [[T::ZERO; L]; 12], c: [T::ONE; L], s: [T::ZERO; L], a: [0; L], b: [0; L] };

    fn set_lane(&mut self, l: usize, a: u32, b: u32, c: f64, s: f64, m: &[f64; 12]) {
        self.a[l] = a;
        self.b[l] = b;
        self.c[l] = T::from_f64(c);
        self.s[l] = T::from_f64(s);
        for (row, v) in self.m.iter_mut().zip(m) {
            row[l] = T::from_f64(*v);
        }
    }

    /// Makes lane `l` empty (zero entries, `b = 0`) with particle `a`.
    fn clear_lane(&mut self, l: usize, a: u32) {
        self.set_lane(l, a, 0, 1.0, 0.0, &[0.0; 12]);
    }
}

/// One pair image's block entries: its particles, `(cos θ, sin θ)` and `M₀`.
type PairEntry = (u32, u32, f64, f64, [f64; 12]);

/// Writes the blocks of the pair images within `r_c` into the reused runs `runs`, one run per
/// work chunk `k` (of `chunks`), in parallel: chunk `k` emits its entries through
/// `chunk_entries(k, emit)` into its own run, padded with empty lanes to a whole block, with
/// room for `estimate(k)` pairs reserved first (the run's buffer is kept from the last fill when
/// it is large enough; unused room is given back at the end). Returns the number of pairs.
fn write_runs<T: Entry, const L: usize>(
    runs: &mut Vec<Vec<PairBlock<T, L>>>,
    chunks: usize,
    estimate: impl Fn(usize) -> usize + Sync,
    chunk_entries: impl Fn(usize, &mut dyn FnMut(PairEntry)) + Sync,
) -> usize {
    runs.truncate(chunks);
    runs.resize_with(chunks, Vec::new);
    runs.par_iter_mut()
        .enumerate()
        .map(|(k, run)| {
            run.clear();
            let want = estimate(k).div_ceil(L);
            if run.capacity() < want {
                run.reserve_exact(want);
            }
            let mut block = PairBlock::EMPTY;
            let mut i = 0;
            chunk_entries(k, &mut |(a, b, cs, sn, m)| {
                block.set_lane(i % L, a, b, cs, sn, &m);
                i += 1;
                if i % L == 0 {
                    run.push(block);
                }
            });
            if i % L != 0 {
                // padding lanes take the last pair's `a` (so the block's lanes still share it)
                let a = block.a[i % L - 1];
                for l in i % L..L {
                    block.clear_lane(l, a);
                }
                run.push(block);
            }
            // the store holds no slack (giving back the tail of a large buffer is a cheap realloc)
            if run.capacity() > run.len() {
                run.shrink_to_fit();
            }
            i
        })
        .sum()
}

/// Calls `f` on the blocks `range` of the runs' sequence (the runs one after another, as one
/// sequence of blocks), in order, one slice a run it meets: how a thread of the real-space pass
/// walks its contiguous share of the pair store.
fn for_each_piece<B>(runs: &[Vec<B>], range: std::ops::Range<usize>, mut f: impl FnMut(&[B])) {
    let mut start = 0;
    for run in runs {
        let end = start + run.len();
        if end > range.start && start < range.end {
            f(&run[range.start.max(start) - start..range.end.min(end) - start]);
        }
        start = end;
    }
}

/// `y += Σ_pairs` of the real-space blocks (the runs' blocks in order, as one sequence), split
/// in one contiguous range of blocks per thread; the first range adds into `y`, the others into
/// the reusable accumulators `bufs`, summed at the end.
fn real_space_apply<T: Entry, const L: usize>(
    runs: &[Vec<PairBlock<T, L>>],
    pairs: usize,
    x: &[T],
    y: &mut [f64],
    bufs: &mut Vec<Vec<f64>>,
    kernel: fn(&[PairBlock<T, L>], &[T], &mut [f64]),
) {
    let threads = rayon::current_num_threads().max(1);
    if threads == 1 || pairs < 1000 {
        for run in runs {
            kernel(run, x, y);
        }
        return;
    }
    let len = y.len();
    let total: usize = runs.iter().map(Vec::len).sum();
    let chunk = total.div_ceil(threads);
    let used = total.div_ceil(chunk) - 1;
    bufs.resize_with(used.max(bufs.len()), Vec::new);
    bufs[..used].par_iter_mut().for_each(|b| {
        b.clear();
        b.resize(len, 0.0);
    });
    let mut outs: Vec<&mut [f64]> = Vec::with_capacity(used + 1);
    outs.push(&mut *y);
    outs.extend(bufs[..used].iter_mut().map(|b| b.as_mut_slice()));
    outs.into_par_iter().enumerate().for_each(|(t, acc)| {
        let (lo, hi) = (t * chunk, ((t + 1) * chunk).min(total));
        for_each_piece(runs, lo..hi, |piece| kernel(piece, x, acc));
    });
    let parts = &bufs[..used];
    y.par_chunks_mut(4096).enumerate().for_each(|(i, yc)| {
        for p in parts {
            for (v, a) in yc.iter_mut().zip(&p[4096 * i..]) {
                *v += a;
            }
        }
    });
}

/// The radial slots `[ψ₁..ψ₄ of UF, UC, DC]` (the real-space table order) of `d`.
fn slots_of(d: &KernelDerivatives) -> [f64; 12] {
    let mut out = [0.0; 12];
    out[..4].copy_from_slice(&d.uf[1..]);
    out[4..8].copy_from_slice(&d.uc[1..]);
    out[8..].copy_from_slice(&d.dc[1..]);
    out
}

/// Pair-frame form of the real-space block. With `R(θ)` the rotation about `z` acting on
/// `(F_x, F_y)` by `θ`, on `(s1, s2)` by `2θ` and leaving `T_z`, `s3` alone (the stresslet basis
/// is orthonormal), `M(r x̂_θ) = R(θ) M₀(r) R(θ)ᵀ` with `M₀(r) = M(r x̂)`. The mirror `y → −y`
/// splits the six DOF into the even set `{0, 3, 5}` and the odd set `{1, 2, 4}`, and reciprocity
/// (`M(−x) = M(x)ᵀ`, `−x` = rotation by π) makes the U–U and g–g parts symmetric and the U–g
/// parts antisymmetric, so `M₀` has 12 independent entries
///
/// ```text
/// even: m0 = M₀₀, m1 = M₃₃, m2 = M₃₅ = M₅₃, m3 = M₅₅, m4 = M₀₃ = −M₃₀, m5 = M₀₅ = −M₅₀
/// odd:  m6 = M₁₁, m7 = M₂₂, m8 = M₂₄ = M₄₂, m9 = M₄₄, m10 = M₁₂ = −M₂₁, m11 = M₁₄ = −M₄₁
/// ```
///
/// Each is linear in the 12 radial slots `ψ_m` with a coefficient homogeneous in `r` of degree
/// `2m − 2` (UF), `2m − 3` (UC), `2m − 4` (DC) (`kernel::v_tensors`), so `M₀(r) = Σ_j ψ_j r^{deg_j}
/// B_j` with `B_j = M₀(1)` for unit slot `j`, computed once from `kernel::pair_block`.
#[derive(Clone, Debug)]
struct PairFrameBasis {
    b: [[f64; 12]; 12],
    deg: [usize; 12],
}

const EVEN: [usize; 3] = [0, 3, 5];
const ODD: [usize; 3] = [1, 2, 4];

fn compact_of(blk: &[[f64; DOF]; DOF]) -> [f64; 12] {
    let mut m = [0.0; 12];
    for (o, set) in [(0, EVEN), (6, ODD)] {
        m[o] = blk[set[0]][set[0]];
        m[o + 1] = blk[set[1]][set[1]];
        m[o + 2] = blk[set[1]][set[2]];
        m[o + 3] = blk[set[2]][set[2]];
        m[o + 4] = blk[set[0]][set[1]];
        m[o + 5] = blk[set[0]][set[2]];
    }
    m
}

/// The full pair-frame block `M₀` from its 12 entries.
#[cfg(test)]
fn frame_matrix(m: &[f64; 12]) -> [[f64; DOF]; DOF] {
    let mut b = [[0.0; DOF]; DOF];
    for (o, set) in [(0, EVEN), (6, ODD)] {
        let [i, j, k] = set;
        b[i][i] = m[o];
        b[j][j] = m[o + 1];
        b[j][k] = m[o + 2];
        b[k][j] = m[o + 2];
        b[k][k] = m[o + 3];
        b[i][j] = m[o + 4];
        b[j][i] = -m[o + 4];
        b[i][k] = m[o + 5];
        b[k][i] = -m[o + 5];
    }
    b
}

impl PairFrameBasis {
    fn new() -> Self {
        let mut b = [[0.0; 12]; 12];
        let mut deg = [0; 12];
        for j in 0..12 {
            let mut d = KernelDerivatives::default();
            let m = j % 4 + 1;
            match j / 4 {
                0 => d.uf[m] = 1.0,
                1 => d.uc[m] = 1.0,
                _ => d.dc[m] = 1.0,
            }
            b[j] = compact_of(&pair_block([1.0, 0.0], &d));
            // slots that do not enter the block (ψ₃, ψ₄ of UF, ψ₁ of UC and DC) have a zero basis
            deg[j] = if b[j].iter().all(|&v| v == 0.0) { 0 } else { 2 * m - 2 - j / 4 };
            assert!(deg[j] <= 4);
        }
        Self { b, deg }
    }

    /// The 12 pair-frame entries at distance `r` for radial slots `d`.
    #[inline]
    fn frame_block(&self, r: f64, d: &[f64; 12]) -> [f64; 12] {
        let r2 = r * r;
        let pw = [1.0, r, r2, r2 * r, r2 * r2];
        let mut out = [0.0; 12];
        for j in 0..12 {
            let f = d[j] * pw[self.deg[j]];
            for (o, b) in out.iter_mut().zip(&self.b[j]) {
                *o += f * b;
            }
        }
        out
    }
}

/// `y_a += M(x) x_b`, `y_b += M(x)ᵀ x_a` for every pair image of `blocks`, in order, with `x`
/// in the kernel's precision `T` (the same arithmetic, pair by pair, whichever code path runs:
/// no fused multiply-adds, so the AVX2 and the generic paths give the same bits).
fn blocks_apply<T: Entry, const L: usize>(blocks: &[PairBlock<T, L>], x: &[T], y: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            unsafe { blocks_apply_avx2(blocks, x, y) };
            return;
        }
    }
    blocks_apply_generic(blocks, x, y);
}

/// Eight `f32`, 32-byte aligned (one AVX2 register): one particle's six components and two
/// zeros, the layout of `x` and of the sums of the single-precision pair kernel (whole aligned
/// registers a particle: one load, one add, one store, no partial overlaps between particles).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
struct Lane8([f32; 8]);

impl Lane8 {
    const ZERO: Self = Lane8([0.0; 8]);

    /// The six components of `v` rounded to `f32`, then two zeros.
    #[inline(always)]
    fn of(v: &[f64]) -> Self {
        let mut out = [0.0f32; 8];
        for (o, &x) in out.iter_mut().zip(&v[..DOF]) {
            *o = x as f32;
        }
        Lane8(out)
    }
}

/// `sums[t] = Σ_pairs` of the single-precision blocks (the runs' blocks in order, as one
/// sequence), split in one contiguous range of blocks per thread `t`, each thread's sums in its
/// own `f32` accumulator (zeroed by that thread first; reused across applies). Returns the
/// number of accumulators written.
fn real_space_apply_single(
    runs: &[Vec<PairBlock<f32, LANES_SINGLE>>],
    x: &[Lane8],
    sums: &mut Vec<Vec<Lane8>>,
) -> usize {
    let n = x.len();
    let total: usize = runs.iter().map(Vec::len).sum();
    let threads = if total * LANES_SINGLE < 1000 { 1 } else { rayon::current_num_threads().max(1) };
    let chunk = total.div_ceil(threads).max(1);
    let used = total.div_ceil(chunk).max(1);
    if sums.len() < used {
        sums.resize_with(used, Vec::new);
    }
    sums[..used].par_iter_mut().enumerate().for_each(|(t, acc)| {
        if acc.len() == n {
            acc.fill(Lane8::ZERO);
        } else {
            *acc = vec![Lane8::ZERO; n];
        }
        let (lo, hi) = (t * chunk, ((t + 1) * chunk).min(total));
        for_each_piece(runs, lo..hi, |piece| blocks_apply_single(piece, x, acc));
    });
    used
}

/// The single-precision pair kernel: `acc_a += M(x) x_b`, `acc_b += M(x)ᵀ x_a` for every pair
/// image of `blocks`, in `f32` (`x` and `acc` one [`Lane8`] a particle), by hand with AVX2 and
/// FMA intrinsics when the CPU has them, else the generic form [`blocks_apply_single_generic`]
/// (the same operations in the same order, fused multiply-adds included: the same bits, test
/// `single_precision_kernel_paths_agree`).
fn blocks_apply_single(blocks: &[PairBlock<f32, LANES_SINGLE>], x: &[Lane8], acc: &mut [Lane8]) {
    assert!(x.len() == acc.len() && x.len() <= i32::MAX as usize / 8, "pair kernel: vectors of one length");
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has AVX2 and FMA (checked just above).
            unsafe { blocks_apply_single_avx2(blocks, x, acc) };
            return;
        }
    }
    blocks_apply_single_generic(blocks, x, acc);
}

/// `M₀ u` (or, with `m₄, m₅, m₁₀, m₁₁` negated, `M₀ᵀ u`) in the pair frame, `f32` with fused
/// multiply-adds, in the order the AVX2 kernel uses (see [`PairFrameBasis`] for the entries).
#[inline(always)]
fn frame_multiply_fused(m: &[f32; 12], u: &[f32; DOF]) -> [f32; DOF] {
    [
        m[0].mul_add(u[0], m[4].mul_add(u[3], m[5] * u[5])),
        m[6].mul_add(u[1], m[10].mul_add(u[2], m[11] * u[4])),
        m[7].mul_add(u[2], m[8].mul_add(u[4], -(m[10] * u[1]))),
        m[1].mul_add(u[3], m[2].mul_add(u[5], -(m[4] * u[0]))),
        m[8].mul_add(u[2], m[9].mul_add(u[4], -(m[11] * u[1]))),
        m[2].mul_add(u[3], m[3].mul_add(u[5], -(m[5] * u[0]))),
    ]
}

/// The single-precision pair kernel in plain Rust (the reference of the AVX2 form, and the
/// path of CPUs without AVX2 and FMA; `mul_add` is exact there too, in software). Per pair:
/// rotate `x_b` and `x_a` into the pair frame, multiply by `M₀` and `M₀ᵀ`, rotate back; a
/// block's results for `b` are added to `acc_b` lane by lane, then its results for `a` summed
/// lane by lane in a running sum of the block sequence's current particle `a` (the pairs are
/// stored particle by particle, so most blocks continue it), added to `acc_a` once the sequence
/// moves on (lanes summed as a tree, `((0+1)+(2+3))+((4+5)+(6+7))`).
fn blocks_apply_single_generic(blocks: &[PairBlock<f32, LANES_SINGLE>], x: &[Lane8], acc: &mut [Lane8]) {
    const L: usize = LANES_SINGLE;
    let mut cur = u32::MAX;
    let mut run = [[0.0f32; L]; DOF];
    let flush = |acc: &mut [Lane8], cur: u32, run: &[[f32; L]; DOF]| {
        for (q, r) in run.iter().enumerate() {
            acc[cur as usize].0[q] += ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        }
    };
    for p in blocks {
        let mut wa = [[0.0f32; L]; DOF];
        let mut wb = [[0.0f32; L]; DOF];
        for l in 0..L {
            let (xa, xb) = (&x[p.a[l] as usize].0, &x[p.b[l] as usize].0);
            let (c, s) = (p.c[l], p.s[l]);
            let c2 = c.mul_add(c, -(s * s));
            let s2 = (2.0 * c) * s;
            let to_frame = |v: &[f32; 8]| -> [f32; DOF] {
                [
                    c.mul_add(v[0], s * v[1]),
                    c.mul_add(v[1], -(s * v[0])),
                    v[2],
                    c2.mul_add(v[3], s2 * v[4]),
                    c2.mul_add(v[4], -(s2 * v[3])),
                    v[5],
                ]
            };
            let back = |w: [f32; DOF]| -> [f32; DOF] {
                [
                    c.mul_add(w[0], -(s * w[1])),
                    s.mul_add(w[0], c * w[1]),
                    w[2],
                    c2.mul_add(w[3], -(s2 * w[4])),
                    s2.mul_add(w[3], c2 * w[4]),
                    w[5],
                ]
            };
            let m: [f32; 12] = std::array::from_fn(|j| p.m[j][l]);
            let mut mt = m;
            for j in [4, 5, 10, 11] {
                mt[j] = -m[j];
            }
            let ya = back(frame_multiply_fused(&m, &to_frame(xb)));
            let yb = back(frame_multiply_fused(&mt, &to_frame(xa)));
            for q in 0..DOF {
                wa[q][l] = ya[q];
                wb[q][l] = yb[q];
            }
        }
        for l in 0..L {
            let t = &mut acc[p.b[l] as usize].0;
            for q in 0..DOF {
                t[q] += wb[q][l];
            }
        }
        // the lanes' results for `a` into the running sums, particle by particle
        let mut rem: u32 = (1 << L) - 1;
        loop {
            let eq = (0..L).filter(|&l| p.a[l] == cur).fold(0u32, |m, l| m | 1 << l) & rem;
            if eq == rem && rem == (1 << L) - 1 {
                for q in 0..DOF {
                    for l in 0..L {
                        run[q][l] += wa[q][l];
                    }
                }
            } else if eq != 0 {
                for q in 0..DOF {
                    for l in 0..L {
                        run[q][l] += if eq >> l & 1 == 1 { wa[q][l] } else { 0.0 };
                    }
                }
            }
            rem &= !eq;
            if rem == 0 {
                break;
            }
            if cur != u32::MAX {
                flush(acc, cur, &run);
            }
            run = [[0.0; L]; DOF];
            cur = p.a[rem.trailing_zeros() as usize];
        }
    }
    if cur != u32::MAX {
        flush(acc, cur, &run);
    }
}

/// Blocks ahead of the current one whose cache lines [`blocks_apply_single_avx2`] prefetches.
#[cfg(target_arch = "x86_64")]
const BLOCK_AHEAD: usize = 8;

/// Blocks ahead of the current one whose `b` rows of `x` and of the sums
/// [`blocks_apply_single_avx2`] prefetches.
#[cfg(target_arch = "x86_64")]
const ROWS_AHEAD: usize = 3;

/// [`blocks_apply_single_generic`] in AVX2 and FMA intrinsics, eight pairs a register. Written
/// by hand because the compiler's vectorisation of the generic form leaves the gathers and the
/// scatter-adds lane by lane: here the `x` of the lanes are loaded a particle a register and
/// transposed (one broadcast for `x_a` when the block's lanes share `a`, as most do), the
/// running sums of the current `a` stay in six registers across blocks (one horizontal sum a
/// particle instead of a transpose and eight additions a block), and the results for `b` are
/// transposed in registers (8×8) and added to `acc_b` one aligned register a lane. The block
/// stream and the scattered `b` rows are prefetched in software ([`BLOCK_AHEAD`],
/// [`ROWS_AHEAD`]): the store (64 bytes a pair, 17 MB at N = 10⁴) is read once an apply, and the
/// hardware prefetcher stops at every 4 kB page (eight blocks); docs/performance.md "The real-space
/// kernel" measures it (−30 % time at 10⁴, +6.5 instructions a pair).
///
/// # Safety
/// The CPU must support AVX2 and FMA; `x.len() == acc.len() ≤ i32::MAX / 8` (checked by the
/// caller).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn blocks_apply_single_avx2(blocks: &[PairBlock<f32, LANES_SINGLE>], x: &[Lane8], acc: &mut [Lane8]) {
    use std::arch::x86_64::*;
    if blocks.is_empty() {
        return;
    }
    assert!(!x.is_empty(), "pair index beyond the vector");
    let last = _mm256_set1_epi32((x.len() - 1) as i32);
    let xp = x.as_ptr() as *const f32;
    let yp = acc.as_mut_ptr() as *mut f32;
    /// 8×8 transpose of the rows `r` (register `l` of the result holds element `l` of every row).
    #[inline(always)]
    unsafe fn transpose8(r: &[__m256; 8]) -> [__m256; 8] {
        let (t0, t1) = (_mm256_unpacklo_ps(r[0], r[1]), _mm256_unpackhi_ps(r[0], r[1]));
        let (t2, t3) = (_mm256_unpacklo_ps(r[2], r[3]), _mm256_unpackhi_ps(r[2], r[3]));
        let (t4, t5) = (_mm256_unpacklo_ps(r[4], r[5]), _mm256_unpackhi_ps(r[4], r[5]));
        let (t6, t7) = (_mm256_unpacklo_ps(r[6], r[7]), _mm256_unpackhi_ps(r[6], r[7]));
        let u0 = _mm256_shuffle_ps::<0x44>(t0, t2);
        let u1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
        let u2 = _mm256_shuffle_ps::<0x44>(t1, t3);
        let u3 = _mm256_shuffle_ps::<0xEE>(t1, t3);
        let u4 = _mm256_shuffle_ps::<0x44>(t4, t6);
        let u5 = _mm256_shuffle_ps::<0xEE>(t4, t6);
        let u6 = _mm256_shuffle_ps::<0x44>(t5, t7);
        let u7 = _mm256_shuffle_ps::<0xEE>(t5, t7);
        [
            _mm256_permute2f128_ps::<0x20>(u0, u4),
            _mm256_permute2f128_ps::<0x20>(u1, u5),
            _mm256_permute2f128_ps::<0x20>(u2, u6),
            _mm256_permute2f128_ps::<0x20>(u3, u7),
            _mm256_permute2f128_ps::<0x31>(u0, u4),
            _mm256_permute2f128_ps::<0x31>(u1, u5),
            _mm256_permute2f128_ps::<0x31>(u2, u6),
            _mm256_permute2f128_ps::<0x31>(u3, u7),
        ]
    }
    /// The six components `r` of eight lanes as eight particle rows (two zero rows padded).
    #[inline(always)]
    unsafe fn transpose(r: &[__m256; DOF]) -> [__m256; 8] {
        let z = _mm256_setzero_ps();
        transpose8(&[r[0], r[1], r[2], r[3], r[4], r[5], z, z])
    }
    /// The six components of the particles `idx` as lanes: their eight rows (one aligned load
    /// each) transposed in registers (8×8, the six columns needed) — cheaper than six
    /// `vgatherdps` of eight loads each on this machine (AMD Zen 3), and a particle's `x` is
    /// then read as one half cache line.
    #[inline(always)]
    unsafe fn load_lanes(xp: *const f32, idx: &[u32; 8]) -> [__m256; DOF] {
        let r: [__m256; 8] = std::array::from_fn(|l| _mm256_load_ps(xp.add(8 * idx[l] as usize)));
        let t = transpose8(&r);
        [t[0], t[1], t[2], t[3], t[4], t[5]]
    }
    /// `acc_i += ((r₀ + r₁) + (r₂ + r₃)) + ((r₄ + r₅) + (r₆ + r₇))`, lanes `r` of each component.
    #[inline(always)]
    unsafe fn flush(yp: *mut f32, i: u32, r: &[__m256; DOF]) {
        let h01 = _mm256_hadd_ps(r[0], r[1]);
        let h23 = _mm256_hadd_ps(r[2], r[3]);
        let h45 = _mm256_hadd_ps(r[4], r[5]);
        let q0 = _mm256_hadd_ps(h01, h23);
        let q1 = _mm256_hadd_ps(h45, _mm256_setzero_ps());
        let lo = _mm_add_ps(_mm256_castps256_ps128(q0), _mm256_extractf128_ps::<1>(q0));
        let hi = _mm_add_ps(_mm256_castps256_ps128(q1), _mm256_extractf128_ps::<1>(q1));
        let d = yp.add(8 * i as usize);
        _mm256_store_ps(d, _mm256_add_ps(_mm256_load_ps(d), _mm256_set_m128(hi, lo)));
    }
    let (mul, fma, fms) = (_mm256_mul_ps, _mm256_fmadd_ps, _mm256_fmsub_ps);
    let lane_bits = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    let mut cur = u32::MAX;
    let mut run = [_mm256_setzero_ps(); DOF];
    let bp = blocks.as_ptr();
    for (i, p) in blocks.iter().enumerate() {
        // software prefetch (no effect on the arithmetic): the block `BLOCK_AHEAD` on (its eight
        // cache lines: the hardware prefetcher stops at every 4 kB page, eight blocks) and the
        // `x` and `acc` rows of the `b` of the block `ROWS_AHEAD` on (scattered rows, read and
        // written below; `ROWS_AHEAD < BLOCK_AHEAD`, so its indices are already on their way)
        let ahead = bp.wrapping_add(i + BLOCK_AHEAD) as *const i8;
        for line in 0..8 {
            _mm_prefetch::<_MM_HINT_T0>(ahead.wrapping_add(64 * line));
        }
        if i + ROWS_AHEAD < blocks.len() {
            let next = &*bp.add(i + ROWS_AHEAD);
            for &b in &next.b {
                _mm_prefetch::<_MM_HINT_T0>(xp.add(8 * b as usize) as *const i8);
                _mm_prefetch::<_MM_HINT_T0>(yp.add(8 * b as usize) as *const i8);
            }
        }
        let av = _mm256_loadu_si256(p.a.as_ptr() as *const __m256i);
        let bv = _mm256_loadu_si256(p.b.as_ptr() as *const __m256i);
        // every index ≤ n − 1 (unsigned), or the gathers below would read outside `x`
        let top = _mm256_max_epu32(av, bv);
        let inside = _mm256_cmpeq_epi32(_mm256_min_epu32(top, last), top);
        assert!(_mm256_movemask_epi8(inside) == -1, "pair index beyond the vector");
        let a0 = p.a[0];
        let shared = _mm256_movemask_epi8(_mm256_cmpeq_epi32(av, _mm256_set1_epi32(a0 as i32))) == -1;
        let xa = if shared {
            std::array::from_fn(|q| _mm256_broadcast_ss(&*xp.add(8 * a0 as usize + q)))
        } else {
            load_lanes(xp, &p.a)
        };
        // the 12 entries are read from the block where they are used (memory operands of the
        // products: no copies of them in registers to spill)
        let m = |j: usize| _mm256_load_ps(p.m[j].as_ptr());
        let c = _mm256_load_ps(p.c.as_ptr());
        let s = _mm256_load_ps(p.s.as_ptr());
        let c2 = fms(c, c, mul(s, s));
        let s2 = mul(mul(_mm256_set1_ps(2.0), c), s);
        let to_frame = |v: &[__m256; DOF]| -> [__m256; DOF] {
            [
                fma(c, v[0], mul(s, v[1])),
                fms(c, v[1], mul(s, v[0])),
                v[2],
                fma(c2, v[3], mul(s2, v[4])),
                fms(c2, v[4], mul(s2, v[3])),
                v[5],
            ]
        };
        let back = |w: [__m256; DOF]| -> [__m256; DOF] {
            [
                fms(c, w[0], mul(s, w[1])),
                fma(s, w[0], mul(c, w[1])),
                w[2],
                fms(c2, w[3], mul(s2, w[4])),
                fma(s2, w[3], mul(c2, w[4])),
                w[5],
            ]
        };
        let multiply = |u: &[__m256; DOF]| -> [__m256; DOF] {
            [
                fma(m(0), u[0], fma(m(4), u[3], mul(m(5), u[5]))),
                fma(m(6), u[1], fma(m(10), u[2], mul(m(11), u[4]))),
                fma(m(7), u[2], fms(m(8), u[4], mul(m(10), u[1]))),
                fma(m(1), u[3], fms(m(2), u[5], mul(m(4), u[0]))),
                fma(m(8), u[2], fms(m(9), u[4], mul(m(11), u[1]))),
                fma(m(2), u[3], fms(m(3), u[5], mul(m(5), u[0]))),
            ]
        };
        // `multiply` with M₀ᵀ (m₄, m₅, m₁₀, m₁₁ negated, as the generic form does) written with
        // the signs moved into the operations, exactly: `fma(−a, b, c) = fnmadd(a, b, c)`,
        // `−(a·b)` rounds to `−round(a·b)`, `fnmadd(a, b, −c) = fnmsub(a, b, c)` (round to
        // nearest is odd-symmetric) — the same bits with no negated copies
        let fnms = _mm256_fnmsub_ps;
        let multiply_t = |u: &[__m256; DOF]| -> [__m256; DOF] {
            [
                fma(m(0), u[0], fnms(m(4), u[3], mul(m(5), u[5]))),
                fma(m(6), u[1], fnms(m(10), u[2], mul(m(11), u[4]))),
                fma(m(7), u[2], fma(m(8), u[4], mul(m(10), u[1]))),
                fma(m(1), u[3], fma(m(2), u[5], mul(m(4), u[0]))),
                fma(m(8), u[2], fma(m(9), u[4], mul(m(11), u[1]))),
                fma(m(2), u[3], fma(m(3), u[5], mul(m(5), u[0]))),
            ]
        };
        // the results for `b` first (fewer registers live at a time), then those for `a`
        let wb = back(multiply_t(&to_frame(&xa)));
        for (l, v) in transpose(&wb).iter().enumerate() {
            let d = yp.add(8 * p.b[l] as usize);
            _mm256_store_ps(d, _mm256_add_ps(_mm256_load_ps(d), *v));
        }
        let wa = back(multiply(&to_frame(&load_lanes(xp, &p.b))));
        // the lanes' results for `a` into the running sums, particle by particle
        let mut rem: i32 = 0xFF;
        loop {
            let same = _mm256_castsi256_ps(_mm256_cmpeq_epi32(av, _mm256_set1_epi32(cur as i32)));
            let eq = _mm256_movemask_ps(same) & rem;
            if eq == 0xFF {
                for q in 0..DOF {
                    run[q] = _mm256_add_ps(run[q], wa[q]);
                }
            } else if eq != 0 {
                let bits = _mm256_and_si256(_mm256_set1_epi32(eq), lane_bits);
                let mask = _mm256_castsi256_ps(_mm256_cmpeq_epi32(bits, lane_bits));
                for q in 0..DOF {
                    run[q] = _mm256_add_ps(run[q], _mm256_and_ps(wa[q], mask));
                }
            }
            rem &= !eq;
            if rem == 0 {
                break;
            }
            if cur != u32::MAX {
                flush(yp, cur, &run);
            }
            run = [_mm256_setzero_ps(); DOF];
            cur = p.a[rem.trailing_zeros() as usize];
        }
    }
    if cur != u32::MAX {
        flush(yp, cur, &run);
    }
}

/// [`blocks_apply_generic`] compiled for AVX2 (four lanes of `f64`, eight of `f32`, a register).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn blocks_apply_avx2<T: Entry, const L: usize>(blocks: &[PairBlock<T, L>], x: &[T], y: &mut [f64]) {
    blocks_apply_generic(blocks, x, y);
}

/// The pair kernel on blocks of `L`: gather `x_a`, `x_b` of the lanes, rotate into the pair
/// frames (`R(θ)ᵀ`: `(F_x, F_y)` by `θ`, `(s1, s2)` by `2θ`), multiply by `M₀` and `M₀ᵀ`
/// (reciprocity: the U–g parts change sign), rotate back and scatter-add lane by lane in `f64`
/// (so lanes sharing a particle are summed in order). The arithmetic is written across the
/// lanes (one expression per lane, as `crate::sector::SectorRotation` writes it per pair) so
/// that it vectorises.
#[inline(always)]
fn blocks_apply_generic<T: Entry, const L: usize>(blocks: &[PairBlock<T, L>], x: &[T], y: &mut [f64]) {
    for p in blocks {
        // the pairs are stored particle by particle, so most blocks share their `a` (and then
        // `x_a` is read and `y_a` written once; the sums run in the same order either way)
        let a0 = p.a[0];
        let shared_a = p.a.iter().all(|&a| a == a0) && p.b.iter().all(|&b| b != a0);
        let mut xa = [[T::ZERO; L]; DOF];
        let mut xb = [[T::ZERO; L]; DOF];
        if shared_a {
            let a = a0 as usize * DOF;
            for q in 0..DOF {
                xa[q] = [x[a + q]; L];
            }
            for l in 0..L {
                let b = p.b[l] as usize * DOF;
                let vb = &x[b..b + DOF];
                for q in 0..DOF {
                    xb[q][l] = vb[q];
                }
            }
        } else {
            for l in 0..L {
                let (a, b) = (p.a[l] as usize * DOF, p.b[l] as usize * DOF);
                let (va, vb) = (&x[a..a + DOF], &x[b..b + DOF]);
                for q in 0..DOF {
                    xa[q][l] = va[q];
                    xb[q][l] = vb[q];
                }
            }
        }
        let (c, s) = (p.c, p.s);
        // the rotation of `crate::sector::SectorRotation::new`, lane by lane
        let c2 = lanes(|l| c[l] * c[l] - s[l] * s[l]);
        let s2 = lanes(|l| T::TWO * c[l] * s[l]);
        let rot = (c, s, c2, s2);
        // M₀ᵀ: the U–g entries change sign
        let m = &p.m;
        let mut mt = *m;
        for j in [4, 5, 10, 11] {
            mt[j] = lanes(|l| -m[j][l]);
        }
        // w_a = M₀ u_b, w_b = M₀ᵀ u_a, in the pair frame
        let ya = lanes_back(rot, &lanes_frame_multiply(m, &lanes_to_frame(rot, &xb)));
        let yb = lanes_back(rot, &lanes_frame_multiply(&mt, &lanes_to_frame(rot, &xa)));
        if shared_a {
            let a = a0 as usize * DOF;
            for q in 0..DOF {
                let mut v = y[a + q];
                for l in 0..L {
                    v += ya[q][l].to_f64();
                }
                y[a + q] = v;
            }
            for l in 0..L {
                let b = p.b[l] as usize * DOF;
                for q in 0..DOF {
                    y[b + q] += yb[q][l].to_f64();
                }
            }
        } else {
            for l in 0..L {
                let (a, b) = (p.a[l] as usize * DOF, p.b[l] as usize * DOF);
                for q in 0..DOF {
                    y[a + q] += ya[q][l].to_f64();
                }
                for q in 0..DOF {
                    y[b + q] += yb[q][l].to_f64();
                }
            }
        }
    }
}

/// `[f(0), …, f(L − 1)]`.
#[inline(always)]
fn lanes<T: Entry, const L: usize>(f: impl Fn(usize) -> T) -> [T; L] {
    std::array::from_fn(f)
}

/// A rotation `(c, s, c₂, s₂)` of `crate::sector::SectorRotation`, lane by lane.
type LaneRotation<T, const L: usize> = ([T; L], [T; L], [T; L], [T; L]);

/// `crate::sector::SectorRotation::to_frame` lane by lane.
#[inline(always)]
fn lanes_to_frame<T: Entry, const L: usize>((c, s, c2, s2): LaneRotation<T, L>, v: &[[T; L]; DOF]) -> [[T; L]; DOF] {
    [
        lanes(|l| c[l] * v[0][l] + s[l] * v[1][l]),
        lanes(|l| c[l] * v[1][l] - s[l] * v[0][l]),
        v[2],
        lanes(|l| c2[l] * v[3][l] + s2[l] * v[4][l]),
        lanes(|l| c2[l] * v[4][l] - s2[l] * v[3][l]),
        v[5],
    ]
}

/// `crate::sector::SectorRotation::back` lane by lane.
#[inline(always)]
fn lanes_back<T: Entry, const L: usize>((c, s, c2, s2): LaneRotation<T, L>, w: &[[T; L]; DOF]) -> [[T; L]; DOF] {
    [
        lanes(|l| c[l] * w[0][l] - s[l] * w[1][l]),
        lanes(|l| s[l] * w[0][l] + c[l] * w[1][l]),
        w[2],
        lanes(|l| c2[l] * w[3][l] - s2[l] * w[4][l]),
        lanes(|l| s2[l] * w[3][l] + c2[l] * w[4][l]),
        w[5],
    ]
}

/// `M₀ u` in the pair frame from the 12 entries `m` (see [`PairFrameBasis`]; `M₀ᵀ u` with
/// `m₄, m₅, m₁₀, m₁₁` negated), lane by lane.
#[inline(always)]
fn lanes_frame_multiply<T: Entry, const L: usize>(m: &[[T; L]; 12], u: &[[T; L]; DOF]) -> [[T; L]; DOF] {
    [
        lanes(|l| m[0][l] * u[0][l] + m[4][l] * u[3][l] + m[5][l] * u[5][l]),
        lanes(|l| m[6][l] * u[1][l] + m[10][l] * u[2][l] + m[11][l] * u[4][l]),
        lanes(|l| m[7][l] * u[2][l] + m[8][l] * u[4][l] - m[10][l] * u[1][l]),
        lanes(|l| m[1][l] * u[3][l] + m[2][l] * u[5][l] - m[4][l] * u[0][l]),
        lanes(|l| m[8][l] * u[2][l] + m[9][l] * u[4][l] - m[11][l] * u[1][l]),
        lanes(|l| m[2][l] * u[3][l] + m[3][l] * u[5][l] - m[5][l] * u[0][l]),
    ]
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

/// Bytes of the two real-space tables on `[2, r_c]` ([`real_space_table`] and
/// [`frame_space_table`]: 12 values a node, 16 nodes a panel of width 1/4, and 8 (`f64` pair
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

/// The cell list of one pair search: the shared cell list ([`crate::geometry::CellList`]) on
/// the positions' fractional coordinates in the reduced basis (wrapped into the cell), and the
/// points packed cell by cell (members by increasing index, as the list visits them) with their
/// coordinates and cell offsets, so a search reads each neighbour cell as one contiguous run.
struct PairSearch {
    /// `start[c]..start[c + 1]`: the packed points of cell `c`.
    start: Vec<usize>,
    /// Packed: particle index, wrapped fractional coordinates (the two coordinates in separate
    /// arrays, so the distance test reads four members to a register), cell offset.
    index: Vec<u32>,
    frac0: Vec<f64>,
    frac1: Vec<f64>,
    offset: Vec<[i64; 2]>,
    cells: CellList,
    red: Lattice,
    r2: f64,
    /// The distance test runs four points to an AVX2 register (the CPU has AVX2; tests clear it
    /// to compare with the plain form).
    simd: bool,
}

impl PairSearch {
    fn new(positions: &[[f64; 2]], lattice: &Lattice, radius: f64) -> Self {
        let red = lattice.reduced();
        let split: Vec<([f64; 2], [i64; 2])> = positions
            .iter()
            .map(|&x| {
                let s = red.fractional(x);
                let o = [s[0].floor(), s[1].floor()];
                ([s[0] - o[0], s[1] - o[1]], [o[0] as i64, o[1] as i64])
            })
            .collect();
        let wrapped: Vec<[f64; 2]> = split.iter().map(|f| f.0).collect();
        let cells = CellList::build(Torus::new(lattice).widths(), &wrapped, radius, true, Insertion::Reverse);
        let n = positions.len();
        let (mut start, mut index) = (Vec::with_capacity(cells.cells() + 1), Vec::with_capacity(n));
        start.push(0);
        for c in 0..cells.cells() {
            index.extend(cells.members(c).map(|j| u32::try_from(j).expect("more particles than u32 indices")));
            start.push(index.len());
        }
        let frac0 = index.iter().map(|&j| split[j as usize].0[0]).collect();
        let frac1 = index.iter().map(|&j| split[j as usize].0[1]).collect();
        let offset = index.iter().map(|&j| split[j as usize].1).collect();
        #[cfg(target_arch = "x86_64")]
        let simd = std::arch::is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let simd = false;
        Self { start, index, frac0, frac1, offset, cells, red, r2: radius * radius, simd }
    }

    /// Number of cells.
    fn cell_count(&self) -> usize {
        self.start.len() - 1
    }

    /// Number of points in the cells `range`.
    fn members_in(&self, range: std::ops::Range<usize>) -> usize {
        self.start[range.end] - self.start[range.start]
    }

    /// Calls `visit` with every pair image `(a, b, n)` within the radius whose `a` is in cell
    /// `c` (members by increasing index), each unordered image pair once over all cells (`a < b`,
    /// or `a = b` with `n` in a half plane). The neighbours of a cell are in increasing index, so
    /// those below `a` are skipped by a binary search (and `b = a`, which can only come first,
    /// by the half-plane test); the distance test runs over the rest of the cell's members four at
    /// a time ([`Self::within`]).
    fn visit_cell(&self, c: usize, mut visit: impl FnMut(Candidate)) {
        for ia in self.start[c]..self.start[c + 1] {
            let (a, sa, oa) = (self.index[ia], [self.frac0[ia], self.frac1[ia]], self.offset[ia]);
            self.cells.for_each_neighbour_cell(sa, |cell, q| {
                let run = self.start[cell]..self.start[cell + 1];
                let mut first = run.start + self.index[run.clone()].partition_point(|&b| b < a);
                if first < run.end && self.index[first] == a && !(q[0] > 0 || (q[0] == 0 && q[1] > 0)) {
                    first += 1;
                }
                self.within(first..run.end, sa, [q[0] as f64, q[1] as f64], &mut |i| {
                    let ob = self.offset[i];
                    let n = [ob[0] - oa[0] - q[0], ob[1] - oa[1] - q[1]]
                        .map(|v| i32::try_from(v).expect("image index beyond i32: positions far outside the cell"));
                    visit(Candidate { a, b: self.index[i], n });
                });
            });
        }
    }

    /// Calls `hit(i)`, in increasing `i`, for every packed point `i` in `range` whose image
    /// `x = B(s_a − s_i − q)` lies within the radius (`|x|² < r²`, the operations in this order).
    /// With AVX2 (chosen at run time, `simd`) four points are tested to a register; the same operations
    /// in the same order (no fused multiply-adds), so both forms find the same pairs, bit for bit
    /// (test `pair_search_paths_agree`).
    #[inline]
    fn within(&self, range: std::ops::Range<usize>, sa: [f64; 2], q: [f64; 2], hit: &mut impl FnMut(usize)) {
        #[cfg(target_arch = "x86_64")]
        {
            if self.simd {
                // SAFETY: `simd` is set only when the CPU has AVX2 (`PairSearch::new`).
                unsafe { self.within_avx2(range, sa, q, hit) };
                return;
            }
        }
        self.within_generic(range, sa, q, hit);
    }

    /// The plain form of [`Self::within`] (also its tail of fewer than four points).
    #[inline(always)]
    fn within_generic(&self, range: std::ops::Range<usize>, sa: [f64; 2], q: [f64; 2], hit: &mut impl FnMut(usize)) {
        let (b1, b2) = self.red.basis();
        for i in range {
            let d = [sa[0] - self.frac0[i] - q[0], sa[1] - self.frac1[i] - q[1]];
            let x = [b1[0] * d[0] + b2[0] * d[1], b1[1] * d[0] + b2[1] * d[1]];
            if x[0] * x[0] + x[1] * x[1] < self.r2 {
                hit(i);
            }
        }
    }

    /// [`Self::within`] with four points to an AVX2 register.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn within_avx2(
        &self,
        range: std::ops::Range<usize>,
        sa: [f64; 2],
        q: [f64; 2],
        hit: &mut impl FnMut(usize),
    ) {
        use std::arch::x86_64::*;
        let (b1, b2) = self.red.basis();
        let (b10, b11, b20, b21) =
            (_mm256_set1_pd(b1[0]), _mm256_set1_pd(b1[1]), _mm256_set1_pd(b2[0]), _mm256_set1_pd(b2[1]));
        let (sa0, sa1, q0, q1) =
            (_mm256_set1_pd(sa[0]), _mm256_set1_pd(sa[1]), _mm256_set1_pd(q[0]), _mm256_set1_pd(q[1]));
        let r2 = _mm256_set1_pd(self.r2);
        let (f0, f1) = (self.frac0.as_ptr(), self.frac1.as_ptr());
        assert!(range.end <= self.frac0.len() && range.end <= self.frac1.len());
        let mut i = range.start;
        while i + 4 <= range.end {
            // SAFETY: i + 4 ≤ range.end ≤ the arrays' length (asserted above)
            let d0 = _mm256_sub_pd(_mm256_sub_pd(sa0, _mm256_loadu_pd(f0.add(i))), q0);
            let d1 = _mm256_sub_pd(_mm256_sub_pd(sa1, _mm256_loadu_pd(f1.add(i))), q1);
            let x0 = _mm256_add_pd(_mm256_mul_pd(b10, d0), _mm256_mul_pd(b20, d1));
            let x1 = _mm256_add_pd(_mm256_mul_pd(b11, d0), _mm256_mul_pd(b21, d1));
            let rr = _mm256_add_pd(_mm256_mul_pd(x0, x0), _mm256_mul_pd(x1, x1));
            let mut m = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(rr, r2)) as u32;
            while m != 0 {
                hit(i + m.trailing_zeros() as usize);
                m &= m - 1;
            }
            i += 4;
        }
        self.within_generic(i..range.end, sa, q, hit);
    }
}

/// All pair images `(a, b, n)` with `|x_a − x_b + n| < radius`, each unordered image pair once
/// (`a < b`, or `a = b` with `n` in a half plane), by the shared cell list
/// ([`crate::geometry::CellList`]) in the fractional coordinates of the reduced basis. Ordered
/// cell by cell (in the order of the cells, members by increasing index), so consecutive pairs
/// share their neighbourhoods and the real-space apply touches a narrow strip of `x` and `y` at a
/// time.
fn candidate_pairs(positions: &[[f64; 2]], lattice: &Lattice, radius: f64) -> Vec<Candidate> {
    let search = PairSearch::new(positions, lattice, radius);
    (0..search.cell_count())
        .into_par_iter()
        .flat_map_iter(|c| {
            let mut out = Vec::new();
            search.visit_cell(c, |cand| out.push(cand));
            out.into_iter()
        })
        .collect()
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
