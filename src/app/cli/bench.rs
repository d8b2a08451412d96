//! `galmix bench gravity | step | disk | ensemble`: the benchmarks of src/app/bench/, printed as tables and
//! optionally written as JSON.

use crate::app::bench;
use crate::backend::BackendKind;
use anyhow::bail;
use clap::Subcommand;
use std::path::PathBuf;

#[derive(Subcommand)]
pub(super) enum BenchCommand {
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
    /// An ensemble's members on one GPU: one at a time against batched, in member-steps
    /// per second.
    Ensemble {
        /// Members: the control and members - 1 variants (one gas particle moved each).
        #[arg(long, default_value_t = 3)]
        members: usize,
        /// The Evrard sphere's lattice (initial_conditions.evrard.n_side).
        #[arg(long, default_value_t = 10)]
        n_side: u32,
        /// Steps per member.
        #[arg(long, default_value_t = 10)]
        steps: usize,
        /// Override a parameter of every member (repeatable).
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        overrides: Vec<String>,
        /// Also write the report as JSON to this file.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// A disk preset run to T Myr once per timestep scheme, side by side.
    Disk {
        /// The disk model (params/modelN.toml, thesis Table 3.1).
        #[arg(long, default_value_t = 63)]
        model: u32,
        /// Factor on the preset's n_dark, n_star and n_gas.
        #[arg(long, default_value_t = 0.1)]
        resolution: f64,
        /// End time [Myr].
        #[arg(long, default_value_t = 5.0)]
        until: f64,
        /// Timestep schemes, comma-separated: global, hierarchical.
        #[arg(
            long,
            value_enum,
            value_delimiter = ',',
            default_value = "global,hierarchical"
        )]
        scheme: Vec<bench::DiskScheme>,
        /// cpu, gpu or auto.
        #[arg(long, value_enum, default_value = "cpu")]
        backend: BackendKind,
        /// Override a parameter, e.g. --set thermal.cooling=false (repeatable; the counts,
        /// run.t_end and timestep.scheme are the bench's).
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        overrides: Vec<String>,
        /// Keep each run's directory as DIR/<scheme> (default: temporary, removed).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Also write the report as JSON to this file.
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

pub(super) fn execute(which: BenchCommand) -> anyhow::Result<()> {
    match which {
        BenchCommand::Gravity {
            sizes,
            repeat,
            seed,
            backend,
            json,
        } => {
            at_least_one("--repeat", repeat)?;
            let report = bench::gravity(&bench::GravityOptions {
                sizes,
                repeat,
                seed,
                backend,
            })?;
            show(&report, json)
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
            at_least_one("--steps", steps)?;
            let report = bench::step(&bench::StepOptions {
                sizes,
                distributions,
                backends: backend,
                steps,
                solver,
                overrides,
            })?;
            show(&report, json)
        }
        BenchCommand::Ensemble {
            members,
            n_side,
            steps,
            overrides,
            json,
        } => {
            at_least_one("--members", members)?;
            let report = bench::ensemble(&bench::EnsembleOptions {
                members,
                n_side,
                steps,
                overrides,
            })?;
            show(&report, json)
        }
        BenchCommand::Disk {
            model,
            resolution,
            until,
            scheme,
            backend,
            overrides,
            out,
            json,
        } => {
            let report = bench::disk(&bench::DiskOptions {
                model,
                resolution,
                until_myr: until,
                schemes: scheme,
                backend,
                overrides,
                out,
            })?;
            show(&report, json)
        }
    }
}

/// A count option that must be 1 or more.
fn at_least_one(option: &str, n: usize) -> anyhow::Result<()> {
    if n == 0 {
        bail!("{option} 0: give 1 or more");
    }
    Ok(())
}

/// Print a report, and write it as JSON where asked.
fn show<T: std::fmt::Display + serde::Serialize>(
    report: &T,
    json: Option<PathBuf>,
) -> anyhow::Result<()> {
    print!("{report}");
    if let Some(path) = json {
        bench::write_json(&path, report)?;
    }
    Ok(())
}
