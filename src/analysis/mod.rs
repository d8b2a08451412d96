//! Analysis of outputs: radial profiles and their comparison with reference solutions,
//! and the accuracy of AP3M forces against direct summation.

pub mod force_accuracy;
pub mod profiles;
pub mod tracer_profiles;
