//! The `[thermal]` table: the gas's temperature floor and ceiling and whether it cools,
//! with their range checks.

use crate::config::{check, Checked};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ThermalParams {
    /// Temperature floor e_min [K].
    pub e_min_k: f64,
    /// Temperature ceiling e_max [K] (inf = off).
    pub e_max_k: f64,
    /// Radiative cooling of a primordial gas (src/thermal/cooling.rs), applied after each step.
    pub cooling: bool,
}
impl Default for ThermalParams {
    fn default() -> Self {
        ThermalParams {
            e_min_k: 0.0,
            e_max_k: f64::INFINITY,
            cooling: false,
        }
    }
}

impl ThermalParams {
    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        check(
            self.e_min_k.is_finite() && self.e_min_k >= 0.0,
            "thermal.e_min_k",
            self.e_min_k,
            "finite and >= 0",
        )?;
        check(
            !self.e_max_k.is_nan() && self.e_max_k > self.e_min_k,
            "thermal.e_max_k",
            self.e_max_k,
            "greater than thermal.e_min_k (inf = off)",
        )
    }
}
