//! What the tracer pass finds at one tracer (thesis §2.2, §3.4): its h by the gas's rule
//! and the gas density there (its own mass not counted), P and c from its own u, the gas
//! fields interpolated there by eqs. (2.4)-(2.5),
//!   X(r_t) = sum_b m_b X_b / rho_b W(r_tb, h_t)
//! over the gas within 2 max(h_t, h_b), with the Shepard normaliser sum_b m_b / rho_b W,
//! and for an active tracer the pairwise SPH force from the same gas (src/sph/force.rs).

use crate::backend::TracerFields;
use crate::particles::Particles;
use crate::sph::{eos, kernel, HydroSum, SphParticle};
use glam::DVec3;

/// One tracer's results in a backend's tracer pass.
#[derive(Clone, Copy, Debug, Default)]
pub struct TracerSample {
    pub h: f64,
    pub density: f64,
    pub pressure: f64,
    pub sound_speed: f64,
    pub n_neighbours: u32,
    pub vel: DVec3,
    pub acc: DVec3,
    pub u: f64,
    pub dudt: f64,
    pub norm: f64,
    pub acc_hydro: DVec3,
    pub acc_visc: DVec3,
    pub dudt_hydro: f64,
    pub mu_max: f64,
}

impl TracerSample {
    /// A tracer of smoothing length h with `n_neighbours` gas within 2h, the gas density
    /// `density` there and internal energy `u`; nothing interpolated yet.
    pub fn new(h: f64, n_neighbours: u32, density: f64, gamma: f64, u: f64) -> Self {
        let pressure = eos::pressure(gamma, density, u);
        TracerSample {
            h,
            density,
            pressure,
            sound_speed: eos::sound_speed(gamma, density, pressure),
            n_neighbours,
            ..Default::default()
        }
    }

    /// Add gas particle j at distance r to the interpolated fields, eqs. (2.4)-(2.5).
    #[inline]
    pub fn interpolate(&mut self, gas: &Particles, j: usize, r: f64) {
        let w = kernel::w(r, self.h);
        let f = gas.mass[j] / gas.density[j] * w;
        self.vel += gas.vel[j] * f;
        self.acc += gas.acc[j] * f;
        self.u += gas.u[j] * f;
        self.dudt += gas.dudt[j] * f;
        self.norm += f;
    }

    /// The tracer as one side of an SPH pair (its mass and velocity given).
    pub fn as_particle(&self, mass: f64, vel: DVec3) -> SphParticle {
        let (h, rho, c) = (self.h, self.density, self.sound_speed);
        SphParticle::new(mass, vel, h, rho, self.pressure, c)
    }

    /// The SPH force from the gas (active tracers).
    pub fn set_force(&mut self, force: HydroSum) {
        self.acc_hydro = force.acc;
        self.acc_visc = force.acc_visc;
        self.dudt_hydro = force.dudt;
        self.mu_max = force.mu_max;
    }

    /// Write the tracer's own state (and with `active` its SPH force) into `p`.
    pub fn store(&self, p: &mut Particles, t: usize, active: bool) {
        p.h[t] = self.h;
        p.density[t] = self.density;
        p.pressure[t] = self.pressure;
        p.sound_speed[t] = self.sound_speed;
        p.n_neighbours[t] = self.n_neighbours;
        if active {
            p.acc_hydro[t] = self.acc_hydro;
            p.acc_visc[t] = self.acc_visc;
            p.dudt[t] = self.dudt_hydro;
            p.mu_max[t] = self.mu_max;
        } else {
            p.acc_hydro[t] = DVec3::ZERO;
            p.acc_visc[t] = DVec3::ZERO;
            p.mu_max[t] = 0.0;
        }
    }
}

impl TracerFields {
    /// Store the sample of each tracer `index[k]` into `p` (with `active` its SPH force)
    /// and return the interpolated fields.
    pub fn store_samples(
        p: &mut Particles,
        index: Vec<u32>,
        samples: impl IntoIterator<Item = TracerSample>,
        active: bool,
    ) -> TracerFields {
        let mut out = TracerFields::default();
        for (&t, s) in index.iter().zip(samples) {
            s.store(p, t as usize, active);
            out.vel.push(s.vel);
            out.acc.push(s.acc);
            out.u.push(s.u);
            out.dudt.push(s.dudt);
            out.norm.push(s.norm);
        }
        out.index = index;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::Kind;

    /// Gas on a unit lattice with density 1 and fields linear in x: the Shepard-normalised
    /// interpolation at an off-lattice point gives the linear field's value there (the
    /// lattice is symmetric about the point up to the offset), and the unnormalised one is
    /// within SPH's discretisation error of it.
    #[test]
    fn linear_field_on_a_lattice() {
        let mut gas = Particles::default();
        let x_t = DVec3::new(0.25, 0.0, 0.0);
        let mut r = Vec::new();
        for x in -4i32..=4 {
            for y in -4i32..=4 {
                for z in -4i32..=4 {
                    let pos = DVec3::new(x as f64, y as f64, z as f64);
                    let j = gas.len();
                    gas.push(
                        j as u64,
                        Kind::Gas,
                        1.0,
                        pos,
                        DVec3::new(pos.x, 2.0, 0.0),
                        3.0,
                    );
                    gas.density[j] = 1.0;
                    gas.acc[j] = DVec3::new(0.0, 0.0, -pos.x);
                    gas.dudt[j] = 1.0 + pos.x;
                    r.push((pos - x_t).length());
                }
            }
        }
        let mut s = TracerSample::new(1.3, 0, 1.0, 5.0 / 3.0, 1.0);
        for (j, &r) in r.iter().enumerate() {
            s.interpolate(&gas, j, r);
        }
        assert!((s.norm - 1.0).abs() < 5e-3, "{}", s.norm);
        let v = s.vel / s.norm;
        assert!((v - DVec3::new(0.25, 2.0, 0.0)).length() < 1e-2, "{v}");
        assert!((s.acc / s.norm - DVec3::new(0.0, 0.0, -0.25)).length() < 1e-2);
        assert!((s.u / s.norm - 3.0).abs() < 1e-12);
        assert!((s.dudt / s.norm - 1.25).abs() < 1e-2);
        // P and c from the tracer's own u by the gamma law
        assert!((s.pressure - 2.0 / 3.0).abs() < 1e-15);
    }
}
