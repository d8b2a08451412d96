//! The gamma-law equation of state P = (gamma - 1) rho u, c = sqrt(gamma P / rho).

#[inline]
pub fn pressure(gamma: f64, density: f64, u: f64) -> f64 {
    (gamma - 1.0) * density * u
}

#[inline]
pub fn sound_speed(gamma: f64, density: f64, pressure: f64) -> f64 {
    if density > 0.0 {
        (gamma * pressure / density).max(0.0).sqrt()
    } else {
        0.0
    }
}
