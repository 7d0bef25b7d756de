//! Scaffolding of the `monolayer-sd sweep` and `report` tests: the tiny sweep (9 spheres, fast
//! solver, strain 0.15) and the commands that run and report it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The release binary, without the thread and CI variables of the environment it runs in.
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_monolayer-sd"));
    c.env_remove("RAYON_NUM_THREADS").env_remove("SLURM_CPUS_PER_TASK").env_remove("CI");
    c
}

pub fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("monolayer-sd-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// A sweep file of 9 lubricated spheres at c = 0.3 in a four-roll flow (λ = 0.5), solved by the
/// fast method: `head` before the scene (name, discard), `run` the `[scene.run]` keys past
/// `strain` (which is `strain`), `axes` the `[axes]` table.
pub fn sweep_text(head: &str, strain: f64, run: &str, axes: &str) -> String {
    format!(
        r#"{head}
[scene.fluid]
viscosity = 1.0
[scene.particles]
radius = 1.0
random = {{ n = 9, area_fraction = 0.3, seed = 1 }}
[scene.domain]
kind = "reproducing"
[scene.flow]
four_roll = {{ lambda = 0.5, rate = 1.0 }}
[scene.hydrodynamics]
lubrication = true
method = "fast"
[scene.run]
strain = {strain}
output_every = 0.05
checkpoint_every = 1
{run}[axes]
{axes}"#
    )
}

/// The tiny sweep: 3 λ × 2 c × 2 seeds = 12 runs of 9 spheres to strain 0.15.
pub static SWEEP: std::sync::LazyLock<String> = std::sync::LazyLock::new(|| {
    sweep_text(
        r#"name = "tiny""#,
        0.15,
        "",
        r#""flow.four_roll.lambda" = [1, 0.5, 0]
particles.random.area_fraction = [0.2, 0.3]
"particles.random.seed" = [1, 2]
"#,
    )
});

pub fn sweep_file(d: &Path) -> PathBuf {
    let f = d.join("tiny.toml");
    std::fs::write(&f, SWEEP.as_str()).unwrap();
    f
}

/// `sweep FILE --out OUT --jobs 2 --threads 2`, not yet run.
pub fn sweep_command(file: &Path, out: &Path) -> Command {
    let mut c = bin();
    c.arg("sweep").arg(file).arg("--out").arg(out).args(["--jobs", "2", "--threads", "2"]);
    c
}

pub fn sweep(file: &Path, out: &Path, extra: &[&str]) -> Output {
    sweep_command(file, out).args(extra).output().unwrap()
}

pub fn report(d: &Path) -> ReportFiles {
    let o = bin().arg("report").arg(d).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let mut files: ReportFiles = std::fs::read_dir(d.join("report"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect();
    files.sort();
    files
}

pub fn summaries(d: &Path) -> usize {
    (0..12).filter(|i| d.join(format!("points/p{i:03}/summary.json")).is_file()).count()
}

/// The files of a report: (name, bytes), sorted.
pub type ReportFiles = Vec<(String, Vec<u8>)>;
