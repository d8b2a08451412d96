//! Radial profiles of a disk galaxy in annuli of cylindrical radius about the disk's centre
//! of mass (stars and gas), in astro units: per annulus and per kind, the surface density,
//! the radial, azimuthal and vertical velocity dispersions, the mean rotation and the
//! vertical extent (median |z - z_cm|; for a sech²(z/z0) sheet it is z0 artanh ½ =
//! 0.549 z0), and the gas's mass-weighted sound speed. The Toomre analysis and the
//! equilibrium checks are made from these.

use crate::particles::{Kind, Particles};
use crate::units::Units;
use crate::{Error, Result};
use glam::DVec3;

/// One kind's numbers in one annulus.
#[derive(Clone, Copy, Debug, Default)]
pub struct KindRing {
    pub count: usize,
    /// [M_sun/kpc²]
    pub surface_density: f64,
    /// [km/s]
    pub sigma_r: f64,
    pub sigma_phi: f64,
    pub sigma_z: f64,
    pub mean_v_phi: f64,
    /// Median |z| [kpc].
    pub median_abs_z: f64,
    /// Mass-weighted adiabatic sound speed sqrt(γ (γ-1) u) [km/s] (gas only).
    pub sound_speed: f64,
}

/// An annulus [r_lo, r_hi) [kpc] with its stars and gas.
#[derive(Clone, Copy, Debug)]
pub struct Ring {
    pub r_lo: f64,
    pub r_hi: f64,
    pub stars: KindRing,
    pub gas: KindRing,
}

impl Ring {
    pub fn centre(&self) -> f64 {
        0.5 * (self.r_lo + self.r_hi)
    }
}

/// Centre of mass and mean velocity of the disk (stars and gas; all particles if none).
pub fn disk_frame(p: &Particles) -> (DVec3, DVec3) {
    let pick = |i: usize| matches!(p.kind[i], Kind::Star | Kind::Gas);
    let any = (0..p.len()).any(pick);
    let (mut m, mut x, mut v) = (0.0, DVec3::ZERO, DVec3::ZERO);
    for i in (0..p.len()).filter(|&i| !any || pick(i)) {
        m += p.mass[i];
        x += p.mass[i] * p.pos[i];
        v += p.mass[i] * p.vel[i];
    }
    if m > 0.0 {
        (x / m, v / m)
    } else {
        (DVec3::ZERO, DVec3::ZERO)
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Profiles in the annuli between consecutive `edges` [kpc].
pub fn rings(p: &Particles, units: &Units, gamma: f64, edges: &[f64]) -> Vec<Ring> {
    let (x_cm, v_cm) = disk_frame(p);
    let n_rings = edges.len().saturating_sub(1);
    // per ring and kind: (mass, v_R, v_φ, v_z, |z|, c_s)
    type Sample = (f64, f64, f64, f64, f64, f64);
    let mut members: Vec<[Vec<Sample>; 2]> = (0..n_rings).map(|_| [vec![], vec![]]).collect();
    for i in 0..p.len() {
        let slot = match p.kind[i] {
            Kind::Star => 0,
            Kind::Gas => 1,
            _ => continue,
        };
        let x = (p.pos[i] - x_cm) * units.length_kpc;
        let v = (p.vel[i] - v_cm) * units.velocity_kms;
        let big_r = x.truncate().length();
        let k = edges.partition_point(|&e| e <= big_r);
        if k == 0 || k > n_rings {
            continue;
        }
        let (c, s) = (x.x / big_r, x.y / big_r);
        let v_r = v.x * c + v.y * s;
        let v_phi = -v.x * s + v.y * c;
        let c_s = (gamma * (gamma - 1.0) * p.u[i]).max(0.0).sqrt() * units.velocity_kms;
        members[k - 1][slot].push((p.mass[i] * units.mass_msun, v_r, v_phi, v.z, x.z.abs(), c_s));
    }
    let summarise = |set: &[Sample], area: f64| -> KindRing {
        if set.is_empty() {
            return KindRing::default();
        }
        let mass: f64 = set.iter().map(|s| s.0).sum();
        let mean = |f: fn(&Sample) -> f64| set.iter().map(|s| s.0 * f(s)).sum::<f64>() / mass;
        let spread = |f: fn(&Sample) -> f64| {
            let m = mean(f);
            (set.iter().map(|s| s.0 * (f(s) - m).powi(2)).sum::<f64>() / mass).sqrt()
        };
        KindRing {
            count: set.len(),
            surface_density: mass / area,
            sigma_r: spread(|s| s.1),
            sigma_phi: spread(|s| s.2),
            sigma_z: spread(|s| s.3),
            mean_v_phi: mean(|s| s.2),
            median_abs_z: median(set.iter().map(|s| s.4).collect()),
            sound_speed: mean(|s| s.5),
        }
    };
    (0..n_rings)
        .map(|k| {
            let (r_lo, r_hi) = (edges[k], edges[k + 1]);
            let area = std::f64::consts::PI * (r_hi * r_hi - r_lo * r_lo);
            Ring {
                r_lo,
                r_hi,
                stars: summarise(&members[k][0], area),
                gas: summarise(&members[k][1], area),
            }
        })
        .collect()
}

/// Edges of annuli of width `width` centred on width, 2 width, ... up to `r_max`.
pub fn centred_edges(width: f64, r_max: f64) -> Vec<f64> {
    let n = (r_max / width).round().max(1.0) as usize;
    let mut e = vec![0.5 * width];
    e.extend((1..=n).map(|k| (k as f64 + 0.5) * width));
    e
}

/// How far a disk's stellar profile has moved from a reference between radii r_lo and
/// r_hi [kpc] (annuli whose centres lie there): the largest relative changes of Σ* and of
/// the median |z|, and the median |z| of all stars there, now and in the reference.
#[derive(Clone, Copy, Debug)]
pub struct StellarDrift {
    pub max_surface_density_change: f64,
    pub max_height_change: f64,
    pub median_abs_z: f64,
    pub median_abs_z_reference: f64,
}

impl StellarDrift {
    /// Overall change of the median |z| (the scale height z0 ∝ it for a sech² sheet).
    pub fn height_change(&self) -> f64 {
        self.median_abs_z / self.median_abs_z_reference - 1.0
    }
}

/// Median |z - z_cm| [kpc] of the stars with cylindrical radius in [r_lo, r_hi) [kpc].
pub fn stellar_median_height(p: &Particles, units: &Units, r_lo: f64, r_hi: f64) -> f64 {
    let (x_cm, _) = disk_frame(p);
    median(
        (0..p.len())
            .filter(|&i| p.kind[i] == Kind::Star)
            .filter_map(|i| {
                let x = (p.pos[i] - x_cm) * units.length_kpc;
                let r = x.truncate().length();
                (r >= r_lo && r < r_hi).then_some(x.z.abs())
            })
            .collect(),
    )
}

pub fn stellar_drift(
    now: &[Ring],
    reference: &[Ring],
    r_lo: f64,
    r_hi: f64,
    heights: (f64, f64),
) -> StellarDrift {
    let mut d = StellarDrift {
        max_surface_density_change: 0.0,
        max_height_change: 0.0,
        median_abs_z: heights.0,
        median_abs_z_reference: heights.1,
    };
    for (a, b) in now.iter().zip(reference) {
        let c = a.centre();
        if c < r_lo - 1e-9 || c > r_hi + 1e-9 || b.stars.count == 0 {
            continue;
        }
        let ds = (a.stars.surface_density / b.stars.surface_density - 1.0).abs();
        let dz = (a.stars.median_abs_z / b.stars.median_abs_z - 1.0).abs();
        d.max_surface_density_change = d.max_surface_density_change.max(ds);
        d.max_height_change = d.max_height_change.max(dz);
    }
    d
}

/// A disk snapshot's annuli against a reference snapshot's (`galmix compare disk`): per
/// annulus of width h/2 the stellar count, Σ*, median |z| and their ratios to the
/// reference, σ_R, the rotation, Σ_gas and its ratio to the reference, and the combined
/// Toomre Q, then the stellar drift and the largest gas change between `from` h and `to` h.
pub struct DiskComparison {
    /// What the header names the two snapshots.
    pub snapshot: String,
    pub reference: String,
    /// The disk scale length h [kpc].
    pub scale_length: f64,
    /// Radii of the drift, in scale lengths.
    pub from: f64,
    pub to: f64,
    pub now: Vec<Ring>,
    pub before: Vec<Ring>,
    /// The combined Toomre Q of each annulus now.
    pub q: Vec<f64>,
    pub drift: StellarDrift,
    /// The largest |Σ_gas / Σ_gas,ref - 1| over the annuli between `from` h and `to` h
    /// (those where the reference holds gas); 0 without gas.
    pub max_gas_change: f64,
}

impl DiskComparison {
    /// Compare disk particles `p` with the reference `p0` in annuli of h/2 out to
    /// max(`to`, 1) h, the drift between `from` h and `to` h (0 <= `from` < `to`, finite).
    /// Refused when either snapshot holds no stars: every ratio would be 0/0.
    pub fn new(
        (snapshot, p): (String, &Particles),
        (reference, p0): (String, &Particles),
        units: &Units,
        gamma: f64,
        galaxy: &crate::galaxy::Galaxy,
        from: f64,
        to: f64,
    ) -> Result<DiskComparison> {
        if !(from.is_finite() && to.is_finite() && 0.0 <= from && from < to) {
            return Err(Error::Invalid(format!(
                "the radii of the comparison, {from} h to {to} h, must be finite with 0 <= from < to"
            )));
        }
        for (name, particles) in [(&snapshot, p), (&reference, p0)] {
            if particles.count(Kind::Star) == 0 {
                return Err(Error::Invalid(format!(
                    "{name} holds no star particles ({} gas, {} dark): not a disk galaxy \
                     snapshot (compare disk needs one from `galmix ic disk` or a disk run)",
                    particles.count(Kind::Gas),
                    particles.count(Kind::Dark)
                )));
            }
        }
        let h = galaxy.scale_length();
        let edges = centred_edges(0.5 * h, to.max(1.0) * h);
        let (now, before) = (
            rings(p, units, gamma, &edges),
            rings(p0, units, gamma, &edges),
        );
        let q = now
            .iter()
            .map(|a| super::toomre::measured(a, galaxy).combined)
            .collect();
        let heights = (
            stellar_median_height(p, units, from * h, to * h),
            stellar_median_height(p0, units, from * h, to * h),
        );
        let drift = stellar_drift(&now, &before, from * h, to * h, heights);
        let max_gas_change = largest_gas_change(&now, &before, from * h, to * h);
        Ok(DiskComparison {
            snapshot,
            reference,
            scale_length: h,
            from,
            to,
            now,
            before,
            q,
            drift,
            max_gas_change,
        })
    }
}

/// The largest relative change of Σ_gas over the annuli whose centres lie between r_lo
/// and r_hi [kpc] and where the reference holds gas.
fn largest_gas_change(now: &[Ring], reference: &[Ring], r_lo: f64, r_hi: f64) -> f64 {
    now.iter()
        .zip(reference)
        .filter(|(a, b)| {
            let c = a.centre();
            c >= r_lo - 1e-9 && c <= r_hi + 1e-9 && b.gas.surface_density > 0.0
        })
        .map(|(a, b)| (a.gas.surface_density / b.gas.surface_density - 1.0).abs())
        .fold(0.0, f64::max)
}

impl std::fmt::Display for DiskComparison {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let h = self.scale_length;
        writeln!(
            f,
            "# {} against {} (h = {h:.3} kpc)",
            self.snapshot, self.reference
        )?;
        writeln!(
            f,
            "# R/h  n_star  Sigma_star  ref  ratio  median|z|  ref  ratio  sigma_R  v_phi  Sigma_gas  ref  ratio  Q"
        )?;
        for ((a, b), q) in self.now.iter().zip(&self.before).zip(&self.q) {
            writeln!(
                f,
                "{:5.2} {:7} {:.4e} {:.4e} {:6.3} {:7.4} {:7.4} {:6.3} {:7.2} {:7.2} {:.4e} {:.4e} {:6.3} {:6.3}",
                a.centre() / h,
                a.stars.count,
                a.stars.surface_density,
                b.stars.surface_density,
                a.stars.surface_density / b.stars.surface_density,
                a.stars.median_abs_z,
                b.stars.median_abs_z,
                a.stars.median_abs_z / b.stars.median_abs_z,
                a.stars.sigma_r,
                a.stars.mean_v_phi,
                a.gas.surface_density,
                b.gas.surface_density,
                a.gas.surface_density / b.gas.surface_density,
                q
            )?;
        }
        let d = &self.drift;
        writeln!(
            f,
            "{} h to {} h: largest |ΔΣ*/Σ*| = {:.3}, largest |Δ median|z| / median|z|| = {:.3}; \
             stellar median |z| {:.4} -> {:.4} kpc ({:+.1}%); largest |ΔΣ_gas/Σ_gas| = {:.3}",
            self.from,
            self.to,
            d.max_surface_density_change,
            d.max_height_change,
            d.median_abs_z_reference,
            d.median_abs_z,
            100.0 * d.height_change(),
            self.max_gas_change
        )
    }
}
