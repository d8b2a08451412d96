//! `galmix sweep run SWEEP.toml --out DIR`: the rows of a sweep file (src/batch/) run in
//! this process, resumed where they stopped, with the summary table at the end; or
//! `--dry-run` (what each row would do), or `--slurm` (a job array script to submit).
//! `galmix sweep status DIR`: the summary of what is on disk.

use crate::backend::BackendKind;
use crate::batch::{self, FitWindow, SlurmOptions, SummaryTable, Sweep};
use anyhow::{bail, Context};
use clap::Subcommand;
use std::path::{Path, PathBuf};

#[derive(Subcommand)]
pub(super) enum SweepCommand {
    /// Run (or resume) the rows of a sweep file into DIR, print and write the summary.
    Run(RunArgs),
    /// The summary of a sweep directory: each row's status, time reached, energy error,
    /// λ and t_d, first tracer errors.
    Status {
        /// The sweep's directory (holding sweep.toml).
        dir: PathBuf,
        #[command(flatten)]
        fit: super::analyze::FitArgs,
    },
}

#[derive(clap::Args)]
pub(super) struct RunArgs {
    /// The sweep file (see params/sweeps/README.md).
    sweep: PathBuf,
    /// The sweep's directory: DIR/sweep.toml, DIR/ROW/ per row, DIR/summary.csv.
    #[arg(long)]
    out: PathBuf,
    /// Rows run at once, sharing the threads (--threads, default all cores).
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Print each row, its resolved overrides and what running it would do; run nothing.
    #[arg(long)]
    dry_run: bool,
    /// Only row N (counted from 0, as SLURM_ARRAY_TASK_ID).
    #[arg(long, value_name = "N")]
    row: Option<usize>,
    /// Overrides for every row, added to the sweep's own `set` (a row's own overrides still
    /// come after them); repeatable.
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    overrides: Vec<String>,
    /// cpu, gpu or auto, as for `galmix run`.
    #[arg(long, value_enum, default_value = "cpu")]
    backend: BackendKind,
    /// Write DIR/sweep.sbatch, a Slurm job array with one task per row, and the rows'
    /// directories; run nothing.
    #[arg(long)]
    slurm: bool,
    /// Slurm partition (with --slurm).
    #[arg(long, requires = "slurm")]
    partition: Option<String>,
    /// Slurm time limit per task, HH:MM:SS (with --slurm).
    #[arg(long, requires = "slurm")]
    time: Option<String>,
    /// GPUs per task (with --slurm).
    #[arg(long, requires = "slurm")]
    gpus: Option<u32>,
}

pub(super) fn execute(which: SweepCommand, threads: Option<usize>) -> anyhow::Result<()> {
    match which {
        SweepCommand::Run(args) => run(args, threads),
        SweepCommand::Status { dir, fit } => status(&dir, fit.window()?),
    }
}

fn run(args: RunArgs, threads: Option<usize>) -> anyhow::Result<()> {
    let mut sweep = Sweep::load(&args.sweep)?;
    if !args.overrides.is_empty() {
        sweep.defaults.extend(args.overrides.iter().cloned());
        let source = format!("{} with the command's --set", args.sweep.display());
        sweep.validate(&source)?;
    }
    if let Some(i) = args.row.filter(|&i| i >= sweep.rows.len()) {
        bail!(
            "--row {i}: {} has rows 0 to {}",
            args.sweep.display(),
            sweep.rows.len() - 1
        );
    }
    if args.dry_run {
        return dry_run(&sweep, &args.out, args.row);
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let dir = std::fs::canonicalize(&args.out)?;
    if args.slurm {
        return slurm(&sweep, &dir, &args, threads);
    }
    let backends = batch::Backends::Open(args.backend);
    run_and_report(&sweep, &dir, args.jobs, backends, args.row)
}

/// Run (or resume) the rows of `sweep` into `dir`, print and write the summary; an error
/// names the rows that failed.
pub(super) fn run_and_report(
    sweep: &Sweep,
    dir: &Path,
    jobs: usize,
    backends: batch::Backends,
    row: Option<usize>,
) -> anyhow::Result<()> {
    let outcomes = batch::run_sweep_on(sweep, dir, jobs, backends, row)?;
    let rows = batch::summarize(sweep, dir);
    batch::write_summary(dir, &rows)?;
    print!("{}", SummaryTable(&rows));
    println!("wrote {}", dir.join("summary.csv").display());
    let failed: Vec<&str> = outcomes
        .iter()
        .filter(|o| o.error.is_some())
        .map(|o| o.name.as_str())
        .collect();
    if !failed.is_empty() {
        bail!(
            "{} of {} rows failed: {} (errors in {})",
            failed.len(),
            outcomes.len(),
            failed.join(", "),
            dir.join(".failed").display()
        );
    }
    Ok(())
}

fn dry_run(sweep: &Sweep, out: &Path, only: Option<usize>) -> anyhow::Result<()> {
    println!(
        "sweep: {} ({} rows) into {}",
        sweep.description,
        sweep.rows.len(),
        out.display()
    );
    for (i, row) in sweep.rows.iter().enumerate() {
        if only.is_some_and(|o| o != i) {
            continue;
        }
        let params = sweep.params(i)?;
        let state = batch::inspect(&out.join(&row.name), &params);
        println!("row {i} `{}`: {}", row.name, row.description);
        println!("  base: {}", sweep.base_of(i).display());
        println!("  overrides: {}", sweep.overrides(i).join(" "));
        println!("  would: {}", state.action());
    }
    Ok(())
}

fn slurm(sweep: &Sweep, dir: &Path, args: &RunArgs, threads: Option<usize>) -> anyhow::Result<()> {
    let mut galmix_args = Vec::new();
    if args.backend != BackendKind::Cpu {
        let name = format!("{:?}", args.backend).to_lowercase();
        galmix_args.extend(["--backend".to_string(), name]);
    }
    if let Some(t) = threads {
        galmix_args.extend(["--threads".to_string(), t.to_string()]);
    }
    let opts = SlurmOptions {
        partition: args.partition.clone(),
        time: args.time.clone(),
        gpus: args.gpus,
        galmix_args,
    };
    opts.validate()?;
    batch::prepare(sweep, dir)?;
    let logs = dir.join("slurm");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let exe = std::env::current_exe().context("finding the galmix executable")?;
    let exe = std::fs::canonicalize(&exe).unwrap_or(exe);
    let script = batch::sbatch_script(sweep, dir, &exe, &opts);
    let path = dir.join("sweep.sbatch");
    crate::io::atomic::write_atomic(&path, |w| w.write_all(script.as_bytes()))?;
    println!(
        "wrote {} ({} tasks) and the rows' directories; submit with: sbatch {}",
        path.display(),
        sweep.rows.len(),
        path.display()
    );
    Ok(())
}

fn status(dir: &Path, fit: FitWindow) -> anyhow::Result<()> {
    let (_, rows) = load_summary(dir, fit)?;
    print!("{}", SummaryTable(&rows));
    Ok(())
}

/// The sweep of directory `dir` (its sweep.toml) and the summary of its rows, λ by `fit`.
pub(super) fn load_summary(
    dir: &Path,
    fit: FitWindow,
) -> anyhow::Result<(Sweep, Vec<batch::RowSummary>)> {
    let file = dir.join("sweep.toml");
    if !file.exists() {
        bail!(
            "{}: no sweep.toml (not a sweep directory: `galmix sweep run SWEEP.toml --out DIR` writes one)",
            dir.display()
        );
    }
    let sweep = Sweep::load(&file)?;
    let rows = batch::summarize_with(&sweep, dir, fit);
    Ok((sweep, rows))
}
