//! `galmix compare evrard SNAPSHOT`: the gas profile of an Evrard snapshot against the
//! reference solution (src/analysis/profiles.rs); by default the t = 0.8 profile shipped
//! in assets/reference/ (its provenance in the README there), embedded in the binary.

use crate::analysis::profiles::{EvrardComparison, Reference};
use anyhow::Context;
use std::path::{Path, PathBuf};

/// assets/reference/evrard_exact_t0.8.txt, the default reference.
const EVRARD_T08: &str = include_str!("../../../../assets/reference/evrard_exact_t0.8.txt");

#[derive(clap::Args)]
pub(crate) struct Args {
    snapshot: PathBuf,
    /// Reference table: radius, density, entropy, v_r (G = M = R = 1); default: the
    /// embedded t = 0.8 solution (assets/reference/evrard_exact_t0.8.txt).
    #[arg(long)]
    reference: Option<PathBuf>,
    /// The run's params.toml (units, gamma); default: beside the snapshot's run.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Bins in log radius over 0.01 < r < 1.
    #[arg(long, default_value_t = 40)]
    bins: usize,
}

pub(super) fn execute(args: Args) -> anyhow::Result<()> {
    super::check_bins(args.bins)?;
    let reference = match &args.reference {
        Some(path) => Reference::read(path),
        None => Reference::parse(
            EVRARD_T08,
            Path::new("assets/reference/evrard_exact_t0.8.txt"),
        ),
    }
    .context("reading the Evrard reference profile")?;
    let (_, s) = super::super::snapshot_and_params(&args.snapshot, args.params, &[])?;
    let comparison = EvrardComparison::new(&s.particles, &reference, args.bins)
        .with_context(|| format!("{}", args.snapshot.display()))?;
    print!("{comparison}");
    Ok(())
}
