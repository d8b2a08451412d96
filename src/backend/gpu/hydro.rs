//! The hydro force on the device (sph/force.wgsl): thesis eq. 2.1 with Monaghan
//! viscosity over the gas the last density pass left there, for every gas particle or
//! an active set. The member's half sends the viscosity and stores the sums, which come
//! back by row (or in the active list's order); the device's half runs the kernel over
//! every member of a batch, on its own or after the density pass in one submission
//! (`sph.rs`).

use super::batch::{split, HydroRequest, Layout, MemberId, ReplyBody, Request};
use super::layout::{HydroForce, ViscosityUniform};
use super::member::MemberHost;
use super::{rows, Device, Link, Pass, Range, Segment, Timed};
use crate::backend::SphSetup;
use crate::particles::Particles;
use crate::sph::HydroSum;
use crate::{Error, Result};
use std::time::Instant;

/// What a hydro pass sends back (a batch's, or one member's part): acceleration and
/// du/dt, max(-mu_ij) and, where asked for, the viscous part of each row.
pub struct HydroOut {
    pub force: Vec<HydroForce>,
    pub mu_max: Vec<f32>,
    pub visc: Option<Vec<[f32; 4]>>,
}

impl HydroOut {
    /// The sums of each row, as the CPU forms them.
    pub(super) fn sums(&self) -> Vec<HydroSum> {
        let visc = |k: usize| self.visc.as_ref().map(|v| v[k]);
        (0..self.force.len())
            .map(|k| self.force[k].sum(self.mu_max[k], visc(k)))
            .collect()
    }
}

/// What a hydro pass over `n` rows reads: forces (du/dt alone where the acceleration
/// stays on the device, `held`), max(-mu_ij) and, with `diagnostics`, the viscous parts.
pub(super) fn hydro_reads(n: usize, diagnostics: bool, held: bool) -> Vec<Range> {
    let bytes = (n * std::mem::size_of::<HydroForce>()) as u64;
    let force: Range = match held {
        false => (|b| &b.hydro_force, 0, bytes),
        true => (|b| &b.hydro_dudt, 0, n as u64 * 4),
    };
    let mut reads: Vec<Range> = vec![force, (|b| &b.hydro_mu_max, 0, n as u64 * 4)];
    if diagnostics {
        reads.push((|b| &b.hydro_visc, 0, n as u64 * 16));
    }
    reads
}

/// Room for a hydro pass's `n` rows of results.
pub(super) fn hydro_room(
    up: &mut super::context::Upload,
    b: &mut super::bindings::Buffers,
    n: usize,
) -> Result<()> {
    b.hydro_force
        .ensure(up.gpu, (n * std::mem::size_of::<HydroForce>()) as u64)?;
    b.hydro_dudt.ensure(up.gpu, n as u64 * 4)?;
    b.hydro_mu_max.ensure(up.gpu, n as u64 * 4)?;
    b.hydro_visc.ensure(up.gpu, n as u64 * 16)
}

impl MemberHost {
    /// acc_hydro, acc_visc, du/dt and mu_max of every gas particle from the state the last
    /// density pass left, with the viscosity of `setup`.
    pub(super) fn hydro(
        &mut self,
        link: &mut dyn Link,
        p: &mut Particles,
        setup: &SphSetup,
    ) -> Result<()> {
        if self.active.is_some() {
            // the reverse-list buffers hold the active set of density_of
            return Err(Error::Invalid(
                "hydro_forces after density_of: the whole-gas force needs the whole-gas density pass".into(),
            ));
        }
        let sums = self.force_call(link, setup, None)?;
        self.store_hydro(p, &sums);
        Ok(())
    }

    /// A hydro pass's sums into the gas they are of: the active set of the last
    /// `density_of` (in its list's order), else every gas particle by row.
    pub(super) fn store_hydro(&mut self, p: &mut Particles, sums: &[HydroSum]) {
        let clock = Instant::now();
        let sums = sums.iter().copied();
        match &self.active {
            Some(set) => HydroSum::store(p, set.gas.iter().map(|&i| i as usize).zip(sums)),
            None => HydroSum::store_all(p, self.gas.iter().map(|&i| i as usize).zip(sums)),
        }
        self.times.host += clock.elapsed().as_secs_f64();
    }

    /// The force pass with the viscosity of `setup` (for the active set, its h_max and
    /// count); the sums by row, or for the active set in its list's order
    /// (`ActiveSet::gas`).
    pub(super) fn force_call(
        &mut self,
        link: &mut dyn Link,
        setup: &SphSetup,
        active: Option<(f32, u32)>,
    ) -> Result<Vec<HydroSum>> {
        let request = HydroRequest {
            generation: self.generation,
            viscosity: ViscosityUniform::new(&setup.viscosity),
            active,
            diagnostics: !self.spare_diagnostics,
        };
        match self.call(link, Request::Hydro(request))? {
            ReplyBody::Hydro(out) => Ok(out.sums()),
            _ => unreachable!("a hydro reply"),
        }
    }
}

impl Device {
    /// The hydro force of every member of `batch` over the gas of the cohort.
    pub(super) fn hydro_batch(
        &mut self,
        batch: &[(MemberId, &HydroRequest)],
    ) -> Result<Vec<ReplyBody>> {
        // the force rows are written again
        self.hydro_held = None;
        let mut layout = Layout::default();
        let mut counts = Vec::with_capacity(batch.len());
        for &(member, r) in batch {
            let res = self.cohort.find(member, r.generation)?;
            let rows = match r.active {
                Some((_, count)) if count != res.active => {
                    return Err(Error::Invalid(
                        "hydro_forces_of takes the active set of the last density_of".into(),
                    ))
                }
                Some((_, count)) => count,
                None => res.n,
            };
            counts.push(rows as usize);
            layout.push(rows as usize, |m| {
                m.grid = res.grid;
                m.grid.h_max = r.active.map_or(0.0, |a| a.0);
                m.viscosity = r.viscosity;
                m.first = res.first;
                m.first_cell = res.first_cell;
                m.first_extra = res.active_first;
            });
        }
        let entry = if batch[0].1.active.is_some() {
            "hydro_forces_active"
        } else {
            "hydro_forces"
        };
        let n = layout.rows as usize;
        let reads = hydro_reads(n, batch.iter().any(|(_, r)| r.diagnostics), false);
        let gas = self.cohort.n;
        let out = self.pass(
            Pass {
                upload_group: None,
                clears: &[],
                segments: &[force_segment(&[(entry, n)])],
                reads: &reads,
            },
            |up, b| {
                b.batch_u.write(up, &[layout.uniform(gas)])?;
                b.members.write(up, &layout.members)?;
                hydro_room(up, b, n)
            },
        )?;
        let diagnostics = batch.iter().map(|(_, r)| r.diagnostics);
        let parts = hydro_parts(&out, &counts, diagnostics, false);
        Ok(parts.into_iter().map(ReplyBody::Hydro).collect())
    }
}

/// The hydro force's kernels, `steps`.
pub(super) fn force_segment<'a>(steps: &'a [(&'static str, usize)]) -> Segment<'a> {
    Segment {
        family: |f| &f.hydro,
        steps,
        timed: Timed {
            phase: |t| &mut t.forces,
            kind: |k| &mut k.hydro,
        },
    }
}

/// Each member's part of a hydro pass's read-back (`out`: forces, or du/dt alone where
/// the accelerations were `held` on the device, then max(-mu_ij) and, where any member
/// asked, the viscous parts; `counts` rows a member), the viscous part to those who
/// asked (`diagnostics`, a member's each). Held accelerations read as zero.
pub(super) fn hydro_parts(
    out: &[Vec<u8>],
    counts: &[usize],
    diagnostics: impl Iterator<Item = bool>,
    held: bool,
) -> Vec<HydroOut> {
    let forces = match held {
        false => rows::<HydroForce>(&out[0]),
        true => rows::<f32>(&out[0])
            .into_iter()
            .map(|dudt| HydroForce {
                acc: [0.0; 3],
                dudt,
            })
            .collect(),
    };
    let force = split(&forces, counts.iter().copied());
    let mu_max = split(&rows::<f32>(&out[1]), counts.iter().copied());
    let mut visc = out
        .get(2)
        .map(|v| split(&rows::<[f32; 4]>(v), counts.iter().copied()).into_iter());
    force
        .into_iter()
        .zip(mu_max)
        .zip(diagnostics)
        .map(|((force, mu_max), asked)| {
            let part = visc.as_mut().and_then(|v| v.next());
            HydroOut {
                force,
                mu_max,
                visc: part.filter(|_| asked),
            }
        })
        .collect()
}
