//! One particle-mesh level: a mesh mass distribution convolved by FFT with the level's
//! reference kernel, giving acceleration and potential at the mesh nodes.
//!
//! Kernels (per unit G m):
//! - `Full { a }`: the S2-softened Newtonian force of scale a (the base mesh);
//! - `Band { fine, coarse }`: S2(fine) - S2(coarse), which vanishes beyond `coarse` (a
//!   refinement, Couchman 1991: it carries the force between the two softening scales).
//!
//! Isolated meshes sample the kernel's force components and potential in real space on a
//! zero-padded mesh (doubled for `Full`, padded by the support for `Band`), so no periodic
//! image enters and no differencing error either. Periodic meshes use the kernel's
//! transform, -4 pi S^2(k a)/k^2, with a spectral gradient. Both then apply the
//! alias-aware window compensation of the optimal influence function (Hockney & Eastwood
//! 1988, eq. 8-22) in separable form, f(k) = U^2(k) / [sum_n U^2(k_n)]^2 per axis, which
//! undoes the smoothing of assignment plus interpolation without amplifying the aliases.
//! The forces are computed two at a time, a_x + i a_y and a_z + i phi, in complex FFTs.

use super::fft3::{good_size, Fft3};
use super::mesh::Assignment;
use super::softening;
use glam::DVec3;
use rayon::prelude::*;
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kernel {
    Full { a: f64 },
    Band { fine: f64, coarse: f64 },
}

impl Kernel {
    /// An S2 quantity (force over r, or potential) of the kernel at r.
    fn eval(&self, r: f64, s2: fn(f64, f64) -> f64) -> f64 {
        match *self {
            Kernel::Full { a } => s2(r, a),
            Kernel::Band { fine, coarse } => {
                if r >= coarse {
                    0.0
                } else {
                    s2(r, fine) - s2(r, coarse)
                }
            }
        }
    }
    /// F(r)/r (attractive), per unit G m.
    pub fn force_over_r(&self, r: f64) -> f64 {
        self.eval(r, softening::force_over_r)
    }
    pub fn potential(&self, r: f64) -> f64 {
        self.eval(r, softening::potential)
    }
    /// Range beyond which the kernel is zero (infinite for `Full`).
    pub fn support(&self) -> f64 {
        match *self {
            Kernel::Full { .. } => f64::INFINITY,
            Kernel::Band { coarse, .. } => coarse,
        }
    }
}

/// S2 form factor S(xi), xi = k a / 2 (Hockney & Eastwood).
pub fn s2_form_factor(xi: f64) -> f64 {
    if xi < 0.05 {
        let x2 = xi * xi;
        1.0 - x2 / 15.0 + x2 * x2 / 560.0
    } else {
        12.0 * (2.0 - 2.0 * xi.cos() - xi * xi.sin()) / xi.powi(4)
    }
}

/// Visit every node (i, j, l) of two m^3 arrays in parallel over i-planes.
fn for_each_node(
    xy: &mut [Complex64],
    zp: &mut [Complex64],
    m: usize,
    f: impl Fn(usize, usize, usize, &mut Complex64, &mut Complex64) + Sync,
) {
    xy.par_chunks_mut(m * m)
        .zip(zp.par_chunks_mut(m * m))
        .enumerate()
        .for_each(|(i, (pxy, pzp))| {
            for j in 0..m {
                for l in 0..m {
                    f(i, j, l, &mut pxy[j * m + l], &mut pzp[j * m + l]);
                }
            }
        });
}

/// Node offset o of an m-point periodic axis as a signed offset in (-m/2, m/2].
fn signed(o: usize, m: usize) -> i64 {
    if o <= m / 2 {
        o as i64
    } else {
        o as i64 - m as i64
    }
}

/// The signed node offset (i, j, l) as a vector in cells.
fn offset(i: usize, j: usize, l: usize, m: usize) -> DVec3 {
    DVec3::new(
        signed(i, m) as f64,
        signed(j, m) as f64,
        signed(l, m) as f64,
    )
}

/// The periodic mesh's kernel in k-space, (a_x + i a_y, a_z + i phi): phi_hat =
/// -4 pi S^2(k a)/k^2 / H^3 and a_hat = -i k phi_hat, the Nyquist planes' gradient zero.
fn spectral_kernel(m: usize, kernel: Kernel) -> (Vec<Complex64>, Vec<Complex64>) {
    let h = 1.0;
    let Kernel::Full { a } = kernel else {
        panic!("periodic meshes take the full kernel");
    };
    let mut k_xy = vec![Complex64::default(); m * m * m];
    let mut k_zp = vec![Complex64::default(); m * m * m];
    let dk = 2.0 * PI / (m as f64 * h);
    let nyq = |o: usize| m.is_multiple_of(2) && o == m / 2;
    for_each_node(&mut k_xy, &mut k_zp, m, |i, j, l, xy, zp| {
        if i == 0 && j == 0 && l == 0 {
            return;
        }
        let kv = offset(i, j, l, m) * dk;
        let k = kv.length();
        let s = s2_form_factor(0.5 * k * a);
        let phi = -4.0 * PI * s * s / (k * k) / (h * h * h);
        let d = |o: usize, kc: f64| if nyq(o) { 0.0 } else { kc };
        let (kx, ky, kz) = (d(i, kv.x), d(j, kv.y), d(l, kv.z));
        // a_x + i a_y = (-i kx + ky) phi ; a_z + i phi = (-i kz + i) phi
        *xy = Complex64::new(ky * phi, -kx * phi);
        *zp = Complex64::new(0.0, (1.0 - kz) * phi);
    });
    (k_xy, k_zp)
}

/// An isolated mesh's kernel: the transforms of its real-space samples at the wrapped
/// node offsets, (g_x + i g_y, g_z + i g_phi).
fn sampled_kernel(m: usize, kernel: Kernel, fft: &Fft3) -> (Vec<Complex64>, Vec<Complex64>) {
    let h = 1.0;
    let mut k_xy = vec![Complex64::default(); m * m * m];
    let mut k_zp = vec![Complex64::default(); m * m * m];
    for_each_node(&mut k_xy, &mut k_zp, m, |i, j, l, xy, zp| {
        let d = offset(i, j, l, m) * h;
        let r = d.length();
        let f = if r > 0.0 { kernel.force_over_r(r) } else { 0.0 };
        let g = -d * f;
        *xy = Complex64::new(g.x, g.y);
        *zp = Complex64::new(g.z, kernel.potential(r));
    });
    fft.forward(&mut k_xy);
    fft.forward(&mut k_zp);
    (k_xy, k_zp)
}

/// Window compensation of the kernel transforms (separable, real, even): the forces take
/// the optimal influence function's; the potential, which only the energy diagnostics use,
/// takes 1/U^2, which makes its mean response over positions the reference's up to
/// aliases (its effect on the Evrard energies is in BENCHMARKS.md, "Evrard runs to t = 3").
fn compensate(scheme: Assignment, m: usize, k_xy: &mut [Complex64], k_zp: &mut [Complex64]) {
    let w: Vec<f64> = (0..m)
        .map(|o| window_compensation(scheme, PI * signed(o, m) as f64 / m as f64))
        .collect();
    let wp: Vec<f64> = (0..m)
        .map(|o| potential_compensation(scheme, PI * signed(o, m) as f64 / m as f64))
        .collect();
    // k_zp = Z, the transform of the real a_z plus i times the real phi: its parts are
    // (Z(k) + conj Z(-k)) / 2 and (Z(k) - conj Z(-k)) / 2, compensated apart
    let z = k_zp.to_vec();
    let minus = |o: usize| (m - o) % m;
    k_zp.par_iter_mut().enumerate().for_each(|(idx, zp)| {
        let (i, j, l) = (idx / (m * m), idx / m % m, idx % m);
        let mirror = z[(minus(i) * m + minus(j)) * m + minus(l)].conj();
        let (a_z, i_phi) = (0.5 * (z[idx] + mirror), 0.5 * (z[idx] - mirror));
        *zp = a_z * (w[i] * w[j] * w[l]) + i_phi * (wp[i] * wp[j] * wp[l]);
    });
    drop(z);
    for_each_node(k_xy, k_zp, m, |i, j, l, xy, _| {
        *xy *= w[i] * w[j] * w[l];
    });
}

/// The effective real-space kernel (compensated, before the 1/m^3 of the inverse) at the
/// node offsets -NEAR..=NEAR per axis: (a_x, a_y, a_z, phi).
fn near_table(fft: &Fft3, m: usize, k_xy: &[Complex64], k_zp: &[Complex64]) -> Vec<[f64; 4]> {
    let mut rxy = k_xy.to_vec();
    let mut rzp = k_zp.to_vec();
    fft.inverse(&mut rxy);
    fft.inverse(&mut rzp);
    let wrap = |d: i64| d.rem_euclid(m as i64) as usize;
    let mut near = Vec::with_capacity(125);
    for a in -NEAR..=NEAR {
        for b in -NEAR..=NEAR {
            for c in -NEAR..=NEAR {
                let idx = (wrap(a) * m + wrap(b)) * m + wrap(c);
                near.push([rxy[idx].re, rxy[idx].im, rzp[idx].re, rzp[idx].im]);
            }
        }
    }
    near
}

/// Per-axis window compensation U^2 / (sum_n U^2(k_n))^2 at x = k H / 2.
fn window_compensation(scheme: Assignment, x: f64) -> f64 {
    let s2 = x.sin().powi(2);
    let sinc = if x.abs() < 1e-12 { 1.0 } else { x.sin() / x };
    let (u2, alias) = match scheme {
        Assignment::Cic => (sinc.powi(4), 1.0 - 2.0 / 3.0 * s2),
        Assignment::Tsc => (sinc.powi(6), 1.0 - s2 + 2.0 / 15.0 * s2 * s2),
    };
    u2 / (alias * alias)
}

/// Per-axis potential compensation 1 / U^2 at x = k H / 2: assignment and interpolation
/// multiply the mean response by U^2, so this makes the mean potential the reference's.
fn potential_compensation(scheme: Assignment, x: f64) -> f64 {
    let sinc = if x.abs() < 1e-12 { 1.0 } else { x.sin() / x };
    match scheme {
        Assignment::Cic => sinc.powi(-4),
        Assignment::Tsc => sinc.powi(-6),
    }
}

/// A mesh solver in units of the node spacing H: its kernel's lengths are in cells, and
/// `solve` rescales (forces by 1/H^2, potentials by 1/H, exact for S2 kernels whose scales
/// are fixed in cells), so one solver serves every mesh of the same shape.
pub struct PmSolver {
    pub n: usize,
    pub periodic: bool,
    pub scheme: Assignment,
    pub kernel: Kernel,
    /// Padded FFT size.
    pub m: usize,
    fft: Fft3,
    /// Transforms of (g_x + i g_y) and (g_z + i g_phi), window compensation and the
    /// inverse's 1/m^3 included, in the line order of [`Fft3::convolve_pair`].
    k_xy: Vec<Complex64>,
    k_zp: Vec<Complex64>,
    /// The effective real-space kernel (after compensation) at node offsets -2..=2 per
    /// axis: (a_x, a_y, a_z, phi) per unit mass, in units of H. Used to remove each
    /// particle's interaction with itself through the mesh.
    near: Vec<[f64; 4]>,
}

/// The two m^3 work arrays of a solve, shared by all the solvers of an evaluation so that
/// memory holds one pair (of the largest mesh), not one per cached kernel.
#[derive(Default)]
pub struct Workspace {
    xy: Vec<Complex64>,
    zp: Vec<Complex64>,
}

/// Zero nodes an isolated band mesh needs beyond its n physical nodes so that no wrapped
/// image of a kernel reaching `coarse` cells enters: the reach plus two nodes for the
/// compensated kernel's tails.
pub fn band_padding(coarse: f64) -> usize {
    coarse.ceil() as usize + 2
}

/// Offsets kept in the near-origin kernel table: the reach of two TSC stencils.
pub const NEAR: i64 = 2;

impl PmSolver {
    pub fn new(n: usize, periodic: bool, scheme: Assignment, kernel: Kernel) -> PmSolver {
        let h = 1.0;
        let m = if periodic {
            n
        } else {
            match kernel {
                Kernel::Full { .. } => good_size(2 * n),
                Kernel::Band { coarse, .. } => good_size(n + band_padding(coarse / h)),
            }
        };
        let fft = Fft3::new(m);
        let (mut k_xy, mut k_zp) = if periodic {
            spectral_kernel(m, kernel)
        } else {
            sampled_kernel(m, kernel, &fft)
        };
        compensate(scheme, m, &mut k_xy, &mut k_zp);
        let near = near_table(&fft, m, &k_xy, &k_zp);
        let scale = 1.0 / (m * m * m) as f64;
        k_xy.iter_mut()
            .chain(k_zp.iter_mut())
            .for_each(|k| *k *= scale);
        PmSolver {
            n,
            periodic,
            scheme,
            kernel,
            m,
            k_xy: fft.line_order(&k_xy),
            k_zp: fft.line_order(&k_zp),
            fft,
            near,
        }
    }

    /// The field a particle of unit mass at x makes on itself through assignment, kernel and
    /// interpolation (per unit G, for spacing h), to be subtracted:
    /// sum_{p,q} w_p w_q K(p - q). The weights are separable, so the sum is taken over the
    /// offsets d = p - q with each axis's weight autocorrelation c(d) = sum_{p-q=d} w_p w_q.
    pub fn self_field(&self, geom: &super::mesh::MeshGeometry, x: DVec3) -> [f64; 4] {
        let s = (x - geom.origin) / geom.spacing;
        let w = self.scheme.width();
        let span = (2 * NEAR + 1) as usize;
        let autocorrelation = |v: f64| {
            let (_, wt) = self.scheme.weights(v);
            let mut c = [0.0; 2 * NEAR as usize + 1];
            for p in 0..w {
                for q in 0..w {
                    c[(p as i64 - q as i64 + NEAR) as usize] += wt[p] * wt[q];
                }
            }
            c
        };
        let (cx, cy, cz) = (
            autocorrelation(s.x),
            autocorrelation(s.y),
            autocorrelation(s.z),
        );
        let mut out = [0.0; 4];
        for (dx, &wx) in cx.iter().enumerate() {
            for (dy, &wy) in cy.iter().enumerate() {
                let wxy = wx * wy;
                for (dz, &wz) in cz.iter().enumerate() {
                    let c = wxy * wz;
                    let k = &self.near[(dx * span + dy) * span + dz];
                    for f in 0..4 {
                        out[f] += c * k[f];
                    }
                }
            }
        }
        let h = geom.spacing;
        [
            out[0] / (h * h),
            out[1] / (h * h),
            out[2] / (h * h),
            out[3] / h,
        ]
    }

    /// Acceleration and potential per unit G at the n^3 physical nodes of a mesh with
    /// spacing h, from the node masses.
    pub fn solve(&self, node_mass: &[f64], h: f64, work: &mut Workspace) -> Vec<[f64; 4]> {
        let (n, m) = (self.n, self.m);
        let (fa, fp) = (1.0 / (h * h), 1.0 / h);
        // the rows (i, j < n), zero-padded to m: all the convolution reads
        let rho = &mut work.xy;
        rho.resize(m * m * m, Complex64::default());
        rho.par_chunks_mut(m * m)
            .enumerate()
            .take(n)
            .for_each(|(i, plane)| {
                for j in 0..n {
                    let row = &mut plane[j * m..(j + 1) * m];
                    for (l, v) in row.iter_mut().enumerate() {
                        let mass = if l < n {
                            node_mass[(i * n + j) * n + l]
                        } else {
                            0.0
                        };
                        *v = Complex64::new(mass, 0.0);
                    }
                }
            });
        work.zp.resize(m * m * m, Complex64::default());
        self.fft
            .convolve_pair(rho, &mut work.zp, &self.k_xy, &self.k_zp, n);
        let (xy, zp) = (&work.xy, &work.zp);
        let mut out = vec![[0.0; 4]; n * n * n];
        out.par_chunks_mut(n * n)
            .enumerate()
            .for_each(|(i, plane)| {
                for j in 0..n {
                    for l in 0..n {
                        let a = xy[(i * m + j) * m + l];
                        let b = zp[(i * m + j) * m + l];
                        plane[j * n + l] = [a.re * fa, a.im * fa, b.re * fa, b.im * fp];
                    }
                }
            });
        out
    }
}
