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
//! run that records them. Where the run reads the gas's accelerations only summed, the
//! hydro acceleration stays on the device and the gravity's pair pass adds it at the gas
//! (`held_acc.rs`), so each particle's acceleration comes back once. A pass reads what
//! an earlier pass of the step left on the device where it can (the mesh assignment
//! reads the gas the density pass left where its sources are that gas, the mesh
//! interpolation and the pair sums read the assignment's sources, the pair targets that
//! are sources are read from them).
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
//! The SPH is sent with no wait of its own (`Device::send`, flight.rs): its results
//! land in the assignment's wait, so a step waits twice.

mod active;
mod batch;
mod bindings;
pub mod context;
mod flight;
mod held_acc;
mod hydro;
pub mod layout;
mod member;
mod mesh;
mod pairs;
mod pipelines;
mod resident;
pub mod service;
mod sph;
mod sph_results;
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
    /// A pass sent without a wait of its own, until its results are taken
    /// (`flight.rs`), and the read-back buffer the next such pass takes.
    flight: Option<flight::InFlight>,
    flight_reads: ReadBack,
    /// The gas pass in flight, as its results will be read; and the results read,
    /// by (member, pass), until each member takes its own.
    gas_plan: Option<sph_results::GasPlan>,
    gas_ready: Vec<((batch::MemberId, u64), batch::ReplyBody)>,
    /// The members whose gas the last density pass put on the device.
    cohort: batch::Cohort,
    /// The members whose sources the last mesh assignment left on the device.
    mesh_cohort: batch::MeshCohort,
    /// The masses and h of the gas the last density pass left there.
    held: resident::HeldGas,
    /// The pair kernel's table is on the device.
    pp_table: bool,
    /// The hydro accelerations the force rows hold and no pass has sent back or added
    /// (`held_acc.rs`).
    hydro_held: Option<held_acc::HeldHydro>,
    /// The device's share of the phases since the request began.
    times: BackendTimes,
}

/// One of the buffers, as a `Binding` names it.
type Array = fn(&Buffers) -> &DeviceArray;

/// A range of a device buffer: the buffer, its first byte and the bytes.
type Range = (Array, u64, u64);

/// One pass on the device, once its inputs are uploaded: one submission, and one wait
/// (`Device::pass`) or none (`Device::send`).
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
    timed: Timed,
}

/// Where a segment's time is kept.
#[derive(Clone, Copy)]
struct Timed {
    /// The backend phase its kernels are timed in.
    phase: fn(&mut BackendTimes) -> &mut f64,
    /// The kind of pass its timestamps count in.
    kind: fn(&mut PassSeconds) -> &mut f64,
}

/// A pass submitted: its timed segments, whether their timestamps are its last range
/// read, and since when its kernels were recorded.
struct Sent {
    timed: Vec<Timed>,
    stamped: bool,
    clock: Instant,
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
            flight: None,
            flight_reads: ReadBack::new(),
            gas_plan: None,
            gas_ready: Vec::new(),
            cohort: batch::Cohort::default(),
            mesh_cohort: batch::MeshCohort::default(),
            held: resident::HeldGas::default(),
            pp_table: false,
            hydro_held: None,
            times: BackendTimes::default(),
        })
    }

    pub fn adapter(&self) -> &wgpu::AdapterInfo {
        &self.gpu.info
    }

    /// Device memory held (bytes).
    pub fn bytes(&self) -> u64 {
        let flight = self.flight.as_ref().map_or(0, |f| f.capacity());
        self.buffers.capacity()
            + self.reads.array.capacity()
            + self.flight_reads.array.capacity()
            + flight
            + self.uploads.capacity()
    }

    /// What the device has done so far.
    pub fn counters(&self) -> DeviceCounters {
        self.gpu.counters()
    }

    /// One pass, in one submission with one wait: `upload` stages its inputs (growing
    /// buffers as needed), its segments' kernels run in turn (see `Gpu::record`) and the
    /// `reads` (and the segments' timestamps) are copied back, in order. Times the
    /// upload, the kernels with the copies back and the wait (`share_wall`, with a pass
    /// in flight that landed in the same wait) and the read-back out of the staging
    /// buffer.
    fn pass(
        &mut self,
        pass: Pass,
        upload: impl FnOnce(&mut Upload, &mut Buffers) -> Result<()>,
    ) -> Result<Vec<Vec<u8>>> {
        let mut reads = std::mem::take(&mut self.reads);
        let out = self.submit(pass, upload, &mut reads).and_then(|sent| {
            reads.wait(&self.gpu)?;
            let wall = sent.clock.elapsed().as_secs_f64();
            let mine = Landed::read(&mut reads, sent.stamped, &mut self.times)?;
            let landed = match &mut self.flight {
                Some(f) => f.try_land()?,
                None => false,
            };
            let share = WallShare::of(&sent, &mine, &mut self.times);
            match self.flight.as_mut().filter(|_| landed) {
                Some(f) => share_wall(&self.gpu, wall, &mut [share, f.share()]),
                None => share_wall(&self.gpu, wall, &mut [share]),
            }
            Ok(mine.out)
        });
        self.reads = reads;
        out
    }

    /// Record and submit one pass (as `pass` describes) with its copies back into
    /// `reads`; the mapping of `reads` is the caller's.
    fn submit(
        &mut self,
        pass: Pass,
        upload: impl FnOnce(&mut Upload, &mut Buffers) -> Result<()>,
        reads: &mut ReadBack,
    ) -> Result<Sent> {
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
        reads.record(&self.gpu, &mut encoder, &sources)?;
        self.gpu.submit(encoder);
        self.uploads.request_map();
        let timed = timed.iter().map(|s| s.timed).collect();
        Ok(Sent {
            timed,
            stamped,
            clock,
        })
    }
}

/// A pass's ranges read back, its timestamps apart.
struct Landed {
    out: Vec<Vec<u8>>,
    stamps: Option<Vec<u8>>,
}

impl Landed {
    /// The ranges out of the mapped `reads`, the last the timestamps where `stamped`;
    /// timed as the download, in `times`.
    fn read(reads: &mut ReadBack, stamped: bool, times: &mut BackendTimes) -> Result<Landed> {
        let clock = Instant::now();
        let mut out = reads.take()?;
        times.download += clock.elapsed().as_secs_f64();
        let stamps = stamped.then(|| out.pop().expect("the timestamps were read"));
        Ok(Landed { out, stamps })
    }
}

/// One pass's part in a wait: its timed segments, their timestamps and the times its
/// share counts in.
struct WallShare<'a> {
    timed: &'a [Timed],
    stamps: Option<&'a [u8]>,
    times: &'a mut BackendTimes,
}

impl<'a> WallShare<'a> {
    fn of(sent: &'a Sent, landed: &'a Landed, times: &'a mut BackendTimes) -> WallShare<'a> {
        WallShare {
            timed: &sent.timed,
            stamps: landed.stamps.as_deref(),
            times,
        }
    }
}

/// A wait's `wall` time (with the kernels and copies it waited for) shared between the
/// timed segments of the passes it waited for: in proportion to their device seconds
/// where every pass has timestamps (16 B a segment), else all to the first segment; the
/// device seconds into their pass kinds.
fn share_wall(gpu: &Gpu, wall: f64, passes: &mut [WallShare]) {
    if passes
        .iter()
        .any(|p| p.stamps.is_none() && !p.timed.is_empty())
    {
        if let Some(p) = passes.iter_mut().find(|p| !p.timed.is_empty()) {
            *(p.timed[0].phase)(p.times) += wall;
        }
        return;
    }
    let seconds: Vec<Vec<f64>> = passes
        .iter()
        .map(|p| {
            let ticks = p.stamps.unwrap_or(&[]).chunks_exact(16);
            p.timed
                .iter()
                .zip(ticks)
                .map(|(s, ticks)| gpu.add_kernel_seconds(ticks, s.kind))
                .collect()
        })
        .collect();
    let total: f64 = seconds.iter().flatten().sum();
    let count = seconds.iter().map(Vec::len).sum::<usize>().max(1);
    for (p, seconds) in passes.iter_mut().zip(&seconds) {
        for (segment, s) in p.timed.iter().zip(seconds) {
            let share = if total > 0.0 {
                s / total
            } else {
                1.0 / count as f64
            };
            *(segment.phase)(p.times) += wall * share;
        }
    }
}
