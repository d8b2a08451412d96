//! The device side of the GPU backend: choosing an adapter, grow-only device buffers,
//! the staging of uploads and read-backs, and recording a pass (uploads, kernels,
//! copies back) into one submission.
//!
//! Buffers grow (never shrink, with headroom) to the largest size a run has needed and
//! are reused every step. `Gpu` is the one place that creates buffers and bind groups,
//! records uploads, copies back and dispatches, submits and waits; it counts each
//! (`DeviceCounters`), so a bench or a test can show what a step moves and that a
//! steady step creates nothing. The staging of a pass's uploads and read-backs is in
//! [`super::staging`].

use crate::backend::{DeviceCounters, PassSeconds};
use crate::{Error, Result};
use std::cell::Cell;

use super::bindings;
use super::pipelines::{Family, Pipelines, WORKGROUP};
pub use super::staging::{ReadBack, Upload, UploadStaging};

/// Which adapters a caller accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AdapterChoice {
    /// Any adapter, software ones (lavapipe, llvmpipe) included.
    Any,
    /// Hardware GPUs only.
    Hardware,
}

/// Preference order: discrete, integrated, virtual, other, software; Vulkan/Metal/DX12
/// before GL.
fn rank(info: &wgpu::AdapterInfo) -> (u32, u32) {
    let kind = match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    };
    let api = match info.backend {
        wgpu::Backend::Vulkan | wgpu::Backend::Metal => 0,
        wgpu::Backend::Dx12 => 1,
        _ => 2,
    };
    (kind, api)
}

/// "NAME (BACKEND, TYPE)" of an adapter, for logs.
pub fn describe(info: &wgpu::AdapterInfo) -> String {
    format!(
        "{} ({:?}, {:?}{})",
        info.name,
        info.backend,
        info.device_type,
        if info.driver_info.is_empty() {
            String::new()
        } else {
            format!(", {}", info.driver_info)
        }
    )
}

/// Keep Mesa's device-selection layer from probing a Wayland session that cannot exist.
///
/// VK_LAYER_MESA_device_select, a Vulkan layer Mesa installs as implicit (every instance
/// loads it), orders the devices by the display server's default GPU. It asks Wayland when
/// the instance enables VK_KHR_wayland_surface, which wgpu enables wherever the loader
/// offers it; with XDG_RUNTIME_DIR unset or not an absolute path libwayland cannot connect
/// and prints "error: XDG_RUNTIME_DIR is invalid or not set in the environment." on each
/// enumeration of the devices, which reads as a failure of a headless compute run.
/// galmix ranks the adapters itself ([`rank`]), so there the layer is switched off by its
/// manifest's own switch, NODEVICE_SELECT=1, unless the user has set that switch or asked
/// the layer for a device (MESA_VK_DEVICE_SELECT).
fn quiet_device_select() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let set = |k: &str| std::env::var_os(k).is_some_and(|v| !v.is_empty());
        let runtime_dir = std::env::var_os("XDG_RUNTIME_DIR")
            .is_some_and(|d| std::path::Path::new(&d).is_absolute());
        if cfg!(target_os = "linux")
            && !runtime_dir
            && !set("NODEVICE_SELECT")
            && !set("MESA_VK_DEVICE_SELECT")
        {
            // before the first Vulkan instance, which is when the loader reads it; no other
            // thread reads the environment while the adapter is opened
            std::env::set_var("NODEVICE_SELECT", "1");
        }
    });
}

/// Why no adapter is usable: only GL ones (named), or wgpu's reason for every backend.
fn no_adapter() -> String {
    let inst = wgpu::Instance::new(wgpu::InstanceDescriptor {
        backends: wgpu::Backends::SECONDARY,
        ..wgpu::InstanceDescriptor::new_without_display_handle()
    });
    let gl = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::SECONDARY));
    if let Some(a) = gl.first() {
        return format!(
            "no Vulkan, Metal or DX12 adapter, only the OpenGL adapter {}: galmix's compute \
             kernels give wrong results through wgpu's GL backend; use --backend cpu",
            describe(&a.get_info())
        );
    }
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle());
    let options = wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        force_fallback_adapter: false,
        compatible_surface: None,
        apply_limit_buckets: false,
    };
    match pollster::block_on(instance.request_adapter(&options)) {
        Err(e) => format!("no GPU adapter: {e}"),
        Ok(a) => format!(
            "no hardware GPU adapter, only the software adapter {}",
            describe(&a.get_info())
        ),
    }
}

pub struct Gpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    pub pipelines: Pipelines,
    counts: Cell<DeviceCounters>,
    /// Where the adapter has `TIMESTAMP_QUERY`: the pair of queries around a pass's
    /// kernels and the buffer they resolve into.
    timestamps: Option<Timestamps>,
}

/// Most segments (runs of one family's kernels) a pass times apart.
pub const SEGMENTS: u32 = 2;

/// The timestamp queries of one pass: two a segment, written at the start of its first
/// kernel and the end of its last, resolved into `resolve` and read back with the pass's
/// results.
pub struct Timestamps {
    set: wgpu::QuerySet,
    pub resolve: DeviceArray,
    /// Nanoseconds per tick.
    period: f64,
}

impl Gpu {
    /// Open the preferred adapter; the error names why none was usable, with wgpu's
    /// reason for every backend when there is none at all.
    /// `max_binding` lowers the adapter's storage-binding limit (bytes), as a smaller
    /// adapter would have it.
    pub fn open(
        choice: AdapterChoice,
        max_binding: Option<u64>,
    ) -> std::result::Result<Gpu, String> {
        // Vulkan, Metal or DX12 only: through wgpu's GL backend the kernels' results are wrong
        // (GL is asked only to name it when nothing else is found, in `no_adapter`)
        quiet_device_select();
        let inst = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: wgpu::Backends::PRIMARY,
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let mut adapters = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::PRIMARY));
        adapters.retain(|a| {
            let info = a.get_info();
            info.device_type != wgpu::DeviceType::Cpu || choice == AdapterChoice::Any
        });
        adapters.sort_by_key(|a| rank(&a.get_info()));
        let Some(adapter) = adapters.into_iter().next() else {
            return Err(no_adapter());
        };
        let info = adapter.get_info();
        let mut limits = adapter.limits();
        if let Some(b) = max_binding {
            limits.max_storage_buffer_binding_size = limits.max_storage_buffer_binding_size.min(b);
        }
        let needed = bindings::most_storage_bindings();
        if limits.max_storage_buffers_per_shader_stage < needed {
            return Err(format!(
                "adapter {} allows {} storage buffers per shader stage, the SPH kernels need {needed}",
                describe(&info),
                limits.max_storage_buffers_per_shader_stage
            ));
        }
        let features = adapter.features() & wgpu::Features::TIMESTAMP_QUERY;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("galmix"),
            required_features: features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| format!("adapter {}: {e}", describe(&info)))?;
        let pipelines = Pipelines::new(&device);
        let mut gpu = Gpu {
            device,
            queue,
            info,
            limits,
            pipelines,
            counts: Cell::new(DeviceCounters::default()),
            timestamps: None,
        };
        if features.contains(wgpu::Features::TIMESTAMP_QUERY) {
            gpu.timestamps = Some(gpu.open_timestamps().map_err(|e| e.to_string())?);
        }
        Ok(gpu)
    }

    fn open_timestamps(&self) -> Result<Timestamps> {
        let set = self.device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("pass timestamps"),
            ty: wgpu::QueryType::Timestamp,
            count: 2 * SEGMENTS,
        });
        let mut resolve = DeviceArray::new(
            "pass timestamps",
            wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
        );
        resolve.ensure(self, 16 * SEGMENTS as u64)?;
        let mut counts = self.counts.get();
        counts.kernel_seconds = Some(PassSeconds::default());
        self.counts.set(counts);
        Ok(Timestamps {
            set,
            resolve,
            period: self.queue.get_timestamp_period() as f64,
        })
    }

    /// What the device has done so far.
    pub fn counters(&self) -> DeviceCounters {
        self.counts.get()
    }

    pub(super) fn count(&self, f: impl FnOnce(&mut DeviceCounters)) {
        let mut c = self.counts.get();
        f(&mut c);
        self.counts.set(c);
    }

    /// The pass timestamps, where the adapter has them.
    pub fn timestamps(&self) -> Option<&Timestamps> {
        self.timestamps.as_ref()
    }

    /// Add the device seconds of one segment's timestamps `bytes` (two u64 ticks, as
    /// resolved) to the pass kind `kind`; returns them.
    pub fn add_kernel_seconds(&self, bytes: &[u8], kind: fn(&mut PassSeconds) -> &mut f64) -> f64 {
        let (Some(t), Ok(ticks)) = (&self.timestamps, <[u8; 16]>::try_from(bytes)) else {
            return 0.0;
        };
        let [start, end]: [u64; 2] = bytemuck::cast(ticks);
        let seconds = end.saturating_sub(start) as f64 * t.period * 1e-9;
        self.count(|c| {
            if let Some(s) = c.kernel_seconds.as_mut() {
                *kind(s) += seconds;
            }
        });
        seconds
    }

    pub fn create_buffer(&self, desc: &wgpu::BufferDescriptor) -> wgpu::Buffer {
        self.count(|c| c.buffers += 1);
        self.device.create_buffer(desc)
    }

    pub fn create_bind_group(&self, desc: &wgpu::BindGroupDescriptor) -> wgpu::BindGroup {
        self.count(|c| c.bind_groups += 1);
        self.device.create_bind_group(desc)
    }

    pub fn submit(&self, encoder: wgpu::CommandEncoder) {
        self.count(|c| c.submissions += 1);
        self.queue.submit([encoder.finish()]);
    }

    /// Have the callbacks of whatever the device has finished run, without waiting for
    /// it (not a wait: nothing is asked of the device).
    pub fn check(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::Poll)
            .map(|_| ())
            .map_err(|e| Error::Invalid(format!("GPU: {e}")))
    }

    /// Wait for everything submitted so far.
    pub fn wait(&self) -> Result<()> {
        self.count(|c| c.waits += 1);
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| Error::Invalid(format!("GPU: {e}")))
    }

    /// Record one segment of a pass into `encoder` (which holds its uploads), inside the
    /// debug group named after the family's pass: zero `clears` (buffer, bytes), then run
    /// each (entry, threads) of `family` in turn with its bind group over `buffers`; with
    /// timestamps, the start of the first and the end of the last are written as the
    /// pass's segment `slot` (`resolve_timestamps` then resolves them).
    pub fn record(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        family: &Family,
        buffers: &bindings::Buffers,
        clears: &[(&wgpu::Buffer, u64)],
        steps: &[(&str, usize)],
        slot: u32,
    ) {
        assert!(slot < SEGMENTS, "a pass times at most {SEGMENTS} segments");
        let bind = family.bind_group(self, buffers);
        encoder.push_debug_group(family.label);
        for &(buffer, bytes) in clears {
            encoder.clear_buffer(buffer, 0, Some(bytes));
        }
        let run: Vec<(&str, usize)> = steps.iter().copied().filter(|s| s.1 > 0).collect();
        for (k, &(entry, threads)) in run.iter().enumerate() {
            let (first, last) = (k == 0, k + 1 == run.len());
            let writes = self.timestamps.as_ref().filter(|_| first || last).map(|t| {
                wgpu::ComputePassTimestampWrites {
                    query_set: &t.set,
                    beginning_of_pass_write_index: first.then_some(2 * slot),
                    end_of_pass_write_index: last.then_some(2 * slot + 1),
                }
            });
            self.dispatch(encoder, family.pipeline(entry), &bind, threads, writes);
        }
        encoder.pop_debug_group();
    }

    /// Resolve the timestamps of a pass's first `slots` segments into `resolve` (16 B
    /// each), where the adapter has them.
    pub fn resolve_timestamps(&self, encoder: &mut wgpu::CommandEncoder, slots: u32) {
        if let (Some(t), true) = (&self.timestamps, slots > 0) {
            encoder.resolve_query_set(&t.set, 0..2 * slots, t.resolve.buffer(), 0);
        }
    }

    /// Dispatch `threads` invocations of `pipeline` (rows of at most 65535 workgroups).
    pub fn dispatch(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        pipeline: &wgpu::ComputePipeline,
        bind_group: &wgpu::BindGroup,
        threads: usize,
        timestamp_writes: Option<wgpu::ComputePassTimestampWrites>,
    ) {
        if threads == 0 {
            return;
        }
        self.count(|c| c.dispatches += 1);
        let groups = (threads as u32).div_ceil(WORKGROUP);
        let max = self.limits.max_compute_workgroups_per_dimension.max(1);
        let (x, y) = if groups <= max {
            (groups, 1)
        } else {
            (max, groups.div_ceil(max))
        };
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: None,
            timestamp_writes,
        });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, bind_group, &[]);
        pass.dispatch_workgroups(x, y, 1);
    }
}

/// "12.3 MiB" and the like.
pub fn human_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    if b < 1024.0 * 1024.0 {
        format!("{:.1} KiB", b / 1024.0)
    } else if b < 1024.0 * 1024.0 * 1024.0 {
        format!("{:.1} MiB", b / 1048576.0)
    } else {
        format!("{:.2} GiB", b / 1073741824.0)
    }
}

/// A device buffer that grows to the largest size asked of it.
pub struct DeviceArray {
    label: &'static str,
    usage: wgpu::BufferUsages,
    /// Its transfers count as the AP3M mesh's (`DeviceCounters`).
    pub(super) mesh: bool,
    buffer: Option<wgpu::Buffer>,
    pub(super) capacity: u64,
    /// Allocations of this array so far.
    generation: u64,
}

impl DeviceArray {
    pub fn storage(label: &'static str) -> DeviceArray {
        DeviceArray::new(
            label,
            wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_DST
                | wgpu::BufferUsages::COPY_SRC,
        )
    }

    /// A storage array of the AP3M mesh.
    pub fn mesh(label: &'static str) -> DeviceArray {
        DeviceArray {
            mesh: true,
            ..DeviceArray::storage(label)
        }
    }

    pub fn uniform(label: &'static str) -> DeviceArray {
        DeviceArray::new(
            label,
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        )
    }

    /// Where read-backs land.
    pub fn staging(label: &'static str) -> DeviceArray {
        DeviceArray::new(
            label,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        )
    }

    pub fn new(label: &'static str, usage: wgpu::BufferUsages) -> DeviceArray {
        DeviceArray {
            label,
            usage,
            mesh: false,
            buffer: None,
            capacity: 0,
            generation: 0,
        }
    }

    /// Make room for `bytes`. Refuses what exceeds the adapter's binding limit, naming
    /// the buffer.
    pub fn ensure(&mut self, gpu: &Gpu, bytes: u64) -> Result<()> {
        let bytes = bytes.max(16).next_multiple_of(16);
        let limit = if self.usage.contains(wgpu::BufferUsages::UNIFORM) {
            gpu.limits.max_uniform_buffer_binding_size
        } else if self.usage.contains(wgpu::BufferUsages::STORAGE) {
            gpu.limits
                .max_storage_buffer_binding_size
                .min(gpu.limits.max_buffer_size)
        } else {
            gpu.limits.max_buffer_size
        };
        if bytes > limit {
            return Err(Error::Invalid(format!(
                "the GPU buffer `{}` needs {}, more than the adapter's limit of {} per binding ({}); use --backend cpu or fewer particles",
                self.label,
                human_bytes(bytes),
                human_bytes(limit),
                describe(&gpu.info)
            )));
        }
        if bytes <= self.capacity {
            return Ok(());
        }
        // geometric growth with headroom, so slowly growing sets do not reallocate every
        // step
        let capacity = (bytes + bytes / 4)
            .max(self.capacity + self.capacity / 2)
            .next_multiple_of(16)
            .min(limit);
        self.buffer = Some(gpu.create_buffer(&wgpu::BufferDescriptor {
            label: Some(self.label),
            size: capacity,
            usage: self.usage,
            mapped_at_creation: false,
        }));
        self.capacity = capacity;
        self.generation += 1;
        Ok(())
    }

    pub fn buffer(&self) -> &wgpu::Buffer {
        self.buffer
            .as_ref()
            .expect("DeviceArray::ensure before use")
    }

    pub fn capacity(&self) -> u64 {
        self.capacity
    }

    /// How often the buffer has been (re)allocated: a bind group built over it is stale
    /// once this changes.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Upload `data` (growing first).
    pub fn write<T: bytemuck::Pod>(&mut self, up: &mut Upload, data: &[T]) -> Result<()> {
        let bytes: &[u8] = bytemuck::cast_slice(data);
        self.ensure(up.gpu, bytes.len() as u64)?;
        up.stage(self, 0, bytes);
        Ok(())
    }

    /// Upload `data` at byte `offset` of what the array holds, which must have room.
    pub fn write_at<T: bytemuck::Pod>(
        &self,
        up: &mut Upload,
        offset: u64,
        data: &[T],
    ) -> Result<()> {
        let bytes: &[u8] = bytemuck::cast_slice(data);
        if offset + bytes.len() as u64 > self.capacity {
            return Err(Error::Invalid(format!(
                "the GPU buffer `{}` holds {} bytes, not {} at byte {offset}",
                self.label,
                self.capacity,
                bytes.len()
            )));
        }
        up.stage(self, offset, bytes);
        Ok(())
    }
}
