//! The pair-gravity pass on the device: the short-range pair sums of P3M
//! (gravity/pp.wgsl), which add a level's mesh field at their targets in the same pass
//! where AP3M asks it (`MeshOps::mesh_and_pair_field`), their sources read where the
//! mesh assignment left them (mesh.rs) where they are its sources, and sorted into the
//! pair grid on the device: the host sends the grid's geometry, not its order or its
//! cell starts. Targets that are every source once are read from them and come back in
//! the sources' row order, with a bit each for whether they take the pair sum. Over a
//! batch, each member has its own pair grid.

use super::batch::{
    split, Layout, MemberId, PairMesh, PairRequest, PairSources, PairTargetRows, ReplyBody, Request,
};
use super::bindings::Buffers;
use super::layout::{f32x3, Body, GridUniform, MeshUniform, PpField, PpTarget, PpUniform, NO_ROW};
use super::member::{Assigned, HeldAcc, MemberHost};
use super::pipelines::cell_sort_steps;
use super::staging::Upload;
use super::{rows, Device, Link, Pass, Segment, Timed, SCAN_CHUNK};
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
        mask_at: NO_ROW,
        rows_at: NO_ROW,
        with_mesh: 0,
        all_rows: 0,
        to_mesh: [0.0; 3],
        sort: 0,
        hydro_from: NO_ROW,
        hydro_rows: 0,
        inv_g: 0.0,
        _pad: 0,
    }
}

/// A pair pass's layout (its cell entries in `layout.cells`), its pair index and its
/// sources and mesh nodes, all members together (`Device::pair_layout`).
struct PairLayout {
    layout: Layout,
    index: Vec<u32>,
    sources: u32,
    nodes: u32,
}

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

/// Where the targets are sources of the pass (the caller's `as_sources`, checked: each
/// target at its source's position, with its mass), the source row of each: its row in
/// the assignment where the sources are read from it (`assigned`), else its grid slot,
/// the order the sources are sent in.
fn rows_of_targets(
    grid: &CellGrid,
    mass: &[f64],
    t: PairTargets,
    assigned: Option<&Assigned>,
) -> Option<Vec<u32>> {
    let ks = t.as_sources?;
    let members = grid.members();
    let mut slot_of = vec![u32::MAX; mass.len()];
    for (s, &k) in members.iter().enumerate() {
        slot_of[k as usize] = s as u32;
    }
    let sorted = grid.sorted_pos();
    let row = |k: u32, s: u32| match assigned {
        Some(a) => a.row_of.as_ref().map_or(k, |r| r[k as usize]),
        None => s,
    };
    let found: Option<Vec<u32>> = ks
        .iter()
        .zip(t.pos.iter().zip(t.self_mass))
        .map(|(&k, (x, &m))| {
            let s = *slot_of.get(k as usize)?;
            let same = s != u32::MAX && sorted[s as usize] == *x && mass[k as usize] == m;
            same.then(|| row(k, s))
        })
        .collect();
    found.filter(|r| r.len() == t.pos.len())
}

/// The pair pass's targets and, where they come back in the sources' row order, the row
/// of each target: every source row in order where the targets are every source once
/// (with the mask of the rows that take the pair sum, the first `n_pair` targets'),
/// listed source rows where they are some of the sources, else rows in the sources'
/// frame.
fn target_rows(
    t: PairTargets,
    of_targets: Option<Vec<u32>>,
    n_sources: usize,
    n_pair: usize,
    frame: Frame,
) -> (PairTargetRows, Option<Vec<u32>>) {
    let Some(rows) = of_targets else {
        let placed = t.pos.iter().zip(t.self_mass).map(|(&x, &m)| PpTarget {
            pos: frame.place(x),
            self_mass: m as f32,
        });
        return (PairTargetRows::Rows(placed.collect()), None);
    };
    let mut seen = vec![false; n_sources];
    let every = rows.len() == n_sources
        && rows
            .iter()
            .all(|&r| !std::mem::replace(&mut seen[r as usize], true));
    if !every {
        return (PairTargetRows::SourceRows(rows), None);
    }
    let mask = (n_pair < rows.len()).then(|| {
        let mut words = vec![0u32; n_sources.div_ceil(32)];
        for &r in &rows[..n_pair] {
            words[r as usize / 32] |= 1 << (r % 32);
        }
        words
    });
    let n = n_sources as u32;
    (PairTargetRows::AllRows { n, mask }, Some(rows))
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
        let n_pair = targets.pos.len();
        let (request, order) = self.pair_request(kernel, grid, mass, targets, n_pair);
        self.pair_call(link, request, order)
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
        let (mut request, order) = self.pair_request(kernel, grid, mass, targets, n_pair);
        request.pp.with_mesh = 1;
        request.pp.to_mesh = f32x3(grid.origin() - at.geom.origin);
        request.mesh = Some(PairMesh {
            mesh: MeshUniform::new(at.geom, at.scheme, n_targets, 1.0),
            fields: at.fields.iter().map(|f| f.map(|x| x as f32)).collect(),
        });
        self.pair_call(link, request, order)
    }

    /// A pair pass's request, the first `n_pair` targets taking the pair sum: the
    /// sources read from the assignment where they are its sources (else sent in the
    /// grid's frame, in its order), the targets read from the sources where the caller
    /// says they are sources (else sent in the sources' frame); and where the targets
    /// come back in the sources' row order, the row of each.
    fn pair_request(
        &self,
        kernel: PpKernel,
        grid: &CellGrid,
        mass: &[f64],
        targets: PairTargets,
        n_pair: usize,
    ) -> (PairRequest, Option<Vec<u32>>) {
        let mut pp = pp_uniform(&kernel, targets.pos.len());
        pp.n_pair = n_pair as u32;
        let assigned = self.assigned_sources(grid, mass);
        let (sources, frame) = match assigned {
            Some((a, shift)) => {
                pp.shift = shift;
                pp.sort = 1;
                let n = a.pos.len() as u32;
                let sources = PairSources::Assigned {
                    generation: a.generation,
                    n,
                };
                (sources, Frame::Shifted(a.from, shift))
            }
            None => {
                let frame = Frame::Grid(grid.origin());
                let placed = grid.sorted_pos().iter().zip(grid.members());
                let rows = placed.map(|(&x, &k)| Body {
                    pos: frame.place(x),
                    mass: mass[k as usize] as f32,
                });
                let sources = PairSources::Rows {
                    rows: rows.collect(),
                    cell_start: grid.cell_start().to_vec(),
                };
                (sources, frame)
            }
        };
        let of_targets = rows_of_targets(grid, mass, targets, assigned.map(|(a, _)| a));
        let n_sources = grid.members().len();
        let (targets, order) = target_rows(targets, of_targets, n_sources, n_pair, frame);
        let every_gas =
            order.is_some() && assigned.is_some_and(|(a, _)| a.gas == Some(self.generation));
        let request = PairRequest {
            pp,
            grid: GridUniform::new(grid),
            sources,
            targets,
            mesh: None,
            hydro: self.hydro_to_add(every_gas),
        };
        (request, order)
    }

    /// The held hydro accelerations a pair pass adds (the SPH pass's and 1/G), where
    /// they are held and its targets are `every_gas` particle once: every source a
    /// target, the sources the assignment's that read the gas of that pass first.
    fn hydro_to_add(&self, every_gas: bool) -> Option<(u64, f32)> {
        let inv_g = self.summed_inv_g?;
        (every_gas && self.held_acc == HeldAcc::OnDevice).then_some((self.generation, inv_g))
    }

    /// A pair request sent: the field at each target (at its row `order[j]` of the
    /// reply where the targets came back in row order) and the pairs summed.
    fn pair_call(
        &mut self,
        link: &mut dyn Link,
        request: PairRequest,
        order: Option<Vec<u32>>,
    ) -> Result<(Vec<(DVec3, f64)>, u64)> {
        let reply = self.call(link, Request::Pairs(request))?;
        let ReplyBody::Pairs {
            field,
            pairs,
            added_hydro,
        } = reply
        else {
            unreachable!("a pair reply")
        };
        if added_hydro {
            self.held_acc = HeldAcc::Added;
        }
        let at = |r: usize| (field[r].acc(), field[r].phi as f64);
        let res = match order {
            Some(order) => order.iter().map(|&r| at(r as usize)).collect(),
            None => (0..field.len()).map(at).collect(),
        };
        Ok((res, pairs))
    }
}

impl Device {
    /// The members of a pair pass, each with its sources and targets in the batch's rows
    /// (and its mesh's nodes, where it sent them); the pair index (the masks and target
    /// rows of the members that sent them); the sources, the cell entries and the mesh
    /// nodes of all members together.
    fn pair_layout(&mut self, batch: &[(MemberId, &PairRequest)]) -> Result<PairLayout> {
        let mut layout = Layout::default();
        let (mut first, mut first_cell, mut nodes) = (0u32, 0u32, 0u32);
        let mut index: Vec<u32> = Vec::new();
        for &(member, r) in batch {
            let mut pp = r.pp;
            if let PairSources::Assigned { generation, n } = r.sources {
                pp.src_from = self.mesh_cohort.find(member, generation, n)?;
            }
            let held = match r.hydro {
                Some((generation, _)) => self.held_for_pairs(member, generation, &r.targets)?,
                None => None,
            };
            if let (Some(gas), Some((_, inv_g))) = (held, r.hydro) {
                (pp.hydro_from, pp.hydro_rows, pp.inv_g) = (gas.first, gas.n, inv_g);
            }
            match &r.targets {
                PairTargetRows::Rows(_) => {}
                PairTargetRows::SourceRows(rows) => {
                    pp.rows_at = index.len() as u32;
                    index.extend_from_slice(rows);
                }
                PairTargetRows::AllRows { mask, .. } => {
                    pp.all_rows = 1;
                    if let Some(mask) = mask {
                        pp.mask_at = index.len() as u32;
                        index.extend_from_slice(mask);
                    }
                }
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
            first_cell += r.grid.cell_starts();
            nodes += r.mesh.as_ref().map_or(0, |m| m.fields.len() as u32);
        }
        layout.cells = first_cell;
        Ok(PairLayout {
            layout,
            index,
            sources: first,
            nodes,
        })
    }

    /// Short-range pair gravity of every member of `batch`, each from its own sources on
    /// its own grid with its own tables: the members whose sources are read from their
    /// assignments in one pass that sorts them into their grids, those sent theirs in
    /// grid order in another.
    pub(super) fn pair_batch(
        &mut self,
        batch: &[(MemberId, &PairRequest)],
    ) -> Result<Vec<ReplyBody>> {
        let sorts = |r: &PairRequest| matches!(r.sources, PairSources::Assigned { .. });
        let (read, sent): (Vec<_>, Vec<_>) = batch.iter().partition(|(_, r)| sorts(r));
        let mut from_read = self.pair_pass(&read, true)?.into_iter();
        let mut from_sent = self.pair_pass(&sent, false)?.into_iter();
        Ok(batch
            .iter()
            .map(|(_, r)| {
                let from = if sorts(r) {
                    &mut from_read
                } else {
                    &mut from_sent
                };
                from.next().expect("a reply for each member")
            })
            .collect())
    }

    /// One pair pass over `batch`, whose members' sources are all read from their
    /// assignments and sorted here (`sorts`) or all sent in grid order: the targets
    /// read from the sources gathered, then the sums.
    fn pair_pass(
        &mut self,
        batch: &[(MemberId, &PairRequest)],
        sorts: bool,
    ) -> Result<Vec<ReplyBody>> {
        if batch.is_empty() {
            return Ok(Vec::new());
        }
        let l = self.pair_layout(batch)?;
        let new_table = !self.pp_table;
        let (n, nt) = (l.sources as usize, l.layout.rows as u64);
        let field_bytes = nt * std::mem::size_of::<PpField>() as u64;
        let count_bytes = 8 * batch.len() as u64;
        let cell_bytes = 4 * l.layout.cells as u64;
        let gathers = batch.iter().any(|(_, r)| r.targets.is_read());
        let mut steps = Vec::with_capacity(8);
        if sorts {
            steps.extend(cell_sort_steps(n, l.layout.cells as usize));
        }
        steps.extend([
            ("gather_targets", if gathers { nt as usize } else { 0 }),
            ("short_range", nt as usize),
        ]);
        let out = self.pass(
            Pass {
                upload_group: None,
                clears: &[
                    (|b| &b.pp_pairs, count_bytes),
                    (|b| &b.sort_cell_count, if sorts { cell_bytes } else { 0 }),
                ],
                segments: &[Segment {
                    family: |f| &f.gravity_pp,
                    steps: &steps,
                    timed: Timed {
                        phase: |t| &mut t.pp,
                        kind: |k| &mut k.pair_gravity,
                    },
                }],
                reads: &[
                    (|b| &b.pp_field, 0, field_bytes),
                    (|b| &b.pp_pairs, 0, count_bytes),
                ],
            },
            |up, b| {
                if new_table {
                    b.pp_table.write(up, &pp_table())?;
                }
                b.batch_u.write(up, &[l.layout.uniform(l.sources)])?;
                b.members.write(up, &l.layout.members)?;
                pair_grids(up, b, batch, &l, sorts)?;
                pair_targets(up, b, batch, &l)?;
                // bound by the family; the held hydro accelerations stay as they are
                b.hydro_force.ensure(up.gpu, 16)?;
                b.pp_field.ensure(up.gpu, field_bytes)?;
                b.pp_pairs.ensure(up.gpu, count_bytes)
            },
        )?;
        self.pp_table = true;
        let counts = batch.iter().map(|(_, r)| r.targets.len());
        let (field, pairs): (Vec<PpField>, Vec<[u32; 2]>) = (rows(&out[0]), rows(&out[1]));
        let added = l.layout.members.iter().map(|m| m.pp.hydro_from != NO_ROW);
        Ok(split(&field, counts)
            .into_iter()
            .zip(pairs)
            .zip(added)
            .map(|((field, [lo, hi]), added_hydro)| ReplyBody::Pairs {
                field,
                pairs: ((hi as u64) << 32) | lo as u64,
                added_hydro,
            })
            .collect())
    }
}

/// The pair pass's grids: room for the sort's arrays and the sources in grid order
/// where it sorts them, else the members' sources in grid order and their cell starts.
fn pair_grids(
    up: &mut Upload,
    b: &mut Buffers,
    batch: &[(MemberId, &PairRequest)],
    l: &PairLayout,
    sorts: bool,
) -> Result<()> {
    let n = l.sources as u64;
    let body = std::mem::size_of::<Body>() as u64;
    for array in [&mut b.pp_rows, &mut b.pp_sorted] {
        array.ensure(up.gpu, n * body)?;
    }
    for array in [&mut b.sort_cell_of, &mut b.sort_scattered] {
        array.ensure(up.gpu, 4 * n)?;
    }
    let cells = l.layout.cells as u64;
    b.sort_cell_count.ensure(up.gpu, 4 * cells)?;
    // the chunk totals of the prefix sum after the cell starts
    let chunks = cells.div_ceil(SCAN_CHUNK as u64);
    b.pp_cell_start.ensure(up.gpu, 4 * (cells + 1 + chunks))?;
    // the assignment's sources stay as they are; bound where no member reads them
    b.mesh_sources.ensure(up.gpu, 16)?;
    if sorts {
        return Ok(());
    }
    let cells: Vec<u32> = batch
        .iter()
        .zip(&l.layout.members)
        .flat_map(|((_, r), m)| match &r.sources {
            PairSources::Rows { cell_start, .. } => super::batch::shifted(cell_start, m.first),
            PairSources::Assigned { .. } => unreachable!("a pass of sent sources"),
        })
        .collect();
    b.pp_cell_start.write_at(up, 0, &cells)?;
    for ((_, r), m) in batch.iter().zip(&l.layout.members) {
        if let PairSources::Rows { rows, .. } = &r.sources {
            b.pp_sorted.write_at(up, m.first as u64 * body, rows)?;
        }
    }
    Ok(())
}

/// The pair pass's targets (those sent), its members' masks and target rows, and the
/// level's mesh fields where the members sent them.
fn pair_targets(
    up: &mut Upload,
    b: &mut Buffers,
    batch: &[(MemberId, &PairRequest)],
    l: &PairLayout,
) -> Result<()> {
    let nt = l.layout.rows as u64;
    let target = std::mem::size_of::<PpTarget>() as u64;
    b.pp_targets.ensure(up.gpu, nt * target)?;
    b.mesh_fields.ensure(up.gpu, 16 * l.nodes as u64)?;
    for ((_, r), m) in batch.iter().zip(&l.layout.members) {
        if let Some(mesh) = &r.mesh {
            b.mesh_fields
                .write_at(up, 16 * m.first_extra as u64, &mesh.fields)?;
        }
        if let PairTargetRows::Rows(rows) = &r.targets {
            b.pp_targets
                .write_at(up, m.first_row as u64 * target, rows)?;
        }
    }
    if l.index.is_empty() {
        b.pp_index.ensure(up.gpu, 16)
    } else {
        b.pp_index.write(up, &l.index)
    }
}
