//! The exact solution of the Riemann problem for the 1D Euler equations with a gamma-law
//! gas, after Toro, "Riemann Solvers and Numerical Methods for Fluid Dynamics" (3rd ed.,
//! 2009), ch. 4: Newton iteration on the pressure function
//! f(p) = f_L(p) + f_R(p) + u_R - u_L for p*, u* = (u_L + u_R)/2 + (f_R(p*) - f_L(p*))/2,
//! and sampling of the wave pattern (shock or rarefaction either side of the contact) at
//! S = x/t. The oracle of the Sod shock tube (src/analysis/sod.rs). Checked against the
//! star-region values Toro tabulates for his five test problems (test 1 is Sod's) and
//! against the conservation laws.

use crate::{Error, Result};

/// Primitive state: density, velocity, pressure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    pub rho: f64,
    pub u: f64,
    pub p: f64,
}

impl State {
    pub const fn new(rho: f64, u: f64, p: f64) -> State {
        State { rho, u, p }
    }
    pub fn sound_speed(&self, gamma: f64) -> f64 {
        (gamma * self.p / self.rho).sqrt()
    }
}

/// The solved star region of a Riemann problem.
#[derive(Clone, Copy, Debug)]
pub struct Riemann {
    pub gamma: f64,
    pub left: State,
    pub right: State,
    /// Sound speeds of the two initial states.
    pub c_left: f64,
    pub c_right: f64,
    /// Pressure and velocity between the two non-linear waves.
    pub p_star: f64,
    pub u_star: f64,
}

/// The side of the contact discontinuity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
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
    /// The star region of the Riemann problem with `left` and `right` states: p* by Newton
    /// iteration on f(p) = f_L(p) + f_R(p) + u_R - u_L from Toro's adaptive guess, to a
    /// relative change below 1e-12, then u* (Toro eq. 4.9). An error where the states
    /// generate a vacuum or the iteration does not converge.
    pub fn solve(gamma: f64, left: State, right: State) -> Result<Riemann> {
        let c_l = left.sound_speed(gamma);
        let c_r = right.sound_speed(gamma);
        let du = right.u - left.u;
        // pressure positivity condition (Toro §4.3): otherwise a vacuum forms
        let no_vacuum = 2.0 * (c_l + c_r) / (gamma - 1.0) > du;
        if !no_vacuum {
            return Err(Error::Invalid(format!(
                "Riemann problem {left:?} | {right:?}: the initial states generate a vacuum"
            )));
        }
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
        if !converged {
            return Err(Error::Invalid(format!(
                "Riemann problem {left:?} | {right:?}: Newton iteration for p* did not converge"
            )));
        }
        let (f_l, _) = pressure_function(p, &left, c_l, gamma);
        let (f_r, _) = pressure_function(p, &right, c_r, gamma);
        Ok(Riemann {
            gamma,
            left,
            right,
            c_left: c_l,
            c_right: c_r,
            p_star: p,
            u_star: 0.5 * (left.u + right.u) + 0.5 * (f_r - f_l),
        })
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

    /// Density of the star region on one side of the contact, behind that side's wave,
    /// from the shock (Rankine-Hugoniot, Toro eq. 4.50) or isentropic (eq. 4.56) relation.
    pub fn rho_star(&self, side: Side) -> f64 {
        let g = self.gamma;
        let k = match side {
            Side::Left => self.left,
            Side::Right => self.right,
        };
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
    pub fn wave_speeds(&self) -> (f64, f64) {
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
    pub fn sample(&self, s: f64) -> State {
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
                    State::new(self.rho_star(Side::Left), u_s, p_s)
                }
            } else {
                // left rarefaction: head, tail, self-similar fan
                let head = l.u - c;
                let tail = u_s - c * (p_s / l.p).powf(g1);
                if s <= head {
                    l
                } else if s > tail {
                    State::new(self.rho_star(Side::Left), u_s, p_s)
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
                    State::new(self.rho_star(Side::Right), u_s, p_s)
                }
            } else {
                // right rarefaction
                let head = r.u + c;
                let tail = u_s + c * (p_s / r.p).powf(g1);
                if s >= head {
                    r
                } else if s <= tail {
                    State::new(self.rho_star(Side::Right), u_s, p_s)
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

#[cfg(test)]
mod tests {
    use super::*;

    const GAMMA: f64 = 1.4;
    const SOD_LEFT: State = State::new(1.0, 0.0, 1.0);
    const SOD_RIGHT: State = State::new(0.125, 0.0, 0.1);

    #[test]
    fn vacuum_is_an_error() {
        let e = Riemann::solve(
            GAMMA,
            State::new(1.0, -10.0, 0.4),
            State::new(1.0, 10.0, 0.4),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("vacuum"), "{e}");
    }

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs()
    }

    /// Sod's problem (Toro's test 1), and the wave speeds that follow from it.
    #[test]
    fn exact_solver_sod_values() {
        let r = Riemann::solve(GAMMA, SOD_LEFT, SOD_RIGHT).unwrap();
        assert!(close(r.p_star, 0.30313, 2e-5), "p* = {}", r.p_star);
        assert!(close(r.u_star, 0.92745, 2e-5), "u* = {}", r.u_star);
        assert!(
            close(r.rho_star(Side::Left), 0.42632, 2e-5),
            "{}",
            r.rho_star(Side::Left)
        );
        assert!(
            close(r.rho_star(Side::Right), 0.26557, 2e-5),
            "{}",
            r.rho_star(Side::Right)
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
        let tail =
            r.u_star - r.c_left * (r.p_star / SOD_LEFT.p).powf((GAMMA - 1.0) / (2.0 * GAMMA));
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
            (mid.u + 2.0 * c_mid / (GAMMA - 1.0) - 2.0 * GAMMA.sqrt() / (GAMMA - 1.0)).abs()
                < 1e-12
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
            let s = Riemann::solve(GAMMA, l, r).unwrap();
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
                close(s.rho_star(Side::Left), rho_l, rel),
                "test {test}: {}",
                s.rho_star(Side::Left)
            );
            assert!(
                close(s.rho_star(Side::Right), rho_r, rel),
                "test {test}: {}",
                s.rho_star(Side::Right)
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
            let sol = Riemann::solve(GAMMA, l, r).unwrap();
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
}
