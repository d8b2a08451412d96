//! The `[thermal]` table: the gas's temperature floor and ceiling, whether it cools, and
//! the optional Jeans floor, with their range checks.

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
    /// A floor on u that keeps each gas particle's Jeans mass at least this many times its
    /// kernel's mass, 2 N_ngb m (src/sph/jeans.rs); 0 = off, as in the thesis. Left out of
    /// the canonical parameter text while off, so that the parameters' hash of runs made
    /// before the key existed is unchanged.
    #[serde(skip_serializing_if = "is_off")]
    pub jeans_floor: f64,
}

fn is_off(ratio: &f64) -> bool {
    *ratio == 0.0
}
impl Default for ThermalParams {
    fn default() -> Self {
        ThermalParams {
            e_min_k: 0.0,
            e_max_k: f64::INFINITY,
            cooling: false,
            jeans_floor: 0.0,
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
        )?;
        check(
            self.jeans_floor.is_finite() && self.jeans_floor >= 0.0,
            "thermal.jeans_floor",
            self.jeans_floor,
            "finite and >= 0 (0 = off; 1 holds M_J at the kernel's mass)",
        )
    }
}
