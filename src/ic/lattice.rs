//! A uniform cubic lattice filling a periodic box, moving with one velocity: the density
//! test and the "tracer in a uniformly moving lattice" test (thesis §2.2).

use crate::config::LatticeParams;
use crate::particles::{Kind, Particles};
use glam::DVec3;

/// Lattice points at (i + 1/2) * spacing along each axis; the counts per axis follow the
/// box's aspect ratio so the spacing is (nearly) the same in every direction.
pub fn uniform_lattice(l: &LatticeParams, box_size: [f64; 3]) -> Particles {
    let size = DVec3::from_array(box_size);
    let spacing = size.x / l.n_side as f64;
    let counts = [
        l.n_side as usize,
        ((size.y / spacing).round() as usize).max(1),
        ((size.z / spacing).round() as usize).max(1),
    ];
    let step = size / DVec3::new(counts[0] as f64, counts[1] as f64, counts[2] as f64);
    let n = counts[0] * counts[1] * counts[2];
    let m = l.density * size.element_product() / n as f64;
    let vel = DVec3::from_array(l.velocity);
    let mut p = Particles::default();
    let mut id = 0u64;
    for i in 0..counts[0] {
        for j in 0..counts[1] {
            for k in 0..counts[2] {
                let x = (DVec3::new(i as f64, j as f64, k as f64) + 0.5) * step;
                p.push(id, Kind::Gas, m, x, vel, l.u);
                id += 1;
            }
        }
    }
    p
}
