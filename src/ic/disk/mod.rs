//! Disk-galaxy initial conditions (Springel, Di Matteo & Hernquist 2005, §2; Springel &
//! White 1999): a Hernquist dark halo, an exponential stellar disk with a sech² vertical
//! profile, an optional Hernquist bulge and an exponential gas disk in vertical hydrostatic
//! equilibrium, in the potential of `crate::galaxy::Galaxy`, for the models of thesis Table 3.1.
//!
//! Velocities:
//! - halo and bulge: isotropic Gaussians with σ_r from the spherical Jeans equation
//!   ρ σ_r² = ∫_r^{r_cut} ρ G M(<r')/r'² dr' (all components' mass, the disk as if
//!   spherical), below 0.95 of the local escape speed;
//! - stellar disk: σ_z² from the vertical Jeans equation (π G Σ_d z0 for the sheet's own
//!   gravity, plus the spheroids' vertical pull), σ_R = f_R σ_z(R, 0),
//!   σ_φ² = σ_R² κ²/(4Ω²) (epicyclic approximation) and the mean rotation from the
//!   axisymmetric Jeans equation, v̄_φ² = v_c² + σ_R² (1 - κ²/4Ω² - 2R/h);
//! - gas: isothermal at T, ρ_g(R, z) ∝ exp(-[Φ(R, z) - Φ(R, 0)]/c²) normalised to Σ_g(R),
//!   rotating at v_φ² = v_c² + c² R ∂ln ρ_g/∂R (pressure support), no dispersion.
//!
//! Each component draws from its own ChaCha stream of `seed`, so changing one component's
//! particle count leaves the others' particles unchanged. Halo and bulge are drawn in
//! point-symmetric pairs, the gas and stellar disks are each moved to their own centre of
//! mass and rest frame: every component is centred on the origin, at rest.

use crate::analysis::toomre::Toomre;
use crate::config::{DiskParams, HaloKind};
use crate::galaxy::{DiskModel, Galaxy};
use crate::particles::{Kind, Particles};
use crate::units::{Units, G_ASTRO};
use crate::{Error, Result};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::f64::consts::PI;

/// Generated particles and the galaxy they were drawn from.
pub struct DiskIc {
    pub galaxy: Galaxy,
    pub particles: Particles,
    /// Gas and stellar disks' masses [M_sun].
    pub gas_mass: f64,
    pub star_disk_mass: f64,
}

impl DiskParams {
    pub fn model(&self) -> DiskModel {
        DiskModel {
            spin: self.spin,
            disk_fraction: self.disk_fraction,
            bulge_fraction: self.bulge_fraction,
            v200: self.v200,
            concentration: self.concentration,
        }
    }
}

/// A particle in astro units before conversion.
struct Body {
    pos: DVec3,
    vel: DVec3,
}

fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

fn gauss(r: &mut ChaCha8Rng) -> f64 {
    r.sample(StandardNormal)
}

fn isotropic(r: &mut ChaCha8Rng) -> DVec3 {
    let cos_t: f64 = r.gen_range(-1.0..1.0);
    let phi: f64 = r.gen_range(0.0..2.0 * PI);
    let sin_t = (1.0 - cos_t * cos_t).sqrt();
    DVec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t)
}

/// R/h of an exponential disk drawn below `x_max`: solves 1 - (1+x)e^(-x) = u F(x_max).
fn exponential_radius(u: f64, x_max: f64) -> f64 {
    let cdf = |x: f64| 1.0 - (1.0 + x) * (-x).exp();
    let target = u * cdf(x_max);
    // bisection: robust, and 60 halvings reach round-off
    let (mut lo, mut hi) = (0.0, x_max);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// A Hernquist sphere's radius for a mass fraction q of its total: r = a √q/(1 - √q).
fn hernquist_radius(q: f64, a: f64) -> f64 {
    let s = q.sqrt();
    a * s / (1.0 - s)
}

/// σ_r²(r) of a spherical component with density shape `rho`, from the isotropic Jeans
/// equation, tabulated on a logarithmic grid out to the cut.
struct JeansTable {
    ln_r: Vec<f64>,
    sigma2: Vec<f64>,
}

impl JeansTable {
    fn new(galaxy: &Galaxy, rho: impl Fn(f64) -> f64, r_min: f64, r_cut: f64) -> Self {
        let n = 2000;
        let (l0, l1) = (r_min.ln(), r_cut.ln());
        let ln_r: Vec<f64> = (0..n)
            .map(|k| l0 + (l1 - l0) * k as f64 / (n - 1) as f64)
            .collect();
        // integrand in ln r: ρ G M / r² · r
        let f = |l: f64| {
            let r = l.exp();
            rho(r) * G_ASTRO * galaxy.enclosed_mass(r) / r
        };
        let mut integral = vec![0.0; n];
        for k in (0..n - 1).rev() {
            let dl = ln_r[k + 1] - ln_r[k];
            integral[k] = integral[k + 1] + 0.5 * dl * (f(ln_r[k]) + f(ln_r[k + 1]));
        }
        let sigma2 = (0..n).map(|k| integral[k] / rho(ln_r[k].exp())).collect();
        JeansTable { ln_r, sigma2 }
    }

    fn sigma2(&self, r: f64) -> f64 {
        let l = r.ln();
        let n = self.ln_r.len();
        if l <= self.ln_r[0] {
            return self.sigma2[0];
        }
        if l >= self.ln_r[n - 1] {
            return 0.0;
        }
        let t = (l - self.ln_r[0]) / (self.ln_r[1] - self.ln_r[0]);
        let k = (t as usize).min(n - 2);
        let w = t - k as f64;
        self.sigma2[k] * (1.0 - w) + self.sigma2[k + 1] * w
    }
}

/// A Hernquist spheroid of scale `a`, cut at `r_cut`, with Jeans velocities.
fn spheroid(galaxy: &Galaxy, a: f64, r_cut: f64, n: usize, r: &mut ChaCha8Rng) -> Vec<Body> {
    let rho = |x: f64| 1.0 / (x * (x + a).powi(3));
    let jeans = JeansTable::new(galaxy, rho, 1e-4 * a, r_cut);
    let q_cut = (r_cut / (r_cut + a)).powi(2);
    // drawn in point-symmetric pairs (x, v), (-x, -v): the spheroid's centre of mass and
    // momentum are exactly zero, so its cusp stays on the disk's centre (a halo of 5,000
    // particles out to R200 would otherwise have its centre of mass ~1 kpc off)
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let radius = hernquist_radius(r.gen_range(0.0..q_cut), a);
        let pos = radius * isotropic(r);
        let sigma = jeans.sigma2(radius).sqrt();
        let v_max = 0.95 * (-2.0 * galaxy.spherical_potential(radius)).sqrt();
        let mut vel = DVec3::ZERO;
        for _ in 0..1000 {
            vel = sigma * DVec3::new(gauss(r), gauss(r), gauss(r));
            if vel.length() < v_max {
                break;
            }
        }
        out.push(Body { pos, vel });
        if out.len() < n {
            out.push(Body {
                pos: -pos,
                vel: -vel,
            });
        }
    }
    out
}

/// Stars of the exponential disk, sech²(z/z0) vertically, with the velocities of the
/// module doc.
fn stellar_disk(galaxy: &Galaxy, d: &DiskParams, n: usize, r: &mut ChaCha8Rng) -> Vec<Body> {
    let h = galaxy.scale_length();
    let z0 = galaxy.z0;
    (0..n)
        .map(|_| {
            let big_r = h * exponential_radius(r.gen_range(0.0..1.0), d.disk_cutoff);
            let phi = r.gen_range(0.0..2.0 * PI);
            let z = z0 * (r.gen_range(-1.0f64..1.0)).atanh();
            let sigma_z2 = galaxy.sigma_z2(big_r, z);
            let sigma_r2 = d.radial_dispersion.powi(2) * galaxy.sigma_z2(big_r, 0.0);
            let ratio = galaxy.kappa2(big_r) / (4.0 * galaxy.omega2(big_r));
            let sigma_phi2 = sigma_r2 * ratio;
            let mean2 = galaxy.v_circ2(big_r) + sigma_r2 * (1.0 - ratio - 2.0 * big_r / h);
            let v_phi = mean2.max(0.0).sqrt() + sigma_phi2.sqrt() * gauss(r);
            let v_r = sigma_r2.sqrt() * gauss(r);
            let v_z = sigma_z2.sqrt() * gauss(r);
            let (s, c) = phi.sin_cos();
            Body {
                pos: DVec3::new(big_r * c, big_r * s, z),
                vel: DVec3::new(v_r * c - v_phi * s, v_r * s + v_phi * c, v_z),
            }
        })
        .collect()
}

/// The isothermal gas column at R: exp(-ΔΦ/c²) on a grid of |z|, its cumulative integral,
/// and its normalisation.
struct GasColumn {
    z: Vec<f64>,
    cumulative: Vec<f64>,
}

impl GasColumn {
    const POINTS: usize = 512;

    fn new(galaxy: &Galaxy, big_r: f64, c2: f64) -> Self {
        // extend until the density has dropped by e^-20
        let mut z_max = 1e-3 * galaxy.z0;
        while galaxy.vertical_potential(big_r, z_max) / c2 < 20.0 && z_max < 1e4 {
            z_max *= 1.5;
        }
        let z: Vec<f64> = (0..Self::POINTS)
            .map(|k| z_max * k as f64 / (Self::POINTS - 1) as f64)
            .collect();
        let f: Vec<f64> = z
            .iter()
            .map(|&zz| (-galaxy.vertical_potential(big_r, zz) / c2).exp())
            .collect();
        let mut cumulative = vec![0.0; Self::POINTS];
        for k in 1..Self::POINTS {
            cumulative[k] = cumulative[k - 1] + 0.5 * (z[k] - z[k - 1]) * (f[k] + f[k - 1]);
        }
        GasColumn { z, cumulative }
    }

    /// ∫_0^∞ exp(-ΔΦ/c²) dz (half the column).
    fn half_integral(&self) -> f64 {
        self.cumulative[Self::POINTS - 1]
    }

    /// |z| at a fraction u of the half column.
    fn height(&self, u: f64) -> f64 {
        let target = u * self.half_integral();
        let k = self
            .cumulative
            .partition_point(|&c| c < target)
            .clamp(1, Self::POINTS - 1);
        let (c0, c1) = (self.cumulative[k - 1], self.cumulative[k]);
        let w = if c1 > c0 {
            (target - c0) / (c1 - c0)
        } else {
            0.0
        };
        self.z[k - 1] + w * (self.z[k] - self.z[k - 1])
    }
}

/// ln ρ_g(R, z) up to a constant: ln Σ_g(R) - ln(2 ∫ exp(-ΔΦ/c²)) - ΔΦ/c².
fn gas_log_density(galaxy: &Galaxy, big_r: f64, z: f64, c2: f64) -> f64 {
    let column = GasColumn::new(galaxy, big_r, c2);
    galaxy.disk_surface_density(big_r).ln()
        - (2.0 * column.half_integral()).ln()
        - galaxy.vertical_potential(big_r, z) / c2
}

/// Gas of the exponential disk in vertical hydrostatic equilibrium (module doc).
fn gas_disk(galaxy: &Galaxy, d: &DiskParams, c2: f64, n: usize, r: &mut ChaCha8Rng) -> Vec<Body> {
    let h = galaxy.scale_length();
    (0..n)
        .map(|_| {
            let big_r = h * exponential_radius(r.gen_range(0.0..1.0), d.disk_cutoff);
            let phi = r.gen_range(0.0..2.0 * PI);
            let column = GasColumn::new(galaxy, big_r, c2);
            let z = column.height(r.gen_range(0.0..1.0)) * if r.gen_bool(0.5) { 1.0 } else { -1.0 };
            // ∂ln ρ_g/∂R at fixed z, by a central difference
            let (r_in, r_out) = ((big_r - 1e-3 * h).max(1e-6 * h), big_r + 1e-3 * h);
            let dln_rho = (gas_log_density(galaxy, r_out, z, c2)
                - gas_log_density(galaxy, r_in, z, c2))
                / (r_out - r_in);
            let v_phi = (galaxy.v_circ2(big_r) + c2 * big_r * dln_rho)
                .max(0.0)
                .sqrt();
            let (s, c) = phi.sin_cos();
            Body {
                pos: DVec3::new(big_r * c, big_r * s, z),
                vel: DVec3::new(-v_phi * s, v_phi * c, 0.0),
            }
        })
        .collect()
}

/// The gas's isothermal sound speed squared c² = k T/(μ m_p) = (γ - 1) u [(km/s)²].
fn isothermal_c2(d: &DiskParams, mu: f64, gamma: f64) -> f64 {
    let astro = Units::new(crate::units::System::Astro, 1.0, 1.0, mu);
    (gamma - 1.0) * astro.internal_energy(d.gas_temperature_k, gamma)
}

/// The disk galaxy `d` describes, in the internal units `units` (gas first, then dark
/// matter, then stars; IDs in that order from 0).
pub fn disk_galaxy(d: &DiskParams, units: &Units, gamma: f64) -> Result<DiskIc> {
    let galaxy = Galaxy::new(d.model(), d.scale_height, d.disk_cutoff);
    let m_gas = d.gas_fraction * galaxy.m_disk;
    let m_star_disk = galaxy.m_disk - m_gas;
    let n_gas = if m_gas > 0.0 { d.n_gas as usize } else { 0 };
    let n_star = d.n_star as usize;
    let needs_stars = m_star_disk + galaxy.m_bulge > 0.0;
    if needs_stars && n_star == 0 {
        return Err(Error::Invalid(
            "initial_conditions.disk.n_star = 0, but the model has a stellar disk or bulge".into(),
        ));
    }
    let live_halo = d.halo == HaloKind::Live;
    if d.n_dark == 0 && live_halo {
        return Err(Error::Invalid(
            "initial_conditions.disk.n_dark = 0: the halo needs particles".into(),
        ));
    }
    // stars split between disk and bulge by mass, all of one mass
    let n_bulge = if needs_stars {
        (n_star as f64 * galaxy.m_bulge / (galaxy.m_bulge + m_star_disk)).round() as usize
    } else {
        0
    };
    let n_star_disk = n_star.saturating_sub(n_bulge);
    let r_cut = d.halo_cutoff * galaxy.scales.r200;
    let a = galaxy.scales.halo_scale;
    let halo_mass = galaxy.m_halo * (r_cut / (r_cut + a)).powi(2);
    let b = galaxy.bulge_scale;
    let bulge_mass = galaxy.m_bulge * (r_cut / (r_cut + b)).powi(2);

    let c2 = isothermal_c2(d, units.mu, gamma);

    let gas = gas_disk(&galaxy, d, c2, n_gas, &mut rng(d.seed, 0));
    let n_dark = if live_halo { d.n_dark as usize } else { 0 };
    let dark = spheroid(&galaxy, a, r_cut, n_dark, &mut rng(d.seed, 1));
    let disk_stars = stellar_disk(&galaxy, d, n_star_disk, &mut rng(d.seed, 2));
    let bulge = if n_bulge > 0 {
        spheroid(&galaxy, b, r_cut, n_bulge, &mut rng(d.seed, 3))
    } else {
        Vec::new()
    };

    let per = |m: f64, n: usize| if n > 0 { m / n as f64 } else { 0.0 };
    let groups = [
        (Kind::Gas, per(m_gas, gas.len()), gas),
        (Kind::Dark, per(halo_mass, n_dark), dark),
        (
            Kind::Star,
            per(m_star_disk + bulge_mass, n_star),
            disk_stars,
        ),
        (Kind::Star, per(m_star_disk + bulge_mass, n_star), bulge),
    ];
    // each disk component to its own centre-of-mass frame (the spheroids are by
    // construction); no component is moved by another's sampling noise
    let mut groups = groups;
    for (_, _, bodies) in groups.iter_mut().take(3).step_by(2) {
        let n = bodies.len().max(1) as f64;
        let x_cm = bodies.iter().map(|b| b.pos).sum::<DVec3>() / n;
        let v_cm = bodies.iter().map(|b| b.vel).sum::<DVec3>() / n;
        for b in bodies.iter_mut() {
            b.pos -= x_cm;
            b.vel -= v_cm;
        }
    }
    let u_gas = units.internal_energy(d.gas_temperature_k, gamma);
    let mut p = Particles::default();
    let mut id = 0u64;
    for (kind, m, bodies) in &groups {
        for b in bodies {
            p.push(
                id,
                *kind,
                m / units.mass_msun,
                b.pos / units.length_kpc,
                b.vel / units.velocity_kms,
                if *kind == Kind::Gas { u_gas } else { 0.0 },
            );
            id += 1;
        }
    }
    Ok(DiskIc {
        galaxy,
        particles: p,
        gas_mass: m_gas,
        star_disk_mass: m_star_disk,
    })
}

/// What `galmix ic disk` and a disk run print and write beside the particles: the derived
/// scales and Toomre Q(R) (analysis/toomre.rs), measured and from the model.
pub struct DiskReport {
    pub scale_length: f64,
    pub z0: f64,
    pub r200: f64,
    pub m200: f64,
    /// Q(R) per annulus of width h/2, as CSV.
    pub toomre_csv: String,
    /// Q in the annulus 2.25 h to 2.75 h from the particles, and the model's at 2.5 h.
    pub q_measured: Toomre,
    pub q_model: Toomre,
}

/// The annuli of width h/2 about the centre, out to the disk's cutoff (at most 8 h).
fn report_rings(
    particles: &Particles,
    galaxy: &Galaxy,
    d: &DiskParams,
    units: &Units,
    gamma: f64,
) -> Vec<crate::analysis::disk_profile::Ring> {
    use crate::analysis::disk_profile;
    let h = galaxy.scale_length();
    let edges = disk_profile::centred_edges(0.5 * h, d.disk_cutoff.min(8.0) * h);
    disk_profile::rings(particles, units, gamma, &edges)
}

/// Q in the annulus 2.25 h to 2.75 h of `rings`.
fn q_at_2p5h(rings: &[crate::analysis::disk_profile::Ring], galaxy: &Galaxy) -> Toomre {
    let h = galaxy.scale_length();
    let at = rings
        .iter()
        .find(|r| (r.centre() / h - 2.5).abs() < 1e-9)
        .expect("annuli are centred on multiples of h/2");
    crate::analysis::toomre::measured(at, galaxy)
}

/// Q at 2.5 h measured from `particles` of model `d` as [`DiskReport`] measures the
/// initial conditions': for a run's gas once its floors have warmed it.
pub fn measured_q(particles: &Particles, d: &DiskParams, units: &Units, gamma: f64) -> Toomre {
    let galaxy = Galaxy::new(d.model(), d.scale_height, d.disk_cutoff);
    q_at_2p5h(&report_rings(particles, &galaxy, d, units, gamma), &galaxy)
}

impl DiskReport {
    pub fn new(ic: &DiskIc, d: &DiskParams, units: &Units, gamma: f64) -> Self {
        use crate::analysis::toomre;
        let g = &ic.galaxy;
        let h = g.scale_length();
        let rings = report_rings(&ic.particles, g, d, units, gamma);
        // the adiabatic sound speed, c_s² = γ (γ - 1) u = γ c²
        let c_s = (gamma * isothermal_c2(d, units.mu, gamma)).sqrt();
        let model_q = |r: f64| toomre::model(g, d.gas_fraction, d.radial_dispersion, c_s, r);
        DiskReport {
            scale_length: h,
            z0: g.z0,
            r200: g.scales.r200,
            m200: g.scales.m200,
            toomre_csv: toomre::csv(&rings, g, model_q),
            q_measured: q_at_2p5h(&rings, g),
            q_model: model_q(2.5 * h),
        }
    }

    /// The lines to print: scales, and Q at 2.5 h.
    pub fn summary(&self) -> String {
        let (m, q) = (&self.q_measured, &self.q_model);
        format!(
            "M200 = {:.4e} M_sun, R200 = {:.1} kpc, disk scale length h = {:.3} kpc, z0 = {:.3} kpc\n\
             Toomre Q at 2.5 h = {:.2} kpc: gas {:.3}, stars {:.3}, combined {:.3} \
             (model: gas {:.3}, stars {:.3}, combined {:.3})",
            self.m200,
            self.r200,
            self.scale_length,
            self.z0,
            2.5 * self.scale_length,
            m.gas,
            m.stars,
            m.combined,
            q.gas,
            q.stars,
            q.combined
        )
    }
}
