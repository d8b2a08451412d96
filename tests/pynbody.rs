//! TIPSY interoperability: pynbody (the reader most analyses of Gasoline/ChaNGa output use)
//! must see the positions, velocities, masses and `.iord` IDs the writer meant, and a
//! truncated snapshot must be refused with an error naming the file.
//!
//! The pynbody check runs `tests/python/check_tipsy.py`. When python3 or pynbody is
//! missing it is skipped (the test passes, with a "SKIPPED: ..." line on stderr), unless
//! GALMIX_REQUIRE_PYNBODY is on (set, and not "0"), as .ci/run sets it, when it fails. Set GALMIX_TEST_PYTHON
//! to use another interpreter.

mod common;

use galmix::config::Params;
use galmix::io::tipsy::{self, SnapshotInfo};
use galmix::{Kind, Particles};
use glam::DVec3;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

fn params() -> Params {
    Params::evrard_default(&["initial_conditions.evrard.n_side=12".into()]).unwrap()
}

fn info(params: &Params) -> SnapshotInfo {
    SnapshotInfo {
        time: 0.25,
        units: params.units.resolve(),
        gamma: params.sph.gamma,
        softening: params.gravity.softening,
    }
}

/// An Evrard sphere with rotation and expansion, IDs that are neither sequential nor in
/// storage order, and a few tracer, dark and star particles mixed into the storage order,
/// so that the writer has to reorder (gas, tracers, dark, stars) for the file.
fn snapshot_particles(params: &Params) -> Particles {
    let gas = galmix::ic::build(params).unwrap();
    let n = gas.len();
    assert!(n > 100, "{n} Evrard particles");
    let extra = [Kind::Star, Kind::Dark, Kind::Tracer];
    let mut p = Particles::default();
    let mut next = 0u64;
    let mut id = || {
        // Distinct while fewer than 4093 particles (prime modulus, 7919 not a multiple).
        next += 1;
        1000 + 7 * ((next * 7919) % 4093)
    };
    for i in 0..n {
        let x = gas.pos[i];
        let v = DVec3::new(-x.y, x.x, 0.0) * 0.7 + x * 0.3 + DVec3::new(0.01, -0.02, 0.05);
        p.push(id(), Kind::Gas, gas.mass[i], x, v, gas.u[i]);
        if i % 97 == 5 {
            let kind = extra[(i / 97) % extra.len()];
            let u = if kind == Kind::Tracer { gas.u[i] } else { 0.0 };
            p.push(id(), kind, 0.5 * gas.mass[i], x * 1.1, -v, u);
        }
    }
    for kind in [Kind::Gas, Kind::Tracer, Kind::Dark, Kind::Star] {
        assert!(p.count(kind) > 0, "no {kind:?} particles");
    }
    let mut ids = p.id.clone();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), p.len(), "IDs must be unique");
    p
}

/// `family id mass x y z vx vy vz` per particle in file order, from the f64 state.
fn expected_dump(p: &Particles) -> String {
    let mut s = String::from("# family id mass x y z vx vy vz (file order)\n");
    for i in tipsy::file_order(p) {
        let family = match p.kind[i] {
            Kind::Gas | Kind::Tracer => "gas",
            Kind::Dark => "dm",
            Kind::Star => "star",
        };
        let (x, v) = (p.pos[i], p.vel[i]);
        writeln!(
            s,
            "{family} {} {:e} {:e} {:e} {:e} {:e} {:e} {:e}",
            p.id[i], p.mass[i], x.x, x.y, x.z, v.x, v.y, v.z
        )
        .unwrap();
    }
    s
}

fn python() -> String {
    std::env::var("GALMIX_TEST_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// Skip the pynbody check for `reason`, or fail where GALMIX_REQUIRE_PYNBODY asks for it.
fn skip(reason: &str) {
    if common::switch_on("GALMIX_REQUIRE_PYNBODY") {
        panic!("GALMIX_REQUIRE_PYNBODY is on but the pynbody check cannot run: {reason}");
    }
    eprintln!("SKIPPED: pynbody check: {reason}");
}

#[test]
fn pynbody_reads_what_the_writer_wrote() {
    let params = params();
    let p = snapshot_particles(&params);
    // The snapshot sits one level down so that pynbody's search for a `.param` file (the
    // snapshot's folder and its parent) finds nothing and leaves the raw file units.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    std::fs::create_dir(&dir).unwrap();
    let snap = dir.join("snap_0000.tipsy");
    tipsy::write(&snap, &p, &info(&params)).unwrap();
    let expected = tmp.path().join("expected.txt");
    std::fs::write(&expected, expected_dump(&p)).unwrap();

    let script: PathBuf = [
        env!("CARGO_MANIFEST_DIR"),
        "tests",
        "python",
        "check_tipsy.py",
    ]
    .iter()
    .collect();
    let python = python();
    let out = match Command::new(&python)
        .arg(&script)
        .arg(&snap)
        .arg(&expected)
        .output()
    {
        Ok(out) => out,
        Err(e) => return skip(&format!("cannot run `{python}`: {e}")),
    };
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    match out.status.code() {
        Some(0) => eprintln!("{}", text.trim_end()),
        Some(3) => {
            let reason = text
                .lines()
                .find(|l| l.starts_with("pynbody unavailable"))
                .unwrap_or("pynbody unavailable");
            skip(reason);
        }
        _ => panic!(
            "{} {} {} {} failed ({}):\n{text}",
            python,
            script.display(),
            snap.display(),
            expected.display(),
            out.status
        ),
    }
}

#[test]
fn truncated_tipsy_file_is_an_error_naming_it() {
    let params = params();
    let p = snapshot_particles(&params);
    let tmp = tempfile::tempdir().unwrap();
    let snap = tmp.path().join("cut.tipsy");
    tipsy::write(&snap, &p, &info(&params)).unwrap();
    let units = params.units.resolve();

    // The intact file reads back, IDs and all.
    let back = tipsy::read(&snap, &units, params.sph.gamma).unwrap();
    assert_eq!(back.len(), p.len());
    let want: Vec<u64> = tipsy::file_order(&p).iter().map(|&i| p.id[i]).collect();
    assert_eq!(back.id, want);

    let len = std::fs::metadata(&snap).unwrap().len();
    let file = std::fs::OpenOptions::new().write(true).open(&snap).unwrap();
    file.set_len(len - 5).unwrap();
    drop(file);
    let err = tipsy::read(&snap, &units, params.sph.gamma)
        .map(|q| q.len())
        .expect_err("a truncated TIPSY file must not read");
    let msg = err.to_string();
    assert!(msg.contains("truncated"), "{msg}");
    assert!(
        contains_path(&msg, &snap),
        "{msg} (path {})",
        snap.display()
    );
}

fn contains_path(msg: &str, path: &Path) -> bool {
    msg.contains(&path.display().to_string())
}
