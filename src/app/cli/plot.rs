//! `galmix plot density SNAPSHOT`, `galmix plot contour SNAPSHOT`, `galmix plot energy
//! RUN_DIR`, `galmix plot length RUN_DIR` and `galmix plot sweep DIR`: the figures of
//! src/app/plot.rs, plot_contour.rs, plot_energy.rs, plot_length.rs and plot_sweep.rs,
//! each with a line saying what was drawn.

use crate::analysis::energy_curves::EnergyCurves;
use crate::analysis::lyapunov::{FitWindow, LyapunovReport, ShearRemoval};
use crate::app::plot::{density_map, DensityMapOptions, DensityMapSummary};
use crate::app::plot_contour::{contour_plot, ContourPlotOptions};
use crate::app::plot_energy::energy_plot;
use crate::app::plot_length::length_figure;
use crate::app::plot_sweep::{q_lambda_figure, q_lambda_points, SweepAxis};
use crate::io::{contour_membership, snapshot};
use crate::Error;
use clap::Subcommand;
use std::fmt;
use std::path::{Path, PathBuf};

/// What every map of a snapshot takes.
#[derive(clap::Args)]
pub(super) struct MapArgs {
    snapshot: PathBuf,
    /// The run's params.toml (units); default: beside the snapshot's run.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Output PNG (default: beside the snapshot, `.png` appended for density,
    /// `.contour.png` for contours).
    #[arg(long, short)]
    out: Option<PathBuf>,
    /// Half-width of the panels in kpc (default: the radius holding 95% of the gas
    /// mass, rounded up).
    #[arg(long, value_name = "KPC")]
    extent: Option<f64>,
}

#[derive(Subcommand)]
pub(super) enum PlotCommand {
    /// Gas surface density face-on (x-y) and edge-on (x-z), log colour scale, axes in kpc.
    Density {
        #[command(flatten)]
        map: MapArgs,
        /// Pixels along each side of a panel.
        #[arg(long, default_value_t = 256)]
        pixels: usize,
        /// Decades of surface density below the maximum that the colours span.
        #[arg(long, value_name = "DEX", default_value_t = 3.5)]
        range: f64,
    },
    /// The contours (members joined in order) over the gas (red dots), tracers as blue
    /// stars, face-on and edge-on (thesis Figs. 3.1, 3.2, 5.1).
    Contour {
        #[command(flatten)]
        map: MapArgs,
    },
    /// ln L, ln L_shear and ln ΔL of a contour against time (what the shear removal of
    /// `analyze lyapunov` takes out), from RUN_DIR/contour.csv and its snapshots.
    Length {
        run_dir: PathBuf,
        /// The contour's id.
        #[arg(long, default_value_t = 0)]
        contour: u32,
        /// kinematic: L_shear the length rotation alone gives the initial contour; linear:
        /// a + b t of L = a + b t + A exp(λt) fitted over the window.
        #[arg(long, value_enum, default_value = "kinematic")]
        shear: ShearRemoval,
        /// The window [Myr] the rotation curve is averaged (kinematic) or the fit made
        /// (linear) over; default: the whole run.
        #[arg(long, default_value_t = 0.0)]
        from: f64,
        #[arg(long)]
        to: Option<f64>,
        /// Output PNG (default: RUN_DIR/length.png).
        #[arg(long, short)]
        out: Option<PathBuf>,
    },
    /// A sweep over disk models as the Q-λ relation: each row's λ ± 2σ (its summary's,
    /// as `sweep status` fits it) against its model's Toomre Q at 2.5 h.
    Sweep {
        /// The sweep's directory (`galmix sweep run ... --out DIR`).
        dir: PathBuf,
        #[command(flatten)]
        fit: super::analyze::FitArgs,
        /// Draw t_d in orbital periods at 2.5 h (the model's 2π R / v_c) in place of λ.
        #[arg(long)]
        orbits: bool,
        /// Output PNG (default: DIR/q_lambda.png, with --orbits DIR/q_orbits.png).
        #[arg(long, short)]
        out: Option<PathBuf>,
    },
    /// Kinetic, thermal, potential and total energy against time, from RUN_DIR/energy.csv.
    Energy {
        run_dir: PathBuf,
        /// Output PNG (default: RUN_DIR/energy.png).
        #[arg(long, short)]
        out: Option<PathBuf>,
    },
}

pub(super) fn execute(which: PlotCommand) -> anyhow::Result<()> {
    match which {
        PlotCommand::Density { map, pixels, range } => density(map, pixels, range),
        PlotCommand::Contour { map } => contour(map),
        PlotCommand::Energy { run_dir, out } => energy(&run_dir, out),
        PlotCommand::Sweep {
            dir,
            fit,
            orbits,
            out,
        } => {
            let axis = match orbits {
                true => SweepAxis::Orbits,
                false => SweepAxis::Lambda,
            };
            sweep(&dir, fit.window()?, axis, out)
        }
        PlotCommand::Length {
            run_dir,
            contour,
            shear,
            from,
            to,
            out,
        } => length(&run_dir, contour, shear, (from, to), out),
    }
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// A map's snapshot, read with its run's units, and where its PNG goes.
struct MapInput {
    snapshot: PathBuf,
    out: PathBuf,
    extent: Option<f64>,
    units: crate::units::Units,
    particles: crate::particles::Particles,
    time_myr: f64,
}

impl MapArgs {
    /// Read the snapshot; the PNG goes to `--out`, or beside it with `.suffix` appended
    /// (checked writable before anything is drawn).
    fn open(self, suffix: &str) -> anyhow::Result<MapInput> {
        let out = self
            .out
            .unwrap_or_else(|| snapshot::beside(&self.snapshot, suffix));
        crate::io::atomic::check_target(&out)?;
        let (params, s) = super::snapshot_and_params(&self.snapshot, self.params, &[])?;
        let units = params.units.resolve();
        Ok(MapInput {
            snapshot: self.snapshot,
            out,
            extent: self.extent,
            units,
            particles: s.particles,
            time_myr: s.time * units.time_myr,
        })
    }
}

fn density(map: MapArgs, pixels: usize, range: f64) -> anyhow::Result<()> {
    let m = map.open("png")?;
    let (out, time_myr) = (&m.out, m.time_myr);
    let opts = DensityMapOptions {
        pixels,
        half_width_kpc: m.extent,
        range_dex: range,
        source: file_name(&m.snapshot),
    };
    let summary = density_map(&m.particles, time_myr, &m.units, &opts, out)?;
    let drawn = Drawn {
        out,
        time_myr,
        summary: &summary,
    };
    println!("{drawn}");
    Ok(())
}

fn contour(map: MapArgs) -> anyhow::Result<()> {
    let m = map.open("contour.png")?;
    let (snapshot, out, time_myr) = (m.snapshot.as_path(), &m.out, m.time_myr);
    let membership = contour_membership::read(snapshot)?;
    if membership.is_empty() {
        return Err(Error::Invalid(format!(
            "{}: no contours beside this snapshot (a run with contours writes {})",
            snapshot.display(),
            contour_membership::path_of(snapshot).display()
        ))
        .into());
    }
    let opts = ContourPlotOptions {
        half_width_kpc: m.extent,
        source: format!("({})", file_name(snapshot)),
    };
    let d = contour_plot(&m.particles, &membership, time_myr, &m.units, &opts, out)?;
    let contours: Vec<String> = d
        .contours
        .iter()
        .map(|(id, n, l)| format!("contour {id}: {n} members, length {l:.3} kpc"))
        .collect();
    println!(
        "wrote {}: t = {time_myr:.1} Myr, {} gas particles, {} tracers, half-width {} kpc; {}",
        out.display(),
        d.gas_particles,
        d.tracers,
        d.half_width_kpc,
        contours.join("; ")
    );
    Ok(())
}

fn length(
    run_dir: &Path,
    contour: u32,
    shear: ShearRemoval,
    window: (f64, Option<f64>),
    out: Option<PathBuf>,
) -> anyhow::Result<()> {
    let out = out.unwrap_or_else(|| run_dir.join("length.png"));
    crate::io::atomic::check_target(&out)?;
    let params = super::load_params(Some(&run_dir.join("params.toml")), &[])?;
    let units = params.units.resolve();
    // the figure draws the whole series, the stretch past a tracer cap included
    let fit = FitWindow {
        shear,
        from: window.0,
        to: window.1,
        past_cap: true,
    };
    let r = LyapunovReport::new(run_dir, &units, params.sph.gamma, contour, fit)?;
    length_figure(&r, &out)?;
    let b = &r.on_length;
    let last = b.length.len() - 1;
    println!(
        "wrote {}: contour {contour}, {} rows, {:.1} to {:.1} Myr; L {:.3} -> {:.3} kpc, L_shear {:.3} -> {:.3} kpc, ΔL at the end {:.3} kpc",
        out.display(),
        r.time.len(),
        r.time[0],
        r.time[last],
        b.length[0],
        b.length[last],
        b.shear_length[0],
        b.shear_length[last],
        b.delta[last]
    );
    Ok(())
}

fn energy(run_dir: &Path, out: Option<PathBuf>) -> anyhow::Result<()> {
    let out = out.unwrap_or_else(|| run_dir.join("energy.png"));
    crate::io::atomic::check_target(&out)?;
    let params_path = run_dir.join("params.toml");
    let params = super::load_params(params_path.exists().then_some(params_path.as_path()), &[])?;
    let curves = EnergyCurves::read(run_dir)?;
    let d = energy_plot(
        &curves,
        &params.units.resolve(),
        &run_dir.display().to_string(),
        &out,
    )?;
    println!(
        "wrote {}: {} rows, {} from {:.4} to {:.4}, max |dE/E0| = {:.3e}",
        out.display(),
        d.rows,
        d.time_unit,
        d.t_first,
        d.t_last,
        d.max_energy_error
    );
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

fn sweep(
    dir: &Path,
    fit: crate::batch::FitWindow,
    axis: SweepAxis,
    out: Option<PathBuf>,
) -> anyhow::Result<()> {
    let (file, what) = match axis {
        SweepAxis::Lambda => ("q_lambda.png", "λ"),
        SweepAxis::Orbits => ("q_orbits.png", "t_d / T_orb"),
    };
    let out = out.unwrap_or_else(|| dir.join(file));
    crate::io::atomic::check_target(&out)?;
    let (sweep, rows) = super::sweep::load_summary(dir, fit)?;
    let (points, left_out) = q_lambda_points(&rows, axis);
    if points.is_empty() {
        return Err(Error::Invalid(format!(
            "{}: no row has both a Toomre Q and a {what} to draw: {}",
            dir.display(),
            left_out.join(", ")
        ))
        .into());
    }
    let title = format!("{what} against Q: {}", sweep.description);
    q_lambda_figure(&points, axis, &title, &out)?;
    let drawn: Vec<String> = points
        .iter()
        .map(|p| {
            format!(
                "{} Q {:.3} {what} {:.5} ± {:.5}",
                p.name, p.q, p.value, p.two_sigma
            )
        })
        .collect();
    println!("wrote {}: {}", out.display(), drawn.join("; "));
    if !left_out.is_empty() {
        println!("  not drawn: {}", left_out.join(", "));
    }
    Ok(())
}
