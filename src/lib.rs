//! galmix: smoothed particle hydrodynamics with softened gravity, after HYDRA (Couchman,
//! Thomas & Pearce 1995), for the contour-advection mixing experiments of the thesis in
//! `shared/seeds/`. The CPU backend is the reference implementation; the GPU backend runs
//! the same passes as WGSL kernels.

pub mod analysis;
pub mod app;
pub mod backend;
pub mod batch;
pub mod config;
pub mod domain;
pub mod engine;
pub mod error;
pub mod galaxy;
pub mod gravity;
pub mod ic;
pub mod io;
pub mod neighbours;
pub mod particles;
pub mod sph;
pub mod star_formation;
pub mod thermal;
pub mod tracers;
pub mod units;

pub use error::{Error, Result};
pub use particles::{Kind, Particles};
