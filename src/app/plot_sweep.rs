//! The figure of `galmix plot sweep DIR`: a sweep over disk models as the Q-λ relation
//! the thesis set out to measure (§1.2), each row's λ ± 2σ (thesis eq. 3.3), or its t_d
//! in orbital periods at 2.5 h, against its model's Toomre Q at 2.5 h (as Table 3.1
//! tabulates it: the model's, not the particles' realisation of it), labelled with the
//! row's name. The numbers are src/batch/summary.rs's; the font and PNG writing are
//! src/app/figure.rs's.

use super::figure::{self, TITLE_H};
use crate::batch::{RowSummary, Status};
use crate::Result;
use plotters::prelude::*;
use std::path::Path;

const SIZE: (u32, u32) = (960, 600 + TITLE_H);

/// What the figure draws against Q: λ [1/Myr], or t_d in orbital periods at 2.5 h (the
/// model's 2π R / v_c there), in which disks of different rotation compare.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SweepAxis {
    Lambda,
    Orbits,
}

impl SweepAxis {
    fn label(self) -> &'static str {
        match self {
            SweepAxis::Lambda => "λ ± 2σ [1/Myr]",
            SweepAxis::Orbits => "t_d ± 2σ [orbital periods at 2.5 h]",
        }
    }
}

/// One row's point: its name, Q, the value drawn (λ [1/Myr] or t_d / T_orb) and its 2σ.
pub struct QLambdaPoint {
    pub name: String,
    pub q: f64,
    pub value: f64,
    pub two_sigma: f64,
}

/// The rows that have a Q and what `axis` draws, as points; the others by name with what
/// is missing.
pub fn q_lambda_points(rows: &[RowSummary], axis: SweepAxis) -> (Vec<QLambdaPoint>, Vec<String>) {
    let mut points = Vec::new();
    let mut left_out = Vec::new();
    for r in rows {
        match (r.status, r.toomre_q, &r.lyapunov) {
            (Status::NotStarted | Status::Failed, ..) => {
                left_out.push(format!("{} ({})", r.name, r.status.name()))
            }
            (_, None, _) => left_out.push(format!("{} (no toomre.csv: not a disk run)", r.name)),
            (_, Some((_, q)), Ok(l)) => {
                let (value, two_sigma) = match (axis, r.orbital_period) {
                    (SweepAxis::Lambda, _) => (l.lambda, 2.0 * l.sigma_lambda),
                    (SweepAxis::Orbits, Some(t)) => {
                        (l.doubling_time / t, 2.0 * l.sigma_doubling_time / t)
                    }
                    (SweepAxis::Orbits, None) => {
                        left_out.push(format!("{} (no orbital period)", r.name));
                        continue;
                    }
                };
                points.push(QLambdaPoint {
                    name: r.name.clone(),
                    q,
                    value,
                    two_sigma,
                })
            }
            (_, _, Err(why)) => left_out.push(format!("{} (no λ: {why})", r.name)),
        }
    }
    (points, left_out)
}

/// Draw `points` as `axis` ± 2σ against Q, titled `title`, to `out`.
pub fn q_lambda_figure(
    points: &[QLambdaPoint],
    axis: SweepAxis,
    title: &str,
    out: &Path,
) -> Result<()> {
    figure::write_png(out, SIZE, |root| {
        let body = figure::titled(root, title)?;
        let (q0, q1) = figure::padded(points.iter().map(|p| p.q), 0.1);
        // enough decimals that the ticks of a narrow range of Q differ
        let digits = (2.0 - (q1 - q0).log10().floor()).clamp(2.0, 5.0) as usize;
        // from 0, so that the rows' values read as ratios
        let bars = points
            .iter()
            .flat_map(|p| [p.value - p.two_sigma, p.value + p.two_sigma]);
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
            .y_desc(axis.label())
            .y_label_formatter(&|v: &f64| format!("{v:.4}"))
            .x_label_formatter(&|v: &f64| format!("{v:.digits$}"))
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()?;
        let (blue, dark) = (RGBColor(30, 90, 220), RGBColor(20, 60, 150));
        chart.draw_series(points.iter().map(|p| {
            ErrorBar::new_vertical(
                p.q,
                p.value - p.two_sigma,
                p.value,
                p.value + p.two_sigma,
                dark.stroke_width(2),
                10,
            )
        }))?;
        chart.draw_series(
            points
                .iter()
                .map(|p| Circle::new((p.q, p.value), 5, blue.filled())),
        )?;
        let label = ("sans-serif", 15).into_font().color(&BLACK);
        chart.draw_series(points.iter().map(|p| {
            EmptyElement::at((p.q, p.value)) + Text::new(p.name.clone(), (9, -20), label.clone())
        }))?;
        Ok(())
    })
}
