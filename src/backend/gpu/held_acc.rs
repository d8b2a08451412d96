//! The hydro accelerations a whole-gas SPH pass leaves on the device where the host
//! reads them only summed with gravity (`Backend::set_summed_accelerations`): which
//! members' force rows still hold them, the pair pass that adds them into the gravity's
//! field at the gas (gravity/pp.wgsl), and the read-back of those no pair pass added,
//! when the member collects its results. The rows hold them until the next gas or hydro
//! pass, by which time every member has collected (`Device::settle_gas`).

use super::batch::{DensityRequest, MemberId, PairTargetRows, Resident};
use super::hydro::force_segment;
use super::layout::HydroForce;
use super::{rows, Device, Pass, Range};
use crate::Result;

/// An SPH pass whose accelerations the force rows hold: its cohort's number and the
/// members whose accelerations no pass has added or sent back yet.
pub(super) struct HeldHydro {
    generation: u64,
    members: Vec<MemberId>,
}

impl HeldHydro {
    pub fn of(generation: u64, batch: &[(MemberId, &DensityRequest)]) -> HeldHydro {
        HeldHydro {
            generation,
            members: batch.iter().map(|(id, _)| *id).collect(),
        }
    }
}

impl Device {
    /// The member's accelerations of SPH pass `generation`, still held, taken from the
    /// record: its gas rows there.
    fn take_held(&mut self, member: MemberId, generation: u64) -> Result<Option<Resident>> {
        let Some(held) = self
            .hydro_held
            .as_mut()
            .filter(|h| h.generation == generation)
        else {
            return Ok(None);
        };
        let Some(k) = held.members.iter().position(|&m| m == member) else {
            return Ok(None);
        };
        held.members.swap_remove(k);
        self.cohort.find(member, generation).map(Some)
    }

    /// Where a pair pass adds the member's held accelerations of SPH pass `generation`:
    /// its gas rows, if they are held and the pass's targets are every source once (the
    /// gas its first source rows, as the member checked). Once added, they are not held.
    /// The SPH pass is landed first: where its reverse lists were cut short, landing
    /// finds the force again, and the rows hold the right sums only after that.
    pub(super) fn held_for_pairs(
        &mut self,
        member: MemberId,
        generation: u64,
        targets: &PairTargetRows,
    ) -> Result<Option<Resident>> {
        if !matches!(targets, PairTargetRows::AllRows { .. }) {
            return Ok(None);
        }
        if self
            .gas_plan
            .as_ref()
            .is_some_and(|p| p.generation == generation)
        {
            self.land_gas()?;
        }
        self.take_held(member, generation)
    }

    /// The member's accelerations of SPH pass `generation` that no pair pass added,
    /// read back into `force` (its rows); nothing where none are held.
    pub(super) fn read_held_acc(
        &mut self,
        member: MemberId,
        generation: u64,
        force: &mut [HydroForce],
    ) -> Result<()> {
        let Some(gas) = self.take_held(member, generation)? else {
            return Ok(());
        };
        let size = std::mem::size_of::<HydroForce>() as u64;
        let range: Range = (
            |b| &b.hydro_force,
            gas.first as u64 * size,
            gas.n as u64 * size,
        );
        let out = self.pass(
            Pass {
                upload_group: None,
                clears: &[],
                // no kernels: the copy back alone
                segments: &[force_segment(&[])],
                reads: &[range],
            },
            |_, _| Ok(()),
        )?;
        for (f, read) in force.iter_mut().zip(rows::<HydroForce>(&out[0])) {
            f.acc = read.acc;
        }
        Ok(())
    }
}
