//! Analysis of outputs: radial profiles and their comparison with reference solutions,
//! the accuracy of AP3M forces against direct summation, two runs' energy curves, and
//! disk profiles and Toomre Q.

pub mod disk_profile;
pub mod energy_curves;
pub mod force_accuracy;
pub mod profiles;
pub mod toomre;
pub mod tracer_profiles;
