//! The pair interaction of the hydrodynamic force: symmetrised pressure gradient (thesis
//! eq. 2.1) with the kernel gradient averaged over h_i and h_j, the Monaghan viscosity, and
//! the matching internal-energy equation
//!   du_i/dt = sum_j m_j (P_i/rho_i^2 + Pi_ij/2) v_ij · grad_i Wbar_ij,
//! which with the momentum equation conserves total energy exactly for any h (Monaghan 1992).

use super::kernel;
use super::viscosity::Viscosity;
use crate::particles::Particles;
use glam::DVec3;

/// What the pair sum needs of one particle.
#[derive(Clone, Copy, Debug)]
pub struct SphParticle {
    pub mass: f64,
    pub vel: DVec3,
    pub h: f64,
    pub density: f64,
    /// P / rho^2, the particle's term of eq. (2.1), formed once rather than per pair.
    pub p_over_rho2: f64,
    pub sound_speed: f64,
}

impl SphParticle {
    pub fn new(mass: f64, vel: DVec3, h: f64, density: f64, pressure: f64, c: f64) -> Self {
        SphParticle {
            mass,
            vel,
            h,
            density,
            p_over_rho2: pressure / (density * density),
            sound_speed: c,
        }
    }

    /// Particle i's state as the density pass left it.
    #[inline]
    pub fn of(p: &Particles, i: usize) -> Self {
        let (rho, c) = (p.density[i], p.sound_speed[i]);
        SphParticle::new(p.mass[i], p.vel[i], p.h[i], rho, p.pressure[i], c)
    }
}

/// Contribution of j to particle i.
#[derive(Clone, Copy, Debug, Default)]
pub struct HydroPair {
    /// Pressure part of dv_i/dt.
    pub acc_pressure: DVec3,
    /// Viscous part of dv_i/dt.
    pub acc_viscous: DVec3,
    pub dudt: f64,
    /// mu_ij (<= 0), for the Courant condition.
    pub mu: f64,
}

/// Pair term for i from j; `dx` = x_i - x_j, `r2` = |dx|^2 (> 0).
#[inline]
pub fn hydro_pair(
    pi: &SphParticle,
    pj: &SphParticle,
    dx: DVec3,
    r2: f64,
    visc: &Viscosity,
) -> HydroPair {
    let r = r2.sqrt();
    // grad_i Wbar = dx * ((1/r dW/dr)(h_i) + (1/r dW/dr)(h_j)) / 2; one kernel call where
    // h_i = h_j (a clump at h_min), the same value bit for bit
    let g_i = kernel::grad_over_r(r, pi.h);
    let g_bar = if pi.h == pj.h {
        g_i
    } else {
        0.5 * (g_i + kernel::grad_over_r(r, pj.h))
    };
    let grad = dx * g_bar;
    let dv = pi.vel - pj.vel;
    let h_bar = 0.5 * (pi.h + pj.h);
    let mu = visc.mu(h_bar, dv.dot(dx), r2);
    let pi_ij = if mu < 0.0 {
        let c_bar = 0.5 * (pi.sound_speed + pj.sound_speed);
        let rho_bar = 0.5 * (pi.density + pj.density);
        visc.pi(mu, c_bar, rho_bar)
    } else {
        0.0
    };
    let (p_i, p_j) = (pi.p_over_rho2, pj.p_over_rho2);
    HydroPair {
        acc_pressure: grad * (-pj.mass * (p_i + p_j)),
        acc_viscous: grad * (-pj.mass * pi_ij),
        dudt: pj.mass * (p_i + 0.5 * pi_ij) * dv.dot(grad),
        mu,
    }
}

/// The sum of [`hydro_pair`] over a particle's pairs: dv_i/dt (thesis eq. 2.1 with the
/// viscosity), its viscous part, du_i/dt, and max_j(-mu_ij) for the Courant condition.
#[derive(Clone, Copy, Debug, Default)]
pub struct HydroSum {
    pub acc: DVec3,
    pub acc_visc: DVec3,
    pub dudt: f64,
    pub mu_max: f64,
}

impl HydroSum {
    #[inline]
    pub fn add(&mut self, pair: HydroPair) {
        self.acc += pair.acc_pressure + pair.acc_viscous;
        self.acc_visc += pair.acc_viscous;
        self.dudt += pair.dudt;
        self.mu_max = self.mu_max.max(-pair.mu);
    }

    /// Write the sums of the gas particles `(i, sum)` into acc_hydro, acc_visc, dudt and
    /// mu_max; every other particle's acc_hydro and acc_visc are zero.
    pub fn store_all(p: &mut Particles, sums: impl IntoIterator<Item = (usize, HydroSum)>) {
        p.acc_hydro.iter_mut().for_each(|a| *a = DVec3::ZERO);
        p.acc_visc.iter_mut().for_each(|a| *a = DVec3::ZERO);
        Self::store(p, sums);
    }

    /// Write the sums `(i, sum)` of some gas particles; the others' are untouched.
    pub fn store(p: &mut Particles, sums: impl IntoIterator<Item = (usize, HydroSum)>) {
        for (i, s) in sums {
            p.acc_hydro[i] = s.acc;
            p.acc_visc[i] = s.acc_visc;
            p.dudt[i] = s.dudt;
            p.mu_max[i] = s.mu_max;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn particle(mass: f64, vel: DVec3, h: f64, density: f64, pressure: f64) -> SphParticle {
        let c = (5.0 / 3.0 * pressure / density).sqrt();
        SphParticle::new(mass, vel, h, density, pressure, c)
    }

    const VISC: Viscosity = Viscosity {
        alpha: 1.0,
        beta: 2.0,
        nu2_factor: 0.01,
    };

    /// With h_i = h_j and no viscosity, eq. (2.1) against a central finite difference of W
    /// for grad_i W.
    #[test]
    fn pressure_force_matches_finite_difference() {
        let dx = DVec3::new(0.3, -0.2, 0.5);
        let pi = particle(1.0, DVec3::ZERO, 0.6, 2.0, 3.0);
        let pj = particle(1.5, DVec3::ZERO, 0.6, 1.2, 0.7);
        let e = 1e-6;
        let grad = DVec3::new(
            kernel::w((dx + DVec3::X * e).length(), 0.6)
                - kernel::w((dx - DVec3::X * e).length(), 0.6),
            kernel::w((dx + DVec3::Y * e).length(), 0.6)
                - kernel::w((dx - DVec3::Y * e).length(), 0.6),
            kernel::w((dx + DVec3::Z * e).length(), 0.6)
                - kernel::w((dx - DVec3::Z * e).length(), 0.6),
        ) / (2.0 * e);
        let expect = -grad * pj.mass * (3.0 / 4.0 + 0.7 / 1.44);
        let pair = hydro_pair(&pi, &pj, dx, dx.length_squared(), &VISC);
        assert!((pair.acc_pressure - expect).length() < 1e-8 * expect.length());
        assert_eq!(pair.acc_viscous, DVec3::ZERO);
        assert_eq!(pair.mu, 0.0);
    }

    /// An approaching pair with unequal h: the forces are equal and opposite (momentum)
    /// and the work they do is the heat they make (total energy), Monaghan (1992).
    #[test]
    fn pair_conserves_momentum_and_energy() {
        let dx = DVec3::new(0.4, 0.1, -0.3);
        let pi = particle(1.0, DVec3::new(-0.5, 0.2, 0.1), 0.5, 2.0, 3.0);
        let pj = particle(1.5, DVec3::new(0.4, -0.1, 0.0), 0.8, 1.2, 0.7);
        let r2 = dx.length_squared();
        let ij = hydro_pair(&pi, &pj, dx, r2, &VISC);
        let ji = hydro_pair(&pj, &pi, -dx, r2, &VISC);
        assert!(ij.mu < 0.0 && ij.acc_viscous != DVec3::ZERO);
        assert!((ij.mu - ji.mu).abs() < 1e-15);
        let a_ij = ij.acc_pressure + ij.acc_viscous;
        let a_ji = ji.acc_pressure + ji.acc_viscous;
        assert!((a_ij * pi.mass + a_ji * pj.mass).length() < 1e-12);
        let work = pi.mass * pi.vel.dot(a_ij) + pj.mass * pj.vel.dot(a_ji);
        let heat = pi.mass * ij.dudt + pj.mass * ji.dudt;
        assert!((work + heat).abs() < 1e-12, "{work} {heat}");
    }
}
