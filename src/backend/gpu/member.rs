//! The member's half of the GPU backend: what a simulation's backend keeps on the host
//! between passes (the gas's rows and grid origin, the active set, which density pass
//! its gas on the device came from) and the `Backend` contract over a `Link` to a device:
//! the device itself for a solo run, the batching service for an ensemble member
//! (`service.rs`). The passes' host halves are in `sph.rs`, `active.rs`, `tracers.rs`,
//! `mesh.rs` and `pairs.rs`.

use super::active::ActiveSet;
use super::batch::{ReplyBody, Request};
use super::context::describe;
use super::layout::{f32x3, VelU};
use super::Device;
use crate::backend::{Backend, BackendTimes, DeviceCounters, SphSetup, TracerFields};
use crate::gravity::mesh::{Assignment, MeshGeometry};
use crate::gravity::pp::PpKernel;
use crate::gravity::{MeshAt, MeshOps, PairTargets};
use crate::neighbours::CellGrid;
use crate::particles::{Kind, Particles};
use crate::Result;
use glam::DVec3;

/// How a member reaches a device: one request at a time, answered in turn.
pub trait Link: Send {
    /// The adapter's description, for logs.
    fn adapter_name(&self) -> String;
    fn call(&mut self, request: Request) -> Result<super::batch::Reply>;
}

impl Link for Device {
    fn adapter_name(&self) -> String {
        describe(&self.gpu.info)
    }

    fn call(&mut self, request: Request) -> Result<super::batch::Reply> {
        let mut replies = self.serve(&[(0, &request)])?;
        Ok(replies.remove(0))
    }
}

/// A device lent to one member after another (a bench's solo runs on one device): each
/// request is served alone, as by the device's own member.
impl Link for std::sync::Arc<std::sync::Mutex<Device>> {
    fn adapter_name(&self) -> String {
        self.lock()
            .unwrap_or_else(|e| e.into_inner())
            .adapter_name()
    }

    fn call(&mut self, request: Request) -> Result<super::batch::Reply> {
        self.lock().unwrap_or_else(|e| e.into_inner()).call(request)
    }
}

/// A mesh assignment's sources: the device's number of the assignment, the mesh origin,
/// the origin the device holds them relative to and that less the mesh's in f32 (the
/// assignment's `MeshUniform::shift`), the device row of each where it is not its index
/// (the gas read first), the positions and the masses.
#[derive(Default)]
pub(super) struct Assigned {
    pub generation: u64,
    pub origin: DVec3,
    pub from: DVec3,
    pub shift: [f32; 3],
    pub row_of: Option<Vec<u32>>,
    /// The density pass whose gas it read first (where `row_of`).
    pub gas: Option<u64>,
    pub pos: Vec<DVec3>,
    pub mass: Vec<f64>,
}

/// Where the hydro accelerations of the SPH pass pending are: sent back with it, held
/// on the device (to be added into the gravity's pair field at the gas, times 1/G;
/// where no pair pass adds them they come back with the pass's results), or added
/// there by a pair pass, whose field then holds them.
#[derive(Clone, Copy, Default, PartialEq)]
pub(super) enum HeldAcc {
    #[default]
    No,
    OnDevice,
    Added,
}

/// An SPH pass sent and not yet collected: how its results are stored.
pub(super) enum Pending {
    /// Every gas particle's, by row.
    Whole,
    /// An active set's (which particles are active).
    Active(Vec<bool>),
}

/// What a member keeps between passes.
#[derive(Default)]
pub(super) struct MemberHost {
    /// Particle index of each gas row (the gas particles in index order; the device
    /// sorts them into its grid and returns results by row).
    pub gas: Vec<u32>,
    /// Corner of the gas grid (device positions are relative to it).
    pub grid_origin: DVec3,
    /// The gas's positions and masses by row as the last density pass sent them (a mesh
    /// assignment over them reads them on the device).
    pub gas_pos: Vec<DVec3>,
    pub gas_mass: Vec<f64>,
    /// The gas accelerations are on the device for this force pass (the tracer sub-steps
    /// and surgery of a step reuse them).
    pub gas_acc_uploaded: bool,
    /// The last mesh assignment's sources, as the device holds them.
    pub assigned: Option<Assigned>,
    /// The active set of the last `density_of` (None after a whole-gas density pass).
    pub active: Option<ActiveSet>,
    /// The device's number of the density pass that put this member's gas there.
    pub generation: u64,
    /// Its SPH pass sent, its results not yet collected.
    pub pending: Option<Pending>,
    /// The run does not record the gas's neighbour counts and viscous accelerations
    /// (`Backend::set_sph_diagnostics`): the device keeps them.
    pub spare_diagnostics: bool,
    /// 1/G where the run reads the gas's hydro and gravitational accelerations only
    /// summed (`Backend::set_summed_accelerations`): its whole-gas SPH passes then leave
    /// the accelerations on the device (`held_acc.rs`).
    pub summed_inv_g: Option<f32>,
    pub held_acc: HeldAcc,
    pub times: BackendTimes,
    pub device_bytes: u64,
    /// The device's counts as its last reply gave them (an ensemble's device counts
    /// every member's passes).
    pub counters: DeviceCounters,
}

impl MemberHost {
    /// One request through `link`; the device's times and memory noted.
    pub fn call(&mut self, link: &mut dyn Link, request: Request) -> Result<ReplyBody> {
        if self.pending.is_some() && request.kind().reads_the_gas() {
            return Err(crate::Error::Invalid(
                "GPU: an SPH pass begun (begin_density_and_hydro_forces) was not finished (finish_sph) before the next pass over the gas".into(),
            ));
        }
        let reply = link.call(request)?;
        self.times += reply.times;
        self.device_bytes = reply.device_bytes;
        self.counters = reply.counters;
        Ok(reply.body)
    }
}

/// Positions (relative to `origin`), masses, velocities and u, and the previous h of
/// the gas particles `gas`, by row.
pub(super) fn gas_rows(p: &Particles, gas: &[u32], origin: DVec3) -> super::batch::GasRows {
    let each = |f: &dyn Fn(usize) -> f32| gas.iter().map(|&i| f(i as usize)).collect();
    let gas = gas.iter().map(|&i| i as usize);
    super::batch::GasRows {
        pos: gas.clone().map(|i| f32x3(p.pos[i] - origin)).collect(),
        mass: each(&|i| p.mass[i] as f32),
        vel_u: gas.map(|i| VelU::new(p.vel[i], p.u[i])).collect(),
        h: each(&|i| p.h[i] as f32),
    }
}

/// A GPU backend: a member joined to a device by `L`.
pub struct GpuMember<L> {
    link: L,
    host: MemberHost,
}

impl<L: Link> GpuMember<L> {
    pub fn joined(link: L) -> GpuMember<L> {
        GpuMember {
            link,
            host: MemberHost::default(),
        }
    }

    pub fn link(&self) -> &L {
        &self.link
    }
}

impl<L: Link> MeshOps for GpuMember<L> {
    fn assign_mass(
        &mut self,
        geom: &MeshGeometry,
        scheme: Assignment,
        pos: &[DVec3],
        mass: &[f64],
    ) -> Result<Vec<f64>> {
        self.host
            .assign_mass(&mut self.link, geom, scheme, pos, mass)
    }

    fn interpolate(
        &mut self,
        geom: &MeshGeometry,
        scheme: Assignment,
        fields: &[[f64; 4]],
        pos: &[DVec3],
    ) -> Result<Vec<[f64; 4]>> {
        self.host
            .interpolate(&mut self.link, geom, scheme, fields, pos)
    }

    fn short_range_gravity(
        &mut self,
        kernel: PpKernel,
        grid: &CellGrid,
        mass: &[f64],
        targets: PairTargets,
    ) -> Result<(Vec<(DVec3, f64)>, u64)> {
        self.host
            .short_range_gravity(&mut self.link, kernel, grid, mass, targets)
    }

    fn sums_mesh_with_pairs(&self) -> bool {
        true
    }

    fn mesh_and_pair_field(
        &mut self,
        kernel: PpKernel,
        grid: &CellGrid,
        mass: &[f64],
        targets: PairTargets,
        n_pair: usize,
        mesh: MeshAt,
    ) -> Result<(Vec<(DVec3, f64)>, u64)> {
        self.host
            .mesh_and_pair_field(&mut self.link, kernel, grid, mass, targets, n_pair, mesh)
    }
}

impl<L: Link> Backend for GpuMember<L> {
    fn name(&self) -> String {
        format!("gpu: {}", self.link.adapter_name())
    }

    fn density(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()> {
        self.host.density(&mut self.link, p, setup)
    }

    fn hydro_forces(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()> {
        self.host.hydro(&mut self.link, p, setup)
    }

    fn begin_density_and_hydro_forces(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
    ) -> Result<()> {
        self.host.begin_sph(&mut self.link, p, setup)
    }

    fn finish_sph(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()> {
        self.host.finish_sph(&mut self.link, p, setup)
    }

    fn tracers(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        q_ij: Option<f64>,
    ) -> Result<TracerFields> {
        let index = p.indices_u32(Kind::Tracer);
        self.host.tracers(&mut self.link, p, setup, q_ij, index)
    }

    fn density_of(&mut self, p: &mut Particles, setup: &SphSetup, active: &[u32]) -> Result<()> {
        self.host.density_of(&mut self.link, p, setup, active)
    }

    fn hydro_forces_of(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        active: &[u32],
    ) -> Result<()> {
        self.host.hydro_of(&mut self.link, p, setup, active)
    }

    fn begin_density_and_hydro_forces_of(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        active: &[u32],
    ) -> Result<()> {
        self.host.begin_sph_of(&mut self.link, p, setup, active)
    }

    fn tracers_of(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        q_ij: Option<f64>,
        active: &[u32],
    ) -> Result<TracerFields> {
        self.host
            .tracers(&mut self.link, p, setup, q_ij, active.to_vec())
    }

    fn set_sph_diagnostics(&mut self, on: bool) {
        self.host.spare_diagnostics = !on;
    }

    fn set_summed_accelerations(&mut self, g: Option<f64>) {
        self.host.summed_inv_g = g.map(|g| (1.0 / g) as f32);
    }

    fn times(&self) -> BackendTimes {
        self.host.times
    }

    fn reset_times(&mut self) {
        self.host.times = BackendTimes::default();
    }

    fn device_bytes(&self) -> u64 {
        self.host.device_bytes
    }

    fn allocations(&self) -> u64 {
        self.host.counters.buffers
    }

    fn counters(&self) -> Option<DeviceCounters> {
        Some(self.host.counters)
    }
}
