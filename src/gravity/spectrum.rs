//! The spectra of the mesh kernels, held by symmetry: a real kernel g(d) on a periodic
//! m^3 mesh that is even in every axis but at most one, where it is odd, has a transform
//! G(k) = c(k) V(|k|), with V real on the non-negative frequencies 0..=m/2 per axis and
//! c = 1 (even) or i sgn(k_odd) (odd). Every force component of an isotropic kernel,
//! g_x = -d_x f(|d|), is odd in its own axis only, and its potential even in all, so each
//! spectrum is (m/2 + 1)^3 reals: an eighth of the m^3 complex values a complex transform
//! would hold, a quarter of a real-to-complex half spectrum.
//!
//! The transforms between real-space samples and V are taken one axis at a time, each line
//! through `realfft`: a real line that is even (odd) has a real (imaginary) transform, so
//! the cosine (sine) transform is the real (imaginary) part of the line's real-to-complex
//! transform. The results do not depend on the thread count: every line is transformed
//! by the same sequence of operations.

use rayon::prelude::*;
use realfft::RealFftPlanner;
use std::f64::consts::PI;

/// Frequencies (or offsets) per axis of a symmetric spectrum on an m-point axis: 0..=m/2.
pub fn half_len(m: usize) -> usize {
    m / 2 + 1
}

/// The non-negative image |o| of index o on an m-point periodic axis.
pub fn fold(o: usize, m: usize) -> usize {
    o.min(m - o)
}

/// The sign of index o as a signed frequency, (-m/2, m/2]: +1 up to m/2, -1 beyond.
pub fn sign(o: usize, m: usize) -> f64 {
    if 2 * o <= m {
        1.0
    } else {
        -1.0
    }
}

/// A real kernel's transform on an m^3 mesh by its symmetry (module doc): G(k) = c(k) V.
#[derive(Clone, Debug)]
pub struct SymmetricSpectrum {
    pub m: usize,
    /// The axis (0: i, 1: j, 2: l) in which the kernel is odd; none if even in all.
    pub odd: Option<usize>,
    /// V at the folded frequencies (a, b, c), index (a h + b) h + c, h = m/2 + 1.
    pub values: Vec<f64>,
}

impl SymmetricSpectrum {
    /// The spectrum of real samples given at the non-negative offsets (index as `values`):
    /// g at a negative offset is its mirror's, times -1 in the odd axis. An odd kernel's
    /// samples at offset m/2 of its odd axis (even m) are taken as zero, the only value an
    /// odd periodic function can have there.
    pub fn from_samples(m: usize, odd: Option<usize>, mut samples: Vec<f64>) -> SymmetricSpectrum {
        let h = half_len(m);
        assert_eq!(samples.len(), h * h * h);
        let mut planner = RealFftPlanner::<f64>::new();
        let r2c = planner.plan_fft_forward(m);
        let mut dims = [h, h, h];
        for axis in 0..3 {
            let is_odd = odd == Some(axis);
            samples = along_axis(&samples, &mut dims, axis, h, |line, out| {
                let mut full: Vec<f64> = (0..m)
                    .map(|o| {
                        let s = if is_odd { sign(o, m) } else { 1.0 };
                        if is_odd && 2 * o == m {
                            0.0
                        } else {
                            s * line[fold(o, m)]
                        }
                    })
                    .collect();
                let mut spec = r2c.make_output_vec();
                r2c.process(&mut full, &mut spec)
                    .expect("line lengths are the plan's");
                for (v, c) in out.iter_mut().zip(&spec) {
                    *v = if is_odd { c.im } else { c.re };
                }
            });
        }
        SymmetricSpectrum {
            m,
            odd,
            values: samples,
        }
    }

    /// The inverse transform (with its 1/m^3) at the offsets 0..=reach per axis, index
    /// (a (reach + 1) + b) (reach + 1) + c; a negative offset's value is its mirror's,
    /// times -1 in the odd axis. A partial sum per axis: reach + 1 outputs of m terms.
    pub fn near_origin(&self, reach: usize) -> Vec<f64> {
        let m = self.m;
        let h = half_len(m);
        let q = reach + 1;
        let mut dims = [h, h, h];
        let mut values = self.values.clone();
        // theta = 2 pi (k d mod m) / m takes only m values: their sines and cosines once,
        // not once per term of every line (each the value the term would compute)
        let theta = |o: usize| 2.0 * PI * o as f64 / m as f64;
        let cos: Vec<f64> = (0..m).map(|o| theta(o).cos()).collect();
        let sin: Vec<f64> = (0..m).map(|o| theta(o).sin()).collect();
        for axis in 0..3 {
            let is_odd = self.odd == Some(axis);
            values = along_axis(&values, &mut dims, axis, q, |line, out| {
                for (d, v) in out.iter_mut().enumerate() {
                    // G = i sgn V in the odd axis: sum_k G e^{i theta} = -sum_k sgn V sin theta
                    *v = (0..m)
                        .map(|k| {
                            let o = k * d % m;
                            let vk = line[fold(k, m)];
                            if is_odd {
                                -sign(k, m) * vk * sin[o]
                            } else {
                                vk * cos[o]
                            }
                        })
                        .sum::<f64>()
                        / m as f64;
                }
            });
        }
        values
    }

    /// Multiply by a separable real factor w_a w_b w_c of the folded frequencies.
    pub fn scale_separable(&mut self, w: &[f64]) {
        let h = half_len(self.m);
        assert_eq!(w.len(), h);
        self.values
            .par_chunks_mut(h * h)
            .enumerate()
            .for_each(|(a, plane)| {
                for (bc, v) in plane.iter_mut().enumerate() {
                    *v *= w[a] * w[bc / h] * w[bc % h];
                }
            });
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.values.len() * std::mem::size_of::<f64>()
    }
}

/// Map every line along `axis` of a 3D array of shape `dims` (row-major) through `f`,
/// which writes `len` outputs per line; `dims[axis]` becomes `len`. Lines in parallel.
fn along_axis(
    data: &[f64],
    dims: &mut [usize; 3],
    axis: usize,
    len: usize,
    f: impl Fn(&[f64], &mut [f64]) + Sync,
) -> Vec<f64> {
    let old = *dims;
    let mut new = old;
    new[axis] = len;
    let stride = |d: &[usize; 3], a: usize| d[a + 1..].iter().product::<usize>();
    let (so, sn) = (stride(&old, axis), stride(&new, axis));
    // the other two axes, outer first, name each line
    let others: Vec<usize> = (0..3).filter(|&a| a != axis).collect();
    let lines = old[others[0]] * old[others[1]];
    let results: Vec<Vec<f64>> = (0..lines)
        .into_par_iter()
        .map(|line| {
            let (p, r) = (line / old[others[1]], line % old[others[1]]);
            let base = p * stride(&old, others[0]) + r * stride(&old, others[1]);
            let input: Vec<f64> = (0..old[axis]).map(|t| data[base + t * so]).collect();
            let mut out = vec![0.0; len];
            f(&input, &mut out);
            out
        })
        .collect();
    let mut result = vec![0.0; new.iter().product()];
    for (line, out) in results.iter().enumerate() {
        let (p, r) = (line / old[others[1]], line % old[others[1]]);
        let base = p * stride(&new, others[0]) + r * stride(&new, others[1]);
        for (t, v) in out.iter().enumerate() {
            result[base + t * sn] = *v;
        }
    }
    *dims = new;
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A kernel odd in `odd`, even in the others, at the signed offset d.
    fn sample(d: [i64; 3], odd: Option<usize>) -> f64 {
        let r2 = (d[0] * d[0] + 2 * d[1] * d[1] + 3 * d[2] * d[2]) as f64;
        let g = (-0.1 * r2).exp();
        match odd {
            Some(a) => d[a] as f64 * g,
            None => g,
        }
    }

    /// The naive DFT of the full real-space kernel matches c(k) V, and the near-origin
    /// inverse gives the samples back, for an even and an odd mesh size.
    #[test]
    fn matches_naive_dft_and_inverts() {
        for m in [6usize, 7] {
            let h = half_len(m);
            let signed = |o: usize| {
                if 2 * o <= m {
                    o as i64
                } else {
                    o as i64 - m as i64
                }
            };
            for odd in [None, Some(0), Some(1), Some(2)] {
                let zero_nyquist = |d: [i64; 3]| match odd {
                    Some(a) => 2 * d[a].unsigned_abs() as usize == m,
                    None => false,
                };
                let g = |d: [i64; 3]| if zero_nyquist(d) { 0.0 } else { sample(d, odd) };
                let mut samples = vec![0.0; h * h * h];
                for a in 0..h {
                    for b in 0..h {
                        for c in 0..h {
                            samples[(a * h + b) * h + c] = g([a as i64, b as i64, c as i64]);
                        }
                    }
                }
                let s = SymmetricSpectrum::from_samples(m, odd, samples.clone());
                for k in [[0, 0, 0], [1, 2, 3], [m - 1, 0, 2], [2, m - 2, m - 1]] {
                    let (mut re, mut im) = (0.0, 0.0);
                    for i in 0..m {
                        for j in 0..m {
                            for l in 0..m {
                                let d = [signed(i), signed(j), signed(l)];
                                let ph = -2.0 * PI * ((k[0] * i + k[1] * j + k[2] * l) % m) as f64
                                    / m as f64;
                                re += g(d) * ph.cos();
                                im += g(d) * ph.sin();
                            }
                        }
                    }
                    let v = s.values[(fold(k[0], m) * h + fold(k[1], m)) * h + fold(k[2], m)];
                    let (want_re, want_im) = match odd {
                        None => (v, 0.0),
                        Some(a) => (0.0, sign(k[a], m) * v),
                    };
                    assert!((re - want_re).abs() < 1e-12 && (im - want_im).abs() < 1e-12);
                }
                let near = s.near_origin(2);
                for a in 0..3 {
                    for b in 0..3 {
                        for c in 0..3 {
                            let want = samples[(a * h + b) * h + c];
                            assert!((near[(a * 3 + b) * 3 + c] - want).abs() < 1e-13);
                        }
                    }
                }
            }
        }
    }
}
