// Mesh mass assignment, CIC or TSC (Hockney & Eastwood 1988, §5-3), and the
// interpolation of the mesh's fields by the same stencil: the WGSL copy of
// Assignment::weights, MeshGeometry::index, mesh::assign and mesh::interpolate
// (src/gravity/mesh.rs). One thread per particle.
//
// WGSL has only integer atomics, so each node accumulates a 64-bit fixed-point mass in
// two u32 words with an explicit carry: integer addition is exact and commutative, so
// the mesh does not depend on the order the threads run in.

// `mesh` holds the Mesh, `sources` the Bodies relative to the origin they are placed
// from, mesh.shift from the mesh origin: the gas grid's where a member's first
// mesh.from_gas are gathered from `gas_pos` and `gas_mass` (the gas by row its density
// pass left), else the mesh's own. mass_hi and mass_lo hold the high and low words per node. A
// batch's members' sources lie one after another, each member's mesh from its
// first_extra. For the interpolation `targets` holds the targets (placed as the sources
// are), `mesh_fields` the (a_x, a_y, a_z, phi) per node, member by member from its
// first_extra, and `mesh_out` gets the fields at each target.

const TWO_32: f32 = 4294967296.0;

struct Weights {
    first: i32,
    w: vec3<f32>,
}

// First node and weights along one axis for a coordinate s in units of H.
fn weights(s: f32) -> Weights {
    if mesh.scheme == 0u {
        let i = floor(s);
        let f = s - i;
        return Weights(i32(i), vec3<f32>(1.0 - f, f, 0.0));
    }
    let i = round(s);
    let d = s - i;
    return Weights(
        i32(i) - 1,
        vec3<f32>(0.5 * (0.5 - d) * (0.5 - d), 0.75 - d * d, 0.5 * (0.5 + d) * (0.5 + d)),
    );
}

fn wrap_node(v: i32) -> i32 {
    let n = i32(mesh.n);
    if mesh.periodic != 0u {
        return ((v % n) + n) % n;
    }
    return clamp(v, 0, n - 1);
}

fn node_index(i: i32, j: i32, k: i32) -> u32 {
    let n = i32(mesh.n);
    return me.first_extra + u32((wrap_node(i) * n + wrap_node(j)) * n + wrap_node(k));
}

// The node fields at a point (relative to the mesh origin), the stencil summed in
// mesh::interpolate's order; the pair pass (gravity/pp.wgsl) shares it.
fn mesh_field_at(x: vec3<f32>) -> vec4<f32> {
    let s = x * mesh.inv_spacing;
    let wx = weights(s.x);
    let wy = weights(s.y);
    let wz = weights(s.z);
    let width = select(3, 2, mesh.scheme == 0u);
    var out = vec4<f32>(0.0);
    for (var a = 0; a < width; a++) {
        for (var b = 0; b < width; b++) {
            let wab = wx.w[a] * wy.w[b];
            for (var c = 0; c < width; c++) {
                let node = node_index(wx.first + a, wy.first + b, wz.first + c);
                out += (wab * wz.w[c]) * mesh_fields[node];
            }
        }
    }
    return out;
}

// The node fields at each target.
@compute @workgroup_size(WORKGROUP)
fn interpolate(inv: Invocation) {
    let p = thread_index(inv);
    if p >= batch.rows { return; }
    enter(p);
    mesh_out[p] = mesh_field_at(targets[p].pos + mesh.shift);
}

// Exact 64-bit fixed-point addition: the low word's wrap carries into the high word.
fn add_mass(node: u32, m: f32) {
    let v = max(m, 0.0) * mesh.scale;
    let hi = floor(v / TWO_32);
    let lo = u32(v - hi * TWO_32);
    let old = atomicAdd(&mass_lo[node], lo);
    var carry = u32(hi);
    if old + lo < old {
        carry += 1u;
    }
    if carry != 0u {
        atomicAdd(&mass_hi[node], carry);
    }
}

// A member's first mesh.from_gas sources: its gas by row, as it is.
@compute @workgroup_size(WORKGROUP)
fn gather_gas(inv: Invocation) {
    let p = thread_index(inv);
    if p >= batch.rows { return; }
    let r = enter(p);
    if r >= mesh.from_gas { return; }
    let g = me.first + r;
    let x = vec3<f32>(gas_pos[3u * g], gas_pos[3u * g + 1u], gas_pos[3u * g + 2u]);
    sources[p] = Body(x, gas_mass[g]);
}

@compute @workgroup_size(WORKGROUP)
fn assign(inv: Invocation) {
    let p = thread_index(inv);
    if p >= batch.rows { return; }
    enter(p);
    let src = sources[p];
    let s = (src.pos + mesh.shift) * mesh.inv_spacing;
    let wx = weights(s.x);
    let wy = weights(s.y);
    let wz = weights(s.z);
    let width = select(3, 2, mesh.scheme == 0u);
    for (var a = 0; a < width; a++) {
        for (var b = 0; b < width; b++) {
            let wab = wx.w[a] * wy.w[b];
            for (var c = 0; c < width; c++) {
                let node = node_index(wx.first + a, wy.first + b, wz.first + c);
                add_mass(node, src.mass * wab * wz.w[c]);
            }
        }
    }
}
