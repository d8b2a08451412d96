// Pressure force, Monaghan viscosity, du/dt and the signal speed for the timestep: the
// WGSL copy of CpuBackend::hydro_forces (src/backend/cpu.rs), hydro_pair
// (kernel.wgsl). Prepended: common.wgsl, kernel.wgsl, grid.wgsl. One thread per gas particle.

@group(0) @binding(4) var<storage, read> vel_u: array<vec4<f32>>;
// (h, rho, P, c) per particle, from the density pass
@group(0) @binding(5) var<storage, read> state: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read> rev_start: array<u32>;
@group(0) @binding(7) var<storage, read> rev: array<u32>;
// (dv/dt, du/dt) and (its viscous part, max(-mu_ij)) per particle
@group(0) @binding(8) var<storage, read_write> acc_dudt: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read_write> visc_mu: array<vec4<f32>>;

struct Sums {
    acc: vec3<f32>,
    acc_visc: vec3<f32>,
    dudt: f32,
    mu_max: f32,
}

// One gas particle's state, in grid order.
fn particle(i: u32) -> SphParticle {
    let s = state[i];
    return SphParticle(sorted[i].w, vel_u[i].xyz, s.x, s.y, s.z, s.w);
}

fn add_pair(i: u32, j: u32, dx: vec3<f32>, r2: f32, sums: ptr<function, Sums>) {
    let pair = hydro_pair(particle(i), particle(j), dx, r2, sph.alpha, sph.beta);
    (*sums).acc += pair.acc_pressure + pair.acc_viscous;
    (*sums).acc_visc += pair.acc_viscous;
    (*sums).dudt += pair.dudt;
    (*sums).mu_max = max((*sums).mu_max, -pair.mu);
}

@compute @workgroup_size(WORKGROUP)
fn hydro_forces(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let i = thread_index(gid, nwg);
    if i >= grid.n {
        return;
    }
    let x = sorted[i].xyz;
    let reach = SUPPORT * state[i].x;
    var sums = Sums(vec3<f32>(0.0), vec3<f32>(0.0), 0.0, 0.0);
    // the pairs within 2h_i, in grid order
    var nb = walk_within(x, reach);
    while walk_next(&nb) {
        let k = nb.k;
        let dx = separation(x, sorted[k].xyz);
        let r2 = dot(dx, dx);
        if k != i && r2 < reach * reach {
            add_pair(i, k, dx, r2, &sums);
        }
    }
    // the pairs only j's kernel reaches, by index
    for (var a = rev_start[i]; a < rev_start[i + 1u]; a++) {
        let j = rev[a];
        let dx = separation(x, sorted[j].xyz);
        add_pair(i, j, dx, dot(dx, dx), &sums);
    }
    acc_dudt[i] = vec4<f32>(sums.acc, sums.dudt);
    visc_mu[i] = vec4<f32>(sums.acc_visc, sums.mu_max);
}
