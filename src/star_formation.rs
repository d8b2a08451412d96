//! Star formation, `[star_formation]` (off by default: the thesis's HYDRA has none). Gas
//! whose collapse its kernel no longer resolves turns, a whole particle at a time, into a
//! collisionless star particle of the same mass, position and velocity, as in the recipes
//! of Katz (1992) and Stinson et al. (2006, Gasoline and ChaNGa):
//!
//! - eligible: gas below the Jeans mass of its kernel, M_J < `jeans_ratio` × 2 N_ngb m
//!   (Bate & Burkert 1997, src/sph/jeans.rs; it stands in for the recipes' converging-flow
//!   test, since gas that fails it is collapsing faster than SPH can follow), colder than
//!   `temperature_max_k` and denser than `density_min_cm3` (n_H);
//! - each eligible particle forms a star over an interval Δt with probability
//!   p = 1 − exp(−c* Δt / t_dyn), t_dyn = (4πGρ)^(−1/2) (Stinson et al. 2006, eq. 2 with
//!   m_star = m_gas), drawn from a hash of (`seed`, particle ID, step): any thread count
//!   and a restart draw the same;
//! - applied where every particle is synchronised (after a global step, after a
//!   hierarchical block), so that no step is left half kicked; a contour's members stay
//!   gas, since the contour is of gas (thesis §3.5).
//!
//! Mass and momentum are kept exactly; the new star's thermal energy m u leaves the gas,
//! as cooling's does, and so leaves energy.csv's total.

use crate::config::{check, positive, Checked};
use crate::particles::{Kind, Particles};
use crate::sph::jeans;
use crate::thermal::cooling::hydrogen_density_cm3;
use crate::units::Units;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::f64::consts::PI;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StarFormationParams {
    pub enabled: bool,
    /// c*: the fraction of eligible gas turned to stars per dynamical time.
    pub efficiency: f64,
    /// Gas forms stars only where M_J < jeans_ratio × 2 N_ngb m.
    pub jeans_ratio: f64,
    /// ... and where colder than this [K] ...
    pub temperature_max_k: f64,
    /// ... and denser than this hydrogen number density [cm^-3].
    pub density_min_cm3: f64,
    /// Seed of the draws.
    pub seed: u64,
}

impl Default for StarFormationParams {
    fn default() -> Self {
        StarFormationParams {
            enabled: false,
            efficiency: 0.05,
            jeans_ratio: 1.0,
            temperature_max_k: 1.5e4,
            density_min_cm3: 0.1,
            seed: 1,
        }
    }
}

impl StarFormationParams {
    /// The section is left out of the canonical parameter text while at its defaults, so
    /// that the parameters' hash of runs made before it existed is unchanged.
    pub fn is_default(&self) -> bool {
        *self == StarFormationParams::default()
    }

    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        check(
            positive(self.efficiency),
            "star_formation.efficiency",
            self.efficiency,
            "finite and > 0",
        )?;
        check(
            positive(self.jeans_ratio),
            "star_formation.jeans_ratio",
            self.jeans_ratio,
            "finite and > 0 (1 = below the Jeans mass of the kernel)",
        )?;
        check(
            positive(self.temperature_max_k),
            "star_formation.temperature_max_k",
            self.temperature_max_k,
            "finite and > 0",
        )?;
        check(
            self.density_min_cm3.is_finite() && self.density_min_cm3 >= 0.0,
            "star_formation.density_min_cm3",
            self.density_min_cm3,
            "finite and >= 0",
        )
    }
}

/// The recipe of a run, in internal units.
#[derive(Clone, Debug)]
pub struct StarFormation {
    params: StarFormationParams,
    units: Units,
    gamma: f64,
    n_neighbours: u32,
}

/// What one pass formed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Formed {
    pub count: u64,
    pub mass: f64,
    /// Σ m u of the new stars: the thermal energy that left the gas.
    pub thermal: f64,
}

impl Formed {
    pub fn add(&mut self, other: Formed) {
        self.count += other.count;
        self.mass += other.mass;
        self.thermal += other.thermal;
    }
}

impl StarFormation {
    pub fn new(
        params: &StarFormationParams,
        units: Units,
        gamma: f64,
        n_neighbours: u32,
    ) -> StarFormation {
        StarFormation {
            params: params.clone(),
            units,
            gamma,
            n_neighbours,
        }
    }

    /// Whether gas particle i of `p` may form a star.
    pub fn eligible(&self, p: &Particles, i: usize) -> bool {
        let s = &self.params;
        p.kind[i] == Kind::Gas
            && self.units.temperature_k(p.u[i], self.gamma) < s.temperature_max_k
            && hydrogen_density_cm3(&self.units, p.density[i]) > s.density_min_cm3
            && jeans::kernel_ratio(p, i, self.gamma, self.units.g, self.n_neighbours)
                < s.jeans_ratio
    }

    /// p = 1 − exp(−c* Δt / t_dyn) at density `density` over `dt`.
    pub fn probability(&self, density: f64, dt: f64) -> f64 {
        let t_dyn = (4.0 * PI * self.units.g * density).sqrt().recip();
        -(-self.params.efficiency * dt / t_dyn).exp_m1()
    }

    /// Turns the eligible gas of `p` into stars, each with its probability over the `dt`
    /// that ended at step `step`; the particles with IDs in `keep` stay gas, and so does
    /// the last N_ngb + 1 gas particles, the fewest the SPH passes can work with.
    pub fn form(&self, p: &mut Particles, keep: &HashSet<u64>, dt: f64, step: u64) -> Formed {
        let mut formed = Formed::default();
        let mut gas = p.count(Kind::Gas);
        for i in 0..p.len() {
            if gas <= self.n_neighbours as usize + 1 {
                break;
            }
            if keep.contains(&p.id[i]) || !self.eligible(p, i) {
                continue;
            }
            if uniform(self.params.seed, p.id[i], step) < self.probability(p.density[i], dt) {
                formed.add(Formed {
                    count: 1,
                    mass: p.mass[i],
                    thermal: p.mass[i] * p.u[i],
                });
                become_star(p, i);
                gas -= 1;
            }
        }
        formed
    }
}

/// Gas particle i as a star: it keeps its gravity and loses its hydro force, so that the
/// next opening kick is a star's.
fn become_star(p: &mut Particles, i: usize) {
    p.kind[i] = Kind::Star;
    p.acc[i] -= p.acc_hydro[i];
    p.acc_hydro[i] = DVec3::ZERO;
    p.acc_visc[i] = DVec3::ZERO;
    p.dudt[i] = 0.0;
    p.mu_max[i] = 0.0;
}

/// A uniform number in [0, 1) from (seed, id, step): SplitMix64 (Steele, Lea & Flood 2014)
/// applied in turn.
fn uniform(seed: u64, id: u64, step: u64) -> f64 {
    let mix = |mut z: u64| {
        z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    let z = mix(mix(mix(seed) ^ id) ^ step);
    (z >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::System;

    fn recipe(efficiency: f64) -> StarFormation {
        let params = StarFormationParams {
            enabled: true,
            efficiency,
            ..Default::default()
        };
        let units = Units::new(System::Astro, 1.0, 1.0, 0.6);
        StarFormation::new(&params, units, 5.0 / 3.0, 50)
    }

    /// `n` gas particles of mass 1e4 M_sun at 8,000 K and density `rho` [M_sun/kpc^3].
    fn cold_gas(n: usize, rho: f64, sf: &StarFormation) -> Particles {
        let mut p = Particles::default();
        let u = sf.units.internal_energy(8000.0, sf.gamma);
        for k in 0..n {
            let x = DVec3::new(k as f64, 0.5 * k as f64, 0.0);
            let v = DVec3::new(1.0, -2.0 * k as f64, 3.0);
            p.push(k as u64, Kind::Gas, 1e4, x, v, u);
            p.density[k] = rho;
            p.acc_hydro[k] = DVec3::new(0.5, 0.0, 0.0);
            p.acc[k] = DVec3::new(1.5, 0.0, 0.0);
        }
        p
    }

    #[test]
    fn the_fraction_formed_is_the_recipes_probability() {
        // 20,000 identical particles over one interval: the fraction formed is
        // 1 − exp(−c* Δt sqrt(4πGρ)), within 4 binomial standard deviations
        let sf = recipe(0.05);
        let rho = 1e14;
        let mut p = cold_gas(20_000, rho, &sf);
        let dt = 1e-4;
        let expect = 1.0 - (-0.05 * dt * (4.0 * PI * sf.units.g * rho).sqrt()).exp();
        assert!(expect > 0.05 && expect < 0.5, "{expect}");
        let f = sf.form(&mut p, &HashSet::new(), dt, 7);
        let frac = f.count as f64 / 20_000.0;
        let sigma = (expect * (1.0 - expect) / 20_000.0).sqrt();
        assert!((frac - expect).abs() < 4.0 * sigma, "{frac} {expect}");
        assert_eq!(p.count(Kind::Star) as u64, f.count);
    }

    #[test]
    fn a_new_star_keeps_mass_and_momentum_and_takes_its_thermal_energy() {
        // 70 particles, two kept: the first 19 others form stars, which leaves 51 gas
        let sf = recipe(1e6);
        let mut p = cold_gas(70, 1e14, &sf);
        let before = p.clone();
        let members: HashSet<u64> = [3, 4].into_iter().collect();
        let f = sf.form(&mut p, &members, 1e-3, 1);
        assert_eq!(f.count, 19);
        let stars: Vec<usize> = (0..70)
            .filter(|i| !members.contains(&(*i as u64)))
            .take(19)
            .collect();
        for i in 0..70 {
            assert_eq!(
                (p.mass[i], p.pos[i], p.vel[i]),
                (before.mass[i], before.pos[i], before.vel[i])
            );
            let star = stars.contains(&i);
            assert_eq!(p.kind[i] == Kind::Star, star, "{i}");
            if star {
                assert_eq!(p.acc[i], DVec3::new(1.0, 0.0, 0.0), "gravity alone");
                assert_eq!(p.acc_hydro[i], DVec3::ZERO);
            } else {
                assert_eq!(p.acc[i], before.acc[i]);
            }
        }
        let m_u: f64 = stars.iter().map(|&i| p.mass[i] * p.u[i]).sum();
        assert!((f.thermal - m_u).abs() <= 1e-12 * m_u);
        assert_eq!(f.mass, 19e4);
    }

    #[test]
    fn the_last_kernel_of_gas_stays_gas() {
        let sf = recipe(1e6);
        let mut p = cold_gas(60, 1e14, &sf);
        let f = sf.form(&mut p, &HashSet::new(), 1e-3, 1);
        assert_eq!((f.count, p.count(Kind::Gas)), (9, 51));
    }

    #[test]
    fn only_unresolved_cold_dense_gas_is_eligible() {
        let sf = recipe(0.05);
        let mut p = cold_gas(4, 1e14, &sf);
        // M_J of 8,000 K gas at 1e14 M_sun/kpc^3 (n_H 3e6 cm^-3) is far below 100 × 1e4 M_sun
        let ratio = jeans::kernel_ratio(&p, 0, sf.gamma, sf.units.g, 50);
        assert!(ratio < 0.1, "{ratio}");
        p.u[1] = sf.units.internal_energy(2e4, sf.gamma);
        p.density[2] = 1e3; // n_H 3e-5 cm^-3
        p.kind[3] = Kind::Star;
        let e: Vec<bool> = (0..4).map(|i| sf.eligible(&p, i)).collect();
        assert_eq!(e, [true, false, false, false]);
        // dense enough (n_H 0.3 cm^-3) but resolved: M_J about 6e8 M_sun
        let mut warm = cold_gas(1, 1e7, &sf);
        warm.u[0] = sf.units.internal_energy(1.4e4, sf.gamma);
        assert!(jeans::kernel_ratio(&warm, 0, sf.gamma, sf.units.g, 50) > 1.0);
        assert!(!sf.eligible(&warm, 0));
    }

    #[test]
    fn the_draws_depend_on_the_particle_and_the_step_alone() {
        assert_eq!(uniform(1, 42, 9), uniform(1, 42, 9));
        let draws: HashSet<u64> = (0..1000)
            .flat_map(|k| [uniform(1, k, 9), uniform(1, 9, k), uniform(2, k, 9)])
            .map(f64::to_bits)
            .collect();
        assert_eq!(draws.len(), 3000 - 1, "only (1, 9, 9) is drawn twice");
        let mean = (0..100_000).map(|k| uniform(3, k, 0)).sum::<f64>() / 1e5;
        assert!((mean - 0.5).abs() < 0.004, "{mean}");
    }
}
