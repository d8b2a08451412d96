//! The rows whose last attempt failed: `DIR/.failed/ROW.txt` holds the error, written when
//! the row fails and removed when it starts again, so `galmix sweep status` can tell a
//! failed row from one merely stopped.

use crate::{Error, Result};
use std::path::{Path, PathBuf};

fn path(dir: &Path, name: &str) -> PathBuf {
    dir.join(".failed").join(format!("{name}.txt"))
}

pub(super) fn record(dir: &Path, name: &str, error: &str) -> Result<()> {
    let folder = dir.join(".failed");
    std::fs::create_dir_all(&folder).map_err(|e| Error::io(&folder, e))?;
    super::write_shared(&path(dir, name), &format!("{error}\n"))
}

pub(super) fn clear(dir: &Path, name: &str) {
    let _ = std::fs::remove_file(path(dir, name));
}

/// The recorded error of row `name`, if its last attempt failed.
pub(super) fn read(dir: &Path, name: &str) -> Option<String> {
    std::fs::read_to_string(path(dir, name))
        .ok()
        .map(|s| s.trim_end().to_string())
}
