//! `[initial_conditions.perturb]` (src/ic/perturb.rs) and `galmix perturb`:
//! - the perturbation moves exactly the one particle, by fraction × the local spacing along
//!   the direction, and adds the kick along it; every other particle is untouched;
//! - direction "none", or fraction 0 with kick 0, leaves the initial conditions bit-identical;
//! - `id_among = "gas"` counts the gas particles;
//! - bad keys end in an error naming the key;
//! - the ensemble's rows are thesis Table 5.3's for Model 63 and apply as `--set` overrides;
//! - `galmix perturb` writes each member's TIPSY file and ensemble.toml.

mod common;

use galmix::config::{Params, PerturbDirection as Direction};
use galmix::ic::perturb::{self, EnsembleFile, EnsembleSpec, IdAmong};
use galmix::particles::Particles;
use glam::DVec3;
use std::path::Path;

const MODEL63: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/params/model63.toml");

/// Model 63 with a few hundred particles per component in its static halo, and `extra`.
fn small(extra: &[&str]) -> Params {
    let mut o: Vec<String> = [
        "initial_conditions.disk.halo=\"static\"",
        "initial_conditions.disk.n_gas=400",
        "initial_conditions.disk.n_star=300",
        "contours.selection=\"none\"",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    o.extend(extra.iter().map(|s| s.to_string()));
    Params::from_file(Path::new(MODEL63), &o).unwrap()
}

/// A particle's ID, kind, mass, position, velocity and u, as bits.
type Bits = (u64, u8, u64, [u64; 3], [u64; 3], u64);

/// Every field the generators set, bit for bit.
fn bits(p: &Particles) -> Vec<Bits> {
    (0..p.len())
        .map(|i| {
            (
                p.id[i],
                p.kind[i] as u8,
                p.mass[i].to_bits(),
                p.pos[i].to_array().map(f64::to_bits),
                p.vel[i].to_array().map(f64::to_bits),
                p.u[i].to_bits(),
            )
        })
        .collect()
}

#[test]
fn one_particle_moves_by_the_fraction_of_the_spacing_and_is_kicked() {
    let base = galmix::ic::build(&small(&[])).unwrap();
    let id = 123u64;
    let index = base.id.iter().position(|&i| i == id).unwrap();
    let spacing = perturb::local_spacing(&base, index).unwrap();
    // a sane spacing for 400 gas particles in a disk of h = 1.9 kpc: between 0.05 and 2 kpc
    assert!(spacing > 0.05 && spacing < 2.0, "spacing {spacing} kpc");
    for (d, unit) in [("+x", DVec3::X), ("-y", -DVec3::Y), ("+z", DVec3::Z)] {
        let p = galmix::ic::build(&small(&[
            &format!("initial_conditions.perturb.id={id}"),
            &format!("initial_conditions.perturb.direction=\"{d}\""),
            "initial_conditions.perturb.fraction=0.5",
            "initial_conditions.perturb.kick=3.0",
        ]))
        .unwrap();
        let (a, b) = (bits(&base), bits(&p));
        let changed: Vec<usize> = (0..a.len()).filter(|&i| a[i] != b[i]).collect();
        assert_eq!(changed, vec![index], "{d}: only particle {id} changes");
        let moved = p.pos[index] - base.pos[index];
        assert!(
            (moved - 0.5 * spacing * unit).length() < 1e-12,
            "{d}: moved {moved}"
        );
        let kicked = p.vel[index] - base.vel[index];
        assert!(
            (kicked - 3.0 * unit).length() < 1e-12,
            "{d}: kicked {kicked}"
        );
    }
}

#[test]
fn no_move_leaves_the_initial_conditions_bit_identical() {
    let base = bits(&galmix::ic::build(&small(&[])).unwrap());
    for extra in [
        &["initial_conditions.perturb.id=7"][..],
        &[
            "initial_conditions.perturb.id=7",
            "initial_conditions.perturb.direction=\"none\"",
            "initial_conditions.perturb.kick=5.0",
        ],
        &[
            "initial_conditions.perturb.id=7",
            "initial_conditions.perturb.direction=\"-z\"",
            "initial_conditions.perturb.fraction=0",
        ],
    ] {
        let p = galmix::ic::build(&small(extra)).unwrap();
        assert!(bits(&p) == base, "{extra:?} changed the particles");
    }
    // and the disk's reported build (what a run starts from) says nothing moved
    let built = galmix::ic::build_reported(&small(&[])).unwrap();
    assert!(built.moved.is_none() && built.disk.is_some());
    assert!(bits(&built.particles) == base);
}

#[test]
fn id_among_gas_counts_the_gas_in_id_order() {
    // an Evrard sphere is all gas; a disk numbers its gas first: both give the ID itself
    let p = small(&[
        "initial_conditions.perturb.id=42",
        "initial_conditions.perturb.id_among=\"gas\"",
        "initial_conditions.perturb.direction=\"+y\"",
    ]);
    let built = galmix::ic::build_reported(&p).unwrap();
    let m = built.moved.unwrap();
    assert_eq!((m.id, m.kind), (42, galmix::Kind::Gas));
    let e = galmix::ic::build(&small(&[
        "initial_conditions.perturb.id=400",
        "initial_conditions.perturb.id_among=\"gas\"",
        "initial_conditions.perturb.direction=\"+y\"",
    ]))
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("initial_conditions.perturb.id") && e.contains("400 gas"),
        "{e}"
    );
}

#[test]
fn bad_keys_are_named() {
    for (set, key) in [
        ("initial_conditions.perturb.direction=\"+w\"", "direction"),
        (
            "initial_conditions.perturb.fraction=-0.5",
            "initial_conditions.perturb.fraction",
        ),
        (
            "initial_conditions.perturb.kick=nan",
            "initial_conditions.perturb.kick",
        ),
        (
            "initial_conditions.perturb.idd=3",
            "initial_conditions.perturb.idd",
        ),
        ("initial_conditions.perturb.id_among=\"stars\"", "id_among"),
    ] {
        let e = Params::from_file(Path::new(MODEL63), &[set.to_string()])
            .unwrap_err()
            .to_string();
        assert!(e.contains(key), "{set}: {e}");
    }
    // a direction without a particle to move
    let e = Params::from_file(
        Path::new(MODEL63),
        &["initial_conditions.perturb.direction=\"+x\"".to_string()],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("initial_conditions.perturb.direction"), "{e}");
    // an ID no particle has
    let e = galmix::ic::build(&small(&[
        "initial_conditions.perturb.id=999999",
        "initial_conditions.perturb.direction=\"+x\"",
    ]))
    .unwrap_err()
    .to_string();
    assert!(e.contains("initial_conditions.perturb.id = 999999"), "{e}");
}

#[test]
fn ensemble_rows_are_table_5_3_and_apply_as_overrides() {
    let spec = EnsembleSpec {
        id: 3128,
        id_among: IdAmong::All,
        fraction: 0.75,
        kick: 0.0,
        directions: Direction::ALL.to_vec(),
        thesis_names: true,
    };
    let rows = perturb::ensemble_rows(&spec);
    let names: Vec<&str> = rows.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(
        names,
        ["0630", "0631", "0632", "0633", "0634", "0635", "0636"]
    );
    let expected = ["none", "+x", "-x", "+y", "-y", "+z", "-z"];
    for (row, d) in rows.iter().zip(expected) {
        let p = Params::from_file(Path::new(MODEL63), &row.set).unwrap();
        let q = &p.initial_conditions.perturb;
        assert_eq!(q.direction.as_str(), d, "{}", row.name);
        if d != "none" {
            assert_eq!((q.id, q.fraction), (Some(3128), 0.75), "{}", row.name);
        }
        // the run's params.toml records it, and reads back to the same
        let back = Params::from_toml_str(&p.to_toml_string(), "params.toml", &[]).unwrap();
        assert_eq!(&back.initial_conditions.perturb, q);
    }
    let plain = perturb::ensemble_rows(&EnsembleSpec {
        thesis_names: false,
        directions: vec![Direction::PlusX, Direction::MinusZ],
        kick: 2.0,
        ..spec
    });
    let names: Vec<&str> = plain.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(names, ["control", "px", "mz"]);
    assert!(plain[2]
        .set
        .contains(&"initial_conditions.perturb.kick=2".to_string()));
}

#[test]
fn galmix_perturb_writes_the_members_and_the_ensemble() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ens");
    let sets = [
        "initial_conditions.disk.halo=\"static\"",
        "initial_conditions.disk.n_gas=400",
        "initial_conditions.disk.n_star=300",
    ];
    let mut args = vec!["perturb", MODEL63];
    for s in &sets {
        args.extend(["--set", s]);
    }
    let out_s = out.to_str().unwrap();
    args.extend(["--id", "10", "--directions", "+x,-z", "--out", out_s]);
    let run = common::galmix(dir.path(), &args);
    assert!(run.status.success());
    let text = std::fs::read_to_string(out.join("ensemble.toml")).unwrap();
    let file: EnsembleFile = toml::from_str(&text).unwrap();
    assert_eq!(file.base, MODEL63);
    assert_eq!(file.set, sets.map(String::from).to_vec());
    let names: Vec<&str> = file.row.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(names, ["0630", "0631", "0636"]);
    let p = small(&[]);
    let units = p.units.resolve();
    let read = |n: &str| {
        galmix::io::tipsy::read(&out.join(format!("{n}.tipsy")), &units, p.sph.gamma).unwrap()
    };
    let (c, v) = (read("0630"), read("0636"));
    let moved: Vec<usize> = (0..c.len()).filter(|&i| c.pos[i] != v.pos[i]).collect();
    let index = c.id.iter().position(|&i| i == 10).unwrap();
    assert_eq!(moved, vec![index]);
    let dz = v.pos[index].z - c.pos[index].z;
    let expected = 0.75 * perturb::local_spacing(&galmix::ic::build(&p).unwrap(), index).unwrap();
    assert!(
        (dz + expected).abs() < 1e-5,
        "moved {dz}, expected -{expected}"
    );
    let bad = common::galmix(
        dir.path(),
        &[
            "perturb",
            MODEL63,
            "--id",
            "1",
            "--directions",
            "+x,+q",
            "--out",
            out_s,
        ],
    );
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("+q"));
}
