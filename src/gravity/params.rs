//! The `[gravity]` table: the solver, the softening and the AP3M configuration, with
//! their range checks. AP3M reads this struct itself ([`super::ap3m::Ap3mConfig`] is the
//! same type), so its keys reach the solver without a copy.

use super::ap3m::DEFAULT_MESH_FACTOR;
use super::mesh::Assignment;
use crate::config::{check, positive, Checked};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The smallest softening a run accepts, per mean interparticle spacing
/// ([`GravityParams::check_against_spacing`]).
pub const MIN_SOFTENING_PER_SPACING: f64 = 1e-6;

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

    /// The softening against the mean interparticle spacing d = L / N^(1/3) of the `pos`
    /// that gravitate (L their largest extent): at least [`MIN_SOFTENING_PER_SPACING`] d.
    /// Production runs soften at d/50 to d/20; far below, the softening smooths nothing a
    /// run resolves, and a close pair's orbit at that scale is (eps/d)^(3/2) of the
    /// dynamical time at d, more steps than any run takes, so energy is lost without bound.
    pub fn check_against_spacing(&self, pos: &[DVec3]) -> Checked {
        if self.solver == GravitySolver::None || pos.len() < 2 {
            return Ok(());
        }
        let (lo, hi) = pos.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), &x| (lo.min(x), hi.max(x)),
        );
        let spacing = (hi - lo).max_element() / (pos.len() as f64).cbrt();
        let least = MIN_SOFTENING_PER_SPACING * spacing;
        check(
            self.softening >= least,
            "gravity.softening",
            format!("{:e}", self.softening),
            &format!(
                "at least {MIN_SOFTENING_PER_SPACING:e} of the mean interparticle spacing \
                 {spacing:.3e} (i.e. >= {least:.3e}); softenings are usually 1/50 to 1/20 of it"
            ),
        )
    }

    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        // subnormal scales square and cube to zero or infinity in the pair law
        check(
            self.softening.is_normal() && self.softening > 0.0,
            "gravity.softening",
            format!("{:e}", self.softening),
            "a positive normal number (finite, > 0, not subnormal)",
        )?;
        check(
            positive(self.mesh_factor),
            "gravity.mesh_factor",
            self.mesh_factor,
            "finite and > 0",
        )
    }
}
