//! The Sod shock tube (params/sod.toml, src/ic/sod.rs) against the exact Riemann solution
//! (src/analysis/riemann.rs): the L1 errors of density, velocity and pressure in a window
//! clear of the periodic mirror problem, the shock position against the exact one in
//! post-shock smoothing lengths, and the star pressures either side of the contact and the
//! post-shock density. `galmix compare sod` prints them for a snapshot; tests/sod.rs
//! bounds them for runs at two resolutions.

use super::riemann::{Riemann, Side, State};
use crate::particles::{Kind, Particles};
use crate::{Error, Result};
use std::fmt;

/// Where a tube is measured. The defaults are those of params/sod.toml's tube (box length
/// 2, interface at x = 1) at t = 0.2, when the exact waves sit at x = 0.763 (rarefaction
/// head), 0.994 (tail), 1.185 (contact) and 1.350 (shock).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Regions {
    /// The main discontinuity (the mirror one is at x = 0 = 2).
    pub interface: f64,
    /// Where the L1 errors are measured: clear of the mirror problem's waves (its
    /// rarefaction reaches x = 0.24 and its shock x = 1.65 by t = 0.2).
    pub window: (f64, f64),
    /// Inner parts of the two star regions, away from the waves' smoothed edges.
    pub star_left: (f64, f64),
    pub star_right: (f64, f64),
    /// Undisturbed gas right of the shock, where its search starts (between the main shock
    /// and the mirror one).
    pub ahead_of_shock: f64,
}

impl Default for Regions {
    fn default() -> Self {
        Regions {
            interface: 1.0,
            window: (0.6, 1.4),
            star_left: (1.02, 1.14),
            star_right: (1.23, 1.31),
            ahead_of_shock: 1.5,
        }
    }
}

/// A tube's errors against the exact solution at its time.
#[derive(Clone, Debug)]
pub struct SodErrors {
    pub time: f64,
    pub regions: Regions,
    pub exact: Riemann,
    pub particles: usize,
    /// Mean |rho - rho_exact|, |v_x - u_exact|, |P - P_exact| of the gas in the window.
    pub l1_density: f64,
    pub l1_velocity: f64,
    pub l1_pressure: f64,
    /// Where the slab-averaged density first rises through halfway between the right state
    /// and the post-shock density, scanning from the undisturbed gas; NaN if it does not.
    pub shock_x: f64,
    pub exact_shock_x: f64,
    /// Median h of the gas between the exact contact and the exact shock.
    pub h_post_shock: f64,
    /// Mean pressure of the star region left of the contact, and pressure and density
    /// right of it (behind the shock).
    pub p_star_left: f64,
    pub p_star_right: f64,
    pub rho_post_shock: f64,
}

impl SodErrors {
    /// |shock_x - exact_shock_x| in post-shock smoothing lengths.
    pub fn shock_offset_h(&self) -> f64 {
        (self.shock_x - self.exact_shock_x).abs() / self.h_post_shock
    }
}

/// The errors of tube particles `p` at time `t` (> 0) against the exact solution of the
/// `left` | `right` Riemann problem; `bin` is the width of the slabs the shock is found
/// in (one right-state lattice spacing).
pub fn measure(
    p: &Particles,
    t: f64,
    gamma: f64,
    (left, right): (State, State),
    regions: &Regions,
    bin: f64,
) -> Result<SodErrors> {
    let started = t > 0.0;
    if !started {
        return Err(Error::Invalid(format!(
            "sod: the tube is at t = {t}; its errors are measured once it has started (t > 0)"
        )));
    }
    let sized = bin > 0.0;
    if !sized {
        return Err(Error::Invalid(format!(
            "sod: slabs of {bin} for the shock search; give a width > 0"
        )));
    }
    let exact = Riemann::solve(gamma, left, right)?;
    let (l1_density, l1_velocity, l1_pressure) = l1_errors(p, t, &exact, regions)?;
    let x0 = regions.interface;
    let (x_contact, x_shock) = (x0 + exact.u_star * t, x0 + exact.wave_speeds().1 * t);
    let mut h_post: Vec<f64> = (0..p.len())
        .filter(|&i| p.pos[i].x > x_contact && p.pos[i].x < x_shock)
        .map(|i| p.h[i])
        .collect();
    h_post.sort_by(f64::total_cmp);
    let h_post_shock = h_post.get(h_post.len() / 2).copied().unwrap_or(f64::NAN);
    let mean_over = |(lo, hi): (f64, f64), field: &[f64]| {
        let v: Vec<f64> = (0..p.len())
            .filter(|&i| p.pos[i].x > lo && p.pos[i].x < hi)
            .map(|i| field[i])
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    Ok(SodErrors {
        time: t,
        regions: *regions,
        exact,
        particles: p.len(),
        l1_density,
        l1_velocity,
        l1_pressure,
        shock_x: shock_position(p, t, &exact, regions, bin),
        exact_shock_x: x_shock,
        h_post_shock,
        p_star_left: mean_over(regions.star_left, &p.pressure),
        p_star_right: mean_over(regions.star_right, &p.pressure),
        rho_post_shock: mean_over(regions.star_right, &p.density),
    })
}

/// Mean |error| of density, x velocity and pressure of the gas inside the window.
fn l1_errors(p: &Particles, t: f64, exact: &Riemann, r: &Regions) -> Result<(f64, f64, f64)> {
    let (mut e_rho, mut e_u, mut e_p, mut count) = (0.0, 0.0, 0.0, 0usize);
    for i in 0..p.len() {
        let x = p.pos[i].x;
        if p.kind[i] != Kind::Gas || x <= r.window.0 || x >= r.window.1 {
            continue;
        }
        let w = exact.sample((x - r.interface) / t);
        e_rho += (p.density[i] - w.rho).abs();
        e_u += (p.vel[i].x - w.u).abs();
        e_p += (p.pressure[i] - w.p).abs();
        count += 1;
    }
    if count == 0 {
        return Err(Error::Invalid(format!(
            "sod: no gas in the window {} < x < {}",
            r.window.0, r.window.1
        )));
    }
    let count_f = count as f64;
    Ok((e_rho / count_f, e_u / count_f, e_p / count_f))
}

/// The shock position: slab-averaged density in slabs of `bin`, scanned from the
/// undisturbed gas back towards the contact; the shock is where the density first rises
/// through halfway between the right state and the post-shock density (interpolated
/// linearly between slab centres of mass). NaN where it does not.
fn shock_position(p: &Particles, t: f64, exact: &Riemann, r: &Regions, bin: f64) -> f64 {
    let rho_post = exact.rho_star(Side::Right);
    let threshold = 0.5 * (exact.right.rho + rho_post);
    let (lo, hi) = (r.interface + exact.u_star * t, r.ahead_of_shock);
    if hi <= lo {
        return f64::NAN;
    }
    let nbins = ((hi - lo) / bin).ceil() as usize;
    let samples = (0..p.len())
        .filter(|&i| p.pos[i].x >= lo && p.pos[i].x < hi)
        .map(|i| (p.pos[i].x, p.density[i]));
    rises_through(&binned_means(samples, (lo, bin), nbins), threshold)
}

/// (mean coordinate, mean density) of the `(coordinate, density)` samples (coordinates
/// from `lo` up) in each non-empty bin of width `bin` from `lo` (the last of `nbins`
/// takes any beyond).
pub(crate) fn binned_means(
    samples: impl Iterator<Item = (f64, f64)>,
    (lo, bin): (f64, f64),
    nbins: usize,
) -> Vec<(f64, f64)> {
    let mut sums = vec![(0.0, 0.0, 0usize); nbins]; // (sum x, sum rho, count)
    for (x, rho) in samples {
        let b = (((x - lo) / bin) as usize).min(nbins - 1);
        sums[b].0 += x;
        sums[b].1 += rho;
        sums[b].2 += 1;
    }
    sums.iter()
        .filter(|s| s.2 > 0)
        .map(|s| (s.0 / s.2 as f64, s.1 / s.2 as f64))
        .collect()
}

/// The outermost coordinate where `profile` (ascending coordinates) rises through
/// `threshold` going back from its end, interpolated linearly between points; NaN where
/// it does not.
pub(crate) fn rises_through(profile: &[(f64, f64)], threshold: f64) -> f64 {
    for k in (1..profile.len()).rev() {
        let (x1, r1) = profile[k];
        let (x0, r0) = profile[k - 1];
        if r1 < threshold && r0 >= threshold {
            return x0 + (threshold - r0) / (r1 - r0) * (x1 - x0);
        }
    }
    f64::NAN
}

impl fmt::Display for SodErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = &self.regions;
        writeln!(
            f,
            "Sod shock tube at t = {:.6}, {} particles, against the exact Riemann solution",
            self.time, self.particles
        )?;
        writeln!(
            f,
            "L1 errors over {} < x < {}: density {:.3e}, velocity {:.3e}, pressure {:.3e}",
            r.window.0, r.window.1, self.l1_density, self.l1_velocity, self.l1_pressure
        )?;
        writeln!(
            f,
            "shock at x = {:.4}, exact {:.4}: {:.2} post-shock smoothing lengths (h = {:.4})",
            self.shock_x,
            self.exact_shock_x,
            self.shock_offset_h(),
            self.h_post_shock
        )?;
        let rel = |v: f64, exact: f64| 100.0 * (v / exact - 1.0);
        let (p_star, rho_post) = (self.exact.p_star, self.exact.rho_star(Side::Right));
        writeln!(
            f,
            "star pressure in {} < x < {}: {:.4} ({:+.1}%), in {} < x < {}: {:.4} ({:+.1}%), exact {:.4}",
            r.star_left.0,
            r.star_left.1,
            self.p_star_left,
            rel(self.p_star_left, p_star),
            r.star_right.0,
            r.star_right.1,
            self.p_star_right,
            rel(self.p_star_right, p_star),
            p_star
        )?;
        writeln!(
            f,
            "post-shock density in {} < x < {}: {:.4} ({:+.1}%), exact {:.4}",
            r.star_right.0,
            r.star_right.1,
            self.rho_post_shock,
            rel(self.rho_post_shock, rho_post),
            rho_post
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    /// Gas that samples the exact solution itself has no L1 error and its shock where the
    /// exact one is, to the slab width.
    #[test]
    fn the_exact_solution_measures_exact() {
        let states = (State::new(1.0, 0.0, 1.0), State::new(0.125, 0.0, 0.1));
        let exact = Riemann::solve(1.4, states.0, states.1).unwrap();
        let (t, n) = (0.2, 20_000);
        let mut p = Particles::default();
        for k in 0..n {
            let x = 0.55 + 0.95 * (k as f64 + 0.5) / n as f64;
            let w = exact.sample((x - 1.0) / t);
            let u = w.p / (0.4 * w.rho);
            p.push(
                k as u64,
                Kind::Gas,
                1.0,
                DVec3::new(x, 0.0, 0.0),
                DVec3::X * w.u,
                u,
            );
            p.density[k] = w.rho;
            p.pressure[k] = w.p;
            p.h[k] = 0.01;
        }
        let e = measure(&p, t, 1.4, states, &Regions::default(), 1e-3).unwrap();
        assert!(e.l1_density < 1e-12 && e.l1_velocity < 1e-12 && e.l1_pressure < 1e-12);
        assert!((e.shock_x - e.exact_shock_x).abs() < 2e-3, "{e}");
        assert!((e.p_star_left / exact.p_star - 1.0).abs() < 1e-9, "{e}");
        assert!((e.rho_post_shock / exact.rho_star(Side::Right) - 1.0).abs() < 1e-9);
        assert!(measure(&p, 0.0, 1.4, states, &Regions::default(), 1e-3).is_err());
    }
}
