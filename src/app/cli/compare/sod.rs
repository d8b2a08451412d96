//! `galmix compare sod SNAPSHOT`: a Sod shock-tube snapshot against the exact Riemann
//! solution (src/analysis/sod.rs). The pressures are those of the snapshot's density and
//! temperature (P = (gamma - 1) rho u); the tube's states and interface come from the
//! run's [initial_conditions.sod] and box.

use crate::analysis::riemann::State;
use crate::analysis::sod::{self, Regions};
use crate::config::IcGenerator;
use anyhow::bail;
use std::path::PathBuf;

#[derive(clap::Args)]
pub(crate) struct Args {
    snapshot: PathBuf,
    /// The run's params.toml (generator = "sod"); default: beside the snapshot's run.
    #[arg(long)]
    params: Option<PathBuf>,
}

pub(super) fn execute(args: Args) -> anyhow::Result<()> {
    let (params, s) = super::super::snapshot_and_params(&args.snapshot, args.params, &[])?;
    if params.initial_conditions.generator != IcGenerator::Sod {
        bail!(
            "{}: not a Sod run (initial_conditions.generator is not \"sod\"; give --params)",
            args.snapshot.display()
        );
    }
    let gamma = params.sph.gamma;
    let tube = &params.initial_conditions.sod;
    let mut p = s.particles;
    for i in 0..p.len() {
        p.pressure[i] = crate::sph::eos::pressure(gamma, p.density[i], p.u[i]);
    }
    let states = (
        State::new(tube.rho_left, 0.0, tube.p_left),
        State::new(tube.rho_right, 0.0, tube.p_right),
    );
    let regions = Regions {
        interface: 0.5 * params.domain.box_size[0],
        ..Regions::default()
    };
    // one right-state lattice spacing (src/ic/sod.rs)
    let bin = (tube.rho_left / tube.rho_right).cbrt() / tube.n_per_length as f64;
    print!(
        "{}",
        sod::measure(&p, s.time, gamma, states, &regions, bin)?
    );
    Ok(())
}
