//! How the step treats each particle kind, the tracers' rules in one place (thesis §2.2,
//! §3.5): which particles the step's leapfrog moves, which follow the gas velocity field
//! by Heun's method, which cool, the floor of u, and which particles source gravity.

use crate::config::{TracerDynamics, TracerParams, TracerTemperature};
use crate::particles::Kind;

#[derive(Clone, Copy, Debug)]
pub struct TracerRules {
    dynamics: TracerDynamics,
    /// Tracer sub-steps in this step (1: the tracers move with the step).
    substeps: usize,
    free_temperature: bool,
    gravity_source: bool,
}

impl TracerRules {
    pub fn new(tp: &TracerParams, substeps: usize) -> TracerRules {
        TracerRules {
            dynamics: tp.dynamics,
            substeps,
            free_temperature: tp.temperature == TracerTemperature::Free,
            gravity_source: tp.gravity_source,
        }
    }

    /// Tracer sub-steps in this step.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// Moved by the step's own integrator (not sub-stepped apart through the gas).
    pub fn in_step(&self, k: Kind) -> bool {
        !(self.substeps > 1 && k == Kind::Tracer)
    }

    /// Carried by the interpolated gas velocity, eq. (2.4), by Heun's method:
    /// x += dt (v_s(x, t) + v_s(x', t + dt)) / 2.
    pub fn follows_velocity_field(&self, k: Kind) -> bool {
        self.dynamics == TracerDynamics::VelocityField && k == Kind::Tracer
    }

    /// The floor of u in the integrator: free tracers may cool below the gas floor.
    pub fn u_floor(&self, k: Kind, u_min: f64) -> f64 {
        if self.free_temperature && k == Kind::Tracer {
            0.0
        } else {
            u_min
        }
    }

    /// Cooled radiatively: the gas and the tracers that carry their own u.
    pub fn cools(&self, k: Kind) -> bool {
        k == Kind::Gas || (k == Kind::Tracer && self.dynamics != TracerDynamics::VelocityField)
    }

    /// Adds to the gravitational field: tracers only with `tracers.gravity_source`.
    pub fn sources_gravity(&self, k: Kind) -> bool {
        k.gravitates() || (self.gravity_source && k == Kind::Tracer)
    }

    /// The viscosity prefactor q_ij of the tracer pass: its SPH force is computed for
    /// active tracers only.
    pub fn q_ij(tp: &TracerParams) -> Option<f64> {
        (tp.dynamics == TracerDynamics::Active).then_some(tp.q_ij)
    }
}
