//! The SPH passes on the device: the gas's neighbour grid (built on the host), density
//! and h with the reverse neighbour lists (sph/density.wgsl), and the hydro force
//! (sph/force.wgsl).

use super::bindings::Buffers;
use super::context::Upload;
use super::layout::{Body, GridUniform, HydroForce, SphState, SphUniform, VelU, ViscosityUniform};
use super::{rows, GpuBackend, Pass, Range, MAX_NEIGHBOURS, SCAN_CHUNK};
use crate::backend::{cpu, SphSetup};
use crate::neighbours::CellGrid;
use crate::particles::{Kind, Particles};
use crate::sph::HydroSum;
use crate::{Error, Result};
use glam::DVec3;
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

/// Positions and masses, velocities and u, and the previous h of the gas in grid order.
pub(super) fn gas_rows(
    p: &Particles,
    gas_sorted: &[u32],
    origin: DVec3,
) -> (Vec<Body>, Vec<VelU>, Vec<f32>) {
    let sorted = gas_sorted
        .iter()
        .map(|&i| Body::new(p.pos[i as usize], origin, p.mass[i as usize]))
        .collect();
    let vel_u = gas_sorted
        .iter()
        .map(|&i| VelU::new(p.vel[i as usize], p.u[i as usize]))
        .collect();
    let h_old = gas_sorted.iter().map(|&i| p.h[i as usize] as f32).collect();
    (sorted, vel_u, h_old)
}

/// The gas's rows in grid order (`gas_rows`).
pub(super) type GasRows = (Vec<Body>, Vec<VelU>, Vec<f32>);

/// A density pass's inputs: the gas's grid, the rule and the gas's `rows`; and room for
/// its outputs and the scan (the reverse lists themselves excepted).
pub(super) fn upload_gas(
    up: &mut Upload,
    b: &mut Buffers,
    al: &mut u64,
    setup: &SphSetup,
    grid: &CellGrid,
    rows: &GasRows,
) -> Result<()> {
    let n = rows.0.len();
    let bytes = n as u64 * 4;
    b.grid_u.write(up, &[GridUniform::new(grid)], al)?;
    b.sph_u.write(up, &[SphUniform::new(setup)], al)?;
    b.cell_start.write(up, grid.cell_start(), al)?;
    b.sorted.write(up, &rows.0, al)?;
    b.vel_u.write(up, &rows.1, al)?;
    b.h_old.write(up, &rows.2, al)?;
    b.state.ensure(up.gpu, 4 * bytes, al)?;
    b.n_nb.ensure(up.gpu, bytes, al)?;
    b.rev_count.ensure(up.gpu, bytes, al)?;
    let chunks = n.div_ceil(SCAN_CHUNK as usize);
    b.rev_start
        .ensure(up.gpu, 4 * (n + 1 + chunks) as u64, al)?;
    b.rev_cursor.ensure(up.gpu, bytes, al)
}

/// The prefix sum of rev_count into rev_start over `n` counts (density.wgsl).
pub(super) fn scan_steps(n: usize) -> [(&'static str, usize); 3] {
    let chunks = n.div_ceil(SCAN_CHUNK as usize);
    [
        ("rev_scan_chunks", chunks),
        ("rev_scan_totals", 1),
        ("rev_scan_offsets", chunks),
    ]
}

/// What a density pass over `n` gas particles reads back: the state, the neighbour
/// counts and rev_start[n], the scan's total.
pub(super) fn density_reads(n: usize) -> [Range; 3] {
    let bytes = n as u64 * 4;
    [
        (|b| &b.state, 0, 4 * bytes),
        (|b| &b.n_nb, 0, bytes),
        (|b| &b.rev_start, bytes, 4),
    ]
}

/// The density pass's results into the gas particles.
fn store_state(p: &mut Particles, gas_sorted: &[u32], state: &[SphState], n_nb: &[u32]) {
    for ((&i, s), &count) in gas_sorted.iter().zip(state).zip(n_nb) {
        let i = i as usize;
        p.h[i] = s.h as f64;
        p.density[i] = s.density as f64;
        p.pressure[i] = s.pressure as f64;
        p.sound_speed[i] = s.sound_speed as f64;
        p.n_neighbours[i] = count;
    }
}

impl GpuBackend {
    /// The neighbour grid of the gas: sets the device's order and origin.
    pub(super) fn gas_grid(&mut self, p: &Particles, setup: &SphSetup) -> Result<CellGrid> {
        let gas: Vec<u32> = (0..p.len() as u32)
            .filter(|&i| p.kind[i as usize] == Kind::Gas)
            .collect();
        check_neighbours(gas.len(), setup)?;
        let cell = cpu::cell_size(p, &gas, setup);
        let gas_pos: Vec<DVec3> = gas.iter().map(|&i| p.pos[i as usize]).collect();
        let slots: Vec<u32> = (0..gas.len() as u32).collect();
        let grid = CellGrid::build(&setup.domain, &gas_pos, &slots, cell);
        self.grid_origin = grid.origin();
        self.gas_sorted = grid.members().iter().map(|&k| gas[k as usize]).collect();
        Ok(grid)
    }

    /// Density, h, P, c and the neighbour count of every gas particle; then the reverse
    /// lists the force pass needs (counted, scanned into offsets, filled, sorted).
    pub(super) fn density_pass(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()> {
        let clock = Instant::now();
        self.active = None;
        let grid = self.gas_grid(p, setup)?;
        let (sorted, vel_u, h_old) = gas_rows(p, &self.gas_sorted, self.grid_origin);
        self.gas_acc_uploaded = false;
        self.times.grid += clock.elapsed().as_secs_f64();

        let n = self.gas_sorted.len();
        let bytes = n as u64 * 4;
        let scan = scan_steps(n);
        let out = self.pass(
            Pass {
                family: |f| &f.density,
                // the gas's grid and the gas in grid order
                upload_group: Some("neighbour grid"),
                clears: &[(|b| &b.rev_count, bytes)],
                steps: &[
                    ("density", n),
                    ("rev_count_pass", n),
                    scan[0],
                    scan[1],
                    scan[2],
                ],
                // rev_start[n]: the length of all lists together
                reads: &density_reads(n),
                phase: |t| &mut t.density,
            },
            |up, b, al| {
                upload_gas(up, b, al, setup, &grid, &(sorted, vel_u, h_old))?;
                b.rev.ensure(up.gpu, 4, al)
            },
        )?;

        let clock = Instant::now();
        store_state(p, &self.gas_sorted, &rows(&out[0]), &rows(&out[1]));
        let total: u32 = rows(&out[2])[0];
        self.times.host += clock.elapsed().as_secs_f64();
        check_periodic_h(p, &self.gas_sorted, setup)?;

        self.pass(
            Pass {
                family: |f| &f.density,
                upload_group: None,
                clears: &[(|b| &b.rev_cursor, bytes)],
                steps: &[("rev_fill_pass", n), ("rev_sort", n)],
                reads: &[],
                phase: |t| &mut t.density,
            },
            |up, b, al| b.rev.ensure(up.gpu, total as u64 * 4, al),
        )?;
        Ok(())
    }

    /// acc_hydro, acc_visc, du/dt and mu_max of every gas particle from the state the last
    /// density pass left, with the viscosity of `setup`.
    pub(super) fn hydro_pass(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()> {
        if self.active.is_some() {
            // the reverse-list buffers hold the active set of density_of
            return Err(Error::Invalid(
                "hydro_forces after density_of: the whole-gas force needs the whole-gas density pass".into(),
            ));
        }
        let sums = self.force_pass(setup, "hydro_forces", self.gas_sorted.len(), None)?;
        let clock = Instant::now();
        HydroSum::store_all(p, self.gas_sorted.iter().map(|&i| i as usize).zip(sums));
        self.times.host += clock.elapsed().as_secs_f64();
        Ok(())
    }

    /// The force kernel `entry` over `n` threads with the viscosity of `setup` (and, for
    /// the active set, the grid uniform `grid` with its h_max); the sums per thread.
    pub(super) fn force_pass(
        &mut self,
        setup: &SphSetup,
        entry: &'static str,
        n: usize,
        grid: Option<GridUniform>,
    ) -> Result<Vec<HydroSum>> {
        let bytes = (n * std::mem::size_of::<HydroForce>()) as u64;
        let viscosity = ViscosityUniform::new(&setup.viscosity);
        let out = self.pass(
            Pass {
                family: |f| &f.hydro,
                upload_group: None,
                clears: &[],
                steps: &[(entry, n)],
                reads: &[(|b| &b.hydro_force, 0, bytes)],
                phase: |t| &mut t.forces,
            },
            |up, b, al| {
                if let Some(grid) = grid {
                    b.grid_u.write(up, &[grid], al)?;
                }
                b.viscosity_u.write(up, &[viscosity], al)?;
                b.hydro_force.ensure(up.gpu, bytes, al)
            },
        )?;
        let force: Vec<HydroForce> = rows(&out[0]);
        Ok(force.iter().map(HydroForce::sum).collect())
    }
}
