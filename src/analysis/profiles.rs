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
        Reference::parse(&text, path)
    }

    /// The rows of a reference table (`#` lines are comments); `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Reference> {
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

/// Log-spaced bins between r_min and r_max of the gas's SPH density and radial velocity
/// (none for `n_bins` = 0).
pub fn radial_bins(p: &Particles, r_min: f64, r_max: f64, n_bins: usize) -> Vec<Bin> {
    if n_bins == 0 {
        return vec![];
    }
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

/// The most bins of `compare evrard` (and of the tracer profiles).
pub const MAX_BINS: usize = 100_000;

/// An Evrard snapshot's gas profile against the reference (`galmix compare evrard`): per
/// bin in log radius over 0.01 < r < 1, the mean log10 density and radial velocity beside
/// the reference's at the bin's radius, then the mean differences over 0.2 < r < 0.7
/// (between the shock and the core) and over all bins.
pub struct EvrardComparison {
    pub bins: Vec<Bin>,
    /// log10 of the reference density and the reference v_r at each bin's radius.
    pub reference: Vec<(f64, f64)>,
    /// (r_lo, r_hi, mean |Δ log10 rho|, mean |Δ v_r|, bins) per range.
    pub ranges: Vec<(f64, f64, f64, f64, usize)>,
}

impl EvrardComparison {
    /// The comparison in `n_bins` bins (1 to [`MAX_BINS`]) of a snapshot holding gas.
    pub fn new(p: &Particles, reference: &Reference, n_bins: usize) -> Result<EvrardComparison> {
        if !(1..=MAX_BINS).contains(&n_bins) {
            return Err(Error::Invalid(format!(
                "{n_bins} bins: give 1 to {MAX_BINS}"
            )));
        }
        if p.count(Kind::Gas) == 0 {
            return Err(Error::Invalid(
                "the snapshot holds no gas particles to bin".into(),
            ));
        }
        let bins = radial_bins(p, 0.01, 1.0, n_bins);
        let at_bins = bins
            .iter()
            .map(|b| {
                (
                    reference.at(&reference.density, b.radius).log10(),
                    reference.at(&reference.v_r, b.radius),
                )
            })
            .collect();
        let ranges = [(0.2, 0.7), (0.01, 1.0)]
            .into_iter()
            .map(|(lo, hi)| {
                let (drho, dv, n) = compare(&bins, reference, lo, hi);
                (lo, hi, drho, dv, n)
            })
            .collect();
        Ok(EvrardComparison {
            bins,
            reference: at_bins,
            ranges,
        })
    }
}

impl std::fmt::Display for EvrardComparison {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "# radius count log10_rho log10_rho_ref v_r v_r_ref")?;
        for (bin, (log_rho_ref, v_r_ref)) in self.bins.iter().zip(&self.reference) {
            writeln!(
                f,
                "{:.5} {:6} {:+.4} {:+.4} {:+.4} {:+.4}",
                bin.radius, bin.count, bin.log_density, log_rho_ref, bin.v_r, v_r_ref
            )?;
        }
        for &(lo, hi, drho, dv, n) in &self.ranges {
            writeln!(
                f,
                "{lo} < r < {hi}: mean |dlog10 rho| = {drho:.4}, mean |dv_r| = {dv:.4} ({n} bins)"
            )?;
        }
        Ok(())
    }
}
