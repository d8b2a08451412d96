//! Short-range pair forces (the PP of P3M): the true S2 force of softening eps minus the
//! mesh's reference force S2(a_mesh), for pairs closer than max(eps, a_mesh). With the mesh
//! supplying S2(a_mesh), mesh + PP reproduces the eps-softened Newtonian force.

use super::softening;
use crate::neighbours::{CellGrid, Found};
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
    range2: f64,
    lookup: Lookup,
    values: Box<Values>,
}

const TABLE: usize = 4096;

/// (F/r, phi) of S2(a_mesh) at x_k = k dx, k = 0..=TABLE, over [0, a_mesh^2]; of fixed
/// length, so that `Lookup::slot`'s clamped index needs no bounds check.
type Values = [(f64, f64); TABLE + 1];

/// What a lookup needs besides the table: the softening, a_mesh^2 and the table's 1/dx.
#[derive(Clone, Copy)]
struct Lookup {
    eps: f64,
    a2: f64,
    inv_dx: f64,
}

impl PpTable {
    pub fn new(kernel: PpKernel) -> PpTable {
        let a = kernel.a_mesh;
        let dx = a * a / TABLE as f64;
        let mut values = Box::new([(0.0, 0.0); TABLE + 1]);
        for (k, v) in values.iter_mut().enumerate() {
            // the S2 forms are finite at r = 0; sample just off it
            let r = (k as f64 * dx).sqrt().max(1e-9 * a);
            *v = (softening::force_over_r(r, a), softening::potential(r, a));
        }
        PpTable {
            range2: kernel.range() * kernel.range(),
            lookup: Lookup {
                eps: kernel.eps,
                a2: a * a,
                inv_dx: 1.0 / dx,
            },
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
        self.lookup.force(&self.values, x)
    }

    /// phi of the correction at r^2 = x (0 < x < range^2).
    #[inline]
    pub fn potential_at(&self, x: f64) -> f64 {
        let newtonian = |r: f64| -1.0 / r;
        let phi = |v: &(f64, f64)| v.1;
        let lookup = self.lookup;
        lookup.correction(&self.values, x, softening::potential, newtonian, phi)
    }

    /// F/r of the correction at each r^2 of `r2` (0 where r^2 = 0), into `f`, in a loop
    /// of its own: with AVX2 where the CPU has it, four at a time (the bits are the
    /// scalar loop's).
    #[inline]
    fn forces_into(&self, r2: &[f64], f: &mut Vec<f64>) {
        f.resize(r2.len(), 0.0);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above
            return unsafe { forces_avx2(self.lookup, &self.values, r2, f) };
        }
        forces(self.lookup, &self.values, r2, f)
    }

    pub fn range2(&self) -> f64 {
        self.range2
    }
}

impl Lookup {
    /// F/r of the correction at r^2 = x > 0, and 0 at x = 0.
    #[inline(always)]
    fn force_or_zero(self, values: &Values, x: f64) -> f64 {
        let f = self.force(values, x);
        if x > 0.0 {
            f
        } else {
            0.0
        }
    }

    /// F/r of the correction at r^2 = x.
    #[inline(always)]
    fn force(self, values: &Values, x: f64) -> f64 {
        let newtonian = |r: f64| {
            let inv = 1.0 / r;
            inv * inv * inv
        };
        self.correction(values, x, softening::force_over_r, newtonian, |v| v.0)
    }

    /// One quantity of the correction at r^2 = x: S2(eps) by its exact form (Newtonian
    /// from eps on) less S2(a_mesh) from the table's component `part` (Newtonian beyond
    /// a_mesh). Both sides are computed and one selected (the index clamped to the
    /// table), so that a loop of these vectorises.
    #[inline(always)]
    fn correction(
        self,
        values: &Values,
        x: f64,
        exact: fn(f64, f64) -> f64,
        newtonian: impl Fn(f64) -> f64,
        part: impl Fn(&(f64, f64)) -> f64,
    ) -> f64 {
        let r = x.sqrt();
        let newton = newtonian(r);
        let softened = exact(r, self.eps);
        let v = if r < self.eps { softened } else { newton };
        let (k, t) = self.slot(x);
        let (v0, v1) = (part(&values[k]), part(&values[k + 1]));
        let tabulated = v0 + t * (v1 - v0);
        v - if x < self.a2 { tabulated } else { newton }
    }

    /// The table's interval holding x and the fraction of it below x.
    #[inline(always)]
    fn slot(self, x: f64) -> (usize, f64) {
        // x >= 0: truncation to i32 (saturating, packed in SIMD) is the floor, then clamped
        let s = x * self.inv_dx;
        let k = (s as i32).clamp(0, TABLE as i32 - 1);
        (k as usize, s - k as f64)
    }
}

/// The loop of `PpTable::forces_into`. Out of line, so that the compiler knows its table,
/// r^2 and output apart and vectorises it.
#[inline(never)]
fn forces(lookup: Lookup, values: &Values, r2: &[f64], f: &mut [f64]) {
    forces_loop(lookup, values, r2, f)
}

/// `forces` compiled for AVX2 (no FMA: the products and sums round as the scalar loop's).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn forces_avx2(lookup: Lookup, values: &Values, r2: &[f64], f: &mut [f64]) {
    forces_loop(lookup, values, r2, f)
}

/// The one body of `forces` and `forces_avx2`, inlined into each.
#[inline(always)]
fn forces_loop(lookup: Lookup, values: &Values, r2: &[f64], f: &mut [f64]) {
    for (f, &x) in f.iter_mut().zip(r2) {
        *f = lookup.force_or_zero(values, x);
    }
}

/// The sources within range of one target, in the order the grid visits them (their
/// slots, separations dx = x - x_j and r^2), their masses, and the correction's F/r at
/// each.
#[derive(Default)]
struct Sources {
    found: Found,
    mass: Vec<f64>,
    force: Vec<f64>,
}

/// PP acceleration and potential (per unit G) at each target from the sources on `grid`
/// (`mass` indexed like the grid's members). `self_mass[t]` is the mass target t
/// contributes as a source (0 if none): the sources at r = 0 add the correction's finite
/// potential there (no force) less the target's own, so a coincident pair keeps its
/// potential and the target alone adds nothing of its own.
/// Returns also the number of pairs evaluated. Targets are visited in the grid's cell
/// order and the masses read in its slot order, so neighbouring targets walk the same
/// cells while they are in cache; each target's sum is the same whatever the order.
/// Each target gathers its sources, takes the correction at all of them in one
/// vectorised pass, then sums m_j F_j dx_j in the grid's order, one term after another.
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
        .map_init(Sources::default, |src, &(_, t)| {
            grid.find_within(targets[t as usize], range, &mut src.found);
            let (dx, r2) = (src.found.dx(), src.found.r2());
            src.mass.clear();
            src.mass
                .extend(src.found.slots().iter().map(|&k| slot_mass[k as usize]));
            // F/r is 0 at r = 0, so that a coincident source adds exactly nothing here
            table.forces_into(r2, &mut src.force);
            let mut acc = DVec3::ZERO;
            for ((&dx, &m), &f) in dx.iter().zip(&src.mass).zip(&src.force) {
                acc -= dx * (m * f);
            }
            let mut coincident = 0.0;
            let mut pairs = 0u64;
            for (&r2, &m) in r2.iter().zip(&src.mass) {
                if r2 > 0.0 {
                    pairs += 1;
                } else {
                    coincident += m;
                }
            }
            let mut phi = 0.0;
            if potential {
                for (&r2, &m) in r2.iter().zip(&src.mass) {
                    if r2 > 0.0 {
                        phi += m * table.potential_at(r2);
                    }
                }
                let others = coincident - self_mass[t as usize];
                if others > 0.0 {
                    phi += others * kernel.pair(0.0).1;
                }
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

    const KERNEL: PpKernel = PpKernel {
        eps: 0.05,
        a_mesh: 0.12,
    };

    /// A cloud of n points with masses 1 to `kinds`, point `copy` repeated at the end
    /// (a coincident pair), and its grid for KERNEL's pairs.
    fn cloud(n: usize, kinds: usize, copy: usize) -> (Vec<DVec3>, Vec<f64>, CellGrid) {
        let mut pos: Vec<DVec3> = (0..n)
            .map(|i| {
                let t = i as f64;
                DVec3::new((t * 0.37).sin(), (t * 0.61).cos(), (t * 0.23).sin()) * 0.3
            })
            .collect();
        pos.push(pos[copy]);
        let mass: Vec<f64> = (0..pos.len()).map(|i| 1.0 + (i % kinds) as f64).collect();
        let members: Vec<u32> = (0..pos.len() as u32).collect();
        let grid = CellGrid::build(&Domain::isolated(), &pos, &members, 0.5 * KERNEL.range());
        (pos, mass, grid)
    }

    /// The pair sum without its potential: the same accelerations bit for bit, and zeros,
    /// for a cloud with a coincident pair.
    #[test]
    fn the_sum_without_the_potential_keeps_the_accelerations() {
        let (pos, mass, grid) = cloud(300, 5, 7);
        let (with, pairs) = short_range(KERNEL, &grid, &mass, &pos, &mass, true);
        let (without, pairs_without) = short_range(KERNEL, &grid, &mass, &pos, &mass, false);
        assert!(pairs > 1000 && pairs == pairs_without);
        assert!(with.iter().any(|r| r.1 != 0.0));
        for (w, o) in with.iter().zip(&without) {
            assert_eq!(w.0, o.0);
            assert_eq!(o.1, 0.0);
        }
    }

    /// The pair sum is the pairs' terms added one after another in the grid's order
    /// (each its scalar correction), bit for bit, with a coincident pair among them.
    #[test]
    fn the_sum_is_the_pairs_term_by_term() {
        let (pos, mass, grid) = cloud(400, 7, 11);
        let (sum, _) = short_range(KERNEL, &grid, &mass, &pos, &mass, false);
        let table = PpTable::new(KERNEL);
        for (x, got) in pos.iter().zip(&sum) {
            let mut acc = DVec3::ZERO;
            grid.for_each_within(*x, KERNEL.range(), |j, dx, r2| {
                if r2 > 0.0 {
                    acc -= dx * (mass[j as usize] * table.force_at(r2));
                }
            });
            assert_eq!(got.0, acc);
        }
    }

    /// The vectorised loop (AVX2 where the CPU has it) gives the scalar correction's bits
    /// on every side of eps, a_mesh and the table's end, and 0 at r = 0.
    #[test]
    fn the_vector_loop_is_the_scalar_correction_bit_for_bit() {
        for (eps, a) in [(0.05, 0.12), (0.3, 0.29), (0.3, 0.52)] {
            let table = PpTable::new(PpKernel { eps, a_mesh: a });
            let r2: Vec<f64> = (0..5000)
                .map(|k| (k as f64 * 1.3e-4 * eps.max(a)).powi(2))
                .collect();
            let mut f = Vec::new();
            table.forces_into(&r2, &mut f);
            assert_eq!(f[0], 0.0);
            for (&x, &got) in r2.iter().zip(&f).skip(1) {
                assert_eq!(got.to_bits(), table.force_at(x).to_bits(), "x={x}");
            }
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
