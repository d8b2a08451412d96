//! The figure of `galmix plot sweep DIR`: a sweep over disk models as the Q-λ relation
//! the thesis set out to measure (§1.2), each row's λ ± 2σ (thesis eq. 3.3) against its
//! model's Toomre Q at 2.5 h (as Table 3.1 tabulates it: the model's, not the particles'
//! realisation of it), labelled with the row's name. The numbers are
//! src/batch/summary.rs's; the font and PNG writing are src/app/figure.rs's.

use super::figure::{self, TITLE_H};
use crate::batch::{RowSummary, Status};
use crate::Result;
use plotters::prelude::*;
use std::path::Path;

const SIZE: (u32, u32) = (960, 600 + TITLE_H);

/// One row's point: its name, Q, λ [1/Myr] and 2σ of λ.
pub struct QLambdaPoint {
    pub name: String,
    pub q: f64,
    pub lambda: f64,
    pub two_sigma: f64,
}

/// The rows that have both a Q and a λ, as points; the others by name with what is missing.
pub fn q_lambda_points(rows: &[RowSummary]) -> (Vec<QLambdaPoint>, Vec<String>) {
    let mut points = Vec::new();
    let mut left_out = Vec::new();
    for r in rows {
        match (r.status, r.toomre_q, &r.lyapunov) {
            (Status::NotStarted | Status::Failed, ..) => {
                left_out.push(format!("{} ({})", r.name, r.status.name()))
            }
            (_, None, _) => left_out.push(format!("{} (no toomre.csv: not a disk run)", r.name)),
            (_, Some((_, q)), Ok(l)) => points.push(QLambdaPoint {
                name: r.name.clone(),
                q,
                lambda: l.lambda,
                two_sigma: 2.0 * l.sigma_lambda,
            }),
            (_, _, Err(why)) => left_out.push(format!("{} (no λ: {why})", r.name)),
        }
    }
    (points, left_out)
}

/// Draw `points` as λ ± 2σ against Q, titled `title`, to `out`.
pub fn q_lambda_figure(points: &[QLambdaPoint], title: &str, out: &Path) -> Result<()> {
    figure::write_png(out, SIZE, |root| {
        let body = figure::titled(root, title)?;
        let (q0, q1) = figure::padded(points.iter().map(|p| p.q), 0.1);
        // λ from 0, so that the rows' rates read as ratios
        let bars = points
            .iter()
            .flat_map(|p| [p.lambda - p.two_sigma, p.lambda + p.two_sigma]);
        let (l0, l1) = figure::padded(bars.chain([0.0]), 0.1);
        let mut chart = ChartBuilder::on(&body)
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(96)
            .build_cartesian_2d(q0..q1, l0..l1)?;
        chart
            .configure_mesh()
            .light_line_style(TRANSPARENT)
            .bold_line_style(BLACK.mix(0.12))
            .x_desc("Toomre Q at 2.5 h (the model's)")
            .y_desc("λ ± 2σ [1/Myr]")
            .y_label_formatter(&|v: &f64| format!("{v:.4}"))
            .x_label_formatter(&|v: &f64| format!("{v:.2}"))
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()?;
        let (blue, dark) = (RGBColor(30, 90, 220), RGBColor(20, 60, 150));
        chart.draw_series(points.iter().map(|p| {
            ErrorBar::new_vertical(
                p.q,
                p.lambda - p.two_sigma,
                p.lambda,
                p.lambda + p.two_sigma,
                dark.stroke_width(2),
                10,
            )
        }))?;
        chart.draw_series(
            points
                .iter()
                .map(|p| Circle::new((p.q, p.lambda), 5, blue.filled())),
        )?;
        let label = ("sans-serif", 15).into_font().color(&BLACK);
        chart.draw_series(points.iter().map(|p| {
            EmptyElement::at((p.q, p.lambda)) + Text::new(p.name.clone(), (9, -20), label.clone())
        }))?;
        Ok(())
    })
}
