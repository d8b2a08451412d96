//! The simulation state: the particles, the clock, the run's setup (units, domain, the
//! SPH setup, the gravity solver, the external field, cooling, the energy limits) and the
//! contours; built at t = 0 from initial conditions or from a checkpoint. One step of it
//! is `src/engine/step.rs`.

use super::integrator::HalfStep;
use crate::backend::{Backend, SphSetup};
use crate::config::{IcGenerator, Params, RingRadiusUnit};
use crate::domain::Domain;
use crate::gravity::ap3m::Ap3mStats;
use crate::gravity::{solver, ExternalField, GravitySolver};
use crate::particles::{Kind, Particles};
use crate::sph::jeans::JeansFloor;
use crate::sph::{SmoothingLengthRule, Viscosity};
use crate::star_formation::{Formed, StarFormation};
use crate::thermal::{Cooling, EnergyLimits};
use crate::tracers::contour::{self, Contour, SurgeryCount};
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
    /// The gas's temperature floor and ceiling as specific energies.
    pub limits: EnergyLimits,
    /// The gravity solver `gravity.solver` names, and the statistics of its last
    /// evaluation of the non-tracers' field (AP3M only).
    pub gravity: Box<dyn GravitySolver>,
    pub gravity_stats: Option<Ap3mStats>,
    /// A field every particle feels besides self-gravity (a disk run's static halo).
    pub external: Option<Box<dyn ExternalField>>,
    /// Radiative cooling (thermal.cooling).
    pub(super) cooling: Option<Cooling>,
    /// Star formation (`star_formation.enabled`), and what it formed since the run began
    /// or resumed.
    pub(super) star_formation: Option<StarFormation>,
    pub stars_formed: Formed,
    /// The contours (src/tracers/contour.rs), their last step's surgery, and the next free
    /// particle ID for inserted tracers.
    pub contours: Vec<Contour>,
    pub surgery: Vec<SurgeryCount>,
    pub next_id: u64,
    /// Set when the tracer cap stopped an insertion this step (for the log).
    pub cap_binding: bool,
    /// Particle updates (force evaluations of one particle) since the run began or
    /// resumed, and the bins' occupancy at the last hierarchical block's start.
    pub updates: u64,
    /// Particle updates in the last step (a hierarchical run's block).
    pub step_updates: u64,
    /// Gravity evaluations of one particle since the run began or resumed: the updates,
    /// less those of split gas between its gravity kicks (`timestep.split_gravity`).
    pub gravity_updates: u64,
    /// Hierarchical sub-steps (ticks of a block where some steps end) since the run
    /// began or resumed.
    pub substeps: u64,
    pub bin_occupancy: Vec<u64>,
    /// Per bin, the count each step condition put there at that block's start
    /// (`timebins::conditions_per_bin`).
    pub bin_conditions: Vec<[u64; 6]>,
    /// Scratch of the step in progress.
    pub(super) half: HalfStep,
}

impl Simulation {
    /// A simulation at t = 0 from initial conditions: validates them and computes the
    /// first forces and timestep.
    pub fn new(params: Params, particles: Particles, backend: Box<dyn Backend>) -> Result<Self> {
        check_initial_conditions(&params, &particles)?;
        let mut sim = Simulation::assemble(params, particles, backend, 0.0, 0, 0.0)?;
        sim.check_inside_periodic_box()?;
        sim.thermal_limits(&[]);
        sim.compute_forces()?;
        if sim.limits.jeans.is_some() {
            // the Jeans floor is set by the density (which u does not change): the gas
            // floored at its first densities, and its pressure forces taken again
            sim.thermal_limits(&[]);
            sim.compute_forces()?;
        }
        sim.contours = contour::select(&sim.contour_params()?, &sim.domain, &sim.particles)?;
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
        let domain = params.domain.domain();
        let gamma = params.sph.gamma;
        let thermal = &params.thermal;
        let cooling = thermal
            .cooling
            .then(|| Cooling::new(&units, gamma, thermal.e_min_k));
        let limits = EnergyLimits {
            u_min: units.internal_energy(thermal.e_min_k, gamma),
            u_max: units.internal_energy(thermal.e_max_k, gamma),
            jeans: (thermal.jeans_floor > 0.0).then(|| {
                JeansFloor::new(thermal.jeans_floor, params.sph.n_neighbours, gamma, units.g)
            }),
        };
        let star_formation = params.star_formation.enabled.then(|| {
            StarFormation::new(
                &params.star_formation,
                units,
                gamma,
                params.sph.n_neighbours,
            )
        });
        let mut backend = backend;
        // only tracked.csv reads the gas's neighbour counts and viscous parts
        backend.set_sph_diagnostics(!params.output.track_ids.is_empty());
        Ok(Simulation {
            setup: sph_setup(&params, domain),
            gravity: solver::from_params(&params.gravity, units.g),
            gravity_stats: None,
            external: external_field(&params, &units),
            params,
            units,
            domain,
            particles,
            backend,
            time,
            step,
            dt_next,
            dt_limiter: None,
            limits,
            cooling,
            star_formation,
            stars_formed: Formed::default(),
            contours: Vec::new(),
            surgery: Vec::new(),
            next_id: 0,
            cap_binding: false,
            updates: 0,
            step_updates: 0,
            gravity_updates: 0,
            substeps: 0,
            bin_occupancy: Vec::new(),
            bin_conditions: Vec::new(),
            half: HalfStep::default(),
        })
    }

    /// The contour settings with ring radii in internal units (a disk's scale lengths
    /// resolved).
    fn contour_params(&self) -> Result<crate::config::ContourParams> {
        let mut contours = self.params.contours.clone();
        if contours.ring_radius_unit == RingRadiusUnit::ScaleLength {
            if self.params.initial_conditions.generator != IcGenerator::Disk {
                return Err(Error::Invalid(
                    "contours.ring_radius_unit = \"scale-length\" needs initial_conditions.generator = \"disk\" (the scale length is the generator's)".into(),
                ));
            }
            let d = &self.params.initial_conditions.disk;
            let h = crate::galaxy::scales(&d.model()).scale_length / self.units.length_kpc;
            contours.ring_radius.iter_mut().for_each(|r| *r *= h);
        }
        Ok(contours)
    }

    fn check_inside_periodic_box(&self) -> Result<()> {
        if !self.domain.periodic {
            return Ok(());
        }
        let size = self.domain.size;
        let p = &self.particles;
        match (0..p.len())
            .find(|&i| p.pos[i].cmplt(DVec3::ZERO).any() || p.pos[i].cmpge(size).any())
        {
            None => Ok(()),
            Some(i) => Err(Error::BadParticle {
                index: i,
                id: p.id[i],
                message: format!(
                    "position {:?} lies outside the periodic box [0, {:?})",
                    p.pos[i], size
                ),
            }),
        }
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
            if let Some(field) = &self.external {
                e.potential += p.mass[i] * field.potential(p.pos[i]);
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

/// The checks initial conditions pass before a run starts (before its directory is
/// made): particles there, not all at one point, valid, and a softening the particles'
/// spacing allows.
pub(super) fn check_initial_conditions(params: &Params, particles: &Particles) -> Result<()> {
    check_not_degenerate(particles)?;
    particles.validate()?;
    let gravitating: Vec<DVec3> = (0..particles.len())
        .filter(|&i| particles.kind[i].gravitates())
        .map(|i| particles.pos[i])
        .collect();
    params
        .gravity
        .check_against_spacing(&gravitating)
        .map_err(Error::Invalid)?;
    Ok(())
}

/// Initial conditions a run cannot start from: none at all, or several particles all at
/// one point (no smoothing length, no density, no potential).
fn check_not_degenerate(p: &Particles) -> Result<()> {
    if p.is_empty() {
        return Err(Error::Invalid(
            "the initial conditions hold no particles".into(),
        ));
    }
    if p.len() > 1 && p.pos.iter().all(|&x| x == p.pos[0]) {
        return Err(Error::Invalid(format!(
            "all {} particles of the initial conditions are at one point, {:?}",
            p.len(),
            p.pos[0]
        )));
    }
    Ok(())
}

/// The SPH passes' setup from the `[sph]` table.
fn sph_setup(params: &Params, domain: Domain) -> SphSetup {
    let sph = &params.sph;
    SphSetup {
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
    }
}

/// The rigid halo of a disk run with `halo = "static"`.
fn external_field(params: &Params, units: &Units) -> Option<Box<dyn ExternalField>> {
    match params.initial_conditions.generator {
        IcGenerator::Disk => crate::galaxy::static_halo(&params.initial_conditions.disk, units)
            .map(|h| Box::new(h) as Box<dyn ExternalField>),
        _ => None,
    }
}
