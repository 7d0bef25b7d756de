//! `monolayer-sd report DIR`: the tables and plots of a sweep directory
//! ([`monolayer_sd::study::report`]).

use monolayer_sd::study::report::gather;
use std::path::Path;

/// Gathers the sweep directory `dir` and writes `report.csv`, `report.md` and the plots into
/// `out`; returns the Markdown table (for standard output).
pub fn report(dir: &Path, out: &Path) -> anyhow::Result<String> {
    let r = gather(dir)?;
    let files = r.write(out)?;
    note!("wrote {} ({}) — {} of {} points finished", out.display(), files.join(", "), r.finished, r.points);
    Ok(r.markdown())
}
