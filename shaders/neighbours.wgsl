// The neighbour grid as the device sees it: the WGSL copy of CellGrid's range query
// (src/neighbours.rs). Particles are sorted by cell; `sorted[k]` is the k-th (a Body),
// cell c of the current member owns k in cell_start[first_cell + c]..[first_cell + c + 1]
// (slots counted over all the batch's members); `grid` holds its Grid. Positions
// are relative to the grid origin, so f32 keeps the separations of near neighbours to
// ~1e-7 relative. Needs the bindings `grid`, `cell_start` and `sorted`.

// x_a - x_b, by the minimum image in a periodic box (Domain::separation).
fn separation(a: vec3<f32>, b: vec3<f32>) -> vec3<f32> {
    let d = a - b;
    if grid.periodic != 0u {
        return d - grid.box_size * round(d / grid.box_size);
    }
    return d;
}

fn wrap_position(x: vec3<f32>) -> vec3<f32> {
    if grid.periodic != 0u {
        var w = x - grid.box_size * floor(x / grid.box_size);
        w = select(w, vec3<f32>(0.0), w >= grid.box_size);
        return w;
    }
    return x;
}

fn cell_coords(x: vec3<f32>) -> vec3<i32> {
    let r = wrap_position(x) / grid.cell;
    return clamp(vec3<i32>(floor(r)), vec3<i32>(0), grid.dims - vec3<i32>(1));
}

// Cells to visit around x for a query of `radius`: lo..=hi per axis, as offsets that
// `cell_index` wraps (periodic) or a clamped range (isolated).
struct SearchBox {
    lo: vec3<i32>,
    hi: vec3<i32>,
}

fn search_box(x: vec3<f32>, radius: f32) -> SearchBox {
    let c = cell_coords(x);
    let reach = vec3<i32>(ceil(vec3<f32>(radius) / grid.cell));
    var b: SearchBox;
    if grid.periodic != 0u {
        let all = 2 * reach + vec3<i32>(1) >= grid.dims;
        b.lo = select(c - reach, vec3<i32>(0), all);
        b.hi = select(c + reach, grid.dims - vec3<i32>(1), all);
    } else {
        b.lo = max(c - reach, vec3<i32>(0));
        b.hi = min(c + reach, grid.dims - vec3<i32>(1));
    }
    return b;
}

fn cell_index(ix: i32, iy: i32, iz: i32) -> u32 {
    let d = grid.dims;
    let w = (vec3<i32>(ix, iy, iz) % d + d) % d;
    return u32((w.x * d.y + w.y) * d.z + w.z);
}

// The candidates of CellGrid::for_each_within (src/neighbours.rs): every member of the
// cells of `search_box(x, radius)`, cells in x-, then y-, then z-order, members in grid
// order. WGSL has no closures, so the CPU's callback body becomes the body of
//     var nb = walk_within(x, radius);
//     while walk_next(&nb) { let k = nb.k; ... }
struct Walk {
    lo: vec3<i32>,
    // cells per axis
    span: vec3<i32>,
    // ordinal of the next cell to open
    cell: i32,
    // the current candidate, the next one and the end of the open cell's members
    k: u32,
    next: u32,
    end: u32,
}

fn walk_within(x: vec3<f32>, radius: f32) -> Walk {
    let b = search_box(x, radius);
    return Walk(b.lo, b.hi - b.lo + vec3<i32>(1), 0, 0u, 0u, 0u);
}

// Moves to the next candidate (in `k`); false when every cell is done.
fn walk_next(w: ptr<function, Walk>) -> bool {
    let sp = (*w).span;
    while (*w).next >= (*w).end {
        if (*w).cell >= sp.x * sp.y * sp.z {
            return false;
        }
        let q = (*w).cell;
        let o = (*w).lo + vec3<i32>(q / (sp.y * sp.z), (q / sp.z) % sp.y, q % sp.z);
        let c = cell_index(o.x, o.y, o.z);
        (*w).next = cell_start[me.first_cell + c];
        (*w).end = cell_start[me.first_cell + c + 1u];
        (*w).cell++;
    }
    (*w).k = (*w).next;
    (*w).next++;
    return true;
}
