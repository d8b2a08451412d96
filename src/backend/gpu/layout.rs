//! Host copies of the WGSL uniform structs, byte for byte (vec3 fields are 16-aligned in
//! WGSL, so each is followed by one 4-byte field).

use bytemuck::{Pod, Zeroable};

/// `Grid` in shaders/grid.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct GridUniform {
    pub cell: [f32; 3],
    pub periodic: u32,
    pub dims: [i32; 3],
    pub n: u32,
    pub box_size: [f32; 3],
    pub _pad: u32,
}

/// `Sph` in shaders/kernel.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct SphUniform {
    pub n_neighbours: u32,
    pub tolerance: u32,
    pub h_min: f32,
    pub gamma: f32,
    pub alpha: f32,
    pub beta: f32,
    pub nu2_factor: f32,
    pub max_radius: f32,
    pub start_radius: f32,
    pub _pad: [u32; 3],
}

/// `Tracers` in shaders/tracers.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct TracerUniform {
    pub n: u32,
    pub active: u32,
    pub alpha: f32,
    pub beta: f32,
}

/// `Pp` in shaders/gravity_pp.wgsl.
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
    pub _pad: u32,
}

/// `Mesh` in shaders/mesh_assign.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct MeshUniform {
    pub n: u32,
    pub periodic: u32,
    pub scheme: u32,
    pub n_sources: u32,
    pub inv_spacing: f32,
    pub scale: f32,
    pub _pad: [u32; 2],
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sizes as WGSL lays the structs out.
    #[test]
    fn sizes_match_wgsl() {
        assert_eq!(std::mem::size_of::<GridUniform>(), 48);
        assert_eq!(std::mem::size_of::<SphUniform>(), 48);
        assert_eq!(std::mem::size_of::<PpUniform>(), 32);
        assert_eq!(std::mem::size_of::<TracerUniform>(), 16);
        assert_eq!(std::mem::size_of::<MeshUniform>(), 32);
    }
}
