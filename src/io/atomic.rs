//! Write to a temporary name beside the target, sync, then rename: a crash mid-write never
//! leaves a half-written file under the real name, and a failed write removes its
//! temporary file. [`check_target`] refuses a target that cannot be a file before any work
//! is done.

use crate::{Error, Result};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Refuse an output path that names a directory, or whose directory does not exist.
pub fn check_target(path: &Path) -> Result<()> {
    if path.is_dir() {
        return Err(Error::Invalid(format!(
            "{}: is a directory; give the name of a file to write",
            path.display()
        )));
    }
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
    if let Some(dir) = parent.filter(|p| !p.is_dir()) {
        return Err(Error::Invalid(format!(
            "{}: the directory {} does not exist",
            path.display(),
            dir.display()
        )));
    }
    Ok(())
}

/// Write `path` through `body`; on any failure nothing is left under `path`'s temporary
/// name, and `path` keeps what it held before.
pub fn write_atomic(
    path: &Path,
    body: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    check_target(path)?;
    let tmp: PathBuf = {
        let mut name = path.file_name().unwrap_or_default().to_os_string();
        name.push(".tmp");
        path.with_file_name(name)
    };
    let written = write_then_rename(&tmp, path, body);
    if written.is_err() {
        // the temporary may not exist (create failed): nothing to report then
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

fn write_then_rename(
    tmp: &Path,
    path: &Path,
    body: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let io = |e| Error::io(tmp, e);
    let file = std::fs::File::create(tmp).map_err(io)?;
    let mut w = BufWriter::new(file);
    body(&mut w).map_err(io)?;
    let file = w.into_inner().map_err(|e| io(e.into_error()))?;
    file.sync_all().map_err(io)?;
    std::fs::rename(tmp, path).map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("galmix_atomic_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_directory_target_is_refused_and_leaves_nothing() {
        let dir = scratch("dir");
        let target = dir.join("out");
        std::fs::create_dir(&target).unwrap();
        let e = write_atomic(&target, |w| w.write_all(b"x")).unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
        assert!(!dir.join("out.tmp").exists());
        let e = check_target(&dir.join("missing/out.png")).unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failing_body_removes_its_temporary_and_keeps_the_old_file() {
        let dir = scratch("body");
        let target = dir.join("data.txt");
        std::fs::write(&target, "old").unwrap();
        let e = write_atomic(&target, |w| {
            w.write_all(b"half")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        assert!(e.to_string().contains("disk full"), "{e}");
        assert!(!dir.join("data.txt.tmp").exists());
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "old");
        write_atomic(&target, |w| w.write_all(b"new")).unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
