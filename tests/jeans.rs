//! The Jeans condition (src/sph/jeans.rs) as a run reports it: a low-resolution disk's log
//! counts, at every snapshot, the gas below the Jeans mass of its kernel, and `galmix
//! analyze jeans` finds the same counts again in the snapshot files; a run without
//! self-gravity reports none.

mod common;

use common::galmix;

fn text(out: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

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

#[test]
fn the_log_and_analyze_jeans_count_the_same_unresolved_gas() {
    let tmp = tempfile::tempdir().unwrap();
    let model = format!("{}/params/model63.toml", env!("CARGO_MANIFEST_DIR"));
    let args = [
        "--threads",
        "1",
        "run",
        &model,
        "--set",
        "initial_conditions.disk.n_star=300",
        "--set",
        "initial_conditions.disk.n_gas=300",
        "--set",
        "initial_conditions.disk.n_dark=300",
        "--set",
        "run.t_end=2",
        "--set",
        "output.snapshot_interval=1",
        "--out",
        "disk",
    ];
    let run = galmix(tmp.path(), &args);
    assert!(run.status.success(), "{}", text(&run));
    let log = std::fs::read_to_string(tmp.path().join("disk/log.txt")).unwrap();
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
    let model = format!("{}/params/model63.toml", env!("CARGO_MANIFEST_DIR"));
    let mut args = vec!["--threads", "1", "run", &model, "--out", "disk"];
    for set in [
        "initial_conditions.disk.n_star=300",
        "initial_conditions.disk.n_gas=300",
        "initial_conditions.disk.n_dark=300",
        "run.t_end=1",
        "gravity.solver=\"none\"",
    ] {
        args.extend(["--set", set]);
    }
    let run = galmix(tmp.path(), &args);
    assert!(run.status.success(), "{}", text(&run));
    let log = std::fs::read_to_string(tmp.path().join("disk/log.txt")).unwrap();
    assert!(log.contains("snapshot 1 at"), "{log}");
    assert!(!log.contains("Jeans"), "{log}");
}
