//! The simulation state and one step of the solution cycle (thesis §1.4.3) as a list of
//! named passes: kick, drift, neighbour grid + density, forces, kick, thermal limits, dt.
//!
//! Integrator: kick-drift-kick leapfrog with a global timestep. u is kicked like v; the
//! pressures of the force pass use u predicted to the end of the step.

use crate::backend::{Backend, SphSetup};
use crate::config::{
    GravitySolver, IcGenerator, InitialVelocity, Params, RingRadiusUnit, TracerDynamics,
    TracerTimestep,
};
use crate::contour::{self, Contour, SurgeryCount};
use crate::cooling::Cooling;
use crate::domain::Domain;
use crate::gravity::ap3m::Ap3m;
use crate::gravity::direct;
use crate::gravity::external::Hernquist;
use crate::particles::{Kind, Particles};
use crate::sph::{SmoothingLengthRule, Viscosity};
use crate::timestep;
use crate::tracers;
use crate::units::Units;
use crate::{Error, Result};
use glam::DVec3;

/// Energies of the gravitating, non-tracer particles, in internal units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Energies {
    pub kinetic: f64,
    pub thermal: f64,
    pub potential: f64,
}
impl Energies {
    pub fn total(&self) -> f64 {
        self.kinetic + self.thermal + self.potential
    }
}

/// Most sub-steps the tracers take in one step.
pub const MAX_TRACER_SUBSTEPS: usize = 1024;

pub struct Simulation {
    pub params: Params,
    pub units: Units,
    pub domain: Domain,
    pub particles: Particles,
    pub backend: Box<dyn Backend>,
    pub time: f64,
    pub step: u64,
    /// The step the current accelerations allow (before clipping to output times), and
    /// the ID of the particle whose criterion set it (None when dt_max did).
    pub dt_next: f64,
    pub dt_limiter: Option<u64>,
    /// What the SPH passes need besides the particles.
    pub setup: SphSetup,
    u_min: f64,
    u_max: f64,
    /// Half-step velocities and energies of the step in progress (scratch).
    v_half: Vec<DVec3>,
    u_half: Vec<f64>,
    /// The AP3M solver and its cached mesh kernels (when gravity.solver = "ap3m").
    pub ap3m: Option<Ap3m>,
    /// The contours (src/contour.rs), their last step's surgery, and the next free
    /// particle ID for inserted tracers.
    pub contours: Vec<Contour>,
    pub surgery: Vec<SurgeryCount>,
    pub next_id: u64,
    /// Set when the tracer cap stopped an insertion this step (for the log).
    pub cap_binding: bool,
    /// Radiative cooling (thermal.cooling).
    cooling: Option<Cooling>,
    /// A rigid halo (a disk run's `halo = "static"`), felt by every particle.
    pub external: Option<Hernquist>,
}

impl Simulation {
    /// A simulation at t = 0 from initial conditions: validates them and computes the
    /// first forces and timestep.
    pub fn new(params: Params, particles: Particles, backend: Box<dyn Backend>) -> Result<Self> {
        particles.validate()?;
        let mut sim = Simulation::assemble(params, particles, backend, 0.0, 0, 0.0)?;
        if sim.domain.periodic {
            let size = sim.domain.size;
            if let Some(i) = (0..sim.particles.len()).find(|&i| {
                let x = sim.particles.pos[i];
                x.cmplt(DVec3::ZERO).any() || x.cmpge(size).any()
            }) {
                return Err(Error::BadParticle {
                    index: i,
                    id: sim.particles.id[i],
                    message: format!(
                        "position {:?} lies outside the periodic box [0, {:?})",
                        sim.particles.pos[i], size
                    ),
                });
            }
        }
        sim.apply_thermal_limits(&[]);
        sim.compute_forces()?;
        let mut contours = sim.params.contours.clone();
        if contours.ring_radius_unit == RingRadiusUnit::ScaleLength {
            if sim.params.initial_conditions.generator != IcGenerator::Disk {
                return Err(Error::Invalid(
                    "contours.ring_radius_unit = \"scale-length\" needs initial_conditions.generator = \"disk\" (the scale length is the generator's)".into(),
                ));
            }
            let d = &sim.params.initial_conditions.disk;
            let h = crate::ic::disk::model::scales(&d.model()).scale_length / sim.units.length_kpc;
            contours.ring_radius.iter_mut().for_each(|r| *r *= h);
        }
        sim.contours = contour::select(&contours, &sim.domain, &sim.particles)?;
        sim.surgery = vec![SurgeryCount::default(); sim.contours.len()];
        sim.next_id = sim.particles.id.iter().max().map_or(0, |&m| m + 1);
        (sim.dt_next, sim.dt_limiter) = sim.timestep();
        Ok(sim)
    }

    /// A simulation from a fully specified state (a checkpoint): nothing is recomputed.
    pub fn assemble(
        params: Params,
        particles: Particles,
        backend: Box<dyn Backend>,
        time: f64,
        step: u64,
        dt_next: f64,
    ) -> Result<Self> {
        let units = params.units.resolve();
        let domain = if params.domain.periodic {
            Domain::periodic(DVec3::from_array(params.domain.box_size))
        } else {
            Domain::isolated()
        };
        let sph = &params.sph;
        let setup = SphSetup {
            domain,
            rule: SmoothingLengthRule {
                n_neighbours: sph.n_neighbours as usize,
                tolerance: sph.neighbour_tolerance as usize,
                h_min: sph.h_min,
            },
            viscosity: Viscosity {
                alpha: sph.alpha,
                beta: sph.beta,
                nu2_factor: sph.nu2_factor,
            },
            gamma: sph.gamma,
        };
        let cooling = params
            .thermal
            .cooling
            .then(|| Cooling::new(&units, sph.gamma, params.thermal.e_min_k));
        let u_min = units.internal_energy(params.thermal.e_min_k, sph.gamma);
        let u_max = units.internal_energy(params.thermal.e_max_k, sph.gamma);
        let external = match params.initial_conditions.generator {
            IcGenerator::Disk => {
                crate::ic::disk::static_halo(&params.initial_conditions.disk, &units)
            }
            _ => None,
        };
        Ok(Simulation {
            params,
            units,
            domain,
            particles,
            backend,
            time,
            step,
            dt_next,
            dt_limiter: None,
            setup,
            u_min,
            u_max,
            v_half: Vec::new(),
            u_half: Vec::new(),
            ap3m: None,
            contours: Vec::new(),
            surgery: Vec::new(),
            next_id: 0,
            cap_binding: false,
            cooling,
            external,
        })
    }

    /// Pass: the temperature floor and ceiling e_min, e_max on the gas, and the tracers'
    /// temperature policy (src/tracers.rs) against their u at the step's start.
    fn apply_thermal_limits(&mut self, u_start: &[f64]) {
        let p = &mut self.particles;
        let tp = &self.params.tracers;
        for i in 0..p.len() {
            match p.kind[i] {
                Kind::Gas => p.u[i] = p.u[i].clamp(self.u_min, self.u_max),
                Kind::Tracer => {
                    let start = u_start.get(i).copied().unwrap_or(p.u[i]);
                    p.u[i] = tracers::limit_energy(
                        tp,
                        p.u[i],
                        start,
                        p.density[i],
                        self.u_min,
                        self.u_max,
                    );
                }
                _ => {}
            }
        }
    }

    /// Passes: density + h, hydro forces, gravity, the tracer pass; sums them into `acc`.
    pub fn compute_forces(&mut self) -> Result<()> {
        self.force_passes(true)
    }

    /// The force passes; without `tracer_pass` the tracers get gravity only (their
    /// sub-steps run the tracer pass themselves).
    fn force_passes(&mut self, tracer_pass: bool) -> Result<()> {
        let p = &mut self.particles;
        if p.kind.contains(&Kind::Gas) {
            self.backend.density(p, &self.setup)?;
            self.backend.hydro_forces(p, &self.setup)?;
        }
        // gravity: the non-tracers, then the tracers apart, so tracers never change the
        // mesh geometry or refinements the other particles see
        let tracer_source = self.params.tracers.gravity_source;
        let is_source = |k: Kind| k.gravitates() || (tracer_source && k == Kind::Tracer);
        let src: Vec<usize> = (0..p.len()).filter(|&i| is_source(p.kind[i])).collect();
        let src_pos: Vec<DVec3> = src.iter().map(|&i| p.pos[i]).collect();
        let src_mass: Vec<f64> = src.iter().map(|&i| p.mass[i]).collect();
        let (tracers, others): (Vec<usize>, Vec<usize>) =
            (0..p.len()).partition(|&i| p.kind[i] == Kind::Tracer);
        for targets in [&others, &tracers] {
            if targets.is_empty() {
                continue;
            }
            let tgt_pos: Vec<DVec3> = targets.iter().map(|&i| p.pos[i]).collect();
            let (acc, phi) = match self.params.gravity.solver {
                GravitySolver::None => (vec![DVec3::ZERO; targets.len()], vec![0.0; targets.len()]),
                GravitySolver::Direct => direct::accelerations(
                    self.units.g,
                    self.params.gravity.softening,
                    &direct::Sources::new(&src_pos, &src_mass),
                    &tgt_pos,
                ),
                GravitySolver::Ap3m => {
                    let gp = &self.params.gravity;
                    let solver = self
                        .ap3m
                        .get_or_insert_with(|| Ap3m::new(gp.ap3m_config(), gp.softening));
                    let self_mass: Vec<f64> = targets
                        .iter()
                        .map(|&i| if is_source(p.kind[i]) { p.mass[i] } else { 0.0 })
                        .collect();
                    // the statistics logged are those of the non-tracers' evaluation
                    let stats = (targets == &tracers).then(|| solver.stats.clone());
                    let out = solver.accelerations(
                        self.backend.as_mut(),
                        self.units.g,
                        &self.domain,
                        &src_pos,
                        &src_mass,
                        &tgt_pos,
                        &self_mass,
                    )?;
                    if let Some(stats) = stats {
                        solver.stats = stats;
                    }
                    out
                }
            };
            for (k, &i) in targets.iter().enumerate() {
                p.acc_grav[i] = acc[k];
                p.potential[i] = phi[k];
                if let Some(halo) = &self.external {
                    p.acc_grav[i] += halo.acceleration(p.pos[i]);
                }
            }
        }
        for &i in &others {
            p.acc[i] = p.acc_hydro[i] + p.acc_grav[i];
        }
        if tracer_pass && !tracers.is_empty() {
            let tp = &self.params.tracers;
            let q_ij = (tp.dynamics == TracerDynamics::Active).then_some(tp.q_ij);
            let fields = self.backend.tracers(p, &self.setup, q_ij)?;
            tracers::apply_dynamics(tp.dynamics, p, &fields);
        }
        Ok(())
    }

    /// Sub-steps per step for the tracers: the power of two that brings the step to the
    /// tracers' own limit (1 when they set the global step, or need no shorter one).
    fn tracer_substeps(&self, dt: f64) -> usize {
        let tp = &self.params.tracers;
        if tp.timestep == TracerTimestep::Global || !self.particles.kind.contains(&Kind::Tracer) {
            return 1;
        }
        let dt_t = timestep::tracer_timestep(
            &self.particles,
            &self.params.timestep,
            &self.setup.viscosity,
            self.params.gravity.softening,
        );
        let mut n = 1usize;
        while n < MAX_TRACER_SUBSTEPS && dt / n as f64 > dt_t {
            n *= 2;
        }
        n
    }

    /// Move the tracers across the step in `n` kick-drift-kick sub-steps through the gas
    /// as the force pass left it (at the end of the step), each with a tracer pass; their
    /// gravity is held at its value for the step. The gas is not touched.
    fn substep_tracers(&mut self, dt: f64, n: usize) -> Result<()> {
        let h = dt / n as f64;
        let tp = self.params.tracers.clone();
        let q_ij = (tp.dynamics == TracerDynamics::Active).then_some(tp.q_ij);
        let field = tp.dynamics == TracerDynamics::VelocityField;
        let floor = if tp.temperature == crate::config::TracerTemperature::Free {
            0.0
        } else {
            self.u_min
        };
        let tracers = self.particles.indices_of(Kind::Tracer);
        for _ in 0..n {
            let p = &mut self.particles;
            let mut start = Vec::with_capacity(tracers.len());
            for &i in &tracers {
                start.push((p.pos[i], p.vel[i]));
                if field {
                    p.pos[i] = self.domain.wrap(p.pos[i] + p.vel[i] * h);
                    continue;
                }
                self.v_half[i] = p.vel[i] + p.acc[i] * (0.5 * h);
                self.u_half[i] = (p.u[i] + p.dudt[i] * (0.5 * h)).max(floor);
                p.vel[i] = self.v_half[i] + p.acc[i] * (0.5 * h);
                p.u[i] = (self.u_half[i] + p.dudt[i] * (0.5 * h)).max(floor);
                p.pos[i] = self.domain.wrap(p.pos[i] + self.v_half[i] * h);
            }
            let fields = self.backend.tracers(p, &self.setup, q_ij)?;
            tracers::apply_dynamics(tp.dynamics, p, &fields);
            for (k, &i) in tracers.iter().enumerate() {
                if field {
                    let (x0, v0) = start[k];
                    p.pos[i] = self.domain.wrap(x0 + (v0 + p.vel[i]) * (0.5 * h));
                } else {
                    p.vel[i] = self.v_half[i] + p.acc[i] * (0.5 * h);
                    p.u[i] = self.u_half[i] + p.dudt[i] * (0.5 * h);
                }
            }
        }
        Ok(())
    }

    /// Contour surgery after a step (src/contour.rs): insert tracers into long gaps (up to
    /// the cap) and give them their SPH terms, then remove crowded tracers. Removal comes
    /// last: it renumbers the particles, and the tracer pass reads the gas as the force
    /// pass left it.
    fn contour_surgery(&mut self) -> Result<()> {
        if self.contours.is_empty() {
            return Ok(());
        }
        let cfg = self.params.contours.clone();
        let mut counts = vec![SurgeryCount::default(); self.contours.len()];
        let tracers = self.particles.count(Kind::Tracer) as u64;
        let room = cfg.max_tracers.saturating_sub(tracers) as usize;
        let (plan, capped) =
            contour::plan_insertions(&self.contours, &cfg, &self.domain, &self.particles, room);
        self.cap_binding = capped;
        if !plan.is_empty() {
            let before: Vec<u64> = self.contours.iter().map(|c| c.inserted).collect();
            let new = contour::insert(
                &mut self.contours,
                &plan,
                &mut self.particles,
                &mut self.next_id,
            );
            for (c, b) in before.iter().enumerate() {
                counts[c].inserted = self.contours[c].inserted - b;
            }
            let tp = self.params.tracers.clone();
            let q_ij = (tp.dynamics == TracerDynamics::Active).then_some(tp.q_ij);
            let p = &mut self.particles;
            let mut fields = self.backend.tracers(p, &self.setup, q_ij)?;
            if cfg.initial_velocity == InitialVelocity::Velsmooth {
                contour::apply_initial_velocity(cfg.initial_velocity, &new, &fields, p);
                // the viscous and du/dt terms depend on the velocity just set
                fields = self.backend.tracers(p, &self.setup, q_ij)?;
            }
            tracers::apply_dynamics(tp.dynamics, p, &fields);
        }
        if cfg.removal {
            let (gone, removed) =
                contour::remove_crowded(&mut self.contours, &self.domain, &self.particles);
            if !gone.is_empty() {
                let gone: std::collections::HashSet<u64> = gone.into_iter().collect();
                let ids = self.particles.id.clone();
                self.particles.retain(|i| !gone.contains(&ids[i]));
            }
            for (c, r) in removed.into_iter().enumerate() {
                counts[c].removed = r.removed;
                counts[c].length_removed = r.length_removed;
            }
        }
        if cfg.filament_cutoff > 0.0 {
            let gone = contour::cut_filaments(
                &mut self.contours,
                cfg.filament_cutoff,
                &self.domain,
                &self.particles,
                &mut counts,
            );
            if !gone.is_empty() {
                let gone: std::collections::HashSet<u64> = gone.into_iter().collect();
                let ids = self.particles.id.clone();
                self.particles.retain(|i| !gone.contains(&ids[i]));
            }
        }
        self.surgery = counts;
        Ok(())
    }

    /// The step the current state allows (thesis §2.3.3).
    /// The next step and the ID of the particle that sets it (None: dt_max does).
    fn timestep(&self) -> (f64, Option<u64>) {
        let (dt, who) = timestep::global_timestep(
            &self.particles,
            &self.params.timestep,
            &self.setup.viscosity,
            self.params.gravity.softening,
            self.params.tracers.timestep == TracerTimestep::Global,
        );
        (dt, who.map(|i| self.particles.id[i]))
    }

    /// One kick-drift-kick step of length dt. The force pass sees v and u predicted to the
    /// end of the step (v_half + a dt/2, as GADGET-2 does): with the half-step values the
    /// compressional heating and the viscosity would lag by half a step, a first-order
    /// energy error in collapses.
    pub fn advance(&mut self, dt: f64) -> Result<()> {
        let half = 0.5 * dt;
        let (u_min, u_max) = (self.u_min, self.u_max);
        let p = &mut self.particles;
        self.v_half.resize(p.len(), DVec3::ZERO);
        self.u_half.resize(p.len(), 0.0);
        // velocity-field tracers: Heun's method, x += dt (v_s(x, t) + v_s(x', t + dt)) / 2
        let field_tracers = self.params.tracers.dynamics == TracerDynamics::VelocityField;
        let is_field = |k: Kind| field_tracers && k == Kind::Tracer;
        let start: Vec<(usize, DVec3, DVec3)> = (0..p.len())
            .filter(|&i| is_field(p.kind[i]))
            .map(|i| (i, p.pos[i], p.vel[i]))
            .collect();
        let u_start = p.u.clone();
        // tracers that need a shorter step than the gas's are sub-stepped apart
        let n_sub = self.tracer_substeps(dt);
        let p = &mut self.particles;
        let apart = |k: Kind| n_sub > 1 && k == Kind::Tracer;
        let start: Vec<(usize, DVec3, DVec3)> = start
            .into_iter()
            .filter(|&(i, _, _)| !apart(p.kind[i]))
            .collect();
        // free tracers may cool below the gas floor
        let free = self.params.tracers.temperature == crate::config::TracerTemperature::Free;
        let floor = |k: Kind| {
            if free && k == Kind::Tracer {
                0.0
            } else {
                u_min
            }
        };
        // kick (first half), predict to the end of the step, drift with the half-step v
        for i in 0..p.len() {
            if apart(p.kind[i]) {
                continue;
            }
            self.v_half[i] = p.vel[i] + p.acc[i] * half;
            let floor = floor(p.kind[i]);
            self.u_half[i] = (p.u[i] + p.dudt[i] * half).max(floor);
            p.vel[i] = self.v_half[i] + p.acc[i] * half;
            p.u[i] = (self.u_half[i] + p.dudt[i] * half).clamp(floor, u_max.max(floor));
            p.pos[i] = self.domain.wrap(p.pos[i] + self.v_half[i] * dt);
        }
        // sub-stepped tracers keep their accelerations at t for the first sub-step
        self.force_passes(n_sub == 1)?;
        if n_sub > 1 {
            self.substep_tracers(dt, n_sub)?;
        }
        // kick (second half)
        let p = &mut self.particles;
        for i in 0..p.len() {
            if is_field(p.kind[i]) || apart(p.kind[i]) {
                continue;
            }
            p.vel[i] = self.v_half[i] + p.acc[i] * half;
            p.u[i] = self.u_half[i] + p.dudt[i] * half;
        }
        for &(i, x0, v0) in &start {
            p.pos[i] = self.domain.wrap(x0 + (v0 + p.vel[i]) * half);
        }
        // radiative cooling over the step at the end-of-step density (operator split)
        if let Some(cooling) = &self.cooling {
            for i in 0..p.len() {
                if p.kind[i] == Kind::Gas || (p.kind[i] == Kind::Tracer && !field_tracers) {
                    p.u[i] = cooling.cool(p.u[i], p.density[i], dt);
                }
            }
        }
        self.apply_thermal_limits(&u_start);
        self.time += dt;
        self.step += 1;
        self.contour_surgery()?;
        if let Some((i, what)) = self.particles.first_non_finite() {
            return Err(Error::NonFinite {
                step: self.step,
                time: self.time,
                message: format!(
                    "particle {} (id {}) has a non-finite {what}",
                    i, self.particles.id[i]
                ),
            });
        }
        (self.dt_next, self.dt_limiter) = self.timestep();
        if !(self.dt_next > 0.0 && self.dt_next.is_finite()) {
            return Err(Error::NonFinite {
                step: self.step,
                time: self.time,
                message: format!("timestep became {}", self.dt_next),
            });
        }
        Ok(())
    }

    pub fn energies(&self) -> Energies {
        let p = &self.particles;
        let mut e = Energies {
            kinetic: 0.0,
            thermal: 0.0,
            potential: 0.0,
        };
        for i in 0..p.len() {
            if p.kind[i] == Kind::Tracer {
                continue;
            }
            e.kinetic += 0.5 * p.mass[i] * p.vel[i].length_squared();
            if p.kind[i] == Kind::Gas {
                e.thermal += p.mass[i] * p.u[i];
            }
            // the particles' mutual energy counts each pair once; an external field's
            // energy is each particle's whole
            e.potential += 0.5 * p.mass[i] * p.potential[i];
            if let Some(halo) = &self.external {
                e.potential += p.mass[i] * halo.potential(p.pos[i]);
            }
        }
        e
    }

    /// Total linear and angular momentum of the non-tracer particles.
    pub fn momenta(&self) -> (DVec3, DVec3) {
        let p = &self.particles;
        let mut lin = DVec3::ZERO;
        let mut ang = DVec3::ZERO;
        for i in 0..p.len() {
            if p.kind[i] != Kind::Tracer {
                lin += p.vel[i] * p.mass[i];
                ang += p.pos[i].cross(p.vel[i]) * p.mass[i];
            }
        }
        (lin, ang)
    }

    pub fn temperature_k(&self, i: usize) -> f64 {
        self.units
            .temperature_k(self.particles.u[i], self.params.sph.gamma)
    }
}
