//! The gas the device keeps between density passes: whose masses and smoothing lengths
//! lie in which rows of `gas_mass` and `gas_h`, as the host sees them, so that a pass
//! whose member would send the same values to the same rows sends none. A density pass
//! leaves each row's new h in `gas_h` (sph/density.wgsl), which is what the host
//! stores and sends back next step, so in a steady run only positions, velocities and u
//! go up. Where anything differs (a member moved in the batch, a buffer reallocated, a
//! mass or h changed on the host) the rows are sent again.

use super::batch::{DensityRequest, Layout, MemberId};
use super::bindings::Buffers;
use super::context::Upload;
use super::layout::GasOut;
use crate::Result;

/// One member's rows as the device holds them after its last density pass.
struct Held {
    member: MemberId,
    first: u32,
    mass: Vec<f32>,
    h: Vec<f32>,
}

/// The members of the last density pass, and the allocations of `gas_mass` and `gas_h`
/// their rows lie in.
#[derive(Default)]
pub struct HeldGas {
    members: Vec<Held>,
    buffers: (u64, u64),
}

/// The same f32 bits (a -0 is not a 0, a NaN is itself).
fn same_bits(a: &[f32], b: &[f32]) -> bool {
    bytemuck::cast_slice::<f32, u32>(a) == bytemuck::cast_slice::<f32, u32>(b)
}

impl HeldGas {
    /// Stages the masses and h of each member of `batch` (its rows placed by `layout`)
    /// that the device does not already hold in those rows.
    pub fn upload(
        &self,
        up: &mut Upload,
        b: &mut Buffers,
        batch: &[(MemberId, &DensityRequest)],
        layout: &Layout,
    ) -> Result<()> {
        let bytes = 4 * layout.rows as u64;
        b.gas_mass.ensure(up.gpu, bytes)?;
        b.gas_h.ensure(up.gpu, bytes)?;
        let same_buffers = (b.gas_mass.generation(), b.gas_h.generation()) == self.buffers;
        for ((member, r), m) in batch.iter().zip(&layout.members) {
            let held = self
                .members
                .iter()
                .find(|h| h.member == *member && h.first == m.first && same_buffers);
            let at = 4 * m.first as u64;
            if held.is_none_or(|h| !same_bits(&h.mass, &r.rows.mass)) {
                b.gas_mass.write_at(up, at, &r.rows.mass)?;
            }
            if held.is_none_or(|h| !same_bits(&h.h, &r.rows.h)) {
                b.gas_h.write_at(up, at, &r.rows.h)?;
            }
        }
        Ok(())
    }

    /// What the device holds after a density pass over `batch`: each member's masses
    /// as sent and its h as sent with the h the pass found in place (`out`, each
    /// member's rows, or its active rows in row order). The pass wrote over the rows of
    /// every member held before, so only the batch's are kept.
    pub fn keep(
        &mut self,
        b: &Buffers,
        batch: &[(MemberId, &DensityRequest)],
        layout: &Layout,
        out: &[Vec<GasOut>],
    ) {
        self.buffers = (b.gas_mass.generation(), b.gas_h.generation());
        self.members = batch
            .iter()
            .zip(&layout.members)
            .zip(out)
            .map(|(((member, r), m), out)| {
                let mut h = r.rows.h.clone();
                match &r.active {
                    Some(a) => {
                        let active = (0..h.len()).filter(|&k| a.flags[k] != 0);
                        active.zip(out).for_each(|(k, o)| h[k] = o.h);
                    }
                    None => h.iter_mut().zip(out).for_each(|(h, o)| *h = o.h),
                }
                Held {
                    member: *member,
                    first: m.first,
                    mass: r.rows.mass.clone(),
                    h,
                }
            })
            .collect();
    }
}
