//! What gravity asks of a backend: the data-parallel parts of a mesh solver, mass
//! assignment, the interpolation of the mesh's fields at the particles and the
//! short-range pair sums, and (where the backend has it) the last two in one pass, so
//! a device sends a level's field back once. Gravity owns this contract; the backends
//! (src/backend/) implement it, so gravity never depends on a backend.

use super::mesh::{Assignment, MeshGeometry};
use super::pp::PpKernel;
use crate::neighbours::CellGrid;
use crate::Result;
use glam::DVec3;

/// The targets of a short-range pair pass.
#[derive(Clone, Copy)]
pub struct PairTargets<'a> {
    pub pos: &'a [DVec3],
    /// The mass each target contributes as a source (0 if none).
    pub self_mass: &'a [f64],
    /// Where the caller knows it, the source each target is (an index into the grid's
    /// members and `mass`): a device backend may then read the targets from the sources
    /// it holds rather than receive them. A backend checks it before relying on it.
    pub as_sources: Option<&'a [u32]>,
    /// Whether the caller reads the potentials; without, a backend may skip them and
    /// return zeros (`pp::short_range` does).
    pub potential: bool,
}

impl<'a> PairTargets<'a> {
    /// Targets at `pos` with their own masses as sources.
    pub fn at(pos: &'a [DVec3], self_mass: &'a [f64]) -> PairTargets<'a> {
        PairTargets {
            pos,
            self_mass,
            as_sources: None,
            potential: true,
        }
    }
}

/// A level's mesh as the pair pass may interpolate it: its geometry, the assignment's
/// stencil and the node fields (a_x, a_y, a_z, phi) the FFT solve gave.
#[derive(Clone, Copy)]
pub struct MeshAt<'a> {
    pub geom: &'a MeshGeometry,
    pub scheme: Assignment,
    pub fields: &'a [[f64; 4]],
}

pub trait MeshOps {
    /// Mass per mesh node by the assignment scheme (deterministic).
    fn assign_mass(
        &mut self,
        geom: &MeshGeometry,
        scheme: Assignment,
        pos: &[DVec3],
        mass: &[f64],
    ) -> Result<Vec<f64>>;

    /// The four node fields (a_x, a_y, a_z, phi) interpolated at each of `pos` by the
    /// assignment's stencil (`mesh::interpolate`, the host's reference, by default).
    fn interpolate(
        &mut self,
        geom: &MeshGeometry,
        scheme: Assignment,
        fields: &[[f64; 4]],
        pos: &[DVec3],
    ) -> Result<Vec<[f64; 4]>> {
        use rayon::prelude::*;
        Ok(pos
            .par_iter()
            .map(|&x| super::mesh::interpolate(geom, scheme, fields, x))
            .collect())
    }

    /// Short-range pair gravity (per unit G) at `targets` from the sources on `grid`
    /// (`mass` indexed like its members), and the number of pairs summed. The sources at
    /// r = 0 add the correction's potential at r = 0 less the target's own mass as a
    /// source (as `pp::short_range`).
    fn short_range_gravity(
        &mut self,
        kernel: PpKernel,
        grid: &CellGrid,
        mass: &[f64],
        targets: PairTargets,
    ) -> Result<(Vec<(DVec3, f64)>, u64)>;

    /// Whether the backend has `mesh_and_pair_field`: it adds a level's mesh field to
    /// the pair field where it sums the pairs, so the two come back as one.
    fn sums_mesh_with_pairs(&self) -> bool {
        false
    }

    /// The mesh's fields interpolated at every target (by `interpolate`'s stencil), plus
    /// for the first `n_pair` targets the short-range pair gravity of
    /// `short_range_gravity`: one (acceleration, potential) per unit G per target, and
    /// the pairs summed. Only where `sums_mesh_with_pairs` says so.
    fn mesh_and_pair_field(
        &mut self,
        kernel: PpKernel,
        grid: &CellGrid,
        mass: &[f64],
        targets: PairTargets,
        n_pair: usize,
        mesh: MeshAt,
    ) -> Result<(Vec<(DVec3, f64)>, u64)> {
        let _ = (kernel, grid, mass, targets, n_pair, mesh);
        Err(crate::Error::Invalid(
            "this backend sums the mesh and pair fields apart".into(),
        ))
    }
}
