//! The run driver: a run from initial conditions or a checkpoint to `run.t_end`, the step
//! loop and its output schedule (energy rows every step, snapshots at multiples of
//! `output.snapshot_interval`, checkpoints every `output.checkpoint_every` steps and at
//! the end). What is written where is `run_dir`.

use super::manifest::{self, Manifest};
use super::run_dir::{ResumePoint, RunDir};
use super::state::Simulation;
use super::timebins::{conditions_line, occupancy_line};
use crate::analysis::energy_curves::EnergyCurves;
use crate::backend::Backend;
use crate::config::{AtCap, IcGenerator, Params};
use crate::io::checkpoint;
use crate::{Error, Result};
use std::path::{Path, PathBuf};
use std::time::Instant;

pub use super::run_dir::{CONTOUR_HEADER, ENERGY_HEADER, TRACKED_HEADER};

/// Progress callbacks; the CLI turns them into a progress bar or plain lines.
pub trait Observer {
    fn started(&mut self, _sim: &Simulation, _t_end: f64) {}
    fn stepped(&mut self, _sim: &Simulation, _dt: f64) {}
}

/// An observer that shows nothing.
pub struct Silent;
impl Observer for Silent {}

pub enum Start {
    Fresh(Box<Params>),
    /// A checkpoint, with `--set` overrides to apply to its parameters.
    Restart(PathBuf, Vec<String>),
}

pub struct RunOptions {
    pub out_dir: Option<PathBuf>,
    /// Write into a directory that holds a run, or files without a manifest (a restart's
    /// `--out` that does not own its checkpoint): what is there is moved aside first.
    pub force: bool,
}

#[derive(Debug)]
pub struct Summary {
    pub out_dir: PathBuf,
    pub steps: u64,
    pub time: f64,
    pub wall_seconds: f64,
    pub initial_energy: f64,
    pub final_energy: f64,
    /// Largest |E(t) - E(0)| / |E(0)| over the run's rows (a restarted run's included).
    pub max_energy_error: f64,
    /// Particle updates and gravity evaluations of one particle in this process.
    pub updates: u64,
    pub gravity_updates: u64,
    /// Ended where the tracer cap first bound (`contours.at_cap = "end"`).
    pub ended_at_cap: bool,
}

/// Run a simulation to `run.t_end`, writing its directory. On a non-finite state the run
/// stops with the error, its last good checkpoint kept.
pub fn run(
    start: Start,
    backend: Box<dyn Backend>,
    opts: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    let wall = Instant::now();
    let (sim, dir, snapshot_index) = match start {
        Start::Fresh(params) => start_fresh(*params, backend, opts)?,
        Start::Restart(path, overrides) => start_restart(&path, &overrides, backend, opts)?,
    };
    step_loop(sim, dir, snapshot_index, observer, wall)
}

/// A new run directory and the simulation at t = 0, with its first rows, snapshot 0 and
/// a checkpoint written.
fn start_fresh(
    params: Params,
    backend: Box<dyn Backend>,
    opts: &RunOptions,
) -> Result<(Simulation, RunDir, u64)> {
    let root = opts
        .out_dir
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(&params.run.name));
    super::budget::check(&params, super::budget::available_bytes())?;
    // the initial conditions first, so that bad ones leave no run directory behind
    let crate::ic::Built {
        particles,
        disk: disk_report,
        moved,
    } = crate::ic::build_reported(&params)?;
    super::state::check_initial_conditions(&params, &particles)?;
    let (mut dir, replaced) = RunDir::create(root, &params, opts.force)?;
    dir.say(&format!(
        "galmix {} run `{}`",
        env!("CARGO_PKG_VERSION"),
        params.run.name
    ));
    if let Some(aside) = replaced {
        dir.say(&format!(
            "--force: the run that was here moved to {}",
            aside.display()
        ));
    }
    dir.say(&format!("backend: {}", backend.name()));
    say_optional_physics(&mut dir, &params);
    if let Some(report) = disk_report {
        dir.write_file("toomre.csv", &report.toomre_csv)?;
        for line in report.summary().lines() {
            dir.say(line);
        }
    }
    dir.say(&format!(
        "initial conditions: {:?}, {} particles ({} gas, {} dark, {} star, {} tracer)",
        params.initial_conditions.generator,
        particles.len(),
        particles.count(crate::Kind::Gas),
        particles.count(crate::Kind::Dark),
        particles.count(crate::Kind::Star),
        particles.count(crate::Kind::Tracer),
    ));
    if let Some(m) = &moved {
        dir.say(&m.describe(&params.units.resolve()));
    }
    let sim = Simulation::new(params, particles, backend)?;
    if let Some(line) = floored_toomre_line(&sim) {
        dir.say(&line);
    }
    dir.open_step_logs(&sim)?;
    for c in &sim.contours {
        dir.say(&format!(
            "contour {}: {} members; insertion beyond {:.4e}, removal within {:.4e}",
            c.id,
            c.members.len(),
            c.insert_spacing,
            c.remove_spacing
        ));
    }
    dir.log_initial_energies(&sim)?;
    dir.write_snapshot(&sim, 0)?;
    dir.write_checkpoint(&sim, 1)?;
    Ok((sim, dir, 1))
}

/// The simulation of a checkpoint (its parameters with `overrides`), in the run
/// directory that owns the checkpoint or `--out`.
fn start_restart(
    path: &Path,
    overrides: &[String],
    backend: Box<dyn Backend>,
    opts: &RunOptions,
) -> Result<(Simulation, RunDir, u64)> {
    let ck = checkpoint::read(path)?;
    let (root, manifest, replaced) = restart_dir(path, &ck, opts)?;
    let params = if overrides.is_empty() {
        ck.params
    } else {
        ck.params
            .with_overrides(&format!("{} (parameters)", path.display()), overrides)?
    };
    let at = ResumePoint {
        checkpoint: path,
        step: ck.step,
        snapshot_index: ck.snapshot_index,
        has_contours: !ck.contours.is_empty(),
    };
    let (mut dir, notes) = RunDir::resume(root, manifest, &params, &at)?;
    dir.say(&format!(
        "restart from {} at step {}, t = {}",
        path.display(),
        ck.step,
        ck.time
    ));
    if let Some(aside) = replaced {
        dir.say(&format!(
            "--force: what was in the run directory moved to {}",
            aside.display()
        ));
    }
    for note in &notes {
        dir.say(note);
    }
    if !overrides.is_empty() {
        dir.say(&format!("overrides on restart: {}", overrides.join(" ")));
        dir.write_file("params.toml", &params.to_toml_string())?;
    }
    dir.say(&format!("backend: {}", backend.name()));
    say_optional_physics(&mut dir, &params);
    let mut sim =
        Simulation::assemble(params, ck.particles, backend, ck.time, ck.step, ck.dt_next)?;
    sim.surgery = vec![Default::default(); ck.contours.len()];
    sim.contours = ck.contours;
    sim.next_id = ck.next_id;
    if !overrides.is_empty() {
        // the overrides take effect from the first resumed step
        let stored = sim.dt_next;
        (sim.dt_next, sim.dt_limiter) = sim.timestep();
        dir.say(&format!(
            "the next step from the overridden parameters: dt = {:e} (the checkpoint's: {stored:e})",
            sim.dt_next
        ));
    }
    Ok((sim, dir, ck.snapshot_index))
}

/// The run directory a restart from the checkpoint `path` writes into, with its manifest
/// and where `--force` moved what was there: the directory whose manifest owns the
/// checkpoint (the folder above its `checkpoints/`), or `--out`, which must be that
/// directory, or empty, or replaced with `--force`.
fn restart_dir(
    path: &Path,
    ck: &checkpoint::Checkpoint,
    opts: &RunOptions,
) -> Result<(PathBuf, Manifest, Option<PathBuf>)> {
    let owner = manifest::owner_of(path, ck.step, &ck.params);
    let Some(out) = &opts.out_dir else {
        return owner.map(|(root, m)| (root, m, None)).ok_or_else(|| {
            Error::Invalid(format!(
                "{} is not listed in the manifest of a run directory above it (the run's own checkpoints are, in its checkpoints/ folder); pass --out DIR to say which run directory the restart writes into",
                path.display()
            ))
        });
    };
    if let Ok(Some(m)) = Manifest::read(out) {
        if m.owns(out, path, ck.step, &ck.params) {
            return Ok((out.clone(), m, None));
        }
    }
    let replaced = manifest::claim(out, opts.force)?;
    let run_id = owner.map(|(_, m)| m.run_id);
    Ok((
        out.clone(),
        Manifest::new(run_id, &ck.params, ck.step),
        replaced,
    ))
}

/// E(0) from the first row of energy.csv (a restart compares with the true start), and
/// the largest |E - E(0)| / |E(0)| of its rows so far.
fn energy_history(dir: &RunDir, sim: &Simulation) -> (f64, f64) {
    match EnergyCurves::read(&dir.root.join("energy.csv")) {
        Ok(c) => (c.energy[0][3], c.max_relative_error()),
        Err(_) => (sim.energies().total(), 0.0),
    }
}

/// Times within this fraction of a step count as reached.
fn reached(t: f64, target: f64) -> bool {
    t >= target - 1e-9 * target.abs().max(1e-300)
}

/// Steps to `run.t_end` (or `run.max_steps`), each clipped to the next snapshot time,
/// with the outputs each asks for.
fn step_loop(
    mut sim: Simulation,
    mut dir: RunDir,
    mut snapshot_index: u64,
    observer: &mut dyn Observer,
    wall: Instant,
) -> Result<Summary> {
    let t_end = sim.units.param_time_to_internal(sim.params.run.t_end);
    let max_steps = sim.params.run.max_steps;
    let every = sim.params.output.checkpoint_every;
    let (e0, mut max_err) = energy_history(&dir, &sim);
    let mut steps = 0u64;
    let mut cap_was_binding = false;
    let mut ended_at_cap = false;
    observer.started(&sim, t_end);
    while !ended_at_cap && !reached(sim.time, t_end) && (max_steps == 0 || sim.step < max_steps) {
        let t_snap = next_snapshot_time(&sim.params, sim.time, t_end);
        let dt = sim.dt_next.min(t_snap - sim.time);
        if let Err(e) = sim.advance(dt) {
            dir.say(&format!("stopped: {e}; the last good checkpoint is kept"));
            return Err(e);
        }
        steps += 1;
        let energies = sim.energies();
        dir.log_step(&sim, &energies, dt)?;
        if sim.cap_binding && !cap_was_binding {
            ended_at_cap = sim.params.contours.at_cap == AtCap::End;
            dir.say(&cap_line(&sim, ended_at_cap));
        }
        cap_was_binding = sim.cap_binding;
        let err = (energies.total() - e0).abs() / e0.abs().max(1e-300);
        max_err = max_err.max(err);
        observer.stepped(&sim, dt);
        let done =
            ended_at_cap || reached(sim.time, t_end) || (max_steps > 0 && sim.step >= max_steps);
        if done || reached(sim.time, t_snap) {
            dir.write_snapshot(&sim, snapshot_index)?;
            for line in snapshot_lines(&sim) {
                dir.say(&format!("snapshot {snapshot_index}: {line}"));
            }
            snapshot_index += 1;
        }
        if done || (every > 0 && sim.step.is_multiple_of(every)) {
            dir.flush_logs()?;
            dir.write_checkpoint(&sim, snapshot_index)?;
        }
    }
    dir.flush_logs()?;
    finish(
        &sim,
        &mut dir,
        steps,
        (e0, max_err),
        wall.elapsed().as_secs_f64(),
        ended_at_cap,
    )
}

/// The log's line at the step where the tracer cap first binds.
fn cap_line(sim: &Simulation, ends: bool) -> String {
    let what = if ends {
        "the run ends here (contours.at_cap = \"end\")"
    } else {
        "insertion stops while it binds"
    };
    format!(
        "step {}: contours.max_tracers = {} reached; {what}",
        sim.step, sim.params.contours.max_tracers
    )
}

/// The log's lines at a snapshot: the gas that fails the Jeans condition and, with
/// hierarchical steps, the bins' occupancy and what set them.
fn snapshot_lines(sim: &Simulation) -> Vec<String> {
    let mut lines: Vec<String> = jeans_line(sim).into_iter().collect();
    lines.extend(star_formation_line(sim));
    if !sim.bin_occupancy.is_empty() {
        lines.push(format!(
            "particles per time bin (bin:count, step dt_max/2^bin) {}",
            occupancy_line(&sim.bin_occupancy)
        ));
        lines.push(format!(
            "what set each bin at the block's start (sound, viscous: the Courant condition by the larger part of the signal speed) {}",
            conditions_line(&sim.bin_conditions)
        ));
    }
    lines
}

/// The run's summary, its last log lines and the manifest's mark of a finished run.
fn finish(
    sim: &Simulation,
    dir: &mut RunDir,
    steps: u64,
    (e0, max_err): (f64, f64),
    secs: f64,
    ended_at_cap: bool,
) -> Result<Summary> {
    let summary = Summary {
        out_dir: dir.root.clone(),
        steps,
        time: sim.time,
        wall_seconds: secs,
        initial_energy: e0,
        final_energy: sim.energies().total(),
        max_energy_error: max_err,
        updates: sim.updates,
        gravity_updates: sim.gravity_updates,
        ended_at_cap,
    };
    dir.say(&format!(
        "finished: step {}, t = {:.6} ({:.2} Myr), {} steps in {:.1} s ({:.1} steps/s, {} particle updates, {:.3e} per s, {} of gravity); max |dE/E0| = {:.3e}",
        sim.step,
        sim.time,
        sim.time * sim.units.time_myr,
        steps,
        secs,
        steps as f64 / secs.max(1e-9),
        sim.updates,
        sim.updates as f64 / secs.max(1e-9),
        sim.gravity_updates,
        max_err
    ));
    if let Some(warning) = energy_warning(max_err) {
        dir.say(&warning);
    }
    dir.mark_finished(manifest::Finished {
        step: sim.step,
        time: sim.time,
        wall_seconds: secs,
        max_energy_error: max_err,
        ended_at_cap,
    })?;
    Ok(summary)
}

/// A run whose max |dE/E0| exceeds this is not to be trusted: the warning its summary ends with.
pub const ENERGY_WARNING: f64 = 0.1;

/// The warning for a max |dE/E0| above [`ENERGY_WARNING`], naming the usual causes.
pub fn energy_warning(max_energy_error: f64) -> Option<String> {
    (max_energy_error > ENERGY_WARNING).then(|| {
        format!(
            "warning: max |dE/E0| = {max_energy_error:.3e} exceeds {ENERGY_WARNING}: energy is \
             not conserved; the usual causes are a timestep too long for the closest pairs \
             (lower timestep.dtnorm or timestep.dt_max) or a gravity.softening far below the \
             interparticle spacing"
        )
    })
}

/// Time of the next snapshot after `t` (internal units): the first multiple of
/// `output.snapshot_interval` past t (a multiple reached to [`reached`]'s tolerance has
/// had its snapshot), or t_end if that comes first or there is no interval. Taken from
/// the time, not from the number of snapshots written, so a run extended from the end of
/// a run whose t_end lay off the grid keeps the grid (its final snapshot took a number).
fn next_snapshot_time(params: &Params, t: f64, t_end: f64) -> f64 {
    let units = params.units.resolve();
    let interval = units.param_time_to_internal(params.output.snapshot_interval);
    if interval <= 0.0 {
        return t_end;
    }
    let mut k = (t / interval).floor() + 1.0;
    if reached(t, k * interval) {
        k += 1.0;
    }
    (k * interval).min(t_end)
}

/// A disk's Toomre Q at 2.5 h once the Jeans floor has warmed its gas at t = 0 (the line
/// above it is the initial conditions').
fn floored_toomre_line(sim: &Simulation) -> Option<String> {
    let p = &sim.params;
    if sim.limits.jeans.is_none() || p.initial_conditions.generator != IcGenerator::Disk {
        return None;
    }
    let d = &p.initial_conditions.disk;
    let q = crate::ic::disk::measured_q(&sim.particles, d, &sim.units, p.sph.gamma);
    Some(format!(
        "Toomre Q at 2.5 h with the Jeans floor: gas {:.3}, stars {:.3}, combined {:.3}",
        q.gas, q.stars, q.combined
    ))
}

/// The log's note of each physics the thesis does not have that the run has on.
fn say_optional_physics(dir: &mut RunDir, params: &Params) {
    if params.star_formation.enabled {
        let sf = &params.star_formation;
        dir.say(&format!(
            "star formation: gas with M_J < {} × 2 N_ngb m, T < {} K and n_H > {} cm^-3 becomes stars at {} per dynamical time (src/star_formation.rs; not the thesis's physics)",
            sf.jeans_ratio, sf.temperature_max_k, sf.density_min_cm3, sf.efficiency
        ));
    }
    if params.thermal.jeans_floor > 0.0 {
        dir.say(&format!(
            "Jeans floor: the gas's u held at or above u_J ∝ m^(2/3) ρ^(1/3), so that M_J >= {} × 2 N_ngb m (P ∝ ρ^(4/3); src/sph/jeans.rs); the energy it adds shows in energy.csv's total",
            params.thermal.jeans_floor
        ));
    }
}

/// What star formation made since the run began or resumed, where it is on.
fn star_formation_line(sim: &Simulation) -> Option<String> {
    sim.params.star_formation.enabled.then(|| {
        let f = &sim.stars_formed;
        format!(
            "star formation since the run began or resumed: {} gas particles ({:.4e} M_sun) became stars, taking {:e} of thermal energy out of energy.csv's total; {} gas particles left",
            f.count,
            f.mass * sim.units.mass_msun,
            f.thermal,
            sim.particles.count(crate::Kind::Gas)
        )
    })
}

/// The gas that fails the Jeans condition (src/sph/jeans.rs), where self-gravity acts on
/// gas and some fails it.
fn jeans_line(sim: &Simulation) -> Option<String> {
    let c = crate::sph::jeans::of_run(&sim.particles, &sim.params)?;
    (c.unresolved > 0).then(|| {
        format!(
            "{} of {} gas particles ({:.2}% of the gas mass) below the Jeans mass of their kernel, 2 N_ngb m (Bate & Burkert 1997; min M_J/(2 N_ngb m) = {:.3}): their collapse is not resolved",
            c.unresolved,
            c.gas,
            100.0 * c.unresolved_mass_fraction,
            c.min_ratio
        )
    })
}
