//! The figure of thesis Fig. 5.2 (`galmix analyze lyapunov -o FILE.png`): ln ΔL against
//! t, the least-squares line of the fit dashed over its window, λ and t_d in the legend;
//! and `galmix plot length`: ln L, ln L_shear and ln ΔL of a contour against t, what the
//! shear removal takes out of the raw stretching.
//! The fit itself is src/analysis/lyapunov.rs; the chart, font and PNG writing are
//! src/app/figure.rs's.

use super::figure::{self, Curve, TITLE_H};
use crate::analysis::lyapunov::{Lyapunov, LyapunovReport};
use crate::Result;
use plotters::prelude::*;
use std::path::Path;

const SIZE: (u32, u32) = (960, 600 + TITLE_H);

/// Draw `report`'s ln ΔL (of L; with the removed length added back too, where removal
/// took any out) against t, and its fits, to `out`.
pub fn lyapunov_figure(report: &LyapunovReport, out: &Path) -> Result<()> {
    // each series and, in a colour that shows against it, its fit
    let colours = [
        (BLACK, RGBColor(30, 90, 220)),
        (RGBColor(200, 30, 30), RGBColor(20, 150, 60)),
    ];
    let branches = branches(report);
    let fits: Vec<Vec<(f64, f64)>> = branches
        .iter()
        .map(|(_, _, fit)| match fit {
            Lyapunov::Growth(f) => [f.from, f.to]
                .map(|t| (t, f.intercept + f.lambda * t))
                .to_vec(),
            Lyapunov::NoGrowth { .. } => Vec::new(),
        })
        .collect();
    let mut curves = Vec::new();
    for (((label, pts, fit), line), (colour, fit_colour)) in branches.iter().zip(&fits).zip(colours)
    {
        curves.push(Curve {
            label: format!("ln ΔL of {label}"),
            colour,
            dashed: false,
            points: pts,
        });
        if let Lyapunov::Growth(f) = fit {
            curves.push(Curve {
                label: format!(
                    "fit: λ = {:.4} ± {:.4} Myr⁻¹, t_d = {:.1} ± {:.1} Myr (2σ)",
                    f.lambda,
                    2.0 * f.sigma_lambda,
                    f.doubling_time,
                    2.0 * f.sigma_doubling_time
                ),
                colour: fit_colour,
                dashed: true,
                points: line,
            });
        }
    }
    let shear = format!("{:?}", report.shear).to_lowercase();
    let title = format!("contour {}: ln ΔL, shear removal {shear}", report.contour);
    figure::write_png(out, SIZE, |root| {
        let body = figure::titled(root, &title)?;
        figure::line_chart(&body, "t [Myr]", "ln ΔL [kpc]", &curves)
    })
}

/// A branch's label, its (t, ln ΔL) points where ΔL > 0, and its fit.
type Branch<'a> = (String, Vec<(f64, f64)>, &'a Lyapunov);

/// Each branch of the report.
fn branches(report: &LyapunovReport) -> Vec<Branch<'_>> {
    std::iter::once(&report.on_length)
        .chain(&report.with_removed)
        .map(|b| {
            let pts = report
                .time
                .iter()
                .zip(&b.delta)
                .filter(|(_, &d)| d > 0.0)
                .map(|(&t, &d)| (t, d.ln()))
                .collect();
            (b.label.clone(), pts, &b.fit)
        })
        .collect()
}

/// ln L, ln L_shear (the shear's length: rotation alone, or the fitted a + b t) and
/// ln ΔL of `report`'s contour against t, to `out`; points where a length is not
/// positive are left out.
pub fn length_figure(report: &LyapunovReport, out: &Path) -> Result<()> {
    let b = &report.on_length;
    let log_of = |v: &[f64]| -> Vec<(f64, f64)> {
        report
            .time
            .iter()
            .zip(v)
            .filter(|(_, &x)| x > 0.0)
            .map(|(&t, &x)| (t, x.ln()))
            .collect()
    };
    let series = [
        ("ln L", BLACK, log_of(&b.length)),
        ("ln L_shear", RGBColor(30, 90, 220), log_of(&b.shear_length)),
        ("ln ΔL", RGBColor(200, 30, 30), log_of(&b.delta)),
    ];
    let curves: Vec<Curve> = series
        .iter()
        .map(|(label, colour, points)| Curve {
            label: label.to_string(),
            colour: *colour,
            dashed: false,
            points,
        })
        .collect();
    let shear = format!("{:?}", report.shear).to_lowercase();
    let title = format!(
        "contour {}: length and its shear ({shear}), L x{:.2} over the run",
        report.contour, report.raw_growth
    );
    figure::write_png(out, SIZE, |root| {
        let body = figure::titled(root, &title)?;
        figure::line_chart(&body, "t [Myr]", "ln length [kpc]", &curves)
    })
}
