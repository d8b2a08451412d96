//! `galmix analyze ensemble` (src/analysis/ensemble.rs):
//! - determinism as a measurement tool: a small Model 63 disk in its static halo, run twice,
//!   gives d(t) = 0 exactly at every output, and so does a variant with fraction 0; a
//!   variant with fraction 0.75 gives d > 0 at every output, and its run log says which
//!   particle moved;
//! - a known answer for the fit: synthetic members whose gas differs from the control's by
//!   ε e^{λt} (positions and velocities, with 3% noise), λ = 0.01 Myr^-1: λ recovered
//!   within 2% and its 2σ covering it, on snapshots matched by time, not by index;
//! - bad input is named.

mod common;

use galmix::backend::cpu::CpuBackend;
use galmix::config::Params;
use galmix::io::snapshot::{Format, SnapshotInfo};
use galmix::particles::{Kind, Particles};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

const MODEL63: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/params/model63.toml");
const LAMBDA: f64 = 0.01;

/// `galmix analyze ensemble DIR ARGS --json`, as JSON (and whether it succeeded).
fn analyze(dir: &Path, args: &[&str]) -> serde_json::Value {
    let json = dir.join("ensemble.json");
    let mut all = vec!["analyze", "ensemble", dir.to_str().unwrap()];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--json", json.to_str().unwrap()]);
    let out = common::galmix(dir, &all);
    assert!(out.status.success(), "{all:?}");
    serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap()
}

fn member<'a>(report: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    report["members"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"] == name)
        .unwrap_or_else(|| panic!("no member {name}"))
}

fn small(extra: &[&str]) -> Params {
    let mut o: Vec<String> = [
        "initial_conditions.disk.halo=\"static\"",
        "initial_conditions.disk.n_gas=300",
        "initial_conditions.disk.n_star=300",
        "contours.selection=\"none\"",
        "run.t_end=4",
        "output.snapshot_interval=1",
        "output.checkpoint_every=0",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    o.extend(extra.iter().map(|s| s.to_string()));
    Params::from_file(Path::new(MODEL63), &o).unwrap()
}

#[test]
fn reruns_and_a_zero_move_are_identical_and_a_move_is_not() {
    let dir = tempfile::tempdir().unwrap();
    let moved = |f: &str| {
        small(&[
            "initial_conditions.perturb.id=100",
            "initial_conditions.perturb.direction=\"+x\"",
            &format!("initial_conditions.perturb.fraction={f}"),
        ])
    };
    for (name, p) in [
        ("a_control", small(&[])),
        ("b_rerun", small(&[])),
        ("c_zero", moved("0")),
        ("d_moved", moved("0.75")),
    ] {
        common::run_in(&dir.path().join(name), &p, Box::new(CpuBackend::new()));
    }
    let log = std::fs::read_to_string(dir.path().join("d_moved/log.txt")).unwrap();
    assert!(log.contains("perturbation: particle 100 (Gas"), "{log}");
    let report = analyze(dir.path(), &["--from", "0"]);
    assert_eq!(report["control"], "a_control");
    for name in ["b_rerun", "c_zero"] {
        let m = member(&report, name);
        let d = m["series"]["d"].as_array().unwrap();
        assert_eq!(d.len(), 5, "{name}: outputs at 0, 1, 2, 3, 4 Myr");
        assert!(
            d.iter().all(|x| x.as_f64() == Some(0.0)),
            "{name}: d = {d:?}"
        );
        assert_eq!(m["phase_space"]["separation"], "identical", "{name}");
        assert_eq!(m["position"]["separation"], "identical", "{name}");
    }
    let m = member(&report, "d_moved");
    let d = m["series"]["d"].as_array().unwrap();
    assert_eq!(d.len(), 5);
    assert!(d.iter().all(|x| x.as_f64().unwrap() > 0.0), "d = {d:?}");
    assert_eq!(m["phase_space"]["separation"], "measured");
}

/// A disk of `n` gas particles (and a star, which the distance ignores) at `t_myr`: the
/// control's positions on circles, velocities of a flat rotation curve, and a member's
/// offset from them by ε e^{λt} (1 + noise) in random directions.
fn disk(n: usize, t_myr: f64, offset: Option<&mut ChaCha8Rng>) -> Particles {
    let mut base = ChaCha8Rng::seed_from_u64(5);
    let mut offset = offset;
    let mut p = Particles::default();
    let factor = offset.as_mut().map_or(0.0, |r| {
        1e-3 * (LAMBDA * t_myr).exp() * (1.0 + 0.03 * r.gen_range(-1.0..1.0))
    });
    for i in 0..n {
        let (r, phi): (f64, f64) = (
            base.gen_range(1.0..8.0),
            base.gen_range(0.0..std::f64::consts::TAU),
        );
        let (s, c) = phi.sin_cos();
        let mut pos = DVec3::new(r * c, r * s, base.gen_range(-0.1..0.1));
        let mut vel = DVec3::new(-200.0 * s, 200.0 * c, 0.0);
        let dir = DVec3::new(base.gen_range(-1.0..1.0), base.gen_range(-1.0..1.0), 0.5).normalize();
        pos += factor * dir;
        vel += 0.5 * factor * dir;
        p.push(i as u64, Kind::Gas, 1e5, pos, vel, 1.0);
    }
    p.push(
        n as u64,
        Kind::Star,
        1e5,
        DVec3::new(0.1, 0.0, 0.0),
        DVec3::ZERO,
        0.0,
    );
    p
}

/// A run directory: params.toml and snapshots at `times` [Myr].
fn write_run(dir: &Path, params: &Params, times: &[f64], mut offset: Option<ChaCha8Rng>) {
    std::fs::create_dir_all(dir.join("snapshots")).unwrap();
    std::fs::write(dir.join("params.toml"), params.to_toml_string()).unwrap();
    let units = params.units.resolve();
    for (k, &t) in times.iter().enumerate() {
        let p = disk(400, t, offset.as_mut());
        let info = SnapshotInfo {
            time: units.param_time_to_internal(t),
            units,
            gamma: params.sph.gamma,
            softening: 0.3,
        };
        let path = dir.join(format!("snapshots/snap_{k:04}.tipsy"));
        Format::default().write(&path, &p, &info).unwrap();
    }
}

#[test]
fn a_planted_exponent_is_recovered() {
    let dir = tempfile::tempdir().unwrap();
    let params = Params::from_file(Path::new(MODEL63), &[]).unwrap();
    let every: Vec<f64> = (0..=20).map(|k| 25.0 * k as f64).collect();
    write_run(&dir.path().join("0630"), &params, &every, None);
    // the members' snapshot indices do not line up with the control's: one lacks t = 0
    // and 100 Myr, the other has an extra output at 12.5 Myr
    let sparse: Vec<f64> = every
        .iter()
        .copied()
        .filter(|&t| t != 0.0 && t != 100.0)
        .collect();
    let mut extra = every.clone();
    extra.insert(1, 12.5);
    let moved = Params::from_file(
        Path::new(MODEL63),
        &[
            "initial_conditions.perturb.id=1".into(),
            "initial_conditions.perturb.direction=\"+x\"".into(),
        ],
    )
    .unwrap();
    write_run(
        &dir.path().join("0631"),
        &moved,
        &sparse,
        Some(ChaCha8Rng::seed_from_u64(1)),
    );
    write_run(
        &dir.path().join("0632"),
        &moved,
        &extra,
        Some(ChaCha8Rng::seed_from_u64(2)),
    );
    let prefix = dir.path().join("fig");
    let report = analyze(dir.path(), &["-o", prefix.to_str().unwrap()]);
    assert_eq!(report["control"], "0630");
    for (name, points) in [("0631", 19), ("0632", 21)] {
        let m = member(&report, name);
        assert_eq!(
            m["series"]["time"].as_array().unwrap().len(),
            points,
            "{name}"
        );
        assert_eq!(m["gas"], 400);
        // each point is the member's snapshot at the control's time: d is the planted
        // n ε e^{λt} (1/r200 + 0.5/V200) within its 3% noise at every t
        let norms = &report["norms"];
        let per =
            1.0 / norms["r200_kpc"].as_f64().unwrap() + 0.5 / norms["v200_kms"].as_f64().unwrap();
        let series = &m["series"];
        for (t, d) in series["time"]
            .as_array()
            .unwrap()
            .iter()
            .zip(series["d"].as_array().unwrap())
        {
            let (t, d) = (t.as_f64().unwrap(), d.as_f64().unwrap());
            let planted = 400.0 * 1e-3 * (LAMBDA * t).exp() * per;
            assert!(
                (d / planted - 1.0).abs() < 0.035,
                "{name}: d({t}) = {d}, planted {planted}"
            );
        }
        for which in ["phase_space", "position"] {
            let fit = &m[which]["fit"];
            assert_eq!(fit["outcome"], "growth", "{name} {which}: {fit}");
            let (l, s) = (
                fit["lambda"].as_f64().unwrap(),
                fit["sigma_lambda"].as_f64().unwrap(),
            );
            eprintln!(
                "{name} {which}: λ = {l:.5} ± {:.5} (2σ), {} points",
                2.0 * s,
                fit["points"]
            );
            assert!((l / LAMBDA - 1.0).abs() < 0.02, "{name} {which}: λ = {l}");
            assert!(
                (l - LAMBDA).abs() <= 2.0 * s,
                "{name} {which}: λ = {l} ± {s}"
            );
            assert_eq!(fit["from"].as_f64(), Some(200.0));
        }
    }
    for n in ["5.3", "5.5", "5.6"] {
        let png = dir.path().join(format!("fig-fig{n}.png"));
        assert!(
            std::fs::metadata(&png).unwrap().len() > 1000,
            "{}",
            png.display()
        );
    }
    // the control named, a name that is not a member, and the norms given by half
    let given = analyze(
        dir.path(),
        &["--r200", "300", "--v200", "180", "--control", "0630"],
    );
    assert_eq!(given["norms"]["r200_kpc"].as_f64(), Some(300.0));
    let bad = common::galmix(
        dir.path(),
        &[
            "analyze",
            "ensemble",
            dir.path().to_str().unwrap(),
            "--control",
            "0639",
        ],
    );
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--control 0639"));
    let half = common::galmix(
        dir.path(),
        &[
            "analyze",
            "ensemble",
            dir.path().to_str().unwrap(),
            "--r200",
            "300",
        ],
    );
    assert!(!half.status.success());
}
