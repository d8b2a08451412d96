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
//! The `linear` fit weights each point by 1/L² (a stretching contour's length wanders in
//! proportion to itself), and its λ's standard error is the larger of the log fit's and
//! the nonlinear fit's (from the covariance of a, b, A and λ together: the log fit of ΔL
//! takes a and b as exact).
//!
//! Removal: contour.csv's `length_removed` is the length each step's removal and
//! filament cutting took out of the contour. The thesis's contour had neither, so its L
//! is the one here plus all that was taken out; [`LyapunovReport`] fits L and, where
//! anything was taken out by the window's end, L + the cumulative removed length too
//! (the same shear removed from both).
//!
//! Where the data admit no exponential the outcome is [`Lyapunov::NoGrowth`] with the
//! reason, not a number: ΔL at or below [`DELTA_FLOOR`] L somewhere in the window (the
//! shear models are no more precise than that: f32 snapshot positions, the resampling's
//! convergence), fewer than [`MIN_POINTS`] points, λ < 2 σ_λ (no growth at 2σ), or
//! λ (to − from) < [`MIN_E_FOLDS`] (ΔL grows by less than a few per cent over the window),
//! and for `linear` a fitted exponential of A ≤ 0 or holding under [`LINEAR_MIN_SHARE`]
//! of L at the window's end.

pub mod cap;
mod report;

pub use report::{Branch, FitWindow, LengthSeries, LyapunovReport, ShearRemoval};
use serde::Serialize;
use std::fmt;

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
        let pivot_row = m[col];
        for row in col + 1..N {
            let f = m[row][col] / pivot_row[col];
            for (a, b) in m[row][col..].iter_mut().zip(&pivot_row[col..]) {
                *a -= f * b;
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
        let fit = fit_log(&t, &delta, &[1.0; 10], 0.0, 9.0);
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
        assert!(say(fit_log(&t, &[1.0; 21], &length, 200.0, 203.0)).contains("at least 5"));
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
        assert!(solve(
            [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]],
            [1.0; 3]
        )
        .is_none());
    }
}
