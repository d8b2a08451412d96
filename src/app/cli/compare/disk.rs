//! `galmix compare disk SNAPSHOT`: a disk snapshot's annuli against a reference snapshot
//! (src/analysis/disk_profile.rs).

use crate::analysis::disk_profile::DiskComparison;
use crate::galaxy::Galaxy;
use crate::io::snapshot;
use std::path::PathBuf;

#[derive(clap::Args)]
pub(crate) struct Args {
    snapshot: PathBuf,
    /// Reference snapshot (default: snap_0000.tipsy beside the snapshot).
    #[arg(long)]
    reference: Option<PathBuf>,
    /// The run's params.toml (generator = "disk"); default: beside the snapshot's run.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Inner and outer radius of the comparison, in scale lengths.
    #[arg(long, default_value_t = 0.5)]
    from: f64,
    #[arg(long, default_value_t = 4.0)]
    to: f64,
}

pub(super) fn execute(args: Args) -> anyhow::Result<()> {
    let (params, s) = super::super::snapshot_and_params(&args.snapshot, args.params, &[])?;
    let reference = args
        .reference
        .unwrap_or_else(|| args.snapshot.with_file_name("snap_0000.tipsy"));
    let units = params.units.resolve();
    let gamma = params.sph.gamma;
    let s0 = snapshot::read(&reference, &units, gamma)?;
    let d = &params.initial_conditions.disk;
    let galaxy = Galaxy::new(d.model(), d.scale_height, d.disk_cutoff);
    let comparison = DiskComparison::new(
        (args.snapshot.display().to_string(), &s.particles),
        (reference.display().to_string(), &s0.particles),
        &units,
        gamma,
        &galaxy,
        args.from,
        args.to,
    )?;
    print!("{comparison}");
    Ok(())
}
