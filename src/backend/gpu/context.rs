//! The device side of the GPU backend: choosing an adapter, running a family's kernels
//! in one submission, grow-only device buffers and read-back.
//!
//! Buffers grow (never shrink) to the largest size a run has needed and are reused every
//! step; `allocations` counts how often that happened, so a bench can show that the
//! step loop allocates nothing after the first step.

use crate::{Error, Result};

use super::bindings;
use super::pipelines::{Family, Pipelines, WORKGROUP};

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
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("galmix"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| format!("adapter {}: {e}", describe(&info)))?;
        let pipelines = Pipelines::new(&device);
        Ok(Gpu {
            device,
            queue,
            info,
            limits,
            pipelines,
        })
    }

    /// Wait for everything submitted so far.
    pub fn wait(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| Error::Invalid(format!("GPU: {e}")))
    }

    /// Finish `encoder` (which holds the pass's uploads) with the pass's kernels, inside
    /// the debug group named after the family's pass: zero `clears` (buffer, bytes), then
    /// run each (entry, threads) of `family` in turn with its bind group over `buffers`.
    /// Submit it and wait.
    pub fn run(
        &self,
        mut encoder: wgpu::CommandEncoder,
        family: &Family,
        buffers: &bindings::Buffers,
        clears: &[(&wgpu::Buffer, u64)],
        steps: &[(&str, usize)],
    ) -> Result<()> {
        let bind = family.bind_group(&self.device, buffers);
        encoder.push_debug_group(family.label);
        for &(buffer, bytes) in clears {
            encoder.clear_buffer(buffer, 0, Some(bytes));
        }
        for &(entry, threads) in steps {
            self.dispatch(&mut encoder, family.pipeline(entry), &bind, threads);
        }
        encoder.pop_debug_group();
        self.queue.submit([encoder.finish()]);
        self.wait()
    }

    /// Dispatch `threads` invocations of `pipeline` (rows of at most 65535 workgroups).
    pub fn dispatch(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        pipeline: &wgpu::ComputePipeline,
        bind_group: &wgpu::BindGroup,
        threads: usize,
    ) {
        if threads == 0 {
            return;
        }
        let groups = (threads as u32).div_ceil(WORKGROUP);
        let max = self.limits.max_compute_workgroups_per_dimension.max(1);
        let (x, y) = if groups <= max {
            (groups, 1)
        } else {
            (max, groups.div_ceil(max))
        };
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: None,
            timestamp_writes: None,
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
    buffer: Option<wgpu::Buffer>,
    capacity: u64,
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

    pub fn uniform(label: &'static str) -> DeviceArray {
        DeviceArray::new(
            label,
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        )
    }

    pub fn staging(label: &'static str) -> DeviceArray {
        DeviceArray::new(
            label,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        )
    }

    fn new(label: &'static str, usage: wgpu::BufferUsages) -> DeviceArray {
        DeviceArray {
            label,
            usage,
            buffer: None,
            capacity: 0,
            generation: 0,
        }
    }

    /// Make room for `bytes`; counts a new allocation in `allocations`. Refuses what
    /// exceeds the adapter's binding limit, naming the buffer.
    pub fn ensure(&mut self, gpu: &Gpu, bytes: u64, allocations: &mut u64) -> Result<()> {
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
        // headroom so slowly growing sets do not reallocate every step
        let capacity = (bytes + bytes / 4).next_multiple_of(16).min(limit);
        self.buffer = Some(gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(self.label),
            size: capacity,
            usage: self.usage,
            mapped_at_creation: false,
        }));
        self.capacity = capacity;
        self.generation += 1;
        *allocations += 1;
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
    pub fn write<T: bytemuck::Pod>(
        &mut self,
        up: &mut Upload,
        data: &[T],
        allocations: &mut u64,
    ) -> Result<()> {
        let bytes: &[u8] = bytemuck::cast_slice(data);
        self.ensure(up.gpu, bytes.len() as u64, allocations)?;
        if let Some(size) = wgpu::BufferSize::new(bytes.len() as u64) {
            up.belt
                .write_buffer(up.encoder, self.buffer(), 0, size)
                .copy_from_slice(bytes);
        }
        Ok(())
    }
}

impl DeviceArray {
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
        if let Some(size) = wgpu::BufferSize::new(bytes.len() as u64) {
            up.belt
                .write_buffer(up.encoder, self.buffer(), offset, size)
                .copy_from_slice(bytes);
        }
        Ok(())
    }
}

/// A pass's uploads, recorded into its command encoder through a staging belt so that
/// they run inside the pass's debug group, before its kernels.
pub struct Upload<'a> {
    pub gpu: &'a Gpu,
    pub encoder: &'a mut wgpu::CommandEncoder,
    pub belt: &'a mut wgpu::util::StagingBelt,
}

/// Copy each source range (buffer, first byte, bytes) into `staging` and read them back,
/// in one map.
pub fn read_back(
    gpu: &Gpu,
    staging: &mut DeviceArray,
    sources: &[(&wgpu::Buffer, u64, u64)],
    allocations: &mut u64,
) -> Result<Vec<Vec<u8>>> {
    let sizes: Vec<u64> = sources.iter().map(|s| s.2.next_multiple_of(4)).collect();
    let total: u64 = sizes.iter().sum();
    staging.ensure(gpu, total, allocations)?;
    let mut encoder = gpu
        .device
        .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
    let mut offset = 0;
    for (&(buffer, first, _), &size) in sources.iter().zip(&sizes) {
        if size > 0 {
            encoder.copy_buffer_to_buffer(buffer, first, staging.buffer(), offset, size);
        }
        offset += size;
    }
    gpu.queue.submit([encoder.finish()]);
    let slice = staging.buffer().slice(0..total.max(4));
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    gpu.wait()?;
    rx.recv()
        .map_err(|_| Error::Invalid("GPU read-back was dropped".into()))?
        .map_err(|e| Error::Invalid(format!("GPU read-back: {e}")))?;
    let out = {
        let view = slice
            .get_mapped_range()
            .map_err(|e| Error::Invalid(format!("GPU read-back: {e}")))?;
        let mut out = Vec::with_capacity(sources.len());
        let mut offset = 0usize;
        for (s, &size) in sources.iter().zip(&sizes) {
            out.push(view[offset..offset + s.2 as usize].to_vec());
            offset += size as usize;
        }
        out
    };
    staging.buffer().unmap();
    Ok(out)
}
