//! Density (thesis eq. 1.6) and the smoothing-length rule of HYDRA: each gas particle has
//! its own h chosen so that about `n_neighbours` neighbours lie within 2h.
//!
//! Rule (deterministic, no iteration tolerance on floats): h is put halfway between the
//! N-th and (N+1)-th nearest neighbour distances, divided by the support 2, so exactly N
//! neighbours lie inside 2h. With a tolerance t > 0 the previous h is kept instead while it
//! still counts within N ± t neighbours (HYDRA's hysteresis, fewer searches). With t = 0,
//! the default, h is set afresh every step and so is a continuous function of the
//! positions. A kept h jumps by about t/(3N) when it is reset; with t = 2 these jumps turn
//! a change of one part in 10^4 in the timestep into 0.5% of |W(0)| in the Evrard energy
//! curves by t = 3, against 0.08% with t = 0 (BENCHMARKS.md, "The smoothing-length rule").

use crate::kernel::{self, SUPPORT};

/// Radius of the first gather, in units of 2 h_old, when h is set afresh: 1.1^3 = 1.33
/// times the volume, so about 66 candidates for 50 neighbours.
pub const FRESH_MARGIN: f64 = 1.1;

#[derive(Clone, Copy, Debug)]
pub struct SmoothingLengthRule {
    pub n_neighbours: usize,
    pub tolerance: usize,
    pub h_min: f64,
}

impl SmoothingLengthRule {
    /// Is a neighbour count acceptable for keeping the old h? Never with tolerance 0.
    pub fn accepts(&self, count: usize) -> bool {
        self.tolerance > 0 && count.abs_diff(self.n_neighbours) <= self.tolerance
    }

    /// First search radius for a particle whose previous h is `h_old` (> 0): 2 h_old when
    /// the rule may keep it, else a little beyond, so that one gather usually holds the
    /// N + 1 nearest.
    pub fn first_radius(&self, h_old: f64) -> f64 {
        if self.tolerance > 0 {
            SUPPORT * h_old
        } else {
            FRESH_MARGIN * SUPPORT * h_old
        }
    }

    /// h from the squared distances of the gathered neighbours (self excluded): at least
    /// N+1 of them, or every other particle when there are fewer. Reorders `r2`.
    pub fn from_r2(&self, r2: &mut [f64]) -> f64 {
        let n = self.n_neighbours;
        let h = if r2.len() > n {
            // the N-th and (N+1)-th smallest distances
            r2.select_nth_unstable_by(n, |a, b| a.total_cmp(b));
            let d_n1 = r2[n].sqrt();
            let d_n = r2[..n].iter().copied().fold(0.0, f64::max).sqrt();
            0.5 * (d_n + d_n1) / SUPPORT
        } else {
            // everything in the set fits inside the kernel
            let last = r2.iter().copied().fold(0.0, f64::max).sqrt();
            1.01 * last / SUPPORT
        };
        h.max(self.h_min)
    }
}

/// rho_i = m_i W(0, h_i) + sum_j m_j W(r_ij, h_i), thesis eq. (1.6).
#[inline]
pub fn density_sum(m_i: f64, h_i: f64, neighbours: impl Iterator<Item = (f64, f64)>) -> f64 {
    let mut rho = m_i * kernel::w(0.0, h_i);
    for (m_j, r) in neighbours {
        rho += m_j * kernel::w(r, h_i);
    }
    rho
}
