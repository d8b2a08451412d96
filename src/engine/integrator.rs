//! Kick-drift-kick leapfrog with a global timestep (thesis §1.4.3). u is kicked like v.
//! The force pass sees v and u predicted to the end of the step (v_half + a dt/2, as
//! GADGET-2 does): with the half-step values the compressional heating and the viscosity
//! would lag by half a step, a first-order energy error in collapses.

use crate::domain::Domain;
use crate::particles::Particles;
use crate::thermal::EnergyLimits;
use crate::tracers::TracerRules;
use glam::DVec3;

/// The half-step velocities and energies of the step in progress.
#[derive(Clone, Debug, Default)]
pub struct HalfStep {
    pub v: Vec<DVec3>,
    pub u: Vec<f64>,
}

impl HalfStep {
    pub fn resize(&mut self, n: usize) {
        self.v.resize(n, DVec3::ZERO);
        self.u.resize(n, 0.0);
    }

    /// Particle i's opening kick to the half step, prediction to the end of the step and
    /// drift by dt with the half-step velocity. u stays above `floor`, and with `u_max`
    /// its prediction below max(u_max, floor).
    pub fn open(
        &mut self,
        p: &mut Particles,
        i: usize,
        dt: f64,
        (floor, u_max): (f64, Option<f64>),
        domain: &Domain,
    ) {
        let half = 0.5 * dt;
        self.v[i] = p.vel[i] + p.acc[i] * half;
        self.u[i] = (p.u[i] + p.dudt[i] * half).max(floor);
        p.vel[i] = self.v[i] + p.acc[i] * half;
        let u = self.u[i] + p.dudt[i] * half;
        p.u[i] = match u_max {
            Some(u_max) => u.clamp(floor, u_max.max(floor)),
            None => u.max(floor),
        };
        p.pos[i] = domain.wrap(p.pos[i] + self.v[i] * dt);
    }

    /// Particle i's closing kick from the half step with the end-of-step a and du/dt.
    pub fn close(&self, p: &mut Particles, i: usize, dt: f64) {
        let half = 0.5 * dt;
        p.vel[i] = self.v[i] + p.acc[i] * half;
        p.u[i] = self.u[i] + p.dudt[i] * half;
    }
}

/// The opening half of the step for every particle the step moves (`rules.in_step`).
pub fn open_step(
    p: &mut Particles,
    half: &mut HalfStep,
    dt: f64,
    rules: &TracerRules,
    limits: &EnergyLimits,
    domain: &Domain,
) {
    half.resize(p.len());
    for i in 0..p.len() {
        if rules.in_step(p.kind[i]) {
            let floor = rules.u_floor(p.kind[i], limits.floor_of(p, i));
            half.open(p, i, dt, (floor, Some(limits.u_max)), domain);
        }
    }
}

/// The closing kick for every particle the step moves, but those carried by the velocity
/// field (`heun_start`), which take Heun's corrector instead.
pub fn close_step(
    p: &mut Particles,
    half: &HalfStep,
    dt: f64,
    rules: &TracerRules,
    heun_start: &[HeunStart],
    domain: &Domain,
) {
    for i in 0..p.len() {
        let k = p.kind[i];
        if rules.in_step(k) && !rules.follows_velocity_field(k) {
            half.close(p, i, dt);
        }
    }
    for s in heun_start {
        s.correct(p, dt, domain);
    }
}

/// A velocity-field tracer's position and velocity at the start of a step, for Heun's
/// method: x(t + dt) = x(t) + dt (v_s(x, t) + v_s(x', t + dt)) / 2.
#[derive(Clone, Copy, Debug)]
pub struct HeunStart {
    pub index: usize,
    pub pos: DVec3,
    pub vel: DVec3,
}

impl HeunStart {
    /// The start of every particle the step moves by the velocity field.
    pub fn collect(p: &Particles, rules: &TracerRules) -> Vec<HeunStart> {
        (0..p.len())
            .filter(|&i| rules.follows_velocity_field(p.kind[i]) && rules.in_step(p.kind[i]))
            .map(|i| HeunStart {
                index: i,
                pos: p.pos[i],
                vel: p.vel[i],
            })
            .collect()
    }

    /// Heun's corrector with the velocity the tracer pass left at the end of the step.
    pub fn correct(&self, p: &mut Particles, dt: f64, domain: &Domain) {
        let i = self.index;
        p.pos[i] = domain.wrap(self.pos + (self.vel + p.vel[i]) * (0.5 * dt));
    }
}
