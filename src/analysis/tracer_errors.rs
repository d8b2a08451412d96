//! Automatic detection of tracers that stop following the gas, which the thesis could
//! only do by eye (§3.10, ch. 4). Two kinds of error, measured per tracer per snapshot:
//!
//! - **Type I, over-heated and ejected.** A tracer outside the gas layer,
//!   |z − z̄_gas(R)| > k σ_z,gas(R), with z̄ and σ_z the gas's mass-weighted mean height and
//!   vertical dispersion (of position, about the disk's centre of mass,
//!   [`disk_frame`]) in the tracer's annulus of cylindrical radius (annuli of equal gas
//!   count, `gas_per_annulus`, so that every σ_z is measured from the same number of
//!   particles at any resolution); or hotter than every gas particle within its 2h,
//!   u_t > `heat_ratio` max u_gas over the gas j with r_tj < 2 h_t. A tracer with no gas
//!   within 2h at all is itself a Type I error ("alone": nothing there for it to follow).
//!   A run that is not a disk (no disk generator, e.g. the Evrard tracer sphere) has no
//!   layer: only the temperature test and the "alone" test apply there.
//! - **Type II, not following the gas.** |v_t − ṽ_gas| > f c̃_s for m consecutive
//!   snapshots, ṽ_gas the gas velocity interpolated at the tracer by eq. (2.4) with the
//!   Shepard normaliser, Σ m_j/ρ_j v_j W(r, h_t) / Σ m_j/ρ_j W(r, h_t) (B2 kernel,
//!   src/tracers/sampling.rs), c̃_s = sqrt(γ (γ − 1) ũ) the sound speed of the gas's u
//!   interpolated alike. A tracer is flagged at the m-th consecutive snapshot of its
//!   offset and at every later one while the offset lasts.
//!
//! Default thresholds, set above the tails of the measures in clean runs (BENCHMARKS.md,
//! "Tracer-error thresholds"): k = 5 (the tracers of a 5% Model 63 disk reach 4.6 σ_z,
//! 99.9% below 3.4); heat_ratio = 2 rather than 1 (1% of clean tracers are hotter than
//! all their gas neighbours, the Evrard sphere's by 1.44 at the 99.9th percentile and by
//! 2.16 at most, at the bounce); f = 5 (above the 99.9th percentile, 4.8, of the gas's own
//! |v_j − ṽ(x_j)| / c̃_s in that disk, [`gas_offsets`]: at that resolution the SPH
//! velocity field scatters by about c_s about its smoothed flow, so a smaller f flags
//! noise; the Evrard sphere's tracers stay below 1.9 c_s); m = 3.
//!
//! Each tracer belongs to the first contour whose membership (`<snapshot>.contours`)
//! lists it; tracers in none form their own group. Per snapshot and group the report
//! counts each type; per group and type it gives the first snapshot where the type
//! appears; and it lists every flag (id, snapshot, time, type, measure, threshold).

use super::disk_profile::disk_frame;
use crate::domain::Domain;
use crate::io::contour_membership::Membership;
use crate::neighbours::CellGrid;
use crate::particles::{Kind, Particles};
use crate::sph::{eos, kernel::SUPPORT};
use crate::tracers::sampling::TracerSample;
use crate::units::Units;
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashMap;

/// The thresholds of the detection.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct DetectionOptions {
    /// Type I: the half-thickness of the gas layer, in the gas's vertical dispersions.
    pub k: f64,
    /// Type I: u_t / max u_gas within 2 h_t above which a tracer is over-heated.
    pub heat_ratio: f64,
    /// Type II: |v_t − ṽ_gas| / c̃_s above which a tracer is off the flow.
    pub f: f64,
    /// Type II: consecutive snapshots off the flow before a tracer is flagged.
    pub m: usize,
    /// Gas particles per annulus of the layer (disks).
    pub gas_per_annulus: usize,
}

impl Default for DetectionOptions {
    fn default() -> Self {
        DetectionOptions {
            k: 5.0,
            heat_ratio: 2.0,
            f: 5.0,
            m: 3,
            gas_per_annulus: 200,
        }
    }
}

/// What one tracer measures at one snapshot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TracerMeasure {
    /// Index into the snapshot's particles.
    pub index: usize,
    pub id: u64,
    /// |z − z̄_gas(R)| / σ_z,gas(R); None outside a disk.
    pub layer: Option<f64>,
    /// u_t / max u_gas within 2 h_t; None with no gas there.
    pub heat: Option<f64>,
    /// |v_t − ṽ_gas| / c̃_s; None with no gas there.
    pub offset: Option<f64>,
}

/// The gas layer of a disk: per annulus of equal gas count, the outer radius, the
/// mass-weighted mean height and the vertical dispersion of height, about the centre.
#[derive(Clone, Debug)]
pub struct GasLayer {
    centre: DVec3,
    outer: Vec<f64>,
    mean_z: Vec<f64>,
    sigma_z: Vec<f64>,
}

impl GasLayer {
    /// The layer of the gas of `p` in annuli of `per_annulus` gas particles (the last
    /// annulus takes the remainder); None without gas.
    pub fn new(p: &Particles, per_annulus: usize) -> Option<GasLayer> {
        let (centre, _) = disk_frame(p);
        let mut gas: Vec<(f64, f64, f64)> = (0..p.len())
            .filter(|&i| p.kind[i] == Kind::Gas)
            .map(|i| {
                let x = p.pos[i] - centre;
                (x.truncate().length(), x.z, p.mass[i])
            })
            .collect();
        if gas.is_empty() {
            return None;
        }
        gas.sort_by(|a, b| a.0.total_cmp(&b.0));
        let per = per_annulus.max(2);
        let n_annuli = (gas.len() / per).max(1);
        let mut layer = GasLayer {
            centre,
            outer: Vec::new(),
            mean_z: Vec::new(),
            sigma_z: Vec::new(),
        };
        for a in 0..n_annuli {
            let end = if a + 1 == n_annuli {
                gas.len()
            } else {
                (a + 1) * per
            };
            let set = &gas[a * per..end];
            let mass: f64 = set.iter().map(|s| s.2).sum();
            let mean = set.iter().map(|s| s.2 * s.1).sum::<f64>() / mass;
            let var = set.iter().map(|s| s.2 * (s.1 - mean).powi(2)).sum::<f64>() / mass;
            layer.outer.push(set[set.len() - 1].0);
            layer.mean_z.push(mean);
            layer.sigma_z.push(var.sqrt());
        }
        Some(layer)
    }

    /// |z − z̄| / σ_z at `x` in its annulus (beyond the last, the last).
    pub fn distance(&self, x: DVec3) -> f64 {
        let d = x - self.centre;
        let r = d.truncate().length();
        let a = self
            .outer
            .partition_point(|&e| e < r)
            .min(self.outer.len() - 1);
        (d.z - self.mean_z[a]).abs() / self.sigma_z[a]
    }
}

/// The gas fields at particle `t` from the gas of `grid` within 2 h_t, `t` itself left
/// out: (u_t / max u_gas, |v_t − ṽ| / c̃_s), None with no gas there.
fn local_measures(p: &Particles, grid: &CellGrid, gamma: f64, t: usize) -> Option<(f64, f64)> {
    let mut s = TracerSample {
        h: p.h[t],
        ..Default::default()
    };
    let mut u_max = f64::NEG_INFINITY;
    grid.for_each_within(p.pos[t], SUPPORT * p.h[t], |j, _, r2| {
        if j as usize != t {
            u_max = u_max.max(p.u[j as usize]);
            s.interpolate(p, j as usize, r2.sqrt());
        }
    });
    if s.norm.is_nan() || s.norm <= 0.0 {
        return None;
    }
    let heat = if u_max > 0.0 {
        p.u[t] / u_max
    } else if p.u[t] > 0.0 {
        f64::INFINITY
    } else {
        1.0
    };
    let (v, u) = (s.vel / s.norm, s.u / s.norm);
    let c_s = eos::sound_speed(gamma, 1.0, eos::pressure(gamma, 1.0, u));
    let dv = (p.vel[t] - v).length();
    let offset = if c_s > 0.0 { dv / c_s } else { f64::INFINITY };
    Some((heat, offset))
}

/// The neighbour grid of the gas of `p`, cells of the median 2h of `of`.
fn gas_grid(p: &Particles, domain: &Domain, of: &[usize]) -> CellGrid {
    let gas: Vec<u32> = (0..p.len() as u32)
        .filter(|&i| p.kind[i as usize] == Kind::Gas)
        .collect();
    let mut reach: Vec<f64> = of.iter().map(|&t| SUPPORT * p.h[t]).collect();
    reach.sort_by(f64::total_cmp);
    let cell = reach.get(reach.len() / 2).copied().unwrap_or(1.0);
    CellGrid::build(domain, &p.pos, &gas, cell)
}

/// The measures of every tracer of `p`: the layer distance when `layer` is given (a
/// disk), and the local heat and velocity offset from the gas within its 2h.
pub fn measure(
    p: &Particles,
    domain: &Domain,
    gamma: f64,
    layer: Option<&GasLayer>,
) -> Vec<TracerMeasure> {
    let tracers = p.indices_of(Kind::Tracer);
    let grid = gas_grid(p, domain, &tracers);
    tracers
        .par_iter()
        .map(|&t| {
            let local = local_measures(p, &grid, gamma, t);
            TracerMeasure {
                index: t,
                id: p.id[t],
                layer: layer.map(|l| l.distance(p.pos[t])),
                heat: local.map(|m| m.0),
                offset: local.map(|m| m.1),
            }
        })
        .collect()
}

/// The Type II measure of the gas itself, |v_j − ṽ(x_j)| / c̃_s with ṽ interpolated from
/// j's neighbours (j left out), for every gas particle of `p`: the scatter of the SPH
/// velocity field about its smoothed flow, the floor under any tracer's offset.
pub fn gas_offsets(p: &Particles, domain: &Domain, gamma: f64) -> Vec<f64> {
    let gas = p.indices_of(Kind::Gas);
    let grid = gas_grid(p, domain, &gas);
    gas.par_iter()
        .filter_map(|&j| local_measures(p, &grid, gamma, j).map(|m| m.1))
        .collect()
}

/// The Type I layer measure of the gas itself, |z_j − z̄(R_j)| / σ_z(R_j) in j's own
/// annulus, for every gas particle of `p`: how far out the layer's own tail reaches, the
/// gas that a tracer following it would be.
pub fn gas_layer_distances(p: &Particles, layer: &GasLayer) -> Vec<f64> {
    p.indices_of(Kind::Gas)
        .into_iter()
        .map(|j| layer.distance(p.pos[j]))
        .collect()
}

/// The kinds of error a flag names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub enum ErrorKind {
    /// Type I: outside the gas layer (measure |Δz|/σ_z, threshold k).
    #[serde(rename = "I-layer")]
    Layer,
    /// Type I: hotter than the gas around it (measure u_t / max u_gas, threshold heat_ratio).
    #[serde(rename = "I-hot")]
    Hot,
    /// Type I: no gas within 2h (measure the gas count there, 0).
    #[serde(rename = "I-alone")]
    Alone,
    /// Type II: off the flow m snapshots running (measure |Δv|/c_s, threshold f).
    #[serde(rename = "II")]
    OffFlow,
}

impl ErrorKind {
    pub fn name(self) -> &'static str {
        match self {
            ErrorKind::Layer => "I-layer",
            ErrorKind::Hot => "I-hot",
            ErrorKind::Alone => "I-alone",
            ErrorKind::OffFlow => "II",
        }
    }
    /// 1 or 2.
    pub fn error_type(self) -> u8 {
        if self == ErrorKind::OffFlow {
            2
        } else {
            1
        }
    }
}

/// One flagged tracer at one snapshot.
#[derive(Clone, Debug, Serialize)]
pub struct Flag {
    pub id: u64,
    /// The snapshot's position in the run (0, 1, ...).
    pub snapshot: usize,
    pub time_myr: f64,
    pub contour: Option<u32>,
    #[serde(rename = "type")]
    pub kind: ErrorKind,
    pub measure: f64,
    pub threshold: f64,
}

/// One group's counts at one snapshot.
#[derive(Clone, Debug, Serialize)]
pub struct GroupCounts {
    /// None: the tracers in no contour.
    pub contour: Option<u32>,
    pub tracers: usize,
    pub type_i: usize,
    pub type_ii: usize,
}

/// Minimum, mean and maximum temperature [K] of a kind (None without any).
pub type TemperatureRange = Option<[f64; 3]>;

/// One snapshot's counts, and the temperature bands of gas and tracers (thesis Fig. 4.2).
#[derive(Clone, Debug, Serialize)]
pub struct SnapshotCounts {
    pub snapshot: usize,
    pub name: String,
    /// Internal units, and in Myr.
    pub time: f64,
    pub time_myr: f64,
    pub tracers: usize,
    pub groups: Vec<GroupCounts>,
    pub gas_temperature: TemperatureRange,
    pub tracer_temperature: TemperatureRange,
}

/// The first snapshot where a type appears in a group.
#[derive(Clone, Debug, Serialize)]
pub struct FirstAppearance {
    pub contour: Option<u32>,
    pub error_type: u8,
    pub snapshot: usize,
    pub time_myr: f64,
    /// Tracers of the type in the group then.
    pub count: usize,
}

/// Quantiles of one measure over every tracer and snapshot (how the thresholds were set).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Tail {
    pub samples: usize,
    pub median: f64,
    pub p99: f64,
    pub p999: f64,
    pub max: f64,
}

impl Tail {
    pub fn of(mut values: Vec<f64>) -> Tail {
        values.retain(|v| !v.is_nan());
        values.sort_by(f64::total_cmp);
        let n = values.len();
        if n == 0 {
            return Tail::default();
        }
        let q = |f: f64| values[((f * n as f64) as usize).min(n - 1)];
        Tail {
            samples: n,
            median: q(0.5),
            p99: q(0.99),
            p999: q(0.999),
            max: values[n - 1],
        }
    }
}

/// The whole run's detection.
#[derive(Clone, Debug, Serialize)]
pub struct TracerErrorReport {
    pub options: DetectionOptions,
    /// Whether the layer test applied (a disk run).
    pub disk: bool,
    pub snapshots: Vec<SnapshotCounts>,
    pub first: Vec<FirstAppearance>,
    pub flags: Vec<Flag>,
    /// Distinct tracers flagged at least once, of each type, and all tracers seen.
    pub flagged_type_i: usize,
    pub flagged_type_ii: usize,
    pub tracers_seen: usize,
    /// The measures' distributions: |Δz|/σ_z, u_t/max u_gas, |Δv|/c_s.
    pub layer_tail: Tail,
    pub heat_tail: Tail,
    pub offset_tail: Tail,
    /// The same |Δv|/c_s of the gas itself ([`gas_offsets`]).
    pub gas_offset_tail: Tail,
    /// The same |Δz|/σ_z of the gas itself ([`gas_layer_distances`]; disks).
    pub gas_layer_tail: Tail,
}

mod detector;
pub use detector::{temperature_range, TracerErrorDetector};

/// The detection over every snapshot of the run in `run_dir`, with the units, gamma,
/// domain and generator of its params.toml; also the run's units.
pub fn analyze_run(
    run_dir: &std::path::Path,
    options: DetectionOptions,
) -> crate::Result<(TracerErrorReport, Units)> {
    use crate::config::{IcGenerator, Params};
    use crate::io::{contour_membership, snapshot};
    let params_path = run_dir.join("params.toml");
    if !params_path.exists() {
        return Err(crate::Error::Invalid(format!(
            "{}: missing (the run's parameters: units, gamma)",
            params_path.display()
        )));
    }
    let params = Params::from_file(&params_path, &[])?;
    let snapshots = crate::io::snapshot::run_snapshots(run_dir)?;
    let units = params.units.resolve();
    let domain = params.domain.domain();
    let disk = params.initial_conditions.generator == IcGenerator::Disk;
    let gamma = params.sph.gamma;
    let mut detector = TracerErrorDetector::new(options, domain, units, gamma, disk);
    for path in &snapshots {
        let s = snapshot::read(path, &units, gamma)?;
        let contours = contour_membership::read(path)?;
        let name = path.file_name().unwrap_or_default().to_string_lossy();
        detector.add(&name, s.time, &s.particles, &contours);
    }
    Ok((detector.finish(), units))
}
