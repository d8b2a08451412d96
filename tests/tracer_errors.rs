//! The tracer-error detection (src/analysis/tracer_errors.rs, `galmix analyze tracers`):
//! a clean disk snapshot flags nothing; a tracer lifted 3 kpc out of the layer or made
//! ten times hotter than the gas around it is Type I at once; a tracer 3 c_s off the gas
//! flow is Type II at its m-th snapshot running and not before, and one off for m − 1
//! snapshots never; the Evrard tracer sphere flags fewer than 1% of its tracers; the gas's
//! own distances from its layer have the quantiles of its sech² profile.

use galmix::analysis::tracer_errors::{
    analyze_run, measure, DetectionOptions, ErrorKind, GasLayer, TracerErrorDetector,
};
use galmix::config::Params;
use galmix::domain::Domain;
use galmix::io::snapshot::{self, SnapshotInfo};
use galmix::neighbours::CellGrid;
use galmix::particles::{Kind, Particles};
use galmix::sph::{density_of_gather, kernel::SUPPORT};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::path::Path;

const GAMMA: f64 = 5.0 / 3.0;
/// Gas internal energy [(km/s)²]: c_s = sqrt(γ (γ − 1) u) = 10.5 km/s.
const U_GAS: f64 = 100.0;
const H: f64 = 0.4;

/// A thin gas disk in astro units: 2000 particles, exponential Σ of scale length 2 kpc
/// out to 5 scale lengths, a sech²(z / 0.3 kpc) layer, a rotation curve flat at
/// 150 km/s beyond 2 kpc, uniform u and h, densities by the crate's SPH sum; then one tracer at every
/// tenth gas particle with its velocity, u and h.
fn disk() -> Particles {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(16);
    let mut p = Particles::default();
    while p.len() < 2000 {
        // R from Σ ∝ e^{-R/Rd}: the sum of two exponential deviates has density R e^{-R}
        let r = -2.0 * (rng.gen::<f64>() * rng.gen::<f64>()).ln();
        if r > 10.0 {
            continue;
        }
        let phi = std::f64::consts::TAU * rng.gen::<f64>();
        let z = 0.3 * (2.0 * rng.gen::<f64>() - 1.0).atanh();
        let (s, c) = phi.sin_cos();
        let pos = DVec3::new(r * c, r * s, z);
        // rising as a solid body inside 2 kpc, flat beyond: no singular shear at the centre
        let vel = 150.0 * r / (r * r + 4.0).sqrt() * DVec3::new(-s, c, 0.0);
        p.push(p.len() as u64, Kind::Gas, 1.0e6, pos, vel, U_GAS);
    }
    let gas: Vec<u32> = (0..p.len() as u32).collect();
    let grid = CellGrid::build(&Domain::isolated(), &p.pos, &gas, SUPPORT * H);
    for i in 0..p.len() {
        let mut nb = Vec::new();
        grid.for_each_within(p.pos[i], SUPPORT * H, |j, _, r2| {
            if j as usize != i {
                nb.push((r2, j));
            }
        });
        p.density[i] = density_of_gather(p.mass[i], H, &nb, &p.mass, &mut Vec::new());
        p.h[i] = H;
    }
    for g in (0..2000).step_by(10) {
        let (pos, vel) = (p.pos[g], p.vel[g]);
        let t = p.len();
        p.push(10_000 + g as u64, Kind::Tracer, 100.0, pos, vel, U_GAS);
        p.h[t] = H;
    }
    p
}

fn tracer(p: &Particles, id: u64) -> usize {
    p.id.iter().position(|&i| i == id).unwrap()
}

/// The detection's report of the one snapshot `p` (a disk).
fn report_of(p: &Particles) -> galmix::analysis::tracer_errors::TracerErrorReport {
    let units = galmix::units::Units::new(galmix::units::System::Astro, 1.0, 1.0, 0.6);
    let mut d = TracerErrorDetector::new(
        DetectionOptions::default(),
        Domain::isolated(),
        units,
        GAMMA,
        true,
    );
    d.add("snap", 0.0, p, &[]);
    d.finish()
}

/// The kinds flagged at the one snapshot `p`, per tracer id.
fn flags_of(p: &Particles) -> Vec<(u64, ErrorKind)> {
    report_of(p).flags.iter().map(|f| (f.id, f.kind)).collect()
}

#[test]
fn the_gas_own_layer_distances_have_the_quantiles_of_its_sech2_profile() {
    // ρ ∝ sech²(z/z0): P(|z| < x z0) = tanh x and σ_z = z0 π/(2√3), so the median of
    // |z|/σ_z is atanh(0.5) 2√3/π = 0.606 and the 99th percentile atanh(0.99) 2√3/π = 2.918
    let t = report_of(&disk()).gas_layer_tail;
    let in_sigma = |p: f64| p.atanh() * 2.0 * 3f64.sqrt() / std::f64::consts::PI;
    assert_eq!(t.samples, 2000);
    assert!((t.median / in_sigma(0.5) - 1.0).abs() < 0.05, "{t:?}");
    assert!((t.p99 / in_sigma(0.99) - 1.0).abs() < 0.1, "{t:?}");
}

#[test]
fn clean_disk_flags_nothing_and_type_i_is_caught() {
    let mut p = disk();
    let clean = flags_of(&p);
    assert!(clean.is_empty(), "a clean disk flagged {clean:?}");
    let layer = GasLayer::new(&p, DetectionOptions::default().gas_per_annulus).unwrap();
    let m = measure(&p, &Domain::isolated(), GAMMA, Some(&layer));
    let worst = m.iter().map(|m| m.offset.unwrap()).fold(0.0, f64::max);
    let deepest = m.iter().map(|m| m.layer.unwrap()).fold(0.0, f64::max);
    println!("clean test disk: max |dv|/c_s {worst:.3}, max |dz|/sigma_z {deepest:.3}");
    assert!(worst < DetectionOptions::default().f, "{worst}");

    let lifted = tracer(&p, 10_000);
    p.pos[lifted].z += 3.0;
    let hot = tracer(&p, 10_500);
    p.u[hot] = 10.0 * U_GAS;
    let found = flags_of(&p);
    assert!(found.contains(&(10_000, ErrorKind::Layer)), "{found:?}");
    assert!(found.contains(&(10_500, ErrorKind::Hot)), "{found:?}");
    assert!(
        found.iter().all(|f| f.0 == 10_000 || f.0 == 10_500),
        "{found:?}"
    );
}

/// A run directory of `n` snapshots of the test disk at t = 0, 1, ... Myr, where
/// `offset(k, id)` says whether tracer `id` moves `by` c_s upward at snapshot k.
fn write_run(dir: &Path, n: usize, by: f64, offset: impl Fn(usize, u64) -> bool) {
    let params = Params::disk_preset(63, &[]).unwrap();
    std::fs::write(dir.join("params.toml"), params.to_toml_string()).unwrap();
    std::fs::create_dir_all(dir.join("snapshots")).unwrap();
    let units = params.units.resolve();
    let c_s = (GAMMA * (GAMMA - 1.0) * U_GAS).sqrt();
    for k in 0..n {
        let mut p = disk();
        for t in p.indices_of(Kind::Tracer) {
            if offset(k, p.id[t]) {
                p.vel[t].z += by * c_s;
            }
        }
        let info = SnapshotInfo {
            time: units.param_time_to_internal(k as f64),
            units,
            gamma: GAMMA,
            softening: 0.3,
        };
        let path = dir.join("snapshots").join(format!("snap_{k:04}.tipsy"));
        snapshot::write(&path, &p, &info).unwrap();
    }
}

/// Tracer 10000 off the flow by `by` c_s from snapshot 2 on; tracer 10010 for m − 1
/// snapshots from snapshot 1, back on the flow, then off again at the last: only the
/// first is flagged, at snapshot m + 1 (its m-th running), with the detection `options`.
fn check_type_ii(dir: &Path, by: f64, options: DetectionOptions) {
    let m = options.m;
    write_run(dir, m + 2, by, |k, id| match id {
        10_000 => k >= 2,
        10_010 => (1..m).contains(&k) || k == m + 1,
        _ => false,
    });
    let (report, _) = analyze_run(dir, options).unwrap();
    let type_ii: Vec<(u64, usize)> = report
        .flags
        .iter()
        .filter(|f| f.kind == ErrorKind::OffFlow)
        .map(|f| (f.id, f.snapshot))
        .collect();
    assert_eq!(type_ii, vec![(10_000, m + 1)], "{report}");
    assert!(
        report.flags.iter().all(|f| f.kind == ErrorKind::OffFlow),
        "{report}"
    );
    let first: Vec<(u8, usize)> = report
        .first
        .iter()
        .map(|f| (f.error_type, f.snapshot))
        .collect();
    assert_eq!(first, vec![(2, m + 1)]);
}

#[test]
fn type_ii_after_m_snapshots_and_not_before() {
    // 3 c_s, the offset, under f = 2.5 (the default f = 5 sits above the SPH
    // noise of a low-resolution disk); and f + 1 under the defaults
    let d = DetectionOptions::default();
    let dir = tempfile::tempdir().unwrap();
    check_type_ii(dir.path(), 3.0, DetectionOptions { f: 2.5, ..d });
    let dir = tempfile::tempdir().unwrap();
    check_type_ii(dir.path(), d.f + 1.0, d);

    let m = d.m;
    let bin = env!("CARGO_BIN_EXE_galmix");
    let out = std::process::Command::new(bin)
        .args(["analyze", "tracers"])
        .arg(dir.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.path().join("tracer_errors.csv")).unwrap();
    assert!(csv
        .lines()
        .nth(1)
        .unwrap()
        .starts_with(&format!("10000,{},", m + 1)));
    std::fs::remove_file(dir.path().join("params.toml")).unwrap();
    let out = std::process::Command::new(bin)
        .args(["analyze", "tracers"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("params.toml: missing"));
}

/// The Evrard tracer sphere run to t = 0.8 at `n_side`, then analysed: the fraction of
/// its tracers ever flagged.
fn evrard_fraction(n_side: u32) -> f64 {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("evrard");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_galmix"))
        .args(["run", "--threads", "2", "--backend", "cpu", "--out"])
        .arg(&run)
        .args(["--set", "initial_conditions.evrard.tracers=true"])
        .args(["--set", "run.t_end=0.8"])
        .args([
            "--set",
            &format!("initial_conditions.evrard.n_side={n_side}"),
        ])
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let (report, _) = analyze_run(&run, DetectionOptions::default()).unwrap();
    println!("{report}");
    let f = report.fraction_flagged();
    println!(
        "Evrard tracer sphere n_side {n_side}: {:.4}% flagged",
        100.0 * f
    );
    f
}

#[test]
fn evrard_tracer_sphere_flags_under_one_percent() {
    assert!(evrard_fraction(12) < 0.01);
}

#[test]
#[ignore = "the full-size sphere (n_side 32, 17,000 tracers) takes minutes"]
fn evrard_tracer_sphere_full_size_flags_under_one_percent() {
    assert!(evrard_fraction(32) < 0.01);
}
