//! The run's gravity solver, chosen once at setup by `gravity.solver`: direct summation
//! (the exact oracle, isolated boxes), adaptive P3M, or none. Every solver answers the same
//! question: the accelerations and potentials (with G) at a set of targets from a set of
//! sources. External fields (the static halo) are added apart (`super::external`).

use super::ap3m::{Ap3m, Ap3mStats};
use super::direct;
use super::mesh_ops::MeshOps;
use crate::config::{GravityParams, GravitySolver as SolverKind};
use crate::domain::Domain;
use crate::Result;
use glam::DVec3;

/// The particles that source the field.
#[derive(Clone, Copy, Debug)]
pub struct Sources<'a> {
    pub pos: &'a [DVec3],
    pub mass: &'a [f64],
}

/// Where the field is wanted, and the mass each target contributes as a source (0 if
/// none), so that a mesh solver can remove its self-interaction exactly.
#[derive(Clone, Copy, Debug)]
pub struct Targets<'a> {
    pub pos: &'a [DVec3],
    pub self_mass: &'a [f64],
}

/// Accelerations and potentials at the targets, in their order.
pub type Field = (Vec<DVec3>, Vec<f64>);

/// The part of the field an evaluation computes, for a step that kicks the long-range
/// force on the block step and the short-range force on each particle's own (Springel
/// 2005 §3, as GADGET-2 does with its PM force). Long + Short = Whole.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    Whole,
    /// The base mesh's field (AP3M level 0); none for a solver without a mesh.
    Long,
    /// Everything else: the refinements and pair corrections (all of a meshless field).
    Short,
    /// `Short`'s accelerations alone, for a caller that reads no potential (a
    /// hierarchical tick before its block's end): a solver may skip the potential and
    /// return zeros for it; the accelerations are `Short`'s, bit for bit.
    ShortAcceleration,
}

impl Part {
    /// Whether the base mesh is left out (`Short` and `ShortAcceleration`).
    pub fn is_short(self) -> bool {
        matches!(self, Part::Short | Part::ShortAcceleration)
    }

    /// Whether the caller reads the potential.
    pub fn wants_potential(self) -> bool {
        self != Part::ShortAcceleration
    }
}

pub trait GravitySolver: Send {
    /// The field of `sources` at `targets`; `mesh_ops` does the backend's share (mass
    /// assignment and short-range pair sums) where the solver has one.
    fn accelerations(
        &mut self,
        mesh_ops: &mut dyn MeshOps,
        domain: &Domain,
        sources: Sources,
        targets: Targets,
    ) -> Result<Field>;

    /// One part of the field (`Part`); a solver without a mesh has no long-range part.
    fn field_part(
        &mut self,
        mesh_ops: &mut dyn MeshOps,
        domain: &Domain,
        sources: Sources,
        targets: Targets,
        part: Part,
    ) -> Result<Field> {
        match part {
            Part::Long => Ok((
                vec![DVec3::ZERO; targets.pos.len()],
                vec![0.0; targets.pos.len()],
            )),
            Part::Whole | Part::Short | Part::ShortAcceleration => {
                self.accelerations(mesh_ops, domain, sources, targets)
            }
        }
    }

    /// What the last evaluation did (AP3M's meshes, pairs and phase times), taken from
    /// the solver; None for solvers without statistics.
    fn take_stats(&mut self) -> Option<Ap3mStats> {
        None
    }
}

/// The solver `gravity.solver` names, with the gravitational constant `g` of the run's
/// units.
pub fn from_params(gp: &GravityParams, g: f64) -> Box<dyn GravitySolver> {
    match gp.solver {
        SolverKind::None => Box::new(NoGravity),
        SolverKind::Direct => Box::new(Direct {
            g,
            softening: gp.softening,
        }),
        SolverKind::Ap3m => Box::new(Ap3mSolver {
            g,
            ap3m: Ap3m::new(gp.ap3m_config(), gp.softening),
        }),
    }
}

/// `gravity.solver = "none"`: no self-gravity.
struct NoGravity;

impl GravitySolver for NoGravity {
    fn accelerations(
        &mut self,
        _: &mut dyn MeshOps,
        _: &Domain,
        _: Sources,
        t: Targets,
    ) -> Result<Field> {
        Ok((vec![DVec3::ZERO; t.pos.len()], vec![0.0; t.pos.len()]))
    }
}

/// Direct summation with the S2 softening (src/gravity/direct.rs).
struct Direct {
    g: f64,
    softening: f64,
}

impl GravitySolver for Direct {
    fn accelerations(
        &mut self,
        _: &mut dyn MeshOps,
        _: &Domain,
        s: Sources,
        t: Targets,
    ) -> Result<Field> {
        let sources = direct::Sources::new(s.pos, s.mass);
        Ok(direct::accelerations(
            self.g,
            self.softening,
            &sources,
            t.pos,
            t.self_mass,
        ))
    }
}

/// Adaptive P3M (src/gravity/ap3m.rs), its mesh kernels cached across evaluations.
struct Ap3mSolver {
    g: f64,
    ap3m: Ap3m,
}

impl GravitySolver for Ap3mSolver {
    fn accelerations(
        &mut self,
        mesh_ops: &mut dyn MeshOps,
        domain: &Domain,
        s: Sources,
        t: Targets,
    ) -> Result<Field> {
        self.ap3m
            .accelerations(mesh_ops, self.g, domain, s.pos, s.mass, t.pos, t.self_mass)
    }

    fn field_part(
        &mut self,
        mesh_ops: &mut dyn MeshOps,
        domain: &Domain,
        s: Sources,
        t: Targets,
        part: Part,
    ) -> Result<Field> {
        self.ap3m.part = part;
        let field = self.accelerations(mesh_ops, domain, s, t);
        self.ap3m.part = Part::Whole;
        field
    }

    fn take_stats(&mut self) -> Option<Ap3mStats> {
        Some(std::mem::take(&mut self.ap3m.stats))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every particle a source and a target.
    fn every_particle<'a>(pos: &'a [DVec3], mass: &'a [f64]) -> (Sources<'a>, Targets<'a>) {
        (
            Sources { pos, mass },
            Targets {
                pos,
                self_mass: mass,
            },
        )
    }
    use crate::backend::cpu::CpuBackend;
    use rand::{Rng, SeedableRng};

    /// Every solver `gravity.solver` names against a pair sum written out here: direct
    /// summation to round-off, AP3M to its force accuracy, none to zero.
    #[test]
    fn each_solver_answers_like_the_pair_sum() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let n = 400;
        let pos: Vec<DVec3> = (0..n)
            .map(|_| DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5)
            .collect();
        let mass = vec![1.0 / n as f64; n];
        let g = 2.0;
        // far beyond the softening, the field is Newton's
        let eps = 1e-4;
        let exact: Vec<DVec3> = (0..n)
            .map(|i| {
                (0..n)
                    .filter(|&j| j != i)
                    .map(|j| {
                        let d = pos[j] - pos[i];
                        g * mass[j] * d / d.length().powi(3)
                    })
                    .sum()
            })
            .collect();
        let mut backend = CpuBackend::new();
        let (sources, targets) = every_particle(&pos, &mass);
        let rms = |acc: &[DVec3]| {
            let e: f64 = acc
                .iter()
                .zip(&exact)
                .map(|(a, b)| (*a - *b).length_squared() / b.length_squared())
                .sum();
            (e / n as f64).sqrt()
        };
        for (kind, tolerance) in [
            (SolverKind::Direct, 1e-9),
            (SolverKind::Ap3m, 1e-2),
            (SolverKind::None, 0.0),
        ] {
            let gp = GravityParams {
                solver: kind,
                softening: eps,
                ..GravityParams::default()
            };
            let mut solver = from_params(&gp, g);
            let (acc, phi) = solver
                .accelerations(&mut backend, &Domain::isolated(), sources, targets)
                .unwrap();
            assert_eq!((acc.len(), phi.len()), (n, n));
            if kind == SolverKind::None {
                assert!(acc.iter().all(|a| *a == DVec3::ZERO) && phi.iter().all(|&p| p == 0.0));
                assert!(solver.take_stats().is_none());
                continue;
            }
            let e = rms(&acc);
            println!("{kind:?}: rms relative force error {e:.2e}");
            assert!(e < tolerance, "{kind:?}: {e}");
            assert_eq!(solver.take_stats().is_some(), kind == SolverKind::Ap3m);
        }
    }

    /// The long- and short-range parts add up to the whole field, target by target, and
    /// AP3M's long part is a smooth field (its base mesh), not the whole. The short part
    /// without its potential has the short part's accelerations, bit for bit.
    #[test]
    fn the_parts_add_up_to_the_whole() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let n = 600;
        // a clump inside a uniform cloud, so AP3M places refinements
        let pos: Vec<DVec3> = (0..n)
            .map(|i| {
                let x = DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5;
                if i % 3 == 0 {
                    0.05 * x + 0.2
                } else {
                    x
                }
            })
            .collect();
        let mass = vec![1.0 / n as f64; n];
        let mut backend = CpuBackend::new();
        let (sources, targets) = every_particle(&pos, &mass);
        for kind in [SolverKind::Direct, SolverKind::Ap3m, SolverKind::None] {
            // cheap FFTs, so that the clump is refined (the short part's meshes)
            let gp = GravityParams {
                solver: kind,
                softening: 1e-3,
                fft_cost: 1e-4,
                refine_threshold: 16,
                ..GravityParams::default()
            };
            let mut solver = from_params(&gp, 1.0);
            let mut part = |part| {
                solver
                    .field_part(&mut backend, &Domain::isolated(), sources, targets, part)
                    .unwrap()
            };
            let whole = part(Part::Whole);
            let long = part(Part::Long);
            let short = part(Part::Short);
            let short_acc = part(Part::ShortAcceleration);
            let depths = solver.take_stats().map_or(0, |s| s.meshes_per_depth.len());
            assert!(
                kind != SolverKind::Ap3m || depths > 2,
                "{kind:?}: refined to {depths}"
            );
            // without the potential, the same accelerations bit for bit
            assert_eq!(short_acc.0, short.0, "{kind:?}");
            if kind == SolverKind::Ap3m {
                assert!(short_acc.1.iter().all(|&p| p == 0.0));
            }
            let scale = whole.0.iter().map(|a| a.length()).fold(0.0, f64::max);
            let mut worst: f64 = 0.0;
            for i in 0..n {
                worst = worst.max((long.0[i] + short.0[i] - whole.0[i]).length() / scale);
                let phi = long.1[i] + short.1[i] - whole.1[i];
                assert!(
                    phi.abs() <= 1e-9 * whole.1[i].abs().max(1e-300),
                    "{kind:?} phi {i}"
                );
            }
            assert!(
                worst < 1e-9,
                "{kind:?}: long + short - whole = {worst:e} of max |a|"
            );
            let long_size = long.0.iter().map(|a| a.length()).fold(0.0, f64::max);
            match kind {
                SolverKind::Ap3m => assert!(long_size > 0.0 && long_size < 0.9 * scale),
                _ => assert_eq!(long_size, 0.0),
            }
        }
    }

    /// Two coincident particles and a third: each solver's potential energy W = sum m phi / 2
    /// against the pair sum of the S2 pair potential (src/gravity/softening.rs), whose value
    /// at r = 0 is finite, phi(0) = -(104/35)/a per unit G m_i m_j: the coincident pair
    /// must contribute -G m_1 m_2 (104/35)/a, three quarters of W here (its force is zero).
    #[test]
    fn coincident_pair_keeps_its_softened_potential() {
        let (a, g) = (0.05, 1.5);
        let pos = [
            DVec3::new(0.1, 0.2, 0.3),
            DVec3::new(0.1, 0.2, 0.3),
            DVec3::new(0.13, 0.18, 0.31),
        ];
        let mass = [1.0, 2.0, 0.5];
        let mut exact = 0.0;
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            let r = (pos[i] - pos[j]).length();
            exact += g * mass[i] * mass[j] * crate::gravity::softening::potential(r, a);
        }
        let mut backend = CpuBackend::new();
        // AP3M to its accuracy: with the pair 1e-3 apart instead W is 0.8% off as well, and
        // the mesh's self-force (removed per target's own mass) leaves 1% between 0 and 1
        for (kind, tolerance, acc_tolerance) in [
            (SolverKind::Direct, 1e-12, 1e-12),
            (SolverKind::Ap3m, 1e-2, 3e-2),
        ] {
            let gp = GravityParams {
                solver: kind,
                softening: a,
                ..GravityParams::default()
            };
            let (acc, phi) = from_params(&gp, g)
                .accelerations(
                    &mut backend,
                    &Domain::isolated(),
                    Sources {
                        pos: &pos,
                        mass: &mass,
                    },
                    Targets {
                        pos: &pos,
                        self_mass: &mass,
                    },
                )
                .unwrap();
            let w: f64 = 0.5 * (0..3).map(|i| mass[i] * phi[i]).sum::<f64>();
            println!("{kind:?}: W {w:.9e}, pair sum {exact:.9e}");
            assert!(
                (w - exact).abs() < tolerance * exact.abs(),
                "{kind:?}: W {w} vs {exact}"
            );
            // the pair's mutual force vanishes: 0 and 1 feel only particle 2, alike
            let da = (acc[0] - acc[1]).length() / acc[1].length();
            assert!(da < acc_tolerance, "{kind:?}: {acc:?}");
        }
    }
}
