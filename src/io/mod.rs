//! Files: snapshots (the format seam and TIPSY, its implementation), exact checkpoints,
//! and the atomic write they all go through.

pub mod atomic;
pub mod checkpoint;
pub mod snapshot;
pub mod tipsy;
