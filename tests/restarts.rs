//! Run directories that cannot lose or mix runs: `--force` over an older run, restarts
//! from older checkpoints, from checkpoints outside a run or of another run, with
//! overrides, and over damaged logs; the manifest listing exactly the run's files.

mod common;

use common::params;
use galmix::backend::cpu::CpuBackend;
use galmix::config::Params;
use galmix::engine::manifest::Manifest;
use galmix::engine::run::{self, RunOptions, Silent, Start};
use std::path::{Path, PathBuf};

const SMALL: &[&str] = &[
    "initial_conditions.evrard.n_side=8",
    "run.t_end=0.3",
    "output.snapshot_interval=0.05",
    "output.checkpoint_every=2",
];

fn with(extra: &[&str]) -> Params {
    let mut o = SMALL.to_vec();
    o.extend_from_slice(extra);
    params(&o)
}

fn fresh(dir: &Path, p: Params, force: bool) -> galmix::Result<run::Summary> {
    run::run(
        Start::Fresh(Box::new(p)),
        Box::new(CpuBackend::new()),
        &RunOptions {
            out_dir: Some(dir.to_path_buf()),
            force,
        },
        &mut Silent,
    )
}

fn restart(ckpt: &Path, overrides: &[&str], out: Option<&Path>) -> galmix::Result<run::Summary> {
    run::run(
        Start::Restart(
            ckpt.to_path_buf(),
            overrides.iter().map(|s| s.to_string()).collect(),
        ),
        Box::new(CpuBackend::new()),
        &RunOptions {
            out_dir: out.map(Path::to_path_buf),
            force: false,
        },
        &mut Silent,
    )
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|r| {
            r.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn rows(dir: &Path) -> Vec<(u64, f64, String)> {
    std::fs::read_to_string(dir.join("energy.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().unwrap(), f[2].parse().unwrap(), l.to_string())
        })
        .collect()
}

fn log(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("log.txt")).unwrap()
}

/// `--force` over an older, longer run moves that run aside whole: the new run's directory
/// holds only its own snapshots and checkpoints, and the old run is intact beside it.
#[test]
fn force_moves_the_older_run_aside_whole() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("R");
    fresh(&root, with(&[]), false).unwrap();
    let old_snaps = names(&root.join("snapshots"));
    let old_rows = rows(&root);
    let err = fresh(&root, with(&["run.t_end=0.05"]), false).unwrap_err();
    assert!(err.to_string().contains("--force"), "{err}");
    fresh(&root, with(&["run.t_end=0.05"]), true).unwrap();
    let aside = tmp.path().join("R.replaced-1");
    assert_eq!(names(&aside.join("snapshots")), old_snaps);
    assert_eq!(rows(&aside), old_rows);
    let new_snaps = names(&root.join("snapshots"));
    assert!(new_snaps.len() < old_snaps.len(), "{new_snaps:?}");
    let last = rows(&root).last().unwrap().0;
    for c in names(&root.join("checkpoints")) {
        let step: u64 = c[5..13].parse().unwrap();
        assert!(
            step <= last,
            "checkpoint {c} of another run beside rows to step {last}"
        );
    }
    assert!(log(&root).contains("moved to"), "{}", log(&root));
}

/// Overrides on restart take effect from the first resumed step.
#[test]
fn restart_overrides_set_the_first_resumed_step() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("R");
    fresh(&root, with(&["run.max_steps=6"]), false).unwrap();
    let ckpt = root.join("checkpoints/ckpt_00000006.bin");
    let stored_dt = rows(&root)[6].1;
    let dt_max = stored_dt / 10.0;
    restart(
        &ckpt,
        &["run.max_steps=8", &format!("timestep.dt_max={dt_max:e}")],
        None,
    )
    .unwrap();
    let r = rows(&root);
    assert_eq!(r[7].0, 7);
    assert!(
        r[7].1 <= dt_max * (1.0 + 1e-12),
        "first resumed dt {} > {dt_max}",
        r[7].1
    );
}

/// A restart from an older checkpoint moves the abandoned trajectory's later checkpoints,
/// snapshots and rows to abandoned/STEP/, keeps the checkpoint it started from, and leaves
/// energy.csv with one row per step up to the new end.
#[test]
fn restart_from_an_older_checkpoint_sets_the_abandoned_trajectory_aside() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("R");
    fresh(&root, with(&["run.max_steps=10"]), false).unwrap();
    assert_eq!(
        names(&root.join("checkpoints")),
        ["ckpt_00000008.bin", "ckpt_00000010.bin"]
    );
    let ckpt = root.join("checkpoints/ckpt_00000008.bin");
    restart(&ckpt, &["run.max_steps=9"], None).unwrap();
    let abandoned = root.join("abandoned/00000008");
    assert_eq!(names(&abandoned.join("checkpoints")), ["ckpt_00000010.bin"]);
    assert!(ckpt.exists(), "the checkpoint restarted from was pruned");
    assert_eq!(
        names(&root.join("checkpoints")),
        ["ckpt_00000008.bin", "ckpt_00000009.bin"]
    );
    let steps: Vec<u64> = rows(&root).iter().map(|r| r.0).collect();
    assert_eq!(steps, (0..=9).collect::<Vec<_>>());
    let cut = std::fs::read_to_string(abandoned.join("energy.csv")).unwrap();
    assert_eq!(
        cut.lines().count(),
        3,
        "header and the rows of steps 9 and 10:\n{cut}"
    );
    // the newest checkpoint is now this trajectory's
    restart(
        &root.join("checkpoints/ckpt_00000009.bin"),
        &["run.max_steps=10"],
        None,
    )
    .unwrap();
    assert_eq!(rows(&root).len(), 11);
}

/// The time of each snapshot the log reports, in the order written.
fn snapshot_times(dir: &Path) -> Vec<f64> {
    log(dir)
        .lines()
        .filter_map(|l| l.strip_prefix("snapshot ")?.split_once(" at t = "))
        .map(|(_, rest)| rest.split(' ').next().unwrap().parse().unwrap())
        .collect()
}

/// A run that ended off the snapshot grid (t_end = 0.12, interval 0.05), extended from its
/// final checkpoint, writes its next snapshots on the grid, none skipped: 0.15, 0.2, 0.25
/// and 0.3 after the fresh run's 0, 0.05, 0.1 and its final 0.12.
#[test]
fn an_extended_run_keeps_the_snapshot_grid() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("R");
    let end = fresh(
        &root,
        with(&["run.t_end=0.12", "output.checkpoint_every=0"]),
        false,
    )
    .unwrap();
    let ckpt = root.join(format!("checkpoints/ckpt_{:08}.bin", end.steps));
    restart(&ckpt, &["run.t_end=0.3"], None).unwrap();
    let times = snapshot_times(&root);
    let want = [0.0, 0.05, 0.1, 0.12, 0.15, 0.2, 0.25, 0.3];
    assert_eq!(times.len(), want.len(), "snapshots at {times:?}");
    for (t, w) in times.iter().zip(want) {
        assert!(
            (t - w).abs() < 1e-6,
            "snapshots at {times:?}, want {want:?}"
        );
    }
    let snaps: Vec<String> = names(&root.join("snapshots"))
        .into_iter()
        .filter(|n| n.ends_with(".tipsy"))
        .collect();
    assert_eq!(snaps.len(), want.len(), "{snaps:?}");
    assert_eq!(snaps.last().unwrap(), "snap_0007.tipsy");
}

/// A checkpoint outside a run directory's checkpoints/ says what to pass, and writes
/// nothing.
#[test]
fn restart_from_a_checkpoint_elsewhere_asks_for_out() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("R");
    fresh(&root, with(&["run.max_steps=4"]), false).unwrap();
    let saved: PathBuf = root.join("saved");
    std::fs::create_dir(&saved).unwrap();
    let copy = saved.join("ckpt_00000004.bin");
    std::fs::copy(root.join("checkpoints/ckpt_00000004.bin"), &copy).unwrap();
    let before = std::fs::read(root.join("energy.csv")).unwrap();
    let err = restart(&copy, &["run.max_steps=6"], None).unwrap_err();
    assert!(err.to_string().contains("--out"), "{err}");
    assert_eq!(std::fs::read(root.join("energy.csv")).unwrap(), before);
    let out = tmp.path().join("elsewhere");
    restart(&copy, &["run.max_steps=6"], Some(&out)).unwrap();
    assert_eq!(rows(&out).last().unwrap().0, 6);
}

/// A half-written last row and a gap in energy.csv are dropped and reported at restart;
/// the final summary's energy error spans the whole run.
#[test]
fn damaged_energy_rows_are_reported_and_the_summary_covers_the_whole_run() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("R");
    let first = fresh(&root, with(&["run.max_steps=6"]), false).unwrap();
    let path = root.join("energy.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let (head, last) = text.trim_end().rsplit_once('\n').unwrap();
    // a gap (the row of step 3 lost) and a row cut short by a crash
    let damaged: String = head
        .lines()
        .filter(|l| !l.starts_with("3,"))
        .map(|l| format!("{l}\n"))
        .collect::<String>()
        + &last[..last.len() / 2];
    std::fs::write(&path, damaged).unwrap();
    let resumed = restart(
        &root.join("checkpoints/ckpt_00000006.bin"),
        &["run.max_steps=8"],
        None,
    )
    .unwrap();
    let log = log(&root);
    assert!(log.contains("line 7 is damaged"), "{log}");
    assert!(log.contains("ends at step 5"), "{log}");
    // the damaged row is kept aside, not lost
    let aside = std::fs::read_to_string(root.join("abandoned/00000006/energy.csv")).unwrap();
    assert!(aside.contains(&last[..last.len() / 2]), "{aside}");
    let steps: Vec<u64> = rows(&root).iter().map(|r| r.0).collect();
    assert_eq!(steps, [0, 1, 2, 4, 5, 7, 8]);
    assert!(
        resumed.max_energy_error >= first.max_energy_error,
        "{} < {}",
        resumed.max_energy_error,
        first.max_energy_error
    );
}

/// The run's manifest, which must list exactly the checkpoints, snapshots and abandoned
/// checkpoints and snapshots on disk.
fn manifest_matching_disk(root: &Path) -> Manifest {
    let m = Manifest::read(root).unwrap().expect("a manifest");
    let listed: Vec<String> = m.checkpoints.iter().map(|c| c.file.clone()).collect();
    assert_eq!(listed, names(&root.join("checkpoints")), "checkpoints");
    assert_eq!(m.snapshots, names(&root.join("snapshots")), "snapshots");
    let mut abandoned = Vec::new();
    for step in names(&root.join("abandoned")) {
        for sub in ["checkpoints", "snapshots"] {
            let rel = format!("abandoned/{step}/{sub}");
            abandoned.extend(names(&root.join(&rel)).iter().map(|n| format!("{rel}/{n}")));
        }
    }
    abandoned.sort();
    assert_eq!(m.abandoned, abandoned, "abandoned");
    m
}

/// The manifest lists exactly the files on disk after a run, after a restart from an older
/// checkpoint with overrides (the run id kept, the new parameters' hash in its history),
/// and after `--force` (a new run id; the old run's manifest moved aside with it).
#[test]
fn the_manifest_lists_exactly_the_files_of_its_run() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("R");
    fresh(&root, with(&["run.max_steps=10"]), false).unwrap();
    let first = manifest_matching_disk(&root);
    assert!(first.snapshots.iter().any(|s| s.ends_with(".iord")));
    assert_eq!(first.params_history.len(), 1);
    let ckpt = root.join("checkpoints/ckpt_00000008.bin");
    restart(&ckpt, &["run.max_steps=9"], None).unwrap();
    let resumed = manifest_matching_disk(&root);
    assert!(!resumed.abandoned.is_empty());
    assert_eq!(resumed.run_id, first.run_id);
    let hashes: Vec<&str> = resumed
        .params_history
        .iter()
        .map(|e| e.params_hash.as_str())
        .collect();
    assert_eq!(hashes, [&first.params_hash, &resumed.params_hash]);
    assert_ne!(resumed.params_hash, first.params_hash);
    assert_eq!(resumed.params_history[1].from_step, 8);
    fresh(&root, with(&["run.t_end=0.05"]), true).unwrap();
    let replaced = manifest_matching_disk(&root);
    assert_ne!(replaced.run_id, first.run_id);
    let aside = manifest_matching_disk(&tmp.path().join("R.replaced-1"));
    assert_eq!(aside, resumed);
}

/// A checkpoint of run A copied into run B's checkpoints/ is not B's: a restart from it
/// is refused (whether B's manifest lists no file of that name or one of B's own), and B
/// is left as it was. So is writing into a directory with files but no manifest.
#[test]
fn a_checkpoint_of_another_run_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("A"), tmp.path().join("B"));
    fresh(&a, with(&["run.max_steps=4"]), false).unwrap();
    fresh(&b, with(&["run.max_steps=6", "run.t_end=0.25"]), false).unwrap();
    let before = std::fs::read(b.join("energy.csv")).unwrap();
    for name in ["ckpt_00000002.bin", "ckpt_00000004.bin"] {
        let copy = b.join("checkpoints").join(name);
        std::fs::copy(a.join("checkpoints").join(name), &copy).unwrap();
        let err = restart(&copy, &["run.max_steps=8"], None).unwrap_err();
        assert!(err.to_string().contains("--out DIR"), "{name}: {err}");
        let err = restart(&copy, &["run.max_steps=8"], Some(&b)).unwrap_err();
        assert!(err.to_string().contains("--force"), "{name}: {err}");
        assert_eq!(std::fs::read(b.join("energy.csv")).unwrap(), before);
    }
    // a directory with files but no manifest: neither a fresh run nor a restart writes there
    let stray = tmp.path().join("stray");
    std::fs::create_dir(&stray).unwrap();
    std::fs::write(stray.join("notes.txt"), "mine").unwrap();
    let err = fresh(&stray, with(&["run.max_steps=2"]), false).unwrap_err();
    assert!(err.to_string().contains("no run manifest"), "{err}");
    let ckpt = a.join("checkpoints/ckpt_00000004.bin");
    let err = restart(&ckpt, &["run.max_steps=6"], Some(&stray)).unwrap_err();
    assert!(err.to_string().contains("no run manifest"), "{err}");
    assert_eq!(names(&stray), ["notes.txt"]);
}
