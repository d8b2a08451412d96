//! The SPH passes on the device: the gas's neighbour grid (its frame chosen on the host,
//! the gas sorted into it on the device) and density and h with the reverse neighbour
//! lists (sph/density.wgsl); for a whole-gas step, the hydro force (`hydro.rs`) after
//! them in the same submission, sent with no wait: its results come back in the next
//! pass's wait and are read when the member collects them (`sph_results.rs`). The
//! member's half chooses the frame, sends the gas by row (its gas particles in index
//! order) and stores the results, which come back by row; the device's half runs the
//! kernels over every member of a batch.

use super::batch::{
    CollectRequest, DensityRequest, Layout, MemberId, ReplyBody, Request, Resident, SphRequest,
};
use super::held_acc::HeldHydro;
use super::hydro::{force_segment, hydro_reads, hydro_room};
use super::layout::{GasOut, GridUniform, SphUniform, ViscosityUniform};
use super::member::{HeldAcc, MemberHost, Pending};
use super::pipelines::{cell_sort_steps, scan_steps};
use super::resident::HeldGas;
use super::sph_results::GasPlan;
use super::{Device, Link, Pass, Range, Segment, Timed, MAX_NEIGHBOURS, SCAN_CHUNK};
use crate::backend::{cpu, SphSetup};
use crate::neighbours::GridFrame;
use crate::particles::{Kind, Particles};
use crate::sph::eos;
use crate::{Error, Result};
use std::time::Instant;

/// Refuses a gas set the device's h rule cannot serve.
fn check_neighbours(n_gas: usize, setup: &SphSetup) -> Result<()> {
    let rule = setup.rule;
    if n_gas <= rule.n_neighbours {
        return Err(Error::Invalid(format!(
            "SPH needs more than sph.n_neighbours = {} gas particles, the run has {}",
            rule.n_neighbours, n_gas
        )));
    }
    if rule.n_neighbours > MAX_NEIGHBOURS || rule.n_neighbours == 0 {
        return Err(Error::Invalid(format!(
            "the GPU backend takes sph.n_neighbours from 1 to {MAX_NEIGHBOURS}, not {}; use --backend cpu",
            rule.n_neighbours
        )));
    }
    Ok(())
}

/// In a periodic box, refuses an h whose kernel exceeds half the box.
pub(super) fn check_periodic_h(p: &Particles, gas: &[u32], setup: &SphSetup) -> Result<()> {
    if !setup.domain.periodic {
        return Ok(());
    }
    let limit = 0.25 * setup.domain.size.min_element();
    if let Some(&i) = gas.iter().find(|&&i| p.h[i as usize] > limit) {
        let i = i as usize;
        return Err(Error::Invalid(format!(
            "particle {} (id {}): 2h = {} exceeds half the periodic box; the box holds too few particles for sph.n_neighbours",
            i, p.id[i], 2.0 * p.h[i]
        )));
    }
    Ok(())
}

/// What a density pass over `n` gas slots with `rows` rows to send back reads: h and
/// density of each row, rev_start[n] (the scan's total) and, with `diagnostics`, the
/// neighbour count of each row.
pub(super) fn density_reads(n: usize, rows: usize, diagnostics: bool) -> Vec<Range> {
    let out = (rows * std::mem::size_of::<GasOut>()) as u64;
    let mut reads: Vec<Range> = vec![
        (|b| &b.gas_out, 0, out),
        (|b| &b.rev_start, n as u64 * 4, 4),
    ];
    if diagnostics {
        reads.push((|b| &b.gas_count, 0, rows as u64 * 4));
    }
    reads
}

/// What a density pass sends back (a batch's, or one member's part): h and density,
/// the neighbour counts where they were asked for, and for an active set the gas row of
/// each result (they come in the device's grid order), else they are by row.
pub struct DensityOut {
    pub out: Vec<GasOut>,
    pub counts: Option<Vec<u32>>,
    pub rows: Option<Vec<u32>>,
}

/// The density pass's h, density and neighbour count (0 where it was not sent back)
/// into the gas particles `gas` (of each result); P and c from the density and u, as
/// the device formed its own.
pub(super) fn store_density(p: &mut Particles, gas: &[u32], d: &DensityOut, gamma: f64) {
    let (out, counts) = (&d.out, &d.counts);
    for (k, (&i, o)) in gas.iter().zip(out).enumerate() {
        let i = i as usize;
        p.h[i] = o.h as f64;
        p.density[i] = o.density as f64;
        p.n_neighbours[i] = counts.as_ref().map_or(0, |c| c[k]);
        eos::set_pressure_and_sound_speed(p, i, gamma);
    }
}

impl MemberHost {
    /// The frame of the gas's neighbour grid (as CellGrid::build would choose it); sets
    /// the gas rows and the origin the device's positions are relative to.
    pub(super) fn gas_grid(&mut self, p: &Particles, setup: &SphSetup) -> Result<GridFrame> {
        self.gas = p.indices_u32(Kind::Gas);
        check_neighbours(self.gas.len(), setup)?;
        let cell = cpu::cell_size(p, &self.gas, setup);
        let frame = GridFrame::of(&setup.domain, &p.pos, &self.gas, cell);
        self.grid_origin = frame.origin;
        Ok(frame)
    }

    /// The density request of the gas in `frame` (the active rows aside); the positions
    /// and masses sent kept.
    pub(super) fn density_request(
        &mut self,
        p: &Particles,
        setup: &SphSetup,
        frame: &GridFrame,
    ) -> DensityRequest {
        self.gas_pos.clear();
        self.gas_mass.clear();
        for &i in &self.gas {
            self.gas_pos.push(p.pos[i as usize]);
            self.gas_mass.push(p.mass[i as usize]);
        }
        let periodic = setup.domain.periodic.then_some(setup.domain.size);
        DensityRequest {
            grid: GridUniform::of_frame(frame, periodic, self.gas.len()),
            sph: SphUniform::new(setup),
            rows: super::member::gas_rows(p, &self.gas, self.grid_origin),
            active: None,
            diagnostics: !self.spare_diagnostics,
        }
    }

    /// Density, h, P, c and the neighbour count of every gas particle; the device then
    /// builds the reverse lists the force pass needs.
    pub(super) fn density(
        &mut self,
        link: &mut dyn Link,
        p: &mut Particles,
        setup: &SphSetup,
    ) -> Result<()> {
        let request = self.whole_request(p, setup)?;
        let out = self.density_call(link, request)?;
        self.store_whole(p, setup, &out)
    }

    /// `density` then `hydro` in one submission, sent (`sph_sent`); the results stored
    /// by `finish_sph`.
    pub(super) fn begin_sph(
        &mut self,
        link: &mut dyn Link,
        p: &Particles,
        setup: &SphSetup,
    ) -> Result<()> {
        let request = SphRequest {
            density: self.whole_request(p, setup)?,
            viscosity: ViscosityUniform::new(&setup.viscosity),
            hold_acc: self.summed_inv_g.is_some(),
        };
        self.sph_sent(link, request, Pending::Whole)
    }

    /// An SPH request sent; the device's number of its gas kept, and how its results
    /// are to be stored.
    pub(super) fn sph_sent(
        &mut self,
        link: &mut dyn Link,
        request: SphRequest,
        pending: Pending,
    ) -> Result<()> {
        match self.call(link, Request::Sph(request))? {
            ReplyBody::Sent {
                generation,
                held_acc,
            } => {
                self.generation = generation;
                self.pending = Some(pending);
                self.held_acc = if held_acc {
                    HeldAcc::OnDevice
                } else {
                    HeldAcc::No
                };
                Ok(())
            }
            _ => unreachable!("an SPH pass sent"),
        }
    }

    /// The results of the SPH pass begun last (`begin_sph`, `begin_sph_of`) collected
    /// and stored: h, density, P, c and the hydro sums of its gas. Nothing where none
    /// is pending.
    pub(super) fn finish_sph(
        &mut self,
        link: &mut dyn Link,
        p: &mut Particles,
        setup: &SphSetup,
    ) -> Result<()> {
        let Some(pending) = self.pending.take() else {
            return Ok(());
        };
        let generation = self.generation;
        // where no pair pass added them, the accelerations held come back here
        self.held_acc = HeldAcc::No;
        let collect = CollectRequest { generation };
        let (density, hydro) = match self.call(link, Request::Collect(collect))? {
            ReplyBody::Sph { density, hydro } => (density, hydro),
            _ => unreachable!("an SPH pass's results"),
        };
        match pending {
            Pending::Whole => self.store_whole(p, setup, &density)?,
            Pending::Active(is_active) => self.store_active(p, setup, &density, &is_active)?,
        }
        self.store_hydro(p, &hydro.sums());
        Ok(())
    }

    /// The density request of every gas particle.
    fn whole_request(&mut self, p: &Particles, setup: &SphSetup) -> Result<DensityRequest> {
        let clock = Instant::now();
        self.active = None;
        let grid = self.gas_grid(p, setup)?;
        let request = self.density_request(p, setup, &grid);
        self.gas_acc_uploaded = false;
        self.times.grid += clock.elapsed().as_secs_f64();
        Ok(request)
    }

    /// A whole-gas density pass's results into the gas (by row).
    fn store_whole(&mut self, p: &mut Particles, setup: &SphSetup, out: &DensityOut) -> Result<()> {
        let clock = Instant::now();
        store_density(p, &self.gas, out, setup.gamma);
        self.times.host += clock.elapsed().as_secs_f64();
        check_periodic_h(p, &self.gas, setup)
    }

    /// A density request sent; h, density and (where asked for) neighbour count of its
    /// rows, by row, or of its active rows with the row of each.
    pub(super) fn density_call(
        &mut self,
        link: &mut dyn Link,
        request: DensityRequest,
    ) -> Result<DensityOut> {
        match self.call(link, Request::Density(request))? {
            ReplyBody::Density { out, generation } => {
                self.generation = generation;
                Ok(out)
            }
            _ => unreachable!("a density reply"),
        }
    }
}

impl Device {
    /// The density pass over every member of `batch`: a new cohort.
    pub(super) fn density_batch(
        &mut self,
        batch: &[(MemberId, &DensityRequest)],
    ) -> Result<Vec<ReplyBody>> {
        let generation = self.gas_pass(batch, None, false)?;
        batch
            .iter()
            .map(|&(id, _)| self.take_gas(id, generation))
            .collect()
    }

    /// The density pass and the hydro force over every member of `batch`, in one
    /// submission sent with no wait: a new cohort, whose results each member collects.
    pub(super) fn sph_batch(
        &mut self,
        batch: &[(MemberId, &SphRequest)],
    ) -> Result<Vec<ReplyBody>> {
        let density: Vec<(MemberId, &DensityRequest)> =
            batch.iter().map(|&(id, r)| (id, &r.density)).collect();
        let viscosity: Vec<ViscosityUniform> = batch.iter().map(|(_, r)| r.viscosity).collect();
        let hold = batch.iter().all(|(_, r)| r.hold_acc);
        let generation = self.gas_pass(&density, Some(&viscosity), hold)?;
        let held_acc = self.hydro_held.is_some();
        Ok(batch
            .iter()
            .map(|_| ReplyBody::Sent {
                generation,
                held_acc,
            })
            .collect())
    }

    /// The density pass over every member of `batch` (a new cohort), sent (in flight
    /// until `take_gas`); with `viscosity` (a member's each), the hydro force of its gas
    /// (all, or the active set) after it in the same submission, its accelerations held
    /// on the device where `hold` and the pass is a whole-gas one. The cohort's number.
    fn gas_pass(
        &mut self,
        batch: &[(MemberId, &DensityRequest)],
        viscosity: Option<&[ViscosityUniform]>,
        hold: bool,
    ) -> Result<u64> {
        self.settle_gas()?;
        let (mut layout, residents, active) = density_layout(batch);
        for (m, v) in layout.members.iter_mut().zip(viscosity.unwrap_or(&[])) {
            m.viscosity = *v;
        }
        self.cohort.generation += 1;
        self.cohort.members = residents;
        self.cohort.n = layout.rows;
        let generation = self.cohort.generation;
        // what the device holds is unknown until the pass is read
        let mut held = std::mem::take(&mut self.held);
        let hydro = viscosity.is_some();
        let is_active = batch[0].1.active.is_some();
        let hold = hold && hydro && !is_active;
        self.hydro_held = hold.then(|| HeldHydro::of(generation, batch));
        let first_force = match is_active {
            false => self.density_whole_pass(batch, &layout, &held, hydro, hold)?,
            true => self.density_active_pass(batch, &layout, active, &held, hydro)?,
        };
        held.keep(&self.buffers, batch, &layout);
        let members = batch.iter().map(|(id, r)| {
            let n = r.active.as_ref().map_or(r.rows.len(), |a| a.count as usize);
            (*id, n, r.diagnostics)
        });
        self.gas_plan = Some(GasPlan {
            generation,
            members: members.collect(),
            layout,
            hydro,
            hold,
            active: is_active.then_some(active),
            first_force,
            sent_as: self.gpu.counters().submissions,
            held,
        });
        Ok(generation)
    }

    /// The batch's inputs: its members, their grids' frames and their gas by row, one
    /// member after another; and room for the grid sort, the gas in grid order, the
    /// outputs and the scan (the reverse lists themselves excepted).
    pub(super) fn upload_gas(
        up: &mut super::context::Upload,
        b: &mut super::bindings::Buffers,
        batch: &[(MemberId, &DensityRequest)],
        layout: &Layout,
        held: &HeldGas,
    ) -> Result<()> {
        let n = layout.rows as usize;
        let bytes = n as u64 * 4;
        b.batch_u.write(up, &[layout.uniform(n as u32)])?;
        b.members.write(up, &layout.members)?;
        let rows = |f: fn(&super::batch::GasRows) -> &[u8]| -> Vec<u8> {
            batch
                .iter()
                .flat_map(|(_, r)| f(&r.rows).iter().copied())
                .collect()
        };
        b.gas_pos
            .write(up, &rows(|g| bytemuck::cast_slice(&g.pos)))?;
        b.gas_vel_u
            .write(up, &rows(|g| bytemuck::cast_slice(&g.vel_u)))?;
        // the masses, h and densities where the device does not hold them already
        held.upload(up, b, batch, layout)?;
        Self::gas_grid_room(up, b, n, layout.cells as usize)?;
        // bound by the family; a hierarchical pass writes them
        b.active_flags.ensure(up.gpu, 16)?;
        b.active_rows.ensure(up.gpu, 16)?;
        b.member_h_max
            .ensure(up.gpu, 4 * layout.members.len() as u64)?;
        b.gas_out
            .ensure(up.gpu, (n * std::mem::size_of::<GasOut>()) as u64)?;
        b.gas_count.ensure(up.gpu, bytes)?;
        b.rev_count.ensure(up.gpu, bytes)?;
        // the tracer passes write each member's gas accelerations into its own part
        b.gas_acc_dudt.ensure(up.gpu, 4 * bytes)?;
        let chunks = n.div_ceil(SCAN_CHUNK as usize);
        b.rev_start.ensure(up.gpu, 4 * (n + 1 + chunks) as u64)?;
        b.rev_cursor.ensure(up.gpu, bytes)
    }

    /// Room for the sort of `n` gas rows into grids of `cells` cell-start entries in
    /// all (cell_sort.wgsl) and for the gas in grid order.
    fn gas_grid_room(
        up: &mut super::context::Upload,
        b: &mut super::bindings::Buffers,
        n: usize,
        cells: usize,
    ) -> Result<()> {
        let bytes = n as u64 * 4;
        let chunks = cells.div_ceil(SCAN_CHUNK as usize);
        // the chunk totals of the cells' prefix sum after the cell starts
        b.cell_start
            .ensure(up.gpu, 4 * (cells + 1 + chunks) as u64)?;
        b.sort_cell_count.ensure(up.gpu, 4 * cells as u64)?;
        for array in [&mut b.sort_cell_of, &mut b.sort_scattered] {
            array.ensure(up.gpu, bytes)?;
        }
        b.row_of.ensure(up.gpu, bytes)?;
        b.sorted.ensure(up.gpu, 4 * bytes)?;
        b.vel_u.ensure(up.gpu, 4 * bytes)?;
        b.state.ensure(up.gpu, 4 * bytes)
    }

    /// Density, h, P, c and the neighbour count of every member's gas; then the reverse
    /// lists the force pass needs (counted, scanned into offsets, filled, sorted), and
    /// with `hydro` the force pass itself, in the same submission, sent: `rev` keeps the
    /// size earlier steps needed (with headroom), and only where the scan's total
    /// exceeds it is it grown and filled again when the results are read
    /// (`sph_results.rs`). The first of the force's ranges among those read; with
    /// `hold` the accelerations are not among them.
    fn density_whole_pass(
        &mut self,
        batch: &[(MemberId, &DensityRequest)],
        layout: &Layout,
        held: &HeldGas,
        hydro: bool,
        hold: bool,
    ) -> Result<usize> {
        let n = layout.rows as usize;
        let bytes = n as u64 * 4;
        let scan = scan_steps(n);
        let diagnostics = batch.iter().any(|(_, r)| r.diagnostics);
        let mut reads = density_reads(n, n, diagnostics);
        let first_force = reads.len();
        let force_steps = match hydro {
            true => vec![("hydro_forces", n)],
            false => Vec::new(),
        };
        if hydro {
            reads.extend(hydro_reads(n, diagnostics, hold));
        }
        let density_steps = sorted_then(
            layout,
            &[
                ("density", n),
                ("rev_count_pass", n),
                scan[0],
                scan[1],
                scan[2],
                ("rev_fill_pass", n),
                ("rev_sort", n),
            ],
        );
        self.send(
            Pass {
                // the gas by row and its grids' frames
                upload_group: Some("neighbour grid"),
                clears: &[
                    (|b| &b.sort_cell_count, 4 * layout.cells as u64),
                    (|b| &b.rev_count, bytes),
                    (|b| &b.rev_cursor, bytes),
                ],
                segments: &[density_segment(&density_steps), force_segment(&force_steps)],
                // rev_start[n]: the length of all lists together
                reads: &reads,
            },
            |up, b| {
                Self::upload_gas(up, b, batch, layout, held)?;
                if hydro {
                    hydro_room(up, b, n)?;
                }
                b.rev.ensure(up.gpu, 4)
            },
        )?;
        Ok(first_force)
    }
}

/// The density pass's kernels, `steps`.
pub(super) fn density_segment<'a>(steps: &'a [(&'static str, usize)]) -> Segment<'a> {
    Segment {
        family: |f| &f.density,
        steps,
        timed: Timed {
            phase: |t| &mut t.density,
            kind: |k| &mut k.density,
        },
    }
}

/// A density pass's steps: the sort of the batch's gas into its grids (cell_sort.wgsl),
/// then `steps`.
pub(super) fn sorted_then(
    layout: &Layout,
    steps: &[(&'static str, usize)],
) -> Vec<(&'static str, usize)> {
    let sort = cell_sort_steps(layout.rows as usize, layout.cells as usize);
    sort.into_iter().chain(steps.iter().copied()).collect()
}

/// A density batch's members one after another (their rows, grids and cells), where
/// each one's gas will lie, and the active rows of all together.
fn density_layout(batch: &[(MemberId, &DensityRequest)]) -> (Layout, Vec<Resident>, u32) {
    let mut layout = Layout::default();
    let mut residents = Vec::with_capacity(batch.len());
    let (mut first_cell, mut active_first, mut first_word) = (0u32, 0u32, 0u32);
    for &(member, r) in batch {
        let (first, n) = (layout.rows, r.rows.len() as u32);
        layout.push(n as usize, |m| {
            m.grid = r.grid;
            m.sph = r.sph;
            m.first = first;
            m.first_cell = first_cell;
            // its first word of the active rows' bits
            m.first_extra = first_word;
        });
        first_word += r.active.as_ref().map_or(0, |a| a.flags.len() as u32);
        let active = r.active.as_ref().map_or(0, |a| a.count);
        residents.push(Resident {
            member,
            first,
            n,
            first_cell,
            grid: r.grid,
            active_first,
            active,
        });
        first_cell += r.grid.cell_starts();
        active_first += active;
    }
    layout.cells = first_cell;
    (layout, residents, active_first)
}
