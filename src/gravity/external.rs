//! A static external potential: the rigid Hernquist halo a disk galaxy can be run in
//! instead of halo particles (`initial_conditions.disk.halo = "static"`), as GADGET and
//! SWIFT offer. Φ = -G M/(r + a), a = -G M r̂/(r + a)², centred on the origin. A rigid halo
//! has no particle noise, so it does not heat the disk by two-body encounters with heavy
//! halo particles (Lacey & Ostriker 1985); it also does not respond to the disk.

use glam::DVec3;

/// A fixed field every particle feels besides the particles' own gravity.
pub trait ExternalField: Send + Sync {
    fn acceleration(&self, x: DVec3) -> DVec3;
    /// The potential, whose whole m Φ counts in a particle's energy.
    fn potential(&self, x: DVec3) -> f64;
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hernquist {
    /// G M in internal units.
    pub gm: f64,
    pub scale: f64,
}

impl ExternalField for Hernquist {
    fn acceleration(&self, x: DVec3) -> DVec3 {
        let r = x.length();
        if r == 0.0 {
            return DVec3::ZERO;
        }
        -self.gm / (r * (r + self.scale).powi(2)) * x
    }

    fn potential(&self, x: DVec3) -> f64 {
        -self.gm / (x.length() + self.scale)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn acceleration_is_minus_the_potential_gradient() {
        let h = Hernquist {
            gm: 3.0,
            scale: 0.7,
        };
        let x = DVec3::new(0.3, -1.1, 0.4);
        let d = 1e-6;
        for (k, e) in [DVec3::X, DVec3::Y, DVec3::Z].into_iter().enumerate() {
            let g = -(h.potential(x + d * e) - h.potential(x - d * e)) / (2.0 * d);
            assert!((g - h.acceleration(x)[k]).abs() < 1e-8, "{k}: {g}");
        }
    }
}
