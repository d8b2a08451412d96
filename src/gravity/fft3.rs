//! Three-dimensional complex FFTs on an m^3 array (index (i m + j) m + k) with rustfft, one
//! axis at a time, parallel over pencils, and the zero-padded convolution the mesh solver
//! needs, with the pencils that hold only zeros or are not wanted skipped. The strided axes
//! are transformed BLOCK adjacent lines at a time through a buffer that stays in cache.
//! The transform of each pencil is a fixed sequence of operations, so the result does not
//! depend on the thread count.

use rayon::prelude::*;
use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

pub struct Fft3 {
    pub m: usize,
    forward: Arc<dyn Fft<f64>>,
    inverse: Arc<dyn Fft<f64>>,
}

impl Fft3 {
    pub fn new(m: usize) -> Fft3 {
        let mut planner = FftPlanner::new();
        Fft3 {
            m,
            forward: planner.plan_fft_forward(m),
            inverse: planner.plan_fft_inverse(m),
        }
    }

    /// Forward transform, e^{-2 pi i j k / m} in each axis, unnormalised.
    pub fn forward(&self, data: &mut [Complex64]) {
        self.forward_region(data, self.m);
    }

    /// Inverse transform divided by m^3, so inverse(forward(x)) = x.
    pub fn inverse(&self, data: &mut [Complex64]) {
        self.inverse_region(data, self.m);
    }

    /// Forward transform of data that is zero outside the corner n^3 (a zero-padded mesh):
    /// the pencils that hold only zeros are skipped and the zeros are not read.
    pub fn forward_region(&self, data: &mut [Complex64], n: usize) {
        let m = self.m;
        assert_eq!(data.len(), m * m * m);
        let fft = &self.forward;
        forward_zy(data, fft, m, n);
        // x: every (j, k) line, whose entries i >= n are zero
        x_pass(data, fft, m, n, m);
    }

    /// Inverse transform (divided by m^3) of which only the corner n^3 is wanted: the
    /// pencils that do not reach it are skipped and everything outside it is left undefined.
    pub fn inverse_region(&self, data: &mut [Complex64], n: usize) {
        let m = self.m;
        assert_eq!(data.len(), m * m * m);
        let fft = &self.inverse;
        x_pass(data, fft, m, m, n);
        inverse_yz(data, fft, m, n, 1.0 / (m * m * m) as f64);
    }

    /// Two convolutions of one zero-padded mesh: `a` holds the input in the rows (i, j < n)
    /// (each a full row of m, zero beyond n; nothing else is read) and is overwritten by
    /// its convolution with kernel A; `b` receives the convolution with kernel B. Both are
    /// defined on the corner n^3 only. The kernels are spectra in line order
    /// ([`Fft3::line_order`]) with the 1/m^3 of the inverse folded in. The x axis is done
    /// in one sweep: forward, the two products, and both inverses per block of lines.
    pub fn convolve_pair(
        &self,
        a: &mut [Complex64],
        b: &mut [Complex64],
        ka: &[Complex64],
        kb: &[Complex64],
        n: usize,
    ) {
        let m = self.m;
        let len = m * m * m;
        assert!(a.len() == len && b.len() == len && ka.len() == len && kb.len() == len);
        let (fwd, inv) = (&self.forward, &self.inverse);
        forward_zy(a, fwd, m, n);
        let plane = m * m;
        let (pa, pb) = (Shared(a.as_mut_ptr()), Shared(b.as_mut_ptr()));
        (0..plane.div_ceil(BLOCK)).into_par_iter().for_each_init(
            || vec![Complex64::default(); 2 * BLOCK * m],
            |buf, block| {
                let c0 = block * BLOCK;
                let lines = BLOCK.min(plane - c0);
                let (ba, bb) = buf.split_at_mut(BLOCK * m);
                let (ba, bb) = (&mut ba[..lines * m], &mut bb[..lines * m]);
                ba.fill(Complex64::default());
                // SAFETY: as in `x_pass`, this block alone owns the entries
                // i * m^2 + c0 + l (l < lines) of `a` and of `b`.
                unsafe { pa.gather(ba, m, c0, lines, n) };
                fwd.process(ba);
                let (la, lb) = (&ka[c0 * m..(c0 + lines) * m], &kb[c0 * m..(c0 + lines) * m]);
                for ((x, y), (ga, gb)) in ba.iter_mut().zip(bb.iter_mut()).zip(la.iter().zip(lb)) {
                    *y = *x * gb;
                    *x *= ga;
                }
                inv.process(ba);
                inv.process(bb);
                unsafe {
                    pa.scatter(ba, m, c0, lines, n);
                    pb.scatter(bb, m, c0, lines, n);
                }
            },
        );
        for data in [a, b] {
            inverse_yz(data, inv, m, n, 1.0);
        }
    }

    /// A spectrum rearranged so that each x line (fixed j, k) is contiguous, the order
    /// [`Fft3::convolve_pair`] reads its kernels in: entry ((j m + k) m + i).
    pub fn line_order(&self, spectrum: &[Complex64]) -> Vec<Complex64> {
        let m = self.m;
        let mut out = vec![Complex64::default(); m * m * m];
        out.par_chunks_mut(m).enumerate().for_each(|(jk, line)| {
            for (i, v) in line.iter_mut().enumerate() {
                *v = spectrum[i * m * m + jk];
            }
        });
        out
    }
}

/// Lines transformed together in a strided pass: their entries at one position are
/// adjacent in memory, so each gather and scatter moves whole cache lines, and the
/// block's buffer stays in the L1 cache.
const BLOCK: usize = 16;

/// The first two stages of a forward transform of data zero outside the corner n^3:
/// z on the rows (i, j < n), then y on the planes i < n, whose rows j >= n are zero.
fn forward_zy(data: &mut [Complex64], fft: &Arc<dyn Fft<f64>>, m: usize, n: usize) {
    data.par_chunks_mut(m * m)
        .take(n)
        .for_each(|plane| fft.process(&mut plane[..n * m]));
    y_pass(data, fft, m, n, n, m);
}

/// The last two stages of an inverse transform wanted on the corner n^3 only: y on the
/// planes i < n, then z on the rows (i, j < n), scaled by `scale`.
fn inverse_yz(data: &mut [Complex64], fft: &Arc<dyn Fft<f64>>, m: usize, n: usize, scale: f64) {
    y_pass(data, fft, m, n, m, n);
    data.par_chunks_mut(m * m).take(n).for_each(|plane| {
        fft.process(&mut plane[..n * m]);
        if scale != 1.0 {
            plane[..n * m].iter_mut().for_each(|v| *v *= scale);
        }
    });
}

/// The y axis of the planes i < `planes`: the columns (fixed k) of each plane, BLOCK
/// adjacent columns at a time. Entries j >= `rows_in` are taken as zero; only j <
/// `rows_out` are written back.
fn y_pass(
    data: &mut [Complex64],
    fft: &Arc<dyn Fft<f64>>,
    m: usize,
    planes: usize,
    rows_in: usize,
    rows_out: usize,
) {
    data.par_chunks_mut(m * m).take(planes).for_each_init(
        || vec![Complex64::default(); BLOCK * m],
        |buf, plane| {
            for k0 in (0..m).step_by(BLOCK) {
                let lines = BLOCK.min(m - k0);
                let buf = &mut buf[..lines * m];
                buf.fill(Complex64::default());
                for j in 0..rows_in {
                    for b in 0..lines {
                        buf[b * m + j] = plane[j * m + k0 + b];
                    }
                }
                fft.process(buf);
                for j in 0..rows_out {
                    for b in 0..lines {
                        plane[j * m + k0 + b] = buf[b * m + j];
                    }
                }
            }
        },
    );
}

/// The array's base address, shared by tasks that touch disjoint entries.
#[derive(Clone, Copy)]
struct Shared(*mut Complex64);
// SAFETY: only used by `x_pass` and `convolve_pair`, whose tasks read and write disjoint
// sets of entries.
unsafe impl Send for Shared {}
unsafe impl Sync for Shared {}

impl Shared {
    /// Copy the `lines` x lines starting at (j, k) offset c0, entries i < rows, into
    /// `buf` as contiguous lines of m (line l at l m). Through `&self`, so closures capture
    /// the whole (Sync) wrapper, not the raw field.
    ///
    /// # Safety
    /// The entries i m^2 + c0 + l (i < rows, l < lines) lie in the array and no other
    /// task touches them meanwhile.
    unsafe fn gather(&self, buf: &mut [Complex64], m: usize, c0: usize, lines: usize, rows: usize) {
        for i in 0..rows {
            let row = self.0.add(i * m * m + c0);
            for l in 0..lines {
                buf[l * m + i] = *row.add(l);
            }
        }
    }

    /// The inverse of [`Shared::gather`]: write entries i < rows of the lines back.
    ///
    /// # Safety
    /// As for [`Shared::gather`].
    unsafe fn scatter(&self, buf: &[Complex64], m: usize, c0: usize, lines: usize, rows: usize) {
        for i in 0..rows {
            let row = self.0.add(i * m * m + c0);
            for l in 0..lines {
                *row.add(l) = buf[l * m + i];
            }
        }
    }
}

/// The x axis: every line of fixed (j, k), BLOCK lines adjacent in (j, k) at a time.
/// Entries i >= `rows_in` are taken as zero; only i < `rows_out` are written back.
fn x_pass(
    data: &mut [Complex64],
    fft: &Arc<dyn Fft<f64>>,
    m: usize,
    rows_in: usize,
    rows_out: usize,
) {
    let plane = m * m;
    assert_eq!(data.len(), plane * m);
    let base = Shared(data.as_mut_ptr());
    (0..plane.div_ceil(BLOCK)).into_par_iter().for_each_init(
        || vec![Complex64::default(); BLOCK * m],
        |buf, block| {
            let c0 = block * BLOCK;
            let lines = BLOCK.min(plane - c0);
            let buf = &mut buf[..lines * m];
            buf.fill(Complex64::default());
            // SAFETY: block `block` owns the entries i * m^2 + c0 + b (b < lines) for all i,
            // which no other block touches, and all lie within `data` (c0 + b < m^2,
            // i < m); `data` itself is not used while the tasks run.
            unsafe { base.gather(buf, m, c0, lines, rows_in) };
            fft.process(buf);
            unsafe { base.scatter(buf, m, c0, lines, rows_out) };
        },
    );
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

    #[test]
    fn matches_naive_dft_and_round_trips() {
        let m = 6;
        let data: Vec<Complex64> = (0..m * m * m)
            .map(|i| Complex64::new((i as f64 * 0.37).sin(), (i as f64 * 0.11).cos()))
            .collect();
        let mut f = data.clone();
        let fft = Fft3::new(m);
        fft.forward(&mut f);
        let idx = |i: usize, j: usize, k: usize| (i * m + j) * m + k;
        for (a, b, c) in [(0, 0, 0), (1, 2, 3), (5, 0, 4)] {
            let mut s = Complex64::default();
            for i in 0..m {
                for j in 0..m {
                    for k in 0..m {
                        let ph = -2.0 * std::f64::consts::PI * ((a * i + b * j + c * k) as f64)
                            / m as f64;
                        s += data[idx(i, j, k)] * Complex64::from_polar(1.0, ph);
                    }
                }
            }
            assert!((s - f[idx(a, b, c)]).norm() < 1e-10);
        }
        fft.inverse(&mut f);
        for (x, y) in f.iter().zip(&data) {
            assert!((x - y).norm() < 1e-12);
        }
        // pruned transforms agree with the full ones where they are defined
        let n = 3;
        let mut padded = vec![Complex64::default(); m * m * m];
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    padded[idx(i, j, k)] = data[idx(i, j, k)];
                }
            }
        }
        let mut full = padded.clone();
        fft.forward(&mut full);
        let mut pruned = padded.clone();
        fft.forward_region(&mut pruned, n);
        for (a, b) in full.iter().zip(&pruned) {
            assert!((a - b).norm() < 1e-12);
        }
        fft.inverse_region(&mut pruned, n);
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    assert!((pruned[idx(i, j, k)] - padded[idx(i, j, k)]).norm() < 1e-12);
                }
            }
        }
        assert_eq!(good_size(97), 100);
        assert_eq!(good_size(64), 64);
    }
}
