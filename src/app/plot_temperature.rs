//! Thesis Fig. 4.2: the minimum-maximum band and the mean temperature of the gas and of
//! the tracers against time, log T, from the temperature ranges the tracer-error
//! detection records per snapshot (src/analysis/tracer_errors.rs). Drawn by
//! `galmix analyze tracers -o FILE.png`.

use super::figure::{self, Band, Curve, TITLE_H};
use crate::analysis::tracer_errors::{TemperatureRange, TracerErrorReport};
use crate::units::{System, Units};
use crate::Result;
use plotters::prelude::*;
use std::path::Path;

/// (t, log10 T_min, log10 T_max) per snapshot.
type BandPoints = Vec<(f64, f64, f64)>;
/// (t, log10 T_mean) per snapshot.
type MeanPoints = Vec<(f64, f64)>;

/// The band and the mean of one kind's log T, per snapshot that holds the kind.
fn series(
    report: &TracerErrorReport,
    time_scale: f64,
    pick: fn(&crate::analysis::tracer_errors::SnapshotCounts) -> TemperatureRange,
) -> (BandPoints, MeanPoints) {
    let mut band = Vec::new();
    let mut mean = Vec::new();
    for s in &report.snapshots {
        if let Some([lo, m, hi]) = pick(s) {
            let t = s.time * time_scale;
            band.push((t, lo.max(1e-30).log10(), hi.max(1e-30).log10()));
            mean.push((t, m.max(1e-30).log10()));
        }
    }
    (band, mean)
}

/// Draw the temperature bands of `report` to the PNG `out`; `source` goes in the title.
pub fn temperature_plot(
    report: &TracerErrorReport,
    units: &Units,
    source: &str,
    out: &Path,
) -> Result<()> {
    let (time_scale, time_unit) = match units.system {
        System::Natural => (1.0, "t [natural units]"),
        System::Astro => (units.time_myr, "t [Myr]"),
    };
    let (gas_band, gas_mean) = series(report, time_scale, |s| s.gas_temperature);
    let (tracer_band, tracer_mean) = series(report, time_scale, |s| s.tracer_temperature);
    let (red, blue) = (RGBColor(214, 39, 40), RGBColor(31, 119, 180));
    let bands = [
        Band {
            label: "gas min-max".into(),
            colour: red,
            points: &gas_band,
        },
        Band {
            label: "tracers min-max".into(),
            colour: blue,
            points: &tracer_band,
        },
    ];
    let curves = [
        Curve {
            label: "gas mean".into(),
            colour: red,
            dashed: false,
            points: &gas_mean,
        },
        Curve {
            label: "tracers mean".into(),
            colour: blue,
            dashed: true,
            points: &tracer_mean,
        },
    ];
    let title = format!("temperatures of gas and tracers, {source}");
    figure::write_png(out, (960, 640 + TITLE_H), |root| {
        let body = figure::titled(root, &title)?;
        figure::band_chart(&body, (time_unit, "log10 T [K]"), &bands, &curves)
    })
}
