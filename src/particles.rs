//! The particle store: structure of arrays, stable IDs, and the four kinds.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// What a particle is. Gas takes part in SPH; dark and star are collisionless; tracers
/// follow the gas without being seen by it (thesis §2.2, §3.5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum Kind {
    Gas = 0,
    Dark = 1,
    Star = 2,
    Tracer = 3,
}

impl Kind {
    pub fn from_u8(v: u8) -> Option<Kind> {
        match v {
            0 => Some(Kind::Gas),
            1 => Some(Kind::Dark),
            2 => Some(Kind::Star),
            3 => Some(Kind::Tracer),
            _ => None,
        }
    }
    /// Sources of the gravitational field (tracers are not, by default).
    pub fn gravitates(self) -> bool {
        !matches!(self, Kind::Tracer)
    }
}

/// All particles, one array per field. Index order is the storage order; `id` is stable.
#[derive(Clone, Debug, Default)]
pub struct Particles {
    pub id: Vec<u64>,
    pub kind: Vec<Kind>,
    pub mass: Vec<f64>,
    pub pos: Vec<DVec3>,
    pub vel: Vec<DVec3>,
    /// Specific internal energy (gas and tracers).
    pub u: Vec<f64>,
    /// Smoothing length h: the kernel reaches 2h (gas and tracers).
    pub h: Vec<f64>,
    pub density: Vec<f64>,
    pub pressure: Vec<f64>,
    pub sound_speed: Vec<f64>,
    /// Neighbours within 2h (excluding the particle itself); of the gas, 0 where the
    /// backend was told the run does not record it (`Backend::set_sph_diagnostics`).
    pub n_neighbours: Vec<u32>,
    /// Total acceleration (hydro + gravity).
    pub acc: Vec<DVec3>,
    pub acc_hydro: Vec<DVec3>,
    /// The artificial-viscosity part of acc_hydro (the rest is the pressure force); 0
    /// where the backend was told the run does not record it, as n_neighbours.
    pub acc_visc: Vec<DVec3>,
    pub acc_grav: Vec<DVec3>,
    /// Gravitational potential per unit mass.
    pub potential: Vec<f64>,
    pub dudt: Vec<f64>,
    /// Largest viscous mu_ij of the particle's pairs, for the Courant condition.
    pub mu_max: Vec<f64>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.id.len()
    }
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    pub fn push(&mut self, id: u64, kind: Kind, mass: f64, pos: DVec3, vel: DVec3, u: f64) {
        self.id.push(id);
        self.kind.push(kind);
        self.mass.push(mass);
        self.pos.push(pos);
        self.vel.push(vel);
        self.u.push(u);
        self.h.push(0.0);
        self.density.push(0.0);
        self.pressure.push(0.0);
        self.sound_speed.push(0.0);
        self.n_neighbours.push(0);
        self.acc.push(DVec3::ZERO);
        self.acc_hydro.push(DVec3::ZERO);
        self.acc_visc.push(DVec3::ZERO);
        self.acc_grav.push(DVec3::ZERO);
        self.potential.push(0.0);
        self.dudt.push(0.0);
        self.mu_max.push(0.0);
    }

    /// Keep the particles for which `keep(i)` holds, in their order.
    pub fn retain(&mut self, keep: impl Fn(usize) -> bool) {
        let mask: Vec<bool> = (0..self.len()).map(keep).collect();
        fn filter<T>(v: &mut Vec<T>, mask: &[bool]) {
            let mut k = 0;
            v.retain(|_| {
                k += 1;
                mask[k - 1]
            });
        }
        filter(&mut self.id, &mask);
        filter(&mut self.kind, &mask);
        filter(&mut self.mass, &mask);
        filter(&mut self.pos, &mask);
        filter(&mut self.vel, &mask);
        filter(&mut self.u, &mask);
        filter(&mut self.h, &mask);
        filter(&mut self.density, &mask);
        filter(&mut self.pressure, &mask);
        filter(&mut self.sound_speed, &mask);
        filter(&mut self.n_neighbours, &mask);
        filter(&mut self.acc, &mask);
        filter(&mut self.acc_hydro, &mask);
        filter(&mut self.acc_visc, &mask);
        filter(&mut self.acc_grav, &mask);
        filter(&mut self.potential, &mask);
        filter(&mut self.dudt, &mask);
        filter(&mut self.mu_max, &mask);
    }

    /// Remove the particles with these IDs, keeping the others' order.
    pub fn remove_ids(&mut self, ids: &[u64]) {
        if ids.is_empty() {
            return;
        }
        let gone: std::collections::HashSet<u64> = ids.iter().copied().collect();
        let id = self.id.clone();
        self.retain(|i| !gone.contains(&id[i]));
    }

    pub fn count(&self, kind: Kind) -> usize {
        self.kind.iter().filter(|&&k| k == kind).count()
    }

    /// Indices of the particles of one kind, in storage order.
    pub fn indices_of(&self, kind: Kind) -> Vec<usize> {
        (0..self.len()).filter(|&i| self.kind[i] == kind).collect()
    }

    /// [`Self::indices_of`] as the u32 index lists the backends' passes take.
    pub fn indices_u32(&self, kind: Kind) -> Vec<u32> {
        (0..self.len() as u32)
            .filter(|&i| self.kind[i as usize] == kind)
            .collect()
    }

    /// Reject what no physics can start from: non-finite values, non-positive masses,
    /// negative internal energies, repeated IDs.
    pub fn validate(&self) -> crate::Result<()> {
        let bad = |i: usize, message: String| crate::Error::BadParticle {
            index: i,
            id: self.id[i],
            message,
        };
        for i in 0..self.len() {
            let m = self.mass[i];
            if !m.is_finite() || m <= 0.0 {
                return Err(bad(i, format!("mass must be finite and positive, got {m}")));
            }
            if !self.pos[i].is_finite() {
                return Err(bad(i, format!("position is not finite: {:?}", self.pos[i])));
            }
            if !self.vel[i].is_finite() {
                return Err(bad(i, format!("velocity is not finite: {:?}", self.vel[i])));
            }
            let u = self.u[i];
            if !u.is_finite() || u < 0.0 {
                return Err(bad(
                    i,
                    format!("internal energy must be finite and >= 0, got {u}"),
                ));
            }
        }
        let mut ids = self.id.clone();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            let i = self.id.iter().position(|&x| x == w[0]).unwrap_or(0);
            return Err(bad(i, format!("particle id {} appears twice", w[0])));
        }
        Ok(())
    }

    /// First particle with a non-finite dynamical field, for the blow-up check.
    pub fn first_non_finite(&self) -> Option<(usize, &'static str)> {
        (0..self.len()).find_map(|i| {
            if !self.pos[i].is_finite() {
                Some((i, "position"))
            } else if !self.vel[i].is_finite() {
                Some((i, "velocity"))
            } else if !self.u[i].is_finite() {
                Some((i, "internal energy"))
            } else if !self.acc[i].is_finite() {
                Some((i, "acceleration"))
            } else {
                None
            }
        })
    }
}
