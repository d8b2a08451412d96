//! Two runs' energy curves side by side (`galmix compare energy`): how far apart the
//! kinetic, thermal, potential and total energies of two `energy.csv` files drift, the
//! figure used to compare runs that differ in one parameter (AP3M against direct
//! summation on the Evrard collapse, say). The second run is interpolated linearly onto the
//! first run's times; differences are in units of |W(0)| of the first run, or, when that
//! run has no potential energy (no gravity, W(0) = 0), of its total energy |E(0)|.

use crate::engine::run_dir::ENERGY_HEADER;

/// energy.csv's header before it counted particle updates.
const OLD_ENERGY_HEADER: &str = "step,time,dt,kinetic,thermal,potential,total";
use crate::{Error, Result};
use std::path::Path;

/// One run's energies, one row per step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EnergyCurves {
    pub step: Vec<u64>,
    pub time: Vec<f64>,
    /// kinetic, thermal, potential, total.
    pub energy: Vec<[f64; 4]>,
}

pub const COMPONENTS: [&str; 4] = ["kinetic", "thermal", "potential", "total"];

impl EnergyCurves {
    /// Read `energy.csv` (step,time,dt,kinetic,thermal,potential,total), or a run directory
    /// holding one.
    pub fn read(path: &Path) -> Result<EnergyCurves> {
        let file = if path.is_dir() {
            path.join("energy.csv")
        } else {
            path.to_path_buf()
        };
        let text = std::fs::read_to_string(&file).map_err(|e| Error::io(&file, e))?;
        let bad = |line: usize, why: &str| {
            Error::Invalid(format!("{}: line {line}: {why}", file.display()))
        };
        let mut lines = text.lines().enumerate();
        let header = lines.next().map(|(_, l)| l.trim()).unwrap_or("");
        // runs written before the `updates` column have one field fewer
        let fields = match header {
            ENERGY_HEADER => 8,
            OLD_ENERGY_HEADER => 7,
            _ => return Err(bad(1, "not an energy.csv header")),
        };
        let mut curves = EnergyCurves::default();
        for (k, line) in lines {
            if line.trim().is_empty() {
                continue;
            }
            let v: Vec<f64> = line
                .split(',')
                .map(|f| f.trim().parse::<f64>())
                .collect::<std::result::Result<_, _>>()
                .map_err(|_| bad(k + 1, "a field is not a number"))?;
            if v.len() != fields {
                return Err(bad(k + 1, &format!("expected {fields} fields")));
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(bad(k + 1, "a field is not finite"));
            }
            if curves.time.last().is_some_and(|&t| v[1] < t) {
                return Err(bad(k + 1, "time goes backwards"));
            }
            curves.step.push(v[0] as u64);
            curves.time.push(v[1]);
            curves.energy.push([v[3], v[4], v[5], v[6]]);
        }
        if curves.time.is_empty() {
            return Err(bad(2, "no rows"));
        }
        Ok(curves)
    }

    /// The largest |E - E(0)| / |E(0)| of the total energy over the rows.
    pub fn max_relative_error(&self) -> f64 {
        let e0 = self.energy[0][3];
        self.energy
            .iter()
            .map(|e| (e[3] - e0).abs() / e0.abs().max(1e-300))
            .fold(0.0, f64::max)
    }

    /// The energies at time t by linear interpolation (None outside the run).
    pub fn at(&self, t: f64) -> Option<[f64; 4]> {
        let (first, last) = (self.time[0], *self.time.last()?);
        if t < first || t > last {
            return None;
        }
        let k = self.time.partition_point(|&x| x < t);
        if k == 0 || self.time[k] == t {
            return Some(self.energy[k]);
        }
        let (t0, t1) = (self.time[k - 1], self.time[k]);
        let w = (t - t0) / (t1 - t0);
        let (a, b) = (self.energy[k - 1], self.energy[k]);
        Some(std::array::from_fn(|c| a[c] + w * (b[c] - a[c])))
    }
}

/// The largest |difference| of each component up to one time, in units of |W(0)|.
#[derive(Clone, Debug, PartialEq)]
pub struct Drift {
    pub until: f64,
    pub max: [f64; 4],
}

impl Drift {
    /// The largest over the components.
    pub fn worst(&self) -> f64 {
        self.max.iter().copied().fold(0.0, f64::max)
    }
}

/// The energy the drifts are measured in: |W(0)| of the first run, or its |E(0)| where
/// W(0) is 0 or negligible (below 1e-12 of the kinetic plus thermal energy: a run without
/// gravity), so that the differences stay of order one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergyUnit {
    /// "W(0)" or "E(0)".
    pub name: &'static str,
    /// Its value (signed, as in energy.csv).
    pub value: f64,
}

impl EnergyUnit {
    /// The unit of run `a`; None when both W(0) and E(0) are 0.
    pub fn of(a: &EnergyCurves) -> Option<EnergyUnit> {
        let [kinetic, thermal, potential, total] = a.energy[0];
        let unit = if potential.abs() > 1e-12 * (kinetic.abs() + thermal.abs()) {
            EnergyUnit {
                name: "W(0)",
                value: potential,
            }
        } else {
            EnergyUnit {
                name: "E(0)",
                value: total,
            }
        };
        (unit.value != 0.0).then_some(unit)
    }
}

/// How far `b` drifts from `a` up to each time of `until` (over the times both runs
/// cover), in units of |W(0)| of `a`.
pub fn drift(a: &EnergyCurves, b: &EnergyCurves, until: &[f64]) -> Vec<Drift> {
    drift_in(a, b, until, a.energy[0][2].abs().max(f64::MIN_POSITIVE))
}

/// [`drift`] in units of `unit` (> 0).
pub fn drift_in(a: &EnergyCurves, b: &EnergyCurves, until: &[f64], unit: f64) -> Vec<Drift> {
    let mut out: Vec<Drift> = until
        .iter()
        .map(|&t| Drift {
            until: t,
            max: [0.0; 4],
        })
        .collect();
    for (&t, ea) in a.time.iter().zip(&a.energy) {
        let Some(eb) = b.at(t) else { continue };
        for d in out.iter_mut().filter(|d| t <= d.until) {
            for c in 0..4 {
                d.max[c] = d.max[c].max((ea[c] - eb[c]).abs() / unit);
            }
        }
    }
    out
}

/// Two runs' energy curves compared (`galmix compare energy`): the drift of the second
/// from the first up to each time.
pub struct EnergyComparison {
    /// What the header names the two runs.
    pub a: String,
    pub b: String,
    /// The unit of the drifts: W(0) of the first run, or its E(0) without gravity.
    pub unit: EnergyUnit,
    pub drifts: Vec<Drift>,
}

impl EnergyComparison {
    /// Read both runs (directories or `energy.csv` files) and compare them up to each time
    /// of `until`; none: the quarters of the first run.
    pub fn new(a: &Path, b: &Path, until: &[f64]) -> Result<EnergyComparison> {
        let (ca, cb) = (EnergyCurves::read(a)?, EnergyCurves::read(b)?);
        let unit = EnergyUnit::of(&ca).ok_or_else(|| {
            Error::Invalid(format!(
                "{}: W(0) and E(0) are both 0 at its first row, so there is no energy to \
                 measure the differences in",
                a.display()
            ))
        })?;
        let end = ca.time.last().copied().unwrap_or(0.0);
        let until: Vec<f64> = if until.is_empty() {
            (1..=4).map(|k| end * k as f64 / 4.0).collect()
        } else {
            until.to_vec()
        };
        Ok(EnergyComparison {
            a: a.display().to_string(),
            b: b.display().to_string(),
            unit,
            drifts: drift_in(&ca, &cb, &until, unit.value.abs()),
        })
    }
}

impl std::fmt::Display for EnergyComparison {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let u = self.unit;
        write!(
            f,
            "# {} against {}: largest |dE| / |{}| up to t ({} = {:.6e}",
            self.b, self.a, u.name, u.name, u.value
        )?;
        if u.name == "E(0)" {
            write!(f, ", the total energy of {} at t = 0: W(0) = 0", self.a)?;
        }
        writeln!(f, ")")?;
        writeln!(f, "# until {} worst", COMPONENTS.join(" "))?;
        for d in &self.drifts {
            writeln!(
                f,
                "{:.4} {:.3e} {:.3e} {:.3e} {:.3e} {:.3e}",
                d.until,
                d.max[0],
                d.max[1],
                d.max[2],
                d.max[3],
                d.worst()
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curves(f: impl Fn(f64) -> [f64; 4], times: &[f64]) -> EnergyCurves {
        EnergyCurves {
            step: (0..times.len() as u64).collect(),
            time: times.to_vec(),
            energy: times.iter().map(|&t| f(t)).collect(),
        }
    }

    #[test]
    fn identical_runs_do_not_drift_and_an_offset_is_measured_exactly() {
        let ta: Vec<f64> = (0..=300).map(|k| k as f64 * 0.01).collect();
        // the second run on other, unevenly spaced steps: linear curves interpolate exactly
        let tb: Vec<f64> = (0..=170)
            .map(|k| (k as f64 / 170.0).powf(1.3) * 3.0)
            .collect();
        let f = |t: f64| [0.1 * t, 0.05 - 0.01 * t, -0.66 + 0.02 * t, -0.61 + 0.11 * t];
        let a = curves(f, &ta);
        let same = drift(&a, &curves(f, &tb), &[1.0, 3.0]);
        assert!(same.iter().all(|d| d.worst() < 1e-12), "{same:?}");
        // b's thermal energy departs linearly after t = 2 (on a's steps, so that the kink
        // is sampled): 0.0066 = 1% of |W0| at t = 3
        let g = |t: f64| {
            let mut e = f(t);
            e[1] += 0.0066 * (t - 2.0).max(0.0);
            e
        };
        let d = drift(&a, &curves(g, &ta), &[2.0, 2.5, 3.0]);
        let w0 = 0.66;
        assert!(d[0].worst() < 1e-12);
        assert!((d[1].max[1] - 0.0033 / w0).abs() < 1e-9, "{d:?}");
        assert!((d[2].max[1] - 0.0066 / w0).abs() < 1e-9, "{d:?}");
        assert_eq!(d[2].max[0], 0.0);
    }

    #[test]
    fn runs_without_gravity_are_measured_in_their_total_energy() {
        let t = [0.0, 1.0];
        let with_gravity = curves(|_| [0.0, 0.05, -0.66, -0.61], &t);
        assert_eq!(EnergyUnit::of(&with_gravity).unwrap().name, "W(0)");
        let a = curves(|t| [0.01 * t, 0.05 - 0.01 * t, 0.0, 0.05], &t);
        let unit = EnergyUnit::of(&a).unwrap();
        assert_eq!((unit.name, unit.value), ("E(0)", 0.05));
        let b = curves(|t| [0.02 * t, 0.05 - 0.02 * t, 0.0, 0.05], &t);
        let d = drift_in(&a, &b, &[1.0], unit.value.abs());
        assert!((d[0].max[0] - 0.2).abs() < 1e-12, "{d:?}");
        assert_eq!(EnergyUnit::of(&curves(|_| [0.0; 4], &t)), None);
    }

    #[test]
    fn malformed_files_are_named() {
        let dir = std::env::temp_dir().join(format!("galmix_energy_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("energy.csv");
        std::fs::write(
            &file,
            "step,time,dt,kinetic,thermal,potential,total\n0,0,0,0,1,-2\n",
        )
        .unwrap();
        let err = EnergyCurves::read(&dir).unwrap_err().to_string();
        assert!(err.contains("line 2") && err.contains("7 fields"), "{err}");
        std::fs::write(&file, "step,time\n").unwrap();
        assert!(EnergyCurves::read(&file)
            .unwrap_err()
            .to_string()
            .contains("header"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
