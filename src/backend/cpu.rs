//! The CPU backend: the SPH neighbour loops, parallel over particles with rayon. Each
//! particle's sum runs over its neighbours in a fixed order, so results do not depend on
//! the thread count.
//!
//! Neighbour sets: the density pass gathers j with r_ij < 2h_i (list L_i). The force needs
//! every pair with r_ij < 2 max(h_i, h_j), which is L_i plus the transpose {j : i ∈ L_j}
//! less what L_i already holds.

use super::{Backend, BackendTimes, SphSetup, TracerFields, TracerSample};
use crate::gravity::mesh::{self, Assignment, MeshGeometry};
use crate::gravity::pp::{self, PpKernel};
use crate::kernel;
use crate::kernel::SUPPORT;
use crate::neighbours::CellGrid;
use crate::particles::{Kind, Particles};
use crate::sph::{density_sum, eos, hydro_pair, SmoothingLengthRule, SphParticle, Viscosity};
use crate::{Error, Result};
use glam::DVec3;
use rayon::prelude::*;
use std::time::Instant;

#[derive(Default)]
pub struct CpuBackend {
    gas: Vec<u32>,
    /// CSR lists: neighbours of gas particle k (by particle index) in the density pass.
    list_start: Vec<u32>,
    list: Vec<u32>,
    /// Transpose: the gas particles whose list holds k.
    rev_start: Vec<u32>,
    rev: Vec<u32>,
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

/// One worker's buffers for [`Search::smoothing_length`]: the gathered (r^2, j) in grid
/// order and the squared distances the rule selects from (kept across particles, so the
/// every-step search allocates nothing but the neighbour list it returns).
#[derive(Default)]
struct Scratch {
    gathered: Vec<(f64, u32)>,
    r2: Vec<f64>,
}

/// HYDRA's smoothing-length rule (src/sph/density.rs) at a point, over the gas on a grid.
struct Search<'a> {
    grid: &'a CellGrid,
    rule: SmoothingLengthRule,
    /// First radius for a particle without h.
    start_radius: f64,
    /// Half a periodic box, or infinity.
    max_radius: f64,
    /// Gas particles the point can have as neighbours (all of them, less itself).
    others: usize,
}

impl Search<'_> {
    /// h at x (previous h `h_old`, 0 if none; `exclude` the point's own index), and the
    /// neighbours (r^2, j) within 2h, in grid order.
    fn smoothing_length(
        &self,
        x: DVec3,
        h_old: f64,
        exclude: Option<usize>,
        scratch: &mut Scratch,
    ) -> (f64, Vec<(f64, u32)>) {
        let Scratch { gathered, r2 } = scratch;
        let rule = self.rule;
        let max_radius = self.max_radius;
        let gather = |radius: f64, out: &mut Vec<(f64, u32)>| {
            out.clear();
            self.grid.for_each_within(x, radius, |j, _, r2| {
                if Some(j as usize) != exclude {
                    out.push((r2, j));
                }
            });
        };
        let mut radius = if h_old > 0.0 {
            rule.first_radius(h_old)
        } else {
            self.start_radius
        };
        let h = loop {
            gather(radius.min(max_radius), gathered);
            let count = gathered.len();
            if h_old > 0.0 && radius == SUPPORT * h_old && rule.accepts(count) {
                break h_old.max(rule.h_min);
            }
            if count > rule.n_neighbours || radius >= max_radius || count == self.others {
                r2.clear();
                r2.extend(gathered.iter().map(|e| e.0));
                break rule.from_r2(r2);
            }
            radius *= 1.5;
        };
        let reach = SUPPORT * h;
        let mut neighbours: Vec<(f64, u32)> = gathered
            .iter()
            .copied()
            .filter(|e| e.0 < reach * reach)
            .collect();
        if reach > radius.min(max_radius) {
            // h_min pushed the kernel beyond what was gathered
            gather(reach, &mut neighbours);
        }
        (h, neighbours)
    }
}

impl Backend for CpuBackend {
    fn name(&self) -> String {
        format!("cpu ({} threads)", rayon::current_num_threads())
    }

    fn density(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()> {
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
        self.times.grid += clock.elapsed().as_secs_f64();
        let clock = Instant::now();
        let max_radius = if setup.domain.periodic {
            0.5 * setup.domain.size.min_element()
        } else {
            f64::INFINITY
        };
        let pos = &p.pos;
        let mass = &p.mass;
        let h_old = &p.h;
        let search = Search {
            grid: &grid,
            rule,
            start_radius: 2.0 * cell,
            max_radius,
            others: self.gas.len() - 1,
        };
        let results: Vec<(f64, f64, Vec<u32>)> = self
            .gas
            .par_iter()
            .map_init(Scratch::default, |scratch, &i| {
                let i = i as usize;
                let (h, neighbours) = search.smoothing_length(pos[i], h_old[i], Some(i), scratch);
                let rho = density_sum(
                    mass[i],
                    h,
                    neighbours
                        .iter()
                        .map(|&(r2, j)| (mass[j as usize], r2.sqrt())),
                );
                (h, rho, neighbours.into_iter().map(|e| e.1).collect())
            })
            .collect();

        if setup.domain.periodic {
            let limit = 0.25 * setup.domain.size.min_element();
            if let Some((k, r)) = results.iter().enumerate().find(|(_, r)| r.0 > limit) {
                let i = self.gas[k] as usize;
                return Err(Error::Invalid(format!(
                    "particle {} (id {}): 2h = {} exceeds half the periodic box; the box holds too few particles for sph.n_neighbours",
                    i, p.id[i], 2.0 * r.0
                )));
            }
        }

        // flatten lists (CSR) and build the transpose, both in fixed order
        let n = p.len();
        self.list_start = vec![0; n + 1];
        for (k, r) in results.iter().enumerate() {
            self.list_start[self.gas[k] as usize + 1] = r.2.len() as u32;
        }
        for i in 0..n {
            self.list_start[i + 1] += self.list_start[i];
        }
        self.list.clear();
        self.list.resize(self.list_start[n] as usize, 0);
        let mut rev_count = vec![0u32; n + 1];
        for (k, (h, rho, nb)) in results.into_iter().enumerate() {
            let i = self.gas[k] as usize;
            let s = self.list_start[i] as usize;
            self.list[s..s + nb.len()].copy_from_slice(&nb);
            for &j in &nb {
                rev_count[j as usize + 1] += 1;
            }
            p.h[i] = h;
            p.density[i] = rho;
            p.n_neighbours[i] = nb.len() as u32;
            p.pressure[i] = eos::pressure(setup.gamma, rho, p.u[i]);
            p.sound_speed[i] = eos::sound_speed(setup.gamma, rho, p.pressure[i]);
        }
        for i in 0..n {
            rev_count[i + 1] += rev_count[i];
        }
        self.rev_start = rev_count.clone();
        self.rev.clear();
        self.rev.resize(self.rev_start[n] as usize, 0);
        for &i in &self.gas {
            let i = i as usize;
            for &j in &self.list[self.list_start[i] as usize..self.list_start[i + 1] as usize] {
                let slot = &mut rev_count[j as usize];
                self.rev[*slot as usize] = i as u32;
                *slot += 1;
            }
        }
        self.grid = Some(grid);
        self.start_radius = 2.0 * cell;
        self.max_radius = max_radius;
        self.times.density += clock.elapsed().as_secs_f64();
        Ok(())
    }

    fn hydro_forces(&mut self, p: &mut Particles, setup: &SphSetup) -> Result<()> {
        let clock = Instant::now();
        let state = |i: usize| SphParticle {
            mass: p.mass[i],
            vel: p.vel[i],
            h: p.h[i],
            density: p.density[i],
            pressure: p.pressure[i],
            sound_speed: p.sound_speed[i],
        };
        let visc = setup.viscosity;
        let domain = setup.domain;
        let results: Vec<(DVec3, DVec3, f64, f64)> = self
            .gas
            .par_iter()
            .map(|&i| {
                let i = i as usize;
                let si = state(i);
                let reach2 = (SUPPORT * si.h).powi(2);
                let mut acc = DVec3::ZERO;
                let mut acc_visc = DVec3::ZERO;
                let mut dudt = 0.0;
                let mut mu_max: f64 = 0.0;
                let mut add = |j: usize, dx: DVec3, r2: f64| {
                    let pair = hydro_pair(&si, &state(j), dx, r2, &visc);
                    acc += pair.acc_pressure + pair.acc_viscous;
                    acc_visc += pair.acc_viscous;
                    dudt += pair.dudt;
                    mu_max = mu_max.max(-pair.mu);
                };
                for &j in &self.list[self.list_start[i] as usize..self.list_start[i + 1] as usize] {
                    let dx = domain.separation(p.pos[i], p.pos[j as usize]);
                    add(j as usize, dx, dx.length_squared());
                }
                for &j in &self.rev[self.rev_start[i] as usize..self.rev_start[i + 1] as usize] {
                    let dx = domain.separation(p.pos[i], p.pos[j as usize]);
                    let r2 = dx.length_squared();
                    if r2 >= reach2 {
                        add(j as usize, dx, r2);
                    }
                }
                (acc, acc_visc, dudt, mu_max)
            })
            .collect();
        p.acc_hydro.iter_mut().for_each(|a| *a = DVec3::ZERO);
        p.acc_visc.iter_mut().for_each(|a| *a = DVec3::ZERO);
        for (k, (acc, acc_visc, dudt, mu_max)) in results.into_iter().enumerate() {
            let i = self.gas[k] as usize;
            p.acc_hydro[i] = acc;
            p.acc_visc[i] = acc_visc;
            p.dudt[i] = dudt;
            p.mu_max[i] = mu_max;
        }
        self.times.forces += clock.elapsed().as_secs_f64();
        Ok(())
    }

    fn assign_mass(
        &mut self,
        geom: &MeshGeometry,
        scheme: Assignment,
        pos: &[DVec3],
        mass: &[f64],
    ) -> Result<Vec<f64>> {
        let clock = Instant::now();
        let mesh = mesh::assign(geom, scheme, pos, mass);
        self.times.assign += clock.elapsed().as_secs_f64();
        Ok(mesh)
    }

    fn short_range_gravity(
        &mut self,
        kernel: PpKernel,
        grid: &CellGrid,
        mass: &[f64],
        targets: &[DVec3],
    ) -> Result<(Vec<(DVec3, f64)>, u64)> {
        let clock = Instant::now();
        let res = pp::short_range(kernel, grid, mass, targets);
        self.times.pp += clock.elapsed().as_secs_f64();
        Ok(res)
    }

    fn tracers(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        q_ij: Option<f64>,
    ) -> Result<TracerFields> {
        let clock = Instant::now();
        let index: Vec<u32> = (0..p.len() as u32)
            .filter(|&i| p.kind[i as usize] == Kind::Tracer)
            .collect();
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
        let gas = |j: usize| SphParticle {
            mass: p.mass[j],
            vel: p.vel[j],
            h: p.h[j],
            density: p.density[j],
            pressure: p.pressure[j],
            sound_speed: p.sound_speed[j],
        };
        let visc = Viscosity {
            alpha: setup.viscosity.alpha * q_ij.unwrap_or(1.0),
            beta: setup.viscosity.beta * q_ij.unwrap_or(1.0),
            ..setup.viscosity
        };
        let pp = &*p;
        let results: Vec<TracerSample> = index
            .par_iter()
            .map_init(Scratch::default, |scratch, &t| {
                let t = t as usize;
                let x = pp.pos[t];
                let (h, neighbours) = search.smoothing_length(x, pp.h[t], None, scratch);
                let mut s = TracerSample {
                    h,
                    n_neighbours: neighbours.len() as u32,
                    ..Default::default()
                };
                // the gas density at the tracer: its own mass is not counted
                for &(r2, j) in &neighbours {
                    s.density += pp.mass[j as usize] * kernel::w(r2.sqrt(), h);
                }
                // every gas particle within 2 max(h_t, h_j), as a gas pair would have it:
                // widen the reach to twice the largest h it holds until that is stable
                let mut reach = SUPPORT * h;
                loop {
                    let mut h_max: f64 = 0.0;
                    grid.for_each_within(x, reach, |j, _, _| h_max = h_max.max(pp.h[j as usize]));
                    if SUPPORT * h_max <= reach {
                        break;
                    }
                    reach = SUPPORT * h_max;
                }
                let mut pairs = Vec::new();
                grid.for_each_within(x, reach, |j, dx, r2| {
                    let hj = pp.h[j as usize];
                    if r2 < (SUPPORT * h).powi(2) || r2 < (SUPPORT * hj).powi(2) {
                        pairs.push((j, dx, r2));
                    }
                });
                for &(j, _, r2) in &pairs {
                    let j = j as usize;
                    let w = kernel::w(r2.sqrt(), h);
                    // eqs. (2.4)-(2.5): sum_b m_b X_b / rho_b W(r, h_t)
                    let f = pp.mass[j] / pp.density[j] * w;
                    s.vel += pp.vel[j] * f;
                    s.acc += pp.acc[j] * f;
                    s.u += pp.u[j] * f;
                    s.dudt += pp.dudt[j] * f;
                    s.norm += f;
                }
                s.pressure = eos::pressure(setup.gamma, s.density, pp.u[t]);
                s.sound_speed = eos::sound_speed(setup.gamma, s.density, s.pressure);
                if q_ij.is_some() {
                    let st = SphParticle {
                        mass: pp.mass[t],
                        vel: pp.vel[t],
                        h,
                        density: s.density,
                        pressure: s.pressure,
                        sound_speed: s.sound_speed,
                    };
                    for &(j, dx, r2) in &pairs {
                        let j = j as usize;
                        let pair = hydro_pair(&st, &gas(j), dx, r2, &visc);
                        s.acc_hydro += pair.acc_pressure + pair.acc_viscous;
                        s.acc_visc += pair.acc_viscous;
                        s.dudt_hydro += pair.dudt;
                        s.mu_max = s.mu_max.max(-pair.mu);
                    }
                }
                s
            })
            .collect();
        let mut out = TracerFields {
            index: index.clone(),
            ..Default::default()
        };
        for (&t, s) in index.iter().zip(results) {
            s.store(p, t as usize, q_ij.is_some());
            out.vel.push(s.vel);
            out.acc.push(s.acc);
            out.u.push(s.u);
            out.dudt.push(s.dudt);
            out.norm.push(s.norm);
        }
        self.times.tracers += clock.elapsed().as_secs_f64();
        Ok(out)
    }

    fn times(&self) -> BackendTimes {
        self.times
    }

    fn reset_times(&mut self) {
        self.times = BackendTimes::default();
    }
}
