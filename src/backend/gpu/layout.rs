//! The structs the host and the device share, byte for byte: each is the Rust twin of the
//! WGSL struct of the same role in `shaders/backend/gpu/layout.wgsl` (tests/gpu_layout.rs
//! checks sizes and field offsets against naga's reflection). Uniforms are built from the
//! domain types here; rows are uploaded per particle and results read back per particle.
//! A `[f32; 3]` stands for a 16-aligned `vec3<f32>`, so each is followed by one 4-byte
//! field.

use super::super::SphSetup;
use crate::gravity::mesh::{Assignment, MeshGeometry};
use crate::neighbours::{CellGrid, GridFrame};
use crate::sph::Viscosity;
use bytemuck::{Pod, Zeroable};
use glam::DVec3;

pub fn f32x3(v: DVec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn dvec3(v: [f32; 3]) -> DVec3 {
    DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64)
}

/// `Grid`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct GridUniform {
    pub cell: [f32; 3],
    pub periodic: u32,
    pub dims: [i32; 3],
    pub n: u32,
    pub box_size: [f32; 3],
    /// Largest h of the members, for the active-set force pass; 0 elsewhere.
    pub h_max: f32,
}

impl GridUniform {
    pub fn new(grid: &CellGrid) -> GridUniform {
        GridUniform::of_frame(&grid.frame(), grid.periodic_size(), grid.members().len())
    }

    /// Its cell-start entries: a start per cell and one past the last.
    pub fn cell_starts(&self) -> u32 {
        self.dims.iter().product::<i32>() as u32 + 1
    }

    /// The grid of `n` members in `frame`, in a periodic box of `periodic` sides or none.
    pub fn of_frame(frame: &GridFrame, periodic: Option<DVec3>, n: usize) -> GridUniform {
        let dims = frame.dims;
        GridUniform {
            cell: f32x3(frame.cell),
            periodic: periodic.is_some() as u32,
            dims: [dims[0] as i32, dims[1] as i32, dims[2] as i32],
            n: n as u32,
            box_size: f32x3(periodic.unwrap_or(DVec3::ONE)),
            h_max: 0.0,
        }
    }
}

/// `Sph`: the smoothing-length rule and the equation of state.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct SphUniform {
    pub n_neighbours: u32,
    pub tolerance: u32,
    pub h_min: f32,
    pub gamma: f32,
    pub max_radius: f32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub _pad2: u32,
}

impl SphUniform {
    pub fn new(setup: &SphSetup) -> SphUniform {
        let max_radius = if setup.domain.periodic {
            0.5 * setup.domain.size.min_element()
        } else {
            f32::MAX as f64
        };
        SphUniform {
            n_neighbours: setup.rule.n_neighbours as u32,
            tolerance: setup.rule.tolerance as u32,
            h_min: setup.rule.h_min as f32,
            gamma: setup.gamma as f32,
            max_radius: max_radius as f32,
            _pad0: 0,
            _pad1: 0,
            _pad2: 0,
        }
    }
}

/// `Viscosity`: alpha and beta scaled by `scale` (1 for the gas, q_ij for tracers).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct ViscosityUniform {
    pub alpha: f32,
    pub beta: f32,
    pub nu2_factor: f32,
    pub _pad: u32,
}

impl ViscosityUniform {
    pub fn new(viscosity: &Viscosity) -> ViscosityUniform {
        ViscosityUniform::scaled(viscosity, None)
    }

    /// With `scale`, alpha and beta times it (in f64, then rounded once).
    pub fn scaled(viscosity: &Viscosity, scale: Option<f64>) -> ViscosityUniform {
        let (alpha, beta) = match scale {
            Some(q) => (viscosity.alpha * q, viscosity.beta * q),
            None => (viscosity.alpha, viscosity.beta),
        };
        ViscosityUniform {
            alpha: alpha as f32,
            beta: beta as f32,
            nu2_factor: viscosity.nu2_factor as f32,
            _pad: 0,
        }
    }
}

/// `Tracers`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct TracerUniform {
    pub n: u32,
    pub is_active: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub viscosity: ViscosityUniform,
}

/// A member with no rows of a kind in a pass's buffer (NO_ROW in layout.wgsl).
pub const NO_ROW: u32 = u32::MAX;

/// `Pp`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct PpUniform {
    pub eps2: f32,
    pub a2: f32,
    pub range2: f32,
    pub inv_dx_eps: f32,
    pub inv_dx_a: f32,
    pub n_targets: u32,
    pub table_len: u32,
    /// The first n_pair targets take the pair sum, the others the mesh field only
    /// (where no mask is sent).
    pub n_pair: u32,
    /// 1/eps, 1/eps^3, 1/a_mesh, 1/a_mesh^3: the unit table's scales (phi, F/r).
    pub inv_eps: f32,
    pub inv_eps3: f32,
    pub inv_a: f32,
    pub inv_a3: f32,
    /// The origin the assignment placed its sources from less the pair grid's, added to
    /// sources read from the assignment.
    pub shift: [f32; 3],
    /// The member's first row of the assignment's sources, or NO_ROW (sources sent).
    pub src_from: u32,
    /// Where the member's mask of the targets that take the pair sum starts in the pair
    /// index (bit j of word j / 32), or NO_ROW (the first n_pair).
    pub mask_at: u32,
    /// Where the member's list of the source rows its targets are starts in the pair
    /// index, or NO_ROW (targets sent, or all its source rows: `all_rows`).
    pub rows_at: u32,
    /// 1: add the member's mesh field at each target.
    pub with_mesh: u32,
    /// 1: target j is source row j, for every source row.
    pub all_rows: u32,
    /// The pair grid's origin less the mesh's.
    pub to_mesh: [f32; 3],
    /// 1: the device sorts the member's sources into its grid (read from the
    /// assignment); 0: they come in grid order with the grid's cell starts.
    pub sort: u32,
    /// Where the member's hydro accelerations start in the force pass's rows, added
    /// (times inv_g) at its first hydro_rows source rows, which are its gas rows; NO_ROW:
    /// none added (`held_acc.rs`).
    pub hydro_from: u32,
    pub hydro_rows: u32,
    /// 1/G: the pair field is per unit G, the hydro acceleration is not.
    pub inv_g: f32,
    pub _pad: u32,
}

/// `Mesh`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct MeshUniform {
    pub n: u32,
    pub periodic: u32,
    pub scheme: u32,
    pub n_sources: u32,
    pub inv_spacing: f32,
    pub scale: f32,
    /// The first sources read from the gas the density pass left (from the member's
    /// first gas slot); the rest sent.
    pub from_gas: u32,
    pub _pad1: u32,
    /// The origin the sources (and targets read from them) are placed from, less the
    /// mesh's, in f32: 0 where they are sent relative to the mesh's.
    pub shift: [f32; 3],
    pub _pad2: u32,
}

impl MeshUniform {
    pub fn new(geom: &MeshGeometry, scheme: Assignment, n_sources: usize, scale: f32) -> Self {
        MeshUniform {
            n: geom.n as u32,
            periodic: geom.periodic as u32,
            scheme: match scheme {
                Assignment::Cic => 0,
                Assignment::Tsc => 1,
            },
            n_sources: n_sources as u32,
            inv_spacing: (1.0 / geom.spacing) as f32,
            scale,
            from_gas: 0,
            _pad1: 0,
            shift: [0.0; 3],
            _pad2: 0,
        }
    }
}

/// `Body`: a position relative to the grid or mesh origin, and a mass.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct Body {
    pub pos: [f32; 3],
    pub mass: f32,
}

impl Body {
    pub fn new(x: DVec3, origin: DVec3, mass: f64) -> Body {
        Body {
            pos: f32x3(x - origin),
            mass: mass as f32,
        }
    }
}

/// `VelU`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct VelU {
    pub vel: [f32; 3],
    pub u: f32,
}

impl VelU {
    pub fn new(vel: DVec3, u: f64) -> VelU {
        VelU {
            vel: f32x3(vel),
            u: u as f32,
        }
    }
}

/// `PosH`: a tracer's position relative to the grid origin and its previous h.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct PosH {
    pub pos: [f32; 3],
    pub h: f32,
}

/// `AccDudt`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct AccDudt {
    pub acc: [f32; 3],
    pub dudt: f32,
}

/// `PpTarget`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct PpTarget {
    pub pos: [f32; 3],
    pub self_mass: f32,
}

/// `SphState`: the density pass's result per gas particle.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct SphState {
    pub h: f32,
    pub density: f32,
    pub pressure: f32,
    pub sound_speed: f32,
}

/// `GasOut`: what the density pass sends back per gas particle (the host forms P and c
/// from the density and its own u, by the same equation of state; the neighbour counts
/// come apart, where the host records them).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct GasOut {
    pub h: f32,
    pub density: f32,
}

/// `HydroForce`: the force pass's acceleration and du/dt per gas particle (its
/// max(-mu_ij) and viscous part come in buffers of their own).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct HydroForce {
    pub acc: [f32; 3],
    pub dudt: f32,
}

impl HydroForce {
    /// The sums in the CPU's form (f64), with max(-mu_ij) and, where it was sent back,
    /// the viscous part (else zero).
    pub fn sum(&self, mu_max: f32, acc_visc: Option<[f32; 4]>) -> crate::sph::HydroSum {
        let visc = acc_visc.map_or(DVec3::ZERO, |a| dvec3([a[0], a[1], a[2]]));
        crate::sph::HydroSum {
            acc: dvec3(self.acc),
            acc_visc: visc,
            dudt: self.dudt as f64,
            mu_max: mu_max as f64,
        }
    }
}

/// `PpField`: acceleration and potential per unit G at a target.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct PpField {
    pub acc: [f32; 3],
    pub phi: f32,
}

impl PpField {
    pub fn acc(&self) -> DVec3 {
        dvec3(self.acc)
    }
}

/// `TracerResult`: the tracer pass's result per tracer.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct TracerResult {
    pub h: f32,
    pub density: f32,
    pub pressure: f32,
    pub sound_speed: f32,
    pub acc_hydro: [f32; 3],
    pub dudt_hydro: f32,
    pub vel: [f32; 3],
    pub u: f32,
    pub acc: [f32; 3],
    pub dudt: f32,
    pub n_neighbours: u32,
    pub mu_max: f32,
    pub norm: f32,
    pub _pad0: u32,
    pub acc_visc: [f32; 3],
    pub _pad1: u32,
}

impl TracerResult {
    pub(crate) fn sample(&self) -> super::super::TracerSample {
        super::super::TracerSample {
            h: self.h as f64,
            density: self.density as f64,
            pressure: self.pressure as f64,
            sound_speed: self.sound_speed as f64,
            n_neighbours: self.n_neighbours,
            vel: dvec3(self.vel),
            acc: dvec3(self.acc),
            u: self.u as f64,
            dudt: self.dudt as f64,
            norm: self.norm as f64,
            acc_hydro: dvec3(self.acc_hydro),
            acc_visc: dvec3(self.acc_visc),
            dudt_hydro: self.dudt_hydro as f64,
            mu_max: self.mu_max as f64,
        }
    }
}

/// `Batch`: how many members a pass serves, its threads and the gas slots on the device.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct BatchUniform {
    pub members: u32,
    pub rows: u32,
    pub n: u32,
    /// Entries of the pass's per-member cell arrays, all members together (the pair
    /// grids'; 0 where the pass has none).
    pub cells: u32,
}

/// `Member`: one member of a batch, with the settings of the pass (those it does not
/// use zeroed) and where its rows lie.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct MemberRaw {
    pub grid: GridUniform,
    pub sph: SphUniform,
    pub viscosity: ViscosityUniform,
    pub tr: TracerUniform,
    pub pp: PpUniform,
    pub mesh: MeshUniform,
    pub first: u32,
    pub first_cell: u32,
    pub first_row: u32,
    pub first_extra: u32,
}
