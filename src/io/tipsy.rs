//! TIPSY binary snapshots (the format of Gasoline and ChaNGa, read by pynbody, yt and Topsy),
//! in the standard big-endian ("XDR") layout:
//!   header: f64 time; i32 nbodies, ndim, nsph, ndark, nstar, pad   (32 bytes)
//!   gas:    f32 mass, pos[3], vel[3], rho, temp, hsmooth, metals, phi (48 bytes)
//!   dark:   f32 mass, pos[3], vel[3], eps, phi                        (36 bytes)
//!   star:   f32 mass, pos[3], vel[3], metals, tform, eps, phi         (44 bytes)
//! Particle IDs go to the ASCII auxiliary array `<file>.iord` that pynbody reads; tracers
//! are written after the gas in the gas block and flagged in `<file>.galmix_kind`.
//! Temperatures are in K; everything else in internal units; eps = a/2 (S2 force is
//! Newtonian beyond a = 2 eps, as a Gasoline spline softening is beyond 2 eps).

pub use super::snapshot::SnapshotInfo;
use super::snapshot::{RunContext, Snapshot, SnapshotFormat};
use crate::particles::{Kind, Particles};
use crate::units::Units;
use crate::{Error, Result};
use glam::DVec3;
use std::io::Write;
use std::path::Path;

const HEADER: usize = 32;
const GAS: usize = 48;
const DARK: usize = 36;
const STAR: usize = 44;

/// The TIPSY implementation of the snapshot seam.
pub struct Tipsy;

impl SnapshotFormat for Tipsy {
    fn extension(&self) -> &'static str {
        "tipsy"
    }
    fn write(
        &self,
        path: &Path,
        particles: &Particles,
        info: &SnapshotInfo,
        _run: Option<&RunContext>,
    ) -> Result<()> {
        write(path, particles, info)
    }
    fn read(&self, path: &Path, units: &Units, gamma: f64) -> Result<Snapshot> {
        read_snapshot(path, units, gamma)
    }
    fn read_time(&self, path: &Path) -> Result<f64> {
        read_time(path)
    }
}

/// File order: gas, tracers (in the gas block), dark, stars; storage order within a kind.
pub fn file_order(p: &Particles) -> Vec<usize> {
    let mut order = Vec::with_capacity(p.len());
    for kind in [Kind::Gas, Kind::Tracer, Kind::Dark, Kind::Star] {
        order.extend(p.indices_of(kind));
    }
    order
}

/// Write the snapshot and its auxiliary arrays (IDs; kinds where there are tracers).
pub fn write(path: &Path, p: &Particles, info: &SnapshotInfo) -> Result<()> {
    let order = file_order(p);
    let nsph = p.count(Kind::Gas) + p.count(Kind::Tracer);
    let ndark = p.count(Kind::Dark);
    let nstar = p.count(Kind::Star);
    let eps = (0.5 * info.softening) as f32;
    crate::io::atomic::write_atomic(path, |w| {
        w.write_all(&info.time.to_be_bytes())?;
        for v in [
            p.len() as i32,
            3,
            nsph as i32,
            ndark as i32,
            nstar as i32,
            0,
        ] {
            w.write_all(&v.to_be_bytes())?;
        }
        let put = |w: &mut dyn Write, vals: &[f32]| -> std::io::Result<()> {
            for v in vals {
                w.write_all(&v.to_be_bytes())?;
            }
            Ok(())
        };
        for &i in &order {
            let x = p.pos[i].as_vec3();
            let v = p.vel[i].as_vec3();
            let base = [p.mass[i] as f32, x.x, x.y, x.z, v.x, v.y, v.z];
            let phi = p.potential[i] as f32;
            match p.kind[i] {
                Kind::Gas | Kind::Tracer => {
                    let temp = info.units.temperature_k(p.u[i], info.gamma) as f32;
                    put(w, &base)?;
                    put(w, &[p.density[i] as f32, temp, p.h[i] as f32, 0.0, phi])?;
                }
                Kind::Dark => {
                    put(w, &base)?;
                    put(w, &[eps, phi])?;
                }
                Kind::Star => {
                    put(w, &base)?;
                    put(w, &[0.0, 0.0, eps, phi])?;
                }
            }
        }
        Ok(())
    })?;
    write_aux(&aux_path(path, "iord"), order.iter().map(|&i| p.id[i]))?;
    if p.count(Kind::Tracer) > 0 {
        write_aux(
            &aux_path(path, "galmix_kind"),
            order.iter().map(|&i| p.kind[i] as u64),
        )?;
    }
    Ok(())
}

/// pynbody's name for an auxiliary array beside a snapshot: `<file>.<array>`.
pub fn aux_path(path: &Path, array: &str) -> std::path::PathBuf {
    super::snapshot::beside(path, array)
}

/// pynbody's ASCII auxiliary array: the count, then one value per line.
fn write_aux(path: &Path, values: impl ExactSizeIterator<Item = u64>) -> Result<()> {
    crate::io::atomic::write_atomic(path, |w| {
        writeln!(w, "{}", values.len())?;
        for v in values {
            writeln!(w, "{v}")?;
        }
        Ok(())
    })
}

/// Read a TIPSY file (either byte order, with or without the header pad) into particles,
/// with IDs from `<file>.iord` when it exists. Temperatures are converted to u.
pub fn read(path: &Path, units: &Units, gamma: f64) -> Result<Particles> {
    Ok(read_snapshot(path, units, gamma)?.particles)
}

/// [`read`], with the time of the header.
pub fn read_snapshot(path: &Path, units: &Units, gamma: f64) -> Result<Snapshot> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let header = Header::parse(path, &bytes)?;
    let n = header.nsph + header.ndark + header.nstar;
    let ids = read_aux(path, "iord", n)?;
    // tracers are flagged in the gas block (kind 3)
    let kinds = read_aux(path, "galmix_kind", n)?;
    let f32_at = |o: usize| {
        let b: [u8; 4] = bytes[o..o + 4].try_into().unwrap();
        if header.big_endian {
            f32::from_be_bytes(b)
        } else {
            f32::from_le_bytes(b)
        }
    };
    let mut p = Particles::default();
    let mut off = header.start;
    let mut k = 0usize;
    for (kind, n, size) in [
        (Kind::Gas, header.nsph, GAS),
        (Kind::Dark, header.ndark, DARK),
        (Kind::Star, header.nstar, STAR),
    ] {
        for _ in 0..n {
            let f = |j: usize| f32_at(off + 4 * j) as f64;
            let pos = DVec3::new(f(1), f(2), f(3));
            let vel = DVec3::new(f(4), f(5), f(6));
            let u = if kind == Kind::Gas {
                // the gas block: gas, and tracers (flagged below), with temperatures
                units.internal_energy(f(8), gamma)
            } else {
                0.0
            };
            let id = ids.as_ref().map_or(k as u64, |v| v[k]);
            let kind = stored_kind(path, k, kind, kinds.as_ref().map(|v| v[k]))?;
            p.push(id, kind, f(0), pos, vel, u);
            if kind == Kind::Gas || kind == Kind::Tracer {
                p.density[k] = f(7);
                p.h[k] = f(9);
                p.potential[k] = f(11);
            }
            off += size;
            k += 1;
        }
    }
    Ok(Snapshot {
        particles: p,
        time: header.time,
    })
}

/// The kind of particle `k` of a `block` (gas, dark, star), given its flag in
/// `<file>.galmix_kind` if there is one: tracers (3) sit in the gas block.
fn stored_kind(path: &Path, k: usize, block: Kind, flag: Option<u64>) -> Result<Kind> {
    match flag {
        Some(3) if block == Kind::Gas => Ok(Kind::Tracer),
        Some(v) if v == block as u64 => Ok(block),
        None => Ok(block),
        Some(v) => Err(Error::format(
            aux_path(path, "galmix_kind"),
            format!("particle {k}: kind {v} in the {block:?} block"),
        )),
    }
}

/// A checked TIPSY header: byte order, time, counts, and where the particles start.
struct Header {
    big_endian: bool,
    time: f64,
    nsph: usize,
    ndark: usize,
    nstar: usize,
    /// 32 with the pad, 28 without.
    start: usize,
}

impl Header {
    /// The header of a whole file's `bytes`, checked against the file's length.
    fn parse(path: &Path, bytes: &[u8]) -> Result<Header> {
        let fail = |m: String| Error::format(path, m);
        if bytes.len() < 28 {
            return Err(fail(format!(
                "not a TIPSY file: {} bytes, shorter than a header (28)",
                bytes.len()
            )));
        }
        let Some(be) = big_endian(bytes) else {
            return Err(fail(
                "not a TIPSY file: ndim is not 3 in either byte order".into(),
            ));
        };
        let i32_at = |o: usize| {
            let b: [u8; 4] = bytes[o..o + 4].try_into().unwrap();
            if be {
                i32::from_be_bytes(b)
            } else {
                i32::from_le_bytes(b)
            }
        };
        let counts = [i32_at(8), i32_at(16), i32_at(20), i32_at(24)];
        // summed in i64: three i32 counts near i32::MAX would wrap round to a small nbodies
        let sum: i64 = counts[1..].iter().map(|&c| i64::from(c)).sum();
        if counts.iter().any(|&c| c < 0) || i64::from(counts[0]) != sum {
            return Err(fail(format!(
                "TIPSY header is inconsistent: nbodies {} nsph {} ndark {} nstar {}",
                counts[0], counts[1], counts[2], counts[3]
            )));
        }
        let (nsph, ndark, nstar) = (counts[1] as usize, counts[2] as usize, counts[3] as usize);
        let body = nsph * GAS + ndark * DARK + nstar * STAR;
        let start = if bytes.len() == HEADER + body {
            HEADER
        } else if bytes.len() == 28 + body {
            28
        } else {
            return Err(fail(format!(
                "truncated or corrupt TIPSY file: the header promises {nsph} gas, {ndark} dark and {nstar} star particles ({} bytes), the file has {} bytes",
                HEADER + body,
                bytes.len()
            )));
        };
        Ok(Header {
            big_endian: be,
            time: time_in(bytes, be),
            nsph,
            ndark,
            nstar,
            start,
        })
    }
}

/// The byte order of a TIPSY header (at least 16 bytes): big-endian if ndim (bytes 12..16)
/// reads 3 that way, little-endian if it reads 3 the other way, else not TIPSY.
fn big_endian(header: &[u8]) -> Option<bool> {
    let ndim: [u8; 4] = header.get(12..16)?.try_into().ok()?;
    if i32::from_be_bytes(ndim) == 3 {
        Some(true)
    } else if i32::from_le_bytes(ndim) == 3 {
        Some(false)
    } else {
        None
    }
}

/// The f64 time at the start of a header (at least 8 bytes) in its byte order.
fn time_in(header: &[u8], big_endian: bool) -> f64 {
    let time: [u8; 8] = header[..8].try_into().unwrap();
    if big_endian {
        f64::from_be_bytes(time)
    } else {
        f64::from_le_bytes(time)
    }
}

/// The time in a TIPSY header (internal units), without reading the particles.
pub fn read_time(path: &Path) -> Result<f64> {
    use std::io::Read;
    let mut header = [0u8; 16];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut header))
        .map_err(|e| Error::io(path, e))?;
    let be = big_endian(&header).ok_or_else(|| {
        Error::format(path, "not a TIPSY file: ndim is not 3 in either byte order")
    })?;
    Ok(time_in(&header, be))
}

/// An ASCII auxiliary array of `n` unsigned values beside the snapshot, if present.
fn read_aux(path: &Path, array: &str, n: usize) -> Result<Option<Vec<u64>>> {
    let aux = aux_path(path, array);
    let Ok(text) = std::fs::read_to_string(&aux) else {
        return Ok(None);
    };
    let mut lines = text.split_whitespace();
    let fail = |m: String| Error::format(&aux, m);
    let count: usize = lines
        .next()
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| fail("first line must be the particle count".into()))?;
    if count != n {
        return Err(fail(format!(
            "holds {count} values, the snapshot has {n} particles"
        )));
    }
    let ids: Vec<u64> = lines
        .map(|s| {
            s.parse::<u64>()
                .map_err(|_| fail(format!("`{s}` is not an unsigned integer")))
        })
        .collect::<Result<_>>()?;
    if ids.len() != n {
        return Err(fail(format!("truncated: {} of {n} values", ids.len())));
    }
    Ok(Some(ids))
}
