//! The `[units]` table: the unit system and the physical size of the natural units, with
//! their range checks.

use super::{System, Units};
use crate::config::{check, positive, Checked};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UnitParams {
    /// `natural` (G = 1) or `astro` (kpc, M_sun, km/s).
    pub system: System,
    /// Physical size of the natural length unit [kpc] (ignored for astro).
    pub length_kpc: f64,
    /// Physical size of the natural mass unit [M_sun] (ignored for astro).
    pub mass_msun: f64,
    /// Mean molecular weight for temperatures.
    pub mu: f64,
}
impl Default for UnitParams {
    fn default() -> Self {
        // The thesis's Evrard sphere: 10^12 M_sun within about 100 kpc (§2.3).
        UnitParams {
            system: System::Natural,
            length_kpc: 100.0,
            mass_msun: 1.0e12,
            mu: 0.6,
        }
    }
}

impl UnitParams {
    pub fn resolve(&self) -> Units {
        Units::new(self.system, self.length_kpc, self.mass_msun, self.mu)
    }

    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        check(
            positive(self.length_kpc),
            "units.length_kpc",
            self.length_kpc,
            "finite and > 0",
        )?;
        check(
            positive(self.mass_msun),
            "units.mass_msun",
            self.mass_msun,
            "finite and > 0",
        )?;
        check(positive(self.mu), "units.mu", self.mu, "finite and > 0")
    }
}
