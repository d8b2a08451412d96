//! The SPH passes on the device: the gas's neighbour grid (built on the host), density
//! and h with the reverse neighbour lists (sph/density.wgsl), and the hydro force
//! (sph/force.wgsl). The member's half builds the grid and the rows and stores the
//! results; the device's half runs the kernels over every member of a batch.

use super::batch::{
    shifted, split, DensityRequest, HydroRequest, Layout, MemberId, ReplyBody, Resident,
};
use super::layout::{GasOut, GridUniform, HydroForce, SphUniform, ViscosityUniform};
use super::member::MemberHost;
use super::pipelines::scan_steps;
use super::{rows, Device, Link, Pass, Range, MAX_NEIGHBOURS, SCAN_CHUNK};
use crate::backend::{cpu, SphSetup};
use crate::neighbours::CellGrid;
use crate::particles::{Kind, Particles};
use crate::sph::{eos, HydroSum};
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
pub(super) fn check_periodic_h(p: &Particles, gas_sorted: &[u32], setup: &SphSetup) -> Result<()> {
    if !setup.domain.periodic {
        return Ok(());
    }
    let limit = 0.25 * setup.domain.size.min_element();
    if let Some(&i) = gas_sorted.iter().find(|&&i| p.h[i as usize] > limit) {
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

/// What a density pass sends back (a batch's rows, or one member's part): h and
/// density, and the neighbour counts where they were asked for.
pub(super) type DensityOut = (Vec<GasOut>, Option<Vec<u32>>);

/// The density pass's h, density and neighbour count (0 where it was not sent back)
/// into the gas particles `gas`; P and c from the density and u, as the device formed
/// its own.
pub(super) fn store_density(
    p: &mut Particles,
    gas: &[u32],
    (out, counts): &DensityOut,
    gamma: f64,
) {
    for (k, (&i, o)) in gas.iter().zip(out).enumerate() {
        let i = i as usize;
        p.h[i] = o.h as f64;
        p.density[i] = o.density as f64;
        p.n_neighbours[i] = counts.as_ref().map_or(0, |c| c[k]);
        eos::set_pressure_and_sound_speed(p, i, gamma);
    }
}

impl MemberHost {
    /// The neighbour grid of the gas: sets the device's order and origin.
    pub(super) fn gas_grid(&mut self, p: &Particles, setup: &SphSetup) -> Result<CellGrid> {
        let gas: Vec<u32> = (0..p.len() as u32)
            .filter(|&i| p.kind[i as usize] == Kind::Gas)
            .collect();
        check_neighbours(gas.len(), setup)?;
        let cell = cpu::cell_size(p, &gas, setup);
        let gas_pos: Vec<glam::DVec3> = gas.iter().map(|&i| p.pos[i as usize]).collect();
        let slots: Vec<u32> = (0..gas.len() as u32).collect();
        let grid = CellGrid::build(&setup.domain, &gas_pos, &slots, cell);
        self.grid_origin = grid.origin();
        self.gas_sorted = grid.members().iter().map(|&k| gas[k as usize]).collect();
        Ok(grid)
    }

    /// The density request of the gas on `grid` (the active rows aside); the positions
    /// and masses sent kept.
    pub(super) fn density_request(
        &mut self,
        p: &Particles,
        setup: &SphSetup,
        grid: &CellGrid,
    ) -> DensityRequest {
        self.gas_pos.clear();
        self.gas_mass.clear();
        for &i in &self.gas_sorted {
            self.gas_pos.push(p.pos[i as usize]);
            self.gas_mass.push(p.mass[i as usize]);
        }
        DensityRequest {
            grid: GridUniform::new(grid),
            sph: SphUniform::new(setup),
            cell_start: grid.cell_start().to_vec(),
            rows: super::member::gas_rows(p, &self.gas_sorted, self.grid_origin),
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
        let clock = Instant::now();
        self.active = None;
        let grid = self.gas_grid(p, setup)?;
        let request = self.density_request(p, setup, &grid);
        self.gas_acc_uploaded = false;
        self.times.grid += clock.elapsed().as_secs_f64();

        let out = self.density_call(link, request)?;
        let clock = Instant::now();
        store_density(p, &self.gas_sorted, &out, setup.gamma);
        self.times.host += clock.elapsed().as_secs_f64();
        check_periodic_h(p, &self.gas_sorted, setup)
    }

    /// A density request sent; h, density and (where asked for) neighbour count of its
    /// rows (its active rows, for an active set) in grid order.
    pub(super) fn density_call(
        &mut self,
        link: &mut dyn Link,
        request: DensityRequest,
    ) -> Result<DensityOut> {
        match self.call(link, super::batch::Request::Density(request))? {
            ReplyBody::Density {
                out,
                counts,
                generation,
            } => {
                self.generation = generation;
                Ok((out, counts))
            }
            _ => unreachable!("a density reply"),
        }
    }

    /// acc_hydro, acc_visc, du/dt and mu_max of every gas particle from the state the last
    /// density pass left, with the viscosity of `setup`.
    pub(super) fn hydro(
        &mut self,
        link: &mut dyn Link,
        p: &mut Particles,
        setup: &SphSetup,
    ) -> Result<()> {
        if self.active.is_some() {
            // the reverse-list buffers hold the active set of density_of
            return Err(Error::Invalid(
                "hydro_forces after density_of: the whole-gas force needs the whole-gas density pass".into(),
            ));
        }
        let sums = self.force_call(link, setup, None)?;
        let clock = Instant::now();
        HydroSum::store_all(p, self.gas_sorted.iter().map(|&i| i as usize).zip(sums));
        self.times.host += clock.elapsed().as_secs_f64();
        Ok(())
    }

    /// The force pass with the viscosity of `setup` (for the active set, its h_max and
    /// count); the sums per thread.
    pub(super) fn force_call(
        &mut self,
        link: &mut dyn Link,
        setup: &SphSetup,
        active: Option<(f32, u32)>,
    ) -> Result<Vec<HydroSum>> {
        let request = HydroRequest {
            generation: self.generation,
            viscosity: ViscosityUniform::new(&setup.viscosity),
            active,
            diagnostics: !self.spare_diagnostics,
        };
        match self.call(link, super::batch::Request::Hydro(request))? {
            ReplyBody::Hydro {
                force,
                mu_max,
                visc,
            } => Ok((0..force.len())
                .map(|k| force[k].sum(mu_max[k], visc.as_ref().map(|v| v[k])))
                .collect()),
            _ => unreachable!("a hydro reply"),
        }
    }
}

impl Device {
    /// The density pass over every member of `batch`: a new cohort.
    pub(super) fn density_batch(
        &mut self,
        batch: &[(MemberId, &DensityRequest)],
    ) -> Result<Vec<ReplyBody>> {
        let mut layout = Layout::default();
        let mut residents = Vec::with_capacity(batch.len());
        let (mut first_cell, mut active_first) = (0u32, 0u32);
        for &(member, r) in batch {
            let (first, n) = (layout.rows, r.rows.0.len() as u32);
            layout.push(n as usize, |m| {
                m.grid = r.grid;
                m.sph = r.sph;
                m.first = first;
                m.first_cell = first_cell;
            });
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
            first_cell += r.cell_start.len() as u32;
            active_first += active;
        }
        self.cohort.generation += 1;
        self.cohort.members = residents;
        self.cohort.n = layout.rows;
        let generation = self.cohort.generation;
        let (out, counts) = if batch[0].1.active.is_some() {
            self.density_active_pass(batch, &layout, active_first)?
        } else {
            self.density_whole_pass(batch, &layout)?
        };
        let rows = batch.iter().map(|(_, r)| match &r.active {
            Some(a) => a.count as usize,
            None => r.rows.0.len(),
        });
        let rows: Vec<usize> = rows.collect();
        let mut counts = counts.map(|c| split(&c, rows.iter().copied()).into_iter());
        Ok(split(&out, rows.iter().copied())
            .into_iter()
            .zip(batch)
            .map(|(out, (_, r))| {
                let part = counts.as_mut().and_then(|c| c.next());
                ReplyBody::Density {
                    out,
                    counts: part.filter(|_| r.diagnostics),
                    generation,
                }
            })
            .collect())
    }

    /// The batch's inputs: its members, their grids and their gas in grid order, one
    /// member after another; and room for the outputs and the scan (the reverse lists
    /// themselves excepted).
    pub(super) fn upload_gas(
        up: &mut super::context::Upload,
        b: &mut super::bindings::Buffers,
        batch: &[(MemberId, &DensityRequest)],
        layout: &Layout,
    ) -> Result<()> {
        let n = layout.rows as usize;
        let bytes = n as u64 * 4;
        let cells: Vec<u32> = batch
            .iter()
            .zip(&layout.members)
            .flat_map(|((_, r), m)| shifted(&r.cell_start, m.first))
            .collect();
        let gather = |f: fn(&DensityRequest) -> &[u8]| -> Vec<u8> {
            batch
                .iter()
                .flat_map(|(_, r)| f(r).iter().copied())
                .collect()
        };
        b.batch_u.write(up, &[layout.uniform(n as u32)])?;
        b.members.write(up, &layout.members)?;
        b.cell_start.write(up, &cells)?;
        b.sorted
            .write(up, &gather(|r| bytemuck::cast_slice(&r.rows.0)))?;
        b.vel_u
            .write(up, &gather(|r| bytemuck::cast_slice(&r.rows.1)))?;
        b.h_old
            .write(up, &gather(|r| bytemuck::cast_slice(&r.rows.2)))?;
        b.state.ensure(up.gpu, 4 * bytes)?;
        // bound by the family; a hierarchical pass writes it
        b.rho_old.ensure(up.gpu, 16)?;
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

    /// Density, h, P, c and the neighbour count of every member's gas; then the reverse
    /// lists the force pass needs (counted, scanned into offsets, filled, sorted), in
    /// the same submission: `rev` keeps the size earlier steps needed (with headroom),
    /// and only where the scan's total exceeds it is it grown and filled again.
    fn density_whole_pass(
        &mut self,
        batch: &[(MemberId, &DensityRequest)],
        layout: &Layout,
    ) -> Result<DensityOut> {
        let n = layout.rows as usize;
        let bytes = n as u64 * 4;
        let scan = scan_steps(n);
        let reads = density_reads(n, n, batch.iter().any(|(_, r)| r.diagnostics));
        let out = self.pass(
            Pass {
                family: |f| &f.density,
                // the gas's grid and the gas in grid order
                upload_group: Some("neighbour grid"),
                clears: &[(|b| &b.rev_count, bytes), (|b| &b.rev_cursor, bytes)],
                steps: &[
                    ("density", n),
                    ("rev_count_pass", n),
                    scan[0],
                    scan[1],
                    scan[2],
                    ("rev_fill_pass", n),
                    ("rev_sort", n),
                ],
                // rev_start[n]: the length of all lists together
                reads: &reads,
                phase: |t| &mut t.density,
                kind: |k| &mut k.density,
            },
            |up, b| {
                Self::upload_gas(up, b, batch, layout)?;
                b.rev.ensure(up.gpu, 4)
            },
        )?;
        let total = rows::<u32>(&out[1])[0] as u64 * 4;
        if total > self.buffers.rev.capacity() {
            self.pass(
                Pass {
                    family: |f| &f.density,
                    upload_group: None,
                    clears: &[(|b| &b.rev_cursor, bytes)],
                    steps: &[("rev_fill_pass", n), ("rev_sort", n)],
                    reads: &[],
                    phase: |t| &mut t.density,
                    kind: |k| &mut k.density,
                },
                |up, b| b.rev.ensure(up.gpu, total),
            )?;
        }
        Ok((rows(&out[0]), out.get(2).map(|c| rows(c))))
    }

    /// The hydro force of every member of `batch` over the gas of the cohort.
    pub(super) fn hydro_batch(
        &mut self,
        batch: &[(MemberId, &HydroRequest)],
    ) -> Result<Vec<ReplyBody>> {
        let mut layout = Layout::default();
        let mut counts = Vec::with_capacity(batch.len());
        for &(member, r) in batch {
            let res = self.cohort.find(member, r.generation)?;
            let rows = match r.active {
                Some((_, count)) if count != res.active => {
                    return Err(Error::Invalid(
                        "hydro_forces_of takes the active set of the last density_of".into(),
                    ))
                }
                Some((_, count)) => count,
                None => res.n,
            };
            counts.push(rows as usize);
            layout.push(rows as usize, |m| {
                m.grid = res.grid;
                m.grid.h_max = r.active.map_or(0.0, |a| a.0);
                m.viscosity = r.viscosity;
                m.first = res.first;
                m.first_cell = res.first_cell;
                m.first_extra = res.active_first;
            });
        }
        let entry = if batch[0].1.active.is_some() {
            "hydro_forces_active"
        } else {
            "hydro_forces"
        };
        let n = layout.rows as usize;
        let bytes = (n * std::mem::size_of::<HydroForce>()) as u64;
        let (scalars, visc) = (n as u64 * 4, n as u64 * 16);
        let mut reads: Vec<Range> = vec![
            (|b| &b.hydro_force, 0, bytes),
            (|b| &b.hydro_mu_max, 0, scalars),
        ];
        if batch.iter().any(|(_, r)| r.diagnostics) {
            reads.push((|b| &b.hydro_visc, 0, visc));
        }
        let gas = self.cohort.n;
        let out = self.pass(
            Pass {
                family: |f| &f.hydro,
                upload_group: None,
                clears: &[],
                steps: &[(entry, n)],
                reads: &reads,
                phase: |t| &mut t.forces,
                kind: |k| &mut k.hydro,
            },
            |up, b| {
                b.batch_u.write(up, &[layout.uniform(gas)])?;
                b.members.write(up, &layout.members)?;
                b.hydro_force.ensure(up.gpu, bytes)?;
                b.hydro_mu_max.ensure(up.gpu, scalars)?;
                b.hydro_visc.ensure(up.gpu, visc)
            },
        )?;
        Ok(hydro_replies(&out, &counts, batch))
    }
}

/// Each member's part of a hydro pass's read-back (`out`: forces, max(-mu_ij) and,
/// where any member asked, the viscous parts), the viscous part to those who asked.
fn hydro_replies(
    out: &[Vec<u8>],
    counts: &[usize],
    batch: &[(MemberId, &HydroRequest)],
) -> Vec<ReplyBody> {
    let force = split(&rows::<HydroForce>(&out[0]), counts.iter().copied());
    let mu_max = split(&rows::<f32>(&out[1]), counts.iter().copied());
    let mut visc = out
        .get(2)
        .map(|v| split(&rows::<[f32; 4]>(v), counts.iter().copied()).into_iter());
    force
        .into_iter()
        .zip(mu_max)
        .zip(batch)
        .map(|((force, mu_max), (_, r))| {
            let part = visc.as_mut().and_then(|v| v.next());
            ReplyBody::Hydro {
                force,
                mu_max,
                visc: part.filter(|_| r.diagnostics),
            }
        })
        .collect()
}
