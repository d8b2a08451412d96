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
        self.transform(data, &self.forward);
    }

    /// Inverse transform divided by m^3, so inverse(forward(x)) = x.
    pub fn inverse(&self, data: &mut [Complex64]) {
        self.transform(data, &self.inverse);
        let s = 1.0 / (self.m * self.m * self.m) as f64;
        data.par_iter_mut().for_each(|v| *v *= s);
    }

    fn transform(&self, data: &mut [Complex64], fft: &Arc<dyn Fft<f64>>) {
        let m = self.m;
        assert_eq!(data.len(), m * m * m);
        // z: contiguous pencils
        data.par_chunks_mut(m * m).for_each(|plane| fft.process(plane));
        // y: within each x-plane, transpose (j,k) -> (k,j), transform, transpose back
        data.par_chunks_mut(m * m).for_each_init(
            || vec![Complex64::default(); m * m],
            |t, plane| {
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
            },
        );
        // x: gather (i) pencils for each (j, k) into a transposed copy, transform, scatter
        let mut t = vec![Complex64::default(); m * m * m];
        t.par_chunks_mut(m * m).enumerate().for_each(|(j, tj)| {
            for k in 0..m {
                for i in 0..m {
                    tj[k * m + i] = data[(i * m + j) * m + k];
                }
            }
            fft.process(tj);
        });
        data.par_chunks_mut(m * m).enumerate().for_each(|(i, plane)| {
            for j in 0..m {
                for k in 0..m {
                    plane[j * m + k] = t[(j * m + k) * m + i];
                }
            }
        });
    }
}

/// Smallest m' >= m whose prime factors are 2, 3 and 5 (fast for rustfft).
pub fn good_size(m: usize) -> usize {
    let mut n = m.max(1);
    loop {
        let mut r = n;
        for p in [2, 3, 5] {
            while r % p == 0 {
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
                        let ph = -2.0 * std::f64::consts::PI * ((a * i + b * j + c * k) as f64) / m as f64;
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
        assert_eq!(good_size(97), 100);
        assert_eq!(good_size(64), 64);
    }
}
