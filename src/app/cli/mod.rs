//! The command line: `galmix run | ic | convert | perturb | ensemble | compare | analyze | bench | plot | sweep`. Parses arguments, sets up
//! logging, and hands each subcommand to its module (one per subcommand, `compare` one per
//! comparison), which calls into the library and prints the report it gets back through
//! the report's `Display`. The parameters and snapshots the commands share are found here.

mod analyze;
mod analyze_ensemble;
mod analyze_jeans;
mod analyze_tracers;
mod bench;
mod compare;
mod convert;
mod ensemble;
mod ic;
mod logging;
mod perturb;
mod plot;
mod run;
mod sweep;

use crate::config::Params;
use crate::io::snapshot::{self, Snapshot};
use anyhow::{bail, Context};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(
    name = "galmix",
    version,
    about = "SPH + gravity simulator with contour-advection tracers"
)]
struct Cli {
    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a simulation from a parameter file (default: the embedded Evrard collapse).
    Run(run::RunArgs),
    /// Write initial conditions to a TIPSY file (HDF5 where the output is named .hdf5).
    Ic {
        #[command(subcommand)]
        which: ic::IcCommand,
    },
    /// A snapshot in the other format: TIPSY to HDF5 (SWIFT's layout) or back.
    Convert(convert::Args),
    /// Variants of initial conditions with one particle moved (thesis §5.2, Table 5.3):
    /// the control's and each variant's TIPSY file and DIR/ensemble.toml.
    Perturb(perturb::PerturbArgs),
    /// The control and its perturbed variants run and measured against it (thesis §5.2):
    /// one resumable sweep, then Tables 5.4 and 5.5 (see src/app/cli/ensemble.rs).
    Ensemble(ensemble::EnsembleArgs),
    /// Compare a snapshot with a reference solution.
    Compare {
        #[command(subcommand)]
        which: compare::CompareCommand,
    },
    /// A run's measurements: a contour's Lyapunov exponent and doubling time, the tracers
    /// that stop following the gas (see src/app/cli/analyze.rs).
    Analyze {
        #[command(subcommand)]
        which: analyze::AnalyzeCommand,
    },
    /// Time the gravity solver, whole steps, or a disk run per timestep scheme (see
    /// src/app/bench/).
    Bench {
        #[command(subcommand)]
        which: bench::BenchCommand,
    },
    /// Draw a snapshot or a run as a PNG (see src/app/cli/plot.rs).
    Plot {
        #[command(subcommand)]
        which: plot::PlotCommand,
    },
    /// A batch of runs that differ in parameter overrides, one per row of a sweep file;
    /// resumable, locally or as a Slurm job array (see src/app/cli/sweep.rs).
    Sweep {
        #[command(subcommand)]
        which: sweep::SweepCommand,
    },
}

/// The most worker threads `--threads` may ask for, per core of the machine.
const MAX_THREADS_PER_CORE: usize = 8;

/// `--threads n`, when the machine can run that many.
fn check_threads(n: usize) -> anyhow::Result<()> {
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let max = MAX_THREADS_PER_CORE * cores;
    if n == 0 || n > max {
        bail!("--threads {n}: give 1 to {max} ({MAX_THREADS_PER_CORE} per core; this machine has {cores} cores)");
    }
    Ok(())
}

fn execute(cli: Cli) -> anyhow::Result<()> {
    if let Some(n) = cli.threads {
        check_threads(n)?;
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("setting the thread count")?;
    }
    match cli.command {
        Command::Run(args) => run::execute(args),
        Command::Ic { which } => ic::execute(which),
        Command::Convert(args) => convert::execute(args),
        Command::Perturb(args) => perturb::execute(args),
        Command::Ensemble(args) => ensemble::execute(args),
        Command::Compare { which } => compare::execute(which),
        Command::Analyze { which } => analyze::execute(which),
        Command::Bench { which } => bench::execute(which),
        Command::Plot { which } => plot::execute(which),
        Command::Sweep { which } => sweep::execute(which, cli.threads),
    }
}

/// Let a closed pipe end the process as it ends `cat` or `grep`, silently: Rust ignores
/// SIGPIPE, so `galmix sweep status DIR | head` would otherwise panic in `println!`.
fn quiet_broken_pipe() {
    #[cfg(unix)]
    // SAFETY: restores the default disposition of one signal before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

pub fn main() -> std::process::ExitCode {
    quiet_broken_pipe();
    logging::install();
    match execute(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            std::process::ExitCode::FAILURE
        }
    }
}

/// A parameter file with `overrides`; without one, the embedded Evrard run.
fn load_params(file: Option<&Path>, overrides: &[String]) -> crate::Result<Params> {
    match file {
        Some(path) => Params::from_file(path, overrides),
        None => Params::evrard_default(overrides),
    }
}

/// A snapshot and the parameters of its run (`params`, or the run's params.toml beside it,
/// or the embedded defaults), with `overrides`.
fn snapshot_and_params(
    snapshot: &Path,
    params: Option<PathBuf>,
    overrides: &[String],
) -> anyhow::Result<(Params, Snapshot)> {
    let path = params.unwrap_or_else(|| run_params_beside(snapshot));
    let params = load_params(path.exists().then_some(path.as_path()), overrides)?;
    let s = snapshot::read(snapshot, &params.units.resolve(), params.sph.gamma)?;
    Ok((params, s))
}

/// `params.toml` of the run a snapshot belongs to (`RUN/snapshots/snap_N.tipsy` or `.hdf5`).
fn run_params_beside(snapshot: &Path) -> PathBuf {
    snapshot
        .parent()
        .and_then(|p| p.parent())
        .map(|p| p.join("params.toml"))
        .unwrap_or_else(|| PathBuf::from("params.toml"))
}
