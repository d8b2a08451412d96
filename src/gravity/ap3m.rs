//! Adaptive particle-particle/particle-mesh gravity (Couchman 1991; Couchman, Thomas &
//! Pearce 1995; thesis §1.4.2-1.4.3).
//!
//! Level 0 is a mesh over the whole volume (zero-padded when isolated) with reference
//! force S2(a_0), a_0 = `mesh_softening` cells. Where particles cluster, the short-range
//! pair sum would dominate; there a refinement is placed: an isolated sub-mesh, spacing
//! H / `refine_factor`, that carries the band S2(a_1) - S2(a_0) from the particles of the
//! cluster and a buffer a_0 wide around it, recursively up to `max_depth`. Every particle
//! then takes the pair correction S2(eps) - S2(a_l) at the finest level l that holds it.
//! Each particle's interaction with itself through a mesh is removed exactly.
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

use super::mesh::{self, Assignment, MeshGeometry, MARGIN};
use super::pm::{band_padding, Kernel, PmSolver, Workspace};
use super::pp::PpKernel;
use crate::backend::Backend;
use crate::domain::Domain;
use crate::neighbours::CellGrid;
use crate::Result;
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::time::Instant;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ap3mConfig {
    /// Base mesh nodes per side (0 = automatic, [`auto_mesh`] with `mesh_factor`).
    pub mesh: usize,
    pub mesh_factor: f64,
    pub assignment: Assignment,
    pub mesh_softening: f64,
    pub max_depth: usize,
    pub refine_factor: usize,
    pub refine_threshold: usize,
    pub fft_cost: f64,
}

/// What the last force evaluation did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Ap3mStats {
    /// Refinements placed at each depth (index 0 = the base mesh, always 1).
    pub meshes_per_depth: Vec<usize>,
    /// Particles whose finest level is each depth.
    pub particles_per_depth: Vec<usize>,
    pub pp_pairs: u64,
    /// Nodes of all FFT meshes (padded).
    pub fft_nodes: u64,
    /// The finest level of each target.
    pub depth_of: Vec<u8>,
    /// Wall seconds in each phase: mass assignment, FFT solve, interpolation, placement,
    /// pair forces.
    pub seconds: PhaseTimes,
    /// Every mesh of the evaluation, in the order solved.
    pub meshes: Vec<MeshRecord>,
}

/// One mesh of an evaluation: where it sits in the hierarchy and what it cost.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct MeshRecord {
    pub depth: usize,
    /// Physical nodes per side and the padded FFT size.
    pub n: usize,
    pub m: usize,
    /// Spacing relative to the parent's (1 for the base mesh).
    pub refine: f64,
    pub targets: usize,
    pub sources: usize,
    /// Targets whose finest level this is, and the pairs they summed.
    pub kept: usize,
    pub pairs: u64,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PhaseTimes {
    pub assign: f64,
    pub fft: f64,
    pub interpolate: f64,
    pub placement: f64,
    pub pairs: f64,
}

#[derive(Clone, Copy, PartialEq, Eq, Hash)]
struct SolverKey {
    n: usize,
    periodic: bool,
    fine_bits: u64,
    coarse_bits: u64,
}

pub struct Ap3m {
    pub config: Ap3mConfig,
    /// The true softening eps (S2 scale) of the pair force.
    pub eps: f64,
    /// Cached solvers and the evaluation that last used each.
    solvers: HashMap<SolverKey, (PmSolver, u64)>,
    evaluations: u64,
    work: Workspace,
    pub stats: Ap3mStats,
}

/// Evaluations a cached mesh kernel survives unused: refinements that come and go with
/// the clustering do not pile up kernels (each holds two m^3 spectra).
const KERNEL_KEEP: u64 = 8;

/// One level's particles, in its own (unwrapped) coordinates.
struct LevelSet {
    depth: usize,
    /// Global target indices and local positions.
    targets: Vec<u32>,
    tgt_pos: Vec<DVec3>,
    src_pos: Vec<DVec3>,
    src_mass: Vec<f64>,
    /// Cube the mesh must cover (centre, half-width), ignored for a periodic base.
    centre: DVec3,
    half: f64,
    /// Spacing requested for this level (children; the base derives its own).
    spacing: f64,
    /// This level's spacing relative to its parent's (children): its band runs from
    /// S2(a) to S2(refine * a).
    refine: f64,
}

/// A refinement chosen by the placement rule.
struct Core {
    /// The core's first and last chaining cells.
    cells: ([usize; 3], [usize; 3]),
    /// Spacing of the parent over that of the refinement.
    refine: f64,
}

/// The chaining grid of a level's placement: nc^3 cubic cells from `origin`.
#[derive(Default)]
struct Chain {
    origin: DVec3,
    cell: f64,
    nc: usize,
    periodic: bool,
}

impl Chain {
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

/// The result being accumulated for every target.
struct Accum {
    acc: Vec<DVec3>,
    phi: Vec<f64>,
}

impl Ap3m {
    pub fn new(config: Ap3mConfig, eps: f64) -> Ap3m {
        Ap3m {
            config,
            eps,
            solvers: HashMap::new(),
            evaluations: 0,
            work: Workspace::default(),
            stats: Ap3mStats::default(),
        }
    }

    /// The cached solver for a mesh shape, built on first use.
    fn solver(&mut self, n: usize, periodic: bool, kernel: Kernel) -> SolverKey {
        let (fine, coarse) = match kernel {
            Kernel::Full { a } => (a, 0.0),
            Kernel::Band { fine, coarse } => (fine, coarse),
        };
        let key = SolverKey {
            n,
            periodic,
            fine_bits: fine.to_bits(),
            coarse_bits: coarse.to_bits(),
        };
        let scheme = self.config.assignment;
        let now = self.evaluations;
        self.solvers
            .entry(key)
            .or_insert_with(|| (PmSolver::new(n, periodic, scheme, kernel), now))
            .1 = now;
        key
    }

    /// Accelerations and potentials (with G) at `targets` from the `sources`.
    /// `self_mass[t]` is the mass target t contributes as a source (0 if none), so its
    /// self-interaction through the meshes can be removed.
    #[allow(clippy::too_many_arguments)] // sources and targets are separate sets by design
    pub fn accelerations(
        &mut self,
        backend: &mut dyn Backend,
        g: f64,
        domain: &Domain,
        src_pos: &[DVec3],
        src_mass: &[f64],
        targets: &[DVec3],
        self_mass: &[f64],
    ) -> Result<(Vec<DVec3>, Vec<f64>)> {
        self.stats = Ap3mStats {
            depth_of: vec![0; targets.len()],
            ..Default::default()
        };
        let mut out = Accum {
            acc: vec![DVec3::ZERO; targets.len()],
            phi: vec![0.0; targets.len()],
        };
        let (centre, half) = bounding_cube(src_pos.iter().chain(targets));
        let base = LevelSet {
            depth: 0,
            targets: (0..targets.len() as u32).collect(),
            tgt_pos: targets.to_vec(),
            src_pos: src_pos.to_vec(),
            src_mass: src_mass.to_vec(),
            centre,
            half,
            spacing: 0.0,
            refine: 1.0,
        };
        let mut stack = vec![base];
        while let Some(level) = stack.pop() {
            let children = self.level(backend, domain, level, self_mass, &mut out)?;
            stack.extend(children.into_iter().rev());
        }
        for (a, p) in out.acc.iter_mut().zip(out.phi.iter_mut()) {
            *a *= g;
            *p *= g;
        }
        let now = self.evaluations;
        self.solvers
            .retain(|_, (_, used)| now - *used < KERNEL_KEEP);
        self.evaluations += 1;
        Ok((out.acc, out.phi))
    }

    /// Mesh forces of one level for its targets, placement of its refinements, and the
    /// pair forces of the targets that no refinement takes. Returns the refinements.
    fn level(
        &mut self,
        backend: &mut dyn Backend,
        domain: &Domain,
        set: LevelSet,
        self_mass: &[f64],
        out: &mut Accum,
    ) -> Result<Vec<LevelSet>> {
        let cfg = self.config.clone();
        let depth = set.depth;
        let periodic = depth == 0 && domain.periodic;
        // geometry; gravity.mesh = 0 asks for the automatic base mesh
        let base_mesh = if cfg.mesh == 0 {
            auto_mesh(set.src_pos.len(), cfg.mesh_factor)
        } else {
            cfg.mesh
        };
        let geom = if periodic {
            MeshGeometry::periodic(domain.size.x, base_mesh)
        } else if depth == 0 {
            MeshGeometry::isolated(set.centre, set.half, base_mesh)
        } else {
            let wanted = (2.0 * set.half / set.spacing).ceil() as usize + 1 + 2 * MARGIN;
            // placement allowed a node of slack for rounding, so this always fits
            let n = refinement_nodes(wanted, cfg.mesh_softening * set.refine)
                .expect("placement keeps refinements within the largest mesh");
            let half = 0.5 * (n - 1 - 2 * MARGIN) as f64 * set.spacing;
            MeshGeometry::isolated(set.centre, half, n)
        };
        let h = geom.spacing;
        let s = cfg.mesh_softening;
        let r = cfg.refine_factor as f64;
        let a = s * h;
        let kernel = if depth == 0 {
            Kernel::Full { a: s }
        } else {
            Kernel::Band {
                fine: s,
                coarse: s * set.refine,
            }
        };
        grow(&mut self.stats.meshes_per_depth, depth);
        self.stats.meshes_per_depth[depth] += 1;

        // mesh forces at this level's targets
        let clock = Instant::now();
        let node_mass = backend.assign_mass(&geom, cfg.assignment, &set.src_pos, &set.src_mass)?;
        self.stats.seconds.assign += clock.elapsed().as_secs_f64();
        let scheme = cfg.assignment;
        let key = self.solver(geom.n, periodic, kernel);
        let solver = &self.solvers.get(&key).expect("solver was just cached").0;
        self.stats.fft_nodes += (solver.m * solver.m * solver.m) as u64;
        let record = self.stats.meshes.len();
        self.stats.meshes.push(MeshRecord {
            depth,
            n: geom.n,
            m: solver.m,
            refine: set.refine,
            targets: set.targets.len(),
            sources: set.src_pos.len(),
            ..Default::default()
        });
        let clock = Instant::now();
        let fields = solver.solve(&node_mass, h, &mut self.work);
        self.stats.seconds.fft += clock.elapsed().as_secs_f64();
        let clock = Instant::now();
        let mesh_part: Vec<(DVec3, f64)> = set
            .tgt_pos
            .par_iter()
            .zip(set.targets.par_iter())
            .map(|(&x, &t)| {
                let f = mesh::interpolate(&geom, scheme, &fields, x);
                let m_self = self_mass[t as usize];
                let own = if m_self > 0.0 {
                    solver.self_field(&geom, x)
                } else {
                    [0.0; 4]
                };
                (
                    DVec3::new(
                        f[0] - m_self * own[0],
                        f[1] - m_self * own[1],
                        f[2] - m_self * own[2],
                    ),
                    f[3] - m_self * own[3],
                )
            })
            .collect();
        for (k, &t) in set.targets.iter().enumerate() {
            out.acc[t as usize] += mesh_part[k].0;
            out.phi[t as usize] += mesh_part[k].1;
        }
        self.stats.seconds.interpolate += clock.elapsed().as_secs_f64();

        // refinements
        let clock = Instant::now();
        let (children, chain) = if depth < cfg.max_depth && a / r >= 0.5 * self.eps {
            self.place_refinements(&set, &geom, a, periodic.then_some(domain))
        } else {
            (Vec::new(), Chain::default())
        };
        // which children each chaining cell can feed: a core's cells and (for sources) its
        // a-wide buffer, which lies within one cell (a <= cell); one more cell of margin
        // covers rounding. Only these are tested exactly, so the work is O(N), not
        // O(N x children), and the result is that of testing every child in order.
        let core_lists = chain.lists(&children, 1);
        let buffer_lists = chain.lists(&children, 2);
        let every: Vec<u32> = (0..children.len() as u32).collect();
        let corners: Vec<(DVec3, DVec3)> = children.iter().map(|c| chain.corners(c)).collect();
        let mut child_sets: Vec<LevelSet> = children
            .iter()
            .zip(&corners)
            .map(|(core, &(lo, hi))| LevelSet {
                depth: depth + 1,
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
        let local = |x: DVec3, centre: DVec3| {
            if periodic {
                centre + domain.separation(x, centre)
            } else {
                x
            }
        };
        let mut taken = vec![false; set.targets.len()];
        if !children.is_empty() {
            for (k, &t) in set.targets.iter().enumerate() {
                for &c in chain.candidates(&core_lists, &every, set.tgt_pos[k]) {
                    let ((lo, hi), child) = (corners[c as usize], &mut child_sets[c as usize]);
                    let x = local(set.tgt_pos[k], child.centre);
                    if x.cmpge(lo).all() && x.cmplt(hi).all() {
                        taken[k] = true;
                        child.targets.push(t);
                        child.tgt_pos.push(x);
                        break;
                    }
                }
            }
            // periodic: every image inside the buffered core, not only the one nearest its
            // centre (a core wider than L - 2a needs a source near one face beyond the other)
            let shifts: &[f64] = if periodic { &[0.0, -1.0, 1.0] } else { &[0.0] };
            for (k, &x0) in set.src_pos.iter().enumerate() {
                for &c in chain.candidates(&buffer_lists, &every, x0) {
                    let ((lo, hi), child) = (corners[c as usize], &mut child_sets[c as usize]);
                    let (blo, bhi) = (lo - DVec3::splat(a), hi + DVec3::splat(a));
                    let x = local(x0, child.centre);
                    for &sx in shifts {
                        for &sy in shifts {
                            for &sz in shifts {
                                let y = x + DVec3::new(sx, sy, sz) * domain.size;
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
        child_sets.retain(|c| !c.targets.is_empty());

        self.stats.seconds.placement += clock.elapsed().as_secs_f64();

        // pair forces for the targets this level keeps
        let clock = Instant::now();
        let keep: Vec<usize> = (0..set.targets.len()).filter(|&k| !taken[k]).collect();
        grow(&mut self.stats.particles_per_depth, depth);
        self.stats.particles_per_depth[depth] += keep.len();
        self.stats.meshes[record].kept = keep.len();
        for &k in &keep {
            self.stats.depth_of[set.targets[k] as usize] = depth as u8;
        }
        if !keep.is_empty() {
            let pp = PpKernel {
                eps: self.eps,
                a_mesh: a,
            };
            let grid_domain = if periodic {
                *domain
            } else {
                Domain::isolated()
            };
            let members: Vec<u32> = (0..set.src_pos.len() as u32).collect();
            // cells of half the range: the 5^3-cell search block wastes less than 3^3 would
            let grid = CellGrid::build(&grid_domain, &set.src_pos, &members, 0.5 * pp.range());
            let pos: Vec<DVec3> = keep.iter().map(|&k| set.tgt_pos[k]).collect();
            let (res, pairs) = backend.short_range_gravity(pp, &grid, &set.src_mass, &pos)?;
            self.stats.pp_pairs += pairs;
            self.stats.meshes[record].pairs = pairs;
            for (j, &k) in keep.iter().enumerate() {
                let t = set.targets[k] as usize;
                out.acc[t] += res[j].0;
                out.phi[t] += res[j].1;
            }
        }
        self.stats.seconds.pairs += clock.elapsed().as_secs_f64();
        Ok(child_sets)
    }

    /// The refinements to place: their cores (in this level's coordinates and in cells of
    /// the chaining grid, which is returned too) and refinement factors.
    fn place_refinements(
        &self,
        set: &LevelSet,
        geom: &MeshGeometry,
        a: f64,
        periodic: Option<&Domain>,
    ) -> (Vec<Core>, Chain) {
        let cfg = &self.config;
        // a periodic mesh's n nodes span the whole box: its cells tile [0, L)
        let extent = geom.spacing
            * (if periodic.is_some() {
                geom.n
            } else {
                geom.n - 1
            }) as f64;
        let origin = geom.origin;
        let nc = ((extent / a).floor() as usize).clamp(1, 256);
        let cell = extent / nc as f64;
        let chain = Chain {
            origin,
            cell,
            nc,
            periodic: periodic.is_some(),
        };
        let idx = |x: DVec3| chain.idx(x);
        let flat = |c: [usize; 3]| chain.flat(c);
        let mut n_src = vec![0u32; nc * nc * nc];
        let mut n_tgt = vec![0u32; nc * nc * nc];
        for &x in &set.src_pos {
            if let Some(c) = idx(x) {
                n_src[flat(c)] += 1;
            }
        }
        for &x in &set.tgt_pos {
            if let Some(c) = idx(x) {
                n_tgt[flat(c)] += 1;
            }
        }
        let neighbours = |c: [usize; 3], f: &mut dyn FnMut([usize; 3])| {
            for dx in -1i64..=1 {
                for dy in -1i64..=1 {
                    for dz in -1i64..=1 {
                        let q = [c[0] as i64 + dx, c[1] as i64 + dy, c[2] as i64 + dz];
                        if periodic.is_some() {
                            let w = |v: i64| v.rem_euclid(nc as i64) as usize;
                            f([w(q[0]), w(q[1]), w(q[2])]);
                        } else if q.iter().all(|&v| (0..nc as i64).contains(&v)) {
                            f([q[0] as usize, q[1] as usize, q[2] as usize]);
                        }
                    }
                }
            }
        };
        let mut n27 = vec![0u64; nc * nc * nc];
        let mut flagged = vec![false; nc * nc * nc];
        for i in 0..nc {
            for j in 0..nc {
                for k in 0..nc {
                    let c = [i, j, k];
                    if n_tgt[flat(c)] == 0 {
                        continue;
                    }
                    let mut sum = 0u64;
                    neighbours(c, &mut |q| sum += n_src[flat(q)] as u64);
                    n27[flat(c)] = sum;
                    flagged[flat(c)] = sum > cfg.refine_threshold as u64;
                }
            }
        }
        // clusters of flagged cells (26-connected, not across a periodic edge)
        let mut seen = vec![false; nc * nc * nc];
        let mut boxes: Vec<([usize; 3], [usize; 3], u64)> = Vec::new();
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
                for dx in -1i64..=1 {
                    for dy in -1i64..=1 {
                        for dz in -1i64..=1 {
                            let q = [c[0] as i64 + dx, c[1] as i64 + dy, c[2] as i64 + dz];
                            if q.iter().all(|&v| (0..nc as i64).contains(&v)) {
                                let qf = flat([q[0] as usize, q[1] as usize, q[2] as usize]);
                                if flagged[qf] && !seen[qf] {
                                    seen[qf] = true;
                                    stack.push(qf);
                                }
                            }
                        }
                    }
                }
            }
            boxes.push((lo, hi, 0));
        }
        // merge overlapping boxes until none overlap
        loop {
            let mut merged = false;
            'outer: for p in 0..boxes.len() {
                for q in p + 1..boxes.len() {
                    let (a0, a1, _) = boxes[p];
                    let (b0, b1, _) = boxes[q];
                    if (0..3).all(|d| a0[d] <= b1[d] && b0[d] <= a1[d]) {
                        let lo = [a0[0].min(b0[0]), a0[1].min(b0[1]), a0[2].min(b0[2])];
                        let hi = [a1[0].max(b1[0]), a1[1].max(b1[1]), a1[2].max(b1[2])];
                        boxes[p] = (lo, hi, 0);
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
        // split clusters too large for the largest refinement mesh at factor 2 along their
        // longest axis, so every piece can be refined (a large clustered region becomes a
        // tiling of refinements rather than none)
        let largest_side = (largest_refinement(cfg.mesh_softening * 2.0) - 2 - 2 * MARGIN) as f64
            * geom.spacing
            / 2.0;
        let mut pieces = Vec::new();
        let mut todo: Vec<([usize; 3], [usize; 3])> =
            boxes.into_iter().map(|(lo, hi, _)| (lo, hi)).collect();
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
        // keep the refinements that pay for themselves: per piece, the core (all its
        // flagged cells, or only those over 2, 4 or 8 times the threshold) and the factor
        // that save the most
        let r = cfg.refine_factor as f64;
        let mut cores = Vec::new();
        for (lo, hi) in pieces {
            let cells = |lo: [usize; 3], hi: [usize; 3]| {
                (lo[0]..=hi[0]).flat_map(move |i| {
                    (lo[1]..=hi[1]).flat_map(move |j| (lo[2]..=hi[2]).map(move |k| [i, j, k]))
                })
            };
            let mut best: Option<(f64, [usize; 3], [usize; 3], f64)> = None;
            for dense in [1, 2, 4, 8] {
                let cut = dense as u64 * cfg.refine_threshold as u64;
                let (mut c_lo, mut c_hi) = ([usize::MAX; 3], [0usize; 3]);
                for c in cells(lo, hi).filter(|&c| n_tgt[flat(c)] > 0 && n27[flat(c)] > cut) {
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
                    pp_cost += n_tgt[f] as f64 * n27[f] as f64;
                    particles += n_tgt[f] as f64 + n_src[f] as f64;
                }
                let side = (0..3)
                    .map(|d| (c_hi[d] + 1 - c_lo[d]) as f64 * cell)
                    .fold(0.0, f64::max)
                    + 2.0 * a;
                // every factor from refine_factor down to 1.5 in steps of a half (so the
                // band kernels stay few and cached) whose mesh the largest FFT can hold;
                // one node of slack absorbs the rounding of the core's corners
                let wanted = |f: f64| (side / (geom.spacing / f)).ceil() as usize + 2 + 2 * MARGIN;
                let factors = (3..=(2.0 * r).floor() as usize)
                    .rev()
                    .map(|k| k as f64 / 2.0);
                for factor in factors {
                    let Some(n_child) =
                        refinement_nodes(wanted(factor), cfg.mesh_softening * factor)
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
            if let Some((_, lo, hi, refine)) = best {
                cores.push(Core {
                    cells: (lo, hi),
                    refine,
                });
            }
        }
        (cores, chain)
    }
}

/// Smallest and largest base mesh [`auto_mesh`] gives.
pub const MIN_BASE_MESH: usize = 16;
pub const MAX_BASE_MESH: usize = 256;

/// The meshes of an evaluation as `depth:n(m)xrefine kept/targets`, identical meshes at a
/// depth counted once (`3 x ...`, kept and targets summed).
pub fn mesh_summary(meshes: &[MeshRecord]) -> String {
    let mut groups: Vec<(&MeshRecord, usize, usize, usize)> = Vec::new();
    for m in meshes {
        match groups
            .iter_mut()
            .find(|g| (g.0.depth, g.0.n, g.0.m, g.0.refine) == (m.depth, m.n, m.m, m.refine))
        {
            Some(g) => {
                g.1 += 1;
                g.2 += m.kept;
                g.3 += m.targets;
            }
            None => groups.push((m, 1, m.kept, m.targets)),
        }
    }
    groups
        .iter()
        .map(|(m, count, kept, targets)| {
            let times = if *count > 1 {
                format!("{count} x ")
            } else {
                String::new()
            };
            format!(
                "{times}{}:{}({})x{} {kept}/{targets}",
                m.depth, m.n, m.m, m.refine
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The default of `gravity.mesh_factor`: for a filled volume 1.4 N^(1/3) nodes per side is
/// about 0.36 particles per cell, where the doubled FFT mesh and the pair sum within
/// a_0 = 5 cells cost about the same (measured with `galmix bench gravity`). A centrally
/// concentrated system that fills little of its box (the Evrard sphere) gains from a finer
/// one: params/evrard.toml sets 2.8 (BENCHMARKS.md, "Evrard runs to t = 3").
pub const DEFAULT_MESH_FACTOR: f64 = 1.4;

/// Nodes per side of the AP3M base mesh for N particles: the 2,3,5-smooth size nearest
/// factor N^(1/3) (ties to the smaller), clamped to [`MIN_BASE_MESH`, `MAX_BASE_MESH`]; the
/// cap keeps the zero-padded FFT at most 512^3.
pub fn auto_mesh(n_particles: usize, factor: f64) -> usize {
    let target = factor * (n_particles.max(1) as f64).cbrt();
    let above = super::fft3::good_size(target.ceil() as usize);
    let below = (1..=target.floor().max(1.0) as usize)
        .rev()
        .find(|&m| super::fft3::good_size(m) == m)
        .unwrap_or(1);
    let nearest = if target - below as f64 <= above as f64 - target {
        below
    } else {
        above
    };
    nearest.clamp(MIN_BASE_MESH, MAX_BASE_MESH)
}

/// The cost of one more mesh level per particle it holds (assignment, interpolation and
/// the removal of the self-field), in the units of the pair cost (the 27-cell source
/// counts, about six per pair evaluated). `galmix bench gravity` measured about 0.16 us per
/// particle and level against 3-4 ns per unit, 40 to 55 units; 60 leans towards fewer
/// levels, whose other costs (the grid for the pairs, the kernels) this does not count.
const LEVEL_COST_PER_PARTICLE: f64 = 60.0;

/// The largest FFT of a refinement (its padded size): 192^3 complex values are 113 MB.
const MAX_REFINEMENT_FFT: usize = 192;
/// The fewest nodes per side a refinement gets.
const MIN_REFINEMENT: usize = 16;

/// Nodes per side of a refinement that needs `wanted`, with band kernel reach `coarse`
/// cells: the FFT size is the smallest 2,3,5-smooth m >= wanted + padding, and the mesh
/// takes all of it (n = m - padding), so no FFT node is wasted and the sizes that occur
/// are few enough for their kernels to be cached. None beyond [`MAX_REFINEMENT_FFT`].
fn refinement_nodes(wanted: usize, coarse: f64) -> Option<usize> {
    let pad = band_padding(coarse);
    let m = super::fft3::good_size(wanted.max(MIN_REFINEMENT) + pad);
    (m <= MAX_REFINEMENT_FFT).then(|| m - pad)
}

/// The most nodes per side a refinement with band reach `coarse` cells can have.
fn largest_refinement(coarse: f64) -> usize {
    MAX_REFINEMENT_FFT - band_padding(coarse)
}

fn grow<T: Default + Clone>(v: &mut Vec<T>, depth: usize) {
    if v.len() <= depth {
        v.resize(depth + 1, T::default());
    }
}

/// Centre and half-width of the smallest cube (slightly enlarged) around the points.
fn bounding_cube<'a>(points: impl Iterator<Item = &'a DVec3>) -> (DVec3, f64) {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for p in points {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    if !lo.is_finite() {
        return (DVec3::ZERO, 1.0);
    }
    let half = 0.5 * (hi - lo).max_element() * (1.0 + 1e-6) + 1e-12;
    (0.5 * (lo + hi), half)
}
