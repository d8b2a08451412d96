//! Ewald summation: the exact oracle for gravity in a periodic cubic box of side L
//! (Ewald 1921; the gravitational form of Hernquist, Bouchet & Suto 1991).
//!
//! Convention, the same as the periodic mesh: the k = 0 mode is removed, i.e. each mass
//! sits in a uniform neutralising background of equal and opposite mass, and the
//! potential of every source has zero mean over the box. For a unit point mass
//!
//!   psi(x) = -sum_n erfc(alpha |x + nL|) / |x + nL|
//!            - (4 pi / V) sum_{k != 0} exp(-k^2 / 4 alpha^2) / k^2 cos(k.x) + pi / (alpha^2 V)
//!
//! and the acceleration is -grad psi. The real-space sum runs over every image within
//! `X_CUT / alpha` and the reciprocal sum over every k with k / (2 alpha) <= `X_CUT`; the
//! latter is evaluated through structure factors, O(N_k (N_sources + N_targets)).
//!
//! With S2 softening of scale a < L/2 the pair law differs from Newton's only for
//! r < a, where at most one image (the minimum one) lies; the oracle adds exactly
//! [S2(r) - Newton(r)] for it, and shifts the potential by -2 pi a^2 / (15 V) per unit
//! source mass (minus the integral of the difference over the box) so the softened kernel
//! too has zero mean: the oracle is the exact zero-mean periodic kernel whose transform
//! is -4 pi S^2(k a / 2) / k^2.
//!
//! A source at exactly the target's position (minimum image separation zero: the target
//! itself) is skipped altogether, with its images and its share of the background, as
//! AP3M does when it removes a particle's interaction with itself.

use super::softening;
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::PI;

/// Cutoff of both sums in units of the Gaussian width: erfc(5.5) ~ 7e-15 and
/// exp(-5.5^2) ~ 7e-14, so each neglected term is below ~1e-12 of its pair's force.
pub const X_CUT: f64 = 5.5;

/// Complementary error function to ~1e-16 relative, by W. J. Cody's rational Chebyshev
/// approximations ("Rational Chebyshev approximations for the error function", Math.
/// Comp. 23, 631, 1969; the coefficients of Netlib SPECFUN `calerf`).
#[allow(clippy::excessive_precision)] // Cody's coefficients as published
pub fn erfc(x: f64) -> f64 {
    const A: [f64; 5] = [
        3.16112374387056560e0,
        1.13864154151050156e2,
        3.77485237685302021e2,
        3.20937758913846947e3,
        1.85777706184603153e-1,
    ];
    const B: [f64; 4] = [
        2.36012909523441209e1,
        2.44024637934444173e2,
        1.28261652607737228e3,
        2.84423683343917062e3,
    ];
    const C: [f64; 9] = [
        5.64188496988670089e-1,
        8.88314979438837594e0,
        6.61191906371416295e1,
        2.98635138197400131e2,
        8.81952221241769090e2,
        1.71204761263407058e3,
        2.05107837782607147e3,
        1.23033935479799725e3,
        2.15311535474403846e-8,
    ];
    const D: [f64; 8] = [
        1.57449261107098347e1,
        1.17693950891312499e2,
        5.37181101862009858e2,
        1.62138957456669019e3,
        3.29079923573345963e3,
        4.36261909014324716e3,
        3.43936767414372164e3,
        1.23033935480374942e3,
    ];
    const P: [f64; 6] = [
        3.05326634961232344e-1,
        3.60344899949804439e-1,
        1.25781726111229246e-1,
        1.60837851487422766e-2,
        6.58749161529837803e-4,
        1.63153871373020978e-2,
    ];
    const Q: [f64; 5] = [
        2.56852019228982242e0,
        1.87295284992346047e0,
        5.27905102951428412e-1,
        6.05183413124413191e-2,
        2.33520497626869185e-3,
    ];
    const SQRPI: f64 = 5.6418958354775628695e-1; // 1/sqrt(pi)
    const XBIG: f64 = 26.543;
    let y = x.abs();
    // exp(-y^2) with y^2 split so the rounding of y^2 does not enter the exponent
    let gauss = |y: f64| {
        let ysq = (16.0 * y).trunc() / 16.0;
        let del = (y - ysq) * (y + ysq);
        (-ysq * ysq).exp() * (-del).exp()
    };
    let r = if y <= 0.46875 {
        let z = if y > 1.11e-16 { y * y } else { 0.0 };
        let mut num = A[4] * z;
        let mut den = z;
        for i in 0..3 {
            num = (num + A[i]) * z;
            den = (den + B[i]) * z;
        }
        // erf(x), exact sign
        return 1.0 - x * (num + A[3]) / (den + B[3]);
    } else if y <= 4.0 {
        let mut num = C[8] * y;
        let mut den = y;
        for i in 0..7 {
            num = (num + C[i]) * y;
            den = (den + D[i]) * y;
        }
        gauss(y) * (num + C[7]) / (den + D[7])
    } else if y < XBIG {
        let z = 1.0 / (y * y);
        let mut num = P[5] * z;
        let mut den = z;
        for i in 0..4 {
            num = (num + P[i]) * z;
            den = (den + Q[i]) * z;
        }
        let t = z * (num + P[4]) / (den + Q[4]);
        gauss(y) * (SQRPI - t) / y
    } else {
        0.0
    };
    if x < 0.0 {
        2.0 - r
    } else {
        r
    }
}

/// The Ewald sums for one box and splitting parameter.
pub struct Ewald {
    pub box_size: f64,
    pub alpha: f64,
    /// Real-space cutoff X_CUT / alpha.
    pub r_cut: f64,
    /// Largest |h| per axis of k = 2 pi h / L.
    pub h_max: i32,
    /// Half of k-space (one of each +-k pair): integer vector h and weight
    /// 2 (4 pi / V) exp(-k^2 / 4 alpha^2) / k^2 (the factor 2 for the partner -k).
    kvecs: Vec<([i32; 3], f64)>,
}

/// Per-axis phases exp(i 2 pi h x / L), h = -h_max..=h_max, for one position.
struct Phases {
    h_max: i32,
    /// (cos, sin), axis-major.
    cs: Vec<(f64, f64)>,
}

impl Phases {
    fn new(x: DVec3, box_size: f64, h_max: i32) -> Phases {
        let w = (2 * h_max + 1) as usize;
        let mut cs = Vec::with_capacity(3 * w);
        for d in 0..3 {
            // reduce to [0, L) first so large h keep their accuracy
            let xd = x[d].rem_euclid(box_size) / box_size;
            for h in -h_max..=h_max {
                let (s, c) = (2.0 * PI * (h as f64 * xd).fract()).sin_cos();
                cs.push((c, s));
            }
        }
        Phases { h_max, cs }
    }
    /// (cos, sin) of k.x for k = 2 pi h / L.
    #[inline]
    fn get(&self, h: [i32; 3]) -> (f64, f64) {
        let w = (2 * self.h_max + 1) as usize;
        let p = |d: usize| self.cs[d * w + (h[d] + self.h_max) as usize];
        let (c0, s0) = p(0);
        let (c1, s1) = p(1);
        let (c2, s2) = p(2);
        let (c01, s01) = (c0 * c1 - s0 * s1, s0 * c1 + c0 * s1);
        (c01 * c2 - s01 * s2, s01 * c2 + c01 * s2)
    }
}

impl Ewald {
    /// The default splitting, alpha = 2 X_CUT / (0.98 L): the real-space cutoff is just
    /// under L/2, so only the minimum image of each source enters the real-space sum.
    pub fn new(box_size: f64) -> Ewald {
        Ewald::with_alpha(box_size, 2.0 * X_CUT / (0.98 * box_size))
    }

    pub fn with_alpha(box_size: f64, alpha: f64) -> Ewald {
        assert!(box_size > 0.0 && alpha > 0.0);
        let l = box_size;
        let v = l * l * l;
        let k_max = 2.0 * alpha * X_CUT;
        let dk = 2.0 * PI / l;
        let h_max = (k_max / dk).floor() as i32;
        let mut kvecs = Vec::new();
        for hx in 0..=h_max {
            for hy in -h_max..=h_max {
                for hz in -h_max..=h_max {
                    let half = hx > 0 || (hx == 0 && (hy > 0 || (hy == 0 && hz > 0)));
                    if !half {
                        continue;
                    }
                    let k2 = ((hx * hx + hy * hy + hz * hz) as f64) * dk * dk;
                    if k2 > k_max * k_max {
                        continue;
                    }
                    let w = 2.0 * 4.0 * PI / v * (-k2 / (4.0 * alpha * alpha)).exp() / k2;
                    kvecs.push(([hx, hy, hz], w));
                }
            }
        }
        Ewald {
            box_size,
            alpha,
            r_cut: X_CUT / alpha,
            h_max,
            kvecs,
        }
    }

    /// Number of k vectors in the reciprocal sum (half of k-space).
    pub fn k_vectors(&self) -> usize {
        self.kvecs.len()
    }

    /// lim_{r -> 0} [psi(r) + 1/r] for a unit mass: the potential a point feels from its
    /// own images and background. For a cube it is +2.8372974794806.../L (the
    /// electrostatic Madelung-type constant -2.83729..., with gravity's sign).
    pub fn self_potential(&self) -> f64 {
        let l = self.box_size;
        let a = self.alpha;
        let mut phi = 2.0 * a / PI.sqrt() + PI / (a * a * l * l * l);
        let n = (self.r_cut / l).ceil() as i64;
        for i in -n..=n {
            for j in -n..=n {
                for k in -n..=n {
                    if i == 0 && j == 0 && k == 0 {
                        continue;
                    }
                    let r = DVec3::new(i as f64, j as f64, k as f64).length() * l;
                    if r < self.r_cut {
                        phi -= erfc(a * r) / r;
                    }
                }
            }
        }
        phi - self.kvecs.iter().map(|k| k.1).sum::<f64>()
    }

    /// Accelerations and potentials (with G) at `targets` from point masses of S2
    /// softening `softening` (0 for Newtonian; it must be below L/2) at `src_pos` in the
    /// periodic box [0, L)^3. Parallel over targets; each target's sums run in a fixed
    /// order, so the result does not depend on the thread count.
    pub fn field(
        &self,
        g: f64,
        softening: f64,
        src_pos: &[DVec3],
        src_mass: &[f64],
        targets: &[DVec3],
    ) -> (Vec<DVec3>, Vec<f64>) {
        assert_eq!(src_pos.len(), src_mass.len());
        assert!(
            softening >= 0.0 && softening <= 0.5 * self.box_size,
            "softening must be below L/2"
        );
        let v = self.box_size * self.box_size * self.box_size;
        let alpha = self.alpha;
        let structure = self.structure_factors(src_pos, src_mass);
        let recip_self: f64 = self.kvecs.iter().map(|k| k.1).sum();
        let m_total: f64 = src_mass.iter().sum();
        // per unit mass: the Ewald background constant, and the shift that makes the
        // softened kernel zero-mean
        let per_mass_const =
            PI / (alpha * alpha * v) - 2.0 * PI * softening * softening / (15.0 * v);
        let res: Vec<(DVec3, f64)> = targets
            .par_iter()
            .map(|&x| {
                let (mut acc, mut phi, m_coincident) =
                    self.real_space(x, softening, src_pos, src_mass);
                let (ak, pk) = self.reciprocal_space(x, &structure);
                acc += ak;
                // the coincident source is removed from the reciprocal sum too
                phi += pk + m_coincident * recip_self + (m_total - m_coincident) * per_mass_const;
                (acc * g, phi * g)
            })
            .collect();
        res.into_iter().unzip()
    }

    /// The structure factors A_k = sum m cos(k.x_j), B_k = sum m sin(k.x_j) of every k
    /// vector, in chunks of k (each k summed over the sources in order).
    fn structure_factors(&self, src_pos: &[DVec3], src_mass: &[f64]) -> Vec<(f64, f64)> {
        let src_phases: Vec<Phases> = src_pos
            .par_iter()
            .map(|&x| Phases::new(x, self.box_size, self.h_max))
            .collect();
        const CHUNK: usize = 128;
        self.kvecs
            .par_chunks(CHUNK)
            .flat_map_iter(|chunk| {
                let mut ab = vec![(0.0, 0.0); chunk.len()];
                for (ph, &m) in src_phases.iter().zip(src_mass) {
                    for (q, &(h, _)) in chunk.iter().enumerate() {
                        let (c, s) = ph.get(h);
                        ab[q].0 += m * c;
                        ab[q].1 += m * s;
                    }
                }
                ab
            })
            .collect()
    }

    /// The real-space sum at x over every source image within the cutoff, with the
    /// softening's exact short-range difference on the minimum image: (acceleration,
    /// potential, the mass of the sources coincident with x, which are skipped).
    fn real_space(
        &self,
        x: DVec3,
        softening: f64,
        src_pos: &[DVec3],
        src_mass: &[f64],
    ) -> (DVec3, f64, f64) {
        let l = self.box_size;
        let alpha = self.alpha;
        let two_over_sqrt_pi = 2.0 / PI.sqrt();
        let r_cut2 = self.r_cut * self.r_cut;
        let mut acc = DVec3::ZERO;
        let mut phi = 0.0;
        let mut m_coincident = 0.0;
        for (&y, &m) in src_pos.iter().zip(src_mass) {
            let d0 = x - y;
            let d0 = d0 - DVec3::splat(l) * (d0 / l).round();
            if d0 == DVec3::ZERO {
                m_coincident += m;
                continue;
            }
            let range = |c: f64| {
                (
                    ((-self.r_cut - c) / l).ceil() as i64,
                    ((self.r_cut - c) / l).floor() as i64,
                )
            };
            let (ix0, ix1) = range(d0.x);
            let (iy0, iy1) = range(d0.y);
            let (iz0, iz1) = range(d0.z);
            for i in ix0..=ix1 {
                let dx = d0.x + i as f64 * l;
                for j in iy0..=iy1 {
                    let dy = d0.y + j as f64 * l;
                    let rxy2 = dx * dx + dy * dy;
                    if rxy2 >= r_cut2 {
                        continue;
                    }
                    for k in iz0..=iz1 {
                        let dz = d0.z + k as f64 * l;
                        let r2 = rxy2 + dz * dz;
                        if r2 >= r_cut2 {
                            continue;
                        }
                        let r = r2.sqrt();
                        let ar = alpha * r;
                        let e = erfc(ar);
                        let f = (e + two_over_sqrt_pi * ar * (-ar * ar).exp()) / (r2 * r);
                        acc -= DVec3::new(dx, dy, dz) * (m * f);
                        phi -= m * e / r;
                    }
                }
            }
            // softening: the exact short-range difference on the minimum image
            let r = d0.length();
            if r < softening {
                let f = softening::force_over_r(r, softening) - 1.0 / (r * r * r);
                acc -= d0 * (m * f);
                phi += m * (softening::potential(r, softening) + 1.0 / r);
            }
        }
        (acc, phi, m_coincident)
    }

    /// The reciprocal-space sum at x from the sources' structure factors: (acceleration,
    /// potential), the sources coincident with x not yet removed.
    fn reciprocal_space(&self, x: DVec3, structure: &[(f64, f64)]) -> (DVec3, f64) {
        let dk = 2.0 * PI / self.box_size;
        let ph = Phases::new(x, self.box_size, self.h_max);
        let mut ak = DVec3::ZERO;
        let mut pk = 0.0;
        for (&(h, w), &(a, b)) in self.kvecs.iter().zip(structure) {
            let (c, s) = ph.get(h);
            let kv = DVec3::new(h[0] as f64, h[1] as f64, h[2] as f64) * dk;
            ak -= kv * (w * (s * a - c * b));
            pk -= w * (c * a + s * b);
        }
        (ak, pk)
    }
}

/// Accelerations and potentials (with G) at `targets` from S2-softened point masses in the
/// periodic box [0, box_size)^3, by Ewald summation with the default splitting.
pub fn accelerations(
    g: f64,
    box_size: f64,
    softening: f64,
    src_pos: &[DVec3],
    src_mass: &[f64],
    targets: &[DVec3],
) -> (Vec<DVec3>, Vec<f64>) {
    Ewald::new(box_size).field(g, softening, src_pos, src_mass, targets)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// erfc by positive series (small x) or Lentz's continued fraction (large x).
    fn erfc_reference(x: f64) -> f64 {
        if x < 1.0 {
            // erf(x) = 2/sqrt(pi) exp(-x^2) sum_n 2^n x^(2n+1) / (2n+1)!!
            let mut term = x;
            let mut sum = x;
            let mut n = 0.0;
            while term > 1e-18 * sum {
                n += 1.0;
                term *= 2.0 * x * x / (2.0 * n + 1.0);
                sum += term;
            }
            1.0 - 2.0 / PI.sqrt() * gauss(x) * sum
        } else {
            // erfc(x) = exp(-x^2)/sqrt(pi) / (x + (1/2)/(x + 1/(x + (3/2)/(x + ...))))
            let tiny = 1e-300;
            let mut f = x;
            let mut c = x;
            let mut d = 0.0;
            for n in 1..20000 {
                let an = n as f64 / 2.0;
                d = x + an * d;
                d = if d.abs() < tiny { tiny } else { d };
                c = x + an / c;
                c = if c.abs() < tiny { tiny } else { c };
                d = 1.0 / d;
                let delta = c * d;
                f *= delta;
                if (delta - 1.0).abs() < 1e-17 {
                    break;
                }
            }
            gauss(x) / PI.sqrt() / f
        }
    }

    /// exp(-x^2) without the rounding of x^2 in the exponent (x = hi + lo, hi^2 exact).
    fn gauss(x: f64) -> f64 {
        let hi = (16.0 * x).trunc() / 16.0;
        let lo = x - hi;
        (-hi * hi).exp() * (-lo * (2.0 * hi + lo)).exp()
    }

    #[test]
    fn erfc_is_accurate() {
        // tabulated values
        for (x, e) in [
            (0.5, 0.479_500_122_186_953_5),
            (1.0, 0.157_299_207_050_285_13),
            (2.0, 4.677_734_981_047_266e-3),
            (3.0, 2.209_049_699_858_544e-5),
        ] {
            assert!(
                (erfc(x) - e).abs() < 2e-15 * e,
                "erfc({x}) = {:e} vs {e:e}",
                erfc(x)
            );
        }
        let mut worst: f64 = 0.0;
        for i in 0..=3000 {
            let x = i as f64 * 0.003;
            let (a, b) = (erfc(x), erfc_reference(x));
            worst = worst.max((a - b).abs() / b);
            // erfc(-x) = 2 - erfc(x)
            assert!((erfc(-x) - (2.0 - a)).abs() < 1e-15);
        }
        assert!(worst < 5e-15, "worst relative difference {worst:e}");
    }

    #[test]
    fn s2_mean_shift_is_two_pi_a2_over_15() {
        // integral over r < a of [phi_S2(r) + 1/r] 4 pi r^2 dr, by Simpson's rule
        let a = 0.37;
        let n = 20000;
        let h = a / n as f64;
        let f = |r: f64| {
            if r == 0.0 {
                0.0
            } else {
                (softening::potential(r, a) + 1.0 / r) * 4.0 * PI * r * r
            }
        };
        let mut s = f(0.0) + f(a);
        for i in 1..n {
            s += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        s *= h / 3.0;
        assert!(
            (s - 2.0 * PI * a * a / 15.0).abs() < 1e-10,
            "{s} vs {}",
            2.0 * PI * a * a / 15.0
        );
    }

    #[test]
    fn single_source_symmetry_antisymmetry_periodicity() {
        let l = 1.7;
        let ew = Ewald::new(l);
        let p = DVec3::new(0.3, 1.1, 0.55);
        // the source on itself, and at the half-box points, which are symmetric
        let half = [
            p,
            p + DVec3::new(0.5 * l, 0.0, 0.0),
            p + DVec3::new(0.0, 0.5 * l, 0.5 * l),
            p + DVec3::splat(0.5 * l),
        ];
        let (acc, _) = ew.field(1.0, 0.0, &[p], &[1.0], &half);
        for (k, a) in acc.iter().enumerate() {
            assert!(a.length() < 1e-12, "point {k}: {a:?}");
        }
        // antisymmetry: a(x; y) = -a(y; x), and periodicity in both positions
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..20 {
            let x = DVec3::new(rng.gen(), rng.gen(), rng.gen()) * l;
            let y = DVec3::new(rng.gen(), rng.gen(), rng.gen()) * l;
            let (axy, pxy) = ew.field(1.0, 0.0, &[y], &[1.0], &[x]);
            let (ayx, pyx) = ew.field(1.0, 0.0, &[x], &[1.0], &[y]);
            let scale = axy[0].length();
            assert!(
                (axy[0] + ayx[0]).length() < 1e-10 * scale,
                "{axy:?} {ayx:?}"
            );
            assert!((pxy[0] - pyx[0]).abs() < 1e-10 * pxy[0].abs().max(1.0 / l));
            let shift = DVec3::new(l, -2.0 * l, 0.0);
            let (a2, p2) = ew.field(
                1.0,
                0.0,
                &[y + DVec3::new(0.0, 0.0, -l)],
                &[1.0],
                &[x + shift],
            );
            assert!((a2[0] - axy[0]).length() < 1e-10 * scale);
            assert!((p2[0] - pxy[0]).abs() < 1e-10 * pxy[0].abs().max(1.0 / l));
        }
    }

    #[test]
    fn madelung_constant_of_the_cube() {
        // psi_0 L = 2.837297479480... (Nijboer & De Wette 1957; Hasimoto 1959, with
        // gravity's sign: the background, not the images, dominates)
        for l in [1.0, 2.5] {
            for alpha_l in [5.0, 8.0, 11.2] {
                let ew = Ewald::with_alpha(l, alpha_l / l);
                let c = ew.self_potential() * l;
                assert!(
                    (c - 2.8372974794806195).abs() < 1e-11,
                    "alpha L {alpha_l}: {c}"
                );
            }
        }
    }

    #[test]
    fn simple_cubic_lattice_feels_no_force() {
        let l = 1.0;
        let n = 4;
        let b = l / n as f64;
        let off = DVec3::new(0.03, 0.11, 0.07);
        let mut pos = Vec::new();
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    pos.push(off + DVec3::new(i as f64, j as f64, k as f64) * b);
                }
            }
        }
        let mass = vec![0.5; pos.len()];
        let ew = Ewald::new(l);
        let (acc, phi) = ew.field(1.0, 0.0, &pos, &mass, &pos);
        // a single particle's Newtonian force from its nearest lattice neighbour, for scale
        let scale = 0.5 / (b * b);
        // the potential at a site from every other site (with their images and background)
        // is that of the lattice of spacing b less that of the self-images in the box L
        let expect = 0.5 * 2.8372974794806195 * (1.0 / b - 1.0 / l);
        for (a, p) in acc.iter().zip(&phi) {
            assert!(a.length() < 1e-10 * scale, "{a:?}");
            assert!((p - expect).abs() < 1e-10 * expect.abs(), "{p} vs {expect}");
        }
    }

    #[test]
    fn close_pairs_follow_newton_plus_the_background_term() {
        // near a source, a = -m r/r^3 + (4 pi / 3) m r / L^3 + O(r^3 / L^5): the images'
        // tidal field vanishes at quadrupole order in a cube and the background pulls
        // outward
        let l = 1.0;
        let ew = Ewald::new(l);
        let y = DVec3::new(0.4, 0.5, 0.6);
        let dirs = [
            DVec3::X,
            DVec3::new(1.0, 1.0, 0.0).normalize(),
            DVec3::new(0.3, -0.7, 0.2).normalize(),
        ];
        for d in dirs {
            for r in [0.003, 0.01, 0.03, 0.1] {
                let (acc, _) = ew.field(1.0, 0.0, &[y], &[1.0], &[y + d * r]);
                let newton = -d / (r * r);
                let background = d * r * (4.0 * PI / 3.0) / (l * l * l);
                let rel = (acc[0] - newton).length() / newton.length();
                let expected_rel = background.length() / newton.length();
                assert!(
                    (rel / expected_rel - 1.0).abs() < 0.02 + 20.0 * (r / l).powi(2),
                    "r {r}: {rel:e} vs {expected_rel:e}"
                );
                let resid = (acc[0] - newton - background).length() / newton.length();
                assert!(
                    resid < 15.0 * (r / l).powi(5) + 1e-12,
                    "r {r} dir {d:?}: residual {resid:e}"
                );
            }
        }
    }

    #[test]
    fn independent_of_alpha() {
        let l = 1.3;
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 60;
        let pos: Vec<DVec3> = (0..n)
            .map(|_| DVec3::new(rng.gen(), rng.gen(), rng.gen()) * l)
            .collect();
        let mass: Vec<f64> = (0..n).map(|_| rng.gen_range(0.5..1.5)).collect();
        let mut tgt = pos.clone();
        tgt.extend((0..20).map(|_| DVec3::new(rng.gen(), rng.gen(), rng.gen()) * l));
        for eps in [0.0, 0.2] {
            let (a1, p1) = Ewald::with_alpha(l, 4.0 / l).field(1.0, eps, &pos, &mass, &tgt);
            let (a2, p2) = Ewald::new(l).field(1.0, eps, &pos, &mass, &tgt);
            let (a3, p3) = Ewald::with_alpha(l, 7.0 / l).field(1.0, eps, &pos, &mass, &tgt);
            for i in 0..tgt.len() {
                let s = a2[i].length();
                assert!(
                    (a1[i] - a2[i]).length() < 1e-9 * s,
                    "{i}: {:?} {:?}",
                    a1[i],
                    a2[i]
                );
                assert!(
                    (a3[i] - a2[i]).length() < 1e-9 * s,
                    "{i}: {:?} {:?}",
                    a3[i],
                    a2[i]
                );
                assert!((p1[i] - p2[i]).abs() < 1e-9 * p2[i].abs().max(1.0));
                assert!((p3[i] - p2[i]).abs() < 1e-9 * p2[i].abs().max(1.0));
            }
        }
    }

    /// The softened oracle against the plain Fourier series of the zero-mean softened
    /// kernel, -(4 pi / V) sum_k S^2(k a / 2) / k^2 exp(i k.x), which converges fast for a
    /// wide softening.
    #[test]
    fn softened_kernel_matches_its_fourier_series() {
        let l = 1.0;
        let a = 0.4;
        let v = l * l * l;
        let dk = 2.0 * PI / l;
        let y = DVec3::new(0.2, 0.3, 0.9);
        let tgt = [
            y + DVec3::new(0.05, 0.0, 0.0),
            y + DVec3::new(0.1, -0.12, 0.03),
            y + DVec3::new(0.3, 0.2, 0.1),
            y + DVec3::new(0.5, 0.45, -0.4),
        ];
        let (acc, phi) = accelerations(1.0, l, a, &[y], &[1.0], &tgt);
        let hm = 30;
        for (t, x) in tgt.iter().enumerate() {
            let d = *x - y;
            let mut fa = DVec3::ZERO;
            let mut fp = 0.0;
            for hx in -hm..=hm {
                for hy in -hm..=hm {
                    for hz in -hm..=hm {
                        if hx == 0 && hy == 0 && hz == 0 {
                            continue;
                        }
                        let kv = DVec3::new(hx as f64, hy as f64, hz as f64) * dk;
                        let k = kv.length();
                        let s = crate::gravity::pm::s2_form_factor(0.5 * k * a);
                        let w = 4.0 * PI / v * s * s / (k * k);
                        let (sn, cs) = kv.dot(d).sin_cos();
                        fp -= w * cs;
                        fa -= kv * (w * sn);
                    }
                }
            }
            let scale = acc[t].length().max(1e-3 / (a * a));
            assert!(
                (acc[t] - fa).length() < 1e-5 * scale,
                "{t}: {:?} vs {fa:?}",
                acc[t]
            );
            assert!((phi[t] - fp).abs() < 1e-5 / a, "{t}: {} vs {fp}", phi[t]);
        }
    }

    #[test]
    fn deterministic() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let pos: Vec<DVec3> = (0..300)
            .map(|_| DVec3::new(rng.gen(), rng.gen(), rng.gen()))
            .collect();
        let mass = vec![1.0 / 300.0; 300];
        let r1 = accelerations(1.0, 1.0, 0.01, &pos, &mass, &pos);
        let r2 = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| accelerations(1.0, 1.0, 0.01, &pos, &mass, &pos));
        assert_eq!(r1, r2);
    }
}
