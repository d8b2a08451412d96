//! Power-of-two time bins on an integer timeline (as SWIFT and GADGET-4 keep them): a
//! block of length dt_max is 2^depth ticks; a particle in bin k steps by 2^(depth - k)
//! ticks, dt_max / 2^k, the largest such step not above its criterion × dtnorm. A step
//! begins where the previous one ended, so every step of bin k starts on a multiple of
//! its length; a bin may fall (a shorter step) at any of the particle's step ends, and
//! rise only where the longer step would start on its own multiple.
//!
//! Between gas neighbours the limiter of Saitoh & Makino (2009) keeps the bins within two
//! of each other (no step over 4x a neighbour's), and the wake-up of Durier & Dalla
//! Vecchia (2012) cuts short the step of a particle whose neighbour has just fallen
//! more than two bins below it.

use super::timestep::Condition;
use crate::neighbours::rows::NeighbourRows;
use crate::neighbours::smoothing_tree::SmoothingTree;
use glam::DVec3;
use rayon::prelude::*;

/// Most bins a gas particle's may lie above a gas neighbour's (4x the step).
pub const LIMITER_BINS: u8 = 2;

/// The bins and step bounds of every particle within the current block.
#[derive(Clone, Debug, Default)]
pub struct Bins {
    /// The timeline's depth: a block is 2^depth ticks.
    pub depth: u32,
    pub bin: Vec<u8>,
    /// First and last tick of each particle's current step.
    pub begin: Vec<u64>,
    pub end: Vec<u64>,
}

impl Bins {
    /// Ticks in a step of bin k.
    pub fn ticks(&self, k: u8) -> u64 {
        1u64 << (self.depth - k as u32)
    }

    /// Ticks in the block.
    pub fn block(&self) -> u64 {
        1u64 << self.depth
    }

    /// The bin whose step, block / 2^k, is the largest not above `dt` (a criterion ×
    /// dtnorm, in units of the block); None when even the deepest is too long.
    pub fn bin_for(&self, dt: f64) -> Option<u8> {
        let mut k = 0u32;
        while k <= self.depth && (1.0 / (1u64 << k) as f64) > dt {
            k += 1;
        }
        (k <= self.depth).then_some(k as u8)
    }

    /// The bin a particle that ends a step at `now` takes next, `wanted` by its criterion:
    /// any deeper bin, or a shallower one only as far as `now` is a multiple of its step.
    pub fn next_bin(&self, now: u64, old: u8, wanted: u8) -> u8 {
        let mut k = wanted;
        while k < old && !now.is_multiple_of(self.ticks(k)) {
            k += 1;
        }
        k
    }

    /// Particle i starts a step of bin k at `now`.
    pub fn start(&mut self, i: usize, k: u8, now: u64) {
        self.bin[i] = k;
        self.begin[i] = now;
        self.end[i] = now + self.ticks(k);
    }

    /// The particles' count per bin (index = bin).
    pub fn occupancy(&self) -> Vec<u64> {
        let deepest = self.bin.iter().copied().max().unwrap_or(0) as usize;
        let mut counts = vec![0u64; deepest + 1];
        for &k in &self.bin {
            counts[k as usize] += 1;
        }
        counts
    }
}

/// One line of bin occupancy, `bin:count` from the longest step down, e.g. `0:120 1:40 3:2`.
pub fn occupancy_line(counts: &[u64]) -> String {
    counts
        .iter()
        .enumerate()
        .filter(|(_, &c)| c > 0)
        .map(|(k, c)| format!("{k}:{c}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Per bin (index = bin), how many particles each condition put there, in the order of
/// [`Condition::ALL`].
pub fn conditions_per_bin(bins: &[u8], conditions: &[Condition]) -> Vec<[u64; 6]> {
    let deepest = bins.iter().copied().max().unwrap_or(0) as usize;
    let mut counts = vec![[0u64; 6]; deepest + 1];
    for (&k, &c) in bins.iter().zip(conditions) {
        counts[k as usize][c as usize] += 1;
    }
    counts
}

/// One line of [`conditions_per_bin`], each occupied bin's non-zero conditions, e.g.
/// `0: sound 90, accel 30; 3: viscous 2`.
pub fn conditions_line(counts: &[[u64; 6]]) -> String {
    counts
        .iter()
        .enumerate()
        .filter(|(_, c)| c.iter().any(|&n| n > 0))
        .map(|(k, c)| {
            let parts: Vec<String> = Condition::ALL
                .iter()
                .zip(c)
                .filter(|(_, &n)| n > 0)
                .map(|(cond, n)| format!("{} {n}", cond.name()))
                .collect();
            format!("{k}: {}", parts.join(", "))
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// The gas pairs the limiter and the wake-up look at: those within 2 max(h_i, h_j), the
/// set the hydro force sums over.
pub struct GasNeighbours<'a> {
    pub tree: &'a SmoothingTree,
    pub pos: &'a [DVec3],
    pub h: &'a [f64],
}

impl GasNeighbours<'_> {
    /// The gas neighbours j ≠ i of each gas particle i of `gas`, in tree order (found in
    /// parallel; each list is one particle's, so the order of work does not matter).
    pub fn lists(&self, gas: &[u32]) -> NeighbourRows {
        self.tree
            .each_neighbourhood(gas, self.pos, self.h, |_, _| ())
            .1
    }
}

/// The limiter on the bins of `gas` (with their neighbour `lists`): raise them until none
/// lies more than `LIMITER_BINS` above a neighbour's. Bins only rise, so it ends; each
/// pass reads the previous pass's bins, so the result does not depend on the order (or on
/// the threads a pass is shared among).
pub fn limit_all(bins: &mut [u8], gas: &[u32], lists: &NeighbourRows) {
    loop {
        let current = &*bins;
        let raised: Vec<(usize, u8)> = gas
            .par_iter()
            .enumerate()
            .filter_map(|(k, &i)| {
                let i = i as usize;
                let floor = lists.row(k).iter().fold(current[i], |floor, &j| {
                    floor.max(current[j as usize].saturating_sub(LIMITER_BINS))
                });
                (floor > current[i]).then_some((i, floor))
            })
            .collect();
        if raised.is_empty() {
            return;
        }
        for (i, k) in raised {
            bins[i] = k;
        }
    }
}

/// The wake-up (Durier & Dalla Vecchia 2012): each inactive gas neighbour j (`is_active`
/// false) of a particle i of `gas` (with its neighbour `lists`) whose bin lies more than
/// `LIMITER_BINS` above i's, with the bin it is to take; sorted, so the result is the same
/// whatever the threads found them in.
pub fn wake_ups(
    bins: &[u8],
    is_active: &[bool],
    gas: &[u32],
    lists: &NeighbourRows,
) -> Vec<(usize, u8)> {
    let mut woken: Vec<(usize, u8)> = gas
        .par_iter()
        .enumerate()
        .flat_map_iter(|(k, &i)| {
            let floor = bins[i as usize].saturating_sub(LIMITER_BINS);
            lists.row(k).iter().filter_map(move |&j| {
                let j = j as usize;
                (!is_active[j] && bins[j] < floor).then_some((j, floor))
            })
        })
        .collect();
    woken.sort_unstable();
    woken
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bins(depth: u32) -> Bins {
        Bins {
            depth,
            ..Default::default()
        }
    }

    #[test]
    fn a_bin_is_the_longest_power_of_two_step_within_the_criterion() {
        let b = bins(10);
        assert_eq!(b.bin_for(2.0), Some(0));
        assert_eq!(b.bin_for(1.0), Some(0));
        assert_eq!(b.bin_for(0.99), Some(1));
        assert_eq!(b.bin_for(0.25), Some(2));
        assert_eq!(b.bin_for(0.2), Some(3));
        assert_eq!(b.bin_for(1.0 / 1024.0), Some(10));
        assert_eq!(b.bin_for(1.0 / 1025.0), None);
        assert_eq!(b.bin_for(f64::INFINITY), Some(0));
    }

    /// A bin rises only onto a step that starts on its own multiple; it falls at once.
    #[test]
    fn bins_rise_only_where_synchronised() {
        let b = bins(4); // 16 ticks
                         // at tick 4 a particle of bin 3 (2 ticks) may rise to bin 2 (4 ticks), not to 1 (8)
        assert_eq!(b.next_bin(4, 3, 0), 2);
        assert_eq!(b.next_bin(8, 3, 0), 1);
        assert_eq!(b.next_bin(0, 3, 0), 0);
        assert_eq!(b.next_bin(6, 3, 0), 3);
        assert_eq!(b.next_bin(6, 3, 4), 4);
    }

    #[test]
    fn occupancy_counts_each_bin() {
        let mut b = bins(4);
        b.bin = vec![0, 0, 1, 3, 3, 3];
        assert_eq!(b.occupancy(), vec![2, 1, 0, 3]);
        assert_eq!(occupancy_line(&b.occupancy()), "0:2 1:1 3:3");
        use Condition::*;
        let why = [MaxStep, Acceleration, Limiter, Viscous, Viscous, Gravity];
        let counts = conditions_per_bin(&b.bin, &why);
        assert_eq!(counts[3], [0, 0, 2, 0, 1, 0]);
        assert_eq!(
            conditions_line(&counts),
            "0: dt_max 1, accel 1; 1: limiter 1; 3: viscous 2, gravity 1"
        );
    }

    fn rows(lists: &[&[u32]]) -> NeighbourRows {
        let mut r = NeighbourRows::default();
        for l in lists {
            r.push_row(l.iter().copied());
        }
        r
    }

    /// Against the rule written out: bins more than LIMITER_BINS apart across a pair are
    /// pulled together, the active side's neighbours raised, each once, lowest j first.
    #[test]
    fn the_limiter_and_the_wake_up_follow_the_rule() {
        let l = LIMITER_BINS;
        // 0 - 1 - 2 in a chain, 3 a neighbour of 0 alone
        let gas = [0, 1, 2];
        let lists = rows(&[&[1, 3], &[0, 2], &[1]]);
        let mut bins = vec![l + 3, 0, 0, 0];
        limit_all(&mut bins, &gas, &lists);
        // 1 rises to within LIMITER_BINS of 0, then 2 to within it of 1; 3 is not gas here
        assert_eq!(bins, vec![l + 3, 3, 3 - l.min(3), 0]);
        // particle 0 active alone: its inactive neighbours more than LIMITER_BINS above
        let bins = vec![l + 3, 1, 0, 0];
        let active = [true, false, false, false];
        let woken = wake_ups(&bins, &active, &gas[..1], &rows(&[&[3, 1]]));
        assert_eq!(woken, vec![(1, 3), (3, 3)]);
    }
}
