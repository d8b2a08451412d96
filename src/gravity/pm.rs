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
//! The kernels are held as spectra by their symmetry ([`super::spectrum`]); a solve
//! transforms the density once (real-to-complex) and convolves it with each of a_x, a_y,
//! a_z and phi in turn ([`super::fft3`]).

use super::fft3::{good_size, Fft3};
use super::mesh::Assignment;
use super::softening;
use super::spectrum::{half_len, SymmetricSpectrum};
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

/// The real-space sample of a kernel at the non-negative node offset d (in cells) for each
/// field (a_x, a_y, a_z, phi): the attractive force -d F(r)/r and the potential.
fn kernel_samples(m: usize, kernel: Kernel) -> [Vec<f64>; 4] {
    let h = half_len(m);
    let mut fields: [Vec<f64>; 4] = std::array::from_fn(|_| vec![0.0; h * h * h]);
    let rows: Vec<[Vec<f64>; 4]> = (0..h)
        .into_par_iter()
        .map(|a| {
            let mut plane: [Vec<f64>; 4] = std::array::from_fn(|_| vec![0.0; h * h]);
            for bc in 0..h * h {
                let d = DVec3::new(a as f64, (bc / h) as f64, (bc % h) as f64);
                let r = d.length();
                let f = if r > 0.0 { kernel.force_over_r(r) } else { 0.0 };
                let g = -d * f;
                for (field, v) in plane.iter_mut().zip([g.x, g.y, g.z, kernel.potential(r)]) {
                    field[bc] = v;
                }
            }
            plane
        })
        .collect();
    for (a, plane) in rows.iter().enumerate() {
        for (field, p) in fields.iter_mut().zip(plane) {
            field[a * h * h..(a + 1) * h * h].copy_from_slice(p);
        }
    }
    fields
}

/// The axis in which each field (a_x, a_y, a_z, phi) of an isotropic kernel is odd.
const ODD_AXIS: [Option<usize>; 4] = [Some(0), Some(1), Some(2), None];

/// The periodic mesh's kernel in k-space: phi_hat = -4 pi S^2(k a)/k^2 / H^3 and a_hat =
/// -i k phi_hat, the Nyquist planes' gradient zero; as symmetric spectra, V = -|k_x| phi
/// for a_x (a_hat_x = i sgn(k_x) V) and V = phi for the potential.
fn spectral_kernel(m: usize, kernel: Kernel) -> [SymmetricSpectrum; 4] {
    let h = 1.0;
    let Kernel::Full { a } = kernel else {
        panic!("periodic meshes take the full kernel");
    };
    let hl = half_len(m);
    let dk = 2.0 * PI / (m as f64 * h);
    let nyq = |o: usize| m.is_multiple_of(2) && o == m / 2;
    let mut fields: [Vec<f64>; 4] = std::array::from_fn(|_| vec![0.0; hl * hl * hl]);
    for i in 0..hl {
        for b in 0..hl {
            for c in 0..hl {
                if i == 0 && b == 0 && c == 0 {
                    continue;
                }
                let kv = DVec3::new(i as f64, b as f64, c as f64) * dk;
                let k = kv.length();
                let s = s2_form_factor(0.5 * k * a);
                let phi = -4.0 * PI * s * s / (k * k) / (h * h * h);
                let d = |o: usize, kc: f64| if nyq(o) { 0.0 } else { kc };
                let idx = (i * hl + b) * hl + c;
                fields[0][idx] = -d(i, kv.x) * phi;
                fields[1][idx] = -d(b, kv.y) * phi;
                fields[2][idx] = -d(c, kv.z) * phi;
                fields[3][idx] = phi;
            }
        }
    }
    let mut f = fields.into_iter();
    ODD_AXIS.map(|odd| SymmetricSpectrum {
        m,
        odd,
        values: f.next().expect("four fields"),
    })
}

/// An isolated mesh's kernel: the transforms of its real-space samples at the wrapped
/// node offsets.
fn sampled_kernel(m: usize, kernel: Kernel) -> [SymmetricSpectrum; 4] {
    let mut samples = kernel_samples(m, kernel).into_iter();
    ODD_AXIS
        .map(|odd| SymmetricSpectrum::from_samples(m, odd, samples.next().expect("four fields")))
}

/// Window compensation of the kernel transforms (separable, real, even): the forces take
/// the optimal influence function's; the potential, which only the energy diagnostics use,
/// takes 1/U^2, which makes its mean response over positions the reference's up to
/// aliases (its effect on the Evrard energies is in BENCHMARKS.md, "Evrard runs to t = 3").
fn compensate(scheme: Assignment, m: usize, spectra: &mut [SymmetricSpectrum; 4]) {
    let x = |o: usize| PI * o as f64 / m as f64;
    let w: Vec<f64> = (0..half_len(m))
        .map(|o| window_compensation(scheme, x(o)))
        .collect();
    let wp: Vec<f64> = (0..half_len(m))
        .map(|o| potential_compensation(scheme, x(o)))
        .collect();
    for s in spectra.iter_mut() {
        s.scale_separable(if s.odd.is_some() { &w } else { &wp });
    }
}

/// The effective real-space kernel (compensated) at the node offsets -NEAR..=NEAR per
/// axis: (a_x, a_y, a_z, phi).
fn near_table(spectra: &[SymmetricSpectrum; 4]) -> Vec<[f64; 4]> {
    let reach = NEAR as usize;
    let q = reach + 1;
    let halves: Vec<Vec<f64>> = spectra.iter().map(|s| s.near_origin(reach)).collect();
    let mut near = Vec::with_capacity(125);
    for a in -NEAR..=NEAR {
        for b in -NEAR..=NEAR {
            for c in -NEAR..=NEAR {
                let d = [a, b, c];
                let idx = (a.unsigned_abs() as usize * q + b.unsigned_abs() as usize) * q
                    + c.unsigned_abs() as usize;
                near.push(std::array::from_fn(|f| {
                    let s = match ODD_AXIS[f] {
                        Some(axis) if d[axis] < 0 => -1.0,
                        _ => 1.0,
                    };
                    s * halves[f][idx]
                }));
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
    /// The spectra of a_x, a_y, a_z and phi by symmetry, window compensation and the
    /// inverse's 1/m^3 included.
    spectra: [SymmetricSpectrum; 4],
    /// The effective real-space kernel (after compensation) at node offsets -2..=2 per
    /// axis: (a_x, a_y, a_z, phi) per unit mass, in units of H. Used to remove each
    /// particle's interaction with itself through the mesh.
    near: Vec<[f64; 4]>,
}

/// The work arrays of a solve, shared by all the solvers of an evaluation so that memory
/// holds one set (of the largest mesh), not one per cached kernel: the n planes of a half
/// spectrum per field ([`Fft3::convolve_corner`]), and the node fields a solve returns,
/// handed back with [`Workspace::recycle`] once read, so that a hierarchical tick's solves
/// write into pages already mapped rather than fault in a fresh array each.
#[derive(Default)]
pub struct Workspace {
    fields: Vec<Complex64>,
    nodes: Vec<[f64; 4]>,
}

impl Workspace {
    /// Keep a solve's node fields for the next solve to write into.
    pub fn recycle(&mut self, nodes: Vec<[f64; 4]>) {
        if nodes.capacity() > self.nodes.capacity() {
            self.nodes = nodes;
        }
    }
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
        let mut spectra = if periodic {
            spectral_kernel(m, kernel)
        } else {
            sampled_kernel(m, kernel)
        };
        compensate(scheme, m, &mut spectra);
        let near = near_table(&spectra);
        let scale = 1.0 / (m * m * m) as f64;
        for s in spectra.iter_mut() {
            s.values.iter_mut().for_each(|v| *v *= scale);
        }
        PmSolver {
            n,
            periodic,
            scheme,
            kernel,
            m,
            fft,
            spectra,
            near,
        }
    }

    /// Bytes the cached kernel holds.
    pub fn kernel_bytes(&self) -> usize {
        self.spectra.iter().map(|s| s.bytes()).sum()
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
    /// spacing h, from the node masses; without `potential` the acceleration alone (the
    /// same bits), one inverse transform fewer, and the nodes' phi not to be read.
    pub fn solve(
        &self,
        node_mass: &[f64],
        h: f64,
        work: &mut Workspace,
        potential: bool,
    ) -> Vec<[f64; 4]> {
        let n = self.n;
        let kernels = if potential {
            &self.spectra[..]
        } else {
            &self.spectra[..3]
        };
        // resizing keeps the capacity: the arrays stay at the largest mesh's size
        let field = self.fft.half_spectrum_len(n);
        work.fields
            .resize(kernels.len() * field, Complex64::default());
        // every node's fields asked for are written below, so what a recycled array held
        // is never read
        let mut out = std::mem::take(&mut work.nodes);
        out.resize(n * n * n, [0.0; 4]);
        // forces scale as 1/h^2, the potential as 1/h
        let scale = [1.0 / (h * h), 1.0 / (h * h), 1.0 / (h * h), 1.0 / h];
        self.fft.convolve_corner(
            node_mass,
            n,
            kernels,
            &mut work.fields,
            &mut out,
            |o, f, v| o[f] = v * scale[f],
        );
        out
    }
}
