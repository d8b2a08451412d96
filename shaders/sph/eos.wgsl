// The gamma-law equation of state P = (gamma - 1) rho u, c = sqrt(gamma P / rho): the
// WGSL copy of src/sph/eos.rs.

fn pressure(gamma: f32, density: f32, u: f32) -> f32 {
    return (gamma - 1.0) * density * u;
}

fn sound_speed(gamma: f32, density: f32, pressure: f32) -> f32 {
    return select(0.0, sqrt(max(gamma * pressure / density, 0.0)), density > 0.0);
}
