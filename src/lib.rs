//! galmix: smoothed particle hydrodynamics with softened gravity, after HYDRA (Couchman,
//! Thomas & Pearce 1995), for the contour-advection mixing experiments of the thesis in
//! `shared/seeds/`. The CPU backend is the reference implementation; the GPU backend runs
//! the same passes as WGSL kernels.

pub mod analysis;
pub mod backend;
pub mod bench;
pub mod cli;
pub mod config;
pub mod contour;
pub mod cooling;
pub mod domain;
pub mod error;
pub mod gravity;
pub mod ic;
pub mod io;
pub mod neighbours;
pub mod particles;
pub mod plot;
pub mod run;
pub mod simulation;
pub mod sph;
pub mod timestep;
pub mod tracers;
pub mod units;

pub use error::{Error, Result};
pub use particles::{Kind, Particles};
