//! The global timestep (thesis §2.3.3, §3.9): every criterion is multiplied by `dtnorm`.
//!
//!   gas:           dt_i = C_cour h_i / (c_i + 1.2 (alpha c_i + beta mu_max,i))
//!                  (Monaghan 1989's Courant condition with the viscous signal speed)
//!                  and dt_i = C_acc sqrt(h_i / |a_i|)
//!   collisionless: dt_i = C_acc sqrt(a_soft / |a_i|)
//!   dt = min(dtnorm * min_i dt_i, dt_max)
//! Tracers take the gas criteria (with their own h, c, mu_max and a). With
//! `tracers.timestep = "gas"` they are left out of the minimum and sub-stepped instead
//! (src/engine/step.rs); with "global" they enter it, as in the thesis.

pub mod params;

use crate::config::TimestepParams;
use crate::particles::{Kind, Particles};
use crate::sph::Viscosity;

/// The global step and the particle that set it, at most `dt_max` (internal units);
/// tracers take part only with `with_tracers` (the thesis's coupling; otherwise they never
/// shorten the gas's step).
pub fn global_timestep(
    p: &Particles,
    ts: &TimestepParams,
    dt_max: f64,
    visc: &Viscosity,
    softening: f64,
    with_tracers: bool,
) -> (f64, Option<usize>) {
    let (best, who) = smallest_step(p, ts, visc, softening, |k| {
        k != Kind::Tracer || with_tracers
    });
    let dt = ts.dtnorm * best;
    if dt < dt_max {
        (dt, who)
    } else {
        (dt_max, None)
    }
}

/// The smallest criterion over the particles whose kind `include` takes, and its particle.
fn smallest_step(
    p: &Particles,
    ts: &TimestepParams,
    visc: &Viscosity,
    softening: f64,
    include: impl Fn(Kind) -> bool,
) -> (f64, Option<usize>) {
    let mut best = f64::INFINITY;
    let mut who = None;
    for i in 0..p.len() {
        if !include(p.kind[i]) {
            continue;
        }
        let dt = criterion(p, i, ts, visc, softening);
        if dt < best {
            best = dt;
            who = Some(i);
        }
    }
    (best, who)
}

/// Particle i's own criterion (before dtnorm): the Courant and acceleration conditions
/// for the gas and for tracers with an h, the acceleration condition over the softening
/// for the collisionless particles.
pub fn criterion(
    p: &Particles,
    i: usize,
    ts: &TimestepParams,
    visc: &Viscosity,
    softening: f64,
) -> f64 {
    criterion_and_condition(p, i, p.acc[i].length(), ts, visc, softening).0
}

/// Which condition gave a particle its step: for the gas the Courant condition, split by
/// the larger part of its signal speed (the sound speed's c (1 + 1.2 alpha), or the
/// viscosity's 1.2 beta mu_max), or the acceleration condition; in a hierarchical step
/// also the gas's gravity step, or the limiter raising the bin to a neighbour's; or none,
/// the step being the longest, dt_max.
/// The discriminant indexes [`Condition::ALL`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Condition {
    MaxStep,
    Sound,
    Viscous,
    Acceleration,
    Gravity,
    Limiter,
}

impl Condition {
    pub const ALL: [Condition; 6] = [
        Condition::MaxStep,
        Condition::Sound,
        Condition::Viscous,
        Condition::Acceleration,
        Condition::Gravity,
        Condition::Limiter,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Condition::MaxStep => "dt_max",
            Condition::Sound => "sound",
            Condition::Viscous => "viscous",
            Condition::Acceleration => "accel",
            Condition::Gravity => "gravity",
            Condition::Limiter => "limiter",
        }
    }
}

/// [`criterion`] with the acceleration's magnitude `a` given (a hierarchical step holds
/// the long-range part apart from `acc`), and the condition that set it.
pub fn criterion_and_condition(
    p: &Particles,
    i: usize,
    a: f64,
    ts: &TimestepParams,
    visc: &Viscosity,
    softening: f64,
) -> (f64, Condition) {
    let accel_over = |length: f64| {
        if a > 0.0 {
            ts.accel * (length / a).sqrt()
        } else {
            f64::INFINITY
        }
    };
    // tracers with an h take the gas's conditions
    let sph = p.kind[i] == Kind::Gas || (p.kind[i] == Kind::Tracer && p.h[i] > 0.0);
    if !sph {
        return (accel_over(softening), Condition::Acceleration);
    }
    let h = p.h[i];
    let c = p.sound_speed[i];
    let (sound, viscous) = (c + 1.2 * visc.alpha * c, 1.2 * visc.beta * p.mu_max[i]);
    let signal = c + 1.2 * (visc.alpha * c + visc.beta * p.mu_max[i]);
    let courant = if signal > 0.0 {
        ts.courant * h / signal
    } else {
        f64::INFINITY
    };
    let accel = accel_over(h);
    let condition = if accel < courant {
        Condition::Acceleration
    } else if viscous > sound {
        Condition::Viscous
    } else {
        Condition::Sound
    };
    (courant.min(accel), condition)
}

/// The gravity step's criterion (before dtnorm) of a gas particle whose gravity kicks on
/// steps of its own (`timestep.split_gravity`): the acceleration condition over h with the
/// gravitational acceleration alone (Saitoh & Makino 2010); infinite without one.
pub fn gravity_criterion(p: &Particles, i: usize, a_grav: f64, ts: &TimestepParams) -> f64 {
    if a_grav > 0.0 {
        ts.accel * (p.h[i] / a_grav).sqrt()
    } else {
        f64::INFINITY
    }
}

/// The tracers' own step limit (the same criteria, × dtnorm, no dt_max), for
/// sub-stepping them under the gas's step; infinite without tracers.
pub fn tracer_timestep(
    p: &Particles,
    ts: &TimestepParams,
    visc: &Viscosity,
    softening: f64,
) -> f64 {
    ts.dtnorm * smallest_step(p, ts, visc, softening, |k| k == Kind::Tracer).0
}
