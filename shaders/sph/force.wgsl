// The hydro force (thesis eq. 2.1): the pair term with Monaghan viscosity, du/dt and the
// signal speed (the WGSL copy of hydro_pair and SphParticle in src/sph/force.rs), then
// the force pass over the gas (CpuBackend::hydro_forces, src/backend/cpu/mod.rs).
// Prepended: kernel.wgsl, neighbours.wgsl, viscosity.wgsl. The tracer family takes only
// the part before the first entry point.

// What the pair sum needs of one particle (SphParticle).
struct SphParticle {
    mass: f32,
    vel: vec3<f32>,
    h: f32,
    density: f32,
    pressure: f32,
    sound_speed: f32,
}

// Contribution of j to particle i (HydroPair).
struct HydroPair {
    acc_pressure: vec3<f32>,
    acc_viscous: vec3<f32>,
    dudt: f32,
    // mu_ij (<= 0), for the Courant condition
    mu: f32,
}

// Pair term for i from j, dx = x_i - x_j, r2 = |dx|^2 > 0 (hydro_pair, thesis eq. 2.1),
// with the viscosity given (the gas's, or scaled by q_ij for tracers).
fn hydro_pair(pi: SphParticle, pj: SphParticle, dx: vec3<f32>, r2: f32, visc: Viscosity) -> HydroPair {
    let r = sqrt(r2);
    // grad_i Wbar = dx ((1/r dW/dr)(h_i) + (1/r dW/dr)(h_j)) / 2; one kernel call where
    // h_i = h_j, the same value bit for bit
    let g_i = grad_over_r(r, pi.h);
    var g_bar = g_i;
    if pi.h != pj.h {
        g_bar = 0.5 * (g_i + grad_over_r(r, pj.h));
    }
    let grad = dx * g_bar;
    let dv = pi.vel - pj.vel;
    let h_bar = 0.5 * (pi.h + pj.h);
    let mu = viscosity_mu(visc, h_bar, dot(dv, dx), r2);
    var pi_ij = 0.0;
    if mu < 0.0 {
        let c_bar = 0.5 * (pi.sound_speed + pj.sound_speed);
        let rho_bar = 0.5 * (pi.density + pj.density);
        pi_ij = viscosity_pi(visc, mu, c_bar, rho_bar);
    }
    let p_i = pi.pressure / (pi.density * pi.density);
    let p_j = pj.pressure / (pj.density * pj.density);
    return HydroPair(
        grad * (-pj.mass * (p_i + p_j)),
        grad * (-pj.mass * pi_ij),
        pj.mass * (p_i + 0.5 * pi_ij) * dot(dv, grad),
        mu,
    );
}

// The force pass, one thread per gas particle in grid order: the pairs within 2h_i, then
// those only j's kernel reaches (the reverse lists of density.wgsl); the sums by row.
@compute @workgroup_size(WORKGROUP)
fn hydro_forces(inv: Invocation) {
    let i = gas_slot(thread_index(inv));
    if i == NO_ROW { return; }
    let x = sorted[i].pos;
    let reach = SUPPORT * state[i].h;
    var sums = Sums(vec3<f32>(0.0), vec3<f32>(0.0), 0.0, 0.0);
    // the pairs within 2h_i, in grid order
    var nb = walk_within(x, reach);
    while walk_next(&nb) {
        let k = nb.k;
        let dx = separation(x, sorted[k].pos);
        let r2 = dot(dx, dx);
        if k != i && r2 < reach * reach {
            add_pair(i, k, dx, r2, &sums);
        }
    }
    // the pairs only j's kernel reaches, by index
    for (var a = rev_start[i]; a < rev_start[i + 1u]; a++) {
        let j = rev[a];
        let dx = separation(x, sorted[j].pos);
        add_pair(i, j, dx, dot(dx, dx), &sums);
    }
    store_sums(row_of[i], sums);
}

// The force pass of a hierarchical step (CpuBackend::hydro_forces_of), one thread per
// active gas particle (rev[a] its slot; density.wgsl): every gas j with
// r_ij < 2 max(h_i, h_j), j's h as it stands, found among the candidates within
// 2 max(h_i, h_max) in grid order. Thread t serves its member's r-th active slot,
// rev[first_extra + r], with the largest h the host sent; result t belongs to it.
@compute @workgroup_size(WORKGROUP)
fn hydro_forces_active(inv: Invocation) {
    let t = thread_index(inv);
    if t >= batch.rows { return; }
    let r = enter(t);
    store_sums(t, active_sums(rev[me.first_extra + r], grid.h_max));
}

// The same after the hierarchical density pass in one submission, over its members
// (their gas slots as that pass laid them out): thread t serves the t-th active slot of
// all, with the largest h of its member's gas that pass found (member_h_max).
@compute @workgroup_size(WORKGROUP)
fn hydro_forces_after_density(inv: Invocation) {
    let t = thread_index(inv);
    if t >= rev_start[batch.n] { return; }
    let i = rev[t];
    let m = member_at(i, false);
    become_member(m);
    store_sums(t, active_sums(i, bitcast<f32>(member_h_max[m])));
}

// The pair sums of active slot i over the candidates within 2 max(h_i, h_max).
fn active_sums(i: u32, h_max: f32) -> Sums {
    let x = sorted[i].pos;
    let reach = SUPPORT * state[i].h;
    var sums = Sums(vec3<f32>(0.0), vec3<f32>(0.0), 0.0, 0.0);
    var nb = walk_within(x, SUPPORT * max(state[i].h, h_max));
    while walk_next(&nb) {
        let k = nb.k;
        let dx = separation(x, sorted[k].pos);
        let r2 = dot(dx, dx);
        let pair_reach = max(reach, SUPPORT * state[k].h);
        if k != i && r2 < pair_reach * pair_reach {
            add_pair(i, k, dx, r2, &sums);
        }
    }
    return sums;
}

// Result row r of the pass (a gas row, or a place in the active list, which is in grid
// order): what the host integrates, the signal term, the viscous part.
fn store_sums(r: u32, sums: Sums) {
    hydro_force[r] = HydroForce(sums.acc, sums.dudt);
    // du/dt again apart, for a read-back that leaves the acceleration here (added into
    // the pair gravity's field, gravity/pp.wgsl)
    hydro_dudt[r] = sums.dudt;
    hydro_mu_max[r] = sums.mu_max;
    hydro_visc[r] = vec4<f32>(sums.acc_visc, 0.0);
}

struct Sums {
    acc: vec3<f32>,
    acc_visc: vec3<f32>,
    dudt: f32,
    mu_max: f32,
}

// One gas particle's state, in grid order.
fn particle(i: u32) -> SphParticle {
    let s = state[i];
    return SphParticle(sorted[i].mass, vel_u[i].vel, s.h, s.density, s.pressure, s.sound_speed);
}

fn add_pair(i: u32, j: u32, dx: vec3<f32>, r2: f32, sums: ptr<function, Sums>) {
    let pair = hydro_pair(particle(i), particle(j), dx, r2, viscosity);
    (*sums).acc += pair.acc_pressure + pair.acc_viscous;
    (*sums).acc_visc += pair.acc_viscous;
    (*sums).dudt += pair.dudt;
    (*sums).mu_max = max((*sums).mu_max, -pair.mu);
}
