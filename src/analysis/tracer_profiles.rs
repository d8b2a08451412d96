//! Do the tracers follow the gas? (thesis §2.3.1, fig. 2.6). Gas and tracers are binned in
//! radius about the gas centre of mass, in bins of equal gas count beyond r_min (5
//! softening lengths by default); per bin, the ratio of the tracer to the gas number
//! density (each kind's density over its particle mass, normalised by its total count,
//! so 1 where the tracers are distributed like the gas) and the mean radial velocity of
//! each kind. A lattice-built sphere puts its particles on discrete shells, so at t = 0
//! the ratio already scatters bin to bin; compare with the initial snapshot's figure.

use super::profiles::gas_centre;
use crate::particles::{Kind, Particles};
use crate::{Error, Result};

#[derive(Clone, Debug)]
pub struct TracerBin {
    pub r_lo: f64,
    pub r_hi: f64,
    pub gas_count: usize,
    pub tracer_count: usize,
    /// (tracers in the bin / all tracers) / (gas in the bin / all gas).
    pub density_ratio: f64,
    pub v_r_gas: f64,
    pub v_r_tracer: f64,
}

#[derive(Clone, Debug)]
pub struct TracerSummary {
    pub bins: usize,
    /// Mean and largest |density_ratio - 1|.
    pub mean_density_error: f64,
    pub max_density_error: f64,
    /// Mean |v_r,tracer - v_r,gas| over the bins holding tracers, and that over
    /// max |v_r,gas|.
    pub mean_v_r_error: f64,
    pub relative_v_r_error: f64,
}

/// `n_bins` bins of equal gas count between r_min and the outermost gas particle.
pub fn tracer_bins(p: &Particles, n_bins: usize, r_min: f64) -> Result<Vec<TracerBin>> {
    let c = gas_centre(p);
    let radial = |k: Kind| -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = p
            .indices_of(k)
            .into_iter()
            .map(|i| {
                let d = p.pos[i] - c;
                let r = d.length();
                (r, if r > 0.0 { p.vel[i].dot(d) / r } else { 0.0 })
            })
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    let (gas, tracers) = (radial(Kind::Gas), radial(Kind::Tracer));
    if tracers.is_empty() || gas.is_empty() || n_bins == 0 {
        return Err(Error::Invalid(format!(
            "tracer profiles need gas and tracers in the snapshot, and at least one bin \
             (it holds {} gas and {} tracer particles; {n_bins} bins asked)",
            gas.len(),
            tracers.len()
        )));
    }
    let (n_gas, n_tr) = (gas.len() as f64, tracers.len() as f64);
    let outer: Vec<f64> = gas.iter().map(|x| x.0).filter(|&r| r > r_min).collect();
    if outer.len() < n_bins {
        return Err(Error::Invalid(format!(
            "only {} gas particles lie beyond r_min = {r_min}, fewer than the {n_bins} bins",
            outer.len()
        )));
    }
    let mut bins = Vec::with_capacity(n_bins);
    for b in 0..n_bins {
        let (lo_k, hi_k) = (b * outer.len() / n_bins, (b + 1) * outer.len() / n_bins);
        let r_lo = if b == 0 { r_min } else { outer[lo_k] };
        let r_hi = if b + 1 == n_bins {
            f64::INFINITY
        } else {
            outer[hi_k]
        };
        let inside = |v: &[(f64, f64)]| -> (usize, f64) {
            let s: Vec<f64> = v
                .iter()
                .filter(|x| x.0 >= r_lo && x.0 < r_hi)
                .map(|x| x.1)
                .collect();
            let mean = if s.is_empty() {
                0.0
            } else {
                s.iter().sum::<f64>() / s.len() as f64
            };
            (s.len(), mean)
        };
        let (ng, vg) = inside(&gas);
        let (nt, vt) = inside(&tracers);
        bins.push(TracerBin {
            r_lo,
            r_hi,
            gas_count: ng,
            tracer_count: nt,
            density_ratio: (nt as f64 / n_tr) / (ng as f64 / n_gas),
            v_r_gas: vg,
            v_r_tracer: vt,
        });
    }
    Ok(bins)
}

pub fn summarise(bins: &[TracerBin]) -> TracerSummary {
    let n = bins.len().max(1) as f64;
    let derr: Vec<f64> = bins.iter().map(|b| (b.density_ratio - 1.0).abs()).collect();
    let verr: Vec<f64> = bins
        .iter()
        .filter(|b| b.tracer_count > 0)
        .map(|b| (b.v_r_tracer - b.v_r_gas).abs())
        .collect();
    let v_scale = bins.iter().map(|b| b.v_r_gas.abs()).fold(0.0, f64::max);
    let mean_v = verr.iter().sum::<f64>() / verr.len().max(1) as f64;
    TracerSummary {
        bins: bins.len(),
        mean_density_error: derr.iter().sum::<f64>() / n,
        max_density_error: derr.iter().copied().fold(0.0, f64::max),
        mean_v_r_error: mean_v,
        relative_v_r_error: if v_scale > 0.0 { mean_v / v_scale } else { 0.0 },
    }
}

/// Tracer against gas profiles of a snapshot (`galmix compare tracers`): the bins and
/// their summary beyond `r_min`.
pub struct TracerComparison {
    pub r_min: f64,
    pub bins: Vec<TracerBin>,
    pub summary: TracerSummary,
}

impl TracerComparison {
    /// `n_bins` bins of equal gas count beyond `r_min` (see [`tracer_bins`]).
    pub fn new(p: &Particles, n_bins: usize, r_min: f64) -> Result<TracerComparison> {
        let bins = tracer_bins(p, n_bins, r_min)?;
        let summary = summarise(&bins);
        Ok(TracerComparison {
            r_min,
            bins,
            summary,
        })
    }
}

impl std::fmt::Display for TracerComparison {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "# r_lo r_hi gas tracers density_ratio v_r_gas v_r_tracer"
        )?;
        for bin in &self.bins {
            writeln!(
                f,
                "{:.5} {:.5} {:6} {:6} {:.4} {:+.4} {:+.4}",
                bin.r_lo,
                bin.r_hi,
                bin.gas_count,
                bin.tracer_count,
                bin.density_ratio,
                bin.v_r_gas,
                bin.v_r_tracer
            )?;
        }
        let s = &self.summary;
        writeln!(
            f,
            "{} bins beyond r = {}: tracer/gas density ratio mean |1 - ratio| = {:.4}, max {:.4}; \
             mean |v_r,tracer - v_r,gas| = {:.4} ({:.4} of max |v_r,gas|)",
            s.bins,
            self.r_min,
            s.mean_density_error,
            s.max_density_error,
            s.mean_v_r_error,
            s.relative_v_r_error
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    /// Tracers placed exactly on the gas (same positions, same velocities) give ratio 1
    /// and no velocity difference; a tracer set squeezed inwards does not.
    #[test]
    fn identical_sets_agree_and_displaced_ones_do_not() {
        let mut p = Particles::default();
        let mut s = 3u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut pts = Vec::new();
        while pts.len() < 3000 {
            let x = DVec3::new(rnd(), rnd(), rnd()) * 2.0 - 1.0;
            if x.length() < 1.0 {
                pts.push(x);
            }
        }
        for (k, &x) in pts.iter().enumerate() {
            p.push(k as u64, Kind::Gas, 1.0, x, -x, 1.0);
        }
        for (k, &x) in pts.iter().enumerate() {
            p.push(10_000 + k as u64, Kind::Tracer, 1e-3, x, -x, 1.0);
        }
        let same = summarise(&tracer_bins(&p, 30, 0.05).unwrap());
        assert!(
            same.max_density_error < 1e-12 && same.mean_v_r_error < 1e-12,
            "{same:?}"
        );
        let n = p.len();
        for i in 3000..n {
            p.pos[i] *= 0.8;
        }
        let squeezed = summarise(&tracer_bins(&p, 30, 0.05).unwrap());
        assert!(squeezed.max_density_error > 0.5, "{squeezed:?}");
    }
}
