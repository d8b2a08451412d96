//! Reading SWIFT and GADGET HDF5 snapshots and initial conditions (and galmix's own, which
//! are SWIFT's layout) into particles in the run's internal units.
//!
//! What kind of file it is comes from its content, not its name:
//! - units: SWIFT's `Units` group ("Unit length in cgs (U_L)", ...; scalars, as makeIC
//!   scripts write them, or length-1 arrays, as SWIFT does), else GADGET's
//!   `UnitLength_in_cm`/`UnitMass_in_g`/`UnitVelocity_in_cm_per_s` in `Units` or
//!   `Parameters`; values are converted from those units to the run's. A file with no
//!   units (GADGET-4 initial conditions, whose units live in the code's parameter file),
//!   or whose units are all 1 (SWIFT's test problems: makeIC.py writes cgs units of 1 and
//!   the parameter file sets G = 1), holds the run's internal units already.
//! - particle types: PartType0 gas, PartType1 and 2 collisionless (dark), PartType3
//!   tracers where it has `TracerIDs` (galmix's) and collisionless in a GADGET file,
//!   PartType4 stars; any other type is refused by name.
//! - per quantity, SWIFT's snapshot name or GADGET's (which SWIFT's IC reader takes):
//!   `SmoothingLengths`/`SmoothingLength`, `InternalEnergies`/`InternalEnergy`,
//!   `Densities`/`Density`; masses from `Masses` or the Header's `MassTable`; h and u are
//!   taken when present (u from `Temperatures` where there is no internal energy) and
//!   otherwise left 0 for the first step to compute.
//! - `Header/Shift` (SWIFT's shift of its initial conditions, and galmix's of an isolated
//!   run into its box) is taken off the positions.
//!
//! Every refusal names the file and the group, dataset or attribute at fault.

use super::layout::{self, CgsUnits, Dims, Field, CONTOURS, SHIFT};
use crate::io::contour_membership::Membership;
use crate::io::snapshot::Snapshot;
use crate::particles::{Kind, Particles};
use crate::units::Units;
use crate::{Error, Result};
use glam::DVec3;
use hdf5_pure::{AttrValue, File};
use std::collections::HashMap;
use std::path::Path;

/// The HDF5 file signature (HDF5 File Format Specification, §II.A: "Format Signature").
pub const SIGNATURE: [u8; 8] = [0x89, b'H', b'D', b'F', b'\r', b'\n', 0x1a, b'\n'];

/// Whether the file at `path` starts with the HDF5 signature.
pub fn has_signature(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok_and(|()| head == SIGNATURE)
}

/// An open file and the name to put in its errors.
struct Source<'a> {
    path: &'a Path,
    file: File,
}

type Attrs = HashMap<String, AttrValue>;

impl<'a> Source<'a> {
    fn open(path: &'a Path) -> Result<Source<'a>> {
        let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
        if !has_signature(path) {
            return Err(Error::format(
                path,
                format!(
                    "not an HDF5 file ({} bytes, no HDF5 signature at its start)",
                    meta.len()
                ),
            ));
        }
        let file = File::open(path).map_err(|e| {
            Error::format(
                path,
                format!("unreadable HDF5 (truncated or corrupt?): {e}"),
            )
        })?;
        Ok(Source { path, file })
    }

    fn fail(&self, what: &str, message: impl std::fmt::Display) -> Error {
        Error::format(self.path, format!("{what}: {message}"))
    }

    fn has_group(&self, name: &str) -> bool {
        self.file.group(name).is_ok()
    }

    /// The attributes of group `name`, or None where there is no such group.
    fn attrs(&self, name: &str) -> Result<Option<Attrs>> {
        let Ok(group) = self.file.group(name) else {
            return Ok(None);
        };
        group
            .attrs()
            .map(Some)
            .map_err(|e| self.fail(name, format!("unreadable attributes: {e}")))
    }

    /// The datasets of group `name`.
    fn datasets(&self, name: &str) -> Result<Vec<String>> {
        let group = self
            .file
            .group(name)
            .map_err(|e| self.fail(name, format!("unreadable group: {e}")))?;
        group
            .datasets()
            .map_err(|e| self.fail(name, format!("unreadable group: {e}")))
    }

    /// The shape of dataset `path`.
    fn shape(&self, path: &str) -> Result<Vec<u64>> {
        let d = self
            .file
            .dataset(path)
            .map_err(|e| self.fail(path, format!("unreadable dataset: {e}")))?;
        d.shape()
            .map_err(|e| self.fail(path, format!("unreadable shape: {e}")))
    }

    /// Dataset `path` as f64, checked to hold `n` rows of `cols` values.
    fn read_f64(&self, path: &str, n: usize, cols: usize) -> Result<Vec<f64>> {
        self.check_shape(path, n, cols)?;
        let v = self
            .file
            .dataset(path)
            .and_then(|d| d.read_f64())
            .map_err(|e| {
                self.fail(
                    path,
                    format!("unreadable data (truncated or corrupt file?): {e}"),
                )
            })?;
        self.check_len(path, v.len(), n * cols)?;
        Ok(v)
    }

    /// Dataset `path` as u64, checked to hold `n` values.
    fn read_u64(&self, path: &str, n: usize) -> Result<Vec<u64>> {
        self.check_shape(path, n, 1)?;
        let v = self
            .file
            .dataset(path)
            .and_then(|d| d.read_u64())
            .map_err(|e| {
                self.fail(
                    path,
                    format!("unreadable data (truncated or corrupt file?): {e}"),
                )
            })?;
        self.check_len(path, v.len(), n)?;
        Ok(v)
    }

    fn check_shape(&self, path: &str, n: usize, cols: usize) -> Result<()> {
        let shape = self.shape(path)?;
        let ok = match cols {
            1 => shape == [n as u64] || shape == [n as u64, 1],
            c => shape == [n as u64, c as u64],
        };
        if ok {
            return Ok(());
        }
        let want = if cols == 1 {
            format!("[{n}]")
        } else {
            format!("[{n}, {cols}]")
        };
        Err(self.fail(
            path,
            format!("shape {shape:?}, expected {want} (one row per particle of its type)"),
        ))
    }

    fn check_len(&self, path: &str, got: usize, want: usize) -> Result<()> {
        if got == want {
            Ok(())
        } else {
            Err(self.fail(
                path,
                format!("read {got} values, expected {want} (truncated?)"),
            ))
        }
    }
}

/// One number of an attribute (a scalar or a length-1 array, float or integer).
fn number(v: &AttrValue) -> Option<f64> {
    v.as_f64().or_else(|| v.as_i64().map(|i| i as f64))
}

/// Every number of an attribute.
fn numbers(v: &AttrValue) -> Option<Vec<f64>> {
    v.to_f64s().or_else(|| {
        v.to_i64s()
            .map(|v| v.into_iter().map(|i| i as f64).collect())
    })
}

/// The file's unit system, or None where its values are in the run's internal units.
fn file_units(src: &Source) -> Result<Option<CgsUnits>> {
    for group in ["Units", "InternalCodeUnits"] {
        let Some(a) = src.attrs(group)? else { continue };
        if a.contains_key("Unit length in cgs (U_L)") {
            let get = |name: &str| -> Result<f64> {
                let v = a.get(name).and_then(number);
                v.filter(|x| x.is_finite() && *x > 0.0).ok_or_else(|| {
                    src.fail(&format!("{group}/{name}"), "missing, or not a number > 0")
                })
            };
            let u = CgsUnits {
                mass_g: get("Unit mass in cgs (U_M)")?,
                length_cm: get("Unit length in cgs (U_L)")?,
                time_s: get("Unit time in cgs (U_t)")?,
            };
            let code_units = u.mass_g == 1.0 && u.length_cm == 1.0 && u.time_s == 1.0;
            return Ok((!code_units).then_some(u));
        }
    }
    for group in ["Units", "Parameters"] {
        let Some(a) = src.attrs(group)? else { continue };
        let get = |name: &str| a.get(name).and_then(number);
        if let (Some(l), Some(m), Some(v)) = (
            get("UnitLength_in_cm"),
            get("UnitMass_in_g"),
            get("UnitVelocity_in_cm_per_s"),
        ) {
            if [l, m, v].iter().all(|x| x.is_finite() && *x > 0.0) {
                return Ok(Some(CgsUnits {
                    mass_g: m,
                    length_cm: l,
                    time_s: l / v,
                }));
            }
            return Err(src.fail(group, "GADGET units are not all numbers > 0"));
        }
    }
    Ok(None)
}

/// Values in the file's units to the run's.
struct Conversion {
    file: Option<CgsUnits>,
    run: CgsUnits,
}

impl Conversion {
    fn factor(&self, d: &Dims) -> f64 {
        self.file.map_or(1.0, |f| f.to(&self.run, d))
    }
}

/// The checked Header: what the particle groups are read against.
struct Header {
    counts: Vec<Option<usize>>,
    mass_table: Vec<f64>,
    time: f64,
    shift: DVec3,
}

fn header(src: &Source) -> Result<Header> {
    let a = src.attrs("Header")?.ok_or_else(|| {
        src.fail(
            "Header",
            "no such group: not a SWIFT or GADGET HDF5 snapshot or initial-conditions file",
        )
    })?;
    let get = |name: &str| a.get(name);
    if let Some(files) = get("NumFilesPerSnapshot").and_then(number) {
        if files > 1.0 {
            return Err(src.fail(
                "Header/NumFilesPerSnapshot",
                format!("{files}: one snapshot in several files is not supported"),
            ));
        }
    }
    if get("Flag_Entropy_ICs")
        .and_then(numbers)
        .is_some_and(|v| v.iter().any(|&x| x != 0.0))
    {
        return Err(src.fail(
            "Header/Flag_Entropy_ICs",
            "the file holds entropies, not internal energies; galmix reads internal energies",
        ));
    }
    let cosmo = src.attrs("Cosmology")?;
    if cosmo.and_then(|c| c.get("Cosmological run").and_then(number)) == Some(1.0) {
        return Err(src.fail(
            "Cosmology/Cosmological run",
            "1: galmix runs are not cosmological (positions would be comoving)",
        ));
    }
    let counts = match get("NumPart_ThisFile") {
        Some(v) => numbers(v)
            .ok_or_else(|| src.fail("Header/NumPart_ThisFile", "not an array of counts"))?
            .into_iter()
            .map(|n| Some(n as usize))
            .collect(),
        None => vec![None; layout::TYPE_COUNT],
    };
    let shift = match get(SHIFT).map(numbers) {
        None => DVec3::ZERO,
        Some(Some(v)) if v.len() == 3 => DVec3::new(v[0], v[1], v[2]),
        Some(_) => return Err(src.fail("Header/Shift", "not three numbers")),
    };
    Ok(Header {
        counts,
        mass_table: get("MassTable").and_then(numbers).unwrap_or_default(),
        time: get("Time").and_then(number).unwrap_or(0.0),
        shift,
    })
}

/// The galmix kind of particle type `t` in this file (`group` is its group's name).
fn kind_of(src: &Source, t: usize, group: &str, gadget: bool) -> Result<Kind> {
    match t {
        0 => Ok(Kind::Gas),
        1 | 2 => Ok(Kind::Dark),
        3 if src
            .datasets(group)?
            .iter()
            .any(|d| d == layout::TRACER_IDS.name) =>
        {
            Ok(Kind::Tracer)
        }
        3 if gadget => Ok(Kind::Dark),
        4 => Ok(Kind::Star),
        _ => Err(src.fail(
            group,
            "galmix has no particle kind for this type (it reads gas 0, dark matter 1-2, \
             tracers 3, stars 4)",
        )),
    }
}

/// Read the snapshot or initial conditions at `path` into the run's `units`; `gamma`
/// turns temperatures into internal energies where a file has only those.
pub fn read(path: &Path, units: &Units, gamma: f64) -> Result<Snapshot> {
    let src = Source::open(path)?;
    let h = header(&src)?;
    let file = file_units(&src)?;
    let gadget = !src.has_group("Units") && !src.has_group("Policy");
    let conv = Conversion {
        file,
        run: CgsUnits::of(units),
    };
    let shift = h.shift * conv.factor(&layout::COORDINATES.dims);
    let mut p = Particles::default();
    for t in 0..h.counts.len().max(6) {
        let group = layout::group_name(t);
        let declared = h.counts.get(t).copied().flatten().unwrap_or(0);
        if !src.has_group(&group) {
            if declared > 0 {
                return Err(src.fail(
                    &group,
                    format!("no such group, but Header/NumPart_ThisFile[{t}] = {declared}"),
                ));
            }
            continue;
        }
        let kind = kind_of(&src, t, &group, gadget)?;
        read_type(
            &src,
            &group,
            t,
            kind,
            &h,
            &conv,
            (units, gamma),
            shift,
            &mut p,
        )?;
    }
    let time = h.time * conv.factor(&TIME);
    Ok(Snapshot { particles: p, time })
}

/// The dimensions of a time.
const TIME: Dims = Dims {
    mass: 0.0,
    length: 0.0,
    time: 1.0,
    temperature: 0.0,
    a_scale: 0.0,
};

/// One particle group being read: its datasets, its row count and the unit conversion.
struct TypeGroup<'a> {
    src: &'a Source<'a>,
    name: String,
    datasets: Vec<String>,
    n: usize,
    conv: &'a Conversion,
}

impl TypeGroup<'_> {
    fn has(&self, dataset: &str) -> bool {
        self.datasets.iter().any(|d| d == dataset)
    }

    fn path(&self, dataset: &str) -> String {
        format!("{}/{dataset}", self.name)
    }

    /// `field`, which must be there, as `cols` values per row, in the run's units.
    fn required(&self, field: &Field, cols: usize) -> Result<Vec<f64>> {
        if !self.has(field.name) {
            return Err(self.src.fail(&self.path(field.name), "no such dataset"));
        }
        let k = self.conv.factor(&field.dims);
        let v = self.src.read_f64(&self.path(field.name), self.n, cols)?;
        Ok(v.into_iter().map(|x| x * k).collect())
    }

    /// The first of `names` there is, of dimensions `dims`, in the run's units.
    fn optional(&self, names: &[&str], dims: &Dims) -> Result<Option<Vec<f64>>> {
        let Some(name) = names.iter().find(|d| self.has(d)) else {
            return Ok(None);
        };
        let k = self.conv.factor(dims);
        let v = self.src.read_f64(&self.path(name), self.n, 1)?;
        Ok(Some(v.into_iter().map(|x| x * k).collect()))
    }

    fn ids(&self) -> Result<Vec<u64>> {
        let name = [layout::PARTICLE_IDS.name, layout::TRACER_IDS.name]
            .into_iter()
            .find(|d| self.has(d))
            .ok_or_else(|| {
                let path = self.path(layout::PARTICLE_IDS.name);
                self.src.fail(&path, "no such dataset")
            })?;
        self.src.read_u64(&self.path(name), self.n)
    }

    /// Masses from `Masses`, else the Header's MassTable entry `t`.
    fn masses(&self, h: &Header, t: usize) -> Result<Vec<f64>> {
        let dims = &layout::MASSES.dims;
        if let Some(m) = self.optional(&[layout::MASSES.name], dims)? {
            return Ok(m);
        }
        match h.mass_table.get(t).filter(|&&m| m > 0.0) {
            Some(&m) => Ok(vec![m * self.conv.factor(dims); self.n]),
            None => Err(self.src.fail(
                &self.path(layout::MASSES.name),
                format!("no such dataset, and Header/MassTable[{t}] gives no mass"),
            )),
        }
    }

    /// The names `field` goes by here: a tracer's own name first, then `others`.
    fn names(&self, kind: Kind, field: &Field, others: &[&'static str]) -> Vec<&'static str> {
        let mut v = Vec::new();
        if kind == Kind::Tracer {
            v.push(layout::tracer_name(field));
        }
        v.extend_from_slice(others);
        v
    }

    /// u, h and rho of a gas-like type, each where the file has it. u comes from the
    /// internal energies, else from the temperatures (in K).
    fn gas_state(&self, kind: Kind, units: &Units, gamma: f64) -> Result<[Option<Vec<f64>>; 3]> {
        let u_names = self.names(
            kind,
            &layout::INTERNAL_ENERGIES,
            &layout::INTERNAL_ENERGY_NAMES,
        );
        let mut u = self.optional(&u_names, &layout::INTERNAL_ENERGIES.dims)?;
        let t_name = match kind {
            Kind::Tracer => layout::tracer_name(&layout::TEMPERATURES),
            _ => layout::TEMPERATURES.name,
        };
        if u.is_none() && self.has(t_name) {
            let t = self.src.read_f64(&self.path(t_name), self.n, 1)?;
            u = Some(
                t.into_iter()
                    .map(|k| units.internal_energy(k, gamma))
                    .collect(),
            );
        }
        let h_names = self.names(
            kind,
            &layout::SMOOTHING_LENGTHS,
            &layout::SMOOTHING_LENGTH_NAMES,
        );
        let h = self.optional(&h_names, &layout::SMOOTHING_LENGTHS.dims)?;
        let rho_names = self.names(kind, &layout::DENSITIES, &layout::DENSITY_NAMES);
        let rho = self.optional(&rho_names, &layout::DENSITIES.dims)?;
        Ok([u, h, rho])
    }
}

/// One particle type's group appended to `p`.
#[allow(clippy::too_many_arguments)]
fn read_type(
    src: &Source,
    group: &str,
    t: usize,
    kind: Kind,
    h: &Header,
    conv: &Conversion,
    (units, gamma): (&Units, f64),
    shift: DVec3,
    p: &mut Particles,
) -> Result<()> {
    let coords = format!("{group}/{}", layout::COORDINATES.name);
    let datasets = src.datasets(group)?;
    if !datasets.iter().any(|d| d == layout::COORDINATES.name) {
        return Err(src.fail(&coords, "no such dataset"));
    }
    let n = src.shape(&coords)?.first().copied().unwrap_or(0) as usize;
    if let Some(declared) = h.counts.get(t).copied().flatten() {
        if declared != n {
            return Err(src.fail(
                &coords,
                format!("{n} rows, but Header/NumPart_ThisFile[{t}] = {declared}"),
            ));
        }
    }
    let g = TypeGroup {
        src,
        name: group.to_string(),
        datasets,
        n,
        conv,
    };
    let pos = g.required(&layout::COORDINATES, 3)?;
    let vel = g.required(&layout::VELOCITIES, 3)?;
    let ids = g.ids()?;
    let mass = g.masses(h, t)?;
    let gas_like = matches!(kind, Kind::Gas | Kind::Tracer);
    let [u, hsml, rho] = if gas_like {
        g.gas_state(kind, units, gamma)?
    } else {
        [None, None, None]
    };
    let phi = g.optional(&[layout::POTENTIALS.name], &layout::POTENTIALS.dims)?;
    let at = |v: &Option<Vec<f64>>, i: usize| v.as_ref().map_or(0.0, |v| v[i]);
    let first = p.len();
    for i in 0..n {
        let x = DVec3::new(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]) - shift;
        let v = DVec3::new(vel[3 * i], vel[3 * i + 1], vel[3 * i + 2]);
        p.push(ids[i], kind, mass[i], x, v, at(&u, i));
        let k = first + i;
        if gas_like {
            p.h[k] = at(&hsml, i);
            p.density[k] = at(&rho, i);
        }
        p.potential[k] = at(&phi, i);
    }
    Ok(())
}

/// The time in the Header, in the file's time unit (galmix writes its internal units).
pub fn read_time(path: &Path) -> Result<f64> {
    let src = Source::open(path)?;
    Ok(header(&src)?.time)
}

/// The contours stored in the file (`/Contours/Contour<id>`), in order of id; none where
/// the file has no such group.
pub fn read_contours(path: &Path) -> Result<Vec<Membership>> {
    let src = Source::open(path)?;
    if !src.has_group(CONTOURS) {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for name in src.datasets(CONTOURS)? {
        let full = format!("{CONTOURS}/{name}");
        let id: u32 = name
            .strip_prefix("Contour")
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| src.fail(&full, "not named Contour<id>"))?;
        let n = src.shape(&full)?.first().copied().unwrap_or(0) as usize;
        let members = src.read_u64(&full, n)?;
        if members.len() < 2 {
            return Err(src.fail(&full, "a contour needs at least two members"));
        }
        out.push(Membership { id, members });
    }
    out.sort_by_key(|c| c.id);
    Ok(out)
}
