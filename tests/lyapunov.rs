//! `galmix analyze lyapunov` through the built binary:
//! - a synthetic run directory with a known answer: gas on circles in a flat rotation
//!   curve (snapshots, their .contours sidecars and params.toml written as a run writes
//!   them), a contour of 48 members on a circle of radius 1 kpc centred 5 kpc from the
//!   centre, and a contour.csv whose length is the sheared length (computed here by
//!   rotating a finely sampled curve through the members) plus A e^{λt}, λ = 0.015
//!   Myr^-1: λ recovered within 2% with `--shear kinematic` and `--shear linear`, its
//!   2σ covering 0.015; without the planted growth, no exponential growth;
//! - a real run with no chaos (gas disk in the static halo, self-gravity off, cold gas,
//!   a contour of gas particles on a circle of radius h at 2.5 h, selected by ID): the
//!   raw L grows several-fold, λ after shear removal is consistent with 0;
//! - the bad inputs that must end in an error naming the problem.

mod common;
use galmix::config::Params;
use galmix::io::snapshot::{Format, SnapshotInfo};
use galmix::particles::{Kind, Particles};
use glam::DVec3;
use std::f64::consts::{PI, TAU};
use std::path::Path;

const MODEL63: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/params/model63.toml");
/// The flat rotation curve [km/s] and the planted exponent [Myr^-1].
const V_FLAT: f64 = 200.0;
const LAMBDA: f64 = 0.015;
const MEMBERS: usize = 48;
const MIRROR: u64 = 1_000_000;

/// The report of `galmix analyze lyapunov RUN ARGS --json`, as JSON.
fn analyze(run: &Path, args: &[&str]) -> serde_json::Value {
    let json = run.join("fit.json");
    let mut all = vec!["analyze", "lyapunov", run.to_str().unwrap()];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--json", json.to_str().unwrap()]);
    let out = common::galmix(run, &all);
    assert!(out.status.success(), "{all:?}: {:?}", out.status);
    serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap()
}

/// (R, φ) of the curve through the members, stepping each link in R and φ (the shorter
/// way round), `per_link` points a link.
fn member_curve(members: &[DVec3], per_link: usize) -> Vec<(f64, f64)> {
    let n = members.len();
    let cyl = |x: DVec3| (x.truncate().length(), x.y.atan2(x.x));
    (0..n * per_link)
        .map(|q| {
            let (j, s) = (q / per_link, (q % per_link) as f64 / per_link as f64);
            let (a, b) = (cyl(members[j]), cyl(members[(j + 1) % n]));
            let dphi = (b.1 - a.1 + PI).rem_euclid(TAU) - PI;
            (a.0 + s * (b.0 - a.0), a.1 + s * dphi)
        })
        .collect()
}

/// Closed polyline length of the curve turned by Ω = V/R for `t_myr`.
fn carried_length(curve: &[(f64, f64)], t_myr: f64, per_myr: f64) -> f64 {
    let at = |&(r, phi): &(f64, f64)| {
        let a = phi + V_FLAT / r * per_myr * t_myr;
        DVec3::new(r * a.cos(), r * a.sin(), 0.0)
    };
    let n = curve.len();
    (0..n)
        .map(|q| (at(&curve[(q + 1) % n]) - at(&curve[q])).length())
        .sum()
}

/// Gas on circles in the flat rotation curve at `t_myr`: the contour's members first
/// (IDs 0..MEMBERS, on the circle of radius 1 kpc about (5, 0, 0) kpc), then a disk,
/// each with its mirror image.
fn flat_disk(t_myr: f64, per_myr: f64) -> Particles {
    let mut p = Particles::default();
    // each particle with its mirror through the centre (ID + MIRROR), so the centre of
    // mass stays at the origin as the gas turns
    let mut add = |id: u64, r: f64, phi: f64| {
        let a = phi + V_FLAT / r * per_myr * t_myr;
        let (s, c) = a.sin_cos();
        let pos = DVec3::new(r * c, r * s, 0.0);
        let vel = DVec3::new(-V_FLAT * s, V_FLAT * c, 0.0);
        p.push(id, Kind::Gas, 1e5, pos, vel, 1.0);
        p.push(id + MIRROR, Kind::Gas, 1e5, -pos, -vel, 1.0);
    };
    for (k, x) in members0().iter().enumerate() {
        add(k as u64, x.truncate().length(), x.y.atan2(x.x));
    }
    for k in 0..3000 {
        let r = 0.5 + 11.5 * (k as f64 + 0.5) / 3000.0;
        add((MEMBERS + k) as u64, r, k as f64 * 2.399_963_229_728_653);
    }
    p
}

fn members0() -> Vec<DVec3> {
    (0..MEMBERS)
        .map(|k| {
            let a = TAU * k as f64 / MEMBERS as f64;
            DVec3::new(5.0 + a.cos(), a.sin(), 0.0)
        })
        .collect()
}

/// Noise on the synthetic L: an absolute part [kpc] and a relative part of the planted
/// growth (a chaotic contour's length wanders about its exponential). Without them the
/// fit's σ_λ measures only the snapshots' f32 rounding, and `linear`'s λ, biased by
/// −0.4% here because a + b t cannot follow the shear's own curvature, would lie outside
/// its 2σ though well within 2%.
const NOISE: f64 = 0.02;
const GROWTH_NOISE: f64 = 0.02;

/// A deterministic stand-in for noise in [-1, 1].
fn noise(k: usize) -> f64 {
    let x = (k as f64 * 12.9898).sin() * 43758.5453;
    2.0 * (x - x.floor()) - 1.0
}

/// A run directory in `dir`: params.toml, snapshots every 50 Myr to 400 Myr with their
/// .contours, and contour.csv every 2 Myr with L = L_shear + `amplitude` e^{λt} + noise.
fn synthetic_run(dir: &Path, amplitude: f64) {
    synthetic_run_capped(dir, amplitude, None);
}

/// [`synthetic_run`] whose exponential stops growing after step `cap` (every 2 Myr), as
/// a contour's does once the tracer cap stops insertion, with the run's log line there.
fn synthetic_run_capped(dir: &Path, amplitude: f64, cap: Option<usize>) {
    let params = Params::from_file(Path::new(MODEL63), &[]).unwrap();
    std::fs::write(dir.join("params.toml"), params.to_toml_string()).unwrap();
    let units = params.units.resolve();
    let per_myr = 1.0 / units.time_myr; // Ω [Myr^-1] per (km/s)/kpc
    std::fs::create_dir_all(dir.join("snapshots")).unwrap();
    let ids: Vec<String> = (0..MEMBERS).map(|k| k.to_string()).collect();
    for (n, t) in (0..=8).map(|n| (n, 50.0 * n as f64)) {
        let path = dir.join("snapshots").join(format!("snap_{n:04}.tipsy"));
        let info = SnapshotInfo {
            time: t / units.time_myr,
            units,
            gamma: params.sph.gamma,
            softening: params.gravity.softening,
        };
        Format::default()
            .write(&path, &flat_disk(t, per_myr), &info)
            .unwrap();
        std::fs::write(
            galmix::io::snapshot::beside(&path, "contours"),
            format!("0 {}\n", ids.join(" ")),
        )
        .unwrap();
    }
    let m = members0();
    let l0: f64 = (0..MEMBERS)
        .map(|j| (m[(j + 1) % MEMBERS] - m[j]).length())
        .sum();
    let curve = member_curve(&m, 2000);
    let c0 = carried_length(&curve, 0.0, per_myr);
    let mut csv = String::from(galmix::engine::run::CONTOUR_HEADER);
    csv.push('\n');
    for step in 0..=200 {
        let t = 2.0 * step as f64;
        let grown = 2.0 * step.min(cap.unwrap_or(step)) as f64;
        let l = l0 + carried_length(&curve, t, per_myr) - c0
            + amplitude * (LAMBDA * grown).exp() * (1.0 + GROWTH_NOISE * noise(step + 7919))
            + NOISE * noise(step);
        csv.push_str(&format!(
            "{step},{:e},0,{l:e},{MEMBERS},0,0,0,0e0\n",
            t / units.time_myr
        ));
    }
    std::fs::write(dir.join("contour.csv"), csv).unwrap();
    if let Some(step) = cap {
        let line = "contours.max_tracers = 5000 reached; insertion stops while it binds";
        std::fs::write(dir.join("log.txt"), format!("step {step}: {line}\n")).unwrap();
    }
}

/// λ and σ_λ of a report's fit on L, or `None` for "no exponential growth".
fn lambda(report: &serde_json::Value) -> Option<(f64, f64)> {
    let fit = &report["on_length"]["fit"];
    match fit["outcome"].as_str().unwrap() {
        "growth" => Some((
            fit["lambda"].as_f64().unwrap(),
            fit["sigma_lambda"].as_f64().unwrap(),
        )),
        _ => {
            eprintln!("no growth: {}", fit["reason"]);
            None
        }
    }
}

#[test]
fn synthetic_shear_plus_exponential_gives_the_planted_exponent() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_run(dir.path(), 1.0);
    for shear in ["kinematic", "linear"] {
        let report = analyze(dir.path(), &["--shear", shear, "--to", "400"]);
        let (l, s) = lambda(&report).unwrap_or_else(|| panic!("{shear}: no growth found"));
        eprintln!("{shear}: λ = {l} ± {} (2σ)", 2.0 * s);
        assert!((l / LAMBDA - 1.0).abs() < 0.02, "{shear}: λ = {l}");
        assert!(
            (l - LAMBDA).abs() <= 2.0 * s,
            "{shear}: λ = {l} ± {} (2σ)",
            2.0 * s
        );
    }
    // the figure and the plain output
    let png = dir.path().join("fig.png");
    let out = common::galmix(
        dir.path(),
        &[
            "analyze",
            "lyapunov",
            dir.path().to_str().unwrap(),
            "-o",
            png.to_str().unwrap(),
        ],
    );
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("t_d = "));
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    // t_d in orbital periods at 2.5 h: the run's parameters are Model 63's, whose initial
    // conditions' toomre.csv gives Ω = 53.0497 km/s/kpc at 2.5 h = 4.7429 kpc, a period
    // of 2π × 977.792 / 53.0497 = 115.809 Myr
    let report = analyze(dir.path(), &["--to", "400"]);
    let period = report["orbital_period"].as_f64().unwrap();
    assert!((period - 115.809).abs() < 0.002, "{period}");
    let out = common::galmix(
        dir.path(),
        &["analyze", "lyapunov", dir.path().to_str().unwrap()],
    );
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    let (l, _) = lambda(&report).unwrap();
    let orbits = format!("t_d = {:.4} ", 2f64.ln() / l / period);
    assert!(
        text.contains(&orbits) && text.contains("orbital periods"),
        "{orbits}: {text}"
    );
}

#[test]
fn synthetic_shear_alone_gives_no_exponential_growth() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_run(dir.path(), 0.0);
    for shear in ["kinematic", "linear"] {
        let report = analyze(dir.path(), &["--shear", shear]);
        if let Some((l, s)) = lambda(&report) {
            assert!(l.abs() < 1e-4, "{shear}: λ = {l} ± {s}");
        }
    }
    // without shear removal the shear's own growth is fitted as an exponent
    let raw = analyze(dir.path(), &["--shear", "none"]);
    assert!(raw["raw_growth"].as_f64().unwrap() > 5.0, "{raw}");
    // `plot length`: L_shear follows L to the noise (0.02 kpc) while L grows five-fold
    let png = dir.path().join("length.png");
    let run = dir.path().to_str().unwrap();
    let out = common::galmix(
        dir.path(),
        &["plot", "length", run, "-o", png.to_str().unwrap()],
    );
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "{stdout}");
    let after = |key: &str| -> Vec<f64> {
        let rest = &stdout[stdout.find(key).unwrap() + key.len()..];
        rest.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
            .filter_map(|w| w.parse::<f64>().ok())
            .take(2)
            .collect()
    };
    let (l, shear) = (after("; L "), after("L_shear "));
    assert!(l[1] > 5.0 * l[0], "{stdout}");
    assert!((l[1] - shear[1]).abs() < 0.1, "{stdout}");
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
}

/// The fit ends where the tracer cap first stopped insertion (log.txt), unless asked to
/// go past it; a window that starts after the cap is refused, naming the cap.
#[test]
fn a_fit_ends_where_the_tracer_cap_first_bound() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_run_capped(dir.path(), 1.0, Some(150));
    let report = analyze(dir.path(), &["--to", "400"]);
    assert_eq!(report["ended_at_cap"], true, "{report}");
    assert_eq!(report["tracer_cap"]["step"], 150);
    assert!((report["to"].as_f64().unwrap() - 300.0).abs() < 1e-6);
    let (l, _) = lambda(&report).expect("growth before the cap");
    assert!((l / LAMBDA - 1.0).abs() < 0.02, "λ = {l}");
    // past the cap the frozen exponential pulls λ down
    let past = analyze(dir.path(), &["--to", "400", "--past-cap"]);
    assert_eq!(past["ended_at_cap"], false);
    let l_past = lambda(&past).map_or(0.0, |(l, _)| l);
    assert!(l_past < 0.8 * LAMBDA, "λ past the cap = {l_past}");
    let run = dir.path().to_str().unwrap();
    let out = common::galmix(dir.path(), &["analyze", "lyapunov", run]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("ended at step 150"), "{text}");
    let out = common::galmix(dir.path(), &["analyze", "lyapunov", run, "--from", "320"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("max_tracers") && err.contains("--past-cap"),
        "{err}"
    );
}

#[test]
fn bad_inputs_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().to_str().unwrap();
    let fails = |args: &[&str], needle: &str| {
        let out = common::galmix(dir.path(), args);
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err} lacks {needle:?}");
    };
    fails(&["analyze", "lyapunov", run], "no contour.csv");
    synthetic_run(dir.path(), 0.2);
    fails(
        &["analyze", "lyapunov", run, "--contour", "3"],
        "no contour 3",
    );
    fails(
        &["analyze", "lyapunov", run, "--from", "500", "--to", "600"],
        "no rows between 500 and 600 Myr",
    );
    fails(
        &["analyze", "lyapunov", run, "--from", "300", "--to", "250"],
        "from < to",
    );
}

/// The gas particles nearest the circle of radius `radius` about `centre` (in the plane),
/// one per equal sector of angle about the centre, in order, without repeats.
fn circle_ids(p: &Particles, centre: DVec3, radius: f64, sectors: usize) -> Vec<u64> {
    let mut best: Vec<Option<(f64, u64)>> = vec![None; sectors];
    for i in p.indices_of(Kind::Gas) {
        let d = p.pos[i] - centre;
        let a = d.y.atan2(d.x).rem_euclid(TAU);
        let k = ((a / TAU * sectors as f64) as usize).min(sectors - 1);
        let miss = ((d.truncate().length() - radius).powi(2) + d.z * d.z).sqrt();
        if best[k].is_none_or(|b| miss < b.0) {
            best[k] = Some((miss, p.id[i]));
        }
    }
    let mut ids: Vec<u64> = best.into_iter().flatten().map(|b| b.1).collect();
    ids.dedup();
    ids
}

/// A gas disk with nothing to make it chaotic: the static halo, no self-gravity, gas at
/// 100 K (c_s ≈ 1 km/s against ~150 km/s of rotation), 2000 gas particles to 500 Myr.
/// The disk is light (m_d = 0.002, not Model 63's 0.05) so that the rotation the
/// generator gives the gas is the halo's alone, what the gas feels without
/// self-gravity: with Model 63's disk the gas would swing out on wide epicycles. The
/// inserted tracers move with the gas's interpolated velocity, so that L measures the
/// gas's flow and not the tracers' errors (thesis ch. 4): with the preset's active
/// tracers this contour's L reaches 200 kpc at 500 Myr against 119 kpc, and its ΔL grows
/// tenfold after 350 Myr.
const NO_CHAOS: &[&str] = &[
    "initial_conditions.disk.halo=\"static\"",
    "initial_conditions.disk.disk_fraction=0.002",
    "initial_conditions.disk.n_gas=2000",
    "initial_conditions.disk.n_star=200",
    "timestep.dtnorm=1.0",
    "tracers.dynamics=\"velocity-field\"",
    "initial_conditions.disk.gas_temperature_k=100.0",
    "thermal.e_min_k=10.0",
    "thermal.cooling=false",
    "gravity.solver=\"none\"",
    "run.t_end=500.0",
    "output.snapshot_interval=100.0",
    "output.checkpoint_every=0",
];

#[test]
fn a_run_without_chaos_stretches_by_shear_alone() {
    let dir = tempfile::tempdir().unwrap();
    let overrides: Vec<String> = NO_CHAOS.iter().map(|s| s.to_string()).collect();
    let params = Params::from_file(Path::new(MODEL63), &overrides).unwrap();
    let d = &params.initial_conditions.disk;
    let h = galmix::galaxy::Galaxy::new(d.model(), d.scale_height, d.disk_cutoff).scale_length();
    let p = galmix::ic::build(&params).unwrap();
    let ids = circle_ids(&p, DVec3::new(2.5 * h, 0.0, 0.0), h, 32);
    let list: Vec<String> = ids.iter().map(|i| i.to_string()).collect();
    let run = dir.path().join("run");
    let mut args: Vec<String> = vec!["run".into(), MODEL63.into()];
    for o in NO_CHAOS {
        args.extend(["--set".into(), o.to_string()]);
    }
    args.extend([
        "--set".into(),
        "contours.selection=\"ids\"".into(),
        "--set".into(),
        format!("contours.ids=[[{}]]", list.join(", ")),
        "--out".into(),
        run.display().to_string(),
    ]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let started = std::time::Instant::now();
    assert!(common::galmix(dir.path(), &args).status.success());
    eprintln!("the run took {:.1} s", started.elapsed().as_secs_f64());
    for shear in ["kinematic", "linear"] {
        let report = analyze(&run, &["--shear", shear]);
        let growth = report["raw_growth"].as_f64().unwrap();
        assert!(growth > 2.5, "the raw L grows x{growth}");
        if let Some((l, s)) = lambda(&report) {
            assert!(
                l.abs() < 1e-4 || l.abs() <= 2.0 * s,
                "{shear}: λ = {l} ± {s}"
            );
        }
    }
}
