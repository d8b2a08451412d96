//! `galmix analyze`: the thesis's measurements from a run directory, one module per
//! measurement.

use super::analyze_tracers;
use clap::Subcommand;

#[derive(Subcommand)]
pub(super) enum AnalyzeCommand {
    /// Tracers that stop following the gas: Type I (ejected from the layer, over-heated,
    /// alone) and Type II (off the gas flow m snapshots running), per snapshot and contour.
    Tracers(analyze_tracers::Args),
}

pub(super) fn execute(which: AnalyzeCommand) -> anyhow::Result<()> {
    match which {
        AnalyzeCommand::Tracers(args) => analyze_tracers::execute(args),
    }
}
