//! The neighbour grid (and, in `smoothing_tree`, the tree that finds the pairs within
//! 2 max(h_i, h_j) exactly): particles sorted by cell (a counting sort, O(N)), rebuilt every step,
//! and the fixed-order range query every SPH pass is written once on top of.
//!
//! The visiting order of a query depends only on positions, never on thread scheduling,
//! which keeps every sum built on it deterministic.

pub mod rows;
pub mod smoothing_tree;

use crate::domain::Domain;
use glam::DVec3;

/// Most cells per member particle; bounds the grid's memory for clustered or spread-out sets.
const MAX_CELLS_PER_PARTICLE: usize = 2;

pub struct CellGrid {
    domain: Domain,
    origin: DVec3,
    /// Cell side per axis.
    cell: DVec3,
    dims: [usize; 3],
    /// cell_start[c]..cell_start[c+1] indexes `members`/`sorted_pos` for cell c.
    cell_start: Vec<u32>,
    /// Particle indices (into the caller's arrays), sorted by cell, then by index.
    members: Vec<u32>,
    sorted_pos: Vec<DVec3>,
}

/// What [`CellGrid::find_within`] found for one query: the first `len` entries of each
/// column, in the query's order. The columns only grow, so a buffer kept across
/// queries stops allocating.
#[derive(Default)]
pub struct Found {
    slot: Vec<u32>,
    dx: Vec<DVec3>,
    r2: Vec<f64>,
    len: usize,
}

impl Found {
    /// The sorted slots found (members `CellGrid::members()[k]`).
    pub fn slots(&self) -> &[u32] {
        &self.slot[..self.len]
    }
    /// Their separations x - x_k (minimum image).
    pub fn dx(&self) -> &[DVec3] {
        &self.dx[..self.len]
    }
    /// Their squared distances.
    pub fn r2(&self) -> &[f64] {
        &self.r2[..self.len]
    }
    fn make_room(&mut self, n: usize) {
        if self.r2.len() < n {
            let n = n.max(2 * self.r2.len());
            self.slot.resize(n, 0);
            self.dx.resize(n, DVec3::ZERO);
            self.r2.resize(n, 0.0);
        }
    }
}

/// A grid's frame without its members: the corner, the cell sides and the cells per axis
/// `CellGrid::build` chooses (a device that sorts the members itself takes this).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridFrame {
    pub origin: DVec3,
    pub cell: DVec3,
    pub dims: [usize; 3],
}

impl GridFrame {
    /// The frame of a grid over `members` (indices into `pos`) with cells close to
    /// `cell_size`: the periodic box, or the members' bounds padded by 1e-9 of their
    /// extent, in cells grown until there are at most MAX_CELLS_PER_PARTICLE per member.
    pub fn of(domain: &Domain, pos: &[DVec3], members: &[u32], cell_size: f64) -> GridFrame {
        let n = members.len().max(1);
        let (origin, extent) = if domain.periodic {
            (DVec3::ZERO, domain.size)
        } else {
            let mut lo = DVec3::splat(f64::INFINITY);
            let mut hi = DVec3::splat(f64::NEG_INFINITY);
            for &m in members {
                lo = lo.min(pos[m as usize]);
                hi = hi.max(pos[m as usize]);
            }
            if members.is_empty() {
                lo = DVec3::ZERO;
                hi = DVec3::ONE;
            }
            let pad = 1e-9 * (hi - lo).max_element().max(1e-30);
            (lo - pad, (hi - lo) + 2.0 * pad)
        };
        let mut size = cell_size.max(1e-300);
        let max_cells = MAX_CELLS_PER_PARTICLE * n;
        let dims_for = |s: f64| -> [usize; 3] {
            let d = |e: f64| ((e / s).floor() as usize).clamp(1, 1 << 20);
            [d(extent.x), d(extent.y), d(extent.z)]
        };
        let mut dims = dims_for(size);
        while dims[0] * dims[1] * dims[2] > max_cells {
            size *= 1.25;
            dims = dims_for(size);
        }
        let cell = DVec3::new(
            extent.x / dims[0] as f64,
            extent.y / dims[1] as f64,
            extent.z / dims[2] as f64,
        );
        GridFrame { origin, cell, dims }
    }
}

impl CellGrid {
    /// Build a grid over `members` (indices into `pos`) with cells close to `cell_size`.
    pub fn build(domain: &Domain, pos: &[DVec3], members: &[u32], cell_size: f64) -> CellGrid {
        let GridFrame { origin, cell, dims } = GridFrame::of(domain, pos, members, cell_size);
        let mut grid = CellGrid {
            domain: *domain,
            origin,
            cell,
            dims,
            cell_start: Vec::new(),
            members: Vec::new(),
            sorted_pos: Vec::new(),
        };
        let ncell = dims[0] * dims[1] * dims[2];
        // a member outside a periodic box is filed where the queries look for it, at
        // its image in the box
        let cell_of: Vec<u32> = members
            .iter()
            .map(|&m| grid.cell_index(pos[m as usize]) as u32)
            .collect();
        let mut start = vec![0u32; ncell + 1];
        for &c in &cell_of {
            start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut sorted = vec![0u32; members.len()];
        for (k, &c) in cell_of.iter().enumerate() {
            sorted[fill[c as usize] as usize] = members[k];
            fill[c as usize] += 1;
        }
        grid.sorted_pos = sorted.iter().map(|&m| pos[m as usize]).collect();
        grid.members = sorted;
        grid.cell_start = start;
        grid
    }

    /// Its corner, cell sides and cells per axis.
    pub fn frame(&self) -> GridFrame {
        GridFrame {
            origin: self.origin,
            cell: self.cell,
            dims: self.dims,
        }
    }

    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }
    pub fn cell_size(&self) -> DVec3 {
        self.cell
    }
    /// Corner of cell (0, 0, 0).
    pub fn origin(&self) -> DVec3 {
        self.origin
    }
    pub fn periodic_size(&self) -> Option<DVec3> {
        self.domain.periodic.then_some(self.domain.size)
    }
    /// cell_start[c]..cell_start[c + 1] are the sorted slots of cell c (flat index
    /// (ix dims[1] + iy) dims[2] + iz).
    pub fn cell_start(&self) -> &[u32] {
        &self.cell_start
    }
    /// The member (caller's index) in each sorted slot.
    pub fn members(&self) -> &[u32] {
        &self.members
    }
    pub fn sorted_pos(&self) -> &[DVec3] {
        &self.sorted_pos
    }

    fn cell_coords(&self, x: DVec3) -> [i64; 3] {
        let r = (x - self.origin) / self.cell;
        let c = |v: f64, d: usize| (v.floor() as i64).clamp(0, d as i64 - 1);
        [
            c(r.x, self.dims[0]),
            c(r.y, self.dims[1]),
            c(r.z, self.dims[2]),
        ]
    }

    fn flat(&self, c: [i64; 3]) -> usize {
        (c[0] as usize * self.dims[1] + c[1] as usize) * self.dims[2] + c[2] as usize
    }

    /// Cell index range along one axis covering [x - radius, x + radius], as offsets to
    /// wrap (periodic) or a clamped range (isolated).
    fn axis_range(&self, centre: i64, reach: i64, d: usize) -> (i64, i64) {
        if self.domain.periodic {
            if 2 * reach + 1 >= d as i64 {
                (0, d as i64 - 1)
            } else {
                (centre - reach, centre + reach)
            }
        } else {
            ((centre - reach).max(0), (centre + reach).min(d as i64 - 1))
        }
    }

    /// Call `f(j, dx, r2)` for every member j with |x - x_j| < radius, dx = x - x_j
    /// (minimum image), in a fixed order: by cell, then by index.
    #[inline]
    pub fn for_each_within(&self, x: DVec3, radius: f64, mut f: impl FnMut(u32, DVec3, f64)) {
        self.for_each_slot_within(x, radius, |k, dx, r2| f(self.members[k], dx, r2));
    }

    /// As [`CellGrid::for_each_within`], but passing the sorted slot k (member
    /// `members()[k]`); [`CellGrid::find_within`] gathers the same slots into buffers.
    #[inline]
    fn for_each_slot_within(&self, x: DVec3, radius: f64, mut f: impl FnMut(usize, DVec3, f64)) {
        let r2max = radius * radius;
        self.for_each_cell_in_reach(x, radius, |s, e| {
            for k in s..e {
                let dx = self.domain.separation(x, self.sorted_pos[k]);
                let r2 = dx.length_squared();
                if r2 < r2max {
                    f(k, dx, r2);
                }
            }
        });
    }

    /// The slots of [`CellGrid::for_each_slot_within`], in its order, into `found`
    /// (emptied first). No branch per candidate: each is written at the end and kept
    /// (the end moved past it) when within the radius, so that a dense cloud's test
    /// costs no mispredictions.
    #[inline]
    pub fn find_within(&self, x: DVec3, radius: f64, found: &mut Found) {
        let r2max = radius * radius;
        let mut n = 0;
        self.for_each_cell_in_reach(x, radius, |s, e| {
            found.make_room(n + (e - s));
            for k in s..e {
                let dx = self.domain.separation(x, self.sorted_pos[k]);
                let r2 = dx.length_squared();
                found.slot[n] = k as u32;
                found.dx[n] = dx;
                found.r2[n] = r2;
                n += (r2 < r2max) as usize;
            }
        });
        found.len = n;
    }

    /// Call `f(s, e)` for the slot range s..e of every cell within `radius` of x, in
    /// the fixed order the queries visit them.
    #[inline]
    fn for_each_cell_in_reach(&self, x: DVec3, radius: f64, mut f: impl FnMut(usize, usize)) {
        let c = self.cell_coords(self.domain.wrap(x));
        let reach = |k: usize| (radius / self.cell[k]).ceil() as i64;
        let (x0, x1) = self.axis_range(c[0], reach(0), self.dims[0]);
        let (y0, y1) = self.axis_range(c[1], reach(1), self.dims[1]);
        let (z0, z1) = self.axis_range(c[2], reach(2), self.dims[2]);
        // a range never reaches more than one box length past either end (axis_range), so
        // one add or subtract wraps it; no division in the innermost loops
        let wrap = |v: i64, d: usize| {
            let d = d as i64;
            (if v < 0 {
                v + d
            } else if v >= d {
                v - d
            } else {
                v
            }) as usize
        };
        let [_, d1, d2] = self.dims;
        for ix in x0..=x1 {
            let wx = wrap(ix, self.dims[0]);
            for iy in y0..=y1 {
                let row = (wx * d1 + wrap(iy, d1)) * d2;
                for iz in z0..=z1 {
                    let cell = row + wrap(iz, d2);
                    f(
                        self.cell_start[cell] as usize,
                        self.cell_start[cell + 1] as usize,
                    );
                }
            }
        }
    }

    /// The flat index of the cell holding x (clamped to the grid).
    pub fn cell_index(&self, x: DVec3) -> usize {
        self.flat(self.cell_coords(self.domain.wrap(x)))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A uniform deviate in [0, 1) from a 64-bit linear congruential generator, for test
    /// particle sets that need no external crate.
    pub(crate) fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    /// n points uniform in the box [0, side).
    pub(crate) fn random_points(seed: &mut u64, n: usize, side: DVec3) -> Vec<DVec3> {
        (0..n)
            .map(|_| DVec3::new(lcg(seed), lcg(seed), lcg(seed)) * side)
            .collect()
    }

    /// The grid query finds exactly what a brute-force loop finds (the naive oracle).
    #[test]
    fn matches_brute_force() {
        for periodic in [false, true] {
            let dom = if periodic {
                Domain::periodic(DVec3::new(1.0, 2.0, 1.5))
            } else {
                Domain::isolated()
            };
            let pos = random_points(&mut 7, 2000, DVec3::new(1.0, 2.0, 1.5));
            let members: Vec<u32> = (0..pos.len() as u32).collect();
            let grid = CellGrid::build(&dom, &pos, &members, 0.1);
            for i in (0..pos.len()).step_by(37) {
                for radius in [0.05, 0.2, 0.45] {
                    let mut found = Vec::new();
                    grid.for_each_within(pos[i], radius, |j, _, _| found.push(j));
                    found.sort_unstable();
                    let expect: Vec<u32> = (0..pos.len() as u32)
                        .filter(|&j| dom.separation(pos[i], pos[j as usize]).length() < radius)
                        .collect();
                    assert_eq!(found, expect, "periodic={periodic} i={i} r={radius}");
                }
            }
        }
    }

    /// The branch-free gather finds what the visiting query does, in its order, with the
    /// same separations and distances.
    #[test]
    fn find_within_is_the_query_in_its_order() {
        let mut found = Found::default();
        for periodic in [false, true] {
            let side = DVec3::new(1.0, 2.0, 1.5);
            let dom = if periodic {
                Domain::periodic(side)
            } else {
                Domain::isolated()
            };
            let pos = random_points(&mut 5, 2000, side);
            let members: Vec<u32> = (0..pos.len() as u32).collect();
            let grid = CellGrid::build(&dom, &pos, &members, 0.1);
            for i in (0..pos.len()).step_by(29) {
                for radius in [0.05, 0.2, 0.45] {
                    let mut expect = Vec::new();
                    grid.for_each_slot_within(pos[i], radius, |k, dx, r2| {
                        expect.push((k as u32, dx, r2))
                    });
                    grid.find_within(pos[i], radius, &mut found);
                    let got: Vec<(u32, DVec3, f64)> = (found.slots().iter())
                        .zip(found.dx())
                        .zip(found.r2())
                        .map(|((&k, &dx), &r2)| (k, dx, r2))
                        .collect();
                    assert_eq!(got, expect, "periodic={periodic} i={i} r={radius}");
                }
            }
        }
    }

    /// Members drifted just out of a periodic box (not yet wrapped) are found from every
    /// side, as by brute force over the minimum image.
    #[test]
    fn members_outside_a_periodic_box_are_found_at_their_images() {
        let side = DVec3::new(1.0, 0.8, 1.2);
        let dom = Domain::periodic(side);
        let mut pos = random_points(&mut 11, 3000, side);
        for (k, x) in pos.iter_mut().enumerate().step_by(5) {
            // a twentieth of a cell past the far face, or before the near one
            let e = DVec3::splat(0.005);
            *x = if k % 2 == 0 {
                *x + side + e
            } else {
                *x - side - e
            };
        }
        let members: Vec<u32> = (0..pos.len() as u32).collect();
        let grid = CellGrid::build(&dom, &pos, &members, 0.1);
        for i in (0..pos.len()).step_by(7) {
            let mut found = Vec::new();
            grid.for_each_within(pos[i], 0.15, |j, _, _| found.push(j));
            found.sort_unstable();
            let expect: Vec<u32> = (0..pos.len() as u32)
                .filter(|&j| dom.separation(pos[i], pos[j as usize]).length() < 0.15)
                .collect();
            assert_eq!(found, expect, "i={i}");
        }
    }
}
