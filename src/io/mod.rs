//! Files: TIPSY snapshots, exact checkpoints, and the atomic write they all go through.

pub mod atomic;
pub mod checkpoint;
pub mod tipsy;
