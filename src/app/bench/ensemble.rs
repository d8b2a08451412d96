//! `galmix bench ensemble`: an ensemble's members on one GPU, one at a time against
//! batched (src/backend/gpu/service.rs), in member-steps per wall second.
//!
//! The members are the embedded Evrard sphere of `n_side` (the control) and variants
//! with one gas particle each moved by `DISPLACEMENT` of the radius along x. Each member
//! runs `Simulation::new` (first forces) and `steps` steps of `advance(dt_next)`: one
//! after another on one device (`one_at_a_time`, each as a solo run), then all at once,
//! one thread each, through the batching service (`batched`). Opening the device,
//! compiling its kernels and a one-step warm-up are not timed. Each batched member's final state is compared bit for bit with
//! its run alone.

use crate::backend::gpu::service::Service;
use crate::backend::gpu::{AdapterChoice, Device, GpuMember};
use crate::backend::Backend;
use crate::config::Params;
use crate::engine::Simulation;
use crate::particles::{Kind, Particles};
use crate::{Error, Result};
use serde::Serialize;
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// How far a variant's particle is moved, in units of the sphere's radius.
pub const DISPLACEMENT: f64 = 1e-3;

#[derive(Clone, Debug)]
pub struct EnsembleOptions {
    /// Members: the control and members - 1 variants.
    pub members: usize,
    pub n_side: u32,
    /// Steps per member.
    pub steps: usize,
    /// Further `section.key=value` overrides of the Evrard parameters.
    pub overrides: Vec<String>,
}

/// One way of running the members: its wall seconds and speed.
#[derive(Clone, Debug, Serialize)]
pub struct EnsembleTiming {
    pub seconds: f64,
    pub member_steps_per_second: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct EnsembleReport {
    pub device: String,
    pub members: usize,
    pub particles_per_member: usize,
    pub steps_per_member: usize,
    pub overrides: Vec<String>,
    pub one_at_a_time: EnsembleTiming,
    pub batched: EnsembleTiming,
    /// batched member-steps per second over one-at-a-time's.
    pub speedup: f64,
    /// Member passes per device pass of the batched run (members when all in step).
    pub members_per_device_pass: f64,
    /// Each member's final positions, velocities and u the same bits batched as alone.
    pub identical: Vec<bool>,
}

/// The members' particles: the control, then variants with gas particle k moved.
fn members(params: &Params, count: usize) -> Result<Vec<Particles>> {
    let control = crate::ic::build(params)?;
    let gas = control.indices_of(Kind::Gas);
    if count == 0 || count > gas.len() {
        return Err(Error::Invalid(format!(
            "bench ensemble: --members {count}: give 1 to {} (the gas particles)",
            gas.len()
        )));
    }
    let dx = DISPLACEMENT * params.initial_conditions.evrard.radius;
    Ok((0..count)
        .map(|k| {
            let mut p = control.clone();
            if k > 0 {
                // spread the moved particles through the sphere
                let i = gas[(k * 7919) % gas.len()];
                p.pos[i].x += dx;
            }
            p
        })
        .collect())
}

/// `Simulation::new` and `steps` steps; the final state.
fn run_member(
    params: &Params,
    particles: Particles,
    backend: Box<dyn Backend>,
    steps: usize,
) -> Result<Particles> {
    let mut sim = Simulation::new(params.clone(), particles, backend)?;
    for _ in 0..steps {
        let dt = sim.dt_next;
        sim.advance(dt)?;
    }
    Ok(sim.particles)
}

/// The same bits of position, velocity and u.
fn same_bits(a: &Particles, b: &Particles) -> bool {
    a.len() == b.len()
        && a.pos
            .iter()
            .zip(&b.pos)
            .all(|(x, y)| x.to_array() == y.to_array())
        && a.vel
            .iter()
            .zip(&b.vel)
            .all(|(x, y)| x.to_array() == y.to_array())
        && a.u
            .iter()
            .zip(&b.u)
            .all(|(x, y)| x.to_bits() == y.to_bits())
}

fn timing(seconds: f64, member_steps: usize) -> EnsembleTiming {
    EnsembleTiming {
        seconds,
        member_steps_per_second: member_steps as f64 / seconds.max(1e-12),
    }
}

pub fn ensemble(opts: &EnsembleOptions) -> Result<EnsembleReport> {
    let mut ov = vec![format!("initial_conditions.evrard.n_side={}", opts.n_side)];
    ov.extend(opts.overrides.iter().cloned());
    let params = Params::evrard_default(&ov)?;
    let sets = members(&params, opts.members)?;
    let gpu_error = |why: String| Error::Invalid(format!("bench ensemble needs a GPU: {why}"));

    let device = Device::open(AdapterChoice::Any, None).map_err(gpu_error)?;
    let device = Arc::new(Mutex::new(device));
    let lend = || Box::new(GpuMember::joined(Arc::clone(&device)));
    let name = lend().name();
    // the kernels compiled and the buffers grown before the clock starts
    run_member(&params, sets[0].clone(), lend(), 1)?;
    let clock = Instant::now();
    let mut alone = Vec::with_capacity(sets.len());
    for p in &sets {
        alone.push(run_member(&params, p.clone(), lend(), opts.steps)?);
    }
    let one_seconds = clock.elapsed().as_secs_f64();

    let service = Service::open(AdapterChoice::Any).map_err(gpu_error)?;
    run_member(&params, sets[0].clone(), Box::new(service.member()), 1)?;
    let warm = service.counts();
    let clock = Instant::now();
    let batched: Vec<Result<Particles>> = std::thread::scope(|s| {
        let handles: Vec<_> = sets
            .iter()
            .map(|p| {
                let backend = Box::new(service.member());
                let params = &params;
                s.spawn(move || run_member(params, p.clone(), backend, opts.steps))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(Error::Invalid("a batched member panicked".into())))
            })
            .collect()
    });
    let batched_seconds = clock.elapsed().as_secs_f64();
    let (batches, requests) = service.counts();
    let mut identical = Vec::with_capacity(sets.len());
    for (b, a) in batched.into_iter().zip(&alone) {
        identical.push(same_bits(&b?, a));
    }
    let member_steps = opts.members * opts.steps;
    let one = timing(one_seconds, member_steps);
    let all = timing(batched_seconds, member_steps);
    Ok(EnsembleReport {
        device: name,
        members: opts.members,
        particles_per_member: sets[0].len(),
        steps_per_member: opts.steps,
        overrides: opts.overrides.clone(),
        speedup: all.member_steps_per_second / one.member_steps_per_second,
        one_at_a_time: one,
        batched: all,
        members_per_device_pass: (requests - warm.1) as f64 / (batches - warm.0).max(1) as f64,
        identical,
    })
}

impl std::fmt::Display for EnsembleReport {
    fn fmt(&self, t: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            t,
            "bench ensemble: {} members of an Evrard sphere of {} particles, {} steps each (Simulation::new included){}, on {}",
            self.members,
            self.particles_per_member,
            self.steps_per_member,
            super::set_suffix(&self.overrides),
            self.device
        )?;
        writeln!(t, "{:<14} {:>10} {:>20}", "", "seconds", "member-steps/s")?;
        for (label, x) in [
            ("one at a time", &self.one_at_a_time),
            ("batched", &self.batched),
        ] {
            writeln!(
                t,
                "{label:<14} {:>10.3} {:>20.2}",
                x.seconds, x.member_steps_per_second
            )?;
        }
        let same = self.identical.iter().filter(|&&s| s).count();
        writeln!(
            t,
            "batched / one at a time: {:.2}x; {:.2} members per device pass; {same} of {} members bit-identical to their solo runs",
            self.speedup,
            self.members_per_device_pass,
            self.identical.len()
        )
    }
}
