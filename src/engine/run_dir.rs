//! A run's directory and everything written into it as the run goes: the human log, the
//! per-step CSV logs, snapshots and checkpoints.
//!
//! Layout:
//!   params.toml            the resolved parameters (every key, defaults filled in)
//!   log.txt                the human log
//!   energy.csv             ENERGY_HEADER — one row per step
//!   contour.csv            CONTOUR_HEADER — one row per contour per step (with contours)
//!   tracked.csv            TRACKED_HEADER — one row per tracked particle per step
//!                          (with output.track_ids)
//!   toomre.csv             Toomre Q(R) of a disk's initial conditions
//!   snapshots/snap_NNNN.tipsy (+ .iord)   at t = k * output.snapshot_interval and t_end
//!   checkpoints/ckpt_SSSSSSSS.bin         every output.checkpoint_every steps and at the end;
//!                                         the newest two are kept

use super::state::{Energies, Simulation};
use crate::config::Params;
use crate::io::atomic::write_atomic;
use crate::io::checkpoint;
use crate::io::snapshot::{self, Format, SnapshotInfo};
use crate::{Error, Result};
use glam::DVec3;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

pub const ENERGY_HEADER: &str = "step,time,dt,kinetic,thermal,potential,total";
pub const CONTOUR_HEADER: &str =
    "step,time,contour,length,members,tracers,inserted,removed,length_removed";
pub const TRACKED_HEADER: &str = "step,time,id,kind,x,y,z,vx,vy,vz,temperature_k,h,density,n_neighbours,ax_pressure,ay_pressure,az_pressure,ax_viscous,ay_viscous,az_viscous,ax,ay,az";

/// A per-step CSV log: its path and the open file rows are appended to.
struct CsvLog {
    path: PathBuf,
    file: File,
}

impl CsvLog {
    /// A new log holding its header and `rows`.
    fn create(path: PathBuf, header: &str, rows: &str) -> Result<CsvLog> {
        let mut file = File::create(&path).map_err(|e| Error::io(&path, e))?;
        write!(file, "{header}\n{rows}").map_err(|e| Error::io(&path, e))?;
        Ok(CsvLog { path, file })
    }

    /// The log of a restart at `step`: its rows after `step` dropped (an abandoned
    /// trajectory's), or a new log with only its header.
    fn resume(path: PathBuf, header: &str, step: u64) -> Result<CsvLog> {
        if path.exists() {
            truncate_rows(&path, step)?;
        } else {
            std::fs::write(&path, format!("{header}\n")).map_err(|e| Error::io(&path, e))?;
        }
        Ok(CsvLog {
            file: open_append(&path)?,
            path,
        })
    }

    fn append(&mut self, rows: &str) -> Result<()> {
        self.file
            .write_all(rows.as_bytes())
            .map_err(|e| Error::io(&self.path, e))
    }

    fn flush(&mut self) -> Result<()> {
        self.file.flush().map_err(|e| Error::io(&self.path, e))
    }
}

pub struct RunDir {
    pub root: PathBuf,
    log: File,
    energy: CsvLog,
    /// contour.csv, when the run has contours.
    contour: Option<CsvLog>,
    /// tracked.csv, when output.track_ids names particles.
    tracked: Option<CsvLog>,
}

impl RunDir {
    /// A new run directory at `root` for `params`: refuses one that holds a run unless
    /// `force`; writes params.toml and energy.csv's header.
    pub fn create(root: PathBuf, params: &Params, force: bool) -> Result<RunDir> {
        if root.join("energy.csv").exists() && !force {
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
        write_atomic(&root.join("params.toml"), |w| w.write_all(ptext.as_bytes()))?;
        let log =
            File::create(root.join("log.txt")).map_err(|e| Error::io(root.join("log.txt"), e))?;
        let energy = CsvLog::create(root.join("energy.csv"), ENERGY_HEADER, "")?;
        Ok(RunDir {
            root,
            log,
            energy,
            contour: None,
            tracked: None,
        })
    }

    /// The directory `root` of a run restarted at `step`, its logs cut back to that step.
    pub fn resume(root: PathBuf, params: &Params, step: u64, has_contours: bool) -> Result<RunDir> {
        for sub in ["snapshots", "checkpoints"] {
            let d = root.join(sub);
            std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
        }
        let energy = CsvLog::resume(root.join("energy.csv"), ENERGY_HEADER, step)?;
        let log = open_append(&root.join("log.txt"))?;
        let contour = has_contours
            .then(|| CsvLog::resume(root.join("contour.csv"), CONTOUR_HEADER, step))
            .transpose()?;
        let tracked = (!params.output.track_ids.is_empty())
            .then(|| CsvLog::resume(root.join("tracked.csv"), TRACKED_HEADER, step))
            .transpose()?;
        Ok(RunDir {
            root,
            log,
            energy,
            contour,
            tracked,
        })
    }

    /// A line for the human log (and the terminal's log).
    pub fn say(&mut self, line: &str) {
        log::info!("{line}");
        let _ = writeln!(self.log, "{line}");
        let _ = self.log.flush();
    }

    /// Write a file of the run atomically.
    pub fn write_file(&self, name: &str, text: &str) -> Result<()> {
        write_atomic(&self.root.join(name), |w| w.write_all(text.as_bytes()))
    }

    /// Open contour.csv and tracked.csv where the run has them, with the first rows.
    pub fn open_step_logs(&mut self, sim: &Simulation) -> Result<()> {
        if !sim.contours.is_empty() {
            let path = self.root.join("contour.csv");
            self.contour = Some(CsvLog::create(path, CONTOUR_HEADER, &contour_rows(sim))?);
        }
        if !sim.params.output.track_ids.is_empty() {
            let path = self.root.join("tracked.csv");
            self.tracked = Some(CsvLog::create(path, TRACKED_HEADER, &tracked_rows(sim))?);
        }
        Ok(())
    }

    /// energy.csv's row of t = 0.
    pub fn log_initial_energies(&mut self, sim: &Simulation) -> Result<()> {
        let row = energy_row(sim, &sim.energies(), 0.0);
        self.energy.append(&format!("{row}\n"))
    }

    /// The step's rows of energy.csv (with the step's dt and energies), contour.csv and
    /// tracked.csv.
    pub fn log_step(&mut self, sim: &Simulation, energies: &Energies, dt: f64) -> Result<()> {
        self.energy
            .append(&format!("{}\n", energy_row(sim, energies, dt)))?;
        if let Some(log) = self.contour.as_mut() {
            log.append(&contour_rows(sim))?;
        }
        if let Some(log) = self.tracked.as_mut() {
            log.append(&tracked_rows(sim))?;
        }
        Ok(())
    }

    /// Flush energy.csv and contour.csv (before a checkpoint, so a restart finds them
    /// complete up to it).
    pub fn flush_logs(&mut self) -> Result<()> {
        self.energy.flush()?;
        if let Some(log) = self.contour.as_mut() {
            log.flush()?;
        }
        Ok(())
    }

    fn snapshot_path(&self, index: u64, format: Format) -> PathBuf {
        self.root
            .join("snapshots")
            .join(format!("snap_{index:04}.{}", format.extension()))
    }

    /// Snapshot `index` (and the contours' membership beside it).
    pub fn write_snapshot(&mut self, sim: &Simulation, index: u64) -> Result<()> {
        let format = Format::default();
        let path = self.snapshot_path(index, format);
        let info = SnapshotInfo {
            time: sim.time,
            units: sim.units,
            gamma: sim.params.sph.gamma,
            softening: sim.params.gravity.softening,
        };
        format.write(&path, &sim.particles, &info)?;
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
            write_atomic(&snapshot::beside(&path, "contours"), |w| {
                w.write_all(text.as_bytes())
            })?;
        }
        self.say(&format!(
            "snapshot {} at t = {:.6} ({:.2} Myr) -> {}",
            index,
            sim.time,
            sim.time * sim.units.time_myr,
            path.display()
        ));
        if let Some(s) = &sim.gravity_stats {
            self.say(&format!(
                "  AP3M: meshes per depth {:?}, particles per depth {:?}, {} pairs, {} FFT nodes",
                s.meshes_per_depth, s.particles_per_depth, s.pp_pairs, s.fft_nodes
            ));
        }
        Ok(())
    }

    /// A checkpoint of the state (the next snapshot to write is `snapshot_index`); the
    /// newest two are kept.
    pub fn write_checkpoint(&mut self, sim: &Simulation, snapshot_index: u64) -> Result<()> {
        let cdir = self.root.join("checkpoints");
        let path = cdir.join(format!("ckpt_{:08}.bin", sim.step));
        checkpoint::write(&path, &checkpoint_state(sim, snapshot_index))?;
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
}

fn open_append(path: &Path) -> Result<File> {
    OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| Error::io(path, e))
}

/// Keep only the rows of a CSV log up to and including `step` (for a restart).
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
    write_atomic(path, |w| w.write_all(kept.as_bytes()))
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

fn energy_row(sim: &Simulation, e: &Energies, dt: f64) -> String {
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

/// contour.csv rows of the current step (this step's surgery counts).
fn contour_rows(sim: &Simulation) -> String {
    let index = crate::tracers::contour::index_of_ids(&sim.particles);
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

/// tracked.csv rows of the current step, in the order of output.track_ids.
fn tracked_rows(sim: &Simulation) -> String {
    let index = crate::tracers::contour::index_of_ids(&sim.particles);
    let p = &sim.particles;
    let mut out = String::new();
    for id in &sim.params.output.track_ids {
        let Some(&i) = index.get(id) else { continue };
        let pressure = p.acc_hydro[i] - p.acc_visc[i];
        let v = |x: DVec3| format!("{:e},{:e},{:e}", x.x, x.y, x.z);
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
