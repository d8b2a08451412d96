//! Analysis of outputs: radial profiles and their comparison with reference solutions,
//! the accuracy of AP3M forces against direct summation, two runs' energy curves, disk
//! profiles and Toomre Q, the Sod shock tube against the exact Riemann solution, the
//! Sedov-Taylor blast's shock radius against the self-similar one, a contour's Lyapunov
//! exponent with the shear's stretching taken out, and the tracers that stop following
//! the gas. Each comparison is a report type that prints through `Display` (what `galmix
//! compare` and `galmix analyze` show).

pub mod disk_profile;
pub mod energy_curves;
pub mod ensemble;
pub mod force_accuracy;
pub mod lyapunov;
pub mod profiles;
pub mod riemann;
pub mod sedov_blast;
pub mod shear;
pub mod sod;
pub mod toomre;
pub mod tracer_errors;
pub mod tracer_profiles;
