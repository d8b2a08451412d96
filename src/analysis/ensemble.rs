//! The ensemble measurement of thesis §5.2: runs that differ by one particle moved
//! (`[initial_conditions.perturb]`) against their control. At every snapshot time the
//! control and a member share (matched by time, not by index), over the gas particles
//! matched by ID,
//!
//!   d = Σ|Δx| / r200 + Σ|Δv| / V200            (thesis eq. 5.5, Fig. 5.5, Table 5.4)
//!   d_x = Σ|Δx| / r200                          (position only: Fig. 5.6, Table 5.5)
//!
//! in kpc and km/s; λ is the least-squares slope of ln d against t over t ≥ `from`, with
//! t_d = ln 2 / λ and their standard errors, by the Lyapunov fit of
//! src/analysis/lyapunov.rs ([`fit_log`]). A member whose d is 0 at every common output is
//! identical to the control (no exponent); one with d = 0 somewhere in the window, or that
//! the fit finds no growth in, says why. The displacements |Δx| of the gas at the last
//! common time are histogrammed (Fig. 5.3). Where stars form (`star_formation.enabled`),
//! the members' gas differs by the particles that became stars in one run and not the
//! other: the sums are then over the IDs that are gas in both.
//!
//! The members are the run directories `DIR/<name>/` (snapshots/ and params.toml), in the
//! order of the rows of DIR/ensemble.toml or DIR/sweep.toml where there is one, else by
//! name.

use super::lyapunov::{fit_log, Lyapunov};
use crate::config::Params;
use crate::io::snapshot;
use crate::particles::Kind;
use crate::{Error, Result};
use glam::DVec3;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Snapshot times closer than this [Myr] are the same output.
const SAME_TIME_MYR: f64 = 1e-6;
/// Width of the displacement histogram's bins [dex] and the most decades it spans.
const BIN_DEX: f64 = 0.1;
const MAX_DECADES: f64 = 8.0;

/// One run directory of the ensemble.
#[derive(Clone, Debug)]
pub struct Member {
    pub name: String,
    pub description: String,
    pub dir: PathBuf,
    pub params: Params,
}

/// The members under `dir` (module doc) and the rows named there that have no run
/// directory yet.
pub fn members(dir: &Path) -> Result<(Vec<Member>, Vec<String>)> {
    let (names, missing) = match row_names(dir)? {
        Some(rows) => {
            let (have, missing): (Vec<_>, Vec<_>) = rows
                .into_iter()
                .partition(|(n, _)| dir.join(n).join("snapshots").is_dir());
            (have, missing.into_iter().map(|r| r.0).collect())
        }
        None => {
            let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
            let mut names: Vec<(String, String)> = entries
                .filter_map(|e| e.ok())
                .filter(|e| e.path().join("snapshots").is_dir())
                .map(|e| (e.file_name().to_string_lossy().into_owned(), String::new()))
                .collect();
            names.sort();
            (names, Vec::new())
        }
    };
    let mut out = Vec::new();
    for (name, description) in names {
        let run = dir.join(&name);
        let params = Params::from_file(&run.join("params.toml"), &[])?;
        let p = &params.initial_conditions.perturb;
        let description = if !description.is_empty() {
            description
        } else if p.is_active() {
            format!(
                "particle {} moved {} by {} of the spacing",
                p.id.unwrap_or_default(),
                p.direction.as_str(),
                p.fraction
            )
        } else {
            "no perturbation".into()
        };
        out.push(Member {
            name,
            description,
            dir: run,
            params,
        });
    }
    if out.len() < 2 {
        return Err(Error::Invalid(format!(
            "{}: {} run directories (DIR/<name>/snapshots/); an ensemble needs a control and \
             at least one member",
            dir.display(),
            out.len()
        )));
    }
    Ok((out, missing))
}

/// The rows (name, description) of DIR/ensemble.toml or DIR/sweep.toml, if there is one.
fn row_names(dir: &Path) -> Result<Option<Vec<(String, String)>>> {
    let Some(path) = ["ensemble.toml", "sweep.toml"]
        .iter()
        .map(|f| dir.join(f))
        .find(|p| p.is_file())
    else {
        return Ok(None);
    };
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    let table: toml::Table =
        toml::from_str(&text).map_err(|e| Error::format(&path, e.to_string()))?;
    let rows = table
        .get("row")
        .and_then(|r| r.as_array())
        .ok_or_else(|| Error::format(&path, "no [[row]] tables"))?;
    rows.iter()
        .enumerate()
        .map(|(k, r)| {
            let field = |f: &str| r.get(f).and_then(|v| v.as_str()).map(str::to_string);
            let name = field("name")
                .ok_or_else(|| Error::format(&path, format!("row {k} has no name")))?;
            Ok((name, field("description").unwrap_or_default()))
        })
        .collect::<Result<Vec<_>>>()
        .map(Some)
}

/// The index of the control: `named`, else the first member without a perturbation,
/// else the first.
pub fn control_index(members: &[Member], named: Option<&str>) -> Result<usize> {
    if let Some(name) = named {
        return members.iter().position(|m| m.name == name).ok_or_else(|| {
            let known: Vec<&str> = members.iter().map(|m| m.name.as_str()).collect();
            Error::Invalid(format!(
                "--control {name}: no such run directory; the members are {}",
                known.join(", ")
            ))
        });
    }
    Ok(members
        .iter()
        .position(|m| !m.params.initial_conditions.perturb.is_active())
        .unwrap_or(0))
}

/// r200 [kpc] and V200 [km/s] that normalise d.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Norms {
    pub r200_kpc: f64,
    pub v200_kms: f64,
    /// "model" (from the control's disk parameters) or "given".
    pub source: &'static str,
}

impl Norms {
    /// The control's disk model's own r200 and V200 (src/galaxy.rs `scales`).
    pub fn of_model(params: &Params) -> Result<Norms> {
        if params.initial_conditions.generator != crate::config::IcGenerator::Disk {
            return Err(Error::Invalid(
                "the control is not a disk galaxy: give --r200 KPC and --v200 KMS".into(),
            ));
        }
        let d = &params.initial_conditions.disk;
        Ok(Norms {
            r200_kpc: crate::galaxy::scales(&d.model()).r200,
            v200_kms: d.v200,
            source: "model",
        })
    }
}

/// A member's separation from the control at each common time.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Series {
    /// [Myr]
    pub time: Vec<f64>,
    /// Σ|Δx| [kpc] and Σ|Δv| [km/s] over the gas.
    pub sum_dx_kpc: Vec<f64>,
    pub sum_dv_kms: Vec<f64>,
    /// d of eq. 5.5 and the position-only d_x.
    pub d: Vec<f64>,
    pub d_position: Vec<f64>,
}

/// What a series of d gives.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "separation", content = "fit", rename_all = "snake_case")]
pub enum Separation {
    /// d = 0 at every common output: the member is the control, bit for bit.
    Identical,
    /// The fit of ln d (an exponent, or why there is none).
    Measured(Lyapunov),
}

impl Separation {
    fn of(t: &[f64], d: &[f64], (from, to): (f64, f64)) -> Separation {
        if d.iter().all(|&x| x == 0.0) {
            return Separation::Identical;
        }
        let zero = (0..t.len()).find(|&i| t[i] >= from && t[i] <= to && d[i] <= 0.0);
        if let Some(i) = zero {
            return Separation::Measured(Lyapunov::NoGrowth {
                reason: format!(
                    "d = 0 at t = {:.1} Myr, in the fit window: no separation to fit",
                    t[i]
                ),
            });
        }
        Separation::Measured(fit_log(t, d, &vec![0.0; t.len()], from, to))
    }
}

/// The gas's displacements from the control at one time, histogrammed in log10 |Δx|.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Histogram {
    /// [Myr]
    pub time: f64,
    /// Bin edges in log10(|Δx| / kpc), and the gas particles in each bin.
    pub log10_edges: Vec<f64>,
    pub counts: Vec<u64>,
    /// Particles displaced by 0, and by more than 0 but below the first edge.
    pub zero: u64,
    pub below: u64,
    /// [kpc]
    pub median_kpc: f64,
    pub max_kpc: f64,
}

impl Histogram {
    fn new(time: f64, dx: &[f64]) -> Histogram {
        let mut sorted = dx.to_vec();
        sorted.sort_by(f64::total_cmp);
        let positive: Vec<f64> = sorted.iter().copied().filter(|&x| x > 0.0).collect();
        let mut h = Histogram {
            time,
            zero: (sorted.len() - positive.len()) as u64,
            median_kpc: sorted.get(sorted.len() / 2).copied().unwrap_or(0.0),
            max_kpc: sorted.last().copied().unwrap_or(0.0),
            ..Histogram::default()
        };
        let (Some(&lo), Some(&hi)) = (positive.first(), positive.last()) else {
            return h;
        };
        let top = (hi.log10() / BIN_DEX).floor() * BIN_DEX + BIN_DEX;
        let bottom = ((lo.log10() / BIN_DEX).floor() * BIN_DEX).max(top - MAX_DECADES);
        let bins = ((top - bottom) / BIN_DEX).round().max(1.0) as usize;
        h.log10_edges = (0..=bins).map(|k| bottom + k as f64 * BIN_DEX).collect();
        h.counts = vec![0; bins];
        for x in positive {
            let k = ((x.log10() - bottom) / BIN_DEX).floor();
            if k < 0.0 {
                h.below += 1;
            } else {
                h.counts[(k as usize).min(bins - 1)] += 1;
            }
        }
        h
    }
}

/// One member against the control.
#[derive(Clone, Debug, Serialize)]
pub struct MemberReport {
    pub name: String,
    pub description: String,
    /// Gas particles compared.
    pub gas: usize,
    pub series: Series,
    /// ln d (eq. 5.5) and ln d_x against t.
    pub phase_space: Separation,
    pub position: Separation,
    /// |Δx| at the last common time (Fig. 5.3).
    pub displacement: Histogram,
}

/// The ensemble against its control.
#[derive(Clone, Debug, Serialize)]
pub struct EnsembleReport {
    pub dir: String,
    pub control: String,
    pub norms: Norms,
    /// The fit window [Myr] (`to` infinite: to the last output).
    pub from: f64,
    pub to: f64,
    pub members: Vec<MemberReport>,
    /// Rows of the ensemble's description with no run directory.
    pub missing: Vec<String>,
}

/// A gas particle at a snapshot: (id, position [kpc], velocity [km/s]).
type GasState = (u64, DVec3, DVec3);

/// A run's gas at one snapshot, sorted by ID.
fn gas_of(path: &Path, params: &Params) -> Result<Vec<GasState>> {
    let units = params.units.resolve();
    let s = snapshot::read(path, &units, params.sph.gamma)?;
    let p = &s.particles;
    let mut gas: Vec<GasState> = (0..p.len())
        .filter(|&i| p.kind[i] == Kind::Gas)
        .map(|i| {
            (
                p.id[i],
                p.pos[i] * units.length_kpc,
                p.vel[i] * units.velocity_kms,
            )
        })
        .collect();
    gas.sort_by_key(|g| g.0);
    Ok(gas)
}

/// A run's snapshots with their times [Myr].
fn timed_snapshots(m: &Member) -> Result<Vec<(f64, PathBuf)>> {
    let time_myr = m.params.units.resolve().time_myr;
    snapshot::run_snapshots(&m.dir)?
        .into_iter()
        .map(|p| Ok((snapshot::read_time(&p)? * time_myr, p)))
        .collect()
}

/// The particles of two runs' gas (each sorted by ID) whose IDs both hold.
fn gas_in_both(a: &[GasState], b: &[GasState]) -> (Vec<GasState>, Vec<GasState>) {
    let (mut i, mut j) = (0, 0);
    let (mut x, mut y) = (Vec::new(), Vec::new());
    while i < a.len() && j < b.len() {
        match a[i].0.cmp(&b[j].0) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                x.push(a[i]);
                y.push(b[j]);
                (i, j) = (i + 1, j + 1);
            }
        }
    }
    (x, y)
}

/// Σ|Δx|, Σ|Δv| and each |Δx| between two runs' gas at the same time.
fn separation(
    control: &[GasState],
    member: &[GasState],
    what: &str,
) -> Result<(f64, f64, Vec<f64>)> {
    let same = control.len() == member.len() && control.iter().zip(member).all(|(a, b)| a.0 == b.0);
    if !same {
        return Err(Error::Invalid(format!(
            "{what}: the gas particles' IDs differ from the control's ({} against {} gas \
             particles): not members of one ensemble",
            member.len(),
            control.len()
        )));
    }
    let dx: Vec<f64> = control
        .iter()
        .zip(member)
        .map(|(a, b)| (a.1 - b.1).length())
        .collect();
    let dv: f64 = control
        .iter()
        .zip(member)
        .map(|(a, b)| (a.2 - b.2).length())
        .sum();
    Ok((dx.iter().sum(), dv, dx))
}

/// Each member of `members` against `members[control]` (module doc).
pub fn analyze(
    dir: &Path,
    members: &[Member],
    control: usize,
    norms: Norms,
    (from, to): (f64, f64),
) -> Result<EnsembleReport> {
    let c = &members[control];
    let others: Vec<&Member> = (0..members.len())
        .filter(|&k| k != control)
        .map(|k| &members[k])
        .collect();
    let snaps: Vec<Vec<(f64, PathBuf)>> = others
        .iter()
        .map(|m| timed_snapshots(m))
        .collect::<Result<_>>()?;
    let mut series = vec![Series::default(); others.len()];
    let mut last = vec![Histogram::default(); others.len()];
    let mut gas = vec![0; others.len()];
    for (t, path) in timed_snapshots(c)? {
        let mut control_gas = None;
        for (k, m) in others.iter().enumerate() {
            let Some((_, mpath)) = snaps[k].iter().find(|s| (s.0 - t).abs() <= SAME_TIME_MYR)
            else {
                continue;
            };
            if control_gas.is_none() {
                control_gas = Some(gas_of(&path, &c.params)?);
            }
            let cg = control_gas.as_deref().unwrap_or_default();
            let what = format!("{} at t = {t:.3} Myr", mpath.display());
            let mg = gas_of(mpath, &m.params)?;
            let forming = c.params.star_formation.enabled || m.params.star_formation.enabled;
            let ((sx, sv, dx), compared) = if forming {
                let (a, b) = gas_in_both(cg, &mg);
                (separation(&a, &b, &what)?, a.len())
            } else {
                (separation(cg, &mg, &what)?, cg.len())
            };
            let s = &mut series[k];
            s.time.push(t);
            s.sum_dx_kpc.push(sx);
            s.sum_dv_kms.push(sv);
            s.d.push(sx / norms.r200_kpc + sv / norms.v200_kms);
            s.d_position.push(sx / norms.r200_kpc);
            last[k] = Histogram::new(t, &dx);
            gas[k] = compared;
        }
    }
    let mut reports = Vec::new();
    for (k, m) in others.iter().enumerate() {
        let s = std::mem::take(&mut series[k]);
        if s.time.is_empty() {
            return Err(Error::Invalid(format!(
                "{}: no snapshot at a time the control {} has one",
                m.dir.display(),
                c.name
            )));
        }
        reports.push(MemberReport {
            name: m.name.clone(),
            description: m.description.clone(),
            gas: gas[k],
            phase_space: Separation::of(&s.time, &s.d, (from, to)),
            position: Separation::of(&s.time, &s.d_position, (from, to)),
            series: s,
            displacement: std::mem::take(&mut last[k]),
        });
    }
    Ok(EnsembleReport {
        dir: dir.display().to_string(),
        control: c.name.clone(),
        norms,
        from,
        to,
        members: reports,
        missing: Vec::new(),
    })
}

/// A table row's fit columns: λ [1e-4 Myr^-1] and t_d [Myr] with 2σ, points, R²; or
/// what there is instead.
fn fit_columns(s: &Separation) -> String {
    match s {
        Separation::Identical => {
            "identical to the control (d = 0 at every output): no exponent".into()
        }
        Separation::Measured(Lyapunov::NoGrowth { reason }) => format!("no growth: {reason}"),
        Separation::Measured(Lyapunov::Growth(f)) => format!(
            "{:>7.2} ± {:<6.2} {:>8.1} ± {:<7.1} {:>4} {:>7.4}",
            1e4 * f.lambda,
            2e4 * f.sigma_lambda,
            f.doubling_time,
            2.0 * f.sigma_doubling_time,
            f.points,
            f.r_squared
        ),
    }
}

impl std::fmt::Display for EnsembleReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = &self.norms;
        writeln!(
            f,
            "ensemble {}: control {}, {} members; r200 = {:.2} kpc, V200 = {:.2} km/s ({}); \
             fit from {} Myr{}",
            self.dir,
            self.control,
            self.members.len(),
            n.r200_kpc,
            n.v200_kms,
            if n.source == "model" {
                "the model's"
            } else {
                "given"
            },
            self.from,
            if self.to.is_finite() {
                format!(" to {} Myr", self.to)
            } else {
                String::new()
            }
        )?;
        if !self.missing.is_empty() {
            writeln!(f, "rows not run yet: {}", self.missing.join(", "))?;
        }
        let tables = [
            (
                "Table 5.4: d = Σ|Δx|/r200 + Σ|Δv|/V200 (eq. 5.5, Fig. 5.5)",
                true,
            ),
            (
                "Table 5.5: d_x = Σ|Δx|/r200, position only (Fig. 5.6)",
                false,
            ),
        ];
        for (title, phase) in tables {
            writeln!(f, "{title}; λ and t_d ± 2σ")?;
            writeln!(
                f,
                "  {:<10} {:>16} {:>19} {:>4} {:>7}  {:>10}  description",
                "row", "λ [1e-4 Myr⁻¹]", "t_d [Myr]", "n", "R²", "d at end"
            )?;
            for m in &self.members {
                let (s, d) = if phase {
                    (&m.phase_space, &m.series.d)
                } else {
                    (&m.position, &m.series.d_position)
                };
                writeln!(
                    f,
                    "  {:<10} {}  {:>10.4e}  {}",
                    m.name,
                    fit_columns(s),
                    d.last().copied().unwrap_or(0.0),
                    m.description
                )?;
            }
        }
        writeln!(
            f,
            "Fig. 5.3: the gas's |Δx| from the control at the last common time"
        )?;
        for m in &self.members {
            let h = &m.displacement;
            writeln!(
                f,
                "  {:<10} t = {:.1} Myr, {} gas: median {:.4e} kpc, max {:.4e} kpc, {} not moved",
                m.name, h.time, m.gas, h.median_kpc, h.max_kpc, h.zero
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_that_formed_different_stars_are_compared_over_the_gas_they_share() {
        let g = |id: u64, x: f64| (id, DVec3::new(x, 0.0, 0.0), DVec3::ZERO);
        let a = [g(1, 0.0), g(2, 1.0), g(4, 3.0), g(7, 5.0)];
        let b = [g(2, 1.5), g(3, 9.0), g(4, 3.0), g(7, 4.0), g(8, 0.0)];
        let (x, y) = gas_in_both(&a, &b);
        let ids: Vec<u64> = x.iter().map(|s| s.0).collect();
        assert_eq!(ids, [2, 4, 7]);
        assert_eq!(y.iter().map(|s| s.0).collect::<Vec<_>>(), ids);
        let (sx, _, dx) = separation(&x, &y, "test").unwrap();
        assert_eq!((sx, dx), (1.5, vec![0.5, 0.0, 1.0]));
        assert!(
            separation(&a, &b, "test").is_err(),
            "unmatched gas is refused"
        );
    }
}
