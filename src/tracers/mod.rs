//! Tracer particles (thesis §2.2, §3.4-3.5): particles of kind `Tracer` that follow the
//! gas without being seen by it. The rules, each enforced where it applies:
//! - no gas sum sees a tracer: the backends' neighbour grids hold gas only, and the
//!   tracer pass (`Backend::tracers`) writes nothing of a non-tracer;
//! - tracers feel gravity but add to it only with `tracers.gravity_source`; their field
//!   is evaluated apart from the other particles', so they never change the mesh
//!   geometry or the refinements (src/engine/step.rs);
//! - with `tracers.timestep = "gas"` they do not enter the global step (src/engine/timestep.rs);
//!   where they need a shorter one they are sub-stepped through the gas as the step's
//!   force pass left it, with their gravity held for the step (src/engine/step.rs).
//!
//! What moves a tracer is `tracers.dynamics`:
//! - `active`: the pairwise SPH force from the gas (viscosity × q_ij) plus gravity;
//! - `passive` (`asmooth`): a = sum_b m_b a_b / rho_b W(r_tb, h_t), eq. (2.5), and du/dt
//!   interpolated likewise; gravity and hydro are not evaluated for it;
//! - `velocity-field`: dx/dt = the interpolated gas velocity, eq. (2.4) divided by the
//!   Shepard normaliser sum_b m_b / rho_b W (so a uniform flow is followed exactly),
//!   integrated by Heun's method across the step; u is the gas's u interpolated alike.
//!
//! Their internal energy after each step (thesis §3.8), by `tracers.temperature`: `free`
//! (only u >= 0), `isothermal` (held at the gas floor e_min), `limits` (the gas's floor and
//! ceiling); then, if set, no rise above (1 + heating_cap) times the step's starting u, and
//! no rise at all where the gas density at the tracer is below rho_limit.

pub mod contour;
pub mod dynamics;
pub mod params;
pub mod sampling;
pub mod surgery;

pub use dynamics::TracerRules;

use crate::backend::TracerFields;
use crate::config::{TracerDynamics, TracerParams, TracerTemperature};
use crate::particles::Particles;
use glam::DVec3;

/// Set acc, dudt (and for velocity-field tracers v and u) of every tracer from the
/// tracer pass; the non-tracers' values are untouched.
pub fn apply_dynamics(mode: TracerDynamics, p: &mut Particles, fields: &TracerFields) {
    for (k, &t) in fields.index.iter().enumerate() {
        let t = t as usize;
        match mode {
            TracerDynamics::Active => p.acc[t] = p.acc_hydro[t] + p.acc_grav[t],
            TracerDynamics::Passive => {
                p.acc[t] = fields.acc[k];
                p.dudt[t] = fields.dudt[k];
            }
            TracerDynamics::VelocityField => {
                p.acc[t] = DVec3::ZERO;
                p.dudt[t] = 0.0;
                // normalised, so a uniform flow carries the tracer exactly
                let norm = fields.norm[k];
                if norm > 0.0 {
                    p.vel[t] = fields.vel[k] / norm;
                    p.u[t] = fields.u[k] / norm;
                }
            }
        }
    }
}

/// A tracer's u at the end of a step from `u` (the integrator's), `u_start` (the step's
/// start) and the gas density at it, by the temperature policy (module doc).
pub fn limit_energy(
    tp: &TracerParams,
    u: f64,
    u_start: f64,
    density: f64,
    u_min: f64,
    u_max: f64,
) -> f64 {
    let mut u = match tp.temperature {
        TracerTemperature::Free => u.max(0.0),
        TracerTemperature::Isothermal => return u_min,
        TracerTemperature::Limits => u.clamp(u_min, u_max),
    };
    if tp.heating_cap > 0.0 {
        u = u.min(u_start * (1.0 + tp.heating_cap));
    }
    if tp.rho_limit > 0.0 && density < tp.rho_limit {
        u = u.min(u_start.max(u_min));
    }
    u
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temperature_policies() {
        let mut tp = TracerParams::default();
        let (u_min, u_max) = (1.0, 10.0);
        assert_eq!(limit_energy(&tp, 12.0, 5.0, 1.0, u_min, u_max), 10.0);
        assert_eq!(limit_energy(&tp, 0.5, 5.0, 1.0, u_min, u_max), 1.0);
        tp.temperature = TracerTemperature::Free;
        assert_eq!(limit_energy(&tp, 12.0, 5.0, 1.0, u_min, u_max), 12.0);
        assert_eq!(limit_energy(&tp, -1.0, 5.0, 1.0, u_min, u_max), 0.0);
        tp.temperature = TracerTemperature::Isothermal;
        assert_eq!(limit_energy(&tp, 12.0, 5.0, 1.0, u_min, u_max), 1.0);
        // a 1% cap per step; cooling is not capped
        tp.temperature = TracerTemperature::Limits;
        tp.heating_cap = 0.01;
        assert!((limit_energy(&tp, 8.0, 5.0, 1.0, u_min, u_max) - 5.05).abs() < 1e-12);
        assert_eq!(limit_energy(&tp, 3.0, 5.0, 1.0, u_min, u_max), 3.0);
        // no heating below the density threshold
        tp.heating_cap = 0.0;
        tp.rho_limit = 2.0;
        assert_eq!(limit_energy(&tp, 8.0, 5.0, 1.0, u_min, u_max), 5.0);
        assert_eq!(limit_energy(&tp, 8.0, 5.0, 3.0, u_min, u_max), 8.0);
    }
}
