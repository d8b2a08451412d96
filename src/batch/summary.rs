//! A sweep's summary, read back from its directory: per row its status, the time and step
//! reached, wall time and max |dE/E0| (energy.csv, the manifest), and where the run has
//! them a disk's initial Toomre Q at 2.5 h (toomre.csv, as Table 3.1 gives it, so that a
//! sweep over models reads as λ against Q), the gas mass below the Jeans mass of its
//! kernel in the last snapshot (src/sph/jeans.rs: where its clumps are numerical), its
//! contour's λ and t_d (`galmix analyze lyapunov`'s library on contour 0, by default with
//! its kinematic shear removal over the window from 200 Myr to the last row,
//! [`FitWindow`]), the model's orbital period at 2.5 h (toomre.csv) and t_d in it, and
//! the first Type I and Type II tracer times (`galmix analyze tracers`'s, its defaults).

use super::row_state::{inspect, RowState};
use super::{failures, Sweep};
use crate::analysis::energy_curves::EnergyCurves;
pub use crate::analysis::lyapunov::FitWindow;
use crate::analysis::lyapunov::LyapunovReport;
use crate::analysis::toomre;
use crate::analysis::tracer_errors::{analyze_run, DetectionOptions};
use crate::config::Params;
use crate::sph::jeans;
use crate::Result;
use std::fmt;
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    Done,
    Partial,
    Failed,
    NotStarted,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Done => "done",
            Status::Partial => "partial",
            Status::Failed => "failed",
            Status::NotStarted => "not started",
        }
    }
}

/// λ [1/Myr] ± σ and t_d [Myr] ± σ (thesis eqs. 3.3, 3.4).
#[derive(Clone, Debug, PartialEq)]
pub struct Exponent {
    pub lambda: f64,
    pub sigma_lambda: f64,
    pub doubling_time: f64,
    pub sigma_doubling_time: f64,
    /// Where the tracer cap bound within the window asked for: how the fit met it.
    pub cap_note: Option<String>,
}

/// A measurement, or why there is none (short).
pub type Measured<T> = std::result::Result<T, String>;

#[derive(Clone, Debug, PartialEq)]
pub struct RowSummary {
    pub name: String,
    pub status: Status,
    /// The last energy.csv row's time [parameter time unit] and step.
    pub time: Option<f64>,
    pub time_unit: &'static str,
    pub steps: Option<u64>,
    /// Of the finished run's last segment.
    pub wall_seconds: Option<f64>,
    pub max_energy_error: Option<f64>,
    /// A disk's combined Q at 2.5 h at the start: measured from its particles, and the
    /// model's (thesis eqs. 1.3-1.5).
    pub toomre_q: Option<(f64, f64)>,
    /// A disk's circular orbital period at 2.5 h, the model's 2π R / v_c [Myr]: the
    /// time unit in which disks of different rotation compare (t_d / T_orb).
    pub orbital_period: Option<f64>,
    /// Of a self-gravitating run's gas mass, the part below the Jeans mass of its kernel
    /// in the last snapshot.
    pub jeans_unresolved: Option<f64>,
    pub lyapunov: Measured<Exponent>,
    /// First appearance of a Type I / Type II error over all contours [Myr].
    pub first_type_i: Measured<f64>,
    pub first_type_ii: Measured<f64>,
    /// The error of a failed row, or what a partial directory holds.
    pub note: String,
}

impl RowSummary {
    /// t_d in orbital periods at 2.5 h, where both are known.
    pub fn orbits(&self) -> Option<f64> {
        let t_d = self.lyapunov.as_ref().ok()?.doubling_time;
        Some(t_d / self.orbital_period?)
    }
}

/// The summary of every row of `sweep` in `dir`, from what is on disk, λ fitted by
/// [`FitWindow::default`].
pub fn summarize(sweep: &Sweep, dir: &Path) -> Vec<RowSummary> {
    summarize_with(sweep, dir, FitWindow::default())
}

/// [`summarize`] with λ fitted by `fit`.
pub fn summarize_with(sweep: &Sweep, dir: &Path, fit: FitWindow) -> Vec<RowSummary> {
    (0..sweep.rows.len())
        .map(|i| row_summary(sweep, dir, i, fit))
        .collect()
}

fn row_summary(sweep: &Sweep, dir: &Path, i: usize, fit: FitWindow) -> RowSummary {
    let name = sweep.rows[i].name.clone();
    let root = dir.join(&name);
    let failure = failures::read(dir, &name);
    let mut s = RowSummary {
        name,
        status: Status::NotStarted,
        time: None,
        time_unit: "",
        steps: None,
        wall_seconds: None,
        max_energy_error: None,
        toomre_q: None,
        orbital_period: None,
        jeans_unresolved: None,
        lyapunov: Err("not run".into()),
        first_type_i: Err("not run".into()),
        first_type_ii: Err("not run".into()),
        note: String::new(),
    };
    let params = match sweep.params(i) {
        Ok(p) => p,
        Err(e) => {
            s.status = Status::Failed;
            s.note = e.to_string();
            return s;
        }
    };
    let state = inspect(&root, &params);
    s.status = match (&state, &failure) {
        (RowState::Done(_), _) => Status::Done,
        (_, Some(_)) => Status::Failed,
        (RowState::NotStarted, None) => Status::NotStarted,
        _ => Status::Partial,
    };
    if let RowState::StartAgain { why } = &state {
        s.note = why.clone();
    }
    if let Some(f) = failure.filter(|_| s.status == Status::Failed) {
        s.note = f;
    }
    if let RowState::Done(f) = &state {
        s.wall_seconds = Some(f.wall_seconds);
        if f.ended_at_cap {
            s.note =
                "ended where contours.max_tracers first bound (contours.at_cap = \"end\")".into();
        }
    }
    if matches!(state, RowState::Done(_) | RowState::Resume { .. }) {
        measure(&root, &params, fit, &mut s);
    }
    s
}

/// The measurements of the run in `root` (its own parameters' units).
fn measure(root: &Path, params: &Params, fit: FitWindow, s: &mut RowSummary) {
    let units = params.units.resolve();
    s.time_unit = units.time_unit_name();
    if let Some((step, time, err)) = energy_reached(&root.join("energy.csv")) {
        s.steps = Some(step);
        s.time = Some(units.internal_time_to_param(time));
        s.max_energy_error = Some(err);
    }
    let table = std::fs::read_to_string(root.join("toomre.csv")).ok();
    s.toomre_q = table
        .as_deref()
        .and_then(|t| toomre::read_combined_at(t, 2.5));
    s.orbital_period = toomre::run_orbital_period(Some(params), root);
    s.jeans_unresolved = jeans_unresolved(root, params);
    s.lyapunov = if root.join("contour.csv").exists() {
        lyapunov(root, params, fit)
    } else {
        Err("no contour".into())
    };
    let first = |kind: u8, report: &crate::analysis::tracer_errors::TracerErrorReport| {
        report
            .first
            .iter()
            .filter(|f| f.error_type == kind)
            .map(|f| f.time_myr)
            .min_by(f64::total_cmp)
            .ok_or_else(|| "none".to_string())
    };
    match analyze_run(root, DetectionOptions::default()) {
        Ok((r, _)) if r.tracers_seen == 0 => {
            s.first_type_i = Err("no tracers".into());
            s.first_type_ii = Err("no tracers".into());
        }
        Ok((r, _)) => {
            s.first_type_i = first(1, &r);
            s.first_type_ii = first(2, &r);
        }
        Err(e) => {
            s.first_type_i = Err(short(&e.to_string()));
            s.first_type_ii = Err(short(&e.to_string()));
        }
    }
}

fn lyapunov(root: &Path, params: &Params, fit: FitWindow) -> Measured<Exponent> {
    let units = params.units.resolve();
    let report = LyapunovReport::new(root, &units, params.sph.gamma, 0, fit)
        .map_err(|e| short(&e.to_string()))?;
    let cap_note = report.tracer_cap.and_then(|c| {
        if report.ended_at_cap {
            Some(format!(
                "fitted to {:.1} Myr, where contours.max_tracers = {} first stopped insertion",
                c.time, c.max_tracers
            ))
        } else {
            (c.time < report.to).then(|| {
                format!(
                    "fitted past the tracer cap (contours.max_tracers = {} from {:.1} Myr)",
                    c.max_tracers, c.time
                )
            })
        }
    });
    match report.on_length.fit.fit() {
        Some(f) => Ok(Exponent {
            lambda: f.lambda,
            sigma_lambda: f.sigma_lambda,
            doubling_time: f.doubling_time,
            sigma_doubling_time: f.sigma_doubling_time,
            cap_note,
        }),
        None => Err(match &report.on_length.fit {
            crate::analysis::lyapunov::Lyapunov::NoGrowth { reason } => short(reason),
            _ => "no fit".into(),
        }),
    }
}

/// The gas mass fraction below the Jeans mass of its kernel in the run's last snapshot;
/// None without self-gravity, gas or a snapshot.
fn jeans_unresolved(root: &Path, params: &Params) -> Option<f64> {
    let last = crate::io::snapshot::run_snapshots(root).ok()?.pop()?;
    let s = crate::io::snapshot::read(&last, &params.units.resolve(), params.sph.gamma).ok()?;
    let c = jeans::of_run(&s.particles, params)?;
    (c.gas > 0).then_some(c.unresolved_mass_fraction)
}

/// A reason cut to its first clause, without the file it names.
fn short(reason: &str) -> String {
    let tail = reason.rsplit(".csv: ").next().unwrap_or(reason);
    let clause = tail.split([';', '(']).next().unwrap_or(tail).trim();
    clause.chars().take(60).collect()
}

/// The last row of energy.csv: its step, time, and the largest |E - E0| / |E0|.
fn energy_reached(path: &Path) -> Option<(u64, f64, f64)> {
    let c = EnergyCurves::read(path).ok()?;
    Some((*c.step.last()?, *c.time.last()?, c.max_relative_error()))
}

pub const SUMMARY_HEADER: &str = "row,status,time,time_unit,steps,wall_s,max_de_e0,toomre_q_2p5h,toomre_q_2p5h_model,jeans_unresolved_mass_fraction,lambda_per_myr,sigma_lambda,t_d_myr,sigma_t_d,t_orb_2p5h_myr,t_d_over_t_orb,first_type_i_myr,first_type_ii_myr,note";

/// `dir/summary.csv`: [`SUMMARY_HEADER`], one line per row, empty fields where a
/// measurement is missing (its reason in `note`).
pub fn write_summary(dir: &Path, rows: &[RowSummary]) -> Result<()> {
    let opt = |x: Option<String>| x.unwrap_or_default();
    let mut text = format!("{SUMMARY_HEADER}\n");
    for r in rows {
        let l = r.lyapunov.as_ref().ok();
        let mut notes = vec![r.note.clone()];
        if let Some(c) = l.and_then(|l| l.cap_note.as_ref()) {
            notes.push(format!("lambda {c}"));
        }
        for (what, m) in [
            ("lambda", r.lyapunov.as_ref().err()),
            ("type I", r.first_type_i.as_ref().err()),
            ("type II", r.first_type_ii.as_ref().err()),
        ] {
            if let Some(m) = m {
                notes.push(format!("{what}: {m}"));
            }
        }
        notes.retain(|n| !n.is_empty());
        let note = notes.join("; ").replace(['"', '\n'], "'");
        let fields = [
            r.name.clone(),
            r.status.name().into(),
            opt(r.time.map(|t| format!("{t:e}"))),
            r.time_unit.into(),
            opt(r.steps.map(|s| s.to_string())),
            opt(r.wall_seconds.map(|w| format!("{w:.3}"))),
            opt(r.max_energy_error.map(|e| format!("{e:e}"))),
            opt(r.toomre_q.map(|q| format!("{}", q.0))),
            opt(r.toomre_q.map(|q| format!("{}", q.1))),
            opt(r.jeans_unresolved.map(|f| format!("{f}"))),
            opt(l.map(|l| format!("{:e}", l.lambda))),
            opt(l.map(|l| format!("{:e}", l.sigma_lambda))),
            opt(l.map(|l| format!("{:e}", l.doubling_time))),
            opt(l.map(|l| format!("{:e}", l.sigma_doubling_time))),
            opt(r.orbital_period.map(|t| format!("{t:e}"))),
            opt(r.orbits().map(|n| format!("{n:e}"))),
            opt(r.first_type_i.as_ref().ok().map(|t| format!("{t:e}"))),
            opt(r.first_type_ii.as_ref().ok().map(|t| format!("{t:e}"))),
            format!("\"{note}\""),
        ];
        text += &fields.join(",");
        text.push('\n');
    }
    super::write_shared(&dir.join("summary.csv"), &text)
}

/// The summary as the printed table, each missing measurement `-` and its reason below.
pub struct SummaryTable<'a>(pub &'a [RowSummary]);

impl fmt::Display for SummaryTable<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{:<12} {:<11} {:>10} {:>8} {:>9} {:>10} {:>7} {:>6} {:>10} {:>16} {:>9} {:>8} {:>8}",
            "row",
            "status",
            "time",
            "steps",
            "wall [s]",
            "max|dE/E0|",
            "Q(2.5h)",
            "Jeans",
            "λ [1/Myr]",
            "t_d [Myr]",
            "t_d/T_orb",
            "Type I",
            "Type II"
        )?;
        let dash = || "-".to_string();
        let mut reasons = Vec::new();
        for r in self.0 {
            let l = r.lyapunov.as_ref().ok();
            let time = r
                .time
                .map_or_else(dash, |t| format!("{t:.2} {}", r.time_unit));
            writeln!(
                f,
                "{:<12} {:<11} {:>10} {:>8} {:>9} {:>10} {:>7} {:>6} {:>10} {:>16} {:>9} {:>8} {:>8}",
                r.name,
                r.status.name(),
                time,
                r.steps.map_or_else(dash, |s| s.to_string()),
                r.wall_seconds.map_or_else(dash, |w| format!("{w:.1}")),
                r.max_energy_error.map_or_else(dash, |e| format!("{e:.3e}")),
                r.toomre_q.map_or_else(dash, |q| format!("{:.3}", q.1)),
                r.jeans_unresolved
                    .map_or_else(dash, |f| format!("{:.0}%", 100.0 * f)),
                l.map_or_else(dash, |l| format!("{:.3e}", l.lambda)),
                l.map_or_else(dash, |l| format!(
                    "{:.1} ± {:.1}",
                    l.doubling_time,
                    2.0 * l.sigma_doubling_time
                )),
                r.orbits().map_or_else(dash, |n| format!("{n:.3}")),
                r.first_type_i
                    .as_ref()
                    .map_or_else(|_| dash(), |t| format!("{t:.1}")),
                r.first_type_ii
                    .as_ref()
                    .map_or_else(|_| dash(), |t| format!("{t:.1}")),
            )?;
            if !r.note.is_empty() {
                reasons.push(format!("{}: {}", r.name, r.note));
            }
            if let Some(c) = l.and_then(|l| l.cap_note.as_ref()) {
                reasons.push(format!("{}: λ {c}", r.name));
            }
            if r.status == Status::Done || r.status == Status::Partial {
                let mut why = Vec::new();
                for (what, m) in [
                    ("λ", &r.lyapunov.as_ref().err()),
                    ("Type I", &r.first_type_i.as_ref().err()),
                    ("Type II", &r.first_type_ii.as_ref().err()),
                ] {
                    if let Some(m) = m {
                        why.push(format!("{what} - {m}"));
                    }
                }
                if !why.is_empty() {
                    reasons.push(format!("{}: {}", r.name, why.join("; ")));
                }
            }
        }
        for line in reasons {
            writeln!(f, "  {line}")?;
        }
        Ok(())
    }
}
