//! Files: snapshots (the format seam and its implementations, TIPSY and HDF5 in SWIFT's
//! layout), the contours' membership beside them, exact checkpoints, and the atomic write
//! they all go through.

pub mod atomic;
pub mod checkpoint;
pub mod contour_membership;
pub mod hdf5;
pub mod snapshot;
pub mod tipsy;
