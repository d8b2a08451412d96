//! The `[contours]` table: how contours are chosen and kept resolved by insertion,
//! removal and filament cutting, with the range checks.

use crate::config::{check, positive, Checked};
use serde::{Deserialize, Serialize};

/// How contours are chosen at the first step (src/tracers/contour.rs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ContourSelection {
    None,
    /// One ring of gas particles per `ring_radius`, in the z = 0 plane.
    Ring,
    /// The particle IDs of `ids`, one list per contour, in order.
    Ids,
}

/// Velocity (and u) of an inserted tracer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InitialVelocity {
    /// The mean of the two contour neighbours, eq. (2.3).
    Pairwise,
    /// The gas's kernel-interpolated velocity at the tracer, eq. (2.4).
    Velsmooth,
}

/// The unit of `contours.ring_radius`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RingRadiusUnit {
    Length,
    ScaleLength,
}

/// What a run does where `max_tracers` first stops insertion.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AtCap {
    /// Go on to `run.t_end`, inserting nothing while the cap binds.
    Continue,
    /// End the run at that step, its snapshot and checkpoint written: past it the
    /// contour's gaps stay open, so its length no longer measures the stretching
    /// (`analyze lyapunov` ends its window there either way).
    End,
}

impl AtCap {
    /// The default, left out of the canonical parameter text so that the parameters'
    /// hash of runs made before the key existed is unchanged.
    pub fn is_continue(&self) -> bool {
        *self == AtCap::Continue
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContourParams {
    pub selection: ContourSelection,
    /// Ring radii [ring_radius_unit], one contour each.
    pub ring_radius: Vec<f64>,
    /// `length` (the length unit) or `scale-length` (the disk generator's h, so the ring
    /// follows the model: thesis §3.1 puts it at 2.5 h).
    pub ring_radius_unit: RingRadiusUnit,
    /// Members of each ring.
    pub ring_members: usize,
    /// Particle IDs of each contour (selection = "ids").
    pub ids: Vec<Vec<u64>>,
    /// Insert a tracer where neighbours are farther apart [length unit]; 0: twice the
    /// contour's initial mean spacing.
    pub insert_spacing: f64,
    /// Remove a tracer closer than this to both neighbours [length unit]; 0: an eighth of
    /// the insertion spacing.
    pub remove_spacing: f64,
    /// Remove crowded tracers (beyond the thesis).
    pub removal: bool,
    /// Cut filaments whose sides come closer than this [length unit] (0: off).
    pub filament_cutoff: f64,
    /// Most tracers in the run; insertion stops there.
    pub max_tracers: u64,
    /// `continue` (default) or `end` the run where the cap first binds.
    #[serde(skip_serializing_if = "AtCap::is_continue")]
    pub at_cap: AtCap,
    pub initial_velocity: InitialVelocity,
    /// Mass of an inserted tracer [mass unit]; 0: tracer_mass_fraction of its
    /// neighbours' mean mass.
    pub tracer_mass: f64,
    pub tracer_mass_fraction: f64,
}
impl Default for ContourParams {
    fn default() -> Self {
        ContourParams {
            selection: ContourSelection::None,
            ring_radius: vec![0.5],
            ring_radius_unit: RingRadiusUnit::Length,
            ring_members: 24,
            ids: Vec::new(),
            insert_spacing: 0.0,
            remove_spacing: 0.0,
            removal: true,
            filament_cutoff: 0.0,
            max_tracers: 100_000,
            at_cap: AtCap::Continue,
            initial_velocity: InitialVelocity::Velsmooth,
            tracer_mass: 0.0,
            tracer_mass_fraction: 0.001,
        }
    }
}

impl ContourParams {
    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        check(
            self.ring_members >= 3,
            "contours.ring_members",
            self.ring_members,
            ">= 3",
        )?;
        check(
            self.ring_radius.iter().all(|&r| positive(r)),
            "contours.ring_radius",
            format!("{:?}", self.ring_radius),
            "finite and > 0",
        )?;
        for (key, v) in [
            ("contours.insert_spacing", self.insert_spacing),
            ("contours.remove_spacing", self.remove_spacing),
            ("contours.filament_cutoff", self.filament_cutoff),
            ("contours.tracer_mass", self.tracer_mass),
        ] {
            check(
                v.is_finite() && v >= 0.0,
                key,
                v,
                "finite and >= 0 (0: automatic)",
            )?;
        }
        check(
            positive(self.tracer_mass_fraction),
            "contours.tracer_mass_fraction",
            self.tracer_mass_fraction,
            "finite and > 0",
        )
    }
}
