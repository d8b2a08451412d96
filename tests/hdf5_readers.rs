//! HDF5 interoperability with the field's readers and initial conditions:
//! - swiftsimio (with its units), yt (`yt.load` and a density projection) and pynbody
//!   (`s.gas['rho']`) open a galmix HDF5 snapshot and see the positions, masses, IDs and
//!   densities of the TIPSY snapshot of the same particles (tests/python/check_hdf5.py);
//! - an Evrard sphere written by h5py in the layout of SWIFT's makeIC.py
//!   (tests/python/make_swift_ic.py) runs in galmix, and its t = 0.8 profile is the
//!   TIPSY-started run's, bin by bin, within what `compare evrard` resolves.
//!
//! Where python3, h5py, swiftsimio, yt or pynbody is missing these are skipped (the test
//! passes with a "SKIPPED: ..." line), unless GALMIX_REQUIRE_HDF5_READERS is on, as .ci/run
//! sets it, when they fail. GALMIX_TEST_PYTHON names another interpreter.

mod common;

use common::galmix;
use galmix::analysis::profiles::{EvrardComparison, Reference};
use galmix::config::Params;
use galmix::io::contour_membership::Membership;
use galmix::io::snapshot::{self, RunContext, SnapshotInfo};
use galmix::io::tipsy;
use galmix::{Kind, Particles};
use glam::DVec3;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

const REQUIRE: &str = "GALMIX_REQUIRE_HDF5_READERS";

fn python() -> String {
    std::env::var("GALMIX_TEST_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// Skip for `reason`, or fail where GALMIX_REQUIRE_HDF5_READERS asks for the readers.
fn skip(reason: &str) {
    if common::switch_on(REQUIRE) {
        panic!("{REQUIRE} is on but the HDF5 reader check cannot run: {reason}");
    }
    eprintln!("SKIPPED: HDF5 reader check: {reason}");
}

/// Run tests/python/`script` with `args`: true when it ran and passed, false when it was
/// skipped (no Python, or a reader missing); a failure panics with its output.
fn run_script(script: &str, args: &[String]) -> bool {
    let path: PathBuf = [env!("CARGO_MANIFEST_DIR"), "tests", "python", script]
        .iter()
        .collect();
    let python = python();
    let out = match Command::new(&python).arg(&path).args(args).output() {
        Ok(out) => out,
        Err(e) => {
            skip(&format!("cannot run `{python}`: {e}"));
            return false;
        }
    };
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    match out.status.code() {
        Some(0) => {
            eprintln!("{}", text.trim_end());
            true
        }
        Some(3) => {
            let reason = text
                .lines()
                .find(|l| l.starts_with("readers unavailable"))
                .unwrap_or("readers unavailable");
            skip(reason);
            false
        }
        _ => panic!(
            "{python} {} {args:?} failed ({}):\n{text}",
            path.display(),
            out.status
        ),
    }
}

/// Every kind, with IDs out of order, densities and velocities that tell particles apart.
fn particles(params: &Params) -> Particles {
    let gas = galmix::ic::build(params).unwrap();
    let mut p = Particles::default();
    for i in 0..gas.len() {
        let x = gas.pos[i];
        let kind = [
            Kind::Gas,
            Kind::Gas,
            Kind::Gas,
            Kind::Tracer,
            Kind::Dark,
            Kind::Star,
        ][i % 6];
        let u = if matches!(kind, Kind::Gas | Kind::Tracer) {
            gas.u[i]
        } else {
            0.0
        };
        let id = 5000 + (i as u64 * 7919) % 4093;
        p.push(
            id,
            kind,
            gas.mass[i] * (1.0 + 0.1 * (i % 3) as f64),
            x,
            DVec3::new(-x.y, x.x, 0.2),
            u,
        );
        p.density[i] = 0.5 / (0.05 + x.length());
        p.h[i] = 0.05 + 0.1 * x.length();
    }
    p
}

#[test]
fn swiftsimio_yt_and_pynbody_read_what_tipsy_holds() {
    let params = Params::evrard_default(&["initial_conditions.evrard.n_side=10".into()]).unwrap();
    let p = particles(&params);
    // one level down, so that pynbody finds no .param file for the TIPSY snapshot
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    std::fs::create_dir(&dir).unwrap();
    let info = SnapshotInfo {
        time: 0.5,
        units: params.units.resolve(),
        gamma: params.sph.gamma,
        softening: params.gravity.softening,
    };
    let tipsy_path = dir.join("snap_0001.tipsy");
    tipsy::write(&tipsy_path, &p, &info).unwrap();
    let h5 = dir.join("snap_0001.hdf5");
    let tracers = p.indices_of(Kind::Tracer);
    let contours = [Membership {
        id: 0,
        members: tracers[..6].iter().map(|&i| p.id[i]).collect(),
    }];
    let run = RunContext {
        params: &params,
        contours: &contours,
    };
    snapshot::write_run(&h5, &p, &info, &run).unwrap();
    run_script(
        "check_hdf5.py",
        &[
            h5.display().to_string(),
            tipsy_path.display().to_string(),
            params.units.length_kpc.to_string(),
            params.units.mass_msun.to_string(),
        ],
    );
}

/// `id x y z vx vy vz m u h rho` of each gas particle, h and rho as makeIC.py sets them.
fn dump(p: &Particles) -> String {
    let n = p.len() as f64;
    let mut s = String::new();
    for i in 0..p.len() {
        let (x, v) = (p.pos[i], p.vel[i]);
        let h = 2.0 / n.cbrt();
        let rho = 1.0 / (2.0 * std::f64::consts::PI * x.length());
        writeln!(
            s,
            "{} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e}",
            p.id[i], x.x, x.y, x.z, v.x, v.y, v.z, p.mass[i], p.u[i], h, rho
        )
        .unwrap();
    }
    s
}

/// A run from initial conditions `file` to t = 0.8 in `dir/out`; its last snapshot.
fn run_from(dir: &Path, out: &str, file: &Path) -> PathBuf {
    let file = format!("initial_conditions.file={}", file.display());
    let args = [
        "run",
        "--out",
        out,
        "--threads",
        "1",
        "--set",
        "initial_conditions.generator=file",
        "--set",
        &file,
        "--set",
        "run.t_end=0.8",
        "--set",
        "output.snapshot_interval=0.8",
        "--set",
        "output.checkpoint_every=0",
    ];
    let o = galmix(dir, &args);
    assert!(o.status.success(), "run from {file} failed");
    dir.join(out).join("snapshots/snap_0001.tipsy")
}

#[test]
fn evrard_from_swift_initial_conditions_runs_as_from_tipsy() {
    let params = Params::evrard_default(&["initial_conditions.evrard.n_side=12".into()]).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let ic_tipsy = d.join("evrard_ic.tipsy");
    let p = galmix::ic::build(&params).unwrap();
    let info = SnapshotInfo {
        time: 0.0,
        units: params.units.resolve(),
        gamma: params.sph.gamma,
        softening: params.gravity.softening,
    };
    tipsy::write(&ic_tipsy, &p, &info).unwrap();
    // the particles as the TIPSY file has them (f32), for both starts
    let from_tipsy = tipsy::read(&ic_tipsy, &info.units, info.gamma).unwrap();
    let listing = d.join("evrard_particles.txt");
    std::fs::write(&listing, dump(&from_tipsy)).unwrap();
    let ic_h5 = d.join("evrard.hdf5");
    let args = [listing.display().to_string(), ic_h5.display().to_string()];
    if !run_script("make_swift_ic.py", &args) {
        return;
    }
    let a = run_from(d, "from_tipsy", &ic_tipsy);
    let b = run_from(d, "from_hdf5", &ic_h5);
    let reference = Reference::parse(
        include_str!("../assets/reference/evrard_exact_t0.8.txt"),
        Path::new("assets/reference/evrard_exact_t0.8.txt"),
    )
    .unwrap();
    let profile = |snap: &Path| {
        let s = snapshot::read(snap, &info.units, info.gamma).unwrap();
        assert!(
            (s.time - 0.8).abs() < 1e-9,
            "{}: t = {}",
            snap.display(),
            s.time
        );
        EvrardComparison::new(&s.particles, &reference, 20).unwrap()
    };
    let (pa, pb) = (profile(&a), profile(&b));
    eprintln!("from TIPSY:\n{pa}from HDF5:\n{pb}");
    assert_eq!(pa.bins.len(), pb.bins.len());
    // bin by bin: the two runs started from the same particles (the HDF5 file in makeIC's
    // frame, 50 R off-centre and in float32) agree far inside `compare evrard`'s resolution
    // of the reference (mean |dlog10 rho| 0.10 and |dv_r| 0.33 over 0.2 < r < 0.7 at this size)
    for (x, y) in pa.bins.iter().zip(&pb.bins) {
        assert_eq!(x.count, y.count, "r = {}", x.radius);
        assert!(
            (x.radius - y.radius).abs() < 1e-4,
            "{} {}",
            x.radius,
            y.radius
        );
        assert!(
            (x.log_density - y.log_density).abs() < 2e-3,
            "r = {}",
            x.radius
        );
        assert!((x.v_r - y.v_r).abs() < 2e-3, "r = {}", x.radius);
    }
    for (x, y) in pa.ranges.iter().zip(&pb.ranges) {
        assert!(
            (x.2 - y.2).abs() < 1e-3 && (x.3 - y.3).abs() < 1e-3,
            "{x:?} {y:?}"
        );
    }
}
