//! Pictures of a snapshot (`galmix plot density`): the gas surface density Σ projected
//! face-on (x-y) and edge-on (x-z) on square pixel grids, drawn side by side on a log
//! colour scale with axes in kpc, a colour bar and the time in the title, as one PNG.
//! This module owns the projection (the mass each particle leaves on the grid), the
//! layout, and the font embedded for the text: CI machines have no fonts installed.

use super::figure::{self, Area, DrawResult, MARGIN, TITLE_H, X_AXIS_H, Y_AXIS_W};
use crate::particles::{Kind, Particles};
use crate::sph::kernel;
use crate::units::Units;
use crate::{Error, Result};
use glam::DVec3;
use plotters::prelude::*;
use std::path::Path;

/// Fraction of the gas mass inside the automatic half-width (before rounding up).
const AUTO_MASS_FRACTION: f64 = 0.95;

pub struct DensityMapOptions {
    /// Pixels along each side of a panel.
    pub pixels: usize,
    /// Half-width of both panels in kpc; `None`: the radius about the gas centre that
    /// holds 95% of the gas mass, rounded up to 1, 2, 2.5 or 5 times a power of ten.
    pub half_width_kpc: Option<f64>,
    /// Decades of Σ below the maximum that the colour scale spans.
    pub range_dex: f64,
    /// Said in the title after the time, e.g. the snapshot's file name.
    pub source: String,
}

impl Default for DensityMapOptions {
    fn default() -> Self {
        DensityMapOptions {
            pixels: 256,
            half_width_kpc: None,
            range_dex: 3.5,
            source: String::new(),
        }
    }
}

/// What was drawn. Grids are row-major from the lower left: `face_on[j * pixels + i]` is
/// the pixel centred at `pixel_offset_kpc(i)` in x and `pixel_offset_kpc(j)` in y from
/// `centre_kpc`; `edge_on` likewise in x and z.
#[derive(Debug)]
pub struct DensityMapSummary {
    pub gas_particles: usize,
    /// Mass-weighted centre of the gas, kpc: the middle of both panels.
    pub centre_kpc: DVec3,
    pub half_width_kpc: f64,
    pub pixels: usize,
    /// Σ in M_sun/kpc².
    pub face_on: Vec<f64>,
    pub edge_on: Vec<f64>,
    /// Largest Σ in either panel (the top of the colour scale), M_sun/kpc².
    pub sigma_max: f64,
    /// Smallest non-zero Σ in either panel, M_sun/kpc².
    pub sigma_min: f64,
    /// The bottom of the colour scale, `sigma_max` × 10^-range; less is drawn as it.
    pub sigma_floor: f64,
    /// Width and height of the PNG.
    pub image_size: (u32, u32),
}

impl DensityMapSummary {
    pub fn pixel_kpc(&self) -> f64 {
        2.0 * self.half_width_kpc / self.pixels as f64
    }
    /// Offset of the centre of pixel `i` from `centre_kpc` along either axis of a panel.
    pub fn pixel_offset_kpc(&self, i: usize) -> f64 {
        -self.half_width_kpc + (i as f64 + 0.5) * self.pixel_kpc()
    }
}

impl DensityMapOptions {
    /// The pixel count and the colour range in their bounds.
    fn check(&self) -> Result<()> {
        if self.pixels < 16 || self.pixels > 4096 {
            return Err(Error::Invalid(format!(
                "density map: {} pixels per side; give 16 to 4096",
                self.pixels
            )));
        }
        if !(self.range_dex.is_finite() && self.range_dex > 0.0) {
            return Err(Error::Invalid(format!(
                "density map: the colour range must be a positive number of decades, got {}",
                self.range_dex
            )));
        }
        Ok(())
    }
}

/// Project the gas of `p` and write the two-panel PNG to `out` (under a temporary name,
/// then renamed). `time_myr` goes into the title.
pub fn density_map(
    p: &Particles,
    time_myr: f64,
    units: &Units,
    opts: &DensityMapOptions,
    out: &Path,
) -> Result<DensityMapSummary> {
    opts.check()?;
    let gas = p.indices_of(Kind::Gas);
    if gas.is_empty() {
        return Err(Error::Invalid(format!(
            "density map: the snapshot has no gas particles ({} particles: {} dark, {} star, {} tracer)",
            p.len(),
            p.count(Kind::Dark),
            p.count(Kind::Star),
            p.count(Kind::Tracer)
        )));
    }
    let pos: Vec<DVec3> = gas.iter().map(|&i| p.pos[i] * units.length_kpc).collect();
    let mass: Vec<f64> = gas.iter().map(|&i| p.mass[i] * units.mass_msun).collect();
    let h: Vec<f64> = gas.iter().map(|&i| p.h[i] * units.length_kpc).collect();
    let centre = crate::analysis::profiles::gas_centre(p) * units.length_kpc;
    let half_width = match opts.half_width_kpc {
        Some(l) if l.is_finite() && l > 0.0 => l,
        Some(l) => {
            return Err(Error::Invalid(format!(
                "density map: the extent (half-width) must be a positive number of kpc, got {l}"
            )))
        }
        None => auto_half_width(&pos, &mass, centre)?,
    };
    let n = opts.pixels;
    let shape = ProjectedKernel::new();
    let rel: Vec<DVec3> = pos.iter().map(|&x| x - centre).collect();
    let face_on = project(&rel, &mass, &h, |r| (r.x, r.y), n, half_width, &shape);
    let edge_on = project(&rel, &mass, &h, |r| (r.x, r.z), n, half_width, &shape);
    let sigma_max = face_on
        .iter()
        .chain(&edge_on)
        .fold(0.0f64, |a, &s| a.max(s));
    if sigma_max <= 0.0 {
        return Err(Error::Invalid(format!(
            "density map: no gas within {half_width} kpc of the gas centre {centre:.3} kpc"
        )));
    }
    let sigma_min = face_on
        .iter()
        .chain(&edge_on)
        .filter(|&&s| s > 0.0)
        .fold(f64::INFINITY, |a, &s| a.min(s));
    let mut summary = DensityMapSummary {
        gas_particles: gas.len(),
        centre_kpc: centre,
        half_width_kpc: half_width,
        pixels: n,
        face_on,
        edge_on,
        sigma_max,
        sigma_min,
        sigma_floor: sigma_max * 10f64.powf(-opts.range_dex),
        image_size: (0, 0),
    };
    let title = if opts.source.is_empty() {
        format!("gas surface density, t = {time_myr:.1} Myr")
    } else {
        format!(
            "gas surface density, t = {time_myr:.1} Myr ({})",
            opts.source
        )
    };
    summary.image_size = write_png(&summary, &title, out)?;
    Ok(summary)
}

/// The radius about `centre` holding 95% of the mass, rounded up to a round number.
pub(super) fn auto_half_width(pos: &[DVec3], mass: &[f64], centre: DVec3) -> Result<f64> {
    let mut by_radius: Vec<(f64, f64)> = pos
        .iter()
        .zip(mass)
        .map(|(&x, &m)| ((x - centre).length(), m))
        .collect();
    by_radius.sort_by(|a, b| a.0.total_cmp(&b.0));
    let target = AUTO_MASS_FRACTION * mass.iter().sum::<f64>();
    let mut enclosed = 0.0;
    let mut radius = by_radius.last().map_or(0.0, |r| r.0);
    for &(r, m) in &by_radius {
        enclosed += m;
        if enclosed >= target {
            radius = r;
            break;
        }
    }
    if !(radius.is_finite() && radius > 0.0) {
        return Err(Error::Invalid(format!(
            "density map: 95% of the gas lies within {radius} kpc of its centre; give --extent"
        )));
    }
    let decade = 10f64.powf(radius.log10().floor());
    let nice = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|&f| f * decade)
        .find(|&l| l >= radius * (1.0 - 1e-12))
        .unwrap_or(10.0 * decade);
    Ok(nice)
}

/// Σ (mass per kpc²) on an n×n grid over [-l, l)² of the plane picked by `plane`.
///
/// Every particle inside the square leaves all its mass on the grid and none outside it
/// does, so Σ × pixel area sums to the gas mass in the field: one with h of at least a
/// pixel spreads it over its projected B2 kernel (support 2h), a smaller one by
/// cloud-in-cell; weights are renormalised over the pixels on the grid, which only
/// matters at the edges.
fn project(
    rel: &[DVec3],
    mass: &[f64],
    h: &[f64],
    plane: impl Fn(DVec3) -> (f64, f64),
    n: usize,
    l: f64,
    shape: &ProjectedKernel,
) -> Vec<f64> {
    let dx = 2.0 * l / n as f64;
    let mut mass_grid = vec![0.0; n * n];
    let mut footprint: Vec<(usize, f64)> = Vec::new();
    for k in 0..rel.len() {
        let (a, b) = plane(rel[k]);
        if !(-l..l).contains(&a) || !(-l..l).contains(&b) {
            continue;
        }
        // position in pixel units, pixel centres at integers
        let (u, v) = ((a + l) / dx - 0.5, (b + l) / dx - 0.5);
        footprint.clear();
        if h[k] >= dx {
            let reach = kernel::SUPPORT * h[k] / dx;
            let range = |c: f64| {
                let lo = (c - reach).ceil().max(0.0) as usize;
                let hi = ((c + reach).floor() as usize).min(n - 1);
                lo..=hi
            };
            for j in range(v) {
                for i in range(u) {
                    let d = ((i as f64 - u).powi(2) + (j as f64 - v).powi(2)).sqrt();
                    let w = shape.at(d * dx / h[k]);
                    if w > 0.0 {
                        footprint.push((j * n + i, w));
                    }
                }
            }
        }
        if footprint.is_empty() {
            let (i0, fu) = (u.floor(), u - u.floor());
            let (j0, fv) = (v.floor(), v - v.floor());
            for (j, wv) in [(j0, 1.0 - fv), (j0 + 1.0, fv)] {
                for (i, wu) in [(i0, 1.0 - fu), (i0 + 1.0, fu)] {
                    let on_grid = (0.0..n as f64).contains(&i) && (0.0..n as f64).contains(&j);
                    if on_grid && wu * wv > 0.0 {
                        footprint.push((j as usize * n + i as usize, wu * wv));
                    }
                }
            }
        }
        let norm: f64 = footprint.iter().map(|f| f.1).sum();
        for &(cell, w) in &footprint {
            mass_grid[cell] += mass[k] * w / norm;
        }
    }
    let area = dx * dx;
    mass_grid.into_iter().map(|m| m / area).collect()
}

/// The B2 kernel integrated along the line of sight, ∫ W(√(R² + s²), 1) ds, tabulated in
/// q = R/h on [0, 2]; its normalisation does not matter, as footprints are renormalised.
struct ProjectedKernel(Vec<f64>);

impl ProjectedKernel {
    const STEPS: usize = 256;

    fn new() -> Self {
        let column = |q: f64| {
            // Simpson's rule over the half chord s in [0, √(4 - q²)]
            let half = (kernel::SUPPORT * kernel::SUPPORT - q * q).max(0.0).sqrt();
            let m = 64;
            let ds = half / m as f64;
            let f = |s: f64| kernel::w((q * q + s * s).sqrt(), 1.0);
            let inner: f64 = (1..m)
                .map(|i| (if i % 2 == 1 { 4.0 } else { 2.0 }) * f(i as f64 * ds))
                .sum();
            2.0 * ds / 3.0 * (f(0.0) + inner + f(half))
        };
        let dq = kernel::SUPPORT / Self::STEPS as f64;
        ProjectedKernel((0..=Self::STEPS).map(|i| column(i as f64 * dq)).collect())
    }

    fn at(&self, q: f64) -> f64 {
        let x = q / kernel::SUPPORT * Self::STEPS as f64;
        if x >= Self::STEPS as f64 {
            return 0.0;
        }
        let i = x as usize;
        let f = x - i as f64;
        self.0[i] * (1.0 - f) + self.0[i + 1] * f
    }
}

// Layout in image pixels: a title strip, two square panels with their axes, a colour bar.
const BAR_W: u32 = 28;
const BAR_AXIS_W: u32 = 96;

/// Draw both panels and the colour bar, encode as PNG and write atomically; the size.
fn write_png(s: &DensityMapSummary, title: &str, out: &Path) -> Result<(u32, u32)> {
    // a whole number of image pixels per map pixel, at least 512 per panel side
    let side = (s.pixels * 512usize.div_ceil(s.pixels)) as u32;
    let panel_w = Y_AXIS_W + side + 2 * MARGIN;
    let size = (
        2 * panel_w + BAR_W + BAR_AXIS_W + 2 * MARGIN,
        TITLE_H + MARGIN + side + X_AXIS_H + MARGIN,
    );
    figure::write_png(out, size, |root| draw(root, s, title, side, panel_w))?;
    Ok(size)
}

fn draw(root: &Area, s: &DensityMapSummary, title: &str, side: u32, panel_w: u32) -> DrawResult {
    let body = figure::titled(root, title)?;

    let (lo, hi) = (s.sigma_floor.log10(), s.sigma_max.log10());
    let colour = |sigma: f64| -> RGBColor {
        let t = if sigma > s.sigma_floor {
            ((sigma.log10() - lo) / (hi - lo)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        ViridisRGB.get_color(t as f32)
    };
    let (face, rest) = body.split_horizontally(panel_w);
    let (edge, bar) = rest.split_horizontally(panel_w);
    let c = s.centre_kpc;
    for (area, grid, (a0, b0), b_name) in [
        (&face, &s.face_on, (c.x, c.y), "y [kpc]"),
        (&edge, &s.edge_on, (c.x, c.z), "z [kpc]"),
    ] {
        let l = s.half_width_kpc;
        let chart = figure::kpc_panel(area, (a0, b0), l, b_name)?;
        // screen pixels straight from the grid: row 0 of the screen is the top, j = n-1
        let plot = chart.plotting_area().strip_coord_spec();
        let (pw, ph) = plot.dim_in_pixel();
        let n = s.pixels;
        for y in 0..ph {
            let j = n - 1 - (y as usize * n / ph as usize);
            for x in 0..pw {
                let i = x as usize * n / pw as usize;
                plot.draw_pixel((x as i32, y as i32), &colour(grid[j * n + i]))?;
            }
        }
    }

    draw_colour_bar(&bar, (lo, hi), side)
}

/// The colour bar: the panels' height, log10 Σ from `lo` to `hi` on the right-hand axis.
fn draw_colour_bar(bar: &Area, (lo, hi): (f64, f64), side: u32) -> DrawResult {
    let mut chart = ChartBuilder::on(bar)
        .margin(MARGIN)
        .x_label_area_size(X_AXIS_H)
        .right_y_label_area_size(BAR_AXIS_W)
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("log10 Σ_gas [M_sun kpc^-2]")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()?;
    let plot = chart.plotting_area().strip_coord_spec();
    let (pw, ph) = plot.dim_in_pixel();
    debug_assert_eq!(ph, side);
    for y in 0..ph {
        let t = 1.0 - (y as f64 + 0.5) / ph as f64;
        let rgb = ViridisRGB.get_color(t as f32);
        for x in 0..pw {
            plot.draw_pixel((x as i32, y as i32), &rgb)?;
        }
    }
    Ok(())
}
