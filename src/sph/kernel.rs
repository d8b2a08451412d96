//! The B2-spline (cubic spline) SPH kernel of HYDRA, thesis eq. (2.2), Monaghan (1992).
//!
//! With q = r/h and support 2h:
//! W(r, h) = 1/(pi h^3) * { 1 - 1.5 q^2 + 0.75 q^3   (q < 1)
//!                        { 0.25 (2 - q)^3           (1 <= q < 2)
//!                        { 0                        (q >= 2)
//! which is the thesis's 1/(4 pi) {4 - 6q^2 + 3q^3; (2 - q)^3} divided by h^3; ∫W dV = 1.

use std::f64::consts::PI;

/// Kernel support in units of h.
pub const SUPPORT: f64 = 2.0;

/// W(r, h), without branches: both pieces are formed and the one that applies is chosen
/// (the same value bit for bit), so that a loop over many r vectorises.
#[inline]
pub fn w(r: f64, h: f64) -> f64 {
    let q = r / h;
    let norm = 1.0 / (PI * h * h * h);
    let inner = norm * (1.0 - 1.5 * q * q + 0.75 * q * q * q);
    let t = 2.0 - q;
    let outer = if q < 2.0 {
        norm * 0.25 * t * t * t
    } else {
        0.0
    };
    if q < 1.0 {
        inner
    } else {
        outer
    }
}

/// dW/dr at (r, h); the gradient is dW/dr * r_vec / r.
#[inline]
pub fn dw_dr(r: f64, h: f64) -> f64 {
    let q = r / h;
    let norm = 1.0 / (PI * h * h * h * h);
    if q < 1.0 {
        norm * (-3.0 * q + 2.25 * q * q)
    } else if q < 2.0 {
        let t = 2.0 - q;
        norm * (-0.75 * t * t)
    } else {
        0.0
    }
}

/// (1/r) dW/dr, finite at r = 0, so that ∇W = r_vec * f_grad(r, h).
#[inline]
pub fn grad_over_r(r: f64, h: f64) -> f64 {
    let q = r / h;
    let norm = 1.0 / (PI * h * h * h * h * h);
    if q < 1.0 {
        norm * (-3.0 + 2.25 * q)
    } else if q < 2.0 {
        let t = 2.0 - q;
        norm * (-0.75 * t * t / q)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫ W 4 pi r^2 dr = 1 by Simpson's rule.
    #[test]
    fn normalised() {
        for h in [0.1, 1.0, 3.7] {
            let n = 20_000;
            let b = SUPPORT * h;
            let dr = b / n as f64;
            let f = |r: f64| 4.0 * PI * r * r * w(r, h);
            let mut s = f(0.0) + f(b);
            for k in 1..n {
                s += f(k as f64 * dr) * if k % 2 == 1 { 4.0 } else { 2.0 };
            }
            let integral = s * dr / 3.0;
            assert!((integral - 1.0).abs() < 1e-10, "h={h}: {integral}");
        }
    }

    /// The branch-free W is the piecewise form written out, bit for bit, on both pieces,
    /// at their joins and beyond.
    #[test]
    fn w_is_the_piecewise_form_bit_for_bit() {
        let piecewise = |r: f64, h: f64| {
            let q = r / h;
            let norm = 1.0 / (PI * h * h * h);
            if q < 1.0 {
                norm * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
            } else if q < 2.0 {
                let t = 2.0 - q;
                norm * 0.25 * t * t * t
            } else {
                0.0
            }
        };
        for h in [0.1, 0.97, 3.7] {
            for k in 0..=2500 {
                let r = k as f64 * 1e-3 * h;
                assert_eq!(w(r, h).to_bits(), piecewise(r, h).to_bits(), "r {r} h {h}");
            }
        }
    }

    #[test]
    fn derivative_matches_finite_difference() {
        let h = 0.7;
        for k in 1..280 {
            let r = k as f64 * 0.005;
            let e = 1e-6;
            let fd = (w(r + e, h) - w(r - e, h)) / (2.0 * e);
            assert!((fd - dw_dr(r, h)).abs() < 1e-6, "r={r}");
            assert!((grad_over_r(r, h) * r - dw_dr(r, h)).abs() < 1e-10);
        }
    }

    #[test]
    fn matches_thesis_form() {
        // thesis eq. (2.2): W(x) = 1/(4 pi) (4 - 6x^2 + 3x^3) for h = 1
        let x: f64 = 0.6;
        let thesis = (4.0 - 6.0 * x * x + 3.0 * x.powi(3)) / (4.0 * PI);
        assert!((w(x, 1.0) - thesis).abs() < 1e-14);
        let x: f64 = 1.4;
        assert!((w(x, 1.0) - (2.0 - x).powi(3) / (4.0 * PI)).abs() < 1e-14);
    }
}
