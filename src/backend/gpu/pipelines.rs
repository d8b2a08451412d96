//! The kernel families: each WGSL source composed from `shaders/` (the constants defined
//! here injected, then the bindings of its table, the shared structs of
//! `shaders/backend/gpu/layout.wgsl` and its files in order), its compute pipelines, and
//! its bind group, built once and rebuilt only when one of its buffers has grown.

use super::bindings::{self, Binding, Buffers};
use super::context::Gpu;
use super::MAX_NEIGHBOURS;
use std::cell::RefCell;

/// Threads per workgroup of every kernel.
pub const WORKGROUP: u32 = 64;

/// Counts summed per thread by the prefix sums (scan.wgsl).
pub const SCAN_CHUNK: u32 = 256;

/// The passes of a prefix sum over `n` counts (scan.wgsl), with their threads.
pub fn scan_steps(n: usize) -> [(&'static str, usize); 3] {
    let chunks = n.div_ceil(SCAN_CHUNK as usize);
    [
        ("scan_chunks", chunks),
        ("scan_totals", 1),
        ("scan_offsets", chunks),
    ]
}

/// The passes of the prefix sum over `n` cell counts of a grid's sort (cell_sort.wgsl:
/// scan.wgsl with its names prefixed), with their threads.
pub fn cell_scan_steps(n: usize) -> [(&'static str, usize); 3] {
    let [a, b, c] = scan_steps(n);
    [
        ("cell_scan_chunks", a.1),
        ("cell_scan_totals", b.1),
        ("cell_scan_offsets", c.1),
    ]
}

/// The passes of a grid's counting sort over `n` rows and `cells` cells
/// (cell_sort.wgsl), with their threads.
pub fn cell_sort_steps(n: usize, cells: usize) -> [(&'static str, usize); 6] {
    let scan = cell_scan_steps(cells);
    [
        ("count_cells", n),
        scan[0],
        scan[1],
        scan[2],
        ("scatter_cells", n),
        ("sort_cells", n),
    ]
}

const LAYOUT: &str = include_str!("../../../shaders/backend/gpu/layout.wgsl");
const KERNEL: &str = include_str!("../../../shaders/sph/kernel.wgsl");
const NEIGHBOURS: &str = include_str!("../../../shaders/neighbours.wgsl");
const SMOOTHING_LENGTH: &str = include_str!("../../../shaders/sph/smoothing_length.wgsl");
const DENSITY: &str = include_str!("../../../shaders/sph/density.wgsl");
const EOS: &str = include_str!("../../../shaders/sph/eos.wgsl");
const VISCOSITY: &str = include_str!("../../../shaders/sph/viscosity.wgsl");
const FORCE: &str = include_str!("../../../shaders/sph/force.wgsl");
const SAMPLING: &str = include_str!("../../../shaders/tracers/sampling.wgsl");
const PP: &str = include_str!("../../../shaders/gravity/pp.wgsl");
const MESH: &str = include_str!("../../../shaders/gravity/mesh.wgsl");
const SCAN: &str = include_str!("../../../shaders/scan.wgsl");
const CELL_SORT: &str = include_str!("../../../shaders/cell_sort.wgsl");

/// A shader file in a family's source.
#[derive(Clone, Copy)]
enum Part {
    Whole(&'static str),
    /// The part before the first entry point: the functions another family's file shares.
    Shared(&'static str),
    /// The prefix sum of scan.wgsl a grid's sort runs (cell_sort.wgsl), its names
    /// prefixed `cell_` so that a family can hold it beside a scan of its own.
    CellScan,
}

impl Part {
    fn text(self) -> std::borrow::Cow<'static, str> {
        match self {
            Part::Whole(s) => s.into(),
            Part::Shared(s) => s.find("\n@compute").map_or(s, |k| &s[..k + 1]).into(),
            Part::CellScan => SCAN.replace("scan_", "cell_scan_").into(),
        }
    }
}

/// One kernel family: a label, its files in order, its bindings and entry points.
struct Spec {
    label: &'static str,
    parts: &'static [Part],
    bindings: &'static [Binding],
    entries: &'static [&'static str],
    /// It sorts rows into grids (cell_sort.wgsl and its scan among its parts): the
    /// sort's entry points come first.
    sorts: bool,
}

/// The entry points of a grid's sort (cell_sort.wgsl).
const CELL_SORT_ENTRIES: [&str; 6] = [
    "count_cells",
    "cell_scan_chunks",
    "cell_scan_totals",
    "cell_scan_offsets",
    "scatter_cells",
    "sort_cells",
];

use Part::{CellScan, Shared, Whole};

const DENSITY_SPEC: Spec = Spec {
    label: "density",
    parts: &[
        Whole(KERNEL),
        Whole(NEIGHBOURS),
        Whole(SMOOTHING_LENGTH),
        Whole(EOS),
        Whole(DENSITY),
        Whole(SCAN),
        Whole(CELL_SORT),
        CellScan,
    ],
    bindings: bindings::DENSITY,
    entries: &[
        "density",
        "rev_count_pass",
        "scan_chunks",
        "scan_totals",
        "scan_offsets",
        "rev_fill_pass",
        "rev_sort",
        "flag_active",
        "compact_active",
        "keep_state",
        "density_active",
        "eos_all",
        "gas_h_max",
    ],
    sorts: true,
};
const HYDRO_SPEC: Spec = Spec {
    label: "hydro forces",
    parts: &[
        Whole(KERNEL),
        Whole(NEIGHBOURS),
        Whole(VISCOSITY),
        Whole(FORCE),
    ],
    bindings: bindings::HYDRO,
    entries: &[
        "hydro_forces",
        "hydro_forces_active",
        "hydro_forces_after_density",
    ],
    sorts: false,
};
const TRACERS_SPEC: Spec = Spec {
    label: "tracers",
    parts: &[
        Whole(KERNEL),
        Whole(NEIGHBOURS),
        Whole(SMOOTHING_LENGTH),
        Whole(EOS),
        Whole(VISCOSITY),
        Shared(FORCE),
        Whole(SAMPLING),
    ],
    bindings: bindings::TRACERS,
    entries: &["tracer_pass"],
    sorts: false,
};
const GRAVITY_PP_SPEC: Spec = Spec {
    label: "gravity: short-range pairs",
    parts: &[
        Whole(NEIGHBOURS),
        Shared(MESH),
        Whole(PP),
        Whole(CELL_SORT),
        CellScan,
    ],
    bindings: bindings::GRAVITY_PP,
    entries: &["gather_targets", "short_range"],
    sorts: true,
};
const MESH_SPEC: Spec = Spec {
    label: "gravity: mesh",
    parts: &[Whole(MESH)],
    bindings: bindings::MESH,
    entries: &["gather_gas", "assign", "interpolate"],
    sorts: false,
};
const SPECS: [&Spec; 5] = [
    &DENSITY_SPEC,
    &HYDRO_SPEC,
    &TRACERS_SPEC,
    &GRAVITY_PP_SPEC,
    &MESH_SPEC,
];

impl Spec {
    /// The composed WGSL source.
    fn source(&self) -> String {
        let constants = format!(
            "// injected by src/backend/gpu/pipelines.rs\n\
             const WORKGROUP: u32 = {WORKGROUP}u;\n\
             const SCAN_CHUNK: u32 = {SCAN_CHUNK}u;\n\
             const MAX_KEPT: u32 = {}u;\n\n",
            MAX_NEIGHBOURS + 1
        );
        let mut source = constants + &bindings::declarations(self.bindings) + "\n" + LAYOUT;
        for part in self.parts {
            source.push_str(&part.text());
        }
        source
    }
}

/// Each kernel family's label and composed WGSL source, as the device compiles them.
pub fn shader_sources() -> Vec<(&'static str, String)> {
    SPECS.iter().map(|s| (s.label, s.source())).collect()
}

/// One WGSL module with its bind group layout, pipelines and bind group.
pub struct Family {
    pub label: &'static str,
    bindings: &'static [Binding],
    layout: wgpu::BindGroupLayout,
    pipelines: Vec<(&'static str, wgpu::ComputePipeline)>,
    /// The bind group and the sum of its buffers' allocation counts when it was built.
    bind_group: RefCell<Option<(u64, wgpu::BindGroup)>>,
}

impl Family {
    fn new(device: &wgpu::Device, spec: &Spec) -> Family {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(spec.label),
            source: wgpu::ShaderSource::Wgsl(spec.source().into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(spec.label),
            entries: &bindings::layout_entries(spec.bindings),
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(spec.label),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let sort: &[&str] = if spec.sorts { &CELL_SORT_ENTRIES } else { &[] };
        let pipelines = sort
            .iter()
            .chain(spec.entries)
            .map(|&entry| {
                let p = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(entry),
                    layout: Some(&pipeline_layout),
                    module: &module,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    cache: None,
                });
                (entry, p)
            })
            .collect();
        Family {
            label: spec.label,
            bindings: spec.bindings,
            layout,
            pipelines,
            bind_group: RefCell::new(None),
        }
    }

    pub fn pipeline(&self, entry: &str) -> &wgpu::ComputePipeline {
        &self
            .pipelines
            .iter()
            .find(|p| p.0 == entry)
            .expect("entry point of this family")
            .1
    }

    /// The bind group of the family's table over `buffers`, rebuilt when one of them has
    /// been reallocated since it was built.
    pub fn bind_group(&self, gpu: &Gpu, buffers: &Buffers) -> wgpu::BindGroup {
        let arrays = self.bindings.iter().map(|b| (b.buffer)(buffers));
        let key: u64 = arrays.clone().map(|a| a.generation()).sum();
        let mut cached = self.bind_group.borrow_mut();
        if let Some((built, group)) = cached.as_ref() {
            if *built == key {
                return group.clone();
            }
        }
        let entries: Vec<wgpu::BindGroupEntry> = arrays
            .enumerate()
            .map(|(n, a)| wgpu::BindGroupEntry {
                binding: n as u32,
                resource: a.buffer().as_entire_binding(),
            })
            .collect();
        let group = gpu.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(self.label),
            layout: &self.layout,
            entries: &entries,
        });
        *cached = Some((key, group.clone()));
        group
    }
}

pub struct Pipelines {
    pub density: Family,
    pub hydro: Family,
    pub tracers: Family,
    pub gravity_pp: Family,
    pub mesh: Family,
}

impl Pipelines {
    pub fn new(device: &wgpu::Device) -> Pipelines {
        Pipelines {
            density: Family::new(device, &DENSITY_SPEC),
            hydro: Family::new(device, &HYDRO_SPEC),
            tracers: Family::new(device, &TRACERS_SPEC),
            gravity_pp: Family::new(device, &GRAVITY_PP_SPEC),
            mesh: Family::new(device, &MESH_SPEC),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every kernel family parses and validates as wgpu would (naga), with no adapter.
    #[test]
    fn shaders_validate() {
        use wgpu::naga;
        for (name, source) in shader_sources() {
            let module = naga::front::wgsl::parse_str(&source)
                .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(&source)));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::empty(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(&source)));
        }
    }
}
