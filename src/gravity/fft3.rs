//! Real-to-complex three-dimensional FFTs on an m^3 mesh (index (i m + j) m + l) and the
//! zero-padded convolutions the mesh solver makes with them. A real field's transform is
//! Hermitian, so only its half spectrum is held: l along the contiguous axis through
//! `realfft` (m/2 + 1 complex values), then j and i through rustfft; entry
//! ((i m + j) (m/2 + 1) + l). The input is zero outside the corner n^3 and the output is
//! wanted there only, so the pencils that hold only zeros or reach no wanted node are
//! skipped.
//!
//! Each pass runs in parallel over planes or blocks of lines on the caller's rayon pool.
//! The strided axes are transformed BLOCK adjacent lines at a time through a buffer that
//! stays in cache. Every line is transformed by the same sequence of operations whatever
//! the thread split, so the result does not depend on the thread count.

use super::spectrum::{fold, half_len, sign, SymmetricSpectrum};
use rayon::prelude::*;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

pub struct Fft3 {
    pub m: usize,
    /// Complex values per l line of a half spectrum, m/2 + 1.
    pub mh: usize,
    r2c: Arc<dyn RealToComplex<f64>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
    forward: Arc<dyn Fft<f64>>,
    inverse: Arc<dyn Fft<f64>>,
}

/// Lines transformed together in a strided pass: their entries at one position are
/// adjacent in memory, so each gather and scatter moves whole cache lines, and the
/// block's buffer stays in the L1 cache.
const BLOCK: usize = 16;

impl Fft3 {
    pub fn new(m: usize) -> Fft3 {
        let mut planner = FftPlanner::new();
        let mut real = RealFftPlanner::new();
        Fft3 {
            m,
            mh: half_len(m),
            r2c: real.plan_fft_forward(m),
            c2r: real.plan_fft_inverse(m),
            forward: planner.plan_fft_forward(m),
            inverse: planner.plan_fft_inverse(m),
        }
    }

    /// Complex entries of a half spectrum with `planes` planes of i.
    pub fn half_spectrum_len(&self, planes: usize) -> usize {
        planes * self.m * self.mh
    }

    /// The convolutions, on the corner n^3, of the real field that is `corner`
    /// ((i n + j) n + l) there and zero elsewhere with each of `kernels`:
    /// `store(out[(i n + j) n + l], f, value)` for kernel f at each node. The kernels'
    /// spectra have the inverse's 1/m^3 folded in. `work` holds, per kernel, the n planes
    /// of a half spectrum (the first serves the density's first).
    ///
    /// The i axis is done in one sweep per block of lines: the density's forward transform,
    /// then each product and its inverse, so the density's full spectrum is never stored.
    pub fn convolve_corner<T: Send>(
        &self,
        corner: &[f64],
        n: usize,
        kernels: &[SymmetricSpectrum],
        work: &mut [Complex64],
        out: &mut [T],
        store: impl Fn(&mut T, usize, f64) + Sync,
    ) {
        let (m, mh) = (self.m, self.mh);
        let field = self.half_spectrum_len(n);
        assert!(corner.len() == n * n * n && out.len() == n * n * n);
        assert!(work.len() == kernels.len() * field && kernels.iter().all(|k| k.m == m));
        let density = &mut work[..field];
        // l then j, plane by plane
        density.par_chunks_mut(m * mh).enumerate().for_each_init(
            || Lines::new(self),
            |w, (i, plane)| {
                for j in 0..n {
                    w.real[..n].copy_from_slice(&corner[(i * n + j) * n..][..n]);
                    w.real[n..].fill(0.0);
                    let row = &mut plane[j * mh..(j + 1) * mh];
                    self.r2c
                        .process_with_scratch(&mut w.real, row, &mut w.scratch)
                        .expect("line lengths are the plan's");
                }
                y_lines(plane, &self.forward, m, mh, n, m, w);
            },
        );
        self.i_sweep(work, kernels, n);
        // j then l, plane by plane, kept for j, l < n
        let base = Shared(work.as_mut_ptr());
        out.par_chunks_mut(n * n).enumerate().for_each_init(
            || Lines::new(self),
            |w, (i, out)| {
                for f in 0..kernels.len() {
                    // SAFETY: plane i of field f, which no other task touches; `work`
                    // itself is not used while the tasks run
                    let plane = unsafe { base.slice(f * field + i * m * mh, m * mh) };
                    y_lines(plane, &self.inverse, m, mh, m, n, w);
                    for j in 0..n {
                        let row = &mut plane[j * mh..(j + 1) * mh];
                        // the entries of a real line's transform that must be real (the
                        // Nyquist one for even m) are so up to round-off: take them as real
                        row[0].im = 0.0;
                        if m.is_multiple_of(2) {
                            row[mh - 1].im = 0.0;
                        }
                        self.c2r
                            .process_with_scratch(row, &mut w.real, &mut w.scratch)
                            .expect("line lengths are the plan's, and the real parts real");
                        for (o, &v) in out[j * n..(j + 1) * n].iter_mut().zip(&w.real) {
                            store(o, f, v);
                        }
                    }
                }
            },
        );
    }

    /// The i axis of the convolutions: each block of (j, l) lines of the density (the
    /// first field of `work`, entries i < n), transformed, times each kernel, inverted,
    /// kept for i < n in the kernel's field.
    fn i_sweep(&self, work: &mut [Complex64], kernels: &[SymmetricSpectrum], n: usize) {
        let (m, mh) = (self.m, self.mh);
        let stride = m * mh;
        let field = self.half_spectrum_len(n);
        let base = Shared(work.as_mut_ptr());
        (0..stride.div_ceil(BLOCK)).into_par_iter().for_each_init(
            || (Lines::new(self), vec![Complex64::default(); BLOCK * m]),
            |(w, product), block| {
                let c0 = block * BLOCK;
                let lines = BLOCK.min(stride - c0);
                let buf = &mut w.block[..lines * m];
                buf.fill(Complex64::default());
                // SAFETY: block `block` alone touches the entries f field + i stride + c0 + b
                // (b < lines, i < n) of every field f, all within `work`; `work` itself is
                // not used while the tasks run. The density's are all read before the
                // first field's are written.
                unsafe { base.gather(buf, m, stride, c0, lines, n) };
                self.forward.process_with_scratch(buf, &mut w.scratch);
                for (f, kernel) in kernels.iter().enumerate() {
                    let p = &mut product[..lines * m];
                    p.copy_from_slice(buf);
                    self.multiply(p, kernel, c0, lines);
                    self.inverse.process_with_scratch(p, &mut w.scratch);
                    let dest = Shared(unsafe { base.0.add(f * field) });
                    unsafe { dest.scatter(p, m, stride, c0, lines, n) };
                }
            },
        );
    }

    /// Multiply a block of i lines (lines c0.., c = j mh + l, line b at b m) by the
    /// kernel's spectrum, c(k) V(|k|) (see [`SymmetricSpectrum`]). Adjacent lines read
    /// adjacent values, so the loop runs over i outside.
    fn multiply(&self, buf: &mut [Complex64], kernel: &SymmetricSpectrum, c0: usize, lines: usize) {
        let (m, mh) = (self.m, self.mh);
        let h = half_len(m);
        let v = &kernel.values;
        let mut at = [0usize; BLOCK];
        let mut sj = [1.0f64; BLOCK];
        for b in 0..lines {
            let (j, l) = ((c0 + b) / mh, (c0 + b) % mh);
            at[b] = fold(j, m) * h + l;
            sj[b] = sign(j, m);
        }
        for i in 0..m {
            let vi = &v[fold(i, m) * h * h..];
            match kernel.odd {
                None => {
                    for b in 0..lines {
                        buf[b * m + i] *= vi[at[b]];
                    }
                }
                Some(axis) => {
                    // times i sgn(k_axis) V; l >= 0 in a half spectrum
                    let si = sign(i, m);
                    for b in 0..lines {
                        let s = match axis {
                            0 => si,
                            1 => sj[b],
                            _ => 1.0,
                        };
                        let f = s * vi[at[b]];
                        let x = &mut buf[b * m + i];
                        *x = Complex64::new(-x.im * f, x.re * f);
                    }
                }
            }
        }
    }
}

/// A task's buffers: a real line, a block of complex lines and the transforms' scratch.
struct Lines {
    real: Vec<f64>,
    block: Vec<Complex64>,
    scratch: Vec<Complex64>,
}

impl Lines {
    fn new(fft: &Fft3) -> Lines {
        let scratch = [
            fft.r2c.get_scratch_len(),
            fft.c2r.get_scratch_len(),
            fft.forward.get_inplace_scratch_len(),
            fft.inverse.get_inplace_scratch_len(),
        ]
        .into_iter()
        .max()
        .unwrap_or(0);
        Lines {
            real: vec![0.0; fft.m],
            block: vec![Complex64::default(); BLOCK * fft.m],
            scratch: vec![Complex64::default(); scratch],
        }
    }
}

/// The j axis of one plane (rows of `cols` entries, m rows), BLOCK adjacent columns at a
/// time. Entries j >= `rows_in` are taken as zero; only j < `rows_out` are written back.
fn y_lines(
    plane: &mut [Complex64],
    fft: &Arc<dyn Fft<f64>>,
    m: usize,
    cols: usize,
    rows_in: usize,
    rows_out: usize,
    w: &mut Lines,
) {
    for k0 in (0..cols).step_by(BLOCK) {
        let lines = BLOCK.min(cols - k0);
        let buf = &mut w.block[..lines * m];
        buf.fill(Complex64::default());
        for j in 0..rows_in {
            for b in 0..lines {
                buf[b * m + j] = plane[j * cols + k0 + b];
            }
        }
        fft.process_with_scratch(buf, &mut w.scratch);
        for j in 0..rows_out {
            for b in 0..lines {
                plane[j * cols + k0 + b] = buf[b * m + j];
            }
        }
    }
}

/// An array's base address, shared by tasks that touch disjoint entries.
#[derive(Clone, Copy)]
struct Shared(*mut Complex64);
// SAFETY: only used by the passes of `convolve_corner`, whose tasks read and write
// disjoint sets of entries.
unsafe impl Send for Shared {}
unsafe impl Sync for Shared {}

impl Shared {
    /// Copy the `lines` i lines starting at offset c0 of a plane, entries i < rows (each
    /// `stride` apart), into `buf` as contiguous lines of m (line b at b m). Through
    /// `&self`, so closures capture the whole (Sync) wrapper, not the raw field.
    ///
    /// # Safety
    /// The entries i stride + c0 + b (i < rows, b < lines) lie in the array and no other
    /// task touches them meanwhile.
    unsafe fn gather(
        &self,
        buf: &mut [Complex64],
        m: usize,
        stride: usize,
        c0: usize,
        lines: usize,
        rows: usize,
    ) {
        for i in 0..rows {
            let row = self.0.add(i * stride + c0);
            for b in 0..lines {
                buf[b * m + i] = *row.add(b);
            }
        }
    }

    /// The `len` entries from `offset` as a slice.
    ///
    /// # Safety
    /// They lie in the array and no other task touches them while the slice lives.
    #[allow(clippy::mut_from_ref)] // disjointness is the caller's contract
    unsafe fn slice<'a>(&self, offset: usize, len: usize) -> &'a mut [Complex64] {
        std::slice::from_raw_parts_mut(self.0.add(offset), len)
    }

    /// The inverse of [`Shared::gather`]: write entries i < rows of the lines back.
    ///
    /// # Safety
    /// As for [`Shared::gather`].
    unsafe fn scatter(
        &self,
        buf: &[Complex64],
        m: usize,
        stride: usize,
        c0: usize,
        lines: usize,
        rows: usize,
    ) {
        for i in 0..rows {
            let row = self.0.add(i * stride + c0);
            for b in 0..lines {
                *row.add(b) = buf[b * m + i];
            }
        }
    }
}

/// Smallest m' >= m whose prime factors are 2, 3 and 5 (fast for rustfft).
pub fn good_size(m: usize) -> usize {
    let mut n = m.max(1);
    loop {
        let mut r = n;
        for p in [2, 3, 5] {
            while r.is_multiple_of(p) {
                r /= p;
            }
        }
        if r == 1 {
            return n;
        }
        n += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The zero-padded convolution on the corner matches the direct sum over the corner
    /// with the kernel's wrapped samples, for even and odd meshes and each symmetry; and
    /// the thread count leaves it unchanged bit for bit.
    #[test]
    fn convolution_matches_direct_sum() {
        let n = 4;
        let odd = [None, Some(0), Some(1), Some(2)];
        for m in [8usize, 9] {
            let h = half_len(m);
            let fft = Fft3::new(m);
            let rho: Vec<f64> = (0..n * n * n).map(|i| (i as f64 * 0.37).sin()).collect();
            let signed = |o: usize| {
                if 2 * o <= m {
                    o as i64
                } else {
                    o as i64 - m as i64
                }
            };
            let g = |d: [i64; 3], odd: Option<usize>| {
                let r2 = (d[0] * d[0] + 2 * d[1] * d[1] + 3 * d[2] * d[2]) as f64;
                let e = 1.0 / (1.0 + r2);
                match odd {
                    Some(a) if 2 * d[a].unsigned_abs() as usize == m => 0.0,
                    Some(a) => d[a] as f64 * e,
                    None => e,
                }
            };
            let kernels: Vec<SymmetricSpectrum> = odd
                .iter()
                .map(|&odd| {
                    let samples = (0..h * h * h)
                        .map(|idx| {
                            let d = [idx / (h * h), idx / h % h, idx % h].map(|o| o as i64);
                            g(d, odd) / (m * m * m) as f64
                        })
                        .collect();
                    SymmetricSpectrum::from_samples(m, odd, samples)
                })
                .collect();
            let run = || {
                let mut work = vec![Complex64::default(); 4 * fft.half_spectrum_len(n)];
                let mut out = vec![[0.0; 4]; n * n * n];
                fft.convolve_corner(&rho, n, &kernels, &mut work, &mut out, |o, f, v| o[f] = v);
                out
            };
            let out = run();
            let idx = |i: usize, j: usize, l: usize| (i * n + j) * n + l;
            for (f, &odd) in odd.iter().enumerate() {
                for x in [[0, 0, 0], [1, 2, 3], [3, 3, 0]] {
                    let mut want = 0.0;
                    for i in 0..n {
                        for j in 0..n {
                            for l in 0..n {
                                let d = [x[0] + m - i, x[1] + m - j, x[2] + m - l]
                                    .map(|o| signed(o % m));
                                want += rho[idx(i, j, l)] * g(d, odd);
                            }
                        }
                    }
                    let got = out[idx(x[0], x[1], x[2])][f];
                    assert!(
                        (got - want).abs() < 1e-12,
                        "m {m}, {odd:?}: {got} vs {want}"
                    );
                }
            }
            let single = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap();
            let again = single.install(run);
            assert!(out
                .iter()
                .flatten()
                .zip(again.iter().flatten())
                .all(|(a, b)| a.to_bits() == b.to_bits()));
        }
        assert_eq!(good_size(97), 100);
        assert_eq!(good_size(64), 64);
    }
}
