//! Contours and surgery: insertion keeps a contour ordered and closed, the logged length
//! is the polyline length of the snapshot's members, the logged counts add up to the
//! members, removal and the cap bound the tracer count, and a restart continues
//! contour.csv, tracked.csv, energy.csv and the snapshots (with their .contours files)
//! byte for byte.

mod common;
use common::{files, params, run_in};

use galmix::backend::cpu::CpuBackend;
use galmix::domain::Domain;
use galmix::io::tipsy;
use galmix::particles::Kind;
use galmix::tracers::contour::{closed_length, index_of_ids};
use std::path::Path;

const CONTOUR_RUN: &[&str] = &[
    "initial_conditions.evrard.n_side=12",
    "run.t_end=0.25",
    "output.snapshot_interval=0.05",
    "output.checkpoint_every=10",
    "contours.selection=\"ring\"",
    "contours.ring_radius=[0.6, 0.35]",
    "contours.ring_members=16",
    "contours.insert_spacing=0.09",
    "contours.max_tracers=50",
    "output.track_ids=[5, 912, 930]",
];

/// The same rings, uncapped, through the collapse to t = 0.8: the outer ring's length
/// halves, so its inserted tracers crowd and some must be removed (8 here).
const COLLAPSE_RUN: &[&str] = &[
    "initial_conditions.evrard.n_side=12",
    "run.t_end=0.8",
    "output.snapshot_interval=0.2",
    "contours.selection=\"ring\"",
    "contours.ring_radius=[0.6, 0.35]",
    "contours.ring_members=16",
    "contours.insert_spacing=0.09",
    "contours.max_tracers=10000",
];
const RING_MEMBERS: usize = 16;
const INSERT_SPACING: f64 = 0.09;

/// contour.csv as rows of fields.
fn rows(dir: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(dir.join("contour.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

/// The snapshots of the run in `dir`, in order.
fn snapshots(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir.join("snapshots"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "tipsy"))
        .collect();
    v.sort();
    v
}

/// The longest link of each contour in the snapshot `snap` (its .contours file's chains).
fn longest_links(snap: &Path, p: &galmix::config::Params) -> Vec<f64> {
    let parts = tipsy::read(snap, &p.units.resolve(), p.sph.gamma).unwrap();
    let index = index_of_ids(&parts);
    let membership = std::fs::read_to_string(tipsy::aux_path(snap, "contours")).unwrap();
    membership
        .lines()
        .map(|line| {
            let pos: Vec<_> = line
                .split(' ')
                .skip(1)
                .map(|x| parts.pos[index[&x.parse::<u64>().unwrap()]])
                .collect();
            let n = pos.len();
            (0..n)
                .map(|k| (pos[(k + 1) % n] - pos[k]).length())
                .fold(0.0, f64::max)
        })
        .collect()
}

/// What the last snapshot and contour.csv say of a run's contours.
struct Outcome {
    inserted: u64,
    removed: u64,
    tracers: usize,
    /// The smallest azimuth turn of a link, in the chain's direction [rad] (< 0: a member
    /// behind its predecessor).
    smallest_turn: f64,
    log: String,
}

/// Checks the run in `dir` against its last snapshot: per contour the logged member count
/// and length are the snapshot's, no member appears twice, the chain winds once around
/// the z axis (ring members were picked by azimuth and insertion puts a tracer between
/// its neighbours), and the members are the
/// ring's plus the inserted less the removed tracers (contour.csv's counts); the
/// snapshot's tracers are the inserted less the removed.
fn check_run(dir: &Path, p: &galmix::config::Params, steps: u64) -> Outcome {
    let units = p.units.resolve();
    let rows = rows(dir);
    let last_step = steps.to_string();
    let last: Vec<&Vec<String>> = rows.iter().filter(|r| r[0] == last_step).collect();
    assert_eq!(last.len(), 2, "one row per contour per step");
    let count = |c: &str, col: usize| -> u64 {
        rows.iter()
            .filter(|r| r[2] == c)
            .map(|r| r[col].parse::<u64>().unwrap())
            .sum()
    };
    let snaps = snapshots(dir);
    let snap = snaps.last().unwrap();
    let parts = tipsy::read(snap, &units, p.sph.gamma).unwrap();
    let index = index_of_ids(&parts);
    let membership = std::fs::read_to_string(tipsy::aux_path(snap, "contours")).unwrap();
    assert_eq!(membership.lines().count(), last.len());
    let mut out = Outcome {
        inserted: 0,
        removed: 0,
        tracers: parts.count(Kind::Tracer),
        smallest_turn: f64::INFINITY,
        log: std::fs::read_to_string(dir.join("log.txt")).unwrap(),
    };
    for (line, row) in membership.lines().zip(&last) {
        let v: Vec<u64> = line.split(' ').map(|x| x.parse().unwrap()).collect();
        assert_eq!(v[0].to_string(), row[2], "contour order");
        let members = &v[1..];
        assert_eq!(members.len().to_string(), row[4]);
        let mut unique = members.to_vec();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), members.len(), "a member appears twice");
        let (inserted, removed) = (count(&row[2], 6), count(&row[2], 7));
        assert_eq!(
            members.len() as u64,
            RING_MEMBERS as u64 + inserted - removed,
            "contour {}: members are not the ring's + inserted - removed",
            v[0]
        );
        let tracers = members
            .iter()
            .filter(|id| parts.kind[index[id]] == Kind::Tracer)
            .count();
        assert_eq!(tracers.to_string(), row[5]);
        assert_eq!(tracers as u64, inserted - removed, "contour {}", v[0]);
        out.inserted += inserted;
        out.removed += removed;
        let pos: Vec<_> = members.iter().map(|id| parts.pos[index[id]]).collect();
        // the snapshot's positions are f32
        let length = closed_length(&Domain::isolated(), &pos);
        let logged: f64 = row[3].parse().unwrap();
        assert!(
            (length - logged).abs() < 1e-6 * logged,
            "{length} vs {logged}"
        );
        // one loop: the links' azimuth turns (each within half a turn) add up to one turn
        let n = pos.len();
        let turn = |k: usize| {
            let (a, b) = (pos[k], pos[(k + 1) % n]);
            let d = b.y.atan2(b.x) - a.y.atan2(a.x);
            d - std::f64::consts::TAU * (d / std::f64::consts::TAU).round()
        };
        let turns: Vec<f64> = (0..n).map(turn).collect();
        let winding = turns.iter().sum::<f64>() / std::f64::consts::TAU;
        let forward = turns
            .iter()
            .map(|t| t * winding.signum())
            .fold(f64::INFINITY, f64::min);
        out.smallest_turn = out.smallest_turn.min(forward);
        assert!(
            (winding.abs() - 1.0).abs() < 1e-9,
            "contour {} winds {winding} times",
            v[0]
        );
        eprintln!(
            "contour {}: {} members ({inserted} inserted, {removed} removed), length {logged:.4} \
             (snapshot {length:.4})",
            v[0],
            members.len()
        );
    }
    assert_eq!(
        out.tracers as u64,
        out.inserted - out.removed,
        "the snapshot's tracers are not the inserted less the removed"
    );
    out
}

/// Runs `overrides` on the CPU and checks it (`check_run`).
fn surgery_run(overrides: &[&str]) -> (tempfile::TempDir, galmix::config::Params, Outcome) {
    let d = tempfile::tempdir().unwrap();
    let p = params(overrides);
    let s = run_in(d.path(), &p, Box::new(CpuBackend::new()));
    let o = check_run(d.path(), &p, s.steps);
    eprintln!(
        "{} tracers inserted, {} removed; {} in the last snapshot; smallest azimuth turn {:.3}",
        o.inserted, o.removed, o.tracers, o.smallest_turn
    );
    (d, p, o)
}

/// With the cap binding (50 tracers): the chains stay in azimuth order (the rings barely
/// move by t = 0.25) and their counts add up, insertion stops at the cap, and nothing is
/// removed (no inserted tracer comes within remove_spacing of both its neighbours).
#[test]
fn surgery_keeps_contours_ordered_and_logged_under_the_cap() {
    let (_d, _, o) = surgery_run(CONTOUR_RUN);
    assert!(
        o.log.contains("max_tracers = 50 reached"),
        "the cap never bound"
    );
    assert!(o.smallest_turn > 0.0, "a member is out of azimuth order");
    assert_eq!((o.inserted, o.removed, o.tracers), (50, 0, 50));
}

/// Uncapped through the collapse: every gap is closed (in each snapshot after the first,
/// no link is longer than the insertion spacing after that step's surgery, but for f32
/// rounding), and the crowded tracers of the shrinking outer ring are removed. (The
/// lattice's gas members drift in azimuth by up to a fifth of a link here, so azimuth
/// order is checked only under the cap.)
#[test]
fn surgery_keeps_contours_closed_and_removes_crowded_tracers() {
    let (d, p, o) = surgery_run(COLLAPSE_RUN);
    assert!(!o.log.contains("reached"), "the cap bound");
    let snaps = snapshots(d.path());
    assert!(snaps.len() >= 4);
    for snap in &snaps[1..] {
        let longest = longest_links(snap, &p);
        eprintln!("{}: longest links {longest:.4?}", snap.display());
        for (c, &l) in longest.iter().enumerate() {
            assert!(
                l <= INSERT_SPACING * (1.0 + 1e-6),
                "{}, contour {c}: a gap was left open: {l}",
                snap.display()
            );
        }
    }
    assert!(o.removed > 0, "no crowded tracer was removed");
}

#[test]
fn restart_continues_contour_csv_bit_for_bit() {
    let whole = tempfile::tempdir().unwrap();
    let split = tempfile::tempdir().unwrap();
    run_in(
        whole.path(),
        &params(CONTOUR_RUN),
        Box::new(CpuBackend::new()),
    );
    let mut stop = CONTOUR_RUN.to_vec();
    stop.push("run.max_steps=15");
    run_in(split.path(), &params(&stop), Box::new(CpuBackend::new()));
    let ckpt = split.path().join("checkpoints/ckpt_00000010.bin");
    common::restart(&ckpt, &["run.max_steps=0"]);
    for f in ["contour.csv", "tracked.csv", "energy.csv"] {
        let (a, b) = (
            std::fs::read(whole.path().join(f)).unwrap(),
            std::fs::read(split.path().join(f)).unwrap(),
        );
        assert!(a.len() > 200, "{f} holds {} bytes", a.len());
        assert!(a == b, "{f} differs after the restart");
    }
    // the snapshots with their .contours, .iord and kind files
    let (a, b) = (
        files(whole.path(), "snapshots"),
        files(split.path(), "snapshots"),
    );
    assert!(a
        .iter()
        .any(|(f, _)| f.to_string_lossy().ends_with(".contours")));
    assert_eq!(a.len(), b.len(), "snapshot file count");
    for ((fa, ca), (fb, cb)) in a.iter().zip(&b) {
        assert_eq!(fa, fb);
        assert!(ca == cb, "{} differs after the restart", fa.display());
    }
    eprintln!(
        "contour.csv, tracked.csv, energy.csv and {} snapshot files identical",
        a.len()
    );
}

/// `contours.at_cap = "end"`: the run ends at the step where the cap first binds, with
/// that step's snapshot and checkpoint, contour.csv the uncapped-ending run's up to it,
/// and the manifest saying so; a sweep's row so ended counts as done.
#[test]
fn a_run_can_end_where_the_cap_first_binds() {
    let (going_on, _, o) = surgery_run(CONTOUR_RUN);
    let line = o
        .log
        .lines()
        .find(|l| l.contains("max_tracers = 50 reached"));
    let step = |l: &str| -> u64 { l["step ".len()..l.find(':').unwrap()].parse().unwrap() };
    let capped_at = step(line.expect("the cap never bound"));

    let d = tempfile::tempdir().unwrap();
    let mut overrides = CONTOUR_RUN.to_vec();
    overrides.push("contours.at_cap=\"end\"");
    let p = params(&overrides);
    let s = run_in(d.path(), &p, Box::new(CpuBackend::new()));
    let log = std::fs::read_to_string(d.path().join("log.txt")).unwrap();
    assert!(
        log.contains(&format!(
            "step {capped_at}: contours.max_tracers = 50 reached; the run ends here"
        )),
        "no end at step {capped_at}:\n{log}"
    );
    assert!(
        s.ended_at_cap && s.time < 0.25 * (1.0 - 1e-9),
        "ran on to t = {}",
        s.time
    );
    let ended: Vec<_> = rows(d.path());
    assert_eq!(ended.last().unwrap()[0], capped_at.to_string());
    assert_eq!(ended[..], rows(going_on.path())[..ended.len()]);
    let manifest = std::fs::read_to_string(d.path().join("manifest.json")).unwrap();
    assert!(manifest.contains("\"ended_at_cap\": true"), "{manifest}");
    let checkpoint = format!("ckpt_{capped_at:08}.bin");
    assert!(d.path().join("checkpoints").join(&checkpoint).is_file());
    match galmix::batch::inspect(d.path(), &p) {
        galmix::batch::RowState::Done(f) => assert_eq!(f.step, capped_at),
        other => panic!("a row ended at the cap is {other:?}"),
    }
}
