//! The tracer pass on the device (tracers/sampling.wgsl): h and the gas density at each
//! tracer, the gas fields interpolated there and, for active tracers, the SPH force of
//! the gas with the viscosity scaled by q_ij.

use super::layout::{
    f32x3, AccDudt, PosH, SphUniform, TracerResult, TracerUniform, VelU, ViscosityUniform,
};
use super::{rows, GpuBackend, Pass};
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

impl GpuBackend {
    /// The tracer pass for the tracers `index` (ascending) over the gas the last density
    /// pass left on the device, with the rule and viscosity of `setup`.
    pub(super) fn tracer_pass(
        &mut self,
        p: &mut Particles,
        setup: &SphSetup,
        q_ij: Option<f64>,
        index: Vec<u32>,
    ) -> Result<TracerFields> {
        if index.is_empty() {
            return Ok(TracerFields::default());
        }
        if self.gas_sorted.is_empty() {
            return Err(Error::Invalid(
                "tracers need gas: the run has tracers but no gas".into(),
            ));
        }
        let origin = self.grid_origin;
        // the gas's total acceleration is final once gravity is in; it holds until the
        // next density pass
        let gas_acc = (!self.gas_acc_uploaded).then(|| {
            let acc = |i: usize| AccDudt {
                acc: f32x3(p.acc[i]),
                dudt: p.dudt[i] as f32,
            };
            self.gas_sorted
                .iter()
                .map(|&i| acc(i as usize))
                .collect::<Vec<_>>()
        });
        let uniform = TracerUniform {
            n: index.len() as u32,
            is_active: q_ij.is_some() as u32,
            _pad0: 0,
            _pad1: 0,
            viscosity: ViscosityUniform::scaled(&setup.viscosity, q_ij),
        };
        let bytes = (index.len() * std::mem::size_of::<TracerResult>()) as u64;
        let out = self.pass(
            Pass {
                family: |f| &f.tracers,
                upload_group: None,
                clears: &[],
                steps: &[("tracer_pass", index.len())],
                reads: &[(|b| &b.tracer_out, 0, bytes)],
                phase: |t| &mut t.tracers,
            },
            |up, b, al| {
                let (pos_h, vel_u) = tracer_rows(p, &index, origin);
                if let Some(gas_acc) = &gas_acc {
                    b.gas_acc_dudt.write(up, gas_acc, al)?;
                }
                b.sph_u.write(up, &[SphUniform::new(setup)], al)?;
                b.tracer_u.write(up, &[uniform], al)?;
                b.tracer_pos_h.write(up, &pos_h, al)?;
                b.tracer_vel_u.write(up, &vel_u, al)?;
                b.tracer_out.ensure(up.gpu, bytes, al)
            },
        )?;
        self.gas_acc_uploaded = true;

        let clock = Instant::now();
        let samples = rows::<TracerResult>(&out[0])
            .into_iter()
            .map(|r| r.sample());
        let fields = TracerFields::store_samples(p, index, samples, q_ij.is_some());
        self.times.host += clock.elapsed().as_secs_f64();
        Ok(fields)
    }
}
