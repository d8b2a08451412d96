//! The contours' membership beside a snapshot, `<snapshot>.contours`: one line per contour,
//! its id then its members' particle IDs in contour order (gas and inserted tracers
//! alike). The snapshot itself says which particle is which; this file says which belong
//! to each contour and how they are joined. Written by the run driver at every snapshot
//! of a run with contours, read by `galmix plot contour` and the contour analyses.

use super::snapshot;
use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// One contour at a snapshot: its id and its members' particle IDs, in order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Membership {
    pub id: u32,
    pub members: Vec<u64>,
}

/// The membership file of a snapshot.
pub fn path_of(snapshot: &Path) -> PathBuf {
    snapshot::beside(snapshot, "contours")
}

/// The file's text for these contours.
pub fn text(contours: &[Membership]) -> String {
    contours
        .iter()
        .map(|c| {
            let ids: Vec<String> = c.members.iter().map(|m| m.to_string()).collect();
            format!("{} {}\n", c.id, ids.join(" "))
        })
        .collect()
}

/// Write the membership of `snapshot`'s contours beside it, atomically.
pub fn write(snapshot: &Path, contours: &[Membership]) -> Result<()> {
    let text = text(contours);
    super::atomic::write_atomic(&path_of(snapshot), |w| {
        std::io::Write::write_all(w, text.as_bytes())
    })
}

/// The contours beside `snapshot`; where it has no membership file, those an HDF5
/// snapshot holds itself, else an empty list (a run without contours). A malformed line
/// is an error naming the file and the line.
pub fn read(snapshot: &Path) -> Result<Vec<Membership>> {
    let path = path_of(snapshot);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            if snapshot::Format::of_path(snapshot) == snapshot::Format::Hdf5 && snapshot.exists() {
                return super::hdf5::reader::read_contours(snapshot);
            }
            return Ok(Vec::new());
        }
        Err(e) => return Err(Error::Invalid(format!("{}: {e}", path.display()))),
    };
    parse(&text).map_err(|m| Error::Invalid(format!("{}: {m}", path.display())))
}

fn parse(text: &str) -> std::result::Result<Vec<Membership>, String> {
    let mut out: Vec<Membership> = Vec::new();
    for (k, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let bad = |what: &str| format!("line {}: {what}", k + 1);
        let mut fields = line.split_whitespace();
        let id: u32 = fields
            .next()
            .and_then(|f| f.parse().ok())
            .ok_or_else(|| bad("the contour id is not an integer"))?;
        let members = fields
            .map(|f| f.parse::<u64>())
            .collect::<std::result::Result<Vec<u64>, _>>()
            .map_err(|_| bad("a member ID is not an integer"))?;
        if members.len() < 2 {
            return Err(bad("a contour needs at least two members"));
        }
        if out.iter().any(|c| c.id == id) {
            return Err(bad(&format!("contour {id} is listed twice")));
        }
        out.push(Membership { id, members });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_reads_back_and_bad_lines_are_named() {
        let c = vec![
            Membership {
                id: 0,
                members: vec![5, 3, 9],
            },
            Membership {
                id: 2,
                members: vec![1, 2],
            },
        ];
        assert_eq!(parse(&text(&c)).unwrap(), c);
        assert!(parse("0 1 x 3\n").unwrap_err().contains("line 1"));
        assert!(parse("0 1 2\n0 3 4\n").unwrap_err().contains("twice"));
        assert!(parse("0 1\n").unwrap_err().contains("two members"));
    }
}
