//! `galmix compare sedov SNAPSHOT`: a Sedov-Taylor blast snapshot's shock radius against
//! the self-similar one (src/analysis/sedov_blast.rs). The blast's energy, density and
//! centre (the box's) come from the run's [initial_conditions.sedov] and box.

use crate::analysis::sedov_blast;
use crate::config::IcGenerator;

pub(super) fn execute(args: super::RunSnapshot) -> anyhow::Result<()> {
    let (params, s) = args.read(IcGenerator::Sedov, "sedov")?;
    print!("{}", sedov_blast::of_run(&params, &s.particles, s.time)?);
    Ok(())
}
