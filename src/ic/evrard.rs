//! The Evrard (1988) sphere as the thesis builds it (§2.3): a uniform cubic lattice of
//! n_side points per side cut to a sphere and stretched radially, r' = R (r/R)^(3/2), so the
//! enclosed mass goes as r'^2 and rho ∝ 1/r; at rest with u = u0 G M / R. With
//! `tracers`, the tracer sphere of §2.3 (fig. 2.2): the same construction on the lattice
//! offset by half a spacing along each axis, so each tracer starts between gas particles.

use crate::config::EvrardParams;
use crate::particles::{Kind, Particles};
use glam::DVec3;

/// Points of the n^3 lattice on [-1, 1]^3 (offset by `shift` spacings) inside the unit
/// sphere, stretched to radius R with rho ∝ 1/r.
fn stretched_lattice(n: usize, shift: f64, radius: f64) -> Vec<DVec3> {
    let spacing = 2.0 / n as f64;
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let x =
                    (DVec3::new(i as f64, j as f64, k as f64) + 0.5 + shift) * spacing - DVec3::ONE;
                let r = x.length();
                if r < 1.0 {
                    out.push(x * r.sqrt() * radius);
                }
            }
        }
    }
    out
}

pub fn evrard_sphere(e: &EvrardParams, g: f64) -> Particles {
    let n = e.n_side as usize;
    let gas = stretched_lattice(n, 0.0, e.radius);
    let m = e.mass / gas.len() as f64;
    let u = e.u0 * g * e.mass / e.radius;
    let mut p = Particles::default();
    for (id, &x) in gas.iter().enumerate() {
        p.push(id as u64, Kind::Gas, m, x, DVec3::ZERO, u);
    }
    if e.tracers {
        let first = gas.len() as u64;
        let m_t = e.tracer_mass_fraction * m;
        for (k, x) in stretched_lattice(n, 0.5, e.radius).into_iter().enumerate() {
            p.push(first + k as u64, Kind::Tracer, m_t, x, DVec3::ZERO, u);
        }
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

    #[test]
    fn tracer_sphere_sits_between_the_gas() {
        let e = EvrardParams {
            n_side: 16,
            tracers: true,
            ..Default::default()
        };
        let p = evrard_sphere(&e, 1.0);
        let gas = p.indices_of(Kind::Gas);
        let tr = p.indices_of(Kind::Tracer);
        assert!(
            tr.len().abs_diff(gas.len()) < gas.len() / 10,
            "{} {}",
            tr.len(),
            gas.len()
        );
        assert!((p.mass[tr[0]] / p.mass[gas[0]] - 1e-3).abs() < 1e-15);
        // no tracer coincides with a gas particle: the nearest is a fair part of a spacing
        let nearest = |x: DVec3| {
            gas.iter()
                .map(|&j| (p.pos[j] - x).length())
                .fold(1e9, f64::min)
        };
        for &t in tr.iter().step_by(97) {
            let x = p.pos[t];
            // a lattice spacing at radius r, after the stretch r' = r^(3/2)
            let spacing = 2.0 / 16.0 * 1.5 * x.length().cbrt();
            assert!(nearest(x) > 0.2 * spacing, "tracer {t} at {x}");
        }
    }
}
