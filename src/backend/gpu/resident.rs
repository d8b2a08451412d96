//! The gas the device keeps between density passes: whose masses, smoothing lengths and
//! densities lie in which rows of `gas_mass`, `gas_h` and `gas_rho`, as the host sees
//! them, so that a pass whose member would send the same values to the same rows sends
//! none. A density pass leaves each row's new h and density there (sph/density.wgsl),
//! which is what the host stores and sends back for the next pass (h as the previous h;
//! the density, in a hierarchical tick, as the inactive rows' own), so in a steady run
//! only positions, velocities and u go up. Where anything differs (a member moved in the
//! batch, a buffer reallocated, a value changed on the host) the rows are sent again.

use super::batch::{DensityRequest, Layout, MemberId};
use super::bindings::Buffers;
use super::context::Upload;
use super::sph::DensityOut;
use crate::Result;

/// One member's rows as the device holds them after its last density pass.
#[derive(Default)]
struct Held {
    member: MemberId,
    first: u32,
    mass: Vec<f32>,
    h: Vec<f32>,
    density: Vec<f32>,
}

/// The members of the last density pass, and the allocations of `gas_mass`, `gas_h`
/// and `gas_rho` their rows lie in.
#[derive(Default)]
pub struct HeldGas {
    members: Vec<Held>,
    buffers: [u64; 3],
}

/// The same f32 bits (a -0 is not a 0, a NaN is itself).
fn same_bits(a: &[f32], b: &[f32]) -> bool {
    bytemuck::cast_slice::<f32, u32>(a) == bytemuck::cast_slice::<f32, u32>(b)
}

fn allocations(b: &Buffers) -> [u64; 3] {
    [&b.gas_mass, &b.gas_h, &b.gas_rho].map(|a| a.generation())
}

impl HeldGas {
    /// Stages the masses, h and (for a hierarchical pass) densities of each member of
    /// `batch` (its rows placed by `layout`) that the device does not already hold in
    /// those rows.
    pub fn upload(
        &self,
        up: &mut Upload,
        b: &mut Buffers,
        batch: &[(MemberId, &DensityRequest)],
        layout: &Layout,
    ) -> Result<()> {
        let bytes = 4 * layout.rows as u64;
        for array in [&mut b.gas_mass, &mut b.gas_h, &mut b.gas_rho] {
            array.ensure(up.gpu, bytes)?;
        }
        let same_buffers = allocations(b) == self.buffers;
        for ((member, r), m) in batch.iter().zip(&layout.members) {
            let held = self
                .members
                .iter()
                .find(|h| h.member == *member && h.first == m.first && same_buffers);
            let at = 4 * m.first as u64;
            let stale = |of: fn(&Held) -> &[f32], sent: &[f32]| {
                held.is_none_or(|h| !same_bits(of(h), sent))
            };
            if stale(|h| &h.mass, &r.rows.mass) {
                b.gas_mass.write_at(up, at, &r.rows.mass)?;
            }
            if stale(|h| &h.h, &r.rows.h) {
                b.gas_h.write_at(up, at, &r.rows.h)?;
            }
            match &r.active {
                Some(a) if stale(|h| &h.density, &a.density) => {
                    b.gas_rho.write_at(up, at, &a.density)?
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// What the device holds once a density pass over `batch` is sent: each member's
    /// masses, h and densities as sent (`found` then puts in what the pass found). The
    /// pass writes over the rows of every member held before, so only the batch's are
    /// kept.
    pub fn keep(&mut self, b: &Buffers, batch: &[(MemberId, &DensityRequest)], layout: &Layout) {
        self.buffers = allocations(b);
        // each member's copies in the room of the one held before it
        let mut old = std::mem::take(&mut self.members).into_iter();
        for ((member, r), m) in batch.iter().zip(&layout.members) {
            let mut held = old.next().unwrap_or_default();
            held.member = *member;
            held.first = m.first;
            held.mass.clone_from(&r.rows.mass);
            held.h.clone_from(&r.rows.h);
            match &r.active {
                Some(a) => held.density.clone_from(&a.density),
                None => {
                    held.density.clear();
                    held.density.resize(r.rows.len(), 0.0);
                }
            }
            self.members.push(held);
        }
    }

    /// The h and densities the pass found (`out`: each member's results, in the batch's
    /// order, by row or with their rows) in place of those sent.
    pub fn found(&mut self, out: &[DensityOut]) {
        for (held, out) in self.members.iter_mut().zip(out) {
            for (t, o) in out.out.iter().enumerate() {
                let k = out.rows.as_ref().map_or(t, |rows| rows[t] as usize);
                held.h[k] = o.h;
                held.density[k] = o.density;
            }
        }
    }
}
