//! Disk-galaxy models (Mo, Mao & White 1998; Springel, Di Matteo & Hernquist 2005): the
//! halo and disk scales of a model from V200, c, λ, m_d, m_b (thesis Table 3.1). This file
//! holds the scale-length solution only; the particle generator is still to be written.
//!
//! M200 = V200³/(10 G H0), R200 = V200/(10 H0), with H0 = 0.1 km/s/kpc (lengths in h⁻¹
//! kpc, as Table 3.1's generator had them). Halo: a Hernquist profile of mass
//! (1 - m_d - m_b) M200 matched to the NFW one, a = r_s sqrt(2 [ln(1+c) - c/(1+c)]); disk:
//! exponential, of mass m_d M200; bulge: Hernquist of mass m_b M200 and scale 0.2 h. The
//! scale length h is iterated until the disk's angular momentum
//! J_d = M_d h ∫ v_c(h x) x² e^(-x) dx equals j_d J, J = λ sqrt(2 G M200³ R200 / f_c),
//! with j_d = m_d, starting from h = (√2/2)(λ/f_c) R200.

use crate::units::G_ASTRO;

/// Hubble constant in km/s/kpc.
pub const H0_KMS_PER_KPC: f64 = 0.1;
/// Bulge scale over disk scale length.
pub const BULGE_SCALE: f64 = 0.2;

/// One model's parameters (a row of thesis Table 3.1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiskModel {
    pub spin: f64,
    pub disk_fraction: f64,
    pub bulge_fraction: f64,
    /// V200 [km/s].
    pub v200: f64,
    pub concentration: f64,
}

/// The derived scales, astro units (kpc, M_sun, km/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiskScales {
    pub m200: f64,
    pub r200: f64,
    /// Hernquist halo scale a.
    pub halo_scale: f64,
    /// Disk scale length h.
    pub scale_length: f64,
}

/// NFW f_c (MMW98 eq. 23).
pub fn f_c(c: f64) -> f64 {
    let l = (1.0 + c).ln();
    c * (0.5 - 0.5 / (1.0 + c).powi(2) - l / (1.0 + c)) / (l - c / (1.0 + c)).powi(2)
}

// Modified Bessel functions I0, I1, K0, K1 (Abramowitz & Stegun 9.8.1-9.8.8; relative
// error below 1e-7).
fn bessel_i0(x: f64) -> f64 {
    let ax = x.abs();
    if ax < 3.75 {
        let y = (x / 3.75).powi(2);
        1.0 + y
            * (3.5156229
                + y * (3.0899424
                    + y * (1.2067492 + y * (0.2659732 + y * (0.360768e-1 + y * 0.45813e-2)))))
    } else {
        let y = 3.75 / ax;
        (ax.exp() / ax.sqrt())
            * (0.39894228
                + y * (0.1328592e-1
                    + y * (0.225319e-2
                        + y * (-0.157565e-2
                            + y * (0.916281e-2
                                + y * (-0.2057706e-1
                                    + y * (0.2635537e-1
                                        + y * (-0.1647633e-1 + y * 0.392377e-2))))))))
    }
}

fn bessel_i1(x: f64) -> f64 {
    let ax = x.abs();
    if ax < 3.75 {
        let y = (x / 3.75).powi(2);
        ax * (0.5
            + y * (0.87890594
                + y * (0.51498869
                    + y * (0.15084934 + y * (0.2658733e-1 + y * (0.301532e-2 + y * 0.32411e-3))))))
    } else {
        let y = 3.75 / ax;
        let mut v = 0.2282967e-1 + y * (-0.2895312e-1 + y * (0.1787654e-1 - y * 0.420059e-2));
        v = 0.39894228
            + y * (-0.3988024e-1
                + y * (-0.362018e-2 + y * (0.163801e-2 + y * (-0.1031555e-1 + y * v))));
        v * ax.exp() / ax.sqrt()
    }
}

fn bessel_k0(x: f64) -> f64 {
    if x <= 2.0 {
        let y = x * x / 4.0;
        -(x / 2.0).ln() * bessel_i0(x)
            + (-0.57721566
                + y * (0.42278420
                    + y * (0.23069756
                        + y * (0.3488590e-1 + y * (0.262698e-2 + y * (0.10750e-3 + y * 0.74e-5))))))
    } else {
        let y = 2.0 / x;
        ((-x).exp() / x.sqrt())
            * (1.25331414
                + y * (-0.7832358e-1
                    + y * (0.2189568e-1
                        + y * (-0.1062446e-1
                            + y * (0.587872e-2 + y * (-0.251540e-2 + y * 0.53208e-3))))))
    }
}

fn bessel_k1(x: f64) -> f64 {
    if x <= 2.0 {
        let y = x * x / 4.0;
        (x / 2.0).ln() * bessel_i1(x)
            + (1.0 / x)
                * (1.0
                    + y * (0.15443144
                        + y * (-0.67278579
                            + y * (-0.18156897
                                + y * (-0.1919402e-1 + y * (-0.110404e-2 - y * 0.4686e-4))))))
    } else {
        let y = 2.0 / x;
        ((-x).exp() / x.sqrt())
            * (1.25331414
                + y * (0.23498619
                    + y * (-0.3655620e-1
                        + y * (0.1504268e-1
                            + y * (-0.780353e-2 + y * (0.325614e-2 - y * 0.68245e-3))))))
    }
}

/// v_c² at R [(km/s)²] of halo, exponential disk (Freeman 1970) and bulge.
fn v_circ2(m: &DiskModel, s: &DiskScales, r: f64) -> f64 {
    let m200 = s.m200;
    let h = s.scale_length;
    let m_halo = (1.0 - m.disk_fraction - m.bulge_fraction) * m200;
    let m_disk = m.disk_fraction * m200;
    let m_bulge = m.bulge_fraction * m200;
    let halo = G_ASTRO * m_halo * r / (r + s.halo_scale).powi(2);
    let b = BULGE_SCALE * h;
    let bulge = G_ASTRO * m_bulge * r / (r + b).powi(2);
    let y = r / (2.0 * h);
    let disk = if y > 0.0 {
        let sigma0 = m_disk / (2.0 * std::f64::consts::PI * h * h);
        4.0 * std::f64::consts::PI
            * G_ASTRO
            * sigma0
            * h
            * y
            * y
            * (bessel_i0(y) * bessel_k0(y) - bessel_i1(y) * bessel_k1(y))
    } else {
        0.0
    };
    halo + disk + bulge
}

/// The model's scales, h by the MMW98 iteration (module doc).
pub fn scales(m: &DiskModel) -> DiskScales {
    let r200 = m.v200 / (10.0 * H0_KMS_PER_KPC);
    let m200 = m.v200.powi(3) / (10.0 * G_ASTRO * H0_KMS_PER_KPC);
    let c = m.concentration;
    let rs = r200 / c;
    let halo_scale = rs * (2.0 * ((1.0 + c).ln() - c / (1.0 + c))).sqrt();
    let fc = f_c(c);
    let j_halo = m.spin * (2.0 * G_ASTRO * m200.powi(3) * r200 / fc).sqrt();
    let mut s = DiskScales {
        m200,
        r200,
        halo_scale,
        scale_length: std::f64::consts::FRAC_1_SQRT_2 * m.spin / fc * r200,
    };
    for _ in 0..200 {
        // J_d = M_d h ∫_0^40 v_c(h x) x² e^(-x) dx, Simpson's rule
        let n = 4000;
        let dx = 40.0 / n as f64;
        let f = |x: f64| v_circ2(m, &s, s.scale_length * x).sqrt() * x * x * (-x).exp();
        let mut sum = f(0.0) + f(40.0);
        for k in 1..n {
            sum += f(k as f64 * dx) * if k % 2 == 1 { 4.0 } else { 2.0 };
        }
        let j_disk = m.disk_fraction * m200 * s.scale_length * sum * dx / 3.0;
        let next = s.scale_length * m.disk_fraction * j_halo / j_disk;
        let done = (next - s.scale_length).abs() < 1e-10 * s.scale_length;
        s.scale_length = next;
        if done {
            break;
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bessel_functions_match_tabulated_values() {
        // Abramowitz & Stegun Table 9.8 (x = 1, 2.5, 5)
        for (x, i0, i1, k0, k1) in [
            (
                1.0,
                1.266_065_878,
                0.565_159_104,
                0.421_024_438,
                0.601_907_230,
            ),
            (
                2.5,
                3.289_839_144,
                2.516_716_245,
                0.062_347_553,
                0.073_890_816,
            ),
            (
                5.0,
                27.239_871_82,
                24.335_642_14,
                0.003_691_098,
                0.004_044_613,
            ),
        ] {
            for (got, want) in [
                (bessel_i0(x), i0),
                (bessel_i1(x), i1),
                (bessel_k0(x), k0),
                (bessel_k1(x), k1),
            ] {
                assert!((got / want - 1.0).abs() < 2e-6, "x = {x}: {got} vs {want}");
            }
        }
    }

    /// The nine models of thesis Table 3.1: the derived h against its `h [kpc]` column.
    #[test]
    fn scale_lengths_of_table_3_1() {
        let table = [
            (63, 0.02, 0.050, 0.000, 5.0, 1.90),
            (64, 0.02, 0.050, 0.010, 5.0, 1.63),
            (75, 0.02, 0.050, 0.000, 15.0, 1.20),
            (118, 0.03, 0.050, 0.010, 5.0, 3.03),
            (136, 0.03, 0.100, 0.020, 5.0, 1.92),
            (147, 0.03, 0.100, 0.000, 15.0, 1.47),
            (165, 0.08, 0.025, 0.000, 15.0, 6.11),
            (183, 0.08, 0.050, 0.000, 15.0, 5.82),
            (202, 0.08, 0.100, 0.020, 15.0, 5.00),
        ];
        for (model, spin, md, mb, c, h_table) in table {
            let s = scales(&DiskModel {
                spin,
                disk_fraction: md,
                bulge_fraction: mb,
                v200: 180.0,
                concentration: c,
            });
            let err = s.scale_length / h_table - 1.0;
            eprintln!(
                "model {model}: h = {:.3} kpc (Table 3.1: {h_table}), {:+.2}%",
                s.scale_length,
                100.0 * err
            );
            assert!(err.abs() < 0.01, "model {model}: {}", s.scale_length);
        }
    }
}
