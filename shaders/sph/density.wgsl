// Density and smoothing length (thesis eq. 1.6 and HYDRA's h rule), then the reverse
// neighbour lists the force pass needs: the WGSL copy of density_sum (src/sph/density.rs)
// as CpuBackend::density (src/backend/cpu/mod.rs) drives it.
// Prepended: kernel.wgsl, neighbours.wgsl, smoothing_length.wgsl, eos.wgsl; appended:
// scan.wgsl, cell_sort.wgsl and its scan. The gas comes by row (the host's order of its
// gas particles): positions, masses, velocities and u in `gas_pos`, `gas_mass`,
// `gas_vel_u`, and h and density in `gas_h` and `gas_rho`, which each pass leaves
// holding those it found (a hierarchical pass reads the inactive rows' there). The pass
// first sorts the rows into the grid (cell_sort.wgsl), recording the row of each slot
// (`row_of`); the other kernels run one thread per gas particle in grid order, and
// results by row go to `row_of[s]`. The gas of every member of a batch lies in one set
// of rows and slots, each member's in its own grid order; the reverse lists and the
// scans run over all of them at once (their counts and offsets are integers, so each
// member's lists are those of its solo run, shifted).

fn gas_position(r: u32) -> vec3<f32> {
    return vec3<f32>(gas_pos[3u * r], gas_pos[3u * r + 1u], gas_pos[3u * r + 2u]);
}

// The grid sort's row position and placement (cell_sort.wgsl): the row's gas into its
// slot in grid order, and the row of the slot.
fn sort_position(r: u32) -> vec3<f32> {
    return gas_position(r);
}

fn place(r: u32, s: u32) {
    sorted[s] = Body(gas_position(r), gas_mass[r]);
    vel_u[s] = gas_vel_u[r];
    row_of[s] = r;
}

@compute @workgroup_size(WORKGROUP)
fn density(inv: Invocation) {
    let s = gas_slot(thread_index(inv));
    if s == NO_ROW { return; }
    let x = sorted[s].pos;
    let r = row_of[s];
    let found = smoothing_length(s, x, gas_h[r], grid.n - 1u);
    let h = found.h;
    let rho = found.rho;
    let p = pressure(sph.gamma, rho, vel_u[s].u);
    state[s] = SphState(h, rho, p, sound_speed(sph.gamma, rho, p));
    gas_h[r] = h;
    gas_rho[r] = rho;
    gas_out[r] = GasOut(h, rho);
    gas_count[r] = found.count;
}

// The reverse lists: i belongs to rev(k) when k lies within 2h_i of i but i lies outside
// 2h_k, so that the force pass sees every pair closer than 2 max(h_i, h_k) exactly once.
// The counts and slots use integer atomics; the scan turns the counts into offsets and
// `rev_sort` orders each list by index, so the sums stay independent of scheduling.
@compute @workgroup_size(WORKGROUP)
fn rev_count_pass(inv: Invocation) {
    let s = gas_slot(thread_index(inv));
    if s == NO_ROW { return; }
    visit_reverse(s, false);
}

// rev_start = the exclusive prefix sum of rev_count (n + 1 offsets, n = batch.n), by
// scan.wgsl; its chunk totals are kept after the n + 1 offsets.
fn scan_len() -> u32 {
    return batch.n;
}

fn scan_count(i: u32) -> u32 {
    return atomicLoad(&rev_count[i]);
}

fn scan_start(i: u32) -> u32 {
    return rev_start[i];
}

fn set_scan_start(i: u32, v: u32) {
    rev_start[i] = v;
}

@compute @workgroup_size(WORKGROUP)
fn rev_fill_pass(inv: Invocation) {
    let s = gas_slot(thread_index(inv));
    if s == NO_ROW { return; }
    visit_reverse(s, true);
}

fn visit_reverse(s: u32, fill: bool) {
    let x = sorted[s].pos;
    let reach = SUPPORT * state[s].h;
    var nb = walk_within(x, reach);
    while walk_next(&nb) {
        let k = nb.k;
        let dx = separation(sorted[k].pos, x);
        let r2 = dot(dx, dx);
        let reach_k = SUPPORT * state[k].h;
        if k != s && r2 < reach * reach && r2 >= reach_k * reach_k {
            if fill {
                // the host sizes `rev` from earlier steps: an entry past its end is
                // dropped, and the host, seeing the total, grows it and fills again
                let at = rev_start[k] + atomicAdd(&rev_cursor[k], 1u);
                if at < arrayLength(&rev) { rev[at] = s; }
            } else {
                atomicAdd(&rev_count[k], 1u);
            }
        }
    }
}

@compute @workgroup_size(WORKGROUP)
fn rev_sort(inv: Invocation) {
    let s = gas_slot(thread_index(inv));
    if s == NO_ROW { return; }
    let lo = rev_start[s];
    let hi = rev_start[s + 1u];
    // a list cut short by `rev_fill_pass` is filled again
    if hi > arrayLength(&rev) { return; }
    for (var a = lo + 1u; a < hi; a++) {
        let v = rev[a];
        var b = a;
        while b > lo && rev[b - 1u] > v {
            rev[b] = rev[b - 1u];
            b--;
        }
        rev[b] = v;
    }
}

// The density pass of a hierarchical step (CpuBackend::density_of). Here the reverse-list
// buffers hold the active set instead: rev_count a flag per gas slot (1: active, from
// its row's bit in `active_flags`, each member's words from its first_extra), rev_start
// its exclusive prefix sum by the scan above (rev_start[n]: how many are active), and
// rev the active slots in grid order, compacted by `compact_active`, so the threads of
// the active passes walk neighbouring cells side by side.
@compute @workgroup_size(WORKGROUP)
fn flag_active(inv: Invocation) {
    let s = thread_index(inv);
    if s >= batch.n { return; }
    enter_slot(s);
    let k = row_of[s] - me.first;
    let bit = (active_flags[me.first_extra + k / 32u] >> (k % 32u)) & 1u;
    atomicStore(&rev_count[s], bit);
}

@compute @workgroup_size(WORKGROUP)
fn compact_active(inv: Invocation) {
    let s = thread_index(inv);
    if s >= batch.n { return; }
    if atomicLoad(&rev_count[s]) != 0u {
        rev[rev_start[s]] = s;
    }
}

// A hierarchical pass starts every gas slot at its h and density as they stand (gas_h
// and gas_rho): the inactive keep them, density_active then replaces the active's.
@compute @workgroup_size(WORKGROUP)
fn keep_state(inv: Invocation) {
    let s = thread_index(inv);
    if s >= batch.n { return; }
    let r = row_of[s];
    state[s] = SphState(gas_h[r], gas_rho[r], 0.0, 0.0);
}

// h, density and neighbour count of the active gas over all the gas, sent back in the
// order of the active list with the row of each (`active_rows`).
@compute @workgroup_size(WORKGROUP)
fn density_active(inv: Invocation) {
    let t = thread_index(inv);
    if t >= rev_start[batch.n] { return; }
    let s = rev[t];
    enter_slot(s);
    let r = row_of[s];
    let found = smoothing_length(s, sorted[s].pos, gas_h[r], grid.n - 1u);
    gas_h[r] = found.h;
    gas_rho[r] = found.rho;
    state[s].h = found.h;
    state[s].density = found.rho;
    gas_out[t] = GasOut(found.h, found.rho);
    gas_count[t] = found.count;
    active_rows[t] = r;
}

// The largest h of each member's gas after density_active, as the bits of a positive
// f32 (which order as its value): the reach of its hydro force (force.wgsl,
// hydro_forces_after_density).
@compute @workgroup_size(WORKGROUP)
fn gas_h_max(inv: Invocation) {
    let s = thread_index(inv);
    if s >= batch.n { return; }
    atomicMax(&member_h_max[member_at(s, false)], bitcast<u32>(state[s].h));
}

// P and c of every gas particle from its density and current u (after density_active).
@compute @workgroup_size(WORKGROUP)
fn eos_all(inv: Invocation) {
    let s = thread_index(inv);
    if s >= batch.n { return; }
    enter_slot(s);
    let rho = state[s].density;
    let p = pressure(sph.gamma, rho, vel_u[s].u);
    state[s].pressure = p;
    state[s].sound_speed = sound_speed(sph.gamma, rho, p);
}
