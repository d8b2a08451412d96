// Shared by the SPH kernels: the B2-spline kernel, thesis eq. (2.2), Monaghan (1992) (the
// WGSL copy of src/kernel.rs), the pair term of the hydro force (src/sph/force.rs,
// src/sph/viscosity.rs), and the SPH parameters (SphUniform in src/backend/gpu/).

const PI: f32 = 3.14159265358979;
const SUPPORT: f32 = 2.0;

// W(r, h).
fn kernel_w(r: f32, h: f32) -> f32 {
    let q = r / h;
    let norm = 1.0 / (PI * h * h * h);
    if q < 1.0 {
        return norm * (1.0 - 1.5 * q * q + 0.75 * q * q * q);
    } else if q < 2.0 {
        let t = 2.0 - q;
        return norm * 0.25 * t * t * t;
    }
    return 0.0;
}

// (1/r) dW/dr, finite at r = 0, so that grad W = r_vec * grad_over_r(r, h).
fn grad_over_r(r: f32, h: f32) -> f32 {
    let q = r / h;
    let norm = 1.0 / (PI * h * h * h * h * h);
    if q < 1.0 {
        return norm * (-3.0 + 2.25 * q);
    } else if q < 2.0 {
        let t = 2.0 - q;
        return norm * (-0.75 * t * t / q);
    }
    return 0.0;
}

struct Sph {
    n_neighbours: u32,
    tolerance: u32,
    h_min: f32,
    gamma: f32,
    alpha: f32,
    beta: f32,
    nu2_factor: f32,
    // largest search radius (half a periodic box), or a huge number
    max_radius: f32,
    // first search radius of a particle without h
    start_radius: f32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(3) var<uniform> sph: Sph;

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
// with the viscosity's alpha and beta given (the gas's, or scaled by q_ij for tracers).
fn hydro_pair(pi: SphParticle, pj: SphParticle, dx: vec3<f32>, r2: f32, alpha: f32, beta: f32) -> HydroPair {
    let r = sqrt(r2);
    // grad_i Wbar = dx ((1/r dW/dr)(h_i) + (1/r dW/dr)(h_j)) / 2
    let grad = dx * (0.5 * (grad_over_r(r, pi.h) + grad_over_r(r, pj.h)));
    let dv = pi.vel - pj.vel;
    let h_bar = 0.5 * (pi.h + pj.h);
    // mu_ij, eq. (3.2), for approaching pairs
    let v_dot_r = dot(dv, dx);
    var mu = 0.0;
    if v_dot_r < 0.0 {
        mu = h_bar * v_dot_r / (r2 + sph.nu2_factor * h_bar * h_bar);
    }
    // Pi_ij, eq. (3.1)
    var pi_ij = 0.0;
    if mu < 0.0 {
        let c_bar = 0.5 * (pi.sound_speed + pj.sound_speed);
        let rho_bar = 0.5 * (pi.density + pj.density);
        pi_ij = (-alpha * mu * c_bar + beta * mu * mu) / rho_bar;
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
