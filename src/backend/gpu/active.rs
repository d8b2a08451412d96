//! The active-set passes of a hierarchical step on the device (the contracts of
//! `Backend::density_of`, `hydro_forces_of` and `tracers_of`). The host flags the active
//! gas per grid slot; the device compacts the flags into a list of active slots by the
//! reverse-list prefix sum (sph/density.wgsl), then finds h and density of the active gas,
//! P and c of all of it, and the hydro force of the active gas over every pair within
//! 2 max(h_i, h_j) (sph/force.wgsl). The tracer pass takes the active tracers' rows.

use super::layout::{GridUniform, SphState};
use super::sph::{check_periodic_h, density_reads, gas_rows, scan_steps, upload_gas};
use super::{rows, GpuBackend, Pass};
use crate::backend::SphSetup;
use crate::particles::Particles;
use crate::sph::HydroSum;
use crate::{Error, Result};
use std::time::Instant;

/// What the last `density_of` left on the device.
pub(super) struct ActiveSet {
    /// The active gas in grid order (the order of the device's list of active slots).
    gas: Vec<u32>,
    /// The gas grid, with `h_max` of the gas after the pass.
    grid: GridUniform,
}

/// The density pass's rows of the gas in grid order: h and density as they stand (P and
/// c are the device's to set).
fn state_rows(p: &Particles, gas_sorted: &[u32]) -> Vec<SphState> {
    gas_sorted
        .iter()
        .map(|&i| SphState {
            h: p.h[i as usize] as f32,
            density: p.density[i as usize] as f32,
            pressure: 0.0,
            sound_speed: 0.0,
        })
        .collect()
}

impl GpuBackend {
    /// h, density and the neighbour count of the `active` gas; P and c of all the gas.
    pub(super) fn density_of_pass(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        active: &[u32],
    ) -> Result<()> {
        let clock = Instant::now();
        self.active = None;
        let grid = self.gas_grid(p, setup)?;
        let gas_rows = gas_rows(p, &self.gas_sorted, self.grid_origin);
        let state = state_rows(p, &self.gas_sorted);
        let mut is_active = vec![false; p.len()];
        active.iter().for_each(|&i| is_active[i as usize] = true);
        let flags: Vec<u32> = self
            .gas_sorted
            .iter()
            .map(|&i| is_active[i as usize] as u32)
            .collect();
        let gas: Vec<u32> = self
            .gas_sorted
            .iter()
            .copied()
            .filter(|&i| is_active[i as usize])
            .collect();
        if gas.len() != active.len() {
            return Err(Error::Invalid(
                "density_of takes distinct gas particles".into(),
            ));
        }
        self.gas_acc_uploaded = false;
        self.times.grid += clock.elapsed().as_secs_f64();

        let n = self.gas_sorted.len();
        let scan = scan_steps(n);
        let grid_u = GridUniform::new(&grid);
        let out = self.pass(
            Pass {
                family: |f| &f.density,
                upload_group: Some("neighbour grid"),
                clears: &[],
                steps: &[
                    scan[0],
                    scan[1],
                    scan[2],
                    ("compact_active", n),
                    ("density_active", gas.len()),
                    ("eos_all", n),
                ],
                // rev_start[n]: how many are active
                reads: &density_reads(n),
                phase: |t| &mut t.density,
            },
            |up, b, al| {
                upload_gas(up, b, al, setup, &grid, &gas_rows)?;
                b.state.write(up, &state, al)?;
                b.rev_count.write(up, &flags, al)?;
                b.rev.ensure(up.gpu, 4 * gas.len() as u64, al)
            },
        )?;

        let clock = Instant::now();
        let counted: u32 = rows(&out[2])[0];
        assert_eq!(counted as usize, gas.len(), "the device's active count");
        let (state, n_nb): (Vec<SphState>, Vec<u32>) = (rows(&out[0]), rows(&out[1]));
        let mut h_max = 0.0f32;
        for ((&i, s), &count) in self.gas_sorted.iter().zip(&state).zip(&n_nb) {
            let i = i as usize;
            if is_active[i] {
                p.h[i] = s.h as f64;
                p.density[i] = s.density as f64;
                p.n_neighbours[i] = count;
            }
            h_max = h_max.max(s.h);
            p.pressure[i] = s.pressure as f64;
            p.sound_speed[i] = s.sound_speed as f64;
        }
        self.times.host += clock.elapsed().as_secs_f64();
        check_periodic_h(p, &gas, setup)?;
        let grid = GridUniform { h_max, ..grid_u };
        self.active = Some(ActiveSet { gas, grid });
        Ok(())
    }

    /// acc_hydro, acc_visc, du/dt and mu_max of the `active` gas (the set of the last
    /// `density_of`), over every gas particle within 2 max(h_i, h_j).
    pub(super) fn hydro_forces_of_pass(
        &mut self,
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
        let grid = set.grid;
        let sums = self.force_pass(setup, "hydro_forces_active", active.len(), Some(grid))?;
        let clock = Instant::now();
        let gas = &self.active.as_ref().expect("set above").gas;
        HydroSum::store(p, gas.iter().map(|&i| i as usize).zip(sums));
        self.times.host += clock.elapsed().as_secs_f64();
        Ok(())
    }
}
