//! The 3D Sod shock tube (params/sod.toml) against the exact Riemann solution.
//!
//! The exact solver follows Toro, "Riemann Solvers and Numerical Methods for Fluid
//! Dynamics" (3rd ed., 2009), ch. 4: Newton iteration on the pressure function
//! f(p) = f_L(p) + f_R(p) + u_R - u_L for p*, u* = (u_L + u_R)/2 + (f_R(p*) - f_L(p*))/2,
//! and sampling of the wave pattern (shock or rarefaction either side of the contact) at
//! S = x/t. It is checked against the star-region values Toro tabulates for his five test
//! problems (test 1 is Sod's) and against the conservation laws.
//!
//! The simulation test runs the tube at two resolutions and prints the L1 errors; run
//!   cargo test --release --test sod -- --nocapture
//! to see the table.

use galmix::backend::cpu::CpuBackend;
use galmix::config::Params;
use galmix::engine::Simulation;
use galmix::Kind;
use std::path::Path;
use std::time::Instant;

// ---------------------------------------------------------------------------------------
// Exact Riemann solver for the 1D Euler equations with a gamma-law gas
// ---------------------------------------------------------------------------------------

/// Primitive state: density, velocity, pressure.
#[derive(Clone, Copy, Debug, PartialEq)]
struct State {
    rho: f64,
    u: f64,
    p: f64,
}

impl State {
    const fn new(rho: f64, u: f64, p: f64) -> State {
        State { rho, u, p }
    }
    fn sound_speed(&self, gamma: f64) -> f64 {
        (gamma * self.p / self.rho).sqrt()
    }
}

/// The solved star region of a Riemann problem.
#[derive(Clone, Copy, Debug)]
struct Riemann {
    gamma: f64,
    left: State,
    right: State,
    c_left: f64,
    c_right: f64,
    /// Pressure and velocity between the two non-linear waves.
    p_star: f64,
    u_star: f64,
}

/// f_K(p) and f_K'(p) (Toro §4.2-4.3): shock branch for p > p_K,
/// rarefaction branch otherwise.
fn pressure_function(p: f64, k: &State, c_k: f64, gamma: f64) -> (f64, f64) {
    if p > k.p {
        let a = 2.0 / ((gamma + 1.0) * k.rho);
        let b = (gamma - 1.0) / (gamma + 1.0) * k.p;
        let q = (a / (p + b)).sqrt();
        ((p - k.p) * q, q * (1.0 - 0.5 * (p - k.p) / (b + p)))
    } else {
        let ratio = p / k.p;
        let f = 2.0 * c_k / (gamma - 1.0) * (ratio.powf((gamma - 1.0) / (2.0 * gamma)) - 1.0);
        let df = ratio.powf(-(gamma + 1.0) / (2.0 * gamma)) / (k.rho * c_k);
        (f, df)
    }
}

impl Riemann {
    fn solve(gamma: f64, left: State, right: State) -> Riemann {
        let c_l = left.sound_speed(gamma);
        let c_r = right.sound_speed(gamma);
        let du = right.u - left.u;
        // pressure positivity condition (Toro §4.3): otherwise a vacuum forms
        assert!(
            2.0 * (c_l + c_r) / (gamma - 1.0) > du,
            "the initial states generate a vacuum"
        );
        let mut p = Self::guess(gamma, &left, &right, c_l, c_r);
        const TOL: f64 = 1e-12;
        let mut converged = false;
        for _ in 0..100 {
            let (f_l, df_l) = pressure_function(p, &left, c_l, gamma);
            let (f_r, df_r) = pressure_function(p, &right, c_r, gamma);
            let mut p_new = p - (f_l + f_r + du) / (df_l + df_r);
            if p_new < 0.0 {
                p_new = TOL;
            }
            let change = 2.0 * (p_new - p).abs() / (p_new + p);
            p = p_new;
            if change < TOL {
                converged = true;
                break;
            }
        }
        assert!(converged, "Newton iteration for p* did not converge");
        let (f_l, _) = pressure_function(p, &left, c_l, gamma);
        let (f_r, _) = pressure_function(p, &right, c_r, gamma);
        Riemann {
            gamma,
            left,
            right,
            c_left: c_l,
            c_right: c_r,
            p_star: p,
            u_star: 0.5 * (left.u + right.u) + 0.5 * (f_r - f_l),
        }
    }

    /// Toro's adaptive initial guess (his routine GUESSP): the primitive-variable
    /// estimate where the states are close, else the two-rarefaction or two-shock one.
    fn guess(gamma: f64, l: &State, r: &State, c_l: f64, c_r: f64) -> f64 {
        let g1 = (gamma - 1.0) / (2.0 * gamma);
        let cup = 0.25 * (l.rho + r.rho) * (c_l + c_r);
        let p_pv = (0.5 * (l.p + r.p) + 0.5 * (l.u - r.u) * cup).max(0.0);
        let (p_min, p_max) = (l.p.min(r.p), l.p.max(r.p));
        if p_max / p_min <= 2.0 && p_min <= p_pv && p_pv <= p_max {
            p_pv
        } else if p_pv < p_min {
            // two-rarefaction approximation (exact when both waves are rarefactions)
            let z = g1;
            let num = c_l + c_r - 0.5 * (gamma - 1.0) * (r.u - l.u);
            let den = c_l / l.p.powf(z) + c_r / r.p.powf(z);
            (num / den).powf(1.0 / z)
        } else {
            // two-shock approximation, evaluated at p_pv
            let g_k = |k: &State| {
                let a = 2.0 / ((gamma + 1.0) * k.rho);
                let b = (gamma - 1.0) / (gamma + 1.0) * k.p;
                (a / (p_pv + b)).sqrt()
            };
            let (g_l, g_r) = (g_k(l), g_k(r));
            ((g_l * l.p + g_r * r.p - (r.u - l.u)) / (g_l + g_r)).max(1e-12)
        }
    }

    /// Density of the star region behind the left (true) or right (false) wave,
    /// from the shock (Rankine-Hugoniot) or isentropic relation.
    fn rho_star(&self, left: bool) -> f64 {
        let g = self.gamma;
        let k = if left { self.left } else { self.right };
        let ratio = self.p_star / k.p;
        if ratio > 1.0 {
            let g6 = (g - 1.0) / (g + 1.0);
            k.rho * (ratio + g6) / (g6 * ratio + 1.0)
        } else {
            k.rho * ratio.powf(1.0 / g)
        }
    }

    /// Speed of the (leading edge of the) left and right waves: (left, right). For a shock
    /// this is the shock speed, for a rarefaction the speed of its head.
    fn wave_speeds(&self) -> (f64, f64) {
        let g = self.gamma;
        let s = |k: &State, c: f64, sign: f64| {
            let ratio = self.p_star / k.p;
            if ratio > 1.0 {
                k.u + sign * c * ((g + 1.0) / (2.0 * g) * ratio + (g - 1.0) / (2.0 * g)).sqrt()
            } else {
                k.u + sign * c
            }
        };
        (
            s(&self.left, self.c_left, -1.0),
            s(&self.right, self.c_right, 1.0),
        )
    }

    /// The solution at S = x/t (Toro §4.5, his routine SAMPLE).
    fn sample(&self, s: f64) -> State {
        let g = self.gamma;
        let g1 = (g - 1.0) / (2.0 * g);
        let (p_s, u_s) = (self.p_star, self.u_star);
        if s <= u_s {
            let (l, c) = (self.left, self.c_left);
            if p_s > l.p {
                // left shock
                if s <= self.wave_speeds().0 {
                    l
                } else {
                    State::new(self.rho_star(true), u_s, p_s)
                }
            } else {
                // left rarefaction: head, tail, self-similar fan
                let head = l.u - c;
                let tail = u_s - c * (p_s / l.p).powf(g1);
                if s <= head {
                    l
                } else if s > tail {
                    State::new(self.rho_star(true), u_s, p_s)
                } else {
                    let b = 2.0 / (g + 1.0) + (g - 1.0) / ((g + 1.0) * c) * (l.u - s);
                    State::new(
                        l.rho * b.powf(2.0 / (g - 1.0)),
                        2.0 / (g + 1.0) * (c + 0.5 * (g - 1.0) * l.u + s),
                        l.p * b.powf(2.0 * g / (g - 1.0)),
                    )
                }
            }
        } else {
            let (r, c) = (self.right, self.c_right);
            if p_s > r.p {
                // right shock
                if s >= self.wave_speeds().1 {
                    r
                } else {
                    State::new(self.rho_star(false), u_s, p_s)
                }
            } else {
                // right rarefaction
                let head = r.u + c;
                let tail = u_s + c * (p_s / r.p).powf(g1);
                if s >= head {
                    r
                } else if s <= tail {
                    State::new(self.rho_star(false), u_s, p_s)
                } else {
                    let b = 2.0 / (g + 1.0) - (g - 1.0) / ((g + 1.0) * c) * (r.u - s);
                    State::new(
                        r.rho * b.powf(2.0 / (g - 1.0)),
                        2.0 / (g + 1.0) * (-c + 0.5 * (g - 1.0) * r.u + s),
                        r.p * b.powf(2.0 * g / (g - 1.0)),
                    )
                }
            }
        }
    }
}

const GAMMA: f64 = 1.4;
const SOD_LEFT: State = State::new(1.0, 0.0, 1.0);
const SOD_RIGHT: State = State::new(0.125, 0.0, 0.1);

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs()
}

/// Sod's problem (Toro's test 1), and the wave speeds that follow from it.
#[test]
fn exact_solver_sod_values() {
    let r = Riemann::solve(GAMMA, SOD_LEFT, SOD_RIGHT);
    assert!(close(r.p_star, 0.30313, 2e-5), "p* = {}", r.p_star);
    assert!(close(r.u_star, 0.92745, 2e-5), "u* = {}", r.u_star);
    assert!(
        close(r.rho_star(true), 0.42632, 2e-5),
        "{}",
        r.rho_star(true)
    );
    assert!(
        close(r.rho_star(false), 0.26557, 2e-5),
        "{}",
        r.rho_star(false)
    );
    let (s_l, s_r) = r.wave_speeds();
    assert!(close(s_l, -GAMMA.sqrt(), 1e-12), "rarefaction head {s_l}");
    assert!(close(s_r, 1.75216, 2e-5), "shock speed {s_r}");
    // sampled states on either side of every wave
    let at = |s: f64| r.sample(s);
    assert_eq!(at(-1.2), SOD_LEFT);
    assert_eq!(at(1.76), SOD_RIGHT);
    assert!(close(at(1.74).rho, 0.26557, 2e-5));
    assert!(close(at(0.93).p, 0.30313, 2e-5));
    assert!(close(at(0.92).rho, 0.42632, 2e-5));
    // the fan joins the outer states continuously: just inside the head and the tail
    let tail = r.u_star - r.c_left * (r.p_star / SOD_LEFT.p).powf((GAMMA - 1.0) / (2.0 * GAMMA));
    let near_head = at(-GAMMA.sqrt() + 1e-9);
    assert!(close(near_head.rho, 1.0, 1e-8) && near_head.u.abs() < 1e-8);
    let near_tail = at(tail - 1e-9);
    assert!(close(near_tail.rho, 0.42632, 2e-5) && close(near_tail.u, 0.92745, 2e-5));
    // inside the fan the flow is isentropic and u - 2c/(gamma-1) (the left Riemann
    // invariant) is constant, and u = c + S on the C- characteristics
    let mid = at(0.5 * (-GAMMA.sqrt() + tail));
    let c_mid = mid.sound_speed(GAMMA);
    assert!(close(mid.p / mid.rho.powf(GAMMA), 1.0, 1e-12));
    assert!(
        (mid.u + 2.0 * c_mid / (GAMMA - 1.0) - 2.0 * GAMMA.sqrt() / (GAMMA - 1.0)).abs() < 1e-12
    );
    assert!((mid.u - c_mid - 0.5 * (-GAMMA.sqrt() + tail)).abs() < 1e-12);
}

/// Toro's tests 2-5 (p*, u*, rho*_L, rho*_R to his 5-6 digits):
/// two rarefactions (near vacuum), strong shocks to either side, colliding shocks.
#[test]
fn exact_solver_toro_tests_2_to_5() {
    #[allow(clippy::type_complexity)]
    let cases: [(State, State, f64, f64, f64, f64); 4] = [
        (
            State::new(1.0, -2.0, 0.4),
            State::new(1.0, 2.0, 0.4),
            0.00189,
            0.0,
            0.02185,
            0.02185,
        ),
        (
            State::new(1.0, 0.0, 1000.0),
            State::new(1.0, 0.0, 0.01),
            460.894,
            19.5975,
            0.57506,
            5.99924,
        ),
        (
            State::new(1.0, 0.0, 0.01),
            State::new(1.0, 0.0, 100.0),
            46.0950,
            -6.19633,
            5.99242,
            0.57511,
        ),
        (
            State::new(5.99924, 19.5975, 460.894),
            State::new(5.99242, -6.19633, 46.0950),
            1691.64,
            8.68975,
            14.2823,
            31.0426,
        ),
    ];
    for (k, (l, r, p, u, rho_l, rho_r)) in cases.into_iter().enumerate() {
        let s = Riemann::solve(GAMMA, l, r);
        let test = k + 2;
        // test 2's values have 3 significant digits; u* = 0 exactly by symmetry
        let rel = if test == 2 { 3e-3 } else { 3e-5 };
        assert!(close(s.p_star, p, rel), "test {test}: p* = {}", s.p_star);
        if u == 0.0 {
            assert!(s.u_star.abs() < 1e-12, "test {test}: u* = {}", s.u_star);
        } else {
            assert!(close(s.u_star, u, rel), "test {test}: u* = {}", s.u_star);
        }
        assert!(
            close(s.rho_star(true), rho_l, rel),
            "test {test}: {}",
            s.rho_star(true)
        );
        assert!(
            close(s.rho_star(false), rho_r, rel),
            "test {test}: {}",
            s.rho_star(false)
        );
    }
}

/// The sampled solution conserves mass, momentum and energy: over [-a, a] at time t
/// (waves inside), the integrals change by t times the difference of the end fluxes.
#[test]
fn exact_solution_is_conservative() {
    let cases = [
        (SOD_LEFT, SOD_RIGHT),
        (State::new(1.0, -2.0, 0.4), State::new(1.0, 2.0, 0.4)),
        (State::new(1.0, 0.0, 1000.0), State::new(1.0, 0.0, 0.01)),
        (State::new(1.0, 0.0, 0.01), State::new(1.0, 0.0, 100.0)),
        (
            State::new(5.99924, 19.5975, 460.894),
            State::new(5.99242, -6.19633, 46.0950),
        ),
        (State::new(1.0, 0.75, 1.0), State::new(0.125, 0.0, 0.1)),
    ];
    for (l, r) in cases {
        let sol = Riemann::solve(GAMMA, l, r);
        let energy = |w: &State| w.p / (GAMMA - 1.0) + 0.5 * w.rho * w.u * w.u;
        let cons = |w: &State| [w.rho, w.rho * w.u, energy(w)];
        let flux = |w: &State| {
            [
                w.rho * w.u,
                w.rho * w.u * w.u + w.p,
                w.u * (energy(w) + w.p),
            ]
        };
        let (s_l, s_r) = sol.wave_speeds();
        let t = 1.0;
        let a = 1.5 * s_l.abs().max(s_r.abs()).max(sol.u_star.abs()) * t;
        let n = 400_000;
        let dx = 2.0 * a / n as f64;
        let mut integral = [0.0; 3];
        for i in 0..n {
            let x = -a + (i as f64 + 0.5) * dx;
            let q = cons(&sol.sample(x / t));
            for c in 0..3 {
                integral[c] += q[c] * dx;
            }
        }
        let (ql, qr, fl, fr) = (cons(&l), cons(&r), flux(&l), flux(&r));
        for c in 0..3 {
            let expected = a * (ql[c] + qr[c]) + t * (fl[c] - fr[c]);
            let scale = a * (ql[c].abs() + qr[c].abs()) + t * (fl[c].abs() + fr[c].abs());
            assert!(
                (integral[c] - expected).abs() < 1e-4 * scale,
                "{l:?} | {r:?}: component {c}: {} vs {expected}",
                integral[c]
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// The SPH shock tube
// ---------------------------------------------------------------------------------------

const T_END: f64 = 0.2;
/// The main discontinuity (the mirror one is at x = 0 = 2).
const X0: f64 = 1.0;
/// Where errors are measured: clear of the mirror problem's waves (its rarefaction reaches
/// x = 0.24 and its shock x = 1.65 by t = 0.2).
const WINDOW: (f64, f64) = (0.6, 1.4);
/// Inner parts of the two star regions at t = 0.2: the exact rarefaction tail is at
/// x = 0.994, the contact at 1.185 and the shock at 1.350.
const STAR_LEFT: (f64, f64) = (1.02, 1.14);
const STAR_RIGHT: (f64, f64) = (1.23, 1.31);

struct Outcome {
    n: u32,
    particles: usize,
    steps: u64,
    seconds: f64,
    l1_rho: f64,
    l1_u: f64,
    l1_p: f64,
    shock_x: f64,
    /// Median h of the post-shock gas (between contact and shock).
    h_post_shock: f64,
    /// Mean pressure of the star region left of the contact, and pressure and density
    /// right of it (behind the shock), away from the waves' smoothed edges.
    p_star_left: f64,
    p_star_right: f64,
    rho_post_shock: f64,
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
    let t = sim.time;
    let exact = Riemann::solve(GAMMA, SOD_LEFT, SOD_RIGHT);

    let p = &sim.particles;
    let (mut e_rho, mut e_u, mut e_p, mut count) = (0.0, 0.0, 0.0, 0usize);
    for i in 0..p.len() {
        let x = p.pos[i].x;
        if p.kind[i] != Kind::Gas || x <= WINDOW.0 || x >= WINDOW.1 {
            continue;
        }
        let w = exact.sample((x - X0) / t);
        e_rho += (p.density[i] - w.rho).abs();
        e_u += (p.vel[i].x - w.u).abs();
        e_p += (p.pressure[i] - w.p).abs();
        count += 1;
    }
    assert!(count > 0);
    let count_f = count as f64;

    // Shock position: slab-averaged density in bins of one right-state lattice spacing,
    // scanned from the undisturbed gas at x = 1.5 (between the main shock and the mirror
    // one at 1.65) back towards the contact; the shock is where it first rises through
    // halfway between the right state and the post-shock density.
    let rho_post = exact.rho_star(false);
    let threshold = 0.5 * (SOD_RIGHT.rho + rho_post);
    let bin = 2.0 / n as f64;
    let (lo, hi) = (X0 + exact.u_star * t, 1.5);
    let nbins = ((hi - lo) / bin).ceil() as usize;
    let mut sums = vec![(0.0, 0.0, 0usize); nbins]; // (sum x, sum rho, count)
    for i in 0..p.len() {
        let x = p.pos[i].x;
        if x >= lo && x < hi {
            let b = (((x - lo) / bin) as usize).min(nbins - 1);
            sums[b].0 += x;
            sums[b].1 += p.density[i];
            sums[b].2 += 1;
        }
    }
    let profile: Vec<(f64, f64)> = sums
        .iter()
        .filter(|s| s.2 > 0)
        .map(|s| (s.0 / s.2 as f64, s.1 / s.2 as f64))
        .collect();
    let mut shock_x = f64::NAN;
    for k in (1..profile.len()).rev() {
        let (x1, r1) = profile[k];
        let (x0, r0) = profile[k - 1];
        if r1 < threshold && r0 >= threshold {
            shock_x = x0 + (threshold - r0) / (r1 - r0) * (x1 - x0);
            break;
        }
    }
    let (x_contact, x_shock) = (X0 + exact.u_star * t, X0 + exact.wave_speeds().1 * t);
    let mut h_post: Vec<f64> = (0..p.len())
        .filter(|&i| p.pos[i].x > x_contact && p.pos[i].x < x_shock)
        .map(|i| p.h[i])
        .collect();
    h_post.sort_by(f64::total_cmp);
    let h_post_shock = h_post.get(h_post.len() / 2).copied().unwrap_or(f64::NAN);

    let mean_over = |lo: f64, hi: f64, field: &[f64]| {
        let v: Vec<f64> = (0..p.len())
            .filter(|&i| p.pos[i].x > lo && p.pos[i].x < hi)
            .map(|i| field[i])
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    Outcome {
        n,
        particles: p.len(),
        steps: sim.step,
        seconds: start.elapsed().as_secs_f64(),
        l1_rho: e_rho / count_f,
        l1_u: e_u / count_f,
        l1_p: e_p / count_f,
        shock_x,
        h_post_shock,
        p_star_left: mean_over(STAR_LEFT.0, STAR_LEFT.1, &p.pressure),
        p_star_right: mean_over(STAR_RIGHT.0, STAR_RIGHT.1, &p.pressure),
        rho_post_shock: mean_over(STAR_RIGHT.0, STAR_RIGHT.1, &p.density),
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

/// Upper bounds on the n = 64 L1 errors in 0.6 < x < 1.4: the measured 1.65e-2, 2.97e-2
/// and 1.87e-2 plus ~30%. Without artificial viscosity (alpha = beta = 0) the velocity
/// error is 6.1e-2 (post-shock ringing), with alpha = 0.1, beta = 0.2 it is 5.0e-2; an
/// unstaggered cubic lattice (src/ic/sod.rs) gives 4.1e-2, 7.3e-2 and 4.6e-2.
const L1_BOUND_RHO: f64 = 0.021;
const L1_BOUND_U: f64 = 0.039;
const L1_BOUND_P: f64 = 0.024;
/// Relative tolerance on the star pressures and the post-shock density at n = 64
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
    let exact = Riemann::solve(GAMMA, SOD_LEFT, SOD_RIGHT);
    let x_shock = X0 + exact.wave_speeds().1 * T_END;
    let runs: Vec<Outcome> = [32, 64].into_iter().map(run_tube).collect();

    let mut table = String::new();
    table.push_str(&format!(
        "Sod shock tube at t = {T_END}, L1 errors over {} < x < {} (exact shock at x = {x_shock:.4})\n",
        WINDOW.0, WINDOW.1
    ));
    table.push_str(
        "  n/length  particles  steps   time[s]   L1(rho)    L1(v_x)    L1(P)      shock x   |dx|/h   P*(left)  P*(right)  rho(post)\n",
    );
    for r in &runs {
        table.push_str(&format!(
            "  {:8}  {:9}  {:5}  {:8.1}   {:.3e}  {:.3e}  {:.3e}  {:.4}    {:.2}     {:.4}    {:.4}     {:.4}\n",
            r.n,
            r.particles,
            r.steps,
            r.seconds,
            r.l1_rho,
            r.l1_u,
            r.l1_p,
            r.shock_x,
            (r.shock_x - x_shock).abs() / r.h_post_shock,
            r.p_star_left,
            r.p_star_right,
            r.rho_post_shock
        ));
    }
    table.push_str(&format!(
        "  exact                                                                   {x_shock:.4}    0.00     {:.4}    {:.4}     {:.4}\n",
        exact.p_star,
        exact.p_star,
        exact.rho_star(false)
    ));
    println!("{table}");
    eprintln!("{table}");

    let (coarse, fine) = (&runs[0], &runs[1]);
    for (what, c, f, bound) in [
        ("density", coarse.l1_rho, fine.l1_rho, L1_BOUND_RHO),
        ("velocity", coarse.l1_u, fine.l1_u, L1_BOUND_U),
        ("pressure", coarse.l1_p, fine.l1_p, L1_BOUND_P),
    ] {
        assert!(
            f < c,
            "L1 {what} error does not fall with resolution: {c} -> {f}"
        );
        assert!(
            f < bound,
            "L1 {what} error at n = {} is {f}, above {bound}",
            fine.n
        );
    }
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
            exact.rho_star(false),
            POST_SHOCK_RHO_TOL,
        ),
    ] {
        assert!(
            rel(value, exact_value) < tol,
            "n = {}: {what} is {value}, exact {exact_value}",
            fine.n
        );
    }
    for r in &runs {
        assert!(
            (r.shock_x - x_shock).abs() < SHOCK_TOL_H * r.h_post_shock,
            "n = {}: shock at x = {}, exact {x_shock}, h = {}",
            r.n,
            r.shock_x,
            r.h_post_shock
        );
    }
}
