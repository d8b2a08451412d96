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

/// Particle i's pressure and sound speed from its density and u.
#[inline]
pub fn set_pressure_and_sound_speed(p: &mut crate::particles::Particles, i: usize, gamma: f64) {
    p.pressure[i] = pressure(gamma, p.density[i], p.u[i]);
    p.sound_speed[i] = sound_speed(gamma, p.density[i], p.pressure[i]);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A monatomic gas: P = 2/3 rho u, c^2 = 5/3 P / rho = 10/9 u.
    #[test]
    fn monatomic_gas() {
        let gamma = 5.0 / 3.0;
        let p = pressure(gamma, 2.0, 1.5);
        assert!((p - 2.0).abs() < 1e-15);
        assert!((sound_speed(gamma, 2.0, p) - (10.0f64 / 9.0 * 1.5).sqrt()).abs() < 1e-15);
        assert_eq!(sound_speed(gamma, 0.0, p), 0.0);
    }
}
