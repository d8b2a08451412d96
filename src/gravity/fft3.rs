//! Three-dimensional complex FFTs on an m^3 array (index (i m + j) m + k) with rustfft, one
//! axis at a time, parallel over pencils. The transform of each pencil is a fixed sequence
//! of operations, so the result does not depend on the thread count.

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
        let mut scratch = Vec::new();
        self.forward_region(data, self.m, &mut scratch);
    }

    /// Inverse transform divided by m^3, so inverse(forward(x)) = x.
    pub fn inverse(&self, data: &mut [Complex64]) {
        let mut scratch = Vec::new();
        self.inverse_region(data, self.m, &mut scratch);
    }

    /// Forward transform of data that is zero outside the corner n^3 (a zero-padded mesh):
    /// the pencils that hold only zeros are skipped.
    /// `scratch` is grown to m^3 on first use and can be kept between calls.
    pub fn forward_region(&self, data: &mut [Complex64], n: usize, scratch: &mut Vec<Complex64>) {
        let m = self.m;
        assert_eq!(data.len(), m * m * m);
        let fft = &self.forward;
        // z: rows j < n of planes i < n
        data.par_chunks_mut(m * m)
            .take(n)
            .for_each(|plane| fft.process(&mut plane[..n * m]));
        // y: planes i < n
        data.par_chunks_mut(m * m).take(n).for_each_init(
            || vec![Complex64::default(); m * m],
            |t, plane| transform_columns(plane, t, m, fft),
        );
        self.x_pass(data, fft, m, scratch);
    }

    /// Inverse transform (divided by m^3) of which only the corner n^3 is wanted: the
    /// pencils that do not reach it are skipped and everything outside it is left undefined.
    pub fn inverse_region(&self, data: &mut [Complex64], n: usize, scratch: &mut Vec<Complex64>) {
        let m = self.m;
        assert_eq!(data.len(), m * m * m);
        let fft = &self.inverse;
        self.x_pass(data, fft, n, scratch);
        data.par_chunks_mut(m * m).take(n).for_each_init(
            || vec![Complex64::default(); m * m],
            |t, plane| transform_columns(plane, t, m, fft),
        );
        let s = 1.0 / (m * m * m) as f64;
        data.par_chunks_mut(m * m).take(n).for_each(|plane| {
            fft.process(&mut plane[..n * m]);
            plane[..n * m].iter_mut().for_each(|v| *v *= s);
        });
    }

    /// Transform every x pencil; write back the planes i < keep.
    fn x_pass(
        &self,
        data: &mut [Complex64],
        fft: &Arc<dyn Fft<f64>>,
        keep: usize,
        t: &mut Vec<Complex64>,
    ) {
        let m = self.m;
        t.resize(m * m * m, Complex64::default());
        t.par_chunks_mut(m * m).enumerate().for_each(|(j, tj)| {
            for k in 0..m {
                for i in 0..m {
                    tj[k * m + i] = data[(i * m + j) * m + k];
                }
            }
            fft.process(tj);
        });
        data.par_chunks_mut(m * m)
            .take(keep)
            .enumerate()
            .for_each(|(i, plane)| {
                for j in 0..m {
                    for k in 0..m {
                        plane[j * m + k] = t[(j * m + k) * m + i];
                    }
                }
            });
    }
}

/// Transform the columns (fixed k, varying j) of one m x m plane through a transposed copy.
fn transform_columns(
    plane: &mut [Complex64],
    t: &mut [Complex64],
    m: usize,
    fft: &Arc<dyn Fft<f64>>,
) {
    for j in 0..m {
        for k in 0..m {
            t[k * m + j] = plane[j * m + k];
        }
    }
    fft.process(t);
    for j in 0..m {
        for k in 0..m {
            plane[j * m + k] = t[k * m + j];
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
        fft.forward_region(&mut pruned, n, &mut Vec::new());
        for (a, b) in full.iter().zip(&pruned) {
            assert!((a - b).norm() < 1e-12);
        }
        fft.inverse_region(&mut pruned, n, &mut Vec::new());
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
