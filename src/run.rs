//! The run driver: a run directory, the step loop, and its outputs (energy.csv, the human
//! log, TIPSY snapshots, checkpoints), with restart from a checkpoint.
//!
//! Run directory layout:
//!   params.toml            the resolved parameters (every key, defaults filled in)
//!   log.txt                the human log
//!   energy.csv             step,time,dt,kinetic,thermal,potential,total — one row per step
//!   contour.csv            step,time,contour,length,members,tracers,inserted,removed,
//!                          length_removed — one row per contour per step (with contours)
//!   tracked.csv            TRACKED_HEADER — one row per tracked particle per step
//!                          (with output.track_ids)
//!   snapshots/snap_NNNN.tipsy (+ .iord)   at t = k * output.snapshot_interval and t_end
//!   checkpoints/ckpt_SSSSSSSS.bin         every output.checkpoint_every steps and at the end;
//!                                         the newest two are kept

use crate::backend::Backend;
use crate::config::{IcGenerator, Params};
use crate::io::{checkpoint, tipsy};
use crate::simulation::Simulation;
use crate::{Error, Result};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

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
    /// Overwrite a directory that already holds a run.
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
    /// Largest |E(t) - E(0)| / |E(0)| over the run's rows (this session's rows).
    pub max_energy_error: f64,
}

struct RunDir {
    root: PathBuf,
    log: File,
    energy: File,
    /// contour.csv, when the run has contours.
    contour: Option<File>,
    /// tracked.csv, when output.track_ids names particles.
    tracked: Option<File>,
}

impl RunDir {
    fn say(&mut self, line: &str) {
        log::info!("{line}");
        let _ = writeln!(self.log, "{line}");
        let _ = self.log.flush();
    }
    fn snapshot_path(&self, index: u64) -> PathBuf {
        self.root
            .join("snapshots")
            .join(format!("snap_{index:04}.tipsy"))
    }
}

fn open_append(path: &Path) -> Result<File> {
    OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| Error::io(path, e))
}

pub const ENERGY_HEADER: &str = "step,time,dt,kinetic,thermal,potential,total";
pub const CONTOUR_HEADER: &str =
    "step,time,contour,length,members,tracers,inserted,removed,length_removed";

pub const TRACKED_HEADER: &str = "step,time,id,kind,x,y,z,vx,vy,vz,temperature_k,h,density,n_neighbours,ax_pressure,ay_pressure,az_pressure,ax_viscous,ay_viscous,az_viscous,ax,ay,az";

/// tracked.csv rows of the current step, in the order of output.track_ids.
fn tracked_rows(sim: &Simulation) -> String {
    let index = crate::contour::index_of_ids(&sim.particles);
    let p = &sim.particles;
    let mut out = String::new();
    for id in &sim.params.output.track_ids {
        let Some(&i) = index.get(id) else { continue };
        let pressure = p.acc_hydro[i] - p.acc_visc[i];
        let v = |x: glam::DVec3| format!("{:e},{:e},{:e}", x.x, x.y, x.z);
        out.push_str(&format!(
            "{},{:e},{},{:?},{},{},{:e},{:e},{:e},{},{},{},{}\n",
            sim.step,
            sim.time,
            id,
            p.kind[i],
            v(p.pos[i]),
            v(p.vel[i]),
            sim.temperature_k(i),
            p.h[i],
            p.density[i],
            p.n_neighbours[i],
            v(pressure),
            v(p.acc_visc[i]),
            v(p.acc[i])
        ));
    }
    out
}

/// contour.csv rows of the current step (this step's surgery counts).
fn contour_rows(sim: &Simulation) -> String {
    let index = crate::contour::index_of_ids(&sim.particles);
    let mut out = String::new();
    for (c, k) in sim.contours.iter().enumerate() {
        let s = sim.surgery.get(c).copied().unwrap_or_default();
        out.push_str(&format!(
            "{},{:e},{},{:e},{},{},{},{},{:e}\n",
            sim.step,
            sim.time,
            k.id,
            k.length(&sim.domain, &sim.particles, &index),
            k.members.len(),
            k.tracer_count(&sim.particles, &index),
            s.inserted,
            s.removed,
            s.length_removed
        ));
    }
    out
}

fn energy_row(sim: &Simulation, e: &crate::simulation::Energies, dt: f64) -> String {
    format!(
        "{},{:e},{:e},{:e},{:e},{:e},{:e}",
        sim.step,
        sim.time,
        dt,
        e.kinetic,
        e.thermal,
        e.potential,
        e.total()
    )
}

/// Keep only the rows of energy.csv (or contour.csv) up to and including `step` (for a
/// restart).
fn truncate_rows(path: &Path, step: u64) -> Result<()> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut kept = String::new();
    for (k, line) in text.lines().enumerate() {
        let keep = k == 0
            || line
                .split(',')
                .next()
                .and_then(|s| s.parse::<u64>().ok())
                .is_some_and(|s| s <= step);
        if keep {
            kept.push_str(line);
            kept.push('\n');
        }
    }
    crate::io::atomic::write_atomic(path, |w| w.write_all(kept.as_bytes()))
}

fn checkpoint_state(sim: &Simulation, snapshot_index: u64) -> checkpoint::Checkpoint {
    checkpoint::Checkpoint {
        params: sim.params.clone(),
        time: sim.time,
        step: sim.step,
        dt_next: sim.dt_next,
        snapshot_index,
        particles: sim.particles.clone(),
        contours: sim.contours.clone(),
        next_id: sim.next_id,
    }
}

fn write_checkpoint(dir: &mut RunDir, sim: &Simulation, snapshot_index: u64) -> Result<()> {
    let cdir = dir.root.join("checkpoints");
    let path = cdir.join(format!("ckpt_{:08}.bin", sim.step));
    checkpoint::write(&path, &checkpoint_state(sim, snapshot_index))?;
    // keep the newest two
    let mut all: Vec<PathBuf> = std::fs::read_dir(&cdir)
        .map_err(|e| Error::io(&cdir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("ckpt_") && n.ends_with(".bin"))
        })
        .collect();
    all.sort();
    for old in all.iter().rev().skip(2) {
        let _ = std::fs::remove_file(old);
    }
    Ok(())
}

fn write_snapshot(dir: &mut RunDir, sim: &Simulation, index: u64) -> Result<()> {
    let path = dir.snapshot_path(index);
    let info = tipsy::SnapshotInfo {
        time: sim.time,
        units: sim.units,
        gamma: sim.params.sph.gamma,
        softening: sim.params.gravity.softening,
    };
    tipsy::write(&path, &sim.particles, &info)?;
    if !sim.contours.is_empty() {
        // membership and order: one line per contour, its id then its member IDs
        let text: String = sim
            .contours
            .iter()
            .map(|c| {
                let ids: Vec<String> = c.members.iter().map(|m| m.to_string()).collect();
                format!("{} {}\n", c.id, ids.join(" "))
            })
            .collect();
        crate::io::atomic::write_atomic(&tipsy::aux_path(&path, "contours"), |w| {
            w.write_all(text.as_bytes())
        })?;
    }
    dir.say(&format!(
        "snapshot {} at t = {:.6} ({:.2} Myr) -> {}",
        index,
        sim.time,
        sim.time * sim.units.time_myr,
        path.display()
    ));
    if let Some(ap3m) = &sim.ap3m {
        let s = &ap3m.stats;
        dir.say(&format!(
            "  AP3M: meshes per depth {:?}, particles per depth {:?}, {} pairs, {} FFT nodes",
            s.meshes_per_depth, s.particles_per_depth, s.pp_pairs, s.fft_nodes
        ));
    }
    Ok(())
}

/// Time of snapshot `index` (internal units).
fn snapshot_time(params: &Params, index: u64, t_end: f64) -> f64 {
    let units = params.units.resolve();
    let interval = units.param_time_to_internal(params.output.snapshot_interval);
    if interval > 0.0 {
        (index as f64 * interval).min(t_end)
    } else if index == 0 {
        0.0
    } else {
        t_end
    }
}

/// Run a simulation to `run.t_end`, writing its directory. On a non-finite state the run
/// stops with an error naming step and particle; the last checkpoint is left as it was.
pub fn run(
    start: Start,
    backend: Box<dyn Backend>,
    opts: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    let wall = Instant::now();
    let (mut sim, mut dir, mut snapshot_index) = match start {
        Start::Fresh(params) => {
            let root = opts
                .out_dir
                .clone()
                .unwrap_or_else(|| PathBuf::from("runs").join(&params.run.name));
            if root.join("energy.csv").exists() && !opts.force {
                return Err(Error::Invalid(format!(
                    "{} already holds a run; choose another --out, restart it with --restart, or pass --force to overwrite",
                    root.display()
                )));
            }
            for sub in ["", "snapshots", "checkpoints"] {
                let d = root.join(sub);
                std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
            }
            let ptext = params.to_toml_string();
            crate::io::atomic::write_atomic(&root.join("params.toml"), |w| {
                w.write_all(ptext.as_bytes())
            })?;
            let log = File::create(root.join("log.txt"))
                .map_err(|e| Error::io(root.join("log.txt"), e))?;
            let mut energy = File::create(root.join("energy.csv"))
                .map_err(|e| Error::io(root.join("energy.csv"), e))?;
            writeln!(energy, "{ENERGY_HEADER}")
                .map_err(|e| Error::io(root.join("energy.csv"), e))?;
            let mut dir = RunDir {
                root,
                log,
                energy,
                contour: None,
                tracked: None,
            };
            dir.say(&format!(
                "galmix {} run `{}`",
                env!("CARGO_PKG_VERSION"),
                params.run.name
            ));
            dir.say(&format!("backend: {}", backend.name()));
            let particles = if params.initial_conditions.generator == IcGenerator::Disk {
                let (particles, report) = crate::ic::disk_with_report(&params)?;
                let qpath = dir.root.join("toomre.csv");
                crate::io::atomic::write_atomic(&qpath, |w| {
                    w.write_all(report.toomre_csv.as_bytes())
                })?;
                for line in report.summary().lines() {
                    dir.say(line);
                }
                particles
            } else {
                crate::ic::build(&params)?
            };
            dir.say(&format!(
                "initial conditions: {:?}, {} particles ({} gas, {} dark, {} star, {} tracer)",
                params.initial_conditions.generator,
                particles.len(),
                particles.count(crate::Kind::Gas),
                particles.count(crate::Kind::Dark),
                particles.count(crate::Kind::Star),
                particles.count(crate::Kind::Tracer),
            ));
            let sim = Simulation::new(*params, particles, backend)?;
            if !sim.contours.is_empty() {
                let cpath = dir.root.join("contour.csv");
                let mut f = File::create(&cpath).map_err(|e| Error::io(&cpath, e))?;
                write!(f, "{CONTOUR_HEADER}\n{}", contour_rows(&sim))
                    .map_err(|e| Error::io(&cpath, e))?;
                dir.contour = Some(f);
                for c in &sim.contours {
                    dir.say(&format!(
                        "contour {}: {} members; insertion beyond {:.4e}, removal within {:.4e}",
                        c.id,
                        c.members.len(),
                        c.insert_spacing,
                        c.remove_spacing
                    ));
                }
            }
            if !sim.params.output.track_ids.is_empty() {
                let tpath = dir.root.join("tracked.csv");
                let mut f = File::create(&tpath).map_err(|e| Error::io(&tpath, e))?;
                write!(f, "{TRACKED_HEADER}\n{}", tracked_rows(&sim))
                    .map_err(|e| Error::io(&tpath, e))?;
                dir.tracked = Some(f);
            }
            let row = energy_row(&sim, &sim.energies(), 0.0);
            writeln!(dir.energy, "{row}").map_err(|e| Error::io(dir.root.join("energy.csv"), e))?;
            write_snapshot(&mut dir, &sim, 0)?;
            write_checkpoint(&mut dir, &sim, 1)?;
            (sim, dir, 1u64)
        }
        Start::Restart(path, overrides) => {
            let ck = checkpoint::read(&path)?;
            let params = if overrides.is_empty() {
                ck.params
            } else {
                let text = ck.params.to_toml_string();
                Params::from_toml_str(
                    &text,
                    &format!("{} (parameters)", path.display()),
                    &overrides,
                )?
            };
            let root = opts.out_dir.clone().unwrap_or_else(|| {
                path.parent()
                    .and_then(|p| p.parent())
                    .map(Path::to_path_buf)
                    .unwrap_or_else(|| PathBuf::from("."))
            });
            for sub in ["snapshots", "checkpoints"] {
                let d = root.join(sub);
                std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
            }
            let epath = root.join("energy.csv");
            if epath.exists() {
                truncate_rows(&epath, ck.step)?;
            } else {
                std::fs::write(&epath, format!("{ENERGY_HEADER}\n"))
                    .map_err(|e| Error::io(&epath, e))?;
            }
            let log = open_append(&root.join("log.txt"))?;
            let energy = open_append(&epath)?;
            let contour = if ck.contours.is_empty() {
                None
            } else {
                let cpath = root.join("contour.csv");
                if cpath.exists() {
                    truncate_rows(&cpath, ck.step)?;
                } else {
                    std::fs::write(&cpath, format!("{CONTOUR_HEADER}\n"))
                        .map_err(|e| Error::io(&cpath, e))?;
                }
                Some(open_append(&cpath)?)
            };
            let tracked = if params.output.track_ids.is_empty() {
                None
            } else {
                let tpath = root.join("tracked.csv");
                if tpath.exists() {
                    truncate_rows(&tpath, ck.step)?;
                } else {
                    std::fs::write(&tpath, format!("{TRACKED_HEADER}\n"))
                        .map_err(|e| Error::io(&tpath, e))?;
                }
                Some(open_append(&tpath)?)
            };
            let mut dir = RunDir {
                root,
                log,
                energy,
                contour,
                tracked,
            };
            dir.say(&format!(
                "restart from {} at step {}, t = {}",
                path.display(),
                ck.step,
                ck.time
            ));
            if !overrides.is_empty() {
                dir.say(&format!("overrides on restart: {}", overrides.join(" ")));
                let ptext = params.to_toml_string();
                crate::io::atomic::write_atomic(&dir.root.join("params.toml"), |w| {
                    w.write_all(ptext.as_bytes())
                })?;
            }
            dir.say(&format!("backend: {}", backend.name()));
            let mut sim =
                Simulation::assemble(params, ck.particles, backend, ck.time, ck.step, ck.dt_next)?;
            sim.surgery = vec![Default::default(); ck.contours.len()];
            sim.contours = ck.contours;
            sim.next_id = ck.next_id;
            (sim, dir, ck.snapshot_index)
        }
    };

    let t_end = sim.units.param_time_to_internal(sim.params.run.t_end);
    let max_steps = sim.params.run.max_steps;
    let every = sim.params.output.checkpoint_every;
    let e0 = {
        // E(0) from the first row of energy.csv (a restart compares with the true start)
        let text = std::fs::read_to_string(dir.root.join("energy.csv")).unwrap_or_default();
        text.lines()
            .nth(1)
            .and_then(|l| l.rsplit(',').next())
            .and_then(|s| s.parse::<f64>().ok())
            .unwrap_or_else(|| sim.energies().total())
    };
    let mut max_err: f64 = 0.0;
    let mut steps = 0u64;
    let mut cap_was_binding = false;
    observer.started(&sim, t_end);
    // times within this fraction of a step count as reached
    let reached = |t: f64, target: f64| t >= target - 1e-9 * target.abs().max(1e-300);
    while !reached(sim.time, t_end) && (max_steps == 0 || sim.step < max_steps) {
        let mut next_event = t_end;
        let t_snap = snapshot_time(&sim.params, snapshot_index, t_end);
        if t_snap > sim.time {
            next_event = next_event.min(t_snap);
        }
        let dt = sim.dt_next.min(next_event - sim.time);
        if let Err(e) = sim.advance(dt) {
            dir.say(&format!("stopped: {e}; the last good checkpoint is kept"));
            return Err(e);
        }
        steps += 1;
        let energies = sim.energies();
        let row = energy_row(&sim, &energies, dt);
        writeln!(dir.energy, "{row}").map_err(|e| Error::io(dir.root.join("energy.csv"), e))?;
        if let Some(f) = dir.contour.as_mut() {
            f.write_all(contour_rows(&sim).as_bytes())
                .map_err(|e| Error::io(dir.root.join("contour.csv"), e))?;
        }
        if let Some(f) = dir.tracked.as_mut() {
            f.write_all(tracked_rows(&sim).as_bytes())
                .map_err(|e| Error::io(dir.root.join("tracked.csv"), e))?;
        }
        if sim.cap_binding && !cap_was_binding {
            dir.say(&format!(
                "step {}: contours.max_tracers = {} reached; insertion stops while it binds",
                sim.step, sim.params.contours.max_tracers
            ));
        }
        cap_was_binding = sim.cap_binding;
        let err = (energies.total() - e0).abs() / e0.abs().max(1e-300);
        max_err = max_err.max(err);
        observer.stepped(&sim, dt);
        let done = reached(sim.time, t_end) || (max_steps > 0 && sim.step >= max_steps);
        if done || reached(sim.time, snapshot_time(&sim.params, snapshot_index, t_end)) {
            write_snapshot(&mut dir, &sim, snapshot_index)?;
            snapshot_index += 1;
        }
        if done || (every > 0 && sim.step.is_multiple_of(every)) {
            dir.energy
                .flush()
                .map_err(|e| Error::io(dir.root.join("energy.csv"), e))?;
            if let Some(f) = dir.contour.as_mut() {
                f.flush()
                    .map_err(|e| Error::io(dir.root.join("contour.csv"), e))?;
            }
            write_checkpoint(&mut dir, &sim, snapshot_index)?;
        }
    }
    dir.energy
        .flush()
        .map_err(|e| Error::io(dir.root.join("energy.csv"), e))?;
    let e1 = sim.energies().total();
    let secs = wall.elapsed().as_secs_f64();
    dir.say(&format!(
        "finished: step {}, t = {:.6} ({:.2} Myr), {} steps in {:.1} s ({:.1} steps/s, {:.3e} particle-steps/s); max |dE/E0| = {:.3e}",
        sim.step,
        sim.time,
        sim.time * sim.units.time_myr,
        steps,
        secs,
        steps as f64 / secs.max(1e-9),
        steps as f64 * sim.particles.len() as f64 / secs.max(1e-9),
        max_err
    ));
    Ok(Summary {
        out_dir: dir.root.clone(),
        steps,
        time: sim.time,
        wall_seconds: secs,
        initial_energy: e0,
        final_energy: e1,
        max_energy_error: max_err,
    })
}
