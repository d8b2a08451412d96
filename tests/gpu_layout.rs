//! The host structs of src/backend/gpu/layout.rs against naga's reflection of the WGSL the
//! device compiles (every kernel family's composed source): each the same size, with the
//! same fields in the same order at the same offsets. Needs no adapter.

use galmix::backend::gpu::layout::*;
use galmix::backend::gpu::shader_sources;
use std::mem::{offset_of, size_of};

/// A WGSL struct's name and its Rust twin's size and (field, offset) list.
struct Mirror {
    wgsl: &'static str,
    size: usize,
    fields: Vec<(&'static str, usize)>,
}

macro_rules! mirror {
    ($wgsl:literal, $rust:ty, [$($field:ident),* $(,)?]) => {
        Mirror {
            wgsl: $wgsl,
            size: size_of::<$rust>(),
            fields: vec![$((stringify!($field), offset_of!($rust, $field))),*],
        }
    };
}

fn mirrors() -> Vec<Mirror> {
    vec![
        mirror!(
            "Grid",
            GridUniform,
            [cell, periodic, dims, n, box_size, h_max]
        ),
        mirror!(
            "Sph",
            SphUniform,
            [
                n_neighbours,
                tolerance,
                h_min,
                gamma,
                max_radius,
                _pad0,
                _pad1,
                _pad2
            ]
        ),
        mirror!(
            "Viscosity",
            ViscosityUniform,
            [alpha, beta, nu2_factor, _pad]
        ),
        mirror!(
            "Tracers",
            TracerUniform,
            [n, is_active, _pad0, _pad1, viscosity]
        ),
        mirror!(
            "Pp",
            PpUniform,
            [
                eps2, a2, range2, inv_dx_eps, inv_dx_a, n_targets, table_len, n_pair, inv_eps,
                inv_eps3, inv_a, inv_a3, shift, src_from, mask_at, rows_at, with_mesh, all_rows,
                to_mesh, sort, hydro_from, hydro_rows, inv_g, _pad
            ]
        ),
        mirror!(
            "Mesh",
            MeshUniform,
            [
                n,
                periodic,
                scheme,
                n_sources,
                inv_spacing,
                scale,
                from_gas,
                _pad1,
                shift,
                _pad2
            ]
        ),
        mirror!("Batch", BatchUniform, [members, rows, n, cells]),
        mirror!(
            "Member",
            MemberRaw,
            [
                grid,
                sph,
                viscosity,
                tr,
                pp,
                mesh,
                first,
                first_cell,
                first_row,
                first_extra
            ]
        ),
        mirror!("Body", Body, [pos, mass]),
        mirror!("VelU", VelU, [vel, u]),
        mirror!("PosH", PosH, [pos, h]),
        mirror!("AccDudt", AccDudt, [acc, dudt]),
        mirror!("PpTarget", PpTarget, [pos, self_mass]),
        mirror!("SphState", SphState, [h, density, pressure, sound_speed]),
        mirror!("GasOut", GasOut, [h, density]),
        mirror!("HydroForce", HydroForce, [acc, dudt]),
        mirror!("PpField", PpField, [acc, phi]),
        mirror!(
            "TracerResult",
            TracerResult,
            [
                h,
                density,
                pressure,
                sound_speed,
                acc_hydro,
                dudt_hydro,
                vel,
                u,
                acc,
                dudt,
                n_neighbours,
                mu_max,
                norm,
                _pad0,
                acc_visc,
                _pad1,
            ]
        ),
    ]
}

/// (size, (member, offset) list) of the WGSL struct `name` in `module`.
fn reflect(module: &naga::Module, name: &str) -> Option<(usize, Vec<(String, usize)>)> {
    module.types.iter().find_map(|(_, ty)| match &ty.inner {
        naga::TypeInner::Struct { members, span } if ty.name.as_deref() == Some(name) => Some((
            *span as usize,
            members
                .iter()
                .map(|m| (m.name.clone().unwrap_or_default(), m.offset as usize))
                .collect(),
        )),
        _ => None,
    })
}

#[test]
fn host_structs_match_the_wgsl_layout() {
    let mut problems = Vec::new();
    for (family, source) in shader_sources() {
        let module = naga::front::wgsl::parse_str(&source)
            .unwrap_or_else(|e| panic!("{family}: {}", e.emit_to_string(&source)));
        for m in mirrors() {
            let Some((size, members)) = reflect(&module, m.wgsl) else {
                problems.push(format!("{family}: no struct {}", m.wgsl));
                continue;
            };
            let rust: Vec<(String, usize)> =
                m.fields.iter().map(|&(f, o)| (f.to_string(), o)).collect();
            if size != m.size || members != rust {
                problems.push(format!(
                    "{family}: {} is {size} bytes {members:?} in WGSL, {} bytes {rust:?} in Rust",
                    m.wgsl, m.size
                ));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
