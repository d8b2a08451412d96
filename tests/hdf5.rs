//! HDF5 snapshots in SWIFT's layout, without Python: what the writer stores reads back
//! exactly (f64, every kind, IDs, contours, the time; the isolated run's shift taken off),
//! units convert between unit systems, the format is told from the content, a run writes
//! `output.format`'s snapshots and the analyses read them, `galmix convert` goes both ways,
//! and bad files (a missing group or dataset, a wrong shape, a truncated file, not HDF5 at
//! all) are errors naming the file and the dataset. The readers' side is tests/hdf5_readers.rs.

mod common;

use common::galmix;
use galmix::config::Params;
use galmix::io::contour_membership::{self, Membership};
use galmix::io::hdf5::{reader, writer};
use galmix::io::snapshot::{self, Format, RunContext, SnapshotInfo};
use galmix::{Kind, Particles};
use glam::DVec3;
use hdf5_pure::{AttrValue, FileBuilder};
use std::path::Path;

fn params(overrides: &[&str]) -> Params {
    let mut o = vec!["initial_conditions.evrard.n_side=8".to_string()];
    o.extend(overrides.iter().map(|s| s.to_string()));
    Params::evrard_default(&o).unwrap()
}

fn info(params: &Params) -> SnapshotInfo {
    SnapshotInfo {
        time: 0.375,
        units: params.units.resolve(),
        gamma: params.sph.gamma,
        softening: params.gravity.softening,
    }
}

/// An Evrard sphere with every kind mixed into the storage order and every stored field
/// set to something that tells particles apart.
fn particles(params: &Params) -> Particles {
    let gas = galmix::ic::build(params).unwrap();
    let mut p = Particles::default();
    for i in 0..gas.len() {
        let x = gas.pos[i];
        let v = DVec3::new(-x.y, x.x, 0.1 * x.z);
        let kind = [Kind::Gas, Kind::Gas, Kind::Tracer, Kind::Dark, Kind::Star][i % 5];
        let u = if matches!(kind, Kind::Gas | Kind::Tracer) {
            gas.u[i] * (1.0 + 0.01 * i as f64)
        } else {
            0.0
        };
        p.push(1000 + 3 * i as u64, kind, gas.mass[i], x, v, u);
        p.density[i] = 1.0 + x.length();
        p.h[i] = 0.1 + 0.001 * i as f64;
        p.potential[i] = -1.0 / (0.1 + x.length());
    }
    p
}

fn contours(p: &Particles) -> Vec<Membership> {
    let tracers = p.indices_of(Kind::Tracer);
    vec![Membership {
        id: 2,
        members: vec![p.id[0], p.id[tracers[0]], p.id[1], p.id[tracers[1]]],
    }]
}

fn write(path: &Path, p: &Particles, params: &Params, contours: &[Membership]) {
    let run = RunContext { params, contours };
    snapshot::write_run(path, p, &info(params), &run).unwrap();
}

/// Particle `id`'s index in `p`.
fn by_id(p: &Particles, id: u64) -> usize {
    p.id.iter().position(|&i| i == id).unwrap()
}

#[test]
fn what_is_written_reads_back_exactly() {
    let params = params(&[]);
    let p = particles(&params);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("snap.hdf5");
    let c = contours(&p);
    write(&path, &p, &params, &c);
    assert_eq!(Format::of_path(&path), Format::Hdf5);
    let units = params.units.resolve();
    let back = snapshot::read(&path, &units, params.sph.gamma).unwrap();
    assert_eq!(back.time, 0.375);
    assert_eq!(snapshot::read_time(&path).unwrap(), 0.375);
    let q = &back.particles;
    assert_eq!(q.len(), p.len());
    for kind in [Kind::Gas, Kind::Tracer, Kind::Dark, Kind::Star] {
        assert!(p.count(kind) > 0);
        assert_eq!(q.count(kind), p.count(kind), "{kind:?}");
    }
    for j in 0..q.len() {
        let i = by_id(&p, q.id[j]);
        assert_eq!(q.kind[j], p.kind[i]);
        // the shift into the box and back costs at most a rounding of the box's size
        assert!((q.pos[j] - p.pos[i]).abs().max_element() < 1e-15, "{j}");
        assert_eq!(q.vel[j], p.vel[i]);
        assert_eq!(q.mass[j], p.mass[i]);
        assert_eq!(q.potential[j], p.potential[i]);
        if matches!(p.kind[i], Kind::Gas | Kind::Tracer) {
            assert_eq!(
                (q.u[j], q.h[j], q.density[j]),
                (p.u[i], p.h[i], p.density[i])
            );
        }
    }
    // the contours are in the file itself, and beside it
    assert_eq!(reader::read_contours(&path).unwrap(), c);
    assert_eq!(contour_membership::read(&path).unwrap(), c);
}

/// A snapshot written in astro units (kpc, M_sun, km/s) reads into a natural-unit run
/// (100 kpc, 1e12 M_sun, G = 1) converted by the Units group.
#[test]
fn units_convert_between_unit_systems() {
    let natural = params(&[]);
    let astro = params(&["units.system=astro"]);
    let p = particles(&astro);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("astro.hdf5");
    write(&path, &p, &astro, &[]);
    let nat = natural.units.resolve();
    let back = snapshot::read(&path, &nat, natural.sph.gamma).unwrap();
    let q = &back.particles;
    let rel = |a: f64, b: f64| ((a - b) / b).abs();
    for j in 0..q.len() {
        let i = by_id(&p, q.id[j]);
        assert!(rel(q.pos[j].x * 100.0, p.pos[i].x) < 1e-12 || p.pos[i].x.abs() < 1e-12);
        assert!(rel(q.mass[j] * 1e12, p.mass[i]) < 1e-12);
        if p.vel[i].x.abs() > 1e-6 {
            assert!(rel(q.vel[j].x * nat.velocity_kms, p.vel[i].x) < 1e-9);
        }
        if p.u[i] > 0.0 {
            let t_astro = astro.units.resolve().temperature_k(p.u[i], astro.sph.gamma);
            let t_nat = nat.temperature_k(q.u[j], natural.sph.gamma);
            assert!(rel(t_nat, t_astro) < 1e-9, "{t_nat} {t_astro}");
        }
    }
    assert!(
        rel(
            back.time * nat.time_myr,
            0.375 * astro.units.resolve().time_myr
        ) < 1e-6
    );
}

/// The content decides: an HDF5 file named .dat is HDF5, a TIPSY file named .hdf5 is
/// refused as not HDF5.
#[test]
fn the_format_is_told_from_the_content() {
    let params = params(&[]);
    let p = particles(&params);
    let dir = tempfile::tempdir().unwrap();
    let h5 = dir.path().join("snap.hdf5");
    write(&h5, &p, &params, &[]);
    let dat = dir.path().join("snap.dat");
    std::fs::copy(&h5, &dat).unwrap();
    assert_eq!(Format::of_path(&dat), Format::Hdf5);
    let units = params.units.resolve();
    assert_eq!(
        snapshot::read(&dat, &units, 1.5).unwrap().particles.len(),
        p.len()
    );
    let tipsy = dir.path().join("t.tipsy");
    galmix::io::tipsy::write(&tipsy, &p, &info(&params)).unwrap();
    assert_eq!(Format::of_path(&tipsy), Format::Tipsy);
    let fake = dir.path().join("fake.hdf5");
    std::fs::copy(&tipsy, &fake).unwrap();
    let err = snapshot::read(&fake, &units, 1.5).unwrap_err().to_string();
    assert!(
        err.contains("not an HDF5 file") && err.contains("fake.hdf5"),
        "{err}"
    );
}

/// A file `build` fills, written to `dir/name`.
fn file_with(dir: &Path, name: &str, build: impl FnOnce(&mut FileBuilder)) -> std::path::PathBuf {
    let mut b = FileBuilder::new();
    build(&mut b);
    let path = dir.join(name);
    std::fs::write(&path, b.finish().unwrap()).unwrap();
    path
}

fn header(b: &mut FileBuilder, counts: [i64; 6]) {
    let mut h = b.create_group("Header");
    h.set_attr("NumPart_ThisFile", AttrValue::I64Array(counts.to_vec()));
    h.set_attr("Time", AttrValue::F64(0.0));
    b.add_group(h.finish());
}

fn gas(b: &mut FileBuilder, n: usize, coord_cols: u64) {
    let mut g = b.create_group("PartType0");
    g.create_dataset("Coordinates")
        .with_f64_data(&vec![0.5; n * coord_cols as usize])
        .with_shape(&[n as u64, coord_cols]);
    g.create_dataset("Velocities")
        .with_f32_data(&vec![0.0; 3 * n])
        .with_shape(&[n as u64, 3]);
    g.create_dataset("ParticleIDs")
        .with_u64_data(&(0..n as u64).collect::<Vec<_>>());
    g.create_dataset("Masses").with_f32_data(&vec![1.0; n]);
    b.add_group(g.finish());
}

/// Each bad file is refused with an error naming the file and what in it is wrong.
#[test]
fn bad_hdf5_names_the_file_and_the_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let units = params(&[]).units.resolve();
    let err = |path: &Path| {
        let e = snapshot::read(path, &units, 5.0 / 3.0)
            .map(|s| s.particles.len())
            .expect_err("a bad file must not read")
            .to_string();
        assert!(e.contains(&path.display().to_string()), "{e}");
        e
    };
    let no_header = file_with(d, "no_header.hdf5", |b| gas(b, 4, 3));
    assert!(err(&no_header).contains("Header: no such group"));
    let missing_group = file_with(d, "missing.hdf5", |b| {
        header(b, [4, 7, 0, 0, 0, 0]);
        gas(b, 4, 3);
    });
    assert!(err(&missing_group).contains("PartType1: no such group"));
    let wrong_shape = file_with(d, "shape.hdf5", |b| {
        header(b, [4, 0, 0, 0, 0, 0]);
        gas(b, 4, 2);
    });
    let e = err(&wrong_shape);
    assert!(
        e.contains("PartType0/Coordinates: shape [4, 2], expected [4, 3]"),
        "{e}"
    );
    let no_velocities = file_with(d, "novel.hdf5", |b| {
        header(b, [2, 0, 0, 0, 0, 0]);
        let mut g = b.create_group("PartType0");
        g.create_dataset("Coordinates")
            .with_f64_data(&[0.0; 6])
            .with_shape(&[2, 3]);
        b.add_group(g.finish());
    });
    assert!(err(&no_velocities).contains("PartType0/Velocities: no such dataset"));
    let count = file_with(d, "count.hdf5", |b| {
        header(b, [5, 0, 0, 0, 0, 0]);
        gas(b, 4, 3);
    });
    assert!(err(&count).contains("4 rows, but Header/NumPart_ThisFile[0] = 5"));

    // a real snapshot cut short: every cut either fails to open (naming the file) or
    // fails at the dataset whose data it cut (naming it)
    let params = params(&[]);
    let good = d.join("good.hdf5");
    write(&good, &particles(&params), &params, &[]);
    let bytes = std::fs::read(&good).unwrap();
    let mut named_a_dataset = false;
    for frac in [0.3, 0.5, 0.7, 0.9, 0.99] {
        let cut = d.join(format!("cut_{frac}.hdf5"));
        std::fs::write(&cut, &bytes[..(bytes.len() as f64 * frac) as usize]).unwrap();
        let e = err(&cut);
        named_a_dataset |= e.contains("PartType");
        eprintln!("{frac}: {e}");
    }
    assert!(named_a_dataset, "no truncation was reported at a dataset");
}

fn ok(dir: &Path, args: &[&str]) -> String {
    let out = galmix(dir, args);
    assert!(out.status.success(), "galmix {args:?} failed");
    String::from_utf8(out.stdout).unwrap()
}

/// `output.format = "hdf5"` writes only HDF5 snapshots, which the analyses find and read;
/// `both` writes the two side by side; `convert` takes TIPSY to HDF5 and back to the same
/// bytes.
#[test]
fn runs_write_the_format_asked_and_convert_goes_both_ways() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let small = [
        "--set",
        "initial_conditions.evrard.n_side=8",
        "--set",
        "run.t_end=0.02",
        "--set",
        "output.snapshot_interval=0.02",
    ];
    let mut args = vec!["run", "--out", "h5", "--set", "output.format=hdf5"];
    args.extend(small);
    ok(d, &args);
    let snaps: Vec<String> = std::fs::read_dir(d.join("h5/snapshots"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(snaps.iter().all(|s| s.ends_with(".hdf5")), "{snaps:?}");
    assert_eq!(snaps.len(), 2, "{snaps:?}");
    let found = snapshot::run_snapshots(&d.join("h5")).unwrap();
    assert!(found[1].ends_with("snap_0001.hdf5"));
    let text = ok(
        d,
        &[
            "compare",
            "evrard",
            "h5/snapshots/snap_0001.hdf5",
            "--bins",
            "10",
        ],
    );
    assert!(text.contains("mean |dlog10 rho|"));
    let params_text = std::fs::read_to_string(d.join("h5/params.toml")).unwrap();
    assert!(params_text.contains("format = \"hdf5\""));

    let mut args = vec!["run", "--out", "both", "--set", "output.format=both"];
    args.extend(small);
    ok(d, &args);
    for ext in ["tipsy", "hdf5"] {
        assert!(d.join(format!("both/snapshots/snap_0001.{ext}")).is_file());
    }
    // the default leaves the key out of params.toml (the parameters' hash of older runs)
    let mut args = vec!["run", "--out", "tipsy"];
    args.extend(small);
    ok(d, &args);
    let default_text = std::fs::read_to_string(d.join("tipsy/params.toml")).unwrap();
    assert!(!default_text.contains("format"));

    let tipsy = "both/snapshots/snap_0001.tipsy";
    ok(d, &["convert", tipsy, "--to", "hdf5", "-o", "c.hdf5"]);
    ok(d, &["convert", "c.hdf5", "--to", "tipsy", "-o", "c.tipsy"]);
    assert_eq!(
        std::fs::read(d.join(tipsy)).unwrap(),
        std::fs::read(d.join("c.tipsy")).unwrap(),
        "TIPSY -> HDF5 -> TIPSY changed the file"
    );
    // the run's own HDF5 snapshot holds what its TIPSY one does, to TIPSY's f32
    let params = Params::from_file(&d.join("both/params.toml"), &[]).unwrap();
    let units = params.units.resolve();
    let a = snapshot::read(&d.join(tipsy), &units, params.sph.gamma).unwrap();
    let b = snapshot::read(
        &d.join("both/snapshots/snap_0001.hdf5"),
        &units,
        params.sph.gamma,
    )
    .unwrap();
    assert_eq!(a.particles.id, b.particles.id);
    for i in 0..a.particles.len() {
        let dx = (a.particles.pos[i] - b.particles.pos[i])
            .abs()
            .max_element();
        let drho = (a.particles.density[i] / b.particles.density[i] - 1.0).abs();
        assert!(dx < 1e-6 && drho < 1e-6, "{i}: {dx} {drho}");
    }
    let out = galmix(d, &["convert", "c.hdf5", "--to", "tipsy", "-o", "c.hdf5"]);
    assert_eq!(out.status.code(), Some(1));
}

/// The unit attributes follow the run's units: a writer of the wrong unit would give every
/// SWIFT reader wrong numbers, so the Units group is checked against kpc and M_sun here.
#[test]
fn the_units_group_is_the_runs_units_in_cgs() {
    let params = params(&[]);
    let bytes = writer::build(&particles(&params), &info(&params), None).unwrap();
    let f = hdf5_pure::File::from_bytes(bytes).unwrap();
    let u = f.group("Units").unwrap().attrs().unwrap();
    let get = |k: &str| u[k].as_f64().unwrap();
    let kpc = 3.085_677_581e21;
    assert!((get("Unit length in cgs (U_L)") / (100.0 * kpc) - 1.0).abs() < 1e-9);
    assert!((get("Unit mass in cgs (U_M)") / 1.988_41e45 - 1.0).abs() < 1e-5);
    let v = get("Unit length in cgs (U_L)") / get("Unit time in cgs (U_t)");
    let v_kms = params.units.resolve().velocity_kms;
    assert!((v / (v_kms * 1e5) - 1.0).abs() < 1e-12);
    let h = f.group("Header").unwrap().attrs().unwrap();
    assert_eq!(h["Code"].as_str(), Some("SWIFT"));
    let code = f.group("Code").unwrap().attrs().unwrap();
    assert_eq!(code["Code"].as_str(), Some("galmix"));
}

/// GADGET-4 initial conditions: no Units group (the units in `Parameters`, as GADGET-4's
/// snapshots carry them), GADGET's dataset names, the dark matter's mass in the MassTable
/// and PartType3 as more collisionless particles; read into an astro run (kpc, M_sun,
/// km/s) from GADGET's kpc, 1e10 M_sun, km/s.
#[test]
fn gadget_initial_conditions_read_with_their_units() {
    let dir = tempfile::tempdir().unwrap();
    let path = file_with(dir.path(), "gadget_ic.hdf5", |b| {
        let mut h = b.create_group("Header");
        h.set_attr(
            "NumPart_ThisFile",
            AttrValue::U32Array(vec![2, 3, 0, 1, 0, 0]),
        );
        h.set_attr("NumPart_Total", AttrValue::U32Array(vec![2, 3, 0, 1, 0, 0]));
        h.set_attr(
            "MassTable",
            AttrValue::F64Array(vec![0.0, 0.5, 0.0, 0.25, 0.0, 0.0]),
        );
        h.set_attr("Time", AttrValue::F64(0.0));
        h.set_attr("NumFilesPerSnapshot", AttrValue::I32(1));
        b.add_group(h.finish());
        let mut q = b.create_group("Parameters");
        q.set_attr("UnitLength_in_cm", AttrValue::F64(3.085_678e21));
        q.set_attr("UnitMass_in_g", AttrValue::F64(1.988_41e43));
        q.set_attr("UnitVelocity_in_cm_per_s", AttrValue::F64(1e5));
        b.add_group(q.finish());
        let mut g = b.create_group("PartType0");
        g.create_dataset("Coordinates")
            .with_f32_data(&[1.0, 2.0, 3.0, -1.0, -2.0, -3.0])
            .with_shape(&[2, 3]);
        g.create_dataset("Velocities")
            .with_f32_data(&[10.0, 0.0, 0.0, 0.0, -10.0, 0.0])
            .with_shape(&[2, 3]);
        g.create_dataset("ParticleIDs").with_u32_data(&[1, 2]);
        g.create_dataset("Masses").with_f32_data(&[0.01, 0.02]);
        g.create_dataset("InternalEnergy")
            .with_f32_data(&[100.0, 200.0]);
        g.create_dataset("SmoothingLength")
            .with_f32_data(&[0.5, 0.5]);
        b.add_group(g.finish());
        for (t, n) in [(1, 3), (3, 1)] {
            let mut g = b.create_group(&format!("PartType{t}"));
            g.create_dataset("Coordinates")
                .with_f64_data(&vec![5.0; 3 * n])
                .with_shape(&[n as u64, 3]);
            g.create_dataset("Velocities")
                .with_f64_data(&vec![0.0; 3 * n])
                .with_shape(&[n as u64, 3]);
            let ids: Vec<u64> = (0..n as u64).map(|i| 10 * t as u64 + i).collect();
            g.create_dataset("ParticleIDs").with_u64_data(&ids);
            b.add_group(g.finish());
        }
    });
    let astro = params(&["units.system=astro"]);
    let s = snapshot::read(&path, &astro.units.resolve(), astro.sph.gamma).unwrap();
    let p = &s.particles;
    assert_eq!(p.len(), 6);
    assert_eq!(p.count(Kind::Gas), 2);
    assert_eq!(p.count(Kind::Dark), 4);
    let close = |a: f64, b: f64| ((a - b) / b).abs() < 1e-5;
    let gas = by_id(p, 1);
    assert!(close(p.pos[gas].z, 3.0) && close(p.vel[gas].x, 10.0));
    assert!(close(p.mass[gas], 0.01e10) && close(p.u[gas], 100.0) && close(p.h[gas], 0.5));
    assert!(close(p.mass[by_id(p, 10)], 0.5e10));
    assert!(close(p.mass[by_id(p, 30)], 0.25e10));
}
