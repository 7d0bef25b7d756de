//! The two-body data computed once and embedded in the library: the power-series coefficients
//! of the 22 functions from the twin-multipole recurrences ([`super::recurrence`], 0.3–0.6 s)
//! and the cubic-Hermite table built from them ([`super::table`], 20–40 ms), read at first use
//! from `twobody_tables.bin` (`include_bytes!`, 0.3 MB) in well under a millisecond.
//!
//! # File format
//!
//! Little-endian: the 8 bytes `MSD2BODY`, four `u64` (format version, number of coefficients a
//! function `N_TERMS + 1`, [`NFUN`], table nodes [`N_NODES`]), two `f64` ([`XI_MIN`],
//! [`XI_MAX`]), then `f64`: the coefficients function by function (`c[i][m]`), the table values
//! node by node (`val[j][i]`), the table derivatives likewise. [`EMBEDDED_FNV1A64`] is the
//! FNV-1a 64 hash of the whole file, checked before use.
//!
//! # Keeping it equal to the computation
//!
//! The unit test `embedded_tables_equal_the_recomputed_ones` recomputes both from the recurrences
//! and requires the coefficients bit for bit (they are sums and products only) and the table to
//! 1e-15 (it goes through `exp` and `ln`; on the machine that wrote the file, bit for bit). After a
//! change to the recurrences, the series or the table, regenerate the file with
//!
//! ```text
//! cargo test --release --lib twobody::data -- --ignored --exact twobody::data::tests::regenerate_embedded_tables
//! ```
//!
//! and put the hash it prints into [`EMBEDDED_FNV1A64`].

use super::recurrence::{series_coefficients, SeriesData, NFUN, N_TERMS};
use super::table::{Table, N_NODES, XI_MAX, XI_MIN};
use std::sync::OnceLock;

const MAGIC: &[u8; 8] = b"MSD2BODY";
const VERSION: u64 = 1;

/// FNV-1a 64 of `twobody_tables.bin`.
pub(crate) const EMBEDDED_FNV1A64: u64 = 0x2d50_ca7b_699d_8934;

static EMBEDDED: &[u8] = include_bytes!("twobody_tables.bin");

fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The data the file holds.
pub(crate) struct TwoBodyData {
    /// Series coefficients `c[i][m]`, `m = 0..=N_TERMS`.
    pub(crate) coefficients: Vec<Vec<f64>>,
    /// The Hermite table.
    pub(crate) table: Table,
}

impl TwoBodyData {
    /// Computes everything from the recurrences (the slow route the file replaces).
    pub(crate) fn compute() -> Self {
        let coefficients = series_coefficients(N_TERMS);
        let data = SeriesData::from_coefficients(coefficients.clone());
        let table = Table::build_from(&data);
        Self { coefficients, table }
    }

    /// The file's bytes.
    pub(crate) fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        out.extend_from_slice(MAGIC);
        for v in [VERSION, (N_TERMS + 1) as u64, NFUN as u64, N_NODES as u64] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        let mut put = |x: f64| out.extend_from_slice(&x.to_le_bytes());
        put(XI_MIN);
        put(XI_MAX);
        for c in &self.coefficients {
            c.iter().for_each(|&x| put(x));
        }
        let (val, der) = self.table.nodes();
        for v in val.iter().chain(der) {
            v.iter().for_each(|&x| put(x));
        }
        out
    }

    /// Reads the file's bytes, checking the header against this build's constants.
    fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        let expected = 8 + 4 * 8 + 2 * 8 + 8 * (NFUN * (N_TERMS + 1) + 2 * N_NODES * NFUN);
        if bytes.len() != expected || &bytes[..8] != MAGIC {
            return Err(format!("{} bytes, expected {expected} starting with MSD2BODY", bytes.len()));
        }
        let word = |k: usize| u64::from_le_bytes(bytes[8 + 8 * k..16 + 8 * k].try_into().expect("8 bytes"));
        let header = [word(0), word(1), word(2), word(3)];
        if header != [VERSION, (N_TERMS + 1) as u64, NFUN as u64, N_NODES as u64] {
            return Err(format!("header {header:?} does not match this build"));
        }
        let mut x = bytes[40..].chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")));
        let mut next = || x.next().expect("length checked");
        if (next(), next()) != (XI_MIN, XI_MAX) {
            return Err("table range does not match this build".into());
        }
        let coefficients: Vec<Vec<f64>> = (0..NFUN).map(|_| (0..=N_TERMS).map(|_| next()).collect()).collect();
        let mut node = || -> [f64; NFUN] { std::array::from_fn(|_| next()) };
        let val: Vec<[f64; NFUN]> = (0..N_NODES).map(|_| node()).collect();
        let der: Vec<[f64; NFUN]> = (0..N_NODES).map(|_| node()).collect();
        Ok(Self { coefficients, table: Table::from_nodes(val, der) })
    }
}

/// The embedded data, decoded on first use. Panics if the file does not carry
/// [`EMBEDDED_FNV1A64`] or does not match this build's constants (a build error, not an input
/// error: regenerate the file as the module documentation says).
pub(crate) fn embedded() -> &'static TwoBodyData {
    static DATA: OnceLock<TwoBodyData> = OnceLock::new();
    DATA.get_or_init(|| {
        let h = fnv1a64(EMBEDDED);
        assert_eq!(
            h, EMBEDDED_FNV1A64,
            "src/twobody/twobody_tables.bin has FNV-1a 64 {h:#018x}, not {EMBEDDED_FNV1A64:#018x}: regenerate it (src/twobody/data.rs)"
        );
        TwoBodyData::from_bytes(EMBEDDED)
            .unwrap_or_else(|e| panic!("src/twobody/twobody_tables.bin: {e}; regenerate it (src/twobody/data.rs)"))
    })
}

/// The shared series data with [`N_TERMS`] terms, from the coefficients embedded in the library
/// (equal bit for bit to [`series_coefficients`]`(N_TERMS)`, tested), derived on
/// first use.
pub(crate) fn series_data() -> &'static SeriesData {
    static DATA: std::sync::OnceLock<SeriesData> = std::sync::OnceLock::new();
    DATA.get_or_init(|| SeriesData::from_coefficients(embedded().coefficients.clone()))
}

/// The shared table: the one embedded in the library , decoded on first use.
pub(crate) fn table() -> &'static Table {
    &embedded().table
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_tables_equal_the_recomputed_ones() {
        let t0 = std::time::Instant::now();
        let fresh = TwoBodyData::compute();
        let t1 = std::time::Instant::now();
        let e = embedded();
        let t2 = std::time::Instant::now();
        println!(
            "recomputed in {:.3} s, embedded decoded in {:.2e} s",
            (t1 - t0).as_secs_f64(),
            (t2 - t1).as_secs_f64()
        );
        for i in 0..NFUN {
            for m in 0..=N_TERMS {
                assert_eq!(
                    fresh.coefficients[i][m].to_bits(),
                    e.coefficients[i][m].to_bits(),
                    "coefficient {m} of function {i}"
                );
            }
        }
        let ((fv, fd), (ev, ed)) = (fresh.table.nodes(), e.table.nodes());
        let h = fresh.table.step();
        let (mut worst, mut differing) = (0.0f64, 0usize);
        for j in 0..N_NODES {
            for i in 0..NFUN {
                let scale = fv[j][i].abs() + h * fd[j][i].abs();
                let err = ((fv[j][i] - ev[j][i]).abs() + h * (fd[j][i] - ed[j][i]).abs()) / scale;
                worst = worst.max(err);
                differing +=
                    usize::from(fv[j][i].to_bits() != ev[j][i].to_bits() || fd[j][i].to_bits() != ed[j][i].to_bits());
            }
        }
        println!(
            "table: {differing} of {} node entries differ in any bit, worst relative difference {worst:.2e}",
            N_NODES * NFUN
        );
        assert!(worst <= 1e-15, "embedded table differs from the recomputed one by {worst:.3e}");
    }

    /// Writes `src/twobody/twobody_tables.bin` from the recurrences and prints its hash. Ignored:
    /// it rewrites a source file (run by hand when the recurrences change); the test above checks
    /// the embedded table against the recomputed one in the suite.
    #[test]
    #[ignore]
    fn regenerate_embedded_tables() {
        let bytes = TwoBodyData::compute().to_bytes();
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/src/twobody/twobody_tables.bin");
        let tmp = format!("{path}.tmp");
        std::fs::write(&tmp, &bytes).expect("writing the table");
        std::fs::rename(&tmp, path).expect("renaming the table");
        println!("wrote {path}: {} bytes, EMBEDDED_FNV1A64 = {:#018x}", bytes.len(), fnv1a64(&bytes));
    }
}
