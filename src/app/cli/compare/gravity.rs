//! `galmix compare gravity SNAPSHOT`: AP3M against direct summation on a snapshot
//! (src/analysis/force_accuracy.rs).

use std::path::PathBuf;

#[derive(clap::Args)]
pub(crate) struct Args {
    snapshot: PathBuf,
    /// The run's params.toml (gravity settings); default: beside the snapshot's run.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Override a parameter, e.g. --set gravity.mesh=64 (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    overrides: Vec<String>,
}

pub(super) fn execute(args: Args) -> anyhow::Result<()> {
    let (params, s) =
        super::super::snapshot_and_params(&args.snapshot, args.params, &args.overrides)?;
    let report = crate::analysis::force_accuracy::ap3m_against_direct(&params, &s.particles);
    println!("{report}");
    Ok(())
}
