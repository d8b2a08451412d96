// Density and smoothing length (thesis eq. 1.6 and HYDRA's h rule), then the reverse
// neighbour lists the force pass needs: the WGSL copy of CpuBackend::density
// (src/backend/cpu.rs) and SmoothingLengthRule (src/sph/density.rs).
// Prepended: common.wgsl, kernel.wgsl, grid.wgsl. One thread per gas particle, in grid order.

// smallest squared distances kept while choosing h: n_neighbours + 1 of them
const MAX_KEPT: u32 = 64u;

@group(0) @binding(4) var<storage, read> vel_u: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> h_old: array<f32>;
// (h, rho, P, c) per particle
@group(0) @binding(6) var<storage, read_write> state: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> n_nb: array<u32>;
@group(0) @binding(8) var<storage, read_write> rev_count: array<atomic<u32>>;
@group(0) @binding(9) var<storage, read> rev_start: array<u32>;
@group(0) @binding(10) var<storage, read_write> rev_cursor: array<atomic<u32>>;
@group(0) @binding(11) var<storage, read_write> rev: array<u32>;

// Neighbours of s (itself excluded) closer than radius, and rho_s for smoothing length
// h (thesis eq. 1.6), which is the density when the rule keeps h and radius = 2h.
struct Gathered {
    count: u32,
    rho: f32,
}

fn gather(s: u32, x: vec3<f32>, radius: f32, h: f32) -> Gathered {
    let r2max = radius * radius;
    let b = search_box(x, radius);
    var g = Gathered(0u, sorted[s].w * kernel_w(0.0, h));
    for (var ix = b.lo.x; ix <= b.hi.x; ix++) {
        for (var iy = b.lo.y; iy <= b.hi.y; iy++) {
            for (var iz = b.lo.z; iz <= b.hi.z; iz++) {
                let c = cell_index(ix, iy, iz);
                for (var k = cell_start[c]; k < cell_start[c + 1u]; k++) {
                    let dx = separation(x, sorted[k].xyz);
                    let r2 = dot(dx, dx);
                    if k != s && r2 < r2max {
                        g.count++;
                        g.rho += sorted[k].w * kernel_w(sqrt(r2), h);
                    }
                }
            }
        }
    }
    return g;
}

// h from the N-th and (N+1)-th nearest neighbours within radius
// (SmoothingLengthRule::from_r2); `count` is how many lie within radius.
fn h_from_nearest(s: u32, x: vec3<f32>, radius: f32, count: u32) -> f32 {
    var kept: array<f32, MAX_KEPT>;
    let n = sph.n_neighbours;
    let cap = min(count, n + 1u);
    var len = 0u;
    let r2max = radius * radius;
    let b = search_box(x, radius);
    for (var ix = b.lo.x; ix <= b.hi.x; ix++) {
        for (var iy = b.lo.y; iy <= b.hi.y; iy++) {
            for (var iz = b.lo.z; iz <= b.hi.z; iz++) {
                let c = cell_index(ix, iy, iz);
                for (var k = cell_start[c]; k < cell_start[c + 1u]; k++) {
                    let dx = separation(x, sorted[k].xyz);
                    let r2 = dot(dx, dx);
                    if k == s || r2 >= r2max || (len == cap && r2 >= kept[cap - 1u]) {
                        continue;
                    }
                    // insertion into the sorted list of the cap smallest
                    var at = min(len, cap - 1u);
                    while at > 0u && kept[at - 1u] > r2 {
                        kept[at] = kept[at - 1u];
                        at--;
                    }
                    kept[at] = r2;
                    len = min(len + 1u, cap);
                }
            }
        }
    }
    var h: f32;
    if count > n {
        h = 0.5 * (sqrt(kept[n - 1u]) + sqrt(kept[n])) / SUPPORT;
    } else if len > 0u {
        // everything in the set fits inside the kernel
        h = 1.01 * sqrt(kept[len - 1u]) / SUPPORT;
    } else {
        h = 0.0;
    }
    return max(h, sph.h_min);
}

@compute @workgroup_size(WORKGROUP)
fn density(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let s = thread_index(gid, nwg);
    if s >= grid.n {
        return;
    }
    let x = sorted[s].xyz;
    let h0 = h_old[s];
    let n = sph.n_neighbours;
    var radius = select(sph.start_radius, SUPPORT * h0, h0 > 0.0);
    var first = true;
    var h: f32;
    var found: Gathered;
    var have_density = false;
    loop {
        let r = min(radius, sph.max_radius);
        // the first gather, with the old h, gives the density too if the rule keeps h
        found = gather(s, x, r, select(0.5 * r, h0, h0 > 0.0));
        if h0 > 0.0 && first && u32(abs(i32(found.count) - i32(n))) <= sph.tolerance {
            h = max(h0, sph.h_min);
            have_density = h == h0 && r == radius;
            break;
        }
        if found.count > n || radius >= sph.max_radius || found.count + 1u == grid.n {
            h = h_from_nearest(s, x, r, found.count);
            break;
        }
        radius *= 1.5;
        first = false;
    }
    if !have_density {
        found = gather(s, x, SUPPORT * h, h);
    }
    let rho = found.rho;
    let count = found.count;
    // gamma-law equation of state (src/sph/eos.rs)
    let pressure = (sph.gamma - 1.0) * rho * vel_u[s].w;
    let sound_speed = select(0.0, sqrt(max(sph.gamma * pressure / rho, 0.0)), rho > 0.0);
    state[s] = vec4<f32>(h, rho, pressure, sound_speed);
    n_nb[s] = count;
}

// The reverse lists: i belongs to rev(k) when k lies within 2h_i of i but i lies outside
// 2h_k, so that the force pass sees every pair closer than 2 max(h_i, h_k) exactly once.
// The counts and slots use integer atomics; `rev_sort` then orders each list by index,
// so the sums stay independent of scheduling.
@compute @workgroup_size(WORKGROUP)
fn rev_count_pass(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let s = thread_index(gid, nwg);
    if s >= grid.n {
        return;
    }
    visit_reverse(s, false);
}

@compute @workgroup_size(WORKGROUP)
fn rev_fill_pass(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let s = thread_index(gid, nwg);
    if s >= grid.n {
        return;
    }
    visit_reverse(s, true);
}

fn visit_reverse(s: u32, fill: bool) {
    let x = sorted[s].xyz;
    let reach = SUPPORT * state[s].x;
    let b = search_box(x, reach);
    for (var ix = b.lo.x; ix <= b.hi.x; ix++) {
        for (var iy = b.lo.y; iy <= b.hi.y; iy++) {
            for (var iz = b.lo.z; iz <= b.hi.z; iz++) {
                let c = cell_index(ix, iy, iz);
                for (var k = cell_start[c]; k < cell_start[c + 1u]; k++) {
                    let dx = separation(sorted[k].xyz, x);
                    let r2 = dot(dx, dx);
                    let reach_k = SUPPORT * state[k].x;
                    if k != s && r2 < reach * reach && r2 >= reach_k * reach_k {
                        if fill {
                            let slot = atomicAdd(&rev_cursor[k], 1u);
                            rev[rev_start[k] + slot] = s;
                        } else {
                            atomicAdd(&rev_count[k], 1u);
                        }
                    }
                }
            }
        }
    }
}

@compute @workgroup_size(WORKGROUP)
fn rev_sort(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let s = thread_index(gid, nwg);
    if s >= grid.n {
        return;
    }
    let lo = rev_start[s];
    let hi = rev_start[s + 1u];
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
