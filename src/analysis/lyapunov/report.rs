//! A run's contour as `galmix analyze lyapunov` reads it: contour.csv's L(t) of one
//! contour in Myr and kpc with the length removal took out, ΔL on L (and on L + the
//! removed length) for the chosen shear removal, and the report that prints and goes to
//! JSON.

use super::cap::{self, TracerCap};
use super::{fit_linear_shear, fit_log, LinearShearFit, Lyapunov, LINEAR_MIN_SHARE};
use crate::engine::run::CONTOUR_HEADER;
use crate::units::Units;
use crate::{Error, Result};
use serde::Serialize;
use std::fmt;
use std::path::Path;

/// How the shear's growth is taken out of L (module doc; `--shear`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ShearRemoval {
    /// ΔL = L − L_shear, the length rotation alone gives the initial contour.
    Kinematic,
    /// ΔL = L − a − b t from L = a + b t + A e^{λt} fitted over the window.
    Linear,
    /// ΔL = L.
    None,
}

/// How λ is fitted: the shear removal and the window [Myr] (to the last row where `to`
/// is None), ended where `contours.max_tracers` first stopped insertion unless
/// `past_cap`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitWindow {
    pub shear: ShearRemoval,
    pub from: f64,
    pub to: Option<f64>,
    pub past_cap: bool,
}

impl Default for FitWindow {
    /// The thesis's: kinematic removal, from 200 Myr on (§5.1).
    fn default() -> Self {
        FitWindow {
            shear: ShearRemoval::Kinematic,
            from: 200.0,
            to: None,
            past_cap: false,
        }
    }
}

/// One contour's rows of contour.csv in astro units.
#[derive(Clone, Debug, Serialize)]
pub struct LengthSeries {
    /// The run's step of each row.
    pub step: Vec<u64>,
    /// [Myr]
    pub time: Vec<f64>,
    /// L [kpc]
    pub length: Vec<f64>,
    /// The length removal and filament cutting have taken out up to each row [kpc].
    pub removed: Vec<f64>,
}

impl LengthSeries {
    /// Contour `contour`'s rows of the contour.csv at `path` (time and length in the
    /// run's internal units, converted with `units`).
    pub fn read(path: &Path, contour: u32, units: &Units) -> Result<LengthSeries> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let mut lines = text.lines();
        if lines.next() != Some(CONTOUR_HEADER) {
            return Err(Error::format(
                path,
                format!("the header is not `{CONTOUR_HEADER}`"),
            ));
        }
        let mut s = LengthSeries {
            step: vec![],
            time: vec![],
            length: vec![],
            removed: vec![],
        };
        let mut ids = std::collections::BTreeSet::new();
        let mut removed = 0.0;
        for (n, line) in lines.enumerate() {
            let f: Vec<&str> = line.split(',').collect();
            let num = |k: usize| f.get(k).and_then(|x| x.parse::<f64>().ok());
            let bad = || Error::format(path, format!("row {}: `{line}`", n + 2));
            let id = f
                .get(2)
                .and_then(|x| x.parse::<u32>().ok())
                .ok_or_else(bad)?;
            ids.insert(id);
            if id != contour {
                continue;
            }
            let (step, t, l, cut) = (
                f.first()
                    .and_then(|x| x.parse::<u64>().ok())
                    .ok_or_else(bad)?,
                num(1).ok_or_else(bad)?,
                num(3).ok_or_else(bad)?,
                num(8).ok_or_else(bad)?,
            );
            removed += cut * units.length_kpc;
            s.step.push(step);
            s.time.push(t * units.time_myr);
            s.length.push(l * units.length_kpc);
            s.removed.push(removed);
        }
        if s.time.is_empty() {
            return Err(Error::Invalid(format!(
                "{}: no contour {contour} (its contours: {:?})",
                path.display(),
                ids
            )));
        }
        Ok(s)
    }
}

/// ΔL of one length series (L, or L with the removed length added back) and its fit.
#[derive(Clone, Debug, Serialize)]
pub struct Branch {
    /// What the series is: "L" or "L + removed".
    pub label: String,
    pub length: Vec<f64>,
    /// The shear's length at each time: L_shear, a + b t, or 0 [kpc].
    pub shear_length: Vec<f64>,
    pub delta: Vec<f64>,
    /// The nonlinear fit of `linear` removal.
    pub linear: Option<LinearShearFit>,
    pub fit: Lyapunov,
}

impl Branch {
    /// ΔL of `length` with `removal` (`kinematic` taking `l_shear`) and its log fit.
    pub fn new(
        label: &str,
        t: &[f64],
        length: Vec<f64>,
        removal: ShearRemoval,
        l_shear: Option<&[f64]>,
        (from, to): (f64, f64),
    ) -> Branch {
        let mut linear = None;
        let shear_length: Vec<f64> = match (removal, l_shear) {
            (ShearRemoval::Kinematic, Some(ls)) => ls.to_vec(),
            (ShearRemoval::Linear, _) => {
                linear = fit_linear_shear(t, &length, from, to);
                t.iter()
                    .map(|&t| linear.map_or(f64::NAN, |f| f.shear(t)))
                    .collect()
            }
            _ => vec![0.0; t.len()],
        };
        let delta: Vec<f64> = length
            .iter()
            .zip(&shear_length)
            .map(|(l, s)| l - s)
            .collect();
        let share = |f: &LinearShearFit| {
            let k = t.iter().rposition(|&x| x <= to).unwrap_or(0);
            (f.amplitude * (f.lambda * t[k]).exp() / length[k], t[k])
        };
        let fit = match linear {
            Some(f) if f.amplitude > 0.0 && share(&f).0 < LINEAR_MIN_SHARE => {
                let (part, at) = share(&f);
                Lyapunov::none(format!(
                    "the exponential of L = a + b t + A e^(λt) (λ = {:.3e} Myr^-1) is {:.1}% of \
                     L at t = {at:.0} Myr, under the {:.0}% the curvature of the shear's own \
                     growth can make",
                    f.lambda,
                    100.0 * part,
                    100.0 * LINEAR_MIN_SHARE
                ))
            }
            Some(f) if f.amplitude <= 0.0 => Lyapunov::none(format!(
                "the fitted L = a + b t + A e^(λt) has A = {:.3e} kpc <= 0 (λ = {:.3e} Myr^-1): \
                 L bends down, not up, over the window",
                f.amplitude, f.lambda
            )),
            _ => fit_log(t, &delta, &length, from, to),
        };
        let fit = match (fit, linear) {
            (Lyapunov::Growth(f), Some(l)) => Lyapunov::Growth(f.widened(l.sigma_lambda)),
            (fit, _) => fit,
        };
        Branch {
            label: label.into(),
            length,
            shear_length,
            delta,
            linear,
            fit,
        }
    }
}

/// `galmix analyze lyapunov`: a contour's λ and t_d with the shear taken out.
#[derive(Clone, Debug, Serialize)]
pub struct LyapunovReport {
    pub run: String,
    pub contour: u32,
    pub shear: ShearRemoval,
    /// The window fitted [Myr]: the one asked for, ended at the tracer cap unless
    /// `past_cap` was asked.
    pub from: f64,
    pub to: f64,
    /// Where `contours.max_tracers` first stopped insertion, if it did.
    pub tracer_cap: Option<TracerCap>,
    /// Whether the window was ended at `tracer_cap`.
    pub ended_at_cap: bool,
    pub time: Vec<f64>,
    /// L at the last and the first row over L0: the raw stretching.
    pub raw_growth: f64,
    /// Resampling of `kinematic`: pieces per link and whether L_shear converged.
    pub pieces_per_link: Option<usize>,
    pub converged: Option<bool>,
    pub on_length: Branch,
    /// The same on L + the cumulative removed length, when removal took any out by `to`.
    pub with_removed: Option<Branch>,
    /// A disk run's circular orbital period at 2.5 h, the model's 2π R / v_c [Myr]
    /// (`toomre::run_orbital_period`), in which t_d is also given.
    pub orbital_period: Option<f64>,
}

impl LyapunovReport {
    /// Contour `contour` of the run in `run` (its contour.csv, its log.txt for the
    /// tracer cap, and its snapshots for `kinematic`) fitted over `fit`'s window.
    pub fn new(
        run: &Path,
        units: &Units,
        gamma: f64,
        contour: u32,
        fit: FitWindow,
    ) -> Result<LyapunovReport> {
        let series = LengthSeries::read(&run.join("contour.csv"), contour, units)?;
        let t = &series.time;
        let (first, last) = (t[0], t[t.len() - 1]);
        let (shear, from) = (fit.shear, fit.from);
        let tracer_cap = cap::of_run(run, &series.step, t)?;
        let asked = fit.to.unwrap_or(last);
        let to = match tracer_cap {
            Some(c) if !fit.past_cap => asked.min(c.time),
            _ => asked,
        };
        let ended_at_cap = to < asked;
        if let (true, Some(c)) = (ended_at_cap && to <= from, tracer_cap) {
            return Err(Error::Invalid(format!(
                "{}: contours.max_tracers = {} stopped insertion at step {} ({:.1} Myr), \
                 before the window's start at {from} Myr; --past-cap fits past it",
                run.display(),
                c.max_tracers,
                c.step,
                c.time
            )));
        }
        if !t.iter().any(|&x| x >= from && x <= to) {
            return Err(Error::Invalid(format!(
                "{}: contour {contour} has no rows between {from} and {to} Myr (its rows span \
                 {first:.1} to {last:.1} Myr)",
                run.join("contour.csv").display()
            )));
        }
        let (mut pieces_per_link, mut converged, mut l_shear) = (None, None, None);
        if shear == ShearRemoval::Kinematic {
            let (k, _) =
                crate::analysis::shear::kinematic(run, units, gamma, contour, (from, to), last)?;
            pieces_per_link = Some(k.pieces_per_link);
            converged = Some(k.converged);
            l_shear = Some(t.iter().map(|&x| k.length(x)).collect::<Vec<f64>>());
        }
        let window = (from, to);
        let on_length = Branch::new(
            "L",
            t,
            series.length.clone(),
            shear,
            l_shear.as_deref(),
            window,
        );
        let removed_by_to = t
            .iter()
            .zip(&series.removed)
            .filter(|(&x, _)| x <= to)
            .map(|(_, &r)| r)
            .next_back()
            .unwrap_or(0.0);
        let with_removed = (removed_by_to > 0.0).then(|| {
            let restored = series
                .length
                .iter()
                .zip(&series.removed)
                .map(|(l, r)| l + r)
                .collect();
            Branch::new(
                "L + removed",
                t,
                restored,
                shear,
                l_shear.as_deref(),
                window,
            )
        });
        Ok(LyapunovReport {
            run: run.display().to_string(),
            contour,
            shear,
            from,
            to,
            tracer_cap,
            ended_at_cap,
            time: series.time.clone(),
            raw_growth: series.length[t.len() - 1] / series.length[0],
            pieces_per_link,
            converged,
            on_length,
            with_removed,
            orbital_period: crate::analysis::toomre::run_orbital_period(
                crate::config::Params::from_file(&run.join("params.toml"), &[])
                    .ok()
                    .as_ref(),
                run,
            ),
        })
    }
}

impl fmt::Display for LyapunovReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let shear = format!("{:?}", self.shear).to_lowercase();
        writeln!(
            f,
            "# {} contour {}: {} rows, {:.1} to {:.1} Myr; L {:.4} -> {:.4} kpc (x{:.3}); shear removal: {shear}",
            self.run,
            self.contour,
            self.time.len(),
            self.time[0],
            self.time[self.time.len() - 1],
            self.on_length.length[0],
            self.on_length.length[self.time.len() - 1],
            self.raw_growth
        )?;
        if let (Some(k), Some(c)) = (self.pieces_per_link, self.converged) {
            let state = if c { "converged" } else { "NOT converged" };
            writeln!(
                f,
                "# L_shear: {k} pieces per link ({state} to {:e})",
                crate::analysis::shear::CONVERGENCE
            )?;
        }
        write!(f, "# window {:.1} to {:.1} Myr", self.from, self.to)?;
        match self.tracer_cap {
            Some(c) if self.ended_at_cap => writeln!(
                f,
                ", ended at step {} where contours.max_tracers = {} first stopped insertion \
                 (--past-cap to fit beyond)",
                c.step, c.max_tracers
            )?,
            Some(c) if c.time < self.to => writeln!(
                f,
                "; past the tracer cap: contours.max_tracers = {} stopped insertion from \
                 {:.1} Myr, so the contour's gaps are not filled after it",
                c.max_tracers, c.time
            )?,
            _ => writeln!(f)?,
        }
        for b in std::iter::once(&self.on_length).chain(&self.with_removed) {
            if let Some(l) = &b.linear {
                writeln!(
                    f,
                    "{}: L = {:.4} + {:.4e} t + {:.4e} exp({:.5} t) kpc (rms {:.2e} of L; \
                     λ = {:.5} ± {:.5} Myr^-1 (2σ) of this fit)",
                    b.label,
                    l.a,
                    l.b,
                    l.amplitude,
                    l.lambda,
                    l.rms,
                    l.lambda,
                    2.0 * l.sigma_lambda
                )?;
            }
            writeln!(f, "{}: {}", b.label, b.fit)?;
            if let (Some(fit), Some(period)) = (b.fit.fit(), self.orbital_period) {
                writeln!(
                    f,
                    "{}: t_d = {:.4} ± {:.4} (2σ) orbital periods at 2.5 h (the model's \
                     2π R / v_c there, {period:.2} Myr)",
                    b.label,
                    fit.doubling_time / period,
                    2.0 * fit.sigma_doubling_time / period
                )?;
            }
        }
        Ok(())
    }
}
