//! `galmix plot contour`: a snapshot's contours as the thesis draws them (Figs. 3.1,
//! 3.2, 5.1): face-on (x-y) and edge-on (x-z) panels in kpc about the gas centre, the gas
//! as red dots, each contour's members joined in order (closed, the last to the first)
//! and the tracers as blue stars.

use super::figure::{self, Area, DrawResult, MARGIN, TITLE_H, X_AXIS_H, Y_AXIS_W};
use crate::domain::Domain;
use crate::io::contour_membership::Membership;
use crate::particles::{Kind, Particles};
use crate::tracers::contour::closed_length;
use crate::units::Units;
use crate::{Error, Result};
use glam::DVec3;
use plotters::prelude::*;
use std::collections::HashMap;
use std::path::Path;

/// Pixels along each panel's side.
const SIDE: u32 = 640;

pub struct ContourPlotOptions {
    /// Half-width of both panels in kpc; `None`: the radius about the gas centre holding
    /// 95% of the gas mass, rounded up (as `plot density`).
    pub half_width_kpc: Option<f64>,
    /// Said in the title after the time.
    pub source: String,
}

/// What was drawn.
#[derive(Debug)]
pub struct ContourPlotSummary {
    pub gas_particles: usize,
    pub tracers: usize,
    /// Per contour: its id, members and closed length [kpc].
    pub contours: Vec<(u32, usize, f64)>,
    pub half_width_kpc: f64,
    pub image_size: (u32, u32),
}

/// Draw the contours of `membership` over the gas of `p` and write the PNG to `out`.
pub fn contour_plot(
    p: &Particles,
    membership: &[Membership],
    time_myr: f64,
    units: &Units,
    opts: &ContourPlotOptions,
    out: &Path,
) -> Result<ContourPlotSummary> {
    let gas = p.indices_of(Kind::Gas);
    if gas.is_empty() {
        return Err(Error::Invalid(
            "contour plot: the snapshot has no gas particles".into(),
        ));
    }
    let kpc = |i: usize| p.pos[i] * units.length_kpc;
    let centre = crate::analysis::profiles::gas_centre(p) * units.length_kpc;
    let half_width = match opts.half_width_kpc {
        Some(l) if l.is_finite() && l > 0.0 => l,
        Some(l) => {
            return Err(Error::Invalid(format!(
                "contour plot: the extent (half-width) must be a positive number of kpc, got {l}"
            )))
        }
        None => {
            let pos: Vec<DVec3> = gas.iter().map(|&i| kpc(i)).collect();
            let mass: Vec<f64> = gas.iter().map(|&i| p.mass[i]).collect();
            super::plot::auto_half_width(&pos, &mass, centre)?
        }
    };
    let index: HashMap<u64, usize> = p.id.iter().enumerate().map(|(i, &id)| (id, i)).collect();
    let chains = membership
        .iter()
        .map(|c| {
            c.members
                .iter()
                .map(|id| {
                    index.get(id).map(|&i| kpc(i) - centre).ok_or_else(|| {
                        Error::Invalid(format!(
                            "contour plot: contour {} lists particle {id}, which the snapshot does not hold",
                            c.id
                        ))
                    })
                })
                .collect::<Result<Vec<DVec3>>>()
        })
        .collect::<Result<Vec<_>>>()?;
    let scene = Scene {
        gas: gas.iter().map(|&i| kpc(i) - centre).collect(),
        tracers: p
            .indices_of(Kind::Tracer)
            .iter()
            .map(|&i| kpc(i) - centre)
            .collect(),
        chains,
        half_width,
    };
    let title = format!("contours, t = {time_myr:.1} Myr {}", opts.source);
    let panel_w = Y_AXIS_W + SIDE + 2 * MARGIN;
    let size = (2 * panel_w, TITLE_H + MARGIN + SIDE + X_AXIS_H + MARGIN);
    figure::write_png(out, size, |root| {
        draw(root, &scene, title.trim_end(), panel_w)
    })?;
    Ok(ContourPlotSummary {
        gas_particles: scene.gas.len(),
        tracers: scene.tracers.len(),
        contours: membership
            .iter()
            .zip(&scene.chains)
            .map(|(c, chain)| (c.id, chain.len(), closed_length(&Domain::isolated(), chain)))
            .collect(),
        half_width_kpc: half_width,
        image_size: size,
    })
}

/// Positions about the gas centre [kpc].
struct Scene {
    gas: Vec<DVec3>,
    tracers: Vec<DVec3>,
    chains: Vec<Vec<DVec3>>,
    half_width: f64,
}

fn draw(root: &Area, s: &Scene, title: &str, panel_w: u32) -> DrawResult {
    let body = figure::titled(root, title)?;
    let (face, edge) = body.split_horizontally(panel_w);
    let l = s.half_width;
    type Plane = fn(DVec3) -> (f64, f64);
    let panels: [(&Area, Plane, &str); 2] = [
        (&face, |r| (r.x, r.y), "y [kpc]"),
        (&edge, |r| (r.x, r.z), "z [kpc]"),
    ];
    for (area, plane, b_name) in panels {
        let mut chart = figure::kpc_panel(area, (0.0, 0.0), l, b_name)?;
        let inside = |&(a, b): &(f64, f64)| a.abs() < l && b.abs() < l;
        let red = RGBColor(220, 30, 30);
        let in_view = |pts: &[DVec3]| -> Vec<(f64, f64)> {
            pts.iter().map(|&r| plane(r)).filter(inside).collect()
        };
        chart.draw_series(
            in_view(&s.gas)
                .into_iter()
                .map(|q| Circle::new(q, 1, red.filled())),
        )?;
        for chain in &s.chains {
            let mut pts: Vec<(f64, f64)> = chain.iter().map(|&r| plane(r)).collect();
            pts.extend(pts.first().copied());
            chart.draw_series(LineSeries::new(pts, BLACK.stroke_width(1)))?;
        }
        let blue = RGBColor(20, 60, 230);
        chart.draw_series(
            in_view(&s.tracers)
                .into_iter()
                .map(|q| EmptyElement::at(q) + Polygon::new(star(5), blue.filled())),
        )?;
    }
    Ok(())
}

/// The corners of a five-pointed star of outer radius `r` pixels, point up, relative to
/// its centre (screen y grows downwards).
fn star(r: i32) -> Vec<(i32, i32)> {
    (0..10)
        .map(|k| {
            let radius = if k % 2 == 0 { r as f64 } else { 0.4 * r as f64 };
            let angle = std::f64::consts::PI * (0.5 + k as f64 / 5.0);
            (
                (radius * angle.cos()).round() as i32,
                -(radius * angle.sin()).round() as i32,
            )
        })
        .collect()
}
