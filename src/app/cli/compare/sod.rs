//! `galmix compare sod SNAPSHOT`: a Sod shock-tube snapshot against the exact Riemann
//! solution (src/analysis/sod.rs). The pressures are those of the snapshot's density and
//! temperature (P = (gamma - 1) rho u); the tube's states and interface come from the
//! run's [initial_conditions.sod] and box.

use crate::analysis::riemann::State;
use crate::analysis::sod::{self, Regions};
use crate::config::IcGenerator;

pub(super) fn execute(args: super::RunSnapshot) -> anyhow::Result<()> {
    let (params, s) = args.read(IcGenerator::Sod, "sod")?;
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
