//! One step of the solution cycle (thesis §1.4.3) as a list of named passes:
//!
//! 1. opening kick and drift (`integrator::open_step`)
//! 2. neighbour grid, density and h, hydro forces (the backend's SPH passes, their
//!    results taken after pass 3)
//! 3. gravity: the solver's field plus the external field
//! 4. tracers: the tracer pass, or the tracers' own sub-steps through the gas
//! 5. closing kick (`integrator::close_step`; Heun's corrector for velocity-field tracers)
//! 6. cooling and the thermal limits
//! 7. contour surgery
//! 8. the next timestep
//!
//! Tracers feel the gas and gravity; the gas never feels them (src/tracers/mod.rs).

use super::integrator::{self, HeunStart};
use super::state::Simulation;
use super::timestep;
use crate::config::{InitialVelocity, TimestepScheme, TracerTimestep};
use crate::gravity::solver::{Part, Sources, Targets};
use crate::particles::Kind;
use crate::tracers::contour::SurgeryCount;
use crate::tracers::surgery;
use crate::tracers::{self, TracerRules};
use crate::{Error, Result};
use glam::DVec3;
use std::collections::HashSet;

/// Most sub-steps the tracers take in one step.
pub const MAX_TRACER_SUBSTEPS: usize = 1024;

impl Simulation {
    /// One kick-drift-kick step of length dt.
    /// With `timestep.scheme = "hierarchical"`, one block of length dt in bins
    /// (src/engine/hierarchical.rs).
    pub fn advance(&mut self, dt: f64) -> Result<()> {
        if self.params.timestep.scheme == TimestepScheme::Hierarchical {
            return self.advance_block(dt);
        }
        let rules = TracerRules::new(&self.params.tracers, self.tracer_substeps(dt));
        let heun_start = HeunStart::collect(&self.particles, &rules);
        let u_start = self.particles.u.clone();
        integrator::open_step(
            &mut self.particles,
            &mut self.half,
            dt,
            &rules,
            &self.limits,
            &self.domain,
        );
        // sub-stepped tracers keep their accelerations at t for the first sub-step
        self.force_passes(&rules)?;
        if rules.substeps() > 1 {
            self.substep_tracers(dt, &rules)?;
        }
        integrator::close_step(
            &mut self.particles,
            &self.half,
            dt,
            &rules,
            &heun_start,
            &self.domain,
        );
        self.cooling_pass(dt, &rules);
        self.thermal_limits(&u_start);
        self.time += dt;
        self.step += 1;
        self.step_updates = self.particles.len() as u64;
        self.updates += self.step_updates;
        self.gravity_updates += self.step_updates;
        self.star_formation_pass(dt);
        self.contour_surgery()?;
        self.check_finite()?;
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

    /// Passes 2-4 at the current positions: density + h, hydro forces, gravity and the
    /// tracer pass, summed into `acc`.
    pub fn compute_forces(&mut self) -> Result<()> {
        self.force_passes(&TracerRules::new(&self.params.tracers, 1))
    }

    /// The force passes; tracers sub-stepped apart get gravity only (their sub-steps run
    /// the tracer pass themselves).
    fn force_passes(&mut self, rules: &TracerRules) -> Result<()> {
        let summed = self.reads_accelerations_summed();
        self.backend
            .set_summed_accelerations(summed.then_some(self.units.g));
        self.sph_passes()?;
        self.gravity_pass(rules)?;
        self.backend.finish_sph(&mut self.particles, &self.setup)?;
        let p = &mut self.particles;
        for i in 0..p.len() {
            if p.kind[i] != Kind::Tracer {
                p.acc[i] = p.acc_hydro[i] + p.acc_grav[i];
            }
        }
        if rules.substeps() == 1 && p.kind.contains(&Kind::Tracer) {
            self.tracer_pass()?;
        }
        Ok(())
    }

    /// Whether nothing reads the gas's hydro and gravitational accelerations apart, only
    /// their sum: not the bins (which hold the gravity's parts apart), tracked.csv (the
    /// pressure force) or surgery (a new tracer's gravity is its pair's).
    fn reads_accelerations_summed(&self) -> bool {
        self.params.timestep.scheme == TimestepScheme::Global
            && self.params.output.track_ids.is_empty()
            && self.contours.is_empty()
    }

    /// Pass 2: the neighbour grid, density and h, then the hydro forces, of the gas,
    /// begun: the gravity reads none of them, so a device runs it meanwhile and the
    /// results are taken after it (`Backend::finish_sph`).
    fn sph_passes(&mut self) -> Result<()> {
        let p = &mut self.particles;
        if p.kind.contains(&Kind::Gas) {
            self.backend
                .begin_density_and_hydro_forces(p, &self.setup)?;
        }
        Ok(())
    }

    /// Pass 3: gravity into acc_grav and potential, the non-tracers' field first, then
    /// the tracers' apart, so tracers never change the mesh geometry or refinements the
    /// other particles see. The statistics kept are those of the non-tracers' evaluation.
    fn gravity_pass(&mut self, rules: &TracerRules) -> Result<()> {
        let field = self.gravity_field(rules, None, Part::Whole)?;
        self.store_gravity(&field);
        Ok(())
    }

    /// A field from `gravity_field` into acc_grav (with the external field) and the
    /// potential of its targets.
    pub(super) fn store_gravity(&mut self, field: &[(usize, DVec3, f64)]) {
        let p = &mut self.particles;
        for &(i, acc, phi) in field {
            p.acc_grav[i] = acc;
            p.potential[i] = phi;
            if let Some(field) = &self.external {
                p.acc_grav[i] += field.acceleration(p.pos[i]);
            }
        }
    }

    /// One part of the self-gravity (`Part`) at the targets (`active`, or all), as
    /// (particle, acceleration, potential): every gravitating particle a source.
    pub(super) fn gravity_field(
        &mut self,
        rules: &TracerRules,
        active: Option<&[bool]>,
        part: Part,
    ) -> Result<Vec<(usize, DVec3, f64)>> {
        let p = &self.particles;
        let src: Vec<usize> = (0..p.len())
            .filter(|&i| rules.sources_gravity(p.kind[i]))
            .collect();
        let src_pos: Vec<DVec3> = src.iter().map(|&i| p.pos[i]).collect();
        let src_mass: Vec<f64> = src.iter().map(|&i| p.mass[i]).collect();
        let sources = Sources {
            pos: &src_pos,
            mass: &src_mass,
        };
        let (tracers, others): (Vec<usize>, Vec<usize>) = (0..p.len())
            .filter(|&i| active.is_none_or(|a| a[i]))
            .partition(|&i| p.kind[i] == Kind::Tracer);
        let mut out = Vec::with_capacity(tracers.len() + others.len());
        for (targets, are_tracers) in [(&others, false), (&tracers, true)] {
            if targets.is_empty() {
                continue;
            }
            let pos: Vec<DVec3> = targets.iter().map(|&i| p.pos[i]).collect();
            let self_mass: Vec<f64> = targets
                .iter()
                .map(|&i| {
                    if rules.sources_gravity(p.kind[i]) {
                        p.mass[i]
                    } else {
                        0.0
                    }
                })
                .collect();
            let targets_of = Targets {
                pos: &pos,
                self_mass: &self_mass,
            };
            let (acc, phi) = self.gravity.field_part(
                self.backend.as_mut(),
                &self.domain,
                sources,
                targets_of,
                part,
            )?;
            if !are_tracers && part != Part::Long {
                self.gravity_stats = self.gravity.take_stats();
            }
            out.extend(
                targets
                    .iter()
                    .enumerate()
                    .map(|(k, &i)| (i, acc[k], phi[k])),
            );
        }
        Ok(out)
    }

    /// Pass 4: the tracer pass (the gas fields at the tracers and, for active tracers,
    /// their SPH force), then each tracer's acceleration by its dynamics.
    fn tracer_pass(&mut self) -> Result<()> {
        let tp = &self.params.tracers;
        let p = &mut self.particles;
        let fields = self
            .backend
            .tracers(p, &self.setup, TracerRules::q_ij(tp))?;
        tracers::apply_dynamics(tp.dynamics, p, &fields);
        Ok(())
    }

    /// Sub-steps per step for the tracers: the power of two that brings the step to the
    /// tracers' own limit (1 when they set the global step, or need no shorter one). Read
    /// only; `advance(dt)` takes this many from the state it starts from.
    pub fn tracer_substeps(&self, dt: f64) -> usize {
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

    /// Pass 4 for sub-stepped tracers: they cross the step in kick-drift-kick sub-steps
    /// through the gas as the force pass left it (at the end of the step), each with a
    /// tracer pass; their gravity is held at its value for the step. The gas is not
    /// touched.
    fn substep_tracers(&mut self, dt: f64, rules: &TracerRules) -> Result<()> {
        let h = dt / rules.substeps() as f64;
        let floor = rules.u_floor(Kind::Tracer, self.limits.u_min);
        let tracers = self.particles.indices_of(Kind::Tracer);
        let heun = rules.follows_velocity_field(Kind::Tracer);
        for _ in 0..rules.substeps() {
            let p = &mut self.particles;
            let mut start = Vec::with_capacity(tracers.len());
            for &i in &tracers {
                start.push(HeunStart {
                    index: i,
                    pos: p.pos[i],
                    vel: p.vel[i],
                });
                if heun {
                    p.pos[i] = self.domain.wrap(p.pos[i] + p.vel[i] * h);
                } else {
                    self.half.open(p, i, h, (floor, None), &self.domain);
                }
            }
            self.tracer_pass()?;
            let p = &mut self.particles;
            for s in &start {
                if heun {
                    s.correct(p, h, &self.domain);
                } else {
                    self.half.close(p, s.index, h);
                }
            }
        }
        Ok(())
    }

    /// Pass 6: radiative cooling over the step at the end-of-step density (operator
    /// split).
    fn cooling_pass(&mut self, dt: f64, rules: &TracerRules) {
        if let Some(cooling) = &self.cooling {
            let p = &mut self.particles;
            for i in 0..p.len() {
                if rules.cools(p.kind[i]) {
                    p.u[i] = cooling.cool(p.u[i], p.density[i], dt);
                }
            }
        }
    }

    /// Pass 6: the temperature floor and ceiling on the gas, and the tracers' temperature
    /// policy (src/tracers/mod.rs) against their u at the step's start.
    pub(super) fn thermal_limits(&mut self, u_start: &[f64]) {
        let p = &mut self.particles;
        let tp = &self.params.tracers;
        let l = self.limits;
        for i in 0..p.len() {
            match p.kind[i] {
                Kind::Gas => p.u[i] = l.clamp_gas(p.u[i], p.density[i], p.mass[i]),
                Kind::Tracer => {
                    let start = u_start.get(i).copied().unwrap_or(p.u[i]);
                    p.u[i] =
                        tracers::limit_energy(tp, p.u[i], start, p.density[i], l.u_min, l.u_max);
                }
                _ => {}
            }
        }
    }

    /// Star formation over the synchronised interval `dt` just ended (src/star_formation.rs);
    /// the contours' members stay gas.
    pub(super) fn star_formation_pass(&mut self, dt: f64) {
        let Some(sf) = &self.star_formation else {
            return;
        };
        let members: HashSet<u64> = self
            .contours
            .iter()
            .flat_map(|c| c.members.iter().copied())
            .collect();
        let formed = sf.form(&mut self.particles, &members, dt, self.step);
        self.stars_formed.add(formed);
    }

    /// Pass 7: contour surgery after a step (src/tracers/surgery.rs): insert tracers into long gaps
    /// (up to the cap) and give them their SPH terms, then remove crowded tracers and cut
    /// filaments. Removal comes last: it renumbers the particles, and the tracer pass
    /// reads the gas as the force pass left it.
    pub(super) fn contour_surgery(&mut self) -> Result<()> {
        if self.contours.is_empty() {
            return Ok(());
        }
        let mut counts = vec![SurgeryCount::default(); self.contours.len()];
        self.insert_tracers(&mut counts)?;
        let cfg = &self.params.contours;
        if cfg.removal {
            let (gone, removed) =
                surgery::remove_crowded(&mut self.contours, &self.domain, &self.particles);
            self.particles.remove_ids(&gone);
            for (c, r) in removed.into_iter().enumerate() {
                counts[c].removed = r.removed;
                counts[c].length_removed = r.length_removed;
            }
        }
        if cfg.filament_cutoff > 0.0 {
            let gone = surgery::cut_filaments(
                &mut self.contours,
                cfg.filament_cutoff,
                &self.domain,
                &self.particles,
                &mut counts,
            );
            self.particles.remove_ids(&gone);
        }
        self.surgery = counts;
        Ok(())
    }

    /// Surgery's insertion: new tracers in the gaps wider than the insertion spacing, as
    /// many as `contours.max_tracers` leaves room for, with their initial velocity and
    /// their first tracer pass.
    fn insert_tracers(&mut self, counts: &mut [SurgeryCount]) -> Result<()> {
        let cfg = &self.params.contours;
        let tracers = self.particles.count(Kind::Tracer) as u64;
        let room = cfg.max_tracers.saturating_sub(tracers) as usize;
        let (plan, capped) =
            surgery::plan_insertions(&self.contours, cfg, &self.domain, &self.particles, room);
        self.cap_binding = capped;
        if plan.is_empty() {
            return Ok(());
        }
        let before: Vec<u64> = self.contours.iter().map(|c| c.inserted).collect();
        let new = surgery::insert(
            &mut self.contours,
            &plan,
            &mut self.particles,
            &mut self.next_id,
        );
        for (c, b) in before.iter().enumerate() {
            counts[c].inserted = self.contours[c].inserted - b;
        }
        let tp = &self.params.tracers;
        let q_ij = TracerRules::q_ij(tp);
        let p = &mut self.particles;
        let mut fields = self.backend.tracers(p, &self.setup, q_ij)?;
        if cfg.initial_velocity == InitialVelocity::Velsmooth {
            surgery::apply_initial_velocity(cfg.initial_velocity, &new, &fields, p);
            // the viscous and du/dt terms depend on the velocity just set
            fields = self.backend.tracers(p, &self.setup, q_ij)?;
        }
        tracers::apply_dynamics(tp.dynamics, p, &fields);
        Ok(())
    }

    /// `timestep.dt_max` in internal units (the parameter is in the run's time unit, Myr
    /// for astro units).
    pub fn dt_max(&self) -> f64 {
        self.units
            .param_time_to_internal(self.params.timestep.dt_max)
    }

    /// A step that left a non-finite value stops the run (its last checkpoint is kept).
    pub(super) fn check_finite(&self) -> Result<()> {
        match self.particles.first_non_finite() {
            None => Ok(()),
            Some((i, what)) => Err(Error::NonFinite {
                step: self.step,
                time: self.time,
                message: format!(
                    "particle {} (id {}) has a non-finite {what}",
                    i, self.particles.id[i]
                ),
            }),
        }
    }

    /// Pass 8: the step the current state allows (thesis §2.3.3), and the ID of the
    /// particle that sets it (None: dt_max does).
    /// A hierarchical run's step is the block, dt_max.
    pub(super) fn timestep(&self) -> (f64, Option<u64>) {
        if self.params.timestep.scheme == TimestepScheme::Hierarchical {
            return (self.dt_max(), None);
        }
        let (dt, who) = timestep::global_timestep(
            &self.particles,
            &self.params.timestep,
            self.dt_max(),
            &self.setup.viscosity,
            self.params.gravity.softening,
            self.params.tracers.timestep == TracerTimestep::Global,
        );
        (dt, who.map(|i| self.particles.id[i]))
    }
}
