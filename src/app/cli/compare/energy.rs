//! `galmix compare energy A B`: two runs' energy curves (src/analysis/energy_curves.rs).

use crate::analysis::energy_curves::EnergyComparison;
use std::path::PathBuf;

#[derive(clap::Args)]
pub(crate) struct Args {
    /// The first run (its directory or energy.csv).
    a: PathBuf,
    /// The second run.
    b: PathBuf,
    /// Times to report up to, comma-separated (default: quarters of the first run).
    #[arg(long, value_delimiter = ',')]
    until: Vec<f64>,
}

pub(super) fn execute(args: Args) -> anyhow::Result<()> {
    for &t in &args.until {
        super::check_non_negative("--until", t)?;
    }
    print!("{}", EnergyComparison::new(&args.a, &args.b, &args.until)?);
    Ok(())
}
