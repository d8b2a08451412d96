//! The GPU backend: the backend contract as WGSL compute kernels (`shaders/`) run through
//! wgpu, on any adapter wgpu finds (a workstation or cluster GPU, or lavapipe).
//!
//! Per step the host builds the neighbour grid (a counting sort, O(N), cheaper than the
//! transfer of the particles to sort on the device) and uploads positions, velocities,
//! u and the previous h in grid order; the kernels return what the host integrates
//! (h, rho, P, c, the accelerations, du/dt and the signal speed). Device buffers are kept
//! and grown, never reallocated per step. Arithmetic is f32 with positions relative to
//! the grid corner; every sum runs in a fixed order per thread and the mesh accumulates
//! in 64-bit fixed point, so a run is bit-identical on the same adapter.

pub mod context;
mod layout;

use super::{cpu, Backend, BackendTimes, SphSetup, TracerFields, TracerSample};
use crate::gravity::mesh::{Assignment, MeshGeometry};
use crate::gravity::pp::PpKernel;
use crate::gravity::softening;
use crate::neighbours::CellGrid;
use crate::particles::{Kind, Particles};
use crate::{Error, Result};
pub use context::{describe, AdapterChoice};
use context::{read_back, DeviceArray, Gpu};
use glam::DVec3;
use std::time::Instant;
use layout::{GridUniform, MeshUniform, PpUniform, SphUniform, TracerUniform};

/// Most neighbours the device's h rule can rank (MAX_KEPT - 1 in density.wgsl).
pub const MAX_NEIGHBOURS: usize = 63;

/// Intervals of the S2 tables of the pair-gravity kernel (as PpTable).
const PP_TABLE: usize = 4096;

/// The SPH, pair-gravity and mesh buffers, each grown to the largest size needed.
struct Buffers {
    staging: DeviceArray,
    // SPH
    grid_u: DeviceArray,
    sph_u: DeviceArray,
    cell_start: DeviceArray,
    sorted: DeviceArray,
    vel_u: DeviceArray,
    h_old: DeviceArray,
    state: DeviceArray,
    n_nb: DeviceArray,
    rev_count: DeviceArray,
    rev_start: DeviceArray,
    rev_cursor: DeviceArray,
    rev: DeviceArray,
    acc_dudt: DeviceArray,
    /// (viscous acceleration, mu_max) per gas particle
    mu_max: DeviceArray,
    // tracers
    gas_acc_dudt: DeviceArray,
    tracer_u: DeviceArray,
    tracer_pos_h: DeviceArray,
    tracer_vel_u: DeviceArray,
    tracer_out: DeviceArray,
    // pair gravity
    pp_grid_u: DeviceArray,
    pp_u: DeviceArray,
    pp_cell_start: DeviceArray,
    pp_sorted: DeviceArray,
    pp_targets: DeviceArray,
    pp_table: DeviceArray,
    pp_field: DeviceArray,
    pp_pairs: DeviceArray,
    // mesh assignment
    mesh_u: DeviceArray,
    mesh_sources: DeviceArray,
    mass_hi: DeviceArray,
    mass_lo: DeviceArray,
}

impl Buffers {
    fn new() -> Buffers {
        let s = DeviceArray::storage;
        let u = DeviceArray::uniform;
        Buffers {
            staging: DeviceArray::staging("staging"),
            grid_u: u("grid uniform"),
            sph_u: u("sph uniform"),
            cell_start: s("cell_start"),
            sorted: s("sorted positions"),
            vel_u: s("velocities and u"),
            h_old: s("previous h"),
            state: s("h, rho, P, c"),
            n_nb: s("neighbour counts"),
            rev_count: s("reverse-list counts"),
            rev_start: s("reverse-list starts"),
            rev_cursor: s("reverse-list cursors"),
            rev: s("reverse lists"),
            acc_dudt: s("hydro accelerations and du/dt"),
            mu_max: s("viscous accelerations and signal speeds"),
            gas_acc_dudt: s("gas accelerations and du/dt"),
            tracer_u: u("tracer uniform"),
            tracer_pos_h: s("tracer positions and h"),
            tracer_vel_u: s("tracer velocities and u"),
            tracer_out: s("tracer results"),
            pp_grid_u: u("pair grid uniform"),
            pp_u: u("pair uniform"),
            pp_cell_start: s("pair cell_start"),
            pp_sorted: s("pair sources"),
            pp_targets: s("pair targets"),
            pp_table: s("pair tables"),
            pp_field: s("pair field"),
            pp_pairs: s("pair counts"),
            mesh_u: u("mesh uniform"),
            mesh_sources: s("mesh sources"),
            mass_hi: s("mesh mass (high words)"),
            mass_lo: s("mesh mass (low words)"),
        }
    }

    fn all(&self) -> [&DeviceArray; 32] {
        [
            &self.staging,
            &self.grid_u,
            &self.sph_u,
            &self.cell_start,
            &self.sorted,
            &self.vel_u,
            &self.h_old,
            &self.state,
            &self.n_nb,
            &self.rev_count,
            &self.rev_start,
            &self.rev_cursor,
            &self.rev,
            &self.acc_dudt,
            &self.mu_max,
            &self.gas_acc_dudt,
            &self.tracer_u,
            &self.tracer_pos_h,
            &self.tracer_vel_u,
            &self.tracer_out,
            &self.pp_grid_u,
            &self.pp_u,
            &self.pp_cell_start,
            &self.pp_sorted,
            &self.pp_targets,
            &self.pp_table,
            &self.pp_field,
            &self.pp_pairs,
            &self.mesh_u,
            &self.mesh_sources,
            &self.mass_hi,
            &self.mass_lo,
        ]
    }
}

pub struct GpuBackend {
    gpu: Gpu,
    buffers: Buffers,
    /// Particle index of each gas particle in grid order (the device's order).
    gas_sorted: Vec<u32>,
    /// Corner of the gas grid (device positions are relative to it).
    grid_origin: DVec3,
    /// The pair kernel whose tables are on the device.
    pp_kernel: Option<PpKernel>,
    /// The gas viscosity's alpha and beta of the last density pass.
    sph_alpha_beta: (f64, f64),
    /// The gas accelerations are on the device for this force pass (the tracer sub-steps
    /// and surgery of a step reuse them).
    gas_acc_uploaded: bool,
    allocations: u64,
    times: BackendTimes,
}

fn f32x3(v: DVec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn grid_uniform(grid: &CellGrid) -> GridUniform {
    let dims = grid.dims();
    GridUniform {
        cell: f32x3(grid.cell_size()),
        periodic: grid.periodic_size().is_some() as u32,
        dims: [dims[0] as i32, dims[1] as i32, dims[2] as i32],
        n: grid.members().len() as u32,
        box_size: f32x3(grid.periodic_size().unwrap_or(DVec3::ONE)),
        _pad: 0,
    }
}

fn words(bytes: &[u8]) -> &[u32] {
    bytemuck::cast_slice(bytes)
}

fn floats(bytes: &[u8]) -> &[f32] {
    bytemuck::cast_slice(bytes)
}

impl GpuBackend {
    /// Open an adapter (see `AdapterChoice`); the error is wgpu's reason, for the user.
    pub fn new(choice: AdapterChoice) -> std::result::Result<GpuBackend, String> {
        Self::with_binding_limit(choice, None)
    }

    /// As `new`, with the storage-binding limit lowered to `max_binding` bytes (to test
    /// what an adapter with less room does).
    pub fn with_binding_limit(
        choice: AdapterChoice,
        max_binding: Option<u64>,
    ) -> std::result::Result<GpuBackend, String> {
        Ok(GpuBackend {
            gpu: Gpu::open(choice, max_binding)?,
            buffers: Buffers::new(),
            gas_sorted: Vec::new(),
            grid_origin: DVec3::ZERO,
            pp_kernel: None,
            sph_alpha_beta: (0.0, 0.0),
            gas_acc_uploaded: false,
            allocations: 0,
            times: BackendTimes::default(),
        })
    }

    pub fn adapter(&self) -> &wgpu::AdapterInfo {
        &self.gpu.info
    }

    /// The density family's bind group (bindings 0..=11 of density.wgsl).
    fn density_bind_group(&self) -> wgpu::BindGroup {
        let b = &self.buffers;
        self.gpu.pipelines.density.bind(
            &self.gpu.device,
            &[
                b.grid_u.buffer(),
                b.cell_start.buffer(),
                b.sorted.buffer(),
                b.sph_u.buffer(),
                b.vel_u.buffer(),
                b.h_old.buffer(),
                b.state.buffer(),
                b.n_nb.buffer(),
                b.rev_count.buffer(),
                b.rev_start.buffer(),
                b.rev_cursor.buffer(),
                b.rev.buffer(),
            ],
        )
    }
}

impl Backend for GpuBackend {
    fn name(&self) -> String {
        format!("gpu: {}", describe(&self.gpu.info))
    }

    fn density(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()> {
        let clock = Instant::now();
        let gas: Vec<u32> = (0..p.len() as u32)
            .filter(|&i| p.kind[i as usize] == Kind::Gas)
            .collect();
        let rule = setup.rule;
        if gas.len() <= rule.n_neighbours {
            return Err(Error::Invalid(format!(
                "SPH needs more than sph.n_neighbours = {} gas particles, the run has {}",
                rule.n_neighbours,
                gas.len()
            )));
        }
        if rule.n_neighbours > MAX_NEIGHBOURS || rule.n_neighbours == 0 {
            return Err(Error::Invalid(format!(
                "the GPU backend takes sph.n_neighbours from 1 to {MAX_NEIGHBOURS}, not {}; use --backend cpu",
                rule.n_neighbours
            )));
        }
        let n = gas.len();
        let cell = cpu::cell_size(p, &gas, setup);
        let gas_pos: Vec<DVec3> = gas.iter().map(|&i| p.pos[i as usize]).collect();
        let slots: Vec<u32> = (0..n as u32).collect();
        let grid = CellGrid::build(&setup.domain, &gas_pos, &slots, cell);
        let origin = grid.origin();
        self.grid_origin = origin;
        self.gas_sorted = grid.members().iter().map(|&k| gas[k as usize]).collect();
        let sorted: Vec<[f32; 4]> = self
            .gas_sorted
            .iter()
            .map(|&i| {
                let x = f32x3(p.pos[i as usize] - origin);
                [x[0], x[1], x[2], p.mass[i as usize] as f32]
            })
            .collect();
        let vel_u: Vec<[f32; 4]> = self
            .gas_sorted
            .iter()
            .map(|&i| {
                let v = f32x3(p.vel[i as usize]);
                [v[0], v[1], v[2], p.u[i as usize] as f32]
            })
            .collect();
        let h_old: Vec<f32> = self
            .gas_sorted
            .iter()
            .map(|&i| p.h[i as usize] as f32)
            .collect();
        let max_radius = if setup.domain.periodic {
            0.5 * setup.domain.size.min_element()
        } else {
            f32::MAX as f64
        };
        let sph = SphUniform {
            n_neighbours: rule.n_neighbours as u32,
            tolerance: rule.tolerance as u32,
            h_min: rule.h_min as f32,
            gamma: setup.gamma as f32,
            alpha: setup.viscosity.alpha as f32,
            beta: setup.viscosity.beta as f32,
            nu2_factor: setup.viscosity.nu2_factor as f32,
            max_radius: max_radius as f32,
            start_radius: (2.0 * grid.cell_size().min_element()) as f32,
            _pad: [0; 3],
        };
        self.sph_alpha_beta = (setup.viscosity.alpha, setup.viscosity.beta);
        self.gas_acc_uploaded = false;
        self.times.grid += clock.elapsed().as_secs_f64();

        let clock = Instant::now();
        let (gpu, b, al) = (&self.gpu, &mut self.buffers, &mut self.allocations);
        b.grid_u.write(gpu, &[grid_uniform(&grid)], al)?;
        b.sph_u.write(gpu, &[sph], al)?;
        b.cell_start.write(gpu, grid.cell_start(), al)?;
        b.sorted.write(gpu, &sorted, al)?;
        b.vel_u.write(gpu, &vel_u, al)?;
        b.h_old.write(gpu, &h_old, al)?;
        let bytes = n as u64 * 4;
        b.state.ensure(gpu, 4 * bytes, al)?;
        b.n_nb.ensure(gpu, bytes, al)?;
        b.rev_count.ensure(gpu, bytes, al)?;
        b.rev_start.ensure(gpu, bytes + 4, al)?;
        b.rev_cursor.ensure(gpu, bytes, al)?;
        b.rev.ensure(gpu, 4, al)?;
        self.times.upload += clock.elapsed().as_secs_f64();

        let clock = Instant::now();
        self.gpu.run(
            &self.gpu.pipelines.density,
            &["density", "rev_count_pass"],
            &self.density_bind_group(),
            n,
            &[(self.buffers.rev_count.buffer(), bytes)],
        )?;
        self.times.density += clock.elapsed().as_secs_f64();

        let clock = Instant::now();
        let b = &mut self.buffers;
        let out = read_back(
            &self.gpu,
            &mut b.staging,
            &[
                (b.state.buffer(), 4 * bytes),
                (b.n_nb.buffer(), bytes),
                (b.rev_count.buffer(), bytes),
            ],
            &mut self.allocations,
        )?;
        self.times.download += clock.elapsed().as_secs_f64();

        // reverse-list offsets on the host: one prefix sum, then fill and sort on the device
        let clock = Instant::now();
        let mut rev_start = Vec::with_capacity(n + 1);
        let mut total = 0u32;
        rev_start.push(0);
        for &c in words(&out[2]) {
            total += c;
            rev_start.push(total);
        }
        let state = floats(&out[0]);
        let n_nb = words(&out[1]);
        for (s, &i) in self.gas_sorted.iter().enumerate() {
            let i = i as usize;
            p.h[i] = state[4 * s] as f64;
            p.density[i] = state[4 * s + 1] as f64;
            p.pressure[i] = state[4 * s + 2] as f64;
            p.sound_speed[i] = state[4 * s + 3] as f64;
            p.n_neighbours[i] = n_nb[s];
        }
        self.times.host += clock.elapsed().as_secs_f64();
        if setup.domain.periodic {
            let limit = 0.25 * setup.domain.size.min_element();
            if let Some(&i) = self.gas_sorted.iter().find(|&&i| p.h[i as usize] > limit) {
                let i = i as usize;
                return Err(Error::Invalid(format!(
                    "particle {} (id {}): 2h = {} exceeds half the periodic box; the box holds too few particles for sph.n_neighbours",
                    i, p.id[i], 2.0 * p.h[i]
                )));
            }
        }

        let clock = Instant::now();
        let (gpu, b, al) = (&self.gpu, &mut self.buffers, &mut self.allocations);
        b.rev_start.write(gpu, &rev_start, al)?;
        b.rev.ensure(gpu, total as u64 * 4, al)?;
        self.times.upload += clock.elapsed().as_secs_f64();
        let clock = Instant::now();
        self.gpu.run(
            &self.gpu.pipelines.density,
            &["rev_fill_pass", "rev_sort"],
            &self.density_bind_group(),
            n,
            &[(self.buffers.rev_cursor.buffer(), bytes)],
        )?;
        self.times.density += clock.elapsed().as_secs_f64();
        Ok(())
    }

    fn hydro_forces(&mut self, p: &mut Particles, _setup: &SphSetup) -> Result<()> {
        let n = self.gas_sorted.len();
        let clock = Instant::now();
        let (gpu, b, al) = (&self.gpu, &mut self.buffers, &mut self.allocations);
        b.acc_dudt.ensure(gpu, 16 * n as u64, al)?;
        b.mu_max.ensure(gpu, 16 * n as u64, al)?;
        let b = &self.buffers;
        let bind = self.gpu.pipelines.hydro.bind(
            &self.gpu.device,
            &[
                b.grid_u.buffer(),
                b.cell_start.buffer(),
                b.sorted.buffer(),
                b.sph_u.buffer(),
                b.vel_u.buffer(),
                b.state.buffer(),
                b.rev_start.buffer(),
                b.rev.buffer(),
                b.acc_dudt.buffer(),
                b.mu_max.buffer(),
            ],
        );
        self.gpu
            .run(&self.gpu.pipelines.hydro, &["hydro_forces"], &bind, n, &[])?;
        self.times.forces += clock.elapsed().as_secs_f64();

        let clock = Instant::now();
        let b = &mut self.buffers;
        let out = read_back(
            &self.gpu,
            &mut b.staging,
            &[
                (b.acc_dudt.buffer(), 16 * n as u64),
                (b.mu_max.buffer(), 16 * n as u64),
            ],
            &mut self.allocations,
        )?;
        self.times.download += clock.elapsed().as_secs_f64();
        let clock = Instant::now();
        let acc = floats(&out[0]);
        let mu = floats(&out[1]);
        p.acc_hydro.iter_mut().for_each(|a| *a = DVec3::ZERO);
        p.acc_visc.iter_mut().for_each(|a| *a = DVec3::ZERO);
        let v3 = |a: &[f32], s: usize| {
            DVec3::new(a[4 * s] as f64, a[4 * s + 1] as f64, a[4 * s + 2] as f64)
        };
        for (s, &i) in self.gas_sorted.iter().enumerate() {
            let i = i as usize;
            p.acc_hydro[i] = v3(acc, s);
            p.acc_visc[i] = v3(mu, s);
            p.dudt[i] = acc[4 * s + 3] as f64;
            p.mu_max[i] = mu[4 * s + 3] as f64;
        }
        self.times.host += clock.elapsed().as_secs_f64();
        Ok(())
    }

    fn assign_mass(
        &mut self,
        geom: &MeshGeometry,
        scheme: Assignment,
        pos: &[DVec3],
        mass: &[f64],
    ) -> Result<Vec<f64>> {
        let clock = Instant::now();
        let nodes = geom.n * geom.n * geom.n;
        let total: f64 = mass.iter().sum();
        // 2^40 fixed-point units for the whole set: ~1e-12 of it per unit, no overflow
        let scale = if total > 0.0 {
            (2f64.powi(40) / total) as f32
        } else {
            1.0
        };
        let sources: Vec<[f32; 4]> = pos
            .iter()
            .zip(mass)
            .map(|(&x, &m)| {
                let r = f32x3(x - geom.origin);
                [r[0], r[1], r[2], m as f32]
            })
            .collect();
        let uniform = MeshUniform {
            n: geom.n as u32,
            periodic: geom.periodic as u32,
            scheme: match scheme {
                Assignment::Cic => 0,
                Assignment::Tsc => 1,
            },
            n_sources: pos.len() as u32,
            inv_spacing: (1.0 / geom.spacing) as f32,
            scale,
            _pad: [0; 2],
        };
        let (gpu, b, al) = (&self.gpu, &mut self.buffers, &mut self.allocations);
        b.mesh_u.write(gpu, &[uniform], al)?;
        b.mesh_sources.write(gpu, &sources, al)?;
        let bytes = 4 * nodes as u64;
        b.mass_hi.ensure(gpu, bytes, al)?;
        b.mass_lo.ensure(gpu, bytes, al)?;
        self.times.upload += clock.elapsed().as_secs_f64();

        let clock = Instant::now();
        let b = &self.buffers;
        let bind = self.gpu.pipelines.mesh_assign.bind(
            &self.gpu.device,
            &[
                b.mesh_u.buffer(),
                b.mesh_sources.buffer(),
                b.mass_hi.buffer(),
                b.mass_lo.buffer(),
            ],
        );
        self.gpu.run(
            &self.gpu.pipelines.mesh_assign,
            &["assign"],
            &bind,
            pos.len(),
            &[(b.mass_hi.buffer(), bytes), (b.mass_lo.buffer(), bytes)],
        )?;
        self.times.assign += clock.elapsed().as_secs_f64();

        let clock = Instant::now();
        let b = &mut self.buffers;
        let out = read_back(
            &self.gpu,
            &mut b.staging,
            &[(b.mass_hi.buffer(), bytes), (b.mass_lo.buffer(), bytes)],
            &mut self.allocations,
        )?;
        self.times.download += clock.elapsed().as_secs_f64();
        let inv_scale = 1.0 / scale as f64;
        Ok(words(&out[0])
            .iter()
            .zip(words(&out[1]))
            .map(|(&hi, &lo)| (((hi as u64) << 32) | lo as u64) as f64 * inv_scale)
            .collect())
    }

    fn short_range_gravity(
        &mut self,
        kernel: PpKernel,
        grid: &CellGrid,
        mass: &[f64],
        targets: &[DVec3],
    ) -> Result<(Vec<(DVec3, f64)>, u64)> {
        let clock = Instant::now();
        let origin = grid.origin();
        let sorted: Vec<[f32; 4]> = grid
            .sorted_pos()
            .iter()
            .zip(grid.members())
            .map(|(&x, &k)| {
                let r = f32x3(x - origin);
                [r[0], r[1], r[2], mass[k as usize] as f32]
            })
            .collect();
        let tgt: Vec<[f32; 4]> = targets
            .iter()
            .map(|&x| {
                let r = f32x3(x - origin);
                [r[0], r[1], r[2], 0.0]
            })
            .collect();
        let (eps, a) = (kernel.eps, kernel.a_mesh);
        let uniform = PpUniform {
            eps2: (eps * eps) as f32,
            a2: (a * a) as f32,
            range2: (kernel.range() * kernel.range()) as f32,
            inv_dx_eps: (PP_TABLE as f64 / (eps * eps)) as f32,
            inv_dx_a: (PP_TABLE as f64 / (a * a)) as f32,
            n_targets: targets.len() as u32,
            table_len: PP_TABLE as u32,
            _pad: 0,
        };
        let (gpu, b, al) = (&self.gpu, &mut self.buffers, &mut self.allocations);
        if self.pp_kernel != Some(kernel) {
            // S2(eps) then S2(a_mesh), sampled in r^2 in f64 (PpTable's table)
            let sample = |s: f64| -> Vec<[f32; 2]> {
                let dx = s * s / PP_TABLE as f64;
                (0..=PP_TABLE)
                    .map(|k| {
                        let r = (k as f64 * dx).sqrt().max(1e-9 * s);
                        [
                            softening::force_over_r(r, s) as f32,
                            softening::potential(r, s) as f32,
                        ]
                    })
                    .collect()
            };
            let table = [sample(eps), sample(a)].concat();
            b.pp_table.write(gpu, &table, al)?;
            self.pp_kernel = Some(kernel);
        }
        b.pp_grid_u.write(gpu, &[grid_uniform(grid)], al)?;
        b.pp_u.write(gpu, &[uniform], al)?;
        b.pp_cell_start.write(gpu, grid.cell_start(), al)?;
        b.pp_sorted.write(gpu, &sorted, al)?;
        b.pp_targets.write(gpu, &tgt, al)?;
        let nt = targets.len() as u64;
        b.pp_field.ensure(gpu, 16 * nt, al)?;
        b.pp_pairs.ensure(gpu, 4 * nt, al)?;
        self.times.upload += clock.elapsed().as_secs_f64();

        let clock = Instant::now();
        let b = &self.buffers;
        let bind = self.gpu.pipelines.gravity_pp.bind(
            &self.gpu.device,
            &[
                b.pp_grid_u.buffer(),
                b.pp_cell_start.buffer(),
                b.pp_sorted.buffer(),
                b.pp_u.buffer(),
                b.pp_targets.buffer(),
                b.pp_table.buffer(),
                b.pp_field.buffer(),
                b.pp_pairs.buffer(),
            ],
        );
        self.gpu.run(
            &self.gpu.pipelines.gravity_pp,
            &["short_range"],
            &bind,
            targets.len(),
            &[],
        )?;
        self.times.pp += clock.elapsed().as_secs_f64();

        let clock = Instant::now();
        let b = &mut self.buffers;
        let out = read_back(
            &self.gpu,
            &mut b.staging,
            &[
                (b.pp_field.buffer(), 16 * nt),
                (b.pp_pairs.buffer(), 4 * nt),
            ],
            &mut self.allocations,
        )?;
        self.times.download += clock.elapsed().as_secs_f64();
        let field = floats(&out[0]);
        let pairs: u64 = words(&out[1]).iter().map(|&c| c as u64).sum();
        let res = (0..targets.len())
            .map(|t| {
                (
                    DVec3::new(
                        field[4 * t] as f64,
                        field[4 * t + 1] as f64,
                        field[4 * t + 2] as f64,
                    ),
                    field[4 * t + 3] as f64,
                )
            })
            .collect();
        Ok((res, pairs))
    }

    fn tracers(
        &mut self,
        p: &mut Particles,
        _setup: &SphSetup,
        q_ij: Option<f64>,
    ) -> Result<TracerFields> {
        let index: Vec<u32> = (0..p.len() as u32)
            .filter(|&i| p.kind[i as usize] == Kind::Tracer)
            .collect();
        if index.is_empty() {
            return Ok(TracerFields::default());
        }
        if self.gas_sorted.is_empty() {
            return Err(Error::Invalid(
                "tracers need gas: the run has tracers but no gas".into(),
            ));
        }
        let clock = Instant::now();
        let origin = self.grid_origin;
        // the gas's total acceleration is final once gravity is in; it holds until the
        // next density pass
        let gas_acc: Vec<[f32; 4]> = if self.gas_acc_uploaded {
            Vec::new()
        } else {
            self.gas_sorted
                .iter()
                .map(|&i| {
                    let a = f32x3(p.acc[i as usize]);
                    [a[0], a[1], a[2], p.dudt[i as usize] as f32]
                })
                .collect()
        };
        let pos_h: Vec<[f32; 4]> = index
            .iter()
            .map(|&t| {
                let x = f32x3(p.pos[t as usize] - origin);
                [x[0], x[1], x[2], p.h[t as usize] as f32]
            })
            .collect();
        let vel_u: Vec<[f32; 4]> = index
            .iter()
            .map(|&t| {
                let v = f32x3(p.vel[t as usize]);
                [v[0], v[1], v[2], p.u[t as usize] as f32]
            })
            .collect();
        // the SPH uniform holds the gas's alpha and beta; the tracers' are scaled by q_ij
        let q = q_ij.unwrap_or(1.0);
        let (alpha, beta) = (self.sph_alpha_beta.0 * q, self.sph_alpha_beta.1 * q);
        let uniform = TracerUniform {
            n: index.len() as u32,
            active: q_ij.is_some() as u32,
            alpha: alpha as f32,
            beta: beta as f32,
        };
        let nt = index.len() as u64;
        let (gpu, b, al) = (&self.gpu, &mut self.buffers, &mut self.allocations);
        if !self.gas_acc_uploaded {
            b.gas_acc_dudt.write(gpu, &gas_acc, al)?;
            self.gas_acc_uploaded = true;
        }
        b.tracer_u.write(gpu, &[uniform], al)?;
        b.tracer_pos_h.write(gpu, &pos_h, al)?;
        b.tracer_vel_u.write(gpu, &vel_u, al)?;
        b.tracer_out.ensure(gpu, 96 * nt, al)?;
        self.times.upload += clock.elapsed().as_secs_f64();

        let clock = Instant::now();
        let b = &self.buffers;
        let bind = self.gpu.pipelines.tracers.bind(
            &self.gpu.device,
            &[
                b.grid_u.buffer(),
                b.cell_start.buffer(),
                b.sorted.buffer(),
                b.sph_u.buffer(),
                b.vel_u.buffer(),
                b.state.buffer(),
                b.gas_acc_dudt.buffer(),
                b.tracer_u.buffer(),
                b.tracer_pos_h.buffer(),
                b.tracer_vel_u.buffer(),
                b.tracer_out.buffer(),
            ],
        );
        self.gpu.run(
            &self.gpu.pipelines.tracers,
            &["tracer_pass"],
            &bind,
            index.len(),
            &[],
        )?;
        self.times.tracers += clock.elapsed().as_secs_f64();

        let clock = Instant::now();
        let b = &mut self.buffers;
        let out = read_back(
            &self.gpu,
            &mut b.staging,
            &[(b.tracer_out.buffer(), 96 * nt)],
            &mut self.allocations,
        )?;
        self.times.download += clock.elapsed().as_secs_f64();
        let v = floats(&out[0]);
        let row = |t: usize, r: usize| {
            let o = 4 * (6 * t + r);
            [
                v[o] as f64,
                v[o + 1] as f64,
                v[o + 2] as f64,
                v[o + 3] as f64,
            ]
        };
        let mut fields = TracerFields {
            index: index.clone(),
            ..Default::default()
        };
        for (k, &t) in index.iter().enumerate() {
            let [h, density, pressure, sound_speed] = row(k, 0);
            let [ax, ay, az, dudt_hydro] = row(k, 1);
            let [vx, vy, vz, u] = row(k, 2);
            let [sx, sy, sz, dudt] = row(k, 3);
            let [count, mu_max, norm, _] = row(k, 4);
            let [visc_x, visc_y, visc_z, _] = row(k, 5);
            let sample = TracerSample {
                h,
                density,
                pressure,
                sound_speed,
                n_neighbours: count as u32,
                vel: DVec3::new(vx, vy, vz),
                acc: DVec3::new(sx, sy, sz),
                u,
                dudt,
                norm,
                acc_hydro: DVec3::new(ax, ay, az),
                acc_visc: DVec3::new(visc_x, visc_y, visc_z),
                dudt_hydro,
                mu_max,
            };
            sample.store(p, t as usize, q_ij.is_some());
            fields.vel.push(sample.vel);
            fields.acc.push(sample.acc);
            fields.u.push(sample.u);
            fields.dudt.push(sample.dudt);
            fields.norm.push(sample.norm);
        }
        Ok(fields)
    }

    fn times(&self) -> BackendTimes {
        self.times
    }

    fn reset_times(&mut self) {
        self.times = BackendTimes::default();
    }

    fn device_bytes(&self) -> u64 {
        self.buffers.all().iter().map(|b| b.capacity()).sum()
    }

    fn allocations(&self) -> u64 {
        self.allocations
    }
}
