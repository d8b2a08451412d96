//! The 3D Sod shock tube (params/sod.toml) against the exact Riemann solution.
//!
//! The exact solver (Toro ch. 4) and the measurement are the library's
//! (src/analysis/riemann.rs, src/analysis/sod.rs); its own tests check it against Toro's
//! tables and the conservation laws.
//!
//! The simulation test runs the tube at two resolutions. What must hold against the exact
//! solution: the star pressures and the post-shock density within a few per cent, the
//! shock within half a smoothing length, and the L1 errors falling with resolution; the L1
//! errors' upper bounds are regression bounds (this code's own output plus 30%). Run
//!   cargo test --release --test sod -- --nocapture
//! to see the table.

use galmix::analysis::riemann::{Riemann, Side, State};
use galmix::analysis::sod::{self, Regions, SodErrors};
use galmix::backend::cpu::CpuBackend;
use galmix::config::Params;
use galmix::engine::Simulation;
use std::path::Path;
use std::time::Instant;

const GAMMA: f64 = 1.4;
const SOD_LEFT: State = State::new(1.0, 0.0, 1.0);
const SOD_RIGHT: State = State::new(0.125, 0.0, 0.1);

const T_END: f64 = 0.2;
/// The main discontinuity (the mirror one is at x = 0 = 2).
const X0: f64 = 1.0;

struct Outcome {
    n: u32,
    steps: u64,
    seconds: f64,
    errors: SodErrors,
}

/// The tube at `n` lattice points per unit length on the left. The cross-section is kept
/// at 16 left (8 right) lattice spacings: the periodic backend needs 2h < box/2, which a
/// fixed 0.125 (params/sod.toml's box, made for n = 128) breaks below n ≈ 80.
fn run_tube(n: u32) -> Outcome {
    let start = Instant::now();
    let width = 16.0 / n as f64;
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("params/sod.toml");
    let overrides = [
        format!("initial_conditions.sod.n_per_length={n}"),
        format!("domain.box_size=[2.0, {width}, {width}]"),
    ];
    let params = Params::from_file(&file, &overrides).expect("params/sod.toml");
    assert_eq!(params.run.t_end, T_END);
    assert_eq!(params.sph.gamma, GAMMA);
    let particles = galmix::ic::build(&params).expect("sod initial conditions");
    let mut sim = Simulation::new(params, particles, Box::new(CpuBackend::new()))
        .expect("simulation at t = 0");
    while sim.time < T_END {
        let remaining = T_END - sim.time;
        if remaining <= 1e-12 * T_END {
            break;
        }
        // do not leave a sliver of a step before t_end: split the last two evenly
        let dt = if sim.dt_next >= remaining {
            remaining
        } else if sim.dt_next > 0.5 * remaining {
            0.5 * remaining
        } else {
            sim.dt_next
        };
        sim.advance(dt).expect("step");
        assert!(sim.step < 100_000, "runaway step count");
    }
    assert!((sim.time - T_END).abs() <= 1e-12, "t = {}", sim.time);
    // slabs of one right-state lattice spacing for the shock search
    let errors = sod::measure(
        &sim.particles,
        sim.time,
        GAMMA,
        (SOD_LEFT, SOD_RIGHT),
        &Regions::default(),
        2.0 / n as f64,
    )
    .expect("sod measurement");
    Outcome {
        n,
        steps: sim.step,
        seconds: start.elapsed().as_secs_f64(),
        errors,
    }
}

/// params/sod.toml as given (n = 128 in a 0.125 cross-section) starts: the box holds the
/// kernels (2h < box / 2) and the particle count is the file's.
#[test]
fn params_file_starts() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("params/sod.toml");
    let params = Params::from_file(&file, &[]).expect("params/sod.toml");
    assert_eq!(params.run.name, "sod");
    let particles = galmix::ic::build(&params).expect("sod initial conditions");
    assert_eq!(particles.len(), 128 * 16 * 16 + 64 * 8 * 8);
    let sim = Simulation::new(params, particles, Box::new(CpuBackend::new()))
        .expect("simulation at t = 0");
    let p = &sim.particles;
    let bulk = |lo: f64, hi: f64| {
        let v: Vec<f64> = (0..p.len())
            .filter(|&i| p.pos[i].x > lo && p.pos[i].x < hi)
            .map(|i| p.density[i])
            .collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let spread = v.iter().map(|r| (r / mean - 1.0).abs()).fold(0.0, f64::max);
        (mean, spread)
    };
    for ((mean, spread), rho) in [(bulk(0.2, 0.8), 1.0), (bulk(1.2, 1.8), 0.125)] {
        assert!(
            (mean / rho - 1.0).abs() < 2e-3 && spread < 2e-3,
            "{mean} ± {spread}"
        );
    }
    assert!(sim.dt_next > 0.0 && sim.dt_next < 0.01);
}

/// Regression bounds, not accuracy criteria: this code's own n = 64 L1 errors in
/// 0.6 < x < 1.4 (measured 1.64e-2, 3.00e-2 and 1.86e-2) plus ~30%, so that a change that
/// makes the tube worse shows. What must hold against the exact solution is below: the
/// star pressures, the post-shock density, the shock position, and the L1 errors falling
/// with resolution. (Without artificial viscosity, alpha = beta = 0, the velocity error is
/// 6.1e-2 from post-shock ringing, with alpha = 0.1, beta = 0.2 it is 5.0e-2; an
/// unstaggered cubic lattice, src/ic/sod.rs, gives 4.1e-2, 7.3e-2 and 4.6e-2.)
const L1_REGRESSION_RHO: f64 = 0.021;
const L1_REGRESSION_U: f64 = 0.039;
const L1_REGRESSION_P: f64 = 0.024;
/// Against the exact solver: relative tolerance on the star pressures and the post-shock
/// density at n = 64
/// (measured: -1.1%, -0.4%, -1.9%; without viscosity the post-shock pressure and density
/// are 8% and 11% high, with alpha = 0.1 7% and 7%; on the unstaggered lattice p* is +40%
/// left and -13% right of the contact).
const STAR_P_TOL: f64 = 0.03;
const POST_SHOCK_RHO_TOL: f64 = 0.04;
/// Largest shock position error in post-shock smoothing lengths (measured 0.07 h at
/// n = 32 and 0.13 h at n = 64).
const SHOCK_TOL_H: f64 = 0.5;

#[test]
fn sod_shock_tube_converges_to_exact_solution() {
    let exact = Riemann::solve(GAMMA, SOD_LEFT, SOD_RIGHT).unwrap();
    let x_shock = X0 + exact.wave_speeds().1 * T_END;
    let runs: Vec<Outcome> = [32, 64].into_iter().map(run_tube).collect();
    let window = Regions::default().window;

    let mut table = String::new();
    table.push_str(&format!(
        "Sod shock tube at t = {T_END}, L1 errors over {} < x < {} (exact shock at x = {x_shock:.4})\n",
        window.0, window.1
    ));
    table.push_str(
        "  n/length  particles  steps   time[s]   L1(rho)    L1(v_x)    L1(P)      shock x   |dx|/h   P*(left)  P*(right)  rho(post)\n",
    );
    for r in &runs {
        table.push_str(&format!(
            "  {:8}  {:9}  {:5}  {:8.1}   {:.3e}  {:.3e}  {:.3e}  {:.4}    {:.2}     {:.4}    {:.4}     {:.4}\n",
            r.n,
            r.errors.particles,
            r.steps,
            r.seconds,
            r.errors.l1_density,
            r.errors.l1_velocity,
            r.errors.l1_pressure,
            r.errors.shock_x,
            (r.errors.shock_x - x_shock).abs() / r.errors.h_post_shock,
            r.errors.p_star_left,
            r.errors.p_star_right,
            r.errors.rho_post_shock
        ));
    }
    table.push_str(&format!(
        "  exact                                                                   {x_shock:.4}    0.00     {:.4}    {:.4}     {:.4}\n",
        exact.p_star,
        exact.p_star,
        exact.rho_star(Side::Right)
    ));
    println!("{table}");
    eprintln!("{table}");

    let (coarse, fine) = (&runs[0].errors, &runs[1].errors);
    let fine_n = runs[1].n;
    // must hold: the star state and the shock against the exact solver
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    for (what, value, exact_value, tol) in [
        (
            "star pressure left of the contact",
            fine.p_star_left,
            exact.p_star,
            STAR_P_TOL,
        ),
        (
            "star pressure right of the contact",
            fine.p_star_right,
            exact.p_star,
            STAR_P_TOL,
        ),
        (
            "post-shock density",
            fine.rho_post_shock,
            exact.rho_star(Side::Right),
            POST_SHOCK_RHO_TOL,
        ),
    ] {
        assert!(
            rel(value, exact_value) < tol,
            "n = {fine_n}: {what} is {value}, exact {exact_value}"
        );
    }
    for r in &runs {
        let e = &r.errors;
        assert!(
            (e.shock_x - x_shock).abs() < SHOCK_TOL_H * e.h_post_shock,
            "n = {}: shock at x = {}, exact {x_shock}, h = {}",
            r.n,
            e.shock_x,
            e.h_post_shock
        );
    }
    // after what must hold: the L1 errors
    for (what, c, f, bound) in [
        (
            "density",
            coarse.l1_density,
            fine.l1_density,
            L1_REGRESSION_RHO,
        ),
        (
            "velocity",
            coarse.l1_velocity,
            fine.l1_velocity,
            L1_REGRESSION_U,
        ),
        (
            "pressure",
            coarse.l1_pressure,
            fine.l1_pressure,
            L1_REGRESSION_P,
        ),
    ] {
        // must hold: convergence towards the exact solution
        assert!(
            f < c,
            "L1 {what} error does not fall with resolution: {c} -> {f}"
        );
        // regression: no worse than this code was
        assert!(
            f < bound,
            "regression: L1 {what} error at n = {fine_n} is {f}, above {bound} (this \
             code's own error plus ~30%)"
        );
    }
}
