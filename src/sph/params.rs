//! The `[sph]` table: neighbour count, equation of state and artificial viscosity, with
//! their range checks.

use crate::config::{check, positive, Checked};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SphParams {
    /// Target number of neighbours within 2h (the particle itself not counted).
    pub n_neighbours: u32,
    /// h is kept while the count stays within n_neighbours ± this; 0 sets h afresh every
    /// step (a continuous function of the positions).
    pub neighbour_tolerance: u32,
    /// Adiabatic index of the gamma-law equation of state.
    pub gamma: f64,
    /// Linear (bulk) artificial-viscosity coefficient, thesis eq. (3.1).
    pub alpha: f64,
    /// Quadratic (von Neumann-Richtmyer) coefficient, thesis eq. (3.1).
    pub beta: f64,
    /// nu^2 = nu2_factor * hbar^2 in mu_ij, thesis eq. (3.2).
    pub nu2_factor: f64,
    /// Smallest smoothing length [length unit] (0 = none).
    pub h_min: f64,
}
impl Default for SphParams {
    fn default() -> Self {
        SphParams {
            n_neighbours: 50,
            neighbour_tolerance: 0,
            gamma: 5.0 / 3.0,
            alpha: 1.0,
            beta: 2.0,
            nu2_factor: 0.01,
            h_min: 0.0,
        }
    }
}

impl SphParams {
    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        check(
            (8..=1000).contains(&self.n_neighbours),
            "sph.n_neighbours",
            self.n_neighbours,
            "in 8..=1000",
        )?;
        check(
            self.neighbour_tolerance < self.n_neighbours,
            "sph.neighbour_tolerance",
            self.neighbour_tolerance,
            "smaller than sph.n_neighbours",
        )?;
        check(
            self.gamma.is_finite() && self.gamma > 1.0,
            "sph.gamma",
            self.gamma,
            "finite and > 1",
        )?;
        check(
            self.alpha.is_finite() && self.alpha >= 0.0,
            "sph.alpha",
            self.alpha,
            "finite and >= 0",
        )?;
        check(
            self.beta.is_finite() && self.beta >= 0.0,
            "sph.beta",
            self.beta,
            "finite and >= 0",
        )?;
        check(
            positive(self.nu2_factor),
            "sph.nu2_factor",
            self.nu2_factor,
            "finite and > 0",
        )?;
        check(
            self.h_min.is_finite() && self.h_min >= 0.0,
            "sph.h_min",
            self.h_min,
            "finite and >= 0",
        )
    }
}
