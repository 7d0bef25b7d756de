//! Sweep files: a base scene and axes of values for scene keys, expanded into one complete
//! scene per point (`docs/studies.md` has the format).
//!
//! ```toml
//! name = "lambda_c"                   # optional (default: the file's stem)
//! base = "../run_shear.toml"          # the base scene (relative to this file), or [scene]
//! seed_axis = "particles.random.seed" # optional: the axis the report averages over
//!
//! [axes]                              # full product, the first axis slowest
//! "flow.four_roll.lambda" = [1, 0.5, 0]
//! particles.random.area_fraction = [0.2, 0.4]   # dotted keys: the same as quoted ones
//! contact = [{ model = "hard" }, { model = "asperity", force_factor = 2e-4 }]  # tables merge
//!
//! [[points]]                          # and/or an explicit list (each crossed with the axes)
//! "contact.roughness" = 1e-2
//! ```
//!
//! Rules (each refusal names the axis or the point): an axis is a non-empty array of values of
//! one type, without repeats; the table an axis key sits in must exist in the base scene (a
//! sweep sets keys inside the base scene's tables and never creates a table, so a misspelt
//! table name cannot silently add one); the key itself may be new (`run.max_step`), and then
//! the scene parser (every table `deny_unknown_fields`) refuses a name it does not know; a value
//! must have the base value's type (numbers: integer or float); every point's scene must parse
//! and validate ([`Scene::from_toml_str`]) and have a `[run]` table.

use crate::error::InputError;
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// One axis of a sweep: a scene key path and its values.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// Dotted scene key, e.g. `flow.four_roll.lambda`.
    pub key: String,
    /// The values, in the file's order.
    pub values: Vec<Value>,
}

/// One point of a sweep: its name, the parameters that make it, and its complete scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    /// Position in the sweep (0-based): Slurm's `SLURM_ARRAY_TASK_ID`.
    pub index: usize,
    /// Directory name (`p000`, `p001`, …; zero-padded to the width of the count).
    pub name: String,
    /// `(key, value)` of every axis and list entry, in the sweep's order.
    pub params: Vec<(String, Value)>,
    /// The complete scene text written to the point's `scene.toml`.
    pub scene_text: String,
}

/// A parsed, expanded and validated sweep.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The sweep's name.
    pub name: String,
    /// The product axes (may be empty with an explicit list).
    pub axes: Vec<Axis>,
    /// The key averaged over by the report (`seed_axis`, default the one axis whose key
    /// ends in `.seed`), if any.
    pub seed_axis: Option<String>,
    /// The points, in order.
    pub points: Vec<Point>,
    /// Every parameter key, in order (axes of the list first, then product axes).
    pub keys: Vec<String>,
    /// The run's strain of each point (from its `[run]`), for the cost estimate.
    pub strains: Vec<f64>,
    /// Sphere count of each point.
    pub sizes: Vec<usize>,
    /// Slurm settings of the sweep file (`[slurm]`).
    pub slurm: SlurmSettings,
    /// Files removed from a point's directory once its run has finished (`discard`): what a
    /// study kept in a repository does not need of a finished point (its checkpoint, the
    /// per-sample microstructure counts, …). Not part of the hash: it changes no result.
    pub discard: Vec<String>,
    /// FNV-1a of the expansion (names and scene texts of all points): a sweep directory holds
    /// one sweep, recognised by this hash.
    pub hash: String,
}

/// The optional `[slurm]` table of a sweep file (each can be overridden on the command line).
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SlurmSettings {
    /// Wall-time limit of one array task, `HH:MM:SS` or `D-HH:MM:SS` (default `24:00:00`).
    pub time: Option<String>,
    /// CPUs per task (default 1): the run's threads.
    pub cpus_per_task: Option<usize>,
    /// Array tasks running at once (`%K`; default: no throttle).
    pub max_running: Option<usize>,
    /// Seconds before the limit at which Slurm sends SIGUSR1 (default 300): the run then
    /// finishes its output interval, checkpoints and exits 75, and the task requeues itself.
    pub signal_lead_seconds: Option<u64>,
    /// `--partition`.
    pub partition: Option<String>,
    /// `--account`.
    pub account: Option<String>,
    /// Further `#SBATCH` options, verbatim (e.g. `"--mem=2G"`).
    pub extra: Option<Vec<String>>,
}

/// Seconds of a Slurm time limit: `M`, `M:S`, `H:M:S`, `D-H`, `D-H:M` or `D-H:M:S`, digits
/// only, minutes and seconds below 60 after the first field, hours below 24 after days, and
/// more than zero (0 means "no limit" to Slurm, where the lead signal never comes).
pub fn slurm_time_seconds(t: &str) -> Result<u64, String> {
    let bad = |why: &str| format!("{t:?} is not a Slurm time limit ({why}; e.g. 24:00:00 or 1-12:00:00)");
    let (days, rest) = match t.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, t),
    };
    let num = |s: &str| -> Result<u64, String> {
        if s.is_empty() || s.len() > 9 || !s.chars().all(|c| c.is_ascii_digit()) {
            return Err(bad("digits only"));
        }
        s.parse::<u64>().map_err(|_| bad("digits only"))
    };
    let parts = rest.split(':').map(num).collect::<Result<Vec<u64>, String>>()?;
    let below = |x: u64, n: u64, what: &str| if x < n { Ok(x) } else { Err(bad(&format!("{what} must be below {n}"))) };
    let secs = match (days, parts.as_slice()) {
        (None, [m]) => m * 60,
        (None, [m, s]) => m * 60 + below(*s, 60, "seconds")?,
        (None, [h, m, s]) => h * 3600 + below(*m, 60, "minutes")? * 60 + below(*s, 60, "seconds")?,
        (Some(d), [h]) => num(d)? * 86400 + below(*h, 24, "hours")? * 3600,
        (Some(d), [h, m]) => num(d)? * 86400 + below(*h, 24, "hours")? * 3600 + below(*m, 60, "minutes")? * 60,
        (Some(d), [h, m, s]) => {
            num(d)? * 86400
                + below(*h, 24, "hours")? * 3600
                + below(*m, 60, "minutes")? * 60
                + below(*s, 60, "seconds")?
        }
        _ => return Err(bad("at most three fields H:M:S")),
    };
    if secs == 0 {
        return Err(bad("zero is no limit at all"));
    }
    Ok(secs)
}

/// Refuses a string that would not stay one `#SBATCH` value: empty, or with a character
/// outside `allowed` (control characters — a newline would start a shell line — never pass).
fn slurm_word(key: &str, v: &str, allowed: impl Fn(char) -> bool, what: &str) -> Result<(), InputError> {
    if v.is_empty() || v.len() > 256 || v.chars().any(|c| c.is_control() || !allowed(c)) {
        return Err(err(key, format!("= {v:?} is not {what}")));
    }
    Ok(())
}

impl SlurmSettings {
    /// Checks every value before a script is written: the time limit's format, counts of at
    /// least 1, a signal lead shorter than the limit and within Slurm's 65535 s, and names
    /// made of the characters Slurm names use (`extra`: an option `-…` without control
    /// characters), so no value can add a line to the script.
    pub fn validate(&self) -> Result<(), InputError> {
        let limit = match &self.time {
            Some(t) => Some(slurm_time_seconds(t).map_err(|e| err("slurm.time", e))?),
            None => None,
        };
        if self.cpus_per_task == Some(0) {
            return Err(err("slurm.cpus_per_task", "must be at least 1"));
        }
        if self.max_running == Some(0) {
            return Err(err("slurm.max_running", "must be at least 1 (tasks running at once)"));
        }
        if let Some(l) = self.signal_lead_seconds {
            if !(1..=65535).contains(&l) {
                return Err(err("slurm.signal_lead_seconds", format!("= {l} must lie in [1, 65535] (Slurm's range)")));
            }
            if limit.is_some_and(|t| l >= t) {
                return Err(err("slurm.signal_lead_seconds", format!("= {l} s is not shorter than the time limit")));
            }
        }
        let name_char = |c: char| c.is_ascii_alphanumeric() || "_.-,:@+=".contains(c);
        if let Some(p) = &self.partition {
            slurm_word("slurm.partition", p, name_char, "a Slurm partition name (letters, digits, _ . - ,)")?;
        }
        if let Some(a) = &self.account {
            slurm_word("slurm.account", a, name_char, "a Slurm account name (letters, digits, _ . - ,)")?;
        }
        for (i, x) in self.extra.iter().flatten().enumerate() {
            slurm_word(&format!("slurm.extra[{i}]"), x, |c| c != '\\', "an sbatch option without control characters")?;
            if !x.starts_with('-') {
                return Err(err(format!("slurm.extra[{i}]"), format!("= {x:?} is not an sbatch option (-… or --…)")));
            }
        }
        Ok(())
    }
}

/// Checks a sweep's name: it names a Slurm job and appears in the emitted scripts, so it is
/// letters, digits and `_ . - + , = @` (the default, the sweep file's stem, too).
fn check_name(name: &str) -> Result<(), InputError> {
    slurm_word(
        "name",
        name,
        |c| c.is_ascii_alphanumeric() || "_.-+,=@".contains(c),
        "a sweep name (letters, digits, _ . - + , = @; it names the Slurm job)",
    )
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    name: Option<String>,
    base: Option<PathBuf>,
    scene: Option<Table>,
    seed_axis: Option<String>,
    axes: Option<Table>,
    points: Option<Vec<Table>>,
    slurm: Option<SlurmSettings>,
    discard: Option<Vec<String>>,
}

/// The error of a sweep file: `what` names the axis, point or key.
fn err(what: impl Into<String>, why: impl Into<String>) -> InputError {
    InputError::new(what, why)
}

/// Flattens `[axes]` (or a `[[points]]` entry) into `(dotted key, value)` leaves: tables are
/// walked; in `[axes]` an array is a leaf (the axis), in a point every non-table is.
fn flatten(prefix: &str, t: &Table, axes: bool, out: &mut Vec<(String, Value)>) {
    for (k, v) in t {
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            Value::Table(sub) if !(axes && sub.is_empty()) => flatten(&key, sub, axes, out),
            _ => out.push((key, v.clone())),
        }
    }
}

/// The TOML type of a value for the type checks (integers and floats are both numbers).
fn kind(v: &Value) -> &'static str {
    match v {
        Value::Integer(_) | Value::Float(_) => "a number",
        Value::String(_) => "a string",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a date",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

/// Sets `key` (dotted) to `value` in `tree`: every table on the way must exist (a sweep never
/// creates one); the last key may be new. A table value is merged key by key into an existing
/// table. A value's type must match the base's (numbers: integer or float).
pub fn set_key(tree: &mut Table, key: &str, value: &Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("`{key}` is not a dotted key path (an empty part)"));
    }
    let mut t = tree;
    for (i, p) in parts[..parts.len() - 1].iter().enumerate() {
        let path = parts[..=i].join(".");
        t = match t.get_mut(*p) {
            Some(Value::Table(sub)) => sub,
            Some(other) => return Err(format!("`{path}` is {} in the base scene, not a table", kind(other))),
            None => {
                return Err(format!(
                    "the base scene has no table `{path}`: a sweep sets keys inside the base scene's tables and never creates one (add `[{path}]` to the base scene if it is meant)"
                ))
            }
        };
    }
    let last = parts[parts.len() - 1];
    match (t.get_mut(last), value) {
        (Some(Value::Table(existing)), Value::Table(new)) => {
            for (k, v) in new {
                set_key(existing, k, v).map_err(|e| format!("{key}.{k}: {e}"))?;
            }
            Ok(())
        }
        (Some(old), new) if kind(old) != kind(new) => {
            Err(format!("the value {} is {} but the base scene's `{key}` is {}", inline(new), kind(new), kind(old)))
        }
        (_, new) => {
            t.insert(last.to_string(), new.clone());
            Ok(())
        }
    }
}

/// A value as inline TOML (`0.5`, `"hard"`, `{ model = "hard" }`): how parameters are shown.
pub fn inline(v: &Value) -> String {
    match v {
        Value::String(s) => format!("{s:?}"),
        Value::Float(f) => format!("{f:?}"),
        Value::Table(t) => {
            let parts: Vec<String> = t.iter().map(|(k, v)| format!("{k} = {}", inline(v))).collect();
            format!("{{ {} }}", parts.join(", "))
        }
        Value::Array(a) => format!("[{}]", a.iter().map(inline).collect::<Vec<_>>().join(", ")),
        other => other.to_string(),
    }
}

/// Reads, expands and validates the sweep file at `path`: every point's scene is built and
/// checked before anything is written or run.
pub fn load(path: &Path) -> Result<Sweep, InputError> {
    let text = crate::scene::read_input(path, "sweep file")?;
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "sweep".into());
    parse(&text, dir, &stem)
}

/// Parses sweep text; `dir` resolves `base` and relative `particles.file` paths, `default_name`
/// names a sweep without `name`.
///
/// ```
/// use monolayer_sd::study::sweep::parse;
/// use std::path::Path;
/// let text = r#"
/// [scene]
/// fluid = { viscosity = 1.0 }
/// particles = { radius = 1.0, random = { n = 50, area_fraction = 0.2, seed = 1 } }
/// domain = { kind = "reproducing" }
/// flow = { four_roll = { lambda = 0.0, rate = 1.0 } }
/// run = { strain = 2.0, output_every = 0.1 }
/// [axes]
/// "flow.four_roll.lambda" = [1.0, 0.0, -0.5]
/// "particles.random.seed" = [1, 2]
/// "#;
/// let sw = parse(text, Path::new("."), "lambda_seed")?;
/// // the full product, the first axis slowest; every point's scene parsed and validated
/// assert_eq!(sw.points.len(), 6);
/// assert_eq!(sw.points[2].name, "p002");
/// assert_eq!(sw.points[2].params[0].1.as_float(), Some(0.0));
/// assert_eq!(sw.points[2].params[1].1.as_integer(), Some(1));
/// assert_eq!(sw.seed_axis.as_deref(), Some("particles.random.seed"));
/// assert_eq!((sw.strains[5], sw.sizes[5]), (2.0, 50));
/// // a value the scene refuses is named with its point
/// let bad = text.replace("-0.5", "-2.0");
/// assert!(parse(&bad, Path::new("."), "bad").unwrap_err().to_string().contains("point p004"));
/// # Ok::<(), monolayer_sd::error::InputError>(())
/// ```
pub fn parse(text: &str, dir: &Path, default_name: &str) -> Result<Sweep, InputError> {
    let f: SweepFile = toml::from_str(text).map_err(|e| err("sweep file", e.to_string().trim().to_string()))?;
    let name = f.name.clone().unwrap_or_else(|| default_name.to_string());
    check_name(&name)?;
    let slurm = f.slurm.clone().unwrap_or_default();
    slurm.validate()?;
    let (mut base, base_dir) = match (&f.base, &f.scene) {
        (Some(b), None) => {
            let p = dir.join(b);
            let t = crate::scene::read_input(&p, "the base scene")
                .map_err(|e| err("base", format!("{}: {}", e.what, e.why)))?;
            let tree: Table =
                toml::from_str(&t).map_err(|e| err("base", format!("{}: {}", p.display(), e.to_string().trim())))?;
            (tree, p.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from(".")))
        }
        (None, Some(s)) => (s.clone(), dir.to_path_buf()),
        (Some(_), Some(_)) => {
            return Err(err("base", "give either `base = \"scene.toml\"` or a [scene] table, not both"))
        }
        (None, None) => return Err(err("base", "is missing: give `base = \"scene.toml\"` or a [scene] table")),
    };
    // a point's scene lives in another directory: a relative positions file is made absolute
    if let Some(Value::Table(p)) = base.get_mut("particles") {
        if let Some(Value::String(file)) = p.get_mut("file") {
            let abs = base_dir.join(&*file);
            let abs = std::fs::canonicalize(&abs).unwrap_or(abs);
            *file = abs.to_string_lossy().into_owned();
        }
    }
    let mut axes = Vec::new();
    let mut leaves = Vec::new();
    if let Some(a) = &f.axes {
        flatten("", a, true, &mut leaves);
    }
    for (key, v) in leaves {
        let values = match v {
            Value::Array(vs) => vs,
            other => {
                return Err(err(
                    format!("axes.{key}"),
                    format!("must be an array of values (e.g. [{}]), got {}", inline(&other), kind(&other)),
                ))
            }
        };
        if values.is_empty() {
            return Err(err(format!("axes.{key}"), "is empty: an axis needs at least one value"));
        }
        let k0 = kind(&values[0]);
        if let Some(bad) = values.iter().find(|v| kind(v) != k0) {
            return Err(err(
                format!("axes.{key}"),
                format!("mixes types: {} is {} but {} is {k0}", inline(bad), kind(bad), inline(&values[0])),
            ));
        }
        axes.push(Axis { key, values });
    }
    let list: Vec<Vec<(String, Value)>> = match &f.points {
        Some(ps) if ps.is_empty() => return Err(err("points", "is an empty list")),
        Some(ps) => ps
            .iter()
            .map(|t| {
                let mut l = Vec::new();
                flatten("", t, false, &mut l);
                l
            })
            .collect(),
        None if axes.is_empty() => {
            return Err(err("axes", "the sweep has no [axes] and no [[points]]: nothing to vary"))
        }
        None => vec![Vec::new()],
    };
    for (i, l) in list.iter().enumerate() {
        if l.is_empty() && f.points.is_some() {
            return Err(err(format!("points[{i}]"), "sets no key"));
        }
        if let Some((k, _)) = l.iter().find(|(k, _)| axes.iter().any(|a| &a.key == k)) {
            return Err(err(format!("points[{i}].{k}"), "is also an axis; set it in one place only"));
        }
    }
    let mut keys: Vec<String> = Vec::new();
    for l in &list {
        for (k, _) in l {
            if !keys.contains(k) {
                keys.push(k.clone());
            }
        }
    }
    keys.extend(axes.iter().map(|a| a.key.clone()));
    let seed_axis = match &f.seed_axis {
        Some(k) if !keys.contains(k) => {
            return Err(err("seed_axis", format!("{k:?} is not an axis or a point key of this sweep")))
        }
        Some(k) => Some(k.clone()),
        None => {
            let seeds: Vec<&String> = keys.iter().filter(|k| k.ends_with(".seed")).collect();
            (seeds.len() == 1).then(|| seeds[0].clone())
        }
    };
    let count = point_count(&list, &axes)?;
    check_repeats(&list, &axes)?;
    let width = (count.max(1) - 1).to_string().len().max(3);
    let mut points = Vec::with_capacity(count);
    let mut strains = Vec::with_capacity(count);
    let mut sizes = Vec::with_capacity(count);
    let per_list: usize = axes.iter().map(|a| a.values.len()).product();
    let mut inputs: Vec<Vec<String>> = Vec::with_capacity(count);
    let mut file_hashes = std::collections::HashMap::new();
    for l in &list {
        for j in 0..per_list {
            // mixed-radix digits of j, the last axis fastest
            let mut idx = vec![0usize; axes.len()];
            let mut rest = j;
            for (d, a) in axes.iter().enumerate().rev() {
                idx[d] = rest % a.values.len();
                rest /= a.values.len();
            }
            let index = points.len();
            let name = format!("p{index:0width$}");
            let mut params: Vec<(String, Value)> = l.clone();
            params.extend(axes.iter().zip(&idx).map(|(a, &i)| (a.key.clone(), a.values[i].clone())));
            let shown = params.iter().map(|(k, v)| format!("{k} = {}", inline(v))).collect::<Vec<_>>().join(", ");
            let what = |k: &str| format!("point {name} ({shown}): {k}");
            let mut tree = base.clone();
            for (k, v) in &params {
                set_key(&mut tree, k, v).map_err(|e| err(what(&format!("axis `{k}`")), e))?;
            }
            let scene_text =
                toml::to_string(&tree).map_err(|e| err(what("scene"), format!("cannot be written as TOML: {e}")))?;
            let scene = Scene::from_toml_str(&scene_text, &base_dir).map_err(|e| err(what(&e.what), e.why))?;
            // the cell a run needs (a periodic domain must be "reproducing"): refused now, not
            // when the point runs
            scene.run_cell().map_err(|e| err(what(&e.what), e.why))?;
            let Some(run) = &scene.run else {
                return Err(err(what("run"), "the scene has no [run] table: every point of a sweep is a run"));
            };
            inputs.push(input_hashes(&scene_text, &base_dir, &mut file_hashes).map_err(|e| err(what(&e.what), e.why))?);
            strains.push(run.strain);
            sizes.push(scene.suspension.len());
            points.push(Point { index, name, params, scene_text });
        }
    }
    let mut h = crate::output::Fnv64::default();
    for (p, files) in points.iter().zip(&inputs) {
        h.update(p.name.as_bytes());
        h.update(&[0]);
        h.update(p.scene_text.as_bytes());
        h.update(&[0]);
        // the bytes of the files it reads (particles.file), not only their paths
        for f in files {
            h.update(f.as_bytes());
            h.update(&[0]);
        }
    }
    let discard = check_discard(f.discard.unwrap_or_default())?;
    Ok(Sweep { name, axes, seed_axis, points, keys, strains, sizes, slurm, discard, hash: h.hex() })
}

/// The most points a sweep expands to.
pub const MAX_POINTS: usize = 1_000_000;

/// The point count, `list × Π axis lengths`, in checked arithmetic and refused above
/// [`MAX_POINTS`] before anything per point (or per pair of values) is done.
fn point_count(list: &[Vec<(String, Value)>], axes: &[Axis]) -> Result<usize, InputError> {
    let count = axes.iter().try_fold(list.len(), |c, a| c.checked_mul(a.values.len()).filter(|&c| c <= MAX_POINTS));
    count.ok_or_else(|| {
        let shown: Vec<String> = axes.iter().map(|a| a.values.len().to_string()).collect();
        err(
            "axes",
            format!(
                "expand to more than {MAX_POINTS} points ({} list entries × axes of {}), the limit of a sweep",
                list.len(),
                shown.join(" × ")
            ),
        )
    })
}

/// Refuses a value listed twice on an axis and two `[[points]]` entries that set the same
/// keys to the same values (they would be two runs of one point, reported as two seeds): a
/// hash set of each value's inline TOML, linear in the values.
fn check_repeats(list: &[Vec<(String, Value)>], axes: &[Axis]) -> Result<(), InputError> {
    for a in axes {
        let mut seen = std::collections::HashSet::with_capacity(a.values.len());
        for v in &a.values {
            if !seen.insert(inline(v)) {
                return Err(err(format!("axes.{}", a.key), format!("lists the value {} twice", inline(v))));
            }
        }
    }
    let mut seen = std::collections::HashMap::with_capacity(list.len());
    for (i, l) in list.iter().enumerate() {
        let mut entry: Vec<String> = l.iter().map(|(k, v)| format!("{k} = {}", inline(v))).collect();
        entry.sort();
        if let Some(j) = seen.insert(entry.join(", "), i) {
            return Err(err(
                format!("points[{i}]"),
                format!(
                    "repeats points[{j}] (the same keys and values): one point would run twice and count as two seeds"
                ),
            ));
        }
    }
    Ok(())
}

/// The FNV-1a hashes of the input files a point's scene reads (`particles.file`), each file
/// read once per sweep (`cache`, by path).
fn input_hashes(
    scene_text: &str,
    base_dir: &Path,
    cache: &mut std::collections::HashMap<PathBuf, String>,
) -> Result<Vec<String>, InputError> {
    let toml: Table = toml::from_str(scene_text).map_err(|e| err("scene", e.to_string()))?;
    let Some(file) = toml.get("particles").and_then(|p| p.get("file")).and_then(Value::as_str) else {
        return Ok(Vec::new());
    };
    let path = base_dir.join(file);
    if let Some(h) = cache.get(&path) {
        return Ok(vec![h.clone()]);
    }
    let files = crate::scene::input_files(scene_text, base_dir)?;
    let hashes: Vec<String> = files.into_iter().map(|(_, h)| h).collect();
    if let Some(h) = hashes.first() {
        cache.insert(path, h.clone());
    }
    Ok(hashes)
}

/// `manifest.json` of a sweep directory: what the sweep is (its hash, name, keys, points with
/// their parameters) and every command line that prepared or ran it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    /// The sweep's name.
    pub name: String,
    /// [`Sweep::hash`].
    pub sweep_hash: String,
    /// The sweep file it was made from (as given).
    pub sweep_file: String,
    /// Parameter keys, in order.
    pub keys: Vec<String>,
    /// The seed axis (the report averages over it).
    pub seed_axis: Option<String>,
    /// The points: name, index and parameters (as JSON).
    pub points: Vec<ManifestPoint>,
    /// Every invocation that used this directory: command line, version, git commit.
    pub invocations: Vec<Invocation>,
}

/// A point as the manifest lists it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ManifestPoint {
    /// Directory name under `points/`.
    pub name: String,
    /// Position in the sweep.
    pub index: usize,
    /// Parameters as `[key, value]` pairs (JSON values), in the sweep's order.
    pub params: Vec<(String, serde_json::Value)>,
}

/// One command that prepared or ran a sweep directory.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Invocation {
    /// The command line, argument by argument.
    pub command_line: Vec<String>,
    /// Crate version.
    pub version: String,
    /// Git commit of the binary.
    pub git_commit: String,
}

impl Manifest {
    /// The manifest of `sweep` read from `sweep_file`.
    pub fn new(sweep: &Sweep, sweep_file: &str) -> Self {
        let points = sweep
            .points
            .iter()
            .map(|p| ManifestPoint {
                name: p.name.clone(),
                index: p.index,
                params: p
                    .params
                    .iter()
                    .map(|(k, v)| (k.clone(), serde_json::to_value(v).unwrap_or(serde_json::Value::Null)))
                    .collect(),
            })
            .collect();
        Self {
            name: sweep.name.clone(),
            sweep_hash: sweep.hash.clone(),
            sweep_file: sweep_file.to_string(),
            keys: sweep.keys.clone(),
            seed_axis: sweep.seed_axis.clone(),
            points,
            invocations: Vec::new(),
        }
    }

    /// Reads `DIR/manifest.json`.
    pub fn read(dir: &Path) -> anyhow::Result<Self> {
        use anyhow::Context;
        let p = dir.join("manifest.json");
        let text = std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
        serde_json::from_str(&text).with_context(|| format!("{} is not a sweep manifest", p.display()))
    }
}

/// The lock file of a sweep directory (held by the process that prepares or runs it); the only
/// entry a fresh sweep directory may hold.
pub const LOCK_FILE: &str = "sweep.lock";

/// Refuses a directory that exists, is not empty (but for [`LOCK_FILE`]) and holds no sweep
/// (no `manifest.json`): a sweep never writes into someone else's directory, not even its lock.
pub fn refuse_foreign(dir: &Path) -> anyhow::Result<()> {
    use anyhow::{bail, Context};
    if dir.join("manifest.json").exists() || !dir.exists() {
        return Ok(());
    }
    let mut entries = std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))?;
    if entries.any(|e| e.map_or(true, |e| e.file_name() != LOCK_FILE)) {
        bail!(
            "{} exists, is not empty and holds no sweep (no manifest.json): refusing to write into it; choose another --out",
            dir.display()
        );
    }
    Ok(())
}

/// The directory of point `name` in the sweep directory `dir`.
pub fn point_dir(dir: &Path, name: &str) -> PathBuf {
    dir.join("points").join(name)
}

/// Writes the sweep into `dir`: `manifest.json` (with `invocation` appended), and per point
/// `points/NAME/scene.toml` and `params.json`. Refuses — before writing anything — a directory
/// holding another sweep (a different manifest hash), a non-empty directory without a
/// manifest, and a point whose `scene.toml` differs from this sweep's.
pub fn prepare(sweep: &Sweep, dir: &Path, sweep_file: &str, invocation: Invocation) -> anyhow::Result<Manifest> {
    use crate::output::write_atomically;
    use anyhow::{bail, Context};
    let mut manifest = Manifest::new(sweep, sweep_file);
    if dir.join("manifest.json").exists() {
        let old = Manifest::read(dir)?;
        if old.sweep_hash != sweep.hash {
            bail!(
                "{} holds another sweep (`{}` from {}, hash {}; this sweep `{}` has hash {}): nothing was written; choose another --out",
                dir.display(),
                old.name,
                old.sweep_file,
                old.sweep_hash,
                sweep.name,
                sweep.hash
            );
        }
        manifest.invocations = old.invocations;
    } else {
        refuse_foreign(dir)?;
    }
    for p in &sweep.points {
        let scene = point_dir(dir, &p.name).join("scene.toml");
        if let Ok(old) = std::fs::read_to_string(&scene) {
            if old != p.scene_text {
                bail!(
                    "{} differs from point {}'s scene of this sweep (edited by hand?): refusing to overwrite it",
                    scene.display(),
                    p.name
                );
            }
        }
    }
    // the manifest first: a preparation cut short (a full disk) leaves a directory that the
    // same sweep recognises and completes
    std::fs::create_dir_all(dir.join("points")).with_context(|| format!("creating {}", dir.display()))?;
    manifest.invocations.push(invocation);
    write_atomically(&dir.join("manifest.json"), serde_json::to_string_pretty(&manifest)?.as_bytes())?;
    for (p, mp) in sweep.points.iter().zip(&manifest.points) {
        let pd = point_dir(dir, &p.name);
        std::fs::create_dir_all(&pd).with_context(|| format!("creating {}", pd.display()))?;
        let scene = pd.join("scene.toml");
        if !scene.exists() {
            write_atomically(&scene, p.scene_text.as_bytes())?;
        }
        let params: serde_json::Map<String, serde_json::Value> = mp.params.iter().cloned().collect();
        let json = serde_json::json!({ "point": p.name, "index": p.index, "sweep": sweep.name, "params": params });
        write_atomically(&pd.join("params.json"), serde_json::to_string_pretty(&json)?.as_bytes())?;
    }
    Ok(manifest)
}

/// The files a sweep itself reads or writes in a point's directory: never discarded.
const KEPT: [&str; 4] = ["scene.toml", "params.json", "summary.json", "failed.json"];

/// Checks `discard`: plain file names of a point's directory, none of [`KEPT`].
fn check_discard(names: Vec<String>) -> Result<Vec<String>, InputError> {
    for n in &names {
        if n.is_empty() || n.contains('/') || n.contains('\\') || n == "." || n == ".." {
            return Err(err("discard", format!("{n:?} is not a file name of a point's directory")));
        }
        if KEPT.contains(&n.as_str()) {
            return Err(err("discard", format!("{n:?} is what the sweep reads to know a point's state: it is kept")));
        }
    }
    Ok(names)
}

/// Removes the sweep's `discard` files from the finished point directory `pd` (those that are
/// there); a point that has not finished is left alone (its checkpoint is what resumes it).
pub fn discard_finished(sweep: &Sweep, pd: &Path) -> std::io::Result<()> {
    if point_state(pd) != PointState::Complete {
        return Ok(());
    }
    for n in &sweep.discard {
        match std::fs::remove_file(pd.join(n)) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
            _ => {}
        }
    }
    Ok(())
}

/// The state of one point's directory.
#[derive(Clone, Debug, PartialEq)]
pub enum PointState {
    /// `summary.json` is there (written atomically, last: the run finished).
    Complete,
    /// A checkpoint but no summary: started and interrupted (a resume continues it).
    Interrupted,
    /// `failed.json` (written by `sweep` when a run exited with an error), no summary.
    Failed(String),
    /// Not started.
    Pending,
}

/// The state of the point directory `pd`.
pub fn point_state(pd: &Path) -> PointState {
    if pd.join("summary.json").is_file() {
        PointState::Complete
    } else if let Ok(t) = std::fs::read_to_string(pd.join("failed.json")) {
        let msg = serde_json::from_str::<serde_json::Value>(&t)
            .ok()
            .and_then(|v| v["message"].as_str().map(str::to_string))
            .unwrap_or(t);
        PointState::Failed(msg)
    } else if pd.join("checkpoint.json").is_file() {
        PointState::Interrupted
    } else {
        PointState::Pending
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_key_refuses_a_missing_table_and_a_type_change_but_adds_a_leaf() {
        let mut t: Table =
            toml::from_str("[run]\nstrain = 1.0\n[flow]\nfour_roll = { lambda = 0.5, rate = 1.0 }").unwrap();
        assert!(set_key(&mut t, "run.max_step", &Value::Float(0.1)).is_ok());
        assert!(set_key(&mut t, "flow.four_roll.lambda", &Value::Integer(1)).is_ok());
        let e = set_key(&mut t, "contact.roughness", &Value::Float(0.01)).unwrap_err();
        assert!(e.contains("no table `contact`"), "{e}");
        let e = set_key(&mut t, "run.strain", &Value::String("x".into())).unwrap_err();
        assert!(e.contains("is a string but"), "{e}");
        let e = set_key(&mut t, "run.strain.x", &Value::Float(1.0)).unwrap_err();
        assert!(e.contains("not a table"), "{e}");
    }
}
