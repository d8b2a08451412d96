//! Contour surgery (Waugh & Plumb 1994; thesis §2.1, §3.4): the tracers inserted into a
//! contour's long gaps, and beyond the thesis the crowded tracers removed and thin filaments
//! cut, so a contour stays resolved as the flow stretches it.
//!
//! - Insertion: where two neighbours on a contour are farther apart than
//!   `insert_spacing` (0: twice the contour's initial mean spacing), a tracer is put at the
//!   midpoint, with velocity and u the pair's mean (eq. 2.3) or the gas's interpolated
//!   there (`velsmooth`, eq. 2.4), and mass `tracer_mass` (or `tracer_mass_fraction` of
//!   the neighbours' mean mass when that is 0). Its SPH terms come from a tracer pass at
//!   once; its gravity is the neighbours' mean until the next step evaluates its own.
//! - Removal (beyond the thesis, its ch. 6; Dritschel's node redistribution): a tracer
//!   member closer to both neighbours than `remove_spacing` (0: an eighth of the insertion
//!   spacing) is taken out of the contour and the run; the length that takes away,
//!   |a - t| + |t - b| - |a - b|, is logged. No contour drops below three members.
//! - Filament cutting (Dritschel 1988's surgery; `filament_cutoff` > 0): where two members
//!   at least `FILAMENT_MIN_GAP` apart along the chain come closer than the cutoff, the
//!   chain is cut there and rejoined across the gap; the shorter loop, the thin filament, is
//!   dropped (its tracers leave the run) and its length logged as removed. One cut per
//!   contour per step.
//! - A cap, `max_tracers`, on the tracers in the run: insertion stops there, with one log
//!   line each time it starts to bind.

use super::contour::{closed_length, index_of_ids, Contour, Insertion, SurgeryCount};
use crate::backend::TracerFields;
use crate::config::{ContourParams, InitialVelocity};
use crate::domain::Domain;
use crate::particles::{Kind, Particles};
use std::collections::HashMap;

/// Where each contour needs a tracer (scanning members in order), up to `room` in all.
/// Returns the insertions and whether the cap stopped any.
pub fn plan_insertions(
    contours: &[Contour],
    cfg: &ContourParams,
    domain: &Domain,
    p: &Particles,
    room: usize,
) -> (Vec<Insertion>, bool) {
    let index = index_of_ids(p);
    let mut out = Vec::new();
    let mut capped = false;
    for (c, contour) in contours.iter().enumerate() {
        let n = contour.members.len();
        for k in 0..n {
            let (a, b) = (
                index[&contour.members[k]],
                index[&contour.members[(k + 1) % n]],
            );
            let d = domain.separation(p.pos[b], p.pos[a]);
            if d.length() <= contour.insert_spacing {
                continue;
            }
            if out.len() >= room {
                capped = true;
                continue;
            }
            let mass = if cfg.tracer_mass > 0.0 {
                cfg.tracer_mass
            } else {
                cfg.tracer_mass_fraction * 0.5 * (p.mass[a] + p.mass[b])
            };
            out.push(Insertion {
                contour: c,
                after: k,
                pos: domain.wrap(p.pos[a] + 0.5 * d),
                pair_vel: 0.5 * (p.vel[a] + p.vel[b]),
                pair_u: 0.5 * (p.u[a] + p.u[b]),
                pair_grav: 0.5 * (p.acc_grav[a] + p.acc_grav[b]),
                pair_potential: 0.5 * (p.potential[a] + p.potential[b]),
                mass,
            });
        }
    }
    (out, capped)
}

/// Put the planned tracers into the particles (appended, IDs from `next_id`) and the
/// contours (after their planned member); velocities and u as the pairs give them.
/// Returns the new particles' indices, in plan order.
pub fn insert(
    contours: &mut [Contour],
    plan: &[Insertion],
    p: &mut Particles,
    next_id: &mut u64,
) -> Vec<usize> {
    let mut new = Vec::with_capacity(plan.len());
    let mut ids_by_contour: Vec<Vec<(usize, u64)>> = vec![Vec::new(); contours.len()];
    for ins in plan {
        let id = *next_id;
        *next_id += 1;
        let i = p.len();
        new.push(i);
        p.push(
            id,
            Kind::Tracer,
            ins.mass,
            ins.pos,
            ins.pair_vel,
            ins.pair_u,
        );
        p.acc_grav[i] = ins.pair_grav;
        p.potential[i] = ins.pair_potential;
        ids_by_contour[ins.contour].push((ins.after, id));
    }
    for (c, list) in ids_by_contour.into_iter().enumerate() {
        if list.is_empty() {
            continue;
        }
        contours[c].inserted += list.len() as u64;
        let old = std::mem::take(&mut contours[c].members);
        let mut members = Vec::with_capacity(old.len() + list.len());
        let mut it = list.into_iter().peekable();
        for (k, id) in old.into_iter().enumerate() {
            members.push(id);
            while let Some(&(after, new_id)) = it.peek() {
                if after != k {
                    break;
                }
                members.push(new_id);
                it.next();
            }
        }
        contours[c].members = members;
    }
    new
}

/// With `velsmooth`, give the new tracers the gas's interpolated velocity and u (eq. 2.4,
/// as the thesis: not normalised) from a tracer pass that saw them.
pub fn apply_initial_velocity(
    mode: InitialVelocity,
    new: &[usize],
    fields: &TracerFields,
    p: &mut Particles,
) {
    if mode != InitialVelocity::Velsmooth {
        return;
    }
    let slot: HashMap<u32, usize> = fields
        .index
        .iter()
        .enumerate()
        .map(|(k, &i)| (i, k))
        .collect();
    for &i in new {
        if let Some(&k) = slot.get(&(i as u32)) {
            p.vel[i] = fields.vel[k];
            p.u[i] = fields.u[k];
        }
    }
}

/// Take out tracer members closer than `remove_spacing` to both neighbours (never below
/// three members, never two neighbours in one pass); returns the particle IDs to delete
/// and this step's counts per contour.
pub fn remove_crowded(
    contours: &mut [Contour],
    domain: &Domain,
    p: &Particles,
) -> (Vec<u64>, Vec<SurgeryCount>) {
    let index = index_of_ids(p);
    let mut gone = Vec::new();
    let mut counts = vec![SurgeryCount::default(); contours.len()];
    for (c, contour) in contours.iter_mut().enumerate() {
        let n = contour.members.len();
        let mut keep = vec![true; n];
        let mut left = n;
        for k in 0..n {
            if left <= 3 {
                break;
            }
            let t = index[&contour.members[k]];
            if p.kind[t] != Kind::Tracer {
                continue;
            }
            let (ka, kb) = ((k + n - 1) % n, (k + 1) % n);
            if !keep[ka] || !keep[kb] {
                continue;
            }
            let (a, b) = (index[&contour.members[ka]], index[&contour.members[kb]]);
            let da = domain.separation(p.pos[t], p.pos[a]).length();
            let db = domain.separation(p.pos[b], p.pos[t]).length();
            if da < contour.remove_spacing && db < contour.remove_spacing {
                let dab = domain.separation(p.pos[b], p.pos[a]).length();
                keep[k] = false;
                left -= 1;
                counts[c].removed += 1;
                counts[c].length_removed += da + db - dab;
                gone.push(contour.members[k]);
            }
        }
        if counts[c].removed > 0 {
            let mut k = 0;
            contour.members.retain(|_| {
                k += 1;
                keep[k - 1]
            });
            contour.removed += counts[c].removed;
            contour.length_removed += counts[c].length_removed;
        }
    }
    (gone, counts)
}

/// Members that must lie between two close members along the chain for a filament cut.
pub const FILAMENT_MIN_GAP: usize = 4;

/// The filament cut (module doc) on each contour: returns the particle IDs of the dropped
/// tracers and adds the cut length to `counts`.
pub fn cut_filaments(
    contours: &mut [Contour],
    cutoff: f64,
    domain: &Domain,
    p: &Particles,
    counts: &mut [SurgeryCount],
) -> Vec<u64> {
    let index = index_of_ids(p);
    let mut gone = Vec::new();
    for (c, contour) in contours.iter_mut().enumerate() {
        let n = contour.members.len();
        if n < 2 * FILAMENT_MIN_GAP + 2 {
            continue;
        }
        let pos = contour.positions(p, &index);
        let members: Vec<u32> = (0..n as u32).collect();
        let grid = crate::neighbours::CellGrid::build(
            &if domain.periodic {
                *domain
            } else {
                Domain::isolated()
            },
            &pos,
            &members,
            cutoff,
        );
        // the first close pair (i < j) in chain order that is far apart along the chain
        let cut = pos.iter().enumerate().find_map(|(i, &x)| {
            let mut best: Option<usize> = None;
            grid.for_each_within(x, cutoff, |j, _, _| {
                let j = j as usize;
                let along = j.abs_diff(i).min(n - j.abs_diff(i));
                if j > i && along > FILAMENT_MIN_GAP && best.is_none_or(|b| j < b) {
                    best = Some(j);
                }
            });
            best.map(|j| (i, j))
        });
        let Some((i, j)) = cut else { continue };
        // two loops: i -> j+1 .. (wrapping) and i+1 .. j; keep the longer
        let outer: Vec<u64> = contour.members[..=i]
            .iter()
            .chain(&contour.members[j + 1..])
            .copied()
            .collect();
        let inner: Vec<u64> = contour.members[i + 1..=j].to_vec();
        let loop_length = |ids: &[u64]| {
            closed_length(
                domain,
                &ids.iter().map(|id| p.pos[index[id]]).collect::<Vec<_>>(),
            )
        };
        let before = closed_length(domain, &pos);
        let (keep, drop) = if loop_length(&outer) >= loop_length(&inner) {
            (outer, inner)
        } else {
            (inner, outer)
        };
        if keep.len() < 3 {
            continue;
        }
        let removed_length = before - loop_length(&keep);
        for id in &drop {
            if p.kind[index[id]] == Kind::Tracer {
                gone.push(*id);
                counts[c].removed += 1;
                contour.removed += 1;
            }
        }
        counts[c].length_removed += removed_length;
        contour.length_removed += removed_length;
        contour.members = keep;
    }
    gone
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ContourSelection;
    use crate::tracers::contour::select;
    use crate::tracers::contour::tests::circle;
    use glam::DVec3;

    /// Insertion splits every long gap at its midpoint and keeps the chain closed and in
    /// order; removal takes a crowded tracer out and accounts for the length.
    #[test]
    fn insertion_and_removal_keep_the_chain() {
        let mut p = circle(6, 1.0);
        let domain = Domain::isolated();
        let cfg = ContourParams {
            selection: ContourSelection::Ids,
            ids: vec![vec![0, 1, 2, 3, 4, 5]],
            insert_spacing: 0.6,
            tracer_mass_fraction: 1e-3,
            ..Default::default()
        };
        let mut cs = select(&cfg, &domain, &p).unwrap();
        let (plan, capped) = plan_insertions(&cs, &cfg, &domain, &p, 100);
        assert_eq!(plan.len(), 6);
        assert!(!capped);
        let mut next = 100;
        let new = insert(&mut cs, &plan, &mut p, &mut next);
        assert_eq!(new.len(), 6);
        assert_eq!(
            cs[0].members,
            vec![0, 100, 1, 101, 2, 102, 3, 103, 4, 104, 5, 105]
        );
        // velocities: the pairwise mean (eq. 2.3)
        assert_eq!(p.vel[new[5]], DVec3::new(0.0, 0.0, 2.5));
        assert!((p.mass[new[0]] - 1e-3).abs() < 1e-15);
        // the cap binds
        let (plan, capped) = plan_insertions(&cs, &cfg, &domain, &p, 0);
        assert!(plan.is_empty() && !capped, "no gap is long now");
        // move tracer 102 onto the chord between 2 and 3, close to both: it goes
        let index = index_of_ids(&p);
        let before = cs[0].length(&domain, &p, &index);
        let (i2, i3, it) = (index[&2], index[&3], index[&102]);
        p.pos[i3] = p.pos[i2] + 0.02 * (p.pos[i3] - p.pos[i2]).normalize();
        p.pos[it] = 0.5 * (p.pos[i2] + p.pos[i3]) + DVec3::new(0.0, 0.0, 0.001);
        let moved = cs[0].length(&domain, &p, &index);
        cs[0].remove_spacing = 0.05;
        let (gone, counts) = remove_crowded(&mut cs, &domain, &p);
        assert_eq!(gone, vec![102]);
        assert_eq!(counts[0].removed, 1);
        let after = cs[0].length(&domain, &p, &index);
        assert!((moved - after - counts[0].length_removed).abs() < 1e-12);
        assert!(before > after);
        assert_eq!(cs[0].members.len(), 11);
    }

    /// A loop with a long thin filament: the cut drops the filament, keeps the loop, and
    /// logs the length it took.
    #[test]
    fn filament_is_cut_off() {
        let mut p = Particles::default();
        let domain = Domain::isolated();
        // a square of side 1 (members 0..8), then out along y = 1.0 to x = 3 and back along
        // y = 1.01: the filament's two sides are 0.01 apart
        let mut pts = vec![];
        for k in 0..4 {
            pts.push(DVec3::new(0.25 * k as f64, 0.0, 0.0));
        }
        for k in 0..4 {
            pts.push(DVec3::new(1.0, 0.25 * k as f64, 0.0));
        }
        for k in 0..9 {
            pts.push(DVec3::new(1.0 + 0.25 * k as f64, 1.0, 0.0));
        }
        for k in (0..9).rev() {
            pts.push(DVec3::new(1.0 + 0.25 * k as f64, 1.01, 0.0));
        }
        pts.push(DVec3::new(0.5, 1.01, 0.0));
        pts.push(DVec3::new(0.0, 1.01, 0.0));
        pts.push(DVec3::new(0.0, 0.5, 0.0));
        for (k, &x) in pts.iter().enumerate() {
            let kind = if k % 2 == 0 { Kind::Gas } else { Kind::Tracer };
            p.push(k as u64, kind, 1.0, x, DVec3::ZERO, 1.0);
        }
        let ids: Vec<u64> = (0..pts.len() as u64).collect();
        let mut cs = vec![Contour {
            id: 0,
            members: ids,
            insert_spacing: 1.0,
            remove_spacing: 0.0,
            inserted: 0,
            removed: 0,
            length_removed: 0.0,
        }];
        let index = index_of_ids(&p);
        let before = cs[0].length(&domain, &p, &index);
        let mut counts = vec![SurgeryCount::default()];
        let gone = cut_filaments(&mut cs, 0.05, &domain, &p, &mut counts);
        let after = cs[0].length(&domain, &p, &index);
        assert!((before - after - counts[0].length_removed).abs() < 1e-12);
        assert!(
            before - after > 3.5,
            "the filament (about 4 long) is gone: {before} -> {after}"
        );
        assert!(!gone.is_empty() && gone.iter().all(|id| id % 2 == 1));
        assert!(cs[0].members.len() >= 3);
    }
}
