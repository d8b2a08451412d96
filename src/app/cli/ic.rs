//! `galmix ic evrard | sedov | disk`: initial conditions written as a snapshot (TIPSY, or
//! HDF5 in SWIFT's layout where the output is named `.hdf5`), and what was written said
//! in a line (for a disk, with its scales and Toomre Q).

use crate::config::Params;
use crate::galaxy;
use crate::ic::disk::DiskReport;
use crate::io::atomic::check_target;
use crate::io::snapshot::{self, SnapshotInfo};
use crate::particles::{Kind, Particles};
use anyhow::bail;
use clap::Subcommand;
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Subcommand)]
pub(super) enum IcCommand {
    /// The Evrard sphere (thesis §2.3).
    Evrard {
        #[arg(long, default_value_t = 32)]
        n_side: u32,
        #[arg(long, short, default_value = "evrard_ic.tipsy")]
        out: PathBuf,
    },
    /// A Sedov-Taylor blast (params/sedov.toml): n_side^3 lattice, E in the central n_hot.
    Sedov {
        #[arg(long, default_value_t = 32)]
        n_side: u32,
        #[arg(long, short, default_value = "sedov_ic.tipsy")]
        out: PathBuf,
    },
    /// A disk galaxy of thesis Table 3.1 (its preset params/modelN.toml) or of a parameter
    /// file's [initial_conditions.disk]; writes the TIPSY file and Toomre Q(R) beside it
    /// (<out>.toomre.csv), and prints the scales and Q at 2.5 scale lengths.
    Disk(DiskArgs),
}

#[derive(clap::Args)]
pub(super) struct DiskArgs {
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
}

pub(super) fn execute(which: IcCommand) -> anyhow::Result<()> {
    match which {
        IcCommand::Evrard { n_side, out } => evrard(n_side, &out),
        IcCommand::Sedov { n_side, out } => sedov(n_side, &out),
        IcCommand::Disk(args) => disk(args),
    }
}

/// Initial conditions `p` of `params` written to `out` in the format its name says.
pub(super) fn write_ic(out: &Path, p: &Particles, params: &Params) -> crate::Result<()> {
    let run = snapshot::RunContext {
        params,
        contours: &[],
    };
    snapshot::write_run(out, p, &info_at_start(params), &run)
}

/// What a snapshot of initial conditions holds beyond the particles: t = 0.
pub(super) fn info_at_start(params: &Params) -> SnapshotInfo {
    SnapshotInfo {
        time: 0.0,
        units: params.units.resolve(),
        gamma: params.sph.gamma,
        softening: params.gravity.softening,
    }
}

fn evrard(n_side: u32, out: &Path) -> anyhow::Result<()> {
    let params = Params::evrard_default(&[format!("initial_conditions.evrard.n_side={n_side}")])?;
    write_gas(&params, out)
}

fn sedov(n_side: u32, out: &Path) -> anyhow::Result<()> {
    let params = Params::sedov_default(&[format!("initial_conditions.sedov.n_side={n_side}")])?;
    write_gas(&params, out)
}

/// The initial conditions `params` build, written to `out`.
fn write_gas(params: &Params, out: &Path) -> anyhow::Result<()> {
    check_target(out)?;
    let p = crate::ic::build(params)?;
    write_ic(out, &p, params)?;
    println!("wrote {} gas particles to {}", p.len(), out.display());
    Ok(())
}

fn disk(args: DiskArgs) -> anyhow::Result<()> {
    let DiskArgs {
        model,
        params,
        mut overrides,
        resolution,
        out,
    } = args;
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
        base = base.with_overrides("parameters", &overrides)?;
    }
    let out = out.unwrap_or_else(|| match (&params, model) {
        (Some(_), _) => PathBuf::from("disk.tipsy"),
        (None, m) => PathBuf::from(format!("model{}.tipsy", m.unwrap_or(63))),
    });
    let toomre = snapshot::beside(&out, "toomre.csv");
    check_target(&out)?;
    check_target(&toomre)?;
    let started = Instant::now();
    crate::engine::budget::check(&base, crate::engine::budget::available_bytes())?;
    let (p, report) = crate::ic::disk_with_report(&base)?;
    write_ic(&out, &p, &base)?;
    crate::io::atomic::write_atomic(&toomre, |w| {
        std::io::Write::write_all(w, report.toomre_csv.as_bytes())
    })?;
    let written = DiskWritten {
        particles: &p,
        out: &out,
        seconds: started.elapsed().as_secs_f64(),
        toomre: &toomre,
        report: &report,
        table_row: model.and_then(galaxy::table_row),
    };
    println!("{written}");
    Ok(())
}

/// What `galmix ic disk` wrote: the counts and files, the scales and Q, and for a preset
/// its Table 3.1 row.
struct DiskWritten<'a> {
    particles: &'a Particles,
    out: &'a Path,
    seconds: f64,
    toomre: &'a Path,
    report: &'a DiskReport,
    table_row: Option<&'static galaxy::TableRow>,
}

impl fmt::Display for DiskWritten<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.particles;
        writeln!(
            f,
            "wrote {} particles ({} gas, {} dark, {} star) to {} in {:.1} s; Q(R) in {}",
            p.len(),
            p.count(Kind::Gas),
            p.count(Kind::Dark),
            p.count(Kind::Star),
            self.out.display(),
            self.seconds,
            self.toomre.display()
        )?;
        write!(f, "{}", self.report.summary())?;
        if let Some(row) = self.table_row {
            write!(
                f,
                "\nTable 3.1, model {}: h = {} kpc ({:+.2}%), Q = {}",
                row.number,
                row.h_kpc,
                100.0 * (self.report.scale_length / row.h_kpc - 1.0),
                row.q
            )?;
        }
        Ok(())
    }
}
