//! The report of a sweep directory: every finished point's steady-state averages gathered into
//! tables and plots, averaged over the seed axis.
//!
//! Points that differ only in the seed axis form a group. For each measure (the viscosity
//! ratio `η/((10/3)μac)`, the normal stress differences `N_in` and `N_out` — the summary's
//! `normal_in_plane` and `normal_out_of_plane`, over `μaγ̇c` — the contacts per particle and,
//! when `microstructure.json` is there, the global and mean local bond order `ψ6`, `psi6_local`;
//! and the rate `α` of the summary's
//! fit of the start-up transient) a group reports the mean over its
//! finished seeds and its standard error: across seeds (`s/√n`, `s` the sample standard
//! deviation) when there are at least two, else the run's own block-averaged error over its
//! steady window. Points that never became steady (the summary's `steady_state.warning`),
//! failed, were interrupted or never ran are flagged.
//!
//! The output is deterministic — the manifest's order, fixed float formats, no wall times — so
//! an interrupted and resumed sweep reports byte for byte what an uninterrupted one does.

use super::sweep::{point_dir, point_state, Manifest, PointState};
use crate::output::plots::{errorbar_plot, ErrorSeries};
use crate::output::write_atomically;
use anyhow::Context;
use serde_json::Value;
use std::path::Path;

/// A mean and its standard error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Mean.
    pub mean: f64,
    /// Standard error of the mean.
    pub standard_error: f64,
    /// Runs (seeds) it is made of.
    pub runs: usize,
}

/// What one finished point reports.
#[derive(Clone, Debug, PartialEq)]
struct PointResult {
    window: (f64, f64),
    steady_warning: Option<String>,
    measures: Vec<Option<(f64, f64)>>,
    /// What of this point's files could not be used (flagged; a measure left out).
    problems: Vec<String>,
}

/// The measures of a report: column name, and where the value sits (`summary.json` path, or
/// `microstructure.<key>` for the window means of `microstructure.json`). `N1 = Σ11 − Σ22` and `N2 = Σ22 − Σzz` are the normal stress
/// differences in the frame where the flow's rate of strain is simple shear's (1 flow, 2
/// gradient), over `μaγ̇c`; `contact_viscosity_ratio` is the contact forces' part of the
/// viscosity ratio (rough spheres). `alpha` is the rate of the start-up transient, the summary's
/// exponential fit `η(γ) = η∞ + (η0 − η∞) e^{−αγ}` over the whole run (`rheology::fit_transient`,
/// null when the rate sits on the search bounds): one number per run, so its standard error is
/// the spread across seeds only.
const MEASURES: [(&str, &str); 10] = [
    ("viscosity_ratio", "terminal.viscosity_ratio"),
    ("N_in", "terminal.normal_in_plane"),
    ("N_out", "terminal.normal_out_of_plane"),
    ("N1", "terminal.N1"),
    ("N2", "terminal.N2"),
    ("contact_viscosity_ratio", "contact.viscosity_ratio"),
    ("contacts_per_particle", "contact.contacts_per_particle"),
    ("psi6", "microstructure.psi6"),
    ("psi6_local", "microstructure.psi6_local"),
    ("alpha", "transient_fit.alpha"),
];

/// One row of the report: the parameters other than the seed, and the measures over the seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct Group {
    /// `(key, value)` of the non-seed parameters, shown as inline TOML.
    pub params: Vec<(String, String)>,
    /// The same as numbers where they are numbers (for plots).
    pub numbers: Vec<Option<f64>>,
    /// Points in the group, in order.
    pub members: Vec<String>,
    /// Finished members (seeds averaged).
    pub finished: usize,
    /// Mean start and end strain of the steady windows averaged over.
    pub window: Option<(f64, f64)>,
    /// One per measure of the report, in order: viscosity ratio, `N_in`, `N_out`, `N1`, `N2`,
    /// the contact part of the viscosity ratio, contacts per particle, global and mean local ψ6,
    /// transient rate α.
    pub measures: Vec<Option<Estimate>>,
    /// What to look at: unsteady, failed, interrupted or missing members.
    pub flags: Vec<String>,
}

/// A gathered report.
#[derive(Clone, Debug)]
pub struct Report {
    /// The sweep's name.
    pub name: String,
    /// Non-seed parameter keys.
    pub keys: Vec<String>,
    /// The seed axis.
    pub seed_axis: Option<String>,
    /// The groups, in the manifest's order of their first point.
    pub groups: Vec<Group>,
    /// Points in the manifest.
    pub points: usize,
    /// Finished points.
    pub finished: usize,
}

fn get<'a>(v: &'a Value, path: &str) -> &'a Value {
    path.split('.').fold(v, |v, k| &v[k])
}

/// `{mean, standard_error}`, or a bare number (its error unknown: NaN).
fn mean_se(v: &Value) -> Option<(f64, f64)> {
    if let Some(x) = v.as_f64() {
        return Some((x, f64::NAN));
    }
    Some((v["mean"].as_f64()?, v["standard_error"].as_f64()?))
}

/// Reads a finished point's `summary.json` (and `microstructure.json`): `Err` with the reason
/// when the summary holds no results (not JSON, or no `terminal` averages: the point is not
/// counted as finished); every measure whose mean is null or not finite, and a
/// `microstructure.json` that is there but unreadable, is left out and named in `problems`.
fn read_point(pd: &Path) -> Result<PointResult, String> {
    let p = pd.join("summary.json");
    let text = std::fs::read_to_string(&p).map_err(|e| format!("summary.json cannot be read: {e}"))?;
    let s: Value = serde_json::from_str(&text).map_err(|e| format!("summary.json is not JSON: {e}"))?;
    if !s["terminal"].is_object() {
        return Err("summary.json holds no results (no `terminal` averages)".into());
    }
    let mut problems = Vec::new();
    let w = &s["averaged_over_strain"];
    let window = (w[0].as_f64().unwrap_or(f64::NAN), w[1].as_f64().unwrap_or(f64::NAN));
    if !(window.0.is_finite() && window.1.is_finite()) {
        problems.push("summary.json has no averaging window (`averaged_over_strain`)".to_string());
    }
    let steady_warning = s["steady_state"]["warning"].as_str().map(str::to_string);
    let micro = match std::fs::read_to_string(pd.join("microstructure.json")) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => {
            problems.push(format!("microstructure.json cannot be read ({e}): ψ6 left out"));
            None
        }
        Ok(t) => match serde_json::from_str::<Value>(&t) {
            Ok(v) if v["psi6_mean"].as_f64().is_some_and(f64::is_finite) => Some(v),
            Ok(_) => {
                problems.push("microstructure.json has no finite psi6_mean: ψ6 left out".to_string());
                None
            }
            Err(e) => {
                problems.push(format!("microstructure.json is not JSON ({e}): ψ6 left out"));
                None
            }
        },
    };
    let measures = MEASURES
        .iter()
        .map(|(name, path)| {
            if let Some(key) = path.strip_prefix("microstructure.") {
                let m = micro.as_ref()?;
                return Some((
                    m[format!("{key}_mean")].as_f64()?,
                    m[format!("{key}_stderr")].as_f64().unwrap_or(f64::NAN),
                ));
            }
            let v = get(&s, path);
            let got = mean_se(v).filter(|(m, _)| m.is_finite());
            // absent is "not measured" (smooth spheres have no contacts; α is null when the fit
            // sits on its bounds); a measure that is there without a finite mean is flagged
            let present = if *name == "alpha" { false } else { !v.is_null() };
            if got.is_none() && (present || path.starts_with("terminal.")) {
                problems.push(format!("{name}: no finite mean in summary.json (null or NaN), left out"));
            }
            got
        })
        .collect();
    Ok(PointResult { window, steady_warning, measures, problems })
}

/// Gathers the report of the sweep directory `dir` (its `manifest.json` and point directories).
pub fn gather(dir: &Path) -> anyhow::Result<Report> {
    let m = Manifest::read(dir)?;
    let seed = m.seed_axis.clone();
    let keys: Vec<String> = m.keys.iter().filter(|k| Some(*k) != seed.as_ref()).cloned().collect();
    let mut groups: Vec<Group> = Vec::new();
    let mut results: Vec<Vec<PointResult>> = Vec::new();
    let mut finished = 0;
    for p in &m.points {
        let params: Vec<(String, String)> = keys
            .iter()
            .map(|k| {
                let v = p.params.iter().find(|(pk, _)| pk == k).map(|(_, v)| v.clone()).unwrap_or(Value::Null);
                (k.clone(), show(&v))
            })
            .collect();
        let gi = match groups.iter().position(|g| g.params == params) {
            Some(i) => i,
            None => {
                let numbers = keys
                    .iter()
                    .map(|k| p.params.iter().find(|(pk, _)| pk == k).and_then(|(_, v)| v.as_f64()))
                    .collect();
                groups.push(Group {
                    params,
                    numbers,
                    members: Vec::new(),
                    finished: 0,
                    window: None,
                    measures: Vec::new(),
                    flags: Vec::new(),
                });
                results.push(Vec::new());
                groups.len() - 1
            }
        };
        let g = &mut groups[gi];
        g.members.push(p.name.clone());
        let pd = point_dir(dir, &p.name);
        match point_state(&pd) {
            PointState::Complete => match read_point(&pd) {
                Ok(r) => {
                    if let Some(w) = &r.steady_warning {
                        g.flags.push(format!("{}: not steady ({w})", p.name));
                    }
                    g.flags.extend(r.problems.iter().map(|why| format!("{}: {why}", p.name)));
                    results[gi].push(r);
                    g.finished += 1;
                    finished += 1;
                }
                Err(why) => g.flags.push(format!("{}: not counted as finished: {why}", p.name)),
            },
            PointState::Interrupted => g.flags.push(format!("{}: interrupted (checkpoint, no summary)", p.name)),
            PointState::Failed(msg) => g.flags.push(format!("{}: failed ({})", p.name, one_line(&msg))),
            PointState::Pending => g.flags.push(format!("{}: missing (never ran)", p.name)),
        }
    }
    for (g, rs) in groups.iter_mut().zip(&results) {
        if !rs.is_empty() {
            let n = rs.len() as f64;
            g.window =
                Some((rs.iter().map(|r| r.window.0).sum::<f64>() / n, rs.iter().map(|r| r.window.1).sum::<f64>() / n));
        }
        g.measures = (0..MEASURES.len())
            .map(|k| {
                let v: Vec<(f64, f64)> =
                    rs.iter().filter_map(|r| r.measures[k]).filter(|(m, _)| m.is_finite()).collect();
                combine(&v)
            })
            .collect();
    }
    Ok(Report { name: m.name, keys, seed_axis: seed, groups, points: m.points.len(), finished })
}

/// The mean over runs of their means, with the standard error across runs (`s/√n`) when there
/// are two or more, else the single run's own standard error.
pub fn combine(runs: &[(f64, f64)]) -> Option<Estimate> {
    match runs {
        [] => None,
        [(m, e)] => Some(Estimate { mean: *m, standard_error: *e, runs: 1 }),
        _ => {
            // scaled by the largest magnitude: means near f64::MAX neither overflow the sum
            // nor the squares
            let n = runs.len() as f64;
            let scale = runs.iter().map(|r| r.0.abs()).fold(0.0, f64::max);
            let scale = if scale > 0.0 && scale.is_finite() { scale } else { 1.0 };
            let mean = runs.iter().map(|r| r.0 / scale).sum::<f64>() / n;
            let var = runs.iter().map(|r| (r.0 / scale - mean).powi(2)).sum::<f64>() / (n - 1.0);
            Some(Estimate { mean: mean * scale, standard_error: (var / n).sqrt() * scale, runs: runs.len() })
        }
    }
}

/// A parameter as text: strings bare, numbers as their shortest round-trip form, tables inline.
fn show(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Null => String::new(),
        Value::Number(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => i.to_string(),
            (None, Some(f)) => format!("{f:?}"),
            _ => n.to_string(),
        },
        Value::Object(o) => {
            let parts: Vec<String> = o.iter().map(|(k, v)| format!("{k} = {}", show(v))).collect();
            format!("{{ {} }}", parts.join(", "))
        }
        other => other.to_string(),
    }
}

fn one_line(s: &str) -> String {
    let l = s.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").trim();
    if l.len() > 160 {
        format!("{}…", &l[..l.char_indices().nth(160).map(|(i, _)| i).unwrap_or(l.len())])
    } else {
        l.to_string()
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A mean in a table: `decimals` decimals, or exponent form beyond 10⁶ (a mean near the
/// largest float is a 300-digit number in fixed form).
fn mean_text(x: f64, decimals: usize) -> String {
    if x.abs() < 1e6 {
        format!("{x:.decimals$}")
    } else {
        format!("{x:.3e}")
    }
}

fn e6(x: f64) -> String {
    format!("{x:.6e}")
}

impl Report {
    /// The measures some group has (the viscosity ratio and `N_in`, `N_out` always; the
    /// others only when some point reports them).
    fn present(&self) -> Vec<usize> {
        (0..MEASURES.len()).filter(|&k| k < 3 || self.groups.iter().any(|g| g.measures[k].is_some())).collect()
    }

    /// The thesis's layout: for each measure in `ks` and each combination of the parameters
    /// other than λ and c, a table of flow type `β = (1 − λ)/2` (rows, increasing) against the
    /// area fraction c (columns) of `mean ± standard error`; a table with no finished point is
    /// left out. Empty unless the sweep has both axes.
    fn by_beta_and_c(&self, ks: &[usize]) -> String {
        const C: &str = "particles.random.area_fraction";
        const L: &str = "flow.four_roll.lambda";
        let (Some(ci), Some(li)) = (self.keys.iter().position(|k| k == C), self.keys.iter().position(|k| k == L))
        else {
            return String::new();
        };
        let sorted = |i: usize| {
            let mut v: Vec<f64> = self.groups.iter().filter_map(|g| g.numbers[i]).collect();
            v.sort_by(f64::total_cmp);
            v.dedup();
            v
        };
        let (cs, mut ls) = (sorted(ci), sorted(li));
        ls.reverse(); // β = (1 − λ)/2 increasing
        let mut rest: Vec<Vec<(String, String)>> = Vec::new();
        for g in &self.groups {
            let r: Vec<(String, String)> =
                g.params.iter().enumerate().filter(|(i, _)| *i != ci && *i != li).map(|(_, p)| p.clone()).collect();
            if !rest.contains(&r) {
                rest.push(r);
            }
        }
        let mut s = String::new();
        for &k in ks {
            for r in &rest {
                let label = r.iter().map(|(key, v)| format!("{} = {v}", short(key))).collect::<Vec<_>>().join(", ");
                let what = if label.is_empty() { String::new() } else { format!(", {label}") };
                let mut t = format!("\n### {} by β and c{what}\n\n| β \\ c |", MEASURES[k].0);
                t += &cs.iter().map(|c| format!(" {c} |")).collect::<String>();
                t += &format!("\n|---|{}\n", "---|".repeat(cs.len()));
                let mut any = false;
                for &l in &ls {
                    t += &format!("| {:.2} |", (1.0 - l) / 2.0);
                    for &c in &cs {
                        let g = self.groups.iter().find(|g| {
                            g.numbers[ci] == Some(c)
                                && g.numbers[li] == Some(l)
                                && g.params
                                    .iter()
                                    .enumerate()
                                    .filter(|(i, _)| *i != ci && *i != li)
                                    .map(|(_, p)| p)
                                    .eq(r.iter())
                        });
                        let e = g.and_then(|g| g.measures[k]);
                        any |= e.is_some();
                        t += &match e {
                            Some(e) if e.standard_error.is_finite() => {
                                format!(" {} ± {:.1e} |", mean_text(e.mean, 3), e.standard_error)
                            }
                            Some(e) => format!(" {} |", mean_text(e.mean, 3)),
                            None => " — |".into(),
                        };
                    }
                    t += "\n";
                }
                // a table none of whose points has finished is left out
                if any {
                    s += &t;
                }
            }
        }
        s
    }

    /// The table as CSV: parameters, seeds (points in the group), finished, window, each
    /// measure with its standard error and number of runs, flags. Floats as `{:.6e}`.
    pub fn csv(&self) -> String {
        let present = self.present();
        let mut h: Vec<String> = self.keys.clone();
        h.extend(["seeds".into(), "finished".into(), "window_start".into(), "window_end".into()]);
        for &k in &present {
            let name = MEASURES[k].0;
            h.extend([name.to_string(), format!("{name}_se"), format!("{name}_runs")]);
        }
        h.push("flags".into());
        let mut out = h.iter().map(|s| csv_field(s)).collect::<Vec<_>>().join(",") + "\n";
        for g in &self.groups {
            let mut row: Vec<String> = g.params.iter().map(|(_, v)| csv_field(v)).collect();
            row.push(g.members.len().to_string());
            row.push(g.finished.to_string());
            match g.window {
                Some((a, b)) => row.extend([e6(a), e6(b)]),
                None => row.extend([String::new(), String::new()]),
            }
            for &k in &present {
                match g.measures[k] {
                    Some(e) => row.extend([e6(e.mean), e6(e.standard_error), e.runs.to_string()]),
                    None => row.extend([String::new(), String::new(), "0".into()]),
                }
            }
            row.push(csv_field(&g.flags.join("; ")));
            out += &(row.join(",") + "\n");
        }
        out
    }

    /// The table as Markdown (mean ± standard error, 4 decimals / 2 significant digits), then
    /// the flagged points.
    pub fn markdown(&self) -> String {
        let present = self.present();
        let mut s = format!(
            "# Sweep `{}`: {} of {} points finished\n\nAveraged over the steady window of each run; ± is the standard error across seeds ({}) when a row has ≥ 2 finished seeds, else the run's own block-averaged error. N_in, N_out: the summary's `normal_in_plane`, `normal_out_of_plane` over μaγ̇c; N1 = Σxx − Σyy, N2 = Σyy − Σzz in the lab frame (docs/theory.md \"N1 and N2 as the literature writes them\").\n\n",
            self.name,
            self.finished,
            self.points,
            self.seed_axis.as_deref().unwrap_or("no seed axis")
        );
        let mut head: Vec<String> = self.keys.iter().map(|k| format!("`{k}`")).collect();
        head.extend(["seeds".into(), "window (strain)".into()]);
        head.extend(present.iter().map(|&k| MEASURES[k].0.to_string()));
        s += &format!("| {} |\n|{}\n", head.join(" | "), "---|".repeat(head.len()));
        for g in &self.groups {
            let mut row: Vec<String> = g.params.iter().map(|(_, v)| v.clone()).collect();
            row.push(format!("{}/{}", g.finished, g.members.len()));
            row.push(g.window.map(|(a, b)| format!("{a:.2}–{b:.2}")).unwrap_or_else(|| "—".into()));
            for &k in &present {
                row.push(match g.measures[k] {
                    Some(e) if e.standard_error.is_finite() => {
                        format!("{} ± {:.2e}", mean_text(e.mean, 4), e.standard_error)
                    }
                    Some(e) => mean_text(e.mean, 4),
                    None => "—".into(),
                });
            }
            s += &format!("| {} |\n", row.join(" | "));
        }
        let pivot = self.by_beta_and_c(&[0, 3, 4]);
        if !pivot.is_empty() {
            s += "\n## By flow type and area fraction\n\nβ = (1 − λ)/2: 0 pure strain, 0.5 simple shear, 1 pure rotation. N1, N2 over μaγ̇c in the frame where the flow is simple shear's (1 flow, 2 gradient).\n";
            s += &pivot;
        }
        let flags: Vec<&String> = self.groups.iter().flat_map(|g| &g.flags).collect();
        if flags.is_empty() {
            s += "\nNo flags: every point finished and became steady.\n";
        } else {
            s += "\n## Flags\n\n";
            for f in flags {
                s += &format!("- {f}\n");
            }
        }
        s
    }

    /// True when parameter `i` takes more than one value over the groups (an axis of one value,
    /// e.g. a fixed `run.strain`, is left out of the plots' series labels).
    fn varies(&self, i: usize) -> bool {
        self.groups.iter().any(|g| g.params[i].1 != self.groups[0].params[i].1)
    }

    /// Error-bar plots of measure `k` against the parameter `x`, one series per combination of
    /// the other parameters that vary (labelled by those); `None` when the sweep has no numeric
    /// axis `x`.
    fn series(&self, x: &str, k: usize) -> Option<Vec<ErrorSeries>> {
        let xi = self.keys.iter().position(|key| key == x)?;
        let mut out: Vec<ErrorSeries> = Vec::new();
        for g in &self.groups {
            let (Some(xv), Some(e)) = (g.numbers[xi], g.measures[k]) else { continue };
            let label = g
                .params
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != xi && self.varies(*i))
                .map(|(_, (key, v))| format!("{}={v}", short(key)))
                .collect::<Vec<_>>()
                .join(", ");
            match out.iter_mut().find(|(l, _)| *l == label) {
                Some((_, pts)) => pts.push((xv, e.mean, e.standard_error)),
                None => out.push((label, vec![(xv, e.mean, e.standard_error)])),
            }
        }
        for (_, pts) in &mut out {
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        (!out.is_empty()).then_some(out)
    }

    /// Writes `report.csv`, `report.md` and the plots into `out` (atomically each): viscosity
    /// ratio against the area fraction (one series per λ and further parameters), against λ
    /// (one per area fraction), N1, N2 and the global and local six-fold order against the area
    /// fraction, and the viscosity ratio against the number of spheres. A plot is skipped
    /// when the sweep lacks its axis. Returns the files written.
    pub fn write(&self, out: &Path) -> anyhow::Result<Vec<String>> {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        write_atomically(&out.join("report.csv"), self.csv().as_bytes())?;
        write_atomically(&out.join("report.md"), self.markdown().as_bytes())?;
        let mut files = vec!["report.csv".to_string(), "report.md".to_string()];
        const C: &str = "particles.random.area_fraction";
        const L: &str = "flow.four_roll.lambda";
        const N: &str = "particles.random.n";
        let plots: [(&str, &str, &str, &[usize], &str); 5] = [
            ("viscosity_vs_c.png", C, "area fraction c", &[0], "viscosity ratio η/((10/3)μac)"),
            ("viscosity_vs_lambda.png", L, "λ (four-roll flow)", &[0], "viscosity ratio η/((10/3)μac)"),
            ("normal_stress_vs_c.png", C, "area fraction c", &[3, 4], "N1 = Σ11 − Σ22, N2 = Σ22 − Σzz, over μaγ̇c"),
            ("order_vs_c.png", C, "area fraction c", &[7, 8], "six-fold order: global |⟨ψ6⟩|, mean local ⟨|ψ6j|⟩"),
            ("viscosity_vs_n.png", N, "number of spheres N", &[0], "viscosity ratio η/((10/3)μac)"),
        ];
        for (file, x, xlabel, ks, ylabel) in plots {
            let mut all = Vec::new();
            for &k in ks {
                if let Some(series) = self.series(x, k) {
                    for (label, pts) in series {
                        let name = if ks.len() > 1 {
                            if label.is_empty() {
                                MEASURES[k].0.to_string()
                            } else {
                                format!("{} {label}", MEASURES[k].0)
                            }
                        } else {
                            label
                        };
                        all.push((name, pts));
                    }
                }
            }
            if all.is_empty() {
                continue;
            }
            let title =
                format!("{}: {} (± standard error)", self.name, file.trim_end_matches(".png").replace('_', " "));
            errorbar_plot(&out.join(file), &title, xlabel, ylabel, &all)
                .map_err(|e| anyhow::anyhow!("drawing {}: {e}", out.join(file).display()))?;
            files.push(file.to_string());
        }
        Ok(files)
    }
}

/// The last part of a dotted key, with the usual symbols (`lambda` → λ, `area_fraction` → c).
fn short(key: &str) -> String {
    match key {
        "flow.four_roll.lambda" => "λ".into(),
        "particles.random.area_fraction" => "c".into(),
        "contact.roughness" => "δ".into(),
        "contact.force_factor" => "ff".into(),
        "particles.random.n" => "N".into(),
        k => k.rsplit('.').next().unwrap_or(k).to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_combine_with_the_standard_error_across_them_or_the_run_s_own() {
        assert_eq!(combine(&[]), None);
        assert_eq!(combine(&[(2.0, 0.1)]), Some(Estimate { mean: 2.0, standard_error: 0.1, runs: 1 }));
        // 1, 2, 3: mean 2, s = 1, s/√3
        let e = combine(&[(1.0, 9.0), (2.0, 9.0), (3.0, 9.0)]).unwrap();
        assert_eq!(e.mean, 2.0);
        assert!((e.standard_error - 1.0 / 3f64.sqrt()).abs() < 1e-15);
        assert_eq!(e.runs, 3);
    }

    #[test]
    fn table_means_near_the_largest_float_are_written_in_exponent_form() {
        assert_eq!(mean_text(2.34567, 4), "2.3457");
        assert_eq!(mean_text(-1.7e308, 3), "-1.700e308");
        assert_eq!(mean_text(999_999.0, 3), "999999.000");
    }

    #[test]
    fn a_measure_is_a_mean_with_its_error_or_a_bare_number_without_one() {
        let v: Value = serde_json::json!({"terminal": {"viscosity_ratio": {"mean": 2.5, "standard_error": 0.1}},
            "transient_fit": {"alpha": 0.7}, "contact": null});
        assert_eq!(mean_se(get(&v, "terminal.viscosity_ratio")), Some((2.5, 0.1)));
        let (a, e) = mean_se(get(&v, "transient_fit.alpha")).unwrap();
        assert_eq!(a, 0.7);
        assert!(e.is_nan());
        assert_eq!(mean_se(get(&v, "contact.contacts_per_particle")), None);
        // α of three seeds: its error is the spread across them
        let c = combine(&[(0.5, f64::NAN), (0.7, f64::NAN), (0.9, f64::NAN)]).unwrap();
        assert!((c.mean - 0.7).abs() < 1e-15 && (c.standard_error - 0.2 / 3f64.sqrt()).abs() < 1e-15);
    }
}
