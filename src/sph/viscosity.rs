//! Monaghan artificial viscosity, thesis eqs. (3.1)-(3.2) (Monaghan 1992; Thacker et al.
//! 2000):
//! Pi_ij = (-alpha mu_ij cbar_ij + beta mu_ij^2) / rhobar_ij,
//! mu_ij = hbar_ij v_ij·r_ij / (r_ij^2 + nu^2) for approaching pairs, else 0,
//! nu^2 = nu2_factor hbar_ij^2.

#[derive(Clone, Copy, Debug)]
pub struct Viscosity {
    pub alpha: f64,
    pub beta: f64,
    pub nu2_factor: f64,
}

impl Viscosity {
    /// mu_ij (<= 0), eq. (3.2).
    #[inline]
    pub fn mu(&self, h_bar: f64, v_dot_r: f64, r2: f64) -> f64 {
        if v_dot_r < 0.0 {
            h_bar * v_dot_r / (r2 + self.nu2_factor * h_bar * h_bar)
        } else {
            0.0
        }
    }

    /// Pi_ij, eq. (3.1).
    #[inline]
    pub fn pi(&self, mu: f64, c_bar: f64, rho_bar: f64) -> f64 {
        (-self.alpha * mu * c_bar + self.beta * mu * mu) / rho_bar
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eqs. (3.1)-(3.2) by hand: hbar = 0.5, v·r = -0.2, r^2 = 0.09, nu^2 = 0.01 * 0.25.
    #[test]
    fn by_hand() {
        let v = Viscosity {
            alpha: 1.0,
            beta: 2.0,
            nu2_factor: 0.01,
        };
        let mu = v.mu(0.5, -0.2, 0.09);
        assert!((mu - (-0.1 / 0.0925)).abs() < 1e-15);
        let pi = v.pi(mu, 1.5, 2.0);
        assert!((pi - (-1.5 * mu + 2.0 * mu * mu) / 2.0).abs() < 1e-15);
        assert!(pi > 0.0);
        // receding pairs feel none
        assert_eq!(v.mu(0.5, 0.2, 0.09), 0.0);
    }
}
