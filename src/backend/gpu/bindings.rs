//! The device buffers and, once per kernel family, its bindings by name: from each table
//! come the WGSL `@group(0) @binding(n)` declarations, the bind group layout and the bind
//! group, so a binding's number, type and buffer are written in one place.

use super::context::DeviceArray;

/// The SPH, tracer, pair-gravity and mesh buffers, each grown to the largest size needed.
pub struct Buffers {
    // the batch and its members (one for a solo run), every family
    pub batch_u: DeviceArray,
    pub members: DeviceArray,
    // SPH: the gas in the order of its rows, as the host sends it and as it stays
    pub gas_pos: DeviceArray,
    pub gas_mass: DeviceArray,
    pub gas_vel_u: DeviceArray,
    pub gas_h: DeviceArray,
    pub gas_rho: DeviceArray,
    pub active_flags: DeviceArray,
    pub active_rows: DeviceArray,
    // SPH: the gas's grid, sorted on the device, and the gas in grid order
    pub cell_start: DeviceArray,
    pub row_of: DeviceArray,
    pub sorted: DeviceArray,
    pub vel_u: DeviceArray,
    pub state: DeviceArray,
    pub gas_out: DeviceArray,
    pub gas_count: DeviceArray,
    pub rev_count: DeviceArray,
    pub rev_start: DeviceArray,
    pub rev_cursor: DeviceArray,
    pub rev: DeviceArray,
    pub hydro_force: DeviceArray,
    pub hydro_dudt: DeviceArray,
    pub hydro_mu_max: DeviceArray,
    pub hydro_visc: DeviceArray,
    /// The largest h of each member's gas after a hierarchical density pass (f32 bits).
    pub member_h_max: DeviceArray,
    // tracers
    pub gas_acc_dudt: DeviceArray,
    pub tracer_pos_h: DeviceArray,
    pub tracer_vel_u: DeviceArray,
    pub tracer_out: DeviceArray,
    // pair gravity
    pub pp_cell_start: DeviceArray,
    pub pp_sorted: DeviceArray,
    pub pp_targets: DeviceArray,
    pub pp_table: DeviceArray,
    pub pp_field: DeviceArray,
    pub pp_pairs: DeviceArray,
    pub pp_index: DeviceArray,
    pub pp_rows: DeviceArray,
    // the grid sorts' scratch, the gas's and the pair grid's (cell_sort.wgsl)
    pub sort_cell_of: DeviceArray,
    pub sort_cell_count: DeviceArray,
    pub sort_scattered: DeviceArray,
    // mesh assignment
    pub mesh_sources: DeviceArray,
    pub mass_hi: DeviceArray,
    pub mass_lo: DeviceArray,
    // mesh interpolation
    pub mesh_targets: DeviceArray,
    pub mesh_fields: DeviceArray,
    pub mesh_out: DeviceArray,
}

impl Buffers {
    pub fn new() -> Buffers {
        let s = DeviceArray::storage;
        let u = DeviceArray::uniform;
        Buffers {
            batch_u: u("batch uniform"),
            members: s("batch members"),
            gas_pos: s("gas positions"),
            gas_mass: s("gas masses"),
            gas_vel_u: s("gas velocities and u"),
            gas_h: s("gas smoothing lengths"),
            gas_rho: s("gas densities"),
            active_flags: s("active gas rows (a bit each)"),
            active_rows: s("the row of each active slot"),
            cell_start: s("cell_start"),
            row_of: s("gas row of each grid slot"),
            sorted: s("sorted positions"),
            vel_u: s("velocities and u"),
            state: s("h, rho, P, c"),
            gas_out: s("h and rho for the host"),
            gas_count: s("neighbour counts"),
            rev_count: s("reverse-list counts"),
            rev_start: s("reverse-list starts"),
            rev_cursor: s("reverse-list cursors"),
            rev: s("reverse lists"),
            hydro_force: s("hydro accelerations and du/dt"),
            hydro_dudt: s("du/dt per gas particle"),
            hydro_mu_max: s("max(-mu_ij) per gas particle"),
            hydro_visc: s("viscous accelerations"),
            member_h_max: s("largest h of each member's gas"),
            gas_acc_dudt: s("gas accelerations and du/dt"),
            tracer_pos_h: s("tracer positions and h"),
            tracer_vel_u: s("tracer velocities and u"),
            tracer_out: s("tracer results"),
            pp_cell_start: s("pair cell_start"),
            pp_sorted: s("pair sources"),
            pp_targets: s("pair targets"),
            pp_table: s("pair tables"),
            pp_field: s("pair field"),
            pp_pairs: s("pair counts per member (low, high words)"),
            pp_index: s("pair masks and target rows"),
            pp_rows: s("pair sources in row order"),
            sort_cell_of: s("grid sort: cell of each row"),
            sort_cell_count: s("grid sort: rows per cell"),
            sort_scattered: s("grid sort: rows scattered into cells"),
            mesh_sources: s("mesh sources"),
            mass_hi: DeviceArray::mesh("mesh mass (high words)"),
            mass_lo: DeviceArray::mesh("mesh mass (low words)"),
            mesh_targets: s("mesh interpolation targets"),
            mesh_fields: DeviceArray::mesh("mesh fields"),
            mesh_out: s("mesh fields at the targets"),
        }
    }

    /// Bytes held on the device by the buffers the kernels bind.
    pub fn capacity(&self) -> u64 {
        let fields = [
            &self.batch_u,
            &self.members,
            &self.gas_pos,
            &self.gas_mass,
            &self.gas_vel_u,
            &self.gas_h,
            &self.gas_rho,
            &self.active_flags,
            &self.active_rows,
            &self.cell_start,
            &self.row_of,
            &self.sorted,
            &self.vel_u,
            &self.state,
            &self.gas_out,
            &self.gas_count,
            &self.rev_count,
            &self.rev_start,
            &self.rev_cursor,
            &self.rev,
            &self.hydro_force,
            &self.hydro_dudt,
            &self.hydro_mu_max,
            &self.hydro_visc,
            &self.member_h_max,
            &self.gas_acc_dudt,
            &self.tracer_pos_h,
            &self.tracer_vel_u,
            &self.tracer_out,
            &self.pp_cell_start,
            &self.pp_sorted,
            &self.pp_targets,
            &self.pp_table,
            &self.pp_field,
            &self.pp_pairs,
            &self.pp_index,
            &self.pp_rows,
            &self.sort_cell_of,
            &self.sort_cell_count,
            &self.sort_scattered,
            &self.mesh_sources,
            &self.mass_hi,
            &self.mass_lo,
            &self.mesh_targets,
            &self.mesh_fields,
            &self.mesh_out,
        ];
        fields.iter().map(|b| b.capacity()).sum()
    }
}

/// How a kernel uses a binding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    Uniform,
    Read,
    ReadWrite,
}

/// One binding of a kernel family: the WGSL variable `name` of type `ty`, and the buffer
/// bound to it.
#[derive(Clone, Copy)]
pub struct Binding {
    pub name: &'static str,
    pub access: Access,
    pub ty: &'static str,
    pub buffer: fn(&Buffers) -> &DeviceArray,
}

use Access::{Read, ReadWrite, Uniform};

const fn bind(
    name: &'static str,
    access: Access,
    ty: &'static str,
    buffer: fn(&Buffers) -> &DeviceArray,
) -> Binding {
    Binding {
        name,
        access,
        ty,
        buffer,
    }
}

// the batch's members, each with its grid and the settings of the pass (layout.wgsl)
const BATCH: Binding = bind("batch", Uniform, "Batch", |b| &b.batch_u);
const MEMBERS: Binding = bind("members", Read, "array<Member>", |b| &b.members);
// the gas's neighbour grid (neighbours.wgsl)
const CELL_START: Binding = bind("cell_start", Read, "array<u32>", |b| &b.cell_start);
const SORTED: Binding = bind("sorted", Read, "array<Body>", |b| &b.sorted);
// the gas in grid order, and the row of each slot (where results by row go)
const VEL_U: Binding = bind("vel_u", Read, "array<VelU>", |b| &b.vel_u);
const STATE: Binding = bind("state", Read, "array<SphState>", |b| &b.state);
const ROW_OF: Binding = bind("row_of", Read, "array<u32>", |b| &b.row_of);
// a grid sort's scratch (cell_sort.wgsl)
const CELL_OF: Binding = bind("cell_of", ReadWrite, "array<u32>", |b| &b.sort_cell_of);
const CELL_COUNT: Binding = bind("cell_count", ReadWrite, "array<atomic<u32>>", |b| {
    &b.sort_cell_count
});
const SCATTERED: Binding = bind("scattered", ReadWrite, "array<u32>", |b| &b.sort_scattered);

/// density.wgsl: the gas's grid sorted from its rows, density and h, the reverse lists
/// and their offsets (the last `n / SCAN_CHUNK + 1` entries of `rev_start` hold the
/// scan's chunk totals, as those of `cell_start` do the cells' scan's).
pub const DENSITY: &[Binding] = &[
    BATCH,
    MEMBERS,
    // the gas by row: positions (3 f32 each), masses, velocities and u, and h and
    // density (as they stand in, as found out); a hierarchical pass's active rows
    bind("gas_pos", Read, "array<f32>", |b| &b.gas_pos),
    bind("gas_mass", Read, "array<f32>", |b| &b.gas_mass),
    bind("gas_vel_u", Read, "array<VelU>", |b| &b.gas_vel_u),
    bind("gas_h", ReadWrite, "array<f32>", |b| &b.gas_h),
    bind("gas_rho", ReadWrite, "array<f32>", |b| &b.gas_rho),
    bind("active_flags", Read, "array<u32>", |b| &b.active_flags),
    // the grid and the gas in grid order, made by the sort
    bind("cell_start", ReadWrite, "array<u32>", |b| &b.cell_start),
    bind("row_of", ReadWrite, "array<u32>", |b| &b.row_of),
    bind("sorted", ReadWrite, "array<Body>", |b| &b.sorted),
    bind("vel_u", ReadWrite, "array<VelU>", |b| &b.vel_u),
    CELL_OF,
    CELL_COUNT,
    SCATTERED,
    bind("state", ReadWrite, "array<SphState>", |b| &b.state),
    bind("gas_out", ReadWrite, "array<GasOut>", |b| &b.gas_out),
    bind("gas_count", ReadWrite, "array<u32>", |b| &b.gas_count),
    bind("active_rows", ReadWrite, "array<u32>", |b| &b.active_rows),
    bind("rev_count", ReadWrite, "array<atomic<u32>>", |b| {
        &b.rev_count
    }),
    bind("rev_start", ReadWrite, "array<u32>", |b| &b.rev_start),
    bind("rev_cursor", ReadWrite, "array<atomic<u32>>", |b| {
        &b.rev_cursor
    }),
    bind("rev", ReadWrite, "array<u32>", |b| &b.rev),
    bind("member_h_max", ReadWrite, "array<atomic<u32>>", |b| {
        &b.member_h_max
    }),
];

/// sph/force.wgsl: the hydro force of the gas.
pub const HYDRO: &[Binding] = &[
    BATCH,
    MEMBERS,
    CELL_START,
    SORTED,
    VEL_U,
    STATE,
    ROW_OF,
    bind("rev_start", Read, "array<u32>", |b| &b.rev_start),
    bind("rev", Read, "array<u32>", |b| &b.rev),
    bind("hydro_force", ReadWrite, "array<HydroForce>", |b| {
        &b.hydro_force
    }),
    bind("hydro_dudt", ReadWrite, "array<f32>", |b| &b.hydro_dudt),
    bind("hydro_mu_max", ReadWrite, "array<f32>", |b| &b.hydro_mu_max),
    bind("hydro_visc", ReadWrite, "array<vec4<f32>>", |b| {
        &b.hydro_visc
    }),
    bind("member_h_max", Read, "array<u32>", |b| &b.member_h_max),
];

/// tracers/sampling.wgsl: the gas at the tracers.
pub const TRACERS: &[Binding] = &[
    BATCH,
    MEMBERS,
    CELL_START,
    SORTED,
    VEL_U,
    STATE,
    ROW_OF,
    bind("gas_acc_dudt", Read, "array<AccDudt>", |b| &b.gas_acc_dudt),
    bind("tracer_pos_h", Read, "array<PosH>", |b| &b.tracer_pos_h),
    bind("tracer_vel_u", Read, "array<VelU>", |b| &b.tracer_vel_u),
    bind("tracer_out", ReadWrite, "array<TracerResult>", |b| {
        &b.tracer_out
    }),
];

/// gravity/pp.wgsl: short-range pair gravity, on the sources' own grid sorted on the
/// device, with the level's mesh field added where the member sends it; the sources
/// and targets it can read from what the device holds.
pub const GRAVITY_PP: &[Binding] = &[
    BATCH,
    MEMBERS,
    // the grid: its cell starts (and the prefix sum's chunk totals after them) and the
    // sources in grid order, both made by the sort
    bind("cell_start", ReadWrite, "array<u32>", |b| &b.pp_cell_start),
    bind("sorted", ReadWrite, "array<Body>", |b| &b.pp_sorted),
    bind("targets", ReadWrite, "array<PpTarget>", |b| &b.pp_targets),
    // the mesh assignment's sources, which a member's sources can be
    bind("mesh_sources", Read, "array<Body>", |b| &b.mesh_sources),
    // the members' masks of the targets that take pairs and lists of target rows
    bind("index", Read, "array<u32>", |b| &b.pp_index),
    bind("table", Read, "array<vec2<f32>>", |b| &b.pp_table),
    bind("field", ReadWrite, "array<PpField>", |b| &b.pp_field),
    bind("pairs", ReadWrite, "array<atomic<u32>>", |b| &b.pp_pairs),
    // the level's mesh fields, added at the targets (mesh.wgsl's stencil)
    bind("mesh_fields", Read, "array<vec4<f32>>", |b| &b.mesh_fields),
    // the gas's hydro accelerations, added at the gas where the host reads them summed
    bind("hydro_force", Read, "array<HydroForce>", |b| &b.hydro_force),
    // the sort's: the sources in the order of their rows, each row's cell, the counts
    // per cell, the rows as scattered into their cells
    bind("rows", ReadWrite, "array<Body>", |b| &b.pp_rows),
    CELL_OF,
    CELL_COUNT,
    SCATTERED,
];

/// gravity/mesh.wgsl: mesh mass assignment, its sources gathered first from the gas
/// rows the density pass left where they are gas, and the interpolation of the mesh's
/// fields at the targets.
pub const MESH: &[Binding] = &[
    BATCH,
    MEMBERS,
    bind("gas_pos", Read, "array<f32>", |b| &b.gas_pos),
    bind("gas_mass", Read, "array<f32>", |b| &b.gas_mass),
    bind("sources", ReadWrite, "array<Body>", |b| &b.mesh_sources),
    bind("mass_hi", ReadWrite, "array<atomic<u32>>", |b| &b.mass_hi),
    bind("mass_lo", ReadWrite, "array<atomic<u32>>", |b| &b.mass_lo),
    bind("targets", Read, "array<Body>", |b| &b.mesh_targets),
    bind("mesh_fields", Read, "array<vec4<f32>>", |b| &b.mesh_fields),
    bind("mesh_out", ReadWrite, "array<vec4<f32>>", |b| &b.mesh_out),
];

/// The WGSL declarations of `bindings`, binding n = bindings[n].
pub fn declarations(bindings: &[Binding]) -> String {
    bindings
        .iter()
        .enumerate()
        .map(|(n, b)| {
            let space = match b.access {
                Uniform => "uniform",
                Read => "storage, read",
                ReadWrite => "storage, read_write",
            };
            format!(
                "@group(0) @binding({n}) var<{space}> {}: {};\n",
                b.name, b.ty
            )
        })
        .collect()
}

/// The bind group layout entries of `bindings`.
pub fn layout_entries(bindings: &[Binding]) -> Vec<wgpu::BindGroupLayoutEntry> {
    bindings
        .iter()
        .enumerate()
        .map(|(n, b)| wgpu::BindGroupLayoutEntry {
            binding: n as u32,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: match b.access {
                    Uniform => wgpu::BufferBindingType::Uniform,
                    Read => wgpu::BufferBindingType::Storage { read_only: true },
                    ReadWrite => wgpu::BufferBindingType::Storage { read_only: false },
                },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        })
        .collect()
}

/// Storage bindings of the family that has the most.
pub fn most_storage_bindings() -> u32 {
    [DENSITY, HYDRO, TRACERS, GRAVITY_PP, MESH]
        .iter()
        .map(|f| f.iter().filter(|b| b.access != Uniform).count() as u32)
        .max()
        .unwrap_or(0)
}
