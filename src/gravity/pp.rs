//! Short-range pair forces (the PP of P3M): the true S2 force of softening eps minus the
//! mesh's reference force S2(a_mesh), for pairs closer than max(eps, a_mesh). With the mesh
//! supplying S2(a_mesh), mesh + PP reproduces the eps-softened Newtonian force.

use super::softening;
use crate::neighbours::CellGrid;
use glam::DVec3;
use rayon::prelude::*;

#[derive(Clone, Copy, Debug, PartialEq)]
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

/// The pair correction: S2(eps) evaluated exactly, S2(a_mesh) tabulated in x = r^2.
pub struct PpTable {
    eps: f64,
    range2: f64,
    a2: f64,
    inv_dx: f64,
    /// (F/r, phi) of S2(a_mesh) at x_k = k dx, k = 0..=TABLE, over [0, a_mesh^2].
    values: Vec<(f64, f64)>,
}

const TABLE: usize = 4096;

impl PpTable {
    pub fn new(kernel: PpKernel) -> PpTable {
        let a = kernel.a_mesh;
        let dx = a * a / TABLE as f64;
        let values = (0..=TABLE)
            .map(|k| {
                // the S2 forms are finite at r = 0; sample just off it
                let r = (k as f64 * dx).sqrt().max(1e-9 * a);
                (softening::force_over_r(r, a), softening::potential(r, a))
            })
            .collect();
        PpTable {
            eps: kernel.eps,
            range2: kernel.range() * kernel.range(),
            a2: a * a,
            inv_dx: 1.0 / dx,
            values,
        }
    }

    /// (F/r, phi) of the correction at r^2 = x (0 < x < range^2).
    #[inline]
    pub fn at(&self, x: f64) -> (f64, f64) {
        (self.force_at(x), self.potential_at(x))
    }

    /// F/r of the correction at r^2 = x (0 < x < range^2).
    #[inline]
    pub fn force_at(&self, x: f64) -> f64 {
        let newtonian = |r: f64| {
            let inv = 1.0 / r;
            inv * inv * inv
        };
        self.correction(x, softening::force_over_r, newtonian, |v| v.0)
    }

    /// phi of the correction at r^2 = x (0 < x < range^2).
    #[inline]
    pub fn potential_at(&self, x: f64) -> f64 {
        self.correction(x, softening::potential, |r| -1.0 / r, |v| v.1)
    }

    /// One quantity of the correction at r^2 = x: S2(eps) by its exact form (Newtonian
    /// from eps on) less S2(a_mesh) from the table's component `part` (Newtonian beyond
    /// a_mesh).
    #[inline]
    fn correction(
        &self,
        x: f64,
        exact: fn(f64, f64) -> f64,
        newtonian: impl Fn(f64) -> f64,
        part: impl Fn(&(f64, f64)) -> f64,
    ) -> f64 {
        let r = x.sqrt();
        let v = if r < self.eps {
            exact(r, self.eps)
        } else {
            newtonian(r)
        };
        if x < self.a2 {
            let (k, t) = self.slot(x);
            let (v0, v1) = (part(&self.values[k]), part(&self.values[k + 1]));
            v - (v0 + t * (v1 - v0))
        } else {
            v - newtonian(r)
        }
    }

    /// The table's interval holding x and the fraction of it below x.
    #[inline]
    fn slot(&self, x: f64) -> (usize, f64) {
        let s = x * self.inv_dx;
        let k = (s as usize).min(TABLE - 1);
        (k, s - k as f64)
    }

    pub fn range2(&self) -> f64 {
        self.range2
    }
}

/// PP acceleration and potential (per unit G) at each target from the sources on `grid`
/// (`mass` indexed like the grid's members). `self_mass[t]` is the mass target t
/// contributes as a source (0 if none): the sources at r = 0 add the correction's finite
/// potential there (no force) less the target's own, so a coincident pair keeps its
/// potential and the target alone adds nothing of its own.
/// Returns also the number of pairs evaluated. Targets are visited in the grid's cell
/// order and the masses read in its slot order, so neighbouring targets walk the same
/// cells while they are in cache; each target's sum is the same whatever the order.
/// Without `potential` the potentials are zero and the accelerations the same bits.
pub fn short_range(
    kernel: PpKernel,
    grid: &CellGrid,
    mass: &[f64],
    targets: &[DVec3],
    self_mass: &[f64],
    potential: bool,
) -> (Vec<(DVec3, f64)>, u64) {
    let range = kernel.range();
    let table = PpTable::new(kernel);
    let slot_mass: Vec<f64> = grid.members().iter().map(|&j| mass[j as usize]).collect();
    let mut order: Vec<(usize, u32)> = targets
        .iter()
        .enumerate()
        .map(|(t, &x)| (grid.cell_index(x), t as u32))
        .collect();
    order.sort_unstable();
    let res: Vec<((DVec3, f64), u64)> = order
        .par_iter()
        .map(|&(_, t)| {
            let x = targets[t as usize];
            let mut acc = DVec3::ZERO;
            let mut phi = 0.0;
            let mut pairs = 0u64;
            let mut coincident = 0.0;
            grid.for_each_slot_within(x, range, |k, dx, r2| {
                let m = slot_mass[k];
                if r2 > 0.0 {
                    acc -= dx * (m * table.force_at(r2));
                    if potential {
                        phi += m * table.potential_at(r2);
                    }
                    pairs += 1;
                } else {
                    coincident += m;
                }
            });
            let others = coincident - self_mass[t as usize];
            if potential && others > 0.0 {
                phi += others * kernel.pair(0.0).1;
            }
            ((acc, phi), pairs)
        })
        .collect();
    let pairs = res.iter().map(|r| r.1).sum();
    let mut out = vec![(DVec3::ZERO, 0.0); targets.len()];
    for (&(_, t), r) in order.iter().zip(res) {
        out[t as usize] = r.0;
    }
    (out, pairs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;

    /// The pair sum without its potential: the same accelerations bit for bit, and zeros,
    /// for a cloud with a coincident pair.
    #[test]
    fn the_sum_without_the_potential_keeps_the_accelerations() {
        let kernel = PpKernel {
            eps: 0.05,
            a_mesh: 0.12,
        };
        let mut pos: Vec<DVec3> = (0..300)
            .map(|i| {
                let t = i as f64;
                DVec3::new((t * 0.37).sin(), (t * 0.61).cos(), (t * 0.23).sin()) * 0.3
            })
            .collect();
        pos.push(pos[7]);
        let mass: Vec<f64> = (0..pos.len()).map(|i| 1.0 + (i % 5) as f64).collect();
        let members: Vec<u32> = (0..pos.len() as u32).collect();
        let grid = CellGrid::build(&Domain::isolated(), &pos, &members, 0.5 * kernel.range());
        let (with, pairs) = short_range(kernel, &grid, &mass, &pos, &mass, true);
        let (without, pairs_without) = short_range(kernel, &grid, &mass, &pos, &mass, false);
        assert!(pairs > 1000 && pairs == pairs_without);
        assert!(with.iter().any(|r| r.1 != 0.0));
        for (w, o) in with.iter().zip(&without) {
            assert_eq!(w.0, o.0);
            assert_eq!(o.1, 0.0);
        }
    }

    #[test]
    fn table_matches_the_kernel() {
        for (eps, a) in [(0.01, 0.1), (0.1, 0.05), (0.03, 0.03)] {
            let k = PpKernel { eps, a_mesh: a };
            let t = PpTable::new(k);
            let mut worst: f64 = 0.0;
            for i in 1..2000 {
                let r = k.range() * i as f64 / 2000.0;
                let (f, p) = k.pair(r);
                let (ft, pt) = t.at(r * r);
                // relative to the Newtonian pair force and potential at r
                worst = worst
                    .max((f - ft).abs() * r * r * r)
                    .max((p - pt).abs() * r);
            }
            assert!(worst < 1e-6, "eps {eps} a {a}: {worst:e}");
        }
    }
}
