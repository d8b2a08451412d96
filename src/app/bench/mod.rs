//! Benchmarks behind `galmix bench`: the AP3M force evaluation alone (`gravity`) and the
//! whole solution cycle on the Evrard sphere (`step`). Inputs are deterministic (seeded
//! initial conditions, fixed parameters); only the timings vary from run to run. Each
//! report prints as a table and serialises to JSON.
//!
//! `gravity`: for each N, two distributions of N equal masses (total 1, G = 1):
//! - `uniform`: a uniform random cube of side L = 1 (`ic::uniform::uniform_cube`);
//! - `clustered`: a Plummer sphere of scale radius a = 1, cut at 10 a
//!   (`ic::plummer::plummer_sphere`).
//!
//! The pair softening (S2 scale) is 0.01 of the distribution's scale (0.01 L, 0.01 a); the
//! AP3M parameters are `GravityParams::default()`'s except the base mesh, which follows
//! [`base_mesh_for`]. One evaluation (isolated boundaries, every particle a source and a
//! target) is run first to build and cache the mesh kernels, then the best of `repeat`
//! evaluations is reported.
//!
//! `step` (src/app/bench/step.rs): whole steps per size, distribution and backend, with the
//! time of each phase. `disk` (src/app/bench/disk.rs): a disk preset run to T Myr once per
//! timestep scheme, side by side. `ensemble` (src/app/bench/ensemble.rs): an ensemble's
//! members on one GPU, one at a time against batched.

use crate::config::GravityParams;
use crate::domain::Domain;
use crate::gravity::ap3m::{Ap3m, Ap3mConfig, MeshRecord, PhaseTimes};
use crate::ic::{plummer, uniform};
use crate::particles::{Kind, Particles};
use crate::{Error, Result};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

pub mod disk;
pub mod ensemble;
pub mod memory;
pub mod step;
pub use disk::{disk, DiskOptions, DiskReport, DiskScheme};
pub use ensemble::{ensemble, EnsembleOptions, EnsembleReport};
pub use memory::PeakMemory;
pub use step::{step, StepDistribution, StepOptions, StepReport};

pub use crate::gravity::ap3m::{auto_mesh as base_mesh_for, MAX_BASE_MESH, MIN_BASE_MESH};

/// Description of the base-mesh rule, for the reports.
pub const BASE_MESH_RULE: &str =
    "nearest 2,3,5-smooth integer to 1.4 N^(1/3) (ties to the smaller), clamped to [16, 256]";

/// SWIFT's whole-step speed on its own Evrard example on this machine kind (2 cores), for
/// comparison with `bench step`; how it was measured is in BENCHMARKS.md ("SWIFT on its
/// Evrard example").
pub const SWIFT_REFERENCE: SwiftReference = SwiftReference {
    particle_steps_per_second: 1.0e5,
    n: 10_000,
    threads: 2,
    note: "SWIFT v2026.04-57-g8a8f0d79, ./configure --disable-mpi, \
           examples/HydroTests/EvrardCollapse_3D, steps 1-201",
};

/// Least-squares slope of ln y against ln x: the exponent p of y ∝ x^p. None with fewer
/// than two distinct x or a non-positive value.
pub fn loglog_slope(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() != y.len() || x.iter().chain(y).any(|&v| !(v > 0.0 && v.is_finite())) {
        return None;
    }
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let n = lx.len() as f64;
    let mx = lx.iter().sum::<f64>() / n;
    let my = ly.iter().sum::<f64>() / n;
    let sxx: f64 = lx.iter().map(|a| (a - mx) * (a - mx)).sum();
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    if sxx <= 1e-12 {
        return None;
    }
    Some(sxy / sxx)
}

/// `, --set a b` for a report's heading line; empty without overrides.
pub(crate) fn set_suffix(overrides: &[String]) -> String {
    if overrides.is_empty() {
        String::new()
    } else {
        format!(", --set {}", overrides.join(" "))
    }
}

/// Write a report as pretty-printed JSON.
pub fn write_json<T: Serialize>(path: &Path, report: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(report)
        .map_err(|e| Error::Invalid(format!("serialising the report: {e}")))?;
    std::fs::write(path, text + "\n").map_err(|e| Error::io(path, e))
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SwiftReference {
    pub particle_steps_per_second: f64,
    pub n: usize,
    pub threads: usize,
    pub note: &'static str,
}

// ---------------------------------------------------------------------------------------
// gravity

#[derive(Clone, Debug)]
pub struct GravityOptions {
    pub sizes: Vec<usize>,
    /// Timed evaluations per case (after the warm-up); the best is reported.
    pub repeat: usize,
    /// Seed of both distributions.
    pub seed: u64,
    /// Backend of the mesh assignment and pair forces.
    pub backend: crate::backend::BackendKind,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Distribution {
    Uniform,
    Clustered,
}

impl Distribution {
    pub const ALL: [Distribution; 2] = [Distribution::Uniform, Distribution::Clustered];

    pub fn name(self) -> &'static str {
        match self {
            Distribution::Uniform => "uniform",
            Distribution::Clustered => "clustered",
        }
    }

    /// The particles (total mass 1, G = 1) and the length scale the softening follows.
    pub fn particles(self, n: usize, seed: u64) -> (Particles, f64) {
        match self {
            Distribution::Uniform => (uniform::uniform_cube(n, 1.0, 1.0, seed, Kind::Dark), 1.0),
            Distribution::Clustered => (
                plummer::plummer_sphere(n, 1.0, 1.0, seed, Kind::Dark, 1.0),
                1.0,
            ),
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct GravityCase {
    pub n: usize,
    pub distribution: Distribution,
    pub base_mesh: usize,
    /// S2 scale of the pair force.
    pub softening: f64,
    /// The warm-up evaluation (mesh kernels built), seconds.
    pub first_seconds: f64,
    /// Best of the timed evaluations, seconds.
    pub seconds: f64,
    /// All timed evaluations, seconds.
    pub all_seconds: Vec<f64>,
    pub ns_per_particle: f64,
    pub pp_pairs: u64,
    pub meshes_per_depth: Vec<usize>,
    pub particles_per_depth: Vec<usize>,
    pub fft_nodes: u64,
    /// Seconds per phase in the fastest timed evaluation.
    pub phases: PhaseTimes,
    /// Every mesh of the last evaluation.
    pub meshes: Vec<MeshRecord>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Slope {
    pub distribution: Distribution,
    /// d ln(seconds) / d ln(N), least squares over the sizes (None with fewer than two).
    pub slope: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Ratio {
    pub n: usize,
    pub clustered_over_uniform: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct GravityReport {
    pub threads: usize,
    /// The backend that assigned mass and summed pairs (the adapter, for a GPU).
    pub device: String,
    pub repeat: usize,
    pub seed: u64,
    pub base_mesh_rule: &'static str,
    pub softening_rule: &'static str,
    /// The AP3M configuration (its `mesh` replaced per case by `base_mesh`).
    pub ap3m: Ap3mConfig,
    pub cases: Vec<GravityCase>,
    pub slopes: Vec<Slope>,
    pub ratios: Vec<Ratio>,
    /// The process's peak resident memory at the end.
    pub peak_memory: PeakMemory,
}

/// Time one AP3M force evaluation per size and distribution.
pub fn gravity(opts: &GravityOptions) -> Result<GravityReport> {
    if opts.sizes.is_empty() || opts.sizes.contains(&0) {
        return Err(Error::Invalid(
            "bench gravity: sizes must be one or more N >= 1".into(),
        ));
    }
    let repeat = opts.repeat.max(1);
    let base_config = GravityParams::default().ap3m_config();
    let mut cases = Vec::new();
    let mut device = String::new();
    for &n in &opts.sizes {
        for dist in Distribution::ALL {
            let (case, name) = gravity_case(opts, n, dist, &base_config, repeat)?;
            device = name;
            cases.push(case);
        }
    }
    let slopes = Distribution::ALL
        .iter()
        .map(|&d| {
            let (x, y): (Vec<f64>, Vec<f64>) = cases
                .iter()
                .filter(|c| c.distribution == d)
                .map(|c| (c.n as f64, c.seconds))
                .unzip();
            Slope {
                distribution: d,
                slope: loglog_slope(&x, &y),
            }
        })
        .collect();
    let ratios = gravity_ratios(&opts.sizes, &cases);
    Ok(GravityReport {
        threads: rayon::current_num_threads(),
        device,
        repeat,
        seed: opts.seed,
        base_mesh_rule: BASE_MESH_RULE,
        softening_rule: "S2 scale 0.01 x the distribution's scale (cube side L = 1, Plummer a = 1)",
        ap3m: base_config,
        cases,
        slopes,
        ratios,
        peak_memory: PeakMemory::now(),
    })
}

/// One size and distribution: a warm-up evaluation, then the best of `repeat`; with the
/// name of the backend that ran it.
fn gravity_case(
    opts: &GravityOptions,
    n: usize,
    dist: Distribution,
    base_config: &Ap3mConfig,
    repeat: usize,
) -> Result<(GravityCase, String)> {
    let (p, scale) = dist.particles(n, opts.seed);
    let eps = 0.01 * scale;
    let config = Ap3mConfig {
        mesh: base_mesh_for(n, base_config.mesh_factor),
        ..base_config.clone()
    };
    let mut ap3m = Ap3m::new(config.clone(), eps);
    let (mut backend, note) = crate::backend::open(opts.backend)?;
    if let Some(note) = note {
        log::info!("{note}");
    }
    let device = backend.name();
    let domain = Domain::isolated();
    let mut evaluate = || {
        let t = Instant::now();
        let out = ap3m.accelerations(
            backend.as_mut(),
            1.0,
            &domain,
            &p.pos,
            &p.mass,
            &p.pos,
            &p.mass,
        );
        let s = t.elapsed().as_secs_f64();
        std::hint::black_box(out?);
        Ok::<(f64, PhaseTimes), crate::Error>((s, ap3m.stats.seconds.clone()))
    };
    let (first, _) = evaluate()?;
    let timed = (0..repeat)
        .map(|_| evaluate())
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let all: Vec<f64> = timed.iter().map(|t| t.0).collect();
    let (best, phases) = timed
        .into_iter()
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .expect("at least one timed evaluation");
    let st = &ap3m.stats;
    let case = GravityCase {
        n,
        distribution: dist,
        base_mesh: config.mesh,
        softening: eps,
        first_seconds: first,
        seconds: best,
        all_seconds: all,
        ns_per_particle: best / n as f64 * 1e9,
        pp_pairs: st.pp_pairs,
        meshes_per_depth: st.meshes_per_depth.clone(),
        particles_per_depth: st.particles_per_depth.clone(),
        fft_nodes: st.fft_nodes,
        phases,
        meshes: st.meshes.clone(),
    };
    log::info!(
        "bench gravity: N = {n} {}: {:.4} s (first {:.4} s)",
        dist.name(),
        best,
        first
    );
    Ok((case, device))
}

/// Clustered over uniform time per size that has both.
fn gravity_ratios(sizes: &[usize], cases: &[GravityCase]) -> Vec<Ratio> {
    sizes
        .iter()
        .filter_map(|&n| {
            let t = |d| {
                cases
                    .iter()
                    .find(|c| c.n == n && c.distribution == d)
                    .map(|c| c.seconds)
            };
            Some(Ratio {
                n,
                clustered_over_uniform: t(Distribution::Clustered)? / t(Distribution::Uniform)?,
            })
        })
        .collect()
}

fn joined(v: &[usize]) -> String {
    v.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join("/")
}

fn slope_text(s: Option<f64>) -> String {
    s.map_or("n/a (needs two sizes)".into(), |s| format!("{s:.3}"))
}

/// The report as `galmix bench gravity` prints it: the settings, a row per case, the
/// seconds by phase, the slopes and the clustered/uniform ratios.
impl std::fmt::Display for GravityReport {
    fn fmt(&self, t: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            t,
            "AP3M force evaluation, isolated, G = 1, {} thread(s), best of {} after one warm-up; backend {}",
            self.threads, self.repeat, self.device
        )?;
        writeln!(
            t,
            "base mesh: {}; softening: {}",
            self.base_mesh_rule, self.softening_rule
        )?;
        writeln!(
            t,
            "{:>9} {:>10} {:>5} {:>10} {:>10} {:>10} {:>14} {:>14} {:>24} {:>12}",
            "N",
            "dist",
            "mesh",
            "first s",
            "s/eval",
            "ns/part",
            "pp pairs",
            "meshes/depth",
            "particles/depth",
            "FFT nodes"
        )?;
        for c in &self.cases {
            writeln!(
                t,
                "{:>9} {:>10} {:>5} {:>10.4} {:>10.4} {:>10.1} {:>14} {:>14} {:>24} {:>12}",
                c.n,
                c.distribution.name(),
                c.base_mesh,
                c.first_seconds,
                c.seconds,
                c.ns_per_particle,
                c.pp_pairs,
                joined(&c.meshes_per_depth),
                joined(&c.particles_per_depth),
                c.fft_nodes
            )?;
        }
        writeln!(
            t,
            "seconds by phase (fastest evaluation): assign / FFT / interpolate / placement / pairs; meshes: depth:n(m) x refine, targets kept"
        )?;
        for c in &self.cases {
            let p = &c.phases;
            let meshes = crate::gravity::ap3m::mesh_summary(&c.meshes);
            writeln!(
                t,
                "{:>9} {:>10}  {:.4} / {:.4} / {:.4} / {:.4} / {:.4}  {}",
                c.n,
                c.distribution.name(),
                p.assign,
                p.fft,
                p.interpolate,
                p.placement,
                p.pairs,
                meshes
            )?;
        }
        for s in &self.slopes {
            writeln!(
                t,
                "slope d ln t / d ln N, {:>9}: {}",
                s.distribution.name(),
                slope_text(s.slope)
            )?;
        }
        for r in &self.ratios {
            writeln!(
                t,
                "clustered / uniform time at N = {:>9}: {:.3}",
                r.n, r.clustered_over_uniform
            )?;
        }
        writeln!(t, "{}", self.peak_memory)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_of_power_laws() {
        let x = [1e4, 1e5, 1e6];
        let y: Vec<f64> = x.iter().map(|v: &f64| 3e-7 * v.powf(1.25)).collect();
        assert!((loglog_slope(&x, &y).unwrap() - 1.25).abs() < 1e-12);
        // least squares through scattered points: ln y = 0, 1, 1 at ln x = 0, 1, 2 -> 0.5
        let e = std::f64::consts::E;
        let s = loglog_slope(&[1.0, e, e * e], &[1.0, e, e]).unwrap();
        assert!((s - 0.5).abs() < 1e-12, "{s}");
        assert_eq!(loglog_slope(&[1e4], &[1.0]), None);
        assert_eq!(loglog_slope(&[1e4, 1e4], &[1.0, 2.0]), None);
        assert_eq!(loglog_slope(&[1e4, 1e5], &[1.0, 0.0]), None);
    }

    #[test]
    fn base_mesh_rule() {
        // 1.4 N^(1/3): 30.2 -> 30, 65.0 -> 64, 140 -> 144, 1400 -> capped, tiny -> floor
        assert_eq!(base_mesh_for(10_000, 1.4), 30);
        assert_eq!(base_mesh_for(100_000, 1.4), 64);
        assert_eq!(base_mesh_for(1_000_000, 1.4), 144);
        assert_eq!(base_mesh_for(1_000_000_000, 1.4), MAX_BASE_MESH);
        assert_eq!(base_mesh_for(10, 1.4), MIN_BASE_MESH);
        for n in [1, 77, 5000, 123_456, 3_000_000] {
            let m = base_mesh_for(n, 1.4);
            assert_eq!(crate::gravity::fft3::good_size(m), m, "{n} -> {m}");
        }
    }
}
