//! Tracer particles (thesis §2.2, §3.4-3.5): particles of kind `Tracer` that follow the
//! gas without being seen by it. The rules, each enforced where it applies:
//! - no gas sum sees a tracer: the backends' neighbour grids hold gas only, and the
//!   tracer pass (`Backend::tracers`) writes nothing of a non-tracer;
//! - tracers feel gravity but add to it only with `tracers.gravity_source`; their field
//!   is evaluated apart from the other particles', so they never change the mesh
//!   geometry or the refinements (src/simulation.rs);
//! - with `tracers.timestep = "gas"` they do not enter the global step (src/timestep.rs).
//!
//! What moves a tracer is `tracers.dynamics`:
//! - `active`: the pairwise SPH force from the gas (viscosity × q_ij) plus gravity;
//! - `passive` (`asmooth`): a = sum_b m_b a_b / rho_b W(r_tb, h_t), eq. (2.5), and du/dt
//!   interpolated likewise; gravity and hydro are not evaluated for it;
//! - `velocity-field`: dx/dt = the interpolated gas velocity, eq. (2.4) divided by the
//!   Shepard normaliser sum_b m_b / rho_b W (so a uniform flow is followed exactly),
//!   integrated by Heun's method across the step; u is the gas's u interpolated alike.

use crate::backend::TracerFields;
use crate::config::TracerDynamics;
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
