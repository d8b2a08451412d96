//! Writing a snapshot in the SWIFT layout (src/io/hdf5/layout.rs): the metadata groups,
//! one group per particle type with its datasets and their unit attributes, and the
//! contours' membership. The file is built in memory and written atomically.
//!
//! Values are stored in the run's internal units, as f64 (a snapshot converts back to
//! galmix without loss, unlike TIPSY's f32), with the `Units` group saying what those
//! units are in cgs. An isolated run's particles are shifted into the box [0, BoxSize)
//! that SWIFT's readers expect, the shift recorded in `Header/Shift`; a periodic run's box
//! is its domain.

use super::layout::{self, CgsUnits, Field, CONTOURS, SHIFT, TYPE_COUNT};
use crate::config::Params;
use crate::io::contour_membership::Membership;
use crate::io::snapshot::SnapshotInfo;
use crate::particles::{Kind, Particles};
use crate::{Error, Result};
use glam::DVec3;
use hdf5_pure::{AttrValue, FileBuilder, GroupBuilder};
use std::path::Path;

/// What a run adds to a snapshot beyond [`SnapshotInfo`]: its parameters (the
/// `Parameters` group, the box, the schemes) and its contours.
#[derive(Clone, Copy, Debug)]
pub struct RunContext<'a> {
    pub params: &'a Params,
    pub contours: &'a [Membership],
}

/// Write `p` to `path` in the SWIFT layout.
pub fn write(
    path: &Path,
    p: &Particles,
    info: &SnapshotInfo,
    run: Option<&RunContext>,
) -> Result<()> {
    let bytes = build(p, info, run).map_err(|e| Error::format(path, format!("HDF5: {e}")))?;
    crate::io::atomic::write_atomic(path, |w| std::io::Write::write_all(w, &bytes))
}

/// The file's bytes.
pub fn build(
    p: &Particles,
    info: &SnapshotInfo,
    run: Option<&RunContext>,
) -> std::result::Result<Vec<u8>, hdf5_pure::Error> {
    let cgs = CgsUnits::of(&info.units);
    let params = run.map(|r| r.params);
    let periodic = params.is_some_and(|q| q.domain.periodic);
    let (box_size, shift) = match params {
        Some(q) if periodic => (DVec3::from_array(q.domain.box_size), DVec3::ZERO),
        _ => isolated_box(p),
    };
    let mut b = FileBuilder::new();
    header(&mut b, p, info, params, box_size, shift);
    for name in ["Units", "InternalCodeUnits"] {
        let mut g = b.create_group(name);
        for (unit, dim) in layout::UNIT_NAMES {
            g.set_attr(unit, f64s(cgs.unit(dim)));
        }
        b.add_group(g.finish());
    }
    cosmology(&mut b);
    policy(&mut b, p, params);
    runtime_pars(&mut b, periodic);
    parameters(&mut b, params, periodic);
    hydro_scheme(&mut b, info, params);
    subgrid_scheme(&mut b, params);
    code(&mut b);
    let contours = run.map_or(&[][..], |r| r.contours);
    for kind in layout::KINDS {
        let idx = p.indices_of(kind);
        if !idx.is_empty() {
            particle_group(&mut b, p, &idx, kind, info, &cgs, shift, contours);
        }
    }
    if !contours.is_empty() {
        let mut g = b.create_group(CONTOURS);
        for c in contours {
            g.create_dataset(&format!("Contour{}", c.id))
                .with_u64_data(&c.members)
                .set_attr(
                    "Description",
                    ascii("The contour's members' particle IDs, in contour order"),
                );
        }
        b.add_group(g.finish());
    }
    b.finish()
}

/// The box of an isolated run: a cube centred on the origin that holds every particle,
/// with a margin, and the shift that takes the origin to its centre.
fn isolated_box(p: &Particles) -> (DVec3, DVec3) {
    let reach = p
        .pos
        .iter()
        .map(|x| x.abs().max_element())
        .fold(0.0_f64, f64::max);
    let side = if reach.is_finite() && reach > 0.0 {
        2.1 * reach
    } else {
        1.0
    };
    (DVec3::splat(side), DVec3::splat(0.5 * side))
}

fn f64s(x: f64) -> AttrValue {
    AttrValue::F64Array(vec![x])
}

fn i32s(x: i32) -> AttrValue {
    AttrValue::I32Array(vec![x])
}

/// A fixed-length ASCII string, as SWIFT writes them (yt decodes `Header/Code` as bytes).
fn ascii(s: &str) -> AttrValue {
    AttrValue::AsciiString(s.to_string())
}

fn header(
    b: &mut FileBuilder,
    p: &Particles,
    info: &SnapshotInfo,
    params: Option<&Params>,
    box_size: DVec3,
    shift: DVec3,
) {
    let mut counts = [0i64; TYPE_COUNT];
    for kind in layout::KINDS {
        counts[layout::part_type(kind)] = p.count(kind) as i64;
    }
    let low: Vec<u32> = counts.iter().map(|&n| n as u32).collect();
    let high: Vec<u32> = counts.iter().map(|&n| (n >> 32) as u32).collect();
    let mut g = b.create_group("Header");
    g.set_attr("BoxSize", AttrValue::F64Array(box_size.to_array().to_vec()));
    g.set_attr("NumPart_ThisFile", AttrValue::I64Array(counts.to_vec()));
    g.set_attr("NumPart_Total", AttrValue::U32Array(low));
    g.set_attr("NumPart_Total_HighWord", AttrValue::U32Array(high));
    g.set_attr("MassTable", AttrValue::F64Array(vec![0.0; TYPE_COUNT]));
    g.set_attr("Time", f64s(info.time));
    g.set_attr("Redshift", f64s(0.0));
    g.set_attr("Scale-factor", f64s(1.0));
    g.set_attr("NumFilesPerSnapshot", i32s(1));
    g.set_attr("ThisFile", i32s(0));
    g.set_attr("Dimension", i32s(3));
    g.set_attr("Flag_Entropy_ICs", i32s(0));
    g.set_attr("Code", ascii(layout::HEADER_CODE));
    g.set_attr("OutputType", ascii("FullVolume"));
    g.set_attr("RunName", ascii(params.map_or("galmix", |q| &q.run.name)));
    g.set_attr(SHIFT, AttrValue::F64Array(shift.to_array().to_vec()));
    b.add_group(g.finish());
}

fn cosmology(b: &mut FileBuilder) {
    let mut g = b.create_group("Cosmology");
    g.set_attr("Cosmological run", i32s(0));
    g.set_attr("Redshift", f64s(0.0));
    g.set_attr("Scale-factor", f64s(1.0));
    b.add_group(g.finish());
}

fn policy(b: &mut FileBuilder, p: &Particles, params: Option<&Params>) {
    use crate::config::GravitySolver;
    let gravity = params.is_none_or(|q| q.gravity.solver != GravitySolver::None);
    let cooling = params.is_some_and(|q| q.thermal.cooling);
    let mut g = b.create_group("Policy");
    g.set_attr("cosmological integration", i32s(0));
    g.set_attr("hydro", i32s(i32::from(p.count(Kind::Gas) > 0)));
    g.set_attr("self gravity", i32s(i32::from(gravity)));
    g.set_attr("cooling", i32s(i32::from(cooling)));
    b.add_group(g.finish());
}

fn runtime_pars(b: &mut FileBuilder, periodic: bool) {
    let mut g = b.create_group("RuntimePars");
    g.set_attr("PeriodicBoundariesOn", i32s(i32::from(periodic)));
    b.add_group(g.finish());
}

/// The resolved parameters, one string attribute per key, `section:key` (nested tables
/// `section:table:key`), as SWIFT stores its parameter file; and SWIFT's own
/// `InitialConditions:periodic`, which yt reads.
fn parameters(b: &mut FileBuilder, params: Option<&Params>, periodic: bool) {
    let mut g = b.create_group("Parameters");
    g.set_attr(
        "InitialConditions:periodic",
        ascii(if periodic { "1" } else { "0" }),
    );
    if let Some(q) = params {
        if let Ok(toml::Value::Table(t)) = toml::Value::try_from(q) {
            let mut flat = Vec::new();
            flatten("", &t, &mut flat);
            for (key, value) in flat {
                g.set_attr(&key, ascii(&value));
            }
        }
    }
    b.add_group(g.finish());
}

/// `table`'s keys as (`prefix:key`, value text), nested tables joined by ':'.
fn flatten(prefix: &str, table: &toml::Table, out: &mut Vec<(String, String)>) {
    for (key, value) in table {
        let name = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}:{key}")
        };
        match value {
            toml::Value::Table(inner) => flatten(&name, inner, out),
            toml::Value::String(s) => out.push((name, s.clone())),
            other => out.push((name, other.to_string())),
        }
    }
}

fn hydro_scheme(b: &mut FileBuilder, info: &SnapshotInfo, params: Option<&Params>) {
    let mut g = b.create_group("HydroScheme");
    g.set_attr(
        "Scheme",
        ascii("galmix SPH (B2 spline, Monaghan viscosity)"),
    );
    g.set_attr(
        "Kernel function",
        ascii("B2 spline (Monaghan & Lattanzio 1985)"),
    );
    g.set_attr("Adiabatic index", f64s(info.gamma));
    g.set_attr("Dimension", i32s(3));
    if let Some(q) = params {
        g.set_attr("Kernel target N_ngb", f64s(f64::from(q.sph.n_neighbours)));
        g.set_attr("Alpha viscosity", f64s(q.sph.alpha));
        g.set_attr("Beta viscosity", f64s(q.sph.beta));
    }
    b.add_group(g.finish());
}

fn subgrid_scheme(b: &mut FileBuilder, params: Option<&Params>) {
    let mut g = b.create_group("SubgridScheme");
    let cooling = params.is_some_and(|q| q.thermal.cooling);
    let model = if cooling {
        "primordial (Katz, Weinberg & Hernquist 1996)"
    } else {
        "none"
    };
    g.set_attr("Cooling Model", ascii(model));
    b.add_group(g.finish());
}

fn code(b: &mut FileBuilder) {
    let mut g = b.create_group("Code");
    g.set_attr("Code", ascii(layout::CODE_NAME));
    g.set_attr("Code Version", ascii(env!("CARGO_PKG_VERSION")));
    b.add_group(g.finish());
}

/// The unit attributes of one dataset, as SWIFT's `io_write_attributes` writes them.
fn set_unit_attrs(d: &mut hdf5_pure::DatasetBuilder, field: &Field, cgs: &CgsUnits) {
    let f = cgs.factor(&field.dims);
    let e = field.dims;
    d.set_attr(
        "Conversion factor to CGS (not including cosmological corrections)",
        f64s(f),
    )
    .set_attr(
        "Conversion factor to physical CGS (including cosmological corrections)",
        f64s(f),
    )
    .set_attr("U_M exponent", AttrValue::F32Array(vec![e.mass as f32]))
    .set_attr("U_L exponent", AttrValue::F32Array(vec![e.length as f32]))
    .set_attr("U_t exponent", AttrValue::F32Array(vec![e.time as f32]))
    .set_attr("U_I exponent", AttrValue::F32Array(vec![0.0]))
    .set_attr(
        "U_T exponent",
        AttrValue::F32Array(vec![e.temperature as f32]),
    )
    .set_attr(
        "a-scale exponent",
        AttrValue::F32Array(vec![e.a_scale as f32]),
    )
    .set_attr("h-scale exponent", AttrValue::F32Array(vec![0.0]))
    .set_attr(
        "Expression for physical CGS units",
        ascii(&expression(field)),
    )
    .set_attr("Value stored as physical", i32s(0))
    .set_attr("Property can be converted to comoving", i32s(1))
    .set_attr("Is Compressed", i32s(0))
    .set_attr("Lossy compression filter", ascii("None"))
    .set_attr("Description", ascii(field.description));
}

/// SWIFT's "Expression for physical CGS units", e.g. `a U_L [ cm ]`.
fn expression(field: &Field) -> String {
    let e = field.dims;
    let mut parts = Vec::new();
    let mut cgs = Vec::new();
    if e.a_scale != 0.0 {
        parts.push(power("a", e.a_scale));
    }
    for (sym, unit, p) in [
        ("U_M", "g", e.mass),
        ("U_L", "cm", e.length),
        ("U_t", "s", e.time),
        ("U_T", "K", e.temperature),
    ] {
        if p != 0.0 {
            parts.push(power(sym, p));
            cgs.push(power(unit, p));
        }
    }
    if cgs.is_empty() {
        return "[ - ] ".into();
    }
    format!("{} [ {} ] ", parts.join(" "), cgs.join(" "))
}

fn power(sym: &str, p: f64) -> String {
    if p == 1.0 {
        sym.to_string()
    } else {
        format!("{sym}^{p}")
    }
}

/// One particle type's group: its datasets, in storage order within the kind.
#[allow(clippy::too_many_arguments)]
fn particle_group(
    b: &mut FileBuilder,
    p: &Particles,
    idx: &[usize],
    kind: Kind,
    info: &SnapshotInfo,
    cgs: &CgsUnits,
    shift: DVec3,
    contours: &[Membership],
) {
    let n = idx.len() as u64;
    let mut g = b.create_group(&layout::group_name(layout::part_type(kind)));
    let vec3 = |f: &dyn Fn(usize) -> DVec3| -> Vec<f64> {
        idx.iter().flat_map(|&i| f(i).to_array()).collect()
    };
    let scalar = |f: &dyn Fn(usize) -> f64| -> Vec<f64> { idx.iter().map(|&i| f(i)).collect() };
    put(
        &mut g,
        &layout::COORDINATES,
        &vec3(&|i| p.pos[i] + shift),
        &[n, 3],
        cgs,
    );
    put(
        &mut g,
        &layout::VELOCITIES,
        &vec3(&|i| p.vel[i]),
        &[n, 3],
        cgs,
    );
    put(&mut g, &layout::MASSES, &scalar(&|i| p.mass[i]), &[n], cgs);
    put(
        &mut g,
        &layout::POTENTIALS,
        &scalar(&|i| p.potential[i]),
        &[n],
        cgs,
    );
    let ids: Vec<u64> = idx.iter().map(|&i| p.id[i]).collect();
    let id_field = if kind == Kind::Tracer {
        &layout::TRACER_IDS
    } else {
        &layout::PARTICLE_IDS
    };
    set_unit_attrs(
        g.create_dataset(id_field.name).with_u64_data(&ids),
        id_field,
        cgs,
    );
    if matches!(kind, Kind::Gas | Kind::Tracer) {
        let gm1 = info.gamma - 1.0;
        let pressure = scalar(&|i| gm1 * p.density[i] * p.u[i]);
        let temperature = scalar(&|i| info.units.temperature_k(p.u[i], info.gamma));
        for (field, data) in [
            (&layout::SMOOTHING_LENGTHS, scalar(&|i| p.h[i])),
            (&layout::INTERNAL_ENERGIES, scalar(&|i| p.u[i])),
            (&layout::DENSITIES, scalar(&|i| p.density[i])),
            (&layout::PRESSURES, pressure),
            (&layout::TEMPERATURES, temperature),
        ] {
            let name = if kind == Kind::Tracer {
                layout::tracer_name(field)
            } else {
                field.name
            };
            put_named(&mut g, name, field, &data, &[n], cgs);
        }
    } else {
        // Plummer-equivalent softening of the S2 force (src/gravity/params.rs)
        let eps = info.softening / 2.97;
        put(
            &mut g,
            &layout::SOFTENINGS,
            &vec![eps; idx.len()],
            &[n],
            cgs,
        );
    }
    if kind == Kind::Tracer && !contours.is_empty() {
        let of: std::collections::HashMap<u64, i32> = contours
            .iter()
            .flat_map(|c| c.members.iter().map(move |&m| (m, c.id as i32)))
            .collect();
        let ids: Vec<i32> = ids.iter().map(|m| *of.get(m).unwrap_or(&-1)).collect();
        let field = &layout::CONTOUR_IDS;
        set_unit_attrs(g.create_dataset(field.name).with_i32_data(&ids), field, cgs);
    }
    b.add_group(g.finish());
}

fn put(g: &mut GroupBuilder, field: &Field, data: &[f64], shape: &[u64], cgs: &CgsUnits) {
    put_named(g, field.name, field, data, shape, cgs);
}

fn put_named(
    g: &mut GroupBuilder,
    name: &str,
    field: &Field,
    data: &[f64],
    shape: &[u64],
    cgs: &CgsUnits,
) {
    let d = g.create_dataset(name);
    d.with_f64_data(data).with_shape(shape);
    set_unit_attrs(d, field, cgs);
}
