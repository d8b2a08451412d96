//! Analysis of outputs: radial profiles and their comparison with reference solutions,
//! the accuracy of AP3M forces against direct summation, two runs' energy curves, disk
//! profiles and Toomre Q, the Sod shock tube against the exact Riemann solution, and the
//! Sedov-Taylor blast's shock radius against the self-similar one, and a contour's
//! Lyapunov exponent with the shear's stretching taken out. Each comparison is a
//! report type that prints through `Display` (what `galmix compare` shows).

pub mod disk_profile;
pub mod energy_curves;
pub mod force_accuracy;
pub mod lyapunov;
pub mod profiles;
pub mod riemann;
pub mod sedov_blast;
pub mod shear;
pub mod sod;
pub mod toomre;
pub mod tracer_profiles;
