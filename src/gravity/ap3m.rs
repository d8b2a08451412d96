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
//! A level's mesh field is interpolated at its targets before its refinements are
//! placed, and its pair sums follow; where the backend sums the two in one pass
//! (`MeshOps::sums_mesh_with_pairs`, the GPU) the placement comes first and the pass
//! takes every target, the pairs for those no refinement took; its own field through
//! the mesh is still removed on the host.
//!
//! Where the refinements go and which particles each takes: [`super::placement`].

use super::level_pairs::LevelPairs;
use super::mesh::{MeshGeometry, MARGIN};
use super::mesh_ops::MeshOps;
use super::placement::{self, Chain};
use super::pm::{Kernel, PmSolver, Workspace};
use super::solver::Part;
use crate::domain::Domain;
use crate::Result;
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashMap;
use std::time::Instant;

/// The AP3M configuration is the `[gravity]` table itself: the solver reads its AP3M keys
/// (`mesh` through `fft_cost`); the pair softening comes as `eps` to [`Ap3m::new`].
pub type Ap3mConfig = super::params::GravityParams;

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
pub(super) struct SolverKey {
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
    /// The part of the field the next evaluation computes (`Part::Long`: the base mesh's;
    /// `Part::Short`: the refinements and pair corrections; `Part::ShortAcceleration`:
    /// theirs without the potential).
    pub part: Part,
}

/// Evaluations a cached mesh kernel survives unused. A hierarchical block makes one
/// evaluation per tick, and its ticks' active sets ask for different refinements in turn
/// (up to ~20 shapes at Model 63, 10%), so kernels are kept for many evaluations and
/// bounded by their memory instead ([`KERNEL_CACHE_BYTES`]).
const KERNEL_KEEP: u64 = 1024;
/// The most memory the cached kernels hold (each four (m/2 + 1)^3 real spectra: 8.8 MB
/// for m = 128, so seven such): beyond it the least recently used go first, except those
/// of the evaluation just made.
const KERNEL_CACHE_BYTES: usize = 64 << 20;

/// One level's particles, in its own (unwrapped) coordinates.
pub(super) struct LevelSet {
    pub(super) depth: usize,
    /// Global target indices and local positions.
    pub(super) targets: Vec<u32>,
    pub(super) tgt_pos: Vec<DVec3>,
    pub(super) src_pos: Vec<DVec3>,
    pub(super) src_mass: Vec<f64>,
    /// Cube the mesh must cover (centre, half-width), ignored for a periodic base.
    pub(super) centre: DVec3,
    pub(super) half: f64,
    /// Spacing requested for this level (children; the base derives its own).
    pub(super) spacing: f64,
    /// This level's spacing relative to its parent's (children): its band runs from
    /// S2(a) to S2(refine * a).
    pub(super) refine: f64,
}

/// A level's mesh once solved: its geometry, its solver and its node fields.
pub(super) struct SolvedMesh<'a> {
    pub(super) geom: &'a MeshGeometry,
    pub(super) key: SolverKey,
    pub(super) fields: &'a [[f64; 4]],
}

/// The result being accumulated for every target.
pub(super) struct Accum {
    pub(super) acc: Vec<DVec3>,
    pub(super) phi: Vec<f64>,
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
            part: Part::Whole,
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
        backend: &mut dyn MeshOps,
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
            // a refinement that holds none of the targets changes no answer (most hold
            // none of a hierarchical tick's few active particles)
            if level.depth > 0 && level.targets.is_empty() {
                continue;
            }
            let children = self.level(backend, domain, level, self_mass, &mut out)?;
            stack.extend(children.into_iter().rev());
        }
        out.acc.iter_mut().for_each(|a| *a *= g);
        if self.part.wants_potential() {
            out.phi.iter_mut().for_each(|p| *p *= g);
        } else {
            // what the meshes' unwritten phi nodes gave is not a potential
            out.phi.fill(0.0);
        }
        self.prune_kernels();
        self.evaluations += 1;
        Ok((out.acc, out.phi))
    }

    /// Drop the kernels unused for [`KERNEL_KEEP`] evaluations, then the least recently
    /// used ones while the cache holds more than [`KERNEL_CACHE_BYTES`].
    fn prune_kernels(&mut self) {
        let now = self.evaluations;
        self.solvers
            .retain(|_, (_, used)| now - *used < KERNEL_KEEP);
        let bytes = |s: &PmSolver| s.kernel_bytes();
        let mut held: usize = self.solvers.values().map(|(s, _)| bytes(s)).sum();
        while held > KERNEL_CACHE_BYTES {
            // ties broken by the key so the choice does not depend on the map's order
            let oldest = self
                .solvers
                .iter()
                .filter(|(_, (_, used))| *used < now)
                .min_by_key(|(k, (_, used))| (*used, k.n, k.fine_bits, k.coarse_bits, k.periodic))
                .map(|(k, (s, _))| (*k, bytes(s)));
            let Some((key, size)) = oldest else { break };
            self.solvers.remove(&key);
            held -= size;
        }
    }

    /// Mesh forces of one level for its targets, placement of its refinements, and the
    /// pair forces of the targets that no refinement takes. Returns the refinements.
    fn level(
        &mut self,
        backend: &mut dyn MeshOps,
        domain: &Domain,
        set: LevelSet,
        self_mass: &[f64],
        out: &mut Accum,
    ) -> Result<Vec<LevelSet>> {
        let cfg = self.config.clone();
        let depth = set.depth;
        let periodic = depth == 0 && domain.periodic;
        let geom = level_geometry(&cfg, &set, domain, periodic);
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
        let (record, solved) = if depth == 0 && self.part.is_short() {
            (self.skip_mesh(&geom, &set), None)
        } else {
            let (record, key, fields) = self.solve_mesh(backend, &geom, periodic, kernel, &set)?;
            (record, Some((key, fields)))
        };
        // a backend that sums the mesh's field with the pairs interpolates it there,
        // once the placement has said which targets the pairs are for
        let fold = backend.sums_mesh_with_pairs() && (depth > 0 || self.part == Part::Whole);
        let mesh = solved.as_ref().map(|(key, fields)| SolvedMesh {
            geom: &geom,
            key: *key,
            fields,
        });
        if let (Some(mesh), false) = (&mesh, fold) {
            self.interpolate_mesh(backend, mesh, &set, self_mass, out)?;
        }
        if depth == 0 && self.part == Part::Long {
            self.recycle(solved);
            return Ok(Vec::new());
        }

        let clock = Instant::now();
        let (cores, chain) = if depth < cfg.max_depth && a / r >= 0.5 * self.eps {
            placement::place_refinements(&cfg, &set, &geom, a, periodic)
        } else {
            (Vec::new(), Chain::default())
        };
        let (children, taken) =
            placement::route(&set, &cores, &chain, a, h, periodic.then_some(domain));
        self.stats.seconds.placement += clock.elapsed().as_secs_f64();

        let level = LevelPairs {
            periodic,
            a,
            set: &set,
            taken: &taken,
            record,
        };
        match mesh.filter(|_| fold) {
            Some(mesh) => self.folded_forces(backend, domain, &level, &mesh, self_mass, out)?,
            None => self.pair_forces(backend, domain, &level, self_mass, out)?,
        }
        self.recycle(solved);
        Ok(children)
    }

    /// A level's node fields, once read, kept for the next solve.
    fn recycle(&mut self, solved: Option<(SolverKey, Vec<[f64; 4]>)>) {
        if let Some((_, fields)) = solved {
            self.work.recycle(fields);
        }
    }

    /// A solved mesh's field interpolated at all the level's targets by the backend,
    /// each target's own field through the mesh removed, into `out`.
    pub(super) fn interpolate_mesh(
        &mut self,
        backend: &mut dyn MeshOps,
        mesh: &SolvedMesh,
        set: &LevelSet,
        self_mass: &[f64],
        out: &mut Accum,
    ) -> Result<()> {
        let clock = Instant::now();
        let scheme = self.config.assignment;
        let at_targets = backend.interpolate(mesh.geom, scheme, mesh.fields, &set.tgt_pos)?;
        let order: Vec<u32> = (0..set.targets.len() as u32).collect();
        self.add_mesh_part(mesh, set, &order, Some(&at_targets), self_mass, out);
        self.stats.seconds.interpolate += clock.elapsed().as_secs_f64();
        Ok(())
    }

    /// Mass assignment and FFT solve of one level's mesh: the index of its record in the
    /// stats, its solver and its node fields.
    fn solve_mesh(
        &mut self,
        backend: &mut dyn MeshOps,
        geom: &MeshGeometry,
        periodic: bool,
        kernel: Kernel,
        set: &LevelSet,
    ) -> Result<(usize, SolverKey, Vec<[f64; 4]>)> {
        let scheme = self.config.assignment;
        let clock = Instant::now();
        let node_mass = backend.assign_mass(geom, scheme, &set.src_pos, &set.src_mass)?;
        self.stats.seconds.assign += clock.elapsed().as_secs_f64();
        let key = self.solver(geom.n, periodic, kernel);
        let solver = &self.solvers.get(&key).expect("solver was just cached").0;
        self.stats.fft_nodes += (solver.m * solver.m * solver.m) as u64;
        let record = self.stats.meshes.len();
        self.stats.meshes.push(MeshRecord {
            depth: set.depth,
            n: geom.n,
            m: solver.m,
            refine: set.refine,
            targets: set.targets.len(),
            sources: set.src_pos.len(),
            ..Default::default()
        });
        let clock = Instant::now();
        let potential = self.part.wants_potential();
        let fields = solver.solve(&node_mass, geom.spacing, &mut self.work, potential);
        self.stats.seconds.fft += clock.elapsed().as_secs_f64();
        Ok((record, key, fields))
    }

    /// The mesh's field `at` the level's targets `order[j]` (None where it came summed
    /// with the pairs) less each target's own field through the mesh, into `out`.
    pub(super) fn add_mesh_part(
        &self,
        mesh: &SolvedMesh,
        set: &LevelSet,
        order: &[u32],
        at: Option<&[[f64; 4]]>,
        self_mass: &[f64],
        out: &mut Accum,
    ) {
        let geom = mesh.geom;
        let solver = &self
            .solvers
            .get(&mesh.key)
            .expect("the level's solver is cached");
        let solver = &solver.0;
        let mesh_part: Vec<(DVec3, f64)> = order
            .par_iter()
            .enumerate()
            .map(|(j, &k)| {
                let f = at.map_or([0.0; 4], |at| at[j]);
                let x = set.tgt_pos[k as usize];
                let m_self = self_mass[set.targets[k as usize] as usize];
                let own = if m_self > 0.0 {
                    solver.self_field(geom, x)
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
        for (j, &k) in order.iter().enumerate() {
            let t = set.targets[k as usize] as usize;
            out.acc[t] += mesh_part[j].0;
            out.phi[t] += mesh_part[j].1;
        }
    }

    /// The stats record of a base mesh the short-range part leaves out.
    fn skip_mesh(&mut self, geom: &MeshGeometry, set: &LevelSet) -> usize {
        self.stats.meshes.push(MeshRecord {
            depth: set.depth,
            n: geom.n,
            targets: set.targets.len(),
            sources: set.src_pos.len(),
            ..Default::default()
        });
        self.stats.meshes.len() - 1
    }
}

/// The mesh of a level: the periodic box or a cube around the base's particles at depth 0
/// (`gravity.mesh` nodes, 0 for [`auto_mesh`]), else the refinement's cube at the spacing
/// placement asked for.
fn level_geometry(
    cfg: &Ap3mConfig,
    set: &LevelSet,
    domain: &Domain,
    periodic: bool,
) -> MeshGeometry {
    let base_mesh = if cfg.mesh == 0 {
        auto_mesh(set.src_pos.len(), cfg.mesh_factor)
    } else {
        cfg.mesh
    };
    if periodic {
        MeshGeometry::periodic(domain.size.x, base_mesh)
    } else if set.depth == 0 {
        MeshGeometry::isolated(set.centre, set.half, base_mesh)
    } else {
        let wanted = (2.0 * set.half / set.spacing).ceil() as usize + 1 + 2 * MARGIN;
        // placement allowed a node of slack for rounding, so this always fits
        let n = placement::refinement_nodes(wanted, cfg.mesh_softening * set.refine)
            .expect("placement keeps refinements within the largest mesh");
        let half = 0.5 * (n - 1 - 2 * MARGIN) as f64 * set.spacing;
        MeshGeometry::isolated(set.centre, half, n)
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
/// a_0 = 5 cells cost about the same (BENCHMARKS.md, "Gravity: one AP3M force evaluation",
/// the FFT and pair phases of the uniform cases). A centrally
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

pub(super) fn grow<T: Default + Clone>(v: &mut Vec<T>, depth: usize) {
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
