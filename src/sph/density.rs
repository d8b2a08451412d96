//! Density, thesis eq. (1.6): the kernel-weighted mass of the gather set, the gas within
//! 2h of the point, with h by the smoothing-length rule (src/sph/smoothing_length.rs).

use super::kernel;

/// The gas density at a point that is not gas itself (a tracer, whose own mass is not
/// counted): eq. (1.6) without the self term.
#[inline]
pub fn density_at(h: f64, neighbours: impl Iterator<Item = (f64, f64)>) -> f64 {
    add_neighbours(0.0, h, neighbours)
}

/// rho_i = m_i W(0, h_i) + sum_j m_j W(r_ij, h_i), thesis eq. (1.6), for a particle of
/// mass m_i over its gather list (r_ij^2, j), the masses by index: the kernel values
/// first, in a loop of their own (into `w`, scratch) that the compiler vectorises, square
/// roots and divisions two at a time, then summed in the list's order, so that the sum is
/// the one term after another of eq. (1.6) bit for bit.
#[inline]
pub fn density_of_gather(
    m_i: f64,
    h_i: f64,
    gather: &[(f64, u32)],
    mass: &[f64],
    w: &mut Vec<f64>,
) -> f64 {
    w.clear();
    w.extend(gather.iter().map(|&(r2, _)| kernel::w(r2.sqrt(), h_i)));
    let mut rho = m_i * kernel::w(0.0, h_i);
    for (&(_, j), &w_ij) in gather.iter().zip(w.iter()) {
        rho += mass[j as usize] * w_ij;
    }
    rho
}

#[inline]
fn add_neighbours(mut rho: f64, h: f64, neighbours: impl Iterator<Item = (f64, f64)>) -> f64 {
    for (m_j, r) in neighbours {
        rho += m_j * kernel::w(r, h);
    }
    rho
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A simple cubic lattice of unit spacing and unit masses has density 1; the sum over
    /// it at h = 1.3 (about 70 neighbours) is within SPH's discretisation error of it.
    #[test]
    fn lattice_density_is_one() {
        let (mut nb, mut gather) = (Vec::new(), Vec::new());
        for x in -3i32..=3 {
            for y in -3i32..=3 {
                for z in -3i32..=3 {
                    let r2 = (x * x + y * y + z * z) as f64;
                    if r2 > 0.0 {
                        nb.push((1.0, r2.sqrt()));
                        gather.push((r2, 0));
                    }
                }
            }
        }
        let rho = density_of_gather(1.0, 1.3, &gather, &[1.0], &mut Vec::new());
        assert!((rho - 1.0).abs() < 5e-3, "{rho}");
        // the point's own mass is the self term
        let at = density_at(1.3, nb.iter().copied());
        assert!((rho - at - kernel::w(0.0, 1.3)).abs() < 1e-12);
    }

    /// From a gather list, eq. (1.6) summed term after term, bit for bit, past the kernel's
    /// support and at r = 0 too.
    #[test]
    fn gather_density_is_the_sum_bit_for_bit() {
        let mass: Vec<f64> = (0..400).map(|j| 1.0 + 0.01 * (j % 7) as f64).collect();
        let gather: Vec<(f64, u32)> = (0..400u32)
            .map(|j| ((j as f64 * 0.37).sin().powi(2) * 4.4 + 1e-3 * j as f64, j))
            .chain([(0.0, 7)])
            .collect();
        let (m_i, h) = (1.3, 0.97);
        let mut want = m_i * kernel::w(0.0, h);
        for &(r2, j) in &gather {
            want += mass[j as usize] * kernel::w(r2.sqrt(), h);
        }
        let got = density_of_gather(m_i, h, &gather, &mass, &mut Vec::new());
        assert_eq!(got.to_bits(), want.to_bits());
    }

    /// One neighbour, by hand: W(0.5, 1) = (1 - 1.5/4 + 0.75/8) / pi.
    #[test]
    fn one_neighbour_by_hand() {
        let w_half = (1.0 - 0.375 + 0.09375) / std::f64::consts::PI;
        let rho = density_of_gather(2.0, 1.0, &[(0.25, 0)], &[3.0], &mut Vec::new());
        assert!((rho - (2.0 / std::f64::consts::PI + 3.0 * w_half)).abs() < 1e-14);
    }
}
