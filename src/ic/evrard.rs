//! The Evrard (1988) sphere as the thesis builds it (§2.3): a uniform cubic lattice of
//! n_side points per side cut to a sphere and stretched radially, r' = R (r/R)^(3/2), so the
//! enclosed mass goes as r'^2 and rho ∝ 1/r; at rest with u = u0 G M / R.

use crate::config::EvrardParams;
use crate::particles::{Kind, Particles};
use glam::DVec3;

pub fn evrard_sphere(e: &EvrardParams, g: f64) -> Particles {
    let n = e.n_side as usize;
    let spacing = 2.0 / n as f64;
    let mut unit_pos = Vec::new();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let x = DVec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * spacing
                    - DVec3::ONE;
                if x.length() < 1.0 {
                    unit_pos.push(x);
                }
            }
        }
    }
    let m = e.mass / unit_pos.len() as f64;
    let u = e.u0 * g * e.mass / e.radius;
    let mut p = Particles::default();
    for (id, x) in unit_pos.into_iter().enumerate() {
        let r = x.length();
        let stretched = x * r.sqrt() * e.radius;
        p.push(id as u64, Kind::Gas, m, stretched, DVec3::ZERO, u);
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn about_17000_particles_with_rho_over_r() {
        let p = evrard_sphere(&EvrardParams::default(), 1.0);
        assert!((16_500..17_500).contains(&p.len()), "{}", p.len());
        let total: f64 = p.mass.iter().sum();
        assert!((total - 1.0).abs() < 1e-12);
        // enclosed mass fraction at r = 0.5 is 0.25 for rho ∝ 1/r
        let inside = p.pos.iter().filter(|x| x.length() < 0.5).count() as f64 / p.len() as f64;
        assert!((inside - 0.25).abs() < 0.01, "{inside}");
    }
}
