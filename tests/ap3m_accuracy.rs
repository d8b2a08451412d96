//! AP3M forces against direct summation (the oracle).

use galmix::backend::cpu::CpuBackend;
use galmix::config::Params;
use galmix::domain::Domain;
use galmix::gravity::ap3m::Ap3m;
use galmix::gravity::direct;
use glam::DVec3;

/// (rms, 99.9th percentile) of |a_ap3m - a_direct| / |a_direct|.
fn errors(params: &Params, pos: &[DVec3], mass: &[f64]) -> (f64, f64, String) {
    let eps = params.gravity.softening;
    let (exact, _) = direct::accelerations(1.0, eps, &direct::Sources::new(pos, mass), pos);
    let mut ap3m = Ap3m::new(params.gravity.ap3m_config(), eps);
    let mut backend = CpuBackend::new();
    let (acc, _) = ap3m.accelerations(&mut backend, 1.0, &Domain::isolated(), pos, mass, pos, mass);
    let t = std::time::Instant::now();
    let (acc2, _) = ap3m.accelerations(&mut backend, 1.0, &Domain::isolated(), pos, mass, pos, mass);
    eprintln!("  second evaluation (kernels cached): {:.3} s", t.elapsed().as_secs_f64());
    assert_eq!(acc, acc2, "AP3M is deterministic");
    let mut rel: Vec<f64> = acc.iter().zip(&exact).map(|(a, e)| (*a - *e).length() / e.length()).collect();
    let rms = (rel.iter().map(|x| x * x).sum::<f64>() / rel.len() as f64).sqrt();
    rel.sort_by(|a, b| a.total_cmp(b));
    let p999 = rel[(0.999 * rel.len() as f64) as usize];
    (rms, p999, format!("{:?}", ap3m.stats))
}

#[test]
fn evrard_initial_conditions() {
    for o in [
        vec![],
        vec!["gravity.mesh_softening=4.0"],
        vec!["gravity.max_depth=0"],
    ] {
        let mut ov: Vec<String> = o.iter().map(|s| s.to_string()).collect();
        ov.push("gravity.solver=\"ap3m\"".into());
        let p = Params::evrard_default(&ov).unwrap();
        let parts = galmix::ic::build(&p).unwrap();
        let t = std::time::Instant::now();
        let (rms, p999, stats) = errors(&p, &parts.pos, &parts.mass);
        eprintln!("{o:?}: rms {rms:.4e} p99.9 {p999:.4e} ({:.2}s) {stats}", t.elapsed().as_secs_f64());
    }
}

#[test]
fn evrard_snapshot_file() {
    let Ok(path) = std::env::var("GALMIX_SNAPSHOT") else { return };
    let p0 = Params::evrard_default(&[]).unwrap();
    let parts = galmix::io::tipsy::read(std::path::Path::new(&path), &p0.units.resolve(), p0.sph.gamma).unwrap();
    let pos: Vec<DVec3> = parts.pos.clone();
    for o in [vec![], vec!["gravity.mesh_softening=4.0"], vec!["gravity.max_depth=0"], vec!["gravity.fft_cost=0.05"], vec!["gravity.fft_cost=0.05", "gravity.mesh_softening=4.0"], vec!["gravity.fft_cost=0.05", "gravity.mesh=32"]] {
        let mut ov: Vec<String> = o.iter().map(|s| s.to_string()).collect();
        ov.push("gravity.solver=\"ap3m\"".into());
        let p = Params::evrard_default(&ov).unwrap();
        let t = std::time::Instant::now();
        let (rms, p999, stats) = errors(&p, &pos, &parts.mass);
        eprintln!("{o:?}: rms {rms:.4e} p99.9 {p999:.4e} ({:.2}s) {stats}", t.elapsed().as_secs_f64());
    }
}

/// The force between two particles in an isolated box follows the softened Newtonian law
/// within 1% from a tenth of a mesh cell to half the box, in every direction.
#[test]
fn two_particle_force_law() {
    let p = Params::evrard_default(&["gravity.solver=\"ap3m\"".into(), "gravity.softening=0.001".into(), "gravity.mesh_softening=5.0".into()]).unwrap();
    let eps = p.gravity.softening;
    let mut ap3m = Ap3m::new(p.gravity.ap3m_config(), eps);
    let mut backend = CpuBackend::new();
    // massless markers at the corners fix the box to [-1, 1]^3
    let corners: Vec<DVec3> = (0..8)
        .map(|c| DVec3::new(if c & 1 == 0 { -1.0 } else { 1.0 }, if c & 2 == 0 { -1.0 } else { 1.0 }, if c & 4 == 0 { -1.0 } else { 1.0 }))
        .collect();
    let cell = 2.0 / (p.gravity.mesh - 1 - 2 * galmix::gravity::mesh::MARGIN) as f64;
    let dirs = [
        DVec3::X,
        DVec3::new(1.0, 1.0, 0.0).normalize(),
        DVec3::new(1.0, 1.0, 1.0).normalize(),
        DVec3::new(0.3, -0.7, 0.2).normalize(),
        DVec3::new(-0.1, 0.2, -0.97).normalize(),
    ];
    let origins = [DVec3::new(-0.5, -0.4, -0.45), DVec3::new(0.013, -0.021, 0.017), DVec3::new(-0.95, 0.9, -0.9) * 0.5];
    let mut worst: f64 = 0.0;
    for o in origins {
        for d in dirs {
            let mut r = 0.1 * cell;
            while r <= 1.0 {
                let b = o + d * r;
                if b.abs().max_element() < 0.99 {
                    let mut pos = corners.clone();
                    pos.push(o);
                    pos.push(b);
                    let mut mass = vec![0.0; 8];
                    mass.extend([1.0, 1.0]);
                    let (acc, _) = ap3m.accelerations(&mut backend, 1.0, &Domain::isolated(), &pos, &mass, &pos, &mass);
                    let exact = galmix::gravity::softening::force_over_r(r, eps) * r;
                    let radial = -acc[9].dot(d);
                    let err = (acc[9] + d * exact).length() / exact;
                    assert!(radial > 0.0);
                    worst = worst.max(err);
                    if std::env::var("PROBE").is_ok() {
                        eprintln!("{:.3} cells ratio {:.5} err {:.5} {d:?}", r / cell, radial / exact, err);
                        r *= 1.15;
                        continue;
                    }
                    assert!(err < 0.01, "r = {r:.4} ({:.2} cells) dir {d:?} from {o:?}: error {err:.4}", r / cell);
                }
                r *= 1.15;
            }
        }
    }
    eprintln!("two-particle force: worst relative error {worst:.2e}");
}
