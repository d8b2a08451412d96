//! The Sedov-Taylor point blast in 3D (Sedov 1959; cf. SWIFT's SedovBlast_3D): a cubic
//! lattice at uniform density rho0 filling the periodic box, at rest with a tiny specific
//! energy, and the blast energy E shared equally, as heat, by the `n_hot` particles
//! nearest the box's centre. A lattice rather than a glass: the blast is spherical, so no
//! lattice plane lies along the flow the way it does in a shock tube (src/ic/sod.rs), and
//! the lattice starts with the SPH density exactly uniform.

use super::lattice::uniform_lattice;
use crate::config::{LatticeParams, SedovParams};
use crate::particles::Particles;
use glam::DVec3;

/// The blast's particles in the box `box_size` (positions in [0, box)).
pub fn blast(s: &SedovParams, box_size: [f64; 3]) -> Particles {
    let lattice = LatticeParams {
        n_side: s.n_side,
        density: s.density,
        u: s.u_background,
        velocity: [0.0; 3],
    };
    let mut p = uniform_lattice(&lattice, box_size);
    let centre = 0.5 * DVec3::from_array(box_size);
    let mut by_distance: Vec<usize> = (0..p.len()).collect();
    // stable: equidistant particles keep lattice order, so ties are broken the same way
    by_distance.sort_by(|&a, &b| {
        (p.pos[a] - centre)
            .length_squared()
            .total_cmp(&(p.pos[b] - centre).length_squared())
    });
    let hot = &by_distance[..(s.n_hot as usize).min(p.len())];
    let heat = s.energy / hot.len() as f64;
    for &i in hot {
        p.u[i] += heat / p.mass[i];
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn energy_sits_in_the_central_shell() {
        let s = SedovParams {
            n_side: 8,
            n_hot: 8,
            ..Default::default()
        };
        let p = blast(&s, [1.0; 3]);
        assert_eq!(p.len(), 512);
        let thermal: f64 = (0..p.len()).map(|i| p.mass[i] * p.u[i]).sum();
        let background = s.u_background * s.density;
        assert!((thermal - s.energy - background).abs() < 1e-12, "{thermal}");
        // the eight hottest are the innermost cell's corners
        let hot: Vec<usize> = (0..p.len()).filter(|&i| p.u[i] > 1.0).collect();
        assert_eq!(hot.len(), 8);
        for i in hot {
            let d = (p.pos[i] - DVec3::splat(0.5)).abs();
            assert!((d - DVec3::splat(1.0 / 16.0)).abs().max_element() < 1e-12);
        }
    }
}
