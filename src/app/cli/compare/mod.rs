//! `galmix compare ...`: a snapshot or a run against a reference solution, another
//! snapshot or another run, one module per comparison. Each builds its report in
//! src/analysis/ and prints it.

mod disk;
mod energy;
mod evrard;
mod gravity;
mod sedov;
mod sod;
mod tracers;

use crate::analysis::profiles::MAX_BINS;
use crate::config::{IcGenerator, Params};
use anyhow::bail;
use clap::Subcommand;

#[derive(Subcommand)]
pub(super) enum CompareCommand {
    /// Two runs' energy curves: the largest difference of the kinetic, thermal, potential
    /// and total energies up to each time, in units of |W(0)| of the first run (of its
    /// total energy |E(0)| when it has no gravity, W(0) = 0; the second run interpolated
    /// onto the first's times).
    Energy(energy::Args),
    /// AP3M accelerations of a snapshot against direct summation: rms and 99.9th
    /// percentile relative error, and the refinements placed.
    Gravity(gravity::Args),
    /// Density and radial-velocity profiles of an Evrard snapshot against the reference.
    Evrard(evrard::Args),
    /// A disk snapshot's stellar and gas profiles in annuli of h/2 against a reference
    /// snapshot (usually the run's first): Σ, median |z|, σ_R, rotation and Toomre Q, and
    /// the largest changes of Σ* and of the stellar height between 0.5 h and 4 h.
    Disk(disk::Args),
    /// Tracer against gas radial profiles of a snapshot (thesis fig. 2.6): per bin of equal
    /// gas count, the tracer/gas number-density ratio and both mean radial velocities.
    Tracers(tracers::Args),
    /// A Sod shock-tube snapshot (params/sod.toml) against the exact Riemann solution: L1
    /// errors of density, velocity and pressure, the shock position, the star pressures
    /// and the post-shock density.
    Sod(RunSnapshot),
    /// A Sedov-Taylor blast snapshot (params/sedov.toml): the shock radius against the
    /// self-similar R(t) = 1.15167 (E t^2 / rho0)^(1/5), and the peak density.
    Sedov(RunSnapshot),
}

pub(super) fn execute(which: CompareCommand) -> anyhow::Result<()> {
    match which {
        CompareCommand::Energy(args) => energy::execute(args),
        CompareCommand::Gravity(args) => gravity::execute(args),
        CompareCommand::Evrard(args) => evrard::execute(args),
        CompareCommand::Disk(args) => disk::execute(args),
        CompareCommand::Tracers(args) => tracers::execute(args),
        CompareCommand::Sod(args) => sod::execute(args),
        CompareCommand::Sedov(args) => sedov::execute(args),
    }
}

/// A snapshot of a run of one kind of initial conditions (`galmix compare sod | sedov`).
#[derive(clap::Args)]
pub(crate) struct RunSnapshot {
    snapshot: std::path::PathBuf,
    /// The run's params.toml; default: beside the snapshot's run.
    #[arg(long)]
    params: Option<std::path::PathBuf>,
}

impl RunSnapshot {
    /// The snapshot and its run's parameters; refused unless the run's generator is
    /// `generator` (`name` in the parameter file).
    fn read(
        self,
        generator: IcGenerator,
        name: &str,
    ) -> anyhow::Result<(Params, crate::io::snapshot::Snapshot)> {
        let (params, s) = super::snapshot_and_params(&self.snapshot, self.params, &[])?;
        if params.initial_conditions.generator != generator {
            bail!(
                "{}: not a {name} run (initial_conditions.generator is not \"{name}\"; give --params)",
                self.snapshot.display()
            );
        }
        Ok((params, s))
    }
}

/// `--bins`: 1 to [`MAX_BINS`].
fn check_bins(bins: usize) -> anyhow::Result<()> {
    if !(1..=MAX_BINS).contains(&bins) {
        bail!("--bins {bins}: give 1 to {MAX_BINS}");
    }
    Ok(())
}

/// A numeric option that must be a finite number >= 0.
fn check_non_negative(option: &str, value: f64) -> anyhow::Result<()> {
    if !(value.is_finite() && value >= 0.0) {
        bail!("{option} {value}: must be a finite number >= 0");
    }
    Ok(())
}
