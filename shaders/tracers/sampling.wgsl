// The tracer pass: h and the gas density at each tracer, the gas fields interpolated
// there (thesis eqs. 2.4-2.5) and, for active tracers, the pairwise SPH force from the
// gas with the viscosity scaled by q_ij: the WGSL copy of TracerSample
// (src/tracers/sampling.rs) as CpuBackend::tracers (src/backend/cpu/mod.rs) drives it.
// Tracers are not on the grid, so no gas sum ever sees them.
// Prepended: kernel.wgsl, neighbours.wgsl, smoothing_length.wgsl, eos.wgsl,
// viscosity.wgsl and the pair term of force.wgsl. One thread per tracer (the tracers of
// every member of a batch one after another, each over its own member's gas); `tr`
// holds the Tracers, `gas_acc_dudt` the gas's total acceleration and du/dt by row.

@compute @workgroup_size(WORKGROUP)
fn tracer_pass(inv: Invocation) {
    let t = thread_index(inv);
    if t >= batch.rows { return; }
    enter(t);
    let x = tracer_pos_h[t].pos;
    let v_t = tracer_vel_u[t].vel;
    let found = smoothing_length(NO_SELF, x, tracer_pos_h[t].h, grid.n);
    let h = found.h;
    // the gas density at the tracer; its own mass is not counted
    let rho = found.rho;
    let p = pressure(sph.gamma, rho, tracer_vel_u[t].u);
    let c = sound_speed(sph.gamma, rho, p);
    let tracer = SphParticle(0.0, v_t, h, rho, p, c);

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
            let dx = separation(x, sorted[near.k].pos);
            if dot(dx, dx) < reach * reach {
                h_max = max(h_max, state[near.k].h);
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
        let dx = separation(x, sorted[k].pos);
        let r2 = dot(dx, dx);
        let sj = state[k];
        let own_j = SUPPORT * sj.h;
        if r2 >= reach * reach || (r2 >= own * own && r2 >= own_j * own_j) {
            continue;
        }
        let r = sqrt(r2);
        let m_j = sorted[k].mass;
        // eqs. (2.4)-(2.5): sum_b m_b X_b / rho_b W(r, h_t)
        let f = m_j / sj.density * kernel_w(r, h);
        vel_s += vel_u[k].vel * f;
        u_s += vel_u[k].u * f;
        acc_s += gas_acc_dudt[row_of[k]].acc * f;
        dudt_s += gas_acc_dudt[row_of[k]].dudt * f;
        norm += f;
        if tr.is_active == 0u {
            continue;
        }
        // hydro_pair (force.wgsl) with the viscosity scaled by q_ij
        let gas = SphParticle(m_j, vel_u[k].vel, sj.h, sj.density, sj.pressure, sj.sound_speed);
        let pair = hydro_pair(tracer, gas, dx, r2, tr.viscosity);
        acc += pair.acc_pressure + pair.acc_viscous;
        acc_visc += pair.acc_viscous;
        dudt += pair.dudt;
        mu_max = max(mu_max, -pair.mu);
    }
    tracer_out[t] = TracerResult(
        h, rho, p, c,
        acc, dudt,
        vel_s, u_s,
        acc_s, dudt_s,
        found.count, mu_max, norm, 0u,
        acc_visc, 0u,
    );
}
