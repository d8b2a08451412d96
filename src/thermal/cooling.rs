//! Radiative cooling of a primordial gas (Katz, Weinberg & Hernquist 1996, KWH96, their
//! Table 1 rates, as GADGET's cooling.c): hydrogen mass fraction X = 0.76, helium the rest,
//! collisional ionisation equilibrium (no UV background, so the abundance ratios do not
//! depend on n_e), cooling by collisional excitation, ionisation, recombination
//! (radiative and dielectronic) and free-free emission. Compton cooling off the CMB is
//! left out (z = 0). The mean molecular weight is the run's fixed `units.mu`, as for every
//! temperature in galmix.
//!
//! Every term is a product of two densities, so Λ/n_H² is a function of T alone, and at
//! fixed density dT/dt = -C ρ Λ̂(T). The update is Townsend's (2009) exact integration:
//! with Y(T) = ∫_T^{T_max} dT'/Λ̂(T') tabulated once, Y(T_new) = Y(T_old) + C ρ Δt, so the
//! step may be any length compared with the cooling time, and it never limits the
//! timestep (thesis §3.9). The temperature floor is never crossed.

use crate::units::{Units, PROTON_MASS_OVER_KB};

/// Hydrogen mass fraction.
pub const X_H: f64 = 0.76;
const K_B_CGS: f64 = 1.380_649e-16;
const M_P_CGS: f64 = 1.672_621_9e-24;
const MSUN_G: f64 = 1.988_92e33;
const KPC_CM: f64 = 3.085_677_6e21;
const MYR_S: f64 = 3.155_76e13;
/// Lowest and highest temperatures of the table [K].
const T_LOW: f64 = 10.0;
const T_HIGH: f64 = 1.0e10;
const TABLE: usize = 6000;

/// Λ/n_H² [erg cm³ s⁻¹] at temperature T [K] in collisional ionisation equilibrium.
pub fn lambda_hat(t: f64) -> f64 {
    let sqrt_t = t.sqrt();
    let t5 = 1.0 + (t / 1e5).sqrt();
    let t3 = (t / 1e3).powf(-0.2);
    let t6 = 1.0 + (t / 1e6).powf(0.7);
    // recombination and collisional ionisation rates [cm³ s⁻¹]
    let a_hp = 8.4e-11 / sqrt_t * t3 / t6;
    let a_hep = 1.5e-10 * t.powf(-0.6353);
    let a_d = 1.9e-3 * t.powf(-1.5) * (-470_000.0 / t).exp() * (1.0 + 0.3 * (-94_000.0 / t).exp());
    let a_hepp = 3.36e-10 / sqrt_t * t3 / t6;
    let g_h0 = 5.85e-11 * sqrt_t * (-157_809.1 / t).exp() / t5;
    let g_he0 = 2.38e-11 * sqrt_t * (-285_335.4 / t).exp() / t5;
    let g_hep = 5.68e-12 * sqrt_t * (-631_515.0 / t).exp() / t5;
    // abundances per n_H
    let y = (1.0 - X_H) / (4.0 * X_H);
    let n_h0 = a_hp / (a_hp + g_h0);
    let n_hp = 1.0 - n_h0;
    let (n_he0, n_hep, n_hepp) = if g_he0 > 0.0 {
        let hep = y / (1.0 + (a_hep + a_d) / g_he0 + g_hep / a_hepp);
        (hep * (a_hep + a_d) / g_he0, hep, hep * g_hep / a_hepp)
    } else {
        (y, 0.0, 0.0)
    };
    let n_e = n_hp + n_hep + 2.0 * n_hepp;
    // cooling rates [erg cm³ s⁻¹] times abundances
    let excitation = 7.50e-19 * (-118_348.0 / t).exp() / t5 * n_e * n_h0
        + 5.54e-17 * t.powf(-0.397) * (-473_638.0 / t).exp() / t5 * n_e * n_hep;
    let ionisation = (1.27e-21 * (-157_809.1 / t).exp() * n_h0
        + 9.38e-22 * (-285_335.4 / t).exp() * n_he0
        + 4.95e-22 * (-631_515.0 / t).exp() * n_hep)
        * sqrt_t
        / t5
        * n_e;
    let recombination = (8.70e-27 * sqrt_t * t3 / t6 * n_hp
        + 1.55e-26 * t.powf(0.3647) * n_hep
        + 3.48e-26 * sqrt_t * t3 / t6 * n_hepp
        + 1.24e-13
            * t.powf(-1.5)
            * (-470_000.0 / t).exp()
            * (1.0 + 0.3 * (-94_000.0 / t).exp())
            * n_hep)
        * n_e;
    let g_ff = 1.1 + 0.34 * (-(5.5 - t.log10()).powi(2) / 3.0).exp();
    let free_free = 1.42e-27 * g_ff * sqrt_t * (n_hp + n_hep + 4.0 * n_hepp) * n_e;
    excitation + ionisation + recombination + free_free
}

/// The cooling integrator for one run's units and gamma.
pub struct Cooling {
    /// ln T at the table's nodes, and Y = ∫_T^{T_HIGH} dT / Λ̂ [K / (erg cm³ s⁻¹)],
    /// decreasing with T (infinite where Λ̂ vanishes at low T).
    ln_t: Vec<f64>,
    y: Vec<f64>,
    /// T = kelvin_per_u · u.
    kelvin_per_u: f64,
    /// C ρ Δt = c_per_rho_dt · ρ Δt (internal units), in the units of Y.
    c_per_rho_dt: f64,
    t_floor: f64,
}

impl Cooling {
    pub fn new(units: &Units, gamma: f64, t_floor_k: f64) -> Cooling {
        let d = (T_HIGH / T_LOW).ln() / TABLE as f64;
        let ln_t: Vec<f64> = (0..=TABLE).map(|k| T_LOW.ln() + k as f64 * d).collect();
        // ∫ dT / Λ̂ = ∫ T / Λ̂ d ln T, Simpson's rule within each interval
        let f = |lt: f64| lt.exp() / lambda_hat(lt.exp());
        let mut y = vec![0.0; TABLE + 1];
        for k in (0..TABLE).rev() {
            let (a, b) = (ln_t[k], ln_t[k + 1]);
            y[k] = y[k + 1] + (b - a) / 6.0 * (f(a) + 4.0 * f(0.5 * (a + b)) + f(b));
        }
        let u_si_per_u = (units.velocity_kms * 1.0e3).powi(2);
        let kelvin_per_u = (gamma - 1.0) * units.mu * PROTON_MASS_OVER_KB * u_si_per_u;
        let rho_cgs = grams_per_cm3(units);
        let dt_s = units.time_myr * MYR_S;
        // dT/dt = -(gamma - 1) mu X^2 rho Λ̂ / (k_B m_p)
        let c = (gamma - 1.0) * units.mu * X_H * X_H / (K_B_CGS * M_P_CGS);
        Cooling {
            ln_t,
            y,
            kelvin_per_u,
            c_per_rho_dt: c * rho_cgs * dt_s,
            t_floor: t_floor_k.max(T_LOW),
        }
    }

    fn y_of(&self, t: f64) -> f64 {
        let lt = t.clamp(T_LOW, T_HIGH).ln();
        let d = self.ln_t[1] - self.ln_t[0];
        let s = (lt - self.ln_t[0]) / d;
        let k = (s as usize).min(TABLE - 1);
        let w = s - k as f64;
        if w == 0.0 {
            return self.y[k];
        }
        self.y[k] + w * (self.y[k + 1] - self.y[k])
    }

    /// The T with Y(T) = y (y finite, >= 0).
    fn t_of(&self, y: f64) -> f64 {
        // y decreases along the table: the last node with Y >= y, and the next
        let k = self.y.partition_point(|&v| v >= y).clamp(1, TABLE);
        let (y0, y1) = (self.y[k - 1], self.y[k]);
        if !y0.is_finite() {
            return self.ln_t[k].exp();
        }
        let w = if y0 > y1 { (y0 - y) / (y0 - y1) } else { 0.0 };
        (self.ln_t[k - 1] + w * (self.ln_t[k] - self.ln_t[k - 1])).exp()
    }

    /// u after Δt of cooling at density ρ (internal units), never below the floor; u at
    /// or below the floor is left as it is.
    pub fn cool(&self, u: f64, rho: f64, dt: f64) -> f64 {
        let t = u * self.kelvin_per_u;
        if t <= self.t_floor || rho <= 0.0 || dt <= 0.0 {
            return u;
        }
        let y_new = self.y_of(t) + self.c_per_rho_dt * rho * dt;
        let t_new = if y_new >= self.y_of(self.t_floor) {
            self.t_floor
        } else {
            self.t_of(y_new).clamp(self.t_floor, t)
        };
        t_new / self.kelvin_per_u
    }

    /// dT/dt [K per internal time unit] at T and ρ (for an independent integration).
    pub fn dtemp_dt(&self, t: f64, rho: f64) -> f64 {
        -self.c_per_rho_dt * rho * lambda_hat(t)
    }

    pub fn kelvin_per_u(&self) -> f64 {
        self.kelvin_per_u
    }
}

/// The hydrogen number density n_H [cm^-3] of gas of internal density `rho` (mass fraction
/// X_H), for thresholds given in physical units.
pub fn hydrogen_density_cm3(units: &Units, rho: f64) -> f64 {
    X_H * rho * grams_per_cm3(units) / M_P_CGS
}

/// One internal density unit in g cm^-3.
fn grams_per_cm3(units: &Units) -> f64 {
    units.mass_msun * MSUN_G / (units.length_kpc * KPC_CM).powi(3)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cooling curve has its known shape: the hydrogen peak near 2e4 K, the helium
    /// peak near 1e5 K at a few 1e-23, bremsstrahlung rising as sqrt(T) at high T, and
    /// almost nothing below 1e4 K.
    #[test]
    fn cooling_curve_shape() {
        let peak = (0..200)
            .map(|k| 10f64.powf(4.0 + k as f64 * 0.01))
            .map(|t| (lambda_hat(t), t))
            .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a });
        assert!(peak.1 > 1.2e4 && peak.1 < 1.5e5, "peak at {} K", peak.1);
        assert!(peak.0 > 5e-23 && peak.0 < 1e-21, "{}", peak.0);
        assert!(lambda_hat(5e3) < 1e-3 * peak.0);
        let ratio = lambda_hat(4e8) / lambda_hat(1e8);
        assert!((ratio - 2.0).abs() < 0.1, "free-free ~ sqrt(T): {ratio}");
    }
}
