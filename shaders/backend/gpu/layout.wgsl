// The structs the host and the device share, byte for byte: the WGSL side of
// src/backend/gpu/layout.rs (tests/gpu_layout.rs checks every size and field offset
// against naga's reflection of this file). Prepended to every kernel family, after the
// constants and `@group(0) @binding(n)` declarations that src/backend/gpu/pipelines.rs
// and bindings.rs generate. vec3 fields are 16-aligned, so each is followed by one
// 4-byte field.

// What every entry point is given: where its thread lies in a 2D dispatch.
struct Invocation {
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
}

// The flat thread index of a 2D dispatch (grids of more than 65535 workgroups are laid
// out in rows of `num_workgroups.x`).
fn thread_index(inv: Invocation) -> u32 {
    return inv.gid.y * inv.nwg.x * WORKGROUP + inv.gid.x;
}

// A pass over the members of a batch (one member for a solo run,
// src/backend/gpu/batch.rs): the members' rows lie one after another in every buffer,
// in member order, and each thread serves one member.
struct Batch {
    // members in `members`
    members: u32,
    // threads of the pass, all members together
    rows: u32,
    // gas slots (pair sources) on the device, all members together
    n: u32,
    // entries of the pass's per-member cell arrays, all members together (the pair
    // grids'; 0 where the pass has none)
    cells: u32,
}

// The neighbour grid (CellGrid) as the device sees it.
struct Grid {
    // cell side per axis
    cell: vec3<f32>,
    periodic: u32,
    dims: vec3<i32>,
    // members on the grid
    n: u32,
    // periodic box side per axis (unused when isolated)
    box_size: vec3<f32>,
    // largest smoothing length of the members, for the reach of the active-set force
    // pass (sph/force.wgsl); 0 elsewhere
    h_max: f32,
}

// The smoothing-length rule (SmoothingLengthRule) and the equation of state.
struct Sph {
    n_neighbours: u32,
    tolerance: u32,
    h_min: f32,
    gamma: f32,
    // largest search radius (half a periodic box), or a huge number
    max_radius: f32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

// The artificial viscosity (Viscosity): the gas's, or scaled by q_ij for tracers.
struct Viscosity {
    alpha: f32,
    beta: f32,
    nu2_factor: f32,
    _pad: u32,
}

struct Tracers {
    n: u32,
    // 1: add the pairwise force (active tracers)
    is_active: u32,
    _pad0: u32,
    _pad1: u32,
    // alpha q_ij, beta q_ij
    viscosity: Viscosity,
}

// Short-range pair gravity (PpKernel and its S2 tables).
struct Pp {
    eps2: f32,
    a2: f32,
    range2: f32,
    // table entries per unit r^2, for the eps and a_mesh tables
    inv_dx_eps: f32,
    inv_dx_a: f32,
    n_targets: u32,
    // intervals of the table; entries 0..=table_len
    table_len: u32,
    // the targets that take the pair sum, the first n_pair (the others the mesh only),
    // where no mask is sent
    n_pair: u32,
    // the unit table's scales: phi by 1/s, F/r by 1/s^3 for s = eps, a_mesh
    inv_eps: f32,
    inv_eps3: f32,
    inv_a: f32,
    inv_a3: f32,
    // the origin the assignment placed its sources from less the pair grid's, for
    // sources read from the assignment
    shift: vec3<f32>,
    // the member's first row of the assignment's sources (NO_ROW: sources sent)
    src_from: u32,
    // where its mask of the targets that take the pair sum starts in `index` (bit j of
    // word j / 32; NO_ROW: the first n_pair)
    mask_at: u32,
    // where its list of the source rows its targets are starts in `index` (NO_ROW:
    // targets sent, or every source row: all_rows)
    rows_at: u32,
    // 1: add the member's mesh field at each target (`mesh`, `mesh_fields`)
    with_mesh: u32,
    // 1: target j is source row j, for every source row
    all_rows: u32,
    // the pair grid's origin less the mesh's, from a target to the mesh's frame
    to_mesh: vec3<f32>,
    // 1: the member's sources are sorted into its grid here (from `rows`); 0: they
    // come in grid order (in `sorted`) with the grid's cell starts
    sort: u32,
    // where the member's hydro accelerations start among the force pass's rows, added
    // (times inv_g, the field being per unit G) at its first hydro_rows source rows,
    // its gas rows (NO_ROW: none added)
    hydro_from: u32,
    hydro_rows: u32,
    inv_g: f32,
    _pad: u32,
}

// Mesh mass assignment (MeshGeometry and Assignment).
struct Mesh {
    n: u32,
    periodic: u32,
    // 0: CIC, 1: TSC
    scheme: u32,
    n_sources: u32,
    // 1 / spacing
    inv_spacing: f32,
    // fixed-point units per unit mass
    scale: f32,
    // the first sources read from the gas from the member's first gas slot (gather_gas)
    from_gas: u32,
    _pad1: u32,
    // the origin the sources (and targets read from them) are placed from, less the
    // mesh's: 0 where they are sent relative to the mesh origin
    shift: vec3<f32>,
    _pad2: u32,
}

// A point mass: position relative to the grid (or mesh) origin, and mass.
struct Body {
    pos: vec3<f32>,
    mass: f32,
}

struct VelU {
    vel: vec3<f32>,
    u: f32,
}

// A tracer's position relative to the grid origin, and its previous h.
struct PosH {
    pos: vec3<f32>,
    h: f32,
}

struct AccDudt {
    acc: vec3<f32>,
    dudt: f32,
}

// A point where pair gravity is wanted, relative to the grid origin, and the mass it
// contributes as a source (0 if none).
struct PpTarget {
    pos: vec3<f32>,
    self_mass: f32,
}

// Results: one row per gas particle, target or tracer.

struct SphState {
    h: f32,
    density: f32,
    pressure: f32,
    sound_speed: f32,
}

// What the density pass sends back: P and c stay on the device (the host forms its own);
// the neighbour counts lie apart (gas_count), sent back only where the host records them.
struct GasOut {
    h: f32,
    density: f32,
}

// The force pass's result the host integrates; max(-mu_ij) for the Courant condition
// (hydro_mu_max) and the viscous part (hydro_visc) lie apart, the viscous part sent back
// only where the host records it.
struct HydroForce {
    // pressure and viscous acceleration
    acc: vec3<f32>,
    dudt: f32,
}

// acceleration and potential per unit G
struct PpField {
    acc: vec3<f32>,
    phi: f32,
}

struct TracerResult {
    h: f32,
    density: f32,
    pressure: f32,
    sound_speed: f32,
    // the SPH force of the gas (active tracers)
    acc_hydro: vec3<f32>,
    dudt_hydro: f32,
    // the gas fields interpolated at the tracer
    vel: vec3<f32>,
    u: f32,
    acc: vec3<f32>,
    dudt: f32,
    n_neighbours: u32,
    mu_max: f32,
    // the Shepard normaliser
    norm: f32,
    _pad0: u32,
    acc_visc: vec3<f32>,
    _pad1: u32,
}

// One member of a batch: the parameters of the pass (its own neighbour grid, or its
// pair-gravity grid; its rule, viscosity, tracer, pair and mesh settings) and where its
// rows lie in the buffers the members share.
struct Member {
    grid: Grid,
    sph: Sph,
    viscosity: Viscosity,
    tr: Tracers,
    pp: Pp,
    mesh: Mesh,
    // its first gas slot (first pair source) and the first entry of its cell_start
    first: u32,
    first_cell: u32,
    // its first thread of the pass
    first_row: u32,
    // its first entry of a pass's own array: the active list, pair tables, mesh nodes
    first_extra: u32,
}

// The member of the current thread (`enter`, `enter_slot`), and its parameters under
// the names the kernels use.
var<private> me: Member;
var<private> grid: Grid;
var<private> sph: Sph;
var<private> viscosity: Viscosity;
var<private> tr: Tracers;
var<private> pp: Pp;
var<private> mesh: Mesh;

// The last member m whose `first_row` (by_row) or `first` is at most t: the members are
// in order, and one with no rows shares its start with the next.
fn member_at(t: u32, by_row: bool) -> u32 {
    var lo = 0u;
    var hi = batch.members;
    while hi - lo > 1u {
        let mid = (lo + hi) / 2u;
        let start = select(members[mid].first, members[mid].first_row, by_row);
        if start <= t {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    return lo;
}

fn become_member(m: u32) {
    me = members[m];
    grid = me.grid;
    sph = me.sph;
    viscosity = me.viscosity;
    tr = me.tr;
    pp = me.pp;
    mesh = me.mesh;
}

// Makes the member of thread t (t < batch.rows) the current one; t's row within it.
fn enter(t: u32) -> u32 {
    become_member(member_at(t, true));
    return t - me.first_row;
}

// Makes the member of gas slot s (s < batch.n) the current one.
fn enter_slot(s: u32) {
    become_member(member_at(s, false));
}

// A thread past the pass's rows.
const NO_ROW: u32 = 0xffffffffu;

// The gas slot thread t serves in a pass over the members' gas, its member made
// current; NO_ROW past the pass's threads.
fn gas_slot(t: u32) -> u32 {
    if t >= batch.rows {
        return NO_ROW;
    }
    // enter first: it sets `me`
    let r = enter(t);
    return me.first + r;
}
