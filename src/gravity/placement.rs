//! Where AP3M places its refinements, and which particles each refinement takes.
//!
//! Placement rule: on a chaining grid of cell a_l, a cell is flagged when it holds targets
//! and its 27-cell neighbourhood more than `refine_threshold` sources (the pairs each of its
//! particles would sum). Flagged cells joined by a face, edge or corner form a cluster;
//! overlapping bounding boxes are merged and boxes too large for the largest mesh split.
//! For each box, the candidate cores are the bounding boxes of its cells over 1, 2, 4 and 8
//! times the threshold, and the candidate factors every half step from `refine_factor`
//! down to 1.5. A candidate costs
//! ```text
//!   fft_cost * 3 m^3 log2(m^3)                       (the sub-mesh's FFTs)
//!   + LEVEL_COST_PER_PARTICLE * (targets + sources)  (assignment, interpolation)
//!   + P / factor^3                                   (the pairs left at the finer scale)
//! ```
//! with P the pair cost of its core at this level; the candidate that saves most over P
//! is placed, none if none saves. Sub-mesh sizes fill 2,3,5-smooth FFTs (n = m - padding).
//!
//! A refinement takes the targets inside its core and the sources inside the core grown by
//! the parent's mesh softening a (the reach of the band it carries).

use super::ap3m::{Ap3mConfig, LevelSet};
use super::mesh::{MeshGeometry, MARGIN};
use super::pm::band_padding;
use crate::domain::Domain;
use glam::DVec3;

/// The cost of one more mesh level per particle it holds (assignment, interpolation and
/// the removal of the self-field), in the units of the pair cost (the 27-cell source
/// counts, about six per pair evaluated); BENCHMARKS.md ("The placement cost model") has
/// the timings it was set from. It leans towards fewer levels, whose other costs (the grid
/// for the pairs, the kernels) it does not count.
const LEVEL_COST_PER_PARTICLE: f64 = 60.0;

/// The largest FFT of a refinement (its padded size): 192^3 complex values are 113 MB.
const MAX_REFINEMENT_FFT: usize = 192;
/// The fewest nodes per side a refinement gets.
const MIN_REFINEMENT: usize = 16;

/// Nodes per side of a refinement that needs `wanted`, with band kernel reach `coarse`
/// cells: the FFT size is the smallest 2,3,5-smooth m >= wanted + padding, and the mesh
/// takes all of it (n = m - padding), so no FFT node is wasted and the sizes that occur
/// are few enough for their kernels to be cached. None beyond [`MAX_REFINEMENT_FFT`].
pub(super) fn refinement_nodes(wanted: usize, coarse: f64) -> Option<usize> {
    let pad = band_padding(coarse);
    let m = super::fft3::good_size(wanted.max(MIN_REFINEMENT) + pad);
    (m <= MAX_REFINEMENT_FFT).then(|| m - pad)
}

/// The most nodes per side a refinement with band reach `coarse` cells can have.
fn largest_refinement(coarse: f64) -> usize {
    MAX_REFINEMENT_FFT - band_padding(coarse)
}

/// A refinement chosen by the placement rule.
pub(super) struct Core {
    /// The core's first and last chaining cells.
    cells: ([usize; 3], [usize; 3]),
    /// Spacing of the parent over that of the refinement.
    refine: f64,
}

/// The first and last cell of a box of chaining cells.
type CellBox = ([usize; 3], [usize; 3]);

/// The chaining grid of a level's placement: nc^3 cubic cells from `origin`.
#[derive(Default)]
pub(super) struct Chain {
    origin: DVec3,
    cell: f64,
    nc: usize,
    periodic: bool,
}

impl Chain {
    /// The grid over a level's mesh, of cells no smaller than `a` (at most 256 per side).
    fn over(geom: &MeshGeometry, a: f64, periodic: bool) -> Chain {
        // a periodic mesh's n nodes span the whole box: its cells tile [0, L)
        let extent = geom.spacing * (if periodic { geom.n } else { geom.n - 1 }) as f64;
        let nc = ((extent / a).floor() as usize).clamp(1, 256);
        Chain {
            origin: geom.origin,
            cell: extent / nc as f64,
            nc,
            periodic,
        }
    }

    /// The cell holding x (wrapped when periodic; None outside an isolated grid).
    fn idx(&self, x: DVec3) -> Option<[usize; 3]> {
        let s = (x - self.origin) / self.cell;
        let c = |v: f64| {
            let i = v.floor() as i64;
            if self.periodic {
                Some(i.rem_euclid(self.nc as i64) as usize)
            } else if (0..self.nc as i64).contains(&i) {
                Some(i as usize)
            } else {
                None
            }
        };
        Some([c(s.x)?, c(s.y)?, c(s.z)?])
    }

    fn flat(&self, c: [usize; 3]) -> usize {
        (c[0] * self.nc + c[1]) * self.nc + c[2]
    }

    /// The cells of the 27-cell neighbourhood of c (wrapped when periodic, clipped when
    /// isolated), in a fixed order.
    fn neighbours(&self, c: [usize; 3], f: &mut dyn FnMut([usize; 3])) {
        let nc = self.nc as i64;
        for dx in -1i64..=1 {
            for dy in -1i64..=1 {
                for dz in -1i64..=1 {
                    let q = [c[0] as i64 + dx, c[1] as i64 + dy, c[2] as i64 + dz];
                    if self.periodic {
                        let w = |v: i64| v.rem_euclid(nc) as usize;
                        f([w(q[0]), w(q[1]), w(q[2])]);
                    } else if q.iter().all(|&v| (0..nc).contains(&v)) {
                        f([q[0] as usize, q[1] as usize, q[2] as usize]);
                    }
                }
            }
        }
    }

    /// The lower and upper corners of a core, in the level's coordinates.
    fn corners(&self, core: &Core) -> (DVec3, DVec3) {
        let (lo, hi) = core.cells;
        let at = |c: [usize; 3], o: f64| {
            self.origin + DVec3::new(c[0] as f64 + o, c[1] as f64 + o, c[2] as f64 + o) * self.cell
        };
        (at(lo, 0.0), at(hi, 1.0))
    }

    /// The cores listed for the cell of x, or all of them when x is off the grid.
    fn candidates<'a>(&self, lists: &'a [Vec<u32>], every: &'a [u32], x: DVec3) -> &'a [u32] {
        match self.idx(x) {
            Some(c) if !lists.is_empty() => &lists[self.flat(c)],
            _ => every,
        }
    }

    /// For every cell, the cores (by index, ascending) whose cells grown by `margin` hold it.
    fn lists(&self, cores: &[Core], margin: i64) -> Vec<Vec<u32>> {
        if cores.is_empty() {
            return Vec::new();
        }
        let nc = self.nc as i64;
        let mut lists = vec![Vec::new(); self.nc * self.nc * self.nc];
        let range = |lo: usize, hi: usize| -> Vec<usize> {
            let (a, b) = (lo as i64 - margin, hi as i64 + margin);
            let mut v: Vec<usize> = if self.periodic {
                (a..=b).map(|i| i.rem_euclid(nc) as usize).collect()
            } else {
                (a.max(0)..=b.min(nc - 1)).map(|i| i as usize).collect()
            };
            v.sort_unstable();
            v.dedup();
            v
        };
        for (n, core) in cores.iter().enumerate() {
            let (lo, hi) = core.cells;
            let (xs, ys, zs) = (
                range(lo[0], hi[0]),
                range(lo[1], hi[1]),
                range(lo[2], hi[2]),
            );
            for &i in &xs {
                for &j in &ys {
                    for &k in &zs {
                        lists[self.flat([i, j, k])].push(n as u32);
                    }
                }
            }
        }
        lists
    }
}

/// Per chaining cell: sources, targets, the sources of its 27-cell neighbourhood (cells
/// holding targets only) and whether that exceeds the threshold.
struct Counts {
    n_src: Vec<u32>,
    n_tgt: Vec<u32>,
    n27: Vec<u64>,
    flagged: Vec<bool>,
}

impl Counts {
    fn new(chain: &Chain, set: &LevelSet, refine_threshold: usize) -> Counts {
        let nc = chain.nc;
        let mut n_src = vec![0u32; nc * nc * nc];
        let mut n_tgt = vec![0u32; nc * nc * nc];
        for &x in &set.src_pos {
            if let Some(c) = chain.idx(x) {
                n_src[chain.flat(c)] += 1;
            }
        }
        for &x in &set.tgt_pos {
            if let Some(c) = chain.idx(x) {
                n_tgt[chain.flat(c)] += 1;
            }
        }
        let mut n27 = vec![0u64; nc * nc * nc];
        let mut flagged = vec![false; nc * nc * nc];
        for i in 0..nc {
            for j in 0..nc {
                for k in 0..nc {
                    let c = chain.flat([i, j, k]);
                    if n_tgt[c] == 0 {
                        continue;
                    }
                    let mut sum = 0u64;
                    chain.neighbours([i, j, k], &mut |q| sum += n_src[chain.flat(q)] as u64);
                    n27[c] = sum;
                    flagged[c] = sum > refine_threshold as u64;
                }
            }
        }
        Counts {
            n_src,
            n_tgt,
            n27,
            flagged,
        }
    }
}

/// The bounding boxes of the clusters of flagged cells (26-connected, not across a
/// periodic edge), in the order of their first cell.
fn clusters(chain: &Chain, flagged: &[bool]) -> Vec<CellBox> {
    let nc = chain.nc;
    let mut seen = vec![false; nc * nc * nc];
    let mut boxes = Vec::new();
    let isolated = Chain {
        periodic: false,
        ..*chain
    };
    for start in 0..nc * nc * nc {
        if !flagged[start] || seen[start] {
            continue;
        }
        let mut lo = [usize::MAX; 3];
        let mut hi = [0usize; 3];
        let mut stack = vec![start];
        seen[start] = true;
        while let Some(f) = stack.pop() {
            let c = [f / (nc * nc), (f / nc) % nc, f % nc];
            for d in 0..3 {
                lo[d] = lo[d].min(c[d]);
                hi[d] = hi[d].max(c[d]);
            }
            isolated.neighbours(c, &mut |q| {
                let qf = chain.flat(q);
                if flagged[qf] && !seen[qf] {
                    seen[qf] = true;
                    stack.push(qf);
                }
            });
        }
        boxes.push((lo, hi));
    }
    boxes
}

/// Merge overlapping boxes (the first overlapping pair, repeatedly) until none overlap.
fn merge_overlapping(boxes: &mut Vec<CellBox>) {
    loop {
        let mut merged = false;
        'outer: for p in 0..boxes.len() {
            for q in p + 1..boxes.len() {
                let (a0, a1) = boxes[p];
                let (b0, b1) = boxes[q];
                if (0..3).all(|d| a0[d] <= b1[d] && b0[d] <= a1[d]) {
                    let lo = [a0[0].min(b0[0]), a0[1].min(b0[1]), a0[2].min(b0[2])];
                    let hi = [a1[0].max(b1[0]), a1[1].max(b1[1]), a1[2].max(b1[2])];
                    boxes[p] = (lo, hi);
                    boxes.remove(q);
                    merged = true;
                    break 'outer;
                }
            }
        }
        if !merged {
            break;
        }
    }
}

/// Split boxes wider (with the buffer a on each side) than `largest_side` in halves along
/// their longest axis until every piece fits, so a large clustered region becomes a
/// tiling of refinements rather than none. The pieces come sorted.
fn split_large(boxes: Vec<CellBox>, cell: f64, a: f64, largest_side: f64) -> Vec<CellBox> {
    let mut pieces = Vec::new();
    let mut todo = boxes;
    while let Some((lo, hi)) = todo.pop() {
        let ext = |d: usize| hi[d] + 1 - lo[d];
        let axis = (0..3).max_by_key(|&d| (ext(d), 2 - d)).unwrap_or(0);
        if ext(axis) as f64 * cell + 2.0 * a <= largest_side || ext(axis) < 2 {
            pieces.push((lo, hi));
        } else {
            let mid = lo[axis] + ext(axis) / 2;
            let (mut hi_a, mut lo_b) = (hi, lo);
            hi_a[axis] = mid - 1;
            lo_b[axis] = mid;
            todo.push((lo_b, hi));
            todo.push((lo, hi_a));
        }
    }
    pieces.sort();
    pieces
}

/// Every cell of a box, x slowest.
fn cells(lo: [usize; 3], hi: [usize; 3]) -> impl Iterator<Item = [usize; 3]> {
    (lo[0]..=hi[0]).flat_map(move |i| {
        (lo[1]..=hi[1]).flat_map(move |j| (lo[2]..=hi[2]).map(move |k| [i, j, k]))
    })
}

/// The refinement of one piece that pays for itself best, if any: the core (all its
/// flagged cells, or only those over 2, 4 or 8 times the threshold) and the factor that
/// save the most.
fn best_core(
    cfg: &Ap3mConfig,
    chain: &Chain,
    counts: &Counts,
    spacing: f64,
    a: f64,
    (lo, hi): CellBox,
) -> Option<Core> {
    let r = cfg.refine_factor as f64;
    let flat = |c: [usize; 3]| chain.flat(c);
    let mut best: Option<(f64, [usize; 3], [usize; 3], f64)> = None;
    for dense in [1, 2, 4, 8] {
        let cut = dense as u64 * cfg.refine_threshold as u64;
        let (mut c_lo, mut c_hi) = ([usize::MAX; 3], [0usize; 3]);
        for c in cells(lo, hi).filter(|&c| counts.n_tgt[flat(c)] > 0 && counts.n27[flat(c)] > cut) {
            for d in 0..3 {
                c_lo[d] = c_lo[d].min(c[d]);
                c_hi[d] = c_hi[d].max(c[d]);
            }
        }
        if c_lo[0] == usize::MAX {
            break;
        }
        let (mut pp_cost, mut particles) = (0.0, 0.0);
        for c in cells(c_lo, c_hi) {
            let f = flat(c);
            pp_cost += counts.n_tgt[f] as f64 * counts.n27[f] as f64;
            particles += counts.n_tgt[f] as f64 + counts.n_src[f] as f64;
        }
        let side = (0..3)
            .map(|d| (c_hi[d] + 1 - c_lo[d]) as f64 * chain.cell)
            .fold(0.0, f64::max)
            + 2.0 * a;
        // every factor from refine_factor down to 1.5 in steps of a half (so the band
        // kernels stay few and cached) whose mesh the largest FFT can hold; one node of
        // slack absorbs the rounding of the core's corners
        let wanted = |f: f64| (side / (spacing / f)).ceil() as usize + 2 + 2 * MARGIN;
        let factors = (3..=(2.0 * r).floor() as usize)
            .rev()
            .map(|k| k as f64 / 2.0);
        for factor in factors {
            let Some(n_child) = refinement_nodes(wanted(factor), cfg.mesh_softening * factor)
            else {
                continue;
            };
            let m = (n_child + band_padding(cfg.mesh_softening * factor)) as f64;
            let nodes = m * m * m;
            let cost = cfg.fft_cost * 3.0 * nodes * nodes.log2()
                + LEVEL_COST_PER_PARTICLE * particles
                + pp_cost / factor.powi(3);
            let saving = pp_cost - cost;
            if saving > 0.0 && best.is_none_or(|b| saving > b.0) {
                best = Some((saving, c_lo, c_hi, factor));
            }
        }
    }
    best.map(|(_, lo, hi, refine)| Core {
        cells: (lo, hi),
        refine,
    })
}

/// The refinements to place: their cores (in this level's coordinates and in cells of
/// the chaining grid, which is returned too) and refinement factors.
pub(super) fn place_refinements(
    cfg: &Ap3mConfig,
    set: &LevelSet,
    geom: &MeshGeometry,
    a: f64,
    periodic: bool,
) -> (Vec<Core>, Chain) {
    let chain = Chain::over(geom, a, periodic);
    let counts = Counts::new(&chain, set, cfg.refine_threshold);
    let mut boxes = clusters(&chain, &counts.flagged);
    merge_overlapping(&mut boxes);
    // pieces of a cluster too large for the largest refinement mesh at factor 2
    let largest_side =
        (largest_refinement(cfg.mesh_softening * 2.0) - 2 - 2 * MARGIN) as f64 * geom.spacing / 2.0;
    let pieces = split_large(boxes, chain.cell, a, largest_side);
    let cores = pieces
        .into_iter()
        .filter_map(|piece| best_core(cfg, &chain, &counts, geom.spacing, a, piece))
        .collect();
    (cores, chain)
}

/// A particle's position in the frame of a refinement centred at `centre`: the image
/// nearest it when the level is periodic.
fn local(x: DVec3, centre: DVec3, periodic: Option<&Domain>) -> DVec3 {
    match periodic {
        Some(domain) => centre + domain.separation(x, centre),
        None => x,
    }
}

/// The particle sets of the refinements `cores` of level `set` (spacing h, mesh softening
/// a), those with no target dropped, and which of the level's targets they took.
///
/// Which children each chaining cell can feed: a core's cells and (for sources) its
/// a-wide buffer, which lies within one cell (a <= cell); one more cell of margin covers
/// rounding. Only these are tested exactly, so the work is O(N), not O(N x children), and
/// the result is that of testing every child in order.
pub(super) fn route(
    set: &LevelSet,
    cores: &[Core],
    chain: &Chain,
    a: f64,
    h: f64,
    periodic: Option<&Domain>,
) -> (Vec<LevelSet>, Vec<bool>) {
    let core_lists = chain.lists(cores, 1);
    let buffer_lists = chain.lists(cores, 2);
    let every: Vec<u32> = (0..cores.len() as u32).collect();
    let corners: Vec<(DVec3, DVec3)> = cores.iter().map(|c| chain.corners(c)).collect();
    let mut children: Vec<LevelSet> = cores
        .iter()
        .zip(&corners)
        .map(|(core, &(lo, hi))| LevelSet {
            depth: set.depth + 1,
            targets: Vec::new(),
            tgt_pos: Vec::new(),
            src_pos: Vec::new(),
            src_mass: Vec::new(),
            centre: 0.5 * (lo + hi),
            half: 0.5 * (hi - lo).max_element() + a,
            spacing: h / core.refine,
            refine: core.refine,
        })
        .collect();
    let mut taken = vec![false; set.targets.len()];
    if !cores.is_empty() {
        for (k, &t) in set.targets.iter().enumerate() {
            for &c in chain.candidates(&core_lists, &every, set.tgt_pos[k]) {
                let ((lo, hi), child) = (corners[c as usize], &mut children[c as usize]);
                let x = local(set.tgt_pos[k], child.centre, periodic);
                if x.cmpge(lo).all() && x.cmplt(hi).all() {
                    taken[k] = true;
                    child.targets.push(t);
                    child.tgt_pos.push(x);
                    break;
                }
            }
        }
        let buffered = |c: u32| {
            let (lo, hi) = corners[c as usize];
            (lo - DVec3::splat(a), hi + DVec3::splat(a))
        };
        share_sources(
            set,
            chain,
            &buffer_lists,
            &every,
            buffered,
            periodic,
            &mut children,
        );
    }
    children.retain(|c| !c.targets.is_empty());
    (children, taken)
}

/// Every source inside a child's buffered core `buffered(c)` joins child c. Periodic:
/// every image inside, not only the one nearest its centre (a core wider than L - 2a needs
/// a source near one face beyond the other).
fn share_sources(
    set: &LevelSet,
    chain: &Chain,
    buffer_lists: &[Vec<u32>],
    every: &[u32],
    buffered: impl Fn(u32) -> (DVec3, DVec3),
    periodic: Option<&Domain>,
    children: &mut [LevelSet],
) {
    let shifts: &[f64] = if periodic.is_some() {
        &[0.0, -1.0, 1.0]
    } else {
        &[0.0]
    };
    let size = periodic.map_or(DVec3::ZERO, |d| d.size);
    for (k, &x0) in set.src_pos.iter().enumerate() {
        for &c in chain.candidates(buffer_lists, every, x0) {
            let ((blo, bhi), child) = (buffered(c), &mut children[c as usize]);
            let x = local(x0, child.centre, periodic);
            for &sx in shifts {
                for &sy in shifts {
                    for &sz in shifts {
                        let y = x + DVec3::new(sx, sy, sz) * size;
                        if y.cmpge(blo).all() && y.cmplt(bhi).all() {
                            child.src_pos.push(y);
                            child.src_mass.push(set.src_mass[k]);
                        }
                    }
                }
            }
        }
    }
}
