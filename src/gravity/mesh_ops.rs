//! What gravity asks of a backend: the two data-parallel parts of a mesh solver, mass
//! assignment and the short-range pair sums. Gravity owns this contract; the backends
//! (src/backend/) implement it, so gravity never depends on a backend.

use super::mesh::{Assignment, MeshGeometry};
use super::pp::PpKernel;
use crate::neighbours::CellGrid;
use crate::Result;
use glam::DVec3;

pub trait MeshOps {
    /// Mass per mesh node by the assignment scheme (deterministic).
    fn assign_mass(
        &mut self,
        geom: &MeshGeometry,
        scheme: Assignment,
        pos: &[DVec3],
        mass: &[f64],
    ) -> Result<Vec<f64>>;

    /// Short-range pair gravity (per unit G) at `targets` from the sources on `grid`
    /// (`mass` indexed like its members), and the number of pairs summed. `self_mass[t]`
    /// is the mass target t contributes as a source (0 if none): the sources at r = 0 add
    /// the correction's potential at r = 0 less the target's own (as `pp::short_range`).
    fn short_range_gravity(
        &mut self,
        kernel: PpKernel,
        grid: &CellGrid,
        mass: &[f64],
        targets: &[DVec3],
        self_mass: &[f64],
    ) -> Result<(Vec<(DVec3, f64)>, u64)>;
}
