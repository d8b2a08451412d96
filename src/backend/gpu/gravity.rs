//! The gravity passes on the device: mesh mass assignment (gravity/mesh.wgsl) and the
//! short-range pair sums of P3M (gravity/pp.wgsl).

use super::layout::{f32x3, Body, GridUniform, MeshUniform, PpField, PpTarget, PpUniform};
use super::{rows, GpuBackend, Pass};
use crate::gravity::mesh::{Assignment, MeshGeometry};
use crate::gravity::pp::PpKernel;
use crate::gravity::softening;
use crate::gravity::MeshOps;
use crate::neighbours::CellGrid;
use crate::Result;
use glam::DVec3;

/// Intervals of the S2 tables of the pair-gravity kernel (as PpTable).
const PP_TABLE: usize = 4096;

/// S2(eps) then S2(a_mesh) as (F/r, phi), sampled in r^2 in f64 (PpTable's table).
fn pp_table(kernel: &PpKernel) -> Vec<[f32; 2]> {
    let sample = |s: f64| -> Vec<[f32; 2]> {
        let dx = s * s / PP_TABLE as f64;
        (0..=PP_TABLE)
            .map(|k| {
                let r = (k as f64 * dx).sqrt().max(1e-9 * s);
                [
                    softening::force_over_r(r, s) as f32,
                    softening::potential(r, s) as f32,
                ]
            })
            .collect()
    };
    [sample(kernel.eps), sample(kernel.a_mesh)].concat()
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
        _pad: 0,
    }
}

impl MeshOps for GpuBackend {
    /// Mass per mesh node, accumulated in 64-bit fixed point (exact, in any order).
    fn assign_mass(
        &mut self,
        geom: &MeshGeometry,
        scheme: Assignment,
        pos: &[DVec3],
        mass: &[f64],
    ) -> Result<Vec<f64>> {
        let nodes = geom.n * geom.n * geom.n;
        let total: f64 = mass.iter().sum();
        // 2^40 fixed-point units for the whole set: ~1e-12 of it per unit, no overflow
        let scale = if total > 0.0 {
            (2f64.powi(40) / total) as f32
        } else {
            1.0
        };
        let uniform = MeshUniform::new(geom, scheme, pos.len(), scale);
        let bytes = 4 * nodes as u64;
        let out = self.pass(
            Pass {
                family: |f| &f.mesh_assign,
                upload_group: None,
                clears: &[(|b| &b.mass_hi, bytes), (|b| &b.mass_lo, bytes)],
                steps: &[("assign", pos.len())],
                reads: &[(|b| &b.mass_hi, 0, bytes), (|b| &b.mass_lo, 0, bytes)],
                phase: |t| &mut t.assign,
            },
            |up, b, al| {
                let sources: Vec<Body> = pos
                    .iter()
                    .zip(mass)
                    .map(|(&x, &m)| Body::new(x, geom.origin, m))
                    .collect();
                b.mesh_u.write(up, &[uniform], al)?;
                b.mesh_sources.write(up, &sources, al)?;
                b.mass_hi.ensure(up.gpu, bytes, al)?;
                b.mass_lo.ensure(up.gpu, bytes, al)
            },
        )?;
        let inv_scale = 1.0 / scale as f64;
        let (hi, lo): (Vec<u32>, Vec<u32>) = (rows(&out[0]), rows(&out[1]));
        Ok(hi
            .iter()
            .zip(&lo)
            .map(|(&hi, &lo)| (((hi as u64) << 32) | lo as u64) as f64 * inv_scale)
            .collect())
    }

    /// Short-range pair gravity per unit G at `targets` from the sources on `grid`, and
    /// the number of pairs summed.
    fn short_range_gravity(
        &mut self,
        kernel: PpKernel,
        grid: &CellGrid,
        mass: &[f64],
        targets: &[DVec3],
        self_mass: &[f64],
    ) -> Result<(Vec<(DVec3, f64)>, u64)> {
        let new_table = self.pp_kernel != Some(kernel);
        let nt = targets.len() as u64;
        let field_bytes = nt * std::mem::size_of::<PpField>() as u64;
        let out = self.pass(
            Pass {
                family: |f| &f.gravity_pp,
                upload_group: None,
                clears: &[],
                steps: &[("short_range", targets.len())],
                reads: &[
                    (|b| &b.pp_field, 0, field_bytes),
                    (|b| &b.pp_pairs, 0, 4 * nt),
                ],
                phase: |t| &mut t.pp,
            },
            |up, b, al| {
                let origin = grid.origin();
                let sorted: Vec<Body> = grid
                    .sorted_pos()
                    .iter()
                    .zip(grid.members())
                    .map(|(&x, &k)| Body::new(x, origin, mass[k as usize]))
                    .collect();
                let tgt: Vec<PpTarget> = targets
                    .iter()
                    .zip(self_mass)
                    .map(|(&x, &m)| PpTarget {
                        pos: f32x3(x - origin),
                        self_mass: m as f32,
                    })
                    .collect();
                if new_table {
                    b.pp_table.write(up, &pp_table(&kernel), al)?;
                }
                b.pp_grid_u.write(up, &[GridUniform::new(grid)], al)?;
                b.pp_u
                    .write(up, &[pp_uniform(&kernel, targets.len())], al)?;
                b.pp_cell_start.write(up, grid.cell_start(), al)?;
                b.pp_sorted.write(up, &sorted, al)?;
                b.pp_targets.write(up, &tgt, al)?;
                b.pp_field.ensure(up.gpu, field_bytes, al)?;
                b.pp_pairs.ensure(up.gpu, 4 * nt, al)
            },
        )?;
        self.pp_kernel = Some(kernel);
        let field: Vec<PpField> = rows(&out[0]);
        let pairs: u64 = rows::<u32>(&out[1]).iter().map(|&c| c as u64).sum();
        let res = field.iter().map(|f| (f.acc(), f.phi as f64)).collect();
        Ok((res, pairs))
    }
}
