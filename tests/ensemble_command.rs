//! `galmix ensemble`: the control and its variants run as one resumable sweep (tiny
//! Evrard spheres), the variants' initial conditions differ from the control's in the
//! one particle moved, a second invocation runs nothing again, and a bad `--perturb`
//! is refused naming the key before any member runs.

mod common;

use common::{galmix, text};
use std::path::Path;

fn evrard() -> String {
    format!("{}/params/evrard.toml", env!("CARGO_MANIFEST_DIR"))
}

const TINY: [&str; 8] = [
    "--set",
    "initial_conditions.evrard.n_side=8",
    "--set",
    "run.t_end=0.1",
    "--set",
    "output.snapshot_interval=0.05",
    "--set",
    "output.checkpoint_every=5",
];

fn ensemble(dir: &Path, perturb: &str) -> std::process::Output {
    let base = evrard();
    let mut args = vec!["ensemble", base.as_str(), "--perturb", perturb];
    args.extend(TINY);
    args.extend([
        "--jobs", "2", "--from", "0", "--r200", "1", "--v200", "1", "--out", "ens",
    ]);
    galmix(dir, &args)
}

/// The positions of a member's snapshot 0, in ID order.
fn first_positions(dir: &Path, member: &str) -> Vec<glam::DVec3> {
    let params = galmix::config::Params::evrard_default(&[]).unwrap();
    let path = dir
        .join("ens")
        .join(member)
        .join("snapshots/snap_0000.tipsy");
    let s = galmix::io::snapshot::read(&path, &params.units.resolve(), params.sph.gamma).unwrap();
    let mut by_id: Vec<(u64, glam::DVec3)> = s
        .particles
        .id
        .iter()
        .copied()
        .zip(s.particles.pos.iter().copied())
        .collect();
    by_id.sort_by_key(|p| p.0);
    by_id.into_iter().map(|p| p.1).collect()
}

#[test]
fn the_control_and_two_variants_run_once_and_differ_only_where_moved() {
    let tmp = tempfile::tempdir().unwrap();
    let out = ensemble(tmp.path(), "id=5,fraction=0.75,directions=+x,-x");
    let log = text(&out);
    assert!(out.status.success(), "{log}");
    assert!(log.contains("Table 5.4"), "no measurement printed:\n{log}");
    assert!(
        !log.contains("identical to the control"),
        "a variant measured identical to the control:\n{log}"
    );
    let csv = std::fs::read_to_string(tmp.path().join("ens/summary.csv")).unwrap();
    for member in ["control", "px", "mx"] {
        assert!(
            csv.lines()
                .any(|l| l.starts_with(&format!("{member},done,"))),
            "{member} not done:\n{csv}"
        );
    }
    let control = first_positions(tmp.path(), "control");
    for (member, sign) in [("px", 1.0), ("mx", -1.0)] {
        let variant = first_positions(tmp.path(), member);
        let moved: Vec<usize> = (0..control.len())
            .filter(|&i| control[i] != variant[i])
            .collect();
        assert_eq!(moved.len(), 1, "{member}: particles {moved:?} moved");
        let d = variant[moved[0]] - control[moved[0]];
        assert!(
            d.x * sign > 0.0 && d.y == 0.0 && d.z == 0.0,
            "{member}: moved by {d}"
        );
    }
    let again = ensemble(tmp.path(), "id=5,fraction=0.75,directions=+x,-x");
    assert!(again.status.success(), "{}", text(&again));
    let stamp = |m: &str| {
        std::fs::metadata(
            tmp.path()
                .join("ens")
                .join(m)
                .join("snapshots/snap_0002.tipsy"),
        )
        .unwrap()
        .modified()
        .unwrap()
    };
    let before = stamp("px");
    let third = ensemble(tmp.path(), "id=5,fraction=0.75,directions=+x,-x");
    assert!(third.status.success());
    assert_eq!(stamp("px"), before, "a finished member ran again");
}

#[test]
fn a_bad_perturbation_is_refused_before_anything_runs() {
    let tmp = tempfile::tempdir().unwrap();
    for (spec, named) in [
        ("id=5,speed=2", "speed"),
        ("fraction=0.5", "id=N is required"),
        ("id=5,directions=+x,+w", "+w"),
        ("id=5,fraction=-1", "fraction"),
    ] {
        let out = ensemble(tmp.path(), spec);
        let log = text(&out);
        assert!(!out.status.success(), "{spec} was accepted");
        assert!(log.contains(named), "{spec}: {log}");
        assert!(!tmp.path().join("ens").exists(), "{spec} left a directory");
    }
}
