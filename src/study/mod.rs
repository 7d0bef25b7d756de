//! Studies: sweeps of independent runs over scene parameters, and the report that gathers
//! them (`monolayer-sd sweep`, `monolayer-sd report`; `docs/studies.md`).
//!
//! * [`sweep`] — the sweep file (a base scene and axes of values for scene keys, a full product
//!   and/or an explicit list of points), its expansion on the TOML tree into one complete
//!   scene per point, the validation of every point before anything runs, the directory layout
//!   and the manifest;
//! * [`report`] — gathering the finished points of a sweep directory into tables (CSV,
//!   Markdown) and plots, averaged over the seed axis.
//!
//! This is the input layer's top: it writes scene text and reads run outputs, and knows
//! nothing of the physics beyond the names of the summary's fields. Scheduling (local child
//! processes, Slurm, row) is the command line's business (`src/cli/sweep.rs`).

pub mod report;
pub mod sweep;
