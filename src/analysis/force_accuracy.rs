//! AP3M accelerations against direct summation (the oracle) on a set of particles: rms and
//! 99.9th-percentile relative error, as Couchman, Thomas & Pearce (1995) report them, and
//! the potential energy W = 1/2 sum m phi each gives (the W of the energy log).

use crate::backend::cpu::CpuBackend;
use crate::config::Params;
use crate::domain::Domain;
use crate::gravity::ap3m::{Ap3m, Ap3mStats};
use crate::gravity::direct;
use crate::particles::Particles;

pub struct ForceAccuracy {
    pub n: usize,
    pub rms: f64,
    pub p999: f64,
    pub max: f64,
    /// Mean of (a_ap3m - a_direct) . a_direct / |a_direct|^2: a signed bias (< 0: the
    /// AP3M force is weaker along the true one).
    pub along: f64,
    /// rms relative error of the particles whose pair forces each depth computes.
    pub rms_per_depth: Vec<f64>,
    /// W from the direct potentials and from the AP3M ones.
    pub w_direct: f64,
    pub w_ap3m: f64,
    /// rms of (phi_ap3m - phi_direct) / |mean phi_direct|.
    pub phi_rms: f64,
    pub stats: Ap3mStats,
}

impl std::fmt::Display for ForceAccuracy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{} particles: |a_ap3m - a_direct| / |a_direct|", self.n)?;
        writeln!(
            f,
            "  rms {:.3e}, 99.9th percentile {:.3e}, max {:.3e}",
            self.rms, self.p999, self.max
        )?;
        writeln!(
            f,
            "  mean error along a_direct {:+.2e}; rms per depth {}",
            self.along,
            self.rms_per_depth
                .iter()
                .map(|r| format!("{r:.2e}"))
                .collect::<Vec<_>>()
                .join(", ")
        )?;
        writeln!(
            f,
            "  W direct {:.6e}, AP3M {:.6e} (relative {:+.2e}); rms phi error {:.2e} of |mean phi|",
            self.w_direct,
            self.w_ap3m,
            (self.w_ap3m - self.w_direct) / self.w_direct.abs(),
            self.phi_rms
        )?;
        writeln!(
            f,
            "  meshes per depth {:?}, particles per depth {:?}, {} pairs, {} FFT nodes",
            self.stats.meshes_per_depth,
            self.stats.particles_per_depth,
            self.stats.pp_pairs,
            self.stats.fft_nodes
        )?;
        write!(
            f,
            "  meshes (depth:n(m)xrefine, targets kept/in): {}",
            crate::gravity::ap3m::mesh_summary(&self.stats.meshes)
        )
    }
}

/// Errors of the AP3M solver configured by `params` on the gravitating particles of `p`
/// (isolated boundaries, G = 1: relative errors do not depend on G).
pub fn ap3m_against_direct(params: &Params, p: &Particles) -> ForceAccuracy {
    let idx: Vec<usize> = (0..p.len()).filter(|&i| p.kind[i].gravitates()).collect();
    let pos: Vec<_> = idx.iter().map(|&i| p.pos[i]).collect();
    let mass: Vec<f64> = idx.iter().map(|&i| p.mass[i]).collect();
    let eps = params.gravity.softening;
    let (exact, phi_exact) =
        direct::accelerations(1.0, eps, &direct::Sources::new(&pos, &mass), &pos, &mass);
    let mut ap3m = Ap3m::new(params.gravity.ap3m_config(), eps);
    let (acc, phi) = ap3m
        .accelerations(
            &mut CpuBackend::new(),
            1.0,
            &Domain::isolated(),
            &pos,
            &mass,
            &pos,
            &mass,
        )
        .expect("the CPU backend does not fail");
    let potential_energy =
        |phi: &[f64]| 0.5 * phi.iter().zip(&mass).map(|(f, m)| f * m).sum::<f64>();
    let n = pos.len().max(1) as f64;
    let phi_scale = (phi_exact.iter().sum::<f64>() / n).abs();
    let phi_rms = (phi
        .iter()
        .zip(&phi_exact)
        .map(|(a, e)| (a - e).powi(2))
        .sum::<f64>()
        / n)
        .sqrt()
        / phi_scale;
    let along = acc
        .iter()
        .zip(&exact)
        .map(|(a, e)| (*a - *e).dot(*e) / e.length_squared())
        .sum::<f64>()
        / n;
    let mut rel: Vec<f64> = acc
        .iter()
        .zip(&exact)
        .map(|(a, e)| (*a - *e).length() / e.length())
        .collect();
    let depths = ap3m.stats.particles_per_depth.len();
    let mut sums = vec![(0.0, 0usize); depths];
    for (r, &d) in rel.iter().zip(&ap3m.stats.depth_of) {
        sums[d as usize].0 += r * r;
        sums[d as usize].1 += 1;
    }
    let rms_per_depth = sums
        .iter()
        .map(|&(s, c)| (s / c.max(1) as f64).sqrt())
        .collect();
    let rms = (rel.iter().map(|x| x * x).sum::<f64>() / rel.len().max(1) as f64).sqrt();
    rel.sort_by(|a, b| a.total_cmp(b));
    let at = |q: f64| {
        rel.get(((q * rel.len() as f64) as usize).min(rel.len().saturating_sub(1)))
            .copied()
            .unwrap_or(0.0)
    };
    ForceAccuracy {
        n: pos.len(),
        rms,
        p999: at(0.999),
        max: rel.last().copied().unwrap_or(0.0),
        along,
        rms_per_depth,
        w_direct: potential_energy(&phi_exact),
        w_ap3m: potential_energy(&phi),
        phi_rms,
        stats: ap3m.stats,
    }
}
