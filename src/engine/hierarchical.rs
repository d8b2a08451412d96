//! Hierarchical (block) steps, `timestep.scheme = "hierarchical"`: `advance_block`
//! carries every particle from a synchronised time t to t + block in power-of-two bins
//! (src/engine/timebins.rs), kick-drift-kick per bin, as SWIFT and GADGET-4 do.
//!
//! - Gravity is split (Springel 2005 §3, GADGET-2's PM step): the long-range part (AP3M's
//!   base mesh, `Part::Long`) kicks every particle by half the block at each end; the
//!   short-range part (refinements, pair corrections; all of a meshless solver), the
//!   external field and the hydro forces kick each particle on its own step. During a
//!   block `acc` holds that inner acceleration; at its end `acc` is whole again.
//! - With `timestep.split_gravity` the gas's short-range gravity and external field kick
//!   on a gravity step of the gas particle's own, set by its gravitational acceleration
//!   alone, with its hydro steps nested inside (Saitoh & Makino 2010, FAST): a clump's
//!   gas, held to short steps by its sound speed and shocks, pays its pair gravity and
//!   refinement FFTs on the longer steps its gravity allows. During a block a split gas
//!   particle's `acc` is its hydro acceleration and `Block::a_mid` its gravity; every
//!   other particle's gravity step is its own step.
//! - At each tick where some steps end, every particle is drifted there (x by its
//!   half-step velocity; v and u predicted as v_half + a (t - t_mid), GADGET-2's
//!   prediction); the particles whose steps end there, the active set, get h, density,
//!   hydro forces, short-range gravity and the tracer pass over all their neighbours as
//!   those stand (an inactive neighbour has its predicted v and u, its last h and
//!   density); then their closing kick, cooling, thermal limits, next bin and opening kick.
//! - Tracers have bins of their own by the gas's criteria; they never limit the gas's.
//!   Velocity-field tracers move by Heun's method over each of their steps and take no
//!   long-range kick (they follow the gas's velocity, which has it).
//! - The block ends with every particle synchronised: energies, outputs, checkpoints and
//!   contour surgery happen there only, and the bins are recomputed from the state at
//!   the next block's start, so a checkpoint needs no bins to restart bit for bit.

use super::integrator::HeunStart;
use super::state::Simulation;
use super::timebins::{self, Bins, GasNeighbours};
use super::timestep::{self, Condition};
use crate::config::TracerDynamics;
use crate::gravity::solver::Part;
use crate::neighbours::smoothing_tree::SmoothingTree;
use crate::particles::Kind;
use crate::tracers::{self, TracerRules};
use crate::{Error, Result};
use glam::DVec3;
use rayon::prelude::*;

/// A block in progress.
struct Block {
    bins: Bins,
    /// Each particle's gravity step: a split gas particle's own (module doc), else the
    /// particle's step in `bins`.
    gravity: Bins,
    /// Which particles' gravity kicks on its own step, and that kick's acceleration (the
    /// short-range gravity and external field; zero for the others).
    split: Vec<bool>,
    a_mid: Vec<DVec3>,
    /// Seconds per tick, and the block's start time.
    tick: f64,
    t0: f64,
    /// The long-range acceleration of the block's start, per particle (zero for
    /// velocity-field tracers).
    a_long: Vec<DVec3>,
    /// Each particle's u at its step's start (the tracers' energy policy), and the start
    /// of each velocity-field tracer's step (Heun's method).
    u_start: Vec<f64>,
    heun: Vec<Option<HeunStart>>,
    /// The gas's indices (the particles do not change within a block) and which
    /// particles are active at the current tick.
    gas: Vec<u32>,
    active: Vec<bool>,
    /// Which particles' gravity step ends at the current tick.
    g_active: Vec<bool>,
}

impl Block {
    /// Seconds of particle i's current step.
    fn dt(&self, i: usize) -> f64 {
        (self.bins.end[i] - self.bins.begin[i]) as f64 * self.tick
    }

    /// Seconds of particle i's current gravity step.
    fn gravity_dt(&self, i: usize) -> f64 {
        (self.gravity.end[i] - self.gravity.begin[i]) as f64 * self.tick
    }

    /// Seconds from the middle of particle i's step to tick `now`.
    fn since_middle(&self, i: usize, now: u64) -> f64 {
        (now as f64 - 0.5 * (self.bins.begin[i] + self.bins.end[i]) as f64) * self.tick
    }

    /// Seconds from the middle of particle i's gravity step to tick `now`.
    fn since_gravity_middle(&self, i: usize, now: u64) -> f64 {
        (now as f64 - 0.5 * (self.gravity.begin[i] + self.gravity.end[i]) as f64) * self.tick
    }

    /// A split particle's gravity kick over half its gravity step (the opening kick at
    /// its start, the closing one with the new field at its end).
    fn gravity_kick(&self, i: usize) -> DVec3 {
        self.a_mid[i] * (0.5 * self.gravity_dt(i))
    }

    /// The next tick where some step ends.
    fn next_tick(&self) -> u64 {
        self.bins
            .end
            .iter()
            .copied()
            .min()
            .unwrap_or(self.bins.block())
    }
}

impl Simulation {
    /// One block of length `block` in hierarchical steps (module doc).
    pub(super) fn advance_block(&mut self, block: f64) -> Result<()> {
        let rules = TracerRules::new(&self.params.tracers, 1);
        let mut b = self.begin_block(block, &rules)?;
        let mut now = 0;
        self.step_updates = 0;
        while now < b.bins.block() {
            let next = b.next_tick();
            self.drift(&b, now, next, &rules);
            now = next;
            let active: Vec<usize> = (0..self.particles.len())
                .filter(|&i| b.bins.end[i] == now)
                .collect();
            for &i in &active {
                b.active[i] = true;
                b.g_active[i] = b.gravity.end[i] == now;
            }
            let last = now == b.bins.block();
            self.active_forces(&active, &rules, &mut b, last)?;
            self.close_active(&mut b, &active, &rules);
            self.step_updates += active.len() as u64;
            self.gravity_updates += active.iter().filter(|&&i| b.g_active[i]).count() as u64;
            self.substeps += 1;
            if now < b.bins.block() {
                self.next_steps(&mut b, &active, now, &rules)?;
            }
            for &i in &active {
                b.active[i] = false;
                b.g_active[i] = false;
            }
        }
        self.end_block(&b, block, &rules)?;
        self.updates += self.step_updates;
        self.time = b.t0 + block;
        self.step += 1;
        self.star_formation_pass(block);
        self.contour_surgery()?;
        self.check_finite()?;
        (self.dt_next, self.dt_limiter) = self.timestep();
        Ok(())
    }

    /// The block's start: the long-range field and its half kick, every particle's bins
    /// (criteria, then the limiter), and every particle's opening kicks.
    fn begin_block(&mut self, block: f64, rules: &TracerRules) -> Result<Block> {
        let mut b = self.new_block(block);
        for (i, a, _) in self.gravity_field(rules, None, Part::Long)? {
            if self.kicked_by_long_range(self.particles.kind[i]) {
                b.a_long[i] = a;
            }
        }
        let n = self.particles.len();
        self.half.resize(n);
        let p = &mut self.particles;
        for i in 0..n {
            p.acc[i] -= b.a_long[i];
            p.vel[i] += b.a_long[i] * (0.5 * block);
            if b.split[i] {
                // the inner acceleration parted into hydro and gravity
                b.a_mid[i] = p.acc_grav[i] - b.a_long[i];
                p.acc[i] = p.acc_hydro[i];
            }
        }
        let mut conditions = Vec::with_capacity(n);
        for i in 0..n {
            let (k, kg, condition) = self.wanted_bins(&b, i, block)?;
            (b.bins.bin[i], b.gravity.bin[i]) = (k, kg);
            conditions.push(condition);
        }
        if self.params.timestep.limiter {
            let tree = self.gas_tree(&b.gas);
            let near = GasNeighbours {
                tree: &tree,
                pos: &self.particles.pos,
                h: &self.particles.h,
            };
            let own = b.bins.bin.clone();
            timebins::limit_all(&mut b.bins.bin, &b.gas, &near.lists(&b.gas));
            for (i, condition) in conditions.iter_mut().enumerate() {
                if b.bins.bin[i] > own[i] {
                    *condition = Condition::Limiter;
                }
            }
        }
        self.bin_occupancy = b.bins.occupancy();
        self.bin_conditions = timebins::conditions_per_bin(&b.bins.bin, &conditions);
        for i in 0..n {
            let k = b.bins.bin[i];
            b.bins.start(i, k, 0);
            // the limiter only deepens the hydro bin, so it stays within the gravity step
            let kg = if b.split[i] { b.gravity.bin[i] } else { k };
            b.gravity.start(i, kg, 0);
            self.open_gravity(&mut b, i);
            self.open_kick(&mut b, i, rules);
        }
        Ok(b)
    }

    /// The block's bookkeeping before any field is known.
    fn new_block(&self, block: f64) -> Block {
        let p = &self.particles;
        let n = p.len();
        let depth = self.params.timestep.max_depth;
        let bins = Bins {
            depth,
            bin: vec![0; n],
            begin: vec![0; n],
            end: vec![0; n],
        };
        let split_gas = self.params.timestep.split_gravity;
        Block {
            gravity: bins.clone(),
            bins,
            split: p
                .kind
                .iter()
                .map(|&k| split_gas && k == Kind::Gas)
                .collect(),
            a_mid: vec![DVec3::ZERO; n],
            tick: block / (1u64 << depth) as f64,
            t0: self.time,
            a_long: vec![DVec3::ZERO; n],
            u_start: p.u.clone(),
            heun: vec![None; n],
            gas: (0..n as u32)
                .filter(|&i| p.kind[i as usize] == Kind::Gas)
                .collect(),
            active: vec![false; n],
            g_active: vec![false; n],
        }
    }

    /// The bins particle i's criteria × dtnorm ask for: its own (the acceleration whole:
    /// inner, gravity step's and long-range), and its gravity step's (the gravity alone,
    /// for a split particle; never shorter than its own step, which nests inside it); and
    /// the condition that set the first.
    fn wanted_bins(&self, b: &Block, i: usize, block: f64) -> Result<(u8, u8, Condition)> {
        let p = &self.particles;
        let ts = &self.params.timestep;
        let a = (p.acc[i] + b.a_mid[i] + b.a_long[i]).length();
        let visc = &self.setup.viscosity;
        let softening = self.params.gravity.softening;
        let (criterion, condition) =
            timestep::criterion_and_condition(p, i, a, ts, visc, softening);
        let k = self.bin_of(b, i, ts.dtnorm * criterion, block)?;
        let condition = if ts.dtnorm * criterion >= block {
            Condition::MaxStep
        } else {
            condition
        };
        if !b.split[i] {
            return Ok((k, k, condition));
        }
        let a_grav = (b.a_mid[i] + b.a_long[i]).length();
        let kg = self.bin_of(
            b,
            i,
            ts.dtnorm * timestep::gravity_criterion(p, i, a_grav, ts),
            block,
        )?;
        if kg > k {
            return Ok((kg, kg, Condition::Gravity));
        }
        Ok((k, kg, condition))
    }

    /// The bin of a step `dt`, or the error that names the particle needing a shorter
    /// one than the timeline holds.
    fn bin_of(&self, b: &Block, i: usize, dt: f64, block: f64) -> Result<u8> {
        b.bins.bin_for(dt / block).ok_or_else(|| Error::NonFinite {
            step: self.step,
            time: self.time,
            message: format!(
                "particle {i} (id {}) needs a step of {dt:e}, below dt_max / 2^{} (timestep.max_depth)",
                self.particles.id[i], self.params.timestep.max_depth
            ),
        })
    }

    /// A split particle's opening gravity kick for the gravity step just begun.
    fn open_gravity(&mut self, b: &mut Block, i: usize) {
        if b.split[i] {
            self.particles.vel[i] += b.gravity_kick(i);
        }
    }

    /// Particle i's opening kick for the step the bins just gave it.
    fn open_kick(&mut self, b: &mut Block, i: usize, rules: &TracerRules) {
        let p = &mut self.particles;
        let half = 0.5 * b.dt(i);
        let floor = rules.u_floor(p.kind[i], self.limits.floor_of(p, i));
        self.half.v[i] = p.vel[i] + p.acc[i] * half;
        self.half.u[i] = (p.u[i] + p.dudt[i] * half).max(floor);
        b.u_start[i] = p.u[i];
        if rules.follows_velocity_field(p.kind[i]) {
            b.heun[i] = Some(HeunStart {
                index: i,
                pos: p.pos[i],
                vel: p.vel[i],
            });
        }
    }

    /// Every particle from tick `from` to `to`: x by its half-step velocity, v and u
    /// predicted at `to` (v with the long-range acceleration as if kicked over the
    /// block's step, and a split particle's gravity over its gravity step).
    fn drift(&mut self, b: &Block, from: u64, to: u64, rules: &TracerRules) {
        let dt = (to - from) as f64 * b.tick;
        let limits = self.limits;
        // the long-range kick's share is predicted over the block's own step
        let since_long = (to as f64 - 0.5 * b.bins.block() as f64) * b.tick;
        let p = &mut self.particles;
        let (kind, density, mass) = (&p.kind, &p.density, &p.mass);
        let (acc, dudt, half, domain) = (&p.acc, &p.dudt, &self.half, &self.domain);
        (&mut p.pos, &mut p.vel, &mut p.u)
            .into_par_iter()
            .enumerate()
            .for_each(|(i, (x, v, u))| {
                *x = domain.wrap(*x + half.v[i] * dt);
                let since = b.since_middle(i, to);
                *v = half.v[i] + acc[i] * since + b.a_long[i] * since_long;
                if b.split[i] {
                    *v += b.a_mid[i] * b.since_gravity_middle(i, to);
                }
                let own = limits.floor_for(kind[i], density[i], mass[i]);
                let floor = rules.u_floor(kind[i], own);
                *u = (half.u[i] + dudt[i] * since).clamp(floor, limits.u_max.max(floor));
            });
    }

    /// The force passes for the active set: density and h, hydro, short-range gravity
    /// plus the external field, and the tracer pass. Only the block's last tick (`last`,
    /// where every particle is active) computes the potential: the energies, outputs and
    /// surgery read it at the block's end alone.
    fn active_forces(
        &mut self,
        active: &[usize],
        rules: &TracerRules,
        b: &mut Block,
        last: bool,
    ) -> Result<()> {
        let p = &self.particles;
        let of = |kind: Kind| -> Vec<u32> {
            active
                .iter()
                .filter(|&&i| p.kind[i] == kind)
                .map(|&i| i as u32)
                .collect()
        };
        let (gas, tracers) = (of(Kind::Gas), of(Kind::Tracer));
        if p.kind.contains(&Kind::Gas) {
            self.backend.begin_density_and_hydro_forces_of(
                &mut self.particles,
                &self.setup,
                &gas,
            )?;
        }
        // the gravity of the particles whose gravity step ends (all the active but the
        // split gas between its gravity kicks), while the SPH results are on their way
        let part = if last {
            Part::Short
        } else {
            Part::ShortAcceleration
        };
        let field = self.gravity_field(rules, Some(&b.g_active), part)?;
        self.store_gravity(&field);
        self.backend.finish_sph(&mut self.particles, &self.setup)?;
        let p = &mut self.particles;
        for &i in &gas {
            if b.split[i as usize] {
                p.acc[i as usize] = p.acc_hydro[i as usize];
            }
        }
        for &(i, ..) in &field {
            if b.split[i] {
                b.a_mid[i] = p.acc_grav[i];
            } else if p.kind[i] != Kind::Tracer {
                p.acc[i] = p.acc_hydro[i] + p.acc_grav[i];
            }
        }
        if !tracers.is_empty() {
            self.active_tracer_pass(&tracers, b)?;
        }
        Ok(())
    }

    /// The tracer pass for the active tracers. Passive tracers take the gas's whole
    /// acceleration, eq. (2.5), so for them the gas's `acc` is made whole (inner, gravity
    /// step's and the block's long-range part) while they sample it.
    fn active_tracer_pass(&mut self, tracers: &[u32], b: &Block) -> Result<()> {
        let tp = &self.params.tracers;
        let q_ij = TracerRules::q_ij(tp);
        let p = &mut self.particles;
        let inner = (tp.dynamics == TracerDynamics::Passive).then(|| p.acc.clone());
        if inner.is_some() {
            for (i, a) in p.acc.iter_mut().enumerate() {
                if p.kind[i] == Kind::Gas {
                    *a += b.a_mid[i] + b.a_long[i];
                }
            }
        }
        let fields = self.backend.tracers_of(p, &self.setup, q_ij, tracers)?;
        if let Some(inner) = inner {
            for ((a, kind), before) in p.acc.iter_mut().zip(&p.kind).zip(inner) {
                if *kind == Kind::Gas {
                    *a = before;
                }
            }
        }
        tracers::apply_dynamics(tp.dynamics, p, &fields);
        Ok(())
    }

    /// Kicked by the long-range gravity on the block: all but the passive and
    /// velocity-field tracers, which take the gas's motion, long-range part and all.
    fn kicked_by_long_range(&self, kind: Kind) -> bool {
        kind != Kind::Tracer || self.params.tracers.dynamics == TracerDynamics::Active
    }

    /// The active set's closing kick (Heun's corrector for velocity-field tracers) and
    /// the split gas's closing gravity kick where its gravity step ends, cooling over its
    /// own step and the thermal limits.
    fn close_active(&mut self, b: &mut Block, active: &[usize], rules: &TracerRules) {
        let tp = &self.params.tracers;
        let l = self.limits;
        for &i in active {
            let dt = b.dt(i);
            let p = &mut self.particles;
            match b.heun[i].take() {
                Some(start) => start.correct(p, dt, &self.domain),
                None => self.half.close(p, i, dt),
            }
            if b.split[i] && b.g_active[i] {
                p.vel[i] += b.gravity_kick(i);
            }
            if let Some(cooling) = &self.cooling {
                if rules.cools(p.kind[i]) {
                    p.u[i] = cooling.cool(p.u[i], p.density[i], dt);
                }
            }
            p.u[i] = match p.kind[i] {
                Kind::Gas => l.clamp_gas(p.u[i], p.density[i], p.mass[i]),
                Kind::Tracer => {
                    tracers::limit_energy(tp, p.u[i], b.u_start[i], p.density[i], l.u_min, l.u_max)
                }
                _ => p.u[i],
            };
        }
    }

    /// The active set's next bins (criteria, rising only where synchronised, the own
    /// step within the gravity step, the limiter), the wake-up of their gas neighbours,
    /// and their opening kicks.
    fn next_steps(
        &mut self,
        b: &mut Block,
        active: &[usize],
        now: u64,
        rules: &TracerRules,
    ) -> Result<()> {
        let block = b.bins.block() as f64 * b.tick;
        let mut wanted = Vec::with_capacity(active.len());
        let mut wanted_gravity = Vec::with_capacity(active.len());
        for &i in active {
            let (k, kg, _) = self.wanted_bins(b, i, block)?;
            let kg = if b.g_active[i] {
                b.gravity.next_bin(now, b.gravity.bin[i], kg)
            } else {
                b.gravity.bin[i]
            };
            wanted.push(b.bins.next_bin(now, b.bins.bin[i], k).max(kg));
            wanted_gravity.push(kg);
        }
        let ts = &self.params.timestep;
        if ts.limiter || ts.wakeup {
            self.limit_and_wake(b, active, &mut wanted, now, rules);
        }
        for ((&i, &k), &kg) in active.iter().zip(&wanted).zip(&wanted_gravity) {
            b.bins.start(i, k, now);
            if !b.split[i] {
                b.gravity.start(i, k, now);
            } else if b.g_active[i] {
                b.gravity.start(i, kg, now);
                self.open_gravity(b, i);
            }
            self.open_kick(b, i, rules);
        }
        Ok(())
    }

    /// The limiter on the active gas's next bins (`wanted`, in `active`'s order) against
    /// every gas neighbour's bin, then the wake-up of inactive gas neighbours left more
    /// than `LIMITER_BINS` above an active particle's bin.
    fn limit_and_wake(
        &mut self,
        b: &mut Block,
        active: &[usize],
        wanted: &mut [u8],
        now: u64,
        rules: &TracerRules,
    ) {
        // the tree of this tick's density pass where the backend keeps one
        let own;
        let tree = match self.backend.smoothing_tree() {
            Some(t) => t,
            None => {
                own = self.gas_tree(&b.gas);
                &own
            }
        };
        let p = &self.particles;
        let near = GasNeighbours {
            tree,
            pos: &p.pos,
            h: &p.h,
        };
        // the active particles' next bins stand in their places; `start` sets them again
        for (&i, &k) in active.iter().zip(wanted.iter()) {
            b.bins.bin[i] = k;
        }
        let active_gas: Vec<u32> = active
            .iter()
            .filter(|&&i| p.kind[i] == Kind::Gas)
            .map(|&i| i as u32)
            .collect();
        // the hydro pass of this tick summed over the same pairs, at the same positions
        // and h, for the same particles in the same order
        let kept = self.backend.active_gas_neighbours();
        let found;
        let lists = match kept {
            Some(l) if l.len() == active_gas.len() => l,
            _ => {
                found = near.lists(&active_gas);
                &found
            }
        };
        let bins = &mut b.bins.bin;
        if self.params.timestep.limiter {
            timebins::limit_all(bins, &active_gas, lists);
            for (&i, k) in active.iter().zip(wanted.iter_mut()) {
                *k = bins[i];
            }
        }
        if !self.params.timestep.wakeup {
            return;
        }
        for (j, k) in timebins::wake_ups(bins, &b.active, &active_gas, lists) {
            self.wake(b, j, k, now, rules);
        }
    }

    /// Cut particle j's step short to end at the first tick after `now` on bin k's
    /// multiples (Durier & Dalla Vecchia 2012): its opening kick and the drift since are
    /// corrected to the shorter step.
    fn wake(&mut self, b: &mut Block, j: usize, k: u8, now: u64, rules: &TracerRules) {
        if k <= b.bins.bin[j] {
            return;
        }
        let step = b.bins.ticks(k);
        let end = (now / step + 1) * step;
        if end >= b.bins.end[j] {
            return;
        }
        let p = &mut self.particles;
        let cut = (end as f64 - b.bins.end[j] as f64) * b.tick;
        let since_begin = (now - b.bins.begin[j]) as f64 * b.tick;
        let kick = p.acc[j] * (0.5 * cut);
        self.half.v[j] += kick;
        p.pos[j] = self.domain.wrap(p.pos[j] + kick * since_begin);
        let floor = rules.u_floor(p.kind[j], self.limits.floor_of(p, j));
        self.half.u[j] = (self.half.u[j] + p.dudt[j] * (0.5 * cut)).max(floor);
        b.bins.bin[j] = k;
        b.bins.end[j] = end;
        if !b.split[j] {
            b.gravity.bin[j] = k;
            b.gravity.end[j] = end;
        }
    }

    /// The block's end: the long-range field there and its half kick; `acc`, `acc_grav`
    /// and the potential whole again.
    fn end_block(&mut self, b: &Block, block: f64, rules: &TracerRules) -> Result<()> {
        let field = self.gravity_field(rules, None, Part::Long)?;
        let kicked: Vec<bool> = field
            .iter()
            .map(|&(i, ..)| self.kicked_by_long_range(self.particles.kind[i]))
            .collect();
        let p = &mut self.particles;
        for (&(i, a, phi), kicked) in field.iter().zip(kicked) {
            if b.split[i] {
                p.acc[i] += b.a_mid[i];
            }
            p.acc_grav[i] += a;
            p.potential[i] += phi;
            if kicked {
                p.acc[i] += a;
                p.vel[i] += a * (0.5 * block);
            }
        }
        Ok(())
    }

    /// The gas's smoothing tree at the current positions, for the limiter.
    fn gas_tree(&self, gas: &[u32]) -> SmoothingTree {
        let p = &self.particles;
        SmoothingTree::build(&self.domain, &p.pos, &p.h, gas)
    }
}
