//! The internal unit system and conversions to physical units (kpc, M_sun, km/s, Myr, K).
//!
//! `natural` runs use G = 1 with a chosen physical length and mass scale (so a temperature
//! or a time in Myr still has a meaning); `astro` runs use kpc, M_sun and km/s directly, with
//! G = 4.30091e-6 kpc (km/s)^2 / M_sun. All physics works in internal units.

pub mod params;

use serde::{Deserialize, Serialize};

/// Gravitational constant in kpc (km/s)^2 / M_sun.
pub const G_ASTRO: f64 = 4.30091e-6;
/// One kpc/(km/s) in Myr.
pub const KPC_PER_KMS_IN_MYR: f64 = 977.792_221;
/// Proton mass over Boltzmann's constant in K s^2 / m^2.
pub const PROTON_MASS_OVER_KB: f64 = 1.672_621_9e-27 / 1.380_649e-23;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum System {
    /// G = 1; lengths in `length_kpc`, masses in `mass_msun`.
    Natural,
    /// kpc, M_sun, km/s; time in kpc/(km/s), reported in Myr.
    Astro,
}

/// A resolved unit system: the physical size of one internal unit of each quantity.
#[derive(Clone, Copy, Debug)]
pub struct Units {
    pub system: System,
    /// Internal gravitational constant.
    pub g: f64,
    pub length_kpc: f64,
    pub mass_msun: f64,
    pub velocity_kms: f64,
    pub time_myr: f64,
    /// Mean molecular weight, for temperatures.
    pub mu: f64,
}

impl Units {
    pub fn new(system: System, length_kpc: f64, mass_msun: f64, mu: f64) -> Self {
        match system {
            System::Astro => Units {
                system,
                g: G_ASTRO,
                length_kpc: 1.0,
                mass_msun: 1.0,
                velocity_kms: 1.0,
                time_myr: KPC_PER_KMS_IN_MYR,
                mu,
            },
            System::Natural => {
                let velocity_kms = (G_ASTRO * mass_msun / length_kpc).sqrt();
                Units {
                    system,
                    g: 1.0,
                    length_kpc,
                    mass_msun,
                    velocity_kms,
                    time_myr: KPC_PER_KMS_IN_MYR * length_kpc / velocity_kms,
                    mu,
                }
            }
        }
    }

    /// Time values in parameter files: internal units for `natural`, Myr for `astro`.
    pub fn param_time_to_internal(&self, t: f64) -> f64 {
        match self.system {
            System::Natural => t,
            System::Astro => t / self.time_myr,
        }
    }

    pub fn internal_time_to_param(&self, t: f64) -> f64 {
        match self.system {
            System::Natural => t,
            System::Astro => t * self.time_myr,
        }
    }

    /// Name of the time unit used in parameters and reports.
    pub fn time_unit_name(&self) -> &'static str {
        match self.system {
            System::Natural => "t_unit",
            System::Astro => "Myr",
        }
    }

    /// T = (gamma - 1) mu m_p u / k_B, with u converted to (m/s)^2.
    pub fn temperature_k(&self, u: f64, gamma: f64) -> f64 {
        let u_si = u * (self.velocity_kms * 1.0e3).powi(2);
        (gamma - 1.0) * self.mu * PROTON_MASS_OVER_KB * u_si
    }

    /// Inverse of [`Units::temperature_k`].
    pub fn internal_energy(&self, temperature_k: f64, gamma: f64) -> f64 {
        if temperature_k.is_infinite() {
            return f64::INFINITY;
        }
        let u_si = temperature_k / ((gamma - 1.0) * self.mu * PROTON_MASS_OVER_KB);
        u_si / (self.velocity_kms * 1.0e3).powi(2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temperature_round_trip() {
        for sys in [System::Natural, System::Astro] {
            let u = Units::new(sys, 50.0, 1e12, 0.6);
            let t = u.temperature_k(1.0, 5.0 / 3.0);
            assert!((u.internal_energy(t, 5.0 / 3.0) - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn astro_temperature_of_10kms_gas() {
        // (2/3) * 0.6 * m_p/k_B * (10 km/s)^2 = 4846 K
        let u = Units::new(System::Astro, 1.0, 1.0, 0.6);
        let t = u.temperature_k(100.0, 5.0 / 3.0);
        assert!((t - 4846.0).abs() < 5.0, "{t}");
    }
}
