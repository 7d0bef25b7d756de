//! Reading the input files a scene names: the scene text itself, a CSV of centres, and their
//! fingerprints.

use super::SceneFile;
use crate::error::InputError;
use std::path::{Path, PathBuf};

/// The largest input file read (bytes): a scene, a sweep file or a positions file. 256 MiB
/// holds the centres of 10⁶ spheres several times over (≈ 40 bytes a line).
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

/// Reads an input file as UTF-8 text, at most [`MAX_INPUT_BYTES`], a leading byte-order mark
/// dropped; refuses devices (`/dev/zero` would never end) and directories. `what` names the
/// file in the error (`scene file`, `particles.file`, ...).
pub fn read_input(path: &Path, what: &str) -> Result<String, InputError> {
    use std::io::Read;
    let what = format!("{what} {}", path.display());
    let fail = |why: String| InputError::new(&what, why);
    let meta = std::fs::metadata(path).map_err(|e| fail(format!("cannot be read: {e}")))?;
    let ft = meta.file_type();
    if ft.is_dir() {
        return Err(fail("is a directory, not a file".into()));
    }
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_char_device() || ft.is_block_device() || ft.is_socket() {
            return Err(fail("is a device or a socket, not a file".into()));
        }
    }
    let too_big = || fail(format!("is larger than {} MiB, the limit of an input file", MAX_INPUT_BYTES >> 20));
    if meta.len() > MAX_INPUT_BYTES {
        return Err(too_big());
    }
    let f = std::fs::File::open(path).map_err(|e| fail(format!("cannot be read: {e}")))?;
    let mut bytes = Vec::new();
    f.take(MAX_INPUT_BYTES + 1).read_to_end(&mut bytes).map_err(|e| fail(format!("cannot be read: {e}")))?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(too_big());
    }
    let text = String::from_utf8(bytes).map_err(|e| fail(format!("is not UTF-8 text: {e}")))?;
    Ok(match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_string(),
        None => text,
    })
}

/// The input files a scene text names (`particles.file`, resolved against `base_dir`), each
/// with the FNV-1a hash of its bytes: what a checkpoint and a sweep manifest fingerprint
/// besides the scene's text, so an edited positions file is another scene.
pub fn input_files(text: &str, base_dir: &Path) -> Result<Vec<(PathBuf, String)>, InputError> {
    let f: SceneFile = toml::from_str(text).map_err(|e| InputError::new("scene", e.to_string().trim().to_string()))?;
    let Some(file) = f.particles.file else { return Ok(Vec::new()) };
    let path = base_dir.join(file);
    let text = read_input(&path, "particles.file")?;
    let mut h = crate::output::Fnv64::default();
    h.update(text.as_bytes());
    Ok(vec![(path, h.hex())])
}

/// Reads a CSV file of centres: one `x, y` per line (comma or white space), `#` comments,
/// an optional header line of names (no field of it a number; a first line with a number in
/// it is data, and an error if it does not parse). A byte-order mark is dropped.
pub fn read_positions_csv(path: &Path) -> Result<Vec<[f64; 2]>, InputError> {
    let what = format!("particles.file ({})", path.display());
    let text = read_input(path, "particles.file")?;
    let mut out = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(|c: char| c == ',' || c.is_whitespace()).filter(|s| !s.is_empty()).collect();
        let nums: Result<Vec<f64>, _> = fields.iter().map(|s| s.parse::<f64>()).collect();
        match nums {
            Ok(v) if v.len() == 2 => out.push([v[0], v[1]]),
            Ok(v) => {
                return Err(InputError::new(
                    &what,
                    format!("line {}: expected 2 numbers (x, y), found {}", ln + 1, v.len()),
                ))
            }
            // a header: no field of it is a number
            Err(_) if out.is_empty() && ln == 0 && fields.iter().all(|f| f.parse::<f64>().is_err()) => continue,
            Err(e) => return Err(InputError::new(&what, format!("line {}: {e}", ln + 1))),
        }
    }
    Ok(out)
}
