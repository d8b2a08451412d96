//! The figure of thesis Fig. 5.2 (`galmix analyze lyapunov -o FILE.png`): ln ΔL against
//! t, the least-squares line of the fit dashed over its window, λ and t_d in the legend.
//! The fit itself is src/analysis/lyapunov.rs; the font and the PNG writing are
//! src/app/plot.rs's.

use crate::analysis::lyapunov::{Lyapunov, LyapunovReport};
use crate::{Error, Result};
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use std::path::Path;

const SIZE: (u32, u32) = (900, 600);

/// Draw `report`'s ln ΔL (of L; with the removed length added back too, where removal
/// took any out) against t, and its fits, to `out`.
pub fn lyapunov_figure(report: &LyapunovReport, out: &Path) -> Result<()> {
    super::plot::register_font()?;
    let mut rgb = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    let draw_err = |e: String| Error::Invalid(format!("{}: drawing ln ΔL: {e}", out.display()));
    {
        let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
        draw(&root, report).map_err(|e| draw_err(e.to_string()))?;
        root.present().map_err(|e| draw_err(e.to_string()))?;
    }
    super::plot::write_rgb_png(out, &rgb, SIZE)
}

type DrawResult = std::result::Result<(), Box<dyn std::error::Error + 'static>>;

/// A branch's label, its (t, ln ΔL) points and its fit.
type Curve<'a> = (String, Vec<(f64, f64)>, &'a Lyapunov);

/// The (t, ln ΔL) points with ΔL > 0 of each branch.
fn curves(report: &LyapunovReport) -> Vec<Curve<'_>> {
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

fn draw(
    root: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    r: &LyapunovReport,
) -> DrawResult {
    root.fill(&WHITE)?;
    let curves = curves(r);
    let all = curves.iter().flat_map(|c| c.1.iter());
    let (mut y0, mut y1) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
        (a.min(p.1), b.max(p.1))
    });
    if !(y0.is_finite() && y1.is_finite()) {
        (y0, y1) = (-1.0, 1.0);
    }
    let pad = 0.05 * (y1 - y0).max(1e-3);
    let (t0, t1) = (r.time[0], r.time[r.time.len() - 1].max(r.time[0] + 1e-9));
    let shear = format!("{:?}", r.shear).to_lowercase();
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("contour {}: ln ΔL, shear removal {shear}", r.contour),
            ("sans-serif", 22),
        )
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(t0..t1, y0 - pad..y1 + pad)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("t [Myr]")
        .y_desc("ln ΔL [kpc]")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()?;
    // each series and, in a colour that shows against it, its fit
    let colours = [
        (BLACK, RGBColor(30, 90, 220)),
        (RGBColor(200, 30, 30), RGBColor(20, 150, 60)),
    ];
    for ((label, pts, fit), (colour, fit_colour)) in curves.iter().zip(colours) {
        chart
            .draw_series(std::iter::once(PathElement::new(
                pts.clone(),
                colour.stroke_width(2),
            )))?
            .label(format!("ln ΔL of {label}"))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], colour.stroke_width(2)));
        let Lyapunov::Growth(f) = fit else { continue };
        let line = [f.from, f.to].map(|t| (t, f.intercept + f.lambda * t));
        chart
            .draw_series(std::iter::once(DashedPathElement::new(
                line,
                12,
                8,
                fit_colour.stroke_width(3),
            )))?
            .label(format!(
                "fit: λ = {:.4} ± {:.4} Myr⁻¹, t_d = {:.1} ± {:.1} Myr (2σ)",
                f.lambda,
                2.0 * f.sigma_lambda,
                f.doubling_time,
                2.0 * f.sigma_doubling_time
            ))
            .legend(move |(x, y)| {
                PathElement::new([(x, y), (x + 24, y)], fit_colour.stroke_width(3))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()?;
    Ok(())
}
