//! The pair-gravity pass on the device: the short-range pair sums of P3M
//! (gravity/pp.wgsl), which add a level's mesh field at their targets in the same pass
//! where AP3M asks it (`MeshOps::mesh_and_pair_field`), their sources read where the
//! mesh assignment left them (mesh.rs) where they are its sources. Over a batch, each
//! member has its own pair grid.

use super::batch::{
    split, Layout, MemberId, PairMesh, PairRequest, PairSources, PairTargetRows, ReplyBody, Request,
};
use super::layout::{f32x3, Body, GridUniform, MeshUniform, PpField, PpTarget, PpUniform, NO_ROW};
use super::member::{Assigned, MemberHost};
use super::{rows, Device, Link, Pass};
use crate::gravity::pp::PpKernel;
use crate::gravity::softening;
use crate::gravity::{MeshAt, PairTargets};
use crate::neighbours::CellGrid;
use crate::Result;
use glam::DVec3;

/// Intervals of the S2 table of the pair-gravity kernel (as PpTable).
const PP_TABLE: usize = 4096;

/// S2 of softening 1 as (F/r, phi), sampled in r^2 in f64 (as PpTable's table): S2 of
/// any softening s is this scaled (gravity/pp.wgsl), so one table serves every kernel.
fn pp_table() -> Vec<[f32; 2]> {
    let dx = 1.0 / PP_TABLE as f64;
    (0..=PP_TABLE)
        .map(|k| {
            let r = (k as f64 * dx).sqrt().max(1e-9);
            [
                softening::force_over_r(r, 1.0) as f32,
                softening::potential(r, 1.0) as f32,
            ]
        })
        .collect()
}

fn pp_uniform(kernel: &PpKernel, n_targets: usize) -> PpUniform {
    let (eps, a) = (kernel.eps, kernel.a_mesh);
    PpUniform {
        eps2: (eps * eps) as f32,
        a2: (a * a) as f32,
        range2: (kernel.range() * kernel.range()) as f32,
        inv_dx_eps: (PP_TABLE as f64 / (eps * eps)) as f32,
        inv_dx_a: (PP_TABLE as f64 / (a * a)) as f32,
        n_targets: n_targets as u32,
        table_len: PP_TABLE as u32,
        n_pair: n_targets as u32,
        inv_eps: (1.0 / eps) as f32,
        inv_eps3: (1.0 / (eps * eps * eps)) as f32,
        inv_a: (1.0 / a) as f32,
        inv_a3: (1.0 / (a * a * a)) as f32,
        shift: [0.0; 3],
        src_from: NO_ROW,
        order_at: NO_ROW,
        slots_at: NO_ROW,
        with_mesh: 0,
        _pad2: 0,
        to_mesh: [0.0; 3],
        _pad3: 0,
    }
}

/// A pair pass's layout, pair index, sources and mesh nodes (`Device::pair_layout`).
type PairLayout = (Layout, Vec<u32>, u32, u32);

/// How the device's pair sources are placed: relative to the grid origin (sent), or
/// relative to the origin the assignment placed them from (the mesh's, or the gas
/// grid's where it read the gas) and then shifted in f32 (read from the assignment).
#[derive(Clone, Copy)]
enum Frame {
    Grid(DVec3),
    Shifted(DVec3, [f32; 3]),
}

impl Frame {
    /// A point as the device holds the sources: a target that coincides with a source
    /// gets that source's f32 position exactly, so the pair kernel finds r = 0.
    fn place(self, x: DVec3) -> [f32; 3] {
        match self {
            Frame::Grid(origin) => f32x3(x - origin),
            Frame::Shifted(origin, s) => {
                let v = f32x3(x - origin);
                [v[0] + s[0], v[1] + s[1], v[2] + s[2]]
            }
        }
    }
}

/// The pair pass's targets: grid slots where the caller's `as_sources` holds (each
/// target at its source's position, with its mass), else rows in the sources' frame.
fn target_rows(grid: &CellGrid, mass: &[f64], t: PairTargets, frame: Frame) -> PairTargetRows {
    if let Some(ks) = t.as_sources {
        let members = grid.members();
        // members index `mass`, and may be a part of it
        let mut slot_of = vec![u32::MAX; mass.len()];
        for (s, &k) in members.iter().enumerate() {
            slot_of[k as usize] = s as u32;
        }
        let sorted = grid.sorted_pos();
        let slots: Option<Vec<u32>> = ks
            .iter()
            .zip(t.pos.iter().zip(t.self_mass))
            .map(|(&k, (x, &m))| {
                let s = *slot_of.get(k as usize)?;
                (s != u32::MAX && sorted[s as usize] == *x && mass[k as usize] == m).then_some(s)
            })
            .collect();
        if let Some(slots) = slots.filter(|s| s.len() == t.pos.len()) {
            return PairTargetRows::Slots(slots);
        }
    }
    PairTargetRows::Rows(
        t.pos
            .iter()
            .zip(t.self_mass)
            .map(|(&x, &m)| PpTarget {
                pos: frame.place(x),
                self_mass: m as f32,
            })
            .collect(),
    )
}

impl MemberHost {
    /// The assignment's sources, where they are the sources on `grid` (in its member
    /// order, with these masses): the device then reads them where they are, moved from
    /// the origin they were placed from to the grid's by `shift`.
    fn assigned_sources(&self, grid: &CellGrid, mass: &[f64]) -> Option<(&Assigned, [f32; 3])> {
        let a = self.assigned.as_ref()?;
        let members = grid.members();
        let same = a.pos.len() == members.len()
            && a.mass[..] == *mass
            && grid
                .sorted_pos()
                .iter()
                .zip(members)
                .all(|(x, &k)| a.pos[k as usize] == *x);
        same.then(|| (a, f32x3(a.from - grid.origin())))
    }

    /// Short-range pair gravity per unit G at `targets` from the sources on `grid`, and
    /// the number of pairs summed. The sources come from the mesh assignment where they
    /// are its sources, and the targets from the sources where they are sources.
    pub(super) fn short_range_gravity(
        &mut self,
        link: &mut dyn Link,
        kernel: PpKernel,
        grid: &CellGrid,
        mass: &[f64],
        targets: PairTargets,
    ) -> Result<(Vec<(DVec3, f64)>, u64)> {
        let request = self.pair_request(kernel, grid, mass, targets);
        self.pair_call(link, request)
    }

    /// As `short_range_gravity` at the first `n_pair` targets, with the level's mesh
    /// field added at every target in the same pass (`MeshOps::mesh_and_pair_field`).
    #[allow(clippy::too_many_arguments)] // the pair pass's inputs and the level's mesh
    pub(super) fn mesh_and_pair_field(
        &mut self,
        link: &mut dyn Link,
        kernel: PpKernel,
        grid: &CellGrid,
        mass: &[f64],
        targets: PairTargets,
        n_pair: usize,
        at: MeshAt,
    ) -> Result<(Vec<(DVec3, f64)>, u64)> {
        let n_targets = targets.pos.len();
        let mut request = self.pair_request(kernel, grid, mass, targets);
        request.pp.n_pair = n_pair as u32;
        request.pp.with_mesh = 1;
        request.pp.to_mesh = f32x3(grid.origin() - at.geom.origin);
        request.mesh = Some(PairMesh {
            mesh: MeshUniform::new(at.geom, at.scheme, n_targets, 1.0),
            fields: at.fields.iter().map(|f| f.map(|x| x as f32)).collect(),
        });
        self.pair_call(link, request)
    }

    /// A pair pass's request: the sources read from the assignment where they are its
    /// sources (else sent in the grid's frame), the targets read from the sources where
    /// the caller says they are sources (else sent in the sources' frame).
    fn pair_request(
        &self,
        kernel: PpKernel,
        grid: &CellGrid,
        mass: &[f64],
        targets: PairTargets,
    ) -> PairRequest {
        let mut pp = pp_uniform(&kernel, targets.pos.len());
        let (sources, frame) = match self.assigned_sources(grid, mass) {
            Some((a, shift)) => {
                pp.shift = shift;
                let order = match &a.row_of {
                    Some(row_of) => grid.members().iter().map(|&k| row_of[k as usize]).collect(),
                    None => grid.members().to_vec(),
                };
                let sources = PairSources::Assigned {
                    generation: a.generation,
                    order,
                };
                (sources, Frame::Shifted(a.from, shift))
            }
            None => {
                let frame = Frame::Grid(grid.origin());
                let rows = grid
                    .sorted_pos()
                    .iter()
                    .zip(grid.members())
                    .map(|(&x, &k)| Body {
                        pos: frame.place(x),
                        mass: mass[k as usize] as f32,
                    })
                    .collect();
                (PairSources::Rows(rows), frame)
            }
        };
        PairRequest {
            pp,
            grid: GridUniform::new(grid),
            cell_start: grid.cell_start().to_vec(),
            sources,
            targets: target_rows(grid, mass, targets, frame),
            mesh: None,
        }
    }

    /// A pair request sent: the field at each target and the pairs summed.
    fn pair_call(
        &mut self,
        link: &mut dyn Link,
        request: PairRequest,
    ) -> Result<(Vec<(DVec3, f64)>, u64)> {
        let ReplyBody::Pairs { field, pairs } = self.call(link, Request::Pairs(request))? else {
            unreachable!("a pair reply")
        };
        let res = field.iter().map(|f| (f.acc(), f.phi as f64)).collect();
        Ok((res, pairs))
    }
}

impl Device {
    /// The members of a pair pass, each with its sources and targets in the batch's rows
    /// (and its mesh's nodes, where it sent them); the pair index (the source orders and
    /// target slots of the members that read theirs on the device); the sources and the
    /// mesh nodes of all members together.
    fn pair_layout(&self, batch: &[(MemberId, &PairRequest)]) -> Result<PairLayout> {
        let mut layout = Layout::default();
        let (mut first, mut first_cell, mut nodes) = (0u32, 0u32, 0u32);
        let mut index: Vec<u32> = Vec::new();
        for &(member, r) in batch {
            let mut pp = r.pp;
            if let PairSources::Assigned { generation, order } = &r.sources {
                pp.src_from = self
                    .mesh_cohort
                    .find(member, *generation, order.len() as u32)?;
                pp.order_at = index.len() as u32;
                index.extend_from_slice(order);
            }
            if let PairTargetRows::Slots(slots) = &r.targets {
                pp.slots_at = index.len() as u32;
                index.extend_from_slice(slots);
            }
            layout.push(r.targets.len(), |m| {
                m.grid = r.grid;
                m.pp = pp;
                m.first = first;
                m.first_cell = first_cell;
                if let Some(mesh) = &r.mesh {
                    m.mesh = mesh.mesh;
                    m.first_extra = nodes;
                }
            });
            first += r.sources.len() as u32;
            first_cell += r.cell_start.len() as u32;
            nodes += r.mesh.as_ref().map_or(0, |m| m.fields.len() as u32);
        }
        Ok((layout, index, first, nodes))
    }

    /// Short-range pair gravity of every member of `batch`, each from its own sources on
    /// its own grid with its own tables; the sources read from an assignment and the
    /// targets read from the sources gathered first.
    pub(super) fn pair_batch(
        &mut self,
        batch: &[(MemberId, &PairRequest)],
    ) -> Result<Vec<ReplyBody>> {
        let (layout, index, n_sources, nodes) = self.pair_layout(batch)?;
        let gathers = !index.is_empty();
        let new_table = !self.pp_table;
        let nt = layout.rows as u64;
        let field_bytes = nt * std::mem::size_of::<PpField>() as u64;
        let count_bytes = 8 * batch.len() as u64;
        let steps: &[(&str, usize)] = &[
            (
                "gather_sources",
                if gathers { n_sources as usize } else { 0 },
            ),
            ("gather_targets", if gathers { nt as usize } else { 0 }),
            ("short_range", nt as usize),
        ];
        let out = self.pass(
            Pass {
                family: |f| &f.gravity_pp,
                upload_group: None,
                clears: &[(|b| &b.pp_pairs, count_bytes)],
                steps,
                reads: &[
                    (|b| &b.pp_field, 0, field_bytes),
                    (|b| &b.pp_pairs, 0, count_bytes),
                ],
                phase: |t| &mut t.pp,
                kind: |k| &mut k.pair_gravity,
            },
            |up, b| {
                let cells: Vec<u32> = batch
                    .iter()
                    .zip(&layout.members)
                    .flat_map(|((_, r), m)| super::batch::shifted(&r.cell_start, m.first))
                    .collect();
                if new_table {
                    b.pp_table.write(up, &pp_table())?;
                }
                b.batch_u.write(up, &[layout.uniform(n_sources)])?;
                b.members.write(up, &layout.members)?;
                b.pp_cell_start.write(up, &cells)?;
                let body = std::mem::size_of::<Body>() as u64;
                b.pp_sorted.ensure(up.gpu, n_sources as u64 * body)?;
                b.pp_targets
                    .ensure(up.gpu, nt * std::mem::size_of::<PpTarget>() as u64)?;
                b.mesh_fields.ensure(up.gpu, 16 * nodes as u64)?;
                for ((_, r), m) in batch.iter().zip(&layout.members) {
                    if let Some(mesh) = &r.mesh {
                        b.mesh_fields
                            .write_at(up, 16 * m.first_extra as u64, &mesh.fields)?;
                    }
                    if let PairSources::Rows(rows) = &r.sources {
                        b.pp_sorted.write_at(up, m.first as u64 * body, rows)?;
                    }
                    if let PairTargetRows::Rows(rows) = &r.targets {
                        let at = m.first_row as u64 * std::mem::size_of::<PpTarget>() as u64;
                        b.pp_targets.write_at(up, at, rows)?;
                    }
                }
                // bound by the gathers; the assignment's sources stay as they are
                b.mesh_sources.ensure(up.gpu, 16)?;
                if gathers {
                    b.pp_index.write(up, &index)?;
                } else {
                    b.pp_index.ensure(up.gpu, 16)?;
                }
                b.pp_field.ensure(up.gpu, field_bytes)?;
                b.pp_pairs.ensure(up.gpu, count_bytes)
            },
        )?;
        self.pp_table = true;
        let counts = batch.iter().map(|(_, r)| r.targets.len());
        let (field, pairs): (Vec<PpField>, Vec<[u32; 2]>) = (rows(&out[0]), rows(&out[1]));
        Ok(split(&field, counts)
            .into_iter()
            .zip(pairs)
            .map(|(field, [lo, hi])| ReplyBody::Pairs {
                field,
                pairs: ((hi as u64) << 32) | lo as u64,
            })
            .collect())
    }
}
