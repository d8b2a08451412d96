//! Analysis of outputs: radial profiles and their comparison with reference solutions.

pub mod profiles;
