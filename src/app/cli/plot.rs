//! `galmix plot density SNAPSHOT`: the gas surface density maps of src/app/plot.rs, and a
//! line saying what was drawn.

use crate::app::plot::{density_map, DensityMapOptions, DensityMapSummary};
use crate::io::snapshot;
use clap::Subcommand;
use std::fmt;
use std::path::{Path, PathBuf};

#[derive(Subcommand)]
pub(super) enum PlotCommand {
    /// Gas surface density face-on (x-y) and edge-on (x-z), log colour scale, axes in kpc.
    Density {
        snapshot: PathBuf,
        /// The run's params.toml (units); default: beside the snapshot's run.
        #[arg(long)]
        params: Option<PathBuf>,
        /// Output PNG (default: the snapshot's path with .png appended).
        #[arg(long, short)]
        out: Option<PathBuf>,
        /// Half-width of the panels in kpc (default: the radius holding 95% of the gas
        /// mass, rounded up).
        #[arg(long, value_name = "KPC")]
        extent: Option<f64>,
        /// Pixels along each side of a panel.
        #[arg(long, default_value_t = 256)]
        pixels: usize,
        /// Decades of surface density below the maximum that the colours span.
        #[arg(long, value_name = "DEX", default_value_t = 3.5)]
        range: f64,
    },
}

pub(super) fn execute(which: PlotCommand) -> anyhow::Result<()> {
    let PlotCommand::Density {
        snapshot,
        params,
        out,
        extent,
        pixels,
        range,
    } = which;
    let out = out.unwrap_or_else(|| snapshot::beside(&snapshot, "png"));
    crate::io::atomic::check_target(&out)?;
    let (params, s) = super::snapshot_and_params(&snapshot, params, &[])?;
    let units = params.units.resolve();
    let time_myr = s.time * units.time_myr;
    let opts = DensityMapOptions {
        pixels,
        half_width_kpc: extent,
        range_dex: range,
        source: snapshot
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
    };
    let summary = density_map(&s.particles, time_myr, &units, &opts, &out)?;
    let drawn = Drawn {
        out: &out,
        time_myr,
        summary: &summary,
    };
    println!("{drawn}");
    Ok(())
}

/// What `galmix plot density` drew.
struct Drawn<'a> {
    out: &'a Path,
    time_myr: f64,
    summary: &'a DensityMapSummary,
}

impl fmt::Display for Drawn<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = self.summary;
        write!(
            f,
            "wrote {}: {} gas particles, t = {:.1} Myr, half-width {} kpc, {}x{} pixels per panel, \
             Sigma_gas {:.3e} to {:.3e} M_sun/kpc^2 (colours from {:.3e})",
            self.out.display(),
            s.gas_particles,
            self.time_myr,
            s.half_width_kpc,
            s.pixels,
            s.pixels,
            s.sigma_min,
            s.sigma_max,
            s.sigma_floor
        )
    }
}
