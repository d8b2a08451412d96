//! Contours (thesis §1.5, §2.1, §3.1): closed, ordered chains of particles whose length
//! measures the stretching of the flow, kept resolved by surgery.
//!
//! - Selection (`contours.selection`): `ring` picks, at the first step, the gas particle
//!   nearest the circle of radius `ring_radius` in the z = 0 plane (distance to the circle,
//!   sqrt((R - R0)^2 + z^2)) within each of `ring_members` equal azimuthal sectors, and
//!   orders them by azimuth; `ids` takes the listed particle IDs in the given order.
//! - Surgery keeps a contour resolved as it stretches: `super::surgery`.
//!
//! Members are particle IDs, so the contour survives any reordering of the particle store.
pub mod params;

use crate::config::{ContourParams, ContourSelection};
use crate::domain::Domain;
use crate::particles::{Kind, Particles};
use crate::{Error, Result};
use glam::DVec3;
use std::collections::HashMap;

#[derive(Clone, Debug, PartialEq)]
pub struct Contour {
    pub id: u32,
    /// Particle IDs in order; the last joins the first.
    pub members: Vec<u64>,
    /// Separations that trigger insertion and removal (resolved at selection).
    pub insert_spacing: f64,
    pub remove_spacing: f64,
    /// Totals since the start of the run.
    pub inserted: u64,
    pub removed: u64,
    pub length_removed: f64,
}

/// This step's surgery on one contour, for contour.csv.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SurgeryCount {
    pub inserted: u64,
    pub removed: u64,
    pub length_removed: f64,
}

/// A tracer to be inserted: between members `after` and `after + 1` of a contour.
#[derive(Clone, Copy, Debug)]
pub struct Insertion {
    pub contour: usize,
    pub after: usize,
    pub pos: DVec3,
    pub pair_vel: DVec3,
    pub pair_u: f64,
    /// The neighbours' mean gravity, until the next step evaluates the tracer's own.
    pub pair_grav: DVec3,
    pub pair_potential: f64,
    pub mass: f64,
}

/// Polyline length of a closed chain of positions (minimum image in a periodic box).
pub fn closed_length(domain: &Domain, pos: &[DVec3]) -> f64 {
    let n = pos.len();
    if n < 2 {
        return 0.0;
    }
    (0..n)
        .map(|k| domain.separation(pos[(k + 1) % n], pos[k]).length())
        .sum()
}

/// Index of each particle ID.
pub fn index_of_ids(p: &Particles) -> HashMap<u64, usize> {
    p.id.iter().enumerate().map(|(i, &id)| (id, i)).collect()
}

impl Contour {
    pub fn positions(&self, p: &Particles, index: &HashMap<u64, usize>) -> Vec<DVec3> {
        self.members.iter().map(|id| p.pos[index[id]]).collect()
    }

    pub fn length(&self, domain: &Domain, p: &Particles, index: &HashMap<u64, usize>) -> f64 {
        closed_length(domain, &self.positions(p, index))
    }

    pub fn tracer_count(&self, p: &Particles, index: &HashMap<u64, usize>) -> usize {
        self.members
            .iter()
            .filter(|id| p.kind[index[id]] == Kind::Tracer)
            .count()
    }
}

/// The contours a parameter set asks for, chosen from the particles at the first step.
pub fn select(cfg: &ContourParams, domain: &Domain, p: &Particles) -> Result<Vec<Contour>> {
    let mut chains: Vec<Vec<u64>> = Vec::new();
    match cfg.selection {
        ContourSelection::None => return Ok(Vec::new()),
        ContourSelection::Ring => {
            for &r0 in &cfg.ring_radius {
                chains.push(ring(p, r0, cfg.ring_members)?);
            }
        }
        ContourSelection::Ids => {
            let index = index_of_ids(p);
            for (c, ids) in cfg.ids.iter().enumerate() {
                if let Some(id) = ids.iter().find(|id| !index.contains_key(id)) {
                    return Err(Error::Invalid(format!(
                        "contours.ids[{c}]: particle id {id} is not in the run"
                    )));
                }
                chains.push(ids.clone());
            }
        }
    }
    let index = index_of_ids(p);
    chains
        .into_iter()
        .enumerate()
        .map(|(c, members)| {
            if members.len() < 3 {
                return Err(Error::Invalid(format!(
                    "contour {c} has {} members; a closed contour needs at least 3",
                    members.len()
                )));
            }
            let pos: Vec<DVec3> = members.iter().map(|id| p.pos[index[id]]).collect();
            let spacing = closed_length(domain, &pos) / members.len() as f64;
            let insert = if cfg.insert_spacing > 0.0 {
                cfg.insert_spacing
            } else {
                2.0 * spacing
            };
            let remove = if cfg.remove_spacing > 0.0 {
                cfg.remove_spacing
            } else {
                insert / 8.0
            };
            Ok(Contour {
                id: c as u32,
                members,
                insert_spacing: insert,
                remove_spacing: remove,
                inserted: 0,
                removed: 0,
                length_removed: 0.0,
            })
        })
        .collect()
}

/// The ring rule (module doc): one gas particle per azimuthal sector, ordered by azimuth.
fn ring(p: &Particles, r0: f64, members: usize) -> Result<Vec<u64>> {
    let mut best: Vec<Option<(f64, u64)>> = vec![None; members];
    for i in p.indices_of(Kind::Gas) {
        let x = p.pos[i];
        let big_r = (x.x * x.x + x.y * x.y).sqrt();
        let phi = x.y.atan2(x.x).rem_euclid(std::f64::consts::TAU);
        let sector = ((phi / std::f64::consts::TAU * members as f64) as usize).min(members - 1);
        let d = ((big_r - r0).powi(2) + x.z * x.z).sqrt();
        let cand = (d, p.id[i]);
        if best[sector].is_none_or(|b| cand < b) {
            best[sector] = Some(cand);
        }
    }
    best.iter()
        .enumerate()
        .map(|(s, b)| {
            b.map(|b| b.1).ok_or_else(|| {
                Error::Invalid(format!(
                    "contours: no gas particle in azimuthal sector {s} of the ring at radius {r0}"
                ))
            })
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// `n` gas particles on a circle of radius r, a little off the plane.
    pub(crate) fn circle(n: usize, r: f64) -> Particles {
        let mut p = Particles::default();
        for k in 0..n {
            let a = std::f64::consts::TAU * (k as f64 + 0.3) / n as f64;
            let x = DVec3::new(r * a.cos(), r * a.sin(), 0.01 * (k % 3) as f64);
            p.push(
                k as u64,
                Kind::Gas,
                1.0,
                x,
                DVec3::new(0.0, 0.0, k as f64),
                2.0,
            );
        }
        p
    }

    #[test]
    fn ring_selection_orders_by_azimuth() {
        let p = circle(240, 2.0);
        let cfg = ContourParams {
            selection: ContourSelection::Ring,
            ring_radius: vec![2.0],
            ring_members: 24,
            ..Default::default()
        };
        let c = select(&cfg, &Domain::isolated(), &p).unwrap();
        assert_eq!(c.len(), 1);
        assert_eq!(c[0].members.len(), 24);
        // the z = 0 particle of each sector of ten, in order
        assert!(
            c[0].members.windows(2).all(|w| w[0] < w[1]),
            "{:?}",
            c[0].members
        );
        let index = index_of_ids(&p);
        let len = c[0].length(&Domain::isolated(), &p, &index);
        assert!((len - 2.0 * 24.0 * 2.0 * (std::f64::consts::PI / 24.0).sin()).abs() < 0.05);
    }
}
