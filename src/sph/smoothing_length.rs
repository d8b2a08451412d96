//! The smoothing-length rule of HYDRA: each gas particle (and each tracer) has its own h,
//! chosen so that about `n_neighbours` gas particles lie within 2h; and the search that
//! applies it at a point over the gas on a neighbour grid.
//!
//! Rule (deterministic, no iteration tolerance on floats): h is put halfway between the
//! N-th and (N+1)-th nearest neighbour distances, divided by the support 2, so exactly N
//! neighbours lie inside 2h. With a tolerance t > 0 the previous h is kept instead while it
//! still counts within N ± t neighbours (HYDRA's hysteresis, fewer searches). With t = 0,
//! the default, h is set afresh every step and so is a continuous function of the
//! positions. A kept h jumps by about t/(3N) when it is reset, which shows in the energy
//! curves (BENCHMARKS.md, "The smoothing-length rule").

use super::density;
use super::kernel::SUPPORT;
use crate::neighbours::CellGrid;
use glam::DVec3;

/// Radius of the first gather, in units of 2 h_old, when h is set afresh: 1.1^3 = 1.33
/// times the volume, so about 66 candidates for 50 neighbours.
pub const FRESH_MARGIN: f64 = 1.1;

#[derive(Clone, Copy, Debug)]
pub struct SmoothingLengthRule {
    pub n_neighbours: usize,
    pub tolerance: usize,
    pub h_min: f64,
}

impl SmoothingLengthRule {
    /// Is a neighbour count acceptable for keeping the old h? Never with tolerance 0.
    pub fn accepts(&self, count: usize) -> bool {
        self.tolerance > 0 && count.abs_diff(self.n_neighbours) <= self.tolerance
    }

    /// First search radius for a particle whose previous h is `h_old` (> 0): 2 h_old when
    /// the rule may keep it, else a little beyond, so that one gather usually holds the
    /// N + 1 nearest.
    pub fn first_radius(&self, h_old: f64) -> f64 {
        if self.tolerance > 0 {
            SUPPORT * h_old
        } else {
            FRESH_MARGIN * SUPPORT * h_old
        }
    }

    /// Does the floor h_min hold whatever the selection gives, the N + 1 nearest of the
    /// gathered (r^2, j) all lying short of 2 h_min by a margin that outweighs the
    /// round-off of `from_r2`? Then `from_r2` would return h_min itself, and a clump's
    /// particle at the floor skips selecting among its many hundreds of neighbours.
    pub fn floor_holds(&self, gathered: &[(f64, u32)]) -> bool {
        let limit = SUPPORT * SUPPORT * self.h_min * self.h_min * (1.0 - 1e-12);
        let mut inside = 0;
        for e in gathered {
            if e.0 < limit {
                inside += 1;
                if inside > self.n_neighbours {
                    return true;
                }
            }
        }
        false
    }

    /// h from the squared distances of the gathered neighbours (self excluded): at least
    /// N+1 of them, or every other particle when there are fewer. Reorders `r2`.
    pub fn from_r2(&self, r2: &mut [f64]) -> f64 {
        let n = self.n_neighbours;
        let h = if r2.len() > n {
            // the N-th and (N+1)-th smallest distances
            r2.select_nth_unstable_by(n, |a, b| a.total_cmp(b));
            let d_n1 = r2[n].sqrt();
            let d_n = r2[..n].iter().copied().fold(0.0, f64::max).sqrt();
            0.5 * (d_n + d_n1) / SUPPORT
        } else {
            // everything in the set fits inside the kernel
            let last = r2.iter().copied().fold(0.0, f64::max).sqrt();
            1.01 * last / SUPPORT
        };
        h.max(self.h_min)
    }
}

/// One worker's buffers for [`Search::smoothing_length`]: the gathered (r^2, j) in grid
/// order, the squared distances the rule selects from and the neighbours it returns (kept
/// across particles, so the every-step search allocates nothing).
#[derive(Default)]
pub struct Scratch {
    gathered: Vec<(f64, u32)>,
    r2: Vec<f64>,
    neighbours: Vec<(f64, u32)>,
}

/// The rule applied at a point over the gas on a grid: gathers within a growing radius
/// until the N + 1 nearest are in hand (or the rule keeps the old h).
pub struct Search<'a> {
    pub grid: &'a CellGrid,
    pub rule: SmoothingLengthRule,
    /// First radius for a point without h.
    pub start_radius: f64,
    /// Half a periodic box, or infinity.
    pub max_radius: f64,
    /// Gas particles the point can have as neighbours (all of them, less itself).
    pub others: usize,
}

impl Search<'_> {
    /// h at x (previous h `h_old`, 0 if none; `exclude` the point's own index), and the
    /// neighbours (r^2, j) within 2h, in grid order (held in `scratch` until its next use).
    pub fn smoothing_length<'s>(
        &self,
        x: DVec3,
        h_old: f64,
        exclude: Option<usize>,
        scratch: &'s mut Scratch,
    ) -> (f64, &'s [(f64, u32)]) {
        let Scratch {
            gathered,
            r2,
            neighbours,
        } = scratch;
        self.search(x, h_old, exclude, gathered, r2, neighbours)
    }

    /// [`Search::smoothing_length`] for gas particle i, and its density with that h,
    /// eq. (1.6) ([`density::density_of_gather`], the search's r^2 buffer holding the
    /// kernel values).
    pub fn smoothing_length_and_density<'s>(
        &self,
        x: DVec3,
        h_old: f64,
        i: usize,
        mass: &[f64],
        scratch: &'s mut Scratch,
    ) -> (f64, f64, &'s [(f64, u32)]) {
        let Scratch {
            gathered,
            r2,
            neighbours,
        } = scratch;
        let (h, gather) = self.search(x, h_old, Some(i), gathered, r2, neighbours);
        (
            h,
            density::density_of_gather(mass[i], h, gather, mass, r2),
            gather,
        )
    }

    /// The search of [`Search::smoothing_length`] in the buffers of a [`Scratch`].
    fn search<'s>(
        &self,
        x: DVec3,
        h_old: f64,
        exclude: Option<usize>,
        gathered: &mut Vec<(f64, u32)>,
        r2: &mut Vec<f64>,
        neighbours: &'s mut Vec<(f64, u32)>,
    ) -> (f64, &'s [(f64, u32)]) {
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
            if count > rule.n_neighbours && h_old == rule.h_min && rule.floor_holds(gathered) {
                break rule.h_min;
            }
            if count > rule.n_neighbours || radius >= max_radius || count == self.others {
                r2.clear();
                r2.extend(gathered.iter().map(|e| e.0));
                break rule.from_r2(r2);
            }
            radius *= 1.5;
        };
        let reach = SUPPORT * h;
        neighbours.clear();
        neighbours.extend(gathered.iter().copied().filter(|e| e.0 < reach * reach));
        if reach > radius.min(max_radius) {
            // h_min pushed the kernel beyond what was gathered
            gather(reach, neighbours);
        }
        (h, neighbours)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;
    use crate::neighbours::tests::random_points;

    /// The search against sorting all distances by brute force: h halfway between the
    /// N-th and (N+1)-th nearest over the support, exactly N gas within 2h, and the
    /// neighbours returned are those N; with a tolerance an old h that still counts
    /// N ± t is kept.
    #[test]
    fn matches_brute_force() {
        let pos = random_points(&mut 3, 3000, DVec3::ONE);
        let members: Vec<u32> = (0..pos.len() as u32).collect();
        let grid = CellGrid::build(&Domain::isolated(), &pos, &members, 0.05);
        let rule = SmoothingLengthRule {
            n_neighbours: 40,
            tolerance: 0,
            h_min: 0.0,
        };
        let mut scratch = Scratch::default();
        for i in (0..pos.len()).step_by(97) {
            let mut d: Vec<f64> = (0..pos.len())
                .filter(|&j| j != i)
                .map(|j| (pos[i] - pos[j]).length())
                .collect();
            d.sort_by(f64::total_cmp);
            let expect = 0.5 * (d[39] + d[40]) / SUPPORT;
            let search = Search {
                grid: &grid,
                rule,
                start_radius: 0.05,
                max_radius: f64::INFINITY,
                others: pos.len() - 1,
            };
            for h_old in [0.0, 0.5 * d[39], 0.7 * d[40]] {
                let (h, nb) = search.smoothing_length(pos[i], h_old, Some(i), &mut scratch);
                assert!((h - expect).abs() < 1e-15 * expect, "i={i}: {h} {expect}");
                assert_eq!(nb.len(), 40);
                assert!(nb
                    .iter()
                    .all(|&(r2, j)| j as usize != i && r2.sqrt() <= d[39]));
            }
            // an old h with 40 + 1 inside 2h is kept by a tolerance of 3
            let keep = Search {
                rule: SmoothingLengthRule {
                    tolerance: 3,
                    ..rule
                },
                ..search
            };
            let h_keep = 0.5 * (d[40] + d[41]) / SUPPORT;
            let (h, nb) = keep.smoothing_length(pos[i], h_keep, Some(i), &mut scratch);
            assert_eq!((h, nb.len()), (h_keep, 41));
        }
    }

    /// A particle already at the floor h_min: h stays h_min, with every gas particle
    /// within 2 h_min as neighbours, while the N + 1 nearest lie inside 2 h_min; where only
    /// N do, the rule's own h (above the floor) is taken.
    #[test]
    fn the_floor_holds_only_over_n_plus_one() {
        let pos = random_points(&mut 5, 3000, DVec3::ONE);
        let members: Vec<u32> = (0..pos.len() as u32).collect();
        let grid = CellGrid::build(&Domain::isolated(), &pos, &members, 0.05);
        let mut scratch = Scratch::default();
        for i in (0..pos.len()).step_by(101) {
            let mut d: Vec<f64> = (0..pos.len())
                .filter(|&j| j != i)
                .map(|j| (pos[i] - pos[j]).length())
                .collect();
            d.sort_by(f64::total_cmp);
            // 2 h_min past the 41st nearest, and just past the 40th only
            for (reach, inside) in [(1.5 * d[40], true), (d[39] + 0.1 * (d[40] - d[39]), false)] {
                let h_min = reach / SUPPORT;
                let search = Search {
                    grid: &grid,
                    rule: SmoothingLengthRule {
                        n_neighbours: 40,
                        tolerance: 0,
                        h_min,
                    },
                    start_radius: 0.05,
                    max_radius: f64::INFINITY,
                    others: pos.len() - 1,
                };
                let (h, nb) = search.smoothing_length(pos[i], h_min, Some(i), &mut scratch);
                let within = d.iter().filter(|&&r| r < SUPPORT * h).count();
                assert_eq!(nb.len(), within, "i={i}");
                if inside {
                    assert_eq!(h, h_min, "i={i}");
                } else {
                    let expect = 0.5 * (d[39] + d[40]) / SUPPORT;
                    assert!((h - expect).abs() < 1e-15 * expect, "i={i}: {h} {expect}");
                }
            }
        }
    }
}
