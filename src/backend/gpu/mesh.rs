//! The mesh passes on the device (gravity/mesh.wgsl): mass assignment, its sources
//! read from the gas the density pass left where they are that gas (the others sent),
//! and the interpolation of the mesh's fields at the particles. Over a batch, each
//! member has its own mesh, its nodes one part of the node arrays.

use super::batch::{
    split, AssignRequest, InterpolateRequest, Layout, MemberId, ReplyBody, Request, Targets,
};
use super::layout::{f32x3, Body, MeshUniform};
use super::member::{Assigned, MemberHost};
use super::{rows, Device, Link, Pass, Segment, Timed};
use crate::gravity::mesh::{Assignment, MeshGeometry};
use crate::{Error, Result};
use glam::DVec3;

impl MemberHost {
    /// Mass per mesh node, accumulated in 64-bit fixed point (exact, in any order). Where
    /// the sources hold the gas the last density pass left on the device, the device
    /// reads it there and only the other sources are sent.
    pub(super) fn assign_mass(
        &mut self,
        link: &mut dyn Link,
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
        let mut mesh = MeshUniform::new(geom, scheme, pos.len(), scale);
        let row_of = self.gas_rows_of(pos, mass);
        // the sources placed from the gas grid's origin where the gas is read
        let from = match row_of {
            Some(_) => self.grid_origin,
            None => geom.origin,
        };
        let shift = f32x3(from - geom.origin);
        let sent = |k: usize| {
            row_of
                .as_ref()
                .is_none_or(|r| r[k] as usize >= self.gas.len())
        };
        if row_of.is_some() {
            mesh.from_gas = self.gas.len() as u32;
            mesh.shift = shift;
        }
        let request = AssignRequest {
            mesh,
            gas: row_of.as_ref().map(|_| self.generation),
            sources: (0..pos.len())
                .filter(|&k| sent(k))
                .map(|k| Body::new(pos[k], from, mass[k]))
                .collect(),
            nodes: nodes as u32,
        };
        let reply = self.call(link, Request::Assign(request))?;
        let ReplyBody::Assign { hi, lo, generation } = reply else {
            unreachable!("an assignment reply")
        };
        self.keep_assigned(generation, geom.origin, (from, shift), row_of, pos, mass);
        let inv_scale = 1.0 / scale as f64;
        Ok(hi
            .iter()
            .zip(&lo)
            .map(|(&hi, &lo)| (((hi as u64) << 32) | lo as u64) as f64 * inv_scale)
            .collect())
    }

    /// Where the sources are the gas the last density pass left on the device (source k
    /// the gas particle of gas row s for k = gas[s], as where every gravitating particle
    /// is a source in index order), each source's row on the device: the gas by row
    /// first, then the others in order. Checked value by value.
    fn gas_rows_of(&self, pos: &[DVec3], mass: &[f64]) -> Option<Vec<u32>> {
        let n_gas = self.gas.len();
        if n_gas == 0 || self.gas_pos.len() != n_gas || pos.len() < n_gas {
            return None;
        }
        let mut row_of = vec![u32::MAX; pos.len()];
        for (s, &k) in self.gas.iter().enumerate() {
            let k = k as usize;
            if k >= pos.len() || pos[k] != self.gas_pos[s] || mass[k] != self.gas_mass[s] {
                return None;
            }
            row_of[k] = s as u32;
        }
        let others = row_of.iter_mut().filter(|r| **r == u32::MAX);
        for (next, r) in (n_gas as u32..).zip(others) {
            *r = next;
        }
        Some(row_of)
    }

    /// The assignment's sources as the device now holds them, for the passes that read
    /// them there (the copies' room kept from step to step).
    fn keep_assigned(
        &mut self,
        generation: u64,
        origin: DVec3,
        placed: (DVec3, [f32; 3]),
        row_of: Option<Vec<u32>>,
        pos: &[DVec3],
        mass: &[f64],
    ) {
        let a = self.assigned.get_or_insert_with(Assigned::default);
        a.generation = generation;
        a.origin = origin;
        (a.from, a.shift) = placed;
        a.gas = row_of.as_ref().map(|_| self.generation);
        a.row_of = row_of;
        a.pos.clear();
        a.pos.extend_from_slice(pos);
        a.mass.clear();
        a.mass.extend_from_slice(mass);
    }

    /// The mesh's node fields (a_x, a_y, a_z, phi) interpolated at `pos`, in f32.
    pub(super) fn interpolate(
        &mut self,
        link: &mut dyn Link,
        geom: &MeshGeometry,
        scheme: Assignment,
        fields: &[[f64; 4]],
        pos: &[DVec3],
    ) -> Result<Vec<[f64; 4]>> {
        if pos.is_empty() {
            return Ok(Vec::new());
        }
        let read = self
            .assigned
            .as_ref()
            .is_some_and(|a| a.origin == geom.origin && a.pos[..] == *pos);
        let mut mesh = MeshUniform::new(geom, scheme, pos.len(), 1.0);
        let targets = match &self.assigned {
            Some(a) if read => {
                mesh.shift = a.shift;
                Targets::Assigned {
                    generation: a.generation,
                    n: pos.len() as u32,
                }
            }
            _ => Targets::Rows(
                pos.iter()
                    .map(|&x| Body::new(x, geom.origin, 0.0))
                    .collect(),
            ),
        };
        let request = InterpolateRequest {
            mesh,
            fields: fields.iter().map(|f| f.map(|x| x as f32)).collect(),
            targets,
        };
        let ReplyBody::Interpolate(at) = self.call(link, Request::Interpolate(request))? else {
            unreachable!("an interpolation reply")
        };
        let field = |r: usize| at[r].map(|x| x as f64);
        // read at the assignment's sources, the rows come in the device's order
        Ok(
            match self.assigned.as_ref().and_then(|a| a.row_of.as_ref()) {
                Some(row_of) if read => row_of.iter().map(|&r| field(r as usize)).collect(),
                _ => (0..at.len()).map(field).collect(),
            },
        )
    }
}

impl Device {
    /// Mesh mass assignment of every member of `batch`, each onto its own mesh.
    pub(super) fn assign_batch(
        &mut self,
        batch: &[(MemberId, &AssignRequest)],
    ) -> Result<Vec<ReplyBody>> {
        let mut layout = Layout::default();
        let mut nodes = 0u32;
        let mut cohort = Vec::with_capacity(batch.len());
        for &(member, r) in batch {
            let first_gas = match r.gas {
                Some(generation) => self.assigned_gas(member, generation, r.mesh.from_gas)?,
                None => 0,
            };
            cohort.push((member, layout.rows, r.len() as u32));
            layout.push(r.len(), |m| {
                m.mesh = r.mesh;
                m.first = first_gas;
                m.first_extra = nodes;
            });
            nodes += r.nodes;
        }
        self.mesh_cohort.generation += 1;
        self.mesh_cohort.members = cohort;
        let generation = self.mesh_cohort.generation;
        let n = layout.rows as usize;
        let gathers = batch.iter().any(|(_, r)| r.mesh.from_gas > 0);
        let bytes = 4 * nodes as u64;
        let body = std::mem::size_of::<Body>() as u64;
        let out = self.pass(
            Pass {
                upload_group: None,
                clears: &[(|b| &b.mass_hi, bytes), (|b| &b.mass_lo, bytes)],
                segments: &[Segment {
                    family: |f| &f.mesh,
                    steps: &[("gather_gas", if gathers { n } else { 0 }), ("assign", n)],
                    timed: Timed {
                        phase: |t| &mut t.assign,
                        kind: |k| &mut k.mass_assignment,
                    },
                }],
                reads: &[(|b| &b.mass_hi, 0, bytes), (|b| &b.mass_lo, 0, bytes)],
            },
            |up, b| {
                b.batch_u.write(up, &[layout.uniform(0)])?;
                b.members.write(up, &layout.members)?;
                b.mesh_sources.ensure(up.gpu, n as u64 * body)?;
                for ((_, r), m) in batch.iter().zip(&layout.members) {
                    let at = (m.first_row + r.mesh.from_gas) as u64 * body;
                    b.mesh_sources.write_at(up, at, &r.sources)?;
                }
                // the gas the gathers read stays as its density pass left it
                b.gas_pos.ensure(up.gpu, 16)?;
                b.gas_mass.ensure(up.gpu, 16)?;
                b.mass_hi.ensure(up.gpu, bytes)?;
                b.mass_lo.ensure(up.gpu, bytes)?;
                // bound by the family's interpolation, unused here
                b.mesh_targets.ensure(up.gpu, 16)?;
                b.mesh_fields.ensure(up.gpu, 16)?;
                b.mesh_out.ensure(up.gpu, 16)
            },
        )?;
        let counts = || batch.iter().map(|(_, r)| r.nodes as usize);
        let (hi, lo): (Vec<u32>, Vec<u32>) = (rows(&out[0]), rows(&out[1]));
        Ok(split(&hi, counts())
            .into_iter()
            .zip(split(&lo, counts()))
            .map(|(hi, lo)| ReplyBody::Assign { hi, lo, generation })
            .collect())
    }

    /// The member's first gas slot, where the gas its density pass `generation` left is
    /// still on the device and is the `n` gas the member's assignment reads.
    fn assigned_gas(&self, member: MemberId, generation: u64, n: u32) -> Result<u32> {
        let gas = self.cohort.find(member, generation)?;
        if gas.n != n {
            return Err(Error::Invalid(format!(
                "GPU: a mesh assignment reads {n} gas particles, the density pass left {}",
                gas.n
            )));
        }
        Ok(gas.first)
    }

    /// The mesh fields of every member of `batch` at its targets, each from its own mesh.
    pub(super) fn interpolate_batch(
        &mut self,
        batch: &[(MemberId, &InterpolateRequest)],
    ) -> Result<Vec<ReplyBody>> {
        let mut layout = Layout::default();
        let mut nodes = 0u32;
        // where each member's targets come from: its rows, or its sources' first row
        let mut resident = Vec::with_capacity(batch.len());
        for &(member, r) in batch {
            resident.push(match r.targets {
                Targets::Rows(_) => None,
                Targets::Assigned { generation, n } => {
                    Some(self.mesh_cohort.find(member, generation, n)?)
                }
            });
            layout.push(r.targets.len(), |m| {
                m.mesh = r.mesh;
                m.first_extra = nodes;
            });
            nodes += r.fields.len() as u32;
        }
        let n = layout.rows as usize;
        let bytes = 16 * n as u64;
        let body = std::mem::size_of::<Body>() as u64;
        let out = self.pass(
            Pass {
                upload_group: None,
                clears: &[],
                segments: &[Segment {
                    family: |f| &f.mesh,
                    steps: &[("interpolate", n)],
                    timed: Timed {
                        phase: |t| &mut t.interpolate,
                        kind: |k| &mut k.interpolation,
                    },
                }],
                reads: &[(|b| &b.mesh_out, 0, bytes)],
            },
            |up, b| {
                b.batch_u.write(up, &[layout.uniform(0)])?;
                b.members.write(up, &layout.members)?;
                b.mesh_targets.ensure(up.gpu, n as u64 * body)?;
                b.mesh_sources.ensure(up.gpu, 16)?;
                for ((&(_, r), m), from) in batch.iter().zip(&layout.members).zip(&resident) {
                    let at = m.first_row as u64 * body;
                    match (&r.targets, from) {
                        (Targets::Rows(rows), _) => b.mesh_targets.write_at(up, at, rows)?,
                        (t, Some(first)) => {
                            let len = t.len() as u64 * body;
                            up.copy(
                                &b.mesh_sources,
                                *first as u64 * body,
                                &b.mesh_targets,
                                at,
                                len,
                            )
                        }
                        (_, None) => unreachable!("resident targets have a first row"),
                    }
                }
                b.mesh_fields.ensure(up.gpu, 16 * nodes as u64)?;
                for ((_, r), m) in batch.iter().zip(&layout.members) {
                    b.mesh_fields
                        .write_at(up, 16 * m.first_extra as u64, &r.fields)?;
                }
                b.gas_pos.ensure(up.gpu, 16)?;
                b.gas_mass.ensure(up.gpu, 16)?;
                b.mass_hi.ensure(up.gpu, 16)?;
                b.mass_lo.ensure(up.gpu, 16)?;
                b.mesh_out.ensure(up.gpu, bytes)
            },
        )?;
        let at: Vec<[f32; 4]> = rows(&out[0]);
        Ok(split(&at, batch.iter().map(|(_, r)| r.targets.len()))
            .into_iter()
            .map(ReplyBody::Interpolate)
            .collect())
    }
}
