//! `galmix sweep` and src/batch: a sweep of tiny Evrard runs runs its rows, skips them
//! when done, resumes a stopped row from its checkpoint to the same bytes as an
//! uninterrupted run, writes a Slurm script that runs only its task's row, refuses bad
//! sweep files naming the row; and every sweep file shipped in params/sweeps/ resolves.
//! A sweep over disk models reports each one's initial Toomre Q, as its run logged it, and
//! its status ends quietly when its reader stops reading.

mod common;

use common::{galmix, text};
use galmix::backend::BackendKind;
use galmix::batch::{run_sweep, summarize, Status, Sweep};
use galmix::engine::manifest::Manifest;
use std::path::{Path, PathBuf};

fn evrard() -> String {
    format!("{}/params/evrard.toml", env!("CARGO_MANIFEST_DIR"))
}

/// A sweep file of three tiny Evrard rows (280 gas particles, 20 steps), `extra` added
/// to the file's text.
fn write_sweep(dir: &Path, extra: &str) -> PathBuf {
    let text = format!(
        r#"base = "{}"
description = "tiny"
set = ["initial_conditions.evrard.n_side=8", "run.t_end=0.2", "output.snapshot_interval=0.05", "output.checkpoint_every=7"]
[[row]]
name = "a"
description = "dtnorm 1"
set = ["timestep.dtnorm=1.0"]
[[row]]
name = "b"
set = ["timestep.dtnorm=0.5", "timestep.dt_max=0.005"]
[[row]]
name = "c"
set = ["initial_conditions.evrard.tracers=true"]
{extra}"#,
        evrard()
    );
    let path = dir.join("tiny.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn snapshots(root: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(root.join("snapshots"))
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn three_rows_run_then_a_second_invocation_skips_them() {
    let tmp = tempfile::tempdir().unwrap();
    let file = write_sweep(tmp.path(), "");
    let f = file.to_str().unwrap();
    let out = galmix(
        tmp.path(),
        &["sweep", "run", f, "--out", "out", "--jobs", "2"],
    );
    assert!(out.status.success(), "{}", text(&out));
    let csv = std::fs::read_to_string(tmp.path().join("out/summary.csv")).unwrap();
    let done: Vec<&str> = csv.lines().filter(|l| l.contains(",done,")).collect();
    assert_eq!(done.len(), 3, "{csv}");
    assert!(
        csv.lines().nth(2).unwrap().starts_with("b,done,2e-1,"),
        "{csv}"
    );
    let before = snapshots(&tmp.path().join("out/b"));
    let out = galmix(tmp.path(), &["sweep", "run", f, "--out", "out"]);
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert_eq!(t.matches(": skip, done").count(), 3, "{t}");
    assert!(!t.contains("galmix 0."), "a row started again: {t}");
    assert_eq!(snapshots(&tmp.path().join("out/b")), before);
}

/// Make row `name` of `dir` look stopped after its next-to-last checkpoint: its newest
/// checkpoint deleted and the manifest's `finished` taken away.
fn stop_early(dir: &Path, name: &str) -> u64 {
    let root = dir.join(name);
    let mut m = Manifest::read(&root).unwrap().unwrap();
    let newest = m.checkpoints.pop().unwrap();
    std::fs::remove_file(root.join("checkpoints").join(&newest.file)).unwrap();
    m.finished = None;
    m.write(&root).unwrap();
    m.checkpoints.last().unwrap().step
}

#[test]
fn a_stopped_row_resumes_from_its_checkpoint_to_the_bytes_of_an_uninterrupted_run() {
    let tmp = tempfile::tempdir().unwrap();
    let sweep = Sweep::load(&write_sweep(tmp.path(), "")).unwrap();
    let (whole, cut) = (tmp.path().join("whole"), tmp.path().join("cut"));
    for dir in [&whole, &cut] {
        let o = run_sweep(&sweep, dir, 1, BackendKind::Cpu, None).unwrap();
        assert!(o.iter().all(|o| o.error.is_none()), "{o:?}");
    }
    let step = stop_early(&cut, "b");
    assert!(step > 0);
    let rows = summarize(&sweep, &cut);
    assert_eq!(rows[1].status, Status::Partial, "{rows:?}");
    assert_eq!(rows[0].status, Status::Done);
    let o = run_sweep(&sweep, &cut, 2, BackendKind::Cpu, None).unwrap();
    assert!(o[0].action.starts_with("skip"), "{o:?}");
    assert!(
        o[1].action
            .starts_with(&format!("resume from checkpoint ckpt_{step:08}.bin")),
        "{o:?}"
    );
    let log = std::fs::read_to_string(cut.join("b/log.txt")).unwrap();
    let at = format!("restart from {}", cut.join("b/checkpoints").display());
    assert!(log.contains(&at), "{log}");
    assert_eq!(snapshots(&cut.join("b")), snapshots(&whole.join("b")));
    let energy = |d: &Path| std::fs::read(d.join("b/energy.csv")).unwrap();
    assert_eq!(energy(&cut), energy(&whole));
    assert_eq!(summarize(&sweep, &cut)[1].status, Status::Done);
}

#[test]
fn a_raised_t_end_continues_a_finished_row() {
    let tmp = tempfile::tempdir().unwrap();
    let short = Sweep::load(&write_sweep(tmp.path(), "")).unwrap();
    let dir = tmp.path().join("out");
    run_sweep(&short, &dir, 1, BackendKind::Cpu, Some(0)).unwrap();
    let mut long = short.clone();
    long.defaults.push("run.t_end=0.3".into());
    let o = run_sweep(&long, &dir, 1, BackendKind::Cpu, Some(0)).unwrap();
    assert!(o[0].action.contains("with run.t_end=0.3"), "{o:?}");
    let rows = summarize(&long, &dir);
    assert_eq!(rows[0].status, Status::Done, "{rows:?}");
    assert!((rows[0].time.unwrap() - 0.3).abs() < 1e-9, "{rows:?}");
    assert_eq!(rows[1].status, Status::NotStarted);
}

#[test]
fn a_failing_row_is_reported_failed_and_the_others_go_on() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = "[[row]]\nname = \"nofile\"\nset = [\"initial_conditions.generator=\\\"file\\\"\", \"initial_conditions.file=\\\"/nonexistent.tipsy\\\"\"]\n";
    let sweep = Sweep::load(&write_sweep(tmp.path(), bad)).unwrap();
    let dir = tmp.path().join("out");
    let o = run_sweep(&sweep, &dir, 2, BackendKind::Cpu, None).unwrap();
    assert!(
        o[3].error
            .as_deref()
            .unwrap()
            .contains("/nonexistent.tipsy"),
        "{o:?}"
    );
    assert!(o[..3].iter().all(|o| o.error.is_none()), "{o:?}");
    let rows = summarize(&sweep, &dir);
    let status: Vec<Status> = rows.iter().map(|r| r.status).collect();
    assert_eq!(
        status,
        [Status::Done, Status::Done, Status::Done, Status::Failed]
    );
    assert!(rows[3].note.contains("/nonexistent.tipsy"), "{rows:?}");
}

#[test]
fn the_slurm_script_passes_bash_n_and_runs_only_its_task_row() {
    let tmp = tempfile::tempdir().unwrap();
    let file = write_sweep(tmp.path(), "");
    let args = [
        "sweep",
        "run",
        file.to_str().unwrap(),
        "--out",
        "out",
        "--slurm",
        "--partition",
        "short",
        "--time",
        "00:10:00",
        "--gpus",
        "1",
    ];
    let out = galmix(tmp.path(), &args);
    assert!(out.status.success(), "{}", text(&out));
    let dir = tmp.path().join("out");
    let script = dir.join("sweep.sbatch");
    let body = std::fs::read_to_string(&script).unwrap();
    for line in [
        "#SBATCH --array=0-2",
        "#SBATCH --partition=short",
        "#SBATCH --time=00:10:00",
        "#SBATCH --gpus=1",
        "--row \"$SLURM_ARRAY_TASK_ID\"",
    ] {
        assert!(body.contains(line), "{line} missing:\n{body}");
    }
    let check = std::process::Command::new("bash")
        .arg("-n")
        .arg(&script)
        .output()
        .unwrap();
    assert!(check.status.success(), "{}", text(&check));
    let task = std::process::Command::new("bash")
        .arg(&script)
        .env("SLURM_ARRAY_TASK_ID", "2")
        .current_dir("/")
        .output()
        .unwrap();
    assert!(task.status.success(), "{}", text(&task));
    let finished = |r: &str| {
        Manifest::read(&dir.join(r))
            .unwrap()
            .and_then(|m| m.finished)
    };
    assert!(finished("c").is_some());
    for r in ["a", "b"] {
        assert!(dir.join(r).is_dir(), "{r}: the row's directory");
        assert_eq!(
            std::fs::read_dir(dir.join(r)).unwrap().count(),
            0,
            "{r} ran"
        );
    }
}

/// The error loading a sweep with `extra` appended, or its `row` lines replaced.
fn load_error(tmp: &Path, extra: &str) -> String {
    Sweep::load(&write_sweep(tmp, extra))
        .map(|s| format!("loaded {} rows", s.rows.len()))
        .unwrap_or_else(|e| e.to_string())
}

#[test]
fn bad_sweep_files_are_refused_naming_the_row() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let e = load_error(t, "[[row]]\nname = \"d\"\nsett = [\"sph.alpha=1\"]\n");
    assert!(
        e.contains("tiny.toml") && e.contains("row 3 (`d`)") && e.contains("`sett`"),
        "{e}"
    );
    let e = load_error(t, "[[row]]\nname = \"b\"\n");
    assert!(
        e.contains("row 3") && e.contains("`b`") && e.contains("row 1"),
        "{e}"
    );
    let e = load_error(t, "[[row]]\nname = \"d\"\nset = [\"timestep.dtnorm=-1\"]\n");
    assert!(
        e.contains("`d`") && e.contains("`timestep.dtnorm=-1`"),
        "{e}"
    );
    let e = load_error(t, "[[row]]\nname = \"d\"\nset = [\"timestep.dtnrom=1\"]\n");
    assert!(e.contains("`d`") && e.contains("timestep.dtnrom"), "{e}");
    let e = load_error(t, "[[row]]\nname = \"../d\"\n");
    assert!(e.contains("row 3") && e.contains("\"../d\""), "{e}");
    let e = load_error(t, "colour = 1\n");
    assert!(e.contains("unknown key `colour`"), "{e}");
    assert_eq!(load_error(t, ""), "loaded 3 rows");
}

#[test]
fn every_shipped_sweep_file_resolves_every_row() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("params/sweeps");
    let mut files = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let path = e.unwrap().path();
        if path.extension().is_some_and(|x| x == "toml") {
            let sweep = Sweep::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(!sweep.rows.is_empty(), "{}", path.display());
            files += 1;
        }
    }
    assert!(files >= 13, "{files} sweep files in {}", dir.display());
}

/// The combined Q at 2.5 h that a disk run's log.txt printed (measured, then the model's).
/// 2π R / v̄_φ [Myr] at R = 2.5 h (as the log's Toomre line gives it) from the gas of
/// the run's first snapshot: its mass-weighted mean rotation there.
fn gas_orbital_period(run: &Path, log: &str) -> f64 {
    let line = log
        .lines()
        .find(|l| l.starts_with("Toomre Q at 2.5 h = "))
        .unwrap();
    let r: f64 = line["Toomre Q at 2.5 h = ".len()..]
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let params = galmix::config::Params::from_file(&run.join("params.toml"), &[]).unwrap();
    let units = params.units.resolve();
    let first = &galmix::io::snapshot::run_snapshots(run).unwrap()[0];
    let snap = galmix::io::snapshot::read(first, &units, params.sph.gamma).unwrap();
    let curve =
        galmix::analysis::shear::RotationCurve::measure(&[&snap.particles], &units, 5.0 / 3.0)
            .unwrap();
    2.0 * std::f64::consts::PI * r / curve.v_phi(r) * galmix::units::KPC_PER_KMS_IN_MYR
}

fn logged_q(log: &str) -> (f64, f64) {
    let line = log
        .lines()
        .find(|l| l.starts_with("Toomre Q at 2.5 h"))
        .unwrap();
    let q: Vec<f64> = line
        .match_indices("combined ")
        .map(|(i, m)| {
            let v = &line[i + m.len()..];
            v[..v.find([',', ')', ' ']).unwrap_or(v.len())]
                .parse()
                .unwrap()
        })
        .collect();
    (q[0], q[1])
}

#[test]
fn a_sweep_over_disk_models_reports_each_ones_toomre_q() {
    let tmp = tempfile::tempdir().unwrap();
    let params = Path::new(env!("CARGO_MANIFEST_DIR")).join("params");
    let file = format!(
        r#"base = "{0}/model63.toml"
set = ["initial_conditions.disk.n_star=300", "initial_conditions.disk.n_gas=300", "initial_conditions.disk.n_dark=300", "run.t_end=0.5"]
[[row]]
name = "m63"
[[row]]
name = "m165"
base = "{0}/model165.toml"
"#,
        params.display()
    );
    std::fs::write(tmp.path().join("disks.toml"), file).unwrap();
    let out = galmix(
        tmp.path(),
        &[
            "sweep",
            "run",
            "disks.toml",
            "--out",
            "out",
            "--threads",
            "1",
        ],
    );
    assert!(out.status.success(), "{}", text(&out));
    let csv = std::fs::read_to_string(tmp.path().join("out/summary.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let mut q = Vec::new();
    for (line, row) in csv.lines().skip(1).zip(["m63", "m165"]) {
        let f: Vec<&str> = line.split(',').collect();
        let log = std::fs::read_to_string(tmp.path().join("out").join(row).join("log.txt"));
        let log = log.unwrap();
        // 300 gas particles of 3 x 10^7 M_sun: a kernel holds far more than a Jeans mass
        assert!(
            log.contains("below the Jeans mass of their kernel"),
            "{log}"
        );
        let (measured, model) = logged_q(&log);
        // the summary's Jeans column is `analyze jeans`'s last snapshot
        let jeans = galmix(tmp.path(), &["analyze", "jeans", &format!("out/{row}")]);
        assert!(jeans.status.success(), "{}", text(&jeans));
        let table = std::fs::read_to_string(tmp.path().join(format!("out/{row}/jeans.csv")));
        let table = table.unwrap();
        let last: Vec<&str> = table.lines().last().unwrap().split(',').collect();
        assert_eq!(
            f[col("jeans_unresolved_mass_fraction")],
            last[4],
            "{row}: {csv}"
        );
        let got: f64 = f[col("toomre_q_2p5h")].parse().unwrap();
        let got_model: f64 = f[col("toomre_q_2p5h_model")].parse().unwrap();
        assert!(
            (got - measured).abs() < 1e-3,
            "{row}: {got} against {measured}"
        );
        assert!(
            (got_model - model).abs() < 1e-3,
            "{row}: {got_model} against {model}"
        );
        q.push(got_model);
        let t_orb: f64 = f[col("t_orb_2p5h_myr")].parse().unwrap();
        let by_gas = gas_orbital_period(&tmp.path().join("out").join(row), &log);
        assert!(
            (t_orb / by_gas - 1.0).abs() < 0.1,
            "{row}: the model's orbital period {t_orb} Myr, the gas's {by_gas}"
        );
    }
    // Table 3.1's Q, 0.751 (Model 63) and 2.91 (Model 165); the models give 0.719 and 3.21
    assert!(
        (q[0] / 0.751 - 1.0).abs() < 0.15 && (q[1] / 2.91 - 1.0).abs() < 0.15,
        "{q:?}"
    );
    let status = text(&galmix(tmp.path(), &["sweep", "status", "out"]));
    assert!(status.contains("Q(2.5h)"), "{status}");
    assert!(status.contains("between 200 and"), "{status}");
    // the fit's window is the caller's
    let args = ["sweep", "status", "out", "--from", "0.1", "--to", "0.4"];
    let status = text(&galmix(tmp.path(), &args));
    assert!(status.contains("between 0.1 and 0.4 Myr"), "{status}");
    // a reader that stops reading (`| head`) ends the status quietly, without a panic
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_galmix"))
        .args(["sweep", "status", "out"])
        .current_dir(tmp.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let closed = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&closed.stderr);
    assert!(!err.contains("panicked"), "{err}");
    // 0.5 Myr gives no λ: the Q-λ figure has nothing to draw, and says why
    let plot = galmix(tmp.path(), &["plot", "sweep", "out"]);
    let t = text(&plot);
    assert!(!plot.status.success(), "{t}");
    assert!(
        t.contains("no row has both a Toomre Q and a λ") && t.contains("m165 (no λ: contour 0"),
        "{t}"
    );
    assert!(!tmp.path().join("out/q_lambda.png").exists());
}

/// A row that `contours.at_cap = "end"` ended at the tracer cap, short of its
/// `run.t_end`, is done: summary.csv says so and why, and a second invocation skips it.
#[test]
fn a_row_ended_at_the_tracer_cap_is_done() {
    let tmp = tempfile::tempdir().unwrap();
    let sweep = format!(
        r#"base = "{}"
set = ["initial_conditions.evrard.n_side=12", "run.t_end=0.25", "contours.selection=\"ring\"", "contours.ring_radius=[0.6, 0.35]", "contours.ring_members=16", "contours.insert_spacing=0.09", "contours.max_tracers=50", "contours.at_cap=\"end\""]
[[row]]
name = "capped"
"#,
        evrard()
    );
    let file = tmp.path().join("capped.toml");
    std::fs::write(&file, sweep).unwrap();
    let f = file.to_str().unwrap();
    let out = galmix(tmp.path(), &["sweep", "run", f, "--out", "out"]);
    assert!(out.status.success(), "{}", text(&out));
    let csv = std::fs::read_to_string(tmp.path().join("out/summary.csv")).unwrap();
    let row = csv.lines().nth(1).unwrap();
    assert!(row.starts_with("capped,done,"), "{csv}");
    assert!(
        row.contains("ended where contours.max_tracers first bound"),
        "{csv}"
    );
    let out = galmix(tmp.path(), &["sweep", "run", f, "--out", "out"]);
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(
        t.contains(": skip, done (step 2, ended at the tracer cap)"),
        "{t}"
    );
}
