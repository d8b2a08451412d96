//! AP3M forces against direct summation (the oracle): rms and 99.9th-percentile relative
//! errors on Evrard initial conditions and on a collapsed Evrard state, with and without
//! refinements, and the two-particle force law.
//!
//!   cargo test --release --test ap3m_accuracy -- --nocapture
//! prints the numbers.

use galmix::backend::cpu::CpuBackend;
use galmix::config::Params;
use galmix::domain::Domain;
use galmix::engine::Simulation;
use galmix::gravity::ap3m::Ap3m;
use galmix::gravity::direct;
use glam::DVec3;

/// HYDRA's published accuracy is 0.3% rms (Couchman, Thomas & Pearce 1995).
const RMS_BOUND: f64 = 3e-3;
const P999_BOUND: f64 = 3e-2;

/// (rms, 99.9th percentile) of |a_ap3m - a_direct| / |a_direct|, and the AP3M statistics.
fn errors(
    overrides: &[&str],
    pos: &[DVec3],
    mass: &[f64],
) -> (f64, f64, galmix::gravity::ap3m::Ap3mStats) {
    let mut o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    o.push("gravity.solver=\"ap3m\"".into());
    let params = Params::evrard_default(&o).unwrap();
    let eps = params.gravity.softening;
    let (exact, _) = direct::accelerations(1.0, eps, &direct::Sources::new(pos, mass), pos, mass);
    let mut ap3m = Ap3m::new(params.gravity.ap3m_config(), eps);
    let mut backend = CpuBackend::new();
    let (acc, _) = ap3m
        .accelerations(&mut backend, 1.0, &Domain::isolated(), pos, mass, pos, mass)
        .unwrap();
    let (again, _) = ap3m
        .accelerations(&mut backend, 1.0, &Domain::isolated(), pos, mass, pos, mass)
        .unwrap();
    assert_eq!(acc, again, "AP3M is deterministic");
    let mut rel: Vec<f64> = acc
        .iter()
        .zip(&exact)
        .map(|(a, e)| (*a - *e).length() / e.length())
        .collect();
    if std::env::var("PROBE").is_ok() {
        for d in 0..ap3m.stats.meshes_per_depth.len() {
            let e: Vec<f64> = (0..rel.len())
                .filter(|&i| ap3m.stats.depth_of[i] as usize == d)
                .map(|i| rel[i])
                .collect();
            if !e.is_empty() {
                let rms = (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
                let max = e.iter().copied().fold(0.0, f64::max);
                let worst = (0..rel.len())
                    .filter(|&i| ap3m.stats.depth_of[i] as usize == d)
                    .max_by(|&a, &b| rel[a].total_cmp(&rel[b]))
                    .unwrap();
                eprintln!(
                    "   depth {d}: {} particles, rms {rms:.3e}, max {max:.3e} at {:?} |a| {:.3e}",
                    e.len(),
                    pos[worst],
                    exact[worst].length()
                );
            }
        }
    }
    let rms = (rel.iter().map(|x| x * x).sum::<f64>() / rel.len() as f64).sqrt();
    rel.sort_by(|a, b| a.total_cmp(b));
    let p999 = rel[(0.999 * rel.len() as f64) as usize];
    eprintln!(
        "{overrides:?}: rms {rms:.3e}, 99.9% {p999:.3e}; meshes per depth {:?}, particles per depth {:?}, {} pairs",
        ap3m.stats.meshes_per_depth, ap3m.stats.particles_per_depth, ap3m.stats.pp_pairs
    );
    (rms, p999, ap3m.stats)
}

/// Refinements placed whatever they cost: exercises every level.
const FORCE_REFINE: &[&str] = &["gravity.fft_cost=1e-4", "gravity.refine_threshold=64"];

#[test]
fn evrard_initial_conditions() {
    let p = Params::evrard_default(&[]).unwrap();
    let parts = galmix::ic::build(&p).unwrap();
    for o in [&[][..], FORCE_REFINE] {
        let (rms, p999, _) = errors(o, &parts.pos, &parts.mass);
        assert!(
            rms < RMS_BOUND && p999 < P999_BOUND,
            "{o:?}: rms {rms:e} p99.9 {p999:e}"
        );
    }
}

/// A collapsed Evrard sphere (n_side 26, run with AP3M gravity to t = 0.9, near maximum
/// compression): the clustered case where refinements matter.
#[test]
fn collapsed_evrard_sphere() {
    let p = Params::evrard_default(&[
        "initial_conditions.evrard.n_side=26".into(),
        "gravity.solver=\"ap3m\"".into(),
    ])
    .unwrap();
    let parts = galmix::ic::build(&p).unwrap();
    let mut sim = Simulation::new(p, parts, Box::new(CpuBackend::new())).unwrap();
    while sim.time < 0.9 {
        let dt = sim.dt_next.min(0.9 - sim.time + 1e-12);
        sim.advance(dt).unwrap();
    }
    let parts = &sim.particles;
    if std::env::var("PROBE").is_ok() {
        for o in [
            &[
                "gravity.fft_cost=1e-4",
                "gravity.refine_threshold=64",
                "gravity.max_depth=1",
            ][..],
            &[
                "gravity.fft_cost=1e-4",
                "gravity.refine_threshold=64",
                "gravity.refine_factor=2",
            ][..],
            &["gravity.fft_cost=1e-4", "gravity.refine_threshold=256"][..],
            &[
                "gravity.fft_cost=1e-4",
                "gravity.refine_threshold=64",
                "gravity.mesh=48",
            ][..],
        ] {
            errors(o, &parts.pos, &parts.mass);
        }
    }
    for o in [&[][..], FORCE_REFINE] {
        let (rms, p999, stats) = errors(o, &parts.pos, &parts.mass);
        assert!(
            rms < RMS_BOUND && p999 < P999_BOUND,
            "{o:?}: rms {rms:e} p99.9 {p999:e}"
        );
        if o == FORCE_REFINE {
            assert!(
                stats.meshes_per_depth.len() >= 2,
                "refinements were placed: {stats:?}"
            );
        }
    }
    // CIC is the cheaper, less accurate window: about 0.4% rms here
    let (rms, _, _) = errors(
        &[
            "gravity.fft_cost=1e-4",
            "gravity.refine_threshold=64",
            "gravity.assignment=\"cic\"",
        ],
        &parts.pos,
        &parts.mass,
    );
    assert!(rms < 1e-2, "CIC: rms {rms:e}");
}

/// The eight corners of [-1, 1]^3.
fn box_corners() -> Vec<DVec3> {
    (0..8)
        .map(|c| {
            let s = |bit: i32| if c & bit == 0 { -1.0 } else { 1.0 };
            DVec3::new(s(1), s(2), s(4))
        })
        .collect()
}

/// Accelerations of two unit masses at a and b among massless markers (which shape the
/// meshes but add no force); the pair's are the last two entries.
fn pair_among_markers(
    ap3m: &mut Ap3m,
    backend: &mut CpuBackend,
    markers: &[DVec3],
    a: DVec3,
    b: DVec3,
) -> Vec<DVec3> {
    let mut pos = markers.to_vec();
    pos.extend([a, b]);
    let mut mass = vec![0.0; markers.len()];
    mass.extend([1.0, 1.0]);
    ap3m.accelerations(backend, 1.0, &Domain::isolated(), &pos, &mass, &pos, &mass)
        .unwrap()
        .0
}

/// The force between two particles in an isolated box follows the softened Newtonian law
/// within 1% from a tenth of a mesh cell to half the box, in every direction.
#[test]
fn two_particle_force_law() {
    let p = Params::evrard_default(&[
        "gravity.solver=\"ap3m\"".into(),
        "gravity.mesh=32".into(),
        "gravity.softening=0.001".into(),
    ])
    .unwrap();
    let eps = p.gravity.softening;
    let mut ap3m = Ap3m::new(p.gravity.ap3m_config(), eps);
    let mut backend = CpuBackend::new();
    // massless markers at the corners fix the box to [-1, 1]^3
    let corners = box_corners();
    let cell = 2.0 / (p.gravity.mesh - 1 - 2 * galmix::gravity::mesh::MARGIN) as f64;
    let dirs = [
        DVec3::X,
        DVec3::new(1.0, 1.0, 0.0).normalize(),
        DVec3::new(1.0, 1.0, 1.0).normalize(),
        DVec3::new(0.3, -0.7, 0.2).normalize(),
        DVec3::new(-0.1, 0.2, -0.97).normalize(),
    ];
    let origins = [
        DVec3::new(-0.5, -0.4, -0.45),
        DVec3::new(0.013, -0.021, 0.017),
        DVec3::new(-0.47, 0.45, -0.44),
    ];
    let mut worst: f64 = 0.0;
    let mut cases = 0;
    for o in origins {
        for d in dirs {
            let mut r = 0.1 * cell;
            while r <= 1.0 {
                let b = o + d * r;
                if b.abs().max_element() < 0.99 {
                    let acc = pair_among_markers(&mut ap3m, &mut backend, &corners, o, b);
                    let exact = galmix::gravity::softening::force_over_r(r, eps) * r;
                    let err = (acc[9] + d * exact).length() / exact;
                    // and Newton's third law
                    assert!((acc[8] + acc[9]).length() < 1e-3 * exact);
                    worst = worst.max(err);
                    cases += 1;
                    assert!(
                        err < 0.01,
                        "r = {r:.4} ({:.2} cells) dir {d:?} from {o:?}: error {err:.4}",
                        r / cell
                    );
                }
                r *= 1.35;
            }
        }
    }
    eprintln!("two-particle force, {cases} placements from 0.1 cell to half the box: worst relative error {worst:.2e}");
}

/// The two-particle law inside nested refinements (a cloud of massless markers makes the
/// placement rule refine down to the depth limit): within 1% at every separation.
#[test]
fn two_particle_force_law_in_refinements() {
    let p = Params::evrard_default(&[
        "gravity.solver=\"ap3m\"".into(),
        "gravity.mesh=32".into(),
        "gravity.softening=0.0005".into(),
        "gravity.fft_cost=1e-4".into(),
        "gravity.refine_threshold=64".into(),
    ])
    .unwrap();
    let eps = p.gravity.softening;
    let mut ap3m = Ap3m::new(p.gravity.ap3m_config(), eps);
    let mut backend = CpuBackend::new();
    let mut pos = box_corners();
    let mut s = 3u64;
    let mut rnd = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for _ in 0..6000 {
        let x = DVec3::new(rnd(), rnd(), rnd());
        pos.push(x * 0.2 * (x.length() / 0.8).powi(2).min(1.0) + DVec3::new(0.1, 0.05, -0.02));
    }
    let n0 = pos.len();
    let o = DVec3::new(0.101, 0.052, -0.018);
    let d = DVec3::new(0.3, -0.7, 0.2).normalize();
    let mut r = 1e-3;
    while r < 0.8 {
        let acc = pair_among_markers(&mut ap3m, &mut backend, &pos, o, o + d * r);
        let exact = galmix::gravity::softening::force_over_r(r, eps) * r;
        // the force on the particle at the cloud's centre, towards its partner
        let err = (acc[n0] - d * exact).length() / exact;
        let depth = ap3m.stats.depth_of[n0];
        eprintln!(
            "r {r:.4}: relative error {err:.3e}, pair at depth {depth} of {:?}",
            ap3m.stats.meshes_per_depth
        );
        assert!(depth >= 4, "the probe pair sits in nested refinements");
        assert!(err < 0.01, "r = {r}: error {err}");
        r *= 2.2;
    }
}

/// A Plummer sphere of 10^5 particles: rms and 99.9th percentile against direct summation
/// on a random subset of 2,000 targets.
#[test]
fn plummer_sphere_1e5() {
    let parts = galmix::ic::plummer::plummer_sphere(100_000, 1.0, 1.0, 7, galmix::Kind::Dark, 1.0);
    let params = Params::evrard_default(&["gravity.softening=0.01".into()]).unwrap();
    let eps = params.gravity.softening;
    let (pos, mass) = (&parts.pos, &parts.mass);
    let mut ap3m = Ap3m::new(params.gravity.ap3m_config(), eps);
    let (acc, _) = ap3m
        .accelerations(
            &mut CpuBackend::new(),
            1.0,
            &Domain::isolated(),
            pos,
            mass,
            pos,
            mass,
        )
        .unwrap();
    let subset: Vec<usize> = (0..2000).map(|k| (k * 7919) % pos.len()).collect();
    let targets: Vec<DVec3> = subset.iter().map(|&i| pos[i]).collect();
    let self_mass: Vec<f64> = subset.iter().map(|&i| mass[i]).collect();
    let (exact, _) = direct::accelerations(
        1.0,
        eps,
        &direct::Sources::new(pos, mass),
        &targets,
        &self_mass,
    );
    let mut rel: Vec<f64> = subset
        .iter()
        .zip(&exact)
        .map(|(&i, e)| (acc[i] - *e).length() / e.length())
        .collect();
    let rms = (rel.iter().map(|x| x * x).sum::<f64>() / rel.len() as f64).sqrt();
    rel.sort_by(|a, b| a.total_cmp(b));
    let p999 = rel[(0.999 * rel.len() as f64) as usize];
    eprintln!(
        "Plummer 1e5: rms {rms:.3e}, 99.9% {p999:.3e}; meshes per depth {:?}, particles per depth {:?}, {} pairs",
        ap3m.stats.meshes_per_depth, ap3m.stats.particles_per_depth, ap3m.stats.pp_pairs
    );
    assert!(
        rms < RMS_BOUND && p999 < P999_BOUND,
        "rms {rms:e} p99.9 {p999:e}"
    );
}
