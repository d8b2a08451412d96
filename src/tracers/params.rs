//! The `[tracers]` table: how tracer particles move, which step they take and how their
//! internal energy is limited, with the range checks.

use crate::config::{check, Checked};
use serde::{Deserialize, Serialize};

/// How tracer particles move (thesis §2.2, §3.4; src/tracers/mod.rs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TracerDynamics {
    /// Pairwise SPH forces from the gas (viscosity scaled by q_ij) plus gravity.
    Active,
    /// The gas acceleration interpolated at the tracer, eq. (2.5) (`asmooth`).
    Passive,
    /// Moved with the interpolated gas velocity, eq. (2.4); u is the gas's there.
    VelocityField,
}

/// Which particles set the global step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TracerTimestep {
    /// The gas (and collisionless) particles alone; tracers take that step.
    Gas,
    /// Tracers too, as in the thesis's runs (they can shorten everyone's step).
    Global,
}

/// How a tracer's internal energy is limited (thesis §3.8, Fields 2017).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TracerTemperature {
    /// Only u >= 0.
    Free,
    /// Held at the gas's floor, thermal.e_min_k.
    Isothermal,
    /// The gas's floor and ceiling, thermal.e_min_k and e_max_k.
    Limits,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TracerParams {
    pub dynamics: TracerDynamics,
    pub temperature: TracerTemperature,
    /// Largest fractional rise of a tracer's u in one step (0: none; the thesis: 0.01).
    pub heating_cap: f64,
    /// No heating of a tracer where the gas density at it is below this [mass unit /
    /// length unit^3] (0: off).
    pub rho_limit: f64,
    /// Artificial-viscosity prefactor q_ij on tracer-gas pairs (active tracers, eq. 3.1).
    pub q_ij: f64,
    /// Tracers add their mass to the gravitational field (the thesis left this on).
    pub gravity_source: bool,
    pub timestep: TracerTimestep,
}
impl Default for TracerParams {
    fn default() -> Self {
        TracerParams {
            dynamics: TracerDynamics::Active,
            temperature: TracerTemperature::Limits,
            heating_cap: 0.0,
            rho_limit: 0.0,
            q_ij: 1.0,
            gravity_source: false,
            timestep: TracerTimestep::Gas,
        }
    }
}

impl TracerParams {
    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        check(
            self.heating_cap.is_finite() && self.heating_cap >= 0.0,
            "tracers.heating_cap",
            self.heating_cap,
            "finite and >= 0 (0: none)",
        )?;
        check(
            self.rho_limit.is_finite() && self.rho_limit >= 0.0,
            "tracers.rho_limit",
            self.rho_limit,
            "finite and >= 0 (0: off)",
        )?;
        check(
            self.q_ij.is_finite() && self.q_ij >= 0.0,
            "tracers.q_ij",
            self.q_ij,
            "finite and >= 0",
        )
    }
}
