//! The backend contract: the pairwise SPH sums (density and h, pressure force with
//! artificial viscosity and du/dt). The CPU backend is the reference; a GPU backend runs the
//! same passes as WGSL kernels.

pub mod cpu;

use crate::domain::Domain;
use crate::particles::Particles;
use crate::sph::{SmoothingLengthRule, Viscosity};
use crate::Result;

/// Everything the SPH passes need besides the particles.
#[derive(Clone, Copy, Debug)]
pub struct SphSetup {
    pub domain: Domain,
    pub rule: SmoothingLengthRule,
    pub viscosity: Viscosity,
    pub gamma: f64,
}

pub trait Backend: Send {
    /// Human-readable name (the adapter, for a GPU).
    fn name(&self) -> String;

    /// Smoothing length, density, pressure, sound speed and neighbour count of every gas
    /// particle, from positions and the previous h.
    fn density(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()>;

    /// acc_hydro, dudt and mu_max of every gas particle, from the state left by `density`.
    fn hydro_forces(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()>;
}
