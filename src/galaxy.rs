//! Disk-galaxy models (Mo, Mao & White 1998; Springel, Di Matteo & Hernquist 2005): the
//! halo and disk scales of a model from V200, c, λ, m_d, m_b (thesis Table 3.1), and the
//! axisymmetric potential the generator (src/ic/disk), the Toomre analysis and the run's
//! static halo use.
//!
//! M200 = V200³/(10 G H0), R200 = V200/(10 H0), with H0 = 0.1 km/s/kpc (lengths in h⁻¹
//! kpc, as Table 3.1's generator had them). Halo: a Hernquist profile of mass
//! (1 - m_d - m_b) M200 matched to the NFW one, a = r_s sqrt(2 [ln(1+c) - c/(1+c)]); disk:
//! exponential, of mass m_d M200; bulge: Hernquist of mass m_b M200 and scale 0.2 h. The
//! scale length h is iterated until the disk's angular momentum
//! J_d = M_d h ∫ v_c(h x) x² e^(-x) dx equals j_d J, J = λ sqrt(2 G M200³ R200 / f_c),
//! with j_d = m_d, starting from h = (√2/2)(λ/f_c) R200.

use crate::config::{DiskParams, HaloKind};
use crate::gravity::external::Hernquist;
use crate::units::{Units, G_ASTRO};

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

impl DiskModel {
    /// The halo's share of M200: what disk and bulge leave.
    pub fn halo_fraction(&self) -> f64 {
        1.0 - self.disk_fraction - self.bulge_fraction
    }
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

/// The orbital period 2π / Ω [Myr] of an angular frequency Ω [km/s/kpc].
pub fn orbital_period(omega_kms_kpc: f64) -> f64 {
    2.0 * std::f64::consts::PI * crate::units::KPC_PER_KMS_IN_MYR / omega_kms_kpc
}

/// v_c² at R [(km/s)²] of halo, exponential disk (Freeman 1970) and bulge.
pub fn v_circ2(m: &DiskModel, s: &DiskScales, r: f64) -> f64 {
    let m200 = s.m200;
    let h = s.scale_length;
    let m_halo = m.halo_fraction() * m200;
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

/// A row of thesis Table 3.1: the model, and the h [kpc] and Q it tabulates.
#[derive(Clone, Copy, Debug)]
pub struct TableRow {
    pub number: u32,
    pub model: DiskModel,
    pub h_kpc: f64,
    pub q: f64,
}

const fn row(number: u32, spin: f64, md: f64, mb: f64, c: f64, h_kpc: f64, q: f64) -> TableRow {
    TableRow {
        number,
        model: DiskModel {
            spin,
            disk_fraction: md,
            bulge_fraction: mb,
            v200: 180.0,
            concentration: c,
        },
        h_kpc,
        q,
    }
}

/// Thesis Table 3.1 (Foyle 2007; Fields 2017): all nine models have V200 = 180 km/s.
pub const TABLE_3_1: [TableRow; 9] = [
    row(63, 0.02, 0.050, 0.000, 5.0, 1.90, 0.751),
    row(64, 0.02, 0.050, 0.010, 5.0, 1.63, 0.787),
    row(75, 0.02, 0.050, 0.000, 15.0, 1.20, 0.805),
    row(118, 0.03, 0.050, 0.010, 5.0, 3.03, 0.893),
    row(136, 0.03, 0.100, 0.020, 5.0, 1.92, 0.762),
    row(147, 0.03, 0.100, 0.000, 15.0, 1.47, 0.767),
    row(165, 0.08, 0.025, 0.000, 15.0, 6.11, 2.91),
    row(183, 0.08, 0.050, 0.000, 15.0, 5.82, 1.78),
    row(202, 0.08, 0.100, 0.020, 15.0, 5.00, 1.20),
];

/// The Table 3.1 row of a model number.
pub fn table_row(number: u32) -> Option<&'static TableRow> {
    TABLE_3_1.iter().find(|r| r.number == number)
}

/// A model with its scales and component masses: the axisymmetric potential its particles
/// are drawn in (astro units). The disk (stars and gas) is exponential with surface density
/// Σ_d(R) = M_d/(2π h²) e^(-R/h), cut at `disk_cutoff` h, and sech²(z/z0) vertically; its
/// midplane force is summed over rings of that thick disk (`DiskCurve`: the thin-disk
/// formula of Freeman 1970 overestimates it by up to 15% in v_c² inside 2 h at z0 = 0.2 h),
/// its vertical force is that of a self-gravitating sech² sheet.
#[derive(Clone, Debug)]
pub struct Galaxy {
    pub model: DiskModel,
    pub scales: DiskScales,
    pub m_halo: f64,
    pub m_disk: f64,
    pub m_bulge: f64,
    pub bulge_scale: f64,
    /// Vertical scale z0 of the stellar sech² profile [kpc].
    pub z0: f64,
    /// The disk's radial extent over h.
    pub disk_cutoff: f64,
    disk_curve: DiskCurve,
}

impl Galaxy {
    pub fn new(model: DiskModel, z0_over_h: f64, disk_cutoff: f64) -> Self {
        let scales = scales(&model);
        let m200 = scales.m200;
        let h = scales.scale_length;
        let m_disk = model.disk_fraction * m200;
        Galaxy {
            model,
            scales,
            m_halo: model.halo_fraction() * m200,
            m_disk,
            m_bulge: model.bulge_fraction * m200,
            bulge_scale: BULGE_SCALE * h,
            z0: z0_over_h * h,
            disk_cutoff,
            disk_curve: DiskCurve::new(m_disk, h, z0_over_h * h, disk_cutoff),
        }
    }

    pub fn scale_length(&self) -> f64 {
        self.scales.scale_length
    }

    /// Midplane circular velocity squared [(km/s)²]: spheroids plus the thick disk.
    pub fn v_circ2(&self, r: f64) -> f64 {
        let a = self.scales.halo_scale;
        let b = self.bulge_scale;
        G_ASTRO * r * (self.m_halo / (r + a).powi(2) + self.m_bulge / (r + b).powi(2))
            + self.disk_curve.v2(r)
    }

    /// Epicyclic frequency squared, κ² = R dΩ²/dR + 4Ω² = (dv_c²/dR)/R + 2 v_c²/R²
    /// [(km/s/kpc)²].
    pub fn kappa2(&self, r: f64) -> f64 {
        let d = 1e-4 * r;
        let dv2 = (self.v_circ2(r + d) - self.v_circ2(r - d)) / (2.0 * d);
        dv2 / r + 2.0 * self.v_circ2(r) / (r * r)
    }

    /// Angular frequency squared v_c²/R².
    pub fn omega2(&self, r: f64) -> f64 {
        self.v_circ2(r) / (r * r)
    }

    /// The circular orbital period 2π R / v_c at R [Myr].
    pub fn orbital_period(&self, r: f64) -> f64 {
        orbital_period(self.omega2(r).sqrt())
    }

    /// Surface density of the whole disk (stars and gas) [M_sun/kpc²].
    pub fn disk_surface_density(&self, r: f64) -> f64 {
        let h = self.scale_length();
        self.m_disk / (2.0 * std::f64::consts::PI * h * h) * (-r / h).exp()
    }

    /// Potential of the spheroids (Hernquist halo and bulge) [(km/s)²].
    pub fn spheroid_potential(&self, r: f64) -> f64 {
        -G_ASTRO
            * (self.m_halo / (r + self.scales.halo_scale) + self.m_bulge / (r + self.bulge_scale))
    }

    /// Mass within radius r of halo, bulge and (as if spherical) disk, for the Jeans
    /// equations of the spheroids.
    pub fn enclosed_mass(&self, r: f64) -> f64 {
        let a = self.scales.halo_scale;
        let x = r / self.scale_length();
        self.m_halo * (r / (r + a)).powi(2)
            + self.m_bulge * (r / (r + self.bulge_scale)).powi(2)
            + self.m_disk * (1.0 - (1.0 + x) * (-x).exp())
    }

    /// Spherically averaged potential of everything [(km/s)²], for escape speeds.
    pub fn spherical_potential(&self, r: f64) -> f64 {
        let x = r / self.scale_length();
        let disk = if x > 1e-8 {
            -G_ASTRO * self.m_disk * (1.0 - (-x).exp()) / r
        } else {
            -G_ASTRO * self.m_disk / self.scale_length()
        };
        self.spheroid_potential(r) + disk
    }

    /// ∂Φ/∂z of the spheroids at (R, z): G M(<r) z / r³.
    pub fn spheroid_vertical_force(&self, big_r: f64, z: f64) -> f64 {
        let r = (big_r * big_r + z * z).sqrt();
        if r == 0.0 {
            return 0.0;
        }
        let m = self.m_halo * (r / (r + self.scales.halo_scale)).powi(2)
            + self.m_bulge * (r / (r + self.bulge_scale)).powi(2);
        G_ASTRO * m * z / r.powi(3)
    }

    /// The stellar disk's vertical dispersion from the vertical Jeans equation,
    /// σ_z²(R, z) = ∫_z^∞ ρ ∂Φ/∂z' dz' / ρ(z) with ρ ∝ sech²(z/z0): the sheet's own
    /// gravity gives π G Σ_d z0 exactly, the spheroids' is integrated numerically.
    pub fn sigma_z2(&self, big_r: f64, z: f64) -> f64 {
        let sheet = std::f64::consts::PI * G_ASTRO * self.disk_surface_density(big_r) * self.z0;
        // ∫ in u = z'/z0 from |z|/z0 to |z|/z0 + 20 by Simpson's rule, scaled by cosh² of the start
        let u0 = (z / self.z0).abs();
        let n = 200;
        let du = 20.0 / n as f64;
        let f = |k: usize| {
            let u = u0 + k as f64 * du;
            // sech²(u)/sech²(u0) without overflow
            let ratio = ((1.0 + (-2.0 * u0).exp()) / (1.0 + (-2.0 * u).exp())).powi(2)
                * (-2.0 * (u - u0)).exp();
            ratio * self.spheroid_vertical_force(big_r, u * self.z0)
        };
        let mut sum = f(0) + f(n);
        for k in 1..n {
            sum += f(k) * if k % 2 == 1 { 4.0 } else { 2.0 };
        }
        sheet + sum * du / 3.0 * self.z0
    }

    /// Φ(R, z) - Φ(R, 0): the sech² sheet 2πGΣ_d z0 ln cosh(z/z0) plus the spheroids.
    pub fn vertical_potential(&self, r: f64, z: f64) -> f64 {
        let sheet = 2.0 * std::f64::consts::PI * G_ASTRO * self.disk_surface_density(r) * self.z0;
        let zz = (z / self.z0).abs();
        // ln cosh x without overflow
        let ln_cosh = zz + (-2.0 * zz).exp().ln_1p() - std::f64::consts::LN_2;
        sheet * ln_cosh + self.spheroid_potential((r * r + z * z).sqrt())
            - self.spheroid_potential(r)
    }
}

/// Complete elliptic integral of the first kind K(m), m = k², by the arithmetic-geometric
/// mean: K = π / (2 AGM(1, sqrt(1 - m))).
fn elliptic_k(m: f64) -> f64 {
    let (mut a, mut b) = (1.0f64, (1.0 - m).max(0.0).sqrt());
    for _ in 0..40 {
        if (a - b).abs() <= 1e-15 * a {
            break;
        }
        (a, b) = (0.5 * (a + b), (a * b).sqrt());
    }
    std::f64::consts::PI / (2.0 * a)
}

/// The midplane v_c² of the thick exponential disk, tabulated: the disk is split into
/// rings of radius R' (annuli of h/100, each with its exact mass) at heights ±z' (24
/// equal-mass levels of sech²), and each ring's potential at (R, 0),
/// Φ = -(2 G M/π) K(m)/sqrt((R + R')² + z'² + ε²), m = 4 R R'/((R + R')² + z'² + ε²),
/// is differentiated in R. ε = z0/10 only regularises the ring nearest R. Interpolated in
/// R by cubic Hermite segments (Catmull-Rom slopes), so κ² from its derivative is smooth.
#[derive(Clone, Debug)]
struct DiskCurve {
    r: Vec<f64>,
    v2: Vec<f64>,
}

impl DiskCurve {
    fn new(m_disk: f64, h: f64, z0: f64, cutoff: f64) -> Self {
        Self::with_rings(m_disk, h, z0, cutoff, 100)
    }

    /// With `per_h` annuli per scale length.
    fn with_rings(m_disk: f64, h: f64, z0: f64, cutoff: f64, per_h: usize) -> Self {
        use rayon::prelude::*;
        let n_r = (per_h as f64 * cutoff).ceil() as usize;
        let n_z = 24;
        let eps2 = (0.1 * z0).powi(2);
        let cdf = |x: f64| 1.0 - (1.0 + x) * (-x).exp();
        let total = cdf(cutoff);
        let dx = cutoff / n_r as f64;
        let rings: Vec<(f64, f64, f64)> = (0..n_r)
            .flat_map(|i| {
                let (x0, x1) = (i as f64 * dx, (i + 1) as f64 * dx);
                let mass = m_disk * (cdf(x1) - cdf(x0)) / total / n_z as f64;
                let radius = 0.5 * (x0 + x1) * h;
                (0..n_z).map(move |j| {
                    let u = (j as f64 + 0.5) / n_z as f64;
                    (radius, (z0 * u.atanh()).powi(2) + eps2, mass)
                })
            })
            .collect();
        let potential = |r: f64| -> f64 {
            rings
                .iter()
                .map(|&(a, z2, m)| {
                    let d2 = (r + a).powi(2) + z2;
                    -2.0 * G_ASTRO * m / std::f64::consts::PI * elliptic_k(4.0 * r * a / d2)
                        / d2.sqrt()
                })
                .sum()
        };
        // radii: 0, then logarithmic from 0.005 h to 1.5 × the cut
        let n = 300;
        let mut r = vec![0.0];
        let (l0, l1) = ((0.005 * h).ln(), (1.5 * cutoff * h).ln());
        r.extend((0..n).map(|k| (l0 + (l1 - l0) * k as f64 / (n - 1) as f64).exp()));
        let v2 = r
            .par_iter()
            .map(|&x| {
                if x == 0.0 {
                    return 0.0;
                }
                let d = 1e-4 * x;
                x * (potential(x + d) - potential(x - d)) / (2.0 * d)
            })
            .collect();
        DiskCurve { r, v2 }
    }

    /// v_c² at R; beyond the table, the point-mass fall-off.
    fn v2(&self, x: f64) -> f64 {
        let n = self.r.len();
        if x >= self.r[n - 1] {
            return self.v2[n - 1] * self.r[n - 1] / x;
        }
        let k = self.r.partition_point(|&r| r <= x).clamp(1, n - 1) - 1;
        let (x0, x1) = (self.r[k], self.r[k + 1]);
        let (y0, y1) = (self.v2[k], self.v2[k + 1]);
        let slope = |i: usize| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            (self.v2[b] - self.v2[a]) / (self.r[b] - self.r[a])
        };
        let w = x1 - x0;
        let t = (x - x0) / w;
        let (t2, t3) = (t * t, t * t * t);
        (2.0 * t3 - 3.0 * t2 + 1.0) * y0
            + (t3 - 2.0 * t2 + t) * w * slope(k)
            + (-2.0 * t3 + 3.0 * t2) * y1
            + (t3 - t2) * w * slope(k + 1)
    }
}

/// The rigid halo of `halo = "static"` in internal units (the whole Hernquist halo,
/// uncut), or None for a live one.
pub fn static_halo(d: &DiskParams, units: &Units) -> Option<Hernquist> {
    (d.halo == HaloKind::Static).then(|| {
        // the scales alone: the rotation curve a Galaxy tabulates is not needed here
        let m = d.model();
        let s = scales(&m);
        Hernquist {
            gm: units.g * m.halo_fraction() * s.m200 / units.mass_msun,
            scale: s.halo_scale / units.length_kpc,
        }
    })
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

    #[test]
    fn elliptic_k_matches_tabulated_values() {
        // A&S Table 17.1: K(0) = π/2, K(0.5) = 1.854074677, K(0.9) = 2.578092113
        for (m, k) in [
            (0.0, std::f64::consts::FRAC_PI_2),
            (0.5, 1.854_074_677),
            (0.9, 2.578_092_113),
        ] {
            assert!((elliptic_k(m) - k).abs() < 1e-8, "{m}");
        }
    }

    /// A thin disk's rings reproduce Freeman's Bessel formula; thickness lowers v_c².
    #[test]
    fn ring_sum_rotation_curve_tends_to_freeman_when_thin() {
        let row = table_row(63).unwrap();
        let s = scales(&row.model);
        let h = s.scale_length;
        let m_disk = row.model.disk_fraction * s.m200;
        let t0 = std::time::Instant::now();
        let thick = DiskCurve::new(m_disk, h, 0.2 * h, 30.0);
        eprintln!("curve in {:.2} s", t0.elapsed().as_secs_f64());
        let finer = DiskCurve::with_rings(m_disk, h, 0.2 * h, 30.0, 400);
        let thin = DiskCurve::with_rings(m_disk, h, 0.01 * h, 30.0, 1000);
        let only_disk = DiskModel {
            disk_fraction: row.model.disk_fraction,
            ..row.model
        };
        for x in [0.5, 1.0, 2.2, 4.0] {
            let r = x * h;
            // Freeman's disk alone: the halo and bulge terms taken away
            let halo =
                G_ASTRO * (1.0 - only_disk.disk_fraction) * s.m200 * r / (r + s.halo_scale).powi(2);
            let freeman = v_circ2(&only_disk, &s, r) - halo;
            let (a, b) = (thin.v2(r) / freeman, thick.v2(r) / freeman);
            let c = finer.v2(r) / thick.v2(r);
            eprintln!("R = {x} h: thin/Freeman {a:.4}, thick (z0 = 0.2 h)/Freeman {b:.4}, 4x finer rings/thick {c:.5}");
            assert!((a - 1.0).abs() < 0.02, "{x}: {a}");
            assert!((c - 1.0).abs() < 1e-3, "{x}: {c}");
            assert!(b < 1.0 && b > 0.7, "{x}: {b}");
        }
    }

    /// The nine models of thesis Table 3.1: the derived h against its `h [kpc]` column.
    #[test]
    fn scale_lengths_of_table_3_1() {
        for r in TABLE_3_1 {
            let (model, h_table) = (r.number, r.h_kpc);
            let s = scales(&r.model);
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
