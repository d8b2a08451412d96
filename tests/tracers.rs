//! The tracer rules (issue 5) on each backend: tracers never enter another particle's
//! sums, a run with tracers moves the gas exactly as one without, and a tracer in a
//! uniformly moving lattice (thesis §2.2) keeps the lattice velocity with zero
//! acceleration in every dynamics mode.

mod common;
use common::{gpu, params, serial};

use galmix::backend::cpu::CpuBackend;
use galmix::backend::Backend;
use galmix::config::{Params, TracerDynamics, TracerTimestep};
use galmix::engine::Simulation;
use galmix::particles::{Kind, Particles};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const MODES: [TracerDynamics; 3] = [
    TracerDynamics::Active,
    TracerDynamics::Passive,
    TracerDynamics::VelocityField,
];

/// Makes a fresh backend.
type Maker = Box<dyn Fn() -> Box<dyn Backend>>;

/// The CPU backend, and the GPU one where there is an adapter.
fn backends() -> Vec<(&'static str, Maker)> {
    let mut v: Vec<(&'static str, Maker)> = vec![("cpu", Box::new(|| Box::new(CpuBackend::new())))];
    if gpu().is_some() {
        v.push(("gpu", Box::new(|| Box::new(gpu().unwrap()))));
    }
    v
}

/// `n` tracers of mass `mass` scattered through the Evrard sphere's inner half, moving
/// with the local infall, appended after the gas (so gas indices do not change).
fn with_tracers(mut p: Particles, n: usize, mass: f64) -> Particles {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let first_id = p.id.iter().max().unwrap() + 1;
    for k in 0..n {
        let x = loop {
            let x = DVec3::new(rng.gen(), rng.gen(), rng.gen()) * 2.0 - 1.0;
            if x.length() < 0.5 {
                break x;
            }
        };
        p.push(
            first_id + k as u64,
            Kind::Tracer,
            mass,
            x,
            DVec3::ZERO,
            0.05,
        );
    }
    p
}

fn evrard(dynamics: TracerDynamics) -> Params {
    let mut p = params(&["initial_conditions.evrard.n_side=12"]);
    p.tracers.dynamics = dynamics;
    p
}

/// The gas's state, bit for bit: position, velocity, u, density, h, pressure, sound speed,
/// neighbour count, every component of acc, acc_hydro, acc_visc and acc_grav, potential,
/// du/dt and mu_max.
fn gas_bits(p: &Particles) -> Vec<Vec<u64>> {
    let v3 = |v: DVec3| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
    (0..p.len())
        .filter(|&i| p.kind[i] == Kind::Gas)
        .map(|i| {
            let mut bits = Vec::with_capacity(25);
            for v in [p.pos[i], p.vel[i], p.acc[i], p.acc_hydro[i], p.acc_visc[i]] {
                bits.extend(v3(v));
            }
            bits.extend(v3(p.acc_grav[i]));
            for x in [
                p.u[i],
                p.density[i],
                p.h[i],
                p.pressure[i],
                p.sound_speed[i],
                p.potential[i],
                p.dudt[i],
                p.mu_max[i],
            ] {
                bits.push(x.to_bits());
            }
            bits.push(u64::from(p.n_neighbours[i]));
            bits
        })
        .collect()
}

/// Issue 5 item 5: tracers a million times heavier than the gas, crowded into the core,
/// change nothing of the gas's density, h, forces or gravity.
#[test]
fn tracers_never_enter_another_particles_sums() {
    let _serial = serial();
    for (name, make) in backends() {
        for mode in MODES {
            let p = evrard(mode);
            let gas = galmix::ic::build(&p).unwrap();
            let m_gas = gas.mass[0];
            let plain = Simulation::new(p.clone(), gas.clone(), make()).unwrap();
            let traced =
                Simulation::new(p.clone(), with_tracers(gas, 400, 1e6 * m_gas), make()).unwrap();
            let (a, b) = (gas_bits(&plain.particles), gas_bits(&traced.particles));
            assert_eq!(a, b, "{name} {mode:?}: the gas saw the tracers");
            let tp = &traced.particles;
            let t = tp.indices_of(Kind::Tracer);
            assert!(t.iter().all(|&i| tp.density[i] > 0.0 && tp.h[i] > 0.0));
            eprintln!(
                "{name} {mode:?}: gas identical with 400 tracers of 1e6 m_gas; tracer density {:.3e}..{:.3e}",
                t.iter().map(|&i| tp.density[i]).fold(f64::INFINITY, f64::min),
                t.iter().map(|&i| tp.density[i]).fold(0.0, f64::max)
            );
        }
    }
}

/// Issue 5 item 1: with the defaults (tracer gravity off, tracers off the global step)
/// the gas moves bit for bit as without tracers.
#[test]
fn gas_trajectories_are_identical_with_and_without_tracers() {
    let _serial = serial();
    for (name, make) in backends() {
        for mode in MODES {
            let p = evrard(mode);
            let gas = galmix::ic::build(&p).unwrap();
            let m_gas = gas.mass[0];
            let mut plain = Simulation::new(p.clone(), gas.clone(), make()).unwrap();
            let mut traced =
                Simulation::new(p.clone(), with_tracers(gas, 300, 1e-3 * m_gas), make()).unwrap();
            for _ in 0..15 {
                let dt = plain.dt_next;
                assert_eq!(dt.to_bits(), traced.dt_next.to_bits(), "{name} {mode:?}");
                plain.advance(dt).unwrap();
                traced.advance(dt).unwrap();
            }
            assert_eq!(
                gas_bits(&plain.particles),
                gas_bits(&traced.particles),
                "{name} {mode:?}: gas trajectories differ"
            );
            let tp = &traced.particles;
            let moved = tp
                .indices_of(Kind::Tracer)
                .iter()
                .map(|&i| tp.vel[i].length())
                .fold(0.0, f64::max);
            assert!(moved > 0.0, "{name} {mode:?}: the tracers did not move");
            eprintln!(
                "{name} {mode:?}: 15 steps to t = {:.4}, gas bit-identical; fastest tracer {moved:.3}",
                traced.time
            );
        }
    }
}

/// Issue 5 item 2: tracers at the body centres and edge midpoints of a moving periodic
/// lattice keep its velocity and feel no acceleration, to round-off.
#[test]
fn tracer_in_a_uniformly_moving_lattice() {
    let _serial = serial();
    let v0 = DVec3::new(0.3, -0.2, 0.1);
    for (name, make) in backends() {
        for mode in MODES {
            let mut p = params(&[
                "initial_conditions.generator=\"lattice\"",
                "initial_conditions.lattice.n_side=12",
                "initial_conditions.lattice.velocity=[0.3, -0.2, 0.1]",
                "domain.periodic=true",
                "gravity.solver=\"none\"",
            ]);
            p.tracers.dynamics = mode;
            let mut parts = galmix::ic::build(&p).unwrap();
            let step = 1.0 / 12.0;
            let m = 1e-3 * parts.mass[0];
            let u = parts.u[0];
            let n0 = parts.len() as u64;
            let spots = [
                DVec3::new(3.0, 4.0, 5.0) * step,
                DVec3::new(7.0, 2.0, 9.0) * step,
                DVec3::new(6.0, 6.5, 6.0) * step,
                DVec3::new(2.5, 8.0, 3.0) * step,
            ];
            for (k, &x) in spots.iter().enumerate() {
                parts.push(n0 + k as u64, Kind::Tracer, m, x, v0, u);
            }
            let mut sim = Simulation::new(p, parts, make()).unwrap();
            // the acceleration of a pressure change of order P over h, for scale (one
            // pair's term is of this order)
            let tr = sim.particles.indices_of(Kind::Tracer);
            let s0 = &sim.particles;
            let scale = s0.pressure[0] / (s0.density[0] * s0.h[0]);
            for _ in 0..5 {
                let dt = sim.dt_next;
                sim.advance(dt).unwrap();
            }
            let s = &sim.particles;
            let worst_a = tr.iter().map(|&i| s.acc[i].length()).fold(0.0, f64::max) / scale;
            let worst_v = tr
                .iter()
                .map(|&i| (s.vel[i] - v0).length())
                .fold(0.0, f64::max)
                / v0.length();
            eprintln!(
                "{name} {mode:?}: after 5 steps max |a|/(P/(rho h)) {worst_a:.2e}, max |v - v0|/|v0| {worst_v:.2e}"
            );
            // f64 on the CPU; the GPU's f32 sums round to ~1e-7 of their terms
            let tol = if name == "cpu" { 1e-10 } else { 1e-5 };
            assert!(worst_a < tol && worst_v < tol, "{name} {mode:?}");
        }
    }
}

/// Tracers that need a shorter step than the gas (hot ones here) are sub-stepped: each
/// step takes the smallest power of two of sub-steps that brings dt to their limit, their
/// trajectories differ from those of the same tracers crossing each step whole
/// (`tracers.timestep = "global"` fed the same dt: one sub-step), and the gas's step and
/// trajectory stay those of the run without tracers in both.
#[test]
fn hot_tracers_are_sub_stepped_without_touching_the_gas() {
    let _serial = serial();
    for mode in MODES {
        let p = evrard(mode);
        let gas = galmix::ic::build(&p).unwrap();
        let m_gas = gas.mass[0];
        let mut hot = with_tracers(gas.clone(), 50, 1e-3 * m_gas);
        let tr = hot.indices_of(Kind::Tracer);
        for &i in &tr {
            hot.u[i] = 2000.0 * gas.u[0];
        }
        let mut whole_steps = p.clone();
        whole_steps.tracers.timestep = TracerTimestep::Global;
        let cpu = || Box::new(CpuBackend::new());
        let mut plain = Simulation::new(p.clone(), gas, cpu()).unwrap();
        let mut traced = Simulation::new(p.clone(), hot.clone(), cpu()).unwrap();
        let mut single = Simulation::new(whole_steps, hot, cpu()).unwrap();
        let mut counts = Vec::new();
        for _ in 0..3 {
            let dt = plain.dt_next;
            assert_eq!(dt.to_bits(), traced.dt_next.to_bits(), "{mode:?}");
            let dt_t = galmix::engine::timestep::tracer_timestep(
                &traced.particles,
                &p.timestep,
                &traced.setup.viscosity,
                p.gravity.softening,
            );
            let n = traced.tracer_substeps(dt);
            // the smallest power of two that brings dt to the limit
            let fewer = (n / 2).max(1) as f64;
            assert!(
                dt / n as f64 <= dt_t && (n == 1 || dt / fewer > dt_t),
                "{mode:?}: {n} sub-steps of a step {dt:.3e} for a tracer limit {dt_t:.3e}"
            );
            assert_eq!(single.tracer_substeps(dt), 1, "{mode:?}");
            counts.push(n);
            plain.advance(dt).unwrap();
            traced.advance(dt).unwrap();
            single.advance(dt).unwrap();
        }
        // the hot tracers need them at least on the first step (velocity-field tracers take
        // the gas's u there, and cool to it)
        assert!(counts[0] >= 4, "{mode:?}: sub-steps {counts:?}");
        let gas_plain = gas_bits(&plain.particles);
        assert!(
            gas_plain == gas_bits(&traced.particles),
            "{mode:?}: sub-stepped"
        );
        assert!(
            gas_plain == gas_bits(&single.particles),
            "{mode:?}: whole steps"
        );
        let (tp, sp) = (&traced.particles, &single.particles);
        assert!(tr
            .iter()
            .all(|&i| tp.pos[i].is_finite() && tp.vel[i].is_finite()));
        let apart = tr
            .iter()
            .map(|&i| (tp.pos[i] - sp.pos[i]).length())
            .fold(0.0, f64::max);
        eprintln!(
            "{mode:?}: sub-steps {counts:?}; tracers up to {apart:.3e} from their whole-step \
             positions; gas bit-identical"
        );
        // the runs differ only in the tracers' sub-step count, so any difference is theirs
        assert!(
            apart > 0.0,
            "{mode:?}: sub-stepped tracers moved as whole-step ones"
        );
    }
}
