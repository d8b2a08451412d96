// A counting sort of each member's rows into the cells of its own grid, as
// CellGrid::build's (src/neighbours.rs) in f32, shared by the gas's grid
// (sph/density.wgsl) and the pair grid (gravity/pp.wgsl): count_cells, the prefix sum of
// the counts over every member's cells (scan.wgsl, its names prefixed cell_), then
// scatter_cells, then each cell's rows placed in the order of their rows (sort_cells),
// so a grid does not depend on the order the threads run in and a member's grid is that
// of its solo run. Rows and slots number batch.n and cells batch.cells, all members
// together; each member's cells are the cell_start entries from its first_cell, and its
// rows and slots the same range from its first.
//
// Prepended: neighbours.wgsl. Needs the bindings cell_start, cell_of, cell_count and
// scattered; the family defines sort_position(s), row s's position in its grid's frame
// (its member current), and place(s, slot), which puts row s in grid slot `slot`.

fn cell_scan_len() -> u32 {
    return batch.cells;
}

fn cell_scan_count(i: u32) -> u32 {
    return atomicLoad(&cell_count[i]);
}

fn cell_scan_start(i: u32) -> u32 {
    return cell_start[i];
}

fn set_cell_scan_start(i: u32, v: u32) {
    cell_start[i] = v;
}

// Row s counted in its cell.
@compute @workgroup_size(WORKGROUP)
fn count_cells(inv: Invocation) {
    let s = thread_index(inv);
    if s >= batch.n { return; }
    enter_slot(s);
    let c = cell_coords(sort_position(s));
    let cell = me.first_cell + cell_index(c.x, c.y, c.z);
    cell_of[s] = cell;
    atomicAdd(&cell_count[cell], 1u);
}

// Each row to a place in its cell, in whatever order the threads come; the counts run
// down to 0 as the places are taken.
@compute @workgroup_size(WORKGROUP)
fn scatter_cells(inv: Invocation) {
    let s = thread_index(inv);
    if s >= batch.n { return; }
    let cell = cell_of[s];
    scattered[cell_start[cell] + atomicSub(&cell_count[cell], 1u) - 1u] = s;
}

// Each row into its grid slot: its cell's first, plus the rows of the cell before its
// own.
@compute @workgroup_size(WORKGROUP)
fn sort_cells(inv: Invocation) {
    let s = thread_index(inv);
    if s >= batch.n { return; }
    let cell = cell_of[s];
    let first = cell_start[cell];
    var rank = 0u;
    for (var k = first; k < cell_start[cell + 1u]; k++) {
        rank += select(0u, 1u, scattered[k] < s);
    }
    place(s, first + rank);
}
