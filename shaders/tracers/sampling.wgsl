// The tracer pass: h and the gas density at each tracer, the gas fields interpolated
// there (thesis eqs. 2.4-2.5) and, for active tracers, the pairwise SPH force from the
// gas with the viscosity scaled by q_ij: the WGSL copy of CpuBackend::tracers
// (src/backend/cpu.rs). Tracers are not on the grid, so no gas sum ever sees them.
// Prepended: common.wgsl, kernel.wgsl, grid.wgsl, smoothing_length.wgsl. One thread
// per tracer.

struct Tracers {
    n: u32,
    // 1: add the pairwise force (active tracers)
    is_active: u32,
    // alpha q_ij, beta q_ij
    alpha: f32,
    beta: f32,
}

// the gas, in grid order
@group(0) @binding(4) var<storage, read> vel_u: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> state: array<vec4<f32>>;
// total acceleration and du/dt of the gas
@group(0) @binding(6) var<storage, read> gas_acc_dudt: array<vec4<f32>>;
@group(0) @binding(7) var<uniform> tr: Tracers;
// (x, y, z relative to the grid origin, previous h) and (v, u) of each tracer
@group(0) @binding(8) var<storage, read> tracer_pos_h: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read> tracer_vel_u: array<vec4<f32>>;
// per tracer, 6 rows: (h, rho, P, c), (SPH acc, du/dt), (interpolated v, u),
// (interpolated a, du/dt), (neighbour count, mu_max, Shepard normaliser, 0), (viscous
// part of the SPH acc, 0)
@group(0) @binding(10) var<storage, read_write> tracer_out: array<vec4<f32>>;

@compute @workgroup_size(WORKGROUP)
fn tracer_pass(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let t = thread_index(gid, nwg);
    if t >= tr.n {
        return;
    }
    let x = tracer_pos_h[t].xyz;
    let v_t = tracer_vel_u[t].xyz;
    let found = smoothing_length(NO_SELF, x, tracer_pos_h[t].w, grid.n);
    let h = found.h;
    // the gas density at the tracer; its own mass is not counted
    let rho = found.rho;
    let pressure = (sph.gamma - 1.0) * rho * tracer_vel_u[t].w;
    let sound_speed = select(0.0, sqrt(max(sph.gamma * pressure / rho, 0.0)), rho > 0.0);
    let tracer = SphParticle(0.0, v_t, h, rho, pressure, sound_speed);

    var vel_s = vec3<f32>(0.0);
    var u_s = 0.0;
    var acc_s = vec3<f32>(0.0);
    var dudt_s = 0.0;
    var norm = 0.0;
    var acc = vec3<f32>(0.0);
    var dudt = 0.0;
    var mu_max = 0.0;
    var acc_visc = vec3<f32>(0.0);
    // every gas particle within 2 max(h_t, h_j), as a gas pair would have it: widen the
    // reach to twice the largest h it holds until that is stable
    var reach = SUPPORT * h;
    loop {
        var h_max = 0.0;
        var near = walk_within(x, reach);
        while walk_next(&near) {
            let dx = separation(x, sorted[near.k].xyz);
            if dot(dx, dx) < reach * reach {
                h_max = max(h_max, state[near.k].x);
            }
        }
        if SUPPORT * h_max <= reach {
            break;
        }
        reach = SUPPORT * h_max;
    }
    let own = SUPPORT * h;
    var nb = walk_within(x, reach);
    while walk_next(&nb) {
        let k = nb.k;
        let dx = separation(x, sorted[k].xyz);
        let r2 = dot(dx, dx);
        let sj = state[k];
        let own_j = SUPPORT * sj.x;
        if r2 >= reach * reach || (r2 >= own * own && r2 >= own_j * own_j) {
            continue;
        }
        let r = sqrt(r2);
        let m_j = sorted[k].w;
        // eqs. (2.4)-(2.5): sum_b m_b X_b / rho_b W(r, h_t)
        let f = m_j / sj.y * kernel_w(r, h);
        vel_s += vel_u[k].xyz * f;
        u_s += vel_u[k].w * f;
        acc_s += gas_acc_dudt[k].xyz * f;
        dudt_s += gas_acc_dudt[k].w * f;
        norm += f;
        if tr.is_active == 0u {
            continue;
        }
        // hydro_pair (kernel.wgsl) with the viscosity scaled by q_ij
        let gas = SphParticle(m_j, vel_u[k].xyz, sj.x, sj.y, sj.z, sj.w);
        let pair = hydro_pair(tracer, gas, dx, r2, tr.alpha, tr.beta);
        acc += pair.acc_pressure + pair.acc_viscous;
        acc_visc += pair.acc_viscous;
        dudt += pair.dudt;
        mu_max = max(mu_max, -pair.mu);
    }
    let o = 6u * t;
    tracer_out[o] = vec4<f32>(h, rho, pressure, sound_speed);
    tracer_out[o + 1u] = vec4<f32>(acc, dudt);
    tracer_out[o + 2u] = vec4<f32>(vel_s, u_s);
    tracer_out[o + 3u] = vec4<f32>(acc_s, dudt_s);
    tracer_out[o + 4u] = vec4<f32>(f32(found.count), mu_max, norm, 0.0);
    tracer_out[o + 5u] = vec4<f32>(acc_visc, 0.0);
}
