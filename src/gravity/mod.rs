//! Gravity: the S2-softened pair law and the direct-summation solver (the exact oracle the
//! AP3M mesh solver is checked against).

pub mod direct;
pub mod softening;
