//! A run directory's manifest, `manifest.json` at its top: which run the directory holds
//! (its id, fixed at the fresh start and kept across restarts), the hash of its parameters
//! with their history, and the checkpoints and snapshots it owns. A restart writes only
//! into the directory whose manifest owns its checkpoint, and a directory with files but no
//! manifest is never written into without `--force`.
//!
//! The lists are kept a superset of the files on disk at every moment, so a crash at any
//! point never leaves a run's own checkpoint unowned: a name is added before its file is
//! written and removed after its file is deleted or moved.

use crate::config::Params;
use crate::io::atomic::write_atomic;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const MANIFEST: &str = "manifest.json";

/// The name of the parameters' hash: FNV-1a (64 bit) over the canonical parameter text,
/// `Params::to_toml_string` (every key, defaults filled in, in a fixed order).
pub const PARAMS_HASH: &str = "fnv1a-64";

/// The hash of `params` as written in the manifest, e.g. `fnv1a-64:0123456789abcdef`.
pub fn params_hash(params: &Params) -> String {
    let hash = params
        .to_toml_string()
        .bytes()
        .fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
        });
    format!("{PARAMS_HASH}:{hash:016x}")
}

/// The parameters in force from `from_step` on (a restart with overrides adds one).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamsEntry {
    pub from_step: u64,
    pub params_hash: String,
}

/// A checkpoint the run owns: its file in `checkpoints/`, its step and the hash of the
/// parameters stored in it (what a restart checks the file against).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CheckpointEntry {
    pub file: String,
    pub step: u64,
    pub params_hash: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub run_id: String,
    /// The hash of the parameters in force now (the last of `params_history`).
    pub params_hash: String,
    pub params_history: Vec<ParamsEntry>,
    /// In `checkpoints/`, in order of step.
    pub checkpoints: Vec<CheckpointEntry>,
    /// The files in `snapshots/` (each snapshot with its auxiliary files), sorted.
    pub snapshots: Vec<String>,
    /// The files moved to `abandoned/STEP/` by restarts from older checkpoints, as paths
    /// relative to the run directory, sorted.
    pub abandoned: Vec<String>,
    /// Set when the run reached `run.t_end` (or `run.max_steps`) with its last checkpoint
    /// written; cleared by a restart, which continues the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finished: Option<Finished>,
}

/// Where a finished run ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Finished {
    pub step: u64,
    /// Internal time units.
    pub time: f64,
    /// Wall time of the run's last segment (since its fresh start or its last restart).
    pub wall_seconds: f64,
    /// Largest |E(t) - E(0)| / |E(0)| over all of energy.csv's rows.
    pub max_energy_error: f64,
    /// Ended short of `run.t_end` where `contours.max_tracers` first bound
    /// (`contours.at_cap = "end"`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub ended_at_cap: bool,
}

impl Manifest {
    /// The manifest of a run starting at `step` with `params` (a fresh start, or a
    /// restart into a new directory continuing run `run_id`).
    pub fn new(run_id: Option<String>, params: &Params, step: u64) -> Manifest {
        let hash = params_hash(params);
        Manifest {
            run_id: run_id.unwrap_or_else(new_run_id),
            params_hash: hash.clone(),
            params_history: vec![ParamsEntry {
                from_step: step,
                params_hash: hash,
            }],
            checkpoints: Vec::new(),
            snapshots: Vec::new(),
            abandoned: Vec::new(),
            finished: None,
        }
    }

    /// The manifest of the run directory `root`, if it has one.
    pub fn read(root: &Path) -> Result<Option<Manifest>> {
        let path = root.join(MANIFEST);
        if !path.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| Error::Invalid(format!("{}: not a run manifest: {e}", path.display())))
    }

    /// Write the manifest into `root`, atomically.
    pub fn write(&self, root: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).expect("a manifest serialises");
        write_atomic(&root.join(MANIFEST), |w| writeln!(w, "{text}"))
    }

    /// Whether the checkpoint file `path`, holding `step` and `params`, is one of this
    /// run's, the run living in `root`.
    pub fn owns(&self, root: &Path, path: &Path, step: u64, params: &Params) -> bool {
        let in_root = path
            .parent()
            .zip(std::fs::canonicalize(root.join("checkpoints")).ok())
            .is_some_and(|(dir, ours)| std::fs::canonicalize(dir).is_ok_and(|d| d == ours));
        let name = path.file_name().unwrap_or_default().to_string_lossy();
        let hash = params_hash(params);
        in_root
            && self
                .checkpoints
                .iter()
                .any(|c| c.file == name && c.step == step && c.params_hash == hash)
    }

    /// Parameters in force from `step` on: recorded when their hash differs.
    pub fn set_params(&mut self, params: &Params, step: u64) {
        let hash = params_hash(params);
        if hash != self.params_hash {
            self.params_hash = hash.clone();
            self.params_history.push(ParamsEntry {
                from_step: step,
                params_hash: hash,
            });
        }
    }

    /// Record a checkpoint about to be written (of the parameters in force).
    pub fn add_checkpoint(&mut self, file: &str, step: u64) {
        self.checkpoints.retain(|c| c.file != file);
        self.checkpoints.push(CheckpointEntry {
            file: file.to_string(),
            step,
            params_hash: self.params_hash.clone(),
        });
        self.checkpoints.sort_by_key(|c| c.step);
    }

    /// Record the files of snapshot `prefix` (e.g. `snap_0003.`) now in `snapshots/`.
    pub fn add_snapshot_files(&mut self, root: &Path, prefix: &str) -> Result<()> {
        for name in file_names(&root.join("snapshots"))? {
            if name.starts_with(prefix) && !name.ends_with(".tmp") {
                self.snapshots.push(name);
            }
        }
        self.snapshots.sort();
        self.snapshots.dedup();
        Ok(())
    }

    /// Record files moved to `abandoned/…` (`moved`, relative to the run directory), and
    /// drop every entry whose file is gone from `root`.
    pub fn abandon(&mut self, root: &Path, moved: impl IntoIterator<Item = PathBuf>) {
        let rel = |p: PathBuf| p.to_string_lossy().replace('\\', "/");
        self.abandoned.extend(moved.into_iter().map(rel));
        self.abandoned.sort();
        self.abandoned.dedup();
        self.retain_existing(root);
    }

    /// Drop every entry whose file is not in `root` (deleted, moved, or never written
    /// because the run stopped before it).
    pub fn retain_existing(&mut self, root: &Path) {
        self.checkpoints
            .retain(|c| root.join("checkpoints").join(&c.file).exists());
        self.snapshots
            .retain(|s| root.join("snapshots").join(s).exists());
        self.abandoned.retain(|a| root.join(a).exists());
    }
}

/// A run id from the time and the process: distinct for runs started apart or at once.
fn new_run_id() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    format!("{nanos:x}-{:x}", std::process::id())
}

/// The last component of `path`, as text.
pub fn file_name(path: &Path) -> String {
    path.file_name()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned()
}

/// The names of the plain files in `dir` (none if it does not exist).
pub fn file_names(dir: &Path) -> Result<Vec<String>> {
    if !dir.exists() {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let e = e.map_err(|e| Error::io(dir, e))?;
        if e.path().is_file() {
            out.push(e.file_name().to_string_lossy().into_owned());
        }
    }
    out.sort();
    Ok(out)
}

/// Whether `dir` holds any file, at any depth (empty folders do not count).
pub fn holds_files(dir: &Path) -> bool {
    std::fs::read_dir(dir).is_ok_and(|entries| {
        entries.filter_map(|e| e.ok()).any(|e| {
            let p = e.path();
            !p.is_dir() || holds_files(&p)
        })
    })
}

/// The run directory `root` as a place to write a run that is not its own (a fresh run,
/// or a restart from a checkpoint it does not own): empty or absent; else refused, or
/// with `force` its contents moved aside whole (where to is returned).
pub fn claim(root: &Path, force: bool) -> Result<Option<PathBuf>> {
    if !holds_files(root) {
        return Ok(None);
    }
    if !force {
        let what = match Manifest::read(root) {
            Ok(Some(_)) => "already holds a run",
            Ok(None) => "holds files but no run manifest (manifest.json)",
            Err(_) => "holds a damaged run manifest",
        };
        return Err(Error::Invalid(format!(
            "{} {what}; choose another --out, restart it with --restart from one of its own checkpoints, or pass --force to replace it (what is there is moved aside)",
            root.display()
        )));
    }
    move_aside(root).map(Some)
}

/// Move the run in `root` aside whole, to the first free `ROOT.replaced-N` beside it, and
/// leave `root` empty. Returns where it went.
fn move_aside(root: &Path) -> Result<PathBuf> {
    let root = std::fs::canonicalize(root).map_err(|e| Error::io(root, e))?;
    let name = file_name(&root);
    let aside = (1..)
        .map(|n| root.with_file_name(format!("{name}.replaced-{n}")))
        .find(|p| !p.exists())
        .expect("some N is free");
    std::fs::rename(&root, &aside).map_err(|e| Error::io(&root, e))?;
    std::fs::create_dir_all(&root).map_err(|e| Error::io(&root, e))?;
    Ok(aside)
}

/// The run directory that owns the checkpoint `path` (holding `step` and `params`): the
/// folder above its `checkpoints/`, when that folder's manifest lists it. With the
/// directory, its manifest.
pub fn owner_of(path: &Path, step: u64, params: &Params) -> Option<(PathBuf, Manifest)> {
    let root = path.parent()?.parent()?;
    let root = if root.as_os_str().is_empty() {
        Path::new(".")
    } else {
        root
    };
    let manifest = Manifest::read(root).ok()??;
    manifest
        .owns(root, path, step, params)
        .then(|| (root.to_path_buf(), manifest))
}
