//! Batches of runs that differ in parameter overrides: a [`Sweep`] (a base parameter file,
//! overrides for every row and one row per run), run into an output directory with each
//! row a normal run directory, resumable row by row, with a summary of what each reached.
//!
//! Layout of a sweep's directory DIR:
//!   sweep.toml      the resolved sweep (absolute base paths, the command's extra overrides
//!                   folded into `set`): what `galmix sweep run DIR/sweep.toml` reruns
//!   ROW/            one run directory per row (src/engine/run_dir.rs)
//!   summary.csv     one line per row ([`summary::SUMMARY_HEADER`])
//!   .failed/ROW.txt the error of a row whose last attempt failed (removed when it reruns)
//!   sweep.sbatch, slurm/   the Slurm job array and its output files (`--slurm`)
//!
//! The API, for commands built on it: make a [`Sweep`] (from a file with [`Sweep::load`],
//! or in memory, then [`Sweep::validate`]), [`run_sweep`] it into DIR, and read back
//! [`summarize`] (what [`write_summary`] and [`SummaryTable`] print). [`inspect`] tells,
//! before anything runs, what a row's directory holds and what running it would do.

mod failures;
mod row_state;
mod runner;
mod slurm;
mod summary;
mod sweep_file;

pub use row_state::{inspect, RowState};
pub use runner::{prepare, run_sweep, run_sweep_on, Backends, RowOutcome};
pub use slurm::{sbatch_script, SlurmOptions};
pub use summary::{
    summarize, summarize_with, write_summary, Exponent, FitWindow, RowSummary, Status,
    SummaryTable, SUMMARY_HEADER,
};
pub use sweep_file::{Row, Sweep};

/// Write `text` to `path` by a temporary file named for this process, then rename: the
/// tasks of a job array writing the same file at once never mix their bytes.
fn write_shared(path: &std::path::Path, text: &str) -> crate::Result<()> {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".{}.tmp", std::process::id()));
    let tmp = path.with_file_name(name);
    std::fs::write(&tmp, text).map_err(|e| crate::Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| crate::Error::io(path, e))
}
