//! The `[domain]` table: an isolated region or a periodic box, with its range check.

use crate::config::{check, positive, Checked};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DomainParams {
    /// Periodic box (true) or isolated, open boundaries (false).
    pub periodic: bool,
    /// Periodic box side lengths [length unit]; the box is [0, L).
    pub box_size: [f64; 3],
}
impl Default for DomainParams {
    fn default() -> Self {
        DomainParams {
            periodic: false,
            box_size: [1.0; 3],
        }
    }
}

impl DomainParams {
    /// The domain this table describes.
    pub fn domain(&self) -> super::Domain {
        if self.periodic {
            super::Domain::periodic(glam::DVec3::from_array(self.box_size))
        } else {
            super::Domain::isolated()
        }
    }

    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        if !self.periodic {
            return Ok(());
        }
        check(
            self.box_size.iter().all(|&x| positive(x)),
            "domain.box_size",
            format!("{:?}", self.box_size),
            "three finite lengths > 0",
        )
    }
}
