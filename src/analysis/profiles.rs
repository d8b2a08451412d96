//! Radial profiles of the gas about the centre of mass, and the Evrard comparison: the
//! particles are binned in log radius, each bin's mean log10 density (the SPH densities)
//! and mean radial velocity are set against the reference solution interpolated at the
//! bin's mean radius.

use crate::particles::{Kind, Particles};
use crate::{Error, Result};
use glam::DVec3;
use std::path::Path;

/// A reference profile: radius, density, entropy P/rho^gamma, radial velocity.
pub struct Reference {
    pub radius: Vec<f64>,
    pub density: Vec<f64>,
    pub entropy: Vec<f64>,
    pub v_r: Vec<f64>,
}

impl Reference {
    pub fn read(path: &Path) -> Result<Reference> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let mut r = Reference {
            radius: vec![],
            density: vec![],
            entropy: vec![],
            v_r: vec![],
        };
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let v: Vec<f64> = line
                .split_whitespace()
                .map(|s| s.parse::<f64>())
                .collect::<std::result::Result<_, _>>()
                .map_err(|_| {
                    Error::format(path, format!("line {}: expected four numbers", n + 1))
                })?;
            if v.len() != 4 {
                return Err(Error::format(
                    path,
                    format!("line {}: expected four columns", n + 1),
                ));
            }
            r.radius.push(v[0]);
            r.density.push(v[1]);
            r.entropy.push(v[2]);
            r.v_r.push(v[3]);
        }
        if r.radius.len() < 2 || r.radius.windows(2).any(|w| w[1] <= w[0]) {
            return Err(Error::format(
                path,
                "radii must increase, with at least two rows",
            ));
        }
        Ok(r)
    }

    /// Linear interpolation of a column at radius r (clamped at the ends).
    pub fn at(&self, column: &[f64], r: f64) -> f64 {
        let k = self.radius.partition_point(|&x| x < r);
        if k == 0 {
            return column[0];
        }
        if k >= self.radius.len() {
            return *column.last().unwrap();
        }
        let (r0, r1) = (self.radius[k - 1], self.radius[k]);
        let t = (r - r0) / (r1 - r0);
        column[k - 1] * (1.0 - t) + column[k] * t
    }
}

/// One radial bin.
#[derive(Clone, Debug)]
pub struct Bin {
    pub radius: f64,
    pub count: usize,
    pub log_density: f64,
    pub v_r: f64,
}

/// Gas centre of mass.
pub fn gas_centre(p: &Particles) -> DVec3 {
    let mut c = DVec3::ZERO;
    let mut m = 0.0;
    for i in p.indices_of(Kind::Gas) {
        c += p.pos[i] * p.mass[i];
        m += p.mass[i];
    }
    c / m
}

/// Log-spaced bins between r_min and r_max of the gas's SPH density and radial velocity.
pub fn radial_bins(p: &Particles, r_min: f64, r_max: f64, n_bins: usize) -> Vec<Bin> {
    let c = gas_centre(p);
    let mut acc = vec![(0.0, 0usize, 0.0, 0.0); n_bins];
    let (l0, l1) = (r_min.ln(), r_max.ln());
    for i in p.indices_of(Kind::Gas) {
        let d = p.pos[i] - c;
        let r = d.length();
        if r <= r_min || r >= r_max || p.density[i] <= 0.0 {
            continue;
        }
        let b = (((r.ln() - l0) / (l1 - l0)) * n_bins as f64) as usize;
        let b = b.min(n_bins - 1);
        let e = &mut acc[b];
        e.0 += r;
        e.1 += 1;
        e.2 += p.density[i].log10();
        e.3 += p.vel[i].dot(d) / r;
    }
    acc.into_iter()
        .filter(|e| e.1 > 0)
        .map(|(r, n, ld, vr)| Bin {
            radius: r / n as f64,
            count: n,
            log_density: ld / n as f64,
            v_r: vr / n as f64,
        })
        .collect()
}

/// Mean |Δ log10 rho| and mean |Δ v_r| over the bins with r_lo < r < r_hi.
pub fn compare(bins: &[Bin], reference: &Reference, r_lo: f64, r_hi: f64) -> (f64, f64, usize) {
    let sel: Vec<&Bin> = bins
        .iter()
        .filter(|b| b.radius > r_lo && b.radius < r_hi)
        .collect();
    let n = sel.len().max(1) as f64;
    let drho = sel
        .iter()
        .map(|b| (b.log_density - reference.at(&reference.density, b.radius).log10()).abs())
        .sum::<f64>()
        / n;
    let dv = sel
        .iter()
        .map(|b| (b.v_r - reference.at(&reference.v_r, b.radius)).abs())
        .sum::<f64>()
        / n;
    (drho, dv, sel.len())
}
