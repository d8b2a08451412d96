//! The device's half of the passes, over a batch of members at once: what a member asks
//! (`Request`), what it gets back (`Reply`), and where each member's rows lie on the
//! device (`Cohort`, `Layout`).
//!
//! A batch's members lie one after another in every buffer, in the order of the batch;
//! each gets a `Member` row (layout.wgsl) with its own grid and settings and the first of
//! its gas slots, cells, threads and per-pass entries. Every kernel thread serves one
//! member and reads only that member's rows, in the order its solo run would, so a
//! member's results are bit-identical batched or alone. A solo run is a batch of one.
//!
//! The gas a density pass puts on the device stays there for the passes that read it
//! (hydro, tracers) until the next density pass; the cohort records whose it is and
//! where, under a generation number each member's later requests must name.

use super::layout::{
    AccDudt, BatchUniform, Body, GridUniform, MemberRaw, MeshUniform, PosH, PpField, PpTarget,
    PpUniform, SphUniform, TracerResult, TracerUniform, VelU, ViscosityUniform,
};
use super::Device;
use crate::backend::{BackendTimes, DeviceCounters};
use crate::{Error, Result};
use bytemuck::Zeroable;

/// A member of a batch, as the device's service numbers it.
pub type MemberId = u64;

/// The gas by row (the member's gas particles in index order): positions relative to
/// the grid origin, masses, velocities and u, and the previous h.
pub struct GasRows {
    pub pos: Vec<[f32; 3]>,
    pub mass: Vec<f32>,
    pub vel_u: Vec<VelU>,
    pub h: Vec<f32>,
}

impl GasRows {
    pub fn len(&self) -> usize {
        self.pos.len()
    }
}

/// One pass that a member asks of the device.
pub enum Request {
    Density(DensityRequest),
    Hydro(HydroRequest),
    Sph(SphRequest),
    Collect(CollectRequest),
    Tracers(TracerRequest),
    Assign(AssignRequest),
    Interpolate(InterpolateRequest),
    Pairs(PairRequest),
}

/// The passes a batch can hold: every request of a batch is of one kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    Density,
    DensityOf,
    Hydro,
    HydroOf,
    /// The density pass and the hydro force, in one submission: of every gas particle,
    /// or of an active set.
    Sph,
    SphOf,
    /// The results of a member's SPH pass, sent earlier.
    Collect,
    Tracers,
    Assign,
    Interpolate,
    Pairs,
}

impl Kind {
    /// A pass over the gas, which reads or replaces what the member's last SPH pass
    /// found (the gravity passes read only its positions and masses).
    pub fn reads_the_gas(self) -> bool {
        !matches!(
            self,
            Kind::Collect | Kind::Assign | Kind::Interpolate | Kind::Pairs
        )
    }

    /// What this pass replaces of what earlier passes left on the device: 2 for the
    /// density passes (the gas), 1 for the mesh assignment (the mesh sources the
    /// interpolation reads), 0 for the others.
    pub fn replaces(self) -> u8 {
        match self {
            Kind::Density | Kind::DensityOf | Kind::Sph | Kind::SphOf => 2,
            Kind::Assign => 1,
            _ => 0,
        }
    }
}

impl Request {
    pub fn kind(&self) -> Kind {
        match self {
            Request::Density(r) if r.active.is_some() => Kind::DensityOf,
            Request::Density(_) => Kind::Density,
            Request::Hydro(r) if r.active.is_some() => Kind::HydroOf,
            Request::Hydro(_) => Kind::Hydro,
            Request::Sph(r) if r.density.active.is_some() => Kind::SphOf,
            Request::Sph(_) => Kind::Sph,
            Request::Collect(_) => Kind::Collect,
            Request::Tracers(_) => Kind::Tracers,
            Request::Assign(_) => Kind::Assign,
            Request::Interpolate(_) => Kind::Interpolate,
            Request::Pairs(_) => Kind::Pairs,
        }
    }
}

/// The density pass: the member's gas grid (its frame; the device sorts the gas into
/// it), the rule and the gas by row; for a hierarchical step, the active set too.
pub struct DensityRequest {
    pub grid: GridUniform,
    pub sph: SphUniform,
    pub rows: GasRows,
    pub active: Option<ActiveRows>,
    /// Send back the neighbour counts too (`Backend::set_sph_diagnostics`).
    pub diagnostics: bool,
}

/// A hierarchical density pass's extra rows: the density as it stands, and a bit per
/// gas row (bit k of word k / 32; 1: active), with how many are set.
pub struct ActiveRows {
    pub density: Vec<f32>,
    pub flags: Vec<u32>,
    pub count: u32,
}

impl ActiveRows {
    /// Whether gas row k is active.
    pub fn is_active(&self, k: usize) -> bool {
        (self.flags[k / 32] >> (k % 32)) & 1 != 0
    }
}

/// The hydro force over the gas of the member's last density pass (`generation`); for
/// the active set, the largest h of its gas and the active count.
pub struct HydroRequest {
    pub generation: u64,
    pub viscosity: ViscosityUniform,
    pub active: Option<(f32, u32)>,
    /// Send back the viscous part too (`Backend::set_sph_diagnostics`).
    pub diagnostics: bool,
}

/// The density pass (of every gas particle, or with `density.active` of an active set)
/// and the hydro force over its results with `viscosity`, in one submission. The device
/// sends it and answers at once (`ReplyBody::Sent`); its results come back in its next
/// wait and go to the member when it collects them (`CollectRequest`).
pub struct SphRequest {
    pub density: DensityRequest,
    pub viscosity: ViscosityUniform,
    /// Leave the hydro accelerations on the device, for the pair gravity to add at the
    /// gas (`PairRequest::hydro`), and send back du/dt alone (a whole-gas pass whose
    /// members all ask; `ReplyBody::Sent` says whether it did).
    pub hold_acc: bool,
}

/// The results of the member's SPH pass `generation` (`ReplyBody::Sph`).
pub struct CollectRequest {
    pub generation: u64,
}

/// The tracer pass over the gas of the member's last density pass; the gas's total
/// acceleration and du/dt by row once per force pass.
pub struct TracerRequest {
    pub generation: u64,
    pub sph: SphUniform,
    pub tr: TracerUniform,
    pub gas_acc: Option<Vec<AccDudt>>,
    pub pos_h: Vec<PosH>,
    pub vel_u: Vec<VelU>,
}

/// Mesh mass assignment onto `nodes` nodes of the member's first `mesh.from_gas`
/// sources, read from the gas its density pass `gas` left on the device, then `sources`.
pub struct AssignRequest {
    pub mesh: MeshUniform,
    pub gas: Option<u64>,
    pub sources: Vec<Body>,
    pub nodes: u32,
}

impl AssignRequest {
    /// Sources in all, read and sent.
    pub fn len(&self) -> usize {
        self.mesh.from_gas as usize + self.sources.len()
    }
}

/// The mesh's fields (a_x, a_y, a_z, phi) per node interpolated at `targets`.
pub struct InterpolateRequest {
    pub mesh: MeshUniform,
    pub fields: Vec<[f32; 4]>,
    pub targets: Targets,
}

/// Where the interpolation's targets come from.
pub enum Targets {
    /// These rows (relative to the mesh origin, masses unused).
    Rows(Vec<Body>),
    /// The sources of the member's assignment `generation` (its reply's), still on the
    /// device, with how many.
    Assigned { generation: u64, n: u32 },
}

impl Targets {
    pub fn len(&self) -> usize {
        match self {
            Targets::Rows(rows) => rows.len(),
            Targets::Assigned { n, .. } => *n as usize,
        }
    }
}

/// The members whose sources the last mesh assignment left on the device: each one's
/// first row and count there.
#[derive(Default)]
pub struct MeshCohort {
    pub generation: u64,
    pub members: Vec<(MemberId, u32, u32)>,
}

impl MeshCohort {
    /// The member's first row of the sources of its assignment `generation`, or why they
    /// are gone.
    pub fn find(&self, member: MemberId, generation: u64, n: u32) -> Result<u32> {
        match self.members.iter().find(|r| r.0 == member) {
            Some(&(_, first, count)) if self.generation == generation && count == n => Ok(first),
            _ => Err(Error::Invalid(format!(
                "GPU: the device no longer holds this member's mesh sources (its assignment \
                 {generation}, the device's {}): an interpolation must follow its own assignment",
                self.generation
            ))),
        }
    }
}

/// Short-range pair gravity at `targets` from the sources on the member's pair grid
/// (its geometry; the device sorts the sources into it where they are read from the
/// assignment), the targets that take the pair sum the
/// first `pp.n_pair` or those of the mask sent, with the level's mesh field added at
/// every target where `mesh` is sent (`pp.with_mesh`).
pub struct PairRequest {
    pub pp: PpUniform,
    pub grid: GridUniform,
    pub sources: PairSources,
    pub targets: PairTargetRows,
    pub mesh: Option<PairMesh>,
    /// Add the hydro accelerations SPH pass `generation` held on the device (times 1/G,
    /// `inv_g`) at the member's gas, its first source rows, every source a target.
    pub hydro: Option<(u64, f32)>,
}

/// The level's mesh as the pair pass interpolates it: its settings and node fields
/// (a_x, a_y, a_z, phi).
pub struct PairMesh {
    pub mesh: MeshUniform,
    pub fields: Vec<[f32; 4]>,
}

/// Where a pair pass's sources (its rows) come from.
pub enum PairSources {
    /// These rows, relative to the grid origin, in grid order (its rows its slots), with
    /// the grid's cell starts.
    Rows {
        rows: Vec<Body>,
        cell_start: Vec<u32>,
    },
    /// The `n` sources of the member's assignment `generation`, still on the device, in
    /// its rows' order, moved by the uniform's shift: the device sorts them into the grid
    /// (in the order of their rows within a cell).
    Assigned { generation: u64, n: u32 },
}

impl PairSources {
    pub fn len(&self) -> usize {
        match self {
            PairSources::Rows { rows, .. } => rows.len(),
            PairSources::Assigned { n, .. } => *n as usize,
        }
    }
}

/// Where a pair pass's targets come from.
pub enum PairTargetRows {
    /// These rows, in the sources' frame.
    Rows(Vec<PpTarget>),
    /// Source rows of the pass itself: target j is source row rows[j], its own mass
    /// that source's.
    SourceRows(Vec<u32>),
    /// Every one of the pass's `n` source rows, in order; where `mask` is sent, those
    /// whose bit is set take the pair sum (bit r of word r / 32), else all.
    AllRows { n: u32, mask: Option<Vec<u32>> },
}

impl PairTargetRows {
    pub fn len(&self) -> usize {
        match self {
            PairTargetRows::Rows(rows) => rows.len(),
            PairTargetRows::SourceRows(rows) => rows.len(),
            PairTargetRows::AllRows { n, .. } => *n as usize,
        }
    }

    /// The targets are read from the sources on the device.
    pub fn is_read(&self) -> bool {
        !matches!(self, PairTargetRows::Rows(_))
    }
}

/// What a pass gives back to one member.
pub enum ReplyBody {
    /// h and density of each gas row, by row, or of each active row with its row; the
    /// neighbour counts where they were asked for.
    Density {
        out: super::sph::DensityOut,
        generation: u64,
    },
    Hydro(super::hydro::HydroOut),
    /// An SPH pass sent: the number of its gas on the device.
    Sent {
        generation: u64,
        /// It holds the hydro accelerations on the device (`SphRequest::hold_acc`).
        held_acc: bool,
    },
    /// A density pass's reply and the hydro force of each of its rows.
    Sph {
        density: super::sph::DensityOut,
        hydro: super::hydro::HydroOut,
    },
    Tracers(Vec<TracerResult>),
    Assign {
        hi: Vec<u32>,
        lo: Vec<u32>,
        generation: u64,
    },
    Interpolate(Vec<[f32; 4]>),
    Pairs {
        field: Vec<PpField>,
        /// The pairs summed, all targets together.
        pairs: u64,
        /// The field holds the hydro accelerations held (`PairRequest::hydro`).
        added_hydro: bool,
    },
}

/// A reply, with the device's time on the batch that served it and its memory.
pub struct Reply {
    pub body: ReplyBody,
    pub times: BackendTimes,
    pub device_bytes: u64,
    /// The device's counts after the batch (all its members' passes so far).
    pub counters: DeviceCounters,
}

/// Where one member's gas lies on the device.
#[derive(Clone, Copy)]
pub struct Resident {
    pub member: MemberId,
    pub first: u32,
    pub n: u32,
    pub first_cell: u32,
    pub grid: GridUniform,
    /// Its first entry of the list of active slots, and how many (hierarchical passes).
    pub active_first: u32,
    pub active: u32,
}

/// The members whose gas the last density pass put on the device.
#[derive(Default)]
pub struct Cohort {
    pub generation: u64,
    pub members: Vec<Resident>,
    /// Gas slots, all members together.
    pub n: u32,
}

impl Cohort {
    /// The member's gas as its density pass `generation` left it, or why it is gone.
    pub fn find(&self, member: MemberId, generation: u64) -> Result<Resident> {
        match self.members.iter().find(|r| r.member == member) {
            Some(r) if self.generation == generation => Ok(*r),
            _ => Err(Error::Invalid(format!(
                "GPU: the device no longer holds this member's gas (its density pass {generation}, \
                 the device's {}): a hydro or tracer pass must follow its own density pass",
                self.generation
            ))),
        }
    }
}

/// A batch's `Member` rows and its threads, built member by member.
#[derive(Default)]
pub struct Layout {
    pub members: Vec<MemberRaw>,
    pub rows: u32,
    /// Cell-start entries of the grids the pass sorts, all members together.
    pub cells: u32,
}

impl Layout {
    /// Add a member with `rows` threads; `fill` sets its settings and offsets (all
    /// zero, `first_row` set, before it).
    pub fn push(&mut self, rows: usize, fill: impl FnOnce(&mut MemberRaw)) {
        let mut m = MemberRaw::zeroed();
        m.first_row = self.rows;
        fill(&mut m);
        self.members.push(m);
        self.rows += rows as u32;
    }

    /// The `Batch` uniform over `n` gas slots.
    pub fn uniform(&self, n: u32) -> BatchUniform {
        BatchUniform {
            members: self.members.len() as u32,
            rows: self.rows,
            n,
            cells: self.cells,
        }
    }
}

/// `cell_start` of a member whose first slot is `first`, in the batch's slots.
pub fn shifted(cell_start: &[u32], first: u32) -> impl Iterator<Item = u32> + '_ {
    cell_start.iter().map(move |&c| c + first)
}

/// `rows` cut into consecutive parts of `counts` rows.
pub fn split<T: Clone>(rows: &[T], counts: impl IntoIterator<Item = usize>) -> Vec<Vec<T>> {
    let mut at = 0;
    counts
        .into_iter()
        .map(|n| {
            let part = rows[at..at + n].to_vec();
            at += n;
            part
        })
        .collect()
}

/// The requests of one kind, each with its member, as the pass's own type.
fn of_kind<'a, T>(
    batch: &[(MemberId, &'a Request)],
    pick: impl Fn(&'a Request) -> Option<&'a T>,
) -> Vec<(MemberId, &'a T)> {
    batch
        .iter()
        .map(|&(id, r)| (id, pick(r).expect("a batch holds one kind of request")))
        .collect()
}

impl Device {
    /// Run one pass over every request of `batch` (all of one kind, each member once) and
    /// return each member's reply, in order.
    pub fn serve(&mut self, batch: &[(MemberId, &Request)]) -> Result<Vec<Reply>> {
        self.times = BackendTimes::default();
        let Some(&(_, first)) = batch.first() else {
            return Ok(Vec::new());
        };
        let kind = first.kind();
        assert!(
            batch.iter().all(|(_, r)| r.kind() == kind),
            "one kind per batch"
        );
        let bodies = match first {
            Request::Density(_) => self.density_batch(&of_kind(batch, |r| match r {
                Request::Density(d) => Some(d),
                _ => None,
            }))?,
            Request::Hydro(_) => self.hydro_batch(&of_kind(batch, |r| match r {
                Request::Hydro(h) => Some(h),
                _ => None,
            }))?,
            Request::Sph(_) => self.sph_batch(&of_kind(batch, |r| match r {
                Request::Sph(s) => Some(s),
                _ => None,
            }))?,
            Request::Collect(_) => self.collect_batch(&of_kind(batch, |r| match r {
                Request::Collect(c) => Some(c),
                _ => None,
            }))?,
            Request::Tracers(_) => self.tracer_batch(&of_kind(batch, |r| match r {
                Request::Tracers(t) => Some(t),
                _ => None,
            }))?,
            Request::Assign(_) => self.assign_batch(&of_kind(batch, |r| match r {
                Request::Assign(a) => Some(a),
                _ => None,
            }))?,
            Request::Interpolate(_) => self.interpolate_batch(&of_kind(batch, |r| match r {
                Request::Interpolate(i) => Some(i),
                _ => None,
            }))?,
            Request::Pairs(_) => self.pair_batch(&of_kind(batch, |r| match r {
                Request::Pairs(p) => Some(p),
                _ => None,
            }))?,
        };
        let (times, device_bytes, counters) = (self.times, self.bytes(), self.counters());
        Ok(bodies
            .into_iter()
            .map(|body| Reply {
                body,
                times,
                device_bytes,
                counters,
            })
            .collect())
    }
}
