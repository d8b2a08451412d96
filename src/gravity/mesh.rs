//! Mesh mass assignment and interpolation back to particles, cloud-in-cell (CIC) or
//! triangular-shaped cloud (TSC) (Hockney & Eastwood 1988, §5-3). Interpolation uses the
//! same window as assignment, so the scheme conserves momentum.
//!
//! Nodes sit at origin + i H. Isolated meshes are placed with a margin so every stencil is
//! inside; periodic meshes wrap.

use glam::DVec3;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Assignment {
    Cic,
    Tsc,
}

impl Assignment {
    /// Power p of the window's transform, sinc^p (2 for CIC, 3 for TSC).
    pub fn order(self) -> i32 {
        match self {
            Assignment::Cic => 2,
            Assignment::Tsc => 3,
        }
    }

    /// First node and weights along one axis for a coordinate s in units of H.
    #[inline]
    pub fn weights(self, s: f64) -> (i64, [f64; 3]) {
        match self {
            Assignment::Cic => {
                let i = s.floor();
                let f = s - i;
                (i as i64, [1.0 - f, f, 0.0])
            }
            Assignment::Tsc => {
                let i = s.round();
                let d = s - i;
                (
                    i as i64 - 1,
                    [
                        0.5 * (0.5 - d) * (0.5 - d),
                        0.75 - d * d,
                        0.5 * (0.5 + d) * (0.5 + d),
                    ],
                )
            }
        }
    }

    pub fn width(self) -> usize {
        match self {
            Assignment::Cic => 2,
            Assignment::Tsc => 3,
        }
    }
}

/// A cubic mesh of n^3 nodes with spacing H.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshGeometry {
    pub origin: DVec3,
    pub spacing: f64,
    pub n: usize,
    pub periodic: bool,
}

/// Nodes left free at each isolated edge so every stencil fits.
pub const MARGIN: usize = 2;

impl MeshGeometry {
    /// An isolated mesh of n nodes per side covering the cube [centre - half, centre + half].
    pub fn isolated(centre: DVec3, half: f64, n: usize) -> MeshGeometry {
        let spacing = 2.0 * half / (n - 1 - 2 * MARGIN) as f64;
        MeshGeometry {
            origin: centre - DVec3::splat(half + MARGIN as f64 * spacing),
            spacing,
            n,
            periodic: false,
        }
    }

    pub fn periodic(box_size: f64, n: usize) -> MeshGeometry {
        MeshGeometry {
            origin: DVec3::ZERO,
            spacing: box_size / n as f64,
            n,
            periodic: true,
        }
    }

    #[inline]
    pub fn index(&self, i: i64, j: i64, k: i64) -> usize {
        let n = self.n as i64;
        let w = |v: i64| {
            if self.periodic {
                v.rem_euclid(n)
            } else {
                v.clamp(0, n - 1)
            }
        };
        ((w(i) * n + w(j)) * n + w(k)) as usize
    }

    /// Visit the stencil of x: (node index, weight).
    #[inline]
    #[allow(clippy::needless_range_loop)] // a, b, c index three weight arrays and the node
    pub fn stencil(&self, scheme: Assignment, x: DVec3, mut f: impl FnMut(usize, f64)) {
        let s = (x - self.origin) / self.spacing;
        let (i0, wx) = scheme.weights(s.x);
        let (j0, wy) = scheme.weights(s.y);
        let (k0, wz) = scheme.weights(s.z);
        let w = scheme.width();
        for a in 0..w {
            for b in 0..w {
                let wab = wx[a] * wy[b];
                for c in 0..w {
                    f(
                        self.index(i0 + a as i64, j0 + b as i64, k0 + c as i64),
                        wab * wz[c],
                    );
                }
            }
        }
    }

    /// Does x lie where its whole stencil is inside an isolated mesh?
    pub fn contains(&self, x: DVec3) -> bool {
        if self.periodic {
            return true;
        }
        let s = (x - self.origin) / self.spacing;
        let lo = 1.0;
        let hi = (self.n - 2) as f64;
        s.cmpge(DVec3::splat(lo)).all() && s.cmple(DVec3::splat(hi)).all()
    }
}

/// Mass per node (sequential over particles in order: deterministic).
pub fn assign(geom: &MeshGeometry, scheme: Assignment, pos: &[DVec3], mass: &[f64]) -> Vec<f64> {
    let mut rho = vec![0.0; geom.n * geom.n * geom.n];
    for (x, &m) in pos.iter().zip(mass) {
        geom.stencil(scheme, *x, |idx, w| rho[idx] += m * w);
    }
    rho
}

/// Interpolate four node fields (a_x, a_y, a_z, phi) to a position.
#[inline]
pub fn interpolate(
    geom: &MeshGeometry,
    scheme: Assignment,
    fields: &[[f64; 4]],
    x: DVec3,
) -> [f64; 4] {
    let mut out = [0.0; 4];
    geom.stencil(scheme, x, |idx, w| {
        let f = &fields[idx];
        for c in 0..4 {
            out[c] += w * f[c];
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_sum_to_one_and_keep_the_centre() {
        for scheme in [Assignment::Cic, Assignment::Tsc] {
            for k in 0..100 {
                let s = 3.0 + k as f64 * 0.0137;
                let (i0, w) = scheme.weights(s);
                let sum: f64 = w.iter().sum();
                assert!((sum - 1.0).abs() < 1e-14);
                let centre: f64 = w
                    .iter()
                    .enumerate()
                    .map(|(a, w)| w * (i0 + a as i64) as f64)
                    .sum();
                assert!((centre - s).abs() < 1e-12, "{scheme:?} {s}");
            }
        }
    }

    #[test]
    fn assignment_conserves_mass_and_centre_of_mass() {
        let geom = MeshGeometry::isolated(DVec3::ZERO, 1.0, 20);
        let pos = [
            DVec3::new(0.1, -0.3, 0.7),
            DVec3::new(-0.9, 0.2, 0.0),
            DVec3::new(0.5, 0.5, -0.5),
        ];
        let mass = [1.0, 2.0, 0.5];
        for scheme in [Assignment::Cic, Assignment::Tsc] {
            let rho = assign(&geom, scheme, &pos, &mass);
            let total: f64 = rho.iter().sum();
            assert!((total - 3.5).abs() < 1e-13);
            let mut com = DVec3::ZERO;
            let n = geom.n;
            for i in 0..n {
                for j in 0..n {
                    for k in 0..n {
                        let x =
                            geom.origin + DVec3::new(i as f64, j as f64, k as f64) * geom.spacing;
                        com += x * rho[(i * n + j) * n + k];
                    }
                }
            }
            let expect = (pos[0] * 1.0 + pos[1] * 2.0 + pos[2] * 0.5) / 3.5;
            assert!((com / 3.5 - expect).length() < 1e-12, "{scheme:?}");
        }
    }
}
