//! `galmix compare tracers SNAPSHOT`: tracer against gas radial profiles
//! (src/analysis/tracer_profiles.rs).

use crate::analysis::tracer_profiles::TracerComparison;
use std::path::PathBuf;

#[derive(clap::Args)]
pub(crate) struct Args {
    snapshot: PathBuf,
    /// The run's params.toml (units, softening); default: beside the snapshot's run.
    #[arg(long)]
    params: Option<PathBuf>,
    #[arg(long, default_value_t = 30)]
    bins: usize,
    /// Inner radius in softening lengths (gravity.softening).
    #[arg(long, default_value_t = 5.0)]
    inner_softenings: f64,
}

pub(super) fn execute(args: Args) -> anyhow::Result<()> {
    super::check_bins(args.bins)?;
    super::check_non_negative("--inner-softenings", args.inner_softenings)?;
    let (params, s) = super::super::snapshot_and_params(&args.snapshot, args.params, &[])?;
    let r_min = args.inner_softenings * params.gravity.softening;
    print!("{}", TracerComparison::new(&s.particles, args.bins, r_min)?);
    Ok(())
}
