//! The commands themselves, run through the built binary in a temporary directory (the
//! working directory of each command, so nothing depends on where the tests run from):
//! `ic evrard | disk`, a small `run` and every `compare` on its output, `bench step |
//! gravity | disk` at a tiny size, `--threads`, `--backend auto`, `--force` and `--restart`, and
//! the bad inputs that must end in an error naming the problem: a nonzero exit status, no
//! panic, nothing left behind.

mod common;
use common::galmix;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A 280-particle Evrard sphere to t = 0.05 (6 steps), snapshots at 0, 0.025 and 0.05,
/// checkpoints every 3 steps.
const EVRARD: &[&str] = &[
    "--set",
    "initial_conditions.evrard.n_side=8",
    "--set",
    "run.t_end=0.05",
    "--set",
    "output.snapshot_interval=0.025",
    "--set",
    "output.checkpoint_every=3",
];

const MODEL63: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/params/model63.toml");

/// Run a command that must succeed; its stdout.
fn ok(dir: &Path, args: &[&str]) -> String {
    let out = galmix(dir, args);
    assert!(
        out.status.success(),
        "galmix {args:?} failed: {:?}",
        out.status
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Run a command that must fail with an error (exit status 1, not a panic's 101, nor
/// clap's usage error) whose message holds each of `needles`; its stderr.
fn fails(dir: &Path, args: &[&str], needles: &[&str]) -> String {
    let out = galmix(dir, args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "galmix {args:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "galmix {args:?} panicked");
    for n in needles {
        assert!(
            stderr.contains(n),
            "galmix {args:?}: {n:?} not in {stderr:?}"
        );
    }
    stderr
}

fn with(base: &[&str], more: &[&str]) -> Vec<String> {
    base.iter().chain(more).map(|s| s.to_string()).collect()
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// A run of `EVRARD` plus `more` into `dir/name`.
fn evrard_run(dir: &Path, name: &str, more: &[&str]) -> PathBuf {
    let args = with(&["run", "--out", name], EVRARD);
    let args = with(&strs(&args), more);
    let stdout = ok(dir, &strs(&args));
    assert!(stdout.contains("run finished in"), "{stdout}");
    dir.join(name)
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The names in a directory, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// The numbers of a whitespace-separated table's data lines (not starting with '#').
fn table(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.contains(':'))
        .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
        .collect()
}

fn scratch() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn ic_evrard_writes_its_sphere() {
    let d = scratch();
    let args = ["ic", "evrard", "--n-side", "8", "-o", "ic.tipsy"];
    let stdout = ok(d.path(), &args);
    assert_eq!(stdout.trim(), "wrote 280 gas particles to ic.tipsy");
    // TIPSY: a 32-byte header and 12 four-byte fields per gas particle
    assert_eq!(read(&d.path().join("ic.tipsy")).len(), 32 + 280 * 48);
}

#[test]
fn ic_disk_writes_the_model_its_toomre_table_and_compares_with_itself() {
    let d = scratch();
    let args = ["ic", "disk", "--model", "63", "--resolution", "0.02"];
    let stdout = ok(d.path(), &strs(&with(&args, &["-o", "m63.tipsy"])));
    assert!(
        stdout.contains("(800 gas, 961 dark, 1199 star)"),
        "{stdout}"
    );
    assert!(stdout.contains("Table 3.1, model 63"), "{stdout}");
    let toomre = String::from_utf8(read(&d.path().join("m63.tipsy.toomre.csv"))).unwrap();
    let mut lines = toomre.lines();
    assert!(lines.next().unwrap().starts_with("r_kpc,r_over_h,"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() >= 4, "{toomre}");
    // every field measured where the disk has particles (beyond, an annulus without stars
    // has no stellar Q); the combined Q (column 10) everywhere
    let inner = rows.iter().filter(|r| r[1] <= 4.0);
    assert!(inner.flatten().all(|x| x.is_finite()), "{toomre}");
    assert!(
        rows.iter().all(|r| r[10].is_finite() && r[10] > 0.0),
        "{toomre}"
    );
    // the snapshot against itself: every ratio 1, no drift
    let report = ok(
        d.path(),
        &[
            "compare",
            "disk",
            "m63.tipsy",
            "--reference",
            "m63.tipsy",
            "--params",
            MODEL63,
        ],
    );
    let rows = table(&report);
    assert!(rows.len() >= 8, "{report}");
    assert!(
        rows.iter()
            .all(|r| r[4] == 1.0 && r[7] == 1.0 && r[12] == 1.0),
        "{report}"
    );
    assert!(report.contains("largest |ΔΣ*/Σ*| = 0.000"), "{report}");
    assert!(
        report.contains("largest |ΔΣ_gas/Σ_gas| = 0.000"),
        "{report}"
    );
}

#[test]
fn a_tiny_disk_run_compares_with_its_first_snapshot() {
    let d = scratch();
    let counts = [
        "initial_conditions.disk.n_dark=400",
        "initial_conditions.disk.n_star=600",
        "initial_conditions.disk.n_gas=400",
        "run.max_steps=3",
        // three global steps (the preset's hierarchical blocks would be three Myr)
        "timestep.scheme=\"global\"",
    ];
    let mut args = vec!["run", MODEL63, "--out", "disk"];
    for c in &counts {
        args.extend(["--set", c]);
    }
    ok(d.path(), &args);
    let report = ok(
        d.path(),
        &["compare", "disk", "disk/snapshots/snap_0001.tipsy"],
    );
    let rows = table(&report);
    assert!(rows.len() >= 8, "{report}");
    assert!(rows.iter().flatten().all(|x| x.is_finite()), "{report}");
    // three steps move the stars little
    assert!(rows.iter().all(|r| (r[4] - 1.0).abs() < 0.1), "{report}");
    assert!(report.contains("0.5 h to 4 h:"), "{report}");
}

#[test]
fn an_evrard_run_and_its_comparisons() {
    let d = scratch();
    let run = evrard_run(
        d.path(),
        "evrard",
        &["--set", "initial_conditions.evrard.tracers=true"],
    );
    let snap = "evrard/snapshots/snap_0002.tipsy";
    assert!(run.join("snapshots/snap_0002.tipsy").exists());
    // the default reference is embedded: found from the temporary directory
    let evrard = ok(d.path(), &["compare", "evrard", snap, "--bins", "20"]);
    let bins = table(&evrard);
    assert!(bins.len() >= 4 && bins.len() <= 20, "{evrard}");
    assert!(bins.iter().flatten().all(|x| x.is_finite()), "{evrard}");
    assert!(
        evrard.contains("0.2 < r < 0.7: mean |dlog10 rho| = "),
        "{evrard}"
    );
    let gravity = ok(d.path(), &["compare", "gravity", snap]);
    assert!(gravity.contains("W direct"), "{gravity}");
    let tracers = ok(d.path(), &["compare", "tracers", snap, "--bins", "5"]);
    assert!(tracers.contains("5 bins beyond r = 0.15"), "{tracers}");
    // a run against itself: no drift, in units of its W(0)
    let energy = ok(d.path(), &["compare", "energy", "evrard", "evrard"]);
    assert!(energy.contains("|W(0)|"), "{energy}");
    let rows = table(&energy);
    assert_eq!(rows.len(), 4, "{energy}");
    assert!(
        rows.iter().all(|r| r[1..].iter().all(|&x| x == 0.0)),
        "{energy}"
    );
}

#[test]
fn energy_of_runs_without_gravity_is_measured_in_their_total_energy() {
    let d = scratch();
    let none = ["--set", "gravity.solver=none"];
    evrard_run(d.path(), "a", &none);
    evrard_run(
        d.path(),
        "b",
        &strs(&with(&none, &["--set", "sph.alpha=0.5"])),
    );
    let energy = ok(d.path(), &["compare", "energy", "a", "b"]);
    assert!(
        energy.contains("|E(0)|") && energy.contains("W(0) = 0"),
        "{energy}"
    );
    let rows = table(&energy);
    assert_eq!(rows.len(), 4, "{energy}");
    // a viscosity change over six steps moves the energies by far less than E(0)
    assert!(
        rows.iter()
            .all(|r| r[1..].iter().all(|&x| x.is_finite() && x < 1e-3)),
        "{energy}"
    );
    // nothing to measure in: refused
    let flat = "step,time,dt,kinetic,thermal,potential,total\n0,0,0,0,0,0,0\n1,1,1,0,0,0,0\n";
    std::fs::write(d.path().join("flat.csv"), flat).unwrap();
    fails(
        d.path(),
        &["compare", "energy", "flat.csv", "a"],
        &["flat.csv", "W(0) and E(0) are both 0"],
    );
}

#[test]
fn threads_and_backend_auto() {
    let d = scratch();
    let one = ["--threads", "1"];
    let args = with(&one, &strs(&with(&["run", "--out", "one"], EVRARD)));
    let stdout = ok(d.path(), &strs(&args));
    assert!(stdout.contains("run finished in one"), "{stdout}");
    let log = String::from_utf8(read(&d.path().join("one/log.txt"))).unwrap();
    assert!(log.contains("backend: cpu (1 threads)"), "{log}");
    // the thread count does not change the result
    evrard_run(d.path(), "two", &["--threads", "2"]);
    assert_eq!(
        read(&d.path().join("one/energy.csv")),
        read(&d.path().join("two/energy.csv"))
    );
    // auto: a hardware GPU where there is one, else the CPU
    let auto = galmix(
        d.path(),
        &strs(&with(
            &["run", "--out", "auto", "--backend", "auto"],
            EVRARD,
        )),
    );
    assert!(auto.status.success());
    let log = String::from_utf8(read(&d.path().join("auto/log.txt"))).unwrap();
    assert!(log.contains("backend: "), "{log}");
}

/// The newest checkpoint of a run.
fn newest_checkpoint(run: &Path) -> PathBuf {
    let dir = run.join("checkpoints");
    let last = names(&dir).into_iter().rfind(|n| n.ends_with(".bin"));
    dir.join(last.expect("a checkpoint"))
}

#[test]
fn force_overwrites_a_run_and_restart_continues_one() {
    let d = scratch();
    let run = evrard_run(d.path(), "r", &[]);
    let again = with(&["run", "--out", "r"], EVRARD);
    fails(
        d.path(),
        &strs(&again),
        &["r already holds a run", "--force"],
    );
    // --force with other parameters: the run directory's energy log is the new run's
    let smaller = ["--set", "initial_conditions.evrard.n_side=6"];
    evrard_run(d.path(), "r", &strs(&with(&["--force"], &smaller)));
    evrard_run(d.path(), "fresh", &smaller);
    assert_eq!(
        read(&run.join("energy.csv")),
        read(&d.path().join("fresh/energy.csv"))
    );
    // a restart from the newest checkpoint on to t = 0.07 ends as a run straight there
    evrard_run(d.path(), "s", &[]);
    evrard_run(d.path(), "long", &["--set", "run.t_end=0.07"]);
    let ck = newest_checkpoint(&d.path().join("s"));
    let ck = ck.to_string_lossy().into_owned();
    let stdout = ok(
        d.path(),
        &["run", "--restart", &ck, "--set", "run.t_end=0.07"],
    );
    assert!(stdout.contains("t = 0.070000"), "{stdout}");
    let (s, long) = (d.path().join("s"), d.path().join("long"));
    assert_eq!(read(&s.join("energy.csv")), read(&long.join("energy.csv")));
    let snaps = names(&long.join("snapshots"));
    assert!(snaps.contains(&"snap_0003.tipsy".to_string()), "{snaps:?}");
    for n in snaps {
        assert_eq!(
            read(&s.join("snapshots").join(&n)),
            read(&long.join("snapshots").join(&n)),
            "{n}"
        );
    }
}

#[test]
fn bench_step_and_gravity_at_a_tiny_size() {
    let d = scratch();
    let step = ok(
        d.path(),
        &["bench", "step", "--sizes", "500", "--steps", "1"],
    );
    assert!(
        step.contains("part-steps/s") && step.contains("evrard"),
        "{step}"
    );
    // the peak resident memory, read from VmHWM on Linux (a few MiB at the least)
    let peak = step
        .lines()
        .find_map(|l| l.strip_prefix("peak resident memory: "))
        .unwrap_or_else(|| panic!("no peak memory line in {step}"));
    if cfg!(target_os = "linux") {
        let mib: f64 = peak.split_whitespace().next().unwrap().parse().unwrap();
        assert!(mib > 1.0 && peak.contains("MiB"), "{peak}");
    }
    let args = [
        "bench", "gravity", "--sizes", "1000", "--repeat", "1", "--json", "g.json",
    ];
    let gravity = ok(d.path(), &args);
    assert!(
        gravity.contains("uniform") && gravity.contains("clustered"),
        "{gravity}"
    );
    let json: serde_json::Value = serde_json::from_slice(&read(&d.path().join("g.json"))).unwrap();
    assert!(json.is_object(), "{json}");
    if cfg!(target_os = "linux") {
        let bytes = json["peak_memory"]["bytes"].as_u64().unwrap_or(0);
        assert!(bytes > 1 << 20, "{json}");
    }
}

/// `bench disk`'s row for `scheme`: N, wall s, loop s, updates, steps, sub-steps,
/// max |dE/E0|, t Myr.
fn disk_row(report: &str, scheme: &str) -> Vec<f64> {
    let line = report
        .lines()
        .find(|l| l.split_whitespace().next() == Some(scheme))
        .unwrap_or_else(|| panic!("no {scheme} row in {report}"));
    line.split_whitespace()
        .skip(1)
        .take(9)
        .map(|x| x.parse().unwrap())
        .collect()
}

#[test]
fn bench_disk_runs_both_schemes_side_by_side() {
    let d = scratch();
    let args: Vec<&str> = "bench disk --model 63 --resolution 0.01 --until 1 \
        --scheme global,hierarchical --set thermal.cooling=false --threads 1 --out runs \
        --json disk.json"
        .split_whitespace()
        .collect();
    let report = ok(d.path(), &args);
    assert!(report.contains("(480 dark, 600 star, 400 gas)"), "{report}");
    assert!(report.contains("--set thermal.cooling=false"), "{report}");
    assert!(report.contains("global / hierarchical:"), "{report}");
    for scheme in ["global", "hierarchical"] {
        let r = disk_row(&report, scheme);
        let (n, updates, gravity, steps, substeps) = (r[0], r[3], r[4], r[5], r[6]);
        assert!(n >= 1480.0, "{scheme}: {r:?}");
        assert!(steps >= 1.0 && updates >= steps, "{scheme}: {r:?}");
        assert!(gravity >= steps && gravity <= updates, "{scheme}: {r:?}");
        // every step or tick moves at least one particle, and at most all of them
        assert!(
            substeps >= steps && updates <= substeps * n,
            "{scheme}: {r:?}"
        );
        assert!(r[7].is_finite() && r[7] >= 0.0, "{scheme}: {r:?}");
        assert!((r[8] - 1.0).abs() < 1e-6, "{scheme}: {r:?}");
        assert!(d
            .path()
            .join("runs")
            .join(scheme)
            .join("energy.csv")
            .exists());
    }
    // a global step is one force pass over every particle, each with its gravity
    let g = disk_row(&report, "global");
    assert_eq!(g[5], g[6], "{report}");
    assert_eq!(g[3], g[4], "{report}");
    let json: serde_json::Value =
        serde_json::from_slice(&read(&d.path().join("disk.json"))).unwrap();
    assert_eq!(json["cases"].as_array().map(Vec::len), Some(2), "{json}");
    fails(
        d.path(),
        &["bench", "disk", "--resolution", "0", "--until", "1"],
        &["--resolution 0"],
    );
    fails(
        d.path(),
        &["bench", "disk", "--model", "99"],
        &["no disk model 99"],
    );
}

#[test]
fn bad_compare_and_bench_options_are_refused() {
    let d = scratch();
    evrard_run(d.path(), "e", &[]);
    let snap = "e/snapshots/snap_0002.tipsy";
    fails(
        d.path(),
        &["compare", "disk", snap],
        &[snap, "not a disk run"],
    );
    let as_disk = ["compare", "disk", snap, "--params", MODEL63];
    fails(d.path(), &as_disk, &[snap, "no star particles"]);
    ok(
        d.path(),
        &["ic", "evrard", "--n-side", "6", "-o", "ic.tipsy"],
    );
    fails(
        d.path(),
        &["compare", "disk", "ic.tipsy"],
        &["ic.tipsy", "give --params"],
    );
    fails(
        d.path(),
        &["compare", "evrard", "--bins", "0", snap],
        &["--bins 0"],
    );
    fails(
        d.path(),
        &["compare", "evrard", "--bins", "1000000", snap],
        &["--bins 1000000"],
    );
    fails(
        d.path(),
        &["compare", "tracers", "--bins", "0", snap],
        &["--bins 0"],
    );
    fails(
        d.path(),
        &["compare", "tracers", snap],
        &["0 tracer particles"],
    );
    fails(
        d.path(),
        &["compare", "tracers", "--inner-softenings=nan", snap],
        &["--inner-softenings"],
    );
    fails(
        d.path(),
        &["compare", "evrard", "--reference", "missing.txt", snap],
        &["missing.txt"],
    );
    let radii = ["compare", "disk", "--from", "3", "--to", "1", "x.tipsy"];
    fails(d.path(), &radii, &["3 h to 1 h"]);
    fails(
        d.path(),
        &["compare", "energy", "--until=-1", "e", "e"],
        &["--until -1"],
    );
    fails(
        d.path(),
        &["bench", "gravity", "--sizes", "1000", "--repeat", "0"],
        &["--repeat 0"],
    );
    let huge = [
        "ic",
        "disk",
        "--model",
        "63",
        "--set",
        "initial_conditions.disk.n_gas=4000000000",
    ];
    fails(d.path(), &huge, &["4000108001 particles", "GB available"]);
    for n in ["0", "4294967296"] {
        let threads = [
            "--threads",
            n,
            "ic",
            "evrard",
            "--n-side",
            "6",
            "-o",
            "t.tipsy",
        ];
        fails(d.path(), &threads, &[&format!("--threads {n}"), "per core"]);
    }
    fails(
        d.path(),
        &["bench", "step", "--sizes", "500", "--steps", "0"],
        &["--steps 0"],
    );
}

#[test]
fn outputs_naming_a_directory_are_refused_and_leave_nothing() {
    let d = scratch();
    evrard_run(d.path(), "e", &[]);
    std::fs::create_dir(d.path().join("out")).unwrap();
    let before = names(d.path());
    let snap = "e/snapshots/snap_0002.tipsy";
    let cases: [&[&str]; 3] = [
        &["plot", "density", snap, "-o", "out"],
        &["ic", "evrard", "--n-side", "8", "-o", "out"],
        &[
            "ic",
            "disk",
            "--model",
            "63",
            "--resolution",
            "0.02",
            "-o",
            "out",
        ],
    ];
    for args in cases {
        fails(d.path(), args, &["out: is a directory"]);
        assert_eq!(names(d.path()), before, "galmix {args:?} left files behind");
        assert!(names(&d.path().join("out")).is_empty());
    }
    let missing = ["plot", "density", snap, "-o", "nowhere/map.png"];
    fails(d.path(), &missing, &["nowhere", "does not exist"]);
    assert_eq!(names(d.path()), before);
}

/// A softening that cannot work is refused before the run starts: not a positive normal
/// number, or (1e-300 with the sphere's close pairs) far below the interparticle spacing.
#[test]
fn a_softening_that_cannot_work_is_refused() {
    let dir = scratch();
    for (eps, needle) in [
        ("0", "positive normal number"),
        ("-0.01", "positive normal number"),
        ("1e-310", "positive normal number"),
        ("nan", "positive normal number"),
        ("1e-300", "interparticle spacing"),
    ] {
        let set = format!("gravity.softening={eps}");
        let args = with(&["run", "--out", "s", "--set", &set], EVRARD);
        fails(dir.path(), &strs(&args), &["gravity.softening", needle]);
        // refused before the run directory is made
        assert!(
            !dir.path().join("s").exists(),
            "softening {eps} left a run behind"
        );
    }
}

/// A run whose energy is not conserved says so at its end (stderr and log.txt), naming the
/// usual causes; a run that conserves it does not.
#[test]
fn a_run_that_loses_its_energy_ends_with_a_warning() {
    let dir = scratch();
    let warning = "warning: max |dE/E0|";
    let good = galmix(dir.path(), &strs(&with(&["run", "--out", "good"], EVRARD)));
    assert!(good.status.success());
    assert!(!String::from_utf8_lossy(&good.stderr).contains(warning));
    // steps 20 times too long for the sphere's collapse
    let long = [
        "run",
        "--out",
        "bad",
        "--set",
        "initial_conditions.evrard.n_side=8",
        "--set",
        "run.t_end=1",
        "--set",
        "timestep.dtnorm=20",
        "--set",
        "timestep.dt_max=0.2",
    ];
    let bad = galmix(dir.path(), &long);
    assert!(bad.status.success());
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(
        stderr.contains(warning) && stderr.contains("timestep.dtnorm"),
        "{stderr}"
    );
    let log = String::from_utf8(read(&dir.path().join("bad/log.txt"))).unwrap();
    assert!(log.contains(warning));
}

/// With Vulkan hidden (its loader pointed at no driver) wgpu would offer only an OpenGL
/// adapter, through which the kernels give wrong results: `--backend gpu` refuses it,
/// naming it and `--backend cpu`, and `--backend auto` runs on the CPU.
#[test]
fn an_opengl_adapter_is_refused() {
    let dir = scratch();
    let run = |backend: &str, out: &str| {
        let args = with(&["run", "--out", out, "--backend", backend], EVRARD);
        let output = Command::new(env!("CARGO_BIN_EXE_galmix"))
            .args(&args)
            .current_dir(dir.path())
            .env("VK_ICD_FILENAMES", dir.path().join("no-such-driver.json"))
            .output()
            .expect("the galmix binary starts");
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr)
        );
        eprintln!("$ galmix {} (Vulkan hidden)\n{text}", args.join(" "));
        (output.status.code(), text)
    };
    let (code, text) = run("gpu", "gpu");
    assert!(
        !text.contains("(Gl,") || text.contains("use --backend cpu"),
        "{text}"
    );
    assert_eq!(code, Some(1), "{text}");
    assert!(!text.contains("panicked"));
    let (code, text) = run("auto", "auto");
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("backend: cpu"), "{text}");
}
