//! The `kinematic` shear length L_shear(t) of a contour (thesis §3.9, §5.1: "the shearing
//! component of the length of the contour has been subtracted", read as the length that
//! differential rotation alone gives the initial contour; ΔL = L − L_shear).
//!
//! - The initial contour: its members in order in the run's first snapshot (its
//!   `.contours` sidecar, src/engine/run_dir.rs), joined closed as
//!   `crate::tracers::contour::closed_length` joins them (the last member to the first),
//!   positions about the disk's centre of mass (`disk_profile::disk_frame`) in kpc.
//! - Resampling: each link is cut into k equal steps in R, φ (the shorter way round) and
//!   z, k doubled from 8 until the carried length at the last time asked for changes by
//!   less than [`CONVERGENCE`]; k is reported. Stepping in R and φ rather than along the
//!   straight chord matters for a ring: a chord's inner points sit at R cos(π/n) and
//!   turn faster than its ends, so a ring's polygon carried chord by chord would shear
//!   (by some 15% in 300 Myr for the presets' 24 members at 2.5 h), whereas the members
//!   of a ring in rotation stay on their circle. L_shear(t) = L0 + C(t) − C(t0), C the
//!   carried resampled curve's length and L0 the members' closed polyline length
//!   (`crate::tracers::contour::closed_length`'s, what contour.csv logs), so that
//!   ΔL(t0) = 0.
//! - Rotation: every point keeps its initial radius R and height z and turns in azimuth at
//!   Ω(R) = v̄_φ(R) / R, v̄_φ the gas's mass-weighted mean azimuthal velocity per annulus
//!   (`disk_profile::rings`, about each snapshot's disk centre), interpolated linearly in
//!   R between annulus centres and held flat beyond the outermost ones.
//! - Ω is averaged over the snapshots inside the fit window (all snapshots when none
//!   lies there): the fit measures the growth of ΔL inside the window, so the shear to
//!   take out is the rotation the gas has there; the first snapshot's rotation curve is
//!   that of the initial conditions, before the disk settles (a disk run without
//!   self-gravity, or a disk adjusting from its generator, rotates differently later).
//!
//! The model holds each point at its initial radius: gas on epicycles turns at the Ω of
//! its guiding centre, so where the gas is out of circular balance (a disk run without
//! the self-gravity its generator balanced it with) ΔL drifts by that difference too.
//!
//! An exactly circular contour centred on the disk has L_shear = L0 at every time:
//! rotation about the centre moves each point along the circle, so such a contour
//! stretches only through the radial displacements the flow itself makes.

use super::disk_profile::{centred_edges, disk_frame, rings};
use crate::io::snapshot;
use crate::particles::{Kind, Particles};
use crate::units::Units;
use crate::{Error, Result};
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::{PI, TAU};
use std::path::Path;

/// Relative change of L_shear at the last time below which the resampling has converged.
pub const CONVERGENCE: f64 = 1e-6;
/// Most resampled points (the doubling stops there, unconverged, and says so).
const MAX_POINTS: usize = 1 << 19;
/// Annuli of the rotation curve per radius holding 95% of the gas.
const ANNULI_PER_R95: f64 = 40.0;

/// The gas's mean rotation curve: v̄_φ [km/s] at annulus centres R [kpc].
#[derive(Clone, Debug)]
pub struct RotationCurve {
    pub radius_kpc: Vec<f64>,
    pub v_phi_kms: Vec<f64>,
    /// Ω [Myr^-1] per (km/s)/kpc.
    per_myr: f64,
}

impl RotationCurve {
    /// The mean over `snaps` of each annulus's mass-weighted gas v_φ, in annuli of
    /// R95/40 (R95 the radius holding 95% of the first snapshot's gas about its centre).
    pub fn measure(snaps: &[&Particles], units: &Units, gamma: f64) -> Result<RotationCurve> {
        let first = snaps
            .first()
            .ok_or_else(|| Error::Invalid("no snapshots".into()))?;
        let (x_cm, _) = disk_frame(first);
        let mut radii: Vec<f64> = first
            .indices_of(Kind::Gas)
            .iter()
            .map(|&i| {
                ((first.pos[i] - x_cm) * units.length_kpc)
                    .truncate()
                    .length()
            })
            .collect();
        if radii.is_empty() {
            return Err(Error::Invalid(
                "the first snapshot holds no gas: no rotation curve".into(),
            ));
        }
        radii.sort_by(f64::total_cmp);
        let r95 = radii[(0.95 * (radii.len() - 1) as f64) as usize].max(f64::MIN_POSITIVE);
        let edges = centred_edges(r95 / ANNULI_PER_R95, radii[radii.len() - 1]);
        let n = edges.len() - 1;
        let (mut sum, mut count) = (vec![0.0; n], vec![0usize; n]);
        for p in snaps {
            for (k, ring) in rings(p, units, gamma, &edges).iter().enumerate() {
                if ring.gas.count > 0 {
                    sum[k] += ring.gas.mean_v_phi;
                    count[k] += 1;
                }
            }
        }
        let (radius_kpc, v_phi_kms) = (0..n)
            .filter(|&k| count[k] > 0)
            .map(|k| (0.5 * (edges[k] + edges[k + 1]), sum[k] / count[k] as f64))
            .unzip();
        Ok(RotationCurve {
            radius_kpc,
            v_phi_kms,
            per_myr: units.length_kpc / (units.velocity_kms * units.time_myr),
        })
    }

    /// v̄_φ at `r` [kpc], linear between annulus centres, flat beyond them.
    pub fn v_phi(&self, r: f64) -> f64 {
        let (x, v) = (&self.radius_kpc, &self.v_phi_kms);
        let k = x.partition_point(|&c| c <= r);
        if k == 0 {
            return v[0];
        }
        if k == x.len() {
            return v[k - 1];
        }
        let f = (r - x[k - 1]) / (x[k] - x[k - 1]);
        v[k - 1] + f * (v[k] - v[k - 1])
    }

    /// Ω(R) = v̄_φ(R) / R [Myr^-1].
    pub fn omega(&self, r: f64) -> f64 {
        if r > 0.0 {
            self.v_phi(r) / r * self.per_myr
        } else {
            0.0
        }
    }
}

/// The initial contour resampled, each point with its R [kpc], φ, z [kpc] and Ω [Myr^-1].
#[derive(Clone, Debug)]
pub struct KinematicShear {
    points: Vec<[f64; 4]>,
    /// Time of the first snapshot [Myr]: the carried line is the initial one there.
    pub t0: f64,
    /// Pieces per link, and whether L_shear converged to [`CONVERGENCE`] at `t_last`.
    pub pieces_per_link: usize,
    pub converged: bool,
    pub t_last: f64,
    /// The members' initial closed polyline length L0 [kpc].
    pub initial_length: f64,
    /// The resampled curve's length at t0 [kpc].
    curve_length_t0: f64,
}

impl KinematicShear {
    /// The closed chain `initial` [kpc, about the disk centre] at time `t0` [Myr],
    /// resampled until L_shear(`t_last`) converges.
    pub fn new(initial: &[DVec3], curve: &RotationCurve, t0: f64, t_last: f64) -> KinematicShear {
        let mut k = 8;
        let mut s = Self::resampled(initial, curve, t0, t_last, k);
        loop {
            let finer = Self::resampled(initial, curve, t0, t_last, 2 * k);
            let (a, b) = (s.length(t_last), finer.length(t_last));
            s = finer;
            k *= 2;
            if (b - a).abs() <= CONVERGENCE * b {
                break;
            }
            if 2 * k * initial.len() > MAX_POINTS {
                s.converged = false;
                break;
            }
        }
        s
    }

    fn resampled(
        initial: &[DVec3],
        curve: &RotationCurve,
        t0: f64,
        t_last: f64,
        pieces: usize,
    ) -> KinematicShear {
        let n = initial.len();
        let cyl = |x: DVec3| (x.truncate().length(), x.y.atan2(x.x), x.z);
        let points = (0..n * pieces)
            .map(|q| {
                let (j, s) = (q / pieces, (q % pieces) as f64 / pieces as f64);
                let (a, b) = (cyl(initial[j]), cyl(initial[(j + 1) % n]));
                let dphi = (b.1 - a.1 + PI).rem_euclid(TAU) - PI;
                let r = a.0 + s * (b.0 - a.0);
                [r, a.1 + s * dphi, a.2 + s * (b.2 - a.2), curve.omega(r)]
            })
            .collect();
        let mut out = KinematicShear {
            points,
            t0,
            pieces_per_link: pieces,
            converged: true,
            t_last,
            initial_length: (0..n)
                .map(|j| (initial[(j + 1) % n] - initial[j]).length())
                .sum(),
            curve_length_t0: 0.0,
        };
        out.curve_length_t0 = out.curve_length(t0);
        out
    }

    /// L_shear at `t` [Myr] (module doc): L0 plus the growth of the carried curve [kpc].
    pub fn length(&self, t: f64) -> f64 {
        self.initial_length + self.curve_length(t) - self.curve_length_t0
    }

    /// The closed polyline of the resampled points carried to `t` [Myr], in kpc.
    fn curve_length(&self, t: f64) -> f64 {
        let tau = t - self.t0;
        let at = |p: &[f64; 4]| {
            let (s, c) = (p[1] + p[3] * tau).sin_cos();
            DVec3::new(p[0] * c, p[0] * s, p[2])
        };
        let n = self.points.len();
        (0..n)
            .into_par_iter()
            .map(|q| (at(&self.points[(q + 1) % n]) - at(&self.points[q])).length())
            .sum()
    }
}

/// The kinematic shear of contour `contour` of the run in `run`: members from the first
/// snapshot's sidecar, Ω averaged over the snapshots with times in [`from`, `to`] [Myr]
/// (all of them when none is), resampled to converge at `t_last` [Myr].
pub fn kinematic(
    run: &Path,
    units: &Units,
    gamma: f64,
    contour: u32,
    (from, to): (f64, f64),
    t_last: f64,
) -> Result<(KinematicShear, RotationCurve)> {
    let snaps = snapshot::run_snapshots(run)?;
    let first = snapshot::read(&snaps[0], units, gamma)?;
    let members = crate::io::contour_membership::read(&snaps[0])?
        .into_iter()
        .find(|c| c.id == contour)
        .map(|c| c.members)
        .ok_or_else(|| {
            Error::Invalid(format!(
                "{}: no contour {contour} in its .contours file",
                snaps[0].display()
            ))
        })?;
    let index = crate::tracers::contour::index_of_ids(&first.particles);
    let (x_cm, _) = disk_frame(&first.particles);
    let initial = members
        .iter()
        .map(|id| {
            index
                .get(id)
                .map(|&i| (first.particles.pos[i] - x_cm) * units.length_kpc)
                .ok_or_else(|| {
                    Error::Invalid(format!(
                        "{}: contour {contour}'s member {id} is not in the snapshot",
                        snaps[0].display()
                    ))
                })
        })
        .collect::<Result<Vec<DVec3>>>()?;
    let mut chosen = Vec::new();
    for path in &snaps {
        let t = snapshot::read_time(path)? * units.time_myr;
        if t >= from && t <= to {
            chosen.push(path);
        }
    }
    if chosen.is_empty() {
        chosen = snaps.iter().collect();
    }
    let window = chosen
        .into_iter()
        .map(|p| snapshot::read(p, units, gamma).map(|s| s.particles))
        .collect::<Result<Vec<_>>>()?;
    let curve = RotationCurve::measure(&window.iter().collect::<Vec<_>>(), units, gamma)?;
    let t0 = first.time * units.time_myr;
    Ok((KinematicShear::new(&initial, &curve, t0, t_last), curve))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::System;

    /// Gas on circles in a flat rotation curve of `v` km/s, astro units.
    fn flat_disk(v: f64) -> Particles {
        let mut p = Particles::default();
        for k in 0..4000 {
            let r = 0.5 + 10.0 * (k as f64 + 0.5) / 4000.0;
            let a = k as f64 * 2.399_963;
            let (s, c) = a.sin_cos();
            let pos = DVec3::new(r * c, r * s, 0.0);
            p.push(k, Kind::Gas, 1.0, pos, DVec3::new(-v * s, v * c, 0.0), 1.0);
        }
        p
    }

    #[test]
    fn flat_rotation_curve_is_measured_flat() {
        let units = Units::new(System::Astro, 1.0, 1.0, 0.6);
        let p = flat_disk(200.0);
        let curve = RotationCurve::measure(&[&p], &units, 5.0 / 3.0).unwrap();
        for r in [1.0, 3.0, 7.5] {
            // about the particles' centre of mass, a little off the origin
            assert!((curve.v_phi(r) - 200.0).abs() < 1e-3, "{}", curve.v_phi(r));
            let omega = 200.0 / r / crate::units::KPC_PER_KMS_IN_MYR;
            assert!((curve.omega(r) / omega - 1.0).abs() < 1e-5);
        }
    }

    /// A ring about the centre keeps its length; a radial segment's carried length is the
    /// closed-form one of two points at fixed radii turning at their own Ω.
    #[test]
    fn circle_keeps_its_length_and_a_segment_shears() {
        let units = Units::new(System::Astro, 1.0, 1.0, 0.6);
        let curve = RotationCurve::measure(&[&flat_disk(200.0)], &units, 5.0 / 3.0).unwrap();
        let ring: Vec<DVec3> = (0..24)
            .map(|k| {
                let (s, c) = (k as f64 / 24.0 * std::f64::consts::TAU).sin_cos();
                DVec3::new(4.0 * c, 4.0 * s, 0.0)
            })
            .collect();
        let shear = KinematicShear::new(&ring, &curve, 0.0, 300.0);
        assert!((shear.length(300.0) / shear.initial_length - 1.0).abs() < 1e-12);
        assert!(shear.converged);
        // a closed two-point chain at R = 2 and 3 on the x axis: twice the spiral's length
        let seg = [DVec3::new(2.0, 0.0, 0.0), DVec3::new(3.0, 0.0, 0.0)];
        let shear = KinematicShear::new(&seg, &curve, 0.0, 200.0);
        assert!((shear.initial_length - 2.0).abs() < 1e-12);
        let spiral = |t: f64| {
            let n = 200_000;
            let pt = |s: f64| {
                let r = 2.0 + s;
                let (sn, c) = (curve.omega(r) * t).sin_cos();
                DVec3::new(r * c, r * sn, 0.0)
            };
            (0..n)
                .map(|q| (pt((q + 1) as f64 / n as f64) - pt(q as f64 / n as f64)).length())
                .sum::<f64>()
        };
        let exact = 2.0 * spiral(200.0);
        assert!(
            (shear.length(200.0) / exact - 1.0).abs() < 1e-5,
            "{} {exact}",
            shear.length(200.0)
        );
        assert!(exact > 4.0, "the segment winds: {exact}");
    }
}
