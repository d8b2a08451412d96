//! A run's directory and everything written into it as the run goes: the human log, the
//! per-step CSV logs, snapshots and checkpoints.
//!
//! Layout:
//!   manifest.json          the run's id, parameters' hash and the files it owns (`manifest`)
//!   params.toml            the resolved parameters (every key, defaults filled in)
//!   log.txt                the human log
//!   energy.csv             ENERGY_HEADER — one row per step (a hierarchical run's step is
//!                          its block); `updates`: particle force evaluations in it
//!   contour.csv            CONTOUR_HEADER — one row per contour per step (with contours)
//!   tracked.csv            TRACKED_HEADER — one row per tracked particle per step
//!                          (with output.track_ids)
//!   toomre.csv             Toomre Q(R) of a disk's initial conditions
//!   snapshots/snap_NNNN.tipsy (+ .iord)   at t = k * output.snapshot_interval and t_end
//!   snapshots/snap_NNNN.hdf5              the same in SWIFT's HDF5 layout, with
//!                                         output.format = "hdf5" or "both"
//!   snapshots/snap_NNNN.<ext>.contours    each snapshot's contours (with contours)
//!   checkpoints/ckpt_SSSSSSSS.bin         every output.checkpoint_every steps and at the end;
//!                                         the newest two are kept

use super::manifest::{self, file_name, Manifest};
use super::state::{Energies, Simulation};
use crate::config::Params;
use crate::io::atomic::write_atomic;
use crate::io::checkpoint;
use crate::io::contour_membership::{self, Membership};
use crate::io::snapshot::{Format, RunContext, SnapshotInfo};
use crate::{Error, Result};
use glam::DVec3;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

pub const ENERGY_HEADER: &str = "step,time,dt,kinetic,thermal,potential,total,updates";
pub const CONTOUR_HEADER: &str =
    "step,time,contour,length,members,tracers,inserted,removed,length_removed";
pub const TRACKED_HEADER: &str = "step,time,id,kind,x,y,z,vx,vy,vz,temperature_k,h,density,n_neighbours,ax_pressure,ay_pressure,az_pressure,ax_viscous,ay_viscous,az_viscous,ax,ay,az";

/// Where a restart continues its run.
pub struct ResumePoint<'a> {
    /// The checkpoint; never pruned afterwards when it is in the run's checkpoints/.
    pub checkpoint: &'a Path,
    pub step: u64,
    /// The next snapshot the run writes.
    pub snapshot_index: u64,
    pub has_contours: bool,
}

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

    /// The log of a restart at `step`: its rows after `step` (an abandoned trajectory's)
    /// moved to `abandoned`, damaged rows dropped; or a new log with only its header. What
    /// was done, and any steps missing before `step`, go into `notes`.
    fn resume(
        path: PathBuf,
        header: &str,
        step: u64,
        abandoned: &Path,
        notes: &mut Vec<String>,
    ) -> Result<CsvLog> {
        if path.exists() {
            cut_rows(&path, header, step, abandoned, notes)?;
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
    /// What the directory's manifest.json says: kept written as files come and go.
    manifest: Manifest,
    /// The file name of the checkpoint a restart started from: never pruned.
    keep: Option<String>,
    log: File,
    energy: CsvLog,
    /// contour.csv, when the run has contours.
    contour: Option<CsvLog>,
    /// tracked.csv, when output.track_ids names particles.
    tracked: Option<CsvLog>,
}

impl RunDir {
    /// A new run directory at `root` for `params`: refuses one that holds files unless
    /// `force`, which first moves them aside whole (where to is returned); writes the
    /// manifest, params.toml and energy.csv's header.
    pub fn create(
        root: PathBuf,
        params: &Params,
        force: bool,
    ) -> Result<(RunDir, Option<PathBuf>)> {
        let replaced = manifest::claim(&root, force)?;
        let manifest = Manifest::new(None, params, 0);
        make_dirs(&root)?;
        manifest.write(&root)?;
        let ptext = params.to_toml_string();
        write_atomic(&root.join("params.toml"), |w| w.write_all(ptext.as_bytes()))?;
        let log =
            File::create(root.join("log.txt")).map_err(|e| Error::io(root.join("log.txt"), e))?;
        let energy = CsvLog::create(root.join("energy.csv"), ENERGY_HEADER, "")?;
        let dir = RunDir {
            root,
            manifest,
            keep: None,
            log,
            energy,
            contour: None,
            tracked: None,
        };
        Ok((dir, replaced))
    }

    /// The directory `root` of a run restarted `at` a checkpoint, described by `manifest`
    /// (the directory's own, or a new one for a directory `manifest::claim`ed): the
    /// abandoned trajectory's later checkpoints, snapshots and rows moved to
    /// `abandoned/STEP/`, files left half-written by a crash removed, the logs cut back to
    /// the checkpoint's step. Returns what was done, for the log.
    pub fn resume(
        root: PathBuf,
        mut manifest: Manifest,
        params: &Params,
        at: &ResumePoint,
    ) -> Result<(RunDir, Vec<String>)> {
        make_dirs(&root)?;
        manifest.finished = None;
        manifest.set_params(params, at.step);
        manifest.write(&root)?;
        let abandoned = root.join("abandoned").join(format!("{:08}", at.step));
        let mut notes = Vec::new();
        remove_unfinished(&root, &mut notes)?;
        let moved = move_later_outputs(&root, at, &abandoned, &mut notes)?;
        let moved = moved
            .into_iter()
            .filter_map(|p| p.strip_prefix(&root).ok().map(Path::to_path_buf));
        manifest.abandon(&root, moved);
        manifest.write(&root)?;
        let keep = at.checkpoint.parent().is_some_and(|dir| {
            std::fs::canonicalize(dir).ok() == std::fs::canonicalize(root.join("checkpoints")).ok()
        });
        let mut resume = |name: &str, header: &str| {
            CsvLog::resume(root.join(name), header, at.step, &abandoned, &mut notes)
        };
        let energy = resume("energy.csv", ENERGY_HEADER)?;
        let contour = at
            .has_contours
            .then(|| resume("contour.csv", CONTOUR_HEADER))
            .transpose()?;
        let tracked = (!params.output.track_ids.is_empty())
            .then(|| resume("tracked.csv", TRACKED_HEADER))
            .transpose()?;
        let dir = RunDir {
            log: open_append(&root.join("log.txt"))?,
            root,
            manifest,
            keep: keep.then(|| file_name(at.checkpoint)),
            energy,
            contour,
            tracked,
        };
        Ok((dir, notes))
    }

    /// Record in the manifest that the run is finished, its last checkpoint written.
    pub fn mark_finished(&mut self, finished: manifest::Finished) -> Result<()> {
        self.manifest.finished = Some(finished);
        self.manifest.write(&self.root)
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

    /// Snapshot `index` in each format of `output.format` (and the contours' membership
    /// beside each).
    pub fn write_snapshot(&mut self, sim: &Simulation, index: u64) -> Result<()> {
        let info = SnapshotInfo {
            time: sim.time,
            units: sim.units,
            gamma: sim.params.sph.gamma,
            softening: sim.params.gravity.softening,
        };
        let membership: Vec<Membership> = sim
            .contours
            .iter()
            .map(|c| Membership {
                id: c.id,
                members: c.members.clone(),
            })
            .collect();
        let run = RunContext {
            params: &sim.params,
            contours: &membership,
        };
        let mut paths = Vec::new();
        for &format in sim.params.output.format.formats() {
            let path = self.snapshot_path(index, format);
            format.write_run(&path, &sim.particles, &info, &run)?;
            if !membership.is_empty() {
                contour_membership::write(&path, &membership)?;
            }
            paths.push(path.display().to_string());
        }
        let path = paths.join(", ");
        self.manifest
            .add_snapshot_files(&self.root, &format!("snap_{index:04}."))?;
        self.manifest.write(&self.root)?;
        self.say(&format!(
            "snapshot {} at t = {:.6} ({:.2} Myr) -> {}",
            index,
            sim.time,
            sim.time * sim.units.time_myr,
            path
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
    /// newest two are kept. The manifest lists it before it is written, and stops listing
    /// a pruned one after it is gone.
    pub fn write_checkpoint(&mut self, sim: &Simulation, snapshot_index: u64) -> Result<()> {
        let cdir = self.root.join("checkpoints");
        let name = format!("ckpt_{:08}.bin", sim.step);
        self.manifest.add_checkpoint(&name, sim.step);
        self.manifest.write(&self.root)?;
        checkpoint::write(&cdir.join(&name), &checkpoint_state(sim, snapshot_index))?;
        let all = numbered(&cdir, checkpoint_step)?;
        for (_, old) in all.iter().rev().skip(2) {
            if self.keep.as_deref() != Some(file_name(old).as_str()) {
                let _ = std::fs::remove_file(old);
            }
        }
        self.manifest.retain_existing(&self.root);
        self.manifest.write(&self.root)
    }
}

fn make_dirs(root: &Path) -> Result<()> {
    for sub in ["", "snapshots", "checkpoints"] {
        let d = root.join(sub);
        std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
    }
    Ok(())
}

/// The step of a checkpoint's file name, `ckpt_SSSSSSSS.bin`.
fn checkpoint_step(name: &str) -> Option<u64> {
    name.strip_prefix("ckpt_")?
        .strip_suffix(".bin")?
        .parse()
        .ok()
}

/// Remove the temporary files of writes a crash cut short (never renamed to their names)
/// from `checkpoints/` and `snapshots/`.
fn remove_unfinished(root: &Path, notes: &mut Vec<String>) -> Result<()> {
    for sub in ["checkpoints", "snapshots"] {
        for name in manifest::file_names(&root.join(sub))? {
            if name.ends_with(".tmp") {
                let path = root.join(sub).join(&name);
                std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
                notes.push(format!("{}: an unfinished write, removed", path.display()));
            }
        }
    }
    Ok(())
}

fn open_append(path: &Path) -> Result<File> {
    OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| Error::io(path, e))
}

/// Move a file into `dir` (created on first use); where it went.
fn move_into(file: &Path, dir: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let to = dir.join(file.file_name().unwrap_or_default());
    std::fs::rename(file, &to).map_err(|e| Error::io(file, e))?;
    Ok(to)
}

/// The files of `sub` whose names `number` reads a number from.
fn numbered(sub: &Path, number: impl Fn(&str) -> Option<u64>) -> Result<Vec<(u64, PathBuf)>> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(sub).map_err(|e| Error::io(sub, e))? {
        let path = e.map_err(|e| Error::io(sub, e))?.path();
        if let Some(n) = number(&file_name(&path)) {
            out.push((n, path));
        }
    }
    out.sort();
    Ok(out)
}

/// The checkpoints after the restart's step and the snapshots from its next index on
/// (the abandoned trajectory's) into `abandoned`; where they went.
fn move_later_outputs(
    root: &Path,
    at: &ResumePoint,
    abandoned: &Path,
    notes: &mut Vec<String>,
) -> Result<Vec<PathBuf>> {
    let mut moved = Vec::new();
    let index_of = |n: &str| n.strip_prefix("snap_")?.get(..4)?.parse().ok();
    let later_checkpoints: Vec<PathBuf> = numbered(&root.join("checkpoints"), checkpoint_step)?
        .into_iter()
        .filter(|&(s, _)| s > at.step)
        .map(|(_, p)| p)
        .collect();
    let later_snapshots: Vec<PathBuf> = numbered(&root.join("snapshots"), index_of)?
        .into_iter()
        .filter(|&(i, _)| i >= at.snapshot_index)
        .map(|(_, p)| p)
        .collect();
    for (files, sub) in [
        (&later_checkpoints, "checkpoints"),
        (&later_snapshots, "snapshots"),
    ] {
        for f in files {
            moved.push(move_into(f, &abandoned.join(sub))?);
        }
        if !files.is_empty() {
            notes.push(format!(
                "{} {sub} files of the abandoned trajectory after step {} moved to {}",
                files.len(),
                at.step,
                abandoned.join(sub).display()
            ));
        }
    }
    Ok(moved)
}

/// Whether a CSV row is whole: as many fields as the header, a step first and a number
/// last (every log's last column is numeric).
fn row_is_whole(line: &str, fields: usize) -> bool {
    let parts: Vec<&str> = line.split(',').collect();
    parts.len() == fields
        && parts[0].parse::<u64>().is_ok()
        && parts[fields - 1].parse::<f64>().is_ok()
}

/// Cut a CSV log back to the rows of steps up to and including `step` (for a restart): the
/// later rows go to `abandoned/NAME`, and so do damaged rows (a write cut short, or a row of
/// another layout), so nothing written is lost; both, like a log that stops short of
/// `step`, are reported in `notes`.
fn cut_rows(
    path: &Path,
    header: &str,
    step: u64,
    abandoned: &Path,
    notes: &mut Vec<String>,
) -> Result<()> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let name = file_name(path);
    let fields = header.split(',').count();
    let lines: Vec<&str> = text.lines().collect();
    let (mut kept, mut later) = (format!("{header}\n"), String::new());
    let mut last_step = None;
    for (k, line) in lines.iter().enumerate().skip(1) {
        let unfinished = k + 1 == lines.len() && !text.ends_with('\n');
        if unfinished || !row_is_whole(line, fields) {
            let shown: String = line.chars().take(60).collect();
            notes.push(format!(
                "{name}: line {} is damaged and moved aside: `{shown}`",
                k + 1
            ));
            later.push_str(line);
            later.push('\n');
            continue;
        }
        let s: u64 = line
            .split(',')
            .next()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0);
        let to = if s <= step { &mut kept } else { &mut later };
        to.push_str(line);
        to.push('\n');
        if s <= step {
            last_step = Some(s);
        }
    }
    if last_step != Some(step) {
        let ends = last_step.map_or("has no rows".to_string(), |s| format!("ends at step {s}"));
        notes.push(format!(
            "{name} {ends} but the checkpoint is at step {step}: the rows in between are missing"
        ));
    }
    if !later.is_empty() {
        let moved = abandoned.join(&name);
        std::fs::create_dir_all(abandoned).map_err(|e| Error::io(abandoned, e))?;
        write_atomic(&moved, |w| write!(w, "{header}\n{later}"))?;
        notes.push(format!(
            "{name}: the rows after step {step} (and any damaged) moved to {}",
            moved.display()
        ));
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
        "{},{:e},{:e},{:e},{:e},{:e},{:e},{}",
        sim.step,
        sim.time,
        dt,
        e.kinetic,
        e.thermal,
        e.potential,
        e.total(),
        sim.step_updates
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
