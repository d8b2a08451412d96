//! The Jeans condition of SPH (Bate & Burkert 1997): gravitational collapse is resolved
//! only while a particle's Jeans mass M_J = (π^{5/2}/6) c_s³ / (G³ ρ)^{1/2} exceeds the
//! mass of its kernel, 2 N_ngb m. Gas that cools and collapses below that (as Model 63's
//! clumps do at `sph.h_min`) fragments numerically; the run's log counts it at every
//! snapshot, so that a user sees where the clumps are no longer physics. Where
//! `thermal.jeans_floor` is set, [`JeansFloor`] keeps the gas resolved by a floor on u.

use super::eos;
use crate::particles::{Kind, Particles};
use std::f64::consts::PI;

/// The Jeans mass of gas of density `density`, sound speed `c_s`, with gravitational
/// constant `g` (any consistent units).
pub fn jeans_mass(density: f64, c_s: f64, g: f64) -> f64 {
    PI.powf(2.5) / 6.0 * c_s.powi(3) / (g.powi(3) * density).sqrt()
}

/// How far below 1 a particle's M_J / (2 N_ngb m) must be to count as failing: gas held
/// by a floor of ratio 1 reads back from a snapshot's f32 fields within about 10⁻⁷ of it.
const RATIO_ROUNDING: f64 = 1e-6;

/// The gas of a state that fails the condition.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JeansCount {
    pub gas: usize,
    pub unresolved: usize,
    /// Of the gas's mass.
    pub unresolved_mass_fraction: f64,
    /// The smallest M_J / (2 N_ngb m) over the gas (infinite without gas).
    pub min_ratio: f64,
}

/// M_J / (2 N_ngb m) of gas particle i of `p`: below 1 its collapse is not resolved.
pub fn kernel_ratio(p: &Particles, i: usize, gamma: f64, g: f64, n_neighbours: u32) -> f64 {
    let rho = p.density[i];
    let c_s = eos::sound_speed(gamma, rho, eos::pressure(gamma, rho, p.u[i]));
    jeans_mass(rho, c_s, g) / (2.0 * n_neighbours as f64 * p.mass[i])
}

/// The condition over the gas of `p`, c_s from each particle's u and `gamma`, kernels of
/// `n_neighbours`.
pub fn unresolved_gas(p: &Particles, gamma: f64, g: f64, n_neighbours: u32) -> JeansCount {
    let mut c = JeansCount {
        min_ratio: f64::INFINITY,
        ..Default::default()
    };
    let (mut mass, mut lost) = (0.0, 0.0);
    for i in p.indices_of(Kind::Gas) {
        let ratio = kernel_ratio(p, i, gamma, g, n_neighbours);
        c.gas += 1;
        mass += p.mass[i];
        c.min_ratio = c.min_ratio.min(ratio);
        if ratio < 1.0 - RATIO_ROUNDING {
            c.unresolved += 1;
            lost += p.mass[i];
        }
    }
    if mass > 0.0 {
        c.unresolved_mass_fraction = lost / mass;
    }
    c
}

/// [`unresolved_gas`] of a run's state `p` with its parameters' γ, G and N_ngb; None for
/// a run without self-gravity, where the condition does not apply.
pub fn of_run(p: &Particles, params: &crate::config::Params) -> Option<JeansCount> {
    if params.gravity.solver == crate::config::GravitySolver::None {
        return None;
    }
    let g = params.units.resolve().g;
    let sph = &params.sph;
    Some(unresolved_gas(p, sph.gamma, g, sph.n_neighbours))
}

/// A floor on the gas's specific energy that holds its Jeans mass at `ratio` times its
/// kernel's mass: M_J = ratio · 2 N_ngb m gives c_s² = (6 ratio 2 N_ngb m / π^{5/2})^{2/3}
/// G ρ^{1/3}, so u_J = c_s² / (γ (γ − 1)) ∝ m^{2/3} ρ^{1/3}. That is an effective equation
/// of state P ∝ ρ^{4/3}, the index at which M_J no longer falls with density (the floors of
/// Robertson & Kravtsov 2008 and Schaye & Dalla Vecchia 2008 for the same purpose).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JeansFloor {
    /// u_J / (m^{2/3} ρ^{1/3}).
    coefficient: f64,
}

impl JeansFloor {
    pub fn new(ratio: f64, n_neighbours: u32, gamma: f64, g: f64) -> JeansFloor {
        let kernel_masses = ratio * 2.0 * n_neighbours as f64;
        let c2 = (6.0 * kernel_masses / PI.powf(2.5)).powf(2.0 / 3.0) * g;
        JeansFloor {
            coefficient: c2 / (gamma * (gamma - 1.0)),
        }
    }

    /// u_J of gas of density `density` in particles of mass `mass`.
    pub fn energy(&self, density: f64, mass: f64) -> f64 {
        self.coefficient * (mass * mass * density).cbrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn jeans_mass_is_the_sphere_of_diameter_the_jeans_length() {
        // M_J = (4π/3) ρ (λ_J/2)³ with λ_J = (π c_s²/(G ρ))^{1/2} (Jeans 1902); 10 K
        // molecular gas (μ = 2.33) at 10⁴ cm⁻³, in cgs: about 2.9 M_sun
        let (g, m_h, k_b, m_sun): (f64, f64, f64, f64) =
            (6.674e-8, 1.6726e-24, 1.3807e-16, 1.989e33);
        let rho = 1e4 * 2.33 * m_h;
        let c_s = (k_b * 10.0 / (2.33 * m_h)).sqrt();
        let lambda_j = (PI * c_s * c_s / (g * rho)).sqrt();
        let sphere = 4.0 / 3.0 * PI * rho * (0.5 * lambda_j).powi(3);
        let m = jeans_mass(rho, c_s, g);
        assert!((m / sphere - 1.0).abs() < 1e-12, "{m} {sphere}");
        assert!((m / m_sun - 2.86).abs() < 0.02, "{}", m / m_sun);
    }

    #[test]
    fn only_gas_below_the_jeans_mass_of_its_kernel_is_counted() {
        // G = 1, γ = 5/3, u = 0.9 so that c_s = 1: M_J = 2.9156 / sqrt(ρ); with
        // N = 50 and m = 0.01 the kernel holds 1, so ρ > 8.5 is unresolved
        let mut p = Particles::default();
        for (k, rho) in [1.0, 4.0, 9.0, 100.0].into_iter().enumerate() {
            p.push(k as u64, Kind::Gas, 0.01, DVec3::ZERO, DVec3::ZERO, 0.9);
            p.density[k] = rho;
        }
        p.push(9, Kind::Star, 1.0, DVec3::ZERO, DVec3::ZERO, 0.0);
        let c = unresolved_gas(&p, 5.0 / 3.0, 1.0, 50);
        assert_eq!((c.gas, c.unresolved), (4, 2));
        assert!((c.unresolved_mass_fraction - 0.5).abs() < 1e-12);
        assert!((c.min_ratio - 0.29156).abs() < 1e-4, "{}", c.min_ratio);
    }

    #[test]
    fn gas_at_the_floor_has_the_jeans_mass_it_asks_for() {
        // at every density the floor's u gives M_J = ratio · 2 N_ngb m exactly, which
        // the counter then finds at that ratio
        let (gamma, g, n) = (5.0 / 3.0, 4.5e-6, 50);
        let floor = JeansFloor::new(1.5, n, gamma, g);
        let mut p = Particles::default();
        for (k, rho) in [1e-3, 1.0, 3e2, 1e6].into_iter().enumerate() {
            let m = 1e3 * (k + 1) as f64;
            p.push(
                k as u64,
                Kind::Gas,
                m,
                DVec3::ZERO,
                DVec3::ZERO,
                floor.energy(rho, m),
            );
            p.density[k] = rho;
        }
        let c = unresolved_gas(&p, gamma, g, n);
        assert_eq!(c.unresolved, 0);
        assert!((c.min_ratio - 1.5).abs() < 1e-9, "{}", c.min_ratio);
        for k in 0..4 {
            let c_s = eos::sound_speed(
                gamma,
                p.density[k],
                eos::pressure(gamma, p.density[k], p.u[k]),
            );
            let ratio = jeans_mass(p.density[k], c_s, g) / (2.0 * n as f64 * p.mass[k]);
            assert!((ratio - 1.5).abs() < 1e-9, "{k}: {ratio}");
        }
        // a floor of ratio 1, read back as a snapshot stores it (f32), fails nothing
        let floor = JeansFloor::new(1.0, n, gamma, g);
        for k in 0..4 {
            p.u[k] = floor.energy(p.density[k], p.mass[k]) as f32 as f64;
            p.density[k] = p.density[k] as f32 as f64;
        }
        assert_eq!(unresolved_gas(&p, gamma, g, n).unresolved, 0);
    }
}
