//! The GPU backend: the backend contract as WGSL compute kernels (`shaders/`) run through
//! wgpu, on any adapter wgpu finds (a workstation or cluster GPU, or lavapipe).
//!
//! Per step the host chooses the frame of the gas's neighbour grid and uploads the gas's
//! positions, velocities and u in the order of its particles (its rows); the masses and
//! the h the last density pass found stay on the device where they are unchanged
//! (`resident.rs`). The device sorts the gas into its grid, as the pair pass does its
//! sources (a counting sort kept in the order of the rows within each cell,
//! cell_sort.wgsl, so it does not depend on the order threads run in), and sends the
//! results back by row.
//! The kernels return what the host integrates (h and rho, from which the host forms P
//! and c; the accelerations, du/dt and the signal speed; a level's gravity, its mesh and
//! pair parts summed in one pass), and the neighbour counts and viscous parts only for a
//! run that records them. A pass reads what an earlier pass of the step left on the
//! device where it can (the mesh assignment reads the gas the density pass left where
//! its sources are that gas, the mesh interpolation and the pair sums read the
//! assignment's sources, the pair targets that are sources are read from them).
//! Device buffers are kept and grown, never reallocated per step. Arithmetic is f32
//! with positions relative to the grid corner; every sum runs in a fixed order per
//! thread and the mesh and pair counts accumulate in 64-bit integers, so a run is
//! bit-identical on the same adapter.
//!
//! A backend is a member (`member.rs`: the host's half of each pass, which builds the
//! request and stores the reply) joined by a `Link` to a `Device` (the device's half,
//! `batch.rs`). A solo run's link is its own device; an ensemble's members share one
//! device through `service.rs`, which runs each pass once over every member waiting at
//! it. Each pass (`sph.rs`, `hydro.rs`, `active.rs`, `mesh.rs`, `pairs.rs`, `tracers.rs`)
//! goes through `Device::pass`: upload, dispatch inside a debug group named after the
//! step's pass (one run of kernels a family, timed apart), read back. A whole-gas step
//! makes three: the SPH (density and hydro force together), the mesh assignment (its
//! mass read back for the host's FFT) and the gravity (mesh and pair field together).

mod active;
mod batch;
mod bindings;
pub mod context;
mod hydro;
pub mod layout;
mod member;
mod mesh;
mod pairs;
mod pipelines;
mod resident;
pub mod service;
mod sph;
mod staging;
mod tracers;

use super::{BackendTimes, DeviceCounters, PassSeconds};
use crate::Result;
use bindings::Buffers;
pub use context::{describe, AdapterChoice};
use context::{DeviceArray, Gpu, ReadBack, Upload, UploadStaging};
pub use member::{GpuMember, Link};
pub use pipelines::{shader_sources, SCAN_CHUNK, WORKGROUP};
use pipelines::{Family, Pipelines};
use std::time::Instant;

/// Most neighbours the device's h rule can rank (MAX_KEPT - 1, injected into
/// smoothing_length.wgsl).
pub const MAX_NEIGHBOURS: usize = 63;

/// A solo run's backend: a member whose link is a device of its own.
pub type GpuBackend = GpuMember<Device>;

/// The device: the adapter, its buffers and what the last density pass left there.
pub struct Device {
    gpu: Gpu,
    buffers: Buffers,
    /// Where read-backs land.
    reads: ReadBack,
    /// Where uploads are staged.
    uploads: UploadStaging,
    /// The members whose gas the last density pass put on the device.
    cohort: batch::Cohort,
    /// The members whose sources the last mesh assignment left on the device.
    mesh_cohort: batch::MeshCohort,
    /// The masses and h of the gas the last density pass left there.
    held: resident::HeldGas,
    /// The pair kernel's table is on the device.
    pp_table: bool,
    /// The device's share of the phases since the request began.
    times: BackendTimes,
}

/// One of the buffers, as a `Binding` names it.
type Array = fn(&Buffers) -> &DeviceArray;

/// A range of a device buffer: the buffer, its first byte and the bytes.
type Range = (Array, u64, u64);

/// One pass on the device, once its inputs are uploaded: one submission and one wait.
struct Pass<'a> {
    /// The debug group of the uploads, where it is not the first segment's pass.
    upload_group: Option<&'static str>,
    /// Buffers zeroed first: (buffer, bytes).
    clears: &'a [(Array, u64)],
    /// The kernels, one family's run after another's.
    segments: &'a [Segment<'a>],
    /// What comes back to the host.
    reads: &'a [Range],
}

/// A run of one family's kernels within a pass.
struct Segment<'a> {
    family: fn(&Pipelines) -> &Family,
    /// Entry points dispatched in turn, with their thread counts.
    steps: &'a [(&'static str, usize)],
    /// The backend phase the kernels are timed in.
    phase: fn(&mut BackendTimes) -> &mut f64,
    /// The kind of pass its timestamps count in.
    kind: fn(&mut PassSeconds) -> &mut f64,
}

/// Rows of `T` from bytes read back.
fn rows<T: bytemuck::Pod>(bytes: &[u8]) -> Vec<T> {
    bytes
        .chunks_exact(std::mem::size_of::<T>())
        .map(bytemuck::pod_read_unaligned)
        .collect()
}

impl GpuMember<Device> {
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
        Ok(GpuMember::joined(Device::open(choice, max_binding)?))
    }

    pub fn adapter(&self) -> &wgpu::AdapterInfo {
        self.link().adapter()
    }
}

impl Device {
    /// Open an adapter (see `AdapterChoice`, `GpuBackend::with_binding_limit`).
    pub fn open(
        choice: AdapterChoice,
        max_binding: Option<u64>,
    ) -> std::result::Result<Device, String> {
        let gpu = Gpu::open(choice, max_binding)?;
        Ok(Device {
            gpu,
            buffers: Buffers::new(),
            reads: ReadBack::new(),
            uploads: UploadStaging::new(),
            cohort: batch::Cohort::default(),
            mesh_cohort: batch::MeshCohort::default(),
            held: resident::HeldGas::default(),
            pp_table: false,
            times: BackendTimes::default(),
        })
    }

    pub fn adapter(&self) -> &wgpu::AdapterInfo {
        &self.gpu.info
    }

    /// Device memory held (bytes).
    pub fn bytes(&self) -> u64 {
        self.buffers.capacity() + self.reads.array.capacity() + self.uploads.capacity()
    }

    /// What the device has done so far.
    pub fn counters(&self) -> DeviceCounters {
        self.gpu.counters()
    }

    /// One pass, in one submission with one wait: `upload` stages its inputs (growing
    /// buffers as needed), its segments' kernels run in turn (see `Gpu::record`) and the
    /// `reads` (and the segments' timestamps) are copied back, in order. Times the
    /// upload, the kernels with the copies back (`time_segments`) and the read-back out
    /// of the staging buffer.
    fn pass(
        &mut self,
        pass: Pass,
        upload: impl FnOnce(&mut Upload, &mut Buffers) -> Result<()>,
    ) -> Result<Vec<Vec<u8>>> {
        let clock = Instant::now();
        let first = (pass.segments[0].family)(&self.gpu.pipelines);
        let mut encoder = self
            .gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        encoder.push_debug_group(pass.upload_group.unwrap_or(first.label));
        self.uploads.clear();
        let mut up = Upload {
            gpu: &self.gpu,
            staging: &mut self.uploads,
        };
        upload(&mut up, &mut self.buffers)?;
        self.uploads.record(&self.gpu, &mut encoder)?;
        encoder.pop_debug_group();
        self.times.upload += clock.elapsed().as_secs_f64();

        let clock = Instant::now();
        let b = &self.buffers;
        let mut clears: Vec<(&wgpu::Buffer, u64)> = pass
            .clears
            .iter()
            .map(|&(array, bytes)| (array(b).buffer(), bytes))
            .collect();
        // the segments with kernels to run, each timed in its own slot
        let timed: Vec<&Segment> = pass
            .segments
            .iter()
            .filter(|s| s.steps.iter().any(|step| step.1 > 0))
            .collect();
        if timed.is_empty() {
            self.gpu.record(&mut encoder, first, b, &clears, &[], 0);
        }
        for (slot, segment) in timed.iter().enumerate() {
            let family = (segment.family)(&self.gpu.pipelines);
            let zero = std::mem::take(&mut clears);
            self.gpu
                .record(&mut encoder, family, b, &zero, segment.steps, slot as u32);
        }
        let mut sources: Vec<(&DeviceArray, u64, u64)> = pass
            .reads
            .iter()
            .map(|&(array, first, bytes)| (array(b), first, bytes))
            .collect();
        let stamped = self.gpu.timestamps().is_some() && !timed.is_empty();
        if let Some(t) = self.gpu.timestamps().filter(|_| stamped) {
            self.gpu
                .resolve_timestamps(&mut encoder, timed.len() as u32);
            sources.push((&t.resolve, 0, 16 * timed.len() as u64));
        }
        self.reads.record(&self.gpu, &mut encoder, &sources)?;
        self.gpu.submit(encoder);
        self.uploads.request_map();
        self.reads.wait(&self.gpu)?;
        let wall = clock.elapsed().as_secs_f64();
        let clock = Instant::now();
        let mut out = self.reads.take()?;
        self.times.download += clock.elapsed().as_secs_f64();
        let stamps = stamped.then(|| out.pop().expect("the timestamps were read"));
        self.time_segments(&timed, stamps.as_deref(), wall);
        Ok(out)
    }

    /// A pass's wall time (`wall`: its kernels, copies back and wait) into its segments'
    /// phases, shared in proportion to their device seconds where there are timestamps
    /// (`stamps`, 16 B a segment), else all to the first; their device seconds into
    /// their pass kinds.
    fn time_segments(&mut self, timed: &[&Segment], stamps: Option<&[u8]>, wall: f64) {
        let Some(first) = timed.first() else {
            return;
        };
        let Some(stamps) = stamps else {
            *(first.phase)(&mut self.times) += wall;
            return;
        };
        let seconds: Vec<f64> = timed
            .iter()
            .zip(stamps.chunks_exact(16))
            .map(|(s, ticks)| self.gpu.add_kernel_seconds(ticks, s.kind))
            .collect();
        let total: f64 = seconds.iter().sum();
        for (segment, s) in timed.iter().zip(&seconds) {
            let share = if total > 0.0 {
                s / total
            } else {
                1.0 / timed.len() as f64
            };
            *(segment.phase)(&mut self.times) += wall * share;
        }
    }
}
