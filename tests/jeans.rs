//! The Jeans condition (src/sph/jeans.rs) as a run reports it: a low-resolution disk's log
//! counts, at every snapshot, the gas below the Jeans mass of its kernel, and `galmix
//! analyze jeans` finds the same counts again in the snapshot files; a run without
//! self-gravity reports none.

mod common;

use common::{galmix, text};

/// Per logged snapshot k ≥ 1, the count of unresolved gas in the log's line.
fn logged_counts(log: &str) -> Vec<(usize, usize)> {
    log.lines()
        .filter(|l| l.contains("below the Jeans mass of their kernel"))
        .map(|l| {
            let rest = l.strip_prefix("snapshot ").unwrap();
            let (k, rest) = rest.split_once(": ").unwrap();
            let n = rest.split(' ').next().unwrap();
            (k.parse().unwrap(), n.parse().unwrap())
        })
        .collect()
}

/// The log of Model 63 with 300 particles of each kind, run in `dir/disk` with `sets`.
fn tiny_disk_log(dir: &std::path::Path, sets: &[&str]) -> String {
    let model = format!("{}/params/model63.toml", env!("CARGO_MANIFEST_DIR"));
    let sizes = ["n_star", "n_gas", "n_dark"].map(|n| format!("initial_conditions.disk.{n}=300"));
    let mut args = vec!["--threads", "1", "run", &model, "--out", "disk"];
    for set in sizes.iter().map(String::as_str).chain(sets.iter().copied()) {
        args.extend(["--set", set]);
    }
    let run = galmix(dir, &args);
    assert!(run.status.success(), "{}", text(&run));
    std::fs::read_to_string(dir.join("disk/log.txt")).unwrap()
}

#[test]
fn the_log_and_analyze_jeans_count_the_same_unresolved_gas() {
    let tmp = tempfile::tempdir().unwrap();
    let log = tiny_disk_log(tmp.path(), &["run.t_end=2", "output.snapshot_interval=1"]);
    let logged = logged_counts(&log);
    assert_eq!(logged.len(), 2, "{log}");
    let out = galmix(tmp.path(), &["analyze", "jeans", "disk"]);
    assert!(out.status.success(), "{}", text(&out));
    let csv = std::fs::read_to_string(tmp.path().join("disk/jeans.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 3, "{csv}");
    for (k, n) in logged {
        assert_eq!(
            rows[k][3].parse::<usize>().unwrap(),
            n,
            "snapshot {k}: {csv}"
        );
        assert!(n > 0 && n <= 300);
    }
}

#[test]
fn a_run_without_self_gravity_reports_no_jeans_line() {
    // the same disk, its gravity off: the gas that failed the condition fails nothing
    let tmp = tempfile::tempdir().unwrap();
    let log = tiny_disk_log(tmp.path(), &["run.t_end=1", "gravity.solver=\"none\""]);
    assert!(log.contains("snapshot 1 at"), "{log}");
    assert!(!log.contains("Jeans"), "{log}");
}

/// `analyze jeans`'s smallest M_J / (2 N_ngb m) at each snapshot of the run in `dir/disk`.
fn min_ratios(dir: &std::path::Path) -> Vec<f64> {
    let out = galmix(dir, &["analyze", "jeans", "disk"]);
    assert!(out.status.success(), "{}", text(&out));
    let csv = std::fs::read_to_string(dir.join("disk/jeans.csv")).unwrap();
    csv.lines()
        .skip(1)
        .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
        .collect()
}

/// The gas's Toomre Q on the log's line that contains `marker`.
fn gas_q(log: &str, marker: &str) -> f64 {
    let line = log.lines().find(|l| l.contains(marker)).unwrap();
    let rest = line.split_once(" gas ").unwrap().1;
    rest.split(',').next().unwrap().parse().unwrap()
}

#[test]
fn the_jeans_floor_holds_every_snapshot_at_its_ratio_in_either_scheme() {
    // the disk whose gas is nearly all unresolved above, from its first snapshot on
    for scheme in ["hierarchical", "global"] {
        let tmp = tempfile::tempdir().unwrap();
        let sets = [
            "run.t_end=2",
            "output.snapshot_interval=1",
            "thermal.jeans_floor=1.5",
            &format!("timestep.scheme=\"{scheme}\""),
        ];
        let log = tiny_disk_log(tmp.path(), &sets);
        assert!(log.contains("Jeans floor: "), "{log}");
        // the floor warms the gas at 2.5 h (nearly all of it fails the condition unfloored)
        let (ic, floored) = (
            gas_q(&log, "Toomre Q at 2.5 h = "),
            gas_q(&log, "with the Jeans floor"),
        );
        assert!(floored > 1.5 * ic, "{scheme}: {ic} {floored}");
        assert!(logged_counts(&log).is_empty(), "{scheme}: {log}");
        let ratios = min_ratios(tmp.path());
        assert_eq!(ratios.len(), 3, "{scheme}");
        for r in ratios {
            // the snapshot's f32 density and u against the f64 floor
            assert!((r - 1.5).abs() < 1e-5, "{scheme}: {r}");
        }
    }
}

#[test]
fn a_jeans_floor_without_self_gravity_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = galmix(
        tmp.path(),
        &[
            "run",
            "--set",
            "thermal.jeans_floor=1",
            "--set",
            "gravity.solver=\"none\"",
        ],
    );
    assert!(!out.status.success());
    assert!(
        text(&out).contains("thermal.jeans_floor: the Jeans floor needs self-gravity"),
        "{}",
        text(&out)
    );
    assert!(!tmp.path().join("runs").exists(), "nothing written");
}

#[test]
fn a_floored_run_restarts_bit_for_bit_on_another_thread_count() {
    // the floor is set by the density in the checkpoint, so the restart needs nothing more
    let tmp = tempfile::tempdir().unwrap();
    let sets = [
        "run.t_end=4",
        "output.snapshot_interval=1",
        "output.checkpoint_every=1",
        "thermal.jeans_floor=1.5",
    ];
    tiny_disk_log(tmp.path(), &sets);
    let ckpt = tmp.path().join("disk/checkpoints/ckpt_00000003.bin");
    let args = [
        "--threads",
        "2",
        "run",
        "--restart",
        ckpt.to_str().unwrap(),
        "--out",
        "again",
    ];
    let out = galmix(tmp.path(), &args);
    assert!(out.status.success(), "{}", text(&out));
    let snap =
        |run: &str| std::fs::read(tmp.path().join(run).join("snapshots/snap_0004.tipsy")).unwrap();
    assert!(
        snap("disk") == snap("again"),
        "snapshot 4 differs after the restart"
    );
}
