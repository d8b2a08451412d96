// Short-range pair gravity, the PP of P3M: the S2 force of softening eps minus the mesh's
// reference S2(a_mesh), for pairs closer than max(eps, a_mesh); the WGSL copy of
// pp::short_range and PpTable::at (src/gravity/pp.rs). Prepended: neighbours.wgsl and
// the stencil of mesh.wgsl, by which the level's mesh field is added at the targets.
// The S2 forms are tabulated in r^2: their polynomials lose ~1e-5 to cancellation in f32
// near u = 2, the table (built in f64) does not. S2 of softening s is S2 of softening 1
// scaled, F/r(r, s) = F/r(r/s, 1) / s^3 and phi(r, s) = phi(r/s, 1) / s, so one table of
// softening 1 in (r/s)^2 serves eps and a_mesh, every step and every member.
// Beyond pp::short_range, the base level's pass may add the gas's hydro acceleration
// (over G) at the gas, the sum the CPU forms in the step (engine/step.rs: acc = acc_hydro
// + acc_grav), so that it comes back once (src/backend/gpu/held_acc.rs).

// `pp` holds the Pp; `table` the (F/r, phi) of S2(1) at entries 0..=table_len. The
// targets of a batch's members lie one after another, each member's sources on its own
// grid. Appended: cell_sort.wgsl and its prefix sum (scan.wgsl).

// (F/r, phi) of S2(s) at r^2 = x < s^2, with inv_dx = table_len / s^2 and the scales
// (1/s^3, 1/s).
fn lookup(x: f32, inv_dx: f32, scale: vec2<f32>) -> vec2<f32> {
    let s = x * inv_dx;
    let k = min(u32(s), pp.table_len - 1u);
    let t = s - f32(k);
    let v0 = table[k];
    let v1 = table[k + 1u];
    return (v0 + t * (v1 - v0)) * scale;
}

// (F/r, phi) of the correction at r^2 = x, 0 < x < range^2.
fn correction(x: f32) -> vec2<f32> {
    let r = sqrt(x);
    var v: vec2<f32>;
    if x < pp.eps2 {
        v = lookup(x, pp.inv_dx_eps, vec2<f32>(pp.inv_eps3, pp.inv_eps));
    } else {
        let inv = 1.0 / r;
        v = vec2<f32>(inv * inv * inv, -inv);
    }
    if x < pp.a2 {
        v -= lookup(x, pp.inv_dx_a, vec2<f32>(pp.inv_a3, pp.inv_a));
    } else {
        // beyond a_mesh the reference is Newtonian too
        let inv = 1.0 / r;
        v -= vec2<f32>(inv * inv * inv, -inv);
    }
    return v;
}

// A pass whose members read their sources from the mesh assignment sorts them into
// their grids here rather than be sent the grids' orders (cell_sort.wgsl): `rows` holds
// the sources in the order of their rows, relative to the grid origin. A pass whose
// sources are sent gets them in grid order in `sorted`, with the cell starts
// (pp.sort = 0), its rows its grid slots.

// Source row s, read from the member's mesh assignment and moved from the assignment's
// frame to the grid's.
fn sort_position(s: u32) -> vec3<f32> {
    let src = mesh_sources[pp.src_from + s - me.first];
    rows[s] = Body(src.pos + pp.shift, src.mass);
    return rows[s].pos;
}

fn place(s: u32, slot: u32) {
    sorted[slot] = rows[s];
}

// The targets of the members whose targets are among their sources: target j is
// source row j (all_rows) or index[rows_at + j], its own mass that source's.
@compute @workgroup_size(WORKGROUP)
fn gather_targets(inv: Invocation) {
    let t = thread_index(inv);
    if t >= batch.rows { return; }
    let j = enter(t);
    var s = me.first + j;
    if pp.all_rows == 0u {
        if pp.rows_at == NO_ROW { return; }
        s = me.first + index[pp.rows_at + j];
    }
    var b: Body;
    if pp.sort != 0u {
        b = rows[s];
    } else {
        b = sorted[s];
    }
    targets[t] = PpTarget(b.pos, b.mass);
}

// Whether the member's target j takes the pair sum: its bit in the mask where the
// member sent one, else j < n_pair.
fn takes_pairs(j: u32) -> bool {
    if pp.mask_at == NO_ROW {
        return j < pp.n_pair;
    }
    return ((index[pp.mask_at + j / 32u] >> (j % 32u)) & 1u) != 0u;
}

// Adds a target's pair count to its member's, a 64-bit integer in two words (low, high)
// with an explicit carry: integer sums do not depend on the order the threads run in.
fn count_pairs(member: u32, count: u32) {
    let old = atomicAdd(&pairs[2u * member], count);
    if old + count < old {
        atomicAdd(&pairs[2u * member + 1u], 1u);
    }
}

// The pair correction at target t (where it takes the pair sum, `takes_pairs`), and the
// member's mesh field there where it sent one (with_mesh).
@compute @workgroup_size(WORKGROUP)
fn short_range(inv: Invocation) {
    let t = thread_index(inv);
    if t >= batch.rows { return; }
    let member = member_at(t, true);
    become_member(member);
    let x = targets[t].pos;
    var acc = vec3<f32>(0.0);
    var phi = 0.0;
    var count = 0u;
    if takes_pairs(t - me.first_row) {
        var coincident = 0.0;
        var nb = walk_within(x, sqrt(pp.range2));
        while walk_next(&nb) {
            let k = nb.k;
            let dx = separation(x, sorted[k].pos);
            let r2 = dot(dx, dx);
            let m = sorted[k].mass;
            if r2 > 0.0 && r2 < pp.range2 {
                let v = correction(r2);
                acc -= dx * (m * v.x);
                phi += m * v.y;
                count++;
            } else if r2 == 0.0 {
                coincident += m;
            }
        }
        // the sources at r = 0, less the target itself, add the correction's potential
        // there
        let others = coincident - targets[t].self_mass;
        if others > 0.0 {
            phi += others * table[0].y * (pp.inv_eps - pp.inv_a);
        }
    }
    if pp.with_mesh != 0u {
        let f = mesh_field_at(x + pp.to_mesh);
        acc += f.xyz;
        phi += f.w;
    }
    // where the host reads the accelerations only summed, the gas's hydro acceleration
    // is added here and not sent back apart: target t is source row j (all_rows), and
    // the first hydro_rows source rows are the member's gas rows
    if pp.hydro_from != NO_ROW {
        let j = t - me.first_row;
        if j < pp.hydro_rows {
            acc += hydro_force[pp.hydro_from + j].acc * pp.inv_g;
        }
    }
    field[t] = PpField(acc, phi);
    count_pairs(member, count);
}
