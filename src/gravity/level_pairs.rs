//! The pair part of one AP3M level's field (`super::ap3m`): the correction
//! S2(eps) - S2(a) at the level's targets that no refinement took, summed by the
//! backend over the level's sources on a grid of their own; or, where the backend sums
//! the mesh's field with the pairs (`MeshOps::sums_mesh_with_pairs`), the level's mesh
//! field at all its targets and the pairs in one pass.

use super::ap3m::{grow, Accum, Ap3m, LevelSet, SolvedMesh};
use super::mesh_ops::{MeshAt, MeshOps, PairTargets};
use super::pp::PpKernel;
use crate::domain::Domain;
use crate::neighbours::CellGrid;
use crate::Result;
use glam::DVec3;
use std::time::Instant;

impl Ap3m {
    /// The targets of the level that no refinement took (their finest level is this
    /// one), noted in the stats.
    fn kept(&mut self, level: &LevelPairs) -> Vec<u32> {
        let (set, depth) = (level.set, level.set.depth);
        let keep: Vec<u32> = (0..set.targets.len() as u32)
            .filter(|&k| !level.taken[k as usize])
            .collect();
        grow(&mut self.stats.particles_per_depth, depth);
        self.stats.particles_per_depth[depth] += keep.len();
        self.stats.meshes[level.record].kept = keep.len();
        for &k in &keep {
            self.stats.depth_of[set.targets[k as usize] as usize] = depth as u8;
        }
        keep
    }

    /// The pair kernel of the level and its sources on a grid of cells half its range
    /// (the 5^3-cell search block wastes less than 3^3 would).
    fn pair_grid(&self, domain: &Domain, level: &LevelPairs) -> (PpKernel, CellGrid) {
        let pp = PpKernel {
            eps: self.eps,
            a_mesh: level.a,
        };
        let grid_domain = if level.periodic {
            *domain
        } else {
            Domain::isolated()
        };
        let src = &level.set.src_pos;
        let members: Vec<u32> = (0..src.len() as u32).collect();
        let grid = CellGrid::build(&grid_domain, src, &members, 0.5 * pp.range());
        (pp, grid)
    }

    /// The pair correction S2(eps) - S2(a) for the targets of the level that no
    /// refinement took.
    pub(super) fn pair_forces(
        &mut self,
        backend: &mut dyn MeshOps,
        domain: &Domain,
        level: &LevelPairs,
        self_mass: &[f64],
        out: &mut Accum,
    ) -> Result<()> {
        let clock = Instant::now();
        let keep = self.kept(level);
        if !keep.is_empty() {
            let set = level.set;
            let (pp, grid) = self.pair_grid(domain, level);
            let (pos, own) = target_rows(set, &keep, self_mass);
            let potential = self.part.wants_potential();
            let targets = pair_targets(set, &keep, &pos, &own, potential);
            let (res, pairs) = backend.short_range_gravity(pp, &grid, &set.src_mass, targets)?;
            self.note_pairs(level, pairs);
            add_field(set, &keep, &res, out);
        }
        self.stats.seconds.pairs += clock.elapsed().as_secs_f64();
        Ok(())
    }

    /// The level's mesh field at all its targets and the pair correction at those no
    /// refinement took, summed by the backend in one pass (`mesh_and_pair_field`); each
    /// target's own field through the mesh removed on the host. A level whose targets
    /// the refinements all took has the mesh interpolated alone.
    pub(super) fn folded_forces(
        &mut self,
        backend: &mut dyn MeshOps,
        domain: &Domain,
        level: &LevelPairs,
        mesh: &SolvedMesh,
        self_mass: &[f64],
        out: &mut Accum,
    ) -> Result<()> {
        let set = level.set;
        let keep = self.kept(level);
        if keep.is_empty() {
            return self.interpolate_mesh(backend, mesh, set, self_mass, out);
        }
        let clock = Instant::now();
        // the kept targets first, those the refinements took after them
        let order: Vec<u32> = keep
            .iter()
            .copied()
            .chain((0..set.targets.len() as u32).filter(|&k| level.taken[k as usize]))
            .collect();
        let (pp, grid) = self.pair_grid(domain, level);
        let (pos, own) = target_rows(set, &order, self_mass);
        let targets = pair_targets(set, &order, &pos, &own, self.part.wants_potential());
        let at = MeshAt {
            geom: mesh.geom,
            scheme: self.config.assignment,
            fields: mesh.fields,
        };
        let (res, pairs) =
            backend.mesh_and_pair_field(pp, &grid, &set.src_mass, targets, keep.len(), at)?;
        self.note_pairs(level, pairs);
        self.stats.seconds.pairs += clock.elapsed().as_secs_f64();
        let clock = Instant::now();
        self.add_mesh_part(mesh, set, &order, None, self_mass, out);
        add_field(set, &order, &res, out);
        self.stats.seconds.interpolate += clock.elapsed().as_secs_f64();
        Ok(())
    }

    /// The pairs a level's pass summed, into the stats.
    fn note_pairs(&mut self, level: &LevelPairs, pairs: u64) {
        self.stats.pp_pairs += pairs;
        self.stats.meshes[level.record].pairs = pairs;
    }
}

/// What a level's pair pass needs of the level: its frame, its mesh's softening length,
/// its particles, which targets the refinements took, and its mesh's stats record.
pub(super) struct LevelPairs<'a> {
    pub(super) periodic: bool,
    pub(super) a: f64,
    pub(super) set: &'a LevelSet,
    pub(super) taken: &'a [bool],
    pub(super) record: usize,
}

/// Positions and own masses as sources of the level's targets `order[j]`.
fn target_rows(set: &LevelSet, order: &[u32], self_mass: &[f64]) -> (Vec<DVec3>, Vec<f64>) {
    let pos = order.iter().map(|&k| set.tgt_pos[k as usize]).collect();
    let own = order
        .iter()
        .map(|&k| self_mass[set.targets[k as usize] as usize])
        .collect();
    (pos, own)
}

/// The pair pass's targets `order[j]` at `pos` with their own masses `own`: at the base,
/// where the targets are the sources, target k is source k.
fn pair_targets<'a>(
    set: &LevelSet,
    order: &'a [u32],
    pos: &'a [DVec3],
    own: &'a [f64],
    potential: bool,
) -> PairTargets<'a> {
    let as_sources = (set.depth == 0 && set.tgt_pos == set.src_pos).then_some(order);
    PairTargets {
        pos,
        self_mass: own,
        as_sources,
        potential,
    }
}

/// A pass's field at the level's targets `order[j]` into `out`.
fn add_field(set: &LevelSet, order: &[u32], res: &[(DVec3, f64)], out: &mut Accum) {
    for (j, &k) in order.iter().enumerate() {
        let t = set.targets[k as usize] as usize;
        out.acc[t] += res[j].0;
        out.phi[t] += res[j].1;
    }
}
