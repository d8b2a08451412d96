//! `galmix run`: a simulation from a parameter file or a checkpoint, with a progress bar on
//! a terminal (plain periodic lines otherwise) and a summary line at the end.

use super::logging::BAR;
use crate::backend::{self, BackendKind};
use crate::engine::run::{self, Observer, RunOptions, Start, Summary};
use crate::engine::Simulation;
use anyhow::bail;
use indicatif::{ProgressBar, ProgressStyle};
use std::fmt;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args)]
pub(super) struct RunArgs {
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
    /// Start in (or restart into, with --out) a directory that already holds files: what
    /// is there is moved aside whole, to DIR.replaced-N.
    #[arg(long)]
    force: bool,
    /// cpu, gpu (any wgpu adapter, lavapipe included) or auto (a hardware GPU if
    /// there is one, else the CPU).
    #[arg(long, value_enum, default_value = "cpu")]
    backend: BackendKind,
}

pub(super) fn execute(args: RunArgs) -> anyhow::Result<()> {
    let (backend, note) = backend::open(args.backend)?;
    if let Some(note) = note {
        log::info!("{note}");
    }
    let start = match (args.restart, &args.params) {
        (Some(ck), None) => Start::Restart(ck, args.overrides),
        (Some(_), Some(_)) => bail!("give either a parameter file or --restart, not both"),
        (None, file) => Start::Fresh(Box::new(super::load_params(
            file.as_deref(),
            &args.overrides,
        )?)),
    };
    let mut progress = Progress {
        start: Instant::now(),
        t_first: 0.0,
        t_end: 1.0,
        bar: None,
        every: 50,
        first_step: 0,
        last_line: Instant::now(),
    };
    let options = RunOptions {
        out_dir: args.out,
        force: args.force,
    };
    let summary = run::run(start, backend, &options, &mut progress)?;
    drop(progress);
    println!("{}", Finished(&summary));
    Ok(())
}

/// The line `galmix run` ends with.
struct Finished<'a>(&'a Summary);

impl fmt::Display for Finished<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = self.0;
        write!(
            f,
            "run finished in {}: {} steps to t = {:.6} in {:.1} s; energy {:.6e} -> {:.6e}, max |dE/E0| = {:.3e}",
            s.out_dir.display(),
            s.steps,
            s.time,
            s.wall_seconds,
            s.initial_energy,
            s.final_energy,
            s.max_energy_error
        )?;
        if s.ended_at_cap {
            write!(
                f,
                "; ended where contours.max_tracers first bound (contours.at_cap = \"end\")"
            )?;
        }
        Ok(())
    }
}

/// A progress bar on a terminal, plain periodic lines otherwise. Both measure this
/// process's span, from the time it started at (0, or a checkpoint's) to `run.t_end`.
struct Progress {
    start: Instant,
    t_first: f64,
    t_end: f64,
    bar: Option<ProgressBar>,
    every: u64,
    first_step: u64,
    /// When the last plain line was written.
    last_line: Instant,
}

/// Longest wall time between two plain progress lines: a hierarchical run's step is a
/// whole block, so `output.log_every` steps can be hours of a large run.
const PLAIN_LINE_EVERY_S: f64 = 600.0;

impl Observer for Progress {
    fn started(&mut self, sim: &Simulation, t_end: f64) {
        self.start = Instant::now();
        self.last_line = self.start;
        self.t_first = sim.time;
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
        let frac = span_done(self.t_first, sim.time, self.t_end);
        let myr_per_hour = (sim.time - self.t_first) * sim.units.time_myr * 3600.0 / secs.max(1e-9);
        let mut msg = format!(
            "step {} t = {:.5} ({:.1} Myr) dt = {:.3e}{} {:.2} steps/s, {:.3e} Myr per hour",
            sim.step,
            sim.time,
            sim.time * sim.units.time_myr,
            dt,
            limiter(sim),
            rate,
            myr_per_hour
        );
        if !sim.bin_occupancy.is_empty() {
            msg += &format!(
                ", bins {}",
                crate::engine::timebins::occupancy_line(&sim.bin_occupancy)
            );
        }
        match &self.bar {
            Some(bar) => {
                bar.set_position((frac * 1000.0) as u64);
                bar.set_message(msg);
            }
            None if sim.step.is_multiple_of(self.every)
                || self.last_line.elapsed().as_secs_f64() >= PLAIN_LINE_EVERY_S =>
            {
                log::info!("{msg}, ETA {:.0} s", eta_seconds(secs, frac));
                self.last_line = Instant::now();
            }
            None => {}
        }
    }
}

/// The fraction done at time t of the span from `t_first` to `t_end`: a restart's
/// progress counts from its checkpoint, not from t = 0.
fn span_done(t_first: f64, t: f64, t_end: f64) -> f64 {
    let span = t_end - t_first;
    if span > 0.0 {
        ((t - t_first) / span).clamp(0.0, 1.0)
    } else {
        1.0
    }
}

/// Seconds left at the rate so far, `elapsed` seconds for the fraction `done`.
fn eta_seconds(elapsed: f64, done: f64) -> f64 {
    if done > 0.0 {
        elapsed * (1.0 - done) / done
    } else {
        0.0
    }
}

/// Which particle limits the step: what a user needs when a run slows down.
fn limiter(sim: &Simulation) -> String {
    match sim
        .dt_limiter
        .and_then(|id| sim.particles.id.iter().position(|&j| j == id))
    {
        Some(i) => format!(
            " (set by {:?} {})",
            sim.particles.kind[i], sim.particles.id[i]
        )
        .to_lowercase(),
        None => String::new(),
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A run restarted at 100 of 316 Myr that has gone 1 Myr in 10 s has 2,150 s left,
    /// not the 21 s that a fraction counted from t = 0 gives.
    #[test]
    fn a_restart_counts_its_progress_from_its_checkpoint() {
        let done = span_done(100.0, 101.0, 316.0);
        assert!((eta_seconds(10.0, done) - 2150.0).abs() < 1e-9);
        assert_eq!(span_done(0.0, 0.5, 1.0), 0.5);
        assert_eq!(span_done(3.0, 3.0, 3.0), 1.0);
        assert_eq!(eta_seconds(5.0, 0.0), 0.0);
    }
}
