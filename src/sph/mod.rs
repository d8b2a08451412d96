//! Smoothed particle hydrodynamics as HYDRA does it (thesis §1.4.1, ch. 2; Thacker et al.
//! 2000), one module per concept: the kernel, the smoothing-length rule, the density, the
//! equation of state, the hydro force, the artificial viscosity and the Jeans condition.
//! The per-pair physics lives here as pure functions; the neighbour loops that call them
//! live in the backends (src/backend/cpu/pairs.rs for the CPU).

pub mod density;
pub mod eos;
pub mod force;
pub mod jeans;
pub mod kernel;
pub mod params;
pub mod smoothing_length;
pub mod viscosity;

pub use density::{density_at, density_of_gather};
pub use force::{hydro_pair, HydroPair, HydroSum, SphParticle};
pub use smoothing_length::SmoothingLengthRule;
pub use viscosity::Viscosity;
