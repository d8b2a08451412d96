//! `galmix plot energy`: a run's kinetic, thermal, potential and total energy against time
//! from its `energy.csv` (thesis Fig. 2.3 for the Evrard collapse), in the run's units:
//! natural units (G = M = R = 1) as they are, astrophysical ones as Myr and
//! M_sun (km/s)^2.

use super::figure::{self, Curve, TITLE_H};
use crate::analysis::energy_curves::{EnergyCurves, COMPONENTS};
use crate::units::{System, Units};
use crate::Result;
use plotters::prelude::*;
use std::path::Path;

/// What was drawn: rows, the time span in the axis's units, the largest |E - E0| / |E0|.
#[derive(Debug)]
pub struct EnergyPlotSummary {
    pub rows: usize,
    pub t_first: f64,
    pub t_last: f64,
    pub time_unit: &'static str,
    pub max_energy_error: f64,
}

/// Draw `curves` (read from a run's energy.csv) to the PNG `out`; `source` goes in the
/// title.
pub fn energy_plot(
    curves: &EnergyCurves,
    units: &Units,
    source: &str,
    out: &Path,
) -> Result<EnergyPlotSummary> {
    let (time_scale, time_unit, energy_unit) = match units.system {
        System::Natural => (1.0, "t [natural units]", "E [natural units]"),
        System::Astro => (units.time_myr, "t [Myr]", "E [M_sun (km/s)^2]"),
    };
    let colours = [
        RGBColor(214, 39, 40),
        RGBColor(255, 127, 14),
        RGBColor(31, 119, 180),
        BLACK,
    ];
    let series: Vec<Vec<(f64, f64)>> = (0..4)
        .map(|c| {
            curves
                .time
                .iter()
                .zip(&curves.energy)
                .map(|(&t, e)| (t * time_scale, e[c]))
                .collect()
        })
        .collect();
    let lines: Vec<Curve> = (0..4)
        .map(|c| Curve {
            label: COMPONENTS[c].to_string(),
            colour: colours[c],
            dashed: false,
            points: &series[c],
        })
        .collect();
    let e0 = curves.energy[0][3];
    let max_energy_error = curves
        .energy
        .iter()
        .map(|e| ((e[3] - e0) / e0).abs())
        .fold(0.0, f64::max);
    let title = format!("energies, {source}: max |dE/E0| = {max_energy_error:.2e}");
    figure::write_png(out, (960, 640 + TITLE_H), |root| {
        let body = figure::titled(root, &title)?;
        figure::line_chart(&body, time_unit, energy_unit, &lines)
    })?;
    Ok(EnergyPlotSummary {
        rows: curves.time.len(),
        t_first: curves.time[0] * time_scale,
        t_last: curves.time[curves.time.len() - 1] * time_scale,
        time_unit,
        max_energy_error,
    })
}
