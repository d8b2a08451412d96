//! The Lyapunov exponent of a contour's stretching (thesis §3.9, §5.1): λ from the
//! least-squares slope of ln ΔL against t over a window, ΔL the length with the shear's
//! growth taken out, and the doubling time t_d = ln 2 / λ (thesis eq. 3.3) with
//! σ_td = (ln 2 / λ²) σ_λ (eq. 3.4).
//!
//! This module owns the fits: [`fit_log`] (the straight line through ln ΔL) and
//! [`fit_linear_shear`] (the `linear` reading of the thesis's "the shearing component of
//! the length of the contour has been subtracted": L(t) = a + b t + A e^{λt} over the
//! window, the linear growth a + b t being the shear's, ΔL = L − a − b t). The `kinematic`
//! reading (the length rotation alone gives the initial contour) is src/analysis/shear.rs.
//!
//! Where the data admit no exponential the outcome is [`Lyapunov::NoGrowth`] with the
//! reason, not a number: ΔL at or below [`DELTA_FLOOR`] L somewhere in the window (the
//! shear models are no more precise than that: f32 snapshot positions, the resampling's
//! convergence), fewer than [`MIN_POINTS`] points, λ < 2 σ_λ (no growth at 2σ), or
//! λ (to − from) < [`MIN_E_FOLDS`] (ΔL grows by less than a few per cent over the window),
//! and for `linear` a fitted exponential of A ≤ 0 or holding under [`LINEAR_MIN_SHARE`]
//! of L at the window's end.

use crate::engine::run::CONTOUR_HEADER;
use crate::units::Units;
use crate::{Error, Result};
use serde::Serialize;
use std::fmt;
use std::path::Path;

/// Fewest points a fit is made from.
pub const MIN_POINTS: usize = 5;
/// ΔL at or below this fraction of L is indistinguishable from no ΔL.
pub const DELTA_FLOOR: f64 = 1e-4;
/// Fewest e-folds of ΔL over the window that count as growth.
pub const MIN_E_FOLDS: f64 = 0.05;
/// `linear`: the least share of L the fitted exponential must hold at the window's end.
/// L_shear of a contour spanning radii is not a straight line in t (it curves as the
/// contour winds up: convex by some 5% over 200-500 Myr in the no-chaos disk of
/// tests/lyapunov.rs), and a + b t leaves that curvature to A e^{λt}.
pub const LINEAR_MIN_SHARE: f64 = 0.1;

/// A fitted exponential: λ and t_d with their standard errors [Myr^-1, Myr].
#[derive(Clone, Debug, Serialize)]
pub struct LyapunovFit {
    /// λ [Myr^-1] and its standard error from the fit's residuals.
    pub lambda: f64,
    pub sigma_lambda: f64,
    /// t_d = ln 2 / λ [Myr] (eq. 3.3) and σ_td = (ln 2 / λ²) σ_λ (eq. 3.4).
    pub doubling_time: f64,
    pub sigma_doubling_time: f64,
    /// ln ΔL at t = 0 of the fitted line (ΔL in kpc).
    pub intercept: f64,
    /// The times of the window's first and last points [Myr].
    pub from: f64,
    pub to: f64,
    pub points: usize,
    pub r_squared: f64,
}

impl LyapunovFit {
    /// The fit with σ_λ no smaller than `sigma` (and σ_td to match, eq. 3.4). The `linear`
    /// removal's log fit takes a and b as exact; the nonlinear fit's σ_λ carries what
    /// trading them against A and λ leaves uncertain.
    fn widened(mut self, sigma: f64) -> LyapunovFit {
        if sigma > self.sigma_lambda {
            self.sigma_lambda = sigma;
            self.sigma_doubling_time = std::f64::consts::LN_2 / (self.lambda * self.lambda) * sigma;
        }
        self
    }
}

/// What a series of ΔL gives: an exponent, or why it admits none.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum Lyapunov {
    Growth(LyapunovFit),
    NoGrowth { reason: String },
}

impl Lyapunov {
    fn none(reason: String) -> Lyapunov {
        Lyapunov::NoGrowth { reason }
    }

    pub fn fit(&self) -> Option<&LyapunovFit> {
        match self {
            Lyapunov::Growth(f) => Some(f),
            Lyapunov::NoGrowth { .. } => None,
        }
    }
}

/// Least squares of ln ΔL on t for t in [`from`, `to`] [Myr]; `length` is L (same times),
/// the scale of [`DELTA_FLOOR`].
pub fn fit_log(t: &[f64], delta: &[f64], length: &[f64], from: f64, to: f64) -> Lyapunov {
    let window: Vec<usize> = (0..t.len())
        .filter(|&i| t[i] >= from && t[i] <= to)
        .collect();
    if window.len() < MIN_POINTS {
        return Lyapunov::none(format!(
            "{} points in the window {from} to {to} Myr; a fit needs at least {MIN_POINTS}",
            window.len()
        ));
    }
    if let Some(&i) = window
        .iter()
        .find(|&&i| delta[i].is_nan() || delta[i] <= DELTA_FLOOR * length[i].abs())
    {
        return Lyapunov::none(format!(
            "ΔL = {:.3e} kpc at t = {:.1} Myr is at or below {DELTA_FLOOR:e} L (L = {:.4} kpc): \
             the length holds no more than the shear gives it",
            delta[i], t[i], length[i]
        ));
    }
    let x: Vec<f64> = window.iter().map(|&i| t[i]).collect();
    let y: Vec<f64> = window.iter().map(|&i| delta[i].ln()).collect();
    let line = straight_line(&x, &y);
    let span = x[x.len() - 1] - x[0];
    if line.slope < 2.0 * line.sigma_slope {
        return Lyapunov::none(format!(
            "λ = {:.3e} ± {:.1e} Myr^-1 (2σ) is not above zero at 2σ",
            line.slope,
            2.0 * line.sigma_slope
        ));
    }
    if line.slope * span < MIN_E_FOLDS {
        return Lyapunov::none(format!(
            "λ = {:.3e} Myr^-1 makes ΔL grow by only {:.1}% over the {span:.0} Myr window",
            line.slope,
            100.0 * (line.slope * span).exp_m1()
        ));
    }
    let ln2 = std::f64::consts::LN_2;
    Lyapunov::Growth(LyapunovFit {
        lambda: line.slope,
        sigma_lambda: line.sigma_slope,
        doubling_time: ln2 / line.slope,
        sigma_doubling_time: ln2 / (line.slope * line.slope) * line.sigma_slope,
        intercept: line.intercept,
        from: x[0],
        to: x[x.len() - 1],
        points: x.len(),
        r_squared: line.r_squared,
    })
}

/// y = intercept + slope x by least squares, the slope's standard error from the
/// residuals (n − 2 degrees of freedom) and R².
struct Line {
    slope: f64,
    sigma_slope: f64,
    intercept: f64,
    r_squared: f64,
}

fn straight_line(x: &[f64], y: &[f64]) -> Line {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let syy: f64 = y.iter().map(|b| (b - my).powi(2)).sum();
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let ss_res: f64 = x
        .iter()
        .zip(y)
        .map(|(a, b)| (b - intercept - slope * a).powi(2))
        .sum();
    Line {
        slope,
        sigma_slope: (ss_res / (n - 2.0) / sxx).sqrt(),
        intercept,
        r_squared: if syy > 0.0 { 1.0 - ss_res / syy } else { 1.0 },
    }
}

/// L(t) = a + b t + A e^{λ t} fitted over a window (`linear` shear removal).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct LinearShearFit {
    /// a [kpc], b [kpc/Myr], A [kpc] (the amplitude at t = 0), λ [Myr^-1].
    pub a: f64,
    pub b: f64,
    pub amplitude: f64,
    pub lambda: f64,
    /// λ's standard error over all four parameters.
    pub sigma_lambda: f64,
    /// rms of (L − the model) / L over the window.
    pub rms: f64,
}

impl LinearShearFit {
    /// The shear's part of the model, a + b t [kpc].
    pub fn shear(&self, t: f64) -> f64 {
        self.a + self.b * t
    }
}

/// Grid points of the scan in λ before the golden-section refinement.
const LAMBDA_GRID: usize = 240;
/// The scan spans λ (to − from) from 1/50 to 50 e-folds.
const E_FOLDS_RANGE: (f64, f64) = (0.02, 50.0);

/// Nonlinear least squares (relative residuals) of L(t) = a + b t + A e^{λ t} over t in
/// [`from`, `to`]: for
/// fixed λ the model is linear in (a, b, A) (3x3 normal equations), so λ is scanned on a
/// log grid and refined by golden section about the best grid point. `None` with fewer
/// than [`MIN_POINTS`] points in the window.
pub fn fit_linear_shear(t: &[f64], length: &[f64], from: f64, to: f64) -> Option<LinearShearFit> {
    let (x, y): (Vec<f64>, Vec<f64>) = t
        .iter()
        .zip(length)
        .filter(|(&ti, _)| ti >= from && ti <= to)
        .map(|(&a, &b)| (a, b))
        .unzip();
    if x.len() < MIN_POINTS {
        return None;
    }
    let (t0, span) = (x[0], x[x.len() - 1] - x[0]);
    if span <= 0.0 {
        return None;
    }
    let cost = |lambda: f64| linear_in_abc(&x, &y, t0, lambda).map_or(f64::INFINITY, |s| s.3);
    let grid: Vec<f64> = (0..LAMBDA_GRID)
        .map(|k| {
            let f = k as f64 / (LAMBDA_GRID - 1) as f64;
            E_FOLDS_RANGE.0 * (E_FOLDS_RANGE.1 / E_FOLDS_RANGE.0).powf(f) / span
        })
        .collect();
    let best = (0..grid.len())
        .min_by(|&i, &j| cost(grid[i]).total_cmp(&cost(grid[j])))
        .unwrap_or(0);
    let lo = grid[best.saturating_sub(1)];
    let hi = grid[(best + 1).min(grid.len() - 1)];
    let lambda = golden_section(cost, lo, hi);
    let (a, b, a_exp, ss) = linear_in_abc(&x, &y, t0, lambda)?;
    let sigma_lambda = sigma_lambda_nonlinear(&x, &y, t0, [a, b, a_exp, lambda]);
    Some(LinearShearFit {
        sigma_lambda,
        // a + b (t − t0) + A' e^{λ (t − t0)} written about t = 0
        a: a - b * t0,
        b,
        amplitude: a_exp * (-lambda * t0).exp(),
        lambda,
        rms: (ss / x.len() as f64).sqrt(),
    })
}

/// For fixed λ: (a, b, A, the sum of squared relative residuals) of y = a + b τ +
/// A e^{λ τ}, τ = t − t0 (τ keeps the normal equations well scaled), each point weighted
/// by 1/y²: a stretching contour's length wanders in proportion to itself, and unweighted
/// the last few points of the exponential would fix λ alone.
fn linear_in_abc(x: &[f64], y: &[f64], t0: f64, lambda: f64) -> Option<(f64, f64, f64, f64)> {
    let basis = |t: f64| [1.0, t - t0, (lambda * (t - t0)).exp()];
    let mut m = [[0.0; 3]; 3];
    let mut r = [0.0; 3];
    for (&t, &l) in x.iter().zip(y) {
        let (f, w) = (basis(t), 1.0 / (l * l));
        for i in 0..3 {
            r[i] += w * f[i] * l;
            for j in 0..3 {
                m[i][j] += w * f[i] * f[j];
            }
        }
    }
    let c = solve(m, r)?;
    let ss = x
        .iter()
        .zip(y)
        .map(|(&t, &l)| {
            let f = basis(t);
            ((l - c[0] * f[0] - c[1] * f[1] - c[2] * f[2]) / l).powi(2)
        })
        .sum();
    Some((c[0], c[1], c[2], ss))
}

/// m c = r by Gaussian elimination with partial pivoting; `None` when singular.
fn solve<const N: usize>(mut m: [[f64; N]; N], mut r: [f64; N]) -> Option<[f64; N]> {
    let scale = m.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs()));
    for col in 0..N {
        let pivot = (col..N).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        if m[pivot][col].abs() <= 1e-14 * scale {
            return None;
        }
        m.swap(col, pivot);
        r.swap(col, pivot);
        for row in col + 1..N {
            let f = m[row][col] / m[col][col];
            for k in col..N {
                m[row][k] -= f * m[col][k];
            }
            r[row] -= f * r[col];
        }
    }
    let mut c = [0.0; N];
    for row in (0..N).rev() {
        let s: f64 = (row + 1..N).map(|k| m[row][k] * c[k]).sum();
        c[row] = (r[row] - s) / m[row][row];
    }
    Some(c)
}

/// The standard error of λ of the weighted fit (a, b, A at τ = 0, λ) of y on x: from the
/// covariance s² (Jᵀ W J)^-1 of all four parameters, s² the weighted residual variance
/// on n − 4 degrees of freedom (a and b traded against A and λ widen it).
fn sigma_lambda_nonlinear(x: &[f64], y: &[f64], t0: f64, [a, b, amp, lambda]: [f64; 4]) -> f64 {
    let mut m = [[0.0; 4]; 4];
    let mut ss = 0.0;
    for (&t, &l) in x.iter().zip(y) {
        let (tau, w) = (t - t0, 1.0 / (l * l));
        let e = (lambda * tau).exp();
        let j = [1.0, tau, e, amp * tau * e];
        ss += w * (l - a - b * tau - amp * e).powi(2);
        for p in 0..4 {
            for q in 0..4 {
                m[p][q] += w * j[p] * j[q];
            }
        }
    }
    let dof = x.len().saturating_sub(4).max(1) as f64;
    solve(m, [0.0, 0.0, 0.0, 1.0]).map_or(f64::INFINITY, |c| (ss / dof * c[3]).max(0.0).sqrt())
}

/// The minimum of `f` on [lo, hi] by golden-section search (to 1e-10 of the bracket).
fn golden_section(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut fc, mut fd) = (f(c), f(d));
    let tol = 1e-10 * (hi - lo).abs();
    while (hi - lo).abs() > tol {
        if fc < fd {
            hi = d;
            (d, fd) = (c, fc);
            c = hi - g * (hi - lo);
            fc = f(c);
        } else {
            lo = c;
            (c, fc) = (d, fd);
            d = lo + g * (hi - lo);
            fd = f(d);
        }
    }
    0.5 * (lo + hi)
}

impl fmt::Display for LyapunovFit {
    /// As thesis Tables 3.10 and 5.2: λ and t_d with 2σ.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "λ = {:.5} ± {:.5} Myr^-1 (2σ), t_d = {:.1} ± {:.1} Myr (2σ); \
             {} points, {:.0} to {:.0} Myr, R² = {:.4}",
            self.lambda,
            2.0 * self.sigma_lambda,
            self.doubling_time,
            2.0 * self.sigma_doubling_time,
            self.points,
            self.from,
            self.to,
            self.r_squared
        )
    }
}

impl fmt::Display for Lyapunov {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Lyapunov::Growth(fit) => write!(f, "{fit}"),
            Lyapunov::NoGrowth { reason } => write!(f, "no exponential growth: {reason}"),
        }
    }
}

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

/// One contour's rows of contour.csv in astro units.
#[derive(Clone, Debug, Serialize)]
pub struct LengthSeries {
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
            let (t, l, cut) = (
                num(1).ok_or_else(bad)?,
                num(3).ok_or_else(bad)?,
                num(8).ok_or_else(bad)?,
            );
            removed += cut * units.length_kpc;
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
    /// The window asked for [Myr].
    pub from: f64,
    pub to: f64,
    pub time: Vec<f64>,
    /// L at the last and the first row over L0: the raw stretching.
    pub raw_growth: f64,
    /// Resampling of `kinematic`: pieces per link and whether L_shear converged.
    pub pieces_per_link: Option<usize>,
    pub converged: Option<bool>,
    pub on_length: Branch,
    /// The same on L + the cumulative removed length, when removal took any out by `to`.
    pub with_removed: Option<Branch>,
}

impl LyapunovReport {
    /// Contour `contour` of the run in `run` (its contour.csv, and its snapshots for
    /// `kinematic`) fitted over [`from`, `to`] [Myr] (`to`: the last row).
    pub fn new(
        run: &Path,
        units: &Units,
        gamma: f64,
        contour: u32,
        shear: ShearRemoval,
        (from, to): (f64, Option<f64>),
    ) -> Result<LyapunovReport> {
        let series = LengthSeries::read(&run.join("contour.csv"), contour, units)?;
        let t = &series.time;
        let (first, last) = (t[0], t[t.len() - 1]);
        let to = to.unwrap_or(last);
        if !t.iter().any(|&x| x >= from && x <= to) {
            return Err(Error::Invalid(format!(
                "{}: contour {contour} has no rows between {from} and {to} Myr (its rows span \
                 {first:.1} to {last:.1} Myr)",
                run.join("contour.csv").display()
            )));
        }
        let (mut pieces_per_link, mut converged, mut l_shear) = (None, None, None);
        if shear == ShearRemoval::Kinematic {
            let (k, _) = super::shear::kinematic(run, units, gamma, contour, (from, to), last)?;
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
            .last()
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
            time: series.time.clone(),
            raw_growth: series.length[t.len() - 1] / series.length[0],
            pieces_per_link,
            converged,
            on_length,
            with_removed,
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
                super::shear::CONVERGENCE
            )?;
        }
        writeln!(f, "# window {:.1} to {:.1} Myr", self.from, self.to)?;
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
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn times(n: usize, from: f64, to: f64) -> Vec<f64> {
        (0..n)
            .map(|k| from + (to - from) * k as f64 / (n - 1) as f64)
            .collect()
    }

    #[test]
    fn exact_exponential_gives_its_exponent() {
        let t = times(41, 0.0, 400.0);
        let delta: Vec<f64> = t.iter().map(|&t| 0.3 * (0.015 * t).exp()).collect();
        let length = vec![1.0; t.len()];
        let fit = fit_log(&t, &delta, &length, 200.0, 400.0);
        let fit = fit.fit().expect("growth");
        assert!((fit.lambda - 0.015).abs() < 1e-12, "{fit}");
        assert!(fit.sigma_lambda < 1e-12);
        assert_eq!(fit.points, 21);
        assert!((fit.doubling_time - std::f64::consts::LN_2 / 0.015).abs() < 1e-9);
        assert!((fit.intercept - 0.3f64.ln()).abs() < 1e-9);
        assert!((fit.r_squared - 1.0).abs() < 1e-12);
    }

    /// The slope's standard error is the textbook one: for residuals ±e alternating on
    /// equally spaced x, σ_b² = Σe² / (n − 2) / Sxx.
    #[test]
    fn standard_error_from_the_residuals() {
        let t = times(10, 0.0, 9.0);
        let delta: Vec<f64> = t
            .iter()
            .enumerate()
            .map(|(k, &t)| (0.5 * t + if k % 2 == 0 { 0.01 } else { -0.01 }).exp())
            .collect();
        let fit = fit_log(&t, &delta, &vec![1.0; 10], 0.0, 9.0);
        let fit = fit.fit().unwrap();
        let line = straight_line(&t, &delta.iter().map(|d| d.ln()).collect::<Vec<_>>());
        let ss: f64 = t
            .iter()
            .zip(&delta)
            .map(|(&x, d)| (d.ln() - line.intercept - line.slope * x).powi(2))
            .sum();
        let sxx: f64 = t.iter().map(|x| (x - 4.5).powi(2)).sum();
        assert!((fit.sigma_lambda - (ss / 8.0 / sxx).sqrt()).abs() < 1e-15);
        assert!(
            (fit.sigma_doubling_time - std::f64::consts::LN_2 / 0.25 * fit.sigma_lambda).abs()
                < 1e-3
        );
    }

    #[test]
    fn refuses_what_admits_no_exponential() {
        let t = times(21, 200.0, 400.0);
        let length = vec![10.0; 21];
        let mut delta = vec![1.0; 21];
        delta[4] = -0.1;
        let say = |o: Lyapunov| o.to_string();
        assert!(say(fit_log(&t, &delta, &length, 200.0, 400.0)).contains("at or below"));
        assert!(say(fit_log(&t, &vec![1.0; 21], &length, 200.0, 203.0)).contains("at least 5"));
        // flat ΔL with noise: not above zero at 2σ
        let flat: Vec<f64> = (0..21).map(|k| 1.0 + 0.01 * ((k * 7) % 5) as f64).collect();
        assert!(say(fit_log(&t, &flat, &length, 200.0, 400.0)).starts_with("no exponential growth"));
        // a clean but tiny exponent
        let tiny: Vec<f64> = t.iter().map(|&t| (1e-5 * t).exp()).collect();
        assert!(say(fit_log(&t, &tiny, &length, 200.0, 400.0)).contains("grow by only"));
    }

    #[test]
    fn linear_shear_fit_recovers_all_four() {
        let t = times(61, 0.0, 400.0);
        let length: Vec<f64> = t
            .iter()
            .map(|&t| 3.0 + 0.02 * t + 0.05 * (0.015 * t).exp())
            .collect();
        let fit = fit_linear_shear(&t, &length, 200.0, 400.0).unwrap();
        assert!((fit.lambda - 0.015).abs() < 1e-7, "{fit:?}");
        assert!((fit.a - 3.0).abs() < 1e-4, "{fit:?}");
        assert!((fit.b - 0.02).abs() < 1e-6, "{fit:?}");
        assert!((fit.amplitude - 0.05).abs() < 1e-6, "{fit:?}");
        assert!(fit.rms < 1e-8);
        assert!(fit_linear_shear(&t, &length, 200.0, 220.0).is_none());
    }

    #[test]
    fn solve_solves() {
        let m = [[4.0, 1.0, 2.0], [1.0, 3.0, 0.5], [2.0, 0.5, 5.0]];
        let c = [1.0, -2.0, 0.5];
        let r = [0, 1, 2].map(|i| (0..3).map(|j| m[i][j] * c[j]).sum::<f64>());
        let got = solve(m, r).unwrap();
        assert!((0..3).all(|i| (got[i] - c[i]).abs() < 1e-12));
        assert!(solve3(
            [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]],
            [1.0; 3]
        )
        .is_none());
    }
}
