// Density and smoothing length (thesis eq. 1.6 and HYDRA's h rule), then the reverse
// neighbour lists the force pass needs: the WGSL copy of CpuBackend::density
// (src/backend/cpu.rs) and SmoothingLengthRule (src/sph/density.rs).
// Prepended: common.wgsl, kernel.wgsl, grid.wgsl, smoothing_length.wgsl. One thread per
// gas particle, in grid order.

@group(0) @binding(4) var<storage, read> vel_u: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> h_old: array<f32>;
// (h, rho, P, c) per particle
@group(0) @binding(6) var<storage, read_write> state: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> n_nb: array<u32>;
@group(0) @binding(8) var<storage, read_write> rev_count: array<atomic<u32>>;
@group(0) @binding(9) var<storage, read> rev_start: array<u32>;
@group(0) @binding(10) var<storage, read_write> rev_cursor: array<atomic<u32>>;
@group(0) @binding(11) var<storage, read_write> rev: array<u32>;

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
    let found = smoothing_length(s, x, h_old[s], grid.n - 1u);
    let h = found.h;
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
    var nb = walk_within(x, reach);
    while walk_next(&nb) {
        let k = nb.k;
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
