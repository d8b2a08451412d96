//! What every `galmix plot` figure shares: the embedded font (CI machines have none
//! installed), drawing into an RGB buffer with plotters, PNG encoding and the atomic
//! write, the title strip, and line charts of curves (and filled bands) against time.

use crate::{Error, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// DejaVu Sans (assets/DejaVuSans-LICENSE.txt), registered as plotters' "sans-serif".
static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

pub type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;
pub type DrawResult = std::result::Result<(), Box<dyn std::error::Error + 'static>>;

/// Height of the title strip [pixels].
pub const TITLE_H: u32 = 48;
/// A map panel's margin, x-axis height and y-axis width [pixels].
pub const MARGIN: u32 = 16;
pub const X_AXIS_H: u32 = 56;
pub const Y_AXIS_W: u32 = 72;

/// A chart in kpc on both axes.
pub type KpcChart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A square map panel of half-width `l` kpc about `(a0, b0)` on `area`: axes "x [kpc]"
/// and `b_desc`, no grid, ticks with no more decimals than their spacing (about l/4)
/// needs.
pub fn kpc_panel<'a, 'b>(
    area: &'a Area<'b>,
    (a0, b0): (f64, f64),
    l: f64,
    b_desc: &str,
) -> std::result::Result<KpcChart<'a, 'b>, Box<dyn std::error::Error>> {
    let decimals = (1.0 - l.log10().floor()).max(0.0) as usize;
    let kpc_label = |v: &f64| format!("{v:.decimals$}");
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .x_label_area_size(X_AXIS_H)
        .y_label_area_size(Y_AXIS_W)
        .build_cartesian_2d(a0 - l..a0 + l, b0 - l..b0 + l)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x [kpc]")
        .y_desc(b_desc)
        .x_label_formatter(&kpc_label)
        .y_label_formatter(&kpc_label)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()?;
    Ok(chart)
}

/// Register the embedded font with plotters, once per process.
fn register_font() -> Result<()> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(Error::Invalid(
            "the embedded font assets/DejaVuSans.ttf does not parse".into(),
        ))
    }
}

/// Draw a `w` x `h` image with `draw`, encode it as PNG and write it to `out` atomically
/// (under a temporary name, then renamed).
pub fn write_png(
    out: &Path,
    (w, h): (u32, u32),
    draw: impl FnOnce(&Area) -> DrawResult,
) -> Result<()> {
    register_font()?;
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    let draw_err =
        |e: String| Error::Invalid(format!("{}: drawing the figure: {e}", out.display()));
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw(&root).map_err(|e| draw_err(e.to_string()))?;
        root.present().map_err(|e| draw_err(e.to_string()))?;
    }
    crate::io::atomic::write_atomic(out, |f| {
        let mut encoder = png::Encoder::new(f, w, h);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(std::io::Error::other)?;
        writer
            .write_image_data(&rgb)
            .map_err(std::io::Error::other)?;
        writer.finish().map_err(std::io::Error::other)
    })
}

/// Fill the image white, write `title` centred in the top strip; the area below it.
pub fn titled<'a>(
    root: &Area<'a>,
    title: &str,
) -> std::result::Result<Area<'a>, Box<dyn std::error::Error>> {
    root.fill(&WHITE)?;
    let (top, body) = root.split_vertically(TITLE_H);
    let (tw, th) = top.dim_in_pixel();
    let style = ("sans-serif", 24)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Center));
    top.draw_text(title, &style, (tw as i32 / 2, th as i32 / 2 + 6))?;
    Ok(body)
}

/// One curve of a line chart: its legend label, colour, whether dashed, and its points.
pub struct Curve<'a> {
    pub label: String,
    pub colour: RGBColor,
    pub dashed: bool,
    pub points: &'a [(f64, f64)],
}

/// A filled band of a chart: its legend label, colour, and (x, lower, upper) points.
pub struct Band<'a> {
    pub label: String,
    pub colour: RGBColor,
    pub points: &'a [(f64, f64, f64)],
}

/// A line chart of `curves` on `area`: axes labelled `x_desc`, `y_desc`, ranges padded
/// around the finite points, a legend in the upper left.
pub fn line_chart(area: &Area, x_desc: &str, y_desc: &str, curves: &[Curve]) -> DrawResult {
    band_chart(area, (x_desc, y_desc), &[], curves)
}

/// [`line_chart`] over translucent `bands`, drawn first.
pub fn band_chart(
    area: &Area,
    (x_desc, y_desc): (&str, &str),
    bands: &[Band],
    curves: &[Curve],
) -> DrawResult {
    let band_points: Vec<(f64, f64)> = bands
        .iter()
        .flat_map(|b| b.points.iter())
        .flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)])
        .collect();
    let finite = || {
        curves
            .iter()
            .flat_map(|c| c.points.iter())
            .chain(&band_points)
            .filter(|(x, y)| x.is_finite() && y.is_finite())
    };
    let (x0, x1) = padded(finite().map(|p| p.0), 0.0);
    let (y0, y1) = padded(finite().map(|p| p.1), 0.05);
    let mut chart = ChartBuilder::on(area)
        .margin(16)
        .x_label_area_size(56)
        .y_label_area_size(96)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .light_line_style(TRANSPARENT)
        .bold_line_style(BLACK.mix(0.12))
        .y_label_formatter(&|v: &f64| tick_label(*v, y1 - y0))
        .x_label_formatter(&|v: &f64| tick_label(*v, x1 - x0))
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()?;
    for b in bands {
        let ok = |p: &&(f64, f64, f64)| p.0.is_finite() && p.1.is_finite() && p.2.is_finite();
        let upper = b.points.iter().filter(ok).map(|p| (p.0, p.2));
        let lower: Vec<(f64, f64)> = b.points.iter().filter(ok).map(|p| (p.0, p.1)).collect();
        let outline: Vec<(f64, f64)> = upper.chain(lower.into_iter().rev()).collect();
        let colour = b.colour;
        chart
            .draw_series(std::iter::once(Polygon::new(
                outline,
                colour.mix(0.25).filled(),
            )))?
            .label(b.label.clone())
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 24, y + 5)], colour.mix(0.25).filled())
            });
    }
    for c in curves {
        let pts = c
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite());
        let style = ShapeStyle::from(&c.colour).stroke_width(2);
        let colour = c.colour;
        let series = if c.dashed {
            chart.draw_series(DashedLineSeries::new(pts, 10, 6, style))?
        } else {
            chart.draw_series(LineSeries::new(pts, style))?
        };
        series.label(c.label.clone()).legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(2))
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

/// A tick label: plain with the decimals the axis's span needs, scientific for large or
/// small magnitudes.
fn tick_label(v: f64, span: f64) -> String {
    let big = v.abs().max(span.abs());
    if v == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&big) {
        format!("{v:.2e}")
    } else {
        let decimals = (2.0 - span.abs().log10().floor()).clamp(0.0, 6.0) as usize;
        format!("{v:.decimals$}")
    }
}

/// The range of `values` widened by `pad` of its span on each side (a unit range about a
/// single value, (0, 1) for none).
pub fn padded(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
        (l.min(v), h.max(v))
    });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 0.0 {
        let w = lo.abs().max(1.0) * 0.5;
        return (lo - w, hi + w);
    }
    (lo - pad * span, hi + pad * span)
}
