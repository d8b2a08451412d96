//! The Sedov-Taylor blast (params/sedov.toml, src/ic/sedov.rs) against its self-similar
//! solution: the shock radius of a snapshot against R(t) = xi0 (E t^2 / rho0)^(1/5), with
//! xi0 = 1.15167 for gamma = 5/3 (Sedov 1959; Kamm & Timmes 2007, table 1).
//!
//! The shock is found in the spherically averaged density (shells about the blast's
//! centre): scanning inward from the undisturbed gas, where the density first rises
//! through halfway between rho0 and the profile's peak, as for Sod's shock
//! (src/analysis/sod.rs). The exact post-shock density is a spike, 4 rho0 at R falling to
//! half that within about 0.1 R inward; SPH's kernel (2h = 0.34 R at 20^3) turns it into
//! a bump whose outer flank leads R by a fraction of h and whose top (found by a parabola
//! through the highest shell and its neighbours) lags it. The halfway point converges on
//! R steadily as h falls (ratio 1.109, 1.075, 1.045 at 20^3, 24^3, 32^3), the top only
//! irregularly (0.956, 0.930, 0.950: the lattice's shells alias with the bins), so the
//! halfway point is the shock radius and the top is reported as a lower bracket. A fixed
//! threshold, 2 rho0 halfway up the exact jump, is never crossed while the bump is lower
//! (1.5 rho0 at 20^3, 1.9 at 32^3). `galmix compare sedov` prints the report for a
//! snapshot; tests/sedov.rs bounds it.

use super::sod::{binned_means, rises_through};
use crate::config::Params;
use crate::particles::{Kind, Particles};
use crate::{Error, Result};
use glam::DVec3;
use std::fmt;

/// xi0 of R = xi0 (E t^2 / rho0)^(1/5) for gamma = 5/3.
pub const XI0_GAMMA_5_3: f64 = 1.15167;

/// The self-similar shock radius at time t of a blast of energy E in gas of density rho0
/// (gamma = 5/3).
pub fn self_similar_radius(energy: f64, density: f64, t: f64) -> f64 {
    XI0_GAMMA_5_3 * (energy * t * t / density).powf(0.2)
}

/// What the blast is measured against: its energy, the ambient density and the centre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Blast {
    pub energy: f64,
    pub density: f64,
    pub centre: DVec3,
    pub gamma: f64,
}

/// A snapshot's blast against the self-similar solution.
#[derive(Clone, Debug)]
pub struct SedovReport {
    pub time: f64,
    pub particles: usize,
    pub blast: Blast,
    /// (mean radius, mean density) of the gas in each non-empty shell, inside out.
    pub profile: Vec<(f64, f64)>,
    /// The profile's highest shell's density, and the radius of the top of the bump
    /// (module doc).
    pub peak_density: f64,
    pub peak_radius: f64,
    /// Where the density rises through halfway between rho0 and the peak, scanning inward
    /// (interpolated between shells); NaN where it does not. The shock radius.
    pub shock_radius: f64,
    pub self_similar_radius: f64,
    /// Median h of the gas in the shells within 10% of the self-similar radius.
    pub h_at_shock: f64,
}

impl SedovReport {
    /// shock_radius / self_similar_radius.
    pub fn ratio(&self) -> f64 {
        self.shock_radius / self.self_similar_radius
    }
}

/// The blast of gas particles `p` at time `t` (> 0) in shells of width `shell` (about
/// half a lattice spacing) out to `r_max` (no more than half the box).
pub fn measure(
    p: &Particles,
    t: f64,
    blast: &Blast,
    shell: f64,
    r_max: f64,
) -> Result<SedovReport> {
    let gamma_is_5_3 = (blast.gamma - 5.0 / 3.0).abs() < 1e-9;
    if !gamma_is_5_3 {
        return Err(Error::Invalid(format!(
            "sedov: gamma = {}; the self-similar constant {XI0_GAMMA_5_3} is for gamma = 5/3",
            blast.gamma
        )));
    }
    let measurable = t > 0.0 && shell > 0.0 && r_max > shell;
    if !measurable {
        return Err(Error::Invalid(format!(
            "sedov: t = {t}, shells of {shell} out to {r_max}; give t > 0 and 0 < shell < r_max"
        )));
    }
    let radius = |i: usize| (p.pos[i] - blast.centre).length();
    let gas: Vec<usize> = (0..p.len())
        .filter(|&i| p.kind[i] == Kind::Gas && radius(i) < r_max)
        .collect();
    let nshells = (r_max / shell).ceil() as usize;
    let samples = gas.iter().map(|&i| (radius(i), p.density[i]));
    let profile = binned_means(samples, (0.0, shell), nshells);
    let peak = (0..profile.len())
        .max_by(|&a, &b| profile[a].1.total_cmp(&profile[b].1))
        .ok_or_else(|| Error::Invalid("sedov: no gas within r_max of the centre".into()))?;
    let peak_density = profile[peak].1;
    let exact = self_similar_radius(blast.energy, blast.density, t);
    let mut near: Vec<f64> = gas
        .iter()
        .filter(|&&i| (radius(i) / exact - 1.0).abs() < 0.1)
        .map(|&i| p.h[i])
        .collect();
    near.sort_by(f64::total_cmp);
    Ok(SedovReport {
        time: t,
        particles: gas.len(),
        blast: *blast,
        peak_radius: vertex(&profile, peak),
        shock_radius: rises_through(&profile, 0.5 * (blast.density + peak_density)),
        profile,
        peak_density,
        self_similar_radius: exact,
        h_at_shock: near.get(near.len() / 2).copied().unwrap_or(f64::NAN),
    })
}

/// The blast of a run with generator = "sedov" at time t: E and rho0 from its
/// [initial_conditions.sedov], centred in its box, in shells of half a lattice spacing
/// out to half the box's shortest side.
pub fn of_run(params: &Params, p: &Particles, t: f64) -> Result<SedovReport> {
    let ic = &params.initial_conditions.sedov;
    let size = DVec3::from_array(params.domain.box_size);
    let blast = Blast {
        energy: ic.energy,
        density: ic.density,
        centre: 0.5 * size,
        gamma: params.sph.gamma,
    };
    let shell = 0.5 * size.x / ic.n_side as f64;
    measure(p, t, &blast, shell, 0.5 * size.min_element())
}

/// The radius of the top of the parabola through shell `k` of `profile` and its two
/// neighbours; shell k's own radius at either end or where the three do not bend down.
fn vertex(profile: &[(f64, f64)], k: usize) -> f64 {
    if k == 0 || k + 1 >= profile.len() {
        return profile[k].0;
    }
    let [(x0, y0), (x1, y1), (x2, y2)] = [profile[k - 1], profile[k], profile[k + 1]];
    // Lagrange form: y = a x^2 + b x + c through the three points
    let d0 = y0 / ((x0 - x1) * (x0 - x2));
    let d1 = y1 / ((x1 - x0) * (x1 - x2));
    let d2 = y2 / ((x2 - x0) * (x2 - x1));
    let a = d0 + d1 + d2;
    let b = -(d0 * (x1 + x2) + d1 * (x0 + x2) + d2 * (x0 + x1));
    if a < 0.0 {
        (-b / (2.0 * a)).clamp(x0, x2)
    } else {
        x1
    }
}

impl fmt::Display for SedovReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let b = &self.blast;
        writeln!(
            f,
            "Sedov-Taylor blast at t = {:.6}, {} gas particles, E = {}, rho0 = {}, centre {:?}",
            self.time,
            self.particles,
            b.energy,
            b.density,
            b.centre.to_array()
        )?;
        writeln!(
            f,
            "shock radius {:.4} (halfway up to the peak density), self-similar {:.4} = {XI0_GAMMA_5_3} (E t^2/rho0)^(1/5): ratio {:.4} ({:+.2} h, h = {:.4})",
            self.shock_radius,
            self.self_similar_radius,
            self.ratio(),
            (self.shock_radius - self.self_similar_radius) / self.h_at_shock,
            self.h_at_shock
        )?;
        writeln!(
            f,
            "peak density {:.3} rho0 (strong shock: 4) at r = {:.4} (ratio {:.4})",
            self.peak_density / b.density,
            self.peak_radius,
            self.peak_radius / self.self_similar_radius
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gas with a linear ramp up to 4 rho0 at R and rho0 beyond: the halfway point is at
    /// R to the shell width, the peak just inside.
    #[test]
    fn a_density_step_is_found_where_it_is() {
        let blast = Blast {
            energy: 1.0,
            density: 1.0,
            centre: DVec3::splat(0.5),
            gamma: 5.0 / 3.0,
        };
        let t = 0.04;
        let r_shock = self_similar_radius(1.0, 1.0, t);
        assert!((r_shock - 0.3177).abs() < 1e-3, "{r_shock}");
        let mut p = Particles::default();
        let n = 40;
        for (id, k) in (0..n * n * n).enumerate() {
            let ijk = DVec3::new((k / (n * n)) as f64, ((k / n) % n) as f64, (k % n) as f64);
            let x = (ijk + 0.5) / n as f64;
            p.push(id as u64, Kind::Gas, 1.0, x, DVec3::ZERO, 0.0);
            let r = (x - blast.centre).length();
            p.density[id] = if r < r_shock { 4.0 * r / r_shock } else { 1.0 };
            p.h[id] = 0.03;
        }
        let report = measure(&p, t, &blast, 0.01, 0.5).unwrap();
        assert!((report.ratio() - 1.0).abs() < 0.03, "{report}");
        // the parabola through the top shell and the step beyond it: within two shells
        let lag = r_shock - report.peak_radius;
        assert!(lag > 0.0 && lag < 0.02, "{report}");
        assert!(report.peak_density > 3.5, "{report}");
        let wrong_gamma = Blast {
            gamma: 1.4,
            ..blast
        };
        assert!(measure(&p, t, &wrong_gamma, 0.01, 0.5).is_err());
        assert!(measure(&p, 0.0, &blast, 0.01, 0.5).is_err());
    }
}
