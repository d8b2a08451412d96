//! The pair interaction of the hydrodynamic force: symmetrised pressure gradient (thesis
//! eq. 2.1) with the kernel gradient averaged over h_i and h_j, the Monaghan viscosity, and
//! the matching internal-energy equation
//!   du_i/dt = sum_j m_j (P_i/rho_i^2 + Pi_ij/2) v_ij · grad_i Wbar_ij,
//! which with the momentum equation conserves total energy exactly for any h (Monaghan 1992).

use super::viscosity::Viscosity;
use crate::kernel;
use glam::DVec3;

/// What the pair sum needs of one particle.
#[derive(Clone, Copy, Debug)]
pub struct SphParticle {
    pub mass: f64,
    pub vel: DVec3,
    pub h: f64,
    pub density: f64,
    pub pressure: f64,
    pub sound_speed: f64,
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
    // grad_i Wbar = dx * ((1/r dW/dr)(h_i) + (1/r dW/dr)(h_j)) / 2
    let grad = dx * (0.5 * (kernel::grad_over_r(r, pi.h) + kernel::grad_over_r(r, pj.h)));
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
    let p_i = pi.pressure / (pi.density * pi.density);
    let p_j = pj.pressure / (pj.density * pj.density);
    HydroPair {
        acc_pressure: grad * (-pj.mass * (p_i + p_j)),
        acc_viscous: grad * (-pj.mass * pi_ij),
        dudt: pj.mass * (p_i + 0.5 * pi_ij) * dv.dot(grad),
        mu,
    }
}
