//! The tracer pass on the device (tracers/sampling.wgsl): h and the gas density at each
//! tracer, the gas fields interpolated there and, for active tracers, the SPH force of
//! the gas with the viscosity scaled by q_ij. Over a batch, each member's tracers sample
//! its own gas, as its last density pass left it on the device.

use super::batch::{split, Layout, MemberId, ReplyBody, Request, TracerRequest};
use super::layout::{
    f32x3, AccDudt, PosH, SphUniform, TracerResult, TracerUniform, VelU, ViscosityUniform,
};
use super::member::MemberHost;
use super::{rows, Device, Link, Pass, Segment, Timed};
use crate::backend::{SphSetup, TracerFields};
use crate::particles::Particles;
use crate::{Error, Result};
use glam::DVec3;
use std::time::Instant;

/// Positions relative to the grid origin with the previous h, and velocities with u, of
/// the tracers `index`.
fn tracer_rows(p: &Particles, index: &[u32], origin: DVec3) -> (Vec<PosH>, Vec<VelU>) {
    let pos_h = index
        .iter()
        .map(|&t| PosH {
            pos: f32x3(p.pos[t as usize] - origin),
            h: p.h[t as usize] as f32,
        })
        .collect();
    let vel_u = index
        .iter()
        .map(|&t| VelU::new(p.vel[t as usize], p.u[t as usize]))
        .collect();
    (pos_h, vel_u)
}

impl MemberHost {
    /// The tracer pass for the tracers `index` (ascending) over the gas the last density
    /// pass left on the device, with the rule and viscosity of `setup`.
    pub(super) fn tracers(
        &mut self,
        link: &mut dyn Link,
        p: &mut Particles,
        setup: &SphSetup,
        q_ij: Option<f64>,
        index: Vec<u32>,
    ) -> Result<TracerFields> {
        if index.is_empty() {
            return Ok(TracerFields::default());
        }
        if self.gas.is_empty() {
            return Err(Error::Invalid(
                "tracers need gas: the run has tracers but no gas".into(),
            ));
        }
        // the gas's total acceleration is final once gravity is in; it holds until the
        // next density pass
        let gas_acc = (!self.gas_acc_uploaded).then(|| {
            let acc = |i: usize| AccDudt {
                acc: f32x3(p.acc[i]),
                dudt: p.dudt[i] as f32,
            };
            self.gas
                .iter()
                .map(|&i| acc(i as usize))
                .collect::<Vec<_>>()
        });
        let (pos_h, vel_u) = tracer_rows(p, &index, self.grid_origin);
        let request = TracerRequest {
            generation: self.generation,
            sph: SphUniform::new(setup),
            tr: TracerUniform {
                n: index.len() as u32,
                is_active: q_ij.is_some() as u32,
                _pad0: 0,
                _pad1: 0,
                viscosity: ViscosityUniform::scaled(&setup.viscosity, q_ij),
            },
            gas_acc,
            pos_h,
            vel_u,
        };
        let ReplyBody::Tracers(results) = self.call(link, Request::Tracers(request))? else {
            unreachable!("a tracer reply")
        };
        self.gas_acc_uploaded = true;

        let clock = Instant::now();
        let samples = results.into_iter().map(|r| r.sample());
        let fields = TracerFields::store_samples(p, index, samples, q_ij.is_some());
        self.times.host += clock.elapsed().as_secs_f64();
        Ok(fields)
    }
}

impl Device {
    /// The tracer pass of every member of `batch`, each over its own gas.
    pub(super) fn tracer_batch(
        &mut self,
        batch: &[(MemberId, &TracerRequest)],
    ) -> Result<Vec<ReplyBody>> {
        let mut layout = Layout::default();
        let mut gas_first = Vec::with_capacity(batch.len());
        for &(member, r) in batch {
            let res = self.cohort.find(member, r.generation)?;
            gas_first.push(res.first);
            layout.push(r.pos_h.len(), |m| {
                m.grid = res.grid;
                m.sph = r.sph;
                m.tr = r.tr;
                m.first = res.first;
                m.first_cell = res.first_cell;
            });
        }
        let n = layout.rows as usize;
        let bytes = (n * std::mem::size_of::<TracerResult>()) as u64;
        let gas = self.cohort.n;
        let out = self.pass(
            Pass {
                upload_group: None,
                clears: &[],
                segments: &[Segment {
                    family: |f| &f.tracers,
                    steps: &[("tracer_pass", n)],
                    timed: Timed {
                        phase: |t| &mut t.tracers,
                        kind: |k| &mut k.tracers,
                    },
                }],
                reads: &[(|b| &b.tracer_out, 0, bytes)],
            },
            |up, b| {
                for (&(_, r), &first) in batch.iter().zip(&gas_first) {
                    if let Some(acc) = &r.gas_acc {
                        let at = first as u64 * std::mem::size_of::<AccDudt>() as u64;
                        b.gas_acc_dudt.write_at(up, at, acc)?;
                    }
                }
                let pos_h: Vec<PosH> = batch.iter().flat_map(|(_, r)| r.pos_h.clone()).collect();
                let vel_u: Vec<VelU> = batch.iter().flat_map(|(_, r)| r.vel_u.clone()).collect();
                b.batch_u.write(up, &[layout.uniform(gas)])?;
                b.members.write(up, &layout.members)?;
                b.tracer_pos_h.write(up, &pos_h)?;
                b.tracer_vel_u.write(up, &vel_u)?;
                b.tracer_out.ensure(up.gpu, bytes)
            },
        )?;
        let results: Vec<TracerResult> = rows(&out[0]);
        let counts = batch.iter().map(|(_, r)| r.pos_h.len());
        Ok(split(&results, counts)
            .into_iter()
            .map(ReplyBody::Tracers)
            .collect())
    }
}
