//! `galmix compare evrard SNAPSHOT`: the gas profile of an Evrard snapshot against the
//! reference solution (src/analysis/profiles.rs).

use crate::analysis::profiles::{EvrardComparison, Reference};
use anyhow::Context;
use std::path::PathBuf;

#[derive(clap::Args)]
pub(crate) struct Args {
    snapshot: PathBuf,
    /// Reference table: radius, density, entropy, v_r (G = M = R = 1).
    #[arg(long, default_value = "../shared/reference/evrard_exact_t0.8.txt")]
    reference: PathBuf,
    /// The run's params.toml (units, gamma); default: beside the snapshot's run.
    #[arg(long)]
    params: Option<PathBuf>,
    #[arg(long, default_value_t = 40)]
    bins: usize,
}

pub(super) fn execute(args: Args) -> anyhow::Result<()> {
    let (_, s) = super::super::snapshot_and_params(&args.snapshot, args.params, &[])?;
    let reference =
        Reference::read(&args.reference).with_context(|| "reading the Evrard reference profile")?;
    print!(
        "{}",
        EvrardComparison::new(&s.particles, &reference, args.bins)
    );
    Ok(())
}
