//! HDF5 snapshots in SWIFT's layout, which swiftsimio, yt and pynbody open: the names
//! the readers need (`layout`), the writer (`writer`), and the reader of SWIFT and GADGET
//! snapshots and initial conditions (`reader`). [`Hdf5`] is the snapshot seam's HDF5
//! format (src/io/snapshot.rs).

pub mod layout;
pub mod reader;
pub mod writer;

pub use writer::RunContext;

use super::snapshot::{Snapshot, SnapshotFormat, SnapshotInfo};
use crate::particles::Particles;
use crate::units::Units;
use crate::Result;
use std::path::Path;

/// The HDF5 implementation of the snapshot seam.
pub struct Hdf5;

impl SnapshotFormat for Hdf5 {
    fn extension(&self) -> &'static str {
        "hdf5"
    }
    fn write(
        &self,
        path: &Path,
        particles: &Particles,
        info: &SnapshotInfo,
        run: Option<&RunContext>,
    ) -> Result<()> {
        writer::write(path, particles, info, run)
    }
    fn read(&self, path: &Path, units: &Units, gamma: f64) -> Result<Snapshot> {
        reader::read(path, units, gamma)
    }
    fn read_time(&self, path: &Path) -> Result<f64> {
        reader::read_time(path)
    }
}
