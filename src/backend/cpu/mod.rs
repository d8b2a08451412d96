//! The CPU backend: it drives the SPH sums of src/sph and src/tracers over the neighbour
//! pairs (src/backend/cpu/pairs.rs), parallel over particles with rayon, and the mesh and
//! pair-gravity sums of src/gravity. Each particle's sum runs over its neighbours in a
//! fixed order, so results do not depend on the thread count.

mod pairs;

use super::{Backend, BackendTimes, MeshOps, SphSetup, TracerFields, TracerSample};
use crate::gravity::mesh::{self, Assignment, MeshGeometry};
use crate::gravity::pp::{self, PpKernel};
use crate::gravity::PairTargets;
use crate::neighbours::rows::NeighbourRows;
use crate::neighbours::smoothing_tree::SmoothingTree;
use crate::neighbours::CellGrid;
use crate::particles::{Kind, Particles};
use crate::sph::kernel::SUPPORT;
use crate::sph::smoothing_length::Search;
use crate::sph::{density_at, eos, hydro_pair, HydroSum, SphParticle, Viscosity};
use crate::{Error, Result};
use glam::DVec3;
use pairs::{NeighbourLists, Pair, PairSet};
use rayon::prelude::*;
use std::time::Instant;

#[derive(Default)]
pub struct CpuBackend {
    gas: Vec<u32>,
    /// The density pass's gather lists and their transpose, for the hydro pass.
    lists: NeighbourLists,
    /// The gas tree of the last active-set density pass, for its hydro pass.
    tree: Option<SmoothingTree>,
    /// The neighbours of each particle of the last active-set hydro pass, in its order.
    active_neighbours: NeighbourRows,
    /// Each gas particle's state for the active-set hydro pass, in tree order (kept, so a
    /// tick refills it rather than allocating it).
    slot_state: Vec<SphParticle>,
    /// The gas grid of the last density pass and its search limits, for the tracers.
    grid: Option<CellGrid>,
    start_radius: f64,
    max_radius: f64,
    times: BackendTimes,
}

impl CpuBackend {
    pub fn new() -> Self {
        Self::default()
    }
}

/// Initial cell size: about four gas particles per cell for the bounding volume, or the
/// median smoothing length once there is one.
pub(crate) fn cell_size(p: &Particles, gas: &[u32], setup: &SphSetup) -> f64 {
    let mut hs: Vec<f64> = gas
        .iter()
        .map(|&i| p.h[i as usize])
        .filter(|&h| h > 0.0)
        .collect();
    if hs.len() == gas.len() && !hs.is_empty() {
        let mid = hs.len() / 2;
        let (_, m, _) = hs.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
        return *m;
    }
    let volume = if setup.domain.periodic {
        setup.domain.size.x * setup.domain.size.y * setup.domain.size.z
    } else {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for &i in gas {
            lo = lo.min(p.pos[i as usize]);
            hi = hi.max(p.pos[i as usize]);
        }
        ((hi - lo).max(DVec3::splat(1e-12))).element_product()
    };
    (4.0 * volume / gas.len().max(1) as f64).cbrt()
}

/// `f()`, its wall time added to `seconds`.
fn timed<T>(seconds: &mut f64, f: impl FnOnce() -> T) -> T {
    let clock = Instant::now();
    let out = f();
    *seconds += clock.elapsed().as_secs_f64();
    out
}

/// The (m_j, r_ij) of a gather list (r^2, j), the terms of the density sum.
fn gather_terms<'a>(
    mass: &'a [f64],
    gather: &'a [(f64, u32)],
) -> impl Iterator<Item = (f64, f64)> + 'a {
    gather.iter().map(|&(r2, j)| (mass[j as usize], r2.sqrt()))
}

/// The density pass's results for `targets`: h, density, neighbour count, P and c.
fn store_density(
    p: &mut Particles,
    setup: &SphSetup,
    targets: &[u32],
    state: &[(f64, f64)],
    counts: impl Iterator<Item = u32>,
) {
    for ((&i, &(h, rho)), count) in targets.iter().zip(state).zip(counts) {
        let i = i as usize;
        p.h[i] = h;
        p.density[i] = rho;
        p.n_neighbours[i] = count;
        eos::set_pressure_and_sound_speed(p, i, setup.gamma);
    }
}

/// The hydro force on `si` (thesis eq. 2.1 with the viscosity) summed over its pairs.
fn hydro_sum(p: &Particles, si: &SphParticle, pairs: impl PairSet, visc: &Viscosity) -> HydroSum {
    let mut sum = HydroSum::default();
    pairs.for_each(|Pair { j, dx, r2 }| {
        sum.add(hydro_pair(si, &SphParticle::of(p, j), dx, r2, visc));
    });
    sum
}

/// Tracer t's sample from its h and gather set (r^2, j): the gas density over the gather
/// set, then over the symmetric pairs on `grid` the interpolated gas fields and, with
/// `visc` (an active tracer, viscosity scaled by q_ij), the SPH force.
fn sample_tracer(
    p: &Particles,
    t: usize,
    h: f64,
    gather: &[(f64, u32)],
    grid: &CellGrid,
    gamma: f64,
    visc: Option<&Viscosity>,
) -> TracerSample {
    let density = density_at(h, gather_terms(&p.mass, gather));
    let mut s = TracerSample::new(h, gather.len() as u32, density, gamma, p.u[t]);
    let pairs = pairs::pairs_at(grid, p.pos[t], h, &p.h);
    pairs[..].for_each(|Pair { j, r2, .. }| s.interpolate(p, j, r2.sqrt()));
    if let Some(visc) = visc {
        let st = s.as_particle(p.mass[t], p.vel[t]);
        s.set_force(hydro_sum(p, &st, &pairs[..], visc));
    }
    s
}

impl Backend for CpuBackend {
    fn name(&self) -> String {
        format!("cpu ({} threads)", rayon::current_num_threads())
    }

    fn density(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()> {
        let grid = self.gas_grid(p, setup)?;
        let clock = Instant::now();
        let gas = &self.gas;
        let (state, lists) = self.density_sums(p, setup, &grid, gas, |gather| {
            gather.iter().map(|e| e.1).collect::<Vec<u32>>()
        });
        self.check_periodic_reach(p, setup, gas, &state)?;
        self.lists.build(p.len(), gas, &lists);
        let counts = lists.iter().map(|nb| nb.len() as u32);
        store_density(p, setup, gas, &state, counts);
        self.grid = Some(grid);
        self.times.density += clock.elapsed().as_secs_f64();
        Ok(())
    }

    fn density_of(&mut self, p: &mut Particles, setup: &SphSetup, active: &[u32]) -> Result<()> {
        let grid = self.gas_grid(p, setup)?;
        let clock = Instant::now();
        // only the counts of the gather lists: the hydro pass walks the tree
        let (state, counts) =
            self.density_sums(p, setup, &grid, active, |gather| gather.len() as u32);
        self.check_periodic_reach(p, setup, active, &state)?;
        // the lists of the whole-gas pass and of the last hydro pass no longer describe the gas
        self.lists = NeighbourLists::default();
        self.active_neighbours = NeighbourRows::default();
        store_density(p, setup, active, &state, counts.into_iter());
        for &i in &self.gas {
            eos::set_pressure_and_sound_speed(p, i as usize, setup.gamma);
        }
        self.tree = Some(SmoothingTree::build(&setup.domain, &p.pos, &p.h, &self.gas));
        self.grid = Some(grid);
        self.times.density += clock.elapsed().as_secs_f64();
        Ok(())
    }

    fn hydro_forces(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()> {
        let clock = Instant::now();
        let (pp, domain, visc) = (&*p, setup.domain, setup.viscosity);
        let sums = pairs::each_target(&self.gas, |_, i| {
            let si = SphParticle::of(pp, i);
            let pairs = self.lists.pairs(i, &pp.pos, domain, SUPPORT * si.h);
            hydro_sum(pp, &si, pairs, &visc)
        });
        HydroSum::store_all(p, self.gas.iter().map(|&i| i as usize).zip(sums));
        self.times.forces += clock.elapsed().as_secs_f64();
        Ok(())
    }

    fn tracers(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        q_ij: Option<f64>,
    ) -> Result<TracerFields> {
        let index = p.indices_u32(Kind::Tracer);
        self.tracer_samples(p, setup, q_ij, index)
    }

    fn hydro_forces_of(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        active: &[u32],
    ) -> Result<()> {
        let clock = Instant::now();
        let tree = self
            .tree
            .as_ref()
            .ok_or_else(|| Error::Invalid("hydro_forces_of before density_of".into()))?;
        let (pp, visc) = (&*p, setup.viscosity);
        // every gas particle's state once, in tree order, so a leaf's neighbours are read
        // from adjacent rows rather than from six arrays at scattered indices
        let of_slot = &mut self.slot_state;
        of_slot.clear();
        of_slot.par_extend(
            tree.members()
                .par_iter()
                .map(|&j| SphParticle::of(pp, j as usize)),
        );
        let of_slot = &*of_slot;
        let (sums, rows) = tree.each_neighbourhood(active, &pp.pos, &pp.h, |i, pairs| {
            let si = SphParticle::of(pp, i);
            let mut sum = HydroSum::default();
            for pair in pairs {
                let sj = &of_slot[pair.slot as usize];
                sum.add(hydro_pair(&si, sj, pair.dx, pair.r2, &visc));
            }
            sum
        });
        HydroSum::store(p, active.iter().map(|&i| i as usize).zip(sums));
        self.active_neighbours = rows;
        self.times.forces += clock.elapsed().as_secs_f64();
        Ok(())
    }

    fn tracers_of(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        q_ij: Option<f64>,
        active: &[u32],
    ) -> Result<TracerFields> {
        self.tracer_samples(p, setup, q_ij, active.to_vec())
    }

    fn smoothing_tree(&self) -> Option<&SmoothingTree> {
        self.tree.as_ref()
    }

    fn active_gas_neighbours(&self) -> Option<&NeighbourRows> {
        Some(&self.active_neighbours)
    }

    fn times(&self) -> BackendTimes {
        self.times
    }

    fn reset_times(&mut self) {
        self.times = BackendTimes::default();
    }
}

impl MeshOps for CpuBackend {
    fn assign_mass(
        &mut self,
        geom: &MeshGeometry,
        scheme: Assignment,
        pos: &[DVec3],
        mass: &[f64],
    ) -> Result<Vec<f64>> {
        let mesh = timed(&mut self.times.assign, || {
            mesh::assign(geom, scheme, pos, mass)
        });
        Ok(mesh)
    }

    fn short_range_gravity(
        &mut self,
        kernel: PpKernel,
        grid: &CellGrid,
        mass: &[f64],
        targets: PairTargets,
    ) -> Result<(Vec<(DVec3, f64)>, u64)> {
        let sums = timed(&mut self.times.pp, || {
            let (pos, own) = (targets.pos, targets.self_mass);
            pp::short_range(kernel, grid, mass, pos, own, targets.potential)
        });
        Ok(sums)
    }
}

impl CpuBackend {
    /// The gas's indices and its neighbour grid at the current positions; the search
    /// limits are kept for the tracers.
    fn gas_grid(&mut self, p: &Particles, setup: &SphSetup) -> Result<CellGrid> {
        let clock = Instant::now();
        self.gas = (0..p.len() as u32)
            .filter(|&i| p.kind[i as usize] == Kind::Gas)
            .collect();
        let rule = setup.rule;
        if self.gas.len() <= rule.n_neighbours {
            return Err(Error::Invalid(format!(
                "SPH needs more than sph.n_neighbours = {} gas particles, the run has {}",
                rule.n_neighbours,
                self.gas.len()
            )));
        }
        let cell = cell_size(p, &self.gas, setup);
        let grid = CellGrid::build(&setup.domain, &p.pos, &self.gas, cell);
        self.start_radius = 2.0 * cell;
        self.max_radius = if setup.domain.periodic {
            0.5 * setup.domain.size.min_element()
        } else {
            f64::INFINITY
        };
        self.times.grid += clock.elapsed().as_secs_f64();
        Ok(grid)
    }

    /// (h, density) and `keep` of the gather list (r^2, j) of each of `targets` (gas
    /// indices) on `grid`.
    fn density_sums<L: Send>(
        &self,
        p: &Particles,
        setup: &SphSetup,
        grid: &CellGrid,
        targets: &[u32],
        keep: impl Fn(&[(f64, u32)]) -> L + Sync + Send,
    ) -> (Vec<(f64, f64)>, Vec<L>) {
        let search = Search {
            grid,
            rule: setup.rule,
            start_radius: self.start_radius,
            max_radius: self.max_radius,
            others: self.gas.len() - 1,
        };
        let (pos, mass, h_old) = (&p.pos, &p.mass, &p.h);
        pairs::each_target(targets, |scratch, i| {
            let (h, rho, gather) =
                search.smoothing_length_and_density(pos[i], h_old[i], i, mass, scratch);
            ((h, rho), keep(gather))
        })
        .into_iter()
        .unzip()
    }

    /// The tracer pass for the tracers `index` (ascending) over the grid of the last
    /// density pass.
    fn tracer_samples(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        q_ij: Option<f64>,
        index: Vec<u32>,
    ) -> Result<TracerFields> {
        let clock = Instant::now();
        if index.is_empty() {
            return Ok(TracerFields::default());
        }
        let grid = self.grid.as_ref().ok_or_else(|| {
            Error::Invalid("tracers need gas: the run has tracers but no gas".into())
        })?;
        let search = Search {
            grid,
            rule: setup.rule,
            start_radius: self.start_radius,
            max_radius: self.max_radius,
            others: self.gas.len(),
        };
        let visc = q_ij.map(|q| Viscosity {
            alpha: setup.viscosity.alpha * q,
            beta: setup.viscosity.beta * q,
            ..setup.viscosity
        });
        let pp = &*p;
        let samples = pairs::each_target(&index, |scratch, t| {
            let (h, gather) = search.smoothing_length(pp.pos[t], pp.h[t], None, scratch);
            sample_tracer(pp, t, h, gather, grid, setup.gamma, visc.as_ref())
        });
        let out = TracerFields::store_samples(p, index, samples, q_ij.is_some());
        self.times.tracers += clock.elapsed().as_secs_f64();
        Ok(out)
    }

    /// In a periodic box 2h must stay within half the box (`state` holds (h, rho) of each
    /// of `targets`), else the minimum image would miss neighbours.
    fn check_periodic_reach(
        &self,
        p: &Particles,
        setup: &SphSetup,
        targets: &[u32],
        state: &[(f64, f64)],
    ) -> Result<()> {
        if !setup.domain.periodic {
            return Ok(());
        }
        let limit = 0.25 * setup.domain.size.min_element();
        match state.iter().enumerate().find(|(_, r)| r.0 > limit) {
            Some((k, r)) => {
                let i = targets[k] as usize;
                Err(Error::Invalid(format!(
                    "particle {} (id {}): 2h = {} exceeds half the periodic box; the box holds too few particles for sph.n_neighbours",
                    i, p.id[i], 2.0 * r.0
                )))
            }
            None => Ok(()),
        }
    }
}
