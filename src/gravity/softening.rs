//! S2 softening (Hockney & Eastwood 1988; the softening of HYDRA, Couchman 1991): each mass
//! is a sphere of diameter `a` whose density falls linearly to zero. With u = 2r/a the pair
//! force per unit G m_i m_j is
//!   F a^2 35 = 224u - 224u^3 + 70u^4 + 48u^5 - 21u^6                     (u <= 1)
//!            = 12/u^2 - 224 + 896u - 840u^2 + 224u^3 + 70u^4 - 48u^5 + 7u^6 (1 < u <= 2)
//!   F = 1/r^2                                                           (r > a)
//! and the potential is its integral, with phi(0) = -(104/35)/a.

/// Force magnitude over r, F(r)/r, for G m_i m_j = 1: the acceleration of i is
/// -G m_j dx * force_over_r(r, a) with dx = x_i - x_j.
/// Every piece is computed and one selected, so that a loop of these (the pair sums')
/// vectorises; the bits are those of the piecewise form.
#[inline]
pub fn force_over_r(r: f64, a: f64) -> f64 {
    let u = 2.0 * r / a;
    let a2 = a * a;
    // F/r with F = u (224 - 224u^2 + 70u^3 + 48u^4 - 21u^5)/(35 a^2), r = a u/2
    let poly_in = 224.0 + u * u * (-224.0 + u * (70.0 + u * (48.0 - 21.0 * u)));
    let inner = 2.0 * poly_in / (35.0 * a2 * a);
    let u2 = u * u;
    let poly_out = 12.0 / u2 - 224.0
        + u * (896.0 + u * (-840.0 + u * (224.0 + u * (70.0 + u * (-48.0 + 7.0 * u)))));
    let outer = poly_out / (35.0 * a2) / r;
    let newtonian = 1.0 / (r * r * r);
    let softened = if u <= 1.0 { inner } else { outer };
    if r >= a {
        newtonian
    } else {
        softened
    }
}

/// Pair potential for G m_i m_j = 1 (negative); in select form, as `force_over_r`.
#[inline]
pub fn potential(r: f64, a: f64) -> f64 {
    let u = 2.0 * r / a;
    // antiderivatives in u of the force polynomials above (dphi/du = P(u) / (70 a))
    let q_out = |u: f64| {
        -12.0 / u
            + u * (-224.0 + u * (448.0 + u * (-280.0 + u * (56.0 + u * (14.0 + u * (-8.0 + u))))))
    };
    let q_in = |u: f64| u * u * (112.0 + u * u * (-56.0 + u * (14.0 + u * (8.0 - 3.0 * u))));
    let phi_1 = -1.0 / a - (q_out(2.0) - q_out(1.0)) / (70.0 * a);
    let outer = -1.0 / a - (q_out(2.0) - q_out(u)) / (70.0 * a);
    let inner = phi_1 - (q_in(1.0) - q_in(u)) / (70.0 * a);
    let softened = if u > 1.0 { outer } else { inner };
    if r >= a {
        -1.0 / r
    } else {
        softened
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn central_potential_and_continuity() {
        let a = 0.3;
        assert!((potential(0.0, a) + 104.0 / 35.0 / a).abs() < 1e-12);
        for r in [0.5 * a, a] {
            assert!(
                (potential(r * (1.0 - 1e-12), a) - potential(r * (1.0 + 1e-12), a)).abs() < 1e-9
            );
            let f_in = force_over_r(r * (1.0 - 1e-12), a);
            let f_out = force_over_r(r * (1.0 + 1e-12), a);
            assert!((f_in - f_out).abs() / f_out < 1e-9, "r={r}: {f_in} {f_out}");
        }
    }

    #[test]
    fn force_is_minus_potential_gradient() {
        let a = 0.3;
        for k in 1..200 {
            let r = k as f64 * 0.002;
            let e = 1e-6;
            let dphi = (potential(r + e, a) - potential(r - e, a)) / (2.0 * e);
            let f = force_over_r(r, a) * r;
            assert!((dphi - f).abs() < 1e-6 * (1.0 + f), "r={r}: {dphi} vs {f}");
        }
    }

    /// The select forms give the piecewise forms' bits: the pieces written out here as
    /// branches, compared at radii across all three.
    #[test]
    fn select_forms_are_the_piecewise_ones_bit_for_bit() {
        let a = 0.3;
        let force = |r: f64| {
            let u = 2.0 * r / a;
            if r >= a {
                1.0 / (r * r * r)
            } else if u <= 1.0 {
                let poly = 224.0 + u * u * (-224.0 + u * (70.0 + u * (48.0 - 21.0 * u)));
                2.0 * poly / (35.0 * (a * a) * a)
            } else {
                let poly = 12.0 / (u * u) - 224.0
                    + u * (896.0 + u * (-840.0 + u * (224.0 + u * (70.0 + u * (-48.0 + 7.0 * u)))));
                poly / (35.0 * (a * a)) / r
            }
        };
        let q_out = |u: f64| {
            -12.0 / u
                + u * (-224.0
                    + u * (448.0 + u * (-280.0 + u * (56.0 + u * (14.0 + u * (-8.0 + u))))))
        };
        let q_in = |u: f64| u * u * (112.0 + u * u * (-56.0 + u * (14.0 + u * (8.0 - 3.0 * u))));
        let potential_of = |r: f64| {
            let u = 2.0 * r / a;
            if r >= a {
                -1.0 / r
            } else if u > 1.0 {
                -1.0 / a - (q_out(2.0) - q_out(u)) / (70.0 * a)
            } else {
                let phi_1 = -1.0 / a - (q_out(2.0) - q_out(1.0)) / (70.0 * a);
                phi_1 - (q_in(1.0) - q_in(u)) / (70.0 * a)
            }
        };
        for k in 1..4000 {
            let r = k as f64 * 1.37e-4;
            assert_eq!(
                force_over_r(r, a).to_bits(),
                force(r).to_bits(),
                "F at r={r}"
            );
            assert_eq!(
                potential(r, a).to_bits(),
                potential_of(r).to_bits(),
                "phi at r={r}"
            );
        }
        assert_eq!(potential(0.0, a), potential_of(0.0));
    }
}
