//! Particles placed uniformly at random in a cube, at rest: the unclustered case of the
//! gravity benchmarks. Seeded (ChaCha8), so the same seed gives the same particles.

use crate::particles::{Kind, Particles};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `n` particles of `kind`, `total_mass` in all (equal masses), uniform in the cube
/// [0, side)^3 (so also valid in a periodic box of that side), at rest, with zero internal
/// energy. IDs run 0..n.
pub fn uniform_cube(n: usize, side: f64, total_mass: f64, seed: u64, kind: Kind) -> Particles {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let m = total_mass / n.max(1) as f64;
    let mut p = Particles::default();
    for id in 0..n {
        let x = DVec3::new(rng.gen(), rng.gen(), rng.gen()) * side;
        // gen() < 1, but the product can round up to side
        let x = x.min(DVec3::splat(side * (1.0 - f64::EPSILON)));
        p.push(id as u64, kind, m, x, DVec3::ZERO, 0.0);
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeded_uniform_and_inside() {
        let a = uniform_cube(4000, 2.0, 5.0, 11, Kind::Dark);
        let b = uniform_cube(4000, 2.0, 5.0, 11, Kind::Dark);
        assert_eq!(a.pos, b.pos);
        assert!(a.validate().is_ok());
        assert!(a
            .pos
            .iter()
            .all(|x| x.cmpge(DVec3::ZERO).all() && x.cmplt(DVec3::splat(2.0)).all()));
        assert!((a.mass.iter().sum::<f64>() - 5.0).abs() < 1e-12);
        // the lower half in x holds about half the particles (sigma ≈ 32)
        let low = a.pos.iter().filter(|x| x.x < 1.0).count() as i64;
        assert!((low - 2000).abs() < 150, "{low}");
        let mean = a.pos.iter().sum::<DVec3>() / 4000.0;
        assert!((mean - DVec3::ONE).abs().max_element() < 0.05, "{mean}");
    }
}
