//! Short-range pair forces (the PP of P3M): the true S2 force of softening eps minus the
//! mesh's reference force S2(a_mesh), for pairs closer than max(eps, a_mesh). With the mesh
//! supplying S2(a_mesh), mesh + PP reproduces the eps-softened Newtonian force.

use super::softening;
use crate::neighbours::CellGrid;
use glam::DVec3;
use rayon::prelude::*;

#[derive(Clone, Copy, Debug)]
pub struct PpKernel {
    pub eps: f64,
    pub a_mesh: f64,
}

impl PpKernel {
    pub fn range(&self) -> f64 {
        self.eps.max(self.a_mesh)
    }
    /// (F/r, phi) of the correction at separation r > 0, per unit G m.
    #[inline]
    pub fn pair(&self, r: f64) -> (f64, f64) {
        (
            softening::force_over_r(r, self.eps) - softening::force_over_r(r, self.a_mesh),
            softening::potential(r, self.eps) - softening::potential(r, self.a_mesh),
        )
    }
}

/// PP acceleration and potential (per unit G) at each target from the sources on `grid`
/// (`mass` indexed like the grid's members). The target itself (r = 0) is skipped.
/// Returns also the number of pairs evaluated.
pub fn short_range(
    kernel: PpKernel,
    grid: &CellGrid,
    mass: &[f64],
    targets: &[DVec3],
) -> (Vec<(DVec3, f64)>, u64) {
    let range = kernel.range();
    let res: Vec<((DVec3, f64), u64)> = targets
        .par_iter()
        .map(|&x| {
            let mut acc = DVec3::ZERO;
            let mut phi = 0.0;
            let mut pairs = 0u64;
            grid.for_each_within(x, range, |j, dx, r2| {
                if r2 > 0.0 {
                    let r = r2.sqrt();
                    let (f, p) = kernel.pair(r);
                    let m = mass[j as usize];
                    acc -= dx * (m * f);
                    phi += m * p;
                    pairs += 1;
                }
            });
            ((acc, phi), pairs)
        })
        .collect();
    let pairs = res.iter().map(|r| r.1).sum();
    (res.into_iter().map(|r| r.0).collect(), pairs)
}
