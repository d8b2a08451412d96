//! A k-d tree over the gas whose nodes carry the largest smoothing length below them (as
//! GADGET's tree carries h_max), so one query finds every j with r_ij < 2 max(h_i, h_j):
//! the pairs the SPH force sums over, even where a j far from x has an h large enough to
//! reach it (a grid search widened by the h it meets can miss those).
//!
//! Built by median splits along each node's widest axis, leaves of at most `LEAF`
//! particles. A query visits the nodes in a fixed order, so a sum over its pairs does not
//! depend on the thread count.

use super::rows::NeighbourRows;
use crate::domain::Domain;
use crate::sph::kernel::SUPPORT;
use glam::DVec3;
use rayon::prelude::*;

/// Most particles in a leaf.
const LEAF: usize = 8;

#[derive(Clone, Copy, Debug, Default)]
struct Node {
    lo: DVec3,
    hi: DVec3,
    h_max: f64,
    /// members[start..end] lie below this node.
    start: u32,
    end: u32,
    /// Children (0: a leaf; the root is node 0, so 0 is never a child).
    left: u32,
    right: u32,
}

pub struct SmoothingTree {
    domain: Domain,
    nodes: Vec<Node>,
    members: Vec<u32>,
    /// Position and h of members[s] at the build, in member order: a leaf's scan reads
    /// them contiguously, not scattered over the particle arrays.
    member_pos: Vec<DVec3>,
    member_h: Vec<f64>,
}

/// A pair found by a query: j, its place among the tree's members (`slot`), dx = x - x_j
/// (minimum image) and r2 = |dx|^2.
#[derive(Clone, Copy, Debug)]
pub struct TreePair {
    pub j: usize,
    pub slot: u32,
    pub dx: DVec3,
    pub r2: f64,
}

impl SmoothingTree {
    /// The tree over `members` (indices into `pos` and `h`).
    pub fn build(domain: &Domain, pos: &[DVec3], h: &[f64], members: &[u32]) -> SmoothingTree {
        let mut members = members.to_vec();
        let mut nodes = vec![Node::default(); node_count(members.len())];
        if !members.is_empty() {
            let at = Subtree { index: 0, start: 0 };
            split(pos, h, &mut nodes, &mut members, at);
        }
        SmoothingTree {
            domain: *domain,
            member_pos: members.par_iter().map(|&m| pos[m as usize]).collect(),
            member_h: members.par_iter().map(|&m| h[m as usize]).collect(),
            nodes,
            members,
        }
    }

    /// The members in tree order: a pair's `slot` indexes this.
    pub fn members(&self) -> &[u32] {
        &self.members
    }

    /// Squared distance from x to node n's box (minimum image in a periodic box).
    fn box_distance2(&self, n: &Node, x: DVec3) -> f64 {
        let centre = 0.5 * (n.lo + n.hi);
        let half = 0.5 * (n.hi - n.lo);
        let d = self.domain.separation(x, centre).abs() - half;
        d.max(DVec3::ZERO).length_squared()
    }

    /// `f(i, pairs)` for each particle i of `set` (at `pos[i]` with `h[i]`) over its pairs
    /// (as [`Self::pairs_into`], i itself left out), in parallel over fixed chunks of the set;
    /// the results and each i's neighbours as one row, both in the set's order. Each i's
    /// pairs are found and summed by one worker, so nothing depends on the thread count.
    pub fn each_neighbourhood<R, F>(
        &self,
        set: &[u32],
        pos: &[DVec3],
        h: &[f64],
        f: F,
    ) -> (Vec<R>, NeighbourRows)
    where
        R: Send,
        F: Fn(usize, &[TreePair]) -> R + Sync,
    {
        const CHUNK: usize = 32;
        let chunks: Vec<(Vec<R>, NeighbourRows)> = set
            .par_chunks(CHUNK)
            .map(|chunk| {
                let (mut stack, mut found) = (Vec::new(), Vec::new());
                let mut rows = NeighbourRows::default();
                let out = chunk
                    .iter()
                    .map(|&i| {
                        let i = i as usize;
                        self.pairs_into(pos[i], h[i], &mut stack, &mut found);
                        found.retain(|pair| pair.j != i);
                        rows.push_row(found.iter().map(|pair| pair.j as u32));
                        f(i, &found)
                    })
                    .collect();
                (out, rows)
            })
            .collect();
        let (results, rows): (Vec<Vec<R>>, Vec<NeighbourRows>) = chunks.into_iter().unzip();
        let out = results.into_iter().flatten().collect();
        (out, NeighbourRows::join(rows))
    }

    /// Every member j with r < 2 max(h, h_j) from x (x_j and h_j as at the build), in tree
    /// order, into `out` (cleared first), with `stack` as the walk's: a pass over many
    /// particles keeps both and allocates nothing per particle.
    pub fn pairs_into(&self, x: DVec3, h: f64, stack: &mut Vec<u32>, out: &mut Vec<TreePair>) {
        out.clear();
        stack.clear();
        if self.nodes.is_empty() {
            return;
        }
        stack.push(0);
        while let Some(k) = stack.pop() {
            let n = &self.nodes[k as usize];
            let reach = SUPPORT * h.max(n.h_max);
            if self.box_distance2(n, x) >= reach * reach {
                continue;
            }
            if n.left == 0 {
                for s in n.start as usize..n.end as usize {
                    let dx = self.domain.separation(x, self.member_pos[s]);
                    let r2 = dx.length_squared();
                    let reach = SUPPORT * h.max(self.member_h[s]);
                    if r2 < reach * reach {
                        out.push(TreePair {
                            j: self.members[s] as usize,
                            slot: s as u32,
                            dx,
                            r2,
                        });
                    }
                }
            } else {
                stack.push(n.right);
                stack.push(n.left);
            }
        }
    }
}

/// Nodes of a tree over n members: the split halves them, floor(n / 2) to the left.
fn node_count(n: usize) -> usize {
    if n > LEAF {
        1 + node_count(n / 2) + node_count(n - n / 2)
    } else {
        1
    }
}

/// Fewest members a subtree is split in parallel with its sibling: below it the work is
/// too small to share.
const PARALLEL_SPLIT: usize = 4096;

/// Where a subtree lies in the whole tree: its root's node index and its first member.
#[derive(Clone, Copy)]
struct Subtree {
    index: u32,
    start: u32,
}

/// The subtree over `members` (the whole tree's `at.start..`) into `nodes`, its nodes in
/// preorder from `at.index` (the root, then the left subtree, then the right), the layout
/// a sequential build gives whatever the threads.
fn split(pos: &[DVec3], h: &[f64], nodes: &mut [Node], members: &mut [u32], at: Subtree) {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    let mut h_max: f64 = 0.0;
    for &m in members.iter() {
        lo = lo.min(pos[m as usize]);
        hi = hi.max(pos[m as usize]);
        h_max = h_max.max(h[m as usize]);
    }
    let n = members.len();
    let (node, below) = nodes.split_first_mut().expect("a node per subtree");
    *node = Node {
        lo,
        hi,
        h_max,
        start: at.start,
        end: at.start + n as u32,
        left: 0,
        right: 0,
    };
    if n <= LEAF {
        return;
    }
    let extent = hi - lo;
    let axis = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    let mid = n / 2;
    // ties broken by index, so the tree depends on positions alone
    members.select_nth_unstable_by(mid, |&a, &b| {
        pos[a as usize][axis]
            .total_cmp(&pos[b as usize][axis])
            .then(a.cmp(&b))
    });
    let left_nodes = node_count(mid);
    let left = Subtree {
        index: at.index + 1,
        start: at.start,
    };
    let right = Subtree {
        index: left.index + left_nodes as u32,
        start: at.start + mid as u32,
    };
    (node.left, node.right) = (left.index, right.index);
    let (left_tree, right_tree) = below.split_at_mut(left_nodes);
    let (left_members, right_members) = members.split_at_mut(mid);
    if n >= PARALLEL_SPLIT {
        rayon::join(
            || split(pos, h, left_tree, left_members, left),
            || split(pos, h, right_tree, right_members, right),
        );
    } else {
        split(pos, h, left_tree, left_members, left);
        split(pos, h, right_tree, right_members, right);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbours::tests::{lcg, random_points};

    /// Against a brute-force loop over every pair, in an isolated and a periodic box, with
    /// a few particles of very large h far from the rest (the case a widened grid search
    /// misses).
    #[test]
    fn finds_every_pair_within_twice_the_larger_h() {
        for domain in [Domain::isolated(), Domain::periodic(DVec3::ONE)] {
            let mut s = 17u64;
            let n = 1200;
            let pos = random_points(&mut s, n, DVec3::ONE);
            let mut h: Vec<f64> = (0..n).map(|_| 0.01 + 0.04 * lcg(&mut s)).collect();
            for k in (0..n).step_by(150) {
                h[k] = 0.2;
            }
            let members: Vec<u32> = (0..n as u32).collect();
            let tree = SmoothingTree::build(&domain, &pos, &h, &members);
            for i in (0..n).step_by(13) {
                let mut pairs = Vec::new();
                tree.pairs_into(pos[i], h[i], &mut Vec::new(), &mut pairs);
                let mut found: Vec<usize> = pairs
                    .iter()
                    .map(|p| {
                        let dx = domain.separation(pos[i], pos[p.j]);
                        assert!((p.dx - dx).length() < 1e-15 && p.r2 == p.dx.length_squared());
                        p.j
                    })
                    .collect();
                found.sort_unstable();
                let expect: Vec<usize> = (0..n)
                    .filter(|&j| {
                        domain.separation(pos[i], pos[j]).length() < SUPPORT * h[i].max(h[j])
                    })
                    .collect();
                assert_eq!(found, expect, "i = {i}");
            }
        }
    }

    /// The tree as one thread builds it, node by node in preorder (pushed as visited).
    fn sequential(pos: &[DVec3], h: &[f64], members: &mut [u32], nodes: &mut Vec<Node>) -> u32 {
        let index = nodes.len() as u32;
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        let mut h_max: f64 = 0.0;
        for &m in members.iter() {
            (lo, hi) = (lo.min(pos[m as usize]), hi.max(pos[m as usize]));
            h_max = h_max.max(h[m as usize]);
        }
        nodes.push(Node {
            lo,
            hi,
            h_max,
            start: 0,
            end: members.len() as u32,
            left: 0,
            right: 0,
        });
        if members.len() > LEAF {
            let e = hi - lo;
            let axis = if e.x >= e.y && e.x >= e.z {
                0
            } else if e.y >= e.z {
                1
            } else {
                2
            };
            let mid = members.len() / 2;
            members.select_nth_unstable_by(mid, |&a, &b| {
                pos[a as usize][axis]
                    .total_cmp(&pos[b as usize][axis])
                    .then(a.cmp(&b))
            });
            let (l, r) = members.split_at_mut(mid);
            let left = sequential(pos, h, l, nodes);
            let right = sequential(pos, h, r, nodes);
            (nodes[index as usize].left, nodes[index as usize].right) = (left, right);
        }
        index
    }

    /// The parallel build's nodes and member order are the one-thread build's, bit for
    /// bit (the reference keeps each node's member count, not its offset).
    #[test]
    fn the_parallel_build_is_the_sequential_one() {
        let mut s = 5u64;
        let n = 3 * PARALLEL_SPLIT + 17;
        let pos = random_points(&mut s, n, DVec3::ONE);
        let h: Vec<f64> = (0..n).map(|_| 0.01 + 0.04 * lcg(&mut s)).collect();
        let members: Vec<u32> = (0..n as u32).rev().collect();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(4)
            .build()
            .unwrap();
        let tree = pool.install(|| SmoothingTree::build(&Domain::isolated(), &pos, &h, &members));
        let (mut order, mut nodes) = (members.clone(), Vec::new());
        sequential(&pos, &h, &mut order, &mut nodes);
        assert_eq!(tree.members, order);
        assert_eq!(tree.nodes.len(), nodes.len());
        for (k, (a, b)) in tree.nodes.iter().zip(&nodes).enumerate() {
            let same = a.lo == b.lo && a.hi == b.hi && a.h_max.to_bits() == b.h_max.to_bits();
            assert!(same && a.end - a.start == b.end - b.start, "node {k}");
            assert_eq!((a.left, a.right), (b.left, b.right), "node {k}");
        }
    }
}
