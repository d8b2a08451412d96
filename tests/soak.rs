//! The kill soak: a small Evrard run with contours and tracked particles, through the
//! binary, killed with SIGKILL at seeded pseudo-random moments and restarted each time from
//! its newest checkpoint (started afresh with --force when a kill came before the first:
//! one kill is in the first 0.01 s),
//! ends byte-identical to the same run uninterrupted: energy.csv, contour.csv, tracked.csv
//! and every snapshot file (with its .iord, kind and .contours files).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// 280 gas particles and two rings of tracers to t = 0.7 (~90 steps), a snapshot every
/// 0.05 and a checkpoint every 4 steps.
const RUN: &[&str] = &[
    "initial_conditions.evrard.n_side=8",
    "run.t_end=0.7",
    "output.snapshot_interval=0.05",
    "output.checkpoint_every=4",
    "contours.selection=\"ring\"",
    "contours.ring_radius=[0.6, 0.35]",
    "contours.ring_members=12",
    "contours.insert_spacing=0.09",
    "contours.max_tracers=40",
    "output.track_ids=[5, 100, 200]",
];
const KILLS: usize = 5;
const SEED: u64 = 14;

/// `galmix run` with `args`, then RUN's settings unless it is a restart (whose parameters
/// are the checkpoint's), in `dir`, silent.
fn start(dir: &Path, args: &[&str]) -> Child {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_galmix"));
    cmd.arg("run").args(args).current_dir(dir);
    if !args.contains(&"--restart") {
        for s in RUN {
            cmd.args(["--set", s]);
        }
    }
    cmd.stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("the galmix binary starts")
}

/// The newest checkpoint in `run`'s checkpoints/, if any.
fn newest_checkpoint(run: &Path) -> Option<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(run.join("checkpoints"))
        .ok()?
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "bin"))
        .collect();
    v.sort();
    v.pop()
}

/// Continue the run in `dir/name`: from its newest checkpoint, or afresh (replacing what
/// a kill before the first checkpoint left).
fn resume(dir: &Path, name: &str) -> Child {
    match newest_checkpoint(&dir.join(name)) {
        Some(ck) => start(dir, &["--restart", &ck.to_string_lossy()]),
        None => start(dir, &["--out", name, "--force"]),
    }
}

fn finish(mut child: Child) {
    let status = child.wait().unwrap();
    assert!(status.success(), "galmix run failed: {status:?}");
}

/// The files compared: the logs, and everything in snapshots/, sorted by name.
fn outputs(run: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = ["energy.csv", "contour.csv", "tracked.csv"]
        .iter()
        .map(|f| (f.to_string(), std::fs::read(run.join(f)).unwrap()))
        .collect();
    let mut snaps: Vec<PathBuf> = std::fs::read_dir(run.join("snapshots"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    snaps.sort();
    for p in snaps {
        let name = format!("snapshots/{}", p.file_name().unwrap().to_string_lossy());
        v.push((name, std::fs::read(&p).unwrap()));
    }
    v
}

#[test]
fn a_run_killed_and_restarted_ends_as_the_uninterrupted_run() {
    let d = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    finish(start(d.path(), &["--out", "whole"]));
    let wall = t0.elapsed().as_secs_f64();
    // the kill moments, on the uninterrupted run's clock; each start runs from one to the
    // next (at least 0.01 s) and so also redoes the steps since its checkpoint
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let mut moments: Vec<f64> = (0..KILLS).map(|_| rng.gen_range(0.05..wall)).collect();
    moments.sort_by(f64::total_cmp);
    // and one during start-up, likely before the first checkpoint (then a fresh start)
    moments.insert(0, 0.01);
    let mut landed = 0;
    let mut before = 0.0;
    let kills = moments.len();
    for (k, &moment) in moments.iter().enumerate() {
        let run_for = (moment - before).max(0.01);
        before = moment;
        let mut child = resume(d.path(), "split");
        std::thread::sleep(Duration::from_secs_f64(run_for));
        if child.try_wait().unwrap().is_some() {
            eprintln!("kill {k} after {run_for:.3} s: the run had already finished");
            break;
        }
        child.kill().unwrap();
        child.wait().unwrap();
        landed += 1;
        let ck = newest_checkpoint(&d.path().join("split"));
        eprintln!("kill {k} after {run_for:.3} s: mid-run, newest checkpoint {ck:?}");
    }
    finish(resume(d.path(), "split"));
    eprintln!(
        "{landed} of {kills} kills landed mid-run (uninterrupted run: {wall:.2} s); {:.1} s in all",
        t0.elapsed().as_secs_f64()
    );
    assert!(landed > 0, "no kill landed mid-run");
    let (whole, split) = (
        outputs(&d.path().join("whole")),
        outputs(&d.path().join("split")),
    );
    let names = |v: &[(String, Vec<u8>)]| v.iter().map(|f| f.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&whole), names(&split), "the files differ");
    assert!(whole.iter().any(|f| f.0.ends_with(".contours")));
    for ((name, a), (_, b)) in whole.iter().zip(&split) {
        assert!(a.len() > 50, "{name} holds {} bytes", a.len());
        assert!(a == b, "{name} differs after the kills and restarts");
    }
    eprintln!("{} files identical", whole.len());
}
