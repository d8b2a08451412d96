//! The active-set passes of a hierarchical step on the device (the contracts of
//! `Backend::density_of`, `hydro_forces_of` and `tracers_of`). The host flags the active
//! gas by row, a bit each; the device sorts the gas into its grid, compacts the flags
//! into a list of the active slots in grid order by the reverse-list prefix sum
//! (sph/density.wgsl), then finds h and density of the active gas, P and c of all of
//! it, and the hydro force of the active gas over every pair within 2 max(h_i, h_j)
//! (sph/force.wgsl), in the list's order, which comes back with the row of each; a
//! tick sends both in one submission (its results collected after the gravity), the
//! force's reach from each member's largest h found on the device. The tracer pass
//! takes the active tracers' rows. Over a batch, the flags of all members are scanned
//! at once: each member's active slots are then one run of the list, in its grid order.

use super::batch::{ActiveRows, DensityRequest, Layout, MemberId, SphRequest};
use super::hydro::{force_segment, hydro_reads, hydro_room};
use super::layout::ViscosityUniform;
use super::member::{MemberHost, Pending};
use super::pipelines::scan_steps;
use super::resident::HeldGas;
use super::sph::{
    check_periodic_h, density_reads, density_segment, sorted_then, store_density, DensityOut,
};
use super::{Device, Link, Pass};
use crate::backend::SphSetup;
use crate::particles::Particles;
use crate::sph::eos;
use crate::{Error, Result};
use std::time::Instant;

/// What the last `density_of` left on the device.
pub(super) struct ActiveSet {
    /// The active gas in the order of the device's list of active slots (its grid order).
    pub gas: Vec<u32>,
}

/// The density of the gas by row as it stands (its h as it stands is the pass's
/// previous h).
fn density_rows(p: &Particles, gas: &[u32]) -> Vec<f32> {
    gas.iter().map(|&i| p.density[i as usize] as f32).collect()
}

impl MemberHost {
    /// h, density and the neighbour count of the `active` gas; P and c of all the gas.
    pub(super) fn density_of(
        &mut self,
        link: &mut dyn Link,
        p: &mut Particles,
        setup: &SphSetup,
        active: &[u32],
    ) -> Result<()> {
        let (request, is_active) = self.active_request(p, setup, active)?;
        let out = self.density_call(link, request)?;
        self.store_active(p, setup, &out, &is_active)
    }

    /// `density_of` then `hydro_of` in one submission, sent; the results stored by
    /// `finish_sph`.
    pub(super) fn begin_sph_of(
        &mut self,
        link: &mut dyn Link,
        p: &Particles,
        setup: &SphSetup,
        active: &[u32],
    ) -> Result<()> {
        let (density, is_active) = self.active_request(p, setup, active)?;
        let request = SphRequest {
            density,
            viscosity: ViscosityUniform::new(&setup.viscosity),
            hold_acc: false,
        };
        self.sph_sent(link, request, Pending::Active(is_active))
    }

    /// The density request of a hierarchical step: the gas by row with a bit a row for
    /// the `active` set, and the density as it stands; which particles are active.
    fn active_request(
        &mut self,
        p: &Particles,
        setup: &SphSetup,
        active: &[u32],
    ) -> Result<(DensityRequest, Vec<bool>)> {
        let clock = Instant::now();
        self.active = None;
        let frame = self.gas_grid(p, setup)?;
        let mut request = self.density_request(p, setup, &frame);
        let mut is_active = vec![false; p.len()];
        active.iter().for_each(|&i| is_active[i as usize] = true);
        let mut flags = vec![0u32; self.gas.len().div_ceil(32)];
        for (k, &i) in self.gas.iter().enumerate() {
            flags[k / 32] |= (is_active[i as usize] as u32) << (k % 32);
        }
        let count = self.gas.iter().filter(|&&i| is_active[i as usize]).count();
        if count != active.len() {
            return Err(Error::Invalid(
                "density_of takes distinct gas particles".into(),
            ));
        }
        request.active = Some(ActiveRows {
            density: density_rows(p, &self.gas),
            flags,
            count: count as u32,
        });
        self.gas_acc_uploaded = false;
        self.times.grid += clock.elapsed().as_secs_f64();
        Ok((request, is_active))
    }

    /// A hierarchical density pass's results into the active gas (in the order they
    /// came, the device's list), P and c of the inactive from their density as it stands;
    /// the active set kept for the hydro pass.
    pub(super) fn store_active(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        out: &DensityOut,
        is_active: &[bool],
    ) -> Result<()> {
        let clock = Instant::now();
        let rows = out.rows.as_ref().expect("an active pass's rows");
        let gas: Vec<u32> = rows.iter().map(|&r| self.gas[r as usize]).collect();
        store_density(p, &gas, out, setup.gamma);
        for &i in &self.gas {
            if !is_active[i as usize] {
                eos::set_pressure_and_sound_speed(p, i as usize, setup.gamma);
            }
        }
        self.times.host += clock.elapsed().as_secs_f64();
        check_periodic_h(p, &gas, setup)?;
        self.active = Some(ActiveSet { gas });
        Ok(())
    }

    /// acc_hydro, acc_visc, du/dt and mu_max of the `active` gas (the set of the last
    /// `density_of`), over every gas particle within 2 max(h_i, h_j).
    pub(super) fn hydro_of(
        &mut self,
        link: &mut dyn Link,
        p: &mut Particles,
        setup: &SphSetup,
        active: &[u32],
    ) -> Result<()> {
        let Some(set) = self.active.as_ref() else {
            return Err(Error::Invalid("hydro_forces_of before density_of".into()));
        };
        let mut same = set.gas.clone();
        same.sort_unstable();
        if same != active {
            return Err(Error::Invalid(
                "hydro_forces_of takes the active set of the last density_of".into(),
            ));
        }
        // the reach of the force: the largest h of the gas, the device's f32 rows (sent
        // or found); a tick in one submission finds it on the device (`begin_sph_of`)
        let h_max = self
            .gas
            .iter()
            .fold(0.0f32, |m, &i| m.max(p.h[i as usize] as f32));
        let sums = self.force_call(link, setup, Some((h_max, active.len() as u32)))?;
        self.store_hydro(p, &sums);
        Ok(())
    }
}

impl Device {
    /// The hierarchical density pass over every member of `batch` (`active` flags set
    /// in all): the gas sorted into its grids, the list of the active slots, their h,
    /// density, neighbour count and row in the list's order; P and c of all the gas,
    /// kept on the device. With `hydro`, the hydro force of the active gas after it in
    /// the same submission (its reach from each member's largest h, found there). Sent;
    /// the first of the force's ranges among those read.
    pub(super) fn density_active_pass(
        &mut self,
        batch: &[(MemberId, &DensityRequest)],
        layout: &Layout,
        active: u32,
        held: &HeldGas,
        hydro: bool,
    ) -> Result<usize> {
        let n = layout.rows as usize;
        let scan = scan_steps(n);
        let diagnostics = batch.iter().any(|(_, r)| r.diagnostics);
        let mut reads = density_reads(n, active as usize, diagnostics);
        reads.push((|b| &b.active_rows, 0, 4 * active as u64));
        let first_force = reads.len();
        let (h_max, force_steps) = match hydro {
            true => (n, vec![("hydro_forces_after_density", active as usize)]),
            false => (0, Vec::new()),
        };
        if hydro {
            reads.extend(hydro_reads(active as usize, diagnostics, false));
        }
        fn part(r: &DensityRequest) -> &ActiveRows {
            r.active.as_ref().expect("a hierarchical batch")
        }
        let flags: Vec<u32> = batch
            .iter()
            .flat_map(|(_, r)| part(r).flags.iter().copied())
            .collect();
        let density_steps = sorted_then(
            layout,
            &[
                ("flag_active", n),
                scan[0],
                scan[1],
                scan[2],
                ("compact_active", n),
                ("keep_state", n),
                ("density_active", active as usize),
                ("eos_all", n),
                ("gas_h_max", h_max),
            ],
        );
        let members = 4 * layout.members.len() as u64;
        self.send(
            Pass {
                upload_group: Some("neighbour grid"),
                clears: &[
                    (|b| &b.sort_cell_count, 4 * layout.cells as u64),
                    (|b| &b.member_h_max, members),
                ],
                segments: &[density_segment(&density_steps), force_segment(&force_steps)],
                // rev_start[n]: how many are active
                reads: &reads,
            },
            |up, b| {
                Self::upload_gas(up, b, batch, layout, held)?;
                b.active_flags.write(up, &flags)?;
                b.active_rows.ensure(up.gpu, 4 * active as u64)?;
                b.member_h_max.ensure(up.gpu, members)?;
                if hydro {
                    hydro_room(up, b, active as usize)?;
                }
                b.rev.ensure(up.gpu, 4 * active as u64)
            },
        )?;
        Ok(first_force)
    }
}
