//! `galmix compare disk SNAPSHOT`: a disk snapshot's annuli against a reference snapshot
//! (src/analysis/disk_profile.rs).

use crate::analysis::disk_profile::DiskComparison;
use crate::config::IcGenerator;
use crate::galaxy::Galaxy;
use crate::io::snapshot;
use anyhow::bail;
use std::path::PathBuf;

#[derive(clap::Args)]
pub(crate) struct Args {
    snapshot: PathBuf,
    /// Reference snapshot (default: snap_0000 beside the snapshot, in its format).
    #[arg(long)]
    reference: Option<PathBuf>,
    /// The run's params.toml (generator = "disk"); default: beside the snapshot's run
    /// (required for a snapshot outside a run directory).
    #[arg(long)]
    params: Option<PathBuf>,
    /// Inner and outer radius of the comparison, in scale lengths.
    #[arg(long, default_value_t = 0.5)]
    from: f64,
    #[arg(long, default_value_t = 4.0)]
    to: f64,
}

pub(super) fn execute(args: Args) -> anyhow::Result<()> {
    super::check_non_negative("--from", args.from)?;
    super::check_non_negative("--to", args.to)?;
    if args.from >= args.to {
        bail!(
            "--from {} --to {}: the radii of the comparison, {} h to {} h, must increase",
            args.from,
            args.to,
            args.from,
            args.to
        );
    }
    // the embedded defaults are the Evrard run's: their units would misread a disk
    let Some(params_file) = args.params.or_else(|| {
        let beside = super::super::run_params_beside(&args.snapshot);
        beside.exists().then_some(beside)
    }) else {
        bail!(
            "{}: no params.toml of its run beside it (RUN/params.toml for RUN/snapshots/); \
             give --params, e.g. params/model63.toml for the output of `ic disk --model 63`",
            args.snapshot.display()
        );
    };
    let (params, s) =
        super::super::snapshot_and_params(&args.snapshot, Some(params_file.clone()), &[])?;
    let generator = params.initial_conditions.generator;
    if !matches!(generator, IcGenerator::Disk | IcGenerator::File) {
        bail!(
            "{}: not a disk run (initial_conditions.generator is {} in {}; \
             give --params with a disk's parameters)",
            args.snapshot.display(),
            format!("{generator:?}").to_lowercase(),
            params_file.display()
        );
    }
    let reference = args.reference.unwrap_or_else(|| {
        // the run's first snapshot, in the snapshot's own format
        let ext = args
            .snapshot
            .extension()
            .unwrap_or_default()
            .to_string_lossy();
        args.snapshot.with_file_name(format!("snap_0000.{ext}"))
    });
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
