//! Direct summation of the S2-softened gravity of every source on every particle, exact to
//! round-off and O(N^2): the production solver for small N and the oracle for AP3M.
//!
//! Two passes: the Newtonian sum over all sources (written in fixed lanes so it vectorises
//! while keeping one summation order), then the softening correction S2(r) - Newton(r) for
//! the pairs closer than the softening scale, found on the neighbour grid. Each particle's
//! sums run in a fixed order whatever the thread count, so the result is deterministic.

use super::softening;
use crate::domain::Domain;
use crate::neighbours::CellGrid;
use glam::DVec3;
use rayon::prelude::*;

const LANES: usize = 8;

/// Sources of the field, packed structure-of-arrays for the inner loop.
pub struct Sources {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    m: Vec<f64>,
    pos: Vec<DVec3>,
}

impl Sources {
    pub fn new(pos: &[DVec3], mass: &[f64]) -> Sources {
        // pad to whole lanes with massless sources far away
        let n = pos.len().div_ceil(LANES) * LANES;
        let mut s = Sources {
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            z: Vec::with_capacity(n),
            m: Vec::with_capacity(n),
            pos: pos.to_vec(),
        };
        for (p, &m) in pos.iter().zip(mass) {
            s.x.push(p.x);
            s.y.push(p.y);
            s.z.push(p.z);
            s.m.push(m);
        }
        while s.x.len() < n {
            s.x.push(1e30);
            s.y.push(1e30);
            s.z.push(1e30);
            s.m.push(0.0);
        }
        s
    }
    pub fn len(&self) -> usize {
        self.pos.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
}

/// Newtonian acceleration and potential at x from all sources, skipping r = 0 (self).
/// The same IEEE operations in the same order on every instruction set, so the wide
/// versions give bit-identical results; they are chosen at run time.
fn newton_sum(s: &Sources, x: DVec3) -> (DVec3, f64) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports the features the function is compiled for.
            return unsafe { newton_sum_avx512(s, x) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { newton_sum_avx2(s, x) };
        }
    }
    newton_sum_body(s, x)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn newton_sum_avx512(s: &Sources, x: DVec3) -> (DVec3, f64) {
    newton_sum_body(s, x)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn newton_sum_avx2(s: &Sources, x: DVec3) -> (DVec3, f64) {
    newton_sum_body(s, x)
}

#[inline(always)]
fn newton_sum_body(s: &Sources, x: DVec3) -> (DVec3, f64) {
    let mut ax = [0.0f64; LANES];
    let mut ay = [0.0f64; LANES];
    let mut az = [0.0f64; LANES];
    let mut ph = [0.0f64; LANES];
    for k in (0..s.x.len()).step_by(LANES) {
        let xs: &[f64; LANES] = s.x[k..k + LANES].try_into().unwrap();
        let ys: &[f64; LANES] = s.y[k..k + LANES].try_into().unwrap();
        let zs: &[f64; LANES] = s.z[k..k + LANES].try_into().unwrap();
        let ms: &[f64; LANES] = s.m[k..k + LANES].try_into().unwrap();
        for l in 0..LANES {
            let dx = x.x - xs[l];
            let dy = x.y - ys[l];
            let dz = x.z - zs[l];
            let r2 = dx * dx + dy * dy + dz * dz;
            // branch-free so it vectorises: 1/r, or 0 at r = 0
            let inv = ((r2 > 0.0) as u8 as f64) / r2.max(f64::MIN_POSITIVE).sqrt();
            let mi = ms[l] * inv;
            let mi3 = mi * inv * inv;
            ax[l] -= dx * mi3;
            ay[l] -= dy * mi3;
            az[l] -= dz * mi3;
            ph[l] -= mi;
        }
    }
    let sum = |v: [f64; LANES]| v.iter().sum::<f64>();
    (DVec3::new(sum(ax), sum(ay), sum(az)), sum(ph))
}

/// Acceleration and potential at each target from all sources, with G and the S2 softening
/// scale `a`. `self_mass[t]` is the mass target t contributes as a source (0 if none): the
/// sources at exactly a target's position add their S2 potential at r = 0, finite (no
/// force), less the target's own mass, so a particle coincident with another keeps that
/// pair's potential and a particle alone adds nothing of its own.
pub fn accelerations(
    g: f64,
    a: f64,
    sources: &Sources,
    targets: &[DVec3],
    self_mass: &[f64],
) -> (Vec<DVec3>, Vec<f64>) {
    let members: Vec<u32> = (0..sources.len() as u32).collect();
    let grid = CellGrid::build(&Domain::isolated(), &sources.pos, &members, a);
    targets
        .par_iter()
        .zip(self_mass)
        .map(|(&x, &m_self)| {
            let (mut acc, mut phi) = newton_sum(sources, x);
            let mut coincident = 0.0;
            // S2 correction inside the softening scale, in grid order
            grid.for_each_within(x, a, |j, dx, r2| {
                let m = sources.m[j as usize];
                if r2 == 0.0 {
                    // Newton skipped it; the S2 potential at r = 0 is added below
                    coincident += m;
                    return;
                }
                let r = r2.sqrt();
                let newton = 1.0 / (r2 * r);
                acc -= dx * (m * (softening::force_over_r(r, a) - newton));
                phi += m * (softening::potential(r, a) + 1.0 / r);
            });
            let others = coincident - m_self;
            if others > 0.0 {
                phi += others * softening::potential(0.0, a);
            }
            (acc * g, phi * g)
        })
        .unzip()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A uniform sphere of mass M, radius R: phi(r) = -GM(3R^2 - r^2)/(2R^3) inside,
    /// |a| = GM r / R^3; outside the point-mass values.
    #[test]
    fn uniform_sphere_matches_analytic() {
        let n_side = 40;
        let mut pos = Vec::new();
        for i in 0..n_side {
            for j in 0..n_side {
                for k in 0..n_side {
                    let x = DVec3::new(i as f64, j as f64, k as f64) * (2.0 / n_side as f64)
                        - DVec3::splat(1.0 - 1.0 / n_side as f64);
                    if x.length() < 1.0 {
                        pos.push(x);
                    }
                }
            }
        }
        let n = pos.len();
        let sources = Sources::new(&pos, &vec![1.0 / n as f64; n]);
        let targets = [
            DVec3::new(0.3, 0.1, -0.2),
            DVec3::new(-0.5, 0.4, 0.2),
            DVec3::new(0.0, 0.0, 1.5),
            DVec3::new(2.0, -1.0, 0.5),
        ];
        let (acc, phi) = accelerations(1.0, 0.02, &sources, &targets, &[0.0; 4]);
        for (t, x) in targets.iter().enumerate() {
            let r = x.length();
            let (phi_exact, a_exact) = if r < 1.0 {
                (-(3.0 - r * r) / 2.0, r)
            } else {
                (-1.0 / r, 1.0 / (r * r))
            };
            // lattice discreteness limits the agreement to ~1% near the surface
            assert!(
                (phi[t] - phi_exact).abs() / phi_exact.abs() < 5e-3,
                "phi at {x}: {} vs {phi_exact}",
                phi[t]
            );
            assert!(
                (acc[t].length() - a_exact).abs() / a_exact < 1.5e-2,
                "a at {x}: {} vs {a_exact}",
                acc[t].length()
            );
            assert!(acc[t].normalize().dot(-x.normalize()) > 0.999);
        }
    }

    /// The two-pass sum equals the plain pairwise S2 sum.
    #[test]
    fn matches_plain_pair_sum() {
        let mut s = 11u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let pos: Vec<DVec3> = (0..500)
            .map(|_| DVec3::new(rnd(), rnd(), rnd()) * 0.3)
            .collect();
        let mass: Vec<f64> = (0..500).map(|_| 0.5 + rnd()).collect();
        let a = 0.05;
        let (acc, phi) = accelerations(2.0, a, &Sources::new(&pos, &mass), &pos, &mass);
        for i in (0..500).step_by(7) {
            let mut ea = DVec3::ZERO;
            let mut ep = 0.0;
            for j in 0..500 {
                if j != i {
                    let dx = pos[i] - pos[j];
                    let r = dx.length();
                    ea -= dx * (2.0 * mass[j] * softening::force_over_r(r, a));
                    ep += 2.0 * mass[j] * softening::potential(r, a);
                }
            }
            assert!((acc[i] - ea).length() < 1e-10 * ea.length(), "{i}");
            assert!((phi[i] - ep).abs() < 1e-10 * ep.abs(), "{i}");
        }
    }
}
