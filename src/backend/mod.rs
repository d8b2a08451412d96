//! The backend contract: the pairwise SPH sums (density and h, pressure force with
//! artificial viscosity and du/dt), mesh mass assignment and short-range pair gravity. The CPU backend is the reference; a GPU backend runs the
//! same passes as WGSL kernels.

pub mod cpu;
pub mod gpu;

use crate::domain::Domain;
pub use crate::gravity::MeshOps;
use crate::particles::Particles;
use crate::sph::{SmoothingLengthRule, Viscosity};
pub(crate) use crate::tracers::sampling::TracerSample;
use crate::Result;
use glam::DVec3;

/// Everything the SPH passes need besides the particles.
#[derive(Clone, Copy, Debug)]
pub struct SphSetup {
    pub domain: Domain,
    pub rule: SmoothingLengthRule,
    pub viscosity: Viscosity,
    pub gamma: f64,
}

/// The SPH passes; the mesh operations gravity asks for are the supertrait
/// (`gravity::MeshOps`).
pub trait Backend: MeshOps + Send {
    /// Human-readable name (the adapter, for a GPU).
    fn name(&self) -> String;

    /// Smoothing length, density, pressure, sound speed and neighbour count of every gas
    /// particle, from positions and the previous h.
    fn density(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()>;

    /// acc_hydro (and its viscous part acc_visc), dudt and mu_max of every gas particle, from the state left by `density`
    /// (positions, velocities and u as `density` saw them).
    fn hydro_forces(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()>;

    /// `density` then `hydro_forces`, as one pass of the step: a device backend runs
    /// both in one submission, with no read-back between them.
    fn density_and_hydro_forces(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()> {
        self.begin_density_and_hydro_forces(p, setup)?;
        self.finish_sph(p, setup)
    }

    /// `density_and_hydro_forces` begun: a device backend sends it and goes on, its
    /// results in `p` only after `finish_sph`, so that the passes in between (the
    /// gravity's, which read no SPH field of the gas) need no wait for it. The default
    /// runs `density` then `hydro_forces` now.
    fn begin_density_and_hydro_forces(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
    ) -> Result<()> {
        self.density(p, setup)?;
        self.hydro_forces(p, setup)
    }

    /// `density_and_hydro_forces_of` begun, as `begin_density_and_hydro_forces`; the
    /// default runs `density_of` then `hydro_forces_of` now.
    fn begin_density_and_hydro_forces_of(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        active: &[u32],
    ) -> Result<()> {
        self.density_of(p, setup, active)?;
        self.hydro_forces_of(p, setup, active)
    }

    /// The results of the SPH pass begun last into `p` (h, density, P, c, neighbour
    /// counts and the hydro sums, as the pass run at once gives them); nothing where
    /// they are there already. Every `begin_*` is finished before the next pass over
    /// the gas.
    fn finish_sph(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()> {
        let _ = (p, setup);
        Ok(())
    }

    /// The tracer pass, after the gas passes and gravity. For each tracer: h by the gas's
    /// rule and the gas density at it (its own mass not counted), P and c from its own u,
    /// the gas fields interpolated there (thesis eqs. 2.4-2.5, returned), and with
    /// `q_ij` (active tracers) the pairwise SPH force from the gas within 2h_t with the
    /// viscosity scaled by q_ij, into acc_hydro, dudt and mu_max. Reads the gas's h,
    /// density, pressure, sound speed, velocity, u, total acceleration and du/dt; writes
    /// nothing of any non-tracer.
    fn tracers(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        q_ij: Option<f64>,
    ) -> Result<TracerFields>;

    /// The density pass of a hierarchical step: h, density and neighbour count of the
    /// `active` gas particles (ascending indices) at the current positions, over all the
    /// gas; pressure and sound speed of every gas particle from its density and its
    /// current (predicted) u. The inactive gas keeps the h and density of its last active
    /// step.
    fn density_of(&mut self, p: &mut Particles, setup: &SphSetup, active: &[u32]) -> Result<()> {
        let _ = (p, setup, active);
        Err(self.no_active_passes())
    }

    /// The hydro pass of a hierarchical step for the `active` gas, after `density_of`:
    /// the pairs within 2 max(h_i, h_j) over all the gas, each j as it stands (its
    /// predicted v and u, its last h and density).
    fn hydro_forces_of(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        active: &[u32],
    ) -> Result<()> {
        let _ = (p, setup, active);
        Err(self.no_active_passes())
    }

    /// `density_of` then `hydro_forces_of`, as one pass of a hierarchical step: a device
    /// backend runs both in one submission, with no read-back between them.
    fn density_and_hydro_forces_of(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        active: &[u32],
    ) -> Result<()> {
        self.begin_density_and_hydro_forces_of(p, setup, active)?;
        self.finish_sph(p, setup)
    }

    /// The tracer pass (`tracers`) for the `active` tracers only.
    fn tracers_of(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        q_ij: Option<f64>,
        active: &[u32],
    ) -> Result<TracerFields> {
        let _ = (p, setup, q_ij, active);
        Err(self.no_active_passes())
    }

    /// Why a backend without the active-set passes cannot run hierarchical steps.
    fn no_active_passes(&self) -> crate::Error {
        crate::Error::Invalid(format!(
            "timestep.scheme = \"hierarchical\" needs the active-set SPH passes, which the {} backend lacks; run it with --backend cpu",
            self.name()
        ))
    }

    /// Whether the run needs each gas particle's neighbour count and the viscous part of
    /// its acceleration (n_neighbours, acc_visc: tracked.csv records them). Where it does
    /// not, a backend may leave both 0 and spare their transfer; the quantities a step
    /// integrates are the same either way. On until told otherwise.
    fn set_sph_diagnostics(&mut self, on: bool) {
        let _ = on;
    }

    /// Whether the run reads the gas's hydro and gravitational accelerations only as
    /// their sum `acc` (Some(G), the gravity solver's constant, by which it scales the
    /// per-unit-G pair field). Where it does, a backend may add the hydro acceleration
    /// into the gravity pass's field at the gas (over G) rather than send it back apart:
    /// acc_hydro may then read zero and acc_grav hold both, from `finish_sph` on. Off
    /// until told otherwise.
    fn set_summed_accelerations(&mut self, g: Option<f64>) {
        let _ = g;
    }

    /// The gas's smoothing tree of the last `density_of` (positions and h as that pass
    /// left them), where the backend keeps one on the host: the limiter's neighbour
    /// search reuses it rather than building its own.
    fn smoothing_tree(&self) -> Option<&crate::neighbours::smoothing_tree::SmoothingTree> {
        None
    }
    /// The gas neighbours j ≠ i within 2 max(h_i, h_j) of each particle of the last
    /// `hydro_forces_of`'s active set, in that set's order, where the backend keeps them
    /// on the host: the limiter and the wake-up read the pairs the hydro sum just used
    /// rather than searching again.
    fn active_gas_neighbours(&self) -> Option<&crate::neighbours::rows::NeighbourRows> {
        None
    }
    /// Seconds spent in each phase since the last `reset_times`.
    fn times(&self) -> BackendTimes;
    fn reset_times(&mut self);

    /// Device memory held (bytes); 0 for the CPU.
    fn device_bytes(&self) -> u64 {
        0
    }

    /// Device buffer allocations so far (grow-only buffers; 0 for the CPU).
    fn allocations(&self) -> u64 {
        0
    }

    /// What the device has done so far (transfers, dispatches, objects created); None
    /// for the CPU.
    fn counters(&self) -> Option<DeviceCounters> {
        None
    }
}

/// What a device backend has done, counted where the GPU code does it (the device
/// context creates every buffer and bind group, records every write, copy back and
/// dispatch, and makes every submission and wait), so no path escapes the counts.
///
/// `bytes_up` and `bytes_down` are the particle state and the passes' settings;
/// `mesh_bytes_up` and `mesh_bytes_down` the AP3M mesh (the assigned mass read back for
/// the host's FFT, mesh fields sent for interpolation), apart because they move for as
/// long as the host does the FFT.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct DeviceCounters {
    pub bytes_up: u64,
    pub bytes_down: u64,
    pub mesh_bytes_up: u64,
    pub mesh_bytes_down: u64,
    /// Compute dispatches.
    pub dispatches: u64,
    /// Bind groups created.
    pub bind_groups: u64,
    /// Device buffers created (staging buffers included).
    pub buffers: u64,
    /// Command submissions.
    pub submissions: u64,
    /// Times the host waited for the device (each a host-device round trip).
    pub waits: u64,
    /// Device seconds of each kind of pass from timestamp queries, None where the
    /// adapter lacks `TIMESTAMP_QUERY`.
    pub kernel_seconds: Option<PassSeconds>,
}

/// Device seconds per kind of pass, from timestamp queries around its kernels.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct PassSeconds {
    pub density: f64,
    pub hydro: f64,
    pub tracers: f64,
    pub pair_gravity: f64,
    pub mass_assignment: f64,
    pub interpolation: f64,
}

impl DeviceCounters {
    /// The counts since `before`.
    pub fn since(&self, before: &DeviceCounters) -> DeviceCounters {
        let seconds = match (self.kernel_seconds, before.kernel_seconds) {
            (Some(a), Some(b)) => Some(PassSeconds {
                density: a.density - b.density,
                hydro: a.hydro - b.hydro,
                tracers: a.tracers - b.tracers,
                pair_gravity: a.pair_gravity - b.pair_gravity,
                mass_assignment: a.mass_assignment - b.mass_assignment,
                interpolation: a.interpolation - b.interpolation,
            }),
            (a, _) => a,
        };
        DeviceCounters {
            bytes_up: self.bytes_up - before.bytes_up,
            bytes_down: self.bytes_down - before.bytes_down,
            mesh_bytes_up: self.mesh_bytes_up - before.mesh_bytes_up,
            mesh_bytes_down: self.mesh_bytes_down - before.mesh_bytes_down,
            dispatches: self.dispatches - before.dispatches,
            bind_groups: self.bind_groups - before.bind_groups,
            buffers: self.buffers - before.buffers,
            submissions: self.submissions - before.submissions,
            waits: self.waits - before.waits,
            kernel_seconds: seconds,
        }
    }
}

/// Wall seconds per backend phase. `grid` is the SPH neighbour grid; `upload`,
/// `download` the host-device transfers; `host` the host's share of the passes
/// (reordering, prefix sums).
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct BackendTimes {
    pub grid: f64,
    pub tracers: f64,
    pub density: f64,
    pub forces: f64,
    pub assign: f64,
    pub pp: f64,
    /// The mesh's fields at the particles, where the backend does it (else the host's
    /// AP3M phase).
    pub interpolate: f64,
    pub upload: f64,
    pub download: f64,
    pub host: f64,
}

impl std::ops::AddAssign for BackendTimes {
    fn add_assign(&mut self, d: BackendTimes) {
        self.grid += d.grid;
        self.tracers += d.tracers;
        self.density += d.density;
        self.forces += d.forces;
        self.assign += d.assign;
        self.pp += d.pp;
        self.interpolate += d.interpolate;
        self.upload += d.upload;
        self.download += d.download;
        self.host += d.host;
    }
}

/// The gas fields interpolated at the tracers, sum_b m_b X_b / rho_b W(r_tb, h_t) over the
/// gas (thesis eq. 2.4 for velocity, 2.5 for acceleration; u and du/dt likewise).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TracerFields {
    /// Particle index of each tracer, ascending.
    pub index: Vec<u32>,
    pub vel: Vec<DVec3>,
    pub acc: Vec<DVec3>,
    pub u: Vec<f64>,
    pub dudt: Vec<f64>,
    /// The Shepard normaliser sum_b m_b / rho_b W(r_tb, h_t) (1 up to SPH's
    /// discretisation error), to normalise an interpolation where a uniform field must be
    /// reproduced exactly.
    pub norm: Vec<f64>,
}

/// Which backend a run or bench asks for (`--backend`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    Cpu,
    /// Any wgpu adapter, software ones included.
    Gpu,
    /// A hardware GPU if wgpu finds one, else the CPU.
    Auto,
}

/// Open the backend asked for. The note, when there is one, says why `auto` fell back
/// to the CPU (wgpu's reason), in one line.
pub fn open(kind: BackendKind) -> Result<(Box<dyn Backend>, Option<String>)> {
    use gpu::{AdapterChoice, GpuBackend};
    match kind {
        BackendKind::Cpu => Ok((Box::new(cpu::CpuBackend::new()), None)),
        BackendKind::Gpu => match GpuBackend::new(AdapterChoice::Any) {
            Ok(g) => Ok((Box::new(g), None)),
            Err(why) => Err(crate::Error::Invalid(format!("--backend gpu: {why}"))),
        },
        BackendKind::Auto => match GpuBackend::new(AdapterChoice::Hardware) {
            Ok(g) => Ok((Box::new(g), None)),
            Err(why) => Ok((
                Box::new(cpu::CpuBackend::new()),
                Some(format!("--backend auto: using the CPU ({why})")),
            )),
        },
    }
}
