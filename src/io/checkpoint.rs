//! Checkpoints: the full state, exactly (every f64 bit), so a restarted run continues bit for
//! bit. Layout (little-endian): magic, version, the resolved parameters as TOML, the clock,
//! the driver's output counters, every particle array, the contours (members in order,
//! thresholds, totals) with the next free particle ID, and an FNV-1a checksum of all of it.

use crate::config::Params;
use crate::particles::{Kind, Particles};
use crate::tracers::contour::Contour;
use crate::{Error, Result};
use glam::DVec3;
use std::path::Path;

const MAGIC: &[u8; 8] = b"GALMIXCK";
const VERSION: u32 = 2;

/// Everything a checkpoint holds.
pub struct Checkpoint {
    pub params: Params,
    pub time: f64,
    pub step: u64,
    pub dt_next: f64,
    /// Index of the next snapshot to write.
    pub snapshot_index: u64,
    pub particles: Particles,
    pub contours: Vec<Contour>,
    /// The next free particle ID (for inserted tracers).
    pub next_id: u64,
}

fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

#[derive(Default)]
struct Out(Vec<u8>);
impl Out {
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        v.iter().for_each(|&x| self.f64(x));
    }
    fn vecs(&mut self, v: &[DVec3]) {
        v.iter().for_each(|x| self.f64s(&x.to_array()));
    }
}

pub fn write(path: &Path, c: &Checkpoint) -> Result<()> {
    let p = &c.particles;
    let mut o = Out::default();
    o.0.extend_from_slice(MAGIC);
    o.0.extend_from_slice(&VERSION.to_le_bytes());
    let text = c.params.to_toml_string();
    o.u64(text.len() as u64);
    o.0.extend_from_slice(text.as_bytes());
    o.f64(c.time);
    o.u64(c.step);
    o.f64(c.dt_next);
    o.u64(c.snapshot_index);
    o.u64(p.len() as u64);
    p.id.iter().for_each(|&v| o.u64(v));
    o.0.extend(p.kind.iter().map(|&k| k as u8));
    for (_, column) in COLUMNS {
        match column {
            Column::Scalars(get, _) => o.f64s(get(p)),
            Column::Vectors(get, _) => o.vecs(get(p)),
            Column::Counts(get, _) => get(p).iter().for_each(|&v| o.u64(v as u64)),
        }
    }
    o.u64(c.next_id);
    o.u64(c.contours.len() as u64);
    for k in &c.contours {
        o.u64(k.id as u64);
        o.f64(k.insert_spacing);
        o.f64(k.remove_spacing);
        o.u64(k.inserted);
        o.u64(k.removed);
        o.f64(k.length_removed);
        o.u64(k.members.len() as u64);
        k.members.iter().for_each(|&m| o.u64(m));
    }
    let sum = fnv1a(&o.0);
    o.u64(sum);
    crate::io::atomic::write_atomic(path, |w| w.write_all(&o.0))
}

struct In<'a> {
    b: &'a [u8],
    at: usize,
    path: &'a Path,
}
impl In<'_> {
    fn take(&mut self, n: usize, what: &str) -> Result<&[u8]> {
        if n > self.b.len() - self.at {
            return Err(Error::format(
                self.path,
                format!(
                    "truncated checkpoint: ends inside {what} (byte {} of {})",
                    self.b.len(),
                    // a corrupt length can be near u64::MAX
                    self.at as u128 + n as u128
                ),
            ));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u64(&mut self, what: &str) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8, what)?.try_into().unwrap()))
    }
    fn f64(&mut self, what: &str) -> Result<f64> {
        Ok(f64::from_bits(self.u64(what)?))
    }
    fn f64s(&mut self, n: usize, what: &str) -> Result<Vec<f64>> {
        (0..n).map(|_| self.f64(what)).collect()
    }
    fn vecs(&mut self, n: usize, what: &str) -> Result<Vec<DVec3>> {
        (0..n)
            .map(|_| {
                Ok(DVec3::new(
                    self.f64(what)?,
                    self.f64(what)?,
                    self.f64(what)?,
                ))
            })
            .collect()
    }
}

/// One particle array of a checkpoint after the IDs and kinds: how to read it from the
/// particles and how to fill it.
#[derive(Clone, Copy)]
enum Column {
    Scalars(
        fn(&Particles) -> &Vec<f64>,
        fn(&mut Particles) -> &mut Vec<f64>,
    ),
    Vectors(
        fn(&Particles) -> &Vec<DVec3>,
        fn(&mut Particles) -> &mut Vec<DVec3>,
    ),
    /// Stored as u64.
    Counts(
        fn(&Particles) -> &Vec<u32>,
        fn(&mut Particles) -> &mut Vec<u32>,
    ),
}

/// The particle arrays after the IDs and kinds in file order, each with the name a
/// truncated file's message gives it.
const COLUMNS: [(&str, Column); 16] = {
    use Column::{Counts, Scalars, Vectors};
    [
        ("masses", Scalars(|p| &p.mass, |p| &mut p.mass)),
        ("positions", Vectors(|p| &p.pos, |p| &mut p.pos)),
        ("velocities", Vectors(|p| &p.vel, |p| &mut p.vel)),
        ("internal energies", Scalars(|p| &p.u, |p| &mut p.u)),
        ("smoothing lengths", Scalars(|p| &p.h, |p| &mut p.h)),
        ("densities", Scalars(|p| &p.density, |p| &mut p.density)),
        ("pressures", Scalars(|p| &p.pressure, |p| &mut p.pressure)),
        (
            "sound speeds",
            Scalars(|p| &p.sound_speed, |p| &mut p.sound_speed),
        ),
        (
            "neighbour counts",
            Counts(|p| &p.n_neighbours, |p| &mut p.n_neighbours),
        ),
        ("accelerations", Vectors(|p| &p.acc, |p| &mut p.acc)),
        (
            "accelerations",
            Vectors(|p| &p.acc_hydro, |p| &mut p.acc_hydro),
        ),
        (
            "accelerations",
            Vectors(|p| &p.acc_visc, |p| &mut p.acc_visc),
        ),
        (
            "accelerations",
            Vectors(|p| &p.acc_grav, |p| &mut p.acc_grav),
        ),
        (
            "potentials",
            Scalars(|p| &p.potential, |p| &mut p.potential),
        ),
        ("du/dt", Scalars(|p| &p.dudt, |p| &mut p.dudt)),
        ("mu_max", Scalars(|p| &p.mu_max, |p| &mut p.mu_max)),
    ]
};

/// The bytes of one particle: its ID, its kind and every column.
const PARTICLE_BYTES: usize = {
    let mut bytes = 8 + 1;
    let mut i = 0;
    while i < COLUMNS.len() {
        bytes += match COLUMNS[i].1 {
            Column::Vectors(..) => 24,
            Column::Scalars(..) | Column::Counts(..) => 8,
        };
        i += 1;
    }
    bytes
};

/// The bytes of a contour without members: ID, spacings, totals and the member count.
const CONTOUR_BYTES: usize = 7 * 8;

impl In<'_> {
    fn fail(&self, message: String) -> Error {
        Error::format(self.path, message)
    }

    /// A count of records of at least `bytes_each` that the rest of the file can hold (a
    /// corrupt one would allocate before the checksum is reached).
    fn count(
        &mut self,
        what: &str,
        bytes_each: usize,
        corrupt: impl Fn(u64) -> String,
    ) -> Result<usize> {
        let n = self.u64(what)?;
        let left = (self.b.len() - self.at) as u64;
        if n > left / bytes_each as u64 {
            return Err(self.fail(format!(
                "truncated or corrupt checkpoint: {} needs at least {bytes_each} bytes each, {left} bytes are left",
                corrupt(n)
            )));
        }
        Ok(n as usize)
    }

    fn parameters(&mut self) -> Result<Params> {
        let len = self.u64("parameters")? as usize;
        let path = self.path;
        let text = std::str::from_utf8(self.take(len, "parameters")?)
            .map_err(|_| Error::format(path, "parameters are not UTF-8"))?
            .to_string();
        let source = format!("{} (parameters)", path.display());
        Params::from_toml_str(&text, &source, &[])
    }

    fn particles(&mut self) -> Result<Particles> {
        let n = self.count("particle count", PARTICLE_BYTES, |n| {
            format!("particle count {n}")
        })?;
        let mut p = Particles {
            id: (0..n).map(|_| self.u64("ids")).collect::<Result<_>>()?,
            ..Default::default()
        };
        p.kind = self
            .take(n, "kinds")?
            .iter()
            .map(|&k| Kind::from_u8(k).ok_or(k))
            .collect::<std::result::Result<_, u8>>()
            .map_err(|k| self.fail(format!("unknown particle kind {k}")))?;
        for (what, column) in COLUMNS {
            match column {
                Column::Scalars(_, column) => *column(&mut p) = self.f64s(n, what)?,
                Column::Vectors(_, column) => *column(&mut p) = self.vecs(n, what)?,
                Column::Counts(_, column) => {
                    *column(&mut p) = (0..n)
                        .map(|_| self.u64(what).map(|c| c as u32))
                        .collect::<Result<_>>()?
                }
            }
        }
        Ok(p)
    }

    fn contour(&mut self) -> Result<Contour> {
        let id = self.u64("contours")? as u32;
        let insert_spacing = self.f64("contours")?;
        let remove_spacing = self.f64("contours")?;
        let inserted = self.u64("contours")?;
        let removed = self.u64("contours")?;
        let length_removed = self.f64("contours")?;
        let m = self.count("contours", 8, |m| format!("a contour of {m} members"))?;
        let members = (0..m)
            .map(|_| self.u64("contour members"))
            .collect::<Result<_>>()?;
        Ok(Contour {
            id,
            members,
            insert_spacing,
            remove_spacing,
            inserted,
            removed,
            length_removed,
        })
    }

    /// The checksum of everything before it, and nothing after it.
    fn checksum(&mut self) -> Result<()> {
        let body_end = self.at;
        let sum = self.u64("checksum")?;
        if self.at != self.b.len() {
            return Err(self.fail(format!(
                "{} trailing bytes after the checksum",
                self.b.len() - self.at
            )));
        }
        if sum != fnv1a(&self.b[..body_end]) {
            return Err(self.fail("checksum mismatch: the checkpoint is corrupt".into()));
        }
        Ok(())
    }
}

pub fn read(path: &Path) -> Result<Checkpoint> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let fail = |m: String| Error::format(path, m);
    if bytes.len() < 20 || &bytes[..8] != MAGIC {
        return Err(fail("not a galmix checkpoint (bad magic)".into()));
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
    if version != VERSION {
        return Err(fail(format!(
            "checkpoint version {version}, this galmix reads {VERSION}"
        )));
    }
    let mut r = In {
        b: &bytes,
        at: 12,
        path,
    };
    let params = r.parameters()?;
    let time = r.f64("clock")?;
    let step = r.u64("clock")?;
    let dt_next = r.f64("clock")?;
    let snapshot_index = r.u64("counters")?;
    let particles = r.particles()?;
    let next_id = r.u64("next particle id")?;
    let n_contours = r.count("contour count", CONTOUR_BYTES, |n| {
        format!("contour count {n}")
    })?;
    let contours = (0..n_contours)
        .map(|_| r.contour())
        .collect::<Result<Vec<_>>>()?;
    r.checksum()?;
    let ck = Checkpoint {
        params,
        time,
        step,
        dt_next,
        snapshot_index,
        particles,
        contours,
        next_id,
    };
    check_state(&ck).map_err(fail)?;
    Ok(ck)
}

/// What a run continues from: a finite clock, finite particles with non-negative masses
/// and energies, distinct IDs below the next free one, and contours of particles that
/// exist. A checkpoint that galmix wrote always passes; one that fails was edited under a
/// right checksum.
fn check_state(ck: &Checkpoint) -> std::result::Result<(), String> {
    let finite = |x: f64| x.is_finite() && x >= 0.0;
    if !finite(ck.time) || !finite(ck.dt_next) {
        return Err(format!(
            "the clock must be finite and >= 0: t = {}, dt = {}",
            ck.time, ck.dt_next
        ));
    }
    let p = &ck.particles;
    if let Some((i, field)) = p.first_non_finite() {
        return Err(format!(
            "particle {i} (id {}): {field} is not finite",
            p.id[i]
        ));
    }
    let bad = (0..p.len()).find(|&i| !finite(p.mass[i]) || !finite(p.u[i]) || !finite(p.h[i]));
    if let Some(i) = bad {
        return Err(format!(
            "particle {i} (id {}): mass {}, internal energy {} and smoothing length {} must be finite and >= 0",
            p.id[i], p.mass[i], p.u[i], p.h[i]
        ));
    }
    let ids: std::collections::HashSet<u64> = p.id.iter().copied().collect();
    if ids.len() != p.len() {
        return Err("a particle ID appears twice".into());
    }
    if let Some(id) = p.id.iter().find(|&&id| id >= ck.next_id) {
        return Err(format!(
            "particle id {id} is not below the next free id {}",
            ck.next_id
        ));
    }
    for c in &ck.contours {
        if let Some(m) = c.members.iter().find(|m| !ids.contains(m)) {
            return Err(format!("contour {}: member {m} is no particle", c.id));
        }
    }
    Ok(())
}
