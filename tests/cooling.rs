//! The cooling integrator (issue 6 item 3): a uniform periodic box of gas cooling from
//! 10^6 K at fixed density, stepped with Simulation::advance at steps from 1/100 to 10
//! cooling times, against an independent adaptive RK4 integration of dT/dt = -C rho
//! Λ̂(T) from the same cooling function: within 1% in temperature at every output, and
//! never below the floor.

mod common;
use common::params;

use galmix::backend::cpu::CpuBackend;
use galmix::engine::Simulation;
use galmix::thermal::Cooling;

/// T(t) by RK4 with steps of 1e-3 of the local cooling time, never below the floor.
fn reference(c: &Cooling, t0: f64, rho: f64, t_end: f64, floor: f64) -> f64 {
    let (mut t, mut time) = (t0, 0.0);
    let f = |t: f64| if t <= floor { 0.0 } else { c.dtemp_dt(t, rho) };
    while time < t_end {
        let rate = f(t).abs();
        let h = if rate > 0.0 {
            (1e-3 * t / rate).min(t_end - time)
        } else {
            t_end - time
        };
        let k1 = f(t);
        let k2 = f(t + 0.5 * h * k1);
        let k3 = f(t + 0.5 * h * k2);
        let k4 = f(t + h * k3);
        t = (t + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)).max(floor);
        time += h;
    }
    t
}

#[test]
fn uniform_box_cools_as_the_ode_says() {
    let floor = 1.0e4;
    let p = params(&[
        "initial_conditions.generator=\"lattice\"",
        "initial_conditions.lattice.n_side=6",
        "domain.periodic=true",
        "gravity.solver=\"none\"",
        "thermal.cooling=true",
        "thermal.e_min_k=1.0e4",
    ]);
    let units = p.units.resolve();
    let gamma = p.sph.gamma;
    let mut gas = galmix::ic::build(&p).unwrap();
    let u0 = units.internal_energy(1.0e6, gamma);
    gas.u.iter_mut().for_each(|u| *u = u0);
    let cooling = Cooling::new(&units, gamma, floor);
    let probe = Simulation::new(p.clone(), gas.clone(), Box::new(CpuBackend::new())).unwrap();
    let rho = probe.particles.density[0];
    let t_cool = 1.0e6 / cooling.dtemp_dt(1.0e6, rho).abs();
    for factor in [0.01, 0.1, 1.0, 10.0] {
        let dt = factor * t_cool;
        let mut sim = Simulation::new(p.clone(), gas.clone(), Box::new(CpuBackend::new())).unwrap();
        let mut worst: f64 = 0.0;
        let steps = ((20.0 * t_cool / dt).ceil() as usize).clamp(4, 2000);
        for k in 1..=steps {
            sim.advance(dt).unwrap();
            let t_sim = sim.temperature_k(0);
            let t_ref = reference(&cooling, 1.0e6, rho, k as f64 * dt, floor);
            assert!(t_sim >= floor * (1.0 - 1e-12), "below the floor: {t_sim}");
            worst = worst.max((t_sim - t_ref).abs() / t_ref);
        }
        eprintln!(
            "dt = {factor} t_cool ({steps} steps): max |T - T_ref| / T_ref = {worst:.2e}, final T = {:.4e} K",
            sim.temperature_k(0)
        );
        assert!(worst < 0.01, "dt = {factor} t_cool: {worst}");
    }
}
