//! The 3D Sedov-Taylor blast (params/sedov.toml) against the self-similar shock radius
//! R(t) = 1.15167 (E t^2 / rho0)^(1/5), in hierarchical steps with and without the
//! limiter and wake-up, and in global steps as the reference.
//!
//! The runs are at n_side = N_SIDE (CI's two cores). The shock radius is where the
//! spherically averaged density rises halfway to its peak (src/analysis/sedov_blast.rs);
//! it leads the self-similar radius by a fraction of a smoothing length, 10.9% at 20^3,
//! 7.5% at 24^3 and 4.5% at 32^3 (within 5% from 32^3, params/sedov.toml's resolution),
//! and the density peak lags it (0.956, 0.930, 0.950). Run
//!   cargo test --release --test sedov -- --nocapture
//! to see the table, and SEDOV_N=32 (any n_side) to run the table at another resolution
//! (`cargo test --release --test sedov table -- --nocapture --ignored`).

use galmix::analysis::sedov_blast::{self, SedovReport};
use galmix::backend::cpu::CpuBackend;
use galmix::config::{GravitySolver, Params, TimestepScheme};
use galmix::engine::Simulation;
use std::time::Instant;

struct Outcome {
    label: String,
    report: SedovReport,
    /// Largest |E - E(0)| / E(0) at the block (step) ends.
    energy_error: f64,
    steps: u64,
    updates: u64,
    seconds: f64,
}

/// The blast of params/sedov.toml with `overrides`, run to its t_end.
fn run_blast(label: &str, overrides: &[String]) -> Outcome {
    let start = Instant::now();
    let params = Params::sedov_default(overrides).expect("params/sedov.toml");
    let t_end = params.run.t_end;
    let particles = galmix::ic::build(&params).expect("sedov initial conditions");
    let mut sim = Simulation::new(params.clone(), particles, Box::new(CpuBackend::new()))
        .expect("simulation at t = 0");
    let e0 = sim.energies().total();
    let mut energy_error = 0.0f64;
    while t_end - sim.time > 1e-12 * t_end {
        // a hierarchical run's dt_next is the block, dt_max, which divides t_end
        let dt = sim.dt_next.min(t_end - sim.time);
        if let Err(e) = sim.advance(dt) {
            panic!("{label}: {e}");
        }
        energy_error = energy_error.max((sim.energies().total() / e0 - 1.0).abs());
        assert!(sim.step < 100_000, "runaway step count");
    }
    let report = sedov_blast::of_run(&params, &sim.particles, sim.time).expect("measure");
    Outcome {
        label: label.to_string(),
        report,
        energy_error,
        steps: sim.step,
        updates: sim.updates,
        seconds: start.elapsed().as_secs_f64(),
    }
}

fn print(o: &Outcome) {
    println!(
        "{:<38} R/R_ss {:.4}  peak at {:.4} R_ss, {:.2} rho0  |dE/E| {:.2e}  {} steps, {} updates, {:.1} s",
        o.label,
        o.report.ratio(),
        o.report.peak_radius / o.report.self_similar_radius,
        o.report.peak_density,
        o.energy_error,
        o.steps,
        o.updates,
        o.seconds
    );
}

/// CI's resolution: 20^3 = 8000 particles, 2h = 0.34 R at t_end.
const N_SIDE: u32 = 20;

fn at(n: u32, extra: &[&str]) -> Vec<String> {
    let mut o = vec![format!("initial_conditions.sedov.n_side={n}")];
    o.extend(extra.iter().map(|s| s.to_string()));
    o
}

const GLOBAL: &[&str] = &["timestep.scheme=\"global\""];
const HIERARCHICAL: &[&str] = &[];
const UNLIMITED: &[&str] = &["timestep.limiter=false", "timestep.wakeup=false"];

/// params/sedov.toml as given: 32^3 particles, hierarchical with the limiter and the
/// wake-up, no gravity, a periodic box; the SPH density rho0 to 1% and the thermal energy
/// E plus the background's.
#[test]
fn params_file_starts() {
    let params = Params::sedov_default(&[]).expect("params/sedov.toml");
    assert!(params.domain.periodic);
    assert_eq!(params.timestep.scheme, TimestepScheme::Hierarchical);
    assert!(params.timestep.limiter && params.timestep.wakeup);
    assert_eq!(params.gravity.solver, GravitySolver::None);
    let particles = galmix::ic::build(&params).expect("sedov initial conditions");
    assert_eq!(particles.len(), 32 * 32 * 32);
    let sim = Simulation::new(params, particles, Box::new(CpuBackend::new())).unwrap();
    let e = sim.energies();
    assert!((e.thermal - 1.0 - 1e-6).abs() < 1e-12, "{e:?}");
    let spread = sim
        .particles
        .density
        .iter()
        .map(|r| (r - 1.0).abs())
        .fold(0.0, f64::max);
    // the kernel sum's own error on a lattice (measured 4.2e-3)
    assert!(spread < 1e-2, "{spread}");
}

/// With the limiter and the wake-up, hierarchical steps put the shock where global steps
/// put it (within 1%; measured 0.05%), keep the energy within 1% (measured 0.11%; global
/// 0.04%) and update the particles several times fewer times (measured 5.3x). Against
/// the self-similar radius, at 20^3: the density peak lies inside it and the shock
/// radius outside (measured 0.956 and 1.109), within 0.8 h of it (measured 0.64 h), and
/// nearer it than at 16^3 (the 5% of the issue holds from 32^3: 1.045).
#[test]
fn hierarchical_blast_follows_the_self_similar_radius() {
    let global = run_blast("global", &at(N_SIDE, GLOBAL));
    let bins = run_blast("hierarchical", &at(N_SIDE, HIERARCHICAL));
    let coarse = run_blast("hierarchical, 16^3", &at(16, HIERARCHICAL));
    for o in [&global, &bins, &coarse] {
        print(o);
    }
    for o in [&global, &bins] {
        let r = &o.report;
        assert!(
            o.energy_error < 0.01,
            "{}: |dE/E| {}",
            o.label,
            o.energy_error
        );
        assert!(
            r.peak_radius < r.self_similar_radius && r.self_similar_radius < r.shock_radius,
            "{}: {r}",
            o.label
        );
        let lead = (r.shock_radius - r.self_similar_radius) / r.h_at_shock;
        assert!(lead < 0.8 && r.ratio() < 1.15, "{}: {r}", o.label);
    }
    assert!(
        coarse.report.ratio() > bins.report.ratio(),
        "{}",
        coarse.report
    );
    let same = bins.report.shock_radius / global.report.shock_radius - 1.0;
    assert!(
        same.abs() < 0.01,
        "hierarchical/global shock radius - 1 = {same}"
    );
    assert!(
        bins.updates * 3 < global.updates,
        "{} {}",
        bins.updates,
        global.updates
    );
}

/// Without the limiter and the wake-up the ambient gas sleeps on dt_max while the shock
/// arrives: a particle hit mid-step is kicked by the blast's pressure only at its step's
/// end, with forces that do not pair with its woken neighbours', and the energy is not
/// kept (measured |dE/E| = 1.8%, 17x the limited run's 0.11%, at 20^3).
#[test]
fn without_limiter_and_wakeup_energy_is_not_kept() {
    let unlimited = run_blast("hierarchical, no limiter/wake-up", &at(N_SIDE, UNLIMITED));
    print(&unlimited);
    assert!(
        unlimited.energy_error > 0.01,
        "|dE/E| {}",
        unlimited.energy_error
    );
}

/// The table at SEDOV_N (default 32): global, hierarchical, hierarchical without the
/// limiter and the wake-up.
#[test]
#[ignore]
fn table() {
    let n = std::env::var("SEDOV_N").map_or(32, |v| v.parse().expect("SEDOV_N"));
    for (label, extra) in [
        ("global", GLOBAL),
        ("hierarchical", HIERARCHICAL),
        ("hierarchical, no limiter/wake-up", UNLIMITED),
    ] {
        let o = run_blast(&format!("{n}^3 {label}"), &at(n, extra));
        print(&o);
        print!("{}", o.report);
    }
}
