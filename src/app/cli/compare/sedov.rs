//! `galmix compare sedov SNAPSHOT`: a Sedov-Taylor blast snapshot's shock radius against
//! the self-similar one (src/analysis/sedov_blast.rs). The blast's energy, density and
//! centre (the box's) come from the run's [initial_conditions.sedov] and box.

use crate::analysis::sedov_blast;
use crate::config::IcGenerator;
use anyhow::bail;
use std::path::PathBuf;

#[derive(clap::Args)]
pub(crate) struct Args {
    snapshot: PathBuf,
    /// The run's params.toml (generator = "sedov"); default: beside the snapshot's run.
    #[arg(long)]
    params: Option<PathBuf>,
}

pub(super) fn execute(args: Args) -> anyhow::Result<()> {
    let (params, s) = super::super::snapshot_and_params(&args.snapshot, args.params, &[])?;
    if params.initial_conditions.generator != IcGenerator::Sedov {
        bail!(
            "{}: not a Sedov run (initial_conditions.generator is not \"sedov\"; give --params)",
            args.snapshot.display()
        );
    }
    print!("{}", sedov_blast::of_run(&params, &s.particles, s.time)?);
    Ok(())
}
