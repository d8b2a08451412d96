//! The snapshot-format seam: what every snapshot format reads and writes (the particles,
//! the time, and what they need to be stored: units, gamma, softening), the formats there
//! are ([`Format`]: TIPSY, src/io/tipsy.rs, and HDF5 in SWIFT's layout, src/io/hdf5/),
//! and the choice of format for a path.
//!
//! A run driver writes each format of `output.format` with `Format::write_run` (which hands
//! HDF5 the run's parameters and contours) and names its files with `Format::extension`; a
//! reader takes `snapshot::read(path, ...)`, which picks the format from the file's
//! content (the HDF5 signature) or, for a file not yet written, its extension.

pub use super::hdf5::RunContext;
use crate::particles::Particles;
use crate::units::Units;
use crate::Result;
use std::path::{Path, PathBuf};

/// What a snapshot stores beyond the particle arrays, or needs to store them: the time,
/// and the units, gamma and softening that turn u into temperatures and the softening
/// into the formats' per-particle eps.
#[derive(Clone, Copy, Debug)]
pub struct SnapshotInfo {
    pub time: f64,
    pub units: Units,
    pub gamma: f64,
    pub softening: f64,
}

/// A snapshot read back: its particles and its time (internal units).
#[derive(Clone, Debug)]
pub struct Snapshot {
    pub particles: Particles,
    pub time: f64,
}

/// A snapshot file format. Readers convert what the format stores (temperatures for TIPSY)
/// back to internal units with the run's `units` and `gamma`.
pub trait SnapshotFormat {
    /// The file extension, without the dot, that a run gives this format's snapshots.
    fn extension(&self) -> &'static str;
    /// Write the snapshot; `run` adds the run's parameters and contours where the format
    /// stores them (HDF5; TIPSY keeps the contours beside the file).
    fn write(
        &self,
        path: &Path,
        particles: &Particles,
        info: &SnapshotInfo,
        run: Option<&RunContext>,
    ) -> Result<()>;
    fn read(&self, path: &Path, units: &Units, gamma: f64) -> Result<Snapshot>;
    /// The time in the file, without reading the particles.
    fn read_time(&self, path: &Path) -> Result<f64>;
}

/// The snapshot formats galmix writes and reads.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Format {
    /// TIPSY binary (Gasoline, ChaNGa; read by pynbody), src/io/tipsy.rs.
    #[default]
    Tipsy,
    /// HDF5 in SWIFT's snapshot layout (read by swiftsimio, yt, pynbody), src/io/hdf5/.
    Hdf5,
}

impl Format {
    /// The format of the snapshot at `path`: HDF5 where the file starts with the HDF5
    /// signature or is named `.hdf5`/`.h5` (so a damaged HDF5 file is reported as one),
    /// else TIPSY, whose files carry no fixed extension (runs name theirs `.tipsy`, other
    /// codes `.000100`).
    pub fn of_path(path: &Path) -> Format {
        let named_hdf5 = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("hdf5") || e.eq_ignore_ascii_case("h5"));
        if named_hdf5 || super::hdf5::reader::has_signature(path) {
            Format::Hdf5
        } else {
            Format::Tipsy
        }
    }

    /// The implementation of the format.
    pub fn implementation(self) -> &'static dyn SnapshotFormat {
        match self {
            Format::Tipsy => &super::tipsy::Tipsy,
            Format::Hdf5 => &super::hdf5::Hdf5,
        }
    }

    pub fn extension(self) -> &'static str {
        self.implementation().extension()
    }

    pub fn write(self, path: &Path, particles: &Particles, info: &SnapshotInfo) -> Result<()> {
        self.implementation().write(path, particles, info, None)
    }

    /// [`Format::write`] with the run's parameters and contours.
    pub fn write_run(
        self,
        path: &Path,
        particles: &Particles,
        info: &SnapshotInfo,
        run: &RunContext,
    ) -> Result<()> {
        self.implementation()
            .write(path, particles, info, Some(run))
    }

    pub fn read(self, path: &Path, units: &Units, gamma: f64) -> Result<Snapshot> {
        self.implementation().read(path, units, gamma)
    }

    pub fn read_time(self, path: &Path) -> Result<f64> {
        self.implementation().read_time(path)
    }
}

/// Read the snapshot at `path` in the format its path names.
pub fn read(path: &Path, units: &Units, gamma: f64) -> Result<Snapshot> {
    Format::of_path(path).read(path, units, gamma)
}

/// Write a snapshot in the format its path names.
pub fn write(path: &Path, particles: &Particles, info: &SnapshotInfo) -> Result<()> {
    Format::of_path(path).write(path, particles, info)
}

/// [`write`] with the run's parameters and contours (what HDF5 stores of them).
pub fn write_run(
    path: &Path,
    particles: &Particles,
    info: &SnapshotInfo,
    run: &RunContext,
) -> Result<()> {
    Format::of_path(path).write_run(path, particles, info, run)
}

/// The time of the snapshot at `path`, without reading its particles.
pub fn read_time(path: &Path) -> Result<f64> {
    Format::of_path(path).read_time(path)
}

/// A file beside a snapshot: `<snapshot>.<suffix>` (pynbody's auxiliary arrays, the
/// contour membership, a picture of it).
pub fn beside(path: &Path, suffix: &str) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".");
    name.push(suffix);
    path.with_file_name(name)
}

/// The snapshots of a run, in order: RUN_DIR/snapshots/snap_*.tipsy, or where the run
/// wrote none (`output.format = "hdf5"`), its snap_*.hdf5.
pub fn run_snapshots(run_dir: &Path) -> Result<Vec<PathBuf>> {
    use crate::Error;
    let dir = run_dir.join("snapshots");
    let names: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map_err(|e| {
            Error::Invalid(format!(
                "{}: not a run directory (no snapshots/: {e})",
                run_dir.display()
            ))
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    for format in [Format::Tipsy, Format::Hdf5] {
        let ext = format!(".{}", format.extension());
        let mut found: Vec<PathBuf> = names
            .iter()
            .filter(|p| {
                let name = p.file_name().unwrap_or_default().to_string_lossy();
                name.starts_with("snap_") && name.ends_with(&ext)
            })
            .cloned()
            .collect();
        if !found.is_empty() {
            found.sort();
            return Ok(found);
        }
    }
    Err(Error::Invalid(format!(
        "{}: no snapshots (snap_NNNN.tipsy or snap_NNNN.hdf5)",
        dir.display()
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::Kind;
    use glam::DVec3;

    /// The seam writes and reads back what TIPSY stores: positions and velocities to f32,
    /// the time exactly, IDs and kinds from the auxiliary arrays.
    #[test]
    fn tipsy_round_trip_through_the_seam() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("snap.tipsy");
        let units = crate::units::Units::new(crate::units::System::Natural, 1.0, 1.0, 0.6);
        let mut p = Particles::default();
        p.push(7, Kind::Gas, 0.5, DVec3::new(0.1, 0.2, 0.3), DVec3::X, 1.5);
        p.push(
            9,
            Kind::Tracer,
            0.0,
            DVec3::new(-0.1, 0.0, 0.2),
            DVec3::Y,
            1.5,
        );
        p.push(
            3,
            Kind::Dark,
            2.0,
            DVec3::new(1.0, -1.0, 0.5),
            DVec3::Z,
            0.0,
        );
        let info = SnapshotInfo {
            time: 0.123_456_789,
            units,
            gamma: 5.0 / 3.0,
            softening: 0.01,
        };
        let format = Format::of_path(&path);
        assert_eq!(format, Format::Tipsy);
        assert_eq!(format.extension(), "tipsy");
        format.write(&path, &p, &info).unwrap();
        let back = read(&path, &units, info.gamma).unwrap();
        assert_eq!(back.time, info.time);
        assert_eq!(read_time(&path).unwrap(), info.time);
        assert_eq!(back.particles.id, vec![7, 9, 3]);
        assert_eq!(
            back.particles.kind,
            vec![Kind::Gas, Kind::Tracer, Kind::Dark]
        );
        for (a, b) in back.particles.pos.iter().zip(&p.pos) {
            assert!((*a - *b).length() < 1e-7);
        }
        assert!(beside(&path, "iord").exists());
    }
}
