//! The simulation volume: an isolated (open) region or a periodic box [0, L).

pub mod params;

use glam::DVec3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Domain {
    pub periodic: bool,
    /// Box side lengths (periodic boxes only).
    pub size: DVec3,
}

impl Domain {
    pub fn isolated() -> Self {
        Domain {
            periodic: false,
            size: DVec3::ZERO,
        }
    }
    pub fn periodic(size: DVec3) -> Self {
        Domain {
            periodic: true,
            size,
        }
    }

    /// x_a - x_b, by the minimum image in a periodic box.
    #[inline]
    pub fn separation(&self, a: DVec3, b: DVec3) -> DVec3 {
        let d = a - b;
        if self.periodic {
            d - self.size * (d / self.size).round()
        } else {
            d
        }
    }

    /// Map a position back into the box.
    #[inline]
    pub fn wrap(&self, x: DVec3) -> DVec3 {
        if self.periodic {
            let w = x - self.size * (x / self.size).floor();
            // floor can round up to exactly L for tiny negative x
            DVec3::new(
                if w.x >= self.size.x { 0.0 } else { w.x },
                if w.y >= self.size.y { 0.0 } else { w.y },
                if w.z >= self.size.z { 0.0 } else { w.z },
            )
        } else {
            x
        }
    }
}
