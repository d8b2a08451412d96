//! `galmix convert SNAPSHOT --to hdf5|tipsy [-o OUT]`: a snapshot in the other format,
//! with its contours. The run's parameters (its params.toml beside the snapshot's run, or
//! `--params`) give the units and gamma that TIPSY's temperatures need and the
//! `Parameters` an HDF5 file stores. HDF5 → TIPSY rounds to TIPSY's f32; TIPSY → HDF5
//! keeps every value TIPSY holds.

use crate::io::contour_membership;
use crate::io::snapshot::{Format, RunContext, SnapshotInfo};
use anyhow::{bail, Context};
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(super) enum Target {
    Hdf5,
    Tipsy,
}

#[derive(clap::Args)]
pub(super) struct Args {
    /// The snapshot (TIPSY or HDF5: told apart by its content).
    snapshot: PathBuf,
    /// The format to write.
    #[arg(long)]
    to: Target,
    /// The file to write (default: the snapshot's name with the new extension).
    #[arg(long, short)]
    out: Option<PathBuf>,
    /// The run's params.toml (default: the one of the snapshot's run, else the defaults).
    #[arg(long)]
    params: Option<PathBuf>,
}

pub(super) fn execute(args: Args) -> anyhow::Result<()> {
    let format = match args.to {
        Target::Hdf5 => Format::Hdf5,
        Target::Tipsy => Format::Tipsy,
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.snapshot.with_extension(format.extension()));
    if out == args.snapshot {
        bail!(
            "{}: the output would overwrite the snapshot; give another with -o",
            out.display()
        );
    }
    crate::io::atomic::check_target(&out)?;
    let (params, s) = super::snapshot_and_params(&args.snapshot, args.params, &[])?;
    let contours = contour_membership::read(&args.snapshot)?;
    let info = SnapshotInfo {
        time: s.time,
        units: params.units.resolve(),
        gamma: params.sph.gamma,
        softening: params.gravity.softening,
    };
    let run = RunContext {
        params: &params,
        contours: &contours,
    };
    format
        .write_run(&out, &s.particles, &info, &run)
        .with_context(|| format!("converting {}", args.snapshot.display()))?;
    if !contours.is_empty() {
        contour_membership::write(&out, &contours)?;
    }
    println!(
        "wrote {} particles at t = {} ({} contours) to {}",
        s.particles.len(),
        s.time,
        contours.len(),
        out.display()
    );
    Ok(())
}
