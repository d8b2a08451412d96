//! Gravity: the S2-softened pair law, direct summation (the exact oracle), and AP3M (mesh
//! assignment, FFT solve, short-range pairs, refinements), and a static external halo.

pub mod ap3m;
pub mod direct;
pub mod ewald;
pub mod external;
pub mod fft3;
mod level_pairs;
pub mod mesh;
pub mod mesh_ops;
pub mod params;
pub mod placement;
pub mod pm;
pub mod pp;
pub mod softening;
pub mod solver;
pub mod spectrum;

pub use external::ExternalField;
pub use mesh_ops::{MeshAt, MeshOps, PairTargets};
pub use solver::GravitySolver;
