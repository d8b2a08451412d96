//! The 3D Sod shock tube in a periodic box [0, 2L) x [0, Ly) x [0, Lz): the left state fills
//! x < L and the right state x >= L, each a lattice of equal-mass particles whose spacing
//! sets the density. The tube's main discontinuity is at x = L; the periodic copy at x = 0
//! runs the mirror problem.
//!
//! The lattices are cubic with every column along x shifted cyclically (within its half)
//! by a quasi-random fraction of the spacing, so the particles do not sit in planes normal
//! to the flow. On a plain cubic lattice they do, and the planar flow keeps them so: the
//! rarefaction stretches the plane spacing to about 1.5 h while h shrinks only as
//! rho^(-1/3), the kernel sums alias, and the tube converges to a wrong star state
//! (p* = 0.42 left of the contact and 0.25 right of it instead of 0.303, the same at every
//! resolution; tests/sod.rs). SWIFT's SodShock_3D avoids the same trap with glass files.
//! The shifted columns keep the SPH density uniform to ~5e-4 at t = 0.

use crate::config::SodParams;
use crate::particles::{Kind, Particles};
use crate::{Error, Result};
use glam::DVec3;

/// Offset of lattice column (j, k) along x, in units of the spacing: the 2D Kronecker
/// sequence frac(j (phi - 1) + k (sqrt 2 - 1)), evenly spread over [0, 1) for any counts.
fn column_offset(j: usize, k: usize) -> f64 {
    const A: f64 = 0.618_033_988_749_894_9;
    const B: f64 = 0.414_213_562_373_095_1;
    (j as f64 * A + k as f64 * B).fract()
}

pub fn shock_tube(s: &SodParams, box_size: [f64; 3], gamma: f64) -> Result<Particles> {
    let size = DVec3::from_array(box_size);
    let half = 0.5 * size.x;
    let spacing_left = 1.0 / s.n_per_length as f64;
    let spacing_right = spacing_left * (s.rho_left / s.rho_right).cbrt();
    let mut p = Particles::default();
    let mut id = 0u64;
    let mut fill = |x0: f64,
                    spacing: f64,
                    rho: f64,
                    pressure: f64,
                    p: &mut Particles|
     -> Result<f64> {
        let counts = [
            (half / spacing).round() as usize,
            (size.y / spacing).round() as usize,
            (size.z / spacing).round() as usize,
        ];
        if counts.iter().any(|&c| c < 2) {
            return Err(Error::Invalid(format!(
                "sod: domain.box_size {box_size:?} holds fewer than 2 lattice points per axis at spacing {spacing}"
            )));
        }
        let step = DVec3::new(half, size.y, size.z)
            / DVec3::new(counts[0] as f64, counts[1] as f64, counts[2] as f64);
        let n = counts[0] * counts[1] * counts[2];
        let m = rho * half * size.y * size.z / n as f64;
        let u = pressure / ((gamma - 1.0) * rho);
        for i in 0..counts[0] {
            for j in 0..counts[1] {
                for k in 0..counts[2] {
                    let xi = (i as f64 + 0.5 + column_offset(j, k)) % counts[0] as f64;
                    let mut x = DVec3::new(xi, j as f64 + 0.5, k as f64 + 0.5) * step
                        + DVec3::new(x0, 0.0, 0.0);
                    if x.x >= x0 + half {
                        // rounding at the cyclic wrap: the same point as x0
                        x.x = x0;
                    }
                    p.push(id, Kind::Gas, m, x, DVec3::ZERO, u);
                    id += 1;
                }
            }
        }
        Ok(m)
    };
    let m_left = fill(0.0, spacing_left, s.rho_left, s.p_left, &mut p)?;
    let m_right = fill(half, spacing_right, s.rho_right, s.p_right, &mut p)?;
    if (m_left - m_right).abs() > 0.05 * m_left {
        log::warn!(
            "sod: particle masses differ by {:.1}% between the two states (lattice rounding in the box)",
            100.0 * (m_left - m_right).abs() / m_left
        );
    }
    Ok(p)
}
