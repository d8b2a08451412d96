// Pressure force, Monaghan viscosity, du/dt and the signal speed for the timestep: the
// WGSL copy of CpuBackend::hydro_forces (src/backend/cpu.rs), hydro_pair
// (src/sph/force.rs, thesis eq. 2.1) and Viscosity (src/sph/viscosity.rs, thesis eqs.
// 3.1-3.2). Prepended: common.wgsl, kernel.wgsl, grid.wgsl. One thread per gas particle.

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

// Pair term for i from j, dx = x_i - x_j, r2 = |dx|^2 (hydro_pair).
fn add_pair(i: u32, j: u32, dx: vec3<f32>, r2: f32, sums: ptr<function, Sums>) {
    let si = state[i];
    let sj = state[j];
    let r = sqrt(r2);
    // grad_i Wbar = dx ((1/r dW/dr)(h_i) + (1/r dW/dr)(h_j)) / 2
    let grad = dx * (0.5 * (grad_over_r(r, si.x) + grad_over_r(r, sj.x)));
    let dv = vel_u[i].xyz - vel_u[j].xyz;
    let h_bar = 0.5 * (si.x + sj.x);
    // mu_ij, eq. (3.2), for approaching pairs
    let v_dot_r = dot(dv, dx);
    var mu = 0.0;
    if v_dot_r < 0.0 {
        mu = h_bar * v_dot_r / (r2 + sph.nu2_factor * h_bar * h_bar);
    }
    // Pi_ij, eq. (3.1)
    var pi_ij = 0.0;
    if mu < 0.0 {
        let c_bar = 0.5 * (si.w + sj.w);
        let rho_bar = 0.5 * (si.y + sj.y);
        pi_ij = (-sph.alpha * mu * c_bar + sph.beta * mu * mu) / rho_bar;
    }
    let p_i = si.z / (si.y * si.y);
    let p_j = sj.z / (sj.y * sj.y);
    let m_j = sorted[j].w;
    (*sums).acc += grad * (-m_j * (p_i + p_j)) + grad * (-m_j * pi_ij);
    (*sums).acc_visc += grad * (-m_j * pi_ij);
    (*sums).dudt += m_j * (p_i + 0.5 * pi_ij) * dot(dv, grad);
    (*sums).mu_max = max((*sums).mu_max, -mu);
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
    let b = search_box(x, reach);
    for (var ix = b.lo.x; ix <= b.hi.x; ix++) {
        for (var iy = b.lo.y; iy <= b.hi.y; iy++) {
            for (var iz = b.lo.z; iz <= b.hi.z; iz++) {
                let c = cell_index(ix, iy, iz);
                for (var k = cell_start[c]; k < cell_start[c + 1u]; k++) {
                    let dx = separation(x, sorted[k].xyz);
                    let r2 = dot(dx, dx);
                    if k != i && r2 < reach * reach {
                        add_pair(i, k, dx, r2, &sums);
                    }
                }
            }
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
