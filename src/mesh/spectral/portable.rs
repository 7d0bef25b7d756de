//! The portable kernels of the spectral mesh: the mode multiply, the spread and the
//! interpolation (ES window weights of `W` points a direction, rows wrapped periodically), and
//! the blocked FFT row passes. `super::avx2` holds their AVX2/FMA builds; `super` dispatches
//! between them through [`crate::cpu`].

use super::*;

impl SpectralMesh {
    /// See [`Self::multiply`]. Modes adjacent in the spectrum (most: a column's retained modes
    /// are two runs of consecutive `j₂`) are multiplied two at a time, four lanes wide
    /// ([`mode_multiply_lanes`]) in `V`, the others one at a time in `S` (of the same lane
    /// family: the same bits as two at a time).
    #[inline(always)]
    pub(super) fn multiply_generic<V: PairLanes, S: PairLanes>(&self, lo: usize, part: &mut [&mut [Complex<f64>]]) {
        let zero = Complex::new(0.0, 0.0);
        let len = part[0].len();
        let first = self.modes.partition_point(|md| (md.idx as usize) < lo);
        let last = self.modes.partition_point(|md| (md.idx as usize) < lo + len);
        let modes = &self.modes[first..last];
        let mut cursor = 0;
        let mut m = 0;
        while m < modes.len() {
            let md = &modes[m];
            let i = md.idx as usize - lo;
            if i > cursor {
                // (most modes follow the previous one: no call for an empty gap)
                for piece in part.iter_mut() {
                    piece[cursor..i].fill(zero);
                }
            }
            match modes.get(m + 1) {
                Some(me) if me.idx == md.idx + 1 => {
                    let (ka, kb) = (self.wave_vector(md.n), self.wave_vector(me.n));
                    let k = [0, 1].map(|d| V::from_array([ka[d], ka[d], kb[d], kb[d]]));
                    let a = std::array::from_fn(|c| V::from_array([md.a[c], md.a[c], me.a[c], me.a[c]]));
                    let sv = std::array::from_fn(|f| {
                        let (u, v) = (part[f][i], part[f][i + 1]);
                        V::from_array([u.re, u.im, v.re, v.im])
                    });
                    let o = mode_multiply_lanes(k, &a, &sv);
                    for (piece, v) in part.iter_mut().zip(o) {
                        let v = v.to_array();
                        piece[i] = Complex::new(v[0], v[1]);
                        piece[i + 1] = Complex::new(v[2], v[3]);
                    }
                    cursor = i + 2;
                    m += 2;
                }
                _ => {
                    let k = self.wave_vector(md.n).map(S::splat);
                    let a = md.a.map(S::splat);
                    let sv = std::array::from_fn(|f| S::from_array([part[f][i].re, part[f][i].im, 0.0, 0.0]));
                    let o = mode_multiply_lanes(k, &a, &sv);
                    for (piece, v) in part.iter_mut().zip(o) {
                        let v = v.to_array();
                        piece[i] = Complex::new(v[0], v[1]);
                    }
                    cursor = i + 1;
                    m += 1;
                }
            }
        }
        for piece in part.iter_mut() {
            piece[cursor..].fill(zero);
        }
    }

    /// [`Self::spread_range_generic`] for the window width (a constant row length for the
    /// common widths, so the row loops unroll).
    #[inline(always)]
    pub(super) fn spread_range_any(&self, x: &[f64], range: std::ops::Range<usize>, shared: &SharedField) {
        match self.window.width() {
            4 => self.spread_range_generic::<8>(x, range, shared),
            5 => self.spread_range_generic::<10>(x, range, shared),
            6 => self.spread_range_generic::<12>(x, range, shared),
            7 => self.spread_range_generic::<14>(x, range, shared),
            8 => self.spread_range_generic::<16>(x, range, shared),
            _ => self.spread_range_generic::<0>(x, range, shared),
        }
    }

    /// Per particle: the `6w` products `φ(a) v_f` of its first-axis weights and six moments
    /// (laid out as the field's three complex lines are, `p[2w q + 2a + c]` for `f = 2q + c`)
    /// once, then each of its `w` rows adds `φ(b) p` to three runs of `2w` consecutive entries
    /// of the field (one contiguous vector loop a line). `L` is `2w` when known at compile
    /// time, else 0.
    #[inline(always)]
    pub(super) fn spread_range_generic<const L: usize>(
        &self,
        x: &[f64],
        range: std::ops::Range<usize>,
        shared: &SharedField,
    ) {
        let [m1, m2] = self.m;
        let (w, len) = if L == 0 { (self.window.width(), 2 * self.window.width()) } else { (L / 2, L) };
        let mut prod = [0.0; DOF * MAX_WIDTH];
        let prod = &mut prod[..PAIRS * len];
        for i in range {
            // the sources are read in mesh order, scattered in `x`: fetch ahead
            if let Some(&q) = self.order.get(i + PREFETCH_AHEAD) {
                prefetch_particle(x.as_ptr(), q as usize);
            }
            let p = self.order[i] as usize;
            let v: &[f64; DOF] = x[DOF * p..DOF * (p + 1)].try_into().unwrap();
            if v.iter().all(|&c| c == 0.0) {
                continue;
            }
            let [a0, b0] = self.starts[i];
            let wt = &self.weights[2 * w * i..2 * w * (i + 1)];
            let (w1, w2) = wt.split_at(w);
            // φ(a) twice (for the two fields of a complex point), then each line's products
            // as one elementwise loop (written per (a, f) the compiler built them scalar)
            let mut wdup = [0.0; 2 * MAX_WIDTH];
            for (j, d) in wdup[..len].iter_mut().enumerate() {
                *d = w1[j / 2];
            }
            for q in 0..PAIRS {
                let vq = [v[2 * q], v[2 * q + 1]];
                for (j, pq) in prod[len * q..len * (q + 1)].iter_mut().enumerate() {
                    *pq = wdup[j] * vq[j & 1];
                }
            }
            if a0 + w > m1 {
                // the window wraps around the row's end (a few particles in M₁/w)
                spread_wrapped(shared, prod, a0, b0, w2, m2);
                continue;
            }
            let mut row = b0;
            for &wb in w2 {
                // SAFETY: row `row` is written only by this task while its colour runs (see
                // `spread`), and lies inside the buffer.
                let line = unsafe { shared.row(row) };
                // (the three lines by index: a loop over chunks of the row was not unrolled)
                for q in 0..PAIRS {
                    let lo = 2 * (m1 * q + a0);
                    add_scaled(&mut line[lo..lo + len], wb, &prod[len * q..len * (q + 1)]);
                }
                row += 1;
                if row == m2 {
                    row = 0;
                }
            }
        }
    }

    /// [`Self::interpolate_generic`] for the window width (see [`Self::spread_range_any`]).
    #[inline(always)]
    pub(super) fn interpolate_any(&self, g: &[f64], first: usize, out: &mut [[f64; DOF]]) {
        match self.window.width() {
            4 => self.interpolate_generic::<8>(g, first, out),
            5 => self.interpolate_generic::<10>(g, first, out),
            6 => self.interpolate_generic::<12>(g, first, out),
            7 => self.interpolate_generic::<14>(g, first, out),
            8 => self.interpolate_generic::<16>(g, first, out),
            _ => self.interpolate_generic::<0>(g, first, out),
        }
    }

    /// Per particle: the `w` rows of its window, weighted by `φ(b)`, summed into `6w` partial
    /// sums (three contiguous vector loops a row, one a complex line: the transpose of the
    /// spreading), then the six values `Σ_a φ(a) s[2w q + 2a + c]`, `f = 2q + c`. `L` is `2w`
    /// when known at compile time, else 0.
    #[inline(always)]
    pub(super) fn interpolate_generic<const L: usize>(&self, g: &[f64], first: usize, out: &mut [[f64; DOF]]) {
        let [m1, m2] = self.m;
        let (w, len) = if L == 0 { (self.window.width(), 2 * self.window.width()) } else { (L / 2, L) };
        let mut sums = [0.0; DOF * MAX_WIDTH];
        let sums = &mut sums[..PAIRS * len];
        for (i, val) in (first..).zip(out.iter_mut()) {
            let [a0, b0] = self.starts[i];
            let wt = &self.weights[2 * w * i..2 * w * (i + 1)];
            let (w1, w2) = wt.split_at(w);
            if a0 + w > m1 {
                // the window wraps around the row's end (a few particles in M₁/w)
                interpolate_wrapped(g, sums, a0, b0, w2, [m1, m2]);
            } else {
                sums.fill(0.0);
                let mut row = b0;
                for &wb in w2 {
                    let line = &g[DOF * row * m1..DOF * (row + 1) * m1];
                    for q in 0..PAIRS {
                        let (lo, sq) = (2 * (m1 * q + a0), &mut sums[len * q..len * (q + 1)]);
                        for (s, &v) in sq.iter_mut().zip(&line[lo..lo + len]) {
                            *s += wb * v;
                        }
                    }
                    row += 1;
                    if row == m2 {
                        row = 0;
                    }
                }
            }
            let mut acc = [0.0; DOF];
            for (q, sq) in sums.chunks_exact(len).enumerate() {
                for (sa, &wa) in sq.chunks_exact(2).zip(w1) {
                    acc[2 * q] += wa * sa[0];
                    acc[2 * q + 1] += wa * sa[1];
                }
            }
            *val = acc;
        }
    }

    /// See [`Self::forward_block`].
    #[inline(always)]
    pub(super) fn forward_block_any(
        &self,
        lines: &mut [Complex<f64>],
        j0: usize,
        scratch: &mut [Complex<f64>],
        outs: &[SharedSpectrum],
    ) {
        let [m1, m2] = self.m;
        let used1 = self.used1;
        let plan = &self.plans.fwd1;
        let rows = lines.len() / (PAIRS * m1);
        // lines[(PAIRS r + p) M₁ + j₁] = g_{2p} + i g_{2p+1} at (j₁, j₀ + r)
        plan.process_with_scratch(lines, scratch);
        for n1 in 0..used1 {
            let nm = (m1 - n1) % m1;
            for p in 0..PAIRS {
                // SAFETY: entries j₂ ∈ [j0, j0 + rows) of every column belong to this
                // block of rows only; they lie inside the spectrum (n₁ < used1, j₂ < M₂).
                let (ca, cb) =
                    unsafe { (outs[2 * p].range(n1 * m2 + j0, rows), outs[2 * p + 1].range(n1 * m2 + j0, rows)) };
                for (r, (a, b)) in ca.iter_mut().zip(cb.iter_mut()).enumerate() {
                    let o = (PAIRS * r + p) * m1;
                    let (z, w) = (lines[o + n1], lines[o + nm].conj());
                    *a = (z + w) * 0.5;
                    let d = (z - w) * 0.5;
                    *b = Complex::new(d.im, -d.re);
                }
            }
        }
    }

    /// See [`Self::inverse_block`].
    #[inline(always)]
    pub(super) fn inverse_block_any(
        &self,
        spectra: &[Vec<Complex<f64>>],
        j0: usize,
        scratch: &mut [Complex<f64>],
        lines: &mut [Complex<f64>],
    ) {
        let [m1, m2] = self.m;
        let used1 = self.used1;
        let zero = Complex::new(0.0, 0.0);
        let plan = &self.plans.inv1;
        let rows = lines.len() / (PAIRS * m1);
        for line in lines.chunks_exact_mut(m1) {
            line[used1..m1 + 1 - used1].fill(zero);
        }
        for n1 in 0..used1 {
            for p in 0..PAIRS {
                let ca = &spectra[2 * p][n1 * m2 + j0..n1 * m2 + j0 + rows];
                let cb = &spectra[2 * p + 1][n1 * m2 + j0..n1 * m2 + j0 + rows];
                for (r, (&a, &b)) in ca.iter().zip(cb).enumerate() {
                    let o = (PAIRS * r + p) * m1;
                    if n1 == 0 {
                        // the n₁ = 0 entries of a real signal are real (round-off aside)
                        lines[o] = Complex::new(a.re, b.re);
                    } else {
                        lines[o + n1] = Complex::new(a.re - b.im, a.im + b.re);
                        lines[o + m1 - n1] = Complex::new(a.re + b.im, b.re - a.im);
                    }
                }
            }
        }
        plan.process_with_scratch(lines, scratch);
    }
}

/// `d += w p` entry by entry, four at a time (all four loaded before any is stored, so that the
/// compiler vectorises it: written as one loop it stayed scalar, the field reached through a raw
/// pointer, see [`SharedField`]).
#[inline(always)]
pub(super) fn add_scaled(d: &mut [f64], w: f64, p: &[f64]) {
    let mut dc = d.chunks_exact_mut(4);
    let mut pc = p.chunks_exact(4);
    for (d4, p4) in (&mut dc).zip(&mut pc) {
        let v: [f64; 4] = std::array::from_fn(|i| d4[i] + w * p4[i]);
        d4.copy_from_slice(&v);
    }
    for (x, &y) in dc.into_remainder().iter_mut().zip(pc.remainder()) {
        *x += w * y;
    }
}

/// The rows of [`SpectralMesh::spread_range_generic`] for a window that wraps around the end of
/// the rows (start `a0`, first row `b0`, row weights `w2`, products `prod` of the three lines,
/// `M₂` rows): the same additions entry by entry, the column index wrapped. Kept out of line so
/// that the common path is not burdened with its set-up.
#[inline(never)]
pub(super) fn spread_wrapped(shared: &SharedField, prod: &[f64], a0: usize, b0: usize, w2: &[f64], m2: usize) {
    let m1 = shared.m1;
    let len = prod.len() / PAIRS;
    let mut row = b0;
    for &wb in w2 {
        // SAFETY: as in `spread_range_generic`.
        let line = unsafe { shared.row(row) };
        for (q, pq) in prod.chunks_exact(len).enumerate() {
            let lq = &mut line[2 * m1 * q..2 * m1 * (q + 1)];
            let (head, tail) = pq.split_at(2 * (m1 - a0));
            for (d, &p) in lq[2 * a0..].iter_mut().zip(head) {
                *d += wb * p;
            }
            for (d, &p) in lq.iter_mut().zip(tail) {
                *d += wb * p;
            }
        }
        row = if row + 1 == m2 { 0 } else { row + 1 };
    }
}

/// The partial sums of [`SpectralMesh::interpolate_generic`] for a window that wraps around the
/// end of the rows (see [`spread_wrapped`]): `sums` set to `Σ_b φ(b) g(b, a)` line by line, in
/// the same order as the common path.
#[inline(never)]
pub(super) fn interpolate_wrapped(g: &[f64], sums: &mut [f64], a0: usize, b0: usize, w2: &[f64], m: [usize; 2]) {
    let [m1, m2] = m;
    let len = sums.len() / PAIRS;
    sums.fill(0.0);
    let mut row = b0;
    for &wb in w2 {
        let line = &g[DOF * row * m1..DOF * (row + 1) * m1];
        for (q, sq) in sums.chunks_exact_mut(len).enumerate() {
            let lq = &line[2 * m1 * q..2 * m1 * (q + 1)];
            let (head, tail) = sq.split_at_mut(2 * (m1 - a0));
            for (s, &v) in head.iter_mut().zip(&lq[2 * a0..]) {
                *s += wb * v;
            }
            for (s, &v) in tail.iter_mut().zip(lq) {
                *s += wb * v;
            }
        }
        row = if row + 1 == m2 { 0 } else { row + 1 };
    }
}

/// Particles ahead (in mesh order) whose entries of the particle-ordered `x` or `y` are
/// prefetched while spreading or adding the interpolated values (the mesh order visits `x`, `y`
/// in a scattered order, and at N = 10⁵ two thirds of the spreading's time was that load's miss).
pub(super) const PREFETCH_AHEAD: usize = 8;

/// Hints the CPU to fetch the six entries of particle `p` of the 6N-vector at `base` into the
/// cache (both cache lines they may span). No effect on any value: a prefetch never faults and
/// the address is only computed (wrapping), never dereferenced.
#[inline(always)]
pub(super) fn prefetch_particle(base: *const f64, p: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let at = base.wrapping_add(DOF * p);
        // SAFETY: `_mm_prefetch` (SSE, part of x86_64) is a hint; it has no architectural
        // effect and does not fault on any address.
        unsafe {
            _mm_prefetch(at.cast::<i8>(), _MM_HINT_T0);
            _mm_prefetch(at.wrapping_add(DOF - 1).cast::<i8>(), _MM_HINT_T0);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (base, p);
}
