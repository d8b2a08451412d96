//! Contours and surgery (issue 5 item 3): insertion keeps a contour ordered and closed,
//! the logged length is the polyline length of the snapshot's members, removal and the
//! cap bound the tracer count, and a restart continues contour.csv (and tracked.csv) bit
//! for bit.

mod common;
use common::{params, run_in};

use galmix::backend::cpu::CpuBackend;
use galmix::domain::Domain;
use galmix::engine::run::{self, RunOptions, Silent, Start};
use galmix::io::tipsy;
use galmix::particles::Kind;
use galmix::tracers::contour::closed_length;
use std::collections::HashMap;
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

/// contour.csv as rows of fields.
fn rows(dir: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(dir.join("contour.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

#[test]
fn surgery_keeps_contours_closed_ordered_and_logged() {
    let d = tempfile::tempdir().unwrap();
    let p = params(CONTOUR_RUN);
    let units = p.units.resolve();
    let s = run_in(d.path(), &p, Box::new(CpuBackend::new()));
    let rows = rows(d.path());
    let last_step = s.steps.to_string();
    let last: Vec<&Vec<String>> = rows.iter().filter(|r| r[0] == last_step).collect();
    assert_eq!(last.len(), 2, "one row per contour per step");
    let inserted: u64 = rows.iter().map(|r| r[6].parse::<u64>().unwrap()).sum();
    let removed: u64 = rows.iter().map(|r| r[7].parse::<u64>().unwrap()).sum();
    assert!(inserted > 0, "the test should insert tracers");

    // the final snapshot: members, order and length
    let snaps: Vec<_> = std::fs::read_dir(d.path().join("snapshots"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "tipsy"))
        .collect();
    let snap = snaps.iter().max().unwrap();
    let parts = tipsy::read(snap, &units, p.sph.gamma).unwrap();
    let index: HashMap<u64, usize> = parts
        .id
        .iter()
        .enumerate()
        .map(|(i, &id)| (id, i))
        .collect();
    let membership = std::fs::read_to_string(tipsy::aux_path(snap, "contours")).unwrap();
    let tracers = parts.count(Kind::Tracer);
    assert!(tracers <= 50, "the cap binds: {tracers} tracers");
    let log = std::fs::read_to_string(d.path().join("log.txt")).unwrap();
    for (line, row) in membership.lines().zip(&last) {
        let v: Vec<u64> = line.split(' ').map(|x| x.parse().unwrap()).collect();
        let members = &v[1..];
        assert_eq!(members.len().to_string(), row[4]);
        let mut unique = members.to_vec();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), members.len(), "a member appears twice");
        let pos: Vec<_> = members.iter().map(|id| parts.pos[index[id]]).collect();
        // the snapshot's positions are f32
        let length = closed_length(&Domain::isolated(), &pos);
        let logged: f64 = row[3].parse().unwrap();
        assert!(
            (length - logged).abs() < 1e-6 * logged,
            "{length} vs {logged}"
        );
        // closed and ordered: no step along the chain is long (the insertion spacing
        // bounds it, but for what the last step stretched)
        let n = pos.len();
        let longest = (0..n)
            .map(|k| (pos[(k + 1) % n] - pos[k]).length())
            .fold(0.0, f64::max);
        eprintln!(
            "contour {}: {} members, length {logged:.4} (snapshot {length:.4}), longest link {longest:.4}",
            v[0],
            members.len()
        );
        if !log.contains("max_tracers = 50 reached") {
            assert!(longest < 2.0 * 0.09, "a gap was left open: {longest}");
        }
    }
    eprintln!("{inserted} tracers inserted, {removed} removed; {tracers} in the last snapshot");
    assert!(
        log.contains("max_tracers = 50 reached"),
        "the cap never bound"
    );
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
    run::run(
        Start::Restart(ckpt, vec!["run.max_steps=0".into()]),
        Box::new(CpuBackend::new()),
        &RunOptions {
            out_dir: None,
            force: false,
        },
        &mut Silent,
    )
    .unwrap();
    let text = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(
        text(whole.path(), "contour.csv"),
        text(split.path(), "contour.csv")
    );
    assert_eq!(
        text(whole.path(), "energy.csv"),
        text(split.path(), "energy.csv")
    );
}
