//! The gas's thermal physics besides adiabatic compression: radiative cooling
//! (`cooling`), the temperature floor and ceiling e_min, e_max (thesis §3.8), and the
//! optional Jeans floor (`thermal.jeans_floor`, src/sph/jeans.rs).

pub mod cooling;
pub mod params;

pub use cooling::Cooling;

use crate::particles::{Kind, Particles};
use crate::sph::jeans::JeansFloor;

/// The gas's floor and ceiling on the specific internal energy (from `thermal.e_min_k`,
/// `thermal.e_max_k`), and the Jeans floor where it is on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergyLimits {
    pub u_min: f64,
    pub u_max: f64,
    pub jeans: Option<JeansFloor>,
}

impl EnergyLimits {
    /// The floor of a gas particle of density `density` and mass `mass`: u_min, raised to
    /// the Jeans floor where it is on.
    pub fn gas_floor(&self, density: f64, mass: f64) -> f64 {
        match &self.jeans {
            Some(jeans) => self.u_min.max(jeans.energy(density, mass)),
            None => self.u_min,
        }
    }

    /// The floor of particle i of `p` before a tracer policy: the gas's own, u_min for the rest.
    pub fn floor_of(&self, p: &Particles, i: usize) -> f64 {
        self.floor_for(p.kind[i], p.density[i], p.mass[i])
    }

    /// The floor of a particle of kind `kind`, density and mass before a tracer policy.
    pub fn floor_for(&self, kind: Kind, density: f64, mass: f64) -> f64 {
        match kind {
            Kind::Gas => self.gas_floor(density, mass),
            _ => self.u_min,
        }
    }

    /// A gas particle's u held between its floor and the ceiling; a Jeans floor above the
    /// ceiling wins, since the ceiling is not there to undo the resolution.
    pub fn clamp_gas(&self, u: f64, density: f64, mass: f64) -> f64 {
        let floor = self.gas_floor(density, mass);
        u.clamp(floor, self.u_max.max(floor))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_jeans_floor_raises_the_gas_floor_above_the_ceiling() {
        let mut l = EnergyLimits {
            u_min: 1.0,
            u_max: 10.0,
            jeans: None,
        };
        assert_eq!(
            (l.clamp_gas(0.5, 1e9, 1.0), l.clamp_gas(20.0, 1e9, 1.0)),
            (1.0, 10.0)
        );
        l.jeans = Some(JeansFloor::new(1.0, 50, 5.0 / 3.0, 1.0));
        let u_j = l.jeans.unwrap().energy(1e9, 1.0);
        assert!(u_j > 10.0, "{u_j}");
        assert_eq!(l.clamp_gas(0.5, 1e9, 1.0), u_j);
        assert_eq!(l.clamp_gas(2.0 * u_j, 1e9, 1.0), u_j);
        // where u_J is below e_min the floor is e_min's
        assert_eq!(l.gas_floor(1e-30, 1.0), 1.0);
    }
}
