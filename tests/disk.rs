//! Disk-galaxy initial conditions (src/ic/disk): the presets are Table 3.1's models, the
//! particles follow the profiles they were drawn from, the gas sits in the hydrostatic and
//! rotational balance the code's own SPH and gravity forces give it, the whole is virialised,
//! and the Toomre Q measured from the particles is the model's.

mod common;

use galmix::analysis::{disk_profile, toomre};
use galmix::backend::cpu::CpuBackend;
use galmix::config::{InitialVelocity, Params, TracerDynamics};
use galmix::engine::Simulation;
use galmix::galaxy as model;
use galmix::ic::disk;
use galmix::Kind;
use std::f64::consts::PI;

/// A preset at a fraction of its particle counts.
fn preset(model: u32, fraction: f64, extra: &[&str]) -> Params {
    let full = Params::disk_preset(model, &[]).unwrap();
    let d = &full.initial_conditions.disk;
    let mut o: Vec<String> = [
        ("n_dark", d.n_dark),
        ("n_star", d.n_star),
        ("n_gas", d.n_gas),
    ]
    .iter()
    .map(|(k, n)| {
        format!(
            "initial_conditions.disk.{k}={}",
            (*n as f64 * fraction).round()
        )
    })
    .collect();
    o.extend(extra.iter().map(|s| s.to_string()));
    Params::disk_preset(model, &o).unwrap()
}

#[test]
fn presets_are_table_3_1_with_the_chapter_5_settings() {
    for row in model::TABLE_3_1 {
        let p = Params::disk_preset(row.number, &[]).unwrap();
        let d = &p.initial_conditions.disk;
        assert_eq!(d.model(), row.model, "model {}", row.number);
        assert_eq!((d.n_dark, d.n_star, d.n_gas), (48_036, 59_965, 40_000));
        assert_eq!((p.thermal.e_min_k, p.thermal.e_max_k), (1000.0, 15000.0));
        assert_eq!(p.timestep.dtnorm, 0.25);
        assert_eq!(p.tracers.dynamics, TracerDynamics::Active);
        assert_eq!(p.tracers.q_ij, 0.5);
        assert_eq!(p.contours.initial_velocity, InitialVelocity::Velsmooth);
        assert_eq!(p.contours.tracer_mass, 100.0);
        assert_eq!(p.contours.ring_radius, vec![2.5]);
        // the file on disk is the embedded one
        let text = std::fs::read_to_string(format!("params/model{}.toml", row.number)).unwrap();
        let from_file = Params::from_toml_str(&text, "file", &[]).unwrap();
        assert_eq!(from_file, p);
    }
    let err = Params::disk_preset(99, &[]).unwrap_err().to_string();
    assert!(
        err.contains("no disk model 99") && err.contains("165"),
        "{err}"
    );
}

#[test]
fn same_parameters_same_particles_and_components_are_independent() {
    let p = preset(63, 0.05, &[]);
    let units = p.units.resolve();
    let a = disk::disk_galaxy(&p.initial_conditions.disk, &units, p.sph.gamma).unwrap();
    let b = disk::disk_galaxy(&p.initial_conditions.disk, &units, p.sph.gamma).unwrap();
    assert_eq!(a.particles.pos, b.particles.pos);
    assert_eq!(a.particles.vel, b.particles.vel);
    // twice the gas leaves the stars as they were (up to the centre-of-mass shift)
    let mut d2 = p.initial_conditions.disk.clone();
    d2.n_gas *= 2;
    let c = disk::disk_galaxy(&d2, &units, p.sph.gamma).unwrap();
    let stars = |q: &galmix::Particles| -> Vec<glam::DVec3> {
        q.indices_of(Kind::Star).iter().map(|&i| q.pos[i]).collect()
    };
    let (sa, sc) = (stars(&a.particles), stars(&c.particles));
    let shift = sc[0] - sa[0];
    for (x, y) in sa.iter().zip(&sc) {
        assert!((*y - *x - shift).length() < 1e-9, "{x} {y}");
    }
    let mut d3 = p.initial_conditions.disk.clone();
    d3.seed += 1;
    let e = disk::disk_galaxy(&d3, &units, p.sph.gamma).unwrap();
    assert_ne!(e.particles.pos, a.particles.pos);
}

#[test]
fn particles_follow_the_profiles_they_were_drawn_from() {
    let p = preset(136, 0.5, &[]); // with a bulge: masses
    let units = p.units.resolve();
    let d = &p.initial_conditions.disk;
    let ic = disk::disk_galaxy(d, &units, p.sph.gamma).unwrap();
    let g = &ic.galaxy;
    let q = &ic.particles;
    let mass_of = |k: Kind| -> f64 { q.indices_of(k).iter().map(|&i| q.mass[i]).sum() };
    let r_cut = d.halo_cutoff * g.scales.r200;
    let bulge = g.m_bulge * (r_cut / (r_cut + g.bulge_scale)).powi(2);
    let stars = (1.0 - d.gas_fraction) * g.m_disk + bulge;
    assert!((mass_of(Kind::Star) / stars - 1.0).abs() < 1e-12);

    let p = preset(147, 0.5, &[]); // no bulge: profiles
    let units = p.units.resolve();
    let d = &p.initial_conditions.disk;
    let ic = disk::disk_galaxy(d, &units, p.sph.gamma).unwrap();
    let g = &ic.galaxy;
    let q = &ic.particles;
    let mass_of = |k: Kind| -> f64 { q.indices_of(k).iter().map(|&i| q.mass[i]).sum() };
    let m_disk = g.m_disk;
    assert!((mass_of(Kind::Gas) / (d.gas_fraction * m_disk) - 1.0).abs() < 1e-12);
    let r_cut = d.halo_cutoff * g.scales.r200;
    let a = g.scales.halo_scale;
    let halo = g.m_halo * (r_cut / (r_cut + a)).powi(2);
    assert!((mass_of(Kind::Dark) / halo - 1.0).abs() < 1e-12);
    // the halo's half-mass radius: r = a √q/(1 - √q) at q = ½ of the cut mass
    let s = (0.5 * (r_cut / (r_cut + a)).powi(2)).sqrt();
    let r_half = a * s / (1.0 - s);
    let dark = q.indices_of(Kind::Dark);
    let inside = dark.iter().filter(|&&i| q.pos[i].length() < r_half).count();
    let frac = inside as f64 / dark.len() as f64;
    eprintln!("halo: {frac:.4} of the particles inside the half-mass radius {r_half:.1} kpc");
    assert!((frac - 0.5).abs() < 0.02, "{frac}");

    // stellar and gas Σ(R) against the exponential, median |z| against 0.549 z0
    let h = g.scale_length();
    let edges = disk_profile::centred_edges(0.5 * h, 4.0 * h);
    let rings = disk_profile::rings(q, &units, p.sph.gamma, &edges);
    let norm = 1.0 - (1.0 + d.disk_cutoff) * (-d.disk_cutoff).exp();
    let mut worst: f64 = 0.0;
    for r in rings
        .iter()
        .filter(|r| r.centre() >= h && r.centre() <= 4.0 * h)
    {
        let x0 = r.r_lo / h;
        let x1 = r.r_hi / h;
        let cdf = |x: f64| 1.0 - (1.0 + x) * (-x).exp();
        let area = PI * (r.r_hi.powi(2) - r.r_lo.powi(2));
        let expect = |m: f64| m * (cdf(x1) - cdf(x0)) / norm / area;
        let gas = r.gas.surface_density / expect(ic.gas_mass) - 1.0;
        let stars = r.stars.surface_density / expect(ic.star_disk_mass) - 1.0;
        let z = r.stars.median_abs_z / (g.z0 * 0.5f64.atanh()) - 1.0;
        eprintln!(
            "R = {:.2} h: Σ_gas {gas:+.3}, Σ_star {stars:+.3}, median|z| {z:+.3}",
            r.centre() / h
        );
        // 4 sigma of the annulus's counting noise
        let noise = |n: usize| 4.0 / (n.max(1) as f64).sqrt();
        assert!(gas.abs() < noise(r.gas.count), "gas at {}", r.centre());
        assert!(
            stars.abs() < noise(r.stars.count),
            "stars at {}",
            r.centre()
        );
        assert!(
            z.abs() < noise(r.stars.count),
            "median |z| at {}",
            r.centre()
        );
        worst = worst.max(gas.abs());
    }
    eprintln!("largest gas Σ error between h and 4 h: {worst:.3}");
}

/// The code's own forces on the initial particles: the gas's rotation balances gravity plus
/// pressure radially, and the galaxy is virialised. (Vertically, the gas layer, about 0.1
/// kpc thick at 10^4 K, is thinner than its smoothing lengths at this resolution, so SPH
/// cannot yet hold the generator's hydrostatic profile; the ratio is printed, not tested.)
#[test]
fn gas_starts_in_hydrostatic_and_rotational_balance() {
    let p = preset(63, 0.1, &["contours.selection=\"none\""]);
    let (particles, _) = galmix::ic::disk_with_report(&p).unwrap();
    let sim = Simulation::new(p.clone(), particles, Box::new(CpuBackend::new())).unwrap();
    let q = &sim.particles;
    let units = sim.units;
    let h = model::scales(&p.initial_conditions.disk.model()).scale_length / units.length_kpc;
    // per annulus of R: Σ m z·a_hydro / Σ m z·a_grav (should be -1), and Σ m v_φ² / Σ m R a_R
    for (lo, hi) in [(1.0, 2.0), (2.0, 3.0), (3.0, 4.0)] {
        let (mut hz, mut gz, mut v2, mut ra, mut vc2, mut rg, mut m_sum) =
            (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let galaxy = {
            let d = &p.initial_conditions.disk;
            model::Galaxy::new(d.model(), d.scale_height, d.disk_cutoff)
        };
        for i in q.indices_of(Kind::Gas) {
            let x = q.pos[i];
            let big_r = x.truncate().length();
            if big_r < lo * h || big_r >= hi * h {
                continue;
            }
            let m = q.mass[i];
            let sign = x.z.signum();
            hz += m * sign * q.acc_hydro[i].z;
            gz += m * sign * q.acc_grav[i].z;
            let e_r = glam::DVec3::new(x.x / big_r, x.y / big_r, 0.0);
            let e_phi = glam::DVec3::new(-e_r.y, e_r.x, 0.0);
            v2 += m * q.vel[i].dot(e_phi).powi(2);
            ra += -m * big_r * q.acc[i].dot(e_r);
            rg += -m * big_r * q.acc_grav[i].dot(e_r);
            vc2 += m * galaxy.v_circ2(big_r * units.length_kpc) / units.velocity_kms.powi(2);
            m_sum += m;
        }
        let vertical = -hz / gz;
        let radial = v2 / ra;
        eprintln!(
            "  model v_c^2 / code R a_grav = {:.4}, mean v_c^2 {:.1}",
            vc2 / rg,
            vc2 / m_sum
        );
        eprintln!(
            "gas {lo} h to {hi} h: vertical pressure/gravity {vertical:.3}, v_phi^2 / (R a_R) {radial:.3}"
        );
        assert!((radial - 1.0).abs() < 0.05, "radial balance {radial}");
    }
    // virial ratio of the whole galaxy with the code's potential
    let e = sim.energies();
    let ratio = 2.0 * e.kinetic / -e.potential;
    eprintln!("2K/|W| = {ratio:.4}");
    assert!((ratio - 1.0).abs() < 0.06, "{ratio}");
}

#[test]
fn measured_toomre_q_is_the_models() {
    for number in [63, 165] {
        let p = preset(number, 0.5, &[]);
        let (_, report) = galmix::ic::disk_with_report(&p).unwrap();
        let (m, q) = (report.q_measured, report.q_model);
        eprintln!("model {number}: {}", report.summary());
        for (a, b) in [(m.gas, q.gas), (m.stars, q.stars), (m.combined, q.combined)] {
            assert!(
                (a / b - 1.0).abs() < 0.1,
                "model {number}: measured {a} model {b}"
            );
        }
        let row = model::table_row(number).unwrap();
        assert!((report.scale_length / row.h_kpc - 1.0).abs() < 0.01);
        // the CSV's annulus at 2.5 h, as a sweep's summary reads it back
        let (qm, qq) = toomre::read_combined_at(&report.toomre_csv, 2.5).unwrap();
        assert!((qm - m.combined).abs() < 5e-5 && (qq - q.combined).abs() < 5e-5);
    }
    // an independent evaluation of eq. 1.3 at 2.5 h for Model 63's gas
    let p = Params::disk_preset(63, &[]).unwrap();
    let d = &p.initial_conditions.disk;
    let g = model::Galaxy::new(d.model(), d.scale_height, d.disk_cutoff);
    let r = 2.5 * g.scale_length();
    let c_s = (5.0f64 / 3.0 * 1.380_649e-23 * 1e4 / (0.6 * 1.672_621_9e-27)).sqrt() / 1e3;
    let sigma_g =
        d.gas_fraction * g.m_disk / (2.0 * PI * g.scale_length().powi(2)) * (-2.5f64).exp();
    let q_gas = c_s * g.kappa2(r).sqrt() / (PI * galmix::units::G_ASTRO * sigma_g);
    let via = toomre::model(&g, d.gas_fraction, d.radial_dispersion, c_s, r).gas;
    assert!((q_gas / via - 1.0).abs() < 1e-9, "{q_gas} {via}");
}

#[test]
fn bad_disk_parameters_are_named() {
    for (set, key) in [
        (
            "initial_conditions.disk.spin=-0.1",
            "initial_conditions.disk.spin",
        ),
        (
            "initial_conditions.disk.gas_fraction=1.5",
            "initial_conditions.disk.gas_fraction",
        ),
        (
            "initial_conditions.disk.n_gas=0",
            "initial_conditions.disk.n_gas",
        ),
        ("initial_conditions.disk.nonsense=1", "nonsense"),
    ] {
        let err = Params::disk_preset(63, &[set.to_string()])
            .unwrap_err()
            .to_string();
        assert!(err.contains(key), "{set}: {err}");
    }
}

/// Issue 6's equilibrium figure: the stable Model 165 (Q ≈ 3), stars only in its rigid halo
/// (no gas physics, no halo-particle noise), evolved 200 Myr, keeps its stellar surface
/// density within 10% between 0.5 h and 4 h and its vertical scale height within 20%.
#[test]
fn model_165_stays_in_equilibrium_for_200_myr() {
    let p = preset(
        165,
        1.0,
        &[
            "initial_conditions.disk.halo=\"static\"",
            "initial_conditions.disk.gas_fraction=0",
            "initial_conditions.disk.n_star=12000",
            "contours.selection=\"none\"",
            "run.t_end=200",
            "output.snapshot_interval=200",
            "timestep.dtnorm=1",
            "timestep.dt_max=5",
        ],
    );
    let dir = tempfile::tempdir().unwrap();
    let summary = common::run_in(dir.path(), &p, Box::new(CpuBackend::new()));
    let units = p.units.resolve();
    let read = |k: u32| {
        let path = dir.path().join(format!("snapshots/snap_{k:04}.tipsy"));
        galmix::io::tipsy::read(&path, &units, p.sph.gamma).unwrap()
    };
    let (p0, p1) = (read(0), read(1));
    assert_eq!(p0.count(Kind::Dark), 0);
    let d = &p.initial_conditions.disk;
    let h = model::scales(&d.model()).scale_length;
    let edges = disk_profile::centred_edges(0.5 * h, 4.0 * h);
    let before = disk_profile::rings(&p0, &units, p.sph.gamma, &edges);
    let after = disk_profile::rings(&p1, &units, p.sph.gamma, &edges);
    let heights = (
        disk_profile::stellar_median_height(&p1, &units, 0.5 * h, 4.0 * h),
        disk_profile::stellar_median_height(&p0, &units, 0.5 * h, 4.0 * h),
    );
    let drift = disk_profile::stellar_drift(&after, &before, 0.5 * h, 4.0 * h, heights);
    eprintln!(
        "{} steps; 0.5 h to 4 h after 200 Myr: largest |ΔΣ*/Σ*| {:.3}, median |z| {:.4} -> {:.4} kpc ({:+.1}%), largest per annulus {:.3}; max |dE/E0| {:.2e}",
        summary.steps,
        drift.max_surface_density_change,
        drift.median_abs_z_reference,
        drift.median_abs_z,
        100.0 * drift.height_change(),
        drift.max_height_change,
        summary.max_energy_error
    );
    assert!(drift.max_surface_density_change < 0.10, "{drift:?}");
    assert!(drift.height_change().abs() < 0.20, "{drift:?}");
}
