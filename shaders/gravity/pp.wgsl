// Short-range pair gravity, the PP of P3M: the S2 force of softening eps minus the mesh's
// reference S2(a_mesh), for pairs closer than max(eps, a_mesh); the WGSL copy of
// pp::short_range and PpTable::at (src/gravity/pp.rs). Prepended: neighbours.wgsl.
// The S2 forms are tabulated in r^2 for both eps and a_mesh: their polynomials lose
// ~1e-5 to cancellation in f32 near u = 2, the tables (built in f64) do not.

// `pp` holds the Pp; `table`, from the member's first_extra, the (F/r, phi) of S2(eps)
// at entries 0..=table_len, then of S2(a_mesh). The targets of a batch's members lie
// one after another, each member's sources on its own grid.

fn lookup(first: u32, x: f32, inv_dx: f32) -> vec2<f32> {
    let s = x * inv_dx;
    let k = min(u32(s), pp.table_len - 1u);
    let t = s - f32(k);
    let v0 = table[me.first_extra + first + k];
    let v1 = table[me.first_extra + first + k + 1u];
    return v0 + t * (v1 - v0);
}

// (F/r, phi) of the correction at r^2 = x, 0 < x < range^2.
fn correction(x: f32) -> vec2<f32> {
    let r = sqrt(x);
    var v: vec2<f32>;
    if x < pp.eps2 {
        v = lookup(0u, x, pp.inv_dx_eps);
    } else {
        let inv = 1.0 / r;
        v = vec2<f32>(inv * inv * inv, -inv);
    }
    if x < pp.a2 {
        v -= lookup(pp.table_len + 1u, x, pp.inv_dx_a);
    } else {
        // beyond a_mesh the reference is Newtonian too
        let inv = 1.0 / r;
        v -= vec2<f32>(inv * inv * inv, -inv);
    }
    return v;
}

@compute @workgroup_size(WORKGROUP)
fn short_range(inv: Invocation) {
    let t = thread_index(inv);
    if t >= batch.rows { return; }
    enter(t);
    let x = targets[t].pos;
    var acc = vec3<f32>(0.0);
    var phi = 0.0;
    var count = 0u;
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
    // the sources at r = 0, less the target itself, add the correction's potential there
    let others = coincident - targets[t].self_mass;
    if others > 0.0 {
        let t0 = me.first_extra;
        phi += others * (table[t0].y - table[t0 + pp.table_len + 1u].y);
    }
    field[t] = PpField(acc, phi);
    pairs[t] = count;
}
