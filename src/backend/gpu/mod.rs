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
//!
//! Each pass (`sph.rs`, `active.rs`, `gravity.rs`, `tracers.rs`) goes through `GpuBackend::pass`:
//! upload, dispatch inside a debug group named after the step's pass, read back.

mod active;
mod bindings;
pub mod context;
mod gravity;
pub mod layout;
mod pipelines;
mod sph;
mod tracers;

use super::{Backend, BackendTimes, SphSetup, TracerFields};
use crate::gravity::pp::PpKernel;
use crate::particles::{Kind, Particles};
use crate::Result;
use bindings::Buffers;
pub use context::{describe, AdapterChoice};
use context::{read_back, DeviceArray, Gpu, Upload};
use glam::DVec3;
pub use pipelines::{shader_sources, SCAN_CHUNK, WORKGROUP};
use pipelines::{Family, Pipelines};
use std::time::Instant;

/// Most neighbours the device's h rule can rank (MAX_KEPT - 1, injected into
/// smoothing_length.wgsl).
pub const MAX_NEIGHBOURS: usize = 63;

pub struct GpuBackend {
    gpu: Gpu,
    buffers: Buffers,
    /// Where read-backs land.
    staging: DeviceArray,
    /// Where uploads are staged.
    belt: wgpu::util::StagingBelt,
    /// Particle index of each gas particle in grid order (the device's order).
    gas_sorted: Vec<u32>,
    /// Corner of the gas grid (device positions are relative to it).
    grid_origin: DVec3,
    /// The pair kernel whose tables are on the device.
    pp_kernel: Option<PpKernel>,
    /// The gas accelerations are on the device for this force pass (the tracer sub-steps
    /// and surgery of a step reuse them).
    gas_acc_uploaded: bool,
    /// The active set of the last `density_of` (None after a whole-gas density pass).
    active: Option<active::ActiveSet>,
    allocations: u64,
    times: BackendTimes,
}

/// Bytes per staging-belt buffer (larger uploads get a buffer of their own, reused).
const UPLOAD_CHUNK: u64 = 1 << 20;

/// One of the buffers, as a `Binding` names it.
type Array = fn(&Buffers) -> &DeviceArray;

/// A range of a device buffer: the buffer, its first byte and the bytes.
type Range = (Array, u64, u64);

/// One pass on the device, once its inputs are uploaded.
struct Pass<'a> {
    family: fn(&Pipelines) -> &Family,
    /// The debug group of the uploads, where it is not the family's pass.
    upload_group: Option<&'static str>,
    /// Buffers zeroed first: (buffer, bytes).
    clears: &'a [(Array, u64)],
    /// Entry points dispatched in turn, with their thread counts.
    steps: &'a [(&'static str, usize)],
    /// What comes back to the host.
    reads: &'a [Range],
    /// The backend phase the kernels are timed in.
    phase: fn(&mut BackendTimes) -> &mut f64,
}

/// Rows of `T` from bytes read back.
fn rows<T: bytemuck::Pod>(bytes: &[u8]) -> Vec<T> {
    bytes
        .chunks_exact(std::mem::size_of::<T>())
        .map(bytemuck::pod_read_unaligned)
        .collect()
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
        let gpu = Gpu::open(choice, max_binding)?;
        Ok(GpuBackend {
            belt: wgpu::util::StagingBelt::new(gpu.device.clone(), UPLOAD_CHUNK),
            gpu,
            buffers: Buffers::new(),
            staging: DeviceArray::staging("staging"),
            gas_sorted: Vec::new(),
            grid_origin: DVec3::ZERO,
            pp_kernel: None,
            gas_acc_uploaded: false,
            active: None,
            allocations: 0,
            times: BackendTimes::default(),
        })
    }

    pub fn adapter(&self) -> &wgpu::AdapterInfo {
        &self.gpu.info
    }

    /// One pass: `upload` writes its inputs (growing buffers as needed), then its kernels
    /// run (see `Gpu::run`) and the `reads` come back, in order. Times the upload, the
    /// kernels (in the pass's phase) and the read-back.
    fn pass(
        &mut self,
        pass: Pass,
        upload: impl FnOnce(&mut Upload, &mut Buffers, &mut u64) -> Result<()>,
    ) -> Result<Vec<Vec<u8>>> {
        let clock = Instant::now();
        let family = (pass.family)(&self.gpu.pipelines);
        let mut encoder = self
            .gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        encoder.push_debug_group(pass.upload_group.unwrap_or(family.label));
        let mut up = Upload {
            gpu: &self.gpu,
            encoder: &mut encoder,
            belt: &mut self.belt,
        };
        upload(&mut up, &mut self.buffers, &mut self.allocations)?;
        encoder.pop_debug_group();
        self.belt.finish();
        self.times.upload += clock.elapsed().as_secs_f64();

        let clock = Instant::now();
        let b = &self.buffers;
        let clears: Vec<(&wgpu::Buffer, u64)> = pass
            .clears
            .iter()
            .map(|&(array, bytes)| (array(b).buffer(), bytes))
            .collect();
        let ran = self.gpu.run(encoder, family, b, &clears, pass.steps);
        self.belt.recall();
        ran?;
        *(pass.phase)(&mut self.times) += clock.elapsed().as_secs_f64();
        if pass.reads.is_empty() {
            return Ok(Vec::new());
        }

        let clock = Instant::now();
        let sources: Vec<(&wgpu::Buffer, u64, u64)> = pass
            .reads
            .iter()
            .map(|&(array, first, bytes)| (array(b).buffer(), first, bytes))
            .collect();
        let out = read_back(
            &self.gpu,
            &mut self.staging,
            &sources,
            &mut self.allocations,
        )?;
        self.times.download += clock.elapsed().as_secs_f64();
        Ok(out)
    }
}

impl Backend for GpuBackend {
    fn name(&self) -> String {
        format!("gpu: {}", describe(&self.gpu.info))
    }

    fn density(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()> {
        self.density_pass(p, setup)
    }

    fn hydro_forces(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()> {
        self.hydro_pass(p, setup)
    }

    fn tracers(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        q_ij: Option<f64>,
    ) -> Result<TracerFields> {
        let index: Vec<u32> = (0..p.len() as u32)
            .filter(|&i| p.kind[i as usize] == Kind::Tracer)
            .collect();
        self.tracer_pass(p, setup, q_ij, index)
    }

    fn density_of(&mut self, p: &mut Particles, setup: &SphSetup, active: &[u32]) -> Result<()> {
        self.density_of_pass(p, setup, active)
    }

    fn hydro_forces_of(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        active: &[u32],
    ) -> Result<()> {
        self.hydro_forces_of_pass(p, setup, active)
    }

    fn tracers_of(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        q_ij: Option<f64>,
        active: &[u32],
    ) -> Result<TracerFields> {
        self.tracer_pass(p, setup, q_ij, active.to_vec())
    }

    fn times(&self) -> BackendTimes {
        self.times
    }

    fn reset_times(&mut self) {
        self.times = BackendTimes::default();
    }

    fn device_bytes(&self) -> u64 {
        self.buffers.capacity() + self.staging.capacity()
    }

    fn allocations(&self) -> u64 {
        self.allocations
    }
}
