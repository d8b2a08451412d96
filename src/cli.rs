//! The command line: `galmix run | ic | compare | bench | plot`. Parses arguments, sets up
//! logging and the progress display, and calls into the library.

use crate::analysis::{disk_profile, profiles, tracer_profiles};
use crate::backend::{self, BackendKind};
use crate::bench;
use crate::config::Params;
use crate::engine::run::{self, Observer, RunOptions, Start};
use crate::engine::Simulation;
use crate::io::tipsy;
use anyhow::{bail, Context};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "galmix",
    version,
    about = "SPH + gravity simulator with contour-advection tracers"
)]
struct Cli {
    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a simulation from a parameter file (default: the embedded Evrard collapse).
    Run {
        /// Parameter file (TOML); omitted, the embedded params/evrard.toml.
        params: Option<PathBuf>,
        /// Override a parameter, e.g. --set sph.alpha=0.5 (repeatable).
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        overrides: Vec<String>,
        /// Run directory (default: runs/<run.name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Continue from a checkpoint (its parameters, plus any --set).
        #[arg(long, value_name = "CHECKPOINT")]
        restart: Option<PathBuf>,
        /// Overwrite a run directory that already holds a run.
        #[arg(long)]
        force: bool,
        /// cpu, gpu (any wgpu adapter, lavapipe included) or auto (a hardware GPU if
        /// there is one, else the CPU).
        #[arg(long, value_enum, default_value = "cpu")]
        backend: BackendKind,
    },
    /// Write initial conditions to a TIPSY file.
    Ic {
        #[command(subcommand)]
        which: IcCommand,
    },
    /// Compare a snapshot with a reference solution.
    Compare {
        #[command(subcommand)]
        which: CompareCommand,
    },
    /// Time the gravity solver or whole steps (see src/bench.rs).
    Bench {
        #[command(subcommand)]
        which: BenchCommand,
    },
    /// Draw a snapshot as a PNG (see src/plot.rs).
    Plot {
        #[command(subcommand)]
        which: PlotCommand,
    },
}

#[derive(Subcommand)]
enum PlotCommand {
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

#[derive(Subcommand)]
enum BenchCommand {
    /// One AP3M force evaluation on a uniform cube and a Plummer sphere per N.
    Gravity {
        /// Particle counts, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "10000,100000,1000000")]
        sizes: Vec<usize>,
        /// Timed evaluations per case after one warm-up; the best is reported.
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        /// Seed of the initial conditions.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Backend of the mesh assignment and pair forces: cpu, gpu, auto.
        #[arg(long, value_enum, default_value = "cpu")]
        backend: BackendKind,
        /// Also write the report as JSON to this file.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Whole steps on the Evrard sphere of about N particles.
    Step {
        /// Target particle counts, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "10000")]
        sizes: Vec<usize>,
        /// Timed steps per size.
        #[arg(long, default_value_t = 10)]
        steps: usize,
        /// Distributions, comma-separated: evrard, uniform.
        #[arg(long, value_enum, value_delimiter = ',', default_value = "evrard")]
        distributions: Vec<bench::StepDistribution>,
        /// Backends, comma-separated: cpu, gpu, auto.
        #[arg(long, value_enum, value_delimiter = ',', default_value = "cpu")]
        backend: Vec<BackendKind>,
        /// gravity.solver: ap3m, direct or none.
        #[arg(long, default_value = "ap3m")]
        solver: String,
        /// Override a parameter, e.g. --set gravity.mesh=64 (repeatable, applied last).
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        overrides: Vec<String>,
        /// Also write the report as JSON to this file.
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum IcCommand {
    /// The Evrard sphere (thesis §2.3).
    Evrard {
        #[arg(long, default_value_t = 32)]
        n_side: u32,
        #[arg(long, short, default_value = "evrard_ic.tipsy")]
        out: PathBuf,
    },
    /// A disk galaxy of thesis Table 3.1 (its preset params/modelN.toml) or of a parameter
    /// file's [initial_conditions.disk]; writes the TIPSY file and Toomre Q(R) beside it
    /// (<out>.toomre.csv), and prints the scales and Q at 2.5 scale lengths.
    Disk {
        /// Table 3.1 model number: 63, 64, 75, 118, 136, 147, 165, 183 or 202.
        #[arg(long, conflicts_with = "params")]
        model: Option<u32>,
        /// A parameter file with generator = "disk" instead of a preset.
        #[arg(long)]
        params: Option<PathBuf>,
        /// Override a parameter, e.g. --set initial_conditions.disk.seed=7 (repeatable).
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        overrides: Vec<String>,
        /// Scale every particle count by this (0.1: a tenth of the thesis's resolution).
        #[arg(long, default_value_t = 1.0)]
        resolution: f64,
        /// Output file (default: modelN.tipsy, or disk.tipsy with --params).
        #[arg(long, short)]
        out: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum CompareCommand {
    /// Two runs' energy curves: the largest difference of the kinetic, thermal, potential
    /// and total energies up to each time, in units of |W(0)| of the first run (the second
    /// run interpolated onto the first's times).
    Energy {
        /// The first run (its directory or energy.csv).
        a: PathBuf,
        /// The second run.
        b: PathBuf,
        /// Times to report up to, comma-separated (default: quarters of the first run).
        #[arg(long, value_delimiter = ',')]
        until: Vec<f64>,
    },
    /// AP3M accelerations of a snapshot against direct summation: rms and 99.9th
    /// percentile relative error, and the refinements placed.
    Gravity {
        snapshot: PathBuf,
        /// The run's params.toml (gravity settings); default: beside the snapshot's run.
        #[arg(long)]
        params: Option<PathBuf>,
        /// Override a parameter, e.g. --set gravity.mesh=64 (repeatable).
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        overrides: Vec<String>,
    },
    /// Density and radial-velocity profiles of an Evrard snapshot against the reference.
    Evrard {
        snapshot: PathBuf,
        /// Reference table: radius, density, entropy, v_r (G = M = R = 1).
        #[arg(long, default_value = "../shared/reference/evrard_exact_t0.8.txt")]
        reference: PathBuf,
        /// The run's params.toml (units, gamma); default: beside the snapshot's run.
        #[arg(long)]
        params: Option<PathBuf>,
        #[arg(long, default_value_t = 40)]
        bins: usize,
    },
    /// A disk snapshot's stellar and gas profiles in annuli of h/2 against a reference
    /// snapshot (usually the run's first): Σ, median |z|, σ_R, rotation and Toomre Q, and
    /// the largest changes of Σ* and of the stellar height between 0.5 h and 4 h.
    Disk {
        snapshot: PathBuf,
        /// Reference snapshot (default: snap_0000.tipsy beside the snapshot).
        #[arg(long)]
        reference: Option<PathBuf>,
        /// The run's params.toml (generator = "disk"); default: beside the snapshot's run.
        #[arg(long)]
        params: Option<PathBuf>,
        /// Inner and outer radius of the comparison, in scale lengths.
        #[arg(long, default_value_t = 0.5)]
        from: f64,
        #[arg(long, default_value_t = 4.0)]
        to: f64,
    },
    /// Tracer against gas radial profiles of a snapshot (thesis fig. 2.6): per bin of equal
    /// gas count, the tracer/gas number-density ratio and both mean radial velocities.
    Tracers {
        snapshot: PathBuf,
        /// The run's params.toml (units, softening); default: beside the snapshot's run.
        #[arg(long)]
        params: Option<PathBuf>,
        #[arg(long, default_value_t = 30)]
        bins: usize,
        /// Inner radius in softening lengths (gravity.softening).
        #[arg(long, default_value_t = 5.0)]
        inner_softenings: f64,
    },
}

/// A snapshot and the parameters of its run (`params`, or the run's params.toml beside it,
/// or the embedded defaults), with `overrides`.
fn snapshot_and_params(
    snapshot: &std::path::Path,
    params: Option<PathBuf>,
    overrides: &[String],
) -> anyhow::Result<(Params, crate::Particles)> {
    let path = params.unwrap_or_else(|| run_params_beside(snapshot));
    let params = if path.exists() {
        Params::from_file(&path, overrides)?
    } else {
        Params::evrard_default(overrides)?
    };
    let p = tipsy::read(snapshot, &params.units.resolve(), params.sph.gamma)?;
    Ok((params, p))
}

/// `params.toml` of the run a snapshot belongs to (`RUN/snapshots/snap_N.tipsy`).
fn run_params_beside(snapshot: &std::path::Path) -> PathBuf {
    snapshot
        .parent()
        .and_then(|p| p.parent())
        .map(|p| p.join("params.toml"))
        .unwrap_or_else(|| PathBuf::from("params.toml"))
}

/// The progress bar the logger must pause for while it prints.
static BAR: Mutex<Option<ProgressBar>> = Mutex::new(None);

struct Logger;
impl log::Log for Logger {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::Level::Info
    }
    fn log(&self, r: &log::Record) {
        if !self.enabled(r.metadata()) {
            return;
        }
        let line = match r.level() {
            log::Level::Info => format!("{}", r.args()),
            l => format!("{l}: {}", r.args()),
        };
        match BAR.lock().ok().and_then(|b| b.clone()) {
            Some(bar) => bar.suspend(|| eprintln!("{line}")),
            None => eprintln!("{line}"),
        }
    }
    fn flush(&self) {}
}
static LOGGER: Logger = Logger;

/// A progress bar on a terminal, plain periodic lines otherwise.
struct Progress {
    start: Instant,
    t_end: f64,
    bar: Option<ProgressBar>,
    every: u64,
    first_step: u64,
}

impl Observer for Progress {
    fn started(&mut self, sim: &Simulation, t_end: f64) {
        self.t_end = t_end;
        self.every = sim.params.output.log_every;
        self.first_step = sim.step;
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::new(1000);
            bar.set_style(
                ProgressStyle::with_template("{bar:30} {msg} [{elapsed_precise}, ETA {eta}]")
                    .expect("valid template"),
            );
            *BAR.lock().unwrap() = Some(bar.clone());
            self.bar = Some(bar);
        }
    }
    fn stepped(&mut self, sim: &Simulation, dt: f64) {
        let secs = self.start.elapsed().as_secs_f64();
        let rate = (sim.step - self.first_step) as f64 / secs.max(1e-9);
        let frac = (sim.time / self.t_end.max(1e-300)).clamp(0.0, 1.0);
        // which particle limits the step: what a user needs when a run slows down
        let limiter = match sim
            .dt_limiter
            .and_then(|id| sim.particles.id.iter().position(|&j| j == id))
        {
            Some(i) => format!(
                " (set by {:?} {})",
                sim.particles.kind[i], sim.particles.id[i]
            )
            .to_lowercase(),
            None => String::new(),
        };
        let msg = format!(
            "step {} t = {:.5} ({:.1} Myr) dt = {:.3e}{limiter} {:.2} steps/s",
            sim.step,
            sim.time,
            sim.time * sim.units.time_myr,
            dt,
            rate
        );
        match &self.bar {
            Some(bar) => {
                bar.set_position((frac * 1000.0) as u64);
                bar.set_message(msg);
            }
            None if sim.step.is_multiple_of(self.every) => {
                let eta = if frac > 0.0 {
                    secs * (1.0 - frac) / frac
                } else {
                    0.0
                };
                log::info!("{msg}, ETA {eta:.0} s");
            }
            None => {}
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
        *BAR.lock().unwrap() = None;
    }
}

fn execute(cli: Cli) -> anyhow::Result<()> {
    if let Some(n) = cli.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("setting the thread count")?;
    }
    match cli.command {
        Command::Run {
            params,
            overrides,
            out,
            restart,
            force,
            backend,
        } => {
            let (backend, note) = backend::open(backend)?;
            if let Some(note) = note {
                log::info!("{note}");
            }
            let start = match (&restart, &params) {
                (Some(ck), None) => Start::Restart(ck.clone(), overrides),
                (Some(_), Some(_)) => bail!("give either a parameter file or --restart, not both"),
                (None, Some(path)) => Start::Fresh(Box::new(Params::from_file(path, &overrides)?)),
                (None, None) => Start::Fresh(Box::new(Params::evrard_default(&overrides)?)),
            };
            let mut progress = Progress {
                start: Instant::now(),
                t_end: 1.0,
                bar: None,
                every: 50,
                first_step: 0,
            };
            let summary = run::run(
                start,
                backend,
                &RunOptions {
                    out_dir: out,
                    force,
                },
                &mut progress,
            )?;
            drop(progress);
            println!(
                "run finished in {}: {} steps to t = {:.6} in {:.1} s; energy {:.6e} -> {:.6e}, max |dE/E0| = {:.3e}",
                summary.out_dir.display(),
                summary.steps,
                summary.time,
                summary.wall_seconds,
                summary.initial_energy,
                summary.final_energy,
                summary.max_energy_error
            );
        }
        Command::Ic {
            which: IcCommand::Evrard { n_side, out },
        } => {
            let params =
                Params::evrard_default(&[format!("initial_conditions.evrard.n_side={n_side}")])?;
            let p = crate::ic::build(&params)?;
            let info = tipsy::SnapshotInfo {
                time: 0.0,
                units: params.units.resolve(),
                gamma: params.sph.gamma,
                softening: params.gravity.softening,
            };
            tipsy::write(&out, &p, &info)?;
            println!("wrote {} gas particles to {}", p.len(), out.display());
        }
        Command::Ic {
            which:
                IcCommand::Disk {
                    model,
                    params,
                    overrides,
                    resolution,
                    out,
                },
        } => {
            let mut overrides = overrides;
            let mut base = match (&params, model) {
                (Some(path), _) => Params::from_file(path, &overrides)?,
                (None, m) => Params::disk_preset(m.unwrap_or(63), &overrides)?,
            };
            if resolution != 1.0 {
                if !(resolution.is_finite() && resolution > 0.0) {
                    bail!("--resolution {resolution}: must be finite and > 0");
                }
                let d = &base.initial_conditions.disk;
                for (k, n) in [
                    ("n_dark", d.n_dark),
                    ("n_star", d.n_star),
                    ("n_gas", d.n_gas),
                ] {
                    let scaled = (n as f64 * resolution).round().max(1.0) as u32;
                    overrides.push(format!("initial_conditions.disk.{k}={scaled}"));
                }
                let text = base.to_toml_string();
                base = Params::from_toml_str(&text, "parameters", &overrides)?;
            }
            let out = out.unwrap_or_else(|| match (&params, model) {
                (Some(_), _) => PathBuf::from("disk.tipsy"),
                (None, m) => PathBuf::from(format!("model{}.tipsy", m.unwrap_or(63))),
            });
            let units = base.units.resolve();
            let started = Instant::now();
            let (p, report) = crate::ic::disk_with_report(&base)?;
            let info = tipsy::SnapshotInfo {
                time: 0.0,
                units,
                gamma: base.sph.gamma,
                softening: base.gravity.softening,
            };
            tipsy::write(&out, &p, &info)?;
            let qpath = tipsy::aux_path(&out, "toomre.csv");
            crate::io::atomic::write_atomic(&qpath, |w| {
                std::io::Write::write_all(w, report.toomre_csv.as_bytes())
            })?;
            println!(
                "wrote {} particles ({} gas, {} dark, {} star) to {} in {:.1} s; Q(R) in {}",
                p.len(),
                p.count(crate::Kind::Gas),
                p.count(crate::Kind::Dark),
                p.count(crate::Kind::Star),
                out.display(),
                started.elapsed().as_secs_f64(),
                qpath.display()
            );
            println!("{}", report.summary());
            if let Some(row) = model.and_then(crate::galaxy::table_row) {
                println!(
                    "Table 3.1, model {}: h = {} kpc ({:+.2}%), Q = {}",
                    row.number,
                    row.h_kpc,
                    100.0 * (report.scale_length / row.h_kpc - 1.0),
                    row.q
                );
            }
        }
        Command::Compare {
            which:
                CompareCommand::Disk {
                    snapshot,
                    reference,
                    params,
                    from,
                    to,
                },
        } => {
            let (params, p) = snapshot_and_params(&snapshot, params, &[])?;
            let reference = reference.unwrap_or_else(|| snapshot.with_file_name("snap_0000.tipsy"));
            let units = params.units.resolve();
            let gamma = params.sph.gamma;
            let p0 = tipsy::read(&reference, &units, gamma)?;
            let d = &params.initial_conditions.disk;
            let galaxy = crate::galaxy::Galaxy::new(d.model(), d.scale_height, d.disk_cutoff);
            let h = galaxy.scale_length();
            let edges = disk_profile::centred_edges(0.5 * h, to.max(1.0) * h);
            let (now, before) = (
                disk_profile::rings(&p, &units, gamma, &edges),
                disk_profile::rings(&p0, &units, gamma, &edges),
            );
            println!(
                "# {} against {} (h = {h:.3} kpc)",
                snapshot.display(),
                reference.display()
            );
            println!(
                "# R/h  n_star  Sigma_star  ref  ratio  median|z|  ref  ratio  sigma_R  v_phi  Sigma_gas  Q"
            );
            for (a, b) in now.iter().zip(&before) {
                let q = crate::analysis::toomre::measured(a, &galaxy);
                println!(
                    "{:5.2} {:7} {:.4e} {:.4e} {:6.3} {:7.4} {:7.4} {:6.3} {:7.2} {:7.2} {:.4e} {:6.3}",
                    a.centre() / h,
                    a.stars.count,
                    a.stars.surface_density,
                    b.stars.surface_density,
                    a.stars.surface_density / b.stars.surface_density,
                    a.stars.median_abs_z,
                    b.stars.median_abs_z,
                    a.stars.median_abs_z / b.stars.median_abs_z,
                    a.stars.sigma_r,
                    a.stars.mean_v_phi,
                    a.gas.surface_density,
                    q.combined
                );
            }
            let heights = (
                disk_profile::stellar_median_height(&p, &units, from * h, to * h),
                disk_profile::stellar_median_height(&p0, &units, from * h, to * h),
            );
            let drift = disk_profile::stellar_drift(&now, &before, from * h, to * h, heights);
            println!(
                "{from} h to {to} h: largest |ΔΣ*/Σ*| = {:.3}, largest |Δ median|z| / median|z|| = {:.3}; \
                 stellar median |z| {:.4} -> {:.4} kpc ({:+.1}%)",
                drift.max_surface_density_change,
                drift.max_height_change,
                drift.median_abs_z_reference,
                drift.median_abs_z,
                100.0 * drift.height_change()
            );
        }
        Command::Compare {
            which:
                CompareCommand::Tracers {
                    snapshot,
                    params,
                    bins,
                    inner_softenings,
                },
        } => {
            let (params, p) = snapshot_and_params(&snapshot, params, &[])?;
            let r_min = inner_softenings * params.gravity.softening;
            let b = tracer_profiles::tracer_bins(&p, bins, r_min)?;
            println!("# r_lo r_hi gas tracers density_ratio v_r_gas v_r_tracer");
            for bin in &b {
                println!(
                    "{:.5} {:.5} {:6} {:6} {:.4} {:+.4} {:+.4}",
                    bin.r_lo,
                    bin.r_hi,
                    bin.gas_count,
                    bin.tracer_count,
                    bin.density_ratio,
                    bin.v_r_gas,
                    bin.v_r_tracer
                );
            }
            let s = tracer_profiles::summarise(&b);
            println!(
                "{} bins beyond r = {r_min}: tracer/gas density ratio mean |1 - ratio| = {:.4}, max {:.4}; \
                 mean |v_r,tracer - v_r,gas| = {:.4} ({:.4} of max |v_r,gas|)",
                s.bins,
                s.mean_density_error,
                s.max_density_error,
                s.mean_v_r_error,
                s.relative_v_r_error
            );
        }
        Command::Compare {
            which: CompareCommand::Energy { a, b, until },
        } => {
            use crate::analysis::energy_curves::{drift, EnergyCurves, COMPONENTS};
            let (ca, cb) = (EnergyCurves::read(&a)?, EnergyCurves::read(&b)?);
            let end = ca.time.last().copied().unwrap_or(0.0);
            let until = if until.is_empty() {
                (1..=4).map(|k| end * k as f64 / 4.0).collect()
            } else {
                until
            };
            println!(
                "# {} against {}: largest |dE| / |W(0)| up to t (W(0) = {:.6e})",
                b.display(),
                a.display(),
                ca.energy[0][2]
            );
            println!("# until {} worst", COMPONENTS.join(" "));
            for d in drift(&ca, &cb, &until) {
                println!(
                    "{:.4} {:.3e} {:.3e} {:.3e} {:.3e} {:.3e}",
                    d.until,
                    d.max[0],
                    d.max[1],
                    d.max[2],
                    d.max[3],
                    d.worst()
                );
            }
        }
        Command::Compare {
            which:
                CompareCommand::Gravity {
                    snapshot,
                    params,
                    overrides,
                },
        } => {
            let (params, p) = snapshot_and_params(&snapshot, params, &overrides)?;
            let report = crate::analysis::force_accuracy::ap3m_against_direct(&params, &p);
            println!("{report}");
        }
        Command::Compare {
            which:
                CompareCommand::Evrard {
                    snapshot,
                    reference,
                    params,
                    bins,
                },
        } => {
            let (_, p) = snapshot_and_params(&snapshot, params, &[])?;
            let reference = profiles::Reference::read(&reference)
                .with_context(|| "reading the Evrard reference profile")?;
            let b = profiles::radial_bins(&p, 0.01, 1.0, bins);
            println!("# radius count log10_rho log10_rho_ref v_r v_r_ref");
            for bin in &b {
                println!(
                    "{:.5} {:6} {:+.4} {:+.4} {:+.4} {:+.4}",
                    bin.radius,
                    bin.count,
                    bin.log_density,
                    reference.at(&reference.density, bin.radius).log10(),
                    bin.v_r,
                    reference.at(&reference.v_r, bin.radius)
                );
            }
            for (lo, hi) in [(0.2, 0.7), (0.01, 1.0)] {
                let (drho, dv, n) = profiles::compare(&b, &reference, lo, hi);
                println!("{lo} < r < {hi}: mean |dlog10 rho| = {drho:.4}, mean |dv_r| = {dv:.4} ({n} bins)");
            }
        }
        Command::Plot {
            which:
                PlotCommand::Density {
                    snapshot,
                    params,
                    out,
                    extent,
                    pixels,
                    range,
                },
        } => {
            let (params, p) = snapshot_and_params(&snapshot, params, &[])?;
            let units = params.units.resolve();
            let time_myr = tipsy::read_time(&snapshot)? * units.time_myr;
            let out = out.unwrap_or_else(|| tipsy::aux_path(&snapshot, "png"));
            let opts = crate::plot::DensityMapOptions {
                pixels,
                half_width_kpc: extent,
                range_dex: range,
                source: snapshot
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default(),
            };
            let s = crate::plot::density_map(&p, time_myr, &units, &opts, &out)?;
            println!(
                "wrote {}: {} gas particles, t = {time_myr:.1} Myr, half-width {} kpc, {}x{} pixels per panel, \
                 Sigma_gas {:.3e} to {:.3e} M_sun/kpc^2 (colours from {:.3e})",
                out.display(),
                s.gas_particles,
                s.half_width_kpc,
                s.pixels,
                s.pixels,
                s.sigma_min,
                s.sigma_max,
                s.sigma_floor
            );
        }
        Command::Bench { which } => match which {
            BenchCommand::Gravity {
                sizes,
                repeat,
                seed,
                backend,
                json,
            } => {
                let report = bench::gravity(&bench::GravityOptions {
                    sizes,
                    repeat,
                    seed,
                    backend,
                })?;
                print!("{}", report.table());
                if let Some(path) = json {
                    bench::write_json(&path, &report)?;
                }
            }
            BenchCommand::Step {
                sizes,
                distributions,
                backend,
                steps,
                solver,
                overrides,
                json,
            } => {
                let report = bench::step(&bench::StepOptions {
                    sizes,
                    distributions,
                    backends: backend,
                    steps,
                    solver,
                    overrides,
                })?;
                print!("{}", report.table());
                if let Some(path) = json {
                    bench::write_json(&path, &report)?;
                }
            }
        },
    }
    Ok(())
}

pub fn main() -> std::process::ExitCode {
    let _ = log::set_logger(&LOGGER).map(|()| log::set_max_level(log::LevelFilter::Info));
    match execute(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            std::process::ExitCode::FAILURE
        }
    }
}
