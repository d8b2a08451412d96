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

/// Λ(T)/n_H² against Sutherland & Dopita (1993)'s zero-metal collisional-ionisation-equilibrium
/// table (assets/reference/sd93_mzero_cie.txt, its column `log(lambda net)`: the net rate at
/// n_H = 1 cm^-3, so Λ/n_H², the code's normalisation; their Λ_N = Λ/(n_e n_t) is the next
/// column) at every tabulated T from 10^4.3 to 10^8 K.
///
/// From 10^5 K up (free-free, He+ and H recombination) the two agree within 10%, plus the
/// table's rounding to 0.01 dex (1.2%). Below, KWH96's rates are Cen (1992)'s fits, whose
/// collisional-excitation cooling of H (the 10^4.3-10^4.7 K peak) runs to 1.8 times SD93's
/// atomic data and whose He+ peak sits lower and slightly hotter (0.84 of SD93 at 10^4.85),
/// with He/H = 0.079 here against SD93's 0.064: a difference of the model, not of a rate
/// copied wrong (each rate is KWH96 Table 1's), bounded there by a factor 2.
#[test]
fn cooling_curve_matches_sutherland_dopita() {
    let table = include_str!("../assets/reference/sd93_mzero_cie.txt");
    let (mut worst_hot, mut worst_peaks) = (1.0f64, 1.0f64);
    for line in table.lines().filter(|l| !l.starts_with('#')) {
        let col: Vec<f64> = line
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        let (log_t, log_net) = (col[0], col[4]);
        if !(4.3..=8.0).contains(&log_t) {
            continue;
        }
        let ours = galmix::thermal::cooling::lambda_hat(10f64.powf(log_t));
        let ratio = ours / 10f64.powf(log_net);
        println!("log T {log_t:.2}: ours / SD93 = {ratio:.3}");
        let worst = if log_t >= 5.0 {
            &mut worst_hot
        } else {
            &mut worst_peaks
        };
        if (ratio.ln()).abs() > (worst.ln()).abs() {
            *worst = ratio;
        }
    }
    println!("worst ratio: {worst_hot:.3} from 10^5 K, {worst_peaks:.3} below");
    assert!((worst_hot - 1.0).abs() < 0.10 + 0.012, "{worst_hot}");
    assert!((0.5..2.0).contains(&worst_peaks), "{worst_peaks}");
}
