//! Files: snapshots (the format seam and TIPSY, its implementation), the contours'
//! membership beside them, exact checkpoints, and the atomic write they all go through.

pub mod atomic;
pub mod checkpoint;
pub mod contour_membership;
pub mod snapshot;
pub mod tipsy;
