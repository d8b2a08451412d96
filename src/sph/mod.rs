//! Smoothed particle hydrodynamics as HYDRA does it (thesis §1.4.1, ch. 2; Thacker et al.
//! 2000): the per-pair physics lives here as pure functions; the neighbour loops that call
//! them live in the backends.

pub mod density;
pub mod eos;
pub mod force;
pub mod params;
pub mod viscosity;

pub use density::{density_sum, SmoothingLengthRule};
pub use force::{hydro_pair, HydroPair, SphParticle};
pub use viscosity::Viscosity;
