//! What a row's directory holds, against the row's parameters, and so what running the row
//! does: nothing (finished), continue from its newest checkpoint, or start (again).
//!
//! A run is finished when its manifest says so (written after its last checkpoint) and it
//! reached the row's `run.t_end`, or ended at the tracer cap (`contours.at_cap = "end"`).
//! Its parameters (its params.toml, the ones in force) must
//! be the row's but for `run.t_end`, which a resume may raise; a directory holding another
//! run, or files with no usable checkpoint, is started again with what is there moved
//! aside whole (`--force`'s `DIR.replaced-N`).

use crate::config::Params;
use crate::engine::manifest::{self, Finished, Manifest};
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, PartialEq)]
pub enum RowState {
    /// No directory, or one without files.
    NotStarted,
    /// Finished at or beyond the row's `run.t_end`.
    Done(Finished),
    /// Continue from `checkpoint` (at `step`), with `overrides` on its parameters
    /// (`run.t_end` where the row's differs; none otherwise, so the run goes on exactly
    /// as if never stopped).
    Resume {
        checkpoint: PathBuf,
        step: u64,
        overrides: Vec<String>,
    },
    /// Files but nothing to continue from: start again, moving them aside.
    StartAgain { why: String },
}

impl RowState {
    /// What running the row does, in words.
    pub fn action(&self) -> String {
        match self {
            RowState::NotStarted => "run".into(),
            RowState::Done(f) if f.ended_at_cap => {
                format!("skip, done (step {}, ended at the tracer cap)", f.step)
            }
            RowState::Done(f) => format!("skip, done (step {})", f.step),
            RowState::Resume {
                checkpoint,
                step,
                overrides,
            } => {
                let mut s = format!(
                    "resume from checkpoint {} (step {step})",
                    manifest::file_name(checkpoint)
                );
                if !overrides.is_empty() {
                    s += &format!(" with {}", overrides.join(" "));
                }
                s
            }
            RowState::StartAgain { why } => format!("run again ({why}; moved aside first)"),
        }
    }
}

/// The state of the run directory `root` for a row with `params`.
pub fn inspect(root: &Path, params: &Params) -> RowState {
    let again = |why: &str| RowState::StartAgain { why: why.into() };
    if !manifest::holds_files(root) {
        return RowState::NotStarted;
    }
    let m = match Manifest::read(root) {
        Ok(Some(m)) => m,
        Ok(None) => return again("files but no run manifest"),
        Err(_) => return again("a damaged run manifest"),
    };
    let Ok(ran) = Params::from_file(&root.join("params.toml"), &[]) else {
        return again("no readable params.toml");
    };
    let mut same = ran.clone();
    same.run.t_end = params.run.t_end;
    if same != *params {
        return again(&format!(
            "a run of other parameters: {}",
            first_difference(&same, params)
        ));
    }
    let t_end = params
        .units
        .resolve()
        .param_time_to_internal(params.run.t_end);
    // the same parameters would end the run at the tracer cap again, whatever run.t_end
    if let Some(f) = m
        .finished
        .clone()
        .filter(|f| f.ended_at_cap || f.time >= t_end * (1.0 - 1e-9))
    {
        return RowState::Done(f);
    }
    let hash = manifest::params_hash(&ran);
    let newest = m
        .checkpoints
        .iter()
        .rev()
        .find(|c| c.params_hash == hash && root.join("checkpoints").join(&c.file).is_file());
    let Some(c) = newest else {
        return again("no checkpoint of its parameters");
    };
    let overrides = if ran.run.t_end == params.run.t_end {
        Vec::new()
    } else {
        vec![format!("run.t_end={:?}", params.run.t_end)]
    };
    RowState::Resume {
        checkpoint: root.join("checkpoints").join(&c.file),
        step: c.step,
        overrides,
    }
}

/// The first line where the two parameter sets differ, as `section: ours → theirs`.
fn first_difference(ran: &Params, row: &Params) -> String {
    let (a, b) = (ran.to_toml_string(), row.to_toml_string());
    let mut section = String::new();
    for (x, y) in a.lines().zip(b.lines()) {
        if x.starts_with('[') && x == y {
            section = x.to_string();
        }
        if x != y {
            return format!("{section} `{x}` where the row has `{y}`");
        }
    }
    "a different set of keys".into()
}
