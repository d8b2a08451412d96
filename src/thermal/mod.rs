//! The gas's thermal physics besides adiabatic compression: radiative cooling
//! (`cooling`) and the temperature floor and ceiling e_min, e_max (thesis §3.8).

pub mod cooling;
pub mod params;

pub use cooling::Cooling;

/// The gas's floor and ceiling on the specific internal energy (from `thermal.e_min_k`,
/// `thermal.e_max_k`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergyLimits {
    pub u_min: f64,
    pub u_max: f64,
}

impl EnergyLimits {
    pub fn clamp(&self, u: f64) -> f64 {
        u.clamp(self.u_min, self.u_max)
    }
}
