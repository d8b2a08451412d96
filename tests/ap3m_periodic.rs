//! Periodic AP3M forces against Ewald summation (the periodic oracle).

use galmix::backend::cpu::CpuBackend;
use galmix::config::GravityParams;
use galmix::domain::Domain;
use galmix::gravity::ap3m::{Ap3m, Ap3mConfig};
use galmix::gravity::ewald;
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use std::sync::OnceLock;

const L: f64 = 1.0;
const EPS: f64 = 0.004;

/// 4000 particles uniform in the unit box and a Gaussian clump of 1000 (sigma 0.02)
/// centred near an edge so it wraps, equal masses summing to 1.
fn particles(seed: u64) -> (Vec<DVec3>, Vec<f64>) {
    let domain = Domain::periodic(DVec3::splat(L));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pos: Vec<DVec3> = (0..4000)
        .map(|_| DVec3::new(rng.gen(), rng.gen(), rng.gen()) * L)
        .collect();
    let centre = DVec3::new(0.985, 0.51, 0.012) * L;
    let mut gauss = || {
        let (u, v): (f64, f64) = (rng.gen(), rng.gen());
        (-2.0 * (1.0 - u).ln()).sqrt() * (2.0 * PI * v).cos()
    };
    for _ in 0..1000 {
        let d = DVec3::new(gauss(), gauss(), gauss()) * 0.02 * L;
        pos.push(domain.wrap(centre + d));
    }
    let n = pos.len();
    (pos, vec![1.0 / n as f64; n])
}

/// The particles and their Ewald accelerations and potentials (computed once).
/// Positions, masses, Ewald accelerations and potentials.
type Reference = (Vec<DVec3>, Vec<f64>, Vec<DVec3>, Vec<f64>);

fn reference() -> &'static Reference {
    static REF: OnceLock<Reference> = OnceLock::new();
    REF.get_or_init(|| {
        let (pos, mass) = particles(2024);
        let t = std::time::Instant::now();
        let (acc, phi) = ewald::accelerations(1.0, L, EPS, &pos, &mass, &pos);
        eprintln!(
            "Ewald oracle, {} particles: {:.2} s",
            pos.len(),
            t.elapsed().as_secs_f64()
        );
        (pos, mass, acc, phi)
    })
}

fn config(mesh: usize, fft_cost: f64, refine_threshold: usize, refine_factor: usize) -> Ap3mConfig {
    GravityParams {
        mesh,
        fft_cost,
        refine_threshold,
        refine_factor,
        ..Default::default()
    }
    .ap3m_config()
}

struct Errors {
    rms: f64,
    p999: f64,
    max: f64,
    /// rms of the potential error (after removing the mean offset) over the rms potential
    phi_rms: f64,
    /// mean potential offset, AP3M - Ewald
    phi_offset: f64,
    /// rms Ewald potential
    phi_scale: f64,
}

fn compare(acc: &[DVec3], phi: &[f64], exact: &[DVec3], exact_phi: &[f64]) -> Errors {
    let mut rel: Vec<f64> = acc
        .iter()
        .zip(exact)
        .map(|(a, e)| (*a - *e).length() / e.length())
        .collect();
    let n = rel.len() as f64;
    let rms = (rel.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
    rel.sort_by(|a, b| a.total_cmp(b));
    let p999 = rel[(0.999 * n) as usize];
    let max = *rel.last().unwrap();
    let diff: Vec<f64> = phi.iter().zip(exact_phi).map(|(a, e)| a - e).collect();
    let phi_offset = diff.iter().sum::<f64>() / n;
    let phi_scale = (exact_phi.iter().map(|p| p * p).sum::<f64>() / n).sqrt();
    let phi_rms =
        (diff.iter().map(|d| (d - phi_offset).powi(2)).sum::<f64>() / n).sqrt() / phi_scale;
    Errors {
        rms,
        p999,
        max,
        phi_rms,
        phi_offset,
        phi_scale,
    }
}

fn run(cfg: Ap3mConfig, pos: &[DVec3], mass: &[f64]) -> (Vec<DVec3>, Vec<f64>, Ap3m) {
    let domain = Domain::periodic(DVec3::splat(L));
    let mut ap3m = Ap3m::new(cfg, EPS);
    let mut backend = CpuBackend::new();
    let (acc, phi) = ap3m
        .accelerations(&mut backend, 1.0, &domain, pos, mass, pos, mass)
        .unwrap();
    (acc, phi, ap3m)
}

/// The constant by which the AP3M potential sits below the zero-mean oracle: the pair
/// correction S2(eps) - S2(a_0) that the mesh's zero k-mode leaves in, -2 pi (a_0^2 -
/// eps^2) M / (15 V), a_0 the base mesh's softening.
fn expected_offset(cfg: &Ap3mConfig, m_total: f64) -> f64 {
    let a0 = cfg.mesh_softening * L / cfg.mesh as f64;
    -2.0 * PI * (a0 * a0 - EPS * EPS) * m_total / (15.0 * L * L * L)
}

#[test]
fn forces_match_ewald() {
    let (pos, mass, exact, exact_phi) = reference();
    let m_total: f64 = mass.iter().sum();
    // (label, config, refinements required)
    let cases = [
        ("mesh 32, defaults", config(32, 1.0, 256, 4), false),
        ("mesh 64, defaults", config(64, 1.0, 256, 4), false),
        (
            "mesh 64, fft_cost 1e-3 (clump refined)",
            config(64, 1e-3, 256, 4),
            true,
        ),
        (
            "mesh 24, fft_cost 1e-3 (refinement over the whole box)",
            config(24, 1e-3, 256, 4),
            true,
        ),
        (
            "mesh 32, refine_factor 2, fft_cost 1e-4, threshold 64",
            config(32, 1e-4, 64, 2),
            true,
        ),
    ];
    let mut failures = Vec::new();
    for (label, cfg, refined) in cases {
        let t = std::time::Instant::now();
        let (acc, phi, ap3m) = run(cfg.clone(), pos, mass);
        let secs = t.elapsed().as_secs_f64();
        let e = compare(&acc, &phi, exact, exact_phi);
        let offset = expected_offset(&cfg, m_total - mass[0]);
        eprintln!(
            "{label}: rms {:.3e} p99.9 {:.3e} max {:.3e}; potential: rms {:.2e} of {:.3e}, offset {:.4e} (expected {:.4e}) ({secs:.2} s)\n    meshes per depth {:?}, particles per depth {:?}, pairs {}",
            e.rms, e.p999, e.max, e.phi_rms, e.phi_scale, e.phi_offset, offset,
            ap3m.stats.meshes_per_depth, ap3m.stats.particles_per_depth, ap3m.stats.pp_pairs
        );
        let depth = ap3m.stats.meshes_per_depth.len() - 1;
        if refined && depth == 0 {
            failures.push(format!("{label}: no refinement placed"));
        }
        if e.rms > 5e-3 {
            failures.push(format!("{label}: rms {:.3e} > 0.5%", e.rms));
        }
        if e.p999 > 0.05 {
            failures.push(format!("{label}: p99.9 {:.3e} > 5%", e.p999));
        }
        if e.phi_rms > 2e-3 {
            failures.push(format!("{label}: potential rms {:.3e}", e.phi_rms));
        }
        if (e.phi_offset - offset).abs() > 2.5e-4 * e.phi_scale {
            failures.push(format!(
                "{label}: potential offset {:.4e} vs {offset:.4e}",
                e.phi_offset
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Shifting every particle by one vector (wrapped into the box) leaves the periodic AP3M
/// forces nearly unchanged: the mesh breaks translation invariance only at its error level
/// (and the refinements, placed on cells fixed to the box, move with the particles only
/// approximately).
#[test]
fn translation_invariance() {
    let (pos, mass, _, _) = reference();
    let domain = Domain::periodic(DVec3::splat(L));
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let mut backend = CpuBackend::new();
    for cfg in [
        config(32, 1.0, 256, 4),
        config(64, 1e-3, 256, 4),
        config(24, 1e-3, 256, 4),
    ] {
        // one solver cache for the three evaluations
        let mut ap3m = Ap3m::new(cfg.clone(), EPS);
        let (acc, _) = ap3m
            .accelerations(&mut backend, 1.0, &domain, pos, mass, pos, mass)
            .unwrap();
        let rms_force =
            (acc.iter().map(|a| a.length_squared()).sum::<f64>() / acc.len() as f64).sqrt();
        for _ in 0..2 {
            let shift = DVec3::new(rng.gen(), rng.gen(), rng.gen()) * L;
            let moved: Vec<DVec3> = pos.iter().map(|&x| domain.wrap(x + shift)).collect();
            let (acc2, _) = ap3m
                .accelerations(&mut backend, 1.0, &domain, &moved, mass, &moved, mass)
                .unwrap();
            let d: Vec<f64> = acc
                .iter()
                .zip(&acc2)
                .map(|(a, b)| (*a - *b).length() / rms_force)
                .collect();
            let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
            let max = d.iter().cloned().fold(0.0, f64::max);
            eprintln!(
                "translation, mesh {} fft_cost {}: shift {shift:.3?}: change rms {rms:.2e} max {max:.2e} of the rms force; meshes {:?}",
                cfg.mesh, cfg.fft_cost, ap3m.stats.meshes_per_depth
            );
            assert!(rms < 5e-3, "rms change {rms:.3e}");
            assert!(max < 5e-2, "max change {max:.3e}");
        }
    }
}

/// AP3M is deterministic in periodic mode too, with the solver cache cold or warm.
#[test]
fn deterministic() {
    let (pos, mass) = particles(9);
    let (pos, mass) = (&pos[..2000], &mass[..2000]);
    let domain = Domain::periodic(DVec3::splat(L));
    let mut backend = CpuBackend::new();
    let mut ap3m = Ap3m::new(config(24, 1e-3, 64, 4), EPS);
    let (a1, p1) = ap3m
        .accelerations(&mut backend, 1.0, &domain, pos, mass, pos, mass)
        .unwrap();
    assert!(
        ap3m.stats.meshes_per_depth.len() > 1,
        "{:?}",
        ap3m.stats.meshes_per_depth
    );
    let (a2, p2) = ap3m
        .accelerations(&mut backend, 1.0, &domain, pos, mass, pos, mass)
        .unwrap();
    assert_eq!(a1, a2);
    assert_eq!(p1, p2);
}
