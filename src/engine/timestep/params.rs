//! The `[timestep]` table: the factors of the global step's criteria, with their range
//! checks.

use crate::config::{check, positive, Checked};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimestepParams {
    /// Multiplies every criterion (thesis §2.3.3).
    pub dtnorm: f64,
    /// Courant factor C in dt = C h / (c + 1.2 (alpha c + beta mu_max)).
    pub courant: f64,
    /// Acceleration factor in dt = C_a sqrt(h / |a|) (softening for collisionless).
    pub accel: f64,
    /// Largest step [time unit].
    pub dt_max: f64,
}
impl Default for TimestepParams {
    fn default() -> Self {
        TimestepParams {
            dtnorm: 1.0,
            courant: 0.3,
            accel: 0.3,
            dt_max: 0.01,
        }
    }
}

impl TimestepParams {
    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        check(
            positive(self.dtnorm),
            "timestep.dtnorm",
            self.dtnorm,
            "finite and > 0",
        )?;
        check(
            positive(self.courant) && self.courant <= 1.0,
            "timestep.courant",
            self.courant,
            "in (0, 1]",
        )?;
        check(
            positive(self.accel) && self.accel <= 1.0,
            "timestep.accel",
            self.accel,
            "in (0, 1]",
        )?;
        check(
            self.dt_max > 0.0 && !self.dt_max.is_nan(),
            "timestep.dt_max",
            self.dt_max,
            "> 0 (inf = no limit)",
        )
    }
}
