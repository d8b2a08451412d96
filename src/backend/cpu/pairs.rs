//! The neighbour-pair driver of the CPU backend. Every SPH sum (the density, the hydro
//! force, the tracer's interpolation and force) is a per-pair term of src/sph or
//! src/tracers folded over one particle's pairs; this module says which pairs, in which
//! order, and runs the particles in parallel.
//!
//! Two sets of pairs, as in HYDRA: the gather set of i, the gas within 2h_i (the density;
//! it comes from the smoothing-length search), and the symmetric set, the gas within
//! 2 max(h_i, h_j) (the force and the interpolation). For a gas particle the symmetric set
//! is its gather list L_i, then the transpose {j : i ∈ L_j} less what L_i already holds;
//! for a point that is not gas (a tracer) it is searched on the grid. Each particle's pairs
//! are visited by one worker in a fixed order, so no sum depends on the thread count.

use crate::domain::Domain;
use crate::neighbours::CellGrid;
use crate::sph::kernel::SUPPORT;
use crate::sph::smoothing_length::Scratch;
use glam::DVec3;
use rayon::prelude::*;

/// A pair seen from particle i: the neighbour j, dx = x_i - x_j (minimum image) and
/// r2 = |dx|^2.
#[derive(Clone, Copy, Debug)]
pub struct Pair {
    pub j: usize,
    pub dx: DVec3,
    pub r2: f64,
}

/// `sum(scratch, i)` for every target i, in parallel with one search scratch per worker;
/// the results in the targets' order.
pub fn each_target<R, F>(targets: &[u32], sum: F) -> Vec<R>
where
    R: Send,
    F: Fn(&mut Scratch, usize) -> R + Sync + Send,
{
    targets
        .par_iter()
        .map_init(Scratch::default, |scratch, &i| sum(scratch, i as usize))
        .collect()
}

/// The gather lists of the last density pass (CSR by particle index) and their transpose.
#[derive(Default)]
pub struct NeighbourLists {
    /// list[start[i]..start[i + 1]]: the neighbours of gas particle i in the density pass.
    start: Vec<u32>,
    list: Vec<u32>,
    /// rev[rev_start[i]..rev_start[i + 1]]: the gas particles whose list holds i.
    rev_start: Vec<u32>,
    rev: Vec<u32>,
}

impl NeighbourLists {
    /// The lists of `owners[k]` (ascending particle indices) from `lists[k]`, and their
    /// transpose in owner order, for `n` particles.
    pub fn build(&mut self, n: usize, owners: &[u32], lists: &[Vec<u32>]) {
        self.start = vec![0; n + 1];
        for (&i, nb) in owners.iter().zip(lists) {
            self.start[i as usize + 1] = nb.len() as u32;
        }
        for i in 0..n {
            self.start[i + 1] += self.start[i];
        }
        self.list.clear();
        self.list.resize(self.start[n] as usize, 0);
        let mut rev_count = vec![0u32; n + 1];
        for (&i, nb) in owners.iter().zip(lists) {
            let s = self.start[i as usize] as usize;
            self.list[s..s + nb.len()].copy_from_slice(nb);
            for &j in nb {
                rev_count[j as usize + 1] += 1;
            }
        }
        for i in 0..n {
            rev_count[i + 1] += rev_count[i];
        }
        self.rev_start = rev_count.clone();
        self.rev.clear();
        self.rev.resize(self.rev_start[n] as usize, 0);
        for &i in owners {
            let i = i as usize;
            for &j in &self.list[self.start[i] as usize..self.start[i + 1] as usize] {
                let slot = &mut rev_count[j as usize];
                self.rev[*slot as usize] = i as u32;
                *slot += 1;
            }
        }
    }

    /// L_i: the gas within 2h_i of gas particle i, in grid order.
    fn gather(&self, i: usize) -> &[u32] {
        &self.list[self.start[i] as usize..self.start[i + 1] as usize]
    }

    /// The symmetric pairs of gas particle i whose gather radius is `reach` (2h_i): L_i,
    /// then the particles whose lists hold i and that lie at `reach` or beyond.
    pub fn pairs<'a>(
        &'a self,
        i: usize,
        pos: &'a [DVec3],
        domain: Domain,
        reach: f64,
    ) -> GasPairs<'a> {
        GasPairs {
            own: self.gather(i),
            transpose: &self.rev[self.rev_start[i] as usize..self.rev_start[i + 1] as usize],
            x: pos[i],
            pos,
            domain,
            reach2: reach.powi(2),
        }
    }
}

/// A particle's pairs, visited in a fixed order.
pub trait PairSet {
    fn for_each(self, f: impl FnMut(Pair));
}

impl PairSet for &[Pair] {
    #[inline]
    fn for_each(self, f: impl FnMut(Pair)) {
        self.iter().copied().for_each(f);
    }
}

/// The symmetric pairs of a gas particle at x, from [`NeighbourLists::pairs`].
pub struct GasPairs<'a> {
    own: &'a [u32],
    transpose: &'a [u32],
    x: DVec3,
    pos: &'a [DVec3],
    domain: Domain,
    reach2: f64,
}

impl PairSet for GasPairs<'_> {
    #[inline]
    fn for_each(self, mut f: impl FnMut(Pair)) {
        let pair = |j: u32| {
            let dx = self.domain.separation(self.x, self.pos[j as usize]);
            Pair {
                j: j as usize,
                dx,
                r2: dx.length_squared(),
            }
        };
        for &j in self.own {
            f(pair(j));
        }
        for &j in self.transpose {
            let p = pair(j);
            if p.r2 >= self.reach2 {
                f(p);
            }
        }
    }
}

/// The symmetric pairs of a point x of smoothing length h over the gas on `grid` (`h_gas`
/// indexed like the particles), in grid order: every j with r < 2 max(h, h_j) within a
/// reach widened from 2h to twice the largest h_j it holds until that is stable. A j
/// with r < 2h_j beyond every such reach (no gas nearer x has an h as large) is missed.
pub fn pairs_at(grid: &CellGrid, x: DVec3, h: f64, h_gas: &[f64]) -> Vec<Pair> {
    let mut reach = SUPPORT * h;
    loop {
        let mut h_max: f64 = 0.0;
        grid.for_each_within(x, reach, |j, _, _| h_max = h_max.max(h_gas[j as usize]));
        if SUPPORT * h_max <= reach {
            break;
        }
        reach = SUPPORT * h_max;
    }
    let mut pairs = Vec::new();
    grid.for_each_within(x, reach, |j, dx, r2| {
        let hj = h_gas[j as usize];
        if r2 < (SUPPORT * h).powi(2) || r2 < (SUPPORT * hj).powi(2) {
            pairs.push(Pair {
                j: j as usize,
                dx,
                r2,
            });
        }
    });
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbours::tests::{lcg, random_points};

    /// The symmetric pairs of the lists and of the grid search against brute-force loops
    /// over every pair (the naive oracle): each j with r < 2 max(h_i, h_j) exactly once
    /// (for the grid search, within its widened reach), with dx = x_i - x_j.
    #[test]
    fn symmetric_pairs_match_brute_force() {
        for domain in [Domain::isolated(), Domain::periodic(DVec3::ONE)] {
            let mut s = 11u64;
            let n = 1500;
            let pos = random_points(&mut s, n, DVec3::ONE);
            let h: Vec<f64> = (0..n).map(|_| 0.02 + 0.06 * lcg(&mut s)).collect();
            let owners: Vec<u32> = (0..n as u32).collect();
            let near = |i: usize, j: usize, reach: f64| {
                j != i && domain.separation(pos[i], pos[j]).length() < reach
            };
            let lists: Vec<Vec<u32>> = (0..n)
                .map(|i| {
                    (0..n as u32)
                        .filter(|&j| near(i, j as usize, SUPPORT * h[i]))
                        .collect()
                })
                .collect();
            let mut nl = NeighbourLists::default();
            nl.build(n, &owners, &lists);
            let grid = CellGrid::build(&domain, &pos, &owners, 0.05);
            for i in (0..n).step_by(7) {
                let expect: Vec<usize> = (0..n)
                    .filter(|&j| near(i, j, SUPPORT * h[i].max(h[j])))
                    .collect();
                let check = |mut pairs: Vec<Pair>, expect: &[usize]| {
                    for p in &pairs {
                        let dx = domain.separation(pos[i], pos[p.j]);
                        assert!((p.dx - dx).length() < 1e-12 && p.r2 == p.dx.length_squared());
                    }
                    pairs.sort_by_key(|p| p.j);
                    let found: Vec<usize> = pairs.iter().map(|p| p.j).collect();
                    assert_eq!(found, expect, "i={i}");
                };
                let mut found = Vec::new();
                nl.pairs(i, &pos, domain, SUPPORT * h[i])
                    .for_each(|p| found.push(p));
                check(found, &expect);
                // the reach of the search at x_i by brute force
                let mut reach = SUPPORT * h[i];
                loop {
                    let h_max = (0..n)
                        .filter(|&j| domain.separation(pos[i], pos[j]).length() < reach)
                        .fold(0.0, |m: f64, j| m.max(h[j]));
                    if SUPPORT * h_max <= reach {
                        break;
                    }
                    reach = SUPPORT * h_max;
                }
                let expect: Vec<usize> = expect
                    .into_iter()
                    .filter(|&j| domain.separation(pos[i], pos[j]).length() < reach)
                    .collect();
                // x_i is on the grid too: itself excluded by hand
                let at = pairs_at(&grid, pos[i], h[i], &h);
                check(at.into_iter().filter(|p| p.j != i).collect(), &expect);
            }
        }
    }
}
