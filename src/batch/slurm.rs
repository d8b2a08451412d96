//! A sweep as a Slurm job array: one task per row (`#SBATCH --array=0-(n-1)`), each running
//! `galmix sweep run DIR/sweep.toml --row $SLURM_ARRAY_TASK_ID --out DIR`, which resumes
//! its row like a local sweep does, so a task requeued or resubmitted continues its run.

use super::Sweep;
use crate::{Error, Result};
use std::path::Path;

#[derive(Clone, Debug, Default)]
pub struct SlurmOptions {
    pub partition: Option<String>,
    /// `HH:MM:SS` (or `D-HH:MM:SS`).
    pub time: Option<String>,
    pub gpus: Option<u32>,
    /// Extra arguments for each task's `galmix` (e.g. `--backend gpu`, `--threads 8`).
    pub galmix_args: Vec<String>,
}

impl SlurmOptions {
    /// Values that cannot break the script: a partition name without blanks or quotes, a
    /// time of digits, ':' and '-'.
    pub fn validate(&self) -> Result<()> {
        if let Some(p) = &self.partition {
            let ok = !p.is_empty()
                && p.chars()
                    .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | ',' | '.'));
            if !ok {
                return Err(Error::Invalid(format!(
                    "--partition {p:?}: give partition names of letters, digits, '-', '_', '.' (comma-separated)"
                )));
            }
        }
        if let Some(t) = &self.time {
            let ok = t.contains(':')
                && t.chars()
                    .all(|c| c.is_ascii_digit() || matches!(c, ':' | '-'));
            if !ok {
                return Err(Error::Invalid(format!(
                    "--time {t:?}: give HH:MM:SS or D-HH:MM:SS"
                )));
            }
        }
        if self.gpus == Some(0) {
            return Err(Error::Invalid(
                "--gpus 0: give at least 1, or leave it out".into(),
            ));
        }
        Ok(())
    }
}

/// A word for bash, single-quoted.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// The sbatch script of `sweep` in `dir` (absolute), run by the executable `galmix`.
pub fn sbatch_script(sweep: &Sweep, dir: &Path, galmix: &Path, opts: &SlurmOptions) -> String {
    let n = sweep.rows.len();
    let d = dir.display().to_string();
    let job = dir
        .file_name()
        .map_or("sweep".into(), |s| s.to_string_lossy().into_owned())
        .replace(
            |c: char| !(c.is_ascii_alphanumeric() || c == '-' || c == '_'),
            "_",
        );
    let mut s = String::from("#!/bin/bash\n");
    s += &format!("#SBATCH --job-name=galmix-{job}\n");
    s += &format!("#SBATCH --array=0-{}\n", n.saturating_sub(1));
    s += &format!("#SBATCH --output={d}/slurm/%A_%a.out\n");
    s += &format!("#SBATCH --error={d}/slurm/%A_%a.err\n");
    if let Some(p) = &opts.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    if let Some(t) = &opts.time {
        s += &format!("#SBATCH --time={t}\n");
    }
    if let Some(g) = opts.gpus {
        s += &format!("#SBATCH --gpus={g}\n");
    }
    s += "#\n# One task per row of the sweep (task: row):\n";
    for (i, row) in sweep.rows.iter().enumerate() {
        s += &format!("#   {i}: {}\n", row.name);
    }
    s += "# A task rerun resumes its row from its newest checkpoint; `galmix sweep status DIR`\n";
    s += "# reads back what finished.\n";
    s += "set -euo pipefail\n";
    s += ": \"${SLURM_ARRAY_TASK_ID:?run this script with sbatch, or set SLURM_ARRAY_TASK_ID}\"\n";
    let extra: String = opts
        .galmix_args
        .iter()
        .map(|a| format!(" {}", quote(a)))
        .collect();
    s += &format!(
        "exec {} sweep run {} --row \"$SLURM_ARRAY_TASK_ID\" --out {}{extra}\n",
        quote(&galmix.display().to_string()),
        quote(&dir.join("sweep.toml").display().to_string()),
        quote(&d),
    );
    s
}
