//! The figures of `galmix analyze ensemble -o PREFIX` (thesis §5.2): Fig. 5.3, the
//! number of gas particles against log10 of their displacement from the control at the
//! last common time, one curve per member; Figs. 5.5 and 5.6, ln d and ln d_x against t
//! with each fit dashed over its window. The numbers are src/analysis/ensemble.rs's; the
//! chart, font and PNG writing are src/app/figure.rs's.

use super::figure::{self, Curve, TITLE_H};
use crate::analysis::ensemble::{EnsembleReport, Separation};
use crate::analysis::lyapunov::Lyapunov;
use crate::Result;
use plotters::prelude::*;
use std::path::Path;

const SIZE: (u32, u32) = (960, 600 + TITLE_H);

/// A colour per member, in turn.
fn colour(k: usize) -> RGBColor {
    const PALETTE: [RGBColor; 7] = [
        RGBColor(30, 90, 220),
        RGBColor(200, 30, 30),
        RGBColor(20, 150, 60),
        RGBColor(230, 140, 0),
        RGBColor(140, 50, 170),
        RGBColor(0, 160, 170),
        RGBColor(90, 90, 90),
    ];
    PALETTE[k % PALETTE.len()]
}

/// Draw Figs. 5.3, 5.5 and 5.6 of `report` to the three paths.
pub fn figures(report: &EnsembleReport, hist: &Path, phase: &Path, position: &Path) -> Result<()> {
    displacement_figure(report, hist)?;
    separation_figure(report, phase, true)?;
    separation_figure(report, position, false)
}

fn displacement_figure(report: &EnsembleReport, out: &Path) -> Result<()> {
    let points: Vec<Vec<(f64, f64)>> = report
        .members
        .iter()
        .map(|m| {
            let h = &m.displacement;
            h.counts
                .iter()
                .enumerate()
                .map(|(k, &c)| (0.5 * (h.log10_edges[k] + h.log10_edges[k + 1]), c as f64))
                .collect()
        })
        .collect();
    let curves: Vec<Curve> = report
        .members
        .iter()
        .zip(&points)
        .enumerate()
        .map(|(k, (m, pts))| Curve {
            label: format!("{} (t = {:.0} Myr)", m.name, m.displacement.time),
            colour: colour(k),
            dashed: false,
            points: pts,
        })
        .collect();
    let title = format!("gas displacement from the control {}", report.control);
    figure::write_png(out, SIZE, |root| {
        let body = figure::titled(root, &title)?;
        figure::line_chart(
            &body,
            "log10 |Δx| [kpc]",
            "gas particles per 0.1 dex",
            &curves,
        )
    })
}

/// The (t, ln d) points where d > 0 and the fit's line, of each member.
fn separation_figure(report: &EnsembleReport, out: &Path, phase: bool) -> Result<()> {
    let mut series = Vec::new();
    for m in &report.members {
        let (d, s) = if phase {
            (&m.series.d, &m.phase_space)
        } else {
            (&m.series.d_position, &m.position)
        };
        let pts: Vec<(f64, f64)> = m
            .series
            .time
            .iter()
            .zip(d)
            .filter(|(_, &x)| x > 0.0)
            .map(|(&t, &x)| (t, x.ln()))
            .collect();
        let fit = match s {
            Separation::Measured(Lyapunov::Growth(f)) => Some((
                [f.from, f.to]
                    .map(|t| (t, f.intercept + f.lambda * t))
                    .to_vec(),
                format!(
                    "fit: λ = {:.1} ± {:.1} e-4/Myr, t_d = {:.0} ± {:.0} Myr",
                    1e4 * f.lambda,
                    2e4 * f.sigma_lambda,
                    f.doubling_time,
                    2.0 * f.sigma_doubling_time
                ),
            )),
            _ => None,
        };
        series.push((m.name.clone(), pts, fit));
    }
    let mut curves = Vec::new();
    for (k, (name, pts, fit)) in series.iter().enumerate() {
        curves.push(Curve {
            label: name.clone(),
            colour: colour(k),
            dashed: false,
            points: pts,
        });
        if let Some((line, label)) = fit {
            curves.push(Curve {
                label: format!("{name} {label}"),
                colour: colour(k),
                dashed: true,
                points: line,
            });
        }
    }
    let (title, y) = if phase {
        ("phase-space distance from the control (eq. 5.5)", "ln d")
    } else {
        ("position distance from the control", "ln d_x")
    };
    figure::write_png(out, SIZE, |root| {
        let body = figure::titled(root, &format!("{title}, control {}", report.control))?;
        figure::line_chart(&body, "t [Myr]", y, &curves)
    })
}
