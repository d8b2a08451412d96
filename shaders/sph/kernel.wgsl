// The B2-spline kernel, thesis eq. (2.2), Monaghan (1992): the WGSL copy of
// src/sph/kernel.rs, shared by the SPH kernel families.

const PI: f32 = 3.14159265358979;
const SUPPORT: f32 = 2.0;

// W(r, h), without branches: both pieces formed, the one that applies chosen.
fn kernel_w(r: f32, h: f32) -> f32 {
    let q = r / h;
    let norm = 1.0 / (PI * h * h * h);
    let inner = norm * (1.0 - 1.5 * q * q + 0.75 * q * q * q);
    let t = 2.0 - q;
    let outer = select(0.0, norm * 0.25 * t * t * t, q < 2.0);
    return select(outer, inner, q < 1.0);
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
