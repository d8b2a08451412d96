//! The SPH pass's results on their way back: what a gas pass in flight needs to be read
//! when it lands (`GasPlan`), each member's part of what came back, the reverse lists
//! grown and filled again (with the hydro force found again) where they were cut short,
//! and the replies kept until their members collect them (`Request::Collect`).

use super::batch::{split, CollectRequest, Layout, MemberId, ReplyBody};
use super::hydro::{force_segment, hydro_parts, hydro_reads};
use super::resident::HeldGas;
use super::sph::{density_segment, DensityOut};
use super::{rows, Device, Pass};
use crate::{Error, Result};

/// A gas pass in flight, as its results will be read.
pub(super) struct GasPlan {
    pub generation: u64,
    /// Each member: its id, how many results it gets (its rows, or its active count)
    /// and whether it asked for the neighbour counts.
    pub members: Vec<(MemberId, usize, bool)>,
    pub layout: Layout,
    /// The hydro force ran after the density pass.
    pub hydro: bool,
    /// Its accelerations stay on the device (du/dt read alone).
    pub hold: bool,
    /// A hierarchical pass's active count (None: a whole-gas pass).
    pub active: Option<u32>,
    /// The first of the hydro force's ranges among those read.
    pub first_force: usize,
    /// The device's submissions (`DeviceCounters::submissions`) once it was sent.
    pub sent_as: u64,
    /// What the device will hold once the pass is read (the masses, h and densities
    /// sent; `HeldGas::found` adds what the pass found).
    pub held: HeldGas,
}

impl GasPlan {
    /// Some member asked for the neighbour counts and viscous parts.
    fn diagnostics(&self) -> bool {
        self.members.iter().any(|m| m.2)
    }
}

/// Each member's part of a density pass's results (`all`, members one after another):
/// its counts only where it asked for them, and for an active set its rows counted from
/// its own first.
fn density_parts(all: DensityOut, plan: &GasPlan) -> Vec<DensityOut> {
    let sizes: Vec<usize> = plan.members.iter().map(|m| m.1).collect();
    let cut = |v: &Option<Vec<u32>>| v.as_ref().map(|v| split(v, sizes.iter().copied()));
    let (mut counts, mut rows) = (cut(&all.counts), cut(&all.rows));
    split(&all.out, sizes.iter().copied())
        .into_iter()
        .zip(plan.members.iter().zip(&plan.layout.members))
        .enumerate()
        .map(|(k, (out, (&(_, _, diagnostics), m)))| DensityOut {
            out,
            counts: counts
                .as_mut()
                .map(|c| std::mem::take(&mut c[k]))
                .filter(|_| diagnostics),
            rows: rows.as_mut().map(|v| {
                std::mem::take(&mut v[k])
                    .iter()
                    .map(|&g| g - m.first)
                    .collect()
            }),
        })
        .collect()
}

/// A hierarchical pass's results: the active slots' h, density, counts and rows (the
/// last range read), and with the force its ranges.
fn active_results(
    plan: &GasPlan,
    active: u32,
    mut out: Vec<Vec<u8>>,
) -> (DensityOut, Option<Vec<Vec<u8>>>) {
    let forces = plan.hydro.then(|| out.split_off(plan.first_force));
    let counted: u32 = rows(&out[1])[0];
    assert_eq!(counted, active, "the device's active count");
    let row_of = out.last().expect("the active rows were read");
    let density = DensityOut {
        out: rows(&out[0]),
        counts: plan.diagnostics().then(|| rows(&out[2])),
        rows: Some(rows(row_of)),
    };
    (density, forces)
}

impl Device {
    /// A whole-gas pass's results: h and density by row (with the counts where asked
    /// for) and with the force its ranges, found again where the reverse lists outgrew
    /// the room kept for them (rev_start[n], the scan's total, says how long they are).
    fn whole_results(
        &mut self,
        plan: &GasPlan,
        mut out: Vec<Vec<u8>>,
    ) -> Result<(DensityOut, Option<Vec<Vec<u8>>>)> {
        let mut forces = plan.hydro.then(|| out.split_off(plan.first_force));
        let total = rows::<u32>(&out[1])[0] as u64 * 4;
        if total > self.buffers.rev.capacity() {
            let again = self.refill(plan, total)?;
            forces = forces.map(|_| again);
        }
        let density = DensityOut {
            out: rows(&out[0]),
            counts: out.get(2).map(|c| rows(c)),
            rows: None,
        };
        Ok((density, forces))
    }

    /// The reverse lists of a whole-gas pass that were cut short, grown to `total` bytes
    /// and filled again, and the force that read them found again (its ranges). The
    /// batch's members are sent again where passes since may have put their own there.
    fn refill(&mut self, plan: &GasPlan, total: u64) -> Result<Vec<Vec<u8>>> {
        let n = plan.layout.rows as usize;
        let (force_reads, force_steps) = match plan.hydro {
            true => (
                hydro_reads(n, plan.diagnostics(), plan.hold),
                vec![("hydro_forces", n)],
            ),
            false => (Vec::new(), Vec::new()),
        };
        let resend = self.gpu.counters().submissions != plan.sent_as;
        self.pass(
            Pass {
                upload_group: None,
                clears: &[(|b| &b.rev_cursor, n as u64 * 4)],
                segments: &[
                    density_segment(&[("rev_fill_pass", n), ("rev_sort", n)]),
                    force_segment(&force_steps),
                ],
                reads: &force_reads,
            },
            |up, b| {
                if resend {
                    b.batch_u.write(up, &[plan.layout.uniform(n as u32)])?;
                    b.members.write(up, &plan.layout.members)?;
                }
                b.rev.ensure(up.gpu, total)
            },
        )
    }

    /// The gas pass in flight landed (waiting for it where no wait since brought it)
    /// and read into each member's reply, kept until the member takes it.
    pub(super) fn land_gas(&mut self) -> Result<()> {
        let out = self.land()?;
        let mut plan = self.gas_plan.take().expect("a gas pass in flight");
        let (all, forces) = match plan.active {
            None => self.whole_results(&plan, out)?,
            Some(active) => active_results(&plan, active, out),
        };
        let parts = density_parts(all, &plan);
        plan.held.found(&parts);
        self.held = std::mem::take(&mut plan.held);
        let sizes: Vec<usize> = parts.iter().map(|d| d.out.len()).collect();
        let diagnostics = plan.members.iter().map(|m| m.2);
        let forces = forces.map(|out| hydro_parts(&out, &sizes, diagnostics, plan.hold));
        let generation = plan.generation;
        let bodies: Vec<ReplyBody> = match forces {
            Some(hydro) => parts
                .into_iter()
                .zip(hydro)
                .map(|(density, hydro)| ReplyBody::Sph { density, hydro })
                .collect(),
            None => parts
                .into_iter()
                .map(|out| ReplyBody::Density { out, generation })
                .collect(),
        };
        let ids = plan.members.iter().map(|m| (m.0, generation));
        self.gas_ready = ids.zip(bodies).collect();
        Ok(())
    }

    /// The member's results of its gas pass `generation`, landed first if they are in
    /// flight.
    pub(super) fn take_gas(&mut self, member: MemberId, generation: u64) -> Result<ReplyBody> {
        if self
            .gas_plan
            .as_ref()
            .is_some_and(|p| p.generation == generation)
        {
            self.land_gas()?;
        }
        match self
            .gas_ready
            .iter()
            .position(|r| r.0 == (member, generation))
        {
            Some(k) => Ok(self.gas_ready.swap_remove(k).1),
            None => Err(Error::Invalid(format!(
                "GPU: the device holds no results of this member's SPH pass {generation}: \
                 they are collected once, before its next density pass"
            ))),
        }
    }

    /// Each member of `batch` its SPH pass's results, with the hydro accelerations its
    /// pass held on the device where no pair pass added them.
    pub(super) fn collect_batch(
        &mut self,
        batch: &[(MemberId, &CollectRequest)],
    ) -> Result<Vec<ReplyBody>> {
        batch
            .iter()
            .map(|&(id, r)| {
                let mut body = self.take_gas(id, r.generation)?;
                if let ReplyBody::Sph { hydro, .. } = &mut body {
                    self.read_held_acc(id, r.generation, &mut hydro.force)?;
                }
                Ok(body)
            })
            .collect()
    }

    /// Before a new gas pass: a pass still in flight (its members left without their
    /// results) landed, so the device's record of its gas is whole, and the results
    /// nobody took dropped.
    pub(super) fn settle_gas(&mut self) -> Result<()> {
        if self.gas_plan.is_some() {
            self.land_gas()?;
        }
        self.gas_ready.clear();
        Ok(())
    }
}
