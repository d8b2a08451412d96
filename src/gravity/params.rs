//! The `[gravity]` table: the solver, the softening and the AP3M configuration, with
//! their range checks. AP3M reads this struct itself ([`super::ap3m::Ap3mConfig`] is the
//! same type), so its keys reach the solver without a copy.

use super::ap3m::DEFAULT_MESH_FACTOR;
use super::mesh::Assignment;
use crate::config::{check, positive, Checked};
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GravitySolver {
    None,
    Direct,
    Ap3m,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GravityParams {
    /// `ap3m` (adaptive P3M), `direct` (exact pairwise sum, isolated boxes) or `none`.
    pub solver: GravitySolver,
    /// S2 softening scale a [length unit]; Plummer-equivalent ≈ a / 2.97.
    pub softening: f64,
    /// AP3M: nodes per side of the base mesh (0 = automatic: the FFT size nearest
    /// mesh_factor N^(1/3), [`super::ap3m::auto_mesh`]).
    pub mesh: usize,
    /// AP3M: the automatic base mesh's nodes per side over N^(1/3).
    pub mesh_factor: f64,
    /// AP3M: mass assignment, `cic` or `tsc`.
    pub assignment: Assignment,
    /// AP3M: the mesh force's S2 scale in mesh cells (the pair sum covers r < this).
    pub mesh_softening: f64,
    /// AP3M: deepest refinement level (thesis §1.4.2: 6).
    pub max_depth: usize,
    /// AP3M: a refinement's spacing is its parent's divided by this.
    pub refine_factor: usize,
    /// AP3M: pairs per particle above which a chaining cell is flagged for refinement.
    pub refine_threshold: usize,
    /// AP3M: cost of one FFT node operation relative to one pair force, for placement.
    pub fft_cost: f64,
}
impl Default for GravityParams {
    fn default() -> Self {
        GravityParams {
            solver: GravitySolver::Ap3m,
            softening: 0.03,
            mesh: 0,
            mesh_factor: DEFAULT_MESH_FACTOR,
            assignment: Assignment::Tsc,
            mesh_softening: 5.0,
            max_depth: 6,
            refine_factor: 4,
            refine_threshold: 256,
            fft_cost: 0.2,
        }
    }
}

impl GravityParams {
    /// The AP3M configuration: this table itself (`Ap3m::new(gp.ap3m_config(), gp.softening)`).
    pub fn ap3m_config(&self) -> super::ap3m::Ap3mConfig {
        self.clone()
    }

    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        check(
            positive(self.softening),
            "gravity.softening",
            self.softening,
            "finite and > 0",
        )?;
        check(
            positive(self.mesh_factor),
            "gravity.mesh_factor",
            self.mesh_factor,
            "finite and > 0",
        )
    }
}
