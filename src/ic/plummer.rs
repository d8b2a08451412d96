//! A Plummer (1911) sphere in equilibrium, sampled as Aarseth, Hénon & Wielen (1974) do:
//! radii from the cumulative mass profile, isotropic velocities from the distribution
//! function f(E) ∝ (-E)^(7/2) by von Neumann rejection. Seeded (ChaCha8), so the same seed
//! gives the same particles on every machine and thread count.
//!
//! Profile (scale radius a, mass M_P): rho(r) = 3 M_P / (4 pi a^3) (1 + r^2/a^2)^(-5/2),
//! M(<r) = M_P r^3 / (r^2 + a^2)^(3/2), phi(r) = -G M_P / sqrt(r^2 + a^2); half-mass
//! radius (untruncated) a / sqrt(2^(2/3) - 1) ≈ 1.3048 a.
//!
//! Truncation: the sphere is cut at r < `TRUNCATION_RADII` a by capping the sampled mass
//! fraction at f = M(<10a)/M_P ≈ 0.98518 (no rejection loop for positions). The particles
//! carry `total_mass` in all, so they are the inner part of a Plummer sphere of mass
//! M_P = total_mass / f; velocities are drawn from that sphere's distribution function (its
//! forces inside r < 10a are those of the truncated system, whose outer shell is missing).
//! The truncation lowers the sample's half-mass radius to r(M = f M_P / 2) ≈ 1.2876 a.
//!
//! Finally the centre of mass is moved to the origin and its velocity removed. Internal
//! energies are zero (the sphere is meant as a collisionless system, `Kind::Dark` or
//! `Kind::Star`; with `Kind::Gas` it is cold gas).

use crate::particles::{Kind, Particles};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Outer radius of the sampled sphere, in scale radii.
pub const TRUNCATION_RADII: f64 = 10.0;

/// Fraction of a Plummer sphere's mass inside x scale radii.
pub fn mass_fraction_within(x: f64) -> f64 {
    x * x * x / (x * x + 1.0).powf(1.5)
}

/// Radius, in scale radii, enclosing the mass fraction `m` of an untruncated sphere.
pub fn radius_enclosing(m: f64) -> f64 {
    1.0 / (m.powf(-2.0 / 3.0) - 1.0).sqrt()
}

/// `n` particles of `kind`, `total_mass` in all, in a Plummer sphere of scale radius
/// `scale_radius` truncated at `TRUNCATION_RADII` scale radii, in virial equilibrium under
/// the gravitational constant `g`. IDs run 0..n.
pub fn plummer_sphere(
    n: usize,
    total_mass: f64,
    scale_radius: f64,
    seed: u64,
    kind: Kind,
    g: f64,
) -> Particles {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let a = scale_radius;
    let f_max = mass_fraction_within(TRUNCATION_RADII);
    let plummer_mass = total_mass / f_max;
    let m = total_mass / n.max(1) as f64;
    let mut pos = Vec::with_capacity(n);
    let mut vel = Vec::with_capacity(n);
    for _ in 0..n {
        // radius: invert M(<r) for a mass fraction in (0, f_max); 1 - gen() lies in (0, 1]
        let x = (1.0 - rng.gen::<f64>()) * f_max;
        let r = radius_enclosing(x) * a;
        pos.push(isotropic(&mut rng) * r);
        // speed: q = v / v_esc with probability ∝ q^2 (1 - q^2)^(7/2) on [0, 1]; the
        // density's maximum is 0.0920 at q^2 = 2/9, so 0.1 bounds it (AHW 1974)
        let q = loop {
            let q: f64 = rng.gen();
            let y: f64 = 0.1 * rng.gen::<f64>();
            if y < q * q * (1.0 - q * q).powf(3.5) {
                break q;
            }
        };
        let v_esc = (2.0 * g * plummer_mass / (r * r + a * a).sqrt()).sqrt();
        vel.push(isotropic(&mut rng) * (q * v_esc));
    }
    if n > 0 {
        let com = pos.iter().sum::<DVec3>() / n as f64;
        let vcom = vel.iter().sum::<DVec3>() / n as f64;
        pos.iter_mut().for_each(|x| *x -= com);
        vel.iter_mut().for_each(|v| *v -= vcom);
    }
    let mut p = Particles::default();
    for (id, (x, v)) in pos.into_iter().zip(vel).enumerate() {
        p.push(id as u64, kind, m, x, v, 0.0);
    }
    p
}

/// A unit vector uniform on the sphere.
fn isotropic(rng: &mut ChaCha8Rng) -> DVec3 {
    let z: f64 = 2.0 * rng.gen::<f64>() - 1.0;
    let phi: f64 = std::f64::consts::TAU * rng.gen::<f64>();
    let s = (1.0 - z * z).max(0.0).sqrt();
    DVec3::new(s * phi.cos(), s * phi.sin(), z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gravity::direct;

    #[test]
    fn same_seed_same_particles() {
        let a = plummer_sphere(500, 1.0, 1.0, 7, Kind::Star, 1.0);
        let b = plummer_sphere(500, 1.0, 1.0, 7, Kind::Star, 1.0);
        let c = plummer_sphere(500, 1.0, 1.0, 8, Kind::Star, 1.0);
        assert_eq!(a.pos, b.pos);
        assert_eq!(a.vel, b.vel);
        assert_ne!(a.pos, c.pos);
        assert!(a.validate().is_ok());
        let total: f64 = a.mass.iter().sum();
        assert!((total - 1.0).abs() < 1e-12);
    }

    #[test]
    fn half_mass_radius() {
        let a = 2.5;
        let p = plummer_sphere(20_000, 3.0, a, 1, Kind::Dark, 1.0);
        let mut r: Vec<f64> = p.pos.iter().map(|x| x.length()).collect();
        r.sort_by(f64::total_cmp);
        let r_half = 0.5 * (r[r.len() / 2 - 1] + r[r.len() / 2]) / a;
        assert!(r.last().unwrap() / a < TRUNCATION_RADII * 1.01);
        // the untruncated sphere's 1.3048 a, and the truncated profile's own value
        let full = radius_enclosing(0.5);
        assert!((full - 1.3048).abs() < 1e-4);
        assert!((r_half / full - 1.0).abs() < 0.02, "r_half = {r_half} a");
        let truncated = radius_enclosing(0.5 * mass_fraction_within(TRUNCATION_RADII));
        assert!(
            (r_half / truncated - 1.0).abs() < 0.02,
            "r_half = {r_half} a vs {truncated} a"
        );
    }

    #[test]
    fn virial_ratio_near_one() {
        let g = 2.0;
        let p = plummer_sphere(5000, 1.5, 0.7, 3, Kind::Dark, g);
        let sources = direct::Sources::new(&p.pos, &p.mass);
        // S2 scale 1e-4 a: negligible against the mean separation
        let (_, phi) = direct::accelerations(g, 0.7e-4, &sources, &p.pos, &p.mass);
        let w: f64 = 0.5 * (0..p.len()).map(|i| p.mass[i] * phi[i]).sum::<f64>();
        let k: f64 = 0.5
            * (0..p.len())
                .map(|i| p.mass[i] * p.vel[i].length_squared())
                .sum::<f64>();
        let ratio = 2.0 * k / w.abs();
        assert!((ratio - 1.0).abs() < 0.05, "2K/|W| = {ratio}");
        // and W near the truncated sphere's -3 pi/32 G M_P^2 / a (1.5% of mass missing)
        let w_full = -3.0 * std::f64::consts::PI / 32.0 * g * 1.5f64.powi(2) / 0.7;
        assert!((w / w_full - 1.0).abs() < 0.05, "W = {w} vs {w_full}");
    }
}
